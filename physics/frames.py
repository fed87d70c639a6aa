"""The heading-based character frame, built on `physics.rotation`.

The character frame is the root's orientation with its tilt removed: a rotation about world z
whose x axis is the root's forward direction projected on the ground plane.
"""

from __future__ import annotations

import math

import numpy as np

from .character import Character
from .rotation import quat_to_matrix, quat_x_axis, yaw_matrix, yaw_quat


def heading_angle(q: np.ndarray) -> float:
    """Yaw of the body's forward (x) axis projected on the ground plane."""
    # Python floats: the same IEEE operations as on numpy scalars, at a fraction of the cost
    return heading_yaw(*np.asarray(q, dtype=float).tolist())


def heading_yaw(w: float, x: float, y: float, z: float) -> float:
    """`heading_angle` of the quaternion (w, x, y, z) given as Python floats."""
    forward_x, forward_y, _ = quat_x_axis(w, x, y, z)
    return math.atan2(forward_y, forward_x)


def heading_quat(q: np.ndarray) -> np.ndarray:
    """The character frame of a root with world orientation q (a rotation about z)."""
    return yaw_quat(heading_angle(q))


def heading_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of the character frame (columns: forward, left, up in world)."""
    return yaw_matrix(heading_angle(q))


def rest_frames(character: Character) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Body name -> (world position, world rotation) at the model pose (MuJoCo's qpos0): the
    armature's rest pose, and what motion capture is retargeted against."""
    frames: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for body in character.bodies:
        local_p = np.asarray(body.pos, dtype=np.float64)
        local_r = quat_to_matrix(body.quat, normalize=True)
        if body.parent is None:
            frames[body.name] = (local_p, local_r)
        else:
            parent_p, parent_r = frames[body.parent]
            frames[body.name] = (parent_p + parent_r @ local_p, parent_r @ local_r)
    return frames
