"""An emulated motor board: first-order servos with a velocity limit and plausible sensors, so
the real-time module can be exercised end to end without a robot."""

from __future__ import annotations

import math

import numpy as np

from .messages import PRESSURE_SENSORS
from .realtime import SensorSample

GRAVITY = 9.81


class EmulatedBoard:
    """Servo i moves toward its goal as d(pos)/dt = (goal - pos) / time_constant, capped at
    max_ticks_per_second; encoders read the rounded position."""

    def __init__(self, initial_ticks: np.ndarray, time_constant: float = 0.01,
                 max_ticks_per_second: np.ndarray | float = 8000.0,
                 ticks_per_radian: float = 4096 / (2 * math.pi), mass: float = 3.0,
                 seed: int = 0) -> None:
        self.position = np.asarray(initial_ticks, dtype=float).copy()
        self.zero = self.position.copy()
        self.velocity = np.zeros_like(self.position)
        self.goal = np.asarray(initial_ticks, dtype=np.int64).copy()
        self.time_constant = time_constant
        self.max_speed = np.broadcast_to(np.asarray(max_ticks_per_second, dtype=float),
                                         self.position.shape).copy()
        self.ticks_per_radian = ticks_per_radian
        self.weight = mass * GRAVITY
        self._acceleration = np.zeros_like(self.position)
        self._rng = np.random.default_rng(seed)
        self.goals_written = 0

    def write_goals(self, ticks: np.ndarray) -> None:
        self.goal = np.asarray(ticks, dtype=np.int64).copy()
        self.goals_written += 1

    def read_encoders(self) -> np.ndarray:
        return np.rint(self.position).astype(np.int64)

    def advance(self, dt: float) -> None:
        """Integrate the servo dynamics over dt (exact first-order step, then the speed cap)."""
        error = self.goal - self.position
        step = error * (1.0 - math.exp(-dt / self.time_constant))
        step = np.clip(step, -self.max_speed * dt, self.max_speed * dt)
        velocity = step / dt
        self._acceleration = (velocity - self.velocity) / dt
        self.velocity = velocity
        self.position += step

    def read_sensors(self) -> SensorSample:
        """Weight split between the soles by the first joint's angle (a hip roll sway), gravity
        plus joint accelerations on the accelerometer, joint rates on the gyro."""
        if not self.position.size:
            return SensorSample((0.0,) * PRESSURE_SENSORS, (0.0, 0.0, GRAVITY), (0.0, 0.0, 0.0))
        sway = (self.position[0] - self.zero[0]) / self.ticks_per_radian
        left_share = 0.5 + 0.4 * math.tanh(2.0 * sway)
        half = PRESSURE_SENSORS // 2
        noise = self._rng.normal(0.0, 0.01, PRESSURE_SENSORS)
        pressure = [self.weight * left_share / half + n for n in noise[:half]]
        pressure += [self.weight * (1 - left_share) / half + n for n in noise[half:]]
        mean_acc = float(np.mean(self._acceleration)) / self.ticks_per_radian
        mean_rate = float(np.mean(self.velocity)) / self.ticks_per_radian
        accel = (0.002 * mean_acc, 0.0, GRAVITY + 0.001 * abs(mean_acc))
        gyro = (mean_rate, 0.0, 0.0)
        return SensorSample(tuple(pressure), accel, gyro)
