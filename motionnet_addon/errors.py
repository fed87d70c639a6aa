"""Errors of the Blender layer; like node_tree's, they name the nodes involved."""

from __future__ import annotations


class MotionNetError(Exception):
    """Base class of the add-on's own errors."""


class ConversionError(MotionNetError):
    """A Blender tree, F-curve or armature that has no node_tree/physics form: names the node.

    `nodes` are node names in the tree being converted, so the editor can mark them.
    """

    def __init__(self, message: str, nodes: tuple[str, ...] = ()) -> None:
        self.nodes = tuple(nodes)
        super().__init__(message)


class CharacterError(MotionNetError):
    """An object that is not a MotionNet character, or whose bones do not match its bodies."""
