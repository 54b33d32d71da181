"""``orchestrate compare`` and :func:`orchestrator.compare` with known answers.

Every CSV here is written by the test itself (or by fmpy's writer), with values chosen
so that deviations, interpolated values and band edges are exact in binary floating
point: the expected numbers are exact, not approximate.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import orchestrator
from orchestrator.check import (
    DEFAULT_ATOL,
    DEFAULT_RTOL,
    compare,
    parse_tolerance_override,
    read_table,
    read_tolerance_file,
)
from orchestrator.cli import main
from orchestrator.errors import InputError, UsageError

REPO = Path(__file__).resolve().parents[3]


def write_csv(path: Path, header: list[str], rows: list[list[object]], quote: bool = True
              ) -> Path:
    names = [f'"{n}"' if quote else n for n in header]
    lines = [",".join(names)] + [",".join(repr(float(v)) if isinstance(v, float) else str(v)
                                          for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def linear(tmp_path: Path) -> Path:
    """Reference a(t) = t on t = 0, 1, 2, 3."""
    return write_csv(tmp_path / "ref.csv", ["time", "a"], [[0, 0], [1, 1], [2, 2], [3, 3]])


# -- deviations, bands, verdicts ----------------------------------------------------------

def test_exact_deviation_worst_point_and_ratio(tmp_path: Path, linear: Path) -> None:
    result = write_csv(tmp_path / "res.csv", ["time", "a"],
                       [[0, 0], [1, 1.5], [2, 2], [3, 2.75]])
    absolute = compare(result, linear, rtol=0, atol=1, tolerances=False)["a"]
    assert absolute.passed
    assert (absolute.worst_time, absolute.worst_deviation, absolute.worst_band,
            absolute.worst_ratio) == (1.0, 0.5, 1.0, 0.5)
    assert list(absolute.deviation) == [0.0, 0.5, 0.0, -0.25]
    # rtol 0.25, atol 0: bands 0, 0.25, 0.5, 0.75 -> ratios 0 (0/0), 2, 0, 1/3.
    relative = compare(result, linear, rtol=0.25, atol=0, tolerances=False)["a"]
    assert not relative.passed and relative.outside == 1
    assert (relative.worst_time, relative.worst_ratio) == (1.0, 2.0)
    assert list(relative.band) == [0.0, 0.25, 0.5, 0.75]
    # The largest |deviation| is reported separately from the worst ratio.
    assert (relative.max_abs_deviation, relative.max_abs_time) == (0.5, 1.0)


def test_band_boundary_is_inside(tmp_path: Path) -> None:
    """band = atol + rtol*|ref| = 0.5 + 0.25*2 = 1 exactly; |dev| = 1 passes, one ulp more
    fails."""
    reference = write_csv(tmp_path / "ref.csv", ["time", "a"], [[0, 2.0], [1, 2.0]])
    at_edge = write_csv(tmp_path / "edge.csv", ["time", "a"], [[0, 3.0], [1, 1.0]])
    beyond = write_csv(tmp_path / "beyond.csv", ["time", "a"],
                       [[0, float(np.nextafter(3.0, 4.0))], [1, 1.0]])
    edge = compare(at_edge, reference, rtol=0.25, atol=0.5, tolerances=False)
    assert edge.passed and edge["a"].worst_ratio == 1.0
    assert list(edge["a"].deviation) == [1.0, -1.0]
    over = compare(beyond, reference, rtol=0.25, atol=0.5, tolerances=False)
    assert not over.passed and over["a"].outside == 1 and over["a"].worst_time == 0.0


def test_range_band(tmp_path: Path) -> None:
    """range_tol 0.125 of the reference's range 4 -> band 0.5 everywhere."""
    reference = write_csv(tmp_path / "ref.csv", ["time", "a"], [[0, 0.0], [1, 4.0]])
    inside = write_csv(tmp_path / "in.csv", ["time", "a"], [[0, 0.5], [1, 4.0]])
    outside = write_csv(tmp_path / "out.csv", ["time", "a"],
                        [[0, float(np.nextafter(0.5, 1.0))], [1, 4.0]])
    kwargs = dict(rtol=0, atol=0, range_tol=0.125, tolerances=False)
    assert compare(inside, reference, **kwargs)["a"].worst_band == 0.5
    assert compare(inside, reference, **kwargs).passed
    assert not compare(outside, reference, **kwargs).passed
    flags = ["--rtol", "0", "--atol", "0", "--range-tol", "0.125"]
    assert main(["compare", str(inside), str(reference), *flags]) == 0
    assert main(["compare", str(outside), str(reference), *flags]) == 1


def test_zero_band_needs_exact_equality(tmp_path: Path, linear: Path) -> None:
    exact = write_csv(tmp_path / "res.csv", ["time", "a"], [[0, 0], [3, 3]])
    comparison = compare(exact, linear, rtol=0, atol=0, tolerances=False)
    assert comparison.passed and comparison["a"].worst_ratio == 0.0
    off = write_csv(tmp_path / "off.csv", ["time", "a"], [[0, 1e-300], [3, 3]])
    assert compare(off, linear, rtol=0, atol=0, tolerances=False)["a"].worst_ratio == np.inf


def test_defaults_are_numpy_isclose(tmp_path: Path, linear: Path) -> None:
    result = write_csv(tmp_path / "res.csv", ["time", "a"], [[0, 0], [3, 3]])
    tolerance = compare(result, linear)["a"].tolerance
    assert (tolerance.rtol, tolerance.atol, tolerance.range_tol) == (1e-5, 1e-8, 0.0)
    assert (DEFAULT_RTOL, DEFAULT_ATOL) == (1e-5, 1e-8)
    assert tolerance.origin == {"rtol": "default", "atol": "default", "range_tol": "default"}


# -- the time grid ---------------------------------------------------------------------

def test_result_interpolated_linearly_at_reference_times(tmp_path: Path) -> None:
    """Result y = t^2 sampled at 0, 2, 4: its linear interpolant is 2 at t = 1, 10 at
    t = 3, 1 at t = 0.5 and 13 at t = 3.5 (exact in binary)."""
    result = write_csv(tmp_path / "res.csv", ["time", "y"], [[0, 0], [2, 4], [4, 16]])
    reference = write_csv(tmp_path / "ref.csv", ["time", "y"],
                          [[0, 0], [0.5, 1], [1, 2], [2, 4], [3, 10], [3.5, 13], [4, 16]])
    comparison = compare(result, reference, rtol=0, atol=0, tolerances=False)
    assert comparison.passed
    assert list(comparison["y"].result) == [0, 1, 2, 4, 10, 13, 16]
    assert comparison.compared_rows == 7


def test_result_rows_between_reference_times_are_not_used(tmp_path: Path) -> None:
    """Only the reference grid is checked: a spike between its times is not seen."""
    result = write_csv(tmp_path / "res.csv", ["time", "y"], [[0, 0], [0.5, 99], [1, 0]])
    reference = write_csv(tmp_path / "ref.csv", ["time", "y"], [[0, 0], [1, 0]])
    assert compare(result, reference, rtol=0, atol=0, tolerances=False).passed


def test_times_within_a_nanosecond_coincide(tmp_path: Path) -> None:
    """0.30000000000000004 (accumulated 0.1 steps) is the reference's 0.3: the result
    row is used as is, not interpolated towards its neighbour."""
    result = write_csv(tmp_path / "res.csv", ["time", "y"],
                       [[0.0, 0.0], [0.1 + 0.1 + 0.1, 5.0], [1.0, 1000.0]])
    reference = write_csv(tmp_path / "ref.csv", ["time", "y"], [[0.0, 0.0], [0.3, 5.0]])
    comparison = compare(result, reference, rtol=0, atol=0, tolerances=False)
    assert comparison.passed and list(comparison["y"].result) == [0.0, 5.0]


def test_jump_in_both_files_compares_left_with_left_right_with_right(tmp_path: Path) -> None:
    reference = write_csv(tmp_path / "ref.csv", ["time", "y"],
                          [[0, 0], [1, 1], [1, 5], [2, 5]])
    result = write_csv(tmp_path / "res.csv", ["time", "y"],
                       [[0, 0], [1, 1.25], [1, 5.5], [2, 5]])
    column = compare(result, reference, rtol=0, atol=1, tolerances=False)["y"]
    assert list(column.time) == [0, 1, 1, 2]
    assert list(column.deviation) == [0, 0.25, 0.5, 0]
    assert column.worst_deviation == 0.5


def test_jump_in_the_reference_only_uses_the_closer_limit(tmp_path: Path) -> None:
    """The result's single row at t = 1 holds the right limit: it is compared with 5."""
    reference = write_csv(tmp_path / "ref.csv", ["time", "y"],
                          [[0, 0], [1, 1], [1, 5], [2, 5]])
    result = write_csv(tmp_path / "res.csv", ["time", "y"], [[0, 0], [1, 5.25], [2, 5]])
    column = compare(result, reference, rtol=0, atol=0.5, tolerances=False)["y"]
    assert column.passed
    assert list(column.time) == [0, 1, 2] and list(column.deviation) == [0, 0.25, 0]


def test_jump_in_the_result_only_uses_the_closer_limit(tmp_path: Path) -> None:
    reference = write_csv(tmp_path / "ref.csv", ["time", "y"], [[0, 0], [1, 1], [2, 1]])
    result = write_csv(tmp_path / "res.csv", ["time", "y"],
                       [[0, 0], [1, 0.0], [1, 1.0], [2, 1]])
    column = compare(result, reference, rtol=0, atol=0, tolerances=False)["y"]
    assert column.passed and list(column.result) == [0, 1, 1]


def test_interpolation_does_not_cross_a_jump_of_the_result(tmp_path: Path) -> None:
    """Between t = 0 and 1 the result is 0, after its jump at 1 it is 10."""
    result = write_csv(tmp_path / "res.csv", ["time", "y"],
                       [[0, 0], [1, 0], [1, 10], [2, 10]])
    reference = write_csv(tmp_path / "ref.csv", ["time", "y"], [[0.5, 0], [1.5, 10]])
    column = compare(result, reference, rtol=0, atol=0, tolerances=False)["y"]
    assert column.passed and list(column.result) == [0, 10]


def test_partial_coverage_fails_unless_allowed(tmp_path: Path, linear: Path) -> None:
    short = write_csv(tmp_path / "res.csv", ["time", "a"], [[0, 0], [1, 1]])
    comparison = compare(short, linear, tolerances=False)
    assert comparison.compared_rows == 2 and comparison.uncovered_rows == 2
    assert comparison.columns[0].passed and not comparison.passed
    assert comparison.exit_code == 1
    assert "the result covers 0 .. 1 s of the reference's 0 .. 3 s" in comparison.report()
    assert compare(short, linear, tolerances=False, allow_partial=True).passed


# -- columns -----------------------------------------------------------------------------

def test_extra_result_columns_ignored_and_variables_select(tmp_path: Path) -> None:
    reference = write_csv(tmp_path / "ref.csv", ["time", "body.x", "body.y", "arm.q"],
                          [[0, 1, 2, 3], [1, 1, 2, 3]])
    result = write_csv(tmp_path / "res.csv", ["time", "arm.q", "body.y", "body.x", "z", "w"],
                       [[0, 3, 2, 1, 0, 0], [1, 3, 2, 1, 0, 0]])
    everything = compare(result, reference, tolerances=False)
    assert [c.name for c in everything.columns] == ["body.x", "body.y", "arm.q"]
    assert everything.ignored == ["z", "w"]
    assert "2 result column(s) not in the reference ignored" in everything.report()
    body = compare(result, reference, tolerances=False, variables=["body.*"])
    assert [c.name for c in body.columns] == ["body.x", "body.y"]
    assert body.not_selected == ["arm.q"]
    with pytest.raises(UsageError, match=r"pattern 'nothing\.\*' matches no column"):
        compare(result, reference, variables=["nothing.*"])
    with pytest.raises(UsageError, match="'z' is not a column of"):
        compare(result, reference, variables=["z"])


def test_reads_fmpy_csv_with_booleans(tmp_path: Path) -> None:
    """fmpy's writer (independent of this code) quotes names and writes bools as
    True/False."""
    from fmpy.util import write_csv as fmpy_write_csv

    data = np.array([(0.0, 1.5, True, 3), (0.5, 2.5, False, 4)],
                    dtype=[("time", float), ("x", float), ("flag", bool), ("n", np.int32)])
    path = tmp_path / "fmpy.csv"
    fmpy_write_csv(str(path), data)
    table = read_table(path)
    assert table.names == ("x", "flag", "n")
    assert table.values.tolist() == [[1.5, 1.0, 3.0], [2.5, 0.0, 4.0]]
    assert list(table.time) == [0.0, 0.5]


@pytest.mark.parametrize("reference", sorted(
    [*REPO.glob("fmus/*/*_ref.csv"), REPO / "ssp/reference/arm2_ref.csv"]))
def test_shipped_references_read_and_match_themselves(reference: Path) -> None:
    """Every shipped reference parses; compared with itself every deviation is 0."""
    table = read_table(reference)
    header = reference.read_text().splitlines()[0].split(",")
    assert table.names == tuple(h.strip('"') for h in header[1:])
    assert table.values.shape == (len(reference.read_text().splitlines()) - 1,
                                  len(header) - 1)
    comparison = compare(reference, reference, rtol=0, atol=0, tolerances=False)
    assert comparison.passed
    assert all(c.max_abs_deviation == 0.0 for c in comparison.columns)


# -- tolerances ---------------------------------------------------------------------------

def test_tolerance_file_keys(tmp_path: Path) -> None:
    opt = tmp_path / "t.opt"
    opt.write_text("StartTime, 0.0\nStopTime, 3.0\nStepSize, 0.01\nRelTol, 1e-06\n"
                   "AbsTol, 2e-9\nRelTol.rotation.i, 0.01\nAbsTol.rotation.i, 0.5\n"
                   "RangeTol.body.*, 0.001\nStartValue.planner.via_times, 0 1 5 10\n"
                   "Input.rotation.U, 24\n# a comment\n\n")
    values = {k: v for k, (v, _) in read_tolerance_file(opt).values.items()}
    assert values == {("rtol", None): 1e-6, ("atol", None): 2e-9,
                      ("rtol", "rotation.i"): 0.01, ("atol", "rotation.i"): 0.5,
                      ("range_tol", "body.*"): 0.001}


@pytest.mark.parametrize("line, message", [
    ("RelTol 1e-3", "line 1: 'RelTol 1e-3' is not 'key, value'"),
    ("RelTol, abc", "line 1: RelTol: 'abc' is not a number"),
    ("AbsTol, -1", "line 1: AbsTol: tolerance -1.0 must be a finite number >= 0"),
    ("RelTol., 1", "line 1: 'RelTol.' names no column"),
])
def test_bad_tolerance_file_names_the_line(tmp_path: Path, line: str, message: str) -> None:
    opt = tmp_path / "bad.opt"
    opt.write_text(line + "\n")
    with pytest.raises(InputError, match=f"bad.opt: {message}"):
        read_tolerance_file(opt)


def test_tolerance_precedence(tmp_path: Path) -> None:
    """--tolerance COLUMN > file RelTol.COLUMN > --rtol > file RelTol > default; an exact
    name beats a pattern."""
    names = ["a", "b", "c", "d"]
    reference = write_csv(tmp_path / "ref.csv", ["time", *names], [[0, 1, 1, 1, 1]])
    opt = tmp_path / "ref.opt"
    opt.write_text("RelTol, 0.5\nRelTol.b, 0.25\nRelTol.a, 0.125\nAbsTol.c, 3\n")
    result = reference
    chosen = {c.name: c.tolerance for c in compare(
        result, reference, tolerance=[("a", 0.0625, None), ("?", 7.0, None), ("b", 0.75, 2.0)],
        tolerances=opt).columns}
    assert (chosen["a"].rtol, chosen["a"].origin["rtol"]) == (0.0625, "--tolerance a")
    assert chosen["b"].rtol == 0.75 and chosen["b"].atol == 2.0
    assert (chosen["c"].rtol, chosen["c"].origin["rtol"]) == (7.0, "--tolerance ?")
    assert chosen["c"].atol == 3.0 and chosen["c"].origin["atol"] == "ref.opt:4"
    chosen = {c.name: c.tolerance for c in compare(result, reference, rtol=0.375,
                                                   tolerances=opt).columns}
    assert chosen["b"].rtol == 0.25 and chosen["b"].origin["rtol"] == "ref.opt:2"
    assert chosen["d"].rtol == 0.375 and chosen["d"].origin["rtol"] == "--rtol"
    assert chosen["d"].atol == DEFAULT_ATOL
    chosen = {c.name: c.tolerance for c in compare(result, reference, tolerances=opt).columns}
    assert chosen["d"].rtol == 0.5 and chosen["d"].origin["rtol"] == "ref.opt:1"


def test_tolerance_naming_no_column_is_an_error(tmp_path: Path, linear: Path) -> None:
    opt = tmp_path / "typo.opt"
    opt.write_text("RelTol.b, 0.1\n")
    with pytest.raises(InputError, match=r"typo.opt: line 1: RelTol.b: names no column"):
        compare(linear, linear, tolerances=opt)
    with pytest.raises(InputError, match="--tolerance x.*: names no column"):
        compare(linear, linear, tolerance={"x.*": 0.1})


def test_tolerance_override_syntax() -> None:
    assert parse_tolerance_override("rotation.i=0.01") == ("rotation.i", 0.01, None)
    assert parse_tolerance_override("body.*=0,1e-3") == ("body.*", 0.0, 1e-3)
    for bad in ("rotation.i", "=1", "x=", "x=1,2,3", "x=a", "x=-1"):
        with pytest.raises(InputError):
            parse_tolerance_override(bad)


def test_opt_beside_the_reference_is_used_and_said(tmp_path: Path, linear: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    result = write_csv(tmp_path / "res.csv", ["time", "a"], [[0, 0], [3, 3.5]])
    assert main(["compare", str(result), str(linear)]) == 1  # default rtol 1e-5
    assert "tolerances:" not in capsys.readouterr().out
    (tmp_path / "ref.opt").write_text("StartTime, 0\nStopTime, 3\nRelTol, 0.25\n")
    assert main(["compare", str(result), str(linear)]) == 0
    out = capsys.readouterr().out
    assert f"tolerances: {tmp_path / 'ref.opt'} (found beside the reference)" in out
    # An explicit file wins over the one beside the reference.
    strict = tmp_path / "strict.opt"
    strict.write_text("RelTol, 0.01\n")
    assert main(["compare", str(result), str(linear), "--tolerances", str(strict)]) == 1
    assert f"tolerances: {strict}\n" in capsys.readouterr().out


def test_shipped_reference_finds_its_opt() -> None:
    """JointMotor_servo_ref.csv -> JointMotor_servo_ref.opt beside it."""
    reference = REPO / "fmus/joint_motor/JointMotor_servo_ref.csv"
    comparison = compare(reference, reference)
    assert comparison.tolerance_file is not None
    assert comparison.tolerance_file.path == reference.with_suffix(".opt")


# -- the command line ---------------------------------------------------------------------

def test_cli_report_and_exit_codes(tmp_path: Path, linear: Path,
                                   capsys: pytest.CaptureFixture) -> None:
    result = write_csv(tmp_path / "res.csv", ["time", "a", "extra"],
                       [[0, 0, 9], [1, 1.5, 9], [2, 2, 9], [3, 3, 9]])
    assert main(["compare", str(result), str(linear), "--atol", "1", "--rtol", "0"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    row = next(line for line in lines if line.startswith("a "))
    assert row.split()[:4] == ["a", "5.000e-01", "1", "1"]  # worst dev, at t, band
    assert row.split()[4] == "0.5"  # ratio
    assert lines[-1] == "PASS: 1 column(s) within tolerance (worst: a, 0.5 of its band at " \
                        "t = 1 s)"
    assert "1 result column(s) not in the reference ignored" in "\n".join(lines)
    assert main(["compare", str(result), str(linear), "--tolerance", "a=0,0.25"]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    # the reference a = t over 0 .. 3 s: the deviation 0.5 is 16.7 % of its range 3
    assert lines[-1] == ("FAIL: 1 of 1 column(s) outside tolerance, worst a: +0.5 at "
                         "t = 1 s (16.7 % of range, 2x band)")
    assert "FAIL (1 point(s) outside)" in "\n".join(lines)


@pytest.mark.parametrize("case, message", [
    ("missing-file", "{tmp}/nothing.csv: no such file"),
    ("missing-column", "{tmp}/res.csv: no column 'b' of the reference {tmp}/ref.csv"),
    ("no-overlap", "{tmp}/res.csv: its time range 5 .. 6 s does not overlap the reference's "
                   "0 .. 1 s ({tmp}/ref.csv)"),
    ("not-a-number", "{tmp}/res.csv: column 'b', line 3: 'abc' is not a number"),
    ("nan", "{tmp}/res.csv: column 'b' is nan at t = 1 s (line 3)"),
    ("inf-reference", "{tmp}/ref.csv: column 'a' is inf at t = 0 s (line 2)"),
    ("short-row", "{tmp}/res.csv: line 3: 2 values for 3 columns"),
    ("decreasing", "{tmp}/res.csv: time decreases at line 4 (1.0 -> 0.5)"),
    ("empty", "{tmp}/res.csv: empty file (no header row)"),
    ("duplicate", "{tmp}/res.csv: column 'a' appears twice in the header"),
    ("time-only", "{tmp}/ref.csv: no column besides time to compare"),
    ("bad-tolerance", "--tolerance 'a': expected COLUMN=RTOL[,ATOL]"),
    ("bad-pattern", "--variables: pattern 'q.*' matches no column of {tmp}/ref.csv"),
    ("no-variables", "--variables: no column named (to compare with {tmp}/ref.csv)"),
])
def test_cli_bad_input_exits_2_with_one_line(tmp_path: Path, case: str, message: str,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """In process (where mutation testing sees the code), then as the installed command
    (no traceback, nothing on stdout)."""
    reference = write_csv(tmp_path / "ref.csv", ["time", "a", "b"], [[0, 1, 2], [1, 1, 2]])
    rows = {"no-overlap": [[5, 1, 2], [6, 1, 2]], "not-a-number": [[0, 1, 2], [1, 1, "abc"]],
            "nan": [[0, 1, 2], [1, 1, "nan"]], "short-row": [[0, 1, 2], [1, 1]],
            "decreasing": [[0, 1, 2], [1.0, 1, 2], [0.5, 1, 2]]}
    result = tmp_path / "res.csv"
    write_csv(result, ["time", "a", "b"], rows.get(case, [[0, 1, 2], [1, 1, 2]]))
    argv = ["compare", str(result), str(reference)]
    if case == "missing-file":
        argv[1] = str(tmp_path / "nothing.csv")
    elif case == "missing-column":
        write_csv(result, ["time", "a"], [[0, 1], [1, 1]])
    elif case == "inf-reference":
        write_csv(reference, ["time", "a", "b"], [[0, "inf", 2], [1, 1, 2]])
    elif case == "empty":
        result.write_text("\n")
    elif case == "time-only":
        write_csv(reference, ["time"], [[0], [1]])
    elif case == "duplicate":
        write_csv(result, ["time", "a", "a"], [[0, 1, 2]])
    elif case == "bad-tolerance":
        argv += ["--tolerance", "a"]
    elif case == "bad-pattern":
        argv += ["--variables", "q.*"]
    elif case == "no-variables":  # used to compare nothing and pass (exit 0)
        argv += ["--variables", ","]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.strip().splitlines() == ["orchestrate: error: "
                                                 + message.format(tmp=tmp_path)]
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", *argv],
                          capture_output=True, text=True)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines == ["orchestrate: error: " + message.format(tmp=tmp_path)]
    assert proc.stdout == ""


def test_cli_plot_has_one_row_per_column(tmp_path: Path, linear: Path) -> None:
    import matplotlib.image

    reference = write_csv(tmp_path / "ref2.csv", ["time", "a", "b"], [[0, 0, 1], [1, 1, 1]])
    result = write_csv(tmp_path / "res.csv", ["time", "a", "b"], [[0, 0, 1], [1, 1.5, 1]])
    plot = tmp_path / "diff.png"
    assert main(["compare", str(result), str(reference), "--plot", str(plot)]) == 1
    height, width = matplotlib.image.imread(plot).shape[:2]
    assert (height, width) == (round(2 * 2.2 * 90), 11 * 90)  # 2 rows of 2.2 in, 90 dpi


def test_public_names() -> None:
    assert orchestrator.compare is compare
    assert orchestrator.read_table is read_table


# -- a real run against an independently computed reference --------------------------------

@pytest.mark.integration
def test_real_run_against_closed_form(tmp_path: Path) -> None:
    """ramp -> gain (k = 2) -> integrator under Gauss-Seidel, h = 0.1: x_n = h^2 n (n + 1)
    and gain.y = 2 t (closed form, computed here). The reference grid is offset by half
    a step in part, so the result is interpolated: at t = (n + 1/2) h the interpolant of
    x is (x_n + x_{n+1}) / 2 = h^2 (n + 1)^2."""
    from tests.support.ssp_helpers import (
        build_test_fmus,
        component,
        connection,
        inline_parameters,
        write_ssd,
    )

    system = tmp_path / "sys"
    (system / "resources").mkdir(parents=True)
    for path in build_test_fmus(tmp_path / "fmus").values():
        shutil.copy(path, system / "resources" / path.name)
    write_ssd(system, [component("ramp", "CoRamp"),
                       component("gain", "CoGain", bindings=inline_parameters({"k": 2.0})),
                       component("integrator", "CoIntegrator")],
              [connection("ramp.y", "gain.u"), connection("gain.y", "integrator.u")])
    out = tmp_path / "run.csv"
    run = subprocess.run([sys.executable, "-m", "orchestrator.cli", str(system), "-o", str(out),
                          "--step-size", "0.1", "--algorithm", "gauss-seidel", "-q"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    h = 0.1
    n = np.arange(10)
    grid = [(k * h, 2 * k * h, h * h * k * (k + 1)) for k in range(11)]
    middle = [((k + 0.5) * h, 2 * (k + 0.5) * h, h * h * (k + 1) ** 2) for k in n]
    rows = sorted(grid + middle)
    reference = write_csv(tmp_path / "closed_form.csv", ["time", "gain.y", "integrator.x"],
                          [list(r) for r in rows])
    # Measured: max |dev| 2.2e-16 in both columns (round-off); the band 2e-15 is 9x that.
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "compare", str(out),
                           str(reference), "--rtol", "0", "--atol", "2e-15"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "3 result column(s) not in the reference ignored" in proc.stdout
    assert proc.stdout.strip().splitlines()[-1].startswith("PASS: 2 column(s)")
    # Against the Jacobi answer x_n = h^2 n (n - 1) the run is 2 h^2 n off: 0.2 at t = 1.
    jacobi = write_csv(tmp_path / "jacobi.csv", ["time", "integrator.x"],
                       [[k * h, h * h * k * (k - 1)] for k in range(11)])
    comparison = compare(out, jacobi, rtol=0, atol=1e-12)
    column = comparison["integrator.x"]
    assert not comparison.passed and column.outside == 10
    assert column.worst_time == 1.0
    # Measured: 2.8e-16 relative at t = 1, 1.1e-16 absolute over all rows.
    assert column.worst_deviation == pytest.approx(0.2, rel=2e-15, abs=0)
    assert column.deviation == pytest.approx(2 * h * h * np.arange(11), rel=0, abs=1e-15)


# -- the report, line by line ---------------------------------------------------------------

@pytest.fixture
def partial(tmp_path: Path) -> tuple[Path, Path]:
    """Reference t = 0.5, 1, 2, 3 (a = t, long_name = 0, c = 7); result t = 1, 2, 2.5
    (a off by 0.25 at t = 1, long_name off by 2 at t = 2, an extra column z), with a run
    record giving a the unit m. Only reference times 1 and 2 are inside the result."""
    reference = write_csv(tmp_path / "ref.csv", ["time", "a", "long_name", "c"],
                          [[0.5, 0.5, 0, 7], [1, 1, 0, 7], [2, 2, 0, 7], [3, 3, 0, 7]],
                          quote=False)
    result = write_csv(tmp_path / "res.csv", ["time", "a", "long_name", "z"],
                       [[1, 1.25, 0, 0], [2, 2, 2, 0], [2.5, 2.5, 0, 0]], quote=False)
    (tmp_path / "res.run.json").write_text('{"columns": [{"name": "a", "unit": "m"}]}')
    return result, reference


def test_report_of_a_failing_partial_comparison(partial: tuple[Path, Path]) -> None:
    """atol 0.5: a deviates 0.25 (ratio 0.5), long_name 2 (ratio 4, outside)."""
    result, reference = partial
    report = compare(result, reference, rtol=0, atol=0.5, tolerances=False,
                     variables=["a", "long_name"]).report()
    assert report.splitlines() == [
        f"result:    {result} (3 rows, 1 .. 2.5 s)",
        f"reference: {reference} (4 rows, 0.5 .. 3 s)",
        "band: |result - reference| <= atol + rtol*|reference|",
        "2 column(s) compared at 2 reference times; 1 result column(s) not in the reference "
        "ignored; 1 reference column(s) not selected",
        "2 reference row(s) outside the result's time range not compared (use "
        "--allow-partial to accept that)",
        "column      worst dev    at t [s]       band    ratio     rtol     atol  unit",
        "a           2.500e-01           1        0.5      0.5        0      0.5  m",
        "long_name   2.000e+00           2        0.5        4        0      0.5         "
        "FAIL (1 point(s) outside)",
        "worst columns, by the largest |result - reference| relative to the reference's "
        "range (max - min):",
        "  long_name  +2  at t = 2 s  reference 0 throughout  4x band",
        "FAIL: 1 of 2 column(s) outside tolerance, worst long_name: +2 at t = 2 s (reference "
        "0 throughout, 4x band); the result covers 1 .. 2.5 s of the reference's 0.5 .. 3 s",
    ]


def test_report_with_a_range_band_and_partial_coverage_allowed(
        partial: tuple[Path, Path]) -> None:
    """range_tol 0.25 of a's range over the compared rows (1 .. 2, not 0.5 .. 3): band
    0.25, so the deviation 0.25 at t = 1 is exactly on the boundary (ratio 1, inside)."""
    result, reference = partial
    report = compare(result, reference, rtol=0, atol=0, range_tol=0.25, tolerances=False,
                     variables=["a"], allow_partial=True).report()
    assert report.splitlines()[2:] == [
        "band: |result - reference| <= atol + rtol*|reference| + range_tol*(max - min of "
        "reference)",
        "1 column(s) compared at 2 reference times; 1 result column(s) not in the reference "
        "ignored; 2 reference column(s) not selected",
        "2 reference row(s) outside the result's time range not compared",
        "column   worst dev    at t [s]       band    ratio     rtol     atol    range  unit",
        "a        2.500e-01           1       0.25        1        0        0     0.25  m",
        "PASS: 1 column(s) within tolerance (worst: a, 1 of its band at t = 1 s)",
    ]


@pytest.mark.parametrize(("count", "tail"), [
    (5, ["  c1  +1.11  at t = 1 s  reference 0 throughout  1.11x band"]),
    (6, ["  ... and 1 more failed column(s) in the table above"]),
])
def test_summary_names_the_five_worst_columns(count: int, tail: list[str]) -> None:
    """Column ck is 1.11111 k off a reference that is 0 throughout (no range to measure
    it by), where the band is 1: ranked by band ratio 1.11111 k, shown to 3 digits."""
    from orchestrator.check import Table

    names = [f"c{k}" for k in range(1, count + 1)]
    reference = Table.from_arrays("ref", [0.0, 1.0], {n: [0.0, 0.0] for n in names})
    result = Table.from_arrays("res", [0.0, 1.0], {n: [0.0, 1.11111 * k]
                                                   for k, n in enumerate(names, start=1)})
    comparison = compare(result, reference, rtol=0, atol=1)
    shown = [f"  c{k}  +{text}  at t = 1 s  reference 0 throughout  {text}x band"
             for k, text in [(6, "6.67"), (5, "5.56"), (4, "4.44"), (3, "3.33"), (2, "2.22")]
             if k <= count]
    worst = shown[0].split()[1]  # +6.67 or +5.56
    expected = [
        "worst columns, by the largest |result - reference| relative to the reference's "
        "range (max - min):", *shown, *tail,
        f"FAIL: {count} of {count} column(s) outside tolerance, worst c{count}: {worst} at "
        f"t = 1 s (reference 0 throughout, {worst[1:]}x band)"]
    assert comparison.report().splitlines()[-len(expected):] == expected


def test_verdict_of_a_zero_band_says_band_0() -> None:
    from orchestrator.check import Table

    reference = Table.from_arrays("ref", [0.0, 1.0], {"a": [0.0, 0.0]})
    result = Table.from_arrays("res", [0.0, 1.0], {"a": [0.0, 1e-300]})
    assert compare(result, reference, rtol=0, atol=0).report().splitlines()[-1] == (
        "FAIL: 1 of 1 column(s) outside tolerance, worst a: +1e-300 at t = 1 s (reference 0 "
        "throughout, band 0)")


def test_comparison_lookup_by_name() -> None:
    from orchestrator.check import Table

    table = Table.from_arrays("t", [0.0], {"a": [1.0]})
    comparison = compare(table, table)
    assert comparison["a"].name == "a"
    with pytest.raises(KeyError) as info:
        comparison["b"]
    assert info.value.args == ("b",)


def test_plot_draws_result_reference_deviation_band_and_outside_points(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Reference a = 0, 0, 0 at t = 0, 1, 2; result -1, 0.5, 2 at t = -1, 1, 2 (its row at
    t = -1, before the reference, is not drawn; at t = 0 it interpolates to -0.25); band 1:
    only the point at t = 2 is outside."""
    import matplotlib.pyplot as plt

    from orchestrator.check import Table, plot_comparison

    figures = []
    monkeypatch.setattr(plt, "close", figures.append)
    reference = Table.from_arrays("ref", [0.0, 1.0, 2.0], {"a": [0.0, 0.0, 0.0]}, {"a": "m"})
    result = Table.from_arrays("res", [-1.0, 1.0, 2.0], {"a": [-1.0, 0.5, 2.0]})
    comparison = compare(result, reference, rtol=0, atol=1)
    path = plot_comparison(comparison, tmp_path / "sub" / "plot.png")
    assert path == tmp_path / "sub" / "plot.png" and path.is_file()
    (figure,) = figures
    value_axis, deviation_axis = figure.axes
    (ref_line, res_line) = value_axis.get_lines()
    assert list(ref_line.get_xdata()) == [0, 1, 2] and list(ref_line.get_ydata()) == [0, 0, 0]
    assert list(res_line.get_xdata()) == [1, 2] and list(res_line.get_ydata()) == [0.5, 2]
    assert value_axis.get_title(loc="left") == "a [m]"
    deviation, outside = deviation_axis.get_lines()
    assert list(deviation.get_ydata()) == [-0.25, 0.5, 2.0]
    assert list(outside.get_xdata()) == [2.0] and list(outside.get_ydata()) == [2.0]
    (band,) = deviation_axis.collections
    assert band.get_paths()[0].get_extents().bounds == (0.0, -1.0, 2.0, 2.0)
    assert deviation_axis.get_title(loc="right") == "deviation [m]: worst 2 of band (FAIL)"
    assert [axis.get_xlabel() for axis in figure.axes] == ["time [s]", "time [s]"]
    assert figure.get_suptitle() == comparison.report().splitlines()[-1]


# -- edge cases of the grid, the tolerance file and the overrides ---------------------------

def test_result_jump_at_a_single_reference_row_uses_the_closer_limit_left(
        tmp_path: Path) -> None:
    """The reference is 0 at t = 1 (one row), the result jumps 0 -> 1 there: the left limit
    0 is the closer and is compared (the right would be 1 off)."""
    reference = write_csv(tmp_path / "ref.csv", ["time", "y"], [[0, 0], [1, 0], [2, 1]])
    result = write_csv(tmp_path / "res.csv", ["time", "y"], [[0, 0], [1, 0], [1, 1], [2, 1]])
    column = compare(result, reference, rtol=0, atol=0, tolerances=False)["y"]
    assert column.passed and list(column.result) == [0, 0, 1]


def test_jump_within_the_time_match_is_compared_limit_by_limit_exactly(
        tmp_path: Path) -> None:
    """The result's jump at 1 + 4e-10 s is the reference's jump at 1 s: its rows are taken
    as they are, not interpolated (which would give 1 / (1 + 4e-10) for the left limit)."""
    reference = write_csv(tmp_path / "ref.csv", ["time", "y"],
                          [[0, 0], [1, 1], [1, 5], [2, 5]])
    result = write_csv(tmp_path / "res.csv", ["time", "y"],
                       [[0, 0], [1 + 4e-10, 1], [1 + 4e-10, 5], [2, 5]])
    column = compare(result, reference, rtol=0, atol=0, tolerances=False)["y"]
    assert column.passed and list(column.result) == [0, 1, 5, 5]


def test_tolerance_file_with_bom_comments_blank_lines(tmp_path: Path) -> None:
    path = tmp_path / "t.opt"
    path.write_bytes(b"\xef\xbb\xbfRelTol, 0.5\n# a comment\n\nAbsTol.a, 0.25\n")
    values = read_tolerance_file(path).values
    assert values == {("rtol", None): (0.5, 1), ("atol", "a"): (0.25, 4)}


@pytest.mark.parametrize(("content", "message"), [
    (None, "{path}: no such file"),
    (b"RelTol, \xff\xfe\n", "{path}: cannot read: "),
    (b"RelTol, 0.5, 3\n", "{path}: line 1: RelTol: '0.5, 3' is not a number"),
])
def test_tolerance_file_errors(tmp_path: Path, content: bytes | None, message: str) -> None:
    path = tmp_path / "t.opt"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError) as info:
        read_tolerance_file(path)
    assert str(info.value).startswith(message.format(path=path))


@pytest.mark.parametrize(("text", "message"), [
    ("a", "--tolerance 'a': expected COLUMN=RTOL[,ATOL]"),
    ("a=x", "--tolerance a=x: 'x' is not a number"),
    ("a=1,y", "--tolerance a=1,y: 'y' is not a number"),
    ("a=1=2", "--tolerance a=1=2: '1=2' is not a number"),
])
def test_tolerance_override_errors(text: str, message: str) -> None:
    with pytest.raises(InputError) as info:
        parse_tolerance_override(text)
    assert str(info.value) == message


def test_a_pattern_tolerance_applies_only_to_the_columns_it_matches() -> None:
    from orchestrator.check import Table

    table = Table.from_arrays("t", [0.0], {"body.x": [1.0], "arm.q": [1.0]})
    comparison = compare(table, table, tolerance={"body.*": 0.5})
    assert (comparison["body.x"].tolerance.rtol, comparison["arm.q"].tolerance.rtol) == \
        (0.5, DEFAULT_RTOL)
