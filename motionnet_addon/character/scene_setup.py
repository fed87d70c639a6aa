"""A scene to simulate in: ground, light, and a camera the character stands in front of.

A new scene keeps the animator's frame rate (the scene it is made from, 24, 25, 29.97, 30 or
60 fps alike): the simulation keeps its own rates (1200 Hz physics, 60 Hz ticks), trajectories
are read in the scene's frames and takes are keyed at its rate.
"""

from __future__ import annotations

import bmesh
import bpy
import numpy as np
from mathutils import Matrix, Vector

from ...physics.character import Character
from ...physics.frames import rest_frames

FPS = 60  # when there is no scene to take the rate from
SECONDS = 10.0  # the frame range of a new scene
GROUND_SIZE = 40.0


def new_scene(name: str = "MotionNet", like: bpy.types.Scene | None = None,
              fps: tuple[int, float] | None = None) -> bpy.types.Scene:
    """A new scene at the frame rate of `like` (a scene), or `fps` as Blender's (fps, fps_base)
    pair, or 60 fps when neither is given; its frame range is 10 s at that rate."""
    scene = bpy.data.scenes.new(name)
    if fps is None:
        fps = (like.render.fps, like.render.fps_base) if like is not None else (FPS, 1.0)
    scene.render.fps, scene.render.fps_base = fps
    rate = scene.render.fps / scene.render.fps_base
    scene.frame_start, scene.frame_end = 1, 1 + int(round(SECONDS * rate))
    scene.unit_settings.system = "METRIC"
    world = bpy.data.worlds.new(name)
    world.color = (0.05, 0.06, 0.08)
    scene.world = world
    _add_ground(scene)
    _add_light(scene)
    return scene


def _add_ground(scene: bpy.types.Scene) -> None:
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
        # 1 m checks (object coordinates are metres): a render shows the ground moving under a
        # walker the camera follows
        checker = tree.nodes.new("ShaderNodeTexChecker")
        checker.inputs["Scale"].default_value = 1.0
        checker.inputs["Color1"].default_value = (0.55, 0.6, 0.65, 1.0)
        checker.inputs["Color2"].default_value = (0.4, 0.44, 0.48, 1.0)
        coordinates = tree.nodes.new("ShaderNodeTexCoord")
        tree.links.new(coordinates.outputs["Object"], checker.inputs["Vector"])
        tree.links.new(checker.outputs["Color"], principled.inputs["Base Color"])
    mesh.materials.append(material)
    ground = bpy.data.objects.new("Ground", mesh)
    scene.collection.objects.link(ground)


def _add_light(scene: bpy.types.Scene) -> None:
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


def add_camera(scene: bpy.types.Scene, character: Character,
               distance: float = 4.5) -> bpy.types.Object:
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


FOLLOW_NAME = "Camera Follow"


def follow_character(scene: bpy.types.Scene, character_obj: bpy.types.Object,
                     bone: str = "") -> bpy.types.Object | None:
    """Make the scene's camera travel with the character over the ground, for renders of takes
    that walk away from where the camera was put (the walk covers ~10 m in the demo).

    An Empty copies the root bone's (pelvis') world x/y with a Copy Location constraint and the
    camera is parented to it, so the camera keeps its view direction and height and frames the
    character as it did at the rest pose in every frame of a baked take. A second call reuses
    the Empty. Returns the Empty, or None when the scene has no camera."""
    camera = scene.camera
    if camera is None:
        return None
    bones = character_obj.data.bones
    bone = bone or next((b.name for b in bones if b.parent is None), "")
    if bone not in bones:
        raise KeyError(f"{character_obj.name} has no bone '{bone}' for the camera to follow")
    rig = camera.parent
    if rig is None or not rig.name.startswith(FOLLOW_NAME):
        rig = bpy.data.objects.new(FOLLOW_NAME, None)
        rig.empty_display_type = "PLAIN_AXES"
        scene.collection.objects.link(rig)
        rest = character_obj.matrix_world @ bones[bone].head_local
        world = camera.matrix_world.copy()
        camera.parent = rig
        camera.matrix_parent_inverse.identity()
        # the rig stands at the bone's x/y: the camera keeps its offset from the rest pose
        camera.matrix_world = Matrix.Translation((-rest.x, -rest.y, 0.0)) @ world
    constraint = rig.constraints.get("Follow") or rig.constraints.new("COPY_LOCATION")
    constraint.name = "Follow"
    constraint.target = character_obj
    constraint.subtarget = bone
    constraint.use_x = constraint.use_y = True
    constraint.use_z = False  # the camera keeps its height over the ground
    return rig


def show(scene: bpy.types.Scene) -> None:
    """Make `scene` the window's scene where there is a window."""
    window = getattr(bpy.context, "window", None)
    if window is not None:
        window.scene = scene
