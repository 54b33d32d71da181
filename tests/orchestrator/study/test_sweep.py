"""Sweeps on real dask clusters (orchestrator.sweep): a LocalCluster of processes, and a
`dask scheduler` with two `dask worker` processes started here; results compared with
the same cases run alone in fresh processes, failures, resume, the command line and
Ctrl-C."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from fmpy.util import read_csv

import orchestrator
from orchestrator import cli
from orchestrator.errors import Interrupted, UsageError
from orchestrator.study import sweep as sweeps
from orchestrator.study import worker as sweep_worker
from orchestrator.study.cases import Case
from orchestrator.study.cli import FAILED_SHOWN, run_sweep
from orchestrator.study.sweep import read_results, read_sweep_table
from tests.support.ssp_helpers import component, connection, inline_parameters, write_ssd, write_ssv
from tests.support.summary_system import build_fmus, gain_chain, system_folder

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[3]
BIN = Path(sys.executable).parent
ARM2_STOP = 0.15  # s: 15 steps of the arm2 system (its 10-ms step)
ARM2_METRICS = ("peak_U=max(abs(rotation.U_applied))", "q_end=final(rotation.q)",
                "tilt_range=range(body.tilt)", "i_int=integral(rotation.i)")


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    """A LocalCluster of two worker processes (one thread each), shared by the tests
    that do not test the sweep's own LocalCluster."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as local:
        yield local.scheduler_address


@pytest.fixture(scope="module")
def chain(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """ramp -> gain -> integrator (step 0.01 s, stop 0.2 s): x_n = k h^2 n (n + 1) / 2;
    ``integrator.fail_at`` > 0 fails the run there, < 0 at initialization."""
    tmp = tmp_path_factory.mktemp("sweep_chain")
    folder = system_folder(tmp, build_fmus(tmp / "fmus"))
    write_ssd(folder, [component("ramp", "CoRamp"),
                       component("gain", "CoGain", bindings=inline_parameters({"k": 2.0})),
                       component("integrator", "CoIntegrator")],
              [connection("ramp.y", "gain.u"), connection("gain.y", "integrator.u")],
              stop_time=0.2, step_size=0.01)
    return folder


def _alone(path: Path, overrides: dict[str, str], out: Path, stop: float) -> np.ndarray:
    """The case run alone by `orchestrate` in a fresh process, every output (its CSV
    round-trips every double exactly)."""
    command = [str(BIN / "orchestrate"), str(path), "-o", str(out), "--stop-time", str(stop),
               "-q"]
    for name, text in overrides.items():
        command += ["--set", f"{name}={text}"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode in (0, 1), done.stderr
    return read_csv(str(out))


def test_local_cluster_cases_equal_the_same_cases_run_alone(arm2_ssp: Path, cluster: str,
                                                            tmp_path: Path) -> None:
    """The sweep's own LocalCluster of 2 processes, 3 cases (both plan orders, two drive
    inertias): a worker runs a case on the instances it reset after another case, and
    every column of every row, and every metric, is bit-identical to the case run alone
    by `orchestrate` in a new process."""
    out = tmp_path / "study"
    cases = [{"planner.order": 3, "rotation.P": 8.0}, {"planner.order": 5, "rotation.P": 11.5},
             {"planner.order": 3, "rotation.P": 11.5}]
    table = orchestrator.sweep(arm2_ssp, cases, metrics=ARM2_METRICS, stop_time=ARM2_STOP,
                               workers=2, output_dir=out, keep_results=True)
    assert list(table["case"]) == [0, 1, 2]
    assert (table["status"] == "completed").all()
    per_worker = Counter(table["worker"])
    assert max(per_worker.values()) >= 2  # a worker ran a case after another one
    reset = []
    # the drives' declared summary values are columns too (their values: below)
    summary = json.loads((out / "sweep.json").read_text())["summary_columns"]
    assert len(summary) == 40 and "rotation.peak_U" in summary
    assert {n: u for n, u in table.attrs["units"].items() if n not in summary} == {
        "planner.order": None, "rotation.P": "kg.m2", "peak_U": "V", "q_end": "rad",
        "tilt_range": "deg", "i_int": "A.s"}
    for row in table.to_dict("records"):
        overrides = {"planner.order": str(row["planner.order"]),
                     "rotation.P": repr(row["rotation.P"])}
        alone = _alone(arm2_ssp, overrides, tmp_path / f"{row['case_id']}.csv", ARM2_STOP)
        kept = read_results(out, row["case_id"])
        assert list(kept.columns) == list(alone.dtype.names[1:])  # every output
        assert len(kept.columns) > 70 and len(kept) == 16  # 0.15 s at the SSD's 10 ms
        assert np.array_equal(kept.index.to_numpy(), alone["time"])
        for name in kept.columns:  # all columns, all rows: bit-identical
            assert np.array_equal(kept[name].to_numpy().astype(float),
                                  alone[name].astype(float)), name
        # The metrics against an independent numpy computation on the lone run.
        assert row["peak_U"] == np.max(np.abs(alone["rotation.U_applied"]))
        assert row["q_end"] == alone["rotation.q"][-1]
        assert row["tilt_range"] == np.ptp(alone["body.tilt"])
        # Trapezoid sums in another order: measured relative difference 0 to 2e-16.
        assert row["i_int"] == pytest.approx(np.trapezoid(alone["rotation.i"],
                                                          alone["time"]), rel=2e-15)
        for name in summary:  # each declared "final": the lone run's last value
            assert row[name] == alone[name][-1], name
        record = json.loads((out / row["run_record"]).read_text())
        assert record["status"] == "completed"
        assert record["sweep"]["case_id"] == row["case_id"]
        reset.append(record["sweep"]["instances_reset"])
        assert record["input"]["sha256"] == hashlib.sha256(arm2_ssp.read_bytes()).hexdigest()
        settings = {(p["component"], p["variable"]): p for p in record["parameters"]}
        assert settings[("rotation", "P")]["value"] == row["rotation.P"]
    # Every case after a worker's first ran on its 6 instances reset (fmi2Reset).
    assert sorted(reset) == [0] * len(per_worker) + [6] * (len(table) - len(per_worker))
    # A metric-only sweep records only the metrics' columns: the same metrics.
    lean = orchestrator.sweep(arm2_ssp, cases, metrics=ARM2_METRICS, stop_time=ARM2_STOP,
                              scheduler=cluster)
    names = [m.split("=")[0] for m in ARM2_METRICS]
    assert lean[["case_id", *names]].equals(table[["case_id", *names]])
    # The files: the same table in Parquet and CSV, units beside.
    stored = read_sweep_table(out)
    pd.testing.assert_frame_equal(stored, table, check_dtype=False)
    assert stored.attrs["units"] == table.attrs["units"]
    csv = pd.read_csv(out / "cases.csv")
    assert list(csv["case_id"]) == list(table["case_id"])
    assert list(csv["peak_U"]) == list(table["peak_U"])  # 17 digits: exact
    assert json.loads((out / "cases.units.json").read_text()) == table.attrs["units"]


def test_failing_cases_are_recorded_and_the_others_complete(chain: Path, cluster: str,
                                                            tmp_path: Path) -> None:
    out = tmp_path / "study"
    # Failures first: a worker's later cases run after it freed the failed instances.
    table = orchestrator.sweep(chain, grid={"integrator.fail_at": [0.05, -1.0, 0.0],
                                            "gain.k": [1, 3]},
                               metrics=["x_end=final(integrator.x)"], scheduler=cluster,
                               output_dir=out)
    assert len(table) == 6
    by_case = {(r["integrator.fail_at"], r["gain.k"]): r for r in table.to_dict("records")}
    h = 0.01
    for k in (1.0, 3.0):
        ok = by_case[(0.0, k)]
        assert ok["status"] == "completed" and ok["error"] == ""
        # x_n = k h^2 n (n + 1) / 2 at n = 20; measured relative error 1e-16 (rounding).
        assert ok["x_end"] == pytest.approx(k * h**2 * 20 * 21 / 2, rel=1e-15)
        failed = by_case[(0.05, k)]
        assert failed["status"] == "failed" and failed["verdict"] == "failed"
        assert failed["error"].startswith("component 'integrator' failed at t = 0.05 s: "
                                          "fmi2DoStep")
        assert "fail_at = 0.05" in failed["error"]
        assert failed["end_time"] == pytest.approx(0.05, abs=1e-12)
        refused = by_case[(-1.0, k)]
        assert refused["status"] == "failed"
        assert refused["error"].startswith("component 'integrator' failed to initialize")
        assert "fail_at = -1.0 must be >= 0" in refused["error"]
        assert np.isnan(refused["x_end"])
        record = json.loads((out / failed["run_record"]).read_text())
        assert record["status"] == "failed" and "fail_at = 0.05" in record["error"]
    assert table.attrs["units"]["integrator.fail_at"] == "s"


def test_resume_runs_only_the_missing_cases(chain: Path, cluster: str,
                                            tmp_path: Path) -> None:
    out = tmp_path / "study"
    ran: list[str] = []
    first = orchestrator.sweep(chain, grid={"gain.k": [1, 2]}, scheduler=cluster,
                               output_dir=out, on_case=lambda row: ran.append(row["case_id"]))
    assert len(ran) == 2
    with pytest.raises(UsageError, match="holds a sweep already .*give --resume"):
        orchestrator.sweep(chain, grid={"gain.k": [1, 2]}, scheduler=cluster,
                           output_dir=out)
    ran.clear()
    second = orchestrator.sweep(chain, grid={"gain.k": [1, 2, 4, 8]}, scheduler=cluster,
                                output_dir=out, resume=True,
                                on_case=lambda row: ran.append(row["case_id"]))
    assert len(ran) == 2 and set(ran).isdisjoint(first["case_id"])
    assert len(second) == 4 and sorted(second["gain.k"]) == [1.0, 2.0, 4.0, 8.0]
    kept = second[second["case_id"].isin(first["case_id"])]
    # The finished rows were kept as they were (the same wall times: not run again).
    assert sorted(kept["wall_seconds"]) == sorted(first["wall_seconds"])
    ran.clear()
    again = orchestrator.sweep(chain, grid={"gain.k": [1, 2, 4, 8]}, scheduler=cluster,
                               output_dir=out, resume=True,
                               on_case=lambda row: ran.append(row["case_id"]))
    assert ran == [] and len(again) == 4
    # A folder whose table has no row (a sweep that ended before its first case, e.g.
    # on a scheduler it could not reach) is not "a sweep already".
    from orchestrator.study.table import CaseTable as _Table

    empty = tmp_path / "empty"
    empty.mkdir()
    _Table(empty, [], {}, [], {}).write(force=True)
    assert len(read_sweep_table(empty)) == 0
    assert len(orchestrator.sweep(chain, grid={"gain.k": [1]}, scheduler=cluster,
                                  output_dir=empty)) == 1
    # Another stop time is another case: nothing is skipped.
    ran.clear()
    orchestrator.sweep(chain, grid={"gain.k": [1, 2]}, scheduler=cluster, output_dir=out,
                       resume=True, stop_time=0.1, on_case=lambda row: ran.append(row))
    assert len(ran) == 2


def test_bad_case_values_are_refused_before_anything_runs(chain: Path, arm2_ssp: Path,
                                                          tmp_path: Path) -> None:
    with pytest.raises(UsageError, match=r"^case 1 \(grid\): planner.order=7 -> "
                                         r"planner.order: value 7 is above the maximum 5$"):
        orchestrator.sweep(arm2_ssp, grid={"planner.order": [3, 7]}, stop_time=0.1,
                           output_dir=tmp_path / "x")
    assert not (tmp_path / "x").exists()
    with pytest.raises(UsageError, match=r"--metric: metric 'm': unknown column 'gain.z'"):
        orchestrator.sweep(chain, grid={"gain.k": [1]}, metrics=["m=max(gain.z)"])
    with pytest.raises(UsageError, match="--resume needs -o DIR"):
        orchestrator.sweep(chain, resume=True)


def _dask(*args: str, log: Path) -> subprocess.Popen:
    return subprocess.Popen([str(BIN / "dask"), *args], stdout=log.open("w"),
                            stderr=subprocess.STDOUT, start_new_session=True)


def _wait_workers(scheduler_file: Path, count: int, timeout: float = 120.0) -> str:
    from distributed import Client

    deadline = time.monotonic() + timeout
    while not scheduler_file.exists():
        assert time.monotonic() < deadline, "the dask scheduler did not start"
        time.sleep(0.2)
    with Client(scheduler_file=str(scheduler_file), timeout="60s") as client:
        client.wait_for_workers(count, timeout=max(1.0, deadline - time.monotonic()))
        return client.scheduler.address


def test_external_scheduler_and_workers_give_the_same_table(chain: Path, cluster: str,
                                                            tmp_path: Path) -> None:
    """`dask scheduler` and two `dask worker` processes (the workers see no file of the
    system: it is shipped): the same table as a LocalCluster's."""
    scheduler_file = tmp_path / "scheduler.json"
    workdir = tmp_path / "workers"
    workdir.mkdir()
    processes = [_dask("scheduler", "--scheduler-file", str(scheduler_file), "--port", "0",
                       "--no-dashboard", log=tmp_path / "scheduler.log")]
    try:
        for k in range(2):
            processes.append(_dask("worker", "--scheduler-file", str(scheduler_file),
                                   "--nthreads", "1", "--no-dashboard",
                                   "--local-directory", str(workdir / str(k)),
                                   log=tmp_path / f"worker{k}.log"))
        address = _wait_workers(scheduler_file, 2)
        grid = {"gain.k": [0.5, 2.0, 3.0], "integrator.fail_at": [0.0, 0.1]}
        metrics = ["x_end=final(integrator.x)", "x_mean=mean(integrator.x)"]
        remote = orchestrator.sweep(chain, grid=grid, metrics=metrics, scheduler=address,
                                    output_dir=tmp_path / "remote")
        local = orchestrator.sweep(chain, grid=grid, metrics=metrics, scheduler=cluster,
                                   output_dir=tmp_path / "local")
        assert len(set(remote["worker"])) == 2
        timing = ["worker", "started_at", "wall_seconds", "run_seconds"]
        pd.testing.assert_frame_equal(remote.drop(columns=timing), local.drop(columns=timing))
        assert (remote["status"] == ["completed", "failed"] * 3).all()
        # By address or by scheduler file: both reach the cluster.
        by_file = orchestrator.sweep(chain, grid={"gain.k": [0.5]}, metrics=metrics,
                                     scheduler=str(scheduler_file))
        assert by_file["x_end"].iloc[0] == remote["x_end"].iloc[0]
    finally:
        for process in reversed(processes):
            with_group = os.getpgid(process.pid) if process.poll() is None else None
            if with_group is not None:
                os.killpg(with_group, signal.SIGTERM)
        for process in processes:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait(timeout=30)


def _orchestrate(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "orchestrate"), *args], capture_output=True, text=True,
                          timeout=timeout, cwd=REPO)


def test_command_line_end_to_end(chain: Path, cluster: str, tmp_path: Path) -> None:
    out = tmp_path / "study"
    done = _orchestrate("sweep", str(chain), "-o", str(out), "--grid", "gain.k=1,2",
                        "--metric", "x_end=final(integrator.x)", "--scheduler", cluster,
                        "--keep-results", "--variables", "integrator.x")
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0] == ("sweep: 2 cases (2 run, 0 already in the "
                                           "table): 2 completed (2 with warnings), 0 failed")
    table = read_sweep_table(out)
    names = sorted(p.name for p in out.iterdir())
    assert names == ["cases.csv", "cases.parquet", "cases.units.json", "report.html",
                     "results", "runs", "sweep.json"]
    assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(
        f"{i}.run.json" for i in table["case_id"])
    assert sorted(p.name for p in (out / "results").iterdir()) == sorted(
        f"{i}.parquet" for i in table["case_id"])
    kept = read_results(out, table["case_id"].iloc[1])
    assert list(kept.columns) == ["integrator.x"]
    assert kept["integrator.x"].iloc[-1] == table["x_end"].iloc[1]
    # A failing case: exit 1, named on stderr, the others complete (a LocalCluster of
    # the command's own).
    done = _orchestrate("sweep", str(chain), "-o", str(tmp_path / "f"), "--grid",
                        "integrator.fail_at=0,0.05", "--workers", "1", "-q")
    assert done.returncode == 1
    assert done.stdout == ""
    assert done.stderr.startswith("orchestrate: case 1 (")
    assert "failed, verdict failed: component 'integrator' failed at t = 0.05 s" in done.stderr
    # Bad input: one line, exit 2, nothing written.
    done = _orchestrate("sweep", str(chain), "-o", str(tmp_path / "bad"), "--grid",
                        "gain.k=1:2")
    assert done.returncode == 2
    assert done.stderr == ("orchestrate: error: case 0 (grid): gain.k=1:2 -> gain.k: value "
                           "'1:2' does not fit type Real\n")
    assert not (tmp_path / "bad").exists()


def test_ctrl_c_keeps_the_finished_cases_and_exits_130(chain: Path, tmp_path: Path) -> None:
    """SIGINT after the first case finished: pending cases cancelled, the finished rows
    kept in the table, the cluster closed, exit 130."""
    out = tmp_path / "study"
    process = subprocess.Popen(
        [str(BIN / "orchestrate"), "sweep", str(chain), "-o", str(out), "--grid",
         "gain.k=0:1:40", "--stop-time", "1.0", "--step-size", "0.0005", "--workers", "1",
         "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 180
        rows = 0
        while rows == 0:
            assert process.poll() is None, process.communicate()
            assert time.monotonic() < deadline, "no case finished in time"
            time.sleep(0.1)
            if (out / "cases.parquet").exists():
                rows = len(read_sweep_table(out))
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 130, stderr
    table = read_sweep_table(out)
    # the last line says what was kept and the command that continues the sweep
    assert stderr.strip().splitlines()[-1] == (
        f"orchestrate: interrupted by SIGINT; {len(table)} case(s) finished in this run are "
        f"kept in {out / 'cases.parquet'}; continue with: orchestrate sweep {chain} -o {out} "
        "--grid gain.k=0:1:40 --stop-time 1.0 --step-size 0.0005 --workers 1 -q --resume")
    assert 1 <= len(table) < 40
    assert (table["status"] == "completed").all()
    assert all((out / path).is_file() for path in table["run_record"])


def test_a_hung_fmi_call_fails_its_case_by_step_timeout(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """CoHazard sleeps 60 s in the step ending at 0.5 s (set through the environment the
    sweep's worker inherits): the case fails by --step-timeout with the call named, its
    rows up to there kept for the metric, and the sweep ends long before the sleep."""
    from tests.support.hazard_runs import hazard_system

    system = tmp_path / "hazard"
    hazard_system(system)
    monkeypatch.setenv("COHAZARD_SLEEP_STEP", "60")
    monkeypatch.setenv("COHAZARD_AT", "0.5")
    started = time.monotonic()
    table = orchestrator.sweep(system, step_timeout=0.5, workers=1,
                               metrics=["y_end=final(hazard.y)"])
    assert time.monotonic() - started < 45
    row = table.iloc[0]
    assert row["status"] == "failed"
    assert row["error"] == ("component 'hazard' failed at t = 0.49 s: fmi2DoStep did not "
                            "return within --step-timeout 0.5 s")
    assert row["end_time"] == pytest.approx(0.49, abs=1e-12)
    assert row["y_end"] == pytest.approx(0.49, abs=1e-12)  # y = t up to the last row


def test_pythonfmu_reset_keeps_what_reinstantiation_renews(arm2_ssp: Path,
                                                           tmp_path: Path) -> None:
    """Why each case gets a fresh instance rather than fmi2Reset (docs/sweeps.md): in
    pythonfmu 0.7.0, fmi2Instantiate executes the slave script again (its class
    statement runs: the FMU base pins one more module namespace, conforming_slave._PINS), while
    fmi2Reset only builds a new object of the class it already has, so state at module
    level survives a reset. Re-instantiation is what a fresh process does."""
    import zipfile

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    with zipfile.ZipFile(arm2_ssp) as archive:
        fmu = tmp_path / "JointMotorRevolute.fmu"
        fmu.write_bytes(archive.read("resources/JointMotorRevolute.fmu"))
    folder = extract(str(fmu), str(tmp_path / "unzipped"))
    model = read_model_description(folder)
    slave = FMU2Slave(guid=model.guid, unzipDirectory=folder, instanceName="motor",
                      modelIdentifier=model.coSimulation.modelIdentifier)
    slave.instantiate()
    try:
        pins = sys.modules["conforming_slave"]._PINS
        before = len(pins)
        slave.reset()
        after_reset = len(pins)
        slave.fmi2FreeInstance(slave.component)
        slave.instantiate()
        after_instantiate = len(pins)
    finally:
        slave.freeInstance()
    assert after_reset - before == 0
    assert after_instantiate - after_reset == 1


def test_case_files_parameter_sets_and_typed_values(chain: Path, arm2_ssp: Path,
                                                    cluster: str, tmp_path: Path) -> None:
    """A case file and a --parameter-set travel to the workers (x_end = k h^2 20 21 / 2
    with k from the set, the ramp's slope from each row); Integer and Boolean values
    sampled by choice() are typed in the table and applied in the run."""
    from tests.support.ssp_helpers import write_ssv

    cases = tmp_path / "cases.csv"
    cases.write_text("ramp.slope\n1\n4\n")
    ssv = write_ssv(tmp_path / "gain.ssv", {"gain.k": 5.0})
    out = tmp_path / "study"
    table = orchestrator.sweep(chain, cases, parameter_sets=[ssv], scheduler=cluster,
                               metrics=["x_end=final(integrator.x)"], output_dir=out)
    assert list(table["ramp.slope"]) == [1.0, 4.0]
    h = 0.01
    for slope, x_end in zip(table["ramp.slope"], table["x_end"]):
        # measured relative error 1e-16 (rounding); 10x
        assert x_end == pytest.approx(slope * 5.0 * h**2 * 20 * 21 / 2, rel=1e-15)
    record = json.loads((out / table["run_record"].iloc[1]).read_text())
    origins = {(p["component"], p["variable"]): p["origin"] for p in record["parameters"]}
    assert origins[("gain", "k")] == "gain.ssv:2 parameter 'gain.k'"
    assert origins[("ramp", "slope")] == "--set ramp.slope=4"
    files = {entry["role"]: entry["path"] for entry in record["files"]}
    assert files["parameter-set"] == str(ssv.resolve())  # the client's file, not a copy
    assert files["ssd"] == "SystemStructure.ssd"
    typed = orchestrator.sweep(arm2_ssp, sample=4, lhs=True, seed=2, stop_time=0.05,
                               distributions={"planner.order": "choice(3,5)",
                                              "rotation.start_at_reference":
                                                  "choice(true,false)"},
                               scheduler=cluster, output_dir=tmp_path / "typed")
    assert str(typed["planner.order"].dtype) == "Int64"
    assert str(typed["rotation.start_at_reference"].dtype) == "boolean"
    assert sorted(typed["planner.order"]) == [3, 3, 5, 5]  # a Latin hypercube: balanced
    assert sorted(typed["rotation.start_at_reference"]) == [False, False, True, True]
    for row in typed.to_dict("records"):
        record = json.loads((tmp_path / "typed" / row["run_record"]).read_text())
        values = {(p["component"], p["variable"]): p["value"] for p in record["parameters"]}
        assert values[("planner", "order")] == row["planner.order"]
        assert values[("rotation", "start_at_reference")] is row[
            "rotation.start_at_reference"]


def test_a_case_that_crashes_its_worker_is_a_failed_row(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """CoHazard reads address 0 at t = 0.5 s (a segmentation fault of the worker
    process): dask restarts the worker and retries on the new ones; when each attempt
    has killed its worker, the case is a failed row and the sweep ends normally."""
    from tests.support.hazard_runs import hazard_system

    system = tmp_path / "hazard"
    hazard_system(system)
    monkeypatch.setenv("COHAZARD_CRASH", "segv")
    monkeypatch.setenv("COHAZARD_AT", "0.5")
    table = orchestrator.sweep(system, workers=1, stop_time=1.0,
                               metrics=["y_end=final(hazard.y)"],
                               output_dir=tmp_path / "study")
    row = table.iloc[0]
    assert row["status"] == "failed" and row["verdict"] == "failed"
    assert row["error"] == ("its worker process died each time it ran the case (a crash "
                            "in an FMU?); dask gave up (KilledWorker)")
    assert np.isnan(row["y_end"]) and row["run_record"] == ""
    assert len(read_sweep_table(tmp_path / "study")) == 1


def test_progress_bar_counts_cases_with_eta_and_failures() -> None:
    import io

    from orchestrator.study.cluster import Progress as _Progress

    stream = io.StringIO()
    bar = _Progress(3, True, stream)
    for failed in (False, True, False):
        bar.update(failed)
    bar.close()
    last = stream.getvalue().split("\r")[-1]
    assert last.startswith("cases: 100%|") and "| 3/3 [" in last and "1 failed]" in last
    assert _Progress(3, None, io.StringIO()).bar is None  # not a terminal: no bar


def test_a_folder_ships_as_its_ssd_and_referenced_files(chain: Path, tmp_path: Path) -> None:
    """The packed folder (its bytes give the case ids) holds the SSD and what it
    references, nothing else: a result file or a sweep's folder beside them changes
    nothing, a changed SSD does."""
    import io
    import shutil
    import zipfile

    from orchestrator.study.inputs import packed_system as _packed

    folder = tmp_path / "sys"
    shutil.copytree(chain, folder)
    name, data = _packed(folder)
    assert name == "sys.ssp"
    with zipfile.ZipFile(io.BytesIO(data)) as packed:
        assert sorted(packed.namelist()) == [
            "SystemStructure.ssd", "resources/CoGain.fmu", "resources/CoIntegrator.fmu",
            "resources/CoRamp.fmu"]
    (folder / "results.csv").write_text("time\n0\n")
    (folder / "study").mkdir()
    (folder / "study" / "cases.csv").write_text("x\n")
    assert _packed(folder) == (name, data)
    assert _packed(folder / "SystemStructure.ssd") == (name, data)
    ssd = folder / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace('stopTime="0.2"', 'stopTime="0.3"'))
    assert _packed(folder)[1] != data


def _worker_log_length() -> int:
    import dask

    return int(dask.config.get("distributed.admin.low-level-log-length"))


@pytest.mark.parametrize(("configured", "expected"), [(None, 10), (250, 250)])
def test_embedded_cluster_workers_keep_short_developer_logs(configured: int | None,
                                                            expected: int) -> None:
    """dask's developer logs at their default length (1000 entries) grow a worker by
    about 2 MiB per 100 cases; the embedded LocalCluster's workers keep 10 entries
    (flat RSS over 800 cases, docs/benchmarks.md), unless the user configured a length."""
    import dask

    from orchestrator.study.cluster import dask_client as _client

    settings = {} if configured is None else {
        "distributed.admin.low-level-log-length": configured}
    with dask.config.set(settings), _client(1, None, 1) as client:
        lengths = set(client.run(_worker_log_length).values())
    assert lengths == {expected}


def test_a_signal_while_a_row_is_recorded_leaves_the_count_and_the_table_equal(
        chain: Path, tmp_path: Path, monkeypatch) -> None:
    """SIGINT while the first finished row is being written (the moment the Ctrl-C test
    hits now and then under load): the sweep stops after that row, and the caller has
    been told of every row the table keeps (the hint's count is the table's)."""
    import signal

    from orchestrator.study import sweep as sweeps

    real_write = sweeps.CaseTable.write

    def write_then_signal(self, force: bool = False) -> None:
        real_write(self, force)
        if not force:
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(sweeps.CaseTable, "write", write_then_signal)
    told: list[dict] = []
    out = tmp_path / "study"
    with pytest.raises(Interrupted):
        orchestrator.sweep(chain, grid=["gain.k=0:1:6"], output_dir=out, workers=1,
                           on_case=told.append, progress=False)
    kept = read_sweep_table(out)
    assert len(kept) == len(told) == 1


# == The client side of a sweep in-process, without a cluster =====================================
# Found by mutation testing.
# The client side of a sweep (orchestrator.study.sweep) in-process, without a cluster.
#
# :func:`orchestrator.sweep` runs here with its dask step (``_execute``) replaced by one
# that runs each case with :func:`orchestrator.study.worker.run_case` in this process and
# collects it as ``_execute`` does; what reaches the cluster and what it sends back is
# tested on real clusters above. The chain ramp -> gain -> integrator
# (h = 0.01 s, stop 0.2 s) ends at ``x = k h^2 20 21 / 2``.


H = 0.01


@pytest.fixture(scope="module")
def inprocess_chain(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return gain_chain(tmp_path_factory.mktemp("sweep_chain"), H)


class _Done:
    """A finished future: its result, or the exception it raises."""

    def __init__(self, outcome: Any) -> None:
        self.outcome = outcome

    def result(self) -> Any:
        if isinstance(self.outcome, BaseException):
            raise self.outcome
        return self.outcome


@pytest.fixture()
def in_process(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[Any]]:
    """sweeps._execute replaced by a loop in this process; yields the specs it got."""
    specs: list[Any] = []

    def execute(todo: Any, data: bytes, spec: Any, table: Any, workers: Any, scheduler: Any,
                progress: Any, on_case: Any, stack: Any) -> None:
        specs.append(spec)
        for case, identifier in todo:
            future = _Done(sweep_worker.run_case(spec, identifier, case.overrides, data=data))
            row = sweeps._collect(future, case, identifier, spec, table, table.folder)
            table.add(row)
            if on_case is not None:
                on_case(row)

    monkeypatch.setattr(sweeps, "_execute", execute)
    yield specs
    for kept in list(sweep_worker._KEPT.values()):
        kept.remove()
    sweep_worker._KEPT.clear()


def test_the_manifest_says_what_the_sweep_was(inprocess_chain: Path, tmp_path: Path,
                                              in_process: list[Any]) -> None:
    ssv = write_ssv(tmp_path / "gain.ssv", {"gain.k": 5.0})
    out = tmp_path / "study"
    table = orchestrator.sweep(inprocess_chain, grid={"ramp.slope": [1, 2]}, parameter_sets=[ssv],
                               parameters={"integrator.x0": 0.0},
                               metrics=["x_end=final(integrator.x)"], output_dir=out)
    # measured relative error up to 2.2e-16; 10x
    assert list(table["x_end"]) == pytest.approx(
        [s * 5.0 * H**2 * 20 * 21 / 2 for s in (1, 2)], rel=2e-15)
    manifest = json.loads((out / "sweep.json").read_text())
    digest = in_process[0].digest
    assert manifest == {
        "schema": 1,
        "input": {"path": str(inprocess_chain.resolve()), "kind": "folder", "sha256": digest},
        "inputs": {"system": digest,
                   "parameter_sets": [sweeps.hashlib.sha256(ssv.read_bytes()).hexdigest()],
                   "start_time": 0.0, "stop_time": 0.2, "step_size": H,
                   "algorithm": "gauss-seidel", "event_times": [], "strict": False},
        "common": [["integrator.x0", "0.0"]], "parameter_sets": [str(ssv.resolve())],
        "metrics": [{"name": "x_end", "expression": "final(integrator.x)"}],
        "metric_set": {"applied": "given", "reason": "given with --metric/--metrics",
                       "files": [], "product": None, "dropped": []},
        "summary_columns": [], "variables": None, "cases": 2, "seed": None, "lhs": False}
    record = json.loads((out / table["run_record"].iloc[0]).read_text())
    assert record["sweep"]["overrides"] == [["integrator.x0", "0.0"], ["ramp.slope", "1"]]


@pytest.mark.parametrize("value", [-1.0, -1e-9])
def test_a_step_timeout_must_not_be_negative(inprocess_chain: Path, value: float) -> None:
    with pytest.raises(UsageError) as refused:
        orchestrator.sweep(inprocess_chain, step_timeout=value)
    assert str(refused.value) == (f"--step-timeout {value!r} must be a number of seconds, "
                                  "at least 0 (0: no limit)")


def _case(index: int = 3) -> Case:
    return Case(index, (("gain.k", "2"), ("integrator.x0", "1.5")), "grid")


def _table(folder: Path | None) -> Any:
    return sweeps.CaseTable(folder, ["gain.k"], {"gain.k": ("Real", None)}, ["m"], {"m": "s"})


def _spec(metrics: tuple[Any, ...] = ()) -> Any:
    from orchestrator.study.metrics import parse_metric

    return sweep_worker.SweepSpec(
        name="s.ssp", digest="d", parameter_sets=(), stop_time=None, step_size=None,
        algorithm=None, event_times=(), strict=False, variables=None,
        metrics=metrics or (parse_metric("m=final(a.x)"),), keep=None, step_timeout=None,
        input_record={})


class KilledWorker(Exception):  # noqa: N818 - named as dask's, which _collect matches
    pass


@pytest.mark.parametrize(("error", "why"), [
    (KilledWorker("x"), "its worker process died each time it ran the case (a crash in "
                        "an FMU?); dask gave up (KilledWorker)"),
    (OSError("lost\nconnection"), "the case's worker failed: OSError: lost connection")])
def test_a_case_whose_worker_failed_is_a_failed_row(error: Exception, why: str,
                                                    tmp_path: Path) -> None:
    table = _table(tmp_path)
    row = sweeps._collect(_Done(error), _case(), "abc", _spec(), table, tmp_path)
    assert row["error"] == why
    assert {k: row[k] for k in ("case", "case_id", "status", "verdict", "gain.k",
                                "run_record")} == {
        "case": 3, "case_id": "abc", "status": "failed", "verdict": "failed", "gain.k": 2.0,
        "run_record": ""}
    assert row["m"] != row["m"]  # NaN
    assert not (tmp_path / "runs").exists()  # no record to write


def test_a_collected_case_writes_its_record_and_results(tmp_path: Path) -> None:
    import numpy as np

    table = _table(tmp_path)
    (tmp_path / "runs").mkdir()
    outcome = {"row": {"case_id": "abc", "status": "completed", "m": 1.5},
               "units": {"m": "s", "time": "s", "a.x": "m"},
               "record": {"status": "completed"},
               "results": {"time": np.array([0.0, 0.5]), "a.x": np.array([1.0, 2.0])}}
    row = sweeps._collect(_Done(outcome), _case(), "abc", _spec(), table, tmp_path)
    assert row["run_record"] == "runs/abc.run.json"
    assert json.loads((tmp_path / "runs" / "abc.run.json").read_text()) == {
        "status": "completed"}
    kept = sweeps.read_results(tmp_path, "abc")
    assert list(kept.index) == [0.0, 0.5] and list(kept["a.x"]) == [1.0, 2.0]
    assert kept.attrs["units"] == {"time": "s", "a.x": "m"}
    table.add(row)
    assert table.frame().attrs["units"] == {"m": "s"}  # parameters' and metrics' only


def test_a_folder_holding_a_sweep_needs_resume(inprocess_chain: Path, tmp_path: Path,
                                               in_process: list[Any]) -> None:
    out = tmp_path / "study"
    orchestrator.sweep(inprocess_chain, grid={"gain.k": [1]}, output_dir=out)
    with pytest.raises(UsageError) as refused:
        orchestrator.sweep(inprocess_chain, grid={"gain.k": [1, 2]}, output_dir=out)
    assert str(refused.value) == (f"-o {out}: holds a sweep already (cases.parquet); give "
                                  "--resume to continue it or choose another folder")
    ran: list[str] = []
    again = orchestrator.sweep(inprocess_chain, grid={"gain.k": [1, 2]}, output_dir=out,
                               resume=True, on_case=lambda row: ran.append(row["gain.k"]))
    assert ran == [2.0] and list(again["gain.k"]) == [1.0, 2.0]


# == `orchestrate sweep`'s parser and its summary, in-process =====================================
# ``orchestrate sweep``'s parser and its summary (orchestrator.study.cli), in-process.
#
# The command-line tests of tests/orchestrator/study/test_sweep.py run ``orchestrate sweep`` in
# subprocesses, which mutation testing does not map; here the parser's options are
# parsed in-process and :func:`run_sweep` runs on a stand-in for
# :func:`orchestrator.study.sweep.sweep` that returns a table of known rows.


def _args(*extra: str) -> Any:
    return cli._parser().parse_args(["sweep", "sys.ssp", "-o", "study", *extra])


def test_typed_options_parse_to_their_types() -> None:
    args = _args("--sample", "4", "--step-timeout", "0.5", "--set", "gain.k=2",
                 "--set", "ramp.slope=1.5", "--metric", "m=max(gain.y)", "--metric",
                 "n=min(gain.y)", "--keep-results", "--parameter-set", "a.ssv",
                 "--parameter-set", "b.ssv")
    assert args.sample == 4
    assert args.step_timeout == 0.5
    assert args.overrides == [("gain.k", "2"), ("ramp.slope", "1.5")]
    assert args.metrics == ["m=max(gain.y)", "n=min(gain.y)"]
    assert args.keep_results is True
    assert args.parameter_sets == [Path("a.ssv"), Path("b.ssv")]
    plain = _args()
    assert (plain.keep_results, plain.overrides, plain.metrics, plain.sample) == (
        False, [], [], None)


def test_keep_results_takes_no_value() -> None:
    args = _args("--keep-results", "--resume")
    assert args.keep_results is True and args.resume is True


def _summary_table(rows: list[dict[str, Any]]) -> pd.DataFrame:
    return pd.DataFrame([{"case": k, "case_id": f"id{k}", "verdict_reasons": "",
                          "error": "", **row} for k, row in enumerate(rows)])


@pytest.fixture()
def fake_sweep(monkeypatch: pytest.MonkeyPatch) -> dict[str, Any]:
    """sweeps.sweep replaced: records its arguments, reports ``ran`` rows through
    ``on_case`` and returns ``table``."""
    state: dict[str, Any] = {"ran": 0, "table": _summary_table([{"status": "completed",
                                                        "verdict": "passed"}])}

    def sweep(path: Any, cases: Any, **kwargs: Any) -> pd.DataFrame:
        state["path"], state["cases"], state["kwargs"] = path, cases, kwargs
        for _ in range(state["ran"]):
            kwargs["on_case"]({})
        return state["table"]

    monkeypatch.setattr(sweeps, "sweep", sweep)
    return state


def test_every_option_reaches_the_sweep(fake_sweep: dict[str, Any]) -> None:
    args = _args("--cases", "c.csv", "--grid", "a.b=1,2", "--sample", "3", "--dist",
                 "a.c=uniform(0,1)", "--lhs", "--seed", "9", "--metric", "m=max(a.x)",
                 "--metrics", "m.txt", "--set", "a.d=4", "--parameter-set", "p.ssv",
                 "--stop-time", "2", "--step-size", "0.01", "--algorithm", "jacobi",
                 "--event-time", "0.5", "--strict", "--step-timeout", "3",
                 "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786", "--resume",
                 "--keep-results", "--variables", "a.x", "-q", "--max-cases", "7",
                 "--derive", "a.e={T}", "--fail-if", "m > 1", "--fail-if", "m < 0")
    assert run_sweep(args) == 0
    assert fake_sweep["path"] == Path("sys.ssp") and fake_sweep["cases"] == Path("c.csv")
    kwargs = dict(fake_sweep["kwargs"])
    assert callable(kwargs.pop("on_case"))
    assert kwargs == {
        "grid": ["a.b=1,2"], "sample": 3, "distributions": ["a.c=uniform(0,1)"],
        "lhs": True, "seed": 9, "metrics": ["m=max(a.x)"], "metric_files": [Path("m.txt")],
        "parameters": [("a.d", "4")], "parameter_sets": [Path("p.ssv")], "stop_time": 2.0,
        "step_size": 0.01, "algorithm": "jacobi", "event_times": [0.5], "strict": True,
        "step_timeout": 3.0, "workers": 2, "scheduler": "tcp://127.0.0.1:8786",
        "output_dir": Path("study"), "resume": True, "keep_results": True,
        "variables": "a.x", "progress": False, "dry_run": False, "max_cases": 7,
        "derive": ["a.e={T}"], "fail_if": ["m > 1", "m < 0"], "default_metrics": True,
            "report": True}
    assert run_sweep(_args()) == 0
    assert fake_sweep["kwargs"]["progress"] is None  # a bar when stderr is a terminal
    assert fake_sweep["kwargs"]["step_timeout"] == 600.0  # the default, not "no limit"
    assert "max_cases" not in fake_sweep["kwargs"]  # the API's own default applies
    assert run_sweep(_args("--dry-run")) == 0 and fake_sweep["kwargs"]["dry_run"] is True
    assert fake_sweep["kwargs"]["lhs"] is False


def test_the_summary_counts_cases_and_names_the_failed_ones(
        fake_sweep: dict[str, Any], capsys: pytest.CaptureFixture[str]) -> None:
    fake_sweep["ran"] = 3
    fake_sweep["table"] = _summary_table([
        {"status": "completed", "verdict": "passed"},
        {"status": "completed", "verdict": "warnings"},
        {"status": "failed", "verdict": "failed", "error": "it broke"},
        {"status": "completed", "verdict": "failed", "verdict_reasons": "too slow"},
        {"status": "completed", "verdict": "passed"}])
    assert run_sweep(_args()) == 1
    out, err = capsys.readouterr()
    assert out.splitlines() == [
        "sweep: 5 cases (3 run, 2 already in the table): 4 completed (1 with warnings, "
        "1 with the verdict failed), 1 failed",
        f"table: {Path('study') / 'cases.parquet'}, {Path('study') / 'cases.csv'}",
        f"report: {Path('study') / 'report.html'}"]
    assert err.splitlines() == [
        "orchestrate: case 2 (id2): failed, verdict failed: it broke",
        "orchestrate: case 3 (id3): completed, verdict failed: too slow"]


@pytest.mark.parametrize("count", [FAILED_SHOWN, FAILED_SHOWN + 2])
def test_at_most_five_failed_cases_are_named(count: int, fake_sweep: dict[str, Any],
                                             capsys: pytest.CaptureFixture[str]) -> None:
    fake_sweep["table"] = _summary_table([{"status": "failed", "verdict": "failed",
                                   "error": f"e{k}"} for k in range(count)])
    assert run_sweep(_args("-q")) == 1
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.splitlines()
    assert lines[:FAILED_SHOWN] == [f"orchestrate: case {k} (id{k}): failed, verdict failed: "
                                    f"e{k}" for k in range(FAILED_SHOWN)]
    more = ["orchestrate: ... 2 more failed cases in the table"] if count > FAILED_SHOWN \
        else []
    assert lines[FAILED_SHOWN:] == more
