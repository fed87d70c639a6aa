"""The binding of a motion network to the simulation (thesis 3.6, figure 3.4).

At each 60 Hz tick `NetworkController` reads the feedback channels of the last physics tick,
evaluates the network, and turns its control-channel values into the generic controllers'
targets and parameters; between ticks the generic controllers run at every physics step.
The physics package has no behaviour-specific code: walking or jumping lives in the network.

End-effector targets (`effector_position`, `effector_rotation`) are in the character frame
with its origin at the root's floor projection (x forward, y left, z up), shifted by the
`root_position` channel; they are solved by the analytic IK into joint targets.

Device channels (feedback channels declared with source="device", e.g. `hand_progress` from the
depth-image network) are not measured by the physics: whoever owns the device writes them into
`NetworkController.device_values`, and each tick merges them into the feedback the network reads.

How a control channel applies is declared once: its `application` in node_tree/channels.py is
a key of `APPLY` here, and the two are checked against each other at import, so a channel that
nothing applies (or an apply function no channel uses) fails loudly instead of doing nothing.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, MutableMapping
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ..node_tree.channels import CONTROL_CHANNELS, FEEDBACK_CHANNELS, ChannelSpec
from ..node_tree.network import ChannelKey, Network
from ..node_tree.text import excerpt
from ..node_tree.values import Step
from .character import Vec3
from .control import BalanceGains, Controller, ControlTargets
from .errors import ControlError
from .feedback import read_feedback
from .frames import heading_quat
from .ik import Pose, character_to_base, find_limbs, solve
from .rotation import quat_from_axis_angle, yaw_rotate

if TYPE_CHECKING:
    from .simulation import Simulation

_AXIS = {"x": 0, "y": 1, "z": 2}
DEVICE_CHANNELS = tuple(name for name, spec in FEEDBACK_CHANNELS.items()
                        if spec.source == "device")


class DeviceChannelError(ControlError):
    """A device value for a name that is not a device feedback channel, or not a finite number."""


class DeviceValues(MutableMapping):
    """The live device inputs of a run, by channel name: only declared device channels (scalar)
    are accepted, so a typo or a physics channel fails where it is written, not silently."""

    def __init__(self) -> None:
        self._values: dict[str, float] = {}

    def __setitem__(self, name: str, value: float) -> None:
        if name not in DEVICE_CHANNELS:
            what = ("a physics feedback channel" if name in FEEDBACK_CHANNELS
                    else "not a feedback channel")
            raise DeviceChannelError(f"device value {excerpt(name)}: {what}; device channels are "
                                     f"{', '.join(DEVICE_CHANNELS) or 'none'}")
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise DeviceChannelError(f"device value {excerpt(name)} must be a number, got "
                                     f"{excerpt(value)}") from None
        if not math.isfinite(number):
            raise DeviceChannelError(f"device value {excerpt(name)} must be finite, got {number}")
        self._values[name] = number

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def __delitem__(self, name: str) -> None:
        del self._values[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"DeviceValues({self._values!r})"


class NetworkController:
    """Drives a Simulation's generic controllers from a compiled motion network."""

    def __init__(self, sim: Simulation, network: Network, base: ControlTargets | None = None,
                 gains: BalanceGains | None = None) -> None:
        self.sim = sim
        self.network = network
        self.base = base if base is not None else ControlTargets()
        self.controller = Controller(sim, _copy_targets(self.base), gains)
        self.limbs = find_limbs(sim.character)
        self.values: dict[ChannelKey, object] = {}
        self.feedback: dict = {}
        self.device_values = DeviceValues()  # read at every tick; a missing channel reads 0
        self._check_targets()
        self.network.reset()

    def _check_targets(self) -> None:
        """Every channel target must exist on this character (joint or limb end body)."""
        joints = set(self.sim.index.joints)
        for _, targets in self.network.outputs:
            for key, _ in targets:
                spec = CONTROL_CHANNELS[key.channel]
                if spec.target in ("joint", "optional-joint") and key.target is not None:
                    if key.target not in joints:
                        raise ControlError(f"channel {key}: the character has no joint "
                                           f"{excerpt(key.target)}")
                if spec.target == "body" and key.target not in self.limbs:
                    raise ControlError(f"channel {key}: {excerpt(key.target)} is not the end of "
                                       "an IK "
                                       f"limb; limbs end at {', '.join(self.limbs)}")

    # -- the controller contract of Simulation ----------------------------------------------
    def on_tick(self, sim: Simulation) -> None:
        self.feedback = read_feedback(sim, self.controller, forward=False).as_dict()
        self.feedback.update(self.device_values)
        self.values = self.network.evaluate(sim.time, self.feedback)
        self.controller.targets = self.targets_for(self.values)
        self.controller.on_tick(sim)

    def before_step(self, sim: Simulation) -> None:
        self.controller.before_step(sim)

    def get_state(self) -> dict:
        return {"controller": self.controller.get_state(),
                "network": self.network.get_state()}

    def set_state(self, state: dict) -> None:
        self.controller.set_state(state["controller"])
        self.network.set_state(state["network"])

    # -- channels to targets -----------------------------------------------------------------
    def targets_for(self, values: dict[ChannelKey, object]) -> ControlTargets:
        """The controller targets one tick's control-channel values ask for: the base targets
        with each channel applied by its entry in APPLY, then the IK for the end effectors."""
        t = _copy_targets(self.base)
        grouped: dict[tuple[str, str | None], dict] = {}
        for key, value in values.items():
            if not (math.isfinite(value) if type(value) is float else _finite(value)):
                raise ControlError(f"node {excerpt(self._source_of(key))}: channel {key} is not "
                                   f"finite, got {excerpt(value)}")
            grouped.setdefault((key.channel, key.target), {})[key.component] = value
        ik = _Effectors()
        apply = _APPLY_BY_CHANNEL
        for (channel, target), parts in grouped.items():
            apply[channel](self, t, channel, target, parts, ik)
        if ik.ends:
            self._solve_effectors(t, ik.ends, ik.root_offset)
        return t

    def _source_of(self, key: ChannelKey) -> str:
        """The ControlOutput node that drives channel `key` (for error messages)."""
        for evaluator, targets in self.network.outputs:
            if any(target == key for target, _ in targets):
                return evaluator.node.id
        for evaluator, targets in self.network.outputs:  # any component of it
            if any((target.channel, target.target) == (key.channel, key.target)
                   for target, _ in targets):
                return evaluator.node.id
        return "?"

    def _rotation(self, vector: np.ndarray, channel: str, target: str | None) -> np.ndarray:
        """The quaternion of a rotation-vector channel; a vector too long for its angle to be
        a float is a ControlError naming the node and the channel."""
        angle = float(np.linalg.norm(vector))
        if not math.isfinite(angle):  # squares past the float range: the same length, scaled
            angle = math.hypot(*(float(v) for v in vector))
        if not math.isfinite(angle):
            key = ChannelKey(channel, target)
            raise ControlError(f"node {excerpt(self._source_of(key))}: channel {key}: the "
                               f"rotation vector {excerpt(vector.tolist())} is too long")
        return quat_from_axis_angle(vector, angle)

    def _joint_value(self, joint: str, parts: dict) -> object:
        slots = self.sim.index.joint(joint)
        count = len(slots.dofs)
        if None in parts:
            value = _numeric(parts[None])
            if isinstance(value, tuple):
                return value if slots.type == "ball" else value[:count]
            return value if count == 1 else (value,) + (0.0,) * (count - 1)
        vector = [0.0, 0.0, 0.0]
        for component, value in parts.items():
            vector[_AXIS[component]] = float(_numeric(value))
        if slots.type == "ball":
            return tuple(vector)
        return vector[0] if count == 1 else tuple(vector[:count])

    def _solve_effectors(self, t: ControlTargets, effectors: dict,
                         root_offset: np.ndarray | None) -> None:
        if root_offset is None:
            root_offset = np.zeros(3)
        data = self.sim.data
        root_id = self.sim.index.root_id
        root_position = data.xpos[root_id].copy()
        heading = heading_quat(data.xquat[root_id])
        origin = np.array([root_position[0], root_position[1], 0.0])
        frame = Pose(origin + yaw_rotate(heading, root_offset), heading)
        for end, channels in effectors.items():
            limb = self.limbs[end]
            base_id = self.sim.index.body_id(limb.base)
            base_pose = Pose(data.xpos[base_id].copy(), data.xquat[base_id].copy())
            position = channels.get("effector_position")
            if position is None:
                continue  # an orientation alone keeps the joint targets
            rotation = channels.get("effector_rotation")
            orientation = None
            if rotation is not None:
                vector = np.asarray(rotation, dtype=float)
                orientation = self._rotation(vector, "effector_rotation", end)
            local, local_quat = character_to_base(np.asarray(position, dtype=float), base_pose,
                                                  frame, orientation)
            solution = solve(limb, local, local_quat)
            t.pose[limb.root] = tuple(solution.root_quat)
            t.pose[limb.middle] = float(solution.middle_angle)
            t.pose[limb.end] = tuple(float(a) for a in solution.end_angles)


class _Effectors:
    """What one tick asks of the IK: the end effectors' channels and the root offset that
    shifts their frame (applied only when an effector has a position)."""

    __slots__ = ("ends", "root_offset")

    def __init__(self) -> None:
        self.ends: dict[str, dict[str, object]] = {}
        self.root_offset: np.ndarray | None = None


# -- how each control channel applies (its `application` in node_tree/channels.py) -------------
# Each takes the driver, the targets being built, the channel, its target (joint, body or None),
# the channel's values by component, and the pending IK request.
Apply = Callable[["NetworkController", ControlTargets, str, "str | None", dict, _Effectors],
                 None]


def _apply_joint_target(driver: NetworkController, t: ControlTargets, channel: str,
                        target: str | None, parts: dict, ik: _Effectors) -> None:
    joint = cast(str, target)  # a joint channel always names its joint
    t.pose[joint] = driver._joint_value(joint, parts)


def _apply_joint_offset(driver: NetworkController, t: ControlTargets, channel: str,
                        target: str | None, parts: dict, ik: _Effectors) -> None:
    joint = cast(str, target)  # a joint channel always names its joint
    t.offsets[joint] = driver._joint_value(joint, parts)


def _apply_effector(driver: NetworkController, t: ControlTargets, channel: str,
                    target: str | None, parts: dict, ik: _Effectors) -> None:
    # an effector channel always names its limb's end body
    ik.ends.setdefault(cast(str, target), {})[channel] = _vector(parts)


def _apply_root_offset(driver: NetworkController, t: ControlTargets, channel: str,
                       target: str | None, parts: dict, ik: _Effectors) -> None:
    ik.root_offset = np.asarray(_vector(parts))


def _apply_root_orientation(driver: NetworkController, t: ControlTargets, channel: str,
                            target: str | None, parts: dict, ik: _Effectors) -> None:
    rotation = np.asarray(_vector(parts))
    t.root_orientation = tuple(driver._rotation(rotation, channel, target))


def _apply_desired_com_velocity(driver: NetworkController, t: ControlTargets, channel: str,
                                target: str | None, parts: dict, ik: _Effectors) -> None:
    vector = _vector(parts)
    t.desired_com_velocity = (vector[0], vector[1])


def _apply_toe_heel_ratio(driver: NetworkController, t: ControlTargets, channel: str,
                          target: str | None, parts: dict, ik: _Effectors) -> None:
    t.toe_heel_ratio = _scalar(parts)


def _apply_stance_swing_ratio(driver: NetworkController, t: ControlTargets, channel: str,
                              target: str | None, parts: dict, ik: _Effectors) -> None:
    t.stance_swing_ratio = _scalar(parts)


def _apply_stiffness(driver: NetworkController, t: ControlTargets, channel: str,
                     target: str | None, parts: dict, ik: _Effectors) -> None:
    if target is None:
        t.stiffness = max(_scalar(parts), 0.0)
    else:
        t.joint_stiffness[target] = max(_scalar(parts), 0.0)


def _apply_stance(driver: NetworkController, t: ControlTargets, channel: str,
                  target: str | None, parts: dict, ik: _Effectors) -> None:
    t.stance = "left" if _high(parts) else "right"


def _apply_tracking_frame(driver: NetworkController, t: ControlTargets, channel: str,
                          target: str | None, parts: dict, ik: _Effectors) -> None:
    # a tracking-frame channel always names its joint
    t.frames[cast(str, target)] = "character" if _high(parts) else "parent"


def _apply_gravity_compensation(driver: NetworkController, t: ControlTargets, channel: str,
                                target: str | None, parts: dict, ik: _Effectors) -> None:
    compensated = set(t.gravity_compensation)
    # a gravity-compensation channel always names its joint
    (compensated.add if _high(parts) else compensated.discard)(cast(str, target))
    t.gravity_compensation = compensated


def _apply_balance(driver: NetworkController, t: ControlTargets, channel: str,
                   target: str | None, parts: dict, ik: _Effectors) -> None:
    t.balance = _high(parts)


APPLY: dict[str, Apply] = {
    "joint_target": _apply_joint_target,
    "joint_offset": _apply_joint_offset,
    "effector": _apply_effector,
    "root_offset": _apply_root_offset,
    "root_orientation": _apply_root_orientation,
    "desired_com_velocity": _apply_desired_com_velocity,
    "toe_heel_ratio": _apply_toe_heel_ratio,
    "stance_swing_ratio": _apply_stance_swing_ratio,
    "stiffness": _apply_stiffness,
    "stance": _apply_stance,
    "tracking_frame": _apply_tracking_frame,
    "gravity_compensation": _apply_gravity_compensation,
    "balance": _apply_balance,
}


def applications_by_channel(channels: Mapping[str, ChannelSpec],
                            applications: Mapping[str, Apply],
                            feedback: Mapping[str, ChannelSpec]) -> dict[str, Apply]:
    """Each control channel's apply function, checked so the declarations and this table cannot
    drift: a channel naming no application or an unknown one, an application no channel names,
    or a feedback channel naming one is a ControlError listing all of them."""
    problems = [f"control channel {name!r} names no application" for name, spec
                in channels.items() if not spec.application]
    problems += [f"control channel {name!r} names application {spec.application!r}, which "
                 "physics/network_control.py does not apply" for name, spec in channels.items()
                 if spec.application and spec.application not in applications]
    named = {spec.application for spec in channels.values()}
    problems += [f"application {key!r} is applied but no control channel names it"
                 for key in applications if key not in named]
    problems += [f"feedback channel {name!r} names application {spec.application!r}; only "
                 "control channels apply" for name, spec in feedback.items() if spec.application]
    if problems:
        raise ControlError("control channels and their applications are out of step: "
                           + "; ".join(problems))
    return {name: applications[spec.application] for name, spec in channels.items()}


_APPLY_BY_CHANNEL = applications_by_channel(CONTROL_CHANNELS, APPLY, FEEDBACK_CHANNELS)


def _copy_targets(targets: ControlTargets) -> ControlTargets:
    return ControlTargets(
        pose=dict(targets.pose), offsets=dict(targets.offsets), frames=dict(targets.frames),
        stiffness=targets.stiffness, joint_stiffness=dict(targets.joint_stiffness),
        stance=targets.stance, balance=targets.balance, root_control=targets.root_control,
        root_orientation=targets.root_orientation, toe_heel_ratio=targets.toe_heel_ratio,
        stance_swing_ratio=targets.stance_swing_ratio,
        desired_com_velocity=targets.desired_com_velocity,
        gravity_compensation=set(targets.gravity_compensation),
        effectors=dict(targets.effectors),
        stance_ankle_stiffness=targets.stance_ankle_stiffness,
        feet_in_character_frame=targets.feet_in_character_frame,
    )


def _finite(value: object) -> bool:
    """A channel value (number, step or tuple of numbers) with only finite numbers."""
    value = _numeric(value)
    if isinstance(value, tuple):
        return all(isinstance(v, (int, float)) and math.isfinite(v) for v in value)
    return isinstance(value, (int, float)) and math.isfinite(value)


def _numeric(value: Any) -> Any:
    return value.level if isinstance(value, Step) else value


def _scalar(parts: dict) -> float:
    value = _numeric(parts.get(None, next(iter(parts.values()))))
    return float(value[0] if isinstance(value, tuple) else value)


def _high(parts: dict) -> bool:
    return _scalar(parts) > 0.5


def _vector(parts: dict) -> Vec3:
    if None in parts:
        value = _numeric(parts[None])
        return cast(Vec3, tuple(float(v) for v in value) if isinstance(value, tuple) else (
            float(value),) * 3)
    vector = [0.0, 0.0, 0.0]
    for component, value in parts.items():
        vector[_AXIS[component]] = float(_numeric(value))
    return cast(Vec3, tuple(vector))

