"""Warnings, --strict, FMU-declared summary values, non-finite outputs, column units and
--plot, on the CoSummary test FMU whose every answer is known in closed form.

CoSummary (tests/support/fmus/CoSummary.py) at h = 0.1 s to 1 s with slope 2 m/s and limit
1.5 m: ramp = 2t peaks at 2 m (t = 1 s), dip = -2t bottoms at -2 m, ramp > limit
first at t = 0.8 s (1.6 m; 1.4 m at 0.7 s), elapsed ends at 1 s, the local hidden = 20t
peaks at 20 m. With warn_every = 0.25 s it warns in the steps that cross 0.25, 0.5,
0.75 and 1 s, i.e. the steps from 0.2, 0.4, 0.7 and 0.9 s.
"""

from __future__ import annotations

import io
import json
import math
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

from orchestrator.cli import main
from orchestrator.diagnostics import LogEntry
from orchestrator.errors import InitializationError, Interrupted, NonFiniteError, TerminationRequest
from orchestrator.master import ColumnInfo, RunInfo, RunSummary
from orchestrator.observers import WARNINGS_SHOWN, ProgressBar, Recorder, format_summary
from orchestrator.plotting import NO_UNIT, plot_results
from orchestrator.run import run_ssp
from orchestrator.settings import RunSettings
from tests.support.summary_system import build_fmus, probe, system_folder, write_probe_system

pytestmark = pytest.mark.integration

H = 0.1
KNOWN = dict(slope=2.0, limit=1.5, warn_every=0.25)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return build_fmus(tmp_path_factory.mktemp("summary_fmus"))


@pytest.fixture
def folder(tmp_path: Path, fmus: dict[str, Path]) -> Path:
    return system_folder(tmp_path, fmus)


def cli(folder: Path, tmp_path: Path, *extra: str) -> tuple[int, Path]:
    out = tmp_path / "out.csv"
    code = main([str(folder), "-o", str(out), "--step-size", str(H), *extra])
    return code, out


# -- FMU-declared summary values --------------------------------------------------------

def test_summary_values_are_reduced_over_the_run(folder: Path) -> None:
    write_probe_system(folder, probe(**KNOWN))
    recorder = Recorder()
    summary = run_ssp(folder, RunSettings(step_size=H), [recorder])
    got = {v.variable: (v.reduce, v.label, v.unit, v.value, v.time) for v in summary.values}
    assert got == {
        "ramp": ("max", "peak ramp", "m", pytest.approx(2.0, abs=1e-15), pytest.approx(1.0)),
        "dip": ("min", "lowest dip", "m", pytest.approx(-2.0, abs=1e-15), pytest.approx(1.0)),
        "over": ("any", "over limit", None, True, pytest.approx(0.8)),
        "elapsed": ("final", "elapsed", "s", pytest.approx(1.0, abs=1e-15),
                    pytest.approx(1.0)),
        "hidden": ("max", "peak hidden", "m", pytest.approx(20.0, abs=1e-14),
                   pytest.approx(1.0)),
    }
    # A summary variable is read even when it is no result column (a local here).
    assert "probe.hidden" not in recorder.columns


def test_summary_value_any_stays_false_and_is_read_without_columns(folder: Path) -> None:
    write_probe_system(folder, probe(slope=1.0, limit=5.0))
    summary = run_ssp(folder, RunSettings(step_size=H, variables=("probe.elapsed",)), [])
    values = {v.variable: v.value for v in summary.values}
    assert values["over"] is False
    assert values["ramp"] == pytest.approx(1.0, abs=1e-15)


def test_summary_line_and_run_record(folder: Path, tmp_path: Path,
                                     capsys: pytest.CaptureFixture) -> None:
    write_probe_system(folder, probe(slope=2.0, limit=1.5))
    code, out = cli(folder, tmp_path)
    assert code == 0
    stdout = capsys.readouterr().out
    assert ("probe: peak ramp 2 m, lowest dip -2 m, over limit yes, elapsed 1 s, "
            "peak hidden 20 m") in stdout.splitlines()
    assert "verdict: passed" in stdout.splitlines()
    record = json.loads(out.with_suffix(".run.json").read_text())
    over = next(v for v in record["summary_values"] if v["variable"] == "over")
    assert over == {"component": "probe", "variable": "over", "reduce": "any",
                    "label": "over limit", "unit": None, "value": True,
                    "time": pytest.approx(0.8)}
    assert record["verdict"] == "passed" and record["warnings"]["count"] == 0


# -- warnings and --strict ----------------------------------------------------------------

def test_warnings_are_collected_with_their_time(folder: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture) -> None:
    write_probe_system(folder, probe(**KNOWN))
    code, out = cli(folder, tmp_path)
    assert code == 0  # warnings alone do not fail a run
    lines = capsys.readouterr().out.splitlines()
    assert "4 FMU warnings (probe 4); first:" in lines
    assert "  t = 0.2 s probe: [warning] crossed 0.25 s" in lines
    assert "  t = 0.9 s probe: [warning] crossed 1 s" in lines
    assert "verdict: warnings (4 FMU warnings (probe))" in lines
    record = json.loads(out.with_suffix(".run.json").read_text())
    assert record["status"] == "completed" and record["verdict"] == "warnings"
    entries = record["warnings"]["components"]["probe"]["entries"]
    assert [(e["time"], e["message"]) for e in entries] == [
        (pytest.approx(0.2), "crossed 0.25 s"), (pytest.approx(0.4), "crossed 0.5 s"),
        (pytest.approx(0.7), "crossed 0.75 s"), (pytest.approx(0.9), "crossed 1 s")]
    assert {e["status"] for e in entries} == {"warning"}
    assert {e["category"] for e in entries} == {"logStatusWarning"}
    assert record["warnings"]["components"]["probe"]["dropped"] == 0


def test_strict_turns_a_warning_into_exit_1_with_every_row(folder: Path, tmp_path: Path,
                                                            capsys: pytest.CaptureFixture
                                                            ) -> None:
    write_probe_system(folder, probe(**KNOWN))
    code, out = cli(folder, tmp_path, "--strict")
    assert code == 1
    stdout = capsys.readouterr().out
    assert "verdict: FAILED: 4 FMU warnings (probe) in strict mode" in stdout.splitlines()
    assert len(read_csv(str(out))) == 11  # t = 0, 0.1, ..., 1: the run completed
    record = json.loads(out.with_suffix(".run.json").read_text())
    assert (record["status"], record["verdict"], record["strict"]) == (
        "completed", "failed", True)
    assert record["verdict_reasons"] == ["4 FMU warnings (probe) in strict mode"]


def test_strict_without_warnings_passes(folder: Path, tmp_path: Path) -> None:
    write_probe_system(folder, probe(slope=2.0))
    code, out = cli(folder, tmp_path, "--strict", "-q")
    assert code == 0
    assert json.loads(out.with_suffix(".run.json").read_text())["verdict"] == "passed"


# -- non-finite outputs -------------------------------------------------------------------

@pytest.mark.parametrize(("inf", "shown"), [(False, "nan"), (True, "inf")])
def test_non_finite_output_stops_the_run(folder: Path, tmp_path: Path,
                                         capsys: pytest.CaptureFixture,
                                         inf: bool, shown: str) -> None:
    write_probe_system(folder, probe(nan_at=0.35, inf=inf))
    code, out = cli(folder, tmp_path, "-q")
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"orchestrate: error: component 'probe' failed at t = 0.4 s: output "
                   f"'bad' is {shown} (not finite)"]
    data = read_csv(str(out))
    assert list(np.round(data["time"], 12)) == [0.0, 0.1, 0.2, 0.3, 0.4]
    assert np.all(data["probe.bad"][:4] == 0.0) and not math.isfinite(data["probe.bad"][4])
    record = json.loads(out.with_suffix(".run.json").read_text())
    assert record["status"] == "failed" and record["verdict"] == "failed"
    assert "output 'bad'" in record["error"]


def test_non_finite_error_names_component_variable_and_time(folder: Path) -> None:
    write_probe_system(folder, probe(nan_at=0.0))
    with pytest.raises(NonFiniteError) as caught:
        run_ssp(folder, RunSettings(step_size=H), [])
    assert (caught.value.component, caught.value.variable, caught.value.time) == (
        "probe", "bad", 0.0)
    assert caught.value.exit_code == 1


@pytest.mark.parametrize("text", ["inf", "-inf", "nan"])
def test_set_non_finite_is_refused(folder: Path, tmp_path: Path,
                                   capsys: pytest.CaptureFixture, text: str) -> None:
    write_probe_system(folder, probe())
    code, out = cli(folder, tmp_path, "-q", "--set", f"probe.slope={text}")
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "probe.slope" in err[0], err
    assert not out.exists()


# -- initialization failures are invalid input ---------------------------------------------

def test_initialization_failure_is_exit_2_with_the_fmu_message(
        folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    write_probe_system(folder, probe(limit=-1.0))
    code, out = cli(folder, tmp_path, "-q")
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["orchestrate: error: component 'probe' failed to initialize: "
                   "fmi2ExitInitializationMode returned fatal: [error] invalid parameter: "
                   "limit = -1.0 must be >= 0"]
    record = json.loads(out.with_suffix(".run.json").read_text())
    assert record["status"] == "failed" and "failed to initialize" in record["error"]
    with pytest.raises(InitializationError) as caught:
        run_ssp(folder, RunSettings(step_size=H), [])
    assert caught.value.component == "probe"


# -- units of the results and --plot ----------------------------------------------------------

def test_columns_carry_unit_type_and_source(folder: Path, tmp_path: Path) -> None:
    write_probe_system(folder, probe())
    recorder = Recorder()
    run_ssp(folder, RunSettings(step_size=H), [recorder])
    assert recorder.info is not None
    assert recorder.info.columns == (
        ColumnInfo("probe.ramp", "probe", "ramp", "Real", "m"),
        ColumnInfo("probe.dip", "probe", "dip", "Real", "m"),
        ColumnInfo("probe.over", "probe", "over", "Boolean", None),
        ColumnInfo("probe.elapsed", "probe", "elapsed", "Real", "s"),
        ColumnInfo("probe.bad", "probe", "bad", "Real", "m"))
    assert recorder.units == {"time": "s", "probe.ramp": "m", "probe.dip": "m",
                              "probe.over": None, "probe.elapsed": "s", "probe.bad": "m"}
    code, out = cli(folder, tmp_path, "-q")
    record = json.loads(out.with_suffix(".run.json").read_text())
    assert record["columns"][2] == {"name": "probe.over", "component": "probe",
                                    "variable": "over", "type": "Boolean", "unit": None,
                                    "display_unit": None}
    assert [c["unit"] for c in record["columns"]] == ["m", "m", None, "s", "m"]


def _drawn(pages) -> dict[tuple[str, str], set[str]]:  # type: ignore[no-untyped-def]
    """(panel title, y label) -> labels of the lines drawn in it, over every page."""
    return {(axis.get_title(loc="left"), axis.get_ylabel()):
            {line.get_label() for line in axis.get_lines()}
            for page in pages for axis in page.figure.axes if axis.get_visible()}


def test_plot_draws_every_column_on_an_axis_per_unit(folder: Path, tmp_path: Path) -> None:
    write_probe_system(folder, probe())
    recorder = Recorder()
    run_ssp(folder, RunSettings(step_size=H), [recorder])
    pages = plot_results(recorder, tmp_path / "p.png")
    assert _drawn(pages) == {("probe [m]", "m"): {"ramp", "dip", "bad"},
                             ("probe [s]", "s"): {"elapsed"},
                             (f"probe ({NO_UNIT})", NO_UNIT): {"over"}}
    assert (tmp_path / "p.probe.png").stat().st_size > 1000


def test_plot_keeps_more_than_eight_columns_of_one_component(tmp_path: Path) -> None:
    """The old plot drew 8 lines per component and dropped the rest."""
    names = [f"v{i}" for i in range(11)] + ["a0", "a1"]
    units = ["V"] * 11 + ["A", "A"]
    recorder = Recorder()
    info = RunInfo(0.0, 1.0, 0.5, "", "jacobi", columns=tuple(
        ColumnInfo(f"drive.{n}", "drive", n, "Real", u) for n, u in zip(names, units,
                                                                        strict=True)))
    recorder.start([f"drive.{n}" for n in names], info)
    for t in (0.0, 0.5, 1.0):  # magnitudes 10 to 22: one panel per unit
        recorder.record(t, [t * (i + 10) for i in range(len(names))])
    pages = plot_results(recorder, tmp_path / "many.png")
    assert _drawn(pages) == {("drive [V]", "V"): set(names[:11]),
                              ("drive [A]", "A"): {"a0", "a1"}}


def test_plot_format_is_checked_before_the_run(folder: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture) -> None:
    write_probe_system(folder, probe())
    code, out = cli(folder, tmp_path, "-q", "--plot", str(tmp_path / "figure.xyz"))
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot write '.xyz' files" in err[0] and ".png" in err[0]
    assert not out.exists() and not out.with_suffix(".run.json").exists()


# -- the vendor annotation itself ------------------------------------------------------------

def _fmu_with(tmp_path: Path, annotation: str) -> Path:
    import zipfile

    path = tmp_path / "A.fmu"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("modelDescription.xml",
                         '<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0" '
                         f'modelName="A" guid="x"><VendorAnnotations>{annotation}'
                         "</VendorAnnotations><ModelVariables/></fmiModelDescription>")
    return path


@pytest.mark.parametrize("inner", [
    '<Summaries><Summary variable="a" reduce="max" label="peak a"/>'
    '<Summary variable="b" reduce="any"/></Summaries>',
    '<Summary variable="a" reduce="max" label="peak a"/>',
])
def test_summary_annotation_forms(tmp_path: Path, inner: str) -> None:
    from orchestrator.diagnostics import SummarySpec, summary_specs

    path = _fmu_with(tmp_path, '<Tool name="other"><Summary variable="z" reduce="max"/></Tool>'
                     f'<Tool name="org.arm2-cosim.summary">{inner}</Tool>')
    expected = [SummarySpec("a", "max", "peak a")]
    if "Summaries" in inner:
        expected.append(SummarySpec("b", "any", "b"))  # the label defaults to the name
    assert list(summary_specs(path)) == expected


def test_summary_annotation_with_an_unknown_reduction_is_invalid_input(tmp_path: Path) -> None:
    from orchestrator.diagnostics import summary_specs
    from orchestrator.errors import InputError

    path = _fmu_with(tmp_path, '<Tool name="org.arm2-cosim.summary">'
                     '<Summary variable="a" reduce="mean"/></Tool>')
    with pytest.raises(InputError, match="A.fmu: .*reduce='mean'"):
        summary_specs(path)


def test_summary_annotation_without_a_variable_names_what_is_needed(tmp_path: Path) -> None:
    from orchestrator.diagnostics import summary_specs
    from orchestrator.errors import InputError

    path = _fmu_with(tmp_path, '<Tool name="org.arm2-cosim.summary">'
                     '<Summary reduce="max"/></Tool>')
    with pytest.raises(InputError) as info:
        summary_specs(path)
    assert str(info.value) == (
        "A.fmu: VendorAnnotations org.arm2-cosim.summary: Summary variable='' "
        "reduce='max': needs a variable and reduce one of final, max, min, any")


def test_summary_annotation_only_in_a_tool_element_of_that_name(tmp_path: Path) -> None:
    from orchestrator.diagnostics import summary_specs

    path = _fmu_with(tmp_path, '<Other name="org.arm2-cosim.summary">'
                     '<Summary variable="a" reduce="max"/></Other>')
    assert summary_specs(path) == ()


def test_summary_annotation_is_read_again_when_the_fmu_changes(tmp_path: Path) -> None:
    import os

    from orchestrator.diagnostics import SummarySpec, summary_specs

    tool = '<Tool name="org.arm2-cosim.summary"><Summary variable="{}" reduce="max"/></Tool>'
    path = _fmu_with(tmp_path, tool.format("a"))
    assert summary_specs(path) == (SummarySpec("a", "max", "a"),)
    stamp = path.stat().st_mtime_ns
    _fmu_with(tmp_path, tool.format("b"))  # same size, a later time
    os.utime(path, ns=(stamp + 10**9, stamp + 10**9))
    assert summary_specs(path) == (SummarySpec("b", "max", "b"),)
    _fmu_with(tmp_path, tool.format("longer"))  # another size, the same time
    os.utime(path, ns=(stamp + 10**9, stamp + 10**9))
    assert summary_specs(path) == (SummarySpec("longer", "max", "longer"),)


def test_summary_annotation_in_a_namespace(tmp_path: Path) -> None:
    from orchestrator.diagnostics import SummarySpec, summary_specs

    path = _fmu_with(tmp_path, '<Tool xmlns="urn:example" name="org.arm2-cosim.summary">'
                     '<Summary variable="a" reduce="min"/></Tool>')
    assert summary_specs(path) == (SummarySpec("a", "min", "a"),)


@pytest.mark.parametrize(("content", "reason"), [
    (None, "File is not a zip file"),
    ({"other.txt": "x"}, "There is no item named 'modelDescription.xml' in the archive"),
    ({"modelDescription.xml": "<fmiModelDescription"}, "unclosed token"),
])
def test_summary_annotation_of_an_unreadable_fmu_is_invalid_input(
        tmp_path: Path, content: dict[str, str] | None, reason: str) -> None:
    import zipfile

    from orchestrator.diagnostics import summary_specs
    from orchestrator.errors import InputError

    path = tmp_path / "B.fmu"
    if content is None:
        path.write_text("not an archive")
    else:
        with zipfile.ZipFile(path, "w") as archive:
            for name, text in content.items():
                archive.writestr(name, text)
    with pytest.raises(InputError) as info:
        summary_specs(path)
    message = str(info.value)
    assert message.startswith("B.fmu: cannot read modelDescription.xml: ") and reason in message


# == Exact texts of the run summary, the progress bar and the errors ==============================
# Exact texts of the run summary (:func:`orchestrator.observers.format_summary`), the
# progress bar, and the messages and exit codes of :mod:`orchestrator.errors` — the gaps
# a sampled mutation run found (the signal tests run ``orchestrate`` in a subprocess,
# which mutation testing cannot see).


def _summary(**fields: object) -> RunSummary:
    info = RunInfo(0.0, 2.0, 0.5, "--step-size", "jacobi", "--algorithm")
    fields.setdefault("end_time", 2.0)
    fields.setdefault("steps", 4)
    fields.setdefault("wall_seconds", 0.5)
    return RunSummary(info, **fields)  # type: ignore[arg-type]


def _lines(**fields: object) -> list[str]:
    return format_summary(_summary(**fields)).splitlines()


# -- errors --------------------------------------------------------------------------

@pytest.mark.parametrize(("signum", "code", "name"), [
    (signal.SIGINT, 130, "SIGINT"), (signal.SIGTERM, 143, "SIGTERM"),
    (signal.SIGHUP, 129, "SIGHUP")])
def test_an_interruption_exits_128_plus_the_signal_and_names_it(
        signum: int, code: int, name: str) -> None:
    error = Interrupted(signum, 1.25)
    assert error.exit_code == code and error.signum == signum and error.time == 1.25
    assert str(error) == f"interrupted by {name} at t = 1.25 s"
    assert str(Interrupted(signum)) == f"interrupted by {name}"


def test_a_termination_request_names_component_and_time() -> None:
    request = TerminationRequest("ramp", 0.300000001)
    assert (request.component, request.time) == ("ramp", 0.300000001)
    assert str(request) == "terminated by ramp at t = 0.300000001 s"


@pytest.mark.parametrize(("problems", "suffix"), [
    (["a: bad"], ""), (["a: bad", "b: bad"], " (and 1 more problem)"),
    (["a: bad", "b: bad", "c: bad"], " (and 2 more problems)")])
def test_initialization_error_counts_the_other_problems(problems: list[str],
                                                        suffix: str) -> None:
    error = InitializationError("a", "bad", problems)
    assert str(error) == "a: bad" + suffix
    assert error.problems == problems


# -- format_summary ------------------------------------------------------------------

def test_the_head_lines() -> None:
    assert _lines()[:2] == [
        "simulated 0 .. 2 s with jacobi (--algorithm), step 0.5 s (--step-size)",
        "4 steps in 0.500 s wall time, real-time factor 4"]


def test_up_to_twelve_event_times_are_listed_then_an_ellipsis() -> None:
    twelve = [float(t) for t in range(1, 13)]
    assert "event times hit: 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12" in _lines(
        event_times=twelve)
    assert ("event times hit: 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12 ..."
            in _lines(event_times=[*twelve, 13.0]))


def test_component_shares_are_listed_largest_first() -> None:
    lines = _lines(component_seconds={"a": 0.1, "b": 0.3, "c": 0.1 + 0.5})
    assert "time in components: c 60%, b 30%, a 10%" in lines


def test_system_check_warnings_beyond_the_shown_ones_are_counted() -> None:
    shown = [f"w{i}" for i in range(WARNINGS_SHOWN)]
    lines = _lines(check_warnings=shown)
    assert [line for line in lines if line.startswith("system check warning")] == [
        f"system check warning: {w}" for w in shown]
    assert not any("more system check warnings" in line for line in lines)
    lines = _lines(check_warnings=[*shown, "x", "y"])
    assert "  ... 2 more system check warnings in the run record" in lines


def test_fmu_warnings_per_component_include_the_dropped_ones() -> None:
    entries = {"a": [LogEntry(0.5, "warning", "logStatusWarning", "late"),
                     LogEntry(0.25, "warning", "logStatusWarning", "early")],
               "b": [LogEntry(1.0, "warning", "logStatusWarning", "b says")]}
    lines = _lines(warnings=entries, warnings_dropped={"a": 4})
    at = lines.index("7 FMU warnings (a 6, b 1); first:")
    assert lines[at + 1:at + 4] == ["  t = 0.25 s a: [warning] early",
                                    "  t = 0.5 s a: [warning] late",
                                    "  t = 1 s b: [warning] b says"]
    assert lines[at + 4] == "  ... 4 more in the run record"
    one = _lines(warnings={"b": entries["b"]})
    assert "1 FMU warning (b 1); first:" in one
    assert not any("more in the run record" in line for line in one)


def test_verdict_lines() -> None:
    assert _lines(verdict="warnings", verdict_reasons=["r1", "r2"])[-1] == (
        "verdict: warnings (r1; r2)")
    assert _lines(verdict="ok")[-1] == "verdict: ok"
    assert _lines(verdict="failed", verdict_reasons=["r1", "r2"])[-1] == (
        "verdict: FAILED: r1; r2")
    lines = _lines(verdict="failed", error="boom")
    assert lines[-2:] == ["FAILED: boom", "verdict: FAILED: the run failed"]


# -- the progress bar ----------------------------------------------------------------

def test_the_progress_bar_draws_simulated_time_only_when_enabled() -> None:
    info = RunInfo(1.0, 3.0, 0.5, "--step-size", "jacobi")
    stream = io.StringIO()
    bar = ProgressBar(stream, enabled=True)
    bar.start([], info)
    time.sleep(0.6)  # tqdm draws nothing during its first 0.5 s (delay=0.5)
    bar.record(2.0, [])
    bar.record(2.0, [])  # no time advanced: nothing added
    time.sleep(0.3)      # past tqdm's redraw interval
    bar.record(3.0, [])
    text = stream.getvalue()
    assert "simulating  50%|" in text and "| 1/2 s [" in text
    assert "simulating 100%|" in text and "| 2/2 s [" in text
    bar.finish(_summary())
    silent = io.StringIO()
    quiet = ProgressBar(silent, enabled=False)
    quiet.start([], info)
    time.sleep(0.6)
    quiet.record(2.0, [])
    quiet.finish(_summary())
    assert silent.getvalue() == ""


# -- interrupts.signal_name and the API result ---------------------------------------

def test_a_bare_keyboard_interrupt_is_sigint() -> None:
    from orchestrator.interrupts import signal_name

    assert signal_name(KeyboardInterrupt()) == "SIGINT"
    assert signal_name(Interrupted(signal.SIGHUP)) == "SIGHUP"


def _result(rows: int, output: object = None, kinds: tuple[str, ...] = ("Real",)):  # noqa: ANN202
    import numpy as np

    from orchestrator.master import ColumnInfo
    from orchestrator.result import SimulationResult

    names = tuple(f"c.v{i}" for i in range(len(kinds)))
    info = tuple(ColumnInfo(n, "c", n[2:], k, None) for n, k in zip(names, kinds))
    time_ = np.arange(rows, dtype=float) * 0.5
    values = np.ones((rows, len(kinds))) * 2.0
    return SimulationResult(time_, names, values, {"time": "s"}, info,
                            _summary(verdict="passed"), {}, output)


def test_the_result_repr_names_its_span_or_no_rows() -> None:
    assert repr(_result(3)) == ("SimulationResult(3 rows, 0 .. 1 s, 1 columns, completed, "
                                "verdict passed)")
    assert repr(_result(0)) == ("SimulationResult(0 rows, no rows, 1 columns, completed, "
                                "verdict passed)")


def test_integer_and_enumeration_columns_are_integers_in_the_dataframe() -> None:
    frame = _result(2, kinds=("Real", "Integer", "Enumeration", "Boolean")).dataframe()
    assert [str(t) for t in frame.dtypes] == ["float64", "int64", "int64", "bool"]


def test_a_table_of_the_result_is_named_by_its_output_file(tmp_path) -> None:  # noqa: ANN001
    assert _result(2).to_table().source == "simulation result"
    assert _result(2, output=tmp_path / "r.csv").to_table().source == str(tmp_path / "r.csv")


# -- FmuSlave._raise: the message of a failed FMI call -----------------------------------

def _failing_slave(initialized: bool, problem: str = ""):  # noqa: ANN202
    from types import SimpleNamespace

    return SimpleNamespace(name="gain", time=0.5, initialized=initialized, fatal=False,
                           first_problem=lambda since: problem)


@pytest.mark.parametrize(("status", "word"), [(3, "error"), (2, "discard"), (4, "fatal")])
def test_a_failed_call_names_its_status_and_the_fmus_own_words(status: int, word: str) -> None:
    from fmpy.fmi1 import FMICallException

    from orchestrator.errors import SimulationError
    from orchestrator.slave import FmuSlave

    slave = _failing_slave(True)
    with pytest.raises(SimulationError) as raised:
        FmuSlave._raise(slave, FMICallException("fmi2DoStep", status), "fmi2DoStep", 0)
    assert str(raised.value) == (f"component 'gain' failed at t = 0.5 s: "
                                 f"fmi2DoStep returned {word}")
    assert slave.fatal is (status == 4)
    slave = _failing_slave(True, "the FMU says why")
    with pytest.raises(SimulationError) as raised:
        FmuSlave._raise(slave, FMICallException("fmi2DoStep", status), "fmi2DoStep", 0)
    assert str(raised.value).endswith(f"fmi2DoStep returned {word}: the FMU says why")


def test_a_failure_before_initialization_ends_is_an_initialization_error() -> None:
    from orchestrator.slave import FmuSlave

    with pytest.raises(InitializationError) as raised:
        FmuSlave._raise(_failing_slave(False), OSError("no such library"), "fmi2Instantiate", 0)
    assert str(raised.value) == ("component 'gain' failed to initialize: "
                                 "fmi2Instantiate: no such library")
