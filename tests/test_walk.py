"""The shipped walk, built as a motion network, on the default humanoid (short versions of
bench/walk_quality.py)."""

from __future__ import annotations

import json

import numpy as np
from jsonschema import Draft202012Validator

from controllers.walk_network import WALK_JSON, WalkParameters, build_walk_network
from controllers.walk_trials import run_walk
from node_tree import json_format
from node_tree.json_format import load
from node_tree.network import compile_graph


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


def test_it_survives_a_150_N_backward_push_while_walking() -> None:
    """(A 150 N forward push is not survived yet: bench/walk_quality.py measures both.)"""
    trial = run_walk(load(WALK_JSON), 12.0, push=(7.0, (-150.0, 0.0, 0.0)))
    assert not trial.fell, f"fell at t = {trial.time:.2f} s"
    assert trial.distance > 8.0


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
