"""Pushes keyed into the scene: every run of it pushes (live, bake, command line), with real
bpy and MuJoCo; a push that cannot be scheduled is an error naming it, and changes nothing."""

from __future__ import annotations

import math

import bpy
import numpy as np
import pytest
from motionnet.motionnet_addon.character.operators import add_humanoid
from motionnet.motionnet_addon.cli import main as cli
from motionnet.motionnet_addon.io.operators import import_controller
from motionnet.motionnet_addon.nodes.fcurves import scene_fps
from motionnet.motionnet_addon.simulation.operators import key_push
from motionnet.motionnet_addon.simulation.runner import PushError, SimulationRunner
from motionnet.physics.simulation import Push

STANDING = "controllers/standing.json"
FPS = 30
PUSH_FRAME = 16  # 0.5 s after the start frame 1, at 30 fps


@pytest.fixture
def scene():
    """The humanoid under the standing controller, a 1.5 s range at 30 fps."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    add_humanoid(bpy.context, new_scene=False)
    scene.motionnet.tree = import_controller(STANDING, scene_fps(scene))
    scene.frame_start, scene.frame_end = 1, 1 + int(1.5 * FPS)
    return scene


def _take_values(track) -> np.ndarray:
    """Every F-curve's key values of a take, (curves, frames), in a fixed curve order."""
    strip = track.strips[0]
    bag = strip.action.layers[0].strips[0].channelbag(strip.action_slot)
    rows = []
    for fcurve in sorted(bag.fcurves, key=lambda f: (f.data_path, f.array_index)):
        co = np.empty(2 * len(fcurve.keyframe_points), np.float32)
        fcurve.keyframe_points.foreach_get("co", co)
        rows.append(co[1::2])
    return np.array(rows)


def _bake(scene):
    assert bpy.ops.motionnet.bake_take() == {"FINISHED"}
    track = scene.motionnet.character.animation_data.nla_tracks[-1]
    return track, _take_values(track), dict(track.strips[0].action["motionnet_take"])


def test_a_keyed_push_is_in_the_baked_take_from_its_frame(scene):
    plain, still, plain_meta = _bake(scene)
    key_push(scene, "torso", (300.0, 0.0, 0.0), 0.1, frame=PUSH_FRAME)
    pushed, moved, pushed_meta = _bake(scene)
    assert [plain.name, pushed.name] == ["Take 1", "Take 2"]
    # up to the push's frame the takes are the same to the bit; after it they part
    push_column = PUSH_FRAME - scene.frame_start
    assert np.array_equal(still[:, :push_column + 1], moved[:, :push_column + 1])
    assert np.max(np.abs(still[:, push_column + 2] - moved[:, push_column + 2])) > 1e-4
    # 30 N s forward on 70 kg: the centre of mass ends ~6 cm further over the ground (5.8 cm
    # as it settles unpushed, 11.4 cm pushed) and nobody fell
    assert pushed_meta["distance"] > plain_meta["distance"] + 0.04
    assert plain_meta["falls"] == pushed_meta["falls"] == 0
    # played back, the pelvis is ahead (+x, the push's direction) at the end: 5.3 -> 11.8 cm
    obj = scene.motionnet.character
    ahead = []
    for track in (plain, pushed):
        for other in obj.animation_data.nla_tracks:
            other.mute = other != track
        scene.frame_set(scene.frame_end)
        ahead.append(obj.pose.bones["pelvis"].head.x)
    assert ahead[1] - ahead[0] > 0.04, ahead


def test_a_push_keyed_after_the_take_changes_nothing(scene):
    _, still, meta = _bake(scene)
    key_push(scene, "torso", (300.0, 0.0, 0.0), 0.1, frame=scene.frame_end + 5)
    key_push(scene, "torso", (300.0, 0.0, 0.0), 0.1, frame=scene.frame_end)  # starts at the end
    _, later, later_meta = _bake(scene)
    assert np.array_equal(still, later)
    assert later_meta["distance"] == meta["distance"]
    # the live run still has them: it goes on past the end frame
    runner = SimulationRunner.from_scene(scene, write_pose=False)
    assert [push.start for _, push in runner.scheduled] == [pytest.approx(50 / FPS),
                                                            pytest.approx(45 / FPS)]
    assert len(runner.sim.pending_pushes) == 2


def test_the_live_run_and_the_command_line_push_alike(scene):
    key_push(scene, "torso", (300.0, 0.0, 0.0), 0.1, frame=PUSH_FRAME)
    _, keyed, _ = _bake(scene)
    runner = SimulationRunner.from_scene(scene)  # what Simulate steps
    ((where, push),) = runner.scheduled
    assert push == Push("torso", (300.0, 0.0, 0.0), 0.5, pytest.approx(0.1))
    assert where == f"push 1 (torso at frame {PUSH_FRAME})"
    runner.finish()
    # the command line's --push is the same push: the same take, value for value
    take_scene = cli.new_take_scene(cli.CONTROLLERS / "standing.json", (FPS, 1.0))
    summary = cli.bake(take_scene, 1.5, [cli.PushSpec("torso", (300.0, 0.0, 0.0), 0.5,
                                                      float(np.float32(0.1)))])
    track = take_scene.motionnet.character.animation_data.nla_tracks[summary["take"]]
    assert np.array_equal(_take_values(track), keyed)


@pytest.mark.parametrize(("change", "words"), [
    (lambda item: setattr(item, "body", "tentacle"),
     ["push 2 (tentacle at frame 16)", "no body 'tentacle'"]),
    (lambda item: setattr(item, "force", (math.nan, 0.0, 0.0)),
     ["push 2 (torso at frame 16)", "three finite numbers"]),
])
def test_a_push_that_cannot_be_scheduled_names_its_item_and_nothing_is_baked(scene, change,
                                                                               words):
    key_push(scene, "torso", (100.0, 0.0, 0.0), 0.1, frame=5)
    change(key_push(scene, "torso", (300.0, 0.0, 0.0), 0.1, frame=PUSH_FRAME))
    actions = len(bpy.data.actions)
    with pytest.raises(RuntimeError) as error:
        bpy.ops.motionnet.bake_take()
    for word in words:
        assert word in str(error.value)
    assert len(bpy.data.actions) == actions
    animation = scene.motionnet.character.animation_data
    assert animation is None or len(animation.nla_tracks) == 0
    with pytest.raises(PushError, match=words[1]):
        SimulationRunner.from_scene(scene)


def test_schedule_pushes_checks_every_push_before_scheduling_any(scene):
    runner = SimulationRunner.from_scene(scene, write_pose=False)
    good = ("first", Push("torso", (10.0, 0.0, 0.0), 0.2, 0.1))
    for bad, message in ((Push("torso", (1.0, 0.0, 0.0), 0.2, 0.0), "duration must be a positive"),
                         (Push("torso", (1.0, 0.0, 0.0), 0.2, -1.0), "duration must be a positive"),
                         (Push("torso", (1.0, 0.0, 0.0), math.inf, 0.1), "finite time"),
                         (Push("torso", (1.0, math.inf, 0.0), 0.2, 0.1), "finite numbers")):
        with pytest.raises(PushError, match=rf"^second: .*{message}"):
            runner.schedule_pushes([good, ("second", bad)])
        assert runner.sim.pending_pushes == () and runner.scheduled == []
    # a push keyed before the start frame would push only in part: left out and listed
    runner.schedule_pushes([good, ("early", Push("torso", (10.0, 0.0, 0.0), -0.05, 0.1))])
    assert [where for where, _ in runner.scheduled] == ["first"]
    assert [where for where, _ in runner.unscheduled] == ["early"]
