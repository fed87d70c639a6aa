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
from collections.abc import Sequence

import bpy
import numpy as np
from bpy_extras import anim_utils

from node_tree.spline import CyclesModifier, Keyframe, Spline

from .errors import ConversionError

_KEY_ENUMS = ("interpolation", "handle_left_type", "handle_right_type", "easing")


def scene_fps(scene=None) -> float:
    """Frames per second of `scene` (the context scene by default), fps_base included."""
    scene = scene if scene is not None else bpy.context.scene
    if scene is None:
        return 60.0
    return scene.render.fps / scene.render.fps_base


def data_path(curve_name: str, index: int) -> str:
    """The custom property an F-curve animates: one per spline component."""
    return f'["{curve_name}_{index}"]'


def property_name(fcurve) -> str:
    """The custom property name inside an F-curve's data path `["<name>"]` ("" if other)."""
    path = fcurve.data_path
    return path[2:-2] if path.startswith('["') and path.endswith('"]') else ""


def curve_name_of(fcurve) -> str:
    """The curve name of a MotionNet F-curve: its property name without the `_<index>`."""
    return property_name(fcurve).rpartition("_")[0]


# -- the tree's action -------------------------------------------------------------------
def tree_action(tree, create: bool = False):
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


def _ensure_channelbag_for_slot(action, slot):
    """Blender 4.4/4.5 lack `anim_utils.action_ensure_channelbag_for_slot` (added in 5.0);
    this is its body: the first layer's first keyframe strip, made if missing."""
    layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
    strip = layer.strips[0] if len(layer.strips) else layer.strips.new(type="KEYFRAME")
    return strip.channelbag(slot, ensure=True)


ensure_channelbag_for_slot = getattr(anim_utils, "action_ensure_channelbag_for_slot",
                                     _ensure_channelbag_for_slot)


def channelbag(tree, create: bool = False):
    action, slot = tree_action(tree, create)
    if slot is None:
        return None
    if create:
        return ensure_channelbag_for_slot(action, slot)
    return anim_utils.action_get_channelbag_for_slot(action, slot)


def node_fcurves(tree, curve_name: str) -> list:
    """The node's F-curves, component 0, 1, ... (stops at the first missing index)."""
    bag = channelbag(tree)
    if bag is None or not curve_name:
        return []
    curves = []
    while True:
        fcurve = bag.fcurves.find(data_path(curve_name, len(curves)), index=0)
        if fcurve is None:
            return curves
        curves.append(fcurve)


def remove_node_fcurves(tree, curve_name: str) -> None:
    bag = channelbag(tree)
    if bag is None:
        return
    for fcurve in node_fcurves(tree, curve_name):
        bag.fcurves.remove(fcurve)


def unique_curve_name(tree, wanted: str) -> str:
    """A curve name no F-curve of the tree's action uses yet (orphans are never adopted)."""
    base = "mn_" + "".join(c if c.isalnum() or c in "_-" else "_" for c in wanted)[:40]
    bag = channelbag(tree)
    used = set()
    if bag is not None:
        used = {curve_name_of(fc) for fc in bag.fcurves}
    used |= {getattr(node, "curve_name", "") for node in tree.nodes}
    name, count = base, 1
    while name in used:
        count += 1
        name = f"{base}.{count}"
    return name


def new_fcurve(tree, curve_name: str, index: int, group: str):
    bag = channelbag(tree, create=True)
    fcurve = bag.fcurves.new(data_path(curve_name, index), index=0)
    fcurve.group = bag.groups.get(group) or bag.groups.new(group)
    return fcurve


def copy_fcurve(source, target) -> None:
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
            _write_cycles(target, _read_cycles(source, "copy"))
    for name in ("co", "handle_left", "handle_right"):  # last: see write_spline
        buffer = np.empty(2 * len(points), np.float32)
        points.foreach_get(name, buffer)
        target.keyframe_points.foreach_set(name, buffer)


# -- F-curve <-> Spline ------------------------------------------------------------------
def spline_from_fcurve(fcurve, fps: float, where: str = "") -> Spline:
    """The node_tree Spline of an F-curve, times in seconds; ConversionError if it has
    something a Spline cannot hold (other modifiers, a restricted Cycles modifier, no keys)."""
    points = fcurve.keyframe_points
    if not len(points):
        raise ConversionError(f"{where}: F-curve {fcurve.data_path} has no keyframes")
    count = len(points)
    arrays = {}
    for name in ("co", "handle_left", "handle_right"):
        buffer = np.empty(2 * count, np.float32)
        points.foreach_get(name, buffer)
        arrays[name] = buffer.reshape(count, 2).astype(np.float64)
    keys = []
    for i, point in enumerate(points):
        co, left, right = arrays["co"][i], arrays["handle_left"][i], arrays["handle_right"][i]
        keys.append(Keyframe(
            time=float(co[0]) / fps, value=float(co[1]),
            interpolation=_spline_interpolation(point, where, i),
            handle_left=(float(left[0]) / fps, float(left[1])),
            handle_right=(float(right[0]) / fps, float(right[1])),
            handle_left_type=point.handle_left_type,
            handle_right_type=point.handle_right_type,
            easing=point.easing,
        ))
    return Spline(tuple(keys), fcurve.extrapolation, _read_cycles(fcurve, where),
                  fcurve.auto_smoothing)


def as_stored(spline: Spline, fps: float) -> Spline:
    """`spline` as Blender will hold it: times through float32 frames, values float32.

    Writing this spline and reading it back gives it exactly; any spline written comes back
    as this one (times within a float32 rounding of frames, about 6e-8 relative).
    """

    def time(seconds: float) -> float:
        return float(np.float32(seconds * fps)) / fps

    def value(number: float) -> float:
        return float(np.float32(number))

    keys = tuple(dataclasses.replace(
        key, time=time(key.time), value=value(key.value),
        handle_left=(time(key.handle_left[0]), value(key.handle_left[1])),
        handle_right=(time(key.handle_right[0]), value(key.handle_right[1])))
        for key in spline.keyframes)
    return dataclasses.replace(spline, keyframes=keys)


def _spline_interpolation(point, where: str, index: int) -> str:
    if point.interpolation not in ("CONSTANT", "LINEAR", "BEZIER"):
        raise ConversionError(f"{where}: key {index} uses {point.interpolation} interpolation; "
                              f"MotionNet splines are CONSTANT, LINEAR or BEZIER")
    return point.interpolation


def write_spline(fcurve, spline: Spline, fps: float) -> None:
    """Fill an empty F-curve with `spline` (frames = seconds * fps), without recalculating
    handles: what is written is what the spline holds."""
    keys = spline.keyframes
    count = len(keys)
    fcurve.extrapolation = spline.extrapolation
    fcurve.auto_smoothing = spline.auto_smoothing
    fcurve.keyframe_points.add(count)
    points = fcurve.keyframe_points
    co = np.array([(k.time * fps, k.value) for k in keys], np.float64)
    left = np.array([(k.handle_left[0] * fps, k.handle_left[1]) for k in keys], np.float64)
    right = np.array([(k.handle_right[0] * fps, k.handle_right[1]) for k in keys], np.float64)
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


def _read_cycles(fcurve, where: str) -> CyclesModifier | None:
    modifiers = list(fcurve.modifiers)
    if not modifiers:
        return None
    first = modifiers[0]
    if len(modifiers) > 1 or first.type != "CYCLES":
        kinds = ", ".join(m.type for m in modifiers)
        raise ConversionError(f"{where}: F-curve {fcurve.data_path} has modifiers {kinds}; "
                              f"a MotionNet spline takes one Cycles modifier only")
    if first.mute or first.use_restricted_range or first.use_influence:
        raise ConversionError(f"{where}: the Cycles modifier of {fcurve.data_path} is muted or "
                              f"has a frame range or influence; MotionNet uses plain repeats")
    return CyclesModifier(first.mode_before, first.mode_after, int(first.cycles_before),
                          int(first.cycles_after))


def _write_cycles(fcurve, cycles: CyclesModifier) -> None:
    modifier = fcurve.modifiers.new("CYCLES")
    modifier.mode_before = cycles.mode_before
    modifier.mode_after = cycles.mode_after
    modifier.cycles_before = cycles.cycles_before
    modifier.cycles_after = cycles.cycles_after


# -- F-curve <-> step function -----------------------------------------------------------
def steps_from_fcurve(fcurve, fps: float, where: str = "") -> tuple[tuple, bool]:
    """(keys, periodic) of a step function's F-curve: (seconds, 0/1) pairs; periodic is a
    plain endless Cycles modifier."""
    points = fcurve.keyframe_points
    if not len(points):
        raise ConversionError(f"{where}: step F-curve {fcurve.data_path} has no keyframes")
    buffer = np.empty(2 * len(points), np.float32)
    points.foreach_get("co", buffer)
    keys = []
    for index, (frame, level) in enumerate(buffer.reshape(-1, 2).astype(np.float64)):
        if level not in (0.0, 1.0):
            raise ConversionError(f"{where}: step key {index} at frame {frame:g} has value "
                                  f"{level:g}; a step function's keys are 0 or 1")
        keys.append((float(frame) / fps, float(level)))
    cycles = _read_cycles(fcurve, where)
    if cycles is not None and cycles != CyclesModifier():
        raise ConversionError(f"{where}: a periodic step function repeats with an endless "
                              f"REPEAT Cycles modifier, not {cycles}")
    return tuple(keys), cycles is not None


def step_frames(keys: Sequence[Sequence[float]], fps: float) -> list[float]:
    """The frames Blender keeps for step keys: seconds * fps as float32 (inf past its range)."""
    with np.errstate(over="ignore"):
        return np.array([float(t) * fps for t, _ in keys], np.float64).astype(
            np.float32).astype(np.float64).tolist()


def write_steps(fcurve, keys: Sequence[Sequence[float]], periodic: bool, fps: float) -> None:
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


def set_periodic(fcurve, periodic: bool) -> None:
    cycles = [m for m in fcurve.modifiers if m.type == "CYCLES"]
    if periodic and not cycles:
        _write_cycles(fcurve, CyclesModifier())
    elif not periodic:
        for modifier in cycles:
            fcurve.modifiers.remove(modifier)


def is_periodic(fcurve) -> bool:
    return any(m.type == "CYCLES" for m in fcurve.modifiers)


def frame_range(fcurves) -> tuple[float, float]:
    """First and last key frame over some F-curves (for views and defaults)."""
    start, end = math.inf, -math.inf
    for fcurve in fcurves:
        low, high = fcurve.range()
        start, end = min(start, low), max(end, high)
    return start, end


# -- the character shows the tree's curves -----------------------------------------------
def assign_to_character(tree, obj) -> None:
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
