"""How a fresh Python process loads this package under the name it has here.

MotionNet is one package: `motionnet` in a checkout's venv, `bl_ext.<repository>.motionnet`
inside Blender. Its sub-packages import each other relatively, and what crosses to a worker
process (a search's rollouts, the warm-up's compile) is pickled by module name, so a worker must
have the same package under the same name. `start_code()` is that first step, as source for the
builtin `exec` (it runs before any of the package can be imported, so it uses the stdlib alone):
it registers the package from its folder (and empty namespaces for `bl_ext.<repository>`),
without touching sys.path, so no top-level name other than the package's own is added.
"""

from __future__ import annotations

from pathlib import Path

# physics/package_start.py: the package that holds physics, and its folder
PARENT = __name__.rpartition(".")[0].rpartition(".")[0]
PARENT_FOLDER = Path(__file__).resolve().parent.parent

_MOUNT = '''
import importlib.util as _util, os as _os, sys as _sys, types as _types
def _mount(name, folder):
    if name in _sys.modules or not _os.path.isfile(folder + "/__init__.py"):
        return  # loaded, or a cluster's worker without this folder: installed there
    parts = name.split(".")
    for end in range(1, len(parts)):
        outer = ".".join(parts[:end])
        if outer not in _sys.modules:
            namespace = _types.ModuleType(outer)
            namespace.__path__ = []
            _sys.modules[outer] = namespace
    spec = _util.spec_from_file_location(name, folder + "/__init__.py",
                                         submodule_search_locations=[folder])
    module = _util.module_from_spec(spec)
    _sys.modules[name] = module
    spec.loader.exec_module(module)
_mount({parent!r}, {folder!r})
'''


def start_code(then: str = "") -> str:
    """Source that makes the package importable under PARENT, then runs `then` (which may
    import `{parent}.<sub-package>`: the name is filled in)."""
    if not PARENT:
        raise ImportError("physics is not inside the motionnet package; import it as "
                          "motionnet.physics (tools/dev_link.py sets that up in a venv)")
    return (_MOUNT.format(parent=PARENT, folder=str(PARENT_FOLDER))
            + then.replace("{parent}", PARENT))
