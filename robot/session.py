"""A robot session as plain classes (thesis chapter 5): what the Blender panel drives, without
Blender.

- `joint_map_from_character` builds the default joint map from a character description (any
  object with bodies, each with a name and a joint of a type, axes and limits).
- `bone_readings` groups a joint map's entries by bone: which axes a bone's rotation is read
  about, in which intrinsic order, and where each angle goes (the pose reader's plan).
- `RobotSession` owns the `robot.client.RobotClient` (and the background emulator): it sends
  postures, reads the data logs back, writes them to CSV, and engages the emergency stop.
- `PostureStream` streams one posture per frame from a reader of joint angles, at a frame rate.
- `read_log` reads the CSV back as columns.

Several entries on one bone read one rotation as intrinsic angles in map order (the first entry
nearest the parent, as MuJoCo chains a universal joint's two hinges), completed with the unmapped
axes in x, y, z order: R = R_a1(t1) R_a2(t2) R_a3(t3).
"""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from .client import NotExecuted, RobotClient, SendReport
from .emulator import RobotEmulator
from .errors import JointMapError, LinkError, RobotError, SafetyError
from .joint_map import AXES, JointMap, JointSpec
from .link import DEFAULT_BAUDRATE
from .messages import FLAG_ESTOP, PRESSURE_SENSORS, DataLog, Status

if TYPE_CHECKING:
    from _csv import Writer

TICKS_PER_TURN = 4096  # XM430-style servos, as robot.joint_map's defaults
BALL_AXES = ("z", "x", "y")  # a ball joint as yaw, roll, pitch motors (the HOAP-3 hip order)


class StreamError(Exception):
    """A stream that cannot start: the source has nothing to play (names the object)."""


# -- the default joint map ------------------------------------------------------------------
class JointLike(Protocol):
    """A character's joint, as physics.character.Joint: hinge, universal or ball."""

    @property
    def type(self) -> str: ...

    @property
    def axes(self) -> Sequence[Sequence[float]]: ...

    @property
    def limits(self) -> Sequence[tuple[float, float]]: ...


class BodyLike(Protocol):
    """A character's body, as physics.character.Body: its name and the joint to its parent."""

    @property
    def name(self) -> str: ...

    @property
    def joint(self) -> JointLike | None: ...


class CharacterLike(Protocol):
    """A character description, as physics.character.Character: its bodies in order."""

    @property
    def bodies(self) -> Sequence[BodyLike]: ...


def joint_map_from_character(character: CharacterLike, ticks_per_turn: int = TICKS_PER_TURN,
                             max_velocity: float = 6.0) -> tuple[JointMap, list[str]]:
    """One motor per joint DOF of the character, in body order: hinge and universal axes as
    declared, ball joints as z, x, y motors; limits from the joint limits (a ball's swing cone
    on each axis), clipped to the encoder's range. Returns the map and a warning for each joint
    axis that is not along a body axis (its motor reads the nearest one)."""
    ticks_per_radian = ticks_per_turn / (2 * math.pi)
    zero = ticks_per_turn // 2
    joints: list[JointSpec] = []
    warnings: list[str] = []
    for body in character.bodies:
        joint = body.joint
        if joint is None:
            continue
        axes: list[tuple[np.ndarray, tuple[float, float]]]
        if joint.type == "ball":
            swing = joint.limits[0][1] if joint.limits else math.pi
            axes = [(np.eye(3)[AXES.index(a)], (-swing, swing)) for a in BALL_AXES]
        else:
            limits = joint.limits or ((-math.pi, math.pi),) * len(joint.axes)
            axes = [(np.asarray(a, dtype=float), lim) for a, lim in zip(joint.axes, limits,
                                                                         strict=True)]
        for vector, (low, high) in axes:
            vector = vector / np.linalg.norm(vector)
            index = int(np.argmax(np.abs(vector)))
            alignment = abs(float(vector[index]))
            axis = AXES[index]
            if alignment < 1.0 - 1e-9:
                shown = tuple(float(v) for v in np.round(vector, 3))  # not np.float64(...)
                warnings.append(f"{body.name}: joint axis {shown} is "
                                f"{math.degrees(math.acos(min(1.0, alignment))):.1f} deg from "
                                f"its body's {axis} axis, which its motor reads")
            low_ticks = int(np.clip(round(zero + ticks_per_radian * low), 0, ticks_per_turn - 1))
            high_ticks = int(np.clip(round(zero + ticks_per_radian * high), 0,
                                     ticks_per_turn - 1))
            joints.append(JointSpec(
                name=f"{body.name}_{axis}", motor_id=len(joints) + 1, bone=body.name, axis=axis,
                ticks_per_radian=ticks_per_radian, zero_offset=zero,
                direction=1 if vector[index] > 0 else -1, min_ticks=min(low_ticks, zero),
                max_ticks=max(high_ticks, zero), max_velocity=max_velocity))
    return JointMap(joints), warnings


# -- which angles a bone's rotation gives --------------------------------------------------
@dataclass(frozen=True)
class BoneReading:
    """How one bone's rotation is read: decomposed as intrinsic angles about the axes `order`
    (indices into x, y, z), and `positions` (joint index, place in `order`) of each entry."""

    bone: str
    order: tuple[int, int, int]
    positions: tuple[tuple[int, int], ...]


def bone_readings(joint_map: JointMap, bones: Collection[str],
                  armature: str) -> list[BoneReading]:
    """The joint map's entries grouped by bone, in first-appearance order. JointMapError names
    the first entry (in map order) whose bone is not among `bones` (of the armature named
    `armature`) or whose bone and axis another entry already reads."""
    groups: dict[str, list[tuple[int, int]]] = {}
    for index, joint in enumerate(joint_map.joints):
        if joint.bone not in bones:
            raise JointMapError(joint.name, f"armature '{armature}' has no bone "
                                f"'{joint.bone}'", f"joints[{index}].bone")
        entries = groups.setdefault(joint.bone, [])
        axis = AXES.index(joint.axis)
        for other, other_axis in entries:
            if other_axis == axis:
                raise JointMapError(joint.name, f"bone '{joint.bone}' axis {joint.axis} is "
                                    f"already read by '{joint_map.joints[other].name}'",
                                    f"joints[{index}].axis")
        entries.append((index, axis))
    readings = []
    for bone, entries in groups.items():
        mapped = [axis for _, axis in entries]
        rest = [a for a in range(3) if a not in mapped]
        first, second, third = mapped + rest
        order = (first, second, third)
        positions = tuple((index, order.index(axis)) for index, axis in entries)
        readings.append(BoneReading(bone, order, positions))
    return readings


# -- the session ----------------------------------------------------------------------------
def log_columns(joint_map: JointMap) -> list[str]:
    """The CSV header: one row per data log, the goal sent and the encoder read per motor."""
    return (["seq", "received_time", "started_time", "steps", "flags", "queue_used"]
            + [f"goal.{name}" for name in joint_map.names]
            + [f"encoder.{name}" for name in joint_map.names]
            + [f"pressure.{i}" for i in range(PRESSURE_SENSORS)]
            + ["accel.x", "accel.y", "accel.z", "gyro.x", "gyro.y", "gyro.z"])


class RobotSession:
    """One connection to a robot (or to the emulator it started): postures out, logs back."""

    def __init__(self, joint_map: JointMap, url: str, baudrate: int = DEFAULT_BAUDRATE,
                 frame_rate: float = 60.0, step_size: int = 0, log_path: str | Path | None = None,
                 emulator: RobotEmulator | None = None, timeout: float = 1.0) -> None:
        self.joint_map = joint_map
        self.url = url
        self.step_size = step_size
        self.emulator = emulator
        self.client = RobotClient(url, joint_map, baudrate, frame_rate=frame_rate,
                                  timeout=timeout)
        self.log_path = Path(log_path) if log_path else None
        self.estopped = False
        self.sent = 0
        self.logs_received = 0
        self.rows = 0
        self.clamped_goals = 0
        self.not_executed: list[NotExecuted] = []  # what the robot will never run
        self.last_clamp = ""
        self.last_report: SendReport | None = None
        self.latest: DataLog | None = None
        self._goals: dict[int, tuple[int, ...]] = {}
        self._file: io.TextIOWrapper | None = None
        self._writer: Writer | None = None

    @classmethod
    def start(cls, joint_map: JointMap, url: str = "", emulate: bool = False,
              **options: Any) -> RobotSession:
        """Connect to `url`, or first start the robot emulator on a pty (for animators with no
        robot) with this joint map and connect to it; everything started is stopped on failure.
        `options` are the constructor's (baudrate, frame_rate, step_size, log_path, timeout)."""
        emulator = None
        if emulate:
            emulator = RobotEmulator(joint_map).start()
            url = emulator.url
        session = cls(joint_map, url, emulator=emulator, **options)
        try:
            session.connect()
        except BaseException:
            session.close()
            raise
        return session

    def connect(self) -> Status:
        status = self.client.connect()
        self.estopped = bool(status.flags & FLAG_ESTOP)
        if self.log_path is not None and self._file is None:
            self.log_path.parent.mkdir(parents=True, exist_ok=True)
            self._file = self.log_path.open("w", newline="")
            self._writer = csv.writer(self._file)
            self._writer.writerow(log_columns(self.joint_map))
            self._file.flush()
        return status

    @property
    def connected(self) -> bool:
        return self.client.connected

    @property
    def status(self) -> Status | None:
        return self.client.latest_status

    def send(self, angles: Mapping[str, float] | Sequence[float] | np.ndarray) -> SendReport:
        """One posture from joint angles; goals outside the limits are clamped (and counted)."""
        if self.estopped:
            raise SafetyError("emergency stop engaged: press Resume first")
        report = self.client.send_posture(angles, self.step_size or None)
        self._goals[report.seq] = report.ticks
        self.sent += 1
        self.last_report = report
        if report.clamps:
            self.clamped_goals += len(report.clamps)
            first = report.clamps[0]
            self.last_clamp = (f"{first.joint}: asked {first.requested_ticks}, "
                               f"sent {first.sent_ticks}")
        return report

    def poll(self) -> list[DataLog]:
        """Take the data logs that came back since the last poll, and log them to the CSV."""
        logs = self.client.drain_logs()
        for report in self.client.take_not_executed():
            self.not_executed.append(report)
            self._goals.pop(report.seq, None)
        for log in logs:
            goal = self._goals.pop(log.seq, ())
            if self._writer is not None:
                goals: tuple[int | str, ...] = goal if len(goal) == len(self.joint_map) \
                    else ("",) * len(self.joint_map)
                self._writer.writerow([log.seq, repr(log.received_time), repr(log.started_time),
                                       log.steps, log.flags, log.queue_used, *goals,
                                       *log.encoders, *(repr(v) for v in log.foot_pressure),
                                       *(repr(v) for v in log.accelerometer),
                                       *(repr(v) for v in log.gyro)])
                self.rows += 1
        if logs:
            self.latest = logs[-1]
            self.logs_received += len(logs)
            if self._file is not None:
                self._file.flush()
        return logs

    def settle(self, timeout: float = 2.0) -> list[DataLog]:
        """Wait until the robot has taken the last posture sent, then poll."""
        if self.last_report is not None and not self.estopped:
            self.client.wait_for_log(self.last_report.seq, timeout)
        return self.poll()

    def estop(self) -> Status:
        """Emergency stop: nothing more is sent, the robot freezes where it is now."""
        self.estopped = True
        return self.client.estop()

    def resume(self) -> Status:
        status = self.client.resume()
        self.estopped = bool(status.flags & FLAG_ESTOP)
        return status

    def close(self) -> None:
        try:
            self.poll()
        except (RobotError, OSError, ValueError):  # closing must not fail on a dead link
            pass
        try:
            self.client.close()
        finally:
            if self.emulator is not None:
                self.emulator.stop()
                self.emulator = None
            if self._file is not None:
                self._file.close()
                self._file = self._writer = None

    def status_text(self) -> str:
        text = f"{self.url}: {self.sent} sent, {self.logs_received} logs"
        if self.clamped_goals:
            text += f", {self.clamped_goals} goals clamped ({self.last_clamp})"
        if self.not_executed:
            first = self.not_executed[0]
            text += (f", {len(self.not_executed)} not executed (posture {first.seq}: "
                     f"{first.reason})")
        if self.estopped:
            text += "   E-STOP"
        return text


# -- streaming --------------------------------------------------------------------------------
class AngleReader(Protocol):
    """Where a stream's postures come from: joint angles (radians, joint-map order)."""

    def angles(self) -> np.ndarray: ...


class PostureStream:
    """One posture per frame from `reader`, paced at `frame_rate`.

    `frames` bounds the stream (None: until stopped); `seek`, if given, goes to each frame
    before its angles are read (a live source is read as it is). `restore` is called once by
    `finish`, to put back what the stream changed."""

    def __init__(self, session: RobotSession, reader: AngleReader, frame_rate: float,
                 frames: list[int] | None, seek: Callable[[int], object] | None = None,
                 restore: Callable[[], object] | None = None) -> None:
        self.session = session
        self.reader = reader
        self.frame_rate = frame_rate
        self.frames = frames
        self.seek = seek
        self.restore = restore
        self.index = 0
        self.stopped = ""
        self.error = ""

    @property
    def total(self) -> int:
        return len(self.frames) if self.frames is not None else 0

    @property
    def active(self) -> bool:
        return not self.stopped

    def stop(self, why: str, error: bool = False) -> None:
        if not self.stopped:
            self.stopped = why
            self.error = why if error else ""

    def step(self) -> bool:
        """Send the next frame's posture; False once the stream has ended (range done,
        stopped, emergency stop, or the link failed)."""
        if self.stopped:
            return False
        if self.session.estopped:
            self.stop("emergency stop")
            return False
        if self.frames is not None and self.index >= len(self.frames):
            self.stop("done")
            return False
        if self.seek is not None and self.frames is not None:
            self.seek(self.frames[self.index])
        try:
            self.session.send(self.reader.angles())
        except SafetyError as exc:
            self.stop(str(exc))
            return False
        except (LinkError, OSError, JointMapError) as exc:
            self.stop(f"stream stopped: {exc}", error=True)
            return False
        self.index += 1
        self.session.poll()
        if self.frames is not None and self.index >= len(self.frames):
            self.stop("done")
            return False
        return True

    def run(self, pace: bool = True) -> None:
        """Stream to the end synchronously (headless), paced at the frame rate."""
        period = 1.0 / self.frame_rate
        deadline = time.monotonic()
        while self.step():
            deadline += period
            if pace:
                time.sleep(max(0.0, deadline - time.monotonic()))

    def finish(self, settle: float = 2.0) -> None:
        """Stop, put back what the stream changed (`restore`), and wait for the last posture's
        log (`settle` seconds at most; 0 or an emergency stop: only poll)."""
        self.stop("stopped")
        restore, self.restore = self.restore, None
        if restore is not None:
            restore()
        if settle and not self.session.estopped:
            self.session.settle(settle)
        else:
            self.session.poll()


# -- the log --------------------------------------------------------------------------------
def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """The CSV log as columns of floats (empty goal cells are NaN)."""
    with Path(path).open(newline="") as handle:
        rows = list(csv.reader(handle))
    if not rows:
        raise ValueError(f"'{path}' is empty: not a robot log")
    header, body = rows[0], rows[1:]
    if header[:3] != ["seq", "received_time", "started_time"]:
        raise ValueError(f"'{path}' is not a MotionNet robot log (header {header[:3]})")
    values = np.array([[float(v) if v != "" else math.nan for v in row] for row in body],
                      dtype=np.float64).reshape(len(body), len(header))
    return {name: values[:, i] for i, name in enumerate(header)}
