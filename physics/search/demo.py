"""The stand-in search problem until the jump exists: lift the right foot to a chosen height.

The humanoid stands on its left foot; Modulation-ed knee and hip trajectories lift the right
foot and hold it. Their apex angles are the exposed parameters, the cost is the accumulated
tracking torque multiplied by the fallen flag, and the objective is the right foot's highest
point (a rollout descriptor: no feedback channel gives a body height yet).
"""

from __future__ import annotations

from node_tree.graph import Graph


def lift_controller(hip_apex: float = 0.4, knee_apex: float = 0.4) -> Graph:
    """The lift network with its apexes exposed (the bounds are the initial sampling bounds)."""
    g = Graph(name="search demo: lift the right foot")
    g.add("stance", "StepFunction", keys=((0.0, 1.0),), periodic=False)  # left stance
    g.add("stance out", "ControlOutput", targets=[{"channel": "stance_state"}])
    g.link("stance", "stance out")
    g.add("shift", "SampledTrajectory", start=0.5, rate=1 / 1.5, samples=(0.0, 0.5))
    g.add("shift out", "ControlOutput", targets=[{"channel": "stance_swing_ratio"}])
    g.link("shift", "shift out")
    g.add("lift", "StepFunction", keys=((0.0, 0.0), (1.2, 1.0), (4.0, 0.0)), periodic=False)
    g.add("knee apex", "Constant", value=knee_apex)
    g.add("hip apex", "Constant", value=hip_apex)
    for joint in ("knee", "hip"):
        g.add(f"{joint} ramp", "SampledTrajectory", start=0.0, rate=2.0,
              samples=(0.0, 1.0, 1.0, 1.0, 1.0))
        g.add(f"{joint} curve", "Multiply")
        g.link(f"{joint} ramp", f"{joint} curve")
        g.link(f"{joint} apex", f"{joint} curve")
        g.add(joint, "Modulation")
        g.link("lift", f"{joint}.step")
        g.link(f"{joint} curve", f"{joint}.first")
    g.add("knee out", "ControlOutput",
          targets=[{"channel": "joint_angle", "target": "right_shin"}])
    g.link("knee", "knee out")
    g.add("hip out", "ControlOutput",  # hip flexion is a negative rotation about y
          targets=[{"channel": "joint_angle", "target": "right_thigh", "component": "y",
                    "scale": -1.0}])
    g.link("hip", "hip out")
    # cost network: effort, multiplied up by the time spent fallen (bad contacts included)
    g.add("torque", "Feedback", channel="total_torque")
    g.add("effort", "Accumulate")
    g.link("torque", "effort")
    g.add("fallen", "Feedback", channel="fallen")
    g.add("fallen time", "Accumulate")
    g.link("fallen", "fallen time")
    g.add("penalty scale", "Constant", value=1000.0)
    g.add("penalty", "Multiply")
    g.link("fallen time", "penalty")
    g.link("penalty scale", "penalty")
    g.add("one", "Constant", value=1.0)
    g.add("penalty factor", "Add")
    g.link("one", "penalty factor")
    g.link("penalty", "penalty factor")
    g.add("cost", "Multiply")
    g.link("effort", "cost")
    g.link("penalty factor", "cost")
    g.add("cost out", "Result", name="cost")
    g.link("cost", "cost out")
    g.expose("hip apex", "value", 0.3, 0.5)
    g.expose("knee apex", "value", 0.3, 0.5)
    return g
