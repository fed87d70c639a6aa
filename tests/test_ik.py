"""Analytical limb IK checked against MuJoCo's own forward kinematics (no mocks)."""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from motionnet.physics.character import Character
from motionnet.physics.errors import ControlError, ModelError
from motionnet.physics.humanoid import default_humanoid
from motionnet.physics.ik import (
    Limb,
    LimbSolution,
    Pose,
    character_to_base,
    find_limbs,
    forward,
    heading_frame,
    solve,
)
from motionnet.physics.mjcf_build import WorldOptions, build_model, joint_names
from motionnet.physics.rotation import matrix_to_quat

LIMBS = ("left_foot", "right_foot", "left_hand", "right_hand")
SAMPLES = 200
POSITION_TOL = 1e-6
ANGLE_TOL = 1e-6


# --- helpers independent of physics.ik: MuJoCo's own quaternion functions ----------------------


def mj_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return out


def mj_conj(q: np.ndarray) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_negQuat(out, np.asarray(q, dtype=float))
    return out


def mj_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(v, dtype=float), np.asarray(q, dtype=float))
    return out


def mj_axis_angle(axis, angle: float) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_axisAngle2Quat(out, np.asarray(axis, dtype=float), angle)
    return out


def angle_between(a: np.ndarray, b: np.ndarray) -> float:
    d = mj_mul(mj_conj(a), b)
    return 2.0 * math.atan2(float(np.linalg.norm(d[1:])), abs(float(d[0])))


def random_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def random_direction(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


class Rig:
    """A compiled character with the qpos addresses of every limb joint."""

    def __init__(self, character: Character, fixed_root: bool = True) -> None:
        self.character = character
        self.model = build_model(character, WorldOptions(fixed_root=fixed_root))
        self.data = mujoco.MjData(self.model)
        self.names = joint_names(character)
        self.limbs = {name: Limb.from_character(character, name) for name in LIMBS}

    def qposadr(self, body: str, index: int = 0) -> int:
        joint = self.model.joint(self.names[body][index])
        return int(joint.qposadr[0])

    def body_id(self, name: str) -> int:
        return self.model.body(name).id

    def joint_id(self, body: str, index: int = 0) -> int:
        return self.model.joint(self.names[body][index]).id

    def apply(self, limb: Limb, solution: LimbSolution) -> None:
        qpos = self.data.qpos
        adr = self.qposadr(limb.root)
        qpos[adr:adr + 4] = solution.root_quat / np.linalg.norm(solution.root_quat)
        qpos[self.qposadr(limb.middle)] = solution.middle_angle
        qpos[self.qposadr(limb.end, 0)] = solution.end_angles[0]
        qpos[self.qposadr(limb.end, 1)] = solution.end_angles[1]
        mujoco.mj_kinematics(self.model, self.data)

    def set_joints(self, limb: Limb, root_quat, middle, end) -> None:
        qpos = self.data.qpos
        adr = self.qposadr(limb.root)
        qpos[adr:adr + 4] = root_quat
        qpos[self.qposadr(limb.middle)] = middle
        qpos[self.qposadr(limb.end, 0)] = end[0]
        qpos[self.qposadr(limb.end, 1)] = end[1]
        mujoco.mj_kinematics(self.model, self.data)

    def randomise_torso(self, rng: np.random.Generator) -> None:
        """Tilt the torso (the arms' base) so base-frame handling is really tested."""
        adr = self.qposadr("torso")
        self.data.qpos[adr:adr + 4] = random_quat(rng)
        mujoco.mj_kinematics(self.model, self.data)

    def base_pose(self, limb: Limb) -> tuple[np.ndarray, np.ndarray]:
        b = self.body_id(limb.base)
        return self.data.xpos[b].copy(), self.data.xquat[b].copy()

    def to_world(self, limb: Limb, pos: np.ndarray) -> np.ndarray:
        base_pos, base_quat = self.base_pose(limb)
        return base_pos + mj_rotate(base_quat, pos)

    def to_base(self, limb: Limb, world: np.ndarray) -> np.ndarray:
        base_pos, base_quat = self.base_pose(limb)
        return mj_rotate(mj_conj(base_quat), world - base_pos)

    def quat_to_base(self, limb: Limb, world_quat: np.ndarray) -> np.ndarray:
        return mj_mul(mj_conj(self.base_pose(limb)[1]), world_quat)

    def quat_to_world(self, limb: Limb, quat: np.ndarray) -> np.ndarray:
        return mj_mul(self.base_pose(limb)[1], quat)

    def hip(self, limb: Limb) -> np.ndarray:
        """The ball joint's centre in world coordinates, as MuJoCo places it."""
        return self.data.xanchor[self.joint_id(limb.root)].copy()

    def end_pose(self, limb: Limb) -> tuple[np.ndarray, np.ndarray]:
        e = self.body_id(limb.end)
        return self.data.xpos[e].copy(), self.data.xquat[e].copy()


def odd_humanoid() -> Character:
    """The default humanoid with tilted rest frames and joint anchors off the body origins."""
    character = default_humanoid()
    tilt = {
        "thigh": ((0.3, 1.0, 0.2), 0.15),
        "shin": ((1.0, 0.2, -0.1), 0.1),
        "foot": ((0.0, 0.3, 1.0), 0.2),
        "upper_arm": ((1.0, -0.4, 0.2), 0.2),
        "forearm": ((0.2, 0.1, 1.0), 0.12),
        "hand": ((1.0, 1.0, 0.0), 0.25),
    }
    anchors = {
        "thigh": (0.01, -0.02, 0.03),
        "shin": (0.02, 0.01, -0.015),
        "foot": (0.03, -0.01, -0.02),
        "upper_arm": (-0.015, 0.02, 0.01),
        "forearm": (0.01, -0.01, 0.02),
        "hand": (0.0, 0.02, -0.03),
    }
    bodies = []
    for body in character.bodies:
        part = body.name.split("_", 1)[-1]
        if part in tilt:
            axis, angle = tilt[part]
            body = replace(
                body,
                quat=tuple(mj_axis_angle(np.array(axis) / np.linalg.norm(axis), angle)),
                joint=replace(body.joint, anchor=anchors[part]),
            )
        bodies.append(body)
    return replace(character, name="odd_humanoid", bodies=tuple(bodies))


@pytest.fixture(scope="module")
def rig() -> Rig:
    return Rig(default_humanoid())


@pytest.fixture(scope="module")
def odd_rig() -> Rig:
    return Rig(odd_humanoid())


# --- structure ----------------------------------------------------------------------------


def test_limbs_of_default_humanoid() -> None:
    character = default_humanoid()
    limbs = find_limbs(character)
    assert sorted(limbs) == sorted(LIMBS)
    foot = limbs["left_foot"]
    assert (foot.base, foot.root, foot.middle, foot.end) == (
        "pelvis", "left_thigh", "left_shin", "left_foot"
    )
    hand = limbs["right_hand"]
    assert (hand.base, hand.root, hand.middle) == ("torso", "right_upper_arm", "right_forearm")
    np.testing.assert_allclose(foot.hinge_axis, (0.0, 1.0, 0.0))
    np.testing.assert_allclose(hand.hinge_axis, (0.0, -1.0, 0.0))
    np.testing.assert_allclose(foot.end_axes[0], (0.0, 1.0, 0.0))
    np.testing.assert_allclose(foot.end_axes[1], (1.0, 0.0, 0.0))
    np.testing.assert_allclose(foot.upper_rest_direction, (0.0, 0.0, -1.0), atol=1e-12)
    np.testing.assert_allclose(foot.lower_rest_direction, (0.0, 0.0, -1.0), atol=1e-12)
    assert foot.max_reach == pytest.approx(foot.upper_length + foot.lower_length)
    # The knee can bend 2.6 rad at most: the closest reach is set by that limit.
    assert foot.min_reach == pytest.approx(foot.reach_at(2.6))
    assert foot.min_reach > abs(foot.upper_length - foot.lower_length)
    assert foot.middle_limits == (-0.05, 2.6)
    assert foot.end_limits == ((-0.8, 0.8), (-0.6, 0.6))
    assert foot.root_limit == 2.0
    # Knees point forward, elbows backward.
    np.testing.assert_allclose(foot.default_pole, (1.0, 0.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(hand.default_pole, (-1.0, 0.0, 0.0), atol=1e-12)


@pytest.mark.parametrize("name", ["torso", "head", "left_shin", "left_thigh", "pelvis"])
def test_wrong_structure_is_a_model_error(name: str) -> None:
    with pytest.raises(ModelError, match="ball \\(root\\) -> hinge \\(middle\\)"):
        Limb.from_character(default_humanoid(), name)


def test_missing_body_and_universal_on_ball_are_model_errors() -> None:
    character = default_humanoid()
    with pytest.raises(ModelError, match="no body"):
        Limb.from_character(character, "left_paw")
    # A universal joint hanging straight from a ball joint is not a two-bone limb.
    bodies = tuple(
        replace(b, joint=replace(b.joint, type="universal",
                                 axes=((0, 1, 0), (1, 0, 0)), limits=()))
        if b.name == "head" else b
        for b in character.bodies
    )
    odd = replace(character, bodies=bodies)
    with pytest.raises(ModelError, match="'torso' .* has a ball joint"):
        Limb.from_character(odd, "head")
    assert "head" not in find_limbs(odd)


def test_knee_points_forward_and_elbow_backward(rig: Rig) -> None:
    for name in LIMBS:
        limb = rig.limbs[name]
        hip = limb.root_anchor_in_base
        target = hip + np.array([0.0, 0.0, -0.8 * limb.max_reach])
        solution = solve(limb, target)
        rig.apply(limb, solution)
        middle = rig.to_base(limb, rig.data.xpos[rig.body_id(limb.middle)])
        forward_of_hip = middle[0] - hip[0]
        if name.endswith("foot"):
            assert forward_of_hip > 0.05
        else:
            assert forward_of_hip < -0.05
        # A straight-down target keeps the limb in its sagittal plane.
        assert middle[1] == pytest.approx(hip[1], abs=1e-9)
        assert solution.middle_angle > 0.0


# --- reachable targets ----------------------------------------------------------------------


@pytest.mark.parametrize("name", LIMBS)
def test_reachable_targets_match_mujoco(rig: Rig, name: str) -> None:
    rng = np.random.default_rng(LIMBS.index(name) + 1)
    limb = rig.limbs[name]
    (a_low, a_high), (b_low, b_high) = limb.end_limits
    for _ in range(SAMPLES):
        rig.randomise_torso(rng)
        hip = rig.to_base(limb, rig.hip(limb))
        distance = rng.uniform(limb.min_reach, limb.max_reach)
        target = hip + distance * random_direction(rng)

        solution = solve(limb, target)
        rig.apply(limb, solution)
        end_pos, end_quat = rig.end_pose(limb)
        assert np.linalg.norm(end_pos - rig.to_world(limb, target)) < POSITION_TOL
        assert solution.reached and solution.error_m < POSITION_TOL
        assert solution.end_angles == (0.0, 0.0)
        low, high = limb.middle_limits
        assert low - 1e-12 <= solution.middle_angle <= high + 1e-12

        # An orientation the universal joint can reach from this middle-body pose.
        alpha, beta = rng.uniform(a_low, a_high), rng.uniform(b_low, b_high)
        middle = rig.data.xquat[rig.body_id(limb.middle)]
        rest = mj_mul(middle, limb.end_rest_quat)
        wanted_world = mj_mul(mj_mul(rest, mj_axis_angle(limb.end_axes[0], alpha)),
                              mj_axis_angle(limb.end_axes[1], beta))
        wanted = rig.quat_to_base(limb, wanted_world)
        if rng.uniform() < 0.5:
            wanted = -wanted  # the same orientation
        solution = solve(limb, target, wanted)
        rig.apply(limb, solution)
        end_pos, end_quat = rig.end_pose(limb)
        assert np.linalg.norm(end_pos - rig.to_world(limb, target)) < POSITION_TOL
        assert angle_between(end_quat, wanted_world) < ANGLE_TOL
        assert solution.orientation_error_rad < ANGLE_TOL
        np.testing.assert_allclose(solution.end_angles, (alpha, beta), atol=1e-9)


@pytest.mark.parametrize("which", ["default", "odd"])
@pytest.mark.parametrize("name", LIMBS)
def test_sampled_poses_are_recovered(rig: Rig, odd_rig: Rig, which: str, name: str) -> None:
    """Random joint values -> MuJoCo pose -> solve -> the same pose, also with offset anchors.

    The pole is the limb axis crossed with MuJoCo's hinge axis, which is where the hinge points
    when it bends to the positive side of straight, so the solution is unique.
    """
    r = rig if which == "default" else odd_rig
    rng = np.random.default_rng(100 + LIMBS.index(name))
    limb = r.limbs[name]
    low, high = limb.middle_limits
    (a_low, a_high), (b_low, b_high) = limb.end_limits
    for _ in range(SAMPLES):
        r.randomise_torso(rng)
        root_quat = random_quat(rng)
        middle = rng.uniform(max(low, limb.straight_angle), high)
        end = (rng.uniform(a_low, a_high), rng.uniform(b_low, b_high))
        r.set_joints(limb, root_quat, middle, end)
        end_pos, end_quat = r.end_pose(limb)
        limb_axis = r.data.xanchor[r.joint_id(limb.end, 0)] - r.hip(limb)
        pole_world = np.cross(limb_axis, r.data.xaxis[r.joint_id(limb.middle)])
        target = r.to_base(limb, end_pos)
        wanted = r.quat_to_base(limb, end_quat)
        pole = mj_rotate(mj_conj(r.base_pose(limb)[1]), pole_world)

        r.set_joints(limb, np.array([1.0, 0.0, 0.0, 0.0]), 0.0, (0.0, 0.0))
        solution = solve(limb, target, wanted, pole)
        r.apply(limb, solution)
        got_pos, got_quat = r.end_pose(limb)
        assert np.linalg.norm(got_pos - end_pos) < POSITION_TOL
        assert angle_between(got_quat, end_quat) < ANGLE_TOL
        assert solution.reached
        assert solution.middle_angle == pytest.approx(middle, abs=1e-7)
        np.testing.assert_allclose(solution.end_angles, end, atol=1e-7)
        assert angle_between(solution.root_quat, root_quat) < 1e-7


@pytest.mark.parametrize("name", LIMBS)
def test_odd_limb_position_only(odd_rig: Rig, name: str) -> None:
    """With offset anchors the end origin still lands on target without an orientation."""
    rng = np.random.default_rng(200 + LIMBS.index(name))
    limb = odd_rig.limbs[name]
    for _ in range(SAMPLES):
        odd_rig.randomise_torso(rng)
        hip = odd_rig.to_base(limb, odd_rig.hip(limb))
        # Stay a little inside the shell: the end anchor's offset moves the reach slightly.
        distance = rng.uniform(limb.min_reach + 0.05, limb.max_reach - 0.05)
        target = hip + distance * random_direction(rng)
        solution = solve(limb, target)
        odd_rig.apply(limb, solution)
        end_pos, _ = odd_rig.end_pose(limb)
        assert np.linalg.norm(end_pos - odd_rig.to_world(limb, target)) < POSITION_TOL
        assert solution.reached


@pytest.mark.parametrize("name", LIMBS)
def test_odd_limb_any_orientation_keeps_the_position(odd_rig: Rig, name: str) -> None:
    """Offset end anchors: a clamped orientation must not pull the end origin off target."""
    rng = np.random.default_rng(250 + LIMBS.index(name))
    limb = odd_rig.limbs[name]
    for _ in range(SAMPLES):
        odd_rig.randomise_torso(rng)
        hip = odd_rig.to_base(limb, odd_rig.hip(limb))
        distance = rng.uniform(limb.min_reach + 0.05, limb.max_reach - 0.05)
        target = hip + distance * random_direction(rng)
        solution = solve(limb, target, random_quat(rng))
        odd_rig.apply(limb, solution)
        end_pos, end_quat = odd_rig.end_pose(limb)
        assert np.linalg.norm(end_pos - odd_rig.to_world(limb, target)) < POSITION_TOL
        assert solution.reached


def test_forward_matches_mujoco(odd_rig: Rig) -> None:
    rng = np.random.default_rng(7)
    for name in LIMBS:
        limb = odd_rig.limbs[name]
        for _ in range(50):
            odd_rig.randomise_torso(rng)
            q, middle, end = random_quat(rng), rng.uniform(-3, 3), tuple(rng.uniform(-3, 3, 2))
            odd_rig.set_joints(limb, q, middle, end)
            pose = forward(limb, q, middle, end)
            end_pos, end_quat = odd_rig.end_pose(limb)
            assert np.linalg.norm(odd_rig.to_world(limb, pose.position) - end_pos) < 1e-12
            assert angle_between(odd_rig.quat_to_world(limb, pose.quat), end_quat) < 1e-9


def test_unreachable_orientation_is_clamped_best_fit(rig: Rig) -> None:
    limb = rig.limbs["left_foot"]
    hip = limb.root_anchor_in_base
    target = hip + np.array([0.1, 0.0, -0.7])
    base = solve(limb, target)
    rig.apply(limb, base)
    middle = rig.quat_to_base(limb, rig.data.xquat[rig.body_id(limb.middle)])
    # Pitch far beyond the ankle's 0.8 rad: the first angle stops at its limit.
    wanted = mj_mul(mj_mul(middle, limb.end_rest_quat), mj_axis_angle((0, 1, 0), 1.4))
    solution = solve(limb, target, wanted)
    assert solution.end_angles[0] == pytest.approx(0.8)
    assert solution.end_angles[1] == pytest.approx(0.0, abs=1e-12)
    assert solution.orientation_error_rad == pytest.approx(0.6)
    assert solution.reached
    # A yaw the universal joint has no axis for: nothing better than zero.
    wanted = mj_mul(mj_mul(middle, limb.end_rest_quat), mj_axis_angle((0, 0, 1), 0.5))
    solution = solve(limb, target, wanted)
    np.testing.assert_allclose(solution.end_angles, (0.0, 0.0), atol=1e-9)
    assert solution.orientation_error_rad == pytest.approx(0.5)


# --- unreachable and degenerate targets -----------------------------------------------------


def assert_finite(solution: LimbSolution) -> None:
    assert np.all(np.isfinite(solution.root_quat))
    assert np.linalg.norm(solution.root_quat) == pytest.approx(1.0)
    assert math.isfinite(solution.middle_angle)
    assert all(math.isfinite(a) for a in solution.end_angles)
    assert math.isfinite(solution.error_m)
    assert math.isfinite(solution.orientation_error_rad)


@pytest.mark.parametrize("name", LIMBS)
@pytest.mark.parametrize("case", ["far", "very_far", "close", "at_root"])
def test_unreachable_targets_clamp_along_the_line(rig: Rig, name: str, case: str) -> None:
    rng = np.random.default_rng(300 + LIMBS.index(name))
    limb = rig.limbs[name]
    for _ in range(50):
        rig.randomise_torso(rng)
        hip_world = rig.hip(limb)
        hip = rig.to_base(limb, hip_world)
        direction = random_direction(rng)
        distance = {
            "far": rng.uniform(1.01, 5.0) * limb.max_reach,
            "very_far": 1e9,
            "close": rng.uniform(0.0, 0.95) * limb.min_reach,
            "at_root": 0.0,
        }[case]
        target = hip + distance * direction
        solution = solve(limb, target, random_quat(rng))
        assert_finite(solution)
        assert not solution.reached
        rig.apply(limb, solution)
        end_pos, _ = rig.end_pose(limb)
        reach = limb.max_reach if case.endswith("far") else limb.min_reach
        if case == "at_root":
            # No direction to go: the limb keeps its rest direction, folded as far as allowed.
            direction = limb.upper_rest_direction
        line = reach * rig.to_world(limb, direction) - reach * rig.to_world(limb, np.zeros(3))
        assert np.linalg.norm(end_pos - (hip_world + line)) < POSITION_TOL
        assert solution.error_m == pytest.approx(abs(distance - reach), rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("name", LIMBS)
def test_degenerate_poles(rig: Rig, name: str) -> None:
    rng = np.random.default_rng(400 + LIMBS.index(name))
    limb = rig.limbs[name]
    hip = limb.root_anchor_in_base
    for _ in range(20):
        direction = random_direction(rng)
        target = hip + 0.5 * (limb.min_reach + limb.max_reach) * direction
        for pole in (direction, -3.0 * direction, np.zeros(3), 1e-300 * direction):
            solution = solve(limb, target, pole=pole)
            assert_finite(solution)
            assert solution.reached
    # The default pole itself parallel to the target direction.
    solution = solve(limb, hip + 0.5 * limb.max_reach * limb.default_pole)
    assert_finite(solution)
    assert solution.reached


def test_non_finite_inputs_are_control_errors(rig: Rig) -> None:
    limb = rig.limbs["left_foot"]
    with pytest.raises(ControlError, match="not finite"):
        solve(limb, np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ControlError, match="not finite"):
        solve(limb, np.zeros(3), np.array([np.inf, 0.0, 0.0, 0.0]))
    with pytest.raises(ControlError, match="zero quaternion"):
        solve(limb, np.zeros(3), np.zeros(4))
    with pytest.raises(ControlError, match="3 numbers"):
        solve(limb, np.zeros(2))


finite = st.floats(min_value=-1e300, max_value=1e300, allow_nan=False, allow_infinity=False)
vectors = st.one_of(
    st.tuples(finite, finite, finite),
    st.just((0.0, 0.0, 0.0)),
    st.tuples(*[st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, 0.3])] * 3),
)


PROPERTY_LIMBS = {
    **{name: Limb.from_character(default_humanoid(), name) for name in LIMBS},
    **{f"odd_{name}": Limb.from_character(odd_humanoid(), name) for name in LIMBS},
}


@settings(max_examples=400, deadline=None)
@given(
    name=st.sampled_from(sorted(PROPERTY_LIMBS)),
    target=vectors,
    orientation=st.none() | st.tuples(finite, finite, finite, finite),
    pole=st.none() | vectors,
)
def test_any_target_gives_finite_joint_values(name, target, orientation, pole) -> None:
    limb = PROPERTY_LIMBS[name]
    if orientation is not None and not any(orientation):
        orientation = None
    solution = solve(limb, np.array(target), orientation, pole)
    assert_finite(solution)
    low, high = limb.middle_limits
    assert low <= solution.middle_angle <= high
    for angle, (a_low, a_high) in zip(solution.end_angles, limb.end_limits, strict=True):
        assert a_low <= angle <= a_high


# --- heading frame ----------------------------------------------------------------------------


def test_targets_in_the_heading_frame() -> None:
    """A free-rooted character: targets given in its heading frame land where they should."""
    character = default_humanoid()
    model = build_model(character, WorldOptions())
    data = mujoco.MjData(model)
    names = joint_names(character)
    rng = np.random.default_rng(11)
    pelvis = model.body("pelvis").id
    for _ in range(50):
        data.qpos[:] = model.qpos0
        data.qpos[0:3] = rng.uniform(-2.0, 2.0, 3)
        data.qpos[3:7] = random_quat(rng)
        mujoco.mj_kinematics(model, data)
        heading = heading_frame(data.xpos[pelvis], data.xquat[pelvis], ground_height=0.0)
        # Independent heading: yaw of the pelvis x axis.
        xmat = data.xmat[pelvis].reshape(3, 3)
        yaw = math.atan2(xmat[1, 0], xmat[0, 0])
        yaw_quat = mj_axis_angle((0.0, 0.0, 1.0), yaw)
        assert angle_between(heading.quat, yaw_quat) < 1e-12
        np.testing.assert_allclose(heading.position[:2], data.xpos[pelvis][:2])
        assert heading.position[2] == 0.0
        for name in ("left_foot", "right_foot"):
            limb = Limb.from_character(character, name)
            hip_world = data.xanchor[model.joint(names[limb.root][0]).id]
            world = hip_world + rng.uniform(limb.min_reach, limb.max_reach) * random_direction(rng)
            in_heading = mj_rotate(mj_conj(yaw_quat), world - heading.position)
            wanted_heading = random_quat(rng)
            pos, quat = character_to_base(
                in_heading,
                Pose(data.xpos[pelvis].copy(), data.xquat[pelvis].copy()),
                heading,
                wanted_heading,
            )
            solution = solve(limb, pos, quat)
            adr = int(model.joint(names[limb.root][0]).qposadr[0])
            data.qpos[adr:adr + 4] = solution.root_quat
            data.qpos[int(model.joint(names[limb.middle][0]).qposadr[0])] = solution.middle_angle
            for index in range(2):
                adr = int(model.joint(names[limb.end][index]).qposadr[0])
                data.qpos[adr] = solution.end_angles[index]
            mujoco.mj_kinematics(model, data)
            foot = model.body(name).id
            assert np.linalg.norm(data.xpos[foot] - world) < POSITION_TOL
            wanted_world = mj_mul(yaw_quat, wanted_heading)
            got = angle_between(data.xquat[foot], wanted_world)
            assert got == pytest.approx(solution.orientation_error_rad, abs=1e-9)


def test_quat_from_matrix_round_trip() -> None:
    rng = np.random.default_rng(5)
    samples = [random_quat(rng) for _ in range(500)]
    samples += [np.array(q, dtype=float) for q in
                ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1), (0, 1, 1, 0))]
    for q in samples:
        q = q / np.linalg.norm(q)
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, q)
        got = matrix_to_quat(m.reshape(3, 3))
        assert got[0] >= 0.0
        assert angle_between(got, q) < 1e-12
