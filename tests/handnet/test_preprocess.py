"""Preprocessing on scenes whose answer is known: a box in front of a wall, seen by a pinhole."""

from __future__ import annotations

import numpy as np
import pytest
from motionnet.handnet.camera import DepthFrame, Intrinsics
from motionnet.handnet.errors import SegmentationError
from motionnet.handnet.preprocess import (
    CaptureVolume,
    PreprocessConfig,
    bilateral,
    fill_pinholes,
    fit_to_square,
    pick_point,
    preprocess,
    project_to_image,
    segment,
    volume_at_click,
)

CAMERA = Intrinsics(500.0, 500.0, 159.5, 119.5, 320, 240)


def box_scene(width_m=0.08, height_m=0.16, depth=0.5, wall=0.9, speck=True) -> DepthFrame:
    """A fronto-parallel box centred on the optical axis in front of a wall."""
    v, u = np.mgrid[0:240, 0:320]
    x = (u - CAMERA.cx) * depth / CAMERA.fx
    y = (v - CAMERA.cy) * depth / CAMERA.fy
    inside = (np.abs(x) <= width_m / 2) & (np.abs(y) <= height_m / 2)
    image = np.where(inside, depth, wall).astype(np.float32)
    if speck:
        image[10, 300] = depth  # a flying pixel inside the volume's depth range ...
    return DepthFrame(image, CAMERA, name="box")


def test_segmentation_keeps_the_box_and_drops_wall_and_specks() -> None:
    frame = box_scene()
    seg = segment(frame, CaptureVolume((0.0, 0.0, 0.5), 0.3))
    expected = np.isclose(frame.depth, 0.5)
    expected[10, 300] = False  # ... outside the cube sideways, and tiny
    assert np.array_equal(seg.mask, expected)
    assert seg.extent()[0] == pytest.approx(0.08, abs=0.002)
    assert seg.extent()[1] == pytest.approx(0.16, abs=0.002)
    assert seg.median_depth == pytest.approx(0.5)


def test_depth_thresholds_of_the_cube() -> None:
    frame = box_scene()
    beside = segment(frame, CaptureVolume((0.15, 0.0, 0.9), 0.1))  # the wall, beside the box
    assert beside.median_depth == pytest.approx(0.9) and not beside.mask[120, 160]
    with pytest.raises(SegmentationError):
        segment(frame, CaptureVolume((0.0, 0.0, 0.9), 0.1))  # the box hides the wall here
    with pytest.raises(SegmentationError, match="no hand"):
        segment(frame, CaptureVolume((0.0, 0.0, 0.7), 0.2))  # between box and wall
    with pytest.raises(SegmentationError, match="outside"):
        segment(frame, CaptureVolume((0.0, 0.0, -1.0), 0.2))


def test_projection_is_metric_and_keeps_the_aspect() -> None:
    frame = box_scene(speck=False)
    seg = segment(frame, CaptureVolume((0.0, 0.0, 0.5), 0.3))
    crop = project_to_image(seg, CAMERA)
    cell = 0.5 / CAMERA.fx
    assert crop.shape[0] * cell == pytest.approx(0.16, abs=2 * cell)
    assert crop.shape[1] * cell == pytest.approx(0.08, abs=2 * cell)
    assert np.allclose(crop[crop > 0], 0.5)  # flat box: all at the median depth


def test_values_rise_towards_the_camera() -> None:
    frame = box_scene(speck=False)
    frame.depth[115:125, 155:165] = 0.47  # a bump 3 cm nearer
    hand = preprocess(frame, CaptureVolume((0.0, 0.0, 0.5), 0.3),
                      PreprocessConfig(depth_span=0.15))
    assert hand.crop.max() == pytest.approx(0.5 + 0.03 / 0.15, abs=0.02)


def test_fit_to_square_preserves_aspect() -> None:
    out = fit_to_square(np.ones((40, 20), np.float32), 32)
    rows, cols = np.nonzero(out)
    assert (np.ptp(rows) + 1, np.ptp(cols) + 1) == (32, 16)
    assert cols.min() == 8  # centred


def test_bilateral_filter_smooths_but_keeps_edges() -> None:
    rng = np.random.default_rng(0)
    crop = np.zeros((96, 96), np.float32)
    crop[:, 48:] = 0.6
    noisy = np.where(crop > 0, crop + rng.normal(0, 0.02, crop.shape), 0).astype(np.float32)
    smooth = bilateral(noisy, 32, PreprocessConfig())
    assert smooth[:, 52:].std() < 0.6 * noisy[:, 52:].std()
    assert np.abs(smooth[:, :47]).max() < 0.01  # background stays background
    assert smooth[:, 49:].min() > 0.5


def test_pinholes_fill_but_finger_gaps_stay() -> None:
    image = np.ones((7, 7), np.float32)
    image[3, 3] = 0.0  # a pinhole
    image[:, 5] = 0.0  # a one-pixel gap between fingers
    filled = fill_pinholes(image)
    assert filled[3, 3] == pytest.approx(1.0) and not filled[:, 5].any()


def test_pick_point_uses_the_neighbourhood_of_the_click() -> None:
    frame = box_scene(speck=False)
    frame.depth[119:122, 158:162] = 0.0  # the click lands on a hole
    point = pick_point(frame, 160, 120)
    assert point[2] == pytest.approx(0.5) and abs(point[0]) < 0.002
    assert volume_at_click(frame, 160, 120, 0.2).size == 0.2
    frame.depth[:, :] = 0.0
    with pytest.raises(SegmentationError, match="no depth"):
        pick_point(frame, 160, 120)
    with pytest.raises(SegmentationError, match="outside"):
        pick_point(frame, 400, 120)


def test_output_size_is_configurable() -> None:
    hand = preprocess(box_scene(), CaptureVolume((0.0, 0.0, 0.5), 0.3),
                      PreprocessConfig(image_size=24))
    assert hand.image.shape == (24, 24)
    with pytest.raises(ValueError):
        CaptureVolume((0, 0, 0.5), 0.0)


def test_depth_mesh_joins_neighbours_but_not_across_silhouettes() -> None:
    from motionnet.handnet.mesh import CUBE_EDGES, depth_mesh, volume_corners

    frame = box_scene(speck=False)
    vertices, faces = depth_mesh(frame, step=4)
    assert vertices.shape == (60 * 80, 3) and faces.max() < len(vertices)
    for face in faces[:: max(1, len(faces) // 200)]:
        z = vertices[face, 2]
        assert z.max() - z.min() <= 0.03  # no triangle from the box to the wall
    grid_squares = 59 * 79
    assert 1.9 * grid_squares < len(faces) < 2 * grid_squares  # only the silhouette is cut
    seg = segment(frame, CaptureVolume((0.0, 0.0, 0.5), 0.3))
    hand_vertices, hand_faces = depth_mesh(frame, 2, mask=seg.mask)
    assert np.allclose(hand_vertices[:, 2], 0.5) and len(hand_faces) > 0
    corners = volume_corners(CaptureVolume((0.0, 0.0, 0.5), 0.2))
    lengths = [np.linalg.norm(corners[a] - corners[b]) for a, b in CUBE_EDGES]
    assert np.allclose(lengths, 0.2)
