"""The Takes panel: bake the scene's frame range, list and play the takes."""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import re

import bpy

from ..ui.sidebar import SidebarPanel

# the name of the n-th take's NLA track and Action
TAKE_NAME = re.compile(r"Take (\d+)$")


class MOTIONNET_PT_takes(SidebarPanel, bpy.types.Panel):
    bl_label = "Takes"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        scene = context.scene
        row = layout.row(align=True)
        row.prop(scene, "frame_start", text="Start")
        row.prop(scene, "frame_end", text="End")
        layout.operator("motionnet.bake_take", icon="REC")
        obj = scene.motionnet.character
        animation = obj.animation_data if obj is not None else None
        if animation is None:
            return
        for track in animation.nla_tracks:
            if TAKE_NAME.match(track.name):
                row = layout.row(align=True)
                row.label(text=track.name, icon="NLA")
                row.prop(track, "mute", text="", icon="HIDE_ON" if track.mute else "HIDE_OFF")


classes = (MOTIONNET_PT_takes,)
