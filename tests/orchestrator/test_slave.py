"""In-process checks of the FMI adapter (:class:`orchestrator.slave.FmuSlave`) and of its
status handling (:mod:`orchestrator.fmistatus`), found by mutation testing (the FMU-level
tests load FMUs through fmpy, which mutation testing cannot map).

An :class:`FmuSlave` is made here without loading a binary (``FmuSlave.__new__`` plus
the attributes its ``__init__`` sets) and given a fake ``fmu`` whose calls fail the way
fmpy's do (raising ``FMICallException``).
"""

from __future__ import annotations

import time
from types import SimpleNamespace
from typing import Any

import pytest
from fmpy.fmi1 import FMICallException

from orchestrator import fmistatus
from orchestrator.diagnostics import LogEntry, WarningLog
from orchestrator.errors import InitializationError, SimulationError, TerminationRequest
from orchestrator.slave import FmuSlave, fmu_message

ERROR = 3  # fmi2Error


def _slave(**attrs: Any) -> FmuSlave:
    """An FmuSlave named ``gain`` at t = 0.5 s with no FMU loaded."""
    slave = FmuSlave.__new__(FmuSlave)
    slave.name = "gain"
    slave.time = 0.5
    slave.seconds = 0.0
    slave.messages = []
    slave.log = WarningLog()
    slave.instantiated = slave.initialized = slave.fatal = False
    slave.__dict__.update(attrs)
    return slave


def _fail(call: str, status: int = ERROR):  # noqa: ANN202
    def raising(*args: Any, **kwargs: Any) -> None:
        raise FMICallException(call, status)
    return raising


# -- FmuSlave: the FMI call named in the message -------------------------------------------

def test_a_failed_instantiation_names_fmi2instantiate() -> None:
    slave = _slave(fmu=SimpleNamespace(instantiate=_fail("fmi2Instantiate")), _callbacks=None)
    with pytest.raises(InitializationError) as raised:
        slave.instantiate(0.25, 1.0)
    assert str(raised.value) == ("component 'gain' failed to initialize: "
                                 "fmi2Instantiate returned error")
    assert slave.time == 0.25 and slave.instantiated is False


def test_a_failed_enter_initialization_names_its_call() -> None:
    slave = _slave(fmu=SimpleNamespace(enterInitializationMode=_fail("x")))
    with pytest.raises(InitializationError) as raised:
        slave.enter_initialization()
    assert str(raised.value) == ("component 'gain' failed to initialize: "
                                 "fmi2EnterInitializationMode returned error")


def test_a_failed_get_state_names_fmi2getfmustate() -> None:
    slave = _slave(initialized=True, fmu=SimpleNamespace(getFMUstate=_fail("x")))
    with pytest.raises(SimulationError) as raised:
        slave.get_state()
    assert str(raised.value) == ("component 'gain' failed at t = 0.5 s: "
                                 "fmi2GetFMUstate returned error")


def test_an_illegal_status_is_given_as_its_number() -> None:
    slave = _slave(initialized=True)
    with pytest.raises(SimulationError) as raised:
        FmuSlave._raise(slave, FMICallException("fmi2DoStep", 7), "fmi2DoStep", 0)
    assert str(raised.value) == "component 'gain' failed at t = 0.5 s: fmi2DoStep returned 7"


# -- FmuSlave.get_values / set_values --------------------------------------------------------

def test_a_failed_get_names_fmi2get_and_what_the_fmu_logged_during_it() -> None:
    slave = _slave(initialized=True, messages=["[warning] earlier, not this call"])

    def get_real(*args: Any) -> int:
        slave.messages.append("[error] sensor offline")
        raise FMICallException("fmi2GetReal", ERROR)

    slave._gets = [(get_real, None, None, 1, None)]
    slave._get_strings = []
    with pytest.raises(SimulationError) as raised:
        slave.get_values()
    assert str(raised.value) == ("component 'gain' failed at t = 0.5 s: fmi2Get returned "
                                 "error: [error] sensor offline")


def test_get_values_adds_its_wall_time_to_the_components_total() -> None:
    slave = _slave(seconds=2.0)

    def get_real(*args: Any) -> int:
        time.sleep(0.001)
        return 0

    slave._gets = [(get_real, None, None, 1, None)]
    slave._get_strings = []
    slave.get_values()
    # 2 s before, plus the call (>= 1 ms of sleep, far below 0.5 s).
    assert 2.001 <= slave.seconds < 2.5


def test_a_set_returning_warning_without_a_message_is_counted_as_fmi2set() -> None:
    slave = _slave(write={"Real": object()})
    slave._sets = [(lambda *args: 1, None, None, 1, None)]
    slave._set_strings = []
    slave.set_values()
    assert slave.log.entries == [LogEntry(0.5, "warning", "status",
                                          "fmi2Set returned fmi2Warning")]


# -- FmuSlave's calls of fmpy's ctypes functions: the status codes ---------------------------

def _stepping_slave(status: int, **attrs: Any) -> FmuSlave:
    """A slave whose fmi2DoStep (the raw ctypes function) returns ``status``."""
    attrs.setdefault("fmu", SimpleNamespace(component=None))
    slave = _slave(initialized=True, _true=1, **attrs)
    slave._step = lambda *args: status
    return slave


def test_a_step_returning_warning_is_logged_and_the_clock_moves_on() -> None:
    slave = _stepping_slave(1, seconds=2.0)
    slave.do_step(0.5, 0.25)
    assert slave.log.entries == [LogEntry(0.5, "warning", "status",
                                          "fmi2DoStep returned fmi2Warning")]
    assert slave.time == 0.75 and 2.0 <= slave.seconds < 2.5


@pytest.mark.parametrize(("status", "text", "fatal"), [(3, "error", False),
                                                       (4, "fatal", True)])
def test_a_step_returning_error_or_fatal_fails_naming_the_call(status: int, text: str,
                                                               fatal: bool) -> None:
    slave = _stepping_slave(status, messages=["[error] earlier"])
    with pytest.raises(SimulationError) as raised:
        slave.do_step(0.5, 0.25)
    assert str(raised.value) == (f"component 'gain' failed at t = 0.5 s: "
                                 f"fmi2DoStep(h = 0.25 s) returned {text}")
    assert slave.fatal is fatal and slave.time == 0.5


@pytest.mark.parametrize(("kept", "after"), [(500, 500), (501, 100)])
def test_a_chatty_fmus_messages_are_trimmed_before_a_step(kept: int, after: int) -> None:
    slave = _stepping_slave(0, messages=[f"m{k}" for k in range(kept)])
    slave.do_step(0.5, 0.25)
    assert len(slave.messages) == after and slave.messages[-1] == f"m{kept - 1}"


@pytest.mark.parametrize("status", [2, 3, 5])
def test_a_get_or_set_worse_than_warning_fails(status: int) -> None:
    for call, attribute in (("fmi2Get", "_gets"), ("fmi2Set", "_sets")):
        slave = _slave(initialized=True, write={"Real": object()})
        setattr(slave, attribute, [(lambda *args: status, None, None, 1, None)])
        slave._get_strings = slave._set_strings = []
        with pytest.raises(SimulationError) as raised:
            slave.get_values() if call == "fmi2Get" else slave.set_values()
        name = {2: "discard", 3: "error", 5: "pending"}[status]
        assert str(raised.value) == (f"component 'gain' failed at t = 0.5 s: {call} "
                                     f"returned {name}")


def test_the_calls_are_fmpys_ctypes_functions(tmp_path, monkeypatch) -> None:
    """fmpy's fmi2* methods wrap each ctypes function in two Python calls; the slave
    binds the functions themselves (fmpy 0.3.32 keeps them in ``_functions``)."""
    from tests.support.ssp_helpers import build_test_fmus, component, write_ssd

    fmus = build_test_fmus(tmp_path / "fmus")
    folder = tmp_path / "sys"
    (folder / "resources").mkdir(parents=True)
    (folder / "resources" / "CoGain.fmu").write_bytes(fmus["CoGain"].read_bytes())
    write_ssd(folder, [component("gain", "CoGain")], [], step_size=0.5)
    seen = []
    original = FmuSlave._compile

    def compile_and_look(self: FmuSlave) -> None:
        original(self)
        raw = self.fmu._functions
        seen.append((self._step is raw["fmi2DoStep"],
                     [g[0] is raw["fmi2GetReal"] for g in self._gets if g[3]]))

    monkeypatch.setattr(FmuSlave, "_compile", compile_and_look)
    import orchestrator

    orchestrator.simulate(folder, stop_time=0.5)
    assert seen and seen[0][0] and True in seen[0][1]


class _StatusFMU:
    """fmi2GetRealStatus / fmi2GetBooleanStatus as a discarding FMU answers them."""

    component = None

    def __init__(self, last_time: float | None, terminated: bool) -> None:
        self.last_time, self.terminated = last_time, terminated

    def getRealStatus(self, kind: int) -> float:  # noqa: N802
        if self.last_time is None:
            raise FMICallException("fmi2GetRealStatus", ERROR)
        return self.last_time

    def getBooleanStatus(self, kind: int) -> bool:  # noqa: N802
        return self.terminated


def _discarding_slave(tool: str, last_time: float | None, terminated: bool) -> FmuSlave:
    slave = _stepping_slave(2, fmu=_StatusFMU(last_time, terminated),
                            component=SimpleNamespace(model=SimpleNamespace(
                                generationTool=tool)))
    return slave


def test_a_discard_with_termination_asks_to_end_at_the_last_successful_time() -> None:
    from orchestrator.errors import TerminationRequest

    slave = _discarding_slave("Reference-FMUs", 0.6, True)
    with pytest.raises(TerminationRequest) as raised:
        slave.do_step(0.5, 0.25)
    assert (raised.value.component, raised.value.time) == ("gain", 0.6)


def test_a_discard_without_termination_fails_at_the_step_start_if_no_time_is_known() -> None:
    slave = _discarding_slave("Reference-FMUs", None, False)
    with pytest.raises(SimulationError) as raised:
        slave.do_step(0.5, 0.25)
    assert str(raised.value) == (
        "component 'gain' failed at t = 0.5 s: fmi2DoStep(h = 0.25 s): returned discard "
        "without fmi2Terminated: the step was not completed (last successful time 0.5 s) "
        "and this fixed-step master cannot retry a shorter one")


def test_a_pythonfmu_refusal_is_reported_with_what_the_fmu_logged() -> None:
    slave = _discarding_slave("PythonFMU 0.7.0", 0.5, True)
    slave.messages = ["[error] earlier"]
    slave._step = lambda *args: (slave.messages.append("[error] joint limit"), 2)[1]
    with pytest.raises(SimulationError) as raised:
        slave.do_step(0.5, 0.25)
    assert str(raised.value) == ("component 'gain' failed at t = 0.5 s: fmi2DoStep(h = "
                                 "0.25 s) returned discard: [error] joint limit")


def test_an_os_error_of_the_step_call_names_the_step() -> None:
    slave = _stepping_slave(0)

    def broken(*args: Any) -> int:
        raise OSError("exception: access violation")

    slave._step = broken
    with pytest.raises(SimulationError) as raised:
        slave.do_step(0.5, 0.25)
    assert str(raised.value) == ("component 'gain' failed at t = 0.5 s: fmi2DoStep(h = "
                                 "0.25 s): exception: access violation")


class _InstantiatingFMU:
    """fmpy's FMU2Slave as instantiate() sees it: a NULL instance raises a bare
    Exception (``problem``), else the instance exists and setupExperiment is recorded."""

    component = None

    def __init__(self, problem: str | None = None, logged: list[str] | None = None) -> None:
        self.problem, self.logged, self.calls = problem, logged, []
        self._functions = {name: (lambda *args: 0) for name in (
            "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2SetReal",
            "fmi2SetInteger", "fmi2SetBoolean", "fmi2DoStep")}

    def instantiate(self, **kwargs: Any) -> None:
        if self.problem is not None:
            if self.logged is not None:
                self.logged.append("[error] cannot open resources/table.csv")
            raise Exception(self.problem)  # noqa: TRY002 - fmpy's own kind

    def setupExperiment(self, **kwargs: Any) -> None:  # noqa: N802
        self.calls.append(kwargs)


def test_an_instance_that_cannot_be_made_names_what_the_fmu_logged() -> None:
    slave = _slave(_callbacks=None, read={}, write={})
    slave.fmu = _InstantiatingFMU("Failed to instantiate model", slave.messages)
    with pytest.raises(InitializationError) as raised:
        slave.instantiate(0.0, 1.0)
    assert str(raised.value) == ("component 'gain' failed to initialize: fmi2Instantiate: "
                                 "[error] cannot open resources/table.csv")
    assert slave.instantiated is False


def test_an_instance_that_cannot_be_made_without_a_message_gives_fmpys() -> None:
    slave = _slave(_callbacks=None, read={}, write={})
    slave.fmu = _InstantiatingFMU("Failed to instantiate model")
    with pytest.raises(InitializationError) as raised:
        slave.instantiate(0.0, 1.0)
    assert str(raised.value) == ("component 'gain' failed to initialize: fmi2Instantiate: "
                                 "Failed to instantiate model")


def test_a_made_instance_is_marked_and_set_up_for_the_experiment() -> None:
    slave = _slave(_callbacks=None, read={}, write={})
    slave.fmu = _InstantiatingFMU()
    slave.instantiate(0.5, 2.0)
    assert slave.instantiated is True and slave.time == 0.5
    assert slave.fmu.calls == [{"startTime": 0.5, "stopTime": 2.0}]


def test_a_failed_set_names_what_the_fmu_logged_during_it_and_counts_its_time() -> None:
    slave = _slave(initialized=True, seconds=2.0, write={"Real": object()},
                   messages=["[warning] earlier, not this call"])

    def set_real(*args: Any) -> int:
        time.sleep(0.001)
        slave.messages.append("[error] value out of range")
        return ERROR

    slave._sets = [(set_real, None, None, 1, None)]
    slave._set_strings = []
    with pytest.raises(SimulationError) as raised:
        slave.set_values()
    assert str(raised.value) == ("component 'gain' failed at t = 0.5 s: fmi2Set returned "
                                 "error: [error] value out of range")
    assert 2.001 <= slave.seconds < 2.5  # 2 s before, plus the call (>= 1 ms)


def test_a_get_returning_warning_is_counted_as_fmi2get() -> None:
    slave = _slave(read={"Real": object()})
    slave._gets = [(lambda *args: 1, None, None, 1, None)]
    slave._get_strings = []
    slave.get_values()
    assert slave.log.entries == [LogEntry(0.5, "warning", "status",
                                          "fmi2Get returned fmi2Warning")]


def test_a_refused_experiment_setup_is_named() -> None:
    slave = _slave(_callbacks=None, read={}, write={})
    slave.fmu = _InstantiatingFMU()
    slave.fmu.setupExperiment = _fail("fmi2SetupExperiment")
    with pytest.raises(InitializationError) as raised:
        slave.instantiate(0.0, 1.0)
    assert str(raised.value) == ("component 'gain' failed to initialize: "
                                 "fmi2SetupExperiment returned error")


# -- FmuSlave's logger callback and first_problem -------------------------------------------

def test_the_logger_keeps_a_null_message_as_empty_text() -> None:
    slave = _slave()
    callbacks = slave._make_callbacks()
    callbacks.logger(None, b"gain", 1, b"logStatusWarning", None)
    assert slave.messages == ["[warning] "]
    assert slave.log.entries == [LogEntry(0.5, "warning", "logStatusWarning", "")]


def test_the_logger_names_an_unknown_status_by_its_number() -> None:
    slave = _slave()
    callbacks = slave._make_callbacks()
    callbacks.logger(None, b"gain", 7, b"logAll", b"odd")
    assert slave.messages == ["[7] odd"]
    assert slave.log.entries == []  # only warning..fatal are problems


def test_the_logger_replaces_undecodable_bytes_of_the_category() -> None:
    slave = _slave()
    callbacks = slave._make_callbacks()
    callbacks.logger(None, b"gain", 3, b"log\xffError", b"bad  input")
    assert slave.messages == ["[error] bad  input"]
    assert slave.log.entries == [LogEntry(0.5, "error", "log\ufffdError", "bad input")]


def test_first_problem_looks_at_every_message_by_default() -> None:
    slave = _slave(messages=["[warning] the first one", "[OK] later"])
    assert slave.first_problem() == "[warning] the first one"
    assert slave.first_problem(1) == "[OK] later"


def test_a_python_exception_repr_that_is_no_literal_is_kept_as_it_is() -> None:
    # pythonfmu's repr of the exception is not a valid literal (an unescaped quote):
    # literal_eval raises SyntaxError and the text stays verbatim.
    assert fmu_message("Exception in do_step\nValueError('it's')") == (
        "Exception in do_step ValueError('it's')")
    assert fmu_message("Exception in do_step\nValueError('a\\nb')") == (
        "Exception in do_step ValueError: a b")


# == FMI status handling (orchestrator.fmistatus) with a fake FMU =================================
# Exact answers for :mod:`orchestrator.fmistatus` with a fake slave, closing the gaps
# mutation testing found.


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


def _status_slave(fmu: Any = None, tool: str | None = "FMPy", time: float = 1.5) -> SimpleNamespace:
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
    slave = _status_slave(time=2.5)
    fmistatus.note_warning(slave, "fmi2DoStep", 0)
    assert slave.log.entries == [LogEntry(2.5, "warning", "status",
                                          "fmi2DoStep returned fmi2Warning")]


def test_note_warning_adds_nothing_when_the_fmu_logged_a_warning() -> None:
    slave = _status_slave()
    slave.log.add(LogEntry(0.0, "warning", "logStatusWarning", "own message"))
    fmistatus.note_warning(slave, "fmi2DoStep", 0)
    assert [entry.message for entry in slave.log.entries] == ["own message"]


def test_wait_pending_polls_do_step_status_one_ms_apart(sleeps: list[float]) -> None:
    fmu = FakeFMU(pending_answers=[fmistatus.PENDING, fmistatus.PENDING, fmistatus.WARNING])
    assert fmistatus.wait_pending(_status_slave(fmu)) == fmistatus.WARNING
    assert fmu.calls == [("fmi2GetStatus", "component-handle", 0)] * 3
    assert sleeps == [1e-3, 1e-3]


def test_wait_pending_returns_at_once_when_not_pending(sleeps: list[float]) -> None:
    fmu = FakeFMU(pending_answers=[fmistatus.OK])
    assert fmistatus.wait_pending(_status_slave(fmu)) == fmistatus.OK
    assert sleeps == []


def test_last_successful_time_asks_kind_2_and_returns_a_float() -> None:
    fmu = FakeFMU(last_time=3)
    value = fmistatus.last_successful_time(_status_slave(fmu), 9.0)
    assert value == 3.0 and type(value) is float
    assert fmu.calls == [("getRealStatus", 2)]


@pytest.mark.parametrize("error", [FMICallException("fmi2GetStatus", 3), OSError("gone"),
                                   AttributeError("none")])
def test_last_successful_time_default_when_the_fmu_cannot_say(error: Exception) -> None:
    assert fmistatus.last_successful_time(_status_slave(FakeFMU(real_error=error)), 9.0) == 9.0


@pytest.mark.parametrize(("tool", "expected"), [
    ("PythonFMU 0.7.0", True), ("PythonFMU", True), ("pythonfmu 0.7.0", False),
    ("FMPy", False), ("Made with PythonFMU", False), (None, False), ("", False),
])
def test_refuses_only_by_generation_tool(tool: str | None, expected: bool) -> None:
    assert fmistatus.refuses_only(_status_slave(tool=tool)) is expected


def test_refuses_only_without_component_or_model_is_false() -> None:
    assert fmistatus.refuses_only(SimpleNamespace()) is False
    assert fmistatus.refuses_only(SimpleNamespace(component=SimpleNamespace())) is False
    no_tool = SimpleNamespace(component=SimpleNamespace(model=SimpleNamespace()))
    assert fmistatus.refuses_only(no_tool) is False


@pytest.mark.parametrize(("answer", "expected"), [(True, True), (1, True), (0, False),
                                                  (False, False)])
def test_wants_to_terminate_asks_kind_3(answer: Any, expected: bool) -> None:
    fmu = FakeFMU(terminated=answer)
    assert fmistatus.wants_to_terminate(_status_slave(fmu)) is expected
    assert fmu.calls == [("getBooleanStatus", 3)]


@pytest.mark.parametrize("error", [FMICallException("fmi2GetStatus", 3), OSError("gone"),
                                   AttributeError("none")])
def test_wants_to_terminate_false_when_the_fmu_cannot_answer(error: Exception) -> None:
    assert fmistatus.wants_to_terminate(_status_slave(FakeFMU(boolean_error=error))) is False


def test_after_step_ok_is_done_and_logs_nothing() -> None:
    slave = _status_slave()
    assert fmistatus.after_step(slave, fmistatus.OK, 0.0, 0.1, 0) is None
    assert slave.log.count == 0 and slave.fatal is False


def test_after_step_warning_is_done_and_counted_once() -> None:
    slave = _status_slave(time=0.5)
    assert fmistatus.after_step(slave, fmistatus.WARNING, 0.5, 0.1, 0) is None
    assert slave.log.entries == [LogEntry(0.5, "warning", "status",
                                          "fmi2DoStep returned fmi2Warning")]


def test_after_step_warning_already_logged_is_not_counted_again() -> None:
    slave = _status_slave()
    slave.log.add(LogEntry(0.0, "warning", "logStatusWarning", "own"))
    assert fmistatus.after_step(slave, fmistatus.WARNING, 0.0, 0.1, 0) is None
    assert slave.log.count == 1


def test_after_step_pending_then_ok(sleeps: list[float]) -> None:
    slave = _status_slave(FakeFMU(pending_answers=[fmistatus.PENDING, fmistatus.OK]))
    assert fmistatus.after_step(slave, fmistatus.PENDING, 0.0, 0.1, 0) is None
    assert sleeps == [1e-3] and slave.log.count == 0


def test_after_step_pending_then_warning_is_counted(sleeps: list[float]) -> None:
    slave = _status_slave(FakeFMU(pending_answers=[fmistatus.WARNING]))
    assert fmistatus.after_step(slave, fmistatus.PENDING, 0.0, 0.1, 0) is None
    assert [entry.message for entry in slave.log.entries] == ["fmi2DoStep returned fmi2Warning"]


@pytest.mark.parametrize("error", [FMICallException("fmi2GetStatus", 3), OSError("lost")])
def test_after_step_pending_when_get_status_fails(error: Exception) -> None:
    slave = _status_slave(FakeFMU(status_error=error))
    assert fmistatus.after_step(slave, fmistatus.PENDING, 0.0, 0.1, 0) == (
        "returned pending and fmi2GetStatus(fmi2DoStepStatus) failed: " + str(error))
    assert str(error) in ("lost", "fmi2GetStatus failed with status 3 (error).")


def test_after_step_pending_then_error(sleeps: list[float]) -> None:
    slave = _status_slave(FakeFMU(pending_answers=[fmistatus.ERROR]))
    assert fmistatus.after_step(slave, fmistatus.PENDING, 0.0, 0.1, 0) == (
        "returned error (after pending)")
    assert slave.fatal is False


def test_after_step_fatal_marks_the_slave_fatal() -> None:
    slave = _status_slave()
    assert fmistatus.after_step(slave, fmistatus.FATAL, 0.0, 0.1, 0) == (
        "returned fatal (after pending)")
    assert slave.fatal is True


def test_after_step_unknown_status_is_named_by_its_number() -> None:
    slave = _status_slave()
    assert fmistatus.after_step(slave, 7, 0.0, 0.1, 0) == "returned 7 (after pending)"
    assert slave.fatal is False


def test_after_step_discard_from_pythonfmu_is_a_refusal_without_asking() -> None:
    fmu = FakeFMU()
    slave = _status_slave(fmu, tool="PythonFMU 0.7.0")
    assert fmistatus.after_step(slave, fmistatus.DISCARD, 0.0, 0.1, 0) == "refused"
    assert fmu.calls == []


def test_after_step_discard_with_terminated_raises_termination_request() -> None:
    fmu = FakeFMU(last_time=0.375, terminated=True)
    with pytest.raises(TerminationRequest) as caught:
        fmistatus.after_step(_status_slave(fmu), fmistatus.DISCARD, 0.3, 0.1, 0)
    assert (caught.value.component, caught.value.time) == ("plant", 0.375)
    assert fmu.calls == [("getRealStatus", 2), ("getBooleanStatus", 3)]


def test_after_step_discard_with_terminated_at_current_time_when_no_real_status() -> None:
    fmu = FakeFMU(real_error=FMICallException("fmi2GetStatus", 3), terminated=True)
    with pytest.raises(TerminationRequest) as caught:
        fmistatus.after_step(_status_slave(fmu), fmistatus.DISCARD, 0.3, 0.1, 0)
    assert caught.value.time == 0.3


def test_after_step_discard_without_terminated_is_a_failure_with_last_time() -> None:
    slave = _status_slave(FakeFMU(last_time=0.123456789012, terminated=False))
    assert fmistatus.after_step(slave, fmistatus.DISCARD, 0.1, 0.1, 0) == (
        "returned discard without fmi2Terminated: the step was not completed (last "
        "successful time 0.123456789 s) and this fixed-step master cannot retry a "
        "shorter one")
    assert slave.fatal is False
