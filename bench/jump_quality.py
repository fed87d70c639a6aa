"""How well the shipped jump and balance-and-reach controllers do: `name: value` lines.

- `jump_distance_m`: how far the feet moved forward, landed to start (mean of both feet).
- `jump_height_m`: the COM's highest rise in flight above its standing height.
- `jump_flight_s`: time with neither foot on the ground.
- `jump_landed_balanced`: 1 if it did not fall and its COM was over the support polygon 2 s
  after landing; `jump_stands_s`: how long after landing it stood (watched for 8 s).
- `jump_deterministic`: 1 if two runs give the same physics state to the bit at every tick.
- `reach_error_m`: the balance-and-reach controller's largest error over its five targets
  (mean hand-target distance over the last 0.5 s of each), `reach_mean_error_m`, and
  `reach_one_foot_s`, the longest time on the left foot alone.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from motionnet.controllers.jump_network import JUMP_JSON  # noqa: E402
from motionnet.controllers.jump_trials import run_jump  # noqa: E402
from motionnet.controllers.reach_network import REACH_JSON  # noqa: E402
from motionnet.controllers.reach_trials import run_reach  # noqa: E402
from motionnet.node_tree.json_format import load  # noqa: E402

WATCH_AFTER_LANDING = 8.0


def jump(path: Path) -> None:
    graph = load(path)
    trial = run_jump(graph, seconds=14.0, hold=WATCH_AFTER_LANDING, record=True)
    stood = 0.0 if trial.landing != trial.landing else trial.time - trial.landing
    print(f"jump_distance_m: {trial.distance:.3f}")
    print(f"jump_height_m: {trial.height:.3f}")
    print(f"jump_flight_s: {trial.flight_time:.3f}")
    print(f"jump_landed_balanced: {int(trial.landed_balanced)}")
    print(f"jump_stands_s: {stood:.2f}", flush=True)
    again = run_jump(graph, seconds=14.0, hold=WATCH_AFTER_LANDING, record=True)
    same = len(trial.states) == len(again.states) and all(
        a.tobytes() == b.tobytes() for a, b in zip(trial.states, again.states, strict=True))
    print(f"jump_deterministic: {int(same)}", flush=True)


def reach(path: Path) -> None:
    trial = run_reach(load(path))
    print(f"reach_error_m: {max(trial.errors):.4f}")
    print(f"reach_mean_error_m: {sum(trial.errors) / len(trial.errors):.4f}")
    print(f"reach_fell: {int(trial.fell)}")
    print(f"reach_one_foot_s: {trial.one_foot_seconds:.2f}", flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jump", type=Path, default=JUMP_JSON)
    parser.add_argument("--reach", type=Path, default=REACH_JSON)
    args = parser.parse_args(argv)
    started = time.perf_counter()
    jump(args.jump)
    reach(args.reach)
    print(f"bench_seconds: {time.perf_counter() - started:.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
