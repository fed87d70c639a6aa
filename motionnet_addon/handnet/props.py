"""`scene.motionnet_handnet`: the Kinect Training panel's settings (thesis chapter 6): the depth
source, the capture volume, recording, the data set, the network, training and live use."""

from __future__ import annotations

import bpy

from ...node_tree.channels import FEEDBACK_CHANNELS
from .. import loader
from .session import STATE, capture_volume
from .view import cube_object, place_cube, segment_frame

# The synthetic source's default hand, shipped with the extension (handnet/models/README.md)
SHADOW_HAND = loader.EXTENSION_ROOT / "handnet" / "models" / "shadow_hand"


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


classes = (MotionNetHandNetSettings,)


def register() -> None:
    bpy.types.Scene.motionnet_handnet = bpy.props.PointerProperty(
        type=MotionNetHandNetSettings, description="the Kinect Training panel's settings: "
        "depth source, capture volume, data set, network, training and live use")


def unregister() -> None:
    del bpy.types.Scene.motionnet_handnet
