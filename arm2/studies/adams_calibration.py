"""Calibrate the joints' friction and counterbalance against the paper's ADAMS loads.

``python -m arm2.studies.adams_calibration`` runs arm2 (Table 1, quintic, the physical
set) and finds

* for the lateral and vertical joints the Coulomb friction coefficient ``friction_mu``
  (of the normal force the body FMU gives each joint's guide, ``normal_force.*``) at
  which the peak |joint force| during the joint's own move (5-10 s, resp. 10-15 s) is
  the paper's ADAMS peak (47.13 N, 10.68 N), each on its own and then one common
  coefficient for both;
* for the stretch joint the ``counterbalance`` (the fraction of its gravity load a
  balancer carries) at which its peak force during its move (0-5 s) is ADAMS's 27.82 N;
* for the rotation joint the peak torque without and with a full counterbalance (ADAMS:
  0.4318 N·m).

The joint force is the drive's ``force`` output, K_M·i/k, at the communication points
(10 ms). Stiction ratio 1 (static = kinetic): the paper gives no breakaway. The shipped
``ssp/arm2/parameters/adams.ssv`` holds the result; its test
(``tests/fmus/joint_motor/test_friction.py``) checks that the set reproduces the ADAMS peaks.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

REPO = Path(__file__).resolve().parents[2]
SSP = REPO / "ssp" / "arm2.ssp"
ADAMS_SET = REPO / "ssp" / "arm2" / "parameters" / "adams.ssv"
# The paper's ADAMS peak joint loads (section 4.1), in N (rotation: N·m from N·mm).
ADAMS_PEAK = {"rotation": 0.431837, "stretch": 27.8153, "lateral": 47.1257,
              "vertical": 10.6796}
# Each joint's own move in Table 1 [s].
MOVE = {"rotation": (0.0, 5.0), "stretch": (0.0, 5.0), "lateral": (5.0, 10.0),
        "vertical": (10.0, 15.0)}


def peak_forces(parameters: Mapping[str, float] | None = None,
                parameter_sets: tuple[Path, ...] = ()) -> dict[str, float]:
    """Peak |force| of every joint during its own move [N, rotation N·m]."""
    from orchestrator.api import simulate

    result = simulate(SSP, parameters=dict(parameters or {}), parameter_sets=parameter_sets,
                      variables=[f"{j}.force" for j in MOVE])
    t = result["time"]
    peaks = {}
    for joint, (t0, t1) in MOVE.items():
        inside = (t > t0) & (t <= t1)
        peaks[joint] = float(np.max(np.abs(result[f"{joint}.force"][inside])))
    return peaks


def calibrate_mu(joint: str, bracket: tuple[float, float] = (0.0, 2.0)) -> float:
    """The friction_mu of ``joint`` at which its peak force is ADAMS's (xtol 1e-4)."""
    def excess(mu: float) -> float:
        return peak_forces({f"{joint}.friction_mu": mu})[joint] - ADAMS_PEAK[joint]
    return float(brentq(excess, *bracket, xtol=1e-4))


def calibrate_counterbalance(joint: str) -> float:
    """The counterbalance of ``joint`` at which its peak force is ADAMS's (xtol 1e-4)."""
    def excess(share: float) -> float:
        return peak_forces({f"{joint}.counterbalance": share})[joint] - ADAMS_PEAK[joint]
    return float(brentq(excess, 0.0, 1.0, xtol=1e-4))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args(argv)
    frictionless = peak_forces()
    mu = {joint: calibrate_mu(joint) for joint in ("lateral", "vertical")}
    common = round(0.5 * (mu["lateral"] + mu["vertical"]), 2)
    with_common = peak_forces({"lateral.friction_mu": common, "vertical.friction_mu": common})
    share = calibrate_counterbalance("stretch")
    balanced = peak_forces({"rotation.counterbalance": 1.0})
    shipped = peak_forces(parameter_sets=(ADAMS_SET,))
    print("| joint | ADAMS peak | frictionless | calibration | with it | adams.ssv |")
    print("|---|---|---|---|---|---|")
    for joint in ("lateral", "vertical"):
        print(f"| {joint} | {ADAMS_PEAK[joint]:.4g} N | {frictionless[joint]:.4g} N | "
              f"friction_mu = {mu[joint]:.4f} (common {common}) | "
              f"{with_common[joint]:.4g} N ({with_common[joint] / ADAMS_PEAK[joint] - 1:+.1%})"
              f" | {shipped[joint]:.4g} N |")
    print(f"| stretch | {ADAMS_PEAK['stretch']:.4g} N | {frictionless['stretch']:.4g} N | "
          f"counterbalance = {share:.4f} | - | {shipped['stretch']:.4g} N |")
    print(f"| rotation | {ADAMS_PEAK['rotation']:.4g} N·m | {frictionless['rotation']:.4g} N·m"
          f" | counterbalance = 1 | {balanced['rotation']:.4g} N·m "
          f"({balanced['rotation'] / ADAMS_PEAK['rotation']:.2f}x) | "
          f"{shipped['rotation']:.4g} N·m |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
