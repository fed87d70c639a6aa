"""The current output value of every node while a simulation runs (the thesis's teaching use).

The runner publishes plain strings here after each tick and the nodes draw them; nothing is
written into the node tree, so a running simulation neither triggers tree updates nor leaves
undo steps behind.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ...node_tree.values import Step

if TYPE_CHECKING:  # for annotations only: nothing here calls Blender (NO_BPY in test_layering)
    import bpy

_VALUES: dict[int, dict[str, str]] = {}


def format_value(value: object) -> str:
    """A short display form: 0.123, (0.1, 0.2, 0.3), high/low with the step's interval."""
    if value is None:
        return "-"
    if isinstance(value, Step):
        state = "high" if value.high else "low"
        if math.isfinite(value.start) and math.isfinite(value.end):
            return f"{state} [{value.start:.2f}, {value.end:.2f})"
        return state
    if isinstance(value, tuple):
        return "(" + ", ".join(f"{v:.3f}" for v in value) + ")"
    if isinstance(value, (int, float)):
        return f"{value:.3f}"
    return str(value)


def publish(tree: bpy.types.NodeTree, values: dict[str, str]) -> None:
    _VALUES[tree.session_uid] = dict(values)


def clear(tree: bpy.types.NodeTree | None = None) -> None:
    if tree is None:
        _VALUES.clear()
    else:
        _VALUES.pop(tree.session_uid, None)


def text(tree: bpy.types.NodeTree, node_name: str) -> str | None:
    return _VALUES.get(tree.session_uid, {}).get(node_name)
