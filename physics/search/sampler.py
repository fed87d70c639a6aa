"""The search of thesis section 4.2: discovery by growing bounds, then RBF-seeded rounds.

Deterministic for a seed whatever runs the rollouts: rollouts are planned in fixed-size
batches from the archive as it stood before the batch, every random draw comes from a
generator seeded by (spec seed, rollout index), and outcomes are applied in index order.
The search state (bounds, failure count, phase) is a function of the archive, so a resumed
search replays the archive and carries on exactly where it stopped.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np

from ...node_tree.errors import FormatError
from ...node_tree.json_format import loads
from .archive import Archive, RolloutRecord, lock_archive
from .executors import executor_for
from .rbf import ParameterisedController, interpolate
from .rollout import RolloutOutcome, RolloutTask, run_rollout
from .spec import SearchSpec

DISCOVER, ROUND = "discover", "round"


class SearchCancelled(Exception):  # noqa: N818 - a request, not an error
    """Raised by a progress callback to stop the search; the archive keeps every rollout."""


@dataclass(frozen=True)
class Progress:
    """What a progress line or a Blender status bar shows."""

    rollouts: int
    budget: int
    successes: int
    phase: str
    bounds: tuple[tuple[float, float], ...]
    hits: int = 0

    def line(self) -> str:
        bounds = " ".join(f"[{low:.3g}, {high:.3g}]" for low, high in self.bounds)
        return (f"rollouts {self.rollouts}/{self.budget}  successes {self.successes}  "
                f"round hits {self.hits}  phase {self.phase}  bounds {bounds}")


@dataclass
class SearchResult:
    spec: SearchSpec
    records: list[RolloutRecord]
    bounds: tuple[tuple[float, float], ...]
    cancelled: bool = False
    executed: int = 0  # rollouts simulated in this call (not replayed from the archive)

    def successes(self) -> list[RolloutRecord]:
        return [r for r in self.records if r.success]

    def parameterised(self) -> ParameterisedController:
        return parameterised_controller(self.spec, self.records)


@dataclass
class _State:
    bounds: list[list[float]]
    failures: int = 0
    successes: list[RolloutRecord] = field(default_factory=list)
    hits: int = 0


@dataclass(frozen=True)
class _Plan:
    index: int
    phase: str
    parameters: tuple[float, ...]
    target: tuple[float, ...] | None = None
    interpolated: bool = False


def _rng(seed: int, index: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([seed, index, stream])


def _limits(spec: SearchSpec) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([p.limit_low for p in spec.parameters]),
            np.array([p.limit_high for p in spec.parameters]))


def _plan_batch(spec: SearchSpec, state: _State, first: int, size: int) -> list[_Plan]:
    low, high = np.array(state.bounds).T
    limit_low, limit_high = _limits(spec)
    if len(state.successes) < spec.successes_to_start_rounds:
        return [_Plan(i, DISCOVER,
                      tuple(float(v) for v in _rng(spec.seed, i, 0).uniform(low, high)))
                for i in range(first, first + size)]
    ranges = np.array(spec.objective_range)
    target = _rng(spec.seed, first, 1).uniform(ranges[:, 0], ranges[:, 1])
    start = interpolate([r.objective for r in state.successes],
                        [r.parameters for r in state.successes], target, spec.k, spec.kernel,
                        ranges[:, 1] - ranges[:, 0], spec.smoothing)
    start = np.clip(start, limit_low, limit_high)
    plans = [_Plan(first, ROUND, tuple(float(v) for v in start),
                   tuple(float(v) for v in target), True)]
    spread = spec.round_spread * (high - low)
    for i in range(first + 1, first + size):
        vector = np.clip(start + _rng(spec.seed, i, 2).normal(0.0, spread), limit_low, limit_high)
        plans.append(_Plan(i, ROUND, tuple(float(v) for v in vector),
                           tuple(float(v) for v in target)))
    return plans


def _pairs(bounds: list[list[float]]) -> tuple[tuple[float, float], ...]:
    """The search bounds as tuples (each a [low, high] list)."""
    return cast("tuple[tuple[float, float], ...]", tuple(tuple(b) for b in bounds))


def _in_range(spec: SearchSpec, objective: Sequence[float]) -> bool:
    return all(low - spec.tolerance <= v <= high + spec.tolerance
               for v, (low, high) in zip(objective, spec.objective_range, strict=True))


def _record(spec: SearchSpec, state: _State, plan: _Plan, outcome: RolloutOutcome) -> RolloutRecord:
    success = (not outcome.fallen and outcome.cost <= spec.max_cost
               and _in_range(spec, outcome.objective))
    hit = bool(success and plan.target is not None and math.dist(outcome.objective, plan.target)
               <= spec.tolerance)
    return RolloutRecord(index=plan.index, phase=plan.phase, parameters=plan.parameters,
                         objective=outcome.objective, cost=outcome.cost, fallen=outcome.fallen,
                         success=success, target=plan.target, hit=hit,
                         interpolated=plan.interpolated,
                         bounds=_pairs(state.bounds),
                         descriptors=outcome.descriptors | ({"error": outcome.error}
                                                            if outcome.error else {}))


def _apply(spec: SearchSpec, state: _State, record: RolloutRecord) -> None:
    """The thesis's rule: n failures in a row widen the bounds and sampling restarts."""
    if record.success:
        state.successes.append(record)
        state.failures = 0
        state.hits += record.hit
        return
    if record.phase != DISCOVER:
        return
    state.failures += 1
    if state.failures >= spec.tries_before_growth:
        state.failures = 0
        for bound, parameter in zip(state.bounds, spec.parameters, strict=True):
            width = bound[1] - bound[0]
            bound[0] = max(parameter.limit_low, bound[0] - spec.growth * width)
            bound[1] = min(parameter.limit_high, bound[1] + spec.growth * width)


def run_search(spec: SearchSpec, archive_path: str | Path, *, resume: bool = False,
               workers: int | None = None, address: str | None = None,
               executor: Executor | None = None, budget: int | None = None,
               progress: Callable[[Progress], bool | None] | None = None) -> SearchResult:
    """Run (or resume) the search until the budget; returns every rollout in order.

    `progress` is called after every batch; returning False or raising SearchCancelled stops
    the search cleanly (finished rollouts are already on disk). `executor` overrides
    `workers`/`address`; `budget` overrides the spec's (to stop early, then resume). The
    archive is locked for the run: a second search on it raises ArchiveInUseError.
    """
    with lock_archive(archive_path):  # ArchiveInUseError while another search writes it
        archive = Archive(archive_path, spec.fingerprint(), resume=resume)
        if executor is None:
            with executor_for(workers, address) as owned:
                return _search(spec, archive, owned, budget or spec.budget, progress)
        return _search(spec, archive, executor, budget or spec.budget, progress)


def _search(spec: SearchSpec, archive: Archive, executor: Executor, budget: int,
            progress: Callable[[Progress], bool | None] | None) -> SearchResult:
    state = _State(bounds=[[p.low, p.high] for p in spec.parameters])
    known = list(archive.records)
    archive.records = []  # re-appended as the replay passes them
    index, executed, cancelled = 0, 0, False
    while index < budget:
        plans = _plan_batch(spec, state, index, min(spec.batch, budget - index))
        futures = {}
        for plan in plans:
            if plan.index >= len(known):
                task = RolloutTask(plan.index, spec.controller_text, plan.parameters,
                                   spec.rollout_seconds, spec.objective_names, spec.cost_name,
                                   spec.network_texts)
                futures[plan.index] = executor.submit(run_rollout, task)
        for plan in plans:
            if plan.index < len(known):
                record = known[plan.index]
                if len(record.parameters) != len(plan.parameters) or not np.allclose(
                        record.parameters, plan.parameters, rtol=1e-12, atol=1e-12):
                    raise FormatError(f"{archive.path}:{plan.index + 2}.parameters",
                                      "the archive does not replay under this spec and seed")
                archive.records.append(record)
            else:
                record = _record(spec, state, plan, futures[plan.index].result())
                archive.append(record)
                executed += 1
            _apply(spec, state, record)
        index += len(plans)
        if progress is not None and index > len(known):
            report = Progress(index, budget, len(state.successes),
                              DISCOVER if len(state.successes) < spec.successes_to_start_rounds
                              else ROUND, _pairs(state.bounds), state.hits)
            try:
                if progress(report) is False:
                    cancelled = True
            except SearchCancelled:
                cancelled = True
            if cancelled:
                break
    return SearchResult(spec, list(archive.records), _pairs(state.bounds),
                        cancelled, executed)


def parameterised_controller(spec: SearchSpec,
                             records: Iterable[RolloutRecord]) -> ParameterisedController:
    """The export: the controller plus every success, interpolated by `parameters_for`."""
    from ...node_tree.json_format import graph_to_dict

    parameters = []
    for p in spec.parameters:
        entry = {"node": p.node, "path": p.path, "low": p.low, "high": p.high}
        entry |= {name: value for name, value in (("limit_low", p.limit_low),
                                                   ("limit_high", p.limit_high))
                  if math.isfinite(value)}
        parameters.append(entry)
    return ParameterisedController(
        controller=graph_to_dict(loads(spec.controller_text)), parameters=tuple(parameters),
        objective_names=spec.objective_names, objective_range=spec.objective_range,
        examples=tuple((r.objective, r.parameters) for r in records if r.success),
        k=spec.k, kernel=spec.kernel, smoothing=spec.smoothing)
