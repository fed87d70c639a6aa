"""The Robot and Footsteps panels of the MotionNet tab, and what they edit.

`scene.motionnet_robot` holds the connection, streaming, sensor and footstep settings;
`object.motionnet_robot` holds an armature's joint map (bones to motors, saved with the .blend)
and marks any object as a footstep-planning obstacle. The joint map's floats are kept in double
precision (`exact`), so map -> .blend -> map and map -> JSON -> map are exact.
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import dataclasses
import math
import time

import bpy

from ...robot.errors import JointMapError
from ...robot.joint_map import TICK_RANGE, JointMap, JointSpec
from ...robot.link import list_serial_ports
from ...robot.session import RobotSession
from ..ui import exact
from .session import ACTIVE, Active

PORT_EMULATOR, PORT_URL, PORT_LOOP = "EMULATOR", "URL", "loop://"
PLOT_IMAGE = "MotionNet Robot Log"
EnumItem = tuple[str, str, str, str, int]  # identifier, name, description, icon, number


@dataclasses.dataclass
class _PortList:
    """The port enum's items and when they were listed."""

    time: float = -math.inf
    items: list[EnumItem] = dataclasses.field(default_factory=list)


_PORTS = _PortList()  # enum items must outlive the callback


def _port_items(self: MotionNetRobotScene, context: bpy.types.Context | None) -> list[EnumItem]:
    """Fixed entries first (stable values in saved files), then the serial ports found."""
    now = time.monotonic()
    if now - _PORTS.time > 2.0:  # listing ports scans the system: not on every redraw

        items = [(PORT_EMULATOR, "Emulator (pty)", "start the robot emulator in the background "
                  "on a pseudo-terminal: try streaming without hardware", "GHOST_ENABLED", 0),
                 (PORT_URL, "URL", "the URL typed below (socket://host:port for a relay "
                  "server, a device path, any pyserial URL)", "URL", 1),
                 (PORT_LOOP, "loop://", "pyserial's loopback: checks the serial layer, no robot "
                  "answers", "FILE_REFRESH", 2)]
        items += [(port, port, "serial port", "PLUGIN", 100 + i)
                  for i, port in enumerate(list_serial_ports())]
        _PORTS.time, _PORTS.items = now, items
    return _PORTS.items


def _is_empty(self: MotionNetRobotScene, obj: bpy.types.Object) -> bool:
    return obj.type == "EMPTY"


class MotionNetRobotJoint(bpy.types.PropertyGroup):
    """One motor of the joint map (robot.joint_map.JointSpec); `name` is the joint's name."""

    motor_id: bpy.props.IntProperty(name="Motor ID", default=1, min=0, max=252,
                                    description="the servo's bus ID")
    bone: bpy.props.StringProperty(name="Bone", description="the bone whose rotation it follows")
    axis: bpy.props.EnumProperty(
        name="Axis", default="X", description="the rotation axis read: the body frame's for a "
        "character bone, the bone's own otherwise",
        items=[("X", "X", ""), ("Y", "Y", ""), ("Z", "Z", "")])
    ticks_per_radian: exact.float_property("ticks_per_radian", 4096 / (2 * math.pi),
                                           name="Ticks/rad", min=1e-6,
                                           description="encoder ticks per radian")
    zero_offset: bpy.props.IntProperty(name="Zero", default=2048,
                                       description="encoder ticks at angle 0 (the rest pose)")
    direction: bpy.props.EnumProperty(
        name="Direction", default="POSITIVE", description="motor sense against the axis",
        items=[("POSITIVE", "+1", "ticks grow with the angle"),
               ("NEGATIVE", "-1", "ticks fall as the angle grows")])
    min_ticks: bpy.props.IntProperty(name="Min", default=0, description="lowest goal, ticks")
    max_ticks: bpy.props.IntProperty(name="Max", default=4095, description="highest goal, ticks")
    max_velocity: exact.float_property("max_velocity", 6.0, name="Max Velocity", min=1e-6,
                                       description="velocity limit (rad/s)")
    goal: bpy.props.IntProperty(name="Goal", description="the last goal sent (ticks)")
    encoder: bpy.props.IntProperty(name="Encoder", description="the last encoder value logged "
                                   "by the robot (ticks)")


class MotionNetRobotObject(bpy.types.PropertyGroup):
    joints: bpy.props.CollectionProperty(
        type=MotionNetRobotJoint, name="Joint Map",
        description="the armature's joint map: which motor follows which bone, and how the "
        "bone's angle becomes the motor's encoder ticks")
    joint_index: bpy.props.IntProperty(name="Active Joint",
                                       description="the joint selected in the joint map list")
    is_obstacle: bpy.props.BoolProperty(
        name="Footstep Obstacle", description="footstep planning walks around this object")


class MotionNetRobotScene(bpy.types.PropertyGroup):
    port: bpy.props.EnumProperty(name="Port", items=_port_items,
                                 description="where the robot is")
    url: bpy.props.StringProperty(name="URL", default="socket://127.0.0.1:5000",
                                  description="any pyserial URL: a device, socket://host:port "
                                  "(the relay server on the robot's computer), ...")
    baudrate: bpy.props.IntProperty(name="Baud", default=1_000_000, min=1200,
                                    description="speed of the serial line to the robot "
                                    "(bits per second)")
    step_size: bpy.props.IntProperty(
        name="Step Size", default=0, min=0, max=65535,
        description="encoder ticks per control step of each move (0: from the frame rate, so "
        "every posture lasts one frame)")
    source: bpy.props.EnumProperty(
        name="Source", default="TAKE", description="what the stream sends, one posture a frame",
        items=[("TAKE", "Take", "the animation as it plays back (NLA takes and action)"),
               ("KEYFRAMES", "Keyframes", "the armature's action alone (NLA off)"),
               ("LIVE", "Live Simulation", "the pose as it is each frame (the running "
                "simulation writes it every tick)")])
    frames: bpy.props.IntProperty(name="Frames", default=0, min=0,
                                  description="how many frames to stream (0: the scene's frame "
                                  "range; the live pose then streams until stopped)")
    log_path: bpy.props.StringProperty(name="Log", subtype="FILE_PATH",
                                       description="CSV file the data logs go to (empty: a new "
                                       "file in the add-on's cache folder per connection)")
    log_file: bpy.props.StringProperty(name="Log File",
                                       description="the CSV in use")
    status: bpy.props.StringProperty(name="Status",
                                     description="what the robot connection last did or "
                                     "reported (read-only)")
    foot_pressure: bpy.props.FloatVectorProperty(name="Foot Pressure", size=8, unit="NONE",
                                                 description="N: left sole 0-3, right 4-7")
    accelerometer: bpy.props.FloatVectorProperty(name="Accelerometer", size=3,
                                                 unit="ACCELERATION",
                                                 description="the robot's acceleration in its "
                                                 "latest data log (m/s²)")
    gyro: bpy.props.FloatVectorProperty(name="Gyro", size=3,
                                        description="rad/s")
    last_seq: bpy.props.IntProperty(name="Last Posture", default=-1,
                                    description="sequence number of the posture the robot's "
                                    "latest data log reports (-1: no log yet)")
    # footstep planning
    obstacle_source: bpy.props.EnumProperty(
        name="Obstacles", default="MARKED",
        description="which objects footstep planning walks around",
        items=[("MARKED", "Marked Objects", "objects whose Footstep Obstacle box is ticked"),
               ("COLLECTION", "Collection", "every object of a collection")])
    obstacle_collection: bpy.props.PointerProperty(type=bpy.types.Collection,
                                                   name="Obstacle Collection",
                                                   description="the collection whose objects "
                                                   "are the obstacles")
    goal_source: bpy.props.EnumProperty(
        name="Goal", default="EMPTY", description="where the planned footsteps lead to",
        items=[("EMPTY", "Empty", "an Empty object"), ("CURSOR", "3D Cursor", "the 3D cursor")])
    goal: bpy.props.PointerProperty(type=bpy.types.Object, name="Goal Empty", poll=_is_empty,
                                    description="the Empty the planned footsteps lead to")
    resolution: bpy.props.FloatProperty(name="Resolution", default=0.05, min=0.005, max=1.0,
                                        unit="LENGTH", description="grid cell size")
    clearance: bpy.props.FloatProperty(name="Clearance", default=0.15, min=0.0, unit="LENGTH",
                                       description="distance kept from every obstacle: at least "
                                       "half the step width plus half a footprint's diagonal")
    margin: bpy.props.FloatProperty(name="Margin", default=0.5, min=0.0, unit="LENGTH",
                                    description="free space around start, goal and obstacles")
    max_step_length: bpy.props.FloatProperty(name="Step Length", default=0.12, min=0.01,
                                             unit="LENGTH",
                                             description="longest step, forward or back, from "
                                             "the standing foot to the stepping one (m)")
    step_width: bpy.props.FloatProperty(name="Step Width", default=0.10, min=0.0, unit="LENGTH",
                                        description="usual sideways distance between the two "
                                        "feet (m)")
    width_tolerance: bpy.props.FloatProperty(name="Width Tolerance", default=0.03, min=0.0,
                                             unit="LENGTH",
                                             description="how far a step's width may differ "
                                             "from the step width (m)")
    max_turn: bpy.props.FloatProperty(name="Max Turn", default=math.radians(20), min=0.0,
                                      max=math.pi, subtype="ANGLE",
                                      description="largest change of heading in one step; a "
                                      "sharper turn is made on the spot over several steps")
    foot_length: bpy.props.FloatProperty(name="Foot Length", default=0.12, min=0.001,
                                         unit="LENGTH", description="footprint size")
    foot_width: bpy.props.FloatProperty(name="Foot Width", default=0.07, min=0.001,
                                        unit="LENGTH", description="width of each footprint "
                                        "drawn, across the foot (m)")
    plan_status: bpy.props.StringProperty(name="Plan",
                                          description="the last footstep plan: its steps, path "
                                          "length and obstacles, or why there is none")
    plan_steps: bpy.props.IntProperty(name="Steps",
                                      description="number of steps in the last footstep plan")
    plan_length: bpy.props.FloatProperty(name="Path Length", unit="LENGTH",
                                         description="length of the last footstep plan's path "
                                         "(m)")


# -- the joint map on the object <-> robot.joint_map.JointMap ---------------------------------
def joint_map_of(obj: bpy.types.Object) -> JointMap:
    """The object's joint map as a JointMap; JointMapError names the joint that is wrong."""

    joints = []
    for item in obj.motionnet_robot.joints:
        joints.append(JointSpec(
            name=item.name, motor_id=item.motor_id, bone=item.bone, axis=item.axis.lower(),
            ticks_per_radian=exact.get_float(item, "ticks_per_radian", 4096 / (2 * math.pi)),
            zero_offset=item.zero_offset, direction=1 if item.direction == "POSITIVE" else -1,
            min_ticks=item.min_ticks, max_ticks=item.max_ticks,
            max_velocity=exact.get_float(item, "max_velocity", 6.0)))
    return JointMap(joints)


NAME_BYTES = 63  # Blender cuts longer item names, which would merge or rename joints


def check_storable(joint_map: JointMap) -> None:
    """JointMapError naming the joint and field for anything the object's properties cannot
    hold as given (a name Blender would cut, text that is not UTF-8, a tick beyond 32 bits):
    checked for the whole map before anything is changed."""

    for index, spec in enumerate(joint_map.joints):
        where = f"joints[{index}]"
        for field in ("name", "bone"):
            try:
                size = len(getattr(spec, field).encode("utf-8"))
            except UnicodeEncodeError:
                raise JointMapError(spec.name.encode("utf-8", "backslashreplace").decode(),
                                    f"{field} is not valid text (a lone surrogate)",
                                    f"{where}.{field}") from None
            if field == "name" and size > NAME_BYTES:
                raise JointMapError(spec.name[:40] + "...", f"name is {size} bytes; Blender "
                                    f"keeps at most {NAME_BYTES}", f"{where}.name")
        for field in ("zero_offset", "min_ticks", "max_ticks"):
            if not TICK_RANGE[0] <= getattr(spec, field) <= TICK_RANGE[1]:
                raise JointMapError(spec.name, f"{field} does not fit 32 bits", f"{where}.{field}")


def set_joint_map(obj: bpy.types.Object, joint_map: JointMap) -> None:
    """Replace the object's joint map with `joint_map` (every number exact). A map the
    properties cannot hold is a JointMapError before the old map is touched."""
    check_storable(joint_map)
    joints = obj.motionnet_robot.joints
    joints.clear()
    for spec in joint_map.joints:
        item = joints.add()
        item.name = spec.name
        item.motor_id = spec.motor_id
        item.bone = spec.bone
        item.axis = spec.axis.upper()
        exact.set_float(item, "ticks_per_radian", spec.ticks_per_radian)
        item.zero_offset = spec.zero_offset
        item.direction = "POSITIVE" if spec.direction > 0 else "NEGATIVE"
        item.min_ticks = spec.min_ticks
        item.max_ticks = spec.max_ticks
        exact.set_float(item, "max_velocity", spec.max_velocity)
    obj.motionnet_robot.joint_index = 0


def show_session(scene: bpy.types.Scene, session: RobotSession) -> None:
    """Copy the session's latest data log and counters into the panel's properties."""
    settings = scene.motionnet_robot
    settings.status = session.status_text()
    log = session.latest
    character = scene.motionnet.character
    report = session.last_report
    if character is not None:
        items = character.motionnet_robot.joints
        names = session.joint_map.names
        if len(items) == len(names) and all(i.name == n for i, n in zip(items, names,
                                                                          strict=True)):
            if report is not None:
                for item, goal in zip(items, report.ticks, strict=True):
                    item.goal = goal
            if log is not None and len(log.encoders) == len(items):
                for item, encoder in zip(items, log.encoders, strict=True):
                    item.encoder = encoder
    if log is None:
        return
    settings.foot_pressure = log.foot_pressure
    settings.accelerometer = log.accelerometer
    settings.gyro = log.gyro
    settings.last_seq = log.seq


# -- drawing ------------------------------------------------------------------------------------
class MOTIONNET_UL_robot_joints(bpy.types.UIList):
    """Joint map rows: name, motor, bone, axis, and the last encoder value."""

    def draw_item(self, context: bpy.types.Context, layout: bpy.types.UILayout,
                  data: MotionNetRobotObject, item: MotionNetRobotJoint, icon: int,
                  active_data: MotionNetRobotObject, active_property: str, index: int = 0,
                  flt_flag: int = 0) -> None:
        row = layout.row(align=True)
        row.prop(item, "name", text="", emboss=False)
        row.label(text=f"#{item.motor_id}  {item.bone}.{item.axis.lower()}")
        row.label(text=str(item.encoder))


class _RobotPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "MotionNet"
    bl_order = 100  # below the character, simulation, controller and takes panels


def _active() -> Active:
    return ACTIVE


class MOTIONNET_PT_robot(_RobotPanel, bpy.types.Panel):
    bl_label = "Robot"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet_robot
        session, streamer = _active()["session"], _active()["streamer"]
        column = layout.column(align=True)
        column.enabled = session is None
        column.prop(settings, "port")
        if settings.port == PORT_URL:
            column.prop(settings, "url")
        column.prop(settings, "baudrate")
        row = layout.row(align=True)
        if session is None:
            row.operator("motionnet.robot_connect", icon="LINKED")
        else:
            row.operator("motionnet.robot_disconnect", icon="UNLINKED")
        layout.prop(settings, "step_size")
        row = layout.row(align=True)
        row.prop(settings, "source", text="")
        row.prop(settings, "frames")
        row = layout.row(align=True)
        row.enabled = session is not None and streamer is None
        row.operator("motionnet.robot_stream", icon="PLAY")
        row.operator("motionnet.robot_send_pose", icon="ARMATURE_DATA")
        row = layout.row(align=True)
        row.alert = True
        row.scale_y = 1.5
        row.operator("motionnet.robot_estop", icon="CANCEL")
        if session is not None and session.estopped:
            layout.operator("motionnet.robot_resume", icon="PLAY")
        if settings.status:
            layout.label(text=settings.status)


class MOTIONNET_PT_robot_sensors(_RobotPanel, bpy.types.Panel):
    bl_label = "Sensors and Log"
    bl_parent_id = "MOTIONNET_PT_robot"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet_robot
        if settings.last_seq >= 0:
            layout.label(text=f"posture {settings.last_seq}")
        column = layout.column(align=True)
        column.label(text="Foot pressure (N): left 0-3, right 4-7")
        row = column.row(align=True)
        for index in range(8):
            row.prop(settings, "foot_pressure", index=index, text="")
        layout.prop(settings, "accelerometer")
        layout.prop(settings, "gyro")
        layout.prop(settings, "log_path")
        if settings.log_file:
            layout.label(text=f"logging to {settings.log_file}")
        row = layout.row(align=True)
        row.operator("motionnet.robot_plot_log", icon="GRAPH")
        if PLOT_IMAGE in bpy.data.images:
            row.label(text=f"Image '{PLOT_IMAGE}'")


class MOTIONNET_PT_robot_joints(_RobotPanel, bpy.types.Panel):
    bl_label = "Joint Map"
    bl_parent_id = "MOTIONNET_PT_robot"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        obj = context.scene.motionnet.character
        if obj is None:
            layout.label(text="Choose a character in the Character panel")
            return
        robot = obj.motionnet_robot
        layout.operator("motionnet.robot_default_joint_map", icon="ARMATURE_DATA")
        row = layout.row()
        row.template_list("MOTIONNET_UL_robot_joints", "", robot, "joints", robot,
                          "joint_index", rows=5)
        column = row.column(align=True)
        column.operator("motionnet.robot_joint_add", icon="ADD", text="")
        column.operator("motionnet.robot_joint_remove", icon="REMOVE", text="")
        row = layout.row(align=True)
        row.operator("motionnet.robot_import_joint_map", icon="IMPORT", text="Import")
        row.operator("motionnet.robot_export_joint_map", icon="EXPORT", text="Export")
        if not 0 <= robot.joint_index < len(robot.joints):
            return
        item = robot.joints[robot.joint_index]
        box = layout.box()
        box.prop(item, "name")
        box.prop(item, "motor_id")
        box.prop_search(item, "bone", obj.data, "bones")
        box.row().prop(item, "axis", expand=True)
        column = box.column(align=True)
        column.prop(item, "ticks_per_radian")
        column.prop(item, "zero_offset")
        box.row().prop(item, "direction", expand=True)
        row = box.row(align=True)
        row.prop(item, "min_ticks")
        row.prop(item, "max_ticks")
        box.prop(item, "max_velocity")
        box.label(text=f"goal {item.goal}   encoder {item.encoder}")
        if _active()["session"] is not None:
            box.label(text="Changes apply at the next Connect", icon="INFO")


class MOTIONNET_PT_footsteps(_RobotPanel, bpy.types.Panel):
    bl_label = "Footsteps"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        settings = context.scene.motionnet_robot
        layout.prop(settings, "obstacle_source")
        if settings.obstacle_source == "COLLECTION":
            layout.prop(settings, "obstacle_collection", text="")
        obj = context.active_object
        if obj is not None and obj != context.scene.motionnet.character:
            layout.prop(obj.motionnet_robot, "is_obstacle", text=f"'{obj.name}' is an obstacle")
        layout.prop(settings, "goal_source")
        if settings.goal_source == "EMPTY":
            layout.prop(settings, "goal", text="")
        column = layout.column(align=True)
        column.prop(settings, "resolution")
        column.prop(settings, "clearance")
        column.prop(settings, "margin")
        column = layout.column(align=True)
        column.prop(settings, "max_step_length")
        column.prop(settings, "step_width")
        column.prop(settings, "width_tolerance")
        column.prop(settings, "max_turn")
        row = layout.row(align=True)
        row.prop(settings, "foot_length", text="Foot")
        row.prop(settings, "foot_width", text="")
        layout.operator("motionnet.plan_footsteps", icon="MOD_DYNAMICPAINT")
        if settings.plan_status:
            layout.label(text=settings.plan_status)


classes = (
    MotionNetRobotJoint,
    MotionNetRobotObject,
    MotionNetRobotScene,
    MOTIONNET_UL_robot_joints,
    MOTIONNET_PT_robot,
    MOTIONNET_PT_robot_sensors,
    MOTIONNET_PT_robot_joints,
    MOTIONNET_PT_footsteps,
)


def register() -> None:
    bpy.types.Scene.motionnet_robot = bpy.props.PointerProperty(
        type=MotionNetRobotScene, description="the scene's robot connection, streaming, sensor "
        "readings and footstep planning")
    bpy.types.Object.motionnet_robot = bpy.props.PointerProperty(
        type=MotionNetRobotObject, description="robot data of this object: an armature's joint "
        "map, and whether footstep planning walks around it")


def unregister() -> None:
    del bpy.types.Object.motionnet_robot
    del bpy.types.Scene.motionnet_robot
