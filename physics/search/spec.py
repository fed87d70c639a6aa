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
from node_tree.text import excerpt

DESCRIPTOR_PREFIXES = ("max_height:", "final_height:")
KERNELS = ("gaussian", "thin_plate")
_TOP = ("version", "controller", "parameters", "cost", "objective", "networks", "search")
_SEARCH = ("budget", "seed", "rollout_seconds", "tries_before_growth", "growth", "k", "batch",
           "round_spread", "kernel", "smoothing", "discovery_successes")
LARGEST_INTEGER = 2**63 - 1  # budgets, seeds, counts: what numpy and the archive carry
# a rollout is simulated tick by tick in one worker: an hour is far beyond any useful rollout,
# and the tick count of 1e308 s overflows
MAX_ROLLOUT_SECONDS = 3600.0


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
            minimum: float | None = None, maximum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise FormatError(path, f"expected a finite number, got {excerpt(value)}")
    try:
        number = float(value)  # an integer like 10**400 has no float
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise FormatError(path, f"expected a finite number, got {excerpt(value)}")
    if positive and number <= 0:
        raise FormatError(path, f"must be positive, got {excerpt(value)}")
    if minimum is not None and number < minimum:
        raise FormatError(path, f"must be at least {minimum:g}, got {excerpt(value)}")
    if maximum is not None and number > maximum:
        raise FormatError(path, f"must be at most {maximum:g}, got {excerpt(value)}")
    return number


def _integer(value: object, path: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise FormatError(path, f"expected an integer, got {excerpt(value)}")
    if value < minimum:
        raise FormatError(path, f"must be at least {minimum}, got {excerpt(value)}")
    if value > LARGEST_INTEGER:
        raise FormatError(path, f"must be at most 2**63 - 1, got {excerpt(value)}")
    return value


def _string(value: object, path: str) -> str:
    if not isinstance(value, str) or not value:
        raise FormatError(path, f"expected a non-empty string, got {excerpt(value)}")
    return value


def _list(value: object, path: str, nonempty: bool = True) -> list:
    if not isinstance(value, list) or (nonempty and not value):
        raise FormatError(path, f"expected a {'non-empty ' if nonempty else ''}array, "
                                f"got {excerpt(value)}")
    return value


def _utf8(raw: bytes, path: str, file: Path) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise FormatError(path, f"{file} is not UTF-8 text (byte offset {error.start})") \
            from None


def _read_text(relative: str, base: Path, path: str) -> tuple:
    file = (base / relative).resolve()
    try:
        text = _utf8(file.read_bytes(), path, file)
    except OSError as error:
        raise FormatError(path, f"cannot read {file}: {error.strerror or error}") from None
    try:
        graph = load_graph_text(text)
    except FormatError as error:
        raise FormatError(f"{path}<{relative}>{error.path[1:]}", str(error)) from None
    except NodeTreeError as error:
        raise FormatError(path, f"{relative}: {error}") from None
    return text, graph


def _results(graph) -> set[str]:
    return {node.properties.get("name", "cost") for node in graph.nodes if node.kind == "Result"}


class _Object(dict):
    """A JSON object as parsed, remembering the first key it was given twice."""

    duplicate: str | None = None


def _object_pairs(pairs: list[tuple[str, object]]) -> _Object:
    result = _Object()
    for key, value in pairs:
        if key in result and result.duplicate is None:
            result.duplicate = key
        result[key] = value
    return result


def _first_duplicate(value: object, path: str = "$") -> str | None:
    """The JSON path of the first key given twice in one object (JSON keeps only the last)."""
    if isinstance(value, _Object):
        if value.duplicate is not None:
            return f"{path}.{value.duplicate}"
        items = value.items()
    elif isinstance(value, list):
        items = ((f"[{i}]", item) for i, item in enumerate(value))
    else:
        return None
    for key, item in items:
        found = _first_duplicate(item, f"{path}{key}" if key.startswith("[") else
                                 f"{path}.{key}")
        if found is not None:
            return found
    return None


def parse_spec_text(raw: bytes | str, where: str = "spec") -> object:
    """Spec JSON as data; bytes that are not UTF-8, bad JSON, nesting too deep for Python,
    huge integers and duplicate keys are FormatErrors (the spec's meaning must be what the
    user sees in the file, not the last of two keys)."""
    text = _utf8(raw, "$", Path(where)) if isinstance(raw, bytes) else raw
    try:
        data = json.loads(text, object_pairs_hook=_object_pairs)
    except json.JSONDecodeError as error:
        raise FormatError("$", f"invalid JSON at line {error.lineno}: {error.msg}") from None
    except RecursionError:
        raise FormatError("$", "invalid JSON: nested too deeply") from None
    except ValueError as error:  # an integer of more digits than Python converts
        raise FormatError("$", f"invalid JSON: {excerpt(str(error))}") from None
    try:
        duplicate = _first_duplicate(data)
    except RecursionError:
        raise FormatError("$", "invalid JSON: nested too deeply") from None
    if duplicate is not None:
        raise FormatError(duplicate, "this key is given twice in the same object")
    return data


def load_spec(path: str | Path) -> SearchSpec:
    """Read and validate a spec file; paths inside it are relative to the file."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise FormatError("$", f"cannot read {path}: {error.strerror or error}") from None
    return spec_from_dict(parse_spec_text(raw, str(path)), path.parent)


def spec_from_dict(data: object, base: str | Path = ".") -> SearchSpec:
    """Validate parsed spec data (see load_spec)."""
    base = Path(base)
    top = _object(data, "$", _TOP)
    version = top.get("version", 1)
    if isinstance(version, bool) or version != 1:
        raise FormatError("$.version", f"unsupported version {excerpt(version)}; expected 1")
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
    # a cost is an effort or an error: a negative maximum is a typo that no rollout can meet
    max_cost = _number(cost["max"], "$.cost.max", minimum=0.0) if "max" in cost else math.inf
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
            raise FormatError(where, f"expected [low, high], got {excerpt(pair)}")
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
            ("rollout_seconds",
             lambda v, p: _number(v, p, positive=True, maximum=MAX_ROLLOUT_SECONDS)),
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
                                                 f"got {excerpt(search['kernel'])}")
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
        if key in changed:
            raise FormatError(where, f"{key[0]}:{key[1]} is given twice; the first is at "
                                     f"{changed[key]['_where']}")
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
        if not math.isfinite(parameter.high - parameter.low):
            raise FormatError(where, f"{key[0]}:{key[1]}: the range [{parameter.low:g}, "
                                     f"{parameter.high:g}] is too wide to sample")
        result.append(parameter)
    return tuple(result)
