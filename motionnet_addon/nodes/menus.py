"""The node editor's Add menu for MotionNet trees: one submenu per node_tree category, then
Templates (ops_templates.MOTIONNET_MT_templates: shipped controllers and saved templates)."""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import bpy

from ...node_tree.kinds import KINDS
from .identity import TREE_IDNAME, kind_label, node_idname

CATEGORIES: dict[str, list[str]] = {}
for _kind in KINDS.values():
    CATEGORIES.setdefault(_kind.category, []).append(_kind.name)


def _add_node(layout: bpy.types.UILayout, idname: str, text: str) -> None:
    operator = layout.operator("node.add_node", text=text)
    operator.type = idname
    operator.use_transform = True


def _make_category_menu(category: str) -> type[bpy.types.Menu]:
    kinds = tuple(CATEGORIES[category])

    def draw(self: bpy.types.Menu, context: bpy.types.Context) -> None:
        for name in kinds:
            _add_node(self.layout, node_idname(name), kind_label(name))

    return type(f"MOTIONNET_MT_add_{category.lower()}", (bpy.types.Menu,), {
        "bl_idname": f"MOTIONNET_MT_add_{category.lower()}",
        "bl_label": category,
        "draw": draw,
    })


class MOTIONNET_MT_add_layout(bpy.types.Menu):
    """Frames and reroutes: layout only, ignored by the conversion to a Graph."""

    bl_idname = "MOTIONNET_MT_add_layout"
    bl_label = "Layout"

    def draw(self, context: bpy.types.Context) -> None:
        _add_node(self.layout, "NodeFrame", "Frame")
        _add_node(self.layout, "NodeReroute", "Reroute")


CATEGORY_MENUS = tuple(_make_category_menu(category) for category in CATEGORIES)


def draw_add_menu(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    """Appended to NODE_MT_add; draws only in a MotionNet tree."""
    space = context.space_data
    if getattr(space, "tree_type", "") != TREE_IDNAME:
        return
    layout = self.layout
    for menu in CATEGORY_MENUS + (MOTIONNET_MT_add_layout,):
        layout.menu(menu.bl_idname)
    layout.separator()
    layout.menu("MOTIONNET_MT_templates", icon="PRESET")


classes = CATEGORY_MENUS + (MOTIONNET_MT_add_layout,)


def register() -> None:
    bpy.types.NODE_MT_add.append(draw_add_menu)


def unregister() -> None:
    bpy.types.NODE_MT_add.remove(draw_add_menu)
