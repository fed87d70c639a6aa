"""The client library the Blender panel calls: connect, stream postures, read the data logs back,
emergency-stop, and survive a dropped port without skipping or repeating a posture.

Every posture carries a sequence number. The client keeps the postures the robot has not yet
confirmed; after a reconnect it asks the robot which sequence number it expects next and resends
from exactly there (the robot also ignores any sequence number it has already accepted).
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import serial

from .errors import LinkError, SafetyError
from .framing import FrameEncoder
from .joint_map import Clamp, JointMap
from .link import DEFAULT_BAUDRATE, open_link
from .messages import (
    FLAG_ESTOP,
    ROBOT_KINDS,
    DataLog,
    EStop,
    Hello,
    Message,
    MessageStream,
    Posture,
    Resume,
    Status,
    encode_message,
)


@dataclass(frozen=True)
class SendReport:
    """What went out for one posture: its sequence number, goals, step size and the clamps."""

    seq: int
    ticks: tuple[int, ...]
    step_size: int
    clamps: tuple[Clamp, ...]
    sent_time: float


class RobotClient:
    """A posture stream to one robot over any serial_for_url link."""

    def __init__(self, url: str, joint_map: JointMap, baudrate: int = DEFAULT_BAUDRATE,
                 control_hz: float = 500.0, frame_rate: float = 60.0, timeout: float = 1.0,
                 reconnect_timeout: float = 2.0,
                 tx_filter: Callable[[bytes], bytes] | None = None,
                 on_log: Callable[[DataLog], None] | None = None,
                 max_logs: int = 100_000) -> None:
        self.url = url
        self.joint_map = joint_map
        self.baudrate = baudrate
        self.control_hz = control_hz
        self.frame_rate = frame_rate
        self.timeout = timeout
        self.reconnect_timeout = reconnect_timeout
        self.tx_filter = tx_filter
        self.on_log = on_log
        self.logs: deque[DataLog] = deque(maxlen=max_logs)
        self.latest_log: DataLog | None = None
        self.latest_status: Status | None = None
        self.reconnects = 0
        self.resent = 0
        self.send_times: dict[int, float] = {}  # seq -> time.monotonic() when written
        self.log_times: dict[int, float] = {}   # seq -> time.monotonic() when its log arrived
        self._serial: serial.SerialBase | None = None
        self._encoder = FrameEncoder()
        self._stream = MessageStream(ROBOT_KINDS)
        self._write_lock = threading.Lock()
        self._state = threading.Condition()
        self._statuses: dict[int, Status] = {}
        self._nonces = itertools.count(1)
        self._pending: deque[Posture] = deque()
        self._next_seq = 0
        self._last_started = -1
        self._window = 16
        self._last_ticks = np.array([j.zero_offset for j in joint_map.joints], dtype=np.int64)
        self._down = threading.Event()
        self._closed = threading.Event()
        self._reader: threading.Thread | None = None

    # connection ----------------------------------------------------------------------------

    def connect(self) -> Status:
        """Open the link, learn where the robot's sequence stands, start reading."""
        self._closed.clear()
        self._open()
        if self._reader is None:
            self._reader = threading.Thread(target=self._read_loop, name="robot-client",
                                            daemon=True)
            self._reader.start()
        return self._resume_stream()

    def _open(self) -> None:
        deadline = time.monotonic() + self.reconnect_timeout
        while True:
            try:
                port = open_link(self.url, self.baudrate)
                break
            except (serial.SerialException, OSError, ValueError) as exc:
                if time.monotonic() > deadline:
                    raise LinkError(f"cannot open {self.url}: {exc}") from exc
                time.sleep(0.02)
        with self._write_lock:
            self._serial = port
            self._encoder.reset()
            self._stream = MessageStream(ROBOT_KINDS)
            self._down.clear()

    def _resume_stream(self) -> Status:
        status = self.status()
        with self._state:
            self._window = max(1, status.queue_capacity - 2)
            self._next_seq = max(self._next_seq, status.next_seq)
            while self._pending and self._pending[0].seq < status.next_seq:
                self._pending.popleft()
            resend = list(self._pending)
        for posture in resend:
            self._write(encode_message(self._encoder, posture))
        self.resent += len(resend)
        return status

    def reconnect(self) -> Status:
        """Reopen the port (retrying until reconnect_timeout) and resume the stream."""
        self._close_port()
        self._open()
        self.reconnects += 1
        return self._resume_stream()

    def close(self) -> None:
        self._closed.set()
        if self._reader is not None:
            self._reader.join(timeout=2)
            self._reader = None
        self._close_port()

    def _close_port(self) -> None:
        with self._write_lock:
            if self._serial is not None:
                try:
                    self._serial.close()
                except (serial.SerialException, OSError):
                    pass
            self._serial = None
            self._down.set()

    def __enter__(self) -> RobotClient:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def connected(self) -> bool:
        return self._serial is not None and not self._down.is_set()

    # wire ----------------------------------------------------------------------------------

    def _write(self, frame: bytes) -> None:
        with self._write_lock:
            if self._serial is None or self._down.is_set():
                raise LinkError(f"link to {self.url} is down")
            data = self.tx_filter(frame) if self.tx_filter else frame
            try:
                self._serial.write(data)
            except (serial.SerialException, OSError) as exc:
                self._down.set()
                raise LinkError(f"write to {self.url} failed: {exc}") from exc

    def _send(self, message: Message) -> None:
        """Send; on a dropped link, reconnect once (bounded) and resume."""
        try:
            self._write(encode_message(self._encoder, message))
        except LinkError:
            self.reconnect()
            if not isinstance(message, Posture):  # postures were resent from _pending
                self._write(encode_message(self._encoder, message))

    def _read_loop(self) -> None:
        while not self._closed.is_set():
            port = self._serial
            if port is None or self._down.is_set():
                time.sleep(0.005)
                continue
            try:
                data = port.read(max(1, port.in_waiting))
            except (serial.SerialException, OSError, TypeError, AttributeError):
                self._down.set()
                continue
            if data:
                for message in self._stream.feed(data):
                    self._dispatch(message)

    def _dispatch(self, message: Message) -> None:
        with self._state:
            if isinstance(message, DataLog):
                self.log_times.setdefault(message.seq, time.monotonic())
                self.logs.append(message)
                self.latest_log = message
                self._last_started = max(self._last_started, message.seq)
                while self._pending and self._pending[0].seq <= message.seq:
                    self._pending.popleft()
            elif isinstance(message, Status):
                self.latest_status = message
                if message.nonce:
                    self._statuses[message.nonce] = message
                while self._pending and self._pending[0].seq < message.next_seq:
                    self._pending.popleft()
            self._state.notify_all()
        if isinstance(message, DataLog) and self.on_log is not None:
            self.on_log(message)

    # requests ------------------------------------------------------------------------------

    def status(self, timeout: float | None = None) -> Status:
        """Ask the robot for its Status (retrying the Hello if a frame was lost)."""
        timeout = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + timeout
        while True:
            nonce = next(self._nonces) & 0xFFFFFFFF or 1
            self._write(encode_message(self._encoder, Hello(nonce)))
            retry = min(deadline, time.monotonic() + 0.1)
            with self._state:
                while nonce not in self._statuses and time.monotonic() < retry:
                    self._state.wait(retry - time.monotonic())
                if nonce in self._statuses:
                    return self._statuses.pop(nonce)
            if time.monotonic() >= deadline:
                raise LinkError(f"no status from {self.url} within {timeout} s")

    def estop(self) -> Status:
        """Emergency stop: the robot freezes where it is and refuses postures until resume()."""
        deadline = time.monotonic() + self.timeout
        while True:
            self._send(EStop())
            status = self.status()
            if status.flags & FLAG_ESTOP or time.monotonic() > deadline:
                return status

    def resume(self) -> Status:
        self._send(Resume())
        status = self.status()
        with self._state:
            self._pending.clear()
            self._next_seq = max(self._next_seq, status.next_seq)
        return status

    def step_size_for(self, ticks: np.ndarray) -> int:
        """Step size that makes a posture last one frame: the largest move over the control
        steps in a frame (the thesis' speed control, set from the frame rate)."""
        steps = max(1, math.floor(self.control_hz / self.frame_rate))
        largest = int(np.abs(np.asarray(ticks) - self._last_ticks).max(initial=0))
        return max(1, math.ceil(largest / steps))

    def send_posture(self, angles: Mapping[str, float] | Sequence[float] | np.ndarray,
                     step_size: int | None = None) -> SendReport:
        """Send joint angles (radians); goals outside the limits are clamped and reported."""
        conversion = self.joint_map.to_ticks(angles)
        return self._send_conversion(conversion.ticks, conversion.clamps, step_size)

    def send_ticks(self, ticks: Sequence[int] | np.ndarray,
                   step_size: int | None = None) -> SendReport:
        """Send encoder goals directly (still clamped and reported)."""
        conversion = self.joint_map.clamp(np.asarray(ticks, dtype=np.int64))
        return self._send_conversion(conversion.ticks, conversion.clamps, step_size)

    def _send_conversion(self, ticks: np.ndarray, clamps: tuple[Clamp, ...],
                         step_size: int | None) -> SendReport:
        status = self.latest_status
        if status is not None and status.flags & FLAG_ESTOP:
            raise SafetyError("emergency stop engaged: call resume() first")
        step = step_size or self.step_size_for(ticks)
        self._wait_window()
        with self._state:
            seq = self._next_seq
            self._next_seq += 1
            posture = Posture(seq, step, tuple(int(v) for v in ticks))
            self._pending.append(posture)
        self._last_ticks = np.asarray(ticks, dtype=np.int64)
        now = time.monotonic()
        self.send_times[seq] = now
        self._send(posture)
        return SendReport(seq, posture.ticks, step, clamps, now)

    def _wait_window(self) -> None:
        """Flow control: never more postures in flight than the robot's queue can hold, so it
        never has to refuse one (a refused posture would be a skipped one)."""
        deadline = time.monotonic() + self.timeout
        with self._state:
            while self._next_seq - 1 - self._last_started >= self._window:
                if self._down.is_set():
                    return  # the send will reconnect and resume
                if time.monotonic() > deadline:
                    raise LinkError(f"the robot took no posture for {self.timeout} s: its "
                                    f"queue of {self._window + 2} is full")
                self._state.wait(0.01)

    def wait_for_log(self, seq: int, timeout: float | None = None) -> DataLog | None:
        """Block until the robot has taken posture `seq` (or a later one) from its queue."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        with self._state:
            while self._last_started < seq and time.monotonic() < deadline:
                self._state.wait(0.01)
            return self.latest_log if self._last_started >= seq else None

    def drain_logs(self) -> list[DataLog]:
        with self._state:
            logs = list(self.logs)
            self.logs.clear()
            return logs

    @property
    def next_seq(self) -> int:
        return self._next_seq
