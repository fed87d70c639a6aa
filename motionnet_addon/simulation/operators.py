"""Running the simulation: the modal Simulate operator, Push (now, or keyed into the scene),
the keyed pushes' list operators (Bake Take is in takes/).

The operators only drive `runner.SimulationRunner` and `takes.TakeBaker` (imported inside the
methods: MuJoCo loads when a run starts, not when the add-on is enabled); headless, `execute`
runs the same classes synchronously, since background Blender sends modal operators no events.
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import bpy

from ...node_tree.errors import GraphError
from ...physics.errors import PhysicsError
from .. import loader
from ..character.armature import PoseBackup, character_of
from ..errors import CharacterError, MotionNetError
from ..nodes.tree import set_errors
from ..ui import list_ops
from . import warmup

if TYPE_CHECKING:
    from ...physics.character import Character
    from .props import MotionNetPush, MotionNetSceneSettings
    from .runner import SimulationRunner, TickReport

# the interactive run, so Push can reach it
ACTIVE: dict[str, SimulationRunner | None] = {"runner": None}
BAKE_TICKS_PER_EVENT = 30


def _redraw(context: bpy.types.Context) -> None:
    screen = getattr(context, "screen", None)
    if screen is None:
        return
    for area in screen.areas:
        if area.type in ("VIEW_3D", "NODE_EDITOR"):
            area.tag_redraw()


def make_runner(operator: bpy.types.Operator, context: bpy.types.Context,
                write_pose: bool = True) -> SimulationRunner | None:
    """The scene's run, or None after reporting why it cannot start (errors on the nodes)."""
    PushError = loader.load('motionnet_addon.simulation.runner').PushError
    SimulationRunner = loader.load('motionnet_addon.simulation.runner').SimulationRunner

    scene = context.scene
    _prepare_step_kernel(operator, context)
    try:
        runner = SimulationRunner.from_scene(scene, write_pose=write_pose)
    except PushError as error:  # the push list's item, not a node
        operator.report({"ERROR"}, str(error))
        return None
    except (GraphError, MotionNetError) as error:
        if scene.motionnet.tree is not None:
            set_errors(scene.motionnet.tree, str(error), getattr(error, "nodes", ()))
        operator.report({"ERROR"}, str(error))
    except (PhysicsError, ValueError) as error:
        operator.report({"ERROR"}, str(error))
    else:
        for where, _ in runner.unscheduled:
            operator.report({"WARNING"}, f"{where} is before the start frame "
                                         f"{scene.frame_start}: this run does not include it")
        return runner
    return None


def _prepare_step_kernel(operator: bpy.types.Operator,
                         context: bpy.types.Context) -> None:
    """The controller's compiled step (physics/step_kernel.py), ready before the run starts.
    The add-on compiles it in the background once enabled (warmup.py); a run started before
    that is done waits for it under the wait cursor, and the first run says once what happened
    (compiled, with its time, or found in the cache)."""
    step_kernel = loader.load('physics.step_kernel')

    state = warmup.STATE
    manager = context.window_manager
    if state.running:
        manager.progress_begin(0, 1)
        try:
            warmup.wait()
        finally:
            manager.progress_end()
    if (state.prepared is not None or state.error) and not state.told:
        state.told = True
        if state.error:
            operator.report({"WARNING"}, "MotionNet: preparing the physics step in the "
                                         f"background failed ({state.error}); trying now")
        else:
            operator.report({"INFO"}, "MotionNet: physics step "
                                      + warmup.describe_background())
    if step_kernel.ready():
        return
    manager.progress_begin(0, 1)
    try:
        prepared = step_kernel.prepare()
    finally:
        manager.progress_end()
    operator.report({"INFO"}, "MotionNet: physics step " + warmup.describe(prepared))


class MOTIONNET_OT_simulate(bpy.types.Operator):
    """Simulate the character under its controller in real time.
    Esc/right-click: cancel and restore the pose. Space: pause. Enter: stop and keep the pose"""

    bl_idname = "motionnet.simulate"
    bl_label = "Simulate"
    bl_options = {"REGISTER"}

    seconds: bpy.props.FloatProperty(name="Seconds", default=10.0, min=0.0,
                                     description="how long to simulate when run without a "
                                     "window (headless)")

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        settings = context.scene.motionnet
        return settings.character is not None and settings.tree is not None and \
            ACTIVE["runner"] is None

    def execute(self, context: bpy.types.Context) -> set[str]:
        runner = make_runner(self, context)
        if runner is None:
            return {"CANCELLED"}
        report = runner.run(self.seconds)
        runner.finish()
        context.scene.motionnet.status = report.status_text()
        if not report.ok:
            self.report({"ERROR"}, report.error)
            return {"CANCELLED"}
        self.report({"INFO"}, report.status_text())
        return {"FINISHED"}

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if bpy.app.background or context.window is None:  # no events would ever come
            return self.execute(context)
        runner = make_runner(self, context)
        if runner is None:
            return {"CANCELLED"}
        self._runner = runner
        character = context.scene.motionnet.character
        self._backup = PoseBackup(character)
        # baked takes on the NLA would override the live pose: off for the run
        animation = character.animation_data
        self._nla = animation.use_nla if animation is not None else None
        if animation is not None:
            animation.use_nla = False
        self._paused = False
        manager = context.window_manager
        self._timer = manager.event_timer_add(1.0 / runner.settings.animation_hz,
                                              window=context.window)
        manager.modal_handler_add(self)
        ACTIVE["runner"] = runner
        runner.resume()
        return {"RUNNING_MODAL"}

    def modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        runner = self._runner
        if event.value == "PRESS" and event.type in ("ESC", "RIGHTMOUSE"):
            self._backup.restore()
            self._end(context, "cancelled, pose restored")
            return {"CANCELLED"}
        if event.value == "PRESS" and event.type in ("RET", "NUMPAD_ENTER"):
            self._end(context, "stopped")
            return {"FINISHED"}
        if event.value == "PRESS" and event.type == "SPACE":
            self._paused = not self._paused
            (runner.pause if self._paused else runner.resume)()
            self._status(context, runner.report())
            return {"RUNNING_MODAL"}
        if event.type == "TIMER" and not self._paused:
            try:
                report = runner.tick()
            except ReferenceError:  # the character was deleted during the run
                self._end(context, "the character is gone")
                return {"CANCELLED"}
            self._status(context, report)
            _redraw(context)
            if not report.ok:
                self.report({"ERROR"}, report.error)
                self._end(context, "stopped on an error")
                return {"CANCELLED"}
        return {"PASS_THROUGH"}

    def _status(self, context: bpy.types.Context, report: TickReport) -> None:
        text = report.status_text() + ("   PAUSED" if self._paused else "")
        context.workspace.status_text_set(
            text + "   [Space] pause  [Enter] keep  [Esc] cancel")

    def _end(self, context: bpy.types.Context, how: str) -> None:
        runner = self._runner
        context.window_manager.event_timer_remove(self._timer)
        character = context.scene.motionnet.character
        if self._nla is not None and character is not None and character.animation_data:
            character.animation_data.use_nla = self._nla
        context.workspace.status_text_set(None)
        runner.finish()
        context.scene.motionnet.status = f"{runner.report().status_text()} ({how})"
        ACTIVE["runner"] = None
        _redraw(context)


DIRECTIONS = {"FORWARD": (1.0, 0.0, 0.0), "BACKWARD": (-1.0, 0.0, 0.0),
              "LEFT": (0.0, 1.0, 0.0), "RIGHT": (0.0, -1.0, 0.0)}


def key_push(scene: bpy.types.Scene, body: str, force: Iterable[float], duration: float,
             frame: int | None = None) -> MotionNetPush:
    """A push item in the scene's list at `frame` (the current frame), made the active one."""
    settings = scene.motionnet
    item = settings.pushes.add()
    _set_push(item, scene, body, force, duration, frame)
    settings.push_index = len(settings.pushes) - 1
    return item


def _set_push(item: MotionNetPush, scene: bpy.types.Scene, body: str, force: Iterable[float],
              duration: float, frame: int | None) -> None:
    item.body = body
    item.force = tuple(force)
    item.frame = scene.frame_current if frame is None else frame
    item.duration = duration


class MOTIONNET_OT_push(bpy.types.Operator):
    """Push the active bone's body: at once during a running simulation; otherwise key the
    push at the current frame, so every run and baked take from the start frame includes it"""

    bl_idname = "motionnet.push"
    bl_label = "Push"
    bl_options = {"REGISTER", "UNDO"}

    direction: bpy.props.EnumProperty(
        name="Direction", description="during a run, in the character's heading frame; keyed, "
        "along the world axes (the humanoid faces +X at rest)",
        items=[(key, key.capitalize(), "") for key in DIRECTIONS])
    force: bpy.props.FloatProperty(name="Force", default=150.0, min=0.0, max=1e5,
                                   description="how hard to push (N)")
    duration: bpy.props.FloatProperty(name="Duration", default=0.2, min=0.01, unit="TIME",
                                      description="how long the push lasts (s)")

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        if ACTIVE["runner"] is not None:
            return True
        if context.scene.motionnet.character is None:
            cls.poll_message_set("choose a character in the MotionNet panel")
            return False
        return True

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        settings = context.scene.motionnet
        self.force, self.duration = settings.push_force, settings.push_duration
        return self.execute(context)

    def execute(self, context: bpy.types.Context) -> set[str]:
        force = tuple(self.force * c for c in DIRECTIONS[self.direction])
        runner = ACTIVE["runner"]
        if runner is not None:
            body = _active_body(context, runner.sim.character)
            runner.push(body, force, self.duration, heading=True)
            self.report({"INFO"}, f"pushed {body} {self.direction.lower()} with "
                                  f"{self.force:.0f} N")
            return {"FINISHED"}

        scene = context.scene
        try:
            character = character_of(scene.motionnet.character)
        except CharacterError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        body = _active_body(context, character)
        key_push(scene, body, force, self.duration)
        self.report({"INFO"}, f"keyed a push of {body} {self.direction.lower()} with "
                              f"{self.force:.0f} N at frame {scene.frame_current}")
        return {"FINISHED"}


def _active_body(context: bpy.types.Context, character: Character) -> str:
    """The active bone's body, else the root's child nearest the COM (the torso)."""
    names = {body.name for body in character.bodies}
    bone = getattr(context, "active_pose_bone", None) or getattr(context, "active_bone", None)
    if bone is not None and bone.name in names:
        return bone.name
    children = character.children(character.root.name)
    return max(children, key=lambda b: b.mass).name if children else character.root.name


def _push_owner(context: bpy.types.Context) -> MotionNetSceneSettings | None:
    settings = context.scene.motionnet
    return settings if settings.character is not None else None


def _fill_push(context: bpy.types.Context, settings: MotionNetSceneSettings,
               item: MotionNetPush) -> None:
    """The active bone's body (else the torso), forward with the panel's force and duration,
    at the current frame; CharacterError when the character's bones do not match it."""

    body = _active_body(context, character_of(settings.character))
    _set_push(item, context.scene, body, (settings.push_force, 0.0, 0.0),
              settings.push_duration, None)


PUSHES = list_ops.declare(list_ops.ListSpec(
    "pushes", _push_owner, "pushes", "push_index", fill=_fill_push))
MOTIONNET_OT_push_add = list_ops.list_operator(
    PUSHES, "ADD", "motionnet.push_add", "Add Keyed Push",
    "Key a push at the current frame: the active bone's body (else the torso), forward "
    "with the Simulation panel's force and duration; edit it in the list")
MOTIONNET_OT_push_remove = list_ops.list_operator(
    PUSHES, "REMOVE", "motionnet.push_remove", "Remove Keyed Push",
    "Remove the selected keyed push")


classes = (MOTIONNET_OT_simulate, MOTIONNET_OT_push, MOTIONNET_OT_push_add,
           MOTIONNET_OT_push_remove)
