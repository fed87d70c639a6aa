"""MotionNet tree <-> node_tree.Graph, lossless for nodes, links, properties, exposed
parameters, groups and the layout.

The Graph is what the physics runs and what JSON stores; the tree is how the animator sees it.
Muted links are dropped. Each group is a group tree (`is_group`), referenced by Group nodes and
listed in the controller's `groups`. Layout (which the engine ignores) travels too: node
locations as `Node.location`, frames as `Graph.frames` (label, size, label size, shrink, parent
frame, the nodes directly inside), reroutes as `Graph.reroutes`, and the reroutes a link is
drawn through as `Link.via` (a link's ends are always real sockets: reroutes are followed
upstream). Every location is Blender's absolute one (`location_absolute`), for nodes, frames
and reroutes alike, so nothing moves when frames are nested differently. `graph_to_tree` builds
each reroute and each shared reroute segment once, parents nodes, reroutes and frames, puts
them at their locations and lays out the nodes without one in columns by depth, below the
placed ones. Only links from a real output to a real input exist in a Graph, so a reroute no
real output feeds, or one leading to no input, comes back unconnected; layout the graph no
longer fits (`pruned_layout`) is left out. Blender keeps locations and sizes as float32:
tree -> Graph -> tree is exact, Graph -> tree rounds to float32.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from typing import cast

import bpy

from ...node_tree.graph import (
    ExposedParameter,
    Frame,
    Graph,
    Group,
    Layout,
    Link,
    Node,
    Reroute,
    pruned_layout,
)
from ...node_tree.json_format import FRAME_RATE, graph_to_dict
from ...node_tree.kinds import KINDS
from ...node_tree.text import excerpt
from ..errors import ConversionError
from ..ui import exact
from . import fcurves
from . import props as node_props
from .identity import (
    TREE_IDNAME,
    group_interface,
    is_motionnet_node,
    node_idname,
    updates_suspended,
)

LAYOUT_DX, LAYOUT_DY = 260.0, 200.0
LAYOUT_IDNAMES = ("NodeFrame", "NodeReroute")
DOUBLE_LINK = "motionnet_double_link"  # marks the reroute that carries a repeated link
_Interface = tuple[tuple[str, str], ...]  # a group's (name, kind) sockets


# -- tree -> Graph ---------------------------------------------------------------------------
def tree_to_graph(tree: bpy.types.NodeTree, fps: float | None = None) -> Graph:
    """The controller as plain data; its groups (and theirs) included."""
    ctx = node_props.Context(fcurves.scene_fps() if fps is None else fps)
    graph = Graph(name=tree.controller_name if not tree.is_group else node_props.group_name(tree),
                  description=tree.description)
    _read_body(tree, ctx, graph)
    for group_tree in _groups_of(tree):
        name = node_props.group_name(group_tree)
        if name in graph.groups:
            raise ConversionError(f"two group trees are both called '{name}'")
        inner = Graph()  # as JSON reads it: a group's graph has no name of its own
        _read_body(group_tree, ctx, inner)
        graph.groups[name] = Group(name, inner, group_interface(group_tree, "GroupInput"),
                                   group_interface(group_tree, "GroupOutput"),
                                   group_tree.description)
    graph.exposed = [ExposedParameter(item.node, item.path, exact.get_float(item, "low", 0.0),
                                      exact.get_float(item, "high", 1.0))
                     for item in tree.exposed]
    return graph


def _groups_of(tree: bpy.types.NodeTree) -> list[bpy.types.NodeTree]:
    """The group trees a controller carries or uses, nested ones included, each once."""
    found: list[bpy.types.NodeTree] = []
    pending = deque([tree])
    while pending:
        current = pending.popleft()
        candidates = [ref.tree for ref in current.groups] + [
            node.group_tree for node in current.nodes
            if getattr(node, "kind_name", "") == "Group"]
        for candidate in candidates:
            if candidate is not None and candidate != tree and candidate not in found:
                found.append(candidate)
                pending.append(candidate)
    return found


def _read_body(tree: bpy.types.NodeTree, ctx: node_props.Context, graph: Graph) -> None:
    """The tree's nodes, links, frames and reroutes into `graph`."""
    members: dict[str, list[str]] = {}
    for node in tree.nodes:
        x, y = node.location_absolute
        location = (float(x), float(y))
        parent = node.parent.name if node.parent is not None else None
        if node.bl_idname == "NodeFrame":
            graph.frames.append(Frame(node.name, node.label, location,
                                      (float(node.width), float(node.height)), parent, (),
                                      int(node.label_size), bool(node.shrink)))
            continue
        if node.bl_idname == "NodeReroute":
            if not node.get(DOUBLE_LINK):
                graph.reroutes.append(Reroute(node.name, location, parent))
            continue
        if not is_motionnet_node(node):
            raise ConversionError(f"tree '{tree.name}': node '{node.name}' ({node.bl_idname}) "
                                  f"is not a MotionNet node", nodes=(node.name,))
        kind = KINDS[node.kind_name]
        graph.nodes.append(Node(node.name, kind.name,
                                node_props.read_properties(node, kind, ctx), node.label,
                                location))
        if parent is not None:
            members.setdefault(parent, []).append(node.name)
    graph.frames = [Frame(f.id, f.label, f.location, f.size, f.parent,
                          tuple(members.get(f.id, ())), f.label_size, f.shrink)
                    for f in graph.frames]
    for link in tree.links:
        if link.is_muted or link.to_node.bl_idname in LAYOUT_IDNAMES:
            continue
        source, via = _through_reroutes(link)
        if source is None:
            continue
        graph.links.append(Link(source.node.name, source.identifier, link.to_node.name,
                                link.to_socket.identifier, via))


def _through_reroutes(link: bpy.types.NodeLink
                      ) -> tuple[bpy.types.NodeSocket | None, tuple[str, ...]]:
    """The real output socket feeding `link` (None: unfed), following reroutes upstream, and
    the reroutes passed, in order from that socket to the link's target."""
    socket = link.from_socket
    passed: list[str] = []
    while socket.node.bl_idname == "NodeReroute":
        feeding = [k for k in socket.node.inputs[0].links if not k.is_muted]
        if not feeding or len(passed) > 1000:
            return None, ()
        if not socket.node.get(DOUBLE_LINK):
            passed.append(socket.node.name)
        socket = feeding[0].from_socket
    return socket, tuple(reversed(passed))


# -- Graph -> tree ---------------------------------------------------------------------------
def graph_to_tree(graph: Graph, fps: float | None = None,
                  name: str | None = None) -> bpy.types.NodeTree:
    """A new MotionNet tree (and group trees) for `graph`.

    On any failure everything created so far is removed again and the error re-raised, so a
    failed conversion leaves the file as it was.
    """
    ctx = node_props.Context(fcurves.scene_fps() if fps is None else fps)
    created: list[bpy.types.NodeTree] = []
    try:
        with updates_suspended():
            for group_name in _group_order(graph):
                _make_group_tree(graph.groups[group_name], ctx, created)
            tree = _new_tree(name or graph.name, created)
            tree.controller_name = graph.name
            tree.description = graph.description
            for group_name in sorted(graph.groups):
                tree.groups.add().tree = ctx.group_trees[group_name]
            _fill(tree, graph, ctx)
            for parameter in graph.exposed:
                item = tree.exposed.add()
                item.node, item.path = parameter.node, parameter.path
                exact.set_float(item, "low", parameter.low)
                exact.set_float(item, "high", parameter.high)
    except BaseException:
        remove_trees(created)
        raise
    return tree


def _make_group_tree(group: Group, ctx: node_props.Context,
                     created: list[bpy.types.NodeTree]) -> bpy.types.NodeTree:
    group_tree = _new_tree(group.name, created)
    group_tree.is_group = True
    group_tree.group_name = group.name
    group_tree.description = group.description
    _fill(group_tree, group.graph, ctx)
    ctx.group_trees[group.name] = group_tree
    return group_tree


def group_of_tree(group_tree: bpy.types.NodeTree, fps: float | None = None) -> Group:
    """A group tree as the Group a controller's `groups` would hold."""
    ctx = node_props.Context(fcurves.scene_fps() if fps is None else fps)
    inner = Graph()
    _read_body(group_tree, ctx, inner)
    return Group(node_props.group_name(group_tree), inner,
                 group_interface(group_tree, "GroupInput"),
                 group_interface(group_tree, "GroupOutput"), group_tree.description)


def insert_group(tree: bpy.types.NodeTree, graph: Graph, group_name: str,
                 location: tuple[float, float] = (0.0, 0.0),
                 fps: float | None = None) -> bpy.types.Node:
    """Add a Group node for `graph.groups[group_name]` to `tree`, with the group trees it needs.

    A group tree already in the file under the same name is used when it holds the same
    network (so a template added twice gives two instances of one group, as for two legs);
    otherwise (or when reusing it would make a group contain itself) the group gets a free
    name ("leg 2"). Returns the new node; on any failure everything created is removed again
    and the error re-raised.
    """
    ctx = node_props.Context(fcurves.scene_fps() if fps is None else fps)
    existing = {node_props.group_name(t): t for t in bpy.data.node_groups
                if t.bl_idname == TREE_IDNAME and t.is_group}
    created: list[bpy.types.NodeTree] = []
    node = None
    try:
        with updates_suspended():
            renamed: dict[str, str] = {}  # the template's group name -> its name here
            for name in _group_order(graph):
                group = _renamed_group(graph.groups[name], renamed)
                old = existing.get(name)
                if old is not None and old != tree and tree not in _groups_of(old) and \
                        _same_group(group_of_tree(old, ctx.fps), group):
                    renamed[name] = name
                    ctx.group_trees[name] = old  # what nested Group nodes look up
                    continue
                free, count = name, 1
                while free in existing or free in ctx.group_trees:
                    count += 1
                    free = f"{name} {count}"
                renamed[name] = free
                group = Group(free, group.graph, group.inputs, group.outputs, group.description)
                existing[free] = _make_group_tree(group, ctx, created)
            group_tree = ctx.group_trees[renamed[group_name]]
            node = tree.nodes.new(node_idname("Group"))
            node.group_tree = group_tree
            node.sync_sockets()
            node.location = location
            if all(ref.tree != group_tree for ref in tree.groups):
                tree.groups.add().tree = group_tree
    except BaseException:
        if node is not None:
            tree.nodes.remove(node)
        remove_trees(created)
        raise
    return node


def _renamed_group(group: Group, renamed: dict[str, str]) -> Group:
    """The group with its Group nodes pointing at the (possibly renamed) groups they use."""
    inner = group.graph.copy()
    for node in inner.nodes:
        if node.kind == "Group" and node.properties.get("group") in renamed:
            node.properties["group"] = renamed[node.properties["group"]]
    # (name, kind) pairs, made tuples where JSON gave lists: the type map(tuple) cannot tell
    return Group(group.name, inner, cast(_Interface, tuple(map(tuple, group.inputs))),
                 cast(_Interface, tuple(map(tuple, group.outputs))), group.description)


def _same_group(a: Group, b: Group) -> bool:
    def plain(group: Group) -> dict:
        data = graph_to_dict(Graph(nodes=group.graph.nodes, links=group.graph.links))
        for node in data["nodes"]:
            node.pop("location", None)
            # the frame rate keys were made at is not the network: a group read from this
            # scene has its rate, the same group from a file another (or none)
            properties = node["properties"]
            properties.pop(FRAME_RATE, None)
            for spline in properties.get("splines", ()):
                spline.pop(FRAME_RATE, None)
        return {"nodes": data["nodes"], "links": data["links"], "inputs": group.inputs,
                "outputs": group.outputs, "description": group.description}

    return plain(a) == plain(b)


def remove_trees(trees: Iterable[bpy.types.NodeTree]) -> None:
    """Remove trees and their curve actions (undoing a failed conversion or import)."""
    for tree in trees:
        try:
            action = tree.motionnet_action
        except ReferenceError:
            continue
        bpy.data.node_groups.remove(tree)
        if action is not None and action.users == 0:
            bpy.data.actions.remove(action)


def _new_tree(name: str, created: list[bpy.types.NodeTree]) -> bpy.types.NodeTree:
    tree = bpy.data.node_groups.new(name, TREE_IDNAME)
    created.append(tree)
    return tree


def _group_order(graph: Graph) -> list[str]:
    """Groups so that every group comes after the groups its Group nodes use."""
    order: list[str] = []
    visiting: set[str] = set()

    def visit(name: str) -> None:
        if name in order:
            return
        if name in visiting:
            raise ConversionError(f"group '{name}' contains itself")
        visiting.add(name)
        for node in graph.groups[name].graph.nodes:
            used = node.properties.get("group") if node.kind == "Group" else None
            if used in graph.groups:
                visit(used)
        visiting.discard(name)
        order.append(name)

    for name in sorted(graph.groups):
        visit(name)
    return order


def _fill(tree: bpy.types.NodeTree, graph: Graph, ctx: node_props.Context) -> None:
    """Add the graph's nodes, links, frames and reroutes to an empty tree."""
    layout = pruned_layout(graph)
    made = []
    for index, node in enumerate(graph.nodes):
        kind = KINDS.get(node.kind)
        if kind is None:
            raise ConversionError(f"node '{node.id}': unknown node kind '{node.kind}'",
                                  nodes=(node.id,))
        made.append(tree.nodes.new(node_idname(kind.name)))
        made[-1].name = f"\x01{index}"  # placeholder, so no id collides with a default name
    frames: list[bpy.types.Node] = []
    reroutes: list[bpy.types.Node] = []
    for items, idname, made_here, mark in ((layout.frames, "NodeFrame", frames, "\x02"),
                                           (layout.reroutes, "NodeReroute", reroutes, "\x03")):
        for index, _ in enumerate(items):
            made_here.append(tree.nodes.new(idname))
            made_here[-1].name = f"{mark}{index}"
    for blender_node, node in zip(made, graph.nodes, strict=True):
        blender_node.name = node.id
        if blender_node.name != node.id:
            raise ConversionError(f"node id '{node.id}' cannot be a Blender node name "
                                  f"(at most 63 bytes, unique)", nodes=(node.id,))
        blender_node.label = node.label
        if blender_node.label != node.label:
            raise ConversionError(f"node '{node.id}': its label is longer than Blender's 63 "
                                  f"bytes", nodes=(node.id,))
        if node.kind == "StepFunction":
            _check_step_frames(node, ctx.fps)
        if getattr(blender_node, "curve_name", ""):  # curves named after the label, as shown
            fcurves.remove_node_fcurves(tree, blender_node.curve_name)
            blender_node.curve_name = fcurves.unique_curve_name(
                tree, fcurves.curve_title(blender_node), keep=blender_node.curve_name)
        node_props.write_properties(blender_node, KINDS[node.kind], node.properties, ctx)
    by_id = {node.id: blender_node for blender_node, node in zip(made, graph.nodes, strict=True)}
    named: list[tuple[bpy.types.Node, Frame | Reroute]] = [
        *zip(frames, layout.frames, strict=True), *zip(reroutes, layout.reroutes, strict=True)]
    for blender_node, item in named:
        blender_node.name = item.id
        if blender_node.name != item.id:
            raise ConversionError(f"frame or reroute id '{item.id}' cannot be a Blender node "
                                  f"name (at most 63 bytes, unique)")
    for blender_node, frame in zip(frames, layout.frames, strict=True):
        blender_node.label = frame.label
        if blender_node.label != frame.label:
            raise ConversionError(f"frame '{frame.id}': its label is longer than Blender's 63 "
                                  f"bytes")
        blender_node.label_size = frame.label_size
        blender_node.shrink = frame.shrink
        blender_node.width, blender_node.height = frame.size
    frame_by_id = {frame.id: node for node, frame in zip(frames, layout.frames, strict=True)}
    reroute_by_id = {r.id: node for node, r in zip(reroutes, layout.reroutes, strict=True)}
    fed: set[str] = set()  # reroutes whose input is linked: shared segments are made once
    made_links: set[tuple[int, int]] = set()
    doubles = []
    for link, via in zip(graph.links, layout.vias, strict=True):
        source = _socket(by_id, link.from_node, link.from_socket, "outputs", link)
        target = _socket(by_id, link.to_node, link.to_socket, "inputs", link)
        for reroute_id in via:
            reroute = reroute_by_id[reroute_id]
            if reroute_id not in fed:
                tree.links.new(source, reroute.inputs[0])
                fed.add(reroute_id)
            source = reroute.outputs[0]
        pair = (source.as_pointer(), target.as_pointer())
        if pair in made_links:
            # Blender keeps one link per pair of sockets: Add(x, x) takes its second x through
            # a reroute of its own, which reading the tree passes over
            double = tree.nodes.new("NodeReroute")
            double[DOUBLE_LINK] = True
            tree.links.new(source, double.inputs[0])
            source = double.outputs[0]
            doubles.append((double, by_id[link.to_node]))
        made_links.add((source.as_pointer(), target.as_pointer()))
        tree.links.new(source, target)
    _layout(graph, by_id)
    _parent(layout, by_id, frame_by_id, reroute_by_id)
    for count, (double, target_node) in enumerate(doubles):
        x, y = target_node.location_absolute
        double.location_absolute = (x - 40.0, y - 20.0 * (count + 1))


def _check_step_frames(node: Node, fps: float) -> None:
    """Blender keeps a key's frame as a float32: keys that round to one frame (or past the
    float32 range) would make a step function that cannot run. Checked before it is made."""
    frames = fcurves.step_frames(node.properties.get("keys") or (), fps)
    for index, frame in enumerate(frames):
        time = float(node.properties["keys"][index][0])
        if not math.isfinite(frame):
            raise ConversionError(f"node {excerpt(node.id)}: step key {index} at {time!r} s is "
                                  f"beyond Blender's frame range at {fps:g} fps",
                                  nodes=(node.id,))
        if index and not frame > frames[index - 1]:
            before = float(node.properties["keys"][index - 1][0])
            raise ConversionError(f"node {excerpt(node.id)}: step key {index} at {time!r} s "
                                  f"falls on the frame of key {index - 1} ({before!r} s) in "
                                  f"Blender's float32 frames at {fps:g} fps; keys must be "
                                  f"further apart", nodes=(node.id,))


def _parent(layout: Layout, by_id: dict, frame_by_id: dict, reroute_by_id: dict) -> None:
    """Put nodes, reroutes and frames in their frames, keeping every absolute location.

    Blender stores a parented node's `location` relative to its frame; `location_absolute`
    is set last so a node lands where the Graph says whatever its frame's place.
    """
    placed = []
    for frame in layout.frames:
        blender_frame = frame_by_id[frame.id]
        if frame.parent is not None:
            blender_frame.parent = frame_by_id[frame.parent]
        placed.append((blender_frame, frame.location))
        for node_id in frame.nodes:
            node = by_id[node_id]
            placed.append((node, tuple(node.location_absolute)))
            node.parent = blender_frame
    for reroute in layout.reroutes:
        node = reroute_by_id[reroute.id]
        if reroute.parent is not None:
            node.parent = frame_by_id[reroute.parent]
        placed.append((node, reroute.location))
    for node, location in placed:
        node.location_absolute = location


def _socket(by_id: dict, node_id: str, socket: str, side: str,
            link: Link) -> bpy.types.NodeSocket:
    node = by_id.get(node_id)
    if node is None:
        raise ConversionError(f"link {link.describe()}: no node '{node_id}'", nodes=(node_id,))
    for candidate in getattr(node, side):
        if candidate.identifier == socket:
            return candidate
    raise ConversionError(f"link {link.describe()}: node '{node_id}' has no "
                          f"{side[:-1]} '{socket}'", nodes=(node_id,))


def _layout(graph: Graph, by_id: dict) -> None:
    """Nodes with a location go there; the others in columns by longest path from the inputs,
    rows in graph order, below the placed nodes (a file without locations: all of them)."""
    placed = [node for node in graph.nodes if node.location is not None]
    for node in placed:
        by_id[node.id].location = node.location
    if len(placed) == len(graph.nodes):
        return
    # a node's location is its top-left corner: start a node height below the lowest one
    top = min((node.location[1] for node in placed if node.location is not None),
              default=2 * LAYOUT_DY) - 2 * LAYOUT_DY
    depth = {node.id: 0 for node in graph.nodes}
    for _ in range(len(graph.nodes)):
        changed = False
        for link in graph.links:
            if link.from_node in depth and link.to_node in depth and \
                    depth[link.to_node] < depth[link.from_node] + 1 <= len(graph.nodes):
                depth[link.to_node] = depth[link.from_node] + 1
                changed = True
        if not changed:
            break
    rows: dict[int, int] = {}
    for node in graph.nodes:
        if node.location is not None:
            continue
        column = depth[node.id]
        row = rows.get(column, 0)
        rows[column] = row + 1
        by_id[node.id].location = (column * LAYOUT_DX, top - row * LAYOUT_DY)
