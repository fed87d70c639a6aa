"""The character description and the default humanoid built from Winter's table."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from motionnet.physics.character import Body, Character, Joint
from motionnet.physics.errors import ModelError
from motionnet.physics.humanoid import WINTER_MASS_FRACTION, default_humanoid
from motionnet.physics.mjcf_build import WorldOptions, build_model


def test_default_humanoid_size_and_mass() -> None:
    character = default_humanoid()
    assert character.total_mass == pytest.approx(70.0, abs=1e-9)
    model = build_model(character)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    top = max(data.geom_xpos[g][2] + model.geom_size[g][2] for g in range(1, model.ngeom))
    assert top == pytest.approx(1.75, abs=1e-6)
    bottom = min(data.geom_xpos[g][2] - model.geom_size[g][2] for g in range(1, model.ngeom))
    assert bottom == pytest.approx(0.0, abs=1e-6)
    assert character.body("left_thigh").mass == pytest.approx(70 * WINTER_MASS_FRACTION["thigh"])


def test_default_humanoid_joint_types() -> None:
    character = default_humanoid()
    types = {b.name: b.joint.type for b in character.bodies[1:]}
    for ball in ("torso", "head", "left_upper_arm", "right_upper_arm", "left_thigh", "right_thigh"):
        assert types[ball] == "ball"
    for hinge in ("left_forearm", "right_forearm", "left_shin", "right_shin"):
        assert types[hinge] == "hinge"
    for universal in ("left_foot", "right_foot", "left_hand", "right_hand"):
        assert types[universal] == "universal"
    assert {b.name for b in character.feet} == {"left_foot", "right_foot"}


def test_model_dofs_match_description() -> None:
    character = default_humanoid()
    model = build_model(character, WorldOptions(fixed_root=True))
    expected = sum(b.joint.dof_count for b in character.bodies[1:])
    assert model.nv == expected == 6 * 3 + 4 * 1 + 4 * 2


def test_scaled_character_scales_mass_with_volume() -> None:
    character = default_humanoid()
    big = character.scaled(1.3)
    assert big.total_mass == pytest.approx(70.0 * 1.3**3)
    assert big.body("left_shin").pos[2] == pytest.approx(character.body("left_shin").pos[2] * 1.3)
    with pytest.raises(ModelError, match="scale factor"):
        character.scaled(0.0)


def test_scaled_gains_follow_the_size() -> None:
    """kp and torque limits with factor^4; kd with factor^KD_SCALE_EXPONENT (Character.scaled
    says why), starting from the default 2 sqrt(kp)."""
    from motionnet.physics.character import KD_SCALE_EXPONENT

    knee = default_humanoid().body("left_shin").joint
    small = default_humanoid().scaled(0.7).body("left_shin").joint
    assert small.kp == pytest.approx(knee.kp * 0.7**4)
    assert small.torque_limit == pytest.approx(knee.torque_limit * 0.7**4)
    assert small.damping_gain == pytest.approx(2.0 * knee.kp**0.5 * 0.7**KD_SCALE_EXPONENT)
    assert 2.0 < KD_SCALE_EXPONENT < 4.5  # between kd = 2 sqrt(kp) and dynamic similarity


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda b: dataclasses.replace(b, mass=-1.0), "mass must be positive"),
        (lambda b: dataclasses.replace(b, inertia=(1.0, 1.0, 5.0)), "triangle inequality"),
        (lambda b: dataclasses.replace(b, parent="nowhere"), "parent 'nowhere'"),
        (lambda b: dataclasses.replace(b, joint=Joint("hinge", axes=())), "needs 1 axes"),
        (lambda b: dataclasses.replace(b, joint=Joint("slider", axes=())), "unknown joint type"),
        (lambda b: dataclasses.replace(
            b, joint=Joint("hinge", axes=((0.0, 1.0, 0.0),), limits=((1.0, -1.0),))), "empty"),
    ],
)
def test_invalid_bodies_name_the_body(change, message: str) -> None:
    character = default_humanoid()
    bodies = list(character.bodies)
    index = [b.name for b in bodies].index("left_shin")
    bodies[index] = change(bodies[index])
    with pytest.raises(ModelError, match=message) as error:
        Character("broken", tuple(bodies))
    assert "left_shin" in str(error.value)


def test_root_must_come_first_without_joint() -> None:
    root = Body("root", None, (0.0, 0.0, 1.0), 1.0, (0.1, 0.1, 0.1))
    with pytest.raises(ModelError, match="root has no joint"):
        Character("c", (dataclasses.replace(root, joint=Joint("ball")),))
    with pytest.raises(ModelError, match="has no bodies"):
        Character("c", ())


def test_chain_and_descendants() -> None:
    character = default_humanoid()
    chain = [b.name for b in character.chain("left_foot", "pelvis")]
    assert chain == ["left_foot", "left_shin", "left_thigh"]
    arm = {b.name for b in character.descendants("right_upper_arm")}
    assert arm == {"right_upper_arm", "right_forearm", "right_hand"}
    with pytest.raises(ModelError, match="not an ancestor"):
        character.chain("left_foot", "right_thigh")
    masses = np.array([b.mass for b in character.bodies])
    assert (masses > 0).all()
