"""Add, remove and move rows of the add-on's UI lists, written once.

Each list is declared as a `ListSpec` (where its collection lives and what else an edit must
do). `motionnet.list_edit` edits any declared list by name; `list_operator` makes the thin
per-list operators the panels show, so each button greys out by its own list's poll. An edit
that cannot be made (no owner, a row that does not exist) is refused before anything changes.
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import bpy

from ..errors import MotionNetError

ACTIONS = ("ADD", "REMOVE", "MOVE_UP", "MOVE_DOWN")


@dataclass(frozen=True)
class ListSpec:
    """One editable collection: `owner(context)` holds `collection` and its active `index`.

    `prepare(context, owner)` runs before a row is added, `fill(context, owner, item)` gives the
    new row its values (a MotionNetError there takes the row back out and cancels), and
    `changed(context, owner, action)` runs after every edit (re-check the tree, rebuild sockets).
    """

    name: str
    owner: Callable[[Any], Any]
    collection: str
    index: str
    prepare: Callable[[Any, Any], None] | None = None
    fill: Callable[[Any, Any, Any], None] | None = None
    changed: Callable[[Any, Any, str], None] | None = None


LISTS: dict[str, ListSpec] = {}  # every declared list by name; filled once, at import


def declare(spec: ListSpec) -> ListSpec:
    """Make `spec` editable through `motionnet.list_edit` under its name."""
    if spec.name in LISTS:
        raise ValueError(f"list '{spec.name}' is declared twice")
    LISTS[spec.name] = spec
    return spec


class ListEditError(MotionNetError):
    """An edit of a UI list that cannot be made: names the list and the row."""


def _target(spec: ListSpec, action: str, size: int, index: int) -> int:
    """The row `action` moves a row at `index` to; ListEditError when there is none."""
    if action == "ADD":
        return size
    if not 0 <= index < size:
        raise ListEditError(f"list '{spec.name}' has no row {index} (it has {size})")
    if action == "REMOVE":
        return index
    target = index - 1 if action == "MOVE_UP" else index + 1
    if not 0 <= target < size:
        raise ListEditError(f"list '{spec.name}': row {index} cannot move "
                            f"{'up' if action == 'MOVE_UP' else 'down'}")
    return target


def can_edit(spec: ListSpec, action: str, context: bpy.types.Context, index: int = -1) -> bool:
    """Whether `edit` would do `action` (the per-list operators' poll)."""
    owner = spec.owner(context)
    if owner is None:
        return False
    items = getattr(owner, spec.collection)
    row = getattr(owner, spec.index) if index < 0 else index
    try:
        _target(spec, action, len(items), row)
    except ListEditError:
        return False
    return True


def edit(spec: ListSpec, action: str, context: bpy.types.Context, index: int = -1) -> None:
    """Do `action` on row `index` (-1: the active row) of `spec`'s list; the active row follows
    the edited one. ListEditError, with nothing changed, when the edit cannot be made."""
    if action not in ACTIONS:
        raise ListEditError(f"list '{spec.name}': unknown action '{action}'")
    owner = spec.owner(context)
    if owner is None:
        raise ListEditError(f"list '{spec.name}' is not available here")
    items = getattr(owner, spec.collection)
    active = getattr(owner, spec.index)
    row = active if index < 0 else index
    target = _target(spec, action, len(items), row)
    if action == "ADD":
        if spec.prepare is not None:
            spec.prepare(context, owner)
            items = getattr(owner, spec.collection)
        item = items.add()
        if spec.fill is not None:
            try:
                spec.fill(context, owner, item)
            except MotionNetError:
                items.remove(len(items) - 1)
                raise
        setattr(owner, spec.index, len(items) - 1)
    elif action == "REMOVE":
        items.remove(target)
        follows = active - 1 if target < active else active
        setattr(owner, spec.index, max(0, min(follows, len(items) - 1)))
    else:
        items.move(row, target)
        setattr(owner, spec.index, target if row == active else active)
    if spec.changed is not None:
        spec.changed(context, owner, action)


def _execute(operator: bpy.types.Operator, context: bpy.types.Context, spec: ListSpec,
             action: str, index: int) -> set[str]:
    try:
        edit(spec, action, context, index)
    except MotionNetError as error:
        operator.report({"ERROR"}, str(error))
        return {"CANCELLED"}
    return {"FINISHED"}


class MOTIONNET_OT_list_edit(bpy.types.Operator):
    """Add, remove or move a row of one of MotionNet's lists"""

    bl_idname = "motionnet.list_edit"
    bl_label = "Edit List"
    bl_options = {"REGISTER", "UNDO", "INTERNAL"}

    list: bpy.props.StringProperty(
        name="List", description="the declared list to edit (list_ops.LISTS), e.g. "
        "'robot_joints'")
    action: bpy.props.EnumProperty(
        name="Action", default="ADD", description="what to do with the row",
        items=[("ADD", "Add", "add a row at the end and make it the active one"),
               ("REMOVE", "Remove", "remove the row"),
               ("MOVE_UP", "Move Up", "swap the row with the one above it"),
               ("MOVE_DOWN", "Move Down", "swap the row with the one below it")])
    index: bpy.props.IntProperty(
        name="Row", default=-1, min=-1,
        description="the row to remove or move (-1: the list's active row)")

    def execute(self, context: bpy.types.Context) -> set[str]:
        spec = LISTS.get(self.list)
        if spec is None:
            self.report({"ERROR"}, f"no list '{self.list}'; lists: {', '.join(sorted(LISTS))}")
            return {"CANCELLED"}
        return _execute(self, context, spec, self.action, self.index)


def list_operator(spec: ListSpec, action: str, idname: str, label: str,
                  doc: str) -> type[bpy.types.Operator]:
    """A thin operator `idname` doing `action` on the active row of `spec`'s list, with a poll
    of its own (a panel's + and - buttons grey out apart)."""
    if action not in ACTIONS:
        raise ValueError(f"unknown list action '{action}'")

    def poll(cls: type[bpy.types.Operator], context: bpy.types.Context) -> bool:
        return can_edit(spec, action, context)

    def execute(self: bpy.types.Operator, context: bpy.types.Context) -> set[str]:
        return _execute(self, context, spec, action, -1)

    name = "MOTIONNET_OT_" + idname.split(".", 1)[1]
    return type(name, (bpy.types.Operator,), {
        "__doc__": doc, "bl_idname": idname, "bl_label": label,
        "bl_options": {"REGISTER", "UNDO"}, "poll": classmethod(poll), "execute": execute})


classes = (MOTIONNET_OT_list_edit,)
