"""The joint map: which armature bone and axis each robot joint follows, and how its angle becomes
encoder ticks (ticks per radian, zero offset, direction) within hard limits in ticks and velocity.

One map serves the posture stream and the Dynamixel bus; it is saved as JSON beside the .blend.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..node_tree.atomic_file import atomic_write_text
from ..node_tree.checked import is_number, is_whole
from ..node_tree.text import excerpt
from .errors import JointMapError

FORMAT = "motionnet.joint_map"
VERSION = 1
AXES = ("x", "y", "z")
# encoder values travel as 32-bit signed goals (Dynamixel Protocol 2.0) and are kept in Blender's
# 32-bit integer properties: anything outside cannot be sent or shown
TICK_RANGE = (-(2**31), 2**31 - 1)
Angles = Mapping[str, float] | Sequence[float] | np.ndarray


@dataclass(frozen=True)
class JointSpec:
    """One robot joint: the bone/axis it follows and its encoder conversion and limits."""

    name: str
    motor_id: int
    bone: str
    axis: str = "x"
    ticks_per_radian: float = 4096 / (2 * math.pi)
    zero_offset: int = 2048
    direction: int = 1
    min_ticks: int = 0
    max_ticks: int = 4095
    max_velocity: float = 6.0  # rad/s

    def validate(self, path: str = "") -> None:
        """Raise JointMapError naming this joint if a field is unusable."""
        def fail(message: str, field: str) -> None:
            raise JointMapError(self.name, message, f"{path}.{field}" if path else field)

        if not self.name:
            raise JointMapError(self.name, "empty name", path)
        if not isinstance(self.motor_id, int) or not 0 <= self.motor_id <= 252:
            fail(f"motor_id {excerpt(self.motor_id)} is not an integer in 0..252", "motor_id")
        if not self.bone:
            fail("no bone", "bone")
        if self.axis not in AXES:
            fail(f"axis {excerpt(self.axis)} is not one of {AXES}", "axis")
        for name in ("ticks_per_radian", "max_velocity"):
            if not _finite(getattr(self, name)):
                fail(f"{name} {excerpt(getattr(self, name))} is not a finite number", name)
        if self.ticks_per_radian <= 0:
            fail(f"ticks_per_radian {self.ticks_per_radian!r} must be > 0", "ticks_per_radian")
        if self.direction not in (1, -1):
            fail(f"direction {excerpt(self.direction)} must be 1 or -1", "direction")
        for name in ("zero_offset", "min_ticks", "max_ticks"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) \
                    or not TICK_RANGE[0] <= value <= TICK_RANGE[1]:
                fail(f"{name} {excerpt(value)} is not an integer of 32 bits "
                     f"({TICK_RANGE[0]}..{TICK_RANGE[1]})", name)
        if self.min_ticks > self.max_ticks:
            fail(f"min_ticks {self.min_ticks} > max_ticks {self.max_ticks}", "min_ticks")
        if not self.min_ticks <= self.zero_offset <= self.max_ticks:
            fail(f"zero_offset {self.zero_offset} outside [{self.min_ticks}, {self.max_ticks}]",
                 "zero_offset")
        if self.max_velocity <= 0:
            fail(f"max_velocity {self.max_velocity!r} must be > 0 rad/s", "max_velocity")

    @property
    def max_ticks_per_second(self) -> float:
        return self.max_velocity * self.ticks_per_radian


def _finite(value: object) -> bool:
    """A real, finite number (an integer like 10**400 has no float and is not)."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def _tick_value(joint: str, value: object) -> float:
    """One tick from a Python object: an int of any size (saturated later) or a real number."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise JointMapError(joint, f"tick {excerpt(value)} is not a number")
    if isinstance(value, int) and not TICK_RANGE[0] <= value <= TICK_RANGE[1]:
        return math.copysign(2.0**40, value)
    return float(value)


@dataclass(frozen=True)
class Clamp:
    """A goal that was outside a joint's limits: what was asked and what is sent instead."""

    joint: str
    requested_ticks: int
    sent_ticks: int


@dataclass(frozen=True)
class Conversion:
    """Encoder goals for a posture and the clamps applied to reach them."""

    ticks: np.ndarray  # int64, one per joint in map order
    clamps: tuple[Clamp, ...]


class JointMap:
    """An ordered set of JointSpecs; order is the order of motors in posture messages."""

    def __init__(self, joints: Iterable[JointSpec]) -> None:
        self.joints: tuple[JointSpec, ...] = tuple(joints)
        seen_names: set[str] = set()
        seen_ids: dict[int, str] = {}
        for index, joint in enumerate(self.joints):
            joint.validate(f"joints[{index}]")
            if joint.name in seen_names:
                raise JointMapError(joint.name, "duplicate joint name", f"joints[{index}].name")
            if joint.motor_id in seen_ids:
                raise JointMapError(joint.name, f"motor_id {joint.motor_id} already used by "
                                    f"{seen_ids[joint.motor_id]!r}", f"joints[{index}].motor_id")
            seen_names.add(joint.name)
            seen_ids[joint.motor_id] = joint.name
        self._index = {joint.name: i for i, joint in enumerate(self.joints)}
        self.min_ticks = np.array([j.min_ticks for j in self.joints], dtype=np.int64)
        self.max_ticks = np.array([j.max_ticks for j in self.joints], dtype=np.int64)
        self.motor_ids = tuple(j.motor_id for j in self.joints)

    def __len__(self) -> int:
        return len(self.joints)

    def __getitem__(self, name: str) -> JointSpec:
        try:
            return self.joints[self._index[name]]
        except KeyError:
            raise JointMapError(name, "no such joint in the map") from None

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def angle_vector(self, angles: Angles) -> np.ndarray:
        """Angles in map order from a {joint: radians} mapping or a sequence in map order."""
        if isinstance(angles, Mapping):
            unknown = set(angles) - set(self._index)
            if unknown:
                raise JointMapError(sorted(unknown)[0], "no such joint in the map")
            missing = [n for n in self.names if n not in angles]
            if missing:
                raise JointMapError(missing[0], "no angle given for this joint")
            vector = np.array([float(angles[n]) for n in self.names])
        else:
            vector = np.asarray(angles, dtype=float)
            if vector.shape != (len(self),):
                raise JointMapError("*", f"expected {len(self)} angles, got shape {vector.shape}")
        bad = np.flatnonzero(~np.isfinite(vector))
        if bad.size:
            raise JointMapError(self.joints[bad[0]].name, f"angle {vector[bad[0]]} is not finite")
        return vector

    def raw_ticks(self, angles: Angles) -> np.ndarray:
        """Unclamped encoder values: zero + direction * ticks_per_radian * angle, rounded to the
        nearest tick and saturated at the 32-bit range (a huge angle must not wrap around int64
        to the opposite sign, and so to the opposite limit)."""
        vector = self.angle_vector(angles)
        scale = np.array([j.direction * j.ticks_per_radian for j in self.joints])
        zero = np.array([j.zero_offset for j in self.joints], dtype=float)
        with np.errstate(over="ignore"):  # 1e306 rad is inf ticks: saturated below
            raw = zero + scale * vector
        return np.clip(np.rint(raw), *TICK_RANGE).astype(np.int64)

    def tick_vector(self, ticks: Sequence[float] | np.ndarray) -> np.ndarray:
        """Encoder goals in map order as int64, saturated at the 32-bit range. A value that is
        not finite or not a whole number raises JointMapError naming its joint: NaN cast to an
        integer is the int64 minimum (the motor's minimum after clamping), and a fractional
        tick is a caller's unit error (radians for ticks) more often than a wish to round."""
        values = np.asarray(ticks)
        if values.shape != (len(self),):
            raise JointMapError("*", f"expected {len(self)} ticks, got shape {values.shape}")
        if values.dtype.kind == "i":
            return np.clip(values, *TICK_RANGE).astype(np.int64)
        if values.dtype.kind != "f":  # unsigned, bools, Python ints beyond int64, strings
            values = np.array([_tick_value(self.joints[i].name, v) for i, v in
                               enumerate(values.tolist())], dtype=float)
        values = values.astype(float)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise JointMapError(self.joints[bad[0]].name,
                                f"tick {float(values[bad[0]])} is not finite")
        fractional = np.flatnonzero(values != np.rint(values))
        if fractional.size:
            index = fractional[0]
            raise JointMapError(self.joints[index].name,
                                f"tick {float(values[index])!r} is not a whole number (round it)")
        return np.clip(values, *TICK_RANGE).astype(np.int64)

    def clamp(self, ticks: Sequence[float] | np.ndarray) -> Conversion:
        """Clamp encoder goals to the limits; every clamp is reported by joint."""
        ticks = self.tick_vector(ticks)
        clamped = np.clip(ticks, self.min_ticks, self.max_ticks)
        clamps = tuple(Clamp(self.joints[i].name, int(ticks[i]), int(clamped[i]))
                       for i in np.flatnonzero(clamped != ticks))
        return Conversion(clamped, clamps)

    def to_ticks(self, angles: Angles) -> Conversion:
        """Encoder goals for joint angles, clamped to the limits (the clamps are reported)."""
        return self.clamp(self.raw_ticks(angles))

    def to_angles(self, ticks: Sequence[int] | np.ndarray) -> dict[str, float]:
        """Joint angles in radians for encoder values (the inverse of raw_ticks)."""
        ticks = np.asarray(ticks, dtype=float)
        return {j.name: float((t - j.zero_offset) / (j.direction * j.ticks_per_radian))
                for j, t in zip(self.joints, ticks, strict=True)}

    def max_ticks_per_second(self) -> np.ndarray:
        return np.array([j.max_ticks_per_second for j in self.joints])

    # JSON ---------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        return {"format": FORMAT, "version": VERSION, "joints": [asdict(j) for j in self.joints]}

    def save(self, path: str | Path) -> None:
        """Write the map as JSON, whole or not at all (the old file survives a failed save)."""
        atomic_write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def from_dict(cls, data: object) -> JointMap:
        """Build from parsed JSON; every fault raises JointMapError naming the joint and path."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise JointMapError("*", f"not a joint map (format must be {FORMAT!r})", "format")
        if data.get("version") != VERSION:
            raise JointMapError("*", f"unsupported version {excerpt(data.get('version'))}",
                                "version")
        entries = data.get("joints")
        if not isinstance(entries, list):
            raise JointMapError("*", "joints must be a list", "joints")
        fields = JointSpec.__dataclass_fields__
        joints = []
        for index, entry in enumerate(entries):
            path = f"joints[{index}]"
            if not isinstance(entry, dict):
                raise JointMapError("?", "entry is not an object", path)
            entry = dict(entry)  # numbers are made floats below, not in the caller's data
            name = entry.get("name") or f"#{index}"  # what the errors call this joint
            if not isinstance(name, str) or len(name) > 40:
                name = excerpt(name, 40)
            unknown = set(entry) - set(fields)
            if unknown:
                raise JointMapError(name, f"unknown field {sorted(unknown)[0]!r}", path)
            for key in ("name", "motor_id", "bone"):
                if key not in entry:
                    raise JointMapError(name, f"missing field {key!r}", f"{path}.{key}")
            for key in ("name", "bone", "axis"):
                if key in entry and not isinstance(entry[key], str):
                    raise JointMapError(name, f"{key} must be a string, got "
                                              f"{excerpt(entry[key])}",
                                        f"{path}.{key}")
            for key in ("motor_id", "zero_offset", "direction", "min_ticks", "max_ticks"):
                if key in entry and not is_whole(entry[key]):
                    raise JointMapError(name, f"{key} must be an integer, got "
                                              f"{excerpt(entry[key])}",
                                        f"{path}.{key}")
            for key in ("ticks_per_radian", "max_velocity"):
                if key in entry and not is_number(entry[key]):
                    raise JointMapError(name, f"{key} must be a number, got "
                                              f"{excerpt(entry[key])}",
                                        f"{path}.{key}")
                if key in entry:  # as a float: a JSON integer like 2**64 is no numpy number
                    try:
                        entry[key] = float(entry[key])
                    except OverflowError:
                        raise JointMapError(name, f"{key} {excerpt(entry[key])} is not a finite "
                                                  "number", f"{path}.{key}") from None
            joint = JointSpec(**entry)
            joint.validate(path)
            joints.append(joint)
        return cls(joints)

    @classmethod
    def load(cls, path: str | Path) -> JointMap:
        """Read a map file: JointMapError naming the file for one that cannot be read (missing,
        a folder, no permission) and for anything in it (bytes that are not UTF-8, bad JSON, a
        field that cannot be used)."""
        try:
            raw = Path(path).read_bytes()
        except OSError as exc:
            raise JointMapError("*", f"cannot be read ({exc.strerror or exc})",
                                str(path)) from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise JointMapError("*", f"not UTF-8 text (byte offset {exc.start})",
                                str(path)) from None
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise JointMapError("*", f"invalid JSON: {exc.msg} at line {exc.lineno}",
                                str(path)) from None
        except RecursionError:
            raise JointMapError("*", "invalid JSON: nested too deeply", str(path)) from None
        except ValueError as exc:  # an integer of more digits than Python converts
            raise JointMapError("*", f"invalid JSON: {excerpt(str(exc))}", str(path)) from None
        return cls.from_dict(data)
