"""File > Export / Import > MotionNet Controller (.json), through node_tree's JSON format.

Export writes the tree as its Graph; import reads and validates the whole file first, so a bad
file is reported with the JSON path of its first problem and nothing is created.
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

from collections.abc import Callable

import bpy
from bpy_extras.io_utils import ExportHelper, ImportHelper

from ...node_tree.errors import FormatError
from ...node_tree.json_format import load, save
from ..errors import ConversionError
from ..nodes.convert import graph_to_tree, tree_to_graph
from ..nodes.identity import TREE_IDNAME


def export_tree(tree: bpy.types.NodeTree, path: str, fps: float | None = None) -> None:
    save(tree_to_graph(tree, fps), path)


def import_controller(path: str, fps: float | None = None) -> bpy.types.NodeTree:
    """A new tree from a controller file; FormatError (with its JSON path) or OSError if it
    cannot be read, in which case nothing was created."""

    return graph_to_tree(load(path), fps)


def show_controller(context: bpy.types.Context, tree: bpy.types.NodeTree,
                    use_as_controller: bool = True) -> None:
    """Make a new tree the scene's controller (its curves show on the character) and show it
    in the node editor the operator runs in."""
    if use_as_controller:
        context.scene.motionnet.tree = tree
    space = getattr(context, "space_data", None)
    if space is not None and getattr(space, "tree_type", "") == TREE_IDNAME:
        space.node_tree = tree


def _context_tree(context: bpy.types.Context) -> bpy.types.NodeTree | None:
    space = getattr(context, "space_data", None)
    tree = getattr(space, "edit_tree", None)
    if tree is not None and tree.bl_idname == TREE_IDNAME and not tree.is_group:
        return tree
    return context.scene.motionnet.tree


class JsonFile:
    """Mixin of the file-browser operators on JSON files: the browser lists only .json."""

    filename_ext = ".json"
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})


def save_reported(operator: bpy.types.Operator, save: Callable[[], str],
                  errors: tuple[type[BaseException], ...], failure: str) -> set[str]:
    """Run `save`, which returns what it wrote; one of `errors` is reported after `failure`
    and cancels, so every export reports its outcome the same way."""
    try:
        done = save()
    except errors as error:
        operator.report({"ERROR"}, f"{failure}: {error}")
        return {"CANCELLED"}
    operator.report({"INFO"}, done)
    return {"FINISHED"}


class MOTIONNET_OT_export_controller(JsonFile, bpy.types.Operator, ExportHelper):
    """Export the motion network as a MotionNet controller file (JSON)"""

    bl_idname = "motionnet.export_controller"
    bl_label = "Export MotionNet Controller"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return _context_tree(context) is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        tree = _context_tree(context)
        assert tree is not None  # poll

        def save() -> str:
            export_tree(tree, self.filepath)
            return f"exported '{tree.name}' to {self.filepath}"

        return save_reported(self, save, (FormatError, ConversionError, OSError),
                             f"cannot export '{tree.name}'")


class MOTIONNET_OT_import_controller(JsonFile, bpy.types.Operator, ImportHelper):
    """Import a MotionNet controller file (JSON) as a new motion network"""

    bl_idname = "motionnet.import_controller"
    bl_label = "Import MotionNet Controller"
    bl_options = {"REGISTER", "UNDO"}
    use_as_controller: bpy.props.BoolProperty(
        name="Use as Controller", default=True,
        description="make it the scene's controller (its curves show on the character)")

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            tree = import_controller(self.filepath)
        except FormatError as error:
            self.report({"ERROR"}, f"{self.filepath}: {error}")
            return {"CANCELLED"}
        except (ConversionError, OSError) as error:
            self.report({"ERROR"}, f"cannot import {self.filepath}: {error}")
            return {"CANCELLED"}
        show_controller(context, tree, self.use_as_controller)
        count = sum(node.bl_idname not in ("NodeFrame", "NodeReroute") for node in tree.nodes)
        self.report({"INFO"}, f"imported '{tree.name}' ({count} nodes)")
        return {"FINISHED"}


def _export_menu(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    self.layout.operator(MOTIONNET_OT_export_controller.bl_idname,
                         text="MotionNet Controller (.json)")


def _import_menu(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    self.layout.operator(MOTIONNET_OT_import_controller.bl_idname,
                         text="MotionNet Controller (.json)")


classes = (MOTIONNET_OT_export_controller, MOTIONNET_OT_import_controller)


def register() -> None:
    bpy.types.TOPBAR_MT_file_export.append(_export_menu)
    bpy.types.TOPBAR_MT_file_import.append(_import_menu)


def unregister() -> None:
    bpy.types.TOPBAR_MT_file_import.remove(_import_menu)
    bpy.types.TOPBAR_MT_file_export.remove(_export_menu)
