"""The sampling search in Blender (thesis section 4.2): Search, Cancel, Show Plot, Play for an
Objective (its copy of the controller is play.py; the settings props.py; the plot plot.py).

`SearchJob` (physics/search/job.py) is what the operator, both command lines and the tests
drive: it runs `physics.search.run_search` with rollouts in spawned worker processes (or on a
Dask cluster), records the latest progress and stops after the running batch when cancelled.
Every finished rollout is already fsync'd in the archive, so a cancelled search resumes where it
stopped. Interactively the job runs on a thread and the modal operator polls it from a timer
(the UI stays live); headless it runs synchronously in `execute`. The workers import only
node_tree and physics, never bpy; they load the extension's package under its own name
(physics/package_start.py).
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import bpy

from ...node_tree.errors import NodeTreeError
from ...physics.search import ParameterisedController
from ...physics.search.job import SearchJob
from ..errors import MotionNetError
from ..ui import online
from .play import parse_objective, play_objective
from .plot import archive_plot, plots_image
from .props import (
    MotionNetSearchSettings,
    describe_error,
    search_folder,
    search_spec,
    show_spec,
)

if TYPE_CHECKING:

    from ...physics.search.sampler import Progress

# the interactive search, so Cancel (and a file load) reach it
ACTIVE: dict[str, SearchJob | None] = {"job": None}
POLL_SECONDS = 0.25
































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
            settings.spec_error = describe_error(error)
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
            text = describe_error(error)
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


classes = (MOTIONNET_OT_search, MOTIONNET_OT_search_cancel, MOTIONNET_OT_search_show_plot,
           MOTIONNET_OT_play_objective)


def register() -> None:
    bpy.app.handlers.load_pre.append(_stop_active)


def unregister() -> None:
    _stop_active()
    if _stop_active in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_stop_active)
