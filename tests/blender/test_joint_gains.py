"""The Simulation panel's joint gains: each joint's gains are properties of its list item, the
next run simulates them (`character_of`), out-of-bounds values are refused, they are saved with
the .blend and animated like any property, Reset restores, a new description a new list."""

from __future__ import annotations

import math
from pathlib import Path

import bpy
import numpy as np
import pytest
from motionnet.motionnet_addon.character import joint_gains
from motionnet.motionnet_addon.character.armature import character_of
from motionnet.motionnet_addon.character.operators import add_humanoid
from motionnet.motionnet_addon.io.operators import import_controller
from motionnet.motionnet_addon.simulation.panels import MOTIONNET_PT_joint_gains
from motionnet.motionnet_addon.simulation.runner import SimulationRunner
from motionnet.physics import character_json
from motionnet.physics.character import Joint
from motionnet.physics.humanoid import default_humanoid

STANDING = Path(__file__).resolve().parents[2] / "controllers" / "standing.json"


@pytest.fixture
def character(empty_file):
    obj = add_humanoid(bpy.context, new_scene=False)
    empty_file.motionnet.tree = import_controller(str(STANDING))
    assert joint_gains.in_sync(obj)  # made with its list
    return obj


def _joint(obj, body: str) -> Joint:
    """`body`'s joint in the character a run of `obj` simulates."""
    joint = character_of(obj).body(body).joint
    assert joint is not None
    return joint


def _run_gains(scene, body: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """kp, kd and torque limit of `body`'s joint DOFs in the controller of a new run."""
    runner = SimulationRunner.from_scene(scene, write_pose=False)
    index = runner.controller.controller.index
    dofs = index.joint(body).dofs
    assert runner.run(0.1).ok  # it runs with these gains
    return index.dof_kp[dofs].copy(), index.dof_kd[dofs].copy(), \
        index.dof_torque_limit[dofs].copy()


def test_the_list_shows_every_joint_with_its_gains(character):
    names = [item.name for item in character.motionnet_joint_gains]
    assert len(names) == 14 and names[0] == "torso" and "pelvis" not in names  # root: no joint
    thigh = character.motionnet_joint_gains["left_thigh"]
    assert (thigh.kp, thigh.torque_limit, thigh.kd_auto) == (600.0, 400.0, True)
    assert thigh.kd == pytest.approx(2 * math.sqrt(600.0), rel=1e-6)
    assert (thigh.default_kp, thigh.default_torque_limit, thigh.default_kd_auto) == \
        (600.0, 400.0, True)
    # unedited, the run simulates exactly the description
    assert character_of(character) == character_json.loads(character.motionnet.character_json)


def test_an_edit_changes_the_gains_and_the_next_run(character):
    scene = bpy.context.scene
    description = character.motionnet.character_json
    before = character_of(character)
    kp, kd, limits = _run_gains(scene, "left_thigh")
    assert kp.tolist() == [600.0] * 3 and limits.tolist() == [400.0] * 3

    item = character.motionnet_joint_gains["left_thigh"]
    item.kp = 250.3  # through the float32 field, stored as the decimal the UI shows
    assert _joint(character, "left_thigh").kp == 250.3
    assert _joint(character, "left_thigh").kd is None
    assert item.kd == pytest.approx(2 * math.sqrt(250.3), rel=1e-6)  # kd follows kp
    item.torque_limit = 150.0
    kp, kd, limits = _run_gains(scene, "left_thigh")
    assert kp.tolist() == [250.3] * 3
    assert kd.tolist() == [2 * math.sqrt(250.3)] * 3
    assert limits.tolist() == [150.0] * 3
    other_kp, _, _ = _run_gains(scene, "right_thigh")
    assert set(other_kp) == {600.0}

    item.kd = 12.5
    assert not item.kd_auto and _joint(character, "left_thigh").kd == 12.5
    assert set(_run_gains(scene, "left_thigh")[1]) == {12.5}
    item.kd_auto = True
    assert _joint(character, "left_thigh").kd is None
    item.kd_auto = False  # keeps today's damping, now as an explicit number
    assert _joint(character, "left_thigh").kd == pytest.approx(2 * math.sqrt(250.3))
    item.kd_auto = True
    # nothing else of the character moved, and the description is what it was made with
    after = character_of(character)
    for old, new in zip(before.bodies, after.bodies, strict=True):
        if old.name != "left_thigh":
            assert old == new
        else:
            assert new.joint == Joint(**{**vars(old.joint), "kp": 250.3, "torque_limit": 150.0})
    assert character.motionnet.character_json == description


def test_an_edited_gain_reaches_the_simulation(character):
    character.motionnet_joint_gains["right_shin"].kp = 321.5
    character.motionnet_joint_gains["right_shin"].kd = 7.25
    runner = SimulationRunner.from_scene(bpy.context.scene, write_pose=False)
    joint = runner.sim.character.body("right_shin").joint
    assert (joint.kp, joint.kd) == (321.5, 7.25)
    assert runner.sim.character.body("left_shin").joint == _joint(character, "left_shin")


@pytest.mark.parametrize(("field", "value"), [
    ("kp", -5.0), ("kp", 2.0e6), ("kp", math.nan), ("kp", math.inf),
    ("kd", -1.0), ("kd", math.nan), ("torque_limit", 0.0), ("torque_limit", -10.0),
    ("torque_limit", 1.0e6),
])
def test_values_outside_the_bounds_are_refused(character, field, value):
    before = character_of(character)
    item = character.motionnet_joint_gains["left_shin"]
    shown = getattr(item, field)
    auto = item.kd_auto
    setattr(item, field, value)
    assert getattr(item, field) == shown and item.kd_auto == auto
    assert character_of(character) == before


def test_the_gains_survive_saving_and_reloading(character, tmp_path):
    items = character.motionnet_joint_gains
    items["head"].kp = 20.0
    items["left_foot"].kd = 3.0
    items["right_hand"].torque_limit = 5.0
    character.motionnet_joint_gains_index = 4
    path = tmp_path / "gains.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = bpy.context.scene.motionnet.character
    assert obj is not None and joint_gains.in_sync(obj)
    items = obj.motionnet_joint_gains
    assert (items["head"].kp, items["left_foot"].kd, items["right_hand"].torque_limit) == \
        (20.0, 3.0, 5.0)
    assert not items["left_foot"].kd_auto and items["head"].kd_auto
    assert (items["head"].default_kp, items["left_foot"].default_kd_auto) == (100.0, True)
    assert obj.motionnet_joint_gains_index == 4
    assert (_joint(obj, "head").kp, _joint(obj, "left_foot").kd,
            _joint(obj, "right_hand").torque_limit) == (20.0, 3.0, 5.0)
    runner = SimulationRunner.from_scene(bpy.context.scene, write_pose=False)
    assert runner.sim.character.body("head").joint.kp == 20.0


def test_reset_restores_the_defaults(character):
    items = character.motionnet_joint_gains
    items["head"].kp = 20.0
    items["left_foot"].kd = 3.0
    items["right_hand"].torque_limit = 5.0
    assert bpy.ops.motionnet.joint_gains_reset() == {"FINISHED"}
    assert character_of(character) == default_humanoid()
    assert items["head"].kp == 100.0 and items["left_foot"].kd_auto
    assert joint_gains.reset(character) == 0  # nothing left to restore


def test_the_gains_animate_like_any_property(character):
    path = 'motionnet_joint_gains["head"].kp'
    assert character.keyframe_insert(path, frame=1)
    character.motionnet_joint_gains["head"].kp = 40.0
    assert character.keyframe_insert(path, frame=11)
    scene = bpy.context.scene
    scene.frame_set(1)
    assert _joint(character, "head").kp == 100.0
    scene.frame_set(11)
    assert _joint(character, "head").kp == 40.0


def test_another_character_gets_its_own_defaults(character):
    character.motionnet_joint_gains["torso"].kp = 1.0
    bigger = default_humanoid(height=2.0)
    character.motionnet.character_json = character_json.dumps(bigger)
    assert joint_gains.in_sync(character)  # the list is built again from it at once
    assert character_of(character) == bigger
    character.motionnet_joint_gains["torso"].kp = 1.0
    assert bpy.ops.motionnet.joint_gains_sync() == {"FINISHED"}
    assert bpy.ops.motionnet.joint_gains_reset() == {"FINISHED"}
    assert character_of(character) == bigger
    assert character.motionnet_joint_gains["torso"].default_kp == \
        pytest.approx(bigger.body("torso").joint.kp, rel=1e-7)


def test_an_out_of_date_list_is_not_applied(character):
    character.motionnet_joint_gains["torso"].kp = 1.0
    character.motionnet_joint_gains.remove(0)  # its rows changed
    assert not joint_gains.in_sync(character)
    assert character_of(character) == default_humanoid()
    assert bpy.ops.motionnet.joint_gains_sync() == {"FINISHED"}
    assert len(character.motionnet_joint_gains) == 14
    assert character.motionnet_joint_gains["torso"].kp == \
        default_humanoid().body("torso").joint.kp  # built again: the edit went with its row


class _Layout:
    """Records what a draw asks for, checking that every drawn property exists."""

    def __init__(self, log: list) -> None:
        self.log = log

    def _child(self, *args, **kwargs):
        return _Layout(self.log)

    row = column = split = _child

    def prop(self, data, name, **kwargs) -> None:
        assert name in data.bl_rna.properties, name
        self.log.append((data.name, name, getattr(data, name)))

    def label(self, text="", **kwargs) -> None:
        self.log.append(text)

    def operator(self, idname, **kwargs) -> None:
        module, name = idname.split(".")
        assert hasattr(getattr(bpy.ops, module), name), idname
        self.log.append(idname)

    def template_list(self, listtype, list_id, data, name, active_data, active_name, **kw):
        assert hasattr(bpy.types, listtype)
        for item in getattr(data, name):
            bpy.types.MOTIONNET_UL_joint_gains.draw_item(
                None, bpy.context, self, data, item, 0, active_data, active_name)


def test_the_panel_draws_the_list_and_the_active_joint(character):
    character.motionnet_joint_gains_index = 2
    log: list = []
    MOTIONNET_PT_joint_gains.draw(type("P", (), {"layout": _Layout(log)})(), bpy.context)
    rows = [entry for entry in log if isinstance(entry, tuple)]
    assert ("left_thigh", "kp", 600.0) in rows and ("left_hand", "torque_limit", 20.0) in rows
    assert rows[-4:] == [("right_thigh", "kp", 600.0),
                         ("right_thigh", "kd", pytest.approx(2 * math.sqrt(600.0))),
                         ("right_thigh", "kd_auto", True), ("right_thigh", "torque_limit", 400.0)]
    assert log[-1] == "motionnet.joint_gains_reset"
    character.motionnet_joint_gains.clear()  # out of date: a refresh button instead
    log.clear()
    MOTIONNET_PT_joint_gains.draw(type("P", (), {"layout": _Layout(log)})(), bpy.context)
    assert log == ["motionnet.joint_gains_sync"]
