"""The real SR305 frames: units, and segmentation of the hand in every one of the 19 frames.

The capture volume is placed the thesis's way, by one click on the hand in the first frame of
each sequence (the palm centre, read by eye), then follows the hand; the palm centres of all
frames, also read by eye, are the oracle that the segmented region is the hand.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from motionnet.handnet.dataset import (
    Dataset,
    build_dataset,
    read_thesis_images,
    write_thesis_images,
)
from motionnet.handnet.preprocess import follow, locate_hand, preprocess, volume_at_click
from motionnet.handnet.sources import PngFolderSource


def stem_of(frame) -> str:
    return frame.name.rsplit("/", 1)[-1].removesuffix(".png")


def segmented_sequences(sr305_dir, palms):
    for sequence, centres in palms.items():
        source = PngFolderSource.sr305(sr305_dir / sequence)
        volume = None
        for frame in source:
            stem = stem_of(frame)
            if volume is None:
                volume = volume_at_click(frame, *centres[stem], size=0.25)
            hand = preprocess(frame, volume)
            yield sequence, stem, frame, hand
            volume = follow(hand.segmentation)


@pytest.fixture(scope="module")
def results(sr305_dir, palms):
    return list(segmented_sequences(sr305_dir, palms))


def near_mask(mask: np.ndarray, u: int, v: int, radius: int = 7) -> bool:
    grown = cv2.dilate(mask.astype(np.uint8), np.ones((2 * radius + 1,) * 2, np.uint8))
    return bool(grown[v, u])


def test_the_hand_is_found_in_all_19_frames(results, palms) -> None:
    assert len(results) == 19
    for sequence, stem, _, hand in results:
        seg = hand.segmentation
        u, v = palms[sequence][stem]
        assert near_mask(seg.mask, u, v), f"{sequence}/{stem}: palm not in the segmentation"
        extent = seg.extent()
        # a hand (with some wrist) is 0.1-0.25 m long and 0.08-0.25 m wide
        assert 0.08 <= extent[:2].min() and extent[:2].max() <= 0.26, (sequence, stem, extent)
        assert len(seg.points) > 5000
        # nothing far from the palm: the body and the other arm stay out
        x, y, w, h = seg.bbox
        assert abs(x + w / 2 - u) < 120 and abs(y + h / 2 - v) < 120, (sequence, stem)


def test_units_put_the_hand_half_a_metre_away(results) -> None:
    medians = [hand.segmentation.median_depth for *_, hand in results]
    nearest = [float(hand.segmentation.points[:, 2].min()) for *_, hand in results]
    # measured: medians 0.49-0.65 m and nearest points 0.45-0.60 m with the 0.125 mm unit
    # (a 0.1 mm unit would give 0.39-0.53 m, 1 mm ten times as far)
    assert 0.45 <= min(medians) and max(medians) <= 0.70
    assert 0.36 <= min(nearest) and max(nearest) <= 0.65


def test_network_images_keep_the_hand_aspect(results) -> None:
    for *_, hand in results:
        image = hand.image
        assert image.shape == (32, 32) and image.dtype == np.float32
        assert 0.0 <= image.min() and image.max() <= 1.0
        rows, cols = np.nonzero(image > 0)
        height, width = np.ptp(rows) + 1, np.ptp(cols) + 1
        assert max(height, width) >= 31  # scaled to fit ...
        crop_h, crop_w = hand.crop.shape
        assert height / width == pytest.approx(crop_h / crop_w, rel=0.15)  # ... keeping aspect
        assert 0.15 < np.mean(image > 0) < 0.8


def test_nearest_object_finds_the_hand_when_it_is_in_front(sr305_dir, palms) -> None:
    # in sequence 230536 the hand is the nearest object in every frame
    for frame in PngFolderSource.sr305(sr305_dir / "20210326-230536"):
        hand = preprocess(frame, locate_hand(frame, 0.25))
        assert near_mask(hand.segmentation.mask, *palms["20210326-230536"][stem_of(frame)])


def test_a_labelled_recording_becomes_a_data_set(sr305_dir, palms, tmp_path) -> None:
    sequence = "20210326-231615"
    names = sorted((sr305_dir / sequence).glob("*.png"))
    labels = {path.name: i / (len(names) - 1) for i, path in enumerate(names)}
    source = PngFolderSource.sr305(sr305_dir / sequence, labels=labels)
    first = PngFolderSource.sr305(sr305_dir / sequence).read()
    skipped = []
    data = build_dataset(source, 7, volume=volume_at_click(first, *palms[sequence]["0"]),
                         on_skip=lambda frame, error: skipped.append(frame.name))
    assert len(data) == 11 and skipped == [] and data.images.shape == (11, 32, 32)
    assert sorted(data.progress) == sorted(labels.values())
    write_thesis_images(data, tmp_path / "thesis")
    back = read_thesis_images(tmp_path / "thesis", 7)
    assert np.array_equal(back.labels(), data.labels())
    assert isinstance(Dataset.load(data.save(tmp_path / "real.npz")), Dataset)
