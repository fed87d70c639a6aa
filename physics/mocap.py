"""Motion capture without Blender (thesis 3.5): a BVH take as world matrices (`MocapClip`),
retargeted onto a `Character` as joint-angle targets (`JointTrack`), and the controller `Graph`
edit that makes SampledTrajectory nodes drive those joints (`with_mocap`).

Blender's importer reads the BVH into an armature (motionnet_addon.mocap.retarget); everything
from its keys on is numpy and node_tree, here, so it is tested without Blender.

The retarget (the usual one): a source bone's world rotation from its rest, D(t) =
R(t) R_rest^-1, is carried to the target's world frame by the yaw `A` that turns the BVH
character's facing onto ours, and applied to the target body's rest orientation corrected by
`M`, the smallest rotation that lays the target's rest bone direction onto the source's (so a
T-pose source drives our arms-down rest correctly):

    W_body(t) = A D(t) A^-1 M R_body_rest,      joint(t) = (W_parent(t) q_body)^-1 W_body(t)

which, when the two BVH joints are parent and child and share one correction M, is the
textbook q_target_local = O q_source_local O^-1 with O = R_body_rest^-1 M^-1 A R_source_rest
(the rest orientations of both sides in world terms); working from world rotations also covers
BVH joints in between (CMU's collar bones) and a parent whose correction differs.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..node_tree.errors import GraphError
from ..node_tree.graph import Graph, Node
from ..node_tree.network import compile_graph
from ..node_tree.text import excerpt
from .character import Body, Character, Joint
from .errors import PhysicsError
from .frames import rest_frames
from .rotation import (
    axis_angle_matrix,
    matrix_to_quat,
    quat_to_matrix,
    quat_to_rotation_vector,
    quat_twist_angle,
    rotation_between,
    yaw_matrix,
)

# BVH joint -> body of the default humanoid (physics/humanoid.py) for CMU data converted from
# its ASF skeletons (as ../shared/realdata's 131_01): LeftShoulder is the upper arm (humerus),
# LeftHip the thigh, Chest2 the thorax.
CMU_MAP: dict[str, str] = {
    "Hips": "pelvis", "Chest2": "torso", "Head": "head",
    "LeftShoulder": "left_upper_arm", "LeftElbow": "left_forearm", "LeftWrist": "left_hand",
    "RightShoulder": "right_upper_arm", "RightElbow": "right_forearm",
    "RightWrist": "right_hand",
    "LeftHip": "left_thigh", "LeftKnee": "left_shin", "LeftAnkle": "left_foot",
    "RightHip": "right_thigh", "RightKnee": "right_shin", "RightAnkle": "right_foot",
}
# The same skeleton with MotionBuilder names (the MotionBuilder-friendly conversion of the CMU
# set): there LeftShoulder is the collar bone and LeftArm the upper arm.
CMU_MOTIONBUILDER_MAP: dict[str, str] = {
    "Hips": "pelvis", "Spine1": "torso", "Head": "head",
    "LeftArm": "left_upper_arm", "LeftForeArm": "left_forearm", "LeftHand": "left_hand",
    "RightArm": "right_upper_arm", "RightForeArm": "right_forearm", "RightHand": "right_hand",
    "LeftUpLeg": "left_thigh", "LeftLeg": "left_shin", "LeftFoot": "left_foot",
    "RightUpLeg": "right_thigh", "RightLeg": "right_shin", "RightFoot": "right_foot",
}
PRESETS: dict[str, tuple[str, dict[str, str]]] = {
    "CMU": ("CMU (ASF names)", CMU_MAP),
    "CMU_MOTIONBUILDER": ("CMU (MotionBuilder names)", CMU_MOTIONBUILDER_MAP),
}
# Joint groups of the default humanoid that an import can drive (bodies whose joint is driven).
DRIVE_GROUPS: dict[str, tuple[str, ...]] = {
    "ARMS": ("left_upper_arm", "left_forearm", "right_upper_arm", "right_forearm"),
    "HANDS": ("left_hand", "right_hand"),
    "SPINE": ("torso", "head"),
    "LEGS": ("left_thigh", "left_shin", "left_foot", "right_thigh", "right_shin",
             "right_foot"),
}
CMU_SCALE = 0.056444  # m per unit of CMU's BVH files: inches / 0.45 (the ASF length unit)
RATE_SNAP = 1e-4  # a Frame Time printed as .0083333 is 120 fps: snap within this relative error
FRAME_TIME_RANGE = (1e-4, 10.0)  # s per frame a BVH may give: 10 kHz to one frame in 10 s
STIFFNESS_LABEL = "mocap tracking stiffness"  # marks an import's stiffness Constant as its own


class MocapError(PhysicsError):
    """A BVH file, retarget map or mocap edit that cannot be used: names the joints, bodies,
    nodes or the file line involved.

    `nodes` are node ids of the controller being edited, so the editor can mark them.
    """

    def __init__(self, message: str, nodes: tuple[str, ...] = ()) -> None:
        self.nodes = tuple(nodes)
        super().__init__(message)


class RetargetMapError(MocapError):
    """A retarget map naming BVH joints or bodies that do not exist (all of them listed)."""

    def __init__(self, message: str, joints: Sequence[str] = (),
                 bodies: Sequence[str] = ()) -> None:
        self.joints = tuple(joints)
        self.bodies = tuple(bodies)
        super().__init__(message)


# -- the retarget map as JSON ----------------------------------------------------------------
def map_to_json(mapping: Mapping[str, str]) -> str:
    """The map's stored form: a JSON object, BVH joint -> body, in the map's order."""
    return json.dumps(dict(mapping), indent=1)


def map_from_json(text: str, where: str = "retarget map") -> dict[str, str]:
    """Parse a stored map; MocapError naming the problem (not JSON, not names, a body twice)."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise MocapError(f"{where}: not JSON ({error})") from None
    if not isinstance(value, dict):
        raise MocapError(f"{where}: expected a JSON object of BVH joint -> body, got "
                         f"{type(value).__name__}")
    for joint, body in value.items():
        if not isinstance(body, str) or not joint or not body:
            raise MocapError(f"{where}: '{joint}' -> {body!r}: both must be non-empty names")
    check_map_shape(value, where)
    return dict(value)


def check_map_shape(mapping: Mapping[str, str], where: str = "retarget map") -> None:
    """One BVH joint per body: a body driven by two joints has no single rotation."""
    seen: dict[str, str] = {}
    for joint, body in mapping.items():
        if body in seen:
            raise MocapError(f"{where}: body '{body}' is mapped from both '{seen[body]}' and "
                             f"'{joint}'")
        seen[body] = joint


# -- the clip --------------------------------------------------------------------------------
@dataclass
class MocapClip:
    """A BVH take as world matrices: what the retarget needs, and nothing of Blender.

    `rest[j]` and `poses[t, j]` are 4x4 world matrices of joint j's bone (head at the joint),
    at rest and at frame t; `rate` is the file's frames per second.
    """

    name: str
    joints: tuple[str, ...]
    parents: tuple[int, ...]  # -1 for the root
    rate: float
    rest: np.ndarray  # (J, 4, 4)
    poses: np.ndarray  # (T, J, 4, 4)
    source: str = ""

    @property
    def frame_count(self) -> int:
        return int(self.poses.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first frame to the last."""
        return (self.frame_count - 1) / self.rate

    def index(self, joint: str) -> int:
        """The joint's column in `rest` and `poses`; MocapError naming a joint the take lacks."""
        try:
            return self.joints.index(joint)
        except ValueError:
            raise MocapError(f"'{self.name}' has no joint '{joint}'") from None

    def positions(self, joint: str) -> np.ndarray:
        """(T, 3) world positions of a joint, in metres."""
        return self.poses[:, self.index(joint), :3, 3].copy()


def clip_from_keys(name: str, joints: tuple[str, ...], parents: tuple[int, ...], rate: float,
                   world: np.ndarray, rest_local: np.ndarray, locations: np.ndarray,
                   quats: np.ndarray, source: str = "") -> MocapClip:
    """The clip of an armature's keys, forward kinematics as Blender evaluates a pose.

    `joints` come parents first; `world` is the armature's 4x4 world matrix, `rest_local`
    (J, 4, 4) each bone's rest in armature space, `locations` (T, J, 3) and `quats` (T, J, 4)
    its keyed pose. Bone pose = parent pose x (parent rest^-1 x rest) x translation(location)
    x rotation: computing it from the keys instead of evaluating every frame is exact at the
    keys and costs milliseconds.
    """
    count, width = quats.shape[0], len(joints)
    basis = np.zeros((count, width, 4, 4))
    basis[..., :3, :3] = quat_to_matrix(quats.reshape(-1, 4), normalize=True).reshape(
        count, width, 3, 3)
    basis[..., :3, 3] = locations
    basis[..., 3, 3] = 1.0
    poses = np.zeros_like(basis)
    for k, parent in enumerate(parents):
        if parent < 0:
            poses[:, k] = world @ rest_local[k] @ basis[:, k]
        else:
            relative = np.linalg.inv(rest_local[parent]) @ rest_local[k]
            poses[:, k] = poses[:, parent] @ relative @ basis[:, k]
    rest = world @ rest_local
    return MocapClip(name, joints, parents, float(rate), rest, poses, source)


# -- the BVH text ------------------------------------------------------------------------------
def bvh_frame_time(path: str | Path) -> tuple[int, float]:
    """(frame count, seconds per frame) from a BVH file's MOTION header, once the header and
    every frame line have been checked.

    Blender's importer keys one BVH frame per scene frame and keeps no rate, so the rate is
    read here; and its own errors name no line, so what it would read is checked here first:
    MocapError names the file and line that is missing or wrong.
    """
    data = Path(path).read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        at = data.count(b"\n", 0, error.start) + 1
        raise MocapError(f"{path}:{at}: not UTF-8 text (byte {data[error.start]:#04x} at "
                         f"offset {error.start})") from None
    lines = iter(enumerate(text.splitlines(), 1))  # as Blender's, which also splits at \r
    channels = 0
    for _, line in lines:
        words = line.split()
        if words and words[0].lower() == "channels":
            channels += len(words) - 2  # Blender counts the names, not the stated number
        if line.strip().upper() == "MOTION":
            break
    else:
        raise MocapError(f"{path}: no MOTION section (not a BVH file?)")
    frames = None
    frames_line = 0
    for number, line in lines:
        words = line.split()
        if not words:
            continue
        if words[0].lower() == "frames:" and len(words) == 2:
            frames = _bvh_frame_count(words[1], f"{path}:{number}")
            frames_line = number
        elif [w.lower() for w in words[:2]] == ["frame", "time:"] and len(words) == 3:
            if frames is None:
                raise MocapError(f"{path}:{number}: 'Frame Time:' before 'Frames:'")
            seconds = _bvh_seconds(words[2], f"{path}:{number}")
            _check_bvh_frames(lines, channels, frames, f"{path}:{frames_line}", path)
            return frames, seconds
        else:
            raise MocapError(f"{path}:{number}: expected 'Frames:' and 'Frame Time:', "
                             f"got {excerpt(line.strip(), 40)}")
    raise MocapError(f"{path}: the MOTION section has no 'Frame Time:' line")


def _bvh_frame_count(word: str, where: str) -> int:
    """The Frames count: a whole number, at least 1 (Blender would key nothing, or fail)."""
    if not (word.isascii() and word.isdigit() and int(word) >= 1):
        raise MocapError(f"{where}: 'Frames:' must be a whole number of frames, at least 1, "
                         f"got {excerpt(word)}")
    return int(word)


def _bvh_seconds(word: str, where: str) -> float:
    """The Frame Time in seconds; outside FRAME_TIME_RANGE it is a typo, not a rate (1e-300 s
    would make a 0 s clip, 1e300 s one frame in an eternity)."""
    low, high = FRAME_TIME_RANGE
    try:
        seconds = float(word)
    except ValueError:
        raise MocapError(f"{where}: 'Frame Time:' must be seconds per frame, got "
                         f"{excerpt(word)}") from None
    if not low <= seconds <= high:
        raise MocapError(f"{where}: 'Frame Time:' {excerpt(word)} s is outside {low:g} to "
                         f"{high:g} s per frame ({1 / low:g} to {1 / high:g} frames per second)")
    return seconds


def _check_bvh_frames(lines: Iterable[tuple[int, str]], channels: int, frames: int,
                      header: str, path: str | Path) -> None:
    """Every frame line holds a finite number for each channel of the hierarchy, and there
    are as many as the header says: Blender's importer would stop on the first one that does
    not, naming no line (or key NaN angles)."""
    count = 0
    for number, line in lines:
        words = line.split()
        if not words:
            continue
        count += 1
        if len(words) < channels:
            raise MocapError(f"{path}:{number}: frame {count} has {len(words)} values, the "
                             f"hierarchy's CHANNELS need {channels}")
        for column, word in enumerate(words[:channels], 1):
            try:
                value = float(word)
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                raise MocapError(f"{path}:{number}: frame {count}, value {column}: "
                                 f"{excerpt(word)} is not a finite number")
    if count != frames:
        raise MocapError(f"{header}: 'Frames: {frames}', but the file has {count} frame "
                         f"line{'s' * (count != 1)}")


def rate_of(frame_time: float) -> float:
    """Frames per second; 1 / .0083333 is 120 (the file rounds 1/120 to 7 digits)."""
    rate = 1.0 / frame_time
    nearest = round(rate)
    return float(nearest) if nearest and abs(rate - nearest) <= RATE_SNAP * rate else rate


# -- the retarget ----------------------------------------------------------------------------
@dataclass(frozen=True)
class JointTrack:
    """A driven joint's joint-angle targets, one per sample: (T,) for a hinge, (T, 3) for a
    universal (its two angles and 0) or a ball joint (rotation vector)."""

    body: str
    joint_type: str
    rate: float
    samples: np.ndarray
    source_joint: str = ""
    clamped: int = 0  # samples that were outside the joint's limits and were clamped

    def as_node_samples(self) -> tuple[float, ...] | tuple[tuple[float, ...], ...]:
        """The SampledTrajectory `samples` property: floats or (x, y, z) triples."""
        if self.samples.ndim == 1:
            return tuple(float(v) for v in self.samples)
        return tuple(tuple(float(v) for v in row) for row in self.samples)


@dataclass
class Retarget:
    """What `retarget` computed: the tracks and the frames it used, for reports and tests."""

    tracks: dict[str, JointTrack]
    alignment: np.ndarray  # A: yaw from the BVH's world to the character's (3x3)
    corrections: dict[str, np.ndarray]  # M per mapped body (3x3)
    joint_rotations: dict[str, np.ndarray]  # (T, 3, 3) joint rotation per driven body
    first_frame: int = 0
    notes: list[str] = field(default_factory=list)


def check_map(mapping: Mapping[str, str], clip: MocapClip, character: Character) -> None:
    """Every name in the map must exist: RetargetMapError lists all that do not."""
    check_map_shape(mapping)
    joints = [joint for joint in mapping if joint not in clip.joints]
    bodies = [body for body in mapping.values()
              if body not in {b.name for b in character.bodies}]
    if joints or bodies:
        parts = []
        if joints:
            parts.append(f"BVH joints not in '{clip.name}': {', '.join(joints)}")
        if bodies:
            parts.append(f"bodies not in character '{character.name}': {', '.join(bodies)}")
        raise RetargetMapError("retarget map: " + "; ".join(parts), joints, bodies)


def retarget(clip: MocapClip, character: Character, mapping: Mapping[str, str],
             bodies: Iterable[str], frames: tuple[int, int] | None = None) -> Retarget:
    """The joint-angle targets of `bodies` from the clip through the map.

    `frames` is an inclusive 0-based range of clip frames (all of them by default). Each driven
    body and its parent must be mapped. Targets outside a joint's limits are clamped to them
    (the physics cannot go past the limits, and tracking into them only wastes torque).
    """

    check_map(mapping, clip, character)
    by_body = {body: joint for joint, body in mapping.items()}
    driven = list(dict.fromkeys(bodies))
    for body in driven:
        description = character.body(body)
        if body not in by_body:
            raise MocapError(f"body '{body}' is to be driven but the retarget map has no BVH "
                             f"joint for it")
        if description.joint is None:
            raise MocapError(f"body '{body}' is the root: it has no joint to drive")
        if description.parent not in by_body:
            raise MocapError(f"body '{body}' is to be driven but its parent "
                             f"'{description.parent}' has no BVH joint in the map")
    first, last = (0, clip.frame_count - 1) if frames is None else frames
    if not 0 <= first <= last < clip.frame_count:
        raise MocapError(f"frames {first + 1}..{last + 1} are outside '{clip.name}' "
                         f"(1..{clip.frame_count})")
    target_rest = rest_frames(character)
    source_rest_pos = {joint: clip.rest[clip.index(joint), :3, 3] for joint in mapping}
    alignment = _yaw_alignment(
        [source_rest_pos[by_body[b]] for b in by_body],
        [target_rest[b][0] for b in by_body])
    corrections = {body: _rest_correction(body, character, by_body, clip, alignment,
                                          target_rest) for body in by_body}

    poses = clip.poses[first:last + 1, :, :3, :3]
    world: dict[str, np.ndarray] = {}

    def world_of(body: str) -> np.ndarray:
        if body not in world:
            j = clip.index(by_body[body])
            delta = poses[:, j] @ np.linalg.inv(clip.rest[j, :3, :3])
            world[body] = (alignment @ delta @ alignment.T @ corrections[body]
                           @ target_rest[body][1])
        return world[body]

    tracks: dict[str, JointTrack] = {}
    rotations: dict[str, np.ndarray] = {}
    for body in driven:
        description = character.body(body)
        joint = description.joint
        assert joint is not None and description.parent is not None  # checked above
        body_quat = quat_to_matrix(description.quat, normalize=True)
        parent_world = world_of(description.parent) @ body_quat
        joint_rotation = np.swapaxes(parent_world, -1, -2) @ world_of(body)
        rotations[body] = joint_rotation
        samples, clamped = joint_coordinates(joint_rotation, joint)
        tracks[body] = JointTrack(body, joint.type, clip.rate, samples, by_body[body],
                                  clamped)
    notes = [f"{t.body}: {t.clamped} of {len(t.samples)} samples clamped to its limits"
             for t in tracks.values() if t.clamped]
    return Retarget(tracks, alignment, corrections, rotations, first, notes)


def _yaw_alignment(source: Sequence[np.ndarray], target: Sequence[np.ndarray]) -> np.ndarray:
    """The rotation about z that best lays the source joints' rest layout onto the target's
    (Kabsch restricted to yaw: both stand z-up, only the facing differs)."""
    s = np.asarray(source, dtype=np.float64)[:, :2]
    t = np.asarray(target, dtype=np.float64)[:, :2]
    if len(s) < 2:
        return np.eye(3)
    s = s - s.mean(axis=0)
    t = t - t.mean(axis=0)
    cross = float(np.sum(s[:, 0] * t[:, 1] - s[:, 1] * t[:, 0]))
    dot = float(np.sum(s * t))
    return yaw_matrix(math.atan2(cross, dot))


def _rest_correction(body: str, character: Character, by_body: Mapping[str, str],
                     clip: MocapClip, alignment: np.ndarray,
                     target_rest: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """M: the smallest rotation taking the body's rest bone direction (toward the child that
    continues it) onto the source's direction between the same two joints. A body without a
    mapped continuing child keeps its parent's correction (a hand follows its forearm)."""
    child = _continuing_child(body, character, by_body)
    if child is None:
        parent = character.body(body).parent
        if parent is not None and parent in by_body:
            return _rest_correction(parent, character, by_body, clip, alignment, target_rest)
        return np.eye(3)
    target = target_rest[child][0] - target_rest[body][0]
    source = alignment @ (clip.rest[clip.index(by_body[child]), :3, 3]
                          - clip.rest[clip.index(by_body[body]), :3, 3])
    if np.linalg.norm(target) < 1e-6 or np.linalg.norm(source) < 1e-6:
        return np.eye(3)
    return rotation_between(target, source)


def _continuing_child(body: str, character: Character,
                      by_body: Mapping[str, str]) -> str | None:
    """The mapped child the body's bone points to (as armature.py picks it: the child most
    along the body's geometry), or None."""
    description = character.body(body)
    children = [c for c in character.children(body) if c.name in by_body]
    if not children:
        return None
    centre = np.asarray(description.geoms[0].pos, dtype=np.float64) if description.geoms \
        else np.zeros(3)

    def alignment(child: Body) -> float:
        offset = np.asarray(child.pos, dtype=np.float64)
        length = float(np.linalg.norm(offset))
        if length < 1e-9 or np.linalg.norm(centre) < 1e-9:
            return length
        return float(offset @ centre) / (length * float(np.linalg.norm(centre)))

    return max(children, key=alignment).name


def joint_coordinates(rotations: np.ndarray, joint: Joint) -> tuple[np.ndarray, int]:
    """(T, 3, 3) joint rotations (child relative to parent, in the child's rest frame) as
    the joint-angle channel takes them, clamped to the joint's limits; and how many samples
    were clamped.

    hinge: the twist about its axis; universal: angles (a1, a2) with R = R(a1) R(a2) (the
    order MuJoCo and the controller compose them), padded with 0 to a vector; ball: the
    rotation vector.
    """
    quats = matrix_to_quat(rotations.reshape(-1, 3, 3)).reshape(len(rotations), 4)
    limits = joint.limits
    if joint.type == "hinge":
        axis = np.asarray(joint.axes[0], dtype=np.float64)
        axis = axis / np.linalg.norm(axis)
        angles = np.unwrap(quat_twist_angle(quats, axis))
        if limits:
            low, high = limits[0]
            clamped = int(np.count_nonzero((angles < low) | (angles > high)))
            return np.clip(angles, low, high), clamped
        return angles, 0
    if joint.type == "universal":
        a1 = np.asarray(joint.axes[0], dtype=np.float64)
        a1 = a1 / np.linalg.norm(a1)
        a2 = np.asarray(joint.axes[1], dtype=np.float64)
        a2 = a2 - a1 * float(a1 @ a2)  # the axes are orthogonal by design; make them exact
        a2 = a2 / np.linalg.norm(a2)
        a3 = np.cross(a1, a2)
        moved = rotations @ a2
        first = np.unwrap(np.arctan2(moved @ a3, moved @ a2))
        undo = np.array([axis_angle_matrix(a1, -angle) for angle in first])
        rest = (undo @ rotations) @ a3
        second = np.unwrap(np.arctan2(rest @ a1, rest @ a3))
        angles = np.stack([first, second], axis=1)
        clamped = 0
        if limits:
            low_limits = np.array([lim[0] for lim in limits])
            high_limits = np.array([lim[1] for lim in limits])
            clamped = int(np.count_nonzero(((angles < low_limits)
                                            | (angles > high_limits)).any(axis=1)))
            angles = np.clip(angles, low_limits, high_limits)
        return np.concatenate([angles, np.zeros((len(angles), 1))], axis=1), clamped
    vectors = quat_to_rotation_vector(quats)
    clamped = 0
    if limits:
        limit = limits[0][1]
        norms = np.linalg.norm(vectors, axis=1)
        over = norms > limit
        clamped = int(np.count_nonzero(over))
        vectors[over] *= (limit / norms[over])[:, None]
    return vectors, clamped


def resample(track: JointTrack, rate: float) -> JointTrack:
    """The track at another rate (the tick rate): linear interpolation, as SampledTrajectory
    plays samples, over the same time span."""
    count = len(track.samples)
    duration = (count - 1) / track.rate
    times = np.arange(int(math.floor(duration * rate + 1e-9)) + 1) / rate
    source = np.arange(count) / track.rate
    if track.samples.ndim == 1:
        samples = np.interp(times, source, track.samples)
    else:
        samples = np.stack([np.interp(times, source, track.samples[:, i])
                            for i in range(track.samples.shape[1])], axis=1)
    return JointTrack(track.body, track.joint_type, float(rate), samples, track.source_joint,
                      track.clamped)


def driven_bodies(groups: Iterable[str], extra: str = "") -> list[str]:
    """The bodies an import drives: the named DRIVE_GROUPS, or a comma list that replaces them."""
    names = [name.strip() for name in re.split(r"[,\s]+", extra) if name.strip()]
    if names:
        return list(dict.fromkeys(names))
    bodies: list[str] = []
    for group in groups:
        bodies.extend(DRIVE_GROUPS[group])
    return list(dict.fromkeys(bodies))


# -- the controller edit ---------------------------------------------------------------------
@dataclass
class MocapEdit:
    """A controller with mocap nodes added: the new graph and what changed, for the report."""

    graph: Graph
    added: list[str]
    trajectories: dict[str, str]  # body -> SampledTrajectory node id
    outputs: dict[str, str]  # body -> ControlOutput node id
    removed_nodes: list[str]
    replaced: list[str]  # "node: channel[target].component" taken over from the tree


def servo_lag(joint: Joint | None, stiffness: float = 1.0) -> float:
    """The delay (s) with which a joint's PD servo follows a slow target: kd / kp.

    The servo damps the joint's own velocity, not the error's, so it trails a moving target
    by about kd / kp (the low-frequency phase delay of k / (I s^2 + c s + k), whatever the
    inertia): 0.07 s for a shoulder at 8x stiffness. Playing the mocap that much earlier
    lands the motion on the mocap's own time.
    """
    if joint is None or not joint.kp > 0 or not stiffness > 0:
        return 0.0
    return joint.damping_gain * math.sqrt(stiffness) / (joint.kp * stiffness)


def with_mocap(graph: Graph, tracks: Sequence[JointTrack], start: float = 0.0,
               stiffness: float = 1.0, leads: Mapping[str, float] | None = None,
               prefix: str = "mocap") -> MocapEdit:
    """A copy of `graph` where each track's SampledTrajectory drives its joint's angle.

    Track samples play from `start` (s), each `leads[body]` seconds earlier (`servo_lag`).

    Targets of the same joints' `joint_angle` channel elsewhere (and their per-joint
    `stiffness` when a stiffness is set) are removed; a ControlOutput left with no target is
    removed, and so are the SampledTrajectory nodes (and an earlier import's stiffness
    Constant) that fed only such outputs. The result is compiled: a clash the edit cannot
    resolve (inside a group) raises MocapError naming the nodes; `graph` is never modified.
    """

    if not tracks:
        raise MocapError("no joints to drive")
    if not (math.isfinite(stiffness) and stiffness >= 0):
        raise MocapError(f"stiffness must be a non-negative number, got {stiffness}")
    result = graph.copy()
    driven = {track.body for track in tracks}
    taken = {"joint_angle"} | ({"stiffness"} if stiffness != 1.0 else set())
    removed_nodes: list[str] = []
    replaced: list[str] = []
    for node in list(result.nodes):
        if node.kind != "ControlOutput":
            continue
        kept: list[Mapping[str, Any]] = []
        for target in node.properties.get("targets") or ():
            if target.get("channel") in taken and target.get("target") in driven:
                component = target.get("component")
                replaced.append(f"{node.id}: {target['channel']}[{target['target']}]"
                                + (f".{component}" if component else ""))
            else:
                kept.append(target)
        if len(kept) == len(node.properties.get("targets") or ()):
            continue
        if kept:
            node.properties["targets"] = tuple(kept)
        else:
            removed_nodes.append(node.id)
    # what fed only the removed outputs and is mocap data (an earlier import's samples and its
    # stiffness) goes with them; everything else the animator made stays
    feeding = {link.from_node for link in result.links if link.to_node in removed_nodes}
    for node in result.nodes:
        if node.id in feeding and _is_mocap_data(node) and all(
                link.to_node in removed_nodes for link in result.links
                if link.from_node == node.id):
            removed_nodes.append(node.id)
    gone = set(removed_nodes)
    result.nodes = [node for node in result.nodes if node.id not in gone]
    result.links = [link for link in result.links
                    if link.to_node not in gone and link.from_node not in gone]
    result.exposed = [p for p in result.exposed if p.node not in gone]
    used = {node.id for node in result.nodes}

    def unique(wanted: str) -> str:
        name, number = wanted, 2
        while name in used:
            name, number = f"{wanted} {number}", number + 1
        used.add(name)
        return name

    added: list[str] = []
    trajectories: dict[str, str] = {}
    outputs: dict[str, str] = {}
    for track in tracks:
        source = unique(f"{prefix} {track.body}")
        out = unique(f"{prefix} {track.body} out")
        result.add(source, "SampledTrajectory", label=f"{track.source_joint} -> {track.body}",
                   start=float(start) - float((leads or {}).get(track.body, 0.0)),
                   rate=float(track.rate),
                   samples=track.as_node_samples(), cyclic=False)
        result.add(out, "ControlOutput", targets=(
            {"channel": "joint_angle", "target": track.body, "component": None,
             "scale": 1.0},))
        result.link(source, out)
        added += [source, out]
        trajectories[track.body], outputs[track.body] = source, out
    if stiffness != 1.0:
        gain, gain_out = unique(f"{prefix} stiffness"), unique(f"{prefix} stiffness out")
        result.add(gain, "Constant", label=STIFFNESS_LABEL, value=float(stiffness))
        result.add(gain_out, "ControlOutput", targets=tuple(
            {"channel": "stiffness", "target": track.body, "component": None, "scale": 1.0}
            for track in tracks))
        result.link(gain, gain_out)
        added += [gain, gain_out]
    try:
        compile_graph(result)
    except GraphError as error:
        raise MocapError(f"the controller with the mocap nodes does not compile: {error}",
                         nodes=tuple(n for n in error.nodes if n in {x.id for x in graph.nodes}
                                     )) from None
    return MocapEdit(result, added, trajectories, outputs, removed_nodes, replaced)


def _is_mocap_data(node: Node) -> bool:
    """An earlier import's own node: its samples, or its stiffness Constant (by its label)."""
    return node.kind == "SampledTrajectory" or (node.kind == "Constant"
                                                and node.label == STIFFNESS_LABEL)
