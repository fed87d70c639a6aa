"""`object.motionnet`: marks an armature as a MotionNet character and carries its character
description, so the armature alone is enough to simulate it."""

from __future__ import annotations

import bpy


def is_character(self, obj) -> bool:
    return obj.type == "ARMATURE" and obj.motionnet.is_character


class MotionNetObjectSettings(bpy.types.PropertyGroup):
    is_character: bpy.props.BoolProperty(
        name="MotionNet Character",
        description="this armature is a simulated character (its description is below)")
    character_json: bpy.props.StringProperty(
        name="Character", description="the physics character description (JSON)")
    source: bpy.props.StringProperty(name="Source",
                                     description="where the description came from")


classes = (MotionNetObjectSettings,)


def register() -> None:
    bpy.types.Object.motionnet = bpy.props.PointerProperty(
        type=MotionNetObjectSettings, description="MotionNet character data of this object")


def unregister() -> None:
    del bpy.types.Object.motionnet
