"""Mutation testing of chosen source files with mutmut, in a scratch copy of the tree.

    python -m tests.mutation orchestrator/comparison.py --tests tests/test_compare.py

mutmut rewrites the code it mutates and keeps its state in a ``mutants/`` folder next
to ``pyproject.toml``; running it in the working tree would leave both behind. This
runner copies the files git knows (tracked and untracked-but-not-ignored, as they are
now) into a temporary folder, appends a ``[tool.mutmut]`` section naming the files to
mutate and the tests to run, runs ``mutmut run`` there and prints the score and every
surviving mutant with its diff, so a survivor can be judged (a missing test, or an
equivalent mutant) without opening the scratch copy. ``--keep`` keeps the copy.

mutmut is an optional dependency: ``pip install -e ".[mutation]"``. Its score is the
share of mutants that a test kills among those that some test covers.
"""

from __future__ import annotations

import argparse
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


def _config(sources: list[str], tests: list[str]) -> str:
    def toml_list(items: list[str]) -> str:
        return "[" + ", ".join(f'"{item}"' for item in items) + "]"

    roots = sorted({Path(s).parts[0] for s in sources})
    return ("\n[tool.mutmut]\n"
            f"source_paths = {toml_list(roots)}\n"
            f"only_mutate = {toml_list(sources)}\n"
            f"pytest_add_cli_args_test_selection = {toml_list(tests)}\n"
            'also_copy = ["fmus", "ssp", "benchmarks", "docs", "orchestrator"]\n')


def run(sources: list[str], tests: list[str], keep: bool = False,
        max_children: int = 2) -> int:
    """Mutate ``sources`` (paths relative to the repository), run ``tests``; print the
    score and the surviving mutants. Returns the number of survivors."""
    mutmut = shutil.which("mutmut", path=str(Path(sys.executable).parent))
    if mutmut is None:
        raise SystemExit("mutmut is not installed: pip install -e \".[mutation]\"")
    scratch = Path(tempfile.mkdtemp(prefix="arm2_mutation_"))
    try:
        _copy_tree(scratch)
        project = scratch / "pyproject.toml"
        project.write_text(_without_mutmut_table(project.read_text()) + _config(sources, tests))
        subprocess.run([mutmut, "run", "--max-children", str(max_children)], cwd=scratch,
                       check=False, stdout=subprocess.DEVNULL)
        listing = subprocess.run([mutmut, "results", "--all", "true"], cwd=scratch,
                                 capture_output=True, text=True, check=False).stdout
        status = dict(re.findall(r"^\s*(\S+): (.+)$", listing, flags=re.M))
        killed = sum(1 for s in status.values() if s == "killed")
        survived = [m for m, s in status.items() if s == "survived"]
        uncovered = sum(1 for s in status.values() if s == "no tests")
        covered = killed + len(survived)
        score = killed / covered if covered else float("nan")
        print(f"mutants: {len(status)}, killed {killed}, survived {len(survived)}, "
              f"not covered by the selected tests {uncovered}, other "
              f"{len(status) - killed - len(survived) - uncovered}; "
              f"score {100 * score:.1f} % of covered")
        for name in survived:
            diff = subprocess.run([mutmut, "show", name], cwd=scratch, capture_output=True,
                                  text=True, check=False).stdout
            print(f"\n-- survived: {name}\n{diff.strip()}")
        return len(survived)
    finally:
        if keep:
            print(f"scratch copy kept: {scratch}")
        else:
            shutil.rmtree(scratch, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.mutation", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sources", nargs="+", help="files to mutate, relative to the repo")
    parser.add_argument("--tests", nargs="+", required=True, help="test files or node ids")
    parser.add_argument("--keep", action="store_true", help="keep the scratch copy")
    parser.add_argument("--max-children", type=int, default=2)
    args = parser.parse_args(argv)
    run(args.sources, args.tests, args.keep, args.max_children)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
