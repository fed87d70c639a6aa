"""Takes baked in 24, 25, 30 and 60 fps scenes hold the simulated poses at their frames.

The simulation keeps its own rates (1200 Hz physics, 60 Hz ticks); a take keys frame f with
the pose at (f - frame_start) / fps. The reference here is a second run of the same scene,
stepped one physics step at a time with its bodies' kinematics computed after each step: no
part of the baker's recording is used for it.
"""

from __future__ import annotations

import json
from pathlib import Path

import bpy
import mujoco
import numpy as np
import pytest
from motionnet.motionnet_addon.character.operators import add_humanoid
from motionnet.motionnet_addon.cli import main as cli
from motionnet.motionnet_addon.io.operators import import_controller
from motionnet.motionnet_addon.nodes import fcurves
from motionnet.motionnet_addon.nodes.fcurves import scene_fps
from motionnet.motionnet_addon.simulation.runner import SimulationRunner
from motionnet.motionnet_addon.takes.bake import TakeBaker
from motionnet.node_tree.json_format import load

from .conftest import pop_frame_rates

STANDING = "controllers/standing.json"
SECONDS = 1.0


def _scene(fps: int, fps_base: float = 1.0, frame_start: int = 1):
    """The humanoid under the standing controller in the context scene at `fps`/`fps_base`."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = fps, fps_base
    add_humanoid(bpy.context, new_scene=False)
    scene.motionnet.tree = import_controller(STANDING, scene_fps(scene))
    scene.frame_start = frame_start
    scene.frame_end = frame_start + int(round(SECONDS * scene_fps(scene)))
    return scene


def _reference_steps(scene, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Body positions and quaternions of the scene's run at physics steps 0..steps, from a
    run of its own: each tick as `Simulation.tick` does it (forward, the controller's tick,
    its physics steps), one `step(1)` at a time, the kinematics computed after each."""
    runner = SimulationRunner.from_scene(scene, write_pose=False)
    sim = runner.sim
    ids = [sim.index.body_ids[b.name] for b in sim.character.bodies]
    positions = [sim.data.xpos[ids].copy()]
    rotations = [sim.data.xquat[ids].copy()]
    while len(positions) <= steps:
        sim.forward()
        sim.controller.on_tick(sim)
        for _ in range(sim.substeps):
            sim.step(1)
            mujoco.mj_kinematics(sim.model, sim.data)  # the next step1 recomputes it all
            positions.append(sim.data.xpos[ids].copy())
            rotations.append(sim.data.xquat[ids].copy())
    return np.array(positions[:steps + 1]), np.array(rotations[:steps + 1])


def _bake(scene) -> TakeBaker:
    runner = SimulationRunner.from_scene(scene, write_pose=False)
    baker = TakeBaker(runner, scene.motionnet.character, scene.frame_start, scene.frame_end,
                      scene_fps(scene))
    while not baker.step(25):
        pass
    baker.track = baker.finish()
    return baker


def _keys(track, path: str, index: int) -> np.ndarray:
    strip = track.strips[0]
    bag = strip.action.layers[0].strips[0].channelbag(strip.action_slot)
    fcurve = bag.fcurves.find(path, index=index)
    co = np.empty(2 * len(fcurve.keyframe_points), np.float32)
    fcurve.keyframe_points.foreach_get("co", co)
    return co.reshape(-1, 2)


@pytest.mark.parametrize(("fps", "frame_start"), [(24, 1), (25, 1), (30, 11), (60, 1)])
def test_a_take_keys_each_frame_with_the_simulated_pose_at_its_time(fps, frame_start):
    scene = _scene(fps, frame_start=frame_start)
    baker = _bake(scene)
    track = baker.track
    frames = np.arange(frame_start, frame_start + fps + 1)
    steps = np.rint((frames - frame_start) / fps * 1200).astype(int)  # exact: fps divides 1200
    ref_pos, ref_quat = _reference_steps(scene, int(steps[-1]))
    ref_pos, ref_quat = ref_pos[steps], ref_quat[steps]
    # the keys: one a frame, on whole frames, the take 1 s long at every rate
    names = baker.names
    pelvis_z = _keys(track, 'pose.bones["pelvis"].location', 2)
    assert np.array_equal(pelvis_z[:, 0], frames.astype(np.float32))
    action = track.strips[0].action
    assert action["motionnet_take"]["simulated_seconds"] == pytest.approx(SECONDS, abs=1e-12)
    assert (pelvis_z[-1, 0] - pelvis_z[0, 0]) / fps == pytest.approx(SECONDS)
    # each key is the bone value of the reference bodies at that frame's time
    locations, rotations = baker.writer.compute_many(ref_pos, ref_quat)
    worst = 0.0
    for column, bone in enumerate(names):
        for index in range(3):
            keys = _keys(track, f'pose.bones["{bone}"].location', index)[:, 1]
            worst = max(worst, float(np.max(np.abs(keys - locations[:, column, index]))))
        quat = np.stack([_keys(track, f'pose.bones["{bone}"].rotation_quaternion', i)[:, 1]
                         for i in range(4)], axis=-1)
        dots = np.abs(np.sum(quat * rotations[:, column], axis=-1))
        worst = max(worst, float(np.max(1.0 - dots)))
    assert worst < 2e-6, worst  # float32 keys
    # played back, the bones stand where the reference bodies are (bone head = body origin)
    obj = scene.motionnet.character
    heads = []
    for frame in frames[::max(1, fps // 6)]:
        scene.frame_set(int(frame))
        heads.append(max(float(np.max(np.abs(np.array(obj.pose.bones[name].head)
                                             - ref_pos[frame - frame_start, column])))
                         for column, name in enumerate(names)))
    assert max(heads) < 1e-5, heads
    # the pelvis moved within the second: the comparison is not of a still pose
    assert np.ptp(ref_pos[:, 0, 2]) > 1e-4


def test_a_take_between_physics_steps_interpolates_the_two_around_each_frame():
    """At 29.97 fps (30 / 1.001) a frame falls between two physics steps, 1/1200 s apart."""
    scene = _scene(30, 1.001)
    fps = scene_fps(scene)
    baker = _bake(scene)
    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    exact = (frames - scene.frame_start) / fps * 1200
    ref_pos, _ = _reference_steps(scene, int(np.ceil(exact[-1])))
    low = np.floor(exact).astype(int)
    weight = exact - low
    high = np.minimum(low + 1, len(ref_pos) - 1)
    expected = ref_pos[low] * (1 - weight[:, None, None]) + ref_pos[high] * weight[:, None, None]
    positions, _ = baker.frame_poses()
    assert len(positions) == len(frames) == 31
    assert np.max(np.abs(positions - expected)) < 1e-9
    assert np.count_nonzero(weight > 0.01) > 20  # most frames are between steps
    keys = _keys(baker.track, 'pose.bones["pelvis"].location', 0)
    assert np.array_equal(keys[:, 0], frames.astype(np.float32))


def test_add_humanoid_in_a_new_scene_keeps_the_frame_rate(empty_file):
    empty_file.render.fps, empty_file.render.fps_base = 24, 1.001
    assert bpy.ops.motionnet.add_humanoid(new_scene=True) == {"FINISHED"}
    obj = bpy.data.objects["MotionNet Humanoid"]
    scene = obj.users_scene[0]
    assert scene != empty_file
    assert (scene.render.fps, scene.render.fps_base) == (24, pytest.approx(1.001))
    assert (scene.frame_start, scene.frame_end) == (1, 1 + round(10 * 24 / 1.001))
    # the standing controller's curves are keyed in this scene's frames (t * 23.976), and
    # read back in them the run's trajectories are the file's (to float32 frames)
    fps = 24 / scene.render.fps_base
    bag = fcurves.channelbag(scene.motionnet.tree)
    frames = sorted({round(float(k.co[0]), 3) for fc in bag.fcurves for k in fc.keyframe_points})
    shipped = load(STANDING)
    times = {key.time for node in shipped.nodes if node.kind == "Trajectory"
             for spline in node.properties["splines"] for key in spline.keyframes}
    times |= {t for node in shipped.nodes if node.kind == "StepFunction"
              for t, _ in node.properties["keys"]}
    assert frames == sorted({round(t * fps, 3) for t in times}) and max(times) > 0
    graph = SimulationRunner.from_scene(scene, write_pose=False).graph
    for node in shipped.nodes:
        if node.kind == "Trajectory":
            mine = graph.node(node.id).properties["splines"]
            for theirs, ours in zip(node.properties["splines"], mine, strict=True):
                for a, b in zip(theirs.keyframes, ours.keyframes, strict=True):
                    assert b.time == pytest.approx(a.time, rel=1e-6, abs=1e-7)


def test_the_command_line_take_bakes_at_its_frame_rate(tmp_path):
    assert cli._fps("24") == (24, 1.0) and cli._fps("29.97") == (30, 1.001)
    for bad in ("0", "24.5", "fast", "100000"):
        with pytest.raises(Exception, match="frame rate"):
            cli._fps(bad)
    scene = cli.new_take_scene(cli.CONTROLLERS / "standing.json", (25, 1.0))
    assert scene_fps(scene) == 25.0
    summary = cli.bake(scene, 1.0, [cli.PushSpec("torso", (30.0, 0.0, 0.0), 0.2, 0.1)])
    assert (scene.frame_start, scene.frame_end) == (1, 26)
    assert summary["simulated_s"] == pytest.approx(1.0) and not summary["error"]
    track = scene.motionnet.character.animation_data.nla_tracks[summary["take"]]
    keys = _keys(track, 'pose.bones["pelvis"].location', 0)
    assert np.array_equal(keys[:, 0], np.arange(1, 27, dtype=np.float32))
    # the controller goes out as it came in, its curves keyed and read at 25 fps (times to
    # float32 frames: the shipped handles are thirds of a second, not whole 25 fps frames)
    saved = cli.save_outputs(scene, tmp_path, "take")
    exported = json.loads(Path(saved["controller"]).read_text())
    assert pop_frame_rates(exported) == [25.0, 25.0]  # the two curves say the frames it is keyed in
    _same_numbers(exported, json.loads(Path(STANDING).read_text()), "$")


def _same_numbers(got, want, where: str) -> None:
    if isinstance(want, dict):
        assert set(got) - {"location"} == set(want) - {"location"}, where
        for key in set(want) - {"location"}:
            _same_numbers(got[key], want[key], f"{where}.{key}")
    elif isinstance(want, list):
        assert len(got) == len(want), where
        for index, (a, b) in enumerate(zip(got, want, strict=True)):
            _same_numbers(a, b, f"{where}[{index}]")
    elif isinstance(want, float) and not isinstance(want, bool):
        assert got == pytest.approx(want, rel=1e-6, abs=1e-7), where
    else:
        assert got == want, where


def test_the_command_line_refuses_a_take_shorter_than_a_frame_at_its_rate(tmp_path, capsys):
    """1/60 s is a frame at 60 fps, not at 24: said before anything is simulated."""
    status = cli.main(["take", STANDING, "--seconds", "0.02", "--fps", "24", "--out",
                       str(tmp_path / "out")])
    assert status == 2
    assert capsys.readouterr().err.strip() == ("error: argument --seconds: 0.02 s is less than "
                                               "one frame at 24 fps")
    assert not (tmp_path / "out").exists()
