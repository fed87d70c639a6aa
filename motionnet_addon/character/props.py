"""`object.motionnet`: marks an armature as a MotionNet character and carries its character
description, so the armature alone is enough to simulate it."""

from __future__ import annotations

import bpy

from . import joint_gains


def is_character(self: bpy.types.PropertyGroup, obj: bpy.types.Object) -> bool:
    return obj.type == "ARMATURE" and obj.motionnet.is_character


def _description_changed(self: MotionNetObjectSettings, context: bpy.types.Context) -> None:
    """A new description (a character made, imported or replaced): its joint list anew."""
    if self.is_character:
        joint_gains.sync(self.id_data)


class MotionNetObjectSettings(bpy.types.PropertyGroup):
    is_character: bpy.props.BoolProperty(
        name="MotionNet Character",
        description="this armature is a simulated character (its description is below)")
    character_json: bpy.props.StringProperty(
        name="Character", update=_description_changed,
        description="the physics character description (JSON) as it was made or imported; "
        "the joint gains list holds its gains as edited")
    source: bpy.props.StringProperty(name="Source",
                                     description="where the description came from")


classes = (MotionNetObjectSettings,)


def register() -> None:
    bpy.types.Object.motionnet = bpy.props.PointerProperty(
        type=MotionNetObjectSettings, description="MotionNet character data of this object")


def unregister() -> None:
    del bpy.types.Object.motionnet
