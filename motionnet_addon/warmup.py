"""The physics step compiled, or loaded from its cache, in the background once the add-on is
enabled, so that Simulate never waits for numba.

Why: numba compiles the controller's 1200 Hz step (physics/step_kernel.py) in several seconds on
the first use after installing, and loads it from its cache in a fraction of a second later; in
the operator that froze the interface. A daemon thread imports MuJoCo and the physics modules and
prepares the kernel; the operators `wait()` for it (at once when it is done) and say once what
happened. The machine code is cached under the extension's user folder
(`bpy.utils.extension_path_user`), never in the add-on's own folder.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import bpy

from . import _deps


@dataclass
class WarmUp:
    """The state of this process's warm-up: running, done (`prepared`) or failed (`error`)."""

    thread: threading.Thread | None = None
    began: float = 0.0
    seconds: float = 0.0  # imports and kernel, from the start of the thread
    prepared: object | None = None  # physics.step_kernel.Prepared
    error: str = ""
    told: bool = False  # whether an operator has reported the result
    done: threading.Event = field(default_factory=threading.Event)


STATE = WarmUp()


def kernel_folder() -> str | None:
    """Where the compiled kernels are cached: the extension's user folder; None (numba's own
    places, beside the source) when the add-on runs from a source tree rather than installed."""
    package = _deps.extension_package()
    if not package:
        return None
    try:
        return bpy.utils.extension_path_user(package, path="kernels", create=True)
    except ValueError:  # a package that is not an installed extension ("bl_ext.<repo>.<id>")
        return None


def _run(folder: str | None) -> None:
    try:
        from physics import kernel_cache

        if folder is not None:
            kernel_cache.use_folder(folder)
        import mujoco  # noqa: F401  (the first run's imports, done here)

        from physics import network_control, simulation, step_kernel  # noqa: F401

        STATE.prepared = step_kernel.prepare()
    except Exception as error:  # noqa: BLE001  reported by the next Simulate and in Preferences
        STATE.error = f"{type(error).__name__}: {error}"
    finally:
        STATE.seconds = time.perf_counter() - STATE.began
        STATE.done.set()


def start() -> None:
    """Start the warm-up, which names the kernel cache first; once per process (a kernel that
    is compiled stays so when the add-on is disabled and enabled again). The main thread
    imports nothing of physics here, so enabling stays cheap."""
    if STATE.thread is not None:
        return
    STATE.began = time.perf_counter()
    STATE.thread = threading.Thread(target=_run, args=(kernel_folder(),),
                                    name="motionnet-warm-up", daemon=True)
    STATE.thread.start()


def status() -> str:
    """One line for the Preferences: what the warm-up did, or that it is running."""
    if STATE.thread is None:
        return "Physics step: not prepared yet"
    if not STATE.done.is_set():
        running = time.perf_counter() - STATE.began
        return f"Physics step: preparing in the background ({running:.0f} s)"
    if STATE.error:
        return f"Physics step: failed ({STATE.error})"
    return "Physics step: " + describe(STATE.prepared, background=True)


def describe(prepared, background: bool) -> str:
    """What `step_kernel.prepare` did, in words: compiled (how long, where cached) or loaded."""
    where = " in the background" if background else ""
    if prepared.how == "compiled":
        cached = ("cached for later sessions" if prepared.cache_path
                  else "not cached: no writable cache folder")
        return f"compiled{where} in {prepared.seconds:.1f} s ({cached})"
    if prepared.how == "loaded":
        return f"loaded from the cache{where} in {prepared.seconds:.2f} s"
    return "ready"


def wait(timeout: float | None = None) -> bool:
    """Block until the warm-up is done (at once when it is); False on a timeout."""
    if STATE.thread is None:
        return True
    return STATE.done.wait(timeout)
