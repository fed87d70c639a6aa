"""Balance and reach (thesis figure 3.7) as a motion network, built in code; writes `reach.json`.

Run `python -m motionnet.controllers.reach_network` from the repository root to rewrite
`controllers/reach.json`. The character shifts its COM over the left foot (the COM balance
controller with the stance state on the left and a rising stance-swing ratio), lifts the right
leg, holds the left arm horizontal in the character frame and reaches with the right hand for
targets: the `reach target` trajectory's three curves (x, y, z in the character frame, metres,
constant interpolation) hold one target per key, so an animator moves a target by moving its key
in the Graph Editor, and adds targets by adding keys. The reach is solved by the IK of the
`effector_position` channel; the arms are gravity compensated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..node_tree.graph import Graph
from ..node_tree.json_format import save
from ..node_tree.spline import Keyframe, Spline
from .network_builder import Knots, NetworkBuilder, joint

REACH_JSON = Path(__file__).resolve().parent / "reach.json"
UPPER_BODY = ("torso", "head", "left_upper_arm", "left_forearm", "left_hand",
              "right_upper_arm", "right_forearm", "right_hand")


@dataclass(frozen=True)
class ReachParameters:
    shift_time: float = 1.5  # s to move the COM over the left foot
    stance_swing_ratio: float = 0.5  # how far over the left foot the COM goes
    lift_start: float = 2.0  # s, the right leg starts to lift
    lift_time: float = 1.0  # s
    swing_hip: float = -0.5  # rad, right hip flexion of the lifted leg
    swing_knee: float = 0.9  # rad
    reach_start: float = 3.5  # s, the first target
    hold: float = 2.0  # s per target
    # targets in the character frame (x forward, y left, z up; origin at the pelvis' floor
    # projection), reachable by the right hand from the standing torso
    targets: tuple[tuple[float, float, float], ...] = (
        (0.35, -0.25, 1.1), (0.30, -0.40, 1.25), (0.40, -0.15, 0.95), (0.25, -0.35, 1.35),
        (0.45, -0.25, 1.15))

    hand_down: tuple[float, float, float] = (0.0, -0.22, 0.85)  # the right hand at rest

    def target_times(self) -> list[float]:
        return [self.reach_start + k * self.hold for k in range(len(self.targets))]


def _held(times: list[float], values: list[float]) -> Spline:
    """A constant-interpolation curve: each value held from its time to the next key."""
    return Spline(tuple(Keyframe(t, v, "CONSTANT") for t, v in zip(times, values, strict=True)))


def describe(p: ReachParameters) -> str:
    return ("Balance on the left foot and reach with the right hand (thesis figure 3.7). The "
            f"'reach target' trajectory holds {len(p.targets)} targets (x, y, z in metres, "
            f"character frame), one every {p.hold:g} s from {p.reach_start:g} s: move a key to "
            "move a target. Exposed parameters: the first target's x, y and z [bounds in the "
            "file], the stance-swing ratio (how far the COM goes over the stance foot).")


def build_reach_network(p: ReachParameters = ReachParameters()) -> Graph:
    """The balance-and-reach network for parameters `p`."""
    g = Graph(name="reach", description=describe(p))
    b = NetworkBuilder(g)

    # -- stand on the left foot: the COM over it, then the right leg up ----------------------
    b.steps("left stance", ((0.0, 1.0),), label="the left foot is the stance foot")
    b.output("stance out", "left stance", {"channel": "stance_state"})
    b.output("balance out", "left stance", {"channel": "balance"})
    shift: Knots = ((0.5, 0.0), (0.5 + p.shift_time, p.stance_swing_ratio))
    b.output("stance swing out", b.trajectory("shift", shift, label="COM over the left foot"),
             {"channel": "stance_swing_ratio"})
    lift_end = p.lift_start + p.lift_time
    b.output("right hip out", b.trajectory("lift hip", ((p.lift_start, 0.0),
                                                         (lift_end, p.swing_hip))),
             joint("right_thigh", "y"))
    b.output("right knee out", b.trajectory("lift knee", ((p.lift_start, 0.1),
                                                          (lift_end, p.swing_knee))),
             joint("right_shin"))

    # -- arms: the left one horizontal in the character frame, the right hand reaching -----
    b.output("left arm out", b.trajectory(
        "left arm raise", ((p.lift_start, 0.0), (p.reach_start, 0.5 * math.pi))),
        joint("left_upper_arm", "x"))
    b.output("left arm frame out", b.steps("arm in character frame",
                                           ((0.0, 0.0), (p.lift_start, 1.0))),
             {"channel": "character_frame", "target": "left_upper_arm"})
    # the first key is the hand hanging at the side, where it is before the reach
    times = [0.0] + p.target_times()
    points = (p.hand_down,) + p.targets
    g.add("reach target", "Trajectory", label="right hand targets (character frame)",
          splines=tuple(_held(times, [point[axis] for point in points]) for axis in range(3)))
    b.output("reach out", "reach target",
             {"channel": "effector_position", "target": "right_hand"})
    b.steps("always", ((0.0, 1.0),))
    b.output("gravity out", "always", *({"channel": "gravity_compensation", "target": body}
                                         for body in UPPER_BODY))

    g.expose("reach target", "splines[0].keys[1].value", 0.2, 0.5)
    g.expose("reach target", "splines[1].keys[1].value", -0.45, -0.1)
    g.expose("reach target", "splines[2].keys[1].value", 0.9, 1.4)
    g.expose("shift", "splines[0].keys[1].value", 0.2, 0.8)
    return g


def main() -> int:
    save(build_reach_network(), REACH_JSON)
    print(f"wrote {REACH_JSON}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
