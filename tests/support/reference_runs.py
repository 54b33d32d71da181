"""Run an FMU the way the ``.opt`` sidecar of a reference CSV says, and measure it.

This is what a user's CI does with ``fmpy simulate`` and ``orchestrate compare`` (the
README shows the commands), in-process: the sidecar's experiment, start values and
input file go to ``fmpy.simulate_fmu``; ``orchestrator.compare`` compares the result
with the reference on the reference's grid.

``python -m tests.support.reference_runs [FMU_DIR]`` prints, for every sidecar of ``fmus/``,
the measured max |error| per column next to the sidecar's tolerance; these are the
figures the ``*_MEASURED`` tables of the ``make_reference.py`` scripts hold. Without
FMU_DIR the FMUs are built into a temporary folder.
"""

from __future__ import annotations

import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmus.sidecar import read_sidecar
from orchestrator.check import Comparison, Table, compare

REPO = Path(__file__).resolve().parents[2]
FMU_SIDECARS = sorted((REPO / "fmus").glob("*/*_ref.opt"))


@dataclass(frozen=True)
class ReferenceRun:
    """One reference CSV and what its sidecar says about the run that reproduces it."""

    opt: Path
    entries: dict[str, str]

    @property
    def csv(self) -> Path:
        return self.opt.with_suffix(".csv")

    @property
    def fmu(self) -> str:
        return self.entries["FMU"]

    @property
    def start_values(self) -> dict[str, str]:
        return {key.removeprefix("StartValue."): value for key, value in self.entries.items()
                if key.startswith("StartValue.")}

    @property
    def input_file(self) -> Path | None:
        name = self.entries.get("InputFile")
        return None if name is None else self.opt.parent / name

    def number(self, key: str) -> float:
        return float(self.entries[key])

    def tolerances(self) -> dict[str, float]:
        return {key.removeprefix("AbsTol."): float(value) for key, value in
                self.entries.items() if key.startswith("AbsTol.")}

    def measured(self) -> dict[str, float]:
        return {key.removeprefix("MeasuredError."): float(value) for key, value in
                self.entries.items() if key.startswith("MeasuredError.")}


def load(opt: Path) -> ReferenceRun:
    return ReferenceRun(Path(opt), read_sidecar(opt))


def simulate(run: ReferenceRun, fmu_dir: Path) -> np.ndarray:
    """The FMU run the sidecar describes (fmpy converts each value to its FMU type)."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    columns = list(read_csv(str(run.csv)).dtype.names[1:])
    inputs = None if run.input_file is None else read_csv(str(run.input_file))
    return simulate_fmu(str(Path(fmu_dir) / run.fmu), start_time=run.number("StartTime"),
                        stop_time=run.number("StopTime"),
                        output_interval=run.number("OutputInterval"),
                        start_values=run.start_values, input=inputs, output=columns)


def compare_run(run: ReferenceRun, result: np.ndarray) -> Comparison:
    """``orchestrate compare`` of the result with the reference, sidecar tolerances."""
    names = [n for n in result.dtype.names if n != "time"]
    table = Table.from_arrays(f"fmpy run of {run.fmu}", result["time"],
                              {n: result[n] for n in names})
    return compare(table, run.csv)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    with tempfile.TemporaryDirectory(prefix="reference_runs_") as tmp:
        fmu_dir = Path(argv[0]) if argv else Path(tmp)
        if not argv:
            from fmus.build import build_all

            build_all(fmu_dir)
        for opt in FMU_SIDECARS:
            run = load(opt)
            if "FMU" not in run.entries:
                print(f"{opt.relative_to(REPO)}: names no FMU, skipped")
                continue
            comparison = compare_run(run, simulate(run, fmu_dir))
            print(f"{opt.relative_to(REPO)}: {'PASS' if comparison.passed else 'FAIL'}")
            for column in comparison.columns:
                print(f"  {column.name:<20} measured {column.max_abs_deviation:.3g}"
                      f" (t = {column.max_abs_time:g} s)"
                      f"   AbsTol {column.tolerance.atol:.3g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
