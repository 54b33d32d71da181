"""Friction and transmission of the joints: viscous friction in the exact stepping,
Coulomb friction of the normal force, lead-screw losses and self-locking, stiction,
the counterbalance, the body's normal forces and the calibration against ADAMS.

In-process on the model modules where the answer is a closed form or an independent
integration (scipy); through the built FMUs and arm2 where it is the FMU's. The
sampled-data reference of a drive with every kind of friction
(``fmus/joint_motor/JointMotor_friction_ref.csv``, written by ``make_reference.py``
with scipy) is checked with the other references by
``tests/fmus/common/test_reference_sidecars.py``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from scipy.linalg import expm

from fmus.body_tilt.body_tilt_model import BodyParameters, normal_forces
from fmus.joint_motor.joint_motor_control import Reference
from fmus.joint_motor.joint_motor_energy import energy_forms
from fmus.joint_motor.joint_motor_friction import FrictionParameters, StickSlip
from fmus.joint_motor.joint_motor_model import JointDrive
from fmus.joint_motor.joint_motor_plant import MotorParameters, hold_matrices, load_columns

#: The physical stretch drive (screw, k = 2.5 mm/rad) and rotation drive (direct).
STRETCH = MotorParameters(P=5.3125e-4, Q=0.0, K_M=0.5, K_a=0.5, R=1.0, L=0.1, k=2.5e-3)
ROTATION = MotorParameters(P=1.105, Q=0.0, K_M=1.0, K_a=1.0, R=1.0, L=0.1, k=1.0)
#: The stretch's gravity load with the arm vertical, at the shaft [N·m] (49.05 N · k).
LIFT = 5.0 * 9.81 * 2.5e-3


def augmented_exponential(params: MotorParameters, h: float) -> np.ndarray:
    """expm of the motor with its two inputs and a load ramp and parabola as states:
    z = [θ, ω, i, U, l, r, a] with l' = r, r' = a (an independent route)."""
    p = params
    m = np.zeros((7, 7))
    m[0, 1] = 1.0
    m[1, 1], m[1, 2], m[1, 4] = -p.B / p.P, p.K_M / p.P, -1.0 / p.P
    m[2, 1], m[2, 2], m[2, 3] = -p.K_a / p.L, -p.R / p.L, 1.0 / p.L
    m[4, 5], m[5, 6] = 1.0, 1.0
    return expm(m * h)


# -- viscous friction in the exact stepping -----------------------------------------------
@pytest.mark.parametrize("params", [dataclasses.replace(STRETCH, B=40.0 * 2.5e-3**2),
                                    dataclasses.replace(ROTATION, B=0.8),
                                    dataclasses.replace(ROTATION, B=30.0, R=0.0)])
@pytest.mark.parametrize("h", [1e-4, 1e-3, 0.01, 0.3])
def test_viscous_hold_matrices_are_the_exponential(params: MotorParameters, h: float) -> None:
    phi, gamma = hold_matrices(params, h)
    ramp, parabola = load_columns(params, h)
    e = augmented_exponential(params, h)
    ours = np.column_stack([np.array(phi), np.array(gamma), ramp, parabola])
    # Measured: 2.3e-15 of the largest entry of a row (0.3-s holds, scipy's own error).
    for row in range(3):
        scale = np.max(np.abs(e[row, :7]))
        assert np.max(np.abs(ours[row] - e[row, :7])) <= 3e-14 * scale, row


def test_viscous_friction_changes_the_hold_and_none_leaves_it_bit_for_bit() -> None:
    plain = hold_matrices(ROTATION, 1e-3)
    assert hold_matrices(dataclasses.replace(ROTATION, B=0.0), 1e-3) == plain
    assert hold_matrices(dataclasses.replace(ROTATION, B=0.5), 1e-3) != plain


def test_viscous_loss_closes_the_mechanical_balance() -> None:
    """K_M ∫iω = ΔP ω²/2 + ∫l ω + B ∫ω² over one hold, with ∫ω² from the forms and
    against Van Loan's integral."""
    params = dataclasses.replace(STRETCH, B=40.0 * 2.5e-3**2)
    h, w0, i0, u, load, rate, acc = 0.01, 12.0, 0.4, 9.0, LIFT, 0.3, -2.0
    forms = energy_forms(params, h)
    _, _, iw, work = forms.evaluate(w0, i0, u, load, rate, acc)
    speed = forms.speed_integral(w0, i0, u, load, rate, acc)
    e = augmented_exponential(params, h)
    end = e @ np.array([0.0, w0, i0, u, load, rate, acc])
    kinetic = 0.5 * params.P * (end[1] ** 2 - w0**2)
    residual = params.K_M * iw - kinetic - work - params.B * speed
    assert abs(residual) <= 1e-14 * params.K_M * abs(iw)  # measured 1.3e-17 of 2.2e-2
    # Van Loan: ∫ z(s)ᵀ e_ω e_ωᵀ z(s) ds of the augmented system.
    m = np.zeros((7, 7))
    m[0, 1] = 1.0
    m[1, 1], m[1, 2], m[1, 4] = -params.B / params.P, params.K_M / params.P, -1 / params.P
    m[2, 1], m[2, 2], m[2, 3] = -params.K_a / params.L, -params.R / params.L, 1 / params.L
    m[4, 5], m[5, 6] = 1.0, 1.0
    weight = np.zeros((7, 7))
    weight[1, 1] = 1.0
    block = np.zeros((14, 14))
    block[:7, :7], block[:7, 7:], block[7:, 7:] = -m.T, weight, m
    van_loan = expm(block * h)
    z0 = np.array([0.0, w0, i0, u, load, rate, acc])
    exact = z0 @ (van_loan[7:, 7:].T @ van_loan[:7, 7:]) @ z0
    assert speed == pytest.approx(exact, rel=1e-13)  # measured 4e-16


def test_without_viscous_friction_no_speed_form_is_computed() -> None:
    assert energy_forms(STRETCH, 1e-3).speed_squared == (0.0,) * 21
    viscous = energy_forms(dataclasses.replace(STRETCH, B=1e-4), 1e-3)
    assert any(viscous.speed_squared)


# -- the Coulomb model --------------------------------------------------------------------
def test_joint_side_friction_is_scaled_to_the_shaft() -> None:
    screw = FrictionParameters.of_joint(2.5e-3, coulomb=4.0, mu=0.5, efficiency=0.8)
    assert screw.coulomb == pytest.approx(4.0 * 2.5e-3)
    assert screw.per_normal == pytest.approx(0.5 * 2.5e-3)
    assert screw.screw_loss == pytest.approx(0.25)
    assert screw.kinetic(-0.1, -20.0) == pytest.approx(0.01 + 0.025 + 0.025)
    bearing = FrictionParameters.of_joint(1.0, mu=0.002, lever=0.03)
    assert bearing.per_normal == pytest.approx(6e-5)
    assert not FrictionParameters().active
    assert FrictionParameters(screw_loss=0.1).active


@pytest.mark.parametrize(("efficiency", "back"), [(1.0, 1.0), (0.9, 8 / 9), (0.5, 0.0),
                                                  (0.4, -0.5)])
def test_back_drive_efficiency_and_self_locking(efficiency: float, back: float) -> None:
    assert FrictionParameters.back_drive_efficiency(efficiency) == pytest.approx(back)


@pytest.mark.parametrize(("bad", "message"), [
    ({"efficiency": 0.0}, "screw efficiency = 0.0 must be in"),
    ({"efficiency": 1.1}, "screw efficiency = 1.1 must be in"),
    ({"stiction": 0.9}, "stiction ratio = 0.9 must be >= 1"),
    ({"coulomb": -1.0}, "friction coulomb = -1.0 must be >= 0")])
def test_impossible_friction_is_refused(bad: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        FrictionParameters.of_joint(1.0, **bad)


def test_stick_slip_decisions() -> None:
    state = StickSlip(FrictionParameters(coulomb=1.0, stiction=1.5))
    # At rest: held while the drive torque is within the static friction.
    assert state.decide(0.0, 1.4, 1.0) is False and state.stuck and state.torque == 0.0
    # Beyond it: breaks loose in the direction of the torque, kinetic friction opposes.
    assert state.decide(0.0, -1.6, 1.0) is False
    assert not state.stuck and state.direction == -1 and state.torque == -1.0
    # Still moving the same way: slips on.
    assert state.decide(-0.3, 0.2, 1.0) is False and state.torque == -1.0
    # Reversed since the last sample: it passed through rest and is stopped there.
    assert state.decide(0.01, 0.2, 1.0) is True and state.stuck
    # Without Coulomb friction nothing sticks and nothing is stopped.
    assert state.decide(0.5, 0.0, 0.0) is False and not state.stuck and state.torque == 0.0
    assert state.direction == 1


# -- the drive with friction ------------------------------------------------------------
def voltage_drive(params: MotorParameters, coulomb: FrictionParameters | None,
                  **options: object) -> JointDrive:
    return JointDrive(params, mode=0, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                      coulomb=coulomb, **options)


def test_stiction_holds_a_joint_at_rest_under_a_small_load_without_chattering() -> None:
    coulomb = FrictionParameters.of_joint(2.5e-3, coulomb=30.0, stiction=1.2)
    drive = voltage_drive(STRETCH, coulomb)
    small = 0.9 * 1.2 * 30.0 * 2.5e-3  # 90 % of the static friction at the shaft
    for n in range(2000):
        drive.advance(n * 1e-3, 1e-3, 0.0, Reference(0, 0, 0, 0, 0), small)
        assert drive.x[0] == 0.0 and drive.x[1] == 0.0 and drive.stick.stuck
    assert drive.energy_friction == 0.0 and drive.acceleration(small) == 0.0
    # Beyond the static friction it moves, and kinetic friction then opposes it.
    drive.advance(2.0, 1e-3, 0.0, Reference(0, 0, 0, 0, 0), 1.1 * 1.2 * 30.0 * 2.5e-3)
    assert drive.x[1] < 0.0 and not drive.stick.stuck and drive.stick.torque < 0.0


@pytest.mark.parametrize(("efficiency", "falls"), [(0.4, False), (0.5, False), (0.6, True),
                                                   (0.9, True)])
def test_a_self_locking_screw_holds_its_load_unpowered(efficiency: float, falls: bool) -> None:
    """The motor without voltage (U = 0, the winding shorted), the stretch's gravity
    load on the screw: a screw with back-drive efficiency <= 0 (forward <= 0.5) holds."""
    coulomb = FrictionParameters.of_joint(2.5e-3, efficiency=efficiency)
    drive = voltage_drive(STRETCH, coulomb)
    for n in range(200):
        drive.advance(n * 1e-3, 1e-3, 0.0, Reference(0, 0, 0, 0, 0), LIFT)
    assert (drive.x[0] < 0.0) == falls
    if falls:
        # Just after release the load drives the motor through the screw's back-drive
        # efficiency: α = −(2 − 1/η)·l/P (no current yet).
        fresh = voltage_drive(STRETCH, coulomb)
        fresh.advance(0.0, 1e-3, 0.0, Reference(0, 0, 0, 0, 0), LIFT)
        back = FrictionParameters.back_drive_efficiency(efficiency)
        expected = -back * LIFT / STRETCH.P
        assert fresh.stick.torque == pytest.approx(-(1 / efficiency - 1) * LIFT)
        assert fresh.acceleration(LIFT) == pytest.approx(
            expected + STRETCH.K_M * fresh.x[2] / STRETCH.P, rel=1e-12)


def servo_lift(coulomb: FrictionParameters | None, params: MotorParameters = STRETCH,
               normal: float = 0.0, **options: object) -> JointDrive:
    """Table 1's stretch move (0.15 m in 5 s, quintic) with the arm vertical."""
    drive = JointDrive(params, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                       theta0=0.3155 / params.k, coulomb=coulomb, i_max=2.326488,
                       normal_force=normal, **options)
    drive.hold_at_rest(LIFT)
    for n in range(600):
        t = n * 0.01
        s = min(t / 5.0, 1.0)
        moving = 0.0 < s < 1.0
        ref = Reference(0.3155 + 0.15 * (10 * s**3 - 15 * s**4 + 6 * s**5),
                        0.15 * (30 * s**2 - 60 * s**3 + 30 * s**4) / 5 if moving else 0.0,
                        0.15 * (60 * s - 180 * s**2 + 120 * s**3) / 25 if moving else 0.0,
                        0.15 * (60 - 360 * s + 360 * s**2) / 125 if moving else 0.0, t)
        drive.advance(t, 0.01, 0.0, ref, LIFT)
    return drive


def test_the_energy_balance_closes_with_every_kind_of_friction() -> None:
    coulomb = FrictionParameters.of_joint(2.5e-3, coulomb=2.0, mu=0.3, efficiency=0.4,
                                          stiction=1.3)
    drive = servo_lift(coulomb, dataclasses.replace(STRETCH, B=40.0 * 2.5e-3**2),
                       normal=12.0)
    electrical, copper, conversion, work, residual = drive.energies()
    assert drive.energy_friction > 0.0
    # Measured: 5e-14 J of 14 J drawn.
    assert abs(residual) <= 1e-12 * electrical
    # The work on the load is the potential energy gained (the load is constant).
    assert work == pytest.approx(LIFT * (drive.x[0] - 0.3155 / 2.5e-3), rel=1e-9)
    # A screw of efficiency 0.4 against its load: the friction loss is at least the
    # screw's share c·l·Δθ = 1.5 times the work.
    assert drive.energy_friction >= 1.5 * work


def test_friction_costs_current_and_tracking_the_controller_does_not_model() -> None:
    free = servo_lift(None)
    rough = servo_lift(FrictionParameters.of_joint(2.5e-3, efficiency=0.4))
    # The lift needs 2.5 times its gravity force while moving (1/η).
    assert rough.peak_current == pytest.approx(2.5 * free.peak_current, rel=0.05)
    assert rough.monitor.peak_error > 10 * free.monitor.peak_error


def test_counterbalance_takes_its_share_of_the_load() -> None:
    half = JointDrive(STRETCH, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                      counterbalance=0.5)
    half.hold_at_rest(LIFT)
    assert half.x[2] == pytest.approx(0.5 * LIFT / STRETCH.K_M)
    full = servo_lift(None, counterbalance=1.0)
    free = servo_lift(None)
    # Fully balanced, the motor only accelerates the inertia: its work is zero.
    assert abs(full.energy_load) <= 1e-12 and free.energy_load > 0.1
    with pytest.raises(ValueError, match="counterbalance"):
        JointDrive(STRETCH, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                   counterbalance=1.5)


def test_the_controller_models_no_friction() -> None:
    drive = JointDrive(dataclasses.replace(STRETCH, B=1e-4), mode=1, u_max=24.0,
                       bandwidth=50.0, control_period=1e-3)
    assert drive.model.B == 0.0 and drive.params.B == 1e-4


def test_voltage_mode_with_friction_accounts_the_same_way() -> None:
    coulomb = FrictionParameters.of_joint(2.5e-3, coulomb=5.0)
    drive = voltage_drive(dataclasses.replace(STRETCH, B=1e-4), coulomb)
    for n in range(100):
        drive.advance(n * 0.01, 0.01, 6.0, Reference(0, 0, 0, 0, 0), 0.0)
    assert drive.x[1] > 0.0 and drive.energy_friction > 0.0
    assert abs(drive.energy_residual()) <= 1e-12 * drive.energy_in


# -- the body's normal forces ------------------------------------------------------------
def test_normal_forces_are_the_weights_across_each_axis() -> None:
    params = BodyParameters()
    weight = (params.m_arm + params.m_hand) * params.g
    rotation, stretch, lateral, vertical = normal_forces(params, math.radians(60.0))
    assert rotation == lateral == pytest.approx(weight)
    assert stretch == pytest.approx(0.5 * weight)
    assert vertical == pytest.approx(params.m_hand * params.g)
    assert normal_forces(params, -math.pi / 2)[1] == pytest.approx(0.0, abs=1e-12)


# -- through the FMUs and arm2 -------------------------------------------------------------
@pytest.mark.integration
@pytest.mark.parametrize(("model", "name", "value"), [
    ("JointMotorPrismatic", "screw_efficiency", 0.0),
    ("JointMotorPrismatic", "screw_efficiency", 1.5),
    ("JointMotorPrismatic", "stiction_ratio", 0.5),
    ("JointMotorPrismatic", "counterbalance", 1.2),
    ("JointMotorPrismatic", "friction_mu", -0.1),
    ("JointMotorRevolute", "friction_radius", -0.01),
    ("JointMotorRevolute", "friction_viscous", float("nan")),
])
def test_invalid_friction_fails_initialization(fmu_dir: Path, model: str, name: str,
                                               value: float) -> None:
    messages: list[str] = []

    def logger(*args: object) -> None:
        text = args[-1]
        messages.append(text.decode() if isinstance(text, bytes) else str(text))

    with pytest.raises(Exception, match="fmi2ExitInitializationMode"):
        simulate_fmu(str(fmu_dir / f"{model}.fmu"), stop_time=0.1, start_values={name: value},
                     debug_logging=True, logger=logger)
    assert any(m.startswith(f"invalid parameter: {name} ") for m in messages), messages


@pytest.mark.integration
def test_each_joint_kind_declares_its_own_friction_parameters(fmu_dir: Path) -> None:
    from fmpy import read_model_description

    names = {model: {v.name for v in read_model_description(
        str(fmu_dir / f"{model}.fmu")).modelVariables}
        for model in ("JointMotorRevolute", "JointMotorPrismatic")}
    common = {"friction_viscous", "friction_coulomb", "friction_mu", "stiction_ratio",
              "counterbalance", "normal_force", "E_friction", "friction_force", "stuck"}
    assert common <= names["JointMotorRevolute"] and common <= names["JointMotorPrismatic"]
    assert "friction_radius" in names["JointMotorRevolute"] - names["JointMotorPrismatic"]
    assert "screw_efficiency" in names["JointMotorPrismatic"] - names["JointMotorRevolute"]


ADAMS_SET = Path(__file__).resolve().parents[3] / "ssp" / "arm2" / "parameters" / "adams.ssv"


@pytest.mark.integration
def test_the_adams_set_reproduces_the_papers_adams_loads(arm2_ssp: Path) -> None:
    """The calibration of docs/paper-reproduction.md: lateral and vertical friction of
    the normal force (one coefficient), the stretch's and the rotation's balancers."""
    from arm2.studies.adams_calibration import ADAMS_PEAK, MOVE
    from orchestrator.api import simulate

    result = simulate(arm2_ssp, parameter_sets=[ADAMS_SET],
                      variables=[f"{j}.force" for j in MOVE] + ["lateral.E_friction"])
    t = result["time"]
    peaks = {j: float(np.max(np.abs(result[f"{j}.force"][(t > a) & (t <= b)])))
             for j, (a, b) in MOVE.items()}
    # Measured: lateral −0.31 %, vertical +0.99 %, stretch +0.06 %; the bar is 20 %.
    for joint, band in (("lateral", 0.03), ("vertical", 0.1), ("stretch", 0.01)):
        assert abs(peaks[joint] / ADAMS_PEAK[joint] - 1.0) <= band, (joint, peaks)
    # Fully balanced, the rotation's peak is its inertia torque max|(P + J(d3)) α| of the
    # quintic (π rad in 5 s while the stretch extends 0.15 m; J the rod and the hand
    # about the axis): 0.3474 N·m at 4.03 s, 0.80 times ADAMS's (measured 2.2e-4 apart).
    t = np.linspace(0.0, 5.0, 500001)
    s = t / 5.0
    d3 = 0.3155 + 0.15 * s**3 * (10 - 15 * s + 6 * s**2)
    alpha = math.pi * (60 * s - 180 * s**2 + 120 * s**3) / 25
    inertia = 5e-4 + 4.0 * ((d3 - 0.235) ** 2 + 0.47**2 / 12) + 1.0 * d3**2
    assert peaks["rotation"] == pytest.approx(np.max(np.abs(inertia * alpha)), rel=2e-3)
    assert result["lateral.E_friction"][-1] > 5.0


def test_the_friction_path_without_friction_is_the_fast_path_bit_for_bit(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The stepping with friction is written plainly beside the inlined fast path; with
    no friction in it, it must give the fast path's numbers exactly."""
    fast = servo_lift(None)
    made = JointDrive.__post_init__

    def forced(self: JointDrive) -> None:
        made(self)
        self.frictional = True

    monkeypatch.setattr(JointDrive, "__post_init__", forced)
    plain = servo_lift(None)
    assert plain.frictional and not fast.frictional
    assert plain.x == fast.x and plain.energies() == fast.energies()
    assert (plain.peak_voltage, plain.peak_current, plain.peak_power) == (
        fast.peak_voltage, fast.peak_current, fast.peak_power)
    assert plain.monitor.peak_error == fast.monitor.peak_error


def equivalence_run(drive: JointDrive, steps: list[float], amplitude: float,
                    duration: float, load: tuple[float, float, float]) -> JointDrive:
    """A quintic move of ``amplitude`` in ``duration`` s from 0 with host steps cycling
    through ``steps`` [s], the load (τ, τ', τ'') given at every step."""
    drive.hold_at_rest(load[0])
    t, n = 0.0, 0
    while t < duration + 0.5:
        h = steps[n % len(steps)]
        s = min(t / duration, 1.0)
        moving = 0.0 < s < 1.0
        ref = Reference(amplitude * (10 * s**3 - 15 * s**4 + 6 * s**5),
                        amplitude * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
                        if moving else 0.0,
                        amplitude * (60 * s - 180 * s**2 + 120 * s**3) / duration**2
                        if moving else 0.0,
                        amplitude * (60 - 360 * s + 360 * s**2) / duration**3
                        if moving else 0.0, t)
        drive.advance(t, h, 0.0, ref, load[0] + 0.1 * load[1] * t, load[1], load[2])
        t += h
        n += 1
    return drive


@pytest.mark.parametrize(("case", "options", "steps", "amplitude", "duration", "load"), [
    ("load rate and acceleration, off-grid steps", {}, [7e-4, 1.3e-3], 1.0, 1.5,
     (2.0, 0.8, -0.3)),
    ("the governor in charge", {"window": 1e-3, "i_max": 15.0}, [0.01], math.pi, 0.6,
     (1.0, 0.0, 0.0)),
    ("real sensors", {"encoder_resolution": 2 * math.pi / 4096, "current_noise": 0.02,
                      "noise_seed": 5}, [0.01], 1.0, 1.5, (0.5, 0.2, 0.0)),
])
def test_the_friction_path_follows_the_fast_path_in_every_regime(
        monkeypatch: pytest.MonkeyPatch, case: str, options: dict, steps: list[float],
        amplitude: float, duration: float, load: tuple[float, float, float]) -> None:
    def drive() -> JointDrive:
        return JointDrive(ROTATION, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                          **options)

    fast = equivalence_run(drive(), steps, amplitude, duration, load)
    made = JointDrive.__post_init__

    def forced(self: JointDrive) -> None:
        made(self)
        self.frictional = True

    monkeypatch.setattr(JointDrive, "__post_init__", forced)
    plain = equivalence_run(drive(), steps, amplitude, duration, load)
    assert plain.frictional
    if case == "the governor in charge":
        assert fast.regeneration_time() > 0.1
    assert plain.x == fast.x, case
    assert plain.energies() == fast.energies(), case
    assert (plain.peak_voltage, plain.peak_current, plain.monitor.peak_error,
            plain.regeneration_time(), plain.samples_done) == (
        fast.peak_voltage, fast.peak_current, fast.monitor.peak_error,
        fast.regeneration_time(), fast.samples_done), case


def test_a_joint_that_passed_through_rest_stops_and_its_kinetic_energy_is_friction() -> None:
    coulomb = FrictionParameters.of_joint(2.5e-3, coulomb=10.0)
    drive = voltage_drive(STRETCH, coulomb)
    drive.stick.stuck, drive.stick.direction = False, 1
    drive.x = [3.0, -0.5, 0.02]  # reversed since the period it slipped forward; small i
    before = drive.stored_energy()
    drive._friction_sample(0.0)
    assert drive.x == [3.0, 0.0, 0.02] and drive.stick.stuck
    assert drive.energy_friction == pytest.approx(0.5 * STRETCH.P * 0.25, rel=1e-15)
    assert drive.stored_energy() == pytest.approx(before - drive.energy_friction, rel=1e-15)
    # Slipping on exactly zero speed is at rest too.
    drive.stick.stuck, drive.stick.direction = False, -1
    drive.x = [3.0, 0.0, 0.0]
    drive._friction_sample(0.0)
    assert drive.stick.stuck


def test_decisions_at_the_edges() -> None:
    state = StickSlip(FrictionParameters(coulomb=1.0, stiction=1.5))
    # Exactly at the static friction: still held.
    assert state.decide(0.0, -1.5, 1.0) is False and state.stuck and state.direction == 0
    # Without Coulomb friction the direction is the speed's, 0 at rest.
    assert state.decide(-0.2, 0.0, 0.0) is False and state.direction == -1
    assert state.decide(0.0, 0.0, 0.0) is False and state.direction == 0
    # Friction appearing (a screw's load) on a joint that moves: it slips on...
    assert state.decide(0.3, 0.0, 1.0) is False
    assert not state.stuck and state.direction == 1 and state.torque == 1.0
    # ... and on one at rest with no direction yet: it stops and is held.
    state.decide(0.0, 0.0, 0.0)
    assert state.decide(0.0, 0.5, 1.0) is True and state.stuck and state.direction == 0
    # Slipping onto exactly zero speed: through rest, stopped.
    state.decide(0.0, 2.0, 1.0)
    assert state.direction == 1 and not state.stuck
    assert state.decide(0.0, 0.1, 1.0) is True and state.stuck


def test_acceleration_with_friction_and_the_balanced_load() -> None:
    params = dataclasses.replace(STRETCH, Q=0.02, B=1e-4)
    coulomb = FrictionParameters.of_joint(2.5e-3, coulomb=8.0)
    drive = JointDrive(params, mode=0, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                       coulomb=coulomb, counterbalance=0.25)
    assert drive.balanced(0.1) == pytest.approx(0.75 * 0.12 - 0.02)
    drive.stick.stuck, drive.stick.direction, drive.stick.torque = False, 1, 0.02
    drive.x = [0.0, 3.0, 0.4]
    expected = (0.5 * 0.4 - 0.75 * 0.12 - 1e-4 * 3.0 - 0.02) / params.P
    assert drive.acceleration(0.1) == pytest.approx(expected, rel=1e-12)
    assert drive.friction_torque() == pytest.approx(0.02 + 1e-4 * 3.0)
