"""Radial basis interpolation of successful examples: objective -> parameters (numpy only).

The thesis interpolates the k closest successes to get a start point for the next round, and
the final archive the same way to give parameters for any objective in real time.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ...node_tree.atomic_file import atomic_write_text
from ...node_tree.errors import FormatError

if TYPE_CHECKING:
    from ...node_tree.graph import Graph


def _kernel(r: np.ndarray, kind: str, scale: float) -> np.ndarray:
    if kind == "gaussian":
        return np.exp(-(r / scale) ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):  # thin plate: r^2 log r, 0 at r = 0
        return np.where(r > 0, r * r * np.log(np.maximum(r, 1e-300)), 0.0)


def interpolate(objectives: ArrayLike, parameters: ArrayLike, query: ArrayLike, k: int,
                kernel: str = "gaussian", widths: ArrayLike | None = None,
                smoothing: float = 0.0) -> np.ndarray:
    """Parameters for `query` from the k nearest (objective, parameters) examples.

    Objectives are compared after dividing by `widths` (the objective range), so distance and
    height weigh alike. A linear polynomial term keeps the interpolant sensible between and
    beyond the examples; a small ridge keeps duplicate examples from making it singular.
    `smoothing` adds to that ridge: a physical outcome is noisy (two nearly equal objectives
    can come from rather different parameters), and an exact interpolant through such pairs
    swings far outside them; with smoothing the fit tends to the linear trend of the k.
    """
    x = np.atleast_2d(np.asarray(objectives, dtype=float))
    y = np.atleast_2d(np.asarray(parameters, dtype=float))
    q = np.atleast_1d(np.asarray(query, dtype=float))
    if x.shape[0] == 1 and x.shape[1] != q.size:
        x = x.T
    if len(x) == 0:
        raise ValueError("no examples to interpolate")
    widths = np.ones(q.size) if widths is None else np.asarray(widths, dtype=float)
    x, q = x / widths, q / widths
    distances = np.linalg.norm(x - q, axis=1)
    nearest = np.argsort(distances, kind="stable")[:max(1, k)]
    x, y = x[nearest], y[nearest]
    n, dim = x.shape
    if n == 1:
        return y[0].copy()
    pairwise = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
    spacing = np.where(pairwise > 0, pairwise, np.inf).min(axis=1)
    scale = float(np.mean(spacing[np.isfinite(spacing)])) if np.isfinite(spacing).any() else 1.0
    scale = max(scale, 1e-9) * 2.0
    phi = _kernel(pairwise, kernel, scale) + (1e-8 + smoothing) * np.eye(n)
    poly = np.hstack([np.ones((n, 1)), x]) if n > dim + 1 else np.ones((n, 1))
    m = poly.shape[1]
    system = np.block([[phi, poly], [poly.T, np.zeros((m, m))]])
    rhs = np.vstack([y, np.zeros((m, y.shape[1]))])
    weights = np.linalg.lstsq(system, rhs, rcond=None)[0]
    row = np.concatenate([_kernel(np.linalg.norm(x - q, axis=1), kernel, scale),
                          np.concatenate([[1.0], q])[:m]])
    return row @ weights


@dataclass(frozen=True)
class ParameterisedController:
    """A controller plus its successful examples: `parameters_for(objective)` in real time."""

    controller: dict
    parameters: tuple[dict, ...]
    objective_names: tuple[str, ...]
    objective_range: tuple[tuple[float, float], ...]
    examples: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]
    k: int
    kernel: str = "gaussian"
    smoothing: float = 0.0

    def parameters_for(self, objective: ArrayLike) -> np.ndarray:
        """The interpolated parameter vector for an objective, clipped to the limits."""
        objective = np.atleast_1d(np.asarray(objective, dtype=float))
        if objective.size != len(self.objective_names):
            raise ValueError(f"expected {len(self.objective_names)} objective values "
                             f"({', '.join(self.objective_names)}), got {objective.size}")
        if not self.examples:
            raise ValueError("the archive holds no successful examples")
        widths = [high - low for low, high in self.objective_range]
        vector = interpolate([e[0] for e in self.examples], [e[1] for e in self.examples],
                             objective, self.k, self.kernel, widths, self.smoothing)
        low = [p.get("limit_low", -np.inf) for p in self.parameters]
        high = [p.get("limit_high", np.inf) for p in self.parameters]
        return np.clip(vector, low, high)

    def graph_for(self, objective: ArrayLike) -> Graph:
        """The controller graph with the interpolated parameters written in."""
        from ...node_tree.json_format import graph_from_dict
        from ...node_tree.network import graph_with_parameters

        return graph_with_parameters(graph_from_dict(self.controller),
                                     self.parameters_for(objective))

    def to_dict(self) -> dict:
        return {"format": "motionnet-parameterised-controller", "version": 1,
                "controller": self.controller, "parameters": list(self.parameters),
                "objective": {"names": list(self.objective_names),
                              "range": [list(r) for r in self.objective_range]},
                "interpolation": {"k": self.k, "kernel": self.kernel,
                                  "smoothing": self.smoothing},
                "examples": [{"objective": list(o), "parameters": list(p)}
                             for o, p in self.examples]}

    def save(self, path: str | Path) -> None:
        """Write the export whole or not at all; no temporary file is left behind."""
        atomic_write_text(path, json.dumps(self.to_dict(), indent=1, default=_finite))

    @classmethod
    def from_dict(cls, data: dict) -> ParameterisedController:
        try:
            if data.get("format") != "motionnet-parameterised-controller":
                raise FormatError("$.format", "not a MotionNet parameterised controller")
            examples = tuple((tuple(float(v) for v in e["objective"]),
                              tuple(float(v) for v in e["parameters"]))
                             for e in data["examples"])
            return cls(controller=data["controller"],
                       parameters=tuple(data["parameters"]),
                       objective_names=tuple(data["objective"]["names"]),
                       objective_range=tuple(tuple(r) for r in data["objective"]["range"]),
                       examples=examples, k=int(data["interpolation"]["k"]),
                       kernel=data["interpolation"]["kernel"],
                       smoothing=float(data["interpolation"].get("smoothing", 0.0)))
        except (KeyError, TypeError, ValueError, AttributeError) as error:
            if isinstance(error, FormatError):
                raise
            raise FormatError("$", f"malformed parameterised controller: {error!r}") from None

    @classmethod
    def load(cls, path: str | Path) -> ParameterisedController:
        return cls.from_dict(json.loads(Path(path).read_text()))


def _finite(value: object) -> object:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot write {type(value).__name__}")
