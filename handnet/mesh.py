"""The depth frame as a triangle mesh (thesis figure 6.2): neighbouring pixels joined into
triangles, so the viewport can show the scene in 3-D and a click can hit the hand.

Coordinates are the camera frame in metres (OpenCV: x right, y down, z forward); the viewport
converts them to its own axes. Triangles spanning a depth jump are left out, so the hand is not
joined to the background behind it.
"""

from __future__ import annotations

import numpy as np

from .camera import DepthFrame
from .preprocess import CaptureVolume

# the cube's 12 edges as pairs of `CaptureVolume.corners()` indices, for drawing it
CUBE_EDGES = ((0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5),
              (2, 6), (3, 7))


def depth_mesh(frame: DepthFrame, step: int = 2, max_jump_m: float = 0.03,
               mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) float32 and triangles (m, 3) int32 of every `step`-th pixel.

    `mask` (frame-sized, bool) keeps only some pixels, e.g. a segmentation's, to show the hand.
    Each grid square gives two triangles, (top-left, bottom-left, top-right) and (top-right,
    bottom-left, bottom-right), when their corners are valid and within `max_jump_m` in depth.
    """
    if step < 1:
        raise ValueError(f"step must be at least 1, got {step}")
    depth = frame.depth[::step, ::step]
    valid = depth > 0
    if mask is not None:
        valid &= np.asarray(mask, bool)[::step, ::step]
    rows, cols = np.nonzero(valid)
    index = np.full(depth.shape, -1, np.int64)
    index[rows, cols] = np.arange(len(rows))
    vertices = frame.intrinsics.back_project(cols * step, rows * step, depth[rows, cols])
    top_left, top_right = index[:-1, :-1], index[:-1, 1:]
    bottom_left, bottom_right = index[1:, :-1], index[1:, 1:]
    z = np.where(valid, depth, np.nan)
    corners_z = (z[:-1, :-1], z[:-1, 1:], z[1:, :-1], z[1:, 1:])
    faces = []
    for a, b, c, (za, zb, zc) in (
            (top_left, bottom_left, top_right, (corners_z[0], corners_z[2], corners_z[1])),
            (top_right, bottom_left, bottom_right, (corners_z[1], corners_z[2], corners_z[3]))):
        with np.errstate(invalid="ignore"):
            spread = np.fmax(np.fmax(za, zb), zc) - np.fmin(np.fmin(za, zb), zc)
            keep = (a >= 0) & (b >= 0) & (c >= 0) & (spread <= max_jump_m)
        faces.append(np.stack([a[keep], b[keep], c[keep]], axis=-1))
    return vertices.astype(np.float32), np.concatenate(faces).astype(np.int32)


def volume_corners(volume: CaptureVolume) -> np.ndarray:
    """The capture cube's 8 corners (camera frame), in the order CUBE_EDGES uses."""
    half = volume.size / 2
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    return (np.asarray(volume.center) + half * signs).astype(np.float32)
