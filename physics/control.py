"""The generic controllers of thesis section 3.4, applied at every physics step.

- Tracking (3.4.1): a PD servo per joint, kd = 2*sqrt(kp) by default, targets in the parent
  frame or the heading-based character frame, quaternion error for ball joints (each joint's
  error in its own DOF space, as MuJoCo's `mj_differentiatePos` gives it).
- Virtual force control (3.4.2): Jacobian-transpose forces on bodies along a chain up to a base
  body; COM balance, a virtual force that brings the COM's floor projection to a point of the
  support polygon, realised as stance-leg torques; the root (torso) orientation torque given to
  the stance hip(s); gravity compensation of chosen joints from the mass and COM of their
  descendants.

Everything is an internal joint torque written to `qfrc_applied` on joint DOFs: the root's six
DOFs always get zero, so nothing but the joints and the ground holds the character up.
The 60 Hz channels live in `ControlTargets`; `Controller.on_tick` turns them into the plan and
parameters of one compiled kernel (step_kernel.py; the character frame of that tick, the joint
targets, the support constants), and `Controller.before_step` calls that kernel: it is the
1200 Hz hot path, one call per physics step.
"""

from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ..node_tree.text import excerpt
from . import step_kernel
from .errors import ControlError
from .frames import heading_yaw
from .rotation import (
    quat_from_axis_angle,
    quat_from_axis_floats,
    quat_multiply,
    quat_product,
    yaw_matrix_floats,
    yaw_quat_floats,
)
from .step_kernel import control_step
from .support import SupportGeometry

if TYPE_CHECKING:
    from .model_index import JointSlots
    from .simulation import Simulation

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

    def __init__(self, sim: Simulation, targets: ControlTargets | None = None,
                 gains: BalanceGains | None = None) -> None:
        step_kernel.attach_cache()  # before the kernel's first compile in this process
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
        # every body but the root has a parent (character.validate)
        self._parent_id = {b.name: index.body_id(cast(str, b.parent))
                           for b in character.bodies[1:]}
        self._bodies = {b.name: b for b in character.bodies}
        self._rest_in_heading: dict[str, list] = {}  # child_in_heading of no target, floats
        self._child_constants: dict[str, tuple] = {}  # body: rest quat, axes (floats)
        self._limit = np.where(index.actuated, index.dof_torque_limit, 0.0)

        # views into MjData: they stay valid for the data's life, and skip pybind lookups
        self._data = data
        self._qpos, self._qvel = data.qpos, data.qvel
        self._xquat, self._xpos = data.xquat, data.xpos
        self._root_quat = data.xquat[index.root_id]
        self._com = data.subtree_com[index.root_id]
        self._cdof_flat = data.cdof.reshape(-1)
        self._xmat = data.xmat.reshape(-1, 3, 3)
        self._qpos0 = model.qpos0
        # the step kernel reads MjData through one flat view over its memory (see _data_floats)
        self._memory, self._memory_at = _data_floats(
            data.qpos, data.qvel, data.cdof, data.cvel, data.xipos, data.xpos, data.xmat,
            data.xquat, data.xanchor, data.subtree_com, data.qfrc_applied)
        # the plan's fixed entries: every joint, and the bodies of the COM velocity
        self._joint_entries = [(int(kind), int(qa), int(da)) for kind, qa, da in zip(
            model.jnt_type, model.jnt_qposadr, model.jnt_dofadr, strict=True)]
        self._com_bodies = [(b, int(model.body_rootid[b])) for b in range(1, model.nbody)
                            if int(model.body_rootid[b]) == index.root_id]
        self._com_masses = [float(model.body_mass[b]) for b, _ in self._com_bodies]

        self._qtarget = model.qpos0.copy()  # the joint targets (the root's: its orientation)
        self._qtarget_root = self._qtarget[3:7]
        self._missing = np.zeros(3)
        self._work = np.zeros(step_kernel.work_size(nv, 0))
        self._plan = np.zeros(0, dtype=np.int64)
        self._params = np.zeros(0)
        # the structure and character-frame joints the plan is for
        self._plan_key: tuple[int, tuple[str, ...]] | None = None
        self.last_tracking_torque = 0.0
        self._heading_forward_floats: tuple[float, ...] = (1.0, 0.0, 0.0)
        self._heading_rotation = np.eye(3)  # the character frame's axes, set at each tick
        self._heading_flat = self._heading_rotation.reshape(-1)
        self._com_target = np.zeros(3)
        self._desired_velocity = np.zeros(3)
        self._com_error_integral = np.zeros(2)
        self._integral_accel = np.zeros(2)
        self._root_orientation = np.array([1.0, 0.0, 0.0, 0.0])
        # the root_orientation tuple _root_orientation comes from
        self._root_source: tuple[float, float, float, float] | None = None
        self._joint_targets: dict[str, _JointTarget] = {}  # body: its last target, if frozen
        self._written: dict[str, _JointTarget] = {}  # the targets qtarget holds
        # the frames the character-frame joints come from
        self._frames_key: tuple[tuple[tuple[str, str], ...], bool] | None = None
        self._char_bodies: tuple[str, ...] = ()
        self._char_joints: list = []
        self._double_contact = False
        self._structure_key: tuple[str, bool, bool, float, float, dict[str, float],
                                   frozenset[str], list[tuple[str, str]]] | None = None
        self._structure_count = 0  # bumped by each _update_structure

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
    def on_tick(self, sim: Simulation) -> None:
        """Turn the channels into the plan and parameters of the step kernel."""
        t = self.targets
        if t.stance not in STANCES:
            raise ControlError(f"stance must be one of {STANCES}, got {excerpt(t.stance)}")
        _check_finite(t)
        # checked before anything changes, so a bad effector leaves the controller as it was
        effector_values = [value for name, effector in t.effectors.items()
                           for value in _effector_values(name, effector)]
        nv, work = self.model.nv, self._work
        steps = work[2 * nv]
        if steps:
            self.last_tracking_torque = float(work[nv:2 * nv].sum()) / float(steps)
        work[nv:2 * nv + 1] = 0.0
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
        plan_key = (self._structure_count, self._char_bodies)
        if plan_key != self._plan_key:
            self._build_plan()
            self._plan_key = plan_key
        self._update_support(sim, t)
        self._write_tick_params(effector_values)

    def _update_structure(self, t: ControlTargets) -> None:
        """What changes only when the stance or the set of controllers changes: the gains and
        the DOFs each part acts on (laid out in the kernel's plan by _build_plan)."""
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
        if not (stiffness >= 0).all():  # NaN too
            bad = {body: m for body, m in t.joint_stiffness.items()
                   if not float(m) >= 0} or {"stiffness": t.stiffness}
            raise ControlError(f"stiffness multipliers must not be negative or NaN, got "
                               f"{excerpt(bad)}")
        self._kp = index.dof_kp * stiffness
        self._kd = index.dof_kd * np.sqrt(stiffness)
        if index.free_root:
            self._kp[0:6] = 0.0
            self._kd[0:6] = 0.0
            self._kp[3:6] = self.root_kp
            self._kd[3:6] = self.root_kd

        # gravity compensation: each DOF with its body (whose subtree hangs below) and joint
        gc_dofs = _cat([index.joint(b).dofs for b in sorted(t.gravity_compensation)])
        self._gc_entries = [(int(d), int(self._dof_body_id[d]), int(self._dof_jnt[d]))
                            for d in gc_dofs]
        self._gc_weights = (self.model.body_subtreemass[self._dof_body_id[gc_dofs]]
                            * self._gravity).tolist()

        # the COM force acts through the stance ankles (first, two DOFs each) and knees: the
        # hips' share is what the root rule sets, and with both feet down a hip-roll term
        # would splay the legs
        balanced = stance_legs if t.balance else []
        ankles = [legs[leg].ankle_dofs for leg in balanced]
        self._ankle_count = 2 * len(ankles) if all(len(a) == 2 for a in ankles) else 0
        self._bal_dofs = _cat(ankles + [legs[leg].knee_dofs for leg in balanced]).tolist()
        self._bal_count = len(self._bal_dofs)
        self._bal_neg_share = -1.0 / max(len(balanced), 1)
        # per balanced ankle: its roll DOF and its hip's DOFs, which take the roll excess
        self._roll_transfer = [(int(legs[leg].ankle_dofs[1]), legs[leg].hip_dofs.tolist())
                               for leg in balanced] if self._ankle_count else []
        # per stance leg: the weight's moment about the ankle's pitch axis, and the lowest and
        # highest pitch and roll torques the foot bears; set each tick by _update_ankle_limits
        self._ankle_bounds = [(0.0, 0.0, 0.0, 0.0, 0.0)] * (self._ankle_count // 2)

        # both hips take part in the root rule whenever a stance is set: the swing hip's share
        # is its foot's share of the ground load, zero once the foot is off the ground
        self._hip_legs = ["left", "right"] if (stance_legs and t.root_control) else []
        hips = [legs[leg].hip for leg in self._hip_legs]
        children = [c for c in self._pelvis_children if c not in hips] + hips
        self._pelvis_dofs = _cat([index.joints[c].dofs for c in children]).tolist()
        hip_dofs = _cat([legs[leg].hip_dofs for leg in self._hip_legs])
        self._hip_dofs = hip_dofs.tolist() if self._free_root else []
        self._hip_count = len(hip_dofs)
        self._hip_share = [0.0] * len(self._hip_dofs)

        self._effector_entries = [
            (index.body_id(e.body), index.chain_dofs(e.body, e.base).tolist())
            for e in t.effectors.values()]
        self._structure_count += 1

    def _build_plan(self) -> None:
        """The kernel's plan (int64) and a params buffer laid out for it (step_kernel.py)."""
        k = step_kernel
        nv, nq = self.model.nv, self.model.nq
        plan = [0] * k.HEADER
        for slot, at in zip((k.QPOS, k.QVEL, k.CDOF, k.CVEL, k.XIPOS, k.XPOS, k.XMAT,
                             k.XQUAT, k.XANCHOR, k.SUBTREE_COM, k.QFRC),
                            self._memory_at, strict=True):
            plan[slot] = at
        plan[k.NV], plan[k.ROOT] = nv, self._root_id
        plan[k.FREE_ROOT] = int(self._free_root)
        plan[k.ANKLE_LEGS] = self._ankle_count // 2

        def section(slot: int, entries: list) -> None:
            plan[slot], plan[slot + 1] = len(plan), len(entries)
            for entry in entries:
                plan.extend(entry if isinstance(entry, tuple) else (entry,))

        def raw(values: list) -> int:
            plan.extend(values)
            return len(plan) - len(values)

        # params: fixed blocks first, then each part's, in the order of `blocks`
        sizes = [(k.P_TARGET, nq), (k.P_KP, nv), (k.P_KD, nv), (k.P_LIMIT, nv),
                 (k.P_BALANCE, k.BALANCE_SIZE), (k.P_ANKLE, k.ANKLE_WIDTH * plan[k.ANKLE_LEGS]),
                 (k.P_HIP_SHARE, len(self._hip_dofs)), (k.P_GC, len(self._gc_entries)),
                 (k.P_MASS, len(self._com_bodies))]
        size = 0
        for slot, count in sizes:
            plan[slot] = size
            size += count
        effector_at = size
        size += k.EFFECTOR_WIDTH * len(self._effector_entries)
        char_at = size
        size += k.CHAR_WIDTH * len(self._char_joints)

        section(k.JOINTS, self._joint_entries)
        section(k.CHAR, [(body_id, int(slots.dofs[0]), len(slots.dofs),
                          char_at + k.CHAR_WIDTH * n)
                         for n, (_, slots, body_id, _) in enumerate(self._char_joints)])
        section(k.GC, self._gc_entries)
        section(k.BAL, self._bal_dofs)
        rolls = [(roll, raw(hip_dofs), len(hip_dofs)) for roll, hip_dofs in self._roll_transfer]
        section(k.ROLL, rolls)
        chains = [(body_id, raw(dofs), len(dofs), effector_at + k.EFFECTOR_WIDTH * n)
                  for n, (body_id, dofs) in enumerate(self._effector_entries)]
        section(k.EFFECTORS, chains)
        section(k.PELVIS, self._pelvis_dofs)
        section(k.HIPS, self._hip_dofs)
        section(k.BODIES, self._com_bodies)

        params = np.zeros(size)
        p = plan
        params[p[k.P_KP]:p[k.P_KP] + nv] = self._kp
        params[p[k.P_KD]:p[k.P_KD] + nv] = self._kd
        params[p[k.P_LIMIT]:p[k.P_LIMIT] + nv] = self._limit
        params[p[k.P_GC]:p[k.P_GC] + len(self._gc_entries)] = self._gc_weights
        params[p[k.P_MASS]:p[k.P_MASS] + len(self._com_bodies)] = self._com_masses
        # views the tick writes into
        self._p_target = params[p[k.P_TARGET]:p[k.P_TARGET] + nq]
        self._p_balance = params[p[k.P_BALANCE]:p[k.P_BALANCE] + k.BALANCE_SIZE]
        self._p_ankle = params[p[k.P_ANKLE]:p[k.P_ANKLE] + k.ANKLE_WIDTH * plan[k.ANKLE_LEGS]]
        self._p_hip_share = params[p[k.P_HIP_SHARE]:p[k.P_HIP_SHARE] + len(self._hip_dofs)]
        self._p_effectors = params[effector_at:char_at]
        self._p_char = params[char_at:size]
        work = np.zeros(step_kernel.work_size(nv, self._bal_count))
        work[nv:2 * nv + 4] = self._work[nv:2 * nv + 4]  # the tick's torque sum and force
        self._plan = np.array(plan, dtype=np.int64)
        self._params, self._work = params, work

    def _write_tick_params(self, effector_values: list[float]) -> None:
        """The tick's targets and constants into the kernel's params."""
        k = step_kernel
        self._p_target[:] = self._qtarget
        balance = [0.0] * k.BALANCE_SIZE
        gains = self.gains
        balance[k.B_KP], balance[k.B_KD] = gains.kp, gains.kd
        balance[k.B_TARGET_X], balance[k.B_TARGET_Y] = self._com_target[:2].tolist()
        balance[k.B_VEL_X], balance[k.B_VEL_Y] = self._desired_velocity[:2].tolist()
        balance[k.B_INTEGRAL_X], balance[k.B_INTEGRAL_Y] = self._integral_accel.tolist()
        balance[k.B_MAX_ACCEL], balance[k.B_MASS] = gains.max_accel, self.total_mass
        balance[k.B_NEG_SHARE] = self._bal_neg_share
        balance[k.B_DOUBLE] = float(self._double_contact)
        balance[k.B_FORWARD_X:k.B_FORWARD_Z + 1] = self._heading_forward_floats
        self._p_balance[:] = balance
        if len(self._p_ankle):
            self._p_ankle[:] = [b for bounds in self._ankle_bounds for b in bounds]
        if len(self._p_hip_share):
            self._p_hip_share[:] = self._hip_share
        if len(self._p_effectors):
            self._p_effectors[:] = effector_values
        if len(self._p_char):
            self._p_char[:] = self._char_values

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
                        f"joint {excerpt(body)}: frame must be one of {FRAMES}, got "
                        f"{excerpt(frame)}")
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
        # rotation.yaw_matrix and yaw_quat in Python floats, with as few numpy calls as they
        # can be (at the tick, after the physics steps, each call costs microseconds)
        yaw = heading_yaw(*self._root_quat.tolist())
        heading_flat = yaw_matrix_floats(yaw)
        self._heading_flat[:] = heading_flat
        if self._free_root:
            heading_floats = yaw_quat_floats(yaw)
            self._heading_forward_floats = heading_flat[0::3]  # the matrix's first column
            self._qtarget_root[:] = quat_product(heading_floats,
                                                 self._root_orientation.tolist())
        else:
            heading_floats = (1.0, 0.0, 0.0, 0.0)
            self._heading_forward_floats = (1.0, 0.0, 0.0)
        if self._char_bodies != tuple(entry[0] for entry in self._char_joints):
            self._char_joints = self._char_joint_list(self._char_bodies)
        values: list[float] = []
        for body, slots, body_id, axis_rows in self._char_joints:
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
            values.extend(quat_product(heading_floats, child))  # the child's world target
            # the child's orientation error comes in its own frame; these rows project it on
            # the joint's DOF axes (the identity for a ball joint)
            rows = self._cdof_flat[axis_rows].dot(self._xmat[body_id]).reshape(-1).tolist()
            values.extend(rows + [0.0] * (step_kernel.CHAR_WIDTH - 4 - len(rows)))
        self._char_values = values

    def _char_joint_list(self, bodies: tuple[str, ...]) -> list:
        """The joints tracked in the character frame: body, slots, body id, the flat indices
        of their DOFs' rotation axes in cdof."""
        joints = []
        for body in bodies:
            slots = self.index.joint(body)
            start, stop = int(slots.dofs[0]), int(slots.dofs[-1]) + 1
            if stop - start != len(slots.dofs) or len(slots.dofs) > 3:
                raise ControlError(f"joint {excerpt(body)}: its DOFs are not contiguous rotations")
            joints.append((body, slots, slots.body_id, _flat(slots.dofs, 6, 3).reshape(-1, 3)))
        return joints

    def _child_in_heading(self, body: str, slots: JointSlots, value: np.ndarray) -> list[float]:
        """The child's wanted orientation in the heading frame, from its joint target: the
        rest orientation times each axis's rotation (rotation.quat_multiply and
        quat_from_axis_angle, the same operations in Python floats)."""
        constants = self._child_constants.get(body)
        if constants is None:
            description = self._bodies[body]
            rest = tuple(np.asarray(description.quat, dtype=float).tolist())
            joint = description.joint
            assert joint is not None  # a body of index.joints: not the root, so it has a joint
            axes = []
            for axis in joint.axes:
                x, y, z = (float(v) for v in axis)
                axes.append((x, y, z, math.sqrt(x * x + y * y + z * z)))
            constants = self._child_constants[body] = (rest, axes)
        quat, axes = constants
        if slots.type == "ball":
            return list(quat_product(quat, value.tolist()))
        for (x, y, z, norm), angle in zip(axes, value.tolist(), strict=True):
            quat = quat_product(quat, quat_from_axis_floats(x, y, z, norm, angle))
        return list(quat)

    def _update_support(self, sim: Simulation, t: ControlTargets) -> None:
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
            self._hip_share = list(hip_shares)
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

    # -- 1200 Hz: the kernel ------------------------------------------------------------
    def before_step(self, sim: Simulation) -> None:
        """PD + gravity compensation + balance + effectors + root torque, into qfrc_applied:
        one call of the compiled step (step_kernel.py), which reads MjData's memory."""
        control_step(self._memory, self._plan, self._params, self._work)

    # -- state and read-outs ------------------------------------------------------------------
    @property
    def balance_force(self) -> np.ndarray:
        """The virtual COM force of the last step (N, world; zero z)."""
        nv = self.model.nv
        return self._work[2 * nv + 1:2 * nv + 4].copy()

    def get_state(self) -> dict:
        """What the controller carries from tick to tick, for Simulation.snapshot()."""
        nv = self.model.nv
        return {
            # the two integral arrays are replaced, never changed in place: no copies needed
            "integral": self._com_error_integral,
            "integral_accel": self._integral_accel,
            "abs_tau_sum": self._work[nv:2 * nv].copy(),
            "steps": int(self._work[2 * nv]),
            "last_tracking_torque": self.last_tracking_torque,
        }

    def set_state(self, state: dict) -> None:
        nv = self.model.nv
        self._com_error_integral = state["integral"].copy()
        self._integral_accel = state["integral_accel"].copy()
        self._p_balance[step_kernel.B_INTEGRAL_X:step_kernel.B_INTEGRAL_Y + 1] = \
            self._integral_accel
        self._work[nv:2 * nv] = state["abs_tau_sum"]
        self._work[2 * nv] = state["steps"]
        self.last_tracking_torque = state["last_tracking_torque"]

    def com_target(self) -> np.ndarray:
        return self._com_target.copy()

    @property
    def joint_targets(self) -> np.ndarray:
        """The qpos-shaped targets the PD tracks this tick (the root's: its orientation), as a
        read-only view: tests compare them with what the targets ask for, bit for bit."""
        return _read_only(self._qtarget)

    @property
    def dof_kp(self) -> np.ndarray:
        """Each DOF's PD stiffness this tick, stiffness multipliers applied (read-only)."""
        return _read_only(self._kp)

    @property
    def dof_kd(self) -> np.ndarray:
        """Each DOF's PD damping this tick, stiffness multipliers applied (read-only)."""
        return _read_only(self._kd)

    @property
    def tracking_torque(self) -> float:
        """Sum of |tracking torque| over the joints, mean over the steps of the current tick
        (the last complete tick's value before any step of this one has run)."""
        nv = self.model.nv
        steps = self._work[2 * nv]
        if steps:
            return float(self._work[nv:2 * nv].sum()) / float(steps)
        return self.last_tracking_torque


def _read_only(array: np.ndarray) -> np.ndarray:
    """A view of `array` that cannot be written through (dm_control's read-only accessors)."""
    view = array.view()
    view.flags.writeable = False
    return view


_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


_OFFSET_ONLY = object()  # the value of a joint target cached from an offset alone
_NUMBER_TYPES = frozenset((float, int, bool, np.float64))  # immutable numbers


class _JointTarget:
    """A joint's target from its pose value and offset (compared by identity)."""

    __slots__ = ("value", "offset", "target", "qpos", "child")

    def __init__(self, value: object, offset: object, target: np.ndarray,
                 qpos: np.ndarray) -> None:
        self.value, self.offset, self.target, self.qpos = value, offset, target, qpos
        self.child: list | None = None  # _child_in_heading's floats, when first needed


def _frozen(value: object) -> bool:
    """Whether a target is numbers that cannot change in place (safe to compare later)."""
    if type(value) is tuple:
        return _NUMBER_TYPES.issuperset(map(type, value))
    return value is None or type(value) in _NUMBER_TYPES


def _same_numbers(cached: Any, value: Any) -> bool:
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
    the step kernel reads (and writes qfrc_applied) through one argument. It is only ever
    indexed inside the arrays (the plan's indices come from the model), so it is safe whatever
    their layout (MuJoCo keeps MjData's arrays in one buffer: the span is a few kB); like
    every view the controller keeps, it is valid while the MjData lives."""
    addresses = [array.ctypes.data for array in arrays]
    if any(array.dtype != np.float64 or not array.flags.c_contiguous for array in arrays):
        raise ControlError("MjData arrays must be contiguous float64")
    base = min(addresses)
    end = max(address + array.nbytes for address, array in zip(addresses, arrays, strict=True))
    if any((address - base) % 8 for address in addresses):
        raise ControlError("MjData arrays are not 8-byte aligned to each other")
    span = (ctypes.c_double * ((end - base) // 8)).from_address(base)
    return np.ctypeslib.as_array(span), [(address - base) // 8 for address in addresses]


_SCALAR_TARGETS = ("stiffness", "stance_ankle_stiffness", "toe_heel_ratio",
                   "stance_swing_ratio")


def _check_finite(t: ControlTargets) -> None:
    """The tick's scalar parameters are finite numbers: a NaN would pass every comparison and
    surface only as a diverged simulation somewhere else."""
    numbers = [getattr(t, name) for name in _SCALAR_TARGETS]
    try:
        numbers.extend(t.desired_com_velocity)
        if all(map(math.isfinite, numbers)) and len(t.desired_com_velocity) == 2:
            return
    except TypeError:
        pass  # named below
    for name in (*_SCALAR_TARGETS, "desired_com_velocity"):
        value = getattr(t, name)
        parts = value if name == "desired_com_velocity" else (value,)
        try:
            good = all(map(math.isfinite, parts)) and (
                name != "desired_com_velocity" or len(parts) == 2)
        except TypeError:
            good = False
        if not good:
            raise ControlError(f"{name} must be finite number(s), got {excerpt(value)}")


def _length(body: str, vector: np.ndarray) -> float:
    """The angle of a rotation vector; one too long for a float angle is a ControlError naming
    the joint (its squares may overflow while its length does not)."""
    with np.errstate(over="ignore"):
        angle = math.sqrt(float(vector @ vector))
    if not math.isfinite(angle):
        angle = math.hypot(*(float(v) for v in vector))
        if not math.isfinite(angle):
            raise ControlError(f"joint {excerpt(body)}: rotation vector "
                               f"{excerpt(vector.tolist())} is too long")
    return angle


def _flat(rows: np.ndarray, width: int, take: int) -> np.ndarray:
    """Flat indices of the first `take` columns of `rows` in a (n, width) array."""
    rows = np.asarray(rows, dtype=int)
    return (rows[:, None] * width + np.arange(take)[None, :]).reshape(-1)


def _angles(body: str, slots: JointSlots, value: object, offset: object) -> np.ndarray:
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
            f"joint {excerpt(body)} ({slots.type}) takes {len(slots.qpos)} finite angle(s), "
            f"got {angles.tolist()}"
        )
    return angles


def _ball_target(body: str, value: object, offset: object) -> np.ndarray:
    value = np.asarray(value, dtype=float)
    if not np.isfinite(value).all():
        raise ControlError(f"joint {excerpt(body)}: target {value.tolist()} is not finite")
    if value.shape == (4,):
        norm = math.sqrt(float(value @ value))
        if not norm > 1e-9:
            raise ControlError(f"joint {excerpt(body)}: zero quaternion target")
        quat = value / norm
    elif value.shape == (3,):
        quat = quat_from_axis_angle(value, _length(body, value))
    else:
        raise ControlError(
            f"ball joint {excerpt(body)} takes a rotation vector (3) or quaternion (4), got {value}"
        )
    if offset is not None:
        offset = np.asarray(offset, dtype=float)
        if offset.shape != (3,):
            raise ControlError(f"ball joint {excerpt(body)} offset must be a rotation vector (3)")
        quat = quat_multiply(quat, quat_from_axis_angle(offset, _length(body, offset)))
    return quat


def _effector_values(name: str, effector: EffectorTarget) -> tuple[float, ...]:
    """An effector's step constants (step_kernel.EFFECTOR_WIDTH floats), checked."""
    values = []
    for what, value, size in (("target", effector.target, 3), ("point", effector.point, 3),
                              ("kp", effector.kp, 1), ("kd", effector.kd, 1),
                              ("max_force", effector.max_force, 1)):
        numbers = np.atleast_1d(np.asarray(value, dtype=float)).tolist()
        if len(numbers) != size or not all(map(math.isfinite, numbers)):
            raise ControlError(f"effector {excerpt(name)} ({effector.body}): {what} must be "
                               f"{size} finite number(s), got {excerpt(value)}")
        values.extend(numbers)
    return tuple(values)


def _side_of(name: str) -> str:
    lowered = name.lower()
    if lowered.startswith("left") or lowered.startswith("l_"):
        return "left"
    if lowered.startswith("right") or lowered.startswith("r_"):
        return "right"
    return name
