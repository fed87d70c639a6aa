"""The character as an armature: one bone per physics body, box proxies on the bones, and the
pose write-back that makes the armature match the MuJoCo bodies after each tick.

MuJoCo's world is the armature's object space (z up, x forward), so moving the armature object
moves the whole simulated world with it. A bone's head sits at its body's frame origin and it
points along the limb, so its rest orientation differs from the body frame by a fixed rotation
(`PoseWriter.offsets`): the write-back keeps bone orientation = body orientation x offset.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import bmesh
import bpy
import numpy as np
from mathutils import Matrix

from ...physics import character_json
from ...physics.character import Body, Character, Geom
from ...physics.errors import ModelError
from ...physics.frames import rest_frames
from ...physics.rotation import matrix_to_quat, quat_to_matrix
from ..errors import CharacterError
from . import joint_gains

if TYPE_CHECKING:  # it imports MuJoCo, which the add-on loads on first use (loader.load)
    from ...physics.simulation import Simulation

MIN_BONE_LENGTH = 0.03  # m: Blender removes zero-length bones; short ones are hard to pick
PROXY_COLOURS = {"body": (0.8, 0.6, 0.45, 1.0), "foot": (0.3, 0.35, 0.5, 1.0)}


def _bone_vector(character: Character, body: Body, rotation: np.ndarray) -> np.ndarray:
    """World vector from a body's origin to its bone's tail: toward the child that continues
    the body's geometry, else across the body's own geometry."""
    centre = np.asarray(body.geoms[0].pos, dtype=np.float64) if body.geoms else np.zeros(3)
    children = character.children(body.name)
    if children:
        def alignment(child: Body) -> float:
            offset = np.asarray(child.pos, dtype=np.float64)
            length = np.linalg.norm(offset)
            if length < 1e-9 or np.linalg.norm(centre) < 1e-9:
                return length
            return float(offset @ centre) / (length * np.linalg.norm(centre))

        vector = np.asarray(max(children, key=alignment).pos, dtype=np.float64)
        if np.linalg.norm(vector) >= MIN_BONE_LENGTH:
            return rotation @ vector
    if np.linalg.norm(centre) > 1e-3:
        return rotation @ (2.0 * centre)
    size = max(body.geoms[0].size) if body.geoms else 0.05
    return rotation @ np.array([0.0, 0.0, max(2.0 * size, MIN_BONE_LENGTH)])


# -- building -----------------------------------------------------------------------------------
def build_armature(character: Character, scene: bpy.types.Scene, name: str = "",
                   source: str = "") -> bpy.types.Object:
    """An armature object in `scene` for `character`, with a box proxy mesh on every geom.

    The armature carries the character description (`object.motionnet.character_json`), so a
    simulation needs nothing else from it; setting it builds the joint gains list from it
    (`props.py`).
    """
    name = name or character.name
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    scene.collection.objects.link(obj)
    view_layer = scene.view_layers[0]
    frames = rest_frames(character)
    view_layer.objects.active = obj
    with bpy.context.temp_override(scene=scene, view_layer=view_layer, active_object=obj,
                                   object=obj, edit_object=obj):
        bpy.ops.object.mode_set(mode="EDIT")
        try:
            for body in character.bodies:
                position, rotation = frames[body.name]
                bone = data.edit_bones.new(body.name)
                if bone.name != body.name:
                    raise CharacterError(f"body name '{body.name}' cannot be a bone name "
                                         f"(at most 63 bytes)")
                vector = _bone_vector(character, body, rotation)
                if np.linalg.norm(vector) < MIN_BONE_LENGTH:
                    vector = vector / max(np.linalg.norm(vector), 1e-9) * MIN_BONE_LENGTH
                bone.head = tuple(position)
                bone.tail = tuple(position + vector)
                direction = vector / np.linalg.norm(vector)
                roll_axis = rotation[:, 0] if abs(rotation[:, 0] @ direction) < 0.9 \
                    else rotation[:, 2]
                bone.align_roll(tuple(roll_axis))
                bone.use_connect = False
                if body.parent is not None:
                    bone.parent = data.edit_bones[body.parent]
        finally:
            bpy.ops.object.mode_set(mode="OBJECT")
    for pose_bone in obj.pose.bones:
        pose_bone.rotation_mode = "QUATERNION"
    obj.motionnet.is_character = True
    obj.motionnet.character_json = character_json.dumps(character)
    obj.motionnet.source = source or character.source
    data.display_type = "STICK"
    obj.show_in_front = True
    _add_proxies(character, obj, scene, frames)
    return obj


def _proxy_material(kind: str) -> bpy.types.Material:
    name = f"MotionNet {kind}"
    material = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    material.diffuse_color = PROXY_COLOURS[kind]
    tree = material.node_tree
    principled = tree.nodes.get("Principled BSDF") if tree is not None else None
    if principled is not None:
        principled.inputs["Base Color"].default_value = PROXY_COLOURS[kind]
    return material


def _geom_mesh(geom: Geom, name: str) -> bpy.types.Mesh:
    """A mesh of a geom's shape in its own frame: box, capsule (along z) or sphere."""

    mesh = bpy.data.meshes.new(name)
    work = bmesh.new()
    size = geom.size
    if geom.shape == "box":
        bmesh.ops.create_cube(work, size=2.0, matrix=Matrix.Diagonal((*size, 1.0)))
    elif geom.shape == "sphere":
        bmesh.ops.create_uvsphere(work, u_segments=16, v_segments=8, radius=size[0])
    else:  # capsule: a sphere split at its equator and pulled apart by the half length
        bmesh.ops.create_uvsphere(work, u_segments=16, v_segments=9, radius=size[0])
        for vertex in work.verts:
            vertex.co.z += size[1] if vertex.co.z > 1e-6 else -size[1] if vertex.co.z < -1e-6 \
                else 0.0
    work.to_mesh(mesh)
    work.free()
    return mesh


def _add_proxies(character: Character, obj: bpy.types.Object, scene: bpy.types.Scene,
                 frames: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """The collision proxies of thesis figure 3.5, each parented to its body's bone."""
    for body in character.bodies:
        bone = obj.data.bones[body.name]
        bone_end = np.array(bone.matrix_local) @ _translation((0.0, bone.length, 0.0))
        position, rotation = frames[body.name]
        for index, geom in enumerate(body.geoms):
            name = geom.name or f"{body.name}_geom{index}"
            proxy = bpy.data.objects.new(name, _geom_mesh(geom, name))
            proxy.data.materials.append(_proxy_material("foot" if body.is_foot else "body"))
            scene.collection.objects.link(proxy)
            world = np.eye(4)
            world[:3, :3] = rotation @ quat_to_matrix(geom.quat, normalize=True)
            world[:3, 3] = position + rotation @ np.asarray(geom.pos, dtype=np.float64)
            proxy.parent = obj
            proxy.parent_type = "BONE"
            proxy.parent_bone = body.name
            proxy.matrix_parent_inverse = Matrix.Identity(4)
            proxy.matrix_basis = Matrix((np.linalg.inv(bone_end) @ world).tolist())
            proxy["motionnet_geom"] = f"{body.name}/{index}"


def _translation(vector: tuple[float, float, float]) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, 3] = vector
    return matrix


def character_of(obj: bpy.types.Object | None) -> Character:
    """The physics character an armature carries, with the gains of its joint list (what
    every run, bake and command-line take simulates); CharacterError if it carries none."""
    if obj is None or obj.type != "ARMATURE" or not obj.motionnet.is_character:
        raise CharacterError(f"'{getattr(obj, 'name', None)}' is not a MotionNet character; "
                             f"add one with Add > MotionNet Humanoid or File > Import > MJCF")
    try:
        character = character_json.loads(obj.motionnet.character_json)
    except (ModelError, ValueError, KeyError, TypeError) as error:
        raise CharacterError(f"'{obj.name}': its character description cannot be read: "
                             f"{error}") from None
    try:
        return joint_gains.with_gains(obj, character)
    except ModelError as error:
        raise CharacterError(f"'{obj.name}': its joint gains are not valid: {error}") from None


# -- pose write-back ----------------------------------------------------------------------------
class PoseWriter:
    """Writes MuJoCo body poses into the armature's pose bones (location + quaternion).

    `compute` is pure numpy (what a bake records); `write` applies it with foreach_set.
    Bones with no body (added by the user) keep their pose.
    """

    def __init__(self, obj: bpy.types.Object, character: Character,
                 body_ids: dict[str, int]) -> None:
        self.obj = obj
        bones = list(obj.pose.bones)
        names = [b.name for b in bones]
        missing = [body.name for body in character.bodies if body.name not in names]
        if missing:
            raise CharacterError(f"armature '{obj.name}' has no bones for bodies "
                                 f"{', '.join(missing)}")
        frames = rest_frames(character)
        index = {body.name: i for i, body in enumerate(character.bodies)}
        self.bone_indices = np.array([names.index(b.name) for b in character.bodies])
        self.body_ids = np.array([body_ids[b.name] for b in character.bodies])
        self.parents = np.array([-1 if b.parent is None else index[b.parent]
                                 for b in character.bodies])
        rest = np.array([np.array(obj.data.bones[b.name].matrix_local)
                         for b in character.bodies], dtype=np.float64)
        body_r = np.array([frames[b.name][1] for b in character.bodies])
        body_p = np.array([frames[b.name][0] for b in character.bodies])
        self.offsets = np.einsum("nji,njk->nik", body_r, rest[:, :3, :3])
        self.heads = np.einsum("nji,nj->ni", body_r, rest[:, :3, 3] - body_p)
        inverse_rest = np.linalg.inv(rest)
        relative = rest.copy()
        children = self.parents >= 0
        relative[children] = inverse_rest[self.parents[children]] @ rest[children]
        self._inverse_relative = np.linalg.inv(relative)  # rest itself for the root
        count = len(bones)
        self._location = np.zeros(3 * count, np.float32)
        self._rotation = np.zeros(4 * count, np.float32)
        obj.pose.bones.foreach_get("location", self._location)
        for bone in bones:
            bone.rotation_mode = "QUATERNION"
        obj.pose.bones.foreach_get("rotation_quaternion", self._rotation)
        self._previous: np.ndarray | None = None

    def pose_matrices(self, xpos: np.ndarray, xquat: np.ndarray) -> np.ndarray:
        """(n, 4, 4) armature-space bone matrices for MuJoCo's body positions/quaternions."""
        rotation = quat_to_matrix(xquat[self.body_ids], normalize=True)
        matrices = np.zeros((len(self.body_ids), 4, 4))
        matrices[:, :3, :3] = rotation @ self.offsets
        matrices[:, :3, 3] = xpos[self.body_ids] + np.einsum("nij,nj->ni", rotation, self.heads)
        matrices[:, 3, 3] = 1.0
        return matrices

    def compute(self, xpos: np.ndarray, xquat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(locations (n, 3), quaternions (n, 4)) of the bones' basis, in body order.

        Quaternions keep the hemisphere of the previous call, so sampled keys interpolate.
        """
        pose = self.pose_matrices(xpos, xquat)
        parent_pose = np.where((self.parents >= 0)[:, None, None],
                               pose[np.maximum(self.parents, 0)], np.eye(4))
        basis = self._inverse_relative @ np.linalg.inv(parent_pose) @ pose
        quats = matrix_to_quat(basis[:, :3, :3])
        if self._previous is not None:
            flip = np.einsum("ni,ni->n", quats, self._previous) < 0
            quats[flip] *= -1.0
        self._previous = quats
        return basis[:, :3, 3].copy(), quats

    def compute_many(self, positions: np.ndarray, rotations: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        """`compute` for a whole recording at once: (T, n, 3) body positions and (T, n, 4)
        body quaternions in body order give (T, n, 3) locations and (T, n, 4) quaternions.

        One batched computation instead of one per tick is what keeps baking cheap next to
        simulating; quaternions keep one hemisphere along time so keys interpolate.
        """
        steps, count = positions.shape[:2]
        rotation = quat_to_matrix(rotations.reshape(-1, 4), normalize=True).reshape(
            steps, count, 3, 3)
        pose = np.zeros((steps, count, 4, 4))
        pose[..., :3, :3] = rotation @ self.offsets
        pose[..., :3, 3] = positions + np.einsum("tnij,nj->tni", rotation, self.heads)
        pose[..., 3, 3] = 1.0
        has_parent = (self.parents >= 0)[None, :, None, None]
        parent_pose = np.where(has_parent, pose[:, np.maximum(self.parents, 0)], np.eye(4))
        basis = self._inverse_relative @ np.linalg.inv(parent_pose) @ pose
        quats = matrix_to_quat(basis[..., :3, :3].reshape(-1, 3, 3)).reshape(steps, count, 4)
        previous = self._previous
        for step in range(steps):
            if previous is not None:
                flip = np.einsum("ni,ni->n", quats[step], previous) < 0
                quats[step][flip] *= -1.0
            previous = quats[step]
        self._previous = None if previous is None else previous.copy()
        return basis[..., :3, 3].copy(), quats

    def apply(self, locations: np.ndarray, quats: np.ndarray) -> None:
        location = self._location.reshape(-1, 3)
        rotation = self._rotation.reshape(-1, 4)
        location[self.bone_indices] = locations
        rotation[self.bone_indices] = quats
        self.obj.pose.bones.foreach_set("location", self._location)
        self.obj.pose.bones.foreach_set("rotation_quaternion", self._rotation)
        self.obj.update_tag()

    def write(self, sim: Simulation) -> tuple[np.ndarray, np.ndarray]:
        """Pose the armature like `sim`'s bodies; returns what `compute` gave."""
        locations, quats = self.compute(sim.data.xpos, sim.data.xquat)
        self.apply(locations, quats)
        return locations, quats


class PoseBackup:
    """The pose bones' transforms and rotation modes, to put back after a cancelled run."""

    FIELDS = (("location", 3), ("rotation_quaternion", 4), ("rotation_euler", 3),
              ("rotation_axis_angle", 4), ("scale", 3))

    def __init__(self, obj: bpy.types.Object) -> None:
        self.obj = obj
        bones = obj.pose.bones
        self.modes = [bone.rotation_mode for bone in bones]
        self.values: dict[str, np.ndarray] = {}
        for name, width in self.FIELDS:
            buffer = np.zeros(width * len(bones), np.float32)
            bones.foreach_get(name, buffer)
            self.values[name] = buffer

    def restore(self) -> None:
        bones = self.obj.pose.bones
        for bone, mode in zip(bones, self.modes, strict=True):
            bone.rotation_mode = mode
        for name, buffer in self.values.items():
            bones.foreach_set(name, buffer)
        self.obj.update_tag()
