"""A motion network as plain data: nodes, links, saved groups and exposed parameters.

`Graph` is what the Blender tree converts to and what the JSON format stores. `validate`
checks it before it runs and raises a typed `GraphError` naming the nodes and sockets
involved; `node_tree.network.compile_graph` turns a valid graph into a `Network`.

Layout (node locations, the editor's frames and reroutes, the reroutes a link passes through)
rides along for the node editor only: evaluation ignores it and so does equality.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any

from .channels import COMPONENTS, CONTROL_CHANNELS, FEEDBACK_CHANNELS
from .errors import (
    CycleError,
    GraphError,
    MissingInputError,
    SocketKindError,
    UnknownChannelError,
)
from .kinds import GROUP_KINDS, KINDS, NodeKind, control_target_kind
from .parameters import read_parameter
from .text import EXCERPT_LIMIT, excerpt


@dataclass
class Node:
    """One node. `location` ([x, y] in node-editor units, or None: not placed) is layout only:
    evaluation ignores it and so does equality, so moving a node never changes the graph."""

    id: str
    kind: str
    properties: dict = field(default_factory=dict)
    label: str = ""
    location: tuple[float, float] | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Link:
    """An output feeding an input. `via` (layout only, not part of equality) names the
    reroutes the link is drawn through in the editor, from source to target."""

    from_node: str
    from_socket: str
    to_node: str
    to_socket: str
    via: tuple[str, ...] = field(default=(), compare=False)

    def describe(self) -> str:
        return f"{self.from_node}.{self.from_socket} -> {self.to_node}.{self.to_socket}"


@dataclass(frozen=True)
class ExposedParameter:
    """A property value the sampling search may vary, within [low, high].

    `path` addresses a number inside the node's properties: "value", "value[1]", "threshold",
    "splines[0].keys[2].value", "splines[0].keys[2].time", "splines[0].keys[2].handle_left[1]",
    "keys[1].time" (a step function's key).
    """

    node: str
    path: str
    low: float
    high: float


@dataclass
class Group:
    """A saved sub-network: instantiated by Group nodes, e.g. one leg network for both legs.

    `inputs` and `outputs` are the interface: (socket name, kind) pairs. Inside `graph`, the
    GroupInput node's outputs carry the inputs and the GroupOutput node's inputs the outputs.
    """

    name: str
    graph: Graph
    inputs: tuple[tuple[str, str], ...] = ()
    outputs: tuple[tuple[str, str], ...] = ()
    description: str = ""


@dataclass
class Frame:
    """A node-editor frame (layout only): a labelled box around `nodes` (the ids of the nodes
    directly inside it), possibly inside the frame `parent`. `location` is the absolute editor
    location of its top-left corner and `size` its stored width and height, which Blender
    keeps when `shrink` is off and refits to its contents when on."""

    id: str
    label: str = ""
    location: tuple[float, float] = (0.0, 0.0)
    size: tuple[float, float] = (150.0, 100.0)
    parent: str | None = None
    nodes: tuple[str, ...] = ()
    label_size: int = 20
    shrink: bool = True


@dataclass
class Reroute:
    """A node-editor reroute point (layout only), at an absolute location, maybe in a frame.
    Links name the reroutes they pass through in `Link.via`."""

    id: str
    location: tuple[float, float] = (0.0, 0.0)
    parent: str | None = None


@dataclass
class Graph:
    nodes: list[Node] = field(default_factory=list)
    links: list[Link] = field(default_factory=list)
    groups: dict[str, Group] = field(default_factory=dict)
    exposed: list[ExposedParameter] = field(default_factory=list)
    name: str = "controller"
    description: str = ""
    # layout only: not compared, never evaluated (see `pruned_layout`)
    frames: list[Frame] = field(default_factory=list, compare=False)
    reroutes: list[Reroute] = field(default_factory=list, compare=False)

    def node(self, node_id: str) -> Node:
        for node in self.nodes:
            if node.id == node_id:
                return node
        raise GraphError(f"no node {excerpt(node_id)}", nodes=(node_id,))

    def add(self, node_id: str, kind: str, label: str = "", **properties: Any) -> Node:
        """Add a node with the kind's default properties, overridden by `properties`."""
        if kind not in KINDS:
            raise GraphError(f"node {excerpt(node_id)}: unknown node kind "
                             f"{excerpt(kind)}", nodes=(node_id,))
        values = {p.name: copy.deepcopy(p.default) for p in KINDS[kind].properties}
        values.update(properties)
        node = Node(node_id, kind, values, label)
        self.nodes.append(node)
        return node

    def link(self, source: str, target: str) -> Link:
        """Link "node.socket" to "node.socket"; a bare node name means its first socket."""
        from_node, from_socket = _split(source)
        to_node, to_socket = _split(target)
        if from_socket is None:
            from_socket = _sockets(self, self.node(from_node), "out")[0][0]
        if to_socket is None:
            to_socket = _sockets(self, self.node(to_node), "in")[0][0]
        link = Link(from_node, from_socket, to_node, to_socket)
        self.links.append(link)
        return link

    def expose(self, node: str, path: str, low: float, high: float) -> ExposedParameter:
        parameter = ExposedParameter(node, path, float(low), float(high))
        self.exposed.append(parameter)
        return parameter

    def copy(self) -> Graph:
        return copy.deepcopy(self)


@dataclass(frozen=True)
class Layout:
    """The part of a graph's frames, reroutes and link `via`s that fits its nodes and links."""

    frames: tuple[Frame, ...]
    reroutes: tuple[Reroute, ...]
    vias: tuple[tuple[str, ...], ...]  # one per link, () for a straight one


def pruned_layout(graph: Graph) -> Layout:
    """The graph's layout with whatever no longer fits dropped, deterministically.

    A graph edited in code can carry stale layout: a frame listing a node that was removed, a
    link copied into another graph together with its `via`. Layout must never stop a controller
    from being saved or built, so writers (JSON, Blender) use this instead of failing; reading
    a file is strict instead. Dropped: frames and reroutes whose id is empty or already taken
    (nodes, frames and reroutes share Blender's name space), unknown or cyclic `parent`s (set
    to None), frame members that are not nodes or are already in an earlier frame, and a
    link's whole `via` when it names an unknown reroute, one twice, or a reroute that an
    earlier link feeds from somewhere else (a reroute has one input).
    """
    taken = {node.id for node in graph.nodes}
    frames: list[Frame] = []
    for frame in graph.frames:
        if isinstance(frame.id, str) and frame.id and frame.id not in taken:
            taken.add(frame.id)
            frames.append(frame)
    reroutes: list[Reroute] = []
    for reroute in graph.reroutes:
        if isinstance(reroute.id, str) and reroute.id and reroute.id not in taken:
            taken.add(reroute.id)
            reroutes.append(reroute)
    frame_ids = {frame.id for frame in frames}

    def known_frame(parent: object) -> str | None:
        return parent if isinstance(parent, str) and parent in frame_ids else None

    parents = {frame.id: known_frame(frame.parent) for frame in frames}
    for frame in frames:  # break each cycle at the first of its frames in list order
        seen, current = {frame.id}, parents[frame.id]
        while current is not None and current not in seen:
            seen.add(current)
            current = parents[current]
        if current == frame.id:
            parents[frame.id] = None
    node_ids = {node.id for node in graph.nodes}
    placed: set[str] = set()
    kept_frames = []
    for frame in frames:
        members = []
        for node_id in frame.nodes:
            if isinstance(node_id, str) and node_id in node_ids and node_id not in placed:
                placed.add(node_id)
                members.append(node_id)
        kept_frames.append(Frame(frame.id, frame.label, frame.location, frame.size,
                                 parents[frame.id], tuple(members), frame.label_size,
                                 frame.shrink))
    kept_reroutes = tuple(Reroute(r.id, r.location, known_frame(r.parent)) for r in reroutes)
    reroute_ids = {reroute.id for reroute in reroutes}
    fed_by: dict[str, tuple] = {}
    vias = []
    for link in graph.links:
        via = tuple(link.via) if isinstance(link.via, (list, tuple)) else ()
        if not all(isinstance(r, str) and r in reroute_ids for r in via) or \
                len(set(via)) != len(via) or any(fed_by.get(r, source) != source
                                                 for r, source in via_feeds(link, via)):
            via = ()
        fed_by.update(via_feeds(link, via))
        vias.append(via)
    return Layout(tuple(kept_frames), kept_reroutes, tuple(vias))


def via_feeds(link: Link, via: tuple[str, ...]) -> list[tuple[str, tuple]]:
    """(reroute, what feeds it) along a link's via: the source socket feeds the first reroute
    as ("socket", node, socket), each reroute the next as ("reroute", id)."""
    sources = [("socket", link.from_node, link.from_socket)] + [("reroute", r) for r in via]
    return list(zip(via, sources, strict=False))


def _split(address: str) -> tuple[str, str | None]:
    if "." in address:
        node, socket = address.rsplit(".", 1)
        return node, socket
    return address, None


def _link_text(link: Link) -> str:
    """A link's text for a message: cut when its node names are huge."""
    text = link.describe()
    if len(text) <= 2 * EXCERPT_LIMIT:
        return text
    return f"{text[:EXCERPT_LIMIT]}... ({len(text)} characters)"


def kind_of(node: Node) -> NodeKind:
    try:
        return KINDS[node.kind]
    except KeyError:
        raise GraphError(f"node {excerpt(node.id)}: unknown node kind {excerpt(node.kind)}",
                         nodes=(node.id,)) from None


def _sockets(graph: Graph, node: Node, direction: str) -> list[tuple[str, str, bool, bool]]:
    """(name, kind, required, variadic) of a node's inputs or outputs, groups included."""
    kind = kind_of(node)
    if node.kind in GROUP_KINDS:
        group_name: Any = node.properties.get("group")  # a str unless the file is broken
        if node.kind == "Group":
            group = graph.groups.get(group_name)
            if group is None:
                raise GraphError(f"node {excerpt(node.id)}: no saved group {excerpt(group_name)}",
                                 nodes=(node.id,))
            interface = group.inputs if direction == "in" else group.outputs
            return [(name, sock_kind, True, False) for name, sock_kind in interface]
        interface = node.properties.get("interface", ())
        if (node.kind == "GroupInput") == (direction == "out"):
            return [(name, sock_kind, True, False) for name, sock_kind in interface]
        return []
    sockets = kind.inputs if direction == "in" else kind.outputs
    return [(s.name, s.kind, s.required, s.variadic) for s in sockets]


ACCEPTS = {
    "step": {"step"},
    "scalar": {"scalar", "step"},
    "vector": {"vector", "scalar"},
    "any": {"scalar", "vector", "step"},
}


def validate(graph: Graph) -> list[str]:
    """Check a graph (groups already inlined or not); return its nodes in evaluation order.

    Raises the first problem found as a GraphError subclass naming nodes and sockets.
    """
    ids = [node.id for node in graph.nodes]
    seen: set[str] = set()
    for node_id in ids:
        if not node_id:
            raise GraphError("a node has an empty id")
        if node_id in seen:
            raise GraphError(f"node id {excerpt(node_id)} is used twice", nodes=(node_id,))
        seen.add(node_id)
    nodes = {node.id: node for node in graph.nodes}
    inputs = {node.id: _sockets(graph, node, "in") for node in graph.nodes}
    outputs = {node.id: _sockets(graph, node, "out") for node in graph.nodes}
    for node in graph.nodes:
        _validate_properties(node)

    incoming: dict[tuple[str, str], list[Link]] = {}
    for link in graph.links:
        if link.from_node not in nodes or link.to_node not in nodes:
            missing = link.from_node if link.from_node not in nodes else link.to_node
            raise GraphError(f"link {_link_text(link)}: no node {excerpt(missing)} (dangling link)",
                             nodes=(missing,))
        if link.from_socket not in {s[0] for s in outputs[link.from_node]}:
            raise GraphError(
                f"link {_link_text(link)}: node {excerpt(link.from_node)} has no output "
                f"{excerpt(link.from_socket)}", nodes=(link.from_node,),
                sockets=(link.from_socket,))
        if link.to_socket not in {s[0] for s in inputs[link.to_node]}:
            raise GraphError(
                f"link {_link_text(link)}: node {excerpt(link.to_node)} has no input "
                f"{excerpt(link.to_socket)}", nodes=(link.to_node,), sockets=(link.to_socket,))
        incoming.setdefault((link.to_node, link.to_socket), []).append(link)

    order = _topological_order(graph, nodes)
    kinds: dict[tuple[str, str], str] = {}
    for node_id in order:
        node = nodes[node_id]
        linked_kinds: list[str | None] = []
        for name, sock_kind, required, variadic in inputs[node_id]:
            links = incoming.get((node_id, name), [])
            if len(links) > 1 and not variadic:
                raise GraphError(
                    f"node {excerpt(node_id)}: input {excerpt(name)} has {len(links)} links; it "
                    "takes one",
                    nodes=(node_id,), sockets=(name,))
            if not links and required:
                raise MissingInputError(f"node {excerpt(node_id)}: required input "
                                        f"{excerpt(name)} is not "
                                        f"linked", nodes=(node_id,), sockets=(name,))
            for link in links:
                source_kind = kinds[(link.from_node, link.from_socket)]
                if source_kind not in ACCEPTS[sock_kind]:
                    raise SocketKindError(
                        f"link {_link_text(link)}: a {source_kind} output cannot feed the "
                        f"{sock_kind} input {excerpt(name)} of {excerpt(node_id)}",
                        nodes=(link.from_node, node_id), sockets=(link.from_socket, name))
                linked_kinds.append(source_kind)
            if not links:
                linked_kinds.append(None)
        kind = kind_of(node)
        declared = [s[1] for s in outputs[node_id]]
        if kind.output_kinds is not None:
            resolved = kind.output_kinds(node.properties, linked_kinds)
            declared = [resolved[0] if d == "any" else d for d in declared]
        for (name, *_), out_kind in zip(outputs[node_id], declared, strict=True):
            kinds[(node_id, name)] = "scalar" if out_kind == "any" else out_kind
        if node.kind == "ControlOutput":
            _validate_targets(node, linked_kinds[0])
        if node.kind == "Modulation":
            _require_timed_step(graph, nodes, incoming, node_id)
    _validate_exposed(graph, nodes)
    return order


def _topological_order(graph: Graph, nodes: dict[str, Node]) -> list[str]:
    successors: dict[str, list[str]] = {node_id: [] for node_id in nodes}
    indegree = {node_id: 0 for node_id in nodes}
    for link in graph.links:
        successors[link.from_node].append(link.to_node)
        indegree[link.to_node] += 1
    ready = [node.id for node in graph.nodes if indegree[node.id] == 0]
    order = []
    while ready:
        node_id = ready.pop(0)
        order.append(node_id)
        for successor in successors[node_id]:
            indegree[successor] -= 1
            if indegree[successor] == 0:
                ready.append(successor)
    if len(order) != len(nodes):
        stuck = sorted(node_id for node_id, degree in indegree.items() if degree > 0)
        raise CycleError(
            f"links form a cycle through {', '.join(stuck)}; close loops through the physics "
            f"with a Feedback node instead", nodes=tuple(stuck))
    return order


def _require_timed_step(graph: Graph, nodes: dict[str, Node],
                        incoming: dict[tuple[str, str], list[Link]], node_id: str) -> None:
    """Modulation needs to know where each step starts and ends: a step function upstream."""
    links = incoming.get((node_id, "step"), [])
    source = nodes[links[0].from_node] if links else None
    while source is not None and source.kind == "Not":
        upstream = incoming.get((source.id, "step"), [])
        source = nodes[upstream[0].from_node] if upstream else None
    if source is None or source.kind not in ("StepFunction", "GaitClock", "GroupInput"):
        raise GraphError(
            f"node {excerpt(node_id)}: its step must come from a StepFunction or GaitClock "
            "(possibly "
            f"through Not), so each step's start and end are known", nodes=(node_id,),
            sockets=("step",))


def _validate_targets(node: Node, value_kind: str | None) -> None:
    targets = node.properties.get("targets") or ()
    if not targets:
        raise GraphError(f"node {excerpt(node.id)}: a ControlOutput needs at least one target",
                         nodes=(node.id,))
    for index, target in enumerate(targets):
        where = f"node {excerpt(node.id)} target {index}"
        channel = target.get("channel")
        if channel not in CONTROL_CHANNELS:
            raise UnknownChannelError(f"{where}: unknown control channel {excerpt(channel)}",
                                      nodes=(node.id,), sockets=("value",))
        spec = CONTROL_CHANNELS[channel]
        component = target.get("component") or None
        if component is not None and (spec.kind != "vector" or component not in COMPONENTS):
            raise GraphError(f"{where}: channel {excerpt(channel)} has no component "
                             f"{excerpt(component)}",
                             nodes=(node.id,))
        if spec.target in ("joint", "body") and not target.get("target"):
            raise GraphError(f"{where}: channel {excerpt(channel)} needs a target {spec.target}",
                             nodes=(node.id,))
        if spec.target == "none" and target.get("target"):
            raise GraphError(f"{where}: channel {excerpt(channel)} takes no target, got "
                             f"{excerpt(target['target'])}", nodes=(node.id,))
        wanted = control_target_kind(target)
        if value_kind is not None and value_kind not in ACCEPTS[wanted] and not (
                wanted == "vector" and value_kind == "vector"):
            raise SocketKindError(
                f"{where}: a {value_kind} value cannot drive the {wanted} channel "
                f"{excerpt(channel)}",
                nodes=(node.id,), sockets=("value",))
        scale = target.get("scale", 1.0)
        numbers = scale if isinstance(scale, (list, tuple)) else [scale]
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in numbers):
            raise GraphError(f"{where}: scale must be finite numbers, got {excerpt(scale)}",
                             nodes=(node.id,))


def _validate_properties(node: Node) -> None:
    if node.kind == "Feedback":
        channel = node.properties.get("channel")
        if channel not in FEEDBACK_CHANNELS:
            raise UnknownChannelError(f"node {excerpt(node.id)}: unknown feedback channel "
                                      f"{excerpt(channel)}",
                                      nodes=(node.id,))
        component = node.properties.get("component") or ""
        if component and (component not in COMPONENTS
                          or FEEDBACK_CHANNELS[channel].kind != "vector"):
            raise GraphError(f"node {excerpt(node.id)}: feedback channel {excerpt(channel)} has no "
                             f"component {excerpt(component)}", nodes=(node.id,))
    elif node.kind == "StepFunction":
        keys = node.properties.get("keys") or ()
        if len(keys) < 1:
            raise GraphError(f"node {excerpt(node.id)}: a step function needs a "
                             "key", nodes=(node.id,))
        times = [k[0] for k in keys]
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise GraphError(f"node {excerpt(node.id)}: step times must increase, got "
                             f"{excerpt(times)}",
                             nodes=(node.id,))
        if any(k[1] not in (0, 1, 0.0, 1.0, True, False) for k in keys):
            raise GraphError(f"node {excerpt(node.id)}: step levels must be 0 or "
                             "1", nodes=(node.id,))
    elif node.kind == "Trajectory":
        splines = node.properties.get("splines") or ()
        if len(splines) not in (1, 3):
            raise GraphError(f"node {excerpt(node.id)}: a trajectory has 1 or 3 splines, got "
                             f"{len(splines)}", nodes=(node.id,))
    elif node.kind == "SampledTrajectory":
        samples = node.properties.get("samples") or ()
        if not samples or not node.properties.get("rate", 0) > 0:
            raise GraphError(f"node {excerpt(node.id)}: needs samples and a positive rate",
                             nodes=(node.id,))
    elif node.kind == "Constant":
        value = node.properties.get("value")
        numbers = value if isinstance(value, (list, tuple)) else [value]
        if len(numbers) not in (1, 3) or not all(
                isinstance(v, (int, float)) and math.isfinite(v) for v in numbers):
            raise GraphError(f"node {excerpt(node.id)}: value must be a finite number or 3 numbers",
                             nodes=(node.id,))


def _validate_exposed(graph: Graph, nodes: dict[str, Node]) -> None:
    for parameter in graph.exposed:
        if parameter.node not in nodes:
            raise GraphError(f"exposed parameter {parameter.node}:{parameter.path}: no such "
                             f"node", nodes=(parameter.node,))
        read_parameter(nodes[parameter.node], parameter.path)
        if not parameter.low <= parameter.high:
            raise GraphError(f"exposed parameter {parameter.node}:{parameter.path}: low "
                             f"{parameter.low} above high {parameter.high}",
                             nodes=(parameter.node,))


def _check_interface(group: Group) -> None:
    """A group's declared sockets must be those of its GroupInput and GroupOutput nodes."""
    for kind, declared in (("GroupInput", group.inputs), ("GroupOutput", group.outputs)):
        for node in group.graph.nodes:
            if node.kind != kind:
                continue
            inside = tuple(tuple(pair) for pair in node.properties.get("interface", ()))
            if inside != tuple(tuple(pair) for pair in declared):
                raise GraphError(
                    f"group {excerpt(group.name)}: its {kind} node {excerpt(node.id)} has sockets "
                    f"{[name for name, _ in inside]} but the group declares "
                    f"{[name for name, _ in declared]}", nodes=(node.id,))


MAX_INLINED_NODES = 100_000  # far above any controller; nested groups multiply


def inlined_node_count(graph: Graph) -> int:
    """How many nodes `inline_groups` would make, computed without making them (each group
    counted once), so a file whose nested groups multiply fails before the work explodes."""
    counts: dict[str, int] = {}

    def count(nodes: list[Node], depth: int) -> int:
        if depth > 16:
            raise GraphError("groups nest more than 16 deep (a group containing itself?)")
        total = 0
        for node in nodes:
            if node.kind in ("GroupInput", "GroupOutput") and depth:
                continue
            name: Any = node.properties.get("group") if node.kind == "Group" else None
            group = graph.groups.get(name) if isinstance(name, str) else None
            if group is None:
                total += 1  # not a group instance (or an unknown group, reported later)
                continue
            if name not in counts:
                counts[name] = count(group.graph.nodes, depth + 1)
            total += counts[name]
        return total

    return count(graph.nodes, 0)


def inline_groups(graph: Graph, depth: int = 0) -> Graph:
    """The graph with every Group node replaced by a copy of its saved sub-network.

    Inner nodes are named "<group node>/<inner node>", so errors still say where they are. A
    group input linked straight to a group output passes the outside link through. More than
    MAX_INLINED_NODES nodes in all is a GraphError naming the group node that makes most.
    """
    if depth > 16:
        raise GraphError("groups nest more than 16 deep (a group containing itself?)")
    if not any(node.kind == "Group" for node in graph.nodes):
        return graph
    if depth == 0:
        _check_inlined_size(graph)
    result = Graph(name=graph.name, description=graph.description, groups=graph.groups,
                   exposed=list(graph.exposed))
    inner_graphs: dict[str, Graph] = {}
    for node in graph.nodes:
        if node.kind != "Group":
            result.nodes.append(copy.deepcopy(node))
            continue
        group_name: Any = node.properties.get("group")
        group = graph.groups.get(group_name)
        if group is None:
            raise GraphError(f"node {excerpt(node.id)}: no saved group "
                             f"{excerpt(node.properties.get('group'))}", nodes=(node.id,))
        _check_interface(group)
        inner = inline_groups(Graph(nodes=group.graph.nodes, links=group.graph.links,
                                    groups=graph.groups), depth + 1)
        inner_graphs[node.id] = inner
        prefix = f"{node.id}/"
        kinds = {n.id: n.kind for n in inner.nodes}
        for inner_node in inner.nodes:
            if inner_node.kind not in ("GroupInput", "GroupOutput"):
                result.nodes.append(Node(prefix + inner_node.id, inner_node.kind,
                                         copy.deepcopy(inner_node.properties),
                                         inner_node.label))
        for link in inner.links:
            if "GroupInput" in (kinds.get(link.from_node), kinds.get(link.to_node)) or \
                    kinds.get(link.to_node) == "GroupOutput":
                continue  # rewired below to the outside
            result.links.append(Link(prefix + link.from_node, link.from_socket,
                                     prefix + link.to_node, link.to_socket))

    incoming: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for link in graph.links:
        incoming.setdefault((link.to_node, link.to_socket), []).append(
            (link.from_node, link.from_socket))

    def sources_of(node_id: str, socket: str, seen: frozenset) -> list[tuple[str, str]]:
        """The real outputs behind a group node's output: what feeds its GroupOutput socket
        inside, and through a pass-through (GroupInput straight to GroupOutput) what feeds
        the group node's input outside."""
        if (node_id, socket) in seen:
            raise CycleError(f"group node {excerpt(node_id)}: its output {excerpt(socket)} "
                             f"passes through the group back to itself (a cycle)",
                             nodes=(node_id,), sockets=(socket,))
        inner = inner_graphs[node_id]
        kinds = {n.id: n.kind for n in inner.nodes}
        found = []
        for k in inner.links:
            if kinds.get(k.to_node) != "GroupOutput" or k.to_socket != socket:
                continue
            if kinds.get(k.from_node) != "GroupInput":
                found.append((f"{node_id}/{k.from_node}", k.from_socket))
                continue
            for outer in incoming.get((node_id, k.from_socket), []):
                found.extend(sources_of(*outer, seen | {(node_id, socket)})
                             if outer[0] in inner_graphs else [outer])
        return found

    def boundary_in(node_id: str, socket: str) -> list[tuple[str, str]]:
        """What a group node's input feeds inside (pass-throughs left to the outputs)."""
        inner = inner_graphs[node_id]
        kinds = {n.id: n.kind for n in inner.nodes}
        return [(f"{node_id}/{k.to_node}", k.to_socket) for k in inner.links
                if kinds.get(k.from_node) == "GroupInput" and k.from_socket == socket
                and kinds.get(k.to_node) != "GroupOutput"]

    for link in graph.links:
        targets = [(link.to_node, link.to_socket)]
        if link.to_node in inner_graphs:
            targets = boundary_in(link.to_node, link.to_socket)
        sources = [(link.from_node, link.from_socket)]
        if link.from_node in inner_graphs:
            sources = sources_of(link.from_node, link.from_socket, frozenset())
            if not sources:
                raise MissingInputError(
                    f"group node {excerpt(link.from_node)}: its output "
                    f"{excerpt(link.from_socket)} is not linked inside the group, or passes "
                    f"through an input that is not linked", nodes=(link.from_node,),
                    sockets=(link.from_socket,))
        for from_node, from_socket in sources:
            for to_node, to_socket in targets:
                result.links.append(Link(from_node, from_socket, to_node, to_socket))
    return result


def _check_inlined_size(graph: Graph) -> None:
    total = inlined_node_count(graph)
    if total <= MAX_INLINED_NODES:
        return
    sizes = [(inlined_node_count(Graph(nodes=[node], groups=graph.groups)), node.id)
             for node in graph.nodes if node.kind == "Group"]
    size, node_id = max(sizes, key=lambda item: item[0])  # the first of the largest
    raise GraphError(f"the groups inline to {total} nodes, more than {MAX_INLINED_NODES}: "
                     f"group node {excerpt(node_id)} alone makes {size} (nested groups "
                     f"multiply)", nodes=(node_id,))
