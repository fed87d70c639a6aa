"""Bad search specs, damaged archives and failing rollouts: typed errors that say where, and
nothing lost (issue 15, sections 3 and 4)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from motionnet.node_tree.errors import FormatError
from motionnet.physics.search import ArchiveInUseError, run_search, spec_from_dict
from motionnet.physics.search.archive import Archive, RolloutRecord, lock_archive
from motionnet.physics.search.rollout import RolloutTask, run_rollout
from motionnet.physics.search.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
CONTROLLERS = ROOT / "controllers"


def demo_spec() -> dict:
    data = json.loads((CONTROLLERS / "search_demo_spec.json").read_text())
    data["controller"] = str(CONTROLLERS / "search_demo.json")
    return data


def spec_file(tmp_path: Path, data: dict | None = None, text: str | bytes | None = None) -> Path:
    path = tmp_path / "spec.json"
    if text is None:
        text = json.dumps(data if data is not None else demo_spec())
    if isinstance(text, str):
        text = text.encode()
    path.write_bytes(text)
    return path


def record(index: int, **changes) -> RolloutRecord:
    values = dict(index=index, phase="discover", parameters=(0.1 * index, 0.2),
                  objective=(0.05,), cost=3.0, fallen=False, success=True)
    return RolloutRecord(**(values | changes))


def archive_with(tmp_path: Path, count: int) -> Path:
    path = tmp_path / "a.jsonl"
    archive = Archive(path, "abc")
    for i in range(count):
        archive.append(record(i))
    return path


# -- section 4: specs -------------------------------------------------------------------------
@pytest.mark.parametrize(("raw", "path", "message"), [
    (b'{"version": 1, "controller": "\xff\xfe"}', "$", "not UTF-8 text (byte offset 30)"),
    (b"[" * 100_000 + b"]" * 100_000, "$", "nested too deeply"),
    (b'{"version": 1, "version": 1}', "$.version", "given twice"),
    (b'{"search": {"seed": 1, "seed": 2}}', "$.search.seed", "given twice"),
    (b'{"parameters": [{"node": "a", "node": "b"}]}', "$.parameters[0].node", "given twice"),
])
def test_unreadable_spec_text_is_a_format_error(tmp_path, raw, path, message) -> None:
    with pytest.raises(FormatError) as error:
        load_spec(spec_file(tmp_path, text=raw))
    assert error.value.path == path
    assert message in str(error.value)


def test_a_missing_spec_or_a_folder_is_a_format_error(tmp_path) -> None:
    with pytest.raises(FormatError, match="cannot read .*nothing.json: No such file"):
        load_spec(tmp_path / "nothing.json")
    with pytest.raises(FormatError, match="Is a directory"):
        load_spec(tmp_path)


@pytest.mark.parametrize("field", ["controller", "networks"])
def test_a_controller_or_network_file_that_is_not_utf8_is_a_format_error(tmp_path,
                                                                        field) -> None:
    (tmp_path / "bad.json").write_bytes(b'{"name": "caf\xe9"}')
    data = demo_spec()
    if field == "controller":
        data["controller"] = "bad.json"
        where = "$.controller"
    else:
        data["networks"] = ["bad.json"]
        where = "$.networks[0]"
    with pytest.raises(FormatError) as error:
        spec_from_dict(data, tmp_path)
    assert error.value.path == where
    assert "bad.json is not UTF-8 text (byte offset 13)" in str(error.value)


@pytest.mark.parametrize(("field", "name"), [("controller", "a\udfffb.json"),
                                           ("controller", "a\x00b.json"),
                                           ("networks", "a\udfffb.json")])
def test_a_file_name_no_file_system_takes_is_a_format_error(tmp_path, field, name) -> None:
    """A lone surrogate (a JSON escape such as \\udfff) or a NUL in a file name: the spec's
    path, not a UnicodeEncodeError from the file system (bench/fuzz.py --seed 6)."""
    data = demo_spec()
    if field == "controller":
        data["controller"], where = name, "$.controller"
    else:
        data["networks"], where = [name], "$.networks[0]"
    with pytest.raises(FormatError) as error:
        spec_from_dict(data, tmp_path)
    assert error.value.path == where
    assert "not a usable file name" in str(error.value)


@pytest.mark.parametrize(("change", "path", "message"), [
    (lambda d: d["objective"].update(tolerance=10**400), "$.objective.tolerance",
     "expected a finite number"),
    (lambda d: d["search"].update(budget=10**400), "$.search.budget", "at most 2**63 - 1"),
    (lambda d: d["parameters"][0].update(low=-(10**400)), "$.parameters[0].low",
     "expected a finite number"),
    (lambda d: d["search"].update(rollout_seconds=1e308), "$.search.rollout_seconds",
     "must be at most 3600"),
    (lambda d: d.update(version=True), "$.version", "unsupported version True"),
    (lambda d: d["parameters"].append(dict(d["parameters"][0])), "$.parameters[2]",
     "hip apex:value is given twice; the first is at $.parameters[0]"),
    (lambda d: d["cost"].update(max=-1), "$.cost.max", "must be at least 0"),
    (lambda d: d["parameters"][0].update(low=-1e308, high=1e308, limit_low=-1e308,
                                         limit_high=1e308), "$.parameters[0]", "too wide"),
])
def test_spec_values_that_cannot_run_name_their_json_path(change, path, message) -> None:
    data = demo_spec()
    change(data)
    with pytest.raises(FormatError) as error:
        spec_from_dict(data, CONTROLLERS)
    assert error.value.path == path
    assert message in str(error.value)


def test_a_huge_integer_in_the_spec_file_is_a_format_error(tmp_path) -> None:
    text = json.dumps(demo_spec()).replace('"tolerance": 0.01', '"tolerance": 1' + "0" * 400)
    with pytest.raises(FormatError) as error:
        load_spec(spec_file(tmp_path, text=text))
    assert error.value.path == "$.objective.tolerance"
    assert len(str(error.value)) < 200  # an excerpt of the number, not 400 digits
    digits = text.replace('"budget": 120', '"budget": 1' + "0" * 5000)
    with pytest.raises(FormatError, match="invalid JSON"):
        load_spec(spec_file(tmp_path, text=digits))


# -- section 1 and 4: a rollout's errors end the rollout, never the search ----------------------
def controller_with_missing_joint(tmp_path: Path) -> Path:
    controller = json.loads((CONTROLLERS / "search_demo.json").read_text())
    for node in controller["nodes"]:
        if node["id"] == "knee out":
            node["properties"]["targets"][0]["target"] = "third_knee"
    path = tmp_path / "missing_joint.json"
    path.write_text(json.dumps(controller))
    return path


def test_a_controller_naming_a_missing_joint_fails_its_rollouts_and_the_search_goes_on(
        tmp_path) -> None:
    data = demo_spec()
    data["controller"] = str(controller_with_missing_joint(tmp_path))
    data["search"].update(budget=3, batch=3, rollout_seconds=0.2)
    spec = spec_from_dict(data)
    result = run_search(spec, tmp_path / "archive.jsonl", workers=1)
    assert [r.index for r in result.records] == [0, 1, 2]
    assert all(r.fallen and not r.success for r in result.records)
    assert all(math.isnan(r.cost) for r in result.records)
    error = result.records[0].descriptors["error"]
    assert error.startswith("ControlError: channel") and "no joint 'third_knee'" in error
    assert [r.index for r in Archive.read(tmp_path / "archive.jsonl")] == [0, 1, 2]


def test_a_rollout_error_during_the_ticks_is_a_failed_rollout() -> None:
    """A NaN parameter reaching a joint target: a project error, recorded, not raised."""
    spec = spec_from_dict(demo_spec())
    task = RolloutTask(0, spec.controller_text, (math.nan, 0.4), 0.5, spec.objective_names,
                       spec.cost_name)
    outcome = run_rollout(task)
    assert outcome.fallen
    assert outcome.error.split(":")[0] in ("ControlError", "SimulationDivergedError",
                                           "ParameterError")


# -- section 3: blank lines and the lock --------------------------------------------------------
def test_a_blank_line_neither_stops_resume_nor_truncates_the_archive(tmp_path) -> None:
    path = archive_with(tmp_path, 40)
    lines = path.read_bytes().split(b"\n")
    lines.insert(4, b"")  # a blank line after rollout 2
    lines.insert(10, b"   ")
    path.write_bytes(b"\n".join(lines))
    before = path.read_bytes()
    reopened = Archive(path, "abc", resume=True)
    assert [r.index for r in reopened.records] == list(range(40))
    assert path.read_bytes() == before
    assert [r.index for r in Archive.read(path)] == list(range(40))
    reopened.append(record(40))
    assert len(Archive(path, "abc", resume=True).records) == 41


def test_a_second_search_on_a_locked_archive_is_refused_and_changes_nothing(tmp_path) -> None:
    spec = spec_from_dict(demo_spec() | {"search": demo_spec()["search"] | {"budget": 1}})
    path = tmp_path / "archive.jsonl"
    path.write_text('{"format": "motionnet-search-archive", "version": 1, "fingerprint": "x"}\n')
    before = path.read_bytes()
    with lock_archive(path) as lock:
        assert lock.read_text() == f"{os.getpid()}\n"
        with pytest.raises(ArchiveInUseError) as error:
            run_search(spec, path, workers=1)
        assert f"process {os.getpid()}" in str(error.value)
        assert str(path) in str(error.value)
        with pytest.raises(ArchiveInUseError):
            run_search(spec, path, workers=1, resume=True)
    assert path.read_bytes() == before
    assert not lock.exists()  # released, and no lock file left behind


def test_a_lock_held_by_a_killed_process_is_not_stale(tmp_path) -> None:
    path = tmp_path / "archive.jsonl"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom motionnet.physics.search.archive import "
         "lock_archive\nwith lock_archive(sys.argv[1]):\n    print('locked', flush=True)\n"
         "    time.sleep(60)\n", str(path)],
        cwd=ROOT, stdout=subprocess.PIPE, text=True, env=os.environ | {"PYTHONPATH": str(ROOT)})
    try:
        assert holder.stdout.readline() == "locked\n"
        with pytest.raises(ArchiveInUseError, match=f"process {holder.pid}"):
            with lock_archive(path):
                pass
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait(10)
        holder.stdout.close()
    with lock_archive(path):  # the system released it with the process
        pass


# -- section 4: damaged archives ----------------------------------------------------------------
HEADER = '{"format": "motionnet-search-archive", "version": 1, "fingerprint": "abc"}'


@pytest.mark.parametrize(("header", "where", "message"), [
    ("[]", ":1", "not a MotionNet search archive"),
    ('"text"', ":1", "not a MotionNet search archive"),
    ("[" * 100_000 + "]" * 100_000, ":1", "nested too deeply"),
])
def test_a_damaged_header_is_a_format_error_naming_the_file(tmp_path, header, where,
                                                            message) -> None:
    path = tmp_path / "a.jsonl"
    path.write_text(header + "\n")
    with pytest.raises(FormatError) as error:
        Archive(path, "abc", resume=True)
    assert error.value.path == f"{path}{where}"
    assert message in str(error.value)


@pytest.mark.parametrize(("change", "field", "message"), [
    ({"parameters": "ab"}, "parameters", "expected an array of numbers, got 'ab'"),
    ({"parameters": [0.1, None]}, "parameters[1]", "expected a number, got None"),
    ({"parameters": [0.1, 10**400]}, "parameters[1]", "number out of range"),
    ({"objective": {"a": 1}}, "objective", "expected an array of numbers"),
    ({"index": 1.7}, "index", "expected a rollout number, got 1.7"),
    ({"success": "false"}, "success", "expected true or false, got 'false'"),
    ({"fallen": 0}, "fallen", "expected true or false, got 0"),
    ({"phase": 3}, "phase", "expected one of discover, round"),
    ({"cost": "x" * 10_000}, "cost", "(10002 characters)"),
    ({"bounds": [[0.0]]}, "bounds[0]", "expected [low, high]"),
    ({"descriptors": []}, "descriptors", "expected an object"),
])
def test_a_damaged_record_is_a_format_error_naming_file_line_and_field(
        tmp_path, change, field, message) -> None:
    path = archive_with(tmp_path, 3)
    lines = path.read_text().splitlines()
    data = json.loads(lines[2]) | change
    lines[2] = json.dumps(data)
    path.write_text("\n".join(lines) + "\n")
    for read in (lambda: Archive(path, "abc", resume=True), lambda: Archive.read(path)):
        with pytest.raises(FormatError) as error:
            read()
        assert error.value.path == f"{path}:3.{field}"
        assert message in str(error.value)
        assert len(str(error.value)) < 300 + len(str(path))


def test_a_record_that_is_not_utf8_or_not_an_object_names_its_line(tmp_path) -> None:
    path = archive_with(tmp_path, 3)
    raw = path.read_bytes().split(b"\n")
    damaged = raw[:2] + [raw[2].replace(b'"discover"', b'"disc\xffver"')] + raw[3:]
    path.write_bytes(b"\n".join(damaged))
    with pytest.raises(FormatError) as error:
        Archive(path, "abc", resume=True)
    assert error.value.path == f"{path}:3"
    assert "not UTF-8 text" in str(error.value)
    path.write_bytes(b"\n".join(raw[:2] + [b"[1, 2]"] + raw[3:]))
    with pytest.raises(FormatError, match="expected a rollout object") as error:
        Archive(path, "abc", resume=True)
    assert error.value.path == f"{path}:3"


def test_records_round_trip_with_their_exact_types(tmp_path) -> None:
    """The strict reading accepts everything the search writes, NaN objectives included."""
    path = tmp_path / "a.jsonl"
    archive = Archive(path, "abc")
    archive.append(record(0, objective=(math.nan,), cost=math.inf, fallen=True, success=False,
                          descriptors={"error": "ControlError: x"}))
    archive.append(record(1, phase="round", target=(0.1,), hit=True, interpolated=True,
                          bounds=((0.0, 1.0), (0.2, 0.3))))
    again = Archive(path, "abc", resume=True).records
    assert all(a.same_outcome(b) for a, b in zip(again, archive.records, strict=True))
    assert again[1].bounds == ((0.0, 1.0), (0.2, 0.3)) and again[1].target == (0.1,)
    assert again[0].descriptors == {"error": "ControlError: x"}


# -- section 3: kill -9 of a CLI search takes its workers with it -------------------------------
def children_of(pid: int) -> set[int]:
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.add(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process table from /proc")
@pytest.mark.parametrize("command", ["motionnet", "motionnet.physics.search"])
def test_kill_9_of_a_cli_search_ends_its_workers_and_resource_tracker(tmp_path,
                                                                      command) -> None:
    data = demo_spec()
    data["search"].update(budget=400, rollout_seconds=3.0)
    spec = spec_file(tmp_path, data)
    arguments = ["--workers", "2"] + (["--archive", str(tmp_path / "out")]
                                      if command == "motionnet" else [])
    search = subprocess.Popen([sys.executable, "-m", command, "search" if command ==
                               "motionnet" else str(spec)] +
                              ([str(spec)] if command == "motionnet" else []) + arguments,
                              cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              env=os.environ | {"PYTHONPATH": str(ROOT)})
    archive = (tmp_path / "out" / "archive.jsonl" if command == "motionnet"
               else tmp_path / "spec.archive.jsonl")
    try:
        deadline = time.monotonic() + 90
        children: set[int] = set()
        while time.monotonic() < deadline:  # workers that work: a rollout is archived
            children = children_of(search.pid)
            if archive.exists() and len(archive.read_bytes().splitlines()) >= 2:
                break
            time.sleep(0.2)
        assert len(archive.read_bytes().splitlines()) >= 2
        assert len(children) >= 3, children  # the resource tracker and both workers
    finally:
        search.send_signal(signal.SIGKILL)
        search.wait(10)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(alive(pid) for pid in children):
        time.sleep(0.1)
    left = [pid for pid in children if alive(pid)]
    for pid in left:  # do not leave them behind even when the test fails
        os.kill(pid, signal.SIGKILL)
    assert left == []


def test_a_record_with_a_parameter_too_many_does_not_replay(tmp_path) -> None:
    """Resuming an archive whose record holds one parameter more than the spec searches is a
    FormatError naming the line, not numpy's broadcasting error (found by bench/fuzz.py)."""
    data = demo_spec()
    data["search"].update(budget=3, batch=3, rollout_seconds=0.2)
    spec = spec_from_dict(data)
    path = tmp_path / "archive.jsonl"
    run_search(spec, path, workers=1)
    lines = path.read_text().splitlines()
    record = json.loads(lines[2])
    record["parameters"] = [*record["parameters"], record["parameters"][0]]
    lines[2] = json.dumps(record)
    path.write_text("\n".join(lines) + "\n")
    before = path.read_bytes()
    with pytest.raises(FormatError) as error:
        run_search(spec, path, workers=1, resume=True)
    assert error.value.path == f"{path}:3.parameters"
    assert "does not replay" in str(error.value)
    assert path.read_bytes() == before
