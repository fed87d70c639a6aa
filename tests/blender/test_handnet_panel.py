"""The "Kinect training" panel (thesis chapter 6) in real bpy: the depth frame as a mesh, the
capture volume placed and sized, recording, a tiny synthetic data set trained through the
operators, cancelling, and Live feeding a running simulation's device channel."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import bpy
import numpy as np
import pytest
from motionnet.motionnet_addon.handnet import operators as ops_handnet
from motionnet.motionnet_addon.handnet import panels as handnet_panel
from motionnet.motionnet_addon.handnet.view import (
    CAMERA_OBJECT,
    CUBE_OBJECT,
    HAND_ATTRIBUTE,
    MESH_OBJECT,
    hand_vertices,
    mesh_arrays,
)
from motionnet.motionnet_addon.simulation import operators as ops_simulation

ROOT = Path(__file__).resolve().parents[2]
REALDATA = ROOT.parent / "shared" / "realdata"
SEQUENCE = REALDATA / "depth_hands" / "sr305_custom" / "20210326-231615"
SHADOW_HAND = REALDATA / "mujoco" / "shadow_hand"
PALM = (270, 285)  # the palm in the sequence's first frame, 0.png (tests/handnet/conftest.py)
KNEE_SCALE = 1.2


@pytest.fixture(scope="module")
def sr305() -> Path:
    if not SEQUENCE.is_dir():
        pytest.skip(f"real SR305 frames not found at {SEQUENCE}")
    return SEQUENCE


@pytest.fixture(scope="module")
def shadow_hand() -> Path:
    if not (SHADOW_HAND / "right_hand.xml").is_file():
        pytest.skip(f"Shadow Hand model not found at {SHADOW_HAND}")
    return SHADOW_HAND


@pytest.fixture
def settings(empty_file, sr305):
    settings = empty_file.motionnet_handnet
    settings.source = "FOLDER"
    settings.folder = str(sr305)
    settings.frame_index = 0
    yield settings
    ops_handnet.STATE.close()


def first_frame(folder: Path):
    from motionnet.handnet.sources import PngFolderSource

    return PngFolderSource.sr305(folder).read()


def palm_point(frame) -> tuple[float, float, float]:
    from motionnet.handnet.preprocess import pick_point

    return tuple(float(c) for c in pick_point(frame, *PALM))


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory, shadow_hand) -> Path:
    """A 256-20-5 gesture model for 16 x 16 images, trained a few epochs (for Live)."""
    from motionnet.handnet.features import Features
    from motionnet.handnet.gesture import GestureModel
    from motionnet.handnet.mlp import TwoLayerPerceptron
    from motionnet.handnet.preprocess import PreprocessConfig
    from motionnet.handnet.synthetic_dataset import SyntheticSettings, synthetic_dataset
    from motionnet.handnet.training import TrainingConfig, train

    data = synthetic_dataset(SyntheticSettings(str(shadow_hand), rays=48), 40, classes=5,
                             seed=11, config=PreprocessConfig(image_size=16))
    features = Features("depth", 16)
    network = TwoLayerPerceptron.create(features.size, 20, 5, seed=2)
    result = train(network, features(data.images), data.targets(),
                   config=TrainingConfig(learning_rate=0.05, momentum=0.5, epochs=3))
    model = GestureModel(result.network, features, 5, PreprocessConfig(image_size=16))
    return model.save(tmp_path_factory.mktemp("model") / "gesture.npz")


def test_a_depth_frame_becomes_a_mesh(settings, sr305):
    from motionnet.handnet.mesh import depth_mesh

    assert bpy.ops.motionnet.grab_depth_frame() == {"FINISHED"}
    obj = bpy.data.objects[MESH_OBJECT]
    expected_vertices, expected_triangles = depth_mesh(first_frame(sr305), step=2)
    vertices, triangles = mesh_arrays(obj)
    assert len(obj.data.vertices) == len(expected_vertices) > 10_000
    assert len(obj.data.polygons) == len(expected_triangles) > 20_000
    assert all(p.loop_total == 3 for p in obj.data.polygons[:100])
    assert np.abs(vertices - expected_vertices).max() <= 1e-6
    assert np.array_equal(triangles, expected_triangles)
    # the camera frame (z forward, y down) becomes world +y forward, z up, at the sensor empty
    rig = bpy.data.objects[CAMERA_OBJECT]
    assert obj.parent == rig
    world = np.array(rig.matrix_world.to_3x3()) @ expected_vertices[0] + np.array(rig.location)
    got = np.array(obj.matrix_world @ obj.data.vertices[0].co)
    assert np.abs(world - got).max() < 1e-5
    assert got[1] - rig.location.y == pytest.approx(expected_vertices[0][2], abs=1e-5)
    assert got[2] - rig.location.z == pytest.approx(-expected_vertices[0][1], abs=1e-5)
    # the next frame replaces the geometry
    assert bpy.ops.motionnet.grab_depth_frame(step=1) == {"FINISHED"}
    assert settings.frame_index == 1
    assert len(obj.data.vertices) != len(expected_vertices)


def test_placing_and_sizing_the_volume(settings, sr305):
    bpy.ops.motionnet.grab_depth_frame()
    frame = first_frame(sr305)
    cube = bpy.data.objects[CUBE_OBJECT]
    assert bpy.ops.motionnet.place_capture_volume(location=(0.4, 0.3, 2.5)) == {"FINISHED"}
    assert settings.hand_points == 0  # nothing there
    assert not hand_vertices(bpy.data.objects[MESH_OBJECT]).any()
    palm = palm_point(frame)
    assert bpy.ops.motionnet.place_capture_volume(location=palm) == {"FINISHED"}
    assert np.allclose(cube.location, palm, atol=1e-6)
    assert np.allclose(cube.scale, [settings.volume_size] * 3)
    big = settings.hand_points
    assert big > 5000
    obj = bpy.data.objects[MESH_OBJECT]
    vertices, _ = mesh_arrays(obj)
    inside = hand_vertices(obj)
    assert 1000 < inside.sum() < len(inside) // 2
    assert (np.abs(vertices[inside] - palm) <= settings.volume_size / 2 + 1e-4).all()
    assert obj.data.attributes[HAND_ATTRIBUTE].domain == "POINT"
    # the slider: the cube shrinks and the segmentation with it
    settings.volume_size = 0.12
    assert np.allclose(cube.scale, [0.12] * 3)
    assert 0 < settings.hand_points < big
    inside = hand_vertices(obj)
    assert (np.abs(vertices[inside] - palm) <= 0.06 + 1e-4).all()
    image = bpy.data.images[ops_handnet.HAND_IMAGE]
    assert tuple(image.size) == (settings.image_size, settings.image_size)
    assert np.array(image.pixels[:]).reshape(-1, 4)[:, 0].max() > 0.5  # the hand is in it


def test_the_click_ray_hits_the_hand(settings, sr305):
    """What invoke does with the mouse ray: cast onto the mesh, settle on the surface."""
    bpy.ops.motionnet.grab_depth_frame()
    palm = np.array(palm_point(first_frame(sr305)))
    rig = bpy.data.objects[CAMERA_OBJECT]
    origin = np.array(rig.location)
    direction = np.array(rig.matrix_world.to_3x3()) @ palm
    center = ops_handnet.pick_volume_center(bpy.context.scene, origin, direction,
                                            bpy.context.evaluated_depsgraph_get())
    assert center is not None and np.linalg.norm(np.array(center) - palm) < 0.01
    away = ops_handnet.pick_volume_center(bpy.context.scene, origin, -direction,
                                          bpy.context.evaluated_depsgraph_get())
    assert away is None


def test_record_writes_labelled_frames(settings, sr305, tmp_path):
    from motionnet.handnet.sources import PngFolderSource

    settings.record_folder = str(tmp_path / "rec")
    settings.label = 0.3
    settings.record_count = 2
    assert bpy.ops.motionnet.record_depth_frames() == {"FINISHED"}
    labels = json.loads((tmp_path / "rec" / "labels.json").read_text())
    assert labels == {"0.png": pytest.approx(0.3), "1.png": pytest.approx(0.3)}
    recorded = list(PngFolderSource(tmp_path / "rec"))  # camera.json says unit, intrinsics
    original = list(PngFolderSource.sr305(sr305))[:2]
    assert [f.label for f in recorded] == pytest.approx([0.3, 0.3])
    for mine, theirs in zip(recorded, original, strict=True):
        assert np.array_equal(mine.depth, theirs.depth)
    assert settings.frame_index == 2


def test_generate_and_train_through_the_operators(empty_file, shadow_hand, tmp_path):
    from motionnet.handnet.dataset import Dataset
    from motionnet.handnet.gesture import GestureModel
    from motionnet.handnet.preprocess import PreprocessConfig
    from motionnet.handnet.synthetic_dataset import SyntheticSettings, synthetic_dataset

    settings = empty_file.motionnet_handnet
    settings.model_dir, settings.rays = str(shadow_hand), 48
    settings.dataset_count, settings.image_size, settings.classes = 40, 16, 5
    settings.dataset_seed = 5
    settings.dataset_path = str(tmp_path / "synthetic.npz")
    assert bpy.ops.motionnet.generate_hand_dataset() == {"FINISHED"}
    data = Dataset.load(tmp_path / "synthetic.npz")
    assert data.images.shape == (40, 16, 16) and data.classes == 5
    direct = synthetic_dataset(SyntheticSettings(str(shadow_hand), rays=48), 40, 5, 5,
                               PreprocessConfig(image_size=16))
    assert np.array_equal(data.images, direct.images)  # the same with progress reports
    settings.hidden, settings.epochs = 20, 6  # the panel's learning rate and momentum
    settings.model_path = str(tmp_path / "gesture.npz")
    assert bpy.ops.motionnet.train_hand_network() == {"FINISHED"}
    status = ops_handnet.STATE.last_job
    assert len(status.train_rmse) == 7 and len(status.test_rmse) == 7  # 32 train, 8 test
    assert status.train_rmse[-1] < 0.8 * status.train_rmse[0]
    assert all(b < a for a, b in zip(status.train_rmse, status.train_rmse[1:], strict=False))
    assert status.test_rmse[-1] < 0.85 * status.test_rmse[0]
    model = GestureModel.load(tmp_path / "gesture.npz")
    assert model.classes == 5 and model.network.hidden == 20
    assert model.features.image_size == 16
    image = bpy.data.images[ops_handnet.PLOT_IMAGE]
    assert tuple(image.size) == (640, 400)
    pixels = np.array(image.pixels[:]).reshape(400, 640, 4)[..., :3]
    coloured = (pixels.max(axis=2) - pixels.min(axis=2)) > 0.25  # the RMSE curves
    assert pixels.std() > 0.05 and coloured.sum() > 300
    assert "RMSE" in settings.status


def test_the_cancel_operator_stops_training(empty_file, shadow_hand, tmp_path):
    """The session the Train operator drives, in its thread, stopped by the Cancel operator:
    nothing is written (the job itself: tests/handnet/test_jobs.py)."""
    from motionnet.handnet.jobs import NetworkParams, TrainingSession
    from motionnet.handnet.preprocess import PreprocessConfig
    from motionnet.handnet.synthetic_dataset import SyntheticSettings, synthetic_dataset
    from motionnet.handnet.training import TrainingConfig

    data = synthetic_dataset(SyntheticSettings(str(shadow_hand), rays=48), 24, 5, 1,
                             PreprocessConfig(image_size=16))
    path = tmp_path / "gesture.npz"
    path.write_bytes(b"the previous model")
    session = TrainingSession(data, NetworkParams(hidden=50, classes=5),
                              TrainingConfig(epochs=100_000, block=4), path)
    assert not ops_handnet.MOTIONNET_OT_cancel_hand_job.poll(bpy.context)  # no job yet
    session.start()
    deadline = time.perf_counter() + 20.0
    while session.poll().epochs_done < 2 and not session.poll().done:
        assert time.perf_counter() < deadline, "training made no progress"
        time.sleep(0.01)
    ops_handnet.STATE.job, ops_handnet.STATE.job_kind = session, "training"
    try:
        assert bpy.ops.motionnet.cancel_hand_job() == {"FINISHED"}
        status = session.wait(10.0)
    finally:
        ops_handnet.STATE.job = None
    assert status.done and status.cancelled and not status.error
    assert 2 <= status.epochs_done < 100_000
    assert path.read_bytes() == b"the previous model"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gesture.npz"]


def hand_drives_knee():
    from motionnet.node_tree.graph import Graph

    g = Graph(name="hand bends the knee")
    g.add("hand", "Feedback", channel="hand_progress")
    g.add("gain", "Constant", value=KNEE_SCALE)
    g.add("bend", "Multiply")
    g.link("hand", "bend")
    g.link("gain", "bend")
    g.add("knee", "ControlOutput", targets=[{"channel": "joint_angle", "target": "right_shin"}])
    g.link("bend", "knee")
    return g


def test_live_feeds_the_channel_of_a_running_simulation(settings, sr305, tiny_model):
    from motionnet.handnet.gesture import GestureModel
    from motionnet.handnet.live import LivePredictor
    from motionnet.handnet.preprocess import CaptureVolume
    from motionnet.motionnet_addon.simulation.runner import SimulationRunner
    from motionnet.physics.humanoid import default_humanoid

    frame = first_frame(sr305)
    palm = palm_point(frame)
    settings.image_size = 16
    settings.model_path = str(tiny_model)
    settings.live_channel = "hand_progress"
    bpy.ops.motionnet.place_capture_volume(location=palm)
    predictor = LivePredictor(GestureModel.load(tiny_model), CaptureVolume(palm, 0.25),
                              settings.live_cutoff, True, "hand_progress")
    expected = predictor.update(frame).progress
    runner = SimulationRunner(default_humanoid(), hand_drives_knee())
    ops_simulation.ACTIVE["runner"] = runner
    try:
        assert bpy.ops.motionnet.hand_live(frames=1) == {"FINISHED"}
    finally:
        ops_simulation.ACTIVE["runner"] = None
    assert 0.0 <= settings.live_value <= 1.0 and settings.live_hand_found
    assert settings.live_value == pytest.approx(expected, abs=1e-6)  # a float32 property
    assert ops_handnet.STATE.device_values == {"hand_progress": expected}
    assert runner.device_values["hand_progress"] == expected
    runner.tick()
    knee = runner.controller.controller.targets.pose["right_shin"]
    assert knee == pytest.approx(KNEE_SCALE * expected, abs=1e-9)
    # the volume followed the hand, as LivePredictor moves it
    assert np.allclose(settings.volume_center, predictor.volume.center, atol=1e-6)


def test_a_camera_without_raw_depth_fails_clearly(settings):
    settings.source, settings.camera_index = "CAMERA", 7  # no such device here
    with pytest.raises(RuntimeError, match="no raw depth camera at 7"):
        bpy.ops.motionnet.grab_depth_frame()
    assert "OpenNI2" in settings.status  # handnet's word on what this OpenCV can read
    assert MESH_OBJECT not in bpy.data.objects  # nothing made


def test_live_without_a_model_says_so(settings, tmp_path):
    settings.model_path = str(tmp_path / "missing.npz")
    with pytest.raises(RuntimeError, match="no trained model"):
        bpy.ops.motionnet.hand_live()
    assert "no trained model" in settings.status


class Layout:
    """Records what a panel draws; checks drawn properties and operators exist."""

    def __init__(self, log: list) -> None:
        self.log = log
        self.alert = self.enabled = True

    def _child(self, *args, **kwargs):
        return Layout(self.log)

    row = column = box = _child

    def prop(self, data, name, **kwargs) -> None:
        assert name in data.bl_rna.properties, f"{type(data).__name__} has no '{name}'"

    def label(self, text="", **kwargs) -> None:
        self.log.append(text)

    def operator(self, idname, **kwargs):
        module, name = idname.split(".")
        assert hasattr(getattr(bpy.ops, module), name), idname
        self.log.append(idname)
        return type("Properties", (), {})()

    def template_icon(self, icon_value=0, scale=1.0) -> None:
        self.log.append(f"icon {icon_value}")

    def progress(self, factor=0.0, text="") -> None:
        self.log.append(text)


def draw_all() -> list:
    log: list = []
    for cls in handnet_panel.classes:
        assert cls.poll(bpy.context)
        cls.draw(type("P", (), {"layout": Layout(log)})(), bpy.context)
    return log


def test_every_panel_draws(settings):
    bpy.ops.motionnet.grab_depth_frame()
    log = draw_all()
    assert "motionnet.train_hand_network" in log and "motionnet.hand_live" in log
    assert any(line.startswith(ops_handnet.HAND_IMAGE) for line in log)
    for source in ("CAMERA", "SYNTHETIC"):
        settings.source = source
        draw_all()


def test_without_opencv_the_panel_and_operators_say_so():
    """Where the bundled OpenCV cannot load: registration must work, the panel must tell."""
    code = textwrap.dedent("""
        import sys
        sys.modules["cv2"] = None  # as in a Blender without OpenCV: import cv2 fails
        import bpy
        from motionnet import motionnet_addon
        motionnet_addon.register()
        from motionnet.motionnet_addon.handnet import panels as handnet_panel
        settings = bpy.context.scene.motionnet_handnet
        try:
            bpy.ops.motionnet.grab_depth_frame()
        except RuntimeError as error:
            print("OPERATOR:", str(error).replace("\\n", " "))
        log = []
        class Layout:
            alert = enabled = True
            def box(self): return self
            row = column = box
            def label(self, text="", **kw): log.append(text)
            def prop(self, *a, **kw): pass
        panel = type("P", (), {"layout": Layout()})()
        handnet_panel.MOTIONNET_PT_handnet.draw(panel, bpy.context)
        print("PANEL:", " ".join(log))
        print("LOADED:", sorted(m for m in sys.modules if m.startswith("motionnet.handnet")))
    """)
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    lines = {line.split(":", 1)[0]: line.split(":", 1)[1] for line in result.stdout.splitlines()
             if line.split(":", 1)[0] in ("OPERATOR", "PANEL", "LOADED")}
    assert "OpenCV (cv2) is not available" in lines["OPERATOR"]
    assert "opencv-contrib-python-headless" in lines["OPERATOR"]
    assert "OpenCV (cv2) is missing" in lines["PANEL"]
    assert lines["LOADED"].strip() == "[]"


def test_works_inside_the_extension_package(tmp_path, sr305):
    """In Blender handnet is the extension's sub-package bl_ext.<repo>.motionnet.handnet."""
    (tmp_path / "bl_ext_test").mkdir()
    (tmp_path / "bl_ext_test" / "__init__.py").write_text("")
    (tmp_path / "bl_ext_test" / "motionnet").symlink_to(ROOT)
    code = textwrap.dedent(f"""
        import importlib, sys
        importlib.import_module("bl_ext_test.motionnet").register()
        import bpy
        settings = bpy.context.scene.motionnet_handnet
        settings.source, settings.folder = "FOLDER", {str(sr305)!r}
        bpy.ops.motionnet.grab_depth_frame()
        print("MESH", len(bpy.data.objects["{MESH_OBJECT}"].data.vertices),
              "handnet.mesh" in sys.modules, "bl_ext_test.motionnet.handnet.mesh" in sys.modules)
    """)
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    line = next(line for line in result.stdout.splitlines() if line.startswith("MESH"))
    _, vertices, top_level, inside = line.split()
    assert int(vertices) > 10_000 and top_level == "False" and inside == "True"
