"""node_tree.checked: one set of checks, each format's own error type, words and paths."""

from __future__ import annotations

import json

import pytest
from motionnet.node_tree.checked import (
    Reader,
    dotted,
    finite,
    first_duplicate,
    is_number,
    is_whole,
    object_pairs,
)


class MapError(Exception):
    """A format's own error, made from (path, message) as the formats' errors are."""

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        super().__init__(f"{path}: {message}")


def parsed(text: str) -> object:
    return json.loads(text, object_pairs_hook=object_pairs)


def test_json_numbers_are_not_bools_and_huge_integers_have_no_finite_float() -> None:
    assert is_number(1) and is_number(1.5) and not is_number(True) and not is_number("1")
    assert is_whole(3) and not is_whole(3.0) and not is_whole(False)
    assert finite(10**400) is None and finite(float("nan")) is None and finite(2) == 2.0


def test_errors_are_the_formats_own_type_at_the_json_path() -> None:
    read = Reader(MapError)
    with pytest.raises(MapError) as error:
        read.fields(parsed('{"a": 1, "b c": 2}'), "$.x", ("a",))
    assert error.value.path == '$.x["b c"]'
    assert str(error.value) == """$.x["b c"]: unknown field 'b c'; expected a"""
    with pytest.raises(MapError) as error:
        read.mapping(parsed('{"a": 1, "a": 2}'), "$")
    assert (error.value.path, str(error.value)) == ("$.a", "$.a: key given twice")
    with pytest.raises(MapError, match=r"^\$\[2\]: expected a whole number >= 0, got -1$"):
        read.integer(-1, "$[2]", minimum=0)
    with pytest.raises(MapError, match="expected a finite number, got 1000"):
        read.number(10**400, "$")
    assert read.vector([1, 2, 3], "$") == (1.0, 2.0, 3.0)


def test_a_format_keeps_its_own_words_and_path_joins() -> None:
    read = Reader(MapError, {"unknown": "unknown field; expected one of {fields}",
                             "integer": "expected an integer, got {value}"}, join=dotted)
    with pytest.raises(MapError) as error:
        read.some_fields({"b c": 1}, "$", ("a", "b"))
    assert str(error.value) == "$.b c: unknown field; expected one of a, b"
    with pytest.raises(MapError, match=r"^\$\.k: expected an integer, got True$"):
        read.integer(True, "$.k")
    assert read.some_fields({}, "$", ("a",)) == {}


def test_the_first_duplicate_key_anywhere_is_found() -> None:
    data = parsed('{"a": [{"b": 1}, {"c": 1, "c": 2}], "d": {"e": 1, "e": 1}}')
    assert first_duplicate(data) == "$.a[1].c"
    assert first_duplicate(parsed('{"x y": {"z": 1, "z": 2}}'), join=dotted) == "$.x y.z"
    assert first_duplicate(parsed('{"x": [1, {"y": 2}]}')) is None


def test_lone_surrogates_are_found_in_keys_and_values() -> None:
    read = Reader(MapError)
    read.no_lone_surrogates({"ok": ["é", {"ü": 1}]})
    with pytest.raises(MapError) as error:
        read.no_lone_surrogates({"a": [1, "\ud800"]})
    assert error.value.path == "$.a[1]" and "lone surrogate" in str(error.value)
