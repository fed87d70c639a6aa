"""The Robot panel end to end: the joint map on the character, postures streamed to the robot
emulator over a pty, sensor logs back in the panel, the CSV and its plot, the emergency stop, and
footstep planning over scene objects. The session without Blender (the postures an emergency
stop leaves unexecuted, among others): tests/robot/test_session.py."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from types import MethodType, SimpleNamespace

import bpy
import numpy as np
import pytest
from mathutils import Matrix
from motionnet.motionnet_addon.character.armature import PoseWriter, character_of
from motionnet.motionnet_addon.character.operators import add_humanoid
from motionnet.motionnet_addon.robot import operators as ops_robot
from motionnet.motionnet_addon.robot.panels import joint_map_of
from motionnet.motionnet_addon.robot.session import PoseReader, PoseStreamer
from motionnet.physics.frames import rest_frames
from motionnet.physics.rotation import quat_to_matrix, rotation_about
from motionnet.robot.joint_map import AXES
from motionnet.robot.messages import FLAG_ESTOP
from motionnet.robot.session import joint_map_from_character

FRAMES = 30
# (joint, amplitude in ticks): a hinge of each sense, a universal joint, a ball joint
MOVING = {"left_shin_y": 60, "right_forearm_y": 50, "left_foot_y": 40, "left_foot_x": -30,
          "left_thigh_z": 25, "left_thigh_x": -35, "left_thigh_y": 45}


@pytest.fixture
def humanoid(empty_file, tmp_path):
    """The humanoid with its default joint map; the robot log goes to tmp_path."""
    obj = add_humanoid(bpy.context, new_scene=False)
    assert bpy.ops.motionnet.robot_default_joint_map() == {"FINISHED"}
    empty_file.motionnet_robot.log_path = str(tmp_path / "robot_log.csv")
    empty_file.motionnet_robot.port = "EMULATOR"
    yield obj
    ops_robot.close_session()


def _connect():
    assert bpy.ops.motionnet.robot_connect() == {"FINISHED"}
    session = ops_robot.ACTIVE["session"]
    assert session is not None and session.emulator is not None
    return session


def _received(session) -> list[tuple[int, ...]]:
    emulator = session.emulator
    with emulator.lock:
        return [posture.ticks for posture in emulator.module.received]


def _offsets(obj) -> dict[str, np.ndarray]:
    """Body frame -> bone frame at rest, from the description and the bones' rest matrices."""
    frames = rest_frames(character_of(obj))
    return {name: frames[name][1].T @ np.array(obj.data.bones[name].matrix_local)[:3, :3]
            for name in frames}


def _pose_ticks(obj, joint_map, offsets, ticks: dict[str, int]) -> None:
    """Pose the bones so that each joint reads `ticks` offsets from its zero (others at 0)."""
    by_bone: dict[str, list] = {}
    for joint in joint_map.joints:
        angle = ticks.get(joint.name, 0) / (joint.direction * joint.ticks_per_radian)
        by_bone.setdefault(joint.bone, []).append((AXES.index(joint.axis), angle))
    for bone, entries in by_bone.items():
        rotation = np.eye(3)
        for axis, angle in entries:  # map order: the first entry nearest the parent
            rotation = rotation @ rotation_about(axis, angle)
        offset = offsets[bone]
        basis = offset.T @ rotation @ offset
        pose_bone = obj.pose.bones[bone]
        pose_bone.rotation_mode = "QUATERNION"
        pose_bone.rotation_quaternion = Matrix(basis.tolist()).to_quaternion()


def _keyframe_wave(obj, joint_map, scene) -> list[dict[str, int]]:
    """Key every frame of the range with a wave of whole-tick offsets; returns them per frame."""
    offsets = _offsets(obj)
    scene.frame_start, scene.frame_end = 1, FRAMES
    wave = []
    for index in range(FRAMES):
        ticks = {name: round(amplitude * math.sin(2 * math.pi * index / FRAMES))
                 for name, amplitude in MOVING.items()}
        _pose_ticks(obj, joint_map, offsets, ticks)
        for bone in {joint_map[name].bone for name in MOVING}:
            obj.pose.bones[bone].keyframe_insert("rotation_quaternion", frame=1 + index)
        wave.append(ticks)
    return wave


def _expected(joint_map, ticks: dict[str, int]) -> tuple[int, ...]:
    """The joint map's goals for those offsets: clamped to each motor's limits (the knee and
    elbow hinges cannot bend backwards, so half their wave is clamped)."""
    raw = np.array([j.zero_offset + ticks.get(j.name, 0) for j in joint_map.joints])
    return tuple(int(v) for v in joint_map.clamp(raw).ticks)


def test_default_joint_map_from_the_humanoid(humanoid):
    joints = humanoid.motionnet_robot.joints
    assert len(joints) == 30  # 6 ball joints x 3 + 4 hinges + 4 universal joints x 2
    assert [j.motor_id for j in joints] == list(range(1, 31))
    joint_map = joint_map_of(humanoid)
    knee, elbow = joint_map["left_shin_y"], joint_map["left_forearm_y"]
    tpr = 4096 / (2 * math.pi)
    assert (knee.bone, knee.axis, knee.direction) == ("left_shin", "y", 1)
    assert (knee.min_ticks, knee.max_ticks) == (round(2048 - 0.05 * tpr), round(2048 + 2.6 * tpr))
    assert (elbow.axis, elbow.direction) == ("y", -1)  # the forearm hinges about -y
    assert [j.name for j in joint_map.joints if j.bone == "left_foot"] == ["left_foot_y",
                                                                           "left_foot_x"]
    thigh = [j for j in joint_map.joints if j.bone == "left_thigh"]
    assert [j.axis for j in thigh] == ["z", "x", "y"]
    assert {(j.min_ticks, j.max_ticks) for j in thigh} == {(round(2048 - 2 * tpr),
                                                            round(2048 + 2 * tpr))}
    assert joints[0].ticks_per_radian == pytest.approx(tpr, rel=1e-6)
    # the pure package's map exactly, through the object's properties
    assert joint_map.to_dict() == joint_map_from_character(character_of(humanoid))[0].to_dict()


def test_joint_map_survives_json_and_the_blend(humanoid, tmp_path):
    original = joint_map_of(humanoid).to_dict()
    (knee,) = [j for j in original["joints"] if j["name"] == "left_shin_y"]
    # not float32 numbers: kept only as doubles
    knee.update(ticks_per_radian=651.1, max_velocity=0.1, zero_offset=2000, min_ticks=900,
                direction=-1)
    given = tmp_path / "given.json"
    given.write_text(json.dumps(original))
    assert bpy.ops.motionnet.robot_import_joint_map(filepath=str(given)) == {"FINISHED"}
    assert joint_map_of(humanoid).to_dict() == original
    blend = tmp_path / "robot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    obj = bpy.context.scene.motionnet.character
    assert joint_map_of(obj).to_dict() == original
    assert obj.motionnet_robot.joints["left_shin_y"].direction == "NEGATIVE"
    # JSON in robot.joint_map's own format, and back
    path = tmp_path / "map.json"
    assert bpy.ops.motionnet.robot_export_joint_map(filepath=str(path)) == {"FINISHED"}
    assert json.loads(path.read_text()) == original
    obj.motionnet_robot.joints.clear()
    assert bpy.ops.motionnet.robot_import_joint_map(filepath=str(path)) == {"FINISHED"}
    assert joint_map_of(obj).to_dict() == original
    # a broken file names the joint and changes nothing
    broken = json.loads(path.read_text())
    broken["joints"][3]["axis"] = "w"
    path.write_text(json.dumps(broken))
    with pytest.raises(RuntimeError, match=r"left_thigh_z.*joints\[3\]\.axis"):
        bpy.ops.motionnet.robot_import_joint_map(filepath=str(path))
    assert joint_map_of(obj).to_dict() == original


@pytest.mark.parametrize(("change", "field"), [
    ({"min_ticks": -(2**40)}, "min_ticks"),  # a 64-bit tick: Blender's IntProperty is 32-bit
    ({"zero_offset": 10**400}, "zero_offset"),
    ({"ticks_per_radian": 10**400}, "ticks_per_radian"),
    ({"name": "n" * 80}, "name"),  # Blender would cut the name
    ({"bone": "\ud800"}, "bone"),  # a lone surrogate: no Blender string holds it
])
def test_a_bad_joint_map_file_changes_nothing_and_is_reported(humanoid, tmp_path, change,
                                                              field):
    """The whole file is checked first: a bad value on the 6th of 30 motors must not leave
    5 motors and a traceback."""
    original = joint_map_of(humanoid).to_dict()
    broken = json.loads(json.dumps(original))
    broken["joints"][5].update(change)
    path = tmp_path / "broken.json"
    path.write_text(json.dumps(broken))
    with pytest.raises(RuntimeError, match=rf"joints\[5\]\.{field}") as error:
        bpy.ops.motionnet.robot_import_joint_map(filepath=str(path))
    assert "Traceback" not in str(error.value) and len(str(error.value)) < 400
    assert joint_map_of(humanoid).to_dict() == original
    path.write_bytes(json.dumps(original).encode().replace(b"left_thigh", b"left\xfethigh"))
    with pytest.raises(RuntimeError, match=r"not UTF-8 text \(byte offset \d+\)"):
        bpy.ops.motionnet.robot_import_joint_map(filepath=str(path))
    with pytest.raises(RuntimeError, match=r"cannot be read \(Is a directory\)"):
        bpy.ops.motionnet.robot_import_joint_map(filepath=str(tmp_path))
    assert joint_map_of(humanoid).to_dict() == original


def test_live_pose_reads_the_simulated_joint_angles(humanoid):
    """The pose the simulation writes, read back through the joint map: hinge and universal
    goals are MuJoCo's joint angles in ticks; ball joints recompose to MuJoCo's rotation."""
    from motionnet.physics.simulation import Simulation

    character = character_of(humanoid)
    sim = Simulation(character)
    rng = np.random.default_rng(5)
    for body in character.bodies[1:]:
        slots = sim.index.joint(body.name)
        if body.joint.type == "ball":
            axis = rng.normal(size=3)
            half = 0.5 * rng.uniform(0.1, 0.6)
            sim.data.qpos[slots.qpos] = [math.cos(half), *(math.sin(half) * axis
                                                          / np.linalg.norm(axis))]
        else:
            for address, (low, high) in zip(slots.qpos, body.joint.limits, strict=True):
                sim.data.qpos[address] = rng.uniform(low, high)
    sim.forward()
    PoseWriter(humanoid, character, sim.index.body_ids).write(sim)
    joint_map = joint_map_of(humanoid)
    angles = PoseReader(humanoid, joint_map, character).angles()
    ticks = joint_map.to_ticks(angles).ticks
    tpr = 4096 / (2 * math.pi)
    for body in character.bodies[1:]:
        slots = sim.index.joint(body.name)
        indices = [i for i, j in enumerate(joint_map.joints) if j.bone == body.name]
        if body.joint.type == "ball":
            expected = quat_to_matrix(sim.data.qpos[slots.qpos])
            rotation = np.eye(3)
            for i in indices:
                rotation = rotation @ rotation_about(AXES.index(joint_map.joints[i].axis),
                                                     angles[i])
            assert np.abs(rotation - expected).max() < 2e-4, body.name
        else:
            simulated = 2048 + tpr * sim.data.qpos[slots.qpos]
            assert np.abs(ticks[indices] - simulated).max() <= 0.6, body.name


def test_keyframes_stream_to_the_emulator_with_logs_csv_and_sensors(humanoid, empty_file):
    joint_map = joint_map_of(humanoid)
    wave = _keyframe_wave(humanoid, joint_map, empty_file)
    session = _connect()
    empty_file.motionnet_robot.source = "KEYFRAMES"
    started = time.perf_counter()
    assert bpy.ops.motionnet.robot_stream() == {"FINISHED"}
    elapsed = time.perf_counter() - started
    assert FRAMES / 60 - 0.05 < elapsed < FRAMES / 60 + 2.0  # paced at the 60 fps frame rate
    # the robot received each frame's joint-map conversion of the bone angles, in order
    received = _received(session)
    assert received == [_expected(joint_map, ticks) for ticks in wave]
    assert received[FRAMES // 4][joint_map.names.index("left_shin_y")] == 2048 + 60
    with session.emulator.lock:
        assert session.emulator.module.executed == list(range(FRAMES))
    # sensors of the last data log in the panel
    settings = empty_file.motionnet_robot
    last = session.latest
    assert last.seq == FRAMES - 1 and settings.last_seq == FRAMES - 1
    assert sum(settings.foot_pressure) == pytest.approx(3.0 * 9.81, abs=0.5)  # emulator: 3 kg
    assert np.allclose(settings.foot_pressure, last.foot_pressure, atol=1e-5)
    assert settings.accelerometer[2] == pytest.approx(9.81, abs=0.1)
    assert np.allclose(settings.gyro, last.gyro, atol=1e-5)
    assert [j.encoder for j in humanoid.motionnet_robot.joints] == list(last.encoders)
    assert [j.goal for j in humanoid.motionnet_robot.joints] == list(received[-1])
    # the CSV: one row per data log, the goals sent and the encoders logged
    lines = Path(settings.log_file).read_text().splitlines()
    header, rows = lines[0].split(","), [line.split(",") for line in lines[1:]]
    assert len(rows) == FRAMES
    knee = header.index("goal.left_shin_y")
    assert [int(row[knee]) for row in rows] == [r[joint_map.names.index("left_shin_y")]
                                                for r in received]
    assert [int(row[0]) for row in rows] == list(range(FRAMES))
    assert "E-STOP" not in settings.status and f"{FRAMES} sent" in settings.status
    clamped = sum(int(2048 + t["left_shin_y"] < joint_map["left_shin_y"].min_ticks)
                  + int(2048 + t["right_forearm_y"] < 2048) for t in wave)
    assert session.clamped_goals == clamped > 0 and f"{clamped} goals clamped" in settings.status


def test_the_log_plots_as_an_image(humanoid, empty_file):
    import cv2

    joint_map = joint_map_of(humanoid)
    _keyframe_wave(humanoid, joint_map, empty_file)
    _connect()
    empty_file.motionnet_robot.source = "KEYFRAMES"
    empty_file.motionnet_robot.frames = 12
    assert bpy.ops.motionnet.robot_stream() == {"FINISHED"}
    assert bpy.ops.motionnet.robot_plot_log() == {"FINISHED"}
    image = bpy.data.images["MotionNet Robot Log"]
    png = cv2.imread(bpy.path.abspath(image.filepath))
    assert tuple(image.size) == (png.shape[1], png.shape[0]) == (1280, 400)
    coloured = (png.max(axis=2).astype(int) - png.min(axis=2)) > 60
    assert coloured[:, :640].sum() > 300 and coloured[:, 640:].sum() > 300  # both plots drawn


def test_take_source_plays_the_nla_and_the_live_source_the_current_pose(humanoid,
                                                                        empty_file):
    joint_map = joint_map_of(humanoid)
    wave = _keyframe_wave(humanoid, joint_map, empty_file)
    animation = humanoid.animation_data
    track = animation.nla_tracks.new()
    track.strips.new("Take 1", 1, animation.action)
    animation.action = None
    session = _connect()
    settings = empty_file.motionnet_robot
    settings.source = "KEYFRAMES"
    with pytest.raises(RuntimeError, match="no action"):
        bpy.ops.motionnet.robot_stream()
    settings.source, settings.frames = "TAKE", 10
    assert bpy.ops.motionnet.robot_stream() == {"FINISHED"}
    assert _received(session) == [_expected(joint_map, ticks) for ticks in wave[:10]]
    assert empty_file.frame_current == 1 and animation.use_nla  # put back as they were
    # live: the pose as it is, every frame (here nothing moves it)
    track.mute = True
    pose = {"right_shin_y": 123, "left_thigh_x": -77}
    _pose_ticks(humanoid, joint_map, _offsets(humanoid), pose)
    settings.source, settings.frames = "LIVE", 3
    assert bpy.ops.motionnet.robot_stream() == {"FINISHED"}
    assert _received(session)[10:] == [_expected(joint_map, pose)] * 3
    assert bpy.ops.motionnet.robot_send_pose() == {"FINISHED"}
    assert len(_received(session)) == 14 and session.latest.seq == 13


class _Event:
    def __init__(self, type_: str, value: str = "PRESS") -> None:
        self.type, self.value = type_, value


def test_estop_stops_the_stream_and_holds_the_robot(humanoid, empty_file):
    """The modal stream fed timer events by hand (background Blender sends none); E-STOP
    pressed in the middle: no further posture arrives, the robot refuses them until Resume."""
    joint_map = joint_map_of(humanoid)
    _keyframe_wave(humanoid, joint_map, empty_file)
    session = _connect()
    empty_file.motionnet_robot.source = "KEYFRAMES"
    operator = ops_robot.MOTIONNET_OT_robot_stream
    context = bpy.context
    reports = []
    fake = SimpleNamespace(report=lambda kind, text: reports.append((kind, text)))
    fake._streamer = operator._start(fake, context, bounded=False)
    fake._timer = context.window_manager.event_timer_add(1.0, window=context.window)
    fake._end = MethodType(operator._end, fake)
    for _ in range(10):
        assert operator.modal(fake, context, _Event("TIMER", "NOTHING")) == {"PASS_THROUGH"}
        time.sleep(1 / 60)
    assert bpy.ops.motionnet.robot_estop() == {"FINISHED"}
    assert operator.modal(fake, context, _Event("TIMER", "NOTHING")) == {"FINISHED"}
    assert ops_robot.ACTIVE["streamer"] is None and fake._streamer.stopped == "emergency stop"
    assert session.sent == 10 and session.status.flags & FLAG_ESTOP
    held = session.emulator.record().final_encoders
    time.sleep(0.15)
    record = session.emulator.record()
    assert len(_received(session)) == 10 and record.status.refused == 0
    assert record.final_encoders == held  # frozen where it was
    with pytest.raises(RuntimeError, match="emergency stop"):
        bpy.ops.motionnet.robot_stream()
    with pytest.raises(RuntimeError, match="emergency stop"):
        bpy.ops.motionnet.robot_send_pose()
    assert len(_received(session)) == 10
    assert bpy.ops.motionnet.robot_resume() == {"FINISHED"}
    assert bpy.ops.motionnet.robot_send_pose() == {"FINISHED"}
    assert len(_received(session)) == 11


def test_loading_a_file_ends_the_stream_and_keeps_the_connection(humanoid, empty_file):
    session = _connect()
    reader = PoseReader(humanoid, joint_map_of(humanoid), character_of(humanoid))
    streamer = PoseStreamer(session, reader, empty_file, "LIVE")
    assert streamer.total == 0 and streamer.step()
    ops_robot.ACTIVE["streamer"] = streamer
    bpy.ops.wm.read_homefile(use_empty=True)
    assert ops_robot.ACTIVE["streamer"] is None and streamer.stopped == "a file was loaded"
    assert ops_robot.ACTIVE["session"] is session and session.connected


def test_connect_failures_and_the_loopback_check(humanoid, empty_file):
    settings = empty_file.motionnet_robot
    settings.port, settings.url = "URL", "/dev/motionnet-no-such-port"
    with pytest.raises(RuntimeError, match="cannot connect to /dev/motionnet-no-such-port"):
        bpy.ops.motionnet.robot_connect()
    settings.url = "socket://robot.example.org:5000"
    with pytest.raises(RuntimeError, match="online access"):
        bpy.ops.motionnet.robot_connect()
    assert ops_robot.ACTIVE["session"] is None
    settings.port = "loop://"
    assert bpy.ops.motionnet.robot_connect() == {"FINISHED"}
    assert ops_robot.ACTIVE["session"] is None  # nothing answers on a loopback
    humanoid.motionnet_robot.joints["left_foot_x"].bone = "left_toe"
    settings.port = "EMULATOR"
    with pytest.raises(RuntimeError, match="left_foot_x.*no bone 'left_toe'"):
        bpy.ops.motionnet.robot_connect()


# -- footsteps -------------------------------------------------------------------------------
BOX_CENTRE, BOX_HALF = (1.0, 0.05), (0.2, 0.3)


@pytest.fixture
def course(empty_file):
    """The humanoid at the origin facing +x, a box obstacle ahead, a goal Empty behind it."""
    add_humanoid(bpy.context, new_scene=False)
    mesh = bpy.data.meshes.new("Box")
    mesh.from_pydata([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (0, 1)], [],
                     [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4),
                      (1, 5, 7, 3)])
    box = bpy.data.objects.new("Box", mesh)
    box.location = (*BOX_CENTRE, 0.0)
    box.scale = (*BOX_HALF, 0.5)
    empty_file.collection.objects.link(box)
    box.motionnet_robot.is_obstacle = True
    goal = bpy.data.objects.new("Goal", None)
    goal.location = (2.0, 0.0, 0.0)
    empty_file.collection.objects.link(goal)
    empty_file.motionnet_robot.goal = goal
    bpy.context.view_layer.update()
    return empty_file


def _drawing():
    collection = bpy.data.collections["Footsteps"]
    path = collection.objects["Footstep Path"]
    points = np.array([v.co[:2] for v in path.data.vertices])
    footprints = sorted((o for o in collection.objects if o.name.startswith("Footstep ")
                         and o != path), key=lambda o: o.name)
    return path, points, footprints


def test_footsteps_walk_around_a_box_like_the_planner(course):
    from motionnet.robot.grid import OccupancyGrid
    from motionnet.robot.planner import plan_footsteps

    settings = course.motionnet_robot
    assert bpy.ops.motionnet.plan_footsteps() == {"FINISHED"}
    path, points, footprints = _drawing()
    length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
    # the planner on its own grid of the same box (a different extent and cell alignment)
    grid = OccupancyGrid.from_boxes([(BOX_CENTRE, 0.0, BOX_HALF)], (-1.0, -1.5, 3.0, 1.5),
                                    settings.resolution)
    plan = plan_footsteps(grid, (0.0, 0.0), (2.0, 0.0), settings.clearance, start_yaw=0.0)
    assert length == pytest.approx(plan.length, rel=0.03)
    assert length > 2.0 + 0.05  # it goes around, not through
    assert settings.plan_length == pytest.approx(length, rel=1e-6)
    assert settings.plan_steps == len(footprints) - 2 and str(settings.plan_steps) in \
        settings.plan_status
    assert abs(len(footprints) - len(plan.footsteps)) <= 3
    sides = [o["side"] for o in footprints]
    assert all(a != b for a, b in zip(sides, sides[1:], strict=False))  # left, right, ...
    assert {o.name.split()[-1] for o in footprints} == {"left", "right"}
    assert {o.data.materials[0].name for o in footprints if o["side"] == "left"} == {
        "MotionNet Footstep left"}
    # every footprint corner stays clear of the box
    for footprint in footprints:
        for vertex in footprint.data.vertices:
            x, y = (footprint.matrix_world @ vertex.co)[:2]
            outside = max(abs(x - BOX_CENTRE[0]) - BOX_HALF[0], abs(y - BOX_CENTRE[1])
                          - BOX_HALF[1])
            assert outside > 0.02, footprint.name
    # the last footprints stand at the goal
    assert np.hypot(*(np.mean([o.location[:2] for o in footprints[-2:]], axis=0)
                      - (2.0, 0.0))) < settings.resolution


def test_a_failed_plan_leaves_the_previous_drawing(course):
    assert bpy.ops.motionnet.plan_footsteps() == {"FINISHED"}
    _, before, footprints = _drawing()
    names = sorted(o.name for o in bpy.data.collections["Footsteps"].objects)
    # wall the goal in: no path exists
    for (x, y), (hx, hy) in (((2.0, 0.5), (0.6, 0.05)), ((2.0, -0.5), (0.6, 0.05)),
                             ((1.5, 0.0), (0.05, 0.6)), ((2.5, 0.0), (0.05, 0.6))):
        bpy.ops.mesh.primitive_cube_add(size=2.0, location=(x, y, 0.5), scale=(hx, hy, 0.5))
        bpy.context.active_object.motionnet_robot.is_obstacle = True
    bpy.context.view_layer.update()
    with pytest.raises(RuntimeError, match="no path"):
        bpy.ops.motionnet.plan_footsteps()
    assert sorted(o.name for o in bpy.data.collections["Footsteps"].objects) == names
    _, after, _ = _drawing()
    assert np.array_equal(before, after)
    assert "no plan" in course.motionnet_robot.plan_status


class _Layout:
    """Stands in for UILayout: checks every drawn property and operator exists."""

    def __init__(self, log: list) -> None:
        self.log = log
        self.alert = self.enabled = True
        self.scale_y = 1.0

    def _child(self, *args, **kwargs):
        return _Layout(self.log)

    row = column = box = split = _child

    def prop(self, data, name, **kwargs) -> None:
        assert name in data.bl_rna.properties, f"{type(data).__name__} has no '{name}'"

    def prop_search(self, data, name, search_data, search_name, **kwargs) -> None:
        assert name in data.bl_rna.properties and search_name in search_data.bl_rna.properties

    def label(self, text="", **kwargs) -> None:
        self.log.append(text)

    def operator(self, idname, **kwargs):
        module, name = idname.split(".")
        assert hasattr(getattr(bpy.ops, module), name), idname
        self.log.append(idname)

    def template_list(self, listtype, list_id, data, name, active_data, active_name, **kw):
        assert name in data.bl_rna.properties and active_name in active_data.bl_rna.properties


def test_robot_panels_draw(humanoid):
    from motionnet.motionnet_addon.robot import panels as robot_panel

    log: list = []
    for cls in robot_panel.classes:
        if issubclass(cls, bpy.types.Panel):
            assert cls.bl_category == "MotionNet"
            cls.draw(type("P", (), {"layout": _Layout(log)})(), bpy.context)
    assert "motionnet.robot_connect" in log and "motionnet.plan_footsteps" in log
    _connect()
    log.clear()
    robot_panel.MOTIONNET_PT_robot.draw(type("P", (), {"layout": _Layout(log)})(), bpy.context)
    assert "motionnet.robot_disconnect" in log and "motionnet.robot_estop" in log
