"""Posture frames on the wire, and a decoder that rejects, counts and resynchronises."""

from __future__ import annotations

import random

import pytest
import serial
from hypothesis import given, settings
from hypothesis import strategies as st
from motionnet.robot.errors import ProtocolError
from motionnet.robot.framing import FrameDecoder, FrameEncoder, decode_frame, encode_frame
from motionnet.robot.messages import (
    POSTURE,
    ROBOT_KINDS,
    UI_KINDS,
    DataLog,
    MessageStream,
    Posture,
    Status,
    decode_message,
    encode_message,
)


def posture_frames(count: int) -> tuple[list[Posture], list[bytes]]:
    encoder = FrameEncoder()
    postures = [Posture(seq, 25, tuple(2048 + seq * k for k in range(12))) for seq in range(count)]
    return postures, [encode_message(encoder, p) for p in postures]


def test_posture_bytes_on_the_wire() -> None:
    frame = encode_frame(POSTURE, 7, Posture(3, 16, (2048, -1)).encode())
    assert frame.hex(" ") == ("a5 5a 01 07 00 00 00 0f 00 03 00 00 00 10 00 02 00 08 00 00 ff "
                              "ff ff ff " + frame[-4:].hex(" "))
    assert len(frame) == 2 + 7 + 15 + 4
    decoded = decode_message(decode_frame(frame))
    assert decoded == Posture(3, 16, (2048, -1))


def test_log_and_status_round_trip() -> None:
    log = DataLog(9, 1.5, 1.75, 8, 0x08, 2, (1, 2, 3), tuple(float(k) for k in range(8)),
                  (0.0, 0.5, 9.75), (0.25, 0.0, -0.5))
    status = Status(5, 100, 3, 32, 1, 2.5, 100, 1, 2, 3, 4, 5, 6)
    stream = MessageStream(ROBOT_KINDS)
    encoder = FrameEncoder()
    assert stream.feed(encode_message(encoder, log) + encode_message(encoder, status)) == [
        log, status]


@pytest.mark.parametrize(("damage", "offset", "message"), [
    (lambda f: b"\x00" + f[1:], 0, "sync"),
    (lambda f: f[:5], 5, "truncated header"),
    (lambda f: f[:-1], 27, "truncated frame"),
    (lambda f: f[:12] + bytes([f[12] ^ 0x40]) + f[13:], 24, "CRC"),
    (lambda f: f + b"\x00", 28, "after the frame"),
])
def test_decode_frame_reports_the_byte_offset(damage, offset, message) -> None:
    frame = encode_frame(POSTURE, 0, Posture(3, 16, (2048, -1)).encode())
    with pytest.raises(ProtocolError, match=message) as error:
        decode_frame(damage(frame))
    assert error.value.offset == offset


def test_decoder_rejects_counts_and_resynchronises() -> None:
    postures, frames = posture_frames(10)
    damaged = list(frames)
    damaged[1] = damaged[1][:20] + bytes([damaged[1][20] ^ 0xFF]) + damaged[1][21:]  # payload
    damaged[3] = damaged[3][:-1] + bytes([damaged[3][-1] ^ 0x01])                      # CRC
    damaged[5] = damaged[5][:30]                                                       # cut
    damaged[7] = b"\x5a" + damaged[7][1:]                                              # sync
    stream = MessageStream(UI_KINDS)
    data = b"".join(damaged)
    received = []
    for k in range(0, len(data), 7):  # arrives in pieces, as from a serial port
        received += stream.feed(data[k: k + 7])
    stats = stream.decoder.stats
    assert [p.seq for p in received] == [0, 2, 4, 6, 8, 9]
    assert received == [postures[k] for k in (0, 2, 4, 6, 8, 9)]
    assert (stats.frames, stats.crc_errors, stats.truncated, stats.lost) == (6, 2, 1, 4)
    assert stats.skipped_bytes == len(data) - sum(len(frames[k]) for k in (0, 2, 4, 6, 8, 9))


def test_stream_ending_inside_a_frame_counts_as_truncated() -> None:
    _, frames = posture_frames(2)
    decoder = FrameDecoder(UI_KINDS)
    assert len(decoder.feed(frames[0] + frames[1][:40])) == 1
    decoder.finish()
    assert decoder.stats.truncated == 1


def test_frames_cross_pyserial_loop() -> None:
    postures, frames = posture_frames(20)
    port = serial.serial_for_url("loop://", timeout=0.1)
    port.write(b"".join(frames))
    stream = MessageStream(UI_KINDS)
    received = []
    while len(received) < 20:
        data = port.read(64)
        assert data, "loop:// returned nothing"
        received += stream.feed(data)
    assert received == postures
    port.close()


def test_a_corrupted_length_does_not_swallow_the_frames_after_it() -> None:
    """Frame 59's length field says 1000: the 4 intact frames after it (240 bytes) used to
    wait for the 760 more bytes the length claimed, and a stream that stops never sends them."""
    postures, frames = posture_frames(64)
    damaged = bytearray(frames[59])
    damaged[7:9] = (1000).to_bytes(2, "little")
    stream = MessageStream(UI_KINDS)
    received = []
    data = b"".join(frames[:59]) + bytes(damaged) + b"".join(frames[60:])
    for k in range(0, len(data), 16):
        received += stream.feed(data[k: k + 16])
    assert [p.seq for p in received] == list(range(59)) + [60, 61, 62, 63]
    assert stream.decoder.stats.truncated == 1 and stream.decoder.stats.lost == 1
    assert isinstance(stream.decoder.last_error, ProtocolError)
    assert "length 1000" in str(stream.decoder.last_error)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), rate=st.sampled_from([0.005, 0.01, 0.05]))
def test_random_corruption_is_always_detected(seed: int, rate: float) -> None:
    """Each corrupted frame is rejected, each intact one is recovered, counts add up.

    Clean frames follow the damaged ones, as they do in a live stream: a corrupted length
    field near the end can only be found out once more bytes arrive.
    """
    postures, frames = posture_frames(64)
    rng = random.Random(seed)
    corrupted = set()
    damaged = []
    for index, frame in enumerate(frames):
        data = bytearray(frame)
        if index < 60:
            for k in range(len(data)):
                if rng.random() < rate:
                    data[k] ^= rng.randrange(1, 256)
                    corrupted.add(index)
        damaged.append(bytes(data))
    stream = MessageStream(UI_KINDS)
    received = stream.feed(b"".join(damaged))
    intact = [postures[k] for k in range(64) if k not in corrupted]
    assert received == intact
    assert stream.decoder.stats.lost == len(corrupted)


def test_a_sender_that_reopened_its_link_is_not_counted_as_four_billion_lost() -> None:
    """The client reconnects (its link sequence restarts at 0) and its first frame is lost:
    the gap from the old numbering used to wrap to 2**32 - n, and the robot's Status (u32)
    then failed to encode, which killed the emulator's thread."""
    encoder = FrameEncoder()
    old = [encode_message(encoder, Posture(k, 25, (2048,))) for k in range(500)]
    encoder.reset()
    new = [encode_message(encoder, Posture(500 + k, 25, (2048,))) for k in range(3)]
    stream = MessageStream(UI_KINDS)
    received = stream.feed(b"".join(old) + new[1] + new[2])  # new[0] lost
    assert len(received) == 502 and stream.decoder.stats.lost == 1
    status = Status(0, 0, 0, 32, 0, 0.0, frames_lost=2**40)
    assert Status.decode(status.encode()).frames_lost == 0xFFFFFFFF
