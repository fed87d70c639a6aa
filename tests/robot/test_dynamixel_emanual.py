"""The Dynamixel emulator's replies against the e-manual's status error table (Protocol 2.0:
0x02 Instruction, 0x03 CRC, 0x04 Data Range, 0x05 Data Length, 0x06 Data Limit, 0x07 Access),
with ROBOTIS's dynamixel-sdk as the client over a pty: what the SDK returns (comm result,
error byte, data) is what a program written against real servos would see (issue 17)."""

from __future__ import annotations

import struct

import pytest
from motionnet.robot import dynamixel as dx
from motionnet.robot.dynamixel_emulator import (
    TABLE_SIZE,
    DynamixelBusEmulator,
    DynamixelModelError,
    DynamixelPtyEmulator,
    EmulatedServo,
)

sdk = pytest.importorskip("dynamixel_sdk", reason="dynamixel-sdk (ROBOTIS) not installed")
OK, TIMEOUT = sdk.COMM_SUCCESS, sdk.COMM_RX_TIMEOUT
XM430, XL430 = 1030, 1060


@pytest.fixture(autouse=True)
def patient_sdk(monkeypatch):
    """A 50 ms USB latency timer instead of 16: the SDK waits about 100 ms for a status, so a
    busy shared machine cannot pass for a servo that did not answer."""
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 50)


@pytest.fixture
def emulator():
    with DynamixelPtyEmulator([EmulatedServo(1, XM430, present_position=1000),
                               EmulatedServo(2, XL430, present_position=2000)]) as running:
        yield running


@pytest.fixture
def client(emulator):
    port = sdk.PortHandler(emulator.port_path)
    assert port.openPort()
    yield port, sdk.PacketHandler(2.0)
    port.closePort()


def receive_status(port, handler) -> tuple[int, int, int, list[int]]:
    """(comm result, id, error, params) of the next status packet, parsed by the SDK."""
    port.setPacketTimeoutMillis(500)
    packet, result = handler.rxPacket(port, False)
    if result != OK:
        return result, -1, -1, []
    length = packet[5] | packet[6] << 8
    return result, packet[4], packet[8], list(packet[9: 7 + length - 2])


def send_raw(port, packet: bytes) -> None:
    port.clearPort()
    assert port.writePort(packet) == len(packet)


def goal(handler, port, dxl_id: int) -> int:
    value, result, error = handler.read4ByteTxRx(port, dxl_id, dx.GOAL_POSITION)
    assert (result, error) == (OK, 0)
    return value


def test_malformed_sync_write_is_dropped_and_the_emulator_keeps_serving(emulator,
                                                                         client) -> None:
    port, handler = client
    body = [1, 0x10, 0x27, 0, 0, 2, 0x20]  # id 1 with 4 bytes, then id 2 with one: 7 of 5k
    assert handler.syncWriteTxOnly(port, dx.GOAL_POSITION, 4, body, len(body)) == OK
    assert handler.bulkWriteTxOnly(port, [1, 116, 0, 4, 0, 0x10], 6) == OK  # 1 byte of 4
    assert handler.ping(port, 1) == (XM430, OK, 0)
    assert emulator.serving
    assert goal(handler, port, 1) == 1000  # nothing of either packet was applied
    assert [str(e) for e in emulator.bus.dropped] == [  # offsets in the bus's byte stream
        "sync write body of 7 bytes is not a multiple of 5 (byte offset 12)",
        "bulk write block for id 1 wants 4 bytes, 1 left (byte offset 29)"]  # 21 + 8


def test_limit_registers_hold_the_models_defaults(client) -> None:
    port, handler = client
    for dxl_id, model in ((1, XM430), (2, XL430)):
        assert handler.ping(port, dxl_id) == (model, OK, 0)
        assert handler.read4ByteTxRx(port, dxl_id, dx.MAX_POSITION_LIMIT) == (4095, OK, 0)
        assert handler.read4ByteTxRx(port, dxl_id, dx.MIN_POSITION_LIMIT) == (0, OK, 0)
    assert handler.read4ByteTxRx(port, 1, dx.VELOCITY_LIMIT) == (330, OK, 0)
    assert handler.read4ByteTxRx(port, 2, dx.VELOCITY_LIMIT) == (265, OK, 0)


def test_goal_beyond_the_position_limits_is_a_data_limit_error(client) -> None:
    port, handler = client
    for dxl_id in (1, 2):
        assert handler.write4ByteTxRx(port, dxl_id, dx.GOAL_POSITION, 4096) == (OK, 0x06)
        assert handler.write4ByteTxRx(port, dxl_id, dx.GOAL_POSITION, 0xFFFFFFFF) == (OK, 0x06)
    assert (goal(handler, port, 1), goal(handler, port, 2)) == (1000, 2000)
    assert handler.write4ByteTxRx(port, 1, dx.GOAL_POSITION, 4095) == (OK, 0)
    assert handler.write4ByteTxRx(port, 1, dx.MAX_POSITION_LIMIT, 3000) == (OK, 0)  # torque off
    assert handler.write4ByteTxRx(port, 1, dx.GOAL_POSITION, 3001) == (OK, 0x06)
    assert handler.write4ByteTxRx(port, 1, dx.GOAL_POSITION, 3000) == (OK, 0)
    assert goal(handler, port, 1) == 3000
    # a limit register outside its own range is a Data Range Error
    assert handler.write4ByteTxRx(port, 1, dx.MAX_POSITION_LIMIT, 4096) == (OK, 0x04)
    # Extended Position Control Mode (4): no position limits, the fixed range +-1,048,575
    assert handler.write1ByteTxRx(port, 1, dx.OPERATING_MODE, 4) == (OK, 0)
    assert handler.write4ByteTxRx(port, 1, dx.GOAL_POSITION, 1_048_575) == (OK, 0)
    assert handler.write4ByteTxRx(port, 1, dx.GOAL_POSITION, 1_048_576) == (OK, 0x04)
    assert handler.write1ByteTxRx(port, 1, dx.OPERATING_MODE, 2) == (OK, 0x04)  # no mode 2
    # goal velocity against Velocity Limit (330 on the XM430-W210)
    assert handler.write4ByteTxRx(port, 1, dx.GOAL_VELOCITY, 331) == (OK, 0x06)
    assert handler.write4ByteTxRx(port, 1, dx.GOAL_VELOCITY, 330) == (OK, 0)


def test_partial_write_into_goal_position_is_a_data_length_error(client) -> None:
    port, handler = client
    assert handler.write2ByteTxRx(port, 1, dx.GOAL_POSITION, 1234) == (OK, 0x05)
    assert handler.write1ByteTxRx(port, 1, dx.GOAL_POSITION, 7) == (OK, 0x05)
    assert handler.write2ByteTxRx(port, 1, dx.GOAL_POSITION + 2, 0) == (OK, 0x05)
    assert goal(handler, port, 1) == 1000
    # the XL430 has no Goal Current (102): an address that is not defined is an Access Error
    assert handler.write2ByteTxRx(port, 2, 102, 0) == (OK, 0x07)


def test_action_without_reg_write_is_an_instruction_error(emulator, client) -> None:
    port, handler = client
    action = [0, 0, 0, 0, 1, 3, 0, dx.ACTION, 0, 0]  # the SDK's own packet; its action()
    assert handler.txPacket(port, list(action)) == OK  # does not wait for the status
    assert receive_status(port, handler) == (OK, 1, 0x02, [])
    assert handler.regWriteTxRx(port, 1, dx.GOAL_POSITION, 4,
                                list(struct.pack("<i", 1500))) == (OK, 0)
    assert handler.read1ByteTxRx(port, 1, dx.REGISTERED_INSTRUCTION) == (1, OK, 0)
    assert goal(handler, port, 1) == 1000  # registered, not yet executed
    assert handler.txPacket(port, list(action)) == OK
    assert receive_status(port, handler) == (OK, 1, 0, [])
    assert goal(handler, port, 1) == 1500
    assert handler.read1ByteTxRx(port, 1, dx.REGISTERED_INSTRUCTION) == (0, OK, 0)
    assert handler.txPacket(port, list(action)) == OK  # the registered write is used up
    assert receive_status(port, handler) == (OK, 1, 0x02, [])
    # a Reg Write the servo could not execute is refused when it is registered
    assert handler.regWriteTxRx(port, 1, dx.GOAL_POSITION, 4,
                                list(struct.pack("<i", 5000))) == (OK, 0x06)
    assert emulator.bus.servos[1].pending is None


def test_undefined_instruction_is_an_instruction_error(client) -> None:
    port, handler = client
    undefined = [0, 0, 0, 0, 1, 3, 0, 0x07, 0, 0]
    _, result, error = handler.txRxPacket(port, undefined)
    assert (result, error) == (OK, 0x02)
    # Control Table Backup (0x20) came with firmware v45; the emulated servos run v38
    backup = [0, 0, 0, 0, 2, 8, 0, 0x20, 0x01, 0x43, 0x54, 0x52, 0x4C, 0, 0]
    _, result, error = handler.txRxPacket(port, backup)
    assert (result, error) == (OK, 0x02)
    assert handler.ping(port, 1) == (XM430, OK, 0)


def test_broadcast_undefined_instruction_and_bad_crc_get_no_status() -> None:
    bus = DynamixelBusEmulator([EmulatedServo(1), EmulatedServo(2)])
    assert bus.receive(dx.build_packet(dx.BROADCAST_ID, 0x07)) == b""
    bad = bytearray(dx.ping(dx.BROADCAST_ID))
    bad[-1] ^= 0xFF
    assert bus.receive(bytes(bad)) == b""
    assert bus.receive(dx.ping(2)) == dx.build_status(2, 0, bytes.fromhex("060426"))


def test_bad_crc_gets_a_crc_error_status(client) -> None:
    port, handler = client
    bad = bytearray(dx.write(1, dx.GOAL_POSITION, struct.pack("<i", 3000)))
    bad[-1] ^= 0xFF
    send_raw(port, bytes(bad) + dx.ping(2))  # the packet after a bad one is still answered
    assert receive_status(port, handler) == (OK, 1, 0x03, [])
    assert receive_status(port, handler) == (OK, 2, 0, [0x24, 0x04, 38])
    assert goal(handler, port, 1) == 1000


def test_read_past_the_table_is_an_access_error_the_sdk_parses(client) -> None:
    port, handler = client
    assert handler.read4ByteTxRx(port, 1, TABLE_SIZE - 2) == (0, OK, 0x07)
    assert handler.read4ByteTxRx(port, 1, 600) == (0, OK, 0x07)
    assert handler.readTxRx(port, 2, TABLE_SIZE, 6) == ([0] * 6, OK, 0x07)
    assert handler.read2ByteTxRx(port, 1, TABLE_SIZE - 2) == (36, OK, 0)  # 146 (36 °C), 147
    reader = sdk.GroupSyncRead(port, handler, TABLE_SIZE - 1, 4)
    assert reader.addParam(1) and reader.addParam(2)
    assert reader.txRxPacket() == OK
    assert [reader.getData(i, TABLE_SIZE - 1, 4) for i in (1, 2)] == [0, 0]
    assert handler.read4ByteTxRx(port, 1, dx.PRESENT_POSITION) == (1000, OK, 0)


def test_eeprom_writes_need_torque_off_and_a_new_id_answers(emulator, client) -> None:
    port, handler = client
    assert handler.write1ByteTxRx(port, 1, dx.TORQUE_ENABLE, 1) == (OK, 0)
    assert handler.write1ByteTxRx(port, 1, dx.ID_ADDRESS, 9) == (OK, 0x07)
    assert handler.write1ByteTxRx(port, 1, dx.BAUD_RATE, 3) == (OK, 0x07)
    assert handler.write4ByteTxRx(port, 1, dx.MAX_POSITION_LIMIT, 2000) == (OK, 0x07)
    assert handler.ping(port, 1) == (XM430, OK, 0)
    assert handler.ping(port, 9)[1] == TIMEOUT
    assert handler.write1ByteTxRx(port, 1, dx.TORQUE_ENABLE, 0) == (OK, 0)
    assert handler.write1ByteTxRx(port, 1, dx.ID_ADDRESS, 253) == (OK, 0x04)  # 0..252
    assert handler.write1ByteTxRx(port, 1, dx.ID_ADDRESS, 9) == (OK, 0)  # status from id 1
    assert handler.ping(port, 9) == (XM430, OK, 0)
    assert handler.ping(port, 1)[1] == TIMEOUT
    assert handler.read4ByteTxRx(port, 9, dx.PRESENT_POSITION) == (1000, OK, 0)
    assert sorted(emulator.bus.servos) == [2, 9]


def test_status_return_level_silences_writes_not_reads(client) -> None:
    port, handler = client
    assert handler.write1ByteTxRx(port, 2, dx.STATUS_RETURN_LEVEL, 1) == (OK, 0)
    assert handler.write1ByteTxRx(port, 2, dx.LED, 1)[0] == TIMEOUT
    assert handler.read1ByteTxRx(port, 2, dx.LED) == (1, OK, 0)
    assert handler.ping(port, 2) == (XL430, OK, 0)


def test_unknown_model_is_refused_by_name() -> None:
    with pytest.raises(DynamixelModelError, match="servo 3: no control table for model 9999"):
        EmulatedServo(3, 9999)
