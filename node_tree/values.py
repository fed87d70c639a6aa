"""The values that flow along links: scalars, 3-vectors and steps.

- scalar: a Python float.
- vector: a tuple of three floats (x, y, z).
- step: a `Step` (level 0 or 1 with the interval [start, end) over which it holds); wherever a
  number is expected a step counts as its level, so a step can be added or multiplied.

Operations broadcast a scalar over a vector's components; two vectors combine per component.
"""

from __future__ import annotations

import math
from typing import NamedTuple

Vector = tuple[float, float, float]
ZERO_VECTOR: Vector = (0.0, 0.0, 0.0)


class Step(NamedTuple):
    """A step function's value at a time: its level and the interval it holds over."""

    level: float  # 0.0 or 1.0
    start: float = -math.inf
    end: float = math.inf

    @property
    def high(self) -> bool:
        return self.level > 0.5


Value = float | Vector | Step


def numeric(value: Value) -> float | Vector:
    """A step as its level; scalars and vectors unchanged."""
    return value.level if isinstance(value, Step) else value


def is_vector(value: Value) -> bool:
    return isinstance(value, tuple) and not isinstance(value, Step)


def zero_like(value: Value | None) -> float | Vector:
    return ZERO_VECTOR if value is not None and is_vector(value) else 0.0


def add(values: list[Value]) -> float | Vector:
    """Sum; a scalar is added to every component of a vector."""
    total_scalar = 0.0
    vector = None
    for value in values:
        value = numeric(value)
        if isinstance(value, tuple):
            vector = value if vector is None else (
                vector[0] + value[0], vector[1] + value[1], vector[2] + value[2])
        else:
            total_scalar += value
    if vector is None:
        return total_scalar
    return (vector[0] + total_scalar, vector[1] + total_scalar, vector[2] + total_scalar)


def multiply(values: list[Value]) -> float | Vector:
    """Product; a scalar scales every component, two vectors multiply per component."""
    product_scalar = 1.0
    vector = None
    for value in values:
        value = numeric(value)
        if isinstance(value, tuple):
            vector = value if vector is None else (
                vector[0] * value[0], vector[1] * value[1], vector[2] * value[2])
        else:
            product_scalar *= value
    if vector is None:
        return product_scalar
    return (vector[0] * product_scalar, vector[1] * product_scalar, vector[2] * product_scalar)


def scale(value: Value, factor: float | Vector) -> float | Vector:
    """`value` times `factor` per component (mirroring a target: factor -1 or (1, -1, 1))."""
    value = numeric(value)
    if isinstance(factor, tuple):
        if isinstance(value, tuple):
            return (value[0] * factor[0], value[1] * factor[1], value[2] * factor[2])
        return value * factor[0]
    if isinstance(value, tuple):
        return (value[0] * factor, value[1] * factor, value[2] * factor)
    return value * factor


def is_finite(value: Value) -> bool:
    value = numeric(value)
    if isinstance(value, tuple):
        return all(math.isfinite(v) for v in value)
    return math.isfinite(value)
