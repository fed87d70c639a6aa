"""Templates in the node editor's Add menu: the shipped controllers and the user's saved ones.

A template is a controller file (node_tree.json_format, the same schema). Two shapes:
- a whole controller (the shipped `controllers/*.json`, or a tree saved whole): choosing it
  loads it as a new tree, made the scene's controller and shown in the editor. It brings its
  own ControlOutputs, exposed parameters and curves (which show on the character only when it
  is the scene's controller), so merging it into another tree is not what it is for;
- a group template (saved from selected nodes, or from a group tree): a network that is one
  Group node, its group in `groups`. Choosing it adds a Group node to the tree being edited,
  at the cursor; a group already in the file with the same network is reused (two instances).

Both lists are read from their folders each time the menu opens (files are re-read only when
they change), so a controller added to `controllers/` or a file dropped into the templates
folder appears without code changes. JSON files without `schema_version` (search specs) are
not controllers and are left out. Saved templates go to `templates/` under the cache folder
(settings.cache_folder), or to $MOTIONNET_TEMPLATES_DIR when set (e.g. a studio's shared one).
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_MT_menu) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import copy
import json
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import bpy

from ...node_tree.errors import FormatError, GraphError
from ...node_tree.graph import Graph, Group, Link, Node, validate
from ...node_tree.json_format import loads, save
from ...node_tree.kinds import KINDS
from ...node_tree.network import compile_graph
from .. import loader
from ..errors import ConversionError
from ..io.operators import show_controller
from ..preferences import cache_folder
from .convert import graph_to_tree, group_of_tree, insert_group, tree_to_graph
from .identity import TREE_IDNAME, is_motionnet_node

SHIPPED_FOLDER = loader.EXTENSION_ROOT / "controllers"
TEMPLATES_ENV = "MOTIONNET_TEMPLATES_DIR"
TOOLTIP_CHARS = 300


def user_folder() -> Path:
    """Where saved templates go (created when the first one is saved)."""
    override = os.environ.get(TEMPLATES_ENV)
    if override:
        return Path(override)

    return Path(cache_folder()) / "templates"


# -- finding templates ----------------------------------------------------------------------
@dataclass(frozen=True)
class Template:
    path: str
    name: str
    description: str
    is_group: bool
    error: str = ""


_SCANNED: dict[str, tuple[tuple[int, int], Template | None]] = {}


def _peek(path: Path) -> Template | None:
    """What the menu shows of a file; None if it is not a controller file at all."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        return Template(str(path), path.stem, "", False, f"cannot be read: {error}")
    if not isinstance(data, dict) or "schema_version" not in data:
        return None
    nodes, name, description = data.get("nodes"), data.get("name"), data.get("description")
    nodes = nodes if isinstance(nodes, list) else []
    is_group = (len(nodes) == 1 and isinstance(nodes[0], dict)
                and nodes[0].get("kind") == "Group" and not data.get("links"))
    name = name if isinstance(name, str) and name else path.stem
    description = description if isinstance(description, str) else ""
    return Template(str(path), name, description, is_group)


def templates_in(folder: Path) -> list[Template]:
    """The templates of a folder, by name (a missing folder has none)."""
    found = []
    try:
        paths = sorted(folder.glob("*.json"))
    except OSError:
        return []
    for path in paths:
        try:
            stat = path.stat()
        except OSError:
            continue
        key = (stat.st_mtime_ns, stat.st_size)
        cached = _SCANNED.get(str(path))
        if cached is None or cached[0] != key:
            cached = _SCANNED[str(path)] = (key, _peek(path))
        if cached[1] is not None:
            found.append(cached[1])
    return sorted(found, key=lambda t: (t.name.lower(), t.path))


def _template_at(path: str) -> Template | None:
    cached = _SCANNED.get(path)
    if cached is None:
        templates_in(Path(path).parent)
        cached = _SCANNED.get(path)
    return None if cached is None else cached[1]


def tooltip(path: str) -> str:
    """The template's description (shortened) and what choosing it does."""
    template = _template_at(path)
    if template is None:
        return "Add this template"
    if template.error:
        return f"{Path(path).name} {template.error}"
    text = " ".join(template.description.split())
    if len(text) > TOOLTIP_CHARS:
        cut = text[:TOOLTIP_CHARS]
        text = cut[:cut.rfind(". ") + 1] if ". " in cut[60:] else cut.rstrip() + "..."
    action = ("Adds it as a Group node here" if template.is_group
              else "Loads it as a new controller tree (the scene's controller)")
    return f"{text}\n{action}" if text else action


# -- group templates ------------------------------------------------------------------------
def group_template_name(graph: Graph) -> str:
    """The group a group template adds; GraphError if the file is not a valid one."""

    if len(graph.nodes) != 1 or graph.nodes[0].kind != "Group" or graph.links:
        raise GraphError("a group template is a network of one Group node and no links")
    name = graph.nodes[0].properties.get("group")
    if name not in graph.groups:
        raise GraphError(f"no saved group '{name}'", nodes=(graph.nodes[0].id,))
    for group in graph.groups.values():
        body = Graph(nodes=group.graph.nodes, links=group.graph.links, groups=graph.groups)
        try:
            validate(body)
        except GraphError as error:
            raise type(error)(f"group '{group.name}': {error}", nodes=error.nodes) from None
        for kind, declared in (("GroupInput", group.inputs), ("GroupOutput", group.outputs)):
            for node in body.nodes:
                inside = tuple(tuple(p) for p in node.properties.get("interface", ()))
                if node.kind == kind and inside != tuple(tuple(p) for p in declared):
                    raise GraphError(f"group '{group.name}': its {kind} node '{node.id}' does "
                                     f"not match the group's sockets", nodes=(node.id,))
    return name


def _socket_kind(graph: Graph, node: Node, socket: str, side: str) -> str:
    interface: Iterable[tuple[str, str]]
    if node.kind == "Group":
        name = node.properties.get("group")
        group = graph.groups[name] if name in graph.groups else None
        interface = () if group is None else (group.inputs if side == "in" else group.outputs)
    elif node.kind in ("GroupInput", "GroupOutput"):
        interface = node.properties.get("interface", ())
    else:
        sockets = KINDS[node.kind].inputs if side == "in" else KINDS[node.kind].outputs
        interface = [(s.name, s.kind) for s in sockets]
    return next((kind for name, kind in interface if name == socket), "any")


def _one_kind(kinds: list[str], fallback: str) -> str:
    if "step" in kinds:
        return "step"
    specific = set(kinds) - {"any"}
    return specific.pop() if len(specific) == 1 and "any" not in kinds else fallback


def _used_groups(graph: Graph, nodes: Iterable[Node]) -> dict[str, Group]:
    """The saved groups `nodes` use, nested ones included."""
    found: dict[str, Group] = {}
    pending = [n.properties.get("group") for n in nodes if n.kind == "Group"]
    while pending:
        name = pending.pop()
        if name in found or name not in graph.groups:
            continue
        found[name] = graph.groups[name]
        pending += [n.properties.get("group") for n in graph.groups[name].graph.nodes
                    if n.kind == "Group"]
    return found


def group_from_selection(graph: Graph, selected: Iterable[str], name: str,
                         description: str = "") -> Graph:
    """A group template of the `selected` nodes of `graph`: links from outside become group
    inputs (one per outside output, named after its node), links to outside group outputs.

    Exposed parameters are not carried (a group has none). GraphError if it cannot be made.
    """

    chosen = [n for n in graph.nodes if n.id in set(selected)
              and n.kind not in ("GroupInput", "GroupOutput")]
    if not chosen:
        raise GraphError("select the MotionNet nodes to save as a group")
    ids = {n.id for n in chosen}
    nodes_by_id = {n.id: n for n in graph.nodes}
    in_name, out_name = "Group Input", "Group Output"
    while in_name in ids or out_name in ids:
        in_name, out_name = in_name + "_", out_name + "_"
    body = Graph(nodes=[copy.deepcopy(n) for n in chosen])
    sides: dict[str, dict[tuple[str, str], str]] = {"in": {}, "out": {}}
    kinds: dict[str, dict[str, list[str]]] = {"in": {}, "out": {}}
    fallback: dict[str, str] = {}

    def socket_name(side: str, node: str, socket: str) -> str:
        if (node, socket) not in sides[side]:
            base = node if socket == "value" else f"{node} {socket}"
            taken = set(sides[side].values())
            free, count = base, 1
            while free in taken:
                count += 1
                free = f"{base} {count}"
            sides[side][(node, socket)] = free
            kinds[side][free] = []
        return sides[side][(node, socket)]

    for link in graph.links:
        inside_from, inside_to = link.from_node in ids, link.to_node in ids
        if inside_from and inside_to:
            body.links.append(link)
        elif inside_to:
            socket = socket_name("in", link.from_node, link.from_socket)
            kinds["in"][socket].append(_socket_kind(graph, nodes_by_id[link.to_node],
                                                    link.to_socket, "in"))
            body.links.append(Link(in_name, socket, link.to_node, link.to_socket))
        elif inside_from:
            new = (link.from_node, link.from_socket) not in sides["out"]
            socket = socket_name("out", link.from_node, link.from_socket)
            kinds["out"][socket].append(_socket_kind(graph, nodes_by_id[link.to_node],
                                                     link.to_socket, "in"))
            fallback[socket] = _socket_kind(graph, nodes_by_id[link.from_node],
                                            link.from_socket, "out")
            if new:
                body.links.append(Link(link.from_node, link.from_socket, out_name, socket))
    inputs = tuple((s, _one_kind(k, "any")) for s, k in kinds["in"].items())
    outputs = tuple((s, _one_kind(k, fallback[s])) for s, k in kinds["out"].items())
    xs = [n.location[0] for n in chosen if n.location is not None] or [0.0]
    ys = [n.location[1] for n in chosen if n.location is not None] or [0.0]
    middle = (max(ys) + min(ys)) / 2.0
    body.nodes.insert(0, Node(in_name, "GroupInput", {"interface": inputs}, "",
                              (min(xs) - 300.0, middle)))
    body.nodes.append(Node(out_name, "GroupOutput", {"interface": outputs}, "",
                           (max(xs) + 300.0, middle)))
    groups = _used_groups(graph, chosen)
    if name in groups:
        raise GraphError(f"the selection uses a group called '{name}': choose another name")
    groups[name] = Group(name, body, inputs, outputs, description)
    return Graph(nodes=[Node(name, "Group", {"group": name}, "", (0.0, 0.0))],
                 groups=dict(sorted(groups.items())), name=name, description=description)


def group_of_group_tree(tree: bpy.types.NodeTree, name: str, description: str) -> Graph:
    """A group template of a whole group tree."""

    graph = tree_to_graph(tree)
    group = group_of_tree(tree)
    groups = dict(graph.groups)
    if name in groups:
        raise GraphError(f"the group uses a group called '{name}': choose another name")
    groups[name] = Group(name, group.graph, group.inputs, group.outputs,
                         description or group.description)
    return Graph(nodes=[Node(name, "Group", {"group": name}, "", (0.0, 0.0))],
                 groups=dict(sorted(groups.items())), name=name,
                 description=description or group.description)


# -- adding and saving ----------------------------------------------------------------------
def _editor_tree(context: bpy.types.Context) -> bpy.types.NodeTree | None:
    space = getattr(context, "space_data", None)
    if space is not None and getattr(space, "tree_type", "") == TREE_IDNAME and \
            space.edit_tree is not None:
        return space.edit_tree
    return None


def add_template(context: bpy.types.Context, path: str,
                 location: tuple[float, float] = (0.0, 0.0)
                 ) -> tuple[bpy.types.Node | bpy.types.NodeTree, str]:
    """Load or insert the template at `path`; returns (what was made, message).

    Raises FormatError, GraphError, ConversionError or OSError, having changed nothing.
    """

    text = Path(path).read_bytes()
    graph = loads(text, validate=False)  # a group template does not run on its own
    if len(graph.nodes) == 1 and graph.nodes[0].kind == "Group" and not graph.links:
        name = group_template_name(graph)
        tree = _editor_tree(context) or context.scene.motionnet.tree
        if tree is None:
            raise GraphError(f"open a MotionNet tree to add the group '{name}' to")
        node = insert_group(tree, graph, name, location)
        for other in tree.nodes:
            other.select = other == node
        tree.nodes.active = node
        return node, f"added group '{node.group_tree.name}' to '{tree.name}'"
    tree = graph_to_tree(loads(text))  # a whole controller must run: validated
    show_controller(context, tree, True)
    return tree, f"loaded '{tree.name}' as the scene's controller ({len(tree.nodes)} nodes)"


class MOTIONNET_OT_template_add(bpy.types.Operator):
    """Add a template to the motion network"""

    bl_idname = "motionnet.template_add"
    bl_label = "Add Template"
    bl_options = {"REGISTER", "UNDO"}

    filepath: bpy.props.StringProperty(name="File", options={"HIDDEN", "SKIP_SAVE"},
                                       subtype="FILE_PATH")
    location: bpy.props.FloatVectorProperty(name="Location", size=2,
                                            options={"HIDDEN", "SKIP_SAVE"})

    @classmethod
    def description(cls, context: bpy.types.Context,
                    properties: bpy.types.OperatorProperties) -> str:
        return tooltip(properties.filepath)

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        space = getattr(context, "space_data", None)
        cursor = getattr(space, "cursor_location", None)
        if cursor is not None:
            self.location = tuple(cursor)
        return self.execute(context)

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            _, message = add_template(context, self.filepath, tuple(self.location))
        except FormatError as error:
            self.report({"ERROR"}, f"template {self.filepath}: {error}")
            return {"CANCELLED"}
        except (GraphError, ConversionError, OSError) as error:
            self.report({"ERROR"}, f"cannot add the template {self.filepath}: {error}")
            return {"CANCELLED"}
        self.report({"INFO"}, message)
        return {"FINISHED"}


def _file_name(name: str) -> str:
    stem = re.sub(r"[^\w\- ]+", "_", name).strip(" ._")
    return f"{stem}.json" if stem else ""


def _selected(tree: bpy.types.NodeTree) -> list[str]:
    return [n.name for n in tree.nodes if n.select and is_motionnet_node(n)
            and n.kind_name not in ("GroupInput", "GroupOutput")]


def _save_tree(context: bpy.types.Context) -> bpy.types.NodeTree | None:
    return _editor_tree(context) or context.scene.motionnet.tree


class MOTIONNET_OT_template_save(bpy.types.Operator):
    """Save the motion network, or its selected nodes as a group, as a template in the Add
    menu"""

    bl_idname = "motionnet.template_save"
    bl_label = "Save as Template"
    bl_options = {"REGISTER"}

    name: bpy.props.StringProperty(name="Name", description="the template's name in the menu")
    # not `description`: that name is the operator's tooltip callback
    template_description: bpy.props.StringProperty(
        name="Description", description="shown as the menu item's tooltip")
    what: bpy.props.EnumProperty(name="Save", description="what the template holds", items=(
        ("TREE", "Whole Network", "the whole tree: a controller (or a group, for a group tree)"),
        ("SELECTION", "Selected Nodes as Group", "the selected nodes as one group; links "
                                                 "from and to the rest become its sockets"),
    ))
    overwrite: bpy.props.BoolProperty(name="Overwrite", description="replace a saved template "
                                      "of the same name")

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return _save_tree(context) is not None

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        tree = cast(bpy.types.NodeTree, _save_tree(context))  # not None: poll()
        selected = _selected(tree) if _editor_tree(context) is not None else []
        real = [n for n in tree.nodes if is_motionnet_node(n)]
        self.what = "SELECTION" if selected and len(selected) < len(real) else "TREE"
        if not self.name:
            self.name = "group" if self.what == "SELECTION" else (
                tree.group_name if tree.is_group else tree.controller_name) or tree.name
        if not self.template_description:
            self.template_description = tree.description if self.what == "TREE" else ""
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context: bpy.types.Context) -> set[str]:
        tree = cast(bpy.types.NodeTree, _save_tree(context))  # not None: poll()
        file_name = _file_name(self.name)
        if not file_name:
            self.report({"ERROR"}, f"'{self.name}' cannot name a template file")
            return {"CANCELLED"}
        path = user_folder() / file_name
        if path.exists() and not self.overwrite:
            self.report({"ERROR"}, f"a template {path} exists: tick Overwrite to replace it")
            return {"CANCELLED"}
        note = ""
        try:
            if self.what == "SELECTION":
                names = _selected(tree)
                whole = tree_to_graph(tree)
                graph = group_from_selection(whole, names, self.name, self.template_description)
                group_template_name(graph)
                dropped = sum(p.node in names for p in whole.exposed)
                if dropped:
                    note = f" ({dropped} exposed parameter{'s' * (dropped != 1)} not kept: " \
                           f"a group has none)"
            elif tree.is_group:
                graph = group_of_group_tree(tree, self.name, self.template_description)
                group_template_name(graph)
            else:
                graph = tree_to_graph(tree)
                graph.name = self.name
                graph.description = self.template_description or graph.description
                compile_graph(graph)  # a template must run when it is added
            path.parent.mkdir(parents=True, exist_ok=True)
            save(graph, path)
        except (GraphError, ConversionError, FormatError, OSError) as error:
            self.report({"ERROR"}, f"cannot save '{tree.name}' as a template: {error}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"saved template '{self.name}' to {path}{note}")
        return {"FINISHED"}


class MOTIONNET_MT_templates(bpy.types.Menu):
    """The shipped controllers, the user's saved templates, and saving one"""

    bl_idname = "MOTIONNET_MT_templates"
    bl_label = "Templates"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        shipped = templates_in(SHIPPED_FOLDER)
        saved = templates_in(user_folder())
        for template in shipped:
            _template_item(layout, template)
        if not shipped:
            layout.label(text="No shipped controllers found", icon="INFO")
        layout.separator()
        layout.label(text="Saved", icon="BOOKMARKS")
        for template in saved:
            _template_item(layout, template)
        if not saved:
            layout.label(text="Nothing saved yet")
        layout.separator()
        layout.operator(MOTIONNET_OT_template_save.bl_idname, icon="FILE_NEW")
        folder = user_folder()
        if folder.is_dir():
            layout.operator("wm.path_open", text="Open Templates Folder",
                            icon="FILE_FOLDER").filepath = str(folder)


def _template_item(layout: bpy.types.UILayout, template: Template) -> None:
    icon = "ERROR" if template.error else ("NODE" if template.is_group else "NODETREE")
    operator = layout.operator(MOTIONNET_OT_template_add.bl_idname, text=template.name,
                               icon=icon)
    operator.filepath = template.path


classes = (MOTIONNET_OT_template_add, MOTIONNET_OT_template_save, MOTIONNET_MT_templates)
