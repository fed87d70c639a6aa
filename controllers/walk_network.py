"""The walk of thesis section 4.4 as a motion network, built in code; writes `walk.json`.

Run `python -m motionnet.controllers.walk_network` from the repository root to rewrite
`controllers/walk.json`. Everything that makes the humanoid walk is in the network (the physics
package has only the generic controllers):

- `stance` (figure 4.5): the stance state, high while the left foot is the stance foot. With
  `contact_steps` (the shipped walk) it is a GaitClock: SIMBICON's state switch, a step ends
  when the swing foot's ground force exceeds `contact_force` after `contact_phase` of the
  step, or at its full duration; otherwise a periodic step function of two steps. A standing
  start-up comes first (`walking` is low): both hips roll the pelvis toward the left foot,
  then the right foot takes the first step.
- speed: the exposed desired velocity is approached from `nominal_velocity` over
  `speed_ramp` seconds after the start-up; its offset from the nominal can also add lean and
  change the step duration (`lean_per_speed`, `duration_per_speed`).
- per leg, Modulation nodes play the stance trajectories (first input) over the leg's stance
  steps and the swing trajectories (second input) over its swing steps: hip pitch, knee and
  ankle pitch (figures 4.6-4.9, as joint angles the way SIMBICON keys them).
- SIMBICON balance feedback (figures 4.13, 4.14): the swing hip's target is
  theta = theta0 + cd*d + cv*(v - v_desired) in the sagittal plane and
  theta = theta0 + cd*d + cv*v in the coronal plane, d the COM offset from the stance ankle and
  v the COM velocity (character frame). A Switch on the stance state routes it to the swing
  leg; a scaled copy is added to the torso (root) lean. The stance ankle gets its own
  cd*d + cv*v term.
- constants for the generic controllers (figure 4.12): torso lean, desired velocity, the COM
  balance switch (off: SIMBICON's foot placement does the balancing) and its ratios, gravity
  compensation of the arms, tracking stiffness (the stance hip is left to the root rule).
- arm swing (figures 4.10, 4.11): one trajectory modulated by the stance state, inverted for
  the right arm; a constant forearm bend.

Signs (z up, x forward, y left): hip and shoulder flexion is a negative rotation about y, a
positive hip rotation about x moves the leg to the left; knee flexion is positive; ankle pitch
(first universal axis, component x of the channel) positive is toes down; a positive root
rotation about y leans forward. Swing hips and feet are tracked in the character frame.

The exposed parameters (for the sampling search) are listed with their bounds and a one-line
meaning in `EXPOSED`; the graph's description repeats them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..node_tree.graph import Graph
from ..node_tree.json_format import save
from ..node_tree.network import graph_with_parameters
from ..node_tree.parameters import read_parameter
from ..node_tree.spline import Keyframe, Spline, with_recalculated_handles
from .network_builder import Knots, NetworkBuilder, joint, spline

WALK_JSON = Path(__file__).resolve().parent / "walk.json"

SIDES = ("left", "right")


@dataclass(frozen=True)
class WalkParameters:
    """The numbers of the walk; knots are (phase 0..1 of the step, value in rad)."""

    step_duration: float = 0.2718  # s, one step; the gait period is two steps
    start_time: float = 0.7  # s, the standing start-up before the first (left-stance) step
    start_sway: float = 0.042  # rad, both hips roll the pelvis toward the left foot
    lean: float = 0.062  # rad, forward pelvis lean (root rotation about y)
    desired_velocity: float = 1.0  # m/s, v_desired of the sagittal feedback
    swing_hip: Knots = ((0.0, -0.43), (0.25, -0.695), (0.5, -0.445), (0.75, -0.1205),
                        (1.0, -0.2986))
    swing_knee: Knots = ((0.0, 0.8), (0.25, 1.0468), (0.5, 0.469), (0.75, 0.121), (1.0, 0.079))
    swing_ankle: Knots = ((0.0, 0.09), (0.25, -0.1937), (0.6, -0.108), (1.0, -0.095))
    stance_knee: Knots = ((0.0, 0.1073), (0.5, 0.226), (1.0, 0.1324))
    stance_ankle: Knots = ((0.0, -0.1337), (0.5, -0.031), (1.0, -0.1605))
    swing_hip_out: float = -0.13  # rad, coronal swing-hip base angle, away from the body
    sagittal_cd: float = -0.438  # rad/m: flexion (foot forward) per metre of COM ahead
    sagittal_cv: float = -0.275  # rad/(m/s): flexion per m/s above the desired velocity
    coronal_cd: float = 0.3957  # rad/m: abduction toward the side the COM is on
    coronal_cv: float = 0.2526  # rad/(m/s)
    ankle_cd: float = -0.0425  # rad/m: stance-ankle toes-down per metre of COM ahead
    ankle_cv: float = -0.1622  # rad/(m/s)
    torso_feedback: float = 0.0111  # share of the swing-hip feedback added to the root lean
    heading_gain: float = 1.0  # root yaw toward heading 0, per rad of heading
    stiffness: float = 1.0  # global tracking stiffness multiplier
    swing_stiffness: float = 0.8422  # swing hip and knee stiffness multiplier
    stance_hip_stiffness: float = 1.0  # stance hip (the root rule adds the pelvis torque)
    stance_ankle_stiffness: float = 1.0  # stance ankle: lower lets the foot follow the ground
    start_ankle_stiffness: float = 0.3  # both ankles during the start-up: soft on a slope
    start_balance: bool = True  # the COM balance force during the start-up
    start_toe_heel_ratio: float = 0.5  # COM target along the feet during the start-up
    start_shift: float = 0.2  # stance-swing ratio reached during the start-up
    toe_heel_ratio: float = 0.5  # for the COM balance force, which the walk leaves off
    stance_swing_ratio: float = 0.5
    arm_swing: Knots = ((0.0, -0.25), (1.0, 0.25))  # left arm during left stance, front to back
    elbow: float = 0.3  # rad, forearm bend
    # SIMBICON's state switch: a step ends when the swing foot carries `contact_force` after
    # `contact_phase` of the step, or at its full duration; False: purely time-periodic steps
    contact_steps: bool = True
    contact_phase: float = 0.5477
    contact_force: float = 20.0  # N
    # speed control: the desired velocity is reached from `nominal_velocity` (the speed the
    # start-up and the trajectories are tuned for) over `speed_ramp` s after the start-up, and
    # shifts the lean and the step duration by these amounts per m/s away from it
    nominal_velocity: float = 1.0  # m/s
    speed_ramp: float = 2.0  # s; 0: the desired velocity applies from the start
    lean_per_speed: float = -0.0366  # rad per m/s
    duration_per_speed: float = -0.0006  # s per m/s (contact-timed steps only)

    def replace(self, **changes: Any) -> WalkParameters:
        return dataclasses.replace(self, **changes)


# (node, parameter path, low, high, meaning): the control points and gains the search varies
TIMED_STEPS: tuple[tuple[str, str, float, float, str], ...] = (
    ("stance", "keys[1].time", 0.45, 1.2, "end of the first step (s); step duration = "
     "this minus the start-up time"),
    ("stance", "keys[2].time", 0.7, 1.8, "end of the gait period (s): two steps after the "
     "start-up"),
)
CONTACT_STEPS: tuple[tuple[str, str, float, float, str], ...] = (
    ("nominal step duration", "value", 0.2, 0.8, "longest step at the nominal velocity (s): "
     "a step ends at this duration unless the swing foot lands first"),
    ("stance", "min_phase", 0.2, 0.95, "phase of the step after which a swing-foot contact "
     "ends it"),
    ("stance", "threshold", 5.0, 200.0, "swing-foot ground force that ends a step (N)"),
    ("lean per speed", "value", -0.3, 0.3, "extra forward lean per m/s of desired velocity "
     "above the nominal (rad per m/s)"),
    ("duration per speed", "value", -0.3, 0.3, "step duration change per m/s of desired "
     "velocity above the nominal (s per m/s)"),
)
EXPOSED: tuple[tuple[str, str, float, float, str], ...] = (
    ("lean", "value", -0.1, 0.3, "forward lean of the pelvis (rad)"),
    ("desired velocity", "value[0]", -0.5, 2.0, "v_desired of the sagittal feedback (m/s)"),
    ("swing hip trajectory", "splines[0].keys[0].value", -1.2, 0.4,
     "swing hip pitch at lift-off (rad, negative flexes)"),
    ("swing hip trajectory", "splines[0].keys[1].value", -1.4, 0.2,
     "swing hip pitch at a quarter of the swing (rad)"),
    ("swing hip trajectory", "splines[0].keys[2].value", -1.2, 0.4,
     "swing hip pitch at mid-swing (rad)"),
    ("swing hip trajectory", "splines[0].keys[3].value", -1.0, 0.6,
     "swing hip pitch at three quarters of the swing (rad)"),
    ("swing hip trajectory", "splines[0].keys[4].value", -1.0, 0.6,
     "swing hip pitch at strike (rad)"),
    ("swing knee trajectory", "splines[0].keys[0].value", 0.0, 1.6, "swing knee at lift-off"),
    ("swing knee trajectory", "splines[0].keys[1].value", 0.2, 2.0,
     "swing knee apex, a quarter into the swing (rad): sets the foot clearance"),
    ("swing knee trajectory", "splines[0].keys[2].value", 0.0, 1.6, "swing knee at mid-swing"),
    ("swing knee trajectory", "splines[0].keys[3].value", 0.0, 1.2,
     "swing knee at three quarters of the swing"),
    ("swing knee trajectory", "splines[0].keys[4].value", 0.0, 0.8, "swing knee at strike"),
    ("swing ankle trajectory", "splines[0].keys[0].value", -0.6, 0.8,
     "swing foot pitch at lift-off (rad, character frame, positive toes down)"),
    ("swing ankle trajectory", "splines[0].keys[1].value", -0.8, 0.4,
     "swing foot pitch early in the swing: toes up for clearance"),
    ("swing ankle trajectory", "splines[0].keys[3].value", -0.8, 0.4,
     "swing foot pitch at strike"),
    ("stance knee trajectory", "splines[0].keys[0].value", -0.05, 0.8, "stance knee at strike"),
    ("stance knee trajectory", "splines[0].keys[1].value", -0.05, 0.8, "stance knee mid-stance"),
    ("stance knee trajectory", "splines[0].keys[2].value", -0.05, 0.8,
     "stance knee at push-off"),
    ("stance ankle trajectory", "splines[0].keys[0].value", -0.5, 0.5,
     "stance foot pitch target at strike (rad, character frame)"),
    ("stance ankle trajectory", "splines[0].keys[2].value", -0.5, 0.8,
     "stance foot pitch target at push-off"),
    ("swing hip out", "value", -0.4, 0.3, "coronal swing hip base angle, outward (rad)"),
    ("sagittal cd", "value", -1.5, 0.5, "sagittal gain on the COM offset d (rad/m)"),
    ("sagittal cv", "value", -1.5, 0.5, "sagittal gain on v - v_desired (rad per m/s)"),
    ("coronal cd", "value", -0.5, 1.5, "coronal gain on the COM offset d (rad/m)"),
    ("coronal cv", "value", -0.5, 1.5, "coronal gain on the COM velocity (rad per m/s)"),
    ("ankle cd", "value", -1.0, 1.0, "stance ankle gain on the COM offset (rad/m)"),
    ("ankle cv", "value", -1.0, 1.0, "stance ankle gain on the COM velocity (rad per m/s)"),
    ("torso feedback scale", "value", -1.0, 1.0,
     "share of the swing-hip feedback added to the pelvis lean"),
    ("swing stiffness", "value", 0.2, 2.0, "stiffness multiplier of the swing hip and knee"),
    ("stance ankle stiffness", "value", 0.1, 1.5, "stiffness multiplier of the stance ankle"),
    ("start sway", "splines[0].keys[1].value", -0.2, 0.05,
     "start-up hip roll that moves the pelvis toward the left foot (rad, negative)"),
    ("arm swing trajectory", "splines[0].keys[0].value", -1.0, 1.0,
     "shoulder pitch at the start of the arm's stance-side step (rad)"),
)


def exposed(p: WalkParameters) -> tuple[tuple[str, str, float, float, str], ...]:
    """The exposed parameters of the walk built from `p`: its step timing, then the rest."""
    return (CONTACT_STEPS if p.contact_steps else TIMED_STEPS) + EXPOSED


def describe(p: WalkParameters) -> str:
    timing = ("steps that end when the swing foot lands (SIMBICON's state switch, a GaitClock) "
              "or at their longest duration" if p.contact_steps
              else "steps timed by the stance step function")
    lines = [f"SIMBICON-style walk of thesis 4.4 for the default humanoid: a standing start-up, "
             f"then {timing}, swing-leg trajectories with SIMBICON feedback on the swing hip. "
             f"Exposed parameters (node:path [low, high]):"]
    lines += [f"- {node}:{path} [{low:g}, {high:g}]: {meaning}"
              for node, path, low, high, meaning in exposed(p)]
    return "\n".join(lines)


def build_walk_network(p: WalkParameters = WalkParameters()) -> Graph:
    """The walk network for parameters `p`."""
    g = Graph(name="walk", description=describe(p))
    period = 2.0 * p.step_duration
    t0 = p.start_time

    build = NetworkBuilder(g)
    output, combine, constant = build.output, build.combine, build.constant
    switch, modulation = build.switch, build.modulation

    # -- gait clock: a standing start-up, then steps; high = left stance ---------------------
    g.add("walking", "StepFunction", label="low during the standing start-up",
          keys=((0.0, 0.0), (t0, 1.0)), periodic=False)
    # -- desired velocity: from the nominal one to the wanted one over the ramp ---------------
    constant("desired velocity", (p.desired_velocity, 0.0, 0.0))
    g.add("desired forward velocity", "SeparateVector")
    g.link("desired velocity", "desired forward velocity")
    g.add("speed change", "Subtract")
    g.link("desired forward velocity.x", "speed change.a")
    g.link(constant("nominal velocity", p.nominal_velocity), "speed change.b")
    if p.speed_ramp > 0.0:
        g.add("speed ramp", "Trajectory", label="0 to 1 after the start-up",
              splines=(with_recalculated_handles(Spline((
                  Keyframe(t0, 0.0, "LINEAR"), Keyframe(t0 + p.speed_ramp, 1.0, "LINEAR")))),))
        combine("speed offset", "Multiply", "speed change", "speed ramp")
    else:
        combine("speed offset", "Add", "speed change")
    combine("forward velocity", "Add", "nominal velocity", "speed offset")

    if p.contact_steps:
        g.add("stance", "GaitClock", label="stance state (high: left stance)", start=t0,
              duration=p.step_duration, min_phase=p.contact_phase,
              threshold=p.contact_force, first_high=True)
        g.link(g.add("right foot force", "Feedback", channel="right_foot_force").id,
               "stance.end_high")
        g.link(g.add("left foot force", "Feedback", channel="left_foot_force").id,
               "stance.end_low")
        g.link(combine("step duration", "Add",
                       constant("nominal step duration", p.step_duration),
                       combine("step duration change", "Multiply", "speed offset",
                               constant("duration per speed", p.duration_per_speed))),
               "stance.duration")
    else:
        g.add("stance", "StepFunction", label="stance state (high: left stance)",
              keys=((t0, 1.0), (t0 + p.step_duration, 0.0), (t0 + period, 1.0)),
              periodic=True)
    g.add("right stance", "Not")
    g.link("stance", "right stance")
    g.add("always", "StepFunction", keys=((0.0, 1.0),), periodic=False)
    output("stance out", switch("stance state", "walking", "stance", "always"),
           {"channel": "stance_state"})
    leg_stance = {"left": "stance", "right": "right stance"}
    leg_swing = {"left": "right stance", "right": "stance"}

    # -- trajectories (one node each, shared by both legs) -------------------------------------
    for name, knots in (("swing hip", p.swing_hip), ("swing knee", p.swing_knee),
                        ("swing ankle", p.swing_ankle), ("stance knee", p.stance_knee),
                        ("stance ankle", p.stance_ankle), ("arm swing", p.arm_swing)):
        g.add(f"{name} trajectory", "Trajectory", splines=(spline(knots),))
    g.add("start sway", "Trajectory", label="start-up hip roll (absolute time)",
          splines=(spline(((0.0, 0.0), (0.8 * t0, -p.start_sway), (t0, -p.start_sway))),))
    constant("zero", 0.0)
    constant("one", 1.0)
    constant("mirror", -1.0)
    constant("standing knee", p.stance_knee[-1][1])

    # -- SIMBICON feedback: d and v of the COM, character frame ------------------------------
    for quantity, channel in (("d", "com_position"), ("v", "com_velocity")):
        for axis in ("x", "y"):
            g.add(f"{quantity} {axis}", "Feedback", channel=channel, component=axis)
    g.add("v x - desired", "Subtract")
    g.link("v x", "v x - desired.a")
    g.link("forward velocity", "v x - desired.b")
    for plane, d, v, cd, cv in (
            ("sagittal", "d x", "v x - desired", p.sagittal_cd, p.sagittal_cv),
            ("coronal", "d y", "v y", p.coronal_cd, p.coronal_cv),
            ("ankle", "d x", "v x", p.ankle_cd, p.ankle_cv)):
        combine(f"{plane} feedback", "Add",
                combine(f"{plane} cd*d", "Multiply", d, constant(f"{plane} cd", cd)),
                combine(f"{plane} cv*v", "Multiply", v, constant(f"{plane} cv", cv)))
    constant("swing hip out", p.swing_hip_out)
    combine("swing hip out right", "Multiply", "swing hip out", "mirror")

    # -- stiffness: global, the swing leg's, the stance hip's and ankle's ----------------------
    output("stiffness out", constant("stiffness", p.stiffness), {"channel": "stiffness"})
    constant("swing stiffness", p.swing_stiffness)
    constant("stance hip stiffness", p.stance_hip_stiffness)
    constant("stance ankle stiffness", p.stance_ankle_stiffness)
    constant("start ankle stiffness", p.start_ankle_stiffness)

    # -- legs ----------------------------------------------------------------------------------
    for side in SIDES:
        stance_step, swing_step = leg_stance[side], leg_swing[side]
        thigh, shin, foot = f"{side}_thigh", f"{side}_shin", f"{side}_foot"
        # sagittal hip: the swing trajectory plus the sagittal feedback while swinging
        pitch = combine(
            f"{side} hip pitch", "Add",
            modulation(f"{side} hip base", stance_step, "zero", "swing hip trajectory"),
            switch(f"{side} sagittal feedback", swing_step, "sagittal feedback"))
        output(f"{side} hip pitch out", switch(f"{side} hip pitch gated", "walking", pitch),
               joint(thigh, "y"))
        # coronal hip: the base angle plus the coronal feedback while swinging
        roll = switch(f"{side} hip roll", swing_step, combine(
            f"{side} coronal", "Add",
            "swing hip out" if side == "left" else "swing hip out right", "coronal feedback"))
        output(f"{side} hip roll out", switch(f"{side} hip roll gated", "walking", roll,
                                              "start sway"), joint(thigh, "x"))
        # the swing hip is tracked in the character frame, the stance hip by the root rule;
        # during the start-up both are, to sway the pelvis over the left foot
        output(f"{side} hip frame out", switch(f"{side} hip frame", "walking", swing_step,
                                               "always"),
               {"channel": "character_frame", "target": thigh})
        output(f"{side} hip stiffness out", switch(
            f"{side} hip stiffness", "walking",
            switch(f"{side} hip stiffness walking", swing_step, "swing stiffness",
                   "stance hip stiffness"), "one"), {"channel": "stiffness", "target": thigh})
        # knee
        knee = modulation(f"{side} knee", stance_step, "stance knee trajectory",
                          "swing knee trajectory")
        output(f"{side} knee out", switch(f"{side} knee gated", "walking", knee,
                                          "standing knee"), joint(shin))
        output(f"{side} knee stiffness out",
               switch(f"{side} knee stiffness", swing_step, "swing stiffness", "one"),
               {"channel": "stiffness", "target": shin})
        # ankle pitch (feet are tracked in the character frame), stance feedback added
        ankle = combine(
            f"{side} ankle pitch", "Add",
            modulation(f"{side} ankle base", stance_step, "stance ankle trajectory",
                       "swing ankle trajectory"),
            switch(f"{side} ankle feedback", stance_step, "ankle feedback"))
        output(f"{side} ankle out", switch(f"{side} ankle gated", "walking", ankle),
               joint(foot, "x"))
        output(f"{side} ankle stiffness out", switch(
            f"{side} ankle stiffness", "walking",
            switch(f"{side} ankle stiffness walking", stance_step, "stance ankle stiffness",
                   "one"), "start ankle stiffness"), {"channel": "stiffness", "target": foot})

    # -- torso: lean plus a share of the feedback, heading held --------------------------------
    constant("lean", p.lean)
    constant("torso feedback scale", p.torso_feedback)
    output("root pitch out", combine(
        "root pitch", "Add", "lean",
        combine("speed lean", "Multiply", "speed offset",
                constant("lean per speed", p.lean_per_speed)),
        combine("torso sagittal", "Multiply", "sagittal feedback", "torso feedback scale")),
        {"channel": "root_rotation", "component": "y"})
    output("root roll out",
           combine("torso coronal", "Multiply", "coronal feedback", "torso feedback scale"),
           {"channel": "root_rotation", "component": "x", "scale": -1.0})
    g.add("heading", "Feedback", channel="heading")
    output("root yaw out", combine("root yaw", "Multiply", "heading",
                                   constant("heading gain", -p.heading_gain)),
           {"channel": "root_rotation", "component": "z"})

    # -- generic controllers: the COM balance force and its ratios ------------------------------
    # on during the start-up only (it holds the COM over the feet while the hips sway the
    # pelvis toward the left foot); SIMBICON's foot placement balances the walk
    g.add("balance while walking", "StepFunction", keys=((0.0, 0.0),), periodic=False)
    g.add("balance at start-up", "StepFunction",
          keys=((0.0, 1.0 if p.start_balance else 0.0),), periodic=False)
    output("balance out", switch("balance", "walking", "balance while walking",
                                 "balance at start-up"), {"channel": "balance"})
    constant("zero velocity", (0.0, 0.0, 0.0))
    output("desired velocity out",
           switch("desired COM velocity", "walking", "desired velocity", "zero velocity"),
           {"channel": "desired_com_velocity"})
    constant("start toe heel ratio", p.start_toe_heel_ratio)
    output("toe heel out", switch("toe heel ratio", "walking",
                                  constant("walking toe heel ratio", p.toe_heel_ratio),
                                  "start toe heel ratio"), {"channel": "toe_heel_ratio"})
    g.add("start shift", "Trajectory", label="start-up COM target toward the left foot",
          splines=(spline(((0.0, 0.0), (0.8 * t0, p.start_shift), (t0, p.start_shift))),))
    output("stance swing out", switch("stance swing ratio", "walking",
                                      constant("walking stance swing ratio",
                                               p.stance_swing_ratio), "start shift"),
           {"channel": "stance_swing_ratio"})

    # -- arms: swing opposite the legs, inverted for the right arm; forearm offset ------------
    arm = modulation("arm", "stance", "arm swing trajectory", combine(
        "arm swing reversed", "Multiply", "arm swing trajectory", "mirror"))
    output("arm out", switch("arm gated", "walking", arm),
           joint("left_upper_arm", "y"), joint("right_upper_arm", "y", -1.0))
    output("elbow out", constant("elbow", p.elbow),
           joint("left_forearm"), joint("right_forearm"))
    output("arm gravity out", "always", *(
        {"channel": "gravity_compensation", "target": f"{side}_{part}"}
        for side in SIDES for part in ("upper_arm", "forearm")))

    for node, path, low, high, _ in exposed(p):
        g.expose(node, path, low, high)
    return g


def set_desired_velocity(graph: Graph, velocity: float) -> Graph:
    """A copy of the walk `graph` whose desired forward velocity is `velocity` (m/s)."""
    vector = []
    for parameter in graph.exposed:
        value = read_parameter(graph.node(parameter.node), parameter.path)
        if (parameter.node, parameter.path) == ("desired velocity", "value[0]"):
            value = float(velocity)
        vector.append(value)
    return graph_with_parameters(graph, vector)


def main() -> None:
    save(build_walk_network(), WALK_JSON)
    print(f"wrote {WALK_JSON}")


if __name__ == "__main__":
    main()
