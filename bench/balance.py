"""Standing push recovery: the largest 0.2 s torso push survived in each direction.

Prints `name: value` lines. Each trial restores the same settled standing state, pushes the
torso for 0.2 s and watches 4 s; a fall is the pelvis below 60 % of its standing height or a
bad contact. The largest surviving force is found by bisection to within 2 N.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from motionnet.physics.control import Controller, ControlTargets  # noqa: E402
from motionnet.physics.simulation import Simulation  # noqa: E402

DIRECTIONS = {
    "forward": (1.0, 0.0, 0.0),
    "backward": (-1.0, 0.0, 0.0),
    "left": (0.0, 1.0, 0.0),
    "right": (0.0, -1.0, 0.0),
}
PUSH_S = 0.2
WATCH_S = 4.0


def survives(sim: Simulation, settled, direction, force: float) -> bool:
    sim.restore(settled)
    sim.push("torso", force * np.asarray(direction), PUSH_S)
    for _ in range(int(WATCH_S * sim.animation_hz)):
        sim.tick()
        if sim.has_fallen():
            return False
    return True


def largest_push(sim: Simulation, settled, direction, low=0.0, high=1000.0, tol=2.0) -> float:
    if not survives(sim, settled, direction, low):
        return 0.0
    while high - low > tol:
        middle = 0.5 * (low + high)
        if survives(sim, settled, direction, middle):
            low = middle
        else:
            high = middle
    return low


def main() -> None:
    sim = Simulation.default()
    sim.controller = Controller(sim, ControlTargets())
    sim.run(1.0)
    settled = sim.snapshot()
    for name, direction in DIRECTIONS.items():
        print(f"max_push_{name}_N: {largest_push(sim, settled, direction):.0f}", flush=True)
    print(f"push_duration_s: {PUSH_S}")


if __name__ == "__main__":
    main()
