"""--isolate: the run in a child process, so an FMU that crashes the process fails the
run (exit 1, component and call named, rows kept, record written) instead of killing
``orchestrate``. Systems and helpers as in tests/orchestrator/test_signals.py (h = 0.01 s; the
crash happens in the step from 0.49 s, so the rows are 0 .. 0.49 s)."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

from tests.support.cfmus import compiler
from tests.support.hazard_runs import hazard_system, row_times, run_to_end, signal_at

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(compiler() is None, reason="needs a C compiler on Linux")]

UP_TO_049 = [round(0.01 * k, 2) for k in range(50)]


@pytest.fixture(scope="module")
def system(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return hazard_system(tmp_path_factory.mktemp("hazard"), with_c=True)


@pytest.mark.parametrize(("env", "flags", "culprit", "death"), [
    ({"COHAZARD_CRASH": "segv"}, (), "hazard", "killed by SIGSEGV"),
    ({}, ("--set", "c.mode=7"), "c", "exit status 3"),
    pytest.param({"COHAZARD_CRASH": "exit"}, (), "hazard", "exit status 7",
                 marks=pytest.mark.slow),
    pytest.param({}, ("--set", "c.mode=6"), "c", "killed by SIGSEGV", marks=pytest.mark.slow)])
def test_a_crashing_fmu_fails_the_run_with_the_component_named(
        system: Path, tmp_path: Path, env: dict[str, str], flags: tuple[str, ...],
        culprit: str, death: str) -> None:
    outcome = run_to_end(system, tmp_path, {"COHAZARD_AT": "0.5", **env}, "--isolate",
                         "--set", "c.at=0.5", *flags)
    assert outcome.code == 1, outcome.stderr
    expected = (f"orchestrate: error: component '{culprit}' failed at t = 0.49 s: the "
                f"isolated process died ({death}) during fmi2DoStep")
    assert outcome.stderr.strip() == expected
    assert [round(t, 9) for t in row_times(outcome)] == UP_TO_049
    assert outcome.record["status"] == "failed"
    assert outcome.record["error"] == expected.removeprefix("orchestrate: error: ")
    assert outcome.record["end_time"] == 0.49 and outcome.record["steps"] == 49
    assert outcome.leftovers == []  # the parent removed the crashed child's folders


def test_without_isolation_the_crash_takes_the_master_down(system: Path,
                                                           tmp_path: Path) -> None:
    outcome = run_to_end(system, tmp_path, {"COHAZARD_AT": "0.5", "COHAZARD_CRASH": "segv"})
    assert outcome.code == -signal.SIGSEGV
    assert outcome.record["status"] == "running"  # what --isolate is for


def test_an_isolated_run_writes_the_same_results(system: Path, tmp_path: Path) -> None:
    plain = run_to_end(system, tmp_path / "plain", {})
    isolated = run_to_end(system, tmp_path / "isolated", {}, "--isolate")
    assert plain.code == isolated.code == 0
    assert isolated.rows == plain.rows and len(plain.rows) == 1 + 201
    for key in ("status", "verdict", "steps", "end_time", "columns"):
        assert isolated.record[key] == plain.record[key]


def test_an_isolated_run_is_interrupted_like_a_plain_one(system: Path, tmp_path: Path) -> None:
    outcome = signal_at(system, tmp_path, signal.SIGTERM, "step",
                        {"COHAZARD_AT": "0.5", "COHAZARD_SLEEP_STEP": "1"}, "--isolate")
    assert outcome.code == 143, outcome.stderr
    assert outcome.stderr.strip() == "orchestrate: interrupted by SIGTERM at t = 0.5 s"
    assert outcome.record["status"] == "interrupted" and outcome.record["end_time"] == 0.5
    assert "terminate" in outcome.markers and outcome.leftovers == []


def test_step_timeout_in_an_isolated_run(system: Path, tmp_path: Path) -> None:
    outcome = run_to_end(system, tmp_path, {"COHAZARD_AT": "0.5", "COHAZARD_SLEEP_STEP": "1e5"},
                         "--isolate", "--step-timeout", "0.5")
    assert outcome.code == 1
    assert outcome.stderr.strip() == ("orchestrate: error: component 'hazard' failed at "
                                      "t = 0.49 s: fmi2DoStep did not return within "
                                      "--step-timeout 0.5 s")
    assert [round(t, 9) for t in row_times(outcome)] == UP_TO_049
    assert outcome.leftovers == []


def test_a_termination_request_in_an_isolated_run(system: Path, tmp_path: Path) -> None:
    outcome = run_to_end(system, tmp_path, {}, "--isolate", "--set", "c.mode=1",
                         "--set", "c.at=0.5")
    assert outcome.code == 0, outcome.stderr
    assert outcome.record["status"] == "terminated"
    assert (outcome.record["terminated_by"], outcome.record["terminated_at"]) == ("c", 0.5)
    assert [round(t, 9) for t in row_times(outcome)] == [*UP_TO_049, 0.5]


def test_invalid_input_in_an_isolated_run_is_one_line_exit_2(system: Path,
                                                             tmp_path: Path) -> None:
    outcome = run_to_end(system, tmp_path, {}, "--isolate", "--set", "hazard.nope=1")
    assert outcome.code == 2
    assert len(outcome.stderr.strip().splitlines()) == 1
    assert outcome.stderr.startswith("orchestrate: error: ") and "nope" in outcome.stderr
