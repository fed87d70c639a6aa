"""The JSON Schema (draft 2020-12) of the controller format, generated from the declarations.

Why generated: node kinds are declared once (`kinds.KINDS`), so the shipped schema file
(`node_tree/schema/controller.schema.json`) is this module's output, checked by a test and by
`python -m motionnet.node_tree.json_format --check-schema`, and can never fall behind the reader.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..channels import COMPONENTS, CONTROL_CHANNELS
from ..kinds import KINDS, SOCKET_KINDS, PropertyDecl
from ..spline import AUTO_SMOOTHINGS, EXTRAPOLATIONS
from .fields import LABEL_SIZES, LAYOUT_OPTIONAL, LINK_OPTIONAL, NODE_OPTIONAL
from .migration import SCHEMA_VERSION
from .properties import PROPERTY_TYPES, rated_steps
from .splines import (
    CYCLES_FIELDS,
    FRAME_RATE,
    FRAME_RATE_DOC,
    KEYFRAME_FIELDS,
    SPLINE_OPTIONAL,
    Field,
)

SCHEMA_PATH = Path(__file__).resolve().parent.parent / "schema" / "controller.schema.json"
SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def _object_schema(properties: dict, description: str = "") -> dict:
    """An object with exactly `properties`, all required (files are explicit)."""
    schema: dict[str, object] = {"type": "object"}
    if description:
        schema["description"] = description
    schema.update({"required": list(properties), "additionalProperties": False,
                   "properties": properties})
    return schema


def _optional(schema: dict, names: tuple[str, ...]) -> dict:
    """The object schema with `names` (layout, frame rates) no longer required."""
    schema["required"] = [name for name in schema["required"] if name not in names]
    return schema


def _pair_schema(first: dict, second: dict) -> dict:
    """A two-item array: [first, second]."""
    return {"type": "array", "prefixItems": [first, second], "items": False,
            "minItems": 2, "maxItems": 2}


def _frame_rate_schema() -> dict:
    """Frames per second: a positive number."""
    return {"type": "number", "exclusiveMinimum": 0, "description": FRAME_RATE_DOC}


def _record_schema(fields: tuple[Field, ...]) -> dict:
    """The object schema of a spline dataclass, from its field table."""
    properties: dict[str, object] = {}
    for spec in fields:
        if spec.form == "number":
            properties[spec.name] = {"type": "number"}
        elif spec.form == "count":
            properties[spec.name] = {"type": "integer", "minimum": 0}
        elif spec.form == "pair":
            properties[spec.name] = {"$ref": "#/$defs/pair"}
        else:
            properties[spec.name] = {"enum": list(spec.choices)}
    return _object_schema(properties)




def _property_schema(decl: PropertyDecl) -> dict:
    """A declared property's schema, with its doc as the description."""
    schema = dict(PROPERTY_TYPES[decl.type].schema(decl))
    if decl.doc:
        schema["description"] = decl.doc
    return schema


def controller_schema() -> dict:
    """The JSON Schema (draft 2020-12) of the current format, from the declarations in kinds.

    It checks structure and per-kind properties; what needs the whole graph (links to
    existing sockets, no cycles, channels that fit) is checked by reading the file.
    """
    defs: dict[str, dict] = {
        "vector": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
        "number_or_vector": {"oneOf": [{"type": "number"}, {"$ref": "#/$defs/vector"}]},
        "pair": _pair_schema({"type": "number"}, {"type": "number"}),
        "keyframe": _record_schema(KEYFRAME_FIELDS),
        "cycles": _record_schema(CYCLES_FIELDS),
        "spline": _optional(_object_schema({
            "keyframes": {"type": "array", "items": {"$ref": "#/$defs/keyframe"},
                          "minItems": 1},
            "extrapolation": {"enum": list(EXTRAPOLATIONS)},
            "cycles": {"oneOf": [{"type": "null"}, {"$ref": "#/$defs/cycles"}]},
            "auto_smoothing": {"enum": list(AUTO_SMOOTHINGS)},
            FRAME_RATE: _frame_rate_schema(),
        }, "Blender F-curve semantics; `cycles` is the Cycles modifier or null; `frame_rate` "
           "(optional) the unit its keys are evaluated in."), SPLINE_OPTIONAL),
        "samples": {"oneOf": [
            {"type": "array", "items": {"type": "number"}, "minItems": 1},
            {"type": "array", "items": {"$ref": "#/$defs/vector"}, "minItems": 1},
        ]},
        "steps": {"type": "array", "minItems": 1,
                  "items": _pair_schema({"type": "number"}, {"enum": [0, 1]}),
                  "description": "[time, level] keys, times increasing"},
        "target": _object_schema({
            "channel": {"enum": list(CONTROL_CHANNELS)},
            "target": {"type": ["string", "null"]},
            "component": {"enum": [*COMPONENTS, None]},
            "scale": {"$ref": "#/$defs/number_or_vector"},
        }, "A control channel the value drives; target names the joint or body."),
        "interface": {"type": "array",
                      "items": _pair_schema({"type": "string", "minLength": 1},
                                            {"enum": list(SOCKET_KINDS)})},
        "endpoint": _pair_schema({"type": "string", "minLength": 1},
                                 {"type": "string", "minLength": 1}),
        "link": _optional(_object_schema(
            {"from": {"$ref": "#/$defs/endpoint"}, "to": {"$ref": "#/$defs/endpoint"},
             "via": {"type": "array", "items": {"type": "string", "minLength": 1},
                     "description": "reroute ids the link passes, source to target; layout "
                                    "only, optional"}},
            "[node id, socket name] to [node id, socket name]"), LINK_OPTIONAL),
    }
    conditions = []
    for name, kind in KINDS.items():
        properties = {decl.name: _property_schema(decl) for decl in kind.properties}
        rated = rated_steps(kind)
        if rated is not None:
            properties[FRAME_RATE] = dict(_frame_rate_schema(),
                                          description=f"of `{rated.name}`: {FRAME_RATE_DOC}")
        defs[f"properties.{name}"] = _optional(_object_schema(properties, kind.doc),
                                               (FRAME_RATE,))
        conditions.append({
            "if": {"properties": {"kind": {"const": name}}, "required": ["kind"]},
            "then": {"properties": {"properties": {"$ref": f"#/$defs/properties.{name}"}}},
        })
    defs["location"] = dict(
        _pair_schema({"type": "number"}, {"type": "number"}),
        description="[x, y] in node-editor units; layout only, optional")
    node = _optional(_object_schema({
        "id": {"type": "string", "minLength": 1},
        "kind": {"enum": list(KINDS)},
        "label": {"type": "string"},
        "location": {"$ref": "#/$defs/location"},
        "properties": {"type": "object"},
    }), NODE_OPTIONAL)
    node["allOf"] = conditions
    defs["node"] = node
    parent = {"type": ["string", "null"], "minLength": 1,
              "description": "the id of the frame it is directly inside, or null"}
    defs["frame"] = _object_schema({
        "id": {"type": "string", "minLength": 1},
        "label": {"type": "string"},
        "location": {"$ref": "#/$defs/location"},
        "size": dict(_pair_schema({"type": "number", "minimum": 0},
                                  {"type": "number", "minimum": 0}),
                     description="[width, height] as stored; Blender refits it when shrink"),
        "label_size": {"type": "integer", "minimum": LABEL_SIZES[0],
                       "maximum": LABEL_SIZES[1]},
        "shrink": {"type": "boolean"},
        "parent": parent,
        "nodes": {"type": "array", "items": {"type": "string", "minLength": 1},
                  "description": "ids of the nodes directly inside it"},
    }, "A node-editor frame; layout only.")
    defs["reroute"] = _object_schema({
        "id": {"type": "string", "minLength": 1},
        "location": {"$ref": "#/$defs/location"},
        "parent": parent,
    }, "A node-editor reroute point, named by the links' via; layout only.")
    layout = {"frames": {"type": "array", "items": {"$ref": "#/$defs/frame"}},
              "reroutes": {"type": "array", "items": {"$ref": "#/$defs/reroute"}}}
    defs["group"] = _optional(_object_schema({
        "description": {"type": "string"},
        "inputs": {"$ref": "#/$defs/interface"},
        "outputs": {"$ref": "#/$defs/interface"},
        "nodes": {"type": "array", "items": {"$ref": "#/$defs/node"}},
        "links": {"type": "array", "items": {"$ref": "#/$defs/link"}},
        **layout,
    }, "A saved sub-network, instantiated by Group nodes."), LAYOUT_OPTIONAL)
    defs["exposed"] = _object_schema({
        "node": {"type": "string", "minLength": 1},
        "path": {"type": "string", "minLength": 1},
        "low": {"type": "number"},
        "high": {"type": "number"},
    }, "A number the sampling search may vary within [low, high].")
    schema: dict[str, object] = {"$schema": SCHEMA_DIALECT, "title": "MotionNet controller"}
    schema.update(_optional(_object_schema({
        "schema_version": {"const": SCHEMA_VERSION},
        "name": {"type": "string"},
        "description": {"type": "string"},
        "nodes": {"type": "array", "items": {"$ref": "#/$defs/node"}},
        "links": {"type": "array", "items": {"$ref": "#/$defs/link"}},
        **layout,
        "groups": {"type": "object", "additionalProperties": {"$ref": "#/$defs/group"}},
        "exposed": {"type": "array", "items": {"$ref": "#/$defs/exposed"}},
    }, "A motion network (Time-dependent DAG) controller. Generated by "
       "node_tree.json_format.controller_schema(); do not edit."), LAYOUT_OPTIONAL))
    schema["$defs"] = defs
    return schema


def schema_text() -> str:
    """The schema file's exact text (what `--write-schema` writes and the test compares)."""
    return json.dumps(controller_schema(), indent=2, ensure_ascii=False) + "\n"


def write_schema(path: str | os.PathLike = SCHEMA_PATH) -> Path:
    """Write the generated schema (the shipped file is this function's output)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(schema_text(), encoding="utf-8")
    return target
