"""Run a walk controller on the humanoid and measure it: distance, falls, clearance, pushes.

Shared by `bench/walk_quality.py`, `tests/test_walk.py` and the tuning scripts. A trial is a
plain simulation driven by the network alone (`NetworkController` with default targets and
gains), so what it measures is what the JSON file does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..node_tree.graph import Graph
from ..node_tree.network import compile_graph
from ..physics.character import Character
from ..physics.humanoid import default_humanoid
from ..physics.mjcf_build import WorldOptions
from ..physics.network_control import NetworkController
from ..physics.simulation import FALL_HEIGHT_FRACTION, SimState, Simulation

PUSH_BODY = "torso"
PUSH_SECONDS = 0.2


@dataclass
class WalkTrial:
    """What one run did. `distance` is the COM's travel along the world x axis (forward)."""

    distance: float
    fell: bool
    time: float
    lateral: float
    clearance: float  # mean over steps of the swing foot's highest lowest-corner height (m)
    states: list[np.ndarray]  # the physics state at every tick, when recorded


def physics_hz(character: Character) -> float:
    """The physics rate a character needs: 1200 Hz, 2400 Hz for characters smaller than the
    default humanoid (at 1200 Hz the explicit PD damping of a 0.7-scaled humanoid's feet,
    kd = 2 sqrt(kp) over their small inertia, is numerically unstable with any controller)."""
    return 2400.0 if character.total_mass < 0.8 * default_humanoid().total_mass else 1200.0


def walk_simulation(graph: Graph, character: Character | None = None,
                    slope_rad: float = 0.0) -> Simulation:
    """A simulation of `character` (the default humanoid) driven by `graph`.

    On a slope the feet start pitched to lie flat on the ground.
    """
    character = character if character is not None else default_humanoid()
    sim = Simulation(character, WorldOptions(ground_slope=slope_rad,
                                             physics_hz=physics_hz(character)))
    if slope_rad:
        for foot in character.feet:
            joint = foot.joint
            if joint is not None and joint.type == "universal" and joint.axes[0] == (0, 1, 0):
                sim.data.qpos[sim.index.joint(foot.name).qpos[0]] = -slope_rad
        sim.forward()
    sim.controller = NetworkController(sim, compile_graph(graph))
    return sim


def network_controller(sim: Simulation) -> NetworkController:
    """The `NetworkController` driving `sim` (as `walk_simulation` sets up); a TypeError if
    `sim` is driven by something else or by nothing."""
    if not isinstance(sim.controller, NetworkController):
        raise TypeError("expected a simulation driven by a NetworkController, got "
                        f"{type(sim.controller).__name__}")
    return sim.controller


def run_walk(graph: Graph | None, seconds: float, character: Character | None = None,
             slope_rad: float = 0.0, push: tuple[float, tuple[float, float, float]] | None = None,
             until_distance: float | None = None, record: bool = False,
             sim: Simulation | None = None) -> WalkTrial:
    """Walk for `seconds` (or until the COM has travelled `until_distance` metres forward).

    `push` is (time, force): a 0.2 s push at the torso. Stops at the first fall (pelvis low
    above the ground under it, or a non-foot contact: `has_fallen`). With `sim`, continues
    that simulation instead of building one: `graph` is then None or the graph it runs, and
    `character` None (a different graph or character would not be what walks, so it is a
    ValueError rather than silently ignored).
    """
    if sim is None:
        if graph is None:
            raise ValueError("run_walk needs a graph to walk, or a simulation to continue")
        sim = walk_simulation(graph, character, slope_rad)
    else:
        running = getattr(getattr(sim.controller, "network", None), "graph", None)
        if graph is not None and graph is not running:
            raise ValueError("run_walk: `graph` is not the graph `sim` runs; pass None (or "
                             "that graph) to continue the simulation")
        if character is not None:
            raise ValueError("run_walk: `character` is the simulation's own when `sim` is "
                             "given; pass None")
    start = sim.com_position()
    clearance = _Clearance(sim)
    states: list[np.ndarray] = []
    fell = False
    end_time = sim.time + seconds
    while sim.time < end_time - 1e-9:
        if push is not None and abs(sim.time - push[0]) < 0.5 / sim.animation_hz:
            sim.push(PUSH_BODY, push[1], PUSH_SECONDS)
        sim.tick()
        clearance.update()
        if record:
            states.append(sim.snapshot().state)
        if has_fallen(sim, slope_rad):
            fell = True
            break
        if until_distance is not None and sim.com_position()[0] - start[0] >= until_distance:
            break
    end = sim.com_position()
    return WalkTrial(float(end[0] - start[0]), fell, sim.time, float(end[1] - start[1]),
                     clearance.mean(), states)


def has_fallen(sim: Simulation, slope_rad: float = 0.0) -> bool:
    """`Simulation.has_fallen` measured from the ground under the pelvis: on a slope the
    pelvis height is taken above the sloped plane (z = x tan(slope), through the origin), so
    walking down a slope is not mistaken for a fall once the ground has dropped 40 % of the
    standing pelvis height. On flat ground it is `sim.has_fallen()` exactly."""
    if not slope_rad:
        return sim.has_fallen()
    pelvis = sim.data.xpos[sim.index.root_id]
    height = float(pelvis[2]) - float(pelvis[0]) * math.tan(slope_rad)
    return height < FALL_HEIGHT_FRACTION * sim.standing_root_height or sim.bad_contact()


class _Clearance:
    """Per step: the swing foot's highest lowest point, from lift-off to the next step."""

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self.controller = network_controller(sim).controller
        self.heights: list[float] = []
        self.stance: str | None = None
        self.highest = 0.0

    def update(self) -> None:
        stance = self.controller.targets.stance
        if stance != self.stance:
            if self.stance in ("left", "right"):
                self.heights.append(self.highest)
            self.stance, self.highest = stance, 0.0
        if stance in ("left", "right"):
            swing = "right_foot" if stance == "left" else "left_foot"
            lowest = float(self.controller.support.foot_corners(swing)[:, 2].min())
            self.highest = max(self.highest, lowest)

    def mean(self) -> float:
        steps = self.heights[2:]  # skip the start-up's steps
        return float(np.mean(steps)) if steps else 0.0


def survives_push(sim: Simulation, settled: SimState, force: tuple[float, float, float],
                  watch_seconds: float = 5.0) -> bool:
    """From `settled`, push the torso for 0.2 s and watch: True if it does not fall."""
    sim.restore(settled)
    sim.push(PUSH_BODY, force, PUSH_SECONDS)
    for _ in range(int(round((PUSH_SECONDS + watch_seconds) * sim.animation_hz))):
        sim.tick()
        if sim.has_fallen():
            return False
    return True


def largest(passes: Callable[[float], bool], low: float, high: float,
            tolerance: float) -> float:
    """The largest value in [low, high] for which `passes` holds, by bisection (`low` if even
    it fails is reported as `low`; `passes` is assumed monotonic)."""
    if not passes(low):
        return low
    if passes(high):
        return high
    while high - low > tolerance:
        middle = 0.5 * (low + high)
        if passes(middle):
            low = middle
        else:
            high = middle
    return low
