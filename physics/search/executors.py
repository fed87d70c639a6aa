"""Where rollouts run: worker processes on this machine, or a Dask distributed cluster.

Both are concurrent.futures executors, so the search code is one. Dask is optional (issue 4:
"the same search runs on an existing distributed engine") and imported only when a scheduler
address is given; tests/test_layering.py allows it for physics on that ground.
"""

from __future__ import annotations

import contextlib
import importlib.util
import multiprocessing
import multiprocessing.connection
import os
import threading
from collections.abc import Iterator
from concurrent.futures import Executor, ProcessPoolExecutor

from ..package_start import start_code


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else os.cpu_count() or 1)


def dask_available() -> bool:
    return importlib.util.find_spec("distributed") is not None


def watch_parent() -> None:
    """End this worker process when the process that started it is gone.

    Why: a search killed with SIGKILL (or a crashed Blender) cannot shut its pool down; its
    workers would wait for work forever, and with them the resource tracker. The parent's
    sentinel (a pipe on POSIX, a process handle on Windows) becomes ready when it exits.
    """
    parent = multiprocessing.parent_process()
    if parent is None or parent.sentinel is None:
        return

    def wait_for_parent() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)  # no clean-up to do: the parent that wanted the results is gone

    threading.Thread(target=wait_for_parent, name="watch parent", daemon=True).start()


def worker_start() -> str:
    """What every worker runs first, through the builtin `exec` (so the initializer unpickles
    with the stdlib alone): the package under this process's name for it, then watch_parent."""
    return start_code(f"from {__name__} import watch_parent\nwatch_parent()\n")


@contextlib.contextmanager
def local_executor(workers: int | None = None) -> Iterator[Executor]:
    """Spawned worker processes: no inherited MuJoCo or Blender state, same on every OS;
    each exits when this process does, however it ends (a kill -9, a crashed Blender).

    The workers load the package under this process's name for it (package_start), so the
    same code runs from a checkout, from pytest and from inside Blender.
    """
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers or default_workers(), mp_context=context,
                             initializer=exec, initargs=(worker_start(), {})) as executor:
        yield executor


@contextlib.contextmanager
def dask_executor(address: str) -> Iterator[Executor]:
    """The executor of a Dask client connected to an existing scheduler (`tcp://host:8786`).

    Workers that have this package's folder (a local cluster) load it from there under this
    process's name for it; elsewhere the same MotionNet must be installed under that name.
    Workers that join after the connection are not set up.
    """
    try:
        from dask.distributed import Client
    except ImportError as error:
        raise RuntimeError("a cluster run needs dask[distributed]; install it or run "
                           "locally without a scheduler address") from error
    client = Client(address)
    try:
        client.run(exec, start_code(), {})
        yield client.get_executor(pure=False)
    finally:
        client.close()


@contextlib.contextmanager
def executor_for(workers: int | None = None, address: str | None = None) -> Iterator[Executor]:
    """A Dask executor given an address, else a local process pool (see local_executor)."""
    manager = (dask_executor(address) if address
               else local_executor(workers))
    with manager as executor:
        yield executor
