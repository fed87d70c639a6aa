"""Run the balance-and-reach controller and measure it: the hand's error at each target.

Shared by `bench/jump_quality.py` (which reports the controllers other than the walk) and
`tests/test_reach_network.py`. The error of a target is the mean distance, over the last half
second it is held, between the right hand and the target, both in the character frame (x
forward, y left, z up, origin at the pelvis' floor projection) the network gives it in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..node_tree.graph import Graph
from ..physics.frames import heading_matrix
from ..physics.simulation import Simulation
from .reach_network import ReachParameters
from .walk_trials import walk_simulation

MEASURED = 0.5  # s at the end of each hold


@dataclass
class ReachTrial:
    errors: list[float]  # m, one per target
    fell: bool
    one_foot_seconds: float  # longest time with the right foot off the ground


def hand_in_character_frame(sim: Simulation, hand: str = "right_hand") -> np.ndarray:
    root = sim.index.root_id
    root_position = sim.data.xpos[root]
    origin = np.array([root_position[0], root_position[1], 0.0])
    return heading_matrix(sim.data.xquat[root]).T @ (sim.body_position(hand) - origin)


def run_reach(graph: Graph, p: ReachParameters | None = None,
              sim: Simulation | None = None) -> ReachTrial:
    """Run through every target of `p` (the parameters `graph` was built from; default the
    shipped ones)."""
    p = p if p is not None else ReachParameters()
    sim = sim if sim is not None else walk_simulation(graph)
    times = p.target_times()
    end = times[-1] + p.hold
    samples: list[list[float]] = [[] for _ in times]
    airborne = longest = 0.0
    fell = False
    while sim.time < end - 1e-9:
        sim.tick()
        if sim.has_fallen():
            fell = True
            break
        airborne = airborne + 1.0 / sim.animation_hz if sim.foot_forces()["right_foot"] == 0.0 \
            else 0.0
        longest = max(longest, airborne)
        for k, start in enumerate(times):
            if start + p.hold - MEASURED <= sim.time < start + p.hold:
                error = hand_in_character_frame(sim) - np.asarray(p.targets[k])
                samples[k].append(float(np.linalg.norm(error)))
    errors = [float(np.mean(s)) if s else float("inf") for s in samples]
    return ReachTrial(errors, fell, longest)
