"""Baking a take: a simulated frame range recorded into a new Action on its own NLA track.

The take is keyed at the scene's frame rate, whatever the simulation's own rates (1200 Hz
physics, 60 Hz network tick): the key at frame f holds the simulated pose at time
(f - frame_start) / fps. At 24, 25, 30, 60 fps (any rate dividing the physics rate) those times
are physics steps, often inside a tick, so the bodies are recorded at that step, exactly;
between steps (29.97 fps) the key interpolates the two steps around it, 1/1200 s apart.

`TakeBaker` steps a `SimulationRunner` a chunk of ticks at a time (so a modal operator can show
progress and be cancelled between chunks) and records the body poses at those steps; nothing
touches Blender until `finish`, which converts them to bone keys in one batch, writes all keys
of each F-curve with one `foreach_set` and adds the Action as "Take N" on a new NLA track,
muting the older takes.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, cast

import bpy
import numpy as np

from ..character.armature import PoseWriter
from ..nodes.fcurves import ensure_channelbag_for_slot
from ..simulation.runner import SimulationRunner
from .panels import TAKE_NAME

if TYPE_CHECKING:
    from ...physics.simulation import Simulation, StatefulController

_LINEAR = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value

# Blender 5.0's `fcurves.new` takes the group; 4.4/4.5 have no `group_name` parameter
_FCURVES_NEW_HAS_GROUP = "group_name" in bpy.types.ActionChannelbagFCurves.bl_rna.functions[
    "new"].parameters


def _new_grouped_fcurve(bag: bpy.types.ActionChannelbag, path: str, index: int,
                        group: str) -> bpy.types.FCurve:
    """An F-curve of `bag` in the channel group `group` (made on first use)."""
    if _FCURVES_NEW_HAS_GROUP:
        return bag.fcurves.new(path, index=index, group_name=group)
    fcurve = bag.fcurves.new(path, index=index)
    fcurve.group = bag.groups.get(group) or bag.groups.new(group)
    return fcurve


def next_take_name(obj: bpy.types.Object) -> str:
    """"Take N" after the highest take number on the object's NLA tracks."""
    numbers = [0]
    if obj.animation_data is not None:
        for track in obj.animation_data.nla_tracks:
            match = TAKE_NAME.match(track.name)
            if match:
                numbers.append(int(match.group(1)))
    return f"Take {max(numbers) + 1}"


class _StepRecorder:
    """The run's controller, with the baker looking on at every physics step.

    `before_step` runs between `mj_step1` and `mj_step2`, when the bodies' poses are those of
    the state at `data.time`: the moment to record a frame that falls inside a tick. Everything
    else is the controller's own."""

    def __init__(self, controller: StatefulController, baker: TakeBaker) -> None:
        self.controller = controller
        self.baker = baker

    def on_tick(self, sim: Simulation) -> None:
        self.controller.on_tick(sim)

    def before_step(self, sim: Simulation) -> None:
        self.baker._record_if_due()
        self.controller.before_step(sim)

    def get_state(self) -> object:
        return self.controller.get_state()

    def set_state(self, state: object) -> None:
        self.controller.set_state(state)


class TakeBaker:
    """Simulates frames `frame_start`..`frame_end` of a scene running at `fps` frames a second.

    The run starts at `frame_start` (simulated time 0 there, for the trajectories, the keyed
    pushes and the keys alike); the take lasts (frame_end - frame_start) / fps seconds at any
    frame rate."""

    def __init__(self, runner: SimulationRunner, obj: bpy.types.Object, frame_start: int,
                 frame_end: int, fps: float) -> None:
        if frame_end <= frame_start:
            raise ValueError(f"the frame range {frame_start}..{frame_end} is empty")
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"the frame rate must be a positive number, got {fps}")

        self.runner = runner
        runner.show_values = False  # nobody watches the nodes during a bake
        self.obj = obj
        self.fps = fps
        self.frame_start = int(frame_start)
        self.frame_end = int(frame_end)
        self.writer = runner.writer or PoseWriter(obj, runner.sim.character,
                                                  runner.sim.index.body_ids)
        sim = runner.sim
        self.seconds = (self.frame_end - self.frame_start) / fps
        self.total_ticks = int(math.ceil(self.seconds * runner.settings.animation_hz - 1e-9))
        self.names = [body.name for body in sim.character.bodies]
        self._timestep = sim.timestep
        self._start_step = self._step_now()
        # each frame's time in physics steps from the start: the steps below and above it,
        # the same step when the frame falls on one (24, 25, 30, 60 fps at 1200 Hz)
        self.frames = np.arange(self.frame_start, self.frame_end + 1)
        self.frame_times = (self.frames - self.frame_start) / fps
        steps = self.frame_times / self._timestep
        nearest = np.round(steps)
        on_step = np.abs(steps - nearest) <= 1e-6  # a nanosecond: float rounding only
        low = np.where(on_step, nearest, np.floor(steps)).astype(np.int64)
        high = np.where(on_step, nearest, np.ceil(steps)).astype(np.int64)
        self._weights = np.where(on_step, 0.0, steps - low)
        self._steps = np.unique(np.concatenate([low, high]))  # sorted: the steps to record
        self._low = np.searchsorted(self._steps, low)
        self._high = np.searchsorted(self._steps, high)
        count = len(self._steps)
        self.times = self._steps * self._timestep  # the recorded steps' times from the start
        # raw body poses per recorded step; the bones' keys are computed in one batch by `finish`
        self.body_positions = np.zeros((count, len(self.names), 3))
        self.body_rotations = np.zeros((count, len(self.names), 4))
        self._body_ids = self.writer.body_ids
        self.recorded = 0
        sim.forward()  # the poses of the current state (after a tick they lag one step)
        self._record_if_due()
        self.done = 0

    def _step_now(self) -> int:
        return int(round(self.runner.sim.data.time / self._timestep))

    def _record_if_due(self) -> None:
        """Record the bodies if the simulation is at the next step a frame needs."""
        if self.recorded < len(self._steps) and \
                self._step_now() - self._start_step == self._steps[self.recorded]:
            self._record(self.recorded)
            self.recorded += 1

    def _record(self, index: int) -> None:
        data = self.runner.sim.data
        self.body_positions[index] = data.xpos[self._body_ids]
        self.body_rotations[index] = data.xquat[self._body_ids]

    @property
    def progress(self) -> float:
        return self.done / self.total_ticks

    def step(self, ticks: int) -> bool:
        """Simulate up to `ticks` more ticks; True when the range is done (or the run failed)."""
        runner = self.runner
        sim = runner.sim
        saved, runner.writer = runner.writer, None  # record only: the pose stays untouched
        controller = sim.controller
        # the run's NetworkController (SimulationRunner sets it), which keeps a state
        sim.controller = _StepRecorder(cast("StatefulController", controller), self)
        try:
            while self.done < self.total_ticks and ticks > 0:
                report = runner.tick()
                if not report.ok:
                    return True
                self.done += 1
                ticks -= 1
            if self.done >= self.total_ticks and self.recorded < len(self._steps):
                sim.forward()  # the last frame ends the last tick: no step follows to see it
                self._record_if_due()
        finally:
            sim.controller = controller
            runner.writer = saved
        return self.done >= self.total_ticks

    def frame_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions (F, n, 3), quaternions (F, n, 4)) of the bodies at each frame simulated
        so far: the recorded step itself, or between two steps the interpolation of them."""
        count = int(np.count_nonzero(self._high < self.recorded))
        low, high = self._low[:count], self._high[:count]
        weight = self._weights[:count, None, None]
        positions = self.body_positions[low] * (1.0 - weight) + self.body_positions[high] * weight
        first, second = self.body_rotations[low], self.body_rotations[high]
        second = np.where(np.sum(first * second, axis=-1, keepdims=True) < 0, -second, second)
        blend = first * (1.0 - weight) + second * weight
        blend /= np.linalg.norm(blend, axis=-1, keepdims=True)
        rotations = np.where(weight == 0.0, first, blend)
        positions = np.where(weight == 0.0, self.body_positions[low], positions)
        return positions, rotations

    def finish(self, name: str | None = None) -> bpy.types.NlaTrack:
        """Write what was simulated as a new Action on a new NLA track; returns the track."""
        obj = self.obj
        name = name or next_take_name(obj)
        positions, rotations = self.frame_poses()
        count = len(positions)  # at least the first frame, recorded at the start
        self.locations, self.rotations = self.writer.compute_many(positions, rotations)
        frames = self.frames[:count]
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
        action["motionnet_take"] = {"simulated_seconds": float(self.frame_times[count - 1]),
                                    "fps": float(self.fps),
                                    "falls": self.runner.falls,
                                    "distance": self.runner.distance()}
        return track
