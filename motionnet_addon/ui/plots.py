"""PNG figures for the panels (search archive, robot log), drawn with OpenCV, shown as Images.

Blender ships no plotting library and the extension bundles none; OpenCV's drawing is enough for
axes, ticks, lines and points, and the same code runs headless in the CLI. Blender ships no
OpenCV either: the extension zips bundle it (tools/build_extension.py), except where no wheel
runs (macOS 11 and 12), where drawing raises OpenCVMissingError saying what to install.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import bpy
import numpy as np

from .. import loader

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

FONT_SCALE = 0.4
INK = (40, 40, 40)
GRID = (225, 225, 225)
# BGR, distinguishable and readable on white (the Tableau 10 colours)
PALETTE = ((180, 119, 31), (14, 127, 255), (44, 160, 44), (40, 39, 214), (189, 103, 148),
           (75, 86, 140), (194, 119, 227), (127, 127, 127), (34, 189, 188), (207, 190, 23))
MARGINS = (64, 20, 34, 44)  # left, right, top, bottom


def _cv2() -> ModuleType:
    return loader.opencv("the plots need")


def _nice_ticks(low: float, high: float, count: int = 5) -> np.ndarray:
    """Round tick values covering [low, high] (1, 2, 5 x 10^k steps)."""
    if not np.isfinite(low) or not np.isfinite(high):
        raise ValueError(f"plot range is not finite: {low}..{high}")
    if high <= low:
        high = low + (abs(low) or 1.0) * 0.1
    raw = (high - low) / count
    magnitude = 10.0 ** np.floor(np.log10(raw))
    step = next(m * magnitude for m in (1, 2, 5, 10) if m * magnitude >= raw)
    first, last = math.floor(low / step + 1e-9), math.ceil(high / step - 1e-9)
    return np.arange(first, last + 1) * step


def _label(value: float) -> str:
    return f"{value:.3g}"


class _Axes:
    """The data-to-pixel mapping of one plot, and its frame, grid and labels."""

    def __init__(self, image: np.ndarray, x: np.ndarray, y: np.ndarray, title: str,
                 x_label: str, y_label: str, right_margin: int = MARGINS[1]) -> None:
        cv2 = _cv2()
        self.image = image
        height, width = image.shape[:2]
        left, _, top, bottom = MARGINS
        self.box = (left, top, width - right_margin, height - bottom)
        self.x_ticks = _nice_ticks(float(np.min(x)), float(np.max(x)))
        self.y_ticks = _nice_ticks(float(np.min(y)), float(np.max(y)))
        self.x_range = (self.x_ticks[0], self.x_ticks[-1])
        self.y_range = (self.y_ticks[0], self.y_ticks[-1])
        x0, y0, x1, y1 = self.box
        for value in self.y_ticks:
            _, py = self.pixel(self.x_range[0], value)
            cv2.line(image, (x0, py), (x1, py), GRID, 1)
            cv2.putText(image, _label(value), (4, py + 4), cv2.FONT_HERSHEY_SIMPLEX, FONT_SCALE,
                        INK, 1, cv2.LINE_AA)
        for value in self.x_ticks:
            px, _ = self.pixel(value, self.y_range[0])
            cv2.line(image, (px, y1), (px, y1 + 4), INK, 1)
            cv2.putText(image, _label(value), (px - 10, y1 + 17), cv2.FONT_HERSHEY_SIMPLEX,
                        FONT_SCALE, INK, 1, cv2.LINE_AA)
        cv2.rectangle(image, (x0, y0), (x1, y1), INK, 1)
        cv2.putText(image, title, (x0, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.55, INK, 1, cv2.LINE_AA)
        cv2.putText(image, x_label, ((x0 + x1) // 2 - 4 * len(x_label), height - 8),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.45, INK, 1, cv2.LINE_AA)
        if y_label:
            cv2.putText(image, y_label, (x0 + 6, y0 + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, INK,
                        1, cv2.LINE_AA)

    def pixel(self, x: float, y: float) -> tuple[int, int]:
        x0, y0, x1, y1 = self.box
        u = (x - self.x_range[0]) / (self.x_range[1] - self.x_range[0])
        v = (y - self.y_range[0]) / (self.y_range[1] - self.y_range[0])
        return int(round(x0 + u * (x1 - x0))), int(round(y1 - v * (y1 - y0)))


def _canvas(size: tuple[int, int]) -> np.ndarray:
    width, height = size
    if width < 160 or height < 120:
        raise ValueError(f"plot size {size} is too small (at least 160 x 120)")
    return np.full((height, width, 3), 255, np.uint8)


def _finite(values: ArrayLike, what: str) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64).ravel()
    if array.size == 0:
        raise ValueError(f"{what} is empty")
    return array


def line_plot(series: Mapping[str, tuple[Sequence[float], Sequence[float]]], *, title: str = "",
              x_label: str = "", y_label: str = "",
              size: tuple[int, int] = (640, 400)) -> np.ndarray:
    """Named (x, y) series as lines with a legend, as a BGR image."""
    cv2 = _cv2()
    if not series:
        raise ValueError("line_plot needs at least one series")
    data = {}
    for name, (raw_x, raw_y) in series.items():
        x, y = _finite(raw_x, f"series '{name}' x"), _finite(raw_y, f"series '{name}' y")
        if x.shape != y.shape:
            raise ValueError(f"series '{name}': {x.size} x values but {y.size} y values")
        data[name] = (x, y)
    image = _canvas(size)
    all_x = np.concatenate([x for x, _ in data.values()])
    all_y = np.concatenate([y for _, y in data.values()])
    good = np.isfinite(all_x) & np.isfinite(all_y)
    if not good.any():
        raise ValueError("line_plot: no finite point in any series")
    axes = _Axes(image, all_x[good], all_y[good], title, x_label, y_label)
    for index, (name, (x, y)) in enumerate(data.items()):
        colour = PALETTE[index % len(PALETTE)]
        keep = np.isfinite(x) & np.isfinite(y)
        points = np.array([axes.pixel(a, b) for a, b in zip(x[keep], y[keep], strict=True)],
                          np.int32)
        if len(points) == 1:
            cv2.circle(image, tuple(int(c) for c in points[0]), 3, colour, -1, cv2.LINE_AA)
        else:
            cv2.polylines(image, [points], False, colour, 2, cv2.LINE_AA)
        lx, ly = axes.box[2] - 150, axes.box[1] + 16 + 16 * index
        cv2.line(image, (lx, ly - 4), (lx + 22, ly - 4), colour, 2, cv2.LINE_AA)
        cv2.putText(image, name, (lx + 28, ly), cv2.FONT_HERSHEY_SIMPLEX, FONT_SCALE, INK, 1,
                    cv2.LINE_AA)
    return image


def _colour_map(unit: np.ndarray) -> np.ndarray:
    """Values in 0..1 as BGR colours from blue (low) through yellow to red (high)."""
    unit = np.clip(unit, 0.0, 1.0)
    red = np.clip(2.0 * unit, 0, 1)
    green = 1.0 - np.abs(2.0 * unit - 1.0) * 0.6
    blue = np.clip(2.0 - 2.0 * unit, 0, 1) * (1.0 - unit)
    return np.rint(np.stack([blue, green, red], axis=-1) * 220).astype(np.uint8)


def scatter_plot(x: Sequence[float], y: Sequence[float], values: Sequence[float], *,
                 title: str = "", x_label: str = "", y_label: str = "", value_label: str = "",
                 size: tuple[int, int] = (640, 400)) -> np.ndarray:
    """Points at (x, y) coloured by `values` (blue low, red high) with a colour bar."""
    cv2 = _cv2()
    xs, ys, vs = (_finite(x, "scatter x"), _finite(y, "scatter y"),
                  _finite(values, "scatter values"))
    if not xs.size == ys.size == vs.size:
        raise ValueError(f"scatter_plot: {xs.size} x, {ys.size} y and {vs.size} values")
    image = _canvas(size)
    keep = np.isfinite(xs) & np.isfinite(ys) & np.isfinite(vs)
    if not keep.any():
        raise ValueError("scatter_plot: no finite point")
    xs, ys, vs = xs[keep], ys[keep], vs[keep]
    axes = _Axes(image, xs, ys, title, x_label, y_label, right_margin=90)
    low, high = float(vs.min()), float(vs.max())
    unit = (vs - low) / (high - low) if high > low else np.full(vs.shape, 0.5)
    colours = _colour_map(unit)
    for a, b, colour in zip(xs, ys, colours, strict=True):
        cv2.circle(image, axes.pixel(a, b), 4, tuple(int(c) for c in colour), -1, cv2.LINE_AA)
    x0, y0, x1, y1 = axes.box
    bar_left = x1 + 14
    for row in range(y0, y1):
        fraction = 1.0 - (row - y0) / max(y1 - y0 - 1, 1)
        colour = tuple(int(c) for c in _colour_map(np.array([fraction]))[0])
        cv2.line(image, (bar_left, row), (bar_left + 12, row), colour, 1)
    cv2.putText(image, _label(high), (bar_left + 16, y0 + 8), cv2.FONT_HERSHEY_SIMPLEX,
                FONT_SCALE, INK, 1, cv2.LINE_AA)
    cv2.putText(image, _label(low), (bar_left + 16, y1), cv2.FONT_HERSHEY_SIMPLEX, FONT_SCALE,
                INK, 1, cv2.LINE_AA)
    cv2.putText(image, value_label, (bar_left - 6, y0 - 6), cv2.FONT_HERSHEY_SIMPLEX,
                FONT_SCALE, INK, 1, cv2.LINE_AA)
    return image


def save_png(images: np.ndarray | Sequence[np.ndarray], path: str | Path) -> Path:
    """One image, or several placed side by side (padded to the tallest), as a PNG file."""
    cv2 = _cv2()
    pictures = [images] if isinstance(images, np.ndarray) else list(images)
    if not pictures:
        raise ValueError("save_png needs at least one image")
    height = max(p.shape[0] for p in pictures)
    padded = [np.pad(p, ((0, height - p.shape[0]), (0, 0), (0, 0)), constant_values=255)
              for p in pictures]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), np.hstack(padded)):
        raise OSError(f"cannot write the plot '{path}'")
    return path


def show_image(path: str | Path, name: str) -> bpy.types.Image:
    """The PNG as the Image datablock `name`, reloaded if it exists (so panels show it)."""

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no plot at '{path}'")
    image = bpy.data.images.get(name)
    if image is not None and bpy.path.abspath(image.filepath) == str(path):
        image.reload()
        return image
    if image is not None:
        bpy.data.images.remove(image)
    image = bpy.data.images.load(str(path), check_existing=False)
    image.name = name
    return image
