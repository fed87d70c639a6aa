"""A scene to simulate in: 60 fps, ground, light, and a camera the character stands in front of."""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Vector

from physics.character import Character

from .armature import rest_frames

FPS = 60
GROUND_SIZE = 40.0


def new_scene(name: str = "MotionNet"):
    scene = bpy.data.scenes.new(name)
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    scene.frame_start, scene.frame_end = 1, 10 * FPS
    scene.unit_settings.system = "METRIC"
    world = bpy.data.worlds.new(name)
    world.color = (0.05, 0.06, 0.08)
    scene.world = world
    _add_ground(scene)
    _add_light(scene)
    return scene


def _add_ground(scene) -> None:
    import bmesh

    mesh = bpy.data.meshes.new("Ground")
    work = bmesh.new()
    bmesh.ops.create_grid(work, x_segments=1, y_segments=1, size=GROUND_SIZE / 2)
    work.to_mesh(mesh)
    work.free()
    material = bpy.data.materials.new("MotionNet ground")
    material.diffuse_color = (0.55, 0.6, 0.65, 1.0)
    tree = material.node_tree
    principled = tree.nodes.get("Principled BSDF") if tree is not None else None
    if principled is not None:
        principled.inputs["Base Color"].default_value = (0.55, 0.6, 0.65, 1.0)
    mesh.materials.append(material)
    ground = bpy.data.objects.new("Ground", mesh)
    scene.collection.objects.link(ground)


def _add_light(scene) -> None:
    light = bpy.data.lights.new("Sun", "SUN")
    light.energy = 3.0
    sun = bpy.data.objects.new("Sun", light)
    sun.rotation_euler = (0.7, 0.2, 0.9)
    scene.collection.objects.link(sun)


def character_height(character: Character) -> float:
    frames = rest_frames(character)
    top = 0.0
    for body in character.bodies:
        position, rotation = frames[body.name]
        for geom in body.geoms:
            top = max(top, float((position + rotation @ np.asarray(geom.pos))[2] + max(geom.size)))
    return max(top, 0.5)


def add_camera(scene, character: Character, distance: float = 4.5):
    """A camera looking at the character from the front-right, framing its full height."""
    height = character_height(character)
    data = bpy.data.cameras.new("Camera")
    data.lens = 50.0
    camera = bpy.data.objects.new("Camera", data)
    scene.collection.objects.link(camera)
    target = Vector((0.0, 0.0, 0.5 * height))
    camera.location = Vector((distance, -0.55 * distance, 0.6 * height))
    camera.rotation_mode = "QUATERNION"
    camera.rotation_quaternion = (target - camera.location).to_track_quat("-Z", "Y")
    scene.camera = camera
    return camera


def show(scene) -> None:
    """Make `scene` the window's scene where there is a window."""
    window = getattr(bpy.context, "window", None)
    if window is not None:
        window.scene = scene
