"""The summary-metric language (orchestrator.study.metrics): every function against values
computed by hand on small piecewise-linear signals, units, windows, NaN, every error."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from orchestrator.errors import UsageError
from orchestrator.study.metrics import (
    Metric,
    check_metrics,
    evaluate,
    parse_metric,
    parse_metrics,
    read_metric_file,
    result_units,
)

# A triangle wave of amplitude 2 V and period 4 s, sampled at its corners: the result
# file's straight lines between samples are the exact signal.
TRI_T = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
TRI_X = np.array([0.0, 2.0, 0.0, -2.0, 0.0])


def value(expression: str, time=TRI_T, columns=None, units=None) -> float:
    """The value of ``m=EXPR`` on ``columns`` (default: the triangle as ``w.x`` in V)."""
    columns = {"w.x": TRI_X} if columns is None else columns
    units = {"w.x": "V"} if units is None else units
    return evaluate([parse_metric(f"m={expression}")], time, columns, units)["m"][0]


def unit(expression: str, units: dict[str, str | None]) -> str | None:
    metric = parse_metric(f"m={expression}")
    return result_units([metric], units)["m"]


def message(expression: str, where: str = "--metric") -> str:
    with pytest.raises(UsageError) as caught:
        parse_metric(f"m={expression}", where)
    text = str(caught.value)
    assert "\n" not in text
    return text


# ---------------------------------------------------------------- contract: max/min/final
def test_max_min_final_of_the_triangle():
    assert value("max(w.x)") == 2.0
    assert value("min(w.x)") == -2.0
    assert value("final(w.x)") == 0.0
    assert value("range(w.x)") == 4.0


def test_parse_keeps_name_expression_source_and_columns():
    metric = parse_metric(" peak = max(abs(a.U) / 1.2[V]) + 0*min(b1.x.y) ")
    assert metric == Metric("peak", "max(abs(a.U) / 1.2[V]) + 0*min(b1.x.y)", "--metric")
    assert metric.columns() == frozenset({"a.U", "b1.x.y"})
    assert parse_metric("t=final(time)").columns() == frozenset()


def test_evaluate_returns_value_and_unit_per_metric():
    metrics = parse_metrics(["hi=max(w.x)", "lo=min(w.x, window=0.5:2.5)", "end=final(w.x)"])
    result = evaluate(metrics, TRI_T, {"w.x": TRI_X}, {"w.x": "V"})
    assert result == {"hi": (2.0, "V"), "lo": (-1.0, "V"), "end": (0.0, "V")}


# ---------------------------------------------------------------- windows
def test_window_edges_between_samples_are_interpolated():
    # On [0.25, 0.75] the triangle rises from 0.5 V to 1.5 V: no sample inside.
    assert value("max(w.x, window=0.25:0.75)") == 1.5
    assert value("min(w.x, window=0.25:0.75)") == 0.5
    assert value("final(w.x, window=0.25:0.75)") == 1.5
    # [0.5, 2.5] holds the peak (2 V at t = 1) and ends at -1 V.
    assert value("max(w.x, window=0.5:2.5)") == 2.0
    assert value("min(w.x, window=0.5:2.5)") == -1.0
    assert value("range(w.x, window=0.5:2.5)") == 3.0


def test_open_windows_run_to_the_ends():
    assert value("max(w.x, window=2:)") == 0.0
    assert value("min(w.x, window=:2)") == 0.0
    assert value("integral(w.x, window=:)") == 0.0


def test_window_bounds_on_samples_use_the_samples():
    assert value("max(w.x, window=1:2)") == 2.0
    assert value("integral(w.x, window=1:3)") == 0.0
    assert value("integral(w.x, window=0:1)") == 1.0


def test_window_in_seconds_may_say_so():
    assert value("max(w.x, window=0.25[s]:0.75[s])") == 1.5
    assert message("max(w.x, window=1[V]:2)") == (
        "--metric: metric 'm': a window is in seconds: '[V]' at character 18 of "
        "'max(w.x, window=1[V]:2)'")


def test_window_bounds_may_be_signed():
    assert value("min(w.x, window=+0.25:0.75)") == 0.5
    t = TRI_T - 2.0  # a run from -2 to 2 s
    assert value("max(w.x, window=-1.75:-1.25)", t) == 1.5
    assert value("integral(w.x, window=-2:0)", t) == 2.0
    assert value("at(w.x, -1.5)", t) == 1.0


# ---------------------------------------------------------------- each function, by hand
def test_at_interpolates_linearly():
    assert value("at(w.x, 0.25)") == 0.5
    assert value("at(w.x, 2.5[s])") == -1.0
    assert value("at(w.x, 3)") == -2.0  # a sample time gives the sample


def test_mean_rms_integral_of_the_triangle():
    # Over one period: mean 0, integral 0, RMS A/sqrt(3) for a triangle of amplitude A.
    assert value("mean(w.x)") == 0.0
    assert value("integral(w.x)") == 0.0
    assert value("rms(w.x)") == pytest.approx(2 / math.sqrt(3), rel=1e-15)  # float rounding
    # The positive half: area 2 V.s, mean 1 V over [0, 2].
    assert value("integral(w.x, window=0:2)") == 2.0
    assert value("mean(w.x, window=0:2)") == 1.0
    assert value("integral(abs(w.x))") == 4.0
    # [0.5, 1.5] around the peak: x = 2 - 2|t - 1|, area = 1.5 V.s, mean 1.5 V.
    assert value("integral(w.x, window=0.5:1.5)") == 1.5
    assert value("mean(w.x, window=0.5:1.5)") == 1.5
    # RMS on [0, 1] of the ramp 2t: sqrt(int 4t^2 dt) = 2/sqrt(3).
    assert value("rms(w.x, window=0:1)") == pytest.approx(2 / math.sqrt(3), rel=1e-15)


def test_time_above_interpolates_the_crossings():
    # x > 1 on (0.5, 1.5); x > -1 on [0, 2.5) and (3.5, 4].
    assert value("time_above(w.x, 1)") == 1.0
    assert value("time_above(w.x, -1)") == 3.0
    assert value("time_above(w.x, 5)") == 0.0
    assert value("time_above(w.x, 1, window=1.25:4)") == 0.25
    assert value("time_above(-w.x, 1[V])") == 1.0


def test_first_time_is_the_first_instant_the_condition_holds():
    assert value("first_time(w.x < -1)") == 2.5
    assert value("first_time(w.x >= 2)") == 1.0
    assert value("first_time(w.x > 1, window=1.25:4)") == 1.25
    assert math.isnan(value("first_time(w.x > 2)"))  # never strictly above the peak
    assert value("first_time(w.x < -1 and time > 3)") == 3.0
    assert value("first_time(w.x > 1.5 or w.x < -1.5)") == 0.75
    assert value("first_time(not w.x < 1)") == 0.5


def test_settle_time_is_where_the_condition_holds_to_the_end():
    # |x| < 1 holds on (3.5, 4] (and before 0.5, and on (1.5, 2.5)).
    assert value("settle_time(abs(w.x) < 1)") == 3.5
    assert value("settle_time(w.x <= 0, window=2:4)") == 2.0  # holds from the start
    assert math.isnan(value("settle_time(w.x > 1)"))  # does not hold at the end
    assert value("settle_time(abs(w.x) < 1, window=:3.9)") == 3.5


def test_duration_of_a_compound_condition():
    # x > 1 on (0.5, 1.5); x < -1 on (2.5, 3.5).
    assert value("duration(w.x > 1 or w.x < -1)") == 2.0
    assert value("duration(w.x > 1 and time > 1.25)") == 0.25
    assert value("duration(not (w.x > 1))") == 3.0


def test_nonuniform_grid_gives_the_same_piecewise_linear_answers():
    # The same triangle on a non-uniform grid that keeps its corners.
    t = np.array([0.0, 0.3, 1.0, 1.25, 2.0, 3.0, 3.9, 4.0])
    x = np.interp(t, TRI_T, TRI_X)
    columns = {"w.x": x}
    assert value("integral(abs(w.x))", t, columns) == pytest.approx(4.0, abs=1e-15)
    assert value("rms(w.x)", t, columns) == pytest.approx(2 / math.sqrt(3), rel=1e-15)
    assert value("time_above(w.x, 1)", t, columns) == pytest.approx(1.0, abs=1e-15)
    assert value("first_time(w.x < -1)", t, columns) == pytest.approx(2.5, abs=1e-15)
    assert value("settle_time(abs(w.x) < 1)", t, columns) == pytest.approx(3.5, abs=1e-15)
    assert value("max(w.x, window=1.1:3.95)", t, columns) == pytest.approx(1.8, abs=1e-15)


def test_a_step_with_a_repeated_time():
    # A step from 0 to 1 at t = 1 written as two rows at the same time.
    t = np.array([0.0, 1.0, 1.0, 2.0])
    columns = {"s.y": np.array([0.0, 0.0, 1.0, 1.0])}
    units = {"s.y": None}
    assert value("first_time(s.y > 0.5)", t, columns, units) == 1.0
    assert value("settle_time(s.y > 0.5)", t, columns, units) == 1.0
    assert value("duration(s.y > 0.5)", t, columns, units) == 1.0
    assert value("integral(s.y)", t, columns, units) == 1.0
    assert value("max(s.y, window=0:1)", t, columns, units) == 1.0  # both rows at t = 1


def test_a_sawtooth_of_repeated_times():
    # At each whole second k < 39 the value jumps from -1 to +1 (two rows at t = k), then
    # falls back to -1 at k + 1: above 0 on (k, k + 0.5), above 0.5 on (k, k + 0.25).
    t = np.concatenate([np.repeat(np.arange(39.0), 2), [39.0]])
    y = np.concatenate([np.tile([-1.0, 1.0], 39), [-1.0]])
    columns, units = {"s.y": y}, {"s.y": None}
    assert value("duration(s.y > 0)", t, columns, units) == 19.5
    assert value("time_above(s.y, 0.5)", t, columns, units) == 39 * 0.25
    assert value("settle_time(s.y < 0.5)", t, columns, units) == 38.25
    assert value("first_time(s.y > 0.5, window=10.3:)", t, columns, units) == 11.0
    assert value("integral(s.y)", t, columns, units) == 0.0
    assert value("final(s.y, window=0:20)", t, columns, units) == 1.0  # the later row


def test_a_touch_is_found_at_the_crossing_itself():
    # x = c holds at one instant only. Interpolating x - c at its computed crossing gives
    # -1.4e-17, not 0: the crossing point is set to exactly 0 so that it holds there.
    t = np.array([0.0, 0.1, 0.7])
    columns = {"a.x": np.array([0.0, 0.3, 0.9])}
    assert value("first_time(a.x >= 0.394 and a.x <= 0.394)", t, columns, {}) == \
        pytest.approx(0.194, abs=1e-15)  # the crossing time as computed: 0.194 + 3e-17
    assert value("duration(a.x >= 0.394 and a.x <= 0.394)", t, columns, {}) == 0.0


def test_strict_and_non_strict_differ_at_the_extremes():
    assert math.isnan(value("first_time(w.x < -2)"))
    assert value("first_time(w.x <= -2)") == 3.0
    assert math.isnan(value("first_time(w.x > 2)"))
    assert value("first_time(w.x >= 2)") == 1.0
    assert value("settle_time(w.x <= 0)") == 2.0
    assert value("settle_time(w.x < 0.5, window=2:)") == 2.0


def test_either_side_of_a_comparison_may_be_a_number_or_a_signal():
    assert value("first_time(1 < w.x)") == 0.5
    seconds = {"w.x": "s"}  # compared with time
    # x - t is 0, 1, -2, -5, -4 at the samples: positive on (0, 4/3).
    assert value("first_time(w.x > time)", units=seconds) == 0.0
    assert value("duration(w.x > time)", units=seconds) == pytest.approx(4 / 3, abs=1e-15)
    # t - x - 2 is -2, -3, 0, 3, 2: zero at t = 2, positive after.
    assert value("first_time(time > w.x + 2)", units=seconds) == 2.0
    # x - t/2 is 0, 1.5, -1, -3.5, -2: positive on (0, 1.6).
    assert value("time_above(w.x, 0.5 * time)", units=seconds) == pytest.approx(1.6,
                                                                                 abs=1e-15)


def test_the_instant_between_two_rows_at_one_time_is_no_interval():
    # Jumping from -1 to +1 at t = 1, -0.5 < y < 0.5 holds at no time (the mid-point of
    # the two rows, 0, is not a value the signal takes).
    t = np.array([0.0, 1.0, 1.0, 2.0])
    columns = {"s.y": np.array([-1.0, -1.0, 1.0, 1.0])}
    assert math.isnan(value("first_time(s.y > -0.5 and s.y < 0.5)", t, columns, {}))
    assert value("duration(s.y > -0.5 and s.y < 0.5)", t, columns, {}) == 0.0
    assert value("settle_time(s.y > 0.5)", t, columns, {}) == 1.0


def test_a_steep_ramp_crossing():
    t = np.array([0.0, 1.0, 1.001, 2.0])
    columns = {"s.y": np.array([0.0, 0.0, 1.0, 1.0])}
    assert value("first_time(s.y >= 0.25)", t, columns, {}) == pytest.approx(1.00025, abs=1e-15)


# ---------------------------------------------------------------- elementwise arithmetic
def test_arithmetic_of_several_signals():
    t = np.array([0.0, 1.0, 2.0])
    columns = {"m.tau": np.array([0.0, 3.0, -6.0]), "m.i": np.array([1.0, 2.0, 4.0])}
    units = {"m.tau": "N.m", "m.i": "A"}
    assert value("max(abs(m.tau) / 1.2)", t, columns, units) == 5.0
    assert value("max(m.tau / m.i)", t, columns, units) == 1.5
    assert value("min(m.tau - 2 * abs(m.tau) + 1)", t, columns, units) == -17.0
    assert value("final(-m.tau)", t, columns, units) == 6.0
    assert value("max(m.i) - min(m.i)", t, columns, units) == 3.0
    assert value("max(m.i - mean(m.i))", t, columns, units) == 4.0 - 2.25
    assert value("3 * 2 - 1", t, columns, units) == 5.0


def test_unary_signs():
    assert value("final(+w.x, window=0:1)") == 2.0
    assert value("final(-w.x, window=0:1)") == -2.0
    assert value("final(--w.x, window=0:1)") == 2.0
    assert value("final(-+-w.x, window=0:1)") == 2.0
    assert value("max(w.x) * -1") == -2.0


def test_reductions_of_a_number():
    assert value("max(3)") == 3.0
    assert value("at(2, 1)") == 2.0
    assert value("integral(2)") == 8.0  # over the 4 s of the run
    assert value("rms(-2)") == 2.0
    assert value("first_time(time > 1.5)") == 1.5
    assert value("time_above(1, 0)") == 4.0


def test_division_by_zero_follows_ieee():
    t = np.array([0.0, 1.0])
    columns = {"a.x": np.array([1.0, 1.0]), "a.z": np.array([0.0, 0.0])}
    assert value("max(a.x / a.z)", t, columns, {}) == math.inf
    assert math.isnan(value("max(a.z / a.z)", t, columns, {}))
    assert value("1 / 0", t, columns, {}) == math.inf


def test_quoted_column_names():
    t = np.array([0.0, 1.0])
    columns = {"2nd.q[1]": np.array([1.0, 3.0])}
    assert value("max('2nd.q[1]')", t, columns, {}) == 3.0
    assert parse_metric("m=max('2nd.q[1]')").columns() == frozenset({"2nd.q[1]"})
    # An instance name may start with a digit when it holds a letter.
    assert parse_metric("m=max(2nd.q)").columns() == frozenset({"2nd.q"})


def test_boolean_and_integer_columns_are_numbers():
    t = np.array([0.0, 1.0, 2.0])
    columns = {"d.saturated": np.array([False, True, True]), "d.n": [0, 3, 1]}
    assert value("integral(d.saturated)", t, columns, {}) == 1.5
    assert value("max(-d.saturated)", t, columns, {}) == 0.0
    assert value("first_time(d.saturated > 0.5)", t, columns, {}) == 0.5
    assert value("mean(d.n / 2)", t, columns, {}) == 0.875


def test_at_the_ends_and_on_a_run_of_one_sample():
    assert value("at(w.x, 0)") == 0.0
    assert value("at(w.x, 4)") == 0.0
    assert value("at(w.x, 1)") == 2.0
    one = np.array([3.0])
    assert value("at(a.x, 3)", one, {"a.x": np.array([7.0])}, {}) == 7.0
    assert value("max(a.x)", one, {"a.x": np.array([7.0])}, {}) == 7.0
    assert value("mean(a.x)", one, {"a.x": np.array([7.0])}, {}) == 7.0
    assert value("rms(a.x)", one, {"a.x": np.array([-7.0])}, {}) == 7.0
    assert value("integral(a.x)", one, {"a.x": np.array([7.0])}, {}) == 0.0
    assert value("settle_time(a.x > 1)", one, {"a.x": np.array([7.0])}, {}) == 3.0
    assert value("first_time(a.x > 1)", one, {"a.x": np.array([7.0])}, {}) == 3.0


def test_no_numpy_warnings_from_plateaus_zero_spans_or_infinities():
    import warnings

    t = np.array([0.0, 1.0, 1.0, 2.0, 3.0])
    columns = {"a.x": np.array([1.0, 1.0, 1.0, math.inf, 1.0]),
               "a.z": np.array([0.0, 0.0, 2.0, 2.0, 0.0])}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = evaluate(parse_metrics([
            "a=duration(a.z > 1)", "b=first_time(a.z >= 2)", "c=at(a.x, 1.5)",
            "d=max(a.z / a.z)", "e=settle_time(a.x > 0)", "f=at(a.z, 1)",
            "g=time_above(a.x, 1)", "h=min(a.x - a.x)", "i=integral(a.z, window=0.5:1.5)",
            "j=at(a.z, 0)", "k=max(a.x / a.z)", "l=max(a.z * 1e308)", "m=1 / 0",
            "n=at(a.huge, 0.5)",
        ]), t, {**columns, "a.huge": np.array([-1e308, 1e308, 1e308, 0.0, 0.0])}, {})
    assert got["a"][0] == 1.5 and got["b"][0] == 1.0 and got["c"][0] == math.inf
    assert math.isnan(got["d"][0])  # 0/0 at the samples where z is 0
    assert got["e"][0] == 0.0 and got["f"][0] == 0.0
    assert got["g"][0] == 2.0  # the straight lines to and from inf are above 1
    assert math.isnan(got["h"][0])  # inf - inf
    assert got["i"][0] == 1.0
    assert got["j"][0] == 0.0 and got["k"][0] == math.inf and got["l"][0] == math.inf
    assert got["m"][0] == math.inf and got["n"][0] == math.inf  # -1e308 + 2e308/2


# ---------------------------------------------------------------- NaN
def test_nan_in_the_window_gives_nan():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    columns = {"a.x": np.array([0.0, math.nan, 1.0, 2.0])}
    for expression in ("max(a.x)", "integral(a.x)", "final(a.x)", "rms(a.x)",
                       "first_time(a.x > 0.5)", "time_above(a.x, 0)", "at(a.x, 0.5)"):
        assert math.isnan(value(expression, t, columns, {})), expression
    # A window that avoids the NaN (and an exact sample next to it) is a number.
    assert value("max(a.x, window=2:3)", t, columns, {}) == 2.0
    assert value("at(a.x, 2)", t, columns, {}) == 1.0
    assert value("first_time(a.x > 1.5, window=2:)", t, columns, {}) == 2.5


def test_a_nan_next_to_the_first_sample_does_not_leak_into_it():
    t = np.array([0.0, 1.0, 2.0])
    columns = {"a.x": np.array([5.0, math.nan, 1.0])}
    assert value("at(a.x, 0)", t, columns, {}) == 5.0
    assert value("at(a.x, 2)", t, columns, {}) == 1.0
    assert math.isnan(value("at(a.x, 1.5)", t, columns, {}))


def test_a_window_the_run_does_not_cover_is_nan_with_a_note():
    metrics = parse_metrics(["late=max(w.x, window=3:6)", "tail=at(w.x, 5)",
                             "ok=max(w.x)"])
    problems: list[str] = []
    result = evaluate(metrics, TRI_T, {"w.x": TRI_X}, {"w.x": "V"}, problems=problems)
    assert math.isnan(result["late"][0]) and math.isnan(result["tail"][0])
    assert result["ok"] == (2.0, "V")
    assert problems == [
        "--metric: metric 'late' is NaN: window 3:6 s is not inside the run (0 to 4 s)",
        "--metric: metric 'tail' is NaN: time 5 s is not inside the run (0 to 4 s)",
    ]


def test_an_open_window_starting_after_the_run_is_nan():
    problems: list[str] = []
    result = evaluate(parse_metrics(["m=max(w.x, window=6:)", "n=min(w.x, window=:-1)"]),
                      TRI_T, {"w.x": TRI_X}, {}, problems=problems)
    assert math.isnan(result["m"][0]) and math.isnan(result["n"][0])
    assert problems == [
        "--metric: metric 'm' is NaN: window 6:4 s is not inside the run (0 to 4 s)",
        "--metric: metric 'n' is NaN: window 0:-1 s is not inside the run (0 to 4 s)",
    ]


def test_a_window_end_within_rounding_of_the_run_end_is_the_end():
    t = TRI_T * (1 - 1e-13)  # the run ended at 3.9999999999996 s
    assert value("final(w.x, window=3:4)", t) == 0.0
    # The slack is 1e-9 s * max(1, |t|): 1e-9 s at t = 0.
    assert value("at(w.x, -0.5e-9)") == 0.0
    assert math.isnan(value("at(w.x, -1.5e-9)"))
    assert value("at(w.x, 4.000000003)", TRI_T) == 0.0  # 4e-9 s of slack at 4 s
    assert math.isnan(value("at(w.x, 4.000000005)", TRI_T))


def test_an_empty_run_gives_nan():
    problems: list[str] = []
    result = evaluate(parse_metrics(["m=max(w.x)", "n=at(w.x, 0)"]), np.empty(0),
                      {"w.x": np.empty(0)}, {}, problems=problems)
    assert math.isnan(result["m"][0]) and math.isnan(result["n"][0])
    assert problems == ["--metric: metric 'm' is NaN: the run has no samples",
                        "--metric: metric 'n' is NaN: the run has no samples"]


# ---------------------------------------------------------------- units
def test_units_of_each_function():
    units = {"a.U": "V", "a.w": "rad/s", "a.acc": "m/s2"}
    for function in ("max", "min", "range", "final", "mean", "rms"):
        assert unit(f"{function}(a.U)", units) == "V"
    assert unit("at(a.U, 1)", units) == "V"
    assert unit("integral(a.U)", units) == "V.s"
    assert unit("integral(a.w)", units) == "rad"
    assert unit("integral(a.acc)", units) == "m/s"
    for expression in ("time_above(a.U, 1)", "first_time(a.U > 1)",
                       "settle_time(a.U < 1)", "duration(a.U < 1)"):
        assert unit(expression, units) == "s"


def test_units_compose_in_products_and_quotients():
    units = {"m.tau": "N.m", "m.i": "A", "m.U": "V", "m.k": "N.m/A", "m.n": None}
    assert unit("max(m.tau / m.i)", units) == "N.m/A"
    assert unit("max(m.k * m.i)", units) == "N.m"
    assert unit("max(m.tau / m.k)", units) == "A"
    assert unit("max(m.tau / 1.2[N.m])", units) == unit("max(m.n)", units) is None
    assert unit("max(abs(m.tau) / 1.2)", units) == "N.m"
    assert unit("max(m.U * time)", units) == "V.s"
    assert unit("max(1 / time)", units) == "1/s"
    assert unit("max(m.U / (m.i * time))", units) == "V/(A.s)"
    assert unit("max(m.U) / max(m.U)", units) is None
    assert unit("max(m.tau * m.tau)", units) == "N2.m2"


def test_unit_names_are_parsed_symbol_by_symbol():
    assert unit("max(a.x)", {"a.x": "m.m"}) == "m2"
    assert unit("max(a.x)", {"a.x": "kg.m2/s2"}) == "kg.m2/s2"
    assert unit("max(a.x * time)", {"a.x": "V/(A.s)"}) == "V/A"
    assert unit("integral(a.x)", {"a.x": "1/s"}) is None
    assert unit("max(a.x)", {"a.x": "1"}) is None
    assert unit("max(a.x)", {"a.x": ""}) is None
    assert unit("max(a.x / time)", {"a.x": "m.s-1"}) == "m/s2"
    # Not the notation: one opaque symbol, equal only to itself.
    assert unit("max(a.x)", {"a.x": "kg m"}) == "kg m"
    assert unit("max(a.x)", {"a.x": "a/b/c"}) == "a/b/c"
    assert unit("max(a.x)", {"a.x": "m/(s"}) == "m/(s"
    assert unit("max(a.x - b.x)", {"a.x": "degC", "b.x": "degC"}) == "degC"


def test_a_plain_number_takes_the_other_sides_unit():
    units = {"a.U": "V"}
    assert unit("max(a.U + 1)", units) == "V"
    assert unit("max(2 * 3 + a.U)", units) == "V"  # a product of bare numbers is bare
    assert unit("max(24 - abs(a.U))", units) == "V"
    assert unit("time_above(a.U, 20)", units) == "s"
    assert unit("max(a.U) + 1[V]", units) == "V"
    assert unit("max(a.U, window=0:1) - min(a.U)", units) == "V"
    assert unit("max(a.U) - min(3)", units) == "V"  # a reduced bare number stays bare
    assert unit("max(3)", units) is None
    assert unit("integral(3)", units) == "s"


def test_unit_names_compare_by_symbols():
    assert unit("max(a.p - b.p)", {"a.p": "N.m", "b.p": "m.N"}) == "N.m"
    assert unit("max(a.v - b.v)", {"a.v": "m/s", "b.v": "m.s-1"}) == "m/s"


# ---------------------------------------------------------------- errors
@pytest.mark.parametrize(("expression", "expected"), [
    ("maxx(w.x)", "unknown function 'maxx' (known: abs, at, duration, final, first_time, "
     "integral, max, mean, min, range, rms, settle_time, time_above): 'maxx' at character "
     "1 of 'maxx(w.x)'"),
    ("max(w.x", "expected ')' closing max(: at the end of 'max(w.x'"),
    ("max(w.x))", "unexpected text after the expression: ')' at character 9 of 'max(w.x))'"),
    ("max(w.x, 2)", "max() takes 1 argument and an optional window=, got 2 in 'max(w.x, 2)'"),
    ("at(w.x)", "at() takes 2 arguments, got 1 in 'at(w.x)'"),
    ("at(w.x, 1, window=0:1)", "at() takes no window: 'window' at character 12 of "
     "'at(w.x, 1, window=0:1)'"),
    ("at(w.x, time)", "at(): the time must be a number of seconds (such as 2.5 or 2.5[s]), "
     "not 'time'"),
    ("max(w.x > 1)", "max() takes a signal or a number, not the condition 'w.x > 1'"),
    ("first_time(w.x)", "first_time() takes a condition (a comparison such as 'x < 1'), "
     "not 'w.x'"),
    ("abs(w.x)", "'abs(w.x)' is a signal over time, not one number: reduce it with max(), "
     "min(), final(), mean(), ..."),
    ("max(w.x) > 1", "'max(w.x) > 1' is a condition over time, not one number: reduce it "
     "with max(), min(), final(), mean(), ..."),
    ("max(w.x, window=5:5)", "window=5:5 of max() is empty (START must be less than END)"),
    ("max(w.x, window=5)", "expected ':' in window=START:END: ')' at character 18 of "
     "'max(w.x, window=5)'"),
    ("max(w.x, window=a:2)", "a window bound must be a number of seconds: 'a' at "
     "character 17 of 'max(w.x, window=a:2)'"),
    ("max(x)", "unknown name 'x' (a column is written INSTANCE.VARIABLE, a function as "
     "NAME(...)): 'x' at character 5 of 'max(x)'"),
    ("max(w.x == 1)", "'==' is not supported (exact equality of samples is meaningless): "
     "use <= and >= at character 9 of 'max(w.x == 1)'"),
    ("max(w.x ** 2)", "powers are not supported: multiply, or use rms() at character 9 of "
     "'max(w.x ** 2)'"),
    ("first_time(w.x > 1 & w.x < 2)", "use 'and' instead of '&' at character 20 of "
     "'first_time(w.x > 1 & w.x < 2)'"),
    ("first_time(0 < w.x < 1)", "chained comparisons are not supported (write 'a < b and "
     "b < c'): '<' at character 20 of 'first_time(0 < w.x < 1)'"),
    ("first_time(w.x and w.x > 1)", "'and' needs conditions (comparisons), not 'w.x'"),
    ("first_time(not w.x)", "'not' needs a condition (comparison), not 'w.x'"),
    ("max((w.x > 1) + 1)", "'+' needs numbers, not the condition 'w.x > 1'"),
    ("max(-(w.x > 1))", "'-' needs a number, not the condition 'w.x > 1'"),
    ("first_time((w.x > 1) > 0)", "comparison '(w.x > 1) > 0' compares a condition"),
    ("max(w.x[1])", "a column cannot be subscripted or called: '[1]' at character 8 of "
     "'max(w.x[1])'"),
    ("max([V])", "a unit in brackets must follow a number: '[V]' at character 5 of "
     "'max([V])'"),
    ("max(w.x * 2[a b])", "a unit is written like [V], [N.m/A] or [rad/s2]: '[a b]' at "
     "character 12 of 'max(w.x * 2[a b])'"),
    ("max(w.x, window", "'window' is misplaced: 'window' at character 10 of "
     "'max(w.x, window'"),
    ("max()", "max() takes 1 argument and an optional window=, got 0 in 'max()'"),
    ("max(w.x) +", "the expression is incomplete: at the end of 'max(w.x) +'"),
    ("max(w.x;1)", "unexpected character ';' at character 8 of 'max(w.x;1)'"),
    ("max(w.x != 1)", "'!=' is not supported: use < or > at character 9 of 'max(w.x != 1)'"),
    ("duration(w.x > 1 | w.x < 0)", "use 'or' instead of '|' at character 18 of "
     "'duration(w.x > 1 | w.x < 0)'"),
    ("duration(!(w.x > 1))", "use 'not' instead of '!' at character 10 of "
     "'duration(!(w.x > 1))'"),
    ("abs(w.x, window=0:1)", "abs() takes no window: 'window' at character 10 of "
     "'abs(w.x, window=0:1)'"),
    ("max(w.x,)", "expected a number, a column, a function or '(': ')' at character 9 of "
     "'max(w.x,)'"),
    ("max(w.x, window=0:1,)", "expected ')' closing max(: ',' at character 20 of "
     "'max(w.x, window=0:1,)'"),
    ("max(w.x and)", "expected a number, a column, a function or '(': ')' at character "
     "12 of 'max(w.x and)'"),
    ("max(and)", "'and' is misplaced: 'and' at character 5 of 'max(and)'"),
    ("max(or)", "'or' is misplaced: 'or' at character 5 of 'max(or)'"),
    ("max(1 * not w.x)", "'not' is misplaced: 'not' at character 9 of 'max(1 * not w.x)'"),
    ("max(window)", "'window' is misplaced: 'window' at character 5 of 'max(window)'"),
    ("max('')", "empty column name: '''' at character 5 of 'max('')'"),
    ("max((w.x, 1))", "expected ')': ',' at character 9 of 'max((w.x, 1))'"),
    ("first_time(w.x or w.x > 1)", "'or' needs conditions (comparisons), not 'w.x'"),
    ("max(w.x > 1 and w.x < 2)", "max() takes a signal or a number, not the condition "
     "'w.x > 1 and w.x < 2'"),
    ("max(w.x) + w.x", "'max(w.x) + w.x' is a signal over time, not one number: reduce it "
     "with max(), min(), final(), mean(), ..."),
    ("-w.x", "'-w.x' is a signal over time, not one number: reduce it with max(), min(), "
     "final(), mean(), ..."),
    ("first_time(0 <= w.x <= 1)", "chained comparisons are not supported (write 'a < b "
     "and b < c'): '<=' at character 21 of 'first_time(0 <= w.x <= 1)'"),
    ("first_time(0 > w.x > 1)", "chained comparisons are not supported (write 'a < b "
     "and b < c'): '>' at character 20 of 'first_time(0 > w.x > 1)'"),
    ("first_time(0 >= w.x >= 1)", "chained comparisons are not supported (write 'a < b "
     "and b < c'): '>=' at character 21 of 'first_time(0 >= w.x >= 1)'"),
    ("max(time(1))", "a column cannot be subscripted or called: '(' at character 9 of "
     "'max(time(1))'"),
    ("max(w.x, window=-:1)", "a window bound must be a number of seconds: ':' at "
     "character 18 of 'max(w.x, window=-:1)'"),
])
def test_syntax_errors_name_the_source_the_metric_and_the_part(expression, expected):
    assert message(expression) == f"--metric: metric 'm': {expected}"


def test_conditions_are_named_whole_in_messages():
    assert message("max(w.x > 1 or w.x < 0)") == (
        "--metric: metric 'm': max() takes a signal or a number, not the condition "
        "'w.x > 1 or w.x < 0'")
    assert message("max(not w.x > 1)") == (
        "--metric: metric 'm': max() takes a signal or a number, not the condition "
        "'not w.x > 1'")


def test_parse_metrics_names_its_source():
    with pytest.raises(UsageError) as caught:
        parse_metrics(["a=max(w.x)", "b=maxx(w.x)"], "sweep.yaml")
    assert str(caught.value).startswith("sweep.yaml: metric 'b': unknown function 'maxx'")


def test_a_hash_inside_a_quoted_column_is_no_comment(tmp_path: Path):
    path = tmp_path / "quoted.metrics"
    path.write_text("peak = max('a#1.x')  # the # in the name stays\n"
                    "# a 'quoted' comment\nlow = min('b.y') # 'odd\n", encoding="utf-8")
    metrics = read_metric_file(path)
    assert [(m.name, m.expression, m.source) for m in metrics] == [
        ("peak", "max('a#1.x')", f"{path}:1"), ("low", "min('b.y')", f"{path}:3")]
    assert metrics[0].columns() == frozenset({"a#1.x"})


def test_errors_from_a_file_name_the_line(tmp_path: Path):
    path = tmp_path / "bad.metrics"
    path.write_text("# header\n\nok = max(w.x)\n  broken = maxx(w.x)  # comment\n")
    with pytest.raises(UsageError) as caught:
        read_metric_file(path)
    assert str(caught.value) == (
        f"{path}:4: metric 'broken': unknown function 'maxx' (known: abs, at, duration, "
        "final, first_time, integral, max, mean, min, range, rms, settle_time, "
        "time_above): 'maxx' at character 1 of 'maxx(w.x)'")


def test_not_name_equals_expression():
    for spec, shown in (("max(w.x)", "max(w.x)"), ("1a=max(w.x)", "1a=max(w.x)"),
                        ("a b=max(w.x)", "a b=max(w.x)")):
        with pytest.raises(UsageError) as caught:
            parse_metric(spec)
        assert str(caught.value) == (f"--metric: '{shown}' is not NAME=EXPR (NAME is "
                                     "letters, digits, '_')")
    assert message("") == "--metric: metric 'm': the expression is empty"


def test_a_name_defined_twice(tmp_path: Path):
    with pytest.raises(UsageError, match=r"^--metric: metric 'a' is defined twice "
                                         r"\(first at --metric\)$"):
        parse_metrics(["a=max(w.x)", "a=min(w.x)"])
    path = tmp_path / "twice.metrics"
    path.write_text("a = max(w.x)\na = min(w.x)\n")
    with pytest.raises(UsageError) as caught:
        read_metric_file(path)
    assert str(caught.value) == (f"{path}:2: metric 'a' is defined twice "
                                 f"(first at {path}:1)")


def test_an_unreadable_metric_file(tmp_path: Path):
    with pytest.raises(UsageError, match=r"nothing\.metrics: cannot read the metric file"):
        read_metric_file(tmp_path / "nothing.metrics")


def test_incompatible_units_are_refused():
    units = {"a.U": "V", "a.i": "A", "a.n": None}
    cases = [
        ("max(a.U + a.i)", "'a.U + a.i' adds or subtracts V ('a.U') and A ('a.i')"),
        ("max(a.U) - 1[A]", "'max(a.U) - 1[A]' adds or subtracts V ('max(a.U)') and A "
         "('1[A]')"),
        ("first_time(a.U > a.i)", "'a.U > a.i' compares V ('a.U') and A ('a.i')"),
        ("time_above(a.U, 1[A])", "'time_above(a.U, 1[A])' compares V ('a.U') and A "
         "('1[A]')"),
        ("max(a.U + a.n)", "'a.U + a.n' adds or subtracts V ('a.U') and a plain number "
         "('a.n')"),
        ("max(a.n + a.U)", "'a.n + a.U' adds or subtracts a plain number ('a.n') and V "
         "('a.U')"),
        ("max(2[V] * 3 + a.i)", "'2[V] * 3 + a.i' adds or subtracts V ('2[V] * 3') and A "
         "('a.i')"),
        ("max(a.U) + -1[A]", "'max(a.U) + -1[A]' adds or subtracts V ('max(a.U)') and A "
         "('-1[A]')"),
        ("max(a.U + -a.i)", "'a.U + -a.i' adds or subtracts V ('a.U') and A ('-a.i')"),
        ("max((a.U + a.i) * 2)", "'a.U + a.i' adds or subtracts V ('a.U') and A ('a.i')"),
        ("max(2 * (a.U - a.i))", "'a.U - a.i' adds or subtracts V ('a.U') and A ('a.i')"),
        ("max(-(a.U - a.i))", "'a.U - a.i' adds or subtracts V ('a.U') and A ('a.i')"),
        ("first_time(a.U > 1 and a.U > a.i)", "'a.U > a.i' compares V ('a.U') and A "
         "('a.i')"),
        ("max(abs(a.U) + abs(a.i))", "'abs(a.U) + abs(a.i)' adds or subtracts V "
         "('abs(a.U)') and A ('abs(a.i)')"),
        ("max(a.U) + time_above(a.U, 1)", "'max(a.U) + time_above(a.U, 1)' adds or "
         "subtracts V ('max(a.U)') and s ('time_above(a.U, 1)')"),
        ("max(a.U) + at(a.i, 1)", "'max(a.U) + at(a.i, 1)' adds or subtracts V "
         "('max(a.U)') and A ('at(a.i, 1)')"),
        ("max(2 * a.U + a.i)", "'2 * a.U + a.i' adds or subtracts V ('2 * a.U') and A "
         "('a.i')"),
    ]
    for expression, expected in cases:
        metric = parse_metric(f"m={expression}")
        with pytest.raises(UsageError) as caught:
            check_metrics([metric], units)
        assert str(caught.value) == f"--metric: metric 'm': {expected}"
        with pytest.raises(UsageError) as again:
            evaluate([metric], TRI_T, dict.fromkeys(units, TRI_X), units)
        assert str(again.value) == str(caught.value)
        with pytest.raises(UsageError) as again:
            result_units([metric], units)
        assert str(again.value) == str(caught.value)


def test_check_names_an_unknown_column_with_a_suggestion():
    metrics = parse_metrics(["fine=max(rotation.U)", "typo=max(rotaton.U)"])
    with pytest.raises(UsageError) as caught:
        check_metrics(metrics, {"rotation.U": "V", "stretch.U": "V"})
    assert str(caught.value) == ("--metric: metric 'typo': unknown column 'rotaton.U' "
                                 "(did you mean 'rotation.U'?)")
    with pytest.raises(UsageError) as caught:
        check_metrics(parse_metrics(["m=max(zz.q)"]), {"rotation.U": "V"})
    assert str(caught.value) == "--metric: metric 'm': unknown column 'zz.q'"
    check_metrics(metrics[:1], {"rotation.U": "V"})  # no error


def test_evaluate_names_a_column_missing_from_the_run():
    with pytest.raises(UsageError) as caught:
        evaluate([parse_metric("m=max(a.x)")], TRI_T, {}, {})
    assert str(caught.value) == ("--metric: metric 'm': unknown column 'a.x' "
                                 "(not in this run's results)")


def test_check_refuses_windows_outside_the_planned_run():
    metrics = parse_metrics(["m=max(a.x, window=10:16)"])
    with pytest.raises(UsageError) as caught:
        check_metrics(metrics, {"a.x": None}, start_time=0.0, stop_time=15.0)
    assert str(caught.value) == ("--metric: metric 'm': time 16 s is outside the run "
                                 "(0 to 15 s)")
    with pytest.raises(UsageError, match=r"time -1 s is outside the run \(0 to \? s\)"):
        check_metrics(parse_metrics(["m=at(a.x, -1)"]), {"a.x": None}, start_time=0.0)
    check_metrics(metrics, {"a.x": None}, start_time=0.0, stop_time=16.0)
    check_metrics(metrics, {"a.x": None})  # the span unknown: checked per run
    # Bounds on the run's ends, and within rounding of them, are inside.
    check_metrics(parse_metrics(["m=max(a.x, window=0:15)", "n=at(a.x, 0)"]),
                  {"a.x": None}, start_time=0.0, stop_time=15.0)
    check_metrics(parse_metrics(["m=max(a.x, window=2:15.000000001)"]), {"a.x": None},
                  start_time=2.0, stop_time=15.0)
    # A window inside an expression is checked as well.
    for nested in ("m=max(a.x) - max(a.x, window=10:16)", "m=2 * abs(at(a.x, 16))",
                   "m=first_time(a.x > max(a.x, window=:16))"):
        with pytest.raises(UsageError, match="time 16 s is outside the run"):
            check_metrics(parse_metrics([nested]), {"a.x": None}, start_time=0.0,
                          stop_time=15.0)


# ---------------------------------------------------------------- security
@pytest.mark.parametrize("expression", [
    "__import__('os')",
    "max(__import__('os').system('touch /tmp/metrics_pwned'))",
    "max((w.x).real)",
    "max(w.x.__class__)",
    "max(w.x[0])",
    "max(lambda: 1)",
    "max([x for x in w.x])",
    "max({w.x})",
    "max(eval('1'))",
    "max(open('/etc/passwd'))",
    "max(w.x if w.x else w.x)",
    "max(\"w.x\")",
    "max(w.x, key=abs)",
    "max(*w.x)",
    "max(w.x); import os",
    "max(w.x)\nimport os",
])
def test_code_is_never_run(expression, tmp_path: Path):
    with pytest.raises(UsageError):
        metric = parse_metric(f"m={expression}")
        # A dotted name is only ever a key of the columns mapping.
        evaluate([metric], TRI_T, {"w.x": TRI_X}, {"w.x": "V"})
    assert not Path("/tmp/metrics_pwned").exists()


def test_nesting_is_bounded():
    deep = "max(" + "(" * 200 + "w.x" + ")" * 200 + ")"
    assert "nested deeper than 25 levels" in message(deep)
    assert "nested deeper than 25 levels" in message("max(" + "-" * 3000 + "w.x)")
    assert "nested deeper than 25 levels" in message(
        "first_time(" + "not " * 900 + "w.x > 1)")
    assert "nested deeper than 25 levels" in message("max(w.x)" + " + 1" * 100)
    assert "nested deeper than 25 levels" in message("max(w.x)" + " * 1" * 100)
    assert value("max(w.x)" + " + 0" * 20) == 2.0
    longest = "max(w.x) + 0." + "0" * (4000 - len("max(w.x) + 0."))
    assert value(longest) == 2.0  # 4000 characters
    assert message(longest + "0").endswith("longer than 4000 characters")
    assert message("max(w.x) + " + "1 + " * 1000 + "1") == (
        "--metric: metric 'm': the expression is longer than 4000 characters")


def test_the_nesting_limit_is_exact_and_siblings_do_not_add_up():
    # The whole expression and max()'s argument are two levels; 23 parentheses make 25.
    assert value("max(" + "(" * 23 + "w.x" + ")" * 23 + ")") == 2.0
    assert "nested deeper" in message("max(" + "(" * 24 + "w.x" + ")" * 24 + ")")
    assert value("max(w.x)" + " + 0" * 24) == 2.0  # 1 + 24 levels
    assert "nested deeper" in message("max(w.x)" + " + 0" * 25)
    assert value("max(w.x)" + " * 1" * 24) == 2.0
    assert value("max(" + "-" * 22 + "w.x)") == 2.0  # 22 signs: +x
    assert "nested deeper" in message("max(" + "-" * 24 + "w.x)")
    # Thirty operands each five levels deep (parenthesis, not, -, *, +): a level is
    # given back when its part ends. not (-x * 1 + 0 < -1) is x <= 1: 3 s of the 4.
    operand = "(not -w.x * 1 + 0 < -1)"
    assert value("duration(" + " and ".join([operand] * 30) + ")") == 3.0
    assert value(" + ".join(["max(((w.x)))"] * 20)) == 40.0


def test_a_long_word_is_tokenized_in_linear_time():
    # 3990 letters without a dot: neither a column nor a known name, refused at once.
    assert message("a" * 3990).startswith("--metric: metric 'm': unknown name 'aaaa")


def test_metrics_survive_pickling():
    # Sweeps send metrics to worker processes.
    import pickle

    metric = parse_metric("m=first_time(abs(w.x) > 1.5[V] and time > 0.1)", "f.metrics:3")
    again = pickle.loads(pickle.dumps(metric))
    assert again == metric and again.source == "f.metrics:3"
    assert evaluate([again], TRI_T, {"w.x": TRI_X}, {"w.x": "V"}) == {"m": (0.75, "s")}


# ---------------------------------------------------------------- properties
finite = st.floats(-1e3, 1e3, allow_nan=False)


@st.composite
def polylines(draw):
    """A piecewise-linear signal: strictly increasing times in [0, 10] s on a 0.1 ms grid
    (as result times are: arbitrary floats would let the reference np.interp overflow on
    spans of 1e-306 s) and values."""
    count = draw(st.integers(2, 12))
    ticks = draw(st.lists(st.integers(0, 100_000), min_size=count, max_size=count,
                          unique=True))
    times = [tick * 1e-4 for tick in sorted(ticks)]
    values = draw(st.lists(finite, min_size=len(times), max_size=len(times)))
    return np.array(times), np.array(values)


@settings(max_examples=60, deadline=None)
@given(polylines(), st.floats(0, 1), st.floats(0, 1))
def test_max_over_a_window_is_the_max_of_its_ends_and_interior_samples(line, u, v):
    t, x = line
    start = float(t[0] + min(u, v) * (t[-1] - t[0]))
    end = float(t[0] + max(u, v) * (t[-1] - t[0]))
    if not start < end:
        return
    expected_values = [np.interp(start, t, x), np.interp(end, t, x)]
    expected_values += list(x[(t > start) & (t < end)])
    metric = parse_metric(f"m=max(a.x, window={start!r}:{end!r})")
    got = evaluate([metric], t, {"a.x": x}, {})["m"][0]
    # np.interp rounds differently (measured: at most 1 ulp of 1e3, 1.2e-13).
    assert got == pytest.approx(max(expected_values), abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(polylines())
def test_integral_is_the_exact_area_of_the_polyline(line):
    t, x = line
    # Area of each trapezoid, split into a rectangle and a triangle.
    area = sum((t1 - t0) * (min(x0, x1) + abs(x1 - x0) / 2)
               for t0, t1, x0, x1 in zip(t[:-1], t[1:], x[:-1], x[1:], strict=True))
    got = evaluate(parse_metrics(["i=integral(a.x)", "m=mean(a.x)"]), t, {"a.x": x}, {})
    assert got["i"][0] == pytest.approx(area, rel=1e-12, abs=1e-9)  # measured 2e-13
    assert got["m"][0] == pytest.approx(area / (t[-1] - t[0]), rel=1e-12, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.1, 10), st.floats(-5, 5), st.integers(2, 30), st.floats(0, 1))
@example(1.0, 1.0, 2, 0.9999999999999999)  # the threshold rounds onto the last value
def test_a_linear_ramp_has_closed_form_answers(slope, offset, count, level):
    # x = slope * t + offset on [0, 2], sampled at `count` random-free uniform points.
    t = np.linspace(0.0, 2.0, count)
    x = slope * t + offset
    threshold = offset + level * slope * 2.0  # crossed at t = 2 level
    columns = {"r.x": x}
    got = evaluate(parse_metrics([
        f"above=time_above(r.x, {threshold!r})", f"first=first_time(r.x >= {threshold!r})",
        f"settle=settle_time(r.x > {threshold!r})", "rms=rms(r.x)", "at=at(r.x, 1.3)",
        "mean=mean(r.x, window=0.5:1.5)",
    ]), t, columns, {})
    crossing = 2.0 * level
    assert got["above"][0] == pytest.approx(2.0 - crossing, abs=1e-9)  # measured 4e-16
    assert got["first"][0] == pytest.approx(crossing, abs=1e-9)
    if threshold < x[-1]:  # a level within rounding of 1 can round onto the last value,
        # where `x > threshold` no longer holds at the end (settle_time is then NaN)
        assert got["settle"][0] == pytest.approx(crossing, abs=1e-9)
    else:
        assert math.isnan(got["settle"][0])
    # RMS of a + b t on [0, 2]: sqrt((a^2 2 + a b 4 + b^2 8/3) / 2).
    rms = math.sqrt((offset**2 * 2 + offset * slope * 4 + slope**2 * 8 / 3) / 2)
    assert got["rms"][0] == pytest.approx(rms, rel=1e-9)
    assert got["at"][0] == pytest.approx(slope * 1.3 + offset, rel=1e-12, abs=1e-12)
    assert got["mean"][0] == pytest.approx(slope + offset, rel=1e-12, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(polylines(), st.floats(-1e3, 1e3))
def test_duration_above_and_not_above_fill_the_window(line, threshold):
    t, x = line
    got = evaluate(parse_metrics([f"a=time_above(a.x, {threshold!r})",
                                  f"b=duration(a.x <= {threshold!r})"]),
                   t, {"a.x": x}, {})
    assert got["a"][0] + got["b"][0] == pytest.approx(t[-1] - t[0], rel=1e-12)


# ---------------------------------------------------------------- arm2's default metrics
DEFAULT_METRICS = Path(__file__).resolve().parents[3] / "ssp" / "arm2" / "default.metrics"
DRIVES = ("rotation", "stretch", "lateral", "vertical")
#: Rest thresholds of default.metrics [rad/s for rotation, m/s for the screw joints].
REST_SPEED = {"rotation": 1e-3, "stretch": 1e-4, "lateral": 1e-4, "vertical": 1e-4}
#: U_max / R of the shipped drives: the stall current at the supply [A].
STALL_CURRENT = 24.0 / 1.0


@pytest.fixture(scope="module")
def arm2_run(arm2_ssp: Path, tmp_path_factory: pytest.TempPathFactory):
    """The Table-1 run of arm2: (the CSV as read by pandas, the result's units)."""
    import pandas

    from orchestrator import simulate

    csv = tmp_path_factory.mktemp("metrics") / "arm2.csv"
    result = simulate(arm2_ssp, output=csv)
    return pandas.read_csv(csv), result.units


def _settle(t: np.ndarray, speed: np.ndarray, threshold: float) -> float:
    """Time from which ``speed < threshold`` to the end, by a backward scan of the samples
    (the linear crossing after the last sample at or above the threshold)."""
    last = len(t) - 1
    while last >= 0 and speed[last] < threshold:
        last -= 1
    if last < 0:
        return float(t[0])
    s0, s1 = speed[last], speed[last + 1]
    return float(t[last] + (t[last + 1] - t[last]) * (s0 - threshold) / (s0 - s1))


@pytest.mark.integration
def test_arm2_default_metrics_on_the_table1_run(arm2_run):
    frame, units = arm2_run
    metrics = read_metric_file(DEFAULT_METRICS)
    check_metrics(metrics, units, start_time=0.0, stop_time=15.0)
    got = evaluate(metrics, frame["time"].to_numpy(),
                   {name: frame[name].to_numpy() for name in frame.columns}, units)
    assert len(got) == len(metrics) == 35
    t = frame["time"].to_numpy()
    for drive in DRIVES:
        joint_unit = "rad" if drive == "rotation" else "m"
        peak = frame[f"{drive}.peak_U"].iloc[-1]
        assert got[f"peak_U_{drive}"] == (peak, "V")
        assert 5.0 < peak < 24.0  # every drive works, none reaches its supply
        # The servo's running peak covers the communication points' values.
        assert np.abs(frame[f"{drive}.U_applied"]).max() <= peak
        for name, output in (("saturation", "saturation_time"),
                             ("regeneration", "regeneration_time")):
            value = frame[f"{drive}.{output}"].iloc[-1]
            assert got[f"{name}_{drive}"] == (value, "s")
            assert value == 0.0  # Table 1 is a feasible plan
        energy = frame[f"{drive}.E_electrical"].iloc[-1]
        assert got[f"energy_{drive}"] == (energy, "J")
        hottest = frame[f"{drive}.T_winding"].max()
        assert got[f"T_winding_{drive}"] == (hottest, "K")
        assert 298.15 < hottest < 302.0  # warmed by its copper loss, far from T_max
        # Every drive loses some energy in its winding; its account closes (measured
        # |energy_balance| <= 1.8e-12 J, the rotation's, of 176 J). Every drive but the
        # lateral draws energy: the lateral carries the arm downhill across the body its
        # move rolls (-2.1 deg), so the arm's weight does more work on it (measured 0.156
        # J) than its winding loses (0.0021 J), and it returns 0.154 J to the supply.
        copper = frame[f"{drive}.E_copper"].iloc[-1]
        assert copper > 0.0
        if drive == "lateral":
            assert energy < 0.0 and frame[f"{drive}.E_mechanical"].iloc[-1] < -copper
        else:
            assert energy > 0.0
        assert np.abs(frame[f"{drive}.energy_balance"]).max() <= 2e-11
        error = np.abs(frame[f"planner.{drive}.q"] - frame[f"{drive}.q"]).max()
        assert got[f"track_err_{drive}"] == (error, joint_unit)
        # Within the drive's normal tracking bound (1e-3 rad / 1e-4 m), and close to the
        # drive's own peak, which it measures at its samples against its extrapolated
        # reference (measured: within 0.012 % for three drives, 0.13 % apart for
        # vertical).
        assert error < (1e-3 if drive == "rotation" else 1e-4)
        assert error == pytest.approx(frame[f"{drive}.peak_tracking_error"].iloc[-1],
                                      rel=1e-2)
    # 5 and 10 s are result times (the planner's events), so the windows need no
    # interpolation: numpy's peak-to-peak of the samples in each closed window.
    tilt = frame["body.tilt"].to_numpy()
    cross = frame["body.tilt_cross"].to_numpy()
    for start, end in ((0, 5), (5, 10), (10, 15)):
        inside = (t >= start) & (t <= end)
        assert got[f"tilt_range_{start}_{end}"] == (np.ptp(tilt[inside]), "deg")
        assert got[f"tilt_cross_range_{start}_{end}"] == (np.ptp(cross[inside]), "deg")
    # Across the line the rotation and lateral moves roll the body by degrees; the
    # vertical one not at all (it moves along the roll axis): what is left is the
    # lateral move's ring-down (measured 0.0263 deg).
    assert got["tilt_cross_range_0_5"][0] > 1.0 and got["tilt_cross_range_5_10"][0] > 1.0
    assert got["tilt_cross_range_10_15"][0] < 0.05
    # Along the line the wheel base holds the body: hundredths of a degree at most, the
    # vertical move (the hand along the line) the largest (measured 0.0169 deg).
    assert max(got[f"tilt_range_{w}"][0] for w in ("0_5", "5_10", "10_15")) < 0.05
    assert got["tilt_range_10_15"][0] > got["tilt_range_0_5"][0] > got["tilt_range_5_10"][0]
    # Rest: all four joints below their threshold from then on = the latest of the four.
    rest = max(_settle(t, np.abs(frame[f"{d}.qd"].to_numpy()), REST_SPEED[d]) for d in DRIVES)
    assert got["rest_time"] == (pytest.approx(rest, abs=1e-12), "s")  # measured 0
    # The vertical joint stops last, on its quintic (h = 0.1575 m in T = 5 s): the speed
    # 30 h/T s^2 (1-s)^2 falls below 1e-4 m/s at s = 0.98971 (bisection below), 51.4 ms
    # before 15 s; the joint tracks its plan to 5e-8 m, so within 1 ms of that.
    low, high = 0.5, 1.0
    for _ in range(60):
        middle = (low + high) / 2
        speed = 30 * 0.1575 / 5 * middle**2 * (1 - middle) ** 2
        low, high = (middle, high) if speed >= 1e-4 else (low, middle)
    assert got["rest_time"][0] == pytest.approx(10 + 5 * low, abs=1e-3)
    for joint in DRIVES:
        ratio = frame[f"{joint}.peak_i"].iloc[-1] / STALL_CURRENT
        assert got[f"load_ratio_{joint}"] == (pytest.approx(ratio, rel=1e-15), None)
        assert ratio < 1.0  # the drives hold the arm
        # The drive's running peak covers the currents at the communication points.
        assert np.abs(frame[f"{joint}.i"]).max() <= frame[f"{joint}.peak_i"].iloc[-1]
    # The stretch's peak current is at least what carries arm and hand through its screw
    # at the end of its move (the arm vertical): m g k / K_M = 5 * 9.8 * 2.5e-3 / 0.5 A.
    assert got["load_ratio_stretch"][0] * STALL_CURRENT >= 0.245 * (1 - 1e-9)


@pytest.mark.integration
def test_docs_state_the_default_metrics_of_the_table1_run(arm2_run):
    frame, units = arm2_run
    got = evaluate(read_metric_file(DEFAULT_METRICS), frame["time"].to_numpy(),
                   {name: frame[name].to_numpy() for name in frame.columns}, units)
    docs = Path(__file__).resolve().parents[3] / "docs" / "metrics.md"
    table = docs.read_text(encoding="utf-8").split("## The arm2 default metrics")[1]
    rows = [line.split("|") for line in table.splitlines() if line.startswith("| `")]

    def row_of(name: str) -> list[str]:
        # A row names its metrics, or the rotation one with "(and `_stretch`, ...)".
        prefix, _, drive = name.rpartition("_")
        for cells in rows:
            if f"`{name}`" in cells[1] or (f"`{prefix}_rotation`" in cells[1]
                                          and ("the other three" in cells[1]
                                               or f"`_{drive}`" in cells[1])):
                return cells
        raise AssertionError(f"docs/metrics.md has no row for {name}")

    for name, (number, _) in got.items():
        assert f"{number:.4g}" in row_of(name)[4], name
