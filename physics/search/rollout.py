"""One rollout: a controller with a parameter vector, simulated for a few seconds.

Runs in worker processes, so the task and the outcome are plain picklable data: the
controller travels as JSON text and is compiled once per process. Any project error in a
rollout (a graph that does not compile, a controller naming a joint the character lacks, a
divergence, a NaN channel) ends that rollout as a failure with its error recorded; it never
aborts the search.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ...node_tree.errors import NodeTreeError
from ...node_tree.graph import Graph
from ...node_tree.json_format import loads
from ...node_tree.network import compile_graph

# `from .. import module`: the layering checker reads `from ..x import` as a sibling package
from .. import errors, network_control, simulation

_compiled: dict[str, Graph] = {}


@dataclass(frozen=True)
class RolloutTask:
    """Everything a worker needs; pickles (text, floats and names only)."""

    index: int
    controller_text: str
    parameters: tuple[float, ...]
    seconds: float
    objective_names: tuple[str, ...]
    cost_name: str
    network_texts: tuple[str, ...] = ()


@dataclass(frozen=True)
class RolloutOutcome:
    """What one rollout achieved; `descriptors` are the motion descriptors saved with it."""

    index: int
    objective: tuple[float, ...]
    cost: float
    fallen: bool
    descriptors: dict = field(default_factory=dict)
    error: str = ""


def _graph(text: str) -> Graph:
    graph = _compiled.get(text)
    if graph is None:
        if len(_compiled) > 8:
            _compiled.clear()
        graph = _compiled[text] = loads(text)
    return graph


def _body(name: str) -> str:
    return name.split(":", 1)[1]


# what a rollout may raise for its controller and parameters: the project's typed errors, and
# the arithmetic a huge or NaN number provokes in the stdlib and numpy
ROLLOUT_FAILURES = (NodeTreeError, errors.PhysicsError, ValueError, ArithmeticError)


def run_rollout(task: RolloutTask) -> RolloutOutcome:
    """Simulate the task; a fall, a divergence or any project error is a failure
    (fallen=True, `error` says what happened)."""
    try:
        return _simulate(task)
    except ROLLOUT_FAILURES as failure:  # before or after the ticks: nothing was measured
        return RolloutOutcome(task.index, (math.nan,) * len(task.objective_names), math.nan,
                              True, {}, f"{type(failure).__name__}: {failure}")


def _simulate(task: RolloutTask) -> RolloutOutcome:
    base = compile_graph(_graph(task.controller_text))
    network = base.with_parameters(task.parameters)
    extras = [compile_graph(_graph(text)) for text in task.network_texts]
    sim = simulation.Simulation.default()
    controller = network_control.NetworkController(sim, network)
    sim.controller = controller
    bodies = sorted({_body(n) for n in task.objective_names if ":" in n} | {"right_foot"})
    rest = {body: float(sim.body_position(body)[2]) for body in bodies}
    highest = dict.fromkeys(bodies, 0.0)
    fallen, error = False, ""
    ticks = int(round(task.seconds * sim.animation_hz))
    try:
        for _ in range(ticks):
            sim.tick()
            for extra in extras:
                extra.evaluate(sim.time, controller.feedback)
            for body in bodies:
                highest[body] = max(highest[body], float(sim.body_position(body)[2]) - rest[body])
            fallen = fallen or sim.has_fallen()
    except ROLLOUT_FAILURES as failure:  # what was measured until then is kept
        fallen, error = True, f"{type(failure).__name__}: {failure}"
    results = dict(network.result_values())
    for extra in extras:
        results.update(extra.result_values())
    descriptors: dict[str, Any] = {f"max_height:{b}": highest[b] for b in bodies}
    descriptors |= {f"final_height:{b}": float(sim.body_position(b)[2]) - rest[b]
                    for b in bodies}
    descriptors |= {"com_final": [float(v) for v in sim.com_position()],
                    "seconds": float(sim.time)}
    descriptors |= {name: _plain(value) for name, value in results.items()}
    objective = tuple(float(_scalar(descriptors.get(name, math.nan)))
                      for name in task.objective_names)
    cost = float(_scalar(results.get(task.cost_name, math.nan)))
    if not all(math.isfinite(v) for v in (*objective, cost)):
        fallen = True
    return RolloutOutcome(task.index, objective, cost, fallen, descriptors, error)


def _scalar(value: Any) -> float:
    return value[0] if isinstance(value, tuple | list) else value


def _plain(value: Any) -> float | list[float]:
    return [float(v) for v in value] if isinstance(value, tuple | list) else float(value)
