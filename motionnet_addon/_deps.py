"""Make the sibling packages (node_tree, physics) importable under their top-level names.

In tests and the CLI the repository root is on sys.path, so `import node_tree` just works. Inside
Blender the extension is the package `bl_ext.<repository>.motionnet` and its sub-packages are
`bl_ext.<repository>.motionnet.node_tree`, ...; the pure packages import each other absolutely
(physics does `from node_tree.channels import ...`), so relative imports from here would not be
enough. `install()` therefore registers the extension's own copies under the top-level names,
by file location, without touching sys.path: every module is then loaded once, under one name,
in both settings. A different package already holding one of the names is an ImportError, not a
silent mix of two versions.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

SIBLINGS = ("node_tree", "physics", "robot")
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


def extension_package() -> str:
    """The package that contains motionnet_addon: "bl_ext.<repo>.motionnet" in Blender, ""
    when motionnet_addon is top-level (tests, CLI)."""
    return (__package__ or "").rpartition(".")[0]


def install() -> None:
    """Register node_tree and physics from the extension root under their top-level names."""
    for name in SIBLINGS:
        folder = EXTENSION_ROOT / name
        loaded = sys.modules.get(name)
        if loaded is not None:
            origin = Path(getattr(loaded, "__file__", "") or "").resolve().parent
            if origin != folder:
                raise ImportError(f"MotionNet needs its own '{name}' package from {folder}, "
                                  f"but '{name}' is already loaded from {origin}")
            continue
        if not extension_package():
            continue  # top-level: the normal import finds the same folder on sys.path
        spec = importlib.util.spec_from_file_location(
            name, folder / "__init__.py", submodule_search_locations=[str(folder)])
        if spec is None or spec.loader is None:
            raise ImportError(f"MotionNet: cannot load '{name}' from {folder}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
