"""Motion capture for the animation module (thesis 3.5), the Blender side: BVH joint rotations
as dense SampledTrajectory nodes driving chosen joints (e.g. the arms) while the controller keeps
the rest (the legs and the balance). The clip, the retarget and the controller edit need no
Blender and live in physics/mocap.py (its docstring gives the retarget's formula).

Three steps, each usable on its own:

1. `import_bvh` runs Blender's own importer (`bpy.ops.import_anim.bvh`, quaternion rotations,
   one BVH frame per key, the scene's frame rate untouched) into a temporary armature and reads
   its rest matrices and keys into a `MocapClip` (plain numpy: world matrices per frame), then
   removes the armature again. The file's own rate comes from its `Frame Time:` line.
2. `physics.mocap.retarget` maps the clip onto a `physics.Character` through a name map (BVH
   joint -> body) and returns each driven joint's targets in the coordinates the joint-angle
   channel takes (physics.control.ControlTargets.pose): a hinge angle about its axis, a
   universal joint's two angles, a ball joint's rotation vector.
3. `physics.mocap.with_mocap` adds one SampledTrajectory + ControlOutput per joint to a
   controller `Graph`, taking those joints' `joint_angle` channels over from the nodes that
   drove them; `apply_to_tree` / `copy_with_edit` make a Blender tree so and lay the new nodes
   out, and `import_mocap` (what the operator in `operators` runs) does all of it.

Errors: what this module raises is its `MocapError` / `RetargetMapError`, MotionNetErrors (the
operators report those) and physics.mocap's errors too (so either kind catches them); the pure
module's own errors are turned into them here, with the same message and names.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import bpy
import numpy as np
from bpy_extras import anim_utils

from ...node_tree.kinds import KINDS
from ...physics import mocap as pure
from ...physics.mocap import (
    CMU_MAP,
    CMU_SCALE,
    JointTrack,
    MocapClip,
    MocapEdit,
    Retarget,
    bvh_frame_time,
    map_from_json,
)
from ...physics.mocap import FRAME_TIME_RANGE as FRAME_TIME_RANGE  # re-exported for callers
from ..character.armature import character_of
from ..errors import CharacterError, MotionNetError, blender_error_text
from ..nodes import props as node_props
from ..nodes.convert import graph_to_tree, remove_trees, tree_to_graph
from ..nodes.fcurves import scene_fps
from ..nodes.identity import node_idname, updates_suspended
from ..nodes.tree import check_tree


class MocapError(MotionNetError, pure.MocapError):
    """A BVH file, retarget map or mocap edit that cannot be used: names the joints, bodies,
    nodes or the file line involved. A MotionNetError for the operators, and a
    physics.mocap.MocapError (its `nodes` too), so code catching the pure kind catches it."""


class RetargetMapError(MocapError, pure.RetargetMapError):
    """A retarget map naming BVH joints or bodies that do not exist (all of them listed in
    `joints` and `bodies`)."""


@contextmanager
def _addon_errors() -> Iterator[None]:
    """physics.mocap's errors raised as this module's, with the same message, names and
    traceback: callers of the glue catch MotionNetError."""
    try:
        yield
    except MocapError:
        raise
    except pure.RetargetMapError as error:
        raise RetargetMapError(str(error), error.joints, error.bodies).with_traceback(
            error.__traceback__) from None
    except pure.MocapError as error:
        raise MocapError(str(error), error.nodes).with_traceback(error.__traceback__) from None


@_addon_errors()
def import_bvh(context: bpy.types.Context, filepath: str | Path, scale: float = CMU_SCALE,
               keep_armature: bool = False) -> tuple[MocapClip, bpy.types.Object | None]:
    """A `MocapClip` of a BVH file, through Blender's BVH importer and a temporary armature.

    Returns (clip, armature): the armature is None unless `keep_armature`. The selection, the
    active object and the scene's frame, rate and range are as they were; on failure nothing
    the importer made is left behind.
    """

    path = Path(bpy.path.abspath(str(filepath)))
    if not path.is_file():
        raise MocapError(f"no BVH file at '{path}'")
    if not scale > 0:
        raise MocapError(f"scale must be positive, got {scale}")
    frames, frame_time = bvh_frame_time(path)
    _ensure_bvh_importer()
    view_layer = context.view_layer
    # a view layer can list a base whose object was just removed (None) until it is rebuilt
    selected = [obj for obj in view_layer.objects if obj is not None and obj.select_get()]
    active = view_layer.objects.active
    before = set(bpy.data.objects)
    before_actions = set(bpy.data.actions)
    armature = None
    try:
        try:
            result = bpy.ops.import_anim.bvh(
                filepath=str(path), target="ARMATURE", global_scale=scale, frame_start=1,
                use_fps_scale=False, update_scene_fps=False, update_scene_duration=False,
                use_cyclic=False, rotate_mode="QUATERNION")
        except RuntimeError as error:
            raise MocapError(f"{path}: Blender's BVH importer failed: "
                             f"{blender_error_text(error)}") from None
        made = [obj for obj in bpy.data.objects if obj not in before]
        armatures = [obj for obj in made if obj.type == "ARMATURE"]
        if result != {"FINISHED"} or len(armatures) != 1:
            raise MocapError(f"{path.name}: Blender's BVH importer made no armature")
        armature = armatures[0]
        clip = clip_from_armature(armature, pure.rate_of(frame_time), path.stem,
                                  str(path))
        if clip.frame_count != frames:
            raise MocapError(f"{path.name}: the header says {frames} frames, the importer "
                             f"keyed {clip.frame_count}")
    except BaseException:
        _remove_made(before, before_actions)
        armature = None
        raise
    finally:
        for obj in view_layer.objects:
            obj.select_set(obj in selected)
        view_layer.objects.active = active
    if not keep_armature:
        _remove_made(before, before_actions)
        armature = None
    return clip, armature


def _ensure_bvh_importer() -> None:
    if not hasattr(bpy.types, "IMPORT_ANIM_OT_bvh"):
        raise MocapError("Blender's BVH importer is off: enable the add-on 'BioVision Motion "
                         "Capture (BVH) format' (io_anim_bvh) in Preferences > Add-ons")


def _remove_made(objects_before: set[bpy.types.Object],
                 actions_before: set[bpy.types.Action]) -> None:
    """Remove what an import added: objects, their armature data and actions."""

    for obj in [o for o in bpy.data.objects if o not in objects_before]:
        data = obj.data
        bpy.data.objects.remove(obj)
        if isinstance(data, bpy.types.Armature) and data.users == 0:
            bpy.data.armatures.remove(data)
    for action in [a for a in bpy.data.actions if a not in actions_before]:
        if action.users == 0:
            bpy.data.actions.remove(action)


def clip_from_armature(obj: bpy.types.Object, rate: float, name: str = "",
                       source: str = "") -> MocapClip:
    """The clip of an armature keyed as Blender's BVH importer keys it: one quaternion (and for
    the root one location) key per frame on each bone, read from the action's F-curves; the
    forward kinematics (`physics.mocap.clip_from_keys`) is done in numpy, as Blender evaluates
    the pose, which is exact at the keys and costs milliseconds instead of a frame_set per
    frame.
    """

    bones = list(obj.data.bones)
    order = _parents_first(bones)
    names = tuple(bones[i].name for i in order)
    position = {name: k for k, name in enumerate(names)}
    parents = tuple(-1 if bones[i].parent is None else position[bones[i].parent.name]
                    for i in order)
    world = np.array(obj.matrix_world, dtype=np.float64)
    rest_local = np.array([np.array(bones[i].matrix_local, dtype=np.float64) for i in order])
    animation = obj.animation_data
    action = animation.action if animation is not None else None
    if action is None:
        raise MocapError(f"armature '{obj.name}' has no action")
    bag = anim_utils.action_get_channelbag_for_slot(action, animation.action_slot)
    curves = {(fc.data_path, fc.array_index): fc for fc in bag.fcurves} if bag else {}
    count = max((len(fc.keyframe_points) for fc in curves.values()), default=0)
    if count < 1:
        raise MocapError(f"armature '{obj.name}': its action has no keys")
    locations = np.zeros((count, len(names), 3))
    quats = np.zeros((count, len(names), 4))
    quats[..., 0] = 1.0
    for k, bone in enumerate(names):
        for prop, target, width in (("location", locations, 3),
                                    ("rotation_quaternion", quats, 4)):
            for axis in range(width):
                fcurve = curves.get((f'pose.bones["{_escape(bone)}"].{prop}', axis))
                if fcurve is not None:
                    target[:, k, axis] = _key_values(fcurve, count, obj.name)
    return pure.clip_from_keys(name or obj.name, names, parents, float(rate), world,
                               rest_local, locations, quats, source)


def _escape(name: str) -> str:
    return name.replace("\\", "\\\\").replace('"', '\\"')


def _key_values(fcurve: bpy.types.FCurve, count: int, where: str) -> np.ndarray:
    points = fcurve.keyframe_points
    if len(points) != count:
        raise MocapError(f"armature '{where}': {fcurve.data_path}[{fcurve.array_index}] has "
                         f"{len(points)} keys, the other curves {count}")
    flat = np.zeros(2 * count, dtype=np.float32)
    points.foreach_get("co", flat)
    frames = flat[0::2].astype(np.float64)
    if count > 1 and not np.allclose(np.diff(frames), 1.0, atol=1e-3):
        raise MocapError(f"armature '{where}': {fcurve.data_path} is not keyed on every frame")
    return flat[1::2].astype(np.float64)


def _parents_first(bones: Sequence[bpy.types.Bone]) -> list[int]:
    index = {bone.name: i for i, bone in enumerate(bones)}
    order: list[int] = []
    placed: set[int] = set()

    def visit(i: int) -> None:
        if i in placed:
            return
        parent = bones[i].parent
        if parent is not None:
            visit(index[parent.name])
        placed.add(i)
        order.append(i)

    for i in range(len(bones)):
        visit(i)
    return order


# -- the Blender side: the map on the character, the edit applied to a tree -------------------
@_addon_errors()
def retarget_map(obj: bpy.types.Object) -> dict[str, str]:
    """The character's retarget map (JSON on `obj.motionnet_retarget.json`); the CMU preset
    when it has none yet. MocapError if the stored JSON is broken."""
    text = obj.motionnet_retarget.json.strip()
    if not text:
        return dict(CMU_MAP)
    return map_from_json(text, f"retarget map of '{obj.name}'")


@_addon_errors()
def set_retarget_map(obj: bpy.types.Object, mapping: Mapping[str, str]) -> None:
    """Store a map on the character (the UI list follows the JSON)."""
    pure.check_map_shape(mapping, f"retarget map of '{obj.name}'")
    obj.motionnet_retarget.json = pure.map_to_json(mapping)


LAYOUT_GAP = (320.0, 180.0)  # node editor units between a trajectory and its output, rows
FRAME_NAME = "mocap frame"


def apply_to_tree(tree: bpy.types.NodeTree, edit: MocapEdit, fps: float,
                  frame_label: str = "") -> None:
    """Make the tree what `edit.graph` is: add the new nodes (in a frame below the outputs),
    rewrite the targets that changed, remove the nodes the edit removed.

    Only the edit's own changes touch the tree. The nodes to remove step aside (renamed) while
    the new ones take their names; if anything fails, the new nodes go, the names and targets
    come back, and the tree is as it was.
    """

    ctx = node_props.Context(fps)
    targets_decl = KINDS["ControlOutput"].properties[0]
    adapter = node_props.adapter("ControlOutput", targets_decl)
    added = set(edit.added)
    made: list[bpy.types.Node] = []
    rewritten: dict[str, Any] = {}
    leaving = [tree.nodes[node_id] for node_id in edit.removed_nodes]
    with updates_suspended():
        try:
            for number, node in enumerate(leaving):
                node.name = f"\x01mocap leaving {number}"
            for node_id in edit.added:
                node = edit.graph.node(node_id)
                blender_node = tree.nodes.new(node_idname(node.kind))
                made.append(blender_node)
                blender_node.name = node_id
                if blender_node.name != node_id:
                    raise MocapError(f"node name '{node_id}' is taken or too long in tree "
                                     f"'{tree.name}'", nodes=(node_id,))
                blender_node.label = node.label[:63]
                node_props.write_properties(blender_node, KINDS[node.kind], node.properties,
                                            ctx)
            for link in edit.graph.links:
                if link.from_node in added or link.to_node in added:
                    tree.links.new(_socket(tree, link.from_node, link.from_socket, "outputs"),
                                   _socket(tree, link.to_node, link.to_socket, "inputs"))
            for node in edit.graph.nodes:
                if node.kind != "ControlOutput" or node.id in added:
                    continue
                blender_node = tree.nodes[node.id]
                old = adapter.read(blender_node, targets_decl, ctx)
                if tuple(old) != tuple(node.properties["targets"]):
                    rewritten[node.id] = old
                    adapter.write(blender_node, targets_decl, node.properties["targets"], ctx)
            frame = _place(tree, edit, made, frame_label, ignore=leaving)
        except BaseException:
            for node_id, old in rewritten.items():
                adapter.write(tree.nodes[node_id], targets_decl, old, ctx)
            for blender_node in made:
                tree.nodes.remove(blender_node)
            for node, node_id in zip(leaving, edit.removed_nodes, strict=True):
                node.name = node_id
            raise
        for node in leaving:
            tree.nodes.remove(node)
        for old_frame in [n for n in tree.nodes if n.bl_idname == "NodeFrame"
                          and n.name.startswith(FRAME_NAME) and n != frame]:
            if not any(node.parent == old_frame for node in tree.nodes):
                tree.nodes.remove(old_frame)
        frame.name = FRAME_NAME  # free again once an earlier import's empty frame is gone
    check_tree(tree)


def copy_with_edit(tree: bpy.types.NodeTree, edit: MocapEdit, fps: float,
                   frame_label: str = "") -> bpy.types.NodeTree:
    """A new tree for `edit.graph`: the original's nodes where they were, the new ones placed
    as `apply_to_tree` places them. The original is not touched."""

    copy = graph_to_tree(edit.graph, fps, name=f"{tree.name} mocap")
    try:
        with updates_suspended():
            for node in copy.nodes:
                original = tree.nodes.get(node.name)
                if original is not None and node.name not in edit.added:
                    # absolute: a node in a frame stores `location` relative to the frame
                    node.location_absolute = _absolute(original)
            _place(copy, edit, [copy.nodes[name] for name in edit.added], frame_label)
    except BaseException:
        remove_trees([copy])
        raise
    check_tree(copy)
    return copy


def _socket(tree: bpy.types.NodeTree, node_id: str, identifier: str,
            side: str) -> bpy.types.NodeSocket:
    for socket in getattr(tree.nodes[node_id], side):
        if socket.identifier == identifier:
            return socket
    raise MocapError(f"node '{node_id}' has no {side[:-1]} '{identifier}'", nodes=(node_id,))


def _absolute(node: bpy.types.Node) -> tuple[float, float]:
    """Where a node is in the tree, frames or not (`location` is relative to a parent frame;
    Blenders without `location_absolute` store it absolute)."""
    location = getattr(node, "location_absolute", None)
    x, y = location if location is not None else node.location
    return (x, y)


def _place(tree: bpy.types.NodeTree, edit: MocapEdit, made: list[bpy.types.Node],
           frame_label: str, ignore: Sequence[bpy.types.Node] = ()) -> bpy.types.Node:
    """Trajectory left of its output, one row per joint, under the tree's lowest node and
    aligned with its outputs; all in a frame (returned), so the animator sees what the import
    added. `ignore`: nodes about to be removed."""
    added = set(edit.added)
    existing = [n for n in tree.nodes if n.name not in added and n.bl_idname != "NodeFrame"
                and n not in ignore]
    outputs = [n for n in existing if getattr(n, "kind_name", "") == "ControlOutput"] \
        or existing
    right = max((_absolute(n)[0] for n in outputs), default=0.0)
    top = min((_absolute(n)[1] for n in existing), default=0.0) - 1.5 * LAYOUT_GAP[1] \
        if existing else 0.0
    dx, dy = LAYOUT_GAP
    pairs = [(edit.trajectories[body], edit.outputs[body]) for body in edit.trajectories]
    rest = [name for name in edit.added
            if name not in edit.trajectories.values() and name not in edit.outputs.values()]
    if rest:
        pairs.append((rest[0], rest[1]))
    for row, (source, output) in enumerate(pairs):
        tree.nodes[source].location = (right - dx, top - row * dy)
        tree.nodes[output].location = (right, top - row * dy)
    frame = tree.nodes.new("NodeFrame")
    made.append(frame)
    frame.name = FRAME_NAME
    frame.label = (frame_label or "motion capture")[:63]
    for node in made[:-1]:
        if node.bl_idname != "NodeFrame":
            node.parent = frame
    return frame


@dataclass
class MocapImport:
    """One import's outcome: the clip, the retarget, the edit, the tree that now carries the
    mocap nodes, and the BVH armature if it was kept."""

    clip: MocapClip
    retarget: Retarget
    edit: MocapEdit
    tree: bpy.types.NodeTree
    armature: bpy.types.Object | None = None
    tracks: dict[str, JointTrack] = field(default_factory=dict)

    def summary(self) -> str:
        seconds = len(next(iter(self.tracks.values())).samples) / \
            next(iter(self.tracks.values())).rate
        text = (f"'{self.clip.name}': {len(self.tracks)} joints "
                f"({', '.join(self.tracks)}) driven for {seconds:.2f} s in '{self.tree.name}'")
        if self.edit.replaced:
            owners = dict.fromkeys(item.split(":", 1)[0] for item in self.edit.replaced)
            text += (f"; took over {len(self.edit.replaced)} targets of "
                     f"{', '.join(f'{name!r}' for name in owners)}")
        return text


@_addon_errors()
def import_mocap(context: bpy.types.Context, filepath: str | Path, *, bodies: Sequence[str],
                 mapping: Mapping[str, str] | None = None, scale: float = CMU_SCALE,
                 frames: tuple[int, int] = (1, 0), rate: str = "BVH", start: float = 0.0,
                 stiffness: float = 8.0, compensate_lag: bool = True, into: str = "COPY",
                 keep_armature: bool = False) -> MocapImport:
    """The scene's character driven by a BVH file: what `motionnet.import_mocap` does.

    `frames` are the BVH frames to use, 1-based and inclusive (last 0: to the end); `rate`
    "BVH" keeps the file's samples, "TICK" resamples them to the scene's tick rate; `into`
    "COPY" adds the nodes to a copy of the scene's controller and makes the copy the
    controller, "TREE" edits the controller itself. Everything is checked before the tree is
    touched: a failure (MocapError, RetargetMapError, CharacterError, ConversionError) leaves
    the file as it was.
    """

    scene = context.scene
    settings = scene.motionnet
    obj = settings.character
    character = character_of(obj)
    tree = settings.tree
    if tree is None:
        raise CharacterError("choose a controller tree in the MotionNet panel first")
    if into not in ("COPY", "TREE"):
        raise MocapError(f"into must be COPY or TREE, got '{into}'")
    if rate not in ("BVH", "TICK"):
        raise MocapError(f"rate must be BVH or TICK, got '{rate}'")
    mapping = dict(retarget_map(obj) if mapping is None else mapping)
    fps = scene_fps(scene)
    graph = tree_to_graph(tree, fps)
    clip, armature = import_bvh(context, filepath, scale, keep_armature)
    try:
        first, last = frames
        last = clip.frame_count if last <= 0 else last
        result = pure.retarget(clip, character, mapping, bodies, (first - 1, last - 1))
        tracks = result.tracks
        if rate == "TICK":
            tracks = {b: pure.resample(t, settings.animation_hz) for b, t in tracks.items()}
        leads = {b: pure.servo_lag(character.body(b).joint, stiffness) for b in tracks} \
            if compensate_lag else None
        edit = pure.with_mocap(graph, list(tracks.values()), start, stiffness, leads)
        label = f"motion capture: {clip.name}"
        if into == "COPY":
            target = copy_with_edit(tree, edit, fps, label)
            settings.tree = target
        else:
            apply_to_tree(tree, edit, fps, label)
            target = tree
    except BaseException:
        if armature is not None:
            _remove_armature(armature)
        raise
    return MocapImport(clip, result, edit, target, armature, tracks)


def _remove_armature(obj: bpy.types.Object) -> None:
    data = obj.data
    action = obj.animation_data.action if obj.animation_data else None
    bpy.data.objects.remove(obj)
    if data is not None and data.users == 0:
        bpy.data.armatures.remove(data)
    if action is not None and action.users == 0:
        bpy.data.actions.remove(action)
