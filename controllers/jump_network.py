"""The standing forward jump as a motion network, built in code; writes `jump.json`.

Run `python -m motionnet.controllers.jump_network` from the repository root to rewrite
`controllers/jump.json`. The jump of thesis 4.1/4.2 with no external force on the body: only
the joints push. Phases, on the network's clock (seconds):

- stand, then crouch: hips flex, knees bend, the torso leans forward and the arms swing back;
  the COM balance controller holds the COM over the front of the feet.
- push: legs and ankles extend while the arms swing forward and up; the stiffness-multiplier
  trajectory makes the character stiff for the push (thesis 4.1: "stiff before jumping, then
  less stiff during flight, then gradually stiffer to the default value for landing").
- flight: balance off; the hips flex and the knees bend to bring the feet forward.
- landing: a Compare on the foot forces (after take-off) switches to the landing posture
  with the COM balance controller on, and the stiffness rises back to 1.

Signs as in walk_network: hip and shoulder flexion is a negative rotation about y, knee
flexion positive, ankle pitch positive is toes down (feet tracked in the character frame), a
positive root rotation about y leans forward.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..node_tree.graph import Graph
from ..node_tree.json_format import save
from .network_builder import Knots, NetworkBuilder, joint

JUMP_JSON = Path(__file__).resolve().parent / "jump.json"
JUMP_SEARCH_SPEC = JUMP_JSON.with_name("jump_search_spec.json")
SIDES = ("left", "right")


@dataclass(frozen=True)
class JumpParameters:
    """The numbers of the jump: phase times (s, network clock) and each phase's end posture
    (rad); the trajectories pass through them."""

    crouch_start: float = 0.4031  # s
    crouch_end: float = 1.0232  # s, lowest point
    take_off: float = 1.25  # s, end of the push
    tuck: float = 1.4672  # s, legs forward for the landing
    crouch_hip: float = -1.2102
    crouch_knee: float = 1.4666
    crouch_ankle: float = -0.1131
    crouch_lean: float = 0.58
    crouch_shoulder: float = 0.7812  # arms back
    push_hip: float = 0.4138
    push_knee: float = 0.0
    push_ankle: float = 0.6  # toes down
    push_lean: float = -0.0885
    push_shoulder: float = -2.4806  # arms forward and up
    tuck_hip: float = -1.2104
    tuck_knee: float = 0.8277
    tuck_ankle: float = -0.4879
    tuck_lean: float = 0.038
    tuck_shoulder: float = -1.0226
    flight_hip: float = -0.1268  # thigh angle in the character frame in flight (rad, forward)
    flight_hip_cv: float = -0.2817  # rad per m/s of forward COM velocity: faster, feet further
    push_stiffness: float = 2.247
    flight_stiffness: float = 0.9152
    landing_stiffness: float = 0.7341
    crouch_toe_heel_ratio: float = 0.6715  # where the crouch keeps the COM along the feet
    landing_hip: float = -1.1055
    landing_knee: float = 1.3292
    landing_ankle: float = -0.1097
    landing_lean: float = -0.2093
    landing_shoulder: float = -0.7267
    landing_force: float = 150.0  # N on the feet that counts as landed
    landing_toe_heel_ratio: float = 0.5926
    elbow: float = 0.4
    settle_time: float = 0.8452  # s after landing before standing up
    rise_time: float = 1.5926  # s to blend from the landing posture to standing

    def replace(self, **changes: Any) -> JumpParameters:
        return dataclasses.replace(self, **changes)

    def knots(self, part: str, standing: float = 0.0) -> Knots:
        """A leg, arm or torso trajectory: standing, then the crouch, push and tuck postures."""
        return ((self.crouch_start, standing), (self.crouch_end, getattr(self, f"crouch_{part}")),
                (self.take_off, getattr(self, f"push_{part}")),
                (self.tuck, getattr(self, f"tuck_{part}")))

    def stiffness_knots(self) -> Knots:
        return ((0.0, 1.0), (self.crouch_end, 1.0), (self.crouch_end + 0.05, self.push_stiffness),
                (self.take_off, self.push_stiffness),
                (self.take_off + 0.05, self.flight_stiffness))


# (node, parameter path, low, high, meaning): what the sampling search varies
EXPOSED: tuple[tuple[str, str, float, float, str], ...] = (
    ("hip trajectory", "splines[0].keys[1].value", -1.6, -0.4, "hip flexion in the crouch (rad)"),
    ("hip trajectory", "splines[0].keys[2].value", -0.2, 0.8, "hip angle at take-off (rad)"),
    ("flight hip", "value", -0.8, 0.2,
     "thigh angle in flight, character frame: where the feet land (rad, forward)"),
    ("flight hip cv", "value", -1.0, 0.5, "feet further forward per m/s of COM velocity"),
    ("knee trajectory", "splines[0].keys[1].value", 0.8, 2.0, "knee bend in the crouch (rad)"),
    ("knee trajectory", "splines[0].keys[3].value", 0.2, 1.4, "knee bend in flight (rad)"),
    ("ankle trajectory", "splines[0].keys[2].value", 0.0, 0.8,
     "ankle push at take-off (rad, toes down)"),
    ("lean trajectory", "splines[0].keys[1].value", 0.2, 1.0,
     "torso lean in the crouch (rad, forward)"),
    ("lean trajectory", "splines[0].keys[2].value", -0.4, 0.4, "torso lean at take-off (rad)"),
    ("shoulder trajectory", "splines[0].keys[2].value", -3.0, -1.0,
     "arm swing forward and up at take-off (rad)"),
    ("stiffness trajectory", "splines[0].keys[3].value", 1.0, 3.0,
     "stiffness multiplier at take-off"),
    ("landing knee", "value", 0.4, 1.4, "knee bend of the landing posture (rad)"),
    ("landing hip", "value", -1.6, -0.4, "hip flexion of the landing posture (rad)"),
)


def describe() -> str:
    lines = ["Standing forward jump for the default humanoid: crouch, push with stiff legs and "
             "an arm swing, tuck in flight, land on a Compare of the foot forces and balance. "
             "No external force. Exposed parameters (node:path [low, high]):"]
    lines += [f"- {node}:{path} [{low:g}, {high:g}]: {meaning}"
              for node, path, low, high, meaning in EXPOSED]
    return "\n".join(lines)


def build_jump_network(p: JumpParameters = JumpParameters()) -> Graph:
    """The jump network for parameters `p`."""
    g = Graph(name="jump", description=describe())
    b = NetworkBuilder(g)

    # -- the clock: standing/crouch, push, in the air; landed by the foot forces -------------
    b.steps("before take-off", ((0.0, 1.0), (p.take_off, 0.0)), label="high until take-off")
    b.steps("crouching", ((0.0, 0.0), (p.crouch_start, 1.0), (p.crouch_end, 0.0)),
            label="high during the crouch")
    b.steps("pushing", ((0.0, 0.0), (p.crouch_end, 1.0), (p.take_off, 0.0)),
            label="high during the push")
    b.feedback("left force", "left_foot_force")
    b.feedback("right force", "right_foot_force")
    g.add("feet force", "Add")
    g.link("left force", "feet force")
    g.link("right force", "feet force")
    g.add("on the ground", "Compare", operation=">", threshold=p.landing_force)
    g.link("feet force", "on the ground.a")
    b.steps("after take-off", ((0.0, 0.0), (p.take_off + 0.1, 1.0)),
            label="high once the feet can have left the ground")
    # touched down: after take-off and on the ground (Switch of two steps: a logical and);
    # landed latches it, so a bounce or a light foot while standing up never means "in the
    # air" again (which turned the balance off and swung the legs forward)
    b.steps("never", ((0.0, 0.0),))
    b.switch("touched down", "after take-off", "on the ground", "never")
    g.add("time touched down", "Accumulate", label="seconds on the ground after take-off")
    g.link("touched down", "time touched down")
    g.add("landed", "Compare", operation=">", threshold=0.0)
    g.link("time touched down", "landed.a")

    # -- trajectories, shared by both legs (the jump is left-right symmetric) ---------------
    for part, standing in (("hip", 0.0), ("knee", 0.1), ("ankle", 0.0), ("shoulder", 0.0),
                           ("lean", 0.0)):
        b.trajectory(f"{part} trajectory", p.knots(part, standing))
    b.trajectory("stiffness trajectory", p.stiffness_knots())
    for name, value in (("landing hip", p.landing_hip), ("landing knee", p.landing_knee),
                        ("landing ankle", p.landing_ankle), ("landing lean", p.landing_lean),
                        ("landing shoulder", p.landing_shoulder)):
        b.constant(name, value)

    # after landing: hold the landing posture, then blend to standing (`rise` 0 -> 1)
    g.add("time landed", "Accumulate", label="seconds since landing")
    g.link("landed", "time landed")
    g.add("time rising", "Subtract")
    g.link("time landed", "time rising.a")
    g.link(b.constant("settle time", p.settle_time), "time rising.b")
    b.combine("rise ramp", "Multiply", "time rising", b.constant("rise rate", 1.0 / p.rise_time))
    g.add("rise", "Clamp", low=0.0, high=1.0)
    g.link("rise ramp", "rise")

    def landed_or(node: str, airborne: str, landing: str, standing: float | None = None) -> str:
        if standing is not None:
            delta = b.constant(f"{node} rise", standing - g.node(landing).properties["value"])
            landing = b.combine(f"{node} after landing", "Add", landing,
                                b.combine(f"{node} rising", "Multiply", "rise", delta))
        return b.switch(node, "landed", landing, airborne)

    # in flight the thighs are tracked in the character frame, so the legs point where the
    # feet must land whatever the body's rotation: SIMBICON's placement, theta0 + cv * v
    b.steps("from take-off", ((0.0, 0.0), (p.take_off, 1.0)))
    g.add("not landed", "Not")
    g.link("landed", "not landed")
    b.switch("in flight", "from take-off", "not landed", "never")
    b.feedback("v x", "com_velocity", "x")
    b.combine("flight hip target", "Add", b.constant("flight hip", p.flight_hip),
              b.combine("flight hip cv*v", "Multiply", "v x",
                        b.constant("flight hip cv", p.flight_hip_cv)))
    b.output("hip out", landed_or("hip", b.switch("hip airborne", "in flight",
                                                  "flight hip target", "hip trajectory"),
                                  "landing hip", 0.0),
             *(joint(f"{side}_thigh", "y") for side in SIDES))
    b.output("hip frame out", "in flight",
             *({"channel": "character_frame", "target": f"{side}_thigh"} for side in SIDES))
    b.output("knee out", landed_or("knee", "knee trajectory", "landing knee", 0.1),
             *(joint(f"{side}_shin") for side in SIDES))
    b.output("ankle out", landed_or("ankle", "ankle trajectory", "landing ankle", 0.0),
             *(joint(f"{side}_foot", "x") for side in SIDES))
    b.output("shoulder out", landed_or("shoulder", "shoulder trajectory", "landing shoulder", 0.0),
             joint("left_upper_arm", "y"), joint("right_upper_arm", "y"))
    b.output("elbow out", b.constant("elbow", p.elbow),
             joint("left_forearm"), joint("right_forearm"))
    b.output("lean out", landed_or("root lean", "lean trajectory", "landing lean", 0.0),
             {"channel": "root_rotation", "component": "y"})
    b.feedback("heading", "heading")
    b.output("root yaw out", b.combine("root yaw", "Multiply", "heading",
                                       b.constant("heading gain", -1.0)),
             {"channel": "root_rotation", "component": "z"})
    b.output("stiffness out", landed_or("stiffness", "stiffness trajectory",
                                        b.constant("landing stiffness", p.landing_stiffness)),
             {"channel": "stiffness"})

    # -- the COM balance controller: on standing and crouching, and after landing ----------
    b.steps("always", ((0.0, 1.0),))
    b.output("balance out", b.switch("balance", "landed", "always",
                                     b.switch("balance before", "pushing", "never",
                                              "before take-off")),
             {"channel": "balance"})
    b.constant("crouch toe heel", p.crouch_toe_heel_ratio)
    b.constant("landing toe heel", p.landing_toe_heel_ratio)
    b.output("toe heel out", b.switch("toe heel", "landed", "landing toe heel",
                                      b.switch("toe heel before", "crouching",
                                               "crouch toe heel", "landing toe heel")),
             {"channel": "toe_heel_ratio"})
    b.output("arm gravity out", "always", *(
        {"channel": "gravity_compensation", "target": f"{side}_{part}"}
        for side in SIDES for part in ("upper_arm", "forearm")))

    _cost_and_objective(g, b)
    for node, path, low, high, _ in EXPOSED:
        g.expose(node, path, low, high)
    return g


def _cost_and_objective(g: Graph, b: NetworkBuilder) -> None:
    """Thesis 4.2: the objective is the distance jumped (the COM's forward travel by the end
    of the run); the cost is the total tracking torque, multiplied when the run does not end
    statically balanced (COM outside the support polygon) and by the time with bad contacts."""
    b.feedback("com x", "com_world_position", "x")
    b.combine("com start", "Initial", "com x")
    b.combine("com end", "Final", "com x")
    g.add("com travel", "Subtract")
    g.link("com end", "com travel.a")
    g.link("com start", "com travel.b")
    g.add("jump distance", "Result", name="jump distance")
    g.link("com travel", "jump distance")

    b.feedback("torque", "total_torque")
    b.combine("torque integral", "Accumulate", "torque")
    b.combine("torque cost", "Multiply", "torque integral", b.constant("per kN m s", 0.001))
    b.feedback("com in support", "com_in_support")
    b.combine("ends in support", "Final", "com in support")
    b.combine("unbalanced", "Add", b.constant("eleven", 11.0), b.combine(
        "balanced discount", "Multiply", "ends in support", b.constant("minus ten", -10.0)))
    b.feedback("bad contact", "bad_contact")
    b.combine("bad contact time", "Accumulate", "bad contact")
    b.combine("bad contact factor", "Add", b.constant("one", 1.0), b.combine(
        "bad contact penalty", "Multiply", "bad contact time", b.constant("ten", 10.0)))
    b.combine("total cost", "Multiply", "torque cost", "unbalanced", "bad contact factor")
    g.add("cost", "Result", name="cost")
    g.link("total cost", "cost")


# the parameters the shipped search spec varies, with initial bounds and hard limits; the
# others are held within +-HELD of the controller's values
SEARCHED = {("lean trajectory", "splines[0].keys[1].value"): (0.42, 0.56, 0.36, 0.62)}
HELD = 0.002


def search_spec(graph: Graph) -> dict:
    """The sampling-search spec of the jump (thesis 4.2): jump distance as the objective,
    the cost network's total torque, multiplied when the run ends unbalanced, at most 10."""
    from ..node_tree.network import compile_graph

    parameters = []
    for parameter, value in zip(graph.exposed, compile_graph(graph).parameter_vector(),
                                strict=True):
        key = (parameter.node, parameter.path)
        low, high, limit_low, limit_high = SEARCHED.get(
            key, (value - HELD, value + HELD, value - HELD, value + HELD))
        parameters.append({"node": parameter.node, "path": parameter.path,
                           "low": round(low, 6), "high": round(high, 6),
                           "limit_low": round(limit_low, 6), "limit_high": round(limit_high, 6)})
    return {
        "version": 1, "controller": JUMP_JSON.name, "parameters": parameters,
        "cost": {"result": "cost", "max": 10.0},
        "objective": {"names": ["jump distance"], "range": [[0.48, 0.78]], "tolerance": 0.05},
        "search": {"budget": 200, "seed": 1, "rollout_seconds": 5.0, "tries_before_growth": 8,
                   "growth": 0.25, "k": 8, "smoothing": 1.0, "batch": 4, "round_spread": 0.05,
                   "kernel": "gaussian"},
    }


def main() -> None:
    graph = build_jump_network()
    save(graph, JUMP_JSON)
    print(f"wrote {JUMP_JSON}")
    JUMP_SEARCH_SPEC.write_text(json.dumps(search_spec(graph), indent=1) + "\n",
                                encoding="utf-8")
    print(f"wrote {JUMP_SEARCH_SPEC}")


if __name__ == "__main__":
    main()
