"""Footstep planning end to end: obstacles from the tracking service rasterised into a grid,
A* through cells with the clearance radius, the funnel-straightened path, and the footprints."""

from __future__ import annotations

from dataclasses import dataclass

from .astar import GridPath, astar
from .footsteps import Footstep, FootstepLimits, generate_footsteps
from .funnel import Point, path_length, straighten
from .grid import OccupancyGrid
from .tracking import TrackingClient, TrackingSnapshot


@dataclass(frozen=True)
class FootstepPlan:
    grid_path: GridPath
    path: tuple[Point, ...]          # straightened, world metres
    footsteps: tuple[Footstep, ...]  # initial stance, steps, final stance
    clearance: float

    @property
    def length(self) -> float:
        return path_length(self.path)


def plan_footsteps(grid: OccupancyGrid, start: Point, goal: Point, clearance: float = 0.0,
                   limits: FootstepLimits | None = None, start_yaw: float | None = None,
                   goal_yaw: float | None = None) -> FootstepPlan:
    """Plan from start to goal (world points) keeping `clearance` metres from obstacles."""
    limits = limits or FootstepLimits()
    traversable = grid.traversable(clearance)
    grid_path = astar(traversable, grid.cell_of(start), grid.cell_of(goal))
    path = straighten(grid, grid_path.cells, traversable)
    steps = generate_footsteps(path, limits, start_yaw, goal_yaw)
    return FootstepPlan(grid_path, tuple(path), tuple(steps), clearance)


def grid_from_snapshot(snapshot: TrackingSnapshot, bounds: tuple[float, float, float, float],
                       resolution: float) -> OccupancyGrid:
    """The tracked obstacles' boxes as an occupancy grid over bounds (x0, y0, x1, y1)."""
    boxes = [((o.pose.position[0], o.pose.position[1]), o.pose.yaw, o.half_extents[:2])
             for o in snapshot.obstacles]
    return OccupancyGrid.from_boxes(boxes, bounds, resolution)


def plan_from_tracking(client: TrackingClient, goal: Point,
                       bounds: tuple[float, float, float, float], resolution: float = 0.05,
                       clearance: float = 0.1, limits: FootstepLimits | None = None,
                       goal_yaw: float | None = None) -> FootstepPlan:
    """Ask the tracking service where the robot and the obstacles are, then plan to goal."""
    snapshot = client.snapshot()
    grid = grid_from_snapshot(snapshot, bounds, resolution)
    robot = snapshot.robot
    return plan_footsteps(grid, (robot.position[0], robot.position[1]), goal, clearance, limits,
                          start_yaw=robot.yaw, goal_yaw=goal_yaw)
