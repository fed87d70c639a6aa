"""Where the add-on is and what it loads late: the extension's package and folder, the modules
that import MuJoCo, numba or OpenCV (loaded on first use, through `load`), and the OpenCV that
fits this Blender.

MotionNet is one package: `motionnet` in a checkout (tools/dev_link.py), `bl_ext.<repo>.motionnet`
inside Blender; the add-on is its sub-package motionnet_addon, and the pure sub-packages
(node_tree, physics, robot, handnet) are imported relatively, so nothing is added to sys.modules
outside the package.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType

from .errors import OpenCVMissingError

# The OpenCV the extension bundles, by the major version of Blender's numpy (Blender 5.1+ ships
# numpy 2, 4.5 and 5.0 numpy 1.26); the pins in pyproject.toml and requirements-py311.lock, which
# tests/blender/test_extension.py checks these against.
OPENCV_FOR_NUMPY = {1: "4.11.0.86", 2: "5.1.0.95"}
# the oldest macOS (arm64) each of those has wheels for
OPENCV_MACOS_FOR_NUMPY = {1: "13", 2: "15"}


def _numpy_major() -> int:
    import numpy

    major = int(numpy.__version__.split(".")[0])
    return major if major in OPENCV_FOR_NUMPY else max(OPENCV_FOR_NUMPY)


def opencv_requirement() -> str:
    """The pip requirement of the OpenCV that fits this Blender's numpy (for install hints)."""
    return f"opencv-contrib-python-headless=={OPENCV_FOR_NUMPY[_numpy_major()]}"


def opencv_platforms() -> str:
    """Where the bundled OpenCV loads, for this Blender's zip (its wheels' platforms)."""
    return (f"Linux x64, Windows x64 and macOS {OPENCV_MACOS_FOR_NUMPY[_numpy_major()]}+ "
            "(arm64)")


EXTENSION_ROOT = Path(__file__).resolve().parent.parent
# the package that holds motionnet_addon ("motionnet", or "bl_ext.<repo>.motionnet" in Blender)
PARENT = (__package__ or "").rpartition(".")[0]


def extension_package() -> str:
    """The add-on's module name, as Blender's preferences know it: the package that contains
    motionnet_addon."""
    return PARENT


def installed() -> bool:
    """Whether Blender installed the add-on as an extension (`bl_ext.<repo>.<id>`) rather than
    it running from a checkout (tests, the command line)."""
    return PARENT.startswith("bl_ext.")


# The package's modules that import MuJoCo, numba or OpenCV when they load (package-relative
# names; every module of handnet, which needs OpenCV), and those libraries themselves. Only
# `load` imports them, on first use, so enabling the add-on loads none of them
# (tests/test_layering.py checks that no other module imports one).
HEAVY_MODULES = frozenset({
    "physics.mjcf_import", "physics.simulation", "physics.step_kernel",
    "motionnet_addon.simulation.runner", "motionnet_addon.takes.bake",
})
HEAVY_PACKAGES = ("handnet",)
HEAVY_LIBRARIES = frozenset({"mujoco", "cv2"})


def is_heavy(name: str) -> bool:
    return (name in HEAVY_MODULES or name in HEAVY_LIBRARIES
            or name.split(".")[0] in HEAVY_PACKAGES)


def load(name: str) -> ModuleType:
    """A heavy module (HEAVY_MODULES, a module of HEAVY_PACKAGES or one of HEAVY_LIBRARIES),
    imported now; handnet's after checking that OpenCV imports (OpenCVMissingError)."""
    if not is_heavy(name):
        raise ValueError(f"{name} loads cheaply: import it at the top of the module")
    if name.split(".")[0] in HEAVY_PACKAGES:
        opencv("the Kinect training panel needs")
    if name in HEAVY_LIBRARIES:
        return importlib.import_module(name)
    return importlib.import_module(f"{PARENT}.{name}")


def opencv_hint() -> str:
    """How to get OpenCV where the bundled one does not load."""
    return (f"the MotionNet extension bundles it for {opencv_platforms()}; elsewhere, or with "
            "the add-on run from source, install it into Blender's Python: "
            f"'<blender>/python/bin/python3 -m pip install {opencv_requirement()}'")


def opencv(needs: str) -> ModuleType:
    """cv2, or OpenCVMissingError saying what needs it ("the plots need") and how to install
    it."""
    try:
        return importlib.import_module("cv2")
    except ImportError as error:
        forget_opencv_check()
        raise OpenCVMissingError(f"{needs} OpenCV (cv2), which does not import here "
                                 f"({error}): {opencv_hint()}") from None


_OPENCV: dict[str, str] = {}


def opencv_problem() -> str:
    """Why OpenCV cannot be used here ("" when it imports); checked once per session, for the
    panels that draw on every redraw."""
    if "problem" not in _OPENCV:
        try:
            importlib.import_module("cv2")
        except ImportError as error:
            _OPENCV["problem"] = f"OpenCV (cv2) is not available ({error}): {opencv_hint()}"
        else:
            _OPENCV["problem"] = ""
    return _OPENCV["problem"]


def forget_opencv_check() -> None:
    """Check again next time (after the user installed OpenCV, or in tests)."""
    _OPENCV.clear()
