"""The work behind the "Kinect training" panel without Blender: the depth feed, the data set and
training jobs (synchronous and in their thread, cancelled, failing) and the live session."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from motionnet.handnet.dataset import Dataset
from motionnet.handnet.errors import DatasetFormatError, DepthSourceError, HandNetError
from motionnet.handnet.gesture import GestureModel
from motionnet.handnet.jobs import (
    DatasetJob,
    DepthFeed,
    JobError,
    JobStatus,
    LiveSession,
    NetworkParams,
    SourceSpec,
    TrainingSession,
)
from motionnet.handnet.live import LivePredictor
from motionnet.handnet.preprocess import CaptureVolume, PreprocessConfig, pick_point
from motionnet.handnet.sources import PngFolderSource
from motionnet.handnet.synthetic_dataset import SyntheticSettings, synthetic_dataset
from motionnet.handnet.training import TrainingConfig

SEQUENCE = "20210326-231615"  # 11 frames; the palm of 0.png is PALMS[SEQUENCE]["0"]


@pytest.fixture(scope="module")
def sequence(sr305_dir: Path) -> Path:
    return sr305_dir / SEQUENCE


@pytest.fixture(scope="module")
def trained(small_dataset: Dataset, tmp_path_factory: pytest.TempPathFactory
            ) -> tuple[TrainingSession, JobStatus, list[JobStatus]]:
    """A 256-20-5 network trained 3 epochs by the job, synchronously, with its status reports."""
    path = tmp_path_factory.mktemp("model") / "gesture.npz"
    reports: list[JobStatus] = []
    session = TrainingSession(small_dataset, NetworkParams(hidden=20, classes=5),
                              TrainingConfig(learning_rate=0.05, momentum=0.5, epochs=3), path)
    return session, session.run(reports.append), reports


def test_a_feed_says_what_it_is_missing(tmp_path: Path) -> None:
    with pytest.raises(JobError, match="choose the folder of 16-bit depth PNGs"):
        DepthFeed(SourceSpec("FOLDER"))
    with pytest.raises(JobError, match=r"no Shadow Hand model \(right_hand.xml\) in"):
        DepthFeed(SourceSpec("SYNTHETIC", model_dir=str(tmp_path)))
    with pytest.raises(JobError, match="unknown depth source kind 'WEBCAM'"):
        DepthFeed(SourceSpec("WEBCAM"))
    with pytest.raises(DepthSourceError, match="does not exist"):
        DepthFeed(SourceSpec("FOLDER", folder=str(tmp_path / "missing")))
    assert issubclass(JobError, HandNetError)


def test_a_camera_without_raw_depth_fails_clearly() -> None:
    with pytest.raises(DepthSourceError, match="no raw depth camera at 7"):
        DepthFeed(SourceSpec("CAMERA", camera_index=7))  # no such device here


def test_a_folder_feed_wraps_its_frames_and_streams(sequence: Path) -> None:
    """The panel's defaults are the SR305's unit and intrinsics."""
    feed = DepthFeed(SourceSpec("FOLDER", folder=str(sequence)))
    direct = list(PngFolderSource.sr305(sequence))
    count = len(direct)
    assert count == 11 and feed.unit_m == pytest.approx(0.125e-3)
    assert feed.index(count + 2) == 2 and feed.index(3) == 3
    for index in (0, 4, count + 4):
        frame = feed.frame(index)
        assert np.array_equal(frame.depth, direct[index % count].depth)
        assert frame.intrinsics == direct[0].intrinsics
    stream = feed.stream(start=count - 1)
    names = [Path(stream.read().name).name for _ in range(2)]  # looping
    assert names == [Path(direct[-1].name).name, Path(direct[0].name).name]
    feed.close()
    with pytest.raises(DepthSourceError, match="was closed"):
        feed.frame(0)


def test_a_synthetic_feed_draws_the_hand(shadow_hand_dir: Path) -> None:
    spec = SourceSpec("SYNTHETIC", model_dir=str(shadow_hand_dir), rays=48)
    feed = DepthFeed(spec)
    assert spec.has_hand_model() and feed.unit_m == 1e-3 and feed.index(12345) == 12345
    first, again = feed.frame(3, 0.25), feed.frame(3, 0.25)
    assert np.array_equal(first.depth, again.depth)  # frame i: seed i
    assert first.label == pytest.approx(0.25, abs=0.05) and first.volume_center is not None
    live = feed.stream(seed=2).read()
    assert live is not None and "volume_center" in live.extra  # for Live to place the volume


def test_training_runs_saves_and_reports(trained, small_dataset: Dataset) -> None:
    session, status, reports = trained
    assert status.done and not status.cancelled and not status.error
    assert status.fraction == 1.0 and status.epochs_done == 3
    assert len(status.train_rmse) == len(status.test_rmse) == 4  # 320 train, 80 test
    assert status.train_rmse[-1] < status.train_rmse[0]
    assert "3 epochs, train RMSE" in status.message and ", test " in status.message
    assert reports[-1] == status and reports[0].message == "preparing the data set"
    fractions = [report.fraction for report in reports]
    assert fractions == sorted(fractions)
    assert [r.epochs_done for r in reports if r.message.startswith("epoch")][-1] == 3
    model = GestureModel.load(session.model_path)
    assert model.classes == 5 and model.network.hidden == 20
    assert model.features.image_size == 16
    assert np.array_equal(model.network.w_hidden, session.model.network.w_hidden)
    assert session.result is not None and session.result.epochs_done == 3
    assert sorted(p.name for p in session.model_path.parent.iterdir()) == ["gesture.npz"]


def test_the_convergence_plot_after_the_first_epoch(trained, small_dataset: Dataset,
                                                    tmp_path: Path) -> None:
    session, _, _ = trained
    plot = session.write_plot(tmp_path / "plots" / "convergence.png")
    assert plot == tmp_path / "plots" / "convergence.png" and plot.stat().st_size > 1000
    untrained = TrainingSession(small_dataset, NetworkParams(classes=5), TrainingConfig(),
                                tmp_path / "gesture.npz")
    assert untrained.write_plot(tmp_path / "none.png") is None
    assert not (tmp_path / "none.png").exists()


def test_cancel_leaves_no_half_written_model(small_dataset: Dataset, tmp_path: Path) -> None:
    """The session in its thread: the caller is not blocked; cancelled, nothing is written."""
    path = tmp_path / "gesture.npz"
    path.write_bytes(b"the previous model")
    session = TrainingSession(small_dataset, NetworkParams(hidden=50, classes=5),
                              TrainingConfig(epochs=100_000, block=4), path)
    began = time.perf_counter()
    session.start()
    assert time.perf_counter() - began < 0.2  # the caller is not blocked
    assert session.running
    with pytest.raises(JobError, match="started already"):
        session.start()
    deadline = time.perf_counter() + 20.0
    while session.poll().epochs_done < 2 and not session.poll().done:
        assert time.perf_counter() < deadline, "training made no progress"
        time.sleep(0.01)
    session.cancel()
    status = session.wait(10.0)
    assert status.done and status.cancelled and not status.error
    assert status.message == "cancelled" and not session.running
    assert 2 <= status.epochs_done < 100_000
    assert session.model is None
    assert path.read_bytes() == b"the previous model"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gesture.npz"]


def test_a_failing_job_reports_its_error(tmp_path: Path) -> None:
    """A typed error says itself what is wrong; anything else is named by its type."""

    def bad_file() -> Dataset:
        raise DatasetFormatError("'data.npz': images must be (n, N, N)")

    def bug() -> Dataset:
        raise KeyError("images")

    params, config = NetworkParams(classes=5), TrainingConfig()
    for make, error in ((bad_file, "'data.npz': images must be (n, N, N)"),
                        (bug, "KeyError: 'images'")):
        status = TrainingSession(make, params, config, tmp_path / "gesture.npz").run()
        assert status.done and status.error == error and status.message == "failed"
        assert not status.cancelled
    assert list(tmp_path.iterdir()) == []


def test_a_data_set_job_renders_the_synthetic_hand(shadow_hand_dir: Path,
                                                   tmp_path: Path) -> None:
    settings = SyntheticSettings(str(shadow_hand_dir), rays=48)
    with pytest.raises(JobError, match="at least one image, got 0"):
        DatasetJob(settings, 0, 5, 16, tmp_path / "none.npz")
    reports: list[JobStatus] = []
    job = DatasetJob(settings, 10, 5, 16, tmp_path / "sets" / "synthetic.npz", seed=5)
    status = job.run(reports.append)
    assert status.done and not status.error and status.fraction == 1.0
    assert status.message == "10 images -> synthetic.npz"
    assert any(r.message == "rendered 8 / 10 images" for r in reports)
    data = Dataset.load(tmp_path / "sets" / "synthetic.npz")
    assert data.images.shape == (10, 16, 16) and data.classes == 5
    direct = synthetic_dataset(settings, 10, 5, 5, PreprocessConfig(image_size=16))
    assert np.array_equal(data.images, direct.images)  # the same with progress reports
    assert job.dataset is not None and np.array_equal(job.dataset.images, direct.images)


def test_a_cancelled_data_set_job_writes_nothing(shadow_hand_dir: Path, tmp_path: Path) -> None:
    job = DatasetJob(SyntheticSettings(str(shadow_hand_dir), rays=48), 10, 5, 16,
                     tmp_path / "synthetic.npz")
    job.cancel()  # before the first progress report
    status = job.run()
    assert status.done and status.cancelled and not status.error
    assert job.dataset is None and list(tmp_path.iterdir()) == []


def test_live_without_a_model_says_so(tmp_path: Path, sequence: Path) -> None:
    with pytest.raises(JobError, match="no trained model at .*missing.npz"):
        LiveSession(tmp_path / "missing.npz", CaptureVolume((0.0, 0.0, 0.5), 0.25),
                    PngFolderSource.sr305(sequence))


def test_live_predicts_each_frame_and_routes_the_value(trained, sequence: Path,
                                                       palms: dict) -> None:
    session, _, _ = trained
    frames = list(PngFolderSource.sr305(sequence))
    palm = tuple(float(c) for c in pick_point(frames[0], *palms[SEQUENCE]["0"]))
    model = GestureModel.load(session.model_path)
    expected = LivePredictor(model, CaptureVolume(palm, 0.25)).update(frames[0]).progress
    live = LiveSession(session.model_path, CaptureVolume(palm, 0.25),
                       PngFolderSource.sr305(sequence), "hand_progress", 2.0, True)
    assert live.route({}) == {}  # nothing predicted yet
    prediction = live.step()
    assert prediction.hand_found and prediction.progress == pytest.approx(expected, abs=1e-9)
    device: dict[str, float] = {"com_velocity": 1.0}
    assert live.route(device) == {"hand_progress": prediction.progress}
    assert device == {"com_velocity": 1.0, "hand_progress": prediction.progress}
    assert live.volume.center != palm  # the volume follows the hand
    live.pending = frames[5]  # a frame already read is stepped first
    live.step(dt=0.1)
    assert live.frame is frames[5] and live.pending is None and live.count == 2
    for _ in range(len(frames) - 1):
        live.step(dt=1 / 30)
    assert live.count == len(frames) + 1
    with pytest.raises(JobError, match="the depth source has no more frames"):
        live.step()
