"""Bad command lines: each ends in one `error: ...` line on stderr naming the argument or file,
exit status 2 for an argument that cannot be used and 1 for a run that failed, no traceback,
and nothing written. The real CLI in a subprocess; takes of at most 0.2 s."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import bpy
import pytest

ROOT = Path(__file__).resolve().parents[2]
STANDING = ROOT / "controllers" / "standing.json"
SEARCH_SPEC = ROOT / "controllers" / "search_demo_spec.json"


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "motionnet", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=180)


def _fails(run: subprocess.CompletedProcess, status: int, *words: str) -> str:
    """The run exited with `status` and one error line holding each of `words`."""
    lines = run.stderr.splitlines()
    assert run.returncode == status, (run.returncode, run.stderr[-3000:])
    assert len(lines) == 1 and lines[0].startswith("error: "), run.stderr[-3000:]
    assert "Traceback" not in run.stderr + run.stdout
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    """Controllers and parameterised files, good and bad, and a plain file and folder."""
    folder = tmp_path_factory.mktemp("inputs")
    standing = json.loads(STANDING.read_text())
    made = {"folder": folder / "a folder", "plain": folder / "plain.txt",
            "invalid": folder / "invalid.json", "wrong": folder / "wrong.json",
            "unknown_joint": folder / "unknown_joint.json",
            "parameterised": folder / "parameterised.json"}
    made["folder"].mkdir()
    made["plain"].write_text("not a folder\n")
    made["invalid"].write_text('{"nodes": [')
    made["wrong"].write_text(json.dumps({**standing, "nodes": 7}))
    for node in standing["nodes"]:
        if node["id"] == "elbows":
            node["properties"]["targets"][0]["target"] = "left_tentacle"
    made["unknown_joint"].write_text(json.dumps(standing))
    spec = json.loads(SEARCH_SPEC.read_text())
    made["parameterised"].write_text(json.dumps({
        "format": "motionnet-parameterised-controller", "version": 1,
        "controller": json.loads((ROOT / "controllers" / "search_demo.json").read_text()),
        "parameters": spec["parameters"],
        "objective": {"names": ["max_height:right_foot"], "range": [[0.04, 0.14]]},
        "interpolation": {"k": 2, "kernel": "gaussian", "smoothing": 0.0},
        "examples": [{"objective": [0.06], "parameters": [0.6, 0.4]},
                     {"objective": [0.10], "parameters": [0.7, 0.5]},
                     {"objective": [0.12], "parameters": [0.75, 0.6]}]}))
    return made


# -- usage errors: argparse's own, on one line -------------------------------------------------
@pytest.mark.parametrize(("args", "words"), [
    ((), ("required: command",)),
    (("take", "controllers/standing.json", "--bogus"), ("unrecognized arguments: --bogus",)),
    (("search", "x.json", "--workers", "many"), ("argument --workers", "'many'")),
])
def test_argparse_usage_errors_are_one_line(args, words):
    _fails(_cli(*args), 2, *words)


# -- take -------------------------------------------------------------------------------------
@pytest.mark.parametrize("seconds", ["-1", "0", "1e-9", "nan", "inf"])
def test_take_refuses_a_length_that_is_not_a_take(tmp_path, seconds):
    out = tmp_path / "out"
    _fails(_cli("take", str(STANDING), "--seconds", seconds, "--out", str(out)), 2,
           "argument --seconds", f"got '{seconds}'")
    assert not out.exists()


@pytest.mark.parametrize(("push", "words"), [
    ("torso:100,0,0@nan+0.2", ("START (s)", "got 'nan'")),
    ("torso:nan,0,0@0.05+0.1", ("force component", "got 'nan'")),
    ("torso:100,0,0@0.05+-0.1", ("DURATION (s)", "got '-0.1'")),
    ("torso:100,0,0@0.05+inf", ("DURATION (s)", "got 'inf'")),
    ("torso:1e9,0,0@0.05+0.1", ("force component", "got '1e9'")),
    ("torso:100,0@0.05+0.1", ("BODY:FX,FY,FZ@START+DURATION",)),
])
def test_take_refuses_a_push_with_numbers_out_of_range_at_parse_time(tmp_path, push, words):
    out = tmp_path / "out"
    _fails(_cli("take", str(STANDING), "--seconds", "0.1", "--push", push, "--out", str(out)),
           2, "argument --push", *words)
    assert not out.exists()


def test_take_refuses_a_push_on_no_body_or_after_the_take(tmp_path):
    out = tmp_path / "out"
    _fails(_cli("take", str(STANDING), "--seconds", "0.1", "--push",
                "tentacle:10,0,0@0.05+0.1", "--out", str(out)),
           2, "argument --push", "tentacle:10,0,0@0.05+0.1", "no body 'tentacle'")
    _fails(_cli("take", str(STANDING), "--seconds", "0.1", "--push", "torso:10,0,0@2+0.1",
                "--out", str(out)), 2, "argument --push", "starts at 2 s")
    assert not out.exists()


@pytest.mark.parametrize(("name", "status", "words"), [
    ("missing", 2, ("argument controller: no file", "missing.json")),
    ("folder", 2, ("argument controller", "is a folder")),
    ("invalid", 1, ("invalid.json: $: invalid JSON at line 1",)),
    ("wrong", 1, ("wrong.json: $.nodes:",)),
    ("unknown_joint", 1, ("unknown_joint.json: ", "no joint 'left_tentacle'")),
])
def test_take_of_a_bad_controller_file_names_it(files, tmp_path, name, status, words):
    controller = files.get(name, files["folder"].parent / "missing.json")
    out = tmp_path / "out"
    _fails(_cli("take", str(controller), "--seconds", "0.1", "--out", str(out)), status, *words)
    assert not out.exists()


@pytest.mark.parametrize("out", ["/proc/x", "plain", "plain/sub"])
def test_take_checks_its_output_folder_before_it_simulates(files, out):
    out = out.replace("plain", str(files["plain"]))
    started = time.perf_counter()
    run = _cli("take", str(STANDING), "--seconds", "600", "--out", out)
    _fails(run, 2, "argument --out", "'/proc'" if out == "/proc/x" else str(files["plain"]))
    assert time.perf_counter() - started < 60  # 600 s of simulation would take minutes
    assert "simulated time" not in run.stdout and files["plain"].read_text() == "not a folder\n"


def test_a_take_that_diverges_is_one_error_line_without_mujocos_warnings(tmp_path):
    run = _cli("take", str(STANDING), "--seconds", "0.2", "--push",
               "left_hand:100000,100000,100000@0+0.2", "--out", str(tmp_path))
    _fails(run, 1, "standing.json: the run stopped: ", "diverged")
    assert "STOPPED:" in run.stdout


def test_debug_shows_the_traceback(tmp_path, files):
    run = _cli("--debug", "take", str(files["invalid"]), "--seconds", "0.1", "--out",
               str(tmp_path))
    assert run.returncode == 1 and "Traceback" in run.stderr and "FormatError" in run.stderr
    run = _cli("take", str(files["invalid"]), "--seconds", "0.1", "--out", str(tmp_path),
               "--debug")
    assert run.returncode == 1 and "Traceback" in run.stderr


# -- demo -------------------------------------------------------------------------------------
def test_demo_checks_its_output_folder_before_the_simulation():
    started = time.perf_counter()
    _fails(_cli("demo", "--out", "/proc/x"), 2, "argument --out", "'/proc'")
    assert time.perf_counter() - started < 30  # the demo's take alone is ~15 s


# -- export -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def blend(tmp_path_factory) -> Path:
    """A .blend with no MotionNet tree, and a damaged copy of it."""
    folder = tmp_path_factory.mktemp("blend")
    bpy.ops.wm.read_homefile(use_empty=True)
    path = folder / "empty.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), check_existing=False, copy=True)
    (folder / "damaged.blend").write_bytes(path.read_bytes()[:2000])
    return path


@pytest.mark.parametrize(("source", "status", "words"), [
    ("missing", 2, ("argument blend: no file",)),
    ("folder", 2, ("argument blend", "is a folder")),
    ("controller", 2, ("argument blend", "standing.json' is not a .blend file")),
    ("damaged", 1, ("damaged.blend: Blender cannot open it", "Failed to read blend file")),
    ("empty", 1, ("empty.blend: no MotionNet controller tree",)),
])
def test_export_of_a_bad_input_names_it(files, blend, tmp_path, source, status, words):
    path = {"missing": blend.parent / "missing.blend", "folder": files["folder"],
            "controller": STANDING, "damaged": blend.parent / "damaged.blend",
            "empty": blend}[source]
    target = tmp_path / "controller.json"
    _fails(_cli("export", str(path), "--out", str(target)), status, *words)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("out", "words"), [
    ("/tmp", ("argument --out: '/tmp' is a folder",)),
    ("/proc/x.json", ("argument --out", "'/proc'")),
    ("nowhere/x.json", ("argument --out: no folder", "nowhere")),
])
def test_export_checks_its_output_file_first(blend, tmp_path, out, words):
    out = out.replace("nowhere", str(tmp_path / "nowhere"))
    before = set(Path("/").iterdir())
    _fails(_cli("export", str(blend), "--out", out), 2, *words)
    assert set(Path("/").iterdir()) == before and list(tmp_path.iterdir()) == []


# -- search -----------------------------------------------------------------------------------
@pytest.mark.parametrize(("extra", "words"), [
    (("--workers", "-1"), ("argument --workers", "from 0 to", "got '-1'")),
    (("--budget", "0"), ("argument --budget", "from 1 to", "got '0'")),
    (("--budget", "-1"), ("argument --budget", "got '-1'")),
    (("--archive", "/proc/x"), ("argument --archive", "'/proc'")),
    (("--plot", "PLOT"), ("argument --plot", "is a folder")),
    (("--plot", "PLOT/plot.jpg"), ("argument --plot", "must end in .png")),
])
def test_search_refuses_bad_arguments_before_any_rollout(tmp_path, extra, words):
    extra = tuple(e.replace("PLOT", str(tmp_path)) for e in extra)
    _fails(_cli("search", str(SEARCH_SPEC), *extra), 2, *words)
    assert list(tmp_path.iterdir()) == []


def test_search_workers_zero_is_documented_as_one_per_cpu():
    run = _cli("search", "--help")
    assert run.returncode == 0 and "0 or none given: one per CPU" in " ".join(run.stdout.split())


@pytest.mark.parametrize(("name", "status", "words"), [
    ("missing", 2, ("argument spec: no file",)),
    ("folder", 2, ("argument spec", "is a folder")),
    ("invalid", 1, ("invalid.json: $: invalid JSON",)),
    ("version", 1, ("version.json: $.version",)),
])
def test_search_of_a_bad_spec_names_it(files, tmp_path, name, status, words):
    if name == "version":
        spec = json.loads(SEARCH_SPEC.read_text())
        files["version"] = tmp_path / "version.json"
        files["version"].write_text(json.dumps({**spec, "version": True}))
    spec_path = files.get(name, tmp_path / "missing.json")
    archive = tmp_path / "archive"
    _fails(_cli("search", str(spec_path), "--archive", str(archive)), status, *words)
    assert not archive.exists()


# -- play -------------------------------------------------------------------------------------
@pytest.mark.parametrize(("extra", "words"), [
    (("--seconds", "-1"), ("argument --seconds", "got '-1'")),
    (("--seconds", "nan"), ("argument --seconds", "got 'nan'")),
    (("--out", "/proc/x"), ("argument --out", "'/proc'")),
    (("--objective", "0.1,0.2"), ("argument --objective: expected 1 finite number",
                                  "max_height:right_foot", "got '0.1,0.2'")),
    (("--objective", "nan"), ("argument --objective", "got 'nan'")),
])
def test_play_refuses_bad_arguments(files, tmp_path, extra, words):
    args = {"--objective": "0.09", "--seconds": "0.1", "--out": str(tmp_path / "out")}
    args.update(dict(zip(extra[::2], extra[1::2], strict=True)))
    _fails(_cli("play", str(files["parameterised"]), *(x for kv in args.items() for x in kv)),
           2, *words)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("name", "status", "words"), [
    ("missing", 2, ("argument parameterised: no file",)),
    ("folder", 2, ("argument parameterised", "is a folder")),
    ("invalid", 1, ("invalid.json: ",)),
])
def test_play_of_a_bad_file_names_it(files, tmp_path, name, status, words):
    path = files.get(name, tmp_path / "missing.json")
    out = tmp_path / "out"
    _fails(_cli("play", str(path), "--objective", "0.09", "--seconds", "0.1", "--out",
                str(out)), status, *words)
    assert not out.exists()


def test_play_warns_in_one_line_when_the_objective_extrapolates(files, tmp_path):
    inside = _cli("play", str(files["parameterised"]), "--objective", "0.09", "--seconds",
                  "0.1", "--out", str(tmp_path / "inside"))
    assert inside.returncode == 0 and inside.stderr == "", inside.stderr[-2000:]
    outside = _cli("play", str(files["parameterised"]), "--objective", "0.5", "--seconds",
                   "0.1", "--out", str(tmp_path / "outside"))
    assert outside.returncode == 0, outside.stderr[-2000:]
    assert outside.stderr.splitlines() == [
        "warning: objective max_height:right_foot 0.5 is outside the archive's successes "
        "(0.06 to 0.12): the parameters are extrapolated"]
    assert "asked 0.5" in outside.stdout
