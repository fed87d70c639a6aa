"""Checksums: the Dynamixel Protocol 2.0 CRC-16 (polynomial 0x8005, the e-manual's table) and a
CRC-32 for posture frames (a stronger check: a corrupted frame must never pass)."""

from __future__ import annotations

import zlib


def _dynamixel_table() -> tuple[int, ...]:
    """The 256-entry table of the e-manual's update_crc, generated from the polynomial."""
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


CRC16_TABLE = _dynamixel_table()


def crc16_dynamixel(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """CRC-16 of Dynamixel Protocol 2.0 (MSB first, init 0, no final xor)."""
    table = CRC16_TABLE
    for byte in bytes(data):
        crc = ((crc << 8) ^ table[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def crc32(data: bytes | bytearray | memoryview) -> int:
    """CRC-32 (IEEE 802.3) of posture-protocol frames."""
    return zlib.crc32(data) & 0xFFFFFFFF
