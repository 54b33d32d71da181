"""The main job before and after: ``orchestrate ssp/arm2.ssp`` of an earlier revision
against this tree's, wall time and accuracy, interleaved in one run.

*Before* is the whole program of a git revision (default ``193e549``: the last main
with the 1-ms default step and the first-order coupling): a worktree of it in a
temporary folder, its FMUs and archive built there by its own ``orchestrate build``,
run by its own orchestrator (``python -m orchestrator.cli`` with that worktree first on
``PYTHONPATH``). *After* is this tree: the archive built from ``ssp/arm2`` into a
temporary folder (``arm2.build.build_ssp``) and this interpreter's ``orchestrate``. Both
run the archive's default experiment (0-15 s, the SSD's step) with ``-q -o``, in fresh
processes, interleaved ``--pairs`` times after one warm-up pair; per run the wall time
from spawn to exit and the children's CPU time (user + system). The ratio before/after
is reported per pair and for the medians.

Python's bytecode cache: like ``bench_startup``, the children write and read it in a
temporary folder (``PYTHONPYCACHEPREFIX``, filled by the warm-up), as an installed
package does after its first run; ``--no-bytecode-cache`` compiles every module in
every process instead (``PYTHONDONTWRITEBYTECODE=1``, some CI images).

Accuracy: each result's largest deviation from the monolithic reference
(``ssp/reference/arm2_ref.csv``) at the instants both have (the reference's 0.01-s grid)
for the inclinometer, the joint positions and the rotation current.

Run from the repository root::

    python -m benchmarks.bench_main_job [--before 193e549] [--pairs 5] [--json main.json]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.bench_startup import orchestrate_command
from benchmarks.common import REPO, fmt, machine_facts, median, table, write_json

#: Columns whose error against the reference is reported: (column, unit).
ACCURACY = (("body.tilt", "deg"), ("rotation.q", "rad"), ("stretch.q", "m"),
            ("rotation.i", "A"))
REFERENCE = REPO / "ssp" / "reference" / "arm2_ref.csv"


def prepare_before(revision: str, tmp: Path) -> tuple[list[str], dict[str, str], Path]:
    """Worktree of ``revision``, its archive built by its own code: (argv prefix,
    environment additions, archive)."""
    tree = tmp / "before"
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree),
                    revision], check=True, capture_output=True)
    env = {"PYTHONPATH": str(tree)}
    subprocess.run([sys.executable, "-m", "orchestrator.cli", "build", "--dest",
                    str(tmp / "before-fmus")], cwd=tree, env={**os.environ, **env},
                   check=True, capture_output=True)
    return [sys.executable, "-m", "orchestrator.cli"], env, tree / "ssp" / "arm2.ssp"


def prepare_after(tmp: Path) -> tuple[list[str], dict[str, str], Path]:
    from arm2.build import build_ssp

    return orchestrate_command(), {}, build_ssp(tmp / "after" / "arm2.ssp")


def timed(argv: list[str], env: dict[str, str], cwd: Path) -> tuple[float, float]:
    """(wall [s], CPU [s] of the child) of one run."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)}: exit {done.returncode}: "
                         f"{done.stderr.decode(errors='replace')[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def errors(result: Path) -> dict[str, float]:
    """Largest |result - reference| per :data:`ACCURACY` column at the common instants."""
    import numpy as np

    from orchestrator.check import read_table

    ref, res = read_table(REFERENCE), read_table(result)
    index = {round(t, 9): k for k, t in enumerate(res.time)}  # last row of a time wins
    rows = [(k, index[round(t, 9)]) for k, t in enumerate(ref.time) if round(t, 9) in index]
    ref_rows, res_rows = np.array([a for a, _ in rows]), np.array([b for _, b in rows])
    return {name: float(np.max(np.abs(res.column(name)[res_rows]
                                      - ref.column(name)[ref_rows])))
            for name, _ in ACCURACY}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", default="193e549", help="git revision of 'before'")
    parser.add_argument("--pairs", type=int, default=5)
    parser.add_argument("--no-bytecode-cache", action="store_true")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_main_") as name:
        tmp = Path(name)
        base = {k: v for k, v in os.environ.items()
                if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")}
        if args.no_bytecode_cache:
            base["PYTHONDONTWRITEBYTECODE"] = "1"
        else:
            base["PYTHONPYCACHEPREFIX"] = str(tmp / "pycache")
        try:
            setups = {"before": prepare_before(args.before, tmp), "after": prepare_after(tmp)}
            runs: dict[str, list[tuple[float, float]]] = {"before": [], "after": []}
            accuracy = {}
            for pair in range(args.pairs + 1):  # pair 0 warms the bytecode cache
                for label, (command, extra, archive) in setups.items():
                    out = tmp / f"{label}.csv"
                    cwd = archive.parent.parent if label == "before" else REPO
                    sample = timed([*command, str(archive), "-q", "-o", str(out)],
                                   {**base, **extra}, cwd)
                    if pair:
                        runs[label].append(sample)
                        print(f"pair {pair} {label:6s} wall {sample[0]:.3f} s, "
                              f"CPU {sample[1]:.3f} s", flush=True)
                    else:
                        accuracy[label] = errors(out)
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force",
                            str(tmp / "before")], check=False, capture_output=True)
    rows = []
    for (wall_b, cpu_b), (wall_a, cpu_a) in zip(runs["before"], runs["after"]):
        rows.append([fmt(wall_b, 3), fmt(wall_a, 3), f"{wall_b / wall_a:.2f}×",
                     fmt(cpu_b, 3), fmt(cpu_a, 3), f"{cpu_b / cpu_a:.2f}×"])
    medians = {label: (median([w for w, _ in samples]), median([c for _, c in samples]))
               for label, samples in runs.items()}
    rows.append(["**median** " + fmt(medians["before"][0], 3), fmt(medians["after"][0], 3),
                 f"**{medians['before'][0] / medians['after'][0]:.2f}×**",
                 fmt(medians["before"][1], 3), fmt(medians["after"][1], 3),
                 f"**{medians['before'][1] / medians['after'][1]:.2f}×**"])
    print(table(["before wall [s]", "after wall [s]", "ratio", "before CPU [s]",
                 "after CPU [s]", "ratio"], rows))
    print(table(["column", f"before ({args.before})", "after"],
                [[f"{name} [{unit}]", f"{accuracy['before'][name]:.3g}",
                  f"{accuracy['after'][name]:.3g}"] for name, unit in ACCURACY]))
    if args.json:
        result: dict[str, Any] = {"machine": machine_facts(), "before": args.before,
                                  "bytecode_cache": not args.no_bytecode_cache,
                                  "runs": runs, "medians": medians, "accuracy": accuracy}
        write_json(args.json, result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
