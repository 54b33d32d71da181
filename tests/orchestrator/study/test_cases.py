"""Case generation of sweeps (orchestrator.study.cases): grids, ranges, case files, seeded
samples and Latin hypercubes, the checks of values against a system, case ids."""

from __future__ import annotations

import hashlib
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orchestrator.errors import UsageError
from orchestrator.study.cases import (
    Case,
    build_cases,
    case_id,
    check_cases,
    combine,
    grid_cases,
    parse_grid,
    read_cases,
)
from orchestrator.study.sampling import Distribution, parse_distribution, sample


def test_grid_list_keeps_texts_as_written() -> None:
    assert parse_grid("planner.order=3,5") == ("planner.order", ["3", "5"])
    assert parse_grid(" gain.k = 1e-3 , true ,quintic") == ("gain.k", ["1e-3", "true",
                                                                     "quintic"])


def test_grid_range_is_evenly_spaced_with_both_ends() -> None:
    name, values = parse_grid("gain.k=0:1:5")
    assert name == "gain.k"
    assert values == ["0.0", "0.25", "0.5", "0.75", "1.0"]  # exact binary fractions
    assert parse_grid("gain.k=2:2:1")[1] == ["2.0"]
    # The end point is the stop value itself, not start + 10 * 0.1 rounded.
    assert parse_grid("gain.k=0:1:11")[1][-1] == "1.0"
    assert parse_grid("gain.k=1:0:3")[1] == ["1.0", "0.5", "0.0"]


@pytest.mark.parametrize(("spec", "message"), [
    ("gain.k", r"--grid 'gain.k': expected INSTANCE.VARIABLE=v1,v2"),
    ("k=1,2", r"'k' is not INSTANCE.VARIABLE"),
    ("gain.k=0:1:0", r"--grid gain.k: count 0 of start:stop:count must be at least 1"),
    ("gain.k=0:1:x", r"count 'x' of start:stop:count is not a whole number"),
    ("gain.k=0:1:1", r"--grid gain.k: count 1 needs start = stop"),
    ("gain.k=a:1:3", r"--grid gain.k: 'a' is not a number"),
    ("gain.k=0:inf:3", r"'inf' is not a finite number"),
    ("gain.k=1,,2", r"--grid gain.k: empty value in '1,,2'"),
    ("gain.k=", r"--grid gain.k: empty value"),
    ("gain.k=1,2,1", r"--grid gain.k: a value is listed twice"),
])
def test_grid_errors_are_one_line(spec: str, message: str) -> None:
    with pytest.raises(UsageError, match=message) as caught:
        parse_grid(spec)
    assert "\n" not in str(caught.value)


def test_grid_product_is_full_factorial_last_fastest() -> None:
    cases = grid_cases(["a.x=1,2", "b.y=0:1:3"])
    assert cases == [{"a.x": x, "b.y": y} for x, y in
                     itertools.product(["1", "2"], ["0.0", "0.5", "1.0"])]
    assert grid_cases([]) == [{}]
    with pytest.raises(UsageError, match="--grid a.x: the variable is given twice"):
        grid_cases(["a.x=1", "a.x=2"])


def test_case_file_rows_and_lines(tmp_path: Path) -> None:
    path = tmp_path / "cases.csv"
    path.write_text("gain.k,planner.order\n1.5,3\n\n2,quintic\n")
    assert read_cases(path) == [(f"{path}:2", {"gain.k": "1.5", "planner.order": "3"}),
                                (f"{path}:4", {"gain.k": "2", "planner.order": "quintic"})]


@pytest.mark.parametrize(("text", "message"), [
    ("gain.k,b.y\n1,2\n3\n", r"cases.csv:3: 1 values for the 2 columns of the header"),
    ("gain.k,b.y\n1,\n", r"cases.csv:2: no value for 'b.y'"),
    ("gain.k,2k\n1,2\n", r"cases.csv:1: '2k' is not INSTANCE.VARIABLE or a case value's"),
    ("gain.k,k x\n1,2\n", r"cases.csv:1: 'k x' is not INSTANCE.VARIABLE or a case value's"),
    ("#derive gain.k = 1\ngain.j\n1\n", r"cases.csv:1 gain.k: '1' has no \{...\}"),
    ("gain.k,gain.k\n1,2\n", r"cases.csv:1: a variable is named twice"),
    ("\n\n", r"cases.csv: empty file"),
    ("gain.k\n", r"cases.csv: a header but no case"),
])
def test_case_file_errors_name_file_and_line(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "cases.csv"
    path.write_text(text)
    with pytest.raises(UsageError, match=message) as caught:
        read_cases(path)
    assert "\n" not in str(caught.value)


def test_case_file_missing(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match=r"--cases .*nope.csv: no such file"):
        read_cases(tmp_path / "nope.csv")


def test_distributions_parse_and_refuse() -> None:
    assert parse_distribution("body.k=uniform(1, 2)").args == (1.0, 2.0)
    assert parse_distribution("p.o=choice(3,5)").choices == ("3", "5")
    for spec, message in [
        ("body.k=uniform(2,1)", r"--dist body.k: uniform\(a, b\) needs a < b"),
        ("body.k=normal(0,0)", r"normal\(mu, sigma\) needs sigma > 0"),
        ("body.k=loguniform(0,1)", r"loguniform\(a, b\) needs a > 0"),
        ("body.k=triangular(0,2,1)", r"needs a <= mode <= b"),
        ("body.k=uniform(1)", r"uniform\(\) takes 2 numbers, got '1'"),
        ("body.k=beta(1,2)", r"unknown distribution 'beta'"),
        ("body.k=1.5", r"'1.5' is not KIND\(ARGS\)"),
        ("body.k=choice(1,1)", r"a value is listed twice"),
        ("body.k", r"expected INSTANCE.VARIABLE=KIND\(ARGS\)"),
    ]:
        with pytest.raises(UsageError, match=message):
            parse_distribution(spec)


def test_sample_reproducible_by_seed() -> None:
    dists = [parse_distribution("a.x=uniform(0,1)"), parse_distribution("b.y=normal(5,2)")]
    first = sample(20, dists, seed=7)
    assert first == sample(20, dists, seed=7)
    assert first != sample(20, dists, seed=8)
    assert sample(20, dists, seed=7, lhs=True) == sample(20, dists, seed=7, lhs=True)
    assert sample(20, dists, seed=7, lhs=True) != first
    # Texts round-trip the drawn floats exactly.
    assert all(float(case["a.x"]) == float(repr(float(case["a.x"]))) for case in first)


def test_sample_values_follow_their_distribution() -> None:
    """Known answers of the inverse CDFs at the strata of a 1-D Latin hypercube of 4:
    each value lies in its quarter of the distribution."""
    cases = sample(4, [parse_distribution("a.x=normal(10, 2)")], seed=3, lhs=True)
    values = sorted(float(c["a.x"]) for c in cases)
    # Quartiles of N(10, 2): 10 + 2 * (-0.6744897501960817, 0, 0.6744897501960817).
    edges = [-math.inf, 10 - 2 * 0.6744897501960817, 10.0, 10 + 2 * 0.6744897501960817,
             math.inf]
    for k, value in enumerate(values):
        assert edges[k] < value < edges[k + 1]
    tri = sample(200, [parse_distribution("a.x=triangular(0, 0, 1)")], seed=1)
    assert all(0.0 <= float(c["a.x"]) <= 1.0 for c in tri)


@settings(max_examples=40, deadline=None)
@given(count=st.integers(1, 60), dims=st.integers(1, 4), seed=st.integers(0, 2**32 - 1),
       low=st.floats(-1e3, 1e3), width=st.floats(1e-3, 1e3))
def test_latin_hypercube_one_point_per_stratum(count: int, dims: int, seed: int,
                                               low: float, width: float) -> None:
    names = [f"c{k}.x" for k in range(dims)]
    dists = [parse_distribution(f"{n}=uniform({low!r},{low + width!r})") for n in names]
    cases = sample(count, dists, seed=seed, lhs=True)
    assert len(cases) == count
    for name in names:
        u = (np.array([float(c[name]) for c in cases]) - low) / width
        strata = np.floor(u * count + 1e-9 * count).astype(int)
        strata = np.clip(strata, 0, count - 1)
        assert sorted(strata) == list(range(count))


def test_latin_hypercube_of_a_choice_balances_its_values() -> None:
    cases = sample(12, [parse_distribution("p.o=choice(3,5,7)")], seed=11, lhs=True)
    assert sorted(c["p.o"] for c in cases) == ["3"] * 4 + ["5"] * 4 + ["7"] * 4


def test_sample_errors() -> None:
    with pytest.raises(UsageError, match="--sample 0: must be at least 1"):
        sample(0, [parse_distribution("a.x=uniform(0,1)")])
    with pytest.raises(UsageError, match="--dist a.x: the variable is given twice"):
        sample(2, [parse_distribution("a.x=uniform(0,1)")] * 2)
    with pytest.raises(UsageError, match="--dist needs --sample N"):
        build_cases(distributions=["a.x=uniform(0,1)"])
    with pytest.raises(UsageError, match="--sample needs a distribution"):
        build_cases(sample_count=3)


def test_sources_combine_as_a_product_after_the_common_values(tmp_path: Path) -> None:
    path = tmp_path / "c.csv"
    path.write_text("a.x\n1\n2\n")
    cases = build_cases(grid=["b.y=5,6"], cases_file=path, common=[("c.z", "9")])
    assert [c.overrides for c in cases] == [
        (("c.z", "9"), ("a.x", "1"), ("b.y", "5")), (("c.z", "9"), ("a.x", "1"), ("b.y", "6")),
        (("c.z", "9"), ("a.x", "2"), ("b.y", "5")), (("c.z", "9"), ("a.x", "2"), ("b.y", "6"))]
    assert [c.index for c in cases] == [0, 1, 2, 3]
    assert cases[2].origin == f"{path}:3, grid"
    with pytest.raises(UsageError, match="a.x: varied by two case sources"):
        build_cases(grid=["a.x=5,6"], cases_file=path)
    with pytest.raises(UsageError, match="--set b.y: the variable is also varied"):
        build_cases(grid=["b.y=5,6"], common=[("b.y", "1")])
    assert [c.overrides for c in combine([])] == [()]


def test_case_id_depends_on_every_resolved_input() -> None:
    inputs = {"system": "ab" * 32, "stop_time": 1.0, "step_size": 1e-3}
    base = case_id(inputs, [("a.x", "1")])
    assert len(base) == 16 and int(base, 16) >= 0
    assert case_id(dict(inputs), [("a.x", "1")]) == base
    assert case_id(inputs, [("a.x", "1.0")]) != base  # the text, as --set gets it
    assert case_id({**inputs, "stop_time": 2.0}, [("a.x", "1")]) != base
    assert case_id({**inputs, "system": "cd" * 32}, [("a.x", "1")]) != base
    assert case_id(inputs, [("a.x", "1"), ("b.y", "2")]) != case_id(
        inputs, [("b.y", "2"), ("a.x", "1")])  # order applied matters (the last wins)


@pytest.mark.integration
def test_check_cases_refuses_what_set_refuses(arm2_ssp: Path) -> None:
    from orchestrator.run import check

    system = check(arm2_ssp)
    good = [Case(0, (("planner.order", "3"),)), Case(1, (("rotation.P", "12.5"),))]
    check_cases(good, system)
    for overrides, message in [
        ((("planner.order", "7"),), r"case 4 \(grid\): planner.order=7 -> planner.order: "
                                    r"value 7 is above the maximum 5"),
        ((("planner.order", "x"),), r"case 4 \(grid\): .*value 'x' does not fit type Integer"),
        ((("rotation.nope", "1"),), r"case 4 \(grid\): .*component 'rotation' has no "
                                    r"variable 'nope'"),
        ((("nobody.P", "1"),), r"case 4 \(grid\): .*'nobody.P' names no component"),
    ]:
        with pytest.raises(UsageError, match=message) as caught:
            check_cases([*good, Case(4, overrides)], system)
        assert "\n" not in str(caught.value)


# == Exact answers: messages, the triangular inverse CDF, case ids ================================
# Cases (orchestrator.study.cases): exact answers for what the mutation sample found
# untested: the whole message of a grid without ``=`` or of a variable varied twice,
# the inverse CDF of a triangular distribution whose mode is not at an end, and the
# exact form of a case id.


def test_a_grid_without_a_value_names_both_forms() -> None:
    with pytest.raises(UsageError) as refused:
        parse_grid("gain.k")
    assert str(refused.value) == ("--grid 'gain.k': expected INSTANCE.VARIABLE=v1,v2,... or "
                                  "INSTANCE.VARIABLE=start:stop:count")


def test_triangular_inverse_cdf_on_both_sides_of_the_mode() -> None:
    """triangular(a=0, mode=0.5, b=2): F(mode) = (mode - a) / (b - a) = 1/4; below it
    x = a + sqrt(u (b - a)(mode - a)), above it x = b - sqrt((1 - u)(b - a)(b - mode))."""
    values = Distribution("a.x", "triangular", (0.0, 0.5, 2.0)).ppf(np.array([0.1, 0.25, 0.5]))
    expected = [math.sqrt(0.1 * 2 * 0.5), 0.5, 2 - math.sqrt(0.5 * 2 * 1.5)]
    # measured relative difference 0; a few ulps allowed for scipy's evaluation
    assert [float(v) for v in values] == pytest.approx(expected, rel=1e-15)


def test_a_variable_of_two_sources_names_both_by_file_not_line(tmp_path: Path) -> None:
    path = tmp_path / "cases.csv"
    path.write_text("a.x\n1\n2\n")
    with pytest.raises(UsageError) as refused:
        build_cases(grid=["a.x=5,6"], cases_file=path)
    assert str(refused.value) == f"a.x: varied by two case sources ({path} and grid)"


def test_a_case_id_is_the_digest_of_its_canonical_json() -> None:
    """The id's exact form (what ``--resume`` matches against tables written before):
    the first 16 hex digits of the SHA-256 of the sorted, compact JSON."""
    text = ('{"inputs":{"step_size":0.01,"system":"ab"},'
            '"overrides":[["a.x","1"],["b.y","true"]]}')
    assert case_id({"system": "ab", "step_size": 0.01}, [("a.x", "1"), ("b.y", "true")]) == (
        hashlib.sha256(text.encode()).hexdigest()[:16])
