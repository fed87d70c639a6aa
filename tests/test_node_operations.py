"""The operation nodes of thesis 4.1.1 on hand-checked and property-based cases."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from motionnet.node_tree.graph import Graph
from motionnet.node_tree.kinds import step_at
from motionnet.node_tree.network import ChannelKey, compile_graph
from motionnet.node_tree.values import Step

OUT = ChannelKey("toe_heel_ratio")


def network(step_keys, periodic, first=None, second=None, op="Modulation"):
    """A step function and one or two ramps into a Modulation or Switch node."""
    g = Graph()
    g.add("step", "StepFunction", keys=tuple(step_keys), periodic=periodic)
    g.add("op", op)
    g.link("step", "op.step")
    for name, samples in (("first", first), ("second", second)):
        if samples is not None:
            start, rate, values = samples
            g.add(name, "SampledTrajectory", start=start, rate=rate, samples=tuple(values))
            g.link(name, f"op.{name}")
    g.add("out", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    g.link("op", "out")
    return compile_graph(g)


RAMP = (10.0, 1.0, (0.0, 1.0))  # a ramp from 0 to 1 over [10, 11]: its own time range
DOWN = (0.0, 0.5, (5.0, 3.0))  # from 5 to 3 over [0, 2]


def value(net, t):
    return net.evaluate(t)[OUT]


def test_modulation_scales_the_first_input_into_each_high_step() -> None:
    net = network([(0.0, 1.0), (2.0, 0.0), (3.0, 1.0)], True, first=RAMP)
    # the high step [0, 2) plays the ramp's [10, 11] over 2 s; low steps give zero
    assert value(net, 0.0) == pytest.approx(0.0)
    assert value(net, 1.0) == pytest.approx(0.5)
    assert value(net, 1.5) == pytest.approx(0.75)
    assert value(net, 2.5) == 0.0
    assert value(net, 3.0 + 1.0) == pytest.approx(0.5)  # next period, same phase
    assert value(net, 30.0 + 1.9) == pytest.approx(0.95)


def test_modulation_plays_the_second_input_in_low_steps() -> None:
    net = network([(0.0, 1.0), (2.0, 0.0), (3.0, 1.0)], True, first=RAMP, second=DOWN)
    assert value(net, 2.0) == pytest.approx(5.0)  # low step [2, 3) plays [0, 2] of DOWN
    assert value(net, 2.5) == pytest.approx(4.0)
    assert value(net, 1.0) == pytest.approx(0.5)


def test_modulation_with_a_zero_length_step_is_finite() -> None:
    net = network([(0.0, 1.0), (1.0, 1.0), (1.0 + 1e-12, 0.0), (2.0, 1.0)], True, first=RAMP)
    for t in (0.0, 0.5, 1.0, 1.0 + 5e-13, 1.5, 2.0):
        assert math.isfinite(value(net, t))


def test_switch_picks_by_level_and_defaults_to_zero() -> None:
    net = network([(0.0, 1.0), (2.0, 0.0), (3.0, 1.0)], True, first=DOWN, op="Switch")
    assert value(net, 1.0) == pytest.approx(4.0)  # the first input at the node's own time
    assert value(net, 2.5) == 0.0
    both = network([(0.0, 0.0), (1.0, 1.0)], False, first=DOWN, second=RAMP, op="Switch")
    assert value(both, 0.5) == pytest.approx(0.0)  # low: RAMP held before its start
    assert value(both, 1.5) == pytest.approx(4.0 - 0.5)


def test_step_boundaries_belong_to_the_step_that_starts() -> None:
    keys = ((0.0, 1.0), (0.35, 0.0), (0.7, 1.0))
    assert step_at(keys, True, 0.35) == Step(0.0, 0.35, 0.7)
    assert step_at(keys, True, 0.35 - 1e-9).level == 1.0
    after = step_at(keys, True, 0.7)
    assert after.level == 1.0 and after.start == 0.7 and after.end == pytest.approx(1.05)
    assert step_at(keys, False, -5.0) == Step(1.0, -math.inf, 0.35)
    assert step_at(keys, False, 9.0) == Step(1.0, 0.7, math.inf)
    # adjacent keys of the same level merge into one step, also across the period's seam
    assert step_at(((0.0, 1.0), (0.2, 1.0), (0.5, 0.0), (0.8, 1.0)), True, 0.1) == Step(
        1.0, 0.0, 0.5)
    seam = step_at(((0.0, 1.0), (0.3, 0.0), (0.6, 1.0), (1.0, 1.0)), True, 0.7)
    assert seam.level == 1.0 and seam.start == 0.6 and seam.end == pytest.approx(1.3)
    # a hair before a key: (t - first) / period rounds to -0.0, a cycle too late
    assert step_at(((0.0, 1.0), (1.0, 0.0), (2.0, 0.0)), True, -5e-324) == Step(0.0, -1.0, 0.0)


levels = st.lists(st.sampled_from([0.0, 1.0]), min_size=2, max_size=6)
gaps = st.lists(st.floats(0.05, 2.0), min_size=6, max_size=6)


@settings(max_examples=200, deadline=None)
@given(levels, gaps, st.floats(-20.0, 20.0), st.booleans())
def test_modulation_follows_the_definition(levels_, gaps_, t, periodic) -> None:
    """At any time, the output is the first input at the step's phase (high) or zero (low)."""
    times = [0.0]
    for gap in gaps_[: len(levels_) - 1]:
        times.append(times[-1] + gap)
    keys = list(zip(times, levels_, strict=True))
    net = network(keys, periodic, first=RAMP)
    step = step_at(tuple(keys), periodic, t)
    got = value(net, t)
    if not step.high:
        assert got == 0.0
    else:
        if math.isinf(step.start):
            phase = 0.0
        elif math.isinf(step.end):
            phase = 1.0
        else:
            phase = (t - step.start) / (step.end - step.start)
        assert step.start <= t < step.end or math.isinf(step.start)
        assert got == pytest.approx(min(max(phase, 0.0), 1.0), abs=1e-9)


@settings(max_examples=200, deadline=None)
@given(levels, gaps, st.floats(-20.0, 20.0), st.booleans())
def test_switch_follows_the_definition(levels_, gaps_, t, periodic) -> None:
    times = [0.0]
    for gap in gaps_[: len(levels_) - 1]:
        times.append(times[-1] + gap)
    keys = list(zip(times, levels_, strict=True))
    net = network(keys, periodic, first=DOWN, second=RAMP, op="Switch")
    high = step_at(tuple(keys), periodic, t).high
    expected = (5.0 - 2.0 * min(max(t / 2.0, 0.0), 1.0)) if high else min(max(t - 10.0, 0.0),
                                                                            1.0)
    assert value(net, t) == pytest.approx(expected, abs=1e-9)


def gait_clock(**props):
    """A GaitClock ended by the foot forces, its level on toe_heel_ratio and a ramp played by
    a Modulation over its high steps on stance_swing_ratio."""
    g = Graph()
    g.add("clock", "GaitClock", **props)
    g.add("left force", "Feedback", channel="left_foot_force")
    g.add("right force", "Feedback", channel="right_foot_force")
    g.link("right force", "clock.end_high")
    g.link("left force", "clock.end_low")
    g.add("level", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    g.link("clock", "level")
    g.add("ramp", "SampledTrajectory", start=0.0, rate=1.0, samples=(0.0, 1.0))
    g.add("mod", "Modulation")
    g.link("clock", "mod.step")
    g.link("ramp", "mod.first")
    g.add("phase", "ControlOutput", targets=[{"channel": "stance_swing_ratio"}])
    g.link("mod", "phase")
    return compile_graph(g)


def run_clock(net, until: float, forces=lambda t: (0.0, 0.0), hz: float = 60.0):
    """(t, level, phase) at each tick up to `until`."""
    rows = []
    for k in range(int(round(until * hz)) + 1):
        t = k / hz
        left, right = forces(t)
        out = net.evaluate(t, {"left_foot_force": left, "right_foot_force": right})
        rows.append((t, out[OUT], out[ChannelKey("stance_swing_ratio")]))
    return rows


def test_gait_clock_without_contacts_alternates_every_duration() -> None:
    net = gait_clock(start=1.0, duration=0.5, threshold=20.0)
    rows = dict((round(t * 60), (level, phase)) for t, level, phase in run_clock(net, 3.0))
    assert rows[60] == (1.0, 0.0)  # the first step starts high at 1.0 s
    assert rows[75][0] == 1.0 and rows[75][1] == pytest.approx(0.5)  # 1.25 s: half-way
    assert rows[89][0] == 1.0 and rows[90][0] == 0.0  # 1.5 s: the low step, at full duration
    assert rows[120][0] == 1.0 and rows[150][0] == 0.0 and rows[180][0] == 1.0
    assert rows[135][1] == pytest.approx(0.5)  # no drift: 2.25 s is half of [2.0, 2.5)
    assert rows[10][0] == 1.0  # before the start: the first level, held


def test_gait_clock_ends_a_step_on_its_condition_only_after_min_phase() -> None:
    net = gait_clock(start=0.0, duration=1.0, min_phase=0.5, threshold=20.0)
    # the swing (right) foot bears 30 N from 0.2 s on: too early to count until phase 0.5
    rows = run_clock(net, 2.0, forces=lambda t: (0.0, 30.0 if t >= 0.2 else 0.0))
    levels = {round(t * 60): level for t, level, _ in rows}
    assert levels[29] == 1.0 and levels[30] == 0.0  # ended at the first tick with phase 0.5
    # in the low step the left foot carries nothing: it lasts its full duration, to 1.5 s
    assert levels[89] == 0.0 and levels[90] == 1.0
    phases = {round(t * 60): phase for t, _, phase in rows}
    assert phases[105] == pytest.approx(0.25)  # the high step from 1.5 s plays its ramp


def test_gait_clock_reads_a_linked_duration_at_each_step_start() -> None:
    g = Graph()
    g.add("clock", "GaitClock", start=0.0, duration=9.0)
    g.add("length", "Feedback", channel="root_height")
    g.link("length", "clock.duration")
    g.add("level", "ControlOutput", targets=[{"channel": "toe_heel_ratio"}])
    g.link("clock", "level")
    net = compile_graph(g)
    levels = []
    for k in range(61):
        t = k / 60
        # 0.25 s at the start, then 0.5 s: the first step keeps its 0.25 s
        levels.append(net.evaluate(t, {"root_height": 0.25 if t < 0.1 else 0.5})[OUT])
    assert levels[14] == 1.0 and levels[15] == 0.0  # 0.25 s
    assert levels[44] == 0.0 and levels[45] == 1.0  # then 0.5 s


def test_gait_clock_state_survives_a_snapshot() -> None:
    def forces(t):
        return (25.0, 25.0) if (t * 60) % 23 > 11 else (0.0, 0.0)

    net = gait_clock(start=0.1, duration=0.4, threshold=20.0)
    whole = run_clock(net, 3.0, forces)
    net.reset()
    first = [row for row in run_clock(net, 1.5, forces)]
    state = net.get_state()
    other = gait_clock(start=0.1, duration=0.4, threshold=20.0)
    other.set_state(state)
    rest = [(k / 60, ) + tuple(
        other.evaluate(k / 60, dict(zip(("left_foot_force", "right_foot_force"),
                                        forces(k / 60), strict=True)))[key]
        for key in (OUT, ChannelKey("stance_swing_ratio"))) for k in range(91, 181)]
    assert first + rest == whole
    assert len({level for _, level, _ in whole}) == 2
