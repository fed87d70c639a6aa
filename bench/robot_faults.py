"""The posture stream under faults: every posture executed exactly once or reported.

Prints `name: value` lines. The project's robot emulator runs in its own process at the far end
of a pty (real pyserial on the client's side); the client streams joint angles at 60 Hz, directly
or through the relay server (TCP to the relay, the relay's serial link to the pty). Faults:

- port outages of 0.05, 0.5, 1.5 and 3 s (the cable pulled mid-stream; the pty comes back at the
  same path), ten repeats each, direct and through the relay;
- 1 % and 5 % of the bytes corrupted on the line, to the robot and from the robot, direct and
  through the relay (the noise is on the pty, behind the relay).

For every send_posture call: executed once (the robot's record), reported (the call raised, or
the client listed its sequence number in `not_executed`), or neither (a silent skip). The
figures that must be 0: `silent_skips`, `repeated` (executed twice), `misreported` (reported yet
executed), `wedges` (after the fault is over, a clean posture does not run within 3 s, or a send
fails), `relay_crashes` (a relay thread died); and executed_once + reported_failed ==
postures_sent. `executed_once_ratio` is the key figure, against the fault-free baseline run.
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from motionnet.robot.client import RobotClient  # noqa: E402
from motionnet.robot.emulator import EmulatorProcess, default_joint_map  # noqa: E402
from motionnet.robot.errors import RobotError  # noqa: E402
from motionnet.robot.relay import RelayServer  # noqa: E402

RATE_HZ = 60.0
OUTAGES = (0.05, 0.5, 1.5, 3.0)
NOISE_RATES = (0.01, 0.05)
DIRECTIONS = ("to_robot", "from_robot")
MODES = ("direct", "relay")
JOINTS = default_joint_map()


@dataclass
class Tally:
    """Outcomes of one scenario (or of all of them)."""

    postures_sent: int = 0
    executed_once: int = 0
    reported_failed: int = 0
    reported_by_raise: int = 0  # of reported_failed: the send call raised (no seq taken)
    silent_skips: int = 0
    repeated: int = 0
    misreported: int = 0
    wedges: int = 0
    relay_crashes: int = 0
    relay_restarts: int = 0
    resent: int = 0
    reconnects: int = 0
    runs: int = 0
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)

    def add(self, other: Tally) -> None:
        for name, value in vars(other).items():
            if isinstance(value, int | float) and not isinstance(value, bool):
                setattr(self, name, getattr(self, name) + value)
        self.notes += other.notes

    @property
    def bad(self) -> int:
        return (self.silent_skips + self.repeated + self.misreported + self.wedges
                + self.relay_crashes
                + abs(self.executed_once + self.reported_failed - self.postures_sent))


def angles(k: int, phase: float) -> np.ndarray:
    return 0.5 * np.sin(2 * np.pi * 0.5 * k / RATE_HZ + phase + np.arange(len(JOINTS)))


class Run:
    """One scenario: an emulator process, optionally a relay, a client streaming at 60 Hz."""

    def __init__(self, mode: str, seed: int, line_noise: tuple[float, float] = (0.0, 0.0)):
        self.mode = mode
        self.rng = random.Random(seed)
        self.phase = self.rng.uniform(0, 2 * np.pi)
        self.emulator = EmulatorProcess(joint_map=JOINTS, line_noise=line_noise,
                                        noise_seed=seed).start()
        self.relay = RelayServer(self.emulator.url).start() if mode == "relay" else None
        url = self.relay.url if self.relay else self.emulator.url
        self.client = RobotClient(url, JOINTS, frame_rate=RATE_HZ)
        self.issued: list[int] = []
        self.raised = 0
        self.late_failures = 0
        self.k = 0

    def send(self, strict: bool = False) -> int | None:
        """One posture; None if the call raised (a reported failure)."""
        self.k += 1
        try:
            report = self.client.send_posture(angles(self.k, self.phase))
        except RobotError:
            self.raised += 1
            if strict:
                self.late_failures += 1
            return None
        self.issued.append(report.seq)
        return report.seq

    def stream(self, seconds: float, strict: bool = False) -> None:
        """Send at 60 Hz for `seconds`; a send that blocked (an outage) does not burst after."""
        next_slot = time.monotonic()
        end = next_slot + seconds
        while time.monotonic() < end:
            self.send(strict)
            next_slot += 1 / RATE_HZ
            delay = next_slot - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_slot = time.monotonic()

    def finish(self) -> Tally:
        """Check the link carries a clean posture, flush, close, and count."""
        tally = Tally(runs=1)
        check = self.send(strict=True)
        if check is None or self.client.wait_for_log(check, timeout=3.0) is None:
            tally.wedges += 1
            tally.notes.append(f"{self.mode}: clean posture {check} did not run")
        self.client.flush(3.0)
        self.client.close()
        if self.relay is not None:
            if not self.relay.alive:
                tally.relay_crashes += 1
            tally.relay_restarts += self.relay.restarts
            self.relay.stop()
        record = self.emulator.stop()
        counts = Counter(record.executed)
        reported = {r.seq for r in self.client.not_executed}
        tally.postures_sent = len(self.issued) + self.raised
        tally.reported_failed = tally.reported_by_raise = self.raised
        for seq in self.issued:
            runs = counts.get(seq, 0)
            if runs > 1:
                tally.repeated += 1
            elif runs == 1 and seq in reported:
                tally.misreported += 1
            elif runs == 1:
                tally.executed_once += 1
            elif seq in reported:
                tally.reported_failed += 1
            else:
                tally.silent_skips += 1
        foreign = set(counts) - set(self.issued)
        tally.repeated += sum(counts[seq] for seq in foreign)  # ran, never sent by us
        if self.late_failures:
            tally.wedges += 1
            tally.notes.append(f"{self.mode}: {self.late_failures} sends failed after the fault")
        tally.resent = self.client.resent
        tally.reconnects = self.client.reconnects
        return tally


def outage_run(mode: str, down: float, seed: int, before: float, after: float) -> Tally:
    run = Run(mode, seed)
    run.client.connect()
    run.stream(before)
    run.emulator.drop_port(down)
    run.stream(down)
    # the port is back; a send may still be waiting out its reconnect: grace, then strict
    grace = run.client.reconnect_timeout + run.client.timeout
    run.stream(min(grace, after))
    run.stream(max(0.0, after - grace) + 0.5, strict=True)
    return run.finish()


def noise_run(mode: str, rate: float, direction: str, seed: int, seconds: float) -> Tally:
    noise = (rate, 0.0) if direction == "to_robot" else (0.0, rate)
    run = Run(mode, seed, line_noise=(0.0, 0.0))
    run.client.connect()
    run.emulator.set_line_noise(noise)
    run.stream(seconds)
    run.emulator.set_line_noise((0.0, 0.0))
    run.stream(2 * run.client.timeout)  # the backlog drains (a send may still time out)
    run.stream(0.5, strict=True)
    return run.finish()


def clean_run(mode: str, seed: int, seconds: float) -> Tally:
    run = Run(mode, seed)
    run.client.connect()
    run.stream(seconds, strict=True)
    return run.finish()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10, help="repeats of each outage")
    parser.add_argument("--quick", action="store_true", help="2 repeats, short noise runs")
    parser.add_argument("--seed", type=int, default=17)
    parser.add_argument("--per-scenario", action="store_true",
                        help="also print each scenario's figures")
    args = parser.parse_args()
    repeats = 2 if args.quick and args.repeats == 10 else args.repeats
    noise_seconds = 2.0 if args.quick else 5.0
    before, after = (0.3, 1.0) if args.quick else (0.5, 1.5)
    rng = random.Random(args.seed)
    print(f"seed: {args.seed}")
    print(f"profile: {'quick' if args.quick else 'full'}")
    print(f"repeats: {repeats}")

    plan: list[tuple[str, object]] = [(f"{mode}.clean", (clean_run, mode, 2.0))
                                      for mode in MODES]
    for mode in MODES:
        for down in OUTAGES:
            for _ in range(repeats):
                plan.append((f"{mode}.outage_{down}s", (outage_run, mode, down, before, after)))
    for mode in MODES:
        for rate in NOISE_RATES:
            for direction in DIRECTIONS:
                plan.append((f"{mode}.noise_{rate:.2f}_{direction}",
                             (noise_run, mode, rate, direction, noise_seconds)))

    overall = Tally()
    groups: dict[str, Tally] = {}
    started = time.monotonic()
    for index, (name, (function, *options)) in enumerate(plan):
        print(f"\r[{index + 1}/{len(plan)}] {name:<32} {time.monotonic() - started:6.1f} s "
              f"bad so far: {overall.bad}", end="", file=sys.stderr, flush=True)
        seed = rng.randrange(2**31)
        mode, *rest = options
        begin = time.monotonic()
        if function is outage_run:
            tally = outage_run(mode, rest[0], seed, *rest[1:])
        elif function is noise_run:
            tally = noise_run(mode, *rest[:2], seed, rest[2])
        else:
            tally = clean_run(mode, seed, *rest)
        tally.seconds = time.monotonic() - begin
        groups.setdefault(name, Tally()).add(tally)
        overall.add(tally)
    print(file=sys.stderr)

    for name in ("postures_sent", "executed_once", "reported_failed", "reported_by_raise",
                 "silent_skips",
                 "repeated", "misreported", "wedges", "relay_crashes", "relay_restarts",
                 "resent", "reconnects", "runs"):
        print(f"{name}: {getattr(overall, name)}")
    accounted = overall.executed_once + overall.reported_failed == overall.postures_sent
    print(f"accounted: {int(accounted)}")
    clean = Tally()
    for mode in MODES:
        clean.add(groups[f"{mode}.clean"])
    baseline = clean.executed_once / max(1, clean.postures_sent)
    ratio = overall.executed_once / max(1, overall.postures_sent)
    print(f"clean_executed_once_ratio: {baseline:.4f}")
    print(f"executed_once_ratio: {ratio:.4f}")
    print(f"executed_once_over_clean: {ratio / baseline if baseline else 0.0:.4f}")
    print(f"seconds: {time.monotonic() - started:.1f}")
    if args.per_scenario:
        for name, tally in groups.items():
            print(f"{name}.postures_sent: {tally.postures_sent}")
            print(f"{name}.executed_once: {tally.executed_once}")
            print(f"{name}.reported_failed: {tally.reported_failed}")
            print(f"{name}.faults: {tally.bad}")
    for note in overall.notes[:20]:
        print(f"note: {note}")


if __name__ == "__main__":
    main()
