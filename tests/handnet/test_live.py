"""Live use: a trained model on new synthetic frames, the low-pass filter, the channel value,
and the gesture-model file."""

from __future__ import annotations

import math

import numpy as np
import pytest
from motionnet.handnet.errors import ModelShapeError
from motionnet.handnet.features import Features
from motionnet.handnet.gesture import GestureModel
from motionnet.handnet.live import LivePredictor, LowPassFilter
from motionnet.handnet.mlp import TwoLayerPerceptron
from motionnet.handnet.preprocess import CaptureVolume, PreprocessConfig
from motionnet.handnet.synthetic import SyntheticSource
from motionnet.handnet.training import TrainingConfig, train


@pytest.fixture(scope="module")
def trained(small_split) -> GestureModel:
    train_x, train_t, test_x, test_t, *_ = small_split
    network = TwoLayerPerceptron.create(train_x.shape[1], 40, 5, seed=1)
    result = train(network, train_x, train_t, test_x, test_t,
                   TrainingConfig(learning_rate=0.05, momentum=0.5, epochs=15))
    return GestureModel(result.network, Features("depth", 16), 5, PreprocessConfig(image_size=16))


def test_low_pass_filter_step_response_and_noise() -> None:
    lowpass = LowPassFilter(cutoff_hz=1.0)
    assert lowpass.update(0.0, 0.01) == 0.0
    tau = 1 / (2 * math.pi)
    value = 0.0
    for _ in range(round(tau / 0.001)):
        value = lowpass.update(1.0, 0.001)
    assert value == pytest.approx(1 - math.exp(-1), abs=0.01)  # 63 % after one time constant
    rng = np.random.default_rng(0)
    lowpass.reset()
    noisy = 0.5 + rng.normal(0, 0.1, 300)
    smoothed = [lowpass.update(x, 1 / 30) for x in noisy]
    assert np.std(smoothed[30:]) < 0.5 * np.std(noisy)
    with pytest.raises(ValueError):
        LowPassFilter(0.0)


def test_trained_model_tracks_progress_on_new_frames(trained, camera) -> None:
    progress = np.linspace(0, 1, 12)
    predicted = []
    for i, p in enumerate(progress):
        frame = camera.capture(10_000 + i, progress=p)
        predictor = LivePredictor(trained, CaptureVolume(frame.volume_center, 0.28))
        predicted.append(predictor.update(frame).raw_progress)
    assert np.corrcoef(progress, predicted)[0, 1] > 0.6


def test_live_prediction_is_filtered_and_feeds_a_channel(trained, camera) -> None:
    progress = [0.2] * 20  # the hand held still: glove and sensor noise jitter the prediction
    source = SyntheticSource(camera, seed=500, progress=progress)
    frames = list(source)
    assert [f.timestamp for f in frames[:3]] == pytest.approx([0, 1 / 30, 2 / 30])
    start = CaptureVolume(frames[0].extra["volume_center"], 0.28)  # the click
    predictor = LivePredictor(trained, start, cutoff_hz=1.0, channel="hand_progress")
    raw, smooth = [], []
    for frame in frames:
        result = predictor.update(frame)
        assert result.hand_found and result.image.shape == (16, 16)
        raw.append(result.raw_progress)
        smooth.append(result.progress)
    assert np.std(np.diff(smooth)) < 0.5 * np.std(np.diff(raw))
    values = result.channel_values()
    assert list(values) == ["hand_progress"] and 0.0 <= values["hand_progress"] <= 1.0


def test_a_closing_hand_raises_the_channel(trained, camera) -> None:
    frames = list(camera.sequence(77, np.linspace(0.0, 1.0, 30)))
    volume = CaptureVolume(frames[0].extra["volume_center"], 0.28)
    predictor = LivePredictor(trained, volume, cutoff_hz=3.0)
    values = [predictor.update(frame).progress for frame in frames]
    assert np.mean(values[-5:]) > np.mean(values[:5]) + 0.3


def test_without_a_hand_the_value_is_held(trained, camera) -> None:
    frame = camera.capture(42)
    predictor = LivePredictor(trained, CaptureVolume(frame.volume_center, 0.28))
    seen = predictor.update(frame)
    empty = frame
    empty.depth[:] = 0.0
    lost = predictor.update(empty)
    assert not lost.hand_found and lost.progress == seen.progress
    assert lost.channel_values() == {"hand_progress": seen.progress}


def test_gesture_model_file_round_trip_and_mismatch(trained, tmp_path) -> None:
    path = trained.save(tmp_path / "gesture.npz")
    loaded = GestureModel.load(path)
    assert loaded.features == trained.features and loaded.classes == 5
    assert loaded.preprocess == trained.preprocess
    image = np.random.default_rng(0).random((16, 16)).astype(np.float32)
    assert loaded.progress(image) == pytest.approx(trained.progress(image))
    with pytest.raises(ModelShapeError, match="inputs"):
        GestureModel(trained.network, Features("depth", 32), 5, PreprocessConfig())
    with pytest.raises(ModelShapeError, match="outputs"):
        GestureModel(trained.network, trained.features, 7, trained.preprocess)
