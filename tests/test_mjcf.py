"""MJCF export and import against real MuJoCo: what round-trips is exact, the rest is reported."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from motionnet.physics.character import Character
from motionnet.physics.errors import ModelError
from motionnet.physics.humanoid import default_humanoid
from motionnet.physics.mjcf_build import WorldOptions, build_model, to_mjcf
from motionnet.physics.mjcf_import import (
    ImportNote,
    ImportResult,
    critical_kd,
    default_kp,
    import_mjcf,
    joint_inertias,
)

# MjSpec.to_xml writes 6 significant digits, so exported lengths, angles and inertias are close
# (relative 1e-5), not bit-exact; the default humanoid's masses have few digits and survive.
POS_TOL = 1e-6
INERTIA_REL = 1e-5


def dm_control_humanoid() -> Path:
    """dm_control's suite/humanoid.xml, located without importing dm_control."""
    spec = importlib.util.find_spec("dm_control")
    if spec is None or not spec.submodule_search_locations:
        pytest.skip("dm-control is not installed (pyproject model-packages): no suite/humanoid.xml")
    path = Path(next(iter(spec.submodule_search_locations))) / "suite" / "humanoid.xml"
    if not path.is_file():
        pytest.skip(f"dm-control is installed but has no {path}")
    return path


def names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) for i in range(count)]


def close(actual: object, expected: object, tol: float = 1e-9, rel: float = 1e-9) -> None:
    np.testing.assert_allclose(
        np.asarray(actual, float), np.asarray(expected, float), rtol=rel, atol=tol
    )


def notes(result: ImportResult, element: str) -> dict[str, list[ImportNote]]:
    out: dict[str, list[ImportNote]] = {}
    for note in result.report:
        if note.element == element:
            out.setdefault(note.name, []).append(note)
    return out


def assert_same_model(a: mujoco.MjModel, b: mujoco.MjModel) -> None:
    body, joint = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT
    assert names(a, body, a.nbody) == names(b, body, b.nbody)
    np.testing.assert_allclose(a.body_mass, b.body_mass, rtol=1e-9, atol=0)
    np.testing.assert_allclose(a.body_inertia, b.body_inertia, rtol=INERTIA_REL, atol=0)
    np.testing.assert_allclose(a.body_ipos, b.body_ipos, rtol=INERTIA_REL, atol=POS_TOL)
    np.testing.assert_allclose(a.body_pos, b.body_pos, rtol=INERTIA_REL, atol=POS_TOL)
    np.testing.assert_allclose(a.body_quat, b.body_quat, atol=1e-9)
    assert names(a, joint, a.njnt) == names(b, joint, b.njnt)
    np.testing.assert_array_equal(a.jnt_type, b.jnt_type)
    np.testing.assert_array_equal(a.jnt_limited, b.jnt_limited)
    np.testing.assert_allclose(a.jnt_range, b.jnt_range, rtol=INERTIA_REL, atol=POS_TOL)
    np.testing.assert_allclose(a.jnt_axis, b.jnt_axis, atol=1e-9)
    np.testing.assert_allclose(a.jnt_pos, b.jnt_pos, rtol=INERTIA_REL, atol=POS_TOL)
    np.testing.assert_allclose(a.dof_armature, b.dof_armature, rtol=1e-9)
    np.testing.assert_array_equal(a.geom_type, b.geom_type)
    np.testing.assert_allclose(a.geom_size, b.geom_size, rtol=INERTIA_REL, atol=POS_TOL)


def assert_same_character(a: Character, b: Character, mass_rel: float = 1e-9) -> None:
    """Same tree, masses, inertias, frames, joints and geoms (up to MJCF's printed digits).

    The body order may differ: MuJoCo numbers bodies depth first, in the order of the file.
    """
    assert sorted(x.name for x in a.bodies) == sorted(x.name for x in b.bodies)
    assert a.root.name == b.root.name
    for x in a.bodies:
        y = b.body(x.name)
        assert x.parent == y.parent, x.name
        assert y.mass == pytest.approx(x.mass, rel=mass_rel), x.name
        assert y.inertia == pytest.approx(x.inertia, rel=INERTIA_REL), x.name
        assert y.com == pytest.approx(x.com, rel=INERTIA_REL, abs=POS_TOL), x.name
        assert y.pos == pytest.approx(x.pos, rel=INERTIA_REL, abs=POS_TOL), x.name
        assert y.quat == pytest.approx(x.quat, abs=1e-9), x.name
        assert y.inertia_quat == pytest.approx(x.inertia_quat, abs=1e-9), x.name
        assert y.is_foot == x.is_foot, x.name
        assert len(y.geoms) == len(x.geoms), x.name
        for g, h in zip(x.geoms, y.geoms, strict=True):
            assert (h.shape, h.name) == (g.shape, g.name)
            assert h.size == pytest.approx(g.size, rel=INERTIA_REL, abs=POS_TOL)
            assert h.pos == pytest.approx(g.pos, rel=INERTIA_REL, abs=POS_TOL)
            assert h.quat == pytest.approx(g.quat, abs=1e-9)
        if x.joint is None:
            assert y.joint is None
            continue
        assert y.joint.type == x.joint.type, x.name
        assert len(y.joint.axes) == len(x.joint.axes)
        for u, v in zip(x.joint.axes, y.joint.axes, strict=True):
            assert np.asarray(v) == pytest.approx(np.asarray(u) / np.linalg.norm(u), abs=1e-9)
        assert y.joint.anchor == pytest.approx(x.joint.anchor, rel=INERTIA_REL, abs=POS_TOL)
        assert y.joint.armature == pytest.approx(x.joint.armature, rel=INERTIA_REL)
        close(y.joint.limits, x.joint.limits, POS_TOL, INERTIA_REL)


# -- export (mjcf_build.to_mjcf) --------------------------------------------------------------


@pytest.mark.parametrize("fixed_root", [False, True])
def test_exported_mjcf_string_loads_as_the_built_model(fixed_root: bool) -> None:
    character = default_humanoid()
    options = WorldOptions(fixed_root=fixed_root)
    loaded = mujoco.MjModel.from_xml_string(to_mjcf(character, options))
    assert_same_model(build_model(character, options), loaded)


def test_exported_mjcf_file_loads_as_the_built_model(tmp_path: Path) -> None:
    character = default_humanoid()
    path = tmp_path / "humanoid.xml"
    path.write_text(to_mjcf(character), encoding="utf-8")
    loaded = mujoco.MjModel.from_xml_path(str(path))
    built = build_model(character)
    assert_same_model(built, loaded)
    assert loaded.body_mass.sum() == pytest.approx(character.total_mass, rel=1e-9)


# -- import of our own export ------------------------------------------------------------------


def test_import_of_our_export_gives_back_the_character(tmp_path: Path) -> None:
    original = default_humanoid()
    path = tmp_path / "humanoid.xml"
    path.write_text(to_mjcf(original), encoding="utf-8")
    for source in (to_mjcf(original), path, str(path)):
        result = import_mjcf(source)
        assert_same_character(original, result.character)
        assert result.character.name == original.name
        assert [b.name for b in result.character.feet] == ["left_foot", "right_foot"]
    # the export's motors carry the torque limits, so the import recovers them all
    assert not [n for n in result.report if "default torque limit" in n.message]
    for body in original.bodies[1:]:
        assert result.character.body(body.name).joint.torque_limit == pytest.approx(
            body.joint.torque_limit), body.name
    assert result.joint_map["left_foot"] == ("left_foot_0", "left_foot_1")
    assert "ground" in notes(result, "geom")
    build_model(result.character, WorldOptions(fixed_root=True))


@settings(max_examples=12, deadline=None)
@given(factor=st.floats(min_value=0.5, max_value=2.0))
def test_import_of_a_scaled_export_gives_back_the_scaled_character(factor: float) -> None:
    original = default_humanoid().scaled(factor)
    result = import_mjcf(to_mjcf(original, WorldOptions(fixed_root=True)))
    assert result.character.root.joint is None
    # scaled masses have many digits, and MJCF text keeps about 6 of them
    assert_same_character(original, result.character, mass_rel=INERTIA_REL)
    assert any(n.element == "body" and "welded to the world" in n.message for n in result.report)


# -- import of a third-party humanoid ----------------------------------------------------------


@pytest.fixture(scope="module")
def dm_humanoid() -> tuple[mujoco.MjModel, ImportResult]:
    path = dm_control_humanoid()
    return mujoco.MjModel.from_xml_path(str(path)), import_mjcf(path)


def test_dm_control_humanoid_structure(dm_humanoid: tuple[mujoco.MjModel, ImportResult]) -> None:
    original, result = dm_humanoid
    character = result.character
    assert original.nbody - 1 == 16  # without the world body
    # head and hands have no joint (welded) and are merged into their parents.
    assert len(character.bodies) == 13
    assert character.root.name == "torso" and character.root.parent is None
    merged = {"head": "torso", "right_hand": "right_lower_arm", "left_hand": "left_lower_arm"}
    for body, host in merged.items():
        assert body not in {b.name for b in character.bodies}
        (note,) = [n for n in notes(result, "body")[body] if n.action == "converted"]
        assert f"merged into '{host}'" in note.message
    types = {b.name: b.joint.type for b in character.bodies[1:]}
    assert types == {
        "lower_waist": "universal",
        "pelvis": "hinge",
        "right_thigh": "ball",
        "right_shin": "hinge",
        "right_foot": "universal",
        "left_thigh": "ball",
        "left_shin": "hinge",
        "left_foot": "universal",
        "right_upper_arm": "universal",
        "right_lower_arm": "hinge",
        "left_upper_arm": "universal",
        "left_lower_arm": "hinge",
    }
    assert result.joint_map["right_thigh"] == ("right_hip_x", "right_hip_z", "right_hip_y")
    assert result.joint_map["right_foot"] == ("right_ankle_y", "right_ankle_x")
    assert [b.name for b in character.feet] == ["right_foot", "left_foot"]
    assert character.total_mass == pytest.approx(float(original.body_mass.sum()), rel=1e-9)
    for body in character.bodies:
        if body.name in merged.values():
            continue
        index = original.body(body.name).id
        assert body.mass == float(original.body_mass[index])
        assert body.inertia == tuple(original.body_inertia[index])
        assert body.inertia_quat == tuple(original.body_iquat[index])
        assert body.com == tuple(original.body_ipos[index])


def test_dm_control_humanoid_joints(dm_humanoid: tuple[mujoco.MjModel, ImportResult]) -> None:
    original, result = dm_humanoid
    c = result.character
    # swing cone: the largest |range| of the three hip hinges (-110 and -120 degrees).
    close(c.body("right_thigh").joint.limits, [(0.0, math.radians(110))])
    close(c.body("left_thigh").joint.limits, [(0.0, math.radians(120))])
    knee = c.body("right_shin").joint
    assert knee.axes == ((0.0, -1.0, 0.0),)
    close(knee.limits, [(math.radians(-160), math.radians(2))])
    assert knee.anchor == pytest.approx((0.0, 0.0, 0.02))
    assert knee.armature == pytest.approx(0.01)
    # torque limit = gear * max|ctrlrange| (ctrlrange -1..1); a ball takes its largest hinge's.
    assert knee.torque_limit == pytest.approx(80.0)
    assert c.body("right_thigh").joint.torque_limit == pytest.approx(120.0)
    assert c.body("right_foot").joint.torque_limit == pytest.approx(20.0)
    # gains from the torque limit and the inertia each joint moves: the original's mass-matrix
    # diagonal at its model pose (the ankles' second hinge moved to the first one's anchor, so
    # their inertia differs a little from the original's)
    data = mujoco.MjData(original)
    mujoco.mj_forward(original, data)
    mass_matrix = np.zeros((original.nv, original.nv))
    mujoco.mj_fullM(original, data, mass_matrix)
    for body in c.bodies[1:]:
        dofs = [original.joint(j).dofadr[0] for j in result.joint_map[body.name]]
        inertia = float(np.diag(mass_matrix)[dofs].max())
        rel = 0.25 if body.is_foot else 1e-6
        kp = default_kp(body.joint.torque_limit, inertia)
        assert body.joint.kp == pytest.approx(kp, rel=rel), body.name
        assert body.joint.kd == pytest.approx(critical_kd(body.joint.kp, inertia), rel=rel)
    assert knee.kp == pytest.approx(160.0)  # torque limit / 0.5 rad: fast enough for the shin
    # the abdomen carries the whole lower body (the tree is rooted at the torso): 8.8 kg m^2
    # needs more than 80 N m/rad for a 10 rad/s servo, and the report says so
    assert c.body("lower_waist").joint.kp == pytest.approx(876, rel=1e-3)
    assert c.body("pelvis").joint.kp == pytest.approx(603, rel=1e-3)
    for joint in ("abdomen_z", "abdomen_x"):
        assert any("raised" in n.message for n in notes(result, "joint")[joint]), joint
    ankle = c.body("left_foot").joint
    assert ankle.anchor == pytest.approx((0.0, 0.0, 0.08))  # the first hinge's anchor
    norm = math.sqrt(1.25)
    close(ankle.axes, [(0.0, 1.0, 0.0), (1 / norm, 0.0, 0.5 / norm)])


def test_dm_control_humanoid_report(dm_humanoid: tuple[mujoco.MjModel, ImportResult]) -> None:
    original, result = dm_humanoid
    joint_notes = notes(result, "joint")
    (hip,) = [n for n in joint_notes["right_hip_x"] if "ball joint" in n.message]
    assert hip.action == "approximated"
    for text in ("right_hip_z", "right_hip_y", "swing cone", "110 deg", "quaternion", "Euler"):
        assert text in hip.message
    assert any("torque limits 40, 40, 120" in n.message for n in joint_notes["right_hip_x"])
    (offset,) = [n for n in joint_notes["right_ankle_x"] if "anchor" in n.message]
    assert "'right_ankle_y'" in offset.message and "0.04 m" in offset.message
    assert any("stiffness 20" in n.message and "damping 5" in n.message
               for n in joint_notes["abdomen_z"])
    assert any("stiffness 10" in n.message for n in joint_notes["abdomen_y"])
    assert "floor" in notes(result, "geom")
    assert "world body" in notes(result, "geom")["floor"][0].message
    sensors = set(names(original, mujoco.mjtObj.mjOBJ_SENSOR, original.nsensor))
    assert set(notes(result, "sensor")) == sensors and len(sensors) == 34
    assert set(notes(result, "camera")) == {"back", "side", "egocentric"}
    assert set(notes(result, "light")) == {"top"}
    assert set(notes(result, "site")) == set(names(original, mujoco.mjtObj.mjOBJ_SITE,
                                                   original.nsite))
    actuators = notes(result, "actuator")
    assert set(actuators) == set(names(original, mujoco.mjtObj.mjOBJ_ACTUATOR, original.nu))
    assert all("converted to torque limit" in ns[0].message for ns in actuators.values())
    assert {"right_foot", "left_foot"} <= {n.name for n in result.report if "foot" in n.message}
    assert result.notes_about("right_ankle_x", element="joint")
    assert str(hip).startswith("joint 'right_hip_x' (approximated): ")


def test_dm_control_humanoid_nothing_silently_dropped(
    dm_humanoid: tuple[mujoco.MjModel, ImportResult],
) -> None:
    original, result = dm_humanoid
    kept_geoms = {g.name for b in result.character.bodies for g in b.geoms}
    noted = {n.name for n in result.report}
    for geom in names(original, mujoco.mjtObj.mjOBJ_GEOM, original.ngeom):
        assert geom in kept_geoms or geom in noted, geom
    mapped = {j for js in result.joint_map.values() for j in js}
    for joint in names(original, mujoco.mjtObj.mjOBJ_JOINT, original.njnt)[1:]:  # 0 is the root
        assert joint in mapped, joint


def test_dm_control_humanoid_builds_with_the_same_frames_and_mass_distribution(
    dm_humanoid: tuple[mujoco.MjModel, ImportResult],
) -> None:
    original, result = dm_humanoid
    build_model(result.character, WorldOptions(fixed_root=True))
    built = build_model(result.character)
    data_o, data_b = mujoco.MjData(original), mujoco.MjData(built)
    mujoco.mj_forward(original, data_o)
    mujoco.mj_forward(built, data_b)
    for body in result.character.bodies:
        i, j = original.body(body.name).id, built.body(body.name).id
        np.testing.assert_allclose(data_b.xpos[j], data_o.xpos[i], atol=1e-12)
        np.testing.assert_allclose(data_b.xquat[j], data_o.xquat[i], atol=1e-12)
    root_o, root_b = original.body("torso").id, built.body("torso").id
    np.testing.assert_allclose(data_b.subtree_com[root_b], data_o.subtree_com[root_o], atol=1e-12)

    def world_inertia(model, data, body_ids):
        """Mass, com and inertia about the com of rigidly joined bodies, in world axes."""
        masses = np.array([model.body_mass[b] for b in body_ids])
        coms = np.array([data.xipos[b] for b in body_ids])
        com = masses @ coms / masses.sum()
        total = np.zeros((3, 3))
        for b, m, c in zip(body_ids, masses, coms, strict=True):
            axes = data.ximat[b].reshape(3, 3)
            d = c - com
            total += axes @ np.diag(model.body_inertia[b]) @ axes.T
            total += m * (d @ d * np.eye(3) - np.outer(d, d))
        return masses.sum(), com, total

    for host, welded in (("torso", "head"), ("right_lower_arm", "right_hand")):
        expected = world_inertia(original, data_o, [original.body(host).id,
                                                    original.body(welded).id])
        got = world_inertia(built, data_b, [built.body(host).id])
        assert got[0] == pytest.approx(expected[0], rel=1e-12)
        np.testing.assert_allclose(got[1], expected[1], atol=1e-12)
        np.testing.assert_allclose(got[2], expected[2], atol=1e-12)
    # every kept geom sits where MuJoCo put it (fromto capsules, merged head and hands)
    for body in result.character.bodies:
        for geom in body.geoms:
            i, j = original.geom(geom.name).id, built.geom(geom.name).id
            np.testing.assert_allclose(data_b.geom_xpos[j], data_o.geom_xpos[i], atol=1e-12)
            np.testing.assert_allclose(data_b.geom_xmat[j], data_o.geom_xmat[i], atol=1e-12)
            np.testing.assert_allclose(built.geom_size[j], original.geom_size[i], atol=1e-15)


# -- other elements, approximations ------------------------------------------------------------

ODDITIES = """
<mujoco model="oddities">
  <asset><mesh name="wedge" vertex="0 0 0  .2 0 0  0 .1 0  0 0 .3"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 .1"/>
    <body name="ball_prop" pos="2 0 .1">
      <freejoint name="prop_free"/>
      <geom name="prop" type="sphere" size=".1"/>
    </body>
    <body name="hips" pos="0 0 1">
      <freejoint name="root"/>
      <geom name="hips_box" type="box" size=".1 .15 .05"/>
      <geom name="hips_visual" type="sphere" size=".12" contype="0" conaffinity="0"/>
      <body name="spine" pos="0 0 .1">
        <joint name="spine" type="ball" range="0 40"/>
        <geom name="spine_cyl" type="cylinder" size=".05 .15" pos="0 0 .15"/>
        <body name="neck" pos="0 0 .3">
          <joint name="neck_a" axis="1 0 0" armature=".01"/>
          <joint name="neck_b" axis="0 1 0" armature=".01"/>
          <joint name="neck_c" axis="0 0 1" armature=".01"/>
          <joint name="neck_d" axis="1 1 0" range="-10 10" armature=".01"/>
          <geom name="skull" type="ellipsoid" size=".08 .07 .1"/>
        </body>
      </body>
      <body name="leg" pos="0 -.1 -.05">
        <joint name="knee" axis="0 1 0" ref="10" range="-90 0" armature=".05"/>
        <geom name="shank_mesh" type="mesh" mesh="wedge"/>
        <body name="big_toe" pos="0 0 -.4">
          <joint name="toe_y" axis="0 1 0" range="-30 30" actuatorfrcrange="-5 5"/>
          <joint name="toe_x" axis="1 0 0"/>
          <geom name="toe_box" type="box" size=".05 .03 .02"/>
          <site name="toe_tip"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon><fixed name="tie"><joint joint="knee" coef="1"/><joint joint="toe_y" coef="-1"/></fixed>
  </tendon>
  <equality><joint name="lock" joint1="toe_x" joint2="toe_y"/></equality>
  <contact>
    <pair name="touch" geom1="hips_box" geom2="floor"/>
    <exclude name="no_self" body1="hips" body2="leg"/>
  </contact>
  <actuator>
    <position name="knee_servo" joint="knee" kp="50" ctrlrange="-1.5 0"/>
    <motor name="toe_motor" joint="toe_y" gear="3" forcerange="-4 4"/>
    <motor name="spine_motor" joint="spine" gear="1 0 0"/>
    <motor name="tendon_motor" tendon="tie" ctrlrange="-1 1"/>
  </actuator>
  <sensor><jointpos name="knee_angle" joint="knee"/></sensor>
  <keyframe><key name="home" time="0"/></keyframe>
</mujoco>
"""


def test_oddities_are_approximated_or_reported() -> None:
    result = import_mjcf(ODDITIES)
    c = result.character
    assert [b.name for b in c.bodies] == ["hips", "spine", "neck", "leg", "big_toe"]
    assert c.root.name == "hips"  # the free body with the larger subtree, not ball_prop
    assert [b.name for b in c.feet] == ["big_toe"]
    build_model(c, WorldOptions(fixed_root=True))
    build_model(c)

    spine = c.body("spine")
    assert spine.joint.type == "ball"
    close(spine.joint.limits, [(0.0, math.radians(40))])
    (cyl,) = spine.geoms
    assert cyl.shape == "capsule" and cyl.size == pytest.approx((0.05, 0.10, 0.0))
    neck = c.body("neck").joint
    assert neck.type == "ball"
    close(neck.limits, [(0.0, math.radians(10))])
    (skull,) = c.body("neck").geoms
    assert skull.shape == "box" and skull.size == pytest.approx((0.08, 0.07, 0.1))
    (shank,) = c.body("leg").geoms
    assert shank.shape == "box" and shank.name == "shank_mesh"
    knee = c.body("leg").joint
    close(knee.limits, [(math.radians(-100), math.radians(-10))])
    assert knee.armature == pytest.approx(0.05)
    assert knee.torque_limit == pytest.approx(50 * 1.5)  # servo: kp times the ctrlrange span
    toe = c.body("big_toe").joint
    assert toe.type == "universal"
    close(toe.limits, [(-math.radians(30), math.radians(30)), (-math.pi, math.pi)])
    assert toe.torque_limit == pytest.approx(5.0)  # 3 * 4 = 12, capped by actuatorfrcrange
    assert spine.joint.torque_limit == pytest.approx(100.0)  # unbounded motor -> default
    assert [g.name for g in c.root.geoms] == ["hips_box"]

    def message(name: str, element: str) -> str:
        found = [n.message for n in result.report if n.element == element and n.name == name]
        assert found, f"no note on {element} '{name}'"
        return " | ".join(found)

    assert "world body" in message("floor", "geom")
    assert "not part of the character tree" in message("ball_prop", "body")
    assert "prop_free" in message("ball_prop", "body")
    assert "visual-only" in message("hips_visual", "geom")
    assert "cylinder" in message("spine_cyl", "geom")
    assert "bounding box" in message("skull", "geom")
    assert "'wedge'" in message("shank_mesh", "geom")
    assert "4 joints" in message("neck_a", "joint")
    assert "ref" in message("knee", "joint")
    assert "(-pi, pi)" in message("toe_x", "joint")
    assert "default torque limit" in message("toe_x", "joint")
    assert "actuatorfrcrange" in message("toe_y", "joint")
    assert "unbounded" in message("spine_motor", "actuator")
    assert "tendon transmission" in message("tendon_motor", "actuator")
    assert "converted to torque limit" in message("toe_motor", "actuator")
    assert "approximated" in {n.action for n in result.report if n.name == "knee_servo"}
    for name, element in (("tie", "tendon"), ("lock", "equality"), ("touch", "pair"),
                          ("no_self", "exclude"), ("home", "keyframe"), ("knee_angle", "sensor"),
                          ("toe_tip", "site"), ("wedge", "mesh")):
        assert message(name, element)
    assert "taken as a foot" in message("big_toe", "body")


def test_planar_root_joints_are_replaced_by_a_free_root() -> None:
    xml = """
    <mujoco model="walker"><worldbody><body name="torso" pos="0 0 1">
      <joint name="rootx" type="slide" axis="1 0 0"/><joint name="rooty" axis="0 1 0"/>
      <geom type="capsule" size=".05 .2"/>
      <body name="thigh" pos="0 0 -.2"><joint name="hip" axis="0 1 0" range="-90 30"/>
        <geom type="capsule" size=".05 .2" pos="0 0 -.2"/></body>
    </body></worldbody></mujoco>"""
    result = import_mjcf(xml)
    assert [b.name for b in result.character.bodies] == ["torso", "thigh"]
    assert result.character.root.joint is None
    for joint in ("rootx", "rooty"):
        (note,) = notes(result, "joint")[joint]
        assert note.action == "approximated" and "root" in note.message
    assert result.character.body("thigh").geoms[0].name == ""  # unnamed geoms stay unnamed
    assert any("no feet" in n.message for n in result.report)
    build_model(result.character, WorldOptions(fixed_root=True))


def test_a_massless_fixed_base_gets_a_small_mass() -> None:
    xml = """
    <mujoco model="arm"><worldbody><body name="base" pos="0 0 1">
      <body name="link" pos="0 0 -.1"><joint name="shoulder" axis="0 1 0"/>
        <geom type="capsule" size=".03 .2" pos="0 0 -.2"/></body>
    </body></worldbody></mujoco>"""
    result = import_mjcf(xml)
    base = result.character.root
    assert base.name == "base" and base.mass == pytest.approx(1e-6)
    base_notes = {n.action: n.message for n in notes(result, "body")["base"]}
    assert "massless" in base_notes["approximated"]
    assert "fixed_root=True" in base_notes["info"]
    assert result.character.body("link").joint.limits == ()
    build_model(result.character, WorldOptions(fixed_root=True))


# -- bad input ---------------------------------------------------------------------------------


def test_malformed_xml_string_names_mujocos_message() -> None:
    with pytest.raises(ModelError, match="MJCF string") as caught:
        import_mjcf("<mujoco><worldbody><body name='a'></worldbody>")
    assert str(caught.value.__cause__) in str(caught.value)


def test_malformed_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco><worldbody><body name='a'></worldbody>", encoding="utf-8")
    with pytest.raises(ModelError, match="broken.xml") as caught:
        import_mjcf(path)
    assert str(caught.value.__cause__) in str(caught.value)


def test_missing_file_names_the_path(tmp_path: Path) -> None:
    path = tmp_path / "nowhere" / "humanoid.xml"
    with pytest.raises(ModelError, match="does not exist") as caught:
        import_mjcf(str(path))
    assert str(path) in str(caught.value)


def test_slide_joint_names_the_joint_and_body() -> None:
    xml = """
    <mujoco><worldbody><body name="base" pos="0 0 1"><freejoint/><geom size=".1"/>
      <body name="slider"><joint name="rail" type="slide" axis="0 0 1"/><geom size=".05"/></body>
    </body></worldbody></mujoco>"""
    with pytest.raises(ModelError, match="slide") as caught:
        import_mjcf(xml)
    assert "'rail'" in str(caught.value) and "'slider'" in str(caught.value)


def test_a_model_without_bodies_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "empty.xml"
    path.write_text("<mujoco><worldbody><geom type='plane' size='1 1 1'/></worldbody></mujoco>",
                    encoding="utf-8")
    with pytest.raises(ModelError, match="no bodies") as caught:
        import_mjcf(path)
    assert "empty.xml" in str(caught.value)


def test_default_kp_rule() -> None:
    assert default_kp(100.0) == pytest.approx(200.0)
    assert default_kp(0.1) == pytest.approx(5.0)
    assert default_kp(1e4) == pytest.approx(2000.0)
    assert default_kp(100.0, inertia=1.0) == pytest.approx(200.0)  # 10 rad/s needs only 100
    assert default_kp(100.0, inertia=5.0) == pytest.approx(500.0)  # a heavy load raises kp
    assert critical_kd(400.0, 1.0) == pytest.approx(40.0)
    # the inertia a joint moves: a 2 kg ball 0.5 m from its hinge, plus the armature
    arm = import_mjcf("""
    <mujoco><worldbody><body name="base"><body name="link">
      <joint name="j" axis="0 1 0" armature="0.1"/>
      <geom type="sphere" size="0.01" pos="0 0 -0.5" mass="2"/>
    </body></body></worldbody></mujoco>""").character
    expected = 2.0 * 0.25 + 0.4 * 2.0 * 0.01**2 + 0.1
    assert joint_inertias(arm)["link"] == pytest.approx(expected, rel=1e-9)
    assert arm.body("link").joint.kd == pytest.approx(critical_kd(arm.body("link").joint.kp,
                                                                  expected))
    with pytest.raises(ModelError, match="default torque limit"):
        import_mjcf(ODDITIES, default_torque_limit=0.0)


@pytest.mark.parametrize(("find", "replace", "expected"), [
    ('name="right_shoulder2" axis="0 -1 1"', 'name="right_shoulder2" axis="nan nan nan"',
     "joint 'right_shoulder2' has a non-finite axis (nan, nan, nan)"),
    ('<body name="right_upper_arm" pos="0 -.17 .06">',
     '<body name="right_upper_arm" pos="0 inf 0">',
     "body 'right_upper_arm' has a non-finite pos (0, inf, 0)"),
    # a negative armature made the joint-space inertia negative, and the default damping's
    # square root a bare ValueError (fuzz seed 7)
    ('name="right_shoulder2" axis="0 -1 1"', 'name="right_shoulder2" axis="0 -1 1" armature="-1"',
     "joint 'right_shoulder2' has a negative armature -1"),
    ('name="right_shoulder2" axis="0 -1 1"', 'name="right_shoulder2" axis="0 -1 1" damping="-2"',
     "joint 'right_shoulder2' has a negative damping -2"),
])
def test_non_finite_numbers_that_mujoco_compiles_are_refused_by_element(
        tmp_path: Path, find: str, replace: str, expected: str) -> None:
    """MuJoCo compiles a NaN axis or an infinite position; the import must not (fuzz seed 3)."""
    source = dm_control_humanoid()
    text = source.read_text()
    assert find in text
    path = tmp_path / "humanoid.xml"
    path.write_text(text.replace(find, replace))
    (tmp_path / "common").symlink_to(source.parent / "common")
    mujoco.MjModel.from_xml_path(str(path))  # MuJoCo itself accepts it
    with pytest.raises(ModelError) as caught:
        import_mjcf(path)
    assert str(caught.value) == f"{path}: {expected}"
