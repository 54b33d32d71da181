"""How far a rounding difference moves the reference runs: the figure behind the band floor.

Another CPU, libm or numpy runs the same physics with other roundings. The FMUs are
pure Python (IEEE arithmetic, ``math.fsum``), so what can differ is a libm result
(``sin``, ``cos``, ``exp``), the rounding of an input interpolated by fmpy (numpy) and
the rounding of a derived constant. Each is imitated by moving values by one unit in
the last place and re-running: every ``sin``/``cos``/``exp`` result by a random -1, 0
or +1 ulp (seeded), every input sample of the input file by a random -1, 0 or +1 ulp,
and each non-zero Real start value (for arm2: each physical parameter) by +1 ulp, one
at a time. The change of each column, max |perturbed - unperturbed| over the run,
is divided by the column's largest magnitude in the reference.

``python -m tools.rounding_runs [FMU_DIR]`` prints, per reference, its worst column
and cause, then the worst over all; the sidecars' band floor
(:data:`fmus.sidecar.BAND_FLOOR`) must stay well above it. Without FMU_DIR the FMUs
are built into a temporary folder; the arm2 runs use ``ssp/arm2.ssp`` (built on
demand). About 2 minutes. The planner references show 0: the planner takes its tables
as Strings and calls no libm function.
"""

from __future__ import annotations

import math
import random
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from orchestrator.check import read_table
from tests.support import reference_runs

REPO = reference_runs.REPO
ARM2_REF = REPO / "ssp" / "reference" / "arm2_ref.csv"
#: The arm2 parameters moved by 1 ulp: each drive's motor and gear, the body's masses,
#: lengths and sensor, the rotation winding's thermal model.
ARM2_PARAMETERS = (
    *(f"{joint}.{name}" for joint in ("rotation", "stretch", "lateral", "vertical")
      for name in ("P", "K_M", "K_a", "R", "L", "k")),
    *(f"body.{name}" for name in ("slope_deg", "g", "m_arm", "m_hand", "l_arm", "h_base",
                                  "m_body", "l_body", "r_gyration", "c_body", "T_sensor")),
    "rotation.R_th", "rotation.tau_th", "rotation.T_ambient")
LIBM = ("sin", "cos", "exp")


def _nudge(value: float, draw: float) -> float:
    """``value`` moved down one ulp (draw < 1/3), up one (draw > 2/3) or kept."""
    if draw < 1 / 3:
        return math.nextafter(value, -math.inf)
    return math.nextafter(value, math.inf) if draw > 2 / 3 else value


@contextmanager
def other_libm(seed: int = 1) -> Iterator[None]:
    """``math.sin``, ``cos``, ``exp`` off by a random ulp while inside (the FMUs share the
    interpreter, so their calls go through it)."""
    draws = random.Random(seed)
    originals = {name: getattr(math, name) for name in LIBM}

    def nudged(function: Callable[[float], float]) -> Callable[[float], float]:
        return lambda x: _nudge(function(x), draws.random())

    try:
        for name, function in originals.items():
            setattr(math, name, nudged(function))
        yield
    finally:
        for name, function in originals.items():
            setattr(math, name, function)


def relative_changes(base: dict[str, np.ndarray], other: dict[str, np.ndarray],
                     scales: dict[str, float]) -> dict[str, float]:
    """Column -> max |other - base| / the column's largest reference magnitude (0 for a
    column that is zero in the reference)."""
    return {name: float(np.max(np.abs(np.asarray(other[name], float)
                                      - np.asarray(base[name], float)))) / scale
            if scale else 0.0 for name, scale in scales.items()}


def _scales(csv: Path) -> dict[str, float]:
    table = read_table(csv)
    return {name: float(np.max(np.abs(table.column(name)))) for name in table.names}


def _worst(changes: dict[str, tuple[float, str]]) -> tuple[float, str, str]:
    name = max(changes, key=lambda column: changes[column][0])
    return changes[name][0], name, changes[name][1]


def _record(worst: dict[str, tuple[float, str]], cause: str,
            changes: dict[str, float]) -> None:
    for name, change in changes.items():
        if change > worst.get(name, (-1.0, ""))[0]:
            worst[name] = (change, cause)


def fmu_sensitivity(opt: Path, fmu_dir: Path) -> dict[str, tuple[float, str]]:
    """Column -> (worst relative change, its cause) of the FMU reference run of ``opt``."""
    from fmpy.util import read_csv

    run = reference_runs.load(opt)
    scales = _scales(run.csv)
    base = reference_runs.simulate(run, fmu_dir)
    worst: dict[str, tuple[float, str]] = {}
    with other_libm():
        _record(worst, "libm", relative_changes(base, reference_runs.simulate(run, fmu_dir),
                                                scales))
    for key, text in run.start_values.items():
        try:
            value = float(text)
        except ValueError:
            continue
        if value == 0.0 or text.lstrip("-").isdigit():  # Integers stay exact
            continue
        moved = reference_runs.ReferenceRun(
            run.opt, {**run.entries, f"StartValue.{key}": repr(math.nextafter(value, math.inf))})
        _record(worst, key, relative_changes(base, reference_runs.simulate(moved, fmu_dir),
                                             scales))
    if run.input_file is not None:
        from fmpy import simulate_fmu

        inputs = read_csv(str(run.input_file))
        draws = np.random.default_rng(1)
        for _ in range(3):
            moved_inputs = inputs.copy()
            for name in inputs.dtype.names[1:]:
                values = inputs[name].astype(float)
                moved_inputs[name] = [_nudge(v, d) for v, d in
                                      zip(values, draws.random(values.size), strict=True)]
            result = simulate_fmu(
                str(Path(fmu_dir) / run.fmu), start_time=run.number("StartTime"),
                stop_time=run.number("StopTime"), output_interval=run.number("OutputInterval"),
                start_values=run.start_values, input=moved_inputs, output=list(scales))
            _record(worst, "inputs", relative_changes(base, result, scales))
    return worst


def arm2_sensitivity() -> dict[str, tuple[float, str]]:
    """Column -> (worst relative change, its cause) of the default arm2 co-simulation."""
    import orchestrator

    scales = _scales(ARM2_REF)

    def run(parameters: dict[str, float] | None = None) -> dict[str, np.ndarray]:
        result = orchestrator.simulate(REPO / "ssp" / "arm2.ssp", variables=list(scales),
                                       parameters=parameters)
        return {name: result[name] for name in scales}

    base = run()
    values = {f"{p['component']}.{p['variable']}": p["value"] for p in
              orchestrator.simulate(REPO / "ssp" / "arm2.ssp", stop_time=0.01,
                                    variables=["rotation.q"]).record["parameters"]}
    worst: dict[str, tuple[float, str]] = {}
    with other_libm():
        _record(worst, "libm", relative_changes(base, run(), scales))
    for name in ARM2_PARAMETERS:
        moved = math.nextafter(float(values[name]), math.inf)
        _record(worst, name, relative_changes(base, run({name: moved}), scales))
    return worst


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    overall = (0.0, "", "")
    with tempfile.TemporaryDirectory(prefix="rounding_runs_") as tmp:
        fmu_dir = Path(argv[0]) if argv else Path(tmp)
        if not argv:
            from fmus.build import build_all

            build_all(fmu_dir)
        runs = [(opt.relative_to(REPO), lambda opt=opt: fmu_sensitivity(opt, fmu_dir))
                for opt in reference_runs.FMU_SIDECARS]
        runs.append((ARM2_REF.with_suffix(".opt").relative_to(REPO), arm2_sensitivity))
        for label, measure in runs:
            change, column, cause = _worst(measure())
            print(f"{label}: worst {change:.3g} of the largest |value| ({column}, {cause})",
                  flush=True)
            if change > overall[0]:
                overall = (change, f"{label} {column}", cause)
    print(f"worst over all: {overall[0]:.3g} ({overall[1]}, {overall[2]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
