"""The search end to end with real worker processes and a real Dask cluster.

The problem is the small lift search (controllers/search_demo.json, rebuilt by
controllers/build.py; the jump's search is bench/search_quality.py); runs are kept short (12
rollouts of 2.5 s) so the whole file stays around a minute on 2 cores.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from motionnet.physics.search import Progress, run_search, spec_from_dict
from motionnet.physics.search.executors import dask_available

ROOT = Path(__file__).resolve().parent.parent
CONTROLLERS = ROOT / "controllers"
BUDGET = 12


def small_spec_data() -> dict:
    data = json.loads((CONTROLLERS / "search_demo_spec.json").read_text())
    data["controller"] = str(CONTROLLERS / "search_demo.json")
    data["parameters"][0].update(low=0.5, high=0.8)
    data["parameters"][1].update(low=0.2, high=0.7)
    data["search"].update(budget=BUDGET, seed=3, rollout_seconds=2.5, tries_before_growth=3,
                          k=2, discovery_successes=2, batch=4)
    return data


@pytest.fixture(scope="module")
def spec():
    return spec_from_dict(small_spec_data())


@pytest.fixture(scope="module")
def reference(spec, tmp_path_factory):
    """One uninterrupted local run with 2 worker processes."""
    path = tmp_path_factory.mktemp("reference") / "archive.jsonl"
    return path, run_search(spec, path, workers=2)


def same(a, b) -> bool:
    return len(a) == len(b) and all(x.same_outcome(y) for x, y in zip(a, b, strict=True))


def test_search_discovers_then_runs_rounds_and_exports(reference) -> None:
    _, result = reference
    assert len(result.records) == BUDGET and result.executed == BUDGET
    phases = [r.phase for r in result.records]
    assert phases[0] == "discover" and "round" in phases
    assert result.successes(), "the stand-in problem must yield successes"
    assert all(not r.fallen for r in result.successes())
    assert any(r.interpolated for r in result.records)
    exported = result.parameterised()
    vector = exported.parameters_for(0.09)
    assert vector.shape == (2,)


def test_interrupted_then_resumed_equals_uninterrupted(spec, reference, tmp_path) -> None:
    path = tmp_path / "archive.jsonl"
    seen: list[Progress] = []
    half = run_search(spec, path, workers=2, progress=lambda p: seen.append(p) or len(seen) < 2)
    assert half.cancelled and len(half.records) == BUDGET // 3 * 2  # cancelled after 2 batches
    with open(path, "ab") as file:  # and killed in the middle of writing the next rollout
        file.write(b'{"index": 8, "phase": "disc')
    resumed = run_search(spec, path, workers=2, resume=True)
    assert resumed.executed == BUDGET - len(half.records)
    assert same(resumed.records, reference[1].records)


def test_cancel_by_exception_keeps_the_archive(spec, tmp_path) -> None:
    from motionnet.physics.search import SearchCancelled

    def stop(progress: Progress) -> None:
        raise SearchCancelled

    result = run_search(spec, tmp_path / "a.jsonl", workers=1, budget=2, progress=stop)
    assert result.cancelled and len(result.records) == 2


def test_cli_resume_prints_progress_and_exports(reference, tmp_path) -> None:
    """`python -m motionnet.physics.search` (physics/search/cli.py, as `motionnet search`):
    the archive beside the spec by default, resumed, a progress line per batch, the summary."""
    spec_path = tmp_path / "spec.json"
    spec_path.write_text(json.dumps(small_spec_data()))
    archive = tmp_path / "spec.archive.jsonl"
    archive.write_bytes(reference[0].read_bytes())
    extra = 4
    run = subprocess.run([sys.executable, "-m", "motionnet.physics.search", str(spec_path),
                          "--resume", "--workers", "2", "--budget", str(BUDGET + extra)],
                         cwd=ROOT, capture_output=True, text=True, timeout=60,
                         env=os.environ | {"PYTHONPATH": str(ROOT)})
    assert run.returncode == 0, run.stderr
    assert f"rollouts {BUDGET + extra}/{BUDGET + extra}  successes" in run.stdout
    assert "bounds [" in run.stdout
    assert f"resuming {archive}" in run.stdout and "MotionNet search summary" in run.stdout
    assert f"rollouts:      {BUDGET + extra}/{BUDGET + extra} ({extra} simulated now, " \
           f"{BUDGET} from the archive)" in run.stdout
    assert (tmp_path / "spec.parameterised.json").exists()


@pytest.mark.parametrize(("argv", "status", "words"), [
    (["missing.json"], 2, ("argument spec: no file",)),
    (["SPEC", "--workers", "-1"], 2, ("argument --workers", "from 0 to", "got '-1'")),
    (["SPEC", "--fresh", "--resume"], 2, ("--fresh and --resume",)),
    (["SPEC", "--archive", "/proc/x"], 2, ("argument --archive", "'/proc'")),
    (["SPEC", "--plot", "x.png"], 2, ("unrecognized arguments: --plot",)),
    (["BAD"], 1, ("bad.json: $: invalid JSON",)),
])
def test_cli_errors_are_one_line_before_any_rollout(tmp_path, capsys, argv, status,
                                                    words) -> None:
    """The search command line's checks and one-line errors (the add-on's search command is
    the same code: tests/blender/test_bad_cli.py checks it there)."""
    from motionnet.physics.search.cli import main

    spec_path = tmp_path / "spec.json"
    spec_path.write_text(json.dumps(small_spec_data()))
    (tmp_path / "bad.json").write_text("{")
    argv = [str(spec_path) if a == "SPEC" else str(tmp_path / "bad.json") if a == "BAD"
            else str(tmp_path / a) if a.endswith(".json") else a for a in argv]
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse's own usage errors
        code = exit_.code
    lines = capsys.readouterr().err.splitlines()
    assert code == status and len(lines) == 1 and lines[0].startswith("error: "), lines
    assert all(word in lines[0] for word in words), lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json", "spec.json"]


def test_workers_load_the_package_under_the_parents_name_for_it(tmp_path) -> None:
    """A parent that has MotionNet as `bl_ext.<repo>.motionnet` (Blender) gets workers that
    load it under that name, from its folder, and under no other: what it pickles to them
    (by module name) unpickles there, and no top-level physics or node_tree appears."""
    (tmp_path / "bl_ext_probe").mkdir()
    (tmp_path / "bl_ext_probe" / "motionnet").symlink_to(ROOT)
    code = ("import importlib, sys\n"
            "sys.path.insert(0, sys.argv[1])\n"
            "executors = importlib.import_module("
            "'bl_ext_probe.motionnet.physics.search.executors')\n"
            "from bl_ext_probe.motionnet.physics.search.spec import Parameter\n"
            "with executors.local_executor(1) as pool:\n"
            "    names = pool.submit(eval, \"sorted(name.split('.')[0] for name in "
            "__import__('sys').modules if 'motionnet' in name or name.split('.')[0] in "
            "('physics', 'node_tree'))\").result()\n"
            "    echoed = pool.submit(eval, 'x', {'x': Parameter('gain', 'value', 0.0, 1.0)})"
            ".result()\n"
            "print(sorted(set(names)), type(echoed).__module__, echoed)\n")
    run = subprocess.run([sys.executable, "-c", code, str(tmp_path)], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.split(maxsplit=2)[:2] == ["['bl_ext_probe']",
                                                "bl_ext_probe.motionnet.physics.search.spec"]


@pytest.mark.skipif(not dask_available(), reason="dask[distributed] is not installed: pip "
                    "install 'dask[distributed]' to test cluster runs")
def test_dask_cluster_gives_the_same_archive_as_local(spec, reference, tmp_path) -> None:
    from dask.distributed import LocalCluster

    with LocalCluster(processes=True, n_workers=2, threads_per_worker=1,
                      dashboard_address=None) as cluster:
        result = run_search(spec, tmp_path / "cluster.jsonl", address=cluster.scheduler_address)
    assert same(result.records, reference[1].records)


def test_the_command_line_and_the_job_import_without_mujoco() -> None:
    """The add-on imports physics.search.cli and .job when it is enabled, which must stay
    cheap: physics.search loads its names on first use, every one of them."""
    from motionnet.physics import search as physics_search

    code = ("import sys, motionnet.physics.search.cli, motionnet.physics.search.job; "
            "print('mujoco' in sys.modules, 'motionnet.physics.search.sampler' in sys.modules)")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=60, env=os.environ | {"PYTHONPATH": str(ROOT)})
    assert run.stdout.split() == ["False", "False"], run.stderr
    assert all(getattr(physics_search, name) is not None for name in physics_search.__all__)
    assert set(physics_search.__all__) <= set(dir(physics_search))
