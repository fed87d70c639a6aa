"""Local random search for a jump whose distance the crouch lean sets (how the numbers were found).

The sampling search of thesis 4.2 interpolates successes, so it needs a jump that lands and
stands for every crouch lean in a range, with a distance that grows with the lean, not one
that works for exact numbers only. `python -m controllers.tuning.search_jump_range [--rounds N]
[--seed S]` perturbs the landing and flight numbers of the best parameters so far and keeps a
change when the score rises. The score of a candidate is, over the crouch leans of LEANS: the
share that land balanced and stand for HOLD s, plus the share of neighbouring pairs whose
distances rise with the lean. Prints the best parameters as a `JumpParameters().replace(...)`.
"""

from __future__ import annotations

import argparse
import dataclasses
import random

import numpy as np

from controllers.jump_network import JumpParameters, build_jump_network
from controllers.jump_trials import run_jump

LEANS = tuple(np.round(np.linspace(0.30, 0.60, 13), 4))  # rad, the crouch leans scored
HOLD = 3.5  # s after landing it must stand
# what the landing and the flight are free to change (rad, or s for the times); the push is not
TUNED = {"flight_hip": 0.05, "flight_hip_cv": 0.05, "landing_hip": 0.08, "landing_knee": 0.08,
         "landing_ankle": 0.05, "landing_lean": 0.05, "landing_shoulder": 0.1,
         "landing_stiffness": 0.08, "landing_toe_heel_ratio": 0.05, "settle_time": 0.1,
         "rise_time": 0.15, "tuck_hip": 0.05, "tuck_knee": 0.05, "tuck_ankle": 0.05}


def trials(p: JumpParameters) -> list:
    return [run_jump(build_jump_network(p.replace(crouch_lean=float(lean))), seconds=6.0,
                     hold=HOLD) for lean in LEANS]


def score(p: JumpParameters) -> tuple[float, list]:
    runs = trials(p)
    stood = [t.landed_balanced and not t.fell for t in runs]
    rising = [b.distance > a.distance for a, b in zip(runs, runs[1:], strict=False)]
    return float(np.mean(stood)) + 0.5 * float(np.mean(rising)), runs


def perturb(p: JumpParameters, rng: random.Random) -> JumpParameters:
    changes = {name: round(getattr(p, name) + rng.gauss(0.0, TUNED[name]), 4)
               for name in rng.sample(sorted(TUNED), rng.randint(1, 3))}
    for name in ("landing_toe_heel_ratio",):
        if name in changes:
            changes[name] = min(max(changes[name], 0.1), 0.9)
    for name in ("settle_time", "rise_time", "landing_stiffness"):
        if name in changes:
            changes[name] = max(changes[name], 0.2)
    return p.replace(**changes)


def report(runs: list) -> str:
    return " ".join(f"{t.distance:.2f}{'' if t.landed_balanced and not t.fell else 'x'}"
                    for t in runs)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=120)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    best = JumpParameters()
    best_score, runs = score(best)
    print(f"start {best_score:.3f}: {report(runs)}", flush=True)
    for index in range(args.rounds):
        candidate = perturb(best, rng)
        value, runs = score(candidate)
        if value > best_score:
            best, best_score = candidate, value
            print(f"{index}: {value:.3f}: {report(runs)}", flush=True)
            changed = {f.name: getattr(best, f.name) for f in dataclasses.fields(best)
                       if getattr(best, f.name) != getattr(JumpParameters(), f.name)}
            print(f"  JumpParameters().replace(**{changed!r})", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
