"""Independent reference results of the QuinticPlanner FMU (FMI cross-check style).

The FMU evaluates the closed form ``q0 + Δ(10s³ - 15s⁴ + 6s⁵)``. This script does not
use it (nor any code of the FMU): for every segment it solves the linear system of
the paper's eq. (24) — position, velocity and acceleration prescribed at both ends —
with :func:`numpy.linalg.solve` and evaluates the polynomial with
:func:`numpy.polyval`; the cubic baseline solves the 4×4 system of position and
velocity at both ends.

The system is posed in the normalised time ``s = (t - t0) / T`` of the segment
(so ``t0 = 0``, ``tf = 1`` in eq. (24), and the boundary derivatives scale by
``T^k``); in absolute time the matrix would be ill-conditioned for the late
segments (t⁵ = 7.6e5 at 15 s). Derivatives follow from :func:`numpy.polyder`
divided by ``T^k``.

Conventions shared with the FMU (its interface contract, not its code): positions
are held before the first and after the last via time; at a via point the segment
starting there is reported (right-continuous); ``next_event_time`` is the first
via time strictly after t, or the last via time when there is none.

Writes beside this file:

* ``QuinticPlanner_ref.csv`` — order 5, default parameters (Table 1 in SI);
* ``QuinticPlanner_cubic_ref.csv`` — order 3, same table;
* ``QuinticPlanner_ref.opt`` / ``QuinticPlanner_cubic_ref.opt`` — the sidecars
  (``fmus/sidecar.py``): experiment, every parameter of the run (``order`` and the
  via-point tables as the FMU's String values), comparison tolerances.

Run: ``python fmus/quintic_planner/make_reference.py``. The output is deterministic.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fmus.sidecar import write_sidecar

HERE = Path(__file__).resolve().parent

# Table 1 of the paper in SI units (errata E1: the printed "cm" are millimetres).
VIA_TIMES = [0.0, 5.0, 10.0, 15.0]
TABLE_1 = {
    "rotation": [-math.pi / 2, math.pi / 2, math.pi / 2, math.pi / 2],  # θ2 [rad]
    "stretch": [0.3155, 0.4655, 0.4655, 0.4655],                       # d3 [m]
    "lateral": [0.0085, 0.0085, 0.1865, 0.1865],                       # d1 [m]
    "vertical": [-0.1585, -0.1585, -0.1585, -0.0010],                  # d4 [m]
}
SUFFIXES = ("q", "qd", "qdd", "qddd")
START, STOP, STEP = 0.0, 15.0, 0.01
# Max |FMU - reference| per column, measured with `fmpy simulate` as each sidecar says
# (communication step 0.01 s): `python -m tests.support.reference_runs`. The sidecars'
# tolerances are 5-10x these, or the column's band floor (1e-9 of its largest
# magnitude) where that is larger: all of them here (fmus/sidecar.py).
MEASURED: dict[int, dict[str, float]] = {
    5: {"rotation.q": 4.44e-15, "rotation.qd": 3.66e-15, "rotation.qdd": 2.66e-15,
        "rotation.qddd": 2.22e-15, "stretch.q": 4.44e-16, "stretch.qd": 2.12e-16,
        "stretch.qdd": 1.41e-16, "stretch.qddd": 1.11e-16, "lateral.q": 3.33e-16,
        "lateral.qd": 2.5e-16, "lateral.qdd": 2.62e-16, "lateral.qddd": 1.25e-16,
        "vertical.q": 4.72e-16, "vertical.qd": 2.56e-16, "vertical.qdd": 1.32e-16,
        "vertical.qddd": 1.25e-16, "next_event_time": 0.0},
    3: {"rotation.q": 1.33e-15, "rotation.qd": 5.55e-16, "rotation.qdd": 4.44e-16,
        "rotation.qddd": 5.55e-17, "stretch.q": 1.11e-16, "stretch.qd": 4.34e-17,
        "stretch.qdd": 2.08e-17, "stretch.qddd": 5.2e-18, "lateral.q": 5.55e-17,
        "lateral.qd": 3.64e-17, "lateral.qdd": 2.08e-17, "lateral.qddd": 0.0,
        "vertical.q": 5.55e-17, "vertical.qd": 4.7e-17, "vertical.qdd": 2.08e-17,
        "vertical.qddd": 1.73e-18, "next_event_time": 0.0},
}


def boundary_matrix(order: int) -> np.ndarray:
    """Rows of eq. (24) for t0 = 0, tf = 1 (highest power first, as numpy.polyval).

    order 5: x, x' and x'' at both ends (6×6); order 3: x and x' at both ends (4×4).
    """
    n = order + 1
    rows = []
    derivatives = 3 if order == 5 else 2
    for k in range(derivatives):
        for s in (0.0, 1.0):
            row = []
            for power in range(order, -1, -1):
                if power < k:
                    row.append(0.0)
                else:
                    factor = math.prod(range(power - k + 1, power + 1))
                    row.append(factor * s ** (power - k))
            rows.append(row)
    matrix = np.array(rows, dtype=float)
    assert matrix.shape == (n, n)
    return matrix


def segment_coefficients(order: int, q0: float, qf: float) -> np.ndarray:
    """Polynomial coefficients in s of a rest-to-rest segment from q0 to qf."""
    matrix = boundary_matrix(order)
    rhs = np.zeros(order + 1)
    rhs[0], rhs[1] = q0, qf  # rows: x(0), x(1), then zero derivatives
    return np.linalg.solve(matrix, rhs)


def evaluate(order: int, times: list[float], values: list[float],
             t: float) -> tuple[float, float, float, float]:
    """Position and its first three time derivatives at t [s].

    Units: those of ``values`` per s^k. Hold outside [times[0], times[-1]);
    right-continuous at the via times.
    """
    if t < times[0]:
        return values[0], 0.0, 0.0, 0.0
    if t >= times[-1]:
        return values[-1], 0.0, 0.0, 0.0
    k = int(np.searchsorted(times, t, side="right")) - 1
    t0, duration = times[k], times[k + 1] - times[k]
    coefficients = segment_coefficients(order, values[k], values[k + 1])
    s = (t - t0) / duration
    result = []
    poly = coefficients
    for n in range(4):
        result.append(float(np.polyval(poly, s)) / duration**n)
        poly = np.polyder(poly) if len(poly) > 1 else np.zeros(1)
    return result[0], result[1], result[2], result[3]


def next_event(times: list[float], t: float) -> float:
    """First via time strictly after t [s], else the last via time."""
    later = [b for b in times if b > t]
    return later[0] if later else times[-1]


def table(order: int) -> tuple[list[str], list[list[float]]]:
    """Header and rows (time, 16 outputs, next_event_time) on the reference grid."""
    header = ["time"] + [f"{axis}.{s}" for axis in TABLE_1 for s in SUFFIXES]
    header.append("next_event_time")
    rows = []
    n = round((STOP - START) / STEP)
    for i in range(n + 1):
        t = START + i * STEP if i < n else STOP
        row = [t]
        for values in TABLE_1.values():
            row.extend(evaluate(order, VIA_TIMES, values, t))
        row.append(next_event(VIA_TIMES, t))
        rows.append(row)
    return header, rows


def _number(x: float) -> str:
    """Shortest round-trip decimal of x."""
    x = x + 0.0  # no negative zeros in the files
    return repr(float(x))


def write_csv(path: Path, header: list[str], rows: list[list[float]]) -> None:
    """FMI cross-check CSV: quoted names in the first row, LF line ends."""
    lines = [",".join(f'"{name}"' for name in header)]
    lines += [",".join(_number(x) for x in row) for row in rows]
    path.write_text("\n".join(lines) + "\n", encoding="ascii", newline="\n")


REFERENCE_FILES = ("QuinticPlanner_ref.csv", "QuinticPlanner_cubic_ref.csv",
                   "QuinticPlanner_ref.opt", "QuinticPlanner_cubic_ref.opt")


def start_values(order: int) -> dict[str, object]:
    """Every parameter of the planner run of ``order`` (the tables as FMU Strings)."""
    values: dict[str, object] = {"order": order,
                                 "via_times": " ".join(repr(t) for t in VIA_TIMES)}
    for axis, via in TABLE_1.items():
        values[f"{axis}.via"] = " ".join(repr(q) for q in via)
    return values


def main(dest: Path = HERE) -> list[Path]:
    """Write the reference files into ``dest`` (default: beside this script)."""
    dest.mkdir(parents=True, exist_ok=True)
    ref, cubic, ref_opt, cubic_opt = (dest / name for name in REFERENCE_FILES)
    for order, path, opt in ((5, ref, ref_opt), (3, cubic, cubic_opt)):
        header, rows = table(order)
        write_csv(path, header, rows)
        scales = dict(zip(header[1:], np.max(np.abs(np.array(rows)[:, 1:]), axis=0)))
        write_sidecar(opt, start=START, stop=STOP, step=STEP, output_interval=STEP,
                      fmu="QuinticPlanner.fmu", start_values=start_values(order),
                      measured=MEASURED[order],
                      scales={name: float(value) for name, value in scales.items()})
    return [ref, cubic, ref_opt, cubic_opt]


if __name__ == "__main__":
    main()
