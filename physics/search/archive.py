"""The search archive on disk: a JSON-lines file that survives an interruption.

Line 1 is a header (format, spec fingerprint); every further line is one rollout, written
with a single append + fsync in rollout order. A torn last line (the process was killed
mid-write) is cut off on open, so a resumed search continues from the last whole rollout;
blank lines are skipped, never taken for the end. Failures are kept too: the search state
(bounds, failure counter) is replayed from them. A damaged line is a FormatError naming the
file, the line and the field. One search at a time writes an archive: `lock_archive` holds an
OS lock for the run (released by the system also when the process dies), and a second search
on the same archive gets ArchiveInUseError.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ...node_tree.atomic_file import atomic_write_text
from ...node_tree.errors import FormatError
from ...node_tree.text import excerpt

# `from .. import module`: the layering checker reads `from ..x import` as a sibling package
from .. import errors

FORMAT = "motionnet-search-archive"
PHASES = ("discover", "round")


class ArchiveInUseError(errors.PhysicsError, RuntimeError):
    """Another search holds the archive: two writers would interleave their rollouts."""

    def __init__(self, path: Path, holder: str) -> None:
        self.path = path
        super().__init__(f"{path}: another search is using this archive ({holder}); wait for "
                         f"it to finish, or give this search another archive")


def _field(data: dict, key: str, where: str, default: object = ...) -> object:
    if key not in data:
        if default is ...:
            raise FormatError(where, f"missing field '{key}'")
        return default
    return data[key]


def _boolean(value: object, where: str) -> bool:
    if not isinstance(value, bool):
        raise FormatError(where, f"expected true or false, got {excerpt(value)}")
    return value


def _float(value: object, where: str, finite: bool = False) -> float:
    """A JSON number as a float: NaN and infinities are allowed unless `finite`."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise FormatError(where, f"expected a number, got {excerpt(value)}")
    try:
        number = float(value)
    except OverflowError:
        raise FormatError(where, f"number out of range: {excerpt(value)}") from None
    if finite and not math.isfinite(number):
        raise FormatError(where, f"expected a finite number, got {excerpt(value)}")
    return number


def _floats(value: object, where: str, finite: bool = False) -> tuple[float, ...]:
    if not isinstance(value, list):
        raise FormatError(where, f"expected an array of numbers, got {excerpt(value)}")
    return tuple(_float(v, f"{where}[{i}]", finite) for i, v in enumerate(value))


@dataclass(frozen=True)
class RolloutRecord:
    """One rollout as archived: what was tried, why, and what came of it."""

    index: int
    phase: str  # "discover" or "round"
    parameters: tuple[float, ...]
    objective: tuple[float, ...]
    cost: float
    fallen: bool
    success: bool
    target: tuple[float, ...] | None = None
    hit: bool = False  # met `target` within tolerance (rounds)
    interpolated: bool = False  # the round's RBF start point itself
    bounds: tuple[tuple[float, float], ...] = ()
    descriptors: dict = field(default_factory=dict)

    def to_json(self) -> str:
        data = asdict(self)
        return json.dumps(data, sort_keys=True, allow_nan=True)

    @classmethod
    def from_dict(cls, data: object, where: str = "$") -> RolloutRecord:
        """Read one archived rollout, each field of its exact JSON type (an index 5.7, a success
        "false" or parameters "abc" are FormatErrors whose path is `where`.field)."""
        if not isinstance(data, dict):
            raise FormatError(where, f"expected a rollout object, got {excerpt(data)}")
        index = _field(data, "index", where)
        if isinstance(index, bool) or not isinstance(index, int) or index < 0:
            raise FormatError(f"{where}.index", f"expected a rollout number, got "
                                                f"{excerpt(index)}")
        phase = _field(data, "phase", where)
        if phase not in PHASES:
            raise FormatError(f"{where}.phase", f"expected one of {', '.join(PHASES)}, got "
                                                f"{excerpt(phase)}")
        target = _field(data, "target", where, None)
        bounds = _field(data, "bounds", where, [])
        if not isinstance(bounds, list):
            raise FormatError(f"{where}.bounds", f"expected [[low, high], ...], got "
                                                 f"{excerpt(bounds)}")
        pairs = []
        for i, pair in enumerate(bounds):
            pair = _floats(pair, f"{where}.bounds[{i}]", finite=True)
            if len(pair) != 2:
                raise FormatError(f"{where}.bounds[{i}]", f"expected [low, high], got "
                                                          f"{excerpt(list(pair))}")
            pairs.append(pair)
        descriptors = _field(data, "descriptors", where, {})
        if not isinstance(descriptors, dict):
            raise FormatError(f"{where}.descriptors", f"expected an object, got "
                                                      f"{excerpt(descriptors)}")
        return cls(index=index, phase=phase,
                   parameters=_floats(_field(data, "parameters", where),
                                      f"{where}.parameters", finite=True),
                   objective=_floats(_field(data, "objective", where), f"{where}.objective"),
                   cost=_float(_field(data, "cost", where), f"{where}.cost"),
                   fallen=_boolean(_field(data, "fallen", where), f"{where}.fallen"),
                   success=_boolean(_field(data, "success", where), f"{where}.success"),
                   target=None if target is None else _floats(target, f"{where}.target"),
                   hit=_boolean(_field(data, "hit", where, False), f"{where}.hit"),
                   interpolated=_boolean(_field(data, "interpolated", where, False),
                                         f"{where}.interpolated"),
                   bounds=tuple(pairs), descriptors=dict(descriptors))

    def same_outcome(self, other: RolloutRecord) -> bool:
        """Equal up to float noise: what 'the same archive' means across executors."""
        def close(a: Iterable[float], b: Iterable[float]) -> bool:
            return all(math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12) or
                       (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b, strict=True))
        return (self.index == other.index and self.phase == other.phase
                and self.success == other.success and self.fallen == other.fallen
                and close(self.parameters, other.parameters)
                and close(self.objective, other.objective) and close((self.cost,), (other.cost,)))


def _lines(raw: bytes, path: Path) -> Iterator[tuple[int, object, int]]:
    """(line number, parsed JSON, end offset) of every whole non-blank line; stops before a
    torn last line (no newline: the writer was killed). Any other unreadable line is a
    FormatError naming the file and line."""
    offset = 0
    for number, line in enumerate(raw.split(b"\n"), start=1):
        end = offset + len(line) + 1
        if end > len(raw):  # the last piece has no newline: torn or empty
            return
        offset = end
        if not line.strip():
            continue
        try:
            text = line.decode("utf-8")
        except UnicodeDecodeError as error:
            raise FormatError(f"{path}:{number}", f"not UTF-8 text (byte {error.start} of the "
                                                  f"line)") from None
        try:
            data = json.loads(text)
        except RecursionError:
            raise FormatError(f"{path}:{number}", "nested too deeply") from None
        except ValueError as error:  # JSONDecodeError, or an integer of too many digits
            raise FormatError(f"{path}:{number}", f"unreadable archive line: "
                                                  f"{excerpt(str(error))}") from None
        yield number, data, end


def _check_header(data: object, path: Path, fingerprint: str | None) -> None:
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise FormatError(f"{path}:1", "not a MotionNet search archive")
    if fingerprint is not None and data.get("fingerprint") != fingerprint:
        raise FormatError(f"{path}:1.fingerprint",
                          "the archive was made with a different spec; start a new "
                          "archive or restore the spec")


class Archive:
    """Append-only rollout log for one spec fingerprint."""

    def __init__(self, path: str | Path, fingerprint: str, resume: bool = False) -> None:
        self.path = Path(path)
        self.fingerprint = fingerprint
        self.records: list[RolloutRecord] = []
        if resume and self.path.exists():
            self._open_existing()
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            header = {"format": FORMAT, "version": 1, "fingerprint": fingerprint}
            atomic_write_text(self.path, json.dumps(header) + "\n")

    def _open_existing(self) -> None:
        try:
            raw = self.path.read_bytes()
        except OSError as error:
            raise FormatError(str(self.path), f"cannot read the archive: "
                                              f"{error.strerror or error}") from None
        self.records, good_end = _parse(raw, self.path, self.fingerprint)
        if good_end < len(raw):
            with open(self.path, "r+b") as file:  # cut a torn tail
                file.truncate(good_end)

    def append(self, record: RolloutRecord) -> None:
        """One line, one write, fsync'd: a crash leaves whole records plus at most one torn."""
        if record.index != len(self.records):
            raise ValueError(f"rollout {record.index} appended out of order")
        data = (record.to_json() + "\n").encode()
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        try:
            os.write(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        self.records.append(record)

    def successes(self) -> list[RolloutRecord]:
        return [r for r in self.records if r.success]

    @staticmethod
    def read(path: str | Path) -> list[RolloutRecord]:
        """All whole records of an archive file, without checking its fingerprint."""
        path = Path(path)
        return _parse(path.read_bytes(), path, None)[0]


def _parse(raw: bytes, path: Path, fingerprint: str | None
           ) -> tuple[list[RolloutRecord], int]:
    """The records of an archive's bytes and where its last whole line ends."""
    records: list[RolloutRecord] = []
    good_end = 0
    for number, data, end in _lines(raw, path):
        if good_end == 0:
            if number != 1:
                raise FormatError(f"{path}:1", "the archive has no header")
            _check_header(data, path, fingerprint)
        else:
            record = RolloutRecord.from_dict(data, f"{path}:{number}")
            if record.index != len(records):
                raise FormatError(f"{path}:{number}.index",
                                  f"expected rollout {len(records)}, got {record.index}")
            records.append(record)
        good_end = end
    if good_end == 0:
        raise FormatError(f"{path}:1", "the archive has no header")
    return records, good_end


@contextlib.contextmanager
def lock_archive(path: str | Path) -> Iterator[Path]:
    """Hold `<archive>.lock` for the block: an OS lock, so a crashed holder never leaves a
    stale one; a second holder gets ArchiveInUseError naming the first one's pid."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock_path = path.with_name(path.name + ".lock")
    descriptor = _acquire(lock_path, path)
    try:
        os.ftruncate(descriptor, 0)
        os.write(descriptor, f"{os.getpid()}\n".encode())
        yield lock_path
    finally:
        _release(lock_path, descriptor)


def _holder(lock_path: Path) -> str:
    try:
        pid = lock_path.read_text(encoding="utf-8", errors="replace").strip()
    except OSError:
        pid = ""
    return f"process {pid}" if pid.isdigit() else "another process"


# sys.platform (the same test as os.name == "nt"): the one mypy reads, so it checks msvcrt
# against its Windows stubs only when checking for Windows
if sys.platform == "win32":  # pragma: no cover - exercised on Windows only
    import msvcrt

    def _acquire(lock_path: Path, archive: Path) -> int:
        descriptor = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            msvcrt.locking(descriptor, msvcrt.LK_NBLCK, 1)
        except OSError:
            os.close(descriptor)
            raise ArchiveInUseError(archive, _holder(lock_path)) from None
        return descriptor

    def _release(lock_path: Path, descriptor: int) -> None:
        with contextlib.suppress(OSError):
            os.lseek(descriptor, 0, os.SEEK_SET)
            msvcrt.locking(descriptor, msvcrt.LK_UNLCK, 1)
        os.close(descriptor)
        with contextlib.suppress(OSError):
            lock_path.unlink()
else:
    import fcntl

    def _acquire(lock_path: Path, archive: Path) -> int:
        while True:
            descriptor = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(descriptor)
                raise ArchiveInUseError(archive, _holder(lock_path)) from None
            try:  # the holder before us may have removed the file after we opened it
                same = os.stat(lock_path).st_ino == os.fstat(descriptor).st_ino
            except FileNotFoundError:
                same = False
            if same:
                return descriptor
            os.close(descriptor)

    def _release(lock_path: Path, descriptor: int) -> None:
        with contextlib.suppress(OSError):
            lock_path.unlink()  # while still locked: a waiting opener sees another inode
        os.close(descriptor)
