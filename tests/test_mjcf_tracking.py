"""Acceptance: dm_control's suite/humanoid.xml imports, and with its root fixed in place the PD
tracking holds a target pose within 2 degrees per joint for 3 s (after 0.5 s to get there).

dm_control roots its humanoid at the torso, so fixing the root fixes the trunk and the legs hang
below the abdomen; the abdomen's 40 N m motors then move the whole 26 kg lower body. The gains
are the ones `import_mjcf` picks; nothing here is tuned for the test.
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from motionnet.physics.character import Character
from motionnet.physics.control import Controller, ControlTargets
from motionnet.physics.mjcf_build import WorldOptions
from motionnet.physics.mjcf_import import import_mjcf
from motionnet.physics.rotation import quat_conjugate, quat_from_axis_angle, quat_multiply
from motionnet.physics.simulation import Simulation

TOLERANCE_DEG = 2.0
SETTLE_S = 0.5
HOLD_S = 3.0
RANGE_FRACTION = 0.3  # each hinge goes 30 % of the way to the farther end of its range
BALL_ROTATION = 0.3 * np.array([1.0, 0.8, -2.0]) / np.linalg.norm([1.0, 0.8, -2.0])  # 0.3 rad


def dm_control_humanoid() -> Path:
    """dm_control's suite/humanoid.xml, located without importing dm_control."""
    spec = importlib.util.find_spec("dm_control")
    if spec is None or not spec.submodule_search_locations:
        pytest.skip("dm-control is not installed (pyproject model-packages): no suite/humanoid.xml")
    path = Path(next(iter(spec.submodule_search_locations))) / "suite" / "humanoid.xml"
    if not path.is_file():
        pytest.skip(f"dm-control is installed but has no {path}")
    return path


@pytest.fixture(scope="module")
def humanoid() -> Character:
    return import_mjcf(dm_control_humanoid()).character


def target_pose(character: Character) -> dict[str, object]:
    """A pose well away from rest on every joint and inside every limit."""
    pose: dict[str, object] = {}
    for body in character.bodies[1:]:
        joint = body.joint
        if joint.type == "ball":
            swing = joint.limits[0][1] if joint.limits else math.pi
            assert np.linalg.norm(BALL_ROTATION) < swing, body.name
            pose[body.name] = tuple(BALL_ROTATION)
            continue
        angles = []
        for low, high in joint.limits:
            end = low if abs(low) > abs(high) else high
            angles.append(RANGE_FRACTION * end)
            assert low < angles[-1] < high, body.name
        pose[body.name] = angles[0] if joint.type == "hinge" else tuple(angles)
    return pose


def joint_errors_deg(sim: Simulation, pose: dict[str, object]) -> dict[str, float]:
    """Per joint: hinge |angle - target|, universal the worse axis, ball the relative angle."""
    errors = {}
    for body, target in pose.items():
        slots = sim.index.joint(body)
        q = sim.data.qpos[slots.qpos]
        if slots.type == "ball":
            rotation = np.asarray(target, dtype=float)
            wanted = quat_from_axis_angle(rotation, float(np.linalg.norm(rotation)))
            relative = quat_multiply(quat_conjugate(wanted), q / np.linalg.norm(q))
            angle = 2.0 * math.atan2(float(np.linalg.norm(relative[1:])), abs(relative[0]))
        else:
            angle = float(np.max(np.abs(q - np.atleast_1d(target))))
        errors[body] = math.degrees(angle)
    return errors


def worst_hold_errors(character: Character, pose: dict[str, object]) -> dict[str, float]:
    """Run HOLD_S seconds from the rest pose; each joint's largest error after SETTLE_S."""
    sim = Simulation(character, WorldOptions(fixed_root=True))
    sim.controller = Controller(sim, ControlTargets(
        pose=pose,
        stance="none",
        balance=False,
        root_control=False,
        # joint-space targets: the feet too are tracked in their parent (shin) frame
        feet_in_character_frame=False,
        gravity_compensation={body.name for body in character.bodies[1:]},
    ))
    worst = dict.fromkeys(pose, 0.0)
    for _ in range(int(round(HOLD_S * sim.animation_hz))):
        sim.tick()
        assert not sim.contacts(), "the hanging legs touched the ground"
        if sim.time >= SETTLE_S:
            for body, error in joint_errors_deg(sim, pose).items():
                worst[body] = max(worst[body], error)
    return worst


def test_the_fixed_root_humanoid_holds_a_target_pose_within_2_degrees(
    humanoid: Character,
) -> None:
    pose = target_pose(humanoid)
    worst = worst_hold_errors(humanoid, pose)
    failing = {body: round(error, 2) for body, error in worst.items() if error >= TOLERANCE_DEG}
    assert not failing, f"joints beyond {TOLERANCE_DEG} deg after {SETTLE_S} s: {failing}"
    assert len(worst) == len(humanoid.bodies) - 1 == 12


def test_a_knee_without_the_torque_to_hold_its_shank_misses_the_target(
    humanoid: Character,
) -> None:
    """The check can fail: a 2 N m knee cannot hold the bent shank and foot (about 6 N m)."""
    knee = humanoid.body("right_shin")
    weak = replace(knee, joint=replace(knee.joint, torque_limit=2.0))
    character = replace(humanoid, bodies=tuple(
        weak if body.name == knee.name else body for body in humanoid.bodies))
    pose = target_pose(humanoid)
    worst = worst_hold_errors(character, pose)
    assert worst["right_shin"] > 10.0
    assert worst["left_shin"] < TOLERANCE_DEG  # the untouched knee still holds
