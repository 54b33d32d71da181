"""In-process checks of the FMI adapter (:class:`orchestrator.slave.FmuSlave`) and of the
FMUs' shared base (:mod:`fmus.common.conforming_slave`) — the gaps a sampled mutation run found
(the FMU-level tests load FMUs through fmpy, which mutation testing cannot map).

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
from pythonfmu.enums import Fmi2Status

from fmus.common import conforming_slave
from fmus.common.conforming_slave import ConformingSlave, FmuState, FmuStateError
from orchestrator.diagnostics import LogEntry, WarningLog
from orchestrator.errors import InitializationError, SimulationError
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
    from tests.ssp_helpers import build_test_fmus, component, write_ssd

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


# -- conforming_slave: pins before fmi2Fatal, guarded and checked methods

def _pinned_since(count: int) -> list[int]:
    return [id(obj) for obj in conforming_slave._PINS[count:]]


def test_a_fatal_pins_the_slave_its_class_and_its_log_queue_twice() -> None:
    class Holder:
        pass

    holder = Holder()
    holder.log_queue = []
    before = len(conforming_slave._PINS)
    conforming_slave._pin_before_fatal(holder)
    assert _pinned_since(before) == [id(holder)] * 2 + [id(Holder)] * 2 + [
        id(holder.log_queue)] * 2


def test_a_guarded_method_reused_by_a_subclass_pins_once() -> None:
    # The classes are made inside the test: their statements run the base class's
    # __init_subclass__, which wraps the life-cycle methods.
    class Failing(ConformingSlave):
        def setup_experiment(self, start_time: float, stop_time: float = None,
                             tolerance: float = None) -> None:
            raise RuntimeError("cannot start")

        def do_step(self, current_time: float, step_size: float) -> bool:
            return True

    class Inheriting(Failing):
        # The parent's (already guarded) method, listed again: not to be wrapped twice.
        setup_experiment = Failing.__dict__["setup_experiment"]

    assert Inheriting.__dict__["setup_experiment"] is Failing.__dict__["setup_experiment"]
    slave = Inheriting(instance_name="inheriting")
    before = len(conforming_slave._PINS)
    with pytest.raises(RuntimeError, match="cannot start"):
        slave.setup_experiment(0.0)
    assert _pinned_since(before) == [id(slave)] * 2 + [id(Inheriting)] * 2 + [
        id(slave.log_queue)] * 2


def test_a_subclass_do_step_refuses_a_step_size_that_is_not_positive() -> None:
    class Stepper(ConformingSlave):
        def __init__(self, **kwargs: Any) -> None:
            super().__init__(**kwargs)
            self.steps: list[tuple[float, float]] = []

        def do_step(self, current_time: float, step_size: float) -> bool:
            self.steps.append((current_time, step_size))
            return True

    slave = Stepper(instance_name="stepper")
    assert slave.do_step(0.0, 0.1) is True
    assert slave.do_step(0.1, 0.0) is False
    assert slave.steps == [(0.0, 0.1)]  # the refused step never reached the model
    (entry,) = slave.log_queue
    assert entry.status == Fmi2Status.error
    assert entry.msg == ("fmi2DoStep(currentCommunicationPoint = 0.1, communicationStepSize "
                         "= 0.0): the step size must be > 0 and both finite; the step is "
                         "refused")


# -- conforming_slave: serialized states

def test_foreign_bytes_are_rejected_as_not_a_state() -> None:
    with pytest.raises(FmuStateError) as raised:
        conforming_slave.state_from_bytes(b"abc")
    assert str(raised.value) == ("serialized FMU state rejected: 3 bytes that are not an "
                                 "arm2-cosim FMU state (foreign data)")


class _Writer(ConformingSlave):
    pass


class _Reader(ConformingSlave):
    pass


def test_a_class_reads_only_the_serialized_states_of_its_own_model() -> None:
    blob = conforming_slave.state_to_bytes(FmuState(("_Writer", "", "digest"), {"x": 1.5}))
    assert _Writer._fmu_state_from_bytes(blob).attributes == {"x": 1.5}
    with pytest.raises(FmuStateError) as raised:
        _Reader._fmu_state_from_bytes(blob)
    assert str(raised.value) == ("serialized FMU state rejected: it is a state of _Writer, "
                                 "not of _Reader")
