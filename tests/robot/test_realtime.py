"""The real-time module: circular queue, synchronous interpolation, data logs, safety."""

from __future__ import annotations

import math

import numpy as np
import pytest
from motionnet.robot.messages import (
    FLAG_CLAMPED,
    FLAG_ESTOP,
    FLAG_WATCHDOG,
    DataLog,
    EStop,
    Posture,
    Resume,
    Skip,
)
from motionnet.robot.realtime import Interpolation, PostureRing, RealTimeModule, interpolation_steps
from motionnet.robot.servo_model import EmulatedBoard


class RecordingBoard(EmulatedBoard):
    def __init__(self, ticks) -> None:
        super().__init__(np.asarray(ticks))
        self.written: list[list[int]] = []

    def write_goals(self, ticks) -> None:
        super().write_goals(ticks)
        self.written.append([int(v) for v in ticks])


def module(start=(0, 0, 0), capacity=4, **kwargs) -> tuple[RealTimeModule, RecordingBoard]:
    board = RecordingBoard(start)
    return RealTimeModule(board, [-5000] * 3, [5000] * 3, capacity=capacity, **kwargs), board


def test_ring_is_circular_and_refuses_when_full() -> None:
    ring: PostureRing[int] = PostureRing(3)
    assert [ring.push(v) for v in (1, 2, 3, 4)] == [True, True, True, False]
    assert ring.pop() == 1 and ring.push(5)  # wraps around the end of the slots
    assert [ring.pop() for _ in range(4)] == [2, 3, 5, None]


def test_steps_are_largest_difference_over_step_size() -> None:
    assert interpolation_steps(np.array([0, 0, 0]), np.array([100, -35, 7]), 10) == 10
    assert interpolation_steps(np.array([0, 0]), np.array([101, 0]), 10) == 11
    assert interpolation_steps(np.array([0]), np.array([0]), 10) == 1
    # a velocity limit of 5 ticks per step on the second motor lengthens the move
    assert interpolation_steps(np.array([0, 0]), np.array([100, 60]), 10,
                               np.array([50.0, 5.0])) == 12


def test_velocity_limit_is_never_exceeded_by_rounding() -> None:
    """7.82 ticks per step (6 rad/s on an XM430 at 2 ms) over 100 ticks: 13 steps would be
    7.69 a step on average but rounding makes some steps 8; the plan must use 7."""
    limit = np.array([7.82])
    steps = interpolation_steps(np.array([0]), np.array([100]), 1000, limit)
    move = Interpolation(np.array([0]), np.array([100]), steps)
    positions = [0] + [int(move.position(k)[0]) for k in range(1, steps + 1)]
    assert steps == 15 and positions[-1] == 100
    assert max(np.diff(positions)) == 7
    # under one tick per step a motor still moves one tick at a time
    assert interpolation_steps(np.array([0]), np.array([5]), 1000, np.array([0.4])) == 5


def test_all_motors_start_and_end_together() -> None:
    rt, board = module()
    rt.handle(Posture(0, 10, (100, -35, 7)), 0.0)
    logs = [m for k in range(12) for m in rt.tick(k * 0.002)]
    moves = board.written[:10]
    assert len(logs) == 1 and logs[0].steps == 10
    assert moves[-1] == [100, -35, 7] and moves[-2] != [100, -35, 7]
    # every motor moved on every step (each by its own increment): they start together
    assert all(abs(a) > 0 for a in moves[0][:2]) and moves[0] == [10, -4, 1]
    increments = np.diff(np.array([[0, 0, 0]] + moves), axis=0)
    assert np.allclose(increments.mean(axis=0), [10.0, -3.5, 0.7])
    assert board.written[10:] == [[100, -35, 7]] * 2  # then it holds


def test_each_posture_taken_makes_a_data_log() -> None:
    rt, board = module(record=True)
    for seq in range(3):
        rt.handle(Posture(seq, 50, (seq * 100, 0, 0)), 0.001 * seq)
    logs = [m for k in range(20) for m in rt.tick(0.01 + k * 0.002)]
    assert [log.seq for log in logs] == [0, 1, 2] and rt.executed == [0, 1, 2]
    assert all(isinstance(log, DataLog) for log in logs)
    assert [log.steps for log in logs] == [1, 2, 2]
    assert logs[1].received_time == pytest.approx(0.001)
    assert len(logs[0].foot_pressure) == 8 and sum(logs[0].foot_pressure) == pytest.approx(
        3.0 * 9.81, abs=0.1)
    assert logs[0].accelerometer[2] == pytest.approx(9.81, abs=0.5)


def test_sequence_numbers_out_of_order_duplicate_and_queue_full() -> None:
    """Go-back-N: a posture ahead of next_seq is refused and answered (once per 20 ms) with a
    Status naming where to resend from; nothing is ever skipped unless a Skip says so."""
    rt, _ = module(capacity=2)
    rt.handle(Posture(0, 10, (1, 1, 1)), 0)
    rt.handle(Posture(0, 10, (1, 1, 1)), 0)          # again: ignored
    nack = rt.handle(Posture(3, 10, (2, 2, 2)), 0)   # 1 and 2 never arrived: refused
    quiet = rt.handle(Posture(4, 10, (2, 2, 2)), 0.005)  # answered already
    later = rt.handle(Posture(4, 10, (2, 2, 2)), 0.03)   # 20 ms on: answered again
    assert [m.next_seq for m in nack] == [1] and quiet == [] and [m.next_seq for m in later] == [1]
    rt.handle(Posture(1, 10, (2, 2, 2)), 0.03)       # the resend
    replies = rt.handle(Posture(2, 10, (3, 3, 3)), 0.03)  # the queue holds 2: refused
    status = rt.status()
    assert (status.accepted, status.duplicates, status.missing, status.refused,
            status.out_of_order) == (2, 1, 0, 1, 3)
    assert status.next_seq == 2 and replies[0].next_seq == 2  # resend from 2
    rt.tick(0.04)
    assert rt.status().last_started == 0
    assert rt.handle(Skip(5), 0.05)[0].next_seq == 5 and rt.status().missing == 3
    assert rt.handle(Skip(1), 0.05)[0].next_seq == 5  # never backwards


def test_goals_beyond_the_robots_limits_are_clamped() -> None:
    rt, board = module()
    rt.handle(Posture(0, 10000, (9000, -9000, 0)), 0)
    log = rt.tick(0.0)[0]
    assert board.written[-1] == [5000, -5000, 0]
    assert log.flags & FLAG_CLAMPED and rt.status().clamped == 2


def test_emergency_stop_freezes_and_refuses_until_resume() -> None:
    rt, board = module()
    rt.handle(Posture(0, 10, (100, 0, 0)), 0)
    for k in range(3):
        rt.tick(k * 0.002)
    board.advance(0.05)
    rt.handle(Posture(1, 10, (200, 0, 0)), 0.01)
    status = rt.handle(EStop(), 0.01)[0]
    frozen = board.read_encoders().tolist()
    assert status.flags & FLAG_ESTOP and status.queue_used == 0
    rt.handle(Posture(2, 10, (300, 0, 0)), 0.02)
    for k in range(5):
        rt.tick(0.02 + k * 0.002)
    assert board.written[-1] == frozen and rt.status().refused == 1
    # posture 1 was accepted and cleared, 2 refused: the sender skips them (it reported them)
    assert (rt.status().last_started, rt.status().next_seq) == (0, 2)
    rt.handle(Skip(3), 0.03)
    assert rt.status().flags & FLAG_ESTOP  # a Skip does not release the stop
    rt.handle(Resume(), 0.03)
    rt.handle(Posture(3, 10, (50, 0, 0)), 0.03)
    assert rt.tick(0.04)[0].seq == 3


def test_watchdog_holds_the_last_posture() -> None:
    rt, board = module(watchdog_timeout=0.1)
    rt.handle(Posture(0, 10, (40, 20, 0)), 0.0)
    out = [m for k in range(100) for m in rt.tick(k * 0.002)]
    assert math.isclose(out[-1].robot_time, 0.102, abs_tol=0.003)
    assert out[-1].flags & FLAG_WATCHDOG and rt.status().flags & FLAG_WATCHDOG
    assert board.written[-50:] == [[40, 20, 0]] * 50
    rt.handle(Posture(1, 10, (0, 0, 0)), 0.3)
    assert not rt.status().flags & FLAG_WATCHDOG


def test_postures_that_arrive_early_are_held_until_the_missing_one_comes() -> None:
    """1 is lost, 2 and 3 arrive: they are held (the Status says so, bit per posture), not
    accepted; the resent 1 lets all three in, in order, so only 1 had to be sent again."""
    rt, _ = module(capacity=8, record=True)
    rt.handle(Posture(0, 10, (1, 1, 1)), 0)
    nack = rt.handle(Posture(2, 10, (2, 2, 2)), 0.001)[0]
    rt.handle(Posture(3, 10, (3, 3, 3)), 0.002)
    status = rt.status()
    assert (nack.next_seq, status.next_seq, status.accepted, status.held) == (1, 1, 1, 0b11)
    rt.handle(Posture(1, 10, (4, 4, 4)), 0.01)
    status = rt.status()
    assert (status.next_seq, status.accepted, status.held, status.duplicates) == (4, 4, 0, 0)
    logs = [m for k in range(40) for m in rt.tick(0.02 + k * 0.002)]
    assert [log.seq for log in logs] == [0, 1, 2, 3] and rt.executed == [0, 1, 2, 3]
    assert [seq for seq, _ in rt.arrivals] == [0, 1, 2, 3]
