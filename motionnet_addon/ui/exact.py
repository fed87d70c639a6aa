"""Float properties stored in double precision.

Blender's FloatProperty holds a C float, so 0.1 typed into a node would come back as
0.10000000149011612 and a controller would not survive tree -> JSON -> tree. These helpers
declare the RNA property (what the UI draws and the user edits) with a getter and setter onto a
custom ID property, which Blender stores as a double; conversion code reads and writes that ID
property directly (`get_float`, `set_float`), so numbers pass through Blender bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import bpy

PREFIX = "mn_"


def key(name: str) -> str:
    """The ID property that holds the exact value of RNA property `name`."""
    return PREFIX + name


def get_float(owner: bpy.types.bpy_struct, name: str, default: float) -> float:
    return float(owner.get(key(name), default))


def set_float(owner: bpy.types.bpy_struct, name: str, value: float) -> None:
    owner[key(name)] = float(value)


def get_vector(owner: bpy.types.bpy_struct, name: str,
               default: Sequence[float]) -> tuple[float, float, float]:
    # three numbers: the storage of a size-3 vector property and its 3-vector default
    value = owner.get(key(name))
    if value is None:
        return cast(tuple[float, float, float], tuple(float(v) for v in default))
    return cast(tuple[float, float, float], tuple(float(v) for v in value))


def set_vector(owner: bpy.types.bpy_struct, name: str, value: Sequence[float]) -> None:
    owner[key(name)] = [float(v) for v in value]


def float_property(storage: str, default: float = 0.0, **options: Any) -> bpy.props.FloatProperty:
    """A FloatProperty whose value lives, in double precision, in the ID property
    `mn_<storage>` (`storage` is usually the RNA name)."""

    def getter(self: bpy.types.bpy_struct) -> float:
        return get_float(self, storage, default)

    def setter(self: bpy.types.bpy_struct, value: float) -> None:
        set_float(self, storage, value)

    return bpy.props.FloatProperty(get=getter, set=setter, default=default, **options)


def vector_property(storage: str, default: Sequence[float] = (0.0, 0.0, 0.0),
                    **options: Any) -> bpy.props.FloatVectorProperty:
    """A 3-vector FloatVectorProperty stored as a double array in `mn_<storage>`."""

    def getter(self: bpy.types.bpy_struct) -> tuple[float, float, float]:
        return get_vector(self, storage, default)

    def setter(self: bpy.types.bpy_struct, value: Sequence[float]) -> None:
        set_vector(self, storage, value)

    return bpy.props.FloatVectorProperty(get=getter, set=setter, size=3,
                                         default=tuple(default), **options)
