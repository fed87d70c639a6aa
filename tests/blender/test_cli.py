"""The headless command line and the shipped controllers."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from motionnet_addon.cli import PushSpec

ROOT = Path(__file__).resolve().parents[2]


def test_shipped_controllers_are_what_the_builder_makes():
    from controllers.build import CONTROLLERS
    from node_tree.json_format import dumps

    for name, build in CONTROLLERS.items():
        assert (ROOT / "controllers" / f"{name}.json").read_text() == dumps(build()), \
            f"controllers/{name}.json is stale: run python -m controllers.build"


def test_push_specs_parse_and_bad_ones_say_the_form():
    assert PushSpec.parse("torso:100,0,-5@2+0.25") == PushSpec("torso", (100.0, 0.0, -5.0),
                                                                2.0, 0.25)
    with pytest.raises(Exception, match="BODY:FX,FY,FZ@START"):
        PushSpec.parse("torso:100,0@2+0.2")


def test_take_then_export(tmp_path):
    take = subprocess.run(
        [sys.executable, "-m", "motionnet_addon", "take", "controllers/standing.json",
         "--seconds", "1", "--push", "torso:60,0,0@0.5+0.2", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True)
    assert take.returncode == 0, take.stderr[-2000:]
    assert "simulated time: 1.00 s" in take.stdout and "falls:          0" in take.stdout
    blend = tmp_path / "take.blend"
    assert blend.is_file() and (tmp_path / "take.json").is_file()
    exported = tmp_path / "exported.json"
    export = subprocess.run(
        [sys.executable, "-m", "motionnet_addon", "export", str(blend), "--out", str(exported)],
        cwd=ROOT, capture_output=True, text=True)
    assert export.returncode == 0, export.stderr[-2000:]
    from node_tree.json_format import load

    assert load(exported) == load(ROOT / "controllers" / "standing.json")
