"""File > Export / Import > MotionNet Controller: tree -> JSON -> tree is equal; a bad file is
reported with its JSON path and changes nothing."""

from __future__ import annotations

import json

import bpy
import numpy as np
import pytest
from motionnet.motionnet_addon.character.operators import add_humanoid
from motionnet.motionnet_addon.nodes import fcurves
from motionnet.motionnet_addon.nodes.convert import graph_to_tree, tree_to_graph


def _datablocks() -> dict[str, list[str]]:
    found = {}
    for name in dir(bpy.data):
        collection = getattr(bpy.data, name, None)
        if isinstance(collection, bpy.types.bpy_prop_collection) and name != "window_managers":
            found[name] = sorted(item.name for item in collection if hasattr(item, "name"))
    return found


def _curves(tree) -> list[tuple]:
    out = []
    for node in tree.nodes:
        for fcurve in fcurves.node_fcurves(tree, getattr(node, "curve_name", "")):
            points = fcurve.keyframe_points
            arrays = []
            for field in ("co", "handle_left", "handle_right"):
                buffer = np.empty(2 * len(points), np.float32)
                points.foreach_get(field, buffer)
                arrays.append(buffer.tobytes())
            out.append((node.name, *arrays, [(p.interpolation, p.handle_left_type,
                                               p.handle_right_type, p.easing) for p in points],
                        [(m.type, m.mode_before, m.mode_after) for m in fcurve.modifiers]))
    return out


def test_tree_json_tree_is_equal(empty_file, every_kind_graph, tmp_path):
    tree = graph_to_tree(every_kind_graph)
    path = tmp_path / "controller.json"
    with pytest.raises(RuntimeError, match="poll"):  # no controller chosen yet
        bpy.ops.motionnet.export_controller(filepath=str(path))
    empty_file.motionnet.tree = tree
    assert bpy.ops.motionnet.export_controller(filepath=str(path)) == {"FINISHED"}
    assert bpy.ops.motionnet.import_controller(filepath=str(path)) == {"FINISHED"}
    imported = empty_file.motionnet.tree
    assert imported != tree
    assert tree_to_graph(imported) == tree_to_graph(tree)
    assert _curves(imported) == _curves(tree)
    again = tmp_path / "again.json"
    assert bpy.ops.motionnet.export_controller(filepath=str(again)) == {"FINISHED"}
    assert again.read_bytes() == path.read_bytes()


BAD_FILES = {
    "not JSON": ("{nodes: [", "$: invalid JSON"),
    "unknown kind": (lambda d: d["nodes"][1].update(kind="Teleport"), "$.nodes[1].kind"),
    "bad spline": (lambda d: d["nodes"][0]["properties"]["splines"][0]["keyframes"][0].update(
        interpolation="ELASTIC"), "$.nodes[0].properties.splines[0].keyframes[0].interpolation"),
    "unlinked input": (lambda d: d["links"].pop(), "$.nodes[1]: node 'out': required input"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_a_bad_file_is_reported_and_leaves_the_scene_as_it_was(empty_file, tmp_path, case):
    from motionnet.node_tree.graph import Graph
    from motionnet.node_tree.json_format import dumps
    from motionnet.node_tree.spline import Keyframe, Spline

    add_humanoid(bpy.context, new_scene=False)
    graph = Graph()
    graph.add("lift", "Trajectory", splines=(Spline((Keyframe(0.0, 0.0), Keyframe(1.0, 1.0))),))
    graph.add("out", "ControlOutput", targets=[{"channel": "stiffness"}])
    graph.link("lift", "out")
    good = graph_to_tree(graph)
    empty_file.motionnet.tree = good
    change, where = BAD_FILES[case]
    if callable(change):
        data = json.loads(dumps(graph))
        change(data)
        text = json.dumps(data)
    else:
        text = change
    path = tmp_path / "bad.json"
    path.write_text(text)
    before = _datablocks()
    with pytest.raises(RuntimeError) as raised:
        bpy.ops.motionnet.import_controller(filepath=str(path))
    assert where in str(raised.value)
    assert _datablocks() == before
    assert empty_file.motionnet.tree == good


def _locations(tree) -> dict[str, tuple[float, float]]:
    return {node.name: tuple(node.location_absolute) for node in tree.nodes}


def test_round_trip_keeps_node_locations_exactly(empty_file, every_kind_graph, tmp_path):
    tree = graph_to_tree(every_kind_graph)
    group = next(t for t in bpy.data.node_groups if t.is_group and t.group_name == "leg")
    # float32 values off the layout grid, negative, large; one node inside a moved frame
    for index, node in enumerate(tree.nodes):
        node.location = (index * 123.456 - 7.0e5, 0.1 * index - 3.3)
    for index, node in enumerate(group.nodes):
        node.location = (-0.3 * index, 1.0e5 + index / 3.0)
    frame = tree.nodes.new("NodeFrame")
    frame.location = (40.0, 50.0)
    framed = tree.nodes["gain"]
    framed.parent = frame
    framed.location_absolute = (-12.5, 99.75)
    before, group_before = _locations(tree), _locations(group)
    del before[frame.name]
    empty_file.motionnet.tree = tree
    path = tmp_path / "placed.json"
    assert bpy.ops.motionnet.export_controller(filepath=str(path)) == {"FINISHED"}
    data = json.loads(path.read_text())
    assert {n["id"]: tuple(n["location"]) for n in data["nodes"]} == before
    assert {n["id"]: tuple(n["location"]) for n in data["groups"]["leg"]["nodes"]} == \
        group_before
    assert bpy.ops.motionnet.import_controller(filepath=str(path)) == {"FINISHED"}
    imported = empty_file.motionnet.tree
    assert imported != tree
    # the frame is kept, its node inside it and both where they were drawn
    assert _locations(imported) == {**before, frame.name: (40.0, 50.0)}
    assert imported.nodes["gain"].parent == imported.nodes[frame.name]
    leg = next(ref.tree for ref in imported.groups if ref.tree.group_name == "leg")
    assert leg != group and _locations(leg) == group_before
    again = tmp_path / "again.json"
    assert bpy.ops.motionnet.export_controller(filepath=str(again)) == {"FINISHED"}
    assert again.read_bytes() == path.read_bytes()


def test_a_file_without_locations_is_laid_out_by_depth(empty_file, tmp_path):
    from motionnet.motionnet_addon.nodes.convert import LAYOUT_DX, LAYOUT_DY
    from motionnet.node_tree.graph import Graph
    from motionnet.node_tree.json_format import dumps

    graph = Graph()
    graph.add("a", "Constant", value=0.5)
    graph.add("b", "Constant", value=0.25)
    graph.add("sum", "Add")
    graph.add("limit", "Clamp")
    graph.add("out", "ControlOutput", targets=[{"channel": "stiffness"}])
    for source, target in (("a", "sum"), ("b", "sum"), ("sum", "limit"), ("limit", "out")):
        graph.link(source, target)
    text = dumps(graph)
    assert '"location"' not in text
    path = tmp_path / "plain.json"
    path.write_text(text)
    assert bpy.ops.motionnet.import_controller(filepath=str(path)) == {"FINISHED"}
    assert _locations(empty_file.motionnet.tree) == {
        "a": (0.0, 0.0), "b": (0.0, -LAYOUT_DY), "sum": (LAYOUT_DX, 0.0),
        "limit": (2 * LAYOUT_DX, 0.0), "out": (3 * LAYOUT_DX, 0.0)}
    # a file placing some nodes: those stay put, the others go in columns below them
    data = json.loads(text)
    data["nodes"][2]["location"] = [500.0, -40.0]
    data["nodes"][4]["location"] = [900.0, 10.0]
    path.write_text(json.dumps(data))
    assert bpy.ops.motionnet.import_controller(filepath=str(path)) == {"FINISHED"}
    top = -40.0 - 2 * LAYOUT_DY
    assert _locations(empty_file.motionnet.tree) == {
        "a": (0.0, top), "b": (0.0, top - LAYOUT_DY), "sum": (500.0, -40.0),
        "limit": (2 * LAYOUT_DX, top), "out": (900.0, 10.0)}


def _layout_of(tree) -> dict:
    """Frames, reroutes and the tree's links as Blender holds them (names, not objects)."""
    def parent(node):
        return node.parent.name if node.parent is not None else None

    frames = {n.name: {"label": n.label, "parent": parent(n), "shrink": n.shrink,
                       "label_size": n.label_size, "size": (n.width, n.height),
                       "location": tuple(n.location_absolute),
                       "nodes": sorted(c.name for c in tree.nodes if c.parent == n
                                       and c.bl_idname not in ("NodeFrame", "NodeReroute"))}
              for n in tree.nodes if n.bl_idname == "NodeFrame"}
    reroutes = {n.name: {"location": tuple(n.location_absolute), "parent": parent(n)}
                for n in tree.nodes if n.bl_idname == "NodeReroute"}
    links = sorted((k.from_node.name, k.from_socket.identifier, k.to_node.name,
                    k.to_socket.identifier) for k in tree.links)
    return {"frames": frames, "reroutes": reroutes, "links": links}


def _framed_tree():
    """An animator's layout: frame 'inputs' (a, b) inside frame 'network' (sum, limit, one
    reroute), sum -> limit through two reroutes, limit fanned out to two outputs by one."""
    from motionnet.node_tree.graph import Graph

    graph = Graph(name="framed")
    graph.add("a", "Constant", value=0.5)
    graph.add("b", "Constant", value=0.25)
    graph.add("sum", "Add")
    graph.add("limit", "Clamp", low=0.0, high=0.6)
    graph.add("stiff", "ControlOutput", targets=[{"channel": "stiffness"}])
    graph.add("ratio", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    for source, target in (("a", "sum"), ("b", "sum"), ("sum", "limit"), ("limit", "stiff"),
                           ("limit", "ratio")):
        graph.link(source, target)
    tree = graph_to_tree(graph)
    nodes, links = tree.nodes, tree.links
    outer, inner = nodes.new("NodeFrame"), nodes.new("NodeFrame")
    outer.name, outer.label, outer.location = "network", "The network", (-40.0, 300.0)
    inner.name, inner.label, inner.label_size = "inputs", "Inputs", 32
    inner.parent = outer
    inner.location_absolute = (-30.5, 250.25)
    outer.shrink = False
    outer.width, outer.height = 900.5, 420.0
    for name, place in (("a", (-20.0, 200.0)), ("b", (-20.0, 20.0))):
        nodes[name].parent = inner
        nodes[name].location_absolute = place
    nodes["sum"].parent = nodes["limit"].parent = outer
    nodes["sum"].location_absolute = (300.0, 100.0)
    reroutes = {}
    for name, place in (("r1", (450.0, 80.0)), ("r2", (450.0, -60.0)), ("fan", (700.0, 0.0))):
        reroutes[name] = nodes.new("NodeReroute")
        reroutes[name].name = name
        reroutes[name].location = place
    reroutes["r2"].parent = outer
    reroutes["r2"].location_absolute = (451.5, -61.0)
    for link in list(links):
        if link.from_node.name in ("sum", "limit"):
            links.remove(link)
    sockets = [(nodes["sum"].outputs[0], reroutes["r1"].inputs[0]),
               (reroutes["r1"].outputs[0], reroutes["r2"].inputs[0]),
               (reroutes["r2"].outputs[0], nodes["limit"].inputs[0]),
               (nodes["limit"].outputs[0], reroutes["fan"].inputs[0]),
               (reroutes["fan"].outputs[0], nodes["stiff"].inputs[0]),
               (reroutes["fan"].outputs[0], nodes["ratio"].inputs[0])]
    for source, target in sockets:
        links.new(source, target)
    return tree, graph


def test_frames_and_reroutes_survive_export_and_import(empty_file, tmp_path):
    from motionnet.motionnet_addon.nodes.tree import check_tree
    from motionnet.node_tree.json_format import normalised
    from motionnet.node_tree.network import compile_graph

    tree, graph = _framed_tree()
    before = _layout_of(tree)
    assert len(before["links"]) == 8 and len(before["reroutes"]) == 3
    assert before["frames"]["inputs"]["nodes"] == ["a", "b"]
    empty_file.motionnet.tree = tree
    path = tmp_path / "framed.json"
    assert bpy.ops.motionnet.export_controller(filepath=str(path)) == {"FINISHED"}
    data = json.loads(path.read_text())
    assert [(f["id"], f["parent"], f["nodes"]) for f in data["frames"]] == [
        ("network", None, ["sum", "limit"]), ("inputs", "network", ["a", "b"])]
    assert {r["id"]: r["parent"] for r in data["reroutes"]} == {
        "r1": None, "r2": "network", "fan": None}
    assert {(k["from"][0], k["to"][0]): k.get("via") for k in data["links"]} == {
        ("a", "sum"): None, ("b", "sum"): None, ("sum", "limit"): ["r1", "r2"],
        ("limit", "stiff"): ["fan"], ("limit", "ratio"): ["fan"]}

    assert bpy.ops.motionnet.import_controller(filepath=str(path)) == {"FINISHED"}
    imported = empty_file.motionnet.tree
    assert imported != tree
    after = _layout_of(imported)
    # the same reroute chains, each shared segment once (8 links, not 9)
    assert after["links"] == before["links"]
    assert after["reroutes"].keys() == before["reroutes"].keys()
    for name, reroute in before["reroutes"].items():
        assert after["reroutes"][name]["parent"] == reroute["parent"]
        assert after["reroutes"][name]["location"] == pytest.approx(reroute["location"],
                                                                    abs=1e-3)
    assert after["frames"].keys() == before["frames"].keys()
    for name, frame in before["frames"].items():
        got = after["frames"][name]
        for key in ("label", "parent", "nodes", "shrink", "label_size"):
            assert got[key] == frame[key], (name, key)
        assert got["location"] == pytest.approx(frame["location"], abs=1e-3)
        assert got["size"] == pytest.approx(frame["size"], abs=1e-3)
    assert _locations(imported) == _locations(tree)  # float32 in, float32 out: exact
    assert imported.nodes["a"].location_absolute[:] == pytest.approx((-20.0, 200.0))
    # the engine sees the graph the tree was built from: straight links, same values
    converted = tree_to_graph(imported)
    assert converted == tree_to_graph(tree) == normalised(graph)
    assert [(k.from_node, k.to_node) for k in converted.links] == [
        (k.from_node, k.to_node) for k in graph.links]
    assert check_tree(imported) == ""
    net = compile_graph(converted)
    assert {str(k): v for k, v in net.evaluate(0.5, {}).items()} == {
        "stiffness": 0.6, "toe_heel_ratio": 0.6}
    again = tmp_path / "again.json"
    assert bpy.ops.motionnet.export_controller(filepath=str(again)) == {"FINISHED"}
    assert again.read_bytes() == path.read_bytes()


def test_frames_and_reroutes_in_a_group_tree_survive(empty_file, every_kind_graph, tmp_path):
    tree = graph_to_tree(every_kind_graph)
    leg = tree.nodes["leg"].group_tree
    frame = leg.nodes.new("NodeFrame")
    frame.name, frame.label = "leg frame", "One leg"
    inside = [n for n in leg.nodes if n.bl_idname not in ("NodeFrame", "NodeReroute")][:2]
    for node in inside:
        node.parent = frame
    link = next(k for k in leg.links if k.to_node.bl_idname != "NodeReroute")
    source, target = link.from_socket, link.to_socket
    leg.links.remove(link)
    reroute = leg.nodes.new("NodeReroute")
    reroute.name, reroute.location = "leg bend", (12.0, -34.0)
    leg.links.new(source, reroute.inputs[0])
    leg.links.new(reroute.outputs[0], target)
    before = _layout_of(leg)
    empty_file.motionnet.tree = tree
    path = tmp_path / "leg.json"
    assert bpy.ops.motionnet.export_controller(filepath=str(path)) == {"FINISHED"}
    group = json.loads(path.read_text())["groups"]["leg"]
    assert [f["nodes"] for f in group["frames"]] == [[n.name for n in inside]]
    assert [k.get("via") for k in group["links"]].count(["leg bend"]) == 1
    assert bpy.ops.motionnet.import_controller(filepath=str(path)) == {"FINISHED"}
    imported = next(ref.tree for ref in empty_file.motionnet.tree.groups
                    if ref.tree.group_name == "leg")
    assert imported != leg
    assert _layout_of(imported) == before
    assert tree_to_graph(empty_file.motionnet.tree) == tree_to_graph(tree)


# -- issue 16: the exported file evaluates headless as the Graph Editor shows ---------------
FPS = 24
TICKS_10_S = [k / 60.0 for k in range(601)]  # every 60 Hz tick of a 10 s run
CURVES = {  # node: [(frames, values, interpolation, extrapolation, cycles)], frames at 24 fps
    # keys a hair (within and beyond 1e-4 frames) off the frames ticks land on (0.4 k)
    "hold": [([0.0, 12.00005, 24.00015, 35.99995, 48.0], [0.5, 2.0, -1.0, 3.0, 1.0],
              "CONSTANT", "CONSTANT", ("MIRROR", "MIRROR", 0, 0))],
    "swing": [([-3.0, 10.0, 21.7, 40.00012], [0.0, 1.5, -0.7, 0.4],
               "BEZIER", "LINEAR", ("REPEAT_OFFSET", "REPEAT_OFFSET", 0, 2))],
    "foot": [([0.0, 7.99995, 30.0], [0.1, 0.3, 0.1], "LINEAR", "LINEAR", ("REPEAT", "NONE",
                                                                           0, 0)),
             ([2.0, 14.4, 33.3], [0.0, 0.05, 0.0], "BEZIER", "CONSTANT", None),
             ([0.0, 18.00005, 36.0], [0.0, 0.15, 0.0], "CONSTANT", "CONSTANT",
              ("REPEAT", "MIRROR", 1, 3))],
    # step functions: an endless repeat whose period end falls on a tick, a one-off
    "beat": [([0.0, 12.00005, 19.99995, 36.0], [1.0, 0.0, 1.0, 0.0], "CONSTANT", "CONSTANT",
              ("REPEAT", "REPEAT", 0, 0))],
    "lift": [([6.0, 24.00005, 60.4], [0.0, 1.0, 0.0], "CONSTANT", "CONSTANT", None)],
}


def _keyed_24_fps_tree(scene):
    from motionnet.node_tree.graph import Graph

    scene.render.fps, scene.render.fps_base = FPS, 1.0
    graph = Graph(name="keyed at 24 fps")
    for name in CURVES:
        graph.add(name, "StepFunction" if name in ("beat", "lift") else "Trajectory",
                  label=f"{name} curve")
    tree = graph_to_tree(graph)
    for name, curves in CURVES.items():
        node = tree.nodes[name]
        existing = fcurves.node_fcurves(tree, node.curve_name)
        for component, (frames, values, ipo, extrapolation, cycles) in enumerate(curves):
            fcurve = existing[component] if component < len(existing) else \
                fcurves.new_fcurve(tree, node.curve_name, component, node.label)
            fcurve.keyframe_points.clear()
            for modifier in list(fcurve.modifiers):
                fcurve.modifiers.remove(modifier)
            for frame, value in zip(frames, values, strict=True):
                fcurve.keyframe_points.insert(frame, value).interpolation = ipo
            fcurve.extrapolation = extrapolation
            if cycles is not None:
                modifier = fcurve.modifiers.new("CYCLES")
                (modifier.mode_before, modifier.mode_after, modifier.cycles_before,
                 modifier.cycles_after) = cycles
            fcurve.update()
            if name == "swing":  # handles dragged past the neighbouring keys
                points = fcurve.keyframe_points
                points[1].handle_left_type = points[1].handle_right_type = "FREE"
                points[1].handle_left, points[1].handle_right = (1.0, 3.0), (25.0, -2.0)
    return tree


def _engine_values(graph) -> dict[str, np.ndarray]:
    """Each node's value at every tick, evaluated as the simulation does (columns: curves)."""
    from motionnet.node_tree.network import compile_graph

    network = compile_graph(graph)
    values: dict[str, list] = {name: [] for name in CURVES}
    for t in TICKS_10_S:
        network.evaluate(t, {})
        for name, column in values.items():
            value = network.evaluators[name].value(t)
            column.append(value.level if hasattr(value, "level") else value)
    return {name: np.array(v, dtype=np.float64).reshape(len(TICKS_10_S), -1)
            for name, v in values.items()}


def test_an_exported_24_fps_tree_evaluates_headless_as_the_graph_editor(empty_file, tmp_path):
    """Exported from a 24 fps scene and read back without Blender (what the command line and
    the search's workers do), every curve equals `FCurve.evaluate(t * 24)` at every tick, to
    the bit; the same file without its frame rates (evaluated in seconds) does not."""
    from motionnet.node_tree.json_format import load, loads

    tree = _keyed_24_fps_tree(empty_file)
    empty_file.motionnet.tree = tree
    path = tmp_path / "keyed_24.json"
    assert bpy.ops.motionnet.export_controller(filepath=str(path)) == {"FINISHED"}
    text = path.read_text()
    assert text.count('"frame_rate": 24.0') == 1 + 3 + 1 + 2  # 5 splines and 2 step keys
    blender = {name: np.array([[c.evaluate(t * FPS) for c in fcurves.node_fcurves(
        tree, tree.nodes[name].curve_name)] for t in TICKS_10_S]) for name in CURVES}
    headless = _engine_values(load(path))
    for name in CURVES:
        assert blender[name].shape == headless[name].shape == (601, len(CURVES[name]))
        assert headless[name].tolist() == blender[name].tolist(), name
    # the test has teeth: read in seconds, the curves keyed next to ticks fall the other way
    data = json.loads(text)
    for node in data["nodes"]:
        node["properties"].pop("frame_rate", None)
        for spline in node["properties"].get("splines", ()):
            del spline["frame_rate"]
    seconds = _engine_values(loads(json.dumps(data)))
    differ = {name for name in CURVES if seconds[name].tolist() != blender[name].tolist()}
    assert differ == set(CURVES)  # steps and constants by whole levels, the rest by ~1e-5
