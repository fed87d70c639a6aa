"""Controllers that load but hold values no run can use: each ends as a typed error that names
the node and the channel (or the time), never as an arithmetic error from deep inside
(issue 15, section 1)."""

from __future__ import annotations

import math

import pytest
from motionnet.node_tree.errors import EvaluationError
from motionnet.node_tree.graph import Graph
from motionnet.node_tree.network import compile_graph
from motionnet.node_tree.values import Step
from motionnet.physics.control import Controller, ControlTargets
from motionnet.physics.errors import ControlError
from motionnet.physics.network_control import NetworkController
from motionnet.physics.rotation import quat_from_axis_angle
from motionnet.physics.simulation import Simulation


def _driven(channel: str, target: str | None = None, nan: bool = False) -> Graph:
    """A Constant 1e300 times a scale 1e300 (inf), or inf - inf (NaN), into `channel`."""
    g = Graph()
    g.add("big", "Constant", value=1e300)
    g.add("huge", "Multiply")
    g.link("big", "huge.values")
    g.link("big", "huge.values")
    source = "huge"
    if nan:
        g.add("nan", "Subtract")
        g.link("huge", "nan.a")
        g.link("huge", "nan.b")
        source = "nan"
    spec = {"channel": channel, **({"target": target} if target else {})}
    g.add("drive", "ControlOutput", targets=[spec])
    g.link(source, "drive")
    if channel == "effector_rotation":  # a rotation is solved with a position
        g.add("where", "Constant", value=[0.3, -0.1, 0.1])
        g.add("place", "ControlOutput",
              targets=[{"channel": "effector_position", "target": target}])
        g.link("where", "place")
    return g


@pytest.mark.parametrize(("channel", "target", "nan", "shown"), [
    ("root_rotation", None, False, "root_rotation"),
    ("effector_rotation", "right_foot", False, "effector_rotation[right_foot]"),
    ("stiffness", None, True, "stiffness"),
    ("stiffness", "right_shin", True, "stiffness[right_shin]"),
    ("toe_heel_ratio", None, True, "toe_heel_ratio"),
    ("desired_com_velocity", None, True, "desired_com_velocity"),
    ("joint_angle", "right_shin", True, "joint_angle[right_shin]"),
])
def test_a_non_finite_channel_is_a_control_error_naming_node_and_channel(
        channel, target, nan, shown) -> None:
    sim = Simulation.default()
    sim.controller = NetworkController(sim, compile_graph(_driven(channel, target, nan)))
    before = sim.controller.controller.targets
    with pytest.raises(ControlError) as caught:
        sim.tick()
    message = str(caught.value)
    assert message.startswith(f"node 'drive': channel {shown} is not finite")
    assert message.endswith("nan" if nan else "inf")
    assert sim.controller.controller.targets is before  # the controller kept its targets


def test_a_huge_rotation_axis_still_gives_its_rotation() -> None:
    # the squares overflow: the axis (1e300, 0, 0) is still the x axis
    quat = quat_from_axis_angle((1e300, 0.0, 0.0), 1.0)
    assert quat.tolist() == [math.cos(0.5), math.sin(0.5), 0.0, 0.0]
    with pytest.raises(ControlError, match=r"rotation angle inf is not finite"):
        quat_from_axis_angle((1.0, 0.0, 0.0), math.inf)
    with pytest.raises(ControlError, match=r"rotation axis \(nan, 0\.0, 0\.0\) is not finite"):
        quat_from_axis_angle((math.nan, 0.0, 0.0), 1.0)


def test_a_nan_parameter_given_to_the_controller_is_named() -> None:
    sim = Simulation.default()
    controller = Controller(sim, ControlTargets())
    for name, value in (("toe_heel_ratio", math.nan), ("stiffness", math.nan),
                        ("desired_com_velocity", (0.0, math.nan))):
        controller.targets = ControlTargets(**{name: value})
        with pytest.raises(ControlError, match=rf"^{name} must be finite number\(s\), got "):
            controller.on_tick(sim)


def _evaluate(graph: Graph, t: float = 0.5):
    return compile_graph(graph).evaluate(t, {})


def _stance_into(keys) -> Graph:
    g = Graph()
    g.add("stance", "StepFunction", keys=keys, periodic=True)
    g.add("lift", "SampledTrajectory", rate=2.0, samples=(0.0, 0.6, 0.0))
    g.add("knee", "Modulation")
    g.link("stance", "knee.step")
    g.link("lift", "knee.first")
    g.add("out", "ControlOutput", targets=[{"channel": "joint_angle", "target": "right_shin"}])
    g.link("knee", "out")
    return g


@pytest.mark.parametrize("keys", [((0.0, 1.0), (5e-324, 0.0)),  # OverflowError before
                                  ((0.0, 1.0), (1e-300, 0.0), (2e-300, 1.0))])  # empty max()
def test_a_period_below_the_time_resolution_is_an_evaluation_error(keys) -> None:
    with pytest.raises(EvaluationError) as caught:
        _evaluate(_stance_into(keys))
    assert caught.value.nodes == ("stance",)
    assert str(caught.value).startswith(
        f"node 'stance': periodic step keys repeat every {keys[-1][0]!r} s, which cannot "
        f"place t = 0.5 s in a cycle")


def test_valid_periodic_keys_still_evaluate() -> None:
    g = _stance_into(((0.0, 1.0), (0.35, 0.0), (0.7, 1.0)))
    assert list(_evaluate(g, 0.175).values()) == [pytest.approx(0.6)]


def test_cyclic_samples_past_the_float_range_are_an_evaluation_error() -> None:
    g = Graph()
    g.add("mocap", "SampledTrajectory", start=-1e300, rate=1e300, samples=(0.0, 1.0, 0.0),
          cyclic=True)
    g.add("out", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    g.link("mocap", "out")
    with pytest.raises(EvaluationError, match=r"^node 'mocap': cyclic samples at t = 0\.5 s: "
                                              r"\(t - start\) x rate = inf"):
        _evaluate(g)


@pytest.mark.parametrize("kind", ["Not", "Switch"])
def test_a_step_feedback_without_a_value_is_a_low_step(kind) -> None:
    g = Graph()
    g.add("fallen", "Feedback", channel="fallen")
    g.add("op", kind)
    g.link("fallen", "op.step")
    if kind == "Switch":
        g.add("one", "Constant", value=1.0)
        g.add("two", "Constant", value=2.0)
        g.link("one", "op.first")
        g.link("two", "op.second")
    g.add("out", "ControlOutput", targets=[{"channel": "balance" if kind == "Not"
                                            else "toe_heel_ratio"}])
    g.link("op", "out")
    network = compile_graph(g)
    (value,) = network.evaluate(0.0, {}).values()  # no physics yet: the channel is absent
    assert value == (1.0 if kind == "Not" else 2.0)
    assert network.evaluators["fallen"].value(0.0) == Step(0.0)


@pytest.mark.parametrize(("size", "runs"), [(1e300, True), (1.7e308, False)])
def test_a_huge_rotation_vector_into_a_ball_joint_rotates_or_names_the_joint(size, runs):
    """A rotation vector whose squares overflow still has its length (and so its rotation);
    one too long for any float angle is a ControlError naming the joint, not the bare
    'rotation angle inf' from deep inside (found by bench/fuzz.py)."""
    g = Graph()
    g.add("turn", "Constant", value=[size, size, size])
    g.add("drive", "ControlOutput", targets=[{"channel": "joint_angle", "target": "torso"}])
    g.link("turn", "drive")
    sim = Simulation.default()
    sim.controller = NetworkController(sim, compile_graph(g))
    if runs:
        sim.run(0.1)
        assert sim.time == pytest.approx(0.1)
    else:
        with pytest.raises(ControlError, match="joint 'torso': rotation vector .* is too long"):
            sim.run(0.1)
