"""Emulated Dynamixel X-series servos on a Protocol 2.0 bus, behind a pty: the far end that our
bus client and the ROBOTIS SDK talk to in tests. Control table, status replies in ID order,
first-order position dynamics while torque is on."""

from __future__ import annotations

import math
import os
import select
import struct
import threading
import time
import tty

from . import dynamixel as dx

TABLE_SIZE = 228  # the XM430 RAM area ends at 227
# (address, size) of the fields a host may write; everything else is read-only here
WRITABLE = {(dx.ID_ADDRESS, 1), (8, 1), (dx.TORQUE_ENABLE, 1), (65, 1), (104, 4), (108, 4),
            (112, 4), (dx.GOAL_POSITION, 4)}
WRITABLE_BYTES = {a + k for a, n in WRITABLE for k in range(n)}


class EmulatedServo:
    """One servo's control table; position follows the goal with a time constant."""

    def __init__(self, dxl_id: int, model_number: int = 1030, firmware: int = 38,
                 present_position: int = 2048, voltage: int = 120, temperature: int = 36,
                 time_constant: float = 0.01) -> None:
        self.table = bytearray(TABLE_SIZE)
        self.set(dx.MODEL_NUMBER, 2, model_number)
        self.set(dx.FIRMWARE_VERSION, 1, firmware)
        self.set(dx.ID_ADDRESS, 1, dxl_id)
        self.set(dx.GOAL_POSITION, 4, present_position)
        self.set(dx.PRESENT_POSITION, 4, present_position)
        self.set(dx.PRESENT_INPUT_VOLTAGE, 2, voltage)
        self.set(dx.PRESENT_TEMPERATURE, 1, temperature)
        self.position = float(present_position)
        self.time_constant = time_constant
        self.pending: tuple[int, bytes] | None = None  # a reg write awaiting Action

    @property
    def dxl_id(self) -> int:
        return self.table[dx.ID_ADDRESS]

    def get(self, address: int, size: int) -> int:
        return int.from_bytes(self.table[address: address + size], "little", signed=size == 4)

    def set(self, address: int, size: int, value: int) -> None:
        self.table[address: address + size] = int(value).to_bytes(size, "little",
                                                                  signed=size == 4 and value < 0)

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        if length == 0 or address + length > TABLE_SIZE:
            return dx.ERROR_ACCESS, b""
        return 0, bytes(self.table[address: address + length])

    def write(self, address: int, data: bytes) -> int:
        span = range(address, address + len(data))
        if not data or address + len(data) > TABLE_SIZE or not set(span) <= WRITABLE_BYTES:
            return dx.ERROR_ACCESS
        self.table[address: address + len(data)] = data
        return 0

    def advance(self, dt: float) -> None:
        if self.table[dx.TORQUE_ENABLE]:
            goal = self.get(dx.GOAL_POSITION, 4)
            self.position += (goal - self.position) * (1 - math.exp(-dt / self.time_constant))
            self.set(dx.PRESENT_POSITION, 4, round(self.position))


class DynamixelBusEmulator:
    """Servos on one bus; answers instruction packets as the real ones would, in ID order."""

    def __init__(self, servos: list[EmulatedServo]) -> None:
        self.servos = {servo.dxl_id: servo for servo in servos}
        self.reader = dx.PacketReader()
        self.goal_writes: list[dict[int, int]] = []  # every sync write of goal positions
        self.instructions = 0

    def receive(self, data: bytes) -> bytes:
        """Bytes in from the host, the status packets to send back."""
        out = bytearray()
        for packet in self.reader.feed(data):
            if not packet.is_status:
                out += self.execute(packet)
        return bytes(out)

    def execute(self, packet: dx.Packet) -> bytes:
        self.instructions += 1
        kind, params = packet.instruction, packet.params
        ordered = [self.servos[i] for i in sorted(self.servos)]
        targets = ordered if packet.dxl_id == dx.BROADCAST_ID else (
            [self.servos[packet.dxl_id]] if packet.dxl_id in self.servos else [])
        unicast = packet.dxl_id != dx.BROADCAST_ID
        out = bytearray()
        if kind == dx.PING:
            for servo in targets:
                out += dx.build_status(servo.dxl_id, 0, servo.read(dx.MODEL_NUMBER, 2)[1]
                                       + servo.read(dx.FIRMWARE_VERSION, 1)[1])
        elif kind == dx.READ and unicast:
            for servo in targets:
                if len(params) != 4:
                    out += dx.build_status(servo.dxl_id, dx.ERROR_DATA_LENGTH)
                    continue
                error, data = servo.read(*struct.unpack("<HH", params))
                out += dx.build_status(servo.dxl_id, error, data)
        elif kind in (dx.WRITE, dx.REG_WRITE):
            for servo in targets:
                if len(params) < 3:
                    error = dx.ERROR_DATA_LENGTH
                elif kind == dx.WRITE:
                    error = servo.write(struct.unpack_from("<H", params)[0], params[2:])
                else:
                    servo.pending, error = (struct.unpack_from("<H", params)[0], params[2:]), 0
                if unicast:
                    out += dx.build_status(servo.dxl_id, error)
        elif kind == dx.ACTION:
            for servo in targets:
                if servo.pending is not None:
                    servo.write(*servo.pending)
                    servo.pending = None
                if unicast:
                    out += dx.build_status(servo.dxl_id)
        elif kind in (dx.FACTORY_RESET, dx.REBOOT, dx.CLEAR):
            for servo in targets:
                if unicast:
                    out += dx.build_status(servo.dxl_id)
        elif kind == dx.SYNC_READ and len(params) >= 4:
            address, length = struct.unpack_from("<HH", params)
            for dxl_id in params[4:]:
                if dxl_id in self.servos:
                    error, data = self.servos[dxl_id].read(address, length)
                    out += dx.build_status(dxl_id, error, data)
        elif kind == dx.SYNC_WRITE:
            address, length, data = dx.decode_sync_write(packet)
            for dxl_id, value in data.items():
                if dxl_id in self.servos:
                    self.servos[dxl_id].write(address, value)
            if address == dx.GOAL_POSITION and length == 4:
                self.goal_writes.append({i: struct.unpack("<i", v)[0] for i, v in data.items()})
        elif kind == dx.BULK_READ:
            for k in range(0, len(params) - 4, 5):
                dxl_id, address, length = struct.unpack_from("<BHH", params, k)
                if dxl_id in self.servos:
                    error, data = self.servos[dxl_id].read(address, length)
                    out += dx.build_status(dxl_id, error, data)
        elif kind == dx.BULK_WRITE:
            k = 0
            while k + 5 <= len(params):
                dxl_id, address, length = struct.unpack_from("<BHH", params, k)
                if dxl_id in self.servos:
                    self.servos[dxl_id].write(address, params[k + 5: k + 5 + length])
                k += 5 + length
        elif unicast:
            for servo in targets:
                out += dx.build_status(servo.dxl_id, dx.ERROR_INSTRUCTION)
        return bytes(out)

    def advance(self, dt: float) -> None:
        for servo in self.servos.values():
            servo.advance(dt)


class DynamixelPtyEmulator:
    """The bus emulator on the master side of a pty; the slave path is what a host opens."""

    def __init__(self, servos: list[EmulatedServo], period: float = 0.001) -> None:
        self.bus = DynamixelBusEmulator(servos)
        self.period = period
        self.lock = threading.Lock()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port_path = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> DynamixelPtyEmulator:
        self._thread = threading.Thread(target=self._run, name="dxl-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=3)
        os.close(self._master)
        os.close(self._slave)

    def __enter__(self) -> DynamixelPtyEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            readable, _, _ = select.select([self._master], [], [], self.period)
            now = time.monotonic()
            with self.lock:
                self.bus.advance(now - last)
                last = now
                if readable:
                    try:
                        data = os.read(self._master, 65536)
                    except OSError:
                        continue
                    reply = self.bus.receive(data)
                    if reply:
                        os.write(self._master, reply)
