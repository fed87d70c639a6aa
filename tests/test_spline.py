"""node_tree.spline without Blender: hand-checked values and properties.

tests/blender/test_spline_vs_fcurve.py checks the same functions against Blender itself.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from motionnet.node_tree.spline import (
    CyclesModifier,
    Keyframe,
    Spline,
    SplineError,
    evaluate,
    evaluate_many,
    recalculate_handles,
    with_recalculated_handles,
)


def linear(*points: tuple[float, float], **spline_fields) -> Spline:
    return Spline(tuple(Keyframe(t, v, "LINEAR") for t, v in points), **spline_fields)


def test_linear_midpoint():
    assert evaluate(linear((0.0, 0.0), (2.0, 4.0)), 1.0) == 2.0
    assert evaluate(linear((1.0, -1.0), (2.0, 1.0), (4.0, 0.0)), 3.0) == 0.5


def test_constant_steps_hold_the_previous_key():
    spline = Spline(tuple(Keyframe(t, v, "CONSTANT") for t, v in ((0, 1), (1, 3), (2, 5))))
    times = [-1.0, 0.0, 0.5, 0.999, 1.0, 1.5, 2.0, 3.0]
    assert evaluate_many(spline, times).tolist() == [1, 1, 1, 1, 3, 3, 5, 5]


def test_linear_extrapolation_continues_the_end_segments():
    spline = linear((0.0, 0.0), (1.0, 2.0), (3.0, 3.0), extrapolation="LINEAR")
    assert evaluate(spline, -1.0) == -2.0  # slope of the first segment
    assert evaluate(spline, 5.0) == 4.0  # slope 0.5 of the last segment
    assert evaluate(linear((0.0, 0.0), (1.0, 2.0)), -1.0) == 0.0  # constant by default


def test_linear_extrapolation_of_bezier_ends_follows_their_handles():
    keys = (
        Keyframe(0.0, 0.0, handle_left=(-1.0, -3.0), handle_right=(0.5, 0.0)),
        Keyframe(2.0, 1.0, handle_left=(1.5, 1.0), handle_right=(4.0, 2.0)),
    )
    spline = Spline(keys, extrapolation="LINEAR")
    assert evaluate(spline, -2.0) == -6.0  # slope 3 of the left handle
    assert evaluate(spline, 6.0) == 3.0  # slope 0.5 of the right handle


def test_bezier_with_third_handles_is_smoothstep():
    # Handles at 1/3 and 2/3 in time make x(u) = u, so y(u) = 3u^2 - 2u^3.
    keys = (
        Keyframe(0.0, 0.0, handle_right=(1 / 3, 0.0), handle_left=(-1 / 3, 0.0)),
        Keyframe(1.0, 1.0, handle_left=(2 / 3, 1.0), handle_right=(4 / 3, 1.0)),
    )
    spline = Spline(keys)
    for u in (0.1, 0.25, 0.5, 0.8):
        assert evaluate(spline, u) == pytest.approx(3 * u**2 - 2 * u**3, abs=1e-6)


def test_bezier_handle_past_the_next_key_is_shortened_along_itself():
    # The right handle reaches t=4, past the next key at 2: Blender scales it by 2/4.
    long = Spline((Keyframe(0.0, 0.0, handle_right=(4.0, 4.0)), Keyframe(2.0, 0.0)))
    short = Spline((Keyframe(0.0, 0.0, handle_right=(2.0, 2.0)), Keyframe(2.0, 0.0)))
    times = np.linspace(0.1, 1.9, 7)
    assert np.array_equal(evaluate_many(long, times), evaluate_many(short, times))


def test_times_within_snapping_distance_of_a_key_take_its_value():
    spline = linear((0.0, 0.0), (1.0, 10.0), (2.0, 0.0))
    assert evaluate(spline, 1.0 + 5e-5) == 10.0
    assert evaluate(spline, 1.0 + 5e-4) == pytest.approx(10.0 - 5e-3, abs=1e-5)


def test_cycles_repeat():
    spline = linear((0.0, 0.0), (1.0, 1.0), cycles=CyclesModifier())
    times = [-1.75, -0.25, 1.25, 2.5, 7.75]
    assert evaluate_many(spline, times) == pytest.approx([0.25, 0.75, 0.25, 0.5, 0.75])


def test_cycles_repeat_with_offset_adds_the_rise_per_cycle():
    spline = linear((0.0, 0.0), (1.0, 2.0), cycles=CyclesModifier("REPEAT_OFFSET", "REPEAT_OFFSET"))
    times = [-1.5, -0.25, 1.25, 2.5]
    assert evaluate_many(spline, times) == pytest.approx([-3.0, -0.5, 2.5, 5.0])


def test_cycles_mirror_plays_alternate_cycles_backwards():
    spline = linear((0.0, 0.0), (1.0, 1.0), cycles=CyclesModifier("MIRROR", "MIRROR"))
    times = [-1.25, -0.25, 1.25, 2.25, 3.25]
    assert evaluate_many(spline, times) == pytest.approx([0.75, 0.25, 0.75, 0.25, 0.75])


def test_cycle_counts_limit_the_repeats():
    cycles = CyclesModifier(cycles_before=2, cycles_after=1)
    spline = linear((0.0, 0.0), (1.0, 1.0), cycles=cycles)
    assert evaluate(spline, 1.5) == 0.5
    assert evaluate(spline, 2.5) == 1.0  # past one repeat: the curve's own extrapolation
    assert evaluate(spline, -1.5) == 0.5
    assert evaluate(spline, -2.5) == 0.0
    mixed = linear((0.0, 0.0), (1.0, 1.0), cycles=CyclesModifier("NONE", "REPEAT"))
    assert evaluate(mixed, -0.5) == 0.0 and evaluate(mixed, 1.5) == 0.5


def test_single_key():
    flat = Spline((Keyframe(2.0, 3.0, "LINEAR"),), extrapolation="LINEAR")
    assert evaluate_many(flat, [-5.0, 2.0, 9.0]).tolist() == [3.0, 3.0, 3.0]
    sloped = Spline(
        (Keyframe(2.0, 3.0, handle_left=(1.0, 2.0), handle_right=(3.0, 5.0)),),
        extrapolation="LINEAR",
        cycles=CyclesModifier(),
    )
    assert evaluate_many(sloped, [0.0, 2.0, 4.0]).tolist() == [1.0, 3.0, 7.0]


def test_evaluate_many_keeps_the_shape():
    spline = linear((0.0, 0.0), (1.0, 1.0))
    assert evaluate_many(spline, np.zeros((2, 3))).shape == (2, 3)


def test_vector_handles_point_a_third_of_the_way_to_the_neighbours():
    keys = tuple(
        Keyframe(t, v, handle_left_type="VECTOR", handle_right_type="VECTOR")
        for t, v in ((0.0, 0.0), (3.0, 3.0), (6.0, 0.0))
    )
    middle = recalculate_handles(keys)[1]
    assert middle.handle_left == pytest.approx((2.0, 2.0))
    assert middle.handle_right == pytest.approx((4.0, 2.0))


def test_auto_clamped_handles_are_flat_at_extremes_and_ends():
    keys = tuple(Keyframe(t, v) for t, v in ((0.0, 0.0), (1.0, 2.0), (2.0, 0.0), (4.0, 1.0)))
    for smoothing in ("NONE", "CONT_ACCEL"):
        new = recalculate_handles(keys, auto_smoothing=smoothing)
        for key in new:  # every key here is an extreme or an end of a constant curve
            assert key.handle_left[1] == key.handle_right[1] == key.value
            assert key.handle_left[0] < key.time < key.handle_right[0]


def test_auto_handles_of_a_linear_extrapolated_curve_are_not_flattened():
    keys = tuple(Keyframe(t, t, handle_left_type="AUTO", handle_right_type="AUTO") for t in (0, 1))
    first = recalculate_handles(keys, extrapolation="LINEAR", auto_smoothing="NONE")[0]
    assert first.handle_right[1] > 0.0
    spline = with_recalculated_handles(Spline(keys, extrapolation="LINEAR"))
    assert evaluate(spline, 0.5) == pytest.approx(0.5, abs=1e-6)


def test_free_handles_are_kept():
    key = Keyframe(
        1.0,
        1.0,
        "BEZIER",
        (0.5, 9.0),
        (1.5, -9.0),
        handle_left_type="FREE",
        handle_right_type="FREE",
    )
    assert recalculate_handles((Keyframe(0.0, 0.0), key))[1] == key


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ((), "at least one keyframe"),
        ((Keyframe(0.0, 0.0), Keyframe(1.0, math.nan)), "keyframe 1: value is nan"),
        ((Keyframe(0.0, 0.0), Keyframe(1.0, math.inf)), "keyframe 1: value is inf"),
        ((Keyframe(0.0, 0.0, handle_left=(math.nan, 0.0)),), "keyframe 0: handle_left time"),
        ((Keyframe(0.0, 0.0), Keyframe(2.0, 0.0), Keyframe(1.0, 0.0)), "keyframe 2: time 1.0"),
        ((Keyframe(0.0, 0.0), Keyframe(0.0, 1.0)), "keyframe 1: time 0.0 is not after"),
        ((Keyframe(1.0, 0.0), Keyframe(1.0 + 1e-9, 1.0)), "keyframe 1"),  # equal in float32
        ((Keyframe(0.0, 0.0, "ELASTIC"),), "keyframe 0: interpolation 'ELASTIC'"),
        ((Keyframe(0.0, 0.0, handle_right_type="AUTOMATIC"),), "keyframe 0: handle_right_type"),
        ((Keyframe(0.0, 1e39),), "keyframe 0: value 1e+39 is beyond float32"),
        ((Keyframe(0.0, "1"),), "keyframe 0: value must be a number"),
    ],
)
def test_invalid_keyframes_are_named(keys, message):
    with pytest.raises(SplineError, match=message.replace("(", r"\(").replace("+", r"\+")):
        Spline(keys)


def test_invalid_settings_are_named():
    keys = (Keyframe(0.0, 0.0),)
    with pytest.raises(SplineError, match="extrapolation 'CYCLIC'"):
        Spline(keys, extrapolation="CYCLIC")
    with pytest.raises(SplineError, match="cycles: mode_after 'PINGPONG'"):
        CyclesModifier(mode_after="PINGPONG")
    with pytest.raises(SplineError, match="cycles: cycles_before"):
        CyclesModifier(cycles_before=-1)
    with pytest.raises(SplineError, match="handle_left must be a"):
        Keyframe(0.0, 0.0, handle_left=(1.0,))
    with pytest.raises(SplineError, match="keyframe 0"):
        recalculate_handles((Keyframe(0.0, math.nan),))
    assert issubclass(SplineError, ValueError)


def test_splines_are_hashable_and_pickle():
    import pickle

    spline = with_recalculated_handles(linear((0.0, 0.0), (1.0, 1.0), cycles=CyclesModifier()))
    evaluate(spline, 0.5)  # fills the cached float32 columns
    copy = pickle.loads(pickle.dumps(spline))
    assert copy == spline and hash(copy) == hash(spline)
    assert evaluate(copy, 3.25) == evaluate(spline, 3.25)


# --- properties ----------------------------------------------------------------------------

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@st.composite
def splines(draw, interpolations=("CONSTANT", "LINEAR", "BEZIER")):
    count = draw(st.integers(1, 8))
    gaps = draw(st.lists(st.floats(0.01, 50.0), min_size=count - 1, max_size=count - 1))
    start = draw(finite)
    times = np.concatenate([[start], start + np.cumsum(gaps)]).tolist()
    handle_types = st.sampled_from(("FREE", "ALIGNED", "VECTOR", "AUTO", "AUTO_CLAMPED"))
    # Not 1e-45 from the key: a slope that overflows float32 gives nan at the key, in Blender too.
    reach = st.just(0.0) | st.floats(1e-3, 60.0)
    keys = tuple(
        Keyframe(
            time,
            draw(finite),
            draw(st.sampled_from(interpolations)),
            handle_left=(time - draw(reach), draw(finite)),
            handle_right=(time + draw(reach), draw(finite)),
            handle_left_type=draw(handle_types),
            handle_right_type=draw(handle_types),
        )
        for time in times
    )
    modes = st.sampled_from(("NONE", "REPEAT", "REPEAT_OFFSET", "MIRROR"))
    cycles = draw(
        st.none() | st.builds(CyclesModifier, modes, modes, st.integers(0, 3), st.integers(0, 3))
    )
    spline = Spline(keys, draw(st.sampled_from(("CONSTANT", "LINEAR"))), cycles)
    return with_recalculated_handles(spline) if draw(st.booleans()) else spline


@settings(max_examples=300, deadline=None)
@given(splines(), st.lists(st.floats(-1e4, 1e4), min_size=1, max_size=20))
def test_finite_input_gives_finite_output(spline, times):
    assert np.all(np.isfinite(evaluate_many(spline, times)))


@settings(max_examples=300, deadline=None)
@given(splines(), st.lists(st.floats(-1e4, 1e4) | st.floats(), min_size=1, max_size=20))
def test_scalar_and_vectorised_evaluation_agree_exactly(spline, times):
    near_keys = [k.time + d for k in spline.keyframes for d in (-1e-4, 0.0, 5e-5)]
    times = np.array(times + near_keys)  # includes nan, inf and huge times
    scalar = [evaluate(spline, t) for t in times]
    assert np.array_equal(scalar, evaluate_many(spline, times), equal_nan=True)


@settings(max_examples=300, deadline=None)
@given(splines())
def test_evaluation_at_key_times_gives_key_values(spline):
    times = [k.time for k in spline.keyframes]
    expected = np.array([k.value for k in spline.keyframes], np.float32)
    assert np.array_equal(evaluate_many(spline, times), expected)


@settings(max_examples=300, deadline=None)
@given(splines(interpolations=("LINEAR",)), st.lists(finite, min_size=1, max_size=30))
def test_linear_stays_within_the_key_values(spline, times):
    spline = Spline(spline.keyframes)  # constant extrapolation, no cycles
    values = [k.value for k in spline.keyframes]
    low, high = min(values), max(values)
    tolerance = 1e-6 * max(1.0, abs(low), abs(high))  # float32 rounding
    result = evaluate_many(spline, times)
    assert np.all(result >= low - tolerance) and np.all(result <= high + tolerance)


@settings(max_examples=300, deadline=None)
@given(splines(interpolations=("LINEAR",)), st.lists(finite, min_size=2, max_size=30))
def test_linear_through_increasing_keys_is_monotone(spline, times):
    values = sorted(k.value for k in spline.keyframes)
    keys = tuple(
        Keyframe(k.time, v, "LINEAR") for k, v in zip(spline.keyframes, values, strict=True)
    )
    result = evaluate_many(Spline(keys), sorted(times))
    tolerance = 1e-6 * max(1.0, abs(values[0]), abs(values[-1]))
    assert np.all(np.diff(result) >= -tolerance)


# -- keyed in frames: evaluated in frames (issue 16) ----------------------------------------
def test_a_spline_keyed_at_a_frame_rate_is_evaluated_in_those_frames():
    """Seconds in, the F-curve's rule in frames: snapping within 1e-4 frames, not seconds."""
    fps = 24.0
    frames = Spline((Keyframe(0.0, 0.0, "CONSTANT"), Keyframe(12.00005, 2.0, "CONSTANT"),
                     Keyframe(24.0, 1.0, "CONSTANT")), cycles=CyclesModifier("MIRROR", "MIRROR"))
    seconds = Spline(tuple(dataclasses.replace(k, time=float(np.float32(k.time)) / fps,
                                               handle_left=(k.time / fps, k.value),
                                               handle_right=(k.time / fps, k.value))
                           for k in frames.keyframes),
                     cycles=frames.cycles, frame_rate=fps)
    assert seconds == dataclasses.replace(seconds, frame_rate=None)  # the same curve
    times = np.arange(-600, 601) / 60.0
    expected = [evaluate(frames, float(t) * fps) for t in times]
    assert [evaluate(seconds, float(t)) for t in times] == expected
    assert evaluate_many(seconds, times).tolist() == expected
    assert evaluate(seconds, 0.5) == 2.0  # frame 12 snaps onto the key 5e-5 frames later
    assert evaluate(dataclasses.replace(seconds, frame_rate=None), 0.5 - 0.0009) == 0.0


@pytest.mark.parametrize("rate", [0.0, -24.0, math.inf, math.nan, "24", True])
def test_a_frame_rate_is_a_positive_number(rate):
    with pytest.raises(SplineError, match="frame_rate"):
        Spline((Keyframe(0.0, 0.0),), frame_rate=rate)


def test_step_keys_keep_their_frame_rate_and_equal_plain_keys():
    import copy
    import pickle

    from motionnet.node_tree.kinds import StepKeys, step_at

    keys = StepKeys(((0.0, 1.0), (0.5, 0.0), (1.0, 0.0)), 60.0)
    assert keys == ((0.0, 1.0), (0.5, 0.0), (1.0, 0.0))
    assert pickle.loads(pickle.dumps(keys)).frame_rate == 60.0
    assert copy.deepcopy(keys).frame_rate == 60.0
    # a period's end: Blender's Cycles give the last key's level, in seconds the first's
    assert step_at(keys, True, 2.0, frame_rate=60.0).level == 0.0
    assert step_at(keys, True, 2.0).level == 1.0
    assert step_at(keys, True, 2.25, frame_rate=60.0) == step_at(keys, True, 2.25)


def test_a_frame_rate_is_a_field_kept_by_replace_and_pickle_but_not_compared():
    """`dataclasses.replace` (an exposed parameter, new handles) and pickling (to a search
    worker) keep the rate; equal keys still compare and hash equal."""
    import pickle

    spline = Spline((Keyframe(0.0, 0.0, "CONSTANT"), Keyframe(0.5, 2.0, "CONSTANT")),
                    frame_rate=24)
    assert spline.frame_rate == 24.0 and isinstance(spline.frame_rate, float)
    edited = dataclasses.replace(spline, keyframes=(Keyframe(0.0, 1.0, "CONSTANT"),
                                                    Keyframe(0.5, 2.0, "CONSTANT")))
    assert edited.frame_rate == 24.0
    assert with_recalculated_handles(spline).frame_rate == 24.0
    evaluate(spline, 0.25)  # the evaluation arrays are cached on the spline: pickled too
    again = pickle.loads(pickle.dumps(spline))
    assert again.frame_rate == 24.0
    t = 0.5 - 5e-5  # 1.2e-3 frames before the key: not snapped onto it at 24 fps
    assert evaluate(again, t) == evaluate(spline, t) == 0.0
    plain = dataclasses.replace(spline, frame_rate=None)
    assert evaluate(plain, t) == 2.0  # in seconds it is within 1e-4 of the key
    assert plain == spline and hash(plain) == hash(spline)


def test_a_frame_rate_must_hold_the_keys_in_float32_frames():
    with pytest.raises(SplineError, match=r"keyframe 1: time .* in float32 frames at 1e-45 fps"):
        Spline((Keyframe(0.0, 0.0), Keyframe(0.5, 1.0)), frame_rate=1e-45)  # 0.5e-45: 0
    with pytest.raises(SplineError, match="keyframe 0: time 1e\\+30 s is beyond float32 range"):
        Spline((Keyframe(1e30, 0.0),), frame_rate=1e10)


def test_step_keys_refuse_a_bad_rate_and_keys_on_one_frame():
    from motionnet.node_tree.kinds import StepKeys

    for rate in (0.0, -1.0, math.inf, math.nan, "60", True):
        with pytest.raises(SplineError, match="step keys: frame_rate"):
            StepKeys(((0.0, 1.0),), rate)
    with pytest.raises(SplineError, match="step key 1: .* key 0 .* at 60 fps"):
        StepKeys(((0.0, 1.0), (1e-50, 0.0)), 60.0)
    assert StepKeys(((0.0, 1.0), (1e-50, 0.0))) == ((0.0, 1.0), (1e-50, 0.0))  # seconds
    keys = StepKeys([(0.0, 1.0)], 25)
    assert keys.frame_rate == 25.0 and repr(keys) == "StepKeys(((0.0, 1.0),), frame_rate=25.0)"
