"""Figures as PNGs: the convergence plot (figure 6.6) and weight images (figures 6.7-6.9)."""

from __future__ import annotations

import cv2
import numpy as np
from motionnet.handnet.mlp import TwoLayerPerceptron
from motionnet.handnet.plots import (
    TEST_COLOUR,
    TRAIN_COLOUR,
    convergence_plot,
    diverging,
    receptive_fields,
    to_rgba,
    weight_evolution,
    weight_image,
)
from motionnet.handnet.training import TrainingConfig, train


def count_colour(image: np.ndarray, colour: tuple[int, int, int]) -> int:
    return int(np.all(image == np.array(colour, np.uint8), axis=-1).sum())


def test_convergence_plot_draws_both_curves(tmp_path) -> None:
    train_rmse = [0.5, 0.3, 0.2, 0.15, 0.12]
    test_rmse = [0.5, 0.35, 0.3, 0.28, 0.27]
    image = convergence_plot(train_rmse, test_rmse, tmp_path / "plot.png")
    written = cv2.imread(str(tmp_path / "plot.png"))
    assert written.shape == (400, 640, 3) and np.array_equal(written, image)
    assert count_colour(image, TRAIN_COLOUR) > 300 and count_colour(image, TEST_COLOUR) > 300
    # the test curve ends higher (smaller y) than the training curve
    test_rows = np.nonzero(np.all(image[:, 560:600] == TEST_COLOUR, axis=-1))[0]
    train_rows = np.nonzero(np.all(image[:, 560:600] == TRAIN_COLOUR, axis=-1))[0]
    assert test_rows.mean() < train_rows.mean()


def test_weight_images_and_their_evolution(tmp_path) -> None:
    rng = np.random.default_rng(0)
    inputs = rng.random((60, 64)).astype(np.float32)
    targets = np.eye(3, dtype=np.float32)[rng.integers(0, 3, 60)]
    network = TwoLayerPerceptron.create(64, 12, 3, init="perlin", perlin_seeds=4)
    result = train(network, inputs, targets,
                   config=TrainingConfig(epochs=4, snapshot_epochs=(0, 2, 4)))
    assert sorted(result.snapshots) == [0, 2, 4]
    strip = weight_evolution(result.snapshots, path=tmp_path / "evolution.png")
    assert strip.shape[0] == 3 * (160 + 4) and (tmp_path / "evolution.png").is_file()
    picture = weight_image(network.w_hidden, height=120)
    assert picture.shape == (120, round(65 * 120 / 12), 3)
    fields = receptive_fields(network.w_hidden, 8, columns=4, zoom=2)
    assert fields.shape == (3 * 18, 4 * 18, 3)


def test_diverging_colours() -> None:
    colours = diverging(np.array([-1.0, 0.0, 1.0]))
    assert colours.tolist() == [[255, 0, 0], [255, 255, 255], [0, 0, 255]]  # BGR


def test_blender_pixel_order() -> None:
    image = np.zeros((2, 3, 3), np.uint8)
    image[0, 0] = (255, 0, 0)  # blue, top-left
    rgba = to_rgba(image)
    assert rgba.shape == (2, 3, 4) and rgba.dtype == np.float32
    assert rgba[1, 0].tolist() == [0.0, 0.0, 1.0, 1.0]  # bottom-up rows: now in the last row
