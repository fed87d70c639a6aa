"""The character as an armature: bones from the physics bodies, proxies, its joint gains list,
pose write-back."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import bpy
import mujoco
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from motionnet.motionnet_addon.character import armature, joint_gains
from motionnet.motionnet_addon.character.operators import add_humanoid
from motionnet.motionnet_addon.errors import CharacterError
from motionnet.physics import character_json
from motionnet.physics.humanoid import default_humanoid
from motionnet.physics.mjcf_import import import_mjcf
from motionnet.physics.rotation import matrix_angle
from motionnet.physics.simulation import Simulation

ANGLE_TOLERANCE = 1e-4  # rad
POSITION_TOLERANCE = 1e-5  # m


def test_humanoid_armature_has_a_bone_and_a_proxy_per_body(empty_file):
    obj = add_humanoid(bpy.context, new_scene=True)
    character = default_humanoid()
    scene = obj.users_scene[0]
    assert scene != empty_file and scene.camera is not None
    assert sorted(b.name for b in obj.data.bones) == sorted(b.name for b in character.bodies)
    for body in character.bodies:
        bone = obj.data.bones[body.name]
        assert (bone.parent.name if bone.parent else None) == body.parent
    proxies = [o for o in scene.objects if o.parent == obj]
    assert len(proxies) == sum(len(b.geoms) for b in character.bodies)
    assert all(p.parent_type == "BONE" for p in proxies)
    assert character_json.loads(obj.motionnet.character_json) == character
    assert scene.motionnet.character == obj
    assert [item.name for item in obj.motionnet_joint_gains] == \
        [body.name for body in character.bodies if body.joint is not None]
    assert joint_gains.in_sync(obj) and armature.character_of(obj) == character
    # the character is in front of the camera: its pelvis projects inside the frame
    view = world_to_camera_view(scene, scene.camera, obj.matrix_world @
                                obj.data.bones["pelvis"].head_local)
    assert 0.0 < view.x < 1.0 and 0.0 < view.y < 1.0 and view.z > 0.0


def _tumbling_simulation() -> Simulation:
    """The humanoid without a controller, pushed over: every body ends up rotated."""
    sim = Simulation.default()
    sim.push("torso", (250.0, 120.0, 0.0), 0.3)
    sim.run(0.8)
    return sim


def test_pose_write_back_matches_the_mujoco_bodies(empty_file):
    obj = add_humanoid(bpy.context, new_scene=False)
    sim = _tumbling_simulation()
    writer = armature.PoseWriter(obj, sim.character, sim.index.body_ids)
    writer.write(sim)
    bpy.context.view_layer.update()
    world = np.array(obj.matrix_world)
    worst_angle = worst_distance = 0.0
    for i, body in enumerate(sim.character.bodies):
        bone = np.array(obj.pose.bones[body.name].matrix)
        body_id = sim.index.body_id(body.name)
        bone_world = world[:3, :3] @ bone[:3, :3] @ writer.offsets[i].T
        body_world = sim.data.xmat[body_id].reshape(3, 3)
        worst_angle = max(worst_angle, matrix_angle(bone_world, body_world))
        head = world[:3, :3] @ bone[:3, 3] + world[:3, 3]
        worst_distance = max(worst_distance, float(np.linalg.norm(head - sim.data.xpos[body_id])))
    assert worst_angle < ANGLE_TOLERANCE
    assert worst_distance < POSITION_TOLERANCE
    # the proxies, parented to the bones, are where MuJoCo's geoms are
    for proxy in (o for o in bpy.context.scene.objects if o.parent == obj):
        geom_id = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_GEOM, proxy.name)
        matrix = np.array(proxy.matrix_world)
        assert matrix_angle(matrix[:3, :3], sim.data.geom_xmat[geom_id].reshape(3, 3)) \
            < ANGLE_TOLERANCE
        assert np.linalg.norm(matrix[:3, 3] - sim.data.geom_xpos[geom_id]) < POSITION_TOLERANCE
    # and the pose really moved: the pelvis tilted by more than 20 degrees
    assert matrix_angle(sim.data.xmat[sim.index.root_id].reshape(3, 3), np.eye(3)) \
        > 0.35


def test_pose_backup_restores_the_pose(empty_file):
    obj = add_humanoid(bpy.context, new_scene=False)
    backup = armature.PoseBackup(obj)
    sim = _tumbling_simulation()
    armature.PoseWriter(obj, sim.character, sim.index.body_ids).write(sim)
    assert any(b.location.length > 0.01 for b in obj.pose.bones)
    backup.restore()
    assert all(b.location.length == 0.0 for b in obj.pose.bones)
    assert all(tuple(b.rotation_quaternion) == (1.0, 0.0, 0.0, 0.0) for b in obj.pose.bones)


def test_mjcf_import_creates_the_matching_armature(empty_file):
    spec = importlib.util.find_spec("dm_control")
    if spec is None:
        pytest.skip("dm-control (pyproject model-packages) is not installed")
    path = Path(next(iter(spec.submodule_search_locations))) / "suite" / "humanoid.xml"
    before = set(bpy.data.objects)
    assert bpy.ops.motionnet.import_mjcf(filepath=str(path)) == {"FINISHED"}
    obj = bpy.context.scene.motionnet.character
    character = import_mjcf(path).character
    assert sorted(b.name for b in obj.data.bones) == sorted(b.name for b in character.bodies)
    proxies = [o for o in set(bpy.data.objects) - before if o.parent == obj]
    assert len(proxies) == sum(len(b.geoms) for b in character.bodies)
    # imported with its joint gains list: what a run of it simulates
    assert [item.name for item in obj.motionnet_joint_gains] == \
        [body.name for body in character.bodies if body.joint is not None]
    assert joint_gains.in_sync(obj) and armature.character_of(obj) == character


def test_character_of_refuses_what_is_no_character(empty_file):
    obj = add_humanoid(bpy.context, new_scene=False)
    obj.motionnet.character_json = "{"
    assert len(obj.motionnet_joint_gains) == 0  # no joints to list
    with pytest.raises(CharacterError, match="cannot be read"):
        armature.character_of(obj)
    with pytest.raises(CharacterError, match="not a MotionNet character"):
        armature.character_of(None)


def test_a_bad_mjcf_file_is_reported_and_creates_nothing(empty_file, tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body name='x'><freejoint/><geom size='0.1'/>"
                   "<body name='y'><joint type='slide'/><geom size='0.1'/></body>"
                   "</body></worldbody></mujoco>")
    before = len(bpy.data.objects)
    with pytest.raises(RuntimeError, match="slide"):
        bpy.ops.motionnet.import_mjcf(filepath=str(bad))
    assert len(bpy.data.objects) == before
