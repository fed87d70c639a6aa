"""Every controller the project ships validates against the JSON Schema and compiles."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator
from motionnet.node_tree.json_format import SCHEMA_PATH, load

CONTROLLERS = sorted(
    path for path in (Path(__file__).resolve().parent.parent / "controllers").glob("*.json")
    if "schema_version" in json.loads(path.read_text())  # search specs live beside them
)


def test_there_are_shipped_controllers() -> None:
    assert any(path.name == "standing.json" for path in CONTROLLERS)


@pytest.mark.parametrize("path", CONTROLLERS, ids=lambda p: p.name)
def test_shipped_controller_is_valid(path: Path) -> None:
    schema = json.loads(SCHEMA_PATH.read_text())
    document = json.loads(path.read_text())
    errors = sorted(Draft202012Validator(schema).iter_errors(document), key=str)
    assert errors == []
    graph = load(path)  # also validates and compiles the graph
    assert graph.nodes
