"""A trained hand-gesture model: the network with the preprocessing and features it was
trained with, saved in one file so live use rebuilds exactly the same pipeline."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .errors import ModelFormatError, ModelShapeError
from .features import Features
from .labels import decode_progress
from .mlp import TwoLayerPerceptron
from .preprocess import PreprocessConfig


@dataclass
class GestureModel:
    """Network + features + label classes + preprocessing: image in, progress out."""

    network: TwoLayerPerceptron
    features: Features = field(default_factory=Features)
    classes: int = 7
    preprocess: PreprocessConfig = field(default_factory=PreprocessConfig)
    target_encoding: str = "one_hot"

    def __post_init__(self) -> None:
        if self.network.inputs != self.features.size:
            raise ModelShapeError(f"network takes {self.network.inputs} inputs but "
                                  f"{self.features.kind} features of {self.features.image_size}"
                                  f"-pixel images have {self.features.size}")
        if self.network.outputs != self.classes:
            raise ModelShapeError(f"network has {self.network.outputs} outputs for "
                                  f"{self.classes} classes")
        if self.features.image_size != self.preprocess.image_size:
            raise ModelShapeError(f"features expect {self.features.image_size}-pixel images, "
                                  f"preprocessing makes {self.preprocess.image_size}")

    def outputs(self, images: np.ndarray) -> np.ndarray:
        """Network outputs (..., classes) for hand images (N, N) or (n, N, N)."""
        return self.network.predict(self.features(images))

    def progress(self, images: np.ndarray) -> np.ndarray | float:
        """Predicted progress 0..1 between the two extreme postures."""
        return decode_progress(self.outputs(images))

    def save(self, path: str | Path) -> Path:
        self.network.meta = {"features": self.features.to_dict(), "classes": self.classes,
                             "preprocess": asdict(self.preprocess),
                             "target_encoding": self.target_encoding}
        return self.network.save(path)

    @classmethod
    def load(cls, path: str | Path) -> GestureModel:
        network = TwoLayerPerceptron.load(path)
        meta = network.meta
        try:
            features = Features.from_dict(meta["features"])
            preprocess = PreprocessConfig(**meta["preprocess"])
            classes = int(meta["classes"])
        except (KeyError, TypeError, ValueError) as error:
            raise ModelFormatError(f"'{path}': not a gesture model ({error!r} in its "
                                   f"header's meta)") from None
        return cls(network, features, classes, preprocess,
                   str(meta.get("target_encoding", "one_hot")))
