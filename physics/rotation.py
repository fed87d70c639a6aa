"""Every rotation operation of the project, in one place: quaternions, matrices, axis-angle,
rotation vectors and intrinsic Euler angles, in plain numpy and Python floats.

Convention (MuJoCo's): a quaternion is (w, x, y, z), products are Hamilton products, rotations
are active (`quat_rotate(q, v)` turns v, it does not change the frame), a rotation matrix maps
body coordinates to world coordinates (its columns are the body axes in the world), and the
world is z-up. `quat_multiply(a, b)` applies b first, then a, like matrices.

The arithmetic follows MuJoCo's compiled routines operation by operation (`mju_mulQuat`,
`mju_rotVecQuat`, `mju_quat2Mat`, `mju_axisAngle2Quat`, including the order in which MuJoCo
4's build sums), so on this MuJoCo the results are the ones those routines give, bit for bit;
tests/test_rotation.py checks them within 1e-12. The functions the controller calls on every
tick take and return Python floats, which cost a fraction of numpy's per-call overhead.

Not here, on purpose: the compiled step kernel (`step_kernel._sub_quat`) keeps its own inlined
scalar quaternion difference (mju_subQuat), because numba compiles only what the kernel's module
holds; and `robot` and `handnet` may not import physics (DESIGN.md "Layers"), so
`robot.tracking.Pose` reads its yaw and `handnet.synthetic` builds its one axis-angle matrix
themselves. tests/test_one_rotation_module.py keeps everything else here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..node_tree.text import excerpt
from .errors import ControlError

Floats4 = tuple[float, float, float, float]
ArrayLike = np.ndarray | Sequence[float]

IDENTITY: Floats4 = (1.0, 0.0, 0.0, 0.0)
_EPS = 1e-12


# -- quaternion algebra ------------------------------------------------------------------------
def quat_product(a: Sequence[float], b: Sequence[float]) -> Floats4:
    """Hamilton product a * b of two quaternions given as four Python floats each."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (  # summed in pairs, as mju_mulQuat's compiled code sums them
        (aw * bw - ax * bx) - (ay * by + az * bz),
        (aw * bx + ax * bw) + (ay * bz - az * by),
        (aw * by - ax * bz) + (ay * bw + az * bx),
        (aw * bz + ax * by) - (ay * bx - az * bw),
    )


def quat_multiply(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Hamilton product a * b; works on (4,) or broadcast (..., 4) arrays."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim == 1 and b.ndim == 1:
        return np.array(quat_product(a.tolist(), b.tolist()))
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        (
            (aw * bw - ax * bx) - (ay * by + az * bz),
            (aw * bx + ax * bw) + (ay * bz - az * by),
            (aw * by - ax * bz) + (ay * bw + az * bx),
            (aw * bz + ax * by) - (ay * bx - az * bw),
        ),
        axis=-1,
    )


def quat_conjugate(q: ArrayLike) -> np.ndarray:
    """The inverse rotation of unit quaternion(s) q: (w, -x, -y, -z), on (4,) or (..., 4)."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q: ArrayLike) -> np.ndarray:
    """q scaled to unit length, without overflow for huge components; the identity for a
    (nearly) zero or non-finite q, which has no direction. (4,) only: the IK's input check."""
    q = np.asarray(q, dtype=float)
    scale = float(np.max(np.abs(q)))
    norm = scale if scale == 0.0 or not math.isfinite(scale) else (
        scale * float(np.sqrt(np.sum((q / scale) ** 2))))
    return q / norm if norm > _EPS else np.array(IDENTITY)


def quat_angle(a: ArrayLike, b: ArrayLike) -> float:
    """The rotation angle (radians, 0..pi) between two orientations, accurate near zero."""
    d = quat_multiply(quat_conjugate(a), b)
    return 2.0 * math.atan2(float(np.linalg.norm(d[1:])), abs(float(d[0])))


def quat_twist_angle(q: ArrayLike, axis: ArrayLike) -> float | np.ndarray:
    """The angle about unit `axis` of unit quaternion(s) q (the twist of its swing-twist
    decomposition); (4,) gives a float, (n, 4) an (n,) array."""
    q = np.asarray(q, dtype=float)
    axis = np.asarray(axis, dtype=float)
    if q.ndim == 1:
        return 2.0 * math.atan2(float(np.dot(q[1:], axis)), float(q[0]))
    return 2.0 * np.arctan2(q[..., 1:] @ axis, q[..., 0])


# -- axis-angle and rotation vectors -----------------------------------------------------------
def quat_from_axis_floats(x: float, y: float, z: float, norm: float, angle: float) -> Floats4:
    """The rotation by `angle` about (x, y, z) of length `norm`, in Python floats (the
    controller caches each joint axis's length); the identity for a zero axis."""
    if norm < _EPS:
        return IDENTITY
    half = 0.5 * angle
    scale = math.sin(half) / norm
    return (math.cos(half), x * scale, y * scale, z * scale)


def quat_from_axis_angle(axis: ArrayLike, angle: float) -> np.ndarray:
    """The rotation by `angle` about `axis` (any length; zero gives the identity); ControlError
    for a non-finite axis or angle, which math.sin would reject with a bare ValueError."""
    x, y, z = (float(v) for v in axis)
    norm = math.sqrt(x * x + y * y + z * z)
    if not norm < math.inf:  # squares past the float range (or inf, NaN): scaled instead
        norm = math.hypot(x, y, z)
        if not norm < math.inf:
            raise ControlError(f"rotation axis {excerpt((x, y, z))} is not finite")
    if norm >= _EPS and not math.isfinite(0.5 * angle):
        raise ControlError(f"rotation angle {excerpt(angle)} is not finite")
    return np.array(quat_from_axis_floats(x, y, z, norm, angle))


def quat_from_unit_axis(axis: ArrayLike, angle: float) -> np.ndarray:
    """The rotation by `angle` about the unit vector `axis` (mju_axisAngle2Quat: no
    normalisation, for axes already unit, as the IK's limb axes are)."""
    x, y, z = np.asarray(axis, dtype=float).tolist()
    half = float(angle) * 0.5
    s = math.sin(half)
    return np.array((math.cos(half), x * s, y * s, z * s))


def quat_to_rotation_vector(q: ArrayLike) -> np.ndarray:
    """Axis times angle (radians, angle <= pi) of the shortest rotation equal to unit q, on
    (4,) or (..., 4) (the ball joints' targets are rotation vectors)."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0, -q, q)
    sines = np.linalg.norm(q[..., 1:], axis=-1)
    angles = 2.0 * np.arctan2(sines, q[..., 0])
    scale = np.where(sines > _EPS, angles / np.maximum(sines, _EPS), 2.0)
    return q[..., 1:] * scale[..., None]


def axis_angle_matrix(axis: ArrayLike, angle: float) -> np.ndarray:
    """The 3x3 rotation by `angle` about `axis` (any non-zero length), by Rodrigues' formula."""
    axis = np.asarray(axis, dtype=np.float64)
    x, y, z = axis / np.linalg.norm(axis)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def rotation_between(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """The smallest rotation (3x3) taking direction a onto direction b (for opposite
    directions, a half turn about an axis perpendicular to a)."""
    a = np.asarray(a, dtype=np.float64) / np.linalg.norm(a)
    b = np.asarray(b, dtype=np.float64) / np.linalg.norm(b)
    axis = np.cross(a, b)
    sine, cosine = float(np.linalg.norm(axis)), float(a @ b)
    if sine < _EPS:
        if cosine > 0:
            return np.eye(3)
        other = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        return axis_angle_matrix(np.cross(a, other), math.pi)
    return axis_angle_matrix(axis, math.atan2(sine, cosine))


# -- rotating vectors, matrices ----------------------------------------------------------------
def quat_rotate(q: ArrayLike, v: ArrayLike) -> np.ndarray:
    """Vector v (3,) turned by unit quaternion q (4,), as mju_rotVecQuat computes it."""
    qw, qx, qy, qz = np.asarray(q, dtype=float).tolist()
    vx, vy, vz = np.asarray(v, dtype=float).tolist()
    if qw == 1.0 and qx == 0.0 and qy == 0.0 and qz == 0.0:
        return np.array((vx, vy, vz))
    tx = qw * vx + qy * vz - qz * vy  # q_w v + q_xyz x v
    ty = qw * vy + qz * vx - qx * vz
    tz = qw * vz + qx * vy - qy * vx
    return np.array((vx + 2 * (qy * tz - qz * ty),
                     vy + 2 * (qz * tx - qx * tz),
                     vz + 2 * (qx * ty - qy * tx)))


def quat_x_axis(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """The body's x axis in the world (the matrix's first column) for the unit quaternion
    (w, x, y, z) given as Python floats: the heading's forward direction, on every tick."""
    return 1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)


def quat_to_matrix(q: ArrayLike, normalize: bool = False) -> np.ndarray:
    """3x3 rotation matrix of unit quaternion(s): (4,) gives (3, 3), (..., 4) gives
    (..., 3, 3), as mju_quat2Mat computes it. A non-unit q scales the matrix by |q|^2 unless
    `normalize` (for Blender's keys and hand-written descriptions, which need not be unit)."""
    q = np.asarray(q, dtype=float)
    if normalize:
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    ww, wx, wy, wz = w * w, w * x, w * y, w * z
    xx, xy, xz = x * x, x * y, x * z
    yy, yz, zz = y * y, y * z, z * z
    rows = (  # the diagonal summed in pairs, as mju_quat2Mat's compiled code sums it
        ((ww - yy) + (xx - zz), 2 * (xy - wz), 2 * (xz + wy)),
        (2 * (xy + wz), (ww + yy) - (xx + zz), 2 * (yz - wx)),
        (2 * (xz - wy), 2 * (yz + wx), (ww - yy) - (xx - zz)),
    )
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def matrix_to_quat(m: ArrayLike) -> np.ndarray:
    """The unit quaternion (w >= 0) of rotation matrix m, by Shepperd's method (w from the
    trace when it is positive, else the component of the largest diagonal term first, so it
    stays accurate at half turns); (3, 3) gives (4,), (..., 3, 3) gives (..., 4)."""
    m = np.asarray(m, dtype=float)
    if m.ndim == 2:
        return _matrix_to_quat_one(m)
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    s = [2.0 * np.sqrt(np.maximum(d, _EPS)) for d in (
        1.0 + trace, 1.0 + m00 - m11 - m22, 1.0 + m11 - m00 - m22, 1.0 + m22 - m00 - m11)]
    candidates = (
        (0.25 * s[0], (m21 - m12) / s[0], (m02 - m20) / s[0], (m10 - m01) / s[0]),
        ((m21 - m12) / s[1], 0.25 * s[1], (m01 + m10) / s[1], (m02 + m20) / s[1]),
        ((m02 - m20) / s[2], (m01 + m10) / s[2], 0.25 * s[2], (m12 + m21) / s[2]),
        ((m10 - m01) / s[3], (m02 + m20) / s[3], (m12 + m21) / s[3], 0.25 * s[3]),
    )
    branch = np.where(trace > 0.0, 0, np.where((m00 > m11) & (m00 > m22), 1,
                                               np.where(m11 > m22, 2, 3)))
    q = np.zeros(m.shape[:-2] + (4,))
    for k, candidate in enumerate(candidates):
        q = np.where((branch == k)[..., None], np.stack(candidate, axis=-1), q)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0.0, -q, q)


def matrix_angle(a: np.ndarray, b: np.ndarray) -> float:
    """The rotation angle (radians, 0..pi) between two rotation matrices."""
    cosine = (np.trace(a.T @ b) - 1.0) / 2.0
    return math.acos(min(1.0, max(-1.0, cosine)))


def _matrix_to_quat_one(m: np.ndarray) -> np.ndarray:
    """`matrix_to_quat` of one matrix, in the IK's order of operations (bit for bit)."""
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s,
                      (m[1, 0] - m[0, 1]) / s])
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], _EPS))
        q = np.array([(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s,
                      (m[0, 2] + m[2, 0]) / s])
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(max(1.0 + m[1, 1] - m[0, 0] - m[2, 2], _EPS))
        q = np.array([(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s,
                      (m[1, 2] + m[2, 1]) / s])
    else:
        s = 2.0 * math.sqrt(max(1.0 + m[2, 2] - m[0, 0] - m[1, 1], _EPS))
        q = np.array([(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s,
                      (m[1, 2] + m[2, 1]) / s, 0.25 * s])
    q = quat_normalize(q)
    return -q if q[0] < 0.0 else q


# -- rotations about coordinate axes, intrinsic Euler angles -----------------------------------
def yaw_quat_floats(yaw: float) -> Floats4:
    """The rotation by `yaw` about world z, as a quaternion of Python floats."""
    return (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))


def yaw_quat(yaw: float) -> np.ndarray:
    """The rotation by `yaw` about world z, as a quaternion."""
    return np.array(yaw_quat_floats(yaw))


def yaw_matrix_floats(yaw: float) -> tuple[float, ...]:
    """The rotation by `yaw` about world z, as a row-major 3x3 matrix of nine Python floats
    (the controller writes them into its heading buffer on every tick)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)


def yaw_rotate(quat: ArrayLike, vector: ArrayLike) -> np.ndarray:
    """`vector` turned by the yaw of a heading quaternion (one about world z only): the
    character frame's offsets, without the full quaternion rotation's arithmetic."""
    yaw = 2.0 * math.atan2(quat[3], quat[0])
    c, s = math.cos(yaw), math.sin(yaw)
    x, y, z = (float(v) for v in vector)
    return np.array([c * x - s * y, s * x + c * y, z])


def yaw_matrix(yaw: float) -> np.ndarray:
    """The rotation by `yaw` about world z, as a matrix (`rotation_about(2, yaw)`, faster)."""
    return np.array(yaw_matrix_floats(yaw)).reshape(3, 3)  # flat: faster


def rotation_about(axis: int, angle: float) -> np.ndarray:
    """The 3x3 rotation by `angle` about coordinate axis 0 (x), 1 (y) or 2 (z)."""
    c, s = math.cos(angle), math.sin(angle)
    matrix = np.eye(3)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    matrix[i, i] = matrix[j, j] = c
    matrix[i, j], matrix[j, i] = -s, s
    return matrix


def intrinsic_angles(rotation: np.ndarray, order: Sequence[int]) -> tuple[float, float, float]:
    """(a, b, c) with rotation = R_i(a) R_j(b) R_k(c) for the axis permutation (i, j, k)
    (intrinsic Euler angles, as a robot's chain of single-axis servos composes them)."""
    i, j, k = order
    sign = 1.0 if (j - i) % 3 == 1 else -1.0  # even permutations: xyz, yzx, zxy
    b = math.asin(max(-1.0, min(1.0, sign * rotation[i, k])))
    a = math.atan2(-sign * rotation[j, k], rotation[k, k])
    c = math.atan2(-sign * rotation[i, j], rotation[i, i])
    return a, b, c
