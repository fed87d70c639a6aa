"""The 1200 Hz controller path: its shortcuts compute the same numbers, to the bit.

Controller.before_step trades numpy calls for cheaper equivalents (see its docstring); the
tuned controllers depend on trajectories staying the same, so each shortcut is checked
against the operation it replaces, bit for bit (signed zeros and NaN included).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from physics.control import Controller, ControlTargets, EffectorTarget, _clamp
from physics.simulation import Simulation


def _bits(values) -> np.ndarray:
    return np.asarray(values, dtype=float).view(np.int64)


def test_dot_is_the_blas_call_of_matmul() -> None:
    """a.dot(x), np.dot(a, x, out), a.dot(x, out) and x.dot(a) are a @ x and a.T @ x, and
    a.dot(x) is x @ a.T (support.py's sole points), to the bit."""
    rng = np.random.default_rng(0)
    for rows in range(1, 10):
        for cols in (2, 3, 6):
            for _ in range(20):
                a = rng.standard_normal((rows, cols))
                x = rng.standard_normal(cols)
                y = rng.standard_normal(rows)
                assert np.array_equal(_bits(a.dot(x)), _bits(a @ x))
                assert np.array_equal(_bits(np.dot(a, x, np.zeros(rows))), _bits(a @ x))
                assert np.array_equal(_bits(a.dot(x, np.zeros(rows))), _bits(a @ x))
                assert np.array_equal(_bits(a.dot(x)), _bits(x @ a.T))
                assert np.array_equal(_bits(y.dot(a)), _bits(a.T @ y))


def test_clamp_is_numpy_minimum_of_maximum() -> None:
    """Ties (which pick the sign of a zero), infinities and NaN as np.maximum/np.minimum."""
    values = [-2.0, -1.0, -0.0, 0.0, 0.5, 1.0, 2.0, math.inf, -math.inf, math.nan]
    bounds = [(-1.0, 1.0), (-0.0, 0.0), (0.0, 0.0), (-0.0, -0.0), (0.0, -0.0), (-1.0, -1.0)]
    cases = [(v, low, high) for v in values for low, high in bounds]
    value, low, high = (np.array(column) for column in zip(*cases, strict=True))
    expected = np.minimum(np.maximum(value, low), high)
    got = [_clamp(*case) for case in cases]
    assert np.array_equal(_bits(got), _bits(expected))


def test_ball_joint_difference_is_mju_subquat() -> None:
    """The joint errors and the character-frame errors of all joints come from one
    mj_differentiatePos call: on the character's joints it gives the character model's own
    differences, on the appended ball joints mju_subQuat, to the bit."""
    sim = Simulation.default()
    model = sim.model
    together_model = Controller(sim, ControlTargets())._difference_model(3)
    nq, nv = model.nq, model.nv
    rng = np.random.default_rng(1)
    together, alone, joints = np.zeros(nv + 9), np.zeros(3), np.zeros(nv)
    for _ in range(200):
        current = rng.standard_normal(nq + 12)
        target = rng.standard_normal(nq + 12)
        mujoco.mj_differentiatePos(together_model, together, 1.0, current, target)
        mujoco.mj_differentiatePos(model, joints, 1.0, current[:nq], target[:nq])
        assert np.array_equal(_bits(together[:nv]), _bits(joints))
        for k in range(3):
            at = nq + 4 * k
            mujoco.mju_subQuat(alone, target[at:at + 4], current[at:at + 4])
            assert np.array_equal(_bits(together[nv + 3 * k:nv + 3 * k + 3]), _bits(alone))


def test_dot_into_a_buffer_8_bytes_off_is_a_fresh_dot() -> None:
    """The balance's J^T F is written by a.dot(x, out) into a slice of a buffer, which may
    start 8 bytes off a 16-byte boundary: the bits are those of a fresh a.dot(x)."""
    rng = np.random.default_rng(3)
    buffer = np.zeros(64)
    for rows in range(1, 13):
        for offset in (0, 1, 2, 3):
            out = buffer[offset:offset + rows]
            for _ in range(30):
                a = rng.standard_normal((rows, 3))
                x = rng.standard_normal(3)
                a.dot(x, out)
                assert np.array_equal(_bits(out), _bits(a.dot(x)))


def test_gravity_and_balance_torques_added_at_once_match_added_apart() -> None:
    """With no DOF shared, one fancy add of both torque sets is the two adds in sequence."""
    sim = Simulation.default()
    hand = sim.body_position("right_hand")
    targets = ControlTargets(
        gravity_compensation={"head", "left_upper_arm", "right_upper_arm", "right_forearm"},
        effectors={"reach": EffectorTarget("right_hand", tuple(hand + 0.05), base="torso")},
        frames={"left_upper_arm": "character"},
    )
    controller = Controller(sim, targets)
    sim.controller = controller
    sim.run(0.3)
    assert controller._added_at_once
    start = sim.snapshot()
    runs = []
    for merged in (True, False):
        sim.restore(start)
        controller._added_at_once = merged
        torques = []
        for _ in range(6):
            sim.tick()
            torques.append(sim.data.qfrc_applied.copy())
        runs.append((np.array(torques), sim.data.qpos.copy()))
    (torques_at_once, qpos_at_once), (torques_apart, qpos_apart) = runs
    assert np.abs(torques_at_once).max() > 1.0  # torques really were applied
    assert np.array_equal(_bits(torques_at_once), _bits(torques_apart))
    assert np.array_equal(_bits(qpos_at_once), _bits(qpos_apart))




class _Nudging:
    """Wraps a controller; its tick moves the root by `nudge` (0: leaves the state alone)."""

    def __init__(self, controller: Controller, nudge: float) -> None:
        self.controller, self.nudge = controller, nudge

    def on_tick(self, sim: Simulation) -> None:
        self.controller.on_tick(sim)
        sim.data.qpos[0] += self.nudge

    def before_step(self, sim: Simulation) -> None:
        self.controller.before_step(sim)


@pytest.mark.parametrize("nudge", [0.0, 1e-3], ids=["state-kept", "state-changed"])
def test_tick_skipping_the_first_mj_step1_matches_stepping_in_full(nudge: float) -> None:
    """After the tick's mj_forward the first step skips mj_step1: the trajectory is the one of
    mj_step1 + controller + mj_step2 at every step, to the bit, and a tick that changes the
    state makes the step run mj_step1 again."""
    runs = []
    for skipping in (True, False):
        sim = Simulation.default()
        sim.controller = _Nudging(Controller(sim, ControlTargets()), nudge)
        for _ in range(15):
            if skipping:
                sim.tick()
            else:
                sim.forward()
                sim.controller.on_tick(sim)
                for _ in range(sim.substeps):
                    mujoco.mj_step1(sim.model, sim.data)
                    sim.controller.before_step(sim)
                    mujoco.mj_step2(sim.model, sim.data)
        runs.append(np.concatenate([sim.data.qpos, sim.data.qvel, sim.data.qfrc_applied]))
    assert np.abs(runs[0][-sim.model.nv:]).max() > 1.0  # the controller really acted
    assert np.array_equal(_bits(runs[0]), _bits(runs[1]))


def test_the_gathered_cdof_views_start_16_byte_aligned_as_new_arrays_do() -> None:
    """BLAS's a.dot(x) may give other bits for a matrix 8 bytes off a 16-byte boundary (it
    does with OpenBLAS on x86-64); the views the step's products read are laid out on
    16-byte boundaries, where a fresh array's (the gather they replace) starts, and give
    the same bits as a fresh copy."""
    sim = Simulation.default()
    hand = sim.body_position("right_hand")
    targets = ControlTargets(
        gravity_compensation={"head", "left_upper_arm", "right_forearm"}, stance="left",
        effectors={"reach": EffectorTarget("right_hand", tuple(hand + 0.05), base="torso")})
    controller = Controller(sim, targets)
    matrices = [controller._bal_lin_rows, controller._pelvis_axis_rows,
                *[effector[3] for effector in controller._effectors]]  # motion axes
    assert controller._bal_lin_rows.size % 2 == 1  # one stance leg: the next view is padded
    rng = np.random.default_rng(2)
    for matrix in matrices:
        assert matrix.size and matrix.ctypes.data % 16 == 0
        for _ in range(50):
            x = rng.standard_normal(matrix.shape[1])
            matrix[:] = rng.standard_normal(matrix.shape)
            assert np.array_equal(_bits(matrix.dot(x)), _bits(matrix.copy().dot(x)))


def _fresh_targets(sim: Simulation, targets: ControlTargets) -> tuple[np.ndarray, np.ndarray]:
    """qtarget, and it followed by the character-frame children's world targets (the step's
    second mj_differentiatePos input), as a new controller computes them for `targets`."""
    fresh = Controller(sim, ControlTargets(
        pose=dict(targets.pose), offsets=dict(targets.offsets), frames=dict(targets.frames)))
    return fresh._qtarget.copy(), fresh._difference[3].copy()


def test_cached_joint_targets_follow_every_change_of_the_targets() -> None:
    """on_tick keeps each joint's target while its value is the same numbers, and writes into
    qtarget only the joints that changed: after each change (in place, a new equal object,
    a signed zero, an array changed in place, a removed joint, an offset, a frame), the
    targets are those a new controller computes, to the bit."""
    sim = Simulation.default()
    sim.run(0.1)
    t = ControlTargets(pose={"left_shin": 0.3, "right_thigh": (0.1, -0.2, 0.0)})
    controller = Controller(sim, t)
    ball_index = sim.index.joint("right_thigh").qpos
    shin_index = sim.index.joint("left_shin").qpos
    array = np.array([0.2, 0.1, 0.0])

    def changes():
        yield  # as set
        t.pose["left_shin"] = 0.5  # in place
        yield
        t.pose["right_thigh"] = (0.1, -0.2, 0.0)  # a new tuple, equal: kept
        yield
        t.pose["left_shin"] = -0.0
        yield
        t.pose["left_shin"] = 0.0  # equal to -0.0, but not the same target bits
        yield
        t.pose["right_thigh"] = array
        yield
        array[1] = -0.4  # the same array, changed in place
        yield
        del t.pose["left_shin"]
        yield
        t.offsets["left_forearm"] = 0.25  # an offset alone
        yield
        t.offsets["right_thigh"] = (0.0, 0.0, 0.3)
        yield
        t.pose["left_forearm"] = 0.1  # with the offset now
        yield
        t.frames["left_thigh"] = "character"
        yield
        t.pose["left_thigh"] = (0.2, 0.0, 0.1)
        yield
        t.frames["left_thigh"] = "parent"
        yield
        t.offsets.clear()
        t.pose.clear()
        yield

    seen = set()
    for _ in changes():
        controller.on_tick(sim)
        qtarget, char_targets = _fresh_targets(sim, t)
        assert np.array_equal(_bits(controller._qtarget), _bits(qtarget))
        assert np.array_equal(_bits(controller._difference[3]), _bits(char_targets))
        seen.add((float(controller._qtarget[shin_index][0]),
                  math.copysign(1.0, controller._qtarget[shin_index][0]),
                  tuple(controller._qtarget[ball_index].tolist())))
    assert len(seen) >= 6  # the targets did change along the way
    # all cleared: every joint back to rest (the root's slots hold the heading's orientation)
    assert np.array_equal(controller._qtarget[7:], sim.model.qpos0[7:])


def test_support_com_target_in_floats_matches_the_array_code() -> None:
    """The double-stance COM target in Python floats and the single-stance one given the
    controller's heading matrix are the array code's, to the bit."""
    from physics.frames import heading_matrix
    sim = Simulation.default()
    sim.run(0.3)
    support = Controller(sim, ControlTargets()).support
    com = support._com
    for ratio in (0.0, 0.3, 0.45, 1.0):
        left = support.sole_point(support.left, ratio)
        right = support.sole_point(support.right, ratio)
        expected = 0.5 * (left + right)
        expected[2] = com[2]
        assert np.array_equal(_bits(support.com_target("double", ratio, 0.0)), _bits(expected))
        heading = heading_matrix(sim.data.xquat[sim.index.root_id])
        for stance in ("left", "right"):
            for swing in (-0.5, -0.0, 0.0, 0.25, 0.5, 0.75, 1.0, 2.0):
                given = support.com_target(stance, ratio, swing, heading)
                centre = left if stance == "left" else right
                side = heading[:, 1] * (1.0 if stance == "left" else -1.0)
                clipped = float(np.clip(swing, 0.0, 1.0))
                lateral = ((0.5 * (left + right) - centre) @ side * (1.0 - 2.0 * clipped)
                           if clipped <= 0.5 else support.soles[
                               support.left if stance == "left" else support.right
                           ].half_width * (2.0 * clipped - 1.0))
                target = centre + lateral * side
                target[2] = com[2]
                assert np.array_equal(_bits(given), _bits(target))
                assert np.array_equal(_bits(given),
                                      _bits(support.com_target(stance, ratio, swing)))


def test_child_in_heading_in_floats_is_the_quaternion_code() -> None:
    """The character-frame child orientation, written in Python floats, is the rest
    orientation times frames.quat_from_axis_angle of each axis, by frames.quat_multiply."""
    from physics.frames import quat_from_axis_angle, quat_multiply
    sim = Simulation.default()
    controller = Controller(sim, ControlTargets())
    rng = np.random.default_rng(3)
    checked = 0
    for body in sim.character.bodies[1:]:
        slots = sim.index.joint(body.name)
        for _ in range(10):
            if slots.type == "ball":
                value = rng.standard_normal(4)
                value /= np.linalg.norm(value)
                expected = quat_multiply(np.asarray(body.quat, dtype=float), value)
            else:
                value = rng.uniform(-2.0, 2.0, len(slots.dofs))
                value[0] = -0.0 if checked % 3 == 0 else value[0]
                expected = np.asarray(body.quat, dtype=float)
                for axis, angle in zip(body.joint.axes, value, strict=True):
                    expected = quat_multiply(expected, quat_from_axis_angle(axis, float(angle)))
            got = controller._child_in_heading(body.name, slots, value)
            assert np.array_equal(_bits(got), _bits(expected))
            checked += 1
    assert checked >= 100
