"""The search spec: which controller, which parameters, what counts as success, how long.

A JSON file, validated field by field; every problem is a node_tree FormatError whose `path`
is the JSON path (`$.objective.range[1]`), so the CLI and Blender can point at the mistake.
The checks are node_tree.checked's, in the spec's own words (`_READ`).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...node_tree.checked import Reader, dotted, first_duplicate, object_pairs
from ...node_tree.errors import FormatError, NodeTreeError
from ...node_tree.graph import Graph
from ...node_tree.json_format import loads as load_graph_text
from ...node_tree.text import excerpt

DESCRIPTOR_PREFIXES = ("max_height:", "final_height:")
KERNELS = ("gaussian", "thin_plate")
_TOP = ("version", "controller", "parameters", "cost", "objective", "networks", "search")
_SEARCH = ("budget", "seed", "rollout_seconds", "tries_before_growth", "growth", "k", "batch",
           "round_spread", "kernel", "smoothing", "discovery_successes")
_PARAMETER = ("node", "path", "low", "high", "limit_low", "limit_high")
LARGEST_INTEGER = 2**63 - 1  # budgets, seeds, counts: what numpy and the archive carry
# a rollout is simulated tick by tick in one worker: an hour is far beyond any useful rollout,
# and the tick count of 1e308 s overflows
MAX_ROLLOUT_SECONDS = 3600.0
# the spec's words for node_tree.checked's checks (its paths join names with a dot)
_READ = Reader(FormatError, {
    "object": "expected an object, got {type}",
    "duplicate": "this key is given twice in the same object",
    "missing": "missing required field {name}",
    "unknown": "unknown field; expected one of {fields}",
    "array": "expected a {nonempty}array, got {value}",
    "empty": "expected a non-empty array, got {value}",
    "number": "expected a finite number, got {value}",
    "at_least": "must be at least {minimum:g}, got {value}",
    "at_most": "must be at most {maximum:g}, got {value}",
    "integer": "expected an integer, got {value}",
    "integer_at_least": "must be at least {minimum}, got {value}",
    "integer_at_most": "must be at most 2**63 - 1, got {value}",  # LARGEST_INTEGER
    "string": "expected a non-empty string, got {value}",
    "empty_string": "expected a non-empty string, got {value}",
    "choice": "expected one of {choices}, got {value}",
}, join=dotted)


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


def _required_string(data: dict, key: str, path: str) -> str:
    """The field `key` of the object at `path`, which must be there: a non-empty string."""
    return _READ.string(_READ.required(data, key, path), f"{path}.{key}", nonempty=True)


def _integer(value: object, path: str, minimum: int) -> int:
    """A whole number from `minimum` to what numpy and the archive carry."""
    return _READ.integer(value, path, minimum, LARGEST_INTEGER)


def _utf8(raw: bytes, path: str, file: Path) -> str:
    """The text of a file's bytes; not UTF-8 is a FormatError with the byte offset."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise FormatError(path, f"{file} is not UTF-8 text (byte offset {error.start})") \
            from None


def _read_text(relative: str, base: Path, path: str) -> tuple[str, Graph]:
    """A controller or network file's text and graph; its own errors keep their paths."""
    try:
        file = (base / relative).resolve()
        raw = file.read_bytes()
    except OSError as error:
        raise FormatError(path, f"cannot read {base / relative}: {error.strerror or error}") \
            from None
    except (UnicodeEncodeError, ValueError) as error:  # a lone surrogate, a NUL in the name
        raise FormatError(path, f"not a usable file name {excerpt(relative)}: {error}") from None
    text = _utf8(raw, path, file)
    try:
        graph = load_graph_text(text)
    except FormatError as error:
        raise FormatError(f"{path}<{relative}>{error.path[1:]}", str(error)) from None
    except NodeTreeError as error:
        raise FormatError(path, f"{relative}: {error}") from None
    return text, graph


def _results(graph: Graph) -> set[str]:
    """The names of a graph's Result nodes (what a cost or objective may name)."""
    return {node.properties.get("name", "cost") for node in graph.nodes if node.kind == "Result"}


def parse_spec_text(raw: bytes | str, where: str = "spec") -> object:
    """Spec JSON as data; bytes that are not UTF-8, bad JSON, nesting too deep for Python,
    huge integers and duplicate keys are FormatErrors (the spec's meaning must be what the
    user sees in the file, not the last of two keys)."""
    text = _utf8(raw, "$", Path(where)) if isinstance(raw, bytes) else raw
    try:
        data = json.loads(text, object_pairs_hook=object_pairs)
    except json.JSONDecodeError as error:
        raise FormatError("$", f"invalid JSON at line {error.lineno}: {error.msg}") from None
    except RecursionError:
        raise FormatError("$", "invalid JSON: nested too deeply") from None
    except ValueError as error:  # an integer of more digits than Python converts
        raise FormatError("$", f"invalid JSON: {excerpt(str(error))}") from None
    try:
        duplicate = first_duplicate(data, join=dotted)
    except RecursionError:
        raise FormatError("$", "invalid JSON: nested too deeply") from None
    if duplicate is not None:
        _READ.say("duplicate", duplicate)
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
    top = _READ.some_fields(data, "$", _TOP)
    version = top.get("version", 1)
    if isinstance(version, bool) or version != 1:
        raise FormatError("$.version", f"unsupported version {excerpt(version)}; expected 1")
    controller_text, graph = _read_text(_required_string(top, "controller", "$"), base,
                                        "$.controller")
    results = _results(graph)
    network_texts = []
    for i, item in enumerate(_READ.array(top.get("networks", []), "$.networks")):
        where = f"$.networks[{i}]"
        text, extra = _read_text(_READ.string(item, where, nonempty=True), base, where)
        network_texts.append(text)
        results |= _results(extra)
    if not graph.exposed:
        raise FormatError("$.controller", "the controller exposes no parameters")
    parameters = _parameters(graph, top.get("parameters", []))
    cost = _READ.some_fields(_READ.required(top, "cost", "$"), "$.cost", ("result", "max"))
    cost_name = _required_string(cost, "result", "$.cost")
    if cost_name not in results:
        raise FormatError("$.cost.result", f"no Result node named '{cost_name}'; the networks "
                                           f"have {sorted(results) or 'none'}")
    # a cost is an effort or an error: a negative maximum is a typo that no rollout can meet
    max_cost = _READ.number(cost["max"], "$.cost.max", minimum=0.0) if "max" in cost \
        else math.inf
    objective = _READ.some_fields(_READ.required(top, "objective", "$"), "$.objective",
                                  ("names", "range", "tolerance"))
    names = _READ.array(_READ.required(objective, "names", "$.objective"), "$.objective.names",
                        nonempty=True)
    for i, name in enumerate(names):
        _READ.string(name, f"$.objective.names[{i}]", nonempty=True)
        if name not in results and not name.startswith(DESCRIPTOR_PREFIXES):
            raise FormatError(f"$.objective.names[{i}]",
                              f"'{name}' is neither a Result node ({sorted(results)}) nor a "
                              f"descriptor ({', '.join(p + 'BODY' for p in DESCRIPTOR_PREFIXES)})")
    ranges = _READ.array(_READ.required(objective, "range", "$.objective"), "$.objective.range",
                         nonempty=True)
    if len(ranges) != len(names):
        raise FormatError("$.objective.range", f"expected {len(names)} [low, high] pairs, one "
                                               f"per objective name, got {len(ranges)}")
    objective_range = []
    for i, pair in enumerate(ranges):
        where = f"$.objective.range[{i}]"
        if not isinstance(pair, list) or len(pair) != 2:
            raise FormatError(where, f"expected [low, high], got {excerpt(pair)}")
        low, high = (_READ.number(v, f"{where}[{j}]") for j, v in enumerate(pair))
        if low >= high:
            raise FormatError(where, f"low {low} must be below high {high}")
        objective_range.append((low, high))
    tolerance = _READ.number(_READ.required(objective, "tolerance", "$.objective"),
                             "$.objective.tolerance", positive=True)
    search = _READ.some_fields(top.get("search", {}), "$.search", _SEARCH)
    options: dict[str, Any] = {}
    for key, reader in (
            ("budget", lambda v, p: _integer(v, p, 1)),
            ("seed", lambda v, p: _integer(v, p, 0)),
            ("rollout_seconds",
             lambda v, p: _READ.number(v, p, positive=True, maximum=MAX_ROLLOUT_SECONDS)),
            ("tries_before_growth", lambda v, p: _integer(v, p, 1)),
            ("growth", lambda v, p: _READ.number(v, p, positive=True)),
            ("k", lambda v, p: _integer(v, p, 1)),
            ("batch", lambda v, p: _integer(v, p, 1)),
            ("round_spread", lambda v, p: _READ.number(v, p, positive=True)),
            ("smoothing", lambda v, p: _READ.number(v, p, minimum=0.0)),
            ("discovery_successes", lambda v, p: _integer(v, p, 0))):
        if key in search:
            options[key] = reader(search[key], f"$.search.{key}")
    if "kernel" in search:
        options["kernel"] = _READ.choice(search["kernel"], "$.search.kernel", KERNELS)
    return SearchSpec(controller_text=controller_text, parameters=parameters,
                      objective_names=tuple(names), objective_range=tuple(objective_range),
                      tolerance=tolerance, cost_name=cost_name, max_cost=max_cost,
                      network_texts=tuple(network_texts), source=top, **options)


def _parameters(graph: Graph, overrides: object) -> tuple[Parameter, ...]:
    """The controller's exposed parameters, in its order, with the spec's overrides applied."""
    exposed = {(p.node, p.path): p for p in graph.exposed}
    changed: dict[tuple[str, str], dict] = {}
    for i, item in enumerate(_READ.array(overrides, "$.parameters")):
        where = f"$.parameters[{i}]"
        item = _READ.some_fields(item, where, _PARAMETER)
        key = (_required_string(item, "node", where), _required_string(item, "path", where))
        if key in changed:
            raise FormatError(where, f"{key[0]}:{key[1]} is given twice; the first is at "
                                     f"{changed[key]['_where']}")
        if key not in exposed:
            raise FormatError(where, f"{key[0]}:{key[1]} is not an exposed parameter of the "
                                     f"controller; it exposes "
                                     f"{', '.join(f'{n}:{p}' for n, p in exposed)}")
        changed[key] = {name: _READ.number(item[name], f"{where}.{name}")
                        for name in ("low", "high", "limit_low", "limit_high") if name in item}
        changed[key]["_where"] = where
    result = []
    for key, exposed_parameter in exposed.items():
        values: dict[str, Any] = dict(low=exposed_parameter.low, high=exposed_parameter.high)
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
