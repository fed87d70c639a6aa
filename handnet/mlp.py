"""The two-layer perceptron of thesis 6.4: inputs -> hidden -> outputs, logistic units.

Weights include a bias column (the last). Saved as npz with a JSON header; loading checks every
shape against the header and the caller's expectations, so a network for other images or
another number of classes fails with ModelShapeError instead of producing nonsense.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..node_tree.atomic_file import atomic_writer
from ..node_tree.text import excerpt
from .dataset import header_integer, read_headed_npz
from .errors import ModelFormatError, ModelShapeError
from .perlin import perlin_weights

FORMAT = "motionnet.handnet.mlp"
VERSION = 1
INITS = ("uniform", "perlin")


def sigmoid(x: np.ndarray) -> np.ndarray:
    """The logistic function, without overflow warnings for large |x|."""
    return 0.5 * (1.0 + np.tanh(0.5 * x))


class TwoLayerPerceptron:
    """A hidden layer and an output layer of logistic units; `meta` travels with the file."""

    def __init__(self, w_hidden: np.ndarray, w_output: np.ndarray, meta: dict | None = None
                 ) -> None:
        w_hidden = np.asarray(w_hidden, dtype=np.float32)
        w_output = np.asarray(w_output, dtype=np.float32)
        if w_hidden.ndim != 2 or w_output.ndim != 2 or w_output.shape[1] != w_hidden.shape[0] + 1:
            raise ModelShapeError(f"weights {w_hidden.shape} and {w_output.shape} do not form a "
                                  f"network: need (hidden, inputs+1) and (outputs, hidden+1)")
        self.w_hidden = w_hidden
        self.w_output = w_output
        self.meta = dict(meta or {})

    @classmethod
    def create(cls, inputs: int, hidden: int, outputs: int, init: str = "uniform",
               bounds: tuple[float, float] = (-0.05, 0.05), perlin_seeds: int = 10,
               seed: int = 0, meta: dict | None = None) -> TwoLayerPerceptron:
        """A new network with weights drawn uniformly within bounds or as Perlin noise."""
        if min(inputs, hidden, outputs) < 1:
            raise ValueError(f"layer sizes must be positive, got {inputs}, {hidden}, {outputs}")
        low, high = bounds
        if not low < high:
            raise ValueError(f"init bounds must be (low, high) with low < high, got {bounds}")
        rng = np.random.default_rng(seed)
        shapes = ((hidden, inputs + 1), (outputs, hidden + 1))
        if init == "uniform":
            weights = [rng.uniform(low, high, shape).astype(np.float32) for shape in shapes]
        elif init == "perlin":
            weights = [perlin_weights(*shape, perlin_seeds, low, high, rng) for shape in shapes]
        else:
            raise ValueError(f"init must be one of {INITS}, got {init!r}")
        w_hidden, w_output = weights
        return cls(w_hidden, w_output, meta)

    @property
    def inputs(self) -> int:
        return self.w_hidden.shape[1] - 1

    @property
    def hidden(self) -> int:
        return self.w_hidden.shape[0]

    @property
    def outputs(self) -> int:
        return self.w_output.shape[0]

    def copy(self) -> TwoLayerPerceptron:
        return TwoLayerPerceptron(self.w_hidden.copy(), self.w_output.copy(), self.meta)

    def forward(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hidden activations and outputs for inputs (n, inputs) or (inputs,)."""
        x = np.asarray(x, dtype=np.float32)
        if x.shape[-1] != self.inputs:
            raise ModelShapeError(f"network takes {self.inputs} inputs, got {x.shape[-1]}")
        wh, wo = self.w_hidden, self.w_output
        hidden = sigmoid(x @ wh[:, :-1].T + wh[:, -1])
        return hidden, sigmoid(hidden @ wo[:, :-1].T + wo[:, -1])

    def predict(self, x: np.ndarray) -> np.ndarray:
        return self.forward(x)[1]

    def save(self, path: str | Path) -> Path:
        """Write weights and a JSON header (sizes, activation, meta) to one npz file."""
        path = Path(path)
        header = {"format": FORMAT, "version": VERSION, "inputs": self.inputs,
                  "hidden": self.hidden, "outputs": self.outputs, "activation": "logistic",
                  "meta": self.meta}
        with atomic_writer(path, "wb") as handle:  # a failed or killed save keeps the old file
            np.savez(handle, w_hidden=self.w_hidden, w_output=self.w_output,
                     header=np.array(json.dumps(header)))
        return path

    @classmethod
    def load(cls, path: str | Path, inputs: int | None = None, outputs: int | None = None
             ) -> TwoLayerPerceptron:
        """Read a file written by `save`, checking shapes against the header and the caller."""
        path = Path(path)
        arrays, header = read_headed_npz(path, ("w_hidden", "w_output"), FORMAT, VERSION,
                                         ModelFormatError, "network")
        if header.get("activation") != "logistic":
            raise ModelFormatError(f"'{path}': header.activation "
                                   f"{excerpt(header.get('activation'))} is not 'logistic'")
        if not isinstance(header.get("meta", {}), dict):
            raise ModelFormatError(f"'{path}': header.meta must be an object, got "
                                   f"{excerpt(header['meta'])}")
        sizes = {k: header_integer(path, header, k, 1, ModelFormatError)
                 for k in ("inputs", "hidden", "outputs")}
        for name in ("w_hidden", "w_output"):
            weights = arrays[name]
            if weights.dtype.kind not in "biuf":
                raise ModelFormatError(f"'{path}': {name} must be numbers, got an array of "
                                       f"{weights.dtype}")
            with np.errstate(over="ignore", invalid="ignore"):
                # the network computes in float32: a weight past its range is inf there
                finite = np.isfinite(np.asarray(weights, dtype=np.float64)) & \
                    np.isfinite(weights.astype(np.float32))
            if not finite.all():  # one NaN weight makes every output NaN
                raise ModelFormatError(f"'{path}': {name} has "
                                       f"{int(np.count_nonzero(~finite))} "
                                       f"weights that are not finite as float32 numbers")
        expected = {"w_hidden": (sizes["hidden"], sizes["inputs"] + 1),
                    "w_output": (sizes["outputs"], sizes["hidden"] + 1)}
        for name, shape in expected.items():
            if arrays[name].shape != shape:
                raise ModelShapeError(f"'{path}': {name} is {arrays[name].shape}, the header's "
                                      f"sizes {sizes} need {shape}")
        for name, want in (("inputs", inputs), ("outputs", outputs)):
            if want is not None and sizes[name] != want:
                raise ModelShapeError(f"'{path}': network has {sizes[name]} {name}, expected "
                                      f"{want}")
        return cls(arrays["w_hidden"], arrays["w_output"], header.get("meta", {}))
