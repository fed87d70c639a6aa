"""The search in Blender: operator, cancel and resume, the scene's tree, the plot, Play, CLI.

Real worker processes (spawned, 2 of them), the stand-in lift problem of
controllers/search_demo_spec.json narrowed so 12 rollouts of 2.5 s give successes and RBF
rounds (as tests/test_search_run.py); one uninterrupted run is the reference the others match.
"""

from __future__ import annotations

import json
import os
import pty
import re
import select
import shutil
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest
from motionnet.motionnet_addon.character.operators import add_humanoid
from motionnet.motionnet_addon.io.operators import import_controller
from motionnet.motionnet_addon.nodes.convert import tree_to_graph
from motionnet.motionnet_addon.search.operators import SearchJob
from motionnet.motionnet_addon.search.plot import PLOT_IMAGE
from motionnet.motionnet_addon.ui import exact
from motionnet.node_tree.json_format import load
from motionnet.node_tree.parameters import read_parameter
from motionnet.physics.search import Archive, ParameterisedController, load_spec
from motionnet.physics.search.executors import dask_available, local_executor

ROOT = Path(__file__).resolve().parents[2]
CONTROLLERS = ROOT / "controllers"
BUDGET = 12
WORKERS = 2
BOUNDS = ((0.5, 0.8), (0.2, 0.7))  # hip apex, knee apex: where the lift succeeds often


def same(a, b) -> bool:
    return len(a) == len(b) and all(x.same_outcome(y) for x, y in zip(a, b, strict=True))


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory) -> Path:
    data = json.loads((CONTROLLERS / "search_demo_spec.json").read_text())
    data["controller"] = str(CONTROLLERS / "search_demo.json")
    for entry, (low, high) in zip(data["parameters"], BOUNDS, strict=True):
        entry.update(low=low, high=high)
    data["search"].update(budget=BUDGET, seed=3, rollout_seconds=2.5, tries_before_growth=3,
                          k=2, discovery_successes=2, batch=4)
    path = tmp_path_factory.mktemp("spec") / "lift.json"
    path.write_text(json.dumps(data))
    return path


def _settings(spec_file: Path, folder: Path, **values):
    settings = bpy.context.scene.motionnet_search
    settings.spec_path = str(spec_file)
    settings.archive_folder = str(folder)
    settings.workers = WORKERS
    for name, value in values.items():
        setattr(settings, name, value)
    return settings


@pytest.fixture(scope="module")
def reference(spec_file, tmp_path_factory):
    """One uninterrupted headless run of the operator; what it left in Blender, measured."""
    bpy.ops.wm.read_homefile(use_empty=True)
    folder = tmp_path_factory.mktemp("reference")
    settings = _settings(spec_file, folder)
    result = bpy.ops.motionnet.search()
    image = bpy.data.images.get(PLOT_IMAGE)
    pixels = np.empty(image.size[0] * image.size[1] * 4, np.float32)
    image.pixels.foreach_get(pixels)
    pixels = pixels.reshape(image.size[1], image.size[0], 4)[:, :, :3]
    return {"result": result, "folder": folder, "records": Archive.read(folder / "archive.jsonl"),
            "status": settings.status, "rollouts": settings.rollouts,
            "successes": settings.successes, "parameterised": settings.parameterised_path,
            "image_size": tuple(image.size), "pixels": pixels,
            "parameters": [(p.name, p.low, p.high) for p in settings.parameters],
            "image_is_setting": settings.plot_image == image}


def test_search_operator_fills_the_archive_and_exports(reference, spec_file) -> None:
    assert reference["result"] == {"FINISHED"}
    records = reference["records"]
    successes = [r for r in records if r.success]
    assert len(records) == BUDGET and [r.index for r in records] == list(range(BUDGET))
    assert len(successes) >= 4 and all(not r.fallen for r in successes)
    assert {r.phase for r in records} == {"discover", "round"}
    assert reference["status"] == f"search done: {BUDGET}/{BUDGET} rollouts ({BUDGET} new), " \
                                  f"{len(successes)} successes"
    assert (reference["rollouts"], reference["successes"]) == (BUDGET, len(successes))
    exported = ParameterisedController.load(reference["parameterised"])
    assert len(exported.examples) == len(successes)
    assert reference["parameters"][0][0] == "hip apex:value"
    # the panel shows the bounds the search ended with (they grew from the spec's)
    final = records[-1].bounds
    assert reference["parameters"][0][1:] == pytest.approx(final[0], abs=1e-6)
    assert final[0] != pytest.approx(BOUNDS[0])


def test_the_plot_is_an_image_of_both_figures(reference) -> None:
    import cv2

    assert reference["image_is_setting"]
    assert reference["image_size"] == (1280, 400)  # two 640 x 400 plots side by side
    png = cv2.imread(str(reference["folder"] / "archive.png"))
    assert png.shape == (400, 1280, 3)
    pixels = reference["pixels"]
    ink = (pixels < 0.9).any(axis=2)
    assert 0.02 < ink.mean() < 0.5  # axes, text, points and lines on white
    colour = pixels.max(axis=2) - pixels.min(axis=2) > 0.1  # axes and text are grey
    left, right = colour[:, :640], colour[:, 640:]
    # a coloured disc (about 45 pixels) per success inside the scatter's frame
    assert left[:, 64:550].sum() > 25 * len([r for r in reference["records"] if r.success])
    assert right.sum() > 1000  # the two success-rate lines


def test_a_bad_spec_is_reported_and_nothing_is_written(spec_file, empty_file, tmp_path) -> None:
    data = json.loads(spec_file.read_text())
    data["objective"]["names"] = ["max_height:nowhere_body", "reach"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    settings = _settings(bad, tmp_path / "archive")
    assert "$.objective.names[1]" in settings.spec_error  # shown in the panel before a run
    with pytest.raises(RuntimeError, match=r"\$\.objective\.names\[1\].*'reach'"):
        bpy.ops.motionnet.search()
    assert not (tmp_path / "archive").exists()


def test_cancel_keeps_the_archive_and_resuming_equals_an_uninterrupted_run(
        spec_file, reference, empty_file, tmp_path) -> None:
    spec = load_spec(spec_file)
    job = SearchJob(spec, tmp_path, workers=WORKERS)
    job.start()  # the thread the modal operator polls
    job.cancel()  # before the first batch is back: stops after it
    assert job.wait(timeout=120) and job.error is None
    assert job.result.cancelled and len(job.result.records) == spec.batch
    assert same(Archive.read(tmp_path / "archive.jsonl"), reference["records"][:spec.batch])
    # resumed, then cancelled again after 8 rollouts by the driving class
    job = SearchJob(spec, tmp_path, workers=WORKERS, cancel_after=8)
    assert job.resumes
    result = job.run()
    assert result.cancelled and len(result.records) == 8 and result.executed == 4
    # and finished by the operator, which resumes the same archive
    settings = _settings(spec_file, tmp_path)
    assert bpy.ops.motionnet.search() == {"FINISHED"}
    assert f"({BUDGET - 8} new)" in settings.status
    assert same(Archive.read(tmp_path / "archive.jsonl"), reference["records"])


def test_the_scene_controller_is_searched_with_its_own_bounds(
        spec_file, reference, empty_file, tmp_path) -> None:
    tree = import_controller(str(CONTROLLERS / "search_demo.json"), 60.0)
    empty_file.motionnet.tree = tree
    for item, (low, high) in zip(tree.exposed, BOUNDS, strict=True):
        exact.set_float(item, "low", low)
        exact.set_float(item, "high", high)
    settings = _settings(spec_file, tmp_path, source="TREE", budget=4)
    before = tree_to_graph(tree, 60.0)
    assert bpy.ops.motionnet.search() == {"FINISHED"}
    # the spec file's own bounds were dropped, the tree's used: the same rollouts as the file
    assert same(Archive.read(tmp_path / "archive.jsonl"), reference["records"][:4])
    assert load(tmp_path / "controller.json") == before == tree_to_graph(tree, 60.0)
    assert Archive.read(tmp_path / "archive.jsonl")[0].bounds == BOUNDS
    assert [p.name for p in settings.parameters] == ["hip apex:value", "knee apex:value"]
    # a different tree does not resume that archive: reported, archive untouched
    exact.set_float(tree.exposed[0], "high", 0.9)
    archived = (tmp_path / "archive.jsonl").read_bytes()
    with pytest.raises(RuntimeError, match="different spec"):
        bpy.ops.motionnet.search()
    assert (tmp_path / "archive.jsonl").read_bytes() == archived


def test_play_writes_the_rbf_parameters_into_a_copy_and_bakes(reference, empty_file) -> None:
    add_humanoid(bpy.context, new_scene=False)
    mine = import_controller(str(CONTROLLERS / "search_demo.json"), 60.0)
    mine.nodes["hip apex"].location = (-500.0, 321.0)
    empty_file.motionnet.tree = mine
    mine_before = tree_to_graph(mine, 60.0)
    settings = empty_file.motionnet_search
    settings.parameterised_path = reference["parameterised"]
    controller = ParameterisedController.load(reference["parameterised"])

    assert bpy.ops.motionnet.play_objective(objective="0.09") == {"FINISHED"}
    played = empty_file.motionnet.tree
    assert played != mine and played.name == "search demo: lift the right foot @ 0.09"
    graph = tree_to_graph(played, 60.0)
    values = [read_parameter(graph.node(p.node), p.path) for p in graph.exposed]
    assert np.array_equal(values, controller.parameters_for(0.09))  # exactly, doubles kept
    assert values != [read_parameter(mine_before.node(p.node), p.path)
                      for p in mine_before.exposed]
    assert tree_to_graph(mine, 60.0) == mine_before  # the animator's tree is untouched
    assert tuple(played.nodes["hip apex"].location) == (-500.0, 321.0)  # and its layout kept

    # playing again replaces the untouched copy; an edited copy is kept
    assert bpy.ops.motionnet.play_objective(objective="0.1") == {"FINISHED"}
    names = sorted(t.name for t in bpy.data.node_groups)
    assert names == ["search demo: lift the right foot", "search demo: lift the right foot @ 0.1"]
    edited = empty_file.motionnet.tree
    edited.nodes["lift"].label = "my change"
    assert bpy.ops.motionnet.play_objective(objective="0.11") == {"FINISHED"}
    assert len(bpy.data.node_groups) == 3 and edited.name in bpy.data.node_groups
    # a bad objective changes nothing
    current = empty_file.motionnet.tree
    with pytest.raises(RuntimeError, match="expected 1 number"):
        bpy.ops.motionnet.play_objective(objective="0.1, 0.2")
    assert empty_file.motionnet.tree == current and len(bpy.data.node_groups) == 3

    # the played controller bakes with the existing operator
    empty_file.frame_start, empty_file.frame_end = 1, 31
    assert bpy.ops.motionnet.bake_take() == {"FINISHED"}
    character = empty_file.motionnet.character
    assert [t.name for t in character.animation_data.nla_tracks] == ["Take 1"]


def test_workers_import_physics_and_never_bpy() -> None:
    """The pool SearchJob starts loads the pure packages under this process's package."""
    with local_executor(1) as executor:
        has_bpy = executor.submit(eval, "'bpy' in __import__('sys').modules").result()
        rollout = executor.submit(eval, "__import__('motionnet.physics.search.rollout', "
                                  "fromlist=['run']).__file__").result()
    assert has_bpy is False
    assert Path(rollout).resolve() == ROOT / "physics" / "search" / "rollout.py"


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "motionnet", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=180,
                          env=os.environ | {"PYTHONPATH": str(ROOT)})


def test_cli_search_resumes_with_progress_lines_plot_and_summary(reference, spec_file,
                                                                tmp_path) -> None:
    import cv2

    folder = tmp_path / "archive"
    shutil.copytree(reference["folder"], folder)
    plot = tmp_path / "plot.png"
    run = _cli("search", str(spec_file), "--archive", str(folder), "--workers", "2",
               "--budget", str(BUDGET + 4), "--plot", str(plot))
    assert run.returncode == 0, run.stderr[-2000:]
    out = run.stdout
    assert f"resuming {folder / 'archive.jsonl'}" in out and "\r" not in out
    assert re.search(rf"^rollouts {BUDGET + 4}/{BUDGET + 4}  successes \d+ .*bounds \[", out,
                     re.MULTILINE)
    assert "MotionNet search summary" in out
    assert f"rollouts:      {BUDGET + 4}/{BUDGET + 4} (4 simulated now, {BUDGET} from the " \
           f"archive)" in out
    successes = sum(r.success for r in Archive.read(folder / "archive.jsonl"))
    assert f"successes:     {successes} (" in out and f"plot:          {plot}" in out
    assert cv2.imread(str(plot)).shape == (400, 1280, 3)


def test_cli_play_bakes_a_take_and_prints_what_it_achieved(reference, spec_file,
                                                          tmp_path) -> None:
    from motionnet.physics.search.rollout import RolloutTask, run_rollout

    run = _cli("play", reference["parameterised"], "--objective", "0.09", "--seconds", "2.5",
               "--out", str(tmp_path))
    assert run.returncode == 0, run.stderr[-2000:]
    match = re.search(r"objective: +max_height:right_foot: asked 0.09, achieved ([0-9.e-]+)",
                      run.stdout)
    assert match, run.stdout
    assert (tmp_path / "take.blend").is_file() and "falls:          0" in run.stdout
    # the take measures what the search's rollout of the same parameters measures
    spec = load_spec(spec_file)
    vector = ParameterisedController.load(reference["parameterised"]).parameters_for(0.09)
    rollout = run_rollout(RolloutTask(0, spec.controller_text, tuple(vector), 2.5,
                                      spec.objective_names, spec.cost_name))
    assert float(match[1]) == pytest.approx(rollout.objective[0], abs=5e-4)


def test_progress_line_is_rewritten_on_a_terminal() -> None:
    from motionnet.physics.search.cli import ProgressLine

    master, slave = pty.openpty()
    try:
        with os.fdopen(slave, "w", closefd=False) as stream:
            line = ProgressLine(stream)
            assert line.tty
            line.show("rollouts 4/12  successes 1")
            line.show("rollouts 8/12")
            line.close()
        written = ""
        while not written.endswith("\n"):  # a pty may hand the bytes over in pieces
            ready, _, _ = select.select([master], [], [], 5.0)
            assert ready, f"the progress line stopped at {written!r}"
            written += os.read(master, 4096).decode()
    finally:
        os.close(master)
        os.close(slave)
    # the shorter line blanks what is left of the longer one; the line discipline adds \r\n
    assert written.replace("\r\n", "\n") == \
        "\rrollouts 4/12  successes 1" + "\rrollouts 8/12" + " " * 13 + "\n"


@pytest.mark.skipif(not dask_available(), reason="dask[distributed] is not installed")
def test_a_dask_scheduler_runs_the_same_rollouts(spec_file, reference, empty_file,
                                                 tmp_path) -> None:
    from dask.distributed import LocalCluster

    with LocalCluster(processes=True, n_workers=2, threads_per_worker=1,
                      dashboard_address=None) as cluster:
        _settings(spec_file, tmp_path, scheduler=cluster.scheduler_address, budget=4)
        assert bpy.ops.motionnet.search() == {"FINISHED"}
    assert same(Archive.read(tmp_path / "archive.jsonl"), reference["records"][:4])


def test_a_scheduler_on_another_machine_waits_for_online_access(spec_file, empty_file,
                                                                  tmp_path) -> None:
    """Blender's rule: with online access off (as here) the search refuses a remote scheduler
    before contacting it, and writes nothing; a scheduler on this machine needs no permission
    (the Dask test above)."""
    from motionnet.motionnet_addon.ui import online

    assert bpy.app.online_access is False
    folder = tmp_path / "remote"
    settings = _settings(spec_file, folder, scheduler="tcp://10.20.30.40:8786")
    with pytest.raises(RuntimeError, match="online access is off"):  # the operator's report
        bpy.ops.motionnet.search()
    assert "online access is off" in settings.spec_error
    assert "10.20.30.40" in settings.spec_error
    assert not folder.exists() or not any(folder.iterdir())
    for address, remote in (("tcp://127.0.0.1:8786", False), ("localhost:8786", False),
                            ("tcp://[::1]:8786", False), ("inproc://x", False),
                            ("/dev/ttyUSB0", False), ("COM3", False),
                            ("tcp://10.20.30.40:8786", True), ("host:8786", True),
                            ("socket://robot.local:5000", True),
                            ("rfc2217://[fe80::1]:2217", True)):
        assert online.is_remote(address) is remote, address
    assert online.offline_refusal("tcp://127.0.0.1:8786") == ""


@pytest.mark.parametrize(("text", "found"), [
    (b'{"version": 1, "version": 1}', "given twice"),
    (b'{"version": 1, "controller": "caf\xe9.json"}', "not UTF-8"),
])
def test_the_panel_reads_a_spec_as_the_search_does(text, found, spec_file, empty_file,
                                                   tmp_path) -> None:
    """The Search panel's spec (read in Blender for the scene's tree) is read by the same
    rules as the command line: duplicate keys and bytes that are not UTF-8 are errors."""
    bad = tmp_path / "bad_spec.json"
    bad.write_bytes(text)
    settings = _settings(bad, tmp_path / "out")
    bpy.context.scene.motionnet.tree = import_controller(str(CONTROLLERS / "search_demo.json"))
    with pytest.raises(RuntimeError, match="search:"):
        bpy.ops.motionnet.search()
    assert found in settings.spec_error
