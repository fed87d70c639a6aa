"""One-foot balance and reach, as in thesis figure 3.7: the generic controllers only."""

from __future__ import annotations

import math

import numpy as np
from motionnet.physics.control import Controller, ControlTargets, EffectorTarget
from motionnet.physics.simulation import Simulation

UPPER_BODY = {"torso", "head", "left_upper_arm", "left_forearm", "left_hand",
              "right_upper_arm", "right_forearm", "right_hand"}
REACH_TARGET = np.array([0.35, -0.25, 1.1])


def smooth(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


def test_stands_on_one_foot_and_reaches() -> None:
    sim = Simulation.default()
    targets = ControlTargets(gravity_compensation=UPPER_BODY)
    sim.controller = Controller(sim, targets)
    sim.run(0.5)
    targets.stance = "left"  # shift the COM over the left foot
    for k in range(120):
        targets.stance_swing_ratio = 0.5 * smooth(k / 90)
        sim.tick()
    airborne_ticks = 0
    reach_errors, arm_angles = [], []
    for k in range(420):
        lift = smooth(k / 60)
        targets.pose["right_thigh"] = (0.0, -0.5 * lift, 0.0)  # swing leg up and forward
        targets.pose["right_shin"] = 0.9 * lift
        if k >= 60:
            # the left arm held horizontal in the character frame, the right hand reaching
            targets.pose["left_upper_arm"] = (0.5 * math.pi * smooth((k - 60) / 60), 0.0, 0.0)
            targets.frames["left_upper_arm"] = "character"
            targets.joint_stiffness = {"right_upper_arm": 0.05, "right_forearm": 0.05}
            targets.effectors["reach"] = EffectorTarget(
                "right_hand", tuple(REACH_TARGET), base="torso", kp=800.0, kd=60.0)
        sim.tick()
        assert not sim.has_fallen(), f"fell at t={sim.time:.2f}"
        forces = sim.foot_forces()
        airborne_ticks = airborne_ticks + 1 if forces["right_foot"] == 0.0 else 0
        if k >= 300:
            reach_errors.append(np.linalg.norm(sim.body_position("right_hand") - REACH_TARGET))
            arm = sim.body_position("left_hand") - sim.body_position("left_upper_arm")
            arm_angles.append(math.degrees(math.atan2(arm[2], math.hypot(arm[0], arm[1]))))
    assert airborne_ticks >= 5 * 60  # the last 5 s on the left foot alone
    assert max(reach_errors) < 0.03
    assert max(abs(a) for a in arm_angles) < 5.0
