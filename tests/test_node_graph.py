"""Graph validation, node groups, exposed parameters and evaluation rules of node_tree."""

from __future__ import annotations

import pytest
from motionnet.node_tree.errors import (
    CycleError,
    GraphError,
    MissingInputError,
    ParameterError,
    SocketKindError,
    UnknownChannelError,
)
from motionnet.node_tree.graph import Graph, Group
from motionnet.node_tree.kinds import KINDS
from motionnet.node_tree.network import ChannelKey, compile_graph, graph_with_parameters


def constant_to(channel: str, value, **target) -> Graph:
    g = Graph()
    g.add("c", "Constant", value=value)
    g.add("out", "ControlOutput", targets=[{"channel": channel, **target}])
    g.link("c", "out")
    return g


def test_every_kind_is_declared_with_docs_and_unique_socket_names() -> None:
    assert {"Trajectory", "SampledTrajectory", "StepFunction", "Constant", "Feedback", "Time",
            "Add", "Multiply", "Modulation", "Switch", "Accumulate", "Initial", "Final",
            "Compare", "ControlOutput", "Result", "Group"} <= set(KINDS)
    for kind in KINDS.values():
        assert kind.doc
        names = [s.name for s in kind.inputs]
        assert len(names) == len(set(names))


def test_cycle_is_reported_with_its_nodes() -> None:
    g = Graph()
    g.add("a", "Add")
    g.add("b", "Add")
    g.add("c", "Constant", value=1.0)
    g.link("c", "a.values")
    g.link("a", "b.values")
    g.link("b", "a.values")
    with pytest.raises(CycleError) as error:
        compile_graph(g)
    assert set(error.value.nodes) == {"a", "b"}
    assert "Feedback" in str(error.value)


def test_step_input_rejects_a_scalar_source() -> None:
    g = Graph()
    g.add("c", "Constant", value=1.0)
    g.add("r", "SampledTrajectory", samples=(0.0, 1.0))
    g.add("sw", "Switch")
    g.link("c", "sw.step")
    g.link("r", "sw.first")
    g.add("out", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    g.link("sw", "out")
    with pytest.raises(SocketKindError) as error:
        compile_graph(g)
    assert error.value.nodes == ("c", "sw") and error.value.sockets == ("value", "step")


def test_missing_required_input_names_node_and_socket() -> None:
    g = Graph()
    g.add("m", "Modulation")
    g.add("out", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    g.link("m", "out")
    with pytest.raises(MissingInputError) as error:
        compile_graph(g)
    assert error.value.nodes == ("m",) and error.value.sockets in (("step",), ("first",))


def test_unknown_channels_are_typed_errors() -> None:
    with pytest.raises(UnknownChannelError, match="warp_drive"):
        compile_graph(constant_to("warp_drive", 1.0))
    g = Graph()
    g.add("f", "Feedback", channel="mood")
    with pytest.raises(UnknownChannelError, match="mood"):
        compile_graph(g)
    with pytest.raises(GraphError, match="needs a target joint"):
        compile_graph(constant_to("joint_angle", 1.0))


def test_dangling_link_and_unknown_socket() -> None:
    g = constant_to("toe_heel_ratio", 0.5)
    g.link("c", "ghost.values")
    with pytest.raises(GraphError, match="no node 'ghost'"):
        compile_graph(g)
    g = constant_to("toe_heel_ratio", 0.5)
    g.link("c", "out.nonsense")
    with pytest.raises(GraphError, match="no input 'nonsense'"):
        compile_graph(g)


def test_vector_cannot_drive_a_scalar_channel_but_a_component_can() -> None:
    with pytest.raises(SocketKindError):
        compile_graph(constant_to("toe_heel_ratio", [1.0, 2.0, 3.0]))
    net = compile_graph(constant_to("desired_com_velocity", 1.2, component="x"))
    assert net.evaluate(0.0) == {ChannelKey("desired_com_velocity", None, "x"): 1.2}


def test_one_source_feeds_both_sides_with_mirroring() -> None:
    g = Graph()
    g.add("arm", "Constant", value=0.4)
    g.add("out", "ControlOutput", targets=[
        {"channel": "joint_angle", "target": "left_upper_arm", "component": "y"},
        {"channel": "joint_angle", "target": "right_upper_arm", "component": "y", "scale": -1},
    ])
    g.link("arm", "out")
    values = compile_graph(g).evaluate(0.0)
    assert values[ChannelKey("joint_angle", "left_upper_arm", "y")] == 0.4
    assert values[ChannelKey("joint_angle", "right_upper_arm", "y")] == -0.4


def test_two_outputs_on_one_channel_is_an_error() -> None:
    g = constant_to("toe_heel_ratio", 0.5)
    g.add("c2", "Constant", value=0.2)
    g.add("out2", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    g.link("c2", "out2")
    with pytest.raises(GraphError, match="driven by both"):
        compile_graph(g)


def test_vectors_and_scalars_mix_per_component() -> None:
    g = Graph()
    g.add("v", "Constant", value=[1.0, 2.0, 3.0])
    g.add("s", "Constant", value=2.0)
    g.add("sum", "Add")
    g.add("prod", "Multiply")
    for source in ("v", "s"):
        g.link(source, "sum.values")
        g.link(source, "prod.values")
    g.add("o1", "ControlOutput", targets=[{"channel": "root_position"}])
    g.add("o2", "ControlOutput", targets=[{"channel": "desired_com_velocity"}])
    g.link("sum", "o1")
    g.link("prod", "o2")
    values = compile_graph(g).evaluate(0.0)
    assert values[ChannelKey("root_position")] == (3.0, 4.0, 5.0)
    assert values[ChannelKey("desired_com_velocity")] == (2.0, 4.0, 6.0)


def leg_group() -> Group:
    """A saved sub-network: swing height = lift x gain (one leg network, used for both legs)."""
    inner = Graph()
    inner.add("in", "GroupInput", interface=(("lift", "scalar"), ("gain", "scalar")))
    inner.add("times", "Multiply")
    inner.link("in.lift", "times.values")
    inner.link("in.gain", "times.values")
    inner.add("out", "GroupOutput", interface=(("height", "scalar"),))
    inner.link("times", "out.height")
    return Group("leg", inner, inputs=(("lift", "scalar"), ("gain", "scalar")),
                 outputs=(("height", "scalar"),))


def test_a_group_template_instantiated_twice() -> None:
    g = Graph(groups={"leg": leg_group()})
    g.add("lift", "Constant", value=0.1)
    g.add("left gain", "Constant", value=1.0)
    g.add("right gain", "Constant", value=2.0)
    for side in ("left", "right"):
        g.add(f"{side} leg", "Group", group="leg")
        g.link("lift", f"{side} leg.lift")
        g.link(f"{side} gain", f"{side} leg.gain")
        g.add(f"{side} out", "ControlOutput", targets=[
            {"channel": "effector_position", "target": f"{side}_foot", "component": "z"}])
        g.link(f"{side} leg.height", f"{side} out")
    net = compile_graph(g)
    values = net.evaluate(0.0)
    assert values[ChannelKey("effector_position", "left_foot", "z")] == pytest.approx(0.1)
    assert values[ChannelKey("effector_position", "right_foot", "z")] == pytest.approx(0.2)
    assert "left leg/times" in net.evaluators  # inner nodes keep a readable name
    g.node("left leg").properties["group"] = "arm"
    with pytest.raises(GraphError, match="no saved group 'arm'"):
        compile_graph(g)


def test_exposed_parameters_as_one_vector() -> None:
    g = Graph()
    g.add("gain", "Constant", value=0.3)
    g.add("steps", "StepFunction", keys=((0.0, 1.0), (0.4, 0.0), (0.8, 1.0)))
    g.add("ramp", "SampledTrajectory", samples=(0.0, 1.0), rate=1.0)
    g.add("m", "Modulation")
    g.link("steps", "m.step")
    g.link("ramp", "m.first")
    g.add("times", "Multiply")
    g.link("m", "times.values")
    g.link("gain", "times.values")
    g.add("out", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    g.link("times", "out")
    g.expose("gain", "value", 0.0, 1.0)
    g.expose("steps", "keys[1].time", 0.1, 0.7)
    net = compile_graph(g)
    assert net.parameter_vector() == [0.3, 0.4]
    assert net.parameter_bounds() == [(0.0, 1.0), (0.1, 0.7)]
    moved = net.with_parameters([0.5, 0.2])
    assert moved.parameter_vector() == [0.5, 0.2]
    assert moved.evaluate(0.1)[ChannelKey("toe_heel_ratio")] == pytest.approx(0.5 * 0.5)
    assert g.node("gain").properties["value"] == 0.3  # the original graph is unchanged
    with pytest.raises(ParameterError, match="expected 2"):
        graph_with_parameters(g, [1.0])
    g.expose("gain", "nothing[3]", 0.0, 1.0)
    with pytest.raises(ParameterError, match="nothing"):
        compile_graph(g)


def _rated_parameter_graph() -> Graph:
    """Keys made in a 24 fps scene, a spline key value and a step key time exposed."""
    from motionnet.node_tree.kinds import StepKeys
    from motionnet.node_tree.spline import Keyframe, Spline

    g = Graph()
    g.add("lift", "Trajectory", splines=(Spline(
        (Keyframe(0.0, 0.0, "CONSTANT"), Keyframe(0.5, 2.0, "CONSTANT"),
         Keyframe(1.0, 1.0, "CONSTANT")), frame_rate=24.0),))
    g.add("beat", "StepFunction", keys=StepKeys(((0.0, 1.0), (0.5, 0.0), (1.0, 0.0)), 24.0))
    g.add("lift out", "ControlOutput", targets=[{"channel": "stiffness"}])
    g.add("beat out", "ControlOutput", targets=[{"channel": "stance_state"}])
    g.link("lift", "lift out")
    g.link("beat", "beat out")
    g.expose("lift", "splines[0].keys[1].value", 0.0, 3.0)
    g.expose("beat", "keys[1].time", 0.2, 0.8)
    return g


def test_an_applied_parameter_keeps_the_frame_rate() -> None:
    """The search's parameterised controllers are evaluated in the frames they were keyed in."""
    from motionnet.node_tree.json_format import dumps, loads
    from motionnet.node_tree.kinds import StepKeys

    g = _rated_parameter_graph()
    for base in (g, loads(dumps(g))):  # in memory, and as a worker reads it
        moved = graph_with_parameters(base, [3.0, 0.75])
        spline = moved.node("lift").properties["splines"][0]
        keys = moved.node("beat").properties["keys"]
        assert spline.frame_rate == 24.0 and spline.keyframes[1].value == 3.0
        assert type(keys) is StepKeys and keys.frame_rate == 24.0 and keys[1] == (0.75, 0.0)
        net = compile_graph(moved)
        # 5e-5 s before a key is 1.2e-3 frames before it: not snapped onto it at 24 fps
        assert net.evaluate(0.5 - 5e-5)[ChannelKey("stiffness")] == 0.0
        assert net.evaluate(0.5)[ChannelKey("stiffness")] == 3.0
        # the period's end is the last key's level in frames (0); in seconds the first's (1)
        assert net.evaluate(2.0)[ChannelKey("stance_state")] == 0.0
        assert net.evaluate(1.5)[ChannelKey("stance_state")] == 1.0
        assert net.evaluate(1.8)[ChannelKey("stance_state")] == 0.0
    assert compile_graph(g).with_parameters([3.0, 0.75]).evaluate(2.0)[
        ChannelKey("stance_state")] == 0.0


def test_a_parameter_that_puts_step_keys_on_one_frame_names_node_and_path() -> None:
    g = _rated_parameter_graph()
    g.exposed[1] = type(g.exposed[1])("beat", "keys[1].time", 0.0, 0.8)
    # 1e-50 s is a distinct time, but frame 0 in float32 at 24 fps: on key 0's frame
    with pytest.raises(ParameterError, match=r"node 'beat': parameter 'keys\[1\].time' = 1e-50: "
                                             r"step key 1: .* key 0 .* at 24 fps"):
        graph_with_parameters(g, [1.0, 1e-50])


def test_cost_nodes_accumulate_and_hold() -> None:
    g = Graph()
    g.add("speed", "Feedback", channel="com_velocity", component="x")
    g.add("total", "Accumulate")
    g.link("speed", "total")
    g.add("start", "Initial")
    g.add("end", "Final")
    g.add("x", "Feedback", channel="com_world_position", component="x")
    g.link("x", "start")
    g.link("x", "end")
    g.add("moved", "Subtract")
    g.link("end", "moved.a")
    g.link("start", "moved.b")
    g.add("fast", "Compare", operation=">", threshold=0.5)
    g.link("speed", "fast.a")
    for name, node in (("distance", "total"), ("moved", "moved")):
        g.add(f"r {name}", "Result", name=name)
        g.link(node, f"r {name}")
    g.add("r fast", "Result", name="fast")
    g.link("fast", "r fast")
    net = compile_graph(g)
    for tick in range(61):
        net.evaluate(tick / 60, {"com_velocity": (1.0, 0.0, 0.0),
                                 "com_world_position": (tick / 60, 0.0, 0.9)})
    results = net.result_values()
    assert results["distance"] == pytest.approx(1.0)
    assert results["moved"] == pytest.approx(1.0)
    assert results["fast"] == 1.0
    net.reset()
    net.evaluate(0.0, {"com_velocity": (0.0, 0.0, 0.0), "com_world_position": (5, 0, 0)})
    assert net.result_values()["distance"] == 0.0


def test_group_interface_must_match_its_inner_nodes() -> None:
    group = leg_group()
    group.inputs = (("lift", "scalar"),)  # the GroupInput node still offers lift and gain
    g = Graph(groups={"leg": group})
    g.add("lift", "Constant", value=0.1)
    g.add("leg", "Group", group="leg")
    g.link("lift", "leg.lift")
    g.add("out", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    g.link("leg.height", "out")
    with pytest.raises(GraphError, match="declares"):
        compile_graph(g)


def test_a_target_on_a_channel_without_targets_is_rejected() -> None:
    with pytest.raises(GraphError, match="takes no target"):
        compile_graph(constant_to("toe_heel_ratio", 0.5, target="left_foot"))


# -- issue 15: pass-through groups, runaway nesting --------------------------------------------
def wire_group() -> Group:
    """A group whose input is linked straight to its output."""
    inner = Graph()
    inner.add("in", "GroupInput", interface=(("x", "scalar"),))
    inner.add("out", "GroupOutput", interface=(("y", "scalar"),))
    inner.link("in.x", "out.y")
    return Group("wire", inner, inputs=(("x", "scalar"),), outputs=(("y", "scalar"),))


def test_a_pass_through_group_compiles_to_its_outside_link() -> None:
    outer = Graph()  # a group holding two wires in a row: passes through twice, nested
    outer.add("in", "GroupInput", interface=(("x", "scalar"),))
    outer.add("w1", "Group", group="wire")
    outer.add("w2", "Group", group="wire")
    outer.add("out", "GroupOutput", interface=(("y", "scalar"),))
    outer.link("in.x", "w1.x")
    outer.link("w1.y", "w2.x")
    outer.link("w2.y", "out.y")
    g = Graph(groups={"wire": wire_group(), "wires": Group(
        "wires", outer, inputs=(("x", "scalar"),), outputs=(("y", "scalar"),))})
    g.add("c", "Constant", value=0.5)
    g.add("direct", "Group", group="wire")
    g.add("nested", "Group", group="wires")
    g.link("c", "direct.x")
    g.link("c", "nested.x")
    g.add("sum", "Add")
    g.link("direct.y", "sum.values")
    g.link("nested.y", "sum.values")
    g.add("drive", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    g.link("sum", "drive")
    network = compile_graph(g)  # was: dangling link ... no node 'direct/in'
    assert network.evaluate(0.0) == {ChannelKey("toe_heel_ratio"): 1.0}
    assert [link.describe() for link in network.flat.links if link.to_node == "sum"] == [
        "c.value -> sum.values", "c.value -> sum.values"]


def test_a_pass_through_group_with_its_input_unlinked_names_the_group() -> None:
    g = Graph(groups={"wire": wire_group()})
    g.add("w", "Group", group="wire")
    g.add("drive", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    g.link("w.y", "drive")
    with pytest.raises(MissingInputError) as error:
        compile_graph(g)
    assert error.value.nodes == ("w",) and error.value.sockets == ("y",)


def nested_tens(levels: int) -> Graph:
    """`levels` nested groups of 10 instances each: 10 ** levels Constant nodes inlined."""
    groups = {}
    inner = Graph()
    inner.add("leaf", "Constant", value=1.0)
    groups["g0"] = Group("g0", inner)
    for level in range(1, levels):
        body = Graph()
        for index in range(10):
            body.add(f"i{index}", "Group", group=f"g{level - 1}")
        groups[f"g{level}"] = Group(f"g{level}", body)
    g = Graph(groups=groups)
    for index in range(10):
        g.add(f"top{index}", "Group", group=f"g{levels - 1}")
    return g


def test_groups_that_inline_to_too_many_nodes_are_an_error_before_the_work() -> None:
    from motionnet.node_tree.graph import MAX_INLINED_NODES, inline_groups, inlined_node_count

    assert inlined_node_count(nested_tens(3)) == len(inline_groups(nested_tens(3)).nodes) == 1000
    g = nested_tens(6)  # 49 s and 229 MB before
    with pytest.raises(GraphError) as error:
        compile_graph(g)
    assert str(error.value) == (
        f"the groups inline to 1000000 nodes, more than {MAX_INLINED_NODES}: group node "
        f"'top0' alone makes 100000 (nested groups multiply)")
    assert error.value.nodes == ("top0",)
