"""The Robot panel's operators: connect, stream, send a pose, e-stop, the joint map, the log
plot, and footstep planning over the scene.

They only drive the classes of `session` (over `robot.session`) and `footsteps`.
Headless (`bpy.app.background`) Stream runs synchronously in `execute`, paced at the frame rate,
since background Blender sends modal operators no events.
"""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import time
from pathlib import Path

import bpy
import serial
from bpy_extras.io_utils import ExportHelper, ImportHelper

from ...robot.errors import JointMapError, LinkError, PlanningError, SafetyError
from ...robot.framing import FrameEncoder
from ...robot.joint_map import JointMap
from ...robot.link import open_link
from ...robot.messages import UI_KINDS, Hello, MessageStream, encode_message
from ...robot.session import RobotSession, StreamError, joint_map_from_character
from ..character.armature import character_of
from ..errors import CharacterError, MotionNetError
from ..io.operators import JsonFile, save_reported
from ..nodes.fcurves import scene_fps
from ..preferences import cache_folder
from ..ui import list_ops, online
from ..ui.plots import show_image
from .footsteps import draw_plan, plan_scene
from .panels import (
    PLOT_IMAGE,
    PORT_EMULATOR,
    PORT_LOOP,
    PORT_URL,
    MotionNetRobotJoint,
    MotionNetRobotObject,
    MotionNetRobotScene,
    joint_map_of,
    set_joint_map,
    show_session,
)
from .session import (
    ACTIVE,
    PoseReader,
    PoseStreamer,
    close_session,
    end_stream_on_load,
    plot_log,
)

MODAL_SETTLE = 0.5  # s the modal stream waits for the last log when it ends (UI stays live)


def _redraw(context: bpy.types.Context) -> None:
    screen = getattr(context, "screen", None)
    for area in screen.areas if screen is not None else ():
        if area.type == "VIEW_3D":
            area.tag_redraw()


def _character(operator: bpy.types.Operator,
               context: bpy.types.Context) -> bpy.types.Object | None:
    obj = context.scene.motionnet.character
    if obj is None:
        operator.report({"ERROR"}, "choose a character in the MotionNet Character panel")
    return obj


def _reader(context: bpy.types.Context, joint_map: JointMap) -> PoseReader:
    """The pose reader of the scene's character for `joint_map` (JointMapError names a joint
    whose bone is missing)."""

    obj = context.scene.motionnet.character
    return PoseReader(obj, joint_map, character_of(obj))


def _show(context: bpy.types.Context) -> None:
    session = ACTIVE["session"]
    if session is not None:
        show_session(context.scene, session)


def _connected(operator: bpy.types.Operator) -> RobotSession | None:
    """The open connection, or None reported (an operator whose poll let it run without one)."""
    session = ACTIVE["session"]
    if session is None:
        operator.report({"ERROR"}, "not connected to a robot: press Connect first")
    return session


def log_path_for(settings: MotionNetRobotScene) -> Path:
    """The CSV of a new connection: the user's path, else a new file in the cache folder."""

    if settings.log_path:
        return Path(bpy.path.abspath(settings.log_path))
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path(cache_folder()) / "robot" / f"robot_log_{stamp}.csv"


class MOTIONNET_OT_robot_connect(bpy.types.Operator):
    """Connect to the robot on the chosen port (the emulator: start it in the background first)
    with the character's joint map"""

    bl_idname = "motionnet.robot_connect"
    bl_label = "Connect"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return ACTIVE["session"] is None and context.scene.motionnet.character is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        scene = context.scene
        settings = scene.motionnet_robot
        obj = _character(self, context)
        if obj is None:
            return {"CANCELLED"}
        try:
            joint_map = joint_map_of(obj)
            if not len(joint_map):
                raise MotionNetError(f"'{obj.name}' has no joint map: press Default Joint Map "
                                     f"or import one")
            _reader(context, joint_map)  # every bone and axis checked before connecting
        except (JointMapError, MotionNetError) as error:
            self.report({"ERROR"}, f"joint map of '{obj.name}': {error}")
            return {"CANCELLED"}
        port = settings.port
        if not port:
            self.report({"ERROR"}, "choose the robot's port (the one chosen is gone)")
            return {"CANCELLED"}
        if port == PORT_LOOP:
            return self._loopback(settings.baudrate)
        url = settings.url.strip() if port == PORT_URL else port
        if port == PORT_URL and not url:
            self.report({"ERROR"}, "type the robot's URL (e.g. socket://robot:5000)")
            return {"CANCELLED"}
        refusal = "" if port == PORT_EMULATOR else online.offline_refusal(url)
        if refusal:
            self.report({"ERROR"}, refusal)
            return {"CANCELLED"}
        log_path = log_path_for(settings)
        where = "the emulator" if port == PORT_EMULATOR else url
        try:
            session = RobotSession.start(joint_map, url, emulate=port == PORT_EMULATOR,
                                         baudrate=settings.baudrate,
                                         frame_rate=scene_fps(scene),
                                         step_size=settings.step_size, log_path=log_path)
        except (LinkError, serial.SerialException, OSError, ValueError) as error:
            self.report({"ERROR"}, f"cannot connect to {where}: {error}")
            return {"CANCELLED"}
        ACTIVE["session"] = session
        settings.log_file = str(log_path)
        settings.last_seq = -1
        _show(context)
        status = session.status
        assert status is not None  # connect() read the robot's status
        self.report({"INFO"}, f"connected to {session.url}: {len(joint_map)} motors, robot "
                    f"expects posture {status.next_seq}, queue {status.queue_capacity}")
        return {"FINISHED"}

    def _loopback(self, baudrate: int) -> set[str]:
        """loop:// echoes what is written: check that a framed message survives the serial
        layer (there is no robot to stream to)."""

        frame = encode_message(FrameEncoder(), Hello(0x4D4E))
        port = open_link("loop://", baudrate, timeout=0.2)
        try:
            port.write(frame)
            echoed = port.read(len(frame))
        finally:
            port.close()
        messages = MessageStream(UI_KINDS).feed(echoed)
        if messages != [Hello(0x4D4E)]:
            self.report({"ERROR"}, f"loop:// returned {len(echoed)} of {len(frame)} bytes, "
                        f"not the frame written")
            return {"CANCELLED"}
        self.report({"INFO"}, f"loop:// echoed a {len(frame)}-byte frame intact: the serial "
                    f"layer works; no robot answers there (choose the emulator to stream)")
        return {"FINISHED"}


class MOTIONNET_OT_robot_disconnect(bpy.types.Operator):
    """Stop streaming and close the connection (and the emulator, if it was started)"""

    bl_idname = "motionnet.robot_disconnect"
    bl_label = "Disconnect"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return ACTIVE["session"] is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        session = _connected(self)
        if session is None:
            return {"CANCELLED"}
        _show(context)
        close_session()
        context.scene.motionnet_robot.status = f"disconnected from {session.url}"
        self.report({"INFO"}, f"disconnected: {session.sent} postures sent, "
                    f"{session.rows} logged to {session.log_path}")
        return {"FINISHED"}


class MOTIONNET_OT_robot_stream(bpy.types.Operator):
    """Stream one posture per frame at the scene frame rate from the chosen source.
    Esc: emergency stop. Enter: stop streaming (the robot holds the last posture)"""

    bl_idname = "motionnet.robot_stream"
    bl_label = "Stream"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return ACTIVE["session"] is not None and ACTIVE["streamer"] is None

    def _start(self, context: bpy.types.Context, bounded: bool) -> PoseStreamer | None:
        scene = context.scene
        settings = scene.motionnet_robot
        session = _connected(self)
        if session is None:
            return None
        if session.estopped:
            self.report({"ERROR"}, "emergency stop engaged: press Resume first")
            return None
        session.step_size = settings.step_size
        session.client.frame_rate = scene_fps(scene)
        frames = settings.frames
        if bounded and not frames and settings.source == "LIVE":
            frames = scene.frame_end - scene.frame_start + 1  # headless: no Enter to stop it
        try:
            streamer = PoseStreamer(session, _reader(context, session.joint_map), scene,
                                    settings.source, frames)
        except (StreamError, JointMapError, CharacterError) as error:
            self.report({"ERROR"}, str(error))
            return None
        ACTIVE["streamer"] = streamer
        if streamer.total:
            context.window_manager.progress_begin(0, streamer.total)
        return streamer

    def _end(self, context: bpy.types.Context, streamer: PoseStreamer,
             settle: float) -> set[str]:
        context.window_manager.progress_end()
        streamer.finish(settle)
        ACTIVE["streamer"] = None
        _show(context)
        session = streamer.session
        text = f"streamed {streamer.index} frames ({streamer.stopped}); {session.status_text()}"
        context.scene.motionnet_robot.status = text
        if streamer.error:
            self.report({"ERROR"}, streamer.error)
            return {"CANCELLED"}
        self.report({"WARNING"} if session.estopped else {"INFO"}, text)
        return {"FINISHED"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        streamer = self._start(context, bounded=True)
        if streamer is None:
            return {"CANCELLED"}
        period = 1.0 / streamer.frame_rate
        deadline = time.monotonic()
        while streamer.step():
            context.window_manager.progress_update(streamer.index)
            deadline += period
            time.sleep(max(0.0, deadline - time.monotonic()))
        return self._end(context, streamer, settle=2.0)

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        if bpy.app.background or context.window is None:  # no events would ever come
            return self.execute(context)
        streamer = self._start(context, bounded=False)
        if streamer is None:
            return {"CANCELLED"}
        self._streamer = streamer
        manager = context.window_manager
        self._timer = manager.event_timer_add(1.0 / streamer.frame_rate, window=context.window)
        manager.modal_handler_add(self)
        context.workspace.status_text_set("Streaming to the robot   [Esc] E-STOP   [Enter] stop")
        return {"RUNNING_MODAL"}

    def modal(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        streamer = self._streamer
        if event.value == "PRESS" and event.type == "ESC":
            bpy.ops.motionnet.robot_estop()
        elif event.value == "PRESS" and event.type in ("RET", "NUMPAD_ENTER"):
            streamer.stop("stopped")
        elif event.type == "TIMER" and streamer.active:
            try:
                streamer.step()
            except ReferenceError:  # the character was deleted during the stream
                streamer.stop("the character is gone", error=True)
            context.window_manager.progress_update(streamer.index)
            _show(context)
            _redraw(context)
        if not streamer.active or ACTIVE["streamer"] is not streamer:
            context.window_manager.event_timer_remove(self._timer)
            context.workspace.status_text_set(None)
            result = self._end(context, streamer, settle=MODAL_SETTLE)
            _redraw(context)
            return result
        return {"PASS_THROUGH"}


class MOTIONNET_OT_robot_send_pose(bpy.types.Operator):
    """Send the character's current pose as one posture, and wait for its data log"""

    bl_idname = "motionnet.robot_send_pose"
    bl_label = "Send Current Pose"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return ACTIVE["session"] is not None and ACTIVE["streamer"] is None

    def execute(self, context: bpy.types.Context) -> set[str]:
        session = _connected(self)
        if session is None:
            return {"CANCELLED"}
        session.step_size = context.scene.motionnet_robot.step_size
        try:
            report = session.send(_reader(context, session.joint_map).angles())
        except (SafetyError, LinkError, JointMapError, CharacterError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        session.settle(1.0)
        _show(context)
        clamped = f", {len(report.clamps)} goals clamped" if report.clamps else ""
        self.report({"WARNING"} if report.clamps else {"INFO"},
                    f"sent posture {report.seq}{clamped}")
        return {"FINISHED"}


class MOTIONNET_OT_robot_estop(bpy.types.Operator):
    """Emergency stop: stop streaming now; the robot freezes where it is and refuses postures
    until Resume"""

    bl_idname = "motionnet.robot_estop"
    bl_label = "E-STOP"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return ACTIVE["session"] is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        session, streamer = _connected(self), ACTIVE["streamer"]
        if streamer is not None:
            streamer.stop("emergency stop")
        if session is None:
            return {"CANCELLED"}
        try:
            status = session.estop()
        except LinkError as error:
            self.report({"ERROR"}, f"E-STOP did not reach the robot: {error}. Streaming is "
                        f"stopped; cut the robot's power if it moves")
            return {"CANCELLED"}
        _show(context)
        self.report({"WARNING"}, f"E-STOP engaged: robot holding, queue {status.queue_used}; "
                    f"press Resume to stream again")
        return {"FINISHED"}


class MOTIONNET_OT_robot_resume(bpy.types.Operator):
    """Release the emergency stop (the robot accepts postures again)"""

    bl_idname = "motionnet.robot_resume"
    bl_label = "Resume"

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        session = ACTIVE["session"]
        return session is not None and session.estopped

    def execute(self, context: bpy.types.Context) -> set[str]:
        session = _connected(self)
        if session is None:
            return {"CANCELLED"}
        try:
            status = session.resume()
        except LinkError as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        _show(context)
        self.report({"INFO"}, f"resumed: the robot expects posture {status.next_seq}")
        return {"FINISHED"}


class MOTIONNET_OT_robot_default_joint_map(bpy.types.Operator):
    """Replace the character's joint map with one motor per joint axis of its description"""

    bl_idname = "motionnet.robot_default_joint_map"
    bl_label = "Default Joint Map"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = _character(self, context)
        if obj is None:
            return {"CANCELLED"}
        try:
            joint_map, warnings = joint_map_from_character(character_of(obj))
        except (CharacterError, JointMapError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        set_joint_map(obj, joint_map)
        for warning in warnings:
            self.report({"WARNING"}, warning)
        self.report({"INFO"}, f"'{obj.name}': {len(joint_map)} motors")
        return {"FINISHED"}


def _robot_owner(context: bpy.types.Context) -> MotionNetRobotObject | None:
    obj = context.scene.motionnet.character
    return obj.motionnet_robot if obj is not None else None


def _fill_motor(context: bpy.types.Context, robot: MotionNetRobotObject,
                item: MotionNetRobotJoint) -> None:
    """A new motor: the first free id, on the active bone (if any), named after it."""
    others = list(robot.joints)[:-1]
    used = {other.motor_id for other in others}
    names = {other.name for other in others}
    bones = robot.id_data.data.bones
    bone = bones.active.name if bones.active else ""
    item.motor_id = min(set(range(1, 253)) - used, default=0)
    base = f"{bone or 'motor'}_x"
    item.name = base if base not in names else f"{base}.{len(robot.joints)}"
    item.bone = bone


ROBOT_JOINTS = list_ops.declare(list_ops.ListSpec(
    "robot_joints", _robot_owner, "joints", "joint_index", fill=_fill_motor))
MOTIONNET_OT_robot_joint_add = list_ops.list_operator(
    ROBOT_JOINTS, "ADD", "motionnet.robot_joint_add", "Add Motor",
    "Add a motor to the joint map (on the active bone, if any)")
MOTIONNET_OT_robot_joint_remove = list_ops.list_operator(
    ROBOT_JOINTS, "REMOVE", "motionnet.robot_joint_remove", "Remove Motor",
    "Remove the active motor from the joint map")


class MOTIONNET_OT_robot_export_joint_map(JsonFile, bpy.types.Operator, ExportHelper):
    """Save the character's joint map as JSON (robot.joint_map's format)"""

    bl_idname = "motionnet.robot_export_joint_map"
    bl_label = "Export Joint Map"

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = _character(self, context)
        if obj is None:
            return {"CANCELLED"}

        def save() -> str:
            joint_map = joint_map_of(obj)
            joint_map.save(self.filepath)
            return f"saved {len(joint_map)} motors to {self.filepath}"

        return save_reported(self, save, (JointMapError, OSError),
                             f"joint map of '{obj.name}' not saved")


class MOTIONNET_OT_robot_import_joint_map(JsonFile, bpy.types.Operator, ImportHelper):
    """Replace the character's joint map with one read from JSON (robot.joint_map's format)"""

    bl_idname = "motionnet.robot_import_joint_map"
    bl_label = "Import Joint Map"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = _character(self, context)
        if obj is None:
            return {"CANCELLED"}
        try:  # the whole file is read and checked before the object's map is replaced
            joint_map = JointMap.load(self.filepath)
            set_joint_map(obj, joint_map)
        except JointMapError as error:
            self.report({"ERROR"}, f"{self.filepath}: {error}")
            return {"CANCELLED"}
        except OSError as error:
            self.report({"ERROR"}, f"{self.filepath}: cannot read: {error.strerror or error}")
            return {"CANCELLED"}
        missing = sorted({j.bone for j in joint_map.joints} - set(obj.data.bones.keys()))
        if missing:
            self.report({"WARNING"}, f"'{obj.name}' has no bones {', '.join(missing)}: those "
                        f"motors cannot stream until their bones are set")
        self.report({"INFO"}, f"'{obj.name}': {len(joint_map)} motors from {self.filepath}")
        return {"FINISHED"}


class MOTIONNET_OT_robot_plot_log(bpy.types.Operator):
    """Plot the robot log (foot pressure; the active motor's goal and encoder) as the Image
    'MotionNet Robot Log', saved as a PNG beside the CSV"""

    bl_idname = "motionnet.robot_plot_log"
    bl_label = "Plot Log"

    def execute(self, context: bpy.types.Context) -> set[str]:
        settings = context.scene.motionnet_robot
        session = ACTIVE["session"]
        if session is not None:
            session.poll()
        csv_path = settings.log_file or (str(session.log_path) if session else "")
        if not csv_path:
            self.report({"ERROR"}, "no robot log yet: connect and stream first")
            return {"CANCELLED"}
        joint = ""
        obj = context.scene.motionnet.character
        if obj is not None and 0 <= obj.motionnet_robot.joint_index < len(
                obj.motionnet_robot.joints):
            joint = obj.motionnet_robot.joints[obj.motionnet_robot.joint_index].name
        try:
            png = plot_log(csv_path, Path(csv_path).with_suffix(".png"), joint)
            image = show_image(png, PLOT_IMAGE)
        except (OSError, ValueError, KeyError) as error:
            self.report({"ERROR"}, f"cannot plot {csv_path}: {error}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"plotted {csv_path} as Image '{image.name}' ({png})")
        return {"FINISHED"}


class MOTIONNET_OT_plan_footsteps(bpy.types.Operator):
    """Plan footsteps from the character to the goal around the obstacles, and draw the path
    and footprints in the "Footsteps" collection (replacing the previous plan)"""

    bl_idname = "motionnet.plan_footsteps"
    bl_label = "Plan Footsteps"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        scene = context.scene
        settings = scene.motionnet_robot
        obj = _character(self, context)
        if obj is None:
            return {"CANCELLED"}
        try:
            result = plan_scene(scene, settings, obj)
        except (PlanningError, MotionNetError) as error:
            settings.plan_status = f"no plan: {error}"
            self.report({"ERROR"}, f"no footstep plan: {error}")
            return {"CANCELLED"}
        draw_plan(scene, result, obj.matrix_world.translation.z, settings.foot_length,
                  settings.foot_width)
        plan = result.plan
        settings.plan_steps = result.steps
        settings.plan_length = plan.length
        settings.plan_status = (f"{result.steps} steps ({len(plan.footsteps)} footprints), "
                                f"path {plan.length:.2f} m, {len(result.obstacles)} obstacles")
        self.report({"INFO"}, settings.plan_status)
        return {"FINISHED"}


classes = (
    MOTIONNET_OT_robot_connect,
    MOTIONNET_OT_robot_disconnect,
    MOTIONNET_OT_robot_stream,
    MOTIONNET_OT_robot_send_pose,
    MOTIONNET_OT_robot_estop,
    MOTIONNET_OT_robot_resume,
    MOTIONNET_OT_robot_default_joint_map,
    MOTIONNET_OT_robot_joint_add,
    MOTIONNET_OT_robot_joint_remove,
    MOTIONNET_OT_robot_export_joint_map,
    MOTIONNET_OT_robot_import_joint_map,
    MOTIONNET_OT_robot_plot_log,
    MOTIONNET_OT_plan_footsteps,
)


def register() -> None:
    bpy.app.handlers.load_pre.append(end_stream_on_load)


def unregister() -> None:
    if end_stream_on_load in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(end_stream_on_load)
    close_session()
