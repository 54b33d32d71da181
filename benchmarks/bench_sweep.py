"""Sweeps on dask: 2 workers against 1 worker against separate ``orchestrate`` runs,
the per-case overhead, and the workers' memory over many cases.

On the arm2 SSP (built from ssp/arm2 into a temporary folder), ``--cases`` cases of
``--stop-time`` seconds (a grid over the rotation drive's inertia P, so every case is
different) run, in the same invocation and interleaved with nothing else:

1. as ``--cases`` separate ``orchestrate`` processes, one after the other;
2. as one sweep on a LocalCluster of 1 worker;
3. as one sweep on a LocalCluster of 2 workers.

Per-case overhead, from each sweep's table: the case's wall time on its worker minus
the master's run time (``wall_seconds - run_seconds``: unpacking on a worker's first
case, assembling the system with the case's values, resetting the instances, metrics,
the run record), and the idle gap of a worker between two cases (scheduling, the
case's and its row's transfer), both as % of the run time. Memory: the resident set
size of the largest worker process after each finished case of a sweep of
``--memory-cases`` cases on 2 workers, with the instances reset between cases (the
default) and with new instances per case; and, in a fresh process, the RSS over
``--cycles`` renewals of three arm2 instances by fmi2Reset and by re-instantiation.

The same sweep pattern with FMU-free tasks of a case's result size (``dask only``) is
the control: the growth a dask worker shows by itself.

Run from the repository root (the full size takes about 10 minutes on 2 cores)::

    python -m benchmarks.bench_sweep [--cases 40] [--stop-time 15] [--memory-cases 200]
                                     [--memory-stop-time 1] [--only timing|memory]
                                     [--json out.json]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import psutil

from arm2.build import build_ssp
from benchmarks.common import REPO, fmt, machine_facts, table, write_json

# Metrics without windows (any stop time); with 15 s runs the shipped default set.
PLAIN_METRICS = ("peak_U_rotation=max(abs(rotation.U_applied))",
                 "track_err_rotation=max(abs(planner.rotation.q - rotation.q))",
                 "tilt_range=range(body.tilt)")
DEFAULT_METRICS = REPO / "ssp" / "arm2" / "default.metrics"
TIMING = ["worker", "started_at", "wall_seconds", "run_seconds"]  # differ run to run


ROTATION_SET = REPO / "ssp" / "arm2" / "parameters" / "physical" / "rotation.ssv"


def shipped_inertia(path: Path = ROTATION_SET) -> float:
    """The rotation drive's P [kg·m²] as the archive ships it (its bound parameter file,
    read as a run reads it)."""
    from orchestrator.ssp.reader import read_ssv

    for parameter in read_ssv(path).values:
        if parameter.name == "P" and parameter.type == "Real":
            return float(parameter.value)
    raise SystemExit(f"bench_sweep: {path} sets no P")


def inertias(count: int, shipped: float | None = None) -> list[float]:
    """Rotation-drive inertias P of the cases [kg·m²]: ±10 % around the shipped value, so
    that every case is the main job's physics with a different motor."""
    base = shipped_inertia() if shipped is None else shipped
    return [float(f"{base * (0.9 + 0.2 * k / max(count - 1, 1)):.9g}") for k in range(count)]


def separate_runs(archive: Path, values: list[float], stop: float, folder: Path
                  ) -> tuple[float, list[float]]:
    """Wall time [s] of the cases as separate ``orchestrate`` processes one after the
    other, and each run's in-process cost (its run record's ``wall_seconds``)."""
    import json

    started = time.perf_counter()
    for k, value in enumerate(values):
        subprocess.run([sys.executable, "-m", "orchestrator.cli", str(archive), "-q",
                        "--stop-time", repr(stop), "--set", f"rotation.P={value!r}",
                        "-o", str(folder / f"run{k}.csv")], check=False, cwd=REPO,
                       capture_output=True)
    wall = time.perf_counter() - started
    runs = [json.loads((folder / f"run{k}.run.json").read_text())["wall_seconds"]
            for k in range(len(values))]
    return wall, runs


def swept(archive: Path, values: list[float], stop: float, workers: int, folder: Path,
          metrics: dict[str, Any], on_case: Any = None) -> tuple[float, Any]:
    from orchestrator import sweep

    started = time.perf_counter()
    frame = sweep(archive, grid={"rotation.P": values}, stop_time=stop, workers=workers,
                  output_dir=folder, progress=False, on_case=on_case, **metrics)
    return time.perf_counter() - started, frame


def overhead(frame: Any) -> dict[str, float]:
    """Per-case overheads as % of the case's run (stepping) time: inside the worker
    (case wall - run), and between cases (a worker's idle gap from the end of one case
    to the start of its next: scheduling and transfer of the case and its row)."""
    import datetime

    run = frame["run_seconds"].to_numpy()
    case = frame["wall_seconds"].to_numpy()
    in_worker = (case - run) / run * 100
    gaps = []
    starts = [datetime.datetime.fromisoformat(text.replace("Z", "+00:00")).timestamp()
              for text in frame["started_at"]]
    for worker in set(frame["worker"]):
        mine = sorted((s, w) for s, w, name in zip(starts, case, frame["worker"])
                      if name == worker)
        gaps += [b[0] - (a[0] + a[1]) for a, b in zip(mine, mine[1:])]
    gap = statistics.median(gaps) if gaps else 0.0
    return {"in_worker_median_pct": float(statistics.median(in_worker)),
            "in_worker_first_pct": float(in_worker[0]),
            "in_worker_max_pct": float(in_worker.max()),
            "gap_median_s": float(gap),
            "gap_pct": float(gap / statistics.median(run) * 100),
            "run_seconds_median": float(statistics.median(run))}


def cycle_memory(archive: str, mode: str, cycles: int, queue: Any) -> None:
    """In a fresh process: RSS [MiB] before and after ``cycles`` cases' worth of
    instance renewals of three arm2 FMUs (planner, rotation drive, body), by fmi2Reset
    or by fmi2FreeInstance + fmi2Instantiate, each followed by an initialization and
    one step."""
    import zipfile

    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    process = psutil.Process()
    with tempfile.TemporaryDirectory(prefix="bench_cycles_") as tmp:
        slaves = []
        with zipfile.ZipFile(archive) as packed:
            for name, fmu in (("planner", "QuinticPlanner"), ("rotation", "JointMotorRevolute"),
                              ("body", "BodyTilt")):
                folder = Path(tmp) / name
                (Path(tmp) / f"{name}.fmu").write_bytes(packed.read(f"resources/{fmu}.fmu"))
                zipfile.ZipFile(Path(tmp) / f"{name}.fmu").extractall(folder)
                model = read_model_description(str(folder))
                slave = FMU2Slave(guid=model.guid, unzipDirectory=str(folder),
                                  modelIdentifier=model.coSimulation.modelIdentifier,
                                  instanceName=name)
                slave.instantiate()
                slaves.append(slave)
        samples = [process.memory_info().rss / 2**20]
        for _ in range(cycles):
            for slave in slaves:
                if mode == "reset":
                    slave.reset()
                else:
                    slave.fmi2FreeInstance(slave.component)
                    slave.instantiate()
                slave.setupExperiment(startTime=0.0)
                slave.enterInitializationMode()
                slave.exitInitializationMode()
                slave.doStep(0.0, 1e-3)
                slave.terminate()
            samples.append(process.memory_info().rss / 2**20)
        for slave in slaves:
            slave.freeInstance()
    queue.put(samples)


def cycles_rss(archive: Path, mode: str, cycles: int) -> list[float]:
    import multiprocessing

    context = multiprocessing.get_context("spawn")
    queue = context.Queue()
    child = context.Process(target=cycle_memory, args=(str(archive), mode, cycles, queue))
    child.start()
    samples = queue.get(timeout=600)
    child.join()
    return samples


def worker_rss() -> list[int]:
    """RSS [B] of this process's dask worker processes (LocalCluster children)."""
    found = []
    for child in psutil.Process().children(recursive=True):
        try:
            if any("dask" in part or "spawn_main" in part for part in child.cmdline()):
                found.append(child.memory_info().rss)
        except psutil.Error:
            continue
    return found


def _control_task(index: int) -> dict[str, Any]:
    """A dask task without FMUs returning what a case returns in size (a row, units and a
    run record of about 30 kB): the worker's own memory growth per task."""
    time.sleep(0.05)
    record = {"schema": 1, "case": index, "columns": [f"c{k}" for k in range(400)],
              "notes": ["x" * 60] * 300}
    return {"row": {f"m{k}": float(k) for k in range(30)}, "units": {}, "record": record}


def control_rss(count: int) -> list[float]:
    """Largest worker RSS [MiB] after each of ``count`` FMU-free tasks on a fresh
    LocalCluster of 2 worker processes (the sweeps' cluster settings)."""
    from distributed import Client, LocalCluster, as_completed

    samples = []
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        for _ in as_completed(client.map(_control_task, range(count), pure=False)):
            found = worker_rss()
            if found:
                samples.append(max(found) / 2**20)
    return samples


def growth_per_100(rss: list[float]) -> float:
    """RSS growth [MiB per 100 cases] over the second half of a series (after start-up)."""
    half = rss[len(rss) // 2:]
    return (half[-1] - half[0]) / max(len(half) - 1, 1) * 100


def timing(archive: Path, args: argparse.Namespace, tmp_path: Path) -> dict[str, Any]:
    """Separate runs, 1 worker, 2 workers: wall times, speed-ups, overheads (printed)."""
    values = inertias(args.cases)
    metrics = ({"metric_files": [DEFAULT_METRICS]} if args.stop_time >= 15.0
               else {"metrics": PLAIN_METRICS})
    separate, runs = separate_runs(archive, values, args.stop_time, tmp_path)
    in_process = statistics.median(runs)
    one, frame1 = swept(archive, values, args.stop_time, 1, tmp_path / "w1", metrics)
    two, frame2 = swept(archive, values, args.stop_time, 2, tmp_path / "w2", metrics)
    for frame in (frame1, frame2):
        assert (frame["status"] == "completed").all(), frame[["status", "error"]]
    same = frame1.drop(columns=TIMING).equals(frame2.drop(columns=TIMING))
    over1, over2 = overhead(frame1), overhead(frame2)
    print(f"{args.cases} arm2 cases of {args.stop_time:g} s "
          f"(cases 1 and 2 workers give the same table: {same})")
    print(table(["mode", "wall [s]", "per case [s]", "speed-up"], [
        [f"{args.cases} separate orchestrate runs", fmt(separate), fmt(separate / args.cases),
         "1.00"],
        ["sweep, 1 worker", fmt(one), fmt(one / args.cases), fmt(separate / one)],
        ["sweep, 2 workers", fmt(two), fmt(two / args.cases), fmt(separate / two)]]))
    print(f"speed-up 2 workers vs 1 worker: {one / two:.2f}x")
    print(f"a separate run's in-process cost (its run record's wall time), median: "
          f"{in_process:.3f} s; sweep per case / (that / workers): 1 worker "
          f"{one / args.cases / in_process:.3f}, 2 workers "
          f"{two / args.cases / (in_process / 2):.3f}")
    print(table(["per-case overhead", "1 worker", "2 workers"], [
        ["in the worker, median [% of run]", fmt(over1["in_worker_median_pct"]),
         fmt(over2["in_worker_median_pct"])],
        ["in the worker, first case [%]", fmt(over1["in_worker_first_pct"]),
         fmt(over2["in_worker_first_pct"])],
        ["between cases (scheduling, transfer) [% of run]", fmt(over1["gap_pct"]),
         fmt(over2["gap_pct"])],
        ["run (stepping) time, median [s]", fmt(over1["run_seconds_median"]),
         fmt(over2["run_seconds_median"])]]))
    return {"cases": args.cases, "stop_time": args.stop_time,
            "separate_s": separate, "one_worker_s": one, "two_workers_s": two,
            "in_process_run_s": runs, "in_process_run_median_s": in_process,
            "per_case_vs_in_process": {"1": one / args.cases / in_process,
                                       "2": two / args.cases / (in_process / 2)},
            "speedup_two_vs_one": one / two, "speedup_two_vs_separate": separate / two,
            "speedup_one_vs_separate": separate / one, "tables_identical": same,
            "overhead_one_worker": over1, "overhead_two_workers": over2}


def memory(archive: Path, args: argparse.Namespace, tmp_path: Path) -> dict[str, Any]:
    """Instance renewals in one process, worker RSS over a sweep, the dask control."""
    renewals = {mode: cycles_rss(archive, mode, args.cycles)
                for mode in ("reset", "instantiate")}
    memory_values = inertias(args.memory_cases)
    series: dict[str, list[float]] = {}
    for reuse in (True, False):  # reset instances (the default) / new ones per case
        samples: list[list[int]] = []
        swept(archive, memory_values, args.memory_stop_time, 2,
              tmp_path / f"mem{reuse}", {"metrics": PLAIN_METRICS, "reuse": reuse},
              on_case=lambda row, samples=samples: samples.append(worker_rss()))
        series["reset" if reuse else "new instances"] = [max(s) / 2**20
                                                         for s in samples if s]
    series["dask only (no FMUs)"] = control_rss(args.memory_cases)
    result = {
        "memory_cases": args.memory_cases, "memory_stop_time": args.memory_stop_time,
        "cycles": args.cycles,
        "renewal_rss_mib": {mode: {"start": v[0], "after_a_third": v[len(v) // 3],
                                   "end": v[-1]} for mode, v in renewals.items()},
        "worker_rss_mib": {mode: {"first": rss[0], "median": statistics.median(rss),
                                  "last": rss[-1], "max": max(rss),
                                  "growth_per_100_second_half": growth_per_100(rss),
                                  "every_100": rss[::100] + [rss[-1]], "series": rss}
                           for mode, rss in series.items() if rss},
    }
    for mode, rss in result["renewal_rss_mib"].items():
        print(f"{args.cycles} renewals of 3 arm2 instances by {mode}: RSS {rss['start']:.1f} "
              f"-> {rss['after_a_third']:.1f} (a third) -> {rss['end']:.1f} MiB")
    for mode, rss in result["worker_rss_mib"].items():
        print(f"worker RSS over {args.memory_cases} cases of {args.memory_stop_time:g} s, "
              f"{mode} (largest worker) [MiB]: after the first case {rss['first']:.1f}, "
              f"median {rss['median']:.1f}, last {rss['last']:.1f}; second half "
              f"{rss['growth_per_100_second_half']:+.2f} MiB per 100 cases; every 100 "
              f"cases: {', '.join(f'{v:.1f}' for v in rss['every_100'])}")
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=40)
    parser.add_argument("--stop-time", type=float, default=15.0)
    parser.add_argument("--memory-cases", type=int, default=200)
    parser.add_argument("--memory-stop-time", type=float, default=1.0)
    parser.add_argument("--cycles", type=int, default=600,
                        help="instance renewals (reset / re-instantiation) of the "
                             "memory micro-measurement")
    parser.add_argument("--only", choices=("timing", "memory"),
                        help="run one part of the benchmark")
    parser.add_argument("--json")
    args = parser.parse_args()
    result: dict[str, Any] = {"machine": machine_facts()}
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        tmp_path = Path(tmp)
        archive = build_ssp(tmp_path / "arm2.ssp")
        if args.only in (None, "timing"):
            result.update(timing(archive, args, tmp_path))
        if args.only in (None, "memory"):
            result.update(memory(archive, args, tmp_path))
    write_json(args.json, result)


if __name__ == "__main__":
    main()
