"""`scene.motionnet`: what a run uses (the character, the controller tree, the physics settings of
thesis figure 4.2) and the pushes keyed into the scene."""

from __future__ import annotations

import bpy

from ..character.props import is_character
from ..nodes.fcurves import assign_to_character
from ..nodes.identity import TREE_IDNAME


def _is_controller(self: MotionNetSceneSettings, tree: bpy.types.NodeTree) -> bool:
    return tree.bl_idname == TREE_IDNAME and not tree.is_group


def _assign(self: MotionNetSceneSettings, context: bpy.types.Context) -> None:
    """The selected character shows the selected controller's curves in the Graph Editor."""
    if self.character is not None and self.tree is not None:

        assign_to_character(self.tree, self.character)


def _character_bodies(self: MotionNetPush, context: bpy.types.Context,
                      edit_text: str) -> list[str]:
    """The scene character's bodies (one bone each), for the push's Body field."""
    character = self.id_data.motionnet.character
    if character is None:
        return []
    return [bone.name for bone in character.data.bones
            if edit_text.lower() in bone.name.lower()]


class MotionNetPush(bpy.types.PropertyGroup):
    """A push keyed into the scene: every run of it (live, bake, command line) pushes `body`
    with `force` from `frame` for `duration` seconds."""

    body: bpy.props.StringProperty(name="Body", search=_character_bodies,
                                   description="the body (bone) of the character that is pushed, "
                                   "at its centre of mass")
    force: bpy.props.FloatVectorProperty(name="Force", size=3, default=(150.0, 0.0, 0.0),
                                         subtype="XYZ", min=-1e5, max=1e5,  # as cli's --push
                                         description="the push's force in world axes (N); the "
                                         "humanoid faces +X at its rest pose")
    frame: bpy.props.IntProperty(name="Frame", default=1,
                                 description="the frame the push starts at; a run starts at "
                                 "the scene's start frame")
    duration: bpy.props.FloatProperty(name="Duration", default=0.2, min=0.001, soft_max=2.0,
                                      unit="TIME_ABSOLUTE",
                                      description="how long the push lasts (s)")


class MotionNetSceneSettings(bpy.types.PropertyGroup):
    character: bpy.props.PointerProperty(type=bpy.types.Object, name="Character",
                                         poll=is_character, update=_assign,
                                         description="the armature that is simulated")
    tree: bpy.props.PointerProperty(type=bpy.types.NodeTree, name="Controller",
                                    poll=_is_controller, update=_assign,
                                    description="the motion network that drives it")
    physics_hz: bpy.props.FloatProperty(name="Physics Rate", default=1200.0, min=60.0,
                                        max=10000.0, subtype="FREQUENCY",
                                        description="MuJoCo steps per second (thesis: 1200)")
    animation_hz: bpy.props.FloatProperty(name="Tick Rate", default=60.0, min=1.0, max=1000.0,
                                          subtype="FREQUENCY",
                                          description="network evaluations per second "
                                          "(thesis: 60); must divide the physics rate")
    gravity: bpy.props.FloatProperty(name="Gravity", default=9.81, min=0.0, max=100.0,
                                     unit="ACCELERATION",
                                     description="downward acceleration of the world (m/s²)")
    friction: bpy.props.FloatProperty(name="Friction", default=0.9, min=0.0, max=10.0,
                                      description="sliding friction coefficient between the "
                                      "feet and the ground")
    stiffness: bpy.props.FloatProperty(name="Global Stiffness", default=1.0, min=0.0, max=10.0,
                                       description="tracking stiffness multiplier for all "
                                       "joints (the network's stiffness channel overrides it)")
    push_force: bpy.props.FloatProperty(name="Push", default=150.0, min=0.0, max=1e5,
                                        unit="NONE",
                                        description="force of a push (N)")
    push_duration: bpy.props.FloatProperty(name="Push Duration", default=0.2, min=0.01,
                                           unit="TIME_ABSOLUTE",
                                           description="how long a push lasts (s)")
    pushes: bpy.props.CollectionProperty(
        type=MotionNetPush, name="Keyed Pushes",
        description="pushes keyed into the scene: every run and every baked take includes them")
    push_index: bpy.props.IntProperty(name="Active Push",
                                      description="the push selected in the list")
    status: bpy.props.StringProperty(name="Status", description="the last run's summary")


classes = (MotionNetPush, MotionNetSceneSettings)


def register() -> None:
    bpy.types.Scene.motionnet = bpy.props.PointerProperty(
        type=MotionNetSceneSettings, description="what a MotionNet run of this scene uses")


def unregister() -> None:
    del bpy.types.Scene.motionnet
