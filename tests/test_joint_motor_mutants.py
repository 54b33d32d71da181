"""JointMotor model, in-process: known answers that the mutation run found unchecked.

``python -m tools.mutation fmus/joint_motor/joint_motor_model.py --tests ...`` mutates
the model module in-process; the FMU tests run the FMU's embedded copy, so these
checks are written against the module directly. Where possible, times and values are
exactly representable in binary and the answers exact; elsewhere each tolerance is
stated next to the measured error.
"""

from __future__ import annotations

import math

import pytest

from fmus.joint_motor.joint_motor_control import Governor, GovernorDesign, Reference
from fmus.joint_motor.joint_motor_limits import SaturationMonitor, SaturationReport
from fmus.joint_motor.joint_motor_model import JointDrive
from fmus.joint_motor.joint_motor_plant import MotorParameters

ROTATION = MotorParameters(P=1.105, Q=0.0, K_M=1.0, K_a=0.5, R=1.0, L=0.1, k=1.0)


# -- SaturationMonitor ----------------------------------------------------------------
def test_saturation_time_adds_closed_and_open_episodes() -> None:
    monitor = SaturationMonitor()
    monitor.update(1.0, True, 0.25, 30.0)
    assert monitor.saturation_time(1.25) == 0.25  # open episode: now - since
    monitor.update(1.5, False, 0.125, 20.0)
    assert monitor.saturation_time(9.0) == 0.5  # closed: no longer grows
    monitor.update(2.0, True, 0.5, 30.0)
    monitor.update(2.25, True, 0.5, 30.0)  # still saturated: not a new episode
    assert monitor.saturation_time(2.75) == 0.5 + 0.75
    assert monitor.events == [("enter", 1.0, 0.25, 30.0), ("leave", 1.5, 0.125, 20.0),
                              ("enter", 2.0, 0.5, 30.0)]


# -- SaturationReport -----------------------------------------------------------------
def _episodes(report: SaturationReport, starts: list[float], length: float,
              u_max: float = 24.0) -> list[str]:
    """Feed one saturation episode of ``length`` s per start time, far apart."""
    out: list[str] = []
    for start in starts:
        out += report.feed([("enter", start, 0.0, 30.0)], start, u_max)
        out += report.feed([("leave", start + length, 0.0, 0.0)], start + length, u_max)
        out += report.feed([], start + length + 1.0, u_max)
    return out


def test_voltage_mode_messages_name_the_input_and_the_episode_length() -> None:
    report = SaturationReport(unit="rad", voltage_mode=True)
    out = _episodes(report, [0.25], 0.5)
    assert out == ["saturated at t = 0.25 s: input U = 30 V is beyond U_max = 24 V and is "
                   "clipped",
                   "left saturation at t = 0.75 s after 0.5 s"]


def test_message_limit_then_one_notice_then_silence() -> None:
    report = SaturationReport(unit="m", voltage_mode=True, limit=3)
    out = _episodes(report, [10.0, 20.0, 30.0, 40.0], 0.5)
    assert out == [
        "saturated at t = 10 s: input U = 30 V is beyond U_max = 24 V and is clipped",
        "left saturation at t = 10.5 s after 0.5 s",
        "saturated at t = 20 s: input U = 30 V is beyond U_max = 24 V and is clipped",
        "further saturation messages suppressed (limit 3); the saturation_time output "
        "keeps counting",
    ]
    assert report.sent == 8  # every message counted, sent or not


def test_leave_waits_for_the_delay_measured_from_the_leave_time() -> None:
    report = SaturationReport(unit="rad", leave_delay=0.25)
    assert len(report.feed([("enter", 1.0, 0.5, 30.0)], 1.0, 24.0)) == 1
    # The leave at 2 s carries an error (0.5) that is not a time: 2.125 - 2 < 0.25.
    assert report.feed([("leave", 2.0, 0.5, 10.0)], 2.0, 24.0) == []
    assert report.feed([], 2.125, 24.0) == []
    # Exactly leave_delay later (inclusive, with 1e-12 s for float time).
    assert report.feed([], 2.25, 24.0) == [
        "left saturation at t = 2 s after 1 s; tracking error |q_ref - q| = 0.5 rad"]


def test_leave_delay_boundary_is_inclusive_to_the_tolerance() -> None:
    report = SaturationReport(unit="rad", leave_delay=1.0)
    report.feed([("enter", 0.0, 0.0, 30.0)], 0.0, 24.0)
    report.feed([("leave", 0.0, 0.0, 0.0)], 0.0, 24.0)
    assert report.feed([], 1.0 - 2e-12, 24.0) == []
    assert len(report.feed([], 1.0 - 1e-12, 24.0)) == 1


def test_chatter_inside_one_feed_keeps_the_last_leave() -> None:
    """Several transitions in one call: a re-entry cancels the pending leave and the
    later events are still read."""
    report = SaturationReport(unit="rad", leave_delay=0.25)
    events = [("enter", 0.5, 0.125, 30.0), ("leave", 0.75, 0.125, 20.0),
              ("enter", 1.0, 0.25, 30.0), ("leave", 1.25, 0.0625, 20.0)]
    out = report.feed(events, 1.25, 24.0)
    assert out == ["saturated at t = 0.5 s: the servo asks for 30 V beyond U_max = 24 V; "
                   "tracking error |q_ref - q| = 0.125 rad"]
    assert report.feed([], 1.5, 24.0) == [
        "left saturation at t = 1.25 s after 0.75 s; tracking error |q_ref - q| = 0.0625 rad"]


def test_finish_reports_a_pending_leave_once() -> None:
    report, monitor = SaturationReport(unit="m"), SaturationMonitor()
    monitor.update(1.0, True, 0.5, 30.0)
    monitor.update(2.0, False, 0.25, 10.0)
    report.feed(monitor.events, 2.0, 24.0)
    assert report.finish(2.0625, monitor) == [
        "left saturation at t = 2 s after 1 s; tracking error |q_ref - q| = 0.25 m"]
    assert report.finish(2.0625, monitor) == []


def test_finish_reports_a_drive_still_saturated_with_its_total_time() -> None:
    report, monitor = SaturationReport(unit="rad"), SaturationMonitor()
    monitor.update(0.5, True, 0.5, 30.0)
    monitor.update(1.0, False, 0.5, 30.0)
    monitor.update(1.5, True, 0.5, 30.0)
    report.feed(monitor.events, 1.5, 24.0)
    assert report.finish(3.5, monitor) == [
        "still saturated at the end (t = 3.5 s); saturated for 2.5 s in total"]


# -- Governor: the speed command of the braking-distance law ---------------------------
# A motor with round numbers: R + L·lam_i = 1.1 maps the current command to volts.
MOTOR = MotorParameters(P=1.0, Q=0.0, K_M=1.0, K_a=0.5, R=1.0, L=0.5, k=1.0)
# budget 100 V at R = 1 Ω, P = 1 kg·m²: the braking law plans with 0.5·(100 - |load|).
DESIGN = GovernorDesign(lam_p=1.0, lam_w=0.01, lam_i=0.2, budget=100.0)


def speed_command(params: MotorParameters, design: GovernorDesign, x: list[float],
                  theta_r: float, omega_r: float, alpha_r: float,
                  load: float = 0.0) -> float:
    """The governor's speed command ω_c [rad/s], read back from its (unclipped) voltage
    by inverting the speed and current loops (zero reference jerk)."""
    governor = Governor(design, params)
    governor.seed(x)
    voltage = governor.control(theta_r, omega_r, alpha_r, 0.0, load)
    assert abs(voltage) < design.budget  # not clipped: the inversion is exact
    theta, omega, current = x
    current_c = ((voltage - params.K_a * omega + params.L * design.lam_i * current)
                 / (params.R + params.L * design.lam_i))
    alpha_c = (params.K_M * current_c - load) / params.P
    return omega + (alpha_c - alpha_r) / design.lam_w


@pytest.mark.parametrize(("theta_r", "load", "expected"), [
    (50.0, 2.0, 50.0),        # linear branch: lam_p·50 = 50 < sqrt(2·49·50) = 70
    (200.0, 2.0, 140.0),      # braking curve: sqrt(2·49·200) = 140 < 200
    (200.0, -2.0, 140.0),     # the load's magnitude counts, either sign
    (-200.0, 2.0, -140.0),    # mirrored
    (200.0, 0.0, math.sqrt(2.0 * 50.0 * 200.0)),
    # the top speed the budget holds, (100 - 2) V / 0.5 V·s/rad = 196 rad/s, below the
    # braking curve sqrt(2·49·1000) = 313
    (1000.0, 2.0, 196.0),
    (-1000.0, -2.0, -196.0),
])
def test_speed_command_of_a_resting_reference(theta_r: float, load: float,
                                              expected: float) -> None:
    omega_c = speed_command(MOTOR, DESIGN, [0.0, 0.0, 0.0], theta_r, 0.0, 0.0, load)
    assert omega_c == pytest.approx(expected, rel=2e-15)  # measured <= 2.3e-16


def test_no_approach_speed_when_the_budget_cannot_hold_the_load() -> None:
    """|load| = 250 N·m > K_M·budget = 100 N·m: no deceleration is guaranteed, so the
    command is the reference speed itself (no cap either: nothing to plan with).
    The state spins backwards so that the voltage stays within the budget."""
    x = [0.0, -320.0, 250.0]
    # measured: 4.0e-12 and 1.6e-12 rad/s (the inversion subtracts volts of order 100)
    assert speed_command(MOTOR, DESIGN, x, 4.0, 0.0, 0.0, 250.0) == pytest.approx(
        0.0, abs=4e-11)
    assert speed_command(MOTOR, DESIGN, x, 4.0, 0.5, 0.25, 250.0) == pytest.approx(
        0.5, abs=4e-11)


def test_without_resistance_the_position_law_is_linear_and_uncapped() -> None:
    """R = 0: no braking estimate (it divides by R); ω_c = ω_r + lam_p·e at any error,
    also for a decelerating reference (below the top speed, 1000 V / 0.5 V·s/rad)."""
    superconducting = MotorParameters(P=1.0, Q=0.0, K_M=1.0, K_a=0.5, R=0.0, L=0.5, k=1.0)
    design = GovernorDesign(lam_p=1.0, lam_w=0.01, lam_i=2.0, budget=1000.0)
    omega_c = speed_command(superconducting, design, [0.0, 0.0, 0.0], 200.0, 1.0, -1.0)
    assert omega_c == pytest.approx(201.0, rel=2e-15)  # measured 2.3e-16


@pytest.mark.parametrize(("alpha_r", "a_ref"), [
    (1.0, 50.0),     # accelerating: the reference is assumed to brake at 50 rad/s²
    (-30.0, 50.0),   # decelerating gently: still 50 (the harder of the two)
    (-60.0, 60.0),   # decelerating harder than 50: it stops sooner, at 60 rad/s²
])
def test_speed_is_capped_to_stop_where_the_reference_stops(alpha_r: float,
                                                           a_ref: float) -> None:
    """Virtual motor at 2 rad, reference at 3.19 rad moving at 59 rad/s: ω_r + lam_p·e
    = 60.19 would outrun the point where the reference stops, θ_r + ω_r²/(2 a_ref);
    the cap sqrt(2·50·(θ_stop - θ)) holds it (60 rad/s for a_ref = 50)."""
    stop = 3.19 + 59.0**2 / (2.0 * a_ref) - 2.0
    expected = math.sqrt(2.0 * 50.0 * stop)
    assert expected < 60.19
    omega_c = speed_command(MOTOR, DESIGN, [2.0, 0.0, 0.0], 3.19, 59.0, alpha_r)
    assert omega_c == pytest.approx(expected, rel=8e-14)  # measured <= 8.3e-15
    mirrored = speed_command(MOTOR, DESIGN, [-2.0, 0.0, 0.0], -3.19, -59.0, -alpha_r)
    assert mirrored == pytest.approx(-expected, rel=8e-14)


def test_cap_with_a_small_budget_and_unit_reference_speed() -> None:
    """budget 1.5 V: the braking law plans with 0.75 rad/s² (< 1); ω_r = 1 rad/s.
    e = 0.5 rad: ω_r + lam_p·e = 1.5 > cap sqrt(2·0.75·(0.5 + 1/1.5)) = sqrt(1.75)."""
    design = GovernorDesign(lam_p=1.0, lam_w=0.01, lam_i=0.2, budget=1.5)
    omega_c = speed_command(MOTOR, design, [0.0, 0.0, 0.0], 0.5, 1.0, 0.5)
    assert omega_c == pytest.approx(math.sqrt(1.75), rel=6e-15)  # measured 6.7e-16


def test_slow_reference_accelerating_hard_is_assumed_to_brake_at_the_plan_rate() -> None:
    """ω_r = 0.005 rad/s, α_r = 60 rad/s² (α_r·ω_r = 0.3 > 0: accelerating): the stop
    point uses the plan's 50 rad/s², not α_r. A steep position law (lam_p = 1e5 1/s)
    puts e = 1e-5 rad on the braking curve so that the cap binds."""
    design = GovernorDesign(lam_p=1e5, lam_w=0.01, lam_i=0.2, budget=100.0)
    expected = math.sqrt(2.0 * 50.0 * (1e-5 + 0.005**2 / (2.0 * 50.0)))
    omega_c = speed_command(MOTOR, design, [0.0, 0.0, 0.0], 1e-5, 0.005, 60.0)
    # measured 2.6e-11 (the inversion subtracts α_r = 60 from α_c = 60.0003); using
    # α_r for the stop point would change ω_c by 2e-3
    assert omega_c == pytest.approx(expected, rel=2.5e-10)


# -- JointDrive -----------------------------------------------------------------------
def test_acceleration_output_balances_torque_and_loads() -> None:
    params = MotorParameters(P=2.0, Q=0.5, K_M=1.5, K_a=0.5, R=1.0, L=0.1, k=1.0)
    drive = JointDrive(params, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3)
    drive.x[2] = 3.0
    assert drive.acceleration(0.25) == (1.5 * 3.0 - 0.5 - 0.25) / 2.0


def test_each_sample_uses_the_reference_of_its_own_step() -> None:
    """Communication step = control period: the sample at t = Tc belongs to the step
    [Tc, 2 Tc) and sees the reference given for it (q = 1e-4 rad from rest), not the
    previous step's. From rest and on the old reference, only the position gain acts."""
    drive = JointDrive(ROTATION, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3)
    drive.hold_at_rest(0.0)
    drive.advance(0.0, 1e-3, 0.0, Reference(q=0.0, t0=0.0), 0.0)
    assert drive.x == [0.0, 0.0, 0.0] and drive.u_applied == 0.0
    drive.advance(1e-3, 1e-3, 0.0, Reference(q=1e-4, t0=1e-3), 0.0)
    # k_theta = 4 λ³ P L / K_M = 4 · 50³ · 1.105 · 0.1 = 55250 V/rad
    assert drive.u_applied == pytest.approx(55250.0 * 1e-4, rel=2e-16)  # measured 0
    assert drive.samples_done == 2
