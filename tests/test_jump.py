"""The shipped jump, a motion network, on the default humanoid (short versions of
bench/jump_quality.py)."""

from __future__ import annotations

from motionnet.controllers.jump_network import JUMP_JSON, JumpParameters, build_jump_network
from motionnet.controllers.jump_trials import run_jump
from motionnet.node_tree import json_format
from motionnet.node_tree.json_format import load
from motionnet.node_tree.network import compile_graph


def test_the_shipped_file_is_the_built_network_and_documents_its_parameters() -> None:
    assert JUMP_JSON.read_text(encoding="utf-8") == json_format.dumps(build_jump_network())
    graph = load(JUMP_JSON)
    network = compile_graph(graph)
    assert len(network.parameters) >= 8
    assert all(low <= value <= high for value, (low, high)
               in zip(network.parameter_vector(), network.parameter_bounds(), strict=True))
    for parameter in graph.exposed:
        assert f"- {parameter.node}:{parameter.path} [" in graph.description


def test_it_jumps_half_a_metre_forward_and_lands_balanced() -> None:
    trial = run_jump(load(JUMP_JSON), seconds=9.0, hold=6.0)
    assert trial.flight_time > 0.15  # a real flight phase: no foot touches the ground
    assert trial.height > 0.03
    assert trial.distance >= 0.5
    assert trial.landed_balanced
    assert trial.time >= trial.landing + 6.0 - 1e-6  # and still stands 6 s after landing


def test_the_stiffness_trajectory_drives_the_push() -> None:
    """Thesis 4.1: stiff before take-off. A push at the default stiffness jumps shorter."""
    soft = run_jump(build_jump_network(JumpParameters().replace(push_stiffness=1.0)))
    stiff = run_jump(load(JUMP_JSON))
    assert soft.flight_time < stiff.flight_time - 0.05


def test_the_shipped_search_spec_is_the_built_one_and_loads() -> None:
    import json

    from motionnet.controllers.jump_network import JUMP_SEARCH_SPEC, search_spec
    from motionnet.physics.search import load_spec

    assert json.loads(JUMP_SEARCH_SPEC.read_text(encoding="utf-8")) == \
        search_spec(build_jump_network())
    spec = load_spec(JUMP_SEARCH_SPEC)
    assert spec.objective_names == ("jump distance",)
    low, high = spec.objective_range[0]
    assert high - low >= 0.3 - 1e-9  # the objective range: at least 0.3 m wide
