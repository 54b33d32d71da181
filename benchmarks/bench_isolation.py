"""Cost of ``--isolate`` (the run in a child process) against the same run in-process.

On the arm2 SSP (built from ssp/arm2 into a temporary folder) at h = 1 ms, each mode
runs to a short and a long stop time, interleaved round-robin ``--repeats`` times; the
observer in this process counts rows (in the isolated mode every row comes from
the child through the shared-memory ring). Per step = (wall(long) - wall(short)) /
(steps(long) - steps(short)), which cancels the fixed costs; the fixed cost (process
start, imports, unpacking, instantiation) is wall(short) - per step × steps(short).

Run from the repository root::

    python -m benchmarks.bench_isolation [--short 1] [--long 4] [--repeats 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

from arm2.build import build_ssp
from benchmarks.common import best, fmt, interleaved, machine_facts, median, table, write_json
from orchestrator.isolation import simulate_isolated
from orchestrator.run import run_ssp
from orchestrator.settings import RunSettings

STEP = 1e-3


class RowCounter:
    """Counts rows; nothing else (the observer cost is the same in both modes)."""

    def __init__(self) -> None:
        self.rows = 0

    def start(self, columns: Any, info: Any) -> None:
        self.rows = 0

    def record(self, time: float, values: Any) -> None:
        self.rows += 1

    def finish(self, summary: Any) -> None:
        pass

    def fail(self, error: Any, summary: Any) -> None:
        pass


def timed(archive: Path, stop: float, isolated: bool) -> float:
    counter = RowCounter()
    settings = RunSettings(stop_time=stop, step_size=STEP)
    start = time.perf_counter()
    if isolated:
        simulate_isolated(archive, settings, [counter])
    else:
        run_ssp(archive, settings, [counter])
    wall = time.perf_counter() - start
    assert counter.rows == round(stop / STEP) + 1, counter.rows
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--short", type=float, default=1.0, help="short stop time [s]")
    parser.add_argument("--long", type=float, default=4.0, help="long stop time [s]")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", help="also write the figures to this file")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_isolation_") as tmp:
        archive = build_ssp(Path(tmp) / "arm2.ssp")
        runners = {f"{mode} {stop:g} s": (lambda stop=stop, iso=mode == "isolated":
                                          timed(archive, stop, iso))
                   for mode in ("in-process", "isolated") for stop in (args.short, args.long)}
        samples = interleaved(args.repeats, runners)
    steps = (round(args.short / STEP), round(args.long / STEP))
    rows, figures = [], {}
    for mode in ("in-process", "isolated"):
        short = samples[f"{mode} {args.short:g} s"]
        long = samples[f"{mode} {args.long:g} s"]
        per_step = [(lo - sh) / (steps[1] - steps[0]) for sh, lo in zip(short, long, strict=True)]
        fixed = [sh - p * steps[0] for sh, p in zip(short, per_step, strict=True)]
        figures[mode] = {"per_step_us_best": 1e6 * min(per_step),
                         "per_step_us_median": 1e6 * median(per_step),
                         "fixed_s_median": median(fixed), "short_wall_best": best(short),
                         "long_wall_best": best(long)}
        rows.append([mode, fmt(1e6 * min(per_step), 1), fmt(1e6 * median(per_step), 1),
                     fmt(median(fixed), 3)])
    base, iso = figures["in-process"], figures["isolated"]
    rows.append(["isolated − in-process",
                 fmt(iso["per_step_us_best"] - base["per_step_us_best"], 1),
                 fmt(iso["per_step_us_median"] - base["per_step_us_median"], 1),
                 fmt(iso["fixed_s_median"] - base["fixed_s_median"], 3)])
    print(table(["arm2, h = 1 ms", "best µs/step", "median µs/step", "fixed cost [s]"], rows))
    write_json(args.json, {"machine": machine_facts(), "figures": figures,
                           "samples": samples, "steps": steps})


if __name__ == "__main__":
    main()
