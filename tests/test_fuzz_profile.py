"""The short profile of bench/fuzz.py (issue 15): a few hundred mutated inputs of every kind
(controller JSON loaded, compiled and run; search specs and archives; BVH through Blender's
importer; MJCF; hand data sets and networks; joint maps; command lines) must each end
accepted or in a typed error that says where, within the time limit, with no data lost."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _load_fuzz():
    spec = importlib.util.spec_from_file_location("bench_fuzz", ROOT / "bench" / "fuzz.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_fuzz"] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def fuzzed():
    fuzz = _load_fuzz()
    fuzzer = fuzz.Fuzzer(seed=0)
    figures = fuzzer.run(fuzz.counts_for("small", None, list(fuzz.KINDS)))
    return fuzz, fuzzer, figures


def _failures(fuzzer, predicate, limit: int = 8) -> str:
    lines = []
    for kind, outcomes in fuzzer.outcomes.items():
        for o in [o for o in outcomes if predicate(o)][:limit]:
            lines.append(f"[{kind}] {o.result} {o.error_type}: {o.message[:160]} at {o.where} "
                         f"<- {o.case[:200]} {'; '.join(o.lost)}")
    return "\n".join(lines)


def test_every_kind_ran(fuzzed):
    fuzz, fuzzer, figures = fuzzed
    assert not fuzzer.setup_errors, fuzzer.setup_errors
    for kind in fuzz.KINDS:
        assert figures.get(f"{kind}_inputs", 0) >= 3, (kind, figures)
    assert 200 <= figures["inputs_tried"], figures


def test_no_untyped_errors(fuzzed):
    _, fuzzer, figures = fuzzed
    assert figures["untyped_errors"] == 0, _failures(fuzzer, lambda o: o.result == "untyped")


def test_every_error_says_where(fuzzed):
    _, fuzzer, figures = fuzzed
    assert figures["errors_without_location"] == 0, _failures(
        fuzzer, lambda o: o.result == "typed" and not o.located)


def test_no_hangs(fuzzed):
    _, fuzzer, figures = fuzzed
    assert figures["hangs"] == 0, _failures(fuzzer, lambda o: o.result == "hang")


def test_no_data_lost(fuzzed):
    _, fuzzer, figures = fuzzed
    assert figures["data_lost"] == 0, _failures(fuzzer, lambda o: bool(o.lost))
