"""Run a jump controller on the humanoid and measure it: distance, height, flight, landing.

Shared by `bench/jump_quality.py`, `tests/test_jump.py` and the tuning. Like the walk's trials,
a trial is a plain simulation driven by the network alone, so it measures what the JSON does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..node_tree.graph import Graph
from ..physics.character import Character
from ..physics.simulation import Simulation
from ..physics.support import point_in_polygon
from .walk_trials import network_controller, walk_simulation

BALANCED_AFTER = 2.0  # s after landing: the COM must be over the support polygon then
LANDED_FORCE_N = 1.0  # total foot force that ends the flight


@dataclass
class JumpTrial:
    """What one jump did. Distances along world x (forward), heights above the start."""

    distance: float  # how far the feet moved forward, landing to the start (mean of both)
    height: float  # the COM's highest rise in flight above its standing height
    flight_time: float  # s without foot contact (0: it never left the ground)
    take_off: float  # s, when the last foot left the ground (nan: never)
    landing: float  # s, when a foot touched again (nan: never)
    fell: bool
    balanced: bool  # no fall and the COM over the support polygon BALANCED_AFTER s after landing
    time: float  # s, when the trial ended (a fall ends it early)
    states: list[np.ndarray]

    @property
    def landed_balanced(self) -> bool:
        return self.balanced and not self.fell and self.flight_time > 0.0


def _feet_x(sim: Simulation) -> float:
    return float(np.mean([sim.body_position(f.name)[0] for f in sim.character.feet]))


def run_jump(graph: Graph, seconds: float = 5.0, character: Character | None = None,
             record: bool = False, sim: Simulation | None = None,
             hold: float = BALANCED_AFTER) -> JumpTrial:
    """Jump, then watch until `hold` s after landing (at most `seconds` in all); `balanced`
    is judged BALANCED_AFTER s after landing, a fall until the end counts."""
    sim = sim if sim is not None else walk_simulation(graph, character)
    start_feet = _feet_x(sim)
    standing_com = float(sim.com_position()[2])
    take_off = landing = float("nan")
    highest = standing_com
    states: list[np.ndarray] = []
    fell = False
    balanced = False
    while sim.time < seconds - 1e-9:
        sim.tick()
        if record:
            states.append(sim.snapshot().state)
        grounded = sum(sim.foot_forces().values()) > LANDED_FORCE_N
        if np.isnan(take_off):
            if not grounded and sim.time > 0.1:
                take_off = sim.time
        elif np.isnan(landing):
            highest = max(highest, float(sim.com_position()[2]))
            if grounded:
                landing = sim.time
        if sim.has_fallen():
            fell = True
            break
        if not np.isnan(landing):
            if abs(sim.time - (landing + BALANCED_AFTER)) < 0.5 / sim.animation_hz:
                polygon = network_controller(sim).controller.support.support_polygon()
                balanced = len(polygon) >= 3 and point_in_polygon(sim.com_position()[:2],
                                                                   polygon)
            if sim.time >= landing + max(hold, BALANCED_AFTER) - 1e-9:
                break
    flight = 0.0 if np.isnan(take_off) or np.isnan(landing) else landing - take_off
    return JumpTrial(_feet_x(sim) - start_feet, highest - standing_com, flight, take_off,
                     landing, fell, balanced and not fell, sim.time, states)
