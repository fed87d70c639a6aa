"""A few-node motion network drives the default humanoid through the physics binding."""

from __future__ import annotations

import numpy as np

from node_tree.graph import Graph
from node_tree.network import compile_graph
from physics.network_control import NetworkController
from physics.simulation import Simulation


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
