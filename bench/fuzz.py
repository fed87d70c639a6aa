"""Property-based fuzzing of every input kind of issue 15: bad input is a clean, typed error
that says where, and no failing operation loses data.

Hypothesis draws structured mutations of real files (the shipped controllers and search specs,
an archive written by a real tiny search, the CMU walk BVH, dm_control's humanoid.xml, a hand
data set and network, a joint map) and command-line argument lists, and each mutant is fed to
the project's own entry points:

  controller  node_tree.json_format.load -> compile_graph -> 0.5 s on the default humanoid,
              then json_format.save over an existing file (sometimes under a failing write)
  spec        physics.search.load_spec, then a short rollout of the accepted spec
  archive     physics.search.Archive.read and run_search(resume=True) (a replay, in-process)
  bvh         motionnet_addon.mocap.retarget.import_bvh (Blender's own importer), then retarget
  mjcf        physics.mjcf_import.import_mjcf, then a Simulation of the character for 0.1 s
  dataset     handnet.dataset.Dataset.load / labels / targets, Dataset.save over a file
  network     handnet.mlp.TwoLayerPerceptron.load / predict, .save over a file
  jointmap    robot.joint_map.JointMap.load / to_ticks / to_angles, .save over a file
  cli         `python -m motionnet ...` as subprocesses, and cli.main(argv) in-process

Every input is classified: accepted, typed error (an instance of the project's error bases),
untyped error (anything else), typed error without location (the message names no JSON path,
file, line, node, joint or argument: see `Location`), hang (the per-input time limit), data
lost (a save over an existing file that failed left it changed, or a save left a temporary
file behind, or an archive resume dropped whole lines). "A failing save" is made real with
RLIMIT_FSIZE: the write hits EFBIG part-way, as on a full disk.

Prints `name: value` lines: inputs_tried, accepted, typed_errors, untyped_errors,
errors_without_location, hangs, data_lost, then the same per kind (`controller_inputs`, ...),
and seconds. `--report PATH` writes the first failing examples of each kind (and the distinct
failures, grouped by exception type and raising line) with their inputs saved beside it in
PATH.inputs/. Exit code 0 (a report) unless `--check`: then 1 when any of untyped_errors,
errors_without_location, hangs or data_lost is non-zero.

    .venv/bin/python bench/fuzz.py                      # >= 5,000 inputs, about 15-25 min
    .venv/bin/python bench/fuzz.py --profile small -v   # a few hundred inputs
    .venv/bin/python bench/fuzz.py --kinds controller,jointmap --examples-per-kind 50 --seed 3
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import io
import json
import math
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from hypothesis import HealthCheck, Phase, given, settings  # noqa: E402
from hypothesis import seed as hypothesis_seed  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

CONTROLLERS = ROOT / "controllers"
BVH_FILE = Path("/work/shared/realdata/bvh/cmu_131_01_walk.bvh")
PYTHON = sys.executable

# inputs per kind: the default profile gives >= 5,000 in all; "small" is the test's
PROFILES = {
    "full": {"controller": 1800, "spec": 450, "archive": 500, "bvh": 300, "mjcf": 450,
             "dataset": 400, "network": 300, "jointmap": 600, "cli": 150, "cli_inproc": 150},
    "small": {"controller": 90, "spec": 30, "archive": 30, "bvh": 15, "mjcf": 25,
              "dataset": 25, "network": 20, "jointmap": 40, "cli": 4, "cli_inproc": 15},
}
KINDS = tuple(PROFILES["full"])
# a subprocess starts Blender; a valid take bakes and saves
TIME_LIMIT = {"cli": 120.0, "cli_inproc": 60.0}
DEFAULT_TIME_LIMIT = 20.0


# -- the project's typed errors ---------------------------------------------------------------
def typed_bases() -> tuple[type, ...]:
    from motionnet.handnet.errors import HandNetError
    from motionnet.motionnet_addon.errors import MotionNetError
    from motionnet.node_tree.errors import NodeTreeError
    from motionnet.physics.errors import PhysicsError
    from motionnet.robot.errors import RobotError

    return (NodeTreeError, PhysicsError, RobotError, HandNetError, MotionNetError)


class Hang(BaseException):  # noqa: N818 - BaseException: a blanket `except Exception` keeps out
    """The per-input time limit passed."""


# -- outcomes ---------------------------------------------------------------------------------
@dataclass
class Outcome:
    kind: str
    case: str  # a short description of the mutation, enough to rebuild the input
    result: str = "accepted"  # accepted | typed | untyped | hang
    located: bool = True
    lost: list[str] = field(default_factory=list)
    left: list[str] = field(default_factory=list)  # e.g. objects an import left in the file
    error_type: str = ""
    message: str = ""
    where: str = ""  # innermost project frame that raised (file:line), else the innermost
    stage: str = ""
    data: bytes | None = None  # the input, saved beside the report for failures
    data_name: str = "input"

    @property
    def failing(self) -> bool:
        return self.result in ("untyped", "hang") or not self.located or bool(self.lost) \
            or bool(self.left)


def _where(error: BaseException) -> str:
    frames = traceback.extract_tb(error.__traceback__)
    project = [f for f in frames if f.filename.startswith(str(ROOT))
               and "/.venv/" not in f.filename and not f.filename.endswith("bench/fuzz.py")]
    frame = (project or frames or [None])[-1]
    if frame is None:
        return "?"
    name = frame.filename
    name = os.path.relpath(name, ROOT) if name.startswith(str(ROOT)) else name
    inner = frames[-1]
    inner_name = os.path.relpath(inner.filename, ROOT) if inner.filename.startswith(str(ROOT)) \
        else inner.filename
    text = f"{name}:{frame.lineno}"
    if inner is not frame:
        text += f" (raised in {inner_name}:{inner.lineno})"
    return text


def _short(text: str, limit: int = 300) -> str:
    text = text.encode("ascii", "backslashreplace").decode("ascii")
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} chars)"


class Alarm:
    """signal.setitimer watchdog raising Hang inside the input's own code."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds

    def __enter__(self):
        self.previous = signal.signal(signal.SIGALRM, self._fire)
        signal.setitimer(signal.ITIMER_REAL, self.seconds)
        return self

    @staticmethod
    def _fire(signum, frame):
        raise Hang()

    def __exit__(self, *exc):
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, self.previous)
        return False


@contextlib.contextmanager
def file_size_limit(limit: int | None):
    """Writes past `limit` bytes fail with EFBIG (a full disk, for this process only)."""
    if limit is None:
        yield
        return
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (max(0, limit), hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, previous)


@contextlib.contextmanager
def quiet():
    """Blender's importer and MuJoCo print to the C-level stdout/stderr: keep the figures clean."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    os.close(null)
    try:
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])


class Context:
    """What one input's run reports besides its error: stages, data losses."""

    def __init__(self, outcome: Outcome, folder: Path, bases: tuple[type, ...] = ()) -> None:
        self.outcome = outcome
        self.folder = folder
        self.bases = bases
        self.stage = "load"

    def run_and_save(self, main, save) -> None:
        """main(), then the save check whatever main did; the worse error is raised (an
        untyped error of the save before a typed error of main)."""
        first = None
        try:
            main()
        except Exception as error:  # noqa: BLE001 - re-raised below
            first = error
            first_stage = self.stage
        try:
            save()
        except Exception as error:  # noqa: BLE001 - re-raised below
            if first is None or (isinstance(first, self.bases)
                                 and not isinstance(error, self.bases)):
                raise
        if first is not None:
            self.stage = first_stage
            raise first

    def save_over(self, target: Path, save, reload=None, limit: int | None = None,
                  label: str = "save") -> None:
        """Run `save()` over the existing `target` (with writes failing past `limit` bytes):
        failed -> target byte-identical; done -> target loads back whole; never a leftover."""
        before = target.read_bytes()
        listing = set(os.listdir(target.parent))
        self.stage = label
        failed: BaseException | None = None
        try:
            with file_size_limit(limit):
                save()
        except OSError as error:
            if limit is None:
                raise
            failed = error  # the write failure the fuzzer made
        except BaseException as error:
            failed = error
            self._check(target, before, listing, failed, reload, label)
            raise
        self._check(target, before, listing, failed, reload, label)

    def _check(self, target, before, listing, failed, reload, label) -> None:
        after = target.read_bytes() if target.exists() else None
        leftovers = sorted(set(os.listdir(target.parent)) - listing - {target.name})
        if leftovers:
            self.outcome.lost.append(f"{label}: left {leftovers} in the folder")
        if failed is not None:
            if after != before:
                size = "gone" if after is None else f"{len(after)} of {len(before)} bytes"
                self.outcome.lost.append(f"{label} failed ({type(failed).__name__}: "
                                         f"{_short(str(failed), 80)}) and the old file changed "
                                         f"({size})")
        elif after is None:
            self.outcome.lost.append(f"{label}: the file is gone")
        elif reload is not None:
            try:
                reload(target)
            except Exception as error:  # noqa: BLE001 - any failure means a torn file
                self.outcome.lost.append(f"{label} succeeded but the file does not load back: "
                                         f"{type(error).__name__}: {_short(str(error), 80)}")


class Location:
    """Does a typed error's message say where? Per kind, honestly: a JSON path ($...), a file
    name, a line, a node id, a channel, a joint/body name, a command-line argument."""

    _json_path = re.compile(r"\$[.\[<:]|\$(?=[: ]|$)")
    _line = re.compile(r"(line|:)\s*\d+", re.IGNORECASE)

    def __init__(self) -> None:
        from motionnet.node_tree.channels import CONTROL_CHANNELS, FEEDBACK_CHANNELS
        from motionnet.physics.humanoid import default_humanoid

        character = default_humanoid()
        self.channels = set(CONTROL_CHANNELS) | set(FEEDBACK_CHANNELS)
        self.bodies = {b.name for b in character.bodies}
        self.node_ids: set[str] = set()

    _offset = re.compile(r"(line|column|position|byte|offset) \d+")

    def controller(self, error: BaseException) -> bool:
        """A JSON path below the root (or the root with a line/offset, or a root-level
        problem), a node named by the error, a node id, channel or body quoted in it."""
        message = str(error)
        path = getattr(error, "path", None)
        if isinstance(path, str) and path.startswith("$"):
            if path != "$":
                return True
            # "$" is the root: a located problem of the document itself (not an object, a lone
            # surrogate, too deep), except the blanket wrapper, which names nothing
            if "cannot read the controller" in message:
                return bool(self._offset.search(message))
            return True
        if getattr(error, "nodes", ()) or "DOF '" in message:
            return True
        if self._json_path.search(message):
            return True
        quoted = self.node_ids | self.bodies
        if any(f"'{w}'" in message or f'"{w}"' in message for w in quoted if w):
            return True
        return any(re.search(rf"\b{re.escape(c)}\b", message) for c in self.channels)

    @staticmethod
    def file(message: str, path: Path | str) -> bool:
        name = Path(path).name
        return bool(name) and name in message


# -- JSON mutation ----------------------------------------------------------------------------
class Raw:
    """JSON text emitted verbatim (NaN, 1e400, "\\ud800", deep nesting, ...)."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:
        return f"Raw({_short(self.text, 60)})"


class Dup:
    """An object with a repeated key."""

    def __init__(self, pairs: list) -> None:
        self.pairs = pairs

    def __repr__(self) -> str:
        return f"Dup({[k for k, _ in self.pairs]})"


def emit(value) -> str:
    if isinstance(value, Raw):
        return value.text
    if isinstance(value, Dup):
        return "{" + ", ".join(f"{json.dumps(k)}: {emit(v)}" for k, v in value.pairs) + "}"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)}: {emit(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(emit(v) for v in value) + "]"
    return json.dumps(value, allow_nan=True, ensure_ascii=False)


def paths_of(value, prefix=()) -> list[tuple]:
    out = [prefix]
    if isinstance(value, dict):
        for key, item in value.items():
            out.extend(paths_of(item, (*prefix, key)))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            out.extend(paths_of(item, (*prefix, i)))
    return out


def get_at(value, path):
    for key in path:
        value = value[key]
    return value


def set_at(value, path, new):
    if not path:
        return new
    parent = get_at(value, path[:-1])
    parent[path[-1]] = new
    return value


def copy_json(value):
    if isinstance(value, dict):
        return {k: copy_json(v) for k, v in value.items()}
    if isinstance(value, list):
        return [copy_json(v) for v in value]
    return value


def path_text(path) -> str:
    return "$" + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path)


EXTREME_NUMBERS = [Raw("NaN"), Raw("Infinity"), Raw("-Infinity"), 1e300, -1e300, 5e-324,
                   -5e-324, Raw("1" + "0" * 400), Raw("-1" + "0" * 400), Raw("1e400"), 0, -1,
                   1e-300, 2 ** 63, 2 ** 64, -(2 ** 63) - 1, 1e308, -0.0, 4096, 3.5]
STRINGS = ["", "x" * 200_000, Raw('"\\ud800"'), Raw('"a\\udfffb"'), Raw('"\\u0000"'),
           "é漢字🙂", " ", "../../../etc/passwd", "/proc/x", "NaN", "1e400", "\n\t"]
WRONG_TYPES = [None, True, False, [], {}, [1, 2, 3], {"a": 1}, "1.0", 1, [[0, 1], [0, 1]],
               [None], ["a", "b"]]


def rarely(common, rare, one_in: int = 12):
    """`rare` for about one draw in `one_in` (hypothesis favours the simple branch of one_of)."""
    return st.integers(1, one_in).flatmap(lambda i: rare if i == 1 else common)


def deep(depth: int) -> Raw:
    return Raw("[" * depth + "]" * depth)


def json_values():
    """A value to put in place of another: extreme numbers, odd strings, wrong types."""
    return st.one_of(
        st.sampled_from(EXTREME_NUMBERS),
        st.sampled_from(STRINGS),
        st.sampled_from(WRONG_TYPES),
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(min_value=-(2 ** 70), max_value=2 ** 70),
        st.text(max_size=12),
        st.sampled_from([50, 1000, 100_000]).map(deep),
    )


@st.composite
def json_mutant(draw, base, max_ops: int = 3, byte_ops: bool = True, protect=()):
    """(bytes, description) of a structural mutation of the JSON document `base`."""
    doc = copy_json(base)
    notes = []
    for _ in range(draw(st.sampled_from([1, 1, 1, 2, max_ops]))):
        paths = [p for p in paths_of(doc) if not any(p[:len(q)] == q for q in protect)]
        # half the mutants keep each value's type (a number stays a number, ...), so they
        # pass the format checks and reach compiling, running and saving
        mode = draw(st.sampled_from(["numbers", "keep_type", "any"]))
        keep_type = mode != "any"
        if mode == "numbers":  # numeric leaves only: what passes loading and reaches running
            paths = [p for p in paths if isinstance(get_at(doc, p), int | float)
                     and not isinstance(get_at(doc, p), bool)] or paths
        elif keep_type:
            paths = [p for p in paths if isinstance(get_at(doc, p), int | float | str | list)
                     and not isinstance(get_at(doc, p), bool)] or paths
        path = draw(st.sampled_from(paths))
        target = get_at(doc, path) if path is not None else None
        op = draw(st.sampled_from(["replace", "replace", "replace", "numeric", "delete",
                                   "duplicate_key", "add_key", "list_edit", "wrap"]))
        if keep_type:
            op = "numeric" if isinstance(target, int | float) else \
                "string" if isinstance(target, str) else "list_edit"
        if op == "numeric" and isinstance(target, int | float) and not isinstance(target, bool):
            new = draw(st.one_of(
                st.sampled_from([target * 1e300, -target, target + 5e-324, target * 1e-300,
                                 target + 1e-9, 0.0, target * 10 ** 6]),
                st.sampled_from([v for v in EXTREME_NUMBERS if not isinstance(v, bool)]),
                st.floats(allow_nan=False, allow_infinity=False)))
            doc = set_at(doc, path, new)
            notes.append(f"{path_text(path)}={new!r}")
        elif op == "string" and isinstance(target, str):
            new = draw(st.one_of(st.sampled_from(STRINGS), st.text(max_size=8),
                                 st.just(target + "\u00e9"), st.just(target * 2)))
            doc = set_at(doc, path, new)
            notes.append(f"{path_text(path)}={new!r}")
        elif False:
            new = draw(st.sampled_from([target * 1e300, -target, target + 5e-324, target * 1e-300,
                                        target + 1e-9, 0.0, target * 10 ** 6]))
            doc = set_at(doc, path, new)
            notes.append(f"{path_text(path)}={new!r}")
        elif op == "delete" and path:
            parent = get_at(doc, path[:-1])
            if isinstance(parent, (dict, list)):
                del parent[path[-1]]
                notes.append(f"del {path_text(path)}")
        elif op == "duplicate_key" and isinstance(target, dict) and target:
            key = draw(st.sampled_from(sorted(target)))
            other = draw(json_values())
            pairs = list(target.items()) + [(key, other)]
            doc = set_at(doc, path, Dup(pairs))
            notes.append(f"dup {path_text(path)}.{key}={other!r}")
        elif op == "add_key" and isinstance(target, dict):
            key = draw(st.sampled_from(["unknown", "", "x" * 1000, "\u00e9", "id", "version"]))
            target[key] = draw(json_values())
            notes.append(f"add {path_text(path)}.{key!r}")
        elif op == "list_edit" and isinstance(target, list):
            edit = draw(st.sampled_from(["empty", "dup", "reverse", "append", "drop"]))
            if edit == "empty":
                target.clear()
            elif edit == "dup" and target:
                target.append(copy_json(target[draw(st.integers(0, len(target) - 1))]))
            elif edit == "reverse":
                target.reverse()
            elif edit == "drop" and target:
                del target[draw(st.integers(0, len(target) - 1))]
            else:
                target.append(draw(json_values()))
            notes.append(f"{edit} {path_text(path)}")
        elif op == "wrap":
            doc = set_at(doc, path, [target] if draw(st.booleans()) else {"value": target})
            notes.append(f"wrap {path_text(path)}")
        else:
            new = draw(json_values())
            doc = set_at(doc, path, new)
            notes.append(f"{path_text(path)}={new!r}")
    text = emit(doc).encode("utf-8", "surrogatepass")
    if byte_ops and draw(st.integers(0, 4)) == 0:
        text, note = draw(byte_mutant(text))
        notes.append(note)
    return text, "; ".join(_short(n, 120) for n in notes)


BAD_BYTES = [b"\xff", b"\xc3\x28", b"\xed\xa0\x80", b"\x00", b"\xfe\xff", b"\x80\x80\x80"]


@st.composite
def byte_mutant(draw, data: bytes):
    op = draw(st.sampled_from(["truncate", "insert", "flip", "cut", "bom", "empty"]))
    n = len(data)
    if op == "truncate":
        at = draw(st.integers(0, max(0, n - 1)))
        return data[:at], f"truncated at byte {at}"
    if op == "insert":
        at = draw(st.integers(0, n))
        bad = draw(st.sampled_from(BAD_BYTES))
        return data[:at] + bad + data[at:], f"inserted {bad!r} at byte {at}"
    if op == "flip" and n:
        at = draw(st.integers(0, n - 1))
        bit = draw(st.integers(0, 7))
        return data[:at] + bytes([data[at] ^ (1 << bit)]) + data[at + 1:], \
            f"flipped bit {bit} of byte {at}"
    if op == "cut" and n:
        at = draw(st.integers(0, n - 1))
        length = draw(st.integers(1, 64))
        return data[:at] + data[at + length:], f"cut {length} bytes at {at}"
    if op == "bom":
        return b"\xef\xbb\xbf" + data, "UTF-8 BOM prefix"
    return b"", "empty file"


# -- the kinds --------------------------------------------------------------------------------
class Kind:
    name = ""

    def __init__(self, fuzzer: Fuzzer) -> None:
        self.fuzzer = fuzzer
        self.location = fuzzer.location
        self.work = Path(tempfile.mkdtemp(prefix=f"fuzz_{self.name}_", dir=fuzzer.work))

    def strategy(self):
        raise NotImplementedError

    def run(self, case, ctx: Context) -> None:
        raise NotImplementedError

    def located(self, error: BaseException, case, ctx: Context) -> bool:
        raise NotImplementedError

    def describe(self, case) -> tuple[str, bytes | None, str]:
        return case[1], case[0], "input"


class ControllerKind(Kind):
    name = "controller"

    def __init__(self, fuzzer) -> None:
        super().__init__(fuzzer)
        from motionnet.node_tree import json_format

        self.json_format = json_format
        self.bases = {}
        for stem in ("standing", "walk", "jump", "reach", "search_demo"):
            path = CONTROLLERS / f"{stem}.json"
            self.bases[stem] = (path.read_bytes(), json.loads(path.read_text()))
            for node in self.bases[stem][1].get("nodes", []):
                self.location.node_ids.add(node.get("id", ""))

    def strategy(self):
        return st.sampled_from(sorted(self.bases)).flatmap(
            lambda stem: st.tuples(json_mutant(self.bases[stem][1]), st.just(stem),
                                   st.sampled_from([None, None, 0, 1, 100, 1000, 5000])))

    def describe(self, case):
        (data, note), stem, limit = case
        return f"{stem}.json: {note}" + (f"; save limit {limit} B" if limit is not None else ""), \
            data, f"{stem}.json"

    def run(self, case, ctx):
        from motionnet.node_tree.network import compile_graph
        from motionnet.physics.network_control import NetworkController
        from motionnet.physics.simulation import Simulation

        (data, _), stem, limit = case
        path = ctx.folder / f"{stem}.json"
        path.write_bytes(data)
        loaded = []

        def main() -> None:
            ctx.stage = "load"
            loaded.append(self.json_format.load(path))
            ctx.stage = "compile"
            network = compile_graph(loaded[0])
            ctx.stage = "run"
            sim = Simulation.default()
            sim.controller = NetworkController(sim, network)
            sim.run(0.5)

        def save() -> None:
            # the loaded graph saved over an existing controller file (as Export does); when
            # nothing loaded, the original graph under a failing write
            if not loaded and limit is None:
                return
            existing = ctx.folder / "existing.json"
            existing.write_bytes(self.bases[stem][0])
            graph = loaded[0] if loaded else self.json_format.loads(self.bases[stem][0])
            ctx.save_over(existing, lambda: self.json_format.save(graph, existing),
                          self.json_format.load, limit, "json_format.save")

        ctx.run_and_save(main, save)

    def located(self, error, case, ctx):
        return self.location.controller(error) or Location.file(str(error), f"{case[1]}.json")


class SpecKind(Kind):
    name = "spec"

    def __init__(self, fuzzer) -> None:
        super().__init__(fuzzer)
        self.bases = {stem: json.loads((CONTROLLERS / f"{stem}.json").read_text())
                      for stem in ("search_demo_spec", "jump_search_spec")}
        self.controllers = {stem: json.loads((CONTROLLERS / f"{stem}.json").read_text())
                            for stem in ("search_demo", "jump")}

    def strategy(self):
        spec = st.sampled_from(sorted(self.bases)).flatmap(
            lambda stem: st.tuples(st.just(stem), json_mutant(self.bases[stem])))
        controller = st.sampled_from(["search_demo", "jump"]).flatmap(
            lambda stem: st.tuples(st.just(stem), json_mutant(self.controllers[stem], 2)))
        path_cases = st.sampled_from(["missing", "folder", "/proc/x", "/dev/null"])
        return rarely(st.one_of(st.tuples(st.just("spec"), spec),
                                st.tuples(st.just("controller"), controller)),
                      st.tuples(st.just("path"), path_cases))

    def describe(self, case):
        what, detail = case
        if what == "spec":
            return f"{detail[0]}.json: {detail[1][1]}", detail[1][0], f"{detail[0]}.json"
        if what == "controller":
            return f"spec's controller {detail[0]}.json: {detail[1][1]}", detail[1][0], \
                f"{detail[0]}.json"
        return f"spec path: {detail}", None, ""

    def run(self, case, ctx):
        from motionnet.physics.search import load_spec
        from motionnet.physics.search.rollout import RolloutTask, run_rollout

        what, detail = case
        for stem in ("search_demo", "jump"):
            shutil.copy(CONTROLLERS / f"{stem}.json", ctx.folder / f"{stem}.json")
        path = ctx.folder / "search_demo_spec.json"
        path.write_text(json.dumps(self.bases["search_demo_spec"]))
        if what == "spec":
            path = ctx.folder / f"{detail[0]}.json"
            path.write_bytes(detail[1][0])
        elif what == "controller":
            (ctx.folder / f"{detail[0]}.json").write_bytes(detail[1][0])
            if detail[0] == "jump":
                path = ctx.folder / "jump_search_spec.json"
                path.write_text(json.dumps(self.bases["jump_search_spec"]))
        else:
            path = {"missing": ctx.folder / "missing_spec.json", "folder": ctx.folder,
                    "/proc/x": Path("/proc/x"), "/dev/null": Path("/dev/null")}[detail]
        ctx.path = path
        ctx.stage = "load_spec"
        spec = load_spec(path)
        ctx.stage = "rollout"
        seconds = spec.rollout_seconds
        if math.isfinite(seconds * 60.0):
            seconds = min(seconds, 0.25)  # only to keep the bench short
        parameters = tuple((p.low + p.high) / 2 for p in spec.parameters)
        run_rollout(RolloutTask(0, spec.controller_text, parameters, seconds,
                                spec.objective_names, spec.cost_name, spec.network_texts))

    def located(self, error, case, ctx):
        message = str(error)
        return (self.location.controller(error)
                or Location.file(message, getattr(ctx, "path", "")))


class SerialExecutor(concurrent.futures.Executor):
    """Rollouts in this process, one at a time (the archive's replay needs no workers)."""

    def submit(self, fn, /, *args, **kwargs):
        future = concurrent.futures.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as error:  # noqa: BLE001 - carried by the future, as a pool would
            future.set_exception(error)
        return future


class ArchiveKind(Kind):
    name = "archive"

    def __init__(self, fuzzer) -> None:
        super().__init__(fuzzer)
        from motionnet.physics.search import load_spec, run_search

        source = json.loads((CONTROLLERS / "search_demo_spec.json").read_text())
        source["search"].update(budget=10, rollout_seconds=0.3, batch=2, k=2,
                                tries_before_growth=2)
        self.spec_dir = self.work / "spec"
        self.spec_dir.mkdir()
        shutil.copy(CONTROLLERS / "search_demo.json", self.spec_dir / "search_demo.json")
        (self.spec_dir / "spec.json").write_text(json.dumps(source))
        self.spec = load_spec(self.spec_dir / "spec.json")
        archive = self.work / "real" / "archive.jsonl"
        archive.parent.mkdir()
        run_search(self.spec, archive, executor=SerialExecutor(), budget=10)  # a real search
        self.original = archive.read_bytes()
        self.lines = self.original.split(b"\n")[:-1]
        self.parsed = [json.loads(line) for line in self.lines]

    def strategy(self):
        count = len(self.lines)
        line_json = st.integers(0, count - 1).flatmap(
            lambda i: st.tuples(st.just(i), json_mutant(self.parsed[i], 2, byte_ops=False)))
        line_raw = st.tuples(st.integers(0, count - 1), st.sampled_from(
            [b"", b" ", b"[]", b"{}", b"null", b"garbage", b"\xff\xfe", b"\xed\xa0\x80",
             b'{"index": 1}', b"\t"]))
        structure = st.tuples(st.sampled_from(["blank_after", "duplicate", "swap", "delete",
                                               "crlf"]), st.integers(0, count - 1))
        return st.tuples(
            st.one_of(st.tuples(st.just("line_json"), line_json),
                      st.tuples(st.just("line_raw"), line_raw),
                      st.tuples(st.just("structure"), structure),
                      st.tuples(st.just("bytes"), byte_mutant(self.original))),
            st.sampled_from(["read", "resume", "resume"]))

    def mutate(self, case) -> tuple[bytes, str]:
        (what, detail), _ = case
        lines = list(self.lines)
        if what == "line_json":
            i, (text, note) = detail
            lines[i] = text
            return b"\n".join(lines) + b"\n", f"line {i + 1}: {note}"
        if what == "line_raw":
            i, raw = detail
            lines[i] = raw
            return b"\n".join(lines) + b"\n", f"line {i + 1} = {raw!r}"
        if what == "structure":
            op, i = detail
            if op == "blank_after":
                lines.insert(i + 1, b"")
            elif op == "duplicate":
                lines.insert(i, lines[i])
            elif op == "swap" and i + 1 < len(lines):
                lines[i], lines[i + 1] = lines[i + 1], lines[i]
            elif op == "delete":
                del lines[i]
            elif op == "crlf":
                return b"\r\n".join(lines) + b"\r\n", "CRLF line ends"
            return b"\n".join(lines) + b"\n", f"{op} line {i + 1}"
        data, note = detail
        return data, note

    def describe(self, case):
        data, note = self.mutate(case)
        return f"archive.jsonl ({case[1]}): {note}", data, "archive.jsonl"

    def run(self, case, ctx):
        from motionnet.physics.search import Archive, run_search

        data, _ = self.mutate(case)
        path = ctx.folder / "archive.jsonl"
        path.write_bytes(data)
        ctx.path = path
        if case[1] == "read":
            ctx.stage = "Archive.read"
            records = Archive.read(path)
            for record in records:  # what the plot and play use
                np.asarray(record.parameters, dtype=float)
                np.asarray(record.objective, dtype=float)
            return
        ctx.stage = "resume"
        listing = set(os.listdir(ctx.folder))
        try:
            run_search(self.spec, path, resume=True, executor=SerialExecutor(),
                       budget=len(self.lines) - 1)
        except BaseException:
            if path.read_bytes() != data:
                ctx.outcome.lost.append("a failed resume changed the archive")
            raise
        finally:
            left = [n for n in set(os.listdir(ctx.folder)) - listing
                    if n.endswith((".partial", ".tmp"))]
            if left:
                ctx.outcome.lost.append(f"the resume left {sorted(left)}")
        # a resume may cut a torn tail (no newline) or append; no whole line may go
        whole = Counter(line for line in data.split(b"\n")[:-1] if line.strip())
        missing = whole - Counter(path.read_bytes().split(b"\n"))
        if missing:
            ctx.outcome.lost.append(f"the resume dropped {sum(missing.values())} whole line(s) "
                                    f"of {sum(whole.values())}")

    def located(self, error, case, ctx):
        message = str(error)
        return bool(re.search(r"archive\.jsonl:\d+", message)) or \
            bool(re.search(r"line \d+", message))


class BvhKind(Kind):
    name = "bvh"

    def __init__(self, fuzzer) -> None:
        super().__init__(fuzzer)
        import bpy
        from motionnet import motionnet_addon
        from motionnet.motionnet_addon.mocap import retarget as mocap
        from motionnet.physics import mocap as pure_mocap
        from motionnet.physics.humanoid import default_humanoid

        # registered already when run inside tests/blender's session (its conftest registers)
        registered = hasattr(bpy.types, "MOTIONNET_OT_simulate")
        if not registered and not getattr(fuzzer, "_registered", False):
            motionnet_addon.register()
            fuzzer._registered = True
        self.bpy, self.mocap, self.pure_mocap = bpy, mocap, pure_mocap
        text = BVH_FILE.read_text()
        head, motion = text.split("MOTION\n", 1)
        rows = motion.splitlines()
        frames = 24
        self.base = head + "MOTION\n" + f"Frames: {frames}\n" + rows[1] + "\n" + \
            "\n".join(rows[2:2 + frames]) + "\n"
        self.base_lines = self.base.split("\n")
        base_path = self.work / "base.bvh"
        base_path.write_text(self.base)
        self.character = default_humanoid()
        self.retarget_map = None
        clip, _ = mocap.import_bvh(bpy.context, base_path)
        for _, mapping in pure_mocap.PRESETS.values():
            try:
                pure_mocap.check_map(mapping, clip, self.character)
            except Exception:  # noqa: BLE001 - that preset does not fit this file
                continue
            try:
                pure_mocap.retarget(clip, self.character, mapping,
                                    [b for b in mapping.values() if b != "pelvis"])
            except Exception as error:  # noqa: BLE001 - then the fuzz imports only
                print(f"bvh: retarget of the base clip fails ({error}); importing only",
                      file=sys.stderr)
                continue
            self.retarget_map = mapping
            break
        self.joint_names = set(re.findall(r"(?:ROOT|JOINT)\s+(\S+)", self.base))
        self.numbers = [(i, m.start(), m.end()) for i, line in enumerate(self.base_lines)
                        for m in re.finditer(r"-?\d+(\.\d+)?(e-?\d+)?", line)]

    def strategy(self):
        values = st.sampled_from(["nan", "inf", "-inf", "1e300", "-1e300", "5e-324", "1e-300",
                                  "1" + "0" * 400, "abc", "", "1.5", "0", "-1", "-0", "1e9",
                                  "é", "0x10", "1,5"])
        header_line = next(i for i, line in enumerate(self.base_lines) if line.startswith("Frames"))
        header = st.tuples(st.sampled_from([header_line, header_line + 1]), values)
        number = st.tuples(st.sampled_from(self.numbers), values)
        line_op = st.tuples(st.sampled_from(["delete", "duplicate", "empty", "chop"]),
                            st.integers(0, len(self.base_lines) - 1))
        keyword = st.tuples(st.sampled_from(["ROOT", "JOINT", "CHANNELS", "OFFSET", "End Site",
                                             "MOTION", "HIERARCHY", "{", "}"]),
                            st.sampled_from(["", "XYZ", "JOINT", "CHANNELS 99", "}", "{",
                                             "CHANNELS -1", "JOINT \u00e9\u6f22", "JOINT " +
                                             "j" * 5000]))
        return rarely(st.one_of(
            st.tuples(st.just("header"), header),
            st.tuples(st.just("number"), number),
            st.tuples(st.just("line"), line_op),
            st.tuples(st.just("keyword"), keyword),
            st.tuples(st.just("bytes"), byte_mutant(self.base.encode()))),
            st.tuples(st.just("path"), st.sampled_from(["missing", "folder", "/dev/null",
                                                        "/proc/x"])))

    def mutate(self, case) -> tuple[bytes | None, str]:
        what, detail = case
        lines = list(self.base_lines)
        if what == "header":
            i, value = detail
            label = "Frames:" if lines[i].startswith("Frames") else "Frame Time:"
            lines[i] = f"{label} {value}"
            note = f"line {i + 1}: '{label} {_short(value, 20)}'"
        elif what == "number":
            (i, start, end), value = detail
            lines[i] = lines[i][:start] + value + lines[i][end:]
            note = f"line {i + 1} col {start + 1}: {lines[i][start:end]!r} -> {_short(value, 20)!r}"
        elif what == "line":
            op, i = detail
            if op == "delete":
                del lines[i]
            elif op == "duplicate":
                lines.insert(i, lines[i])
            elif op == "empty":
                lines[i] = ""
            else:
                lines[i] = lines[i][: len(lines[i]) // 2]
            note = f"{op} line {i + 1}"
        elif what == "keyword":
            word, new = detail
            i = next((k for k, line in enumerate(lines) if line.strip().startswith(word)), 0)
            indent = lines[i][: len(lines[i]) - len(lines[i].lstrip())]
            lines[i] = indent + new + lines[i].strip()[len(word):]
            note = f"line {i + 1}: {word} -> {_short(new, 30)!r}"
        elif what == "bytes":
            return detail
        else:
            return None, f"path {detail}"
        return "\n".join(lines).encode("utf-8"), note

    def describe(self, case):
        data, note = self.mutate(case)
        return f"cmu_131_01_walk.bvh (24 frames): {note}", data, "walk.bvh"

    def run(self, case, ctx):
        bpy = self.bpy
        data, _ = self.mutate(case)
        if data is None:
            path = {"missing": ctx.folder / "missing.bvh", "folder": ctx.folder,
                    "/dev/null": Path("/dev/null"), "/proc/x": Path("/proc/x")}[case[1]]
        else:
            path = ctx.folder / "walk.bvh"
            path.write_bytes(data)
        ctx.path = path
        objects, actions = len(bpy.data.objects), len(bpy.data.actions)
        try:
            ctx.stage = "import_bvh"
            clip, _ = self.mocap.import_bvh(bpy.context, path)
            if self.retarget_map is not None:
                ctx.stage = "retarget"
                bodies = [b for b in self.retarget_map.values() if b != "pelvis"]
                self.pure_mocap.retarget(clip, self.character, self.retarget_map, bodies)
        finally:
            if (len(bpy.data.objects), len(bpy.data.actions)) != (objects, actions):
                ctx.outcome.left.append(
                    f"the import left {len(bpy.data.objects) - objects} object(s) and "
                    f"{len(bpy.data.actions) - actions} action(s) in the file")
                for obj in list(bpy.data.objects)[objects:]:
                    bpy.data.objects.remove(obj)

    def located(self, error, case, ctx):
        message = str(error)
        return Location.file(message, getattr(ctx, "path", "")) or \
            bool(re.search(r"line \d+", message)) or \
            any(re.search(rf"\b{re.escape(j)}\b", message) for j in self.joint_names)


class MjcfKind(Kind):
    name = "mjcf"

    def __init__(self, fuzzer) -> None:
        super().__init__(fuzzer)
        import dm_control

        suite = Path(dm_control.__file__).parent / "suite"
        self.base = (suite / "humanoid.xml").read_text()
        self.common = suite / "common"
        self.attributes = [(m.start(2), m.end(2), m.group(1))
                           for m in re.finditer(r'(\w+)="([^"]*)"', self.base)]
        self.lines = self.base.split("\n")
        self.names = set(re.findall(r'name="([^"]+)"', self.base))

    def strategy(self):
        values = st.sampled_from(["nan", "inf", "-inf", "1e300", "-1e300", "5e-324", "1e400",
                                  "-1", "0", "", "abc", "é漢", "1 2", "1 2 3 4 5 6 7 8",
                                  "slide", "free", "ball", "hinge", "weird", "0 0 0 0",
                                  "nan nan nan", "x" * 10_000, "true", "torso", "left_hip_x"])
        attribute = st.tuples(st.sampled_from(self.attributes), values)
        line_op = st.tuples(st.sampled_from(["delete", "duplicate", "chop"]),
                            st.integers(0, len(self.lines) - 1))
        nesting = st.sampled_from([5, 200, 5000])
        return st.one_of(
            st.tuples(st.just("attribute"), attribute),
            st.tuples(st.just("attribute2"), st.tuples(attribute, attribute)),
            st.tuples(st.just("line"), line_op),
            st.tuples(st.just("nesting"), nesting),
            st.tuples(st.just("bytes"), byte_mutant(self.base.encode())))

    def mutate(self, case) -> tuple[bytes, str]:
        what, detail = case
        if what in ("attribute", "attribute2"):
            changes = [detail] if what == "attribute" else sorted(
                {c[0][0]: c for c in detail}.values(), key=lambda c: -c[0][0])
            text, notes = self.base, []
            for (start, end, name), value in changes:
                text = text[:start] + value + text[end:]
                line = self.base[:start].count("\n") + 1
                notes.append(f"line {line}: {name}={_short(value, 20)!r}")
            return text.encode(), "; ".join(notes)
        if what == "line":
            op, i = detail
            lines = list(self.lines)
            if op == "delete":
                del lines[i]
            elif op == "duplicate":
                lines.insert(i, lines[i])
            else:
                lines[i] = lines[i][: len(lines[i]) // 2]
            return "\n".join(lines).encode(), f"{op} line {i + 1}"
        if what == "nesting":
            inner = "".join(f'<body name="n{k}">' for k in range(detail)) + \
                '<geom type="sphere" size="0.1"/>' + "</body>" * detail
            text = self.base.replace("<worldbody>", "<worldbody>" + inner, 1)
            return text.encode(), f"{detail} nested bodies"
        return detail

    def describe(self, case):
        data, note = self.mutate(case)
        return f"dm_control humanoid.xml: {note}", data, "humanoid.xml"

    def run(self, case, ctx):
        from motionnet.physics.mjcf_import import import_mjcf
        from motionnet.physics.simulation import Simulation

        data, _ = self.mutate(case)
        (ctx.folder / "common").symlink_to(self.common)
        path = ctx.folder / "humanoid.xml"
        path.write_bytes(data)
        ctx.path = path
        ctx.stage = "import_mjcf"
        result = import_mjcf(path)
        ctx.stage = "simulate"
        sim = Simulation(result.character)
        sim.run(0.1)

    def located(self, error, case, ctx):
        message = str(error)
        return Location.file(message, "humanoid.xml") or bool(re.search(r"line \d+", message)) \
            or any(f"'{n}'" in message for n in self.names)


def _npz_bytes(arrays: dict, compressed: bool) -> bytes:
    buffer = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buffer, **arrays)
    return buffer.getvalue()


class NpzKind(Kind):
    """A saved npz (data set or network) damaged at the byte or the array level."""

    compressed = True
    file_name = "file.npz"

    def save_over_base(self, ctx, case, loaded: list, base, loader, label: str) -> None:
        """Save what loaded (or the valid object) over a copy of the valid file, under the
        case's file-size limit: the old file must stay whole."""
        if loaded or case[1] is not None:
            existing = ctx.folder / "existing.npz"
            existing.write_bytes(self.base_bytes)
            source = loaded[0] if loaded else base
            ctx.save_over(existing, lambda: source.save(existing), loader, case[1], label)

    def base_arrays(self) -> dict:
        """The valid file's arrays, read once (copies are handed out): the mutants are made
        without reading an npz again, so the harness never fails where the product is judged
        (numpy 1.26 parses array headers with ast, which CPython 3.11 can leave in a state
        where a later parse raises SystemError)."""
        cached = getattr(self, "_base_arrays", None)
        if cached is None:
            with np.load(io.BytesIO(self.base_bytes), allow_pickle=False) as data:
                cached = self._base_arrays = {key: data[key] for key in data.files}
        return {key: value.copy() for key, value in cached.items()}

    def strategy(self):
        arrays = self.base_arrays()
        keys = sorted(arrays)
        header = json.loads(str(arrays["header"]))
        array_op = st.tuples(
            st.sampled_from([k for k in keys if k != "header"]),
            st.sampled_from(["nan", "inf", "huge", "drop_dim", "add_dim", "transpose", "empty",
                             "int8", "complex", "bool", "string", "uint16", "scalar",
                             "negative", "shorter"]))
        header_op = json_mutant(header, 2, byte_ops=True)
        header_raw = st.sampled_from(["int", "bytes", "array", "empty", "not_json"])
        return rarely(st.one_of(
            st.tuples(st.just("bytes"), byte_mutant(self.base_bytes)),
            st.tuples(st.just("array"), array_op),
            st.tuples(st.just("arrays"), st.tuples(array_op, array_op)),
            st.tuples(st.just("drop"), st.sampled_from(keys)),
            st.tuples(st.just("extra"), st.sampled_from(["extra", "meta", "__proto__"])),
            st.tuples(st.just("header"), header_op),
            st.tuples(st.just("header_raw"), header_raw)),
            st.tuples(st.just("path"), st.sampled_from(["missing", "folder", "/dev/null",
                                                        "/proc/x"])),
        ).flatmap(lambda c: st.tuples(st.just(c), st.sampled_from([None, None, 0, 100, 400])))

    @staticmethod
    def _array(value: np.ndarray, op: str) -> np.ndarray:
        if op == "nan":
            return np.full(value.shape, np.nan, dtype=value.dtype if value.dtype.kind == "f"
                           else np.float64)
        if op == "inf":
            return np.full(value.shape, np.inf)
        if op == "huge":
            return np.full(value.shape, 1e300)
        if op == "drop_dim":
            return value.reshape(-1) if value.ndim > 1 else value[:0]
        if op == "add_dim":
            return value[None]
        if op == "transpose":
            return value.T.copy()
        if op == "empty":
            return np.zeros((0,) + value.shape[1:], value.dtype)
        if op == "int8":
            return value.astype(np.int8)
        if op == "complex":
            return value.astype(np.complex128)
        if op == "bool":
            return value.astype(bool)
        if op == "string":
            return np.full(value.shape, "abc")
        if op == "uint16":
            return (value * 1000).astype(np.uint16)
        if op == "scalar":
            return np.array(3.0)
        if op == "negative":  # of numbers: a bool or text array (an earlier op) has no sign
            if value.dtype.kind not in "biufc":
                return value
            return -np.abs(value.astype(np.float64) if value.dtype.kind == "b" else value) - 5
        return value[:-1]

    def mutate(self, case) -> tuple[bytes | None, str]:
        (what, detail), _ = case
        arrays = self.base_arrays()
        if what == "bytes":
            return detail
        if what == "path":
            return None, f"path {detail}"
        if what == "array":
            key, op = detail
            arrays[key] = self._array(arrays[key], op)
            note = f"{key}: {op}"
        elif what == "arrays":
            notes = []
            for key, op in detail:
                arrays[key] = self._array(arrays[key], op)
                notes.append(f"{key}: {op}")
            note = "; ".join(notes)
        elif what == "drop":
            del arrays[detail]
            note = f"no {detail}"
        elif what == "extra":
            arrays[detail] = np.arange(3)
            note = f"extra array {detail}"
        elif what == "header":
            text, note = detail
            arrays["header"] = np.array(text.decode("utf-8", "surrogateescape"))
            note = f"header: {note}"
        else:
            arrays["header"] = {"int": np.array(7), "bytes": np.array(b"\xff\xfe"),
                                "array": np.array(["a", "b"]), "empty": np.array(""),
                                "not_json": np.array("{format")}[detail]
            note = f"header {detail}"
        return _npz_bytes(arrays, self.compressed), note

    def describe(self, case):
        data, note = self.mutate(case)
        limit = case[1]
        return f"{self.file_name}: {note}" + (f"; save limit {limit} B" if limit is not None
                                              else ""), data, self.file_name

    def path_for(self, case, ctx) -> Path:
        data, _ = self.mutate(case)
        if data is None:
            return {"missing": ctx.folder / "missing.npz", "folder": ctx.folder,
                    "/dev/null": Path("/dev/null"), "/proc/x": Path("/proc/x")}[case[0][1]]
        path = ctx.folder / self.file_name
        path.write_bytes(data)
        return path

    def located(self, error, case, ctx):
        return Location.file(str(error), getattr(ctx, "path", ""))


class DatasetKind(NpzKind):
    name = "dataset"
    file_name = "hands.npz"

    def __init__(self, fuzzer) -> None:
        super().__init__(fuzzer)
        from motionnet.handnet.dataset import Dataset

        self.Dataset = Dataset
        rng = np.random.default_rng(0)
        self.base_set = Dataset(rng.random((6, 8, 8), dtype=np.float32),
                                np.linspace(0.05, 0.95, 6), 3, {"source": "fuzz"},
                                rng.random((6, 4)))
        buffer = self.work / "base.npz"
        self.base_set.save(buffer)
        self.base_bytes = buffer.read_bytes()

    def run(self, case, ctx):
        path = self.path_for(case, ctx)
        ctx.path = path
        loaded = []

        def main() -> None:
            ctx.stage = "Dataset.load"
            loaded.append(self.Dataset.load(path))
            ctx.stage = "use"
            loaded[0].labels()
            loaded[0].targets("one_hot")
            loaded[0].targets("gaussian")

        ctx.run_and_save(main, lambda: self.save_over_base(ctx, case, loaded, self.base_set,
                                                           self.Dataset.load, "Dataset.save"))


class NetworkKind(NpzKind):
    name = "network"
    compressed = False
    file_name = "network.npz"

    def __init__(self, fuzzer) -> None:
        super().__init__(fuzzer)
        from motionnet.handnet.mlp import TwoLayerPerceptron

        self.Net = TwoLayerPerceptron
        self.base_net = TwoLayerPerceptron.create(16, 5, 3, seed=1, meta={"classes": 3})
        buffer = self.work / "base.npz"
        self.base_net.save(buffer)
        self.base_bytes = buffer.read_bytes()

    def run(self, case, ctx):
        path = self.path_for(case, ctx)
        ctx.path = path
        loaded = []

        def main() -> None:
            ctx.stage = "TwoLayerPerceptron.load"
            loaded.append(self.Net.load(path))
            ctx.stage = "predict"
            loaded[0].predict(np.zeros(loaded[0].inputs, np.float32))
            self.Net.load(path, inputs=16, outputs=3)

        ctx.run_and_save(main, lambda: self.save_over_base(ctx, case, loaded, self.base_net,
                                                           self.Net.load,
                                                           "TwoLayerPerceptron.save"))


class JointMapKind(Kind):
    name = "jointmap"

    def __init__(self, fuzzer) -> None:
        super().__init__(fuzzer)
        from motionnet.robot.emulator import default_joint_map
        from motionnet.robot.joint_map import JointMap

        self.JointMap = JointMap
        self.base_map = default_joint_map(6)
        path = self.work / "base.json"
        self.base_map.save(path)
        self.base_bytes = path.read_bytes()
        self.base = json.loads(self.base_bytes)

    def strategy(self):
        return st.tuples(rarely(json_mutant(self.base),
                                st.sampled_from(["missing", "folder", "/proc/x"])),
                         st.sampled_from([None, None, 0, 50, 500]))

    def describe(self, case):
        what, limit = case
        extra = f"; save limit {limit} B" if limit is not None else ""
        if isinstance(what, str):
            return f"joint map path {what}{extra}", None, ""
        return f"joint_map.json: {what[1]}{extra}", what[0], "joint_map.json"

    def run(self, case, ctx):
        what, limit = case
        if isinstance(what, str):
            path = {"missing": ctx.folder / "missing.json", "folder": ctx.folder,
                    "/proc/x": Path("/proc/x")}[what]
        else:
            path = ctx.folder / "joint_map.json"
            path.write_bytes(what[0])
        ctx.path = path
        loaded = []

        def main() -> None:
            ctx.stage = "JointMap.load"
            loaded.append(self.JointMap.load(path))
            ctx.stage = "use"
            conversion = loaded[0].to_ticks(np.zeros(len(loaded[0])))
            loaded[0].to_angles(conversion.ticks)
            loaded[0].to_ticks(np.full(len(loaded[0]), 1e6))

        def save() -> None:
            if loaded or limit is not None:
                existing = ctx.folder / "existing.json"
                existing.write_bytes(self.base_bytes)
                source = loaded[0] if loaded else self.base_map
                ctx.save_over(existing, lambda: source.save(existing), self.JointMap.load,
                              limit, "JointMap.save")

        ctx.run_and_save(main, save)

    def located(self, error, case, ctx):
        from motionnet.robot.errors import JointMapError

        message = str(error)
        if isinstance(error, JointMapError):
            return bool(error.path) or error.joint not in ("*", "?", "")
        return Location.file(message, getattr(ctx, "path", "")) or "joints[" in message


# -- the command line -------------------------------------------------------------------------
BAD_NUMBERS = ["-1", "0", "1e-9", "nan", "inf", "-inf", "abc", "", "1e300", "1" + "0" * 400,
               "0x10", "1,5", " "]


class CliKind(Kind):
    """`python -m motionnet ...` as a subprocess: exit 2 (usage) or 1 (failed run) with
    exactly one `error:` line on stderr and no traceback."""

    name = "cli"
    in_process = False

    def __init__(self, fuzzer) -> None:
        super().__init__(fuzzer)
        from motionnet.physics.search import ParameterisedController

        files = self.work / "files"
        files.mkdir()
        for stem in ("standing", "search_demo"):
            shutil.copy(CONTROLLERS / f"{stem}.json", files / f"{stem}.json")
        (files / "broken.json").write_text('{"schema_version": 2, "nodes": [')
        (files / "not_utf8.json").write_bytes(b'{"name": "\xff"}')
        bad_target = json.loads((CONTROLLERS / "standing.json").read_text())
        for node in bad_target["nodes"]:
            for target in node.get("properties", {}).get("targets", []) or []:
                if target.get("target"):
                    target["target"] = "no_such_joint"
        (files / "bad_target.json").write_text(json.dumps(bad_target))
        spec = json.loads((CONTROLLERS / "search_demo_spec.json").read_text())
        spec["search"].update(budget=2, rollout_seconds=0.2, batch=2, k=2)
        (files / "spec.json").write_text(json.dumps(spec))
        bad = dict(spec, search=dict(spec["search"], rollout_seconds=1e308))
        (files / "spec_overflow.json").write_text(json.dumps(bad))
        (files / "spec_deep.json").write_text("[" * 100_000 + "]" * 100_000)
        (files / "spec_bad_controller.json").write_text(json.dumps(dict(spec, controller="x.json")))
        controller = json.loads((CONTROLLERS / "search_demo.json").read_text())
        exposed = ParameterisedController(
            controller=controller,
            parameters=({"node": "hip apex", "path": "value", "limit_low": 0.0,
                         "limit_high": 1.4},
                        {"node": "knee apex", "path": "value", "limit_low": 0.0,
                         "limit_high": 1.6}),
            objective_names=("max_height:right_foot",), objective_range=((0.04, 0.14),),
            examples=(((0.05,), (0.3, 0.4)), ((0.09,), (0.6, 0.8)), ((0.13,), (0.9, 1.2))), k=2)
        exposed.save(files / "parameterised.json")
        data = json.loads((files / "parameterised.json").read_text())
        data["examples"] = "none"
        (files / "parameterised_bad.json").write_text(json.dumps(data))
        (files / "garbage.blend").write_bytes(b"BLENDER-v503" + os.urandom(256))
        (files / "folder").mkdir()
        (files / "existing_file").write_text("keep me\n")
        demo_blend = ROOT / "demo_out" / "demo.blend"
        if demo_blend.exists():
            shutil.copy(demo_blend, files / "demo.blend")
            data = (files / "demo.blend").read_bytes()
            (files / "truncated.blend").write_bytes(data[: len(data) // 3])
        self.files = files

    def strategy(self):
        f = str(self.files)
        paths_in = st.sampled_from([f"{f}/missing.json", f"{f}/folder", "/proc/x", "/dev/null",
                                    f"{f}/broken.json", f"{f}/not_utf8.json", ""])
        out = st.sampled_from(["@new", "/proc/x", f"{f}/existing_file", "/dev/null",
                               "/proc/x/y", f"{f}/folder", ""])
        number = st.sampled_from(BAD_NUMBERS + ["0.2"])
        push = st.sampled_from(["torso:100,0,0@0.05+0.05", "nobody:1,0,0@0.1+0.1",
                                "torso:nan,0,0@0.1+0.1", "torso:100,0,0@nan+0.2",
                                "torso:100,0,0@0.1+-1", "torso:1e400,0,0@0+1", "garbage",
                                "torso:1,2@0+1", ":@+"])
        take = st.tuples(
            st.just("take"),
            st.one_of(paths_in, st.sampled_from([f"{f}/standing.json", f"{f}/bad_target.json"])),
            st.one_of(st.just(None), st.tuples(st.just("--seconds"), number)),
            st.one_of(st.just(None), st.tuples(st.just("--push"), push)),
            st.one_of(st.just(None), st.tuples(st.just("--out"), out)),
            st.one_of(st.just(None), st.tuples(st.just("--render"),
                                               st.sampled_from(["abc", "5:1", "0:0:0", "1:2:3:4",
                                                                ":", "-5:-1"]))))
        export = st.tuples(
            st.just("export"),
            st.sampled_from([f"{f}/demo.blend", f"{f}/missing.blend", f"{f}/folder",
                             f"{f}/standing.json", f"{f}/garbage.blend", f"{f}/truncated.blend",
                             "/proc/x"]),
            st.one_of(st.just(None), st.tuples(st.just("--out"),
                                               st.sampled_from(["@new.json", "/proc/x/y.json",
                                                                f"{f}/folder", ""]))),
            st.one_of(st.just(None), st.tuples(st.just("--tree"),
                                               st.sampled_from(["nope", "", "\u00e9"]))))
        search = st.tuples(
            st.just("search"),
            st.one_of(paths_in, st.sampled_from([f"{f}/spec_overflow.json", f"{f}/spec_deep.json",
                                                 f"{f}/spec_bad_controller.json",
                                                 f"{f}/standing.json", f"{f}/spec.json"])),
            st.one_of(st.just(None), st.tuples(st.just("--budget"),
                                               st.sampled_from(["0", "-1", "abc", "1e3",
                                                                "1" + "0" * 30, "1"]))),
            st.one_of(st.just(None), st.tuples(st.just("--workers"),
                                               st.sampled_from(["-1", "0", "abc", "1", "1e9"]))),
            st.one_of(st.just(None), st.tuples(st.just("--archive"), out)),
            st.one_of(st.just(None), st.tuples(st.just("--plot"),
                                               st.sampled_from(["/proc/x.png", "@new.png",
                                                                f"{f}/folder"]))))
        play = st.tuples(
            st.just("play"),
            st.one_of(paths_in, st.sampled_from([f"{f}/parameterised.json",
                                                 f"{f}/parameterised_bad.json",
                                                 f"{f}/standing.json"])),
            st.one_of(st.just(None), st.tuples(st.just("--objective"),
                                               st.sampled_from(["0.08", "nan", "abc", "", "1,2",
                                                                "1e300", "-5", "inf"]))),
            st.one_of(st.just(None), st.tuples(st.just("--seconds"), number)),
            st.one_of(st.just(None), st.tuples(st.just("--out"), out)))
        demo = st.tuples(
            st.just("demo"),
            st.one_of(st.just(None), st.tuples(st.just("--out"),
                                               st.sampled_from(["/proc/x", f"{f}/existing_file",
                                                                "/dev/null"]))),
            st.tuples(st.just("--frames"), st.sampled_from(["abc", "5:1", "0:0:0", "", "1:2:3:4",
                                                            "a:b"])))
        other = st.tuples(st.sampled_from(["", "nope", "--bogus", "take", "search", "play",
                                           "export", "-x", "\u00e9"]))
        return st.one_of(take, export, search, play, demo, other)

    def argv(self, case, ctx) -> list[str]:
        argv = []
        for item in case:
            if item is None:
                continue
            if isinstance(item, tuple):
                option, value = item
                if value.startswith("@"):
                    value = str(ctx.folder / value[1:]) if ctx else f"<tmp>/{value[1:]}"
                argv += [option, value]
            else:
                argv.append(item)
        return [a for a in argv if a != ""] if case[0] == "" else argv

    def describe(self, case):
        return "python -m motionnet " + " ".join(
            repr(a) if (not a or " " in a) else a for a in self.argv(case, None)), None, ""

    def run(self, case, ctx):
        argv = self.argv(case, ctx)
        ctx.argv = argv
        ctx.stage = "subprocess"
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        try:
            process = subprocess.run([PYTHON, "-m", "motionnet", *argv], cwd=ctx.folder,
                                     env=env, capture_output=True, timeout=self.fuzzer.limit(
                                         self.name) - 1, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            raise Hang() from None
        self.judge(process.returncode, process.stderr.decode("utf-8", "replace"), argv, ctx)

    def judge(self, code: int, stderr: str, argv: list[str], ctx) -> None:
        ctx.outcome.stage = "cli"
        lines = [line for line in stderr.splitlines() if "error:" in line]
        if code == 0:
            return
        summary = lines[-1] if lines else (stderr.strip().splitlines() or [""])[-1]
        ctx.outcome.error_type = f"exit {code}"
        ctx.outcome.message = _short(summary + (" [Traceback]" if "Traceback" in stderr else ""))
        if "Traceback" in stderr:
            tail = [line for line in stderr.splitlines() if line.startswith("  File ")]
            ctx.outcome.where = (tail[-1].strip() if tail else "") + " | " + \
                stderr.strip().splitlines()[-1][:200]
        if code not in (1, 2) or "Traceback" in stderr or len(lines) != 1:
            ctx.outcome.result = "untyped"
            if not ctx.outcome.where:
                ctx.outcome.where = f"{len(lines)} 'error:' lines"
            return
        ctx.outcome.result = "typed"
        line = lines[0]
        tokens = [a for a in argv if len(a) > 1] + ["argument", "--", "controller", "spec", "blend",
                                                    "parameterised", "objective", "frames",
                                                    "push", "command"]
        ctx.outcome.located = any(t in line for t in tokens)


class CliInProcessKind(CliKind):
    """cli.main(argv) in this process (SystemExit caught); only cases that fail before any
    heavy work is started are drawn, so a bug shows as an error, not as a long run."""

    name = "cli_inproc"

    def strategy(self):
        def cheap(case) -> bool:
            argv = self.argv(case, None)
            if not argv:
                return True
            if argv[0] == "search" and argv[1:2] and argv[1].endswith("/spec.json"):
                return False
            if argv[0] == "demo":
                return "--frames" in argv and argv[argv.index("--frames") + 1] not in ("",)
            return True
        return super().strategy().filter(cheap)

    def run(self, case, ctx):
        from motionnet.motionnet_addon.cli import main as cli

        argv = self.argv(case, ctx)
        ctx.argv = argv
        ctx.stage = "cli.main"
        stderr, stdout = io.StringIO(), io.StringIO()
        code = 0
        previous = os.getcwd()
        os.chdir(ctx.folder)
        try:
            with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(stdout):
                try:
                    code = cli.main(argv) or 0
                except SystemExit as exit_:
                    code = exit_.code if isinstance(exit_.code, int) else 1
        except Exception as error:  # noqa: BLE001 - escaping main is a traceback, typed or not
            ctx.outcome.result = "untyped"
            ctx.outcome.error_type = f"{type(error).__qualname__} escaped cli.main"
            ctx.outcome.message = _short(str(error))
            ctx.outcome.where = _where(error)
            ctx.outcome.stage = ctx.stage
            return
        finally:
            os.chdir(previous)
        self.judge(code, stderr.getvalue(), argv, ctx)


KIND_CLASSES = {cls.name: cls for cls in (ControllerKind, SpecKind, ArchiveKind, BvhKind,
                                          MjcfKind, DatasetKind, NetworkKind, JointMapKind,
                                          CliKind, CliInProcessKind)}


# -- the driver -------------------------------------------------------------------------------
class Fuzzer:
    def __init__(self, seed: int = 0, time_budget: float | None = None,
                 verbose: bool = False) -> None:
        self.seed = seed
        self.work = Path(tempfile.mkdtemp(prefix="motionnet_fuzz_"))
        self.location = Location()
        self.bases = typed_bases()
        self.outcomes: dict[str, list[Outcome]] = defaultdict(list)
        self.setup_errors: dict[str, str] = {}
        self.fuzzer_errors: Counter = Counter()
        self.started = time.perf_counter()
        self.deadline = None if time_budget is None else self.started + time_budget
        self.verbose = verbose

    def limit(self, kind: str) -> float:
        return TIME_LIMIT.get(kind, DEFAULT_TIME_LIMIT)

    def execute(self, kind: Kind, case) -> Outcome | None:
        if self.deadline is not None and time.perf_counter() > self.deadline:
            return None
        try:
            description, data, data_name = kind.describe(case)
        except Exception as error:  # noqa: BLE001 - a fuzzer bug, not a finding
            self.fuzzer_errors[kind.name] += 1
            if self.fuzzer_errors[kind.name] <= 3:
                print(f"fuzzer: cannot build a {kind.name} input: {type(error).__name__}: "
                      f"{error} at {_where(error)}", file=sys.stderr)
            return None
        outcome = Outcome(kind.name, description, data=data, data_name=data_name)
        folder = Path(tempfile.mkdtemp(dir=kind.work))
        ctx = Context(outcome, folder, self.bases)
        try:
            with Alarm(self.limit(kind.name)), quiet():
                kind.run(case, ctx)
        except Hang:
            outcome.result = "hang"
            outcome.error_type = "Hang"
            outcome.message = f"no result within {self.limit(kind.name):g} s"
            outcome.stage = ctx.stage
        except Exception as error:  # noqa: BLE001 - the fuzzer classifies every error
            outcome.error_type = f"{type(error).__module__}.{type(error).__qualname__}" \
                .replace("builtins.", "")
            outcome.message = _short(str(error))
            outcome.where = _where(error)
            outcome.stage = ctx.stage
            if isinstance(error, self.bases):
                outcome.result = "typed"
                try:
                    outcome.located = bool(kind.located(error, case, ctx))
                except Exception:  # noqa: BLE001
                    outcome.located = False
            else:
                outcome.result = "untyped"
        finally:
            shutil.rmtree(folder, ignore_errors=True)
        if outcome.failing and self.verbose:
            print(f"  [{kind.name}] {outcome.result}{'' if outcome.located else ' (no location)'}"
                  f"{' DATA LOST' if outcome.lost else ''}: {outcome.error_type} "
                  f"{outcome.message[:160]} <- {outcome.case[:160]}", file=sys.stderr)
        self.outcomes[kind.name].append(outcome)
        return outcome

    def fuzz(self, name: str, count: int) -> None:
        try:
            with quiet():  # the BVH kind imports its base file through Blender at set-up
                kind = KIND_CLASSES[name](self)
            strategy = kind.strategy()
        except Exception as error:  # noqa: BLE001 - a kind that cannot start is reported
            self.setup_errors[name] = f"{type(error).__name__}: {_short(str(error))} at " \
                                      f"{_where(error)}"
            print(f"setup of {name} failed: {self.setup_errors[name]}", file=sys.stderr)
            return
        done = self.outcomes[name]
        attempt = 0
        while len(done) < count and attempt < 4:
            @hypothesis_seed(self.seed * 1000 + KINDS.index(name) * 10 + attempt)
            @settings(max_examples=count - len(done), database=None, deadline=None,
                      phases=[Phase.generate], suppress_health_check=list(HealthCheck),
                      print_blob=False, report_multiple_bugs=False)
            @given(strategy)
            def one(case) -> None:
                self.execute(kind, case)

            before = len(done)
            try:
                one()
            except Exception as error:  # noqa: BLE001 - e.g. hypothesis giving up on a filter
                print(f"{name}: hypothesis stopped: {type(error).__name__}: {_short(str(error))}",
                      file=sys.stderr)
            attempt += 1
            if len(done) == before:
                break
        shutil.rmtree(kind.work, ignore_errors=True)

    def run(self, counts: dict[str, int]) -> dict[str, int]:
        for name, count in counts.items():
            if count > 0:
                started = time.perf_counter()
                self.fuzz(name, count)
                if self.verbose:
                    print(f"{name}: {len(self.outcomes[name])} inputs in "
                          f"{time.perf_counter() - started:.1f} s", file=sys.stderr)
        shutil.rmtree(self.work, ignore_errors=True)
        return self.figures()

    def figures(self) -> dict[str, int | float]:
        total = Counter()
        per_kind = {}
        for name in self.outcomes:
            counts = Counter()
            for o in self.outcomes[name]:
                counts["inputs"] += 1
                counts["accepted"] += o.result == "accepted"
                counts["typed"] += o.result == "typed"
                counts["untyped"] += o.result == "untyped"
                counts["without_location"] += o.result == "typed" and not o.located
                counts["hangs"] += o.result == "hang"
                counts["data_lost"] += bool(o.lost)
                counts["left_behind"] += bool(o.left)
            per_kind[name] = counts
            total.update(counts)
        figures = {"inputs_tried": total["inputs"], "accepted": total["accepted"],
                   "typed_errors": total["typed"], "untyped_errors": total["untyped"],
                   "errors_without_location": total["without_location"],
                   "hangs": total["hangs"], "data_lost": total["data_lost"],
                   "left_behind": total["left_behind"],
                   "kinds_not_started": len(self.setup_errors)}
        for name, counts in per_kind.items():
            for key in ("inputs", "accepted", "typed", "untyped", "without_location", "hangs",
                        "data_lost", "left_behind"):
                figures[f"{name}_{key}"] = counts[key]
        figures["seconds"] = round(time.perf_counter() - self.started, 1)
        return figures

    def report(self, path: Path, examples: int = 5) -> None:
        inputs = path.with_name(path.name + ".inputs")
        shutil.rmtree(inputs, ignore_errors=True)
        lines = [f"MotionNet fuzz report, seed {self.seed}", ""]
        for name, error in self.setup_errors.items():
            lines.append(f"SETUP FAILED {name}: {error}")
        for name, outcomes in self.outcomes.items():
            failing = [o for o in outcomes if o.failing]
            lines.append(f"== {name}: {len(outcomes)} inputs, {len(failing)} failing")
            groups: dict[tuple, list[Outcome]] = defaultdict(list)
            for o in failing:
                label = o.result if o.result != "typed" else "no location"
                if o.lost:
                    label = "data lost" + ("" if o.result in ("accepted", "typed") and o.located
                                           else f" + {label}")
                where = o.where.split(" (raised")[0] if name.startswith("cli") is False else ""
                message_key = re.sub(r"\d+", "N", o.message[:40]) if name.startswith("cli") \
                    else ""
                lost_key = re.sub(r"\d+", "N", o.lost[0][:50]) if o.lost else ""
                groups[(label, o.error_type, where, message_key, lost_key)].append(o)
            for number, (key, members) in enumerate(sorted(groups.items(),
                                                           key=lambda kv: -len(kv[1]))):
                first = members[0]
                lines.append(f"-- [{key[0]}] {first.error_type or '(no error)'} x{len(members)} "
                             f"at {first.where or '-'} (stage {first.stage})")
                for o in members[:examples]:
                    saved = ""
                    if o.data is not None and number < 40:
                        inputs.mkdir(exist_ok=True)
                        file = inputs / f"{name}_{number:02d}_{members.index(o)}_{o.data_name}"
                        file.write_bytes(o.data)
                        saved = f" [input: {file}]"
                    lines.append(f"   message: {o.message}")
                    for lost in o.lost:
                        lines.append(f"   lost: {lost}")
                    lines.append(f"   input: {o.case}{saved}")
            typed = [o for o in outcomes if o.result == "typed" and not o.failing]
            accepted = [o for o in outcomes if o.result == "accepted" and not o.failing]
            lines.append(f"   (samples, to judge the heuristics: {len(typed)} located typed "
                         f"errors, {len(accepted)} accepted)")
            for o in typed[:: max(1, len(typed) // 4)][:4] + accepted[:2]:
                lines.append(f"   sample {o.result}: {o.error_type} {o.message[:150]}")
                lines.append(f"      input: {o.case[:200]}")
            lines.append("")
        path.write_text("\n".join(lines) + "\n")


def counts_for(profile: str, per_kind: int | None, kinds: list[str]) -> dict[str, int]:
    base = PROFILES[profile]
    return {k: (per_kind if per_kind is not None else base[k]) for k in kinds}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--profile", choices=sorted(PROFILES), default="full")
    parser.add_argument("--examples-per-kind", type=int, default=None)
    parser.add_argument("--kinds", default=",".join(KINDS),
                        help=f"comma-separated subset of {', '.join(KINDS)}")
    parser.add_argument("--report", type=Path, default=None)
    parser.add_argument("--time-budget", type=float, default=None,
                        help="stop drawing new inputs after this many seconds")
    parser.add_argument("--verbose", "-v", action="store_true")
    parser.add_argument("--check", action="store_true",
                        help="exit 1 if any untyped error, error without location, hang or "
                             "data loss was found")
    args = parser.parse_args(argv)
    kinds = [k.strip() for k in args.kinds.split(",") if k.strip()]
    unknown = [k for k in kinds if k not in KINDS]
    if unknown:
        parser.error(f"unknown kind(s) {unknown}; expected {', '.join(KINDS)}")
    fuzzer = Fuzzer(args.seed, args.time_budget, args.verbose)
    figures = fuzzer.run(counts_for(args.profile, args.examples_per_kind, kinds))
    for key, value in figures.items():
        print(f"{key}: {value}")
    if args.report is not None:
        fuzzer.report(args.report)
        print(f"report: {args.report}")
    if args.verbose:
        for name, outcomes in fuzzer.outcomes.items():
            for o in [o for o in outcomes if o.failing][:3]:
                print(f"[{name}] {o.result} {o.error_type}: {o.message[:200]}\n    at {o.where}"
                      f"\n    input: {o.case[:300]}")
    sys.stdout.flush()
    bad = (figures["untyped_errors"] or figures["errors_without_location"] or figures["hangs"]
           or figures["data_lost"] or figures["kinds_not_started"])
    return 1 if args.check and bad else 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)  # bpy 4.x can hang at interpreter exit (README); nothing is left to flush
