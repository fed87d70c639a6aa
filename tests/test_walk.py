"""The shipped walk, built as a motion network, on the default humanoid (short versions of
bench/walk_quality.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from jsonschema import Draft202012Validator
from motionnet.controllers.walk_network import (
    WALK_JSON,
    WalkParameters,
    build_walk_network,
    set_desired_velocity,
)
from motionnet.controllers.walk_trials import run_walk, walk_simulation
from motionnet.node_tree import json_format
from motionnet.node_tree.json_format import load
from motionnet.node_tree.network import compile_graph


def test_the_shipped_file_is_the_built_network_and_documents_its_parameters() -> None:
    assert WALK_JSON.read_text(encoding="utf-8") == json_format.dumps(build_walk_network())
    schema = json.loads(json_format.SCHEMA_PATH.read_text(encoding="utf-8"))
    assert list(Draft202012Validator(schema).iter_errors(
        json.loads(WALK_JSON.read_text(encoding="utf-8")))) == []
    graph = load(WALK_JSON)
    network = compile_graph(graph)
    assert len(network.parameters) >= 20  # control points and gains for the sampling search
    assert all(low <= value <= high for value, (low, high)
               in zip(network.parameter_vector(), network.parameter_bounds(), strict=True))
    for parameter in graph.exposed:
        assert f"- {parameter.node}:{parameter.path} [" in graph.description


def test_the_shipped_walk_goes_10_m_without_falling() -> None:
    trial = run_walk(load(WALK_JSON), 16.0, until_distance=10.0)
    assert not trial.fell
    assert trial.distance >= 10.0
    assert abs(trial.lateral) < 1.0


@pytest.mark.parametrize("force", [150.0, -150.0], ids=["forward", "backward"])
def test_it_survives_a_150_N_push_while_walking(force: float) -> None:
    trial = run_walk(load(WALK_JSON), 12.0, push=(7.0, (force, 0.0, 0.0)))
    assert not trial.fell, f"fell at t = {trial.time:.2f} s"
    assert trial.distance > 8.0


def test_the_achieved_speed_rises_with_the_desired_velocity() -> None:
    """Short runs of the bench's speed check: 0.5, 1.0 and 1.5 m/s desired, measured over
    4..8 s; the contact-timed steps let the walk change speed without falling."""
    graph = load(WALK_JSON)
    speeds = []
    for desired in (0.5, 1.0, 1.5):
        sped = set_desired_velocity(graph, desired)
        sim = walk_simulation(sped)
        assert not run_walk(sped, 4.0, sim=sim).fell
        trial = run_walk(sped, 4.0, sim=sim)
        assert not trial.fell, f"fell at {desired} m/s desired"
        speeds.append(trial.distance / 4.0)
    assert speeds[0] + 0.2 < speeds[1] < speeds[2] - 0.2, speeds


@pytest.mark.parametrize("degrees", [3.0, -3.0], ids=["up", "down"])
def test_it_walks_10_m_up_and_down_a_3_degree_slope(degrees: float) -> None:
    trial = run_walk(load(WALK_JSON), 20.0, slope_rad=math.radians(degrees),
                     until_distance=10.0)
    assert not trial.fell, f"fell at t = {trial.time:.2f} s after {trial.distance:.1f} m"
    assert trial.distance >= 10.0


def test_a_higher_swing_knee_apex_raises_the_foot_clearance() -> None:
    """The trajectories really drive the motion: edit one control point, the foot rises."""
    base = WalkParameters()
    clearances = []
    for apex in (1.0, 1.3):
        knots = tuple((phase, apex if phase == 0.25 else value)
                      for phase, value in base.swing_knee)
        trial = run_walk(build_walk_network(base.replace(swing_knee=knots)), 6.0)
        assert not trial.fell
        clearances.append(trial.clearance)
    assert clearances[1] > clearances[0] + 0.002


def test_the_walk_is_deterministic() -> None:
    first = run_walk(load(WALK_JSON), 2.0, record=True)
    second = run_walk(load(WALK_JSON), 2.0, record=True)
    assert len(first.states) == len(second.states) > 0
    assert all(np.array_equal(a, b) for a, b in zip(first.states, second.states, strict=True))
