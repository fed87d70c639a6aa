"""The Character panel of the MotionNet sidebar tab."""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import bpy

from ..ui.sidebar import SidebarPanel


class MOTIONNET_PT_character(SidebarPanel, bpy.types.Panel):
    bl_label = "Character"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet
        layout.prop(settings, "character")
        row = layout.row(align=True)
        row.operator("motionnet.add_humanoid", text="Add Humanoid", icon="ADD")
        row.operator("motionnet.import_mjcf", text="Import MJCF", icon="IMPORT")
        obj = settings.character
        if obj is not None:
            layout.label(text=f"{len(obj.data.bones)} bodies, from {obj.motionnet.source}")


classes = (MOTIONNET_PT_character,)
