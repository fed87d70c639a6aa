"""What the animator sees is what the physics gets (issue 16): random F-curves built as the
Graph Editor builds them go through the real path (the tree's F-curves -> conversion -> Graph
-> Network evaluated at each 60 Hz tick of a 10 s run) at 24, 25, 30 and 60 fps, and at every
tick the engine's value is `FCurve.evaluate(t * fps)`; each setting the engine does not accept
is refused with a ConversionError naming the node, the curve and (for a key) the frame.
"""

from __future__ import annotations

import bpy
import numpy as np
from motionnet.motionnet_addon.errors import ConversionError
from motionnet.motionnet_addon.nodes import fcurves
from motionnet.motionnet_addon.nodes.convert import graph_to_tree, tree_to_graph
from motionnet.node_tree.graph import Graph
from motionnet.node_tree.network import compile_graph

SEED = 16
RATES = (24, 25, 30, 60)
CURVES_PER_RATE = 400  # F-curves (trajectory components and step curves) at each rate
BATCH = 40  # nodes per tree
TICKS = np.arange(601) / 60.0  # every tick of a 10 s run, t = k / 60 s
INTERPOLATIONS = tuple(i.identifier for i in
                       bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items)
EASINGS = ("AUTO", "EASE_IN", "EASE_OUT", "EASE_IN_OUT")
HANDLE_TYPES = ("FREE", "ALIGNED", "VECTOR", "AUTO", "AUTO_CLAMPED")
CYCLE_MODES = ("NONE", "REPEAT", "REPEAT_OFFSET", "MIRROR")
SPLINE_INTERPOLATIONS = ("CONSTANT", "LINEAR", "BEZIER")


def _frames(rng: np.random.Generator, fps: int, count: int) -> list[float]:
    """Increasing key frames mixing whole frames, frames a tick falls on, frames a hair
    (within and just beyond Blender's 1e-4 snapping) before or after a tick, and any."""
    tick = fps / 60.0
    frames: list[float] = []
    frame = float(rng.integers(-30, 90))
    for _ in range(count):
        kind = rng.integers(4)
        if kind == 1:
            frame = round(frame / tick) * tick
        elif kind == 2:
            frame = round(frame / tick) * tick + float(rng.choice((-1.5e-4, -5e-5, 5e-5, 1.5e-4)))
        elif kind == 3:
            frame += float(rng.uniform(0.0, 1.0))
        if frames and frame <= frames[-1] + 0.05:
            frame = frames[-1] + float(rng.integers(1, 40))
        frames.append(float(np.float32(frame)))
        frame += float(rng.choice((1, 5, 12, 30, 60))) * float(rng.integers(1, 3))
    return frames


def _key_curve(fcurve, rng: np.random.Generator, fps: int, step: bool) -> list[str]:
    """Fill `fcurve` as an animator would; returns the reasons the engine must refuse it."""
    points = fcurve.keyframe_points
    points.clear()
    for modifier in list(fcurve.modifiers):
        fcurve.modifiers.remove(modifier)
    count = 1 if rng.random() < 0.05 else int(rng.integers(2, 7))
    frames = _frames(rng, fps, count)
    values = rng.integers(0, 2, count).astype(float) if step else rng.uniform(-5, 5, count)
    reasons = []
    if step and rng.random() < 0.05:
        values[rng.integers(count)] = 0.5
        reasons.append("level")
    if rng.random() < 0.5:  # keyed one by one (Insert Keyframe): Blender's handles and defaults
        for frame, value in zip(frames, values, strict=True):
            points.insert(frame, float(value))
    else:  # added and moved (a script, a paste), then settled by update()
        points.add(count)
        for point, frame, value in zip(points, frames, values, strict=True):
            point.co = (frame, float(value))
            point.handle_left = (frame - 1.0, float(value))
            point.handle_right = (frame + 1.0, float(value))
        fcurve.update()
    fcurve.extrapolation = str(rng.choice(("CONSTANT", "LINEAR")))
    periodic = False
    if rng.random() < 0.5:
        cycles = fcurve.modifiers.new("CYCLES")
        if not step or rng.random() < 0.3:
            cycles.mode_before = str(rng.choice(CYCLE_MODES))
            cycles.mode_after = str(rng.choice(CYCLE_MODES))
            cycles.cycles_before = int(rng.choice((0, 0, 1, 2, 3)))
            cycles.cycles_after = int(rng.choice((0, 0, 1, 2, 3)))
        plain = (cycles.mode_before, cycles.mode_after, cycles.cycles_before,
                 cycles.cycles_after) == ("REPEAT", "REPEAT", 0, 0)
        if step and not plain:
            reasons.append("cycles")
        periodic = True
        if rng.random() < 0.04:
            cycles.use_restricted_range = True
            reasons.append("modifier")
        elif rng.random() < 0.04:
            cycles.mute = True
            reasons.append("modifier")
    if rng.random() < 0.03:
        fcurve.modifiers.new("NOISE")
        reasons.append("modifier")
    odd_key = int(rng.integers(count)) if rng.random() < (0.15 if step else 0.06) else -1
    for index, point in enumerate(points):
        if index == odd_key:  # one key of any interpolation, the easing ones included
            ipo = str(rng.choice(INTERPOLATIONS))
        else:
            ipo = "CONSTANT" if step else str(rng.choice(SPLINE_INTERPOLATIONS))
        point.interpolation = ipo
        point.easing = str(rng.choice(EASINGS))
        point.back, point.amplitude, point.period = rng.uniform(0.5, 3.0, 3)
        shows = index < count - 1 or (fcurve.extrapolation == "LINEAR" and not periodic)
        if step and ipo != "CONSTANT" and shows:
            reasons.append("interpolation")
        if not step and ipo not in SPLINE_INTERPOLATIONS:
            reasons.append("interpolation")
        if not step and rng.random() < 0.5:
            point.handle_left_type = str(rng.choice(HANDLE_TYPES))
            point.handle_right_type = str(rng.choice(HANDLE_TYPES))
    if not step and rng.random() < 0.5:
        fcurve.update()  # the editor recalculates computed handles after an edit
    if not step:
        for point in points:  # dragged handles, overshooting the neighbours at times
            if rng.random() < 0.4:
                x, y = point.co
                reach = float(rng.choice((0.5, 3.0, 40.0)))
                point.handle_left = (x - rng.uniform(0.1, reach), y + rng.normal(0.0, 3.0))
                point.handle_right = (x + rng.uniform(0.1, reach), y + rng.normal(0.0, 3.0))
    if rng.random() < 0.04:
        fcurve.mute = True
        reasons.append("mute")
    return reasons


def _build_batch(rng: np.random.Generator, fps: int, wanted: int):
    """A tree of Trajectory (scalar and vector) and StepFunction nodes with random curves;
    returns (tree, {node: (kind, reasons)}, curves made)."""
    graph = Graph()
    kinds = {}
    made = 0
    index = 0
    while made < wanted:
        kind = str(rng.choice(("scalar", "vector", "step"), p=(0.45, 0.25, 0.3)))
        name = f"n{index}"
        if kind == "step":
            graph.add(name, "StepFunction")
        else:
            graph.add(name, "Trajectory")
        graph.node(name).label = f"{kind} curve {index}"
        kinds[name] = kind
        made += 3 if kind == "vector" else 1
        index += 1
    tree = graph_to_tree(graph)
    expected = {}
    for name, kind in kinds.items():
        node = tree.nodes[name]
        curves = fcurves.node_fcurves(tree, node.curve_name)
        components = 3 if kind == "vector" else 1  # a vector: x, y and z curves
        for component in range(len(curves), components):
            curves.append(fcurves.new_fcurve(tree, node.curve_name, component, node.label))
        reasons = []
        for fcurve in curves:
            reasons += _key_curve(fcurve, rng, fps, kind == "step")
        if rng.random() < 0.03:  # the animator renames a data path in the F-curve panel
            curves[0].data_path = '["renamed"]'
            reasons.append("renamed")
        elif kind == "vector" and rng.random() < 0.05:  # or deletes the y curve
            fcurves.channelbag(tree).fcurves.remove(curves[1])
            reasons.append("missing")
        expected[name] = (kind, reasons)
    return tree, expected, made


def _convert_refusing(tree) -> tuple[Graph, dict[str, str]]:
    """tree_to_graph, taking out each node it refuses (with its message) until it converts."""
    refused = {}
    while True:
        try:
            return tree_to_graph(tree), refused
        except ConversionError as error:
            (name,) = error.nodes
            refused[name] = str(error)
            node = tree.nodes[name]
            fcurves.remove_node_fcurves(tree, node.curve_name)
            tree.nodes.remove(node)


def test_the_engine_follows_the_graph_editor_at_every_tick(empty_file):
    rng = np.random.default_rng(SEED)
    curves_checked = ticks_checked = 0
    worst = 0.0
    refused_by_reason: dict[str, int] = {}
    seen: dict[str, set] = {}
    for fps in RATES:
        empty_file.render.fps, empty_file.render.fps_base = fps, 1.0
        made = 0
        while made < CURVES_PER_RATE:
            tree, expected, count = _build_batch(rng, fps, min(BATCH, CURVES_PER_RATE - made))
            made += count
            labels = {name: tree.nodes[name].label for name in expected}
            graph, refused = _convert_refusing(tree)
            for name, (_, reasons) in expected.items():
                assert (name in refused) == bool(reasons), (name, reasons, refused.get(name))
                if not reasons:
                    continue
                message = refused[name]
                assert repr(labels[name]) in message, message
                assert '["' in message, message  # the curve's data path
                if set(reasons) <= {"interpolation", "level"}:  # a key's setting: its frame
                    assert " frame " in message, message
                reason = next((r for r in reasons if r in ("renamed", "missing")), reasons[0])
                refused_by_reason[reason] = refused_by_reason.get(reason, 0) + 1
            network = compile_graph(graph)
            engine = {name: [] for name in expected if name not in refused}
            for t in TICKS:  # as the simulation does: evaluate the network at the tick
                network.evaluate(float(t), {})
                for name, values in engine.items():
                    values.append(network.evaluators[name].value(float(t)))
            for name, values in engine.items():
                kind = expected[name][0]
                node = tree.nodes[name]
                curves = fcurves.node_fcurves(tree, node.curve_name)
                columns = np.array([v.level for v in values]) if kind == "step" else \
                    np.array(values, dtype=np.float64).reshape(len(TICKS), -1)
                columns = columns.reshape(len(TICKS), -1)
                assert columns.shape[1] == len(curves)
                for component, fcurve in enumerate(curves):
                    _tally(seen, fcurve, kind)
                    blender = np.array([fcurve.evaluate(float(t) * fps) for t in TICKS])
                    ours = columns[:, component]
                    both_nan = np.isnan(blender) & np.isnan(ours)
                    error = np.where(both_nan, 0.0, np.abs(ours - blender)
                                     / np.maximum(1.0, np.abs(blender)))
                    if np.max(error) > 0:
                        bad = int(np.argmax(error))
                        print(f"{fps} fps {node.label} {fcurve.data_path}: tick {bad} "
                              f"(frame {TICKS[bad] * fps}): {ours[bad]!r} vs {blender[bad]!r}")
                    worst = max(worst, float(np.max(error)))
                    curves_checked += 1
                    ticks_checked += len(TICKS)
            bpy.data.node_groups.remove(tree)
    refused = sum(refused_by_reason.values())
    print(f"{curves_checked} F-curves accepted and followed at {ticks_checked} ticks "
          f"({', '.join(map(str, RATES))} fps): max relative error {worst:.3g}; "
          f"{refused} nodes refused: {refused_by_reason}")
    assert curves_checked >= 1000
    assert worst <= float(np.finfo(np.float32).eps)  # float32 rounding at most
    assert refused >= 50 and set(refused_by_reason) == {
        "interpolation", "mute", "modifier", "level", "cycles", "renamed", "missing"}
    # what was followed covers every setting the engine accepts
    assert seen["interpolation"] == set(SPLINE_INTERPOLATIONS)
    assert seen["step interpolation"] == {"CONSTANT"}
    assert seen["handle"] == set(HANDLE_TYPES) and seen["easing"] == set(EASINGS)
    assert seen["cycles"] >= {(a, b) for a in CYCLE_MODES for b in CYCLE_MODES} - {
        ("NONE", "NONE")}
    assert seen["counts"] >= {0, 1, 2, 3} and seen["extrapolation"] == {"CONSTANT", "LINEAR"}


def _tally(seen: dict[str, set], fcurve, kind: str) -> None:
    """Note the settings of a curve the engine followed."""
    points = fcurve.keyframe_points
    if kind == "step":  # (a last key's interpolation that never shows is allowed)
        seen.setdefault("step interpolation", set()).update(
            p.interpolation for p in list(points)[:-1])
    else:
        seen.setdefault("interpolation", set()).update(p.interpolation for p in points)
    seen.setdefault("handle", set()).update(p.handle_left_type for p in points)
    seen.setdefault("easing", set()).update(p.easing for p in points)
    seen.setdefault("extrapolation", set()).add(fcurve.extrapolation)
    for modifier in fcurve.modifiers:
        seen.setdefault("cycles", set()).add((modifier.mode_before, modifier.mode_after))
        seen.setdefault("counts", set()).update((modifier.cycles_before, modifier.cycles_after))

