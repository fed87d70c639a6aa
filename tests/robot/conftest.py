"""Shared fixtures of the robot tests: the real third-party data in ../shared/realdata and an
emulated robot at the far end of a pty."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]  # the repository (the parent of tests/)
REALDATA = ROOT / ".." / "shared" / "realdata"


def realdata(*parts: str) -> Path:
    """A file under ../shared/realdata, or skip the test with the reason."""
    path = REALDATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} is absent (../shared is not beside this clone)")
    return path


@pytest.fixture
def emulator():
    from motionnet.robot.emulator import RobotEmulator

    with RobotEmulator() as robot:
        yield robot
