"""The search archive's plot: the success rate over rollouts and the objective reached over the
parameters, drawn with OpenCV (ui/plots.py) and shown as the Image "MotionNet Search"."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import bpy

from ..ui import plots
from ..ui.plots import show_image
from .props import SearchError

if TYPE_CHECKING:

    from ...physics.search.archive import RolloutRecord
    from ...physics.search.spec import SearchSpec



PLOT_IMAGE = "MotionNet Search"


PLOT_SIZE = (640, 400)  # each of the two plots; the PNG is both side by side


# -- the plot --------------------------------------------------------------------------------
def success_rates(records: Sequence[RolloutRecord],
                  window: int) -> tuple[list[int], list[float], list[float]]:
    """Rollout numbers, the success rate so far and over the last `window` rollouts."""
    done, overall, recent = [], [], []
    hits = 0
    flags = [bool(r.success) for r in records]
    for index, success in enumerate(flags):
        hits += success
        done.append(index + 1)
        overall.append(hits / (index + 1))
        last = flags[max(0, index + 1 - window):index + 1]
        recent.append(sum(last) / len(last))
    return done, overall, recent


def archive_plot(records: Sequence[RolloutRecord], spec: SearchSpec, path: str | Path) -> Path:
    """The archive as one PNG: achieved objectives coloured by cost, and the success rate.

    One objective is plotted against the rollout number (discovery, then rounds closing in on
    their targets), two or more as objective 1 against objective 2. Only successes have a
    meaningful cost; with none yet, every finite outcome is shown.
    """

    if not records:
        raise SearchError("the archive holds no rollouts yet: nothing to plot")
    shown = [r for r in records if r.success] or [
        r for r in records if all(math.isfinite(v) for v in (*r.objective, r.cost))]
    what = "successes" if any(r.success for r in records) else "no success yet: all rollouts"
    names = spec.objective_names
    images = []
    if shown:
        if len(names) >= 2:
            x, y = [r.objective[0] for r in shown], [r.objective[1] for r in shown]
            x_label, y_label = names[0], names[1]
        else:
            x, y = [r.index + 1 for r in shown], [r.objective[0] for r in shown]
            x_label, y_label = "rollout", names[0]
        images.append(plots.scatter_plot(
            x, y, [r.cost for r in shown], title=f"achieved objectives ({what})",
            x_label=x_label, y_label=y_label, value_label=spec.cost_name, size=PLOT_SIZE))
    window = 2 * spec.batch
    done, overall, recent = success_rates(records, window)
    images.append(plots.line_plot({"so far": (done, overall), f"last {window}": (done, recent)},
                                  title="success rate", x_label="rollouts", y_label="rate",
                                  size=PLOT_SIZE))
    return plots.save_png(images, path)


def plots_image(path: Path) -> bpy.types.Image:
    return show_image(path, PLOT_IMAGE)
