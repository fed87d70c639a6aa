"""The depth frame and the capture volume in the 3D viewport (thesis figure 6.2).

An empty, "MotionNet Depth Camera", stands for the sensor: its local axes are the camera frame
of handnet (OpenCV: x right, y down, z forward), so the depth mesh and the capture cube are its
children with coordinates straight from handnet, and the user can move the whole rig. The empty
sits 1.5 m behind the world origin looking along +y, upright (camera y down is world -z).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import bpy
import numpy as np
from mathutils import Vector

from .session import STATE, capture_volume, handnet, preprocess_config

if TYPE_CHECKING:
    from ...handnet.camera import DepthFrame

COLLECTION = "MotionNet Kinect"
CAMERA_OBJECT = "MotionNet Depth Camera"
MESH_OBJECT = "MotionNet Depth"
CUBE_OBJECT = "MotionNet Capture Volume"
HAND_ATTRIBUTE = "hand"  # boolean per vertex: inside the segmentation
COLOUR_ATTRIBUTE = "hand_colour"
HAND_COLOUR = (1.0, 0.45, 0.1, 1.0)
BACKGROUND_COLOUR = (0.6, 0.6, 0.6, 1.0)
CAMERA_LOCATION = (0.0, -1.5, 1.0)
CAMERA_ROTATION = (-math.pi / 2, 0.0, 0.0)  # camera (x, y, z) -> world (x, z, -y)
# a unit cube's corners and edges, in the order of handnet.mesh.volume_corners / CUBE_EDGES
CUBE_CORNERS = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
CUBE_EDGES = ((0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5),
              (2, 6), (3, 7))


def _collection(scene: bpy.types.Scene) -> bpy.types.Collection:
    collection = bpy.data.collections.get(COLLECTION)
    if collection is None:
        collection = bpy.data.collections.new(COLLECTION)
    if collection.name not in scene.collection.children:
        scene.collection.children.link(collection)
    return collection


def _object(scene: bpy.types.Scene, name: str, data: bpy.types.ID | None,
            parent: bpy.types.Object | None = None) -> bpy.types.Object:
    obj = bpy.data.objects.get(name)
    if obj is None:
        obj = bpy.data.objects.new(name, data)
    collection = _collection(scene)
    if obj.name not in collection.objects:
        collection.objects.link(obj)
    if parent is not None and obj.parent != parent:
        obj.parent = parent
        obj.matrix_parent_inverse.identity()
    return obj


def camera_rig(scene: bpy.types.Scene) -> bpy.types.Object:
    """The sensor empty (created on first use where the user has not put one)."""
    created = bpy.data.objects.get(CAMERA_OBJECT) is None
    rig = _object(scene, CAMERA_OBJECT, None)
    if created:
        rig.empty_display_type = "ARROWS"
        rig.empty_display_size = 0.1
        rig.location = CAMERA_LOCATION
        rig.rotation_euler = CAMERA_ROTATION
    return rig


def depth_object(scene: bpy.types.Scene) -> bpy.types.Object:
    """The mesh object showing the depth frame (a child of the sensor empty)."""
    obj = bpy.data.objects.get(MESH_OBJECT)
    mesh = obj.data if obj is not None else bpy.data.meshes.new(MESH_OBJECT)
    return _object(scene, MESH_OBJECT, mesh, camera_rig(scene))


def cube_object(scene: bpy.types.Scene) -> bpy.types.Object:
    """The capture volume as a wire cube: a unit cube scaled to the size, at the centre."""
    obj = bpy.data.objects.get(CUBE_OBJECT)
    if obj is not None:
        return _object(scene, CUBE_OBJECT, obj.data, camera_rig(scene))
    mesh = bpy.data.meshes.new(CUBE_OBJECT)
    mesh.from_pydata(CUBE_CORNERS, CUBE_EDGES, [])
    obj = _object(scene, CUBE_OBJECT, mesh, camera_rig(scene))
    obj.display_type = "WIRE"
    obj.show_in_front = True
    obj.hide_render = True
    return obj


def set_depth_mesh(obj: bpy.types.Object, vertices: np.ndarray, triangles: np.ndarray) -> None:
    """Replace the mesh's geometry with these vertices (camera frame) and triangles.

    Positions and corner vertices go through the generic attributes ("position",
    ".corner_vert"), whose foreach_set copies a matching numpy buffer at once: about three
    times faster than `vertices`/`loops`, which matters when Live shows every frame.
    """
    mesh = obj.data
    mesh.clear_geometry()
    count, faces = len(vertices), len(triangles)
    mesh.vertices.add(count)
    mesh.attributes["position"].data.foreach_set(
        "vector", np.ascontiguousarray(vertices, np.float32).ravel())
    mesh.loops.add(3 * faces)
    mesh.attributes[".corner_vert"].data.foreach_set(
        "value", np.ascontiguousarray(triangles, np.int32).ravel())
    mesh.polygons.add(faces)
    mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * faces, 3, dtype=np.int32))
    mesh.update()


def set_hand_vertices(obj: bpy.types.Object, inside: np.ndarray) -> None:
    """Mark the segmented vertices: a boolean attribute and a colour the viewport can show."""
    mesh = obj.data
    inside = np.asarray(inside, bool)
    attribute = mesh.attributes.get(HAND_ATTRIBUTE)
    if attribute is None:
        attribute = mesh.attributes.new(HAND_ATTRIBUTE, "BOOLEAN", "POINT")
    if len(mesh.vertices):
        attribute.data.foreach_set("value", inside)
    colours = mesh.color_attributes.get(COLOUR_ATTRIBUTE)
    if colours is None:
        colours = mesh.color_attributes.new(COLOUR_ATTRIBUTE, "BYTE_COLOR", "POINT")
    mesh.color_attributes.active_color = colours
    if len(mesh.vertices):
        rgba = np.where(inside[:, None], HAND_COLOUR, BACKGROUND_COLOUR).astype(np.float32)
        colours.data.foreach_set("color", rgba.ravel())
    mesh.update()


def hand_vertices(obj: bpy.types.Object) -> np.ndarray:
    """The segmentation mark of every vertex (bool array)."""
    mesh = obj.data
    attribute = mesh.attributes.get(HAND_ATTRIBUTE)
    values = np.zeros(len(mesh.vertices), bool)
    if attribute is not None and len(values):
        attribute.data.foreach_get("value", values)
    return values


def mesh_arrays(obj: bpy.types.Object) -> tuple[np.ndarray, np.ndarray]:
    """The mesh's vertices (n, 3) and triangles (m, 3), read back with foreach_get."""
    mesh = obj.data
    vertices = np.empty(3 * len(mesh.vertices), np.float32)
    mesh.vertices.foreach_get("co", vertices)
    loops = np.empty(len(mesh.loops), np.int32)
    mesh.loops.foreach_get("vertex_index", loops)
    return vertices.reshape(-1, 3), loops.reshape(-1, 3)


def place_cube(obj: bpy.types.Object, center: Sequence[float], size: float) -> None:
    obj.location = tuple(float(c) for c in center)
    obj.scale = (float(size),) * 3


def pick_on_mesh(obj: bpy.types.Object, origin_world: Sequence[float],
                 direction_world: Sequence[float], depsgraph: bpy.types.Depsgraph
                 ) -> tuple[float, ...] | None:
    """Where a world-space ray first hits the depth mesh, in camera coordinates, or None."""
    inverse = obj.matrix_world.inverted()
    origin = inverse @ Vector(origin_world)
    direction = (inverse.to_3x3() @ Vector(direction_world)).normalized()
    hit, location, _, _ = obj.ray_cast(origin, direction, depsgraph=depsgraph)
    return tuple(location) if hit else None


def show_pixels(name: str, grey: np.ndarray) -> bpy.types.Image:
    """A float image in 0..1 (rows top-down) as the Image datablock `name` (packed in memory)."""
    height, width = grey.shape
    image = bpy.data.images.get(name)
    if image is None or tuple(image.size) != (width, height):
        if image is not None:
            bpy.data.images.remove(image)
        image = bpy.data.images.new(name, width, height, float_buffer=True)
    rgba = np.ones((height, width, 4), np.float32)
    rgba[..., :3] = np.clip(grey, 0.0, 1.0)[::-1, :, None]  # Blender's rows go bottom-up
    image.pixels.foreach_set(rgba.ravel())
    image.update()
    image.preview_ensure().reload()  # the panel draws the preview
    return image


# -- the frame on display -------------------------------------------------------------------
HAND_IMAGE = "MotionNet Hand Image"


def segment_frame(scene: bpy.types.Scene, image: np.ndarray | None = None) -> int:
    """Segment the frame on display in the capture volume: mark the hand on the mesh, show
    the network's N x N image (`image` when Live has made it already); returns the number of
    hand points (0: none)."""
    settings = scene.motionnet_handnet
    frame = STATE.frame
    if frame is None:
        settings.hand_points = 0
        return 0
    preprocess = handnet("preprocess")
    errors = handnet("errors")
    obj = depth_object(scene)
    volume, config = capture_volume(settings), preprocess_config(settings)
    try:
        if image is None:
            hand = preprocess.preprocess(frame, volume, config)
            segmentation, image = hand.segmentation, hand.image
        else:
            segmentation = preprocess.segment(frame, volume, config)
    except (errors.SegmentationError, ValueError) as error:
        settings.hand_points = 0
        settings.segmentation = str(error)
        if STATE.vertex_pixels is not None and len(obj.data.vertices) == len(
                STATE.vertex_pixels):
            set_hand_vertices(obj, np.zeros(len(STATE.vertex_pixels), bool))
        return 0
    pixels = STATE.vertex_pixels
    if pixels is not None and len(obj.data.vertices) == len(pixels):
        set_hand_vertices(obj, segmentation.mask[pixels[:, 1], pixels[:, 0]])
    settings.hand_points = len(segmentation.points)
    extent = segmentation.extent()
    settings.segmentation = (f"{settings.hand_points} hand points, {extent[0] * 100:.0f} x "
                             f"{extent[1] * 100:.0f} cm")
    show_pixels(HAND_IMAGE, image)
    return settings.hand_points


def show_frame(scene: bpy.types.Scene, frame: DepthFrame) -> tuple[int, int]:
    """Show a frame as the depth mesh (every `mesh_step`-th pixel); returns its counts."""
    settings = scene.motionnet_handnet
    vertices, triangles = handnet("mesh").depth_mesh(frame, settings.mesh_step)
    obj = depth_object(scene)
    set_depth_mesh(obj, vertices, triangles)
    intr = frame.intrinsics
    pixels = np.rint(intr.project(vertices)).astype(np.intp) if len(vertices) else \
        np.zeros((0, 2), np.intp)
    pixels[:, 0] = np.clip(pixels[:, 0], 0, intr.width - 1)
    pixels[:, 1] = np.clip(pixels[:, 1], 0, intr.height - 1)
    STATE.frame, STATE.vertex_pixels = frame, pixels
    place_cube(cube_object(scene), settings.volume_center, settings.volume_size)
    return len(vertices), len(triangles)
