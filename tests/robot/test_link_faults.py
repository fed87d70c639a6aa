"""The posture stream under faults (issue 17): the robot emulator at the far end of a pty (or
TCP), real pyserial, the relay server between. Each test is one item of the issue; every one
checks the guarantee with numbers: each posture whose send returned is executed exactly once or
listed in `not_executed`, and a send that raised is never executed."""

from __future__ import annotations

import threading
import time
from collections import Counter

import numpy as np
import pytest
from motionnet.robot.client import RobotClient
from motionnet.robot.emulator import RobotEmulator, default_joint_map
from motionnet.robot.errors import JointMapError, LinkError, PostureError
from motionnet.robot.messages import FLAG_ESTOP
from motionnet.robot.relay import RelayServer

JOINTS = default_joint_map()


def wave(k: int) -> np.ndarray:
    return 0.4 * np.sin(0.1 * k + np.arange(len(JOINTS)))


def ran(emulator: RobotEmulator, count: int, timeout: float = 3.0) -> list[int]:
    """The robot's executed list once it has taken `count` postures (or at the timeout):
    acknowledged means accepted into its queue, executed comes a few frames later."""
    deadline = time.monotonic() + timeout
    while len(emulator.module.executed) < count and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.02)  # anything more (a repeat) would show now
    return emulator.record().executed


class Ledger:
    """What the caller was told about each posture: sent (a seq) or raised."""

    def __init__(self, client: RobotClient) -> None:
        self.client = client
        self.sent: list[int] = []
        self.raised = 0

    def send(self, k: int) -> int | None:
        try:
            seq = self.client.send_posture(wave(k)).seq
        except LinkError:
            self.raised += 1
            return None
        self.sent.append(seq)
        return seq

    def stream(self, first: int, count: int, period: float = 1 / 120) -> None:
        for k in range(first, first + count):
            self.send(k)
            time.sleep(period)

    def outcome(self, executed: list[int]) -> tuple[int, int, int, int]:
        """(executed once, reported, silent skips, repeated) over the postures sent."""
        runs = Counter(executed)
        reported = {r.seq for r in self.client.not_executed}
        once = sum(1 for s in self.sent if runs[s] == 1 and s not in reported)
        told = sum(1 for s in self.sent if runs[s] == 0 and s in reported)
        silent = sum(1 for s in self.sent if runs[s] == 0 and s not in reported)
        repeated = sum(1 for s in self.sent if runs[s] > 1 or (runs[s] and s in reported))
        return once, told, silent, repeated


def test_relay_carries_on_after_its_socket_port_is_closed_under_it() -> None:
    """The relay's socket:// link to the robot closed under it: reopened, nothing lost."""
    with RobotEmulator(JOINTS, transport="tcp") as emulator, \
            RelayServer(emulator.url) as relay, \
            RobotClient(relay.url, JOINTS, reconnect_timeout=3.0) as client:
        ledger = Ledger(client)
        ledger.stream(0, 20)
        assert client.flush(2.0) == []
        relay._serial._socket.close()  # what a close from the other thread leaves behind
        time.sleep(0.1)
        assert relay.alive
        ledger.stream(20, 40)
        assert client.flush(3.0) == []
        alive, reopens = relay.alive, relay.serial_reopens
        executed = ran(emulator, 60)
    assert alive and reopens >= 1
    assert ledger.outcome(executed) == (60, 0, 0, 0) and ledger.raised == 0
    assert executed == list(range(60))


def test_relay_survives_closes_racing_its_reads_and_writes(emulator: RobotEmulator) -> None:
    """The relay's port closed 100 times while both relay threads use it: pyserial raises
    TypeError ('NoneType' object cannot be interpreted as an integer) in the TCP thread's
    write when the close lands inside it, which killed that thread (3 of 4 runs before)."""
    with RelayServer(emulator.url) as relay, \
            RobotClient(relay.url, JOINTS, reconnect_timeout=3.0) as client:
        ledger = Ledger(client)
        stop = threading.Event()

        def closer() -> None:
            for _ in range(100):
                port = relay._serial
                if port is not None:
                    port.close()
                time.sleep(0.005)
            stop.set()

        thread = threading.Thread(target=closer)
        thread.start()
        k = 0
        while not stop.is_set():
            ledger.send(k)
            k += 1
            time.sleep(0.001)
        thread.join()
        ledger.stream(k, 20)
        assert client.flush(3.0) == []
        alive = relay.alive
        client.close()
        outcome = ledger.outcome(ran(emulator, len(ledger.sent)))
    assert alive
    assert outcome[2:] == (0, 0)
    assert outcome[0] + outcome[1] == len(ledger.sent) and outcome[0] >= 20


def test_no_send_returns_ok_for_a_posture_that_never_runs(emulator: RobotEmulator) -> None:
    """Through the relay, the robot's port down for 1 s and the client's reconnect timeout
    0.3 s: the TCP link reopens but no Status comes. The link used to count as up then, and
    the sends after the first failed reconnect returned OK for postures that never ran."""
    with RelayServer(emulator.url) as relay, \
            RobotClient(relay.url, JOINTS, reconnect_timeout=0.3, timeout=0.3) as client:
        ledger = Ledger(client)
        ledger.stream(0, 20)
        emulator.drop_port(down_time=1.0)
        ledger.stream(20, 150)  # 1.25 s at 120 Hz: through the outage and after it
        assert client.flush(3.0) == []
        status = client.status()
        executed = ran(emulator, len(ledger.sent))
    once, told, silent, repeated = ledger.outcome(executed)
    assert ledger.raised >= 1 and relay.serial_reopens >= 1
    assert (silent, repeated) == (0, 0)
    assert once == len(ledger.sent) == len(executed) and told == 0
    assert executed == sorted(executed) and status.missing == 0


def test_reconnect_on_a_healthy_link_works_every_time(emulator: RobotEmulator) -> None:
    """The reader of the old port marked the new link down: every other reconnect failed."""
    with RobotClient(emulator.url, JOINTS) as client:
        connected = []
        for k in range(6):
            client.reconnect()
            time.sleep(0.05)  # the old port's reader error would land here
            connected.append(client.connected)
            client.send_posture(wave(k))
        assert client.flush(2.0) == []
        reconnects = client.reconnects
    assert connected == [True] * 6 and reconnects == 6
    assert ran(emulator, 6) == list(range(6))


def test_noise_both_ways_every_posture_runs_once() -> None:
    """1 % of the bytes corrupted to and from the robot: the corrupted postures used to be
    lost (the robot skipped them and counted them missing); now they are resent."""
    with RobotEmulator(JOINTS, line_noise=(0.01, 0.01), noise_seed=5) as emulator, \
            RobotClient(emulator.url, JOINTS) as client:
        ledger = Ledger(client)
        ledger.stream(0, 120)
        assert client.flush(3.0) == []
        resent = client.resent
        ran(emulator, 120)
        record = emulator.record()
    assert emulator.bytes_corrupted[0] > 30 and emulator.bytes_corrupted[1] > 30
    assert resent > 0 and record.status.out_of_order > 0
    assert ledger.raised == 0 and ledger.outcome(record.executed) == (120, 0, 0, 0)
    assert record.executed == list(range(120)) and record.status.missing == 0


def test_lost_logs_do_not_close_the_send_window() -> None:
    """3 % of the robot's bytes corrupted: nearly every DataLog (143 bytes) is lost. The window
    moved only on logs, so after ~30 of them every send waited 1 s and raised 'queue of 32 is
    full' with the robot's queue empty; it now moves on the Status a probe asks for."""
    with RobotEmulator(JOINTS, line_noise=(0.0, 0.03), noise_seed=3) as emulator, \
            RobotClient(emulator.url, JOINTS, timeout=1.0) as client:
        ledger = Ledger(client)
        started = time.monotonic()
        ledger.stream(0, 90)
        elapsed = time.monotonic() - started
        assert client.flush(3.0) == []
        emulator.line_noise = (0.0, 0.0)
        client.reconnect()
        ledger.stream(90, 10)
        assert client.flush(2.0) == []
        logs = len(client.drain_logs())
        ran(emulator, 100)
        record = emulator.record()
    assert logs < 30  # the logs were lost ...
    assert ledger.raised == 0 and elapsed < 3.0  # ... and no send waited for them
    assert record.executed == list(range(100))


@pytest.mark.parametrize("step_size", [-1, 70000, 2.5, 0, True, "8"])
def test_bad_step_size_is_refused_before_it_takes_a_number(emulator: RobotEmulator,
                                                           step_size) -> None:
    with RobotClient(emulator.url, JOINTS) as client:
        client.send_posture(wave(0), step_size=10)
        with pytest.raises(PostureError, match="step_size") as error:
            client.send_posture(wave(1), step_size=step_size)
        assert error.value.field == "step_size" and client.next_seq == 1
        report = client.send_posture(wave(2), step_size=65535)
        assert client.flush(2.0) == []
        status = client.status()
    assert report.seq == 1 and report.step_size == 65535
    assert ran(emulator, 2) == [0, 1]
    assert (status.missing, status.out_of_order, status.refused) == (0, 0, 0)


def test_non_finite_ticks_are_refused_naming_the_joint(emulator: RobotEmulator) -> None:
    """A float array holding NaN or inf drove the motor to its minimum (NaN -> int64 min ->
    clamped); a fractional tick was truncated."""
    with RobotClient(emulator.url, JOINTS) as client:
        for bad, message in ((np.nan, "not finite"), (np.inf, "not finite"),
                             (2047.5, "whole number")):
            ticks = np.full(len(JOINTS), 2048.0)
            ticks[3] = bad
            with pytest.raises(JointMapError, match=message) as error:
                client.send_ticks(ticks)
            assert error.value.joint == "left_knee"
        assert client.next_seq == 0
        report = client.send_ticks(np.array([2100.0] + [2048.0] * 11))
        huge = client.send_posture([1e300, -1e300] + [0.0] * 10)
        assert client.flush(2.0) == []
    assert report.ticks[0] == 2100
    assert huge.ticks[:2] == (3072, 1024)  # each to its own limit, not the opposite one
    assert [(c.joint, c.sent_ticks) for c in huge.clamps] == [("left_hip_yaw", 3072),
                                                              ("left_hip_roll", 1024)]
    assert ran(emulator, 2) == [0, 1]


def test_emergency_stop_reports_the_postures_it_cleared(emulator: RobotEmulator) -> None:
    """The robot clears its queue on an emergency stop: the postures it held are reported, and
    the stream goes on after resume() (the robot skips the reported numbers)."""
    with RobotClient(emulator.url, JOINTS) as client:
        for k in range(25):  # far faster than the robot runs them: the queue fills
            client.send_posture(wave(k) * 2, step_size=4)
        status = client.estop()
        assert status.flags & FLAG_ESTOP
        reported = [r.seq for r in client.not_executed]
        client.resume()
        ledger = Ledger(client)
        ledger.stream(100, 10)
        assert client.flush(2.0) == []
        status = client.status()
        executed = ran(emulator, 25 - len(reported) + 10)
    assert len(reported) >= 5
    assert sorted(set(executed[:-10]) | set(reported)) == list(range(25))
    assert not set(executed) & set(reported)
    assert executed[-10:] == list(range(25, 35)) and ledger.sent == list(range(25, 35))
    # accepted: 0..N-1 and 25..34; skipped (reported, never received): N..24
    assert status.accepted + status.missing == 35 and status.missing <= len(reported)
