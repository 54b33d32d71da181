"""Convergence of the arm2 co-simulation to the monolithic reference.

Runs ``ssp/arm2`` (an archive built afresh from the sources into a temporary folder,
or ``--ssp FILE``) with communication steps 0.5, 1, 2, 5, 10 and 20 ms: Jacobi with
the second-order coupling of the SSD as shipped (the body publishes its load rates,
the drives their jerks, each side extrapolates its inputs over the step), Jacobi with
the first-order coupling (the same system with the rate connections removed, so those
inputs stay at their default 0 and the drives hold the load, the body the joints'
accelerations), and Gauss-Seidel on the shipped system. Every run is compared with
the monolithic reference ``ssp/reference/arm2_ref.csv`` (``make_arm2_reference.py``).

Error norm: for each of ``rotation.q`` [rad], ``stretch.q`` [m], ``body.tilt`` [deg]
and ``rotation.i`` [A] the largest absolute difference to the reference over the times
that the reference and *every* run have in common. The reference is on a 0.01-s grid,
the 20-ms run only lands on multiples of 0.02 s (and on the event times 5, 10, 15 s,
which are multiples of it), so the common set is the 0.02-s grid: 751 instants,
the same for all runs, so the errors of different steps compare like with like.
The observed order between consecutive steps h1 < h2 is
log(e2/e1) / log(h2/h1).

Writes ``docs/convergence.md`` (tables, command, interpretation) and prints the
tables. Everything in the existing file from the heading :data:`PRESERVED_HEADING` on
(a section produced by another benchmark) is kept as it is, after the generated text.
The generated text holds no wall times, so rerunning reproduces it byte for byte
(the runs' wall times are printed as progress only). Usage::

    python ssp/reference/convergence.py [--ssp FILE] [--output docs/convergence.md]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
from lxml import etree

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from orchestrator.observers import Recorder  # noqa: E402
from orchestrator.run import run_ssp  # noqa: E402
from orchestrator.settings import RunSettings  # noqa: E402

STEPS_MS = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)
#: (label, algorithm, coupling) of the runs; coupling "second" is the SSD as shipped.
CASES = (("second", "jacobi", "second"), ("first", "jacobi", "first"),
         ("gauss-seidel", "gauss-seidel", "second"))
QUANTITIES = (("rotation.q", "rad"), ("stretch.q", "m"), ("body.tilt", "deg"),
              ("rotation.i", "A"))
REFERENCE = HERE / "arm2_ref.csv"
DEFAULT_OUTPUT = REPO / "docs" / "convergence.md"
#: The heading from which the existing docs/convergence.md is kept as it is.
PRESERVED_HEADING = "## Fixed steps against `--tolerance` (error against wall time)"
SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
#: Connections of the second-order coupling: (end element, end connector).
RATE_CONNECTIONS = frozenset(
    {("rotation", "tau_load_rate"), ("stretch", "tau_load_rate"),
     ("rotation", "tau_load_acc"), ("stretch", "tau_load_acc"),
     ("lateral", "tau_load_rate"), ("vertical", "tau_load_rate"),
     ("lateral", "tau_load_acc"), ("vertical", "tau_load_acc"),
     ("rotation", "J_load_rate"),
     ("body", "rotation.qddd"), ("body", "stretch.qddd"), ("body", "lateral.qddd")}
    | {(joint, f"{name}_ref") for joint in ("rotation", "stretch", "lateral", "vertical")
       for name in ("qdddd", "qddddd")})


def read_reference(path: Path = REFERENCE) -> dict[str, np.ndarray]:
    """Columns of the reference CSV (quoted header, ``time`` first)."""
    with path.open(encoding="utf-8") as f:
        header = [name.strip().strip('"') for name in f.readline().split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return {name: data[:, i] for i, name in enumerate(header)}


def first_order_system(ssp: Path, folder: Path) -> Path:
    """The system of ``ssp`` unpacked into ``folder`` with the connections of the
    second-order coupling removed (:data:`RATE_CONNECTIONS`: the loads' first and second
    derivatives, the joints' jerks, the planner's snap and crackle), so those inputs keep
    their default 0: the coupling of before they existed. Returns the folder
    (``orchestrate`` runs it as is)."""
    with zipfile.ZipFile(ssp) as archive:
        archive.extractall(folder)
    ssd = folder / "SystemStructure.ssd"
    tree = etree.parse(str(ssd))
    removed = 0
    for connection in tree.iter(f"{{{SSD_NS}}}Connection"):
        if (connection.get("endElement"), connection.get("endConnector")) in RATE_CONNECTIONS:
            connection.getparent().remove(connection)
            removed += 1
    if removed != len(RATE_CONNECTIONS):
        raise ValueError(f"{ssd}: found {removed} of the {len(RATE_CONNECTIONS)} rate "
                         "connections")
    tree.write(str(ssd), xml_declaration=True, encoding="UTF-8")
    return folder


def run(ssp: Path, algorithm: str, step: float) -> tuple[dict[str, np.ndarray], float]:
    """One co-simulation: recorded columns and wall time [s]."""
    variables = tuple(name for name, _ in QUANTITIES)
    recorder = Recorder()
    wall = time.perf_counter()
    run_ssp(ssp, RunSettings(step_size=step, algorithm=algorithm, variables=variables),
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


def study(systems: dict[str, Path], reference: dict[str, np.ndarray]) -> dict:
    """All runs; errors[case][step_ms][quantity] (wall times are only printed).

    ``systems`` maps a coupling ("first", "second") to the system to run."""
    runs = {}
    for label, algorithm, coupling in CASES:
        for step_ms in STEPS_MS:
            runs[label, step_ms] = run(systems[coupling], algorithm, step_ms / 1000.0)
            print(f"  {label:12s} h = {step_ms:4g} ms: {runs[label, step_ms][1]:.1f} s",
                  flush=True)
    # Instants every run and the reference share.
    common = reference["time"]
    for columns, _ in runs.values():
        t = columns["time"]
        present = np.abs(t[np.minimum(np.searchsorted(t, common - 1e-9), len(t) - 1)]
                         - common) <= 1e-9
        common = common[present]
    ref_idx = common_indices(reference["time"], common)
    errors: dict = {label: {} for label, _, _ in CASES}
    for (label, step_ms), (columns, _) in runs.items():
        idx = common_indices(columns["time"], common)
        errors[label][step_ms] = {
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
    """A markdown table of one case: errors and observed orders per step."""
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


def preserved_tail(existing: str) -> str:
    """The part of an existing docs/convergence.md kept by a rerun: from the line that
    is :data:`PRESERVED_HEADING` to the end ("" when the file has no such heading)."""
    lines = existing.splitlines(keepends=True)
    for index, line in enumerate(lines):
        if line.rstrip("\n") == PRESERVED_HEADING:
            return "".join(lines[index:])
    return ""


def compose(generated: str, existing: str) -> str:
    """The new file: the generated text, then the preserved tail of ``existing``."""
    tail = preserved_tail(existing)
    if not tail:
        return generated
    return generated.rstrip("\n") + "\n\n" + tail


def report(result: dict) -> str:
    """The markdown text of docs/convergence.md (without the preserved tail)."""
    errors = result["errors"]
    new, old, gs = errors["second"], errors["first"], errors["gauss-seidel"]
    names = ", ".join(f"`{name}`" for name, _ in QUANTITIES)

    def p(case: dict, name: str, h1: float, h2: float) -> float:
        return order(case[h1][name], case[h2][name], h1, h2)

    def spread(case: dict, name: str, steps: tuple[float, ...]) -> str:
        values = [p(case, name, a, b) for a, b in zip(steps, steps[1:])]
        return f"{min(values):.2f}–{max(values):.2f}"

    plateau = [old[h]["rotation.q"] for h in STEPS_MS if 1.0 <= h <= 10.0]
    floor = [new[h]["body.tilt"] for h in STEPS_MS if 1.0 <= h <= 5.0]
    lines = [
        "# Convergence of the arm2 co-simulation to the monolithic reference",
        "",
        "Generated by `python ssp/reference/convergence.py` (it builds the SSP archive",
        "from `ssp/arm2` and the FMU sources into a temporary folder and runs the",
        "orchestrator in-process: 18 runs, one to two minutes). Reference:",
        "`ssp/reference/arm2_ref.csv`, the same physics and digital drives integrated as",
        "one model with the gravity loads and the body driven continuously",
        "(`ssp/reference/make_arm2_reference.py`, see `ssp/reference/readme.md`).",
        "",
        f"**Error norm.** For each of {names} the largest absolute",
        f"difference to the reference over the {result['n_common']} instants that the",
        f"reference and every run share (the {result['common_step']:.2g}-s grid 0–15 s: the",
        "20-ms run has no other 0.01-s points), so all steps are compared on the same",
        "instants. Observed order between consecutive steps h1 < h2:",
        "p = log(e2/e1) / log(h2/h1).",
        "",
        "## The two couplings",
        "",
        "The drives sample every Tc = 1 ms whatever the communication step h (for",
        "h = 0.5 ms at every other step). Every signal that crosses an FMU boundary is",
        "known only at communication points; what decides the coupling error is how the",
        "receiver continues it over the step.",
        "",
        "* **Second order (the SSD as shipped).** Each such signal comes with the",
        "  derivatives the receiver needs, as ordinary FMI 2 outputs and inputs, so any",
        "  host that connects them gets this coupling (no input-derivative interface, no",
        "  master support):",
        "  * body → drives: `tau_load` with `tau_load_rate` and `tau_load_acc`, its first",
        "    and second time derivatives in closed form from the joints' q, q̇, q̈; each",
        "    drive continues its load with a parabola, in the motor's dynamics (exact",
        "    first- and second-order hold) and in the feedforward at every sample;",
        "  * drives → body: q, q̇, q̈ with `qddd`, the drive's jerk (the mean slope of",
        "    its acceleration over its last control period: the voltage, and with it the",
        "    current's slope, jumps at every sample); the body continues the joint motion",
        "    with constant jerk;",
        "  * planner → drives: q, q̇, q̈, jerk with snap and crackle (`qdddd`, `qddddd`),",
        "    so that a drive's extrapolation of the plan is exact inside a quintic segment",
        "    (the master lands on every segment boundary).",
        "* **First order.** The same system with those connections removed: the inputs",
        "  keep their default 0, so the drives hold `tau_load` over the step and",
        "  extrapolate the plan with its jerk held, and the body holds the joints'",
        "  accelerations — what the FMUs did before these signals existed, to the bit",
        "  (`tests/system/test_coupling_order.py` compares with the outputs of that code).",
        "",
        "## Jacobi, second-order coupling (the SSD's default, h = 10 ms)",
        "",
        *table(new),
        "",
        "## Jacobi, first-order coupling (derivative connections removed)",
        "",
        *table(old),
        "",
        "## Gauss–Seidel (second-order connections)",
        "",
        *table(gs),
        "",
        "## Interpretation",
        "",
        "Independently of this study, the reference model run with the sampled coupling",
        "of a Jacobi co-simulation reproduces the co-simulation to round-off: second",
        "order at the SSD's 10-ms step (tests/system/test_arm2_system.py, 1e-12 deg of tilt)",
        "and first order at 5 ms (tests/system/test_coupling_order.py). Every difference below",
        "is therefore coupling error, not a modelling difference.",
        "",
        "**First order.**",
        "",
        "* *Joint positions sit on a plateau* of",
        f"  {min(plateau):.3e}–{max(plateau):.3e} rad (rotation) for 1 ≤ h ≤ 10 ms and",
        "  halve only at h = 0.5 ms. The drive cancels the gravity load by feedforward",
        "  and integrates its motor with the *same* held `tau_load`, so holding the load",
        "  over a longer step changes the current it draws, not how well it tracks. What",
        "  remains is a Tc effect: the reference's load varies inside each 1-ms control",
        "  period while the co-simulation's motor sees it constant.",
        "* *The current and the tilt converge at first order*: `rotation.i`",
        f"  p = {spread(old, 'rotation.i', STEPS_MS)} (the load held over the step, of",
        "  the order of |dτ/dt|·h/2 / K_M), `body.tilt`",
        f"  p = {spread(old, 'body.tilt', STEPS_MS)} (the body holds the joints'",
        "  accelerations, so the arm's reaction moment lags by about h/2):",
        f"  {old[1.0]['body.tilt']:.2e} deg and {old[1.0]['rotation.i']:.2e} A at 1 ms,",
        f"  {old[5.0]['body.tilt']:.2e} deg and {old[5.0]['rotation.i']:.2e} A at 5 ms.",
        "",
        "**Second order.**",
        "",
        "* *Every quantity converges at about second order or better from 5 ms up*, and",
        "  the plateau of the joint positions is gone: the drive's motor sees the load",
        "  continued inside every hold, as the reference's does. Between 5 and 10 ms:",
        f"  `body.tilt` p = {p(new, 'body.tilt', 5.0, 10.0):.2f},",
        f"  `rotation.q` p = {p(new, 'rotation.q', 5.0, 10.0):.2f},",
        f"  `stretch.q` p = {p(new, 'stretch.q', 5.0, 10.0):.2f},",
        f"  `rotation.i` p = {p(new, 'rotation.i', 5.0, 10.0):.2f} (the parabola leaves",
        "  an error of τ⃛ s³/6 in the load: third order in the current).",
        "* *At 10 ms, the SSD's step, every error is below the first-order coupling's at",
        f"  1 ms*: tilt {new[10.0]['body.tilt']:.2e} deg",
        f"  ({old[1.0]['body.tilt'] / new[10.0]['body.tilt']:.0f}× below"
        f" {old[1.0]['body.tilt']:.2e}),",
        f"  rotation.q {new[10.0]['rotation.q']:.2e} rad"
        f" ({old[1.0]['rotation.q'] / new[10.0]['rotation.q']:.0f}×),",
        f"  stretch.q {new[10.0]['stretch.q']:.2e} m"
        f" ({old[1.0]['stretch.q'] / new[10.0]['stretch.q']:.0f}×),",
        f"  rotation.i {new[10.0]['rotation.i']:.2e} A"
        f" ({old[1.0]['rotation.i'] / new[10.0]['rotation.i']:.0f}×); the other",
        "  columns too (`ssp/reference/readme.md`: all 41 columns of a default run).",
        f"  At 20 ms the tilt error is {new[20.0]['body.tilt']:.2e} deg, still below it;",
        "  10 ms is the SSD's step because it is the largest one whose results land on",
        "  the reference's 0.01-s grid (a 20-ms result would have to be interpolated to",
        "  be compared there, and the interpolation error would swamp the coupling",
        "  error), and it leaves a margin of",
        f"  {old[1.0]['body.tilt'] / new[10.0]['body.tilt']:.0f}× on the tilt.",
        "* *The tilt has a floor* of",
        f"  {min(floor):.2e}–{max(floor):.2e} deg for 1 ≤ h ≤ 5 ms",
        f"  ({100 * max(floor) / result['tilt_range']:.1g} % of the tilt range,",
        f"  {result['tilt_range']:.2f} deg), which does not shrink with h: a Tc effect.",
        "  Inside each control period the drive's acceleration is not linear (the held",
        "  voltage lets the current's slope decay across the period, and the next",
        "  sample makes it jump back); the body, given the motion at period boundaries,",
        "  continues it smoothly and misses this ripple, whose mean is not zero. At",
        "  h = 0.5 ms the body also sees the middle of every other period:",
        f"  {new[0.5]['body.tilt']:.2e} deg. (Measured while looking for it: the same",
        "  floor with the plan's exact jerk in place of the drive's estimate, and with",
        "  the body's RK4 substep cut from 1 ms to 0.25 ms.) Above 5 ms the",
        "  second-order error passes it.",
        "",
        "**Gauss–Seidel.** The planner is stepped first, so the drives receive the",
        "reference of the *end* of the step and treat it as the reference of its start",
        "(the planner's outputs carry no time stamp): the motion is executed one",
        "communication step early, whatever the derivatives. The position error is the",
        f"largest joint speed times h — rotation {gs[1.0]['rotation.q']:.3e} rad at 1 ms",
        f"(1.178 rad/s × 1 ms), stretch {gs[1.0]['stretch.q']:.3e} m (0.05625 m/s × 1 ms)",
        "— strictly first order (p = 1.00), and it stays a lead of h (not Tc) below Tc.",
        "At 1 ms this lead alone breaks the project's rotation tracking bound",
        "(max |q − q_plan| = 1.18e-3 rad > 1e-3 rad), which is why the SSD selects",
        "Jacobi. Gauss–Seidel still converges to the same reference as h → 0.",
        "",
        "The section below was produced with the first-order coupling (the system before",
        "the derivative connections, initial step 1 ms); its fixed-step rows are those of",
        "the first-order table above.",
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
        first = first_order_system(ssp, Path(tmp) / "first_order")
        result = study({"second": ssp, "first": first}, reference)
    existing = args.output.read_text(encoding="utf-8") if args.output.is_file() else ""
    from arm2.pages import page, stamped

    text = stamped(compose(report(result), existing), page("docs/convergence.md"))
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
