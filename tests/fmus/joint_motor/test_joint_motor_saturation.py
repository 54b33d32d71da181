"""JointMotor beyond its voltage limit: recovery, saturation outputs and warnings, units,
and the start pose, on the built FMUs (fmpy) and in arm2 (the orchestrator).

Recovery is judged against the normal tracking bounds of the arm2 system tests
(rotation 1e-3 rad, prismatic joints 1e-4 m): after the reference has reached its
target (it is feasible again), the joint must end inside the bound and cross its
target (beyond the bound) at most once.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from hypothesis import example, given, settings
from hypothesis import strategies as st

from fmus.joint_motor.joint_motor_control import Reference
from fmus.joint_motor.joint_motor_limits import SaturationMonitor, SaturationReport
from fmus.joint_motor.joint_motor_model import JointDrive
from fmus.joint_motor.joint_motor_plant import MotorParameters
from orchestrator.observers import Recorder
from orchestrator.run import run_ssp
from orchestrator.settings import RunSettings

pytestmark = pytest.mark.integration

TRACKING = {"rad": 1e-3, "m": 1e-4}  # normal tracking bound (tests/system/test_arm2_system.py)
# The physical sets: rotation = the revolute FMU's defaults; stretch = the prismatic
# FMU's defaults; lateral as stretch; vertical differs in P only.
VERTICAL = {"P": 0.00050625}
CONTROL_PERIOD = 1e-3
# Recovery times measured at the shipped gains [s after the reference reached its
# target]; the tests allow 1.5x (the figures are reported in the FMU readme).
RECOVERY = {"step 0.1 rad": 0.673, "step 1 rad": 1.020, "pi in 0.8 s": 0.623,
            "step 0.1 m": 1.338, "step 0.1 m vertical": 1.334}


def logger_into(messages: list[str]):
    def logger(*args: object) -> None:
        text = args[-1]
        messages.append(text.decode() if isinstance(text, bytes) else str(text))
    return logger


def step_input(t_step: float, value: float, stop: float) -> np.ndarray:
    """q_ref = 0 until ``t_step``, then ``value`` (fmpy: a repeated time is a jump)."""
    return np.array([(0.0, 0.0), (t_step, 0.0), (t_step, value), (stop, value)],
                    dtype=[("time", float), ("q_ref", float)])


def quintic_input(duration: float, travel: float, stop: float) -> np.ndarray:
    """Rest-to-rest quintic 0 -> ``travel`` in ``duration``, sampled at the drive's
    period (the FMU extrapolates between communication points with qd, qdd, qddd)."""
    t = np.round(np.arange(0.0, stop + CONTROL_PERIOD / 2, CONTROL_PERIOD), 12)
    s = np.clip(t / duration, 0.0, 1.0)
    moving = t < duration
    rows = np.zeros(len(t), dtype=[("time", float), ("q_ref", float), ("qd_ref", float),
                                   ("qdd_ref", float), ("qddd_ref", float)])
    rows["time"] = t
    rows["q_ref"] = travel * s**3 * (10 - 15 * s + 6 * s**2)
    rows["qd_ref"] = np.where(moving, travel * 30 * s**2 * (1 - s) ** 2 / duration, 0.0)
    rows["qdd_ref"] = np.where(moving, travel * 60 * s * (1 - s) * (1 - 2 * s) / duration**2,
                               0.0)
    rows["qddd_ref"] = np.where(moving, travel * 60 * (1 - 6 * s + 6 * s**2) / duration**3,
                                0.0)
    return rows


def recovery(time: np.ndarray, q: np.ndarray, target: float, feasible_from: float,
             bound: float) -> tuple[float, int]:
    """(time after ``feasible_from`` from which |q - target| <= bound to the end,
    number of crossings of the target beyond the bound after ``feasible_from``)."""
    error = q - target
    after = time >= feasible_from - 1e-12
    outside = np.nonzero(after & (np.abs(error) > bound))[0]
    signs = np.sign(error[after][np.abs(error[after]) > bound])
    crossings = int(np.sum(signs[1:] != signs[:-1]))
    if len(outside) and outside[-1] + 1 == len(time):
        return math.inf, crossings  # still outside at the end: never settled
    settled = time[outside[-1] + 1] if len(outside) else feasible_from
    return settled - feasible_from, crossings


def move_segments(moves: list[tuple[float, float]], scale: float
                  ) -> list[tuple[float, float, float, float]]:
    """(start [s], duration [s], from, to) of each move: targets ``scale * target``,
    the first from 0 at 0.05 s, each 0.3 s after the previous one ended."""
    segments, t0, start = [], 0.05, 0.0
    for target, duration in moves:
        segments.append((t0, duration, start, scale * target))
        t0, start = t0 + duration + 0.3, scale * target
    return segments


def sequence_reference(segments: list[tuple[float, float, float, float]]):
    """The reference of ``segments`` at time t: a step (duration 0) or a rest-to-rest
    quintic per segment, with its derivatives, as the drive's Reference at t."""
    def reference(t: float) -> Reference:
        q, qd, qdd, qddd = 0.0, 0.0, 0.0, 0.0
        for begin, duration, q_from, q_to in segments:
            if t < begin:
                break
            s = 1.0 if duration == 0.0 else min((t - begin) / duration, 1.0)
            d = q_to - q_from
            q = q_from + d * s**3 * (10 - 15 * s + 6 * s**2)
            moving = 0.0 < duration and s < 1.0
            qd = d * 30 * s**2 * (1 - s) ** 2 / duration if moving else 0.0
            qdd = d * 60 * s * (1 - s) * (1 - 2 * s) / duration**2 if moving else 0.0
            qddd = d * 60 * (1 - 6 * s + 6 * s**2) / duration**3 if moving else 0.0
        return Reference(q, qd, qdd, qddd, t)
    return reference


# -- recovery at the shipped gains ------------------------------------------------------
CASES = {
    # name: (FMU, start values, input, target, reference at its target from [s], stop)
    "step 0.1 rad": ("JointMotorRevolute", {}, step_input(0.1, 0.1, 4.0), 0.1, 0.1, 4.0),
    "step 1 rad": ("JointMotorRevolute", {}, step_input(0.1, 1.0, 4.0), 1.0, 0.1, 4.0),
    "pi in 0.8 s": ("JointMotorRevolute", {}, quintic_input(0.8, math.pi, 4.0), math.pi,
                    0.8, 4.0),
    "step 0.1 m": ("JointMotorPrismatic", {}, step_input(0.1, 0.1, 4.0), 0.1, 0.1, 4.0),
    "step 0.1 m vertical": ("JointMotorPrismatic", VERTICAL, step_input(0.1, 0.1, 4.0), 0.1,
                            0.1, 4.0),
}


@pytest.mark.parametrize("case", list(CASES))
def test_recovers_from_an_infeasible_reference(fmu_dir: Path, case: str) -> None:
    fmu, start_values, inputs, target, feasible_from, stop = CASES[case]
    messages: list[str] = []
    result = simulate_fmu(str(fmu_dir / f"{fmu}.fmu"), stop_time=stop, step_size=1e-3,
                          output_interval=1e-3, input=inputs, start_values=start_values,
                          output=["q", "U_applied", "saturated", "saturation_time",
                                  "regeneration_time", "following_error_time",
                                  "peak_tracking_error"],
                          debug_logging=True, logger=logger_into(messages))
    unit = "rad" if fmu.endswith("Revolute") else "m"
    settled, crossings = recovery(result["time"], result["q"], target, feasible_from,
                                  TRACKING[unit])
    assert crossings <= 1, case
    assert settled <= 1.5 * RECOVERY[case], f"{case}: settled {settled:.3f} s after"
    # ... and it really was beyond the limit, regenerated, and says so, once each way.
    assert result["regeneration_time"][-1] > 0.1
    assert result["following_error_time"][-1] > 0.1
    assert not result["saturated"][-1]
    assert np.max(np.abs(result["U_applied"])) <= 24.0
    # A step is beyond the window at once: the governor takes over at the first sample,
    # and its voltage stays within its budget, never at the clip. The quintic is within
    # the window for 35 ms, clipped (measured 0.035 s), before it regenerates.
    clipped = 0.035 if case == "pi in 0.8 s" else 0.0
    assert result["saturation_time"][-1] == pytest.approx(clipped, abs=1e-9)
    # on target to round-off (measured <= 1.4e-15 rad, 5.6e-17 m)
    assert abs(result["q"][-1] - target) <= 16 * 2.2e-16 * max(1.0, target)
    for enter, leave in (("regenerating the reference from t = ",
                          "stopped regenerating the reference at t = "),
                         ("following error |q_ref - q| = ",
                          "back within the following-error window at t = ")):
        entered = [m for m in messages if m.startswith(enter)]
        left = [m for m in messages if m.startswith(leave)]
        assert len(entered) == 1 and len(left) == 1, messages
        assert left[0].endswith(f" {unit}")
    assert len([m for m in messages if m.startswith("saturated at t = ")]) == (clipped > 0)


def test_rotation_segment_of_one_second_in_arm2(arm2_ssp: Path) -> None:
    """The plan moves the rotation joint by pi in 1 s (planner.via_times 0 1 5 10):
    both loaded drives clip, leave the window, regenerate, recover after the plan stops
    and warn about each limit, once each way. On the paper's lumped arm (errata D4: the
    body's pose loads only, the rotation's P 1.105 kg·m², bit for bit the drives of
    before the whole arm), where the rotation's clipping is a few tens of ms."""
    recorder = Recorder()
    summary = run_ssp(arm2_ssp, RunSettings(
        stop_time=4.0, overrides=(("body.load_model", "0"), ("rotation.P", "1.105"),
                                  ("planner.via_times", "0 1 5 10"))), [recorder])
    result = recorder.array()
    measured = {}
    for joint, target, bound in (("rotation", math.pi / 2, 1e-3), ("stretch", 0.4655, 1e-4)):
        settled, crossings = recovery(result["time"], result[f"{joint}.q"], target, 1.0,
                                      bound)
        measured[joint] = settled
        assert crossings <= 1, joint
        # Clipped for a few tens of ms while within the window (measured 0.094 s and
        # 0.029 s), then regenerating (1.535 s and 1.862 s).
        assert 0.01 < result[f"{joint}.saturation_time"][-1] < 0.2, joint
        assert result[f"{joint}.regeneration_time"][-1] > 1.0, joint
        assert not result[f"{joint}.saturated"][-1]
        # ... and at the drive's current limit (20 A, 2.33 A) for 1.23 s and 1.57 s.
        assert 1.0 < result[f"{joint}.current_limit_time"][-1] < 1.8, joint
        messages = [entry.message for entry in summary.warnings[joint]]
        assert len(messages) == 8, messages
        for prefix in ("saturated at t = ", "left saturation at t = ",
                       "regenerating the reference from t = ",
                       "stopped regenerating the reference at t = ", "following error ",
                       "back within the following-error window at t = ",
                       "current limited at t = ", "left the current limit at t = "):
            assert sum(m.startswith(prefix) for m in messages) == 1, (prefix, messages)
    # Measured: rotation 0.550 s, stretch 1.070 s after t = 1 s.
    assert measured["rotation"] <= 0.8 and measured["stretch"] <= 1.3, measured
    drives = {"rotation", "stretch", "lateral", "vertical"}
    assert {name for name in summary.warnings if summary.warnings[name]} & drives == \
        {"rotation", "stretch"}


def test_governor_keeps_any_step_monotonic() -> None:
    """In-process, the physical rotation drive: steps from 1 mrad to 30 rad all settle
    from one side."""
    params = MotorParameters(P=1.105, Q=0.0, K_M=1.0, K_a=1.0, R=1.0, L=0.1, k=1.0)
    for amplitude in (1e-3, 0.03, 0.3, 3.0, 30.0):
        drive = JointDrive(params, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                           window=1e-4)
        drive.hold_at_rest(0.0)
        q = []
        for n in range(6000):
            drive.advance(n * 1e-3, 1e-3, 0.0, Reference(q=amplitude, t0=n * 1e-3), 0.0)
            q.append(drive.x[0])
        q = np.array(q)
        # Measured: no overshoot beyond 1.85e-6 rad (the linear loop after the hand-back).
        _, crossings = recovery(np.arange(1, 6001) * 1e-3, q, amplitude, 0.0, 1e-5)
        assert crossings == 0, amplitude
        # on target to round-off: measured <= 2 eps * max(1, amplitude)
        assert abs(q[-1] - amplitude) <= 16 * 2.2e-16 * max(1.0, amplitude), amplitude
        assert not drive.governor.active


# -- saturation outputs: exact answers ----------------------------------------------------
def test_voltage_mode_beyond_u_max_is_saturated_all_the_time(fmu_dir: Path) -> None:
    result = simulate_fmu(str(fmu_dir / "JointMotorRevolute.fmu"), stop_time=2.0,
                          step_size=0.01, output_interval=0.01,
                          start_values={"mode": 0, "U": 30.0, "U_max": 24.0},
                          output=["saturated", "saturation_time", "U_applied",
                                  "peak_tracking_error"])
    # saturated from the first step (t = 0) on: the saturation time is the time
    assert np.all(result["saturation_time"] == result["time"])
    assert np.all(result["saturated"][1:]) and not result["saturated"][0]
    assert np.all(result["U_applied"][1:] == 24.0)
    assert np.all(result["peak_tracking_error"] == 0.0)


def test_voltage_mode_within_u_max_is_never_saturated(fmu_dir: Path) -> None:
    result = simulate_fmu(str(fmu_dir / "JointMotorRevolute.fmu"), stop_time=1.0,
                          step_size=0.01, start_values={"mode": 0, "U": -24.0},
                          output=["saturated", "saturation_time"])
    assert not np.any(result["saturated"]) and np.all(result["saturation_time"] == 0.0)


@pytest.mark.parametrize("strategy", [0, 1, 2])
def test_servo_peak_error_and_saturation_time(fmu_dir: Path, strategy: int) -> None:
    """Start 0.5 rad from a constant reference: the first sample sees exactly 0.5 rad.
    The saturation time is the number of clipped holds times the control period, under
    every strategy; clamping (0) clips for most of the run, regeneration (2) never clips
    (its governor stays within its budget) and regenerates instead."""
    messages: list[str] = []
    result = simulate_fmu(str(fmu_dir / "JointMotorRevolute.fmu"), stop_time=3.0,
                          step_size=1e-3, output_interval=1e-3,
                          start_values={"start_at_reference": False, "q0": 0.5,
                                        "saturation_strategy": strategy},
                          output=["q", "U_applied", "saturated", "saturation_time",
                                  "regeneration_time", "peak_tracking_error", "peak_U"],
                          debug_logging=True, logger=logger_into(messages))
    assert result["peak_tracking_error"][1] == 0.5
    assert np.all(result["peak_tracking_error"][1:] >= 0.5)
    held = np.count_nonzero(result["saturated"][1:]) * 1e-3
    assert result["saturation_time"][-1] == pytest.approx(held, abs=1e-12)
    # The saturated holds are those at ±U_max, and peak_U is the largest |U| applied.
    clipped = np.abs(result["U_applied"][1:]) == 24.0
    assert np.array_equal(clipped, result["saturated"][1:].astype(bool))
    assert result["peak_U"][-1] == np.max(np.abs(result["U_applied"]))
    assert any("start_at_reference = false" in m for m in messages)
    if strategy == 2:
        assert held == 0.0 and result["regeneration_time"][-1] > 0.5
        assert result["peak_U"][-1] < 24.0
        assert any(m.startswith("regenerating the reference from t = 0 s") for m in messages)
    else:
        assert held > 0.5 and result["regeneration_time"][-1] == 0.0
        first = int(np.argmax(result["saturated"])) - 1  # the sample that decided
        assert f"saturated at t = {result['time'][first]:.6g} s" in " ".join(messages)


def test_feasible_reference_is_never_saturated(fmu_dir: Path) -> None:
    inputs = quintic_input(5.0, math.pi, 6.0)
    result = simulate_fmu(str(fmu_dir / "JointMotorRevolute.fmu"), stop_time=6.0,
                          step_size=1e-3, input=inputs,
                          output=["saturated", "saturation_time", "peak_tracking_error"])
    assert not np.any(result["saturated"]) and result["saturation_time"][-1] == 0.0
    assert 0.0 < result["peak_tracking_error"][-1] < 3e-7  # measured 3.09e-8 rad


# -- warnings: coalesced and capped ------------------------------------------------------
def test_chattering_at_the_limit_is_one_episode() -> None:
    report = SaturationReport(unit="rad", leave_delay=0.1)
    monitor = SaturationMonitor()
    out: list[str] = []
    for n in range(100):  # saturated every other sample for 0.2 s
        monitor.update(n * 1e-3, n % 2 == 0 and n < 200, 0.01, 30.0)
        out += report.feed(monitor.events, n * 1e-3, 24.0)
        monitor.events.clear()
    for n in range(100, 400):
        monitor.update(n * 1e-3, False, 0.0, 0.0)
        out += report.feed(monitor.events, n * 1e-3, 24.0)
        monitor.events.clear()
    assert len(out) == 2
    assert out[0] == ("saturated at t = 0 s: the servo asks for 30 V beyond U_max = 24 V; "
                      "tracking error |q_ref - q| = 0.01 rad")
    assert out[1] == ("left saturation at t = 0.099 s after 0.099 s; tracking error "
                      "|q_ref - q| = 0.01 rad")


def test_a_long_run_cannot_flood_the_log(fmu_dir: Path) -> None:
    """Voltage mode, U alternating 30 V / 0 V every 0.5 s for 20 s: 20 episodes, but
    10 messages and one notice that further ones are suppressed."""
    t = np.round(np.arange(0.0, 20.0 + 1e-9, 0.5), 9)
    times = np.repeat(t, 2)[1:]
    values = np.repeat(np.where(np.arange(len(t)) % 2 == 0, 30.0, 0.0), 2)[:-1]
    inputs = np.array(list(zip(times, values)), dtype=[("time", float), ("U", float)])
    messages: list[str] = []
    simulate_fmu(str(fmu_dir / "JointMotorRevolute.fmu"), stop_time=20.0, step_size=0.01,
                 start_values={"mode": 0}, input=inputs, debug_logging=True,
                 logger=logger_into(messages))
    saturation = [m for m in messages if "satur" in m]
    assert len(saturation) == 11, saturation
    assert saturation[0].startswith("saturated at t = 0 s: input U = 30 V")
    assert saturation[1].startswith("left saturation at t = 0.5 s after 0.5 s")
    assert saturation[-1].startswith("further saturation messages suppressed (limit 10)")


# -- start pose -----------------------------------------------------------------------------
def _start(fmu_dir: Path, start_values: dict, q_ref: float) -> tuple[np.ndarray, list[str]]:
    messages: list[str] = []
    inputs = np.array([(0.0, q_ref), (1.0, q_ref)], dtype=[("time", float), ("q_ref", float)])
    result = simulate_fmu(str(fmu_dir / "JointMotorPrismatic.fmu"), stop_time=1.0,
                          step_size=1e-3, input=inputs, start_values=start_values,
                          output=["q", "saturation_time", "regeneration_time"],
                          debug_logging=True,
                          logger=logger_into(messages))
    return result, messages


def test_servo_starts_at_its_reference_by_default(fmu_dir: Path) -> None:
    result, messages = _start(fmu_dir, {}, 0.3155)
    assert np.all(np.abs(result["q"] - 0.3155) <= 1e-15)  # at rest on its reference
    assert result["saturation_time"][-1] == 0.0
    assert not [m for m in messages if "q0" in m or "satur" in m]


def test_explicit_q0_that_differs_is_ignored_with_a_warning(fmu_dir: Path) -> None:
    result, messages = _start(fmu_dir, {"q0": 0.281}, 0.3155)
    assert result["q"][0] == 0.3155 and result["saturation_time"][-1] == 0.0
    assert ("q0 = 0.281 m differs from q_ref = 0.3155 m at initialization; the drive "
            "starts at q_ref (set start_at_reference = false to start at q0)") in messages


def test_start_at_q0_on_request_warns_about_the_jump(fmu_dir: Path) -> None:
    """A mismatched start: 34.5 mm from the reference at t = 0."""
    result, messages = _start(fmu_dir, {"q0": 0.281, "start_at_reference": False}, 0.3155)
    assert result["q"][0] == pytest.approx(0.281, abs=1e-15)
    assert any(m.startswith("start_at_reference = false: the joint starts at q0 = 0.281 m, "
                            "0.0345 m from q_ref = 0.3155 m") for m in messages), messages
    # 34.5 mm is beyond the window: the drive regenerates its way to the reference.
    assert result["regeneration_time"][-1] > 0.0


def test_arm2_start_pose_comes_from_the_plan_alone(arm2_ssp: Path) -> None:
    """A stale q0 bound to a drive no longer moves it: same run, plus a warning."""
    default, stale = Recorder(), Recorder()
    settings = RunSettings(stop_time=0.2)
    run_ssp(arm2_ssp, settings, [default])
    summary = run_ssp(arm2_ssp, RunSettings(stop_time=0.2,
                                             overrides=(("stretch.q0", "0.281"),)), [stale])
    assert np.array_equal(default.array()["stretch.q"], stale.array()["stretch.q"])
    assert default.array()["stretch.q"][0] == 0.3155
    # During initialization q already reports the start pose, so the body's gravity
    # load is that of the start pose and no drive starts off balance (saturated).
    for joint in ("rotation", "stretch", "lateral", "vertical"):
        assert default.array()[f"{joint}.saturation_time"][-1] == 0.0, joint
    messages = [entry.message for entry in summary.warnings["stretch"]]
    assert messages == ["q0 = 0.281 m differs from q_ref = 0.3155 m at initialization; the "
                        "drive starts at q_ref (set start_at_reference = false to start at "
                        "q0)"]


# -- units ------------------------------------------------------------------------------------
JOINT_SIDE = ("q", "qd", "qdd", "q_ref", "qd_ref", "qdd_ref", "qddd_ref", "q0", "force",
              "peak_tracking_error", "k")
EXPECTED_UNITS = {
    "JointMotorRevolute": ("rad", "rad/s", "rad/s2", "rad", "rad/s", "rad/s2", "rad/s3", "rad",
                           "N.m", "rad", None),
    "JointMotorPrismatic": ("m", "m/s", "m/s2", "m", "m/s", "m/s2", "m/s3", "m", "N", "m",
                            "m/rad"),
}


@pytest.mark.parametrize("model", list(EXPECTED_UNITS))
def test_joint_side_variables_carry_the_joint_unit(fmu_dir: Path, model: str) -> None:
    description = read_model_description(str(fmu_dir / f"{model}.fmu"))
    units = {v.name: v.unit for v in description.modelVariables}
    assert tuple(units[name] for name in JOINT_SIDE) == EXPECTED_UNITS[model]
    # Every other Real variable has a unit too but the ratios: the revolute k = rad/rad,
    # the friction coefficient, stiction ratio, counterbalance share, screw efficiency.
    unitless = {v.name for v in description.modelVariables
                if v.type == "Real" and v.unit is None}
    ratios = {"friction_mu", "stiction_ratio", "counterbalance"}
    assert unitless == (ratios | {"k"} if model.endswith("Revolute")
                        else ratios | {"screw_efficiency"})
    assert units["saturation_time"] == "s"


def test_summary_lists_saturation_and_peak_error(slave_modules: None) -> None:
    """Declared for the run summary (the model description's summary annotation)."""
    from JointMotorPrismatic import JointMotorPrismatic

    slave = JointMotorPrismatic(instance_name="summary")
    assert slave._summary == {"saturation_time": ("final", "saturation time"),
                              "regeneration_time": ("final", "regeneration time"),
                              "current_limit_time": ("final", "current-limit time"),
                              "T_winding": ("final", "winding temperature"),
                              "peak_U": ("final", "peak |U|"),
                              "peak_i": ("final", "peak |i|"),
                              "E_electrical": ("final", "electrical energy"),
                              "E_mechanical": ("final", "mechanical work"),
                              "E_friction": ("final", "friction loss"),
                              "peak_tracking_error": ("final", "peak tracking error")}


JOINTS_IN_PROCESS = {
    # shipped physical sets at the motor shaft (passive motors, errata E6); load: a
    # constant gravity-like torque; the strict settling bound
    "rotation": (MotorParameters(P=1.105, Q=0.0, K_M=1.0, K_a=1.0, R=1.0, L=0.1, k=1.0),
                 6.0, 1e-5),
    "stretch": (MotorParameters(P=0.00053125, Q=0.0, K_M=0.5, K_a=0.5, R=1.0, L=0.1,
                                k=0.0025), 0.1225, 1e-6),
    "vertical": (MotorParameters(P=0.00050625, Q=0.0, K_M=0.5, K_a=0.5, R=1.0, L=0.1,
                                 k=0.0025), 0.0, 1e-6),
}


@settings(max_examples=12, deadline=None)
@given(joint=st.sampled_from(list(JOINTS_IN_PROCESS)),
       moves=st.lists(st.tuples(st.floats(-1.0, 1.0),
                                       st.one_of(st.just(0.0), st.floats(0.05, 0.6))),
                      min_size=1, max_size=4),
       load_share=st.floats(-1.0, 1.0))
@example(joint="stretch", moves=[(1.0, 0.375), (0.125, 0.25), (-0.5, 0.125), (0.0, 0.0)],
         load_share=0.0)
# Found by this test: the governor handed back where the two laws' voltages crossed
# while the motor was still 14 rad (35 mm) off the reversing quintic; the linear law
# wound its integrator up to 77 V on that error, and back under the governor the motor
# ran away at 1.2 m/s (the second), or overshot twice (the first).
@example(joint="stretch", moves=[(0.375, 0.0), (-1.0, 0.0), (0.0, 0.125)], load_share=0.0)
@example(joint="stretch", moves=[(0.5, 0.0), (-1.0, 0.0), (0.0, 0.125)], load_share=0.0)
def test_any_reference_sequence_recovers(joint: str, moves: list[tuple[float, float]],
                                         load_share: float) -> None:
    """Random targets (within ±3 rad or ±0.1 m), each reached by a step (duration 0) or
    by a quintic, mostly too fast to follow, one after another before the drive has
    settled, against a constant load; then the reference holds. The joint ends within
    the bound, crossing the last target at most once."""
    params, load_max, bound = JOINTS_IN_PROCESS[joint]
    scale = 3.0 if joint == "rotation" else 0.1  # rad or m
    tau = load_share * load_max
    unit = "rad" if joint == "rotation" else "m"
    drive = JointDrive(params, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                       window=TRACKING[unit])  # the FMU's default window
    drive.hold_at_rest(tau)
    segments = move_segments(moves, scale)
    last_end = segments[-1][0] + segments[-1][1]
    stop = last_end + 4.0
    reference = sequence_reference(segments)

    times, q = [], []
    for n in range(int(round(stop / 1e-3))):
        t = n * 1e-3
        drive.advance(t, 1e-3, 0.0, reference(t), tau)
        times.append(t + 1e-3)
        q.append(params.k * drive.x[0])
    target = segments[-1][3]
    # At the normal tracking bound (the criterion of the FMU cases above): at most one
    # overshoot. Found by this test: at the 100x stricter settling bound a second, tiny
    # crossing can occur as the linear loop takes over again (1.66e-6 m against 1e-6 m
    # for stretch, moves (1.0, 0.375), (0.125, 0.25), (-0.5, 0.125), (0.0, 0.0)).
    _, crossings = recovery(np.array(times), np.array(q), target, last_end, TRACKING[unit])
    assert crossings <= 1
    settled, _ = recovery(np.array(times), np.array(q), target, last_end, bound)
    assert settled < stop - last_end  # and it settles within the strict bound
    assert abs(q[-1] - target) <= bound
    assert settled <= 4.0 - 1e-3
    assert not drive.monitor.saturated


@settings(max_examples=12, deadline=None)
@given(joint=st.sampled_from(list(JOINTS_IN_PROCESS)),
       moves=st.lists(st.tuples(st.floats(-1.0, 1.0),
                                       st.one_of(st.just(0.0), st.floats(0.05, 0.6))),
                      min_size=1, max_size=4),
       load_share=st.floats(-1.0, 1.0))
# Found by a random search (23 of 300 sequences handed back beyond the window when the
# two laws merely agreed): here at 0.42 s, 1.6 mm off the reference.
@example(joint="stretch", moves=[(-0.4627165331022647, 0.0), (-0.31115427180701016, 0.0)],
         load_share=-0.489567763695413)
def test_governor_hands_back_only_once_caught_up(joint: str,
                                                 moves: list[tuple[float, float]],
                                                 load_share: float) -> None:
    """Whenever the governor hands back to the external reference, the following error
    at that sample is within the window (the virtual motor has caught up)."""
    params, load_max, _ = JOINTS_IN_PROCESS[joint]
    unit = "rad" if joint == "rotation" else "m"
    tau = load_share * load_max
    drive = JointDrive(params, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                       window=TRACKING[unit])
    drive.hold_at_rest(tau)
    segments = move_segments(moves, 3.0 if joint == "rotation" else 0.1)
    reference = sequence_reference(segments)
    stop = segments[-1][0] + segments[-1][1] + 1.0
    for n in range(int(round(stop / 1e-3))):
        t = n * 1e-3
        ref = reference(t)
        error = abs(ref.q - params.k * drive.x[0])  # as control() sees it at t
        regenerating = drive.governor.active
        drive.advance(t, 1e-3, 0.0, ref, tau)
        if regenerating and not drive.governor.active:
            assert error <= TRACKING[unit], f"handed back at t = {t:.3f} s, {error:.3g} {unit} off"


def test_drive_state_is_plain_data_that_copies_and_pickles() -> None:
    """Mid-recovery (governor active, a leave pending), a deep copy and a pickled copy
    of the drive and its report continue bit-identically to the original."""
    import copy
    import pickle

    params = MotorParameters(P=1.105, Q=0.0, K_M=1.0, K_a=1.0, R=1.0, L=0.1, k=1.0)
    drive = JointDrive(params, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                       window=1e-3)
    drive.hold_at_rest(0.0)
    report = SaturationReport(unit="rad", kind="regeneration", window=1e-3)

    def run(d: JointDrive, r: SaturationReport, start: int, count: int) -> list:
        out = []
        for n in range(start, start + count):
            d.advance(n * 1e-3, 1e-3, 0.0, Reference(q=1.0, t0=n * 1e-3), 0.0)
            out += r.feed(d.regeneration.events, d.now, 24.0)
            d.regeneration.events.clear()
            out.append((list(d.x), d.u_applied, d.regeneration_time(), d.governor.active,
                        d.peak_current, d.energies()))
        return out

    run(drive, report, 0, 500)
    assert drive.governor.active
    copies = [copy.deepcopy((drive, report)), pickle.loads(pickle.dumps((drive, report)))]
    expected = run(drive, report, 500, 1500)
    for other_drive, other_report in copies:
        assert run(other_drive, other_report, 500, 1500) == expected
