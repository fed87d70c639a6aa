"""Blender tree <-> node_tree.Graph: every node kind, groups and exposed parameters survive."""

from __future__ import annotations

import bpy
import pytest
from motionnet.motionnet_addon.nodes import tree as nodes
from motionnet.motionnet_addon.nodes.convert import graph_to_tree, tree_to_graph
from motionnet.node_tree.graph import Graph
from motionnet.node_tree.json_format import normalised
from motionnet.node_tree.kinds import KINDS


def test_node_classes_come_from_the_declarations():
    for kind in KINDS.values():
        cls = bpy.types.Node.bl_rna_get_subclass_py(nodes.node_idname(kind.name))
        assert cls.kind_name == kind.name
        assert cls.bl_description == kind.doc


def test_every_kind_round_trips(empty_file, every_kind_graph):
    tree = graph_to_tree(every_kind_graph, fps=60.0)
    assert tree_to_graph(tree, fps=60.0) == normalised(every_kind_graph)
    # the group trees are datablocks of their own, used by the Group nodes
    leg = tree.nodes["leg"].group_tree
    assert leg.is_group and leg.group_name == "leg"
    assert [s.identifier for s in tree.nodes["leg"].inputs] == ["phase", "height"]
    assert tree.nodes["leg"].inputs["height"].links[0].from_node.name == "gain"


def test_doubles_survive_where_blender_floats_would_not(empty_file, every_kind_graph):
    tree = graph_to_tree(every_kind_graph, fps=60.0)
    node = tree.nodes["gain"]
    assert node.value != 0.1  # the RNA view is a C float ...
    assert tree_to_graph(tree, fps=60.0).node("gain").properties["value"] == 0.1  # ... not so


def test_reroutes_and_frames_are_layout_only(empty_file, every_kind_graph):
    tree = graph_to_tree(every_kind_graph, fps=60.0)
    frame = tree.nodes.new("NodeFrame")
    tree.nodes["gain"].parent = frame
    link = tree.nodes["clamp"].outputs[0].links[0]
    reroute = tree.nodes.new("NodeReroute")
    target = link.to_socket
    tree.links.remove(link)
    tree.links.new(tree.nodes["clamp"].outputs[0], reroute.inputs[0])
    tree.links.new(reroute.outputs[0], target)
    graph = tree_to_graph(tree, fps=60.0)
    assert {(k.from_node, k.to_node) for k in graph.links} == {
        (k.from_node, k.to_node) for k in every_kind_graph.links}
    # what the engine sees is unchanged (the relinked link is last now)
    assert graph.nodes == normalised(every_kind_graph).nodes
    assert sorted(k.describe() for k in graph.links) == sorted(
        k.describe() for k in every_kind_graph.links)
    # ... and the layout is recorded: the frame with its node, the reroute on the link
    assert [(f.id, f.nodes, f.parent) for f in graph.frames] == [(frame.name, ("gain",), None)]
    assert [(r.id, r.parent) for r in graph.reroutes] == [(reroute.name, None)]
    assert [(k.from_node, k.to_node, k.via) for k in graph.links if k.via] == [
        ("clamp", target.node.name, (reroute.name,))]
    # a muted segment before the reroute leaves the link unfed: it is dropped, as in Blender
    reroute.inputs[0].links[0].is_muted = True
    assert len(tree_to_graph(tree, fps=60.0).links) == len(graph.links) - 1


def test_errors_show_on_the_node(empty_file):
    graph = Graph()
    graph.add("a", "Constant", value=1.0)
    graph.add("m", "Modulation")  # its step input is required and unlinked
    graph.link("a", "m.first")
    tree = graph_to_tree(graph, fps=60.0)
    message = nodes.check_tree(tree)
    assert "required input 'step'" in message
    assert tree.nodes["m"].motionnet_error == message
    assert tree.nodes["a"].motionnet_error == ""
    step = tree.nodes.new(nodes.node_idname("StepFunction"))
    tree.links.new(step.outputs[0], tree.nodes["m"].inputs["step"])
    nodes.check_tree(tree)
    assert tree.nodes["m"].motionnet_error == ""


def test_a_step_into_a_vector_input_is_an_invalid_link(empty_file):
    tree = bpy.data.node_groups.new("t", nodes.TREE_IDNAME)
    step = tree.nodes.new(nodes.node_idname("StepFunction"))
    separate = tree.nodes.new(nodes.node_idname("SeparateVector"))
    link = tree.links.new(step.outputs[0], separate.inputs[0])
    nodes.tree_changed(tree)
    assert not link.is_valid


def test_duplicated_trajectory_gets_its_own_curves(empty_file, every_kind_graph):
    from motionnet.motionnet_addon.nodes import fcurves

    tree = graph_to_tree(every_kind_graph, fps=60.0)
    original = tree.nodes["swing"]
    copy = tree.nodes.new(original.bl_idname)
    copy.copy(original)  # what Shift+D calls
    assert copy.curve_name != original.curve_name
    mine = fcurves.node_fcurves(tree, copy.curve_name)
    assert len(mine) == 1
    assert tree_to_graph(tree, fps=60.0).node(copy.name).properties["splines"] == \
        every_kind_graph.node("swing").properties["splines"]


def test_failed_conversion_leaves_no_datablocks(empty_file, every_kind_graph):
    graph = every_kind_graph
    graph.add("x" * 80, "Time")  # longer than a Blender node name
    before = (len(bpy.data.node_groups), len(bpy.data.actions))
    with pytest.raises(Exception, match="cannot be a Blender node name"):
        graph_to_tree(graph, fps=60.0)
    assert (len(bpy.data.node_groups), len(bpy.data.actions)) == before


def test_a_trajectory_becomes_a_vector_and_back(empty_file):
    tree = bpy.data.node_groups.new("t", nodes.TREE_IDNAME)
    node = tree.nodes.new(nodes.node_idname("Trajectory"))
    tree.nodes.active = node
    with bpy.context.temp_override(node=node):
        bpy.ops.motionnet.trajectory_components(vector=True)
        splines = tree_to_graph(tree).node(node.name).properties["splines"]
        assert len(splines) == 3 and splines[0] == splines[2]
        bpy.ops.motionnet.trajectory_components(vector=False)
    assert len(tree_to_graph(tree).node(node.name).properties["splines"]) == 1


def test_one_output_linked_twice_into_add_keeps_both_links(empty_file):
    from motionnet.node_tree.network import compile_graph

    graph = Graph()
    graph.add("x", "Constant", value=0.25)
    graph.add("sum", "Add")
    graph.link("x", "sum.values")
    graph.link("x", "sum.values")  # Add(x, x)
    graph.add("out", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    graph.link("sum", "out")
    tree = graph_to_tree(graph, fps=60.0)
    back = tree_to_graph(tree, fps=60.0)
    assert list(compile_graph(back).evaluate(0.0).values()) == [0.5]  # was 0.25
    assert back == normalised(graph)
    assert back.reroutes == [] and [k.via for k in back.links] == [()] * 3  # no layout added
    assert tree_to_graph(graph_to_tree(back, fps=60.0), fps=60.0) == back


def test_step_keys_on_one_float32_frame_are_an_error_naming_node_and_key(empty_file):
    from motionnet.motionnet_addon.errors import ConversionError

    graph = Graph()
    graph.add("beat", "StepFunction", keys=((0.0, 1.0), (0.5, 0.0), (0.5 + 1e-9, 1.0)),
              periodic=True)
    graph.add("out", "ControlOutput", targets=[{"channel": "stance_state"}])
    graph.link("beat", "out")
    before = (len(bpy.data.node_groups), len(bpy.data.actions))
    with pytest.raises(ConversionError) as error:
        graph_to_tree(graph, fps=60.0)
    assert str(error.value) == (
        "node 'beat': step key 2 at 0.500000001 s falls on the frame of key 1 (0.5 s) in "
        "Blender's float32 frames at 60 fps; keys must be further apart")
    assert error.value.nodes == ("beat",)
    assert (len(bpy.data.node_groups), len(bpy.data.actions)) == before
    graph.node("beat").properties["keys"] = ((0.0, 1.0), (1e300, 0.0))
    with pytest.raises(ConversionError, match=r"^node 'beat': step key 1 at 1e\+300 s is "
                                              r"beyond Blender's frame range at 60 fps"):
        graph_to_tree(graph, fps=60.0)


def test_a_group_with_the_same_keys_is_reused_whatever_frame_rate_they_carry(empty_file):
    """A template's group written without a rate (built in code) or at another scene's rate
    is the same network as the group tree already in this 24 fps file: reused, not copied."""
    import dataclasses

    from motionnet.motionnet_addon.nodes.convert import insert_group
    from motionnet.node_tree.graph import Group
    from motionnet.node_tree.kinds import StepKeys
    from motionnet.node_tree.spline import Keyframe, Spline

    empty_file.render.fps = 24
    inner = Graph()
    inner.add("lift", "Trajectory", splines=(Spline((Keyframe(0.0, 0.0, "LINEAR"),
                                                     Keyframe(0.5, 1.0, "LINEAR"))),))
    inner.add("beat", "StepFunction", keys=((0.0, 1.0), (0.5, 0.0), (1.0, 1.0)))
    inner.add("out", "GroupOutput", interface=(("height", "scalar"), ("stance", "step")))
    inner.link("lift", "out.height")
    inner.link("beat", "out.stance")
    template = Graph(groups={"leg": Group("leg", inner, outputs=(("height", "scalar"),
                                                                 ("stance", "step")))})
    tree = graph_to_tree(Graph())
    first = insert_group(tree, template, "leg")
    rated = template.copy()
    leg = rated.groups["leg"].graph
    leg.node("lift").properties["splines"] = tuple(
        dataclasses.replace(s, frame_rate=30.0) for s in leg.node("lift").properties["splines"])
    leg.node("beat").properties["keys"] = StepKeys(leg.node("beat").properties["keys"], 30.0)
    for again in (template, rated):
        node = insert_group(tree, again, "leg")
        assert node.group_tree == first.group_tree
    assert [t.group_name for t in bpy.data.node_groups if t.is_group] == ["leg"]
