"""Per-joint tracking gains of a character (the Simulation panel's joint list).

`object.motionnet_joint_gains` holds one item per jointed body of the character, in description
order, and each item stores its joint's kp, kd and torque limit, and the gains the character came
with (its defaults), as properties of its own: they are saved in the .blend, undone with Ctrl Z,
animated and edited like any Blender property. The character description
(`object.motionnet.character_json`) is not rewritten by an edit: it stays what the character was
made or imported with, and the run applies the list onto it (`with_gains`, from
`armature.character_of`), so Simulate, Bake and the command line all simulate the edited gains.

The numbers are kept in double precision (`ui.exact`: the RNA property is a getter/setter view
of a double ID property), so an unedited joint simulates with exactly the description's gains;
an edit is stored as the shortest decimal of the float32 the field shows (250.3, not
250.3000030517578). A value outside a property's bounds, or not finite, is refused and leaves
the value as it was (Blender's UI clamps to the bounds first; a script assigning out of range
changes nothing). kd follows the stiffness (`kd = 2*sqrt(kp)`, the description's None) while
`kd_auto` is on; setting kd turns it off.

The list is built from the character's description when the character is made or imported,
and again whenever the description changes (`props.py` calls `sync`): a list built from
another description, or whose rows were changed, is out of date (`in_sync`) and is neither shown
nor applied until it is built again.
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_UL_list) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Iterable
from dataclasses import replace

import bpy
import numpy as np

from ...physics import character_json
from ...physics.character import Character, Joint
from ...physics.errors import ModelError
from ..ui import exact

KP_MAX = 1.0e6
KD_MAX = 1.0e5
TORQUE_MAX = 1.0e5
TORQUE_MIN = 1.0e-3


# -- the list and the character description -------------------------------------------------
def _fingerprint(text: str, names: Iterable[str]) -> str:
    """What a list is built from: the description's text and the list's rows."""
    digest = hashlib.sha1(text.encode())
    for name in names:
        digest.update(b"\0" + name.encode())
    return digest.hexdigest()


def _description(obj: bpy.types.Object) -> Character | None:
    """The character the object's description holds, None if it cannot be read."""
    try:
        return character_json.loads(obj.motionnet.character_json)
    except (ModelError, ValueError, KeyError, TypeError):
        return None


def in_sync(obj: bpy.types.Object) -> bool:
    """Was the list built from the object's current description, with its rows unchanged?"""
    names = (item.name for item in obj.motionnet_joint_gains)
    return obj.motionnet_joint_gains_source == _fingerprint(obj.motionnet.character_json, names)


def _as_float32_text(value: float) -> float:
    """The shortest decimal that Blender's float32 field shows as `value`: an edit of 250.3
    is stored as 250.3, not 250.3000030517578."""

    return float(str(np.float32(value)))


def _auto_kd(kp: float) -> float:
    """The thesis's damping for a stiffness (what a joint's kd None means)."""
    return 2.0 * math.sqrt(max(kp, 0.0))


def _store(item: MotionNetJointGain, joint: Joint) -> None:
    """Give an item the gains of `joint`, as its values and as its defaults."""
    kd = joint.damping_gain
    for prefix in ("", "default_"):
        exact.set_float(item, prefix + "kp", joint.kp)
        exact.set_float(item, prefix + "kd", kd)
        exact.set_float(item, prefix + "torque_limit", joint.torque_limit)
    item.default_kd_auto = joint.kd is None
    item.kd_auto = joint.kd is None


def sync(obj: bpy.types.Object) -> None:
    """Build the list from the character's description, unless it is built from it already:
    one row per joint with the description's gains as its values and defaults (no rows if the
    description cannot be read)."""
    if in_sync(obj):
        return
    character = _description(obj)
    joints = [] if character is None else [(body.name, body.joint) for body in character.bodies
                                           if body.joint is not None]
    items = obj.motionnet_joint_gains
    items.clear()
    for name, joint in joints:
        item = items.add()
        item.name = name
        _store(item, joint)
    obj.motionnet_joint_gains_source = _fingerprint(obj.motionnet.character_json,
                                                    (name for name, _ in joints))
    obj.motionnet_joint_gains_index = min(obj.motionnet_joint_gains_index,
                                          max(len(items) - 1, 0))


def _gains(item: MotionNetJointGain, prefix: str = "") -> tuple[float, float | None, float]:
    """(kp, kd or None for 2*sqrt(kp), torque limit) of an item: its values, or with
    prefix "default_" its defaults."""
    auto = item.default_kd_auto if prefix else item.kd_auto
    return (exact.get_float(item, prefix + "kp", 0.0),
            None if auto else exact.get_float(item, prefix + "kd", 0.0),
            exact.get_float(item, prefix + "torque_limit", TORQUE_MIN))


def with_gains(obj: bpy.types.Object, character: Character) -> Character:
    """`character` (the object's description) with the gains of the object's joint list.
    Unchanged while the list is out of date: built again, it would hold the description's own
    gains. ModelError if a stored gain is not valid (set past the properties' checks)."""
    if not in_sync(obj):
        return character
    items = {item.name: item for item in obj.motionnet_joint_gains}
    bodies = []
    for body in character.bodies:
        item = items.get(body.name)
        if body.joint is not None and item is not None:
            kp, kd, torque_limit = _gains(item)
            body = replace(body, joint=replace(body.joint, kp=kp, kd=kd,
                                               torque_limit=torque_limit))
        bodies.append(body)
    return replace(character, bodies=tuple(bodies))  # validates


def reset(obj: bpy.types.Object) -> int:
    """Restore every joint's default gains; the number of joints changed."""
    changed = 0
    for item in obj.motionnet_joint_gains:
        if _gains(item) == _gains(item, "default_"):
            continue
        for name in ("kp", "kd", "torque_limit"):
            exact.set_float(item, name, exact.get_float(item, "default_" + name, 0.0))
        item.kd_auto = item.default_kd_auto
        changed += 1
    return changed


_PENDING: dict[str, Callable[[], None]] = {}  # object name -> its timer function, not run yet


def request_sync(obj: bpy.types.Object) -> None:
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


# -- the list items -----------------------------------------------------------------------------
def _accept(value: float, low: float, high: float) -> bool:
    return math.isfinite(value) and low <= value <= high


def _get_kp(item: MotionNetJointGain) -> float:
    return exact.get_float(item, "kp", 0.0)


def _set_kp(item: MotionNetJointGain, value: float) -> None:
    if _accept(value, 0.0, KP_MAX):
        kp = _as_float32_text(value)
        exact.set_float(item, "kp", kp)
        if item.kd_auto:
            exact.set_float(item, "kd", _auto_kd(kp))


def _get_kd(item: MotionNetJointGain) -> float:
    return exact.get_float(item, "kd", 0.0)


def _set_kd(item: MotionNetJointGain, value: float) -> None:
    if _accept(value, 0.0, KD_MAX):
        exact.set_float(item, "kd", _as_float32_text(value))
        item.kd_auto = False


def _kd_auto_changed(item: MotionNetJointGain, context: bpy.types.Context) -> None:
    """While kd follows kp, its stored value is 2*sqrt(kp), so turning it off keeps the
    damping the joint had, now as an explicit number."""
    if item.kd_auto:
        exact.set_float(item, "kd", _auto_kd(_get_kp(item)))


def _get_torque(item: MotionNetJointGain) -> float:
    return exact.get_float(item, "torque_limit", TORQUE_MIN)


def _set_torque(item: MotionNetJointGain, value: float) -> None:
    if _accept(value, TORQUE_MIN, TORQUE_MAX):
        exact.set_float(item, "torque_limit", _as_float32_text(value))


class MotionNetJointGain(bpy.types.PropertyGroup):
    """One joint (named by its body) of the character: its gains and the ones it came with."""

    kp: bpy.props.FloatProperty(
        name="kp", min=0.0, max=KP_MAX, soft_max=2000.0, get=_get_kp, set=_set_kp,
        description="tracking stiffness of the joint's PD servo (N m / rad)")
    kd: bpy.props.FloatProperty(
        name="kd", min=0.0, max=KD_MAX, soft_max=200.0, get=_get_kd, set=_set_kd,
        description="tracking damping (N m s / rad); 2*sqrt(kp) unless set")
    kd_auto: bpy.props.BoolProperty(
        name="Auto kd", default=True, update=_kd_auto_changed,
        description="damping follows the stiffness: kd = 2*sqrt(kp) (thesis)")
    torque_limit: bpy.props.FloatProperty(
        name="Torque Limit", min=TORQUE_MIN, max=TORQUE_MAX, soft_max=1000.0,
        get=_get_torque, set=_set_torque,
        description="largest torque the joint's servo applies, per degree of freedom (N m)")
    default_kp: exact.float_property(
        "default_kp", name="Default kp", min=0.0, max=KP_MAX, options={"HIDDEN"},
        description="the stiffness the character came with (Reset to Defaults)")
    default_kd: exact.float_property(
        "default_kd", name="Default kd", min=0.0, max=KD_MAX, options={"HIDDEN"},
        description="the damping the character came with (Reset to Defaults)")
    default_kd_auto: bpy.props.BoolProperty(
        name="Default Auto kd", default=True, options={"HIDDEN"},
        description="the character came with kd = 2*sqrt(kp)")
    default_torque_limit: exact.float_property(
        "default_torque_limit", TORQUE_MIN, name="Default Torque Limit", min=TORQUE_MIN,
        max=TORQUE_MAX, options={"HIDDEN"},
        description="the torque limit the character came with (Reset to Defaults)")


class MOTIONNET_UL_joint_gains(bpy.types.UIList):
    """A joint per row: kp, kd (greyed while it follows kp) and the torque limit."""

    def draw_item(self, context: bpy.types.Context, layout: bpy.types.UILayout,
                  data: bpy.types.AnyType, item: MotionNetJointGain, icon: int,
                  active_data: bpy.types.AnyType, active_property: str, index: int = 0,
                  flt_flag: int = 0) -> None:
        split = layout.split(factor=0.34, align=True)
        split.label(text=item.name)
        row = split.row(align=True)
        row.prop(item, "kp", text="", emboss=False)
        sub = row.row(align=True)
        sub.active = not item.kd_auto
        sub.prop(item, "kd", text="", emboss=False)
        row.prop(item, "torque_limit", text="", emboss=False)


def _character(context: bpy.types.Context) -> bpy.types.Object | None:
    obj = context.scene.motionnet.character
    if obj is None or obj.type != "ARMATURE" or not obj.motionnet.is_character:
        return None
    return obj


class _CharacterGainsOperator:
    """An edit of the scene character's gains: only on a MotionNet character, undoable."""

    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return _character(context) is not None


class MOTIONNET_OT_joint_gains_sync(_CharacterGainsOperator, bpy.types.Operator):
    """Show the character's joints in the gains list (after its description changed)"""

    bl_idname = "motionnet.joint_gains_sync"
    bl_label = "Refresh Joint Gains"

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = _character(context)
        if obj is None:
            return {"CANCELLED"}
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

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = _character(context)
        if obj is None:
            return {"CANCELLED"}
        sync(obj)
        changed = reset(obj)
        self.report({"INFO"}, f"'{obj.name}': default gains restored on {changed} joint"
                              f"{'s' * (changed != 1)}")
        return {"FINISHED"}


def draw(layout: bpy.types.UILayout, context: bpy.types.Context) -> None:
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
        description="the character's joints with their tracking gains (kp, kd, torque limit) "
        "and the gains it came with")
    bpy.types.Object.motionnet_joint_gains_index = bpy.props.IntProperty(
        name="Active Joint", min=0, description="the joint selected in the joint gains list")
    bpy.types.Object.motionnet_joint_gains_source = bpy.props.StringProperty(
        name="Joint Gains Source", options={"HIDDEN"},
        description="the fingerprint of the description and rows the joint list was built "
        "from: the list is out of date when either changed")


def unregister() -> None:
    del bpy.types.Object.motionnet_joint_gains_source
    del bpy.types.Object.motionnet_joint_gains_index
    del bpy.types.Object.motionnet_joint_gains
    cancel_pending_syncs()
