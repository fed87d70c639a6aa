"""PNG figures drawn with OpenCV (no plotting library in the add-on): the convergence plot of
figure 6.6 and the weight images of figures 6.7-6.9."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import cv2
import numpy as np

TRAIN_COLOUR = (200, 90, 30)  # BGR blue
TEST_COLOUR = (40, 40, 220)  # BGR red
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _write(image: np.ndarray, path: str | Path | None) -> np.ndarray:
    if path is not None and not cv2.imwrite(str(path), image):
        raise OSError(f"cannot write '{path}'")
    return image


def convergence_plot(train_rmse: Sequence[float], test_rmse: Sequence[float] = (),
                     path: str | Path | None = None, size: tuple[int, int] = (640, 400),
                     title: str = "RMS error per epoch") -> np.ndarray:
    """Training and test RMS error against epoch (figure 6.6), as a BGR image."""
    width, height = size
    left, right, top, bottom = 60, 20, 36, 44
    image = np.full((height, width, 3), 255, np.uint8)
    series = [(np.asarray(train_rmse, float), TRAIN_COLOUR, "train")]
    if len(test_rmse):
        series.append((np.asarray(test_rmse, float), TEST_COLOUR, "test"))
    epochs = max(len(s) for s, _, _ in series) - 1
    peak = max(float(np.nanmax(s)) for s, _, _ in series) * 1.1 or 1.0
    plot_w, plot_h = width - left - right, height - top - bottom

    def point(epoch: float, value: float) -> tuple[int, int]:
        x = left + plot_w * (epoch / max(epochs, 1))
        y = top + plot_h * (1 - value / peak)
        return int(round(x)), int(round(y))

    for i in range(6):  # horizontal grid and RMSE ticks
        value = peak * i / 5
        y = point(0, value)[1]
        cv2.line(image, (left, y), (width - right, y), (225, 225, 225), 1)
        cv2.putText(image, f"{value:.2f}", (6, y + 4), FONT, 0.4, (60, 60, 60), 1, cv2.LINE_AA)
    step = max(1, int(np.ceil(epochs / 10)))
    for epoch in range(0, epochs + 1, step):  # epoch ticks
        x = point(epoch, 0)[0]
        cv2.line(image, (x, height - bottom), (x, height - bottom + 4), (60, 60, 60), 1)
        cv2.putText(image, str(epoch), (x - 6, height - bottom + 18), FONT, 0.4, (60, 60, 60),
                    1, cv2.LINE_AA)
    cv2.rectangle(image, (left, top), (width - right, height - bottom), (60, 60, 60), 1)
    for values, colour, _ in series:
        points = np.array([point(e, v) for e, v in enumerate(values)], np.int32)
        cv2.polylines(image, [points], False, colour, 2, cv2.LINE_AA)
    for i, (values, colour, name) in enumerate(series):  # legend
        x = width - right - 150
        y = top + 16 + 18 * i
        cv2.line(image, (x, y - 4), (x + 24, y - 4), colour, 2, cv2.LINE_AA)
        cv2.putText(image, f"{name} {values[-1]:.3f}", (x + 30, y), FONT, 0.45, (30, 30, 30), 1,
                    cv2.LINE_AA)
    cv2.putText(image, title, (left, 24), FONT, 0.55, (30, 30, 30), 1, cv2.LINE_AA)
    cv2.putText(image, "epoch", (left + plot_w // 2 - 20, height - 8), FONT, 0.45, (30, 30, 30),
                1, cv2.LINE_AA)
    return _write(image, path)


def diverging(values: np.ndarray, scale: float | None = None) -> np.ndarray:
    """Weights as colours: blue negative, white zero, red positive (BGR uint8)."""
    values = np.asarray(values, dtype=np.float64)
    scale = scale or float(np.abs(values).max()) or 1.0
    v = np.clip(values / scale, -1.0, 1.0)
    positive, negative = np.clip(v, 0, None), np.clip(-v, 0, None)
    bgr = np.stack([1 - positive, 1 - np.abs(v), 1 - negative], axis=-1)
    return np.rint(bgr * 255).astype(np.uint8)


def weight_image(matrix: np.ndarray, height: int = 200, scale: float | None = None,
                 path: str | Path | None = None) -> np.ndarray:
    """One weight matrix (rows x columns, bias column included) as an image (figure 6.7)."""
    matrix = np.asarray(matrix)
    width = max(1, int(round(matrix.shape[1] * height / matrix.shape[0])))
    picture = cv2.resize(diverging(matrix, scale), (width, height),
                         interpolation=cv2.INTER_NEAREST)
    return _write(picture, path)


def weight_evolution(snapshots: Mapping[int, tuple[np.ndarray, np.ndarray]], layer: int = 0,
                     height: int = 160, path: str | Path | None = None) -> np.ndarray:
    """A column of one layer's weights after each recorded epoch (figures 6.8, 6.9).

    All snapshots share one colour scale, so growing weights look stronger.
    """
    if not snapshots:
        raise ValueError("no weight snapshots: train with snapshot_epochs=(0, ...)")
    matrices = [np.asarray(snapshots[e][layer]) for e in sorted(snapshots)]
    scale = max(float(np.abs(m).max()) for m in matrices) or 1.0
    rows = []
    for epoch, matrix in zip(sorted(snapshots), matrices, strict=True):
        picture = weight_image(matrix, height, scale)
        label = np.full((height, 90, 3), 255, np.uint8)
        cv2.putText(label, f"epoch {epoch}", (6, height // 2 + 5), FONT, 0.45, (30, 30, 30), 1,
                    cv2.LINE_AA)
        rows.append(np.hstack([label, picture]))
    width = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 4), (0, width - r.shape[1]), (0, 0)), constant_values=255)
            for r in rows]
    return _write(np.vstack(rows), path)


def receptive_fields(w_hidden: np.ndarray, image_size: int, columns: int = 20, zoom: int = 3,
                     path: str | Path | None = None) -> np.ndarray:
    """Each hidden unit's input weights as an N x N tile: which parts of the image it sees."""
    weights = np.asarray(w_hidden)[:, :image_size * image_size]
    count = len(weights)
    rows = -(-count // columns)
    tile = image_size * zoom
    canvas = np.full((rows * (tile + 2), columns * (tile + 2), 3), 255, np.uint8)
    for unit, vector in enumerate(weights):
        picture = diverging(vector.reshape(image_size, image_size))
        picture = cv2.resize(picture, (tile, tile), interpolation=cv2.INTER_NEAREST)
        r, c = divmod(unit, columns)
        canvas[r * (tile + 2):r * (tile + 2) + tile, c * (tile + 2):c * (tile + 2) + tile] = \
            picture
    return _write(canvas, path)


def to_rgba(image: np.ndarray) -> np.ndarray:
    """A BGR uint8 image as float RGBA rows bottom-up: the pixel order of a Blender Image."""
    rgba = cv2.cvtColor(image, cv2.COLOR_BGR2RGBA).astype(np.float32) / 255
    return np.ascontiguousarray(rgba[::-1])
