"""Joint map: angle -> encoder conversion, clamping reports and JSON with typed errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from motionnet.robot.errors import JointMapError
from motionnet.robot.joint_map import JointMap, JointSpec


def two_joints() -> JointMap:
    return JointMap([
        JointSpec("left_knee", 1, "shin.L", "x", ticks_per_radian=1000.0, zero_offset=2000,
                  direction=1, min_ticks=1500, max_ticks=3000, max_velocity=4.0),
        JointSpec("right_knee", 2, "shin.R", "x", ticks_per_radian=1000.0, zero_offset=2000,
                  direction=-1, min_ticks=1000, max_ticks=2500, max_velocity=4.0),
    ])


def test_angles_become_ticks_with_offset_direction_and_scale() -> None:
    joints = two_joints()
    conversion = joints.to_ticks({"left_knee": 0.5, "right_knee": 0.25})
    assert conversion.ticks.tolist() == [2500, 1750]
    assert conversion.clamps == ()
    assert joints.to_angles([2500, 1750]) == pytest.approx({"left_knee": 0.5, "right_knee": 0.25})
    assert joints.max_ticks_per_second().tolist() == [4000.0, 4000.0]


def test_goals_outside_limits_are_clamped_and_reported() -> None:
    conversion = two_joints().to_ticks([2.0, 1.5])  # 4000 > 3000, 500 < 1000
    assert conversion.ticks.tolist() == [3000, 1000]
    assert [(c.joint, c.requested_ticks, c.sent_ticks) for c in conversion.clamps] == [
        ("left_knee", 4000, 3000), ("right_knee", 500, 1000)]


def test_json_round_trip(tmp_path) -> None:
    path = tmp_path / "map.json"
    two_joints().save(path)
    loaded = JointMap.load(path)
    assert loaded.joints == two_joints().joints
    assert json.loads(path.read_text())["format"] == "motionnet.joint_map"


@pytest.mark.parametrize(("change", "joint", "where"), [
    ({"axis": "w"}, "right_knee", "joints[1].axis"),
    ({"motor_id": 1}, "right_knee", "joints[1].motor_id"),
    ({"min_ticks": 2600}, "right_knee", "joints[1].min_ticks"),
    ({"direction": 0}, "right_knee", "joints[1].direction"),
    ({"ticks_per_radian": "many"}, "right_knee", "joints[1].ticks_per_radian"),
    ({"zero_offset": 2.5}, "right_knee", "joints[1].zero_offset"),
    ({"torque": 3}, "right_knee", "joints[1]"),
])
def test_bad_entries_raise_errors_naming_the_joint(tmp_path, change, joint, where) -> None:
    data = two_joints().to_dict()
    data["joints"][1].update(change)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(JointMapError) as error:
        JointMap.load(path)
    assert error.value.joint == joint
    assert error.value.path == where
    assert joint in str(error.value)


def test_missing_angle_and_unknown_joint_are_named() -> None:
    with pytest.raises(JointMapError, match="right_knee"):
        two_joints().to_ticks({"left_knee": 0.0})
    with pytest.raises(JointMapError, match="elbow"):
        two_joints().to_ticks({"left_knee": 0.0, "right_knee": 0.0, "elbow": 1.0})
    with pytest.raises(JointMapError, match="left_knee"):
        two_joints().to_ticks([math.nan, 0.0])


def test_invalid_json_is_a_joint_map_error(tmp_path) -> None:
    path = tmp_path / "broken.json"
    path.write_text("{")
    with pytest.raises(JointMapError, match="invalid JSON"):
        JointMap.load(path)


def test_default_xm430_conversion() -> None:
    joint = JointSpec("hip", 7, "thigh.L")
    ticks = JointMap([joint]).raw_ticks(np.array([math.pi / 2]))
    assert ticks.tolist() == [3072]  # 2048 + 1024 ticks per quarter turn


def test_huge_angles_clamp_to_their_own_limit() -> None:
    """1e300 rad is 1.6e302 ticks: cast to int64 it wrapped to the minimum, so the clamp sent
    the opposite limit; 1e306 rad overflows to inf ticks. Both saturate, sign kept."""
    conversion = two_joints().to_ticks([1e300, 1e306])  # right_knee runs backwards
    assert conversion.ticks.tolist() == [3000, 1000]
    assert [(c.joint, c.requested_ticks) for c in conversion.clamps] == [
        ("left_knee", 2**31 - 1), ("right_knee", -(2**31))]
    assert two_joints().to_ticks([-1e300, -1e300]).ticks.tolist() == [1500, 2500]


def test_tick_goals_must_be_finite_whole_numbers() -> None:
    joints = two_joints()
    assert joints.clamp(np.array([2600.0, 2000.0])).ticks.tolist() == [2600, 2000]
    assert joints.clamp([10**30, -(10**30)]).ticks.tolist() == [3000, 1000]
    for bad, joint, message in (([2000.0, math.nan], "right_knee", "not finite"),
                                ([-math.inf, 2000.0], "left_knee", "not finite"),
                                ([2000.0, 1999.5], "right_knee", "whole number"),
                                (["2000", 2000], "left_knee", "not a number")):
        with pytest.raises(JointMapError, match=message) as error:
            joints.clamp(bad)
        assert error.value.joint == joint
