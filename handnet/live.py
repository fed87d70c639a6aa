"""Live use (thesis 6.5): preprocess and predict every frame, smooth the value with a low-pass
filter (its future work, 6.6), and hand it to a motion network as a named input channel."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .camera import DepthFrame
from .errors import SegmentationError
from .gesture import GestureModel
from .labels import decode_progress
from .preprocess import CaptureVolume, follow, preprocess


class LowPassFilter:
    """First-order low-pass filter with a cutoff in hertz, for irregular frame intervals."""

    def __init__(self, cutoff_hz: float = 2.0) -> None:
        if not cutoff_hz > 0:
            raise ValueError(f"cutoff must be positive, got {cutoff_hz} Hz")
        self.cutoff_hz = cutoff_hz
        self.value: float | None = None

    def update(self, sample: float, dt: float) -> float:
        """The filtered value after a new sample `dt` seconds after the previous one."""
        if self.value is None:
            self.value = float(sample)
        else:
            blend = 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * max(dt, 0.0))
            self.value += blend * (float(sample) - self.value)
        return self.value

    def reset(self) -> None:
        self.value = None


@dataclass
class LivePrediction:
    """One frame's result; `progress` is filtered, `raw_progress` is this frame's alone."""

    progress: float | None  # None until a hand has been seen
    raw_progress: float | None
    outputs: np.ndarray | None
    hand_found: bool
    image: np.ndarray | None  # the N x N network input, for display
    volume: CaptureVolume
    channel: str

    def channel_values(self) -> dict[str, float]:
        """{channel: progress}, ready to merge into the inputs a motion network reads."""
        return {} if self.progress is None else {self.channel: self.progress}


class LivePredictor:
    """Frame in, smoothed progress out, with the capture volume following the hand.

    Without a hand in the volume the last value is held (and `hand_found` is False), so a
    character driven by the channel does not jump when the hand leaves for a moment.
    """

    def __init__(self, model: GestureModel, volume: CaptureVolume, cutoff_hz: float = 2.0,
                 follow_hand: bool = True, channel: str = "hand_progress",
                 frame_interval: float = 1 / 30) -> None:
        self.model = model
        self.volume = volume
        self.filter = LowPassFilter(cutoff_hz)
        self.follow_hand = follow_hand
        self.channel = channel
        self.frame_interval = frame_interval
        self._last_time: float | None = None

    def set_volume(self, volume: CaptureVolume) -> None:
        """A new click or slider value: start from this volume."""
        self.volume = volume

    def update(self, frame: DepthFrame, dt: float | None = None) -> LivePrediction:
        if dt is None:
            dt = self.frame_interval if self._last_time is None else (
                frame.timestamp - self._last_time)
            if not dt > 0:
                dt = self.frame_interval
        self._last_time = frame.timestamp
        try:
            hand = preprocess(frame, self.volume, self.model.preprocess)
        except SegmentationError:
            return LivePrediction(self.filter.value, None, None, False, None, self.volume,
                                  self.channel)
        outputs = self.model.outputs(hand.image)
        raw = float(decode_progress(outputs))
        smoothed = self.filter.update(raw, dt)
        if self.follow_hand:
            self.volume = follow(hand.segmentation)
        return LivePrediction(smoothed, raw, outputs, True, hand.image, self.volume,
                              self.channel)
