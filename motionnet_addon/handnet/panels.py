"""The "Kinect training" panel of the MotionNet sidebar tab (thesis chapter 6, figures 6.2-6.6):
source, capture volume, recording, data set, network, training and live use.

Drawing imports nothing heavy: a missing OpenCV shows as an alert at the top of the panel (the
operators report the same when pressed), never as a registration error.
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import bpy

from .. import loader
from ..simulation.operators import ACTIVE
from .operators import PLOT_IMAGE
from .session import STATE, model_path
from .view import HAND_IMAGE


def _draw_image(layout: bpy.types.UILayout, name: str, scale: float) -> None:
    image = bpy.data.images.get(name)
    if image is None:
        return
    preview = image.preview
    if preview is not None and preview.icon_id:
        layout.template_icon(icon_value=preview.icon_id, scale=scale)
    layout.label(text=f"{name}: {image.size[0]} x {image.size[1]} (Image Editor)",
                 icon="IMAGE_DATA")


def _props(layout: bpy.types.UILayout, settings: bpy.types.PropertyGroup, *names: str
           ) -> None:
    """The settings `names` one after another in `layout` (an aligned column or row)."""
    for name in names:
        layout.prop(settings, name)


class _HandPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "MotionNet"
    bl_parent_id = "MOTIONNET_PT_handnet"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return getattr(context.scene, "motionnet_handnet", None) is not None


class MOTIONNET_PT_handnet(bpy.types.Panel):
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "MotionNet"
    bl_label = "Kinect Training"
    bl_options = {"DEFAULT_CLOSED"}
    bl_order = 10  # below the simulation panels

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return getattr(context.scene, "motionnet_handnet", None) is not None

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet_handnet
        problem = loader.opencv_problem()
        if problem:
            box = layout.box()
            box.alert = True
            box.label(text="OpenCV (cv2) is missing: this panel cannot work", icon="ERROR")
            for start in range(0, len(problem), 60):
                box.label(text=problem[start:start + 60])
        if STATE.job is not None:
            row = layout.row(align=True)
            row.progress(factor=settings.job_fraction, text=f"{STATE.job_kind}: "
                         f"{settings.job_fraction * 100:.0f} %")
            row.operator("motionnet.cancel_hand_job", text="", icon="CANCEL")
        if settings.status:
            layout.label(text=settings.status)


class MOTIONNET_PT_handnet_source(_HandPanel, bpy.types.Panel):
    bl_label = "Source"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet_handnet
        layout.prop(settings, "source", expand=True)
        column = layout.column(align=True)
        manual = False
        if settings.source == "FOLDER":
            column.prop(settings, "folder")
            manual = True
        elif settings.source == "CAMERA":
            row = column.row(align=True)
            row.prop(settings, "camera_index")
            row.prop(settings, "camera_backend", text="")
            column.prop(settings, "camera_manual")
            manual = settings.camera_manual
        else:
            column.prop(settings, "model_dir")
            row = column.row(align=True)
            row.prop(settings, "rays")
            row.prop(settings, "geometry", text="")
        if manual:
            box = layout.box()
            box.label(text="Unit and intrinsics (a folder's camera.json wins)")
            box.prop(settings, "unit_mm")
            for pair in (("fx", "fy"), ("cx", "cy"), ("width", "height")):
                _props(box.row(align=True), settings, *pair)
        _props(layout.row(align=True), settings, "frame_index", "mesh_step")
        row = layout.row(align=True)
        row.operator("motionnet.grab_depth_frame", text="", icon="TRIA_LEFT").step = -1
        row.operator("motionnet.grab_depth_frame", icon="FILE_REFRESH").step = 0
        row.operator("motionnet.grab_depth_frame", text="", icon="TRIA_RIGHT").step = 1


class MOTIONNET_PT_handnet_volume(_HandPanel, bpy.types.Panel):
    bl_label = "Capture Volume"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet_handnet
        layout.operator("motionnet.place_capture_volume", text="Click on the Hand",
                        icon="RESTRICT_SELECT_OFF")
        layout.prop(settings, "volume_size", slider=True)
        layout.prop(settings, "volume_center")
        if settings.segmentation:
            layout.label(text=settings.segmentation)
        _draw_image(layout, HAND_IMAGE, 5.0)


class MOTIONNET_PT_handnet_record(_HandPanel, bpy.types.Panel):
    bl_label = "Record"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet_handnet
        layout.prop(settings, "record_folder")
        layout.prop(settings, "label", slider=True)
        row = layout.row(align=True)
        row.prop(settings, "record_count")
        row.operator("motionnet.record_depth_frames", icon="REC")


class MOTIONNET_PT_handnet_dataset(_HandPanel, bpy.types.Panel):
    bl_label = "Data Set"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet_handnet
        layout.prop(settings, "dataset_source", expand=True)
        if settings.dataset_source == "FILE":
            layout.prop(settings, "dataset_path")
        else:
            layout.label(text="frames and labels of the Record folder")
        layout.prop(settings, "image_size")
        box = layout.box()
        box.label(text="Synthetic Shadow Hand images")
        _props(box.row(align=True), settings, "dataset_count", "dataset_seed")
        box.operator("motionnet.generate_hand_dataset", icon="OUTLINER_OB_POINTCLOUD")


class MOTIONNET_PT_handnet_network(_HandPanel, bpy.types.Panel):
    bl_label = "Network"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet_handnet
        _props(layout.column(align=True), settings, "features", "hidden", "classes",
               "target_encoding")
        perlin = ("perlin_seeds",) if settings.init == "PERLIN" else ()
        _props(layout.column(align=True), settings, "init", *perlin, "init_seed", "init_bound")


class MOTIONNET_PT_handnet_training(_HandPanel, bpy.types.Panel):
    bl_label = "Training"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet_handnet
        _props(layout.column(align=True), settings, "learning_rate", "momentum",
               "weight_decay", "epochs")
        row = layout.row(align=True)
        row.prop(settings, "mini_batch")
        sub = row.row(align=True)
        sub.enabled = settings.mini_batch
        sub.prop(settings, "batch_size", text="Size")
        _props(layout.row(align=True), settings, "test_fraction", "train_seed")
        layout.prop(settings, "model_path")
        row = layout.row(align=True)
        training = STATE.job is not None and STATE.job_kind == "training"
        row.enabled = STATE.job is None or training
        if training:
            row.operator("motionnet.cancel_hand_job", icon="CANCEL")
        else:
            row.operator("motionnet.train_hand_network", icon="PLAY")
        _draw_image(layout, PLOT_IMAGE, 10.0)


class MOTIONNET_PT_handnet_live(_HandPanel, bpy.types.Panel):
    bl_label = "Live"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet_handnet
        layout.label(text=f"model: {model_path(settings).name}")
        row = layout.row(align=True)
        row.prop(settings, "live_channel")
        row.prop(settings, "live_cutoff", text="Hz")
        _props(layout.row(align=True), settings, "live_follow", "live_show_mesh")
        running = STATE.live is not None
        layout.operator("motionnet.hand_live", text="Stop" if running else "Live",
                        icon="PAUSE" if running else "PLAY", depress=running)
        row = layout.row()
        row.enabled = False  # a display, not an input
        row.prop(settings, "live_value", slider=True)
        layout.label(text=("hand found" if settings.live_hand_found else "no hand")
                     + (", feeding the running simulation" if ACTIVE["runner"] is not None
                        else ", no simulation running"))


classes = (
    MOTIONNET_PT_handnet,
    MOTIONNET_PT_handnet_source,
    MOTIONNET_PT_handnet_volume,
    MOTIONNET_PT_handnet_record,
    MOTIONNET_PT_handnet_dataset,
    MOTIONNET_PT_handnet_network,
    MOTIONNET_PT_handnet_training,
    MOTIONNET_PT_handnet_live,
)
