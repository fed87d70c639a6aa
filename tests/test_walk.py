"""The shipped walk, built as a motion network, on the default humanoid (short versions of
bench/walk_quality.py)."""

from __future__ import annotations

import numpy as np

from controllers.walk_network import WALK_JSON, WalkParameters, build_walk_network
from controllers.walk_trials import run_walk
from node_tree.json_format import load


def test_the_shipped_walk_goes_10_m_without_falling() -> None:
    trial = run_walk(load(WALK_JSON), 16.0, until_distance=10.0)
    assert not trial.fell
    assert trial.distance >= 10.0
    assert abs(trial.lateral) < 1.0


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
