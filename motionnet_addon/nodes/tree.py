"""The MotionNet node editor: `MotionNetTree` and one node class per node_tree kind.

The node classes are generated from `node_tree.kinds.KINDS` (sockets, properties, docs), so
adding a kind to node_tree adds it here with no second list. A node that fails validation
carries the message in `motionnet_error` and draws it on itself; while a simulation runs each
node draws its current value (`live`).
"""

from __future__ import annotations

import textwrap
from collections.abc import Iterable
from typing import TYPE_CHECKING

import bpy

from ...node_tree.errors import GraphError
from ...node_tree.graph import ACCEPTS, inline_groups, validate
from ...node_tree.kinds import GROUP_KINDS, KINDS, NodeKind
from ...node_tree.network import compile_graph
from ..errors import ConversionError
from . import fcurves, live
from . import props as node_props
from .convert import tree_to_graph
from .identity import (
    TREE_IDNAME,
    group_interface,
    is_motionnet_node,
    kind_label,
    motionnet_trees,
    node_idname,
    sync_all_group_sockets,
    updates_are_suspended,
    updates_suspended,
)
from .sockets import socket_idname


# -- tree-level data ---------------------------------------------------------------------
class MotionNetExposedItem(bpy.types.PropertyGroup):
    """A property value the sampling search may vary, within [low, high]."""

    node: bpy.props.StringProperty(name="Node", description="the name of the node whose "
                                   "property the search varies")
    path: bpy.props.StringProperty(name="Path", description='e.g. "value", "threshold", '
                                   '"splines[0].keys[2].value", "keys[1].time"')
    low: node_props.exact.float_property("low", 0.0, name="Low",
                                         description="the smallest value the search tries")
    high: node_props.exact.float_property("high", 1.0, name="High",
                                          description="the largest value the search tries")


class MotionNetGroupRef(bpy.types.PropertyGroup):
    """A saved group a controller carries, used by its Group nodes or kept for later."""

    tree: bpy.props.PointerProperty(type=bpy.types.NodeTree,
                                    description="the saved group's node tree")


class MotionNetTree(bpy.types.NodeTree):
    """A motion network (thesis chapter 4): trajectories, feedback and operations driving
    the physics character's control channels."""

    bl_idname = TREE_IDNAME
    bl_label = "MotionNet"
    bl_icon = "OUTLINER_OB_ARMATURE"

    controller_name: bpy.props.StringProperty(name="Name", default="controller",
                                              description="the controller's name in its JSON")
    description: bpy.props.StringProperty(name="Description")
    is_group: bpy.props.BoolProperty(name="Group", description="a saved sub-network, used "
                                     "through Group nodes")
    group_name: bpy.props.StringProperty(name="Group Name", description="the name Group "
                                         "nodes and the JSON know this saved group by")
    motionnet_action: bpy.props.PointerProperty(type=bpy.types.Action, name="Curves",
                                                description="the Action holding the "
                                                "trajectory and step F-curves")
    groups: bpy.props.CollectionProperty(type=MotionNetGroupRef, description="the saved "
                                         "groups this controller carries in its JSON")
    exposed: bpy.props.CollectionProperty(type=MotionNetExposedItem, description="the "
                                          "properties the sampling search may vary")
    exposed_index: bpy.props.IntProperty(description="the exposed parameter selected in "
                                         "the list")

    def update(self) -> None:
        # While the add-on is disabled or re-enabled Blender may call this on a tree whose
        # Python class is gone, without the properties above: nothing to keep current then.
        if not updates_are_suspended() and hasattr(self, "is_group"):
            tree_changed(self)


# -- nodes -------------------------------------------------------------------------------
class MotionNetNodeBase:
    """Behaviour shared by every generated node class; `kind_name` selects the declaration."""

    kind_name = ""

    if TYPE_CHECKING:  # what the generated classes have: bpy.types.Node's and their properties
        id_data: bpy.types.NodeTree
        name: str
        label: str
        inputs: bpy.types.NodeInputs
        outputs: bpy.types.NodeOutputs
        motionnet_error: str
        curve_name: str  # kinds with F-curves
        group_tree: bpy.types.NodeTree | None  # Group
        interface: bpy.types.bpy_prop_collection  # GroupInput, GroupOutput

    @classmethod
    def poll(cls, ntree: bpy.types.NodeTree) -> bool:
        return ntree.bl_idname == TREE_IDNAME

    @property
    def kind(self) -> NodeKind:
        return KINDS[self.kind_name]

    def init(self, context: bpy.types.Context) -> None:
        kind = self.kind
        with updates_suspended():
            if _has_curves(kind):
                self.curve_name = fcurves.unique_curve_name(self.id_data,
                                                            fcurves.curve_title(self))
            self.sync_sockets()
            for decl in sorted(kind.properties, key=lambda d: d.type in node_props.CURVE_TYPES):
                node_props.adapter(kind.name, decl).init(self, decl)

    def copy(self, node: bpy.types.Node) -> None:
        """A duplicate gets its own F-curves (a copy of the original's)."""
        if not _has_curves(self.kind) or not node.curve_name:
            return
        source = fcurves.node_fcurves(node.id_data, node.curve_name)
        if self.curve_name and self.curve_name != node.curve_name:  # init made some already
            fcurves.remove_node_fcurves(self.id_data, self.curve_name)
        self.curve_name = fcurves.unique_curve_name(self.id_data, fcurves.curve_title(self))
        for index, fcurve in enumerate(source):
            target = fcurves.new_fcurve(self.id_data, self.curve_name, index,
                                        fcurves.curve_title(self))
            fcurves.copy_fcurve(fcurve, target)

    # sockets ---------------------------------------------------------------------------
    def wanted_sockets(self) -> tuple[list, list]:
        """(inputs, outputs) as (name, kind, variadic) triples."""
        kind = self.kind
        if kind.name == "Group":
            tree = self.group_tree
            if tree is None:
                return [], []
            return ([(n, k, False) for n, k in group_interface(tree, "GroupInput")],
                    [(n, k, False) for n, k in group_interface(tree, "GroupOutput")])
        if kind.name in ("GroupInput", "GroupOutput"):
            sockets = [(item.name, item.kind, False) for item in self.interface]
            return ([], sockets) if kind.name == "GroupInput" else (sockets, [])
        return ([(s.name, s.kind, s.variadic) for s in kind.inputs],
                [(s.name, s.kind, False) for s in kind.outputs])

    def sync_sockets(self) -> None:
        inputs, outputs = self.wanted_sockets()
        _sync(self.inputs, inputs, True)
        _sync(self.outputs, outputs, False)

    # drawing ---------------------------------------------------------------------------
    def draw_buttons(self, context: bpy.types.Context, layout: bpy.types.UILayout) -> None:
        self._draw_state(layout)
        for decl in self.kind.properties:
            if decl.type == "interface":
                continue
            node_props.adapter(self.kind_name, decl).draw(self, decl, layout, False)

    def draw_buttons_ext(self, context: bpy.types.Context,
                         layout: bpy.types.UILayout) -> None:
        """The sidebar: every property in full, and the kind's documentation."""
        self._draw_state(layout)
        for line in textwrap.wrap(self.kind.doc, 40):
            layout.label(text=line)
        for decl in self.kind.properties:
            node_props.adapter(self.kind_name, decl).draw(self, decl, layout, True)

    def _draw_state(self, layout: bpy.types.UILayout) -> None:
        if self.motionnet_error:
            column = layout.column(align=True)
            column.alert = True
            for index, line in enumerate(textwrap.wrap(self.motionnet_error, 36)):
                column.label(text=line, icon="ERROR" if index == 0 else "BLANK1")
        value = live.text(self.id_data, self.name)
        if value is not None:
            layout.label(text=f"= {value}", icon="PLAY")

    def draw_label(self) -> str:
        return self.label or kind_label(self.kind_name)


def _has_curves(kind: NodeKind) -> bool:
    return any(decl.type in node_props.CURVE_TYPES for decl in kind.properties)


def _sync(sockets: bpy.types.NodeInputs | bpy.types.NodeOutputs, wanted: list,
          is_input: bool) -> None:
    """Make `sockets` exactly `wanted`, keeping (and so keeping the links of) matching ones."""
    wanted_keys = [(name, socket_idname(kind)) for name, kind, _ in wanted]
    for socket in list(sockets):
        if (socket.identifier, socket.bl_idname) not in wanted_keys:
            sockets.remove(socket)
    present = {socket.identifier for socket in sockets}
    for name, kind, variadic in wanted:
        if name not in present:
            if is_input:
                sockets.new(socket_idname(kind), name, identifier=name,
                            use_multi_input=variadic)
            else:
                sockets.new(socket_idname(kind), name, identifier=name)
    for target, (name, _, _) in enumerate(wanted):
        current = [s.identifier for s in sockets].index(name)
        if current != target:
            sockets.move(current, target)


def _make_node_class(kind: NodeKind) -> type:
    annotations = {
        "motionnet_error": bpy.props.StringProperty(
            name="Error", description="why this node cannot run (empty when it can)"),
    }
    if _has_curves(kind):
        annotations["curve_name"] = bpy.props.StringProperty(
            name="Curve", description="custom property name prefix of this node's F-curves")
    for decl in kind.properties:
        annotations.update(node_props.adapter(kind.name, decl).annotations(decl))
    return type(node_idname(kind.name), (MotionNetNodeBase, bpy.types.Node), {
        "bl_idname": node_idname(kind.name),
        "bl_label": kind_label(kind.name),
        "bl_description": kind.doc,
        "bl_icon": "NODE",
        "__doc__": kind.doc,
        "kind_name": kind.name,
        "__annotations__": annotations,
    })


NODE_CLASSES = tuple(_make_node_class(kind) for kind in KINDS.values())


def tree_changed(tree: bpy.types.NodeTree) -> None:
    """Keep group sockets current and curve names after labels, mark links between
    incompatible sockets, show errors."""
    with updates_suspended():
        fcurves.sync_curve_names(tree)
        if tree.is_group:
            sync_all_group_sockets()
        else:
            for node in tree.nodes:
                if getattr(node, "kind_name", "") in GROUP_KINDS:
                    node.sync_sockets()
        _mark_links(tree)
        check_tree(tree)


def _socket_kind(socket: bpy.types.NodeSocket) -> str | None:
    return getattr(socket, "motionnet_kind", None)


def _mark_links(tree: bpy.types.NodeTree) -> None:
    for link in tree.links:
        source, target = _socket_kind(link.from_socket), _socket_kind(link.to_socket)
        valid = source is None or target is None or source == "any" or \
            source in ACCEPTS.get(target, ())
        if link.is_valid != valid:
            link.is_valid = valid


def check_tree(tree: bpy.types.NodeTree) -> str:
    """Validate the tree as the simulation would; put each error on its node(s).

    Returns the message of the first problem, "" when the tree can run.
    """

    message = ""
    marked: tuple[str, ...] = ()
    try:
        graph = tree_to_graph(tree)
        if tree.is_group:
            validate(inline_groups(graph))
        else:
            compile_graph(graph)
    except (GraphError, ConversionError) as error:
        message, marked = str(error), error.nodes
    except ValueError as error:  # ParameterError, SplineError
        message = str(error)
    set_errors(tree, message, marked)
    return message


def set_errors(tree: bpy.types.NodeTree, message: str, node_ids: Iterable[str]) -> None:
    """Show `message` on the named nodes (an inner node of a group marks its Group node)."""
    names = {node_id.split("/", 1)[0] for node_id in node_ids}
    with updates_suspended():
        for node in tree.nodes:
            if not is_motionnet_node(node):
                continue
            wanted = message if node.name in names else ""
            if node.motionnet_error != wanted:
                node.motionnet_error = wanted


# -- curves follow labels ----------------------------------------------------------------
# Editing a node's label does not update its tree, so Blender's message bus says when one
# changed; the subscription is dropped with every file load and made again after it.
_LABEL_OWNER = object()


def _labels_changed() -> None:
    with updates_suspended():
        for tree in motionnet_trees():
            fcurves.sync_curve_names(tree)


def _subscribe_labels() -> None:
    bpy.msgbus.clear_by_owner(_LABEL_OWNER)
    bpy.msgbus.subscribe_rna(key=(bpy.types.Node, "label"), owner=_LABEL_OWNER, args=(),
                             notify=_labels_changed)


@bpy.app.handlers.persistent
def _resubscribe_after_load(*_args: object) -> None:
    _subscribe_labels()


def register() -> None:
    _subscribe_labels()
    bpy.app.handlers.load_post.append(_resubscribe_after_load)


def unregister() -> None:
    bpy.msgbus.clear_by_owner(_LABEL_OWNER)
    if _resubscribe_after_load in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_resubscribe_after_load)


classes = (MotionNetExposedItem, MotionNetGroupRef, MotionNetTree) + NODE_CLASSES
