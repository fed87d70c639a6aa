"""The robot link's Blender side (thesis chapter 5): the session and stream of this Blender
session, and what reads Blender data for them. The session itself, the stream's stepping and the
default joint map are plain classes in `robot.session`.

- `ACTIVE` holds the connection and the running stream (at most one of each); `close_session`
  ends both, and `end_stream_on_load` ends the stream when a file is loaded.
- `PoseReader` turns the armature's pose bones into joint angles in joint-map order.
- `PoseStreamer` streams one posture per frame from the take, the keyframes or the live pose.
- `plot_log` draws the CSV log as a PNG.

Background Blender sends modal operators no events, so everything a stream does lives here and
in `robot.session`, and the operators only call it: the modal Stream operator on a timer,
headless `execute` in a loop, the tests directly.

Which angles a joint reads. A joint-map entry names a bone and an axis; the angle is the bone's
rotation away from its rest pose about that axis. For a bone that is a body of the character the
axes are the body's frame (the frame the character's joint axes are given in, where MuJoCo puts
its joints), not the bone's own axes: a bone points along its limb and so differs from its body
by a fixed rotation (`armature.PoseWriter.offsets`), and the foot's roll axis, for one, lies along
no bone axis. Read in the body frame, a hinge's angle is exactly MuJoCo's joint angle, so the live
simulation streams the simulated joint angles. Bones that are not bodies use their own axes.
Several entries on one bone read one rotation as intrinsic angles in map order
(`robot.session.bone_readings`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TypedDict, cast

import bpy
import numpy as np

from ...physics.character import Character
from ...physics.frames import rest_frames
from ...physics.rotation import intrinsic_angles
from ...robot.joint_map import JointMap
from ...robot.messages import PRESSURE_SENSORS
from ...robot.session import PostureStream, RobotSession, StreamError, bone_readings, read_log
from ..nodes.fcurves import scene_fps
from ..ui.plots import line_plot, save_png

SOURCES = ("TAKE", "KEYFRAMES", "LIVE")


class Active(TypedDict):
    """The robot connection and the running stream of this Blender session."""

    session: RobotSession | None
    streamer: PoseStreamer | None


# the robot connection and the running stream of this Blender session (at most one of each)
ACTIVE: Active = {"session": None, "streamer": None}


def close_session() -> None:
    """Stop the stream and close the connection (and the emulator it started)."""
    streamer, session = ACTIVE["streamer"], ACTIVE["session"]
    ACTIVE["streamer"] = ACTIVE["session"] = None
    if streamer is not None:
        streamer.stop("disconnected")
    if session is not None:
        session.close()


@bpy.app.handlers.persistent
def end_stream_on_load(*_args: object) -> None:
    """A new file ends the stream (its objects are going away); the connection stays."""
    streamer = ACTIVE["streamer"]
    ACTIVE["streamer"] = None
    if streamer is not None:
        streamer.stop("a file was loaded")


# -- reading the pose -----------------------------------------------------------------------
def body_offsets(obj: bpy.types.Object,
                 character: Character | None) -> dict[str, np.ndarray]:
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

    def __init__(self, obj: bpy.types.Object, joint_map: JointMap,
                 character: Character | None = None) -> None:
        self.obj = obj
        self.joint_map = joint_map
        offsets = body_offsets(obj, character)
        readings = bone_readings(joint_map, set(obj.pose.bones.keys()), obj.name)
        self._bones = [(reading, offsets.get(reading.bone, np.eye(3))) for reading in readings]

    def angles(self) -> np.ndarray:
        """Read each mapped bone's rotation from its rest pose (matrix_basis, any rotation mode)
        in its body frame, and decompose it about the mapped axes."""
        out = np.zeros(len(self.joint_map))
        bones = self.obj.pose.bones
        for reading, offset in self._bones:
            basis = np.array(bones[reading.bone].matrix_basis.to_quaternion().to_matrix(),
                             dtype=np.float64)
            values = intrinsic_angles(offset @ basis @ offset.T, reading.order)
            for index, position in reading.positions:
                out[index] = values[position]
        return out


# -- streaming --------------------------------------------------------------------------------
class PoseStreamer(PostureStream):
    """One posture per frame from a source, at the scene frame rate.

    TAKE plays the character's animation as it plays back (NLA takes and action), KEYFRAMES the
    active action alone (NLA off), LIVE reads the pose as it is (the running simulation writes
    it each tick; the frame is not changed). `frames` bounds the stream (0: the scene's frame
    range; LIVE then streams until stopped). `finish` puts the NLA setting and the frame back."""

    def __init__(self, session: RobotSession, reader: PoseReader, scene: bpy.types.Scene,
                 source: str, frames: int = 0) -> None:
        if source not in SOURCES:
            raise StreamError(f"unknown source {source!r}: one of {', '.join(SOURCES)}")
        self.scene = scene
        self.source = source
        frame_rate = scene_fps(scene)
        obj = reader.obj
        animation = obj.animation_data
        self._animation: bpy.types.AnimData | None = None
        self._use_nla: bool | None = None
        self._start_frame: int = scene.frame_current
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
            super().__init__(session, reader, frame_rate,
                             list(range(scene.frame_start, scene.frame_start + count)),
                             seek=scene.frame_set, restore=self._put_back)
        else:
            super().__init__(session, reader, frame_rate,
                             list(range(frames)) if frames else None)

    def _put_back(self) -> None:
        """The NLA setting and the frame as they were before the stream."""
        if self._animation is None:
            return
        try:
            self._animation.use_nla = self._use_nla
        except ReferenceError:
            pass
        self._animation = None
        if self.scene.frame_current != self._start_frame:
            self.scene.frame_set(self._start_frame)


# -- the log as a plot ----------------------------------------------------------------------
def _series(x: np.ndarray, y: np.ndarray) -> tuple[Sequence[float], Sequence[float]]:
    """An (x, y) series for `line_plot`, which takes arrays as they are (np.asarray)."""
    return cast(Sequence[float], x), cast(Sequence[float], y)


def plot_log(csv_path: str | Path, png_path: str | Path, joint: str = "") -> Path:
    """Foot pressure (each sole's total) and motor goals and encoders against robot time, side
    by side in one PNG: `joint` (the panel's active motor) if it moved, and the motor whose goal
    moved most."""

    log = read_log(csv_path)
    if not len(log["seq"]):
        raise ValueError(f"'{csv_path}' has no data logs yet: stream or send a pose first")
    t = log["started_time"] - log["started_time"][0]
    half = PRESSURE_SENSORS // 2
    left = sum((log[f"pressure.{i}"] for i in range(half)), np.zeros_like(t))
    right = sum((log[f"pressure.{i}"] for i in range(half, PRESSURE_SENSORS)), np.zeros_like(t))
    pressure = line_plot({"left sole": _series(t, left), "right sole": _series(t, right)},
                         title="Foot pressure", x_label="robot time (s)", y_label="N")
    ranges = {}
    for name in (c[len("goal."):] for c in log if c.startswith("goal.")):
        goal = log[f"goal.{name}"]
        ranges[name] = float(np.nanmax(goal) - np.nanmin(goal)) if np.isfinite(goal).any() \
            else -1.0
    shown = [joint] if ranges.get(joint, -1.0) > 0 else []
    most = max(ranges, key=lambda name: ranges[name])
    shown += [most] if most not in shown else []
    series = {}
    for name in shown:
        series[f"goal {name}"] = _series(t, log[f"goal.{name}"])
        series[f"encoder {name}"] = _series(t, log[f"encoder.{name}"])
    motion = line_plot(series, title="Goals and encoders", x_label="robot time (s)",
                       y_label="ticks")
    return save_png([pressure, motion], png_path)
