"""Exact answers for :mod:`orchestrator.master`, closing the gaps mutation testing found.

Run: ``python -m tools.mutation orchestrator/master.py --tests tests/test_master.py
tests/test_verdicts.py tests/test_status.py tests/test_master_mutants.py --max-children 1``.
"""

from __future__ import annotations

import datetime
import math
import re
import signal
import time
from types import SimpleNamespace

import pytest

from orchestrator import interrupts
from orchestrator.diagnostics import LogEntry, SummaryValue
from orchestrator.errors import Interrupted, NonFiniteError, SimulationError, UsageError
from orchestrator.master import (
    ColumnInfo,
    Master,
    RunInfo,
    RunSummary,
    column_info,
    run_verdict,
    to_seconds,
    to_ticks,
    utc_now,
)
from orchestrator.policies import POLICIES
from orchestrator.system import EVENT_OUTPUT
from tests.fakes import Constant, Failing, FakeSlave, Scripted, TimeRecorder, build_system, connect

WARNING = LogEntry(0.0, "warning", "logStatusWarning", "w")


def _summary(strict: bool = False, **fields: object) -> RunSummary:
    info = RunInfo(1.0, 2.0, 0.1, "test", "jacobi", strict=strict)
    return RunSummary(info, **fields)  # type: ignore[arg-type]


def test_ticks_are_nanoseconds_rounded_to_nearest() -> None:
    assert to_ticks(0.1) == 100_000_000
    assert to_ticks(2.6e-9) == 3
    assert to_ticks(-2.4e-9) == -2
    assert to_seconds(1) == 1e-9
    assert to_seconds(1_500_000_000) == 1.5


def test_column_info_as_dict() -> None:
    info = ColumnInfo("a.x", "a", "x", "Real", "m", "mm")
    assert info.as_dict() == {"name": "a.x", "component": "a", "variable": "x",
                              "type": "Real", "unit": "m", "display_unit": "mm"}


@pytest.mark.parametrize(("fields", "status"), [
    ({}, "completed"),
    ({"terminated_by": "p"}, "terminated"),
    ({"error": "boom"}, "failed"),
    ({"error": "boom", "terminated_by": "p"}, "failed"),
    ({"error": "boom", "interrupted_by": "SIGINT"}, "interrupted"),
    ({"interrupted_by": "SIGTERM"}, "interrupted"),
])
def test_run_summary_status(fields: dict, status: str) -> None:
    assert _summary(**fields).status == status


def test_warning_count_adds_kept_and_dropped() -> None:
    summary = _summary(warnings={"a": [WARNING, WARNING], "b": [WARNING]},
                       warnings_dropped={"a": 3, "c": 4})
    assert summary.warning_count == 10


def test_real_time_factor_is_simulated_over_wall_seconds() -> None:
    assert _summary(end_time=3.0, wall_seconds=0.5).real_time_factor == 4.0
    assert _summary(end_time=3.0, wall_seconds=0.0).real_time_factor == math.inf


def test_shares_of_component_seconds() -> None:
    assert _summary(component_seconds={"a": 1.0, "b": 3.0}).shares() == {"a": 0.25, "b": 0.75}
    assert _summary(component_seconds={"a": 0.0}).shares() == {"a": 0.0}
    assert _summary().shares() == {}


def test_verdict_passed_without_reasons() -> None:
    assert run_verdict(_summary()) == ("passed", [])


def test_verdict_failed_names_the_error_not_the_termination() -> None:
    assert run_verdict(_summary(error="boom", terminated_by="p", terminated_at=0.5)) == (
        "failed", ["run failed: boom"])


def test_verdict_terminated_is_passed_with_its_reason() -> None:
    assert run_verdict(_summary(terminated_by="p", terminated_at=0.1234567891)) == (
        "passed", ["terminated by p at t = 0.123456789 s"])


def test_verdict_one_fmu_warning_singular() -> None:
    assert run_verdict(_summary(warnings={"a": [WARNING]})) == (
        "warnings", ["1 FMU warning (a)"])


def test_verdict_fmu_warnings_plural_sorted_with_dropped_components() -> None:
    summary = _summary(warnings={"b": [WARNING], "a": [WARNING]}, warnings_dropped={"c": 1})
    assert run_verdict(summary) == ("warnings", ["3 FMU warnings (a, b, c)"])


def test_verdict_strict_fmu_warning_fails() -> None:
    assert run_verdict(_summary(strict=True, warnings={"a": [WARNING]})) == (
        "failed", ["1 FMU warning (a) in strict mode"])


def test_verdict_system_check_warnings_singular_plural_strict() -> None:
    assert run_verdict(_summary(check_warnings=["x"])) == (
        "warnings", ["1 system check warning"])
    assert run_verdict(_summary(check_warnings=["x", "y"])) == (
        "warnings", ["2 system check warnings"])
    assert run_verdict(_summary(strict=True, check_warnings=["x"])) == (
        "failed", ["1 system check warning in strict mode"])


def test_verdict_strict_without_warnings_passes() -> None:
    assert run_verdict(_summary(strict=True)) == ("passed", [])


def test_verdict_lists_every_reason_in_order() -> None:
    summary = _summary(error="boom", warnings={"a": [WARNING, WARNING]}, check_warnings=["x"])
    assert run_verdict(summary) == ("failed", ["run failed: boom", "2 FMU warnings (a)",
                                           "1 system check warning"])


def _system_of(variable: object) -> SimpleNamespace:
    return SimpleNamespace(components={"m": SimpleNamespace(variables={"x": variable})})


def test_column_info_unknown_component_or_variable_is_real() -> None:
    expected = ColumnInfo("q.x", "q", "x", "Real")
    assert column_info(_system_of(None), "q", "x") == expected  # type: ignore[arg-type]
    assert column_info(_system_of(None), "m", "z") == ColumnInfo(  # type: ignore[arg-type]
        "m.z", "m", "z", "Real")


def test_column_info_own_unit_wins_over_the_declared_type() -> None:
    declared = SimpleNamespace(unit="rad", displayUnit="deg")
    var = SimpleNamespace(type="Real", unit="m", displayUnit="mm", declaredType=declared)
    assert column_info(_system_of(var), "m", "x") == ColumnInfo(  # type: ignore[arg-type]
        "m.x", "m", "x", "Real", "m", "mm")


def test_column_info_falls_back_to_the_declared_type() -> None:
    declared = SimpleNamespace(unit="rad", displayUnit="deg")
    var = SimpleNamespace(type="Real", unit=None, displayUnit=None, declaredType=declared)
    assert column_info(_system_of(var), "m", "x") == ColumnInfo(  # type: ignore[arg-type]
        "m.x", "m", "x", "Real", "rad", "deg")


def test_column_info_empty_units_are_none() -> None:
    var = SimpleNamespace(type="Integer", unit="", displayUnit="", declaredType=None)
    assert column_info(_system_of(var), "m", "x") == ColumnInfo(  # type: ignore[arg-type]
        "m.x", "m", "x", "Integer", None, None)
    declared = SimpleNamespace(unit="", displayUnit="")
    var = SimpleNamespace(type="Real", unit=None, displayUnit=None, declaredType=declared)
    assert column_info(_system_of(var), "m", "x") == ColumnInfo(  # type: ignore[arg-type]
        "m.x", "m", "x", "Real", None, None)


def _master(start: float = 0.0, stop: float = 1.0, step: float = 0.1,
            events: tuple[float, ...] = ()) -> Master:
    slave = Constant("c", 1.0)
    system = build_system([slave])
    return Master(system, {"c": slave}, [], POLICIES["jacobi"](), start_time=start,
                  stop_time=stop, step_size=step, event_times=events)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"step": math.inf}, "step size inf must be a finite number of seconds of magnitude "
                         "at most 1e+15"),
    ({"start": math.nan}, "start time nan must be a finite number of seconds of magnitude "
                          "at most 1e+15"),
    ({"stop": 2e15}, "stop time 2000000000000000.0 must be a finite number of seconds of "
                     "magnitude at most 1e+15"),
    ({"events": (0.5, -math.inf)}, "event time -inf must be a finite number of seconds of "
                                   "magnitude at most 1e+15"),
    ({"step": 0.0}, "step size 0.0 must be a positive number of seconds"),
    ({"step": -0.1}, "step size -0.1 must be a positive number of seconds"),
    ({"stop": 0.0}, "stop time 0.0 must be after the start time 0.0 (resolution "
                    "1/1000000000 s)"),
    ({"stop": 1e-10}, "stop time 1e-10 must be after the start time 0.0 (resolution "
                      "1/1000000000 s)"),
    ({"step": 4e-10}, "step size 4e-10 s is below the time resolution 1/1000000000 s"),
])
def test_master_rejects_bad_times_with_one_line(kwargs: dict, message: str) -> None:
    with pytest.raises(UsageError) as caught:
        _master(**kwargs)
    assert str(caught.value) == message


def test_master_accepts_times_at_max_time() -> None:
    master = _master(start=-1e15, stop=1e15, step=1e15)
    assert master.info.step_size == 1e15
    assert master.stop == master.h == -master.start > 0


def _run(slaves: list, events: tuple[float, ...] = (), stop: float = 1.0,
         step: float = 0.25) -> RunSummary:
    system = build_system(slaves)
    master = Master(system, {s.name: s for s in slaves}, system.columns(), POLICIES["jacobi"](),
                    start_time=0.0, stop_time=stop, step_size=step, event_times=events)
    return master.run()


def test_event_one_tick_after_the_start_is_hit() -> None:
    recorder = TimeRecorder("rec")
    summary = _run([recorder], events=(1e-9,))
    assert summary.event_times == [1e-9]
    assert recorder.steps[0] == (0.0, 1e-9)


def test_event_rounding_onto_the_stop_time_is_no_event() -> None:
    # 1 - 0.4 ns rounds to the stop tick: the stop time is a point anyway, not an event
    summary = _run([TimeRecorder("rec")], events=(1.0 - 4e-10,))
    assert summary.event_times == []
    assert summary.steps == 4


@pytest.mark.parametrize("event_name", [EVENT_OUTPUT, "sub." + EVENT_OUTPUT])
def test_non_finite_is_located_past_an_event_announcement(event_name: str) -> None:
    # the announcement (+inf: no event) comes first in the buffer and must be skipped
    source = Scripted("s", [0.0, math.nan], outputs=(event_name, "y"), output="y")
    source.out[event_name] = math.inf
    with pytest.raises(NonFiniteError) as caught:
        _run([source])
    assert (caught.value.component, caught.value.variable) == ("s", "y")


def test_non_finite_is_located_past_a_component_without_real_outputs() -> None:
    counter = FakeSlave("i", (), {"Integer": ["n"]})
    source = Scripted("s", [0.0, math.nan], outputs=("y",), output="y")
    with pytest.raises(NonFiniteError) as caught:
        _run([counter, source])
    assert (caught.value.component, caught.value.variable, caught.value.time) == (
        "s", "y", 0.25)


UTC_STAMP = re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?Z")


def test_utc_now_is_iso_8601_utc_with_z() -> None:
    before = datetime.datetime.now(datetime.UTC)
    stamp = utc_now()
    assert UTC_STAMP.fullmatch(stamp), stamp
    parsed = datetime.datetime.fromisoformat(stamp.replace("Z", "+00:00"))
    assert before <= parsed <= datetime.datetime.now(datetime.UTC)


def test_run_stamps_start_and_finish_in_utc() -> None:
    summary = _run([TimeRecorder("rec")])
    assert UTC_STAMP.fullmatch(summary.started_at), summary.started_at
    assert UTC_STAMP.fullmatch(summary.finished_at), summary.finished_at
    assert summary.started_at <= summary.finished_at


def test_boolean_summary_value_is_reduced_as_bool() -> None:
    flag = FakeSlave("f", (), {"Boolean": ["b"]})
    flag.out["b"] = 1  # an fmi2Boolean integer in the read buffer
    item = SummaryValue("f", "b", "final", "flag", None)
    system = build_system([flag])
    Master(system, {"f": flag}, [], POLICIES["jacobi"](), start_time=0.0, stop_time=0.5,
           step_size=0.25, summary_values=[item]).run()
    assert item.value is True and item.time == 0.5


@pytest.fixture
def signal_state(monkeypatch: pytest.MonkeyPatch) -> interrupts._State:
    for name in ("signum", "raised", "active", "master", "deferring"):
        monkeypatch.setattr(interrupts.STATE, name, getattr(interrupts.STATE, name))
    return interrupts.STATE


def test_signal_before_the_first_step_ends_the_run_at_the_start(
        signal_state: interrupts._State) -> None:
    signal_state.signum = signal.SIGTERM
    recorder = TimeRecorder("rec", start=0.5)
    system = build_system([recorder])
    master = Master(system, {"rec": recorder}, [], POLICIES["jacobi"](), start_time=0.5,
                    stop_time=1.0, step_size=0.25)
    with pytest.raises(Interrupted) as caught:
        master.run()
    assert (caught.value.signum, caught.value.time) == (signal.SIGTERM, 0.5)
    assert recorder.steps == []
    assert (master.summary.status, master.summary.interrupted_by) == ("interrupted", "SIGTERM")


class _SignalInLastStep(TimeRecorder):
    def advance(self, t: float, h: float) -> None:
        if t + h >= 1.0 - 1e-9:
            interrupts.STATE.signum = signal.SIGTERM


def test_signal_in_the_last_step_ends_the_run_at_the_stop_time(
        signal_state: interrupts._State) -> None:
    recorder = _SignalInLastStep("rec")
    with pytest.raises(Interrupted) as caught:
        _run([recorder])
    assert (caught.value.signum, caught.value.time) == (signal.SIGTERM, 1.0)
    assert len(recorder.steps) == 4


def test_run_registers_the_master_for_signal_handling(signal_state: interrupts._State) -> None:
    signal_state.active = True
    recorder = TimeRecorder("rec")
    system = build_system([recorder])
    master = Master(system, {"rec": recorder}, [], POLICIES["jacobi"](), start_time=0.0,
                    stop_time=0.5, step_size=0.25)
    master.run()
    assert signal_state.master is master and signal_state.deferring is True


class _RaisesBare(TimeRecorder):
    def advance(self, t: float, h: float) -> None:
        raise RuntimeError()


def test_failure_without_a_message_records_its_type_name() -> None:
    recorder = _RaisesBare("rec")
    system = build_system([recorder])
    master = Master(system, {"rec": recorder}, [], POLICIES["jacobi"](), start_time=0.0,
                    stop_time=1.0, step_size=0.25)
    with pytest.raises(RuntimeError):
        master.run()
    assert master.summary.error == "RuntimeError"
    assert master.summary.verdict_reasons == ["run failed: RuntimeError"]


def test_wall_seconds_is_the_elapsed_time_of_the_run() -> None:
    before = time.perf_counter()
    summary = _run([TimeRecorder("rec")])
    elapsed = time.perf_counter() - before
    assert 0.0 < summary.wall_seconds <= elapsed


def test_end_time_zero_after_steps_is_kept() -> None:
    recorder = TimeRecorder("rec", start=-1.0)
    system = build_system([recorder])
    summary = Master(system, {"rec": recorder}, [], POLICIES["jacobi"](), start_time=-1.0,
                     stop_time=0.0, step_size=0.25).run()
    assert (summary.steps, summary.end_time) == (4, 0.0)


def test_end_time_is_the_start_time_when_no_step_was_made() -> None:
    recorder = Failing("rec", at=0.5, inputs=(), start=0.5)
    system = build_system([recorder])
    master = Master(system, {"rec": recorder}, [], POLICIES["jacobi"](), start_time=0.5,
                    stop_time=1.0, step_size=0.25)
    with pytest.raises(SimulationError):
        master.run()
    assert (master.summary.steps, master.summary.end_time) == (0, 0.5)


def test_port_without_a_log_reports_no_warnings() -> None:
    recorder = TimeRecorder("rec")
    del recorder.log
    summary = _run([recorder])
    assert (summary.warnings, summary.warnings_dropped, summary.verdict) == ({}, {}, "passed")


def test_master_defaults_record_no_origins_and_are_not_strict() -> None:
    info = _master().info
    assert (info.step_size_origin, info.algorithm_origin, info.strict) == ("", "", False)


def test_plain_connection_is_a_copy_that_keeps_negative_zero() -> None:
    # an affine 1 * x + 0 would turn -0.0 into +0.0: plain connections must copy
    source, sink = Constant("a", -0.0), TimeRecorder("b", inputs=("u",))
    _run_connected([source, sink], [connect("a.y", "b.u")])
    assert math.copysign(1.0, sink.seen[0]["u"]) == -1.0


def test_scaled_connection_applies_scale_and_offset() -> None:
    source, sink = Constant("a", 2.0), TimeRecorder("b", inputs=("u",))
    _run_connected([source, sink], [connect("a.y", "b.u", scale=1.0, offset=0.5)])
    assert sink.seen[0]["u"] == 2.5


def test_integer_connection_is_copied_even_with_a_scale() -> None:
    source = FakeSlave("a", (), {"Integer": ["n"]})
    source.out["n"] = 3
    sink = FakeSlave("b", {"Integer": ["k"]}, ("y",))
    _run_connected([source, sink], [connect("a.n", "b.k", scale=2.0, var_type="Integer")])
    assert sink.seen[0]["k"] == 3


def _run_connected(slaves: list, connections: list) -> RunSummary:
    system = build_system(slaves, connections)
    return Master(system, {s.name: s for s in slaves}, [], POLICIES["jacobi"](),
                  start_time=0.0, stop_time=0.5, step_size=0.25).run()


def test_provenance_is_passed_on_as_a_copy() -> None:
    provenance = {"ssd": "a.ssd"}
    slave = Constant("c", 1.0)
    master = Master(build_system([slave]), {"c": slave}, [], POLICIES["jacobi"](),
                    start_time=0.0, stop_time=1.0, step_size=0.5, provenance=provenance)
    provenance["ssd"] = "changed"
    assert master.info.provenance == {"ssd": "a.ssd"}


def test_system_check_warnings_reach_the_summary_and_verdict() -> None:
    slave = Constant("c", 1.0)
    system = build_system([slave])
    system.warnings = ["unit dropped across a connection"]
    summary = Master(system, {"c": slave}, [], POLICIES["jacobi"](), start_time=0.0,
                     stop_time=0.5, step_size=0.5).run()
    assert summary.check_warnings == ["unit dropped across a connection"]
    assert (summary.verdict, summary.verdict_reasons) == ("warnings", ["1 system check warning"])


def test_a_system_without_a_warnings_attribute_has_no_check_warnings() -> None:
    slave = Constant("c", 1.0)
    system = build_system([slave])
    del system.warnings  # a bare system object (a dataclass instance attribute here)
    summary = Master(system, {"c": slave}, [], POLICIES["jacobi"](), start_time=0.0,
                     stop_time=0.5, step_size=0.5).run()
    assert (summary.check_warnings, summary.verdict) == ([], "passed")
