"""Characters: Add > MotionNet Humanoid, and File > Import > MuJoCo MJCF."""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import bpy
from bpy_extras.io_utils import ImportHelper

from ...physics.errors import ModelError
from ...physics.humanoid import default_humanoid
from .. import loader
from ..errors import CharacterError
from ..io.operators import import_controller
from ..nodes.fcurves import scene_fps
from ..preferences import preferences
from .armature import build_armature
from .scene_setup import add_camera, show
from .scene_setup import new_scene as make_scene

STANDING_CONTROLLER = loader.EXTENSION_ROOT / "controllers" / "standing.json"


def add_humanoid(context: bpy.types.Context, new_scene: bool = True, height: float = 1.75,
                 mass: float = 70.0, fps: tuple[int, float] | None = None) -> bpy.types.Object:
    """The default humanoid as an armature, in a new scene with a camera in front of it (at
    the context scene's frame rate, or `fps` as (fps, fps_base)), or in the context scene."""

    character = default_humanoid(height, mass)
    scene = make_scene(like=context.scene, fps=fps) if new_scene else context.scene
    obj = build_armature(character, scene, "MotionNet Humanoid")
    if new_scene or scene.camera is None:
        add_camera(scene, character)
    scene.motionnet.character = obj
    if new_scene:
        prefs = preferences()
        if prefs is not None:
            scene.motionnet.physics_hz = prefs.default_physics_hz
            scene.motionnet.stiffness = prefs.default_stiffness
        show(scene)
    return obj


class MOTIONNET_OT_add_humanoid(bpy.types.Operator):
    """Add the default MotionNet humanoid: an armature of the physics bodies with box proxies"""

    bl_idname = "motionnet.add_humanoid"
    bl_label = "MotionNet Humanoid"
    bl_options = {"REGISTER", "UNDO"}

    new_scene: bpy.props.BoolProperty(name="New Scene", default=True,
                                      description="in a new scene with ground, light and camera")
    height: bpy.props.FloatProperty(name="Height", default=1.75, min=0.5, max=3.0,
                                    unit="LENGTH",
                                    description="standing height; the segment lengths are Winter's "
                                    "fractions of it")
    mass: bpy.props.FloatProperty(name="Mass", default=70.0, min=10.0, max=300.0, unit="MASS",
                                  description="total mass, shared among the bodies by "
                                  "Winter's mass fractions")
    standing_controller: bpy.props.BoolProperty(
        name="Standing Controller", default=True,
        description="when the scene has no controller yet, give it the shipped standing "
        "controller, so that Simulate works at once")

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        prefs = preferences()
        if prefs is not None:
            self.new_scene = prefs.new_scene
        return self.execute(context)

    def execute(self, context: bpy.types.Context) -> set[str]:
        try:
            obj = add_humanoid(context, self.new_scene, self.height, self.mass)
        except ModelError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        scene = obj.users_scene[0] if obj.users_scene else context.scene
        settings = scene.motionnet
        if self.standing_controller and settings.tree is None:
            # its curves are keyed in the frames of the scene it runs in
            settings.tree = import_controller(str(STANDING_CONTROLLER), scene_fps(scene))
        self.report({"INFO"}, f"added '{obj.name}' with {len(obj.data.bones)} bones")
        return {"FINISHED"}


class MOTIONNET_OT_import_mjcf(bpy.types.Operator, ImportHelper):
    """Import a MuJoCo MJCF humanoid as a MotionNet character (armature and proxy meshes)"""

    bl_idname = "motionnet.import_mjcf"
    bl_label = "Import MJCF"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".xml"
    filter_glob: bpy.props.StringProperty(default="*.xml;*.mjcf", options={"HIDDEN"})

    def execute(self, context: bpy.types.Context) -> set[str]:
        import_mjcf = loader.load('physics.mjcf_import').import_mjcf
        try:
            result = import_mjcf(self.filepath)
            obj = build_armature(result.character, context.scene, source=self.filepath)
        except (ModelError, CharacterError, OSError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        context.scene.motionnet.character = obj
        if result.report:
            text = bpy.data.texts.new(f"MJCF import {obj.name}")
            text.write("\n".join(str(note) for note in result.report) + "\n")
            self.report({"WARNING"}, f"imported '{obj.name}' ({len(obj.data.bones)} bones); "
                        f"{len(result.report)} notes in the text '{text.name}'")
        else:
            self.report({"INFO"}, f"imported '{obj.name}' ({len(obj.data.bones)} bones)")
        return {"FINISHED"}


def _import_menu(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    self.layout.operator(MOTIONNET_OT_import_mjcf.bl_idname, text="MuJoCo MJCF (.xml)")


def _add_menu(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    self.layout.operator(MOTIONNET_OT_add_humanoid.bl_idname, icon="OUTLINER_OB_ARMATURE")


classes = (MOTIONNET_OT_add_humanoid, MOTIONNET_OT_import_mjcf)


def register() -> None:
    bpy.types.TOPBAR_MT_file_import.append(_import_menu)
    bpy.types.VIEW3D_MT_add.append(_add_menu)


def unregister() -> None:
    bpy.types.VIEW3D_MT_add.remove(_add_menu)
    bpy.types.TOPBAR_MT_file_import.remove(_import_menu)
