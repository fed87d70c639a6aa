"""How well the shipped walk (`controllers/walk.json`) walks: `name: value` lines.

- `walk_distance_m`, `falls`, `walk_speed_mps`: 30 s on flat ground from the standing start
  (distance along x; the speed over the last 20 s).
- `speed_at_desired_<v>_mps`: the speed over 5..20 s with the exposed desired velocity set to
  0.5, 1.0 and 1.5 m/s, and `speed_monotonic` (1 if they increase).
- `max_push_<direction>_N`: the largest 0.2 s torso push survived (no fall in the 5 s after),
  by bisection to 5 N, applied while walking at t = 10 s. Lateral is the smaller of left and
  right.
- `max_slope_up_deg`, `max_slope_down_deg`: the steepest ground walked 10 m without falling
  (bisection to 0.25 degrees; a fall is the pelvis low above the ground under it, see
  `controllers.walk_trials.has_fallen`).
- `walk_distance_scaled_<s>_m`: 30 s with the same JSON on the humanoid scaled by 0.7 and 1.3
  (the 0.7 character is simulated at 2400 Hz: see `controllers.walk_trials.physics_hz`).
- `deterministic`: 1 if two 10 s runs give the same physics state to the bit at every tick.

`--quick` prints only the first three lines.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from motionnet.controllers.walk_network import WALK_JSON, set_desired_velocity  # noqa: E402
from motionnet.controllers.walk_trials import (  # noqa: E402
    largest,
    run_walk,
    survives_push,
    walk_simulation,
)
from motionnet.node_tree.graph import Graph  # noqa: E402
from motionnet.node_tree.json_format import load  # noqa: E402
from motionnet.physics.humanoid import default_humanoid  # noqa: E402
from motionnet.physics.simulation import Simulation  # noqa: E402

WALK_SECONDS = 30.0
PUSH_TIME = 10.0
PUSHES = {"forward": (1.0, 0.0, 0.0), "backward": (-1.0, 0.0, 0.0),
          "left": (0.0, 1.0, 0.0), "right": (0.0, -1.0, 0.0)}


def walk(graph: Graph) -> None:
    sim = walk_simulation(graph)
    first = run_walk(graph, 10.0, sim=sim)
    rest = run_walk(graph, WALK_SECONDS - 10.0, sim=sim) if not first.fell else first
    distance = first.distance + (rest.distance if rest is not first else 0.0)
    fell = first.fell or rest.fell
    speed = 0.0 if fell else rest.distance / (WALK_SECONDS - 10.0)
    print(f"walk_distance_m: {distance:.2f}")
    print(f"falls: {int(fell)}")
    print(f"walk_speed_mps: {speed:.3f}", flush=True)


def _walked(graph: Graph, seconds: float) -> Simulation:
    sim = walk_simulation(graph)
    run_walk(graph, seconds, sim=sim)
    return sim


def speeds(graph: Graph) -> None:
    achieved = []
    for desired in (0.5, 1.0, 1.5):
        sim = _walked(set_desired_velocity(graph, desired), 5.0)
        trial = run_walk(None, 15.0, sim=sim)  # sim runs the sped copy of graph
        speed = trial.distance / 15.0 if not trial.fell else float("nan")
        achieved.append(speed)
        print(f"speed_at_desired_{desired:.1f}_mps: {speed:.3f}", flush=True)
    ordered = all(b > a for a, b in zip(achieved, achieved[1:], strict=False))
    print(f"speed_monotonic: {int(ordered)}")


def pushes(graph: Graph) -> None:
    sim = _walked(graph, PUSH_TIME)
    settled = sim.snapshot()
    found = {}
    for name, direction in PUSHES.items():
        def passes(force: float, direction=direction) -> bool:
            return survives_push(sim, settled, tuple(force * np.asarray(direction)))

        found[name] = largest(passes, 0.0, 800.0, 5.0)
        if name in ("forward", "backward"):
            print(f"max_push_{name}_N: {found[name]:.0f}", flush=True)
    print(f"max_push_left_N: {found['left']:.0f}")
    print(f"max_push_right_N: {found['right']:.0f}")
    print(f"max_push_lateral_N: {min(found['left'], found['right']):.0f}", flush=True)


def slopes(graph: Graph) -> None:
    for name, sign in (("up", 1.0), ("down", -1.0)):
        def passes(degrees: float, sign=sign) -> bool:
            trial = run_walk(graph, 40.0, slope_rad=sign * math.radians(degrees),
                             until_distance=10.0)
            return not trial.fell and trial.distance >= 10.0

        print(f"max_slope_{name}_deg: {largest(passes, 0.0, 12.0, 0.25):.2f}", flush=True)


def morphology(graph: Graph) -> None:
    for scale in (0.7, 1.3):
        trial = run_walk(graph, WALK_SECONDS, character=default_humanoid().scaled(scale))
        print(f"walk_distance_scaled_{scale}_m: {trial.distance:.2f}", flush=True)


def determinism(graph: Graph) -> None:
    first = run_walk(graph, 10.0, record=True).states
    second = run_walk(graph, 10.0, record=True).states
    same = len(first) == len(second) and all(
        a.tobytes() == b.tobytes() for a, b in zip(first, second, strict=True))
    print(f"deterministic: {int(same)}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="only the 30 s walk")
    parser.add_argument("--controller", type=Path, default=WALK_JSON)
    args = parser.parse_args(argv)
    graph = load(args.controller)
    started = time.perf_counter()
    walk(graph)
    if not args.quick:
        speeds(graph)
        pushes(graph)
        slopes(graph)
        morphology(graph)
        determinism(graph)
    print(f"bench_seconds: {time.perf_counter() - started:.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
