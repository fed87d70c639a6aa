"""Search quality and speed of the sampling search (thesis 4.2). Prints `name: value` lines.

Problem: `controllers/jump_search_spec.json` by default, the shipped jump with the jump distance
(the COM's forward travel) as the objective; `--spec controllers/search_demo_spec.json` is the
small foot-lift problem. rbf_hit_rate: after the spec's budget of rollouts, the share of 50
held-out random objectives in the spec's range met within its tolerance (and its cost limit,
without a fall) by the interpolated parameters at the first try, with no further sampling.
Throughput is measured on rollouts of random parameters within the spec's bounds; the cluster
check runs the small foot-lift spec on a local Dask cluster and on local processes.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from motionnet.physics.search import load_spec, run_search  # noqa: E402
from motionnet.physics.search.executors import dask_available, local_executor  # noqa: E402
from motionnet.physics.search.rollout import RolloutTask, run_rollout  # noqa: E402

HELD_OUT = 50
SPEED_ROLLOUTS = 16


def tasks(spec, vectors) -> list[RolloutTask]:
    return [RolloutTask(i, spec.controller_text, tuple(map(float, v)), spec.rollout_seconds,
                        spec.objective_names, spec.cost_name, spec.network_texts)
            for i, v in enumerate(vectors)]


def throughput(spec, workers: int) -> float:
    rng = np.random.default_rng(0)
    low = [p.low for p in spec.parameters]
    high = [p.high for p in spec.parameters]
    vectors = rng.uniform(low, high, size=(SPEED_ROLLOUTS, len(low)))
    with local_executor(workers) as executor:
        list(executor.map(run_rollout, tasks(spec, vectors[:workers])))  # warm the workers
        start = time.perf_counter()
        list(executor.map(run_rollout, tasks(spec, vectors)))
        return SPEED_ROLLOUTS / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", type=Path, default=ROOT / "controllers" / "jump_search_spec.json")
    args = parser.parse_args(argv)
    spec = load_spec(args.spec)
    print(f"problem: {args.spec.name}")
    print(f"objective: {spec.objective_names[0]} in {list(spec.objective_range[0])} m, "
          f"tolerance {spec.tolerance} m, cost at most {spec.max_cost}")
    with tempfile.TemporaryDirectory() as folder, local_executor(2) as executor:
        start = time.perf_counter()
        result = run_search(spec, Path(folder) / "archive.jsonl", executor=executor)
        print(f"budget_rollouts: {spec.budget}")
        print(f"search_seconds: {time.perf_counter() - start:.1f}")
        print(f"successes: {len(result.successes())}")
        exported = result.parameterised()
        low, high = spec.objective_range[0]
        targets = np.random.default_rng(12345).uniform(low, high, HELD_OUT)
        vectors = [exported.parameters_for(t) for t in targets]
        outcomes = list(executor.map(run_rollout, tasks(spec, vectors)))
        hits = [not o.fallen and o.cost <= spec.max_cost
                and abs(o.objective[0] - t) <= spec.tolerance
                for o, t in zip(outcomes, targets, strict=True)]
        print(f"rbf_falls: {sum(o.fallen for o in outcomes)}")
        errors = [abs(o.objective[0] - t) for o, t in zip(outcomes, targets, strict=True)]
        print(f"rbf_hit_rate: {np.mean(hits):.2f}")
        print(f"rbf_median_error_m: {np.median(errors):.4f}")
    one = throughput(spec, 1)
    two = throughput(spec, 2)
    print(f"rollouts_per_s_1_worker: {one:.2f}")
    print(f"rollouts_per_s_2_workers: {two:.2f}")
    print(f"parallel_efficiency: {two / (2 * one):.2f}")
    if not dask_available():
        print("cluster_matches_local: skipped (dask[distributed] not installed)")
        return
    from dask.distributed import LocalCluster

    small = load_spec(ROOT / "controllers" / "search_demo_spec.json")
    with tempfile.TemporaryDirectory() as folder:
        local = run_search(small, Path(folder) / "local.jsonl", workers=2, budget=8)
        with LocalCluster(processes=True, n_workers=2, threads_per_worker=1,
                          dashboard_address=None) as cluster:
            remote = run_search(small, Path(folder) / "cluster.jsonl",
                                address=cluster.scheduler_address, budget=8)
    matches = len(local.records) == len(remote.records) and all(
        a.same_outcome(b) for a, b in zip(local.records, remote.records, strict=True))
    print(f"cluster_matches_local: {str(matches).lower()}")


if __name__ == "__main__":
    main()
