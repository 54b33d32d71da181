"""Tests of the QuinticPlanner FMU: model equations, paper errata, built FMU via fmpy."""

from __future__ import annotations

import ast
import csv
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fmus.quintic_planner import make_reference
from fmus.quintic_planner.quintic_planner_model import (
    JointState,
    ViaPlan,
    cut_by_stop_time,
    next_boundary,
    parse_table,
    segment_state,
    shape,
    time_tolerance,
)
from tests.support import reference_files

FOLDER = Path(__file__).resolve().parents[3] / "fmus" / "quintic_planner"
AXES = ("rotation", "stretch", "lateral", "vertical")
SUFFIXES = ("q", "qd", "qdd", "qddd")
OUTPUTS = [f"{a}.{s}" for a in AXES for s in SUFFIXES] + ["next_event_time"]
VIA_TIMES = (0.0, 5.0, 10.0, 15.0)
# Table 1 of the paper in SI (errata E1: printed "cm" are mm).
TABLE_1 = {
    "rotation": (-math.pi / 2, math.pi / 2, math.pi / 2, math.pi / 2),
    "stretch": (0.3155, 0.4655, 0.4655, 0.4655),
    "lateral": (0.0085, 0.0085, 0.1865, 0.1865),
    "vertical": (-0.1585, -0.1585, -0.1585, -0.0010),
}
EPS = sys.float_info.epsilon


def table_1_plan(order: int = 5) -> ViaPlan:
    return ViaPlan(VIA_TIMES, tuple(TABLE_1.values()), order)


def read_reference(name: str) -> tuple[list[str], np.ndarray]:
    """Header and data of an FMI cross-check style CSV."""
    path = FOLDER / name
    with path.open(newline="") as handle:
        header = next(csv.reader(handle))
    return header, np.loadtxt(path, delimiter=",", skiprows=1)


# ---------------------------------------------------------------------------------
# Model module, in process
# ---------------------------------------------------------------------------------
def test_parse_table_separators_and_errors() -> None:
    assert parse_table("0 5 10 15", "via_times") == (0.0, 5.0, 10.0, 15.0)
    assert parse_table(" 0,5 ,\t10,\n15 ", "x") == (0.0, 5.0, 10.0, 15.0)
    assert parse_table("", "x") == ()
    for text in ("0 five 10", "0 nan 10", "0 inf", "1 -inf"):
        with pytest.raises(ValueError, match=r"^via_times\b"):
            parse_table(text, "via_times")


def test_shapes_hit_their_boundary_values() -> None:
    assert shape(5, 0.0) == (0.0, 0.0, 0.0, 60.0)
    assert shape(5, 1.0) == (1.0, 0.0, 0.0, 60.0)
    assert shape(3, 0.0) == (0.0, 0.0, 6.0, -12.0)
    assert shape(3, 1.0) == (1.0, 0.0, -6.0, -12.0)
    with pytest.raises(ValueError):
        shape(4, 0.5)


def test_shape_derivatives_match_finite_differences() -> None:
    h = 1e-6
    for order in (3, 5):
        for s in np.linspace(0.05, 0.95, 19):
            values = shape(order, s)
            plus, minus = shape(order, s + h), shape(order, s - h)
            for n in range(3):
                numeric = (plus[n] - minus[n]) / (2 * h)
                assert numeric == pytest.approx(values[n + 1], rel=1e-7, abs=1e-7)


def test_table_1_hits_every_via_point_exactly() -> None:
    for order in (3, 5):
        plan = table_1_plan(order)
        for k, t in enumerate(VIA_TIMES):
            for state, values in zip(plan.evaluate(t), TABLE_1.values(), strict=True):
                assert state.q == values[k]
                assert state.qd == 0.0
                if order == 5:
                    assert state.qdd == 0.0


def test_hold_before_first_and_after_last_via_time() -> None:
    plan = ViaPlan((1.0, 2.0), ((3.0, 4.0),), 5)
    for t, q in ((-5.0, 3.0), (0.999, 3.0), (2.0, 4.0), (1e9, 4.0)):
        (state,) = plan.evaluate(t)
        assert (state.q, state.qd, state.qdd, state.qddd) == (q, 0.0, 0.0, 0.0)


def test_midpoint_values_of_the_rotation_segment() -> None:
    # s = 1/2: h = 1/2, h' = 15/8, h'' = 0, h''' = -30 for the quintic.
    (rot, *_), = [table_1_plan(5).evaluate(2.5)]
    assert rot.q == pytest.approx(0.0, abs=1e-15)
    assert rot.qd == pytest.approx(math.pi / 5 * 15 / 8, rel=1e-15)
    assert rot.qdd == pytest.approx(0.0, abs=1e-15)
    assert rot.qddd == pytest.approx(math.pi / 125 * -30, rel=1e-14)
    (rot3, *_), = [table_1_plan(3).evaluate(2.5)]
    assert rot3.qd == pytest.approx(math.pi / 5 * 1.5, rel=1e-15)  # cubic peak 1.5 Δ/T


def test_right_continuity_and_tolerance_at_via_points() -> None:
    plan = table_1_plan(5)
    lateral_jerk_start = 60 * (0.1865 - 0.0085) / 125
    for t in (5.0, 5.0 - 1e-10, 5.0 + 1e-10):
        lateral = plan.evaluate(t)[2]
        assert lateral.q == pytest.approx(0.0085, abs=1e-20)
        assert lateral.qddd == pytest.approx(lateral_jerk_start, rel=1e-9)
    # Outside the tolerance it is the previous segment (lateral still resting).
    assert plan.evaluate(5.0 - 1e-6)[2].qddd == 0.0


def test_next_boundary() -> None:
    times = VIA_TIMES
    assert next_boundary(times, -1.0) == 0.0
    assert next_boundary(times, 0.0) == 5.0
    assert next_boundary(times, 4.999) == 5.0
    assert next_boundary(times, 5.0) == 10.0
    assert next_boundary(times, 5.0 - 1e-10) == 10.0  # within tolerance: reached
    assert next_boundary(times, 5.0 - 1e-7) == 5.0
    assert next_boundary(times, 10.0) == 15.0
    assert next_boundary(times, 15.0) is None
    assert next_boundary(times, 20.0) is None
    assert time_tolerance(0.5) == 1e-9
    assert time_tolerance(-2000.0) == pytest.approx(2e-6)


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"order": 4}, "^order"),
        ({"times": (0.0,)}, "^via_times"),
        ({"times": (0.0, 5.0, 5.0, 15.0)}, "^via_times"),
        ({"times": (0.0, 6.0, 5.0, 15.0)}, "^via_times"),
        ({"times": (0.0, math.nan, 10.0, 15.0)}, "^via_times"),
        ({"positions": ((0.0, 1.0, 2.0),)}, "axis 0"),
        ({"positions": ((0.0, 1.0, math.inf, 2.0),)}, "axis 0"),
    ],
)
def test_via_plan_rejects_invalid_tables(kwargs: dict, pattern: str) -> None:
    args = {"times": VIA_TIMES, "positions": ((0.0, 1.0, 2.0, 3.0),), "order": 5}
    args.update(kwargs)
    with pytest.raises(ValueError, match=pattern):
        ViaPlan(args["times"], args["positions"], args["order"])


def test_quintic_is_smoother_than_cubic() -> None:
    """Quintic: continuous acceleration at the via points; cubic: jumps."""
    for order, jumps in ((5, False), (3, True)):
        plan = table_1_plan(order)
        before = plan.evaluate(5.0 - 1e-6)[0].qdd
        after = plan.evaluate(5.0)[0].qdd
        assert (abs(before - after) > 0.1) is jumps


def test_parse_table_error_messages_name_the_entry() -> None:
    """Entries are counted from 1 in the order written, separators not counted."""
    with pytest.raises(ValueError) as bad:
        parse_table("0, 5, five", "via_times")
    assert str(bad.value) == "via_times: entry 3 ('five') is not a number"
    with pytest.raises(ValueError) as infinite:
        parse_table(" 1 inf", "rotation.via")
    assert str(infinite.value) == "rotation.via: entry 2 ('inf') must be finite"
    with pytest.raises(ValueError) as not_text:
        parse_table(5.0, "via_times")  # type: ignore[arg-type]
    assert str(not_text.value) == "via_times = 5.0 is not a string of numbers"


def test_shape_rejects_other_orders_by_name() -> None:
    with pytest.raises(ValueError, match=r"^order = 4 must be 3 or 5$"):
        shape(4, 0.5)


def test_within_the_tolerance_before_a_via_point_the_state_is_exactly_on_it() -> None:
    """Just before a via point (inside the tolerance) the next segment starts at s = 0:
    the position is the via value and velocity and acceleration are exactly zero, as
    at the via time itself; on the last via point the final pose is held."""
    plan = table_1_plan(5)
    lateral = plan.evaluate(5.0 - 1e-10)[2]
    assert (lateral.q, lateral.qd, lateral.qdd) == (0.0085, 0.0, 0.0)
    two_points = ViaPlan((1.0, 2.0), ((3.0, 4.0),), 5)
    assert two_points.evaluate(2.0 - 5e-10) == (JointState(4.0),)
    assert two_points.evaluate(1.0 - 5e-10)[0].q == 3.0


@pytest.mark.parametrize(("times", "message"), [
    ((5.0, 5.0, 10.0), "entry 2 (5.0) is not greater than entry 1 (5.0)"),
    # exactly one tolerance apart (1e-9 s at 1 s): the same instant
    ((1.0, 1.0 + 1e-9, 10.0), "entry 2 (1.000000001) is not greater than entry 1 (1.0)"),
    # the tolerance scales with the earlier time: 5e-8 s < 1e-7 s at 100 s
    ((0.0, 100.0, 100.0 + 5e-8), "entry 3 (100.00000005) is not greater than entry 2 "
                                 "(100.0)"),
])
def test_via_times_not_increasing_name_both_entries(times: tuple, message: str) -> None:
    with pytest.raises(ValueError) as error:
        ViaPlan(times, ((0.0,) * len(times),), 5)
    assert str(error.value) == f"via_times must be strictly increasing: {message}"


def test_a_short_first_segment_beyond_the_tolerance_is_accepted() -> None:
    """5 ns after t = 0 is more than the 1 ns tolerance at 0 s (the 10 ns of the last
    via time do not apply to the first step)."""
    plan = ViaPlan((0.0, 5e-9, 10.0), ((0.0, 1.0, 1.0),), 5)
    assert plan.evaluate(5e-9)[0].q == 1.0


def test_segment_state_is_quintic_by_default_and_holds_outside() -> None:
    """Rotation segment of Table 1: at s = 1/2, h' = 15/8 and h''' = -30; before the
    segment q0 and after it qf are held with every derivative zero."""
    middle = segment_state(2.5, 0.0, 5.0, -math.pi / 2, math.pi / 2)
    assert middle.qd == pytest.approx(math.pi / 5 * 15 / 8, rel=1e-15)
    assert middle.qddd == pytest.approx(math.pi / 125 * -30, rel=1e-14)
    for order in (3, 5):
        assert segment_state(-1e-9, 0.0, 5.0, -1.0, 2.0, order) == JointState(-1.0)
        assert segment_state(7.5, 0.0, 5.0, -1.0, 2.0, order) == JointState(2.0)
        assert segment_state(1e9, 0.0, 5.0, -1.0, 2.0, order) == JointState(2.0)
    with pytest.raises(ValueError, match=r"^duration = 0\.0 must be > 0$"):
        segment_state(1.0, 0.0, 0.0, 0.0, 1.0)


def test_segment_state_ends_belong_to_the_segment() -> None:
    """The segment is closed: at t0 and at t0 + T the polynomial's own end values are
    reported (Δ = 3, T = 5: quintic jerk 60 Δ/T³ at both ends; cubic acceleration
    ±6 Δ/T², jerk -12 Δ/T³), not the hold outside it."""
    start = segment_state(0.0, 0.0, 5.0, -1.0, 2.0, 5)
    end = segment_state(5.0, 0.0, 5.0, -1.0, 2.0, 5)
    assert (start.q, start.qd, start.qdd) == (-1.0, 0.0, 0.0)
    assert (end.q, end.qd, end.qdd) == (2.0, 0.0, 0.0)
    assert start.qddd == end.qddd == 60 * 3 / 125  # exact: 1.44
    cubic_start = segment_state(0.0, 0.0, 5.0, -1.0, 2.0, 3)
    cubic_end = segment_state(5.0, 0.0, 5.0, -1.0, 2.0, 3)
    assert cubic_start.qdd == -cubic_end.qdd == 6 * 3 / 25
    assert cubic_end.qddd == -12 * 3 / 125


# ---------------------------------------------------------------------------------
# Property tests
# ---------------------------------------------------------------------------------
finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)
durations = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False, allow_infinity=False)


def _tolerances(t0: float, duration: float, q0: float, qf: float) -> list[float]:
    """Error bounds of q, qd, qdd at the segment ends, scaled by |qf - q0|.

    s = (t - t0)/T carries a rounding error of about eps·(|t0| + |t|)/T; the position
    additionally carries the rounding of q0 + Δ·h.
    """
    delta = abs(qf - q0)
    kappa = 1.0 + (abs(t0) + abs(t0 + duration)) / duration
    rel = 1e-12 + 1e3 * EPS * kappa
    return [
        rel * delta + 4 * EPS * max(abs(q0), abs(qf)),
        rel * delta / duration,
        rel * delta / duration**2,
    ]


@settings(max_examples=300, deadline=None)
@given(t0=finite, duration=durations, q0=finite, qf=finite)
def test_quintic_segment_boundary_conditions(t0: float, duration: float, q0: float,
                                             qf: float) -> None:
    tol = _tolerances(t0, duration, q0, qf)
    start = segment_state(t0, t0, duration, q0, qf, 5)
    end = segment_state(t0 + duration, t0, duration, q0, qf, 5)
    assert abs(start.q - q0) <= tol[0]
    assert abs(end.q - qf) <= tol[0]
    for state in (start, end):
        assert abs(state.qd) <= tol[1]
        assert abs(state.qdd) <= tol[2]


@settings(max_examples=300, deadline=None)
@given(t0=finite, duration=durations, q0=finite, qf=finite)
def test_cubic_segment_boundary_conditions(t0: float, duration: float, q0: float,
                                           qf: float) -> None:
    tol = _tolerances(t0, duration, q0, qf)
    start = segment_state(t0, t0, duration, q0, qf, 3)
    end = segment_state(t0 + duration, t0, duration, q0, qf, 3)
    assert abs(start.q - q0) <= tol[0]
    assert abs(end.q - qf) <= tol[0]
    assert abs(start.qd) <= tol[1]
    assert abs(end.qd) <= tol[1]


@settings(max_examples=200, deadline=None)
@given(
    steps=st.lists(st.floats(min_value=0.01, max_value=100.0), min_size=1, max_size=6),
    start=finite,
    values=st.lists(finite, min_size=7, max_size=7),
    order=st.sampled_from((3, 5)),
    fraction=st.floats(min_value=0.0, max_value=1.0),
)
def test_via_plan_properties(steps: list[float], start: float, values: list[float],
                             order: int, fraction: float) -> None:
    times = [start]
    for step in steps:
        times.append(times[-1] + step)
    positions = values[: len(times)]
    plan = ViaPlan(tuple(times), (tuple(positions),), order)
    # Exact at every via point, resting there.
    for t, q in zip(times, positions, strict=True):
        (state,) = plan.evaluate(t)
        assert state.q == q
        assert state.qd == 0.0
    # Between via points the position stays within the segment's end values
    # (both shapes are monotone) and the next event is the segment's end.
    k = min(int(fraction * (len(times) - 1)), len(times) - 2)
    t = times[k] + 0.5 * (times[k + 1] - times[k])
    (state,) = plan.evaluate(t)
    low, high = sorted(positions[k : k + 2])
    assert low - 1e-12 * (1 + abs(low)) <= state.q <= high + 1e-12 * (1 + abs(high))
    assert plan.next_event(t) == times[k + 1]
    assert plan.next_event(times[-1]) is None


# ---------------------------------------------------------------------------------
# Errata E2: the printed eq. (29)-(32) violate Table 1
# ---------------------------------------------------------------------------------
# Printed data of the paper (seed 000, section 3.2): each joint's polynomial branch
# as (start of its time argument, coefficients of (t - start)^0..5, branch interval).
# Units as printed: rotation rad, the prismatic joints Table 1's printed unit (mm).
PI = math.pi
PRINTED_29_32 = {
    # (29) x(t) = -pi/2 - 2pi/125 t^3 + 3pi/25 t^4 - 6pi/75 t^5, 0 <= t < 5
    "rotation": (0.0, (-PI / 2, 0.0, 0.0, -2 * PI / 125, 3 * PI / 25, -6 * PI / 75), (0, 5)),
    # (30) x(t) = 315.5 + 18 t^3 - 12/5 t^4 + 7/10 t^5, 0 <= t < 10
    "stretch": (0.0, (315.5, 0.0, 0.0, 18.0, -12 / 5, 7 / 10), (0, 10)),
    # (31) x(t) = 8.5 + 534/25 (t-5)^2 - 356/125 (t-5)^3 - 224/75 (t-5)^4
    #             + 337/100 (t-5)^5, 5 <= t < 10
    "lateral": (5.0, (8.5, 0.0, 534 / 25, -356 / 125, -224 / 75, 337 / 100), (5, 10)),
    # (32) x(t) = -158.5 + 18.9 (t-10)^2 - 12.6/5 (t-10)^3 - 48/25 (t-10)^4
    #             + 129/50 (t-10)^5, t >= 10
    "vertical": (10.0, (-158.5, 0.0, 18.9, -12.6 / 5, -48 / 25, 129 / 50), (10, 15)),
}
PRINTED_UNIT = {"rotation": 1.0, "stretch": 1e-3, "lateral": 1e-3, "vertical": 1e-3}


def printed(axis: str, t: float, derivative: int = 0) -> float:
    """A printed polynomial branch of eq. (29)-(32), converted to SI."""
    origin, coefficients, _ = PRINTED_29_32[axis]
    poly = np.polynomial.Polynomial(coefficients).deriv(derivative)
    return float(poly(t - origin)) * PRINTED_UNIT[axis]


def test_printed_rotation_formula_gives_minus_557_rad_at_5_s() -> None:
    assert printed("rotation", 5.0) == pytest.approx(-557.6, abs=0.05)
    assert printed("rotation", 5.0) == pytest.approx(-PI / 2 - 177 * PI, rel=1e-12)


def test_printed_eq_29_to_32_violate_table_1_while_the_model_hits_it() -> None:
    plan = table_1_plan(5)
    for a, axis in enumerate(AXES):
        _, _, (t_begin, t_end) = PRINTED_29_32[axis]
        k_begin, k_end = VIA_TIMES.index(t_begin), VIA_TIMES.index(t_end)
        q_begin, q_end = TABLE_1[axis][k_begin], TABLE_1[axis][k_end]
        # The printed branches do start at Table 1's value ...
        assert printed(axis, t_begin) == pytest.approx(q_begin, abs=1e-12)
        # ... but end far from it (6.9 m to 64 m, or 559 rad, off).
        assert abs(printed(axis, t_end) - q_end) > 1.0
        # The model: exact at the same via points, resting there.
        for t, q in ((t_begin, q_begin), (t_end, q_end)):
            state = plan.evaluate(t)[a]
            assert abs(state.q - q) <= 1e-12
            assert abs(state.qd) <= 1e-12
            assert abs(state.qdd) <= 1e-12
    # Eq. (30) moves the stretch until 10 s; Table 1 finishes it at 5 s.
    assert abs(printed("stretch", 5.0) - TABLE_1["stretch"][1]) > 1.0
    # Eq. (31)/(32) start with a non-zero acceleration (the (t - t0)^2 terms),
    # against the zero-acceleration boundary condition of eq. (24).
    assert printed("lateral", 5.0, 2) != 0.0
    assert printed("vertical", 10.0, 2) != 0.0


# ---------------------------------------------------------------------------------
# Reference files and runtime imports
# ---------------------------------------------------------------------------------
def test_reference_generator_is_deterministic_and_files_are_current(tmp_path: Path) -> None:
    first = make_reference.main(tmp_path / "a")
    second = make_reference.main(tmp_path / "b")
    for one, two in zip(first, second, strict=True):
        assert one.read_bytes() == two.read_bytes()
        # by number: other numpy versions round the last digit differently (figures and
        # bounds in tests/support/reference_files.py); beyond that, the file is stale
        reference_files.assert_same_file(one, FOLDER / one.name)
    assert (FOLDER / "QuinticPlanner_ref.opt").read_text().splitlines()[:3] == [
        "StartTime, 0.0", "StopTime, 15.0", "StepSize, 0.01"]


@pytest.mark.parametrize(("name", "order"), [("QuinticPlanner_ref.csv", 5),
                                             ("QuinticPlanner_cubic_ref.csv", 3)])
def test_model_matches_independent_reference(name: str, order: int) -> None:
    header, data = read_reference(name)
    assert header == ["time"] + OUTPUTS
    assert data.shape == (1501, 18)
    plan = table_1_plan(order)
    for row in data:
        t = row[0]
        model = [x for s in plan.evaluate(t) for x in (s.q, s.qd, s.qdd, s.qddd)]
        event = plan.next_event(t)
        model.append(plan.last_time if event is None else event)
        tol = 1e-12 if t in VIA_TIMES else 1e-9
        np.testing.assert_allclose(model, row[1:], rtol=0, atol=tol)


@pytest.mark.parametrize("module", ["QuinticPlanner.py", "quintic_planner_model.py"])
def test_runtime_imports_only_standard_library(module: str) -> None:
    tree = ast.parse((FOLDER / module).read_text())
    allowed = set(sys.stdlib_module_names) | {"pythonfmu", "conforming_slave",
                                              "quintic_planner_model"}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""]
        else:
            continue
        for name in names:
            assert name.split(".")[0] in allowed, f"{module} imports {name}"


def test_slave_in_process_parameter_errors(slave_modules: None) -> None:
    from conforming_slave import ParameterError
    from QuinticPlanner import QuinticPlanner

    cases = {
        "order": {"order": 4},
        "via_times": {"via_times": "0 5 5 15"},
        "rotation.via": {"rotation_via": "0 1 2"},
        "lateral.via": {"lateral_via": "0 1 x 2"},
    }
    for name, values in cases.items():
        slave = QuinticPlanner(instance_name="test")
        for attr, value in values.items():
            setattr(slave, attr, value)
        with pytest.raises(ParameterError) as info:
            slave.check_parameters()
        assert str(info.value).startswith(name)
    for text in ("0", "", "0 nan 10 15", "0 inf 10 15"):
        slave = QuinticPlanner(instance_name="test")
        slave.via_times = text
        with pytest.raises(ParameterError, match="^via_times"):
            slave.check_parameters()


# ---------------------------------------------------------------------------------
# Built FMU through fmpy
# ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def planner_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """QuinticPlanner.fmu built on its own (independent of the other FMUs)."""
    from fmus.build import build_fmu

    return build_fmu("QuinticPlanner", tmp_path_factory.mktemp("quintic_planner"))


def _simulate(fmu: Path, interval: float, **kwargs):
    from fmpy import simulate_fmu

    return simulate_fmu(str(fmu), start_time=0.0, stop_time=15.0,
                        output_interval=interval, output=OUTPUTS, **kwargs)


def _compare(result, reference: np.ndarray) -> None:
    times = result["time"]
    index = np.searchsorted(reference[:, 0], times)
    np.testing.assert_array_equal(reference[index, 0], times)
    for column, name in enumerate(OUTPUTS, start=1):
        expected = reference[index, column]
        error = np.abs(result[name] - expected)
        at_via = np.isin(times, VIA_TIMES)
        assert at_via.sum() == 4
        assert error[at_via].max() <= 1e-12, name
        assert error.max() <= 1e-9, name


@pytest.mark.integration
def test_fmu_validates(planner_fmu: Path) -> None:
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(planner_fmu)) == []


@pytest.mark.integration
def test_fmu_model_description(planner_fmu: Path) -> None:
    from fmpy import read_model_description

    md = read_model_description(str(planner_fmu))
    variables = {v.name: v for v in md.modelVariables}
    assert variables["order"].type == "Integer" and variables["order"].start == "5"
    for name in ["via_times"] + [f"{a}.via" for a in AXES]:
        assert variables[name].type == "String"
        assert variables[name].causality == "parameter"
    for axis in AXES:
        base = "rad" if axis == "rotation" else "m"
        for suffix, unit in zip(SUFFIXES, ("", "/s", "/s2", "/s3"), strict=True):
            assert variables[f"{axis}.{suffix}"].unit == base + unit
        for suffix, unit in (("qdddd", "/s4"), ("qddddd", "/s5")):  # snap, crackle
            assert variables[f"{axis}.{suffix}"].unit == base + unit
    assert variables["next_event_time"].variability == "discrete"
    assert variables["next_event_time"].unit == "s"
    assert all(not u.dependencies for u in md.outputs)
    assert len(md.outputs) == 25
    assert [v.name for v in md.modelVariables if v.causality == "input"] == []


@pytest.mark.integration
@pytest.mark.parametrize("interval", [0.01, 0.5])
def test_fmu_matches_reference(planner_fmu: Path, interval: float) -> None:
    _, reference = read_reference("QuinticPlanner_ref.csv")
    result = _simulate(planner_fmu, interval)
    assert len(result) == round(15.0 / interval) + 1
    _compare(result, reference)


@pytest.mark.integration
@pytest.mark.parametrize("interval", [0.01, 0.5])
def test_fmu_cubic_matches_cubic_reference(planner_fmu: Path, interval: float) -> None:
    _, reference = read_reference("QuinticPlanner_cubic_ref.csv")
    result = _simulate(planner_fmu, interval, start_values={"order": 3})
    _compare(result, reference)


@pytest.mark.integration
def test_fmu_next_event_time_sequence(planner_fmu: Path) -> None:
    result = _simulate(planner_fmu, 0.5)
    events = {t: e for t, e in zip(result["time"], result["next_event_time"], strict=True)}
    assert [events[t] for t in VIA_TIMES] == [5.0, 10.0, 15.0, 15.0]


@pytest.mark.integration
def test_fmu_event_driven_master_lands_on_every_via_point(planner_fmu: Path) -> None:
    """A master that honours next_event_time hits the via points with coarse steps."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(planner_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(str(planner_fmu))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="p")
    fmu.instantiate()
    fmu.setString([vr["via_times"], vr["lateral.via"]], ["0, 3.3, 7.1, 15",
                                                         "0.0085 0.0085 0.1865 0.1865"])
    fmu.setupExperiment(startTime=0.0, stopTime=15.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    refs = [vr["lateral.q"], vr["lateral.qd"], vr["next_event_time"]]
    t, points = 0.0, {}
    try:
        while True:
            q, qd, event = fmu.getReal(refs)
            points[t] = (q, qd, event)
            if t >= 15.0:
                break
            # Coarse 1 s steps, but never across the announced event.
            target = min(t + 1.0, event if event > t else 15.0, 15.0)
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=target - t)
            t = target
    finally:
        fmu.terminate()
        fmu.freeInstance()
    assert {3.3, 7.1, 15.0} <= set(points)
    assert points[0.0] == (0.0085, 0.0, 3.3)
    assert points[3.3] == (0.0085, 0.0, 7.1)
    assert points[7.1] == (0.1865, 0.0, 15.0)
    assert points[15.0] == (0.1865, 0.0, 15.0)


@pytest.mark.integration
def test_fmu_outputs_are_previewed_in_initialization_mode(planner_fmu: Path) -> None:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(planner_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(planner_fmu)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="p")
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=2.5)
        fmu.enterInitializationMode()
        in_init = fmu.getReal([vr["rotation.q"], vr["rotation.qd"], vr["next_event_time"]])
        fmu.exitInitializationMode()
        after = fmu.getReal([vr["rotation.q"], vr["rotation.qd"], vr["next_event_time"]])
    finally:
        fmu.terminate()
        fmu.freeInstance()
    assert in_init == after
    assert after[0] == pytest.approx(0.0, abs=1e-15)
    assert after[1] == pytest.approx(math.pi / 5 * 15 / 8, rel=1e-15)
    assert after[2] == 5.0


@pytest.mark.integration
@pytest.mark.parametrize(
    ("start_values", "name"),
    [
        ({"order": 4}, "order"),
        ({"via_times": "0 5 5 15"}, "via_times"),
        ({"via_times": "0 nan 10 15"}, "via_times"),
        ({"via_times": "0"}, "via_times"),
        ({"stretch.via": "0.3155 0.4655 0.4655"}, "stretch.via"),
        ({"vertical.via": "-0.1585 -0.1585 inf -0.0010"}, "vertical.via"),
    ],
)
def test_fmu_invalid_parameters_fail_initialization(planner_fmu: Path, start_values: dict,
                                                    name: str) -> None:
    messages: list[str] = []

    def logger(env, instance, status, category, message) -> None:
        messages.append(message.decode(errors="replace"))

    with pytest.raises(Exception, match="ExitInitializationMode"):
        _simulate(planner_fmu, 0.5, start_values=start_values, debug_logging=True,
                  logger=logger)
    assert any(m.startswith(f"invalid parameter: {name}") for m in messages), messages


# ---------------------------------------------------------------------------------
# Warning when the stop time cuts the plan
# ---------------------------------------------------------------------------------
@pytest.mark.parametrize(("stop", "expected"), [
    (12.0, "via table ends at 15 s, after the stop time 12 s: the run ends inside the "
           "segment 10-15 s, 40 % through it: the arm is still moving; via point(s) at "
           "15 s not reached"),
    (10.0, "via table ends at 15 s, after the stop time 10 s: the run ends at the via "
           "point 10 s: the later segments are not run; via point(s) at 15 s not reached"),
    (1.0, "via table ends at 15 s, after the stop time 1 s: the run ends inside the "
          "segment 0-5 s, 20 % through it: the arm is still moving; via point(s) at 5, "
          "10, 15 s not reached"),
    (14.5, "via table ends at 15 s, after the stop time 14.5 s: the run ends inside the "
           "segment 10-15 s, 90 % through it: the arm is still moving; via point(s) at 15 "
           "s not reached"),
])
def test_stop_time_before_the_last_via_point_is_explained(stop: float,
                                                          expected: str) -> None:
    assert cut_by_stop_time(VIA_TIMES, stop) == expected


def test_stop_time_before_the_first_via_point() -> None:
    assert cut_by_stop_time((2.0, 4.0), 1.5) == (
        "via table ends at 4 s, after the stop time 1.5 s: the run ends before the first "
        "via point: the planned motion never starts; via point(s) at 2, 4 s not reached")


@pytest.mark.parametrize("stop", [15.0, 15.0 - 1e-8, 15.0 + 1e-9, 16.0, 1e6])
def test_stop_time_at_or_after_the_last_via_point_is_normal(stop: float) -> None:
    # 15 - 1e-8 s is within the planner's time tolerance (1.5e-8 s at 15 s).
    assert cut_by_stop_time(VIA_TIMES, stop) is None


def test_stop_time_just_outside_the_tolerance_is_a_cut() -> None:
    assert cut_by_stop_time(VIA_TIMES, 15.0 - 2e-8) is not None


def test_stop_time_exactly_one_tolerance_from_a_via_point_counts_as_on_it() -> None:
    """The tolerance is inclusive, as in next_boundary: a stop time exactly
    time_tolerance away from a via point is on it."""
    assert cut_by_stop_time(VIA_TIMES, 15.0 - time_tolerance(15.0)) is None
    on_ten = ("via table ends at 15 s, after the stop time {} s: the run ends at the via "
              "point 10 s: the later segments are not run; via point(s) at 15 s not "
              "reached")
    # 10 + 1e-8 s prints as 10 s at 9 significant digits
    assert cut_by_stop_time(VIA_TIMES, 10.0 + time_tolerance(10.0)) == on_ten.format("10")
    # 10 - 1e-8 plus its own tolerance (1e-8 - 1e-17) rounds to 10.0 exactly.
    before = 10.0 - 1e-8
    assert before + time_tolerance(before) == 10.0
    assert cut_by_stop_time(VIA_TIMES, before) == on_ten.format("9.99999999")


@pytest.mark.integration
@pytest.mark.parametrize(("stop", "values", "warned"), [
    (12.0, {}, ["via table ends at 15 s, after the stop time 12 s: the run ends inside "
                "the segment 10-15 s, 40 % through it: the arm is still moving; via "
                "point(s) at 15 s not reached"]),
    (6.0, {"via_times": "0 1 5 10"},
     ["via table ends at 10 s, after the stop time 6 s: the run ends inside the segment "
      "5-10 s, 20 % through it: the arm is still moving; via point(s) at 10 s not "
      "reached"]),
    (15.0, {}, []),
    (40.0, {}, []),
    (None, {}, []),  # stopTimeDefined = fmi2False: nothing to compare
])
def test_fmu_warns_when_the_stop_time_cuts_the_plan(planner_fmu: Path, stop, values,
                                                    warned) -> None:
    from tests.support.fmu_harness import open_slaves

    with open_slaves(planner_fmu) as (slave,):
        slave.start(stop_time=stop, values=values)
        logged = [(status, category, text) for status, category, text in slave.messages
                  if status >= 1]
        slave.run(0, 3)  # the run goes on: the warning is no failure
    assert [text for _, _, text in logged] == warned
    assert all((status, category) == (1, "logStatusWarning") for status, category, _ in logged)
