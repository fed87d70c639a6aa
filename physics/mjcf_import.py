"""Import a third-party MJCF humanoid as a `Character`, with a report of what did not fit.

The file is compiled by MuJoCo itself (`mujoco.MjModel`), so masses, inertias, body frames and
`fromto` geoms are read exactly as MuJoCo would simulate them. Everything the Character cannot
hold is listed in `ImportResult.report`, one `ImportNote` per element: nothing is dropped
silently, so a user can judge whether the imported character still behaves like the original.

Mapping rules:

* Root: among the top-level bodies with a free joint, the one with the largest subtree; without
  free joints, the first top-level body. Other bodies of the world are reported and dropped.
* Joints, by the joints of each body: 1 hinge -> "hinge"; 2 hinges -> "universal" (MuJoCo's
  order, the first nearer the parent); 3 hinges -> "ball" with one swing cone of the largest
  |range|; a MuJoCo ball -> "ball"; other mixes are approximated by a ball and reported. Slide
  joints (and free joints below the root) cannot be represented and raise ModelError. A body
  without joints is welded to its parent in MuJoCo, and the Character has no fixed joint, so it
  is merged into its parent with the exact combined mass, centre of mass and inertia.
* Geoms: box, capsule and sphere are exact; a cylinder becomes a capsule of the same radius and
  length; ellipsoids and meshes become their bounding box; planes, height fields and SDFs are
  dropped; visual-only geoms (contype = conaffinity = 0) are dropped.
* Torque limit per DOF: from the actuators on the joint, |gear| times the largest force the
  actuator can produce (its forcerange, else gain * max |ctrlrange|), capped by the joint's
  actuatorfrcrange. Joints without a bounded actuator get `default_torque_limit`.
* Default tracking gains, from the torque limit and the inertia I the joint moves (the largest
  diagonal entry of MuJoCo's joint-space inertia over the joint's DOFs at the model pose, armature
  included: the composite inertia of everything below the joint in the tree):
  kp = max(torque_limit / 0.5 rad, I * (10 rad/s)^2), clamped to [5, 2000] N m/rad, so the PD
  torque saturates at a half-radian error unless the load is so heavy that the servo would be
  slower than 10 rad/s (1.6 Hz, about the rate at which gait trajectories change; such joints are
  reported); kd = 2*sqrt(kp * I), critical damping. The thesis's kd = 2*sqrt(kp) ignores the
  inertia: dm_control's humanoid has joints moving 0.02 to 9 kg m^2, so it leaves feet and arms
  heavily overdamped (their error decays at sqrt(kp)/2 rad/s, 0.3 s per e-fold at kp 40) and heavy
  subtrees underdamped. Passive stiffness and damping are dropped (reported): the tracking
  controller replaces passive springs. Armature is kept.
* Feet: bodies whose names contain "foot" or "toe".
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import cast

import mujoco
import numpy as np

from .character import Body, Character, Geom, Joint, Quat, Vec3
from .errors import ModelError
from .mjcf_build import WorldOptions, build_model
from .model_index import ModelIndex
from .rotation import matrix_to_quat, quat_multiply, quat_rotate, quat_to_matrix

DEFAULT_TORQUE_LIMIT = 100.0  # N m per DOF, for joints that no bounded actuator drives
KP_SATURATION_ANGLE = 0.5  # rad: the tracking error at which the default PD torque saturates
KP_MIN = 5.0
KP_MAX = 2000.0
TRACKING_FREQUENCY = 10.0  # rad/s: the slowest natural frequency sqrt(kp / I) of a default servo
FOOT_WORDS = ("foot", "toe")
MIN_MASS = 1e-6  # kg, given to massless bodies (the Character needs a positive mass)
MIN_INERTIA = 1e-9  # kg m^2

DROPPED = "dropped"
APPROXIMATED = "approximated"
CONVERTED = "converted"
INFO = "info"

_HINGE = mujoco.mjtJoint.mjJNT_HINGE
_BALL = mujoco.mjtJoint.mjJNT_BALL
_SLIDE = mujoco.mjtJoint.mjJNT_SLIDE
_FREE = mujoco.mjtJoint.mjJNT_FREE
_G = mujoco.mjtGeom
_EXACT_GEOMS = {_G.mjGEOM_BOX: "box", _G.mjGEOM_CAPSULE: "capsule", _G.mjGEOM_SPHERE: "sphere"}

# What mjcf_build gives every joint and geom (MuJoCo's defaults, and the default WorldOptions
# friction): values equal to these are kept in effect and not worth a note.
_SOLREF = (0.02, 1.0)
_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
_FRICTION = (WorldOptions().friction, 0.005, 0.0001)


@dataclass(frozen=True)
class ImportNote:
    """One element of the MJCF that was dropped, approximated or converted.

    `element` is the MJCF element kind ("body", "joint", "geom", "actuator", "site", "sensor",
    "tendon", "camera", "light", "equality", "pair", "exclude", "keyframe", "option", ...),
    `name` its MJCF name (or "#index" when unnamed), `action` one of "dropped",
    "approximated", "converted" or "info".
    """

    element: str
    name: str
    action: str
    message: str

    def __str__(self) -> str:
        return f"{self.element} '{self.name}' ({self.action}): {self.message}"


@dataclass(frozen=True)
class ImportResult:
    """The imported character, the report of everything that did not map exactly, and the
    original joint names behind each Character joint (body name -> MJCF joint names)."""

    character: Character
    report: tuple[ImportNote, ...]
    joint_map: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def notes_about(self, name: str, element: str | None = None) -> tuple[ImportNote, ...]:
        """The notes on the element `name`, or whose message names it in quotes."""
        return tuple(
            note
            for note in self.report
            if (element is None or note.element == element)
            and (note.name == name or f"'{name}'" in note.message)
        )


def default_kp(torque_limit: float, inertia: float = 0.0) -> float:
    """The default tracking gain: saturates the torque at a 0.5 rad error, unless moving
    `inertia` (kg m^2) needs more for a 10 rad/s servo; within [5, 2000] N m/rad."""
    wanted = max(torque_limit / KP_SATURATION_ANGLE, inertia * TRACKING_FREQUENCY**2)
    return min(max(wanted, KP_MIN), KP_MAX)


def critical_kd(kp: float, inertia: float) -> float:
    """The damping gain that makes a servo of gain kp on `inertia` critically damped."""
    return 2.0 * math.sqrt(kp * inertia)


def joint_inertias(character: Character) -> dict[str, float]:
    """Body name -> the largest joint-space inertia (kg m^2) over its joint's DOFs, at rest.

    The diagonal of MuJoCo's mass matrix: the composite inertia of the joint's subtree about each
    DOF axis plus armature, which does not depend on whether the root is free or fixed.
    """
    model = build_model(character, WorldOptions(fixed_root=True, ground=False))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mass_matrix = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass_matrix)
    diagonal = np.diag(mass_matrix)
    index = ModelIndex(character, model)
    return {name: float(diagonal[slots.dofs].max()) for name, slots in index.joints.items()}


def import_mjcf(
    path_or_xml: str | os.PathLike[str],
    *,
    name: str | None = None,
    default_torque_limit: float = DEFAULT_TORQUE_LIMIT,
) -> ImportResult:
    """Read an MJCF humanoid (a file path, or XML text starting with '<') as a Character.

    Raises ModelError naming the file and MuJoCo's message when it does not load, and naming the
    body or joint when it has no bodies or a joint the Character cannot represent (slide).
    """
    if not default_torque_limit > 0:
        raise ModelError(f"default torque limit must be positive, got {default_torque_limit}")
    model, label = _load(path_or_xml)
    _check_finite(model, label)
    return _Importer(model, label, default_torque_limit).run(name)


# Model arrays MuJoCo compiles a NaN or an infinity into without complaint (the simulation then
# diverges at its first step), by the element kind they describe: the prefix of each array name
_FINITE_FIELDS = {
    "body": ("pos", "quat", "mass", "inertia", "ipos", "iquat"),
    "jnt": ("axis", "pos", "range", "stiffness"),
    "geom": ("size", "pos", "quat", "friction"),
    "dof": ("damping", "armature"),
    "actuator": ("gear", "forcerange"),
}
# ... and joint numbers MuJoCo compiles when negative (an inertia or a damping below zero, which
# the gains derived from them cannot use)
_NON_NEGATIVE_DOF_FIELDS = ("damping", "armature")
_ELEMENT = {"body": "body", "jnt": "joint", "geom": "geom", "dof": "joint", "actuator": "actuator"}
_OBJECT = {"body": mujoco.mjtObj.mjOBJ_BODY, "jnt": mujoco.mjtObj.mjOBJ_JOINT,
           "geom": mujoco.mjtObj.mjOBJ_GEOM, "dof": mujoco.mjtObj.mjOBJ_JOINT,
           "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR}


def _check_finite(model: mujoco.MjModel, label: str) -> None:
    """Refuse NaN or infinity that MuJoCo compiled silently, and a negative joint damping or
    armature, naming the element and attribute."""
    for prefix, attributes in _FINITE_FIELDS.items():
        for attribute in attributes:
            values = np.asarray(getattr(model, f"{prefix}_{attribute}"), dtype=float)
            if values.size == 0:
                continue
            values = values.reshape(len(values), -1)
            bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
            if bad.size == 0:
                continue
            index = int(bad[0])
            owner = int(model.dof_jntid[index]) if prefix == "dof" else index
            name = mujoco.mj_id2name(model, _OBJECT[prefix], owner) or f"#{owner}"
            raise ModelError(f"{label}: {_ELEMENT[prefix]} '{name}' has a non-finite "
                             f"{attribute} {_fmt(values[index])}")
    for attribute in _NON_NEGATIVE_DOF_FIELDS:
        values = np.asarray(getattr(model, f"dof_{attribute}"), dtype=float)
        negative = np.flatnonzero(values < 0.0)
        if negative.size:
            index = int(negative[0])
            owner = int(model.dof_jntid[index])
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, owner) or f"#{owner}"
            raise ModelError(f"{label}: joint '{name}' has a negative {attribute} "
                             f"{values[index]:g}")


def _load(path_or_xml: str | os.PathLike[str]) -> tuple[mujoco.MjModel, str]:
    is_text = isinstance(path_or_xml, str) and path_or_xml.lstrip().startswith("<")
    if is_text:
        label = "MJCF string"
        try:
            return mujoco.MjModel.from_xml_string(path_or_xml), label
        except (ValueError, mujoco.FatalError) as error:  # MuJoCo's parser message
            raise ModelError(f"MuJoCo could not load the {label}: {error}") from error
    path = Path(path_or_xml)
    if not path.is_file():
        raise ModelError(f"MJCF file '{path}' does not exist or is not a file")
    try:  # MuJoCo keeps names as bytes and fails to decode them only when asked later
        path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as error:
        raise ModelError(f"MJCF file '{path}': not UTF-8 text (byte offset {error.start})") \
            from None
    except OSError as error:
        raise ModelError(f"MJCF file '{path}' cannot be read ({error.strerror or error})") \
            from None
    try:
        return mujoco.MjModel.from_xml_path(str(path)), str(path)
    except (ValueError, mujoco.FatalError) as error:
        raise ModelError(f"MuJoCo could not load MJCF file '{path}': {error}") from error


def _v(values: Iterable[float]) -> tuple[float, ...]:
    return tuple(float(x) for x in values)


def _v3(values: Iterable[float]) -> Vec3:
    """`_v` of three numbers (a position, axis, size or inertia)."""
    return cast(Vec3, _v(values))


def _v4(values: Iterable[float]) -> Quat:
    """`_v` of a quaternion."""
    return cast(Quat, _v(values))


def _fmt(values: Iterable[float]) -> str:
    return "(" + ", ".join(f"{float(x):.6g}" for x in values) + ")"


def _deg(radians: float) -> str:
    return f"{math.degrees(radians):.4g} deg"


@dataclass
class _Pose:
    """A frame relative to the kept ('host') body a welded body was merged into."""

    host: int
    pos: np.ndarray
    quat: np.ndarray

    def compose(self, pos: np.ndarray | Sequence[float],
                quat: np.ndarray | Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        return self.pos + quat_rotate(self.quat, pos), quat_multiply(self.quat, quat)


class _Importer:
    def __init__(self, model: mujoco.MjModel, label: str, default_torque_limit: float) -> None:
        self.m = model
        self.label = label
        self.default_torque_limit = default_torque_limit
        self.notes: list[ImportNote] = []
        self.torque_by_joint: dict[int, float] = {}
        self.model_name = "imported"

    # -- helpers -----------------------------------------------------------------------------

    def note(self, element: str, name: str, action: str, message: str) -> None:
        self.notes.append(ImportNote(element, name, action, message))

    def name(self, obj: mujoco.mjtObj, index: int) -> str:
        return mujoco.mj_id2name(self.m, obj, index) or f"#{index}"

    def body_name(self, body: int) -> str:
        return self.name(mujoco.mjtObj.mjOBJ_BODY, body)

    def joint_name(self, joint: int) -> str:
        return self.name(mujoco.mjtObj.mjOBJ_JOINT, joint)

    def geom_name(self, geom: int) -> str:
        name = mujoco.mj_id2name(self.m, mujoco.mjtObj.mjOBJ_GEOM, geom)
        return name or f"#{geom} of body '{self.body_name(int(self.m.geom_bodyid[geom]))}'"

    def joints_of(self, body: int) -> list[int]:
        start = int(self.m.body_jntadr[body])
        return list(range(start, start + int(self.m.body_jntnum[body]))) if start >= 0 else []

    def geoms_of(self, body: int) -> list[int]:
        start = int(self.m.body_geomadr[body])
        return list(range(start, start + int(self.m.body_geomnum[body]))) if start >= 0 else []

    def subtree(self, root: int) -> list[int]:
        """`root` and its descendants in MuJoCo's order (every parent before its children)."""
        inside = {root}
        for body in range(root + 1, self.m.nbody):
            if int(self.m.body_parentid[body]) in inside:
                inside.add(body)
        return sorted(inside)

    # -- the import --------------------------------------------------------------------------

    def run(self, name: str | None) -> ImportResult:
        m = self.m
        if m.nbody < 2:
            raise ModelError(f"{self.label} has no bodies under <worldbody>")
        model_name = name or m.names[: m.names.index(b"\0")].decode() or "imported"
        self.model_name = model_name
        root = self.choose_root()
        tree = self.subtree(root)
        self.report_model(model_name)
        self.report_outside(root, set(tree))
        self.torque_by_joint = self.actuator_torques(set(tree))

        poses: dict[int, _Pose] = {}
        kept: list[int] = []
        parts: dict[int, list[tuple[float, np.ndarray, np.ndarray]]] = {}
        geoms: dict[int, list[Geom]] = {}
        joints: dict[int, Joint] = {}
        joint_map: dict[str, tuple[str, ...]] = {}
        for body in tree:
            welded = body != root and not self.joints_of(body)
            if welded:
                parent_pose = poses[int(m.body_parentid[body])]
                pos, quat = parent_pose.compose(m.body_pos[body], m.body_quat[body])
                poses[body] = _Pose(parent_pose.host, pos, quat)
                self.note_merge(body, parent_pose.host)
            else:
                poses[body] = _Pose(body, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
                kept.append(body)
                parts[body] = []
                geoms[body] = []
                if body == root:
                    self.note_root(body)
                else:
                    joints[body] = self.joint(body)
                    joint_map[self.body_name(body)] = tuple(
                        self.joint_name(j) for j in self.joints_of(body)
                    )
            pose = poses[body]
            parts[pose.host].append(self.mass_part(body, pose))
            for geom in self.geoms_of(body):
                converted = self.geom(geom, pose)
                if converted is not None:
                    geoms[pose.host].append(converted)

        bodies = []
        for body in kept:
            bodies.append(self.make_body(body, root, poses, parts[body], geoms[body], joints))
        self.note_feet(bodies)
        self.report_geoms_collide(poses)
        self.report_elements()
        try:
            draft = Character(name=model_name, bodies=tuple(bodies))
            tuned = self.tune_gains(draft, joint_map)
        except ModelError as error:
            raise ModelError(f"{self.label}: {error}") from error
        notes = tuple(self.notes)
        character = replace(
            draft,
            bodies=tuned,
            source=f"MJCF: {self.label}",
            notes=(
                f"imported from {self.label} with {len(notes)} report notes",
                *(f"{body} <- {', '.join(js)}" for body, js in joint_map.items()),
            ),
        )
        return ImportResult(character=character, report=notes, joint_map=joint_map)

    def tune_gains(
        self, character: Character, joint_map: dict[str, tuple[str, ...]]
    ) -> tuple[Body, ...]:
        """The bodies with kp and kd from their torque limit and the inertia their joint moves."""
        inertias = joint_inertias(character)
        bodies = [character.root]
        for body in character.bodies[1:]:
            joint, inertia = body.joint, inertias[body.name]
            assert joint is not None  # a non-root body has a joint (character.validate)
            kp = default_kp(joint.torque_limit, inertia)
            if kp > default_kp(joint.torque_limit) * (1 + 1e-9):
                self.note(
                    "joint", joint_map[body.name][0], INFO,
                    f"kp of body '{body.name}' raised to {kp:.4g} N m/rad (from "
                    f"{default_kp(joint.torque_limit):.4g}) to move {inertia:.4g} kg m^2 at "
                    f"{TRACKING_FREQUENCY:g} rad/s: its PD torque saturates at "
                    f"{_deg(joint.torque_limit / kp)} of error, not 28.65 deg",
                )
            joint = replace(joint, kp=kp, kd=critical_kd(kp, inertia))
            bodies.append(replace(body, joint=joint))
        return tuple(bodies)

    def choose_root(self) -> int:
        m = self.m
        top = [b for b in range(1, m.nbody) if int(m.body_parentid[b]) == 0]
        candidates = [b for b in top if int(m.body_mocapid[b]) < 0] or top
        free = [
            b for b in candidates if any(int(m.jnt_type[j]) == _FREE for j in self.joints_of(b))
        ]
        if free:
            return max(free, key=lambda b: (len(self.subtree(b)), -b))
        return candidates[0]

    def make_body(
        self,
        body: int,
        root: int,
        poses: dict[int, _Pose],
        parts: list[tuple[float, np.ndarray, np.ndarray]],
        geoms: list[Geom],
        joints: dict[int, Joint],
    ) -> Body:
        m = self.m
        name = self.body_name(body)
        if len(parts) == 1:  # not merged: MuJoCo's compiled values, exactly
            mass = float(m.body_mass[body])
            com, inertia = _v(m.body_ipos[body]), _v(m.body_inertia[body])
            iquat = _v(m.body_iquat[body])
        else:
            mass, com, inertia, iquat = _combine(parts)
        fixes = []
        if not mass > 0:
            fixes.append(f"massless body given {MIN_MASS:g} kg")
            mass = MIN_MASS
        if any(not i > 0 for i in inertia):
            fixes.append(f"inertia {_fmt(inertia)} raised to at least {MIN_INERTIA:g} kg m^2")
            inertia = tuple(max(i, MIN_INERTIA) for i in inertia)
        if fixes:
            self.note("body", name, APPROXIMATED,
                      "; ".join(fixes) + " (a Character body needs a positive mass and inertia)")
        if body == root:
            parent, pos, quat = None, m.body_pos[body], m.body_quat[body]
        else:
            parent_pose = poses[int(m.body_parentid[body])]
            parent = self.body_name(parent_pose.host)
            pos, quat = parent_pose.compose(m.body_pos[body], m.body_quat[body])
        return Body(
            name=name,
            parent=parent,
            pos=_v3(pos),
            quat=_v4(quat),
            mass=mass,
            inertia=_v3(inertia),
            com=_v3(com),
            inertia_quat=_v4(iquat),
            joint=joints.get(body),
            geoms=tuple(geoms),
            is_foot=any(word in name.lower() for word in FOOT_WORDS),
        )

    def mass_part(self, body: int, pose: _Pose) -> tuple[float, np.ndarray, np.ndarray]:
        """Mass, centre of mass and inertia tensor of `body`, in its host body's frame."""
        m = self.m
        com = pose.pos + quat_rotate(pose.quat, m.body_ipos[body])
        axes = quat_to_matrix(quat_multiply(pose.quat, m.body_iquat[body]))
        tensor = axes @ np.diag(m.body_inertia[body]) @ axes.T
        return float(m.body_mass[body]), com, tensor

    # -- model-level and outside notes ---------------------------------------------------------

    def report_model(self, model_name: str) -> None:
        m = self.m
        opt = m.opt
        extras = []
        if not np.allclose(opt.gravity, (0.0, 0.0, -9.81)):
            extras.append(f"gravity {_fmt(opt.gravity)}")
        for attr in ("density", "viscosity"):
            if getattr(opt, attr):
                extras.append(f"{attr} {getattr(opt, attr):g}")
        if np.any(opt.wind):
            extras.append(f"wind {_fmt(opt.wind)}")
        if opt.disableflags or opt.enableflags:
            extras.append(f"disableflags {opt.disableflags}, enableflags {opt.enableflags}")
        integrator = mujoco.mjtIntegrator(int(opt.integrator)).name.removeprefix("mjINT_").lower()
        self.note(
            "option", model_name, DROPPED,
            f"timestep {opt.timestep:g} s, integrator {integrator}"
            + "".join(f", {e}" for e in extras)
            + " not imported: WorldOptions sets the physics rate, gravity and friction",
        )
        self.note(
            "model", model_name, DROPPED,
            "visual, statistic and compiler settings are render/compile settings, not imported",
        )

    def report_outside(self, root: int, tree: set[int]) -> None:
        m = self.m
        root_name = self.body_name(root)
        for geom in self.geoms_of(0):
            kind = mujoco.mjtGeom(int(m.geom_type[geom])).name.removeprefix("mjGEOM_").lower()
            self.note(
                "geom", self.geom_name(geom), DROPPED,
                f"{kind} geom of the world body, not part of the character "
                "(mjcf_build adds its own ground)",
            )
        for body in range(1, m.nbody):
            if body in tree:
                continue
            parts = []
            if int(m.body_mocapid[body]) >= 0:
                parts.append("mocap body")
            joints = [self.joint_name(j) for j in self.joints_of(body)]
            geoms = [self.geom_name(g) for g in self.geoms_of(body)]
            if joints:
                parts.append("joints " + ", ".join(joints))
            if geoms:
                parts.append("geoms " + ", ".join(geoms))
            detail = f" ({'; '.join(parts)})" if parts else ""
            self.note(
                "body", self.body_name(body), DROPPED,
                f"not part of the character tree rooted at '{root_name}'{detail}",
            )

    def note_root(self, body: int) -> None:
        m = self.m
        joints = self.joints_of(body)
        name = self.body_name(body)
        if not joints:
            self.note(
                "body", name, INFO,
                "the root has no joint: the original is welded to the world; build with "
                "WorldOptions(fixed_root=True) to keep that",
            )
            return
        for joint in joints:
            kind = int(m.jnt_type[joint])
            if kind == _FREE:
                passive = self.passive(joint)
                if passive:
                    self.note("joint", self.joint_name(joint), DROPPED,
                              f"root free joint: {', '.join(passive)} not kept")
                continue
            type_name = mujoco.mjtJoint(kind).name.removeprefix("mjJNT_").lower()
            self.note(
                "joint", self.joint_name(joint), APPROXIMATED,
                f"{type_name} joint of the root body '{name}' dropped: the root is free "
                "(or fixed with WorldOptions(fixed_root=True))",
            )

    def note_merge(self, body: int, host: int) -> None:
        name = self.body_name(body)
        message = (
            f"has no joint (welded to its parent in MuJoCo): merged into '{self.body_name(host)}' "
            "with the exact combined mass, centre of mass and inertia; its geoms moved along"
        )
        if any(word in name.lower() for word in FOOT_WORDS):
            message += "; it is not a separate foot any more"
        self.note("body", name, CONVERTED, message)

    def note_feet(self, bodies: Sequence[Body]) -> None:
        feet = [body.name for body in bodies if body.is_foot]
        if feet:
            for foot in feet:
                self.note("body", foot, INFO,
                          "taken as a foot (its name contains 'foot' or 'toe')")
        else:
            self.note(
                "model", self.model_name, INFO,
                "no body name contains 'foot' or 'toe': the character has no feet",
            )

    def report_geoms_collide(self, poses: dict[int, _Pose]) -> None:
        """One note when the original let two of the character's geoms touch each other."""
        m = self.m
        filter_parent = not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT
        weld = m.body_weldid
        geoms = [g for body in poses for g in self.geoms_of(body)
                 if m.geom_contype[g] or m.geom_conaffinity[g]]
        for index, a in enumerate(geoms):
            for b in geoms[index + 1:]:
                wa, wb = int(weld[m.geom_bodyid[a]]), int(weld[m.geom_bodyid[b]])
                if wa == wb:
                    continue  # MuJoCo never collides geoms of one rigid body
                if filter_parent and (
                    wb == int(weld[m.body_parentid[wa]]) or wa == int(weld[m.body_parentid[wb]])
                ):
                    continue  # parent and child: filtered by MuJoCo too
                if (m.geom_contype[a] & m.geom_conaffinity[b]) or (
                    m.geom_contype[b] & m.geom_conaffinity[a]
                ):
                    self.note(
                        "model", self.model_name, APPROXIMATED,
                        f"geoms of the character could collide with each other (e.g. "
                        f"'{self.geom_name(a)}' and '{self.geom_name(b)}'); mjcf_build lets "
                        "them touch only the ground",
                    )
                    return

    def report_elements(self) -> None:
        """Sites, sensors, cameras, lights, tendons, constraints and assets: one note each."""
        m = self.m
        obj = mujoco.mjtObj
        for site in range(m.nsite):
            body = self.body_name(int(m.site_bodyid[site]))
            self.note("site", self.name(obj.mjOBJ_SITE, site), DROPPED,
                      f"site of body '{body}' not imported (a Character has no sites)")
        for sensor in range(m.nsensor):
            kind = mujoco.mjtSensor(int(m.sensor_type[sensor])).name.removeprefix("mjSENS_")
            self.note("sensor", self.name(obj.mjOBJ_SENSOR, sensor), DROPPED,
                      f"{kind.lower()} sensor not imported: MotionNet reads the simulation state")
        for camera in range(m.ncam):
            body = self.body_name(int(m.cam_bodyid[camera]))
            self.note("camera", self.name(obj.mjOBJ_CAMERA, camera), DROPPED,
                      f"camera of body '{body}' not imported (Blender provides the views)")
        for light in range(m.nlight):
            body = self.body_name(int(m.light_bodyid[light]))
            self.note("light", self.name(obj.mjOBJ_LIGHT, light), DROPPED,
                      f"light of body '{body}' not imported (Blender provides the lighting)")
        for tendon in range(m.ntendon):
            self.note("tendon", self.name(obj.mjOBJ_TENDON, tendon), DROPPED,
                      "tendon not imported: a Character has no tendons")
        for eq in range(m.neq):
            kind = mujoco.mjtEq(int(m.eq_type[eq])).name.removeprefix("mjEQ_").lower()
            self.note("equality", self.name(obj.mjOBJ_EQUALITY, eq), DROPPED,
                      f"{kind} equality constraint not imported")
        for pair in range(m.npair):
            self.note("pair", self.name(obj.mjOBJ_PAIR, pair), DROPPED,
                      "explicit contact pair not imported: character geoms touch only the ground")
        for exclude in range(m.nexclude):
            self.note("exclude", self.name(obj.mjOBJ_EXCLUDE, exclude), DROPPED,
                      "contact exclude not imported (character geoms never touch each other)")
        for key in range(m.nkey):
            self.note("keyframe", self.name(obj.mjOBJ_KEY, key), DROPPED,
                      "keyframe not imported")
        assets = (
            ("mesh", obj.mjOBJ_MESH, m.nmesh, "mesh asset not imported; its geoms are reported"),
            ("hfield", obj.mjOBJ_HFIELD, m.nhfield, "height field not imported"),
            ("texture", obj.mjOBJ_TEXTURE, m.ntex, "display asset not imported"),
            ("material", obj.mjOBJ_MATERIAL, m.nmat, "display asset not imported"),
            ("skin", obj.mjOBJ_SKIN, m.nskin, "skin not imported"),
            ("flex", obj.mjOBJ_FLEX, m.nflex, "flexible body not imported"),
            ("plugin", obj.mjOBJ_PLUGIN, m.nplugin, "plugin instance not imported"),
            ("numeric", obj.mjOBJ_NUMERIC, m.nnumeric, "custom numeric not imported"),
            ("text", obj.mjOBJ_TEXT, m.ntext, "custom text not imported"),
            ("tuple", obj.mjOBJ_TUPLE, m.ntuple, "custom tuple not imported"),
        )
        for element, kind, count, message in assets:
            for index in range(count):
                self.note(element, self.name(kind, index), DROPPED, message)

    # -- actuators -----------------------------------------------------------------------------

    def actuator_torques(self, tree: set[int]) -> dict[int, float]:
        """Joint id -> the largest torque its actuators produce; one note per actuator."""
        m = self.m
        torques: dict[int, float] = {}
        for act in range(m.nu):
            name = self.name(mujoco.mjtObj.mjOBJ_ACTUATOR, act)
            trn = int(m.actuator_trntype[act])
            joint = int(m.actuator_trnid[act, 0])
            if trn not in (mujoco.mjtTrn.mjTRN_JOINT, mujoco.mjtTrn.mjTRN_JOINTINPARENT):
                kind = mujoco.mjtTrn(trn).name.removeprefix("mjTRN_").lower()
                self.note("actuator", name, DROPPED,
                          f"{kind} transmission cannot become a joint torque limit")
                continue
            jname = self.joint_name(joint)
            body = int(m.jnt_bodyid[joint])
            if body not in tree:
                self.note("actuator", name, DROPPED,
                          f"drives joint '{jname}' of a body outside the character")
                continue
            if body == min(tree):
                self.note("actuator", name, DROPPED,
                          f"drives the root's joint '{jname}': the Character's root is unactuated")
                continue
            force, how = self.actuator_force(act)
            if force is None:
                self.note("actuator", name, DROPPED,
                          f"on joint '{jname}' is unbounded ({how}): not a torque limit")
                continue
            gear = m.actuator_gear[act]
            scale = abs(float(gear[0])) if int(m.jnt_type[joint]) == _HINGE else float(
                np.linalg.norm(gear[:3]))
            torque = scale * force
            if int(m.jnt_type[joint]) == _HINGE:
                torques[joint] = torques.get(joint, 0.0) + torque  # motors on a hinge add
            else:  # a ball's motors act about different axes: each bounds its own axis
                torques[joint] = max(torques.get(joint, 0.0), torque)
            self.note(
                "actuator", name, APPROXIMATED if how.startswith("servo") else CONVERTED,
                f"converted to torque limit {torque:.6g} N m of joint '{jname}' "
                f"(|gear| {scale:g} x {how} {force:g})",
            )
        return torques

    def actuator_force(self, act: int) -> tuple[float | None, str]:
        """The largest |actuator force| and what bounds it, or None and why it is unbounded."""
        m = self.m
        if m.actuator_forcelimited[act]:
            return float(np.max(np.abs(m.actuator_forcerange[act]))), "max |forcerange|"
        dyn = int(m.actuator_dyntype[act])
        if dyn != mujoco.mjtDyn.mjDYN_NONE and m.actuator_actlimited[act]:
            low, high = (float(x) for x in m.actuator_actrange[act])
            source = "actrange"
        elif m.actuator_ctrllimited[act]:
            low, high = (float(x) for x in m.actuator_ctrlrange[act])
            source = "ctrlrange"
        else:
            return None, "no ctrlrange or forcerange"
        gain = abs(float(m.actuator_gainprm[act, 0]))
        if int(m.actuator_gaintype[act]) != mujoco.mjtGain.mjGAIN_FIXED:
            return None, "non-fixed gain without forcerange"
        bias = int(m.actuator_biastype[act])
        if bias == mujoco.mjtBias.mjBIAS_NONE:
            return gain * max(abs(low), abs(high)), f"gain {gain:g} x max |{source}|"
        if bias == mujoco.mjtBias.mjBIAS_AFFINE:  # a servo: kp * (ctrl - q) peaks near the span
            return gain * (high - low), f"servo: kp {gain:g} x {source} span"
        return None, "muscle bias without forcerange"

    # -- joints --------------------------------------------------------------------------------

    def joint(self, body: int) -> Joint:
        m = self.m
        bname = self.body_name(body)
        ids = self.joints_of(body)
        names = [self.joint_name(j) for j in ids]
        types = [int(m.jnt_type[j]) for j in ids]
        for jname, jtype in zip(names, types, strict=True):
            if jtype == _SLIDE:
                raise ModelError(
                    f"{self.label}: joint '{jname}' of body '{bname}' is a slide joint, which "
                    "a Character cannot represent (only hinge, universal and ball joints)"
                )
            if jtype == _FREE:
                raise ModelError(
                    f"{self.label}: joint '{jname}' of body '{bname}' is a free joint below "
                    "the root, which a Character cannot represent"
                )
        anchor = m.jnt_pos[ids[0]]
        for joint, jname in zip(ids[1:], names[1:], strict=True):
            offset = m.jnt_pos[joint] - anchor
            if np.linalg.norm(offset) > 1e-12:
                self.note(
                    "joint", jname, APPROXIMATED,
                    f"anchor {_fmt(m.jnt_pos[joint])} differs from '{names[0]}' anchor "
                    f"{_fmt(anchor)} by {_fmt(offset)} ({np.linalg.norm(offset):.4g} m): "
                    f"the joint of body '{bname}' uses the first anchor",
                )
        for joint in ids:
            passive = self.passive(joint)
            if passive:
                self.note(
                    "joint", self.joint_name(joint), DROPPED,
                    f"{', '.join(passive)} not kept: the tracking controller replaces "
                    "passive springs and damping",
                )

        hinge_only = all(kind == _HINGE for kind in types)
        axes: tuple[Vec3, ...]
        if hinge_only and len(ids) == 1:
            kind, axes, limits = "hinge", (_v3(m.jnt_axis[ids[0]]),), self.hinge_limits(ids)
        elif hinge_only and len(ids) == 2:
            kind = "universal"
            axes = tuple(_v3(m.jnt_axis[j]) for j in ids)
            limits = self.hinge_limits(ids)
        else:
            kind, axes, limits = "ball", (), self.ball_limits(bname, ids, names, types)

        torque = self.joint_torque(bname, ids, names)
        armatures = sorted({float(m.dof_armature[m.jnt_dofadr[j]]) for j in ids})
        armature = armatures[-1]
        if len(armatures) > 1:
            self.note(
                "joint", names[0], APPROXIMATED,
                f"armatures {', '.join(f'{a:g}' for a in armatures)} of the joints of body "
                f"'{bname}' became one armature {armature:g}",
            )
        return Joint(
            type=kind,
            axes=axes,
            anchor=_v3(anchor),
            limits=limits,
            torque_limit=torque,
            kp=default_kp(torque),  # provisional: tune_gains sets kp and kd from the inertia
            kd=None,
            armature=armature,
        )

    def passive(self, joint: int) -> list[str]:
        """What a joint has that the Character drops: springs, damping, friction, soft limits."""
        m = self.m
        dof = int(m.jnt_dofadr[joint])
        out = []
        stiffness = float(m.jnt_stiffness[joint])
        if stiffness:
            spring = m.qpos_spring[m.jnt_qposadr[joint]]
            out.append(f"stiffness {stiffness:g} (springref {float(spring):g})")
        if m.dof_damping[dof]:
            out.append(f"damping {float(m.dof_damping[dof]):g}")
        if m.dof_frictionloss[dof]:
            out.append(f"frictionloss {float(m.dof_frictionloss[dof]):g}")
        if m.jnt_limited[joint]:
            if not np.allclose(m.jnt_solref[joint], _SOLREF):
                out.append(f"solreflimit {_fmt(m.jnt_solref[joint])}")
            if not np.allclose(m.jnt_solimp[joint], _SOLIMP):
                out.append(f"solimplimit {_fmt(m.jnt_solimp[joint])}")
            if m.jnt_margin[joint]:
                out.append(f"margin {float(m.jnt_margin[joint]):g}")
        return out

    def hinge_limits(self, ids: list[int]) -> tuple[tuple[float, float], ...]:
        """Per-hinge ranges relative to the hinge's ref (the Character's zero is the model pose)."""
        m = self.m
        ranges: list[tuple[float, float] | None] = []
        for joint in ids:
            ref = float(m.qpos0[m.jnt_qposadr[joint]])
            if ref:
                self.note(
                    "joint", self.joint_name(joint), CONVERTED,
                    f"ref {ref:g} rad: range shifted by it, since the Character's zero angle is "
                    "the pose of the model",
                )
            if m.jnt_limited[joint]:
                low, high = (float(x) - ref for x in m.jnt_range[joint])
                ranges.append((low, high))
            else:
                ranges.append(None)
        if all(r is None for r in ranges):
            return ()
        out = []
        for joint, r in zip(ids, ranges, strict=True):
            if r is None:
                self.note(
                    "joint", self.joint_name(joint), APPROXIMATED,
                    "unlimited hinge given the range (-pi, pi) because another hinge of its "
                    "body is limited (a Character joint limits all axes or none)",
                )
                r = (-math.pi, math.pi)
            out.append(r)
        return tuple(out)

    def ball_limits(
        self, bname: str, ids: list[int], names: list[str], types: list[int]
    ) -> tuple[tuple[float, float], ...]:
        m = self.m
        if len(ids) == 1 and types[0] == _BALL:
            if not m.jnt_limited[ids[0]]:
                return ()
            return ((0.0, float(m.jnt_range[ids[0], 1])),)
        limited = [j for j in ids if m.jnt_limited[j]]
        swing = max((float(np.max(np.abs(m.jnt_range[j]))) for j in limited), default=None)
        ranges = ", ".join(
            f"{n} [{_deg(m.jnt_range[j, 0])}, {_deg(m.jnt_range[j, 1])}]"
            if m.jnt_limited[j] else f"{n} unlimited"
            for j, n in zip(ids, names, strict=True)
        )
        kinds = ", ".join(
            f"{n} ({mujoco.mjtJoint(t).name.removeprefix('mjJNT_').lower()})"
            for n, t in zip(names, types, strict=True)
        )
        if swing is None:
            cone = "an unlimited ball"
        else:
            if swing > math.pi:
                swing = math.pi
            cone = f"one swing cone of {_deg(swing)} ({swing:.6g} rad, the largest |range|)"
        exact3 = len(ids) == 3 and all(t == _HINGE for t in types)
        self.note(
            "joint", names[0], APPROXIMATED,
            f"joints {kinds} of body '{bname}' became one ball joint"
            + ("" if exact3 else f" ({len(ids)} joints do not map exactly to a Character joint)")
            + f"; per-axis ranges {ranges} became {cone}; the axis order (Euler "
            "decomposition) is replaced by a quaternion",
        )
        for joint in ids[1:]:
            if float(m.qpos0[m.jnt_qposadr[joint]]) and int(m.jnt_type[joint]) == _HINGE:
                self.note("joint", self.joint_name(joint), APPROXIMATED,
                          "non-zero ref ignored by the ball joint")
        if swing is None:
            return ()
        return ((0.0, max(swing, 1e-6)),)

    def joint_torque(self, bname: str, ids: list[int], names: list[str]) -> float:
        """One per-DOF torque limit for the joints of a body: the largest actuated one."""
        m = self.m
        limits = []
        for joint, jname in zip(ids, names, strict=True):
            torque = self.torque_by_joint.get(joint)
            if torque is not None and m.jnt_actfrclimited[joint]:
                cap = float(np.max(np.abs(m.jnt_actfrcrange[joint])))
                if torque > cap:
                    self.note("joint", jname, CONVERTED,
                              f"actuatorfrcrange caps its actuator torque {torque:g} at {cap:g}")
                    torque = cap
            if torque is None or not torque > 0:
                self.note(
                    "joint", jname, APPROXIMATED,
                    f"no bounded actuator: default torque limit {self.default_torque_limit:g} N m",
                )
            else:
                limits.append(torque)
        if not limits:
            return self.default_torque_limit
        limit = max(limits)
        if len(set(limits)) > 1:
            self.note(
                "joint", names[0], APPROXIMATED,
                f"torque limits {', '.join(f'{t:g}' for t in limits)} N m of the joints of body "
                f"'{bname}' became one per-DOF limit {limit:g} N m (the largest)",
            )
        return limit

    # -- geoms ---------------------------------------------------------------------------------

    def geom(self, geom: int, pose: _Pose) -> Geom | None:
        m = self.m
        gname = self.geom_name(geom)
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, geom) or ""
        kind = int(m.geom_type[geom])
        type_name = mujoco.mjtGeom(kind).name.removeprefix("mjGEOM_").lower()
        if not (m.geom_contype[geom] or m.geom_conaffinity[geom]):
            self.note("geom", gname, DROPPED,
                      f"visual-only {type_name} geom (contype = conaffinity = 0) not imported")
            return None
        size = np.array(m.geom_size[geom], float)
        local_pos = np.array(m.geom_pos[geom], float)
        local_quat = np.array(m.geom_quat[geom], float)
        if kind in _EXACT_GEOMS:
            shape = _EXACT_GEOMS[kind]
            if shape == "sphere":
                size = np.array([size[0], 0.0, 0.0])
            elif shape == "capsule":
                size = np.array([size[0], size[1], 0.0])
        elif kind == _G.mjGEOM_CYLINDER:
            radius, half = float(size[0]), float(size[1])
            if half > radius:
                shape, size = "capsule", np.array([radius, half - radius, 0.0])
                how = f"capsule of the same radius and length (half length {half - radius:g})"
            else:
                shape, size = "box", np.array([radius, radius, half])
                how = "its bounding box (too short for a capsule)"
            self.note("geom", gname, APPROXIMATED,
                      f"cylinder (radius {radius:g}, half height {half:g}) became a {how}")
        elif kind in (_G.mjGEOM_ELLIPSOID, _G.mjGEOM_MESH):
            aabb = np.array(m.geom_aabb[geom], float)
            local_pos = local_pos + quat_rotate(local_quat, aabb[:3])
            shape, size = "box", aabb[3:]
            what = type_name
            if kind == _G.mjGEOM_MESH:
                what = f"mesh '{self.name(mujoco.mjtObj.mjOBJ_MESH, int(m.geom_dataid[geom]))}'"
            self.note("geom", gname, APPROXIMATED,
                      f"{what} became its bounding box, half sizes {_fmt(size)}")
        else:
            self.note("geom", gname, DROPPED,
                      f"{type_name} geom of body '{self.body_name(int(m.geom_bodyid[geom]))}' "
                      "cannot be a Character geom (box, capsule or sphere)")
            return None
        contact = self.contact_params(geom)
        if contact:
            self.note("geom", gname, DROPPED,
                      f"contact parameters {', '.join(contact)} not kept: mjcf_build sets "
                      "friction from WorldOptions and MuJoCo's defaults otherwise")
        pos, quat = pose.compose(local_pos, local_quat)
        return Geom(shape=shape, size=_v3(size), pos=_v3(pos), quat=_v4(quat), name=name)

    def contact_params(self, geom: int) -> list[str]:
        m = self.m
        out = []
        if not np.allclose(m.geom_friction[geom], _FRICTION):
            out.append(f"friction {_fmt(m.geom_friction[geom])}")
        if int(m.geom_condim[geom]) != 3:
            out.append(f"condim {int(m.geom_condim[geom])}")
        if not np.allclose(m.geom_solref[geom], _SOLREF):
            out.append(f"solref {_fmt(m.geom_solref[geom])}")
        if not np.allclose(m.geom_solimp[geom], _SOLIMP):
            out.append(f"solimp {_fmt(m.geom_solimp[geom])}")
        for attr in ("margin", "gap", "priority"):
            value = float(getattr(m, f"geom_{attr}")[geom])
            if value:
                out.append(f"{attr} {value:g}")
        return out


def _combine(
    parts: list[tuple[float, np.ndarray, np.ndarray]],
) -> tuple[float, Vec3, Vec3, Quat]:
    """Mass, centre of mass, principal inertia and its frame of rigidly joined parts."""
    mass = sum(p[0] for p in parts)
    if not mass > 0:
        return 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
    com = cast(np.ndarray, sum(p[0] * p[1] for p in parts) / mass)  # parts is not empty
    tensor = np.zeros((3, 3))
    for part_mass, part_com, part_tensor in parts:
        d = part_com - com
        tensor += part_tensor + part_mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
    moments, axes = np.linalg.eigh(0.5 * (tensor + tensor.T))
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    return float(mass), _v3(com), _v3(moments), _v4(matrix_to_quat(axes))
