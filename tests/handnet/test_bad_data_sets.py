"""Hand data sets and networks that cannot be used: the handnet's typed error naming the file
and the field, never a zip, JSON or numpy exception (issue 15, section 6)."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from motionnet.handnet.dataset import FORMAT as DATASET_FORMAT
from motionnet.handnet.dataset import Dataset
from motionnet.handnet.errors import DatasetFormatError, ModelFormatError
from motionnet.handnet.mlp import FORMAT as MLP_FORMAT
from motionnet.handnet.mlp import TwoLayerPerceptron


def dataset_arrays() -> dict:
    header = {"format": DATASET_FORMAT, "version": 1, "count": 3, "image_size": 4,
              "classes": 5, "meta": {}}
    return {"header": header, "images": np.full((3, 4, 4), 0.5, np.float32),
            "progress": np.array([0.1, 0.5, 0.9])}


def network_arrays() -> dict:
    header = {"format": MLP_FORMAT, "version": 1, "inputs": 4, "hidden": 3, "outputs": 2,
              "activation": "logistic", "meta": {}}
    return {"header": header, "w_hidden": np.zeros((3, 5), np.float32),
            "w_output": np.zeros((2, 4), np.float32)}


def write(path: Path, arrays: dict) -> Path:
    arrays = dict(arrays)
    if not isinstance(arrays.get("header"), np.ndarray):
        arrays["header"] = np.array(json.dumps(arrays["header"]))
    np.savez(path, **arrays)
    return path


def header_change(arrays: dict, **change) -> dict:
    return arrays | {"header": arrays["header"] | change}


KINDS = {"dataset": (Dataset.load, DatasetFormatError, dataset_arrays),
         "network": (TwoLayerPerceptron.load, ModelFormatError, network_arrays)}


def test_the_valid_files_load(tmp_path) -> None:
    assert len(Dataset.load(write(tmp_path / "d.npz", dataset_arrays()))) == 3
    assert TwoLayerPerceptron.load(write(tmp_path / "n.npz", network_arrays())).hidden == 3


@pytest.mark.parametrize("kind", sorted(KINDS))
@pytest.mark.parametrize(("name", "content", "message"), [
    ("empty", b"", "is not a"),  # EOFError inside numpy
    ("bad zip", b"PK\x03\x04" + b"\x00" * 100, "BadZipFile"),
    ("text", b"hello, not an npz", "is not a"),
])
def test_a_file_that_is_not_an_npz_is_a_typed_error(tmp_path, kind, name, content,
                                                    message) -> None:
    load, error_type, _ = KINDS[kind]
    path = tmp_path / "file.npz"
    path.write_bytes(content)
    with pytest.raises(error_type, match=message) as error:
        load(path)
    assert str(path) in str(error.value)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_a_cut_or_corrupted_npz_is_a_typed_error(tmp_path, kind) -> None:
    load, error_type, arrays = KINDS[kind]
    whole = write(tmp_path / "whole.npz", arrays()).read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(error_type, match="cut.npz"):
        load(cut)
    buffer = io.BytesIO()  # a compressed member whose deflate stream is damaged
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for key, value in arrays().items():
            value = np.array(json.dumps(value)) if isinstance(value, dict) else value
            member = io.BytesIO()
            np.lib.format.write_array(member, np.asarray(value))
            archive.writestr(f"{key}.npy", member.getvalue())
    raw = bytearray(buffer.getvalue())
    raw[60:80] = b"\xff" * 20
    damaged = tmp_path / "damaged.npz"
    damaged.write_bytes(bytes(raw))
    with pytest.raises(error_type, match="damaged.npz"):
        load(damaged)


@pytest.mark.parametrize("kind", sorted(KINDS))
@pytest.mark.parametrize(("header", "message"), [
    ([1, 2], "header must be a JSON object"),  # AttributeError before
    ("just text", "header must be a JSON object"),
    ({"format": "x"}, "header.format is 'x'"),
    ("VERSION", "header.version must be an integer, got 'one'"),  # TypeError before
])
def test_a_header_of_the_wrong_shape_names_the_field(tmp_path, kind, header, message) -> None:
    load, error_type, arrays = KINDS[kind]
    data = arrays()
    if header == "VERSION":
        header = data["header"] | {"version": "one"}
    with pytest.raises(error_type, match=message) as error:
        load(write(tmp_path / "f.npz", data | {"header": header}))
    assert "f.npz" in str(error.value)


@pytest.mark.parametrize(("kind", "field"), [
    ("dataset", "count"), ("dataset", "image_size"), ("dataset", "classes"),
    ("network", "inputs"), ("network", "hidden"), ("network", "outputs")])
def test_a_missing_or_mistyped_size_names_the_header_field(tmp_path, kind, field) -> None:
    load, error_type, arrays = KINDS[kind]
    data = arrays()
    del data["header"][field]  # KeyError before
    with pytest.raises(error_type, match=f"header.{field} is missing"):
        load(write(tmp_path / "f.npz", data))
    for bad in ("3", 2.5, True, None):  # ValueError/TypeError or silently int() before
        with pytest.raises(error_type, match=f"header.{field} must be an integer"):
            load(write(tmp_path / "f.npz", header_change(arrays(), **{field: bad})))


@pytest.mark.parametrize(("field", "value", "message"), [
    ("images", np.array([[["a"] * 4] * 4] * 3), "images must be numbers"),  # ValueError
    ("progress", np.array(["x", "y", "z"]), "progress must be numbers"),
    ("progress", np.array([0.1, np.nan, 0.9]), "progress of image 1 is not finite"),
    ("images", np.where(np.arange(48).reshape(3, 4, 4) == 40, np.nan, 0.5),
     "images of image 2 is not finite"),
])
def test_bad_arrays_of_a_data_set_name_the_file_and_field(tmp_path, field, value,
                                                         message) -> None:
    with pytest.raises(DatasetFormatError, match=message) as error:
        Dataset.load(write(tmp_path / "d.npz", dataset_arrays() | {field: value}))
    assert "d.npz" in str(error.value)


def test_nan_progress_is_refused_before_it_reaches_the_labels() -> None:
    """Before: accepted, then IndexError in labels.one_hot during training."""
    with pytest.raises(DatasetFormatError, match="progress of image 0 is not finite"):
        Dataset(np.zeros((2, 4, 4)), [np.nan, 0.5], 5)


def test_a_meta_that_is_not_an_object_names_the_field(tmp_path) -> None:
    for kind in sorted(KINDS):
        load, error_type, arrays = KINDS[kind]
        with pytest.raises(error_type, match="header.meta must be an object"):
            load(write(tmp_path / "f.npz", header_change(arrays(), meta=[1])))


@pytest.mark.parametrize(("field", "value", "message"), [
    ("w_hidden", np.array([["a"] * 5] * 3), "w_hidden must be numbers"),
    ("w_output", np.full((2, 4), np.nan, np.float32), "w_output has 8 weights that are not"),
])
def test_bad_weights_name_the_file_and_field(tmp_path, field, value, message) -> None:
    with pytest.raises(ModelFormatError, match=message) as error:
        TwoLayerPerceptron.load(write(tmp_path / "n.npz", network_arrays() | {field: value}))
    assert "n.npz" in str(error.value)
