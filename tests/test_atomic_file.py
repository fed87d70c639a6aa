"""Saves that overwrite in place: whole or not at all (issue 15, section 3).

The shared helper (node_tree.atomic_file) and every save that uses it, with real failures: a
write refused by the system (a file-size limit in a child process, EFBIG) and a writer killed
with SIGKILL in the middle of its writes.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from motionnet.node_tree.atomic_file import atomic_write_bytes, atomic_write_text, atomic_writer

ROOT = Path(__file__).resolve().parent.parent
POSIX_LIMITS = pytest.mark.skipif(os.name != "posix", reason="RLIMIT_FSIZE is POSIX")


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "controller.json"
    atomic_write_text(target, "old\n")
    with pytest.raises(RuntimeError, match="in the middle"):
        with atomic_writer(target) as file:
            file.write("new, half written")
            raise RuntimeError("in the middle")
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["controller.json"]
    with pytest.raises(UnicodeEncodeError):
        atomic_write_text(target, "lone \ud800 surrogate")
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["controller.json"]
    atomic_write_bytes(target, b"new\n")
    assert target.read_bytes() == b"new\n"
    assert [p.name for p in tmp_path.iterdir()] == ["controller.json"]


WRITER = textwrap.dedent("""
    import sys
    from motionnet.node_tree.atomic_file import atomic_write_bytes
    target, size = sys.argv[1], int(sys.argv[2])
    versions = [bytes([65 + i]) * size for i in range(2)]
    print("writing", flush=True)
    i = 0
    while True:
        atomic_write_bytes(target, versions[i % 2])
        i += 1
""")


def test_a_writer_killed_mid_way_never_tears_the_target(tmp_path: Path) -> None:
    """20 SIGKILLs at random moments: the file is always one whole version."""
    target = tmp_path / "big.bin"
    size = 4_000_000
    atomic_write_bytes(target, b"A" * size)
    whole = {b"A" * size, b"B" * size}
    rng = random.Random(15)
    seen = set()
    for _ in range(20):
        writer = subprocess.Popen([sys.executable, "-c", WRITER, str(target), str(size)],
                                  cwd=ROOT, stdout=subprocess.PIPE, text=True,
                                  env=os.environ | {"PYTHONPATH": str(ROOT)})
        assert writer.stdout.readline() == "writing\n"
        time.sleep(rng.uniform(0.0, 0.15))
        writer.send_signal(signal.SIGKILL)
        writer.wait(10)
        writer.stdout.close()
        content = target.read_bytes()
        assert content in whole, f"torn: {len(content)} bytes"
        seen.add(content[:1])
    assert seen == {b"A", b"B"}  # the kills did land between and during writes


# -- every save that overwrites in place, under a real failed write -------------------------
SAVES = {
    "joint_map": """
        from motionnet.robot.joint_map import JointMap, JointSpec
        def save(path):
            JointMap([JointSpec(f"joint{i}", i, f"bone{i}") for i in range(250)]).save(path)
        def small(path):
            JointMap([JointSpec("elbow", 1, "forearm")]).save(path)
    """,
    "dataset": """
        import numpy as np
        from motionnet.handnet.dataset import Dataset
        def save(path):
            rng = np.random.default_rng(0)
            Dataset(rng.random((40, 32, 32)), rng.random(40), 5).save(path)
        def small(path):
            Dataset(np.zeros((1, 4, 4)), np.zeros(1), 5).save(path)
    """,
    "mlp": """
        from motionnet.handnet.mlp import TwoLayerPerceptron
        def save(path):
            TwoLayerPerceptron.create(1024, 60, 5, seed=1).save(path)
        def small(path):
            TwoLayerPerceptron.create(4, 2, 2).save(path)
    """,
    "labels": """
        import json
        from pathlib import Path
        import numpy as np
        from motionnet.handnet.camera import DepthFrame, Intrinsics
        from motionnet.handnet.sources import Recorder
        SMALL = Intrinsics(10, 10, 4.5, 4.5, 10, 10)
        def save(path):
            recorder = Recorder(Path(path).parent, 1e-3, SMALL)
            recorder.labels.update({f"{i}.png": 0.5 for i in range(10_000, 20_000)})
            recorder.add(DepthFrame(np.full((10, 10), 0.5), SMALL), 0.25)
        def small(path):
            recorder = Recorder(Path(path).parent, 1e-3, SMALL)
            recorder.add(DepthFrame(np.full((10, 10), 0.5), SMALL), 0.75)
    """,
    "parameterised": """
        from motionnet.physics.search.rbf import ParameterisedController
        def save(path):
            ParameterisedController(
                controller={"name": "x"}, parameters=({"node": "a", "path": "value"},),
                objective_names=("h",), objective_range=((0.0, 1.0),),
                examples=tuple(((i / 5000,), (i / 3000,)) for i in range(5000)), k=4).save(path)
        def small(path):
            ParameterisedController(
                controller={"name": "x"}, parameters=({"node": "a", "path": "value"},),
                objective_names=("h",), objective_range=((0.0, 1.0),),
                examples=(((0.0,), (0.1,)),), k=1).save(path)
    """,
    "archive_header": """
        from motionnet.physics.search.archive import Archive
        def save(path):
            Archive(path, "f" * 100_000)
        def small(path):
            Archive(path, "abc")
    """,
}
FILE_NAMES = {"joint_map": "map.json", "dataset": "set.npz", "mlp": "net.npz",
              "labels": "labels.json", "parameterised": "p.json",
              "archive_header": "archive.jsonl"}
LIMITED = textwrap.dedent("""
    import resource, signal, sys
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write beyond the limit fails: EFBIG
    resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))
    try:
        save(sys.argv[1])
    except OSError as error:
        print(type(error).__name__, error.errno)
    else:
        print("saved")
""")


@POSIX_LIMITS
@pytest.mark.parametrize("kind", sorted(SAVES))
def test_a_save_that_fails_keeps_the_old_file_and_leaves_no_temporary(tmp_path: Path,
                                                                      kind: str) -> None:
    target = tmp_path / FILE_NAMES[kind]
    code = textwrap.dedent(SAVES[kind])
    subprocess.run([sys.executable, "-c", code + "small(__import__('sys').argv[1])",
                    str(target)], cwd=ROOT, check=True, timeout=60,
                   env=os.environ | {"PYTHONPATH": str(ROOT)})
    before = target.read_bytes()
    names = sorted(p.name for p in tmp_path.iterdir())
    run = subprocess.run([sys.executable, "-c", code + LIMITED, str(target)], cwd=ROOT,
                         capture_output=True, text=True, timeout=60,
                         env=os.environ | {"PYTHONPATH": str(ROOT)})
    assert run.stdout.split() == ["OSError", "27"], run.stderr[-2000:]  # EFBIG
    assert target.read_bytes() == before
    if kind == "labels":
        assert json.loads(before) == {"0.png": 0.75}
        names = sorted(names + ["1.png"])  # the frame itself was written
    assert sorted(p.name for p in tmp_path.iterdir()) == names
