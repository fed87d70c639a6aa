"""The plain classes behind the "Kinect training" panel (thesis chapter 6): the depth feed,
background jobs (data set generation, training) and the live predictor.

No bpy here. The operators snapshot the panel's settings into these classes and drive them:
headless (`bpy.app.background`, no modal events) synchronously with `run()`, interactively in a
thread polled by a modal timer (`start()`, `poll()`, `cancel()`). handnet, OpenCV and MuJoCo are
imported on first use, so enabling the add-on stays cheap and a missing OpenCV is reported by the
panel instead of breaking registration.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable, MutableMapping
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

from .. import loader
from ..errors import MotionNetError, OpenCVMissingError

if TYPE_CHECKING:
    from ...handnet.camera import DepthFrame
    from ...handnet.live import LivePrediction
    from ...handnet.preprocess import CaptureVolume
    from ...handnet.sources import DepthSource

class HandNetSessionError(MotionNetError):
    """A hand-network action that cannot run: names the setting, file or source involved."""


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


# -- the depth source -------------------------------------------------------------------------
SYNTHETIC_UNIT_M = 1e-3  # recorded synthetic frames: millimetres, like the noise model rounds


@dataclass(frozen=True)
class SourceSpec:
    """Where frames come from, as the panel says: a PNG folder, an OpenCV device or the
    synthetic Shadow Hand. Equal specs share one open source."""

    kind: str  # "FOLDER", "CAMERA" or "SYNTHETIC"
    folder: str = ""
    unit_m: float = 0.125e-3
    intrinsics: tuple[float, float, float, float, int, int] = (476.007, 476.007, 313.683,
                                                               242.755, 640, 480)
    camera_index: int = 0
    backend: str = "auto"
    camera_manual: bool = False  # pass the panel's unit and intrinsics to the device
    model_dir: str = ""
    rays: int = 64
    geometry: str = "visual"

    def describe(self) -> str:
        if self.kind == "FOLDER":
            return f"folder '{self.folder}'"
        if self.kind == "CAMERA":
            return f"camera {self.camera_index} ({self.backend})"
        return f"synthetic Shadow Hand '{self.model_dir}'"


class DepthFeed:
    """The panel's source, opened once: frames by index (folder, synthetic) or the next one
    (camera), and the frames Live and Record read."""

    def __init__(self, spec: SourceSpec) -> None:
        self.spec = spec
        self.source = None
        self.camera = None  # the synthetic camera
        sources = handnet("sources")
        errors = handnet("errors")
        if spec.kind == "FOLDER":
            if not spec.folder:
                raise HandNetSessionError("choose the folder of 16-bit depth PNGs (Source)")
            folder = Path(spec.folder)
            if (folder / sources.CAMERA_FILE).is_file():
                self.source = sources.PngFolderSource(folder, loop=True)
            else:
                self.source = sources.PngFolderSource(folder, spec.unit_m, self._intrinsics(),
                                                      loop=True)
        elif spec.kind == "CAMERA":
            manual = spec.camera_manual
            self.source = sources.VideoCaptureSource(
                spec.camera_index, self._intrinsics() if manual else None,
                spec.unit_m if manual else None, spec.backend)
        elif spec.kind == "SYNTHETIC":
            if not spec.model_dir or not (Path(spec.model_dir) / "right_hand.xml").is_file():
                raise HandNetSessionError(f"no Shadow Hand model (right_hand.xml) in "
                                          f"'{spec.model_dir}': set the synthetic model folder")
            self.camera = self.synthetic_settings().camera()
        else:
            raise HandNetSessionError(f"unknown depth source kind {spec.kind!r}")
        self._errors = errors

    def _intrinsics(self):
        return handnet("camera").Intrinsics(*self.spec.intrinsics)

    def synthetic_settings(self):
        spec = self.spec
        return handnet("synthetic_dataset").SyntheticSettings(spec.model_dir, rays=spec.rays,
                                                              geometry=spec.geometry)

    @property
    def unit_m(self) -> float:
        return SYNTHETIC_UNIT_M if self.camera is not None else float(self.source.unit_m)

    def frame(self, index: int = 0, progress: float | None = None,
              full_frame: bool = False) -> DepthFrame:
        """A frame: the folder's `index`-th (wrapping), the synthetic hand drawn from seed
        `index` at `progress`, or the camera's next one."""
        if self.camera is not None:
            synthetic = handnet("synthetic")
            return self.camera.capture(synthetic.frame_seed(0, index), progress, full_frame)
        if self.spec.kind == "FOLDER":
            self.source.position = index % len(self.source)
        frame = self.source.read()
        if frame is None:
            raise self._errors.DepthSourceError(f"{self.spec.describe()} gave no frame")
        return frame

    def stream(self, start: int = 0, seed: int = 0) -> DepthSource:
        """Frames one after another for Live: the folder from `start` on (looping), the camera,
        or one synthetic view of a hand opening and closing every three seconds."""
        if self.camera is not None:
            waves = [0.5 - 0.5 * math.cos(2 * math.pi * i / 90) for i in range(90 * 100)]
            return handnet("synthetic").SyntheticSource(self.camera, seed, progress=waves)
        if self.spec.kind == "FOLDER":
            self.source.position = start % len(self.source)
        return self.source

    def close(self) -> None:
        if self.source is not None:
            self.source.close()


# -- background jobs --------------------------------------------------------------------------
@dataclass
class JobStatus:
    """A job's state for the progress bar, the status text and the panel."""

    fraction: float = 0.0
    message: str = ""
    done: bool = False
    cancelled: bool = False
    error: str = ""
    epochs_done: int = 0
    train_rmse: list[float] = field(default_factory=list)
    test_rmse: list[float] = field(default_factory=list)


class JobCancelledError(Exception):
    """Raised inside a job's work when cancel() was called; never leaves the job."""


class BackgroundJob:
    """Work that runs either in a thread (`start`, then `poll` from a modal timer) or here
    (`run`, headless); `cancel` stops it at the next step and nothing is written."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._cancel = threading.Event()
        self._thread: threading.Thread | None = None
        self._status = JobStatus()
        self._listener: Callable[[JobStatus], None] | None = None

    # the caller's side
    def start(self) -> None:
        if self._thread is not None:
            raise HandNetSessionError("this job was started already")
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
            status = self._status
            return JobStatus(status.fraction, status.message, status.done, status.cancelled,
                             status.error, status.epochs_done, list(status.train_rmse),
                             list(status.test_rmse))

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
        except Exception as error:  # noqa: BLE001 - a background job: reported in the panel
            text = str(error) if isinstance(error, typed_errors()) and str(error) else \
                f"{type(error).__name__}: {error}"
            self._update(error=text, message="failed")
        finally:
            self._update(done=True)

    def _update(self, **changes) -> None:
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


def _replace_atomically(path: Path, write: Callable[[Path], object]) -> Path:
    """Write through a temporary file beside `path`, then rename: a reader (or a crash) never
    sees half a file, and a failed write leaves the old one."""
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
    """Render `count` synthetic Shadow Hand images into a data set file (the panel's
    "Data Set Size")."""

    def __init__(self, settings, count: int, classes: int, image_size: int, path: str | Path,
                 seed: int = 0) -> None:
        super().__init__()
        if count < 1:
            raise HandNetSessionError(f"the data set needs at least one image, got {count}")
        self.settings, self.count, self.classes, self.seed = settings, count, classes, seed
        self.config = handnet("preprocess").PreprocessConfig(image_size=image_size)
        self.path = Path(path)
        self.dataset = None

    def _progress(self, done: int, count: int) -> None:
        self._check_cancel()
        self._update(fraction=done / count, message=f"rendered {done} / {count} images")

    def _work(self) -> None:
        generate = handnet("synthetic_dataset").synthetic_dataset
        self._update(message=f"rendering {self.count} images")
        dataset = generate(self.settings, self.count, self.classes, self.seed, self.config,
                           progress=self._progress)
        self._check_cancel()
        _replace_atomically(self.path, dataset.save)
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


class TrainingSession(BackgroundJob):
    """Train a gesture network on a data set and save it (only when training finished).

    `dataset` is a handnet Dataset or a function making one (loading a file, preprocessing a
    recording), run inside the job so a slow load does not block Blender either. Its progress
    labels are binned into `params.classes` outputs, so any data set fits any class count.
    """

    def __init__(self, dataset, params: NetworkParams, config, model_path: str | Path) -> None:
        super().__init__()
        self._dataset = dataset
        self.params = params
        self.config = config
        self.model_path = Path(model_path)
        self.result = None
        self.model = None

    def _prepare(self):
        dataset_module = handnet("dataset")
        dataset = self._dataset() if callable(self._dataset) else self._dataset
        p = self.params
        dataset = dataset_module.Dataset(dataset.images, dataset.progress, p.classes,
                                         dict(dataset.meta))
        test_count = int(round(len(dataset) * p.test_fraction))
        if 0 < test_count < len(dataset):
            train, test = dataset.split(test_count, p.split_seed)
        else:
            train, test = dataset, None
        features = handnet("features").Features(p.features, dataset.image_size)
        network = handnet("mlp").TwoLayerPerceptron.create(
            features.size, p.hidden, p.classes, p.init, (-p.init_bound, p.init_bound),
            p.perlin_seeds, p.init_seed)
        arrays = [features(train.images), train.targets(p.target_encoding)]
        if test is not None:
            arrays += [features(test.images), test.targets(p.target_encoding)]
        else:
            arrays += [None, None]
        model = handnet("gesture").GestureModel(
            network, features, p.classes,
            handnet("preprocess").PreprocessConfig(image_size=dataset.image_size),
            p.target_encoding)
        return model, arrays, len(train), 0 if test is None else len(test)

    def _work(self) -> None:
        training = handnet("training")
        self._update(message="preparing the data set")
        model, (x, t, test_x, test_t), n_train, n_test = self._prepare()
        self._check_cancel()
        trainer = training.Trainer(model.network, x, t, test_x, test_t, self.config)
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
        _replace_atomically(self.model_path, model.save)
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
        plots = handnet("plots")
        return _replace_atomically(Path(path), lambda partial: plots.convergence_plot(
            status.train_rmse, status.test_rmse, partial))


# -- live use ---------------------------------------------------------------------------------
class LiveSession:
    """Per frame: preprocess + predict with a saved gesture model, smoothed, the volume
    following the hand; `route` writes the value into a run's device channels."""

    def __init__(self, model_path: str | Path, volume, frames, channel: str = "hand_progress",
                 cutoff_hz: float = 2.0, follow_hand: bool = True) -> None:
        path = Path(model_path)
        if not path.is_file():
            raise HandNetSessionError(f"no trained model at '{path}': train one first (Train) "
                                      f"or choose the model file")
        model = handnet("gesture").GestureModel.load(path)
        self.predictor = handnet("live").LivePredictor(model, volume, cutoff_hz, follow_hand,
                                                       channel)
        self.frames = frames
        self.pending = None  # a frame already read (to place the volume), stepped first
        self.frame = None
        self.prediction = None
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
                raise HandNetSessionError("the depth source has no more frames")
        now = time.perf_counter()
        if dt is None:
            dt = self.predictor.frame_interval if self._last is None else now - self._last
        self._last = now
        self.frame = frame
        self.prediction = self.predictor.update(frame, dt)
        self.count += 1
        return self.prediction

    def route(self, device_values: MutableMapping) -> dict[str, float]:
        """Write the last prediction into `device_values` (a run's), returning what was set."""
        values = self.prediction.channel_values() if self.prediction is not None else {}
        device_values.update(values)
        return values
