"""Make this checkout importable as the package `motionnet` in the venv that runs this script.

Why: the extension is one package (inside Blender `bl_ext.<repo>.motionnet`), whose pure
sub-packages import each other relatively (`from ..node_tree import ...`), so tests, benches,
the command line and worker processes must load them under a parent too, and the checkout's
folder may have any name. A `.pth` file in the venv adds a folder holding one symlink,
`motionnet`, to this checkout; every process of the venv (pytest, `python -m motionnet`, spawned
workers, a local Dask cluster) then imports the same files under the same names.
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    parent = Path(sys.prefix) / "motionnet-parent"
    parent.mkdir(exist_ok=True)
    link = parent / "motionnet"
    if link.is_symlink() or link.exists():
        if link.resolve() == ROOT:
            pass
        else:
            link.unlink()
    if not link.exists():
        link.symlink_to(ROOT, target_is_directory=True)
    pth = Path(sysconfig.get_path("purelib")) / "motionnet-dev.pth"
    if not pth.exists() or pth.read_text() != f"{parent}\n":
        pth.write_text(f"{parent}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
