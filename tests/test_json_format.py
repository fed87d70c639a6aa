"""The controller file format: exact round trips, the generated schema, errors with JSON paths,
robustness against corrupted files, and migration of version-1 files."""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from jsonschema import Draft202012Validator
from motionnet.node_tree import json_format as jf
from motionnet.node_tree.errors import FormatError, SplineError
from motionnet.node_tree.graph import Frame, Graph, Group, Reroute
from motionnet.node_tree.kinds import KINDS, StepKeys
from motionnet.node_tree.network import ChannelKey, compile_graph
from motionnet.node_tree.spline import (
    CYCLE_MODES,
    EASINGS,
    EXTRAPOLATIONS,
    HANDLE_TYPES,
    INTERPOLATIONS,
    CyclesModifier,
    Keyframe,
    Spline,
    with_recalculated_handles,
)

SETTINGS = settings(max_examples=120, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


# -- a controller that uses every node kind ---------------------------------------------------
def leg_group() -> Group:
    """Swing height = clamp(lift x gain): one leg network, instantiated for both legs."""
    inner = Graph()
    inner.add("in", "GroupInput", interface=(("lift", "scalar"), ("gain", "scalar")))
    inner.add("times", "Multiply")
    inner.add("limit", "Clamp", low=0.0, high=0.25)
    inner.add("out", "GroupOutput", interface=(("height", "scalar"),))
    inner.link("in.lift", "times.values")
    inner.link("in.gain", "times.values")
    inner.link("times", "limit.value")
    inner.link("limit", "out.height")
    return Group("leg", inner, inputs=(("lift", "scalar"), ("gain", "scalar")),
                 outputs=(("height", "scalar"),), description="one leg's swing height")


def hip_spline() -> Spline:
    """BEZIER keys with Blender's auto-clamped and vector handles, repeated with offset."""
    keys = (Keyframe(0.0, 0.0), Keyframe(0.25, 0.6),
            Keyframe(0.5, 0.1, handle_left_type="VECTOR", handle_right_type="VECTOR"),
            Keyframe(1.0, 0.2))
    return with_recalculated_handles(
        Spline(keys, "LINEAR", CyclesModifier("REPEAT_OFFSET", "REPEAT_OFFSET")))


def foot_splines() -> tuple[Spline, Spline, Spline]:
    """LINEAR, CONSTANT and hand-set FREE/ALIGNED BEZIER keys; a counted mirror cycle."""
    x = Spline((Keyframe(0.0, 0.1, "LINEAR"), Keyframe(0.4, 0.3, "LINEAR"),
                Keyframe(1.0, 0.1, "LINEAR")), "LINEAR", CyclesModifier("MIRROR", "REPEAT", 0, 2))
    y = Spline((Keyframe(0.0, 0.0, "CONSTANT"), Keyframe(0.5, 0.05, "CONSTANT"),
                Keyframe(1.0, 0.0, "CONSTANT")))
    z = Spline((Keyframe(0.0, 0.0, "BEZIER", (-0.1, 0.0), (0.1, 0.2), "FREE", "FREE"),
                Keyframe(0.6, 0.15, "BEZIER", (0.5, 0.2), (0.7, 0.1), "ALIGNED", "ALIGNED",
                         easing="EASE_IN"),
                Keyframe(1.0, 0.0, "LINEAR")),
               "CONSTANT", CyclesModifier("REPEAT", "REPEAT"), auto_smoothing="NONE")
    return x, y, z


def rich_graph() -> Graph:
    g = Graph(name="every kind", description="walk-like controller using every node kind",
              groups={"leg": leg_group()})
    g.add("stance", "StepFunction", label="left stance",
          keys=((0.0, 1.0), (0.5, 0.0), (1.0, 1.0)), periodic=True)
    g.add("swing", "Not")
    g.link("stance", "swing")
    g.add("hip", "Trajectory", splines=(hip_spline(),))
    g.add("foot", "Trajectory", splines=foot_splines())
    g.add("lean", "SampledTrajectory", start=0.1, rate=30.0, cyclic=True,
          samples=tuple(0.05 * math.sin(i / 2.0) for i in range(12)))
    g.add("mocap", "SampledTrajectory", rate=10.0,
          samples=tuple((0.1 * i, -0.02 * i, 0.3 / (i + 1)) for i in range(5)))
    g.add("gain", "Constant", value=0.3)
    g.add("offset", "Constant", value=(0.1, -0.2, 0.05))
    g.add("clock", "Time")
    g.add("com vel", "Feedback", channel="com_velocity")
    g.add("com vel x", "Feedback", channel="com_velocity", component="x")
    g.add("torque", "Feedback", channel="total_torque")
    g.add("height", "Feedback", channel="root_height")
    g.add("com", "Feedback", channel="com_world_position")
    g.add("hip phase", "Modulation")
    g.link("stance", "hip phase.step")
    g.link("hip", "hip phase.first")
    g.link("lean", "hip phase.second")
    g.add("foot path", "Switch")
    g.link("swing", "foot path.step")
    g.link("foot", "foot path.first")
    g.link("mocap", "foot path.second")
    g.add("sum", "Add")
    for source in ("foot path", "offset", "com vel"):
        g.link(source, "sum.values")
    g.add("scaled", "Multiply")
    g.link("sum", "scaled.values")
    g.link("gain", "scaled.values")
    g.add("error", "Subtract")
    g.link("scaled", "error.a")
    g.link("com vel", "error.b")
    g.add("speed", "Abs")
    g.link("com vel x", "speed")
    g.add("limited", "Clamp", low=-0.5, high=0.5)
    g.link("hip phase", "limited")
    g.add("parts", "SeparateVector")
    g.link("error", "parts")
    g.add("combined", "CombineVector")
    g.link("limited", "combined.x")
    g.link("speed", "combined.y")
    g.link("clock", "combined.z")
    g.add("left leg", "Group", group="leg")
    g.link("parts.z", "left leg.lift")
    g.link("gain", "left leg.gain")
    g.add("right leg", "Group", group="leg")
    g.link("parts.x", "right leg.lift")
    g.link("speed", "right leg.gain")
    g.add("effort", "Accumulate")
    g.link("torque", "effort")
    g.add("start", "Initial")
    g.link("com", "start")
    g.add("end", "Final")
    g.link("com", "end")
    g.add("travel", "Subtract")
    g.link("end", "travel.a")
    g.link("start", "travel.b")
    g.add("travel parts", "SeparateVector")
    g.link("travel", "travel parts")
    g.add("upright", "Compare", operation=">", threshold=0.8)
    g.link("height", "upright.a")
    g.add("faster", "Compare", operation="<=")
    g.link("speed", "faster.a")
    g.link("clock", "faster.b")
    g.add("steps", "GaitClock", start=0.2, duration=0.4, min_phase=0.3, threshold=0.85)
    g.link("height", "steps.end_high")
    g.link("speed", "steps.end_low")
    g.add("effort result", "Result", name="effort")
    g.link("effort", "effort result")
    g.add("distance", "Result", name="distance")
    g.link("travel parts.x", "distance")
    outputs = {
        "stance out": ("stance", ({"channel": "stance_state"},)),
        "balance out": ("upright", ({"channel": "balance"},)),
        "hip out": ("limited", (
            {"channel": "joint_angle", "target": "right_thigh", "component": "y", "scale": -1.0},
            {"channel": "joint_angle", "target": "left_thigh", "component": "y"})),
        "foot out": ("combined", ({"channel": "effector_position", "target": "left_foot",
                                   "scale": (1.0, -1.0, 1.0)},)),
        "leg out": ("left leg.height", ({"channel": "effector_position",
                                         "target": "right_foot", "component": "z"},)),
        "stiffness out": ("right leg.height", ({"channel": "stiffness"},)),
        "desired out": ("error", ({"channel": "desired_com_velocity", "scale": 0.5},)),
        "gravity out": ("faster", ({"channel": "gravity_compensation",
                                    "target": "left_thigh"},)),
        "frame out": ("steps", ({"channel": "character_frame", "target": "right_thigh"},)),
    }
    for node_id, (source, targets) in outputs.items():
        full = tuple({"target": None, "component": None, "scale": 1.0, **t} for t in targets)
        g.add(node_id, "ControlOutput", targets=full)
        g.link(source, node_id)
    g.expose("gain", "value", 0.0, 1.0)
    g.expose("offset", "value[1]", -0.5, 0.5)
    g.expose("limited", "high", 0.2, 1.0)
    g.expose("stance", "keys[1].time", 0.3, 0.7)
    g.expose("hip", "splines[0].keys[1].value", 0.0, 1.0)
    return g


def feedback(tick: int) -> dict:
    """Feedback that changes every tick, as the physics' would."""
    s = math.sin(0.37 * tick)
    return {"com_velocity": (0.8 + 0.3 * s, -0.1 * s, 0.05 * math.cos(tick)),
            "total_torque": 40.0 + 7.0 * s, "root_height": 0.9 - 0.15 * abs(s),
            "com_world_position": (0.01 * tick, 0.002 * s, 0.95)}


def run(graph: Graph, ticks: int = 200) -> list:
    net = compile_graph(graph)
    trace = []
    for tick in range(ticks):
        trace.append(net.evaluate(tick / 60.0 + 0.013 * (tick % 3), feedback(tick)))
        trace.append(net.result_values())
    return trace


def exact(trace: list) -> list:
    """Values by repr, so equality means the same bits (and NaN equals NaN)."""
    return [sorted((str(k), repr(v)) for k, v in step.items()) for step in trace]


GRAPH = rich_graph()
TEXT = jf.dumps(GRAPH)
DOC = json.loads(TEXT)
SCHEMA = json.loads(jf.SCHEMA_PATH.read_text(encoding="utf-8"))
VALIDATOR = Draft202012Validator(SCHEMA)


def node_index(doc: dict, node_id: str) -> int:
    return next(i for i, n in enumerate(doc["nodes"]) if n["id"] == node_id)


def read_error(doc_or_text) -> FormatError:
    text = doc_or_text if isinstance(doc_or_text, str) else json.dumps(doc_or_text)
    with pytest.raises(FormatError) as error:
        jf.loads(text)
    assert error.value.path.startswith("$")
    return error.value


# -- round trip --------------------------------------------------------------------------------
def test_the_graph_uses_every_node_kind() -> None:
    used = {n.kind for n in GRAPH.nodes} | {
        n.kind for group in GRAPH.groups.values() for n in group.graph.nodes}
    assert used == set(KINDS)
    compile_graph(GRAPH)
    kinds = {k.interpolation for n in GRAPH.nodes if n.kind == "Trajectory"
             for s in n.properties["splines"] for k in s.keyframes}
    assert kinds == {"BEZIER", "LINEAR", "CONSTANT"}


def test_round_trip_is_equal_and_evaluates_to_the_same_bits(tmp_path) -> None:
    loaded = jf.loads(TEXT)
    assert loaded == GRAPH
    assert jf.dumps(loaded) == TEXT
    jf.save(GRAPH, tmp_path / "walk.json")
    assert jf.load(tmp_path / "walk.json") == GRAPH
    original, again = run(GRAPH), run(loaded)
    assert exact(original) == exact(again)
    assert original == again
    # the trace is not trivial: outputs move over time and with feedback
    foot = {repr(step[next(k for k in step if str(k) == "effector_position[left_foot]")])
            for step in original[::2]}
    assert len(foot) > 100


def test_file_text_is_stable_and_readable() -> None:
    assert TEXT.startswith('{\n  "schema_version": 2,\n  "name": "every kind",')
    assert TEXT.endswith("}\n")
    assert '"handle_left": [' in TEXT and '"from": ["stance", "step"]' in TEXT
    assert list(DOC["groups"]) == sorted(DOC["groups"])
    assert [n["id"] for n in DOC["nodes"]] == [n.id for n in GRAPH.nodes]
    # handles computed in float32 are written exactly (repr), not rounded for display
    handle = GRAPH.node("hip").properties["splines"][0].keyframes[1].handle_right[1]
    assert repr(handle) in TEXT and len(repr(handle)) > 8


def test_normalised_makes_any_authoring_style_round_trip() -> None:
    g = Graph()
    g.add("c", "Constant", value=[1.0, 2.0, 3.0])
    g.add("out", "ControlOutput", targets=[{"channel": "desired_com_velocity",
                                            "scale": [1, -1, 1]}])
    g.link("c", "out")
    loaded = jf.loads(jf.dumps(g))
    assert loaded != g  # lists and partial targets become tuples and full targets
    assert loaded == jf.normalised(g)
    assert loaded.node("out").properties["targets"][0] == {
        "channel": "desired_com_velocity", "target": None, "component": None,
        "scale": (1.0, -1.0, 1.0)}
    assert exact(run(g, 5)) == exact(run(loaded, 5))


finite = st.floats(-1e6, 1e6, allow_nan=False, width=32)


@st.composite
def splines(draw) -> Spline:
    times = sorted(draw(st.sets(st.floats(-100, 100, width=32), min_size=1, max_size=5)))
    keys = []
    for time in times:
        keys.append(Keyframe(
            time, draw(finite), draw(st.sampled_from(INTERPOLATIONS)),
            (time - draw(st.floats(0, 2, width=32)), draw(finite)),
            (time + draw(st.floats(0, 2, width=32)), draw(finite)),
            draw(st.sampled_from(HANDLE_TYPES)), draw(st.sampled_from(HANDLE_TYPES)),
            draw(st.sampled_from(EASINGS))))
    cycles = draw(st.none() | st.builds(
        CyclesModifier, st.sampled_from(CYCLE_MODES), st.sampled_from(CYCLE_MODES),
        st.integers(0, 3), st.integers(0, 3)))
    rate = draw(st.none() | st.sampled_from((24.0, 25.0, 30.0, 60.0, 24000 / 1001)))
    try:
        return Spline(tuple(keys), draw(st.sampled_from(EXTRAPOLATIONS)), cycles,
                      draw(st.sampled_from(("NONE", "CONT_ACCEL"))), frame_rate=rate)
    except SplineError:  # keys that share a float32 frame at this rate
        assume(False)


@SETTINGS
@given(st.lists(splines(), min_size=1, max_size=3).filter(lambda s: len(s) != 2),
       st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=1, max_size=6),
       st.floats(0.01, 1000), st.floats(allow_nan=False, allow_infinity=False))
def test_random_controllers_round_trip_exactly_and_match_the_schema(
        curves, samples, rate, constant) -> None:
    g = Graph(name="random")
    g.add("curve", "Trajectory", splines=tuple(curves))
    g.add("samples", "SampledTrajectory", samples=tuple(samples), rate=rate)
    g.add("constant", "Constant", value=constant)
    g.add("sum", "Add")
    for source in ("curve", "samples", "constant"):
        g.link(source, "sum.values")
    channel = "desired_com_velocity" if len(curves) == 3 else "toe_heel_ratio"
    g.add("out", "ControlOutput", targets=({"channel": channel, "target": None,
                                            "component": None, "scale": 1.0},))
    g.link("sum", "out")
    text = jf.dumps(g)
    VALIDATOR.validate(json.loads(text))
    loaded = jf.loads(text)
    assert loaded == g
    assert [s.frame_rate for s in loaded.node("curve").properties["splines"]] == [
        s.frame_rate for s in curves]  # not compared by ==: checked on its own
    net, again = compile_graph(g), compile_graph(loaded)
    for tick in range(20):
        t = -5.0 + tick * 0.7
        assert repr(net.evaluate(t)) == repr(again.evaluate(t))


# -- the schema --------------------------------------------------------------------------------
def test_shipped_schema_is_the_generated_one() -> None:
    assert SCHEMA == jf.controller_schema()
    assert jf.SCHEMA_PATH.read_text(encoding="utf-8") == jf.schema_text()
    Draft202012Validator.check_schema(SCHEMA)
    assert jf._main(["--check-schema"]) == 0


def test_schema_covers_every_kind_and_every_property_type() -> None:
    for name, kind in KINDS.items():
        properties = SCHEMA["$defs"][f"properties.{name}"]
        assert properties["required"] == [p.name for p in kind.properties]
        for decl in kind.properties:
            assert decl.type in jf.PROPERTY_TYPES
    # the spline field tables follow the spline dataclasses
    assert [f.name for f in jf.KEYFRAME_FIELDS] == [f.name for f in dataclasses.fields(Keyframe)]
    assert [f.name for f in jf.CYCLES_FIELDS] == [
        f.name for f in dataclasses.fields(CyclesModifier)]
    assert list(jf.SPLINE_FIELDS) == [f.name for f in dataclasses.fields(Spline)]
    # written only when set: the fields that say how a curve is sampled, not what it is
    assert jf.SPLINE_OPTIONAL == tuple(
        f.name for f in dataclasses.fields(Spline) if not f.compare) == ("frame_rate",)
    step = SCHEMA["$defs"]["properties.StepFunction"]
    assert "frame_rate" in step["properties"] and "frame_rate" not in step["required"]


def test_written_files_validate_against_the_schema(tmp_path) -> None:
    VALIDATOR.validate(DOC)
    g = Graph(groups={"leg": leg_group()})
    g.add("lift", "Constant", value=0.1)
    g.add("leg", "Group", group="leg")
    g.link("lift", "leg.lift")
    g.link("lift", "leg.gain")
    g.add("out", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    g.link("leg.height", "out")
    jf.save(g, tmp_path / "leg.json")
    VALIDATOR.validate(json.loads((tmp_path / "leg.json").read_text()))
    VALIDATOR.validate(json.loads(jf.dumps(Graph())))


def _bad_kind(doc):
    doc["nodes"][0]["kind"] = "Teleport"


def _bad_constant(doc):
    doc["nodes"][node_index(doc, "gain")]["properties"]["value"] = "0.3"


def _bad_channel(doc):
    doc["nodes"][node_index(doc, "torque")]["properties"]["channel"] = "mood"


def _missing_label(doc):
    del doc["nodes"][1]["label"]


def _extra_property(doc):
    doc["nodes"][node_index(doc, "clock")]["properties"]["speed"] = 2.0


def _bad_interpolation(doc):
    doc["nodes"][node_index(doc, "hip")]["properties"]["splines"][0]["keyframes"][0][
        "interpolation"] = "CUBIC"


def _too_new(doc):
    doc["schema_version"] = 3


def _bad_step_level(doc):
    doc["nodes"][node_index(doc, "stance")]["properties"]["keys"][0][1] = 0.5


def _short_vector(doc):
    doc["nodes"][node_index(doc, "offset")]["properties"]["value"] = [0.1, 0.2]


def _bad_link(doc):
    doc["links"][0]["to"] = ["swing"]


@pytest.mark.parametrize("corrupt", [_bad_kind, _bad_constant, _bad_channel, _missing_label,
                                     _extra_property, _bad_interpolation, _too_new,
                                     _bad_step_level, _short_vector, _bad_link])
def test_schema_and_reader_reject_bad_documents(corrupt) -> None:
    doc = copy.deepcopy(DOC)
    corrupt(doc)
    assert not VALIDATOR.is_valid(doc)
    read_error(doc)


# -- errors name the JSON path of the first problem -------------------------------------------
def _keyframes(doc, node="foot"):
    return doc["nodes"][node_index(doc, node)]["properties"]["splines"][0]["keyframes"]


FOOT = node_index(DOC, "foot")
STANCE = node_index(DOC, "stance")
GAIN = node_index(DOC, "gain")


def _set(path_in_doc, value):
    def corrupt(doc):
        *parents, last = path_in_doc
        target = doc
        for key in parents:
            target = target[key]
        target[last] = value
    return corrupt


ERRORS = [
    (_set(("nodes", FOOT, "properties", "splines", 0, "keyframes", 1, "time"), "0.4"),
     f"$.nodes[{FOOT}].properties.splines[0].keyframes[1].time", "expected a number"),
    (lambda d: d["nodes"][3].pop("label"), "$.nodes[3].label", "missing field"),
    (_set(("nodes", 2, "kind"), "Teleport"), "$.nodes[2].kind", "unknown node kind"),
    (_set(("nodes", 2, "properties", "colour"), "red"), "$.nodes[2].properties.colour",
     "has no property"),
    (_set(("nodes", node_index(DOC, "torque"), "properties", "channel"), "mood"),
     f"$.nodes[{node_index(DOC, 'torque')}].properties.channel", "expected one of"),
    (_set(("nodes", GAIN, "properties", "value"), float("nan")),
     f"$.nodes[{GAIN}].properties.value", "finite"),
    (_set(("nodes", GAIN, "properties", "value"), 1e400),
     f"$.nodes[{GAIN}].properties.value", "finite"),
    (_set(("links", 2, "to", 0), "ghost"), "$.links[2].to", "dangling"),
    (_set(("nodes", 5, "id"), DOC["nodes"][1]["id"]), "$.nodes[5].id", "used twice"),
    (_set(("links", 0, "to", 1), "nonsense"), "$.links[0].to[1]", "no input 'nonsense'"),
    (_set(("links", 0, "from", 1), "nonsense"), "$.links[0].from[1]", "no output"),
    (_set(("nodes", STANCE, "properties", "keys", 2, 0), 0.25),
     f"$.nodes[{STANCE}].properties.keys[2][0]", "increase"),
    (_set(("nodes", FOOT, "properties", "splines", 0, "keyframes", 2, "time"), 0.4),
     f"$.nodes[{FOOT}].properties.splines[0].keyframes[2].time", "increase strictly"),
    (_set(("nodes", FOOT, "properties", "splines", 0, "cycles", "cycles_after"), -1),
     f"$.nodes[{FOOT}].properties.splines[0].cycles.cycles_after", ">= 0"),
    (_set(("nodes", FOOT, "properties", "splines", 0, "keyframes", 0, "handle_left", 1),
          1e39), f"$.nodes[{FOOT}].properties.splines[0].keyframes[0].handle_left[1]",
     "float32"),
    (lambda d: d["links"].pop(next(i for i, k in enumerate(d["links"])
                                   if k["to"] == ["hip phase", "first"])),
     f"$.nodes[{node_index(DOC, 'hip phase')}]", "not linked"),
    (_set(("nodes", node_index(DOC, "hip out"), "properties", "targets", 1, "target"), None),
     f"$.nodes[{node_index(DOC, 'hip out')}].properties.targets[1]", "needs a target"),
    (_set(("nodes", node_index(DOC, "left leg"), "properties", "group"), "arm"),
     f"$.nodes[{node_index(DOC, 'left leg')}].properties.group", "no saved group 'arm'"),
    (_set(("exposed", 3, "path"), "keys[9].time"), "$.exposed[3].path", "no parameter"),
    (_set(("exposed", 0, "low"), 2.0), "$.exposed[0].high", "below low"),
    (_set(("groups", "leg", "links", 2, "to", 1), "nonsense"), "$.groups.leg.links[2].to[1]",
     "no input"),
    (_set(("groups", "leg", "nodes", 1, "kind"), "Group"), "$.groups.leg.nodes[1].properties.group",
     "missing property 'group'"),
    (lambda d: d["groups"]["leg"]["nodes"][1].update(kind="Group", properties={"group": "leg"}),
     "$.groups.leg.nodes[1].properties.group", "contains itself"),
    (_set(("nodes", node_index(DOC, "stance out"), "properties", "targets", 0, "channel"),
          "balance"), f"$.nodes[{node_index(DOC, 'balance out')}]", "driven by both"),
    (_set(("schema_version",), 3), "$.schema_version", "newer"),
    (_set(("schema_version",), "2"), "$.schema_version", "whole number"),
    (lambda d: d.pop("exposed"), "$.exposed", "missing field"),
    (_set(("nodes", 0, "properties", "keys"), [[0.0, True]]),
     "$.nodes[0].properties.keys[0][1]", "expected a number"),
    (_set(("nodes", node_index(DOC, "mocap"), "properties", "samples", 3), 0.5),
     f"$.nodes[{node_index(DOC, 'mocap')}].properties.samples[3]", "all numbers or all"),
]


@pytest.mark.parametrize(("corrupt", "path", "message"), ERRORS)
def test_errors_name_the_json_path(corrupt, path, message) -> None:
    doc = copy.deepcopy(DOC)
    corrupt(doc)
    error = read_error(doc)
    assert error.path == path, str(error)
    assert message in str(error)


def test_an_unknown_kind_is_quoted_where_it_is_and_the_known_kinds_listed() -> None:
    doc = copy.deepcopy(DOC)
    doc["nodes"][3]["kind"] = "Nope"
    error = read_error(doc)
    assert str(error) == (f'$.nodes[3].kind: unknown node kind "Nope"; known kinds: '
                          f'{", ".join(KINDS)}')
    assert "the string" not in str(error)
    doc["nodes"][3]["kind"] = 3
    assert str(read_error(doc)).startswith("$.nodes[3].kind: a node kind is a string, got the "
                                           "number 3; known kinds: Trajectory, ")
    doc["nodes"][3]["kind"] = "N" * 500  # a long one is cut, its length said
    message = str(read_error(doc))
    assert '"NNNN' in message and "(500 characters)" in message and len(message) < 400


def test_a_cycle_names_a_link_on_it() -> None:
    doc = copy.deepcopy(DOC)
    doc["links"].append({"from": ["scaled", "value"], "to": ["sum", "values"]})
    error = read_error(doc)
    assert "cycle" in str(error)
    index = int(error.path.removeprefix("$.links[").removesuffix("]"))
    link = doc["links"][index]
    assert {link["from"][0], link["to"][0]} <= {"sum", "scaled"}


def test_invalid_json_text_names_line_and_column() -> None:
    error = read_error(TEXT.replace('"name": "every kind",', '"name": "every kind"', 1))
    assert error.path == "$" and "line 4, column 3" in str(error)
    for text in ("", "[]", "null", "{", '{"schema_version": 2, "schema_version": 2}',
                 "[" * 100_000, "1" * 5000, "NaN"):
        read_error(text)
    with pytest.raises(FormatError) as error:
        jf.loads(b"\xff\xfe\x00")  # not UTF-8 (nor UTF-16)
    assert error.value.path == "$"


def test_duplicate_keys_are_an_error() -> None:
    text = TEXT.replace('"label": "left stance",', '"label": "left stance", "label": "x",', 1)
    assert read_error(text).path == f"$.nodes[{STANCE}].label"


def test_loads_without_validation_reads_an_unrunnable_graph() -> None:
    doc = copy.deepcopy(DOC)
    doc["links"] = []
    graph = jf.loads(json.dumps(doc), validate=False)
    assert len(graph.nodes) == len(GRAPH.nodes)
    assert "not linked" in str(read_error(doc))


def test_save_keeps_the_old_file_when_writing_fails(tmp_path) -> None:
    path = tmp_path / "walk.json"
    jf.save(GRAPH, path)
    bad = GRAPH.copy()
    bad.node("gain").properties["value"] = math.inf
    with pytest.raises(FormatError) as error:
        jf.save(bad, path)
    assert error.value.path == f"$.nodes[{GAIN}].properties.value"
    assert path.read_text() == TEXT
    assert [p.name for p in tmp_path.iterdir()] == ["walk.json"]


# -- node locations: optional, layout only, exact ---------------------------------------------
def placed_graph() -> Graph:
    """GRAPH with a location on every node, the group's nodes included (odd doubles too)."""
    g = GRAPH.copy()
    for index, node in enumerate(g.nodes):
        node.location = (index * 260.5 - 0.1, -index * 1e-3 * math.pi)
    for index, node in enumerate(g.groups["leg"].graph.nodes):
        node.location = (-1e6 + index, 7.0 / (index + 1))
    return g


def test_locations_round_trip_exactly_and_do_not_change_the_graph() -> None:
    g = placed_graph()
    text = jf.dumps(g)
    VALIDATOR.validate(json.loads(text))
    loaded = jf.loads(text)
    assert loaded == GRAPH  # layout takes no part in equality
    assert [n.location for n in loaded.nodes] == [n.location for n in g.nodes]
    assert [n.location for n in loaded.groups["leg"].graph.nodes] == [
        n.location for n in g.groups["leg"].graph.nodes]
    assert all(isinstance(n.location, tuple) for n in loaded.nodes)
    assert jf.dumps(loaded) == text
    assert '"label": "left stance",\n      "location": [-0.1, 0.0],' in text
    assert exact(run(loaded, 20)) == exact(run(GRAPH, 20))


def test_a_file_without_locations_reads_as_before_and_is_written_as_before() -> None:
    assert '"location"' not in TEXT  # shipped controllers keep their text
    assert all(n.location is None for n in jf.loads(TEXT).nodes)
    partly = GRAPH.copy()
    partly.nodes[1].location = (10.0, 20.0)
    doc = json.loads(jf.dumps(partly))
    assert [("location" in n) for n in doc["nodes"][:3]] == [False, True, False]
    assert list(doc["nodes"][1]) == ["id", "kind", "label", "location", "properties"]
    VALIDATOR.validate(doc)
    assert [n.location for n in jf.loads(json.dumps(doc)).nodes[:3]] == [None, (10.0, 20.0),
                                                                         None]


@pytest.mark.parametrize(("value", "path", "message"), [
    ([1.0], "$.nodes[1].location", "expected 2 items"),
    ([1.0, 2.0, 3.0], "$.nodes[1].location", "expected 2 items"),
    ([1.0, "2"], "$.nodes[1].location[1]", "expected a number"),
    ([1e400, 0.0], "$.nodes[1].location[0]", "finite"),
    ([True, 0.0], "$.nodes[1].location[0]", "expected a number"),
    ({"x": 1.0, "y": 2.0}, "$.nodes[1].location", "expected an array"),
    (None, "$.nodes[1].location", "expected an array"),
])
def test_bad_locations_name_their_path(value, path, message) -> None:
    doc = copy.deepcopy(DOC)
    doc["nodes"][1]["location"] = value
    if value is not None and not (isinstance(value, list) and 1e400 in value):
        assert not VALIDATOR.is_valid(doc)
    error = read_error(doc)
    assert error.path == path, str(error)
    assert message in str(error)


def test_a_location_that_has_no_json_form_is_not_written() -> None:
    g = GRAPH.copy()
    g.nodes[2].location = (0.0, math.nan)
    with pytest.raises(FormatError) as error:
        jf.dumps(g)
    assert error.value.path == "$.nodes[2].location[1]"
    g.nodes[2].location = (1.0, 2.0, 3.0)
    with pytest.raises(FormatError) as error:
        jf.dumps(g)
    assert error.value.path == "$.nodes[2].location"


# -- frames and reroutes: optional, layout only, exact -----------------------------------------
def _via(graph: Graph, source: str, target: str, via: tuple) -> None:
    """Draw the link source -> target (node ids) through the reroutes `via`."""
    index = next(i for i, k in enumerate(graph.links)
                 if (k.from_node, k.to_node) == (source, target))
    graph.links[index] = dataclasses.replace(graph.links[index], via=via)


def laid_out_graph() -> Graph:
    """GRAPH in frames (one nested), with reroutes: 'speed' fans out through 'bend' and 'fan'
    to three inputs; the leg group has a frame and a reroute of its own."""
    g = GRAPH.copy()
    g.frames = [Frame("legs", "Legs", (-10.5, 300.0), (640.0, 410.25), None,
                      ("left leg", "right leg"), 28, False),
                Frame("feedback", "", (100.0, -0.1), (150.0, 100.0), "legs",
                      ("com vel", "torque"), 20, True)]
    g.reroutes = [Reroute("bend", (1.5, -2.25)), Reroute("fan", (3.0, 4.0), "legs")]
    _via(g, "speed", "combined", ("bend",))
    _via(g, "speed", "right leg", ("bend", "fan"))
    _via(g, "speed", "faster", ("bend", "fan"))
    leg = g.groups["leg"].graph
    leg.frames = [Frame("math", "Math", (0.0, 0.0), (200.0, 100.0), None, ("times", "limit"))]
    leg.reroutes = [Reroute("kink", (-5.0, 5.0), "math")]
    _via(leg, "times", "limit", ("kink",))
    return g


LAID_OUT = laid_out_graph()
LAID_OUT_DOC = json.loads(jf.dumps(LAID_OUT))


def link_index(doc: dict, source: str, target: str) -> int:
    return next(i for i, k in enumerate(doc["links"])
                if (k["from"][0], k["to"][0]) == (source, target))


def test_frames_and_reroutes_round_trip_exactly_and_do_not_change_the_graph() -> None:
    text = jf.dumps(LAID_OUT)
    VALIDATOR.validate(json.loads(text))
    loaded = jf.loads(text)
    assert loaded == GRAPH  # layout takes no part in equality
    assert loaded.frames == LAID_OUT.frames and loaded.reroutes == LAID_OUT.reroutes
    assert [k.via for k in loaded.links] == [k.via for k in LAID_OUT.links]
    assert sum(bool(k.via) for k in loaded.links) == 3
    leg, original = loaded.groups["leg"].graph, LAID_OUT.groups["leg"].graph
    assert (leg.frames, leg.reroutes) == (original.frames, original.reroutes)
    assert [k.via for k in leg.links] == [(), (), ("kink",), ()]
    assert jf.dumps(loaded) == text
    assert exact(run(loaded, 20)) == exact(run(GRAPH, 20))
    doc = json.loads(text)
    assert list(doc) == ["schema_version", "name", "description", "nodes", "links", "frames",
                         "reroutes", "groups", "exposed"]
    assert list(doc["groups"]["leg"]) == ["description", "inputs", "outputs", "nodes", "links",
                                          "frames", "reroutes"]
    assert doc["frames"][0] == {"id": "legs", "label": "Legs", "location": [-10.5, 300.0],
                                "size": [640.0, 410.25], "label_size": 28, "shrink": False,
                                "parent": None, "nodes": ["left leg", "right leg"]}
    assert doc["reroutes"][1] == {"id": "fan", "location": [3.0, 4.0], "parent": "legs"}
    speed_gain = doc["links"][link_index(doc, "speed", "right leg")]
    assert speed_gain == {"from": ["speed", "value"], "to": ["right leg", "gain"],
                          "via": ["bend", "fan"]}
    assert '"via": ["bend", "fan"]' in text
    assert [list(k) for k in doc["links"]].count(["from", "to"]) == len(doc["links"]) - 3


def test_a_graph_without_frames_or_reroutes_is_written_as_before() -> None:
    for word in ('"frames"', '"reroutes"', '"via"'):
        assert word not in TEXT
    loaded = jf.loads(TEXT)
    assert loaded.frames == [] and loaded.reroutes == [] and all(k.via == () for k in loaded.links)
    # empty arrays read as no layout, and are not written back
    doc = copy.deepcopy(DOC)
    doc["frames"], doc["reroutes"], doc["links"][0]["via"] = [], [], []
    VALIDATOR.validate(doc)
    assert jf.dumps(jf.loads(json.dumps(doc))) == TEXT


def test_normalised_gives_the_canonical_layout() -> None:
    g = GRAPH.copy()
    g.frames = [Frame("f", "F", [1, 2], [3, 4], None, ["gain"])]
    g.reroutes = [Reroute("r", [5, 6])]
    g.links[0] = dataclasses.replace(g.links[0], via=["r"])
    canon = jf.normalised(g)
    assert canon.frames == [Frame("f", "F", (1.0, 2.0), (3.0, 4.0), None, ("gain",))]
    assert canon.reroutes == [Reroute("r", (5.0, 6.0))] and canon.links[0].via == ("r",)
    assert jf.loads(jf.dumps(g)).frames == canon.frames


def test_layout_that_no_longer_fits_is_left_out_when_writing() -> None:
    """Code that edits a graph (removes nodes, copies links elsewhere) can leave stale layout:
    writing keeps what still fits instead of failing to save the controller."""
    g = GRAPH.copy()
    g.frames = [Frame("a", "", (0.0, 0.0), (1.0, 1.0), "b", ("gain", "removed", "gain")),
                Frame("b", "", (0.0, 0.0), (1.0, 1.0), "a", ("gain", "clock")),
                Frame("gain", "", (0.0, 0.0), (1.0, 1.0)),  # a node's id
                Frame("c", "", (0.0, 0.0), (1.0, 1.0), "gone"),
                Frame("d", "", (0.0, 0.0), (1.0, 1.0), "e"),  # into the cycle e <-> f
                Frame("e", "", (0.0, 0.0), (1.0, 1.0), "f"),
                Frame("f", "", (0.0, 0.0), (1.0, 1.0), "e")]
    g.reroutes = [Reroute("r"), Reroute("s", (0.0, 0.0), "nowhere"), Reroute("r")]
    _via(g, "speed", "combined", ("r", "s"))
    _via(g, "speed", "right leg", ("missing",))
    _via(g, "clock", "combined", ("s",))  # s is fed by r above, not by clock
    _via(g, "speed", "faster", ("r", "r"))
    loaded = jf.loads(jf.dumps(g))
    assert loaded.frames == [Frame("a", "", (0.0, 0.0), (1.0, 1.0), None, ("gain",)),
                             Frame("b", "", (0.0, 0.0), (1.0, 1.0), "a", ("clock",)),
                             Frame("c", "", (0.0, 0.0), (1.0, 1.0), None, ()),
                             Frame("d", "", (0.0, 0.0), (1.0, 1.0), "e", ()),
                             Frame("e", "", (0.0, 0.0), (1.0, 1.0), None, ()),
                             Frame("f", "", (0.0, 0.0), (1.0, 1.0), "e", ())]
    assert loaded.reroutes == [Reroute("r"), Reroute("s")]
    assert {(k.from_node, k.to_node): k.via for k in loaded.links if k.via} == {
        ("speed", "combined"): ("r", "s")}


def test_a_layout_value_that_has_no_json_form_is_not_written() -> None:
    for change, path in [
            (lambda g: setattr(g.frames[0], "location", (0.0, math.nan)),
             "$.frames[0].location[1]"),
            (lambda g: setattr(g.frames[1], "size", (1.0, -1.0)), "$.frames[1].size"),
            (lambda g: setattr(g.frames[0], "label_size", 3), "$.frames[0].label_size"),
            (lambda g: setattr(g.frames[0], "label", None), "$.frames[0].label"),
            (lambda g: setattr(g.reroutes[1], "location", (1.0,)), "$.reroutes[1].location"),
            (lambda g: setattr(g.groups["leg"].graph.frames[0], "shrink", "yes"),
             '$.groups.leg.frames[0].shrink')]:
        g = laid_out_graph()
        change(g)
        with pytest.raises(FormatError) as error:
            jf.dumps(g)
        assert error.value.path == path, str(error.value)


def _set_at(path_in_doc: tuple, value):
    def corrupt(doc):
        at(doc, path_in_doc[:-1])[path_in_doc[-1]] = value
    return corrupt


SPEED_GAIN = link_index(LAID_OUT_DOC, "speed", "right leg")
CLOCK_F = link_index(LAID_OUT_DOC, "clock", "faster")  # after the links via bend
LEG_KINK = link_index(LAID_OUT_DOC["groups"]["leg"], "times", "limit")
# (change, path, words in the message, whether the schema alone catches it)
LAYOUT_ERRORS = [
    (_set_at(("frames", 0, "nodes", 1), "nobody"), "$.frames[0].nodes[1]", "no node 'nobody'",
     False),
    (_set_at(("frames", 0, "nodes", 1), "feedback"), "$.frames[0].nodes[1]", "is a frame",
     False),
    (_set_at(("frames", 1, "nodes", 0), "left leg"), "$.frames[1].nodes[0]",
     "already in a frame (at $.frames[0].nodes[0])", False),
    (_set_at(("frames", 0, "nodes", 1), "left leg"), "$.frames[0].nodes[1]",
     "already in a frame", False),
    (_set_at(("frames", 1, "parent"), "nowhere"), "$.frames[1].parent", "no frame 'nowhere'",
     False),
    (_set_at(("frames", 0, "parent"), "feedback"), "$.frames[0].parent",
     "'legs' -> 'feedback' -> 'legs'", False),
    (_set_at(("frames", 0, "parent"), "legs"), "$.frames[0].parent", "cycle", False),
    (_set_at(("reroutes", 0, "parent"), "nowhere"), "$.reroutes[0].parent",
     "no frame 'nowhere'", False),
    (_set_at(("reroutes", 1, "parent"), "gain"), "$.reroutes[1].parent", "no frame 'gain'",
     False),
    (_set_at(("links", SPEED_GAIN, "via", 1), "nothing"), f"$.links[{SPEED_GAIN}].via[1]",
     "no reroute 'nothing'", False),
    (_set_at(("links", SPEED_GAIN, "via"), ["bend", "fan", "bend"]),
     f"$.links[{SPEED_GAIN}].via[2]", "comes twice", False),
    (_set_at(("links", CLOCK_F, "via"), ["fan"]), f"$.links[{CLOCK_F}].via[0]",
     f"reroute 'fan' is fed by 'clock.time' here but by reroute 'bend' at "
     f"$.links[{SPEED_GAIN}].via[1]", False),
    (_set_at(("links", CLOCK_F, "via"), ["bend"]), f"$.links[{CLOCK_F}].via[0]",
     "fed by 'clock.time' here but by 'speed.value'", False),
    (_set_at(("frames", 0, "id"), "gain"), "$.frames[0].id",
     f"used twice (first at $.nodes[{GAIN}])", False),
    (_set_at(("reroutes", 0, "id"), "legs"), "$.reroutes[0].id",
     "used twice (first at $.frames[0])", False),
    (_set_at(("reroutes", 1, "id"), "bend"), "$.reroutes[1].id", "used twice", False),
    (_set_at(("groups", "leg", "frames", 0, "nodes", 0), "gain"),
     "$.groups.leg.frames[0].nodes[0]", "no node 'gain'", False),
    (_set_at(("groups", "leg", "links", LEG_KINK, "via", 0), "bend"),
     f"$.groups.leg.links[{LEG_KINK}].via[0]", "no reroute 'bend'", False),
    (_set_at(("groups", "leg", "reroutes", 0, "parent"), "legs"),
     "$.groups.leg.reroutes[0].parent", "no frame 'legs'", False),
    # wrong types and shapes: the schema says so too
    (_set_at(("frames",), {}), "$.frames", "expected an array", True),
    (_set_at(("reroutes",), None), "$.reroutes", "expected an array", True),
    (_set_at(("frames", 0), ["legs"]), "$.frames[0]", "expected an object", True),
    (_set_at(("frames", 0, "label"), 3), "$.frames[0].label", "expected a string", True),
    (_set_at(("frames", 0, "id"), ""), "$.frames[0].id", "non-empty", True),
    (_set_at(("frames", 0, "location"), [1.0]), "$.frames[0].location", "expected 2 items",
     True),
    (_set_at(("frames", 0, "size"), [1.0, -2.0]), "$.frames[0].size[1]", ">= 0", True),
    (_set_at(("frames", 0, "size"), [1.0, "2"]), "$.frames[0].size[1]", "expected a number",
     True),
    (_set_at(("frames", 0, "label_size"), 100), "$.frames[0].label_size", "<= 64", True),
    (_set_at(("frames", 0, "label_size"), 7), "$.frames[0].label_size", ">= 8", True),
    (_set_at(("frames", 0, "label_size"), 20.5), "$.frames[0].label_size", "whole number",
     True),
    (_set_at(("frames", 0, "shrink"), "yes"), "$.frames[0].shrink", "true or false", True),
    (_set_at(("frames", 0, "parent"), 0), "$.frames[0].parent", "expected a string", True),
    (_set_at(("frames", 0, "parent"), ""), "$.frames[0].parent", "non-empty", True),
    (_set_at(("frames", 0, "nodes"), "gain"), "$.frames[0].nodes", "expected an array", True),
    (_set_at(("frames", 0, "nodes", 0), 5), "$.frames[0].nodes[0]", "expected a string", True),
    (_set_at(("reroutes", 0, "location"), [1.0, "2"]), "$.reroutes[0].location[1]",
     "expected a number", True),
    (_set_at(("reroutes", 0, "colour"), "red"), "$.reroutes[0].colour", "unknown field",
     True),
    (_set_at(("links", SPEED_GAIN, "via"), "bend"), f"$.links[{SPEED_GAIN}].via",
     "expected an array", True),
    (_set_at(("links", SPEED_GAIN, "via", 0), 3), f"$.links[{SPEED_GAIN}].via[0]",
     "expected a string", True),
    (_set_at(("groups", "leg", "frames", 0, "shrink"), None),
     "$.groups.leg.frames[0].shrink", "true or false", True),
]


@pytest.mark.parametrize(("corrupt", "path", "message", "schema_catches"), LAYOUT_ERRORS)
def test_bad_frames_and_reroutes_name_their_path(corrupt, path, message,
                                                 schema_catches) -> None:
    doc = copy.deepcopy(LAID_OUT_DOC)
    corrupt(doc)
    assert VALIDATOR.is_valid(doc) != schema_catches  # the rest needs the whole graph
    error = read_error(doc)
    assert error.path == path, str(error)
    assert message in str(error)


@pytest.mark.parametrize("place", [("frames", 0), ("frames", 1), ("reroutes", 1),
                                   ("groups", "leg", "frames", 0)])
def test_every_field_of_a_frame_or_reroute_is_required(place) -> None:
    for key in sorted(at(LAID_OUT_DOC, place)):
        doc = copy.deepcopy(LAID_OUT_DOC)
        del at(doc, place)[key]
        assert not VALIDATOR.is_valid(doc)
        error = read_error(doc)
        assert error.path.endswith(f"].{key}") and "missing field" in str(error)


# -- corrupted files always give a FormatError -------------------------------------------------
def locations(value, here=()) -> list[tuple]:
    """Every position in a JSON document, as key/index tuples (the root is ())."""
    found = [here]
    if isinstance(value, dict):
        for key, item in value.items():
            found += locations(item, here + (key,))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            found += locations(item, here + (index,))
    return found


LOCATIONS = locations(DOC)


def at(doc, location):
    for key in location:
        doc = doc[key]
    return doc


def json_type(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "bool"
    return {int: "number", float: "number", str: "string", list: "array",
            dict: "object"}[type(value)]


# a value of another JSON type never fits where the format has one fixed type; null and
# strings are left out where the format allows both (a target, a component, the cycles)
REPLACEMENTS = {
    "null": [1.5, True, [], {}], "bool": [1.5, "x", [], {}], "number": ["x", True, [], {}],
    "string": [1.5, False, [], {}], "array": ["x", True, {}], "object": ["x", 1.5, True, []],
}
json_values = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner,
                                                                max_size=3),
    max_leaves=6)


@SETTINGS
@given(st.data())
def test_deleting_any_key_is_an_error(data) -> None:
    doc = copy.deepcopy(DOC)
    parent = data.draw(st.sampled_from(
        [loc for loc in LOCATIONS if isinstance(at(DOC, loc), dict) and at(DOC, loc)]))
    key = data.draw(st.sampled_from(sorted(at(doc, parent))))
    del at(doc, parent)[key]
    read_error(doc)


@SETTINGS
@given(st.data())
def test_changing_any_value_type_is_an_error(data) -> None:
    doc = copy.deepcopy(DOC)
    location = data.draw(st.sampled_from(LOCATIONS))
    replacement = data.draw(st.sampled_from(REPLACEMENTS[json_type(at(doc, location))]))
    if not location:
        doc = replacement
    else:
        at(doc, location[:-1])[location[-1]] = replacement
    read_error(doc)


@SETTINGS
@given(st.data(), json_values, st.text(min_size=1, max_size=8))
def test_inserting_a_value_is_an_error(data, value, key) -> None:
    doc = copy.deepcopy(DOC)
    location = data.draw(st.sampled_from(
        [loc for loc in LOCATIONS if isinstance(at(DOC, loc), (dict, list))]))
    container = at(doc, location)
    if isinstance(container, dict):
        while key in container:
            key += "_"
        container[key] = value
    else:
        container.insert(data.draw(st.integers(0, len(container))), {key: value})
    read_error(doc)


NODE_PLACES = [("nodes", i) for i in range(len(DOC["nodes"]))] + [
    ("groups", "leg", "nodes", i) for i in range(len(DOC["groups"]["leg"]["nodes"]))]


@SETTINGS
@given(st.sampled_from(NODE_PLACES), st.text(max_size=12).filter(lambda s: s not in KINDS))
def test_garbage_node_kinds_are_an_error(place, kind) -> None:
    doc = copy.deepcopy(DOC)
    at(doc, place)["kind"] = kind
    error = read_error(doc)
    base = "$.nodes" if place[0] == "nodes" else "$.groups.leg.nodes"
    assert error.path == f"{base}[{place[-1]}].kind"


@SETTINGS
@given(st.integers(0, len(TEXT.rstrip()) - 1))
def test_truncated_text_is_an_error(length) -> None:
    error = read_error(TEXT[:length])
    assert error.path == "$" and "invalid JSON" in str(error)


IDS = [n["id"] for n in DOC["nodes"]]


@SETTINGS
@given(st.text(min_size=1, max_size=10).filter(lambda s: s not in IDS), st.sampled_from(IDS),
       st.booleans(), st.integers(0, len(DOC["links"])))
def test_links_to_missing_nodes_are_an_error(missing, existing, outgoing, position) -> None:
    doc = copy.deepcopy(DOC)
    ends = [[missing, "value"], [existing, "value"]]
    link = {"from": ends[0], "to": ends[1]} if outgoing else {"from": ends[1], "to": ends[0]}
    doc["links"].insert(position, link)
    error = read_error(doc)
    assert error.path == f"$.links[{position}].{'from' if outgoing else 'to'}"


def _first_socket(doc, node_id: str, direction: str) -> str | None:
    node = doc["nodes"][node_index(doc, node_id)]
    if node["kind"] == "Group":
        interface = doc["groups"][node["properties"]["group"]][direction]
        return interface[0][0] if interface else None
    sockets = KINDS[node["kind"]].inputs if direction == "inputs" else KINDS[node["kind"]].outputs
    return sockets[0].name if sockets else None


REVERSIBLE = [i for i, link in enumerate(DOC["links"])
              if _first_socket(DOC, link["to"][0], "outputs")
              and _first_socket(DOC, link["from"][0], "inputs")]


@SETTINGS
@given(st.sampled_from(REVERSIBLE), st.integers(0, len(DOC["links"])))
def test_links_that_close_a_cycle_are_an_error(index, position) -> None:
    doc = copy.deepcopy(DOC)
    link = doc["links"][index]
    source, target = link["to"][0], link["from"][0]
    doc["links"].insert(position, {"from": [source, _first_socket(doc, source, "outputs")],
                                   "to": [target, _first_socket(doc, target, "inputs")]})
    error = read_error(doc)
    assert "cycle" in str(error)


# -- frame rates: keys made in Blender are evaluated in its frames (issue 16) ---------------
def rated_graph() -> Graph:
    """A spline keyed at 24 fps and step keys at 60 fps, as a Blender export holds them."""
    g = Graph(name="rated")
    g.add("lift", "Trajectory", splines=(Spline(
        (Keyframe(0.0, 0.0, "CONSTANT"), Keyframe(0.5, 2.0, "CONSTANT"),
         Keyframe(1.0, 1.0, "CONSTANT")), frame_rate=24.0),))
    g.add("beat", "StepFunction", keys=StepKeys(((0.0, 1.0), (0.5, 0.0), (1.0, 0.0)), 60.0),
          periodic=True)
    g.add("lift out", "ControlOutput", targets=[{"channel": "stiffness"}])
    g.add("beat out", "ControlOutput", targets=[{"channel": "stance_state"}])
    g.link("lift", "lift out")
    g.link("beat", "beat out")
    return g


RATED_TEXT = jf.dumps(rated_graph())
RATED = json.loads(RATED_TEXT)
STIFFNESS, STANCE_STATE = ChannelKey("stiffness"), ChannelKey("stance_state")


def _rates(graph: Graph) -> tuple:
    return (graph.node("lift").properties["splines"][0].frame_rate,
            getattr(graph.node("beat").properties["keys"], "frame_rate", None))


def test_frame_rates_are_written_read_back_and_evaluated_in_frames() -> None:
    lift, beat = (RATED["nodes"][node_index(RATED, n)]["properties"] for n in ("lift", "beat"))
    assert lift["splines"][0]["frame_rate"] == 24.0
    assert list(beat) == ["keys", "periodic", "frame_rate"] and beat["frame_rate"] == 60.0
    assert '"frame_rate": 24.0' in RATED_TEXT
    VALIDATOR.validate(RATED)
    loaded = jf.loads(RATED_TEXT)
    assert _rates(loaded) == (24.0, 60.0) == _rates(jf.normalised(rated_graph()))
    assert isinstance(loaded.node("beat").properties["keys"], StepKeys)
    assert jf.dumps(loaded) == RATED_TEXT
    net = compile_graph(loaded)
    # 5e-5 s before the key at 0.5 s is 1.2e-3 frames before it: not snapped onto it (in
    # seconds it is within Blender's 1e-4 and would be); a period's end is the last key's
    # level at 60 fps (0), the first key's in seconds (1)
    assert net.evaluate(0.5 - 5e-5)[STIFFNESS] == 0.0
    assert net.evaluate(2.0)[STANCE_STATE] == 0.0
    assert [net.evaluate(t / 60)[STIFFNESS] for t in range(120)] == [
        compile_graph(rated_graph()).evaluate(t / 60)[STIFFNESS] for t in range(120)]


def test_a_file_without_frame_rates_reads_as_before_in_seconds() -> None:
    doc = copy.deepcopy(RATED)
    del doc["nodes"][node_index(doc, "lift")]["properties"]["splines"][0]["frame_rate"]
    del doc["nodes"][node_index(doc, "beat")]["properties"]["frame_rate"]
    VALIDATOR.validate(doc)
    graph = jf.loads(json.dumps(doc))
    assert _rates(graph) == (None, None)
    assert type(graph.node("beat").properties["keys"]) is tuple  # the canonical form as before
    assert graph == jf.loads(RATED_TEXT)  # the same curves, sampled in seconds
    net = compile_graph(graph)
    assert net.evaluate(0.5 - 5e-5)[STIFFNESS] == 2.0
    assert net.evaluate(2.0)[STANCE_STATE] == 1.0
    assert "frame_rate" not in TEXT  # graphs built in code write no rate


def _spline_rate(doc, value):
    doc["nodes"][node_index(doc, "lift")]["properties"]["splines"][0]["frame_rate"] = value


def _step_rate(doc, value):
    doc["nodes"][node_index(doc, "beat")]["properties"]["frame_rate"] = value


LIFT, BEAT = node_index(RATED, "lift"), node_index(RATED, "beat")


@pytest.mark.parametrize("value", [0, -24.0, "24", True, None, [24.0], 1e400])
@pytest.mark.parametrize(("where", "path"), [
    (_spline_rate, f"$.nodes[{LIFT}].properties.splines[0].frame_rate"),
    (_step_rate, f"$.nodes[{BEAT}].properties.frame_rate"),
])
def test_a_bad_frame_rate_is_a_format_error_at_its_path(where, path, value) -> None:
    doc = copy.deepcopy(RATED)
    where(doc, value)
    error = read_error(doc)
    assert error.path == path
    assert "frame" in str(error)
    if value != 1e400:  # json gives inf, which the schema cannot tell from a number
        assert not VALIDATOR.is_valid(doc)


def test_non_finite_frame_rates_in_json_text_are_refused() -> None:
    for token in ("NaN", "Infinity", "-Infinity"):
        text = RATED_TEXT.replace('"frame_rate": 60.0', f'"frame_rate": {token}')
        assert read_error(text).path == f"$.nodes[{BEAT}].properties.frame_rate"


def test_a_frame_rate_that_puts_keys_on_one_frame_names_the_key() -> None:
    doc = copy.deepcopy(RATED)
    _step_rate(doc, 1e-45)  # every key time x rate rounds to float32 0
    assert read_error(doc).path == f"$.nodes[{BEAT}].properties.keys[1][0]"
    doc = copy.deepcopy(RATED)
    _spline_rate(doc, 1e-45)
    assert read_error(doc).path == f"$.nodes[{LIFT}].properties.splines[0].keyframes[1].time"


def test_only_step_functions_have_a_frame_rate_property() -> None:
    doc = copy.deepcopy(RATED)
    doc["nodes"][LIFT]["properties"]["frame_rate"] = 24.0
    error = read_error(doc)
    assert error.path == f"$.nodes[{LIFT}].properties.frame_rate"
    assert "Trajectory has no property 'frame_rate'" in str(error)
    assert not VALIDATOR.is_valid(doc)
    doc = copy.deepcopy(RATED)
    doc["nodes"][BEAT]["properties"]["frame_rate "] = 60.0
    assert "the optional frame_rate" in str(read_error(doc))


def test_a_rated_controller_pickles_with_its_rates() -> None:
    """The search hands controllers to spawned workers: pickled, the rates must survive."""
    import pickle

    graph = jf.loads(RATED_TEXT)
    again = pickle.loads(pickle.dumps(graph))
    assert _rates(again) == (24.0, 60.0)
    spline = graph.node("lift").properties["splines"][0]
    assert pickle.loads(pickle.dumps(spline)).frame_rate == 24.0
    keys = pickle.loads(pickle.dumps(graph.node("beat").properties["keys"]))
    assert type(keys) is StepKeys and keys.frame_rate == 60.0
    assert compile_graph(again).evaluate(2.0) == compile_graph(graph).evaluate(2.0)


# -- versions and migration --------------------------------------------------------------------
def to_version_1(doc: dict) -> dict:
    """The version-1 layout of a version-2 document (what older MotionNet wrote)."""
    old = copy.deepcopy(doc)
    old["schema_version"] = 1
    for part in [old, *old["groups"].values()]:
        part["links"] = [f"{k['from'][0]}.{k['from'][1]} -> {k['to'][0]}.{k['to'][1]}"
                         for k in part["links"]]
        for node in part["nodes"]:
            if node["kind"] == "StepFunction":
                node["properties"]["keys"] = [{"t": t, "v": v}
                                              for t, v in node["properties"]["keys"]]
    return old


def test_version_1_migrates_to_the_same_graph() -> None:
    old = to_version_1(DOC)
    before = copy.deepcopy(old)
    assert jf.migrate(old) == DOC
    assert old == before  # migration does not modify its input
    assert jf.loads(json.dumps(old)) == GRAPH
    assert jf.MIGRATIONS[1] is not None and jf.SCHEMA_VERSION == 2


def test_a_hand_written_version_1_file() -> None:
    v1 = {"schema_version": 1, "name": "tap", "description": "", "groups": {}, "exposed": [],
          "nodes": [
              {"id": "beat", "kind": "StepFunction", "label": "",
               "properties": {"keys": [{"t": 0, "v": 1}, {"t": 0.5, "v": 0}], "periodic": True}},
              {"id": "out", "kind": "ControlOutput", "label": "", "properties": {"targets": [
                  {"channel": "balance", "target": None, "component": None, "scale": 1}]}}],
          "links": ["beat.step -> out.value"]}
    graph = jf.loads(json.dumps(v1))
    assert graph.node("beat").properties["keys"] == ((0.0, 1.0), (0.5, 0.0))
    assert graph.links[0].describe() == "beat.step -> out.value"
    assert jf.graph_to_dict(graph)["links"] == [{"from": ["beat", "step"],
                                                 "to": ["out", "value"]}]


@pytest.mark.parametrize(("change", "path"), [
    (lambda d: d["links"].__setitem__(3, "stance -> swing"), "$.links[3]"),
    (lambda d: d["nodes"][STANCE]["properties"]["keys"][1].pop("v"),
     f"$.nodes[{STANCE}].properties.keys[1].v"),
    (lambda d: d.__setitem__("schema_version", 0), "$.schema_version"),
    (lambda d: d.__setitem__("schema_version", 99), "$.schema_version"),
    (lambda d: d.__setitem__("schema_version", True), "$.schema_version"),
])
def test_bad_old_files_name_their_path(change, path) -> None:
    old = to_version_1(DOC)
    change(old)
    assert read_error(old).path == path


# -- issue 15: bad strings, long values ---------------------------------------------------
@pytest.mark.parametrize("data", [
    TEXT.replace('"label": "left stance"', '"label": "\\ud800"', 1),  # the JSON escape
    TEXT.replace('"label": "left stance"', '"label": "@"', 1).encode().replace(
        b"@", b"\xed\xa0\x80"),  # the bytes, which json reads as U+D800 too
])
def test_a_lone_surrogate_is_an_error_at_its_path(data) -> None:
    with pytest.raises(FormatError) as error:
        jf.loads(data)
    assert error.value.path == f"$.nodes[{STANCE}].label"
    assert str(error.value) == (f"$.nodes[{STANCE}].label: the string '\\ud800' holds a lone "
                                f"surrogate (not a Unicode character)")


def test_a_lone_surrogate_in_a_key_or_a_written_graph_is_an_error(tmp_path) -> None:
    doc = copy.deepcopy(DOC)
    doc["groups"]["leg\ud800"] = doc["groups"].pop("leg")
    assert read_error(doc).path == '$.groups["leg\\ud800"]'
    path = tmp_path / "walk.json"
    jf.save(GRAPH, path)
    bad = GRAPH.copy()
    bad.node("gain").label = "gain \udc80"
    with pytest.raises(FormatError) as error:  # was UnicodeEncodeError
        jf.save(bad, path)
    assert error.value.path == f"$.nodes[{GAIN}].label"
    assert path.read_text() == TEXT


BIG = "x" * 1_000_000


@pytest.mark.parametrize("change", [
    lambda d: d["nodes"].append({**d["nodes"][GAIN], "id": BIG}) or d["nodes"].append(
        {**d["nodes"][GAIN], "id": BIG}),  # an id used twice
    lambda d: d["links"][0].__setitem__("to", [BIG, "value"]),  # a link to no node
    lambda d: d["exposed"].append({"node": BIG, "path": "value", "low": 0, "high": 1}),
    lambda d: d["nodes"][GAIN]["properties"].__setitem__(BIG, 1),  # an unknown property
    lambda d: d["nodes"][GAIN].__setitem__("kind", BIG),
    lambda d: d["nodes"][GAIN]["properties"].__setitem__("value", 10 ** 4000),
])
def test_messages_quote_only_an_excerpt_of_a_huge_value(change) -> None:
    doc = copy.deepcopy(DOC)
    change(doc)
    message = str(read_error(doc))
    assert len(message) < 400, message[:400]
    assert "xxxxxxxxxx" in message or "1000" in message
