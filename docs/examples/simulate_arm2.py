"""Run arm2 from Python, look at the results with their units, check them against the
monolithic reference.

    python docs/examples/simulate_arm2.py                  # the full 15 s
    python docs/examples/simulate_arm2.py --stop-time 2 --output arm2.csv

Run from anywhere; the archive ssp/arm2.ssp is built from its sources if needed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import orchestrator

REPO = Path(__file__).resolve().parents[2]
ARCHIVE = REPO / "ssp" / "arm2.ssp"
REFERENCE = REPO / "ssp" / "reference" / "arm2_ref.csv"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, help="[s] (default: the SSD's, 15 s)")
    parser.add_argument("--output", type=Path, help="also write the CSV and run record")
    args = parser.parse_args()

    result = orchestrator.simulate(ARCHIVE, stop_time=args.stop_time, output=args.output)
    frame = result.dataframe()  # index: time [s]; columns: INSTANCE.VARIABLE
    units = frame.attrs["units"]
    print(f"status: {result.status}")
    print(f"verdict: {result.verdict}")
    print(f"rows: {len(frame)}")
    print(f"final body.tilt: {frame['body.tilt'].iloc[-1]:.10g} {units['body.tilt']}")
    peak = frame["rotation.U_applied"].abs().max()
    print(f"peak |rotation.U_applied|: {peak:.10g} {units['rotation.U_applied']}")
    for name in ("rotation.q", "stretch.q"):
        print(f"final {name}: {frame[name].iloc[-1]:.10g} {units[name]}")

    # The reference covers 0-15 s; a shorter run is compared where they overlap. The
    # tolerances come from arm2_ref.opt beside the reference.
    comparison = orchestrator.compare(result, REFERENCE, allow_partial=True)
    worst = max(comparison.columns, key=lambda column: column.worst_ratio)
    print(f"worst column: {worst.name} ({worst.worst_ratio:.3g} of its band "
          f"at t = {worst.worst_time:g} s)")
    reference = REFERENCE.relative_to(REPO).as_posix()
    print(f"compare with {reference}: {comparison.report().splitlines()[-1]}")
    return 0 if comparison.passed else 1


if __name__ == "__main__":
    raise SystemExit(main())
