"""The MuJoCo Shadow Hand (../shared/realdata/mujoco/shadow_hand) posed by glove angles.

The glove reads every finger and thumb joint; the model's keyframes give the extreme postures.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np

from .errors import HandModelError
from .labels import ExtremePostures

WRIST_JOINTS = ("rh_WRJ2", "rh_WRJ1")
# the hand's centre in the palm body frame (fingers along +z, palm facing -y): a click there
HAND_CENTER_IN_PALM = np.array([0.0, -0.01, 0.08])
VISUAL_GROUP, COLLISION_GROUP = 2, 3


def read_keyframes(path: str | Path, joint_names: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """The named keyframes of a MuJoCo keyframe file as {key: {joint: angle}}."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as error:
        raise HandModelError(f"cannot read keyframes '{path}': {error}") from None
    keys = {}
    for key in root.iter("key"):
        qpos = [float(v) for v in key.get("qpos", "").split()]
        if len(qpos) != len(joint_names):
            raise HandModelError(f"'{path}': key '{key.get('name')}' has {len(qpos)} qpos "
                                 f"values, the hand has {len(joint_names)} joints")
        keys[key.get("name", "")] = dict(zip(joint_names, qpos, strict=True))
    return keys


class ShadowHand:
    """The Shadow Hand model (right_hand.xml) posed by glove and wrist angles.

    The glove reads every finger and thumb joint (22); the wrist's two joints are set apart,
    because the wrist pose is a nuisance the network must learn to ignore, not part of the label.
    """

    def __init__(self, model_dir: str | Path) -> None:
        self.model_dir = Path(model_dir)
        xml = self.model_dir / "right_hand.xml"
        if not xml.is_file():
            raise HandModelError(f"no Shadow Hand model at '{xml}'")
        try:
            self.model = mujoco.MjModel.from_xml_path(str(xml))
        except ValueError as error:
            raise HandModelError(f"cannot load '{xml}': {error}") from None
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.joint_names = tuple(m.joint(i).name for i in range(m.njnt))
        self.glove_joints = tuple(n for n in self.joint_names if n not in WRIST_JOINTS)
        self._glove_qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in self.glove_joints])
        self._wrist_qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in WRIST_JOINTS])
        self.glove_range = np.array([m.jnt_range[m.joint(n).id] for n in self.glove_joints])
        self.wrist_range = np.array([m.jnt_range[m.joint(n).id] for n in WRIST_JOINTS])
        self.palm_id = m.body("rh_palm").id
        self.forearm_id = m.body("rh_forearm").id
        keyframes = self.model_dir / "keyframes.xml"
        self.keyframes = read_keyframes(keyframes, self.joint_names) if keyframes.is_file() else {}
        self.pose(np.zeros(len(self.glove_joints)), np.zeros(2))
        self.rest_palm_rotation = self.data.xmat[self.palm_id].reshape(3, 3).copy()

    def postures(self, start: str = "open hand", end: str = "close hand") -> ExtremePostures:
        """The two extreme postures from the model's keyframes, over the glove joints."""
        missing = [k for k in (start, end) if k not in self.keyframes]
        if missing:
            raise HandModelError(f"no keyframe {missing} in '{self.model_dir / 'keyframes.xml'}'"
                                 f"; have {sorted(self.keyframes)}")
        return ExtremePostures.from_mappings(
            {j: self.keyframes[start][j] for j in self.glove_joints},
            {j: self.keyframes[end][j] for j in self.glove_joints})

    def pose(self, glove: np.ndarray, wrist: np.ndarray) -> None:
        """Set the joint angles (clipped to the joint ranges) and update body poses."""
        glove = np.asarray(glove, dtype=np.float64)
        if glove.shape != (len(self.glove_joints),):
            raise HandModelError(f"glove reading must have {len(self.glove_joints)} angles "
                                 f"({', '.join(self.glove_joints)}), got {glove.shape}")
        self.data.qpos[self._glove_qpos] = np.clip(glove, *self.glove_range.T)
        self.data.qpos[self._wrist_qpos] = np.clip(np.asarray(wrist, float), *self.wrist_range.T)
        mujoco.mj_kinematics(self.model, self.data)

    def hand_center(self) -> np.ndarray:
        """World position of the middle of the hand (where the user would click)."""
        rotation = self.data.xmat[self.palm_id].reshape(3, 3)
        return self.data.xpos[self.palm_id] + rotation @ HAND_CENTER_IN_PALM
