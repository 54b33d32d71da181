"""Error against wall time on arm2: fixed communication steps versus ``--tolerance``.

Runs ``ssp/arm2.ssp`` (built from the sources if needed) up to ``--stop-time`` with
fixed steps of 1, 2, 5, 10 and 20 ms and with error-controlled stepping at tolerances
1e-3 ... 1e-6 (initial step: the SSD's default step; default limits), all with the
SSD's coupling algorithm, and compares each run with the monolithic reference
``ssp/reference/arm2_ref.csv``.

Error norm: the largest absolute difference of ``body.tilt`` [deg], ``rotation.q``
[rad] and ``stretch.q`` [m] over the run's own communication points, the reference
evaluated there by a cubic spline through its 0.01-s samples (an adaptive run does
not land on the reference grid; the spline's own error is far below the errors
measured, see docs/convergence.md). Wall times are ratios to the 1-ms fixed run of
the same invocation (the machine may be busy: only ratios in one run compare).

Usage::

    python benchmarks/bench_adaptive.py [--stop-time 15] [--ssp FILE] [--quick]

``--quick`` leaves out the slowest tolerance (1e-6). ``--what-if-shared-caches`` also
repeats the tolerance runs with JointMotor's hold-matrix caches shared between a state
and its copies (a what-if, patched in this process only: the caches are pure functions
of the parameters and the hold, yet ``fmi2GetFMUstate``/``SetFMUstate`` deep-copy them,
which dominates an adaptive run's cost).
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from orchestrator.observers import Recorder  # noqa: E402
from orchestrator.run import run_ssp  # noqa: E402
from orchestrator.settings import RunSettings  # noqa: E402

FIXED_MS = (1.0, 2.0, 5.0, 10.0, 20.0)
TOLERANCES = (1e-3, 1e-4, 1e-5, 1e-6)
QUANTITIES = (("body.tilt", "deg"), ("rotation.q", "rad"), ("stretch.q", "m"))
REFERENCE = REPO / "ssp" / "reference" / "arm2_ref.csv"


def read_reference(path: Path = REFERENCE) -> dict[str, np.ndarray]:
    with path.open(encoding="utf-8") as f:
        header = [name.strip().strip('"') for name in f.readline().split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return {name: data[:, i] for i, name in enumerate(header)}


def errors(table: np.ndarray, reference: dict[str, np.ndarray]) -> list[float]:
    """Largest |run - reference| per quantity at the run's points."""
    from scipy.interpolate import CubicSpline

    times = np.asarray(table["time"])
    found = []
    for name, _ in QUANTITIES:
        spline = CubicSpline(reference["time"], reference[name])
        found.append(float(np.max(np.abs(np.asarray(table[name]) - spline(times)))))
    return found


def run(ssp: Path, stop: float, step: float | None, tolerance: float | None
        ) -> tuple[np.ndarray, float, dict | None]:
    recorder = Recorder()
    settings = RunSettings(stop_time=stop, step_size=step, tolerance=tolerance,
                           variables=tuple(name for name, _ in QUANTITIES))
    wall = time.perf_counter()
    summary = run_ssp(ssp, settings, [recorder])
    return recorder.array(), time.perf_counter() - wall, summary.adaptive


def _share_hold_caches(ssp: Path) -> None:
    """Patch the loaded JointMotor model so that a state copy shares the stepper's
    caches (what-if of the FMU-side fix; this process only)."""
    run_ssp(ssp, RunSettings(stop_time=0.002))  # loads the FMUs' modules
    models = [m for m in list(sys.modules.values()) if hasattr(m, "ExactStepper")]
    if not models:
        raise SystemExit("no JointMotor model module loaded: cannot patch")

    def shared(self: object, memo: dict) -> object:
        twin = copy.copy(self)  # params and the hold caches shared, counters copied
        twin.grid = copy.deepcopy(self.grid, memo)  # type: ignore[attr-defined]
        return twin

    for module in models:
        module.ExactStepper.__deepcopy__ = shared


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=15.0)
    parser.add_argument("--ssp", type=Path, default=REPO / "ssp" / "arm2.ssp")
    parser.add_argument("--quick", action="store_true", help="leave out TOL = 1e-6")
    parser.add_argument("--what-if-shared-caches", action="store_true",
                        help="repeat the tolerance runs with JointMotor's caches shared")
    args = parser.parse_args(argv)
    from orchestrator.artifacts import ensure_built

    ensure_built(args.ssp)
    reference = read_reference()
    cases: list[tuple[str, float | None, float | None]] = [
        (f"fixed {ms:g} ms", ms / 1000, None) for ms in FIXED_MS]
    # The tolerance runs start from the SSD's own step (no --step-size), as a user's would.
    cases += [(f"--tolerance {tol:g}", None, tol)
              for tol in TOLERANCES if not (args.quick and tol == 1e-6)]
    tolerance_cases = [c for c in cases if c[2] is not None]
    if args.what_if_shared_caches:
        cases.append(("patch", 0.0, None))
        cases += [(f"{label}, caches shared", step, tol) for label, step, tol in tolerance_cases]
    rows = []
    base_wall = None
    for label, step, tolerance in cases:
        if label == "patch":
            _share_hold_caches(args.ssp)
            continue
        table, wall, stats = run(args.ssp, args.stop_time, step, tolerance)
        if base_wall is None:
            base_wall = wall
        tilt, rotation, stretch = errors(table, reference)
        steps = (f"{stats['accepted']} / {stats['rejected']}" if stats
                 else f"{len(table) - 1} / 0")
        sizes = (f"{stats['min_step'] * 1e3:.3g} .. {stats['max_step'] * 1e3:.3g}" if stats
                 else f"{step * 1e3:g}")  # fixed runs always give their step
        rows.append(f"| {label} | {tilt:.2e} | {rotation:.2e} | {stretch:.2e} | {steps} | "
                    f"{sizes} | {wall:.2f} | {wall / base_wall:.2f} |")
        print(rows[-1], flush=True)
    print(f"\narm2, {args.stop_time:g} s, against {REFERENCE.relative_to(REPO)}\n")
    print("| run | tilt error [deg] | rotation error [rad] | stretch error [m] | steps "
          "accepted / rejected | step [ms] | wall [s] | wall / fixed 1 ms |")
    print("|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
