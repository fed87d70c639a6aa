"""The Blender layer of MotionNet: the only package that imports bpy.

It converts and displays; physics and graph evaluation happen in the pure packages. One
sub-package per feature, each with its properties, operators and panels (README.md); the classes
registered here are collected from them. Enabling the add-on only defines classes and starts the
background warm-up (simulation/warmup.py), a process that compiles the physics step into its
cache; MuJoCo, numba and OpenCV load on first use.
"""

from __future__ import annotations

import atexit
import importlib
import sys
from types import ModuleType

import bpy

from . import preferences
from .character import joint_gains
from .nodes import identity
from .nodes.tree import tree_changed
from .simulation import warmup

# Registered in this order, unregistered in reverse: property groups before the types that
# point to them, the tree before its nodes, operators before the panels that draw them; the
# sidebar shows the panels in this order. Each feature lists its own modules (MODULES).
FEATURES = ("ui", "nodes", "character", "simulation", "takes", "io", "mocap", "robot", "handnet",
            "search")
MODULES = (preferences, *(importlib.import_module(f"{__name__}.{feature}.{module}")
                          for feature in FEATURES
                          for module in importlib.import_module(f"{__name__}.{feature}").MODULES))
classes: tuple = tuple(cls for module in MODULES for cls in module.classes)


def register() -> None:
    # Blender calls the tree's update while its classes are (re)registered, on 4.5 with a tree
    # whose Python class is not yet found (a crash when the callback touches it): no updates
    # until every class is in place, then one pass over the trees.
    with identity.updates_suspended():
        for cls in classes:
            bpy.utils.register_class(cls)
    try:
        trees = identity.motionnet_trees()
    except AttributeError:  # bpy.data is restricted while Blender starts: no trees yet
        trees = []
    for tree in trees:
        tree_changed(tree)
    for module in MODULES:
        hook = getattr(module, "register", None)
        if hook is not None:
            hook()
    warmup.start()  # the compiled physics step, in a background process
    _exit_hook["registered"] = True
    release_bpy_at_exit(bpy)


def unregister() -> None:
    warmup.stop()
    for module in reversed(MODULES):
        hook = getattr(module, "unregister", None)
        if hook is not None:
            hook()
    with identity.updates_suspended():
        for cls in reversed(classes):
            bpy.utils.unregister_class(cls)
    _exit_hook["registered"] = False


_exit_hook = {"registered": False, "installed": False}


def release_bpy_at_exit(bpy: ModuleType) -> None:
    """Work around an exit hang of Blender 4.5 as a Python module (pip's bpy 4.5.x; not 5.0,
    not the Blender application): bpy stops its audio thread only when the bpy module object is
    freed, and if anything still reaches it at interpreter exit (a registered class, a pending
    bpy.app timer, a tree's Python object, a callback whose globals hold `bpy`) the process
    waits for that thread forever in a C++ static destructor (Blender #146640). So there, at
    exit, do what Blender's own exit would and then some: drop the pending timers, disable or
    unregister the add-on, remove the MotionNet trees (the file is being discarded) and take
    `bpy` out of this package's module globals. Installed when this package is imported."""
    if bpy.app.version >= (5, 0, 0) or bpy.app.binary_path or _exit_hook["installed"]:
        return

    def release_at_exit() -> None:
        joint_gains.cancel_pending_syncs()
        enabled = bpy.context.preferences.addons.keys()
        owners = [name for name in enabled if __name__.startswith(name + ".")]
        try:
            if owners:  # enabled as an extension
                bpy.ops.preferences.addon_disable(module=owners[0])
            elif _exit_hook["registered"]:
                unregister()
            # unregistered, the trees are NodeTreeUndefined
            ours = (identity.TREE_IDNAME, "NodeTreeUndefined")
            bpy.data.batch_remove([tree for tree in bpy.data.node_groups
                                   if tree.bl_idname in ours])
        finally:
            for name, module in list(sys.modules.items()):
                if name == __name__ or name.startswith(__name__ + "."):
                    namespace = vars(module)
                    for key in [key for key, value in namespace.items() if value is bpy]:
                        namespace[key] = None

    atexit.register(release_at_exit)
    _exit_hook["installed"] = True


# on Blender 4.5 as a module, from the first import: a process that loads the add-on and exits
# without registering it (a command line's usage error, a script) must not hang either
release_bpy_at_exit(bpy)
