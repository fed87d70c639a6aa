"""Physics speed: plain mj_step against the fully controlled step, in the same run.

Prints `name: value` lines. The controlled step runs PD tracking, COM balance with the root
torque given to the stance legs, gravity compensation of both arms and the head, and one
virtual-force effector (the right hand) at every 1200 Hz step; the controlled time also holds
each tick's share (mj_forward, the controller's on_tick, the state guard). Blocks of raw and
controlled steps alternate and the medians are compared, because these machines are shared and
noisy. `overhead_ratio` compares wall time; `overhead_ratio_cpu` compares this thread's CPU
time, which time spent waiting for a core does not inflate (on a loaded machine the two differ).
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import mujoco

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from motionnet.physics.control import Controller, ControlTargets, EffectorTarget  # noqa: E402
from motionnet.physics.simulation import Simulation  # noqa: E402

BLOCK = 240  # steps per timed block (0.2 s of simulated time, 12 animation ticks)
BLOCKS = 25


def controlled_simulation() -> Simulation:
    sim = Simulation.default()
    hand = sim.body_position("right_hand")
    targets = ControlTargets(
        gravity_compensation={"left_upper_arm", "right_upper_arm", "left_forearm",
                              "right_forearm", "head"},
        effectors={"reach": EffectorTarget("right_hand", tuple(hand), base="torso",
                                           kp=100.0, kd=10.0)},
    )
    sim.controller = Controller(sim, targets)
    sim.run(0.5)
    return sim


def main() -> None:
    sim = controlled_simulation()
    start = sim.snapshot()
    raw_model, raw_data = sim.model, mujoco.MjData(sim.model)
    raw_times, controlled_times, raw_cpu, controlled_cpu = [], [], [], []
    for _ in range(BLOCKS):
        # raw: the same model from the same state, holding the controller's last torques,
        # so both runs see the same contacts; 0.2 s is too short for it to sag much
        mujoco.mj_setState(raw_model, raw_data, start.state, mujoco.mjtState.mjSTATE_INTEGRATION)
        began, began_cpu = time.perf_counter(), time.thread_time()
        for _ in range(BLOCK):
            mujoco.mj_step(raw_model, raw_data)
        raw_times.append((time.perf_counter() - began) / BLOCK)
        raw_cpu.append((time.thread_time() - began_cpu) / BLOCK)
        sim.restore(start)
        began, began_cpu = time.perf_counter(), time.thread_time()
        for _ in range(BLOCK // sim.substeps):
            sim.tick()
        controlled_times.append((time.perf_counter() - began) / BLOCK)
        controlled_cpu.append((time.thread_time() - began_cpu) / BLOCK)
    raw = statistics.median(raw_times)
    controlled = statistics.median(controlled_times)
    print(f"raw_step_us: {raw * 1e6:.2f}")
    print(f"controlled_step_us: {controlled * 1e6:.2f}")
    print(f"overhead_ratio: {controlled / raw:.3f}")
    cpu_ratio = statistics.median(controlled_cpu) / statistics.median(raw_cpu)
    print(f"overhead_ratio_cpu: {cpu_ratio:.3f}")
    print(f"realtime_factor: {sim.timestep / controlled:.2f}")
    print(f"raw_contacts: {raw_data.ncon}")
    print(f"controlled_contacts: {sim.data.ncon}")
    print(f"fallen: {sim.has_fallen()}")


if __name__ == "__main__":
    main()
