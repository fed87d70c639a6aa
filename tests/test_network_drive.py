"""A few-node motion network drives the default humanoid through the physics binding."""

from __future__ import annotations

import re

import numpy as np
import pytest
from motionnet.node_tree.channels import CONTROL_CHANNELS, FEEDBACK_CHANNELS, ChannelSpec
from motionnet.node_tree.graph import Graph
from motionnet.node_tree.network import ChannelKey, compile_graph
from motionnet.node_tree.values import Step
from motionnet.physics.errors import ControlError
from motionnet.physics.network_control import APPLY, NetworkController, applications_by_channel
from motionnet.physics.simulation import Simulation


def lift_network(hip_apex: float, knee_apex: float = 0.9) -> Graph:
    """Stand on the left foot; a modulated swing trajectory lifts the right foot."""
    g = Graph(name="lift the right foot")
    g.add("stance", "StepFunction", keys=((0.0, 1.0),), periodic=False)  # left stance
    g.add("stance out", "ControlOutput", targets=[{"channel": "stance_state"}])
    g.link("stance", "stance out")
    g.add("shift", "SampledTrajectory", start=0.5, rate=1 / 1.5, samples=(0.0, 0.5))
    g.add("shift out", "ControlOutput", targets=[{"channel": "stance_swing_ratio"}])
    g.link("shift", "shift out")
    g.add("lift", "StepFunction", keys=((0.0, 0.0), (2.5, 1.0), (4.5, 0.0)), periodic=False)
    g.add("knee curve", "SampledTrajectory", start=0.0, rate=2.0,
          samples=(0.0, knee_apex, knee_apex, knee_apex, 0.0))
    g.add("hip curve", "SampledTrajectory", start=0.0, rate=2.0,
          samples=(0.0, hip_apex, hip_apex, hip_apex, 0.0))
    g.add("knee", "Modulation")
    g.link("lift", "knee.step")
    g.link("knee curve", "knee.first")
    g.add("hip", "Modulation")
    g.link("lift", "hip.step")
    g.link("hip curve", "hip.first")
    g.add("knee out", "ControlOutput",
          targets=[{"channel": "joint_angle", "target": "right_shin"}])
    g.link("knee", "knee out")
    g.add("hip out", "ControlOutput",  # hip flexion is a negative rotation about y
          targets=[{"channel": "joint_angle", "target": "right_thigh", "component": "y",
                    "scale": -1.0}])
    g.link("hip", "hip out")
    return g


def run(hip_apex: float) -> tuple[float, bool, float]:
    sim = Simulation.default()
    sim.controller = NetworkController(sim, compile_graph(lift_network(hip_apex)))
    rest = sim.body_position("right_foot")[2]
    highest, fell = 0.0, False
    for _ in range(int(6.0 * sim.animation_hz)):
        sim.tick()
        highest = max(highest, sim.body_position("right_foot")[2] - rest)
        fell = fell or sim.has_fallen()
    return highest, fell, sim.foot_forces()["right_foot"]


def test_modulated_swing_lifts_the_foot_and_balance_holds() -> None:
    highest, fell, force_after = run(0.8)
    assert not fell
    assert highest > 0.07  # the modulated knee/hip trajectories lift the foot
    assert force_after > 50.0  # and put it back down when the step ends


def test_higher_hip_apex_lifts_higher() -> None:
    low, _, _ = run(0.4)
    high, fell, _ = run(0.9)
    assert not fell
    assert high > low + 0.03
    assert np.isfinite([low, high]).all()


def test_every_control_channel_has_one_application_and_every_application_a_channel() -> None:
    """The declarations in node_tree/channels.py and the apply table are in step."""
    named = {spec.application for spec in CONTROL_CHANNELS.values()}
    assert named == set(APPLY)
    assert all(spec.application == "" for spec in FEEDBACK_CHANNELS.values())
    table = applications_by_channel(CONTROL_CHANNELS, APPLY, FEEDBACK_CHANNELS)
    assert set(table) == set(CONTROL_CHANNELS)
    assert table["joint_angle"] is APPLY["joint_target"]


@pytest.mark.parametrize("change, message", [
    (lambda channels, apply: channels.update(
        extra=ChannelSpec("extra", "scalar", "none", "new")),
     "control channel 'extra' names no application"),
    (lambda channels, apply: channels.update(
        extra=ChannelSpec("extra", "scalar", "none", "new", application="nowhere")),
     "names application 'nowhere', which physics/network_control.py does not apply"),
    (lambda channels, apply: channels.pop("balance"),
     "application 'balance' is applied but no control channel names it"),
    (lambda channels, apply: apply.pop("stance"),
     "names application 'stance', which physics/network_control.py does not apply"),
])
def test_channels_and_applications_out_of_step_fail_loudly(change, message: str) -> None:
    channels, apply = dict(CONTROL_CHANNELS), dict(APPLY)
    change(channels, apply)
    with pytest.raises(ControlError, match=re.escape(message)):
        applications_by_channel(channels, apply, FEEDBACK_CHANNELS)


def test_a_feedback_channel_with_an_application_fails_loudly() -> None:
    feedback = dict(FEEDBACK_CHANNELS, odd=ChannelSpec("odd", "scalar", "none", "x",
                                                       application="balance"))
    with pytest.raises(ControlError, match="feedback channel 'odd' names application"):
        applications_by_channel(CONTROL_CHANNELS, APPLY, feedback)


REACH = {ChannelKey("effector_position", "left_foot"): (0.1, 0.1, 0.1)}
CHANNEL_VALUES = {  # one value per channel, and where it must show in the targets (`reach`: the
    # targets of REACH alone, for the channels that only shape an effector's IK)
    "joint_angle": ({ChannelKey("joint_angle", "left_shin"): 0.7},
                    lambda t, reach: t.pose["left_shin"] == 0.7),
    "joint_offset": ({ChannelKey("joint_offset", "left_thigh", "y"): -0.2},
                     lambda t, reach: t.offsets["left_thigh"] == (0.0, -0.2, 0.0)),
    "effector_position": (REACH, lambda t, reach: {"left_thigh", "left_shin",
                                                   "left_foot"} <= set(t.pose)),
    "effector_rotation": ({**REACH, ChannelKey("effector_rotation", "left_foot", "y"): 0.3},
                          lambda t, reach: t.pose["left_foot"] != reach.pose["left_foot"]),
    "root_position": ({**REACH, ChannelKey("root_position", None, "z"): 0.1},
                      lambda t, reach: t.pose["left_shin"] != reach.pose["left_shin"]),
    "root_rotation": ({ChannelKey("root_rotation", None, "y"): 0.2},
                      lambda t, reach: t.root_orientation[2] > 0.09),
    "desired_com_velocity": ({ChannelKey("desired_com_velocity", None, "x"): 0.8},
                             lambda t, reach: t.desired_com_velocity == (0.8, 0.0)),
    "toe_heel_ratio": ({ChannelKey("toe_heel_ratio"): 0.9},
                       lambda t, reach: t.toe_heel_ratio == 0.9),
    "stance_swing_ratio": ({ChannelKey("stance_swing_ratio"): 0.3},
                           lambda t, reach: t.stance_swing_ratio == 0.3),
    "stiffness": ({ChannelKey("stiffness"): -1.0, ChannelKey("stiffness", "left_shin"): 2.0},
                  lambda t, reach: t.stiffness == 0.0 and t.joint_stiffness == {"left_shin": 2.0}),
    "stance_state": ({ChannelKey("stance_state"): Step(1.0)},
                     lambda t, reach: t.stance == "left"),
    "character_frame": ({ChannelKey("character_frame", "left_thigh"): Step(1.0)},
                        lambda t, reach: t.frames["left_thigh"] == "character"),
    "gravity_compensation": ({ChannelKey("gravity_compensation", "left_shin"): Step(1.0)},
                             lambda t, reach: t.gravity_compensation == {"left_shin"}),
    "balance": ({ChannelKey("balance"): Step(0.0)}, lambda t, reach: t.balance is False),
}


def test_every_control_channel_changes_the_targets_it_names() -> None:
    """Each declared channel, applied through its table entry, lands where its doc says."""
    assert set(CHANNEL_VALUES) == set(CONTROL_CHANNELS)
    sim = Simulation.default()
    driver = NetworkController(sim, compile_graph(lift_network(0.5)))
    base = driver.targets_for({})
    assert base.stance == "double" and base.balance and not base.pose
    reach = driver.targets_for(REACH)
    for channel, (values, landed) in CHANNEL_VALUES.items():
        assert landed(driver.targets_for(values), reach), channel


def test_run_walk_refuses_a_graph_or_character_the_simulation_does_not_run() -> None:
    """With `sim`, run_walk continues that simulation: another graph (or a character) given
    beside it would be silently ignored, so it is refused; the sim's own graph or None is fine."""
    from motionnet.controllers.walk_trials import run_walk, walk_simulation
    from motionnet.physics.humanoid import default_humanoid

    graph, other = lift_network(0.5), lift_network(0.6)
    sim = walk_simulation(graph)
    with pytest.raises(ValueError, match="not the graph `sim` runs"):
        run_walk(other, 0.05, sim=sim)
    with pytest.raises(ValueError, match="`character` is the simulation's own"):
        run_walk(None, 0.05, character=default_humanoid(), sim=sim)
    with pytest.raises(ValueError, match="needs a graph"):
        run_walk(None, 0.05)
    assert sim.time == 0.0
    assert run_walk(graph, 0.05, sim=sim).time == pytest.approx(0.05, abs=1e-9)
    assert run_walk(None, 0.05, sim=sim).time == pytest.approx(0.1, abs=1e-9)
