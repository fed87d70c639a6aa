"""Posture streaming to the robot emulator over a pty: 60 postures/s for 10 s.

Prints `name: value` lines. The emulator (real-time module, 2 ms control period, first-order
servos) runs in its own process at the far end of a pty; the client library streams joint angles
on a 60 Hz schedule. Rate and jitter are measured where the postures arrive (robot clock), the
latency from the client's write to the robot's receipt (one system-wide monotonic clock), with
a baseline in the same run: raw frame bytes through a pty to another process, no decoding.
The sender asks for real-time scheduling (SCHED_FIFO, else nice -20; printed as `scheduling`):
on a shared 2-core machine a default-priority process waits a whole 4 ms scheduler tick when
another task holds its core. Then the same stream again with 1 % of the bytes corrupted on the
way out: every corrupted frame must be detected (no corrupted goal executed), and the client's
resending must get every posture executed exactly once (or reported as not executed).
"""

from __future__ import annotations

import gc
import multiprocessing
import os
import random
import struct
import sys
import time
import tty
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from motionnet.robot.client import RobotClient  # noqa: E402
from motionnet.robot.emulator import EmulatorProcess, default_joint_map  # noqa: E402
from motionnet.robot.framing import HEADER_SIZE, SYNC  # noqa: E402
from motionnet.robot.messages import POSTURE  # noqa: E402

RATE_HZ = 60.0
SECONDS = 10.0
CORRUPT_RATE = 0.01


def wait_until(deadline: float) -> None:
    """Sleep most of the way, then spin the last millisecond (the scheduler's granularity)."""
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return
        if remaining > 0.003:
            time.sleep(remaining - 0.002)


def posture_angles(k: int, joints) -> np.ndarray:
    """The k-th posture of the stream: each joint on its own phase of a 0.5 Hz sine."""
    return 0.5 * np.sin(2 * np.pi * 0.5 * k / RATE_HZ + np.arange(len(joints)))


def stream(client: RobotClient, count: int, joints) -> tuple[float, float]:
    start = time.monotonic() + 0.05
    for k in range(count):
        wait_until(start + k / RATE_HZ)
        client.send_posture(posture_angles(k, joints))
    return start, time.monotonic()


def raise_priority() -> str:
    """A streaming sender is a real-time task (the thesis' real-time layer): ask for SCHED_FIFO
    (inherited by the emulator's process and the client's reader thread; all of them sleep
    between postures, and the kernel's RT throttling bounds them), else the top nice level."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(20))
        return "fifo-20"
    except (PermissionError, OSError, AttributeError):
        pass
    try:
        os.setpriority(os.PRIO_PROCESS, 0, -20)
        return "nice-20"
    except (PermissionError, OSError):
        return "default"


def percentile_ms(values, q: float) -> float:
    return float(np.percentile(np.asarray(values), q) * 1000.0)


def _echo_child(master: int, count: int, pipe) -> None:
    times, buffer = [], bytearray()
    while len(times) < count:
        buffer += os.read(master, 4096)
        while len(buffer) >= 8:
            times.append(time.monotonic())
            del buffer[:8]
    pipe.send(times)


def baseline_pty_latency(count: int = 200) -> float:
    """p50 one-way latency of 8-byte writes through a pty to another process."""
    master, slave = os.openpty()
    tty.setraw(slave)
    context = multiprocessing.get_context("fork")
    parent, child = context.Pipe()
    process = context.Process(target=_echo_child, args=(master, count, child), daemon=True)
    process.start()
    sent = []
    for k in range(count):
        wait_until(time.monotonic() + 0.002)
        sent.append(time.monotonic())
        os.write(slave, struct.pack("<Q", k))
    received = parent.recv()
    process.join(5)
    os.close(master)
    os.close(slave)
    return float(np.median(np.array(received) - np.array(sent)))


def clean_run(joints) -> dict[str, float]:
    count = int(RATE_HZ * SECONDS)
    emulator = EmulatorProcess(joint_map=joints).start()
    with RobotClient(emulator.url, joints, control_hz=500.0, frame_rate=RATE_HZ) as client:
        stream(client, count, joints)
        client.wait_for_log(count - 1, timeout=2.0)
        sent = dict(client.send_times)
        logged = dict(client.log_times)
    record = emulator.stop()
    arrivals = dict(record.arrivals)
    seqs = sorted(arrivals)
    times = np.array([arrivals[s] for s in seqs])
    intervals = np.diff(times)
    latency = [arrivals[s] - sent[s] for s in seqs if s in sent]
    round_trip = [logged[s] - sent[s] for s in seqs if s in logged and s in sent]
    send_times = np.array([sent[s] for s in sorted(sent)])
    return {
        "postures_sent": len(sent),
        "achieved_rate_hz": (len(seqs) - 1) / (times[-1] - times[0]),
        "jitter_p99_ms": percentile_ms(np.abs(intervals - 1 / RATE_HZ), 99),
        "send_jitter_p99_ms": percentile_ms(np.abs(np.diff(send_times) - 1 / RATE_HZ), 99),
        "latency_p50_ms": percentile_ms(latency, 50),
        "latency_p99_ms": percentile_ms(latency, 99),
        "round_trip_p50_ms": percentile_ms(round_trip, 50),
        "lost_postures": count - len(set(record.executed)),
        "repeated_postures": len(record.executed) - len(set(record.executed)),
        "executed_in_order": int(record.executed == list(range(count))),
    }


class Corrupter:
    """Replaces each outgoing byte with probability `rate`; remembers which postures it hit."""

    def __init__(self, rate: float, seed: int = 5) -> None:
        self.rate = rate
        self.rng = random.Random(seed)
        self.enabled = True
        self.frames = 0
        self.corrupted_frames = 0
        self.corrupted_postures: set[int] = set()

    def __call__(self, frame: bytes) -> bytes:
        if not self.enabled:
            return frame
        self.frames += 1
        data = bytearray(frame)
        hits = [k for k in range(len(data)) if self.rng.random() < self.rate]
        for k in hits:
            data[k] ^= self.rng.randrange(1, 256)
        if hits:
            self.corrupted_frames += 1
            if frame[:2] == SYNC and frame[2] == POSTURE:
                self.corrupted_postures.add(struct.unpack_from("<I", frame, HEADER_SIZE)[0])
        return bytes(data)


def corrupt_run(joints) -> dict[str, float]:
    """The same stream with bytes corrupted on the way out. The client resends what the robot
    did not acknowledge, so the figures are: corrupted frames the robot detected, corrupted
    goals it executed (its record against the goals sent: must be 0), and postures executed
    exactly once or reported to the caller as not executed (must be all)."""
    count = int(RATE_HZ * SECONDS)
    emulator = EmulatorProcess(joint_map=joints).start()
    corrupter = Corrupter(CORRUPT_RATE)
    client = RobotClient(emulator.url, joints, control_hz=500.0, frame_rate=RATE_HZ,
                         tx_filter=corrupter)
    client.connect()
    stream(client, count, joints)
    corrupter.enabled = False
    pending = client.flush(timeout=5.0)  # resends until the robot acknowledged every posture
    reported = {report.seq for report in client.take_not_executed()}
    status = client.status()
    client.wait_for_log(count - 1, timeout=2.0)  # the queue drains at one posture a frame
    client.close()
    record = emulator.stop()
    intended = {k: tuple(int(v) for v in joints.to_ticks(posture_angles(k, joints)).ticks)
                for k in range(count)}
    executions = {}
    for seq, ticks in zip(record.executed, record.executed_ticks, strict=True):
        executions.setdefault(seq, []).append(ticks)
    once = [k for k in range(count) if len(executions.get(k, ())) == 1]
    return {
        "bytes_corrupted_rate": CORRUPT_RATE,
        "corrupt_frames_injected": corrupter.corrupted_frames,
        "corrupt_frames_detected": status.frames_lost,  # resends included
        "decoder_rejections": status.frames_rejected,
        "corrupt_goals_executed": sum(ticks != intended[seq] for seq, runs in executions.items()
                                      if seq in intended for ticks in runs),
        "postures_resent": client.resent,
        "postures_executed_once": len(once),
        "postures_reported_not_executed": len(reported - set(once)),
        "postures_unaccounted": count - len(once) - len(reported - set(once)),
        "postures_pending_after_flush": len(pending),
    }


def main() -> None:
    gc.disable()  # keep the collector's pauses out of the timed loop
    print(f"scheduling: {raise_priority()}")
    joints = default_joint_map()
    baseline = baseline_pty_latency()
    clean = clean_run(joints)
    for name, value in clean.items():
        print(f"{name}: {value:.3f}" if isinstance(value, float) else f"{name}: {value}")
    print(f"pty_baseline_latency_p50_ms: {baseline * 1000:.3f}")
    print(f"latency_over_baseline: {clean['latency_p50_ms'] / (baseline * 1000):.2f}")
    for name, value in corrupt_run(joints).items():
        print(f"{name}: {value}")


if __name__ == "__main__":
    main()
