"""The worker side of a sweep (orchestrator.study.worker) called in-process.

On a cluster :func:`run_case` runs in dask worker processes, which mutation testing
does not see (it maps only in-process calls); here it runs in the test's own process,
with the system's bytes passed directly instead of through the worker plugin. Closed
forms of the chain ramp -> gain -> integrator (step h = 0.01 s, stop 0.2 s): the ramp
gives u = t, the gain k t, and the explicit-Euler integrator ``x_n = k h^2 n (n + 1) / 2``
after n steps.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import re
import threading
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from orchestrator.study import worker as sweep_worker
from orchestrator.study.inputs import packed_system as _packed
from orchestrator.study.metrics import parse_metric
from orchestrator.study.worker import (
    KEPT_SYSTEMS,
    SweepSpec,
    SystemPlugin,
    kept_system,
    release_kept,
    run_case,
    system_bytes,
)
from tests.support.ssp_helpers import (
    write_ssv,
)
from tests.support.summary_system import gain_chain

H = 0.01  # s: the chain's communication step
UNIT_WARNING = ("SystemStructure.ssd:6 connection gain.y -> integrator.u: 'gain.y' has "
                "unit 's' but 'integrator.u' has none: the number is passed unchanged; "
                "give both a unit or set suppressUnitConversion=\"true\"")


def x_after(n: int, k: float) -> float:
    """The integrator's state after n steps of the chain with gain k."""
    return k * H**2 * n * (n + 1) / 2


@pytest.fixture(scope="module")
def chain(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return gain_chain(tmp_path_factory.mktemp("worker_chain"), H)


@pytest.fixture(scope="module")
def packed(chain: Path) -> tuple[str, bytes]:
    return _packed(chain)


@pytest.fixture(autouse=True)
def _no_kept_system() -> Iterator[None]:
    """Each test starts and ends with no system kept in this process."""
    yield
    for kept in list(sweep_worker._KEPT.values()):
        kept.remove()
    sweep_worker._KEPT.clear()


def _spec(packed: tuple[str, bytes], **changes: Any) -> SweepSpec:
    name, data = packed
    digest = hashlib.sha256(data).hexdigest()
    spec = SweepSpec(name=name, digest=digest, parameter_sets=(), stop_time=None,
                     step_size=None, algorithm=None, event_times=(), strict=False,
                     variables=("integrator.x",),
                     metrics=(parse_metric("x_end=final(integrator.x)"),), keep=None,
                     step_timeout=None, input_record={"input": {"sha256": digest}},
                     plugin="orchestrate-system-test")
    return dataclasses.replace(spec, **changes)


def _run(packed: tuple[str, bytes], spec: SweepSpec, identifier: str,
         **values: str) -> dict[str, Any]:
    return run_case(spec, identifier, tuple(values.items()), data=packed[1])


def _kept(packed: tuple[str, bytes], spec: SweepSpec) -> sweep_worker._KeptSystem:
    return kept_system(packed[1], spec)


def _extracted(kept: sweep_worker._KeptSystem) -> dict[str, str]:
    return {fmu.name: folder.name for fmu, folder in kept.extracted.items()}


def test_a_case_on_instances_kept_from_the_previous_case(packed: tuple[str, bytes]) -> None:
    spec = _spec(packed)
    first = run_case(spec, "a", (("gain.k", "3"),), data=packed[1])
    kept = _kept(packed, spec)
    instances = dict(kept.slaves)
    assert list(instances) == ["ramp", "gain", "integrator"]
    second = run_case(spec, "b", (("gain.k", "1"),), data=packed[1])
    assert all(kept.slaves[name] is slave for name, slave in instances.items())
    assert not any(slave.initialized for slave in instances.values())  # terminated
    # measured relative error up to 2.2e-16 (rounding of the sum); 10x
    assert first["row"]["x_end"] == pytest.approx(x_after(20, 3.0), rel=2e-15)
    assert second["row"]["x_end"] == pytest.approx(x_after(20, 1.0), rel=2e-15)
    row = second["row"]
    assert {k: row[k] for k in ("case_id", "status", "verdict", "verdict_reasons", "error",
                                "warnings", "first_warning", "steps", "worker")} == {
        "case_id": "b", "status": "completed", "verdict": "warnings",
        "verdict_reasons": "1 system check warning", "error": "", "warnings": 1,
        "first_warning": UNIT_WARNING, "steps": 20, "worker": f"pid {os.getpid()}"}
    assert row["end_time"] == pytest.approx(0.2, abs=1e-12)
    assert 0 <= row["run_seconds"] <= row["wall_seconds"]
    assert row["started_at"].endswith("Z")
    assert list(row) == ["case_id", "x_end", "status", "verdict", "verdict_reasons", "error",
                         "warnings", "first_warning", "end_time", "steps", "started_at",
                         "wall_seconds", "run_seconds", "worker"]
    assert second["units"] == {"x_end": None} and second["results"] is None
    record = second["record"]
    assert record["status"] == "completed" and record["error"] is None
    assert record["input"] == spec.input_record["input"]
    assert record["sweep"] == {"case_id": "b", "worker": f"pid {os.getpid()}",
                               "overrides": [["gain.k", "1"]],
                               "metrics": {"x_end": row["x_end"]}, "metric_notes": [],
                               "instances_reset": 3}
    assert first["record"]["sweep"]["instances_reset"] == 0
    values = {(p["component"], p["variable"]): p for p in record["parameters"]}
    assert values[("gain", "k")]["value"] == 1.0
    assert values[("gain", "k")]["origin"] == "--set gain.k=1"
    assert [c["name"] for c in record["columns"]] == ["integrator.x"]
    assert sorted(p.name for p in kept.folder.iterdir()) == [  # record gone
        ".orchestrate-owner", "fmus", "ssp"]  # the folder's owner marker (scratch.py)
    assert _extracted(kept) == {"CoRamp.fmu": "1_CoRamp", "CoGain.fmu": "2_CoGain",
                                "CoIntegrator.fmu": "3_CoIntegrator"}


def test_without_reuse_each_case_gets_fresh_instances(packed: tuple[str, bytes],
                                                      monkeypatch: pytest.MonkeyPatch
                                                      ) -> None:
    made: list[sweep_worker.FmuSlave] = []

    class Recorded(sweep_worker.FmuSlave):
        def __init__(self, *args: Any) -> None:
            super().__init__(*args)
            made.append(self)

    monkeypatch.setattr(sweep_worker, "FmuSlave", Recorded)
    spec = _spec(packed, reuse=False)
    rows = [_run(packed, spec, f"c{k}", **{"gain.k": "3"}) for k in range(2)]
    kept = _kept(packed, spec)
    assert [(r["row"]["status"], r["row"]["error"]) for r in rows] == [("completed", "")] * 2
    assert len(made) == 6 and not any(slave.instantiated for slave in made)  # freed
    assert kept.slaves == {}
    assert [r["record"]["sweep"]["instances_reset"] for r in rows] == [0, 0]
    reused = _run(packed, _spec(packed), "r", **{"gain.k": "3"})
    assert rows[0]["row"]["x_end"] == rows[1]["row"]["x_end"] == reused["row"]["x_end"]
    assert len(kept.extracted) == 3  # the FMUs stay extracted


def test_a_failed_step_frees_the_instances(packed: tuple[str, bytes]) -> None:
    spec = _spec(packed)
    _run(packed, spec, "ok", **{"gain.k": "1"})
    kept = _kept(packed, spec)
    failed = _run(packed, spec, "f", **{"integrator.fail_at": "0.05"})
    message = ("component 'integrator' failed at t = 0.05 s: fmi2DoStep(h = 0.01 s) returned "
               "discard: [OK] integrator refuses to step past fail_at = 0.05")
    row = failed["row"]
    assert (row["status"], row["verdict"], row["error"], row["steps"]) == (
        "failed", "failed", message, 5)
    assert row["verdict_reasons"] == f"run failed: {message}; 1 system check warning"
    assert row["end_time"] == pytest.approx(0.05, abs=1e-12)
    assert row["x_end"] == pytest.approx(x_after(5, 2.0), rel=2e-15)  # the rows up to there
    assert failed["record"]["status"] == "failed" and failed["record"]["error"] == message
    assert failed["record"]["sweep"]["instances_reset"] == 3
    assert kept.slaves == {}
    after = _run(packed, spec, "next", **{"gain.k": "1"})
    assert after["record"]["sweep"]["instances_reset"] == 0
    assert after["row"]["status"] == "completed"
    assert after["row"]["x_end"] == pytest.approx(x_after(20, 1.0), rel=2e-15)
    assert _extracted(kept) == {"CoRamp.fmu": "1_CoRamp", "CoGain.fmu": "2_CoGain",
                                "CoIntegrator.fmu": "3_CoIntegrator"}


def test_after_fmi2_fatal_the_fmu_is_extracted_anew(packed: tuple[str, bytes]) -> None:
    spec = _spec(packed)
    refused = _run(packed, spec, "f", **{"integrator.fail_at": "-1"})
    kept = _kept(packed, spec)
    row = refused["row"]
    assert row["error"] == ("component 'integrator' failed to initialize: "
                            "fmi2ExitInitializationMode returned fatal: [error] invalid "
                            "parameter: fail_at = -1.0 must be >= 0")
    assert row["first_warning"] == ("t = 0 s integrator: invalid parameter: fail_at = -1.0 "
                                    "must be >= 0")
    assert row["warnings"] == 3  # 2 FMU messages and the unit check
    assert math.isnan(row["x_end"]) and refused["units"] == {}
    assert kept.slaves == {}
    # The failed library's folder is forgotten (never called again), the others kept.
    assert _extracted(kept) == {"CoRamp.fmu": "1_CoRamp", "CoGain.fmu": "2_CoGain"}
    after = _run(packed, spec, "next", **{"gain.k": "2"})
    assert _extracted(kept) == {"CoRamp.fmu": "1_CoRamp", "CoGain.fmu": "2_CoGain",
                                "CoIntegrator.fmu": "4_CoIntegrator"}
    assert after["row"]["x_end"] == pytest.approx(x_after(20, 2.0), rel=2e-15)


def test_a_value_refused_before_the_run_is_a_failed_row_with_a_record(
        packed: tuple[str, bytes]) -> None:
    spec = _spec(packed)
    out = _run(packed, spec, "bad", **{"gain.k": "abc"})
    message = "--set gain.k=abc -> gain.k: value 'abc' does not fit type Real"
    row = out["row"]
    assert {k: row[k] for k in ("status", "verdict", "verdict_reasons", "error", "warnings",
                                "first_warning", "steps")} == {
        "status": "failed", "verdict": "failed", "verdict_reasons": "", "error": message,
        "warnings": 0, "first_warning": "", "steps": 0}
    assert math.isnan(row["end_time"]) and math.isnan(row["run_seconds"])
    assert math.isnan(row["x_end"])
    assert out["record"] == {
        "schema": 1, "status": "failed", "error": message, "input": spec.input_record["input"],
        "sweep": {"case_id": "bad", "worker": f"pid {os.getpid()}",
                  "overrides": [["gain.k", "abc"]], "metrics": {"x_end": row["x_end"]},
                  "metric_notes": [], "instances_reset": 0}}


def test_kept_columns_come_back_with_their_units(packed: tuple[str, bytes]) -> None:
    spec = _spec(packed, variables=None, keep=("integrator.x", "gain.y", "nosuch.column"))
    out = _run(packed, spec, "k", **{"gain.k": "3"})
    results = out["results"]
    assert list(results) == ["time", "integrator.x", "gain.y"]  # an unknown name dropped
    n = np.arange(21)
    assert np.array_equal(results["time"], H * n)  # measured: exact
    # measured absolute errors up to 1.4e-17 and 1.1e-16 (rounding); 10x
    assert np.allclose(results["integrator.x"], x_after(n, 3.0), rtol=0, atol=1.4e-16)
    assert np.allclose(results["gain.y"], 3.0 * H * n, rtol=0, atol=1.1e-15)
    assert out["units"] == {"x_end": None, "time": "s", "integrator.x": None, "gain.y": "s"}


def test_record_paths_are_the_clients_own(packed: tuple[str, bytes], tmp_path: Path) -> None:
    """A parameter set's path in the record is the client's file, the system's members
    are relative to its root (not the worker's copies)."""
    ssv = write_ssv(tmp_path / "gain.ssv", {"gain.k": 5.0})
    spec = _spec(packed, parameter_sets=((str(ssv), ssv.read_bytes()),))
    out = _run(packed, spec, "p")
    assert out["row"]["x_end"] == pytest.approx(x_after(20, 5.0), rel=2e-15)
    record = out["record"]
    files = sorted((entry["role"], entry["path"]) for entry in record["files"])
    assert files == [("fmu", "resources/CoGain.fmu"), ("fmu", "resources/CoIntegrator.fmu"),
                     ("fmu", "resources/CoRamp.fmu"), ("parameter-set", str(ssv)),
                     ("ssd", "SystemStructure.ssd")]
    assert sorted(entry["path"] for entry in record["fmus"]) == [
        "resources/CoGain.fmu", "resources/CoIntegrator.fmu", "resources/CoRamp.fmu"]
    origins = {(p["component"], p["variable"]): p["origin"] for p in record["parameters"]}
    assert origins[("gain", "k")] == "gain.ssv:2 parameter 'gain.k'"


def test_client_paths_leave_other_entries_alone(packed: tuple[str, bytes],
                                                tmp_path: Path) -> None:
    kept = _kept(packed, _spec(packed))
    root = kept.ssd.parent.resolve()
    record = {"files": [{"path": str(root / "a" / "b.ssv")}, {"path": "/elsewhere/c.ssv"},
                        {"path": None}, {"role": "x"}],
              "fmus": [{"path": str(root / "resources" / "CoGain.fmu")}]}
    sweep_worker._client_paths(record, kept)
    assert record == {"files": [{"path": "a/b.ssv"}, {"path": "/elsewhere/c.ssv"},
                                {"path": None}, {"role": "x"}],
                      "fmus": [{"path": "resources/CoGain.fmu"}]}


def test_a_metric_the_run_cannot_evaluate_fails_the_case(packed: tuple[str, bytes]) -> None:
    spec = _spec(packed, metrics=(parse_metric("s_end=final(integrator.steps)"),
                                  parse_metric("x_end=final(integrator.x)")))
    out = _run(packed, spec, "m", **{"gain.k": "1"})
    row = out["row"]
    # the run itself completed with a warning; the case failed, and says so in both
    assert row["status"] == "failed" and row["verdict"] == "failed"
    assert row["error"] == ("--metric: metric 's_end': unknown column 'integrator.steps' "
                            "(not in this run's results)")
    assert math.isnan(row["s_end"]) and math.isnan(row["x_end"])  # no value at all
    assert out["record"]["status"] == "failed" and out["record"]["verdict"] == "failed"
    assert out["record"]["verdict_reasons"]  # the run's own reasons are kept
    assert out["record"]["error"] == row["error"]


def test_a_metric_beyond_an_early_end_is_nan_with_a_note(packed: tuple[str, bytes]) -> None:
    spec = _spec(packed, metrics=(parse_metric("late=at(integrator.x, 0.15)"),
                                  parse_metric("early=at(integrator.x, 0.03)")))
    out = _run(packed, spec, "n", **{"integrator.fail_at": "0.05"})
    row = out["row"]
    assert math.isnan(row["late"])
    assert row["early"] == pytest.approx(x_after(3, 2.0), rel=2e-15)
    notes = out["record"]["sweep"]["metric_notes"]
    assert len(notes) == 1 and "'late'" in notes[0]
    assert row["verdict_reasons"].endswith(f"; 1 system check warning; {notes[0]}")
    assert out["record"]["sweep"]["metrics"]["early"] == row["early"]


def test_a_read_set_that_changed_makes_new_instances(packed: tuple[str, bytes]) -> None:
    """Every output recorded in the second case: the integrator reads one more output
    (``steps``) and gets a new instance; the ramp and the gain are reset."""
    _run(packed, _spec(packed), "a", **{"gain.k": "1"})
    kept = _kept(packed, _spec(packed))
    before = dict(kept.slaves)
    out = _run(packed, _spec(packed, variables=None), "b", **{"gain.k": "1"})
    assert out["record"]["sweep"]["instances_reset"] == 2
    assert kept.slaves["ramp"] is before["ramp"] and kept.slaves["gain"] is before["gain"]
    assert kept.slaves["integrator"] is not before["integrator"]
    assert not before["integrator"].instantiated  # the replaced one was freed
    assert out["row"]["x_end"] == pytest.approx(x_after(20, 1.0), rel=2e-15)


def test_a_refused_terminate_starts_the_next_case_afresh(packed: tuple[str, bytes],
                                                        monkeypatch: pytest.MonkeyPatch
                                                        ) -> None:
    spec = _spec(packed)
    _run(packed, spec, "a", **{"gain.k": "1"})
    kept = _kept(packed, spec)

    def refuse() -> None:
        raise RuntimeError("fmi2Terminate refused")

    monkeypatch.setattr(kept.slaves["gain"], "end_case", refuse)
    out = _run(packed, spec, "b", **{"gain.k": "1"})
    assert out["row"]["status"] == "completed"  # the case itself was fine
    assert kept.slaves == {}
    after = _run(packed, spec, "c", **{"gain.k": "1"})
    assert after["record"]["sweep"]["instances_reset"] == 0


def test_an_unexpected_failure_is_the_cases_one_line_error(packed: tuple[str, bytes],
                                                          monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    def broken(*args: Any) -> None:
        raise KeyError("line one\nline two")

    monkeypatch.setattr(sweep_worker, "simulate_kept", broken)
    out = _run(packed, _spec(packed), "u")
    assert out["row"]["error"] == "KeyError: 'line one\\nline two'"
    assert out["row"]["status"] == "failed"


def test_kept_systems_are_keyed_by_the_system_and_its_sets(
        packed: tuple[str, bytes], tmp_path: Path) -> None:
    spec = _spec(packed)
    first = _kept(packed, spec)
    assert _kept(packed, spec) is first
    sets = []
    for k in range(KEPT_SYSTEMS):
        ssv = write_ssv(tmp_path / f"s{k}.ssv", {"gain.k": float(k)})
        sets.append(_spec(packed, parameter_sets=((str(ssv), ssv.read_bytes()),)))
    kept = [_kept(packed, s) for s in sets[:-1]]
    assert len({id(k) for k in [first, *kept]}) == KEPT_SYSTEMS
    assert first.folder.is_dir()
    assert kept[0].parameter_sets[0].name == "s0.ssv"
    assert kept[0].parameter_sets[0].read_bytes() == sets[0].parameter_sets[0][1]
    newest = _kept(packed, sets[-1])  # one more: the oldest is dropped and removed
    assert len(sweep_worker._KEPT) == KEPT_SYSTEMS
    assert not first.folder.exists()
    assert list(sweep_worker._KEPT.values()) == [*kept, newest]


def test_release_frees_the_idle_systems_of_a_digest_only(packed: tuple[str, bytes],
                                                         tmp_path: Path) -> None:
    spec = _spec(packed)
    ssv = write_ssv(tmp_path / "s.ssv", {"gain.k": 4.0})
    idle = _kept(packed, spec)
    busy = _kept(packed, _spec(packed, parameter_sets=((str(ssv), ssv.read_bytes()),)))
    other = _kept(packed, _spec(packed, digest="0" * 64))
    _run(packed, spec, "a", **{"gain.k": "1"})
    instance = idle.slaves["gain"]
    with busy.lock:  # a case still running on it
        release_kept(spec.digest)
    assert list(sweep_worker._KEPT.values()) == [busy, other]
    assert not idle.folder.exists() and idle.slaves == {}
    assert not instance.instantiated
    assert busy.folder.is_dir() and not busy.lock.locked()
    SystemPlugin("p", spec.digest, b"").teardown(worker=None)  # the plugin's removal
    assert list(sweep_worker._KEPT.values()) == [other]


def test_the_system_bytes_come_from_the_workers_plugin(packed: tuple[str, bytes],
                                                       monkeypatch: pytest.MonkeyPatch
                                                       ) -> None:
    import distributed

    spec = _spec(packed)
    plugin = SystemPlugin(spec.plugin, spec.digest, packed[1])
    assert (plugin.name, plugin.digest, plugin.data) == (spec.plugin, spec.digest, packed[1])
    plugin.setup(worker=None)
    assert sweep_worker._KEPT == {}  # unpacked by the first case only
    worker = SimpleNamespace(plugins={spec.plugin: plugin}, address="tcp://127.0.0.1:4567")
    monkeypatch.setattr(distributed, "get_worker", lambda: worker)
    assert system_bytes(spec) == packed[1]
    out = run_case(spec, "w", (("gain.k", "1"),))  # no data: the plugin's
    assert out["row"]["worker"] == out["record"]["sweep"]["worker"] == "tcp://127.0.0.1:4567"
    assert out["row"]["status"] == "completed"
    worker.plugins.clear()
    with pytest.raises(RuntimeError, match=f"^this worker has no system plugin for "
                                           f"{re.escape(spec.name)}$"):
        system_bytes(spec)


def test_a_hung_call_fails_its_case_by_the_step_timeout(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch
                                                        ) -> None:
    """CoHazard sleeps (in short naps) in the step that ends at 0.5 s; the watchdog
    raises into this thread and the case fails naming the call."""
    from tests.support.hazard_runs import hazard_system

    system = tmp_path / "hazard"
    hazard_system(system)
    monkeypatch.setenv("COHAZARD_SLEEP_STEP", "60")
    monkeypatch.setenv("COHAZARD_AT", "0.5")
    packed = _packed(system)
    # 1 s: far above any other call of the run, even on a loaded machine
    spec = _spec(packed, step_timeout=1.0, variables=None,
                 metrics=(parse_metric("y_end=final(hazard.y)"),))
    out = run_case(spec, "h", (), data=packed[1])
    row = out["row"]
    assert row["status"] == "failed"
    assert row["error"] == ("component 'hazard' failed at t = 0.49 s: fmi2DoStep did not "
                            "return within --step-timeout 1 s")
    assert row["end_time"] == pytest.approx(0.49, abs=1e-12)
    assert row["y_end"] == pytest.approx(0.49, abs=1e-12)  # y = t up to the last row
    assert all(t.name != "orchestrate-sweep-watchdog" for t in threading.enumerate())


def test_the_timeout_message_names_the_call() -> None:
    assert sweep_worker._timeout_message(("motor", 1.25, "fmi2DoStep"), 0.5) == (
        "component 'motor' failed at t = 1.25 s: fmi2DoStep did not return within "
        "--step-timeout 0.5 s")


def test_outside_a_worker_the_address_is_the_process_id() -> None:
    assert sweep_worker._worker_address() == f"pid {os.getpid()}"


def test_the_specs_stop_time_step_and_algorithm_reach_the_run(packed: tuple[str, bytes]
                                                              ) -> None:
    spec = _spec(packed, stop_time=0.1, step_size=0.02, algorithm="jacobi")
    out = _run(packed, spec, "s", **{"gain.k": "1"})
    record = out["record"]
    assert (record["stop_time"], record["step_size"], record["algorithm"]) == (
        0.1, 0.02, "jacobi")
    assert out["row"]["steps"] == 5
    assert out["row"]["end_time"] == pytest.approx(0.1, abs=1e-12)
    # Jacobi: each step integrates the gain's output at the step's start, k t_j (Gauss-
    # Seidel: at its end), so x_n = k h^2 n (n - 1) / 2 (measured relative error 0).
    assert out["row"]["x_end"] == pytest.approx(0.02**2 * 5 * 4 / 2, rel=2e-15)


def test_a_system_without_warnings_has_no_first_warning(tmp_path: Path) -> None:
    from tests.support.hazard_runs import hazard_system

    system = tmp_path / "plain"
    hazard_system(system)
    packed = _packed(system)
    spec = _spec(packed, variables=None, metrics=(), stop_time=0.1)
    row = run_case(spec, "p", (), data=packed[1])["row"]
    assert (row["status"], row["verdict"], row["warnings"], row["first_warning"]) == (
        "completed", "passed", 0, "")


def test_a_refused_reset_names_fmi2reset(packed: tuple[str, bytes],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    from fmpy.fmi1 import FMICallException

    spec = _spec(packed)
    _run(packed, spec, "a", **{"gain.k": "1"})
    kept = _kept(packed, spec)

    def refuse() -> None:
        raise FMICallException("fmi2Reset", 3)

    monkeypatch.setattr(kept.slaves["gain"].fmu, "reset", refuse)
    row = _run(packed, spec, "b", **{"gain.k": "1"})["row"]
    assert row["status"] == "failed"
    assert row["error"] == "component 'gain' failed to initialize: fmi2Reset returned error"
    assert kept.slaves == {}  # freed after the failure


class _Stopping:
    """A stand-in for the watchdog's stop event: ``wait`` returns False ``polls`` times
    (a poll each), then True (stop), recording the timeouts it was given."""

    def __init__(self, polls: int) -> None:
        self.polls = polls
        self.timeouts: list[float] = []

    def wait(self, timeout: float) -> bool:
        self.timeouts.append(timeout)
        return len(self.timeouts) > self.polls

    def set(self) -> None:  # pragma: no cover - not called by run()
        pass


def _watch(monkeypatch: pytest.MonkeyPatch, limit: float, clock: list[float],
           calls: list[Any]) -> tuple[sweep_worker._CallWatchdog, _Stopping, list[Any]]:
    """Run the watchdog's loop in this thread on a scripted clock and scripted calls."""
    from orchestrator import interrupts

    raised: list[Any] = []
    monkeypatch.setattr(sweep_worker, "time", SimpleNamespace(monotonic=iter(clock).__next__))
    monkeypatch.setattr(interrupts, "slave_call_on", lambda frame: calls.pop(0))
    monkeypatch.setattr(sweep_worker, "ctypes", SimpleNamespace(
        c_ulong=lambda v: ("ulong", v), py_object=lambda o: ("object", o),
        pythonapi=SimpleNamespace(PyThreadState_SetAsyncExc=lambda *a: raised.append(a))))
    watchdog = sweep_worker._CallWatchdog(limit, 12345)
    stopping = _Stopping(len(calls))
    watchdog.stopping = stopping  # type: ignore[assignment]
    watchdog.run()
    return watchdog, stopping, raised


def test_the_watchdog_fires_once_one_call_lasts_longer_than_the_limit(
        monkeypatch: pytest.MonkeyPatch) -> None:
    slave = SimpleNamespace(name="gain", time=0.25)
    a, b, c = object(), object(), object()
    # Polls at 1.0 (call a), 1.25 (none), 1.5 (b), 2.0 (c: another call), 2.5 (c for
    # exactly the limit: not longer), 2.75 (c for 0.75 s: fires).
    clock = [0.0, 1.0, 1.25, 1.5, 2.0, 2.5, 2.75, 3.0]
    calls = [(a, slave, "fmi2DoStep"), None, (b, slave, "fmi2DoStep"),
             (c, slave, "fmi2GetReal"), (c, slave, "fmi2GetReal"),
             (c, slave, "fmi2GetReal"), (c, slave, "fmi2GetReal")]
    watchdog, stopping, raised = _watch(monkeypatch, 0.5, clock, calls)
    assert watchdog.fired == ("gain", 0.25, "fmi2GetReal")
    assert raised == [(("ulong", 12345), ("object", sweep_worker._StepTimeout))]
    assert stopping.timeouts == [0.125] * 6  # limit / 4; it returned after firing
    assert len(calls) == 1


def test_the_watchdog_stops_without_firing_and_polls_within_bounds(
        monkeypatch: pytest.MonkeyPatch) -> None:
    slave = SimpleNamespace(name="gain", time=0.0)
    a = object()
    watchdog, stopping, raised = _watch(monkeypatch, 0.5, [0.0, 1.0, 1.5],
                                        [(a, slave, "fmi2DoStep"), (a, slave, "fmi2DoStep")])
    assert watchdog.fired is None and raised == []
    assert stopping.timeouts == [0.125] * 3
    for limit, poll in ((10.0, 0.5), (0.02, 0.01)):
        _, stopping, _ = _watch(monkeypatch, limit, [0.0], [])
        assert stopping.timeouts == [poll]


def test_a_set_of_the_same_bytes_at_another_path_is_named_by_its_own_path(
        packed: tuple[str, bytes], tmp_path: Path) -> None:
    """Two sweeps on one long-lived worker (an external cluster) with equal parameter-set
    files at different paths: each case's record names its own sweep's file (the
    worker once reused the first sweep's copy, named and recorded as the first file)."""
    first = write_ssv(tmp_path / "first.ssv", {"gain.k": 5.0})
    (tmp_path / "other").mkdir()
    second = tmp_path / "other" / "second.ssv"
    second.write_bytes(first.read_bytes())
    records = []
    for ssv in (first, second):
        spec = _spec(packed, parameter_sets=((str(ssv), ssv.read_bytes()),))
        records.append(_run(packed, spec, "p")["record"])
    for ssv, record in zip((first, second), records):
        files = [entry["path"] for entry in record["files"]
                 if entry["role"] == "parameter-set"]
        assert files == [str(ssv)]
        origins = {(p["component"], p["variable"]): p["origin"] for p in record["parameters"]}
        assert origins[("gain", "k")] == f"{ssv.name}:2 parameter 'gain.k'"
