"""Motion capture (thesis 3.5): the CMU walk through Blender's BVH importer, the retarget onto
the default humanoid, SampledTrajectory nodes in the controller, and a simulated take whose
arms follow the mocap while the standing controller keeps the character up. What needs no
Blender (physics/mocap.py on synthetic takes) is tested in tests/test_mocap_retarget.py."""

from __future__ import annotations

import math
from pathlib import Path

import bpy
import numpy as np
import pytest
from mathutils import Matrix, Vector
from motionnet.motionnet_addon.character.operators import add_humanoid
from motionnet.motionnet_addon.errors import MotionNetError
from motionnet.motionnet_addon.mocap import operators as ops_mocap
from motionnet.motionnet_addon.mocap import retarget as mocap
from motionnet.motionnet_addon.nodes.convert import graph_to_tree, tree_to_graph
from motionnet.motionnet_addon.simulation.runner import SimulationRunner
from motionnet.node_tree.json_format import load
from motionnet.physics import mocap as pure
from motionnet.physics.humanoid import default_humanoid
from motionnet.physics.rotation import quat_from_axis_angle

ROOT = Path(__file__).resolve().parents[2]
BVH = ROOT.parent / "shared" / "realdata" / "bvh" / "cmu_131_01_walk.bvh"
STANDING = ROOT / "controllers" / "standing.json"
ARMS = pure.DRIVE_GROUPS["ARMS"]
WALK = (241, 600)  # BVH frames 241-600: 3 s of the walk, the arms swinging and bending
TOLERANCE = 0.15  # rad, RMS of joint angle minus mocap angle over 0.5-3 s of the take


@pytest.fixture(scope="module")
def bvh() -> Path:
    if not BVH.is_file():
        pytest.skip(f"the CMU walk BVH is not at {BVH}")
    return BVH


@pytest.fixture(scope="module")
def clip(bvh) -> pure.MocapClip:
    """The walk, imported once for the tests that only read it."""
    return mocap.import_bvh(bpy.context, bvh)[0]


@pytest.fixture
def scene(empty_file, bvh):
    """The humanoid under the shipped standing controller."""
    add_humanoid(bpy.context, new_scene=False)
    empty_file.motionnet.tree = graph_to_tree(load(STANDING))
    return empty_file


def _first_hips_height(path: Path) -> float:
    """The root's Y position (up in BVH) of the first frame, read from the file itself."""
    lines = path.read_text().splitlines()
    first = lines[[line.strip() for line in lines].index("MOTION") + 3]
    return float(first.split()[1])


def test_cmu_walk_imports_at_120_fps_in_metres_and_leaves_nothing_behind(empty_file, bvh):
    cube = bpy.data.objects.new("user object", None)
    empty_file.collection.objects.link(cube)
    cube.select_set(True)
    bpy.context.view_layer.objects.active = cube
    objects, actions, armatures = (len(bpy.data.objects), len(bpy.data.actions),
                                   len(bpy.data.armatures))
    clip, armature = mocap.import_bvh(bpy.context, bvh)
    assert armature is None
    assert clip.frame_count == 994 and clip.rate == 120.0
    assert clip.duration == pytest.approx(993 / 120.0)
    hips = clip.positions("Hips")
    assert hips[0, 2] == pytest.approx(_first_hips_height(bvh) * pure.CMU_SCALE, abs=1e-5)
    assert 0.85 < hips[0, 2] < 1.05  # metres: the file's units are CMU's inches / 0.45
    head = clip.positions("Head")[:, 2]
    assert 1.25 < head.mean() < 1.6
    walked = np.linalg.norm(hips[-1, :2] - hips[0, :2])
    assert walked > 1.5  # start, walk, stop
    # Blender's importer left nothing, and the user's selection is as it was
    assert (len(bpy.data.objects), len(bpy.data.actions), len(bpy.data.armatures)) == \
        (objects, actions, armatures)
    assert bpy.context.view_layer.objects.active == cube and cube.select_get()
    assert empty_file.render.fps == 60 and empty_file.frame_current == 1


def test_clip_matrices_are_blenders_evaluated_pose(empty_file, bvh):
    """The clip's forward kinematics from the keys equals Blender's own pose evaluation."""
    clip, armature = mocap.import_bvh(bpy.context, bvh, keep_armature=True)
    assert armature is not None and armature.type == "ARMATURE"
    for frame in (1, 300, 994):
        empty_file.frame_set(frame)
        bpy.context.view_layer.update()
        for joint in ("Hips", "LeftShoulder", "RightElbow", "Head", "LeftAnkle"):
            pose = np.array(armature.matrix_world @ armature.pose.bones[joint].matrix)
            assert np.allclose(clip.poses[frame - 1, clip.index(joint)], pose, atol=1e-5)


def test_default_map_finds_every_joint_and_body(clip):
    character = default_humanoid()
    pure.check_map(pure.CMU_MAP, clip, character)  # raises if a name is missing
    assert set(pure.CMU_MAP.values()) == {body.name for body in character.bodies}
    assert set(pure.CMU_MAP) <= set(clip.joints)
    result = pure.retarget(clip, character, pure.CMU_MAP,
                            [b.name for b in character.bodies[1:]])
    assert set(result.tracks) == {b.name for b in character.bodies[1:]}
    # the BVH faces -y (its toes point there), ours +x: a quarter turn about z
    yaw = math.degrees(math.atan2(result.alignment[1, 0], result.alignment[0, 0]))
    assert yaw == pytest.approx(90.0, abs=3.0)
    # CMU's rest pose hangs the arms like ours; its legs splay 20 degrees, ours are straight
    assert _angle(result.corrections["left_upper_arm"]) < 0.01
    assert _angle(result.corrections["left_thigh"]) == pytest.approx(math.radians(20), abs=0.02)


def test_unknown_names_in_a_user_map_raise_and_leave_the_tree_unchanged(scene, bvh):
    obj = scene.motionnet.character
    user_map = dict(pure.CMU_MAP)
    user_map["LeftArmm"] = user_map.pop("LeftShoulder")
    user_map["LeftElbow"] = "left_elbow"
    mocap.set_retarget_map(obj, user_map)
    tree = scene.motionnet.tree
    before = tree_to_graph(tree)
    layout = {node.name: tuple(node.location) for node in tree.nodes}
    counts = (len(bpy.data.node_groups), len(bpy.data.objects), len(bpy.data.actions))
    with pytest.raises(mocap.RetargetMapError) as raised:
        mocap.import_mocap(bpy.context, bvh, bodies=ARMS, into="TREE")
    assert raised.value.joints == ("LeftArmm",) and raised.value.bodies == ("left_elbow",)
    assert "LeftArmm" in str(raised.value) and "left_elbow" in str(raised.value)
    # physics.mocap's error, raised as the add-on's: a MotionNetError the operator reports
    assert isinstance(raised.value, MotionNetError)
    assert isinstance(raised.value, pure.RetargetMapError)
    with pytest.raises(RuntimeError, match="LeftArmm.*left_elbow"):  # the operator reports it
        bpy.ops.motionnet.import_mocap(filepath=str(bvh), into="COPY")
    assert scene.motionnet.tree == tree
    assert tree_to_graph(tree) == before
    assert {node.name: tuple(node.location) for node in tree.nodes} == layout
    assert (len(bpy.data.node_groups), len(bpy.data.objects), len(bpy.data.actions)) == counts


def _angle(rotation) -> float:
    return math.acos(min(1.0, max(-1.0, (np.trace(rotation) - 1.0) / 2.0)))


def _world(armature, alignment: Matrix, joint: str, child: str, rest_direction) -> Matrix:
    """A body's retargeted world rotation (its rest is the world's): the BVH bone's rotation
    from its rest, as Blender evaluates the pose, turned to our facing, applied after the
    rotation that lays our rest bone direction onto the BVH's (toward the child joint)."""
    bones = armature.data.bones
    pose = (armature.matrix_world @ armature.pose.bones[joint].matrix).to_3x3()
    rest = (armature.matrix_world @ bones[joint].matrix_local).to_3x3()
    source = alignment @ (bones[child].head_local - bones[joint].head_local)
    correction = Vector(rest_direction).rotation_difference(source).to_matrix()
    return alignment @ pose @ rest.inverted() @ alignment.inverted() @ correction


def test_trajectory_samples_are_the_retargeted_joint_angles(scene, bvh):
    """The node's samples against the angles computed here with mathutils from Blender's own
    evaluated pose of the BVH armature (an independent path to the same numbers)."""
    assert bpy.ops.motionnet.import_mocap(filepath=str(bvh), into="TREE",
                                          frame_first=WALK[0], frame_last=WALK[1]) == \
        {"FINISHED"}
    tree = scene.motionnet.tree
    graph = tree_to_graph(tree)
    clip, armature = mocap.import_bvh(bpy.context, bvh, keep_armature=True)
    alignment = Matrix(pure.retarget(clip, default_humanoid(), pure.CMU_MAP, ARMS)
                       .alignment.tolist())
    character = default_humanoid()
    for side in ("left", "right"):
        shoulder = graph.node(f"mocap {side}_upper_arm").properties
        elbow = graph.node(f"mocap {side}_forearm").properties
        assert shoulder["rate"] == elbow["rate"] == 120.0
        assert len(shoulder["samples"]) == len(elbow["samples"]) == WALK[1] - WALK[0] + 1
        # played earlier by the servo's lag kd / kp at 8x stiffness
        joint = character.body(f"{side}_forearm").joint
        assert elbow["start"] == pytest.approx(-2 * math.sqrt(joint.kp * 8) / (joint.kp * 8))
        bvh_side = side.capitalize()
        for sample in (0, 97, 200, 359):
            scene.frame_set(WALK[0] + sample)  # the importer keys BVH frame n on frame n
            bpy.context.view_layer.update()
            torso = _world(armature, alignment, "Chest2", "Head", (0, 0, 1))
            upper = _world(armature, alignment, f"{bvh_side}Shoulder", f"{bvh_side}Elbow",
                           (0, 0, -1))
            fore = _world(armature, alignment, f"{bvh_side}Elbow", f"{bvh_side}Wrist",
                          (0, 0, -1))
            axis, angle = (torso.inverted() @ upper).to_quaternion().to_axis_angle()
            assert np.allclose(shoulder["samples"][sample], np.array(axis) * angle, atol=1e-4)
            _, twist = (upper.inverted() @ fore).to_quaternion().to_swing_twist("Y")
            assert elbow["samples"][sample] == pytest.approx(-twist, abs=1e-4)  # axis is -y
    stiffness = graph.node("mocap stiffness")
    assert stiffness.properties["value"] == 8.0


def _joint_errors(runner, tracks, seconds: float) -> dict[str, float]:
    """RMS over 0.5 s..end of (joint angle - mocap angle at the same time) per joint; for a
    ball joint the angle between the two orientations."""
    errors: dict[str, list[float]] = {body: [] for body in tracks}
    for _ in range(int(round(seconds * 60))):
        report = runner.tick()
        assert report.ok, report.error
        if runner.time < 0.5:
            continue
        for body, track in tracks.items():
            qpos = runner.sim.data.qpos[runner.sim.index.joint(body).qpos]
            index = min(int(round(runner.time * track.rate)), len(track.samples) - 1)
            wanted = np.asarray(track.samples[index], dtype=float)
            if track.joint_type == "ball":
                target = quat_from_axis_angle(wanted, float(np.linalg.norm(wanted)))
                error = 2.0 * math.acos(min(1.0, abs(float(qpos @ target))))
            else:
                error = float(qpos[0] - wanted)
            errors[body].append(error)
    return {body: float(np.sqrt(np.mean(np.square(e)))) for body, e in errors.items()}


def test_a_take_follows_the_mocap_arms_and_keeps_standing(scene, bvh):
    original = scene.motionnet.tree
    result = mocap.import_mocap(bpy.context, bvh, bodies=ARMS, frames=WALK)
    assert scene.motionnet.tree == result.tree != original  # a copy; the original kept
    assert "arms" in original.nodes and "arms" not in result.tree.nodes
    tracks = result.tracks
    mocap_run = SimulationRunner.from_scene(scene, write_pose=False)
    followed = _joint_errors(mocap_run, tracks, 3.0)
    assert mocap_run.falls == 0 and not mocap_run.fallen
    assert all(error < TOLERANCE for error in followed.values()), followed

    scene.motionnet.tree = original
    plain_run = SimulationRunner.from_scene(scene, write_pose=False)
    without = _joint_errors(plain_run, tracks, 3.0)
    assert plain_run.falls == 0
    # without the mocap nodes the arms do the controller's slow raise, far from the mocap
    assert all(without[body] > 3.0 * followed[body] and without[body] > 0.3
               for body in tracks), (without, followed)


def test_a_second_import_replaces_the_first_in_the_tree(scene, bvh, clip):
    tree = scene.motionnet.tree
    for _ in range(2):
        assert bpy.ops.motionnet.import_mocap(filepath=str(bvh), into="TREE",
                                              frame_first=1, frame_last=120,
                                              sample_rate="TICK") == {"FINISHED"}
    names = sorted(node.name for node in tree.nodes if node.name.startswith("mocap"))
    assert names == sorted(
        [f"mocap {b}" for b in ARMS] + [f"mocap {b} out" for b in ARMS]
        + ["mocap stiffness", "mocap stiffness out", "mocap frame"])
    assert all(tree.nodes[f"mocap {b}"].parent == tree.nodes["mocap frame"] for b in ARMS)
    outputs = [n for n in tree.nodes if getattr(n, "kind_name", "") == "ControlOutput"
               and not n.name.startswith("mocap")]
    assert all(tree.nodes[f"mocap {b} out"].location.x ==
               pytest.approx(max(n.location.x for n in outputs)) for b in ARMS)
    assert tree.nodes["mocap left_upper_arm"].motionnet_error == ""
    samples = tree_to_graph(tree).node("mocap left_forearm").properties
    assert samples["rate"] == 60.0 and len(samples["samples"]) == 60  # 119/120 s at 60 Hz
    # resampled at the tick rate: every other BVH frame
    full = pure.retarget(clip, default_humanoid(), pure.CMU_MAP, ARMS, (0, 119))
    assert np.allclose(samples["samples"], full.tracks["left_forearm"].samples[0::2][:60],
                       atol=1e-12)
    assert "took over" in scene.motionnet_mocap.status


def test_a_copy_import_keeps_the_originals_frames_and_places(scene, bvh):
    """Nodes inside the animator's frame come back inside it, where they were (a parented
    node's `location` is relative to its frame, so the copy must place them absolutely)."""
    tree = scene.motionnet.tree
    frame = tree.nodes.new("NodeFrame")
    frame.name, frame.label = "legs", "Legs"
    members = [n for n in tree.nodes if getattr(n, "kind_name", "") == "Feedback"][:2]
    assert len(members) == 2
    for node in members:
        node.parent = frame
    frame.location_absolute = (frame.location_absolute[0] - 40.0, frame.location_absolute[1])
    before = {n.name: tuple(n.location_absolute) for n in tree.nodes}
    assert bpy.ops.motionnet.import_mocap(filepath=str(bvh), into="COPY", frame_first=1,
                                          frame_last=120, sample_rate="TICK") == {"FINISHED"}
    copy = scene.motionnet.tree
    assert copy != tree and {n.name: tuple(n.location_absolute) for n in tree.nodes} == before
    assert copy.nodes["legs"].label == "Legs"
    assert {n.name for n in copy.nodes if n.parent == copy.nodes["legs"]} == \
        {n.name for n in members}
    kept = [name for name in before if name in copy.nodes]  # some outputs are taken over
    assert len(kept) >= len(before) - 4
    for name in kept:
        assert tuple(copy.nodes[name].location_absolute) == pytest.approx(before[name],
                                                                          abs=1e-3), name


def test_retarget_map_json_and_list_follow_each_other(scene):
    obj = scene.motionnet.character
    owner = obj.motionnet_retarget
    assert owner.json == "" and mocap.retarget_map(obj) == pure.CMU_MAP  # the default
    assert bpy.ops.motionnet.retarget_map_preset(preset="CMU_MOTIONBUILDER") == {"FINISHED"}
    assert mocap.retarget_map(obj) == pure.CMU_MOTIONBUILDER_MAP
    assert [(i.joint, i.body) for i in owner.items] == list(pure.CMU_MOTIONBUILDER_MAP.items())
    owner.items[3].joint = "LeftUpperArm"  # an edit in the list rewrites the JSON
    assert pure.map_from_json(owner.json)["LeftUpperArm"] == "left_upper_arm"
    assert "LeftArm" not in mocap.retarget_map(obj)
    owner.active_index = 0
    assert bpy.ops.motionnet.retarget_map_remove() == {"FINISHED"}
    assert "Hips" not in mocap.retarget_map(obj) and len(owner.items) == 14
    with pytest.raises(mocap.MocapError, match="left_hand.*both"):
        mocap.set_retarget_map(obj, {"LeftHand": "left_hand", "LeftWrist": "left_hand"})
    owner.json = "{broken"  # a broken map is reported where it is used, by name
    with pytest.raises(mocap.MocapError, match=f"retarget map of '{obj.name}': not JSON") as \
            raised:
        mocap.retarget_map(obj)
    assert isinstance(raised.value, MotionNetError) and isinstance(raised.value, pure.MocapError)


def test_import_menu_panel_and_operator_are_registered(addon):
    draw_functions = bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize()
    assert ops_mocap._import_menu in draw_functions
    panel = bpy.types.MOTIONNET_PT_mocap
    assert panel.bl_category == "MotionNet" and panel.bl_label == "Motion Capture"
    assert hasattr(bpy.types, "MOTIONNET_UL_retarget")
    assert bpy.ops.motionnet.import_mocap.get_rna_type().properties["into"].default == "COPY"

