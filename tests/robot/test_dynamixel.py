"""Dynamixel Protocol 2.0: byte-exact against the ROBOTIS e-manual, our bus client against the
emulated servos over a pty, and interoperation with the ROBOTIS dynamixel-sdk."""

from __future__ import annotations

import json
import struct
import time

import pytest
from motionnet.robot import dynamixel as dx
from motionnet.robot.crc import CRC16_TABLE, crc16_dynamixel
from motionnet.robot.dynamixel_bus import DynamixelBoard, DynamixelBus, DynamixelError
from motionnet.robot.dynamixel_emulator import (
    DynamixelBusEmulator,
    DynamixelPtyEmulator,
    EmulatedServo,
)
from motionnet.robot.emulator import default_joint_map
from motionnet.robot.errors import ProtocolError
from motionnet.robot.link import open_link
from motionnet.robot.messages import Posture
from motionnet.robot.realtime import RealTimeModule

from .conftest import realdata

BUILT = {
    "ping_id1": lambda: dx.ping(1),
    "ping_broadcast": lambda: dx.ping(dx.BROADCAST_ID),
    "read_present_pos_id1": lambda: dx.read(1, dx.PRESENT_POSITION, 4),
    "write_goal_pos_id1": lambda: dx.write(1, dx.GOAL_POSITION, struct.pack("<i", 512)),
    "reg_write_goal_vel_id1": lambda: dx.reg_write(1, 104, struct.pack("<i", 200)),
    "action_id1": lambda: dx.action(1),
    "factory_reset_id1_opt1": lambda: dx.factory_reset(1, 0x01),
    "reboot_id1": lambda: dx.reboot(1),
    "clear_id1": lambda: dx.clear_multi_turn(1),
    "sync_read_present_pos_id1_id2": lambda: dx.sync_read_present_positions([1, 2]),
    "sync_write_goal_pos_id1_150_id2_170": lambda: dx.sync_write_goal_positions({1: 150, 2: 170}),
    "bulk_read_id1_voltage_id2_temp": lambda: dx.bulk_read([(1, 144, 2), (2, 146, 1)]),
}


@pytest.fixture(scope="module")
def vectors() -> dict:
    data = json.loads(realdata("dynamixel", "protocol2_emanual_vectors.json").read_text())
    return {k: v for k, v in data.items() if not k.startswith("_")}


def manual_servos() -> list[EmulatedServo]:
    """The e-manual's two XM430-W210 (model 1030, firmware 38) in the state its examples show."""
    return [EmulatedServo(1, present_position=166, voltage=119, temperature=36),
            EmulatedServo(2, present_position=2079, voltage=119, temperature=36)]


def test_all_twelve_instruction_packets_equal_the_manual(vectors) -> None:
    assert set(vectors) == set(BUILT)
    for name, build in BUILT.items():
        assert build() == bytes.fromhex(vectors[name]["tx"]), name


def test_emulated_servos_answer_with_the_manuals_status_packets(vectors) -> None:
    answered = 0
    for name, vector in vectors.items():
        if "rx" not in vector:
            continue
        bus = DynamixelBusEmulator(manual_servos())
        if name == "action_id1":  # the manual's condition: a Reg Write already registered
            assert bus.receive(bytes.fromhex(vectors["reg_write_goal_vel_id1"]["tx"]))
        expected = b"".join(bytes.fromhex(rx) for rx in vector["rx"])
        assert bus.receive(bytes.fromhex(vector["tx"])) == expected, name
        answered += 1
    assert answered == 9


def test_every_manual_packet_parses_with_its_crc(vectors) -> None:
    packets = [bytes.fromhex(v["tx"]) for v in vectors.values()]
    packets += [bytes.fromhex(rx) for v in vectors.values() for rx in v.get("rx", [])]
    for packet in packets:
        assert crc16_dynamixel(packet[:-2]) == struct.unpack("<H", packet[-2:])[0]
    status = dx.parse_packet(bytes.fromhex(vectors["read_present_pos_id1"]["rx"][0]))
    assert (status.dxl_id, status.error, struct.unpack("<i", status.params)[0]) == (1, 0, 166)


def test_error_bytes_have_the_manuals_names() -> None:
    assert dx.error_text(0x06) == "Data Limit Error"
    assert dx.error_text(0x87) == "Access Error, alert (see Hardware Error Status)"
    assert dx.error_text(0x80) == "alert (see Hardware Error Status)"
    assert dx.error_text(0) == "no error"


def test_crc_table_is_the_protocols() -> None:
    assert CRC16_TABLE[:8] == (0x0000, 0x8005, 0x800F, 0x000A, 0x801B, 0x001E, 0x0014, 0x8011)
    assert CRC16_TABLE[-1] == 0x0202 and len(CRC16_TABLE) == 256


def test_byte_stuffing_adds_fd_after_ff_ff_fd() -> None:
    value = 0x00FDFFFF  # little endian FF FF FD 00 inside the parameters
    packet = dx.write(1, dx.GOAL_POSITION, struct.pack("<i", value))
    assert packet[:7] == bytes.fromhex("FF FF FD 00 01 0A 00")  # length counts the stuffed byte
    assert bytes.fromhex("FF FF FD FD 00") in packet[7:]
    parsed = dx.parse_packet(packet)
    assert parsed.params == struct.pack("<Hi", dx.GOAL_POSITION, value)
    assert dx.unstuff(dx.stuff(b"\xff\xff\xfd\xff\xff\xfd")) == b"\xff\xff\xfd\xff\xff\xfd"


def test_parse_errors_name_the_byte_offset() -> None:
    good = dx.ping(1)
    with pytest.raises(ProtocolError) as error:
        dx.parse_packet(good[:-2] + b"\x00\x00")
    assert error.value.offset == 8
    with pytest.raises(ProtocolError) as error:
        dx.parse_packet(b"\xff\xff\xfe\x00" + good[4:])
    assert error.value.offset == 2


def test_stream_reader_resynchronises_after_noise() -> None:
    reader = dx.PacketReader()
    bad = bytearray(dx.ping(2))
    bad[-1] ^= 1
    packets = reader.feed(b"\x00\xff\xff" + dx.ping(1) + bytes(bad) + dx.read(3, 132, 4))
    assert [(p.dxl_id, p.instruction) for p in packets] == [(1, dx.PING), (3, dx.READ)]
    assert reader.crc_errors == 1


@pytest.fixture
def servo_pty():
    with DynamixelPtyEmulator([EmulatedServo(i, present_position=1000 + 100 * i)
                               for i in range(1, 4)]) as emulator:
        yield emulator


def test_bus_client_over_a_pty(servo_pty) -> None:
    port = open_link(servo_pty.port_path, 1_000_000)
    bus = DynamixelBus(port)
    assert bus.ping(2) == (1030, 38)
    assert bus.sync_read_present_positions([1, 2, 3]) == {1: 1100, 2: 1200, 3: 1300}
    bus.torque([1, 2, 3], True)
    bus.sync_write_goal_positions({1: 1500, 2: 900, 3: 1300})
    time.sleep(0.15)  # first-order servos, time constant 10 ms
    positions = bus.sync_read_present_positions([1, 2, 3])
    assert abs(positions[1] - 1500) <= 1 and abs(positions[2] - 900) <= 1
    assert servo_pty.bus.goal_writes == [{1: 1500, 2: 900, 3: 1300}]
    with pytest.raises(DynamixelError) as error:
        bus.write(1, dx.PRESENT_POSITION, b"\x00\x00\x00\x00")  # read-only
    assert (error.value.dxl_id, error.value.error) == (1, dx.ERROR_ACCESS)
    assert str(error.value) == "servo 1 reported error 0x07 (Access Error)"
    with pytest.raises(DynamixelError, match=r"error 0x06 \(Data Limit Error\)"):
        bus.write(2, dx.GOAL_POSITION, struct.pack("<i", 4096))  # Max Position Limit 4095
    port.close()


def test_real_time_module_drives_a_dynamixel_bus(servo_pty) -> None:
    port = open_link(servo_pty.port_path, 1_000_000)
    bus = DynamixelBus(port)
    bus.torque([1, 2, 3], True)
    joints = default_joint_map(3)
    rt = RealTimeModule(DynamixelBoard(bus, joints), [0] * 3, [4095] * 3)
    rt.handle(Posture(0, 20, (1200, 1300, 1500)), 0.0)
    rt.tick(0.0)
    for k in range(1, 12):
        rt.tick(0.002 * k)
    deadline = time.monotonic() + 2  # sync writes get no status: wait for the bus to take them
    while len(servo_pty.bus.goal_writes) < 12 and time.monotonic() < deadline:
        time.sleep(0.01)
    writes = servo_pty.bus.goal_writes
    assert len(writes) == 12 and writes[9] == {1: 1200, 2: 1300, 3: 1500}
    assert writes[0] == {1: 1110, 2: 1210, 3: 1320}  # 10 steps: increments 10, 10, 20
    port.close()


def sdk():
    return pytest.importorskip("dynamixel_sdk", reason="dynamixel-sdk (ROBOTIS) not installed")


def test_sdk_group_sync_write_decodes_to_the_same_goals(servo_pty) -> None:
    sdk_module = sdk()
    port = sdk_module.PortHandler(servo_pty.port_path)  # the pty's slave path, as is
    assert port.openPort()
    handler = sdk_module.PacketHandler(2.0)
    group = sdk_module.GroupSyncWrite(port, handler, dx.GOAL_POSITION, 4)
    goals = {1: 1500, 2: 0x00FDFFFF, 3: -4096}  # id 2 needs byte stuffing
    for dxl_id, goal in goals.items():
        assert group.addParam(dxl_id, list(struct.pack("<i", goal)))
    assert group.txPacket() == sdk_module.COMM_SUCCESS
    deadline = time.monotonic() + 2
    while not servo_pty.bus.goal_writes and time.monotonic() < deadline:
        time.sleep(0.01)
    port.closePort()
    assert servo_pty.bus.goal_writes == [goals]  # decoded, stuffing and all
    # 0x00FDFFFF and -4096 are beyond the position limits (4095, 0): refused, and a sync
    # write has no status to say so
    goals_now = {i: servo_pty.bus.servos[i].get(dx.GOAL_POSITION, 4) for i in goals}
    assert goals_now == {1: 1500, 2: 1200, 3: 1300}
    assert servo_pty.bus.silent_errors == [(2, dx.GOAL_POSITION, dx.ERROR_DATA_LIMIT),
                                           (3, dx.GOAL_POSITION, dx.ERROR_DATA_LIMIT)]


def test_our_status_packets_decode_in_the_sdk(servo_pty) -> None:
    sdk_module = sdk()
    port = sdk_module.PortHandler(servo_pty.port_path)
    assert port.openPort()
    handler = sdk_module.PacketHandler(2.0)
    assert handler.ping(port, 3) == (1030, sdk_module.COMM_SUCCESS, 0)
    assert handler.read4ByteTxRx(port, 2, dx.PRESENT_POSITION) == (1200, 0, 0)
    reader = sdk_module.GroupSyncRead(port, handler, dx.PRESENT_POSITION, 4)
    for dxl_id in (1, 2, 3):
        reader.addParam(dxl_id)
    assert reader.txRxPacket() == sdk_module.COMM_SUCCESS
    values = [reader.getData(i, dx.PRESENT_POSITION, 4) for i in (1, 2, 3)]
    result, error = handler.write4ByteTxRx(port, 1, dx.PRESENT_POSITION, 5)  # read-only
    port.closePort()
    assert values == [1100, 1200, 1300]
    assert (result, error) == (sdk_module.COMM_SUCCESS, dx.ERROR_ACCESS)
