"""The search archive on disk: a JSON-lines file that survives an interruption.

Line 1 is a header (format, spec fingerprint); every further line is one rollout, written
with a single append + fsync in rollout order. A torn last line (the process was killed
mid-write) is cut off on open, so a resumed search continues from the last whole rollout.
Failures are kept too: the search state (bounds, failure counter) is replayed from them.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

from node_tree.errors import FormatError

FORMAT = "motionnet-search-archive"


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
    def from_dict(cls, data: dict) -> RolloutRecord:
        return cls(index=int(data["index"]), phase=str(data["phase"]),
                   parameters=tuple(data["parameters"]), objective=tuple(data["objective"]),
                   cost=float(data["cost"]), fallen=bool(data["fallen"]),
                   success=bool(data["success"]),
                   target=None if data.get("target") is None else tuple(data["target"]),
                   hit=bool(data.get("hit", False)),
                   interpolated=bool(data.get("interpolated", False)),
                   bounds=tuple(tuple(b) for b in data.get("bounds", ())),
                   descriptors=dict(data.get("descriptors", {})))

    def same_outcome(self, other: RolloutRecord) -> bool:
        """Equal up to float noise: what 'the same archive' means across executors."""
        def close(a, b) -> bool:
            return all(math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-12) or
                       (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b, strict=True))
        return (self.index == other.index and self.phase == other.phase
                and self.success == other.success and self.fallen == other.fallen
                and close(self.parameters, other.parameters)
                and close(self.objective, other.objective) and close((self.cost,), (other.cost,)))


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
            partial = self.path.with_suffix(self.path.suffix + ".partial")
            header = {"format": FORMAT, "version": 1, "fingerprint": fingerprint}
            partial.write_text(json.dumps(header) + "\n")
            partial.replace(self.path)

    def _open_existing(self) -> None:
        raw = self.path.read_bytes()
        lines = raw.split(b"\n")
        good_end = 0
        offset = 0
        for number, line in enumerate(lines):
            end = offset + len(line) + 1
            complete = end <= len(raw)  # the last piece has no newline: torn or empty
            if not complete or not line.strip():
                break
            try:
                data = json.loads(line)
            except json.JSONDecodeError:
                if end >= len(raw):
                    break  # torn final line
                raise FormatError(f"{self.path}:{number + 1}", "unreadable archive line") from None
            if number == 0:
                if data.get("format") != FORMAT:
                    raise FormatError(f"{self.path}:1", "not a MotionNet search archive")
                if data.get("fingerprint") != self.fingerprint:
                    raise FormatError(f"{self.path}:1.fingerprint",
                                      "the archive was made with a different spec; start a new "
                                      "archive or restore the spec")
            else:
                try:
                    record = RolloutRecord.from_dict(data)
                except (KeyError, TypeError, ValueError) as error:
                    raise FormatError(f"{self.path}:{number + 1}", f"bad record: {error!r}") \
                        from None
                if record.index != len(self.records):
                    raise FormatError(f"{self.path}:{number + 1}.index",
                                      f"expected rollout {len(self.records)}, got {record.index}")
                self.records.append(record)
            good_end = end
            offset = end
        if good_end == 0:
            raise FormatError(f"{self.path}:1", "the archive has no header")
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
        lines = Path(path).read_text().splitlines()[1:]
        records = []
        for line in lines:
            try:
                records.append(RolloutRecord.from_dict(json.loads(line)))
            except json.JSONDecodeError:
                break
        return records
