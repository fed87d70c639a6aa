"""A* on an 8-connected occupancy grid: straight moves cost 1, diagonals sqrt 2, and no corner
cutting (a diagonal needs both side cells free), with the octile heuristic, which is exact on an
empty grid and never overestimates, so the paths are optimal."""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from .errors import PlanningError

SQRT2 = math.sqrt(2.0)
MOVES = ((0, 1, 1.0), (1, 0, 1.0), (0, -1, 1.0), (-1, 0, 1.0),
         (1, 1, SQRT2), (1, -1, SQRT2), (-1, 1, SQRT2), (-1, -1, SQRT2))


@dataclass(frozen=True)
class GridPath:
    cells: tuple[tuple[int, int], ...]
    length: float  # in cells: straight moves + sqrt(2) * diagonal moves
    expanded: int  # nodes taken from the open list (figure 5.3, right)


def octile(a: tuple[int, int], b: tuple[int, int]) -> float:
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)


def astar(traversable: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> GridPath:
    """Shortest 8-connected path between two traversable cells; PlanningError if none."""
    height, width = traversable.shape
    for name, cell in (("start", start), ("goal", goal)):
        if not (0 <= cell[0] < height and 0 <= cell[1] < width) or not traversable[cell]:
            raise PlanningError(f"{name} cell {cell} is blocked or outside the grid")
    free = traversable.tolist()
    cost = {start: 0.0}
    parent: dict[tuple[int, int], tuple[int, int]] = {}
    closed: set[tuple[int, int]] = set()
    heap = [(octile(start, goal), 0.0, start)]
    expanded = 0
    while heap:
        _, g, cell = heapq.heappop(heap)
        if cell in closed:
            continue
        closed.add(cell)
        expanded += 1
        if cell == goal:
            break
        row, col = cell
        for dr, dc, step in MOVES:
            r, c = row + dr, col + dc
            if not (0 <= r < height and 0 <= c < width) or not free[r][c]:
                continue
            if dr and dc and not (free[row][c] and free[r][col]):
                continue  # no corner cutting
            neighbour = (r, c)
            new_cost = g + step
            if neighbour not in closed and new_cost < cost.get(neighbour, math.inf) - 1e-12:
                cost[neighbour] = new_cost
                parent[neighbour] = cell
                heapq.heappush(heap, (new_cost + octile(neighbour, goal), new_cost, neighbour))
    else:
        raise PlanningError(f"no path from {start} to {goal}")
    cells = [goal]
    while cells[-1] != start:
        cells.append(parent[cells[-1]])
    cells.reverse()
    diagonal = sum(1 for a, b in pairwise(cells) if a[0] != b[0] and a[1] != b[1])
    return GridPath(tuple(cells), (len(cells) - 1 - diagonal) + diagonal * SQRT2, expanded)
