"""Mutation testing of chosen source files with mutmut, in a scratch copy of the tree.

    python -m tools.mutation orchestrator/check/compare.py \\
        --tests tests/orchestrator/check/test_compare.py

mutmut rewrites the code it mutates and keeps its state in a ``mutants/`` folder next
to ``pyproject.toml``; running it in the working tree would leave both behind. This
runner copies the files git knows (tracked and untracked-but-not-ignored, as they are
now) into a temporary folder, appends a ``[tool.mutmut]`` section naming the files to
mutate and the tests to run, runs ``mutmut run`` there and prints the score and every
surviving mutant with its diff, so a survivor can be judged (a missing test, or an
equivalent mutant) without opening the scratch copy. ``--keep`` keeps the copy.

``--sample N`` tests a uniform random sample of N mutants of each file (``--seed``
chooses it, so a sample can be re-run): a large module has more than a thousand
mutants, each of which runs every test that covers the mutated function, and a sample
of a few hundred estimates the score within a few points (the binomial 95 % interval
is printed) in a fraction of the time. ``--mutants NAME...`` re-runs chosen mutants,
e.g. the survivors of a sample after tests were written for them. ``--functions
KEY...`` runs every mutant of the named functions only (``joint_moment``,
``JointDrive.advance``, or a module prefix such as ``orchestrator.teardown.`` for a whole
file; see :func:`function_key`), chosen from the mutants mutmut generated.

mutmut is an optional dependency: ``pip install -e ".[mutation]"``. Its score is the
share of mutants that a test kills among those that some test covers.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _tree_files() -> list[str]:
    listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"],
                            cwd=REPO, check=True, capture_output=True, text=True).stdout
    return [line for line in listed.splitlines() if line and (REPO / line).is_file()]


def _copy_tree(dest: Path) -> None:
    for name in _tree_files():
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, target)


def _without_mutmut_table(text: str) -> str:
    """``pyproject.toml`` without its ``[tool.mutmut]`` table (replaced per run)."""
    return re.sub(r"^\[tool\.mutmut\]\n(?:(?!\[).*\n?)*", "", text, flags=re.M)


def _config(sources: list[str], tests: list[str], deselect: list[str] = ()) -> str:
    def toml_list(items: list[str]) -> str:
        return "[" + ", ".join(f'"{item}"' for item in items) + "]"

    roots = sorted({Path(s).parts[0] for s in sources})
    return ("\n[tool.mutmut]\n"
            f"source_paths = {toml_list(roots)}\n"
            f"only_mutate = {toml_list(sources)}\n"
            f"pytest_add_cli_args_test_selection = {toml_list(tests)}\n"
            f"pytest_add_cli_args = {toml_list([f'--deselect={d}' for d in deselect])}\n"
            'also_copy = ["fmus", "ssp", "benchmarks", "docs", "orchestrator", "arm2"]\n')


def _mutant_names(scratch: Path) -> list[str]:
    """Every mutant mutmut generated in ``scratch`` (from its ``.meta`` files)."""
    names: list[str] = []
    for meta in sorted((scratch / "mutants").rglob("*.meta")):
        names.extend(json.loads(meta.read_text()).get("exit_code_by_key", {}))
    return sorted(names)


def _by_module(names: list[str]) -> dict[str, list[str]]:
    """Mutant names grouped by the dotted module they mutate
    (``orchestrator.system.x__coerce__mutmut_3`` -> ``orchestrator.system``)."""
    groups: dict[str, list[str]] = {}
    for name in names:
        found = re.match(r"(.*?)\.x[_\u01c1]", name)
        groups.setdefault(found.group(1) if found else name, []).append(name)
    return groups


def function_key(key: str) -> str:
    """The part of a mutmut 3 mutant name that marks the mutants of function ``key``.

    mutmut names a mutant of function ``f`` ``module.x_f__mutmut_N`` and one of method
    ``C.m`` ``module.xǁCǁm__mutmut_N``: ``"f"`` becomes ``"x_f__mutmut_"`` and ``"C.m"``
    ``"xǁCǁm__mutmut_"``. A key that already is such a fragment (it starts with ``x_``
    or holds ``ǁ``) or that ends with a dot (a module prefix, ``orchestrator.teardown.``)
    is used as it is.
    """
    if key.startswith("x_") or "\u01c1" in key or key.endswith("."):
        return key
    if "." in key:
        owner, method = key.rsplit(".", 1)
        return f"x\u01c1{owner}\u01c1{method}__mutmut_"
    return f"x_{key}__mutmut_"


def of_functions(names: list[str], keys: list[str]) -> list[str]:
    """The mutants among ``names`` whose name contains one of ``keys``' fragments."""
    fragments = [function_key(key) for key in keys]
    return [name for name in names if any(fragment in name for fragment in fragments)]


def wilson_interval(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % for ``z = 1.96``)."""
    if trials == 0:
        return (0.0, 1.0)
    share = successes / trials
    denominator = 1 + z * z / trials
    centre = (share + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(share * (1 - share) / trials + z * z / (4 * trials * trials))
    return (max(0.0, centre - half / denominator), min(1.0, centre + half / denominator))


def run(sources: list[str], tests: list[str], keep: bool = False,
        max_children: int = 2, sample: int | None = None, seed: int = 0,
        mutants: list[str] | None = None, deselect: list[str] | None = None,
        functions: list[str] | None = None) -> int:
    """Mutate ``sources`` (paths relative to the repository), run ``tests``; print the
    score and the surviving mutants. Returns the number of survivors.

    With ``sample``, only that many mutants of each file, drawn uniformly with ``seed``,
    are run; with ``mutants`` (names or fnmatch patterns), only those; with
    ``functions`` (keys of :func:`function_key`), every mutant of those functions (and
    ``mutants``, if given too)."""
    if importlib.util.find_spec("mutmut") is None:
        raise SystemExit("mutmut is not installed: pip install -e \".[mutation]\"")
    # ``python -c``, not the ``mutmut`` script: the interpreter then puts the current
    # folder first on sys.path, and mutmut runs pytest from inside ``mutants/``, so the
    # copied ``tests`` package (which the conftest belongs to) is importable there. The
    # script's own folder comes first instead and pytest stops with "No module named
    # 'tests'" (exit 4) before any mutant runs.
    mutmut = [sys.executable, "-c", "import sys; from mutmut.__main__ import cli; "
              "sys.exit(cli())"]
    scratch = Path(tempfile.mkdtemp(prefix="arm2_mutation_"))
    try:
        _copy_tree(scratch)
        project = scratch / "pyproject.toml"
        project.write_text(_without_mutmut_table(project.read_text()) + _config(sources, tests,
                                                                           deselect or []))
        # Tests that start Python in a subprocess must import the scratch copy (where
        # the mutant under test is switched on by mutmut's environment variable), not
        # the installed checkout.
        env = dict(os.environ, PYTHONPATH=str(scratch / "mutants"),
                   ARM2_DESCRIPTION_CACHE=str(scratch / "description-cache"))
        chosen: list[str] = list(mutants or ())
        # A filter that matches nothing makes mutmut generate the mutants (and try the
        # test statistics), then stop; a sample is drawn from what it generated. In a
        # fresh copy mutmut's first statistics run cannot import the copied ``tests``
        # package (pytest exits 4 with "No module named 'tests'"); from the second
        # invocation on, with ``mutants/`` in place, it can.
        subprocess.run([*mutmut, "run", "--max-children", str(max_children),
                        "no-such-mutant"], cwd=scratch, check=False, env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if functions:
            every = _mutant_names(scratch)
            picked = of_functions(every, functions)
            if not picked:
                raise SystemExit(f"no mutant of {' '.join(functions)} among the "
                                 f"{len(every)} generated")
            for key in functions:
                print(f"{key}: {len(of_functions(every, [key]))} mutants")
            chosen.extend(name for name in picked if name not in chosen)
        if sample is not None and not chosen:
            every = _mutant_names(scratch)
            draw = random.Random(seed)
            for module, names in sorted(_by_module(every).items()):
                picked = sorted(draw.sample(names, min(sample, len(names))))
                chosen.extend(picked)
                print(f"sample of {module}: {len(picked)} of {len(names)} mutants")
            print(f"sample: {len(chosen)} of {len(every)} mutants (seed {seed})")
        subprocess.run([*mutmut, "run", "--max-children", str(max_children), *chosen],
                       cwd=scratch, check=False, stdout=subprocess.DEVNULL, env=env)
        listing = subprocess.run([*mutmut, "results", "--all", "true"], cwd=scratch,
                                 capture_output=True, text=True, check=False).stdout
        status = dict(re.findall(r"^\s*(\S+): (.+)$", listing, flags=re.M))
        killed = sum(1 for s in status.values() if s == "killed")
        survived = [m for m, s in status.items() if s == "survived"]
        uncovered = sum(1 for s in status.values() if s == "no tests")
        unchecked = sum(1 for s in status.values() if s == "not checked")
        covered = killed + len(survived)
        score = killed / covered if covered else float("nan")
        print(f"mutants: {len(status) - unchecked} run, killed {killed}, survived "
              f"{len(survived)}, not covered by the selected tests {uncovered}, other "
              f"{len(status) - killed - len(survived) - uncovered - unchecked}; "
              f"score {100 * score:.1f} % of covered")
        for module, names in sorted(_by_module(list(status)).items()):
            done = [status[n] for n in names if status[n] in ("killed", "survived")]
            if done and len(_by_module(list(status))) > 1:
                hits = done.count("killed")
                print(f"  {module}: {hits}/{len(done)} killed, {100 * hits / len(done):.1f} %")
        if sample is not None and covered:
            low, high = wilson_interval(killed, covered)
            print(f"95 % interval of the score: {100 * low:.1f}-{100 * high:.1f} %")
        for name in survived:
            diff = subprocess.run([*mutmut, "show", name], cwd=scratch, capture_output=True,
                                  text=True, check=False).stdout
            print(f"\n-- survived: {name}\n{diff.strip()}")
        return len(survived)
    finally:
        if keep:
            print(f"scratch copy kept: {scratch}")
        else:
            shutil.rmtree(scratch, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.mutation", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sources", nargs="+", help="files to mutate, relative to the repo")
    parser.add_argument("--tests", nargs="+", required=True, help="test files or node ids")
    parser.add_argument("--keep", action="store_true", help="keep the scratch copy")
    parser.add_argument("--max-children", type=int, default=2)
    parser.add_argument("--sample", type=int, help="run a random sample of N mutants")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sample")
    parser.add_argument("--mutants", nargs="+", help="run only these mutants (names or "
                        "patterns, e.g. the survivors of an earlier run)")
    parser.add_argument("--functions", nargs="+", help="run every mutant of these "
                        "functions only (f, Class.method, or a module prefix ending "
                        "with a dot)")
    parser.add_argument("--deselect", nargs="+", default=[], help="test node ids to leave "
                        "out (tests whose limits the instrumented copy exceeds)")
    args = parser.parse_args(argv)
    run(args.sources, args.tests, args.keep, args.max_children, args.sample, args.seed,
        args.mutants, args.deselect, args.functions)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
