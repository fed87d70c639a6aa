"""Perlin (gradient) noise over the rows and columns of a weight matrix (thesis 6.4.3).

Random unit gradients sit on a lattice of `seeds` x `seeds` nodes spread over the matrix; each
weight interpolates the gradients' ramps with Perlin's fade curve, so neighbouring rows and
columns get correlated values. The result is rescaled to fill the requested bounds.
"""

from __future__ import annotations

import numpy as np


def _fade(t: np.ndarray) -> np.ndarray:
    return t * t * t * (t * (t * 6 - 15) + 10)


def perlin_noise(rows: int, cols: int, seeds: int, rng: np.random.Generator) -> np.ndarray:
    """Gradient noise (rows, cols) with `seeds` lattice nodes along each axis, in [-1, 1]."""
    if seeds < 2:
        raise ValueError(f"Perlin noise needs at least 2 seed nodes per axis, got {seeds}")
    if rows < 1 or cols < 1:
        raise ValueError(f"matrix must have rows and columns, got {rows}x{cols}")
    angles = rng.uniform(0.0, 2 * np.pi, (seeds, seeds))
    gradients = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    y = (np.arange(rows) + 0.5) / rows * (seeds - 1)
    x = (np.arange(cols) + 0.5) / cols * (seeds - 1)
    y0 = np.minimum(y.astype(int), seeds - 2)
    x0 = np.minimum(x.astype(int), seeds - 2)
    fy, fx = (y - y0)[:, None], (x - x0)[None, :]

    def ramp(dy: int, dx: int) -> np.ndarray:
        g = gradients[(y0 + dy)[:, None], (x0 + dx)[None, :]]
        return g[..., 0] * (fx - dx) + g[..., 1] * (fy - dy)

    sy, sx = _fade(fy), _fade(fx)
    top = ramp(0, 0) + sx * (ramp(0, 1) - ramp(0, 0))
    bottom = ramp(1, 0) + sx * (ramp(1, 1) - ramp(1, 0))
    noise = top + sy * (bottom - top)
    peak = np.abs(noise).max()
    return noise / peak if peak > 0 else noise


def perlin_weights(rows: int, cols: int, seeds: int, low: float, high: float,
                   rng: np.random.Generator) -> np.ndarray:
    """A weight matrix of Perlin noise spanning [low, high] (min to low, max to high)."""
    noise = perlin_noise(rows, cols, seeds, rng)
    span = noise.max() - noise.min()
    unit = (noise - noise.min()) / span if span > 0 else np.full_like(noise, 0.5)
    return (low + unit * (high - low)).astype(np.float32)
