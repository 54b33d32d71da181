"""The jerk-limited planner's limits of arm2, derived from its drives and its arm.

``python -m arm2.limits`` prints them; ``python -m arm2.limits --write`` writes
``ssp/arm2/parameters/scurve.ssv`` (the planner's profile 1 with these limits), and the
planner FMU's defaults are the same numbers
(``tests/fmus/quintic_planner/test_scurve.py`` checks both).

Per joint, from the physical parameter sets (motor at the shaft, transmission k). The
drive's voltage U = R·i + K_a·ω + L·di/dt must stay within the supply with a margin
(VOLTAGE_SHARE = 0.9 of U_max) at every instant of the move; the armature current
that holds the largest gravity load over the arm's travel, i_g = τ_g/K_M (rotation: the
arm horizontal at full extension; stretch: the arm vertical; lateral and vertical:
none), takes its IR drop R·i_g first, and what is left, U_free = 0.9 U_max − R·i_g, is
shared by the three terms of the motion:

* **speed** ``v_max = |k| · 0.40 · U_free / K_a``: the back-EMF's share;
* **acceleration** ``a_max = |k| · K_M · i_a / P`` with the accelerating current
  i_a = min(0.35 · U_free / R, 0.8 · I_max − i_g): the IR drop's share, or 80 % of the
  drive's current limit less the gravity current, whichever is smaller;
* **jerk** ``j_max = |k| · K_M · (0.25 · U_free / L) / P``: the inductive share, the
  current slewing at 0.25 · U_free / L.

The three shares add up to 1, so even where a plan's speed, acceleration and jerk all
reach their limits at once the feedforward voltage stays within 0.9 U_max. With the
whole arm's loads (``body.load_model`` 1) the lateral joint's acceleration loads the
rotation too, by the arm's first moment M = m_arm r_a + m_hand d3 (the arm upright in
a segment of Table 1; M at full stretch): the lateral's limits also keep that reaction
within the rotation's remaining 0.1 U_max, half of it IR drop and half inductive slew,
``a ≤ 0.05 U_max K_M,rot / (R_rot M)``, ``j ≤ 0.05 U_max K_M,rot / (L_rot M)``. Each
limit is rounded down to three significant digits. The shares are our drive-design
decisions (``docs/parameters.md``).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from orchestrator.ssp.reader import read_ssv

REPO = Path(__file__).resolve().parents[1]
PARAMETERS = REPO / "ssp" / "arm2" / "parameters"
SCURVE_SET = PARAMETERS / "scurve.ssv"
JOINTS = ("rotation", "stretch", "lateral", "vertical")
#: Share of the supply a plan's feedforward may use, and how the part left after the
#: gravity current's IR drop is shared by speed, acceleration and jerk; the share of
#: the current limit.
VOLTAGE_SHARE = 0.9
SPEED_SHARE, ACCELERATION_SHARE, JERK_SHARE = 0.40, 0.35, 0.25
CURRENT_SHARE = 0.8
#: The stretch's largest extension [m] (Table 1's 0.4655 m).
STRETCH_MAX = 0.4655


def round_down(value: float, digits: int = 3) -> float:
    """``value`` (> 0) rounded down to ``digits`` significant digits."""
    scale = 10.0 ** (digits - 1 - math.floor(math.log10(value)))
    return math.floor(value * scale * (1.0 + 1e-12)) / scale


def _numbers(path: Path) -> dict[str, float]:
    """The numeric values of a parameter set, name -> value."""
    found = {}
    for value in read_ssv(path).values:
        if isinstance(value.value, (int, float)) and not isinstance(value.value, bool):
            found[value.name] = float(value.value)
    return found


def gravity_loads(parameters: Path = PARAMETERS) -> dict[str, float]:
    """Largest gravity load at each motor shaft over the arm's travel [N·m]."""
    body = _numbers(parameters / "physical" / "body.ssv")
    g, m_arm, m_hand = body["g"], body["m_arm"], body["m_hand"]
    lever = m_arm * (STRETCH_MAX - 0.5 * body["l_arm"]) + m_hand * STRETCH_MAX
    return {"rotation": body["k_rotation"] * g * lever,
            "stretch": abs(body["k_stretch"]) * (m_arm + m_hand) * g,
            "lateral": 0.0, "vertical": 0.0}


def largest_load_inertias(parameters: Path = PARAMETERS) -> dict[str, float]:
    """The largest load inertia each drive gets from the body beyond its own P, over
    the arm's travel [kg·m²]: the rotation's at full stretch (the rod about the axis by
    the parallel-axis theorem and the hand, BodyTilt's J_load.rotation), none when the
    body gives the pose's loads only (``load_model`` 0: the drive's P holds the arm)."""
    body = _numbers(parameters / "physical" / "body.ssv")
    if int(body.get("load_model", 1)) == 0:
        return {}
    m_arm, m_hand, length = body["m_arm"], body["m_hand"], body["l_arm"]
    r_arm = STRETCH_MAX - 0.5 * length
    return {"rotation": m_arm * (r_arm * r_arm + length * length / 12.0)
            + m_hand * STRETCH_MAX * STRETCH_MAX}


def reaction_limits(parameters: Path = PARAMETERS) -> tuple[float, float]:
    """(a, j) [m/s², m/s³]: the lateral joint's acceleration and jerk whose reaction on
    the rotation (M a at the arm's largest first moment M) takes at most half the
    rotation's unused supply share each as IR drop and as inductive slew; infinite with
    the pose's loads (``load_model`` 0), which have no such reaction."""
    body = _numbers(parameters / "physical" / "body.ssv")
    if int(body.get("load_model", 1)) == 0:
        return math.inf, math.inf
    rotation = _numbers(parameters / "physical" / "rotation.ssv")
    moment = (body["m_arm"] * (STRETCH_MAX - 0.5 * body["l_arm"])
              + body["m_hand"] * STRETCH_MAX) * body["k_rotation"]
    budget = 0.5 * (1.0 - VOLTAGE_SHARE) * rotation["U_max"] * rotation["K_M"]  # [V·N·m/A]
    acceleration = budget / (rotation["R"] * moment) if rotation["R"] > 0.0 else math.inf
    jerk = budget / (rotation["L"] * moment)
    return acceleration, jerk


def derive(parameters: Path = PARAMETERS) -> dict[str, tuple[float, float, float]]:
    """(v_max, a_max, j_max) per joint [joint unit / s, / s², / s³]."""
    loads = gravity_loads(parameters)
    load_inertias = largest_load_inertias(parameters)
    limits = {}
    for joint in JOINTS:
        d = _numbers(parameters / "physical" / f"{joint}.ssv")
        k = abs(d["k"])
        holding = loads[joint] / d["K_M"]  # [A]
        free = VOLTAGE_SHARE * d["U_max"] - d["R"] * holding  # [V]
        if not free > 0.0:
            raise ValueError(f"{joint}: its gravity current's IR drop leaves no voltage to "
                             "move with")
        speed = k * SPEED_SHARE * free / d["K_a"]
        current = min(ACCELERATION_SHARE * free / d["R"] if d["R"] > 0.0 else math.inf,
                      CURRENT_SHARE * d["I_max"] - holding)
        inertia = d["P"] + k * k * load_inertias.get(joint, 0.0)
        acceleration = k * d["K_M"] * current / inertia
        jerk = k * d["K_M"] * (JERK_SHARE * free / d["L"]) / inertia
        if joint == "lateral":  # its reaction on the rotation (whole-arm loads)
            most_a, most_j = reaction_limits(parameters)
            acceleration, jerk = min(acceleration, most_a), min(jerk, most_j)
        limits[joint] = (round_down(speed), round_down(acceleration), round_down(jerk))
    return limits


def ssv_text(limits: dict[str, tuple[float, float, float]]) -> str:
    """The ``scurve`` parameter set: profile 1 and the limits."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             "<!-- The `scurve` set (docs/parameters.md), written by the write option of "
             "python -m arm2.limits: the planner's jerk-limited profile with the limits "
             "derived from the physical drives. Apply it on top of the physical set with "
             "the parameter-set option of orchestrate; setting planner.shortest to true "
             "makes each segment as short as the limits allow. -->",
             '<ssv:ParameterSet version="1.0" name="scurve"',
             '    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">',
             "  <ssv:Parameters>",
             '    <ssv:Parameter name="planner.profile"><ssv:Integer value="1"/>'
             "</ssv:Parameter>"]
    for joint, values in limits.items():
        for name, value in zip(("v_max", "a_max", "j_max"), values):
            lines.append(f'    <ssv:Parameter name="planner.{joint}.{name}">'
                         f'<ssv:Real value="{value!r}"/></ssv:Parameter>')
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"write {SCURVE_SET}")
    args = parser.parse_args(argv)
    limits = derive()
    for joint, (v, a, j) in limits.items():
        print(f"{joint}: v_max {v!r}, a_max {a!r}, j_max {j!r}")
    if args.write:
        SCURVE_SET.write_text(ssv_text(limits), encoding="utf-8")
        print(f"wrote {SCURVE_SET}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
