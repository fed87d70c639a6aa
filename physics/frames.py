"""Quaternions (w, x, y, z) and the heading-based character frame, in plain numpy.

The character frame is the root's orientation with its tilt removed: a rotation about world z
whose x axis is the root's forward direction projected on the ground plane.
"""

from __future__ import annotations

import math

import numpy as np

from node_tree.text import excerpt

from .errors import ControlError


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b; works on (4,) or (n, 4) arrays."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim == 1 and b.ndim == 1:
        return np.array(quat_product(a.tolist(), b.tolist()))
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        axis=-1,
    )


def quat_product(a, b) -> tuple[float, float, float, float]:
    """Hamilton product a * b of two quaternions given as four Python floats each."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_from_axis_angle(axis, angle: float) -> np.ndarray:
    """The rotation by `angle` about `axis` (any length); ControlError for a non-finite axis
    or angle, which math.sin would reject with a bare ValueError."""
    x, y, z = (float(v) for v in axis)
    norm = math.sqrt(x * x + y * y + z * z)
    if not norm < math.inf:  # squares past the float range (or inf, NaN): scaled instead
        norm = math.hypot(x, y, z)
        if not norm < math.inf:
            raise ControlError(f"rotation axis {excerpt((x, y, z))} is not finite")
    if norm < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    half = 0.5 * angle
    if not math.isfinite(half):
        raise ControlError(f"rotation angle {excerpt(angle)} is not finite")
    scale = math.sin(half) / norm
    return np.array((math.cos(half), x * scale, y * scale, z * scale))


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vector v by unit quaternion q."""
    q = np.asarray(q, dtype=float)
    u = q[1:]
    v = np.asarray(v, dtype=float)
    t = 2.0 * np.cross(u, v)
    return v + q[0] * t + np.cross(u, t)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=float)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_to_rotation_vector(q: np.ndarray) -> np.ndarray:
    """Axis times angle (radians) of the shortest rotation equal to q."""
    q = np.asarray(q, dtype=float)
    if q[0] < 0:
        q = -q
    s = np.linalg.norm(q[1:])
    if s < 1e-12:
        return 2.0 * q[1:]
    return 2.0 * math.atan2(s, q[0]) * q[1:] / s


def heading_angle(q: np.ndarray) -> float:
    """Yaw of the body's forward (x) axis projected on the ground plane."""
    # Python floats: the same IEEE operations as on numpy scalars, at a fraction of the cost
    return heading_yaw(*np.asarray(q, dtype=float).tolist())


def heading_yaw(w: float, x: float, y: float, z: float) -> float:
    """`heading_angle` of the quaternion (w, x, y, z) given as Python floats."""
    forward_x = 1 - 2 * (y * y + z * z)
    forward_y = 2 * (x * y + w * z)
    return math.atan2(forward_y, forward_x)


def heading_quat(q: np.ndarray) -> np.ndarray:
    """The character frame of a root with world orientation q (a rotation about z)."""
    return yaw_quat(heading_angle(q))


def heading_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of the character frame (columns: forward, left, up in world)."""
    return yaw_matrix(heading_angle(q))


def yaw_quat(yaw: float) -> np.ndarray:
    """The rotation by `yaw` about world z, as a quaternion."""
    return np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])


def yaw_matrix(yaw: float) -> np.ndarray:
    """The rotation by `yaw` about world z, as a matrix."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array((c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)).reshape(3, 3)  # flat: faster
