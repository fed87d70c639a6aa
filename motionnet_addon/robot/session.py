"""The robot link's Blender side as plain classes the operators drive (thesis chapter 5).

Background Blender sends modal operators no events, so everything a stream does lives here and
the operators only call it: the modal Stream operator on a timer, headless `execute` in a loop,
the tests directly.

- `joint_map_from_character` builds the default joint map from the character description.
- `PoseReader` turns the armature's pose bones into joint angles in joint-map order.
- `RobotSession` owns the `robot.client.RobotClient` (and the background emulator): it sends
  postures, reads the data logs back, writes them to CSV, and engages the emergency stop.
- `PoseStreamer` streams one posture per frame from the take, the keyframes or the live pose.

Which angles a joint reads. A joint-map entry names a bone and an axis; the angle is the bone's
rotation away from its rest pose about that axis. For a bone that is a body of the character the
axes are the body's frame (the frame the character's joint axes are given in, where MuJoCo puts
its joints), not the bone's own axes: a bone points along its limb and so differs from its body
by a fixed rotation (`armature.PoseWriter.offsets`), and the foot's roll axis, for one, lies along
no bone axis. Read in the body frame, a hinge's angle is exactly MuJoCo's joint angle, so the live
simulation streams the simulated joint angles. Bones that are not bodies use their own axes.
Several entries on one bone read one rotation as intrinsic angles in map order (the first entry
nearest the parent, as MuJoCo chains a universal joint's two hinges), completed with the unmapped
axes in x, y, z order: R = R_a1(t1) R_a2(t2) R_a3(t3).
"""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path

import numpy as np

from ...physics.rotation import intrinsic_angles
from ...robot.client import RobotClient, SendReport
from ...robot.emulator import RobotEmulator
from ...robot.errors import JointMapError, LinkError, RobotError, SafetyError
from ...robot.joint_map import AXES, JointMap, JointSpec
from ...robot.link import DEFAULT_BAUDRATE
from ...robot.messages import FLAG_ESTOP, PRESSURE_SENSORS, DataLog, Status
from ..character.armature import rest_frames
from ..nodes.fcurves import scene_fps
from ..ui.plots import line_plot, save_png

# the robot connection and the running stream of this Blender session (at most one of each)
ACTIVE: dict = {"session": None, "streamer": None}

TICKS_PER_TURN = 4096  # XM430-style servos, as robot.joint_map's defaults
BALL_AXES = ("z", "x", "y")  # a ball joint as yaw, roll, pitch motors (the HOAP-3 hip order)
SOURCES = ("TAKE", "KEYFRAMES", "LIVE")


class StreamError(Exception):
    """A stream that cannot start: the source has nothing to play (names the object)."""


# -- the default joint map ------------------------------------------------------------------
def joint_map_from_character(character, ticks_per_turn: int = TICKS_PER_TURN,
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
                warnings.append(f"{body.name}: joint axis {tuple(np.round(vector, 3))} is "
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


# -- reading the pose -----------------------------------------------------------------------
def body_offsets(obj, character) -> dict[str, np.ndarray]:
    """Bone name -> the fixed rotation from its body's frame to the bone's (rest pose)."""

    if character is None:
        return {}
    frames = rest_frames(character)
    offsets = {}
    for body in character.bodies:
        bone = obj.data.bones.get(body.name)
        if bone is not None:
            rest = np.array(bone.matrix_local, dtype=np.float64)[:3, :3]
            offsets[body.name] = frames[body.name][1].T @ rest
    return offsets


class PoseReader:
    """Joint angles (radians, joint-map order) of an armature's current pose."""

    def __init__(self, obj, joint_map: JointMap, character=None) -> None:
        self.obj = obj
        self.joint_map = joint_map
        offsets = body_offsets(obj, character)
        groups: dict[str, list[tuple[int, int]]] = {}
        for index, joint in enumerate(joint_map.joints):
            if obj.pose.bones.get(joint.bone) is None:
                raise JointMapError(joint.name, f"armature '{obj.name}' has no bone "
                                    f"'{joint.bone}'", f"joints[{index}].bone")
            entries = groups.setdefault(joint.bone, [])
            axis = AXES.index(joint.axis)
            for other, other_axis in entries:
                if other_axis == axis:
                    raise JointMapError(joint.name, f"bone '{joint.bone}' axis {joint.axis} is "
                                        f"already read by '{joint_map.joints[other].name}'",
                                        f"joints[{index}].axis")
            entries.append((index, axis))
        self._bones = []
        for bone, entries in groups.items():
            mapped = [axis for _, axis in entries]
            order = tuple(mapped + [a for a in range(3) if a not in mapped])
            positions = tuple((index, order.index(axis)) for index, axis in entries)
            self._bones.append((bone, offsets.get(bone, np.eye(3)), order, positions))

    def angles(self) -> np.ndarray:
        """Read each mapped bone's rotation from its rest pose (matrix_basis, any rotation mode)
        in its body frame, and decompose it about the mapped axes."""
        out = np.zeros(len(self.joint_map))
        bones = self.obj.pose.bones
        for bone, offset, order, positions in self._bones:
            basis = np.array(bones[bone].matrix_basis.to_quaternion().to_matrix(),
                             dtype=np.float64)
            values = intrinsic_angles(offset @ basis @ offset.T, order)
            for index, position in positions:
                out[index] = values[position]
        return out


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
                 emulator=None, timeout: float = 1.0) -> None:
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
        self.not_executed: list = []  # robot.client.NotExecuted: what the robot will never run
        self.last_clamp = ""
        self.last_report: SendReport | None = None
        self.latest: DataLog | None = None
        self._goals: dict[int, tuple[int, ...]] = {}
        self._file = None
        self._writer = None

    @classmethod
    def start(cls, joint_map: JointMap, url: str = "", emulate: bool = False,
              **options) -> RobotSession:
        """Connect to `url`, or first start the robot emulator on a pty (for animators with no
        robot) with this joint map and connect to it; everything started is stopped on failure."""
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

    def send(self, angles) -> SendReport:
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
                goals = goal if len(goal) == len(self.joint_map) else ("",) * len(self.joint_map)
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
class PoseStreamer:
    """One posture per frame from a source, at the scene frame rate.

    TAKE plays the character's animation as it plays back (NLA takes and action), KEYFRAMES the
    active action alone (NLA off), LIVE reads the pose as it is (the running simulation writes
    it each tick; the frame is not changed). `frames` bounds the stream (0: the scene's frame
    range; LIVE then streams until stopped)."""

    def __init__(self, session: RobotSession, reader: PoseReader, scene, source: str,
                 frames: int = 0) -> None:
        if source not in SOURCES:
            raise StreamError(f"unknown source {source!r}: one of {', '.join(SOURCES)}")

        self.session = session
        self.reader = reader
        self.scene = scene
        self.source = source
        self.frame_rate = scene_fps(scene)
        obj = reader.obj
        animation = obj.animation_data
        self._animation = None
        self._use_nla = None
        self._start_frame = scene.frame_current
        if source == "KEYFRAMES" and (animation is None or animation.action is None):
            raise StreamError(f"'{obj.name}' has no action to stream: keyframe it, or stream "
                              f"the take or the live pose")
        if source == "TAKE" and (animation is None or (animation.action is None
                                                      and not len(animation.nla_tracks))):
            raise StreamError(f"'{obj.name}' has no take (NLA track) or action to stream")
        if source != "LIVE":
            self._animation = animation
            self._use_nla = animation.use_nla
            animation.use_nla = source == "TAKE"
            count = frames or scene.frame_end - scene.frame_start + 1
            self.frames: list[int] | None = list(range(scene.frame_start,
                                                       scene.frame_start + count))
        else:
            self.frames = list(range(frames)) if frames else None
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
        if self.source != "LIVE":
            self.scene.frame_set(self.frames[self.index])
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
        """Put the NLA setting and the frame back; wait for the last posture's log."""
        self.stop("stopped")
        if self._animation is not None:
            try:
                self._animation.use_nla = self._use_nla
            except ReferenceError:
                pass
            self._animation = None
            if self.scene.frame_current != self._start_frame:
                self.scene.frame_set(self._start_frame)
        if settle and not self.session.estopped:
            self.session.settle(settle)
        else:
            self.session.poll()


# -- the log as a plot ----------------------------------------------------------------------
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


def plot_log(csv_path: str | Path, png_path: str | Path, joint: str = "") -> Path:
    """Foot pressure (each sole's total) and motor goals and encoders against robot time, side
    by side in one PNG: `joint` (the panel's active motor) if it moved, and the motor whose goal
    moved most."""

    log = read_log(csv_path)
    if not len(log["seq"]):
        raise ValueError(f"'{csv_path}' has no data logs yet: stream or send a pose first")
    t = log["started_time"] - log["started_time"][0]
    half = PRESSURE_SENSORS // 2
    left = sum(log[f"pressure.{i}"] for i in range(half))
    right = sum(log[f"pressure.{i}"] for i in range(half, PRESSURE_SENSORS))
    pressure = line_plot({"left sole": (t, left), "right sole": (t, right)},
                         title="Foot pressure", x_label="robot time (s)", y_label="N")
    ranges = {}
    for name in (c[len("goal."):] for c in log if c.startswith("goal.")):
        goal = log[f"goal.{name}"]
        ranges[name] = float(np.nanmax(goal) - np.nanmin(goal)) if np.isfinite(goal).any() \
            else -1.0
    shown = [joint] if ranges.get(joint, -1.0) > 0 else []
    most = max(ranges, key=ranges.get)
    shown += [most] if most not in shown else []
    series = {}
    for name in shown:
        series[f"goal {name}"] = (t, log[f"goal.{name}"])
        series[f"encoder {name}"] = (t, log[f"encoder.{name}"])
    motion = line_plot(series, title="Goals and encoders", x_label="robot time (s)",
                       y_label="ticks")
    return save_png([pressure, motion], png_path)
