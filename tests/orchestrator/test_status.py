"""FMI 2.0 status semantics, with the C test FMU CStatus (tests/support/cfmus/cstatus.c) that
returns exactly the status under test once the step ends at or after its ``at`` time.

CStatus outputs y = the time reached. With h = 0.1 s and at = 0.5 s the step from
0.4 s is the first that ends at ``at`` (0.5 >= 0.5), so the rows before it are
t = 0, 0.1, ..., 0.4 (5 rows) and, when the run goes on, every step from 0.4 s to the
stop time 1 s (6 steps) meets the status.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orchestrator.cli import main
from orchestrator.errors import SimulationError
from orchestrator.observers import Recorder
from orchestrator.run import run_ssp
from orchestrator.settings import RunSettings
from tests.support.cfmus import build_c_fmu, compiler
from tests.support.ssp_helpers import build_test_fmus, component, write_ssd

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(compiler() is None, reason="needs a C compiler on Linux")]

BEFORE = [0.0, 0.1, 0.2, 0.3, 0.4]  # the communication points before the step that meets `at`
ALL = [round(0.1 * k, 1) for k in range(11)]


@pytest.fixture(scope="module")
def system(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """CStatus ``c`` beside a CoRamp ``ramp`` (y = t), h = 0.1 s, stop 1 s."""
    folder = tmp_path_factory.mktemp("cstatus")
    (folder / "resources").mkdir()
    build_c_fmu(folder / "resources")
    build_test_fmus(folder / "resources")
    return write_ssd(folder, [component("ramp", "CoRamp"), component("c", "CStatus")], [],
                     stop_time=1.0, step_size=0.1)


def run(system: Path, mode: int, *extra: tuple[str, str], strict: bool = False
        ) -> tuple[Recorder, object]:
    recorder = Recorder()
    overrides = (("c.mode", str(mode)), ("c.at", "0.5"), *extra)
    summary = run_ssp(system, RunSettings(overrides=overrides, strict=strict), [recorder])
    return recorder, summary


def times(recorder: Recorder) -> list[float]:
    return [round(row[0], 9) for row in recorder.rows]


def test_a_component_asking_to_terminate_ends_the_run_successfully(system: Path) -> None:
    recorder, summary = run(system, 1)
    assert summary.status == "terminated"
    assert (summary.terminated_by, summary.terminated_at) == ("c", 0.5)
    assert summary.error is None and summary.verdict == "passed"
    assert summary.verdict_reasons == ["terminated by c at t = 0.5 s"]
    # every row before the step is kept, both components; then one at c's last
    # successful time, as fmpy records a single FMU's end: c's own output read there,
    # the ramp's held at its value of the last communication point
    assert times(recorder) == [*BEFORE, 0.5]
    ramp, c = recorder.columns.index("ramp.y"), recorder.columns.index("c.y")
    reached = [0.0, 0.1, 0.2, 0.2 + 0.1, 0.4]  # each FMU adds h to its start time
    assert [(row[ramp], row[c]) for row in recorder.rows] == [
        *[(t, t) for t in reached], (0.4, 0.5)]
    assert summary.end_time == 0.5 and summary.steps == 4


def test_the_last_successful_time_is_the_fmus_own(system: Path) -> None:
    recorder, summary = run(system, 1, ("c.last", "0.45"))
    assert (summary.status, summary.terminated_at) == ("terminated", 0.45)
    assert times(recorder) == [*BEFORE, 0.45] and recorder.rows[-1][
        recorder.columns.index("c.y")] == 0.45
    # a last successful time at the last communication point adds no row
    recorder, summary = run(system, 1, ("c.last", "0.4"))
    assert times(recorder) == BEFORE and summary.end_time == 0.4


def test_termination_on_the_command_line_exits_0_and_records_it(system: Path,
                                                                tmp_path: Path) -> None:
    out = tmp_path / "out.csv"
    code = main([str(system), "-q", "-o", str(out), "--set", "c.mode=1", "--set", "c.at=0.5"])
    assert code == 0
    record = json.loads(out.with_suffix(".run.json").read_text())
    assert record["status"] == "terminated" and record["verdict"] == "passed"
    assert (record["terminated_by"], record["terminated_at"]) == ("c", 0.5)
    assert record["end_time"] == 0.5 and record["error"] is None
    lines = out.read_text().splitlines()
    assert len(lines) == 1 + len(BEFORE) + 1 and lines[-1].startswith("0.5,")


def test_a_discard_without_termination_fails_with_the_rows_kept(system: Path,
                                                                tmp_path: Path) -> None:
    recorder = Recorder()
    settings_ = RunSettings(overrides=(("c.mode", "2"), ("c.at", "0.5")))
    with pytest.raises(SimulationError) as caught:
        run_ssp(system, settings_, [recorder])
    assert caught.value.component == "c" and caught.value.time == 0.4
    assert "returned discard without fmi2Terminated" in str(caught.value)
    assert "last successful time 0.4 s" in str(caught.value)
    assert times(recorder) == BEFORE
    out = tmp_path / "out.csv"
    assert main([str(system), "-q", "-o", str(out), "--set", "c.mode=2",
                 "--set", "c.at=0.5"]) == 1
    record = json.loads(out.with_suffix(".run.json").read_text())
    assert record["status"] == "failed" and record["terminated_by"] is None


def test_a_warning_status_without_a_message_is_counted_once_per_call(system: Path) -> None:
    recorder, summary = run(system, 3)
    assert summary.status == "completed" and times(recorder) == ALL
    entries = summary.warnings["c"]
    assert [e.time for e in entries] == [0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    assert {e.message for e in entries} == {"fmi2DoStep returned fmi2Warning"}
    assert summary.warning_count == 6 and summary.verdict == "warnings"


def test_a_warning_status_with_its_own_message_is_not_counted_twice(system: Path) -> None:
    _, summary = run(system, 9)
    assert summary.warning_count == 6
    assert {e.message for e in summary.warnings["c"]} == {"CStatus: step past at"}


def test_a_warning_status_fails_the_verdict_in_strict_mode(system: Path) -> None:
    recorder, summary = run(system, 3, strict=True)
    assert summary.verdict == "failed" and times(recorder) == ALL


def test_a_pending_step_is_waited_for_and_then_used(system: Path) -> None:
    recorder, summary = run(system, 4, ("c.polls", "3"))
    assert summary.status == "completed" and summary.warning_count == 0
    assert times(recorder) == ALL
    c = recorder.columns.index("c.y")
    assert [round(row[c], 9) for row in recorder.rows] == ALL  # y = t after every step


def test_a_pending_step_that_ends_in_discard_fails(system: Path) -> None:
    with pytest.raises(SimulationError, match="returned discard without fmi2Terminated"):
        run(system, 5, ("c.polls", "2"))


@settings(max_examples=8, deadline=None)
@given(at=st.integers(min_value=1, max_value=9), step=st.sampled_from([0.1, 0.2, 0.25]))
def test_termination_keeps_exactly_the_points_before_the_terminating_step(
        system: Path, at: int, step: float) -> None:
    at_time = at / 10
    recorder = Recorder()
    overrides = (("c.mode", "1"), ("c.at", repr(at_time)))
    summary = run_ssp(system, RunSettings(step_size=step, overrides=overrides), [recorder])
    points = [round(k * step, 9) for k in range(int(round(1 / step)) + 1)]
    expected = [t for t in points if round(t + step, 9) < at_time - 1e-12]
    expected = points[:len(expected) + 1]  # the terminating step starts at the last one
    assert times(recorder) == [*expected, at_time]  # and a row at its last successful time
    assert summary.status == "terminated" and summary.terminated_at == at_time


def test_a_termination_at_the_stop_time_gets_its_row(system: Path) -> None:
    """c ends the run in the step that reaches the stop time: its row at 1 s is kept."""
    recorder, summary = run(system, 1, ("c.at", "1.0"))
    assert summary.status == "terminated" and summary.terminated_at == 1.0
    assert times(recorder) == ALL and summary.end_time == 1.0


def test_a_termination_without_observers_records_nothing_and_ends_well(system: Path) -> None:
    summary = run_ssp(system, RunSettings(overrides=(("c.mode", "1"), ("c.at", "0.5"))), [])
    assert (summary.status, summary.terminated_at, summary.end_time) == ("terminated", 0.5,
                                                                          0.4)
