"""Opening the serial link: everything goes through pyserial's serial_for_url, so a real port,
a pty's slave path, loop:// and socket://host:port (the relay server) are all the same to us."""

from __future__ import annotations

import glob

import serial

DEFAULT_BAUDRATE = 1_000_000


def open_link(url: str, baudrate: int = DEFAULT_BAUDRATE,
              timeout: float = 0.02) -> serial.SerialBase:
    """An open pyserial port for `url`; raises serial.SerialException if it cannot be opened."""
    return serial.serial_for_url(url, baudrate=baudrate, timeout=timeout, write_timeout=1.0)


def list_serial_ports() -> list[str]:
    """Serial devices found on this machine (for the panel's port list); empty if none."""
    try:
        from serial.tools import list_ports
        found = [port.device for port in list_ports.comports()]
    except (ImportError, OSError, ValueError):  # platform code (sysfs, the registry): the glob
        found = []
    extra = glob.glob("/dev/ttyUSB*") + glob.glob("/dev/ttyACM*") + glob.glob("/dev/serial/by-id/*")
    return sorted(set(found) | set(extra))
