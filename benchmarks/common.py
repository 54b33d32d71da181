"""Shared helpers of the benchmark scripts: FMU builds into temporary folders,
statistics, machine facts and markdown tables.

Benchmarks are run on demand (``python -m benchmarks.bench_fmus``, ``python -m
benchmarks.bench_orchestrator`` from the repository root), never by the unit tests.
They build everything they run into temporary folders, never into ``build/`` or
``ssp/arm2.ssp``.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import sys
from collections.abc import Callable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
BENCH_FMUS = Path(__file__).resolve().parent / "fmus"

if str(REPO) not in sys.path:  # run as a script: make fmus/, orchestrator/, tests/ importable
    sys.path.insert(0, str(REPO))


def build_bench_fmus(dest: Path) -> dict[str, Path]:
    """Build JointMotor (revolute variant), QuinticPlanner, BodyTilt, EmptySlave into ``dest``."""
    from fmus.build import FmuSource, build_fmu

    # "JointMotor" is the revolute variant: its defaults are the rotation drive's.
    paths = {name: build_fmu(source, dest) for name, source in (
        ("JointMotor", "JointMotorRevolute"), ("QuinticPlanner", "QuinticPlanner"),
        ("BodyTilt", "BodyTilt"))}
    paths["EmptySlave"] = build_fmu(FmuSource("EmptySlave", BENCH_FMUS, ()), dest)
    return paths


def machine_facts() -> dict[str, Any]:
    """What a reader needs to compare figures between machines."""
    facts: dict[str, Any] = {
        "nproc": os.cpu_count(),
        "python": sys.version.split()[0],
        "implementation": platform.python_implementation(),
        "platform": platform.platform(),
        "machine": platform.machine(),
    }
    for package in ("fmpy", "pythonfmu", "numpy"):
        try:
            facts[package] = metadata.version(package)
        except metadata.PackageNotFoundError:  # pragma: no cover
            facts[package] = None
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    facts["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:  # pragma: no cover - not Linux
        pass
    try:
        facts["affinity"] = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        pass
    return facts


def best(samples: Sequence[float]) -> float:
    return min(samples)


def median(samples: Sequence[float]) -> float:
    return statistics.median(samples)


def ratio(value: float | None, base: float | None) -> str:
    if value is None or base is None or base == 0:
        return "—"
    return f"{value / base:.2f}×"


def fmt(value: float | None, digits: int = 2) -> str:
    if value is None:
        return "—"
    return f"{value:.{digits}f}"


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A GitHub markdown table."""
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def write_json(path: str | None, payload: dict[str, Any]) -> None:
    if path:
        Path(path).write_text(json.dumps(payload, indent=1, default=str) + "\n")


def interleaved(repeats: int, runners: dict[str, Callable[[], float]]) -> dict[str, list[float]]:
    """Run every runner ``repeats`` times, round-robin, so slow drifts of a noisy machine
    hit all of them alike; returns the samples per runner."""
    samples: dict[str, list[float]] = {name: [] for name in runners}
    for _ in range(repeats):
        for name, run in runners.items():
            samples[name].append(run())
    return samples
