"""Hostile and careless input to the newer surfaces, as a user would give it: each case
runs ``orchestrate`` (or a few lines of the Python API) in a fresh process and holds when
it ends as documented — the expected exit code, a one-line error naming what is wrong,
no traceback, nothing left in a private temporary folder — within its time limit.

    python -m tools.hostile_round3 [--class N ...] [--verbose]

prints one row per class (cases tried, holding) and every case that does not hold. A
measurement, not a test: the behaviour of each class is pinned by the unit and
integration tests named in its ``tests`` entry; this runs the cases end to end.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from tests.support.fakes import greeting_server

REPO = Path(__file__).resolve().parents[1]
ARM2 = REPO / "ssp" / "arm2.ssp"
U = "rotation.U_max=uniform(20,30)"


@dataclass
class Case:
    """One hostile input: ``argv`` for ``orchestrate`` or ``python`` code (``api``)."""

    label: str
    argv: list[str] = field(default_factory=list)
    api: str | None = None
    code: int = 2
    says: str = ""  # a substring of the last stderr line
    timeout: float = 120.0
    memory: int = 4 << 30  # address space [B] the process may use
    files: dict[str, bytes] = field(default_factory=dict)  # written into the work folder


@dataclass
class Outcome:
    case: Case
    holds: bool
    why: str


def _limited(code: str, memory: int) -> list[str]:
    prologue = ("import resource, sys\n"
                f"resource.setrlimit(resource.RLIMIT_AS, ({memory}, {memory}))\n")
    return [sys.executable, "-c", prologue + code]


_CLI = "from orchestrator.cli import main\nsys.exit(main(sys.argv[1:]))\n"


def run_case(case: Case, work: Path) -> Outcome:
    """Run ``case`` in ``work`` (its files written there) under a private TMPDIR; a
    ``site`` folder among its files goes first on the path (a plugin distribution)."""
    tmp = work / "tmp"
    tmp.mkdir(parents=True)
    for name, data in case.files.items():
        target = work / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    path = [str(work / "site")] if (work / "site").is_dir() else []
    env = dict(os.environ, TMPDIR=str(tmp), PYTHONPATH=os.pathsep.join([*path, str(REPO)]))
    command = (_limited(case.api, case.memory) if case.api is not None
               else [*_limited(_CLI, case.memory), *case.argv])
    started = time.monotonic()
    try:
        done = subprocess.run(command, cwd=work, env=env, capture_output=True, text=True,
                              timeout=case.timeout, errors="replace")
    except subprocess.TimeoutExpired:
        return Outcome(case, False, f"no end within {case.timeout:g} s")
    seconds = time.monotonic() - started
    lines = [line for line in done.stderr.splitlines()
             if "warning" not in line.lower() or "error" in line.lower()]
    if "Traceback" in done.stderr:
        return Outcome(case, False, "traceback: " + done.stderr.strip().splitlines()[-1])
    if done.returncode != case.code:
        return Outcome(case, False, f"exit {done.returncode}, expected {case.code}: "
                       f"{(lines or ['(no stderr)'])[-1]}")
    if case.code != 0 and case.api is None and len(lines) != 1:
        return Outcome(case, False, f"{len(lines)} error lines: {lines[:3]}")
    if case.says and (not lines or case.says not in lines[-1]):
        return Outcome(case, False, f"message {(lines or [''])[-1]!r} lacks {case.says!r}")
    left = sorted(p.name for p in tmp.iterdir())
    if left:
        return Outcome(case, False, f"left in the temporary folder: {left}")
    return Outcome(case, True, f"{seconds:.1f} s: {(lines or ['(exit 0)'])[-1][:140]}")


def _sweep(*options: str) -> list[str]:
    return ["sweep", str(ARM2), "-o", "out", *options]


def _plugin_site(broken: str) -> dict[str, bytes]:
    """Files of a plugin distribution whose command is broken in the way ``broken`` says."""
    commands = {
        "add_arguments": "def args(p):\n    raise RuntimeError('cannot declare')\n"
                         "C = Command(help='x', add_arguments=args, run=lambda a: 0)\n",
        "help": "C = Command(help=5, add_arguments=lambda p: None, run=lambda a: 0)\n",
        "run": "C = Command(help='x', add_arguments=lambda p: None, run=lambda a: 1 / 0)\n",
        "import": "raise ImportError('broken plugin module')\n",
    }[broken]
    return {"site/hostile_plugin.py": ("from orchestrator.plugins import Command\n"
                                       + commands).encode(),
            "site/hostile_plugin-0.1.dist-info/METADATA":
                b"Metadata-Version: 2.1\nName: hostile-plugin\nVersion: 0.1\n",
            "site/hostile_plugin-0.1.dist-info/entry_points.txt":
                b"[orchestrator.commands]\nhostile = hostile_plugin:C\n"}


def classes(work: Path) -> dict[int, tuple[str, list[Case], str]]:
    """Class number -> (title, cases, the tests that pin it)."""
    api = "import orchestrator\nfrom orchestrator.errors import OrchestratorError\n"

    def api_case(label: str, call: str, says: str) -> Case:
        body = (f"{api}try:\n    {call}\nexcept OrchestratorError as e:\n"
                "    print(f'orchestrate: error: {e}', file=sys.stderr); sys.exit(2)\n")
        return Case(label, api=body, says=says)

    return {
        1: ("Unbounded studies", [
            Case("grid range of 1e9", _sweep("--grid", "planner.order=0:1:1000000000"),
                 says="1000000000 cases, more than the 100000", memory=2 << 30),
            Case("two grids of 1e5", _sweep("--grid", "rotation.U_max=0:1:100000",
                                            "--grid", "stretch.U_max=0:1:100000"),
                 says="10000000000 cases", memory=2 << 30),
            Case("sample of 1e9", _sweep("--sample", "1000000000", "--dist", U),
                 says="--sample 1000000000", memory=2 << 30),
            Case("cases /dev/zero", _sweep("--cases", "/dev/zero"), says="larger than",
                 memory=2 << 30),
            Case("metrics /dev/zero", _sweep("--metrics", "/dev/zero", "--grid",
                                             "planner.order=3,5"), says="larger than"),
            Case("grid x sample over the limit", _sweep("--grid", "planner.order=3,5",
                                                        "--sample", "60000", "--dist", U),
                 says="120000 cases"),
            Case("case file of 200001 rows", _sweep("--cases", "many.csv"),
                 says="more than the 100000",
                 files={"many.csv": b"rotation.U_max\n" + b"24\n" * 200_001}),
            Case("--max-cases 0", _sweep("--grid", "planner.order=3,5", "--max-cases", "0"),
                 says="--max-cases 0"),
            Case("--max-cases 1 with 2 cases", _sweep("--grid", "planner.order=3,5",
                                                      "--max-cases", "1"), says="more than"),
        ], "tests/orchestrator/study/test_sweep_limits.py"),
        2: ("Tracebacks where one line is promised", [
            Case("--seed -1", _sweep("--sample", "2", "--dist", U, "--seed", "-1"),
                 says="--seed"),
            Case("-o .", ["run", str(ARM2), "-o", "."], says="is a folder"),
            Case("-o ''", ["run", str(ARM2), "-o", ""], says="is a folder"),
            Case("-o /", ["run", str(ARM2), "-o", "/"], says="is a folder"),
            Case("--resume on a foreign Parquet", _sweep("--grid", "planner.order=3,5",
                                                         "--resume"),
                 says="not a sweep table"),
            Case("--resume on damaged Parquet", _sweep("--grid", "planner.order=3,5",
                                                       "--resume"),
                 says="not a readable sweep table",
                 files={"out/cases.parquet": b"PAR1 damaged"}),
            Case("scheduler file not JSON", _sweep("--grid", "planner.order=3,5",
                                                   "--scheduler", "s.json"),
                 says="not a dask scheduler file", files={"s.json": b"nope"}),
            Case("scheduler file of the wrong shape", _sweep("--grid", "planner.order=3,5",
                                                             "--scheduler", "s.json"),
                 says="expected a JSON object", files={"s.json": b"[1, 2]"}),
            Case("--tolerance 1e-300", ["run", str(ARM2), "--tolerance", "1e-300"],
                 says="below 1e-12"),
            Case("--tolerance 1e-300 --isolate", ["run", str(ARM2), "--tolerance", "1e-300",
                                                  "--isolate"], says="below 1e-12"),
            Case("input folder not UTF-8", ["validate", os.fsdecode(b"bad\xff/arm2.ssp"),
                                            "--no-initialize"], code=0),
        ], "tests/orchestrator/study/test_sweep_inputs.py, tests/orchestrator/test_adaptive.py, "
           "tests/orchestrator/test_paths.py, tests/orchestrator/test_text_numbers.py"),
        3: ("One broken plugin breaks every command", [
            *[Case(f"{command} beside a plugin whose {broken} fails", argv, code=code)
              for broken in ("add_arguments", "help", "import")
              for command, argv, code in (
                  ("--help", ["--help"], 0), ("validate", ["validate", str(ARM2),
                                                            "--no-initialize"], 0),
                  ("compare --help", ["compare", "--help"], 0),
                  ("the plugin itself", ["hostile"], 2))],
            Case("a plugin whose run raises", ["hostile"], says="command 'hostile' failed"),
        ], "tests/orchestrator/test_plugins.py, "
           "tests/orchestrator/test_plugin_commands_inprocess.py"),
        4: ("Checks that pass and then fail every case", [
            Case("metric over a String output", ["sweep", "types", "-o", "out", "--grid",
                                                 "a.p_Real=1,2", "--metric",
                                                 "m=final(a.label)"], says="holds text"),
            Case("metric over a Boolean output", ["sweep", "types", "-o", "out", "--grid",
                                                  "a.p_Real=1,2", "--metric",
                                                  "m=final(a.odd)", "--workers", "1"],
                 code=0),
            Case("metric over an unknown column", ["sweep", "types", "-o", "out", "--grid",
                                                   "a.p_Real=1,2", "--metric",
                                                   "m=final(a.lable)"],
                 says="did you mean 'a.label'"),
        ], "tests/orchestrator/study/test_metric_types.py, "
           "tests/orchestrator/study/test_sweep_worker_inprocess.py"),
        5: ("Input read as something else", [
            Case("compare a cell 1_5", ["compare", "r.csv", "ref.csv"],
                 says="'1_5' is not a number",
                 files={"r.csv": b'"time","x"\n0,1\n1,1_5\n',
                        "ref.csv": b'"time","x"\n0,1\n1,15\n'}),
            Case("--set with a digit separator", ["run", str(ARM2), "--set",
                                                  "rotation.U_max=2_4"], says="2_4"),
            Case("metric file with a BOM", _sweep("--grid", "planner.order=3,5",
                                                  "--metrics", "m.txt", "--max-cases", "1"),
                 says="more than the 1",
                 files={"m.txt": b"\xef\xbb\xbfpeak = max(abs(body.tilt))\n"}),
            Case("distribution that overflows", _sweep("--sample", "2", "--dist",
                                                       "rotation.U_max=lognormal(800,1)"),
                 says="beyond the largest finite number"),
        ], "tests/orchestrator/test_text_numbers.py"),
        7: ("The Python API", [
            api_case("parameters as a string",
                     "orchestrator.simulate('ssp/arm2.ssp', parameters='gain.k=2')",
                     "not a mapping"),
            api_case("parameter_sets as one path",
                     "orchestrator.simulate('ssp/arm2.ssp', parameter_sets='set.ssv')",
                     "is one path"),
            api_case("event_times as a string",
                     "orchestrator.simulate('ssp/arm2.ssp', event_times='0.5')",
                     "not a list of numbers"),
            api_case("output '.'", "orchestrator.simulate('ssp/arm2.ssp', output='.')",
                     "is a folder"),
            api_case("strict='no'", "orchestrator.simulate('ssp/arm2.ssp', strict='no')",
                     "not True or False"),
            api_case("sweep resume='yes'",
                     "orchestrator.sweep('ssp/arm2.ssp', grid={'planner.order': [3]}, "
                     "resume='yes', output_dir='o')", "not True or False"),
            Case("four threads with relative paths", api=(
                "import threading, orchestrator\nout = []\n"
                "def go(k):\n    for j in range(2):\n"
                "        orchestrator.simulate('ssp/arm2.ssp', stop_time=0.05, "
                "output=f'o{k}{j}.csv')\n"
                "ts = [threading.Thread(target=go, args=(k,)) for k in range(4)]\n"
                "[t.start() for t in ts]; [t.join() for t in ts]\n"
                "import pathlib\nn = len(list(pathlib.Path('.').glob('o*.csv')))\n"
                "sys.exit(0 if n == 8 else 1)\n"), code=0),
        ], "tests/orchestrator/test_api.py"),
        9: ("A parameter that makes a run never end", [
            Case("body.I_body=1e-300", ["run", str(ARM2), "--set", "body.I_body=1e-300"],
                 code=2, says="I_body"),
            Case("rotation.control_period=1e-9", ["run", str(ARM2), "--set",
                                                  "rotation.control_period=1e-9"],
                 code=2, says="control_period"),
            Case("--step-timeout -1", ["run", str(ARM2), "--step-timeout", "-1"],
                 says="at least 0"),
        ], "tests/fmus/body_tilt/test_body_tilt.py, tests/fmus/joint_motor/test_joint_motor.py, "
           "tests/orchestrator/test_signals.py"),
    }


def prepare(work: Path, number: int, case: Case) -> Case:
    """Per-case fixtures that need more than files: plugin sites, servers, odd names."""
    if number == 3:
        broken = "run" if "run raises" in case.label else next(
            b for b in ("add_arguments", "help", "import") if b in case.label)
        case.files = _plugin_site(broken)
    if number == 4:
        from fmus.build import FmuSource, build_fmu
        from tests.support.ssp_helpers import TEST_FMUS, component, write_ssd

        folder = work / "types"
        (folder / "resources").mkdir(parents=True)
        build_fmu(FmuSource("CoTypes", TEST_FMUS, ()), folder / "resources")
        write_ssd(folder, [component("a", "CoTypes")], [], stop_time=0.3, step_size=0.1)
    if "not UTF-8" in case.label:
        folder = work / os.fsdecode(b"bad\xff")
        folder.mkdir(parents=True)
        shutil.copy(ARM2, folder / "arm2.ssp")
    if "foreign Parquet" in case.label:
        import pyarrow as pa
        import pyarrow.parquet as pq

        (work / "out").mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.table({"a": [1, 2]}), work / "out" / "cases.parquet")
    if case.api is not None or "threads" in case.label:
        (work / "ssp").mkdir(exist_ok=True)
        shutil.copy(ARM2, work / "ssp" / "arm2.ssp")
    return case


def _server_cases() -> list[tuple[str, bytes | None, str]]:
    return [("scheduler: a silent server (HTTP)", None, "no dask scheduler answered"),
            ("scheduler: another protocol (SSH)", b"SSH-2.0-OpenSSH_9.6\r\n",
             "not a dask scheduler"),
            ("scheduler: nothing listening", b"", "cannot connect")]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--class", dest="only", type=int, action="append", default=[])
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args(argv)
    rows: list[tuple[int, str, int, int, str]] = []
    failures: list[str] = []
    with tempfile.TemporaryDirectory(prefix="hostile_") as root:
        base = Path(root)
        table = classes(base)
        for number, (title, cases, tests) in table.items():
            if args.only and number not in args.only:
                continue
            outcomes: list[Outcome] = []
            for k, case in enumerate(cases):
                work = base / f"c{number}_{k}"
                work.mkdir()
                outcomes.append(run_case(prepare(work, number, case), work))
            if number == 2:
                outcomes += _scheduler_outcomes(base)
            held = sum(o.holds for o in outcomes)
            rows.append((number, title, len(outcomes), held, tests))
            for outcome in outcomes:
                if not outcome.holds or args.verbose:
                    line = (f"class {number} {'holds' if outcome.holds else 'FAILS'}: "
                            f"{outcome.case.label}: {outcome.why}")
                    (failures if not outcome.holds else []).append(line)
                    print(line)
    print("\n| class | cases tried | holding | pinned by |\n|---|---|---|---|")
    for number, title, tried, held, tests in rows:
        print(f"| {number}. {title} | {tried} | {held} | {tests} |")
    total, holding = sum(r[2] for r in rows), sum(r[3] for r in rows)
    print(f"\n{holding} of {total} cases hold ({100 * holding / max(total, 1):.0f} %)")
    return 0 if holding == total else 1


def _scheduler_outcomes(base: Path) -> list[Outcome]:
    outcomes = []
    for k, (label, greeting, says) in enumerate(_server_cases()):
        work = base / f"sched{k}"
        work.mkdir()
        if greeting == b"":  # nothing listening: a port just freed
            probe = socket.create_server(("127.0.0.1", 0))
            port = probe.getsockname()[1]
            probe.close()
            case = Case(label, _sweep("--grid", "planner.order=3,5", "--scheduler",
                                      f"tcp://127.0.0.1:{port}"), says=says)
            outcomes.append(run_case(case, work))
            continue
        with greeting_server(greeting) as port:
            case = Case(label, _sweep("--grid", "planner.order=3,5", "--scheduler",
                                      f"tcp://127.0.0.1:{port}"), says=says, timeout=60)
            outcomes.append(run_case(case, work))
    return outcomes


if __name__ == "__main__":
    raise SystemExit(main())
