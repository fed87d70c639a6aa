"""Local random search for a jump whose distance the crouch lean sets (how the numbers were found).

The sampling search of thesis 4.2 interpolates successes, so it needs a jump that lands and
stands for every crouch lean in a range, with a distance that grows with the lean, not one that
works for exact numbers only. `python -m motionnet.controllers.tuning.search_jump_range
[--rounds N] [--seed S]` perturbs the landing and flight numbers of the best parameters so far
and keeps a change when the score rises. A candidate runs, for each crouch lean of LEANS (the
search spec's lean limits), once as it is and JITTERS times with the numbers the search spec
holds moved by up to +-HELD (the search's own spread; fixed draws, so candidates meet the same
ones), each for ROLLOUT s as a search rollout does. Its score is the share that land balanced
and stand to the end, plus half of each of: the share of neighbouring leans whose distances
rise, the feet-distance range over the leans (1 at WIDTH m), and the distance at the shipped
lean (1 at FAR m). Prints the best parameters as a `JumpParameters().replace(...)`. The numbers
of 2026-12-14 came from 70 rounds with seed 3 from the earlier ones (best at round 33); the
shipped crouch lean was then set to 0.58."""

from __future__ import annotations

import argparse
import dataclasses
import random
from multiprocessing import Pool
from multiprocessing.pool import Pool as ProcessPool

import numpy as np

from ..jump_network import HELD, JumpParameters, build_jump_network
from ..jump_trials import run_jump

LEANS = tuple(np.round(np.linspace(0.36, 0.62, 13), 4))  # rad, the crouch leans scored
JITTERS = 2  # perturbed copies per lean
ROLLOUT = 5.0  # s, as the search spec's rollouts
WIDTH = 0.40  # m of feet-distance range that scores full
FAR = 0.60  # m at the shipped lean that scores full
# the JumpParameters fields behind the search spec's held numbers (jump_network.EXPOSED)
HELD_FIELDS = ("crouch_hip", "push_hip", "flight_hip", "flight_hip_cv", "crouch_knee",
               "tuck_knee", "push_ankle", "push_lean", "push_shoulder", "push_stiffness",
               "landing_knee", "landing_hip")
JITTER = np.random.default_rng(7).uniform(-HELD, HELD, (len(LEANS), JITTERS, len(HELD_FIELDS)))
# what the landing and the flight are free to change (rad, or s for the times); the push is not
TUNED = {"flight_hip": 0.05, "flight_hip_cv": 0.05, "landing_hip": 0.08, "landing_knee": 0.08,
         "landing_ankle": 0.05, "landing_lean": 0.05, "landing_shoulder": 0.1,
         "landing_stiffness": 0.08, "landing_toe_heel_ratio": 0.05, "settle_time": 0.1,
         "rise_time": 0.15, "tuck_hip": 0.05, "tuck_knee": 0.05, "tuck_ankle": 0.05}


def trial(job: tuple) -> tuple[bool, float]:
    """(stood to the end, feet distance) of `p` at `lean`, its held numbers moved by `jitter`."""
    p, lean, jitter = job
    changes = {"crouch_lean": float(lean)}
    if jitter is not None:
        changes |= {name: getattr(p, name) + float(d)
                    for name, d in zip(HELD_FIELDS, jitter, strict=True)}
    t = run_jump(build_jump_network(p.replace(**changes)), seconds=ROLLOUT, hold=ROLLOUT)
    return t.landed_balanced and not t.fell, t.distance


def score(pool: ProcessPool, p: JumpParameters, shipped_lean: float) -> tuple[float, list]:
    jobs = [(p, shipped_lean, None)]
    for k, lean in enumerate(LEANS):
        jobs += [(p, lean, None)] + [(p, lean, JITTER[k, j]) for j in range(JITTERS)]
    (shipped_stood, shipped), *runs = pool.map(trial, jobs)
    exact = runs[::JITTERS + 1]
    stood = [s for s, _ in runs] + [shipped_stood]
    rising = [b[1] > a[1] for a, b in zip(exact, exact[1:], strict=False)]
    width = min(1.0, (exact[-1][1] - exact[0][1]) / WIDTH)
    return (float(np.mean(stood)) + 0.5 * float(np.mean(rising)) + 0.5 * width
            + 0.5 * min(1.0, shipped / FAR)), exact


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
    return " ".join(f"{distance:.2f}{'' if stood else 'x'}" for stood, distance in runs)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=70)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--shipped-lean", type=float, default=JumpParameters().crouch_lean)
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    best = JumpParameters()
    with Pool(2) as pool:
        best_score, runs = score(pool, best, args.shipped_lean)
        print(f"start {best_score:.3f}: {report(runs)}", flush=True)
        for index in range(args.rounds):
            candidate = perturb(best, rng)
            value, runs = score(pool, candidate, args.shipped_lean)
            if value > best_score:
                best, best_score = candidate, value
                print(f"{index}: {value:.3f}: {report(runs)}", flush=True)
                changed = {f.name: getattr(best, f.name) for f in dataclasses.fields(best)
                           if getattr(best, f.name) != getattr(JumpParameters(), f.name)}
                print(f"  JumpParameters().replace(**{changed!r})", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
