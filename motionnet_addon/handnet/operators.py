"""The "Kinect training" operators and settings (thesis chapter 6): grab a depth frame as a mesh,
place and size the capture volume, record labelled frames, generate a synthetic data set, train
the network in the background, and run it live into a motion network's device channel.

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

from ...node_tree.channels import FEEDBACK_CHANNELS
from ...physics.errors import PhysicsError
from .. import loader
from ..simulation.operators import ACTIVE
from ..ui.plots import show_image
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
    MESH_OBJECT,
    cube_object,
    depth_object,
    pick_on_mesh,
    place_cube,
    set_depth_mesh,
    set_hand_vertices,
    show_pixels,
)

if TYPE_CHECKING:
    from ...handnet.camera import DepthFrame
    from ...handnet.dataset import Dataset
    from ...handnet.jobs import BackgroundJob, DatasetJob, JobStatus, LiveSession, TrainingSession
    from ...handnet.sources import Recorder
    from ..simulation.runner import SimulationRunner

PLOT_IMAGE = "MotionNet Convergence"
HAND_IMAGE = "MotionNet Hand Image"
JOB_POLL_SECONDS = 0.1
LIVE_HZ = 30.0
# The synthetic source's default hand, shipped with the extension (handnet/models/README.md)
SHADOW_HAND = loader.EXTENSION_ROOT / "handnet" / "models" / "shadow_hand"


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


def device_channels() -> tuple[str, ...]:
    """Feedback channels a device feeds (node_tree declares them; physics reads them)."""
    return tuple(name for name, spec in FEEDBACK_CHANNELS.items() if spec.source == "device")


# -- settings -------------------------------------------------------------------------------
def _volume_changed(self: MotionNetHandNetSettings, context: bpy.types.Context) -> None:
    """Slider or centre moved: move the cube, re-segment the frame on display."""
    scene = self.id_data
    place_cube(cube_object(scene), self.volume_center, self.volume_size)
    if STATE.following or loader.opencv_problem():
        return
    if STATE.live is not None:
        STATE.live.predictor.set_volume(capture_volume(self))
    segment_frame(scene)


def segment_frame(scene: bpy.types.Scene, image: np.ndarray | None = None) -> int:
    """Segment the frame on display in the capture volume: mark the hand on the mesh, show
    the network's N x N image (`image` when Live has made it already); returns the number of
    hand points (0: none)."""
    settings = scene.motionnet_handnet
    frame = STATE.frame
    if frame is None:
        settings.hand_points = 0
        return 0
    preprocess = handnet("preprocess")
    errors = handnet("errors")
    obj = depth_object(scene)
    volume, config = capture_volume(settings), preprocess_config(settings)
    try:
        if image is None:
            hand = preprocess.preprocess(frame, volume, config)
            segmentation, image = hand.segmentation, hand.image
        else:
            segmentation = preprocess.segment(frame, volume, config)
    except (errors.SegmentationError, ValueError) as error:
        settings.hand_points = 0
        settings.segmentation = str(error)
        if STATE.vertex_pixels is not None and len(obj.data.vertices) == len(
                STATE.vertex_pixels):
            set_hand_vertices(obj, np.zeros(len(STATE.vertex_pixels), bool))
        return 0
    pixels = STATE.vertex_pixels
    if pixels is not None and len(obj.data.vertices) == len(pixels):
        set_hand_vertices(obj, segmentation.mask[pixels[:, 1], pixels[:, 0]])
    settings.hand_points = len(segmentation.points)
    extent = segmentation.extent()
    settings.segmentation = (f"{settings.hand_points} hand points, {extent[0] * 100:.0f} x "
                             f"{extent[1] * 100:.0f} cm")
    show_pixels(HAND_IMAGE, image)
    return settings.hand_points


def show_frame(scene: bpy.types.Scene, frame: DepthFrame) -> tuple[int, int]:
    """Show a frame as the depth mesh (every `mesh_step`-th pixel); returns its counts."""
    settings = scene.motionnet_handnet
    vertices, triangles = handnet("mesh").depth_mesh(frame, settings.mesh_step)
    obj = depth_object(scene)
    set_depth_mesh(obj, vertices, triangles)
    intr = frame.intrinsics
    pixels = np.rint(intr.project(vertices)).astype(np.intp) if len(vertices) else \
        np.zeros((0, 2), np.intp)
    pixels[:, 0] = np.clip(pixels[:, 0], 0, intr.width - 1)
    pixels[:, 1] = np.clip(pixels[:, 1], 0, intr.height - 1)
    STATE.frame, STATE.vertex_pixels = frame, pixels
    place_cube(cube_object(scene), settings.volume_center, settings.volume_size)
    return len(vertices), len(triangles)


def _set_center(settings: MotionNetHandNetSettings, center: Sequence[float]) -> None:
    settings.volume_center = tuple(float(c) for c in center)  # the update re-segments


def _synthetic_busy(settings: MotionNetHandNetSettings) -> str:
    if settings.source == "SYNTHETIC" and STATE.job is not None and STATE.job_kind == "dataset":
        return "the synthetic hand is rendering a data set: wait for it or cancel it"
    return ""


_DEVICE_ITEMS: list[tuple[str, str, str]] = []  # Blender needs the strings kept alive


def _device_items(self: MotionNetHandNetSettings, context: bpy.types.Context | None
                  ) -> list[tuple[str, str, str]]:
    if not _DEVICE_ITEMS:
        _DEVICE_ITEMS.extend((name, name, f"the '{name}' device feedback channel")
                             for name in device_channels())
    return _DEVICE_ITEMS or [("NONE", "none", "no device channel is declared")]


def _default_model_dir() -> str:
    return str(SHADOW_HAND) if (SHADOW_HAND / "right_hand.xml").is_file() else ""


class MotionNetHandNetSettings(bpy.types.PropertyGroup):
    # source
    source: bpy.props.EnumProperty(name="Source", description="where the depth frames come "
                                   "from", items=[
        ("FOLDER", "Folder", "a recorded folder of 16-bit depth PNGs"),
        ("CAMERA", "Camera", "a depth camera through OpenCV (raw 16-bit depth only)"),
        ("SYNTHETIC", "Synthetic Hand", "the MuJoCo Shadow Hand, ray-cast")], default="FOLDER")
    folder: bpy.props.StringProperty(name="Folder", subtype="DIR_PATH",
                                     description="16-bit depth PNGs; their camera.json gives "
                                     "unit and intrinsics, else the values below")
    unit_mm: bpy.props.FloatProperty(name="Depth Unit (mm)", default=0.125, min=1e-4,
                                     precision=4, description="millimetres per depth value "
                                     "(SR305: 0.125, Kinect/D4xx: 1)")
    fx: bpy.props.FloatProperty(name="fx", default=476.007, min=1.0,
                                description="focal length of the depth camera along x "
                                "(pixels)")
    fy: bpy.props.FloatProperty(name="fy", default=476.007, min=1.0,
                                description="focal length of the depth camera along y "
                                "(pixels)")
    cx: bpy.props.FloatProperty(name="cx", default=313.683,
                                description="image column the camera's optical axis passes "
                                "through (principal point x, pixels)")
    cy: bpy.props.FloatProperty(name="cy", default=242.755,
                                description="image row the camera's optical axis passes "
                                "through (principal point y, pixels)")
    width: bpy.props.IntProperty(name="Width", default=640, min=1,
                                 description="width of the depth images (pixels)")
    height: bpy.props.IntProperty(name="Height", default=480, min=1,
                                  description="height of the depth images (pixels)")
    camera_index: bpy.props.IntProperty(name="Camera", default=0, min=0,
                                        description="which depth camera to open (OpenCV's "
                                        "device number; 0: the first)")
    camera_backend: bpy.props.EnumProperty(name="Backend", description="the OpenCV capture "
                                           "backend the depth camera is opened with", items=[
        ("AUTO", "Auto", "try OBSENSOR, OpenNI2, V4L2"), ("OBSENSOR", "Orbbec", ""),
        ("OPENNI2", "OpenNI2", ""), ("V4L2", "V4L2 raw", "Z16/Y16 raw depth")], default="AUTO")
    camera_manual: bpy.props.BoolProperty(name="Give Unit and Intrinsics", default=False,
                                          description="V4L2 devices report neither")
    model_dir: bpy.props.StringProperty(name="Hand Model", subtype="DIR_PATH",
                                        default=_default_model_dir(),
                                        description="folder of the Shadow Hand's right_hand.xml")
    rays: bpy.props.IntProperty(name="Rays", default=64, min=8, max=512,
                                description="rays per side around the capture volume")
    geometry: bpy.props.EnumProperty(name="Geometry", description="which shapes of the hand "
                                     "model the depth rays hit", items=[
        ("VISUAL", "Visual", "the detailed meshes"),
        ("COLLISION", "Collision", "capsules and boxes: faster, coarser")], default="VISUAL")
    frame_index: bpy.props.IntProperty(name="Frame", default=0, min=0,
                                       description="folder frame, or synthetic seed")
    mesh_step: bpy.props.IntProperty(name="Mesh Step", default=2, min=1, max=16,
                                     description="every n-th pixel becomes a vertex")
    # capture volume
    volume_center: bpy.props.FloatVectorProperty(
        name="Centre", size=3, subtype="TRANSLATION", unit="LENGTH", default=(0.0, 0.0, 0.5),
        update=_volume_changed, description="in the camera frame (x right, y down, z forward)")
    volume_size: bpy.props.FloatProperty(name="Size", default=0.25, min=0.02, max=2.0,
                                         soft_max=0.6, unit="LENGTH", update=_volume_changed,
                                         description="edge of the capture cube")
    hand_points: bpy.props.IntProperty(name="Hand Points", default=0,
                                       description="depth points of the frame on display found "
                                       "in the capture volume: the hand (read-only)")
    segmentation: bpy.props.StringProperty(name="Segmentation",
                                           description="the hand found in the frame on display "
                                           "(points and size), or why none was (read-only)")
    # record
    record_folder: bpy.props.StringProperty(name="Record To", subtype="DIR_PATH",
                                            description="folder Record writes labelled depth "
                                            "frames into; Recorded Folder trains on it")
    label: bpy.props.FloatProperty(name="Progress", default=0.0, min=0.0, max=1.0,
                                   subtype="FACTOR", description="the label recorded with the "
                                   "frames: 0 one extreme posture, 1 the other")
    record_count: bpy.props.IntProperty(name="Frames", default=1, min=1, max=10000,
                                        description="how many frames one press of Record "
                                        "records")
    # data set
    dataset_source: bpy.props.EnumProperty(name="Train On", description="the images the "
                                           "network is trained on", items=[
        ("FILE", "Data Set File", "a data set file (e.g. the generated synthetic one)"),
        ("RECORDED", "Recorded Folder", "the labelled frames of the record folder")],
        default="FILE")
    dataset_path: bpy.props.StringProperty(name="Data Set", subtype="FILE_PATH",
                                           description="empty: the cache folder")
    dataset_count: bpy.props.IntProperty(name="Data Set Size", default=1500, min=1,
                                         max=1_000_000,
                                         description="how many images Generate Data Set "
                                         "renders of the synthetic hand")
    dataset_seed: bpy.props.IntProperty(name="Seed", default=0, min=0,
                                        description="random seed of the synthetic hand's "
                                        "postures: the same seed renders the same data set "
                                        "(Live on the synthetic hand uses it too)")
    image_size: bpy.props.IntProperty(name="Image Size", default=32, min=8, max=128,
                                      description="the network sees N x N images")
    # network
    hidden: bpy.props.IntProperty(name="Hidden Units", default=200, min=1, max=10000,
                                  description="number of units in the network's hidden layer")
    classes: bpy.props.IntProperty(name="Outputs", default=7, min=1, max=64,
                                   description="progress classes (output units)")
    init: bpy.props.EnumProperty(name="Initialisation", description="how the network's "
                                 "starting weights are drawn", items=[
        ("UNIFORM", "Uniform", "uniform random weights"),
        ("PERLIN", "Perlin", "Perlin noise over rows and columns (thesis 6.4.3)")],
        default="UNIFORM")
    init_seed: bpy.props.IntProperty(name="Init Seed", default=0, min=0,
                                     description="random seed of the starting weights")
    perlin_seeds: bpy.props.IntProperty(name="Perlin Seeds", default=10, min=2, max=1000,
                                        description="Perlin noise nodes along each side of a "
                                        "weight matrix: more nodes, less alike neighbouring "
                                        "weights")
    init_bound: bpy.props.FloatProperty(name="Init Bound", default=0.05, min=1e-6,
                                        description="weights start in [-bound, bound]")
    features: bpy.props.EnumProperty(name="Inputs", description="what the network is given "
                                     "of each N x N hand image", items=[
        ("DEPTH", "Depth", "the N x N depth values (the thesis)"),
        ("HOG", "HOG", "histograms of oriented gradients (thesis 6.6)")], default="DEPTH")
    target_encoding: bpy.props.EnumProperty(name="Targets", description="how a progress "
                                            "class is written as the outputs the network "
                                            "learns", items=[
        ("ONE_HOT", "One-Hot", "the thesis's binary vectors"),
        ("GAUSSIAN", "Gaussian", "smoothed over neighbouring classes (thesis 6.6)")],
        default="ONE_HOT")
    # training
    learning_rate: bpy.props.FloatProperty(name="Learning Rate", default=0.02, min=1e-6,
                                           precision=4, description="size of each weight "
                                           "update along the error gradient")
    momentum: bpy.props.FloatProperty(name="Momentum", default=0.5, min=0.0, max=0.999,
                                      description="share of the previous weight change added "
                                      "to the next (0: none)")
    weight_decay: bpy.props.FloatProperty(name="Weight Decay", default=0.0, min=0.0,
                                          precision=4, description="how strongly every update "
                                          "pulls the weights towards zero (0: not at all)")
    epochs: bpy.props.IntProperty(name="Epochs", default=30, min=1, max=100000,
                                  description="how many times training goes through all the "
                                  "training images")
    mini_batch: bpy.props.BoolProperty(name="Mini-Batch", default=False,
                                       description="average gradients over batches instead "
                                       "of the thesis's per-pattern updates")
    batch_size: bpy.props.IntProperty(name="Batch Size", default=32, min=2,
                                      description="images per mini-batch (with Mini-Batch on)")
    test_fraction: bpy.props.FloatProperty(name="Test Share", default=0.2, min=0.0, max=0.9,
                                           subtype="FACTOR",
                                           description="share of the data set kept out of "
                                           "training to measure the test error")
    train_seed: bpy.props.IntProperty(name="Shuffle Seed", default=0, min=0,
                                      description="random seed of the training/test split and "
                                      "of the order images are shown in each epoch")
    model_path: bpy.props.StringProperty(name="Model", subtype="FILE_PATH",
                                         description="the trained network (empty: the cache "
                                         "folder)")
    # live
    live_channel: bpy.props.EnumProperty(name="Channel", items=_device_items,
                                         description="the device channel Feedback nodes read")
    live_cutoff: bpy.props.FloatProperty(name="Smoothing (Hz)", default=2.0, min=0.01,
                                         description="low-pass cutoff of the prediction")
    live_follow: bpy.props.BoolProperty(name="Follow the Hand", default=True,
                                        description="move the capture volume with the hand "
                                        "as it moves")
    live_show_mesh: bpy.props.BoolProperty(name="Show Each Frame", default=True,
                                           description="redraw the depth mesh for every live "
                                           "frame (off: only the hand image, faster)")
    live_value: bpy.props.FloatProperty(name="Prediction", default=0.0, min=0.0, max=1.0,
                                        subtype="FACTOR",
                                        description="the network's latest prediction of the "
                                        "hand's progress, 0 to 1; held while no hand is found "
                                        "(read-only)")
    live_hand_found: bpy.props.BoolProperty(name="Hand Found", default=False,
                                            description="whether the last live frame had a "
                                            "hand in the capture volume (read-only)")
    status: bpy.props.StringProperty(name="Status",
                                     description="what the last hand-network action did, or "
                                     "why it failed (read-only)")
    job_fraction: bpy.props.FloatProperty(name="Progress", default=0.0, min=0.0, max=1.0,
                                          subtype="FACTOR",
                                          description="how far the running data set "
                                          "generation or training is (read-only)")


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
    MotionNetHandNetSettings,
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
    bpy.types.Scene.motionnet_handnet = bpy.props.PointerProperty(
        type=MotionNetHandNetSettings, description="the Kinect Training panel's settings: "
        "depth source, capture volume, data set, network, training and live use")
    bpy.app.handlers.load_pre.append(_forget_on_load)


def unregister() -> None:
    if _forget_on_load in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_forget_on_load)
    STATE.close()
    del bpy.types.Scene.motionnet_handnet

