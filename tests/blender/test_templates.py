"""Templates in the Add menu: the shipped controllers (found in controllers/ at run time), the
user's saved templates, Save as Template, and failures that change nothing."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import bpy
import pytest
from motionnet.motionnet_addon.nodes import templates as ops_templates
from motionnet.motionnet_addon.nodes.convert import graph_to_tree, tree_to_graph
from motionnet.node_tree.json_format import load
from motionnet.node_tree.network import compile_graph

ROOT = Path(__file__).resolve().parents[2]
CONTROLLERS = ROOT / "controllers"


@pytest.fixture
def saved(monkeypatch, tmp_path):
    """An empty folder for the user's templates."""
    folder = tmp_path / "templates"
    monkeypatch.setenv(ops_templates.TEMPLATES_ENV, str(folder))
    return folder


def _datablocks() -> dict[str, list[str]]:
    return {name: sorted(item.name for item in getattr(bpy.data, name))
            for name in ("node_groups", "actions", "objects")}


def _graph():
    from motionnet.node_tree.graph import Graph

    g = Graph(name="lean", description="leans with the speed")
    g.add("gain", "Constant", value=0.3)
    g.add("speed", "Feedback", channel="com_velocity", component="x")
    g.add("times", "Multiply")
    g.add("limit", "Clamp", low=-0.2, high=0.2)
    g.add("out", "ControlOutput", targets=[{"channel": "stiffness"}])
    for source, target in (("gain", "times"), ("speed", "times"), ("times", "limit"),
                           ("limit", "out")):
        g.link(source, target)
    return g


def _trace(graph) -> list:
    net = compile_graph(graph)
    return [sorted((str(k), v) for k, v in net.evaluate(
        i / 60.0, {"com_velocity": (0.2 * i - 1.0, 0.0, 0.0)}).items()) for i in range(12)]


def test_every_shipped_controller_is_listed_with_its_description():
    documents = {p: json.loads(p.read_text()) for p in CONTROLLERS.glob("*.json")}
    controllers = {str(p): d for p, d in documents.items() if "schema_version" in d}
    assert any(p.name == "search_demo_spec.json" for p in documents)  # a spec, not listed
    listed = ops_templates.templates_in(ops_templates.SHIPPED_FOLDER)
    assert ops_templates.SHIPPED_FOLDER == CONTROLLERS
    assert {t.path for t in listed} == set(controllers)
    assert len(listed) >= 3 and not any(t.is_group or t.error for t in listed)
    standing = next(t for t in listed if Path(t.path).name == "standing.json")
    assert standing.name == controllers[standing.path]["name"]
    tip = ops_templates.tooltip(standing.path)
    assert tip.startswith(controllers[standing.path]["description"])
    assert tip.endswith("(the scene's controller)")
    walk = next(t for t in listed if Path(t.path).name == "walk.json")
    assert len(walk.description) > 1000 and len(ops_templates.tooltip(walk.path)) < 400
    # the extension build keeps controllers/: no exclude pattern names it or its files
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    patterns = manifest["build"]["paths_exclude_pattern"]
    assert not [p for p in patterns if "controllers" in p or p.endswith(".json")]


def test_a_file_dropped_in_the_folder_appears_and_changes_are_read(saved):
    assert ops_templates.templates_in(saved) == []
    saved.mkdir()
    path = saved / "jump.json"
    from motionnet.node_tree.json_format import save

    save(_graph(), path)
    (saved / "spec.json").write_text('{"version": 1, "controller": "jump.json"}')
    (saved / "broken.json").write_text("{")
    listed = ops_templates.templates_in(saved)
    assert [(t.name, t.is_group, bool(t.error)) for t in listed] == [
        ("broken", False, True), ("lean", False, False)]
    graph = _graph()
    graph.name, graph.description = "jump", "a standing jump, arms first"
    save(graph, path)
    listed = ops_templates.templates_in(saved)
    assert [t.name for t in listed] == ["broken", "jump"]
    assert ops_templates.tooltip(str(path)).startswith("a standing jump, arms first\n")


def test_a_shipped_controller_loads_as_the_scene_controller(empty_file):
    path = CONTROLLERS / "standing.json"
    before = empty_file.motionnet.tree
    assert bpy.ops.motionnet.template_add(filepath=str(path)) == {"FINISHED"}
    tree = empty_file.motionnet.tree
    assert tree is not None and tree != before
    assert tree_to_graph(tree) == load(path)
    assert bpy.ops.motionnet.template_add(filepath=str(path)) == {"FINISHED"}
    assert empty_file.motionnet.tree != tree  # a second, separate tree
    assert len([t for t in bpy.data.node_groups if not t.is_group]) == 2


@pytest.mark.parametrize("case", ["not json", "unknown kind", "bad group", "missing"])
def test_a_bad_template_is_reported_and_changes_nothing(empty_file, saved, case):
    from motionnet.node_tree.json_format import dumps

    saved.mkdir()
    empty_file.motionnet.tree = graph_to_tree(_graph())
    path = saved / "bad.json"
    doc = json.loads(dumps(_graph()))
    if case == "not json":
        path.write_text("{nodes")
    elif case == "unknown kind":
        doc["nodes"][2]["kind"] = "Teleport"
        path.write_text(json.dumps(doc))
    elif case == "bad group":  # a group template whose group has an unlinked input
        graph = ops_templates.group_from_selection(_graph(), ["times", "limit"], "g")
        doc = json.loads(dumps(graph))
        doc["groups"]["g"]["links"].pop()
        path.write_text(json.dumps(doc))
    before, tree = _datablocks(), empty_file.motionnet.tree
    nodes = len(tree.nodes)
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.motionnet.template_add(filepath=str(path))
    assert str(path) in str(raised.value)
    expected = {"not json": "invalid JSON", "unknown kind": "$.nodes[2].kind",
                "bad group": "group 'g'", "missing": "No such file"}[case]
    assert expected in str(raised.value)
    assert _datablocks() == before
    assert empty_file.motionnet.tree == tree and len(tree.nodes) == nodes


def test_selected_nodes_save_as_a_group_that_adds_back_as_the_same_network(empty_file, saved):
    tree = graph_to_tree(_graph())
    empty_file.motionnet.tree = tree
    for node in tree.nodes:
        node.select = node.name in ("times", "limit")
    tree.nodes["limit"].location = (400.0, -60.0)
    assert bpy.ops.motionnet.template_save(name="lean part", what="SELECTION") == {"FINISHED"}
    path = saved / "lean part.json"
    [listed] = ops_templates.templates_in(saved)
    assert (listed.path, listed.name, listed.is_group) == (str(path), "lean part", True)
    group = load(path, validate=False).groups["lean part"]
    assert group.inputs == (("gain", "any"), ("speed", "any"))
    assert group.outputs == (("limit", "any"),)
    assert group.graph.node("limit").location == (400.0, -60.0)

    assert bpy.ops.motionnet.template_add(filepath=str(path), location=(50.0, 80.0)) == \
        {"FINISHED"}
    node = tree.nodes.active
    assert node.kind_name == "Group" and tuple(node.location) == (50.0, 80.0)
    assert [s.identifier for s in node.inputs] == ["gain", "speed"]
    # rewired in place of the selection, the group computes what the selection did
    links = tree.links
    links.new(tree.nodes["gain"].outputs[0], node.inputs["gain"])
    links.new(tree.nodes["speed"].outputs[0], node.inputs["speed"])
    links.new(node.outputs["limit"], tree.nodes["out"].inputs[0])
    for name in ("times", "limit"):
        tree.nodes.remove(tree.nodes[name])
    grouped = tree_to_graph(tree)
    assert [n.kind for n in grouped.nodes].count("Group") == 1
    assert _trace(grouped) == _trace(_graph())
    # added again: a second instance of the same group, not a copy
    assert bpy.ops.motionnet.template_add(filepath=str(path)) == {"FINISHED"}
    groups = [n.group_tree for n in tree.nodes if n.kind_name == "Group"]
    assert len(groups) == 2 and groups[0] == groups[1]
    assert len([t for t in bpy.data.node_groups if t.is_group]) == 1


def test_a_whole_tree_saves_and_loads_back_equal_with_its_layout(empty_file, saved):
    tree = graph_to_tree(_graph())
    empty_file.motionnet.tree = tree
    tree.nodes["out"].location = (777.0, -33.5)
    assert bpy.ops.motionnet.template_save(name="my lean", what="TREE",
                                           template_description="mine") == {"FINISHED"}
    with pytest.raises(RuntimeError, match="Overwrite"):
        bpy.ops.motionnet.template_save(name="my lean", what="TREE")
    assert bpy.ops.motionnet.template_save(name="my lean", what="TREE", template_description="mine",
                                           overwrite=True) == {"FINISHED"}
    [listed] = ops_templates.templates_in(saved)
    assert (listed.name, listed.description, listed.is_group) == ("my lean", "mine", False)
    assert bpy.ops.motionnet.template_add(filepath=listed.path) == {"FINISHED"}
    loaded = empty_file.motionnet.tree
    assert loaded != tree and loaded.controller_name == "my lean"
    assert tree_to_graph(loaded).nodes == tree_to_graph(tree).nodes
    assert {n.name: tuple(n.location) for n in loaded.nodes} == \
        {n.name: tuple(n.location) for n in tree.nodes}


def test_an_unrunnable_tree_is_not_saved(empty_file, saved):
    tree = graph_to_tree(_graph())
    empty_file.motionnet.tree = tree
    tree.links.remove(next(k for k in tree.links if k.to_node.name == "out"))
    with pytest.raises(RuntimeError, match="required input"):
        bpy.ops.motionnet.template_save(name="broken", what="TREE")
    with pytest.raises(RuntimeError, match="select the MotionNet nodes"):
        for node in tree.nodes:
            node.select = False
        bpy.ops.motionnet.template_save(name="nothing", what="SELECTION")
    assert not saved.exists() or list(saved.iterdir()) == []


def test_a_group_tree_saves_as_a_group_template_and_never_contains_itself(empty_file):
    from motionnet.motionnet_addon.nodes.convert import insert_group

    tree = graph_to_tree(_graph())
    template = ops_templates.group_from_selection(tree_to_graph(tree), ["times", "limit"],
                                                  "lean part")
    node = insert_group(tree, template, ops_templates.group_template_name(template))
    group_tree = node.group_tree
    again = ops_templates.group_of_group_tree(group_tree, "lean part", "")
    assert ops_templates.group_template_name(again) == "lean part"
    assert again.groups["lean part"].inputs == template.groups["lean part"].inputs
    # added inside its own group tree, the same network becomes a new group, not a loop
    inner = insert_group(group_tree, again, "lean part")
    assert inner.group_tree != group_tree and inner.group_tree.group_name == "lean part 2"
    from motionnet.node_tree.graph import inline_groups

    flat = inline_groups(tree_to_graph(tree))  # no group contains itself (else: too deep)
    assert not any(n.kind == "Group" for n in flat.nodes)
    assert sum(n.kind == "Multiply" for n in flat.nodes) == 3  # the tree's, the group's, its inner
