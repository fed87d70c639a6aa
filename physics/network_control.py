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
"""

from __future__ import annotations

import math
from collections.abc import Iterator, MutableMapping

import numpy as np

from node_tree.channels import CONTROL_CHANNELS, FEEDBACK_CHANNELS
from node_tree.network import ChannelKey, Network
from node_tree.text import excerpt
from node_tree.values import Step

from .control import BalanceGains, Controller, ControlTargets
from .errors import ControlError
from .feedback import read_feedback
from .frames import heading_quat, quat_from_axis_angle
from .ik import Pose, character_to_base, find_limbs, solve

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

    def __init__(self, sim, network: Network, base: ControlTargets | None = None,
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
    def on_tick(self, sim) -> None:
        self.feedback = read_feedback(sim, self.controller, forward=False).as_dict()
        self.feedback.update(self.device_values)
        self.values = self.network.evaluate(sim.time, self.feedback)
        self.controller.targets = self._targets(self.values)
        self.controller.on_tick(sim)

    def before_step(self, sim) -> None:
        self.controller.before_step(sim)

    def get_state(self) -> dict:
        return {"controller": self.controller.get_state(),
                "network": self.network.get_state()}

    def set_state(self, state: dict) -> None:
        self.controller.set_state(state["controller"])
        self.network.set_state(state["network"])

    # -- channels to targets -----------------------------------------------------------------
    def _targets(self, values: dict[ChannelKey, object]) -> ControlTargets:
        t = _copy_targets(self.base)
        grouped: dict[tuple[str, str | None], dict] = {}
        for key, value in values.items():
            if not (math.isfinite(value) if type(value) is float else _finite(value)):
                raise ControlError(f"node {excerpt(self._source_of(key))}: channel {key} is not "
                                   f"finite, got {excerpt(value)}")
            grouped.setdefault((key.channel, key.target), {})[key.component] = value
        effectors: dict[str, dict[str, object]] = {}
        root_offset = np.zeros(3)
        for (channel, target), parts in grouped.items():
            if channel == "joint_angle":
                t.pose[target] = self._joint_value(target, parts)
            elif channel == "joint_offset":
                t.offsets[target] = self._joint_value(target, parts)
            elif channel in ("effector_position", "effector_rotation"):
                effectors.setdefault(target, {})[channel] = _vector(parts)
            elif channel == "root_position":
                root_offset = np.asarray(_vector(parts))
            elif channel == "root_rotation":
                rotation = np.asarray(_vector(parts))
                t.root_orientation = tuple(self._rotation(rotation, channel, target))
            elif channel == "desired_com_velocity":
                vector = _vector(parts)
                t.desired_com_velocity = (vector[0], vector[1])
            elif channel == "toe_heel_ratio":
                t.toe_heel_ratio = _scalar(parts)
            elif channel == "stance_swing_ratio":
                t.stance_swing_ratio = _scalar(parts)
            elif channel == "stiffness":
                if target is None:
                    t.stiffness = max(_scalar(parts), 0.0)
                else:
                    t.joint_stiffness[target] = max(_scalar(parts), 0.0)
            elif channel == "stance_state":
                t.stance = "left" if _high(parts) else "right"
            elif channel == "character_frame":
                t.frames[target] = "character" if _high(parts) else "parent"
            elif channel == "gravity_compensation":
                compensated = set(t.gravity_compensation)
                (compensated.add if _high(parts) else compensated.discard)(target)
                t.gravity_compensation = compensated
            elif channel == "balance":
                t.balance = _high(parts)
        if effectors:
            self._solve_effectors(t, effectors, root_offset)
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

    def _joint_value(self, joint: str, parts: dict):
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

    def _solve_effectors(self, t: ControlTargets, effectors: dict, root_offset) -> None:
        data = self.sim.data
        root_id = self.sim.index.root_id
        root_position = data.xpos[root_id].copy()
        heading = heading_quat(data.xquat[root_id])
        origin = np.array([root_position[0], root_position[1], 0.0])
        frame = Pose(origin + _rotate_z(heading, root_offset), heading)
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


def _finite(value) -> bool:
    """A channel value (number, step or tuple of numbers) with only finite numbers."""
    value = _numeric(value)
    if isinstance(value, tuple):
        return all(isinstance(v, (int, float)) and math.isfinite(v) for v in value)
    return isinstance(value, (int, float)) and math.isfinite(value)


def _numeric(value):
    return value.level if isinstance(value, Step) else value


def _scalar(parts: dict) -> float:
    value = _numeric(parts.get(None, next(iter(parts.values()))))
    return float(value[0] if isinstance(value, tuple) else value)


def _high(parts: dict) -> bool:
    return _scalar(parts) > 0.5


def _vector(parts: dict) -> tuple[float, float, float]:
    if None in parts:
        value = _numeric(parts[None])
        return tuple(float(v) for v in value) if isinstance(value, tuple) else (
            float(value),) * 3
    vector = [0.0, 0.0, 0.0]
    for component, value in parts.items():
        vector[_AXIS[component]] = float(_numeric(value))
    return tuple(vector)


def _rotate_z(quat: np.ndarray, vector) -> np.ndarray:
    yaw = 2.0 * math.atan2(quat[3], quat[0])
    c, s = math.cos(yaw), math.sin(yaw)
    x, y, z = (float(v) for v in vector)
    return np.array([c * x - s * y, s * x + c * y, z])
