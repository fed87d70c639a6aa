"""The "Kinect training" operators (thesis chapter 6; their settings are props.py): grab a depth
frame as a mesh, place and size the capture volume, record labelled frames, generate a synthetic
data set, train the network in the background, and run it live into a motion network's device
channel.

The work is done by handnet.jobs (no bpy), reached through `session` (the state between calls,
the settings as handnet's values) and shown by `view`; the operators snapshot the settings,
drive those classes (headless synchronously in `execute`, interactively from a modal timer) and
report typed errors. Nothing here imports OpenCV, handnet or MuJoCo at module level: without
OpenCV the add-on registers and the panel says what is missing.
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import bpy
import numpy as np
from bpy_extras import view3d_utils

from ...physics.errors import PhysicsError
from .. import loader
from ..simulation.operators import ACTIVE
from ..ui.plots import show_image
from .props import MotionNetHandNetSettings, device_channels
from .session import (
    STATE,
    HandNetPanelError,
    capture_volume,
    dataset_path,
    feed,
    handnet,
    model_path,
    network_params,
    plot_path,
    preprocess_config,
    record_folder,
    source_spec,
    training_config,
    typed_errors,
)
from .view import (
    HAND_IMAGE,
    MESH_OBJECT,
    pick_on_mesh,
    segment_frame,
    show_frame,
    show_pixels,
)

if TYPE_CHECKING:
    from ...handnet.dataset import Dataset
    from ...handnet.jobs import BackgroundJob, DatasetJob, JobStatus, LiveSession, TrainingSession
    from ...handnet.sources import Recorder
    from ..simulation.runner import SimulationRunner

PLOT_IMAGE = "MotionNet Convergence"
JOB_POLL_SECONDS = 0.1
LIVE_HZ = 30.0


def _errors() -> tuple[type[BaseException], ...]:
    """The typed errors an operator reports (handnet's only where it can be imported)."""
    return typed_errors()


def _fail(operator: bpy.types.Operator, settings: MotionNetHandNetSettings,
          error: BaseException | str) -> set[str]:
    text = str(error) or type(error).__name__
    settings.status = text
    operator.report({"ERROR"}, text)
    return {"CANCELLED"}


def _check_opencv(operator: bpy.types.Operator, settings: MotionNetHandNetSettings) -> bool:
    loader.forget_opencv_check()  # installed since the panel last looked?
    problem = loader.opencv_problem()
    if problem:
        _fail(operator, settings, problem)
    return not problem










def _set_center(settings: MotionNetHandNetSettings, center: Sequence[float]) -> None:
    settings.volume_center = tuple(float(c) for c in center)  # the update re-segments


def _synthetic_busy(settings: MotionNetHandNetSettings) -> str:
    if settings.source == "SYNTHETIC" and STATE.job is not None and STATE.job_kind == "dataset":
        return "the synthetic hand is rendering a data set: wait for it or cancel it"
    return ""










# -- frames and the capture volume ----------------------------------------------------------
class MOTIONNET_OT_grab_depth_frame(bpy.types.Operator):
    """Read a frame from the source and show it as a mesh, segmented in the capture volume"""

    bl_idname = "motionnet.grab_depth_frame"
    bl_label = "Grab Frame"
    bl_options = {"REGISTER", "UNDO"}

    step: bpy.props.IntProperty(name="Step", default=0,
                                description="add this to the frame index first (1: next)")

    def execute(self, context: bpy.types.Context) -> set[str]:
        settings = context.scene.motionnet_handnet
        if not _check_opencv(self, settings):
            return {"CANCELLED"}
        busy = _synthetic_busy(settings)
        if busy:
            return _fail(self, settings, HandNetPanelError(busy))
        try:
            source = feed(settings)
            index = source.index(max(settings.frame_index + self.step, 0))
            synthetic = settings.source == "SYNTHETIC"
            frame = source.frame(index, settings.label if synthetic else None)
            settings.frame_index = index
            vertices, triangles = show_frame(context.scene, frame)
            if frame.volume_center is not None:  # the synthetic hand: its "click" is known
                _set_center(settings, frame.volume_center)
            else:
                segment_frame(context.scene)
        except _errors() as error:
            return _fail(self, settings, error)
        settings.status = (f"{Path(frame.name).name}: {vertices} vertices, {triangles} "
                           f"triangles; {settings.segmentation}")
        self.report({"INFO"}, settings.status)
        return {"FINISHED"}


def pick_volume_center(scene: bpy.types.Scene, origin: Sequence[float],
                       direction: Sequence[float], depsgraph: bpy.types.Depsgraph
                       ) -> tuple[float, ...] | None:
    """Where a world ray hits the depth mesh, moved onto the surface under that pixel (the
    median depth near it, handnet's click); camera coordinates, or None for a miss."""
    obj = bpy.data.objects.get(MESH_OBJECT)
    if obj is None or not len(obj.data.polygons):
        return None
    hit = pick_on_mesh(obj, origin, direction, depsgraph)
    if hit is None or STATE.frame is None:
        return hit
    frame = STATE.frame
    u, v = frame.intrinsics.project(np.asarray(hit))
    preprocess = handnet("preprocess")
    try:
        return tuple(float(c) for c in preprocess.pick_point(frame, float(u), float(v)))
    except handnet("errors").SegmentationError:
        return hit


def _view_region_under(window: bpy.types.Window, x: int, y: int) -> bpy.types.Region | None:
    for area in window.screen.areas:
        if area.type != "VIEW_3D":
            continue
        for region in area.regions:
            if region.type == "WINDOW" and region.x <= x < region.x + region.width and \
                    region.y <= y < region.y + region.height:
                return region
    return None


class MOTIONNET_OT_place_capture_volume(bpy.types.Operator):
    """Place the capture volume on the hand: click on it in the depth mesh (Esc cancels)"""

    bl_idname = "motionnet.place_capture_volume"
    bl_label = "Place Volume"
    bl_options = {"REGISTER", "UNDO"}

    location: bpy.props.FloatVectorProperty(
        name="Location", size=3, subtype="TRANSLATION", unit="LENGTH",
        description="the volume's centre in the camera frame (set by the click)")

    def execute(self, context: bpy.types.Context) -> set[str]:
        settings = context.scene.motionnet_handnet
        if not _check_opencv(self, settings):
            return {"CANCELLED"}
        try:
            _set_center(settings, self.location)
        except _errors() as error:
            return _fail(self, settings, error)
        settings.status = f"volume at {tuple(round(c, 3) for c in self.location)}: " + (
            settings.segmentation if STATE.frame is not None else "no frame grabbed yet")
        self.report({"INFO"}, settings.status)
        return {"FINISHED"}

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if self.properties.is_property_set("location") or bpy.app.background or \
                context.window is None:
            return self.execute(context)
        region = context.region
        if region is not None and region.type == "WINDOW" and context.area.type == "VIEW_3D":
            return self._pick(context, region, (event.mouse_region_x, event.mouse_region_y))
        # from the panel's button: wait for the click in a viewport
        context.window.cursor_modal_set("CROSSHAIR")
        context.workspace.status_text_set("Click on the hand in the depth mesh   [Esc] cancel")
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if event.value == "PRESS" and event.type in ("ESC", "RIGHTMOUSE"):
            self._end(context)
            return {"CANCELLED"}
        if event.value == "PRESS" and event.type == "LEFTMOUSE":
            region = _view_region_under(context.window, event.mouse_x, event.mouse_y)
            if region is None:
                return {"RUNNING_MODAL"}
            self._end(context)
            return self._pick(context, region, (event.mouse_x - region.x,
                                                event.mouse_y - region.y))
        return {"PASS_THROUGH"}

    def _end(self, context: bpy.types.Context) -> None:
        context.window.cursor_modal_restore()
        context.workspace.status_text_set(None)

    def _pick(self, context: bpy.types.Context, region: bpy.types.Region,
              coord: tuple[int, int]) -> set[str]:
        settings = context.scene.motionnet_handnet
        if not _check_opencv(self, settings):
            return {"CANCELLED"}
        rv3d = region.data
        origin = view3d_utils.region_2d_to_origin_3d(region, rv3d, coord)
        direction = view3d_utils.region_2d_to_vector_3d(region, rv3d, coord)
        center = pick_volume_center(context.scene, origin, direction,
                                    context.evaluated_depsgraph_get())
        if center is None:
            return _fail(self, settings, HandNetPanelError(
                "the click did not hit the depth mesh: grab a frame, then click on the hand"))
        self.location = center
        return self.execute(context)


class MOTIONNET_OT_record_depth_frames(bpy.types.Operator):
    """Record frames from the source with the current progress value as their label"""

    bl_idname = "motionnet.record_depth_frames"
    bl_label = "Record"
    bl_options = {"REGISTER"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        settings = context.scene.motionnet_handnet
        if not _check_opencv(self, settings):
            return {"CANCELLED"}
        if not settings.record_folder:
            return _fail(self, settings, HandNetPanelError(
                "choose the folder to record into (Record To)"))
        busy = _synthetic_busy(settings)
        if busy:
            return _fail(self, settings, HandNetPanelError(busy))
        folder = record_folder(settings)
        sources = handnet("sources")
        try:
            source = feed(settings)
            synthetic = settings.source == "SYNTHETIC"
            recorder: Recorder | None = None
            paths: list[Path] = []
            for i in range(settings.record_count):
                index = settings.frame_index + i
                # synthetic: whole sensor frames (one intrinsics per folder), posed at the label
                frame = source.frame(index, settings.label, True) if synthetic else \
                    source.frame(index)
                if recorder is None:
                    recorder = sources.Recorder(folder, source.unit_m, frame.intrinsics)
                paths.append(recorder.add(frame, settings.label))
        except _errors() as error:
            return _fail(self, settings, error)
        if settings.source != "CAMERA":
            settings.frame_index += settings.record_count
        settings.status = (f"recorded {len(paths)} frame(s) at progress {settings.label:.2f} "
                           f"into '{folder}' (last {paths[-1].name})")
        self.report({"INFO"}, settings.status)
        return {"FINISHED"}


# -- background jobs ------------------------------------------------------------------------
class _JobOperator:
    """Runs a BackgroundJob: synchronously headless, else in a thread polled by a modal timer
    with the progress bar, status text and Esc (or Cancel in the panel) to stop it."""

    kind = ""

    if TYPE_CHECKING:  # not at run time: Blender reads a class's annotations as properties
        _job: BackgroundJob
        _timer: bpy.types.Timer

        def report(self, type: set[str], message: str) -> None:
            """bpy.types.Operator's, which every job operator is too."""

    def _make_job(self, context: bpy.types.Context) -> BackgroundJob:
        raise NotImplementedError

    def _progress(self, context: bpy.types.Context, status: JobStatus) -> None:
        """Called after each poll (each step when synchronous)."""

    def _finished(self, context: bpy.types.Context, job: BackgroundJob, status: JobStatus
                  ) -> str:
        return status.message

    def _begin(self, context: bpy.types.Context) -> BackgroundJob | None:
        settings = context.scene.motionnet_handnet
        if not _check_opencv(self, settings):
            return None
        if STATE.job is not None:
            _fail(self, settings, HandNetPanelError(
                f"a {STATE.job_kind} job is running: wait for it or cancel it"))
            return None
        try:
            job = self._make_job(context)
        except _errors() as error:
            _fail(self, settings, error)
            return None
        STATE.job, STATE.job_kind = job, self.kind
        settings.job_fraction = 0.0
        context.window_manager.progress_begin(0.0, 1.0)
        return job

    def _update(self, context: bpy.types.Context, status: JobStatus) -> None:
        settings = context.scene.motionnet_handnet
        settings.job_fraction = status.fraction
        settings.status = status.message
        context.window_manager.progress_update(status.fraction)
        self._progress(context, status)

    def _end(self, context: bpy.types.Context, job: BackgroundJob) -> set[str]:
        settings = context.scene.motionnet_handnet
        status = job.poll()
        context.window_manager.progress_end()
        STATE.job, STATE.job_kind, STATE.last_job = None, "", status
        if status.error:
            return _fail(self, settings, HandNetPanelError(status.error))
        if status.cancelled:
            settings.status = f"{self.kind} cancelled: nothing was written"
            self.report({"WARNING"}, settings.status)
            return {"CANCELLED"}
        try:
            settings.status = self._finished(context, job, status)
        except _errors() as error:
            return _fail(self, settings, error)
        settings.job_fraction = 1.0
        self.report({"INFO"}, settings.status)
        return {"FINISHED"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        job = self._begin(context)
        if job is None:
            return {"CANCELLED"}
        try:
            job.run(lambda status: self._update(context, status))
        finally:
            result = self._end(context, job)
        return result

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if bpy.app.background or context.window is None:  # no events would ever come
            return self.execute(context)
        job = self._begin(context)
        if job is None:
            return {"CANCELLED"}
        self._job = job
        job.start()
        manager = context.window_manager
        self._timer = manager.event_timer_add(JOB_POLL_SECONDS, window=context.window)
        manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        job = self._job
        if event.type == "ESC" and event.value == "PRESS":
            job.cancel()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        status = job.poll()
        self._update(context, status)
        context.workspace.status_text_set(
            f"MotionNet {self.kind}: {status.message}  {status.fraction * 100:.0f} %   "
            f"[Esc] cancel")
        _redraw(context)
        if not status.done:
            return {"PASS_THROUGH"}
        job.wait()
        context.window_manager.event_timer_remove(self._timer)
        context.workspace.status_text_set(None)
        return self._end(context, job)


def _redraw(context: bpy.types.Context) -> None:
    screen = getattr(context, "screen", None)
    for area in screen.areas if screen is not None else ():
        if area.type in ("VIEW_3D", "IMAGE_EDITOR"):
            area.tag_redraw()


class MOTIONNET_OT_generate_hand_dataset(_JobOperator, bpy.types.Operator):
    """Render a synthetic data set of the chosen size from the Shadow Hand (exact labels)"""

    bl_idname = "motionnet.generate_hand_dataset"
    bl_label = "Generate Data Set"
    bl_options = {"REGISTER"}
    kind = "dataset"

    def _make_job(self, context: bpy.types.Context) -> DatasetJob:
        settings = context.scene.motionnet_handnet
        if STATE.live is not None and settings.source == "SYNTHETIC":
            raise HandNetPanelError("Live is running on the synthetic hand: stop it first")
        spec = source_spec(settings)
        if not spec.has_hand_model():
            raise HandNetPanelError(f"no Shadow Hand model (right_hand.xml) in "
                                    f"'{spec.model_dir}': set Hand Model")
        self._dataset_job: DatasetJob = handnet("jobs").DatasetJob(
            spec.synthetic_settings(), settings.dataset_count, settings.classes,
            settings.image_size, dataset_path(settings), settings.dataset_seed)
        return self._dataset_job

    def _finished(self, context: bpy.types.Context, job: BackgroundJob, status: JobStatus
                  ) -> str:
        made = self._dataset_job
        count = len(made.dataset) if made.dataset is not None else 0
        return f"data set of {count} images written to '{made.path}'"


def _dataset_loader(settings: MotionNetHandNetSettings) -> Callable[[], Dataset]:
    """A function that makes the training data set inside the job (files are read there)."""
    dataset = handnet("dataset")
    if settings.dataset_source == "FILE":
        path = dataset_path(settings)
        if not path.is_file():
            raise HandNetPanelError(f"no data set at '{path}': generate one (Data Set Size) "
                                    f"or choose the file")
        return lambda: dataset.Dataset.load(path)
    if not settings.record_folder:
        raise HandNetPanelError("choose the recorded folder (Record To) to train on")
    folder = record_folder(settings)
    sources = handnet("sources")
    config, classes = preprocess_config(settings), settings.classes
    volume = capture_volume(settings) if settings.volume_center[2] > 0 else None
    size = settings.volume_size
    return lambda: dataset.build_dataset(sources.PngFolderSource(folder), classes, config,
                                         volume, size)


class MOTIONNET_OT_train_hand_network(_JobOperator, bpy.types.Operator):
    """Train the hand network in the background; the convergence plot updates each epoch"""

    bl_idname = "motionnet.train_hand_network"
    bl_label = "Train"
    bl_options = {"REGISTER"}
    kind = "training"

    def _make_job(self, context: bpy.types.Context) -> TrainingSession:
        settings = context.scene.motionnet_handnet
        self._epochs_plotted = 0
        self._training: TrainingSession = handnet("jobs").TrainingSession(
            _dataset_loader(settings), network_params(settings), training_config(settings),
            model_path(settings))
        return self._training

    def _progress(self, context: bpy.types.Context, status: JobStatus) -> None:
        if status.epochs_done > self._epochs_plotted:
            self._epochs_plotted = status.epochs_done
            self._plot()

    def _plot(self) -> bpy.types.Image | None:
        path = self._training.write_plot(plot_path())
        if path is None:
            return None
        image = show_image(path, PLOT_IMAGE)
        image.preview_ensure().reload()  # the panel draws the preview
        return image

    def _finished(self, context: bpy.types.Context, job: BackgroundJob, status: JobStatus
                  ) -> str:
        self._plot()
        settings = context.scene.motionnet_handnet
        path = self._training.model_path
        if not settings.model_path:
            settings.model_path = str(path)
        return f"{status.message}; model '{path.name}'"


class MOTIONNET_OT_cancel_hand_job(bpy.types.Operator):
    """Stop the running data set generation or training; nothing is written"""

    bl_idname = "motionnet.cancel_hand_job"
    bl_label = "Cancel"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return STATE.job is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        if STATE.job is None:
            self.report({"WARNING"}, "no hand-network job is running")
            return {"CANCELLED"}
        STATE.job.cancel()
        return {"FINISHED"}


# -- live -----------------------------------------------------------------------------------
def _running_simulation() -> SimulationRunner | None:
    return ACTIVE["runner"]


def apply_prediction(context: bpy.types.Context, session: LiveSession) -> dict[str, float]:
    """Show the prediction and route it into the running simulation's device channels."""
    settings = context.scene.motionnet_handnet
    prediction = session.prediction
    if prediction is None or session.frame is None:
        return {}  # no step yet
    settings.live_hand_found = prediction.hand_found
    if prediction.progress is not None:
        settings.live_value = min(max(prediction.progress, 0.0), 1.0)
    values = session.route(STATE.device_values)
    runner = _running_simulation()
    if runner is not None:
        session.route(runner.device_values)
    center = session.volume.center
    if tuple(settings.volume_center) != center:
        STATE.following = True
        try:
            _set_center(settings, center)
        finally:
            STATE.following = False
    if settings.live_show_mesh:
        show_frame(context.scene, session.frame)
        segment_frame(context.scene, prediction.image)
    elif prediction.image is not None:
        show_pixels(HAND_IMAGE, prediction.image)
    found = "hand" if prediction.hand_found else "no hand (value held)"
    routed = f" -> {session.predictor.channel}" + (" (simulation)" if runner else "")
    settings.status = (f"live frame {session.count}: {settings.live_value:.3f} {found}"
                       f"{routed if values else ''}")
    return values


class MOTIONNET_OT_hand_live(bpy.types.Operator):
    """Predict the hand configuration from every frame and feed it to the chosen channel of
    the running simulation. Press again or Esc to stop"""

    bl_idname = "motionnet.hand_live"
    bl_label = "Live"
    bl_options = {"REGISTER"}

    frames: bpy.props.IntProperty(name="Frames", default=1, min=1,
                                  description="frames to process when run without a window")

    def _start(self, context: bpy.types.Context) -> LiveSession | None:
        settings = context.scene.motionnet_handnet
        if not _check_opencv(self, settings):
            return None
        busy = _synthetic_busy(settings)
        if busy:
            _fail(self, settings, HandNetPanelError(busy))
            return None
        channel = settings.live_channel
        if channel not in device_channels():
            _fail(self, settings, HandNetPanelError(f"'{channel}' is not a device channel"))
            return None
        try:
            source = feed(settings)
            frames = source.stream(settings.frame_index, settings.dataset_seed)
            first = None
            if settings.source == "SYNTHETIC":  # the synthetic view knows where the hand is
                first = frames.read()
                if first is None:
                    raise HandNetPanelError(f"{source.spec.describe()} gave no frame")
                _set_center(settings, first.extra["volume_center"])
            session: LiveSession = handnet("jobs").LiveSession(
                model_path(settings), capture_volume(settings), frames, channel,
                settings.live_cutoff, settings.live_follow)
            session.pending = first
        except _errors() as error:
            _fail(self, settings, error)
            return None
        STATE.live, STATE.live_stop = session, False
        return session

    def _step(self, context: bpy.types.Context, session: LiveSession) -> bool:
        settings = context.scene.motionnet_handnet
        reported: tuple[type[BaseException], ...] = (*_errors(), PhysicsError)
        try:
            session.step()
            apply_prediction(context, session)
        except reported as error:
            _fail(self, settings, error)
            return False
        return True

    def execute(self, context: bpy.types.Context) -> set[str]:
        session = self._start(context)
        if session is None:
            return {"CANCELLED"}
        try:
            for _ in range(self.frames):
                if not self._step(context, session):
                    return {"CANCELLED"}
        finally:
            STATE.live = None
        self.report({"INFO"}, context.scene.motionnet_handnet.status)
        return {"FINISHED"}

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if STATE.live is not None:  # the button again: stop
            STATE.live_stop = True
            return {"FINISHED"}
        if bpy.app.background or context.window is None:
            return self.execute(context)
        session = self._start(context)
        if session is None:
            return {"CANCELLED"}
        manager = context.window_manager
        self._timer = manager.event_timer_add(1.0 / LIVE_HZ, window=context.window)
        manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if STATE.live_stop or STATE.live is None or (
                event.type == "ESC" and event.value == "PRESS"):
            return self._end(context, {"FINISHED"})
        if event.type == "TIMER":
            if not self._step(context, STATE.live):
                return self._end(context, {"CANCELLED"})
            _redraw(context)
        return {"PASS_THROUGH"}

    def _end(self, context: bpy.types.Context, result: set[str]) -> set[str]:
        context.window_manager.event_timer_remove(self._timer)
        STATE.live, STATE.live_stop = None, False
        settings = context.scene.motionnet_handnet
        settings.status = f"live stopped at {settings.live_value:.3f}"
        _redraw(context)
        return result


classes = (
    MOTIONNET_OT_grab_depth_frame,
    MOTIONNET_OT_place_capture_volume,
    MOTIONNET_OT_record_depth_frames,
    MOTIONNET_OT_generate_hand_dataset,
    MOTIONNET_OT_train_hand_network,
    MOTIONNET_OT_cancel_hand_job,
    MOTIONNET_OT_hand_live,
)


@bpy.app.handlers.persistent
def _forget_on_load(*args: object) -> None:
    """Another file: its modal operators are gone, so stop their jobs and forget the frame."""
    STATE.close()


def register() -> None:
    bpy.app.handlers.load_pre.append(_forget_on_load)


def unregister() -> None:
    if _forget_on_load in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_forget_on_load)
    STATE.close()

