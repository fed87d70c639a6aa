"""physics.rotation against MuJoCo's own quaternion routines, on seeded random inputs: the same
numbers (within 1e-12), round trips, and the edge cases (identity, half turns, non-unit input)."""

from __future__ import annotations

import itertools
import math

import mujoco
import numpy as np
import pytest
from motionnet.physics import rotation
from motionnet.physics.errors import ControlError
from motionnet.physics.frames import heading_angle, heading_matrix, heading_quat
from motionnet.physics.rotation import (
    axis_angle_matrix,
    intrinsic_angles,
    matrix_angle,
    matrix_to_quat,
    quat_angle,
    quat_conjugate,
    quat_from_axis_angle,
    quat_from_unit_axis,
    quat_multiply,
    quat_normalize,
    quat_product,
    quat_rotate,
    quat_to_matrix,
    quat_to_rotation_vector,
    quat_twist_angle,
    quat_x_axis,
    rotation_about,
    rotation_between,
    yaw_matrix,
    yaw_quat,
)

SAMPLES = 2000
TOL = 1e-12


def random_quats(seed: int, count: int = SAMPLES) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(count, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def random_vectors(seed: int, count: int = SAMPLES) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(count, 3))


def mj_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    mujoco.mju_mulQuat(out, a, b)
    return out


def mj_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.empty(3)
    mujoco.mju_rotVecQuat(out, v, q)
    return out


def mj_matrix(q: np.ndarray) -> np.ndarray:
    out = np.empty(9)
    mujoco.mju_quat2Mat(out, q)
    return out.reshape(3, 3)


def mj_quat(m: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    mujoco.mju_mat2Quat(out, np.ascontiguousarray(m).reshape(9))
    return out


def mj_axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    out = np.empty(4)
    mujoco.mju_axisAngle2Quat(out, axis, angle)
    return out


def mj_rotation_vector(q: np.ndarray) -> np.ndarray:
    out = np.empty(3)
    mujoco.mju_quat2Vel(out, q, 1.0)
    return out


def mj_conjugate(q: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    mujoco.mju_negQuat(out, q)
    return out


def same_rotation(a: np.ndarray, b: np.ndarray) -> float:
    """Largest difference between two quaternions up to sign (q and -q are one rotation)."""
    return min(float(np.abs(a - b).max()), float(np.abs(a + b).max()))


# -- quaternion algebra ------------------------------------------------------------------------
def test_product_is_mujocos_on_unit_and_non_unit_quaternions() -> None:
    a, b = random_quats(1), random_quats(2)
    a[::2] *= np.random.default_rng(3).uniform(0.1, 10.0, size=(SAMPLES // 2, 1))
    expected = np.array([mj_mul(x, y) for x, y in zip(a, b, strict=True)])
    one_by_one = np.array([quat_multiply(x, y) for x, y in zip(a, b, strict=True)])
    floats = np.array([quat_product(x.tolist(), y.tolist()) for x, y in zip(a, b, strict=True)])
    assert np.abs(one_by_one - expected).max() < TOL
    assert np.abs(quat_multiply(a, b) - expected).max() < TOL  # batched
    assert np.array_equal(floats, one_by_one)
    assert np.array_equal(quat_multiply(a, b), one_by_one)
    assert np.array_equal(quat_multiply(a[0], b), quat_multiply(np.tile(a[0], (SAMPLES, 1)), b))


def test_product_identity_inverse_and_associativity() -> None:
    a, b, c = random_quats(4), random_quats(5), random_quats(6)
    identity = np.array(rotation.IDENTITY)
    assert np.array_equal(quat_multiply(identity, a), a)
    assert np.array_equal(quat_multiply(a, identity), a)
    inverse = quat_multiply(a, quat_conjugate(a))
    assert np.abs(inverse - identity).max() < TOL
    left = quat_multiply(quat_multiply(a, b), c)
    right = quat_multiply(a, quat_multiply(b, c))
    assert np.abs(left - right).max() < TOL
    # matrices compose in the same order: R(a b) = R(a) R(b)
    assert np.abs(quat_to_matrix(quat_multiply(a, b))
                  - quat_to_matrix(a) @ quat_to_matrix(b)).max() < TOL


def test_conjugate_is_mujocos_negation() -> None:
    q = random_quats(7)
    assert np.array_equal(quat_conjugate(q), np.array([mj_conjugate(x) for x in q]))


def test_normalize_survives_huge_input_and_makes_nearly_zero_the_identity() -> None:
    q = random_quats(8)[0]
    assert np.abs(quat_normalize(q * 1e300) - q).max() < TOL  # the squares would overflow
    assert np.abs(quat_normalize(q * 1e-6) - q).max() < TOL
    for no_direction in (q * 1e-200, np.zeros(4)):
        assert np.array_equal(quat_normalize(no_direction), [1.0, 0.0, 0.0, 0.0])


# -- rotating vectors and matrices --------------------------------------------------------------
def test_rotate_is_mujocos() -> None:
    q, v = random_quats(9), random_vectors(10) * 100.0
    got = np.array([quat_rotate(x, y) for x, y in zip(q, v, strict=True)])
    expected = np.array([mj_rotate(x, y) for x, y in zip(q, v, strict=True)])
    assert np.abs(got - expected).max() < TOL * 100.0
    assert np.abs(got - np.einsum("nij,nj->ni", quat_to_matrix(q), v)).max() < TOL * 100.0
    assert np.array_equal(quat_rotate(rotation.IDENTITY, v[0]), v[0])


def test_matrix_is_mujocos_batched_and_one_by_one() -> None:
    q = random_quats(11)
    expected = np.array([mj_matrix(x) for x in q])
    assert np.abs(quat_to_matrix(q) - expected).max() < TOL
    assert np.abs(np.array([quat_to_matrix(x) for x in q]) - expected).max() < TOL
    assert np.array_equal(quat_to_matrix(rotation.IDENTITY), np.eye(3))
    matrices = quat_to_matrix(q)
    assert np.abs(matrices @ np.swapaxes(matrices, 1, 2) - np.eye(3)).max() < 1e-14
    assert np.abs(np.linalg.det(matrices) - 1.0).max() < 1e-14


def test_non_unit_quaternions_scale_the_matrix_unless_normalised() -> None:
    q = random_quats(12)
    scaled = q * 3.0
    assert np.abs(quat_to_matrix(scaled) - 9.0 * quat_to_matrix(q)).max() < 1e-11
    assert np.abs(quat_to_matrix(scaled, normalize=True) - quat_to_matrix(q)).max() < TOL


def test_x_axis_is_the_matrix_first_column() -> None:
    q = random_quats(13)
    got = np.array([quat_x_axis(*x.tolist()) for x in q])
    assert np.abs(got - quat_to_matrix(q)[:, :, 0]).max() < TOL


def test_matrix_to_quat_is_mujocos_up_to_sign_with_w_not_negative() -> None:
    q = random_quats(14)
    matrices = np.array([mj_matrix(x) for x in q])
    one_by_one = np.array([matrix_to_quat(m) for m in matrices])
    expected = np.array([mj_quat(m) for m in matrices])
    assert max(same_rotation(g, e) for g, e in zip(one_by_one, expected, strict=True)) < TOL
    assert (one_by_one[:, 0] >= 0.0).all()
    assert max(same_rotation(g, x) for g, x in zip(one_by_one, q, strict=True)) < TOL
    batched = matrix_to_quat(matrices)
    assert np.abs(batched - one_by_one).max() < 1e-15
    assert matrix_to_quat(matrices.reshape(40, 50, 3, 3)).shape == (40, 50, 4)


@pytest.mark.parametrize("axis", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0),
                                  (1.0, -2.0, 0.5)])
def test_half_turns_and_the_identity_convert_both_ways(axis: tuple[float, float, float]) -> None:
    unit = np.asarray(axis) / np.linalg.norm(axis)
    for angle in (0.0, math.pi, math.pi - 1e-9, -math.pi + 1e-9):
        q = quat_from_unit_axis(unit, angle)
        m = quat_to_matrix(q)
        assert same_rotation(matrix_to_quat(m), q) < 1e-9 * (angle != 0.0) + TOL
        assert same_rotation(matrix_to_quat(m[None])[0], q) < 1e-9 * (angle != 0.0) + TOL
        assert same_rotation(matrix_to_quat(m), mj_quat(m)) < TOL
    assert np.array_equal(matrix_to_quat(np.eye(3)), [1.0, 0.0, 0.0, 0.0])


# -- axis-angle and rotation vectors -----------------------------------------------------------
def test_axis_angle_is_mujocos_for_unit_and_scaled_axes() -> None:
    axes = random_vectors(15)
    units = axes / np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.random.default_rng(16).uniform(-10.0, 10.0, SAMPLES)
    expected = np.array([mj_axis_angle(u, a) for u, a in zip(units, angles, strict=True)])
    unit = np.array([quat_from_unit_axis(u, a) for u, a in zip(units, angles, strict=True)])
    any_length = np.array([quat_from_axis_angle(x, a) for x, a in zip(axes, angles, strict=True)])
    assert np.abs(unit - expected).max() < TOL
    assert np.abs(any_length - expected).max() < TOL
    assert np.abs(np.array([axis_angle_matrix(x, a) for x, a in zip(axes, angles, strict=True)])
                  - quat_to_matrix(expected)).max() < TOL


def test_axis_angle_of_a_zero_axis_is_the_identity_and_bad_numbers_are_control_errors() -> None:
    assert np.array_equal(quat_from_axis_angle((0.0, 0.0, 0.0), 1.0), [1.0, 0.0, 0.0, 0.0])
    assert np.array_equal(quat_from_axis_angle((0.0, 0.0, 0.0), math.inf), [1.0, 0.0, 0.0, 0.0])
    huge = quat_from_axis_angle((1e300, 1e300, 0.0), 1.0)  # squares overflow: scaled instead
    assert np.abs(huge - quat_from_unit_axis(np.array([1.0, 1.0, 0.0]) / math.sqrt(2), 1.0)
                  ).max() < TOL
    with pytest.raises(ControlError, match="axis"):
        quat_from_axis_angle((math.nan, 0.0, 1.0), 1.0)
    with pytest.raises(ControlError, match="angle"):
        quat_from_axis_angle((0.0, 0.0, 1.0), math.inf)


def test_rotation_vector_is_mujocos_and_round_trips() -> None:
    q = random_quats(17)  # both hemispheres: w < 0 is the same rotation the short way round
    expected = np.array([mj_rotation_vector(x) for x in q])
    batched = quat_to_rotation_vector(q)
    assert np.abs(batched - expected).max() < TOL
    assert np.abs(np.array([quat_to_rotation_vector(x) for x in q]) - batched).max() < TOL
    assert (np.linalg.norm(batched, axis=1) <= math.pi + TOL).all()
    back = np.array([quat_from_axis_angle(v, float(np.linalg.norm(v))) for v in batched])
    assert max(same_rotation(b, x) for b, x in zip(back, q, strict=True)) < TOL
    assert np.array_equal(quat_to_rotation_vector(rotation.IDENTITY), [0.0, 0.0, 0.0])
    half_turn = quat_to_rotation_vector(quat_from_unit_axis(np.array([0.0, 1.0, 0.0]), math.pi))
    assert np.abs(half_turn - [0.0, math.pi, 0.0]).max() < TOL


def test_angle_between_orientations_is_mujocos_difference() -> None:
    a, b = random_quats(18), random_quats(19)
    for x, y in zip(a[:500], b[:500], strict=True):
        difference = np.empty(3)
        mujoco.mju_subQuat(difference, y, x)
        assert abs(quat_angle(x, y) - float(np.linalg.norm(difference))) < TOL
        assert abs(matrix_angle(quat_to_matrix(x), quat_to_matrix(y)) - quat_angle(x, y)) < 1e-7
    assert quat_angle(a[0], -a[0]) == 0.0


def test_twist_angle_reads_back_the_angle_about_the_axis() -> None:
    axes = random_vectors(20)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.random.default_rng(21).uniform(-3.1, 3.1, SAMPLES)
    q = np.array([quat_from_unit_axis(u, a) for u, a in zip(axes, angles, strict=True)])
    one_by_one = np.array([quat_twist_angle(x, u) for x, u in zip(q, axes, strict=True)])
    assert np.abs(one_by_one - angles).max() < TOL
    assert np.abs(quat_twist_angle(q, axes[0]) - [quat_twist_angle(x, axes[0]) for x in q]
                  ).max() < TOL


def test_rotation_between_takes_one_direction_onto_the_other() -> None:
    a, b = random_vectors(22, 500), random_vectors(23, 500) * 5.0
    for x, y in itertools.chain(zip(a, b, strict=True),
                                [(a[0], -a[0]), (a[0], 2.0 * a[0]), ((1.0, 0, 0), (-1.0, 0, 0))]):
        r = rotation_between(x, y)
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        assert np.abs(r @ (x / np.linalg.norm(x)) - y / np.linalg.norm(y)).max() < TOL
        assert np.abs(r @ r.T - np.eye(3)).max() < TOL and np.linalg.det(r) > 0.0
        cosine = float(x @ y) / float(np.linalg.norm(x) * np.linalg.norm(y))
        assert abs(matrix_angle(r, np.eye(3)) - math.acos(min(1.0, max(-1.0, cosine)))) < 1e-7
    assert np.array_equal(rotation_between(a[1], 3.0 * a[1]), np.eye(3))


# -- coordinate axes, yaw, intrinsic angles, heading -------------------------------------------
def test_rotation_about_yaw_and_axis_angle_agree() -> None:
    for angle in np.random.default_rng(24).uniform(-7.0, 7.0, 200):
        for axis in range(3):
            expected = quat_to_matrix(mj_axis_angle(np.eye(3)[axis], float(angle)))
            assert np.abs(rotation_about(axis, float(angle)) - expected).max() < TOL
        assert np.array_equal(yaw_matrix(float(angle)), rotation_about(2, float(angle)))
        assert np.abs(quat_to_matrix(yaw_quat(float(angle))) - yaw_matrix(float(angle))).max() \
            < TOL


@pytest.mark.parametrize("order", list(itertools.permutations(range(3))))
def test_intrinsic_angles_round_trip(order: tuple[int, int, int]) -> None:
    rng = np.random.default_rng(25)
    for _ in range(300):
        angles = (rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5),
                  rng.uniform(-math.pi, math.pi))
        matrix = (rotation_about(order[0], angles[0]) @ rotation_about(order[1], angles[1])
                  @ rotation_about(order[2], angles[2]))
        assert np.abs(np.subtract(intrinsic_angles(matrix, order), angles)).max() < 1e-9


def test_heading_is_the_yaw_of_the_forward_axis() -> None:
    for q in random_quats(26, 300):
        forward = quat_to_matrix(q)[:, 0]
        yaw = math.atan2(forward[1], forward[0])
        assert abs(heading_angle(q) - yaw) < TOL
        assert np.abs(heading_matrix(q) - rotation_about(2, yaw)).max() < TOL
        assert np.abs(heading_quat(q) - mj_axis_angle(np.array([0.0, 0.0, 1.0]), yaw)).max() \
            < TOL
