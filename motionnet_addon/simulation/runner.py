"""The simulation a MotionNet run steps: physics Simulation + NetworkController, one animation
tick per call, with the pose written to the armature.

The modal operator, the bake, the CLI and the tests all drive this class, so what they do is
the same code; it uses bpy only through the optional `PoseWriter` and the live node values.
A diverging simulation, or any physics or motion-network error while stepping, stops the run
with a report.

Pushes keyed into the scene (`scene.motionnet.pushes`) and the command line's `--push` are one
thing: a `physics.simulation.Push` (world force on a body from a start time for a duration),
checked all together and scheduled by `schedule_pushes` before the first tick, so the live run,
the bake and the CLI take push alike. A push keyed at frame F starts at (F - frame_start) / fps
seconds of the run, the time its take plays it at.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np

from ...node_tree.errors import NodeTreeError
from ...node_tree.graph import Graph
from ...node_tree.network import compile_graph
from ...physics.character import Character
from ...physics.control import ControlTargets
from ...physics.errors import PhysicsError
from ...physics.frames import heading_matrix
from ...physics.mjcf_build import WorldOptions
from ...physics.network_control import DeviceValues, NetworkController
from ...physics.simulation import Push, Simulation
from ..character.armature import PoseWriter, character_of
from ..errors import CharacterError, MotionNetError
from ..nodes import live
from ..nodes.convert import tree_to_graph
from ..nodes.fcurves import scene_fps

if TYPE_CHECKING:
    import bpy


class PushError(MotionNetError, ValueError):
    """A push that cannot be scheduled: the message names the push (its list item, or the
    command-line argument) and what is wrong with it."""


def check_push(push: Push, bodies: Iterable[str], where: str) -> None:
    """PushError naming `where` unless `push` is a push this character can receive."""
    names = list(bodies)
    if push.body not in names:
        shown = ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")
        raise PushError(f"{where}: the character has no body {push.body!r} (bodies: {shown})")
    force = tuple(push.force)
    if len(force) != 3 or not all(math.isfinite(f) for f in force):
        raise PushError(f"{where}: the force must be three finite numbers (N), got {force}")
    if not (math.isfinite(push.duration) and push.duration > 0):
        raise PushError(f"{where}: the duration must be a positive number of seconds, got "
                        f"{push.duration}")
    if not math.isfinite(push.start):
        raise PushError(f"{where}: the start must be a finite time, got {push.start}")


def keyed_pushes(scene: bpy.types.Scene, fps: float) -> list[tuple[str, Push]]:
    """The pushes keyed in `scene`'s MotionNet settings as (where, Push), start times in
    seconds from the scene's start frame (checked when they are scheduled)."""
    pushes = []
    for index, item in enumerate(scene.motionnet.pushes):
        where = f"push {index + 1} ({item.body or 'no body'} at frame {item.frame})"
        start = (item.frame - scene.frame_start) / fps
        # a size-3 vector property (check_push checks the length when it is scheduled)
        force = cast(tuple[float, float, float], tuple(float(f) for f in item.force))
        pushes.append((where, Push(item.body, force, start, float(item.duration))))
    return pushes


@dataclass(frozen=True)
class RunSettings:
    """The physics settings of a run (the Simulation panel)."""

    physics_hz: float = 1200.0
    animation_hz: float = 60.0
    gravity: float = 9.81
    friction: float = 0.9
    stiffness: float = 1.0

    @classmethod
    def of_scene(cls, scene: bpy.types.Scene) -> RunSettings:
        settings = scene.motionnet
        return cls(settings.physics_hz, settings.animation_hz, settings.gravity,
                   settings.friction, settings.stiffness)


@dataclass(frozen=True)
class TickReport:
    """Where a run is after a tick; `error` is set once it has stopped on a failure."""

    time: float
    real_time_factor: float
    fallen: bool
    falls: int
    error: str = ""

    @property
    def ok(self) -> bool:
        return not self.error

    def status_text(self) -> str:
        text = f"MotionNet  t = {self.time:6.2f} s   {self.real_time_factor:4.2f}x real time"
        text += "   FALLEN" if self.fallen else "   standing"
        if self.falls:
            text += f" ({self.falls} fall{'s' * (self.falls != 1)})"
        return text + (f"   STOPPED: {self.error}" if self.error else "")


class SimulationRunner:
    """One run of a character under a controller graph."""

    def __init__(self, character: Character, graph: Graph, settings: RunSettings = RunSettings(),
                 armature: bpy.types.Object | None = None,
                 tree: bpy.types.NodeTree | None = None) -> None:
        self.settings = settings
        self.graph = graph
        self.network = compile_graph(graph)  # GraphError names the nodes
        options = WorldOptions(physics_hz=settings.physics_hz, gravity=settings.gravity,
                               friction=settings.friction)
        self.sim = Simulation(character, options, settings.animation_hz)
        self.controller = NetworkController(
            self.sim, self.network, base=ControlTargets(stiffness=settings.stiffness))
        self.sim.controller = self.controller
        self.writer: PoseWriter | None = None
        if armature is not None:

            self.writer = PoseWriter(armature, character, self.sim.index.body_ids)
        self.tree = tree
        self.show_values = tree is not None
        self.start_com = self.sim.com_position()
        self.falls = 0
        self.fallen = False
        self.error = ""
        self.ticks = 0
        self.last_pose: tuple[np.ndarray, np.ndarray] | None = None
        self.scheduled: list[tuple[str, Push]] = []  # what schedule_pushes put in, in order
        self.unscheduled: list[tuple[str, Push]] = []  # pushes over before the run's time
        self._running_since: float | None = None
        self._wall = 0.0

    @classmethod
    def from_scene(cls, scene: bpy.types.Scene, fps: float | None = None,
                   write_pose: bool = True) -> SimulationRunner:
        """The run the scene's MotionNet settings describe (character, controller, physics,
        keyed pushes), its trajectories read in the scene's frames (`fps`: the scene's rate);
        PushError if a keyed push cannot be scheduled."""

        settings = scene.motionnet
        if settings.tree is None:
            raise CharacterError("choose a controller tree in the MotionNet panel")
        character = character_of(settings.character)
        fps = scene_fps(scene) if fps is None else fps
        graph = tree_to_graph(settings.tree, fps)
        runner = cls(character, graph, RunSettings.of_scene(scene),
                     settings.character if write_pose else None, settings.tree)
        runner.schedule_pushes(keyed_pushes(scene, fps))
        return runner

    # -- stepping ---------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self.sim.time

    def pause(self) -> None:
        if self._running_since is not None:
            self._wall += time.perf_counter() - self._running_since
            self._running_since = None

    def resume(self) -> None:
        if self._running_since is None:
            self._running_since = time.perf_counter()

    @property
    def real_time_factor(self) -> float:
        """Simulated time over the wall time spent running (pauses excluded)."""
        wall = self._wall + (time.perf_counter() - self._running_since
                             if self._running_since is not None else 0.0)
        return self.sim.time / wall if wall > 0 else 0.0

    def tick(self) -> TickReport:
        """One animation tick (physics_hz / animation_hz steps), then the pose write-back."""
        if self.error:
            return self.report()
        self.resume()
        try:
            self.sim.tick()
        except (PhysicsError, NodeTreeError) as error:  # diverged, ControlError, a node's
            self.error = str(error)  # EvaluationError: the run ends with the report
            self.pause()
            return self.report()
        self.ticks += 1
        fallen = self.sim.has_fallen()
        if fallen and not self.fallen:
            self.falls += 1
        self.fallen = fallen
        if self.writer is not None:
            self.last_pose = self.writer.write(self.sim)
        if self.show_values:
            live.publish(self.tree, self.node_values())
        return self.report()

    def run(self, seconds: float) -> TickReport:
        """Tick for `seconds` of simulated time (or until the run stops on an error)."""
        report = self.report()
        for _ in range(int(round(seconds * self.settings.animation_hz))):
            report = self.tick()
            if not report.ok:
                break
        self.pause()
        return report

    def report(self) -> TickReport:
        return TickReport(self.sim.time, self.real_time_factor, self.fallen, self.falls,
                          self.error)

    # -- interaction ------------------------------------------------------------------------
    @property
    def device_values(self) -> DeviceValues:
        """The run's device channel inputs (e.g. `hand_progress` from the Live hand network):
        write a value by channel name and the next tick's Feedback nodes read it."""
        return self.controller.device_values

    def schedule_pushes(self, pushes: Sequence[tuple[str, Push]]) -> None:
        """Schedule each (where, push) at its start time; all are checked first, so nothing
        is scheduled when one cannot be (PushError naming it). A push keyed before the run's
        current time (before the start frame) would push only in part, or not at all: it is
        left out and listed in `unscheduled`, for the operators to say so."""
        names = [body.name for body in self.sim.character.bodies]
        for where, push in pushes:
            check_push(push, names, where)
        now = self.sim.time
        for where, push in pushes:
            if push.start < now - 1e-9:
                self.unscheduled.append((where, push))
                continue
            self.sim.push(push.body, push.force, push.duration, start=push.start)
            self.scheduled.append((where, push))

    def push(self, body: str, force: Iterable[float], duration: float,
             heading: bool = False) -> None:
        """Push `body` with `force` (N, world; or in the character's heading frame)."""
        force = np.asarray(force, dtype=np.float64)
        if heading:
            force = heading_matrix(self.sim.data.xquat[self.sim.index.root_id]) @ force
        self.sim.push(body, force, duration)

    def distance(self) -> float:
        """How far the centre of mass has moved over the ground since the start (m)."""
        return float(np.linalg.norm((self.sim.com_position() - self.start_com)[:2]))

    def node_values(self) -> dict[str, str]:
        """Each top-level node's value at the last tick, formatted for display."""
        network = self.network
        t = network.time
        if not math.isfinite(t):
            return {}
        values = {}
        for node in self.graph.nodes:
            evaluator = network.evaluators.get(node.id)
            if evaluator is None:
                continue
            outputs = len(evaluator.kind.outputs)
            if outputs == 0:
                value = evaluator.get(0, t) if evaluator.inputs else None
            elif outputs == 1:
                value = evaluator.value(t)
            else:
                value = tuple(float(evaluator.value(t, i)) for i in range(outputs))
            values[node.id] = live.format_value(value)
        return values

    def finish(self) -> None:
        self.pause()
        if self.tree is not None:
            live.clear(self.tree)
