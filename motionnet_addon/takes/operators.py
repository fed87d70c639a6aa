"""Bake a take: simulate the scene's frame range into an Action on its own NLA track."""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import bpy

from .. import loader
from ..nodes.fcurves import scene_fps
from ..simulation.operators import ACTIVE, BAKE_TICKS_PER_EVENT, make_runner


class MOTIONNET_OT_bake_take(bpy.types.Operator):
    """Simulate the scene's frame range and record it as a new take (an Action on its own
    NLA track). Esc cancels"""

    bl_idname = "motionnet.bake_take"
    bl_label = "Bake Take"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        settings = context.scene.motionnet
        return settings.character is not None and settings.tree is not None and \
            ACTIVE["runner"] is None

    def _start(self, context: bpy.types.Context) -> bool:
        TakeBaker = loader.load('motionnet_addon.takes.bake').TakeBaker

        runner = make_runner(self, context, write_pose=False)
        if runner is None:
            return False
        scene = context.scene
        self._baker = TakeBaker(runner, scene.motionnet.character, scene.frame_start,
                                scene.frame_end, scene_fps(scene))
        for where, push in runner.scheduled:
            if push.start >= self._baker.seconds:
                self.report({"WARNING"}, f"{where} is after the end frame {scene.frame_end}: "
                                         f"the take does not include it")
        context.window_manager.progress_begin(0, self._baker.total_ticks)
        return True

    def _finish(self, context: bpy.types.Context) -> set[str]:
        baker = self._baker
        context.window_manager.progress_end()
        baker.runner.finish()
        if baker.runner.error:
            self.report({"ERROR"}, f"the take stopped: {baker.runner.error}")
        track = baker.finish()
        report = baker.runner.report()
        context.scene.motionnet.status = f"{track.name}: {report.status_text()}"
        self.report({"INFO"}, f"baked {track.name}: {baker.done} ticks, {report.falls} falls")
        return {"FINISHED"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        if not self._start(context):
            return {"CANCELLED"}
        while not self._baker.step(BAKE_TICKS_PER_EVENT):
            context.window_manager.progress_update(self._baker.done)
        return self._finish(context)

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if bpy.app.background or context.window is None:  # no events would ever come
            return self.execute(context)
        if not self._start(context):
            return {"CANCELLED"}
        self._timer = context.window_manager.event_timer_add(0.001, window=context.window)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if event.type == "ESC" and event.value == "PRESS":
            context.window_manager.event_timer_remove(self._timer)
            context.window_manager.progress_end()
            self._baker.runner.finish()
            self.report({"WARNING"}, "bake cancelled; nothing was written")
            return {"CANCELLED"}
        if event.type == "TIMER":
            done = self._baker.step(BAKE_TICKS_PER_EVENT)
            context.window_manager.progress_update(self._baker.done)
            if done:
                context.window_manager.event_timer_remove(self._timer)
                return self._finish(context)
        return {"RUNNING_MODAL"}


classes = (MOTIONNET_OT_bake_take,)
