"""Local random search of the contact-timed walk over speeds, pushes and slopes.

    python -m motionnet.controllers.tuning.search_walk_speeds OUT.json [--seed N] [--iterations N]
        [--start IN.json] [--log TRIALS.jsonl]

A (1+1) search on one process (the machine is shared): each iteration mutates one to three
numbers of the best parameter set and scores the candidate on short versions of
bench/walk_quality.py's trials:

- speeds: 10 s walks with the desired velocity at 0.5, 1.0 and 1.5 m/s, the achieved speed
  measured over 5..10 s; a fall costs 10, every m/s of error 4, and the speed at 1.0 m/s must
  stay above `--min-speed` (the shipped walk's 30 s distance must not drop);
- pushes: from the 1.0 m/s walk at six moments of its gait (10 s to 10.5 s), 0.2 s torso
  pushes forward (150, 250 N) and sideways (150 N each way); each survived for 4 s adds its
  bonus (1 forward, 0.5 sideways);
- slopes: walks of 10 m (at most 14 s) up and down 3 and 4 degrees: each adds 2 per 10 m
  walked and 2 more for the full 10 m.

It starts from `WalkParameters()` (the shipped walk), or from a set written by an earlier run.

Every trial's numbers go to the log (one JSON line per candidate). The best set is written to
OUT.json after every improvement; put its values into `WalkParameters` and rerun
`python -m motionnet.controllers.walk_network` to ship it.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import time
from typing import Any

import numpy as np

from ...node_tree.graph import Graph
from ...physics.simulation import Simulation
from ..walk_network import WalkParameters, build_walk_network, set_desired_velocity
from ..walk_trials import run_walk, survives_push, walk_simulation
from .search_walk import mutate

SCALARS = {"step_duration": 0.015, "lean": 0.015, "swing_hip_out": 0.015,
           "sagittal_cd": 0.05, "sagittal_cv": 0.05, "coronal_cd": 0.05, "coronal_cv": 0.04,
           "ankle_cd": 0.05, "ankle_cv": 0.05, "swing_stiffness": 0.05, "torso_feedback": 0.05,
           "contact_phase": 0.04, "lean_per_speed": 0.03, "duration_per_speed": 0.02,
           "stance_ankle_stiffness": 0.05}
BOUNDS = {"step_duration": (0.22, 0.6), "swing_stiffness": (0.3, 1.5),
          "contact_phase": (0.25, 0.9), "lean_per_speed": (-0.3, 0.3),
          "duration_per_speed": (-0.3, 0.3), "stance_ankle_stiffness": (0.1, 1.5)}
KNOTS = ("swing_hip", "swing_knee", "swing_ankle", "stance_knee", "stance_ankle")
KNOT_SIGMA = 0.04  # rad
SPEEDS = (0.5, 1.0, 1.5)
# (force, bonus); each is tried at MOMENTS moments of the gait, every MOMENT_STEP s from 10 s
# (a push's outcome depends much on the phase of the step it lands in)
PUSHES = (((150.0, 0.0, 0.0), 1.0), ((250.0, 0.0, 0.0), 1.0), ((0.0, 150.0, 0.0), 0.5),
          ((0.0, -150.0, 0.0), 0.5))
MOMENTS = 6
MOMENT_STEP = 0.1  # s
SLOPES = (3.0, -3.0, 4.0, -4.0)  # degrees, walked until 10 m (at most 14 s)
SLOPE_BONUS = 2.0

# a parameter set as JSON holds it: a float per scalar, a list of [time, value] lists per
# trajectory (Any: the two kinds share one dict, and `json.load` gives no types anyway)
Vector = dict[str, Any]


def to_vector(p: WalkParameters) -> Vector:
    vector: Vector = {name: getattr(p, name) for name in SCALARS}
    for name in KNOTS:
        vector[name] = [list(knot) for knot in getattr(p, name)]
    return vector


def from_vector(vector: Vector, base: WalkParameters) -> WalkParameters:
    changes: dict[str, object] = {}
    for name in SCALARS:
        value = float(vector[name])
        low, high = BOUNDS.get(name, (-math.inf, math.inf))
        changes[name] = float(np.clip(value, low, high))
    for name in KNOTS:
        changes[name] = tuple((float(t), float(v)) for t, v in vector[name])
    return base.replace(**changes)


def speed_trial(graph: Graph, velocity: float) -> tuple[float | None, Simulation]:
    """(achieved speed over 5..10 s or None if it fell, the simulation at 10 s)."""
    sim = walk_simulation(set_desired_velocity(graph, velocity))
    first = run_walk(None, 5.0, sim=sim)
    if first.fell:
        return None, sim
    second = run_walk(None, 5.0, sim=sim)
    return (None if second.fell else second.distance / 5.0), sim


def evaluate(p: WalkParameters, min_speed: float) -> tuple[float, dict]:
    graph = build_walk_network(p)
    summary: dict = {}
    score = 0.0
    achieved = []
    settled_sim: Simulation | None = None
    for velocity in SPEEDS:
        speed, sim = speed_trial(graph, velocity)
        summary[f"v{velocity}"] = None if speed is None else round(speed, 3)
        if speed is None:
            score -= 10.0
        else:
            score -= 4.0 * min(abs(speed - velocity), 1.0)
        achieved.append(speed)
        if velocity == 1.0:
            settled_sim = sim if speed is not None else None
            if speed is not None:
                score -= 10.0 * max(0.0, min_speed - speed)
            else:
                summary["score"] = score - 20.0
                return score - 20.0, summary
    speeds = [speed for speed in achieved if speed is not None]
    if len(speeds) == len(achieved) and all(b > a + 0.1 for a, b in zip(speeds, speeds[1:],
                                                                         strict=False)):
        score += 3.0
    if settled_sim is None:  # set by the 1.0 m/s walk, which returns early if it fell
        raise ValueError(f"SPEEDS must include 1.0 m/s, the walk the pushes start from: {SPEEDS}")
    moments = [settled_sim.snapshot()]
    for _ in range(MOMENTS - 1):
        if run_walk(None, MOMENT_STEP, sim=settled_sim).fell:
            summary["score"] = score - 20.0
            return score - 20.0, summary
        moments.append(settled_sim.snapshot())
    survived = []
    for force, bonus in PUSHES:
        count = 0
        for settled in moments:
            ok = survives_push(settled_sim, settled, force, watch_seconds=4.0)
            count += int(ok)
            score += bonus if ok else 0.0
        survived.append(count)
    summary["pushes"] = survived  # moments survived, per push
    slopes = []
    for degrees in SLOPES:
        trial = run_walk(graph, 14.0, slope_rad=math.radians(degrees), until_distance=10.0)
        slopes.append(round(trial.distance, 1))
        score += SLOPE_BONUS * min(max(trial.distance, 0.0), 10.0) / 10.0
        score += SLOPE_BONUS if trial.distance >= 10.0 and not trial.fell else 0.0
    summary["slopes"] = slopes
    summary["score"] = round(score, 3)
    return score, summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--iterations", type=int, default=100)
    parser.add_argument("--start", help="a parameter set written by an earlier run")
    parser.add_argument("--log", help="append every candidate's trial results here")
    parser.add_argument("--min-speed", type=float, default=1.08,
                        help="m/s, the least speed at the default desired velocity")
    args = parser.parse_args(argv)
    base = WalkParameters()
    best = to_vector(base)
    if args.start:
        with open(args.start, encoding="utf-8") as file:
            best = {**best, **json.load(file)}
    rng = random.Random(args.seed)
    log = open(args.log, "a", encoding="utf-8") if args.log else None  # noqa: SIM115
    best_score, summary = evaluate(from_vector(best, base), args.min_speed)
    print("start", round(best_score, 2), summary, flush=True)
    for iteration in range(args.iterations):
        started = time.perf_counter()
        candidate = mutate(best, rng, SCALARS)
        score, summary = evaluate(from_vector(candidate, base), args.min_speed)
        if log is not None:
            log.write(json.dumps({"iteration": iteration, "summary": summary,
                                  "vector": candidate}) + "\n")
            log.flush()
        if score > best_score:
            best, best_score = candidate, score
            with open(args.out, "w", encoding="utf-8") as file:
                json.dump(best, file, indent=1)
        print(iteration, round(score, 2), summary, "best", round(best_score, 2),
              f"{time.perf_counter() - started:.0f}s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
