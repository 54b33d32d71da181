"""Run ``orchestrate`` as a subprocess on the CoHazard test FMU and observe it: marker
files for readiness (never a fixed sleep), exit code, rows, run record, leftover
temporary folders. Shared by tests/orchestrator/test_signals.py and
tests/orchestrator/test_isolation.py."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fmus.build import FmuSource, build_fmu
from tests.support.cfmus import build_c_fmu
from tests.support.ssp_helpers import TEST_FMUS, component, write_ssd

READY_SECONDS = 60.0  # generous: the machine may be loaded
H = 0.01  # communication step [s] of the hazard systems; stop time 2 s


def hazard_system(folder: Path, with_c: bool = False) -> Path:
    """``hazard`` (CoHazard, y = t) and, with ``with_c``, CStatus ``c``; h = 0.01 s."""
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    build_fmu(FmuSource("CoHazard", TEST_FMUS, ()), folder / "resources")
    elements = [component("hazard", "CoHazard")]
    if with_c:
        build_c_fmu(folder / "resources")
        elements.append(component("c", "CStatus"))
    return write_ssd(folder, elements, [], stop_time=2.0, step_size=H)


@dataclass
class Outcome:
    code: int
    stderr: str
    rows: list[list[str]]
    record: dict[str, Any]
    leftovers: list[str]
    markers: set[str]
    seconds: float  # from the signal (or the start) to the exit


def start(system: Path, work: Path, env: dict[str, str], *flags: str) -> subprocess.Popen:
    markers, tmp = work / "markers", work / "tmp"
    markers.mkdir(parents=True)
    tmp.mkdir()
    full_env = {**os.environ, "COHAZARD_DIR": str(markers), "TMPDIR": str(tmp), **env}
    return subprocess.Popen(
        [sys.executable, "-m", "orchestrator.cli", str(system), "-q",
         "-o", str(work / "out.csv"), *flags],
        env=full_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(path: Path, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + READY_SECONDS
    while not path.exists():
        if proc.poll() is not None:
            raise AssertionError(f"exited {proc.returncode} before {path.name}: "
                                 f"{proc.stderr.read() if proc.stderr else ''}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"{path.name} never appeared")
        time.sleep(0.02)


def finish(proc: subprocess.Popen, work: Path, since: float) -> Outcome:
    try:
        _, stderr = proc.communicate(timeout=READY_SECONDS)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise AssertionError("orchestrate did not exit") from None
    seconds = time.monotonic() - since
    out = work / "out.csv"
    rows = [line.split(",") for line in out.read_text().splitlines()] if out.exists() else []
    record_path = out.with_suffix(".run.json")
    record = json.loads(record_path.read_text()) if record_path.exists() else {}
    return Outcome(proc.returncode, stderr, rows, record,
                   sorted(p.name for p in (work / "tmp").iterdir()),
                   {p.name for p in (work / "markers").iterdir()}, seconds)


def signal_at(system: Path, work: Path, signum: int, stage: str, env: dict[str, str],
              *flags: str) -> Outcome:
    """Start a run, send ``signum`` once the FMU has reached ``stage``, collect."""
    proc = start(system, work, env, *flags)
    wait_for(work / "markers" / stage, proc)
    proc.send_signal(signum)
    return finish(proc, work, time.monotonic())


def run_to_end(system: Path, work: Path, env: dict[str, str], *flags: str) -> Outcome:
    proc = start(system, work, env, *flags)
    return finish(proc, work, time.monotonic())


def row_times(outcome: Outcome) -> list[float]:
    return [float(row[0]) for row in outcome.rows[1:]]


SIGNALS = {"SIGINT": (signal.SIGINT, 130), "SIGTERM": (signal.SIGTERM, 143),
           "SIGHUP": (signal.SIGHUP, 129)}
