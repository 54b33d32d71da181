"""Print the JointMotor recovery figures of fmus/joint_motor/readme.md.

Runs the cases of tests/fmus/joint_motor/test_joint_motor_saturation.py on freshly built FMUs
(fmpy) and the arm2 run with a 1-s rotation segment (orchestrator), and prints, per case,
the time from the instant the reference reaches its target until the joint stays within the
normal tracking bound, the crossings of the target beyond it, the saturation time, the
largest tracking error and the drives' warnings of the arm2 run::

    .venv/bin/python -m tools.joint_motor_recovery
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

from fmpy import simulate_fmu

from arm2.build import build_ssp
from fmus.build import build_fmu
from orchestrator.observers import Recorder
from orchestrator.run import run_ssp
from orchestrator.settings import RunSettings
from tests.fmus.joint_motor.test_joint_motor_saturation import CASES, TRACKING, recovery


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="jm_recovery_") as tmp:
        folder = Path(tmp)
        for model in ("JointMotorRevolute", "JointMotorPrismatic"):
            build_fmu(model, folder)
        for case, (fmu, start_values, inputs, target, feasible_from, stop) in CASES.items():
            result = simulate_fmu(str(folder / f"{fmu}.fmu"), stop_time=stop, step_size=1e-3,
                                  output_interval=1e-3, input=inputs,
                                  start_values=start_values,
                                  output=["q", "saturation_time", "peak_tracking_error"])
            unit = "rad" if fmu.endswith("Revolute") else "m"
            settled, crossings = recovery(result["time"], result["q"], target,
                                          feasible_from, TRACKING[unit])
            print(f"{case:22s} recovery {settled:.3f} s (bound {TRACKING[unit]:g} {unit}), "
                  f"crossings {crossings}, saturated {result['saturation_time'][-1]:.3f} s, "
                  f"peak error {result['peak_tracking_error'][-1]:.3g} {unit}")
        archive = build_ssp(folder / "arm2.ssp")
        recorder = Recorder()
        summary = run_ssp(archive, RunSettings(overrides=(("planner.via_times", "0 1 5 10"),)),
                           [recorder])
        result = recorder.array()
        for joint, target, bound, unit in (("rotation", math.pi / 2, 1e-3, "rad"),
                                           ("stretch", 0.4655, 1e-4, "m")):
            settled, crossings = recovery(result["time"], result[f"{joint}.q"], target, 1.0,
                                          bound)
            print(f"arm2 1-s segment, {joint:8s} recovery {settled:.3f} s after t = 1 s "
                  f"(bound {bound:g} {unit}), crossings {crossings}, saturated "
                  f"{result[f'{joint}.saturation_time'][-1]:.3f} s, peak error "
                  f"{result[f'{joint}.peak_tracking_error'][-1]:.3g} {unit}")
        for name, entries in summary.warnings.items():
            for entry in entries:
                print(f"  warning t = {entry.time:g} s {name}: {entry.message}")


if __name__ == "__main__":
    main()
