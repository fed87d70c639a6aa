"""Trajectory splines and step functions as F-curves: lossless both ways, equal evaluation."""

from __future__ import annotations

import bpy
import numpy as np
import pytest

from motionnet_addon import fcurves, nodes
from motionnet_addon.convert import graph_to_tree, tree_to_graph
from node_tree.graph import Graph
from node_tree.kinds import step_at
from node_tree.spline import (
    CYCLE_MODES,
    HANDLE_TYPES,
    INTERPOLATIONS,
    Keyframe,
    Spline,
    evaluate_many,
    recalculate_handles,
)

SEED = 6
# Blender evaluates in frames, node_tree in seconds: the same rule on float32 numbers of a
# different scale, so results differ by float32 rounding: measured up to 2e-5 relative on
# steep Bezier segments, where one float32 step of the curve parameter moves the value most.
EVALUATION_TOLERANCE = 1e-4


@pytest.fixture
def tree(empty_file):
    return bpy.data.node_groups.new("curves", nodes.TREE_IDNAME)


def _random_fcurve(tree, rng, index: int):
    """A Blender-made F-curve (settled by update()), like an animator's."""
    count = int(rng.integers(2, 8))
    fcurve = fcurves.new_fcurve(tree, "mn_random", index, "random")
    fcurve.extrapolation = str(rng.choice(("CONSTANT", "LINEAR")))
    fcurve.auto_smoothing = str(rng.choice(("NONE", "CONT_ACCEL")))
    if rng.random() < 0.6:
        modifier = fcurve.modifiers.new("CYCLES")
        modifier.mode_before = str(rng.choice(CYCLE_MODES))
        modifier.mode_after = str(rng.choice(CYCLE_MODES))
        modifier.cycles_before = int(rng.choice((0, 0, 1, 3)))
        modifier.cycles_after = int(rng.choice((0, 0, 2)))
    frames = np.cumsum(rng.uniform(2.0, 30.0, count)) - 10.0
    fcurve.keyframe_points.add(count)
    for point, frame in zip(fcurve.keyframe_points, frames, strict=True):
        value = rng.uniform(-5.0, 5.0)
        point.co = (frame, value)
        point.interpolation = str(rng.choice(INTERPOLATIONS))
        point.handle_left_type = str(rng.choice(HANDLE_TYPES))
        point.handle_right_type = str(rng.choice(HANDLE_TYPES))
        point.handle_left = (frame - rng.uniform(0.5, 10.0), value + rng.normal(0.0, 2.0))
        point.handle_right = (frame + rng.uniform(0.5, 10.0), value + rng.normal(0.0, 2.0))
        point.easing = str(rng.choice(("AUTO", "EASE_IN", "EASE_OUT", "EASE_IN_OUT")))
    fcurve.update()
    return fcurve


def _state(fcurve) -> tuple:
    count = len(fcurve.keyframe_points)
    arrays = []
    for name in ("co", "handle_left", "handle_right"):
        buffer = np.empty(2 * count, np.float32)
        fcurve.keyframe_points.foreach_get(name, buffer)
        arrays.append(buffer.tobytes())
    enums = [(p.interpolation, p.handle_left_type, p.handle_right_type, p.easing)
             for p in fcurve.keyframe_points]
    modifiers = [(m.type, m.mode_before, m.mode_after, m.cycles_before, m.cycles_after)
                 for m in fcurve.modifiers]
    return (*arrays, enums, modifiers, fcurve.extrapolation, fcurve.auto_smoothing)


@pytest.mark.parametrize("fps", [60.0, 24.0, 30000 / 1001])
def test_fcurve_to_spline_to_fcurve_is_bit_exact(tree, fps):
    rng = np.random.default_rng(SEED)
    worst = 0.0
    for index in range(150):
        fcurve = _random_fcurve(tree, rng, index)
        spline = fcurves.spline_from_fcurve(fcurve, fps)
        copy = fcurves.new_fcurve(tree, "mn_copy", index, "copy")
        fcurves.write_spline(copy, spline, fps)
        assert _state(copy) == _state(fcurve)
        keys = np.array([k.co[0] for k in fcurve.keyframe_points])
        frames = np.concatenate([_away_from_snapping(rng.uniform(-80.0, 250.0, 40), keys, fps),
                                 keys])
        expected = np.array([fcurve.evaluate(f) for f in frames])
        error = np.abs(evaluate_many(spline, frames / fps) - expected) / np.maximum(
            1.0, np.abs(expected))
        worst = max(worst, float(np.max(error)))
    print(f"max relative |spline(t) - fcurve(t * fps)| at {fps:.3f} fps: {worst:.2g}")
    assert worst < EVALUATION_TOLERANCE


def _away_from_snapping(frames: np.ndarray, keys: np.ndarray, fps: float) -> np.ndarray:
    """Frames further than 2e-4 s from every key and its repeats: within KEY_SNAP_DISTANCE
    (1e-4, in each side's own unit) node_tree snaps onto a key in seconds where Blender only
    snaps within 1e-4 frames (README: a difference of at most |slope| * 1e-4 s)."""
    period = keys[-1] - keys[0]
    shifts = np.arange(-30, 31)[:, None] * period if period > 0 else np.zeros((1, 1))
    repeated = (keys[None, :] + shifts).ravel()
    distance = np.min(np.abs(frames[:, None] - repeated[None, :]), axis=1) / fps
    return frames[distance > 2e-4]


def test_spline_to_fcurve_rounds_times_to_float32_frames(tree):
    keys = recalculate_handles((Keyframe(0.0, 0.1), Keyframe(0.37, 1.0), Keyframe(1.1, -0.4)))
    spline = Spline(keys, cycles=None)
    fcurve = fcurves.new_fcurve(tree, "mn_headless", 0, "headless")
    fcurves.write_spline(fcurve, spline, 60.0)
    back = fcurves.spline_from_fcurve(fcurve, 60.0)
    assert back == fcurves.as_stored(spline, 60.0)
    for ours, theirs in zip(back.keyframes, spline.keyframes, strict=True):
        assert ours.time == pytest.approx(theirs.time, rel=1e-7, abs=1e-9)


def test_step_function_is_a_constant_fcurve_with_cycles(tree):
    graph = Graph()
    graph.add("stance", "StepFunction", keys=((0.0, 1.0), (0.4, 0.0), (1.0, 1.0)),
              periodic=True)
    tree = graph_to_tree(graph, fps=60.0)
    node = tree.nodes["stance"]
    (fcurve,) = fcurves.node_fcurves(tree, node.curve_name)
    assert {p.interpolation for p in fcurve.keyframe_points} == {"CONSTANT"}
    assert [m.type for m in fcurve.modifiers] == ["CYCLES"]
    keys = graph.node("stance").properties["keys"]
    for frame in np.arange(-100.0, 200.0) + 0.5:  # off the keys: see README on step edges
        assert fcurve.evaluate(frame) == step_at(keys, True, frame / 60.0).level
    node.periodic = False  # the switch is the modifier
    assert not len(fcurve.modifiers)
    assert tree_to_graph(tree, fps=60.0).node("stance").properties["periodic"] is False


def test_a_step_key_that_is_not_0_or_1_is_an_error_on_the_node(tree):
    graph = Graph()
    graph.add("stance", "StepFunction")
    graph.add("out", "ControlOutput", targets=[{"channel": "stance_state"}])
    graph.link("stance", "out")
    tree = graph_to_tree(graph, fps=60.0)
    (fcurve,) = fcurves.node_fcurves(tree, tree.nodes["stance"].curve_name)
    fcurve.keyframe_points[1].co[1] = 0.7
    message = nodes.check_tree(tree)
    assert "value 0.7" in message and tree.nodes["stance"].motionnet_error == message


def test_curves_animate_the_characters_custom_properties(tree):
    graph = Graph()
    graph.add("lift", "Trajectory", splines=(Spline(recalculate_handles(
        (Keyframe(0.0, 0.0), Keyframe(0.5, 1.0), Keyframe(1.0, 0.0)))),))
    tree = graph_to_tree(graph, fps=60.0)
    armature = bpy.data.objects.new("character", bpy.data.armatures.new("character"))
    bpy.context.scene.collection.objects.link(armature)
    fcurves.assign_to_character(tree, armature)
    assert armature.animation_data.action == tree.motionnet_action
    (fcurve,) = fcurves.node_fcurves(tree, tree.nodes["lift"].curve_name)
    name = fcurves.property_name(fcurve)
    bpy.context.scene.frame_set(20)
    assert armature[name] == pytest.approx(fcurve.evaluate(20.0), abs=1e-6)
    # an edit in the Graph Editor is what the next simulation uses
    fcurve.keyframe_points[1].co = (30.0, 2.0)
    fcurve.update()
    spline = tree_to_graph(tree, fps=60.0).node("lift").properties["splines"][0]
    assert spline.keyframes[1].value == 2.0
