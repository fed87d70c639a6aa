"""Hand-image data sets: images with their progress labels, stored as npz plus a JSON header.

Also reads and writes the thesis's own format (figure 6.4): one PNG per image whose top row
carries the output vector as red pixels (red = 255 x target), above the grey depth image.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..node_tree.atomic_file import atomic_writer
from ..node_tree.checked import is_whole
from ..node_tree.text import excerpt
from .camera import DepthFrame
from .errors import DatasetFormatError, SegmentationError
from .labels import class_centers, gaussian_targets, one_hot, progress_to_class
from .preprocess import CaptureVolume, PreprocessConfig, follow, locate_hand, preprocess

FORMAT = "motionnet.handnet.dataset"
VERSION = 1
# what np.load and reading its members raise for a file that is not a whole npz
# what np.load raises for a damaged file; a deeply nested array header makes Python 3.11's ast
# (numpy 1.26 parses headers with it) raise SystemError or RecursionError
NPZ_ERRORS = (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, SystemError,
              RecursionError)


@dataclass
class Dataset:
    """Images (n, N, N) in [0, 1] with their progress (n,) and the number of classes.

    `glove` optionally keeps the joint angles (n, joints) each label came from, so a data set
    can be relabelled later with other extreme postures.
    """

    images: np.ndarray
    progress: np.ndarray
    classes: int
    meta: dict = field(default_factory=dict)
    glove: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.images = _numbers(self.images, "images", np.float32)
        self.progress = _numbers(self.progress, "progress", np.float64)
        if isinstance(self.classes, bool) or not isinstance(self.classes, int | np.integer):
            raise DatasetFormatError(f"classes must be an integer, got {excerpt(self.classes)}")
        if not isinstance(self.meta, dict):
            raise DatasetFormatError(f"meta must be an object, got {excerpt(self.meta)}")
        if self.images.ndim != 3 or self.images.shape[1] != self.images.shape[2]:
            raise DatasetFormatError(f"images must be (n, N, N), got {self.images.shape}")
        if self.progress.shape != (len(self.images),):
            raise DatasetFormatError(f"{len(self.images)} images but progress has shape "
                                     f"{self.progress.shape}")
        if self.classes < 1:
            raise DatasetFormatError(f"classes must be at least 1, got {self.classes}")
        if self.glove is not None:
            self.glove = _numbers(self.glove, "glove", np.float64)
            if self.glove.ndim != 2 or len(self.glove) != len(self.images):
                raise DatasetFormatError(f"glove readings must be ({len(self.images)}, joints), "
                                         f"got {self.glove.shape}")
        # a NaN label has no class (an IndexError in training), a NaN pixel poisons the network
        for name in ("images", "progress"):
            bad: np.ndarray | Sequence[int] = np.flatnonzero(
                ~np.isfinite(getattr(self, name).reshape(len(self), -1)).all(axis=1)
            ) if len(self) else ()
            if len(bad):
                raise DatasetFormatError(f"{name} of image {bad[0]} is not finite "
                                         f"({len(bad)} images in all)")

    def __len__(self) -> int:
        return len(self.images)

    @property
    def image_size(self) -> int:
        return int(self.images.shape[1])

    def labels(self) -> np.ndarray:
        """Class index of every image."""
        return progress_to_class(self.progress, self.classes)

    def targets(self, encoding: str = "one_hot", sigma_bins: float = 0.75) -> np.ndarray:
        """Network targets (n, classes): "one_hot" (the thesis) or "gaussian" (its 6.6)."""
        if encoding == "one_hot":
            return one_hot(self.progress, self.classes)
        if encoding == "gaussian":
            return gaussian_targets(self.progress, self.classes, sigma_bins)
        raise ValueError(f"target encoding must be 'one_hot' or 'gaussian', got {encoding!r}")

    def subset(self, indices: np.ndarray) -> Dataset:
        return Dataset(self.images[indices], self.progress[indices], self.classes,
                       dict(self.meta), None if self.glove is None else self.glove[indices])

    def split(self, test_count: int, seed: int = 0) -> tuple[Dataset, Dataset]:
        """A random train/test split with `test_count` test images."""
        if not 0 < test_count < len(self):
            raise DatasetFormatError(f"cannot take {test_count} test images from {len(self)}")
        order = np.random.default_rng(seed).permutation(len(self))
        return self.subset(order[test_count:]), self.subset(order[:test_count])

    def save(self, path: str | Path) -> Path:
        """Write images, progress and a JSON header (format, sizes, meta) to one npz file."""
        path = Path(path)
        header = {"format": FORMAT, "version": VERSION, "count": len(self),
                  "image_size": self.image_size, "classes": self.classes, "meta": self.meta}
        arrays: dict[str, Any] = {"images": self.images, "progress": self.progress}
        if self.glove is not None:
            arrays["glove"] = self.glove
        with atomic_writer(path, "wb") as handle:  # a failed or killed save keeps the old file
            np.savez_compressed(handle, header=np.array(json.dumps(header)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Dataset:
        """Read a file written by `save`; DatasetFormatError says which file and field is
        wrong (a damaged zip, a header field missing or of the wrong type, NaN labels)."""
        path = Path(path)
        arrays, header = read_headed_npz(path, ("images", "progress"), FORMAT, VERSION,
                                         DatasetFormatError, "data set")
        n, size, classes = (header_integer(path, header, key, minimum, DatasetFormatError)
                            for key, minimum in (("count", 0), ("image_size", 1),
                                                 ("classes", 1)))
        if not isinstance(header.get("meta", {}), dict):
            raise DatasetFormatError(f"'{path}': header.meta must be an object, got "
                                     f"{excerpt(header['meta'])}")
        images, progress = arrays["images"], arrays["progress"]
        if images.shape != (n, size, size):
            raise DatasetFormatError(f"'{path}': images are {images.shape}, header says "
                                     f"({n}, {size}, {size})")
        if progress.shape != (n,):
            raise DatasetFormatError(f"'{path}': progress is {progress.shape}, header says "
                                     f"({n},)")
        glove = arrays.get("glove")
        if glove is not None and (glove.ndim != 2 or len(glove) != n):
            raise DatasetFormatError(f"'{path}': glove is {glove.shape}, header says {n} images")
        try:
            return cls(images, progress, classes, header.get("meta", {}), glove)
        except DatasetFormatError as error:
            raise DatasetFormatError(f"'{path}': {error}") from None


def _numbers(values: object, name: str, dtype: type) -> np.ndarray:
    """`values` as a float array; text, objects or complex numbers are a DatasetFormatError."""
    array = np.asarray(values)
    if array.dtype.kind not in "biuf":
        raise DatasetFormatError(f"{name} must be numbers, got an array of {array.dtype}")
    return array.astype(dtype, copy=False)


def read_npz(path: Path, error_type: type[Exception], what: str) -> dict[str, np.ndarray]:
    """Every array of an npz file; a file that is missing, not a zip, cut short or damaged is
    `error_type` naming the file."""
    try:
        with np.load(path, allow_pickle=False) as data:
            if not hasattr(data, "files"):
                raise error_type(f"'{path}' is not a {what} file: one array, not an npz")
            return {key: data[key] for key in data.files}
    except NPZ_ERRORS as error:
        raise error_type(f"'{path}' is not a {what} file: {type(error).__name__}: "
                         f"{excerpt(str(error))}") from None


def read_headed_npz(path: Path, members: tuple[str, ...], format_name: str, version: int,
                    error_type: type[Exception], what: str
                    ) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and checked JSON header of an npz file that must hold `members` (what data
    sets and networks are saved as); any fault is `error_type` naming the file."""
    arrays = read_npz(path, error_type, what)
    missing = [k for k in ("header", *members) if k not in arrays]
    if missing:
        raise error_type(f"'{path}': missing {missing}")
    return arrays, read_header(path, arrays["header"], format_name, version, error_type)


def read_header(path: Path, array: np.ndarray, format_name: str, version: int,
                error_type: type[Exception]) -> dict:
    """The JSON header of an npz file, checked for format and version."""
    if array.dtype.kind != "U" or array.ndim != 0:
        raise error_type(f"'{path}': header must be one JSON string, got an array of "
                         f"{array.dtype} {array.shape}")
    try:
        header = json.loads(str(array))
    except RecursionError:
        raise error_type(f"'{path}': header is nested too deeply") from None
    except ValueError as error:  # not JSON, or an integer of too many digits
        raise error_type(f"'{path}': header is not JSON ({excerpt(str(error))})") from None
    if not isinstance(header, dict):
        raise error_type(f"'{path}': header must be a JSON object, got {excerpt(header)}")
    if header.get("format") != format_name:
        raise error_type(f"'{path}': header.format is {excerpt(header.get('format'))}, "
                         f"expected {format_name!r}")
    found = header.get("version", 0)
    if not is_whole(found):
        raise error_type(f"'{path}': header.version must be an integer, got {excerpt(found)}")
    if found > version:
        raise error_type(f"'{path}': header.version {found} is newer than {version}")
    return header


def header_integer(path: Path, header: dict, key: str, minimum: int,
                   error_type: type[Exception]) -> int:
    """A required integer field of a header."""
    if key not in header:
        raise error_type(f"'{path}': header.{key} is missing")
    value = header[key]
    if not is_whole(value) or value < minimum:
        raise error_type(f"'{path}': header.{key} must be an integer of at least {minimum}, "
                         f"got {excerpt(value)}")
    return value


def write_thesis_images(dataset: Dataset, folder: str | Path, encoding: str = "one_hot"
                        ) -> list[Path]:
    """One PNG per image in the thesis's format: label row of red pixels, then the image."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if dataset.classes > dataset.image_size:
        raise DatasetFormatError(f"{dataset.classes} classes do not fit in the top row of "
                                 f"{dataset.image_size}-pixel-wide images")
    targets = dataset.targets(encoding)
    paths = []
    for index, (image, target) in enumerate(zip(dataset.images, targets, strict=True)):
        grey = np.clip(np.rint(image * 255), 0, 255).astype(np.uint8)
        picture = np.zeros((dataset.image_size + 1, dataset.image_size, 3), np.uint8)
        picture[1:] = grey[:, :, None]
        picture[0, :dataset.classes, 2] = np.clip(np.rint(target * 255), 0, 255)
        path = folder / f"{index:05d}.png"
        if not cv2.imwrite(str(path), picture):
            raise DatasetFormatError(f"cannot write '{path}'")
        paths.append(path)
    return paths


def read_thesis_images(folder: str | Path, classes: int) -> Dataset:
    """Read thesis-format PNGs; progress is the centre of the strongest red class pixel."""
    folder = Path(folder)
    paths = sorted(folder.glob("*.png"))
    if not paths:
        raise DatasetFormatError(f"no PNG images in '{folder}'")
    images, progress = [], []
    centers = class_centers(classes)
    for path in paths:
        picture = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if picture is None:
            raise DatasetFormatError(f"cannot read '{path}'")
        rows, cols = picture.shape[:2]
        if rows != cols + 1 or cols < classes:
            raise DatasetFormatError(f"'{path}' is {cols}x{rows}: a thesis image is N wide and "
                                     f"N+1 high (label row on top) with N >= {classes}")
        label_row = picture[0, :classes]
        if label_row[:, :2].any():
            raise DatasetFormatError(f"'{path}': top row is not pure red label pixels")
        red = label_row[:, 2].astype(np.float64)
        if not red.any():
            raise DatasetFormatError(f"'{path}': no red label pixel in the top row")
        images.append(picture[1:, :, 0].astype(np.float32) / 255)
        progress.append(centers[int(np.argmax(red))])
    return Dataset(np.stack(images), np.array(progress), classes, {"source": str(folder)})


def build_dataset(frames: Iterable[DepthFrame], classes: int,
                  config: PreprocessConfig | None = None,
                  volume: CaptureVolume | None = None, volume_size: float = 0.25,
                  follow_hand: bool = True,
                  on_skip: Callable[[DepthFrame, SegmentationError], None] | None = None
                  ) -> Dataset:
    """Preprocess labelled frames into a data set.

    The capture volume is the frame's own where it has one (synthetic), else the given one (the
    click), else one of `volume_size` on the nearest object (`locate_hand`); with `follow_hand`
    it then moves with the hand. Frames
    without a label or without a hand are skipped and reported to `on_skip`.
    """
    config = config or PreprocessConfig()
    images, progress = [], []
    for frame in frames:
        if frame.label is None:
            continue
        try:
            if frame.volume_center is not None:
                here = CaptureVolume(frame.volume_center, volume_size)
            else:
                here = volume or locate_hand(frame, volume_size)
            hand = preprocess(frame, here, config)
        except SegmentationError as error:
            if on_skip:
                on_skip(frame, error)
            continue
        if follow_hand and frame.volume_center is None:
            volume = follow(hand.segmentation)
        images.append(hand.image)
        progress.append(frame.label)
    if not images:
        raise DatasetFormatError("no labelled frame with a hand: the data set would be empty")
    return Dataset(np.stack(images), np.array(progress), classes,
                   {"image_size": config.image_size})
