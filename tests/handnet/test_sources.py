"""Depth sources: recorded PNG folders, OpenCV VideoCapture (no camera here: the failure paths,
and the success path through OpenCV's image-sequence backend), frame conversion."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from motionnet.handnet.camera import DepthFrame, Intrinsics
from motionnet.handnet.errors import CameraUnavailableError, DepthFormatError, DepthSourceError
from motionnet.handnet.sources import (
    SR305_UNIT_M,
    PngFolderSource,
    Recorder,
    VideoCaptureSource,
    depth_from_capture,
    write_camera_file,
    write_depth_png,
)

SMALL = Intrinsics(100.0, 100.0, 31.5, 23.5, 64, 48)


def ramp_frame(offset: float = 0.0) -> DepthFrame:
    depth = np.linspace(0.3, 1.2, 64 * 48, dtype=np.float32).reshape(48, 64) + offset
    depth[5:9, 7:11] = 0.0  # a hole
    return DepthFrame(depth, SMALL)


def test_sr305_folder_reads_16_bit_frames_in_natural_order(sr305_dir) -> None:
    folder = sr305_dir / "20210326-230536"
    source = PngFolderSource.sr305(folder)
    names = [path.stem for path in source.files]
    assert names == ["30", "50", "70", "90", "110", "130", "150", "170"]
    frame = source.read()
    raw = cv2.imread(str(folder / "30.png"), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16 and frame.depth.shape == (480, 640)
    assert np.allclose(frame.depth, raw * SR305_UNIT_M)
    frames = [frame, *source]
    assert len(frames) == 8 and source.read() is None
    # the readme: maximum depth 150 cm; with a 1 mm unit this scene would reach 9 m
    assert max(float(f.depth.max()) for f in frames) <= 1.5


def test_recording_round_trip_with_camera_file(tmp_path) -> None:
    frames = [ramp_frame(0.0), ramp_frame(0.05)]
    for i, frame in enumerate(frames):
        write_depth_png(tmp_path / f"{i}.png", frame, 0.125e-3)
    write_camera_file(tmp_path, 0.125e-3, SMALL)
    source = PngFolderSource(tmp_path, labels={"1.png": 0.75})
    assert source.intrinsics == SMALL and source.unit_m == 0.125e-3
    first, second = source.read(), source.read()
    assert np.abs(first.depth - frames[0].depth).max() <= 0.0625e-3 + 1e-7
    assert first.depth[6, 8] == 0.0 and first.label is None and second.label == 0.75


def test_png_folder_errors_name_the_problem(tmp_path) -> None:
    with pytest.raises(DepthSourceError, match="does not exist"):
        PngFolderSource(tmp_path / "missing", 1e-3, SMALL)
    write_depth_png(tmp_path / "0.png", ramp_frame(), 1e-3)
    with pytest.raises(DepthSourceError, match="camera.json"):
        PngFolderSource(tmp_path)
    cv2.imwrite(str(tmp_path / "1.png"), np.zeros((48, 64, 3), np.uint8))
    source = PngFolderSource(tmp_path, 1e-3, SMALL)
    source.read()
    with pytest.raises(DepthFormatError, match="not a 16-bit"):
        source.read()


def test_no_camera_fails_with_a_typed_error_naming_the_backends() -> None:
    with pytest.raises(CameraUnavailableError) as caught:
        VideoCaptureSource(9, SMALL, 1e-3)
    message = str(caught.value)
    for backend in ("obsensor", "openni2", "v4l2"):
        assert backend in message
    assert "OpenNI2" in message  # says why Kinect/Xtion cannot work with this build


def test_video_capture_reads_raw_16_bit_image_sequences(tmp_path) -> None:
    frames = [ramp_frame(0.0), ramp_frame(0.1), ramp_frame(0.2)]
    for i, frame in enumerate(frames):
        write_depth_png(tmp_path / f"{i:03d}.png", frame, 1e-3)
    with VideoCaptureSource(str(tmp_path / "%03d.png"), SMALL, 1e-3) as source:
        assert source.backend == "images"
        read = list(source)
    assert len(read) == 3
    for got, want in zip(read, frames, strict=True):
        assert np.abs(got.depth - want.depth).max() <= 0.5e-3 + 1e-6


def test_video_capture_rejects_8_bit_colour_streams(tmp_path) -> None:
    for i in range(2):
        cv2.imwrite(str(tmp_path / f"{i:03d}.png"), np.full((48, 64, 3), 100, np.uint8))
    with pytest.raises(DepthFormatError, match="not raw 16-bit depth"):
        VideoCaptureSource(str(tmp_path / "%03d.png"), SMALL, 1e-3)


def test_raw_v4l2_buffer_is_reinterpreted_as_little_endian_depth() -> None:
    depth = np.arange(48 * 64, dtype=np.uint16).reshape(48, 64) * 7
    buffer = np.frombuffer(depth.astype("<u2").tobytes(), np.uint8).reshape(1, -1)
    assert np.array_equal(depth_from_capture(buffer, 64, 48), depth)
    with pytest.raises(DepthFormatError):
        depth_from_capture(np.zeros((48, 64, 3), np.uint8), 64, 48)
    with pytest.raises(DepthFormatError):
        depth_from_capture(None, 64, 48)


def test_frame_must_match_its_intrinsics() -> None:
    with pytest.raises(ValueError, match="intrinsics"):
        DepthFrame(np.zeros((10, 10)), SMALL)


def test_recorder_writes_a_folder_that_reads_back_with_labels(tmp_path) -> None:
    recorder = Recorder(tmp_path / "take", 1e-3, SMALL)
    recorder.add(ramp_frame(), 0.25)
    labelled = ramp_frame(0.1)
    labelled.label = 0.75
    recorder.add(labelled)
    recorder.add(ramp_frame(0.2))  # no label
    again = Recorder(tmp_path / "take", 1e-3, SMALL)  # continues the numbering
    assert again.next_index == 3
    frames = list(PngFolderSource(tmp_path / "take"))
    assert [f.label for f in frames] == [0.25, 0.75, None]
    with pytest.raises(DepthSourceError, match="recording"):
        recorder.add(DepthFrame(np.zeros((10, 10)), Intrinsics(10, 10, 4.5, 4.5, 10, 10)))
