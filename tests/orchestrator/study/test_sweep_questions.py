"""Sweeps that ask engineering questions: linked and zipped grid axes, case values of
the sweep's own (labels), derived values and user verdicts (``--fail-if``).

Closed forms of the chain ramp -> gain -> integrator (step h = 0.01 s, stop 0.2 s, n =
20 steps): the explicit-Euler integrator holds ``x_n = k h^2 n (n + 1) / 2`` =
0.021 k at the end.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import orchestrator
from orchestrator import cli
from orchestrator.errors import UsageError
from orchestrator.study.cases import (
    build_cases,
    case_id,
    derive,
    grid_cases,
    parse_axis,
    parse_derivation,
    read_case_file,
)
from orchestrator.study.metrics import judge, parse_condition, parse_metric
from tests.support.summary_system import gain_chain

H = 0.01
X_END_PER_K = H**2 * 20 * 21 / 2  # x at 0.2 s for k = 1


@pytest.fixture(scope="module")
def chain(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return gain_chain(tmp_path_factory.mktemp("questions_chain"), H)


# -- linked and zipped axes ----------------------------------------------------------------

def test_linked_names_take_one_value_together() -> None:
    points = parse_axis("rotation.U_max,stretch.U_max, lateral.U_max=18:30:3")
    assert points == [dict.fromkeys(("rotation.U_max", "stretch.U_max", "lateral.U_max"), v)
                      for v in ("18.0", "24.0", "30.0")]


def test_zipped_parts_step_together_and_the_product_is_over_axes() -> None:
    cases = grid_cases(["a.x=1,2,3; b.y=10,20,30", "c.z=5,6"])
    assert len(cases) == 6  # 3 zipped points x 2, not 3 x 3 x 2
    assert cases[:2] == [{"a.x": "1", "b.y": "10", "c.z": "5"},
                         {"a.x": "1", "b.y": "10", "c.z": "6"}]
    assert {(c["a.x"], c["b.y"]) for c in cases} == {("1", "10"), ("2", "20"), ("3", "30")}


def test_a_comma_inside_brackets_belongs_to_the_name() -> None:
    assert parse_axis("m.x[1,2],m.y=4") == [{"m.x[1,2]": "4", "m.y": "4"}]
    assert parse_axis("m.x[[1],2],m.y=4") == [{"m.x[[1],2]": "4", "m.y": "4"}]  # nested


def test_a_value_may_hold_an_equals_sign() -> None:
    assert parse_axis("a.s=k=1,k=2") == [{"a.s": "k=1"}, {"a.s": "k=2"}]
    assert parse_derivation("a.s=k={T}").text({"T": "2"}, "case 0") == "k=2"
    assert grid_cases(["a.x=1,2", "b.y=3"], limit=2) == [{"a.x": "1", "b.y": "3"},
                                                           {"a.x": "2", "b.y": "3"}]
    with pytest.raises(UsageError, match=r"^--grid \(2 x 2 values\): 4 cases, more than "
                                         r"the 3 a sweep may have"):
        grid_cases(["a.x=1,2", "b.y=3,4"], limit=3)
    with pytest.raises(UsageError, match=r"^--grid a.x: 3 cases, more than the 2"):
        grid_cases(["a.x=1:3:3"], limit=2)


@pytest.mark.parametrize(("specs", "message"), [
    (["a.x=1,2; b.y=1"], r"zipped parts need as many values each \(2 for the first, 1 "
                         r"for b.y\)"),
    (["a.x,a.x=1"], r"--grid a.x: the variable is given twice in 'a.x,a.x=1'"),
    (["a.x=1; a.x=2"], r"the variable is given twice"),
    (["a.x,b.y=1", "b.y=2"], r"--grid b.y: the variable is given twice"),
    (["a.x=1; b.y"], r"expected INSTANCE.VARIABLE=v1,v2"),
    (["a.x,2b=1"], r"^--grid 'a.x,2b=1': '2b' is not INSTANCE.VARIABLE or a case value's "
                   r"name \(letters, digits, '_'\)$"),
    (["a.x=1,2; b.y=1"], r"^--grid 'a.x=1,2; b.y=1': zipped parts need as many values each "
                         r"\(2 for the first, 1 for b.y\)$"),
    (["a.x=1; b.y"], r"^--grid 'a.x=1; b.y': expected INSTANCE.VARIABLE=v1,v2,... or "
                     r"INSTANCE.VARIABLE=start:stop:count$"),
    (["a.x,b.y=1,"], r"^--grid a.x: empty value in '1,'$"),
])
def test_bad_axes_are_refused_in_one_line(specs: list[str], message: str) -> None:
    with pytest.raises(UsageError, match=message) as caught:
        grid_cases(specs)
    assert "\n" not in str(caught.value)


# -- derived values ------------------------------------------------------------------------

def test_a_segment_duration_becomes_via_times() -> None:
    cases = build_cases(grid=["T=1:2:3"], derivations=["planner.via_times=0 {T} {T + 5}"])
    assert [c.labels for c in cases] == [(("T", "1.0"),), (("T", "1.5"),), (("T", "2.0"),)]
    assert [c.values["planner.via_times"] for c in cases] == ["0 1 6", "0 1.5 6.5", "0 2 7"]
    assert all(c.overrides[-1][0] == "planner.via_times" for c in cases)


def test_a_derivation_reads_variables_earlier_derivations_and_set_values() -> None:
    cases = build_cases(grid=["a.u=2,4"], common=[("a.w", "10")],
                        derivations=["b.u={a.u * 3}", "c.u={(b.u - 1) / 2 + a.w}"])
    assert [c.values["b.u"] for c in cases] == ["6", "12"]
    assert [c.values["c.u"] for c in cases] == ["12.5", "15.5"]


def test_derived_numbers_carry_fifteen_digits_and_braces_can_be_written() -> None:
    derivation = parse_derivation("x.s={{{T / 3}}} {0.1 + 0.2}")
    assert derivation.text({"T": "1"}, "case 0") == "{0.333333333333333} 0.3"


@pytest.mark.parametrize(("spec", "message"), [
    ("x.s", r"^--derive 'x.s': expected INSTANCE.VARIABLE=TEMPLATE, e.g. "
            r"'plan.times=0 \{T\}'$"),
    ("T=0 {T}", r"^--derive 'T=0 \{T\}': 'T' is not INSTANCE.VARIABLE$"),
    ("x.s=0 1", r"'0 1' has no \{...\}: a fixed value is given with --set"),
    ("x.s=0 {T", r"^--derive x.s: unbalanced '\{' at character 3 of '0 \{T' \(a brace "
                 r"is written \{\{ or \}\}\)$"),
    ("x.s=0 T}", r"unbalanced '\}' at character 4"),
    ("x.s={}", r"\{\}: the expression is empty"),
    ("x.s={max(T)}", r"'max\(T\)' is not arithmetic on the case's values"),
    ("x.s={T > 1}", r"'T > 1' is not arithmetic"),
    ("x.s={time}", r"'time' is not arithmetic"),
    ("x.s={2[s]}", r"without \[unit\]"),
])
def test_bad_derivations_are_refused_when_parsed(spec: str, message: str) -> None:
    with pytest.raises(UsageError, match=message) as caught:
        parse_derivation(spec)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"grid": ["T=1"], "derivations": ["x.s={U}"]},
     r"--derive x.s: case 0 \(grid\) has no value 'U'"),
    ({"grid": ["T=a,b"], "derivations": ["x.s={T}"]}, r"'T' of case 0 \(grid\) is 'a', not a "
                                                       "number"),
    ({"grid": ["T=0"], "derivations": ["x.s={1 / T}"]}, r"\{1 / T\} is inf on case 0"),
    ({"grid": ["x.s=1"], "derivations": ["x.s={x.s}"]}, r"also varied by the sweep"),
    ({"grid": ["T=1"], "common": [("x.s", "1")], "derivations": ["x.s={T}"]},
     r"--derive x.s: also set by --set"),
    ({"grid": ["T=1"], "derivations": ["x.s={T}", "x.s={T}"]}, r"x.s: derived twice"),
    ({"grid": ["Tt=1"], "derivations": ["x.s={T}"]}, r"has no value 'T'"),
    ({"grid": ["T=1", "U=2"], "derivations": ["x.s={T}"]},
     r"--grid U: not INSTANCE.VARIABLE, and no --derive reads it"),
])
def test_derivations_that_cannot_be_made_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(UsageError, match=message):
        build_cases(**kwargs)


def test_a_case_file_declares_derivations_and_label_columns(tmp_path: Path) -> None:
    path = tmp_path / "cases.csv"
    path.write_text("# segment durations of the rotation study\n"
                    "#derive planner.via_times = 0 {T}\n"
                    "plan,T,planner.order\n"
                    "cubic,2,3\n"
                    "# a comment between rows\n"
                    "quintic,2.5,5\n")
    rows, derivations = read_case_file(path)
    assert rows == [(f"{path}:4", {"plan": "cubic", "T": "2", "planner.order": "3"}),
                    (f"{path}:6", {"plan": "quintic", "T": "2.5", "planner.order": "5"})]
    assert [(d.name, d.template, d.source) for d in derivations] == [
        ("planner.via_times", "0 {T}", f"{path}:2")]
    cases = build_cases(cases_file=path, derivations=["x.s={T * 2}"])
    assert [c.labels for c in cases] == [(("plan", "cubic"), ("T", "2")),
                                         (("plan", "quintic"), ("T", "2.5"))]
    assert [c.overrides for c in cases] == [
        (("planner.order", "3"), ("planner.via_times", "0 2"), ("x.s", "4")),
        (("planner.order", "5"), ("planner.via_times", "0 2.5"), ("x.s", "5"))]


def test_labels_enter_the_case_id_only_where_there_are_some() -> None:
    inputs = {"system": "abc"}
    plain = case_id(inputs, [("a.x", "1")])
    assert plain == case_id(inputs, [("a.x", "1")], ())  # ids of earlier sweeps unchanged
    assert case_id(inputs, [("a.x", "1")], [("plan", "a")]) != plain
    assert case_id(inputs, [("a.x", "1")], [("plan", "a")]) != \
        case_id(inputs, [("a.x", "1")], [("plan", "b")])


def test_derive_without_derivations_returns_the_cases() -> None:
    cases = build_cases(grid=["a.x=1,2"])
    assert derive(cases, []) == cases


# -- conditions ----------------------------------------------------------------------------

TIME = np.array([0.0, 1.0, 2.0])
COLUMNS = {"d.sat": np.array([0.0, 0.0, 0.5]), "d.U": np.array([1.0, 30.0, 2.0])}
UNITS = {"d.sat": "s", "d.U": "V"}


def test_only_the_conditions_that_hold_give_reasons() -> None:
    sat = parse_metric("sat=final(d.sat)")
    holds = parse_condition("sat > 0", definitions=[sat])
    passes = parse_condition("max(abs(d.U)) >= 31[V]")
    assert judge([holds, passes], TIME, COLUMNS, UNITS) == [
        "--fail-if 'sat > 0' holds (sat = 0.5 s)"]
    assert judge([passes], TIME, COLUMNS, UNITS) == []


def test_conditions_decide_comparisons_and_logic() -> None:
    sat = parse_metric("sat=final(d.sat)")
    cases = {"sat > 0": True, "sat > 0.5": False, "sat >= 0.5": True, "sat < 0.5": False,
             "sat <= 0.5": True, "not sat > 0": False, "sat > 1 or max(d.U) > 29": True,
             "sat > 0 and max(d.U) > 30": False}
    for text, expected in cases.items():
        reasons = judge([parse_condition(text, definitions=[sat])], TIME, COLUMNS, UNITS)
        assert bool(reasons) is expected, text


def test_the_reason_shows_names_and_values_with_units() -> None:
    sat = parse_metric("sat=final(d.sat)")
    either = parse_condition("max(d.U) > 40 or sat >= 0.5", definitions=[sat])
    assert judge([either], TIME, COLUMNS, UNITS) == [
        "--fail-if 'max(d.U) > 40 or sat >= 0.5' holds (max(d.U) = 30 V; sat = 0.5 s)"]


def test_a_condition_that_cannot_be_decided_fails() -> None:
    never = parse_condition("first_time(d.U > 100) > 1")
    beyond = parse_condition("max(d.U, window=1:5) > 100")
    reasons = judge([never, beyond], TIME, COLUMNS, UNITS)
    assert reasons[0].startswith("--fail-if 'first_time(d.U > 100) > 1' cannot be decided "
                                 "(a value is NaN)")
    assert "window 1:5 s is not inside the run (0 to 2 s)" in reasons[1]


@pytest.mark.parametrize(("text", "message"), [
    ("", r"the condition is empty"),
    ("max(d.U)", r"is a number, not a condition"),
    ("d.U > 1", r"'d.U' in 'd.U > 1' is a signal over time: say which of its values"),
    ("satt > 0", r"unknown name 'satt'.*\(did you mean 'sat'\?\)"),
    ("max(d.U) == 1", r"'==' is not supported"),
])
def test_bad_conditions_are_refused_when_parsed(text: str, message: str) -> None:
    with pytest.raises(UsageError, match=message) as caught:
        parse_condition(text, definitions=[parse_metric("sat=final(d.sat)")])
    assert "\n" not in str(caught.value)


# -- user verdicts on runs and sweeps ------------------------------------------------------

def test_a_run_fails_its_verdict_where_the_user_says(chain: Path, tmp_path: Path) -> None:
    x_end = 2 * X_END_PER_K  # k = 2
    failed = orchestrator.simulate(chain, fail_if=[f"final(integrator.x) > {x_end / 2}"])
    assert failed.verdict == "failed" and failed.status == "completed"
    assert failed.summary.verdict_reasons[0] == (
        f"--fail-if 'final(integrator.x) > {x_end / 2}' holds (final(integrator.x) = "
        f"{x_end:.6g})")
    passed = orchestrator.simulate(chain, fail_if=f"final(integrator.x) > {x_end * 2}")
    assert passed.verdict != "failed"
    assert passed.record["fail_if"] == [f"final(integrator.x) > {x_end * 2}"]


def test_the_command_line_exits_1_and_records_why(chain: Path, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "r.csv"
    code = cli.main([str(chain), "-q", "-o", str(out),
                     "--fail-if", "max(integrator.x) > 0.01"])
    assert code == 1
    assert "verdict failed: --fail-if 'max(integrator.x) > 0.01' holds" in \
        capsys.readouterr().err
    assert out.read_text().count("\n") == 22  # the header and every row (0 to 20) kept
    code = cli.main([str(chain), "-q", "-o", str(out), "--fail-if", "max(integrator.x) > 1"])
    assert code == 0


@pytest.mark.parametrize(("condition", "extra", "message"), [
    ("max(integratr.x) > 1", [], r"unknown column 'integratr.x' \(did you mean "
                                 r"'integrator.x'\?\)"),
    ("max(integrator.x) > 1", ["--variables", "gain.y"],
     r"column 'integrator.x' is not recorded \(add it to --variables\)"),
    ("max(integrator.x, window=0:5) > 1", [], r"time 5 s is outside the run"),
    ("max(integrator.x) > 1[V]", [], r"compares"),
])
def test_conditions_are_checked_before_the_run(chain: Path, tmp_path: Path, condition: str,
                                               extra: list[str], message: str,
                                               capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "r.csv"
    assert cli.main([str(chain), "-q", "-o", str(out), "--fail-if", condition, *extra]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and re.search(message, err)
    assert not out.exists()


def test_a_sweep_with_labels_derived_values_and_a_user_verdict(chain: Path,
                                                              tmp_path: Path) -> None:
    """k derived from a case value, linked to the ramp's slope; the cases whose final x
    exceeds the threshold fail their verdict, the others pass; the table carries the
    case value as a number."""
    threshold = 3 * X_END_PER_K  # k * slope > 3 fails
    table = orchestrator.sweep(
        chain, grid=["K=1,2,4"], derive=["gain.k={K}"],
        metrics=["x_end=final(integrator.x)"], fail_if=[f"x_end > {threshold!r}"],
        workers=1, output_dir=tmp_path / "study", progress=False)
    assert list(table["K"]) == [1.0, 2.0, 4.0] and table["K"].dtype == float
    assert list(table["gain.k"]) == [1.0, 2.0, 4.0]
    assert list(table["x_end"]) == pytest.approx([X_END_PER_K * k for k in (1, 2, 4)],
                                                 rel=1e-12)
    assert list(table["status"]) == ["completed"] * 3
    assert list(table["verdict"].eq("failed")) == [False, False, True]
    assert "--fail-if 'x_end > " in table["verdict_reasons"][2]
    manifest = (tmp_path / "study" / "sweep.json").read_text()
    assert "fail_if" in manifest and "gain.k={K}" in manifest


def test_a_dry_run_lists_case_values_and_derived_values(chain: Path) -> None:
    table = orchestrator.sweep(chain, grid=["ramp.slope,gain.k=1,3", "T=0.5,1"],
                               derive={"integrator.x0": "{T / 10}"}, dry_run=True)
    assert list(table.columns) == ["case", "case_id", "T", "ramp.slope", "gain.k",
                                   "integrator.x0"]
    assert list(table["integrator.x0"]) == ["0.05", "0.1", "0.05", "0.1"]
    assert list(table["ramp.slope"]) == list(table["gain.k"]) == ["1", "1", "3", "3"]


def test_a_case_value_named_like_a_table_column_is_refused(chain: Path) -> None:
    with pytest.raises(UsageError, match="case value 'status': a column of the table"):
        orchestrator.sweep(chain, grid=["status=1"], derive=["gain.k={status}"],
                           dry_run=True)


def test_a_judge_given_a_run_without_its_columns_says_which() -> None:
    from orchestrator.judges import FailIf
    from orchestrator.master import ColumnInfo, RunInfo

    judge_ = FailIf([parse_condition("max(d.U) > 1"), parse_condition("max(d.I) > 1")])
    info = RunInfo(0.0, 1.0, 0.1, "", "jacobi", columns=(ColumnInfo("d.U", "d", "U", "Real",
                                                                    "V"),))
    with pytest.raises(UsageError, match=r"^--fail-if: column 'd.I' is not recorded "
                                         r"\(add it to --variables\)$"):
        judge_.start(["d.U"], info)
    judge_ = FailIf([parse_condition("max(d.U) > 1[V]")])
    judge_.start(["d.X", "d.U"], info)  # the needed column wherever it is
    for t, u in ((0.0, 0.5), (0.5, 2.0), (1.0, 0.0)):
        judge_.record(t, [9.0, u])
    from orchestrator.master import RunSummary

    assert judge_.verdict_reasons(RunSummary(info)) == [
        "--fail-if 'max(d.U) > 1[V]' holds (max(d.U) = 2 V)"]
    failed = RunSummary(info, error="it broke")
    assert judge_.verdict_reasons(failed) == []  # a failed run is not judged



def test_arithmetic_negates_and_bounds_its_length() -> None:
    assert parse_derivation("x.s={-T * 2} {-(T - 5)}").text({"T": "1.5"}, "c") == "-3 3.5"
    long = "T" * 4001  # one name of 4001 characters
    with pytest.raises(UsageError, match="longer than 4000 characters"):
        parse_derivation(f"x.s={{{long}}}")
    parse_derivation(f"x.s={{{long[:-1]}}}")  # 4000: accepted
    with pytest.raises(UsageError, match=r"^--fail-if '.*': the condition is longer than "
                                         r"4000 characters$"):
        parse_condition("max(a." + "x" * 3990 + ") > 0")  # 4001 characters
    with pytest.raises(UsageError, match="unknown name"):  # 4000: parsed, then refused
        parse_condition("max(a." + "x" * 3989 + ") > q")


def test_a_condition_is_named_by_its_text_and_constants_show_no_values() -> None:
    condition = parse_condition("  1 > 0 ")
    assert (condition.name, condition.expression, condition.source) == ("1 > 0", "1 > 0",
                                                                        "--fail-if")
    assert judge([condition], TIME, COLUMNS, UNITS) == ["--fail-if '1 > 0' holds"]
    with pytest.raises(UsageError, match=r"^--fail-if 'max\(d.U\)': 'max\(d.U\)' is a "
                                         r"number, not a condition: compare it, e.g. "
                                         r"max\(x\) > 1$"):
        parse_condition("max(d.U)")
    with pytest.raises(UsageError, match=r"unknown name 'q'.*character 1 of 'q > 1'\)?$"):
        parse_condition("q > 1")  # nothing close: no suggestion
