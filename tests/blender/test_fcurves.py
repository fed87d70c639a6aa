"""Trajectory splines and step functions as F-curves: lossless both ways, equal evaluation."""

from __future__ import annotations

import bpy
import numpy as np
import pytest
from motionnet.motionnet_addon.errors import ConversionError
from motionnet.motionnet_addon.nodes import fcurves
from motionnet.motionnet_addon.nodes import tree as nodes
from motionnet.motionnet_addon.nodes.convert import graph_to_tree, tree_to_graph
from motionnet.node_tree.graph import Graph
from motionnet.node_tree.kinds import step_at
from motionnet.node_tree.spline import (
    CYCLE_MODES,
    HANDLE_TYPES,
    INTERPOLATIONS,
    Keyframe,
    Spline,
    evaluate_many,
    recalculate_handles,
)

SEED = 6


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
        # anywhere, keys and a hair from them included: the spline is evaluated in frames
        frames = np.concatenate([rng.uniform(-80.0, 250.0, 40), keys, keys + 5e-5,
                                 keys - 2e-4])
        expected = np.array([fcurve.evaluate(f) for f in frames])
        error = np.abs(evaluate_many(spline, frames / fps) - expected)
        worst = max(worst, float(np.max(error)))
    print(f"max |spline(t) - fcurve(t * fps)| at {fps:.3f} fps: {worst:.2g}")
    assert worst == 0.0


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


# -- issue 16: what the engine evaluates at a tick is what the Graph Editor shows -------------
def _ticks_error(tree, name: str, fps: float, seconds: float = 10.0) -> float:
    """Largest |engine - FCurve.evaluate(t * fps)| over the 60 Hz ticks of a run, through
    tree -> Graph -> Network as the simulation evaluates it."""
    from motionnet.node_tree.network import compile_graph

    network = compile_graph(tree_to_graph(tree, fps=fps))
    curves = fcurves.node_fcurves(tree, tree.nodes[name].curve_name)
    worst = 0.0
    for k in range(int(seconds * 60) + 1):
        t = k / 60.0
        network.evaluate(t, {})
        value = network.evaluators[name].value(t)
        values = (value.level,) if hasattr(value, "level") else \
            value if isinstance(value, tuple) else (value,)
        for fcurve, ours in zip(curves, values, strict=True):
            worst = max(worst, abs(ours - fcurve.evaluate(t * fps)))
    return worst


def _trajectory_tree(keys, fps: float = 60.0, label: str = "hip swing", **settings):
    """A tree with one scalar Trajectory whose F-curve has `keys` [(frame, value, ipo)]."""
    graph = Graph()
    graph.add("swing", "Trajectory", splines=(Spline(recalculate_handles(
        (Keyframe(0.0, 0.0), Keyframe(1.0, 1.0)))),))
    graph.node("swing").label = label
    tree = graph_to_tree(graph, fps=fps)
    (fcurve,) = fcurves.node_fcurves(tree, tree.nodes["swing"].curve_name)
    fcurve.keyframe_points.clear()
    for frame, value, ipo in keys:
        point = fcurve.keyframe_points.insert(frame, value)
        point.interpolation = ipo
    for name, value in settings.items():
        setattr(fcurve, name, value)
    fcurve.update()
    return tree, fcurve


def _cycles(fcurve, before: str, after: str, count_before: int = 0, count_after: int = 0):
    modifier = fcurve.modifiers.new("CYCLES")
    modifier.mode_before, modifier.mode_after = before, after
    modifier.cycles_before, modifier.cycles_after = count_before, count_after


def test_a_muted_fcurve_is_refused_naming_node_and_curve(empty_file):
    tree, fcurve = _trajectory_tree([(0, 0.0, "BEZIER"), (30, 1.0, "BEZIER")])
    fcurve.mute = True
    with pytest.raises(ConversionError, match=r"node 'hip swing' \('swing'\): curve "
                       r"'\[\"mn_hip_swing_0\"\]' .*is muted"):
        tree_to_graph(tree, fps=60.0)


def test_easing_interpolations_are_refused_naming_the_frame(empty_file):
    tree, fcurve = _trajectory_tree([(0, 0.0, "BEZIER"), (12.5, 1.0, "ELASTIC"),
                                     (30, 0.0, "BEZIER")])
    with pytest.raises(ConversionError, match=r"'hip swing'.*mn_hip_swing_0.*the key at "
                       r"frame 12\.5 uses ELASTIC"):
        tree_to_graph(tree, fps=60.0)


def _step_tree(levels, ipos, extrapolation="CONSTANT", periodic=False, fps=60.0):
    graph = Graph()
    graph.add("stance", "StepFunction", keys=tuple((i * 0.5, level)
                                                   for i, level in enumerate(levels)),
              periodic=periodic)
    graph.node("stance").label = "left stance"
    tree = graph_to_tree(graph, fps=fps)
    (fcurve,) = fcurves.node_fcurves(tree, tree.nodes["stance"].curve_name)
    for point, ipo in zip(fcurve.keyframe_points, ipos, strict=True):
        point.interpolation = ipo
    fcurve.extrapolation = extrapolation
    return tree, fcurve


@pytest.mark.parametrize(("ipos", "extrapolation", "frame"), [
    (("LINEAR", "CONSTANT", "CONSTANT"), "CONSTANT", "0.0"),
    (("CONSTANT", "BEZIER", "CONSTANT"), "CONSTANT", "30.0"),
    (("CONSTANT", "CONSTANT", "BEZIER"), "LINEAR", "60.0"),
])
def test_a_step_function_that_is_not_constant_is_refused(empty_file, ipos, extrapolation,
                                                          frame):
    """Linear keys (0.99 off) or a Bezier end under Linear extrapolation (3.5 off)."""
    tree, _ = _step_tree((1.0, 0.0, 1.0), ipos, extrapolation)
    with pytest.raises(ConversionError, match=rf"'left stance'.*curve '\[\"mn_left_stance_0"
                       rf"\"\]'.*key at frame {frame} uses .* step function's keys are "
                       rf"Constant"):
        tree_to_graph(tree, fps=60.0)


def test_a_step_functions_unseen_last_key_and_its_edges_follow_blender(empty_file):
    tree, fcurve = _step_tree((1.0, 0.0, 0.0), ("CONSTANT", "CONSTANT", "BEZIER"),
                              "CONSTANT", periodic=True, fps=24.0)
    assert _ticks_error(tree, "stance", 24.0) == 0.0  # REPEAT ends on the last key's level


def test_a_vector_without_its_y_curve_or_a_renamed_curve_is_refused(empty_file):
    tree, fcurve = _trajectory_tree([(0, 0.0, "BEZIER"), (30, 1.0, "BEZIER")])
    node = tree.nodes["swing"]
    fcurves.new_fcurve(tree, node.curve_name, 2, node.label).keyframe_points.insert(0, 1.0)
    with pytest.raises(ConversionError, match=r"'hip swing'.*no curve '\[\"mn_hip_swing_1"
                       r"\"\]' \(y\); a vector trajectory has an x, y and z curve"):
        tree_to_graph(tree, fps=60.0)
    assert "(y)" in nodes.check_tree(tree) and node.motionnet_error
    fcurves.remove_node_fcurves(tree, node.curve_name)
    other = fcurves.new_fcurve(tree, "mn_other", 0, node.label)
    other.keyframe_points.insert(0, 1.0)
    with pytest.raises(ConversionError, match=r"'hip swing'.*no F-curve '\[\"mn_hip_swing_0"
                       r"\"\]'.*renamed; its group holds .*mn_other_0"):
        tree_to_graph(tree, fps=60.0)


@pytest.mark.parametrize("fps", [24.0, 25.0, 30.0, 60.0])
def test_snapping_onto_a_key_is_blenders_1e4_frames(empty_file, fps):
    """A CONSTANT step 5e-5 frames after a tick's frame (Blender snaps onto it) and one 0.003
    frames after (well within 1e-4 s, where Blender does not snap)."""
    tick = fps / 60.0
    tree, _ = _trajectory_tree([(0.0, 0.0, "CONSTANT"), (30 * tick + 5e-5, 2.0, "CONSTANT"),
                                (60 * tick + 0.003, -1.0, "CONSTANT"), (90 * tick, 3.0,
                                                                         "CONSTANT")], fps)
    assert _ticks_error(tree, "swing", fps, 2.0) == 0.0


@pytest.mark.parametrize(("before", "after", "counts"), [
    ("MIRROR", "MIRROR", (0, 0)), ("REPEAT", "REPEAT", (0, 0)),
    ("REPEAT_OFFSET", "REPEAT_OFFSET", (0, 0)), ("MIRROR", "REPEAT", (1, 2)),
    ("REPEAT", "MIRROR", (3, 1)),
])
@pytest.mark.parametrize("fps", [24.0, 60.0])
def test_cycles_at_exact_ticks_follow_blender(empty_file, before, after, counts, fps):
    """Periods on whole frames put ticks exactly on repeated keys: MIRROR's parity, the end
    of counted repeats and REPEAT's value at a period's end are Blender's."""
    tree, fcurve = _trajectory_tree([(37.0, 0.5, "BEZIER"), (49.1, 2.5, "LINEAR"),
                                     (61.2, -1.4, "BEZIER")], fps, extrapolation="LINEAR")
    _cycles(fcurve, before, after, *counts)
    assert _ticks_error(tree, "swing", fps) == 0.0


def test_bezier_handles_past_the_next_key_are_shortened_as_blender_does(empty_file):
    tree, fcurve = _trajectory_tree([(0.0, 0.0, "BEZIER"), (10.0, 1.0, "BEZIER"),
                                     (14.0, -2.0, "BEZIER")], 24.0)
    points = fcurve.keyframe_points
    for point in points:
        point.handle_left_type = point.handle_right_type = "FREE"
    points[0].handle_right = (25.0, 4.0)  # far past the next key
    points[1].handle_left = (-8.0, -3.0)
    points[1].handle_right = (30.0, 2.0)
    assert _ticks_error(tree, "swing", 24.0, 1.0) == 0.0


def test_curves_are_named_after_the_label_and_follow_a_relabel(empty_file):
    tree, fcurve = _trajectory_tree([(0, 0.0, "BEZIER"), (30, 1.0, "BEZIER")])
    node = tree.nodes["swing"]
    assert fcurve.data_path == '["mn_hip_swing_0"]' and fcurve.group.name == "hip swing"
    armature = bpy.data.objects.new("character", bpy.data.armatures.new("character"))
    bpy.context.scene.collection.objects.link(armature)
    fcurves.assign_to_character(tree, armature)
    node.label = "knee bend"
    nodes.tree_changed(tree)
    (renamed,) = fcurves.node_fcurves(tree, node.curve_name)
    assert renamed.data_path == '["mn_knee_bend_0"]' and renamed.group.name == "knee bend"
    assert "mn_knee_bend_0" in armature.keys() and "mn_hip_swing_0" not in armature.keys()
    second = tree.nodes.new(nodes.node_idname("Trajectory"))
    second.label = "knee bend"
    nodes.tree_changed(tree)
    assert second.curve_name == "mn_knee_bend.2"  # unique-ified
    assert tree_to_graph(tree, fps=60.0).node("swing").properties["splines"]


def test_curves_saved_under_old_names_still_load(empty_file):
    """Files made before curves followed labels hold `mn_Trajectory.2`-style names."""
    tree, fcurve = _trajectory_tree([(0, 0.0, "BEZIER"), (30, 1.0, "BEZIER")], label="")
    node = tree.nodes["swing"]
    fcurve.data_path = '["mn_Trajectory.2_0"]'
    node.curve_name = "mn_Trajectory.2"
    spline = tree_to_graph(tree, fps=60.0).node("swing").properties["splines"][0]
    assert spline.keyframes[1].value == 1.0


def test_keys_out_of_order_are_refused_naming_their_frames(empty_file):
    tree, fcurve = _trajectory_tree([(0, 0.0, "BEZIER"), (12, 1.0, "BEZIER"),
                                     (30, 0.0, "BEZIER")])
    fcurve.keyframe_points[2].co = (12.0, 2.0)  # a script, without update()
    with pytest.raises(ConversionError, match=r"'hip swing'.*the key at frame 12\.0 is not "
                       r"after the key at frame 12\.0"):
        tree_to_graph(tree, fps=60.0)


def test_curves_a_vector_adds_join_the_nodes_group(empty_file):
    tree, fcurve = _trajectory_tree([(0, 0.0, "BEZIER"), (30, 1.0, "BEZIER")])
    node = tree.nodes["swing"]
    stray = fcurves.new_fcurve(tree, node.curve_name, 1, node.name)  # grouped by node name
    fcurves.new_fcurve(tree, node.curve_name, 2, "hip swing")
    assert stray.group.name == "swing"
    nodes.tree_changed(tree)
    assert stray.group.name == "hip swing" and fcurve.group.name == "hip swing"
