"""Trajectory splines and step functions as F-curves of a layered Action.

Each MotionNet tree owns one Action (`tree.motionnet_action`); every Trajectory component and
every StepFunction is one F-curve in it, animating the custom property `["<curve>_<i>"]` of the
character the tree is assigned to, so the curves show in the Graph Editor of that armature.

Units: the node_tree side is in seconds, Blender's keys are in frames at the scene rate
(t = frame / fps). F-curve -> Spline -> F-curve is bit-exact (frame / fps * fps rounds back
to the same float32); values are Blender's float32 either way. See README.md for what the unit
change means for evaluation.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from typing import Literal, cast, overload

import bpy
import numpy as np
from bpy_extras import anim_utils

from ...node_tree.kinds import StepKeys
from ...node_tree.spline import INTERPOLATIONS, CyclesModifier, Keyframe, Spline
from ...node_tree.text import excerpt
from ..errors import ConversionError

_Handle = tuple[float, float]
_KEY_ENUMS = ("interpolation", "handle_left_type", "handle_right_type", "easing")


def scene_fps(scene: bpy.types.Scene | None = None) -> float:
    """Frames per second of `scene` (the context scene by default), fps_base included."""
    scene = scene if scene is not None else bpy.context.scene
    if scene is None:
        return 60.0
    return scene.render.fps / scene.render.fps_base


def data_path(curve_name: str, index: int) -> str:
    """The custom property an F-curve animates: one per spline component."""
    return f'["{curve_name}_{index}"]'


def property_name(fcurve: bpy.types.FCurve) -> str:
    """The custom property name inside an F-curve's data path `["<name>"]` ("" if other)."""
    path = fcurve.data_path
    return path[2:-2] if path.startswith('["') and path.endswith('"]') else ""


def curve_name_of(fcurve: bpy.types.FCurve) -> str:
    """The curve name of a MotionNet F-curve: its property name without the `_<index>`."""
    return property_name(fcurve).rpartition("_")[0]


# -- the tree's action -------------------------------------------------------------------
def tree_action(tree: bpy.types.NodeTree, create: bool = False
                ) -> tuple[bpy.types.Action | None, bpy.types.ActionSlot | None]:
    """(action, slot) holding the tree's curves; (None, None) if it has none and not `create`."""
    action = tree.motionnet_action
    if action is None:
        if not create:
            return None, None
        action = bpy.data.actions.new(f"MotionNet {tree.name}")
        tree.motionnet_action = action
    slot = action.slots[0] if len(action.slots) else None
    if slot is None:
        if not create:
            return action, None
        slot = action.slots.new("OBJECT", tree.name)
    return action, slot


def _ensure_channelbag_for_slot(action: bpy.types.Action, slot: bpy.types.ActionSlot
                                ) -> bpy.types.ActionChannelbag:
    """Blender 4.4/4.5 lack `anim_utils.action_ensure_channelbag_for_slot` (added in 5.0);
    this is its body: the first layer's first keyframe strip, made if missing."""
    layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
    strip = layer.strips[0] if len(layer.strips) else layer.strips.new(type="KEYFRAME")
    return strip.channelbag(slot, ensure=True)


ensure_channelbag_for_slot = getattr(anim_utils, "action_ensure_channelbag_for_slot",
                                     _ensure_channelbag_for_slot)


@overload
def channelbag(tree: bpy.types.NodeTree, create: Literal[True]) -> bpy.types.ActionChannelbag:
    ...


@overload
def channelbag(tree: bpy.types.NodeTree, create: bool = False
               ) -> bpy.types.ActionChannelbag | None:
    ...


def channelbag(tree: bpy.types.NodeTree, create: bool = False
               ) -> bpy.types.ActionChannelbag | None:
    """The channelbag holding the tree's F-curves; None if it has none and not `create`."""
    action, slot = tree_action(tree, create)
    if slot is None:
        return None
    if create:
        return ensure_channelbag_for_slot(action, slot)
    return anim_utils.action_get_channelbag_for_slot(action, slot)


def node_fcurves(tree: bpy.types.NodeTree, curve_name: str) -> list[bpy.types.FCurve]:
    """The node's F-curves, component 0, 1, ... (stops at the first missing index)."""
    bag = channelbag(tree)
    if bag is None or not curve_name:
        return []
    curves: list[bpy.types.FCurve] = []
    while True:
        fcurve = bag.fcurves.find(data_path(curve_name, len(curves)), index=0)
        if fcurve is None:
            return curves
        curves.append(fcurve)


def component_fcurves(tree: bpy.types.NodeTree, curve_name: str) -> dict[int, bpy.types.FCurve]:
    """Every F-curve `["<curve_name>_<i>"]` (array index 0) of the tree's action, by i: unlike
    `node_fcurves` it sees past a missing component."""
    bag = channelbag(tree)
    if bag is None or not curve_name:
        return {}
    found = {}
    for fcurve in bag.fcurves:
        index = property_index(fcurve)
        if index is not None and fcurve.array_index == 0 and curve_name_of(fcurve) == curve_name:
            found[index] = fcurve
    return found


def node_curves(node: bpy.types.Node, components: tuple[int, ...]) -> list[bpy.types.FCurve]:
    """The F-curves a Trajectory (components (1, 3)) or StepFunction ((1,)) node reads.

    A missing component (a vector without its y curve) or no curve at all (deleted, or its
    data path renamed in the Graph Editor) is a ConversionError naming node and curve, at
    conversion rather than as a network that fails to run.
    """
    tree, name = node.id_data, node.curve_name
    found = component_fcurves(tree, name)
    where = describe_node(node)
    if not found:
        strays = [fc.data_path for fc in _group_fcurves(tree, node)]
        hint = f"; its group holds {excerpt(', '.join(strays))}" if strays else ""
        raise ConversionError(f"{where}: no F-curve {excerpt(data_path(name, 0))} in the "
                              f"tree's action: deleted, or its data path renamed{hint}",
                              nodes=(node.name,))
    for count in components:
        if sorted(found) == list(range(count)):
            return [found[i] for i in range(count)]
    wanted = max(components) if max(found) > 0 else min(components)
    missing = [i for i in range(wanted) if i not in found]
    extra = [i for i in sorted(found) if i >= wanted]
    shape = "a vector trajectory has an x, y and z curve" if wanted == 3 else \
        "a step function has one curve"
    if missing:
        names = ", ".join(_component_text(name, i, wanted) for i in missing)
        raise ConversionError(f"{where}: no {names}; {shape}", nodes=(node.name,))
    names = ", ".join(_component_text(name, i, wanted) for i in extra)
    raise ConversionError(f"{where}: extra F-curve {names}; {shape}", nodes=(node.name,))


def _component_text(curve_name: str, index: int, components: int) -> str:
    axis = f" ({COMPONENT_NAMES[index]})" if components == 3 and index < 3 else ""
    return f"curve {excerpt(data_path(curve_name, index))}{axis}"


def _group_fcurves(tree: bpy.types.NodeTree, node: bpy.types.Node) -> list[bpy.types.FCurve]:
    """F-curves in the Graph Editor group named after the node (its label or its name)."""
    bag = channelbag(tree)
    names = {node.name, node.label}
    return [fc for fc in bag.fcurves if fc.group is not None and fc.group.name in names] \
        if bag is not None else []


def remove_node_fcurves(tree: bpy.types.NodeTree, curve_name: str) -> None:
    bag = channelbag(tree)
    if bag is None:
        return
    for fcurve in component_fcurves(tree, curve_name).values():
        bag.fcurves.remove(fcurve)


def curve_base(wanted: str) -> str:
    """`mn_` + the node's label (or name) as a property name: letters, digits, `_`, `-`."""
    return "mn_" + "".join(c if c.isalnum() or c in "_-" else "_" for c in wanted)[:40]


def unique_curve_name(tree: bpy.types.NodeTree, wanted: str, keep: str = "") -> str:
    """A curve name for `wanted` (a node's label or name) that no F-curve of the tree's action
    and no other node uses yet (orphans are never adopted); `keep` is the asking node's own
    current name, which it may keep."""
    base = curve_base(wanted)
    bag = channelbag(tree)
    used = set()
    if bag is not None:
        used = {curve_name_of(fc) for fc in bag.fcurves}
    used |= {getattr(node, "curve_name", "") for node in tree.nodes}
    used.discard(keep)
    used.discard("")
    name, count = base, 1
    while name in used:
        count += 1
        name = f"{base}.{count}"
    return name


def curve_title(node: bpy.types.Node) -> str:
    """What a node's curves are named after in the Graph Editor: its label, else its name."""
    return node.label or node.name


def names_curves_after(node: bpy.types.Node) -> bool:
    """Whether the node's curve name is its title's (`mn_<label>` or `mn_<label>.<n>`)."""
    base = curve_base(curve_title(node))
    name = node.curve_name
    return name == base or (name.startswith(base + ".") and name[len(base) + 1:].isdigit())


def rename_node_curves(node: bpy.types.Node) -> None:
    """Name the node's F-curves after its label, unique in the tree, and keep them in the
    Graph Editor group of that label; the custom properties of characters showing them
    follow. Old names stay readable: a node finds its curves by the `curve_name` it stores,
    which this changes with them."""
    tree = node.id_data
    old = node.curve_name
    if not old:
        return
    found = component_fcurves(tree, old)
    if not names_curves_after(node):
        new = unique_curve_name(tree, curve_title(node), keep=old)
        for index, fcurve in found.items():
            fcurve.data_path = data_path(new, index)
        node.curve_name = new
        _rename_properties(tree, old, new, found)
    title = curve_title(node)
    bag = channelbag(tree)
    if bag is None:  # no action, so no curves: `found` is empty
        return
    for fcurve in found.values():
        if fcurve.group is None or fcurve.group.name != title:
            fcurve.group = bag.groups.get(title) or bag.groups.new(title)


def _rename_properties(tree: bpy.types.NodeTree, old: str, new: str,
                       indices: Iterable[int]) -> None:
    """Move the custom properties `<old>_<i>` of the characters showing the tree's curves."""
    action = tree.motionnet_action
    for obj in bpy.data.objects if action is not None else ():
        animation = obj.animation_data
        if animation is None or animation.action != action:
            continue
        for index in indices:
            before, after = f"{old}_{index}", f"{new}_{index}"
            if before in obj.keys():
                obj[after] = obj[before]
                del obj[before]


def sync_curve_names(tree: bpy.types.NodeTree) -> None:
    """After a label edit or a tree update: curves named and grouped after their labels."""
    for node in tree.nodes:
        if getattr(node, "curve_name", ""):
            rename_node_curves(node)


def new_fcurve(tree: bpy.types.NodeTree, curve_name: str, index: int,
               group: str) -> bpy.types.FCurve:
    """A new F-curve `["<curve_name>_<index>"]` in the Graph Editor group `group`."""
    bag = channelbag(tree, create=True)
    fcurve = bag.fcurves.new(data_path(curve_name, index), index=0)
    fcurve.group = bag.groups.get(group) or bag.groups.new(group)
    return fcurve


def copy_fcurve(source: bpy.types.FCurve, target: bpy.types.FCurve) -> None:
    """Copy keys, settings and a Cycles modifier from one F-curve to another (node duplicate)."""
    target.extrapolation = source.extrapolation
    target.auto_smoothing = source.auto_smoothing
    points = source.keyframe_points
    target.keyframe_points.add(len(points))
    for name in _KEY_ENUMS:
        buffer = np.empty(len(points), np.int32)
        points.foreach_get(name, buffer)
        target.keyframe_points.foreach_set(name, buffer)
    for modifier in source.modifiers:
        if modifier.type == "CYCLES":
            # not None: `source` has a (Cycles) modifier
            _write_cycles(target, cast(CyclesModifier,
                                       _read_cycles(source, describe_curve(source))))
    for name in ("co", "handle_left", "handle_right"):  # last: see write_spline
        buffer = np.empty(2 * len(points), np.float32)
        points.foreach_get(name, buffer)
        target.keyframe_points.foreach_set(name, buffer)


# -- F-curve <-> Spline ------------------------------------------------------------------
# What the engine accepts of an F-curve is what it evaluates exactly as `FCurve.evaluate`
# does; everything else is a ConversionError naming the node, the curve and the frame.
COMPONENT_NAMES = ("x", "y", "z")


def describe_node(node: bpy.types.Node) -> str:
    """A node as errors name it: its label (what the editor shows), then its name."""
    if node.label and node.label != node.name:
        return f"node {excerpt(node.label)} ({excerpt(node.name)})"
    return f"node {excerpt(node.name)}"


def describe_curve(fcurve: bpy.types.FCurve, components: int = 1) -> str:
    """An F-curve as errors name it: its data path, and its component of a vector."""
    name = f"curve {excerpt(fcurve.data_path)}"
    index = property_index(fcurve)
    if components == 3 and index is not None and index < 3:
        name += f" ({COMPONENT_NAMES[index]})"
    return name


def frame_text(frame: float) -> str:
    """A key's frame as Blender shows it (the shortest float32 text: 12.5, not 12.500000)."""
    return f"frame {np.float32(frame)}"


def property_index(fcurve: bpy.types.FCurve) -> int | None:
    """The component index `<i>` of a MotionNet F-curve's `["<curve>_<i>"]` (None if other)."""
    text = property_name(fcurve).rpartition("_")[2]
    return int(text) if text.isdigit() and str(int(text)) == text else None


def spline_from_fcurve(fcurve: bpy.types.FCurve, fps: float, where: str = "",
                       components: int = 1) -> Spline:
    """The node_tree Spline of an F-curve, times in seconds, evaluated in frames at `fps`
    (`Spline.frame_rate`) so that it equals `fcurve.evaluate`; ConversionError (naming
    `where`, the curve and the frame) for anything the engine would not follow exactly."""
    curve = f"{where}: {describe_curve(fcurve, components)}" if where else \
        describe_curve(fcurve, components)
    points = fcurve.keyframe_points
    if not len(points):
        raise ConversionError(f"{curve} has no keyframes")
    check_not_muted(fcurve, curve)
    count = len(points)
    arrays = {}
    for name in ("co", "handle_left", "handle_right"):
        buffer = np.empty(2 * count, np.float32)
        points.foreach_get(name, buffer)
        arrays[name] = buffer.reshape(count, 2).astype(np.float64)
    _check_keys(arrays, curve)
    keys = []
    for i, point in enumerate(points):
        co, left, right = arrays["co"][i], arrays["handle_left"][i], arrays["handle_right"][i]
        keys.append(Keyframe(
            time=float(co[0]) / fps, value=float(co[1]),
            interpolation=_spline_interpolation(point, curve, co[0]),
            handle_left=(float(left[0]) / fps, float(left[1])),
            handle_right=(float(right[0]) / fps, float(right[1])),
            handle_left_type=point.handle_left_type,
            handle_right_type=point.handle_right_type,
            easing=point.easing,
        ))
    return Spline(tuple(keys), fcurve.extrapolation, _read_cycles(fcurve, curve),
                  fcurve.auto_smoothing, frame_rate=fps)


def _check_keys(arrays: dict[str, np.ndarray], curve: str) -> None:
    """Keys in time order and finite numbers, named by frame (Blender keeps both sorted and
    finite after an edit; a script may not)."""
    frames = arrays["co"][:, 0]
    for name, array in arrays.items():
        bad = np.flatnonzero(~np.isfinite(array).all(axis=1))
        if len(bad):
            where = f"at {frame_text(frames[bad[0]])}" if np.isfinite(frames[bad[0]]) else \
                f"number {bad[0] + 1}"
            what = "its frame or value" if name == "co" else f"its {name.replace('_', ' ')}"
            raise ConversionError(f"{curve}: the key {where} has {what} not a finite number")
    for index in range(1, len(frames)):
        if not frames[index] > frames[index - 1]:
            raise ConversionError(f"{curve}: the key at {frame_text(frames[index])} is not "
                                  f"after the key at {frame_text(frames[index - 1])}; keys "
                                  f"must be in time order on distinct frames")


def check_not_muted(fcurve: bpy.types.FCurve, curve: str) -> None:
    """A muted F-curve is refused, not followed or ignored.

    Blender's animation system skips a muted curve (the property keeps its own value) while
    `FCurve.evaluate` ignores the mute. An animator mutes a channel to look at the others;
    the simulation cannot drop a trajectory the network needs, nor invent the property's
    value, so it says so and names the curve: unmute it, or unlink the node.
    """
    if fcurve.mute:
        first, last = fcurve.range()
        raise ConversionError(f"{curve} (keys at frames {np.float32(first)} to "
                              f"{np.float32(last)}) is muted in the Graph Editor; the "
                              f"simulation follows every curve it uses: unmute it, or unlink "
                              f"the node")


def as_stored(spline: Spline, fps: float) -> Spline:
    """`spline` as Blender will hold it: times through float32 frames, values float32,
    evaluated in those frames (`frame_rate`).

    Writing this spline and reading it back gives it exactly; any spline written comes back
    as this one (times within a float32 rounding of frames, about 6e-8 relative).
    """

    def time(seconds: float) -> float:
        return float(np.float32(seconds * fps)) / fps

    def value(number: float) -> float:
        return float(np.float32(number))

    def handle(point: _Handle | None) -> _Handle:
        made = cast(_Handle, point)  # a made Keyframe's handles are never None
        return time(made[0]), value(made[1])

    keys = tuple(dataclasses.replace(
        key, time=time(key.time), value=value(key.value),
        handle_left=handle(key.handle_left), handle_right=handle(key.handle_right))
        for key in spline.keyframes)
    return dataclasses.replace(spline, keyframes=keys, frame_rate=fps)


def _spline_interpolation(point: bpy.types.Keyframe, curve: str, frame: float) -> str:
    if point.interpolation not in INTERPOLATIONS:
        raise ConversionError(f"{curve}: the key at {frame_text(frame)} uses "
                              f"{point.interpolation} interpolation; MotionNet trajectories "
                              f"are Constant, Linear or Bezier")
    return point.interpolation


def write_spline(fcurve: bpy.types.FCurve, spline: Spline, fps: float) -> None:
    """Fill an empty F-curve with `spline` (frames = seconds * fps), without recalculating
    handles: what is written is what the spline holds."""
    keys = spline.keyframes
    count = len(keys)
    fcurve.extrapolation = spline.extrapolation
    fcurve.auto_smoothing = spline.auto_smoothing
    fcurve.keyframe_points.add(count)
    points = fcurve.keyframe_points
    co = np.array([(k.time * fps, k.value) for k in keys], np.float64)
    lefts = [cast(_Handle, k.handle_left) for k in keys]  # a made Keyframe's are never None
    rights = [cast(_Handle, k.handle_right) for k in keys]
    left = np.array([(h[0] * fps, h[1]) for h in lefts], np.float64)
    right = np.array([(h[0] * fps, h[1]) for h in rights], np.float64)
    points.foreach_set("co", co.astype(np.float32).ravel())
    points.foreach_set("handle_left", left.astype(np.float32).ravel())
    points.foreach_set("handle_right", right.astype(np.float32).ravel())
    for point, key in zip(points, keys, strict=True):
        point.interpolation = key.interpolation
        point.handle_left_type = key.handle_left_type
        point.handle_right_type = key.handle_right_type
        point.easing = key.easing
    if spline.cycles is not None:
        _write_cycles(fcurve, spline.cycles)
    # Setting a handle type or adding a modifier recalculates the curve's computed handles
    # (as `fcurve.update()` does); put the spline's own handles back, last.
    points.foreach_set("handle_left", left.astype(np.float32).ravel())
    points.foreach_set("handle_right", right.astype(np.float32).ravel())


def _read_cycles(fcurve: bpy.types.FCurve, curve: str) -> CyclesModifier | None:
    """The curve's Cycles modifier; `curve` (node and curve) names it in errors."""
    modifiers = list(fcurve.modifiers)
    if not modifiers:
        return None
    first = modifiers[0]
    if len(modifiers) > 1 or first.type != "CYCLES":
        kinds = ", ".join(m.type for m in modifiers)
        raise ConversionError(f"{curve} has modifiers {kinds}; a MotionNet curve takes one "
                              f"Cycles modifier only")
    if first.mute or first.use_restricted_range or first.use_influence:
        raise ConversionError(f"{curve}: its Cycles modifier is muted or has a frame range or "
                              f"influence; MotionNet uses plain repeats")
    return CyclesModifier(first.mode_before, first.mode_after, int(first.cycles_before),
                          int(first.cycles_after))


def _write_cycles(fcurve: bpy.types.FCurve, cycles: CyclesModifier) -> None:
    modifier = fcurve.modifiers.new("CYCLES")
    modifier.mode_before = cycles.mode_before
    modifier.mode_after = cycles.mode_after
    modifier.cycles_before = cycles.cycles_before
    modifier.cycles_after = cycles.cycles_after


# -- F-curve <-> step function -----------------------------------------------------------
def steps_from_fcurve(fcurve: bpy.types.FCurve, fps: float,
                      where: str = "") -> tuple[StepKeys, bool]:
    """(keys, periodic) of a step function's F-curve: (seconds, 0/1) pairs keyed at `fps`
    (`StepKeys.frame_rate`, so the level is Blender's at every tick); periodic is a plain
    endless Cycles modifier.

    A step function is a boolean: its keys are 0 or 1 and Constant, since a Linear or Bezier
    segment (or the last key's slope under Linear extrapolation) would give levels in between
    that a step cannot hold. Anything else is a ConversionError naming node, curve and frame.
    """
    curve = f"{where}: step {describe_curve(fcurve)}" if where else \
        f"step {describe_curve(fcurve)}"
    points = fcurve.keyframe_points
    if not len(points):
        raise ConversionError(f"{curve} has no keyframes")
    check_not_muted(fcurve, curve)
    cycles = _read_cycles(fcurve, curve)
    if cycles is not None and cycles != CyclesModifier():
        raise ConversionError(f"{curve}: a periodic step function repeats with an endless "
                              f"Repeat Cycles modifier, not {cycles}")
    periodic = cycles is not None
    buffer = np.empty(2 * len(points), np.float32)
    points.foreach_get("co", buffer)
    frames_levels = buffer.reshape(-1, 2).astype(np.float64)
    _check_keys({"co": frames_levels}, curve)
    last = len(points) - 1
    keys = []
    for index, (point, (frame, level)) in enumerate(zip(points, frames_levels, strict=True)):
        # the last key's interpolation shows only in Linear extrapolation (not repeated)
        shows = index < last or (fcurve.extrapolation == "LINEAR" and not periodic)
        if point.interpolation != "CONSTANT" and shows:
            extra = " (the last key too, with Linear extrapolation)" if index == last else ""
            raise ConversionError(f"{curve}: the key at {frame_text(frame)} uses "
                                  f"{point.interpolation} interpolation; a step function's "
                                  f"keys are Constant{extra}")
        if level not in (0.0, 1.0):
            raise ConversionError(f"{curve}: the key at {frame_text(frame)} has value "
                                  f"{level:g}; a step function's keys are 0 or 1")
        keys.append((float(frame) / fps, float(level)))
    return StepKeys(keys, fps), periodic


def step_frames(keys: Sequence[Sequence[float]], fps: float) -> list[float]:
    """The frames Blender keeps for step keys: seconds * fps as float32 (inf past its range)."""
    with np.errstate(over="ignore"):
        return np.array([float(t) * fps for t, _ in keys], np.float64).astype(
            np.float32).astype(np.float64).tolist()


def write_steps(fcurve: bpy.types.FCurve, keys: Sequence[Sequence[float]], periodic: bool,
                fps: float) -> None:
    """Fill an empty F-curve with CONSTANT keys at (seconds * fps, level)."""
    fcurve.extrapolation = "CONSTANT"
    fcurve.keyframe_points.add(len(keys))
    co = np.array([(float(t) * fps, float(level)) for t, level in keys], np.float64)
    points = fcurve.keyframe_points
    points.foreach_set("co", co.astype(np.float32).ravel())
    points.foreach_set("handle_left", co.astype(np.float32).ravel())
    points.foreach_set("handle_right", co.astype(np.float32).ravel())
    for point in points:
        point.interpolation = "CONSTANT"
    set_periodic(fcurve, periodic)


def set_periodic(fcurve: bpy.types.FCurve, periodic: bool) -> None:
    cycles = [m for m in fcurve.modifiers if m.type == "CYCLES"]
    if periodic and not cycles:
        _write_cycles(fcurve, CyclesModifier())
    elif not periodic:
        for modifier in cycles:
            fcurve.modifiers.remove(modifier)


def is_periodic(fcurve: bpy.types.FCurve) -> bool:
    return any(m.type == "CYCLES" for m in fcurve.modifiers)


def frame_range(fcurves: Iterable[bpy.types.FCurve]) -> tuple[float, float]:
    """First and last key frame over some F-curves (for views and defaults)."""
    start, end = math.inf, -math.inf
    for fcurve in fcurves:
        low, high = fcurve.range()
        start, end = min(start, low), max(end, high)
    return start, end


# -- the character shows the tree's curves -----------------------------------------------
def assign_to_character(tree: bpy.types.NodeTree, obj: bpy.types.Object) -> None:
    """Show the tree's curves on `obj`: its active action and slot, and one custom property
    per curve so the F-curves animate something the user can see."""
    action, slot = tree_action(tree, create=True)
    animation = obj.animation_data or obj.animation_data_create()
    if animation.action != action:
        animation.action = action
    if animation.action_slot != slot:
        animation.action_slot = slot
    bag = channelbag(tree, create=True)
    for fcurve in bag.fcurves:
        name = property_name(fcurve)
        if name and name not in obj.keys():
            obj[name] = 0.0
