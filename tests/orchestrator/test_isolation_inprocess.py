"""--isolate called in-process (:func:`orchestrator.isolation.simulate_isolated`): the
parent's side of the isolation — the row ring, the message loop, the crash report —
runs in the test process, where mutation testing sees it; the FMUs run in the spawned
child, as in ``orchestrate --isolate``. The CLI cases are in tests/orchestrator/test_isolation.py.

System: CoHazard (y = t, h = 0.01 s, stop 2 s), crashing in the step from 0.49 s when
asked to through its environment (the child inherits the test's environment).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.errors import ProcessCrashError
from orchestrator.isolation import simulate_isolated
from orchestrator.observers import Recorder
from orchestrator.run import run_ssp
from orchestrator.settings import RunSettings
from tests.support.hazard_runs import hazard_system

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def system(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return hazard_system(tmp_path_factory.mktemp("hazard"))


def test_an_isolated_run_gives_the_in_process_rows_and_summary(system: Path) -> None:
    plain, isolated = Recorder(), Recorder()
    expected = run_ssp(system, RunSettings(stop_time=0.5), [plain])
    summary = simulate_isolated(system, RunSettings(stop_time=0.5), [isolated])
    assert isolated.rows == plain.rows and len(plain.rows) == 51
    assert [row[0] for row in isolated.rows][:3] == [0.0, 0.01, 0.02]
    assert summary.steps == expected.steps == 50
    assert summary.status == "completed" and summary.end_time == 0.5
    assert summary.verdict == expected.verdict


@pytest.mark.parametrize(("crash", "death"), [("segv", "killed by SIGSEGV"),
                                              ("exit", "exit status 7")])
def test_a_crash_in_the_child_names_the_component_and_keeps_the_rows(
        system: Path, monkeypatch: pytest.MonkeyPatch, crash: str, death: str) -> None:
    monkeypatch.setenv("COHAZARD_AT", "0.5")
    monkeypatch.setenv("COHAZARD_CRASH", crash)
    recorder = Recorder()
    with pytest.raises(ProcessCrashError) as raised:
        simulate_isolated(system, RunSettings(), [recorder])
    assert str(raised.value) == (f"component 'hazard' failed at t = 0.49 s: the isolated "
                                 f"process died ({death}) during fmi2DoStep")
    assert raised.value.component == "hazard" and raised.value.time == 0.49
    times = [round(row[0], 9) for row in recorder.rows]
    assert times == [round(0.01 * k, 2) for k in range(50)]
    assert recorder.summary is not None and recorder.summary.steps == 49
    assert recorder.summary.status == "failed"


def test_invalid_input_is_the_in_process_error(system: Path) -> None:
    """Refused in the child before anything ran: the same error class and text."""
    from orchestrator.errors import InputError

    settings = RunSettings(overrides=(("hazard.nothing", "1"),))
    with pytest.raises(InputError) as plain:
        run_ssp(system, settings)
    recorder = Recorder()
    with pytest.raises(InputError) as isolated:
        simulate_isolated(system, settings, [recorder])
    assert type(isolated.value) is type(plain.value)
    assert str(isolated.value) == str(plain.value)
    assert recorder.rows == [] and recorder.summary is None


class _ExitWhenUnpickled:
    """A settings object that ends the child (exit status 3) while the child unpickles
    its arguments: the child dies before it calls any component."""

    def __reduce__(self) -> tuple[object, tuple[int]]:
        import os

        return os._exit, (3,)


def test_a_child_that_dies_before_any_call_names_no_component(system: Path) -> None:
    with pytest.raises(ProcessCrashError) as raised:
        simulate_isolated(system, _ExitWhenUnpickled(), [])
    assert str(raised.value) == ("component '?' failed at t = 0 s: the isolated process "
                                 "died (exit status 3) before any component was called")


@pytest.fixture
def relay_state() -> object:
    """interrupts.STATE as simulate_isolated leaves it (relaying), reset afterwards."""
    from orchestrator import interrupts

    yield interrupts.STATE
    interrupts.STATE.reset()


class _SignalAfter:
    """An observer that, on the row of ``at``, does what the parent's signal handler
    does (records the signal number); the parent must pass it on to the child."""

    def __init__(self, at: float, signum: int) -> None:
        self.at, self.signum, self.rows = at, signum, []

    def start(self, columns: object, info: object) -> None:
        pass

    def record(self, time: float, values: object) -> None:
        from orchestrator import interrupts

        self.rows.append(time)
        if time >= self.at and not interrupts.STATE.signum:
            interrupts.STATE.signum = self.signum

    def finish(self, summary: object) -> None:
        pass

    def fail(self, error: object, summary: object) -> None:
        self.failed = error


def test_a_signal_of_the_parent_is_passed_on_and_ends_the_run_interrupted(
        system: Path, monkeypatch: pytest.MonkeyPatch, relay_state: object) -> None:
    """The child hangs in the step from 0.49 s (20 s sleep); SIGTERM noted by the parent
    at the row of 0.3 s reaches the child, which ends the run: Interrupted (exit 143),
    rows kept, the summary ``interrupted``. Without the relay the run would complete."""
    import signal

    from orchestrator.errors import Interrupted

    monkeypatch.setenv("COHAZARD_AT", "0.5")
    monkeypatch.setenv("COHAZARD_SLEEP_STEP", "20")
    observer, recorder = _SignalAfter(0.3, signal.SIGTERM), Recorder()
    with pytest.raises(Interrupted) as raised:
        simulate_isolated(system, RunSettings(), [observer, recorder])
    assert raised.value.exit_code == 143
    assert isinstance(observer.failed, Interrupted)
    assert recorder.summary is not None and recorder.summary.status == "interrupted"
    assert observer.rows[:3] == [0.0, 0.01, 0.02] and 0.3 <= observer.rows[-1] <= 0.49
