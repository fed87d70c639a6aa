"""The search spec's validation, the RBF interpolation and the archive's crash safety (fast)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from motionnet.node_tree.errors import FormatError
from motionnet.physics.search.archive import Archive, RolloutRecord
from motionnet.physics.search.rbf import ParameterisedController, interpolate
from motionnet.physics.search.spec import load_spec, spec_from_dict

CONTROLLERS = Path(__file__).resolve().parent.parent / "controllers"


def demo_spec() -> dict:
    return json.loads((CONTROLLERS / "search_demo_spec.json").read_text())


def test_the_demo_spec_loads_with_the_controllers_exposed_parameters() -> None:
    spec = load_spec(CONTROLLERS / "search_demo_spec.json")
    assert [(p.node, p.low, p.high, p.limit_high) for p in spec.parameters] == [
        ("hip apex", 0.3, 0.5, 1.4), ("knee apex", 0.3, 0.5, 1.6)]
    assert spec.objective_names == ("max_height:right_foot",)
    assert spec.cost_name == "cost" and spec.k == 4 and spec.seed == 1


@pytest.mark.parametrize(("change", "path"), [
    (lambda d: d.pop("cost"), "$"),
    (lambda d: d["cost"].update(result="effort"), "$.cost.result"),
    (lambda d: d["objective"].update(range=[[0.2, 0.1]]), "$.objective.range[0]"),
    (lambda d: d["objective"].update(range=[[0.1, "high"]]), "$.objective.range[0][1]"),
    (lambda d: d["objective"].update(names=["jump_distance"]), "$.objective.names[0]"),
    (lambda d: d["objective"].update(tolerance=0), "$.objective.tolerance"),
    (lambda d: d["search"].update(budget=0), "$.search.budget"),
    (lambda d: d["search"].update(kernel="cubic"), "$.search.kernel"),
    (lambda d: d["search"].update(smoothing=-0.5), "$.search.smoothing"),
    (lambda d: d["search"].update(tries=3), "$.search.tries"),
    (lambda d: d["parameters"][1].update(node="ankle"), "$.parameters[1]"),
    (lambda d: d["parameters"][0].update(limit_high=0.4), "$.parameters[0]"),
    (lambda d: d.update(controller="missing.json"), "$.controller"),
])
def test_spec_errors_name_the_json_path(change, path: str) -> None:
    data = demo_spec()
    change(data)
    with pytest.raises(FormatError) as error:
        spec_from_dict(data, CONTROLLERS)
    assert error.value.path == path


def test_errors_inside_the_controller_file_name_its_path(tmp_path: Path) -> None:
    controller = json.loads((CONTROLLERS / "search_demo.json").read_text())
    controller["nodes"][0]["kind"] = "NoSuchKind"
    (tmp_path / "bad.json").write_text(json.dumps(controller))
    data = demo_spec() | {"controller": "bad.json"}
    with pytest.raises(FormatError) as error:
        spec_from_dict(data, tmp_path)
    assert error.value.path.startswith("$.controller<bad.json>")


@pytest.mark.parametrize("kernel", ["gaussian", "thin_plate"])
def test_rbf_reproduces_its_examples_and_a_linear_map(kernel: str) -> None:
    x = np.linspace(0.0, 1.0, 6)[:, None]
    y = np.hstack([2.0 * x + 1.0, -x])
    for q, expected in zip(x, y, strict=True):
        assert np.allclose(interpolate(x, y, q, 6, kernel), expected, atol=1e-5)
    assert np.allclose(interpolate(x, y, [0.55], 4, kernel), [2.1, -0.55], atol=1e-3)


def test_smoothing_keeps_noisy_neighbours_from_swinging_the_fit() -> None:
    """Two nearly equal objectives from rather different parameters (a noisy physical
    outcome): the exact interpolant swings far outside the examples between them, the
    smoothed one stays near their linear trend."""
    x = np.array([[0.50], [0.51], [0.60], [0.70]])
    y = np.array([[0.40], [0.50], [0.50], [0.60]])
    for query, low, high in ((0.45, 0.35, 0.45), (0.55, 0.45, 0.52), (0.65, 0.52, 0.58)):
        exact = interpolate(x, y, [query], 4)[0]
        smooth = interpolate(x, y, [query], 4, smoothing=1.0)[0]
        assert abs(exact - (low + high) / 2) > 0.15  # -0.19, 0.68, 0.39
        assert low <= smooth <= high


def test_parameterised_controller_round_trips(tmp_path: Path) -> None:
    controller = json.loads((CONTROLLERS / "search_demo.json").read_text())
    exported = ParameterisedController(
        controller=controller, parameters=({"node": "hip apex", "path": "value"},
                                           {"node": "knee apex", "path": "value"}),
        objective_names=("h",), objective_range=((0.0, 1.0),),
        examples=(((0.0,), (0.1, 0.2)), ((1.0,), (0.5, 0.6)), ((0.5,), (0.3, 0.4))), k=3)
    exported.save(tmp_path / "p.json")
    loaded = ParameterisedController.load(tmp_path / "p.json")
    assert np.allclose(loaded.parameters_for(0.25), [0.2, 0.3], atol=0.02)
    graph = loaded.graph_for(0.5)
    assert graph.node("hip apex").properties["value"] == pytest.approx(0.3)


def record(index: int) -> RolloutRecord:
    return RolloutRecord(index, "discover", (0.1 * index, 0.2), (0.05,), 3.0, False, True)


def test_archive_cuts_a_torn_last_line_and_resumes(tmp_path: Path) -> None:
    path = tmp_path / "a.jsonl"
    archive = Archive(path, "abc")
    for i in range(3):
        archive.append(record(i))
    with open(path, "ab") as file:
        file.write(record(3).to_json().encode()[:25])  # killed mid-write
    reopened = Archive(path, "abc", resume=True)
    assert [r.index for r in reopened.records] == [0, 1, 2]
    reopened.append(record(3))
    assert [r.index for r in Archive(path, "abc", resume=True).records] == [0, 1, 2, 3]
    with pytest.raises(FormatError, match="different spec"):
        Archive(path, "other", resume=True)
