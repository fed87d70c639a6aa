"""The one list operator (`motionnet.list_edit`) on the robot joint map, the keyed pushes and
the retarget map: add, remove and move rows, the active row clamped, and a refused edit that
leaves the list as it was."""

from __future__ import annotations

import bpy
import pytest
from motionnet.motionnet_addon.character.operators import add_humanoid
from motionnet.motionnet_addon.mocap import retarget as mocap
from motionnet.motionnet_addon.ui import list_ops


@pytest.fixture
def character(empty_file):
    obj = add_humanoid(bpy.context, new_scene=False)
    assert empty_file.motionnet.character == obj
    return obj


def _edit(name: str, action: str, index: int = -1) -> set[str]:
    return bpy.ops.motionnet.list_edit(list=name, action=action, index=index)


def _rows(owner, collection: str, field: str, index: str) -> tuple[list, int]:
    return [getattr(item, field) for item in getattr(owner, collection)], getattr(owner, index)


def test_robot_joints_add_move_remove_and_clamp(character):
    robot = character.motionnet_robot
    assert len(robot.joints) == 0
    assert not bpy.ops.motionnet.robot_joint_remove.poll()  # nothing to remove yet
    character.data.bones.active = character.data.bones["head"]
    for _ in range(3):
        assert _edit("robot_joints", "ADD") == {"FINISHED"}
    assert _rows(robot, "joints", "name", "joint_index") == (
        ["head_x", "head_x.2", "head_x.3"], 2)
    assert [item.motor_id for item in robot.joints] == [1, 2, 3]
    assert _edit("robot_joints", "MOVE_UP") == {"FINISHED"}  # the active row, it follows
    assert _rows(robot, "joints", "name", "joint_index") == (
        ["head_x", "head_x.3", "head_x.2"], 1)
    assert _edit("robot_joints", "MOVE_DOWN", index=0) == {"FINISHED"}  # another row
    assert _rows(robot, "joints", "name", "joint_index") == (
        ["head_x.3", "head_x", "head_x.2"], 1)
    robot.joint_index = 2
    assert _edit("robot_joints", "REMOVE") == {"FINISHED"}  # the last row: index clamped
    assert _rows(robot, "joints", "name", "joint_index") == (["head_x.3", "head_x"], 1)
    assert _edit("robot_joints", "REMOVE", index=0) == {"FINISHED"}  # the active row shifts
    assert _rows(robot, "joints", "name", "joint_index") == (["head_x"], 0)
    assert bpy.ops.motionnet.robot_joint_remove() == {"FINISHED"}  # the panel's operator
    assert _rows(robot, "joints", "name", "joint_index") == ([], 0)


def test_keyed_pushes_through_the_generic_operator(character):
    scene = bpy.context.scene
    settings = scene.motionnet
    settings.push_force, settings.push_duration = 90.0, 0.25
    for frame in (10, 20, 30):
        scene.frame_set(frame)
        assert _edit("pushes", "ADD") == {"FINISHED"}
    assert _rows(settings, "pushes", "frame", "push_index") == ([10, 20, 30], 2)
    assert tuple(settings.pushes[0].force) == pytest.approx((90.0, 0.0, 0.0))
    assert settings.pushes[0].duration == pytest.approx(0.25)
    assert _edit("pushes", "MOVE_UP", index=1) == {"FINISHED"}
    assert _rows(settings, "pushes", "frame", "push_index") == ([20, 10, 30], 2)
    assert _edit("pushes", "REMOVE", index=2) == {"FINISHED"}
    assert _rows(settings, "pushes", "frame", "push_index") == ([20, 10], 1)
    settings.character = None  # no character: no owner, the panel's + greys out
    assert not bpy.ops.motionnet.push_add.poll()
    with pytest.raises(RuntimeError, match="'pushes' is not available"):
        _edit("pushes", "ADD")
    assert _rows(settings, "pushes", "frame", "push_index") == ([20, 10], 1)


def test_retarget_map_rows_and_json_follow_the_edits(character):
    owner = character.motionnet_retarget
    assert owner.json == ""
    assert _edit("retarget_map", "ADD") == {"FINISHED"}  # an empty map starts from CMU
    preset = list(mocap.CMU_MAP.items())
    assert [(i.joint, i.body) for i in owner.items] == preset + [("", "")]
    assert owner.active_index == len(preset)
    assert list(mocap.map_from_json(owner.json).items()) == preset  # the empty row is not
    assert _edit("retarget_map", "MOVE_DOWN", index=0) == {"FINISHED"}
    assert list(mocap.map_from_json(owner.json).items()) == [preset[1], preset[0]] + preset[2:]
    assert _edit("retarget_map", "REMOVE", index=1) == {"FINISHED"}
    assert list(mocap.map_from_json(owner.json).items()) == [preset[1]] + preset[2:]


@pytest.mark.parametrize(("name", "collection", "field", "index"), [
    ("robot_joints", "joints", "name", "joint_index"),
    ("pushes", "pushes", "frame", "push_index"),
    ("retarget_map", "items", "joint", "active_index"),
])
def test_a_refused_edit_changes_nothing(character, name, collection, field, index):
    owner = list_ops.LISTS[name].owner(bpy.context)
    for _ in range(2):
        assert _edit(name, "ADD") == {"FINISHED"}
    setattr(owner, index, 0)
    before = _rows(owner, collection, field, index)
    size = len(before[0])
    with pytest.raises(RuntimeError, match=f"has no row {size}"):
        _edit(name, "REMOVE", index=size)
    with pytest.raises(RuntimeError, match="cannot move up"):
        _edit(name, "MOVE_UP", index=0)
    with pytest.raises(RuntimeError, match="cannot move down"):
        _edit(name, "MOVE_DOWN", index=size - 1)
    assert _rows(owner, collection, field, index) == before


def test_an_unknown_list_is_named_with_the_known_ones(empty_file):
    with pytest.raises(RuntimeError, match="no list 'nope'; lists: .*robot_joints"):
        _edit("nope", "ADD")
    assert {"targets", "interface", "exposed", "retarget_map", "robot_joints",
            "pushes"} <= set(list_ops.LISTS)


def test_node_lists_keep_their_sockets_and_tree_check(empty_file):
    from motionnet.motionnet_addon.nodes.tree import TREE_IDNAME, node_idname

    tree = bpy.data.node_groups.new("group", TREE_IDNAME)
    node = tree.nodes.new(node_idname("GroupInput"))
    with bpy.context.temp_override(node=node):
        assert not bpy.ops.motionnet.target_add.poll()  # targets are a ControlOutput's
        for _ in range(3):
            assert bpy.ops.motionnet.interface_add() == {"FINISHED"}
        assert [s.name for s in node.outputs] == ["value", "value 2", "value 3"]
        assert _edit("interface", "MOVE_UP") == {"FINISHED"}  # the sockets follow the rows
        assert [s.name for s in node.outputs] == ["value", "value 3", "value 2"]
        assert node.interface_index == 1
        assert bpy.ops.motionnet.interface_remove() == {"FINISHED"}
        assert [s.name for s in node.outputs] == ["value", "value 2"]
        assert node.interface_index == 1
