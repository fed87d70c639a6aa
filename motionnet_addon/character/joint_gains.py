"""Per-joint tracking gains of a character (the Simulation panel's joint list).

The character JSON on the armature (`object.motionnet.character_json`) stays the one source of
truth: `object.motionnet_joint_gains` is a list of joint names whose kp, kd and torque limit
are views (getters and setters) of that JSON, so an edit goes into the description the next
run builds its Simulation from, and is saved with the .blend. A value outside a property's
bounds, or not finite, is refused and leaves the JSON as it was (Blender's UI clamps to the
bounds first; a script assigning out of range changes nothing).

The gains the character came with are kept once, when its list is first built
(`motionnet_joint_gains_defaults`), so "Reset to Defaults" can restore them. A character whose
bodies or joints changed otherwise (a new import) gets its defaults taken again.
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_UL_list) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import replace

import bpy
import numpy as np

from ...physics import character_json
from ...physics.errors import ModelError

KP_MAX = 1.0e6
KD_MAX = 1.0e5
TORQUE_MAX = 1.0e5
TORQUE_MIN = 1.0e-3
GAIN_FIELDS = ("kp", "kd", "torque_limit")

_CACHE: dict[int, tuple[str, dict[str, dict]]] = {}  # session_uid -> (json text, joints)


# -- reading and writing the character JSON -------------------------------------------------
def _joints(obj) -> dict[str, dict]:
    """Each jointed body's joint as a JSON dict, by body name ({} if the JSON cannot be read).

    Getters run on every redraw, so the parsed JSON is cached per object and JSON text.
    """
    text = obj.motionnet.character_json
    cached = _CACHE.get(obj.session_uid)
    if cached is not None and cached[0] == text:
        return cached[1]
    try:
        data = json.loads(text)
        joints = {body["name"]: body["joint"] for body in data["bodies"]
                  if isinstance(body.get("joint"), dict)}
    except (ValueError, KeyError, TypeError):
        joints = {}
    _CACHE[obj.session_uid] = (text, joints)
    return joints


def joint_names(obj) -> list[str]:
    """The character's jointed bodies, in description order (the list's rows)."""
    return list(_joints(obj))


def _as_float32_text(value: float) -> float:
    """The shortest decimal that Blender's float32 field shows as `value`: an edit of 250.3
    is stored as 250.3, not 250.3000030517578."""

    return float(str(np.float32(value)))


def set_gains(obj, body: str, **changes) -> bool:
    """Replace some of `kp`, `kd` (None: 2*sqrt(kp)) and `torque_limit` of one joint in the
    character JSON, through physics.character (so the result is a valid character).

    Returns False, changing nothing, if the JSON or the result is not a valid character.
    """


    try:
        character = character_json.loads(obj.motionnet.character_json)
        bodies = tuple(replace(b, joint=replace(b.joint, **changes))
                       if b.name == body and b.joint is not None else b
                       for b in character.bodies)
        if bodies == character.bodies:
            return False
        text = character_json.dumps(replace(character, bodies=bodies))  # validates
    except (ModelError, ValueError, KeyError, TypeError):
        return False
    obj.motionnet.character_json = text
    return True


def _structure_digest(obj) -> str:
    """A digest of the character without its gains: changes when it is another character."""
    try:
        data = json.loads(obj.motionnet.character_json)
        for body in data["bodies"]:
            if isinstance(body.get("joint"), dict):
                for name in GAIN_FIELDS:
                    body["joint"].pop(name, None)
    except (ValueError, KeyError, TypeError):
        return ""
    return hashlib.sha1(json.dumps(data, sort_keys=True).encode()).hexdigest()


def _gains_snapshot(obj) -> dict[str, list]:
    return {name: [joint.get(field) for field in GAIN_FIELDS]
            for name, joint in _joints(obj).items()}


def defaults(obj) -> dict[str, list]:
    """The gains the character came with: {body: [kp, kd or None, torque_limit]}."""
    try:
        return json.loads(obj.motionnet_joint_gains_defaults)["gains"]
    except (ValueError, KeyError, TypeError):
        return {}


def in_sync(obj) -> bool:
    """Does the list show exactly this character's joints?"""
    return [item.name for item in obj.motionnet_joint_gains] == joint_names(obj)


def sync(obj) -> None:
    """Build the list for the character's joints; take its defaults if it is new."""
    digest = _structure_digest(obj)
    try:
        known = json.loads(obj.motionnet_joint_gains_defaults).get("structure")
    except (ValueError, AttributeError):
        known = None
    if known != digest:
        obj.motionnet_joint_gains_defaults = json.dumps(
            {"structure": digest, "gains": _gains_snapshot(obj)})
    if not in_sync(obj):
        items = obj.motionnet_joint_gains
        items.clear()
        for name in joint_names(obj):
            items.add().name = name
        obj.motionnet_joint_gains_index = min(obj.motionnet_joint_gains_index,
                                              max(len(items) - 1, 0))


def reset(obj) -> int:
    """Restore every joint's default gains; the number of joints changed."""
    changed = 0
    for name, (kp, kd, torque_limit) in defaults(obj).items():
        if set_gains(obj, name, kp=kp, kd=kd, torque_limit=torque_limit):
            changed += 1
    return changed


_PENDING: dict = {}  # object name -> its timer function, not run yet


def request_sync(obj) -> None:
    """Sync soon (a panel's draw may not write data): once, from a timer."""
    name = obj.name
    if name in _PENDING:
        return

    def run() -> None:
        _PENDING.pop(name, None)
        target = bpy.data.objects.get(name)
        if target is not None and target.type == "ARMATURE" and target.motionnet.is_character:
            sync(target)

    _PENDING[name] = run
    bpy.app.timers.register(run, first_interval=0.0)


def cancel_pending_syncs() -> None:
    """Drop the timers not run yet: after unregister they would find no properties, and
    Blender 4.5 as a Python module hangs at exit on a pending timer (background Blender never
    runs them)."""
    for run in _PENDING.values():
        if bpy.app.timers.is_registered(run):
            bpy.app.timers.unregister(run)
    _PENDING.clear()


# -- the list items: views of the JSON ------------------------------------------------------
def _joint(item) -> dict:
    return _joints(item.id_data).get(item.name, {})


def _accept(value: float, low: float, high: float) -> bool:
    return math.isfinite(value) and low <= value <= high


def _get_kp(item) -> float:
    return float(_joint(item).get("kp", 0.0))


def _set_kp(item, value: float) -> None:
    if _accept(value, 0.0, KP_MAX):
        set_gains(item.id_data, item.name, kp=_as_float32_text(value))


def _get_kd(item) -> float:
    joint = _joint(item)
    kd = joint.get("kd")
    return float(2.0 * math.sqrt(max(joint.get("kp", 0.0), 0.0)) if kd is None else kd)


def _set_kd(item, value: float) -> None:
    if _accept(value, 0.0, KD_MAX):
        set_gains(item.id_data, item.name, kd=_as_float32_text(value))


def _get_kd_auto(item) -> bool:
    return _joint(item).get("kd") is None


def _set_kd_auto(item, value: bool) -> None:
    if value:
        set_gains(item.id_data, item.name, kd=None)
    elif _get_kd_auto(item):  # keep today's damping, now as an explicit number
        set_gains(item.id_data, item.name, kd=_get_kd(item))


def _get_torque(item) -> float:
    return float(_joint(item).get("torque_limit", 0.0))


def _set_torque(item, value: float) -> None:
    if _accept(value, TORQUE_MIN, TORQUE_MAX):
        set_gains(item.id_data, item.name, torque_limit=_as_float32_text(value))


class MotionNetJointGain(bpy.types.PropertyGroup):
    """One joint (named by its body) of the character; its numbers live in the JSON."""

    kp: bpy.props.FloatProperty(
        name="kp", min=0.0, max=KP_MAX, soft_max=2000.0, get=_get_kp, set=_set_kp,
        description="tracking stiffness of the joint's PD servo (N m / rad)")
    kd: bpy.props.FloatProperty(
        name="kd", min=0.0, max=KD_MAX, soft_max=200.0, get=_get_kd, set=_set_kd,
        description="tracking damping (N m s / rad); 2*sqrt(kp) unless set")
    kd_auto: bpy.props.BoolProperty(
        name="Auto kd", get=_get_kd_auto, set=_set_kd_auto,
        description="damping follows the stiffness: kd = 2*sqrt(kp) (thesis)")
    torque_limit: bpy.props.FloatProperty(
        name="Torque Limit", min=TORQUE_MIN, max=TORQUE_MAX, soft_max=1000.0,
        get=_get_torque, set=_set_torque,
        description="largest torque the joint's servo applies, per degree of freedom (N m)")


class MOTIONNET_UL_joint_gains(bpy.types.UIList):
    """A joint per row: kp, kd (greyed while it follows kp) and the torque limit."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_property,
                  index=0, flt_flag=0) -> None:
        split = layout.split(factor=0.34, align=True)
        split.label(text=item.name)
        row = split.row(align=True)
        row.prop(item, "kp", text="", emboss=False)
        sub = row.row(align=True)
        sub.active = not item.kd_auto
        sub.prop(item, "kd", text="", emboss=False)
        row.prop(item, "torque_limit", text="", emboss=False)


def _character(context):
    obj = context.scene.motionnet.character
    if obj is None or obj.type != "ARMATURE" or not obj.motionnet.is_character:
        return None
    return obj


class _CharacterGainsOperator:
    """An edit of the scene character's gains: only on a MotionNet character, undoable."""

    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context) -> bool:
        return _character(context) is not None


class MOTIONNET_OT_joint_gains_sync(_CharacterGainsOperator, bpy.types.Operator):
    """Show the character's joints in the gains list (after its description changed)"""

    bl_idname = "motionnet.joint_gains_sync"
    bl_label = "Refresh Joint Gains"

    def execute(self, context):
        obj = _character(context)
        sync(obj)
        if not obj.motionnet_joint_gains:
            self.report({"ERROR"}, f"'{obj.name}': its character description has no joints "
                                   f"that can be read")
            return {"CANCELLED"}
        return {"FINISHED"}


class MOTIONNET_OT_joint_gains_reset(_CharacterGainsOperator, bpy.types.Operator):
    """Restore the kp, kd and torque limit every joint of the character came with"""

    bl_idname = "motionnet.joint_gains_reset"
    bl_label = "Reset to Defaults"

    def execute(self, context):
        obj = _character(context)
        sync(obj)
        changed = reset(obj)
        self.report({"INFO"}, f"'{obj.name}': default gains restored on {changed} joint"
                              f"{'s' * (changed != 1)}")
        return {"FINISHED"}


def draw(layout, context) -> None:
    """The joint list with the active joint's details (the Simulation panel's sub-panel)."""
    obj = _character(context)
    if obj is None:
        layout.label(text="Choose a character first")
        return
    if not in_sync(obj):
        request_sync(obj)
        layout.operator(MOTIONNET_OT_joint_gains_sync.bl_idname, icon="FILE_REFRESH")
        return
    header = layout.split(factor=0.34, align=True)
    header.label(text="Joint")
    row = header.row(align=True)
    for text in ("kp", "kd", "Torque"):
        row.label(text=text)
    layout.template_list("MOTIONNET_UL_joint_gains", "", obj, "motionnet_joint_gains", obj,
                         "motionnet_joint_gains_index", rows=5)
    items = obj.motionnet_joint_gains
    if 0 <= obj.motionnet_joint_gains_index < len(items):
        item = items[obj.motionnet_joint_gains_index]
        column = layout.column(align=True)
        column.prop(item, "kp")
        row = column.row(align=True)
        row.prop(item, "kd")
        row.prop(item, "kd_auto", text="", icon="LINKED" if item.kd_auto else "UNLINKED")
        column.prop(item, "torque_limit")
    layout.operator(MOTIONNET_OT_joint_gains_reset.bl_idname, icon="LOOP_BACK")


classes = (MotionNetJointGain, MOTIONNET_UL_joint_gains, MOTIONNET_OT_joint_gains_sync,
           MOTIONNET_OT_joint_gains_reset)


def register() -> None:
    bpy.types.Object.motionnet_joint_gains = bpy.props.CollectionProperty(
        type=MotionNetJointGain, name="Joint Gains",
        description="the character's joints with their tracking gains (kp, kd, torque limit), "
        "kept in its character description")
    bpy.types.Object.motionnet_joint_gains_index = bpy.props.IntProperty(
        name="Active Joint", min=0, description="the joint selected in the joint gains list")
    bpy.types.Object.motionnet_joint_gains_defaults = bpy.props.StringProperty(
        name="Default Gains", options={"HIDDEN"},
        description="the gains the character came with (JSON), for Reset to Defaults")


def unregister() -> None:
    del bpy.types.Object.motionnet_joint_gains_defaults
    del bpy.types.Object.motionnet_joint_gains_index
    del bpy.types.Object.motionnet_joint_gains
    _CACHE.clear()
    cancel_pending_syncs()
