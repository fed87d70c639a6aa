"""node_tree.spline against Blender 5.0's own F-curves (the real bpy module).

Random F-curves are built in a layered action, settled by `fcurve.update()`, converted to
`Spline` and evaluated by both sides. The curves mix every interpolation, handle type,
extrapolation and Cycles mode, so a shortcut in any branch (a Bezier segment solved as a
line, an unclamped handle, a mirrored cycle played forward) shows up as a large error.
"""

from __future__ import annotations

import bpy
import numpy as np
import pytest
from motionnet.node_tree.spline import (
    CYCLE_MODES,
    HANDLE_TYPES,
    INTERPOLATIONS,
    CyclesModifier,
    Keyframe,
    Spline,
    evaluate,
    evaluate_many,
    recalculate_handles,
)

SEED = 20250501
CURVES = 1000
SAMPLES = 50
VALUE_TOLERANCE = 1e-5
HANDLE_TOLERANCE = 1e-6


@pytest.fixture(scope="module")
def channelbag():
    """A channelbag of a fresh layered action (Blender 5.0 has no `Action.fcurves`)."""
    from motionnet.motionnet_addon.nodes.fcurves import ensure_channelbag_for_slot

    action = bpy.data.actions.new("spline_vs_fcurve")
    slot = action.slots.new("OBJECT", "spline_test")
    yield ensure_channelbag_for_slot(action, slot)
    bpy.data.actions.remove(action)


def _random_times(rng: np.random.Generator, count: int) -> np.ndarray:
    """Increasing frame numbers, gaps of 0.2-20 frames: far above Blender's merge threshold."""
    start = rng.uniform(-50.0, 50.0)
    return start + np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 20.0, count - 1))])


def _build_fcurve(channelbag, rng: np.random.Generator, *, kind: str = "any"):
    """A random F-curve; returns it with its keys as they were just before `update()`.

    kind "any" mixes everything; "auto" uses only computed handle types; "loop" is an endless
    repeat of auto keys, which Blender smooths as one closed loop (a cyclic tridiagonal solve).
    """
    count = 1 if kind == "any" and rng.random() < 0.04 else int(rng.integers(2, 9))
    fcurve = channelbag.fcurves.new("location", index=0)
    fcurve.extrapolation = str(rng.choice(("CONSTANT", "LINEAR")))
    fcurve.auto_smoothing = (
        "CONT_ACCEL" if kind == "loop" else str(rng.choice(("NONE", "CONT_ACCEL")))
    )
    if kind == "loop" or rng.random() < 0.5:
        cycles = fcurve.modifiers.new("CYCLES")
        modes = ("REPEAT", "REPEAT_OFFSET") if kind == "loop" else CYCLE_MODES
        cycles.mode_before = str(rng.choice(modes))
        cycles.mode_after = str(rng.choice(modes))
        # Mostly endless, so that cyclic handle smoothing is exercised too.
        counts = (0,) if kind == "loop" else (0, 0, 1, 2, 3)
        cycles.cycles_before = int(rng.choice(counts))
        cycles.cycles_after = int(rng.choice(counts))
    times = _random_times(rng, count)
    values = rng.uniform(-10.0, 10.0, count)
    gaps = np.diff(times, prepend=times[0] - 5.0, append=times[-1] + 5.0)
    handle_types = {
        "any": HANDLE_TYPES,
        "auto": ("VECTOR", "AUTO", "AUTO_CLAMPED"),
        "loop": ("AUTO", "AUTO", "AUTO", "AUTO_CLAMPED"),
    }[kind]
    fcurve.keyframe_points.add(count)
    for i, point in enumerate(fcurve.keyframe_points):
        point.co = (times[i], values[i])
        point.interpolation = str(rng.choice(INTERPOLATIONS))
        left_type = str(rng.choice(handle_types))
        point.handle_left_type = left_type
        # Mostly a matching pair, sometimes mixed, as Blender allows.
        mixed = kind != "loop" and rng.random() < 0.3
        point.handle_right_type = str(rng.choice(handle_types)) if mixed else left_type
        # Free/aligned handles up to 1.5 gaps long, so some overshoot the next key in time
        # (exercising BKE_fcurve_correct_bezpart).
        point.handle_left = (
            times[i] - gaps[i] * rng.uniform(0.05, 1.5),
            values[i] + rng.normal(0.0, 5.0),
        )
        point.handle_right = (
            times[i] + gaps[i + 1] * rng.uniform(0.05, 1.5),
            values[i] + rng.normal(0.0, 5.0),
        )
        point.select_left_handle = point.select_right_handle = point.select_control_point = True
    before = _keyframes_of(fcurve)
    fcurve.update()
    return fcurve, before


def _keyframes_of(fcurve) -> tuple[Keyframe, ...]:
    return tuple(
        Keyframe(
            time=point.co[0],
            value=point.co[1],
            interpolation=point.interpolation,
            handle_left=tuple(point.handle_left),
            handle_right=tuple(point.handle_right),
            handle_left_type=point.handle_left_type,
            handle_right_type=point.handle_right_type,
            easing=point.easing,
        )
        for point in fcurve.keyframe_points
    )


def spline_of(fcurve) -> Spline:
    """Our Spline for a Blender F-curve (keys, extrapolation, a leading Cycles modifier)."""
    cycles = None
    if len(fcurve.modifiers):
        modifier = fcurve.modifiers[0]
        assert modifier.type == "CYCLES" and len(fcurve.modifiers) == 1
        cycles = CyclesModifier(
            mode_before=modifier.mode_before,
            mode_after=modifier.mode_after,
            cycles_before=modifier.cycles_before,
            cycles_after=modifier.cycles_after,
        )
    return Spline(
        keyframes=_keyframes_of(fcurve),
        extrapolation=fcurve.extrapolation,
        cycles=cycles,
        auto_smoothing=fcurve.auto_smoothing,
    )


def _sample_times(rng: np.random.Generator, spline: Spline) -> np.ndarray:
    """Before, inside and after the keys (several cycles out), on and next to the keys.

    Next to a key means within Blender's snapping distance (1e-4) and just outside it.
    """
    first, last = spline.keyframes[0].time, spline.keyframes[-1].time
    span = max(last - first, 1.0)
    keys = np.array([k.time for k in spline.keyframes])
    near = rng.choice(keys, 6) + rng.choice((-1.5e-4, -5e-5, 5e-5, 1.5e-4), 6)
    inside = rng.uniform(first, last, 10)
    spread = rng.uniform(first - 3.5 * span, last + 3.5 * span, SAMPLES - len(keys) - 16)
    return np.concatenate([keys, near, inside, spread])


def _handles(keyframes: tuple[Keyframe, ...]) -> np.ndarray:
    return np.array([(*k.handle_left, *k.handle_right) for k in keyframes])


def test_evaluate_matches_fcurve_evaluate(channelbag):
    rng = np.random.default_rng(SEED)
    worst, worst_case = 0.0, None
    seen_interpolations, seen_handles = set(), set()
    for case in range(CURVES):
        fcurve, _ = _build_fcurve(channelbag, rng)
        spline = spline_of(fcurve)
        times = _sample_times(rng, spline)
        expected = np.array([fcurve.evaluate(t) for t in times])
        actual = evaluate_many(spline, times)
        # The scalar entry point is the same rule, step for step.
        assert np.array_equal([evaluate(spline, t) for t in times], actual)
        error = float(np.max(np.abs(actual - expected)))
        # Blender clamps the time to float32's range, and a NaN time finds the first key.
        odd = np.array([np.nan, np.inf, -np.inf, 1e39, -3e38])
        odd_expected = np.array([fcurve.evaluate(t) for t in odd])
        assert np.array_equal(evaluate_many(spline, odd), odd_expected, equal_nan=True)
        assert np.array_equal([evaluate(spline, t) for t in odd], odd_expected, equal_nan=True)
        if error > worst:
            worst, worst_case = error, (case, spline, times[np.argmax(np.abs(actual - expected))])
        seen_interpolations.update(k.interpolation for k in spline.keyframes)
        seen_handles.update(k.handle_left_type for k in spline.keyframes)
        channelbag.fcurves.remove(fcurve)
    print(f"max |evaluate - FCurve.evaluate| over {CURVES} curves: {worst:.3g}")
    assert seen_interpolations == set(INTERPOLATIONS)
    assert seen_handles == set(HANDLE_TYPES)
    assert worst < VALUE_TOLERANCE, f"worst case {worst_case}"


def test_recalculate_handles_matches_fcurve_update(channelbag):
    rng = np.random.default_rng(SEED + 1)
    worst = 0.0
    for _ in range(300):
        kind = str(rng.choice(("any", "auto", "loop")))
        fcurve, before = _build_fcurve(channelbag, rng, kind=kind)
        spline = spline_of(fcurve)
        ours = recalculate_handles(
            before,
            extrapolation=spline.extrapolation,
            cycles=spline.cycles,
            auto_smoothing=spline.auto_smoothing,
        )
        error = float(np.max(np.abs(_handles(ours) - _handles(spline.keyframes))))
        assert error < HANDLE_TOLERANCE, (spline, before)
        worst = max(worst, error)
        channelbag.fcurves.remove(fcurve)
    print(f"max handle difference after fcurve.update(): {worst:.3g}")


def test_headless_spline_round_trips_through_blender(channelbag):
    """A spline made headless, written to Blender and updated there, keeps its handles."""
    keys = (
        Keyframe(0.0, 0.0),
        Keyframe(12.0, 3.5, handle_left_type="VECTOR", handle_right_type="VECTOR"),
        Keyframe(20.0, -1.0, "LINEAR", handle_left_type="AUTO", handle_right_type="AUTO"),
        Keyframe(31.0, 2.0),
    )
    spline = Spline(recalculate_handles(keys), auto_smoothing="CONT_ACCEL")
    fcurve = channelbag.fcurves.new("location", index=1)
    fcurve.keyframe_points.add(len(keys))
    for point, key in zip(fcurve.keyframe_points, spline.keyframes, strict=True):
        point.co = (key.time, key.value)
        point.interpolation = key.interpolation
        point.handle_left_type = key.handle_left_type
        point.handle_right_type = key.handle_right_type
    fcurve.update()
    assert np.max(np.abs(_handles(spline_of(fcurve).keyframes) - _handles(spline.keyframes))) < (
        HANDLE_TOLERANCE
    )
    times = np.linspace(-10.0, 40.0, 101)
    expected = [fcurve.evaluate(t) for t in times]
    assert np.max(np.abs(evaluate_many(spline, times) - expected)) < VALUE_TOLERANCE
    channelbag.fcurves.remove(fcurve)


def test_keys_closer_than_the_snapping_distance(channelbag):
    """Blender's key search is followed step by step when keys are within 2e-4 of each other.

    `update()` would merge such keys, so the curve is evaluated as entered (free handles).
    """
    rng = np.random.default_rng(SEED + 2)
    for _ in range(100):
        count = int(rng.integers(2, 9))
        times = np.cumsum(rng.choice((3e-5, 8e-5, 1.5e-4, 3e-4, 1.0), count))
        fcurve = channelbag.fcurves.new("location", index=2)
        fcurve.keyframe_points.add(count)
        for point, time in zip(fcurve.keyframe_points, times, strict=True):
            point.co = (time, rng.uniform(-10.0, 10.0))
            point.interpolation = str(rng.choice(INTERPOLATIONS))
            point.handle_left_type = point.handle_right_type = "FREE"
            point.handle_left = (time - 0.1, point.co[1])
            point.handle_right = (time + 0.1, point.co[1] + 1.0)
        spline = spline_of(fcurve)
        samples = np.concatenate([(times + rng.uniform(-4e-4, 4e-4, (8, count))).ravel(), times])
        expected = np.array([fcurve.evaluate(t) for t in samples])
        assert np.array_equal(evaluate_many(spline, samples), expected)
        assert np.array_equal([evaluate(spline, t) for t in samples], expected)
        channelbag.fcurves.remove(fcurve)


def test_cycles_on_the_repeated_keys_match_blender(channelbag):
    """Times on whole periods before and after the keys, as ticks meet them (issue 16): the
    mirrored parity, the end of counted repeats and the value at a period's end follow
    Blender, whose cycle number comes out of double precision (a float32 quotient rounds
    4.9999998 up to 5 and plays a mirrored cycle the wrong way)."""
    rng = np.random.default_rng(SEED + 16)
    checked = 0
    for _ in range(300):
        first = float(rng.integers(-50, 50)) + float(rng.choice((0.0, 0.2, 0.25, 0.4)))
        last = first + float(rng.integers(1, 40)) + float(rng.choice((0.0, 0.2, 0.4, 0.6)))
        fcurve = channelbag.fcurves.new("location", index=0)
        fcurve.keyframe_points.add(3)
        for point, (frame, value) in zip(fcurve.keyframe_points, (
                (first, rng.uniform(-5, 5)), ((first + last) / 2, rng.uniform(-5, 5)),
                (last, rng.uniform(-5, 5))), strict=True):
            point.co = (frame, value)
            point.interpolation = str(rng.choice(INTERPOLATIONS))
        fcurve.extrapolation = str(rng.choice(("CONSTANT", "LINEAR")))
        fcurve.update()
        modifier = fcurve.modifiers.new("CYCLES")
        modifier.mode_before = str(rng.choice(CYCLE_MODES))
        modifier.mode_after = str(rng.choice(CYCLE_MODES))
        modifier.cycles_before = int(rng.choice((0, 1, 2, 3)))
        modifier.cycles_after = int(rng.choice((0, 1, 2, 3)))
        spline = spline_of(fcurve)
        period = np.float32(last) - np.float32(first)
        whole = np.arange(-6, 7)
        times = np.concatenate([
            np.float32(first) + whole * period,  # in float32, as Blender adds them
            first + whole * (last - first),  # in float64, as a tick's frame is
            rng.integers(-240, 360, 60) * float(rng.choice((0.4, 5 / 12, 0.5, 1.0))),
        ]).astype(np.float64)
        expected = np.array([fcurve.evaluate(t) for t in times])
        assert np.array_equal(evaluate_many(spline, times), expected)
        assert [evaluate(spline, t) for t in times] == expected.tolist()
        checked += len(times)
        channelbag.fcurves.remove(fcurve)
    assert checked == 300 * 86
