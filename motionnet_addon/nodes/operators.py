"""Node editor operators: targets, group interfaces, groups, exposed parameters, checks."""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

from collections.abc import Callable
from typing import cast

import bpy

from ...node_tree.errors import ParameterError
from ...node_tree.parameters import read_parameter
from ..ui import list_ops
from . import fcurves
from .convert import tree_to_graph
from .identity import (
    TREE_IDNAME,
    is_motionnet_node,
    node_idname,
    sync_all_group_sockets,
    updates_suspended,
)
from .tree import check_tree


def _node(context: bpy.types.Context) -> bpy.types.Node | None:
    node = getattr(context, "node", None) or getattr(context, "active_node", None)
    return node if node is not None and is_motionnet_node(node) else None


def _tree(context: bpy.types.Context) -> bpy.types.NodeTree | None:
    space = getattr(context, "space_data", None)
    tree = getattr(space, "edit_tree", None) or getattr(space, "node_tree", None)
    if tree is None:
        tree = context.scene.motionnet.tree
    return tree if tree is not None and tree.bl_idname == TREE_IDNAME else None


def _node_of_kind(*kinds: str) -> Callable[[bpy.types.Context], bpy.types.Node | None]:
    """The owner resolver of a node's list: the context's node when it is one of `kinds`."""

    def owner(context: bpy.types.Context) -> bpy.types.Node | None:
        node = _node(context)
        return node if node is not None and node.kind_name in kinds else None
    return owner


def _check_tree(context: bpy.types.Context, node: bpy.types.Node, action: str) -> None:
    check_tree(node.id_data)


def _name_socket(context: bpy.types.Context, node: bpy.types.Node,
                 item: bpy.types.PropertyGroup) -> None:
    """A new interface socket gets the first free name of value, value 2, ..."""
    names = {other.name for other in list(node.interface)[:-1]}
    name, count = "value", 1
    while name in names:
        count += 1
        name = f"value {count}"
    item.name = name


def _sync_group_sockets(context: bpy.types.Context, node: bpy.types.Node, action: str) -> None:
    sync_all_group_sockets()


TARGETS = list_ops.declare(list_ops.ListSpec(
    "targets", _node_of_kind("ControlOutput"), "targets", "targets_index",
    changed=_check_tree))
INTERFACE = list_ops.declare(list_ops.ListSpec(
    "interface", _node_of_kind("GroupInput", "GroupOutput"), "interface", "interface_index",
    fill=_name_socket, changed=_sync_group_sockets))
EXPOSED = list_ops.declare(list_ops.ListSpec("exposed", _tree, "exposed", "exposed_index"))

MOTIONNET_OT_target_add = list_ops.list_operator(
    TARGETS, "ADD", "motionnet.target_add", "Add Target",
    "Add a control target to the ControlOutput node")
MOTIONNET_OT_target_remove = list_ops.list_operator(
    TARGETS, "REMOVE", "motionnet.target_remove", "Remove Target",
    "Remove the selected control target")
MOTIONNET_OT_interface_add = list_ops.list_operator(
    INTERFACE, "ADD", "motionnet.interface_add", "Add Socket",
    "Add a socket to the group's interface")
MOTIONNET_OT_interface_remove = list_ops.list_operator(
    INTERFACE, "REMOVE", "motionnet.interface_remove", "Remove Socket",
    "Remove the selected socket from the group's interface")


def new_group_tree(name: str = "group") -> bpy.types.NodeTree:
    """A group tree with its GroupInput and GroupOutput nodes."""
    tree = bpy.data.node_groups.new(name, TREE_IDNAME)
    tree.is_group = True
    tree.group_name = tree.name
    with updates_suspended():
        inputs = tree.nodes.new(node_idname("GroupInput"))
        inputs.location = (-300.0, 0.0)
        outputs = tree.nodes.new(node_idname("GroupOutput"))
        outputs.location = (300.0, 0.0)
    return tree


class MOTIONNET_OT_group_new(bpy.types.Operator):
    """Create a new saved group (a sub-network with its own inputs and outputs)"""

    bl_idname = "motionnet.group_new"
    bl_label = "New Group"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        tree = new_group_tree()
        node = _node(context)
        if node is not None and node.kind_name == "Group":
            node.group_tree = tree
            owner = node.id_data
            if all(ref.tree != tree for ref in owner.groups):
                owner.groups.add().tree = tree
        return {"FINISHED"}


class MOTIONNET_OT_group_edit(bpy.types.Operator):
    """Open the active Group node's group, or go back up to the parent tree"""

    bl_idname = "motionnet.group_edit"
    bl_label = "Edit Group"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        space = context.space_data
        return getattr(space, "tree_type", "") == TREE_IDNAME

    def execute(self, context: bpy.types.Context) -> set[str]:
        space = context.space_data
        node = _node(context)
        if node is not None and node.kind_name == "Group" and node.group_tree is not None:
            space.path.append(node.group_tree, node=node)
        elif len(space.path) > 1:
            space.path.pop()
        return {"FINISHED"}


class MOTIONNET_OT_check_tree(bpy.types.Operator):
    """Validate the motion network as a simulation would; errors show on the nodes"""

    bl_idname = "motionnet.check_tree"
    bl_label = "Check Network"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return _tree(context) is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        message = check_tree(_tree(context))
        if message:
            self.report({"ERROR"}, message)
            return {"CANCELLED"}
        self.report({"INFO"}, "the network is valid")
        return {"FINISHED"}


class MOTIONNET_OT_expose_parameter(bpy.types.Operator):
    """Expose a number of the active node to the sampling search"""

    bl_idname = "motionnet.expose_parameter"
    bl_label = "Expose Parameter"
    bl_options = {"REGISTER", "UNDO"}

    path: bpy.props.StringProperty(
        name="Path", default="value",
        description="which number of the node the search varies: a property, or a path into "
        "it such as splines[0].keys[1].value or keys[1].time")
    low: bpy.props.FloatProperty(name="Low", default=-1.0,
                                 description="the smallest value the search tries")
    high: bpy.props.FloatProperty(name="High", default=1.0,
                                  description="the largest value the search tries (at least "
                                  "Low)")

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return _node(context) is not None

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context: bpy.types.Context) -> set[str]:
        node = cast(bpy.types.Node, _node(context))  # not None: poll()
        tree = node.id_data
        try:
            read_parameter(tree_to_graph(tree).node(node.name), self.path)
        except (ParameterError, ValueError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        item = tree.exposed.add()
        item.node, item.path, item.low, item.high = node.name, self.path, self.low, self.high
        tree.exposed_index = len(tree.exposed) - 1
        return {"FINISHED"}


MOTIONNET_OT_exposed_remove = list_ops.list_operator(
    EXPOSED, "REMOVE", "motionnet.exposed_remove", "Remove Exposed Parameter",
    "Remove the selected exposed parameter")


class MOTIONNET_OT_show_curves(bpy.types.Operator):
    """Show this node's F-curves in the Graph Editor of the scene's character"""

    bl_idname = "motionnet.show_curves"
    bl_label = "Edit Curves"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return _node(context) is not None and context.scene.motionnet.character is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        node = cast(bpy.types.Node, _node(context))  # not None: poll()
        character = context.scene.motionnet.character
        fcurves.assign_to_character(node.id_data, character)
        bag = fcurves.channelbag(node.id_data, create=True)
        mine = set(fcurves.node_fcurves(node.id_data, node.curve_name))
        for fcurve in bag.fcurves:
            fcurve.select = fcurve in mine
            fcurve.hide = False
        for obj in context.view_layer.objects:
            obj.select_set(obj == character)
        context.view_layer.objects.active = character
        return {"FINISHED"}


class MOTIONNET_OT_trajectory_components(bpy.types.Operator):
    """Make the Trajectory a scalar (one F-curve) or a vector (three F-curves)"""

    bl_idname = "motionnet.trajectory_components"
    bl_label = "Scalar/Vector"
    bl_options = {"REGISTER", "UNDO"}

    vector: bpy.props.BoolProperty(
        name="Vector", default=True,
        description="three F-curves (x, y, z; y and z start as copies of x) instead of one; "
        "off keeps only the x curve")

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        node = _node(context)
        return node is not None and node.kind_name == "Trajectory"

    def execute(self, context: bpy.types.Context) -> set[str]:
        node = cast(bpy.types.Node, _node(context))  # not None: poll()
        tree = node.id_data
        curves = fcurves.node_fcurves(tree, node.curve_name)
        if self.vector and len(curves) == 1:
            for index in (1, 2):  # y and z start as copies of x
                fcurves.copy_fcurve(curves[0], fcurves.new_fcurve(tree, node.curve_name, index,
                                                                  node.name))
        elif not self.vector and len(curves) > 1:
            bag = cast("bpy.types.ActionChannelbag", fcurves.channelbag(tree))  # holds `curves`
            for fcurve in curves[1:]:
                bag.fcurves.remove(fcurve)
        character = context.scene.motionnet.character
        if character is not None and context.scene.motionnet.tree == tree:
            fcurves.assign_to_character(tree, character)
        check_tree(tree)
        return {"FINISHED"}


classes = (
    MOTIONNET_OT_trajectory_components,
    MOTIONNET_OT_target_add,
    MOTIONNET_OT_target_remove,
    MOTIONNET_OT_interface_add,
    MOTIONNET_OT_interface_remove,
    MOTIONNET_OT_group_new,
    MOTIONNET_OT_group_edit,
    MOTIONNET_OT_check_tree,
    MOTIONNET_OT_expose_parameter,
    MOTIONNET_OT_exposed_remove,
    MOTIONNET_OT_show_curves,
)
