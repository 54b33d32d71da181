"""The command line imports only what a command needs.

``orchestrate --help``, a run, ``validate`` and ``compare`` without ``--plot`` import none
of the heavy optional packages: matplotlib (``--plot``), pandas and pyarrow (the Python
API's data frames, sweeps' tables), dask/distributed (``orchestrate sweep``), scipy (used
by references only). Checked on the imports a fresh interpreter reports with
``python -X importtime``, never on time (start-up times are measured by
``benchmarks/bench_startup.py``). Also: the installed distributions' entry points are
scanned once per group and process, not once per lookup.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
HEAVY = frozenset({"matplotlib", "pandas", "dask", "distributed", "pyarrow", "scipy"})


def imported_packages(*args: str) -> set[str]:
    """Top-level packages that ``python -X importtime ARGS`` imports (exit 0 required)."""
    done = subprocess.run([sys.executable, "-X", "importtime", *args], cwd=REPO,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    modules = {line.rsplit("|", 1)[1].strip() for line in done.stderr.splitlines()
               if line.startswith("import time:") and line.count("|") == 2}
    modules.discard("imported package")  # the header line
    return {module.split(".")[0] for module in modules}


def test_the_check_sees_a_heavy_import() -> None:
    """The detection itself: importing pandas is seen (so the tests below can fail)."""
    packages = imported_packages("-c", "import pandas")
    assert "pandas" in packages and "numpy" in packages


def test_import_orchestrator_imports_no_heavy_package() -> None:
    packages = imported_packages("-c", "import orchestrator, orchestrator.cli")
    assert "orchestrator" in packages
    assert not packages & HEAVY, sorted(packages & HEAVY)


def test_help_imports_no_heavy_package() -> None:
    packages = imported_packages("-m", "orchestrator.cli", "--help")
    assert "argparse" in packages  # the parser was built
    assert not packages & HEAVY, sorted(packages & HEAVY)


@pytest.mark.integration
def test_run_validate_compare_import_no_heavy_package(arm2_ssp: Path, tmp_path: Path) -> None:
    result = tmp_path / "run.csv"
    cli = ("-m", "orchestrator.cli")
    run = imported_packages(*cli, str(arm2_ssp), "--stop-time", "0.01", "-q", "-o",
                            str(result))
    assert {"fmpy", "pythonfmu", "numpy"} <= run  # the FMUs were loaded and stepped
    assert float(result.read_text().splitlines()[-1].split(",")[0]) == 0.01  # ran to the end
    assert not run & HEAVY, sorted(run & HEAVY)
    validate = imported_packages(*cli, "validate", str(arm2_ssp))
    assert not validate & HEAVY, sorted(validate & HEAVY)
    compare = imported_packages(*cli, "compare", str(result), str(result))
    assert not compare & HEAVY, sorted(compare & HEAVY)


def test_entry_points_are_read_once_per_group_and_process(monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    """A command line run asks for the same group up to six times (dispatch, parser,
    products); the installed distributions are scanned once per group."""
    from importlib.metadata import EntryPoint

    from orchestrator import plugins

    scans: list[str] = []

    def entry_points(group: str) -> list[EntryPoint]:
        scans.append(group)
        return [EntryPoint(name="tau", value="math:tau", group=group)]

    monkeypatch.setattr(plugins, "entry_points", entry_points)
    assert plugins.entry_point_names("g") == ["tau"]
    assert plugins.load("g", "tau", float) == 6.283185307179586
    assert plugins.load_group("g", float) == {"tau": 6.283185307179586}
    assert scans == ["g"]
    assert plugins.entry_point_names("h") == ["tau"]
    assert scans == ["g", "h"]
