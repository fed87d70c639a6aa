"""Depth sources behind one interface: recorded 16-bit PNG folders, OpenCV VideoCapture devices.

The synthetic source (a ray-cast MuJoCo hand) lives in `synthetic.py` and implements the same
`DepthSource` interface, so capture, training and live use never ask where frames come from.

Which live devices work with the pip OpenCV builds (opencv-contrib-python-headless 4.11 and 5.1):
they have the V4L2, OBSENSOR, GStreamer and FFmpeg video backends but no OpenNI2 and no
librealsense.
- Orbbec cameras supported by OpenCV's built-in OBSENSOR backend (Astra+/Astra 2, Gemini 2,
  Femto series): 16-bit depth in millimetres, intrinsics read from the device.
- Intel RealSense (D4xx, SR300/SR305) and other UVC depth cameras on Linux through V4L2, on the
  depth video node, when it offers the raw 'Z16 ' or 'Y16 ' format: OpenCV hands the raw
  buffer over with CONVERT_RGB off; give the intrinsics and the unit (D4xx: 1 mm, SR30x:
  0.125 mm) yourself, since V4L2 does not report them.
- A recorded 16-bit PNG sequence through OpenCV's image-sequence backend ("rec/%03d.png").
- Not supported by this build: Kinect v1/v2 and Asus Xtion (they need OpenNI2), RealSense
  through librealsense. Opening them fails with CameraUnavailableError saying so.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any, cast

import cv2
import numpy as np

from ..node_tree.atomic_file import atomic_write_text
from .camera import DepthFrame, Intrinsics
from .errors import CameraUnavailableError, DepthFormatError, DepthSourceError

SR305_UNIT_M = 0.125e-3
CAMERA_FILE = "camera.json"
LABELS_FILE = "labels.json"


class DepthSource:
    """Anything that yields depth frames in metres with their intrinsics."""

    intrinsics: Intrinsics

    def read(self) -> DepthFrame | None:
        """The next frame, or None when the source has no more frames."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the device or files; reading after close is an error."""

    def __iter__(self) -> Iterator[DepthFrame]:
        while (frame := self.read()) is not None:
            yield frame

    def __enter__(self) -> DepthSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _natural_key(path: Path) -> tuple:
    """Sort 2.png before 10.png: recorders number frames without leading zeros."""
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", path.name))


def write_camera_file(folder: str | Path, unit_m: float, intrinsics: Intrinsics) -> Path:
    """Write the unit and intrinsics beside a recording, so the folder describes itself."""
    path = Path(folder) / CAMERA_FILE
    path.write_text(json.dumps({"unit_m": unit_m, "intrinsics": intrinsics.to_dict()}, indent=1))
    return path


def write_depth_png(path: str | Path, frame: DepthFrame, unit_m: float) -> None:
    """Record one frame as a 16-bit PNG in sensor units (0 = no reading)."""
    if not cv2.imwrite(str(path), frame.to_raw(unit_m)):
        raise DepthSourceError(f"cannot write depth PNG '{path}'")


def read_depth_png(path: str | Path) -> np.ndarray:
    """A 16-bit single-channel PNG as uint16; DepthFormatError for anything else."""
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise DepthSourceError(f"cannot read depth image '{path}'")
    if raw.dtype != np.uint16 or raw.ndim != 2:
        raise DepthFormatError(f"'{path}' is {raw.dtype} with shape {raw.shape}, not a 16-bit "
                               f"single-channel depth image")
    return raw


class PngFolderSource(DepthSource):
    """A folder of 16-bit depth PNGs, read in natural order, with their unit and intrinsics.

    Unit and intrinsics come from the arguments or, when omitted, from the folder's camera.json
    (written by `write_camera_file`); `labels` maps file names to known progress values, by
    default those of the folder's labels.json (written by `Recorder`).
    """

    def __init__(self, folder: str | Path, unit_m: float | None = None,
                 intrinsics: Intrinsics | None = None, pattern: str = "*.png",
                 labels: dict[str, float] | None = None, loop: bool = False) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise DepthSourceError(f"depth folder '{self.folder}' does not exist")
        if unit_m is None or intrinsics is None:
            camera = self.folder / CAMERA_FILE
            if not camera.is_file():
                raise DepthSourceError(f"'{self.folder}': give unit_m and intrinsics or write "
                                       f"a {CAMERA_FILE} beside the images")
            data = json.loads(camera.read_text())
            unit_m = unit_m if unit_m is not None else float(data["unit_m"])
            intrinsics = intrinsics or Intrinsics.from_dict(data["intrinsics"])
        if not unit_m > 0:
            raise DepthSourceError(f"'{self.folder}': depth unit must be positive, got {unit_m}")
        self.unit_m = float(unit_m)
        self.intrinsics = intrinsics
        self.files = sorted(self.folder.glob(pattern), key=_natural_key)
        if not self.files:
            raise DepthSourceError(f"no files matching '{pattern}' in '{self.folder}'")
        labels_file = self.folder / LABELS_FILE
        if labels is None and labels_file.is_file():
            labels = {name: float(value) for name, value in
                      json.loads(labels_file.read_text()).items()}
        self.labels = labels or {}
        self.loop = loop
        self.position = 0
        self.closed = False

    @classmethod
    def sr305(cls, folder: str | Path, **kwargs: Any) -> PngFolderSource:
        """A recording of the SR305 camera (0.125 mm units, its factory intrinsics)."""
        return cls(folder, SR305_UNIT_M, Intrinsics.sr305(), **kwargs)

    def __len__(self) -> int:
        return len(self.files)

    def read(self) -> DepthFrame | None:
        if self.closed:
            raise DepthSourceError(f"depth folder '{self.folder}' was closed")
        if self.position >= len(self.files):
            if not self.loop:
                return None
            self.position = 0
        path = self.files[self.position]
        self.position += 1
        raw = read_depth_png(path)
        return DepthFrame.from_raw(raw, self.unit_m, self.intrinsics,
                                   timestamp=float(self.position - 1), name=str(path),
                                   label=self.labels.get(path.name))

    def close(self) -> None:
        self.closed = True


class Recorder:
    """Records frames into a folder `PngFolderSource` reads back, units, intrinsics and labels
    included: the thesis's capture step, with the label taken at the same instant."""

    def __init__(self, folder: str | Path, unit_m: float, intrinsics: Intrinsics) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.unit_m = unit_m
        self.intrinsics = intrinsics
        write_camera_file(self.folder, unit_m, intrinsics)
        labels_file = self.folder / LABELS_FILE
        self.labels: dict[str, float] = (json.loads(labels_file.read_text())
                                         if labels_file.is_file() else {})
        existing = [int(p.stem) for p in self.folder.glob("*.png") if p.stem.isdigit()]
        self.next_index = max(existing, default=-1) + 1

    def add(self, frame: DepthFrame, label: float | None = None) -> Path:
        """Write the frame as the next numbered PNG, with its label if it has one."""
        if frame.intrinsics != self.intrinsics:
            raise DepthSourceError(f"recording '{self.folder}' is for {self.intrinsics}, the "
                                   f"frame has {frame.intrinsics}")
        path = self.folder / f"{self.next_index}.png"
        write_depth_png(path, frame, self.unit_m)
        self.next_index += 1
        label = frame.label if label is None else label
        if label is not None:
            self.labels[path.name] = float(label)
            # rewritten on every frame: a kill mid-write must not lose the labels so far
            atomic_write_text(self.folder / LABELS_FILE, json.dumps(self.labels, indent=1))
        return path


def depth_from_capture(mat: np.ndarray | None, width: int, height: int,
                       source: str = "device") -> np.ndarray:
    """The uint16 depth image in a frame OpenCV returned, or DepthFormatError.

    Backends give depth either as a 16-bit image (OBSENSOR, OpenNI2, image sequences) or, with
    CONVERT_RGB off, as the raw byte buffer of a 'Z16 '/'Y16 ' V4L2 stream (two bytes per pixel,
    little-endian). An 8-bit colour image means the device or backend converted the stream and
    the depth values are lost.
    """
    if mat is None:
        raise DepthFormatError(f"{source}: no frame was returned")
    if mat.dtype == np.uint16 and mat.ndim == 2:
        return mat
    if mat.dtype == np.uint8 and mat.size == width * height * 2 and (
            mat.ndim == 1 or mat.ndim == 2 and min(mat.shape) == 1
            or mat.shape == (height, width * 2)):
        return np.ascontiguousarray(mat).view("<u2").reshape(height, width)
    channels = 1 if mat.ndim == 2 else mat.shape[2]
    raise DepthFormatError(
        f"{source}: frame is {mat.dtype} with {channels} channel(s) and shape {mat.shape}, not "
        f"raw 16-bit depth; the device gives a converted (colour or 8-bit) stream. Use a depth "
        f"camera the OpenCV build can read raw (see handnet.sources) or record 16-bit PNGs")


class VideoCaptureSource(DepthSource):
    """A live depth camera (or recorded sequence) opened through cv2.VideoCapture.

    `device` is a camera index or an image-sequence pattern such as "rec/%03d.png". `backend`
    is "auto", "obsensor", "openni2", "v4l2" or "images". The first frame is read at once so a
    wrong device fails here, with CameraUnavailableError (nothing opened) or DepthFormatError
    (it opened but gives no raw depth).
    """

    BACKENDS = ("obsensor", "openni2", "v4l2")

    def __init__(self, device: int | str = 0, intrinsics: Intrinsics | None = None,
                 unit_m: float | None = None, backend: str = "auto") -> None:
        self.device = device
        self.capture: cv2.VideoCapture | None = None
        self.retrieve_flag = 0
        self.unit_m = unit_m
        self.frames_read = 0
        order: tuple[str, ...]
        if isinstance(device, str):
            order = ("images",) if backend == "auto" else (backend,)
        else:
            order = self.BACKENDS if backend == "auto" else (backend,)
        attempts = []
        for name in order:
            reason = self._try_open(name, device)
            if reason is None:
                self.backend = name
                break
            attempts.append(f"{name}: {reason}")
        else:
            raise CameraUnavailableError(
                f"no raw depth camera at {device!r}: " + "; ".join(attempts)
                + ". This OpenCV build reads Orbbec cameras (OBSENSOR), V4L2 devices offering "
                  "'Z16 '/'Y16 ' raw depth and 16-bit image sequences; Kinect and Xtion need "
                  "OpenNI2, which the pip build lacks")
        self.intrinsics = intrinsics or self._device_intrinsics()
        if self.unit_m is None:
            self.close()
            raise DepthSourceError(f"{self.backend} device {device!r}: give unit_m (metres per "
                                   f"depth unit); this backend does not report it")
        self._pending = self._grab()  # the probe: fail now, not in the live loop

    def _try_open(self, name: str, device: int | str) -> str | None:
        registry = cv2.videoio_registry
        api = {"obsensor": cv2.CAP_OBSENSOR, "openni2": cv2.CAP_OPENNI2,
               "v4l2": cv2.CAP_V4L2, "images": cv2.CAP_IMAGES}.get(name)
        if api is None:
            return "unknown backend (choose from auto, obsensor, openni2, v4l2, images)"
        if not registry.hasBackend(api):
            return "not built into this OpenCV"
        capture = cv2.VideoCapture(device, api)
        if not capture.isOpened():
            capture.release()
            return "no device opened"
        if name == "obsensor":
            self.retrieve_flag = cv2.CAP_OBSENSOR_DEPTH_MAP
            self.unit_m = self.unit_m or 1e-3
        elif name == "openni2":
            self.retrieve_flag = cv2.CAP_OPENNI_DEPTH_MAP
            self.unit_m = self.unit_m or 1e-3
        elif name == "v4l2":
            capture.set(cv2.CAP_PROP_CONVERT_RGB, 0)
            if not any(capture.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter.fourcc(*code))
                       for code in ("Z16 ", "Y16 ")):
                capture.release()
                return "the device offers no 'Z16 ' or 'Y16 ' raw format"
        self.capture = capture
        return None

    def _device_intrinsics(self) -> Intrinsics:
        cap = self.capture
        assert cap is not None  # called once a backend has opened the device
        width = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        height = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        if self.backend == "obsensor":
            fx, fy = cap.get(cv2.CAP_PROP_OBSENSOR_INTRINSIC_FX), cap.get(
                cv2.CAP_PROP_OBSENSOR_INTRINSIC_FY)
            cx, cy = cap.get(cv2.CAP_PROP_OBSENSOR_INTRINSIC_CX), cap.get(
                cv2.CAP_PROP_OBSENSOR_INTRINSIC_CY)
            if fx > 0 and fy > 0:
                return Intrinsics(fx, fy, cx, cy, width, height)
        if self.backend == "openni2":
            focal = cap.get(cv2.CAP_PROP_OPENNI_FOCAL_LENGTH)
            if focal > 0:
                return Intrinsics(focal, focal, (width - 1) / 2, (height - 1) / 2, width, height)
        self.close()
        raise DepthSourceError(f"{self.backend} device {self.device!r} does not report its "
                               f"intrinsics; pass intrinsics=Intrinsics(...)")

    def _grab(self) -> np.ndarray | None:
        cap = self.capture
        if cap is None:
            raise DepthSourceError(f"depth device {self.device!r} was closed")
        if not cap.grab():
            return None
        ok, mat = cap.retrieve(flag=self.retrieve_flag)
        if not ok:
            return None
        try:
            return depth_from_capture(mat, self.intrinsics.width, self.intrinsics.height,
                                      f"{self.backend} device {self.device!r}")
        except DepthFormatError:
            self.close()
            raise

    def read(self) -> DepthFrame | None:
        raw = self._pending if self._pending is not None else self._grab()
        self._pending = None
        if raw is None:
            return None
        if raw.shape != (self.intrinsics.height, self.intrinsics.width):
            raise DepthFormatError(f"{self.backend} device {self.device!r}: frame is "
                                   f"{raw.shape[1]}x{raw.shape[0]}, intrinsics say "
                                   f"{self.intrinsics.width}x{self.intrinsics.height}")
        self.frames_read += 1
        # unit_m: __init__ raised when neither the caller nor the backend gave it
        return DepthFrame.from_raw(raw, cast(float, self.unit_m), self.intrinsics,
                                   timestamp=float(self.frames_read - 1),
                                   name=f"{self.device}#{self.frames_read - 1}")

    def close(self) -> None:
        if self.capture is not None:
            self.capture.release()
            self.capture = None
