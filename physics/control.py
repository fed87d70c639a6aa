"""The generic controllers of thesis section 3.4, applied at every physics step.

- Tracking (3.4.1): a PD servo per joint, kd = 2*sqrt(kp) by default, targets in the parent
  frame or the heading-based character frame, quaternion error for ball joints (MuJoCo's
  `mj_differentiatePos` gives every joint's error in its own DOF space in one call).
- Virtual force control (3.4.2): Jacobian-transpose forces on bodies along a chain up to a base
  body; COM balance, a virtual force that brings the COM's floor projection to a point of the
  support polygon, realised as stance-leg torques; the root (torso) orientation torque given to
  the stance hip(s); gravity compensation of chosen joints from the mass and COM of their
  descendants.

Everything is an internal joint torque written to `qfrc_applied` on joint DOFs: the root's six
DOFs always get zero, so nothing but the joints and the ground holds the character up.
The 60 Hz channels live in `ControlTargets`; `Controller.on_tick` turns them into flat arrays
and `Controller.before_step` does only array work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from .errors import ControlError
from .frames import quat_from_axis_angle, quat_multiply
from .support import SupportGeometry

STANCES = ("left", "right", "double", "none")
LOADED_FOOT_N = 20.0  # a foot carrying more than this shares the root torque


@dataclass
class EffectorTarget:
    """A virtual spring-damper pulling `point` (body frame) of `body` toward `target` (world).

    The force is realised as J^T torques on the joints from `body` up to (excluding) `base`.
    """

    body: str
    target: tuple[float, float, float]
    base: str
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kp: float = 400.0
    kd: float = 40.0
    max_force: float = 200.0


@dataclass
class ControlTargets:
    """The control channels of thesis section 4.3.1, as set at each 60 Hz tick.

    `pose` maps a body to its joint target: a hinge angle, two universal angles, or for a ball
    joint a rotation vector (3) or quaternion (4). `offsets` are added to those targets (a ball
    offset is a rotation vector applied after the target). `frames` marks joints tracked in the
    character frame (ball joints only: their target is the child's orientation in the heading
    frame). `root_orientation` is the root's wanted orientation in the character frame (lean).
    """

    pose: dict[str, object] = field(default_factory=dict)
    offsets: dict[str, object] = field(default_factory=dict)
    frames: dict[str, str] = field(default_factory=dict)
    stiffness: float = 1.0
    joint_stiffness: dict[str, float] = field(default_factory=dict)
    stance: str = "double"
    balance: bool = True
    root_control: bool = True
    root_orientation: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    toe_heel_ratio: float = 0.45
    stance_swing_ratio: float = 0.0
    desired_com_velocity: tuple[float, float] = (0.0, 0.0)
    gravity_compensation: frozenset[str] | set[str] = field(default_factory=frozenset)
    effectors: dict[str, EffectorTarget] = field(default_factory=dict)
    stance_ankle_stiffness: float = 1.0
    feet_in_character_frame: bool = True


@dataclass
class BalanceGains:
    """Gains of the COM balance force (per kg, so they carry across morphologies)."""

    kp: float = 30.0  # 1/s^2
    kd: float = 20.0  # 1/s
    ki: float = 3.0  # 1/s^3, removes the steady COM offset the joint servos leave
    max_integral: float = 0.05  # m s, anti-windup bound of the integral term
    integral_zone: float = 0.05  # m, the integral only accumulates errors smaller than this
    max_accel: float = 3.0  # m/s^2, caps the virtual force at total_mass * max_accel
    root_kp: float = 1500.0  # N m / rad, virtual root orientation servo
    root_kd: float | None = None  # default 2*sqrt(root_kp)


class Controller:
    """PD tracking + VMC + gravity compensation + balance for one Simulation."""

    def __init__(self, sim, targets: ControlTargets | None = None,
                 gains: BalanceGains | None = None) -> None:
        self.sim = sim
        self.index = index = sim.index
        self.model = model = sim.model
        self.character = character = sim.character
        self.targets = targets if targets is not None else ControlTargets()
        self.gains = gains if gains is not None else BalanceGains()
        self.support = SupportGeometry(sim)
        nv = model.nv
        self._qtarget = model.qpos0.copy()
        self._qtarget_root = self._qtarget[3:7]
        self._err = np.zeros(nv)
        self._tau = np.zeros(nv)
        self._kp = index.dof_kp.copy()
        self._kd = index.dof_kd.copy()
        self._limit = index.dof_torque_limit.copy()
        self._limit[~index.actuated] = 0.0
        self._jacp = np.zeros((3, nv))
        self._gravity = abs(float(model.opt.gravity[2]))
        self.total_mass = float(model.body_subtreemass[index.root_id])
        self._abs_tau = np.zeros(nv)
        self._abs_tau_sum = np.zeros(nv)
        self._steps_this_tick = 0
        self.last_tracking_torque = 0.0

        pelvis = character.root.name
        self._pelvis_children = [b.name for b in character.children(pelvis)]
        self._legs = {}
        for foot in character.feet:
            chain = character.chain(foot.name, pelvis)
            self._legs[_side_of(foot.name)] = {
                "foot": foot.name,
                "hip": chain[-1].name,
                # the COM force acts through ankle and knee: the hip's share is what the
                # root rule sets, and with both feet down a hip-roll term would splay the legs
                "dofs": index.chain_dofs(foot.name, chain[-1].name),
            }
        if set(self._legs) != {"left", "right"}:
            self._legs = {}
        self._dof_jnt = np.array([model.dof_jntid[d] for d in range(nv)])
        self._dof_body_id = np.array([model.dof_bodyid[d] for d in range(nv)])
        self._force_share = {"left": 0.5, "right": 0.5}
        self._free_root = index.free_root
        self._root_id = index.root_id
        self._heading = np.array([1.0, 0.0, 0.0, 0.0])
        self._heading_forward = np.zeros(3)
        self._quat_out = np.zeros(4)
        self._quat_world = np.zeros(4)
        self._quat_parent = np.zeros(4)
        self._rotation = np.zeros(3)
        self.balance_force = np.zeros(3)
        self._com_error_integral = np.zeros(2)
        data = sim.data
        self._data = data
        self._qpos, self._qvel = data.qpos, data.qvel
        self._xquat, self._xmat = data.xquat, data.xmat
        self._subtree_com, self._subtree_linvel = data.subtree_com, data.subtree_linvel
        self._qfrc_applied = data.qfrc_applied
        self._cdof_flat = data.cdof.reshape(-1)
        self._subtree_com_flat = data.subtree_com.reshape(-1)
        self._xanchor_flat = data.xanchor.reshape(-1)
        self._neg_limit = -self._limit
        self._structure_key = None
        self._parent_id = {b.name: index.body_id(b.parent) for b in character.bodies[1:]}
        self._com_target = np.zeros(3)
        self._desired_velocity = np.zeros(3)
        self._double_contact = False
        self._roll_transfer = []
        self._ankle_slots = None
        self._foot_extent = {
            leg: self.support.foot_extent(info["foot"], index.joint(info["foot"]).body_id)
            for leg, info in self._legs.items()
        }
        self._integral_accel = np.zeros(2)
        self.on_tick(sim)

    # -- 60 Hz: channels to arrays ----------------------------------------------------------
    def on_tick(self, sim) -> None:
        """Turn the channels into the flat arrays `before_step` uses."""
        t = self.targets
        if t.stance not in STANCES:
            raise ControlError(f"stance must be one of {STANCES}, got '{t.stance}'")
        if self._steps_this_tick:
            self.last_tracking_torque = float(self._abs_tau_sum.sum()) / self._steps_this_tick
        self._abs_tau_sum[:] = 0.0
        self._steps_this_tick = 0
        key = (
            t.stance, t.balance, t.root_control, t.stiffness, t.stance_ankle_stiffness,
            tuple(sorted(t.joint_stiffness.items())), tuple(sorted(t.gravity_compensation)),
            tuple((e.body, e.base) for e in t.effectors.values()),
        )
        if key != self._structure_key:
            self._update_structure(t)
            self._structure_key = key
        self._update_pose(t)
        self._update_support(sim, t)
        self._effectors = [(effector, body_id, dofs) for effector, (body_id, dofs)
                           in zip(t.effectors.values(), self._effector_slots, strict=True)]

    def _update_pose(self, t: ControlTargets) -> None:
        qtarget = self._qtarget
        qtarget[:] = self.model.qpos0
        offsets = t.offsets
        wanted: dict[str, np.ndarray] = {}
        for body, value in t.pose.items():
            slots = self.index.joint(body)
            offset = offsets.get(body)
            if slots.type == "ball":
                wanted[body] = _ball_target(body, value, offset)
            else:
                wanted[body] = _angles(body, slots, value, offset)
        for body, value in offsets.items():
            if body not in t.pose:
                slots = self.index.joint(body)
                if slots.type == "ball":
                    wanted[body] = _ball_target(body, (1.0, 0.0, 0.0, 0.0), value)
                else:
                    wanted[body] = _angles(body, slots, value, None)
        frames = dict(t.frames)
        if t.feet_in_character_frame:
            for leg in self._legs.values():
                frames.setdefault(leg["foot"], "character")
        char_frame = []
        for body, frame in frames.items():
            if frame not in ("parent", "character"):
                raise ControlError(f"joint '{body}': frame must be 'parent' or 'character', "
                                   f"got '{frame}'")
            if frame == "character":
                slots = self.index.joint(body)
                value = wanted.get(body)
                if value is None:
                    value = (np.array([1.0, 0.0, 0.0, 0.0]) if slots.type == "ball"
                             else np.zeros(len(slots.dofs)))
                quat = self._child_in_heading(body, slots, value)
                char_frame.append((slots.dofs, _flat(slots.dofs, 6, 3), slots.body_id, quat))
        for body, value in wanted.items():
            qtarget[self.index.joint(body).qpos] = value
        self._char_frame = char_frame
        root = np.asarray(t.root_orientation, dtype=float)
        norm = float(np.sqrt(root @ root))
        if not norm > 1e-9 or root.shape != (4,):
            raise ControlError(f"root orientation must be a non-zero quaternion, got {root}")
        self._root_orientation = root / norm

    def _child_in_heading(self, body: str, slots, value) -> np.ndarray:
        """The child's wanted orientation in the heading frame, from its joint target."""
        rest = np.asarray(self.character.body(body).quat, dtype=float)
        if slots.type == "ball":
            return quat_multiply(rest, value)
        quat = rest
        for axis, angle in zip(self.character.body(body).joint.axes, value, strict=True):
            quat = quat_multiply(quat, quat_from_axis_angle(axis, float(angle)))
        return quat

    def _update_structure(self, t: ControlTargets) -> None:
        """Index arrays that change only when the stance or the set of controllers changes."""
        index = self.index
        stance_legs = []
        if self._legs and t.stance in ("left", "right"):
            stance_legs = [t.stance]
        elif self._legs and t.stance == "double":
            stance_legs = ["left", "right"]
        self._stance_legs = stance_legs

        stiffness = np.full(self.model.nv, float(t.stiffness))
        for body, multiplier in t.joint_stiffness.items():
            stiffness[index.joint(body).dofs] *= float(multiplier)
        for leg in stance_legs:
            stiffness[index.joint(self._legs[leg]["foot"]).dofs] *= t.stance_ankle_stiffness
        if (stiffness < 0).any():
            raise ControlError("stiffness multipliers must not be negative")
        self._kp = index.dof_kp * stiffness
        self._kd = index.dof_kd * np.sqrt(stiffness)
        if index.free_root:
            self._kp[0:6] = 0.0
            self._kd[0:6] = 0.0
            self._kp[3:6] = self.gains.root_kp
            self._kd[3:6] = (2.0 * math.sqrt(self.gains.root_kp) if self.gains.root_kd is None
                             else self.gains.root_kd)

        gc_dofs = _cat([index.joint(b).dofs for b in sorted(t.gravity_compensation)])
        self._gc_count = len(gc_dofs)
        self._gc_dofs = gc_dofs
        self._gc_weight = self.model.body_subtreemass[self._dof_body_id[gc_dofs]] * self._gravity
        self._gc_axes = _flat_by_column(gc_dofs, 6, 2)
        self._gc_com = _flat_by_column(self._dof_body_id[gc_dofs], 3, 2)
        self._gc_anchor = _flat_by_column(self._dof_jnt[gc_dofs], 3, 2)

        bal = _cat([self._legs[leg]["dofs"] for leg in stance_legs]) if t.balance else _cat([])
        self._bal_count = len(bal)
        self._bal_dofs = bal
        self._bal_share = np.full(len(bal), 1.0 / max(len(stance_legs), 1))
        self._bal_lin = _flat(bal, 6, 3) + 3
        # both hips take part in the root rule whenever a stance is set: the swing hip's share
        # is its foot's share of the ground load, zero once the foot is off the ground
        self._hip_legs = ["left", "right"] if (stance_legs and t.root_control) else []
        stance_hips = [self._legs[leg]["hip"] for leg in self._hip_legs]
        other_dofs = _cat([index.joints[c].dofs for c in self._pelvis_children
                           if c not in stance_hips])
        self._other_dofs = other_dofs
        self._other_axes = _flat(other_dofs, 6, 3)
        self._hip_dofs = _cat([index.joints[self._legs[leg]["hip"]].dofs for leg in self._hip_legs])
        self._hip_count = len(self._hip_dofs)
        self._hip_axes = _flat(self._hip_dofs, 6, 3)
        self._hip_share = np.zeros(self._hip_count)
        self._effector_slots = [
            (index.body_id(e.body), index.chain_dofs(e.body, e.base)) for e in t.effectors.values()
        ]

    def _update_ankle_limits(self, sim) -> None:
        """Per stance ankle: the pitch and roll torque its foot's contact can bear."""
        self._ankle_slots = None
        if not self._bal_count:
            return
        forces = sim.foot_forces()
        slots, low, high, transfer = [], [], [], []
        for leg in self._stance_legs:
            foot = self._legs[leg]["foot"]
            joint = self.index.joint(foot)
            if len(joint.dofs) != 2:
                return
            load = max(forces[foot], 0.0)
            heel, toe, half_width = self._foot_extent[leg]
            for dof in joint.dofs:
                slots.append(int(np.flatnonzero(self._bal_dofs == dof)[0]))
            low += [-load * heel, -load * half_width]
            high += [load * toe, load * half_width]
            hip = self.index.joint(self._legs[leg]["hip"])
            transfer.append((int(joint.dofs[1]), hip.dofs, _flat(hip.dofs, 6, 3)))
        self._ankle_slots = np.array(slots)
        # feed-forward: each stance ankle's pitch axis carries its share of the weight's moment
        # (the vertical part of the virtual COM force), so the COM needs no offset to hold it
        pitch = np.array([self.index.joint(self._legs[leg]["foot"]).dofs[0]
                          for leg in self._stance_legs])
        share = np.array([1.0 if len(self._stance_legs) == 1 else
                          self._hip_share[0] if leg == "left" else self._hip_share[3]
                          for leg in self._stance_legs])
        weight = self.total_mass * self._gravity
        self._ankle_weight = -share * weight * sim.data.cdof[pitch, 5]
        self._ankle_weight_slots = np.array(slots[0::2])
        self._ankle_low = np.array(low)
        self._ankle_high = np.array(high)
        self._roll_transfer = transfer

    def _update_support(self, sim, t: ControlTargets) -> None:
        """Stance-hip shares from the foot forces, COM target and desired velocity."""
        self._double_contact = False
        if self._hip_legs:
            forces = sim.foot_forces()
            left = forces[self._legs["left"]["foot"]]
            right = forces[self._legs["right"]["foot"]]
            loaded_left, loaded_right = left > LOADED_FOOT_N, right > LOADED_FOOT_N
            self._double_contact = loaded_left and loaded_right
            stance = t.stance
            if stance == "double" or self._double_contact:
                total = left + right
                share = 0.5 if total < 1e-6 else left / total
            else:
                share = 1.0 if stance == "left" else 0.0
            self._hip_share[:3] = share
            self._hip_share[3:] = 1.0 - share
        self._update_ankle_limits(sim)

        if self._bal_count:
            self._com_target = self.support.com_target(t.stance, t.toe_heel_ratio,
                                                       t.stance_swing_ratio)
            heading = self.support.heading_matrix()
            vx, vy = t.desired_com_velocity
            self._desired_velocity = heading @ np.array([vx, vy, 0.0])
            com = sim.data.subtree_com[self._root_id]
            dt = 1.0 / sim.animation_hz
            error = self._com_target[:2] - com[:2]
            # integrate only near the target, so a large shift does not wind it up
            error = np.where(np.abs(error) < self.gains.integral_zone, error, 0.0)
            integral = self._com_error_integral + dt * error
            limit = self.gains.max_integral
            self._com_error_integral = np.clip(integral, -limit, limit)
            self._integral_accel = self.gains.ki * self._com_error_integral
        else:
            self._com_error_integral[:] = 0.0

    # -- 1200 Hz: arrays to torques ---------------------------------------------------------
    def before_step(self, sim) -> None:
        """PD + gravity compensation + balance + effectors + root torque; array work only."""
        model, data = self.model, self._data
        qpos, qvel = self._qpos, self._qvel
        qtarget = self._qtarget
        free_root = self._free_root
        if free_root:
            w, x, y, z = qpos[3:7].tolist()
            yaw = math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))
            heading = self._heading
            heading[0] = math.cos(0.5 * yaw)
            heading[3] = math.sin(0.5 * yaw)
            mujoco.mju_mulQuat(self._qtarget_root, heading, self._root_orientation)
        err = self._err
        mujoco.mj_differentiatePos(model, err, 1.0, qpos, qtarget)
        if free_root:
            cdof = self._cdof_flat
            for dofs, axes_index, child_id, quat in self._char_frame:
                # character-frame joints: the child's world orientation error, on its DOF axes
                mujoco.mju_mulQuat(self._quat_world, heading, quat)
                mujoco.mju_negQuat(self._quat_parent, self._xquat[child_id])
                mujoco.mju_mulQuat(self._quat_out, self._quat_world, self._quat_parent)
                mujoco.mju_quat2Vel(self._rotation, self._quat_out, 1.0)
                err[dofs] = cdof[axes_index].reshape(-1, 3) @ self._rotation
        tau = self._tau
        np.multiply(self._kp, err, out=tau)
        tau -= self._kd * qvel
        if free_root:
            # the root's "PD" is the virtual torso servo of 3.4.2, never applied as a force
            root_torque = self._xmat[self._root_id].reshape(3, 3) @ tau[3:6]
            tau[0:6] = 0.0
        np.add(self._abs_tau_sum, np.abs(tau, out=self._abs_tau), out=self._abs_tau_sum)
        self._steps_this_tick += 1

        cdof = self._cdof_flat
        if self._gc_count:
            ax, ay = cdof[self._gc_axes].reshape(2, -1)
            rx, ry = (self._subtree_com_flat[self._gc_com]
                      - self._xanchor_flat[self._gc_anchor]).reshape(2, -1)
            tau[self._gc_dofs] += self._gc_weight * (ax * ry - ay * rx)
        if self._bal_count:
            gains = self.gains
            com = self._subtree_com[self._root_id]
            mujoco.mj_subtreeVel(model, data)
            velocity = self._subtree_linvel[self._root_id]
            target, desired = self._com_target, self._desired_velocity
            integral = self._integral_accel
            ax = (gains.kp * (target[0] - com[0]) + gains.kd * (desired[0] - velocity[0])
                  + integral[0])
            ay = (gains.kp * (target[1] - com[1]) + gains.kd * (desired[1] - velocity[1])
                  + integral[1])
            norm = math.hypot(ax, ay)
            scale = self.total_mass * (1.0 if norm <= gains.max_accel else gains.max_accel / norm)
            force = self.balance_force
            force[0], force[1] = scale * ax, scale * ay
            # cdof's linear part is axis x (COM - anchor): the foot-based COM Jacobian's column
            push = -self._bal_share * (cdof[self._bal_lin].reshape(-1, 3) @ force)
            if self._ankle_slots is not None:
                push[self._ankle_weight_slots] += self._ankle_weight
                # a foot can only bear the ankle torque that keeps its centre of pressure
                # inside it; with both feet down the roll excess goes to the hip instead
                ankle = push[self._ankle_slots]
                kept = np.minimum(np.maximum(ankle, self._ankle_low), self._ankle_high)
                push[self._ankle_slots] = kept
                if self._double_contact:
                    excess = ankle[1::2] - kept[1::2]
                    for leg, roll_excess in enumerate(excess.tolist()):
                        if roll_excess != 0.0:
                            roll_dof, hip_dofs, hip_axes = self._roll_transfer[leg]
                            axis = cdof[6 * roll_dof:6 * roll_dof + 3]
                            tau[hip_dofs] -= roll_excess * (
                                cdof[hip_axes].reshape(-1, 3) @ axis)
            tau[self._bal_dofs] += push
        for effector, body_id, dofs in self._effectors:
            self._add_effector(model, data, tau, effector, body_id, dofs)
        if free_root and self._hip_count:
            # pelvis torque = -(sum of its children's joint torques): the stance hips supply
            # what the root servo wants beyond the other children, split by foot load; each
            # hip keeps its own PD torque, so the legs' relative posture stays controlled
            others = cdof[self._other_axes].reshape(-1, 3).T @ tau[self._other_dofs]
            hip_axes = cdof[self._hip_axes].reshape(-1, 3)
            hip_tau = tau[self._hip_dofs]
            missing = -root_torque - others - hip_axes.T @ hip_tau
            if self._double_contact:
                # double support: the legs and pelvis form a closed parallelogram sideways;
                # its sway is resisted by the hips' own roll servos, so the root rule keeps
                # only pitch and yaw (about the heading frame's left and up axes)
                forward = self._heading_forward
                forward[0], forward[1] = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z)
                forward /= math.hypot(forward[0], forward[1])
                missing -= (missing @ forward) * forward
            tau[self._hip_dofs] = hip_tau + self._hip_share * (hip_axes @ missing)
        np.minimum(tau, self._limit, out=tau)
        np.maximum(tau, self._neg_limit, out=tau)
        self._qfrc_applied[:] = tau

    def _add_effector(self, model, data, tau, effector, body_id, dofs) -> None:
        point = data.xpos[body_id] + data.xmat[body_id].reshape(3, 3) @ effector.point
        mujoco.mj_jac(model, data, self._jacp, None, point, body_id)
        jac = self._jacp[:, dofs]
        velocity = jac @ data.qvel[dofs]
        force = effector.kp * (np.asarray(effector.target) - point) - effector.kd * velocity
        norm = np.linalg.norm(force)
        if norm > effector.max_force:
            force *= effector.max_force / norm
        tau[dofs] += jac.T @ force

    def get_state(self) -> dict:
        """What the controller carries from tick to tick, for Simulation.snapshot()."""
        return {
            "integral": self._com_error_integral.copy(),
            "integral_accel": self._integral_accel.copy(),
            "abs_tau_sum": self._abs_tau_sum.copy(),
            "steps": self._steps_this_tick,
            "last_tracking_torque": self.last_tracking_torque,
        }

    def set_state(self, state: dict) -> None:
        self._com_error_integral = state["integral"].copy()
        self._integral_accel = state["integral_accel"].copy()
        self._abs_tau_sum[:] = state["abs_tau_sum"]
        self._steps_this_tick = state["steps"]
        self.last_tracking_torque = state["last_tracking_torque"]

    def com_target(self) -> np.ndarray:
        return self._com_target.copy()


_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


def _flat_by_column(rows: np.ndarray, width: int, take: int) -> np.ndarray:
    """Like `_flat`, ordered column-major, so the gather reshapes to (take, n) rows."""
    rows = np.asarray(rows, dtype=int)
    return (np.arange(take)[:, None] + rows[None, :] * width).reshape(-1)


def _flat(rows: np.ndarray, width: int, take: int) -> np.ndarray:
    """Flat indices of the first `take` columns of `rows` in a (n, width) array."""
    rows = np.asarray(rows, dtype=int)
    return (rows[:, None] * width + np.arange(take)[None, :]).reshape(-1)


def _cat(arrays: list) -> np.ndarray:
    return np.concatenate(arrays).astype(int) if arrays else np.zeros(0, dtype=int)


def _angles(body: str, slots, value, offset) -> np.ndarray:
    angles = np.atleast_1d(np.asarray(value, dtype=float))
    if offset is not None:
        angles = angles + np.atleast_1d(np.asarray(offset, dtype=float))
    if angles.shape != (len(slots.qpos),):
        raise ControlError(
            f"joint '{body}' ({slots.type}) takes {len(slots.qpos)} angle(s), "
            f"got {angles.tolist()}"
        )
    return angles


def _ball_target(body: str, value, offset) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    if value.shape == (4,):
        norm = np.linalg.norm(value)
        if not norm > 1e-9:
            raise ControlError(f"joint '{body}': zero quaternion target")
        quat = value / norm
    elif value.shape == (3,):
        quat = quat_from_axis_angle(value, float(np.linalg.norm(value)))
    else:
        raise ControlError(
            f"ball joint '{body}' takes a rotation vector (3) or quaternion (4), got {value}"
        )
    if offset is not None:
        offset = np.asarray(offset, dtype=float)
        if offset.shape != (3,):
            raise ControlError(f"ball joint '{body}' offset must be a rotation vector (3)")
        quat = quat_multiply(quat, quat_from_axis_angle(offset, float(np.linalg.norm(offset))))
    return quat


def _side_of(name: str) -> str:
    lowered = name.lower()
    if lowered.startswith("left") or lowered.startswith("l_"):
        return "left"
    if lowered.startswith("right") or lowered.startswith("r_"):
        return "right"
    return name
