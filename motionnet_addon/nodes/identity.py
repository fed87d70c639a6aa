"""What identifies MotionNet's trees and nodes (their idnames and labels), and the switch that
holds their `update()` calls while a tree is built or converted. Kept apart from the node classes
(tree.py) so that conversion and properties can use it without importing them."""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager

import bpy

from ...node_tree.kinds import GROUP_KINDS, KINDS

TREE_IDNAME = "MotionNetTree"
_suspended = 0


@contextmanager
def updates_suspended() -> Iterator[None]:
    """Building or converting a tree calls `update()` for every change; do it once after."""
    global _suspended
    _suspended += 1
    try:
        yield
    finally:
        _suspended -= 1


def updates_are_suspended() -> bool:
    return _suspended > 0


def node_idname(kind_name: str) -> str:
    return f"MotionNet{kind_name}Node"


def kind_label(kind_name: str) -> str:
    """"StepFunction" -> "Step Function"."""
    return re.sub(r"(?<=[a-z])(?=[A-Z])", " ", kind_name)


def is_motionnet_node(node: bpy.types.Node) -> bool:
    return getattr(node, "kind_name", None) in KINDS


def group_interface(tree: bpy.types.NodeTree, kind_name: str) -> tuple[tuple[str, str], ...]:
    """The (name, kind) sockets of a group tree's GroupInput or GroupOutput node."""
    for node in tree.nodes:
        if getattr(node, "kind_name", "") == kind_name:
            return tuple((item.name, item.kind) for item in node.interface)
    return ()


# -- tree updates: group sockets, link kinds, errors on nodes ----------------------------
def motionnet_trees() -> list[bpy.types.NodeTree]:
    return [tree for tree in bpy.data.node_groups if tree.bl_idname == TREE_IDNAME]


def sync_all_group_sockets() -> None:
    with updates_suspended():
        for tree in motionnet_trees():
            for node in tree.nodes:
                if getattr(node, "kind_name", "") in GROUP_KINDS:
                    node.sync_sockets()

