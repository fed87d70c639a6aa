"""The controller's tick and step path: its shortcuts compute the same numbers, to the bit.

The 60 Hz tick (Controller.on_tick) caches targets and writes in Python floats; the step is
one compiled kernel (physics/step_kernel.py, checked against MuJoCo's own Jacobians in
tests/test_step_kernel.py) whose plan is rebuilt when the structure changes. Each shortcut
is checked against the operation it replaces, bit for bit (signed zeros included).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from motionnet.physics.control import Controller, ControlTargets, EffectorTarget
from motionnet.physics.errors import ControlError
from motionnet.physics.simulation import Simulation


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


def _fresh_targets(sim: Simulation, targets: ControlTargets) -> tuple[np.ndarray, np.ndarray]:
    """qtarget, and the character-frame children's world targets and DOF axes (the kernel's
    params), as a new controller computes them for `targets`."""
    fresh = Controller(sim, ControlTargets(
        pose=dict(targets.pose), offsets=dict(targets.offsets), frames=dict(targets.frames)))
    return fresh.joint_targets.copy(), np.array(fresh._char_values)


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
        assert np.array_equal(_bits(controller.joint_targets), _bits(qtarget))
        assert np.array_equal(_bits(controller._char_values), _bits(char_targets))
        assert np.array_equal(_bits(controller._p_target), _bits(qtarget))  # the kernel's
        seen.add((float(controller.joint_targets[shin_index][0]),
                  math.copysign(1.0, controller.joint_targets[shin_index][0]),
                  tuple(controller.joint_targets[ball_index].tolist())))
    assert len(seen) >= 6  # the targets did change along the way
    # all cleared: every joint back to rest (the root's slots hold the heading's orientation)
    assert np.array_equal(controller.joint_targets[7:], sim.model.qpos0[7:])


def test_support_com_target_in_floats_matches_the_array_code() -> None:
    """The double-stance COM target in Python floats and the single-stance one given the
    controller's heading matrix are the array code's, to the bit."""
    from motionnet.physics.frames import heading_matrix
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
    from motionnet.physics.rotation import quat_from_axis_angle, quat_multiply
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


def _step_torques(sim: Simulation, controller: Controller) -> np.ndarray:
    mujoco.mj_step1(sim.model, sim.data)
    controller.before_step(sim)
    return sim.data.qfrc_applied.copy()


def test_the_kernel_plan_follows_every_change_of_structure() -> None:
    """Stance, balance, gravity compensation, effectors and character-frame joints switched
    on a running controller: each step's torques are those of a controller built for the new
    targets on the same state (no integral term, which a new controller would restart)."""
    from motionnet.physics.control import BalanceGains
    sim = Simulation.default()
    gains = BalanceGains(ki=0.0)
    t = ControlTargets()
    controller = Controller(sim, t, gains)
    hand = tuple(sim.body_position("right_hand") + 0.1)
    changes = [
        {"stance": "left"},
        {"gravity_compensation": {"head", "left_upper_arm"}},
        {"effectors": {"reach": EffectorTarget("right_hand", hand, base="torso",
                                               point=(0.03, 0.0, 0.0))}},
        {"frames": {"left_thigh": "character"}, "pose": {"left_thigh": (0.1, 0.0, 0.2)}},
        {"stance": "double", "balance": False},
        {"effectors": {}, "gravity_compensation": set(), "frames": {}, "balance": True},
    ]
    compared = 0
    for change in changes:
        for name, value in change.items():
            setattr(t, name, value)
        for _ in range(3):
            sim.forward()
            controller.on_tick(sim)
            state = sim.snapshot()
            got = _step_torques(sim, controller)
            sim.restore(state)
            fresh = Controller(sim, ControlTargets(**{
                name: getattr(t, name) for name in ("stance", "balance", "pose", "frames",
                                                    "gravity_compensation", "effectors")}),
                gains)
            expected = _step_torques(sim, fresh)
            assert np.abs(got).max() > 1.0  # the controller acts
            assert np.abs(got - expected).max() < 1e-9, change
            compared += 1
            sim.restore(state)
            for _ in range(sim.substeps):
                mujoco.mj_step1(sim.model, sim.data)
                controller.before_step(sim)
                mujoco.mj_step2(sim.model, sim.data)
    assert compared == 3 * len(changes)


def test_a_bad_effector_is_a_control_error_naming_it() -> None:
    sim = Simulation.default()
    for effector, what in ((EffectorTarget("right_hand", (0.3, 0.0), base="torso"), "target"),
                           (EffectorTarget("right_hand", (0.3, 0.0, 1.0), base="torso",
                                           kp=math.nan), "kp"),
                           (EffectorTarget("right_hand", (0.3, 0.0, 1.0), base="torso",
                                           point=(0.0, 0.0, 0.0, 1.0)), "point")):
        with pytest.raises(ControlError, match=f"effector 'reach' \\(right_hand\\): {what}"):
            Controller(sim, ControlTargets(effectors={"reach": effector}))


def test_a_bad_effector_on_a_running_controller_changes_nothing() -> None:
    """The tick checks the effectors before it changes anything: the plan, the params and the
    next step's torques stay those of the last good tick."""
    sim = Simulation.default()
    hand = tuple(sim.body_position("right_hand") + 0.1)
    t = ControlTargets(effectors={"reach": EffectorTarget("right_hand", hand, base="torso")})
    controller = Controller(sim, t)
    plan, params = controller._plan.copy(), controller._params.copy()
    state = sim.snapshot()
    before = _step_torques(sim, controller)
    sim.restore(state)
    t.stance = "left"  # a structure change in the same tick
    t.effectors["reach"] = EffectorTarget("right_hand", (0.3, math.inf, 1.0), base="torso")
    with pytest.raises(ControlError, match="effector 'reach' \\(right_hand\\): target"):
        controller.on_tick(sim)
    assert np.array_equal(controller._plan, plan)
    assert np.array_equal(controller._params, params)
    assert np.array_equal(_step_torques(sim, controller), before)
    assert np.abs(before).max() > 1.0


def test_the_public_gain_and_target_accessors_are_read_only_views() -> None:
    """joint_targets, dof_kp and dof_kd show the live arrays (a new stiffness shows) and cannot
    be written through."""
    sim = Simulation.default()
    controller = Controller(sim, ControlTargets())
    sim.controller = controller
    sim.tick()
    kp = controller.dof_kp.copy()
    for array in (controller.joint_targets, controller.dof_kp, controller.dof_kd):
        with pytest.raises(ValueError, match="read-only"):
            array[-1] = 0.0
    controller.targets = ControlTargets(stiffness=0.5)
    sim.tick()
    assert np.array_equal(controller.dof_kp[6:], 0.5 * kp[6:])
