"""Footstep planning over the scene (thesis 5.2): obstacle objects rasterised into
`robot.grid.OccupancyGrid`, a plan from the character to a goal with `robot.planner`, and the
plan drawn as a path polyline and one footprint per footstep in the "Footsteps" collection.

Each obstacle becomes the rectangle on the ground that covers its bounding box, aligned with the
object's heading (its x axis projected on the ground), so a rotated box is rasterised as itself
and anything tilted conservatively. Drawing replaces the previous drawing only once a plan exists:
a failed plan raises before anything in the scene is touched.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import bpy
import numpy as np

from ...physics.character import Character
from ...robot.errors import PlanningError
from ...robot.footsteps import FootstepLimits
from ...robot.grid import OccupancyGrid
from ...robot.planner import FootstepPlan, plan_footsteps
from ..character.armature import character_of
from ..errors import MotionNetError
from .session import body_offsets

if TYPE_CHECKING:
    from .panels import MotionNetRobotScene

COLLECTION = "Footsteps"
PATH_NAME = "Footstep Path"
SIDE_COLOURS = {"left": (0.15, 0.35, 0.9, 1.0), "right": (0.9, 0.2, 0.15, 1.0)}
GEOMETRY_TYPES = {"MESH", "CURVE", "SURFACE", "META", "FONT", "VOLUME", "POINTCLOUD",
                  "CURVES"}
MAX_CELLS = 4_000_000
LIFT = 0.002  # m above the ground, so the drawing does not z-fight with a floor

Box = tuple[tuple[float, float], float, tuple[float, float]]


@dataclass(frozen=True)
class ScenePlan:
    """A plan and where it came from: the grid, start and goal (world metres)."""

    plan: FootstepPlan
    grid: OccupancyGrid
    start: tuple[float, float]
    start_yaw: float
    goal: tuple[float, float]
    obstacles: tuple[str, ...]

    @property
    def steps(self) -> int:
        """Steps taken: every footprint after the initial stance (two feet)."""
        return max(0, len(self.plan.footsteps) - 2)


def obstacle_box(obj: bpy.types.Object) -> Box:
    """The ground rectangle ((x, y), yaw, (half_x, half_y)) covering an object's bounding box."""
    matrix = np.array(obj.matrix_world, dtype=np.float64)
    corners = np.array([matrix @ (*corner, 1.0) for corner in obj.bound_box])[:, :2]
    yaw = math.atan2(matrix[1, 0], matrix[0, 0])
    if abs(matrix[0, 0]) < 1e-12 and abs(matrix[1, 0]) < 1e-12:  # x axis points straight up
        yaw = 0.0
    c, s = math.cos(yaw), math.sin(yaw)
    along = corners @ np.array([c, s])
    across = corners @ np.array([-s, c])
    mid_along = (along.max() + along.min()) / 2
    mid_across = (across.max() + across.min()) / 2
    centre = (mid_along * c - mid_across * s, mid_along * s + mid_across * c)
    half = ((along.max() - along.min()) / 2, (across.max() - across.min()) / 2)
    return (float(centre[0]), float(centre[1])), yaw, (float(half[0]), float(half[1]))


def obstacle_objects(scene: bpy.types.Scene, settings: MotionNetRobotScene,
                     character: bpy.types.Object) -> list[bpy.types.Object]:
    """The obstacles: objects marked as obstacles, or the chosen collection's objects; never the
    character, its proxies, the goal or the footstep drawing."""
    if settings.obstacle_source == "COLLECTION":
        if settings.obstacle_collection is None:

            raise MotionNetError("choose the obstacle collection in the Footsteps panel")
        candidates = list(settings.obstacle_collection.all_objects)
    else:
        candidates = [obj for obj in scene.objects if obj.motionnet_robot.is_obstacle]
    drawing = bpy_collection_objects(COLLECTION)
    excluded = {character, settings.goal} | set(character.children_recursive) | drawing
    return [obj for obj in candidates if obj not in excluded and obj.type in GEOMETRY_TYPES]


def bpy_collection_objects(name: str) -> set[bpy.types.Object]:
    collection = bpy.data.collections.get(name)
    return set(collection.all_objects) if collection is not None else set()


def character_start(obj: bpy.types.Object,
                    character: Character) -> tuple[tuple[float, float], float]:
    """The root body's ground position and heading (its body x axis) in world space."""

    root = character.root.name
    bone = obj.pose.bones[root]
    world = np.array(obj.matrix_world, dtype=np.float64)
    head = world @ np.array([*bone.head, 1.0])
    bone_rotation = world[:3, :3] @ np.array(bone.matrix, dtype=np.float64)[:3, :3]
    offset = body_offsets(obj, character).get(root, np.eye(3))
    forward = (bone_rotation @ offset.T)[:, 0]
    return (float(head[0]), float(head[1])), math.atan2(forward[1], forward[0])


def goal_point(scene: bpy.types.Scene, settings: MotionNetRobotScene) -> tuple[float, float]:
    if settings.goal_source == "EMPTY":
        if settings.goal is None:
            raise MotionNetError("choose the goal Empty in the Footsteps panel (or use the "
                                 "3D cursor)")
        location = settings.goal.matrix_world.translation
    else:
        location = scene.cursor.location
    return float(location[0]), float(location[1])


def grid_bounds(points: Sequence[tuple[float, float]], boxes: list[Box],
                margin: float) -> tuple[float, float, float, float]:
    """The rectangle holding the points and every box, grown by `margin`."""
    xs = [p[0] for p in points]
    ys = [p[1] for p in points]
    for (x, y), yaw, (hx, hy) in boxes:
        ex = hx * abs(math.cos(yaw)) + hy * abs(math.sin(yaw))
        ey = hx * abs(math.sin(yaw)) + hy * abs(math.cos(yaw))
        xs += [x - ex, x + ex]
        ys += [y - ey, y + ey]
    return min(xs) - margin, min(ys) - margin, max(xs) + margin, max(ys) + margin


def plan_scene(scene: bpy.types.Scene, settings: MotionNetRobotScene,
               character_obj: bpy.types.Object) -> ScenePlan:
    """Plan from the character to the goal over the scene's obstacles. Raises PlanningError
    (no path, start or goal blocked), MotionNetError (missing goal or collection) or
    CharacterError; touches nothing."""

    character = character_of(character_obj)
    start, yaw = character_start(character_obj, character)
    goal = goal_point(scene, settings)
    obstacles = obstacle_objects(scene, settings, character_obj)
    boxes = [obstacle_box(obj) for obj in obstacles]
    resolution = settings.resolution
    bounds = grid_bounds([start, goal], boxes, settings.margin + settings.clearance)
    cells = math.ceil((bounds[2] - bounds[0]) / resolution) * math.ceil(
        (bounds[3] - bounds[1]) / resolution)
    if cells > MAX_CELLS:
        raise PlanningError(f"the grid would have {cells} cells (over {MAX_CELLS}): choose a "
                            f"coarser resolution than {resolution} m")
    grid = OccupancyGrid.from_boxes(boxes, bounds, resolution)
    limits = FootstepLimits(max_step_length=settings.max_step_length,
                            step_width=settings.step_width,
                            width_tolerance=settings.width_tolerance,
                            max_turn=settings.max_turn)
    plan = plan_footsteps(grid, start, goal, settings.clearance, limits, start_yaw=yaw)
    return ScenePlan(plan, grid, start, yaw, goal, tuple(obj.name for obj in obstacles))


# -- drawing ----------------------------------------------------------------------------------
def _material(side: str) -> bpy.types.Material:
    name = f"MotionNet Footstep {side}"
    material = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    material.diffuse_color = SIDE_COLOURS[side]
    return material


def _footprint_mesh(side: str, length: float, width: float) -> bpy.types.Mesh:
    mesh = bpy.data.meshes.new(f"Footprint {side}")
    hx, hy = length / 2, width / 2
    mesh.from_pydata([(-hx, -hy, 0.0), (hx, -hy, 0.0), (hx, hy, 0.0), (-hx, hy, 0.0)], [],
                     [(0, 1, 2, 3)])
    mesh.materials.append(_material(side))
    mesh.update()
    return mesh


def clear_drawing(collection: bpy.types.Collection) -> None:
    """Remove the previous drawing's objects, and their meshes once nothing else uses them."""

    for obj in list(collection.objects):
        data = obj.data
        bpy.data.objects.remove(obj)
        if data is not None and data.users == 0 and isinstance(data, bpy.types.Mesh):
            bpy.data.meshes.remove(data)


def draw_plan(scene: bpy.types.Scene, scene_plan: ScenePlan, ground_z: float, foot_length: float,
              foot_width: float) -> tuple[bpy.types.Object, list[bpy.types.Object]]:
    """The plan as objects in the "Footsteps" collection, replacing what was there: the path
    (a mesh polyline) and one footprint (a plane, named and coloured by side) per footstep."""

    collection = bpy.data.collections.get(COLLECTION)
    if collection is None:
        collection = bpy.data.collections.new(COLLECTION)
    if collection.name not in scene.collection.children:
        scene.collection.children.link(collection)
    clear_drawing(collection)
    z = ground_z + LIFT
    plan = scene_plan.plan
    mesh = bpy.data.meshes.new(PATH_NAME)
    mesh.from_pydata([(x, y, z) for x, y in plan.path],
                     [(i, i + 1) for i in range(len(plan.path) - 1)], [])
    mesh.update()
    path = bpy.data.objects.new(PATH_NAME, mesh)
    path["motionnet_path_length"] = plan.length
    collection.objects.link(path)
    meshes = {side: _footprint_mesh(side, foot_length, foot_width) for side in SIDE_COLOURS}
    footprints = []
    for index, step in enumerate(plan.footsteps):
        obj = bpy.data.objects.new(f"Footstep {index:03d} {step.side}", meshes[step.side])
        obj.location = (step.x, step.y, z)
        obj.rotation_euler = (0.0, 0.0, step.yaw)
        obj.color = SIDE_COLOURS[step.side]
        obj["motionnet_footstep"] = index
        obj["side"] = step.side
        collection.objects.link(obj)
        footprints.append(obj)
    return path, footprints
