"""Footstep planning: A* against the Moving AI optimal lengths, clearance, funnel, footprints."""

from __future__ import annotations

import math

import numpy as np
import pytest
from motionnet.robot.astar import astar
from motionnet.robot.errors import PlanningError
from motionnet.robot.footsteps import FootstepLimits, generate_footsteps, relative, violations
from motionnet.robot.funnel import channel, path_length, straighten
from motionnet.robot.grid import OccupancyGrid, euclidean_distance_transform
from motionnet.robot.planner import plan_footsteps

from .conftest import realdata


def scenarios() -> list[tuple[tuple[int, int], tuple[int, int], float]]:
    """(start, goal, optimal length) as (row, col) cells; the citation block at the end and any
    other line that is not a scenario are skipped."""
    out = []
    for line in realdata("gridmaps", "dao_arena", "arena.map.scen").read_text().splitlines():
        fields = line.split()
        if len(fields) != 9 or not fields[0].isdigit():
            continue
        sx, sy, gx, gy = map(int, fields[4:8])
        out.append(((sy, sx), (gy, gx), float(fields[8])))
    return out


@pytest.fixture(scope="module")
def arena() -> OccupancyGrid:
    return OccupancyGrid.from_movingai(realdata("gridmaps", "dao_arena", "arena.map"))


def densify(points, per_segment: int = 60) -> np.ndarray:
    p = np.asarray(points, dtype=float)
    if len(p) == 1:
        return p
    t = np.linspace(0.0, 1.0, per_segment)[:, None]
    return np.concatenate([a + t * (b - a) for a, b in zip(p, p[1:], strict=False)])


def test_astar_lengths_equal_all_130_optimal_lengths(arena) -> None:
    cases = scenarios()
    assert len(cases) == 130 and arena.shape == (49, 49)
    free = arena.traversable(0.0)
    errors = [abs(astar(free, start, goal).length - optimal) for start, goal, optimal in cases]
    assert max(errors) < 1e-6


def test_paths_keep_the_clearance_radius(arena) -> None:
    checked = 0
    for radius in (1.0, 2.0):
        free = arena.traversable(radius)
        for start, goal, optimal in scenarios()[::3]:
            if not (free[start] and free[goal]):
                with pytest.raises(PlanningError):
                    astar(free, start, goal)
                continue
            path = astar(free, start, goal)
            centres = [arena.cell_center(c) for c in path.cells]
            straight = straighten(arena, path.cells, free)
            assert path.length >= optimal - 1e-6
            assert path_length(straight) <= path.length + 1e-9
            for polyline in (centres, straight):
                assert arena.distance_to_obstacles(densify(polyline)).min() >= radius - 1e-9
            checked += 1
    assert checked > 20


def test_funnel_straightens_inside_the_channel(arena) -> None:
    free = arena.traversable(0.0)
    start, goal, optimal = max(scenarios(), key=lambda case: case[2])
    path = astar(free, start, goal)
    straight = straighten(arena, path.cells, free)
    assert len(straight) < len(path.cells) / 4
    assert path_length(straight) < optimal - 0.9
    # the path bends only at corners of the channel (grid corners)
    assert all(float(x).is_integer() and float(y).is_integer() for x, y in straight[1:-1])
    squares = set(channel(path.cells, free))
    for x, y in densify(straight, 30):  # every point lies in a square of the channel
        cells = {(math.floor(y + dy), math.floor(x + dx)) for dx in (-1e-9, 1e-9)
                 for dy in (-1e-9, 1e-9)}
        assert cells & squares


def test_funnel_pulls_the_string_tight() -> None:
    grid = OccupancyGrid(np.zeros((10, 10), dtype=bool))
    free = grid.traversable(0.0)
    assert straighten(grid, astar(free, (2, 0), (2, 9)).cells, free) == [(0.5, 2.5), (9.5, 2.5)]
    blocked = np.ones((10, 10), dtype=bool)  # an L-shaped corridor one cell wide
    blocked[1, 1:9] = False
    blocked[1:9, 8] = False
    grid = OccupancyGrid(blocked)
    free = grid.traversable(0.0)
    path = astar(free, (1, 1), (8, 8))
    assert path.length == pytest.approx(14.0)
    assert straighten(grid, path.cells, free) == [(1.5, 1.5), (8.0, 2.0), (8.5, 8.5)]


def test_distance_transform_is_exact() -> None:
    mask = np.zeros((7, 9), dtype=bool)
    mask[2, 3] = mask[6, 8] = True
    rows, cols = np.indices(mask.shape)
    brute = np.minimum(np.hypot(rows - 2, cols - 3), np.hypot(rows - 6, cols - 8))
    assert np.allclose(euclidean_distance_transform(mask), brute)


def test_footsteps_alternate_within_their_limits(arena) -> None:
    limits = FootstepLimits(max_step_length=0.8, step_width=0.6, width_tolerance=0.1,
                            max_turn=math.radians(25))
    total = 0
    for start, goal, _ in scenarios()[::10]:
        free = arena.traversable(1.0)
        if not (free[start] and free[goal]):
            continue
        path = straighten(arena, astar(free, start, goal).cells, free)
        steps = generate_footsteps(path, limits)
        assert violations(steps, limits) == []
        assert [s.side for s in steps[:2]] == ["right", "left"]
        assert all(a.side != b.side for a, b in zip(steps, steps[1:], strict=False))
        end = np.mean([[s.x, s.y] for s in steps[-2:]], axis=0)
        assert end == pytest.approx(path[-1])
        forward, lateral, turn = relative(steps[-2], steps[-1])
        assert abs(forward) < 1e-9 and abs(turn) < 1e-9 and abs(lateral) == pytest.approx(0.6)
        # the feet stand at least clearance - half the width from obstacles
        feet = np.array([[s.x, s.y] for s in steps])
        assert arena.distance_to_obstacles(feet).min() >= 1.0 - 0.3 - 1e-9
        total += len(steps)
    assert total > 100


def test_violations_catch_each_broken_limit() -> None:
    limits = FootstepLimits()
    steps = generate_footsteps([(0.0, 0.0), (1.0, 0.0)], limits)
    assert violations(steps, limits) == []
    long = steps[:3] + [steps[3].__class__("left", steps[2].x + 0.3, 0.05, 0.0)]
    assert violations(long, limits) == ["step 3: length 0.3000 m"]
    twisted = steps[:2] + [steps[2].__class__("right", steps[2].x, steps[2].y, 0.5)]
    assert violations(twisted, limits) == ["step 2: turn 28.65 deg"]
    same = steps[:2] + [steps[1]]
    assert violations(same, limits) == ["step 2: left foot twice"]


def test_a_u_turn_turns_in_place_within_the_turn_limit() -> None:
    limits = FootstepLimits()
    steps = generate_footsteps([(0.0, 0.0), (0.5, 0.0), (0.0, 0.0)], limits)
    assert violations(steps, limits) == []
    yaws = [s.yaw for s in steps]
    assert yaws[-1] == pytest.approx(math.pi) or yaws[-1] == pytest.approx(-math.pi)
    turning = sum(1 for a, b in zip(steps, steps[1:], strict=False)
                  if abs(relative(a, b)[2]) > 1e-9)
    assert turning >= math.ceil(math.pi / limits.max_turn)


def test_plan_footsteps_in_metres_and_blocked_goal() -> None:
    blocked = np.zeros((40, 40), dtype=bool)
    blocked[10:30, 18:22] = True
    grid = OccupancyGrid(blocked, resolution=0.05, origin=(-1.0, -1.0))
    plan = plan_footsteps(grid, (-0.5, 0.0), (0.5, 0.0), clearance=0.15)
    assert plan.grid_path.expanded > 0
    assert grid.distance_to_obstacles(densify(plan.path)).min() >= 0.15 - 1e-9
    assert violations(list(plan.footsteps), FootstepLimits()) == []
    with pytest.raises(PlanningError, match="goal"):
        plan_footsteps(grid, (-0.5, 0.0), (0.0, 0.0), clearance=0.15)
