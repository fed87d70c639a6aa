"""The whole posture stream against the robot emulator at the far end of a pty (and over TCP):
client library, relay server, data logs back, safety and reconnects."""

from __future__ import annotations

import time

import numpy as np
import pytest
from motionnet.robot.client import RobotClient
from motionnet.robot.emulator import RobotEmulator, default_joint_map
from motionnet.robot.errors import SafetyError
from motionnet.robot.messages import FLAG_ESTOP, FLAG_WATCHDOG
from motionnet.robot.relay import RelayServer

JOINTS = default_joint_map()


def wave(k: int) -> np.ndarray:
    return 0.4 * np.sin(0.1 * k + np.arange(len(JOINTS)))


def stream(client: RobotClient, first: int, count: int, period: float = 1 / 120) -> None:
    for k in range(first, first + count):
        client.send_posture(wave(k))
        time.sleep(period)


def settle(client: RobotClient, seq: int) -> None:
    assert client.wait_for_log(seq, timeout=3.0) is not None, f"posture {seq} never started"


def test_postures_stream_over_a_pty_and_logs_come_back(emulator: RobotEmulator) -> None:
    with RobotClient(emulator.url, JOINTS) as client:
        assert client.latest_status.next_seq == 0
        stream(client, 0, 60)
        settle(client, 59)
        time.sleep(0.1)
        record = emulator.record()
        logs = client.drain_logs()
    assert record.executed == list(range(60))
    assert [log.seq for log in logs] == list(range(60))
    assert record.status.missing == record.status.duplicates == 0
    assert record.status.frames_lost == record.status.frames_rejected == 0
    # the robot ends on the last posture's encoder values (servo dynamics settled)
    target = JOINTS.to_ticks(wave(59)).ticks
    assert np.abs(np.array(record.final_encoders) - target).max() <= 2
    last = logs[-1]
    assert len(last.encoders) == len(JOINTS) and len(last.foot_pressure) == 8
    assert sum(last.foot_pressure) == pytest.approx(3.0 * 9.81, abs=0.5)
    assert last.started_time >= last.received_time


def test_clamped_goals_are_reported_and_never_sent(emulator: RobotEmulator) -> None:
    with RobotClient(emulator.url, JOINTS) as client:
        angles = np.zeros(len(JOINTS))
        angles[2] = 3.0   # 2048 + 1956 ticks, beyond max 3072
        angles[5] = -2.0  # below min 1024
        report = client.send_posture(angles)
        settle(client, report.seq)
    assert [(c.joint, c.requested_ticks, c.sent_ticks) for c in report.clamps] == [
        ("left_hip_pitch", 4004, 3072), ("left_ankle_roll", 744, 1024)]
    assert emulator.record().status.clamped == 0  # the robot never saw an out-of-limit goal


def test_emergency_stop_freezes_the_robot(emulator: RobotEmulator) -> None:
    with RobotClient(emulator.url, JOINTS) as client:
        stream(client, 0, 20)
        status = client.estop()
        assert status.flags & FLAG_ESTOP and status.queue_used == 0
        frozen = emulator.record().final_encoders
        with pytest.raises(SafetyError):
            client.send_posture(wave(40))
        time.sleep(0.1)
        assert np.abs(np.array(emulator.record().final_encoders) - frozen).max() <= 40
        client.resume()
        report = client.send_posture(wave(0))
        settle(client, report.seq)
        assert not client.status().flags & FLAG_ESTOP


def test_watchdog_holds_the_last_posture_when_the_stream_stops() -> None:
    with RobotEmulator(JOINTS, watchdog_timeout=0.1) as emulator, \
            RobotClient(emulator.url, JOINTS) as client:
        stream(client, 0, 30)
        time.sleep(0.3)
        status = client.status()
        held = emulator.record().final_encoders
        time.sleep(0.2)
        assert status.flags & FLAG_WATCHDOG
        assert emulator.record().final_encoders == held
        assert np.abs(np.array(held) - JOINTS.to_ticks(wave(29)).ticks).max() <= 2


def test_reconnect_after_the_port_drops_skips_and_repeats_nothing(
        emulator: RobotEmulator) -> None:
    with RobotClient(emulator.url, JOINTS) as client:
        stream(client, 0, 40, period=1 / 240)
        emulator.drop_port(down_time=0.1)
        stream(client, 40, 40, period=1 / 240)
        emulator.drop_port(down_time=0.05)
        stream(client, 80, 40, period=1 / 240)
        settle(client, 119)
        time.sleep(0.05)
        record = emulator.record()
        reconnects = client.reconnects
    assert emulator.drops == 2 and reconnects == 2
    assert record.executed == list(range(120))
    assert record.status.duplicates == 0 and record.status.missing == 0


def test_socket_url_reaches_the_emulator_over_tcp() -> None:
    with RobotEmulator(JOINTS, transport="tcp") as emulator, \
            RobotClient(emulator.url, JOINTS) as client:
        assert emulator.url.startswith("socket://127.0.0.1:")
        stream(client, 0, 30)
        settle(client, 29)
        assert emulator.record().executed == list(range(30))


def test_relay_server_between_client_and_robot(emulator: RobotEmulator) -> None:
    with RelayServer(emulator.url) as relay, RobotClient(relay.url, JOINTS) as client:
        assert relay.address[0] == "127.0.0.1"
        stream(client, 0, 30)
        settle(client, 29)
        emulator.drop_port(down_time=0.05)  # the robot's serial link drops behind the relay
        time.sleep(0.02)
        stream(client, 30, 30)
        settle(client, 59)
        time.sleep(0.05)
        record = emulator.record()
        assert record.executed == list(range(60))
        assert relay.serial_reopens >= 1 and client.reconnects >= 1
        assert relay.to_robot >= 60 and relay.to_client >= 60
        assert relay.latest_log is not None and relay.latest_log.seq == 59


def test_corrupted_bytes_on_the_pty_are_detected_and_resent(emulator: RobotEmulator) -> None:
    """Flip 2 % of the bytes the client writes: no corrupted posture is accepted, and every one
    is resent until the robot has it, so all run once, in order."""
    import random

    rng = random.Random(11)
    enabled = [False]
    damaged = [0]

    def corrupt(frame: bytes) -> bytes:
        if not enabled[0]:
            return frame
        data = bytearray(frame)
        spots = [k for k in range(len(data)) if rng.random() < 0.02]
        for k in spots:
            data[k] ^= rng.randrange(1, 256)
        damaged[0] += bool(spots)
        return bytes(data)

    with RobotClient(emulator.url, JOINTS, tx_filter=corrupt) as client:
        enabled[0] = True
        stream(client, 0, 150, period=1 / 300)
        assert client.flush(3.0) == []
        enabled[0] = False
        status = client.status()
        settle(client, 149)
        resent = client.resent
    record = emulator.record()
    assert damaged[0] > 20 and resent >= 20
    assert record.executed == list(range(150))
    assert status.frames_rejected + status.frames_lost >= damaged[0] // 2
    assert status.out_of_order > 0 and status.missing == 0 and client.not_executed == []
    # what the robot queued is what was sent: no corrupted goal got through a CRC
    sent = [tuple(JOINTS.to_ticks(wave(k)).ticks) for k in range(150)]
    assert [p.ticks for p in emulator.module.received] == sent
