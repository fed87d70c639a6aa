"""The compiled step's disk cache goes where the host says (physics/kernel_cache.py).

Each case runs in a new process: a process compiles or loads the kernel once.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PREPARE = textwrap.dedent("""
    import json, sys
    from motionnet.physics import kernel_cache
    if sys.argv[1]:
        kernel_cache.use_folder(sys.argv[1])
    from motionnet.physics import step_kernel
    first = step_kernel.prepare()
    again = step_kernel.prepare()
    print(json.dumps({"how": first.how, "cache_path": first.cache_path, "again": again.how,
                      "seconds": first.seconds}))
""")


def prepare(folder: str, env: dict | None = None) -> dict:
    done = subprocess.run([sys.executable, "-c", PREPARE, folder], cwd=ROOT, text=True,
                          capture_output=True, timeout=300, env=env, check=True)
    return json.loads(done.stdout.splitlines()[-1])


def cached_files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*") if p.suffix in (".nbi", ".nbc"))


def test_a_named_folder_holds_the_cache_and_a_second_process_loads_it(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "MOTIONNET_"))}
    folder = tmp_path / "kernels"
    first = prepare(str(folder), env)
    assert first["how"] == "compiled" and first["again"] == "ready"
    assert Path(first["cache_path"]).is_relative_to(folder)
    files = cached_files(folder)
    assert any(name.startswith("step_kernel.control_step") and name.endswith(".nbi")
               for name in files), files
    second = prepare(str(folder), env)
    assert second["how"] == "loaded"
    assert second["seconds"] < first["seconds"]
    assert cached_files(folder) == files  # loaded, nothing compiled or written anew


def test_the_folder_reaches_the_processes_it_starts(tmp_path):
    """use_folder travels in the environment, so spawned search workers cache there too."""
    from motionnet.physics import kernel_cache

    folder = tmp_path / "kernels"
    before = os.environ.get(kernel_cache.ENVIRONMENT)
    try:
        kernel_cache.use_folder(folder)
        assert kernel_cache.folder() == folder
        child = subprocess.run([sys.executable, "-c", "from motionnet.physics import kernel_cache; "
                                "print(kernel_cache.folder())"], cwd=ROOT, text=True,
                               capture_output=True, check=True).stdout.strip()
        assert child == str(folder)
        kernel_cache.use_folder(None)
        assert kernel_cache.folder() is None
    finally:
        if before is None:
            os.environ.pop(kernel_cache.ENVIRONMENT, None)
        else:
            os.environ[kernel_cache.ENVIRONMENT] = before


def test_an_unwritable_folder_compiles_without_a_cache(tmp_path):
    folder = tmp_path / "read-only"
    folder.mkdir()
    (folder / "kernels").write_text("a file where the cache folder should be")
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "MOTIONNET_"))}
    result = prepare(str(folder / "kernels"), env)
    assert result["how"] == "compiled" and result["cache_path"] is None
