"""Play for an objective: the archive interpolated (`ParameterisedController.parameters_for`)
into a copy of the controller ("<name> @ <objective>"), made the scene's controller so Simulate
and Bake Take run it; the animator's own tree is never modified."""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import bpy

from ...node_tree.errors import NodeTreeError
from ...node_tree.json_format import dumps, graph_from_dict
from ...node_tree.network import graph_with_parameters
from ...physics.search import ParameterisedController
from ..errors import MotionNetError
from ..nodes.convert import graph_to_tree, remove_trees, tree_to_graph
from ..nodes.fcurves import scene_fps

if TYPE_CHECKING:
    import numpy as np

    from ...node_tree.graph import Graph



PLAYED_OBJECTIVE = "motionnet_played_objective"  # ID properties of a play copy


PLAYED_FROM = "motionnet_played_from"


PLAYED_HASH = "motionnet_played_hash"


# -- play for an objective ---------------------------------------------------------------------
def parse_objective(text: str, count: int) -> tuple[float, ...]:
    """"0.09" or "0.1, 0.2" -> floats; ValueError says how many values are expected."""
    try:
        values = tuple(float(v) for v in text.replace(";", ",").split(",") if v.strip())
    except ValueError:
        values = ()
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ValueError(f"objective '{text}': expected 1 number" if count == 1 else
                         f"objective '{text}': expected {count} numbers separated by commas")
    return values


def played_graph(controller: ParameterisedController,
                 objective: Sequence[float]) -> tuple[Graph, np.ndarray]:
    """The parameterised controller's graph for `objective`, and the parameter vector."""

    vector = controller.parameters_for(objective)
    return graph_with_parameters(graph_from_dict(controller.controller), vector), vector


def _graph_hash(tree: bpy.types.NodeTree, fps: float) -> str:
    return hashlib.sha256(dumps(tree_to_graph(tree, fps)).encode()).hexdigest()


def is_untouched_play_copy(tree: bpy.types.NodeTree | None, fps: float) -> bool:
    """A play copy nobody edited since Play made it (so the next Play may replace it)."""

    if tree is None or PLAYED_HASH not in tree:
        return False
    try:
        return _graph_hash(tree, fps) == tree[PLAYED_HASH]
    except (NodeTreeError, MotionNetError):
        return False


def play_objective(scene: bpy.types.Scene, controller: ParameterisedController,
                   objective: Sequence[float]) -> tuple[bpy.types.NodeTree, np.ndarray]:
    """A copy of the controller with the interpolated parameters, as the scene's controller.

    The node layout is taken over from the scene's current tree when it is the same controller.
    The previous play copy is removed only if nobody edited it; the animator's trees never are.
    Returns (the new tree, the parameter vector).
    """

    fps = scene_fps(scene)
    graph, vector = played_graph(controller, objective)
    previous = scene.motionnet.tree
    label = ", ".join(f"{v:.4g}" for v in objective)
    tree = graph_to_tree(graph, fps, name=f"{graph.name} @ {label}")
    same = previous is not None and previous.controller_name == graph.name
    try:
        source = previous.get(PLAYED_FROM, previous.name) if same else graph.name
        if same:
            for node in tree.nodes:
                old = previous.nodes.get(node.name)
                if old is not None:  # absolute: frames make `location` relative
                    node.location_absolute = old.location_absolute
        tree[PLAYED_OBJECTIVE] = [float(v) for v in objective]
        tree[PLAYED_FROM] = source
        tree[PLAYED_HASH] = _graph_hash(tree, fps)
        replace = is_untouched_play_copy(previous, fps)
        scene.motionnet.tree = tree
    except BaseException:
        remove_trees([tree])
        raise
    if replace and previous.users == 0:
        remove_trees([previous])
    return tree, vector
