"""The "Search" panel of the MotionNet sidebar tab: spec, archive, workers, progress, plot, Play.

It only draws `scene.motionnet_search` (props.py) and the operators (operators.py); nothing is
computed while drawing.
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import math

import bpy

from ..ui.sidebar import SidebarPanel
from .operators import ACTIVE
from .props import default_folder


def _number(value: float) -> str:
    return "none" if math.isinf(value) else f"{value:.4g}"


class MOTIONNET_PT_search(SidebarPanel, bpy.types.Panel):
    bl_label = "Search"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet_search
        running = ACTIVE["job"] is not None
        column = layout.column()
        column.enabled = not running
        column.prop(settings, "source", text="")
        column.prop(settings, "spec_path")
        column.prop(settings, "archive_folder")
        if not settings.archive_folder and settings.spec_path:
            tree = context.scene.motionnet.tree if settings.source == "TREE" else None
            folder = default_folder(bpy.path.abspath(settings.spec_path),
                                    tree.name if tree is not None else "")
            column.label(text=f"in {folder}")
        row = column.row(align=True)
        row.prop(settings, "workers")
        row.prop(settings, "budget")
        column.prop(settings, "scheduler", icon="NETWORK_DRIVE")
        column.prop(settings, "fresh")
        if settings.spec_error:
            layout.label(text=settings.spec_error, icon="ERROR")
        if running:
            layout.operator("motionnet.search_cancel", icon="CANCEL", text="Cancel")
        else:
            layout.operator("motionnet.search", icon="PLAY")
        if settings.status:
            box = layout.box()
            box.label(text=settings.status, icon="SORTTIME" if running else "INFO")
            if settings.bounds:
                box.label(text=f"bounds {settings.bounds}")
            if settings.total:
                box.progress(factor=settings.rollouts / settings.total,
                             text=f"{settings.rollouts}/{settings.total} rollouts, "
                                  f"{settings.successes} successes")
        if settings.parameters:
            box = layout.box()
            box.label(text="Parameters: bounds [limits]" + (", played" if any(
                p.played for p in settings.parameters) else ""))
            for item in settings.parameters:
                row = box.row()
                row.label(text=item.name)
                text = f"{item.low:.3g}..{item.high:.3g} [{_number(item.limit_low)}.." \
                       f"{_number(item.limit_high)}]"
                row.label(text=text + (f"  {item.value:.4g}" if item.played else ""))
        if settings.objectives:
            box = layout.box()
            box.label(text="Play for an objective")
            box.prop(settings, "parameterised_path", text="")
            for item in settings.objectives:
                row = box.row()
                row.label(text=f"{item.name} ({item.low:.3g}..{item.high:.3g})")
                row.prop(item, "value", text="")
            box.operator("motionnet.play_objective", icon="DRIVER")
            row = box.row(align=True)
            row.operator("motionnet.simulate", icon="PLAY")
            row.operator("motionnet.bake_take", icon="REC")
        image = settings.plot_image
        if image is not None:
            box = layout.box()
            preview = image.preview_ensure()
            box.template_icon(icon_value=preview.icon_id, scale=10.0)
            box.operator("motionnet.search_show_plot", icon="IMAGE_DATA")


classes = (MOTIONNET_PT_search,)
