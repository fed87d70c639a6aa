"""The sampling search in Blender (thesis section 4.2): Search, Cancel, Play for an Objective.

`SearchJob` (physics/search/job.py) is what the operator, both command lines and the tests
drive: it runs `physics.search.run_search` with rollouts in spawned worker processes (or on a
Dask cluster), records the latest progress and stops after the running batch when cancelled.
Every finished rollout is already fsync'd in the archive, so a cancelled search resumes where it
stopped. Interactively the job runs on a thread and the modal operator polls it from a timer
(the UI stays live); headless it runs synchronously in `execute`. The workers import only
node_tree and physics, never bpy; they load the extension's package under its own name
(physics/package_start.py).

Play for an objective interpolates the archive (`ParameterisedController.parameters_for`) and
writes the parameters into a *copy* of the controller ("<name> @ <objective>"), made the scene's
controller so Simulate and Bake Take run it; the animator's own tree is never modified.
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import hashlib
import json
import math
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import bpy

from ...node_tree.errors import FormatError, NodeTreeError
from ...node_tree.json_format import dumps, graph_from_dict, save
from ...node_tree.network import graph_with_parameters
from ...physics.search import ParameterisedController, load_spec, spec_from_dict
from ...physics.search.job import SearchJob
from ...physics.search.spec import parse_spec_text
from ..errors import MotionNetError
from ..nodes.convert import graph_to_tree, remove_trees, tree_to_graph
from ..nodes.fcurves import scene_fps
from ..preferences import cache_folder
from ..ui import online, plots
from ..ui.plots import show_image

if TYPE_CHECKING:
    import numpy as np

    from ...node_tree.graph import Graph
    from ...physics.search.archive import RolloutRecord
    from ...physics.search.sampler import Progress
    from ...physics.search.spec import SearchSpec

# the interactive search, so Cancel (and a file load) reach it
ACTIVE: dict[str, SearchJob | None] = {"job": None}
PLOT_IMAGE = "MotionNet Search"
PLOT_SIZE = (640, 400)  # each of the two plots; the PNG is both side by side
POLL_SECONDS = 0.25
PLAYED_OBJECTIVE = "motionnet_played_objective"  # ID properties of a play copy
PLAYED_FROM = "motionnet_played_from"
PLAYED_HASH = "motionnet_played_hash"


class SearchError(MotionNetError):
    """A search that cannot start or finish: names the spec, tree, archive or scheduler."""


def default_folder(spec_path: str | Path, tree_name: str = "") -> Path:
    """cache/search/<spec stem>[-<tree>]: one archive per problem, so Start resumes it."""

    stem = Path(spec_path).stem or "search"
    if tree_name:
        stem += "-" + bpy.path.clean_name(tree_name)
    return Path(cache_folder()) / "search" / stem


def _spec_data(spec_path: Path) -> dict:
    """The spec file's data, read as the search reads it (physics.search.spec: UTF-8, no
    duplicate keys, no nesting too deep, no huge integers), or a typed error."""

    try:
        raw = spec_path.read_bytes()
    except OSError as error:
        raise SearchError(f"cannot read the search spec {spec_path}: {error.strerror}") from None
    data = parse_spec_text(raw, str(spec_path))
    if not isinstance(data, dict):
        raise FormatError("$", f"expected an object, got {type(data).__name__}")
    return data


def spec_for_tree(spec_path: str | Path, graph: Graph) -> SearchSpec:
    """The spec file's cost, objective and search settings for a controller graph.

    The graph's exposed parameters and their bounds (the Controller panel) are searched; of the
    spec's "parameters" entries only the hard limits are kept (entries naming a parameter the
    graph does not expose are the spec's FormatError, listing what it exposes).
    """

    spec_path = Path(spec_path)
    data = _spec_data(spec_path)
    parameters = data.get("parameters", [])
    if isinstance(parameters, list):
        data["parameters"] = [{k: v for k, v in item.items() if k not in ("low", "high")}
                              if isinstance(item, dict) else item for item in parameters]
    with tempfile.TemporaryDirectory(prefix="motionnet-search-") as folder:
        controller = Path(folder) / "controller.json"
        save(graph, controller)
        data["controller"] = str(controller)
        return spec_from_dict(data, spec_path.parent)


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


# -- scene settings ---------------------------------------------------------------------------
def _refresh(self: MotionNetSearchSettings, context: bpy.types.Context) -> None:
    refresh_spec_info(self.id_data)


class MotionNetSearchParameter(bpy.types.PropertyGroup):
    """A searched parameter as the panel lists it (read from the spec, for display)."""

    low: bpy.props.FloatProperty(name="Low", description="low end of the range the search "
                                 "now samples the parameter in (the spec's, then as it grows)")
    high: bpy.props.FloatProperty(name="High", description="high end of the range the search "
                                  "now samples the parameter in (the spec's, then as it grows)")
    limit_low: bpy.props.FloatProperty(name="Limit Low", description="the spec's hard lower "
                                       "limit, if any: the sampled range never grows below it")
    limit_high: bpy.props.FloatProperty(name="Limit High", description="the spec's hard upper "
                                        "limit, if any: the sampled range never grows above it")
    value: bpy.props.FloatProperty(name="Played", description="the value the last Play gave")
    played: bpy.props.BoolProperty(description="whether Play has given the parameter a value "
                                   "(shown next to it)")


class MotionNetSearchObjective(bpy.types.PropertyGroup):
    """An objective: its asked range, and the value to play."""

    low: bpy.props.FloatProperty(name="Low", description="low end of the objective range the "
                                 "spec asks the search to cover")
    high: bpy.props.FloatProperty(name="High", description="high end of the objective range "
                                  "the spec asks the search to cover")
    value: bpy.props.FloatProperty(name="Objective", precision=4,
                                   description="the objective to play (e.g. a height or a "
                                   "distance): the archive's interpolation gives the parameters")


class MotionNetSearchSettings(bpy.types.PropertyGroup):
    source: bpy.props.EnumProperty(
        name="Controller", update=_refresh, description="which controller the search varies",
        items=[("SPEC", "Spec's Controller", "search the controller file the spec names"),
               ("TREE", "Scene's Controller", "search the scene's controller tree and its "
                "exposed parameters; the spec gives the cost, objective and budget")])
    spec_path: bpy.props.StringProperty(name="Spec", subtype="FILE_PATH", update=_refresh,
                                        description="the search spec (JSON): cost, "
                                        "objective, budget, parameter limits")
    archive_folder: bpy.props.StringProperty(
        name="Archive", subtype="DIR_PATH",
        description="where the archive, the export and the plot go (empty: the cache "
        "folder's search/<spec>); an archive there is resumed")
    workers: bpy.props.IntProperty(name="Workers", default=0, min=0, max=256,
                                   description="worker processes (0: one per CPU)")
    budget: bpy.props.IntProperty(name="Budget", default=0, min=0,
                                  description="rollouts in all, archived ones included (0: the "
                                  "spec's budget)")
    scheduler: bpy.props.StringProperty(name="Scheduler", description="a Dask scheduler "
                                        "address (tcp://host:8786) to run the rollouts on a "
                                        "cluster; empty: this machine")
    fresh: bpy.props.BoolProperty(name="Start Over", description="discard the archive in the "
                                  "folder instead of resuming it")
    parameters: bpy.props.CollectionProperty(
        type=MotionNetSearchParameter,
        description="the parameters the spec searches, with their bounds (read-only)")
    objectives: bpy.props.CollectionProperty(
        type=MotionNetSearchObjective,
        description="the spec's objectives, each with its range and the value to play")
    spec_error: bpy.props.StringProperty(description="why the spec could not be read (empty: "
                                         "it was read)")
    status: bpy.props.StringProperty(name="Status", description="the progress or result of "
                                     "the running or last search (read-only)")
    bounds: bpy.props.StringProperty(name="Bounds", description="the current sampling bounds")
    rollouts: bpy.props.IntProperty(description="rollouts done so far, archived ones "
                                    "included (read-only)")
    successes: bpy.props.IntProperty(description="rollouts so far that succeeded: standing, "
                                     "within the cost and the objective range (read-only)")
    total: bpy.props.IntProperty(description="rollouts the search does in all, its budget "
                                 "(read-only)")
    parameterised_path: bpy.props.StringProperty(
        name="Parameterised", subtype="FILE_PATH",
        description="the parameterised controller Play reads (written by each search)")
    plot_image: bpy.props.PointerProperty(type=bpy.types.Image, name="Plot",
                                          description="the last search's plot: the objectives "
                                          "achieved and the success rate")


def search_spec(scene: bpy.types.Scene) -> tuple[SearchSpec, bpy.types.NodeTree | None]:
    """The spec the scene's search settings describe, and the tree searched (or None)."""

    settings = scene.motionnet_search
    if not settings.spec_path:
        raise SearchError("choose a search spec file in the Search panel")
    spec_path = Path(bpy.path.abspath(settings.spec_path))
    if settings.source == "TREE":
        tree = scene.motionnet.tree
        if tree is None:
            raise SearchError("the scene has no controller tree: choose one in the Controller "
                              "panel, or search the spec's controller")
        return spec_for_tree(spec_path, tree_to_graph(tree, scene_fps(scene))), tree

    if not spec_path.is_file():
        raise SearchError(f"no search spec at {spec_path}")
    return load_spec(spec_path), None


def search_folder(scene: bpy.types.Scene, tree: bpy.types.NodeTree | None = None) -> Path:
    settings = scene.motionnet_search
    if settings.archive_folder:
        return Path(bpy.path.abspath(settings.archive_folder))
    return default_folder(bpy.path.abspath(settings.spec_path),
                          tree.name if tree is not None else "")


def show_spec(settings: MotionNetSearchSettings, spec: SearchSpec) -> None:
    """The spec's parameters and objective range into the panel's lists."""
    settings.spec_error = ""
    old = {o.name: o.value for o in settings.objectives}
    settings.parameters.clear()
    for p in spec.parameters:
        item = settings.parameters.add()
        item.name = f"{p.node}:{p.path}"
        item.low, item.high = p.low, p.high
        item.limit_low, item.limit_high = p.limit_low, p.limit_high
    settings.objectives.clear()
    for name, (low, high) in zip(spec.objective_names, spec.objective_range, strict=True):
        item = settings.objectives.add()
        item.name, item.low, item.high = name, low, high
        item.value = old.get(name, (low + high) / 2)


def refresh_spec_info(scene: bpy.types.Scene) -> None:
    """Re-read the spec for the panel; a bad spec shows its message instead."""

    settings = scene.motionnet_search
    try:
        spec, _ = search_spec(scene)
    except (NodeTreeError, MotionNetError, OSError) as error:
        settings.spec_error = _describe(error)
        return
    show_spec(settings, spec)


def _describe(error: BaseException) -> str:
    text = str(error) or type(error).__name__
    return text if isinstance(error, MotionNetError | OSError) else \
        f"{type(error).__name__}: {text}"


# -- operators --------------------------------------------------------------------------------
def _redraw(context: bpy.types.Context) -> None:
    screen = getattr(context, "screen", None)
    for area in screen.areas if screen is not None else ():
        if area.type == "VIEW_3D":
            area.tag_redraw()


def _show_progress(settings: MotionNetSearchSettings, progress: Progress) -> None:
    settings.rollouts, settings.successes = progress.rollouts, progress.successes
    settings.total = progress.budget
    settings.bounds = "  ".join(f"[{low:.3g}, {high:.3g}]" for low, high in progress.bounds)
    settings.status = (f"rollouts {progress.rollouts}/{progress.budget}, "
                       f"{progress.successes} successes ({progress.phase})")
    for item, (low, high) in zip(settings.parameters, progress.bounds, strict=False):
        item.low, item.high = low, high


class MOTIONNET_OT_search(bpy.types.Operator):
    """Run the sampling search of the Search panel's spec in worker processes; an archive in
    the folder is resumed. Esc or Cancel stops after the running batch and keeps the archive"""

    bl_idname = "motionnet.search"
    bl_label = "Start Search"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return ACTIVE["job"] is None and bool(context.scene.motionnet_search.spec_path)

    def _job(self, context: bpy.types.Context) -> SearchJob | None:
        scene = context.scene
        settings = scene.motionnet_search
        try:
            spec, tree = search_spec(scene)
            folder = search_folder(scene, tree)
        except (NodeTreeError, MotionNetError, OSError) as error:
            settings.spec_error = _describe(error)
            self.report({"ERROR"}, f"search: {settings.spec_error}")
            return None
        refusal = online.offline_refusal(settings.scheduler) if settings.scheduler else ""
        if refusal:
            settings.spec_error = refusal
            self.report({"ERROR"}, f"search: {refusal}")
            return None
        show_spec(settings, spec)
        job = SearchJob(spec, folder, workers=settings.workers, address=settings.scheduler,
                        budget=settings.budget, fresh=settings.fresh,
                        keep_controller=tree is not None)
        settings.fresh = False  # Start Over applies once: the next Start resumes this run
        settings.rollouts, settings.successes, settings.total = 0, 0, job.budget
        settings.status = ("resuming " if job.resumes else "starting ") + str(job.paths.archive)
        return job

    def execute(self, context: bpy.types.Context) -> set[str]:
        job = self._job(context)
        if job is None:
            return {"CANCELLED"}
        manager = context.window_manager
        settings = context.scene.motionnet_search
        manager.progress_begin(0, job.budget)

        def show(progress: Progress) -> None:  # same thread: bpy may be touched
            _show_progress(settings, progress)
            manager.progress_update(progress.rollouts)

        try:
            job.run(show)
        except BaseException as error:  # noqa: BLE001 - reported, then re-raised if fatal
            job.error = error
        finally:
            manager.progress_end()
        return self._finish(context, job)

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if bpy.app.background or context.window is None:  # no events would ever come
            return self.execute(context)
        job = self._job(context)
        if job is None:
            return {"CANCELLED"}
        self._job_running = job
        manager = context.window_manager
        manager.progress_begin(0, job.budget)
        self._timer = manager.event_timer_add(POLL_SECONDS, window=context.window)
        manager.modal_handler_add(self)
        ACTIVE["job"] = job
        job.start()
        status = context.scene.motionnet_search.status
        context.workspace.status_text_set(f"MotionNet search: {status}   [Esc] cancel")
        return {"RUNNING_MODAL"}

    def modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        job = self._job_running
        settings = context.scene.motionnet_search
        if event.type == "ESC" and event.value == "PRESS":
            job.cancel()
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if job.progress is not None:
            _show_progress(settings, job.progress)
            context.window_manager.progress_update(job.progress.rollouts)
        if job.done:
            context.window_manager.event_timer_remove(self._timer)
            context.window_manager.progress_end()
            context.workspace.status_text_set(None)
            ACTIVE["job"] = None
            result = self._finish(context, job)
            _redraw(context)
            return result
        text = settings.status + f"   bounds {settings.bounds}"
        text += "   cancelling after the running batch..." if job.cancelled else "   [Esc] cancel"
        context.workspace.status_text_set(f"MotionNet search: {text}")
        _redraw(context)
        return {"PASS_THROUGH"}

    def _finish(self, context: bpy.types.Context, job: SearchJob) -> set[str]:
        """Report, then the plot as an Image and the export path for Play."""
        settings = context.scene.motionnet_search
        if job.error is not None:
            error = job.error
            if not isinstance(error, Exception):
                raise error  # KeyboardInterrupt, SystemExit
            where = job.address or job.paths.archive
            text = _describe(error)
            if "different spec" in text:
                text += " (tick Start Over to discard it, or choose another archive folder)"
            settings.status = f"search failed: {text}"
            self.report({"ERROR"}, f"search ({where}): {text}")
            return {"CANCELLED"}
        assert job.result is not None  # no error: the run finished
        plot: str | Path = ""
        if job.result.records:
            try:
                settings.plot_image = plots_image(archive_plot(job.result.records, job.spec,
                                                               job.paths.plot))
                plot = job.paths.plot
            except (ValueError, OSError) as error:  # the archive is fine; only the figure is not
                self.report({"WARNING"}, f"the archive plot was not drawn: {error}")
        summary = job.summary(plot)
        if summary.parameterised:
            settings.parameterised_path = summary.parameterised
        settings.rollouts, settings.successes = summary.rollouts, summary.successes
        settings.bounds = "  ".join(f"[{low:.3g}, {high:.3g}]" for low, high in summary.bounds)
        settings.status = summary.status_text()
        for item, (low, high) in zip(settings.parameters, summary.bounds, strict=False):
            item.low, item.high = low, high
        if summary.cancelled:
            self.report({"WARNING"}, f"{summary.status_text()}; the archive keeps them and "
                                     f"the next Start resumes it")
        else:
            self.report({"INFO"}, f"{summary.status_text()}; archive {summary.archive}")
        return {"FINISHED"}


def plots_image(path: Path) -> bpy.types.Image:
    return show_image(path, PLOT_IMAGE)


class MOTIONNET_OT_search_cancel(bpy.types.Operator):
    """Stop the running search after its current batch; the archive keeps every rollout"""

    bl_idname = "motionnet.search_cancel"
    bl_label = "Cancel Search"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return ACTIVE["job"] is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        job = ACTIVE["job"]
        if job is None:
            self.report({"ERROR"}, "no search is running")
            return {"CANCELLED"}
        job.cancel()
        context.scene.motionnet_search.status += " (cancelling after the running batch)"
        return {"FINISHED"}


class MOTIONNET_OT_search_show_plot(bpy.types.Operator):
    """Show the archive plot in an Image Editor (a new window if none is open)"""

    bl_idname = "motionnet.search_show_plot"
    bl_label = "Open Plot"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return context.window is not None and \
            context.scene.motionnet_search.plot_image is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        image = context.scene.motionnet_search.plot_image
        area = next((a for a in context.screen.areas if a.type == "IMAGE_EDITOR"), None)
        if area is None:
            bpy.ops.wm.window_new()
            area = context.window_manager.windows[-1].screen.areas[0]
            area.type = "IMAGE_EDITOR"
        area.spaces.active.image = image
        return {"FINISHED"}


# -- play for an objective ---------------------------------------------------------------------
def parse_objective(text: str, count: int) -> tuple[float, ...]:
    """"0.09" or "0.1, 0.2" -> floats; ValueError says how many values are expected."""
    try:
        values = tuple(float(v) for v in text.replace(";", ",").split(",") if v.strip())
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ValueError(f"objective '{text}': expected 1 number" if count == 1 else
                         f"objective '{text}': expected {count} numbers separated by commas")
    return values


def played_graph(controller: ParameterisedController,
                 objective: Sequence[float]) -> tuple[Graph, np.ndarray]:
    """The parameterised controller's graph for `objective`, and the parameter vector."""

    vector = controller.parameters_for(objective)
    return graph_with_parameters(graph_from_dict(controller.controller), vector), vector


def _graph_hash(tree: bpy.types.NodeTree, fps: float) -> str:
    return hashlib.sha256(dumps(tree_to_graph(tree, fps)).encode()).hexdigest()


def is_untouched_play_copy(tree: bpy.types.NodeTree | None, fps: float) -> bool:
    """A play copy nobody edited since Play made it (so the next Play may replace it)."""

    if tree is None or PLAYED_HASH not in tree:
        return False
    try:
        return _graph_hash(tree, fps) == tree[PLAYED_HASH]
    except (NodeTreeError, MotionNetError):
        return False


def play_objective(scene: bpy.types.Scene, controller: ParameterisedController,
                   objective: Sequence[float]) -> tuple[bpy.types.NodeTree, np.ndarray]:
    """A copy of the controller with the interpolated parameters, as the scene's controller.

    The node layout is taken over from the scene's current tree when it is the same controller.
    The previous play copy is removed only if nobody edited it; the animator's trees never are.
    Returns (the new tree, the parameter vector).
    """

    fps = scene_fps(scene)
    graph, vector = played_graph(controller, objective)
    previous = scene.motionnet.tree
    label = ", ".join(f"{v:.4g}" for v in objective)
    tree = graph_to_tree(graph, fps, name=f"{graph.name} @ {label}")
    same = previous is not None and previous.controller_name == graph.name
    try:
        source = previous.get(PLAYED_FROM, previous.name) if same else graph.name
        if same:
            for node in tree.nodes:
                old = previous.nodes.get(node.name)
                if old is not None:  # absolute: frames make `location` relative
                    node.location_absolute = old.location_absolute
        tree[PLAYED_OBJECTIVE] = [float(v) for v in objective]
        tree[PLAYED_FROM] = source
        tree[PLAYED_HASH] = _graph_hash(tree, fps)
        replace = is_untouched_play_copy(previous, fps)
        scene.motionnet.tree = tree
    except BaseException:
        remove_trees([tree])
        raise
    if replace and previous.users == 0:
        remove_trees([previous])
    return tree, vector


class MOTIONNET_OT_play_objective(bpy.types.Operator):
    """Set the controller's parameters for the objective from the search archive: a copy of
    the controller becomes the scene's controller (yours stays as it is), ready to Simulate
    or Bake a Take"""

    bl_idname = "motionnet.play_objective"
    bl_label = "Play for Objective"
    bl_options = {"REGISTER", "UNDO"}

    objective: bpy.props.StringProperty(name="Objective", description="comma-separated "
                                        "values (empty: the Search panel's objective fields)")
    filepath: bpy.props.StringProperty(name="Parameterised", subtype="FILE_PATH",
                                       description="a parameterised controller (empty: the "
                                       "last search's)")

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        settings = context.scene.motionnet_search
        return bool(settings.parameterised_path) and ACTIVE["job"] is None

    def execute(self, context: bpy.types.Context) -> set[str]:
        scene = context.scene
        settings = scene.motionnet_search
        path = bpy.path.abspath(self.filepath or settings.parameterised_path)
        try:
            controller = ParameterisedController.load(path)
        except OSError as error:
            self.report({"ERROR"}, f"cannot read the parameterised controller {path}: "
                                   f"{error.strerror}")
            return {"CANCELLED"}
        except (NodeTreeError, json.JSONDecodeError) as error:
            self.report({"ERROR"}, f"{path}: {error}")
            return {"CANCELLED"}
        names = controller.objective_names
        try:
            if self.objective:
                objective = parse_objective(self.objective, len(names))
            else:
                values = {o.name: o.value for o in settings.objectives}
                missing = [n for n in names if n not in values]
                if missing:
                    raise ValueError(f"the Search panel has no value for {', '.join(missing)} "
                                     f"(choose the spec the archive was made with)")
                objective = tuple(values[n] for n in names)
            tree, vector = play_objective(scene, controller, objective)
        except (ValueError, NodeTreeError, MotionNetError) as error:
            self.report({"ERROR"}, f"play: {error}")
            return {"CANCELLED"}
        for item, parameter, value in zip(settings.parameters, controller.parameters, vector,
                                          strict=False):
            if item.name == f"{parameter['node']}:{parameter['path']}":
                item.value, item.played = float(value), True
        asked = ", ".join(f"{n} = {v:.4g}" for n, v in zip(names, objective, strict=True))
        self.report({"INFO"}, f"'{tree.name}' is the scene's controller ({asked}): "
                              + ", ".join(f"{v:.4g}" for v in vector))
        return {"FINISHED"}


@bpy.app.handlers.persistent
def _stop_active(*_args: object) -> None:
    """Cancel a running search (file load, add-on disabled) and wait for its batch to end:
    the modal operator dies with the old file, the worker processes must not outlive it."""
    job = ACTIVE["job"]
    if job is not None:
        job.cancel()
        job.wait()
        ACTIVE["job"] = None
        bpy.context.window_manager.progress_end()


classes = (MotionNetSearchParameter, MotionNetSearchObjective, MotionNetSearchSettings,
           MOTIONNET_OT_search, MOTIONNET_OT_search_cancel, MOTIONNET_OT_search_show_plot,
           MOTIONNET_OT_play_objective)


def register() -> None:
    bpy.types.Scene.motionnet_search = bpy.props.PointerProperty(
        type=MotionNetSearchSettings, description="the Search panel's settings and the last "
        "search's progress")
    bpy.app.handlers.load_pre.append(_stop_active)


def unregister() -> None:
    _stop_active()
    if _stop_active in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_stop_active)
    del bpy.types.Scene.motionnet_search
