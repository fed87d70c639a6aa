"""The headless command line and the shipped controllers."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from motionnet.motionnet_addon.cli.main import PushSpec

ROOT = Path(__file__).resolve().parents[2]


def test_shipped_controllers_are_what_the_builder_makes():
    from motionnet.controllers.build import CONTROLLERS
    from motionnet.node_tree.json_format import dumps

    for name, build in CONTROLLERS.items():
        assert (ROOT / "controllers" / f"{name}.json").read_text() == dumps(build()), \
            f"controllers/{name}.json is stale: run python -m motionnet.controllers.build"


def test_push_specs_parse_and_bad_ones_say_the_form():
    assert PushSpec.parse("torso:100,0,-5@2+0.25") == PushSpec("torso", (100.0, 0.0, -5.0),
                                                                2.0, 0.25)
    with pytest.raises(Exception, match="BODY:FX,FY,FZ@START"):
        PushSpec.parse("torso:100,0@2+0.2")


@pytest.mark.parametrize(("text", "part"), [
    ("torso:100,0,0@nan+0.2", "START"), ("torso:100,0,0@-1+0.2", "START"),
    ("torso:100,0,0@2+-0.2", "DURATION"), ("torso:100,0,0@2+0", "DURATION"),
    ("torso:nan,0,0@2+0.2", "force"), ("torso:0,0,inf@2+0.2", "force"),
])
def test_push_specs_refuse_numbers_that_would_never_push(text, part):
    """A NaN start compares false with every time, so the push never happened."""
    import argparse

    with pytest.raises(argparse.ArgumentTypeError, match=rf"^push '{re.escape(text)}': "
                                                         rf".*{part}"):
        PushSpec.parse(text)
    push = PushSpec.parse("torso:100,0,-5@2+0.25")
    assert PushSpec.parse(push.label()) == push


def test_take_then_export(tmp_path):
    take = subprocess.run(
        [sys.executable, "-m", "motionnet", "take", "controllers/standing.json",
         "--seconds", "1", "--push", "torso:60,0,0@0.5+0.2", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True)
    assert take.returncode == 0, take.stderr[-2000:]
    assert "simulated time: 1.00 s" in take.stdout and "falls:          0" in take.stdout
    blend = tmp_path / "take.blend"
    assert blend.is_file() and (tmp_path / "take.json").is_file()
    exported = tmp_path / "exported.json"
    export = subprocess.run(
        [sys.executable, "-m", "motionnet", "export", str(blend), "--out", str(exported)],
        cwd=ROOT, capture_output=True, text=True)
    assert export.returncode == 0, export.stderr[-2000:]
    from motionnet.node_tree.json_format import load

    assert load(exported) == load(ROOT / "controllers" / "standing.json")


def test_demo_walks_pushed_only_backward_and_the_camera_follows(empty_file):
    """The demo pushes the walk from behind, the direction it takes best (its push figures are
    in controllers/README.md; forward and sideways ones depend more on the step's phase), and
    the render camera keeps the walker framed."""
    import bpy
    from bpy_extras.object_utils import world_to_camera_view
    from motionnet.motionnet_addon.character.scene_setup import follow_character
    from motionnet.motionnet_addon.cli import main as cli

    assert cli.BEST_CONTROLLER.name == "walk.json"
    assert cli.DEMO_PUSHES and all(p.force[0] < 0 and p.force[1:] == (0.0, 0.0)
                                   for p in cli.DEMO_PUSHES)
    scene = cli.new_take_scene(cli.BEST_CONTROLLER)
    summary = cli.bake(scene, 4.0, ())
    assert summary["falls"] == 0 and summary["distance_m"] > 1.0, summary
    obj = scene.motionnet.character
    rig = follow_character(scene, obj)
    assert follow_character(scene, obj) is rig and scene.camera.parent is rig
    framed = []
    for frame in (scene.frame_start, scene.frame_end):
        scene.frame_set(frame)
        pelvis = obj.matrix_world @ obj.pose.bones["pelvis"].head
        view = world_to_camera_view(scene, scene.camera, pelvis)
        framed.append((pelvis.x, scene.camera.matrix_world.translation.x, view.x, view.y))
    (x0, cam0, u0, v0), (x1, cam1, u1, v1) = framed
    assert x1 - x0 > 1.0  # it walked off the spot where the camera stood
    assert abs((cam1 - cam0) - (x1 - x0)) < 1e-4  # and the camera went along
    assert abs(u1 - u0) < 0.02 and abs(v1 - v0) < 0.02 and 0.2 < u1 < 0.8 and 0.2 < v1 < 0.8
    assert bpy.data.objects["Camera Follow"].constraints["Follow"].use_z is False


def test_the_two_search_command_lines_are_one():
    """`python -m motionnet search` and `python -m motionnet.physics.search` take the same
    arguments with the same checks (physics/search/cli.py); only the add-on draws --plot."""
    import argparse

    from motionnet.motionnet_addon.cli import main as cli
    from motionnet.physics.search import cli as search_cli

    def options(parser: argparse.ArgumentParser) -> dict[str, tuple]:
        return {a.dest: (tuple(a.option_strings), a.type and a.type.__name__, a.help)
                for a in parser._actions if a.dest != "help"}  # argparse keeps no public list

    commands = next(a for a in cli.parser()._actions
                    if isinstance(a, argparse._SubParsersAction))
    addon, pure = options(commands.choices["search"]), options(search_cli.parser())
    assert set(addon) - set(pure) == {"plot"} and set(pure) <= set(addon)
    for name in set(pure) - {"archive", "debug"}:  # the default folder's help differs
        assert addon[name] == pure[name], name
    assert cli.search_cli.run is search_cli.run and cli.describe is search_cli.describe
