"""The robot session without Blender: the default joint map of a character, which angles each
bone gives, postures to the emulator with the CSV log, the stream's stepping, and the emergency
stop's postures shown to the animator."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from motionnet.physics.humanoid import default_humanoid
from motionnet.robot.errors import JointMapError, LinkError
from motionnet.robot.joint_map import JointMap, JointSpec
from motionnet.robot.messages import FLAG_ESTOP
from motionnet.robot.session import (
    PostureStream,
    RobotSession,
    bone_readings,
    joint_map_from_character,
    log_columns,
    read_log,
)

TPR = 4096 / (2 * math.pi)


@pytest.fixture(scope="module")
def humanoid_map() -> JointMap:
    joint_map, warnings = joint_map_from_character(default_humanoid())
    assert warnings == []  # every humanoid joint axis lies along a body axis
    return joint_map


def _received(session: RobotSession) -> list[tuple[int, ...]]:
    emulator = session.emulator
    assert emulator is not None
    with emulator.lock:
        return [posture.ticks for posture in emulator.module.received]


class _Reader:
    """Joint angles from a list, one set per call (the last repeated)."""

    def __init__(self, postures: list[np.ndarray]) -> None:
        self.postures = postures
        self.calls = 0

    def angles(self) -> np.ndarray:
        posture = self.postures[min(self.calls, len(self.postures) - 1)]
        self.calls += 1
        return posture


def test_default_joint_map_of_the_humanoid(humanoid_map: JointMap) -> None:
    joints = humanoid_map.joints
    assert len(joints) == 30  # 6 ball joints x 3 + 4 hinges + 4 universal joints x 2
    assert [j.motor_id for j in joints] == list(range(1, 31))
    knee, elbow = humanoid_map["left_shin_y"], humanoid_map["left_forearm_y"]
    assert (knee.bone, knee.axis, knee.direction) == ("left_shin", "y", 1)
    assert (knee.min_ticks, knee.max_ticks) == (round(2048 - 0.05 * TPR), round(2048 + 2.6 * TPR))
    assert (elbow.axis, elbow.direction) == ("y", -1)  # the forearm hinges about -y
    assert [j.name for j in joints if j.bone == "left_foot"] == ["left_foot_y", "left_foot_x"]
    thigh = [j for j in joints if j.bone == "left_thigh"]
    assert [j.axis for j in thigh] == ["z", "x", "y"]
    assert {(j.min_ticks, j.max_ticks) for j in thigh} == {(round(2048 - 2 * TPR),
                                                            round(2048 + 2 * TPR))}
    assert joints[0].ticks_per_radian == TPR and joints[0].max_velocity == 6.0


def test_a_joint_axis_off_the_body_axes_is_warned_about() -> None:
    class Joint:
        type = "hinge"
        axes = ((0.0, 0.6, 0.8),)
        limits = ((-1.0, 1.0),)

    class Body:
        name = "arm"
        joint = Joint()

    class Character:
        bodies = (Body(),)

    joint_map, warnings = joint_map_from_character(Character(), ticks_per_turn=1024)
    (spec,) = joint_map.joints
    assert (spec.name, spec.axis, spec.direction, spec.zero_offset) == ("arm_z", "z", 1, 512)
    assert len(warnings) == 1 and warnings[0].startswith("arm: joint axis (0.0, 0.6, 0.8) is "
                                                         "36.9 deg from its body's z axis")


def test_bone_readings_group_a_bone_in_map_order(humanoid_map: JointMap) -> None:
    bones = {j.bone for j in humanoid_map.joints}
    readings = {r.bone: r for r in bone_readings(humanoid_map, bones, "rig")}
    names = humanoid_map.names
    foot = readings["left_foot"]  # universal: y then x, completed with z
    assert foot.order == (1, 0, 2)
    assert foot.positions == ((names.index("left_foot_y"), 0), (names.index("left_foot_x"), 1))
    thigh = readings["left_thigh"]  # ball: z, x, y motors
    assert thigh.order == (2, 0, 1) and [p for _, p in thigh.positions] == [0, 1, 2]
    assert readings["left_shin"].order == (1, 0, 2)  # a hinge about y
    assert list(readings) == list(dict.fromkeys(j.bone for j in humanoid_map.joints))


def test_bone_readings_name_the_first_bad_entry(humanoid_map: JointMap) -> None:
    bones = {j.bone for j in humanoid_map.joints} - {"left_toe"}
    moved = JointMap([j if j.name != "left_foot_x" else replace(j, bone="left_toe")
                      for j in humanoid_map.joints])
    with pytest.raises(JointMapError, match=r"left_foot_x.*joints\[\d+\]\.bone.*armature "
                       r"'MotionNet Humanoid' has no bone 'left_toe'"):
        bone_readings(moved, bones, "MotionNet Humanoid")
    twice = JointMap([JointSpec("a", 1, "arm", "x"), JointSpec("b", 2, "arm", "x")])
    with pytest.raises(JointMapError, match=r"'b' at joints\[1\]\.axis: bone 'arm' axis x is "
                       r"already read by 'a'"):
        bone_readings(twice, {"arm"}, "rig")


def test_postures_go_to_the_emulator_and_their_logs_to_the_csv(humanoid_map: JointMap,
                                                               tmp_path: Path) -> None:
    log_path = tmp_path / "logs" / "robot_log.csv"
    session = RobotSession.start(humanoid_map, emulate=True, log_path=log_path)
    try:
        assert session.connected and session.status is not None and not session.estopped
        knee = humanoid_map.names.index("left_shin_y")
        angles = np.zeros(len(humanoid_map))
        angles[knee] = 60 / TPR
        first = session.send(angles)
        angles[knee] = -1.0  # below the knee's limit: clamped
        second = session.send(angles)
        session.settle(2.0)
        assert (first.seq, second.seq) == (0, 1) and session.sent == 2
        assert _received(session) == [first.ticks, second.ticks]
        assert first.ticks[knee] == 2048 + 60
        assert second.ticks[knee] == humanoid_map["left_shin_y"].min_ticks
        assert session.clamped_goals == 1 and session.last_clamp.startswith("left_shin_y: ")
        assert "1 goals clamped (left_shin_y: asked " in session.status_text()
        assert session.latest is not None and session.latest.seq == 1
        assert session.logs_received == session.rows == 2
    finally:
        session.close()
    assert session.emulator is None
    log = read_log(log_path)
    assert list(log) == log_columns(humanoid_map)
    assert log["seq"].tolist() == [0.0, 1.0]
    assert log["goal.left_shin_y"].tolist() == [2048 + 60, second.ticks[knee]]
    assert sum(log[f"pressure.{i}"][-1] for i in range(8)) == pytest.approx(3.0 * 9.81, abs=0.5)
    empty, other = tmp_path / "empty.csv", tmp_path / "other.csv"
    empty.write_text("")
    other.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(ValueError, match="is empty: not a robot log"):
        read_log(empty)
    with pytest.raises(ValueError, match=r"not a MotionNet robot log \(header \['a', 'b', 'c'"):
        read_log(other)


def test_postures_the_robot_will_not_run_are_shown_to_the_animator(
        humanoid_map: JointMap) -> None:
    """An emergency stop clears the robot's queue: the session takes the client's report of
    those postures, and the panel's status line says how many and why (issue 17)."""
    session = RobotSession.start(humanoid_map, emulate=True, step_size=60)
    try:
        for k in range(12):  # a second each: the robot's queue fills
            session.send(np.full(len(humanoid_map), 0.02 * k))
        session.estop()
        session.poll()
        cleared = [report.seq for report in session.not_executed]
        assert len(cleared) >= 8 and cleared == sorted(cleared) and cleared[-1] == 11
        assert f"{len(cleared)} not executed (posture {cleared[0]}: " in session.status_text()
    finally:
        session.close()


def test_a_stream_seeks_each_frame_and_restores_once(humanoid_map: JointMap) -> None:
    session = RobotSession.start(humanoid_map, emulate=True)
    seen: list[int] = []
    restored: list[bool] = []
    postures = [np.full(len(humanoid_map), 0.01 * k) for k in range(5)]
    try:
        stream = PostureStream(session, _Reader(postures), 120.0, [3, 4, 5, 6, 7], seen.append,
                               lambda: restored.append(True))
        assert stream.total == 5 and stream.active
        stream.run()
        assert seen == [3, 4, 5, 6, 7] and stream.index == 5
        assert stream.stopped == "done" and not stream.active and stream.error == ""
        assert not stream.step()  # ended: nothing more is sent
        stream.finish()
        stream.finish()
        assert restored == [True]
        assert _received(session) == [tuple(humanoid_map.to_ticks(p).ticks) for p in postures]
        assert session.latest is not None and session.latest.seq == 4
    finally:
        session.close()


def test_a_live_stream_runs_until_stopped_or_the_emergency_stop(humanoid_map: JointMap) -> None:
    session = RobotSession.start(humanoid_map, emulate=True)
    try:
        stream = PostureStream(session, _Reader([np.zeros(len(humanoid_map))]), 60.0, None)
        assert stream.total == 0
        assert all(stream.step() for _ in range(3))
        stream.stop("stopped")
        stream.stop("later")  # the first reason stays
        assert not stream.step() and stream.stopped == "stopped" and stream.index == 3
        stream.finish(settle=0.0)
        live = PostureStream(session, _Reader([np.zeros(len(humanoid_map))]), 60.0, None)
        assert live.step()
        status = session.estop()
        assert status.flags & FLAG_ESTOP and session.estopped
        assert not live.step() and live.stopped == "emergency stop" and live.error == ""
        assert session.sent == 4 and len(_received(session)) == 4
        status = session.resume()
        assert not status.flags & FLAG_ESTOP and not session.estopped
    finally:
        session.close()


def test_a_failed_link_stops_the_stream_with_an_error(humanoid_map: JointMap) -> None:
    session = RobotSession.start(humanoid_map, emulate=True)

    class Broken:
        def angles(self) -> np.ndarray:
            raise LinkError("the port is gone")

    try:
        stream = PostureStream(session, Broken(), 60.0, [1, 2])
        assert not stream.step()
        assert stream.stopped == stream.error == "stream stopped: the port is gone"
        assert stream.index == 0 and session.sent == 0
    finally:
        session.close()
