"""The synthetic depth camera: a ray-cast Shadow Hand with exact labels and sensor-like noise."""

from __future__ import annotations

import numpy as np
import pytest
from motionnet.handnet.camera import Intrinsics
from motionnet.handnet.errors import HandModelError
from motionnet.handnet.preprocess import CaptureVolume, preprocess, segment
from motionnet.handnet.shadow_hand import ShadowHand
from motionnet.handnet.synthetic import SensorNoise, SyntheticDepthCamera, SyntheticSource
from motionnet.handnet.synthetic_dataset import SyntheticSettings, synthetic_dataset


@pytest.fixture(scope="module")
def exact_camera(hand):
    return SyntheticDepthCamera(hand, rays=64, noise=SensorNoise.exact())


def test_labels_are_exact_progress_of_the_glove_angles(camera, hand) -> None:
    postures = hand.postures()
    for seed in range(5):
        frame = camera.capture(seed)
        glove = frame.extra["glove"]
        assert frame.label == pytest.approx(postures.progress(glove), abs=1e-12)
        assert 0.0 <= frame.label <= 1.0
    assert camera.capture(3, progress=0.0).label < 0.15
    assert camera.capture(3, progress=1.0).label > 0.85


def test_the_hand_is_where_the_pose_put_it(exact_camera) -> None:
    rng = np.random.default_rng(0)
    for _ in range(4):
        pose = exact_camera.sample_pose(rng)
        frame = exact_camera.render(pose)
        seg = segment(frame, CaptureVolume(frame.volume_center, 0.28))
        centre_depth = (pose.camera_rotation.T @ (exact_camera.hand.hand_center()
                                                   - pose.camera_position))[2]
        assert 0.45 <= centre_depth <= 0.65  # Placement.distance_m
        assert seg.median_depth == pytest.approx(centre_depth, abs=0.03)
        assert 0.12 <= seg.extent()[:2].max() <= 0.28  # a hand, with some wrist


def test_cast_square_and_full_sensor_see_the_same_surface(exact_camera) -> None:
    """The square's intrinsics are right: its points lie on the full frame's surface."""
    small = exact_camera.capture(21)
    full = exact_camera.capture(21, full_frame=True)
    assert full.depth.shape == (480, 640) and full.intrinsics == Intrinsics.sr305()
    assert small.depth.shape == (64, 64)
    volume = CaptureVolume(small.volume_center, 0.28)
    ours = segment(small, volume).points
    theirs = segment(full, volume)
    # each point of the square has a full-frame pixel within a pixel's footprint of it
    u, v = np.rint(full.intrinsics.project(ours)).astype(int).T
    depth_there = full.depth[v, u]
    on_surface = np.abs(depth_there - ours[:, 2]) < 0.004
    assert on_surface.mean() > 0.9  # edges may fall on the other side of a silhouette
    assert len(theirs.points) > 5 * len(ours)


def test_sensor_imperfections(hand, exact_camera) -> None:
    camera = SyntheticDepthCamera(hand, rays=64)  # same view as exact_camera, with noise
    noisy, exact = camera.capture(5), exact_camera.capture(5)
    unit = camera.noise.unit_m
    hits = noisy.depth[noisy.depth > 0]
    assert np.allclose(hits / unit, np.rint(hits / unit), atol=1e-3)  # quantised to 1 mm
    both = (noisy.depth > 0) & (exact.depth > 0)
    error = noisy.depth[both] - exact.depth[both]
    assert 0.001 < error.std() < 0.004  # about 1.3 mm at half a metre, plus quantisation
    holes = (exact.depth > 0) & (noisy.depth == 0)
    assert 0.005 < holes.sum() / (exact.depth > 0).sum() < 0.2  # edges, grazing, dropout


def test_open_and_closed_hands_look_different(exact_camera) -> None:
    volume_size = exact_camera.placement.volume_size_m
    images, areas = [], []
    for progress in (0.0, 1.0):
        frame = exact_camera.capture(8, progress=progress)
        hand = preprocess(frame, CaptureVolume(frame.volume_center, volume_size))
        images.append(hand.image)
        areas.append(hand.segmentation.points.shape[0])
    assert areas[1] < 0.85 * areas[0]  # a fist covers less than an open hand
    assert np.abs(images[0] - images[1]).mean() > 0.1


def test_frames_and_data_sets_are_reproducible(camera, shadow_hand_dir) -> None:
    assert np.array_equal(camera.capture(4).depth, camera.capture(4).depth)
    source = SyntheticSource(camera, seed=3, count=3)
    frames = list(source)
    assert len(frames) == 3 and len({f.label for f in frames}) == 3
    settings = SyntheticSettings(str(shadow_hand_dir), rays=48)
    one = synthetic_dataset(settings, 6, classes=4, seed=9)
    two = synthetic_dataset(settings, 6, classes=4, seed=9, workers=2)
    assert np.array_equal(one.images, two.images) and np.array_equal(one.progress, two.progress)
    assert one.images.shape == (6, 32, 32) and one.meta["source"] == "synthetic"
    assert one.glove.shape == (6, 22) and len(one.meta["glove_joints"]) == 22


def test_classes_are_roughly_balanced(small_dataset) -> None:
    counts = np.bincount(small_dataset.labels(), minlength=5)
    assert counts.min() > 0.5 * len(small_dataset) / 5


def test_model_errors_are_typed(tmp_path, hand) -> None:
    with pytest.raises(HandModelError, match="no Shadow Hand"):
        ShadowHand(tmp_path)
    with pytest.raises(HandModelError, match="22 angles"):
        hand.pose(np.zeros(5), np.zeros(2))
    with pytest.raises(HandModelError, match="no keyframe"):
        hand.postures("open hand", "thumbs up")
