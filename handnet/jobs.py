"""The work behind the "Kinect training" panel (thesis chapter 6), without Blender: the depth
feed, the background jobs (data set generation, training) and the live session.

A caller snapshots its settings into these classes and drives them: synchronously with `run()`
(headless, a test), or in a thread it polls (`start()`, `poll()`, `cancel()`; Blender's modal
timer). Errors are handnet's own (JobError and the source, data set and model errors).
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable, MutableMapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .camera import DepthFrame, Intrinsics
from .dataset import Dataset
from .errors import DepthSourceError, HandNetError
from .features import Features
from .gesture import GestureModel
from .live import LivePrediction, LivePredictor
from .mlp import TwoLayerPerceptron
from .plots import convergence_plot
from .preprocess import CaptureVolume, PreprocessConfig
from .sources import CAMERA_FILE, DepthSource, PngFolderSource, VideoCaptureSource
from .synthetic import SyntheticDepthCamera, SyntheticSource, frame_seed
from .synthetic_dataset import SyntheticSettings, synthetic_dataset
from .training import Trainer, TrainingConfig, TrainingResult


class JobError(HandNetError):
    """A job, feed or live session that cannot run: names the setting, file or source."""


class JobCancelledError(HandNetError):
    """Raised inside a job's work when cancel() was called; never leaves the job."""


# the errors that say themselves what is wrong: a job reports their message alone
REPORTED_ERRORS: tuple[type[BaseException], ...] = (HandNetError, ValueError, OSError)

# -- the depth source -------------------------------------------------------------------------
SYNTHETIC_UNIT_M = 1e-3  # recorded synthetic frames: millimetres, like the noise model rounds
SOURCE_KINDS = ("FOLDER", "CAMERA", "SYNTHETIC")
HAND_MODEL_FILE = "right_hand.xml"


@dataclass(frozen=True)
class SourceSpec:
    """Where frames come from: a PNG folder, an OpenCV device or the synthetic Shadow Hand.
    Equal specs share one open source."""

    kind: str  # one of SOURCE_KINDS
    folder: str = ""
    unit_m: float = 0.125e-3
    intrinsics: tuple[float, float, float, float, int, int] = (476.007, 476.007, 313.683,
                                                               242.755, 640, 480)
    camera_index: int = 0
    backend: str = "auto"
    camera_manual: bool = False  # pass the unit and intrinsics to the device
    model_dir: str = ""
    rays: int = 64
    geometry: str = "visual"

    def describe(self) -> str:
        if self.kind == "FOLDER":
            return f"folder '{self.folder}'"
        if self.kind == "CAMERA":
            return f"camera {self.camera_index} ({self.backend})"
        return f"synthetic Shadow Hand '{self.model_dir}'"

    def has_hand_model(self) -> bool:
        """Whether `model_dir` holds the Shadow Hand's right_hand.xml."""
        return bool(self.model_dir) and (Path(self.model_dir) / HAND_MODEL_FILE).is_file()

    def synthetic_settings(self) -> SyntheticSettings:
        return SyntheticSettings(self.model_dir, rays=self.rays, geometry=self.geometry)


class DepthFeed:
    """A source, opened once: frames by index (folder, synthetic) or the next one (camera),
    and the frames Live and Record read."""

    def __init__(self, spec: SourceSpec) -> None:
        self.spec = spec
        self.source: PngFolderSource | VideoCaptureSource | None = None
        self.camera: SyntheticDepthCamera | None = None  # the synthetic camera
        if spec.kind == "FOLDER":
            if not spec.folder:
                raise JobError("choose the folder of 16-bit depth PNGs (Source)")
            folder = Path(spec.folder)
            if (folder / CAMERA_FILE).is_file():
                self.source = PngFolderSource(folder, loop=True)
            else:
                self.source = PngFolderSource(folder, spec.unit_m, self._intrinsics(),
                                              loop=True)
        elif spec.kind == "CAMERA":
            manual = spec.camera_manual
            self.source = VideoCaptureSource(
                spec.camera_index, self._intrinsics() if manual else None,
                spec.unit_m if manual else None, spec.backend)
        elif spec.kind == "SYNTHETIC":
            if not spec.has_hand_model():
                raise JobError(f"no Shadow Hand model ({HAND_MODEL_FILE}) in "
                               f"'{spec.model_dir}': set the synthetic model folder")
            self.camera = spec.synthetic_settings().camera()
        else:
            raise JobError(f"unknown depth source kind {spec.kind!r} (one of {SOURCE_KINDS})")

    def _intrinsics(self) -> Intrinsics:
        return Intrinsics(*self.spec.intrinsics)

    def _opened(self) -> PngFolderSource | VideoCaptureSource:
        if self.source is None:  # the synthetic hand has a camera instead
            raise JobError(f"{self.spec.describe()} is no file or device source")
        return self.source

    @property
    def unit_m(self) -> float:
        """The depth unit recorded frames are written in (Record)."""
        if self.camera is not None:
            return SYNTHETIC_UNIT_M
        unit = self._opened().unit_m
        if unit is None:
            raise JobError(f"{self.spec.describe()} reports no depth unit: give it (manual)")
        return float(unit)

    def index(self, index: int) -> int:
        """`index` as `frame` reads it: wrapped into a folder's frames, else unchanged."""
        if isinstance(self.source, PngFolderSource):
            return index % len(self.source)
        return index

    def frame(self, index: int = 0, progress: float | None = None,
              full_frame: bool = False) -> DepthFrame:
        """A frame: the folder's `index`-th (wrapping), the synthetic hand drawn from seed
        `index` at `progress`, or the camera's next one."""
        if self.camera is not None:
            return self.camera.capture(frame_seed(0, index), progress, full_frame)
        source = self._opened()
        if isinstance(source, PngFolderSource):
            source.position = index % len(source)
        frame = source.read()
        if frame is None:
            raise DepthSourceError(f"{self.spec.describe()} gave no frame")
        return frame

    def stream(self, start: int = 0, seed: int = 0) -> DepthSource:
        """Frames one after another for Live: the folder from `start` on (looping), the camera,
        or one synthetic view of a hand opening and closing every three seconds."""
        if self.camera is not None:
            waves = [0.5 - 0.5 * math.cos(2 * math.pi * i / 90) for i in range(90 * 100)]
            return SyntheticSource(self.camera, seed, progress=waves)
        source = self._opened()
        if isinstance(source, PngFolderSource):
            source.position = start % len(source)
        return source

    def close(self) -> None:
        if self.source is not None:
            self.source.close()


# -- background jobs --------------------------------------------------------------------------
@dataclass
class JobStatus:
    """A job's state for a progress bar, a status text and a panel."""

    fraction: float = 0.0
    message: str = ""
    done: bool = False
    cancelled: bool = False
    error: str = ""
    epochs_done: int = 0
    train_rmse: list[float] = field(default_factory=list)
    test_rmse: list[float] = field(default_factory=list)

    def copy(self) -> JobStatus:
        return JobStatus(self.fraction, self.message, self.done, self.cancelled, self.error,
                         self.epochs_done, list(self.train_rmse), list(self.test_rmse))


class BackgroundJob:
    """Work that runs either in a thread (`start`, then `poll`) or here (`run`); `cancel`
    stops it at the next step and nothing is written."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._cancel = threading.Event()
        self._thread: threading.Thread | None = None
        self._status = JobStatus()
        self._listener: Callable[[JobStatus], None] | None = None

    # the caller's side
    def start(self) -> None:
        if self._thread is not None:
            raise JobError("this job was started already")
        self._thread = threading.Thread(target=self._execute, name=type(self).__name__,
                                        daemon=True)
        self._thread.start()

    def run(self, listener: Callable[[JobStatus], None] | None = None) -> JobStatus:
        """Do the work in this thread; `listener` gets the status after every step."""
        self._listener = listener
        self._execute()
        return self.poll()

    def poll(self) -> JobStatus:
        with self._lock:
            return self._status.copy()

    def cancel(self) -> None:
        self._cancel.set()

    def wait(self, timeout: float | None = None) -> JobStatus:
        if self._thread is not None:
            self._thread.join(timeout)
        return self.poll()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # the worker's side
    def _execute(self) -> None:
        try:
            self._work()
        except JobCancelledError:
            self._update(cancelled=True, message="cancelled")
        except Exception as error:  # noqa: BLE001 - a background job: reported in its status
            text = str(error) if isinstance(error, REPORTED_ERRORS) and str(error) else \
                f"{type(error).__name__}: {error}"
            self._update(error=text, message="failed")
        finally:
            self._update(done=True)

    def _update(self, **changes: object) -> None:
        with self._lock:
            for name, value in changes.items():
                setattr(self._status, name, value)
        if self._listener is not None:
            self._listener(self.poll())

    def _check_cancel(self) -> None:
        if self._cancel.is_set():
            raise JobCancelledError

    def _work(self) -> None:
        raise NotImplementedError


def replace_atomically(path: str | Path, write: Callable[[Path], object]) -> Path:
    """Write through a temporary file beside `path`, then rename: a reader (or a crash) never
    sees half a file, and a failed write leaves the old one. `write(partial)` writes by path
    (numpy and OpenCV savers), which is why node_tree.atomic_file's writer does not fit."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f"{path.stem}.part{path.suffix}")  # OpenCV needs the suffix
    try:
        write(partial)
        os.replace(partial, path)
    finally:
        if partial.exists():
            partial.unlink()
    return path


class DatasetJob(BackgroundJob):
    """Render `count` synthetic Shadow Hand images into a data set file."""

    def __init__(self, settings: SyntheticSettings, count: int, classes: int, image_size: int,
                 path: str | Path, seed: int = 0) -> None:
        super().__init__()
        if count < 1:
            raise JobError(f"the data set needs at least one image, got {count}")
        self.settings, self.count, self.classes, self.seed = settings, count, classes, seed
        self.config = PreprocessConfig(image_size=image_size)
        self.path = Path(path)
        self.dataset: Dataset | None = None

    def _progress(self, done: int, count: int) -> None:
        self._check_cancel()
        self._update(fraction=done / count, message=f"rendered {done} / {count} images")

    def _work(self) -> None:
        self._update(message=f"rendering {self.count} images")
        dataset = synthetic_dataset(self.settings, self.count, self.classes, self.seed,
                                    self.config, progress=self._progress)
        self._check_cancel()
        replace_atomically(self.path, dataset.save)
        self.dataset = dataset
        self._update(fraction=1.0, message=f"{len(dataset)} images -> {self.path.name}")


@dataclass(frozen=True)
class NetworkParams:
    """The network side of the thesis's UI (figure 6.5): sizes, initialisation, inputs."""

    hidden: int = 200
    classes: int = 7
    init: str = "uniform"  # or "perlin"
    init_seed: int = 0
    perlin_seeds: int = 10
    init_bound: float = 0.05
    features: str = "depth"  # or "hog"
    target_encoding: str = "one_hot"  # or "gaussian"
    test_fraction: float = 0.2
    split_seed: int = 0


@dataclass
class _Prepared:
    """A new model for a data set, and the arrays it is trained and tested on."""

    model: GestureModel
    inputs: np.ndarray
    targets: np.ndarray
    test_inputs: np.ndarray | None
    test_targets: np.ndarray | None

    @property
    def counts(self) -> tuple[int, int]:
        return len(self.inputs), 0 if self.test_inputs is None else len(self.test_inputs)


class TrainingSession(BackgroundJob):
    """Train a gesture network on a data set and save it (only when training finished).

    `dataset` is a Dataset or a function making one (loading a file, preprocessing a
    recording), run inside the job so a slow load does not block the caller either. Its progress
    labels are binned into `params.classes` outputs, so any data set fits any class count.
    """

    def __init__(self, dataset: Dataset | Callable[[], Dataset], params: NetworkParams,
                 config: TrainingConfig, model_path: str | Path) -> None:
        super().__init__()
        self._dataset = dataset
        self.params = params
        self.config = config
        self.model_path = Path(model_path)
        self.result: TrainingResult | None = None
        self.model: GestureModel | None = None

    def _prepare(self) -> _Prepared:
        given = self._dataset() if callable(self._dataset) else self._dataset
        p = self.params
        dataset = Dataset(given.images, given.progress, p.classes, dict(given.meta))
        test_count = int(round(len(dataset) * p.test_fraction))
        train, test = (dataset.split(test_count, p.split_seed) if 0 < test_count < len(dataset)
                       else (dataset, None))
        features = Features(p.features, dataset.image_size)
        network = TwoLayerPerceptron.create(
            features.size, p.hidden, p.classes, p.init, (-p.init_bound, p.init_bound),
            p.perlin_seeds, p.init_seed)
        model = GestureModel(network, features, p.classes,
                             PreprocessConfig(image_size=dataset.image_size), p.target_encoding)
        if test is None:
            return _Prepared(model, features(train.images), train.targets(p.target_encoding),
                             None, None)
        return _Prepared(model, features(train.images), train.targets(p.target_encoding),
                         features(test.images), test.targets(p.target_encoding))

    def _work(self) -> None:
        self._update(message="preparing the data set")
        prepared = self._prepare()
        model = prepared.model
        n_train, n_test = prepared.counts
        self._check_cancel()
        trainer = Trainer(model.network, prepared.inputs, prepared.targets,
                          prepared.test_inputs, prepared.test_targets, self.config)
        self._update(train_rmse=list(trainer.train_rmse), test_rmse=list(trainer.test_rmse),
                     message=f"{n_train} training / {n_test} test images")
        while not trainer.finished:
            if self._cancel.is_set():
                trainer.cancel()
                break
            state = trainer.step()
            self._update(fraction=state.fraction, epochs_done=trainer.completed_epochs,
                         train_rmse=list(state.train_rmse), test_rmse=list(state.test_rmse),
                         message=f"epoch {state.epoch} / {state.epochs}")
        self.result = result = trainer.result()
        if result.cancelled:
            raise JobCancelledError
        model.network = result.network
        replace_atomically(self.model_path, model.save)
        self.model = model
        final = result.train_rmse[-1]
        test = f", test {result.test_rmse[-1]:.4f}" if result.test_rmse else ""
        self._update(fraction=1.0, message=f"{result.epochs_done} epochs, train RMSE "
                                           f"{final:.4f}{test} ({result.seconds:.1f} s)")

    def write_plot(self, path: str | Path) -> Path | None:
        """The convergence plot (figure 6.6) of the errors so far, or None before epoch 1."""
        status = self.poll()
        if len(status.train_rmse) < 2:
            return None
        return replace_atomically(Path(path), lambda partial: convergence_plot(
            status.train_rmse, status.test_rmse, partial))


# -- live use ---------------------------------------------------------------------------------
class LiveSession:
    """Per frame: preprocess + predict with a saved gesture model, smoothed, the volume
    following the hand; `route` writes the value into a run's device channels."""

    def __init__(self, model_path: str | Path, volume: CaptureVolume, frames: DepthSource,
                 channel: str = "hand_progress", cutoff_hz: float = 2.0,
                 follow_hand: bool = True) -> None:
        path = Path(model_path)
        if not path.is_file():
            raise JobError(f"no trained model at '{path}': train one first (Train) or choose "
                           f"the model file")
        model = GestureModel.load(path)
        self.predictor = LivePredictor(model, volume, cutoff_hz, follow_hand, channel)
        self.frames = frames
        self.pending: DepthFrame | None = None  # a frame already read (to place the volume)
        self.frame: DepthFrame | None = None
        self.prediction: LivePrediction | None = None
        self.count = 0
        self._last: float | None = None

    @property
    def volume(self) -> CaptureVolume:
        return self.predictor.volume

    def step(self, frame: DepthFrame | None = None, dt: float | None = None
             ) -> LivePrediction:
        """Read (or take) one frame and predict; dt defaults to the wall time since the last
        step, since device frames carry frame numbers, not seconds."""
        if frame is None:
            frame, self.pending = self.pending, None
        if frame is None:
            frame = self.frames.read()
            if frame is None:
                raise JobError("the depth source has no more frames")
        now = time.perf_counter()
        if dt is None:
            dt = self.predictor.frame_interval if self._last is None else now - self._last
        self._last = now
        self.frame = frame
        self.prediction = prediction = self.predictor.update(frame, dt)
        self.count += 1
        return prediction

    def route(self, device_values: MutableMapping[str, float]) -> dict[str, float]:
        """Write the last prediction into `device_values` (a run's), returning what was set."""
        values = self.prediction.channel_values() if self.prediction is not None else {}
        device_values.update(values)
        return values
