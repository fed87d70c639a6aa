"""The search spec: which controller, which parameters, what counts as success, how long.

A JSON file, validated field by field; every problem is a node_tree FormatError whose `path`
is the JSON path (`$.objective.range[1]`), so the CLI and Blender can point at the mistake.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from node_tree.errors import FormatError, NodeTreeError
from node_tree.json_format import loads as load_graph_text

DESCRIPTOR_PREFIXES = ("max_height:", "final_height:")
KERNELS = ("gaussian", "thin_plate")
_TOP = ("version", "controller", "parameters", "cost", "objective", "networks", "search")
_SEARCH = ("budget", "seed", "rollout_seconds", "tries_before_growth", "growth", "k", "batch",
           "round_spread", "kernel", "smoothing", "discovery_successes")


@dataclass(frozen=True)
class Parameter:
    """One exposed parameter: initial sampling bounds and the hard limits growth stops at."""

    node: str
    path: str
    low: float
    high: float
    limit_low: float = -math.inf
    limit_high: float = math.inf


@dataclass(frozen=True)
class SearchSpec:
    """A validated search spec; the controller and extra networks are carried as JSON text."""

    controller_text: str
    parameters: tuple[Parameter, ...]
    objective_names: tuple[str, ...]
    objective_range: tuple[tuple[float, float], ...]
    tolerance: float
    cost_name: str
    max_cost: float = math.inf
    network_texts: tuple[str, ...] = ()
    budget: int = 60
    seed: int = 0
    rollout_seconds: float = 3.0
    tries_before_growth: int = 8
    growth: float = 0.25
    k: int = 4
    batch: int = 4
    round_spread: float = 0.1
    kernel: str = "gaussian"
    smoothing: float = 0.0  # ridge of the RBF fit (rbf.interpolate): 0 interpolates exactly
    discovery_successes: int = 0
    source: dict = field(default_factory=dict, compare=False)

    @property
    def successes_to_start_rounds(self) -> int:
        return self.discovery_successes or self.k

    def fingerprint(self) -> str:
        """What must match for an archive to be resumed: everything but the budget."""
        data = {key: value for key, value in self.__dict__.items()
                if key not in ("budget", "source")}
        return hashlib.sha256(json.dumps(data, default=repr, sort_keys=True)
                              .encode()).hexdigest()[:16]


def _need(mapping: dict, key: str, path: str):
    if key not in mapping:
        raise FormatError(path, f"missing required field '{key}'")
    return mapping[key]


def _object(value: object, path: str, allowed: tuple[str, ...]) -> dict:
    if not isinstance(value, dict):
        raise FormatError(path, f"expected an object, got {type(value).__name__}")
    for key in value:
        if key not in allowed:
            raise FormatError(f"{path}.{key}", f"unknown field; expected one of "
                                               f"{', '.join(allowed)}")
    return value


def _number(value: object, path: str, positive: bool = False,
            minimum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise FormatError(path, f"expected a finite number, got {value!r}")
    if positive and value <= 0:
        raise FormatError(path, f"must be positive, got {value!r}")
    if minimum is not None and value < minimum:
        raise FormatError(path, f"must be at least {minimum:g}, got {value!r}")
    return float(value)


def _integer(value: object, path: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise FormatError(path, f"expected an integer, got {value!r}")
    if value < minimum:
        raise FormatError(path, f"must be at least {minimum}, got {value}")
    return value


def _string(value: object, path: str) -> str:
    if not isinstance(value, str) or not value:
        raise FormatError(path, f"expected a non-empty string, got {value!r}")
    return value


def _list(value: object, path: str, nonempty: bool = True) -> list:
    if not isinstance(value, list) or (nonempty and not value):
        raise FormatError(path, f"expected a {'non-empty ' if nonempty else ''}array, "
                                f"got {value!r}")
    return value


def _read_text(relative: str, base: Path, path: str) -> tuple:
    file = (base / relative).resolve()
    try:
        text = file.read_text()
    except OSError as error:
        raise FormatError(path, f"cannot read {file}: {error.strerror}") from None
    try:
        graph = load_graph_text(text)
    except FormatError as error:
        raise FormatError(f"{path}<{relative}>{error.path[1:]}", str(error)) from None
    except NodeTreeError as error:
        raise FormatError(path, f"{relative}: {error}") from None
    return text, graph


def _results(graph) -> set[str]:
    return {node.properties.get("name", "cost") for node in graph.nodes if node.kind == "Result"}


def load_spec(path: str | Path) -> SearchSpec:
    """Read and validate a spec file; paths inside it are relative to the file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise FormatError("$", f"invalid JSON at line {error.lineno}: {error.msg}") from None
    return spec_from_dict(data, path.parent)


def spec_from_dict(data: object, base: str | Path = ".") -> SearchSpec:
    """Validate parsed spec data (see load_spec)."""
    base = Path(base)
    top = _object(data, "$", _TOP)
    if top.get("version", 1) != 1:
        raise FormatError("$.version", f"unsupported version {top['version']!r}; expected 1")
    controller_text, graph = _read_text(_string(_need(top, "controller", "$"), "$.controller"),
                                        base, "$.controller")
    results = _results(graph)
    network_texts = []
    for i, item in enumerate(_list(top.get("networks", []), "$.networks", nonempty=False)):
        text, extra = _read_text(_string(item, f"$.networks[{i}]"), base, f"$.networks[{i}]")
        network_texts.append(text)
        results |= _results(extra)
    if not graph.exposed:
        raise FormatError("$.controller", "the controller exposes no parameters")
    parameters = _parameters(graph, top.get("parameters", []))
    cost = _object(_need(top, "cost", "$"), "$.cost", ("result", "max"))
    cost_name = _string(_need(cost, "result", "$.cost"), "$.cost.result")
    if cost_name not in results:
        raise FormatError("$.cost.result", f"no Result node named '{cost_name}'; the networks "
                                           f"have {sorted(results) or 'none'}")
    max_cost = _number(cost["max"], "$.cost.max") if "max" in cost else math.inf
    objective = _object(_need(top, "objective", "$"), "$.objective",
                        ("names", "range", "tolerance"))
    names = _list(_need(objective, "names", "$.objective"), "$.objective.names")
    for i, name in enumerate(names):
        _string(name, f"$.objective.names[{i}]")
        if name not in results and not name.startswith(DESCRIPTOR_PREFIXES):
            raise FormatError(f"$.objective.names[{i}]",
                              f"'{name}' is neither a Result node ({sorted(results)}) nor a "
                              f"descriptor ({', '.join(p + 'BODY' for p in DESCRIPTOR_PREFIXES)})")
    ranges = _list(_need(objective, "range", "$.objective"), "$.objective.range")
    if len(ranges) != len(names):
        raise FormatError("$.objective.range", f"expected {len(names)} [low, high] pairs, one "
                                               f"per objective name, got {len(ranges)}")
    objective_range = []
    for i, pair in enumerate(ranges):
        where = f"$.objective.range[{i}]"
        if not isinstance(pair, list) or len(pair) != 2:
            raise FormatError(where, f"expected [low, high], got {pair!r}")
        low, high = (_number(v, f"{where}[{j}]") for j, v in enumerate(pair))
        if low >= high:
            raise FormatError(where, f"low {low} must be below high {high}")
        objective_range.append((low, high))
    tolerance = _number(_need(objective, "tolerance", "$.objective"), "$.objective.tolerance",
                        positive=True)
    search = _object(top.get("search", {}), "$.search", _SEARCH)
    options = {}
    for key, reader in (
            ("budget", lambda v, p: _integer(v, p, 1)),
            ("seed", lambda v, p: _integer(v, p, 0)),
            ("rollout_seconds", lambda v, p: _number(v, p, positive=True)),
            ("tries_before_growth", lambda v, p: _integer(v, p, 1)),
            ("growth", lambda v, p: _number(v, p, positive=True)),
            ("k", lambda v, p: _integer(v, p, 1)),
            ("batch", lambda v, p: _integer(v, p, 1)),
            ("round_spread", lambda v, p: _number(v, p, positive=True)),
            ("smoothing", lambda v, p: _number(v, p, minimum=0.0)),
            ("discovery_successes", lambda v, p: _integer(v, p, 0))):
        if key in search:
            options[key] = reader(search[key], f"$.search.{key}")
    if "kernel" in search:
        if search["kernel"] not in KERNELS:
            raise FormatError("$.search.kernel", f"expected one of {', '.join(KERNELS)}, "
                                                 f"got {search['kernel']!r}")
        options["kernel"] = search["kernel"]
    return SearchSpec(controller_text=controller_text, parameters=parameters,
                      objective_names=tuple(names), objective_range=tuple(objective_range),
                      tolerance=tolerance, cost_name=cost_name, max_cost=max_cost,
                      network_texts=tuple(network_texts), source=top, **options)


def _parameters(graph, overrides: object) -> tuple[Parameter, ...]:
    """The controller's exposed parameters, in its order, with the spec's overrides applied."""
    exposed = {(p.node, p.path): p for p in graph.exposed}
    changed: dict[tuple[str, str], dict] = {}
    for i, item in enumerate(_list(overrides, "$.parameters", nonempty=False)):
        where = f"$.parameters[{i}]"
        item = _object(item, where, ("node", "path", "low", "high", "limit_low", "limit_high"))
        key = (_string(_need(item, "node", where), f"{where}.node"),
               _string(_need(item, "path", where), f"{where}.path"))
        if key not in exposed:
            raise FormatError(where, f"{key[0]}:{key[1]} is not an exposed parameter of the "
                                     f"controller; it exposes "
                                     f"{', '.join(f'{n}:{p}' for n, p in exposed)}")
        changed[key] = {name: _number(item[name], f"{where}.{name}")
                        for name in ("low", "high", "limit_low", "limit_high") if name in item}
        changed[key]["_where"] = where
    result = []
    for key, exposed_parameter in exposed.items():
        values = dict(low=exposed_parameter.low, high=exposed_parameter.high)
        values.update(changed.get(key, {}))
        where = values.pop("_where", "$.controller")
        parameter = Parameter(key[0], key[1], **values)
        if not (parameter.limit_low <= parameter.low < parameter.high <= parameter.limit_high):
            raise FormatError(where, f"{key[0]}:{key[1]}: need limit_low <= low < high <= "
                                     f"limit_high, got {parameter}")
        result.append(parameter)
    return tuple(result)
