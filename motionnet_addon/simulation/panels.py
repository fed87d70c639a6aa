"""The Simulation panel (the physics settings, the live run, the keyed pushes) and its Joint
Gains sub-panel (the character's per-joint gains, character/joint_gains.py)."""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

from typing import TYPE_CHECKING

import bpy

from ..character import joint_gains
from ..simulation.operators import ACTIVE
from ..ui.sidebar import SidebarPanel

if TYPE_CHECKING:
    from .props import MotionNetPush


class MOTIONNET_UL_pushes(bpy.types.UIList):
    """Keyed pushes: body, start frame, force and duration."""

    def draw_item(self, context: bpy.types.Context, layout: bpy.types.UILayout,
                  data: bpy.types.AnyType, item: MotionNetPush, icon: int,
                  active_data: bpy.types.AnyType, active_property: str, index: int = 0,
                  flt_flag: int = 0) -> None:
        row = layout.row(align=True)
        force = sum(f * f for f in item.force) ** 0.5
        row.label(text=f"{item.body or '?'}  {force:.0f} N", icon="FORCE_FORCE")
        row.prop(item, "frame", text="", emboss=False)
        row.label(text=f"{item.duration:g} s")


class MOTIONNET_PT_simulation(SidebarPanel, bpy.types.Panel):
    bl_label = "Simulation"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet
        column = layout.column(align=True)
        column.prop(settings, "physics_hz")
        column.prop(settings, "animation_hz")
        column = layout.column(align=True)
        column.prop(settings, "gravity")
        column.prop(settings, "friction")
        column.prop(settings, "stiffness")
        layout.operator("motionnet.simulate", icon="PLAY")
        running = ACTIVE["runner"] is not None
        box = layout.box()
        box.label(text="Push the active bone now" if running else
                  "Key a push at the current frame")
        row = box.row(align=True)
        row.prop(settings, "push_force", text="N")
        row.prop(settings, "push_duration", text="s")
        row = box.row(align=True)
        for direction, icon in (("FORWARD", "TRIA_UP"), ("BACKWARD", "TRIA_DOWN"),
                                ("LEFT", "TRIA_LEFT"), ("RIGHT", "TRIA_RIGHT")):
            row.operator("motionnet.push", text="", icon=icon).direction = direction
        box.label(text="Keyed pushes (every run and take)")
        row = box.row()
        row.template_list("MOTIONNET_UL_pushes", "", settings, "pushes", settings,
                          "push_index", rows=3)
        column = row.column(align=True)
        column.operator("motionnet.push_add", icon="ADD", text="")
        column.operator("motionnet.push_remove", icon="REMOVE", text="")
        if 0 <= settings.push_index < len(settings.pushes):
            item = settings.pushes[settings.push_index]
            column = box.column(align=True)
            column.prop(item, "body")
            column.prop(item, "frame")
            column.prop(item, "duration")
            column.prop(item, "force")
        if settings.status:
            layout.label(text=settings.status)


class MOTIONNET_PT_joint_gains(SidebarPanel, bpy.types.Panel):
    """Each joint's kp, kd and torque limit: the character's per-joint gains, which every run
    of it uses."""

    bl_label = "Joint Gains"
    bl_parent_id = "MOTIONNET_PT_simulation"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context: bpy.types.Context) -> None:
        joint_gains.draw(self.layout, context)


classes = (MOTIONNET_UL_pushes, MOTIONNET_PT_simulation, MOTIONNET_PT_joint_gains)
