"""The add-on preferences and the folder the add-on writes run-time files to (shared by every
feature). The scene's run settings are simulation/props.py, the character's character/props.py."""

from __future__ import annotations

import os
import tempfile

import bpy

from . import loader
from .simulation import warmup


def _package() -> str:
    """The add-on's module name: the extension package in Blender, motionnet in a checkout."""
    return loader.extension_package()


class MotionNetPreferences(bpy.types.AddonPreferences):
    bl_idname = _package()

    cache_folder: bpy.props.StringProperty(
        name="Cache Folder", subtype="DIR_PATH",
        description="where takes, renders and search archives go (empty: the extension's "
        "user folder)")
    default_physics_hz: bpy.props.FloatProperty(
        name="Physics Rate", default=1200.0, min=60.0,
        description="the physics rate a humanoid added in a new scene starts with")
    default_stiffness: bpy.props.FloatProperty(
        name="Global Stiffness", default=1.0, min=0.0,
        description="the global stiffness a humanoid added in a new scene starts with")
    new_scene: bpy.props.BoolProperty(
        name="Add Humanoid in a New Scene", default=True,
        description="Add > MotionNet Humanoid makes a new scene (ground, light, camera, at the "
        "current scene's frame rate) instead of adding to the current one")

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        layout.prop(self, "cache_folder")
        layout.label(text=f"In use: {cache_folder()}")
        layout.label(text=warmup.status())
        layout.prop(self, "default_physics_hz")
        layout.prop(self, "default_stiffness")
        layout.prop(self, "new_scene")


def preferences() -> MotionNetPreferences | None:
    """The preferences, or None when the add-on is registered without being enabled (tests)."""
    addon = bpy.context.preferences.addons.get(_package())
    return None if addon is None else addon.preferences


def cache_folder() -> str:
    """The folder the add-on writes run-time files to (never the add-on's own folder)."""
    prefs = preferences()
    if prefs is not None and prefs.cache_folder:
        folder = bpy.path.abspath(prefs.cache_folder)
    elif loader.installed():
        folder = bpy.utils.extension_path_user(_package(), create=True)
    else:
        folder = os.path.join(tempfile.gettempdir(), "motionnet")
    os.makedirs(folder, exist_ok=True)
    return folder


classes = (MotionNetPreferences,)
