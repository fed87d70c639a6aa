"""Feedback channels (thesis 4.3.2) read from a real MuJoCo simulation of the default humanoid."""

from __future__ import annotations

import math
import pickle

import mujoco
import numpy as np
import pytest
from motionnet.physics.control import Controller, ControlTargets
from motionnet.physics.errors import ControlError
from motionnet.physics.feedback import (
    CHANNEL_KINDS,
    CHANNELS,
    Feedback,
    channel,
    channel_value,
    read_feedback,
)
from motionnet.physics.rotation import quat_from_axis_angle
from motionnet.physics.simulation import Simulation

PUSH_N = 150.0
PUSH_S = 0.1


def standing(seconds: float = 1.0, yaw: float = 0.0) -> tuple[Simulation, Controller]:
    """The default humanoid balancing in double stance, turned by `yaw` about z at the start."""
    sim = Simulation.default()
    if yaw:
        sim.data.qpos[3:7] = quat_from_axis_angle((0.0, 0.0, 1.0), yaw)
        mujoco.mj_forward(sim.model, sim.data)
    controller = Controller(sim, ControlTargets())
    sim.controller = controller
    sim.run(seconds)
    return sim, controller


@pytest.fixture(scope="module")
def quiet() -> tuple[Simulation, Controller, Feedback]:
    sim, controller = standing()
    return sim, controller, read_feedback(sim, controller)


def test_quiet_standing_reads_com_over_the_feet_and_full_weight(quiet) -> None:
    sim, controller, feedback = quiet
    x, y, z = feedback.com_position
    assert 0.0 <= x <= 0.12  # ahead of the ankles, behind the toes
    assert abs(y) < 0.01
    assert 0.8 < z < 1.2  # the COM's height above the soles
    assert np.linalg.norm(feedback.com_velocity) < 0.05  # a push below gives 0.15 m/s
    assert feedback.stance_foot_pressure == pytest.approx(1.0, abs=0.03)  # double: both feet
    weight = sim.character.total_mass * 9.81
    assert feedback.left_foot_force == pytest.approx(0.5 * weight, rel=0.1)
    assert feedback.right_foot_force == pytest.approx(0.5 * weight, rel=0.1)
    assert not feedback.bad_contact and not feedback.fallen
    assert feedback.com_in_support
    assert feedback.total_torque == controller.tracking_torque > 0.0
    assert feedback.heading == pytest.approx(0.0, abs=1e-3)
    assert feedback.root_height == pytest.approx(sim.standing_root_height, abs=0.05)
    assert feedback.time == pytest.approx(1.0)


def test_the_support_polygon_spans_both_feet(quiet) -> None:
    sim, controller, feedback = quiet
    polygon = np.array(feedback.support_polygon)
    assert len(polygon) >= 4
    corners = np.concatenate([controller.support.foot_corners(f.name)[:, :2]
                              for f in sim.character.feet])
    np.testing.assert_allclose(polygon.min(axis=0), corners.min(axis=0), atol=1e-9)
    np.testing.assert_allclose(polygon.max(axis=0), corners.max(axis=0), atol=1e-9)
    assert polygon[:, 1].max() - polygon[:, 1].min() > 0.3  # from the left foot to the right


def test_com_position_is_measured_from_the_stance_ankle(quiet) -> None:
    sim, controller, double = quiet
    reads = {}
    try:
        for stance in ("left", "right", "none"):
            controller.targets.stance = stance
            reads[stance] = read_feedback(sim, controller)
    finally:
        controller.targets.stance = "double"
    left, right, none = reads["left"], reads["right"], reads["none"]
    ankle_y = sim.body_position("left_foot")[1]
    assert ankle_y > 0.1
    # over the left foot the COM is to its right (-y), over the right foot to its left
    assert left.com_position[1] == pytest.approx(double.com_position[1] - ankle_y, abs=1e-6)
    assert right.com_position[1] == pytest.approx(double.com_position[1] + ankle_y, abs=1e-6)
    assert left.com_position[0] == pytest.approx(double.com_position[0], abs=1e-6)
    assert left.stance_foot_pressure == pytest.approx(
        left.left_foot_force / (sim.character.total_mass * 9.81))
    assert left.stance_foot_pressure == pytest.approx(0.5, abs=0.05)
    # no stance: from the root's floor projection, so z is the COM's height above the ground
    com = sim.com_position()
    assert none.com_position[2] == pytest.approx(com[2], abs=1e-9)
    root = sim.body_position(sim.character.root.name)
    assert none.com_position[0] == pytest.approx(com[0] - root[0], abs=1e-9)
    assert none.stance_foot_pressure == pytest.approx(double.stance_foot_pressure)


def test_a_forward_push_reads_as_forward_com_velocity() -> None:
    sim, controller = standing()
    before = read_feedback(sim, controller)
    sim.push("torso", (PUSH_N, 0.0, 0.0), PUSH_S)
    sim.run(PUSH_S)
    after = read_feedback(sim, controller)
    assert abs(before.com_velocity[0]) < 0.05
    # 15 N s on 70 kg is at most 0.21 m/s; the balance controller takes some of it back
    assert after.com_velocity[0] - before.com_velocity[0] > 0.08
    assert abs(after.com_velocity[1]) < 0.2 * after.com_velocity[0]
    assert after.com_position[0] > before.com_position[0]


def test_the_character_frame_turns_with_the_heading() -> None:
    """Turned 90 degrees left, a push along world +y is a push forward."""
    sim, controller = standing(yaw=math.pi / 2)
    before = read_feedback(sim, controller)
    assert before.heading == pytest.approx(math.pi / 2, abs=1e-3)
    assert not before.fallen
    assert 0.0 <= before.com_position[0] <= 0.12 and abs(before.com_position[1]) < 0.01
    sim.push("torso", (0.0, PUSH_N, 0.0), PUSH_S)
    sim.run(PUSH_S)
    after = read_feedback(sim, controller)
    world = sim.com_velocity()
    assert world[1] > 0.05 and abs(world[0]) < 0.2 * world[1]  # it really moved along +y
    assert after.com_velocity[0] == pytest.approx(world[1], abs=1e-9)
    assert after.com_velocity[1] == pytest.approx(-world[0], abs=1e-9)
    assert after.com_velocity[0] - before.com_velocity[0] > 0.08


def test_an_unpowered_character_falls_into_a_bad_contact() -> None:
    sim = Simulation.default()
    start = read_feedback(sim)
    assert not start.bad_contact and not start.fallen and start.total_torque == 0.0
    sim.run(3.0)
    fallen = read_feedback(sim)
    assert fallen.bad_contact
    assert fallen.fallen
    assert fallen.root_height < 0.6 * sim.standing_root_height


def test_channels_are_declared_once_and_the_feedback_is_plain_data(quiet) -> None:
    _, _, feedback = quiet
    names = [c.name for c in CHANNELS]
    assert list(feedback.as_dict()) == names
    assert len(set(names)) == len(names)
    assert {c.kind for c in CHANNELS} == set(CHANNEL_KINDS)
    kinds = {c.name: c.kind for c in CHANNELS}
    assert kinds["com_position"] == kinds["com_velocity"] == "vector"
    assert kinds["bad_contact"] == "bool" and kinds["support_polygon"] == "polygon"
    assert channel("com_velocity").unit == "m/s"
    for name, value in feedback.as_dict().items():
        expected = {"scalar": float, "vector": tuple, "bool": bool, "polygon": tuple}
        assert isinstance(value, expected[kinds[name]]), name
    assert pickle.loads(pickle.dumps(feedback)) == feedback


def test_vector_components_are_selected_by_letter_or_index(quiet) -> None:
    _, _, feedback = quiet
    for index, letter in enumerate("xyz"):
        value = feedback.com_velocity[index]
        assert channel_value(feedback, "com_velocity", letter) == value
        assert channel_value(feedback, "com_velocity", letter.upper()) == value
        assert channel_value(feedback, "com_velocity", index) == value
    assert channel_value(feedback, "com_position") == feedback.com_position
    assert channel_value(feedback, "total_torque") == feedback.total_torque


def test_unknown_channels_and_components_are_errors_that_name_them(quiet) -> None:
    _, _, feedback = quiet
    with pytest.raises(ControlError, match="'com_speed'") as caught:
        channel_value(feedback, "com_speed")
    assert "com_velocity" in str(caught.value)  # the known channels are listed
    with pytest.raises(ControlError, match="'com_position' has no component 'w'"):
        channel_value(feedback, "com_position", "w")
    with pytest.raises(ControlError, match="'com_position' has no component 3"):
        channel_value(feedback, "com_position", 3)
    with pytest.raises(ControlError, match="'total_torque' is a scalar"):
        channel_value(feedback, "total_torque", "x")
    with pytest.raises(ControlError, match="'fallen' is a bool"):
        channel_value(feedback, "fallen", 0)


def test_network_feedback_channels_are_all_read() -> None:
    """node_tree declares the channels a Feedback node may read; physics must provide each."""
    from motionnet.node_tree.channels import FEEDBACK_CHANNELS

    kinds = {"scalar": "scalar", "vector": "vector", "step": "bool"}
    provided = {c.name: c.kind for c in CHANNELS}
    for name, spec in FEEDBACK_CHANNELS.items():
        if spec.source == "physics":
            assert provided.get(name) == kinds[spec.kind], name
