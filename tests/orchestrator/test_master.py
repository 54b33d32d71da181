"""The master's contract on in-process fake slaves (tests/support/fakes.py), no FMUs involved.

In the style of libcosim's tests: time ticks and communication points, events,
coupling delays of Gauss–Seidel and Jacobi, the settle pass, the observer protocol,
failures, the exchange's linear transformation and the 1 ns time resolution; then
what the master states about a run: non-finite outputs, FMU warnings and the verdict,
summary values reduced over the run.
"""

from __future__ import annotations

import datetime
import math
import re
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import SimpleNamespace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orchestrator import interrupts
from orchestrator.diagnostics import LogEntry, SummaryValue, WarningLog
from orchestrator.errors import Interrupted, NonFiniteError, SimulationError, UsageError
from orchestrator.master import (
    TICKS_PER_SECOND,
    ColumnInfo,
    Exchange,
    Master,
    RunInfo,
    RunSummary,
    column_info,
    run_verdict,
    to_seconds,
    to_ticks,
    utc_now,
)
from orchestrator.policies import POLICIES, GaussSeidel, Jacobi
from orchestrator.system import EVENT_OUTPUT, Connection
from tests.support.fakes import (
    Constant,
    Counter,
    Delay,
    EventSource,
    Failing,
    FakeSlave,
    Feedthrough,
    Integrator,
    LogObserver,
    Scripted,
    TimeRecorder,
    Warner,
    build_system,
    connect,
)

ALGORITHMS = sorted(POLICIES)  # ["gauss-seidel", "jacobi"]


def make_master(slaves: Sequence[FakeSlave], connections: Sequence[Connection] = (), *,
                algorithm: str = "gauss-seidel", start: float = 0.0, stop: float = 1.0,
                step: float = 0.1, events: Sequence[float] = (),
                columns: Sequence[tuple[str, str]] | None = None,
                order: Sequence[str] | None = None, settle_order: Sequence[str] | None = None,
                observers: Sequence[object] = (), strict: bool = False,
                values: Sequence[SummaryValue] = ()) -> tuple[Master, LogObserver]:
    system = build_system(slaves, connections, order=order, settle_order=settle_order)
    log = LogObserver()
    master = Master(system, {s.name: s for s in slaves},
                    system.columns() if columns is None else list(columns),
                    POLICIES[algorithm](), start_time=start, stop_time=stop, step_size=step,
                    step_size_origin="test", event_times=list(events),
                    observers=[log, *observers], summary_values=values, strict=strict)
    return master, log


def run(slaves: Sequence[FakeSlave], connections: Sequence[Connection] = (),
        prepare: Callable[[], None] | None = None, **kwargs):
    master, log = make_master(slaves, connections, **kwargs)
    summary = master.run(prepare)
    return log, summary


def points_of(recorder: FakeSlave, start: float) -> list[int]:
    """Communication points [ticks] as the recorder's doStep calls saw them."""
    return [to_ticks(start)] + [to_ticks(t) + to_ticks(h) for t, h in recorder.steps]


def ticks(values: Sequence[float]) -> list[int]:
    return [to_ticks(v) for v in values]


# == (1) time: ticks, grid, events, stop ===========================================================

def test_grid_steps_are_exact() -> None:
    rec = TimeRecorder("rec")
    log, summary = run([rec], stop=1.0, step=0.1)
    assert rec.steps == [(k / 10, 0.1) for k in range(10)]
    assert log.times == [k / 10 for k in range(11)]
    assert summary.steps == 10 and summary.end_time == 1.0 and summary.event_times == []


def test_time_is_strictly_monotonic_and_contiguous() -> None:
    rec = TimeRecorder("rec")
    log, _ = run([rec], stop=2.0, step=0.3, events=[0.45, 1.0, 1.05])
    points = points_of(rec, 0.0)
    assert all(b > a for a, b in zip(points, points[1:]))
    # every doStep starts exactly where the previous one ended (in ticks)
    assert ticks([t for t, _ in rec.steps]) == points[:-1]
    assert ticks(log.times) == points


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_off_grid_event_is_hit_and_grid_resumes(algorithm: str) -> None:
    rec = TimeRecorder("rec")
    log, summary = run([rec], algorithm=algorithm, stop=0.5, step=0.1, events=[0.25])
    assert log.times == [0.0, 0.1, 0.2, 0.25, 0.3, 0.4, 0.5]
    assert [h for _, h in rec.steps] == [0.1, 0.1, 0.05, 0.05, 0.1, 0.1]
    assert summary.event_times == [0.25]


def test_events_on_the_grid_outside_the_run_and_duplicates_add_no_point() -> None:
    rec = TimeRecorder("rec")
    log, summary = run([rec], stop=1.0, step=0.1,
                       events=[0.3, 0.3, 0.0, 1.0, -0.5, 1.5, 0.7, 0.7])
    assert log.times == [k / 10 for k in range(11)]
    assert summary.event_times == [0.3, 0.7]


def test_events_one_tick_apart() -> None:
    rec = TimeRecorder("rec")
    e = 0.5
    log, _ = run([rec], stop=1.0, step=0.5, events=[e - 1e-9, e + 1e-9, 1.0 - 1e-9])
    assert ticks(log.times) == [0, 499_999_999, 500_000_000, 500_000_001, 999_999_999,
                                1_000_000_000]
    assert min(h for _, h in rec.steps) == 1e-9


def test_step_larger_than_the_span() -> None:
    rec = TimeRecorder("rec")
    log, _ = run([rec], stop=1.0, step=10.0)
    assert rec.steps == [(0.0, 1.0)] and log.times == [0.0, 1.0]
    rec = TimeRecorder("rec")
    log, _ = run([rec], stop=1.0, step=10.0, events=[0.4])
    assert rec.steps == [(0.0, 0.4), (0.4, 0.6)] and log.times == [0.0, 0.4, 1.0]


def test_stop_off_grid_ends_with_a_short_step() -> None:
    rec = TimeRecorder("rec")
    log, summary = run([rec], stop=0.25, step=0.1)
    assert log.times == [0.0, 0.1, 0.2, 0.25]
    assert rec.steps[-1] == (0.2, 0.05)
    assert summary.end_time == 0.25 and summary.steps == 3


def test_grid_counts_from_the_start_time() -> None:
    rec = TimeRecorder("rec", start=0.05)
    log, _ = run([rec], start=0.05, stop=0.3, step=0.1, events=[0.2])
    assert log.times == [0.05, 0.15, 0.2, 0.25, 0.3]


def test_negative_start_time() -> None:
    rec = TimeRecorder("rec", start=-0.2)
    log, _ = run([rec], start=-0.2, stop=0.1, step=0.1, events=[-0.05])
    assert log.times == [-0.2, -0.1, -0.05, 0.0, 0.1]


@pytest.mark.parametrize("output", ["next_event_time", "drive.next_event_time"])
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_event_source_announcements_are_hit(algorithm: str, output: str) -> None:
    src = EventSource("src", [0.25, 0.33, 0.9, 1.0, 5.0], output=output)
    rec = TimeRecorder("rec")
    log, summary = run([src, rec], algorithm=algorithm, stop=1.0, step=0.1)
    assert log.times == [0.0, 0.1, 0.2, 0.25, 0.3, 0.33, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
    assert summary.event_times == [0.25, 0.33, 0.9]


def test_event_announced_less_than_a_step_ahead_is_hit() -> None:
    """An event becomes known only one step before it happens."""
    src = EventSource("src", [0.55, 0.58], lookahead=0.1)
    rec = TimeRecorder("rec")
    log, _ = run([src, rec], stop=1.0, step=0.1)
    assert 0.55 in log.times and 0.58 in log.times
    assert len(log.times) == 13


def test_event_source_and_fixed_events_merge() -> None:
    src = EventSource("src", [0.25, 0.5, 0.75])
    rec = TimeRecorder("rec")
    log, summary = run([src, rec], stop=1.0, step=0.5, events=[0.25, 0.6])
    assert log.times == [0.0, 0.25, 0.5, 0.6, 0.75, 1.0]
    assert summary.event_times == [0.25, 0.5, 0.6, 0.75]


@pytest.mark.parametrize("value", [0.25, 0.0, -1.0, math.nan, math.inf, -math.inf])
def test_stale_or_non_finite_announcements(value: float) -> None:
    """A constant announcement is hit once; a time not after now means no event."""
    src = Constant("src", value, output="next_event_time")
    rec = TimeRecorder("rec")
    log, _ = run([src, rec], stop=0.5, step=0.1)
    expected = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
    if value == 0.25:
        expected.insert(3, 0.25)
    assert log.times == expected  # and no zero-length step (the fakes assert h > 0)


# == (2) property: the communication points over random schedules ==================================

@dataclass
class Schedule:
    start: int
    stop: int
    h: int
    fixed: list[int]
    announced: list[int]
    lookahead: int | None
    algorithm: str


@st.composite
def schedules(draw: st.DrawFn) -> Schedule:
    start = draw(st.integers(-TICKS_PER_SECOND, TICKS_PER_SECOND))
    span = draw(st.integers(1, 3 * TICKS_PER_SECOND))
    stop = start + span
    h = draw(st.integers(max(1, span // 150), 2 * span))
    near_grid = st.builds(lambda n, d: start + n * h + d,
                          st.integers(0, span // h + 1), st.integers(-2, 2))
    anywhere = st.integers(start - span // 4 - 2, stop + span // 4 + 2)
    times = st.lists(st.one_of(near_grid, anywhere, st.just(stop)), max_size=6)
    return Schedule(start, stop, h, draw(times), draw(times),
                    draw(st.one_of(st.none(), st.integers(h, 4 * h))),
                    draw(st.sampled_from(ALGORITHMS)))


@settings(max_examples=150, deadline=None)
@given(schedules())
def test_communication_points_property(s: Schedule) -> None:
    start = to_seconds(s.start)
    lookahead = math.inf if s.lookahead is None else to_seconds(s.lookahead)
    src = EventSource("src", [to_seconds(t) for t in s.announced], lookahead=lookahead,
                      start=start)
    rec = TimeRecorder("rec", start=start)
    log, summary = run([src, rec], algorithm=s.algorithm, start=start,
                       stop=to_seconds(s.stop), step=to_seconds(s.h),
                       events=[to_seconds(t) for t in s.fixed])
    points = points_of(rec, start)
    assert ticks(log.times) == points
    assert ticks([t for t, _ in rec.steps]) == points[:-1]
    assert all(b > a for a, b in zip(points, points[1:])), "not strictly increasing"
    assert max(b - a for a, b in zip(points, points[1:])) <= s.h, "a gap exceeds h"
    assert points[0] == s.start and points[-1] == s.stop
    events = {e for e in s.fixed + s.announced if s.start < e < s.stop}
    assert events <= set(points), "an event was stepped over"
    # exactly the union of the grid, the events and the stop time
    assert points == sorted(set(range(s.start, s.stop, s.h)) | events | {s.stop})
    assert summary.event_times == [to_seconds(e) for e in sorted(events)]
    assert summary.steps == len(points) - 1 and summary.end_time == to_seconds(s.stop)


# == (3) coupling delays and the settle pass =======================================================

N = 4


def delay_chain() -> tuple[list[FakeSlave], list[Connection]]:
    """counter -> d1 -> d2 -> ... -> dN, every delay starting at -1."""
    slaves: list[FakeSlave] = [Counter("c")] + [Delay(f"d{i}", initial=-1.0)
                                                for i in range(1, N + 1)]
    connections = [connect(f"{a.name}.y", f"{b.name}.u") for a, b in zip(slaves, slaves[1:])]
    return slaves, connections


def chain_rows(log: LogObserver) -> list[list[float]]:
    return [[log.column(f"d{i}.y")[k] for i in range(1, N + 1)] for k in range(len(log.rows))]


def test_jacobi_chain_delays_one_step_per_connection() -> None:
    slaves, connections = delay_chain()
    log, _ = run(slaves, connections, algorithm="jacobi", stop=10.0, step=1.0)
    assert log.column("c.y") == [float(k) for k in range(11)]
    # the counter's value k reaches d_i at t_{k+i}: N steps to traverse the chain
    assert chain_rows(log) == [[k - i if k >= i else -1.0 for i in range(1, N + 1)]
                               for k in range(11)]


def test_gauss_seidel_forward_chain_has_no_coupling_delay() -> None:
    slaves, connections = delay_chain()
    log, _ = run(slaves, connections, algorithm="gauss-seidel", stop=10.0, step=1.0)
    assert chain_rows(log) == [[-1.0] * N] + [[float(k)] * N for k in range(1, 11)]


def test_gauss_seidel_against_the_order_delays_like_jacobi() -> None:
    """Every edge a feedback edge (order reversed): one step per connection."""
    slaves, connections = delay_chain()
    order = [s.name for s in reversed(slaves)]
    log, _ = run(slaves, connections, algorithm="gauss-seidel", stop=10.0, step=1.0,
                 order=order)
    assert chain_rows(log) == [[k - i if k >= i else -1.0 for i in range(1, N + 1)]
                               for k in range(11)]


@pytest.mark.parametrize(("order", "lag"), [(["c", "d"], 0), (["d", "c"], 1)])
def test_gauss_seidel_feedback_edge_has_one_step_delay(order: list[str], lag: int) -> None:
    c, d = Counter("c"), Delay("d", initial=-1.0)
    log, _ = run([c, d], [connect("c.y", "d.u")], stop=6.0, step=1.0, order=order)
    assert log.column("d.y") == [-1.0] + [float(k - lag) for k in range(1, 7)]
    assert [seen["u"] for seen in d.seen] == [float(k + 1 - lag) for k in range(6)]


@pytest.mark.parametrize(("algorithm", "x"), [("gauss-seidel", lambda n: n * (n + 1) / 2),
                                             ("jacobi", lambda n: n * (n - 1) / 2)])
def test_integrator_known_answer(algorithm: str, x: Callable[[int], float]) -> None:
    """x' = u with u = counter: GS integrates u(t_{n+1}), Jacobi u(t_n) (h = 0.5, exact)."""
    log, _ = run([Counter("c"), Integrator("i")], [connect("c.y", "i.u")],
                 algorithm=algorithm, stop=5.0, step=0.5)
    assert log.column("i.x") == [0.5 * x(n) for n in range(11)]


def test_integrator_steps_sum_to_the_elapsed_time() -> None:
    log, _ = run([Constant("one", 1.0), Integrator("i")], [connect("one.y", "i.u")],
                 stop=1.0, step=0.1, events=[0.25, 0.33, 0.999])
    assert log.column("i.x") == pytest.approx(log.times, abs=1e-12)


def feedthrough_chain() -> tuple[list[FakeSlave], list[Connection]]:
    """c -> d (delay) -> f1 (y = 2u) -> f2 (y = u + 1); and c -> f3 (y = -u)."""
    slaves: list[FakeSlave] = [Counter("c"), Delay("d", initial=-1.0),
                               Feedthrough("f1", gain=2.0), Feedthrough("f2", bias=1.0),
                               Feedthrough("f3", gain=-1.0)]
    connections = [connect("c.y", "d.u"), connect("d.y", "f1.u"), connect("f1.y", "f2.u"),
                   connect("c.y", "f3.u")]
    return slaves, connections


def assert_rows_consistent(log: LogObserver) -> None:
    for row in zip(log.column("c.y"), log.column("d.y"), log.column("f1.y"),
                   log.column("f2.y"), log.column("f3.y")):
        c, d, f1, f2, f3 = row
        assert (f1, f2, f3) == (2 * d, 2 * d + 1, -c), row


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_settle_pass_makes_rows_consistent(algorithm: str) -> None:
    slaves, connections = feedthrough_chain()
    log, _ = run(slaves, connections, algorithm=algorithm, stop=8.0, step=1.0,
                 events=[2.5])
    assert_rows_consistent(log)
    assert log.column("c.y")[-1] == 9.0  # 8 grid steps + the event


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_settle_pass_with_feedthrough_before_its_producer(algorithm: str) -> None:
    """A feedthrough component earlier in the order than its producers (as inside a
    feedback loop): its row is still consistent, and its consumer d sees the settled
    value at the next step."""
    slaves, connections = feedthrough_chain()
    order = ["f3", "f2", "f1", "d", "c"]
    log, _ = run(slaves, connections, algorithm=algorithm, stop=5.0, step=1.0,
                 order=order, settle_order=["f3", "f1", "f2"])
    assert_rows_consistent(log)


def test_without_settle_jacobi_rows_would_lag() -> None:
    """Control: the consistency above is the settle pass's doing."""
    slaves, connections = feedthrough_chain()
    log, _ = run(slaves, connections, algorithm="jacobi", stop=5.0, step=1.0,
                 settle_order=[])
    d, f1 = log.column("d.y"), log.column("f1.y")
    assert any(b != 2 * a for a, b in zip(d, f1))
    assert f1[1:] == [2 * a for a in d[:-1]]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_recorder_sees_settled_inputs(algorithm: str) -> None:
    """A consumer starts each step with the settled feedthrough output at t (Jacobi)
    or t + h (Gauss–Seidel, consumer after its producers)."""
    c, f, rec = Counter("c"), Feedthrough("f", gain=10.0), TimeRecorder("rec", ("u",))
    run([c, f, rec], [connect("c.y", "f.u"), connect("f.y", "rec.u")],
        algorithm=algorithm, stop=4.0, step=1.0)
    lead = 1 if algorithm == "gauss-seidel" else 0
    assert [seen["u"] for seen in rec.seen] == [10.0 * (k + lead) for k in range(4)]
    assert rec.steps == [(float(k), 1.0) for k in range(4)]


def test_call_order_of_initialization_and_one_step() -> None:
    calls: list[tuple[str, str]] = []
    a, b = Counter("a", calls=calls), Delay("b", calls=calls)
    f = Feedthrough("f", calls=calls)
    master, _ = make_master([a, b, f], [connect("a.y", "b.u"), connect("b.y", "f.u")],
                            stop=1.0, step=1.0)
    master.run()
    init = [("a", "set"), ("a", "get"), ("b", "set"), ("b", "get"), ("f", "set"), ("f", "get"),
            ("a", "set"), ("a", "exit_init"), ("a", "get"), ("b", "set"), ("b", "exit_init"),
            ("b", "get"), ("f", "set"), ("f", "exit_init"), ("f", "get"),
            ("f", "set"), ("f", "get")]  # settle
    step = [("a", "set"), ("a", "step"), ("a", "get"), ("b", "set"), ("b", "step"),
            ("b", "get"), ("f", "set"), ("f", "step"), ("f", "get"),
            ("f", "set"), ("f", "get")]  # settle
    assert calls == init + step


def test_policies_by_name() -> None:
    assert POLICIES == {"gauss-seidel": GaussSeidel, "jacobi": Jacobi}
    assert GaussSeidel.name == "gauss-seidel" and Jacobi.name == "jacobi"


def test_jacobi_call_order() -> None:
    calls: list[tuple[str, str]] = []
    a, b = Counter("a", calls=calls), Delay("b", calls=calls)
    master, _ = make_master([a, b], [connect("a.y", "b.u")], algorithm="jacobi",
                            stop=1.0, step=1.0)
    master.run()
    assert calls[-6:] == [("a", "set"), ("b", "set"), ("a", "step"), ("b", "step"),
                          ("a", "get"), ("b", "get")]


# == (4) observers and failures ====================================================================

def test_observer_protocol_on_success() -> None:
    rec = TimeRecorder("rec")
    c = Counter("c")
    log, summary = run([c, rec], stop=0.5, step=0.1, events=[0.25])
    kinds = [call[0] for call in log.calls]
    assert kinds == ["start"] + ["record"] * 7 + ["finish"]
    assert log.columns == ["c.y", "rec.time"]
    assert log.info is not None
    assert (log.info.start_time, log.info.stop_time, log.info.step_size,
            log.info.step_size_origin, log.info.algorithm) == (0.0, 0.5, 0.1, "test",
                                                               "gauss-seidel")
    assert ticks(log.times) == points_of(rec, 0.0)  # once after init, once per step
    assert log.column("c.y") == [float(k) for k in range(7)]
    assert log.summary is summary and log.error is None
    assert summary.steps == 6 and summary.end_time == 0.5 and summary.error is None
    assert set(summary.component_seconds) == {"c", "rec"}


def test_every_observer_is_called() -> None:
    others = [LogObserver(), LogObserver()]
    log, _ = run([Counter("c")], stop=0.3, step=0.1, observers=others)
    assert log.calls == others[0].calls == others[1].calls


def test_rows_handed_to_observers_are_not_reused() -> None:
    """An observer may keep the values sequence it receives."""

    class Keeper(LogObserver):
        def __init__(self) -> None:
            super().__init__()
            self.kept: list[Sequence[float]] = []

        def record(self, time: float, values: Sequence[float]) -> None:
            super().record(time, values)
            self.kept.append(values)

    keeper = Keeper()
    run([Counter("c")], stop=0.5, step=0.1, observers=[keeper])
    assert [list(v) for v in keeper.kept] == [[float(k)] for k in range(6)]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize(("at", "events", "before"), [
    (0.5, (), [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]),
    (0.25, (0.25,), [0.0, 0.1, 0.2, 0.25]),
    (0.0, (), [0.0]),
])
def test_failure_mid_run(algorithm: str, at: float, events: tuple[float, ...],
                         before: list[float]) -> None:
    c, x = Counter("c"), Failing("x", at=at)
    master, log = make_master([c, x], [connect("c.y", "x.u")], algorithm=algorithm,
                              stop=1.0, step=0.1, events=events, columns=[("c", "y")])
    with pytest.raises(SimulationError) as caught:
        master.run()
    err = caught.value
    assert err.component == "x" and err.time == at
    assert "'x'" in str(err) and f"t = {at:.9g} s" in str(err)
    kinds = [call[0] for call in log.calls]
    assert kinds == ["start"] + ["record"] * len(before) + ["fail"]
    assert log.times == before
    assert log.column("c.y") == [float(k) for k in range(len(before))]
    assert log.error is err
    summary = log.summary
    assert summary is master.summary and summary.error == str(err)
    assert summary.steps == len(before) - 1 and summary.end_time == before[-1]


def test_failure_when_leaving_initialization() -> None:
    c, x = Counter("c", start=2.0), Failing("x", at=0.0, fail_in="init", start=2.0)
    master, log = make_master([c, x], [connect("c.y", "x.u")], start=2.0, stop=3.0)
    with pytest.raises(SimulationError, match="'x' failed at t = 2 s"):
        master.run()
    assert [call[0] for call in log.calls] == ["start", "fail"]
    assert log.rows == [] and c.steps == []
    assert log.summary is not None and log.summary.steps == 0
    assert log.summary.end_time == 2.0


def test_failure_in_prepare_is_reported_to_observers() -> None:
    def prepare() -> None:
        raise SimulationError("c", 0.0, "fmi2Instantiate failed")

    master, log = make_master([Counter("c")])
    with pytest.raises(SimulationError, match="fmi2Instantiate"):
        master.run(prepare)
    assert [call[0] for call in log.calls] == ["start", "fail"]


# == (5) the exchange ==============================================================================

@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_connection_scale_and_offset(algorithm: str) -> None:
    src, f = Constant("src", 3.0), Feedthrough("f")
    rec = TimeRecorder("rec", ("u",))
    log, _ = run([src, f, rec], [connect("src.y", "f.u", scale=2.0, offset=-1.0),
                                 connect("f.y", "rec.u", scale=-0.5, offset=10.0)],
                 algorithm=algorithm, stop=0.3, step=0.1)
    assert log.column("f.y") == [5.0] * 4
    assert [seen["u"] for seen in rec.seen] == [7.5] * 3


def test_exchange_maps_indices_fans_out_and_keeps_integers() -> None:
    src = FakeSlave("src", outputs={"Real": ["a", "b"], "Integer": ["n"]})
    dst1 = FakeSlave("dst1", inputs={"Real": ["u1", "u2"], "Integer": ["m"]})
    dst2 = FakeSlave("dst2", inputs=["v"])
    system = build_system([src, dst1, dst2], [
        connect("src.b", "dst1.u2", scale=3.0, offset=0.5),
        connect("src.a", "dst1.u1"),
        connect("src.b", "dst2.v", scale=-1.0, offset=0.0),
        connect("src.n", "dst1.m", var_type="Integer")])
    exchange = Exchange(system, {s.name: s for s in (src, dst1, dst2)})
    src.read["Real"].values[:] = [4.0, 2.0]
    src.read["Integer"].values[:] = [7]
    exchange.propagate("src")
    assert dst1.write["Real"].values == [4.0, 6.5]
    assert dst2.write["Real"].values == [-2.0]
    assert dst1.write["Integer"].values == [7] and type(dst1.write["Integer"].values[0]) is int
    exchange.propagate("dst1")  # a component with no outgoing connection: no effect
    assert dst2.write["Real"].values == [-2.0]


# == (6) the 1 ns time resolution ==================================================================

def test_ten_thousand_steps_of_a_tenth_land_on_1000() -> None:
    rec = TimeRecorder("rec")
    log, summary = run([rec], stop=1000.0, step=0.1, columns=[])
    assert summary.steps == len(rec.steps) == 10_000
    assert summary.end_time == 1000.0 and log.times[-1] == 1000.0
    assert all(t == k / 10 and h == 0.1 for k, (t, h) in enumerate(rec.steps))
    naive = 0.0
    for _ in range(10_000):
        naive += 0.1
    assert naive != 1000.0  # what accumulating floats would have given


def test_step_is_rounded_to_the_nearest_nanosecond() -> None:
    master, _ = make_master([Counter("c")], step=0.1 + 4e-10)
    assert master.info.step_size == 0.1
    master, _ = make_master([Counter("c")], step=6e-10)
    assert master.info.step_size == 1e-9


@pytest.mark.parametrize("step", [1e-10, 4.9e-10, 1e-300])
def test_step_below_the_resolution_is_a_usage_error(step: float) -> None:
    with pytest.raises(UsageError, match="resolution"):
        make_master([Counter("c")], step=step)


@pytest.mark.parametrize("step", [0.0, -0.1, math.nan, math.inf])
def test_invalid_step_is_a_usage_error(step: float) -> None:
    with pytest.raises(UsageError, match="step size"):
        make_master([Counter("c")], step=step)


@pytest.mark.parametrize(("start", "stop"), [(0.0, 0.0), (1.0, 0.5), (0.0, math.nan),
                                             (0.0, math.inf)])
def test_invalid_stop_is_a_usage_error(start: float, stop: float) -> None:
    with pytest.raises(UsageError, match="stop time"):
        make_master([Counter("c")], start=start, stop=stop)


@pytest.mark.parametrize(("what", "kwargs"), [
    ("stop time", {"stop": 1e300}), ("step size", {"step": 1e300}),
    ("start time", {"start": -1e300, "stop": 1.0}), ("event time", {"events": [1e300]}),
    ("stop time", {"stop": 1e15 * 1.0000001})])
def test_times_beyond_max_time_are_a_usage_error_not_an_overflow(what: str, kwargs) -> None:
    """1e300 s used to overflow the tick conversion (an OverflowError traceback)."""
    with pytest.raises(UsageError, match=f"{what} .* at most 1e\\+15"):
        make_master([Counter("c")], **kwargs)


def test_column_not_read_is_refused() -> None:
    with pytest.raises(UsageError, match="c.nope"):
        make_master([Counter("c")], columns=[("c", "nope")])


# == regressions: bugs found by these tests and fixed in the master ===============================

def test_huge_next_event_time_means_no_event() -> None:
    src = Constant("src", sys.float_info.max, output="next_event_time")
    log, _ = run([src], stop=0.3, step=0.1)
    assert log.times == [0.0, 0.1, 0.2, 0.3]


@pytest.mark.parametrize("event", [math.nan, math.inf, 1e300])
def test_bad_event_time_is_a_usage_error(event: float) -> None:
    with pytest.raises(UsageError, match="event time"):
        make_master([Counter("c")], events=[event])


def test_infinite_start_is_a_usage_error() -> None:
    with pytest.raises(UsageError):
        make_master([Counter("c")], start=-math.inf, stop=1.0)


def test_stop_within_the_resolution_of_start_is_a_usage_error() -> None:
    with pytest.raises(UsageError):
        make_master([Counter("c")], stop=4e-10)


def test_observers_are_failed_on_any_exception() -> None:
    class Broken(Counter):
        def do_step(self, current_time: float, step_size: float) -> None:
            if current_time >= 0.2:
                raise RuntimeError("bug in a slave")
            super().do_step(current_time, step_size)

    master, log = make_master([Broken("c")], stop=0.5, step=0.1)
    with pytest.raises(RuntimeError, match="bug in a slave"):
        master.run()
    assert [call[0] for call in log.calls][-1] == "fail"


def test_summary_lists_only_events_reached_before_a_failure() -> None:
    master, log = make_master([Failing("x", at=0.5, inputs=())], stop=1.0, step=0.1,
                              events=[0.25, 0.75])
    with pytest.raises(SimulationError):
        master.run()
    assert log.summary is not None and log.summary.event_times == [0.25]


# == (7) non-finite outputs, warnings, verdicts, summary values ===================================

@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_non_finite_output_stops_the_run_after_recording_its_row(bad: float,
                                                                 algorithm: str) -> None:
    source = Scripted("s", [0.0, 1.0, bad, 3.0])
    master, log = make_master([source], algorithm=algorithm, stop=1.0, step=0.1)
    with pytest.raises(NonFiniteError) as caught:
        master.run()
    error = caught.value
    assert (error.component, error.variable, error.time) == ("s", "y", 0.2)
    assert str(error) == f"component 's' failed at t = 0.2 s: output 'y' is {bad!r} (not finite)"
    assert log.times == [0.0, 0.1, 0.2] and math.isnan(log.column("s.y")[2]) == math.isnan(bad)
    assert log.calls[-1] == ("fail",) and log.summary is not None
    assert log.summary.status == "failed" and log.summary.verdict == "failed"


def test_non_finite_output_that_is_no_column_is_found() -> None:
    source = Scripted("s", [0.0, math.nan])
    master, log = make_master([source], columns=[("s", "a")], stop=1.0, step=0.1)
    with pytest.raises(NonFiniteError, match="output 'y'"):
        master.run()
    assert log.times == [0.0, 0.1]


def test_overflowing_sum_of_finite_outputs_is_no_error() -> None:
    """The per-step check sums a component's outputs: 1e308 + 1e308 overflows to inf,
    but every value is finite, so the run goes on."""
    source = Scripted("s", [1e308])
    source.out["a"] = 1e308
    log, summary = run([source], stop=0.3, step=0.1)
    assert summary.status == "completed" and len(log.times) == 4


def test_infinite_event_announcement_is_no_error() -> None:
    log, summary = run([EventSource("e", [])], stop=0.3, step=0.1)
    assert log.column("e.next_event_time") == [math.inf] * 4
    assert summary.error is None and summary.verdict == "passed"


def test_warnings_are_gathered_per_component_with_time() -> None:
    log, summary = run([Warner("w", [0.1, 0.3]), Counter("c")], stop=0.5, step=0.1)
    assert [(e.time, e.message) for e in summary.warnings["w"]] == [
        (pytest.approx(0.1), "warned at 0.1"), (pytest.approx(0.3), "warned at 0.3")]
    assert "c" not in summary.warnings and summary.warning_count == 2
    assert (summary.status, summary.verdict) == ("completed", "warnings")
    assert summary.verdict_reasons == ["2 FMU warnings (w)"]


def test_strict_fails_the_verdict_but_completes_the_run() -> None:
    log, summary = run([Warner("w", [0.2])], stop=0.5, step=0.1, strict=True)
    assert log.times == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    assert log.calls[-1] == ("finish",)
    assert (summary.status, summary.verdict) == ("completed", "failed")
    assert summary.verdict_reasons == ["1 FMU warning (w) in strict mode"]


def test_no_warnings_passes_even_in_strict_mode() -> None:
    _, summary = run([Counter("c")], stop=0.2, step=0.1, strict=True)
    assert (summary.verdict, summary.verdict_reasons) == ("passed", [])


def test_warning_log_keeps_a_bounded_number_and_counts_the_rest() -> None:
    log, summary = run([Warner("w", [0.0, 0.1, 0.2, 0.3, 0.4], limit=2)], stop=0.5, step=0.1)
    assert [e.time for e in summary.warnings["w"]] == pytest.approx([0.0, 0.1])
    assert summary.warnings_dropped == {"w": 3} and summary.warning_count == 5


def test_warning_log_limit() -> None:
    from orchestrator.diagnostics import LogEntry

    log = WarningLog(limit=1)
    for t in (0.0, 1.0, 2.0):
        log.add(LogEntry(t, "warning", "", f"at {t}"))
    assert [e.message for e in log.entries] == ["at 0.0"]
    assert (log.dropped, log.count) == (2, 3)


def test_summary_values_reduce_every_recorded_point() -> None:
    """Counter: y = number of completed steps (0 after initialization)."""
    values = [SummaryValue("c", "y", reduce, reduce, None)
              for reduce in ("final", "max", "min", "any")]
    _, summary = run([Counter("c")], stop=0.5, step=0.1, values=values)
    got = {v.reduce: (v.value, v.time) for v in summary.values}
    assert got == {"final": (5.0, 0.5), "max": (5.0, 0.5), "min": (0.0, 0.0),
                   "any": (True, pytest.approx(0.1))}


def test_summary_value_must_be_read() -> None:
    with pytest.raises(UsageError, match="summary value 'c.nope' is not read"):
        make_master([Counter("c")], values=[SummaryValue("c", "nope", "max", "x", None)])


@pytest.mark.parametrize("flag", ["--stop-time", "--step-size", "--event-time"])
@pytest.mark.parametrize("text", ["inf", "-inf", "nan"])
def test_command_line_times_must_be_finite(flag: str, text: str, capsys) -> None:
    from orchestrator.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["run", "never-read.ssp", f"{flag}={text}"])
    assert exit_info.value.code == 2
    assert f"argument {flag}: '{text}' is not a finite number" in capsys.readouterr().err


@pytest.mark.parametrize(("reduce", "expected"), [
    ("final", (1.0, 0.5)),
    ("max", (3.0, 0.1)),   # reached again at 0.2: the first time is kept
    ("min", (-1.0, 0.3)),  # reached again at 0.4
    ("any", (True, 0.1)),
])
def test_summary_value_update_keeps_the_first_time_of_the_extremum(
        reduce: str, expected: tuple[float, float]) -> None:
    value = SummaryValue("c", "y", reduce, reduce, None)
    for t, y in [(0.0, 0.0), (0.1, 3.0), (0.2, 3.0), (0.3, -1.0), (0.4, -1.0), (0.5, 1.0)]:
        value.update(t, y)
    assert (value.value, value.time) == expected


def test_summary_value_any_of_only_zeros_is_false_with_no_time() -> None:
    value = SummaryValue("c", "y", "any", "ever", None)
    assert (value.value, value.time) == (None, None)
    for t in (0.0, 0.1):
        value.update(t, 0.0)
    assert value.value is False and value.time is None


@pytest.mark.parametrize(("value", "unit", "text"), [
    (None, "rad", "peak n/a"),
    (True, None, "peak yes"),
    (False, None, "peak no"),
    (2e-06, "rad", "peak 2e-06 rad"),
    (1234.5678, None, "peak 1.23e+03"),
    (7, "s", "peak 7 s"),
    (7, None, "peak 7"),
])
def test_summary_value_text(value: object, unit: str | None, text: str) -> None:
    assert SummaryValue("c", "y", "max", "peak", unit, value, 0.0).text() == text


def test_summary_value_and_log_entry_as_dict() -> None:
    from orchestrator.diagnostics import LogEntry

    assert SummaryValue("c", "y", "max", "peak", "m", 2.5, 0.5).as_dict() == {
        "component": "c", "variable": "y", "reduce": "max", "label": "peak", "unit": "m",
        "value": 2.5, "time": 0.5}
    assert LogEntry(0.25, "warning", "logStatusWarning", "hot").as_dict() == {
        "time": 0.25, "status": "warning", "category": "logStatusWarning", "message": "hot"}


def test_warning_log_keeps_200_by_default() -> None:
    from orchestrator.diagnostics import LogEntry

    log = WarningLog()
    for k in range(201):
        log.add(LogEntry(float(k), "warning", "", str(k)))
    assert (len(log.entries), log.entries[-1].message, log.dropped, log.count) == \
        (200, "199", 1, 201)


# == Exact answers: ticks, summaries, verdicts, column information, times, events =================
# Exact answers for :mod:`orchestrator.master`, closing the gaps mutation testing found.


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
