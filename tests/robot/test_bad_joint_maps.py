"""Joint map files that cannot be used: always JointMapError naming the joint and the field
(issue 15, section 6)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from motionnet.robot.errors import JointMapError
from motionnet.robot.joint_map import JointMap, JointSpec


def map_text(**change) -> str:
    data = JointMap([JointSpec("left_knee", 1, "shin.L"),
                     JointSpec("right_knee", 2, "shin.R")]).to_dict()
    data["joints"][1].update(change)
    return json.dumps(data)


def load(tmp_path: Path, text: str | bytes) -> JointMap:
    path = tmp_path / "map.json"
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return JointMap.load(path)


def test_bytes_that_are_not_utf8_are_a_joint_map_error(tmp_path) -> None:
    raw = map_text().encode().replace(b"shin.R", b"shin\xff.R")
    with pytest.raises(JointMapError) as error:
        load(tmp_path, raw)
    assert error.value.path == str(tmp_path / "map.json")
    assert "not UTF-8 text (byte offset" in str(error.value)


def test_nesting_too_deep_and_too_many_digits_are_joint_map_errors(tmp_path) -> None:
    with pytest.raises(JointMapError, match="nested too deeply"):
        load(tmp_path, "[" * 100_000 + "]" * 100_000)
    with pytest.raises(JointMapError, match="invalid JSON") as error:
        load(tmp_path, map_text().replace('"motor_id": 2', '"motor_id": 1' + "0" * 5000))
    assert len(str(error.value)) < 300


@pytest.mark.parametrize(("field", "value", "message"), [
    ("ticks_per_radian", 10**400, "is not a finite number"),
    ("max_velocity", 10**400, "is not a finite number"),
    ("zero_offset", 2**70, "is not an integer of 32 bits"),
    ("min_ticks", -(2**63), "is not an integer of 32 bits"),
    ("max_ticks", 2**63, "is not an integer of 32 bits"),
    ("max_ticks", 2**31, "is not an integer of 32 bits"),
    ("motor_id", 10**300, "is not an integer in 0..252"),
], ids=["tpr-10**400", "velocity-10**400", "zero-2**70", "min-int64", "max-2**63",
        "max-2**31", "motor-10**300"])
def test_numbers_beyond_range_name_the_joint_and_field(tmp_path, field, value,
                                                       message) -> None:
    with pytest.raises(JointMapError) as error:
        load(tmp_path, map_text(**{field: value}))
    assert error.value.joint == "right_knee"
    assert error.value.path == f"joints[1].{field}"
    assert message in str(error.value)
    assert len(str(error.value)) < 200  # an excerpt of the number


def test_a_long_bad_value_is_quoted_as_an_excerpt(tmp_path) -> None:
    with pytest.raises(JointMapError) as error:
        load(tmp_path, map_text(axis="w" * 1_000_000))
    assert error.value.path == "joints[1].axis"
    assert "(1000002 characters)" in str(error.value) and len(str(error.value)) < 200
    with pytest.raises(JointMapError) as error:
        load(tmp_path, map_text(name="n" * 1_000_000, axis=5))
    assert len(str(error.value)) < 200


def test_the_largest_32_bit_ticks_still_load(tmp_path) -> None:
    joint_map = load(tmp_path, map_text(min_ticks=-(2**31), max_ticks=2**31 - 1,
                                        zero_offset=0))
    assert joint_map["right_knee"].max_ticks == 2**31 - 1
    assert joint_map.to_ticks([0.0, 1e12]).ticks.tolist() == [2048, 2**31 - 1]


def test_a_json_integer_beyond_int64_is_a_number_the_map_can_use(tmp_path) -> None:
    """2**64 ticks per radian loaded as a Python int, and to_ticks raised a TypeError from
    numpy's object arrays (bench/fuzz.py --seed 3); it is a float like any other number."""
    joint_map = load(tmp_path, map_text(ticks_per_radian=2**64))
    ticks = joint_map.to_ticks(np.zeros(len(joint_map.joints))).ticks
    assert ticks.dtype.kind == "i" and int(ticks[1]) == joint_map.joints[1].zero_offset
    moved = joint_map.to_ticks(np.full(len(joint_map.joints), 0.1)).ticks
    assert int(moved[1]) == joint_map.joints[1].max_ticks  # saturated, on its own limit
    assert isinstance(joint_map.joints[1].ticks_per_radian, float)
