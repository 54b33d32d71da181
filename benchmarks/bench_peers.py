"""``orchestrate`` against the C++ co-simulation engines on the same archive: the run and
the whole process, interleaved, on a quiet and on a loaded machine.

Tools (the archive built from the sources into a temporary folder, 15 s, the archive's
10-ms step, the same seven columns recorded every step):

* ``orchestrate``: the command line, ``orchestrate ARCHIVE --variables ... -q -o CSV``;
  its run is the run record's ``wall_seconds`` (instantiate, initialize, step);
* ``ecos``: Ecos through ecospy 0.7.2 (``EcosSimulation(ssp_path=..., step_size=0.01)``,
  ``init(parameter_set="arm2")``) and ``libcosim``: libcosim 0.11.2 through libcosimpy
  0.0.6 (``CosimExecution.from_ssp_file``), each the host program of
  :mod:`benchmarks.hosts` in its own environment; their run is the host program's time
  after its tool is imported (create the simulation, i.e. load and instantiate, then
  initialize and step, writing the CSV).

Every tool runs once per round in a fresh process, the rounds interleaved; the figures
are the medians over the rounds and the ratio of the medians ``orchestrate / tool``.
``--load N`` runs N busy processes (``python -c "while True: pass"``) during the
measurement: a loaded machine. Run from the repository root::

    python -m benchmarks.bench_peers [--rounds 5] [--load 0] [--tools ecos,libcosim]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks import hosts
from benchmarks.common import REPO

#: The columns each tool records every step (as the issue's measurement: seven).
COLUMNS = ("body.tilt", "body.tilt_cross", "body.phi", "rotation.q", "stretch.q",
           "lateral.q", "vertical.q")
#: Runs a host program after importing its tool, and prints the program's time [s].
TIMED = r'''
import importlib, json, runpy, sys, time
importlib.import_module(sys.argv[1])
script = sys.argv[2]
sys.argv = [script, *sys.argv[3:]]
start = time.perf_counter()
runpy.run_path(script, run_name="__main__")
print(json.dumps({"run_s": time.perf_counter() - start}))
'''
PEERS = {"ecos": ("ecos-ssp", "ecospy"), "libcosim": ("libcosim-ssp", "libcosimpy")}


def _orchestrate(ssp: Path, work: Path) -> tuple[float, float]:
    """(process [s], run [s]) of one ``orchestrate`` run."""
    out = work / "orchestrate.csv"
    command = [str(Path(sys.executable).with_name("orchestrate")), str(ssp), "--variables",
               ",".join(COLUMNS), "-q", "-o", str(out)]
    start = time.perf_counter()
    subprocess.run(command, cwd=work, check=True, capture_output=True)
    process = time.perf_counter() - start
    record = json.loads(out.with_suffix(".run.json").read_text())
    return process, record["wall_seconds"]


def _peer(name: str, ssp: Path, work: Path, cache: Path | None) -> tuple[float, float]:
    """(process [s], run [s]) of one run of the peer ``name``."""
    host_name, module = PEERS[name]
    host = hosts.HOSTS[host_name]
    python = hosts.env_python(hosts.ENVIRONMENTS[host.env], cache)
    script, timed = work / f"{name}.py", work / f"{name}_timed.py"
    script.write_text(host.program)
    timed.write_text(TIMED)
    environ = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    command = [str(python), str(timed), module, str(script), str(ssp), repr(hosts.H),
               repr(hosts.STOP), str(work / f"{name}.csv"), *COLUMNS]
    start = time.perf_counter()
    done = subprocess.run(command, cwd=work, env=environ, capture_output=True, text=True)
    process = time.perf_counter() - start
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if not lines:
        raise RuntimeError(f"{name}: {(done.stderr or done.stdout).strip()[-300:]}")
    return process, json.loads(lines[-1])["run_s"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--load", type=int, default=0, help="busy processes beside")
    parser.add_argument("--tools", default="ecos,libcosim")
    parser.add_argument("--venvs", type=Path, default=None)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    peers = [t for t in args.tools.split(",") if t]
    unknown = [t for t in peers if t not in PEERS]
    if unknown:
        print(f"bench_peers: unknown tool {unknown[0]!r} (of {', '.join(PEERS)})",
              file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="bench_peers_") as tmp:
        work = Path(tmp)
        from arm2.build import build_ssp

        ssp = build_ssp(work / "arm2.ssp")
        busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
                for _ in range(args.load)]
        samples: dict[str, list[tuple[float, float]]] = {t: [] for t in ["orchestrate",
                                                                          *peers]}
        try:
            _orchestrate(ssp, work)  # warm-up: bytecode, page cache
            for name in peers:
                _peer(name, ssp, work, args.venvs)
            for _ in range(args.rounds):
                samples["orchestrate"].append(_orchestrate(ssp, work))
                for name in peers:
                    samples[name].append(_peer(name, ssp, work, args.venvs))
        finally:
            for process in busy:
                process.kill()
    median = {t: (statistics.median(p for p, _ in s), statistics.median(r for _, r in s))
              for t, s in samples.items()}
    print(f"# orchestrate and its peers, {args.rounds} interleaved rounds, load {args.load} "
          f"(nproc {os.cpu_count()}), {REPO.name}")
    print("| tool | process median [s] | run median [s] | orchestrate / tool, process | "
          "run |")
    print("|---|---|---|---|---|")
    base = median["orchestrate"]
    for tool, (process, run) in median.items():
        print(f"| {tool} | {process:.3f} | {run:.3f} | {base[0] / process:.2f} | "
              f"{base[1] / run:.2f} |")
    if args.json is not None:
        args.json.write_text(json.dumps({"load": args.load, "samples": samples,
                                         "median": median}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
