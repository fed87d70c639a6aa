"""Labels from two extreme postures, binned one-hot or smoothed; data set files; the thesis's
image format with the label as a top row of red pixels (figure 6.4)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from motionnet.handnet.dataset import Dataset, read_thesis_images, write_thesis_images
from motionnet.handnet.errors import DatasetFormatError
from motionnet.handnet.labels import (
    ExtremePostures,
    class_centers,
    decode_progress,
    gaussian_targets,
    one_hot,
    progress_to_class,
)


def test_progress_is_the_projection_between_the_extremes() -> None:
    postures = ExtremePostures(("a", "b"), np.array([0.0, 0.0]), np.array([1.0, 2.0]))
    assert postures.progress(np.array([0.0, 0.0])) == 0.0
    assert postures.progress({"a": 1.0, "b": 2.0}) == 1.0
    assert postures.progress(np.array([0.5, 1.0])) == pytest.approx(0.5)
    assert postures.progress(np.array([3.0, 6.0])) == 1.0  # beyond the end: clipped
    assert postures.progress(np.array([0.5 + 0.2, 1.0 - 0.1])) == pytest.approx(0.5)  # off-line
    assert np.allclose(postures.progress(postures.interpolate(np.array([0.2, 0.7]))),
                       [0.2, 0.7])
    with pytest.raises(ValueError, match="same"):
        ExtremePostures(("a",), np.array([1.0]), np.array([1.0]))


def test_the_shadow_hand_keyframes_are_the_two_extremes(hand) -> None:
    postures = hand.postures("open hand", "close hand")
    assert len(postures.joints) == 22 and "rh_WRJ1" not in postures.joints
    keys = hand.keyframes
    assert postures.progress(keys["open hand"]) == 0.0
    assert postures.progress(keys["close hand"]) == 1.0
    assert 0.5 < postures.progress(keys["rock"]) < 1.0  # a fist is mostly closed


def test_one_hot_bins_as_in_the_thesis() -> None:
    assert one_hot(0.0, 5).tolist() == [1, 0, 0, 0, 0]  # fully open
    assert one_hot(1.0, 5).tolist() == [0, 0, 0, 0, 1]  # fully closed
    assert progress_to_class([0.0, 0.199, 0.2, 0.5, 0.999, 1.0], 5).tolist() == \
        [0, 0, 1, 2, 4, 4]
    assert np.allclose(decode_progress(one_hot(class_centers(7), 7)), class_centers(7))


def test_gaussian_targets_peak_at_the_true_bin_and_spread_evenly() -> None:
    target = gaussian_targets(class_centers(7)[3], 7, sigma_bins=1.0)
    assert target.argmax() == 3 and target[3] == pytest.approx(1.0)
    assert target[2] == pytest.approx(target[4]) == pytest.approx(np.exp(-0.5))
    assert decode_progress(target) == pytest.approx(class_centers(7)[3])


def example_dataset(count: int = 6, size: int = 12, classes: int = 5) -> Dataset:
    rng = np.random.default_rng(4)
    images = rng.random((count, size, size)).astype(np.float32)
    images[:, :2] = 0
    return Dataset(images, np.linspace(0, 1, count), classes, {"source": "test"})


def test_npz_round_trip(tmp_path) -> None:
    data = example_dataset()
    data.glove = np.arange(12.0).reshape(6, 2)
    loaded = Dataset.load(data.save(tmp_path / "set.npz"))
    assert np.array_equal(loaded.glove, data.glove)
    assert np.array_equal(loaded.images, data.images)
    assert np.array_equal(loaded.progress, data.progress)
    assert loaded.classes == 5 and loaded.meta == {"source": "test"}
    train, test = loaded.split(2, seed=1)
    assert len(train) == 4 and len(test) == 2
    assert sorted(np.concatenate([train.progress, test.progress])) == sorted(data.progress)


def test_bad_data_set_files_are_typed_errors(tmp_path) -> None:
    data = example_dataset()
    header = {"format": "motionnet.handnet.dataset", "version": 1, "count": 7,
              "image_size": 12, "classes": 5}
    with (tmp_path / "short.npz").open("wb") as handle:
        np.savez(handle, images=data.images, progress=data.progress,
                 header=np.array(json.dumps(header)))
    with pytest.raises(DatasetFormatError, match="header says"):
        Dataset.load(tmp_path / "short.npz")
    with (tmp_path / "other.npz").open("wb") as handle:
        np.savez(handle, images=data.images)
    with pytest.raises(DatasetFormatError, match="missing"):
        Dataset.load(tmp_path / "other.npz")
    with pytest.raises(DatasetFormatError):
        Dataset(np.zeros((3, 4, 5)), np.zeros(3), 2)


def test_thesis_format_has_the_label_as_a_top_row_of_red_pixels(tmp_path) -> None:
    data = example_dataset(classes=5)
    paths = write_thesis_images(data, tmp_path)
    picture = cv2.imread(str(paths[-1]), cv2.IMREAD_COLOR)
    assert picture.shape == (13, 12, 3)  # the label row above the 12 x 12 image
    assert picture[0, :5].tolist() == [[0, 0, 0]] * 4 + [[0, 0, 255]]  # progress 1: class 4
    assert (picture[0, 5:] == 0).all()
    assert np.array_equal(picture[1:, :, 0], picture[1:, :, 2])  # the image is grey
    back = read_thesis_images(tmp_path, 5)
    assert np.array_equal(back.labels(), data.labels())
    assert np.abs(back.images - data.images).max() <= 0.5 / 255 + 1e-6


def test_thesis_format_errors(tmp_path) -> None:
    cv2.imwrite(str(tmp_path / "0.png"), np.zeros((12, 12, 3), np.uint8))
    with pytest.raises(DatasetFormatError, match="N\\+1 high"):
        read_thesis_images(tmp_path, 5)
    cv2.imwrite(str(tmp_path / "0.png"), np.zeros((13, 12, 3), np.uint8))
    with pytest.raises(DatasetFormatError, match="no red"):
        read_thesis_images(tmp_path, 5)
    with pytest.raises(DatasetFormatError, match="do not fit"):
        write_thesis_images(example_dataset(size=4, classes=7), tmp_path / "x")
