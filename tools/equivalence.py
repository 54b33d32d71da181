"""Show that two checkouts behave the same: the main job's CSV and run record, a
sweep's table, and a comparison's report.

A restructuring (files moved, functions split, names changed) must not change what a
user gets. This tool runs the same commands in each checkout, with that checkout's own
virtual environment, and keeps normalized copies of their products; ``diff`` then
reports every difference. Left out, because they differ between any two runs or any
two folders: timestamps, wall and CPU times, worker names, absolute paths (replaced by
``<repo>`` and ``<out>``), and the SHA-256 digests of FMUs and archives (their embedded
sources may have merely moved) with what is derived from them (a sweep case's id and
its record's file name: cases are matched by number).

Usage, from anywhere::

    python tools/equivalence.py capture --repo /path/to/checkout-A --out /tmp/eq/A
    python tools/equivalence.py capture --repo /path/to/checkout-B --out /tmp/eq/B
    python tools/equivalence.py diff /tmp/eq/A /tmp/eq/B      # exit 0: the same

Each checkout needs its virtual environment in ``.venv`` (``pip install -e ".[test]"``).
``capture`` takes about a minute (a 15-s main job, a 4-case sweep of 2 s, a compare).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

#: Run-record and sweep-table fields that differ between any two runs.
VOLATILE = {"started_at", "finished_at", "wall_seconds", "real_time_factor",
            "component_seconds", "run_seconds", "worker", "elapsed_seconds",
            "versions", "platform", "sha256", "digest", "guid", "created", "host",
            "case_id"}
#: Text that names a temporary folder of a run (extraction, scratch, dask's).
TEMPORARY = re.compile(r"/tmp/[^\s\"',;)]+")
SWEEP_GRID = ("--grid", "planner.order=3,5", "--grid", "rotation.P=5e-4,6e-4")


def _run(repo: Path, args: list[str], out: Path) -> dict[str, Any]:
    """Run the checkout's ``orchestrate`` with ``args`` in ``repo``; its exit code and
    normalized output."""
    binary = repo / ".venv" / "bin" / "orchestrate"
    env = {**os.environ, "PATH": f"{binary.parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    env.pop("PYTHONPATH", None)
    done = subprocess.run([str(binary), *args], cwd=repo, env=env, capture_output=True,
                          text=True, timeout=900)
    return {"args": [_text(arg, repo, out) for arg in args], "exit_code": done.returncode,
            "stdout": _text(done.stdout, repo, out), "stderr": _text(done.stderr, repo, out)}


def _text(text: str, repo: Path, out: Path) -> str:
    """``text`` without the folders that differ between checkouts and runs, and
    without durations."""
    text = text.replace(str(out), "<out>")
    # The checkout's folder only as a whole path component: "/x/main" is not replaced in
    # "<out>/work/main.csv".
    text = re.sub(re.escape(str(repo)) + r"(?=[/\s'\"),]|$)", "<repo>", text)
    text = TEMPORARY.sub("<tmp>", text)
    # Durations and rates printed in summaries ("2.41 s", "6.2x real time").
    text = re.sub(r"\b\d+(\.\d+)?\s?(s|ms)\b(?= wall| elapsed|,|\)| in| \()", "<time>", text)
    text = re.sub(r"real-time factor [\d.e+-]+", "real-time factor <rate>", text)
    return re.sub(r"time in components: [^\n]*", "time in components: <shares>", text)


def _normalized(value: Any, repo: Path, out: Path) -> Any:
    """A JSON value with volatile fields dropped and paths made relative."""
    if isinstance(value, dict):
        return {key: _normalized(item, repo, out) for key, item in value.items()
                if key not in VOLATILE}
    if isinstance(value, list):
        return [_normalized(item, repo, out) for item in value]
    if isinstance(value, str):
        return _text(value, repo, out)
    return value


def _record(path: Path, repo: Path, out: Path) -> Any:
    return _normalized(json.loads(path.read_text(encoding="utf-8")), repo, out)


#: Sweep-table columns derived from the archive's digest (a case id hashes it).
DIGESTED = {"case_id", "run_record"}


def _table(path: Path, repo: Path, out: Path) -> list[dict[str, str]]:
    """A sweep table's rows by case number (the workers finish cases in any order),
    volatile columns and those derived from digests left out."""
    with path.open(newline="", encoding="utf-8") as handle:
        rows = [{key: _text(value, repo, out) for key, value in row.items()
                 if key not in VOLATILE | DIGESTED} for row in csv.DictReader(handle)]
    return sorted(rows, key=lambda row: int(row["case"]))


def _case_numbers(path: Path) -> dict[str, str]:
    """Case id -> case number of a sweep table."""
    with path.open(newline="", encoding="utf-8") as handle:
        return {row["case_id"]: row["case"] for row in csv.DictReader(handle)}


def capture(repo: Path, out: Path) -> None:
    """Run the commands in ``repo`` and keep their normalized products in ``out``."""
    repo, out = repo.resolve(), out.resolve()
    if out.exists():
        shutil.rmtree(out)
    work = out / "work"
    work.mkdir(parents=True)
    products: dict[str, Any] = {}
    # Build first, so that no run reports a rebuild of stale products.
    _run(repo, ["build"], out)
    main_csv = work / "main.csv"
    products["main job"] = _run(repo, ["ssp/arm2.ssp", "-o", str(main_csv)], out)
    products["main job csv"] = main_csv.read_text(encoding="utf-8")
    products["main job record"] = _record(main_csv.with_suffix(".run.json"), repo, out)
    products["compare"] = _run(repo, ["compare", str(main_csv),
                                      "ssp/reference/arm2_ref.csv"], out)
    bad_csv = work / "short.csv"
    products["short run"] = _run(repo, ["ssp/arm2.ssp", "--stop-time", "2",
                                        "--set", "rotation.U_max=5", "-o", str(bad_csv)], out)
    products["short run record"] = _record(bad_csv.with_suffix(".run.json"), repo, out)
    products["failing compare"] = _run(repo, ["compare", str(bad_csv),
                                              "ssp/reference/arm2_ref.csv"], out)
    sweep = work / "sweep"
    products["sweep"] = _run(repo, ["sweep", "ssp/arm2.ssp", *SWEEP_GRID, "--stop-time", "2",
                                    "--workers", "2", "--no-report", "-q", "-o", str(sweep)],
                             out)
    products["sweep table"] = _table(sweep / "cases.csv", repo, out)
    number = _case_numbers(sweep / "cases.csv")
    products["sweep records"] = {
        f"case {number.get(path.name.removesuffix('.run.json'), path.name)}":
            _record(path, repo, out) for path in sorted(sweep.rglob("*.run.json"))}
    (out / "products.json").write_text(json.dumps(products, indent=1, sort_keys=True),
                                       encoding="utf-8")
    print(f"{out / 'products.json'}: {len(products)} products of {repo}")


def _differences(a: Any, b: Any, where: str) -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        found = []
        for key in sorted(set(a) | set(b)):
            if key not in a or key not in b:
                found.append(f"{where}/{key}: only in {'B' if key not in a else 'A'}")
            else:
                found += _differences(a[key], b[key], f"{where}/{key}")
        return found
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for index, (x, y) in enumerate(zip(a, b))
                for d in _differences(x, y, f"{where}[{index}]")]
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return []
    if a != b:
        if isinstance(a, str) and isinstance(b, str) and "\n" in a + b:
            lines = [f"{where}: line {n}: {x!r} != {y!r}"
                     for n, (x, y) in enumerate(zip(a.splitlines(), b.splitlines()), 1)
                     if x != y]
            if len(a.splitlines()) != len(b.splitlines()):
                lines.append(f"{where}: {len(a.splitlines())} != {len(b.splitlines())} lines")
            return lines
        return [f"{where}: {a!r} != {b!r}"]
    return []


def diff(a: Path, b: Path) -> int:
    """Print every difference between two captures; 0 when there is none."""
    first = json.loads((a / "products.json").read_text(encoding="utf-8"))
    second = json.loads((b / "products.json").read_text(encoding="utf-8"))
    found = _differences(first, second, "")
    for line in found[:200]:
        print(line)
    print(f"{len(found)} difference(s) between {a} and {b}" if found else
          f"the same: {len(first)} products of {a} and {b}")
    return 1 if found else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    take = commands.add_parser("capture", help="run the commands in one checkout")
    take.add_argument("--repo", type=Path, required=True, help="the checkout")
    take.add_argument("--out", type=Path, required=True, help="folder for its products")
    compare = commands.add_parser("diff", help="compare two captures")
    compare.add_argument("first", type=Path)
    compare.add_argument("second", type=Path)
    args = parser.parse_args(argv)
    if args.command == "capture":
        capture(args.repo, args.out)
        return 0
    return diff(args.first, args.second)


if __name__ == "__main__":
    sys.exit(main())
