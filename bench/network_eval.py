"""Motion network evaluation cost against the physics it drives, measured in the same run.

Prints `name: value` lines: `eval_us` for one evaluation of a walk-like network of 96 nodes
(eight limb units of step-modulated Bezier trajectories, feedback gains, switches and outputs),
`frame_physics_us` for the 20 controlled physics steps of one 60 Hz frame, and
`eval_share_of_frame`, their quotient (the target is below 0.25). `apply_us` is the turning of
one tick's control-channel values into controller targets (`NetworkController.targets_for`),
for the walk-like network's outputs plus one value of every other non-IK channel, and
`apply_share_of_frame` its share of the frame.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from motionnet.node_tree.graph import Graph  # noqa: E402
from motionnet.node_tree.network import ChannelKey, compile_graph  # noqa: E402
from motionnet.node_tree.spline import Keyframe, Spline, with_recalculated_handles  # noqa: E402
from motionnet.node_tree.values import Step  # noqa: E402
from motionnet.physics.control import Controller, ControlTargets  # noqa: E402
from motionnet.physics.network_control import NetworkController  # noqa: E402
from motionnet.physics.simulation import Simulation  # noqa: E402

JOINTS = ("left_thigh", "right_thigh", "left_shin", "right_shin", "left_upper_arm",
          "right_upper_arm", "left_forearm", "right_forearm")


def bezier(points) -> Spline:
    return with_recalculated_handles(Spline(tuple(Keyframe(t, v) for t, v in points)))


def walk_like_network() -> Graph:
    g = Graph(name="benchmark")
    g.add("stance", "StepFunction", keys=((0.0, 1.0), (0.35, 0.0), (0.7, 1.0)), periodic=True)
    g.add("other", "Not")
    g.link("stance", "other.step")
    for i, joint in enumerate(JOINTS):
        p = f"u{i}"
        g.add(f"{p} swing", "Trajectory",
              splines=(bezier([(0, 0.0), (0.3, 0.5 + 0.01 * i), (0.6, 0.2), (1.0, 0.0)]),))
        g.add(f"{p} stance", "Trajectory",
              splines=(bezier([(0, 0.1), (0.5, -0.2), (1.0, 0.1)]),))
        g.add(f"{p} mod", "Modulation")
        g.link("stance" if i % 2 else "other", f"{p} mod.step")
        g.link(f"{p} swing", f"{p} mod.first")
        g.link(f"{p} stance", f"{p} mod.second")
        g.add(f"{p} d", "Feedback", channel="com_position", component="x")
        g.add(f"{p} v", "Feedback", channel="com_velocity", component="x")
        g.add(f"{p} cd", "Constant", value=-0.3)
        g.add(f"{p} cv", "Constant", value=-0.2)
        g.add(f"{p} dterm", "Multiply")
        g.link(f"{p} d", f"{p} dterm.values")
        g.link(f"{p} cd", f"{p} dterm.values")
        g.add(f"{p} vterm", "Multiply")
        g.link(f"{p} v", f"{p} vterm.values")
        g.link(f"{p} cv", f"{p} vterm.values")
        g.add(f"{p} sum", "Add")
        for term in ("mod", "dterm", "vterm"):
            g.link(f"{p} {term}", f"{p} sum.values")
        g.add(f"{p} clamp", "Clamp", low=-1.2, high=1.2)
        g.link(f"{p} sum", f"{p} clamp")
        g.add(f"{p} out", "ControlOutput",
              targets=[{"channel": "joint_angle", "target": joint, "component": "y"}])
        g.link(f"{p} clamp", f"{p} out")
    return g


def channel_values(network_values: dict[ChannelKey, object]) -> dict[ChannelKey, object]:
    """The network's joint angles plus one value on every other channel but the IK ones, so the
    measurement walks each way a channel applies."""
    values = dict(network_values)
    values.update({
        ChannelKey("joint_offset", "left_shin", "y"): 0.1,
        ChannelKey("root_position", None, "z"): -0.02,
        ChannelKey("root_rotation", None, "y"): 0.05,
        ChannelKey("desired_com_velocity", None, "x"): 0.8,
        ChannelKey("toe_heel_ratio"): 0.6,
        ChannelKey("stance_swing_ratio"): 0.2,
        ChannelKey("stiffness"): 1.2,
        ChannelKey("stiffness", "left_thigh"): 0.9,
        ChannelKey("stance_state"): Step(1.0),
        ChannelKey("character_frame", "left_thigh"): Step(1.0),
        ChannelKey("gravity_compensation", "left_shin"): Step(1.0),
        ChannelKey("balance"): Step(0.0),
    })
    return values


def apply_seconds(graph: Graph, feedback: dict) -> float:
    """Median seconds of one application of a tick's channel values to controller targets."""
    sim = Simulation.default()
    driver = NetworkController(sim, compile_graph(graph))
    values = channel_values(driver.network.evaluate(0.1, feedback))
    apply = driver.targets_for
    times = []
    for _ in range(15):
        began = time.perf_counter()
        for _ in range(60):
            apply(values)
        times.append((time.perf_counter() - began) / 60)
    return statistics.median(times)


def main() -> None:
    graph = walk_like_network()
    network = compile_graph(graph)
    feedback = {"com_position": (0.05, 0.0, 1.0), "com_velocity": (1.1, 0.0, 0.0)}
    sim = Simulation.default()
    sim.controller = Controller(sim, ControlTargets())
    sim.run(0.5)
    evals, frames = [], []
    t = 0.0
    for _ in range(15):
        began = time.perf_counter()
        for _ in range(60):
            t += 1.0 / 60.0
            network.evaluate(t, feedback)
        evals.append((time.perf_counter() - began) / 60)
        began = time.perf_counter()
        for _ in range(3):
            sim.tick()
        frames.append((time.perf_counter() - began) / 3)
    eval_s = statistics.median(evals)
    frame_s = statistics.median(frames)
    print(f"network_nodes: {len(graph.nodes)}")
    print(f"eval_us: {eval_s * 1e6:.1f}")
    print(f"frame_physics_us: {frame_s * 1e6:.1f}")
    print(f"eval_share_of_frame: {eval_s / frame_s:.3f}")
    apply_s = apply_seconds(graph, feedback)
    print(f"apply_us: {apply_s * 1e6:.1f}")
    print(f"apply_share_of_frame: {apply_s / frame_s:.3f}")


if __name__ == "__main__":
    main()
