"""The runner the Simulate operator drives, pushes, divergence, and baking takes."""

from __future__ import annotations

import bpy
import numpy as np
import pytest
from motionnet.motionnet_addon.character.operators import add_humanoid
from motionnet.motionnet_addon.nodes import live
from motionnet.motionnet_addon.nodes.convert import graph_to_tree
from motionnet.motionnet_addon.simulation import operators as ops_simulation
from motionnet.motionnet_addon.simulation.runner import SimulationRunner
from motionnet.motionnet_addon.takes.bake import TakeBaker
from motionnet.node_tree.graph import Graph
from motionnet.node_tree.json_format import load

STANDING = "controllers/standing.json"


@pytest.fixture
def scene(empty_file):
    """The humanoid in its scene, the shipped standing controller chosen."""
    obj = add_humanoid(bpy.context, new_scene=False)
    tree = graph_to_tree(load(STANDING))
    empty_file.motionnet.tree = tree
    assert empty_file.motionnet.character == obj
    return empty_file


def test_runner_stands_for_a_second_and_writes_the_pose(scene):
    runner = SimulationRunner.from_scene(scene)
    report = runner.run(1.0)
    assert report.ok and report.time == pytest.approx(1.0)
    assert not report.fallen and report.falls == 0
    assert report.real_time_factor > 0.0
    pelvis = scene.motionnet.character.pose.bones["pelvis"]
    bpy.context.view_layer.update()
    assert np.allclose(pelvis.matrix.translation, runner.sim.body_position("pelvis"), atol=1e-5)
    # every node shows its current value
    values = runner.node_values()
    assert set(values) == {node.id for node in runner.graph.nodes}
    assert live.text(scene.motionnet.tree, "balance on") == "high"
    assert "t =   1.00 s" in report.status_text()
    runner.finish()
    assert live.text(scene.motionnet.tree, "balance on") is None


def test_pushes_move_the_character_and_a_hard_one_fells_it(scene):
    runner = SimulationRunner.from_scene(scene, write_pose=False)
    runner.run(1.0)
    runner.push("torso", (100.0, 0.0, 0.0), 0.2, heading=True)
    report = runner.run(2.0)
    assert not report.fallen and runner.distance() > 0.002
    runner.push("torso", (900.0, 0.0, 0.0), 0.2)
    report = runner.run(2.0)
    assert report.fallen and report.falls == 1


def test_a_diverging_simulation_stops_with_a_report(scene):
    runner = SimulationRunner.from_scene(scene, write_pose=False)
    runner.push("torso", (1e12, 0.0, 0.0), 0.1)
    report = runner.run(1.0)
    assert not report.ok and "diverged" in report.error
    assert runner.tick() == report  # stopped: no further steps, no exception


def test_a_network_error_while_running_stops_with_a_report():
    from motionnet.physics.humanoid import default_humanoid

    graph = Graph()  # loads and compiles; its period is below the resolution of any tick time
    graph.add("stance", "StepFunction", keys=((0.0, 1.0), (5e-324, 0.0)), periodic=True)
    graph.add("out", "ControlOutput", targets=[{"channel": "stance_state"}])
    graph.link("stance", "out")
    runner = SimulationRunner(default_humanoid(), graph)
    report = runner.run(0.5)
    assert not report.ok and report.time < 0.05  # stopped at once, not after 0.5 s
    assert report.error.startswith("node 'stance': periodic step keys repeat every 5e-324 s")
    assert runner.tick() == report  # stopped: no further steps, no exception


def test_simulate_operator_runs_headless(scene):
    assert bpy.ops.motionnet.simulate(seconds=0.5) == {"FINISHED"}
    assert "t =   0.50 s" in scene.motionnet.status


def test_a_run_that_cannot_start_marks_the_node(empty_file):
    add_humanoid(bpy.context, new_scene=False)
    graph = Graph()
    graph.add("m", "Modulation")
    tree = graph_to_tree(graph)
    empty_file.motionnet.tree = tree
    with pytest.raises(RuntimeError, match="required input"):
        bpy.ops.motionnet.simulate(seconds=0.5)
    assert "required input" in tree.nodes["m"].motionnet_error


def test_push_operator_pushes_the_active_bone_of_the_running_simulation(scene):
    obj = scene.motionnet.character
    runner = SimulationRunner.from_scene(scene)
    ops_simulation.ACTIVE["runner"] = runner
    try:
        obj.data.bones.active = obj.data.bones["head"]
        bpy.context.view_layer.objects.active = obj
        assert bpy.ops.motionnet.push(direction="LEFT", force=40.0, duration=0.5) == {"FINISHED"}
    finally:
        ops_simulation.ACTIVE["runner"] = None
    (push,) = runner.sim.pending_pushes
    assert push.body == "head" and push.force == pytest.approx((0.0, 40.0, 0.0))
    assert len(scene.motionnet.pushes) == 0  # pushed at once, nothing keyed


def test_push_operator_keys_a_push_at_the_current_frame_without_a_run(scene):
    obj = scene.motionnet.character
    obj.data.bones.active = obj.data.bones["head"]
    bpy.context.view_layer.objects.active = obj
    scene.frame_set(37)
    assert bpy.ops.motionnet.push(direction="BACKWARD", force=80.0, duration=0.3) == {"FINISHED"}
    (item,) = scene.motionnet.pushes
    assert (item.body, item.frame) == ("head", 37)
    assert tuple(item.force) == (-80.0, 0.0, 0.0) and item.duration == pytest.approx(0.3)
    assert bpy.ops.motionnet.push_add() == {"FINISHED"}
    assert len(scene.motionnet.pushes) == 2 and scene.motionnet.push_index == 1
    assert bpy.ops.motionnet.push_remove() == {"FINISHED"}
    assert [p.frame for p in scene.motionnet.pushes] == [37]
    scene.motionnet.character = None  # poll: no character, nothing to push
    with pytest.raises(RuntimeError):
        bpy.ops.motionnet.push(direction="LEFT")


def test_bake_writes_take_1_with_foreach_set_then_take_2(scene):
    scene.frame_start, scene.frame_end = 1, 61
    obj = scene.motionnet.character
    runner = SimulationRunner.from_scene(scene, write_pose=False)
    baker = TakeBaker(runner, obj, scene.frame_start, scene.frame_end, 60.0)
    while not baker.step(30):
        pass
    track = baker.finish()
    assert track.name == "Take 1"
    (strip,) = track.strips
    action = strip.action
    bag = action.layers[0].strips[0].channelbag(strip.action_slot)
    bodies = len(runner.sim.character.bodies)
    assert len(bag.fcurves) == 7 * bodies
    fcurve = bag.fcurves.find('pose.bones["pelvis"].location', index=2)
    keys = np.empty(2 * 61, np.float32)
    fcurve.keyframe_points.foreach_get("co", keys)
    assert np.array_equal(keys[0::2], np.arange(1, 62, dtype=np.float32))
    assert np.array_equal(keys[1::2], baker.locations[:, 0, 2].astype(np.float32))
    assert {k.interpolation for k in fcurve.keyframe_points} == {"LINEAR"}
    # how fast the keys are written (one foreach_set per curve) is bench/blender_writeback.py's
    # bake_share, measured against the simulation in the same run, not a timed test
    # the take plays back: the pose at frame 31 is the simulated pose at 0.5 s
    scene.frame_set(31)
    bpy.context.view_layer.update()
    assert obj.pose.bones["pelvis"].location.z == pytest.approx(baker.locations[30, 0, 2],
                                                                abs=1e-6)
    assert bpy.ops.motionnet.bake_take() == {"FINISHED"}
    tracks = obj.animation_data.nla_tracks
    assert [t.name for t in tracks] == ["Take 1", "Take 2"]
    assert tracks["Take 1"].mute and not tracks["Take 2"].mute


class _Event:
    def __init__(self, type_: str, value: str = "PRESS") -> None:
        self.type, self.value = type_, value


def test_modal_steps_on_timer_pauses_on_space_and_cancel_restores_the_pose(scene):
    """Background Blender sends no events: the modal handler is fed them by hand."""
    from types import MethodType, SimpleNamespace

    from motionnet.motionnet_addon.character.armature import PoseBackup

    operator_class = ops_simulation.MOTIONNET_OT_simulate
    character = scene.motionnet.character
    context = bpy.context
    reports = []
    fake = SimpleNamespace(_runner=SimulationRunner.from_scene(scene),
                           _backup=PoseBackup(character), _paused=False, _nla=None,
                           _timer=context.window_manager.event_timer_add(
                               1.0, window=context.window),
                           report=lambda kind, text: reports.append(text))
    fake._status = MethodType(operator_class._status, fake)
    fake._end = MethodType(operator_class._end, fake)
    for _ in range(6):
        assert operator_class.modal(fake, context, _Event("TIMER", "NOTHING")) == \
            {"PASS_THROUGH"}
    assert fake._runner.ticks == 6
    assert operator_class.modal(fake, context, _Event("SPACE")) == {"RUNNING_MODAL"}
    operator_class.modal(fake, context, _Event("TIMER", "NOTHING"))
    assert fake._runner.ticks == 6  # paused
    assert any(b.location.length > 0 for b in character.pose.bones)
    assert operator_class.modal(fake, context, _Event("ESC")) == {"CANCELLED"}
    assert all(b.location.length == 0 for b in character.pose.bones)
    assert "cancelled" in scene.motionnet.status and ops_simulation.ACTIVE["runner"] is None
