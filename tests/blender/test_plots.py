"""The panels' PNG plots: axes and data drawn where they belong, shown as Blender Images."""

from __future__ import annotations

import numpy as np
import pytest
from motionnet.motionnet_addon.ui.plots import line_plot, save_png, scatter_plot, show_image


def _ink(image: np.ndarray) -> np.ndarray:
    """Pixels that are neither white nor grey (drawn in a colour)."""
    channels = image.astype(int)
    return (channels.max(axis=2) - channels.min(axis=2)) > 60


def test_line_plot_draws_each_series_in_its_colour():
    x = np.linspace(0.0, 10.0, 50)
    image = line_plot({"rising": (x, x), "flat": (x, np.full_like(x, 5.0))},
                      title="t", x_label="s", y_label="v", size=(400, 300))
    assert image.shape == (300, 400, 3)
    coloured = _ink(image)
    # the rising line reaches the top-right area of the plot box, the flat one crosses its middle
    assert coloured[40:90, 250:380].any()
    assert coloured[140:170, 80:300].sum() > 100


def test_scatter_colours_follow_the_values():
    image = scatter_plot([0.0, 1.0], [0.0, 1.0], [0.0, 10.0], size=(400, 300))
    low = image[image.shape[0] - 44 - 1 - 4:, :80]   # bottom-left point: blue dominant
    high = image[30:60, 280:320]                      # top-right point: red dominant
    blue = low[_ink(low)]
    red = high[_ink(high)]
    assert len(blue) and len(red)
    assert blue[:, 0].mean() > blue[:, 2].mean()
    assert red[:, 2].mean() > red[:, 0].mean()


def test_bad_input_names_the_series():
    with pytest.raises(ValueError, match="'speed'"):
        line_plot({"speed": ([0, 1, 2], [0, 1])})
    with pytest.raises(ValueError, match="empty"):
        scatter_plot([], [], [])


def test_saved_side_by_side_and_shown_as_an_image(tmp_path, empty_file):
    first = line_plot({"a": ([0, 1], [0, 1])}, size=(300, 200))
    second = scatter_plot([0, 1], [1, 0], [1, 2], size=(320, 240))
    path = save_png([first, second], tmp_path / "plot.png")
    image = show_image(path, "MotionNet Plot")
    assert tuple(image.size) == (620, 240)
    pixels = np.array(image.pixels[:]).reshape(240, 620, 4)
    assert pixels[..., :3].std() > 0.05
    again = show_image(path, "MotionNet Plot")
    assert again == image
