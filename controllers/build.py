"""Build the controllers MotionNet ships, as node_tree graphs, and write them as JSON.

Run from the repository root: `python -m motionnet.controllers.build` (rewrites the files of
CONTROLLERS: standing.json and search_demo.json; the walk, jump and reach have their own
builders, `python -m motionnet.controllers.walk_network` and so on).
tests/blender/test_cli.py::test_shipped_controllers_are_what_the_builder_makes checks the files
are what this builds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..node_tree.graph import Graph
from ..node_tree.json_format import save
from ..node_tree.spline import CyclesModifier, Keyframe, Spline, recalculate_handles

FOLDER = Path(__file__).resolve().parent


FPS = 60.0  # the rate of the scenes MotionNet makes: splines are stored as frames of it


def spline_in_frames(keys: tuple[Keyframe, ...], **settings: Any) -> Spline:
    """A spline whose keys are given in frames, with Blender's handles, in seconds.

    Blender keeps F-curves in float32 frames and computes auto handles there; building the
    spline the same way makes the file exactly what the Graph Editor holds, so a shipped
    controller survives JSON -> Blender -> JSON bit for bit.
    """
    spline = Spline(recalculate_handles(keys, **settings), **settings)

    def seconds(key: Keyframe) -> Keyframe:
        if key.handle_left is None or key.handle_right is None:  # Keyframe fills them in
            raise ValueError(f"spline_in_frames: the key at frame {key.time} has no handles")
        return Keyframe(key.time / FPS, key.value, key.interpolation,
                        (key.handle_left[0] / FPS, key.handle_left[1]),
                        (key.handle_right[0] / FPS, key.handle_right[1]),
                        key.handle_left_type, key.handle_right_type, key.easing)

    return Spline(tuple(seconds(k) for k in spline.keyframes), spline.extrapolation,
                  spline.cycles, spline.auto_smoothing)


def _arm_swing() -> Spline:
    """A slow forward raise of both arms and back, every 4 s."""
    keys = (Keyframe(0.0, 0.0), Keyframe(2.0 * FPS, 0.5), Keyframe(4.0 * FPS, 0.0))
    return spline_in_frames(keys, cycles=CyclesModifier("REPEAT", "REPEAT", 0, 0))


def standing() -> Graph:
    """Standing balance (thesis 3.2 and 4.3): the COM balance controller on, the COM over the
    middle of the feet, a torso lean against the COM velocity (an ankle-and-hip strategy),
    elbows slightly bent and a slow arm raise that the balance has to absorb."""
    g = Graph(name="standing", description="standing balance with a slow arm raise; "
              "takes pushes of about 120 N for 0.2 s at the torso")
    g.add("balance on", "StepFunction", label="balance", keys=((0.0, 1.0),), periodic=False)
    g.add("balance", "ControlOutput", targets=[{"channel": "balance"}])
    g.link("balance on", "balance")

    g.add("toe heel", "Constant", label="toe/heel ratio", value=0.45)
    g.add("toe heel out", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    g.link("toe heel", "toe heel out")

    g.add("arm swing", "Trajectory", splines=(_arm_swing(),))
    g.add("arm gain", "Constant", value=1.0)
    g.add("arm", "Multiply")
    g.link("arm swing", "arm")
    g.link("arm gain", "arm")
    g.add("arms", "ControlOutput", targets=[  # shoulder flexion is a negative y rotation
        {"channel": "joint_angle", "target": "left_upper_arm", "component": "y", "scale": -1.0},
        {"channel": "joint_angle", "target": "right_upper_arm", "component": "y",
         "scale": -1.0}])
    g.link("arm", "arms")

    g.add("elbow bend", "Constant", value=0.3)
    g.add("elbows", "ControlOutput", targets=[
        {"channel": "joint_angle", "target": "left_forearm"},
        {"channel": "joint_angle", "target": "right_forearm"}])
    g.link("elbow bend", "elbows")

    g.add("com velocity", "Feedback", channel="com_velocity", component="x")
    g.add("lean gain", "Constant", value=-0.05)
    g.add("lean", "Multiply")
    g.link("com velocity", "lean")
    g.link("lean gain", "lean")
    g.add("lean limit", "Clamp", low=-0.1, high=0.1)
    g.link("lean", "lean limit")
    g.add("torso", "ControlOutput", targets=[
        {"channel": "root_rotation", "component": "y"}])
    g.link("lean limit", "torso")

    g.add("fallen", "Feedback", channel="fallen")
    g.add("time fallen", "Accumulate")
    g.link("fallen", "time fallen")
    g.add("cost", "Result", name="time fallen")
    g.link("time fallen", "cost")

    g.expose("toe heel", "value", 0.3, 0.6)
    g.expose("arm gain", "value", 0.0, 1.5)
    g.expose("lean gain", "value", -0.2, 0.0)
    return g


def search_demo(hip_apex: float = 0.4, knee_apex: float = 0.4) -> Graph:
    """The stand-in search problem of `search_demo_spec.json`: lift the right foot to a chosen
    height. The humanoid stands on its left foot; Modulation-ed knee and hip trajectories lift
    the right foot and hold it. Their apex angles are the exposed parameters (the bounds are the
    initial sampling bounds), the cost is the accumulated tracking torque multiplied by the
    fallen flag, and the objective is the right foot's highest point (a rollout descriptor)."""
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


CONTROLLERS = {"standing": standing, "search_demo": search_demo}


def main() -> int:
    for name, build in CONTROLLERS.items():
        path = FOLDER / f"{name}.json"
        save(build(), path)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
