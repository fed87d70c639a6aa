"""A physics Character as JSON text, so an armature carries its own description.

The Character dataclasses are frozen plain data (numbers, strings, tuples), so the JSON is their
fields; reading rebuilds them and lets `Character` validate itself. Floats are written with
repr: a stored character simulates exactly like the one it came from.
"""

from __future__ import annotations

import json
from typing import Any

from .character import Body, Character, Geom, Joint


def _tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def _geom(data: dict[str, Any]) -> Geom:
    return Geom(**{k: _tuples(v) for k, v in data.items()})


def _joint(data: dict[str, Any] | None) -> Joint | None:
    if data is None:
        return None
    return Joint(**{k: _tuples(v) for k, v in data.items()})


def _body(data: dict[str, Any]) -> Body:
    fields = {k: _tuples(v) for k, v in data.items() if k not in ("joint", "geoms")}
    return Body(joint=_joint(data.get("joint")),
                geoms=tuple(_geom(g) for g in data.get("geoms", ())), **fields)


def _plain(value: Any) -> Any:
    if hasattr(value, "__dataclass_fields__"):
        return {name: _plain(getattr(value, name)) for name in value.__dataclass_fields__}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


def dumps(character: Character) -> str:
    return json.dumps(_plain(character), allow_nan=False)


def loads(text: str) -> Character:
    """The Character of `dumps` text; ModelError (from validation) or ValueError if wrong."""
    data = json.loads(text)
    return Character(name=data["name"], bodies=tuple(_body(b) for b in data["bodies"]),
                     source=data.get("source", "motionnet"),
                     notes=tuple(data.get("notes", ())))
