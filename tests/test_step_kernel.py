"""The compiled 1200 Hz step (physics/step_kernel.py) against a reference built from MuJoCo.

The reference recomputes each part of thesis section 3.4 from the state after mj_step1 with
MuJoCo's own functions (mj_differentiatePos, mju_subQuat, mj_jac, mj_jacSubtreeCom,
mj_subtreeVel) rather than from cdof arithmetic, using only the controller's tick constants
(targets, gains, COM target, ankle bounds, hip shares). Each part can be left out
(`without`), so the tests also show every part moves the torques: a kernel that dropped or
broke one would fail.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from motionnet.controllers.walk_network import WALK_JSON
from motionnet.controllers.walk_trials import walk_simulation
from motionnet.node_tree.json_format import load
from motionnet.physics import step_kernel
from motionnet.physics.control import Controller, ControlTargets, EffectorTarget
from motionnet.physics.humanoid import default_humanoid
from motionnet.physics.mjcf_build import WorldOptions
from motionnet.physics.simulation import Simulation

PARTS = ("pd", "char", "gc", "balance", "moment", "ankle", "roll", "effectors", "root", "limit")
TOLERANCE = 1e-8  # N m


def reference_pd(sim: Simulation, c: Controller) -> tuple[np.ndarray, np.ndarray]:
    """The PD tracking torques (root DOFs zero) and the root servo's world torque."""
    model, data, index = sim.model, sim.data, sim.index
    error = np.zeros(model.nv)
    mujoco.mj_differentiatePos(model, error, 1.0, data.qpos, c.joint_targets)
    tau = c.dof_kp * error - c.dof_kd * data.qvel
    child_error = np.zeros(3)
    width = step_kernel.CHAR_WIDTH
    for n, (_, slots, body_id, _) in enumerate(c._char_joints):
        values = np.array(c._char_values[width * n:width * (n + 1)])
        mujoco.mju_subQuat(child_error, values[:4], data.xquat[body_id])
        dofs = slots.dofs
        rows = values[4:4 + 3 * len(dofs)].reshape(-1, 3)  # DOF axes in the child's frame
        tau[dofs] = c.dof_kp[dofs] * (rows @ child_error) - c.dof_kd[dofs] * data.qvel[dofs]
    root = np.zeros(3)
    if index.free_root:
        root = data.xmat[index.root_id].reshape(3, 3) @ tau[3:6]
        tau[:6] = 0.0
    return tau, root


def reference_torques(sim: Simulation, controller: Controller, *,
                      without: frozenset[str] = frozenset()) -> np.ndarray:
    """qfrc_applied as thesis 3.4 defines it; `without` leaves parts out (PARTS)."""
    c, t, gains = controller, controller.targets, controller.gains
    model, data, index = sim.model, sim.data, sim.index
    nv, root_id = model.nv, index.root_id
    tau, root = reference_pd(sim, c)
    if "pd" in without:
        tau[:], root[:] = 0.0, 0.0
    if "char" in without:  # every joint in its parent's frame
        error = np.zeros(nv)
        mujoco.mj_differentiatePos(model, error, 1.0, data.qpos, c.joint_targets)
        for _, slots, _, _ in c._char_joints:
            d = slots.dofs
            tau[d] = c.dof_kp[d] * error[d] - c.dof_kd[d] * data.qvel[d]
    jacp, jacr = np.zeros((3, nv)), np.zeros((3, nv))

    # gravity compensation: -(the subtree's weight)^T J_com, the torque that holds it up
    if "gc" not in without:
        weight = abs(model.opt.gravity[2])
        for body in t.gravity_compensation:
            slots = index.joint(body)
            mujoco.mj_jacSubtreeCom(model, data, jacp, slots.body_id)
            tau[slots.dofs] += (model.body_subtreemass[slots.body_id] * weight
                                * jacp[2, slots.dofs])

    # COM balance through the stance ankles and knees, the ankles clamped to their feet
    stances = {"left": ["left"], "right": ["right"], "double": ["left", "right"]}
    legs = c._legs
    balanced = stances.get(t.stance, []) if (legs and t.balance) else []
    if balanced and "balance" not in without:
        mujoco.mj_subtreeVel(model, data)
        com, velocity = data.subtree_com[root_id], data.subtree_linvel[root_id]
        accel = (gains.kp * (c.com_target()[:2] - com[:2])
                 + gains.kd * (c._desired_velocity[:2] - velocity[:2]) + c._integral_accel)
        norm = math.hypot(*accel)
        force = (model.body_subtreemass[root_id] * accel
                 * (1.0 if norm <= gains.max_accel else gains.max_accel / norm))
        for n, leg in enumerate(balanced):
            ankle, knee = legs[leg].ankle_dofs, legs[leg].knee_dofs
            assert len(ankle) == 2
            mujoco.mj_jac(model, data, jacp, jacr, com, index.body_id(legs[leg].foot))
            pitch, roll = -jacp[:2, ankle].T @ force / len(balanced)
            tau[knee] += -jacp[:2, knee].T @ force / len(balanced)
            weight_moment, pitch_low, pitch_high, roll_low, roll_high = c._ankle_bounds[n]
            pitch += weight_moment if "moment" not in without else 0.0
            kept = roll
            if "ankle" not in without:
                pitch = min(max(pitch, pitch_low), pitch_high)
                kept = min(max(roll, roll_low), roll_high)
            tau[ankle] += (pitch, kept)
            if c._double_contact and "roll" not in without:  # the excess to the hip
                hip = legs[leg].hip_dofs
                tau[hip] -= (roll - kept) * (jacr[:, hip].T @ jacr[:, ankle[1]])

    # virtual forces: a capped spring-damper at a body point, J^T F on the chain to the base
    for effector in t.effectors.values() if "effectors" not in without else ():
        body = index.body_id(effector.body)
        point = data.xpos[body] + data.xmat[body].reshape(3, 3) @ np.array(effector.point)
        mujoco.mj_jac(model, data, jacp, jacr, point, body)
        chain = index.chain_dofs(effector.body, effector.base)
        jac = jacp[:, chain]
        force = (effector.kp * (np.array(effector.target) - point)
                 - effector.kd * (jac @ data.qvel[chain]))
        norm = np.linalg.norm(force)
        if norm > effector.max_force:
            force *= effector.max_force / norm
        tau[chain] += jac.T @ force

    # the root rule: the stance hips give the pelvis the servo's torque minus its children's
    if (index.free_root and legs and t.stance in stances and t.root_control
            and "root" not in without):
        pelvis = sim.character.root.name
        moment = -root
        for child in sim.character.children(pelvis):
            slots = index.joint(child.name)
            mujoco.mj_jacBody(model, data, None, jacr, slots.body_id)
            moment -= jacr[:, slots.dofs] @ tau[slots.dofs]
        if c._double_contact:  # sideways the closed legs resist by themselves
            forward = np.array(c._heading_forward_floats)
            moment -= (moment @ forward) * forward
        hips = [(dof, leg) for leg in ("left", "right") for dof in legs[leg].hip_dofs]
        for (dof, leg), share in zip(hips, c._hip_share, strict=True):
            mujoco.mj_jacBody(model, data, None, jacr, index.body_id(legs[leg].hip))
            tau[dof] += share * (jacr[:, dof] @ moment)

    if "limit" in without:
        return tau
    limit = np.where(index.actuated, index.dof_torque_limit, 0.0)
    return np.clip(tau, -limit, limit)


class _Checker:
    """Simulation's controller: the real one, with the reference checked before each step."""

    def __init__(self, inner, controller: Controller, parts_every: int = 0) -> None:
        self.inner, self.c, self.parts_every = inner, controller, parts_every
        self.worst = self.peak = 0.0
        self.effect = dict.fromkeys(PARTS, 0.0)  # largest change of leaving a part out
        self.tracking: list[tuple[float, float]] = []  # kernel, reference per tick
        self.seen: set[tuple[str, bool]] = set()  # (stance, double contact)
        self._abs_sum, self._steps = 0.0, 0

    def on_tick(self, sim: Simulation) -> None:
        if self._steps:
            self.tracking.append((self.c.tracking_torque, self._abs_sum / self._steps))
        self.inner.on_tick(sim)
        self._abs_sum, self._steps = 0.0, 0
        self.seen.add((self.c.targets.stance, self.c._double_contact))
        self._check_tick_constants(sim)

    def _check_tick_constants(self, sim: Simulation) -> None:
        """The character-frame rows are the DOF axes in the child's frame (tick state)."""
        data, width = sim.data, step_kernel.CHAR_WIDTH
        for n, (_, slots, body_id, _) in enumerate(self.c._char_joints):
            rows = np.array(self.c._char_values[width * n + 4:width * (n + 1)])
            axes = (np.eye(3) if slots.type == "ball"
                    else data.xaxis[list(slots.joint_ids)] @ data.xmat[body_id].reshape(3, 3))
            assert np.allclose(rows[:axes.size].reshape(-1, 3), axes, atol=1e-12)

    def before_step(self, sim: Simulation) -> None:
        pd, _ = reference_pd(sim, self.c)
        self._abs_sum += float(np.abs(pd).sum())
        expected = reference_torques(sim, self.c)
        every = self.parts_every
        left_out = ({part: reference_torques(sim, self.c, without=frozenset((part,)))
                     for part in PARTS} if every and self._steps % every == 0 else {})
        self._steps += 1
        self.inner.before_step(sim)
        got = sim.data.qfrc_applied
        self.worst = max(self.worst, float(np.abs(got - expected).max()))
        self.peak = max(self.peak, float(np.abs(got).max()))
        for part, torques in left_out.items():
            self.effect[part] = max(self.effect[part], float(np.abs(got - torques).max()))


def _every_part(sim: Simulation, stance: str) -> ControlTargets:
    right, left = sim.body_position("right_hand"), sim.body_position("left_hand")
    return ControlTargets(
        pose={"left_upper_arm": (0.3, -0.4, 0.2), "right_forearm": 0.7, "torso": (0.1, 0.05, 0.0),
              "head": (0.99, 0.0, 0.1, 0.05), "left_shin": 0.3, "right_hand": (0.2, -0.1)},
        offsets={"right_upper_arm": (0.0, 0.3, 0.0), "left_forearm": 2.5, "left_shin": 0.1},
        frames={"left_upper_arm": "character", "right_forearm": "character"},
        stance=stance, desired_com_velocity=(0.1, 0.05),
        gravity_compensation={"head", "left_upper_arm", "right_upper_arm", "right_forearm"},
        effectors={
            "reach": EffectorTarget("right_hand", tuple(right + (0.15, -0.05, 0.1)), "torso",
                                    point=(0.04, 0.01, -0.03)),
            "wave": EffectorTarget("left_hand", tuple(left + (0.3, 0.2, 0.4)), "torso",
                                   max_force=60.0)})


def _run(sim: Simulation, checker: _Checker, ticks: int) -> _Checker:
    sim.controller = checker
    for _ in range(ticks):
        sim.tick()
    return checker


# on one foot the ankle's pitch stays at its heel bound, so the weight moment never shows
@pytest.mark.parametrize(("stance", "velocity", "hidden"), [
    ("left", (0.15, 0.05), {"moment"}), ("double", (0.05, 0.0), set())])
def test_the_kernel_gives_the_reference_torques_with_every_part_on(
        stance: str, velocity: tuple[float, float], hidden: set[str]) -> None:
    """Every part at once, to 1e-8 N m at every step; leaving any out changes the torques."""
    sim = Simulation.default()
    targets = _every_part(sim, stance)
    targets.desired_com_velocity = velocity
    controller = Controller(sim, targets)
    checker = _run(sim, _Checker(controller, controller, parts_every=4), 24)
    assert checker.worst < TOLERANCE, checker.worst
    assert checker.peak > 100.0  # real torques, not zeros
    moving = {part for part, effect in checker.effect.items() if effect > 1.0}
    assert moving == set(PARTS) - hidden, checker.effect  # both feet down: roll excess too


def test_the_shipped_walk_gives_the_reference_torques() -> None:
    """2.5 s of controllers/walk.json after 1 s: both stances, with and without double contact."""
    sim = walk_simulation(load(WALK_JSON))
    network = sim.controller
    sim.run(1.0)  # into the walk
    checker = _run(sim, _Checker(network, network.controller, parts_every=10), 150)
    assert checker.worst < TOLERANCE, checker.worst
    assert checker.peak > 100.0
    stances = {stance for stance, _ in checker.seen}
    assert {"left", "right"} <= stances and {True, False} <= {d for _, d in checker.seen}
    # the walk steers by its swing hip (no COM balance, no effectors)
    assert {p for p, e in checker.effect.items() if e > 0.1} == {
        "pd", "char", "gc", "root"}, checker.effect


def test_a_fixed_root_character_gives_the_reference_torques() -> None:
    """No free root: no root rule, no balance (stance 'none'), identity heading."""
    sim = Simulation(default_humanoid(), WorldOptions(fixed_root=True))
    targets = _every_part(sim, "none")
    targets.frames["left_foot"] = "character"
    controller = Controller(sim, targets)
    checker = _run(sim, _Checker(controller, controller, parts_every=4), 12)
    assert checker.worst < TOLERANCE, checker.worst
    assert checker.peak > 20.0
    assert {p for p, e in checker.effect.items() if e > 1.0} == {
        "pd", "char", "gc", "effectors", "limit"}, checker.effect


def test_tracking_torque_is_the_mean_abs_pd_torque_of_the_tick() -> None:
    """The feedback's tracking torque: mean over the tick's steps of sum |PD|, root excluded."""
    sim = Simulation.default()
    controller = Controller(sim, _every_part(sim, "double"))
    checker = _run(sim, _Checker(controller, controller), 8)
    kernel, reference = np.array(checker.tracking).T
    assert len(kernel) == 7 and reference.min() > 100.0
    assert np.abs(kernel - reference).max() < 1e-9 * reference.max()


def test_sub_quat_is_mju_sub_quat() -> None:
    """Random, unnormalised, equal, half-turn (both sides of pi) and near-identity pairs."""
    rng = np.random.default_rng(5)
    pairs = [(q, q) for q in rng.standard_normal((5, 4))]
    pairs += [(rng.standard_normal(4) * rng.uniform(0.1, 10.0), rng.standard_normal(4))
              for _ in range(500)]
    identity = np.array([1.0, 0.0, 0.0, 0.0])
    half_turns = [np.array([math.cos(a / 2), 0.0, math.sin(a / 2), 0.0])
                  for a in (math.pi - 1e-9, math.pi, math.pi + 1e-9, -math.pi)]
    pairs += [(turn, identity) for turn in half_turns] + [
        (identity, identity), (-identity, identity), (identity + [0, 1e-17, 0, 0], identity)]
    expected = np.zeros(3)
    for a, b in pairs:
        mujoco.mju_subQuat(expected, a, b)
        got = step_kernel._sub_quat(*a, *b)
        assert np.abs(np.array(got) - expected).max() < 1e-12, (a, b, got, expected)
