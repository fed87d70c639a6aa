"""Bad BVH files give a MocapError that names the file and line (or Blender's own cause), and
leave nothing behind: a tiny two-joint BVH, mutated one line at a time."""

from __future__ import annotations

import re
from pathlib import Path

import bpy
import pytest
from motionnet.motionnet_addon.errors import blender_error_text
from motionnet.motionnet_addon.mocap import retarget as mocap

TINY = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
\tJOINT Chest
\t{
\t\tOFFSET 0 5 0
\t\tCHANNELS 3 Zrotation Yrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 5 0
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.0333333
0 17 0 0 0 0 0 0 0
0 17 0 10 0 0 5 0 0
0 17 0 20 0 0 10 0 0
"""
FRAMES_LINE, FRAME_TIME_LINE, LAST_FRAME_LINE = 17, 18, 21


def _write(tmp_path: Path, text: str, name: str = "bad.bvh") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _import_fails(path: Path, match: str) -> mocap.MocapError:
    """The import raises a MocapError matching `match`, and Blender holds what it held."""
    counts = (len(bpy.data.objects), len(bpy.data.actions), len(bpy.data.armatures))
    with pytest.raises(mocap.MocapError, match=match) as caught:
        mocap.import_bvh(bpy.context, path)
    assert (len(bpy.data.objects), len(bpy.data.actions), len(bpy.data.armatures)) == counts
    assert "Location:" not in str(caught.value)
    return caught.value


def test_the_tiny_file_imports(empty_file, tmp_path):
    clip, _ = mocap.import_bvh(bpy.context, _write(tmp_path, TINY))
    assert clip.frame_count == 3 and clip.rate == 30.0 and clip.joints[:2] == ("Hips", "Chest")


@pytest.mark.parametrize("value", ["1.5", "abc", "0", "-3", "1e3"])
def test_a_frame_count_that_is_not_a_whole_number_names_the_line(empty_file, tmp_path, value):
    path = _write(tmp_path, TINY.replace("Frames: 3", f"Frames: {value}"))
    _import_fails(path, rf"^{re.escape(str(path))}:{FRAMES_LINE}: 'Frames:' must be a whole "
                        rf"number.*got '{re.escape(value)}'$")


@pytest.mark.parametrize("value", ["abc", "0.03s"])
def test_a_frame_time_that_is_not_a_number_names_the_line(empty_file, tmp_path, value):
    path = _write(tmp_path, TINY.replace("Frame Time: 0.0333333", f"Frame Time: {value}"))
    _import_fails(path, rf"^{re.escape(str(path))}:{FRAME_TIME_LINE}: 'Frame Time:' must be "
                        rf"seconds per frame, got '{value}'$")


@pytest.mark.parametrize("value", ["1e-300", "0", "-0.01", "5e-5", "11", "1e300", "nan", "inf"])
def test_an_absurd_frame_time_is_refused_not_a_zero_second_clip(empty_file, tmp_path, value):
    path = _write(tmp_path, TINY.replace("Frame Time: 0.0333333", f"Frame Time: {value}"))
    _import_fails(path, rf"^{re.escape(str(path))}:{FRAME_TIME_LINE}: 'Frame Time:' "
                        rf"'{re.escape(value)}' s is outside 0.0001 to 10 s per frame")


def test_the_frame_time_range_ends_are_accepted(empty_file, tmp_path):
    low, high = mocap.FRAME_TIME_RANGE
    for seconds in (low, high):
        text = TINY.replace("Frame Time: 0.0333333", f"Frame Time: {seconds!r}")
        assert mocap.bvh_frame_time(_write(tmp_path, text)) == (3, seconds)


@pytest.mark.parametrize(("last", "match"), [
    ("0 17 0 20", "frame 3 has 4 values, the hierarchy's CHANNELS need 9"),
    ("0 17 0 20 0 0 abc 0 0", "frame 3, value 7: 'abc' is not a finite number"),
    ("0 17 0 20 0 0 nan 0 0", "frame 3, value 7: 'nan' is not a finite number"),
])
def test_a_bad_frame_line_names_its_line(empty_file, tmp_path, last, match):
    path = _write(tmp_path, TINY.replace("0 17 0 20 0 0 10 0 0", last))
    _import_fails(path, rf"^{re.escape(str(path))}:{LAST_FRAME_LINE}: {match}$")


def test_fewer_frame_lines_than_the_header_says_names_the_header(empty_file, tmp_path):
    path = _write(tmp_path, TINY.replace("Frames: 3", "Frames: 4"))
    _import_fails(path, rf"^{re.escape(str(path))}:{FRAMES_LINE}: 'Frames: 4', but the file "
                        rf"has 3 frame lines$")


def test_a_file_that_is_not_utf8_names_the_line_and_byte(empty_file, tmp_path):
    path = tmp_path / "latin1.bvh"
    path.write_bytes(TINY.replace("Chest", "Ch\xe9st").encode("latin-1"))
    _import_fails(path, rf"^{re.escape(str(path))}:6: not UTF-8 text \(byte 0xe9 at offset "
                        rf"\d+\)$")


@pytest.mark.parametrize(("old", "new", "cause"), [
    ("OFFSET 0 5 0", "OFFSET 0 x 0", "could not convert string to float: 'x'"),
    ("HIERARCHY", "HIERARCHX", "This is not a BVH file"),
])
def test_blenders_error_keeps_its_cause_not_its_location(empty_file, tmp_path, old, new,
                                                        cause):
    path = _write(tmp_path, TINY.replace(old, new, 1))
    error = _import_fails(path, f"^{re.escape(str(path))}: Blender's BVH importer failed: ")
    assert str(error).endswith(cause) and "\n" not in str(error)


def test_blender_error_text_drops_the_traceback_and_location():
    traceback = ('Error: Python: Traceback (most recent call last):\n  File "x.py", line 1, in '
                 'f\n    g()\nIndexError: list index out of range\nLocation: /a/b/ops.py:109\n')
    assert blender_error_text(RuntimeError(traceback)) == \
        "IndexError: list index out of range"
    assert blender_error_text(RuntimeError(
        'Error: Cannot read file "/x.bvh": No such file\nLocation: /a/ops.py:109')) == \
        'Cannot read file "/x.bvh": No such file'
    assert len(blender_error_text(RuntimeError("Error: " + "x" * 10_000))) == 303


def test_the_operator_reports_the_line_and_leaves_the_tree(scene_with_tree, tmp_path):
    scene, tree = scene_with_tree
    nodes = len(tree.nodes)
    path = _write(tmp_path, TINY.replace("Frames: 3", "Frames: 1.5"))
    with pytest.raises(RuntimeError, match=rf"{re.escape(str(path))}:{FRAMES_LINE}: 'Frames:'"):
        bpy.ops.motionnet.import_mocap(filepath=str(path), into="TREE")
    assert scene.motionnet.tree == tree and len(tree.nodes) == nodes


@pytest.fixture
def scene_with_tree(empty_file):
    from motionnet.motionnet_addon.character.operators import add_humanoid
    from motionnet.motionnet_addon.nodes.convert import graph_to_tree
    from motionnet.node_tree.json_format import load

    add_humanoid(bpy.context, new_scene=False)
    tree = graph_to_tree(load(Path(__file__).resolve().parents[2] / "controllers"
                              / "standing.json"))
    empty_file.motionnet.tree = tree
    return empty_file, tree
