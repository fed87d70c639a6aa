"""Errors of the Blender layer; like node_tree's, they name the nodes, arguments or files
involved."""

from __future__ import annotations

import re


class MotionNetError(Exception):
    """Base class of the add-on's own errors."""


class ConversionError(MotionNetError):
    """A Blender tree, F-curve or armature that has no node_tree/physics form: names the node.

    `nodes` are node names in the tree being converted, so the editor can mark them.
    """

    def __init__(self, message: str, nodes: tuple[str, ...] = ()) -> None:
        self.nodes = tuple(nodes)
        super().__init__(message)


class OpenCVMissingError(MotionNetError, OSError):
    """cv2 does not import (a Blender for which the extension bundles no OpenCV wheel, or the
    add-on run from source without it): says what needs it and how to install it. An OSError
    too (a library the system lacks): the operators and the CLI report a plot that cannot be
    written."""


class CharacterError(MotionNetError):
    """An object that is not a MotionNet character, or whose bones do not match its bodies."""


def blender_error_text(error: BaseException, limit: int = 300) -> str:
    """What went wrong in a Blender operator's RuntimeError, in one short line.

    Blender's message is its report lines, for a Python error the whole traceback, and last a
    "Location: <caller>:<line>" naming our own call, not the cause: keep the report lines, or
    the traceback's last line (the exception itself), and drop the rest."""
    lines = [line.strip() for line in str(error).strip().splitlines()]
    lines = [line for line in lines if line and not line.startswith("Location:")]
    if any("Traceback (most recent call last)" in line for line in lines):
        lines = lines[-1:]
    text = "; ".join(re.sub(r"^(Error: |Exception: )+", "", line) for line in lines)
    text = text or type(error).__name__
    return text if len(text) <= limit else text[:limit] + "..."
