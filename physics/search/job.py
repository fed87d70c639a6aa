"""One run of the search as the Blender operator, both command lines and the tests drive it.

`SearchJob` runs `run_search` with rollouts in spawned worker processes (or on a Dask cluster),
records the latest progress and stops after the running batch when cancelled; every finished
rollout is already fsync'd in the archive, so a cancelled search resumes where it stopped. It
runs in the caller's thread (the command lines, a headless operator) or on its own (the modal
operator polls it). Importing this module is cheap: the search itself loads when a job runs.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .sampler import Progress, SearchResult
    from .spec import SearchSpec


# -- where a search keeps its files ---------------------------------------------------------
@dataclass(frozen=True)
class SearchPaths:
    """One search's files: the archive, the parameterised export, the plot, the controller.

    `in_folder` is the layout of the Blender panel and `--archive DIR`; `beside_spec` the
    default of `python -m motionnet.physics.search` (SPEC.archive.jsonl,
    SPEC.parameterised.json, ...).
    """

    archive: Path
    parameterised: Path
    plot: Path
    controller: Path

    @classmethod
    def in_folder(cls, folder: str | Path) -> SearchPaths:
        folder = Path(folder)
        return cls(folder / "archive.jsonl", folder / "parameterised.json",
                   folder / "archive.png", folder / "controller.json")

    @classmethod
    def beside_spec(cls, spec_path: str | Path) -> SearchPaths:
        spec_path = Path(spec_path)
        return cls(spec_path.with_suffix(".archive.jsonl"),
                   spec_path.with_suffix(".parameterised.json"),
                   spec_path.with_suffix(".archive.png"),
                   spec_path.with_suffix(".controller.json"))

    @property
    def folder(self) -> Path:
        return self.archive.parent


# -- the job ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class SearchSummary:
    """What a finished (or cancelled) search says: the CLI prints it, the panel shows it."""

    rollouts: int
    budget: int
    executed: int
    successes: int
    cancelled: bool
    names: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]
    objective_names: tuple[str, ...]
    objective_range: tuple[tuple[float, float], ...]
    achieved: tuple[tuple[float, float], ...]  # min, max of each objective over the successes
    archive: str
    parameterised: str
    plot: str
    seconds: float

    def status_text(self) -> str:
        how = "cancelled" if self.cancelled else "done"
        return (f"search {how}: {self.rollouts}/{self.budget} rollouts "
                f"({self.executed} new), {self.successes} successes")

    def lines(self) -> list[str]:
        rate = self.successes / self.rollouts if self.rollouts else 0.0
        lines = [f"rollouts:      {self.rollouts}/{self.budget} ({self.executed} simulated "
                 f"now, {self.rollouts - self.executed} from the archive)"
                 + ("  CANCELLED" if self.cancelled else ""),
                 f"successes:     {self.successes} ({rate:.0%})"]
        for name, (low, high), achieved in zip(self.objective_names, self.objective_range,
                                               self.achieved or [None] * len(self.objective_names),
                                               strict=False):
            span = f"{achieved[0]:.4g} .. {achieved[1]:.4g}" if achieved else "none"
            lines.append(f"achieved:      {name} {span} (asked {low:.4g} .. {high:.4g})")
        lines.append("bounds:        " + "  ".join(
            f"{name} [{low:.4g}, {high:.4g}]" for name, (low, high) in
            zip(self.names, self.bounds, strict=True)))
        lines.append(f"archive:       {self.archive}")
        lines.append(f"parameterised: {self.parameterised or 'not written (no successes yet)'}")
        lines.append(f"plot:          {self.plot or 'not written'}")
        lines.append(f"wall time:     {self.seconds:.1f} s")
        return lines


class SearchJob:
    """One run of the search over a spec into a folder; resumes an archive found there.

    `run()` works in the caller's thread (headless, CLI); `start()` runs it on a thread and
    `progress`, `done` and `error` are then polled. `cancel()` stops after the running batch;
    `cancel_after` does so once that many rollouts are done (what a test or a script uses to
    interrupt a search deterministically). `keep_controller` writes the searched controller
    JSON beside the archive (for a scene's tree, which has no file of its own).
    """

    def __init__(self, spec: SearchSpec, folder: str | Path | SearchPaths, *,
                 workers: int | None = None, address: str | None = None,
                 budget: int | None = None, fresh: bool = False,
                 cancel_after: int | None = None, keep_controller: bool = False) -> None:
        self.spec = spec
        self.paths = folder if isinstance(folder, SearchPaths) else SearchPaths.in_folder(folder)
        self.workers = workers or None
        self.address = address or None
        self.budget = budget or spec.budget
        self.fresh = fresh
        self.cancel_after = cancel_after
        self.keep_controller = keep_controller
        self.progress: Progress | None = None  # the latest
        self.result: SearchResult | None = None  # once finished
        self.error: BaseException | None = None
        self.seconds = 0.0
        self._cancel = threading.Event()
        self._thread: threading.Thread | None = None
        self._listener: Callable[[Progress], object] | None = None

    @property
    def resumes(self) -> bool:
        return not self.fresh and self.paths.archive.exists()

    @property
    def cancelled(self) -> bool:
        return self._cancel.is_set()

    def cancel(self) -> None:
        self._cancel.set()

    def _report(self, progress: Progress) -> bool:
        self.progress = progress
        if self.cancel_after is not None and progress.rollouts >= self.cancel_after:
            self._cancel.set()
        if self._listener is not None:
            self._listener(progress)
        return not self._cancel.is_set()

    def run(self, on_progress: Callable[[Progress], object] | None = None) -> SearchResult:
        """Run to the budget (or the cancel); writes the parameterised export. Returns the
        SearchResult; FormatError for an archive of another spec, OSError/RuntimeError for a
        cluster that cannot be reached."""
        from .executors import executor_for
        from .sampler import run_search

        self._listener = on_progress
        started = time.perf_counter()
        self.paths.folder.mkdir(parents=True, exist_ok=True)
        try:
            with executor_for(self.workers, self.address) as executor:
                result = self._search(run_search, executor)
            if self.keep_controller:  # what was searched (a scene's tree), beside its archive
                self.paths.controller.write_text(self.spec.controller_text)
            if result.successes():
                result.parameterised().save(self.paths.parameterised)
            self.result = result
            return result
        finally:
            self.seconds = time.perf_counter() - started

    def _search(self, run_search: Callable[..., SearchResult],
                executor: Executor) -> SearchResult:
        return run_search(self.spec, self.paths.archive, resume=self.resumes,
                          executor=executor, budget=self.budget, progress=self._report)

    # -- on a thread ------------------------------------------------------------------------
    def start(self) -> None:
        def target() -> None:
            try:
                self.run()
            except BaseException as error:  # noqa: BLE001 - handed to the polling operator
                self.error = error

        self._thread = threading.Thread(target=target, name="MotionNet search", daemon=True)
        self._thread.start()

    @property
    def done(self) -> bool:
        return self._thread is None or not self._thread.is_alive()

    def wait(self, timeout: float | None = None) -> bool:
        if self._thread is not None:
            self._thread.join(timeout)
        return self.done

    # -- afterwards --------------------------------------------------------------------------
    def summary(self, plot: str | Path | None = "") -> SearchSummary:
        """What the finished run says; `plot` is the figure drawn of it, if any."""
        result = self.result
        if result is None:
            raise RuntimeError("the search has not finished: no summary yet")
        spec = self.spec
        successes = result.successes()
        achieved = tuple((min(r.objective[i] for r in successes),
                          max(r.objective[i] for r in successes))
                         for i in range(len(spec.objective_names))) if successes else ()
        return SearchSummary(
            rollouts=len(result.records), budget=self.budget, executed=result.executed,
            successes=len(successes), cancelled=result.cancelled,
            names=tuple(f"{p.node}:{p.path}" for p in spec.parameters), bounds=result.bounds,
            objective_names=spec.objective_names, objective_range=spec.objective_range,
            achieved=achieved, archive=str(self.paths.archive),
            parameterised=str(self.paths.parameterised) if successes else "",
            plot=str(plot or ""), seconds=self.seconds)
