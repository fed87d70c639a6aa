"""Saves that never leave a torn or half-written file: write beside, fsync, rename.

Why one helper: every file MotionNet writes over (controllers, joint maps, hand data sets and
networks, search archives' headers, parameterised controllers) must either be replaced whole or
stay as it was, even when the write fails or the process is killed mid-way. A temporary file in
the same folder is written and fsynced, then `os.replace`d onto the target (atomic on POSIX and
Windows); on any failure it is removed, so no `.partial` or temporary file is left behind.
The pure packages that may not import each other otherwise (robot, handnet) may import this
module (tests/test_layering.py).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO


@contextlib.contextmanager
def atomic_writer(path: str | os.PathLike, mode: str = "w", *,
                  encoding: str | None = "utf-8") -> Iterator[IO]:
    """A file object whose contents replace `path` when the block ends without an error.

    `mode` is "w" (text, `encoding`) or "wb" (bytes). On an error inside the block, or in the
    write, `path` is unchanged and the temporary file is gone."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_writer: mode must be 'w' or 'wb', not {mode!r}")
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    descriptor, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                                             dir=folder)
    try:
        with os.fdopen(descriptor, mode, encoding=encoding if mode == "w" else None) as file:
            yield file
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise
    _fsync_folder(folder)


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> None:
    """Replace `path` with `text`, whole or not at all."""
    with atomic_writer(path, "w", encoding=encoding) as file:
        file.write(text)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Replace `path` with `data`, whole or not at all."""
    with atomic_writer(path, "wb") as file:
        file.write(data)


def _fsync_folder(folder: Path) -> None:
    """Make the rename itself durable where the system allows it (not on Windows)."""
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)
