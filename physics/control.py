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
(and the character frame of that tick), and `Controller.before_step` does only array work:
it is the 1200 Hz hot path.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from .errors import ControlError
from .frames import heading_yaw, quat_from_axis_angle, quat_multiply, quat_product
from .support import SupportGeometry

STANCES = ("left", "right", "double", "none")
FRAMES = ("parent", "character")
LOADED_FOOT_N = 20.0  # a foot carrying more than this shares the root torque
ROOT_HIP_RATIO = 2.5  # default root servo gain over the hip gain (SIMBICON: 3.3-10)
DEFAULT_ROOT_KP = 1500.0  # N m / rad, when the character has no two legs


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
    character frame: their target is then the child's orientation relative to the heading
    frame instead of its parent. Feet are tracked flat in the character frame by default
    (`feet_in_character_frame`), so a stance ankle does not fight the leg's lean.
    `root_orientation` is the root's wanted orientation in the character frame (torso lean).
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
    # N m / rad, the virtual root orientation servo; None: ROOT_HIP_RATIO times the mean hip
    # gain of the legs (1500 on the default humanoid), so it scales with the character as its
    # joints do; 1500 for a character without two legs
    root_kp: float | None = None
    root_kd: float | None = None  # default 2*sqrt(root_kp)


@dataclass
class _Leg:
    foot: str
    hip: str
    ankle_dofs: np.ndarray
    knee_dofs: np.ndarray
    hip_dofs: np.ndarray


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
        data = sim.data
        nv = model.nv
        self.total_mass = float(model.body_subtreemass[index.root_id])
        self._gravity = abs(float(model.opt.gravity[2]))
        self._free_root = index.free_root
        self._root_id = index.root_id
        self._dof_jnt = np.array([model.dof_jntid[d] for d in range(nv)], dtype=int)
        self._dof_body_id = np.array([model.dof_bodyid[d] for d in range(nv)], dtype=int)
        self._parent_id = {b.name: index.body_id(b.parent) for b in character.bodies[1:]}
        self._bodies = {b.name: b for b in character.bodies}
        self._rest_in_heading: dict[str, list] = {}  # child_in_heading of no target, floats
        self._child_constants: dict[str, tuple] = {}  # body: rest quat, axes (floats)
        self._limit = np.where(index.actuated, index.dof_torque_limit, 0.0)
        self._neg_limit = -self._limit

        # views into MjData: they stay valid for the data's life, and skip pybind lookups
        self._data = data
        self._qpos, self._qvel = data.qpos, data.qvel
        self._xquat, self._xpos = data.xquat, data.xpos
        self._root_quat = data.xquat[index.root_id]
        self._root_rot = data.xmat[index.root_id].reshape(3, 3)
        self._com = data.subtree_com[index.root_id]
        self._qfrc_applied = data.qfrc_applied
        self._cdof_flat = data.cdof.reshape(-1)
        # the MjData arrays a step reads, as one flat array (see _data_floats)
        self._data_floats, (self._cdof_at, self._com_at, self._anchor_at, self._linvel_at,
                            self._xpos_at, self._qvel_at, self._qpos_at,
                            self._xquat_at) = _data_floats(
            data.cdof, data.subtree_com, data.xanchor, data.subtree_linvel, data.xpos, data.qvel,
            data.qpos, data.xquat)
        self._xquat_flat = data.xquat.reshape(-1)
        self._xmat = data.xmat.reshape(-1, 3, 3)
        self._qpos0 = model.qpos0

        # buffers; the joint targets, then room for the character-frame children's world
        # targets (see _char_layout): the second input of the step's mj_differentiatePos
        nq, self._body_count = model.nq, model.nbody
        self._targets = np.zeros(nq + 4 * model.nbody)
        self._qtarget, self._char_target_area = self._targets[:nq], self._targets[nq:]
        self._qtarget[:] = model.qpos0
        self._qtarget_root = self._qtarget[3:7]
        self._layout = None  # the character-frame layout the take's index is set for
        self._difference_models: dict[int, mujoco.MjModel] = {}
        # (err, tau and their neighbours live in buffers _update_structure lays out)
        self._missing = np.zeros(3)  # the root torque the stance hips supply
        self._scratch = np.zeros(nv)
        self._abs_tau_sum = np.zeros(nv)
        self._steps_this_tick = 0
        self.last_tracking_torque = 0.0
        self.balance_force = np.zeros(3)
        self._heading_forward_floats = (1.0, 0.0, 0.0)
        self._heading_rotation = np.eye(3)  # the character frame's axes, set at each tick
        self._heading_flat = self._heading_rotation.reshape(-1)
        self._com_target = np.zeros(3)
        self._desired_velocity = np.zeros(3)
        self._com_error_integral = np.zeros(2)
        self._integral_accel = np.zeros(2)
        self._refresh_balance_constants()
        self._root_orientation = np.array([1.0, 0.0, 0.0, 0.0])
        self._root_source = None  # the root_orientation tuple _root_orientation comes from
        self._joint_targets: dict[str, _JointTarget] = {}  # body: its last target, if frozen
        self._written: dict[str, _JointTarget] = {}  # the targets qtarget holds
        self._frames_key = None  # the frames the character-frame joints come from
        self._char_bodies: tuple[str, ...] = ()
        self._char_frame: list = []
        self._char_layouts: dict[tuple[str, ...], tuple] = {}
        self._effectors: list = []
        self._double_contact = False
        self._structure_key = None

        pelvis = character.root.name
        self._pelvis_children = [b.name for b in character.children(pelvis)]
        self._legs: dict[str, _Leg] = {}
        for foot in character.feet:
            chain = character.chain(foot.name, pelvis)
            if len(chain) != 3:
                continue
            foot_body, knee_body, hip_body = chain
            self._legs[_side_of(foot.name)] = _Leg(
                foot.name, hip_body.name, index.joint(foot_body.name).dofs,
                index.joint(knee_body.name).dofs, index.joint(hip_body.name).dofs)
        if set(self._legs) != {"left", "right"}:
            self._legs = {}
        if self.gains.root_kp is not None:
            self.root_kp = float(self.gains.root_kp)
        elif self._legs:
            hips = np.concatenate([leg.hip_dofs for leg in self._legs.values()])
            self.root_kp = ROOT_HIP_RATIO * float(index.dof_kp[hips].mean())
        else:
            self.root_kp = DEFAULT_ROOT_KP
        self.root_kd = (2.0 * math.sqrt(self.root_kp) if self.gains.root_kd is None
                        else float(self.gains.root_kd))
        self.on_tick(sim)

    # -- 60 Hz: channels to arrays ----------------------------------------------------------
    def on_tick(self, sim) -> None:
        """Turn the channels into the flat arrays `before_step` uses."""
        t = self.targets
        if t.stance not in STANCES:
            raise ControlError(f"stance must be one of {STANCES}, got '{t.stance}'")
        if self._steps_this_tick:
            self.last_tracking_torque = float(self._abs_tau_sum.sum()) / self._steps_this_tick
        self._abs_tau_sum.fill(0.0)
        self._steps_this_tick = 0
        key = (  # compared without sorting with the copies kept (set == frozenset)
            t.stance, t.balance, t.root_control, t.stiffness, t.stance_ankle_stiffness,
            t.joint_stiffness, t.gravity_compensation,
            [(e.body, e.base) for e in t.effectors.values()],
        )
        if key != self._structure_key:
            self._update_structure(t)
            # copies: the channels may be changed in place
            self._structure_key = (*key[:5], dict(t.joint_stiffness),
                                   frozenset(t.gravity_compensation), key[7])
        self._update_pose(t)
        self._update_support(sim, t)
        # each effector's step constants: the point's offset from the body origin (None at
        # the origin), its gains and target as Python floats
        self._effectors = [
            (at, None if effector.point == (0.0, 0.0, 0.0) else
             (self._xpos[body_id], self._xmat[body_id],
              np.asarray(effector.point, dtype=float)), dofs, motion, velocity, torque,
             tuple(map(float, effector.target)), effector.kp, effector.kd,
             effector.max_force)
            for effector, (body_id, at, dofs, motion, velocity, torque)
            in zip(t.effectors.values(), self._effector_slots, strict=True)
        ]

    def _update_structure(self, t: ControlTargets) -> None:
        """Index arrays that change only when the stance or the set of controllers changes."""
        index = self.index
        legs = self._legs
        stance_legs = []
        if legs and t.stance in ("left", "right"):
            stance_legs = [t.stance]
        elif legs and t.stance == "double":
            stance_legs = ["left", "right"]
        self._stance_legs = stance_legs
        self._stance_soles = [(legs[leg].foot, self.support.soles[legs[leg].foot])
                              for leg in stance_legs]
        self._ankle_axes_z = np.array([6 * int(legs[leg].ankle_dofs[0]) + 5
                                       for leg in stance_legs], dtype=int)

        stiffness = np.full(self.model.nv, float(t.stiffness))
        for body, multiplier in t.joint_stiffness.items():
            stiffness[index.joint(body).dofs] *= float(multiplier)
        for leg in stance_legs:
            stiffness[legs[leg].ankle_dofs] *= t.stance_ankle_stiffness
        if (stiffness < 0).any():
            raise ControlError("stiffness multipliers must not be negative")
        self._kp = index.dof_kp * stiffness
        self._kd = index.dof_kd * np.sqrt(stiffness)
        if index.free_root:
            self._kp[0:6] = 0.0
            self._kd[0:6] = 0.0
            self._kp[3:6] = self.root_kp
            self._kd[3:6] = self.root_kd

        gc_dofs = _cat([index.joint(b).dofs for b in sorted(t.gravity_compensation)])
        self._gc_count = len(gc_dofs)
        self._gc_dofs = gc_dofs
        self._gc_weight = self.model.body_subtreemass[self._dof_body_id[gc_dofs]] * self._gravity
        # gathers shaped (2, n): the x and y of each DOF's rotation axis, and the y and x (in
        # that order) of its lever, the descendants' COM minus the joint anchor, so that one
        # product gives both terms of the moment's z component: ax * ry and ay * rx
        self._gc_axes = _flat_by_column(gc_dofs, 6, 2).reshape(2, -1)
        self._gc_com = _swap_rows(_flat_by_column(self._dof_body_id[gc_dofs], 3, 2))
        self._gc_anchor = _swap_rows(_flat_by_column(self._dof_jnt[gc_dofs], 3, 2))

        # the COM force acts through the stance ankles (first, two DOFs each) and knees: the
        # hips' share is what the root rule sets, and with both feet down a hip-roll term
        # would splay the legs
        balanced = stance_legs if t.balance else []
        ankles = [legs[leg].ankle_dofs for leg in balanced]
        self._ankle_count = 2 * len(ankles) if all(len(a) == 2 for a in ankles) else 0
        bal = _cat(ankles + [legs[leg].knee_dofs for leg in balanced])
        self._bal_count = len(bal)
        self._bal_dofs = bal
        # the negated share: -(share * x) and (-share) * x are the same double
        self._bal_neg_shares = np.full(len(bal), -1.0 / max(len(balanced), 1))
        self._bal_lin = _flat(bal, 6, 3).reshape(-1, 3) + 3
        self._roll_transfer = [
            (int(legs[leg].ankle_dofs[1]), legs[leg].hip_dofs,
             _flat(legs[leg].hip_dofs, 6, 3).reshape(-1, 3))
            for leg in balanced
        ] if self._ankle_count else []
        # per stance leg: the weight's moment about the ankle's pitch axis, and the lowest and
        # highest pitch and roll torques the foot bears; set each tick by _update_ankle_limits
        self._ankle_bounds = [(0.0, 0.0, 0.0, 0.0, 0.0)] * (self._ankle_count // 2)

        # both hips take part in the root rule whenever a stance is set: the swing hip's share
        # is its foot's share of the ground load, zero once the foot is off the ground
        self._hip_legs = ["left", "right"] if (stance_legs and t.root_control) else []
        hips = [legs[leg].hip for leg in self._hip_legs]
        children = [c for c in self._pelvis_children if c not in hips] + hips
        self._pelvis_dofs = _cat([index.joints[c].dofs for c in children])
        self._pelvis_axes = _flat(self._pelvis_dofs, 6, 3).reshape(-1, 3)
        self._hip_dofs = _cat([legs[leg].hip_dofs for leg in self._hip_legs])
        self._hip_count = len(self._hip_dofs)
        self._hip_rows = slice(-self._hip_count, None)  # the hips are the pelvis's last children
        self._hip_share = np.zeros(self._hip_count)

        effector_dofs = [index.chain_dofs(e.body, e.base) for e in t.effectors.values()]

        # the torques of gravity compensation, balance, the effectors and the root rule land
        # in one buffer, a slice each. When none of the first three touches a pelvis child
        # (whose torques the root rule reads, and the roll transfer writes), one `np.add.at`
        # adds the whole buffer: it adds in index order, repeated DOFs included, so each DOF
        # sums its terms in the original order (gravity, roll transfer, balance, effectors,
        # root rule) at a third of the cost of one `tau[dofs] += part` per part
        hip_dofs = self._hip_dofs if self._free_root else self._hip_dofs[:0]
        parts = [gc_dofs, bal, *effector_dofs, hip_dofs]
        self._added = np.zeros(sum(len(dofs) for dofs in parts))
        self._added_dofs = _cat(parts)
        slices, start = [], 0
        for dofs in parts:
            slices.append(self._added[start:start + len(dofs)])
            start += len(dofs)
        self._gc_torque, self._bal_torque = slices[0], slices[1]
        self._hip_torque = slices[-1]
        self._added_at_once = bool(len(self._added_dofs)) and not np.intersect1d(
            _cat(parts[:-1]), self._pelvis_dofs).size

        # every MjData entry a step reads is copied by one `take` into one buffer, whose
        # views, shaped for their products, are made here once: gravity compensation's axes,
        # COMs and anchors, the balance's linear parts, each effector's motion axes and
        # velocities, the pelvis children's axes, and the step's Python floats (the COM, its
        # velocity when balancing, each effector body's origin). Each view starts 16-byte
        # aligned, as a new array does: BLAS's a.dot(x) gives other bits for a matrix 8 bytes
        # off (tests/test_control_hot_path.py)
        count = len(effector_dofs)
        body_ids = [index.body_id(effector.body) for effector in t.effectors.values()]
        xyz = np.arange(3)
        floats = [self._com_at + 3 * self._root_id + xyz]
        if len(bal):
            floats.append(self._linvel_at + 3 * self._root_id + xyz)
        floats += [self._xpos_at + 3 * body_id + xyz for body_id in body_ids]
        reads = [self._cdof_at + self._gc_axes, self._com_at + self._gc_com,
                 self._anchor_at + self._gc_anchor, self._cdof_at + self._bal_lin,
                 *[self._cdof_at + _flat(dofs, 6, 6).reshape(-1, 6) for dofs in effector_dofs],
                 *[self._qvel_at + dofs for dofs in effector_dofs],
                 self._cdof_at + self._pelvis_axes, _cat(floats)]
        # The PD and gravity compensation share their elementwise calls. The buffer starts
        # with their inputs as one (2, nv + r + n_gc) array X = [err, rot, gc ax; qvel, pad,
        # gc ay] (err and the character-frame rotations `rot`, r = 3 nbody entries kept for
        # them, from mj_differentiatePos, the rest from the take), times Y = [kp, 0, ry; kd, 0,
        # rx] (the gains, and the gc levers that one subtract writes) gives Z = [kp err, 0,
        # ax ry; kd qvel, 0, ay rx]; one subtract Z[0] - Z[1] gives [tau, unused, gc moment]
        # (kp err - kd qvel is kp err + (-kd) qvel to the bit: a - b is a + (-b), and (-kd)
        # qvel is -(kd qvel)); one multiply of [gc moment, balance push] by [weight, -share]
        # gives both parts' torques, into their slices of `_added`
        nv, nq = self.model.nv, self.model.nq
        gc_count, bal_count = len(gc_dofs), len(bal)
        rot = 3 * self._body_count
        width = nv + rot + gc_count
        # the first input of mj_differentiatePos, gathered by the take as the buffer's last
        # read: qpos, then the character-frame children's orientations (see _char_layout)
        # (the orientations' indices are set per layout; until then the first entry's)
        reads = [*reads[1:], np.concatenate((self._qpos_at + np.arange(nq),
                                             np.zeros(4 * self._body_count, dtype=int)))]
        starts, end = [], 2 * width
        index_parts = [self._cdof_at + self._gc_axes[0], self._qvel_at + np.arange(nv),
                       np.zeros(rot, dtype=int), self._cdof_at + self._gc_axes[1]]
        for read in reads:
            start = end + end % 2  # an even offset in a 16-byte aligned buffer
            starts.append(start)
            # the padding reads the flat array's first entry: the take stays one copy
            index_parts.append(np.zeros(start - end, dtype=int))
            index_parts.append(read.reshape(-1))
            end = start + read.size
        self._read_index = _cat(index_parts)
        # where the take reads the children's orientations, set for each layout
        self._quat_index = self._read_index[-4 * self._body_count:]
        self._layout = None
        buffer = _aligned_zeros(end)
        self._buffer = buffer
        self._err, self._pd_inputs = buffer[:nv], buffer[:2 * width].reshape(2, width)
        self._rotation_area = buffer[nv:nv + rot]
        self._char_layouts.clear()  # their error views are into the old buffer
        self._reads = buffer[nv + rot:]  # what the take writes
        views = [None] + [buffer[start:start + read.size].reshape(read.shape)
                          for start, read in zip(starts, reads, strict=True)]
        self._gc_com_rows, self._gc_anchor_rows = views[1:3]
        self._bal_lin_rows = views[3]
        self._positions = views[-1]  # qpos, then the children's orientations
        views = views[:-1]
        self._pd_gains = np.zeros((2, width))
        self._pd_gains[0, :nv], self._pd_gains[1, :nv] = self._kp, self._kd
        self._gc_lever = self._pd_gains[:, nv + rot:]  # Y's gc columns: ry; rx
        self._pd_terms = np.zeros((2, width))
        self._kp_err, self._kd_qvel = self._pd_terms
        # [tau, unused, gc moment, balance push]; tau starts 16-byte aligned, as a new array
        # does (its slice is a BLAS operand: the root servo's torque)
        sums = _aligned_zeros(width + bal_count)
        self._tau, self._pd_sums = sums[:nv], sums[:width]
        self._tau_root = self._tau[0:6]  # views made once: slicing per step costs more
        self._tau_root_rotation = self._tau[3:6]
        self._part_sums, self._bal_push = sums[nv + rot:], sums[width:]
        self._part_gains = np.concatenate((self._gc_weight, self._bal_neg_shares))
        self._part_torques = self._added[:gc_count + bal_count]
        self._pelvis_axis_rows, self._read_floats = views[-2], views[-1]
        self._hip_axis_rows = views[-2][self._hip_rows]  # the hips are the last children
        first_point = 6 if len(bal) else 3  # where the effectors' origins start in the floats
        self._effector_slots = [
            (body_id, first_point + 3 * k, dofs, motion, velocity, torque)
            for k, (body_id, dofs, motion, velocity, torque) in enumerate(zip(
                body_ids, effector_dofs, views[4:4 + count], views[4 + count:4 + 2 * count],
                slices[2:-1], strict=True))]

    def _update_pose(self, t: ControlTargets) -> None:
        """Joint targets into qtarget; character-frame joints become world targets."""
        # each joint's target array comes from the last tick's while its value and offset are
        # the same immutable numbers (most of a network's joints, tick to tick), and only the
        # joints whose target changed are written into qtarget (the rest hold theirs)
        index = self.index
        offsets = t.offsets
        cache = self._joint_targets
        wanted: dict[str, _JointTarget] = {}
        for body, value in t.pose.items():
            offset = offsets.get(body)
            entry = cache.get(body)
            if (entry is None or not _same_numbers(entry.value, value)
                    or not _same_numbers(entry.offset, offset)):
                slots = index.joint(body)
                if slots.type == "ball":
                    target = _ball_target(body, value, offset)
                else:
                    target = _angles(body, slots, value, offset)
                entry = _JointTarget(value, offset, target, slots.qpos)
                if _frozen(value) and _frozen(offset):
                    cache[body] = entry
                else:
                    cache.pop(body, None)
            wanted[body] = entry
        for body, value in offsets.items():
            if body not in wanted:
                entry = cache.get(body)
                if (entry is None or entry.value is not _OFFSET_ONLY
                        or not _same_numbers(entry.offset, value)):
                    slots = index.joint(body)
                    if slots.type == "ball":
                        target = _ball_target(body, _IDENTITY, value)
                    else:
                        target = _angles(body, slots, value, None)
                    entry = _JointTarget(_OFFSET_ONLY, value, target, slots.qpos)
                    if _frozen(value):
                        cache[body] = entry
                    else:
                        cache.pop(body, None)
                wanted[body] = entry
        written = self._written
        if wanted != written:  # (entries compare by identity)
            qtarget = self._qtarget
            for body, entry in written.items():
                if body not in wanted:
                    qtarget[entry.qpos] = self._qpos0[entry.qpos]
            for body, entry in wanted.items():
                if written.get(body) is not entry:
                    qtarget[entry.qpos] = entry.target
            self._written = wanted

        # the joints tracked in the character frame, kept while the frames are the same
        frames_key = (tuple(t.frames.items()), t.feet_in_character_frame)
        if frames_key != self._frames_key:
            frames = dict(t.frames)
            if t.feet_in_character_frame and self._free_root:
                for leg in self._legs.values():
                    frames.setdefault(leg.foot, "character")
            char_bodies = []
            for body, frame in frames.items():
                if frame not in FRAMES:
                    raise ControlError(
                        f"joint '{body}': frame must be one of {FRAMES}, got '{frame}'")
                if frame == "character":
                    char_bodies.append(body)
            self._char_bodies = tuple(char_bodies)
            self._frames_key = frames_key
        # normalised again only when it changes: the same tuple (immutable) as the last tick's
        source = t.root_orientation
        if not (type(source) is tuple and source is self._root_source):
            root = np.asarray(source, dtype=float)
            norm2 = float(root @ root) if root.shape == (4,) else 0.0
            if not norm2 > 1e-18:
                raise ControlError(f"root orientation must be a non-zero quaternion, got {root}")
            self._root_orientation = root / math.sqrt(norm2)
            self._root_source = source if type(source) is tuple else None

        # the heading frame of this tick, shared with _update_support's desired velocity:
        # frames.yaw_matrix and yaw_quat, written with as few numpy calls as they can be (at
        # the tick, after the physics steps, each call costs microseconds)
        yaw = heading_yaw(*self._root_quat.tolist())
        c, s = math.cos(yaw), math.sin(yaw)
        self._heading_flat[:] = (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
        if self._free_root:
            heading_floats = (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))
            self._heading_forward_floats = (c, s, 0.0)  # the matrix's first column
            mujoco.mju_mulQuat(self._qtarget_root, np.array(heading_floats),
                               self._root_orientation)
        else:
            heading_floats = (1.0, 0.0, 0.0, 0.0)
            self._heading_forward_floats = (1.0, 0.0, 0.0)
        layout = self._char_layouts.get(self._char_bodies)
        if layout is None:
            layout = self._char_layout(list(self._char_bodies))
        model, errors, positions, wanted_positions, quat_index, joints, targets = layout
        if layout is not self._layout:
            # the take gathers these children's orientations, and no more of the room kept
            count = 0 if quat_index is None else len(quat_index)
            self._quat_index[:count] = quat_index if count else []
            end = len(self._read_index) - len(self._quat_index) + count
            self._take = (self._read_index[:end], self._reads[:end])
            self._layout = layout
        self._difference = (model, errors, positions, wanted_positions)
        targets, char_frame = list(targets), []
        for body, slots, joint_err, rotation, axis_rows, body_rotation, at in joints:
            entry = wanted.get(body)
            if entry is None:
                # no target: the rest orientation, the same every tick (the feet by default)
                child = self._rest_in_heading.get(body)
                if child is None:
                    value = _IDENTITY if slots.type == "ball" else np.zeros(len(slots.dofs))
                    child = self._rest_in_heading[body] = self._child_in_heading(
                        body, slots, value)
            else:
                child = entry.child
                if child is None:
                    child = entry.child = self._child_in_heading(body, slots, entry.target)
            targets[at:at + 4] = quat_product(heading_floats, child)  # quat_multiply, in floats
            # the child's orientation error comes in its own frame; these rows project it on
            # the joint's DOF axes (the identity for a ball joint)
            local_axes = self._cdof_flat[axis_rows].dot(body_rotation)
            char_frame.append((joint_err, local_axes, rotation))
        if targets:
            self._char_target_area[:len(targets)] = targets
        self._char_frame = char_frame

    def _char_layout(self, bodies: list[str]) -> tuple:
        """What stays the same while the same joints are tracked in the character frame.

        Every child's rotation error, mju_subQuat(world target, child quat), comes from the
        step's one mj_differentiatePos call, the joint errors' own: on a model of the
        character's joints followed by as many ball joints (whose difference is exactly that
        mju_subQuat), between qpos followed by the children's orientations (both gathered by
        the take) and the joint targets followed by the children's world targets. Each joint's
        difference reads only its own entries, so the first nv errors are those of the
        character's model. The ball joints stand for the whole range of bodies from the first
        to the last of these; the bodies in between get the identity as their target, and
        their errors are not used.
        """
        nq, nv = self.model.nq, self.model.nv
        if not bodies:
            return (self.model, self._err, self._positions[:nq], self._qtarget, None, [], [])
        ids = [self.index.joint(body).body_id for body in bodies]
        first = min(ids)
        span = max(ids) - first + 1
        joints = []
        rotations = self._rotation_area[:3 * span]
        for body, body_id in zip(bodies, ids, strict=True):
            slots = self.index.joint(body)
            start, stop = int(slots.dofs[0]), int(slots.dofs[-1]) + 1
            if stop - start != len(slots.dofs):
                raise ControlError(f"joint '{body}': its DOFs are not contiguous")
            k = body_id - first
            joints.append((body, slots, self._err[start:stop], rotations[3 * k:3 * k + 3],
                           _flat(slots.dofs, 6, 3).reshape(-1, 3),  # the DOFs' rotation axes
                           self._xmat[body_id],  # the child's orientation (a view)
                           4 * k))  # where its target goes
        layout = (self._difference_model(span), self._buffer[:nv + 3 * span],
                  self._positions[:nq + 4 * span], self._targets[:nq + 4 * span],
                  self._xquat_at + 4 * first + np.arange(4 * span), joints,
                  [1.0, 0.0, 0.0, 0.0] * span)
        self._char_layouts[tuple(bodies)] = layout
        return layout

    def _difference_model(self, count: int) -> mujoco.MjModel:
        """The character's joints, then `count` ball joints: for mj_differentiatePos only."""
        model = self._difference_models.get(count)
        if model is None:
            model = _difference_model(self.model, count)
            self._difference_models[count] = model
        return model

    def _child_in_heading(self, body: str, slots, value) -> list[float]:
        """The child's wanted orientation in the heading frame, from its joint target: the
        rest orientation times each axis's rotation (frames.quat_multiply and
        quat_from_axis_angle, the same operations in Python floats)."""
        constants = self._child_constants.get(body)
        if constants is None:
            description = self._bodies[body]
            rest = tuple(np.asarray(description.quat, dtype=float).tolist())
            axes = []
            for axis in description.joint.axes:
                x, y, z = (float(v) for v in axis)
                axes.append((x, y, z, math.sqrt(x * x + y * y + z * z)))
            constants = self._child_constants[body] = (rest, axes)
        quat, axes = constants
        if slots.type == "ball":
            return list(quat_product(quat, value.tolist()))
        for (x, y, z, norm), angle in zip(axes, value.tolist(), strict=True):
            if norm < 1e-12:
                turn = (1.0, 0.0, 0.0, 0.0)
            else:
                half = 0.5 * angle
                scale = math.sin(half) / norm
                turn = (math.cos(half), x * scale, y * scale, z * scale)
            quat = quat_product(quat, turn)
        return list(quat)

    def _update_support(self, sim, t: ControlTargets) -> None:
        """Stance-hip shares and ankle limits from the foot loads; COM target and velocity."""
        self._double_contact = False
        forces = sim.foot_forces() if self._legs else {}
        hip_shares: tuple[float, ...] = ()  # the values of _hip_share, when it has any
        if self._hip_legs:
            left = forces[self._legs["left"].foot]
            right = forces[self._legs["right"].foot]
            self._double_contact = left > LOADED_FOOT_N and right > LOADED_FOOT_N
            total = left + right
            if total <= LOADED_FOOT_N:
                # no foot on the ground (a jump's flight, a swing foot not yet down): nothing
                # can turn the pelvis, and hips given the root torque would only fling the
                # legs (SIMBICON's root strength 0 in flight); each hip tracks its own target
                shares = (0.0, 0.0)
            elif t.stance == "double" or self._double_contact:
                share = left / total
                shares = (share, 1.0 - share)
            else:
                # SIMBICON's split by the feet's share of the load: a stance foot that has not
                # touched down yet (or a swing foot still carrying weight) is not left to
                # hold the pelvis with a leg in the air
                shares = (left / total, right / total)
            first = min(3, self._hip_count)  # the left hip's DOFs come first
            hip_shares = (shares[0],) * first + (shares[1],) * (self._hip_count - first)
            self._hip_share[:] = hip_shares
        if not self._bal_count:
            self._com_error_integral = np.zeros(2)
            return
        if self._ankle_count:
            self._update_ankle_limits(forces, hip_shares)
        self._com_target = self.support.com_target(t.stance, t.toe_heel_ratio,
                                                   t.stance_swing_ratio, self._heading_rotation)
        vx, vy = t.desired_com_velocity
        self._desired_velocity = self._heading_rotation.dot(np.array([vx, vy, 0.0]))
        # the integral in Python floats (the same IEEE operations as the array version, at a
        # fraction of the calls); integrate only near the target, so a large shift does not
        # wind it up
        gains = self.gains
        target_x, target_y, _ = self._com_target.tolist()
        com_x, com_y, _ = self._com.tolist()
        zone, bound, hz = gains.integral_zone, gains.max_integral, sim.animation_hz
        previous_x, previous_y = self._com_error_integral.tolist()
        error_x, error_y = target_x - com_x, target_y - com_y
        error_x = error_x if abs(error_x) < zone else 0.0
        error_y = error_y if abs(error_y) < zone else 0.0
        integral_x = min(max(previous_x + error_x / hz, -bound), bound)
        integral_y = min(max(previous_y + error_y / hz, -bound), bound)
        ix, iy = gains.ki * integral_x, gains.ki * integral_y
        self._com_error_integral = np.array((integral_x, integral_y))
        self._integral_accel = np.array((ix, iy))
        dvx, dvy, _ = self._desired_velocity.tolist()
        self._balance_constants = (gains.kp, gains.kd, target_x, target_y, dvx, dvy, ix, iy,
                                   gains.max_accel)

    def _refresh_balance_constants(self) -> None:
        gains = self.gains
        self._balance_constants = (
            gains.kp, gains.kd, float(self._com_target[0]), float(self._com_target[1]),
            float(self._desired_velocity[0]), float(self._desired_velocity[1]),
            float(self._integral_accel[0]), float(self._integral_accel[1]), gains.max_accel,
        )

    def _update_ankle_limits(self, forces: dict[str, float],
                             shares: tuple[float, ...]) -> None:
        """Per stance ankle: the pitch and roll torque its foot's contact can bear, and the
        weight's moment about its pitch axis (the vertical part of the virtual COM force)."""
        legs = self._stance_soles
        weight = self.total_mass * self._gravity
        axes_z = self._cdof_flat[self._ankle_axes_z].tolist()  # z of each pitch axis
        bounds = []
        for k, (foot, sole) in enumerate(legs):
            load = max(forces[foot], 0.0)
            share = 1.0 if len(legs) == 1 else shares[3 * k] if self._hip_count else 0.5
            bounds.append((-share * weight * axes_z[k],
                           -load * sole.heel_distance, load * sole.toe_distance,
                           -load * sole.half_width, load * sole.half_width))
        self._ankle_bounds = bounds

    # -- 1200 Hz: arrays to torques ---------------------------------------------------------
    def before_step(self, sim) -> None:
        """PD + gravity compensation + balance + effectors + root torque; array work only.

        This runs at every physics step, where each numpy or MuJoCo call costs more than the
        arithmetic on these few dozen numbers (bench/physics_speed.py). So it makes as few
        calls as it can: buffers, views and index arrays are made when the structure or the
        tick changes; one `take` copies every MjData entry the step reads into views shaped
        for their products; the PD and gravity compensation share their elementwise calls,
        and gravity compensation and balance their last multiply (see _update_structure);
        ufuncs take a positional `out`; `a.dot(b)`, `x.dot(A)` and `a.dot(b, out)` replace
        `a @ b` and `A.T @ x` (the same BLAS call at a fraction of the overhead); the parts'
        torques are added by one `np.add.at`; small vectors are Python floats; the balance
        and effector terms are written out here, not in methods (a call with a dozen
        arguments costs more than its arithmetic). Each number is still computed by the same
        IEEE operations in the same order, so the torques, and every trajectory, are the same
        to the bit as those of the plain array code (tests/test_control_hot_path.py checks
        each shortcut).
        """
        tau, scratch = self._tau, self._scratch
        bal_count = self._bal_count
        if bal_count:
            mujoco.mj_subtreeVel(self.model, self._data)  # the COM velocity the take reads
        # qpos, qvel and every MjData entry read below, into their views (all indices valid)
        take_index, take_out = self._take
        self._data_floats.take(take_index, None, take_out, "wrap")
        # the joint errors and the character-frame children's rotation errors, in one call
        model, errors, positions, wanted_positions = self._difference
        mujoco.mj_differentiatePos(model, errors, 1.0, positions, wanted_positions)
        if self._char_frame:
            for joint_err, local_axes, rotation in self._char_frame:
                local_axes.dot(rotation, joint_err)
        floats = self._read_floats.tolist()  # COM, [COM velocity], [effector origins]
        if bal_count:
            # the virtual COM force, realised as stance-leg torques: J^T of the foot-based COM
            # Jacobian; cdof's linear part is axis x (COM - anchor), the Jacobian's column
            cx, cy, _, vx, vy = floats[:5]  # the COM and its velocity
            kp, kd, tx, ty, dvx, dvy, ix, iy, max_accel = self._balance_constants
            ax = kp * (tx - cx) + kd * (dvx - vx) + ix
            ay = kp * (ty - cy) + kd * (dvy - vy) + iy
            norm = math.hypot(ax, ay)
            scale = self.total_mass * (1.0 if norm <= max_accel else max_accel / norm)
            force = self.balance_force
            force[0], force[1] = scale * ax, scale * ay
            self._bal_lin_rows.dot(force, self._bal_push)  # J^T F, times -share below
        if self._gc_count:
            # the levers (the descendants' COM minus the joint anchor): Y's gc columns
            np.subtract(self._gc_com_rows, self._gc_anchor_rows, self._gc_lever)
        # [kp err, ax ry; kd qvel, ay rx], then [tau, gc moment] = row 0 - row 1
        np.multiply(self._pd_inputs, self._pd_gains, self._pd_terms)
        np.subtract(self._kp_err, self._kd_qvel, self._pd_sums)
        free_root = self._free_root
        if free_root:
            # the root's "PD" is the virtual torso servo of 3.4.2, never applied as a force
            root_torque = self._root_rot.dot(self._tau_root_rotation)
            self._tau_root.fill(0.0)
        np.add(self._abs_tau_sum, np.abs(tau, scratch), self._abs_tau_sum)
        self._steps_this_tick += 1

        # each part below writes its torques into its slice of `_added`; added at once at the
        # end, or (when a part touches a pelvis child) right away, in the same order
        cdof = self._cdof_flat
        at_once = self._added_at_once
        if self._gc_count or bal_count:
            # gravity compensation: z of (axis x lever) times the weight hanging below the
            # joint; balance: the push on each DOF, minus its share of J^T F
            np.multiply(self._part_sums, self._part_gains, self._part_torques)
        if self._gc_count and not at_once:
            tau[self._gc_dofs] += self._gc_torque
        if bal_count:
            bal = self._bal_torque
            if self._ankle_count:
                # a foot bears only the ankle torque that keeps its centre of pressure inside
                # it; with both feet down the roll excess goes to the hip (the
                # parallelogram's force)
                double = self._double_contact
                push = bal.tolist()
                for leg, (weight, low, high, roll_low, roll_high) in enumerate(
                        self._ankle_bounds):
                    # _clamp, inlined (a call per ankle DOF costs more than the comparisons),
                    # of the pitch torque and the weight's moment, then of the roll torque
                    pitch = 2 * leg
                    value = push[pitch] + weight
                    kept = low if value <= low else value
                    bal[pitch] = high if kept >= high else kept
                    value = push[pitch + 1] + 0.0  # the roll axis bears no weight moment
                    kept = roll_low if value <= roll_low else value
                    kept = roll_high if kept >= roll_high else kept
                    bal[pitch + 1] = kept
                    if double:
                        roll_excess = value - kept
                        if roll_excess != 0.0:
                            roll_dof, hip_dofs, hip_axes = self._roll_transfer[leg]
                            axis = cdof[6 * roll_dof:6 * roll_dof + 3]
                            tau[hip_dofs] -= roll_excess * cdof[hip_axes].dot(axis)
            if not at_once:
                tau[self._bal_dofs] += bal
        for (at, offset, dofs, motion, velocity, torque, target, kp, kd,
             max_force) in self._effectors:
            # J^T of a virtual spring-damper at a body point, from MuJoCo's motion axes: a
            # DOF's Jacobian column at point p is lin + rot x (p - c), with (rot, lin) its
            # cdof and c the COM that cdof refers to; so J^T F is cdof . [(p - c) x F, F]
            if offset is None:
                px, py, pz = floats[at:at + 3]  # the body's origin
            else:
                origin, rotation, local = offset
                px, py, pz = (origin + rotation.dot(local)).tolist()
            cx, cy, cz = floats[:3]  # the COM
            dx, dy, dz = px - cx, py - cy, pz - cz
            # the BLAS call of motion.T @ qvel[dofs]
            wx, wy, wz, vx, vy, vz = velocity.dot(motion).tolist()
            vx += wy * dz - wz * dy  # the point's velocity from the chain's own motion
            vy += wz * dx - wx * dz
            vz += wx * dy - wy * dx
            tx, ty, tz = target
            fx = kp * (tx - px) - kd * vx
            fy = kp * (ty - py) - kd * vy
            fz = kp * (tz - pz) - kd * vz
            norm = math.sqrt(fx * fx + fy * fy + fz * fz)
            if norm > max_force:
                scale = max_force / norm
                fx, fy, fz = fx * scale, fy * scale, fz * scale
            motion.dot(np.array((dy * fz - dz * fy, dz * fx - dx * fz, dx * fy - dy * fx,
                                 fx, fy, fz)), torque)
            if not at_once:
                tau[dofs] += torque
        if free_root and self._hip_count:
            # pelvis torque = -(sum of its children's joint torques): the stance hips supply
            # what the root servo wants beyond the other children, split by foot load; each
            # hip keeps its own PD torque, so the legs' relative posture stays controlled
            axes = self._pelvis_axis_rows
            rx, ry, rz = root_torque.tolist()
            cx, cy, cz = tau[self._pelvis_dofs].dot(axes).tolist()  # the BLAS call of axes.T @
            mx, my, mz = -rx - cx, -ry - cy, -rz - cz
            if self._double_contact:
                # the legs and pelvis form a closed parallelogram sideways; its sway is
                # resisted by the hips' own roll servos, so the root rule keeps only pitch and
                # yaw (about the heading frame's left and up axes)
                fx, fy, fz = self._heading_forward_floats
                along = mx * fx + my * fy + mz * fz
                mx, my, mz = mx - along * fx, my - along * fy, mz - along * fz
            missing = self._missing
            missing[0], missing[1], missing[2] = mx, my, mz
            np.multiply(self._hip_share, self._hip_axis_rows.dot(missing), self._hip_torque)
            if not at_once:
                tau[self._hip_dofs] += self._hip_torque
        if at_once:
            np.add.at(tau, self._added_dofs, self._added)
        np.minimum(tau, self._limit, tau)
        np.maximum(tau, self._neg_limit, self._qfrc_applied)

    # -- state and read-outs ------------------------------------------------------------------
    def get_state(self) -> dict:
        """What the controller carries from tick to tick, for Simulation.snapshot()."""
        return {
            # the two integral arrays are replaced, never changed in place: no copies needed
            "integral": self._com_error_integral,
            "integral_accel": self._integral_accel,
            "abs_tau_sum": self._abs_tau_sum.copy(),
            "steps": self._steps_this_tick,
            "last_tracking_torque": self.last_tracking_torque,
        }

    def set_state(self, state: dict) -> None:
        self._com_error_integral = state["integral"].copy()
        self._integral_accel = state["integral_accel"].copy()
        self._refresh_balance_constants()
        self._abs_tau_sum[:] = state["abs_tau_sum"]
        self._steps_this_tick = state["steps"]
        self.last_tracking_torque = state["last_tracking_torque"]

    def com_target(self) -> np.ndarray:
        return self._com_target.copy()

    @property
    def tracking_torque(self) -> float:
        """Sum of |tracking torque| over the joints, mean over the steps of the current tick
        (the last complete tick's value before any step of this one has run)."""
        if self._steps_this_tick:
            return float(self._abs_tau_sum.sum()) / self._steps_this_tick
        return self.last_tracking_torque


_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


_OFFSET_ONLY = object()  # the value of a joint target cached from an offset alone
_NUMBER_TYPES = frozenset((float, int, bool, np.float64))  # immutable numbers


class _JointTarget:
    """A joint's target from its pose value and offset (compared by identity)."""

    __slots__ = ("value", "offset", "target", "qpos", "child")

    def __init__(self, value, offset, target: np.ndarray, qpos: np.ndarray) -> None:
        self.value, self.offset, self.target, self.qpos = value, offset, target, qpos
        self.child: list | None = None  # _child_in_heading's floats, when first needed


def _frozen(value) -> bool:
    """Whether a target is numbers that cannot change in place (safe to compare later)."""
    if type(value) is tuple:
        return _NUMBER_TYPES.issuperset(map(type, value))
    return value is None or type(value) in _NUMBER_TYPES


def _same_numbers(cached, value) -> bool:
    """Whether `value` gives the same target as the frozen `cached`: equal numbers with the
    same signs of zero (0.0 == -0.0, but the targets would differ in their sign bits)."""
    if cached is value:
        return True
    if type(cached) is tuple:
        if type(value) is not tuple or len(value) != len(cached) or cached != value:
            return False
        return _frozen(value) and (0.0 not in cached or all(
            math.copysign(1.0, a) == math.copysign(1.0, b)
            for a, b in zip(cached, value, strict=True)))
    if cached is None or type(value) not in _NUMBER_TYPES or cached != value:
        return False
    return cached != 0.0 or math.copysign(1.0, cached) == math.copysign(1.0, value)


def _cat(arrays: list) -> np.ndarray:
    return np.concatenate(arrays).astype(int) if arrays else np.zeros(0, dtype=int)


def _data_floats(*arrays: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """One flat float64 array over the memory of `arrays`, and where each starts in it, so
    one gather reads from all of them. It is only ever indexed inside the arrays, so it is
    safe whatever their layout (MuJoCo keeps MjData's arrays in one buffer: the span is a
    few kB); like every view the controller keeps, it is valid while the MjData lives."""
    addresses = [array.ctypes.data for array in arrays]
    if any(array.dtype != np.float64 or not array.flags.c_contiguous for array in arrays):
        raise ControlError("MjData arrays must be contiguous float64")
    base = min(addresses)
    end = max(address + array.nbytes for address, array in zip(addresses, arrays, strict=True))
    if any((address - base) % 8 for address in addresses):
        raise ControlError("MjData arrays are not 8-byte aligned to each other")
    span = (ctypes.c_double * ((end - base) // 8)).from_address(base)
    return np.ctypeslib.as_array(span), [(address - base) // 8 for address in addresses]


_JOINT_XML = {
    int(mujoco.mjtJoint.mjJNT_FREE): "<freejoint/>",
    int(mujoco.mjtJoint.mjJNT_BALL): '<joint type="ball"/>',
    int(mujoco.mjtJoint.mjJNT_SLIDE): '<joint type="slide"/>',
    int(mujoco.mjtJoint.mjJNT_HINGE): '<joint type="hinge"/>',
}


def _difference_model(model: mujoco.MjModel, balls: int) -> mujoco.MjModel:
    """A model with `model`'s joints (types and qpos/DOF addresses), then `balls` ball
    joints, each in its own body: mj_differentiatePos reads only those."""
    inertial = '<inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>'
    kinds = [int(kind) for kind in model.jnt_type] + [int(mujoco.mjtJoint.mjJNT_BALL)] * balls
    bodies = "".join(f"<body>{_JOINT_XML[kind]}{inertial}</body>" for kind in kinds)
    result = mujoco.MjModel.from_xml_string(f"<mujoco><worldbody>{bodies}</worldbody></mujoco>")
    n = model.njnt
    if (result.nq != model.nq + 4 * balls or result.nv != model.nv + 3 * balls
            or not np.array_equal(result.jnt_type[:n], model.jnt_type)
            or not np.array_equal(result.jnt_qposadr[:n], model.jnt_qposadr)
            or not np.array_equal(result.jnt_dofadr[:n], model.jnt_dofadr)):
        raise ControlError("the joint-difference model does not match the character's joints")
    return result


def _aligned_zeros(n: int) -> np.ndarray:
    """n zeros starting on a 16-byte boundary (numpy's own allocations are, but not always)."""
    raw = np.zeros(n + 1)
    start = (-raw.ctypes.data % 16) // 8
    return raw[start:start + n]


def _flat(rows: np.ndarray, width: int, take: int) -> np.ndarray:
    """Flat indices of the first `take` columns of `rows` in a (n, width) array."""
    rows = np.asarray(rows, dtype=int)
    return (rows[:, None] * width + np.arange(take)[None, :]).reshape(-1)


def _clamp(value: float, low: float, high: float) -> float:
    """np.minimum(np.maximum(value, low), high) on Python floats, to the bit: numpy returns
    its second operand on a tie (which decides the sign of a zero) and lets NaN through."""
    value = low if value <= low else value
    return high if value >= high else value


def _swap_rows(flat: np.ndarray) -> np.ndarray:
    """A `_flat_by_column(..., take=2)` index as (2, n) with its two rows swapped."""
    return flat.reshape(2, -1)[::-1].copy()


def _flat_by_column(rows: np.ndarray, width: int, take: int) -> np.ndarray:
    """Like `_flat`, ordered column-major, so the gather reshapes to (take, n) rows."""
    rows = np.asarray(rows, dtype=int)
    return (np.arange(take)[:, None] + rows[None, :] * width).reshape(-1)


def _angles(body: str, slots, value, offset) -> np.ndarray:
    if offset is None:
        # the common case, a float or a tuple of them, checked in Python (the same array)
        numbers = (value,) if type(value) is float else value if (
            type(value) is tuple and _frozen(value)) else None
        if (numbers is not None and len(numbers) == len(slots.qpos)
                and all(map(math.isfinite, numbers))):
            return np.array(numbers, dtype=float)
    angles = np.atleast_1d(np.asarray(value, dtype=float))
    if offset is not None:
        angles = angles + np.atleast_1d(np.asarray(offset, dtype=float))
    if angles.shape != (len(slots.qpos),) or not np.isfinite(angles).all():
        raise ControlError(
            f"joint '{body}' ({slots.type}) takes {len(slots.qpos)} finite angle(s), "
            f"got {angles.tolist()}"
        )
    return angles


def _ball_target(body: str, value, offset) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    if not np.isfinite(value).all():
        raise ControlError(f"joint '{body}': target {value.tolist()} is not finite")
    if value.shape == (4,):
        norm = math.sqrt(float(value @ value))
        if not norm > 1e-9:
            raise ControlError(f"joint '{body}': zero quaternion target")
        quat = value / norm
    elif value.shape == (3,):
        quat = quat_from_axis_angle(value, math.sqrt(float(value @ value)))
    else:
        raise ControlError(
            f"ball joint '{body}' takes a rotation vector (3) or quaternion (4), got {value}"
        )
    if offset is not None:
        offset = np.asarray(offset, dtype=float)
        if offset.shape != (3,):
            raise ControlError(f"ball joint '{body}' offset must be a rotation vector (3)")
        quat = quat_multiply(quat, quat_from_axis_angle(offset, math.sqrt(float(offset @ offset))))
    return quat


def _side_of(name: str) -> str:
    lowered = name.lower()
    if lowered.startswith("left") or lowered.startswith("l_"):
        return "left"
    if lowered.startswith("right") or lowered.startswith("r_"):
        return "right"
    return name
