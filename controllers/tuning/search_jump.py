"""Local random search over the jump's parameters (how the shipped numbers were found).

`python -m motionnet.controllers.tuning.search_jump [--rounds N] [--seed S] [--jitters J]`
perturbs the best parameters so far, a few fields at a time, and keeps a change when the score
rises. A jump that lands balanced, has a real flight (MIN_HEIGHT, MIN_FLIGHT) and stands for
HOLD s scores 2 plus its distance (capped at TARGET); a fall scores how long it stood after
landing. With `--jitters J` a candidate's score is the mean over it and J copies with small
random changes, so the jump found also works for numbers near it (what an animator editing it,
and the RBF search, need). Prints the best parameters as a `JumpParameters().replace(...)` call."""

from __future__ import annotations

import argparse
import dataclasses
import random

from ..jump_network import JumpParameters, build_jump_network
from ..jump_trials import JumpTrial, run_jump

STEPS = {"crouch_end": 0.05, "take_off": 0.03, "tuck": 0.05, "crouch_start": 0.05}
FIXED = {"landing_force", "elbow"}
HOLD = 8.0  # s after landing it must stand
TARGET = 0.8  # m: longer jumps score no higher
MIN_HEIGHT = 0.05  # m of COM rise, and s of flight, for a jump that is not a shuffle
MIN_FLIGHT = 0.2


def score(p: JumpParameters) -> tuple[float, JumpTrial]:
    trial = run_jump(build_jump_network(p), seconds=12.0, hold=HOLD)
    if trial.landed_balanced and trial.height >= MIN_HEIGHT and trial.flight_time >= MIN_FLIGHT:
        return 2.0 + min(trial.distance, TARGET), trial
    standing = 0.0 if trial.landing != trial.landing else trial.time - trial.landing
    return min(standing, HOLD) / HOLD + 0.2 * min(trial.distance, TARGET), trial


def robust_score(p: JumpParameters, jitters: list[dict]) -> tuple[float, JumpTrial]:
    """The mean score of `p` and of `p` with each small jitter added: a jump that only works
    for exact numbers is worth little to an animator who edits them, or to the RBF search."""
    value, trial = score(p)
    values = [value] + [score(p.replace(**{k: getattr(p, k) + d for k, d in j.items()}))[0]
                        for j in jitters]
    return sum(values) / len(values), trial


def jitters(count: int, size: float, seed: int) -> list[dict]:
    rng = random.Random(seed)
    names = [f.name for f in dataclasses.fields(JumpParameters) if f.name not in FIXED
             and f.name not in STEPS]
    return [{name: rng.gauss(0.0, size) for name in rng.sample(names, 6)} for _ in range(count)]


def perturb(p: JumpParameters, rng: random.Random, scale: float) -> JumpParameters:
    names = [f.name for f in dataclasses.fields(p) if f.name not in FIXED]
    changes = {}
    for name in rng.sample(names, rng.randint(1, 4)):
        step = STEPS.get(name, 0.15) * scale
        changes[name] = round(getattr(p, name) + rng.gauss(0.0, step), 4)
    if not (changes.get("crouch_start", p.crouch_start) < changes.get("crouch_end", p.crouch_end)
            < changes.get("take_off", p.take_off) < changes.get("tuck", p.tuck)):
        return p
    return p.replace(**changes)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--jitters", type=int, default=3,
                        help="jittered copies each candidate is also scored on (0: none)")
    parser.add_argument("--jitter-size", type=float, default=0.05, help="rad, their size")
    args = parser.parse_args(argv)
    rng = random.Random(args.seed)
    shakes = jitters(args.jitters, args.jitter_size, args.seed)
    best = JumpParameters()
    best_score, trial = robust_score(best, shakes)
    print(f"start {best_score:.3f} distance {trial.distance:.3f}", flush=True)
    for index in range(args.rounds):
        candidate = perturb(best, rng, 1.0 if best_score < 2.0 else 0.5)
        if candidate == best:
            continue
        value, trial = robust_score(candidate, shakes)
        if value > best_score:
            best, best_score = candidate, value
            print(f"{index}: {value:.3f} distance {trial.distance:.3f} height "
                  f"{trial.height:.3f} balanced {trial.landed_balanced}", flush=True)
    changed = {f.name: getattr(best, f.name) for f in dataclasses.fields(best)
               if getattr(best, f.name) != getattr(JumpParameters(), f.name)}
    print(f"JumpParameters().replace(**{changed!r})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
