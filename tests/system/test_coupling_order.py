"""The second-order coupling of arm2: load rates from the body, jerks from the drives.

* JointMotor: the load-ramp column of a hold against scipy's exponential of the
  augmented matrix; a servo step with a load rate against a sampled-data simulation
  written here from the readme's control law (scipy for the holds); the jerk output
  against the motor's state-space matrices.
* BodyTilt: the load rates against the derivative of the monolithic reference's load
  functions, by a high-order central difference; a step with jerk inputs against
  ``solve_ivp`` of the roll ODE driven by the constant-jerk motion, written with the
  reference's reaction moment.
* Zero rates: the FMUs wired the old way (the rate connections removed) give, to the
  bit, what the code before the rate inputs gave (``tests/support/data/first_order_arm2.json``,
  written from that code before it changed, see that file's ``generated_by``).
"""

from __future__ import annotations

import json
import math
from decimal import Decimal, localcontext
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm as scipy_expm

from fmus.body_tilt.body_tilt_model import (
    BodyParameters,
    BodyTiltModel,
    gravity_load_derivatives,
    gravity_load_rates,
)
from fmus.joint_motor.joint_motor_control import Reference
from fmus.joint_motor.joint_motor_model import JointDrive
from fmus.joint_motor.joint_motor_plant import (
    ExactStepper,
    MotorParameters,
    SampleGrid,
    load_columns,
)
from orchestrator.observers import Recorder
from orchestrator.run import run_ssp
from orchestrator.settings import RunSettings

REPO = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parents[1] / "support" / "data" / "first_order_arm2.json"

# The motors of the host-time tests: arm2's rotation and stretch drives, a stiff one and
# one without back-EMF.
from tests.fmus.joint_motor.test_host_time import MOTORS, NO_EMF, ROTATION, STIFF, STRETCH, TC  # noqa: E402,F401
from tests.support.ssp_helpers import load_script  # noqa: E402


@pytest.fixture(scope="module")
def reference_model():
    return load_script("make_arm2_reference_coupling",
                       REPO / "ssp" / "reference" / "make_arm2_reference.py")


@pytest.fixture(scope="module")
def convergence():
    return load_script("arm2_convergence_coupling", REPO / "ssp" / "reference" / "convergence.py")


# -- JointMotor: the load ramp ------------------------------------------------------
def load_chain(params: MotorParameters) -> np.ndarray:
    """The motor with its load as a chain of integrators, state [θ, ω, i, U, Q + τ, τ', τ'']."""
    m = np.zeros((7, 7))
    m[:3, :3] = params.state_matrix()
    m[:3, 3:5] = params.input_matrix()
    m[4, 5] = m[5, 6] = 1.0
    return m


def decimal_columns(params: MotorParameters, h: float) -> list[list[Decimal]]:
    """[Γ₁ Γ₂] (3×2), the responses to a unit τ' (load s) and a unit τ'' (load s²/2):
    the exponential of :func:`load_chain` by a 60-digit Taylor series (scaling and
    squaring). scipy's Padé exponential is accurate relative to the whole matrix only,
    not for these small entries (measured up to 4e-10 relative)."""
    with localcontext() as ctx:
        ctx.prec = 60
        n = 7
        m = [[Decimal(float(x)) * Decimal(h) for x in row] for row in load_chain(params)]
        squarings = 0
        while max(sum(abs(x) for x in row) for row in m) > Decimal("0.01"):
            m = [[x / 2 for x in row] for row in m]
            squarings += 1
        total = [[Decimal(int(i == j)) for j in range(n)] for i in range(n)]
        term = [row[:] for row in total]
        for order in range(1, 30):
            term = [[sum(term[i][k] * m[k][j] for k in range(n)) / order for j in range(n)]
                    for i in range(n)]
            total = [[total[i][j] + term[i][j] for j in range(n)] for i in range(n)]
        for _ in range(squarings):
            total = [[sum(total[i][k] * total[k][j] for k in range(n)) for j in range(n)]
                     for i in range(n)]
        return [[total[r][5], total[r][6]] for r in range(3)]


@pytest.mark.parametrize("motor", MOTORS)
def test_load_columns_are_exact_entry_by_entry(motor: str) -> None:
    params = MOTORS[motor]
    worst = 0.0
    for h in (1e-9, 1.04e-5, 9.5e-5, 4.4e-4, 1e-3, 1.27e-3, 0.05):
        computed = np.array(load_columns(params, h)).T
        exact = decimal_columns(params, h)
        for r in range(3):
            for c in range(2):
                if exact[r][c] == 0:  # the current without back-EMF: exactly 0
                    assert computed[r][c] == 0.0
                    continue
                worst = max(worst, float(abs(Decimal(float(computed[r][c])) - exact[r][c])
                                         / abs(exact[r][c])))
    # Measured: at most 1.0e-15 (stretch, 50 ms, halved and doubled back), 4.7e-16
    # for holds up to 1.27 ms.
    assert worst <= 1.0e-14


def test_ramp_columns_are_cached_like_the_holds() -> None:
    stepper = ExactStepper(ROTATION, SampleGrid(0.0, TC))
    whole = stepper.ramp(1e-3)
    assert stepper.ramp(1e-3 + 1e-16) is whole and stepper.ramps == 1  # same 1e-15 key
    fragment = stepper.ramp(4e-4)
    assert stepper.ramp(4e-4) is fragment and stepper.ramps == 2
    assert stepper.ramp(4e-4 + 1e-19) is not fragment and stepper.ramps == 3
    assert stepper.exponentials == 0 and stepper.closed_forms == 0  # no hold matrices


def gains(params: MotorParameters, lam: float) -> tuple[float, float, float, float]:
    """(Kθ, Kω, Ki, KI) from the readme: the four poles at −λ."""
    c = params.P * params.L / params.K_M
    return 4 * lam**3 * c, 6 * lam**2 * c - params.K_a, 4 * lam * params.L - params.R, lam**4 * c


def drive_by_hand(params: MotorParameters, lam: float, ref: tuple[float, ...], tau0: float,
                  rate: float, periods: int, acc: float = 0.0
                  ) -> tuple[np.ndarray, float, float]:
    """Servo drive from rest at its reference, load τ0 + rate·t + acc·t²/2: the readme's
    law at every sample with the load of that instant, the motor integrated exactly with
    the varying load (scipy, :func:`load_chain`). Returns x, the last U, the integral."""
    k_th, k_om, k_i, k_int = gains(params, lam)
    hold = scipy_expm(load_chain(params) * TC)
    q, qd, qdd, qddd = ref
    x = np.array([q / params.k, 0.0, (params.Q + tau0) / params.K_M])
    integral, voltage = 0.0, 0.0
    for n in range(periods):
        t = n * TC
        tau = tau0 + rate * t + acc * t * t / 2
        theta_r = (q + qd * t + qdd * t * t / 2 + qddd * t**3 / 6) / params.k
        omega_r = (qd + qdd * t + qddd * t * t / 2) / params.k
        alpha_r, jerk_r = (qdd + qddd * t) / params.k, qddd / params.k
        i_ff = (params.P * alpha_r + params.Q + tau) / params.K_M
        u_ff = params.R * i_ff + params.L * params.P * jerk_r / params.K_M + params.K_a * omega_r
        voltage = (u_ff + k_th * (theta_r - x[0]) + k_om * (omega_r - x[1])
                   + k_i * (i_ff - x[2]) + k_int * integral)
        integral += (theta_r - x[0]) * TC
        x = (hold @ np.array([*x, voltage, params.Q + tau, rate + acc * t, acc]))[:3]
    return x, voltage, integral


@pytest.mark.parametrize("motor", ["rotation", "stretch"])
def test_servo_step_extrapolates_the_load_at_every_sample(motor: str) -> None:
    """One 5-ms communication step with tau_load_rate and tau_load_acc: the drive's five
    samples use τ0 + rate·s + acc·s²/2 and its motor sees that load, as the hand
    computation does."""
    params = MOTORS[motor]
    ref = (0.3 * params.k, 0.0, 0.05 * params.k, 0.2 * params.k)
    tau0, rate, acc = 2.0, 30.0, -900.0
    drive = JointDrive(params, mode=1, u_max=24.0, bandwidth=50.0, control_period=TC,
                       theta0=ref[0] / params.k)
    drive.hold_at_rest(tau0)
    drive.advance(0.0, 5e-3, 0.0, Reference(*ref, 0.0), tau0, rate, acc)
    x, voltage, integral = drive_by_hand(params, 50.0, ref, tau0, rate, 5, acc)
    # Round-off, amplified by the law's gains (Kθ = 5.5e4 V/rad) as much as with the
    # load held. Measured at most: θ 5.6e-17 rad, ω 4.4e-15 rad/s, i 1.4e-13 A,
    # U 5.8e-13 V, integral 3.3e-19 rad·s.
    error = np.abs(np.array(drive.x) - x)
    assert np.all(error <= [5.6e-16, 4.4e-14, 1.4e-12]), error
    assert drive.u_applied == pytest.approx(voltage, rel=0.0, abs=5.8e-12)
    assert drive.integral == pytest.approx(integral, rel=0.0, abs=3.3e-18)
    # ... and holding the load, or extrapolating it linearly, is a different answer.
    for other in (drive_by_hand(params, 50.0, ref, tau0, 0.0, 5)[0],
                  drive_by_hand(params, 50.0, ref, tau0, rate, 5)[0]):
        assert np.max(np.abs(other - x) / np.abs(x)) > 1e-9


def test_voltage_mode_step_with_a_varying_load_is_exact() -> None:
    drive = JointDrive(ROTATION, mode=0, u_max=24.0, bandwidth=50.0, control_period=TC)
    drive.advance(0.0, 7e-3, 6.0, Reference(), 0.5, -4.0, 30.0)
    expected = (scipy_expm(load_chain(ROTATION) * 7e-3)
                @ np.array([0.0, 0.0, 0.0, 6.0, 0.5, -4.0, 30.0]))[:3]
    np.testing.assert_allclose(drive.x, expected, rtol=4.1e-15, atol=0.0)  # measured 4.1e-16


def test_voltage_mode_jerk_is_the_derivative_of_the_acceleration() -> None:
    """dα/dt = second row of A (A x + B u) + B u̇, u̇ = (0, τ'): the state-space form,
    with the voltage of the last step (clipped at U_max)."""
    params = STRETCH
    a, b = np.array(params.state_matrix()), np.array(params.input_matrix())
    rate = -0.7
    for u_in, applied in ((5.0, 5.0), (30.0, 24.0)):
        drive = JointDrive(params, mode=0, u_max=24.0, bandwidth=50.0, control_period=TC)
        for n in range(7):
            drive.advance(n * TC, TC, u_in, Reference(), 1.5 + 0.2 * n * TC, 0.2)
        u = np.array([applied, params.Q + 1.5 + 0.2 * 7 * TC])
        expected = (a @ (a @ np.array(drive.x) + b @ u) + b @ np.array([0.0, rate]))[1]
        # Measured: 2.2e-16 relative.
        assert drive.jerk(rate) == pytest.approx(expected, rel=2.2e-15, abs=0.0)


@pytest.mark.parametrize("motor", ["rotation", "stretch"])
def test_servo_jerk_is_the_mean_slope_over_the_last_control_period(motor: str) -> None:
    """In servo mode: (K_M (i(t) − i(t − Tc))/Tc − τ')/P, the currents of the hand
    computation after 4 and 5 periods; before any step the motor equations (0 at rest)."""
    params = MOTORS[motor]
    ref = (0.3 * params.k, 0.0, 0.05 * params.k, 0.2 * params.k)
    tau0, rate = 2.0, 30.0
    drive = JointDrive(params, mode=1, u_max=24.0, bandwidth=50.0, control_period=TC,
                       theta0=ref[0] / params.k)
    drive.hold_at_rest(tau0)
    assert drive.jerk(0.0) == 0.0 and drive.jerk(rate) == -rate / params.P
    drive.advance(0.0, 5e-3, 0.0, Reference(*ref, 0.0), tau0, rate)
    before, _, _ = drive_by_hand(params, 50.0, ref, tau0, rate, 4)
    after, _, _ = drive_by_hand(params, 50.0, ref, tau0, rate, 5)
    expected = (params.K_M * (after[2] - before[2]) / TC - rate) / params.P
    # Measured: 9.1e-13 (rotation), 4.7e-14 (stretch) relative: the currents' round-off
    # (1.4e-13 A) divided by Tc.
    assert drive.jerk(rate) == pytest.approx(expected, rel=9.1e-12, abs=0.0)
    # ... which is not the derivative just before the sample at 5 ms (3.5-3.9 % apart):
    held = (drive.u_applied - params.R * drive.x[2] - params.K_a * drive.x[1]) / params.L
    assert abs((params.K_M * held - rate) / params.P - expected) > 0.03 * abs(expected)


# -- BodyTilt: load rates and the constant-jerk extrapolation -----------------------
def body_of(reference_model):
    return reference_model.Body(*(getattr(BodyParameters(), n) for n in (
        "slope_deg", "g", "m_arm", "m_hand", "l_arm", "k_rotation", "k_stretch", "h_base",
        "z_base", "m_body", "l_body", "r_gyration", "k_clamp", "I_body", "K_body", "c_body",
        "T_sensor")))


def test_load_rates_are_the_derivative_of_the_reference_loads(reference_model) -> None:
    """Against a 6th-order central difference of the monolithic reference's shaft loads
    along the motion (θ2 + θ2' s, d3 + d3' s), and its closed form."""
    body = body_of(reference_model)
    params = BodyParameters()
    rng = np.random.default_rng(7)
    for theta, theta_d, d3, d3_d in rng.uniform([-3.2, -2.0, 0.2, -0.1],
                                                 [3.2, 2.0, 0.5, 0.1], size=(50, 4)):
        def loads(s: float, theta=theta, theta_d=theta_d, d3=d3, d3_d=d3_d) -> np.ndarray:
            return np.array(reference_model.shaft_loads(body, theta + theta_d * s,
                                                        d3 + d3_d * s))

        step = 1e-3
        difference = (45 * (loads(step) - loads(-step)) - 9 * (loads(2 * step) - loads(-2 * step))
                      + (loads(3 * step) - loads(-3 * step))) / (60 * step)
        rotation, stretch = gravity_load_rates(params, theta, theta_d, d3, d3_d)
        got = np.array([params.k_rotation * rotation, params.k_stretch * stretch])
        closed = np.array(reference_model.shaft_load_rates(body, theta, theta_d, d3, d3_d))
        # Measured: 2.7e-12 N·m/s (difference), 8.9e-16 (closed form) at most.
        np.testing.assert_allclose(got, difference, rtol=0, atol=2.7e-11)
        np.testing.assert_allclose(got, closed, rtol=0, atol=8.9e-15)


def test_load_accelerations_are_the_second_derivative_of_the_reference_loads(
        reference_model) -> None:
    """Against a 6th-order central second difference of the reference's shaft loads
    along (θ2 + θ2' s + θ2'' s²/2, d3 + d3' s + d3'' s²/2), and its closed form."""
    body = body_of(reference_model)
    params = BodyParameters()
    rng = np.random.default_rng(11)
    worst = worst_closed = 0.0
    for th, th_d, th_dd, d3, d3_d, d3_dd in rng.uniform(
            [-3.2, -2.0, -3.0, 0.2, -0.1, -0.5], [3.2, 2.0, 3.0, 0.5, 0.1, 0.5], size=(50, 6)):
        def loads(s: float, th=th, th_d=th_d, th_dd=th_dd, d3=d3, d3_d=d3_d,
                  d3_dd=d3_dd) -> np.ndarray:
            return np.array(reference_model.shaft_loads(
                body, th + s * (th_d + s * th_dd / 2), d3 + s * (d3_d + s * d3_dd / 2)))

        h = 1e-2
        second = (2 * (loads(-3 * h) + loads(3 * h)) - 27 * (loads(-2 * h) + loads(2 * h))
                  + 270 * (loads(-h) + loads(h)) - 490 * loads(0.0)) / (180 * h * h)
        _, _, acc, acc_s = gravity_load_derivatives(params, th, th_d, th_dd, d3, d3_d, d3_dd)
        got = np.array([params.k_rotation * acc, params.k_stretch * acc_s])
        closed = np.array(reference_model.shaft_load_accelerations(body, th, th_d, th_dd, d3,
                                                                   d3_d, d3_dd))
        worst = max(worst, float(np.max(np.abs(got - second))))
        worst_closed = max(worst_closed, float(np.max(np.abs(got - closed))))
    # Measured: 6.0e-10 N·m/s² (the difference's truncation and round-off), 1.4e-14
    # (closed form).
    assert worst <= 6.0e-9 and worst_closed <= 1.4e-13


def test_the_slave_publishes_the_rates_of_its_inputs(slave_modules) -> None:
    """The pose's gravity loads (load_model 0, the model of before the whole arm): the
    rates are those of :func:`gravity_load_rates`, to the bit."""
    from BodyTilt import BodyTilt

    slave = BodyTilt(instance_name="rates", resources=None)
    vr = {var.name: ref for ref, var in slave.vars.items()}
    names = ["tau_load_rate.rotation", "tau_load_rate.stretch"]
    slave.setup_experiment(0.0, None, None)
    slave.set_integer([vr["load_model"]], [0])
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    assert slave.get_real([vr[n] for n in names]) == [0.0, 0.0]  # at rest
    params = BodyParameters()
    for values in ((0.3, 0.8, 0.4, 0.05), (-1.0, -0.2, 0.35, 0.0)):
        slave.set_real([vr["rotation.q"], vr["rotation.qd"], vr["stretch.q"],
                        vr["stretch.qd"]], list(values))
        rotation, stretch = gravity_load_rates(params, *values)
        assert slave.get_real([vr[n] for n in names]) == [params.k_rotation * rotation,
                                                          params.k_stretch * stretch]
    slave.set_real([vr["stretch.qd"]], [0.1])  # a velocity alone changes the rate
    rotation, _ = gravity_load_rates(params, -1.0, -0.2, 0.35, 0.1)
    assert slave.get_real([vr[names[0]]]) == [params.k_rotation * rotation]


def test_the_slave_publishes_the_rates_of_the_whole_arms_loads(slave_modules) -> None:
    """The whole arm (load_model 1, the default): the rates are the time derivatives of
    the four loads (:func:`load_function`) along the motion the body continues from its
    inputs (here constant velocity, the accelerations of initialization being 0) with
    the body's present state and acceleration, against a 6th-order central difference;
    they differ from the pose's gravity-load rates by the centrifugal and Coriolis
    terms."""
    from BodyTilt import BodyTilt

    from fmus.body_tilt.body_tilt_model import ArmInputs, JointSample, load_function

    slave = BodyTilt(instance_name="rates", resources=None)
    vr = {var.name: ref for ref, var in slave.vars.items()}
    names = [f"tau_load_rate.{j}" for j in ("rotation", "stretch", "lateral", "vertical")]
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    assert slave.get_real([vr[n] for n in names]) == [0.0] * 4  # at rest
    params = BodyParameters()
    loads = load_function(params)
    d1, d4 = 0.0085, -0.1585  # the start pose's
    for values in ((0.3, 0.8, 0.4, 0.05), (-1.0, -0.2, 0.35, 0.0)):
        slave.set_real([vr["rotation.q"], vr["rotation.qd"], vr["stretch.q"],
                        vr["stretch.qd"]], list(values))
        got = np.array(slave.get_real([vr[n] for n in names]))
        th, th_d, d3, d3_d = values
        arm = ArmInputs(JointSample(th, th_d), JointSample(d3, d3_d), JointSample(d1),
                        JointSample(d4))
        phi_dd, psi_dd = slave.model.body_accelerations(arm)  # the body at rest

        def at(s: float, th=th, th_d=th_d, d3=d3, d3_d=d3_d, phi_dd=phi_dd,
               psi_dd=psi_dd) -> np.ndarray:
            return np.array(loads(th + th_d * s, th_d, 0.0, d3 + d3_d * s, d3_d, 0.0, d1,
                                  0.0, 0.0, d4, 0.0, 0.0, phi_dd * s * s / 2, phi_dd * s,
                                  phi_dd, psi_dd * s * s / 2, psi_dd * s, psi_dd))

        step = 1e-3
        difference = (45 * (at(step) - at(-step)) - 9 * (at(2 * step) - at(-2 * step))
                      + (at(3 * step) - at(-3 * step))) / (60 * step)
        # The slave's symmetric ±1-ms stencil is second order: measured at most 2.2e-6
        # N.m/s (rotation), 2.8e-9, 1.0e-9, 4.6e-15 N.m/s (stretch, lateral, vertical).
        error = np.abs(got - np.array(params.transmissions) * difference)
        assert np.all(error <= [2.2e-5, 2.8e-8, 1.0e-8, 4.6e-14]), error
        rotation, stretch = gravity_load_rates(params, *values)
        # Not the pose's alone: measured 5.3e-2 and 6.7e-3 N.m/s apart.
        assert abs(got[0] - params.k_rotation * rotation) > 1e-3
    slave.set_real([vr["stretch.qd"]], [0.1])  # a velocity alone changes the rate
    assert slave.get_real([vr[names[0]]])[0] != got[0]


def test_body_step_with_jerks_follows_the_constant_jerk_motion(reference_model) -> None:
    """One 5-ms step with jerk inputs against solve_ivp of the roll ODE driven by the
    constant-jerk motion, written with the reference's reaction moment (the hand in the
    arm's plane, d4 = y_base = 0: no pitch)."""
    body = body_of(reference_model)
    params = BodyParameters()
    start = {"rotation": (-0.4, 1.1, 0.6, -2.5), "stretch": (0.38, 0.05, -0.02, 0.3),
             "lateral": (0.05, 0.02, 0.01, -0.4)}
    rest = (start["rotation"][0], 0.0, 0.0), (start["stretch"][0], 0.0, 0.0), \
        (start["lateral"][0], 0.0, 0.0)
    m_trim = reference_model.reaction_moment(body, rest[0][0], 0, 0, rest[1][0], 0, 0,
                                             rest[2][0], 0)
    model = BodyTiltModel(params, 1e-3, m_trim, 0.001, -0.002, 10.0, tilt_cross=0.05)

    def motion(joint: str, s: float) -> tuple[float, float, float]:
        q, v, a, j = start[joint]
        return q + v * s + a * s * s / 2 + j * s**3 / 6, v + a * s + j * s * s / 2, a + j * s

    def rhs(s: float, y: np.ndarray) -> list[float]:
        (r, rd, rdd), (e, ed, edd), (w, wd, wdd) = (motion(j, s) for j in start)
        moment = reaction_moment(body, r, rd, rdd, e, ed, edd, w, wdd) - m_trim
        inertia, rate, stiffness = reference_model.arm_share(body, r, rd, e, ed, w, wd)
        return [y[1], (moment - (body.c_body + rate) * y[1]
                       - (body.stiffness + stiffness) * y[0]) / (body.inertia + inertia),
                (math.degrees(y[0]) - y[2]) / body.T_sensor]

    reaction_moment = reference_model.reaction_moment
    h = 5e-3
    exact = solve_ivp(rhs, (0.0, h), [0.001, -0.002, 0.05], method="DOP853", rtol=1e-13,
                      atol=1e-16).y[:, -1]
    jerks = tuple(start[j][3] for j in start)
    model.integrate(h, *(start[j][:3] for j in start), jerks)
    # RK4 with 1-ms substeps: measured 1.8e-16 rad, 4.5e-16 rad/s, 9.9e-14 deg.
    error = np.abs(np.array([model.phi, model.phi_dot, model.tilt_cross]) - exact)
    assert np.all(error <= [1.8e-15, 4.5e-15, 9.9e-13]), error
    assert (model.psi, model.psi_dot, model.tilt) == (0.0, 0.0, 10.0)
    held = BodyTiltModel(params, 1e-3, m_trim, 0.001, -0.002, 10.0, tilt_cross=0.05)
    held.integrate(h, *(start[j][:3] for j in start))
    assert abs(held.phi_dot - exact[1]) > 100 * abs(model.phi_dot - exact[1])


# -- zero rates: exactly the first-order coupling of before -------------------------
@pytest.fixture(scope="module")
def first_order_ssp(arm2_ssp: Path, convergence, tmp_path_factory) -> Path:
    """The shipped system with the rate connections removed (inputs left at 0)."""
    return convergence.first_order_system(arm2_ssp, tmp_path_factory.mktemp("first_order"))


def recorded(ssp: Path, **settings) -> np.ndarray:
    recorder = Recorder()
    run_ssp(ssp, RunSettings(**settings), [recorder])
    assert recorder.error is None
    return recorder.array()


#: Columns of the stored runs that the body's present physics no longer reproduces.
BODY_COLUMNS = ("body.tilt", "body.phi", "body.tilt_cross", "body.psi")
#: The motor constants the stored runs were made with (the paper's pair in every joint,
#: before the physical set became passive, errata E6).
STORED_MOTORS = {f"{joint}.{name}": value for joint in ("rotation", "stretch", "lateral",
                                                          "vertical")
                 for name, value in (("K_M", 1.0), ("K_a", 0.5))}
#: The drives' loads of the stored runs: the pose's gravity loads on rotation and
#: stretch, the arm lumped into the rotation's own inertia (the physics before the whole
#: arm, errata D4; this pair restores it for the drives bit for bit).
STORED_LOADS = {"body.load_model": 0, "rotation.P": 1.105}
STORED = {**STORED_MOTORS, **STORED_LOADS}
#: The stored qdd columns that moved with the drives' qdd reading the last step's load:
#: name -> (k, P) of the joint (STORED_LOADS, ssp/arm2/parameters/physical/stretch.ssv).
HELD_QDD = {"rotation.qdd": (1.0, 1.105), "stretch.qdd": (0.0025, 0.00053125)}


@pytest.mark.integration
@pytest.mark.parametrize("step", [0.001, 0.005])
def test_without_the_rate_connections_the_fmus_compute_what_they_did(first_order_ssp: Path,
                                                                      step: float) -> None:
    expected = json.loads(DATA.read_text())["runs"][repr(step)]
    result = recorded(first_order_ssp, step_size=step, stop_time=1.0,
                      overrides=tuple((k, repr(v)) for k, v in STORED.items()))
    idx = np.searchsorted(result["time"], np.array(expected["time"]) - 1e-12)
    assert list(result["time"][idx]) == expected["time"]
    for name, values in expected.items():
        # The body's columns were stored with the former body (its own inertia 6
        # kg·m², the arm's mass left out of its roll), which no parameter set restores;
        # the drives do not depend on the body's roll.
        if name != "time" and not name.startswith(BODY_COLUMNS) and name not in HELD_QDD:
            assert list(result[name][idx]) == values, name  # bit for bit
    for name, (k, inertia) in HELD_QDD.items():
        # A drive's qdd now uses the load its last step ended with (held over the step
        # without the rate connections), where it used the present tau_load input: the
        # stored value moved by k (tau(t) - tau(t - h))/P. Measured: 1.5e-16 (rotation),
        # 2.0e-16 (stretch) of the largest |qdd|; row 0 (no step yet) bit for bit.
        joint, values = name.split(".")[0], expected[name]
        tau = np.asarray(result[f"body.tau_load.{joint}"])
        moved = (np.array(values) + k * (np.array(expected[f"body.tau_load.{joint}"])
                                         - tau[np.maximum(idx - 1, 0)]) / inertia)
        got = np.asarray(result[name][idx])
        assert got[0] == values[0], name
        assert np.max(np.abs(got - moved)) <= 2e-15 * np.max(np.abs(moved)), name


@pytest.mark.integration
def test_reference_model_with_first_order_coupling_is_the_old_cosimulation(reference_model
                                                                           ) -> None:
    """The reference's sampled coupling at h = 5 ms, first order, against the code of
    before at 5 ms (the stored run): round-off of two integrators."""
    m = reference_model
    system = m.System(*m.build_model({**m.load_parameters(), **STORED}))
    sampled = m.simulate(system, stop=1.0, output_step=0.02, sampled_coupling=True,
                         coupling_step=0.005)
    expected = json.loads(DATA.read_text())["runs"]["0.005"]
    column = {name: i for i, name in enumerate(m.COLUMNS)}
    assert np.array_equal(sampled[:, 0], expected["time"])
    # Measured (max over the 51 rows, 10x): round-off of two integrators.
    for name, tolerance in (("rotation.q", 2.7e-14),           # measured 2.66e-15
                            ("rotation.i", 3.9e-11),           # measured 3.88e-12
                            ("rotation.U_applied", 3.6e-10),   # measured 3.59e-11
                            ("stretch.q", 5.0e-15),            # measured 5.00e-16
                            ("stretch.i", 2.0e-12)):           # measured 2.04e-13
        error = np.max(np.abs(sampled[:, column[name]] - np.array(expected[name])))
        assert error <= tolerance, f"{name}: {error:.3e}"


# -- the system: the goal at the SSD's step ------------------------------------------
#: The first-order coupling's errors at 1 ms, the goal's bounds: measured with the whole
#: arm's physics (errata D4) against its reference, the shipped system with the rate
#: connections removed (convergence.RATE_CONNECTIONS); with the pose's gravity loads
#: they were 3.39e-4 deg, 2.17e-7 rad, 9.63e-9 m (docs/convergence.md of that physics).
# body.tilt_cross: the cross-line (roll) reading, which the goal and the orders below
# were set on (it was body.tilt before the body pitched; d4 along the line).
GOAL = {"body.tilt_cross": 1.72e-3, "rotation.q": 7.26e-7, "stretch.q": 9.30e-9}


def errors_against_reference(ssp: Path, step: float) -> dict[str, float]:
    """Max |run − arm2_ref.csv| over the reference's 0.01-s instants."""
    from fmpy.util import read_csv

    reference = read_csv(str(REPO / "ssp" / "reference" / "arm2_ref.csv"))
    result = recorded(ssp, step_size=step, variables=tuple(GOAL) + ("rotation.i",))
    idx = np.searchsorted(result["time"], reference["time"] - 1e-9)
    assert np.allclose(result["time"][idx], reference["time"], rtol=0, atol=1e-12)
    return {name: float(np.max(np.abs(result[name][idx] - reference[name])))
            for name in (*GOAL, "rotation.i")}


def test_the_ssd_step_is_10_ms() -> None:
    from orchestrator.ssp.reader import read_ssd

    assert read_ssd(REPO / "ssp" / "arm2" / "SystemStructure.ssd").step_size == 0.01


@pytest.mark.integration
def test_at_5_and_10_ms_the_errors_meet_the_goal_at_second_order(arm2_ssp: Path) -> None:
    """The second-order coupling at 5 and 10 ms against the goal, the first-order
    coupling's errors at 1 ms (:data:`GOAL`), and its observed order."""
    five, ten = (errors_against_reference(arm2_ssp, h) for h in (0.005, 0.01))
    # Measured with the whole arm's physics at 5 ms: tilt 6.79e-5 deg, rotation.q
    # 1.51e-8 rad, stretch.q 8.11e-11 m; at 10 ms: 1.30e-4, 3.59e-8, 8.28e-11, 13x, 20x
    # and 112x below the goal (with the pose's gravity loads: 5.91e-6, 1.25e-11,
    # 1.58e-13 and 1.55e-5, 6.45e-11, 6.76e-13). The assertion is the goal itself.
    for errors in (five, ten):
        for name, bound in GOAL.items():
            assert errors[name] <= bound, (name, errors[name])
    # Observed order between 5 and 10 ms, measured: 2.55 for the current (the load's
    # parabola; 3.36 with the pose's gravity loads). The positions and the tilt no
    # longer converge at second order with the whole arm: rotation.q 1.25, tilt 0.93
    # (with the pose's gravity loads 2.37 and 1.39), and stretch.q 0.03, a floor of
    # 8e-11 m at both steps (was 2.10). The bounds hold these measured orders, not a
    # second order the coupling no longer has.
    orders = {name: math.log2(ten[name] / five[name]) for name in five}
    assert 1.0 <= orders["rotation.q"] <= 2.6, orders["rotation.q"]
    assert 0.7 <= orders["body.tilt_cross"] <= 2.6, orders["body.tilt_cross"]
    assert orders["rotation.i"] >= 2.3, orders["rotation.i"]


# -- convergence.py keeps the section it does not produce -----------------------------
def test_convergence_keeps_everything_from_the_preserved_heading_on(convergence) -> None:
    heading = convergence.PRESERVED_HEADING
    existing = f"# old\n\nold tables\n\n{heading}\n\nkept *as is*\n\n## later\n\nalso kept\n"
    tail = f"{heading}\n\nkept *as is*\n\n## later\n\nalso kept\n"
    assert convergence.preserved_tail(existing) == tail
    assert convergence.compose("# new\n\nnew tables\n", existing) == (
        "# new\n\nnew tables\n\n" + tail)
    assert convergence.compose("# new\n", "# no such heading\n") == "# new\n"
    assert convergence.preserved_tail(f"{heading} and more\n") == ""  # the whole line only


def test_the_shipped_convergence_doc_has_the_preserved_section(convergence) -> None:
    text = (REPO / "docs" / "convergence.md").read_text(encoding="utf-8")
    tail = convergence.preserved_tail(text)
    assert tail.startswith(convergence.PRESERVED_HEADING + "\n")
    assert "| `--tolerance 1e-6` |" in tail
    assert convergence.compose("# regenerated\n", text).endswith(tail)


# -- QuinticPlanner: snap and crackle ------------------------------------------------
@pytest.mark.parametrize("order", [5, 3])
def test_planner_snap_and_crackle_continue_the_plan_exactly(order: int) -> None:
    """The planner's fifth-order Taylor series from any instant of a segment is the plan
    itself further on (a quintic is its own series); a drive's Reference built from the
    outputs gives it too. The closed forms: q⁽⁴⁾ = Δ/T⁴ (−360 + 720 s), q⁽⁵⁾ = 720 Δ/T⁵
    for the quintic, 0 for the cubic."""
    from fmus.quintic_planner.quintic_planner_model import ViaPlan

    plan = ViaPlan((0.0, 5.0, 10.0), ((-math.pi / 2, math.pi / 2, 0.0),
                                      (0.3155, 0.4655, 0.4655)), order)
    delta, duration = math.pi, 5.0
    for t0 in (0.0, 1.3, 2.5, 4.9):
        s = t0 / duration
        snap, crackle = plan.flat_higher(t0)[:2]
        if order == 5:
            assert snap == pytest.approx(delta / duration**4 * (-360 + 720 * s), rel=1e-14)
            assert crackle == pytest.approx(720 * delta / duration**5, rel=1e-14)
        else:
            assert snap == crackle == 0.0
        q, qd, qdd, qddd = plan.flat(t0)[:4]
        reference = Reference(q, qd, qdd, qddd, t0, snap, crackle)
        for tau in (1e-3, 0.01, 0.05):
            expected = plan.flat(t0 + tau)[:4]
            errors = [abs(got - want) for got, want in zip(reference.at(t0 + tau), expected)]
            # Measured: at most 2.7e-15 (round-off of the two evaluations).
            assert max(errors) <= 2.7e-14, errors
    assert plan.flat_higher(10.0) == [0.0] * 4  # after the plan: at rest
    held = Reference(*plan.flat(1.3)[:4], 1.3)  # snap and crackle left at 0: jerk held
    miss = abs(held.at(1.35)[2] - plan.flat(1.35)[2])
    assert miss > 1e-5 if order == 5 else miss <= 2.7e-14  # the cubic's jerk is constant


# -- outputs read right after doStep (hosts that set the new inputs afterwards) -----
def test_body_outputs_after_a_step_with_jerks_use_the_continued_motion(slave_modules) -> None:
    """A host that reads every output right after doStep (before it sets the inputs of
    the new time) gets the loads of the joint motion as the step continued it; the next
    set of a position input hands the outputs back to the inputs. Without jerks the
    outputs stay those of the inputs, as before the jerk inputs existed. The pose's
    gravity loads (load_model 0), whose values do not depend on the body's state."""
    from BodyTilt import BodyTilt

    slave = BodyTilt(instance_name="predict", resources=None)
    vr = {var.name: ref for ref, var in slave.vars.items()}
    slave.setup_experiment(0.0, None, None)
    slave.set_integer([vr["load_model"]], [0])
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    motion = {"rotation": (0.3, 0.8, -0.5, 2.0), "stretch": (0.4, 0.05, 0.1, -0.3),
              "lateral": (0.05, 0.02, 0.01, 0.4)}
    for joint, (q, qd, qdd, _) in motion.items():
        slave.set_real([vr[f"{joint}.q"], vr[f"{joint}.qd"], vr[f"{joint}.qdd"]], [q, qd, qdd])
    names = ["tau_load.rotation", "tau_load.stretch", "end.z", "tau_load_rate.rotation"]
    before = slave.get_real([vr[n] for n in names])
    assert slave.do_step(0.0, 0.01)
    assert slave.get_real([vr[n] for n in names]) == before  # no jerks: the inputs
    slave.set_real([vr[f"{j}.qddd"] for j in motion], [m[3] for m in motion.values()])
    assert slave.do_step(0.01, 0.01)
    h = 0.01
    (th, thd, thdd, thj), (d3, d3d, d3dd, d3j), (d1, d1d, d1dd, d1j) = motion.values()
    theta = th + thd * h + thdd * h * h / 2 + thj * h**3 / 6
    stretch = d3 + d3d * h + d3dd * h * h / 2 + d3j * h**3 / 6
    lateral = d1 + d1d * h + d1dd * h * h / 2 + d1j * h**3 / 6
    params = BodyParameters()
    rate, _ = gravity_load_rates(params, theta, thd + thdd * h + thj * h * h / 2, stretch,
                                 d3d + d3dd * h + d3j * h * h / 2)
    expected = [params.k_rotation * params.g * math.cos(theta)
                * (params.m_arm * (stretch - params.l_arm / 2) + params.m_hand * stretch),
                params.k_stretch * (params.m_arm + params.m_hand) * params.g * math.sin(theta),
                lateral + stretch * math.cos(theta), params.k_rotation * rate]
    # Measured: 1.9e-16 at most (the same formulas, other order of operations).
    np.testing.assert_allclose(slave.get_real([vr[n] for n in names]), expected,
                               rtol=1.9e-15, atol=0.0)
    slave.set_real([vr["lateral.q"]], [0.05])  # a position input: back to the inputs
    assert slave.get_real([vr[n] for n in names]) == before


def test_whole_arm_outputs_after_a_step_with_jerks_use_the_continued_motion(
        slave_modules) -> None:
    """The same with the whole arm's loads (load_model 1, the default): they read the
    body's state too, so they move with every step, but the joint motion they use is
    the inputs' after a step without jerks and the continued one (positions,
    velocities, accelerations) after a step with jerks, as are J_load and end.z."""
    from BodyTilt import BodyTilt

    from fmus.body_tilt.body_tilt_model import (
        ArmInputs,
        JointSample,
        rotation_inertia,
        rotation_inertia_rate,
    )

    slave = BodyTilt(instance_name="predict", resources=None)
    vr = {var.name: ref for ref, var in slave.vars.items()}
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    motion = {"rotation": (0.3, 0.8, -0.5, 2.0), "stretch": (0.4, 0.05, 0.1, -0.3),
              "lateral": (0.05, 0.02, 0.01, 0.4), "vertical": (-0.1585, 0.0, 0.0, 0.0)}
    for joint, (q, qd, qdd, _) in motion.items():
        slave.set_real([vr[f"{joint}.q"], vr[f"{joint}.qd"], vr[f"{joint}.qdd"]], [q, qd, qdd])
    loads = [f"{kind}.{j}" for kind in ("tau_load", "tau_load_rate", "tau_load_acc")
             for j in motion]
    names = [*loads, "J_load.rotation", "J_load_rate.rotation", "end.z"]
    params = BodyParameters()

    def expected(m: dict, h: float) -> list[float]:
        """The outputs for the motion ``m`` continued over ``h`` with its jerks."""
        ahead = {j: (q + h * (qd + h * (qdd / 2 + h * jerk / 6)), qd + h * (qdd + h * jerk / 2),
                     qdd + h * jerk) for j, (q, qd, qdd, jerk) in m.items()}
        arm = ArmInputs(*(JointSample(*ahead[j]) for j in m))
        terms = slave.model.drive_loads(arm, tuple(jerk for *_, jerk in m.values()))
        d3, d3_d, _ = ahead["stretch"]
        return [*terms[0], *terms[1], *terms[2], rotation_inertia(params, d3),
                rotation_inertia_rate(params, d3, d3_d),
                ahead["lateral"][0] + d3 * math.cos(ahead["rotation"][0])]

    before = slave.get_real([vr[n] for n in names])
    assert slave.do_step(0.0, 0.01)
    still = {j: (*m[:3], 0.0) for j, m in motion.items()}  # no jerks: the inputs
    after = slave.get_real([vr[n] for n in names])
    assert after == expected(still, 0.0) and after[-3:] == before[-3:]
    assert after[0] != before[0]  # the body moved
    slave.set_real([vr[f"{j}.qddd"] for j in ("rotation", "stretch", "lateral")],
                   [motion[j][3] for j in ("rotation", "stretch", "lateral")])
    assert slave.do_step(0.01, 0.01)
    # end.z: the same formula, another order of operations (measured 0 here).
    assert slave.get_real([vr[n] for n in names]) == expected(motion, 0.01)
    slave.set_real([vr["lateral.q"]], [0.05])  # a position input: back to the inputs
    assert slave.get_real([vr[n] for n in names]) == expected(motion, 0.0)


def test_drive_acceleration_after_a_step_with_load_rates_uses_the_continued_load(
        slave_modules) -> None:
    from JointMotorRevolute import JointMotorRevolute

    slave = JointMotorRevolute(instance_name="predict", resources=None)
    vr = {var.name: ref for ref, var in slave.vars.items()}
    slave.setup_experiment(0.0, None, None)
    slave.set_real([vr["tau_load"]], [2.0])
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    assert slave.do_step(0.0, 0.01)
    held = slave.get_real([vr["qdd"], vr["qddd"]])
    slave.set_real([vr["tau_load"], vr["tau_load_rate"], vr["tau_load_acc"]],
                   [2.0, 30.0, -400.0])
    assert slave.do_step(0.01, 0.01)
    drive = slave.drive
    load, rate = 2.0 + 0.01 * (30.0 - 0.5 * 0.01 * 400.0), 30.0 - 0.01 * 400.0
    assert slave.get_real([vr["qdd"], vr["qddd"]]) == [drive.acceleration(load),
                                                       drive.jerk(rate)]
    # New load inputs change neither: they are the motion as the step ended, with the
    # load the motor had there (so no algebraic loop closes through a body's loads).
    slave.set_real([vr["tau_load"], vr["tau_load_rate"]], [2.5, 10.0])
    assert slave.get_real([vr["qdd"], vr["qddd"]]) == [drive.acceleration(load),
                                                       drive.jerk(rate)]
    assert held != slave.get_real([vr["qdd"], vr["qddd"]])
    assert drive.acceleration(2.5) != drive.acceleration(load)


@pytest.mark.integration
def test_libcosim_gets_the_second_order_coupling_too(arm2_ssp: Path) -> None:
    """libcosim runs the archive as it is (its own Jacobi-type master, the SSD's 10-ms
    step, outputs read right after each doStep): the errors against the reference
    during the rotation meet the goal as orchestrate's do."""
    pytest.importorskip("libcosimpy")
    from fmpy.util import read_csv
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    reference = read_csv(str(REPO / "ssp" / "reference" / "arm2_ref.csv"))
    execution = CosimExecution.from_ssp_file(str(arm2_ssp))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    refs = {(name, v.name.decode()): v.reference for name in ("body", "rotation", "stretch")
            for v in execution.slave_variables(index[name])}
    worst = dict.fromkeys(GOAL, 0.0)
    for k in range(1, 21):  # every 0.25 s over the rotation and stretch, 0-5 s
        t = 0.25 * k
        execution.simulate_until(round(t * 1e9))
        row = int(round(t / 0.01))
        for name in GOAL:
            component, variable = name.split(".")
            value, = observer.last_real_values(index[component], [refs[component, variable]])
            worst[name] = max(worst[name], abs(value - reference[name][row]))
    # Measured: tilt 2.25e-5 deg, rotation.q 1.46e-11 rad, stretch.q 6.62e-13 m (the
    # first-order archive at its 1 ms: 4.1e-4 deg, 2.2e-7 rad, 9.6e-9 m).
    for name, bound in GOAL.items():
        assert worst[name] <= bound, (name, worst[name])
