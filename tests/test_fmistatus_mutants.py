"""Exact answers for :mod:`orchestrator.fmistatus` with a fake slave, closing the gaps
mutation testing found.

Run: ``python -m tools.mutation orchestrator/fmistatus.py --tests tests/test_status.py
tests/test_fmistatus_mutants.py --max-children 1``.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import pytest
from fmpy.fmi1 import FMICallException

from orchestrator import fmistatus
from orchestrator.diagnostics import LogEntry, WarningLog
from orchestrator.errors import TerminationRequest


class FakeFMU:
    """Answers fmi2GetStatus / fmi2GetRealStatus / fmi2GetBooleanStatus from scripts and
    records every call."""

    component = "component-handle"

    def __init__(self, pending_answers: list[int] | None = None, last_time: Any = 0.25,
                 terminated: Any = True, status_error: Exception | None = None,
                 real_error: Exception | None = None,
                 boolean_error: Exception | None = None) -> None:
        self.pending_answers = list(pending_answers or [])
        self.last_time = last_time
        self.terminated = terminated
        self.status_error = status_error
        self.real_error = real_error
        self.boolean_error = boolean_error
        self.calls: list[tuple[Any, ...]] = []

    def fmi2GetStatus(self, component: Any, kind: int, pointer: Any) -> None:  # noqa: N802
        self.calls.append(("fmi2GetStatus", component, kind))
        if self.status_error is not None:
            raise self.status_error
        pointer._obj.value = self.pending_answers.pop(0)

    def getRealStatus(self, kind: int) -> Any:  # noqa: N802
        self.calls.append(("getRealStatus", kind))
        if self.real_error is not None:
            raise self.real_error
        return self.last_time

    def getBooleanStatus(self, kind: int) -> Any:  # noqa: N802
        self.calls.append(("getBooleanStatus", kind))
        if self.boolean_error is not None:
            raise self.boolean_error
        return self.terminated


def _slave(fmu: Any = None, tool: str | None = "FMPy", time: float = 1.5) -> SimpleNamespace:
    model = SimpleNamespace(generationTool=tool)
    return SimpleNamespace(name="plant", time=time, log=WarningLog(), fmu=fmu or FakeFMU(),
                           component=SimpleNamespace(model=model), fatal=False)


@pytest.fixture
def sleeps(monkeypatch: pytest.MonkeyPatch) -> list[float]:
    recorded: list[float] = []
    monkeypatch.setattr(fmistatus.time, "sleep", recorded.append)
    return recorded


def test_status_numbers_are_those_of_fmi2_standard() -> None:
    # fmi2Status: OK 0, Warning 1, Discard 2, Error 3, Fatal 4, Pending 5
    status = (fmistatus.OK, fmistatus.WARNING, fmistatus.DISCARD, fmistatus.ERROR,
              fmistatus.FATAL, fmistatus.PENDING)
    assert status == (0, 1, 2, 3, 4, 5)
    # fmi2StatusKind: DoStepStatus 0, PendingStatus 1, LastSuccessfulTime 2, Terminated 3
    kinds = (fmistatus.DO_STEP_STATUS, fmistatus.PENDING_STATUS,
             fmistatus.LAST_SUCCESSFUL_TIME, fmistatus.TERMINATED)
    assert kinds == (0, 1, 2, 3)


def test_note_warning_adds_one_status_entry_when_nothing_was_logged() -> None:
    slave = _slave(time=2.5)
    fmistatus.note_warning(slave, "fmi2DoStep", 0)
    assert slave.log.entries == [LogEntry(2.5, "warning", "status",
                                          "fmi2DoStep returned fmi2Warning")]


def test_note_warning_adds_nothing_when_the_fmu_logged_a_warning() -> None:
    slave = _slave()
    slave.log.add(LogEntry(0.0, "warning", "logStatusWarning", "own message"))
    fmistatus.note_warning(slave, "fmi2DoStep", 0)
    assert [entry.message for entry in slave.log.entries] == ["own message"]


def test_wait_pending_polls_do_step_status_one_ms_apart(sleeps: list[float]) -> None:
    fmu = FakeFMU(pending_answers=[fmistatus.PENDING, fmistatus.PENDING, fmistatus.WARNING])
    assert fmistatus.wait_pending(_slave(fmu)) == fmistatus.WARNING
    assert fmu.calls == [("fmi2GetStatus", "component-handle", 0)] * 3
    assert sleeps == [1e-3, 1e-3]


def test_wait_pending_returns_at_once_when_not_pending(sleeps: list[float]) -> None:
    fmu = FakeFMU(pending_answers=[fmistatus.OK])
    assert fmistatus.wait_pending(_slave(fmu)) == fmistatus.OK
    assert sleeps == []


def test_last_successful_time_asks_kind_2_and_returns_a_float() -> None:
    fmu = FakeFMU(last_time=3)
    value = fmistatus.last_successful_time(_slave(fmu), 9.0)
    assert value == 3.0 and type(value) is float
    assert fmu.calls == [("getRealStatus", 2)]


@pytest.mark.parametrize("error", [FMICallException("fmi2GetStatus", 3), OSError("gone"),
                                   AttributeError("none")])
def test_last_successful_time_default_when_the_fmu_cannot_say(error: Exception) -> None:
    assert fmistatus.last_successful_time(_slave(FakeFMU(real_error=error)), 9.0) == 9.0


@pytest.mark.parametrize(("tool", "expected"), [
    ("PythonFMU 0.7.0", True), ("PythonFMU", True), ("pythonfmu 0.7.0", False),
    ("FMPy", False), ("Made with PythonFMU", False), (None, False), ("", False),
])
def test_refuses_only_by_generation_tool(tool: str | None, expected: bool) -> None:
    assert fmistatus.refuses_only(_slave(tool=tool)) is expected


def test_refuses_only_without_component_or_model_is_false() -> None:
    assert fmistatus.refuses_only(SimpleNamespace()) is False
    assert fmistatus.refuses_only(SimpleNamespace(component=SimpleNamespace())) is False
    no_tool = SimpleNamespace(component=SimpleNamespace(model=SimpleNamespace()))
    assert fmistatus.refuses_only(no_tool) is False


@pytest.mark.parametrize(("answer", "expected"), [(True, True), (1, True), (0, False),
                                                  (False, False)])
def test_wants_to_terminate_asks_kind_3(answer: Any, expected: bool) -> None:
    fmu = FakeFMU(terminated=answer)
    assert fmistatus.wants_to_terminate(_slave(fmu)) is expected
    assert fmu.calls == [("getBooleanStatus", 3)]


@pytest.mark.parametrize("error", [FMICallException("fmi2GetStatus", 3), OSError("gone"),
                                   AttributeError("none")])
def test_wants_to_terminate_false_when_the_fmu_cannot_answer(error: Exception) -> None:
    assert fmistatus.wants_to_terminate(_slave(FakeFMU(boolean_error=error))) is False


def test_after_step_ok_is_done_and_logs_nothing() -> None:
    slave = _slave()
    assert fmistatus.after_step(slave, fmistatus.OK, 0.0, 0.1, 0) is None
    assert slave.log.count == 0 and slave.fatal is False


def test_after_step_warning_is_done_and_counted_once() -> None:
    slave = _slave(time=0.5)
    assert fmistatus.after_step(slave, fmistatus.WARNING, 0.5, 0.1, 0) is None
    assert slave.log.entries == [LogEntry(0.5, "warning", "status",
                                          "fmi2DoStep returned fmi2Warning")]


def test_after_step_warning_already_logged_is_not_counted_again() -> None:
    slave = _slave()
    slave.log.add(LogEntry(0.0, "warning", "logStatusWarning", "own"))
    assert fmistatus.after_step(slave, fmistatus.WARNING, 0.0, 0.1, 0) is None
    assert slave.log.count == 1


def test_after_step_pending_then_ok(sleeps: list[float]) -> None:
    slave = _slave(FakeFMU(pending_answers=[fmistatus.PENDING, fmistatus.OK]))
    assert fmistatus.after_step(slave, fmistatus.PENDING, 0.0, 0.1, 0) is None
    assert sleeps == [1e-3] and slave.log.count == 0


def test_after_step_pending_then_warning_is_counted(sleeps: list[float]) -> None:
    slave = _slave(FakeFMU(pending_answers=[fmistatus.WARNING]))
    assert fmistatus.after_step(slave, fmistatus.PENDING, 0.0, 0.1, 0) is None
    assert [entry.message for entry in slave.log.entries] == ["fmi2DoStep returned fmi2Warning"]


@pytest.mark.parametrize("error", [FMICallException("fmi2GetStatus", 3), OSError("lost")])
def test_after_step_pending_when_get_status_fails(error: Exception) -> None:
    slave = _slave(FakeFMU(status_error=error))
    assert fmistatus.after_step(slave, fmistatus.PENDING, 0.0, 0.1, 0) == (
        "returned pending and fmi2GetStatus(fmi2DoStepStatus) failed: " + str(error))
    assert str(error) in ("lost", "fmi2GetStatus failed with status 3 (error).")


def test_after_step_pending_then_error(sleeps: list[float]) -> None:
    slave = _slave(FakeFMU(pending_answers=[fmistatus.ERROR]))
    assert fmistatus.after_step(slave, fmistatus.PENDING, 0.0, 0.1, 0) == (
        "returned error (after pending)")
    assert slave.fatal is False


def test_after_step_fatal_marks_the_slave_fatal() -> None:
    slave = _slave()
    assert fmistatus.after_step(slave, fmistatus.FATAL, 0.0, 0.1, 0) == (
        "returned fatal (after pending)")
    assert slave.fatal is True


def test_after_step_unknown_status_is_named_by_its_number() -> None:
    slave = _slave()
    assert fmistatus.after_step(slave, 7, 0.0, 0.1, 0) == "returned 7 (after pending)"
    assert slave.fatal is False


def test_after_step_discard_from_pythonfmu_is_a_refusal_without_asking() -> None:
    fmu = FakeFMU()
    slave = _slave(fmu, tool="PythonFMU 0.7.0")
    assert fmistatus.after_step(slave, fmistatus.DISCARD, 0.0, 0.1, 0) == "refused"
    assert fmu.calls == []


def test_after_step_discard_with_terminated_raises_termination_request() -> None:
    fmu = FakeFMU(last_time=0.375, terminated=True)
    with pytest.raises(TerminationRequest) as caught:
        fmistatus.after_step(_slave(fmu), fmistatus.DISCARD, 0.3, 0.1, 0)
    assert (caught.value.component, caught.value.time) == ("plant", 0.375)
    assert fmu.calls == [("getRealStatus", 2), ("getBooleanStatus", 3)]


def test_after_step_discard_with_terminated_at_current_time_when_no_real_status() -> None:
    fmu = FakeFMU(real_error=FMICallException("fmi2GetStatus", 3), terminated=True)
    with pytest.raises(TerminationRequest) as caught:
        fmistatus.after_step(_slave(fmu), fmistatus.DISCARD, 0.3, 0.1, 0)
    assert caught.value.time == 0.3


def test_after_step_discard_without_terminated_is_a_failure_with_last_time() -> None:
    slave = _slave(FakeFMU(last_time=0.123456789012, terminated=False))
    assert fmistatus.after_step(slave, fmistatus.DISCARD, 0.1, 0.1, 0) == (
        "returned discard without fmi2Terminated: the step was not completed (last "
        "successful time 0.123456789 s) and this fixed-step master cannot retry a "
        "shorter one")
    assert slave.fatal is False
