"""The add-on registered once for tests/blender, and helpers shared by its tests.

Each test that builds Blender data starts from an empty file (`empty_file`), so datablock
counts and names do not depend on test order.
"""

from __future__ import annotations

import bpy
import pytest
from motionnet import motionnet_addon


@pytest.fixture(scope="session", autouse=True)
def addon():
    motionnet_addon.register()
    yield motionnet_addon
    motionnet_addon.unregister()


@pytest.fixture
def empty_file():
    """An empty file whose scene runs at 60 fps (one animation tick per frame)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 60, 1.0
    return scene


def _splines():
    from motionnet.motionnet_addon.nodes.fcurves import as_stored
    from motionnet.node_tree.spline import (
        CyclesModifier,
        Keyframe,
        Spline,
        with_recalculated_handles,
    )

    # computed handles as Blender computes them (it recalculates them on any edit)
    swing = with_recalculated_handles(Spline((
        Keyframe(0.0, 0.0, "BEZIER", (-0.25, 0.0), (0.25, 0.5), "FREE", "FREE"),
        Keyframe(0.5, 1.5, "LINEAR", (0.375, 1.5), (0.625, 1.5), "VECTOR", "VECTOR", "EASE_IN"),
        Keyframe(0.75, -0.25, "CONSTANT", (0.625, -0.25), (0.875, -0.25), "ALIGNED", "ALIGNED"),
        Keyframe(1.0, 0.5, "BEZIER", (0.875, 0.25), (1.125, 0.75), "AUTO", "AUTO_CLAMPED"),
    ), "LINEAR", CyclesModifier("REPEAT_OFFSET", "MIRROR", 2, 0), "NONE"))
    flat = Spline((Keyframe(0.0, 0.25, "LINEAR"), Keyframe(2.0, 0.75, "LINEAR")))
    return as_stored(swing, 60.0), flat


@pytest.fixture
def every_kind_graph():
    """A graph with every node kind, a nested group, exposed parameters and odd numbers
    (0.1 is not a float32: it survives only if Blender keeps doubles)."""
    from motionnet.node_tree.graph import Graph, Group
    from motionnet.node_tree.kinds import KINDS

    swing, flat = _splines()
    g = Graph(name="every kind", description="all node kinds once")
    g.add("stance", "StepFunction", label="stance state",
          keys=((0.0, 1.0), (0.5, 0.0), (1.0, 1.0)), periodic=True)
    g.add("lift", "StepFunction", keys=((0.25, 0.0), (1.5, 1.0)), periodic=False)
    g.add("swing", "Trajectory", splines=(swing,))
    g.add("foot", "Trajectory", splines=(flat, swing, flat))
    g.add("mocap", "SampledTrajectory", start=0.1, rate=120.0,
          samples=((0.1, 0.2, 0.3), (0.4, 0.5, 0.6)), cyclic=True)
    g.add("arm", "SampledTrajectory", samples=(0.1, 0.7, 0.2))
    g.add("gain", "Constant", value=0.1)
    g.add("lean", "Constant", value=(0.1, 0.0, -0.5))
    g.add("com", "Feedback", channel="com_velocity", component="x")
    g.add("clock", "Time")
    g.add("sum", "Add")
    g.add("product", "Multiply")
    g.add("mod", "Modulation")
    g.add("switch", "Switch")
    g.add("other", "Not")
    g.add("diff", "Subtract")
    g.add("abs", "Abs")
    g.add("clamp", "Clamp", low=-0.3, high=0.3)
    g.add("combine", "CombineVector")
    g.add("separate", "SeparateVector")
    g.add("acc", "Accumulate")
    g.add("first", "Initial")
    g.add("last", "Final")
    g.add("cmp", "Compare", operation=">=", threshold=0.05)
    g.add("gait", "GaitClock", start=0.1, duration=0.35, min_phase=0.45, threshold=20.0,
          first_high=False)
    g.add("cost", "Result", name="total cost")
    g.add("leg", "Group", group="leg")
    g.add("out", "ControlOutput", targets=(
        {"channel": "joint_angle", "target": "left_upper_arm", "component": "y",
         "scale": -1.0},
        {"channel": "joint_angle", "target": "right_upper_arm", "component": "y",
         "scale": 0.1},
    ))
    g.add("lean out", "ControlOutput", targets=(
        {"channel": "root_rotation", "target": None, "component": None,
         "scale": (1.0, -1.0, 0.5)},))
    for source, target in (("stance", "mod.step"), ("swing", "mod.first"), ("arm", "mod.second"),
                           ("stance", "other"), ("other", "switch.step"),
                           ("mod", "switch.first"), ("gain", "sum"), ("switch", "sum"),
                           ("sum", "product"), ("com", "product"), ("product", "clamp"),
                           ("clamp", "out"), ("lean", "diff.a"), ("mocap", "diff.b"),
                           ("diff", "lean out"), ("clock", "combine.x"), ("foot", "separate"),
                           ("separate.y", "abs"), ("abs", "acc"), ("acc", "first"),
                           ("first", "last"), ("last", "cmp.a"), ("gain", "cmp.b"),
                           ("cmp", "cost"), ("lift", "leg.phase"), ("gain", "leg.height"),
                           ("com", "gait.end_high")):
        g.link(source, target)

    inner = Graph()
    inner.add("in", "GroupInput", interface=(("x", "scalar"),))
    inner.add("twice", "Multiply")
    inner.add("two", "Constant", value=2.0)
    inner.add("out", "GroupOutput", interface=(("y", "scalar"),))
    inner.link("in.x", "twice")
    inner.link("two", "twice")
    inner.link("twice", "out.y")
    g.groups["double"] = Group("double", inner, (("x", "scalar"),), (("y", "scalar"),),
                               "twice its input")
    leg = Graph()
    leg.add("in", "GroupInput", interface=(("phase", "step"), ("height", "scalar")))
    leg.add("d", "Group", group="double")
    leg.add("m", "Modulation")
    leg.add("out", "GroupOutput", interface=(("value", "scalar"),))
    leg.link("in.height", "d.x")
    leg.link("in.phase", "m.step")
    leg.link("d.y", "m.first")
    leg.link("m", "out.value")
    g.groups["leg"] = Group("leg", leg, (("phase", "step"), ("height", "scalar")),
                            (("value", "scalar"),), "one leg")
    g.expose("gain", "value", 0.0, 0.5)
    g.expose("swing", "splines[0].keys[1].value", -1.0, 2.0)
    g.expose("stance", "keys[1].time", 0.3, 0.7)
    used = {n.kind for n in g.nodes} | {n.kind for grp in g.groups.values()
                                        for n in grp.graph.nodes}
    assert used == set(KINDS), f"kinds missing from the test graph: {set(KINDS) - used}"
    return g


def pop_frame_rates(data: object) -> list[float]:
    """Take out (and return) every `frame_rate` an exported controller's curves carry, so the
    rest compares with a shipped controller (which has none: it is keyed in seconds)."""
    if isinstance(data, dict):
        found = [data.pop("frame_rate")] if "frame_rate" in data else []
        return found + [rate for value in data.values() for rate in pop_frame_rates(value)]
    if isinstance(data, list):
        return [rate for value in data for rate in pop_frame_rates(value)]
    return []
