"""The controller panel of the MotionNet sidebar tab and the node editor's sidebar panel."""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import bpy

from ..ui.sidebar import SidebarPanel
from .identity import TREE_IDNAME, is_motionnet_node


class MOTIONNET_UL_exposed(bpy.types.UIList):
    """Exposed parameters: node, path and the search bounds."""

    def draw_item(self, context: bpy.types.Context, layout: bpy.types.UILayout,
                  data: bpy.types.AnyType, item: bpy.types.AnyType, icon: int,
                  active_data: bpy.types.AnyType, active_property: str, index: int = 0,
                  flt_flag: int = 0) -> None:
        row = layout.row(align=True)
        row.label(text=f"{item.node}: {item.path}")
        row.prop(item, "low", text="")
        row.prop(item, "high", text="")


def draw_exposed(layout: bpy.types.UILayout, tree: bpy.types.NodeTree) -> None:
    layout.label(text="Exposed parameters")
    row = layout.row()
    row.template_list("MOTIONNET_UL_exposed", "", tree, "exposed", tree, "exposed_index",
                      rows=3)
    row.operator("motionnet.exposed_remove", icon="REMOVE", text="")


class MOTIONNET_PT_controller(SidebarPanel, bpy.types.Panel):
    bl_label = "Controller"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet
        layout.prop(settings, "tree")
        row = layout.row(align=True)
        row.operator("motionnet.import_controller", text="Import", icon="IMPORT")
        row.operator("motionnet.export_controller", text="Export", icon="EXPORT")
        layout.menu("MOTIONNET_MT_templates", icon="PRESET")
        tree = settings.tree
        if tree is None:
            return
        layout.prop(tree, "controller_name")
        layout.operator("motionnet.check_tree", icon="CHECKMARK")
        draw_exposed(layout, tree)


class MOTIONNET_PT_node(bpy.types.Panel):
    """The selected node in full, and the tree's own settings."""

    bl_space_type = "NODE_EDITOR"
    bl_region_type = "UI"
    bl_category = "MotionNet"
    bl_label = "MotionNet"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return getattr(context.space_data, "tree_type", "") == TREE_IDNAME and \
            context.space_data.edit_tree is not None

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        tree = context.space_data.edit_tree
        node = context.active_node
        if node is not None and is_motionnet_node(node):
            box = layout.box()
            box.label(text=node.draw_label(), icon="NODE")
            box.context_pointer_set("node", node)
            node.draw_buttons_ext(context, box)
            box.operator("motionnet.expose_parameter", icon="DRIVER")
            if node.kind_name == "Group":
                box.operator("motionnet.group_edit", text="Edit Group", icon="NODETREE")
        layout.separator()
        if tree.is_group:
            layout.prop(tree, "group_name")
            layout.operator("motionnet.group_edit", text="Back to Parent", icon="FILE_PARENT")
        else:
            layout.prop(tree, "controller_name")
        layout.prop(tree, "description")
        layout.operator("motionnet.check_tree", icon="CHECKMARK")
        layout.menu("MOTIONNET_MT_templates", icon="PRESET")
        if not tree.is_group:
            draw_exposed(layout, tree)


classes = (MOTIONNET_UL_exposed, MOTIONNET_PT_controller, MOTIONNET_PT_node)
