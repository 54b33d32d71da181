"""Measure the drive's saturation strategies on plans that are slightly and grossly too fast.

``python -m arm2.studies.saturation_strategies`` prints the table of the joint motor
readme (``fmus/joint_motor/readme.md``, section *Beyond the voltage limit*): for every
case and every strategy of the ``saturation_strategy`` parameter (0 clamping with
conditional integration, 1 clamping with back-calculation, 2 regeneration: clamping
within the following-error window, the reference governor beyond it) the peak
tracking error, the time the voltage is clipped, the recovery time and the overshoot,
and which strategies meet the selection rule:

* transient cases (a cubic plan a little too fast: a few clipped samples): peak tracking
  error within 10 % or 1e-4 rad (1e-5 m) of the best strategy's, whichever is larger;
* gross cases (far beyond the drive): recovers wherever any strategy recovers, and the
  recovery time and overshoot within 10 % of the best (or within 1e-3 s / one window of
  it, the resolution of the measurement).

Cases: in arm2 (the whole system, gravity loads from the body, the physical parameter
set): the cubic 4.0-s first segment (rotation and stretch), the quintic π rad in 1.0 s
and in 0.8 s (the stretch moves 0.15 m in the same segment); on one drive alone (the
physical rotation and stretch motors, no load; the rotation carrying the arm's
inertia in the start pose, 0.199 kg·m²): reference steps of 0.1 rad and 1 rad,
resp. 0.01 m and 0.1 m. Recovery is the time after the reference has reached its target
until the joint stays within the window (1e-3 rad, 1e-4 m) to the end; overshoot is the
largest excursion beyond the target in the direction of the move after that instant.
"""

from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fmus.body_tilt.body_tilt_model import BodyParameters, rotation_inertia
from fmus.joint_motor.joint_motor_control import STRATEGIES, Reference
from fmus.joint_motor.joint_motor_model import JointDrive
from fmus.joint_motor.joint_motor_plant import MotorParameters

REPO = Path(__file__).resolve().parents[2]
PHYSICAL = REPO / "ssp" / "arm2" / "parameters" / "physical"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
WINDOW = {"rotation": 1e-3, "stretch": 1e-4}
UNIT = {"rotation": "rad", "stretch": "m"}
# Table-1 first segment.
START = {"rotation": -math.pi / 2, "stretch": 0.3155}
TARGET = {"rotation": math.pi / 2, "stretch": 0.4655}


@dataclass(frozen=True)
class Outcome:
    """One joint in one case under one strategy."""

    peak_error: float  # max |q_ref - q| [joint unit]
    clipped: float  # time the voltage was at its limit [s]
    recovery: float  # time after the reference stopped until within the window [s]
    overshoot: float  # largest excursion beyond the target after it stopped [joint unit]
    recovered: bool  # within the window at the end


def physical_drive(joint: str, strategy: int) -> JointDrive:
    """The physical set's drive of ``joint`` (read from its SSP parameter set)."""
    values = {}
    for parameter in ET.parse(PHYSICAL / f"{joint}.ssv").getroot().iter(f"{SSV}Parameter"):
        for child in parameter:
            values[parameter.get("name")] = float(child.get("value"))
    params = MotorParameters(*(values[n] for n in ("P", "Q", "K_M", "K_a", "R", "L", "k")))
    drive = JointDrive(params, mode=1, u_max=values["U_max"], bandwidth=values["bandwidth"],
                       control_period=values["control_period"], strategy=strategy,
                       window=WINDOW[joint], i_max=values["I_max"])
    if joint == "rotation":
        # The rotation motor's P is its own; it carries the arm in the start pose, as the
        # body's J_load.rotation gives it in arm2.
        drive.carry(params.k * params.k * start_inertia())
    drive.hold_at_rest(0.0)
    return drive


def start_inertia() -> float:
    """The arm's inertia about the rotation axis in Table 1's start pose [kg·m²], from
    the physical body set (BodyTilt's J_load.rotation)."""
    values = {}
    for parameter in ET.parse(PHYSICAL / "body.ssv").getroot().iter(f"{SSV}Parameter"):
        for child in parameter:
            values[parameter.get("name")] = child.get("value")
    body = BodyParameters(m_arm=float(values["m_arm"]), m_hand=float(values["m_hand"]),
                          l_arm=float(values["l_arm"]))
    return rotation_inertia(body, START["stretch"])


def judge(time: np.ndarray, q: np.ndarray, q_ref: np.ndarray, target: float, travel: float,
          stopped: float, window: float, clipped: float) -> Outcome:
    """The outcome of one joint from its recorded motion."""
    error = q - target
    after = time >= stopped - 1e-12
    outside = np.nonzero(after & (np.abs(error) > window))[0]
    recovery = float(time[outside[-1] + 1] - stopped) if len(outside) and \
        outside[-1] + 1 < len(time) else (0.0 if not len(outside) else math.inf)
    beyond = np.max(np.sign(travel) * error[after], initial=0.0)
    return Outcome(peak_error=float(np.max(np.abs(q_ref - q))), clipped=clipped,
                   recovery=recovery, overshoot=max(float(beyond), 0.0),
                   recovered=abs(float(error[-1])) <= window)


def step_case(joint: str, amplitude: float, strategy: int, stop: float = 4.0) -> Outcome:
    """A reference step of ``amplitude`` at t = 0 on one drive alone, 1-ms host steps."""
    drive = physical_drive(joint, strategy)
    k = drive.params.k
    drive.x[0] = 0.0
    n = round(stop / 1e-3)
    q = np.empty(n)
    for step in range(n):
        drive.advance(step * 1e-3, 1e-3, 0.0, Reference(q=amplitude, t0=step * 1e-3), 0.0)
        q[step] = k * drive.x[0]
    time = np.arange(1, n + 1) * 1e-3
    return judge(time, q, np.full(n, amplitude), amplitude, amplitude, 0.0, WINDOW[joint],
                 drive.saturation_time())


def arm2_case(order: int, duration: float, strategy: int,
              archive: Path) -> dict[str, Outcome]:
    """Table 1's first segment in ``duration`` s (then the rest of the plan) in arm2."""
    from orchestrator.observers import Recorder
    from orchestrator.run import run_ssp
    from orchestrator.settings import RunSettings

    times = f"0 {duration!r} {duration + 5.0!r} {duration + 10.0!r}"
    overrides = [("planner.order", str(order)), ("planner.via_times", times)]
    overrides += [(f"{j}.saturation_strategy", str(strategy))
                  for j in ("rotation", "stretch", "lateral", "vertical")]
    recorder = Recorder()
    run_ssp(archive, RunSettings(stop_time=duration + 4.0, overrides=tuple(overrides)),
             [recorder])
    result = recorder.array()
    out = {}
    for joint in ("rotation", "stretch"):
        out[joint] = judge(result["time"], result[f"{joint}.q"], result[f"planner.{joint}.q"],
                           TARGET[joint], TARGET[joint] - START[joint], duration,
                           WINDOW[joint], float(result[f"{joint}.saturation_time"][-1]))
    return out


def measure(archive: Path) -> dict[tuple[str, str, str], dict[int, Outcome]]:
    """(class, case, joint) -> strategy -> outcome, for every case of the module doc."""
    table: dict[tuple[str, str, str], dict[int, Outcome]] = {}
    for strategy in STRATEGIES:
        for label, order, duration, kind in (("cubic, segment 1 in 4.0 s", 3, 4.0, "transient"),
                                             ("quintic π in 1.0 s", 5, 1.0, "gross"),
                                             ("quintic π in 0.8 s", 5, 0.8, "gross")):
            for joint, outcome in arm2_case(order, duration, strategy, archive).items():
                table.setdefault((kind, f"arm2, {label}", joint), {})[strategy] = outcome
        for joint, amplitudes in (("rotation", (0.1, 1.0)), ("stretch", (0.01, 0.1))):
            for amplitude in amplitudes:
                case = f"step {amplitude:g} {UNIT[joint]}"
                table.setdefault(("gross", case, joint), {})[strategy] = \
                    step_case(joint, amplitude, strategy)
    return table


def acceptable(kind: str, joint: str, outcomes: dict[int, Outcome]) -> set[int]:
    """Strategies that meet the selection rule (module docstring) in one case."""
    if kind == "transient":
        best = min(o.peak_error for o in outcomes.values())
        floor = 1e-4 if joint == "rotation" else 1e-5
        return {s for s, o in outcomes.items()
                if o.peak_error <= max(1.1 * best, best + floor)}
    recovering = {s for s, o in outcomes.items() if o.recovered}
    if not recovering:
        return set(outcomes)
    best_time = min(outcomes[s].recovery for s in recovering)
    best_over = min(outcomes[s].overshoot for s in recovering)
    return {s for s in recovering
            if outcomes[s].recovery <= max(1.1 * best_time, best_time + 1e-3) + 1e-12
            and outcomes[s].overshoot <= max(1.1 * best_over, best_over + WINDOW[joint])}


def markdown(table: dict[tuple[str, str, str], dict[int, Outcome]]) -> str:
    """The table of the readme, one row per case and strategy."""
    lines = ["| class | case | joint | strategy | peak error | clipped | recovery | overshoot |"
             " meets the rule |", "|---|---|---|---|---|---|---|---|---|"]
    for (kind, case, joint), outcomes in table.items():
        good = acceptable(kind, joint, outcomes)
        for strategy, o in outcomes.items():
            unit = UNIT[joint]
            recovery = f"{o.recovery:.3f} s" if o.recovered else "none"
            lines.append(
                f"| {kind} | {case} | {joint} | {STRATEGIES[strategy]} | {o.peak_error:.3g} "
                f"{unit} | {o.clipped:.3g} s | {recovery} | {o.overshoot:.2g} {unit} | "
                f"{'yes' if strategy in good else 'no'} |")
    everywhere = set(STRATEGIES)
    for (kind, _, joint), outcomes in table.items():
        everywhere &= acceptable(kind, joint, outcomes)
    names = ", ".join(STRATEGIES[s] for s in sorted(everywhere)) or "none"
    recovering = set(STRATEGIES)
    for (kind, _, _), outcomes in table.items():
        if kind == "gross":
            recovering &= {s for s, o in outcomes.items() if o.recovered} or set(outcomes)
    within = {s for s in STRATEGIES if all(
        outcomes[s].peak_error <= WINDOW[joint]
        for (kind, _, joint), outcomes in table.items() if kind == "transient")}
    lines.append("")
    lines.append(f"Strategies that meet the rule in every case: {names}.")
    lines.append("Strategies that recover wherever any strategy recovers: "
                 f"{', '.join(STRATEGIES[s] for s in sorted(recovering)) or 'none'}; "
                 "that keep every transient case within the window: "
                 f"{', '.join(STRATEGIES[s] for s in sorted(within)) or 'none'}.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--archive", type=Path, default=REPO / "ssp" / "arm2.ssp")
    args = parser.parse_args(argv)
    print(markdown(measure(args.archive)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
