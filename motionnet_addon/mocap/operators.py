"""Motion capture in the UI: File > Import > MotionNet Motion Capture (.bvh), the retarget map
on the character (a UI list over its JSON) and the "Motion Capture" sidebar panel.

The map's stored form is JSON on the character (`object.motionnet_retarget.json`), so it
travels with the armature; `items` is the same map as a list the UI can edit, kept equal to
the JSON both ways (editing a row rewrites the JSON, setting the JSON rebuilds the rows).
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import bpy
from bpy_extras.io_utils import ImportHelper

from ...physics.mocap import CMU_MAP, CMU_SCALE, PRESETS, driven_bodies, map_from_json, map_to_json
from ...physics.mocap import MocapError as PureMocapError
from ..errors import MotionNetError
from ..ui import list_ops
from . import retarget as mocap

_syncing = False


def _store_rows(owner: bpy.types.PropertyGroup) -> None:
    """The JSON follows the rows (rows with an empty name are not in it yet)."""
    global _syncing
    pairs = {item.joint: item.body for item in owner.items if item.joint and item.body}
    _syncing = True
    try:
        owner.json = map_to_json(pairs)
    finally:
        _syncing = False


def _rows_changed(self: bpy.types.PropertyGroup, context: bpy.types.Context) -> None:
    if not _syncing:
        _store_rows(self.id_data.motionnet_retarget)


def _json_changed(self: bpy.types.PropertyGroup, context: bpy.types.Context) -> None:
    """The JSON was set: the rows follow, when it parses (a broken map is reported on use)."""
    global _syncing
    if _syncing:
        return
    try:
        mapping = map_from_json(self.json) if self.json.strip() else {}
    except PureMocapError:
        return
    _syncing = True
    try:
        self.items.clear()
        for joint, body in mapping.items():
            item = self.items.add()
            item.joint, item.body = joint, body
        self.active_index = min(self.active_index, max(len(self.items) - 1, 0))
    finally:
        _syncing = False


class MotionNetRetargetItem(bpy.types.PropertyGroup):
    """One row of the retarget map: a BVH joint and the body it drives."""

    joint: bpy.props.StringProperty(name="BVH Joint", update=_rows_changed,
                                    description="joint name in the BVH file's HIERARCHY")
    body: bpy.props.StringProperty(name="Body", update=_rows_changed,
                                   description="the character's body (bone) it drives")


class MotionNetRetargetMap(bpy.types.PropertyGroup):
    """The character's retarget map: JSON (the stored form) and its rows."""

    json: bpy.props.StringProperty(name="Retarget Map (JSON)", update=_json_changed,
                                   description='{"BVH joint": "body", ...}; empty: the CMU '
                                   'preset')
    items: bpy.props.CollectionProperty(
        type=MotionNetRetargetItem,
        description="the map's rows, BVH joint -> body, views of the JSON")
    active_index: bpy.props.IntProperty(description="the row selected in the list")


class MotionNetMocapSettings(bpy.types.PropertyGroup):
    status: bpy.props.StringProperty(name="Status", description="the last import's summary")


class MOTIONNET_UL_retarget(bpy.types.UIList):
    """BVH joint -> body rows; a body the character lacks, or one used twice, shows red."""

    def draw_item(self, context: bpy.types.Context, layout: bpy.types.UILayout,
                  data: bpy.types.PropertyGroup, item: bpy.types.PropertyGroup, icon: int,
                  active_data: bpy.types.PropertyGroup, active_property: str, index: int = 0,
                  flt_flag: int = 0) -> None:
        obj = data.id_data
        bodies = obj.data.bones if obj.type == "ARMATURE" else None
        earlier = list(data.items)[:index]
        row = layout.row(align=True)
        joint = row.row(align=True)
        joint.alert = any(other.joint == item.joint for other in earlier)
        joint.prop(item, "joint", text="", emboss=False)
        body = row.row(align=True)
        body.alert = (bodies is not None and item.body not in bodies) or any(
            other.body == item.body for other in earlier)
        if bodies is not None:
            body.prop_search(item, "body", obj.data, "bones", text="", icon="BONE_DATA")
        else:
            body.prop(item, "body", text="")


def _character(context: bpy.types.Context) -> bpy.types.Object | None:
    return context.scene.motionnet.character


def _retarget_owner(context: bpy.types.Context) -> bpy.types.PropertyGroup | None:
    obj = _character(context)
    return obj.motionnet_retarget if obj is not None else None


def _start_from_preset(context: bpy.types.Context, owner: bpy.types.PropertyGroup) -> None:
    """An empty map starts from the preset the imports use."""
    if not owner.json.strip():
        mocap.set_retarget_map(owner.id_data, CMU_MAP)


def _store_after_edit(context: bpy.types.Context, owner: bpy.types.PropertyGroup,
                      action: str) -> None:
    if action != "ADD":  # a new row is empty: it joins the JSON once it is filled in
        _store_rows(owner)


RETARGET_MAP = list_ops.declare(list_ops.ListSpec(
    "retarget_map", _retarget_owner, "items", "active_index", prepare=_start_from_preset,
    changed=_store_after_edit))
MOTIONNET_OT_retarget_map_add = list_ops.list_operator(
    RETARGET_MAP, "ADD", "motionnet.retarget_map_add", "Add Map Row",
    "Add a row to the character's retarget map")
MOTIONNET_OT_retarget_map_remove = list_ops.list_operator(
    RETARGET_MAP, "REMOVE", "motionnet.retarget_map_remove", "Remove Map Row",
    "Remove the selected row of the retarget map")


class MOTIONNET_OT_retarget_map_preset(bpy.types.Operator):
    """Replace the character's retarget map by a preset"""

    bl_idname = "motionnet.retarget_map_preset"
    bl_label = "Retarget Map Preset"
    bl_options = {"REGISTER", "UNDO"}

    preset: bpy.props.EnumProperty(
        name="Preset", description="which BVH skeleton's joint names the map is filled with "
        "(it replaces the current rows)", items=[(key, label, f"BVH joint names of {label}")
                              for key, (label, _) in PRESETS.items()])

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return _character(context) is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = _character(context)
        if obj is None:  # poll rules it out
            return {"CANCELLED"}
        label, mapping = PRESETS[self.preset]
        mocap.set_retarget_map(obj, mapping)
        self.report({"INFO"}, f"'{obj.name}': retarget map set to {label}")
        return {"FINISHED"}


class MOTIONNET_OT_import_mocap(bpy.types.Operator, ImportHelper):
    """Drive chosen joints of the scene's character from a BVH file: SampledTrajectory nodes
    in the controller routed to those joints' angles, the rest left to the controller"""

    bl_idname = "motionnet.import_mocap"
    bl_label = "Import Motion Capture"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".bvh"
    filter_glob: bpy.props.StringProperty(default="*.bvh", options={"HIDDEN"})
    scale: bpy.props.FloatProperty(
        name="Scale", default=CMU_SCALE, min=1e-6, soft_max=1.0, precision=6,
        description="metres per BVH unit: 0.056444 for CMU (inches / 0.45), 0.0254 for "
        "inches, 0.01 for centimetres")
    joints: bpy.props.EnumProperty(
        name="Joints", options={"ENUM_FLAG"}, default={"ARMS"},
        items=[("ARMS", "Arms", "shoulders and elbows"), ("HANDS", "Hands", "wrists"),
               ("SPINE", "Spine", "waist and neck"), ("LEGS", "Legs", "hips, knees, ankles")],
        description="the joint groups the mocap drives; the controller keeps the others")
    bodies: bpy.props.StringProperty(
        name="Bodies", description="comma-separated bodies to drive instead of the groups "
        "(for characters other than the default humanoid)")
    frame_first: bpy.props.IntProperty(name="First Frame", default=1, min=1,
                                       description="first BVH frame used")
    frame_last: bpy.props.IntProperty(name="Last Frame", default=0, min=0,
                                      description="last BVH frame used (0: the last)")
    sample_rate: bpy.props.EnumProperty(
        name="Samples", default="BVH",
        description="the rate the imported samples are stored at",
        items=[("BVH", "BVH Rate", "keep every BVH frame (e.g. 120 per second)"),
               ("TICK", "Tick Rate", "resample to the scene's tick rate")])
    start_time: bpy.props.FloatProperty(name="Start", default=0.0, unit="TIME_ABSOLUTE",
                                        description="when the first frame plays (s)")
    stiffness: bpy.props.FloatProperty(
        name="Stiffness", default=8.0, min=0.0, soft_max=32.0,
        description="tracking stiffness multiplier of the driven joints (1: the controller's "
        "own); mocap moves faster than the shipped controllers' gains follow")
    compensate_lag: bpy.props.BoolProperty(
        name="Compensate Servo Lag", default=True,
        description="play each joint's samples kd/kp earlier, the delay with which its PD "
        "servo follows, so the motion lands on the mocap's time")
    into: bpy.props.EnumProperty(
        name="Add To", default="COPY",
        description="which controller the mocap nodes go into",
        items=[("COPY", "Copy of Controller", "a copy of the controller, made the scene's "
                "controller; the original stays as it was"),
               ("TREE", "Controller", "the scene's controller itself (Ctrl+Z undoes it)")])
    keep_armature: bpy.props.BoolProperty(
        name="Keep BVH Armature", default=False,
        description="leave the armature Blender's importer made in the scene")

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        settings = context.scene.motionnet
        if settings.character is None or settings.tree is None:
            cls.poll_message_set("choose a character and a controller in the MotionNet panel")
            return False
        if context.mode != "OBJECT":
            cls.poll_message_set("works in Object Mode")
            return False
        return True

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "scale")
        layout.prop(self, "joints")
        layout.prop(self, "bodies")
        column = layout.column(align=True)
        column.prop(self, "frame_first")
        column.prop(self, "frame_last")
        layout.prop(self, "sample_rate")
        layout.prop(self, "start_time")
        layout.prop(self, "stiffness")
        layout.prop(self, "compensate_lag")
        layout.prop(self, "into")
        layout.prop(self, "keep_armature")

    def execute(self, context: bpy.types.Context) -> set[str]:
        window_manager = context.window_manager
        window_manager.progress_begin(0, 1)
        try:
            result = mocap.import_mocap(
                context, self.filepath,
                bodies=driven_bodies(sorted(self.joints), self.bodies),
                scale=self.scale, frames=(self.frame_first, self.frame_last),
                rate=self.sample_rate, start=self.start_time, stiffness=self.stiffness,
                compensate_lag=self.compensate_lag, into=self.into,
                keep_armature=self.keep_armature)
        except (MotionNetError, OSError) as error:
            self.report({"ERROR"}, f"cannot import motion capture {self.filepath}: {error}")
            return {"CANCELLED"}
        finally:
            window_manager.progress_end()
        space: bpy.types.Space | None = getattr(context, "space_data", None)
        if space is not None and getattr(space, "tree_type", "") == "MotionNetTree":
            space.node_tree = result.tree
        text = result.summary()
        context.scene.motionnet_mocap.status = text
        for note in result.retarget.notes:
            self.report({"WARNING"}, note)
        self.report({"INFO"}, text)
        return {"FINISHED"}


class MOTIONNET_PT_mocap(bpy.types.Panel):
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "MotionNet"
    bl_label = "Motion Capture"
    bl_order = 10  # after the panels of panels.py (order 0), though registered before them
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        obj = _character(context)
        if obj is None:
            layout.label(text="Choose a character first", icon="INFO")
            return
        owner = obj.motionnet_retarget
        layout.label(text="Retarget map: BVH joint -> body")
        if not owner.json.strip():
            layout.label(text="None on the character: imports use the CMU preset",
                         icon="INFO")
        row = layout.row()
        row.template_list("MOTIONNET_UL_retarget", "", owner, "items", owner, "active_index",
                          rows=4)
        column = row.column(align=True)
        column.operator("motionnet.retarget_map_add", icon="ADD", text="")
        column.operator("motionnet.retarget_map_remove", icon="REMOVE", text="")
        layout.operator_menu_enum("motionnet.retarget_map_preset", "preset",
                                  text="Preset", icon="PRESET")
        layout.operator("motionnet.import_mocap", text="Import BVH...", icon="IMPORT")
        status = context.scene.motionnet_mocap.status
        if status:
            layout.label(text=status)


def _import_menu(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    self.layout.operator(MOTIONNET_OT_import_mocap.bl_idname,
                         text="MotionNet Motion Capture (.bvh)")


classes = (MotionNetRetargetItem, MotionNetRetargetMap, MotionNetMocapSettings,
           MOTIONNET_UL_retarget, MOTIONNET_OT_retarget_map_add,
           MOTIONNET_OT_retarget_map_remove, MOTIONNET_OT_retarget_map_preset,
           MOTIONNET_OT_import_mocap, MOTIONNET_PT_mocap)


def register() -> None:
    bpy.types.Object.motionnet_retarget = bpy.props.PointerProperty(
        type=MotionNetRetargetMap, description="which BVH joint drives which body of this "
        "character")
    bpy.types.Scene.motionnet_mocap = bpy.props.PointerProperty(
        type=MotionNetMocapSettings, description="the Motion Capture panel's state")
    bpy.types.TOPBAR_MT_file_import.append(_import_menu)


def unregister() -> None:
    bpy.types.TOPBAR_MT_file_import.remove(_import_menu)
    del bpy.types.Scene.motionnet_mocap
    del bpy.types.Object.motionnet_retarget
