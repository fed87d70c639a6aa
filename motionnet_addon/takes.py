"""Baking a take: a simulated frame range recorded into a new Action on its own NLA track.

`TakeBaker` steps a `SimulationRunner` a chunk at a time (so a modal operator can show progress
and be cancelled between chunks) and records each tick's bone basis with `PoseWriter.compute`;
nothing touches Blender until `finish`, which writes all keys of each F-curve with one
`foreach_set` and adds the Action as "Take N" on a new NLA track, muting the older takes.
"""

from __future__ import annotations

import math
import re

import bpy
import numpy as np

from .fcurves import ensure_channelbag_for_slot
from .runner import SimulationRunner

TAKE_NAME = re.compile(r"Take (\d+)$")
_LINEAR = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value

# Blender 5.0's `fcurves.new` takes the group; 4.4/4.5 have no `group_name` parameter
_FCURVES_NEW_HAS_GROUP = "group_name" in bpy.types.ActionChannelbagFCurves.bl_rna.functions[
    "new"].parameters


def _new_grouped_fcurve(bag, path: str, index: int, group: str):
    """An F-curve of `bag` in the channel group `group` (made on first use)."""
    if _FCURVES_NEW_HAS_GROUP:
        return bag.fcurves.new(path, index=index, group_name=group)
    fcurve = bag.fcurves.new(path, index=index)
    fcurve.group = bag.groups.get(group) or bag.groups.new(group)
    return fcurve


def next_take_name(obj) -> str:
    """"Take N" after the highest take number on the object's NLA tracks."""
    numbers = [0]
    if obj.animation_data is not None:
        for track in obj.animation_data.nla_tracks:
            match = TAKE_NAME.match(track.name)
            if match:
                numbers.append(int(match.group(1)))
    return f"Take {max(numbers) + 1}"


class TakeBaker:
    """Simulates frames `frame_start`..`frame_end` of a scene running at `fps`."""

    def __init__(self, runner: SimulationRunner, obj, frame_start: int, frame_end: int,
                 fps: float) -> None:
        if frame_end <= frame_start:
            raise ValueError(f"the frame range {frame_start}..{frame_end} is empty")
        from .armature import PoseWriter

        self.runner = runner
        runner.show_values = False  # nobody watches the nodes during a bake
        self.obj = obj
        self.fps = fps
        self.frame_start = frame_start
        self.frame_end = frame_end
        self.writer = runner.writer or PoseWriter(obj, runner.sim.character,
                                                  runner.sim.index.body_ids)
        hz = runner.settings.animation_hz
        self.total_ticks = int(math.ceil((frame_end - frame_start) / fps * hz - 1e-9))
        self.names = [body.name for body in runner.sim.character.bodies]
        count = self.total_ticks + 1
        self.times = np.zeros(count)
        # raw body poses per tick; the bones' keys are computed in one batch by `finish`
        self.body_positions = np.zeros((count, len(self.names), 3))
        self.body_rotations = np.zeros((count, len(self.names), 4))
        self._body_ids = self.writer.body_ids
        self._record(0)
        self.done = 0

    def _record(self, index: int) -> None:
        data = self.runner.sim.data
        self.times[index] = data.time
        self.body_positions[index] = data.xpos[self._body_ids]
        self.body_rotations[index] = data.xquat[self._body_ids]

    @property
    def progress(self) -> float:
        return self.done / self.total_ticks

    def step(self, ticks: int) -> bool:
        """Simulate up to `ticks` more ticks; True when the range is done (or the run failed)."""
        runner = self.runner
        saved, runner.writer = runner.writer, None  # record only: the pose stays untouched
        try:
            while self.done < self.total_ticks and ticks > 0:
                report = runner.tick()
                if not report.ok:
                    return True
                self.done += 1
                ticks -= 1
                self._record(self.done)
        finally:
            runner.writer = saved
        return self.done >= self.total_ticks

    def finish(self, name: str | None = None):
        """Write what was simulated as a new Action on a new NLA track; returns the track."""
        obj = self.obj
        name = name or next_take_name(obj)
        count = self.done + 1
        self.locations, self.rotations = self.writer.compute_many(
            self.body_positions[:count], self.body_rotations[:count])
        frames = self.frame_start + (self.times[:count] - self.times[0]) * self.fps
        action = bpy.data.actions.new(name)
        slot = action.slots.new("OBJECT", obj.name)
        bag = ensure_channelbag_for_slot(action, slot)
        co = np.empty(2 * count, np.float32)
        co[0::2] = frames
        interpolation = np.full(count, _LINEAR, np.int32)
        for column, bone in enumerate(self.names):
            quoted = bpy.utils.escape_identifier(bone)
            for path, values in (("location", self.locations), ("rotation_quaternion",
                                                                 self.rotations)):
                for index in range(values.shape[2]):
                    fcurve = _new_grouped_fcurve(bag, f'pose.bones["{quoted}"].{path}', index,
                                                 bone)
                    fcurve.keyframe_points.add(count)
                    co[1::2] = values[:count, column, index]
                    fcurve.keyframe_points.foreach_set("co", co)
                    fcurve.keyframe_points.foreach_set("handle_left", co)
                    fcurve.keyframe_points.foreach_set("handle_right", co)
                    fcurve.keyframe_points.foreach_set("interpolation", interpolation)
        animation = obj.animation_data or obj.animation_data_create()
        for track in animation.nla_tracks:
            if TAKE_NAME.match(track.name):
                track.mute = True
        track = animation.nla_tracks.new()
        track.name = name
        strip = track.strips.new(name, int(self.frame_start), action)
        if hasattr(strip, "action_slot"):
            strip.action_slot = slot
        action["motionnet_take"] = {"simulated_seconds": float(self.times[count - 1]),
                                    "falls": self.runner.falls,
                                    "distance": self.runner.distance()}
        return track
