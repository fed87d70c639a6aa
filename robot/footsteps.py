"""Footstep generation along a straightened path (figure 5.6): alternating left and right
footprints, each placed relative to the stance foot within the step-length, step-width and turn
limits. The body walks the path; where the path turns more than a step may, it turns in place."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

from .errors import PlanningError

Point = tuple[float, float]


@dataclass(frozen=True)
class FootstepLimits:
    """Swing foot relative to the stance foot, in the stance foot's frame."""

    max_step_length: float = 0.12   # |forward displacement|, m
    step_width: float = 0.10        # nominal lateral distance between the feet, m
    width_tolerance: float = 0.03   # allowed lateral deviation from step_width, m
    max_turn: float = math.radians(20)  # |yaw change| per step, rad

    def __post_init__(self) -> None:
        half = self.step_width / 2
        if half * math.sin(self.max_turn) > self.max_step_length:
            raise PlanningError("max_turn too large for max_step_length: a turn in place "
                                "would need a longer step")
        if self.step_width - half * (1 + math.cos(self.max_turn)) > self.width_tolerance:
            raise PlanningError("width_tolerance too small for max_turn")


@dataclass(frozen=True)
class Footstep:
    side: str  # "left" or "right"
    x: float
    y: float
    yaw: float


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def relative(stance: Footstep, swing: Footstep) -> tuple[float, float, float]:
    """(forward, lateral, yaw) of the swing foot in the stance foot's frame."""
    dx, dy = swing.x - stance.x, swing.y - stance.y
    c, s = math.cos(stance.yaw), math.sin(stance.yaw)
    return dx * c + dy * s, -dx * s + dy * c, _wrap(swing.yaw - stance.yaw)


def violations(steps: Sequence[Footstep], limits: FootstepLimits) -> list[str]:
    """Every broken limit, as 'step i: ...' (empty when the plan is valid)."""
    problems = []
    for index, (stance, swing) in enumerate(pairwise(steps), start=1):
        if swing.side == stance.side:
            problems.append(f"step {index}: {swing.side} foot twice")
            continue
        forward, lateral, turn = relative(stance, swing)
        sign = 1.0 if swing.side == "left" else -1.0
        if abs(forward) > limits.max_step_length + 1e-9:
            problems.append(f"step {index}: length {forward:.4f} m")
        if abs(sign * lateral - limits.step_width) > limits.width_tolerance + 1e-9:
            problems.append(f"step {index}: width {sign * lateral:.4f} m")
        if abs(turn) > limits.max_turn + 1e-9:
            problems.append(f"step {index}: turn {math.degrees(turn):.2f} deg")
    return problems


def _foot(side: str, x: float, y: float, yaw: float, limits: FootstepLimits) -> Footstep:
    offset = limits.step_width / 2 * (1 if side == "left" else -1)
    return Footstep(side, x - offset * math.sin(yaw), y + offset * math.cos(yaw), yaw)


def generate_footsteps(path: Sequence[Point], limits: FootstepLimits,
                       start_yaw: float | None = None, goal_yaw: float | None = None,
                       max_steps: int = 10_000) -> list[Footstep]:
    """Footprints from a standing stance at path[0] to a standing stance at path[-1]: the first
    two entries are the initial stance (right, left), the last two the final stance."""
    points = [tuple(map(float, p)) for p in path]
    points = [p for i, p in enumerate(points) if i == 0 or math.dist(p, points[i - 1]) > 1e-12]
    headings = [math.atan2(b[1] - a[1], b[0] - a[0]) for a, b in pairwise(points)]
    yaw = start_yaw if start_yaw is not None else (headings[0] if headings else 0.0)
    final_yaw = goal_yaw if goal_yaw is not None else (headings[-1] if headings else yaw)
    x, y = points[0]
    steps = [_foot("right", x, y, yaw, limits), _foot("left", x, y, yaw, limits)]
    segment = 0

    def place(body_x: float, body_y: float, body_yaw: float) -> Footstep | None:
        side = "right" if steps[-1].side == "left" else "left"
        candidate = _foot(side, body_x, body_y, body_yaw, limits)
        return candidate if not violations([steps[-1], candidate], limits) else None

    while len(steps) < max_steps:
        at_end = segment >= len(headings)
        target_yaw = final_yaw if at_end else headings[segment]
        turn = _wrap(target_yaw - yaw)
        if at_end and abs(turn) < 1e-9:
            break
        if abs(turn) > limits.max_turn:  # turn in place, a limited amount
            new_yaw = yaw + math.copysign(limits.max_turn, turn)
            step = place(x, y, new_yaw)
            if step is None:
                raise PlanningError("turn in place violates the limits")
            steps.append(step)
            yaw = new_yaw
            continue
        if at_end:
            step = place(x, y, target_yaw)
            if step is None:
                raise PlanningError("final turn violates the limits")
            steps.append(step)
            yaw = target_yaw
            continue
        end = points[segment + 1]
        remaining = math.dist((x, y), end)
        advance = min(limits.max_step_length, remaining)
        step = None
        for _ in range(40):  # shorten the step until the swing foot is within the limits
            fraction = advance / remaining if remaining else 0.0
            nx, ny = x + (end[0] - x) * fraction, y + (end[1] - y) * fraction
            step = place(nx, ny, target_yaw)
            if step is not None:
                break
            advance /= 2
        if step is None:
            raise PlanningError(f"no valid step along segment {segment}")
        steps.append(step)
        x, y, yaw = nx, ny, target_yaw
        if math.dist((x, y), end) <= 1e-9:
            x, y = end
            segment += 1
    else:
        raise PlanningError(f"more than {max_steps} footsteps")
    # square up: the trailing foot joins the last one at the final body pose
    closing = place(x, y, yaw)
    if closing is None:
        raise PlanningError("closing step violates the limits")
    steps.append(closing)
    return steps
