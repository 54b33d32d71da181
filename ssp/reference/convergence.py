"""Convergence of the arm2 co-simulation to the monolithic reference.

Runs ``ssp/arm2`` (an archive built afresh from the sources into a temporary folder,
or ``--ssp FILE``) with communication steps 0.5, 1, 2, 5, 10 and 20 ms, for the
Gauss-Seidel and the Jacobi coupling, and compares every run with the monolithic
reference ``ssp/reference/arm2_ref.csv`` (``make_arm2_reference.py``).

Error norm: for each of ``rotation.q`` [rad], ``stretch.q`` [m] and ``body.tilt``
[deg] the largest absolute difference to the reference over the times that the
reference and *every* run have in common. The reference is on a 0.01-s grid, the
20-ms run only lands on multiples of 0.02 s (and on the event times 5, 10, 15 s,
which are multiples of it), so the common set is the 0.02-s grid: 751 instants,
the same for all runs, so the errors of different steps compare like with like.
The observed order between consecutive steps h1 < h2 is
log(e2/e1) / log(h2/h1).

Writes ``docs/convergence.md`` (tables, command, interpretation) and prints the
tables. The file holds no wall times, so rerunning reproduces it byte for byte
(the runs' wall times are printed as progress only). Usage::

    python ssp/reference/convergence.py [--ssp FILE] [--output docs/convergence.md]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from orchestrator.observers import Recorder  # noqa: E402
from orchestrator.run import RunSettings, simulate  # noqa: E402

STEPS_MS = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)
ALGORITHMS = ("gauss-seidel", "jacobi")
QUANTITIES = (("rotation.q", "rad"), ("stretch.q", "m"), ("body.tilt", "deg"),
              ("rotation.i", "A"))
REFERENCE = HERE / "arm2_ref.csv"
DEFAULT_OUTPUT = REPO / "docs" / "convergence.md"


def read_reference(path: Path = REFERENCE) -> dict[str, np.ndarray]:
    """Columns of the reference CSV (quoted header, ``time`` first)."""
    with path.open(encoding="utf-8") as f:
        header = [name.strip().strip('"') for name in f.readline().split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return {name: data[:, i] for i, name in enumerate(header)}


def run(ssp: Path, algorithm: str, step: float) -> tuple[dict[str, np.ndarray], float]:
    """One co-simulation: recorded columns and wall time [s]."""
    variables = tuple(name for name, _ in QUANTITIES)
    recorder = Recorder()
    wall = time.perf_counter()
    simulate(ssp, RunSettings(step_size=step, algorithm=algorithm, variables=variables),
             [recorder])
    seconds = time.perf_counter() - wall
    table = recorder.array()
    return {name: np.asarray(table[name]) for name in table.dtype.names}, seconds


def common_indices(times: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """Indices into ``times`` of the instants of ``wanted`` (all must be present)."""
    idx = np.searchsorted(times, wanted - 1e-9)
    idx = np.minimum(idx, len(times) - 1)
    if np.max(np.abs(times[idx] - wanted)) > 1e-9:
        raise ValueError("a wanted instant is not a communication point of the run")
    return idx


def study(ssp: Path, reference: dict[str, np.ndarray]) -> dict:
    """All runs; errors[algorithm][step_ms][quantity] (wall times are only printed)."""
    runs = {}
    for algorithm in ALGORITHMS:
        for step_ms in STEPS_MS:
            runs[algorithm, step_ms] = run(ssp, algorithm, step_ms / 1000.0)
            print(f"  {algorithm:12s} h = {step_ms:4g} ms: {runs[algorithm, step_ms][1]:.1f} s",
                  flush=True)
    # Instants every run and the reference share.
    common = reference["time"]
    for columns, _ in runs.values():
        t = columns["time"]
        present = np.abs(t[np.minimum(np.searchsorted(t, common - 1e-9), len(t) - 1)]
                         - common) <= 1e-9
        common = common[present]
    ref_idx = common_indices(reference["time"], common)
    errors: dict = {a: {} for a in ALGORITHMS}
    for (algorithm, step_ms), (columns, _) in runs.items():
        idx = common_indices(columns["time"], common)
        errors[algorithm][step_ms] = {
            name: float(np.max(np.abs(columns[name][idx] - reference[name][ref_idx])))
            for name, _ in QUANTITIES}
    return {"errors": errors, "n_common": len(common),
            "common_step": float(np.min(np.diff(common))),
            "tilt_range": float(np.ptp(reference["body.tilt"]))}


def order(e1: float, e2: float, h1: float, h2: float) -> float:
    """Observed order between (h1, e1) and (h2, e2)."""
    if e1 <= 0.0 or e2 <= 0.0:
        return math.nan
    return math.log(e2 / e1) / math.log(h2 / h1)


def table(errors: dict) -> list[str]:
    """A markdown table of one algorithm: errors and observed orders per step."""
    head = "| h [ms] |"
    rule = "|---:|"
    for name, unit in QUANTITIES:
        head += f" {name} [{unit}] | order |"
        rule += "---:|---:|"
    lines = [head, rule]
    previous = None
    for step_ms in STEPS_MS:
        row = f"| {step_ms:g} |"
        for name, _ in QUANTITIES:
            e = errors[step_ms][name]
            if previous is None:
                row += f" {e:.3e} | – |"
            else:
                p = order(errors[previous][name], e, previous, step_ms)
                row += f" {e:.3e} | {p:.2f} |"
        lines.append(row)
        previous = step_ms
    return lines


def report(result: dict) -> str:
    """The markdown text of docs/convergence.md."""
    errors = result["errors"]
    gs, jac = errors["gauss-seidel"], errors["jacobi"]
    lead_ratio = gs[1.0]["rotation.q"] / jac[1.0]["rotation.q"]
    tilt_ratio = gs[1.0]["body.tilt"] / jac[1.0]["body.tilt"]
    plateau = [jac[h]["rotation.q"] for h in STEPS_MS if 1.0 <= h <= 10.0]
    p_i = [order(jac[a]["rotation.i"], jac[b]["rotation.i"], a, b)
           for a, b in zip(STEPS_MS, STEPS_MS[1:])]
    p_tilt = [order(jac[a]["body.tilt"], jac[b]["body.tilt"], a, b)
              for a, b in zip(STEPS_MS, STEPS_MS[1:])]
    names = ", ".join(f"`{name}`" for name, _ in QUANTITIES)
    lines = [
        "# Convergence of the arm2 co-simulation to the monolithic reference",
        "",
        "Generated by `python ssp/reference/convergence.py` (it builds the SSP archive",
        "from `ssp/arm2` and the FMU sources into a temporary folder and runs the",
        "orchestrator in-process: 12 runs, about half a minute). Reference:",
        "`ssp/reference/arm2_ref.csv`, the same physics and digital drives integrated as",
        "one model with the gravity loads and the body driven continuously",
        "(`ssp/reference/make_arm2_reference.py`, see `ssp/reference/readme.md`).",
        "",
        f"**Error norm.** For each of {names} the largest absolute",
        f"difference to the reference over the {result['n_common']} instants that the",
        f"reference and every run share (the {result['common_step']:g}-s grid 0–15 s: the",
        "20-ms run has no other 0.01-s points), so all steps are compared on the same",
        "instants. Observed order between consecutive steps h1 < h2:",
        "p = log(e2/e1) / log(h2/h1).",
        "",
        "The drives sample every Tc = 1 ms whatever the communication step h. For h > Tc",
        "a drive samples inside the step, extrapolating the planner's reference from the",
        "step start with its position, velocity, acceleration and jerk (jerk held), and",
        "uses the gravity load `tau_load` of the step start; for h = 0.5 ms it samples",
        "at every other step.",
        "",
        "## Jacobi (the SSD's default coupling)",
        "",
        *table(jac),
        "",
        "## Gauss–Seidel",
        "",
        *table(gs),
        "",
        "## Interpretation",
        "",
        "Independently of this study, the reference model run with the coupling of a",
        "Jacobi co-simulation at h = Tc (loads held over each control period, body fed",
        "the sampled joint motion) reproduces the co-simulation to round-off",
        "(tests/test_arm2_system.py). Every difference below is therefore coupling",
        "error, not a modelling difference.",
        "",
        "**Jacobi.** Every drive samples the exact reference at the step start.",
        "",
        "* *Joint positions do not converge with h above Tc: they sit on a plateau* of",
        f"  {min(plateau):.3e}–{max(plateau):.3e} rad (rotation) for 1 ≤ h ≤ 10 ms and",
        "  halve only at h = 0.5 ms. The drive cancels the gravity load by feedforward",
        "  (i_ff contains τ) and integrates its motor with the *same* held `tau_load`",
        "  input, so holding the load over a longer step changes the current the drive",
        "  draws, not how well it tracks. What remains is the reference's own tracking",
        "  error: there the load varies inside each 1-ms control period while the",
        "  feedforward uses its value at the sample — a Tc effect, independent of h.",
        "  At h = 0.5 ms the co-simulation refreshes the load in the middle of each",
        "  control period, which halves that mismatch (p = 1 between 0.5 and 1 ms). At",
        "  20 ms the larger jumps of the held load at each communication point (the",
        "  feedforward current jumps with it and the current loop needs ~1/λ = 20 ms",
        "  to follow) and the drive's extrapolation of the reference inside the step",
        "  (jerk held for up to 19 ms) start to show.",
        "* *The coupling error shows in the current:* `rotation.i` converges at first",
        f"  order (p = {min(p_i):.2f}–{max(p_i):.2f}), of the order of |dτ/dt|·h/2 / K_M",
        f"  (the load held over the step): {jac[1.0]['rotation.i']:.2e} A at the",
        "  default h = 1 ms.",
        f"* *The tilt converges at first order* (p = {min(p_tilt):.2f}–{max(p_tilt):.2f}):",
        "  the body holds the joint accelerations of the step start, so the arm's",
        "  reaction moment lags by about h/2;",
        f"  {jac[1.0]['body.tilt']:.2e} deg at 1 ms"
        f" ({100 * jac[1.0]['body.tilt'] / result['tilt_range']:.2g} % of the tilt range,",
        f"  {result['tilt_range']:.2f} deg).",
        "",
        "**Gauss–Seidel.** The planner is stepped first, so the drives receive the",
        "reference of the *end* of the step and treat it as the reference of its start",
        "(the planner's outputs carry no time stamp): the motion is executed one",
        "communication step early. The position error is the largest joint speed",
        f"times h — rotation {gs[1.0]['rotation.q']:.3e} rad at 1 ms (1.178 rad/s × 1 ms),",
        f"stretch {gs[1.0]['stretch.q']:.3e} m (0.05625 m/s × 1 ms) — {lead_ratio:.0f}×",
        "Jacobi's, strictly first order (p = 1.00), and it stays a lead of h (not Tc)",
        "below Tc. The body, stepped after the drives, also receives the leading",
        f"motion: its tilt error is {tilt_ratio:.1f}× Jacobi's. At the default h = 1 ms",
        "this lead alone breaks the project's rotation tracking bound",
        "(max |q − q_plan| = 1.18e-3 rad > 1e-3 rad), which is why the SSD selects",
        "Jacobi. Gauss–Seidel still converges to the same reference as h → 0.",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ssp", type=Path, help="SSP archive to run (default: build one)")
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT)
    args = parser.parse_args(argv)
    reference = read_reference()
    with tempfile.TemporaryDirectory(prefix="arm2_convergence_") as tmp:
        ssp = args.ssp
        if ssp is None:
            from arm2.build import build_ssp

            ssp = build_ssp(Path(tmp) / "arm2.ssp")
        result = study(ssp, reference)
    text = report(result)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
