"""The physics step compiled in the background once the add-on is enabled, so that Simulate never
waits for numba.

Why: numba compiles the controller's 1200 Hz step (physics/step_kernel.py) in several seconds on
the first use after installing, and loads it from its cache in a fraction of a second later; in
the operator that froze the interface. Enabling starts a separate process (Blender's own Python,
the extension's packages on its path) that compiles the kernel into the cache, or finds it there.
Not a thread: Blender's Python API is not made for threads that run on while it works, and numba
compiling beside bpy operators crashed bpy 5.0. When the process is done, a timer loads the
cached kernel into Blender (about 0.5 s with MuJoCo's import); an operator that starts before
that `wait()`s for it, and the first run says once what happened. The machine code is cached
under the extension's user folder (`bpy.utils.extension_path_user`), never in the add-on's.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from typing import IO, TYPE_CHECKING

import bpy

from ...physics import kernel_cache
from ...physics.package_start import start_code
from .. import loader

if TYPE_CHECKING:
    from ...physics.step_kernel import Prepared

POLL_SECONDS = 0.25
# run by the warm-up process: prints what step_kernel.prepare did, as JSON
COMPILE = start_code("""
import dataclasses, json
from {parent}.physics import step_kernel
print("PREPARED " + json.dumps(dataclasses.asdict(step_kernel.prepare())))
""")


@dataclass
class WarmUp:
    """This process's warm-up: the compiling process, what it did, then the load here."""

    process: subprocess.Popen | None = None
    output: IO[str] | None = None  # the process's stdout and stderr (a temporary file)
    began: float = 0.0
    background: dict | None = None  # the process's step_kernel.Prepared, as a dict
    prepared: Prepared | None = None  # physics.step_kernel.Prepared of the load in Blender
    error: str = ""
    told: bool = False  # whether an operator has reported the result

    @property
    def running(self) -> bool:
        return self.process is not None and self.prepared is None and not self.error


STATE = WarmUp()


def kernel_folder() -> str | None:
    """Where the compiled kernels are cached: the extension's user folder; None (numba's own
    places, beside the source) when the add-on runs from a source tree rather than installed."""
    package = loader.extension_package()
    if not loader.installed():
        return None
    try:
        return bpy.utils.extension_path_user(package, path="kernels", create=True)
    except ValueError:  # a package that is not an installed extension ("bl_ext.<repo>.<id>")
        return None


def start() -> None:
    """Name the kernel cache and start the compiling process (once per process: a kernel that
    is loaded stays so when the add-on is disabled and enabled again)."""

    folder = kernel_folder()
    if folder is not None:
        kernel_cache.use_folder(folder)
    if STATE.process is not None:
        _schedule()
        return
    paths = [path for path in sys.path if path]  # numpy, MuJoCo and numba: Blender's own
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(paths))
    STATE.began = time.perf_counter()
    STATE.output = tempfile.TemporaryFile(mode="w+")
    try:
        STATE.process = subprocess.Popen([sys.executable, "-c", COMPILE], env=env,
                                         cwd=tempfile.gettempdir(), stdin=subprocess.DEVNULL,
                                         stdout=STATE.output, stderr=subprocess.STDOUT)
    except OSError as error:
        STATE.error = f"cannot start {sys.executable}: {error}"
        return
    _schedule()


def stop() -> None:
    """No more polling (unregister); the process, if still running, finishes on its own."""
    if bpy.app.timers.is_registered(_poll):
        bpy.app.timers.unregister(_poll)


def _schedule() -> None:
    if STATE.running and not bpy.app.timers.is_registered(_poll):
        bpy.app.timers.register(_poll, first_interval=POLL_SECONDS)


def _poll() -> float | None:
    """Blender's timer: until the process is done, then the load into Blender."""
    assert STATE.process is not None  # scheduled only while the process runs
    if STATE.process.poll() is None:
        return POLL_SECONDS
    _finish()
    return None


def _finish() -> None:
    """Read what the process did and load the cached kernel here (the main thread)."""
    if not STATE.running:
        return
    assert STATE.process is not None and STATE.output is not None  # running: start() set them
    STATE.output.seek(0)
    text = STATE.output.read()
    STATE.output.close()
    found = [line for line in text.splitlines() if line.startswith("PREPARED ")]
    if STATE.process.returncode != 0 or not found:
        lines = text.strip().splitlines() or [f"exit code {STATE.process.returncode}"]
        STATE.error = f"the compiling process failed: {lines[-1][:300]}"
        return
    STATE.background = json.loads(found[-1][len("PREPARED "):])
    try:
        STATE.prepared = loader.load("physics.step_kernel").prepare()
    except Exception as error:  # noqa: BLE001  reported by the next Simulate and in Preferences
        STATE.error = f"{type(error).__name__}: {error}"


def wait(timeout: float | None = None) -> bool:
    """Block until the warm-up is done, loading the kernel here (at once when it is); False on
    a timeout."""
    if STATE.running:
        assert STATE.process is not None  # running: start() set it
        try:
            STATE.process.wait(timeout)
        except subprocess.TimeoutExpired:
            return False
        _finish()
    return True


def status() -> str:
    """One line for the Preferences: what the warm-up did, or that it is running."""
    if STATE.process is None and not STATE.error:
        return "Physics step: not prepared yet"
    if STATE.error:
        return f"Physics step: failed ({STATE.error})"
    if STATE.running:
        running = time.perf_counter() - STATE.began
        return f"Physics step: compiling in the background ({running:.0f} s)"
    return "Physics step: " + describe_background()


def describe_background() -> str:
    """What the warm-up did, in words: compiled or found in the cache, then loaded."""
    done = STATE.background or {}
    if done.get("how") == "compiled":
        cached = ("cached for later sessions" if done.get("cache_path")
                  else "not cached: no writable cache folder")
        what = f"compiled in the background in {done.get('seconds', 0.0):.1f} s ({cached})"
    else:
        what = "found in the cache in the background"
    assert STATE.prepared is not None  # the warm-up is done without an error
    return f"{what}, then {describe(STATE.prepared)}"


def describe(prepared: Prepared) -> str:
    """What `step_kernel.prepare` did here, in words."""
    if prepared.how == "compiled":
        return f"compiled in {prepared.seconds:.1f} s"
    if prepared.how == "loaded":
        return f"loaded in {prepared.seconds:.2f} s"
    return "ready"
