"""Start-up cost of ``orchestrate``: process start, imports and a 10-ms run, against
``python -c pass`` measured in the same run.

Every command runs in a fresh process (``subprocess.run``, output discarded, working
folder the repository root), interleaved round-robin ``--repeats`` times (default 10);
the figure is the wall time from spawn to exit, median and best, and its ratio to
``python -c pass`` of the same run (median to median, best to best). The commands:

* ``python -c pass``: the interpreter alone (with this virtual environment's ``site``);
* ``python -c "import orchestrator"`` and ``python -c "import orchestrator.cli"``;
* ``orchestrate --help`` (imports, entry points of the plugins, the parser);
* ``orchestrate validate --no-initialize ARCHIVE`` (static checks) and
  ``orchestrate validate ARCHIVE`` (every FMU instantiated and initialized);
* ``orchestrate ARCHIVE --stop-time 0.01 -q -o TMP/run.csv``: a 10-ms run at the
  archive's default step (the SSD's), CSV and run record written.

Python's bytecode cache: the children write and read it in a temporary folder
(``PYTHONPYCACHEPREFIX``; the warm-up round fills it), as an installed package does
after its first run. ``--help`` and the 10-ms run are measured once more with
``PYTHONDONTWRITEBYTECODE=1`` and no cache, where every process compiles the
orchestrator's modules again (the setting of some sandboxes and CI images). The FMU
cache (:mod:`orchestrator.cache`) lives in the same temporary folder (the warm-up round
fills it); ``validate`` and the 10-ms run are measured once more with it switched off
(``ORCHESTRATE_CACHE_DIR=off``: every process checks and parses the FMUs). A child
killed by a signal (pythonfmu's runtime has been seen to abort at exit with
"corrupted double-linked list") is counted and its sample taken again.

ARCHIVE is arm2 built from ssp/arm2 into a temporary folder (``arm2.build.build_ssp``),
so no run rebuilds or touches ``ssp/arm2.ssp``; ``orchestrate ssp/arm2.ssp`` pays in
addition the check that the archive is current (the SHA-256 of its sources), timed in
this process against the real archive (read only).

Then ``python -X importtime`` of ``--help`` and of the 10-ms run: the total import
time, the own time per top-level package and the slowest modules (cumulative), and
which of the heavy optional packages (matplotlib, pandas, dask, distributed, scipy,
pyarrow) each command imports.

Run from the repository root::

    python -m benchmarks.bench_startup [--repeats 10] [--json startup.json]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import REPO, best, fmt, machine_facts, median, table, write_json

# Imported only by the commands that use them (orchestrator's lazy imports); numpy,
# lxml and fmpy are needed by every command that opens an SSP.
HEAVY = ("matplotlib", "pandas", "dask", "distributed", "scipy", "pyarrow")
WATCHED = HEAVY + ("numpy", "lxml", "fmpy", "pythonfmu")
_IMPORT_LINE = re.compile(r"^import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)\s*$")


def orchestrate_command() -> list[str]:
    """The ``orchestrate`` console script of this interpreter, else ``-m orchestrator.cli``."""
    script = Path(sys.executable).parent / "orchestrate"
    return [str(script)] if script.is_file() else [sys.executable, "-m", "orchestrator.cli"]


def environments(tmp: Path) -> tuple[dict[str, str], dict[str, str]]:
    """(with a bytecode cache in ``tmp``, without any bytecode cache) for the children."""
    base = {k: v for k, v in os.environ.items()
            if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")}
    base["PYTHONFAULTHANDLER"] = "1"  # a child that aborts prints where it was
    # The FMU cache of orchestrator.cache in the run's own folder: filled by the warm-up.
    base["ORCHESTRATE_CACHE_DIR"] = str(tmp / "fmu-cache")
    cached = {**base, "PYTHONPYCACHEPREFIX": str(tmp / "pycache")}
    uncached = {**base, "PYTHONDONTWRITEBYTECODE": "1"}
    return cached, uncached


def commands(archive: Path, tmp: Path) -> dict[str, list[str]]:
    py, orch = sys.executable, orchestrate_command()
    return {
        "python -c pass": [py, "-c", "pass"],
        "python -c 'import orchestrator'": [py, "-c", "import orchestrator"],
        "python -c 'import orchestrator.cli'": [py, "-c", "import orchestrator.cli"],
        "orchestrate --help": orch + ["--help"],
        "orchestrate validate --no-initialize": orch + ["validate", "--no-initialize",
                                                        str(archive)],
        "orchestrate validate": orch + ["validate", str(archive)],
        "orchestrate run, 10 ms": orch + [str(archive), "--stop-time", "0.01", "-q",
                                          "-o", str(tmp / "run.csv")],
    }


def timed_run(argv: Sequence[str], env: dict[str, str], crashes: list[str],
              attempts: int = 3) -> float:
    """Wall time [s] of one command in a fresh process. A child killed by a signal is
    noted in ``crashes`` and run again; any other non-zero exit stops the benchmark."""
    for _ in range(attempts):
        start = time.perf_counter()
        done = subprocess.run(argv, cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, check=False)
        wall = time.perf_counter() - start
        if done.returncode == 0:
            return wall
        message = done.stderr.decode(errors="replace").strip()
        if done.returncode > 0:
            raise SystemExit(f"{' '.join(argv)}: exit {done.returncode}: {message[-300:]}")
        crashes.append(f"signal {-done.returncode}: {message[-2000:]}")
    raise SystemExit(f"{' '.join(argv)}: killed by a signal {attempts} times: {crashes[-1]}")


def import_times(argv: Sequence[str], env: dict[str, str]) -> list[tuple[int, int, int, str]]:
    """``-X importtime`` of a command: (own µs, cumulative µs, depth, module) per import."""
    if argv[0] != sys.executable:  # the console script is a Python file
        argv = [sys.executable, *argv]
    done = subprocess.run([argv[0], "-X", "importtime", *argv[1:]], cwd=REPO, env=env,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, check=False)
    rows = []
    for line in done.stderr.decode(errors="replace").splitlines():
        match = _IMPORT_LINE.match(line)
        if match:
            own, cumulative, indent, name = match.groups()
            rows.append((int(own), int(cumulative), (len(indent) - 1) // 2, name))
    return rows


def fastest_imports(argv: Sequence[str], env: dict[str, str], repeats: int
                    ) -> list[tuple[int, int, int, str]]:
    """:func:`import_times` ``repeats`` times; per module the smallest own and cumulative
    time (the machine's noise only ever adds)."""
    runs = [import_times(argv, env) for _ in range(repeats)]
    fastest: dict[str, list[int]] = {}
    order: list[tuple[int, str]] = []
    for rows in runs:
        for own, cumulative, depth, name in rows:
            if name not in fastest:
                fastest[name] = [own, cumulative]
                order.append((depth, name))
            else:
                fastest[name][0] = min(fastest[name][0], own)
                fastest[name][1] = min(fastest[name][1], cumulative)
    return [(fastest[name][0], fastest[name][1], depth, name) for depth, name in order]


def import_summary(rows: list[tuple[int, int, int, str]], top: int = 12) -> dict[str, Any]:
    """Total import time, own time per top-level package, slowest modules."""
    per_package: dict[str, int] = {}
    for own, _cum, _depth, name in rows:
        package = name.split(".")[0]
        per_package[package] = per_package.get(package, 0) + own
    cumulative = {name: cum for _own, cum, _depth, name in rows}
    return {
        "modules": len(rows),
        "total_ms": sum(cum for _own, cum, depth, _name in rows if depth == 0) / 1e3,
        "packages_ms": {k: v / 1e3 for k, v in sorted(per_package.items(),
                                                      key=lambda kv: -kv[1])[:top]},
        "slowest_ms": {name: cum / 1e3 for _own, cum, _depth, name in
                       sorted(rows, key=lambda r: -r[1])[:top]},
        "watched_ms": {name: cumulative[name] / 1e3 for name in WATCHED if name in cumulative},
    }


def staleness_check_ms(repeats: int = 5) -> float | None:
    """Best wall time [ms] of the check that ``orchestrate ssp/arm2.ssp`` makes before a
    run (is the archive built from the current sources?); read only, never builds."""
    from orchestrator.artifacts import is_current, registered_products

    products = registered_products()
    product = next((p for p in products.values()
                    if Path(p.archive).resolve() == (REPO / "ssp" / "arm2.ssp").resolve()),
                   None)
    if product is None or not Path(product.archive).is_file():
        return None
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        is_current(product.archive, product)
        samples.append(1e3 * (time.perf_counter() - start))
    return best(samples)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--importtime-repeats", type=int, default=3,
                        help="-X importtime runs per command (per module: the fastest)")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    from arm2.build import build_ssp

    payload: dict[str, Any] = {"machine": machine_facts(), "settings": vars(args)}
    print(f"# Start-up of orchestrate ({args.repeats} interleaved repeats, fresh process "
          "each: median and best)\n")
    print("machine: " + ", ".join(f"{k} {v}" for k, v in payload["machine"].items()) + "\n")
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp_name:
        tmp = Path(tmp_name)
        archive = build_ssp(tmp / "arm2.ssp")
        cached, uncached = environments(tmp)
        runs = {name: (argv, cached) for name, argv in commands(archive, tmp).items()}
        for name in ("orchestrate --help", "orchestrate run, 10 ms"):
            runs[f"{name}, no bytecode cache"] = (runs[name][0], uncached)
        for name in ("orchestrate validate", "orchestrate run, 10 ms"):
            runs[f"{name}, FMU cache off"] = (runs[name][0],
                                              {**cached, "ORCHESTRATE_CACHE_DIR": "off"})
        crashes: dict[str, list[str]] = {name: [] for name in runs}
        for name, (argv, env) in runs.items():  # warm-up: page cache, bytecode cache
            timed_run(argv, env, crashes[name])
        samples: dict[str, list[float]] = {name: [] for name in runs}
        for _ in range(args.repeats):
            for name, (argv, env) in runs.items():
                samples[name].append(1e3 * timed_run(argv, env, crashes[name]))
        base = "python -c pass"
        rows = []
        for name, values in samples.items():
            rows.append([f"`{name}`", fmt(median(values), 1), fmt(best(values), 1),
                         f"{median(values) / median(samples[base]):.2f}×",
                         f"{best(values) / best(samples[base]):.2f}×",
                         fmt(median(values) - median(samples[base]), 1)])
        print(table(["command", "median ms", "best ms", "× python -c pass (median)",
                     "× (best)", "− python -c pass, median ms"], rows))
        payload["samples_ms"] = samples
        payload["crashes"] = crashes
        crashed = {name: c for name, c in crashes.items() if c}
        if crashed:
            print("\nChildren killed by a signal (sample taken again): " + "; ".join(
                f"{name}: {len(c)}×" for name, c in crashed.items()))
            first = next(iter(crashed.values()))[0]
            print("\nThe first one's stderr (faulthandler):\n\n```\n" + first + "\n```")
        check = staleness_check_ms()
        payload["staleness_check_ms"] = check
        if check is not None:
            print(f"\nThe check that ssp/arm2.ssp is current (run by `orchestrate "
                  f"ssp/arm2.ssp` before it starts): {check:.1f} ms (best of 5, in-process).")
        payload["imports"] = {}
        for name in ("python -c pass", "python -c 'import orchestrator.cli'",
                     "orchestrate --help", "orchestrate validate", "orchestrate run, 10 ms",
                     "orchestrate run, 10 ms, no bytecode cache"):
            summary = import_summary(fastest_imports(*runs[name], args.importtime_repeats))
            payload["imports"][name] = summary
            heavy = [k for k in HEAVY if k in summary["watched_ms"]]
            print(f"\n## `-X importtime` of `{name}` (fastest of {args.importtime_repeats} per "
                  f"module): {summary['modules']} modules, {summary['total_ms']:.0f} ms of "
                  f"imports; heavy optional packages imported: {', '.join(heavy) or 'none'}\n")
            print(table(["package (own time of all its modules)", "ms"],
                        [[k, fmt(v, 1)] for k, v in summary["packages_ms"].items()]))
            print()
            print(table(["module (cumulative)", "ms"],
                        [[k, fmt(v, 1)] for k, v in summary["slowest_ms"].items()]))
    write_json(args.json, payload)


if __name__ == "__main__":
    main()
