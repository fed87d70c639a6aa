"""A few verbs for building controller graphs in code: constants, trajectories, operations and
control outputs, each one node with its links, so a controller reads like its figure."""

from __future__ import annotations

from ..node_tree.graph import Graph
from ..node_tree.spline import Keyframe, Spline, with_recalculated_handles

Knots = tuple[tuple[float, float], ...]


def spline(knots: Knots) -> Spline:
    """A smooth (auto-clamped Bezier) spline through the (time, value) knots."""
    keys = tuple(Keyframe(float(t), float(v)) for t, v in knots)
    return with_recalculated_handles(Spline(keys))


def joint(target: str, component: str | None = None, scale: float = 1.0) -> dict:
    """A joint-angle control target (component x/y/z of a universal or ball joint)."""
    return {"channel": "joint_angle", "target": target, "component": component, "scale": scale}


class NetworkBuilder:
    """Adds nodes to `graph`; every method returns the node's name, to link it further."""

    def __init__(self, graph: Graph) -> None:
        self.graph = graph

    def output(self, node: str, source: str, *targets: dict) -> str:
        self.graph.add(node, "ControlOutput", targets=list(targets))
        self.graph.link(source, node)
        return node

    def combine(self, node: str, kind: str, *sources: str) -> str:
        self.graph.add(node, kind)
        for source in sources:
            self.graph.link(source, node)
        return node

    def _two_way(self, kind: str, node: str, step: str, first: str,
                 second: str | None = None) -> str:
        self.graph.add(node, kind)
        self.graph.link(step, f"{node}.step")
        self.graph.link(first, f"{node}.first")
        if second is not None:
            self.graph.link(second, f"{node}.second")
        return node

    def switch(self, node: str, step: str, first: str, second: str | None = None) -> str:
        return self._two_way("Switch", node, step, first, second)

    def modulation(self, node: str, step: str, first: str, second: str | None = None) -> str:
        return self._two_way("Modulation", node, step, first, second)

    def constant(self, node: str, value: float | tuple[float, float, float]) -> str:
        self.graph.add(node, "Constant", value=value)
        return node

    def trajectory(self, node: str, knots: Knots, label: str = "") -> str:
        self.graph.add(node, "Trajectory", label=label, splines=(spline(knots),))
        return node

    def steps(self, node: str, keys: tuple[tuple[float, float], ...], periodic: bool = False,
              label: str = "") -> str:
        self.graph.add(node, "StepFunction", label=label, keys=keys, periodic=periodic)
        return node

    def feedback(self, node: str, channel: str, component: str | None = None) -> str:
        if component is None:
            self.graph.add(node, "Feedback", channel=channel)
        else:
            self.graph.add(node, "Feedback", channel=channel, component=component)
        return node
