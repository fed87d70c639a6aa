"""What the "Kinect training" operators share between calls, and the panel's settings as
handnet's plain values (thesis chapter 6).

The work itself is handnet.jobs (no bpy): the depth feed, the data set and training jobs and the
live session. It and every other handnet module load through `loader.load` on first use, after
the OpenCV check (OpenCVMissingError), so enabling the add-on stays cheap and a missing OpenCV
is reported by the panel instead of breaking registration; the names below from handnet are
for the type checker only.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import bpy
import numpy as np

from .. import loader
from ..errors import MotionNetError, OpenCVMissingError
from ..preferences import cache_folder

if TYPE_CHECKING:
    from ...handnet.camera import DepthFrame
    from ...handnet.jobs import (
        BackgroundJob,
        DepthFeed,
        JobStatus,
        LiveSession,
        NetworkParams,
        SourceSpec,
    )
    from ...handnet.preprocess import CaptureVolume, PreprocessConfig
    from ...handnet.training import TrainingConfig


class HandNetPanelError(MotionNetError):
    """A hand-network action the panel's state or settings do not allow: names the setting,
    file or job involved."""


def handnet(name: str) -> ModuleType:
    """The module handnet.<name>, after checking that OpenCV is there (OpenCVMissingError)."""
    return loader.load(f"handnet.{name}")


def typed_errors() -> tuple[type[BaseException], ...]:
    """The errors that say themselves what is wrong (handnet's where it can be imported)."""
    known: tuple[type[BaseException], ...] = (MotionNetError, ValueError, OSError)
    try:
        return known + (handnet("errors").HandNetError,)
    except OpenCVMissingError:
        return known


class _State:
    """What lives between operator calls and cannot be a property: the open source, the frame
    on display, the running job and the live session."""

    def __init__(self) -> None:
        self._reset()

    def _reset(self) -> None:
        self.feed: DepthFeed | None = None
        self.frame: DepthFrame | None = None
        self.vertex_pixels: np.ndarray | None = None  # (n, 2) pixel of each depth-mesh vertex
        self.job: BackgroundJob | None = None
        self.job_kind = ""
        self.last_job: JobStatus | None = None  # the last finished job's (errors, RMSE lists)
        self.live: LiveSession | None = None
        self.live_stop = False
        self.following = False  # Live moves the volume: no re-segmentation on that update
        self.device_values: dict[str, float] = {}

    def close(self) -> None:
        if self.job is not None:
            self.job.cancel()
        self.live_stop = True
        if self.feed is not None:
            self.feed.close()
        self._reset()


STATE = _State()


# -- files ------------------------------------------------------------------------------------
def _cache_path(name: str) -> Path:
    return Path(cache_folder()) / "handnet" / name


def _abspath(path: str) -> str:
    """A path setting as the file system knows it ("//" is the blend file's folder)."""
    return str(bpy.path.abspath(path)) if path else ""


def model_path(settings: bpy.types.PropertyGroup) -> Path:
    """Where the trained model goes: the chosen file, else the cache folder."""
    return Path(_abspath(settings.model_path)) if settings.model_path else \
        _cache_path("gesture.npz")


def dataset_path(settings: bpy.types.PropertyGroup) -> Path:
    return Path(_abspath(settings.dataset_path)) if settings.dataset_path else \
        _cache_path("synthetic.npz")


def record_folder(settings: bpy.types.PropertyGroup) -> Path:
    return Path(_abspath(settings.record_folder))


def plot_path() -> Path:
    return _cache_path("convergence.png")


# -- the settings as handnet's values (`settings`: the scene's MotionNetHandNetSettings) -------
def source_spec(settings: bpy.types.PropertyGroup) -> SourceSpec:
    return handnet("jobs").SourceSpec(
        settings.source, _abspath(settings.folder), settings.unit_mm * 1e-3,
        (settings.fx, settings.fy, settings.cx, settings.cy, settings.width, settings.height),
        settings.camera_index, settings.camera_backend.lower(), settings.camera_manual,
        _abspath(settings.model_dir), settings.rays, settings.geometry.lower())


def feed(settings: bpy.types.PropertyGroup) -> DepthFeed:
    """The open source for the current settings (reopened when they change)."""
    spec = source_spec(settings)
    current = STATE.feed
    if current is None or current.spec != spec:
        if current is not None:
            current.close()
            STATE.feed = None
        current = STATE.feed = handnet("jobs").DepthFeed(spec)
    return current


def capture_volume(settings: bpy.types.PropertyGroup) -> CaptureVolume:
    return handnet("preprocess").CaptureVolume(tuple(settings.volume_center),
                                              settings.volume_size)


def preprocess_config(settings: bpy.types.PropertyGroup) -> PreprocessConfig:
    return handnet("preprocess").PreprocessConfig(image_size=settings.image_size)


def training_config(settings: bpy.types.PropertyGroup) -> TrainingConfig:
    return handnet("training").TrainingConfig(
        learning_rate=settings.learning_rate, momentum=settings.momentum,
        weight_decay=settings.weight_decay, epochs=settings.epochs,
        batch_size=settings.batch_size if settings.mini_batch else 1, seed=settings.train_seed)


def network_params(settings: bpy.types.PropertyGroup) -> NetworkParams:
    return handnet("jobs").NetworkParams(
        settings.hidden, settings.classes, settings.init.lower(), settings.init_seed,
        settings.perlin_seeds, settings.init_bound, settings.features.lower(),
        settings.target_encoding.lower(), settings.test_fraction, settings.train_seed)
