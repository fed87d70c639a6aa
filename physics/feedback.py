"""The feedback channels of thesis 4.3.2, read by the motion network once per 60 Hz tick.

The thesis names three: the COM position relative to the stance foot and the COM velocity, both
in the character frame, and the total tracking torque of the previous frame. The rest (foot
loads, contacts, the support polygon, root height and heading) are what a network needs to
switch states or detect a failure. `read_feedback` returns plain frozen data that pickles, so it
crosses to worker processes.

Each channel is declared once, on its `Feedback` field (kind, unit, meaning); `CHANNELS` is read
from those declarations, and the network validates Feedback node channel names against it.

Frames and reference points:
- Character frame: the root's heading (frames.heading_matrix): x forward, y left, z up.
- `com_position` is measured from the stance foot's ankle (the anchor of the foot's joint, its
  first axis for a universal joint) dropped to the lowest point of the sole (the ground when the
  foot is down). That is SIMBICON's d = x_COM - x_stance-ankle, so the walking feedback gains of
  reference/walking-parameters.md apply as published, and the ankle is what the foot pivots
  about; the sole's centre would move with the foot's length instead. Standing, the COM sits
  5-7 cm ahead of the ankles of the default humanoid (its balance target is 45 % along the foot
  from the heel). "double" uses the midpoint of the two ankle points; "none", a missing foot or
  no controller uses the root's projection on the ground plane.
- `total_torque` is `Controller.last_tracking_torque`, completed at the start of each tick: read
  between ticks it describes the tick before the one just simulated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ..node_tree.text import excerpt
from .control import STANCES, Controller
from .errors import ControlError
from .frames import heading_angle, heading_matrix
from .simulation import Simulation
from .support import SupportGeometry, point_in_polygon

CHANNEL_KINDS = ("scalar", "vector", "bool", "polygon")
COMPONENTS = {"x": 0, "y": 1, "z": 2}

Vec3 = tuple[float, float, float]
Point2 = tuple[float, float]


@dataclass(frozen=True)
class Channel:
    """One feedback channel: its name, kind (one of CHANNEL_KINDS), unit and meaning."""

    name: str
    kind: str
    unit: str
    description: str


def _channel(kind: str, unit: str, description: str) -> Any:
    """The field of a Feedback channel; its metadata is the channel's one declaration."""
    if kind not in CHANNEL_KINDS:
        raise ValueError(f"channel kind must be one of {CHANNEL_KINDS}, got {excerpt(kind)}")
    return field(metadata={"kind": kind, "unit": unit, "description": description})


@dataclass(frozen=True)
class Feedback:
    """What the motion network reads at one tick; every field is a channel of CHANNELS."""

    com_position: Vec3 = _channel(
        "vector", "m", "COM relative to the stance ankle dropped to the sole, character frame")
    com_velocity: Vec3 = _channel("vector", "m/s", "COM velocity in the character frame")
    com_world_position: Vec3 = _channel("vector", "m", "COM in world coordinates")
    total_torque: float = _channel(
        "scalar", "N m", "sum of |PD tracking torque| over the joints, mean over a tick's steps")
    stance_foot_pressure: float = _channel(
        "scalar", "body weights",
        "ground normal force on the stance foot (both feet for double or none) over body weight")
    left_foot_force: float = _channel("scalar", "N", "ground normal force on the left foot")
    right_foot_force: float = _channel("scalar", "N", "ground normal force on the right foot")
    bad_contact: bool = _channel("bool", "", "a body other than a foot touches the ground")
    fallen: bool = _channel(
        "bool", "", "root below 60 % of its standing height, or a bad contact")
    support_polygon: tuple[Point2, ...] = _channel(
        "polygon", "m", "convex hull of the loaded feet on the floor, world (x, y), CCW")
    com_in_support: bool = _channel(
        "bool", "", "the COM's floor projection lies inside the support polygon")
    root_height: float = _channel("scalar", "m", "height of the root body's origin")
    heading: float = _channel("scalar", "rad", "yaw of the character frame about world z")
    time: float = _channel("scalar", "s", "simulation time")

    def as_dict(self) -> dict[str, float | bool | tuple]:
        """Channel name -> value, in the order of CHANNELS."""
        return {channel.name: getattr(self, channel.name) for channel in CHANNELS}


CHANNELS: tuple[Channel, ...] = tuple(
    Channel(f.name, f.metadata["kind"], f.metadata["unit"], f.metadata["description"])
    for f in fields(Feedback)
)
_BY_NAME = {channel.name: channel for channel in CHANNELS}


def channel(name: str) -> Channel:
    """The declaration of channel `name`; raises ControlError naming it and the known ones."""
    try:
        return _BY_NAME[name]
    except (KeyError, TypeError):
        known = ", ".join(_BY_NAME)
        raise ControlError(f"unknown feedback channel {excerpt(name)}; known channels: "
                           f"{known}") from None


def channel_value(
    feedback: Feedback, name: str, component: str | int | None = None
) -> float | bool | tuple:
    """A channel's value, or one component (x/y/z or 0/1/2) of a vector channel as a float.

    Raises ControlError naming the channel, or the component and its channel.
    """
    declared = channel(name)
    value = getattr(feedback, name)
    if component is None:
        return value
    if declared.kind != "vector":
        raise ControlError(
            f"feedback channel {excerpt(name)} is a {declared.kind} and has no component "
            f"{excerpt(component)}")
    if isinstance(component, str) and component.lower() in COMPONENTS:
        return float(value[COMPONENTS[component.lower()]])
    if isinstance(component, (int, np.integer)) and not isinstance(component, bool):
        if 0 <= component < len(value):
            return float(value[int(component)])
    raise ControlError(
        f"feedback channel {excerpt(name)} has no component {excerpt(component)}; use x, y, z or "
        "0, 1, 2")


def read_feedback(sim: Simulation, controller: Controller | None = None,
                  forward: bool = True) -> Feedback:
    """Every channel at the current state of `sim`, for the stance of `controller.targets`.

    Runs `mj_forward` first (the state is not changed; `Simulation.tick` does the same before
    its controller reads), so positions, velocities and contact forces describe one instant.
    Without a controller the stance is "none" and the total torque 0.
    """
    model, data = sim.model, sim.data
    if forward:  # Simulation.tick has just done it when a controller reads at the tick
        sim.forward()
    stance = "none" if controller is None else controller.targets.stance
    if stance not in STANCES:
        raise ControlError(f"stance must be one of {STANCES}, got {excerpt(stance)}")
    support = controller.support if controller is not None else SupportGeometry(sim)
    root_quat = data.xquat[sim.index.root_id]
    heading = heading_matrix(root_quat)

    feet = _feet_by_side(sim)
    forces = sim.foot_forces()
    left_force = forces[feet["left"]] if "left" in feet else 0.0
    right_force = forces[feet["right"]] if "right" in feet else 0.0
    if stance in ("left", "right") and stance in feet:
        stance_force = forces[feet[stance]]
    else:
        stance_force = sum(forces.values())
    weight = float(model.body_subtreemass[sim.index.root_id]) * float(
        np.linalg.norm(model.opt.gravity))

    com = sim.com_position()
    reference = _reference_point(sim, support, stance, feet)
    polygon = support.support_polygon()
    return Feedback(
        com_position=_vec(heading.T @ (com - reference)),
        com_velocity=_vec(heading.T @ sim.com_velocity()),
        com_world_position=_vec(com),
        total_torque=0.0 if controller is None else controller.tracking_torque,
        stance_foot_pressure=float(stance_force) / weight if weight > 0 else 0.0,
        left_foot_force=float(left_force),
        right_foot_force=float(right_force),
        bad_contact=bool(sim.bad_contact()),
        fallen=bool(sim.has_fallen()),
        support_polygon=tuple((float(x), float(y)) for x, y in polygon),
        com_in_support=bool(point_in_polygon(com[:2], polygon)),
        root_height=sim.root_height(),
        heading=heading_angle(root_quat),
        time=sim.time,
    )


def _vec(values: np.ndarray) -> Vec3:
    return (float(values[0]), float(values[1]), float(values[2]))


def _feet_by_side(sim: Simulation) -> dict[str, str]:
    """"left"/"right" -> foot body name, by the name's prefix (as the controller reads it)."""
    feet: dict[str, str] = {}
    for foot in sim.character.feet:
        lowered = foot.name.lower()
        if lowered.startswith(("left", "l_")):
            feet.setdefault("left", foot.name)
        elif lowered.startswith(("right", "r_")):
            feet.setdefault("right", foot.name)
    return feet


def _ankle_point(sim: Simulation, support: SupportGeometry, foot: str) -> np.ndarray:
    """The foot joint's anchor, dropped to the lowest point of the foot's sole."""
    joint_id = sim.index.joint(foot).joint_ids[0]
    point = sim.data.xanchor[joint_id].copy()
    point[2] = float(support.foot_corners(foot)[:, 2].min())
    return point


def _reference_point(sim: Simulation, support: SupportGeometry, stance: str,
                     feet: dict[str, str]) -> np.ndarray:
    """The world point com_position is measured from (see the module docstring)."""
    if stance in ("left", "right") and stance in feet:
        return _ankle_point(sim, support, feet[stance])
    if stance == "double" and len(feet) == 2:
        return 0.5 * (_ankle_point(sim, support, feet["left"])
                      + _ankle_point(sim, support, feet["right"]))
    point = sim.data.xpos[sim.index.root_id].copy()
    # the ground plane through the origin, tilted about y (uphill along +x for a positive slope)
    point[2] = point[0] * math.tan(sim.options.ground_slope) if sim.options.ground else 0.0
    return point
