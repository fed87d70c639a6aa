"""Device feedback channels (hand_progress) reach a run: the value a device writes into
`NetworkController.device_values` is what the network's Feedback node reads at the next tick."""

from __future__ import annotations

import math

import pytest
from motionnet.node_tree.graph import Graph
from motionnet.node_tree.network import compile_graph
from motionnet.physics.errors import ControlError
from motionnet.physics.network_control import DEVICE_CHANNELS, DeviceChannelError, NetworkController
from motionnet.physics.simulation import Simulation

KNEE_SCALE = 1.2  # knee bend (rad) at full hand progress


def hand_drives_knee() -> Graph:
    """Feedback(hand_progress) x 1.2 -> the right knee's target angle."""
    g = Graph(name="hand bends the knee")
    g.add("hand", "Feedback", channel="hand_progress")
    g.add("gain", "Constant", value=KNEE_SCALE)
    g.add("bend", "Multiply")
    g.link("hand", "bend")
    g.link("gain", "bend")
    g.add("knee", "ControlOutput", targets=[{"channel": "joint_angle", "target": "right_shin"}])
    g.link("bend", "knee")
    return g


@pytest.fixture(scope="module")
def run() -> tuple[Simulation, NetworkController]:
    sim = Simulation.default()
    controller = NetworkController(sim, compile_graph(hand_drives_knee()))
    sim.controller = controller
    return sim, controller


def test_hand_progress_is_a_device_channel() -> None:
    assert "hand_progress" in DEVICE_CHANNELS
    assert "com_velocity" not in DEVICE_CHANNELS


def test_changing_the_device_value_changes_the_target(run) -> None:
    sim, controller = run
    sim.tick()  # nothing written yet: the physics has no such channel, the node reads 0
    assert "hand_progress" not in controller.feedback
    assert controller.controller.targets.pose["right_shin"] == pytest.approx(0.0, abs=1e-12)
    targets = []
    for value in (0.25, 0.8, 0.1):
        controller.device_values["hand_progress"] = value
        sim.tick()
        assert controller.feedback["hand_progress"] == value
        targets.append(controller.controller.targets.pose["right_shin"])
    assert targets == pytest.approx([0.25 * KNEE_SCALE, 0.8 * KNEE_SCALE, 0.1 * KNEE_SCALE],
                                    abs=1e-9)
    del controller.device_values["hand_progress"]
    sim.tick()
    assert controller.controller.targets.pose["right_shin"] == pytest.approx(0.0, abs=1e-12)


def test_physics_feedback_is_still_read_alongside(run) -> None:
    sim, controller = run
    controller.device_values["hand_progress"] = 0.5
    sim.tick()
    assert 0.5 < controller.feedback["root_height"] < 1.5  # the pelvis above the floor
    assert math.isfinite(controller.feedback["total_torque"])


@pytest.mark.parametrize(("name", "value", "message"), [
    ("hand_progres", 0.5, "not a feedback channel"),
    ("com_velocity", 0.5, "a physics feedback channel"),
    ("hand_progress", float("nan"), "must be finite"),
    ("hand_progress", "open", "must be a number"),
])
def test_wrong_device_values_are_rejected(run, name, value, message) -> None:
    _, controller = run
    before = dict(controller.device_values)
    with pytest.raises(DeviceChannelError, match=message) as caught:
        controller.device_values[name] = value
    assert isinstance(caught.value, ControlError) and name in str(caught.value)
    assert dict(controller.device_values) == before  # nothing written
