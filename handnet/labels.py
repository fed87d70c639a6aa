"""Labels from two extreme postures (thesis 6.3.1): a 0..1 progress value binned into k classes.

The user shows the two extremes of a motion (hand open, hand closed) with the glove on; any
later glove reading is projected onto the line between them in joint space, giving the relative
progress through the motion, which is cut into k equal bins and stored one-hot. The thesis's
future work (6.6) suggests Gaussian targets instead of one-hot vectors; both are here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ExtremePostures:
    """The two postures that define progress 0 (`start`) and 1 (`end`), as joint angles."""

    joints: tuple[str, ...]
    start: np.ndarray
    end: np.ndarray

    def __post_init__(self) -> None:
        start = np.asarray(self.start, dtype=np.float64)
        end = np.asarray(self.end, dtype=np.float64)
        if start.shape != (len(self.joints),) or end.shape != start.shape:
            raise ValueError(f"postures must have one angle per joint ({len(self.joints)}), "
                             f"got {start.shape} and {end.shape}")
        if not np.linalg.norm(end - start) > 1e-9:
            raise ValueError("the two extreme postures are the same: progress is undefined")
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)

    @classmethod
    def from_mappings(cls, start: Mapping[str, float], end: Mapping[str, float]
                      ) -> ExtremePostures:
        joints = tuple(start)
        missing = [j for j in joints if j not in end]
        if missing or len(end) != len(start):
            raise ValueError(f"the extreme postures name different joints: {missing or list(end)}")
        return cls(joints, np.array([start[j] for j in joints]),
                   np.array([end[j] for j in joints]))

    def progress(self, angles: np.ndarray | Mapping[str, float]) -> np.ndarray | float:
        """Relative progress of glove readings (..., joints) along start -> end, in [0, 1]."""
        if isinstance(angles, Mapping):
            angles = np.array([angles[j] for j in self.joints])
        direction = self.end - self.start
        values = (np.asarray(angles, dtype=np.float64) - self.start) @ direction
        values = np.clip(values / (direction @ direction), 0.0, 1.0)
        return float(values) if values.ndim == 0 else values

    def interpolate(self, progress: float | np.ndarray) -> np.ndarray:
        """Joint angles at the given progress (for posing the synthetic hand)."""
        progress = np.asarray(progress, dtype=np.float64)[..., None]
        return self.start + progress * (self.end - self.start)


def progress_to_class(progress: float | Sequence[float] | np.ndarray, classes: int
                      ) -> np.ndarray:
    """The bin index of each progress value: k equal bins over [0, 1], 1.0 in the last."""
    if classes < 1:
        raise ValueError(f"classes must be at least 1, got {classes}")
    progress = np.clip(np.asarray(progress, dtype=np.float64), 0.0, 1.0)
    return np.minimum((progress * classes).astype(np.int64), classes - 1)


def class_centers(classes: int) -> np.ndarray:
    """The progress at the middle of each bin."""
    return (np.arange(classes) + 0.5) / classes


def one_hot(progress: float | Sequence[float] | np.ndarray, classes: int) -> np.ndarray:
    """Binary target vectors (..., classes): thesis 6.3.1, e.g. open [1,0,0,0,0]."""
    index = progress_to_class(progress, classes)
    return np.eye(classes, dtype=np.float32)[index]


def gaussian_targets(progress: float | Sequence[float] | np.ndarray, classes: int,
                     sigma_bins: float = 0.75) -> np.ndarray:
    """Smoothed targets: a Gaussian of the true progress over the bin centres (peak 1).

    Neighbouring bins get partial credit, so a near miss costs less than a far one and the
    decoded progress is less noisy (the thesis's suggestion in 6.6).
    """
    if not sigma_bins > 0:
        raise ValueError(f"sigma_bins must be positive, got {sigma_bins}")
    progress = np.clip(np.asarray(progress, dtype=np.float64), 0.0, 1.0)[..., None]
    offset = (progress - class_centers(classes)) * classes / sigma_bins
    return np.exp(-0.5 * offset**2).astype(np.float32)


def decode_progress(outputs: np.ndarray) -> np.ndarray | float:
    """Progress read from network outputs (..., classes): the output-weighted bin centre.

    A weighted mean rather than the arg-max, so the value moves smoothly between bins and a
    low-pass filter on it behaves like one on a continuous signal.
    """
    outputs = np.clip(np.asarray(outputs, dtype=np.float64), 0.0, None)
    centers = class_centers(outputs.shape[-1])
    total = outputs.sum(axis=-1)
    safe = np.where(total > 0, total, 1.0)
    values = np.where(total > 0, (outputs @ centers) / safe, 0.5)
    return float(values) if values.ndim == 0 else values
