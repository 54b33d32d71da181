"""--isolate called in-process (:func:`orchestrator.isolation.simulate_isolated`): the
parent's side of the isolation — the row ring, the message loop, the crash report —
runs in the test process, where mutation testing sees it; the FMUs run in the spawned
child, as in ``orchestrate --isolate``. The CLI cases are in tests/test_isolation.py.

System: CoHazard (y = t, h = 0.01 s, stop 2 s), crashing in the step from 0.49 s when
asked to through its environment (the child inherits the test's environment).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.errors import ProcessCrashError
from orchestrator.isolation import simulate_isolated
from orchestrator.observers import Recorder
from orchestrator.run import RunSettings, simulate
from tests.hazard_runs import hazard_system

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def system(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return hazard_system(tmp_path_factory.mktemp("hazard"))


def test_an_isolated_run_gives_the_in_process_rows_and_summary(system: Path) -> None:
    plain, isolated = Recorder(), Recorder()
    expected = simulate(system, RunSettings(stop_time=0.5), [plain])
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
