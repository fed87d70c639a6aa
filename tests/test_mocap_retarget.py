"""Motion capture without Blender (physics/mocap.py): the retarget map's JSON and checks, the
clip's forward kinematics, the retarget of a synthetic take onto the default humanoid, and the
controller edit; the BVH import through Blender's importer is tests/blender/test_mocap.py's."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from motionnet.node_tree.json_format import load
from motionnet.physics import mocap
from motionnet.physics.character import Character
from motionnet.physics.errors import PhysicsError
from motionnet.physics.humanoid import default_humanoid
from motionnet.physics.rotation import axis_angle_matrix, quat_from_axis_angle

ROOT = Path(__file__).resolve().parent.parent
STANDING = ROOT / "controllers" / "standing.json"
ARMS = mocap.DRIVE_GROUPS["ARMS"]


def _still_clip(joints: tuple[str, ...], frames: int = 10) -> mocap.MocapClip:
    """A take of the named joints that never moves (identity matrices): for the checks that
    run before any geometry is read."""
    rest = np.tile(np.eye(4), (len(joints), 1, 1))
    return mocap.MocapClip("still", joints, (-1,) * len(joints), 120.0, rest,
                           np.tile(rest, (frames, 1, 1, 1)))


def _humanoid_clip(character: Character, local: dict[str, np.ndarray],
                   frames: int = 3) -> mocap.MocapClip:
    """A take whose joints are the character's bodies, at the character's own rest, each body
    turned by `local[body]` (3x3, relative to its parent) on every frame: the retarget of it
    through the identity map must give those rotations back as joint coordinates."""
    names = tuple(body.name for body in character.bodies)
    parents = tuple(-1 if body.parent is None else names.index(body.parent)
                    for body in character.bodies)
    rest = np.tile(np.eye(4), (len(names), 1, 1))
    pose = np.tile(np.eye(4), (len(names), 1, 1))
    for k, body in enumerate(character.bodies):  # parents first, rest rotations identity
        offset = np.asarray(body.pos, dtype=np.float64)
        turn = local.get(body.name, np.eye(3))
        if parents[k] < 0:
            rest[k, :3, 3] = offset
            pose[k, :3, :3] = turn
        else:
            rest[k, :3, 3] = rest[parents[k], :3, 3] + offset
            pose[k, :3, :3] = pose[parents[k], :3, :3] @ turn
        pose[k, :3, 3] = rest[k, :3, 3]
    return mocap.MocapClip("synthetic", names, parents, 60.0, rest,
                           np.tile(pose, (frames, 1, 1, 1)))


def test_the_pure_errors_are_physics_errors_with_their_names():
    error = mocap.RetargetMapError("retarget map: x", ["LeftArmm"], ["left_elbow"])
    assert isinstance(error, mocap.MocapError) and isinstance(error, PhysicsError)
    assert error.joints == ("LeftArmm",) and error.bodies == ("left_elbow",)
    assert mocap.MocapError("m", nodes=("a",)).nodes == ("a",)


def test_the_map_json_round_trips_and_names_what_is_wrong():
    assert mocap.map_from_json(mocap.map_to_json(mocap.CMU_MAP)) == mocap.CMU_MAP
    assert list(mocap.map_from_json(mocap.map_to_json(mocap.CMU_MAP))) == list(mocap.CMU_MAP)
    with pytest.raises(mocap.MocapError, match="JSON object"):
        mocap.map_from_json('["Hips", "pelvis"]')
    with pytest.raises(mocap.MocapError, match="^the map: not JSON"):
        mocap.map_from_json("{broken", "the map")
    with pytest.raises(mocap.MocapError, match="non-empty names"):
        mocap.map_from_json('{"Hips": ""}')
    with pytest.raises(mocap.MocapError, match="left_hand.*both"):
        mocap.check_map_shape({"LeftHand": "left_hand", "LeftWrist": "left_hand"})


def test_check_map_lists_every_unknown_joint_and_body():
    character = default_humanoid()
    clip = _still_clip(tuple(mocap.CMU_MAP))
    mocap.check_map(mocap.CMU_MAP, clip, character)  # raises if a name is missing
    user_map = dict(mocap.CMU_MAP)
    user_map["LeftArmm"] = user_map.pop("LeftShoulder")
    user_map["LeftElbow"] = "left_elbow"
    with pytest.raises(mocap.RetargetMapError) as raised:
        mocap.check_map(user_map, clip, character)
    assert raised.value.joints == ("LeftArmm",) and raised.value.bodies == ("left_elbow",)
    assert "LeftArmm" in str(raised.value) and "left_elbow" in str(raised.value)


def test_a_body_to_drive_needs_its_parent_in_the_map():
    clip = _still_clip(tuple(mocap.CMU_MAP))
    partial = {k: v for k, v in mocap.CMU_MAP.items() if v != "left_upper_arm"}
    with pytest.raises(mocap.MocapError, match="'left_forearm'.*parent 'left_upper_arm'"):
        mocap.retarget(clip, default_humanoid(), partial, ["left_forearm"])
    with pytest.raises(mocap.MocapError, match="no BVH joint for it"):
        mocap.retarget(clip, default_humanoid(), partial, ["left_upper_arm"])
    with pytest.raises(mocap.MocapError, match="outside"):
        mocap.retarget(clip, default_humanoid(), mocap.CMU_MAP, ARMS, (0, 5000))
    with pytest.raises(mocap.MocapError, match="'pelvis' is the root"):
        mocap.retarget(clip, default_humanoid(), mocap.CMU_MAP, ["pelvis"])


def test_clip_from_keys_chains_each_bone_on_its_parent():
    """Two bones, the child 1 m along the parent's z: turning the parent a quarter about x
    carries the child's head to -y and its rotation with it."""
    rest_local = np.tile(np.eye(4), (2, 1, 1))
    rest_local[1, 2, 3] = 1.0
    quarter = quat_from_axis_angle((1.0, 0.0, 0.0), math.pi / 2)
    quats = np.array([[quarter, (1.0, 0.0, 0.0, 0.0)]])
    locations = np.zeros((1, 2, 3))
    locations[0, 0] = (0.0, 0.0, 2.0)
    world = np.eye(4)
    world[0, 3] = 5.0
    clip = mocap.clip_from_keys("chain", ("root", "child"), (-1, 0), 30.0, world, rest_local,
                                locations, quats)
    assert clip.frame_count == 1 and clip.rate == 30.0
    assert np.allclose(clip.rest[1, :3, 3], (5.0, 0.0, 1.0))
    assert np.allclose(clip.positions("root")[0], (5.0, 0.0, 2.0))
    assert np.allclose(clip.positions("child")[0], (5.0, -1.0, 2.0))
    assert np.allclose(clip.poses[0, 1, :3, :3], axis_angle_matrix((1.0, 0.0, 0.0), math.pi / 2))
    with pytest.raises(mocap.MocapError, match="'chain' has no joint 'Hips'"):
        clip.index("Hips")


def test_retarget_gives_back_the_joint_rotations_of_a_take_at_our_rest():
    character = default_humanoid()
    rotvec = np.array([0.3, -0.5, 0.2])
    local = {
        "left_upper_arm": axis_angle_matrix(rotvec, float(np.linalg.norm(rotvec))),
        "left_forearm": axis_angle_matrix((0.0, -1.0, 0.0), 1.1),
        "left_hand": axis_angle_matrix((0.0, 1.0, 0.0), 0.4)
        @ axis_angle_matrix((1.0, 0.0, 0.0), -0.3),
        "right_forearm": axis_angle_matrix((0.0, -1.0, 0.0), 3.0),  # past its 2.6 limit
    }
    clip = _humanoid_clip(character, local)
    identity = {body.name: body.name for body in character.bodies}
    bodies = ["left_upper_arm", "left_forearm", "left_hand", "right_forearm"]
    result = mocap.retarget(clip, character, identity, bodies)
    assert np.allclose(result.alignment, np.eye(3), atol=1e-9)
    assert all(np.allclose(m, np.eye(3), atol=1e-9) for m in result.corrections.values())
    tracks = result.tracks
    assert tracks["left_upper_arm"].joint_type == "ball"
    assert np.allclose(tracks["left_upper_arm"].samples, rotvec, atol=1e-9)
    assert np.allclose(tracks["left_forearm"].samples, 1.1, atol=1e-9)
    assert np.allclose(tracks["left_hand"].samples, (0.4, -0.3, 0.0), atol=1e-9)
    assert np.allclose(tracks["right_forearm"].samples, 2.6)
    assert tracks["right_forearm"].clamped == 3
    assert result.notes == ["right_forearm: 3 of 3 samples clamped to its limits"]


def test_resample_keeps_the_span_and_interpolates_linearly():
    track = mocap.JointTrack("left_forearm", "hinge", 120.0, np.arange(121) / 120.0)
    at_60 = mocap.resample(track, 60.0)
    assert at_60.rate == 60.0 and len(at_60.samples) == 61
    assert np.allclose(at_60.samples, np.arange(61) / 60.0)
    ball = mocap.JointTrack("torso", "ball", 10.0, np.stack([np.arange(11.0)] * 3, axis=1))
    assert mocap.resample(ball, 20.0).samples.shape == (21, 3)


def test_driven_bodies_and_servo_lag():
    assert mocap.driven_bodies(["ARMS", "HANDS"]) == list(ARMS) + ["left_hand", "right_hand"]
    assert mocap.driven_bodies(["ARMS"], "torso, head torso") == ["torso", "head"]
    joint = default_humanoid().body("left_forearm").joint
    assert joint is not None
    assert mocap.servo_lag(joint, 8.0) == pytest.approx(
        2 * math.sqrt(joint.kp * 8) / (joint.kp * 8))
    assert mocap.servo_lag(None) == 0.0 and mocap.servo_lag(joint, 0.0) == 0.0
    assert mocap.rate_of(0.0083333) == 120.0 and mocap.rate_of(1 / 7.5) == 7.5


def test_with_mocap_takes_the_joints_over_and_leaves_the_graph():
    graph = load(STANDING)
    before = graph.copy()
    tracks = [mocap.JointTrack(body, "hinge" if "forearm" in body else "ball", 120.0,
                               np.zeros(4) if "forearm" in body else np.zeros((4, 3)), "J")
              for body in ARMS]
    edit = mocap.with_mocap(graph, tracks, start=1.0, stiffness=8.0,
                            leads={"left_forearm": 0.25})
    assert graph == before
    assert "arms" in {n.id for n in graph.nodes} and "arms" in edit.removed_nodes
    assert "arms" not in {n.id for n in edit.graph.nodes}
    assert edit.trajectories == {b: f"mocap {b}" for b in ARMS}
    assert edit.outputs == {b: f"mocap {b} out" for b in ARMS}
    assert sorted(edit.added) == sorted([f"mocap {b}" for b in ARMS]
                                        + [f"mocap {b} out" for b in ARMS]
                                        + ["mocap stiffness", "mocap stiffness out"])
    assert edit.graph.node("mocap left_forearm").properties["start"] == pytest.approx(0.75)
    assert edit.graph.node("mocap stiffness").label == mocap.STIFFNESS_LABEL
    assert edit.replaced
    # a second edit replaces the first's nodes rather than adding to them
    again = mocap.with_mocap(edit.graph, tracks, stiffness=8.0)
    assert sorted(again.added) == sorted(edit.added)
    with pytest.raises(mocap.MocapError, match="no joints to drive"):
        mocap.with_mocap(graph, [])
    with pytest.raises(mocap.MocapError, match="stiffness must be a non-negative number"):
        mocap.with_mocap(graph, tracks, stiffness=math.nan)
