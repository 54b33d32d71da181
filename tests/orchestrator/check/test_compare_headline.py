"""What a failed ``orchestrate compare`` leads with, and the parameter diff.

The summary of a failed comparison ranks the failed columns by their largest deviation
relative to the reference's range (max - min), not by the ratio to their band: a column
with a femtometre band is not the headline when another is off by a quarter of its
range. The parameter diff lists the values in which the records of the two files (a run
record ``<stem>.run.json``, a reference's ``<stem>.parameters.json``) differ.
Every number here is exact in binary floating point.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from orchestrator.check import Table, compare
from orchestrator.cli import main
from orchestrator.parameter_records import (
    ParameterRecord,
    diff_parameters,
    record_beside,
    same_value,
)

REPO = Path(__file__).resolve().parents[3]
ARM2_REF = REPO / "ssp" / "reference" / "arm2_ref.csv"
HEADER = ("worst columns, by the largest |result - reference| relative to the reference's "
          "range (max - min):")


# -- the headline ---------------------------------------------------------------------------

@pytest.fixture
def three_columns() -> tuple[Table, Table, dict[str, tuple[float, float]]]:
    """Band-ratio order tiny, temp, pos; range order pos, temp, tiny.

    * pos [m]: reference 0, 1, 2 (range 2), off by 0.5 at t = 1: 25 % of range; band
      2**-10: ratio 512;
    * temp [K]: reference 300, 300.5, 301 (range 1), off by -0.125 at t = 2: 12.5 %;
      band 2**-20: ratio 131072;
    * tiny [m]: reference 0, 512, 1024 (range 1024), off by 2**-10 at t = 0:
      9.54e-05 % of range; band 2**-40: ratio 1073741824.
    """
    time = [0.0, 1.0, 2.0]
    reference = Table.from_arrays("ref", time, {
        "tiny": [0.0, 512.0, 1024.0], "pos": [0.0, 1.0, 2.0], "temp": [300.0, 300.5, 301.0]},
        {"tiny": "m", "pos": "m", "temp": "K"})
    result = Table.from_arrays("res", time, {
        "tiny": [2.0**-10, 512.0, 1024.0], "pos": [0.0, 1.5, 2.0],
        "temp": [300.0, 300.5, 300.875]})
    bands = {"tiny": (0.0, 2.0**-40), "pos": (0.0, 2.0**-10), "temp": (0.0, 2.0**-20)}
    return result, reference, bands


def test_headline_ranks_by_deviation_relative_to_range_not_band_ratio(three_columns) -> None:
    result, reference, bands = three_columns
    comparison = compare(result, reference, tolerance=bands)
    by_ratio = sorted(comparison.columns, key=lambda c: -c.worst_ratio)
    assert [c.name for c in by_ratio] == ["tiny", "temp", "pos"]  # the old headline
    assert [c.name for c in comparison.worst_columns] == ["pos", "temp", "tiny"]
    assert [c.relative_deviation for c in comparison.worst_columns] == [
        0.25, 0.125, 2.0**-20]
    lines = comparison.report().splitlines()
    assert lines[-5:] == [
        HEADER,
        "  pos   +0.5 m       at t = 1 s  25 % of range        512x band",
        "  temp  -0.125 K     at t = 2 s  12.5 % of range      1.31e+05x band",
        "  tiny  +0.000977 m  at t = 0 s  9.54e-05 % of range  1.07e+09x band",
        "FAIL: 3 of 3 column(s) outside tolerance, worst pos: +0.5 m at t = 1 s (25 % of "
        "range, 512x band)",
    ]


def test_the_table_keeps_the_reference_order(three_columns) -> None:
    result, reference, bands = three_columns
    lines = compare(result, reference, tolerance=bands).report().splitlines()
    rows = [line.split()[0] for line in lines if line.endswith("FAIL (1 point(s) outside)")]
    assert rows == ["tiny", "pos", "temp"]


def test_units_of_the_result_record_reach_the_headline(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    reference = tmp_path / "ref.csv"
    reference.write_text("time,x\n0,0\n1,4\n")
    result = tmp_path / "res.csv"
    result.write_text("time,x\n0,0\n1,3\n")
    (tmp_path / "res.run.json").write_text('{"columns": [{"name": "x", "unit": "rad"}]}')
    assert main(["compare", str(result), str(reference), "--atol", "0.5", "--rtol", "0"]) == 1
    assert capsys.readouterr().out.splitlines()[-3:] == [
        HEADER, "  x  -1 rad  at t = 1 s  25 % of range  2x band",
        "FAIL: 1 of 1 column(s) outside tolerance, worst x: -1 rad at t = 1 s (25 % of "
        "range, 2x band)"]


def test_a_constant_reference_is_measured_against_its_magnitude() -> None:
    """24 V throughout (and 24 V with a rounding-sized range, below RANGE_FLOOR of it):
    -0.25 V off is 1.04 % of |reference| (w is 4e-15 V farther off, so it leads)."""
    time = [0.0, 1.0]
    reference = Table.from_arrays("ref", time, {"u": [24.0, 24.0],
                                                "w": [24.0, 24.000000000000004]},
                                  {"u": "V", "w": "V"})
    result = Table.from_arrays("res", time, {"u": [24.0, 23.75], "w": [24.0, 23.75]})
    comparison = compare(result, reference, rtol=0, atol=2.0**-4)
    assert [c.scale for c in comparison.columns] == [(24.0, "|reference|"),
                                                     (24.000000000000004, "|reference|")]
    assert comparison.report().splitlines()[-3:-1] == [
        "  w  -0.25 V  at t = 1 s  1.04 % of |reference|  4x band",
        "  u  -0.25 V  at t = 1 s  1.04 % of |reference|  4x band"]


def test_a_zero_reference_is_ranked_after_the_measured_columns() -> None:
    """z is 0 throughout: no range to measure it by, so it follows x although its band
    ratio (2**20) is far larger than x's (2)."""
    time = [0.0, 1.0]
    reference = Table.from_arrays("ref", time, {"z": [0.0, 0.0], "x": [0.0, 1.0]})
    result = Table.from_arrays("res", time, {"z": [0.0, 1.0], "x": [0.0, 1.5]})
    comparison = compare(result, reference, tolerance={"z": (0.0, 2.0**-20), "x": (0.0, 0.25)})
    assert [c.name for c in comparison.worst_columns] == ["x", "z"]
    assert comparison["z"].relative_deviation == float("inf")
    assert comparison.report().splitlines()[-3:-1] == [
        "  x  +0.5  at t = 1 s  50 % of range           2x band",
        "  z  +1    at t = 1 s  reference 0 throughout  1.05e+06x band"]


def test_a_passing_comparison_has_no_headline_block(three_columns) -> None:
    result, reference, _ = three_columns
    report = compare(result, reference, rtol=0, atol=1.0).report()
    assert HEADER not in report
    assert report.splitlines()[-1] == ("PASS: 3 column(s) within tolerance (worst: pos, 0.5 "
                                       "of its band at t = 1 s)")


# -- the parameter diff -----------------------------------------------------------------------

def _run_record(path: Path, parameters: dict[str, Any], **settings: Any) -> Path:
    """A run record as ``orchestrate run`` writes it: component/variable entries with an
    origin, the settings at the top level."""
    entries = [{"component": name.split(".", 1)[0], "variable": name.split(".", 1)[1],
                "type": "Real", "value": value, "unit": None,
                "origin": f"--set {name}={value}"} for name, value in parameters.items()]
    path.write_text(json.dumps({"schema": 1, "parameters": entries,
                                "start_time": 0.0, "stop_time": 1.0, "step_size": 0.5,
                                "step_size_origin": "SSD", "algorithm": "jacobi",
                                "tolerance": None, **settings}))
    return path


def _pair(tmp_path: Path) -> tuple[Path, Path]:
    """Two result CSVs, equal (so the comparison passes)."""
    for name in ("res", "ref"):
        (tmp_path / f"{name}.csv").write_text("time,gain.y\n0,0\n1,1\n")
    return tmp_path / "res.csv", tmp_path / "ref.csv"


def test_parameter_diff_of_two_run_records(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    """gain.k and the step differ; the table "0 5 10" equals "0 5.0 10.0", true equals 1;
    gain.extra is in the result's record only."""
    result, reference = _pair(tmp_path)
    _run_record(tmp_path / "res.run.json", {"gain.k": 3, "gain.table": "0 5 10",
                                            "gain.on": True, "gain.extra": 1.5},
                step_size=0.25)
    _run_record(tmp_path / "ref.run.json", {"gain.k": 5, "gain.table": "0 5.0 10.0",
                                            "gain.on": 1})
    assert main(["compare", str(result), str(reference)]) == 0
    lines = capsys.readouterr().out.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("parameters:"))
    assert lines[start:] == [
        f"parameters: 2 differ, 6 equal (result: {tmp_path / 'res.run.json'}, reference: "
        f"{tmp_path / 'ref.run.json'}); 1 recorded for the result only",
        "  gain.k     result 3 (--set gain.k=3), reference 5 (--set gain.k=5)",
        "  step_size  result 0.25 (SSD), reference 0.5 (SSD)",
        "PASS: 1 column(s) within tolerance (worst: gain.y, 0 of its band at t = 0 s)",
    ]
    diff = compare(result, reference).parameters
    assert diff is not None and diff.compared
    assert [(d.name, d.result, d.reference) for d in diff.differences] == [
        ("gain.k", 3, 5), ("step_size", 0.25, 0.5)]
    assert diff.equal == 6  # gain.table, gain.on, start_time, stop_time, algorithm, tolerance
    assert diff.only_result == ("gain.extra",) and diff.only_reference == ()


def test_a_reference_parameter_record_is_read(tmp_path: Path) -> None:
    """``<stem>.parameters.json``: name/value/origin entries and a settings block."""
    result, reference = _pair(tmp_path)
    _run_record(tmp_path / "res.run.json", {"gain.k": 3})
    (tmp_path / "ref.parameters.json").write_text(json.dumps({
        "schema": 1, "settings": {"start_time": 0.0, "stop_time": 2.0},
        "parameters": [{"name": "gain.k", "value": 3, "origin": "gain.ssv"},
                       {"name": "gain.d", "value": 0.0, "origin": "assumed: no damping"}]}))
    diff = compare(result, reference).parameters
    assert diff is not None
    assert diff.lines() == [
        f"parameters: 1 differ, 2 equal (result: {tmp_path / 'res.run.json'}, reference: "
        f"{tmp_path / 'ref.parameters.json'}); 3 recorded for the result only, 1 for the "
        "reference only",
        "  stop_time  result 1.0, reference 2.0"]
    assert diff.only_reference == ("gain.d",)


def test_a_run_record_beside_the_reference_wins_over_its_parameter_record(
        tmp_path: Path) -> None:
    _, reference = _pair(tmp_path)
    _run_record(tmp_path / "ref.run.json", {"gain.k": 3})
    (tmp_path / "ref.parameters.json").write_text('{"parameters": []}')
    record, why = record_beside(reference)
    assert record is not None and record.source == str(tmp_path / "ref.run.json")
    assert why == ""


@pytest.mark.parametrize(("files", "line"), [
    ({}, None),  # neither side: nothing said
    ({"res.run.json": "record"},
     "parameters: not recorded for the reference (no ref.run.json or ref.parameters.json "
     "beside ref.csv)"),
    ({"ref.run.json": "record"},
     "parameters: not recorded for the result (no res.run.json or res.parameters.json "
     "beside res.csv)"),
    ({"res.run.json": "record", "ref.run.json": "{broken"},
     "parameters: not recorded for the reference ({tmp}/ref.run.json is unreadable: "
     "Expecting property name enclosed in double quotes: line 1 column 2 (char 1))"),
    ({"res.run.json": "record", "ref.run.json": '{"columns": []}'},
     "parameters: not recorded for the reference ({tmp}/ref.run.json lists no parameters)"),
])
def test_a_missing_record_is_one_line_or_nothing(tmp_path: Path, files: dict[str, str],
                                                 line: str | None) -> None:
    result, reference = _pair(tmp_path)
    for name, text in files.items():
        if text == "record":
            _run_record(tmp_path / name, {"gain.k": 3})
        else:
            (tmp_path / name).write_text(text)
    lines = compare(result, reference).report().splitlines()
    found = [text for text in lines if text.startswith("parameters:")]
    assert found == ([] if line is None else [line.format(tmp=tmp_path)])


def test_a_simulation_result_brings_its_run_record(tmp_path: Path) -> None:
    """What ``orchestrator.simulate`` returns: ``to_table()``, ``record`` and ``output``."""

    class Simulated:
        record = {"parameters": [{"component": "gain", "variable": "k", "value": 4}]}
        output = None

        def to_table(self) -> Table:
            return Table.from_arrays("simulation result", [0.0, 1.0], {"gain.y": [0.0, 1.0]})

    _, reference = _pair(tmp_path)
    _run_record(tmp_path / "ref.run.json", {"gain.k": 3})
    diff = compare(Simulated(), reference).parameters
    assert diff is not None and diff.result_record is not None
    assert diff.result_record.source == "the simulation's run record"
    assert [(d.name, d.result, d.reference) for d in diff.differences] == [("gain.k", 4, 3)]
    table = Table.from_arrays("frame", [0.0, 1.0], {"gain.y": [0.0, 1.0]})
    assert compare(table, reference).parameters.missing == {"result": "a Table carries none"}


@pytest.mark.parametrize(("a", "b", "same"), [
    (5, 5.0, True), (True, 1, True), (False, 0.0, True), ("0 5 10", "0, 5.0, 10", True),
    ("-0.1585 -0.0010", "-0.1585 -0.001", True), ("0 5 10", "0 5 11", False),
    ("0 5", "0 5 10", False), ("abc", "abc", True), ("abc", "abd", False), (None, None, True),
    (None, 0.0, False), ("", "", True), ("3", 3, True), (0.1, 0.1 + 2**-55, False),
])
def test_values_are_equal_as_numbers_or_as_text(a: Any, b: Any, same: bool) -> None:
    assert same_value(a, b) is same
    assert same_value(b, a) is same


def test_at_most_twenty_differences_are_listed() -> None:
    result = ParameterRecord("a", {f"m.p{k}": k for k in range(25)}, {})
    reference = ParameterRecord("b", {f"m.p{k}": -1 for k in range(25)}, {})
    lines = diff_parameters(result, reference).lines()
    assert len(lines) == 1 + 20 + 1 and lines[-1] == "  ... and 5 more"


# -- the shipped reference, end to end ------------------------------------------------------------

@pytest.mark.integration
def test_cubic_run_against_the_quintic_reference_names_the_order(arm2_ssp: Path,
                                                                  tmp_path: Path) -> None:
    """The example of docs/compare.md: ``--set planner.order=3`` against arm2_ref.csv."""
    orchestrate = Path(sys.executable).with_name("orchestrate")
    result = tmp_path / "cubic.csv"
    subprocess.run([str(orchestrate), "run", str(arm2_ssp), "--set", "planner.order=3", "-q",
                    "-o", str(result)], check=True, capture_output=True, timeout=300)
    done = subprocess.run([str(orchestrate), "compare", str(result), str(ARM2_REF)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("parameters:"))
    assert lines[start].startswith("parameters: 1 differ, 148 equal ")
    assert lines[start + 1] == ("  planner.order  result 3 (--set planner.order=3), "
                                "reference 5 (ssp/arm2/parameters/table1.ssv)")
    assert lines[start + 2] == HEADER
    assert lines[-1].startswith("FAIL: 41 of 41 column(s) outside tolerance, worst ")
