"""The shipped balance-and-reach network (thesis figure 3.7): on the left foot, the right hand
reaches each target the trajectory holds."""

from __future__ import annotations

from motionnet.controllers.reach_network import REACH_JSON, ReachParameters, build_reach_network
from motionnet.controllers.reach_trials import run_reach
from motionnet.node_tree import json_format
from motionnet.node_tree.json_format import load


def test_the_shipped_file_is_the_built_network() -> None:
    assert REACH_JSON.read_text(encoding="utf-8") == json_format.dumps(build_reach_network())


def test_it_reaches_every_target_within_3_cm_on_one_foot() -> None:
    p = ReachParameters()
    trial = run_reach(load(REACH_JSON), p)
    assert not trial.fell
    assert len(trial.errors) == len(p.targets) == 5
    assert max(trial.errors) < 0.03
    assert trial.one_foot_seconds > p.hold * len(p.targets)


def test_moving_a_target_key_moves_the_hand() -> None:
    default = ReachParameters()
    moved = ReachParameters(targets=((0.30, -0.45, 1.25),))
    trial = run_reach(build_reach_network(moved), moved)
    assert not trial.fell
    assert trial.errors[0] < 0.03
    # the hand went where the key was moved, 18 cm from where the shipped key holds it
    gap = sum((a - b) ** 2 for a, b in zip(moved.targets[0], default.targets[0], strict=True))
    assert gap ** 0.5 > 0.15
