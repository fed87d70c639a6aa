"""Local random search over the walk's parameters: distance, step width and a few pushes.

It starts from `WalkParameters()`, today the shipped contact-timed walk, or from `--start`.
This search once tuned the time-periodic walk that the contact-timed walk started from; the
shipped numbers came from `search_walk_speeds.py`, whose score covers speeds, pushes and slopes
(controllers/README.md).

    python -m motionnet.controllers.tuning.search_walk OUT.json [--seed N] [--iterations N] \
        [--start IN.json]

A (1+4) search: each iteration mutates one to three numbers of the best parameter set (knot
values of the trajectories and scalar gains), simulates the four candidates on two processes
and keeps the best. A candidate's score is the distance walked in 12 s on flat ground (capped
at 15 m), minus a penalty while the median step width (left foot minus right foot, sideways)
is below `--min-width`, plus a bonus for each push and slope it survives. Raising
`--min-width` a little at a time (0.02, 0.06, 0.1, ...) is how the time-periodic walk got from
a crossed-feet gait to one with its feet apart. The best set is written to OUT.json after every
improvement; put its values into `WalkParameters` and rerun
`python -m motionnet.controllers.walk_network` to ship it.
"""

from __future__ import annotations

import argparse
import json
import math
import random
from multiprocessing import Pool
from typing import Any

import numpy as np

from ..walk_network import WalkParameters, build_walk_network
from ..walk_trials import PUSH_SECONDS, network_controller, walk_simulation

SCALARS = {"step_duration": 0.01, "lean": 0.015, "start_sway": 0.008, "swing_hip_out": 0.015,
           "sagittal_cd": 0.05, "sagittal_cv": 0.04, "coronal_cd": 0.05, "coronal_cv": 0.04,
           "ankle_cd": 0.05, "ankle_cv": 0.05, "swing_stiffness": 0.05, "torso_feedback": 0.05}
KNOTS = ("swing_hip", "swing_knee", "swing_ankle", "stance_knee", "stance_ankle")
KNOT_SIGMA = 0.04  # rad
TRIALS = ({"push": (7.0, (150.0, 0.0, 0.0))}, {"push": (7.15, (150.0, 0.0, 0.0))},
          {"push": (7.0, (0.0, 80.0, 0.0))}, {"push": (7.15, (0.0, -80.0, 0.0))},
          {"push": (7.0, (-120.0, 0.0, 0.0))}, {"slope": math.radians(1.0)},
          {"slope": -math.radians(1.0)})
WIDTH_PENALTY = 60.0  # score per metre of median step width below the minimum
TRIAL_BONUS = 4.0  # score per push or slope trial survived

# a parameter set as JSON holds it: a float per scalar, a list of [time, value] lists per
# trajectory (Any: the two kinds share one dict, and `json.load` gives no types anyway)
Vector = dict[str, Any]


def to_vector(p: WalkParameters) -> Vector:
    vector: Vector = {name: getattr(p, name) for name in SCALARS}
    for name in KNOTS:
        vector[name] = [list(knot) for knot in getattr(p, name)]
    return vector


def from_vector(vector: Vector) -> WalkParameters:
    changes: dict[str, object] = {name: float(vector[name]) for name in SCALARS}
    changes["step_duration"] = float(np.clip(changes["step_duration"], 0.24, 0.5))
    changes["swing_stiffness"] = float(np.clip(changes["swing_stiffness"], 0.3, 1.5))
    for name in KNOTS:
        changes[name] = tuple((float(t), float(v)) for t, v in vector[name])
    return WalkParameters().replace(**changes)


def mutate(vector: Vector, rng: random.Random, scalars: dict[str, float] = SCALARS) -> Vector:
    """A copy with 1-3 numbers moved: scalars by their sigma in `scalars`, knots by KNOT_SIGMA."""
    child = json.loads(json.dumps(vector))
    for name in rng.sample(list(scalars) + list(KNOTS), rng.randint(1, 3)):
        if name in scalars:
            child[name] += rng.gauss(0.0, scalars[name])
        else:
            knot = child[name][rng.randrange(len(child[name]))]
            knot[1] += rng.gauss(0.0, KNOT_SIGMA)
    return child


def trial(p: WalkParameters, seconds: float,
          push: tuple[float, tuple[float, float, float]] | None = None, slope: float = 0.0
          ) -> tuple[float, bool, list[float]]:
    """Distance, whether it stayed up, and the signed step widths after 3 s."""
    sim = walk_simulation(build_walk_network(p), slope_rad=slope)
    controller = network_controller(sim).controller
    start = sim.com_position()[0]
    last, widths = None, []
    for _ in range(int(seconds * sim.animation_hz)):
        if push is not None and abs(sim.time - push[0]) < 1e-6:
            sim.push("torso", push[1], PUSH_SECONDS)
        sim.tick()
        stance = controller.targets.stance
        if stance != last and sim.time > 3.0:
            widths.append(sim.body_position("left_foot")[1]
                          - sim.body_position("right_foot")[1])
        last = stance
        if sim.has_fallen():
            return sim.com_position()[0] - start, False, widths
    return sim.com_position()[0] - start, True, widths


def evaluate(job: tuple[Vector, float]) -> tuple[float, list]:
    vector, min_width = job
    p = from_vector(vector)
    distance, survived, widths = trial(p, 12.0)
    width = float(np.median(widths)) if len(widths) > 3 else -0.3
    total = (min(distance, 15.0) if survived else 0.3 * distance - 5.0)
    total -= WIDTH_PENALTY * max(0.0, min_width - width)
    summary: list = [round(distance, 1) if survived else "fell", round(width, 3)]
    if survived and distance > 5.0:
        for options in TRIALS:
            stayed = trial(p, 10.0, **options)[1]
            total += TRIAL_BONUS if stayed else 0.0
            summary.append(int(stayed))
    return total, summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--iterations", type=int, default=40)
    parser.add_argument("--start", help="a parameter set written by an earlier run")
    parser.add_argument("--min-width", type=float, default=0.12, help="m, step width floor")
    args = parser.parse_args(argv)
    best = to_vector(WalkParameters())
    if args.start:
        with open(args.start, encoding="utf-8") as file:
            best = json.load(file)
    rng = random.Random(args.seed)
    with Pool(2) as pool:
        best_score = pool.apply(evaluate, ((best, args.min_width),))
        print("start", best_score, flush=True)
        for iteration in range(args.iterations):
            candidates = [mutate(best, rng) for _ in range(4)]
            results = pool.map(evaluate, [(c, args.min_width) for c in candidates])
            index = int(np.argmax([score for score, _ in results]))
            if results[index][0] > best_score[0]:
                best, best_score = candidates[index], results[index]
                with open(args.out, "w", encoding="utf-8") as file:
                    json.dump(best, file, indent=1)
            print(iteration, [round(score, 1) for score, _ in results], "best",
                  round(best_score[0], 2), best_score[1], flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
