"""Balance with the generic controllers (thesis 3.4): quiet standing and pushes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from motionnet.physics.control import Controller, ControlTargets
from motionnet.physics.simulation import Simulation

DIRECTIONS = {"forward": (1, 0, 0), "backward": (-1, 0, 0), "left": (0, 1, 0), "right": (0, -1, 0)}


def standing() -> tuple[Simulation, Controller]:
    sim = Simulation.default()
    controller = Controller(sim, ControlTargets())
    sim.controller = controller
    return sim, controller


def test_quiet_standing_keeps_com_over_target() -> None:
    sim, controller = standing()
    sim.run(1.0)  # settle from the rest pose
    worst = 0.0
    for _ in range(600):
        sim.tick()
        offset = (sim.com_position() - controller.com_target())[:2]
        worst = max(worst, float(np.hypot(*offset)))
        assert not sim.has_fallen()
    assert worst < 0.02


@pytest.mark.parametrize("direction", sorted(DIRECTIONS))
def test_80N_push_at_the_torso_does_not_topple(direction: str) -> None:
    sim, _ = standing()
    sim.run(1.0)
    sim.push("torso", 80.0 * np.array(DIRECTIONS[direction], dtype=float), 0.2)
    moved = 0.0
    start = sim.com_position()
    for _ in range(240):
        sim.tick()
        moved = max(moved, float(np.linalg.norm((sim.com_position() - start)[:2])))
        assert not sim.has_fallen(), f"fell at t={sim.time:.2f} after a push {direction}"
    assert moved > 0.003  # the push really moved the character


def test_a_hard_push_topples_it() -> None:
    """The fall test can fail: 600 N for 0.2 s is far beyond what standing balance absorbs."""
    sim, _ = standing()
    sim.run(1.0)
    sim.push("torso", (600.0, 0.0, 0.0), 0.2)
    fell = False
    for _ in range(240):
        sim.tick()
        fell = fell or sim.has_fallen()
    assert fell


def arm_sag_degrees(compensate: bool) -> float:
    sim, controller = standing()
    arm = {"right_upper_arm", "right_forearm", "right_hand"}
    controller.targets.pose["right_upper_arm"] = (0.0, -math.pi / 2, 0.0)  # held out forward
    controller.targets.joint_stiffness = {body: 0.2 for body in arm}
    controller.targets.gravity_compensation = arm if compensate else set()
    sim.run(3.0)
    assert not sim.has_fallen()
    reach = sim.body_position("right_hand") - sim.body_position("right_upper_arm")
    return math.degrees(math.atan2(-reach[2], math.hypot(reach[0], reach[1])))


def test_gravity_compensation_holds_a_weak_arm_out() -> None:
    with_compensation = arm_sag_degrees(True)
    without = arm_sag_degrees(False)
    assert abs(with_compensation) < 3.0
    assert without > 10.0
