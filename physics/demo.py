"""A standing-balance check without Blender: the default humanoid takes pushes; prints what
happened.

Run as `python -m motionnet.physics.demo`. `make demo` is the Blender one (`python -m motionnet
demo`: the walk, baked and rendered); this one needs only MuJoCo, to see the physics alone.
"""

from __future__ import annotations

import time

import numpy as np

from .control import Controller, ControlTargets
from .simulation import Simulation

PUSHES = (
    ("forward", (1.0, 0.0, 0.0)),
    ("backward", (-1.0, 0.0, 0.0)),
    ("left", (0.0, 1.0, 0.0)),
    ("right", (0.0, -1.0, 0.0)),
)


def main(force: float = 100.0, duration: float = 0.2, rest: float = 2.0) -> int:
    sim = Simulation.default()
    controller = Controller(sim, ControlTargets())
    sim.controller = controller
    character = sim.character
    print(f"character: {character.name}, {len(character.bodies)} bodies, "
          f"{character.total_mass:.1f} kg ({character.source})")
    print(f"physics {1 / sim.timestep:.0f} Hz, animation tick {sim.animation_hz:.0f} Hz")
    started = time.perf_counter()
    sim.run(1.0)
    falls = 0
    for name, direction in PUSHES:
        start_com = sim.com_position()
        sim.push("torso", force * np.asarray(direction), duration)
        largest = 0.0
        fell = False
        for _ in range(int(rest * sim.animation_hz)):
            sim.tick()
            largest = max(largest, float(np.linalg.norm((sim.com_position() - start_com)[:2])))
            fell = fell or sim.has_fallen()
        falls += fell
        settled = float(np.linalg.norm((sim.com_position() - controller.com_target())[:2]))
        print(f"push {name:8s} {force:.0f} N for {duration:.1f} s: COM moved up to "
              f"{100 * largest:.1f} cm, back within {100 * settled:.1f} cm of target, "
              f"{'FELL' if fell else 'stayed up'}")
    elapsed = time.perf_counter() - started
    print(f"simulated {sim.time:.1f} s in {elapsed:.1f} s ({sim.time / elapsed:.2f}x real time), "
          f"falls: {falls}")
    return 1 if falls else 0


if __name__ == "__main__":
    raise SystemExit(main())
