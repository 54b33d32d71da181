"""The drive's physics beyond the paper's motor: a passive motor, the energy account, the
saturation strategies, the following-error window and the running peaks.

In-process on the model modules (which mutation testing instruments) where the answer is
a closed form or a comparison of strategies; through the built FMUs and arm2 where the
behaviour is the FMU's (warnings, summary values, communication steps).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from scipy.integrate import solve_ivp

from fmus.joint_motor.joint_motor_control import (
    BACK_CALCULATION,
    CLAMPING,
    REGENERATION,
    Governor,
    GovernorDesign,
    Reference,
)
from fmus.joint_motor.joint_motor_limits import SaturationMonitor, SaturationReport
from fmus.joint_motor.joint_motor_model import JointDrive
from fmus.joint_motor.joint_motor_plant import MotorParameters
from orchestrator.observers import Recorder
from orchestrator.run import run_ssp
from orchestrator.settings import RunSettings

#: The physical set's passive motors (errata E6).
ROTATION = MotorParameters(P=1.105, Q=0.0, K_M=1.0, K_a=1.0, R=1.0, L=0.1, k=1.0)
STRETCH = MotorParameters(P=5.3125e-4, Q=0.0, K_M=0.5, K_a=0.5, R=1.0, L=0.1, k=2.5e-3)
#: The paper's printed pair (not passive).
PAPER = MotorParameters(P=1.0 / 0.91, Q=0.0, K_M=1.0, K_a=0.5, R=1.0, L=0.1, k=1.0)


def drive_of(params: MotorParameters, strategy: int = REGENERATION, window: float = 1e-3,
             u_max: float = 24.0, mode: int = 1) -> JointDrive:
    drive = JointDrive(params, mode=mode, u_max=u_max, bandwidth=50.0, control_period=1e-3,
                       strategy=strategy, window=window)
    if mode == 1:
        drive.hold_at_rest(0.0)
    return drive


def logger_into(messages: list[str]):
    def logger(*args: object) -> None:
        text = args[-1]
        messages.append(text.decode() if isinstance(text, bytes) else str(text))
    return logger


# -- energy account: closed forms and an independent integration ---------------------------
def energy_by_quadrature(params: MotorParameters, voltage: float, load: float,
                         stop: float) -> tuple[np.ndarray, np.ndarray]:
    """(state [θ, ω, i], [∫U·i, ∫R·i², ∫(K_a−K_M)·i·ω, ∫load·ω]) at ``stop`` from rest,
    by scipy with the integrals as quadrature states."""
    p = params

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        _, w, i = y[:3]
        return [w, (p.K_M * i - p.Q - load) / p.P, (voltage - p.R * i - p.K_a * w) / p.L,
                voltage * i, p.R * i * i, (p.K_a - p.K_M) * i * w, (p.Q + load) * w]

    sol = solve_ivp(rhs, (0.0, stop), [0.0] * 7, method="DOP853", rtol=1e-12, atol=1e-14)
    return sol.y[:3, -1], sol.y[3:, -1]


@pytest.mark.parametrize(("params", "load"), [(ROTATION, 0.0), (ROTATION, 3.0),
                                              (STRETCH, 0.12), (PAPER, 0.0)])
@pytest.mark.parametrize("step", [1e-3, 0.01, 0.25])
def test_voltage_mode_energy_account_matches_an_independent_integration(
        params: MotorParameters, load: float, step: float) -> None:
    """24 V from rest for 1 s against a constant load, at three host steps: every integral
    as scipy's quadrature gives it (measured <= 1.6e-14 of the electrical energy), and the
    balance closes (measured <= 5.1e-14 of it, the 1-ms steps: 1000 holds' rounding)."""
    drive = drive_of(params, mode=0)
    for n in range(round(1.0 / step)):
        drive.advance(n * step, step, 24.0, Reference(), load)
    _, expected = energy_by_quadrature(params, 24.0, load, 1.0)
    electrical, copper, conversion, mechanical, residual = drive.energies()
    scale = abs(expected[0])
    for got, want in zip((electrical, copper, conversion, mechanical), expected):
        assert abs(got - want) <= 1.6e-13 * scale, (got, want)
    assert abs(residual) <= 5.1e-13 * scale
    # The stored energy is what the state holds now.
    _, w, i = drive.x
    assert drive.stored_energy() == 0.5 * params.L * i * i + 0.5 * params.P * w * w


def test_a_passive_motor_converts_without_loss_and_the_paper_pair_makes_energy() -> None:
    rotation, paper = drive_of(ROTATION, mode=0), drive_of(PAPER, mode=0)
    for n in range(100):
        rotation.advance(n * 0.01, 0.01, 24.0, Reference(), 0.5)
        paper.advance(n * 0.01, 0.01, 24.0, Reference(), 0.5)
    assert rotation.energies()[2] == 0.0  # K_M = K_a: (K_a - K_M) * ... is exactly 0
    # The paper's pair: the shaft delivers twice what the back-EMF draws, so the
    # "conversion loss" is negative, -(K_M - K_a) * ∫iω = -∫(K_a i ω) (K_M = 2 K_a).
    electrical, copper, conversion, mechanical, residual = paper.energies()
    assert conversion < -1.0
    assert conversion == pytest.approx(-(1.0 - 0.5) * paper.energy_iw, rel=1e-15)
    # Work out of the shaft exceeds what the supply gave beyond the copper loss.
    assert mechanical + (paper.stored_energy() - paper.stored_start) > electrical - copper


def test_locked_rotor_copper_loss_is_the_closed_form() -> None:
    """A rotor too heavy to move (P = 1e12): i(t) = (U/R)(1 − e^{−t R/L}), so
    ∫R i² = (U²/R)(t − 2τ(1 − e^{−t/τ}) + τ/2 (1 − e^{−2t/τ})), τ = L/R, and all of it is
    heat: the electrical energy is the copper loss plus L i²/2."""
    params = MotorParameters(P=1e12, Q=0.0, K_M=1.0, K_a=1.0, R=2.0, L=0.1, k=1.0)
    drive = drive_of(params, mode=0)
    for n in range(50):
        drive.advance(n * 0.01, 0.01, 12.0, Reference(), 0.0)
    tau, t, u, r = 0.05, 0.5, 12.0, 2.0
    copper = u * u / r * (t - 2 * tau * (1 - math.exp(-t / tau))
                          + tau / 2 * (1 - math.exp(-2 * t / tau)))
    # measured 1.9e-13 relative (50 holds of 10 ms)
    assert drive.energies()[1] == pytest.approx(copper, rel=1.9e-12)
    current = u / r * (1 - math.exp(-t / tau))
    assert drive.energies()[0] == pytest.approx(copper + 0.05 * current**2, rel=1.9e-12)


def test_servo_energy_account_closes_and_the_work_is_the_potential_energy() -> None:
    """The rotation drive lifting a constant-torque load by π/2 on a quintic in 2 s: the
    work on the load is the load times the angle (at rest at both ends), measured
    within 4.7e-14 of it; the balance closes to 1.4e-14 of the energy drawn."""
    drive = drive_of(ROTATION)
    load = 5.0
    drive.hold_at_rest(load)
    drive.stored_start = drive.stored_energy()
    for n in range(3000):
        t = n * 1e-3
        s = min(t / 2.0, 1.0)
        a = math.pi / 2
        moving = s < 1.0
        ref = Reference(a * s**3 * (10 - 15 * s + 6 * s * s),
                        a * 30 * s**2 * (1 - s) ** 2 / 2.0 if moving else 0.0,
                        a * 60 * s * (1 - s) * (1 - 2 * s) / 4.0 if moving else 0.0,
                        a * 60 * (1 - 6 * s + 6 * s * s) / 8.0 if moving else 0.0, t)
        drive.advance(t, 1e-3, 0.0, ref, load)
    electrical, copper, conversion, mechanical, residual = drive.energies()
    assert mechanical == pytest.approx(load * drive.x[0], rel=4.7e-13)
    assert conversion == 0.0
    assert abs(residual) <= 1.4e-13 * electrical
    assert electrical > copper > 0.0


# -- saturation strategies -------------------------------------------------------------------
def step_run(params: MotorParameters, strategy: int, amplitude: float,
             window: float = 1e-3, seconds: float = 4.0) -> tuple[JointDrive, np.ndarray]:
    drive = drive_of(params, strategy, window)
    q = []
    for n in range(round(seconds / 1e-3)):
        drive.advance(n * 1e-3, 1e-3, 0.0, Reference(q=amplitude, t0=n * 1e-3), 0.0)
        q.append(params.k * drive.x[0])
    return drive, np.array(q)


def test_each_strategy_is_what_its_name_says_on_a_rotation_step() -> None:
    """0.1 rad step of the physical rotation drive (the cases of the readme's table):
    regeneration recovers within the window without clipping; clamping and
    back-calculation clip and never settle (the limit cycle of a torque-limited joint)."""
    regenerated, q = step_run(ROTATION, REGENERATION, 0.1)
    assert regenerated.saturation_time() == 0.0 and regenerated.regeneration_time() > 0.5
    assert abs(q[-1] - 0.1) < 1e-9 and not regenerated.governor.active
    for strategy in (CLAMPING, BACK_CALCULATION):
        drive, q = step_run(ROTATION, strategy, 0.1)
        assert drive.regeneration_time() == 0.0 and not drive.governor.active
        assert drive.saturation_time() > 3.0  # still clipping at the end
        assert np.max(np.abs(q[-500:] - 0.1)) > 0.1


def test_back_calculation_and_clamping_differ_only_in_the_integrator() -> None:
    """A screw joint's 1-cm step: both recover; back-calculation drives the integrator
    back by λ/KI per volt clipped, conditional integration freezes it, so their
    trajectories differ while clipped (the readme's table: 0.202 s and 0.189 s)."""
    clamped, q_clamped = step_run(STRETCH, CLAMPING, 0.01, window=1e-4)
    backed, q_backed = step_run(STRETCH, BACK_CALCULATION, 0.01, window=1e-4)
    assert abs(q_clamped[-1] - 0.01) < 1e-9 and abs(q_backed[-1] - 0.01) < 1e-9
    assert np.max(np.abs(q_clamped - q_backed)) > 1e-5
    assert clamped.saturation_time() > 0.0 and backed.saturation_time() > 0.0


def test_back_calculation_integrator_law_at_one_clipped_sample() -> None:
    """z += Tc (e + (λ/KI)(U_clipped − U)) at a clipped sample; clamping with the
    error toward the clip keeps z."""
    for strategy in (CLAMPING, BACK_CALCULATION):
        drive = drive_of(ROTATION, strategy)
        ref = Reference(q=0.01)
        e = 0.01 - drive.x[0]
        g = drive.gains
        requested = (g.k_theta * e + g.k_omega * (0.0 - drive.x[1])
                     + g.k_current * (0.0 - drive.x[2]))
        assert requested > 24.0
        u = drive.control(0.0, ref, 0.0)
        assert u == 24.0
        if strategy == CLAMPING:
            assert drive.integral == 0.0
        else:
            expected = 1e-3 * (e + 50.0 / g.k_integral * (24.0 - requested))
            assert drive.integral == pytest.approx(expected, rel=1e-15)
            assert drive.integral < 0.0  # pulled back against the error


def test_regeneration_clamps_within_the_window_and_regenerates_beyond_it() -> None:
    """The same infeasible sample: with the error within the window the drive clips; a
    step beyond it starts the governor at once."""
    inside = drive_of(ROTATION, REGENERATION, window=0.02)
    assert inside.control(0.0, Reference(q=0.01), 0.0) == 24.0
    assert not inside.governor.active and inside.monitor.saturated
    beyond = drive_of(ROTATION, REGENERATION, window=0.005)
    assert beyond.control(0.0, Reference(q=0.01), 0.0) < 24.0
    assert beyond.governor.active and beyond.regeneration.saturated
    assert not beyond.monitor.saturated  # the governor's voltage is within its budget


def test_an_unknown_strategy_is_refused() -> None:
    with pytest.raises(ValueError, match="saturation strategy 3"):
        drive_of(ROTATION, strategy=3)


def test_following_window_is_monitored_at_the_samples() -> None:
    """Start 2 mrad off with a 1-mrad window and clamping: the first sample is beyond
    it (an enter event), and the drive's linear loop brings it back (a leave)."""
    drive = drive_of(ROTATION, CLAMPING, window=1e-3)
    for n in range(1000):
        drive.advance(n * 1e-3, 1e-3, 0.0, Reference(q=2e-3, t0=n * 1e-3), 0.0)
    kinds = [event[0] for event in drive.following.events]
    assert kinds == ["enter", "leave"]
    assert drive.following.events[0][1] == 0.0 and drive.following.events[0][2] == 2e-3
    assert 0.0 < drive.following_error_time() == drive.following.events[1][1]


def test_report_kinds_name_their_limit_and_their_counter() -> None:
    regeneration = SaturationReport(unit="rad", kind="regeneration", window=1e-3, limit=1)
    out = regeneration.feed([("enter", 0.5, 0.2, 300.0)], 0.5, 24.0)
    assert out == ["regenerating the reference from t = 0.5 s: the servo asks for 300 V "
                   "beyond U_max = 24 V and the tracking error |q_ref - q| = 0.2 rad is "
                   "beyond the window of 0.001 rad"]
    out = regeneration.feed([("leave", 1.5, 1e-5, 3.0)], 1.75, 24.0)
    assert out == ["further regeneration messages suppressed (limit 1); the "
                   "regeneration_time output keeps counting"]
    following = SaturationReport(unit="m", kind="following", window=1e-4)
    out = following.feed([("enter", 0.25, 2e-4, 3.0), ("leave", 0.5, 5e-5, 1.0)], 0.75, 24.0)
    assert out == ["following error |q_ref - q| = 0.0002 m at t = 0.25 s is beyond the "
                   "window of 0.0001 m",
                   "back within the following-error window at t = 0.5 s after 0.25 s; "
                   "tracking error |q_ref - q| = 5e-05 m"]


# -- the FMU -------------------------------------------------------------------------------
@pytest.mark.integration
@pytest.mark.parametrize(("values", "warns"), [({}, False), ({"K_a": 0.5}, True),
                                               ({"K_M": 0.9}, False)])
def test_a_motor_that_makes_energy_warns_at_initialization(fmu_dir: Path, values: dict,
                                                           warns: bool) -> None:
    messages: list[str] = []
    simulate_fmu(str(fmu_dir / "JointMotorRevolute.fmu"), stop_time=0.01,
                 start_values=values, debug_logging=True, logger=logger_into(messages))
    found = [m for m in messages if "is not passive" in m]
    assert bool(found) == warns, messages
    if warns:
        assert found[0].startswith("K_M = 1.0 N.m/A exceeds K_a = 0.5 V.s/rad")


@pytest.mark.integration
@pytest.mark.parametrize(("name", "value"), [
    ("saturation_strategy", 3), ("saturation_strategy", -1),
    ("following_error_window", 0.0), ("following_error_window", float("nan")),
    ("encoder_resolution", -1e-3), ("current_noise", -0.1), ("controller_P", -1.0),
    ("controller_R", float("inf")), ("I_max", 0.0), ("I_max", float("nan")),
    ("R_th", -1.0), ("R_th", 0.0), ("tau_th", -1.0), ("alpha_R", -1e-3), ("T_max", 290.0),
    ("control_period", 1e-12), ("control_period", 9e-7),
])
def test_invalid_drive_parameter_fails_initialization(fmu_dir: Path, name: str,
                                                      value: float) -> None:
    messages: list[str] = []
    with pytest.raises(Exception, match="fmi2ExitInitializationMode"):
        simulate_fmu(str(fmu_dir / "JointMotorRevolute.fmu"), stop_time=0.1,
                     start_values={name: value}, debug_logging=True,
                     logger=logger_into(messages))
    assert any(m.startswith(f"invalid parameter: {name} ") for m in messages), messages


@pytest.mark.integration
def test_defaults_are_the_physical_joints(fmu_dir: Path) -> None:
    from fmpy import read_model_description

    for model, constant, window in (("JointMotorRevolute", 1.0, 1e-3),
                                    ("JointMotorPrismatic", 0.5, 1e-4)):
        variables = {v.name: v for v in read_model_description(
            str(fmu_dir / f"{model}.fmu")).modelVariables}
        assert float(variables["K_M"].start) == float(variables["K_a"].start) == constant
        assert float(variables["following_error_window"].start) == window
        assert int(variables["saturation_strategy"].start) == REGENERATION
        for account in ("saturation_time", "peak_U", "E_electrical", "energy_balance"):
            assert variables[account].variability == "discrete", account
        assert variables["E_stored"].variability == "continuous"


#: The paper's lumped arm (errata D4): the body's pose loads only and the rotation's P of
#: 1.105 kg·m², bit for bit the drives of before the whole arm. On it a cubic first
#: segment of 4.0-4.2 s asks the rotation for its supply at the acceleration jumps; the
#: whole arm's rotation, 0.2-0.5 kg·m² over the stretch travel, asks 11.6 V there.
LUMPED_ARM = (("body.load_model", "0"), ("rotation.P", "1.105"))


def segment_run(archive: Path, step: float, duration: float = 4.2,
                stop: float = 5.0, **extra: str) -> np.ndarray:
    overrides = [*LUMPED_ARM, ("planner.order", "3"),
                 ("planner.via_times", f"0 {duration!r} {duration + 5!r} {duration + 10!r}")]
    overrides += list(extra.items())
    recorder = Recorder()
    run_ssp(archive, RunSettings(stop_time=stop, step_size=step, overrides=tuple(overrides)),
             [recorder])
    return recorder.array()


@pytest.mark.integration
def test_peaks_of_a_10ms_run_are_those_of_the_1ms_servo(arm2_ssp: Path) -> None:
    """A cubic 4.2-s first segment asks the rotation drive for 23.6 V at its acceleration
    jumps, a few samples long: sampled at 10-ms communication points |U_applied| shows
    11.3 V, the drive's running peak 23.6 V, within 2 % of the 1-ms run's (measured: the
    same to the bit for the rotation's voltage, within 4e-7 for every peak of rotation and
    stretch: the loads differ in their coupling at the two steps)."""
    coarse, fine = segment_run(arm2_ssp, 0.01), segment_run(arm2_ssp, 0.001)
    assert np.max(np.abs(coarse["rotation.U_applied"])) < 12.0
    assert coarse["rotation.peak_U"][-1] > 23.0
    for name in ("peak_U", "peak_i", "peak_power"):
        for joint in ("rotation", "stretch"):
            a, b = coarse[f"{joint}.{name}"][-1], fine[f"{joint}.{name}"][-1]
            assert a == pytest.approx(b, rel=0.02), (joint, name)
    assert np.max(np.abs(fine["rotation.U_applied"])) == pytest.approx(
        fine["rotation.peak_U"][-1], rel=1e-12)


@pytest.mark.integration
def test_a_few_clipped_samples_cost_no_tracking(arm2_ssp: Path) -> None:
    """The cubic 4.0-s first segment clips the rotation for 2 ms; the default strategy
    stays in clamping (the error within the window) and the peak tracking error is
    5.7e-5 rad; a governor that took over at the first clipped sample (a window of
    1e-12 rad) costs 2.1e-3 rad."""
    result = segment_run(arm2_ssp, 0.01, duration=4.0, stop=5.0)
    assert result["rotation.saturation_time"][-1] == pytest.approx(0.002, abs=1e-9)
    assert result["rotation.regeneration_time"][-1] == 0.0
    assert result["rotation.peak_tracking_error"][-1] < 1e-4  # measured 5.65e-5 rad
    eager = segment_run(arm2_ssp, 0.01, duration=4.0, stop=5.0,
                        **{"rotation.following_error_window": "1e-12"})
    assert eager["rotation.regeneration_time"][-1] > 0.5
    assert eager["rotation.peak_tracking_error"][-1] > 1e-3  # measured 2.05e-3 rad


# -- sensors and a controller that does not know the plant ---------------------------------
def quintic_run(drive: JointDrive, amplitude: float = math.pi / 2, duration: float = 2.0,
                seconds: float = 3.0, load: float = 2.0) -> np.ndarray:
    """A rest-to-rest quintic from the drive's start against a constant load [N·m]; the
    true joint positions."""
    start = drive.params.k * drive.x[0]
    q = []
    for n in range(round(seconds / 1e-3)):
        t = n * 1e-3
        s = min(t / duration, 1.0)
        moving = s < 1.0
        a = amplitude
        ref = Reference(start + a * s**3 * (10 - 15 * s + 6 * s * s),
                        a * 30 * s**2 * (1 - s) ** 2 / duration if moving else 0.0,
                        a * 60 * s * (1 - s) * (1 - 2 * s) / duration**2 if moving else 0.0,
                        a * 60 * (1 - 6 * s + 6 * s * s) / duration**3 if moving else 0.0, t)
        drive.advance(t, 1e-3, 0.0, ref, load)
        q.append(drive.params.k * drive.x[0])
    return np.array(q)


def sensor_drive(**options: object) -> JointDrive:
    drive = JointDrive(ROTATION, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                       window=1e-3, **options)
    drive.hold_at_rest(2.0)
    return drive


def test_the_encoder_quantum_is_the_tracking_error() -> None:
    """With a 1-mrad encoder the servo can only track to within about half a count
    (measured peak 3.8e-4 rad), where the exact encoder tracks to 1.1e-7 rad."""
    exact = sensor_drive()
    quintic_run(exact)
    coarse = sensor_drive(encoder_resolution=1e-3)
    quintic_run(coarse)
    assert exact.monitor.peak_error < 1.1e-6
    assert 3e-4 < coarse.monitor.peak_error < 1e-3
    theta_m, _ = coarse.measured
    assert theta_m / 1e-3 == pytest.approx(round(theta_m / 1e-3), abs=1e-9)  # a count


def test_current_noise_is_seeded_reproducible_and_of_the_stated_size() -> None:
    runs = [sensor_drive(current_noise=0.05, noise_seed=seed) for seed in (3, 3, 4)]
    residuals = []
    for drive in runs:
        readings = []
        for n in range(2000):
            drive.advance(n * 1e-3, 1e-3, 0.0, Reference(q=0.0, t0=n * 1e-3), 2.0)
            readings.append(drive.measured[1] - drive.sample_current)
        residuals.append(np.array(readings))
    assert runs[0].x == runs[1].x and np.array_equal(residuals[0], residuals[1])
    assert runs[0].x != runs[2].x
    # The readings' error is the noise: zero mean, the stated deviation (2000 draws:
    # the sample deviation within 5 %, measured 0.5 %).
    assert abs(np.mean(residuals[0])) < 4 * 0.05 / math.sqrt(2000)
    assert np.std(residuals[0]) == pytest.approx(0.05, rel=0.05)


def test_perfect_sensors_and_a_model_equal_to_the_plant_change_nothing() -> None:
    plain = sensor_drive()
    same = sensor_drive(controller=ROTATION, encoder_resolution=0.0, current_noise=0.0)
    assert same.model_stepper is same.stepper
    assert np.array_equal(quintic_run(plain), quintic_run(same))


def test_a_controller_that_believes_the_wrong_inertia_still_tracks() -> None:
    """The controller's model has 30 % more inertia and 20 % less resistance than the
    plant: its feedforward is wrong, so the error grows (measured 6.8e-5 rad against
    1.1e-7 rad with the exact model), yet the integral action brings the joint to its
    target at rest (measured 4.4e-16 rad)."""
    model = MotorParameters(P=1.3 * 1.105, Q=0.0, K_M=1.0, K_a=1.0, R=0.8, L=0.1, k=1.0)
    exact, wrong = sensor_drive(), sensor_drive(controller=model)
    assert wrong.model_stepper is not wrong.stepper
    assert wrong.gains != exact.gains  # designed on the model
    quintic_run(exact)
    q = quintic_run(wrong, seconds=4.0)
    assert wrong.monitor.peak_error > 100 * exact.monitor.peak_error
    assert abs(q[-1] - math.pi / 2) < 1e-12


@pytest.mark.integration
def test_the_realistic_set_tracks_to_its_encoders_and_repeats_bit_for_bit(
        arm2_ssp: Path) -> None:
    """Table 1 with `realistic.ssv`: every drive tracks to about half a count of its
    encoder (rotation 4.8e-5 rad, screws 3.8e-6 m per count; measured 2.4e-5 rad and
    2.2-2.8e-6 m), no limit is reached, and a second run is the same to the bit."""
    realistic = Path(__file__).resolve().parents[3] / "ssp/arm2/parameters/realistic.ssv"
    runs = []
    for _ in range(2):
        recorder = Recorder()
        summary = run_ssp(arm2_ssp, RunSettings(parameter_sets=(str(realistic),)),
                           [recorder])
        assert summary.verdict == "passed"
        runs.append(recorder.array())
    assert np.array_equal(runs[0], runs[1])
    count = {"rotation": 2 * math.pi / 2**17, "stretch": 2.5e-3 * 2 * math.pi / 4096}
    for joint in ("rotation", "stretch", "lateral", "vertical"):
        peak = runs[0][f"{joint}.peak_tracking_error"][-1]
        quantum = count.get(joint, count["stretch"])
        assert 0.3 * quantum < peak < 1.0 * quantum, (joint, peak)
        assert runs[0][f"{joint}.saturation_time"][-1] == 0.0


@pytest.mark.integration
def test_the_fmu_passes_its_controller_model_and_sensors_to_the_drive(fmu_dir: Path) -> None:
    """A controller that believes twice the inertia designs other gains: the same move
    tracks differently through the FMU; the plant's own parameters do not change."""
    inputs = np.array([(0.0, 0.0), (0.1, 0.0), (0.1, 0.01), (1.0, 0.01)],
                      dtype=[("time", float), ("q_ref", float)])
    results = [simulate_fmu(str(fmu_dir / "JointMotorRevolute.fmu"), stop_time=1.0,
                            step_size=1e-3, output_interval=1e-3, input=inputs,
                            start_values=values, output=["q", "i"])
               for values in ({}, {"controller_P": 2.21}, {"controller_P": 1.105},
                              {"encoder_resolution": 1e-3})]
    plain, doubled, same, coarse = results
    assert not np.array_equal(plain["q"], doubled["q"])
    assert np.array_equal(plain["q"], same["q"])  # the plant's value given explicitly
    assert not np.array_equal(plain["q"], coarse["q"])


def test_a_noisy_drive_copies_and_pickles_with_its_noise() -> None:
    """An FMU state is a deep copy (or a pickle) of the drive: with a noisy current sensor
    the copy must continue with the same draws, bit for bit."""
    import copy
    import pickle

    drive = sensor_drive(current_noise=0.05, noise_seed=11, encoder_resolution=1e-4)
    for n in range(300):
        drive.advance(n * 1e-3, 1e-3, 0.0, Reference(q=0.2, t0=n * 1e-3), 2.0)
    copies = [copy.deepcopy(drive), pickle.loads(pickle.dumps(drive))]

    def run(d: JointDrive) -> list[list[float]]:
        out = []
        for n in range(300, 600):
            d.advance(n * 1e-3, 1e-3, 0.0, Reference(q=0.2, t0=n * 1e-3), 2.0)
            out.append(list(d.x) + list(d.measured))
        return out

    expected = run(drive)
    for other in copies:
        assert run(other) == expected


# -- known answers the mutation run asked for --------------------------------------------
def test_back_calculation_gain_is_bandwidth_over_the_integral_gain() -> None:
    """λ/KI, also when KI < 1 (a slow, light drive); no integral gain, no tracking."""
    light = MotorParameters(P=1e-4, Q=0.0, K_M=0.5, K_a=0.5, R=1.0, L=1e-3, k=1.0)
    drive = JointDrive(light, mode=1, u_max=24.0, bandwidth=5.0, control_period=1e-3)
    assert 0.0 < drive.gains.k_integral < 1.0
    assert drive.back_gain == 5.0 / drive.gains.k_integral
    idle = JointDrive(light, mode=1, u_max=24.0, bandwidth=0.0, control_period=1e-3)
    assert idle.gains.k_integral == 0.0 and idle.back_gain == 0.0


def test_feedforward_uses_the_torque_constant_of_a_screw_drive() -> None:
    """K_M = 0.5 N·m/A: the feedforward current (P α + Q + τ)/K_M and the jerk term
    L P j/K_M make the servo track a 5-cm quintic in 2 s against a load to 1.1e-7 m
    (measured; a controller that believes K_M = 2 is off by 3.3e-4 m)."""
    drive = JointDrive(STRETCH, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                       window=1e-4)
    drive.hold_at_rest(0.05)
    quintic = quintic_run(drive, amplitude=0.05, duration=2.0, seconds=2.5, load=0.05)
    assert drive.monitor.peak_error < 1.1e-6
    assert abs(quintic[-1] - 0.05) < 1e-12
    assert drive.saturation_time() == 0.0


@pytest.mark.parametrize(("kind", "prefix"), [
    ("voltage", "still saturated at the end (t = 2 s); saturated for 1 s in total"),
    ("regeneration", "still regenerating the reference at the end (t = 2 s); "
                     "regenerating for 1 s in total"),
    ("following", "still beyond the following-error window at the end (t = 2 s); beyond "
                  "it for 1 s in total"),
    ("current", "still current-limited at the end (t = 2 s); limited for 1 s in total"),
    ("overcurrent", "current still beyond I_max at the end (t = 2 s); beyond it for 1 s "
                    "in total"),
    ("thermal", "winding still beyond T_max at the end (t = 2 s); beyond it for 1 s in "
                "total"),
])
def test_each_limit_says_at_the_end_that_it_is_still_reached(kind: str, prefix: str) -> None:
    from fmus.joint_motor.joint_motor_limits import SaturationMonitor

    monitor = SaturationMonitor()
    monitor.update(1.0, True, 0.5, 30.0)
    report = SaturationReport(unit="rad", kind=kind)
    report.feed(monitor.events, 1.0, 24.0)
    assert report.finish(2.0, monitor) == [prefix]


def test_the_hand_back_records_the_leaves_with_the_requested_voltage() -> None:
    """A 0.1-rad step: the governor takes over at the first sample and hands back; the
    regeneration monitor's events carry the error and the voltage the law asked for."""
    drive, _ = step_run(ROTATION, REGENERATION, 0.1, seconds=2.0)
    (enter, t_enter, error, asked), (leave, t_leave, error_left, asked_left) = \
        drive.regeneration.events
    assert (enter, leave) == ("enter", "leave") and t_enter == 0.0
    assert error == 0.1 and asked > 24.0  # the law on the step asked for kilovolts
    assert 0.5 < t_leave < 2.0 and error_left < 1e-3 and abs(asked_left) <= 24.0
    assert not drive.governor.active and drive.governor.active is False


# -- current limit and thermal model ---------------------------------------------------------
def limited_step(i_max: float, u_max: float = 200.0, strategy: int = CLAMPING,
                 window: float = math.inf, seconds: float = 1.0) -> JointDrive:
    drive = JointDrive(ROTATION, mode=1, u_max=u_max, bandwidth=50.0, control_period=1e-3,
                       strategy=strategy, window=window, i_max=i_max)
    drive.hold_at_rest(0.0)
    for n in range(round(seconds / 1e-3)):
        drive.advance(n * 1e-3, 1e-3, 0.0, Reference(q=0.05, t0=n * 1e-3), 0.0)
    return drive


def test_the_current_command_is_limited_and_the_current_does_not_overshoot() -> None:
    """A 50-mrad step asks for far more than 5 A; with the voltage free (200 V) the
    command is held at 5 A and the current approaches it from below (measured peak
    4.99989 A), so |i| never exceeds I_max; the joint still settles."""
    drive = limited_step(5.0, seconds=3.0)
    assert drive.current_limit_time() > 0.05
    assert drive.peak_current <= 5.0 * (1 + 1e-12)
    assert drive.overcurrent_time() == 0.0 and not drive.overcurrent.events
    assert abs(drive.x[0] - 0.05) < 1e-6
    assert [e[0] for e in drive.current_limit.events][:1] == ["enter"]


def test_an_unreached_current_limit_changes_nothing() -> None:
    """The law is its current-loop form: with a limit it never reaches, the drive computes
    what the drive without a limit does, to the bit."""
    free, high = limited_step(math.inf), limited_step(1e6)
    assert high.limits_current and not free.limits_current
    assert free.x == high.x and free.integral == high.integral
    assert high.current_limit_time() == 0.0


def test_the_integrator_is_frozen_while_the_command_is_limited_toward_the_error() -> None:
    drive = JointDrive(ROTATION, mode=1, u_max=200.0, bandwidth=50.0, control_period=1e-3,
                       strategy=CLAMPING, i_max=5.0)
    drive.hold_at_rest(0.0)
    u = drive.control(0.0, Reference(q=0.05), 0.0)
    assert drive.current_limit.saturated and drive.integral == 0.0
    # the current loop's voltage for +5 A at rest: Ki (5 − 0) + R 5
    assert u == pytest.approx(drive.gains.k_current * 5.0 + 1.0 * 5.0, rel=1e-15)


def test_overcurrent_is_flagged_where_the_voltage_cannot_hold_the_current() -> None:
    """Voltage mode has no current limit; a servo whose winding is driven by back-EMF
    beyond I_max (a load spinning the motor, the voltage clipped) flags it."""
    drive = JointDrive(ROTATION, mode=1, u_max=2.0, bandwidth=50.0, control_period=1e-3,
                       strategy=CLAMPING, i_max=1.0)
    drive.hold_at_rest(0.0)
    drive.x[1] = -30.0  # spun backwards: 30 V of back-EMF against a 2-V supply
    for n in range(50):
        drive.advance(n * 1e-3, 1e-3, 0.0, Reference(q=0.0, t0=n * 1e-3), 0.0)
    assert drive.overcurrent_time() > 0.0 and drive.peak_current > 1.0


def thermal_drive(**options: object) -> JointDrive:
    settings = {"r_th": 2.0, "tau_th": 5.0, "t_ambient": 300.0} | options
    drive = JointDrive(ROTATION, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                       window=1e-3, **settings)
    drive.hold_at_rest(4.0)
    return drive


def test_winding_temperature_of_a_constant_current_is_the_closed_form() -> None:
    """Holding a 4-N·m load at rest: i = 4 A, 16 W of copper loss; the winding approaches
    T_a + R i² R_th = 332 K as 1 − e^{−t/τ}: measured within 4.6e-8 K after 10 s of
    10-ms steps (10 000 holds, each taking its heat at its midpoint: (h/τ)²/24 = 1.7e-9
    of it with τ = 5 s)."""
    drive = thermal_drive()
    for n in range(1000):
        drive.advance(n * 0.01, 0.01, 0.0, Reference(q=0.0, t0=n * 0.01), 4.0)
    expected = 300.0 + 16.0 * 2.0 * (1.0 - math.exp(-10.0 / 5.0))
    assert drive.temperature == pytest.approx(expected, abs=4.6e-7)
    assert drive.continuous_current() == math.inf  # no T_max given
    limited = thermal_drive(t_max=350.0)
    assert limited.continuous_current() == pytest.approx(math.sqrt(50.0 / 2.0), rel=1e-15)


def test_the_resistance_follows_the_winding_temperature_and_the_controller_does_not() -> None:
    drive = thermal_drive(alpha_r=3.93e-3, t_max=310.0)
    for n in range(1000):
        drive.advance(n * 0.01, 0.01, 0.0, Reference(q=0.0, t0=n * 0.01), 4.0)
    rise = drive.temperature - 300.0
    assert rise > 20.0
    expected = 1.0 * (1.0 + 3.93e-3 * rise)
    assert drive.params.R == pytest.approx(expected, rel=1.1e-3)  # within one step
    assert drive.resistance_updates > 50
    assert drive.model.R == 1.0  # the controller believes the cold resistance
    # ... and the account stays closed across the updates (measured 2.6e-13 J).
    assert abs(drive.energies()[4]) < 1e-11 * drive.energies()[0]
    # the winding went past T_max = 310 K: the thermal monitor says so
    assert drive.hot.saturated and drive.hot.events[0][0] == "enter"
    # With R constant the same run stays cooler by a few kelvin.
    cold = thermal_drive(t_max=310.0)
    for n in range(1000):
        cold.advance(n * 0.01, 0.01, 0.0, Reference(q=0.0, t0=n * 0.01), 4.0)
    assert cold.params.R == 1.0 and cold.temperature < drive.temperature


@pytest.mark.integration
def test_validate_names_the_drives_whose_motor_makes_energy(
        arm2_ssp: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`orchestrate validate` initializes every FMU and prints what they warned: the
    paper's pair warns in all four drives, the physical set in none."""
    from orchestrator.cli import main

    paper = Path(__file__).resolve().parents[3] / "ssp/arm2/parameters/paper_openloop.ssv"
    assert main(["validate", str(arm2_ssp), "--parameter-set", str(paper)]) == 0
    out = capsys.readouterr().out
    warned = [line for line in out.splitlines() if "is not passive" in line]
    assert len(warned) == 4
    for joint in ("rotation", "stretch", "lateral", "vertical"):
        assert any(f"component '{joint}': the FMU warned at initialization: K_M = 1.0 "
                   "N.m/A exceeds K_a = 0.5 V.s/rad" in line for line in warned), joint
    assert main(["validate", str(arm2_ssp)]) == 0
    assert "warning" not in capsys.readouterr().out


def test_overcurrent_and_thermal_messages() -> None:
    over = SaturationReport(unit="rad", kind="overcurrent", i_max=2.0)
    out = over.feed([("enter", 0.5, 0.01, -2.5), ("leave", 0.75, 0.0, 1.0)], 1.0, 24.0)
    assert out == ["current |i| = 2.5 A at t = 0.5 s is beyond I_max = 2 A (the voltage "
                   "cannot hold it)",
                   "current back within I_max at t = 0.75 s after 0.25 s"]
    hot = SaturationReport(unit="rad", kind="thermal", t_max=398.15)
    out = hot.feed([("enter", 2.0, 399.5, 398.15), ("leave", 3.0, 398.0, 398.15)], 3.5, 24.0)
    assert out == ["winding temperature 399.5 K at t = 2 s is beyond T_max = 398.15 K",
                   "winding temperature back below T_max at t = 3 s after 1 s (398 K)"]


def test_the_reference_extrapolates_with_its_jerk_held() -> None:
    """Without snap and crackle the reference is a cubic in time: its values 0.5 s on."""
    ref = Reference(q=1.0, qd=2.0, qdd=3.0, qddd=4.0, t0=0.25)
    q, qd, qdd, qddd = ref.at(0.75)
    assert q == pytest.approx(1.0 + 0.5 * 2.0 + 0.25 * 3.0 / 2.0 + 0.125 * 4.0 / 6.0,
                              rel=1e-15)
    assert qd == 2.0 + 0.5 * 3.0 + 0.25 * 4.0 / 2.0
    assert qdd == 3.0 + 0.5 * 4.0 and qddd == 4.0


def test_the_virtual_motor_on_its_reference_returns_the_reference_feedforward() -> None:
    """K_M = 0.5 and a jerk: the governor's voltage with the virtual motor exactly on the
    reference is U_ff = R i_ff + K_a ω_r + L P j_r/K_M."""
    from fmus.joint_motor.joint_motor_control import Governor, GovernorDesign

    governor = Governor(GovernorDesign.for_drive(STRETCH, 50.0, 24.0), STRETCH)
    theta_r, omega_r, alpha_r, jerk_r, load = 1.0, 4.0, 20.0, 300.0, 0.01
    i_ff = (STRETCH.P * alpha_r + load) / STRETCH.K_M
    governor.seed([theta_r, omega_r, i_ff])
    expected = (STRETCH.R * i_ff + STRETCH.K_a * omega_r
                + STRETCH.L * STRETCH.P * jerk_r / STRETCH.K_M)
    assert abs(expected) < 0.9 * 24.0
    assert governor.control(theta_r, omega_r, alpha_r, jerk_r, load) == pytest.approx(
        expected, rel=1e-14)


def test_servo_jerk_is_the_mean_slope_of_the_current_since_the_last_sample() -> None:
    drive = drive_of(ROTATION)
    drive.advance(0.0, 0.0015, 0.0, Reference(q=0.001), 0.0)  # mid-period: 0.5 ms after
    elapsed = drive.now - drive.sample_time
    assert elapsed == pytest.approx(5e-4, abs=1e-12)
    slope = (drive.x[2] - drive.sample_current) / elapsed
    assert drive.jerk(0.0) == (ROTATION.K_M * slope - 0.0) / ROTATION.P


def test_regeneration_engages_on_a_current_limited_sample_beyond_the_window() -> None:
    """The voltage is free (200 V) but the current command is limited: beyond the window
    that is infeasible too, and the governor takes over."""
    drive = limited_step(5.0, strategy=REGENERATION, window=1e-3, seconds=0.01)
    assert drive.regeneration_time() > 0.0 and drive.governor.active


def test_the_law_on_the_virtual_motor_is_current_limited_too() -> None:
    """The virtual motor 10 mrad ahead at the limit current: the tracking law's command
    is beyond I_max, so its voltage is the current loop's for +I_max."""
    drive = JointDrive(ROTATION, mode=1, u_max=200.0, bandwidth=50.0, control_period=1e-3,
                       i_max=5.0)
    drive.x = [0.0, 0.5, 3.0]
    drive.governor.x = [0.01, 0.5, 5.0]
    u, e_theta = drive._track_virtual(3.0)
    g = drive.gains
    assert e_theta == 0.01
    assert u == g.k_current * (5.0 - 3.0) + ROTATION.R * 5.0 + ROTATION.K_a * 0.5
    drive.governor.x = [0.0, 0.5, 4.5]  # on the motor: within the limit, the plain law
    u, _ = drive._track_virtual(3.0)
    assert u == 3.0 + g.k_current * 1.5


# -- the strategy study's measures and rule (arm2/studies/saturation_strategies.py) --------
def test_judge_measures_recovery_and_overshoot_after_the_reference_stopped() -> None:
    from arm2.studies.saturation_strategies import judge

    time = np.arange(0.0, 1.0, 0.1) + 0.1  # 0.1 ... 1.0
    # the target 1.0 reached by the reference at 0.3: overshoot to 1.02, then within the
    # 1e-3 window from 0.7 on
    q = np.array([0.2, 0.6, 0.9, 1.02, 1.01, 1.004, 1.0005, 1.0, 1.0, 1.0])
    outcome = judge(time, q, np.ones_like(q), 1.0, 1.0, 0.3, 1e-3, clipped=0.05)
    assert outcome.recovery == pytest.approx(0.4) and outcome.recovered
    assert outcome.overshoot == pytest.approx(0.02) and outcome.clipped == 0.05
    assert outcome.peak_error == pytest.approx(0.8)
    never = judge(time, q + 0.1, np.ones_like(q), 1.0, 1.0, 0.3, 1e-3, clipped=0.0)
    assert never.recovery == math.inf and not never.recovered


def test_the_selection_rule_of_the_strategy_study() -> None:
    from arm2.studies.saturation_strategies import Outcome, acceptable

    def outcome(peak: float = 1e-5, recovery: float = 0.5, overshoot: float = 1e-6,
                recovered: bool = True) -> Outcome:
        return Outcome(peak, 0.0, recovery, overshoot, recovered)

    # transient: within 10 % or 1e-4 rad of the best peak error
    assert acceptable("transient", "rotation", {0: outcome(1e-5), 1: outcome(1.05e-4),
                                                2: outcome(1.2e-4)}) == {0, 1}
    # gross: recovers where any does; recovery and overshoot within 10 % (1 ms, a window)
    gross = {0: outcome(recovery=0.50), 1: outcome(recovery=0.56),
             2: outcome(recovered=False, recovery=math.inf)}
    assert acceptable("gross", "rotation", gross) == {0}
    gross[1] = outcome(recovery=0.5, overshoot=2e-3)  # 2 windows beyond the best
    assert acceptable("gross", "rotation", gross) == {0}
    # nobody recovers: the case decides nothing
    assert acceptable("gross", "stretch", {0: outcome(recovered=False),
                                           1: outcome(recovered=False)}) == {0, 1}


def test_the_motion_time_study_reads_the_drives_running_peaks() -> None:
    from arm2.studies.motion_time import JOINTS, metrics

    found = metrics()
    for joint in JOINTS:
        assert f"peak_U_{joint}=final({joint}.peak_U)" in found


# == The saturation monitor and the governor, known answers =======================================
# JointMotor model, in-process: known answers that the mutation run found unchecked.
#
# ``python -m tools.mutation fmus/joint_motor/joint_motor_model.py --tests ...`` mutates
# the model module in-process; the FMU tests run the FMU's embedded copy, so these
# checks are written against the module directly. Where possible, times and values are
# exactly representable in binary and the answers exact; elsewhere each tolerance is
# stated next to the measured error.


MONITORED_ROTATION = MotorParameters(P=1.105, Q=0.0, K_M=1.0, K_a=0.5, R=1.0, L=0.1, k=1.0)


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


# Found by mutation testing (Governor.control): the motor above has K_M = 1, so the
# load's share of the top speed could be R|load|·K_M as well as R|load|/K_M, and no case
# planned its braking with a current limit against a load.
TORQUEY = MotorParameters(P=1.0, Q=0.0, K_M=2.0, K_a=0.5, R=1.0, L=0.5, k=1.0)


@pytest.mark.parametrize(("budget", "expected"), [
    # (100 - 1·2/2) V / 0.5 V·s/rad = 198 rad/s, below the braking curve
    # sqrt(2·0.5·(2·100 - 2)·1000) = 445
    (100.0, 198.0),
    # 0.2 V left beyond the load's 1 V: 0.4 rad/s, below sqrt(2·0.5·(2.4 - 2)·10) = 2
    (1.2, 0.4),
])
def test_top_speed_leaves_the_load_its_volts(budget: float, expected: float) -> None:
    design = GovernorDesign(lam_p=1.0, lam_w=0.01, lam_i=0.2, budget=budget)
    theta_r = 1000.0 if budget > 10.0 else 10.0
    omega_c = speed_command(TORQUEY, design, [0.0, 0.0, 0.0], theta_r, 0.0, 0.0, 2.0)
    assert omega_c == pytest.approx(expected, rel=8e-15)  # measured <= 8.3e-16


def test_no_top_speed_without_back_emf() -> None:
    """K_a = 0: the budget's volts never run out with speed; ω_c follows the braking
    curve sqrt(2·49·1000)."""
    no_emf = MotorParameters(P=1.0, Q=0.0, K_M=1.0, K_a=0.0, R=1.0, L=0.5, k=1.0)
    omega_c = speed_command(no_emf, DESIGN, [0.0, 0.0, 0.0], 1000.0, 0.0, 0.0, 2.0)
    assert omega_c == pytest.approx(math.sqrt(98000.0), rel=2e-15)  # measured 1.8e-16


@pytest.mark.parametrize("load", [0.5, -0.5])
def test_braking_plans_with_the_current_limit_left_by_the_load(load: float) -> None:
    """I_max = 1 A, K_M = 1 N·m/A, |load| = 0.5 N·m: 0.5 N·m decelerate P = 1 kg·m²,
    planned at half, 0.25 rad/s²; e = 2 rad: ω_c = sqrt(2·0.25·2) = 1 rad/s (the
    budget alone would allow 49.75 rad/s²)."""
    design = GovernorDesign(lam_p=1.0, lam_w=0.01, lam_i=0.2, budget=100.0, i_max=1.0)
    omega_c = speed_command(MOTOR, design, [0.0, 0.0, 0.0], 2.0, 0.0, 0.0, load)
    assert omega_c == pytest.approx(1.0, rel=8e-15)  # measured 8.9e-16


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
    drive = JointDrive(MONITORED_ROTATION, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3)
    drive.hold_at_rest(0.0)
    drive.advance(0.0, 1e-3, 0.0, Reference(q=0.0, t0=0.0), 0.0)
    assert drive.x == [0.0, 0.0, 0.0] and drive.u_applied == 0.0
    drive.advance(1e-3, 1e-3, 0.0, Reference(q=1e-4, t0=1e-3), 0.0)
    # k_theta = 4 λ³ P L / K_M = 4 · 50³ · 1.105 · 0.1 = 55250 V/rad
    assert drive.u_applied == pytest.approx(55250.0 * 1e-4, rel=2e-16)  # measured 0
    assert drive.samples_done == 2


# -- found by mutation testing (JointDrive.control) -----------------------------------
def test_the_governed_law_integrates_the_virtual_motors_error_onto_the_integral() -> None:
    """Under the governor the servo tracks the virtual motor, and its integrator adds
    e_gov·T to what it held (it does not restart from e_gov·T)."""
    drive = drive_of(ROTATION)
    drive.integral = 0.01
    drive.governor.seed([1e-3, 0.0, 0.0])  # the virtual motor 1 mrad ahead
    voltage = drive.control(0.0, Reference(q=1.0), 0.0)  # 1 rad away: no hand-back
    assert drive.governor.active and abs(voltage) <= drive.u_max
    e_gov = drive.governor.x[0] - drive.x[0]  # 0 if the governor restarted at the motor
    assert drive.integral == 0.01 + e_gov * drive.control_period


def test_an_overcurrent_event_carries_the_following_error_of_its_sample() -> None:
    drive = JointDrive(ROTATION, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                       i_max=5.0)
    drive.hold_at_rest(0.0)
    drive.x = [0.0, 0.0, 6.0]  # 6 A through a 5-A limit
    drive.control(0.002, Reference(q=0.25), 0.0)
    assert drive.overcurrent.events[-1] == ("enter", 0.002, 0.25, 6.0)
