"""SIGINT, SIGTERM and SIGHUP at every stage of a run, hung FMI calls, --step-timeout
and threads left behind by an FMU; ``orchestrate`` runs as a subprocess on the
CoHazard test FMU (tests/support/fmus/CoHazard.py), which touches a marker file at each stage
(the signal is sent once it exists) and sleeps or hangs there when asked.

h = 0.01 s; with COHAZARD_AT = 0.5 the step from 0.49 s is the one that meets the
``step`` stage, so a run interrupted after that step has rows 0 .. 0.5 s (51) and one
ended during it has rows 0 .. 0.49 s (50).
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from orchestrator.interrupts import GRACE_SECONDS
from tests.support.cfmus import compiler
from tests.support.hazard_runs import (
    SIGNALS,
    Outcome,
    finish,
    hazard_system,
    row_times,
    run_to_end,
    signal_at,
    start,
    wait_for,
)

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(compiler() is None, reason="needs a C compiler on Linux")]

HANG = "100000"  # seconds: longer than any test
UP_TO_049 = [round(0.01 * k, 2) for k in range(50)]
UP_TO_05 = [*UP_TO_049, 0.5]


@pytest.fixture(scope="module")
def system(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return hazard_system(tmp_path_factory.mktemp("hazard"), with_c=True)


def assert_interrupted(outcome: Outcome, name: str, times: list[float]) -> None:
    code = SIGNALS[name][1]
    assert outcome.code == code, outcome.stderr
    assert outcome.stderr.strip().splitlines()[-1].startswith(f"orchestrate: interrupted by {name}")
    assert "failed" not in outcome.stderr  # no component is blamed
    assert [round(t, 9) for t in row_times(outcome)] == times
    record = outcome.record
    assert (record["status"], record["interrupted_by"]) == ("interrupted", name)
    assert record["end_time"] == (times[-1] if times else 0.0)
    assert record["verdict"] == "failed"
    assert outcome.leftovers == []  # every temporary folder removed


@pytest.mark.parametrize(("name", "stage", "times"), [
    ("SIGINT", "instantiate", [0.0]), ("SIGHUP", "exit_init", [0.0]),
    ("SIGTERM", "step", UP_TO_05),
    pytest.param("SIGTERM", "enter_init", [0.0], marks=pytest.mark.slow),
    pytest.param("SIGINT", "step", UP_TO_05, marks=pytest.mark.slow),
    pytest.param("SIGHUP", "step", UP_TO_05, marks=pytest.mark.slow)])
def test_a_signal_while_fmu_code_runs_ends_the_run_at_the_next_point(
        system: Path, tmp_path: Path, name: str, stage: str, times: list[float]) -> None:
    # The stage lasts 1 s: the signal arrives while the FMU's Python code runs.
    outcome = signal_at(system, tmp_path, SIGNALS[name][0], stage,
                        {"COHAZARD_AT": "0.5", f"COHAZARD_SLEEP_{stage.upper()}": "1"})
    assert_interrupted(outcome, name, times)
    assert "terminate" in outcome.markers  # the FMU was terminated (and freed) normally


@pytest.mark.parametrize(("name", "stage", "times"), [
    ("SIGTERM", "step", UP_TO_049),
    pytest.param("SIGINT", "enter_init", [], marks=pytest.mark.slow),
    pytest.param("SIGHUP", "instantiate", [], marks=pytest.mark.slow)])
def test_a_signal_while_an_fmu_hangs_ends_the_run_after_the_grace_period(
        system: Path, tmp_path: Path, name: str, stage: str, times: list[float]) -> None:
    outcome = signal_at(system, tmp_path, SIGNALS[name][0], stage,
                        {"COHAZARD_AT": "0.5", f"COHAZARD_SLEEP_{stage.upper()}": HANG})
    assert_interrupted(outcome, name, times)
    assert "terminate" not in outcome.markers  # the hung instance is abandoned
    assert outcome.seconds >= GRACE_SECONDS * 0.9


def test_a_signal_while_a_c_fmu_hangs_in_c_code(system: Path, tmp_path: Path) -> None:
    # hazard reaches its step stage at 0.5 s, then c (mode 8) loops in C from 0.49 s.
    outcome = signal_at(system, tmp_path, signal.SIGINT, "step", {"COHAZARD_AT": "0.5"},
                        "--set", "c.mode=8", "--set", "c.at=0.5")
    assert_interrupted(outcome, "SIGINT", UP_TO_049)


def test_a_second_signal_does_not_wait_for_the_grace_period(system: Path,
                                                            tmp_path: Path) -> None:
    proc = start(system, tmp_path, {"COHAZARD_AT": "0.5", "COHAZARD_SLEEP_STEP": HANG})
    wait_for(tmp_path / "markers" / "step", proc)
    # Two different signals (two of one kind may merge into one delivery); which one is
    # handled first is up to the kernel and Python, and it names the end.
    proc.send_signal(signal.SIGTERM)
    proc.send_signal(signal.SIGHUP)
    outcome = finish(proc, tmp_path, time.monotonic())
    name = {143: "SIGTERM", 129: "SIGHUP"}.get(outcome.code, f"exit {outcome.code}")
    assert_interrupted(outcome, name, UP_TO_049)
    assert outcome.seconds < GRACE_SECONDS  # measured 0.03 s


@pytest.mark.parametrize(("stage", "call", "times"), [
    ("step", "fmi2DoStep", UP_TO_049),
    pytest.param("instantiate", "fmi2Instantiate", [], marks=pytest.mark.slow),
    pytest.param("exit_init", "fmi2ExitInitializationMode", [], marks=pytest.mark.slow)])
def test_step_timeout_fails_the_run_naming_the_component(
        system: Path, tmp_path: Path, stage: str, call: str, times: list[float]) -> None:
    outcome = run_to_end(system, tmp_path, {"COHAZARD_AT": "0.5",
                                            f"COHAZARD_SLEEP_{stage.upper()}": HANG},
                         "--step-timeout", "0.5")
    assert outcome.code == 1, outcome.stderr
    message = outcome.stderr.strip().splitlines()[-1]
    assert message.startswith("orchestrate: error: component 'hazard' failed at t = ")
    assert message.endswith(f"{call} did not return within --step-timeout 0.5 s")
    assert [round(t, 9) for t in row_times(outcome)] == times
    assert outcome.record["status"] == "failed" and call in outcome.record["error"]
    assert outcome.leftovers == []


def test_step_timeout_on_a_c_fmu_that_hangs_in_c(system: Path, tmp_path: Path) -> None:
    outcome = run_to_end(system, tmp_path, {}, "--step-timeout", "0.5",
                         "--set", "c.mode=8", "--set", "c.at=0.5")
    assert outcome.code == 1
    assert "component 'c' failed at t = 0.49 s: fmi2DoStep did not return" in outcome.stderr
    assert [round(t, 9) for t in row_times(outcome)] == UP_TO_049


def test_step_timeout_leaves_calls_shorter_than_it_alone(system: Path, tmp_path: Path) -> None:
    outcome = run_to_end(system, tmp_path, {"COHAZARD_AT": "0.5", "COHAZARD_SLEEP_STEP": "0.3"},
                         "--step-timeout", "20")
    assert outcome.code == 0, outcome.stderr
    assert outcome.record["status"] == "completed" and len(outcome.rows) == 1 + 201


def test_a_thread_left_running_by_an_fmu_does_not_keep_orchestrate(system: Path,
                                                                   tmp_path: Path) -> None:
    outcome = run_to_end(system, tmp_path, {"COHAZARD_THREAD": "1"})
    assert outcome.code == 0, outcome.stderr
    assert outcome.record["status"] == "completed" and len(outcome.rows) == 1 + 201
    assert outcome.leftovers == []


@pytest.mark.parametrize("value", ["-1", "-0.5"])
def test_step_timeout_must_be_a_number_of_seconds(system: Path, tmp_path: Path,
                                                  value: str) -> None:
    outcome = run_to_end(system, tmp_path, {}, f"--step-timeout={value}")
    assert outcome.code == 2
    assert outcome.stderr.strip() == (f"orchestrate: error: --step-timeout {float(value)!r} "
                                      "must be a number of seconds, at least 0 (0: no limit)")


def test_a_run_has_a_default_step_timeout_and_0_removes_it(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A hung FMU ends a run after DEFAULT_STEP_TIMEOUT even when nobody asked (a run that
    would otherwise never end); ``--step-timeout 0`` is no limit, a value is kept."""
    from orchestrator import cli, interrupts
    from orchestrator.interrupts import DEFAULT_STEP_TIMEOUT, step_timeout_argument

    assert DEFAULT_STEP_TIMEOUT == 600.0
    assert step_timeout_argument(None) == DEFAULT_STEP_TIMEOUT
    assert step_timeout_argument(0) is None and step_timeout_argument(0.0) is None
    assert step_timeout_argument(2) == 2.0 and step_timeout_argument(1e-3) == 1e-3
    seen: list[float | None] = []

    class Stop(Exception):
        pass

    def guarded(step_timeout: float | None) -> None:
        seen.append(step_timeout)
        raise Stop

    monkeypatch.setattr(interrupts, "guarded", guarded)
    for options, expected in (([], 600.0), (["--step-timeout", "0"], None),
                              (["--step-timeout", "2.5"], 2.5)):
        with pytest.raises(Stop):
            cli.main(["run", "x.ssp", "-o", "/nonexistent-dir-for-test/r.csv", *options])
        assert seen[-1] == expected
