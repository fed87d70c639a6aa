"""The real-time module: circular queue, synchronous interpolation, data logs, safety."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot.messages import FLAG_CLAMPED, FLAG_ESTOP, FLAG_WATCHDOG, DataLog, EStop, Posture, Resume
from robot.realtime import PostureRing, RealTimeModule, interpolation_steps
from robot.servo_model import EmulatedBoard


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


def test_sequence_numbers_missing_duplicate_and_queue_full() -> None:
    rt, _ = module(capacity=2)
    rt.handle(Posture(0, 10, (1, 1, 1)), 0)
    rt.handle(Posture(0, 10, (1, 1, 1)), 0)          # again: ignored
    rt.handle(Posture(3, 10, (2, 2, 2)), 0)          # 1 and 2 never arrived
    replies = rt.handle(Posture(4, 10, (3, 3, 3)), 0)  # the queue holds 2: refused
    status = rt.status()
    assert (status.accepted, status.duplicates, status.missing, status.refused) == (2, 1, 2, 1)
    assert status.next_seq == 4 and replies[0].next_seq == 4  # resend from 4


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
