"""The client side of a sweep (orchestrator.study.sweep) in-process, without a cluster.

:func:`orchestrator.sweep` runs here with its dask step (``_execute``) replaced by one
that runs each case with :func:`orchestrator.study.worker.run_case` in this process and
collects it as ``_execute`` does; what reaches the cluster and what it sends back is
tested on real clusters in tests/test_sweep.py. The chain ramp -> gain -> integrator
(h = 0.01 s, stop 0.2 s) ends at ``x = k h^2 20 21 / 2``.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import orchestrator
from orchestrator.errors import UsageError
from orchestrator.study import sweep as sweeps
from orchestrator.study import worker as sweep_worker
from orchestrator.study.cases import Case
from tests.ssp_helpers import (
    write_ssv,
)
from tests.summary_system import gain_chain

H = 0.01


@pytest.fixture(scope="module")
def chain(tmp_path_factory: pytest.TempPathFactory) -> Path:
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


def test_the_manifest_says_what_the_sweep_was(chain: Path, tmp_path: Path,
                                              in_process: list[Any]) -> None:
    ssv = write_ssv(tmp_path / "gain.ssv", {"gain.k": 5.0})
    out = tmp_path / "study"
    table = orchestrator.sweep(chain, grid={"ramp.slope": [1, 2]}, parameter_sets=[ssv],
                               parameters={"integrator.x0": 0.0},
                               metrics=["x_end=final(integrator.x)"], output_dir=out)
    # measured relative error up to 2.2e-16; 10x
    assert list(table["x_end"]) == pytest.approx(
        [s * 5.0 * H**2 * 20 * 21 / 2 for s in (1, 2)], rel=2e-15)
    manifest = json.loads((out / "sweep.json").read_text())
    digest = in_process[0].digest
    assert manifest == {
        "schema": 1,
        "input": {"path": str(chain.resolve()), "kind": "folder", "sha256": digest},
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
def test_a_step_timeout_must_not_be_negative(chain: Path, value: float) -> None:
    with pytest.raises(UsageError) as refused:
        orchestrator.sweep(chain, step_timeout=value)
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


def test_a_folder_holding_a_sweep_needs_resume(chain: Path, tmp_path: Path,
                                               in_process: list[Any]) -> None:
    out = tmp_path / "study"
    orchestrator.sweep(chain, grid={"gain.k": [1]}, output_dir=out)
    with pytest.raises(UsageError) as refused:
        orchestrator.sweep(chain, grid={"gain.k": [1, 2]}, output_dir=out)
    assert str(refused.value) == (f"-o {out}: holds a sweep already (cases.parquet); give "
                                  "--resume to continue it or choose another folder")
    ran: list[str] = []
    again = orchestrator.sweep(chain, grid={"gain.k": [1, 2]}, output_dir=out, resume=True,
                               on_case=lambda row: ran.append(row["gain.k"]))
    assert ran == [2.0] and list(again["gain.k"]) == [1.0, 2.0]
