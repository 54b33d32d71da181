"""Whole ``orchestrate`` main-job processes in a loop, counting how each one ended.

The abort this hunts (glibc ``corrupted double-linked list``, rc 134 from a shell, -6
from :mod:`subprocess`) came after a run had written its results, while the process
exited. Only a whole process reproduces that, so each run here is one ``orchestrate``
process through the console entry point (``orchestrator.cli:main`` with ``argv`` None,
as the installed script calls it), one at a time (the machine's cores are shared).
Conditions vary what the exit meets:

* bytecode caching on, a fresh ``PYTHONPYCACHEPREFIX`` per run (``pycache``: every
  module compiled and written) or one kept warm across runs (``pycache-warm``: modules
  read from the cache; the reproducer), ``PYTHONDONTWRITEBYTECODE`` removed; or off
  (this environment's default);
* the allocator: pymalloc, ``PYTHONMALLOC=debug`` (Python checks every free and fills
  freed memory), ``PYTHONMALLOC=malloc`` (every object goes through glibc), glibc's
  checking malloc (``libc_malloc_debug.so`` with ``MALLOC_CHECK_=3``),
  ``MALLOC_PERTURB_``, and glibc without its per-thread cache;
* the stop time (``--stop-time``) and any further option (after ``--``).

Every run gets its own ``TMPDIR``: a folder left in it is reported as a leftover.
``--cores DIR`` keeps the core dump of each crashed child (``gdb python DIR/core.0``),
``--gdb`` runs each child under ``gdb -batch`` (which hides this abort: it changes the
heap layout), ``--valgrind`` under memcheck (``PYTHONMALLOC=malloc`` is then advised).

    python -m tests.support.exit_stress --runs 30 --conditions all
    python -m tests.support.exit_stress --runs 20 --conditions pycache-warm --cores /tmp/cores
    python -m tests.support.exit_stress --runs 1 --conditions malloc --valgrind --stop-time 0.05

Exit status: 0 when every run ended with 0, wrote its results and left nothing
behind, 1 otherwise. Results: ``docs/testing.md`` ("an abort at exit").
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
#: glibc's checking allocator (glibc >= 2.34 moved MALLOC_CHECK_ into this library).
MALLOC_DEBUG_LIB = "/usr/lib/x86_64-linux-gnu/libc_malloc_debug.so.0"
#: What a child prints on stderr when the heap or an object was damaged.
DAMAGE = ("corrupted", "double free", "free(): invalid", "malloc(): ", "Fatal Python error",
          "Segmentation fault", "malloc_consolidate", "munmap_chunk")
#: The console entry point exactly as the installed ``orchestrate`` script runs it.
CONSOLE = ("import sys; sys.argv[0] = 'orchestrate'; from orchestrator.cli import main; "
           "sys.exit(main())")

#: memcheck, its errors on stderr (``finalizePythonInterpreter`` names the exit defect).
VALGRIND = ("valgrind", "-q", "--error-limit=no", "--num-callers=12")

#: name -> environment changes (None removes the variable); "{cache}" is a fresh folder.
CONDITIONS: dict[str, dict[str, str | None]] = {
    "plain": {},
    "pycache": {"PYTHONPYCACHEPREFIX": "{cache}", "PYTHONDONTWRITEBYTECODE": None},
    "pycache-warm": {"PYTHONPYCACHEPREFIX": "{warm}", "PYTHONDONTWRITEBYTECODE": None},
    "debug": {"PYTHONMALLOC": "debug"},
    "pycache-debug": {"PYTHONPYCACHEPREFIX": "{cache}", "PYTHONDONTWRITEBYTECODE": None,
                      "PYTHONMALLOC": "debug"},
    "malloc": {"PYTHONMALLOC": "malloc"},
    "malloc-check": {"PYTHONMALLOC": "malloc", "LD_PRELOAD": MALLOC_DEBUG_LIB,
                     "MALLOC_CHECK_": "3", "MALLOC_PERTURB_": "165"},
    "perturb": {"MALLOC_PERTURB_": "165"},
    "no-tcache": {"PYTHONMALLOC": "malloc",
                  "GLIBC_TUNABLES": "glibc.malloc.tcache_count=0"},
    "warm-debug": {"PYTHONPYCACHEPREFIX": "{warm}", "PYTHONDONTWRITEBYTECODE": None,
                   "PYTHONMALLOC": "debug"},
    "warm-malloc-check": {"PYTHONPYCACHEPREFIX": "{warm}", "PYTHONDONTWRITEBYTECODE": None,
                          "PYTHONMALLOC": "malloc", "LD_PRELOAD": MALLOC_DEBUG_LIB,
                          "MALLOC_CHECK_": "3", "MALLOC_PERTURB_": "165"},
    "no-tcache-pymalloc": {"GLIBC_TUNABLES": "glibc.malloc.tcache_count=0"},
    "warm-no-tcache": {"PYTHONPYCACHEPREFIX": "{warm}", "PYTHONDONTWRITEBYTECODE": None,
                       "GLIBC_TUNABLES": "glibc.malloc.tcache_count=0"},
    "pycache-malloc": {"PYTHONPYCACHEPREFIX": "{cache}", "PYTHONDONTWRITEBYTECODE": None,
                       "PYTHONMALLOC": "malloc", "MALLOC_PERTURB_": "165"},
}


@dataclass
class Outcome:
    """How one process ended."""

    condition: str
    code: int
    seconds: float
    damage: list[str]
    leftovers: list[str]
    wrote_results: bool
    stderr: str = ""

    @property
    def clean(self) -> bool:
        return self.code == 0 and not self.damage and not self.leftovers and self.wrote_results


@dataclass
class Tally:
    """Return codes and failures per condition."""

    codes: dict[str, collections.Counter] = field(default_factory=dict)
    failures: list[Outcome] = field(default_factory=list)

    def add(self, outcome: Outcome) -> None:
        self.codes.setdefault(outcome.condition, collections.Counter())[outcome.code] += 1
        if not outcome.clean:
            self.failures.append(outcome)

    def table(self) -> str:
        lines = []
        for condition, counter in self.codes.items():
            runs = sum(counter.values())
            codes = ", ".join(f"rc {code}: {count}" for code, count in sorted(counter.items()))
            unclean = sum(1 for f in self.failures if f.condition == condition)
            lines.append(f"{condition:>16}: {runs:4d} runs, {codes}; not clean: {unclean}")
        return "\n".join(lines)


def environment(condition: str, scratch: Path, warm: Path) -> dict[str, str]:
    """This process's environment with ``condition`` applied; TMPDIR is ``scratch/tmp``.

    pytest's own variables are left out: the child's heap layout depends even on the
    environment's size (``PYTEST_CURRENT_TEST`` alone turned 7 aborts in 10 warm runs
    into none), and a test must run the child a shell would.
    """
    env = {name: value for name, value in os.environ.items()
           if not name.startswith("PYTEST_")}
    for name, value in CONDITIONS[condition].items():
        if value is None:
            env.pop(name, None)
        else:
            env[name] = value.format(cache=scratch / "pycache", warm=warm)
    (scratch / "tmp").mkdir()
    env["TMPDIR"] = str(scratch / "tmp")
    return env


def _allow_cores() -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_CORE, (resource.RLIM_INFINITY, resource.RLIM_INFINITY))


def run_once(condition: str, *, repo: Path = REPO, archive: str | Path = "ssp/arm2.ssp",
             stop_time: float | None = 0.5,
             extra: Sequence[str] = (), warm: Path | None = None,
             python: str = sys.executable, timeout: float = 600.0,
             wrap: Sequence[str] = (), cores: Path | None = None) -> Outcome:
    """One ``orchestrate ARCHIVE -q -o OUT`` process under ``condition``.

    Parameters
    ----------
    repo : Path
        The tree whose ``orchestrator`` runs (the child's working directory, first on
        its ``sys.path``).
    archive : str or Path
        The system to run (relative to ``repo``); ``ssp/arm2.ssp`` is rebuilt by the
        run when its sources changed.
    warm : Path, optional
        The bytecode cache of ``pycache-warm`` (default: a fresh one, i.e. cold).
    stop_time : float or None
        ``--stop-time`` [s]; None runs the SSD's 15 s.
    wrap : sequence of str
        A command the child runs under (e.g. ``gdb -batch -ex run -ex bt --args``).
    cores : Path, optional
        Allow core dumps (the kernel writes ``core`` into the child's working folder,
        ``repo``) and move each one here as ``core.N``.
    """
    scratch = Path(tempfile.mkdtemp(prefix="exit-stress-"))
    try:
        env = environment(condition, scratch, warm or scratch / "warm")
        out = scratch / "out.csv"
        argv = [*wrap, python, "-c", CONSOLE, str(archive), "-q", "-o", str(out)]
        if stop_time is not None:
            argv += ["--stop-time", repr(stop_time)]
        argv += list(extra)
        start = time.perf_counter()
        result = subprocess.run(argv, cwd=repo, env=env, capture_output=True, text=True,
                                timeout=timeout, check=False,
                                preexec_fn=_allow_cores if cores is not None else None)
        if cores is not None and (repo / "core").exists():
            cores.mkdir(parents=True, exist_ok=True)
            shutil.move(repo / "core", cores / f"core.{len(list(cores.iterdir()))}")
        seconds = time.perf_counter() - start
        damage = [word for word in DAMAGE if word in result.stderr]
        leftovers = sorted(p.name for p in (scratch / "tmp").iterdir())
        wrote = out.exists() and out.stat().st_size > 0
        return Outcome(condition, result.returncode, seconds, damage, leftovers, wrote,
                       result.stderr + result.stdout * bool(wrap))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def stress(conditions: Iterable[str], runs: int, *, repo: Path = REPO,
           stop_time: float | None = 0.5, extra: Sequence[str] = (),
           report: bool = False, wrap: Sequence[str] = (),
           cores: Path | None = None) -> Tally:
    """``runs`` processes per condition, interleaved (one condition after the other)."""
    tally = Tally()
    names = list(conditions)
    warm = Path(tempfile.mkdtemp(prefix="exit-stress-warm-"))
    try:
        for number in range(runs):
            for condition in names:
                outcome = run_once(condition, repo=repo, stop_time=stop_time, extra=extra,
                                   warm=warm, wrap=wrap, cores=cores)
                tally.add(outcome)
                if report and (not outcome.clean or wrap):
                    print(f"[{number}] {condition}: rc {outcome.code} damage {outcome.damage} "
                          f"leftovers {outcome.leftovers} results {outcome.wrote_results}\n"
                          f"{outcome.stderr[-6000 if wrap else -1500:]}", flush=True)
    finally:
        shutil.rmtree(warm, ignore_errors=True)
    return tally


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=20, help="processes per condition")
    parser.add_argument("--conditions", default="plain,pycache",
                        help=f"comma-separated, or 'all': {', '.join(CONDITIONS)}")
    parser.add_argument("--stop-time", type=float, default=0.5,
                        help="--stop-time of each run [s]; 0 runs the SSD's 15 s")
    parser.add_argument("--repo", type=Path, default=REPO)
    parser.add_argument("--gdb", action="store_true",
                        help="run each child under gdb -batch, print the C backtrace on a crash")
    parser.add_argument("--valgrind", action="store_true",
                        help="run each child under valgrind's memcheck (errors on stderr)")
    parser.add_argument("--cores", type=Path, metavar="DIR",
                        help="keep each crashed child's core dump in DIR (core.N)")
    parser.add_argument("--json", type=Path, help="write the tally here")
    parser.add_argument("extra", nargs="*", help="further orchestrate options (after --)")
    args = parser.parse_args(argv)
    names = list(CONDITIONS) if args.conditions == "all" else args.conditions.split(",")
    unknown = set(names) - set(CONDITIONS)
    if unknown:
        parser.error(f"unknown condition(s) {sorted(unknown)}")
    wrap: tuple[str, ...] = ()
    if args.gdb:
        wrap = ("gdb", "-q", "-batch", "-ex", "set disable-randomization off", "-ex", "run",
                "-ex", "bt 40", "-ex", "info threads", "--args")
    elif args.valgrind:
        wrap = VALGRIND
    started = time.perf_counter()
    tally = stress(names, args.runs, repo=args.repo, stop_time=args.stop_time or None,
                   extra=args.extra, report=True, wrap=wrap, cores=args.cores)
    print(tally.table())
    print(f"{time.perf_counter() - started:.0f} s")
    if args.json is not None:
        args.json.write_text(json.dumps({c: dict(k) for c, k in tally.codes.items()}, indent=1))
    return 0 if not tally.failures else 1


if __name__ == "__main__":
    raise SystemExit(main())
