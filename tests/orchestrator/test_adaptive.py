"""Error-controlled variable step with rollback (orchestrator.adaptive, ``--tolerance``).

In-process fakes (tests/support/fakes.py, given a state to save and restore) for the exact
answers; the test FMUs (real fmi2GetFMUstate/SetFMUstate) for the command line, the
refusal and the bit-identical replay.

Closed forms used (explicit-Euler integrator ``x' = u``, zero-order hold of ``u``):
* loop ``u = k x`` (Gauss-Seidel or Jacobi, the gain settles): one step of H gives
  ``(1 + kH) x``, two of H/2 give ``(1 + kH/2)² x``: the difference is ``k²H²x/4``;
* chain ``u = 2 t`` (Gauss-Seidel): one step adds ``2tH + 2H²``, two halves
  ``2tH + 3H²/2``: the difference is ``H²/2``, and it is the exact local error of the
  two halves (the exact increment is ``2tH + H²``).
"""

from __future__ import annotations

import copy
import json
import math
import shutil
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from orchestrator.adaptive import (
    MAX_GROWTH,
    MIN_TOLERANCE,
    ErrorControlled,
    StepLimits,
    check_tolerance,
    require_rollback,
    step_limits,
)
from orchestrator.cli import main
from orchestrator.errors import SimulationError, UsageError
from orchestrator.master import Master, to_seconds, to_ticks
from orchestrator.observers import Recorder
from orchestrator.policies import POLICIES
from orchestrator.run import run_ssp
from orchestrator.settings import RunSettings
from orchestrator.system import Connection
from tests.support.fakes import (
    EventSource,
    FakeSlave,
    Feedthrough,
    Integrator,
    LogObserver,
    Warner,
    build_system,
    connect,
)

ALGORITHMS = sorted(POLICIES)


class Stateful:
    """Gives a fake what fmi2Get/SetFMUstate give an FMU: a deep copy of its model
    state; not the master's buffers, the adapter's clock ``time`` and warning log (the
    master saves those itself, as for an FmuSlave), nor the call logs."""

    KEEP = ("calls", "steps", "seen", "log", "read", "write", "seconds", "time")

    def get_state(self) -> dict[str, Any]:
        return copy.deepcopy({k: v for k, v in vars(self).items() if k not in self.KEEP})

    def set_state(self, state: dict[str, Any]) -> None:
        vars(self).update(copy.deepcopy(state))

    def free_state(self, state: dict[str, Any]) -> None:
        pass


class SIntegrator(Stateful, Integrator):
    pass


class SFeedthrough(Stateful, Feedthrough):
    pass


class SEventSource(Stateful, EventSource):
    pass


class SWarner(Stateful, Warner):
    pass


class SRamp(Stateful, FakeSlave):
    """``y`` = its own clock [s]."""

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, (), ("y",), **kwargs)

    def compute(self) -> None:
        self.out["y"] = self.time


def loop(k: float = -1.0, x0: float = 1.0) -> tuple[list[FakeSlave], list[Connection]]:
    """x' = k x: integrator i -> gain f (y = k u) -> back to i."""
    return ([SIntegrator("i", x0=x0), SFeedthrough("f", gain=k)],
            [connect("i.x", "f.u"), connect("f.y", "i.u")])


def adaptive_run(slaves: Sequence[FakeSlave], connections: Sequence[Connection], *,
                 tolerance: float, initial: float = 0.01, minimum: float = 1e-6,
                 maximum: float = 0.2, stop: float = 2.0, algorithm: str = "gauss-seidel",
                 events: Sequence[float] = (), policy_class: type = ErrorControlled,
                 ) -> tuple[ErrorControlled, LogObserver, Any]:
    system = build_system(slaves, connections)
    policy = policy_class(POLICIES[algorithm](), tolerance,
                          StepLimits(initial, minimum, maximum))
    log = LogObserver()
    master = Master(system, {s.name: s for s in slaves}, system.columns(), policy,
                    start_time=0.0, stop_time=stop, step_size=initial,
                    step_size_origin="test", event_times=list(events), observers=[log])
    return policy, log, master.run


def accepted(policy: ErrorControlled) -> list[Any]:
    return [a for a in policy.history if a.outcome == "accepted"]


# == the estimate: exact closed forms ============================================================

@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize(("k", "h"), [(-1.0, 0.01), (-3.0, 0.05), (2.0, 0.02)])
def test_estimate_of_the_loop_equals_its_closed_form(algorithm: str, k: float,
                                                     h: float) -> None:
    tol = 1e-4
    policy, _, go = adaptive_run(*loop(k), tolerance=tol, initial=h, algorithm=algorithm)
    go()
    first = policy.history[0]
    assert (first.start, first.size) == (0, to_ticks(h))
    x_big, x_small = 1 + k * h, (1 + k * h / 2) ** 2
    d = x_small - x_big  # = k² h² / 4
    assert d == pytest.approx(k * k * h * h / 4, rel=1e-12)
    terms = [(d / (tol * (1 + max(abs(x_small), abs(x_big))))) ** 2,  # i.x
             (k * d / (tol * (1 + abs(k) * max(abs(x_small), abs(x_big))))) ** 2]  # f.y
    # measured relative difference 2e-16 (rounding of the fakes' sums); 1e-12 bound
    assert first.error == pytest.approx(math.sqrt(sum(terms) / 2), rel=1e-12)


def test_estimate_on_a_chain_end_is_the_exact_local_error() -> None:
    """ramp -> gain 2 -> integrator: the integrator feeds nothing, so its own output
    is compared (the connected signals ramp.y and f.y are exact in both runs)."""
    tol, h = 1e-3, 0.02
    slaves = [SRamp("r"), SFeedthrough("f", gain=2.0), SIntegrator("i")]
    policy, log, go = adaptive_run(slaves, [connect("r.y", "f.u"), connect("f.y", "i.u")],
                                   tolerance=tol, initial=h, stop=0.5)
    go()
    assert policy._names == [("r", "y"), ("f", "y"), ("i", "x")]
    first = policy.history[0]
    x_small, d = 1.5 * h * h, h * h / 2  # 2·0·h + 3h²/2, minus the single step's 2h²
    # measured relative difference 5e-16; ramp.y and f.y differ by at most an ulp
    assert first.error == pytest.approx(d / (tol * (1 + 2 * h * h)) / math.sqrt(3),
                                        rel=1e-9)
    # and d is the true local error: the kept x(h) = 3h²/2 against the exact h²
    assert log.column("i.x")[1] - log.times[1] ** 2 == pytest.approx(
        first.error * math.sqrt(3) * tol * (1 + 2 * h * h), rel=1e-9)
    assert x_small == pytest.approx(log.column("i.x")[1], rel=1e-12)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_global_error_is_bounded_by_the_tolerance_and_falls_with_it(algorithm: str) -> None:
    """x' = -x, x(0) = 1: every accepted step has |x_small - x_big| <= 2·TOL (both
    weights are TOL·(1 + |x|) <= 2·TOL), which bounds the local error of the kept
    result (e^-H - (1 - H/2)² <= H²/4 = the difference); the propagation factor
    (1 - H/2)² <= 1 makes the global error at most their sum, 2·TOL·steps."""
    errors = []
    for tol in (1e-2, 1e-3, 1e-4, 1e-5):
        policy, log, go = adaptive_run(*loop(-1.0), tolerance=tol, algorithm=algorithm)
        go()
        n = len(accepted(policy))
        error = max(abs(x - math.exp(-t)) for t, x in zip(log.times, log.column("i.x"),
                                                            strict=True))
        assert error <= 2 * tol * n
        errors.append(error)
    # measured (both algorithms): 1.7e-2, 8.2e-3, 2.7e-3, 8.7e-4 (0.06-0.24 of the bound):
    # ~ sqrt(TOL) once the maximum step no longer limits, as for error-per-step control
    assert errors == sorted(errors, reverse=True)
    assert errors[-1] < errors[0] / 10


def test_controller_grows_by_at_most_the_limit_and_respects_max_step() -> None:
    policy, log, go = adaptive_run(*loop(-1.0), tolerance=1e-2, initial=1e-3, maximum=0.1)
    go()
    sizes = [a.size for a in accepted(policy)]
    assert all(b <= round(a * MAX_GROWTH) for a, b in zip(sizes, sizes[1:]))
    assert max(sizes) == to_ticks(0.1)
    assert log.summary is not None and log.summary.adaptive["max_step"] == 0.1


# == rollback: a rejected step leaves no trace ===================================================

class ForcedRejections(ErrorControlled):
    """Rejects the attempts whose index is in REJECT (an injected estimate of 4)."""

    REJECT = frozenset({0, 1, 5, 9, 10})

    def error_norm(self, small: list[float], big: list[float]) -> float:
        real = super().error_norm(small, big)
        return 4.0 if len(self.history) in self.REJECT else real


class Replay:
    """Takes exactly the given communication points [ticks] (a fixed sequence through
    the same mechanism and the same base policy)."""

    uses_grid = False

    def __init__(self, base: Any, points: Sequence[int]) -> None:
        self.base, self.name, self.points = base, base.name, list(points)

    def step(self, master: Master, t: float, h: float) -> None:
        self.base.step(master, t, h)

    def advance(self, master: Master, now: int, limit: int) -> int:
        nxt = self.points.pop(0)
        assert now < nxt <= limit
        self.base.step(master, to_seconds(now), to_seconds(nxt - now))
        return nxt


def warned_loop() -> tuple[list[FakeSlave], list[Connection]]:
    slaves, connections = loop(-2.0)
    return [*slaves, SWarner("w", times=[0.0, 0.25])], connections


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_rejected_steps_leave_no_trace(algorithm: str) -> None:
    policy, log, go = adaptive_run(*warned_loop(), tolerance=1e-3, algorithm=algorithm,
                                   events=[0.25], stop=1.0, policy_class=ForcedRejections)
    summary = go()
    assert summary.adaptive["rejected"] >= len(ForcedRejections.REJECT)
    # The accepted attempts, each taken as its two half steps, replayed directly.
    points = [p for a in accepted(policy) for p in (a.start + a.size // 2, a.start + a.size)]
    slaves, connections = warned_loop()
    system = build_system(slaves, connections)
    replay_log = LogObserver()
    Master(system, {s.name: s for s in slaves}, system.columns(),
           Replay(POLICIES[algorithm](), points), 0.0, 1.0, 0.01, "test", [0.25],
           [replay_log]).run()
    ends = {to_ticks(t) for t in log.times}
    kept = [row for row in replay_log.rows if to_ticks(row[0]) in ends]
    assert kept == log.rows  # bit-identical values at every accepted point
    # Warnings of the undone attempts are gone: one per warning time, as in the replay.
    assert [e.time for e in summary.warnings["w"]] == [0.0, 0.25]
    assert replay_log.summary is not None
    assert replay_log.summary.warnings == summary.warnings


def test_observers_see_only_accepted_rows() -> None:
    policy, log, go = adaptive_run(*loop(-1.0), tolerance=1e-4,
                                   policy_class=ForcedRejections)
    go()
    ends = [0] + [a.start + a.size for a in accepted(policy)]
    assert [to_ticks(t) for t in log.times] == ends
    assert [c[0] for c in log.calls] == ["start"] + ["record"] * len(ends) + ["finish"]
    rejected = {a.start + a.size for a in policy.history if a.outcome == "rejected"}
    assert rejected and not rejected & set(ends)  # no rejected attempt's end was recorded


# == events and the stop time ====================================================================

def test_events_and_the_stop_time_are_landed_on_exactly() -> None:
    # The source announces 1.234 s only 0.05 s ahead: with steps near the 0.2 s maximum
    # it is first seen at the midpoint of an attempt that would cross it.
    slaves, connections = loop(-1.0)
    source = SEventSource("src", [1.234], lookahead=0.05)
    stop = 1.9999999997
    policy, log, go = adaptive_run([*slaves, source], connections, tolerance=1e-2,
                                   events=[0.3, 0.700000001], stop=stop)
    summary = go()
    points = [to_ticks(t) for t in log.times]
    for event in (0.3, 0.700000001, 1.234):
        assert to_ticks(event) in points
    assert points[-1] == to_ticks(stop) and summary.end_time == to_seconds(to_ticks(stop))
    assert summary.event_times == [0.3, 0.700000001, 1.234]
    assert summary.adaptive["event_retries"] >= 1
    assert points == sorted(set(points))


def test_step_choice_avoids_a_sliver_before_the_limit() -> None:
    policy = ErrorControlled(POLICIES["jacobi"](), 1e-3, StepLimits(1e-7, 1e-8, 1.0))
    assert (policy.proposal, policy.min_ticks) == (100, 10)
    assert policy._size(250) == (100, False)
    assert policy._size(200) == (100, False)
    assert policy._size(150) == (75, True)  # not 100 + a 50-tick sliver
    assert policy._size(151) == (76, True)
    assert policy._size(100) == (100, True)
    assert policy._size(7) == (7, True)
    policy.proposal = 10
    assert policy._size(15) == (10, True)  # half would be below the minimum step


def test_one_tick_steps_are_taken_without_an_estimate() -> None:
    slaves, connections = loop(-1.0)
    policy, log, go = adaptive_run(slaves, connections, tolerance=1e-3,
                                   events=[0.5 - 1e-9, 0.5], stop=1.0)
    go()
    assert any(a.size == 1 and a.outcome == "accepted" for a in policy.history)
    assert to_ticks(0.5 - 1e-9) in [to_ticks(t) for t in log.times]


# == failure at the minimum step, limits and refusals ============================================

class RejectFromThird(ErrorControlled):
    def error_norm(self, small: list[float], big: list[float]) -> float:
        return 5.0 if len(self.history) >= 3 else 0.5


def test_failure_at_the_minimum_step_keeps_the_rows() -> None:
    policy, log, go = adaptive_run(*loop(-1.0), tolerance=1e-3, initial=0.01,
                                   minimum=0.001, policy_class=RejectFromThird)
    with pytest.raises(SimulationError, match=r"minimum step 0\.001 s") as caught:
        go()
    assert caught.value.component in ("i", "f")
    assert log.calls[-1] == ("fail",)
    assert len(log.rows) == 4  # t = 0 and the three accepted steps
    assert log.summary is not None and log.summary.status == "failed"
    assert log.summary.adaptive["accepted"] == 3
    assert policy.history[-1].size == to_ticks(0.001)


def test_step_limits_defaults_and_refusals() -> None:
    assert step_limits(0.01, 0.0, 15.0) == StepLimits(0.01, 1e-5, 1.5)
    assert step_limits(5.0, 0.0, 15.0).initial == 1.5  # clamped when not given
    with pytest.raises(UsageError, match="--min-step 0.5 s is larger than --max-step"):
        step_limits(0.01, 0.0, 1.0, min_step=0.5, max_step=0.1)
    with pytest.raises(UsageError, match="--step-size 5.0 s"):
        step_limits(5.0, 0.0, 15.0, initial_given=True)
    with pytest.raises(UsageError, match="--max-step -1"):
        step_limits(0.01, 0.0, 1.0, max_step=-1.0)


def test_refused_without_state_functions_in_process() -> None:
    slaves, connections = loop(-1.0)
    system = build_system(slaves, connections)  # fakes' model descriptions: no coSimulation
    with pytest.raises(UsageError, match=r"--tolerance: component 'i' \(i.fmu\) cannot "
                                         "save and restore its state"):
        require_rollback(system)


# == the test FMUs through run.run_ssp and the command line =====================================

@pytest.fixture(scope="module")
def chain(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """ramp -> gain (k = 2) -> integrator as an SSP folder of the test FMUs."""
    from tests.support.ssp_helpers import (
        build_test_fmus,
        component,
        connection,
        inline_parameters,
        write_ssd,
    )

    folder = tmp_path_factory.mktemp("adaptive") / "sys"
    (folder / "resources").mkdir(parents=True)
    for path in build_test_fmus(folder / "resources").values():
        assert path.parent == folder / "resources"
    write_ssd(folder, [component("ramp", "CoRamp"),
                       component("gain", "CoGain", bindings=inline_parameters({"k": 2.0})),
                       component("integrator", "CoIntegrator")],
              [connection("ramp.y", "gain.u"), connection("gain.y", "integrator.u")],
              stop_time=1.0)
    return folder


def without_state(folder: Path, tmp_path: Path) -> Path:
    """A copy of ``folder`` whose CoGain declares canGetAndSetFMUstate="false"."""
    copy_dir = tmp_path / "nostate"
    shutil.copytree(folder, copy_dir)
    fmu = copy_dir / "resources" / "CoGain.fmu"
    with zipfile.ZipFile(fmu) as z:
        members = {name: z.read(name) for name in z.namelist()}
    text = members["modelDescription.xml"].decode()
    assert 'canGetAndSetFMUstate="true"' in text
    members["modelDescription.xml"] = text.replace('canGetAndSetFMUstate="true"',
                                                   'canGetAndSetFMUstate="false"').encode()
    with zipfile.ZipFile(fmu, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return copy_dir


@pytest.mark.integration
def test_cli_refuses_an_fmu_that_cannot_save_its_state(chain: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    folder = without_state(chain, tmp_path)
    code = main([str(folder), "--tolerance", "1e-4", "-q", "-o", str(tmp_path / "r.csv")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.count("\n") == 0 and "component 'gain' (CoGain.fmu)" in err
    assert "canGetAndSetFMUstate" in err
    # the same system runs with a fixed step
    assert main([str(folder), "-q", "-o", str(tmp_path / "r.csv")]) == 0


@pytest.mark.integration
@pytest.mark.parametrize(("args", "message"), [
    (["--min-step", "1e-3"], "--min-step applies only with --tolerance"),
    (["--tolerance", "0"], "--tolerance 0.0 must be a number between 0 and 1"),
    (["--tolerance", "1.5"], "--tolerance 1.5 must be a number between 0 and 1"),
    (["--tolerance", "1e-300"], "--tolerance 1e-300 is below 1e-12: the two estimates"),
    (["--tolerance", "1e-300", "--isolate"], "--tolerance 1e-300 is below 1e-12"),
    (["--tolerance", "9.9e-13"], "--tolerance 9.9e-13 is below 1e-12"),
    (["--tolerance", "1e-3", "--min-step", "0.1", "--max-step", "0.01"],
     "--min-step 0.1 s is larger than --max-step 0.01 s"),
    (["--tolerance", "1e-3", "--step-size", "0.5"], "--step-size 0.5 s (the initial step"),
])
def test_cli_usage_errors(chain: Path, tmp_path: Path, capsys: pytest.CaptureFixture,
                          args: list[str], message: str) -> None:
    code = main([str(chain), *args, "-q", "-o", str(tmp_path / "r.csv")])
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1


@pytest.mark.integration
def test_cli_records_and_prints_the_stepping(chain: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "r.csv"
    assert main([str(chain), "--tolerance", "1e-4", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    record = json.loads(out.with_suffix(".run.json").read_text())
    stats = record["adaptive"]
    assert record["tolerance"] == 1e-4 == stats["tolerance"]
    rows = out.read_text().splitlines()
    assert stats["accepted"] == len(rows) - 2 == record["steps"]  # header and t = 0
    assert (stats["min_step_limit"], stats["max_step_limit"]) == (1e-6, 0.1)
    assert stats["min_step"] <= stats["max_step"] <= 0.1
    assert (f"error control: tolerance 0.0001, {stats['accepted']} steps accepted, "
            f"{stats['rejected']} rejected") in printed
    assert float(rows[-1].split(",")[0]) == 1.0


@pytest.mark.integration
def test_cli_fails_at_the_minimum_step_with_rows_kept(chain: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "r.csv"
    code = main([str(chain), "--tolerance", "1e-9", "--step-size", "0.01", "--min-step",
                 "0.01", "-q", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 1
    assert "component 'integrator' failed at t = 0 s: coupling error estimate" in err
    assert "at the minimum step 0.01 s (largest on output 'x')" in err
    assert len(out.read_text().splitlines()) == 2  # header and the row at t = 0
    assert json.loads(out.with_suffix(".run.json").read_text())["status"] == "failed"


@pytest.mark.integration
def test_real_fmu_rollback_is_bit_identical_to_a_replay(chain: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """Real FMU states: the adaptive run with injected rejections equals a fixed-grid
    run whose communication points are the accepted half steps."""
    attempts: list[ErrorControlled] = []
    original = ErrorControlled.error_norm

    def norm(self: ErrorControlled, small: list[float], big: list[float]) -> float:
        if not attempts:
            attempts.append(self)
        real = original(self, small, big)
        return 3.0 if len(self.history) % 4 == 1 else real

    monkeypatch.setattr(ErrorControlled, "error_norm", norm)
    adaptive = Recorder()
    summary = run_ssp(chain, RunSettings(tolerance=1e-4, step_size=0.01), [adaptive])
    assert summary.adaptive["rejected"] > 3
    policy = attempts[0]
    points = [to_seconds(p) for a in accepted(policy)
              for p in (a.start + a.size // 2, a.start + a.size)]
    fixed = Recorder()
    run_ssp(chain, RunSettings(step_size=10.0, event_times=tuple(points[:-1])), [fixed])
    table, replay = adaptive.array(), fixed.array()
    kept = replay[np.isin(replay["time"], table["time"])]
    assert len(kept) == len(table)
    for name in table.dtype.names:
        assert np.array_equal(kept[name], table[name]), name


@pytest.mark.integration
def test_api_tolerance_matches_the_command_line(chain: Path, tmp_path: Path) -> None:
    from orchestrator import api

    result = api.simulate(chain, tolerance=1e-4, max_step=0.05)
    stats = result.record["adaptive"]
    assert stats == result.summary.adaptive
    assert stats["max_step_limit"] == 0.05 and stats["max_step"] <= 0.05
    assert stats["accepted"] == len(result.time) - 1 and result.time[-1] == 1.0
    out = tmp_path / "cli.csv"
    assert main([str(chain), "--tolerance", "1e-4", "--max-step", "0.05", "-q",
                 "-o", str(out)]) == 0
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.array_equal(rows[:, 0], result.time)  # the same steps, deterministic
    with pytest.raises(UsageError, match="tolerance: 'x' is not a number"):
        api.simulate(chain, tolerance="x")  # type: ignore[arg-type]


class Injected(ErrorControlled):
    """Every estimate is VALUE (in units of the tolerance)."""

    VALUE = 1.0

    def error_norm(self, small: list[float], big: list[float]) -> float:
        return self.VALUE


def test_an_estimate_equal_to_the_tolerance_is_accepted() -> None:
    policy, log, go = adaptive_run(*loop(-1.0), tolerance=1e-3, initial=0.1, stop=0.4,
                                   policy_class=Injected)
    go()
    assert [a.outcome for a in policy.history] == ["accepted"] * len(policy.history)
    # 0.9 · 1^(-1/2): each step 0.9 times the last, the remainder split in two at the end
    assert [a.size for a in policy.history[:3]] == [100_000_000, 90_000_000, 81_000_000]


def test_a_rejection_shrinks_even_a_two_tick_step() -> None:
    """err just above 1 gives a factor 0.85: round(2 · 0.85) is 2 again, yet the retry
    must be shorter (1 tick, taken unestimated), or the step would repeat for ever."""

    class JustAbove(Injected):
        VALUE = 1.12

    policy, log, go = adaptive_run(*loop(-1.0), tolerance=1e-3, initial=2e-9,
                                   minimum=1e-9, stop=3e-9, policy_class=JustAbove)
    go()
    assert [(a.size, a.outcome) for a in policy.history][:2] == [(2, "rejected"),
                                                                 (1, "accepted")]
    assert [to_ticks(t) for t in log.times] == [0, 1, 2, 3]


def test_no_growth_right_after_a_rejection() -> None:
    policy, _, go = adaptive_run(*loop(-1.0), tolerance=1e-2, initial=0.01,
                                 policy_class=ForcedRejections)
    go()
    history = policy.history
    checked = 0
    for before, now, after in zip(history, history[1:], history[2:]):
        if before.outcome == "rejected" and now.outcome == "accepted":
            assert after.size <= now.size  # the error was small, yet no growth
            checked += 1
    assert checked >= 3


def test_the_smallest_tolerance_is_accepted_and_the_estimate_never_raises() -> None:
    """The estimate is relative, so above MIN_TOLERANCE it stays below 2/TOL; a scale
    that underflows to zero (a tiny declared nominal at a zero value) makes any
    difference infinite (a rejection) and no difference zero, never an exception."""
    assert check_tolerance(MIN_TOLERANCE) == 1e-12
    policy, _, _ = adaptive_run(*loop(-1.0), tolerance=MIN_TOLERANCE)
    policy._nominal_list = [1.0, 1e-320]
    assert policy.error_norm([0.0, 1e-320], [0.0, 0.0]) == math.inf
    assert policy.error_norm([0.0, -1e-320], [0.0, 0.0]) == math.inf
    assert policy.error_norm([1.0, 0.0], [1.0, 0.0]) == 0.0
    assert policy.error_norm([1e300, 0.0], [-1e300, 0.0]) == pytest.approx(
        math.sqrt((2e300 / (1e-12 * (1.0 + 1e300))) ** 2 / 2), rel=1e-12)
    # a difference of TOL times (nominal + the larger magnitude) is 1 in its units
    step = 2.0**-39  # 1.8e-12, exact in 1 + step
    assert policy.error_norm([1.0 + step, 0.0], [1.0, 0.0]) == pytest.approx(
        step / (1e-12 * (2.0 + step)) / math.sqrt(2), rel=1e-12)


# == Exact answers: the estimate of a one-tick step, the bounds of the step limits ================
# Error control (orchestrator.adaptive): exact answers for what the mutation sample
# found untested — the estimate recorded for an unestimated one-tick step and the
# bounds of the step limits, with the fakes and helpers above.


def test_a_one_tick_step_is_recorded_with_a_zero_estimate() -> None:
    class Above(Injected):
        VALUE = 1.12  # rejects the 2-tick step; the 1-tick retry is not estimated

    policy, log, go = adaptive_run(*loop(-1.0), tolerance=1e-3, initial=2e-9,
                                   minimum=1e-9, stop=3e-9, policy_class=Above)
    go()
    first, second = policy.history[:2]
    assert (first.size, first.error, first.outcome) == (2, 1.12, "rejected")
    assert (second.start, second.size, second.outcome) == (0, 1, "accepted")
    assert second.error == 0.0 and isinstance(second.error, float)


@pytest.mark.parametrize("initial", [1e-3, 0.5])
def test_an_initial_step_on_either_limit_is_within_them(initial: float) -> None:
    assert step_limits(initial, 0.0, 5.0, min_step=1e-3, max_step=0.5,
                       initial_given=True) == StepLimits(initial, 1e-3, 0.5)


@pytest.mark.parametrize("initial", [0.999e-3, 0.5000001])
def test_an_initial_step_just_outside_the_limits_is_refused(initial: float) -> None:
    with pytest.raises(UsageError, match=r"must lie within the step limits \[0\.001, 0\.5\] s"):
        step_limits(initial, 0.0, 5.0, min_step=1e-3, max_step=0.5, initial_given=True)


# == The estimate sees a component's state even when its connected outputs are exact ==============
# The ``--tolerance`` estimate sees a component's state even when its connected
# outputs are exact.
#
# On arm2 the body's connected outputs (the gravity loads and their derivatives) depend
# only on the joint pose it is given, which the drives follow exactly whatever the step;
# its roll and inclinometer state (``phi``, ``phi_dot``, ``tilt``) is connected to
# nothing. When only the connected outputs of a component with some connected output were
# compared, two half steps agreed with one step there to 1e-5 relative while the body's
# tilt differed by 0.446 deg (step 10.0 -> 11.5 s of ``--tolerance 1e-5``), so every
# tolerance accepted the largest step and ended 3-4e-2 deg off the reference.
#
# The fake below is that structure reduced to its closed form: ramp ``r.y = t`` ->
# integrator ``i`` (``x' = u``, explicit Euler with ``u`` held; a feedthrough output
# ``echo = u``) -> gain ``f`` (``y = u``). Gauss-Seidel: ``i`` holds ``u = t + H`` over the
# step, so one step adds ``tH + H²`` to ``x``, two halves ``tH + 3H²/4``; the difference
# ``H²/4`` is also the exact local error of the two halves (exact increment ``tH + H²/2``).
# ``r.y``, ``i.echo`` and ``f.y`` are exact in both runs.


class SEchoIntegrator(Stateful, FakeSlave):
    """``x' = u`` (explicit Euler, ``u`` held), ``x`` connected to nothing; ``echo = u``
    (direct feedthrough)."""

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, ("u",), ("x", "echo"), feedthrough={"echo": ["u"]}, **kwargs)

    def advance(self, t: float, h: float) -> None:
        self.out["x"] += h * self.inputs["u"]

    def compute(self) -> None:
        self.out["echo"] = self.inputs["u"]


def echo_chain() -> tuple[list[FakeSlave], list[Any]]:
    return ([SRamp("r"), SEchoIntegrator("i"), SFeedthrough("f")],
            [connect("r.y", "i.u"), connect("i.echo", "f.u")])


def test_unconnected_state_output_of_a_connected_component_is_compared() -> None:
    tol, h = 1e-3, 0.02
    policy, _, go = adaptive_run(*echo_chain(), tolerance=tol, initial=h, stop=0.5)
    go()
    assert policy._names == [("r", "y"), ("i", "x"), ("i", "echo"), ("f", "y")]
    first = policy.history[0]
    x_big, d = h * h, h * h / 4  # one step: 0·h + h²; two halves: 3h²/4
    # Without i.x in the estimate it was 0 to rounding (r.y, i.echo, f.y are exact).
    # measured relative difference 2e-16; the other three signals differ by an ulp at most
    assert first.error == pytest.approx(d / (tol * (1 + x_big)) / math.sqrt(4), rel=1e-9)


def test_state_error_bounds_the_step_on_that_chain() -> None:
    """x(t) = t²/2 exactly. ``u`` does not depend on ``x``, so the kept result's error
    is the sum of the local errors H²/4 of the accepted steps, and each of them passed
    H²/4 <= 2·TOL·(1 + |x|) (the RMS over four signals, three exact; |x| <= 1/2)."""
    tol, stop = 1e-4, 1.0
    policy, log, go = adaptive_run(*echo_chain(), tolerance=tol, initial=0.01,
                                   maximum=0.2, stop=stop)
    go()
    sizes = [to_seconds(a.size) for a in accepted(policy)]
    # H <= sqrt(12·TOL) = 0.0346 s (measured largest 0.0305 s, 38 steps); with i.x left
    # out of the estimate every step grew to the 0.2-s limit (8 steps).
    assert max(sizes) <= math.sqrt(12 * tol)
    error = log.column("i.x")[-1] - stop * stop / 2
    # measured 6.69e-3 = the sum, to a relative 1e-15 (rounding of the ramp's clock)
    assert error == pytest.approx(sum(size * size / 4 for size in sizes), rel=1e-9)
