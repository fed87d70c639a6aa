"""A fresh Blender user folder with nothing but what Blender ships, to install a zip into.

Shared by tests/blender/test_extension.py and bench/blender_writeback.py: the zip is installed
in a new Python process (Blender reads BLENDER_USER_RESOURCES when bpy starts), whose site folder
holds the venv's packages less those the zip's wheels bring (so MuJoCo, numba, OpenCV and
pyserial can only come from the zip), with none of this session's numba or MotionNet settings.
"""

from __future__ import annotations

import os
import sys
import zipfile
from pathlib import Path

# In the venv (mujoco's metadata requires them) but neither in Blender nor in the zip
# (build_extension.LEFT_OUT): hidden, so that the zip is shown to work without them.
NOT_IN_BLENDER = ("glfw", "opengl", "pyopengl", "mujoco_studio", "websockets")


def blender_like_site(folder: Path, bundled: list[Path]) -> Path:
    """A site folder of the venv's packages without those the extension's wheels bring, nor
    MuJoCo's viewer packages, which Blender does not ship and the zip leaves out."""
    hidden = set()
    for wheel in bundled:
        with zipfile.ZipFile(wheel) as archive:
            hidden |= {name.split("/")[0] for name in archive.namelist()}
    site_packages = Path(next(p for p in sys.path if p.endswith("site-packages")))
    folder.mkdir(parents=True)
    for entry in site_packages.iterdir():
        if entry.name.lower().startswith(NOT_IN_BLENDER):
            continue
        if entry.name not in hidden and not entry.name.endswith(".pth"):
            (folder / entry.name).symlink_to(entry)
    return folder


def user_environment(resources: Path) -> dict[str, str]:
    """This process's environment for a Blender whose user folder is `resources`: no NUMBA_*
    settings (cache folder, disabled JIT), no MotionNet kernel folder, no PYTHONPATH, no user
    site, so numba caches where the add-on says, as in a user's Blender; and Python writes the
    add-on's bytecode as Blender does (no PYTHONDONTWRITEBYTECODE, which some machines set)."""
    env = {key: value for key, value in os.environ.items()
           if not key.startswith(("NUMBA_", "MOTIONNET_"))}
    env.update(BLENDER_USER_RESOURCES=str(resources), PYTHONNOUSERSITE="1")
    env.pop("PYTHONPATH", None)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env
