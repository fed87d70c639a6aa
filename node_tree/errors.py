"""Typed errors of the motion network engine; each names the nodes, sockets or JSON path."""

from __future__ import annotations


class NodeTreeError(Exception):
    """Base class of node_tree's errors."""


class SplineError(NodeTreeError, ValueError):
    """A spline or keyframe that cannot be evaluated: names the keyframe."""


class GraphError(NodeTreeError):
    """A graph that cannot run: names the node(s) and socket(s) involved.

    `nodes` and `sockets` carry the names so the Blender layer can mark the nodes in the editor.
    """

    def __init__(self, message: str, nodes: tuple[str, ...] = (),
                 sockets: tuple[str, ...] = ()) -> None:
        self.nodes = tuple(nodes)
        self.sockets = tuple(sockets)
        super().__init__(message)


class CycleError(GraphError):
    """Links form a cycle; the loop must close through the physics (a Feedback node)."""


class SocketKindError(GraphError):
    """A link joins sockets of incompatible kinds (e.g. a scalar into a step input)."""


class MissingInputError(GraphError):
    """A required input socket has no link."""


class UnknownChannelError(GraphError):
    """A control or feedback channel name that is not declared."""


class EvaluationError(GraphError):
    """A node whose value cannot be computed at a time, e.g. a period far below the time's
    resolution: names the node and the time. Raised while a network runs, so a run (take,
    search rollout) ends with it instead of an untyped arithmetic error."""


class ParameterError(NodeTreeError, ValueError):
    """An exposed parameter that does not exist, or a vector of the wrong length or bounds."""


class FormatError(NodeTreeError, ValueError):
    """A controller file that cannot be read: `path` is the JSON path of the first problem."""

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        super().__init__(f"{path}: {message}")
