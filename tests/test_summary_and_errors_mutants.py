"""Exact texts of the run summary (:func:`orchestrator.observers.format_summary`), the
progress bar, and the messages and exit codes of :mod:`orchestrator.errors` — the gaps
a sampled mutation run found (the signal tests run ``orchestrate`` in a subprocess,
which mutation testing cannot see).
"""

from __future__ import annotations

import io
import signal
import time

import pytest

from orchestrator.diagnostics import LogEntry
from orchestrator.errors import InitializationError, Interrupted, TerminationRequest
from orchestrator.master import RunInfo, RunSummary
from orchestrator.observers import WARNINGS_SHOWN, ProgressBar, format_summary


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
