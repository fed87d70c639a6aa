"""Occupancy grids for footstep planning: from a Moving AI .map file or rasterised from tracked
obstacles, with the clearance of every cell (distance from its square to the nearest obstacle
square), so that a path through cells with clearance >= r keeps r from every obstacle."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import PlanningError

PASSABLE = frozenset(".GS")  # Moving AI terrain: ground, swamp; '@', 'O', 'T', 'W' block


@dataclass(frozen=True)
class OccupancyGrid:
    """blocked[row, col]; cell (row, col) is the square [col, col+1] x [row, row+1] (times
    resolution, plus origin): x runs along columns, y along rows."""

    blocked: np.ndarray
    resolution: float = 1.0
    origin: tuple[float, float] = (0.0, 0.0)

    @property
    def shape(self) -> tuple[int, int]:
        return self.blocked.shape

    def cell_center(self, cell: tuple[int, int]) -> tuple[float, float]:
        row, col = cell
        return (self.origin[0] + (col + 0.5) * self.resolution,
                self.origin[1] + (row + 0.5) * self.resolution)

    def cell_of(self, point: tuple[float, float]) -> tuple[int, int]:
        col = math.floor((point[0] - self.origin[0]) / self.resolution)
        row = math.floor((point[1] - self.origin[1]) / self.resolution)
        if not (0 <= row < self.shape[0] and 0 <= col < self.shape[1]):
            raise PlanningError(f"point {point} lies outside the grid")
        return row, col

    def clearance(self) -> np.ndarray:
        """Per cell, the distance (metres) from its square to the nearest blocked square or the
        grid's outside; 0 for blocked cells and their 8 neighbours."""
        padded = np.pad(self.blocked, 1, constant_values=True)
        dilated = padded.copy()
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                dilated |= np.roll(np.roll(padded, dr, axis=0), dc, axis=1)
        # np.roll wraps around; the padded frame is all blocked so wrapping adds nothing new
        distance = euclidean_distance_transform(dilated)[1:-1, 1:-1]
        return distance * self.resolution

    def traversable(self, clearance: float = 0.0) -> np.ndarray:
        """Cells whose whole square keeps `clearance` metres from every obstacle."""
        if clearance <= 0:
            return ~self.blocked
        return ~self.blocked & (self.clearance() >= clearance - 1e-12)

    def distance_to_obstacles(self, points: np.ndarray) -> np.ndarray:
        """Exact distance from each point to the nearest blocked square (or the outside)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        rows, cols = np.nonzero(np.pad(self.blocked, 1, constant_values=True))
        lo_x = self.origin[0] + (cols - 1) * self.resolution
        lo_y = self.origin[1] + (rows - 1) * self.resolution
        result = np.empty(len(points))
        for start in range(0, len(points), 256):
            chunk = points[start: start + 256]
            dx = np.maximum(0.0, np.maximum(lo_x[None] - chunk[:, :1],
                                            chunk[:, :1] - (lo_x[None] + self.resolution)))
            dy = np.maximum(0.0, np.maximum(lo_y[None] - chunk[:, 1:],
                                            chunk[:, 1:] - (lo_y[None] + self.resolution)))
            result[start: start + 256] = np.sqrt(dx * dx + dy * dy).min(axis=1)
        return result

    @classmethod
    def from_movingai(cls, path: str | Path) -> OccupancyGrid:
        """A Moving AI benchmark map (type octile; '.', 'G', 'S' passable)."""
        lines = Path(path).read_text().splitlines()
        header: dict[str, str] = {}
        index = 0
        while index < len(lines) and lines[index].strip() != "map":
            parts = lines[index].split()
            if len(parts) == 2:
                header[parts[0]] = parts[1]
            index += 1
        try:
            height, width = int(header["height"]), int(header["width"])
        except (KeyError, ValueError) as exc:
            raise PlanningError(f"{path}: no height/width header") from exc
        rows = lines[index + 1: index + 1 + height]
        if len(rows) != height or any(len(r) < width for r in rows):
            raise PlanningError(f"{path}: expected {height} rows of {width} cells")
        blocked = np.array([[c not in PASSABLE for c in r[:width]] for r in rows], dtype=bool)
        return cls(blocked)

    @classmethod
    def from_boxes(cls, boxes: Iterable[tuple[tuple[float, float], float, tuple[float, float]]],
                   bounds: tuple[float, float, float, float], resolution: float) -> OccupancyGrid:
        """Rasterise oriented boxes ((x, y), yaw, (half_x, half_y)) over bounds (x0, y0, x1, y1):
        a cell is blocked when its square overlaps a box (separating-axis test, conservative)."""
        x0, y0, x1, y1 = bounds
        width = max(1, math.ceil((x1 - x0) / resolution - 1e-9))
        height = max(1, math.ceil((y1 - y0) / resolution - 1e-9))
        cx = x0 + (np.arange(width) + 0.5) * resolution
        cy = y0 + (np.arange(height) + 0.5) * resolution
        gx, gy = np.meshgrid(cx, cy)
        half_cell = resolution / 2
        blocked = np.zeros((height, width), dtype=bool)
        for (bx, by), yaw, (hx, hy) in boxes:
            c, s = math.cos(yaw), math.sin(yaw)
            dx, dy = gx - bx, gy - by
            # world axes (the cell's): box extent projected onto x and y
            ext_x = hx * abs(c) + hy * abs(s)
            ext_y = hx * abs(s) + hy * abs(c)
            overlap = (np.abs(dx) <= ext_x + half_cell) & (np.abs(dy) <= ext_y + half_cell)
            # box axes: cell extent projected onto the box's axes
            cell_ext = half_cell * (abs(c) + abs(s))
            along = dx * c + dy * s
            across = -dx * s + dy * c
            overlap &= (np.abs(along) <= hx + cell_ext) & (np.abs(across) <= hy + cell_ext)
            blocked |= overlap
        return cls(blocked, resolution, (x0, y0))


def euclidean_distance_transform(mask: np.ndarray) -> np.ndarray:
    """Exact distance (in cells) from each cell centre to the nearest True cell centre:
    a row pass for the distance within each row, then a min over rows per column."""
    height, width = mask.shape
    big = float(height + width + 1)
    row_distance = np.full(mask.shape, big)
    last = np.full(height, -np.inf)
    for col in range(width):
        last = np.where(mask[:, col], col, last)
        row_distance[:, col] = col - last
    last = np.full(height, np.inf)
    for col in range(width - 1, -1, -1):
        last = np.where(mask[:, col], col, last)
        row_distance[:, col] = np.minimum(row_distance[:, col], last - col)
    row_distance = np.minimum(row_distance, big)
    squared = row_distance ** 2
    offsets = (np.arange(height)[:, None] - np.arange(height)[None, :]) ** 2  # (r, k)
    result = np.empty(mask.shape)
    for start in range(0, width, 64):
        block = squared[:, start: start + 64]  # (k, c)
        result[:, start: start + 64] = np.sqrt(
            (offsets[:, :, None] + block[None, :, :]).min(axis=1))
    return result
