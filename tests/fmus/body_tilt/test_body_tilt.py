"""BodyTilt: model equations in-process, the built FMU through fmpy."""

from __future__ import annotations

import dataclasses
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmus.body_tilt import make_reference
from fmus.body_tilt.body_tilt_model import (
    ArmInputs,
    BodyParameters,
    BodyTiltModel,
    JointSample,
    body_moment,
    derivatives,
    end_effector,
    equilibrium_phi,
    gravity_loads,
    shaft_torques,
    substeps,
    trim_moment,
)

FOLDER = Path(__file__).resolve().parents[3] / "fmus" / "body_tilt"
P = BodyParameters()
TABLE1_T0 = ArmInputs(JointSample(-math.pi / 2), JointSample(0.3155), JointSample(0.0085),
                      JointSample(-0.1585))
# The direct outputs of the pose alone (the gravity loads of the pose, load_model 0's
# drive loads).
DIRECT = ("end.x", "end.y", "end.z", "load.rotation", "load.stretch")
# The drives' loads of the whole arm (load_model 1): they read every joint's position
# and velocity, the body's state and the accelerations the last step ended with.
LOADS = (*(f"{kind}.{joint}" for kind in ("tau_load", "tau_load_rate", "tau_load_acc")
           for joint in ("rotation", "stretch", "lateral", "vertical")),
         "J_load.rotation", "J_load_rate.rotation")
# Tolerances on the states, relative to the signal's range over 0-15 s. The FMU sees
# the inputs only every 0.01 s and holds qdd over the step; the moment of the arm's
# acceleration is therefore first-order in h (measured at h = 0.01 s, arm 2 a uniform
# rod: 2.8e-4 for phi, 2.7e-4 for tilt_cross, 5.5e-4 for phi_dot; it halves with h, see
# the convergence test). The error is deterministic; the tolerances leave a margin of
# about 3-5. For tilt_cross, 1e-3 of its 2.58 deg range is 0.0026 deg, well below the
# cubic/quintic difference. The pitch and the along-line reading (d4 along the line:
# driven by the hand's travel in 10-15 s and, weakly, by the rotation at the hand's
# offset d4) measured at h = 0.01 s: 1.5e-4 (tilt), 1.5e-4 (psi), 1.4e-3 (psi_dot) of
# their ranges.
STATE_TOLERANCE = {"phi": 1e-3, "tilt_cross": 1e-3, "phi_dot": 2.5e-3, "tilt": 1e-3,
                   "psi": 1e-3, "psi_dot": 5e-3}
# Tolerances on the drives' loads, relative to their ranges over 0-15 s. Recorded one
# step late like the direct outputs (see test_fmu_against_reference), they also read
# the body's state, which in row k is already that of t[k] (one 0.01-s step ahead of
# the joints'; about a third of the error) and has its own error (STATE_TOLERANCE),
# with the body's acceleration of that state and the joints of t[k - 1]: measured
# 5.2e-4 (rotation), 7.9e-5 (stretch), 4.2e-3 (lateral) and 2.3e-2 (vertical, of a
# range of only 7.5e-6 N.m, mostly the body's motion) of their ranges; the tolerances
# leave a margin of about 3.
LOAD_TOLERANCE = {"tau_load.rotation": 1.5e-3, "tau_load.stretch": 2.5e-4,
                  "tau_load.lateral": 1.2e-2, "tau_load.vertical": 6e-2}


def pose(theta2: float, d3: float, d1: float = 0.0, d4: float = 0.0) -> ArmInputs:
    return ArmInputs(JointSample(theta2), JointSample(d3), JointSample(d1), JointSample(d4))


# -- model, in-process ---------------------------------------------------------------
@pytest.mark.parametrize(("theta2", "d3", "d1", "d4", "expected"), [
    (0.0, 0.4, 0.1, -0.1, (0.0, -0.1, 0.5)),
    (math.pi / 2, 0.4655, 0.0085, -0.1585, (0.4655, -0.1585, 0.0085)),
    (-math.pi / 2, 0.3155, 0.0085, -0.1585, (-0.3155, -0.1585, 0.0085)),
    (math.pi / 6, 0.4, 0.02, 0.05, (0.2, 0.05, 0.02 + 0.4 * math.sqrt(3) / 2)),
    (math.pi, 0.3, 0.1, 0.0, (0.0, 0.0, -0.2)),
])
def test_end_effector_kinematics(theta2, d3, d1, d4, expected):
    assert end_effector(theta2, d3, d1, d4) == pytest.approx(expected, abs=1e-15)


def test_gravity_load_of_rotation_is_zero_vertical_and_largest_horizontal():
    d3 = 0.4
    scale = P.g * (P.m_arm + P.m_hand) * d3
    for theta in (math.pi / 2, -math.pi / 2):
        rotation, stretch = gravity_loads(P, theta, d3)
        assert abs(rotation) < 1e-15 * scale
        assert stretch == pytest.approx(math.copysign((P.m_arm + P.m_hand) * P.g, theta))
    angles = np.linspace(-math.pi, math.pi, 721)
    loads = [gravity_loads(P, a, d3)[0] for a in angles]
    assert angles[int(np.argmax(loads))] == 0.0
    expected = P.g * (P.m_arm * (d3 - P.l_arm / 2) + P.m_hand * d3)
    assert gravity_loads(P, 0.0, d3) == pytest.approx((expected, 0.0), abs=1e-15)
    assert min(loads) == pytest.approx(-expected)


def test_shaft_torques_scale_the_loads():
    params = dataclasses.replace(P, k_rotation=2.0, k_stretch=0.004)
    rotation, stretch = gravity_loads(params, 0.3, 0.4)
    assert shaft_torques(params, 0.3, 0.4) == pytest.approx((2.0 * rotation, 0.004 * stretch))


def static_moment(params: BodyParameters, theta2: float, d3: float, d1: float) -> float:
    """ΣM at rest written out: −g Σ m z_p, z_p = z_base + d1 + r cos θ2."""
    r_arm = d3 - params.l_arm / 2
    z_arm = params.z_base + d1 + r_arm * math.cos(theta2)
    z_hand = params.z_base + d1 + d3 * math.cos(theta2)
    return -params.g * (params.m_arm * z_arm + params.m_hand * z_hand)


def arm_at_rest(params: BodyParameters, theta2: float, d3: float,
                d1: float) -> tuple[float, float, float]:
    """The arm's share (J, J', K_arm) at rest written out: J = Σ m (x² + z²) + m_arm
    l_arm²/12 (arm 2 a uniform rod, its own inertia about its centre), J' = 0,
    K_arm = g Σ m (h_base − r sin θ2) (the masses' depth below the line)."""
    inertia = params.m_arm * params.l_arm**2 / 12.0
    stiffness = 0.0
    for mass, r in ((params.m_arm, d3 - params.l_arm / 2), (params.m_hand, d3)):
        x = -params.h_base + r * math.sin(theta2)
        z = params.z_base + d1 + r * math.cos(theta2)
        inertia += mass * (x * x + z * z)
        stiffness += mass * params.g * (params.h_base - r * math.sin(theta2))
    return inertia, 0.0, stiffness


def test_the_body_can_hang_and_its_inertia_and_stiffness_follow_from_it():
    """60 kg, centre of mass 0.4 m below the line, radius of gyration 0.3 m: I = 60
    (0.4² + 0.3²) = 15 kg·m² (parallel axis), K = 60·9.8·0.4 = 235.2 N·m/rad; with the
    arm in its Table-1 start pose the roll is 0.64 Hz (at most 0.79 Hz for any body
    hanging 0.4 m below the line, sqrt(g/l)/2π)."""
    assert P.inertia == pytest.approx(15.0) and P.stiffness == pytest.approx(235.2)
    assert P.impossibility() is None
    j, _, k_arm = arm_at_rest(P, -math.pi / 2, 0.3155, 0.0085)
    frequency = math.sqrt((P.stiffness + k_arm) / (P.inertia + j)) / (2 * math.pi)
    assert frequency == pytest.approx(0.6362, abs=1e-4)
    assert frequency < math.sqrt(P.g / P.l_body) / (2 * math.pi)
    clamped = dataclasses.replace(P, k_clamp=100.0)
    assert clamped.stiffness == pytest.approx(335.2)
    assert dataclasses.replace(P, I_body=20.0, K_body=300.0).inertia == 20.0
    assert dataclasses.replace(P, I_body=20.0, K_body=300.0).stiffness == 300.0


@pytest.mark.parametrize(("changes", "message"), [
    ({"I_body": 6.0}, "I_body = 6.0 kg.m2 is below m_body*l_body^2 = 9.6 kg.m2: a body of "
                      "m_body = 60.0 kg whose centre of mass hangs l_body = 0.4 m below the "
                      "line has at least that roll inertia (set r_gyration instead, or "
                      "I_body >= m_body*l_body^2)"),
    ({"I_body": 0.5}, "I_body = 0.5 kg.m2 is below m_body*l_body^2 = 9.6 kg.m2"),
    ({"K_body": 200.0}, "K_body = 200.0 N.m/rad is below m_body*g*l_body = 235.2 N.m/rad, "
                        "the gravity stiffness of the hanging body (k_clamp cannot be "
                        "negative: set k_clamp instead, or K_body >= m_body*g*l_body)"),
    ({"K_body": 0.5}, "K_body = 0.5 N.m/rad is below m_body*g*l_body = 235.2 N.m/rad"),
    ({"m_body": 0.0, "I_body": 0.0}, "m_body = 0.0 kg, l_body = 0.4 m, r_gyration = 0.3 m "
                                     "and no I_body: the body has no roll inertia"),
])
def test_a_body_that_cannot_exist_is_named(changes: dict, message: str) -> None:
    assert dataclasses.replace(P, **changes).impossibility().startswith(message)


def test_a_body_at_the_edge_of_existing_exists() -> None:
    # Exactly a point mass at the centre of mass, exactly the pendulum's stiffness, and
    # a small inertia given alone.
    edge = dataclasses.replace(P, m_body=1.0, l_body=0.5, g=8.0, I_body=0.25, K_body=4.0)
    assert edge.impossibility() is None
    assert dataclasses.replace(P, m_body=0.0, I_body=0.5, I_pitch=0.5).impossibility() is None


def test_arm_share_is_the_point_masses_turning_with_the_body():
    from fmus.body_tilt.body_tilt_model import arm_function

    terms = arm_function(P)
    for theta2, d3, d1 in ((-math.pi / 2, 0.3155, 0.0085), (0.3, 0.42, 0.1)):
        inertia, rate, stiffness = terms(theta2, 0.0, d3, 0.0, d1, 0.0)
        assert (inertia, rate, stiffness) == pytest.approx(arm_at_rest(P, theta2, d3, d1),
                                                           rel=1e-14)
    # J' is the time derivative of J along a motion (central difference).
    h, motion = 1e-6, (0.3, 0.8, 0.42, 0.05, 0.1, -0.03)

    def inertia_at(t: float) -> float:
        th, th_d, st, st_d, la, la_d = motion
        return terms(th + t * th_d, th_d, st + t * st_d, st_d, la + t * la_d, la_d)[0]

    numeric = (inertia_at(h) - inertia_at(-h)) / (2 * h)
    assert terms(*motion)[1] == pytest.approx(numeric, rel=1e-8)


def test_static_moment_is_the_lateral_lever_of_the_masses():
    # At rest only the gravity moment −m g z_p remains: the rotation, stretch and
    # lateral joints change z_p; the vertical joint (along the roll axis) does not.
    base = trim_moment(P, TABLE1_T0)
    assert base == pytest.approx(-P.g * (P.m_arm + P.m_hand) * 0.0085, rel=1e-12)
    for theta2, d3, d1 in ((0.0, 0.4, 0.1), (0.7, 0.45, 0.18), (2.5, 0.35, -0.05)):
        assert trim_moment(P, pose(theta2, d3, d1, -0.1585)) == pytest.approx(
            static_moment(P, theta2, d3, d1), rel=1e-12)
    moved = trim_moment(P, pose(-math.pi / 2, 0.3155, 0.1865, -0.1585))
    assert moved - base == pytest.approx(-(P.m_arm + P.m_hand) * P.g * 0.178, rel=1e-12)
    # z_base shifts both masses sideways.
    shifted = dataclasses.replace(P, z_base=0.05)
    assert trim_moment(shifted, TABLE1_T0) - base == pytest.approx(
        -(P.m_arm + P.m_hand) * P.g * 0.05, rel=1e-12)
    # h_base (depth of the base) only matters when the masses accelerate sideways.
    deeper = dataclasses.replace(P, h_base=0.5)
    assert trim_moment(deeper, pose(0.7, 0.45, 0.18)) == pytest.approx(
        trim_moment(P, pose(0.7, 0.45, 0.18)), rel=1e-12)


def test_vertical_joint_does_not_enter_the_roll():
    arm = ArmInputs(JointSample(0.3, 0.5, -0.2), JointSample(0.4, 0.02, 0.1),
                    JointSample(0.05, 0.03, 0.2), JointSample(-0.1585))
    moved = dataclasses.replace(arm, vertical=JointSample(0.2, 0.4, 3.0))
    assert body_moment(P, moved) == body_moment(P, arm)


def test_dynamic_moment_matches_finite_differences_of_the_mass_positions():
    """ΣM of a moving arm = Σ m [x z'' − z (x'' + g)] with x'', z'' by differences, less
    the rod's own m_arm l_arm²/12 θ2'' (arm 2 a uniform rod turning)."""
    params = dataclasses.replace(P, z_base=0.07)

    def joints(t):
        return (0.3 + 0.8 * t + 0.4 * t * t, 0.35 + 0.1 * t - 0.05 * t * t,
                -0.1 + 0.02 * t + 0.3 * t * t)

    def positions(t):
        th, d3, d1 = joints(t)
        return tuple((-params.h_base + r * math.sin(th),
                      params.z_base + d1 + r * math.cos(th))
                     for r in (d3 - params.l_arm / 2, d3))

    t, h = 0.4, 1e-4
    th, d3, d1 = joints(t)
    arm = ArmInputs(JointSample(th, 0.8 + 0.8 * t, 0.8), JointSample(d3, 0.1 - 0.1 * t, -0.1),
                    JointSample(d1, 0.02 + 0.6 * t, 0.6), JointSample(0.3, 1.0, 5.0))
    expected = 0.0
    for mass, now, before, after in zip((params.m_arm, params.m_hand), positions(t),
                                        positions(t - h), positions(t + h), strict=True):
        xdd = (after[0] - 2 * now[0] + before[0]) / h**2
        zdd = (after[1] - 2 * now[1] + before[1]) / h**2
        expected += mass * (now[0] * zdd - now[1] * (xdd + params.g))
    expected -= params.m_arm * params.l_arm**2 / 12.0 * 0.8  # θ2'' = 0.8 rad/s²
    assert body_moment(params, arm) == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("target", [
    pose(math.pi / 2, 0.4655, 0.1865, -0.001),   # Table 1 end pose: lateral shift only
    pose(0.0, 0.4655, 0.0085, -0.1585),          # arm horizontal: largest lever
    pose(2.4, 0.38, -0.06, 0.1),
])
def test_roll_equilibrium_at_rest(target):
    model = BodyTiltModel.trimmed(P, TABLE1_T0, 1e-3)
    phi_eq = equilibrium_phi(P, target, model.m_trim)
    theta2, d3, d1 = target.rotation.q, target.stretch.q, target.lateral.q
    arm = arm_at_rest(P, theta2, d3, d1)
    expected = (static_moment(P, theta2, d3, d1) - static_moment(P, -math.pi / 2, 0.3155,
                                                                 0.0085)) / (P.stiffness + arm[2])
    assert phi_eq == pytest.approx(expected, rel=1e-12)
    # The equilibrium state is a fixed point of the ODE ...
    equilibrium = (phi_eq, 0.0, 0.0, 0.0, P.slope_deg, math.degrees(phi_eq))
    moment = trim_moment(P, target) - model.m_trim
    assert derivatives(P, equilibrium, (moment, 0.0), arm) == pytest.approx((0.0,) * 6,
                                                                           abs=1e-12)
    # ... and the damped body settles there (decay e^{-c t / 2(I + J)}, at least
    # e^{-0.37 t}: after 80 s the transient is below e^{-29} ≈ 2.5e-13 of the deviation).
    for _ in range(800):
        model.advance(0.1, target)
    deviation = abs(math.degrees(phi_eq))
    assert model.phi == pytest.approx(phi_eq, rel=1e-9)
    assert model.phi_dot == pytest.approx(0.0, abs=1e-11)
    assert model.tilt_cross == pytest.approx(math.degrees(phi_eq), abs=1e-9 * deviation)


def test_table1_lateral_shift_rolls_the_body_by_about_2_degrees():
    phi_eq = equilibrium_phi(P, pose(math.pi / 2, 0.4655, 0.1865, -0.001),
                             trim_moment(P, TABLE1_T0))
    k_arm = arm_at_rest(P, math.pi / 2, 0.4655, 0.1865)[2]
    assert phi_eq == pytest.approx(-(P.m_arm + P.m_hand) * P.g * 0.178 / (P.stiffness + k_arm))
    assert math.degrees(phi_eq) == pytest.approx(-2.115, abs=1e-3)


def test_step_response_matches_the_analytic_solution():
    """A step of the static moment: φ(t) of the damped oscillator in closed form."""
    params = dataclasses.replace(P, T_sensor=0.05)
    model = BodyTiltModel.trimmed(params, TABLE1_T0, 1e-3)
    target = pose(-math.pi / 2, 0.3155, 0.1, -0.1585)
    phi_eq = equilibrium_phi(params, target, model.m_trim)
    assert phi_eq != 0.0
    # At rest in the target pose the arm's share is constant (J' = 0).
    inertia, _, stiffness = arm_at_rest(params, -math.pi / 2, 0.3155, 0.1)
    inertia += params.inertia
    stiffness += params.stiffness
    omega_n = math.sqrt(stiffness / inertia)
    zeta = params.c_body / (2.0 * math.sqrt(stiffness * inertia))
    omega_d = omega_n * math.sqrt(1.0 - zeta**2)
    for _ in range(100):
        model.advance(0.01, target)
    t = 1.0
    decay = math.exp(-zeta * omega_n * t)
    exact = phi_eq * (1.0 - decay * (math.cos(omega_d * t)
                                     + zeta / math.sqrt(1.0 - zeta**2) * math.sin(omega_d * t)))
    assert model.phi == pytest.approx(exact, rel=1e-10)


def test_trim_keeps_tilt_at_the_slope_at_rest():
    for arm in (TABLE1_T0, pose(0.4, 0.42, 0.1, 0.05)):
        model = BodyTiltModel.trimmed(P, arm, 1e-3)
        assert model.state == (0.0, 0.0, 0.0, 0.0, P.slope_deg, 0.0)
        for _ in range(100):
            model.advance(0.01, arm)
        assert model.state == (0.0, 0.0, 0.0, 0.0, P.slope_deg, 0.0)


def test_inputs_are_extrapolated_with_constant_acceleration():
    joint = JointSample(1.0, 2.0, 4.0).at(0.5)
    assert (joint.q, joint.qd, joint.qdd) == (1.0 + 1.0 + 0.5, 4.0, 4.0)


# Every joint moving with velocity and acceleration (the vertical one too).
MOVING = ArmInputs(JointSample(-1.0, 0.8, 0.6), JointSample(0.35, 0.05, -0.02),
                   JointSample(0.01, 0.03, 0.04), JointSample(-0.1, 0.1, 0.2))


def test_arm_inputs_extrapolate_rest_and_check_every_joint():
    binary = ArmInputs(JointSample(-1.0, 0.5, 0.25), JointSample(0.25, 0.125, -0.5),
                       JointSample(0.5, 0.25, 1.0), JointSample(-0.125, 0.5, 2.0))
    assert binary.at(0.5) == ArmInputs(  # q + 0.5 (qd + 0.25 qdd), qd + 0.5 qdd: exact
        JointSample(-0.71875, 0.625, 0.25), JointSample(0.25, -0.125, -0.5),
        JointSample(0.75, 0.75, 1.0), JointSample(0.375, 1.5, 2.0))
    assert MOVING.at_rest() == pose(-1.0, 0.35, 0.01, -0.1)
    assert MOVING.is_finite()
    for joint in ("rotation", "stretch", "lateral", "vertical"):
        for field in ("q", "qd", "qdd"):
            sample = dataclasses.replace(getattr(MOVING, joint), **{field: math.nan})
            assert not dataclasses.replace(MOVING, **{joint: sample}).is_finite(), (joint,
                                                                                    field)


def test_one_long_step_equals_short_steps_fed_the_extrapolated_motion():
    """Inside a step the joints follow q + qd τ + qdd τ²/2: one 0.1-s step from the
    sample at its start gives the same states as 100 steps of 1 ms, each fed the motion
    extrapolated to its own start (ArmInputs.at). Measured: equal to 1.8e-16, relative
    (the two extrapolate in a different order of operations)."""
    one, many = (BodyTiltModel.trimmed(P, MOVING, 1e-3) for _ in range(2))
    one.advance(0.1, MOVING)
    for k in range(100):
        many.advance(1e-3, MOVING.at(k * 1e-3))
    assert one.phi != 0.0 and one.tilt != P.slope_deg
    assert one.state == pytest.approx(many.state, rel=2e-15)


def test_rk4_is_fourth_order_in_the_substep():
    """Arm moving, body swinging in roll and pitch and sensor off its equilibrium, over
    0.4 s: halving the substep from 10 ms to 5 ms divides the error of every state by
    about 2^4 (measured 15.5, 16.2, 17.7, 15.4, 15.9, 16.9 for φ, φ', ψ, ψ', tilt,
    tilt_cross; a lower-order stage or a moment sampled at the wrong instant gives 2 to
    8). Errors against 0.1-ms substeps; measured at 10 ms: 2.6e-10 rad, 2.1e-9 rad/s,
    4.7e-8 rad, 1.1e-6 rad/s, 2.3e-6 deg, 4.8e-8 deg; bounds 10x these."""
    start = MOVING.at_rest()

    def run(max_step: float) -> tuple[float, ...]:
        model = BodyTiltModel.trimmed(P, start, max_step)
        model.phi_dot, model.tilt, model.psi_dot, model.tilt_cross = 0.05, 9.0, 0.05, -1.0
        model.advance(0.4, MOVING)
        return model.state

    fine = run(1e-4)
    coarse = [abs(a - b) for a, b in zip(run(1e-2), fine)]
    finer = [abs(a - b) for a, b in zip(run(5e-3), fine)]
    assert all(e <= bound for e, bound in
               zip(coarse, [2.6e-9, 2.1e-8, 4.7e-7, 1.1e-5, 2.3e-5, 4.8e-7], strict=True))
    for error, smaller in zip(coarse, finer):
        assert error / smaller > 12.0


@pytest.mark.parametrize(("changes", "expected"), [
    # roll rate c/I + sqrt(K/I) = 2 + 3 = 5 1/s beats the sensor's 1 1/s: 0.5/5
    # (the pitch the same)
    ({"I_body": 2.0, "c_body": 4.0, "K_body": 18.0, "T_sensor": 1.0, "I_pitch": 2.0,
      "c_pitch": 4.0, "K_pitch": 18.0}, 0.1),
    # the pitch faster: 5/2 + sqrt(50/2) = 7.5 1/s: 0.5/7.5
    ({"I_body": 2.0, "c_body": 4.0, "K_body": 18.0, "T_sensor": 1.0, "I_pitch": 2.0,
      "c_pitch": 5.0, "K_pitch": 50.0}, 0.5 / 7.5),
    # a slow body (massless but for its inertia): rate 0.5/2 + 0 = 0.25 1/s beats the
    # sensor's 1/8: 0.5/0.25 = 2 s
    ({"m_body": 0.0, "I_body": 2.0, "c_body": 0.5, "K_body": 0.0, "T_sensor": 8.0,
      "I_pitch": 2.0, "c_pitch": 0.5, "k_pitch_wheels": 0.0}, 2.0),
    # nothing moves by itself: no bound
    ({"m_body": 0.0, "I_body": 2.0, "c_body": 0.0, "K_body": 0.0, "T_sensor": math.inf,
      "I_pitch": 2.0, "c_pitch": 0.0, "k_pitch_wheels": 0.0}, math.inf),
])
def test_max_stable_step_bounds_the_fastest_rate(changes, expected):
    assert dataclasses.replace(P, **changes).max_stable_step() == expected


def test_substeps_are_equal_and_cover_the_step():
    assert substeps(0.01, 1e-3) == (10, 0.001)
    assert substeps(1e-3, 1e-3) == (1, 1e-3)
    count, dt = substeps(0.0105, 1e-3)
    assert count == 11 and count * dt == pytest.approx(0.0105, rel=1e-15)
    assert substeps(1e-5, 1e-3) == (1, 1e-5)
    # Stiff user parameters tighten the substep below max_internal_step.
    stiff = BodyTiltModel.trimmed(dataclasses.replace(P, T_sensor=1e-4), TABLE1_T0, 1e-3)
    assert stiff.step_length() == pytest.approx(0.5e-4)
    assert BodyTiltModel.trimmed(P, TABLE1_T0, 1e-3).step_length() == 1e-3


def test_reference_uses_the_fmu_defaults():
    assert make_reference.PARAMETERS == dataclasses.asdict(P)


@pytest.mark.parametrize("order", [5, 3])
def test_reference_trajectory_meets_table_1(order):
    for joint, values in make_reference.VIA_VALUES.items():
        q, qd, qdd = make_reference.joint_motion(joint, make_reference.VIA_TIMES, order)
        assert q == pytest.approx(values, abs=1e-12)
        assert np.max(np.abs(qd)) < 1e-12
        if order == 5:
            assert np.max(np.abs(qdd)) < 1e-12


def test_reference_cubic_is_the_textbook_polynomial():
    s = np.linspace(0.0, 1.0, 11)
    q0, q1 = -math.pi / 2, math.pi / 2
    q = make_reference.joint_motion("rotation", 5.0 * s, order=3)[0]
    assert q == pytest.approx(q0 + (q1 - q0) * (3 * s**2 - 2 * s**3), abs=1e-14)


def run_model(order: int, step: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """The model in-process with the exact plan of ``order`` set at every point: the
    cross-line (roll) reading ``tilt_cross`` [deg]."""
    count = int(round(15.0 / step))
    times = np.arange(count + 1) * step
    m = make_reference.motion(times, order)
    samples = [ArmInputs(*(JointSample(*m[j][:, k]) for j in make_reference.JOINTS))
               for k in range(count + 1)]
    model = BodyTiltModel.trimmed(P, samples[0].at_rest(), 1e-3)
    tilt = np.empty(count + 1)
    tilt[0] = model.tilt_cross
    for k in range(count):
        model.advance(step, samples[k])
        tilt[k + 1] = model.tilt_cross
    return times, tilt


def test_tilt_ranges_of_the_two_plans():
    """Paper claim: with the cubic plan the tilt range of a moving segment is larger;
    here of the cross-line (roll) reading, d4 along the line.

    Measured with the reference (solve_ivp): 0-5 s quintic 2.5812 deg, cubic 2.5629;
    5-10 s quintic 2.1843, cubic 2.2759. The claim holds for the lateral move (by
    0.092 deg) and not for the rotation and stretch (the quintic's range is 0.018 deg
    larger): the differences are more than ten times the model's own tilt error (7e-4
    deg at h = 0.01 s, inputs sampled exactly; its ranges differ from the reference's by
    at most 3.6e-4 deg), so the ranges are checked to 2e-3 deg.
    """
    ranges = {}
    for order in (5, 3):
        times, tilt = run_model(order)
        ranges[order] = [span for _, _, span in make_reference.tilt_ranges(times, tilt)]
    ref = read("BodyTilt_ref.csv")
    quintic_ref = [span for _, _, span in make_reference.tilt_ranges(ref["time"],
                                                                     ref["tilt_cross"])]
    assert ranges[5] == pytest.approx(quintic_ref, abs=2e-3)
    assert ranges[5][:2] == pytest.approx([2.5812, 2.1843], abs=2e-3)
    assert ranges[3][:2] == pytest.approx([2.5629, 2.2759], abs=2e-3)
    assert ranges[5][0] > ranges[3][0] + 0.01
    assert ranges[3][1] > ranges[5][1] + 0.05


# -- the slave class, in-process ---------------------------------------------------
@pytest.fixture()
def slave(slave_modules):
    from BodyTilt import BodyTilt

    return BodyTilt(instance_name="test", resources=str(FOLDER))


def test_direct_outputs_follow_the_inputs_before_any_step(slave):
    """In initialization mode (FMI 2.0 allows fmi2Get from there on) the outputs that
    depend on the inputs directly follow them."""
    vr = {var.name: ref for ref, var in slave.vars.items()}
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()

    def get(name):
        return slave.get_real([vr[name]])[0]

    assert get("end.x") == pytest.approx(-0.3155)
    assert get("tilt") == 10.0 and get("phi") == 0.0
    slave.set_real([vr["rotation.q"], vr["stretch.q"]], [0.0, 0.4])
    assert get("end.x") == 0.0 and get("end.z") == pytest.approx(0.4085)
    assert get("load.rotation") == pytest.approx(P.g * (4.0 * (0.4 - 0.235) + 0.4))
    assert get("tau_load.stretch") == 0.0


def test_direct_outputs_are_computed_once_per_pose(slave, monkeypatch):
    """After initialization the five direct outputs of the pose come from one evaluation
    of the kinematics and gravity loads per pose, recomputed only when a position input
    is set; the values are those of the model functions, to the bit."""
    import BodyTilt as module

    calls = []
    real = module.gravity_loads

    def counted(*args):
        calls.append(args[1:])
        return real(*args)

    monkeypatch.setattr(module, "gravity_loads", counted)
    vr = {var.name: ref for ref, var in slave.vars.items()}
    refs = [vr[name] for name in DIRECT]
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.get_real(refs)
    slave.get_real(refs)
    assert len(calls) == 10  # in initialization mode: parameters may still change
    slave.exit_initialization_mode()
    calls.clear()
    first = slave.get_real(refs)
    assert slave.get_real(refs) == first and len(calls) == 1
    slave.set_real([vr["rotation.qd"], vr["stretch.qdd"]], [0.5, 0.25])  # not the pose
    assert slave.get_real(refs) == first and len(calls) == 1
    slave.do_step(0.0, 1e-3)  # the state advances, the pose inputs stay
    assert slave.get_real(refs) == first and len(calls) == 1
    for name, value in (("rotation.q", 0.3), ("stretch.q", 0.4), ("lateral.q", 0.05),
                        ("vertical.q", -0.1)):
        before = len(calls)
        slave.set_real([vr[name]], [value])
        assert len(calls) == before  # lazily: nothing computed on a set
        slave.get_real(refs)
        assert len(calls) == before + 1
    assert calls[1:] == [(0.3, 0.3155), (0.3, 0.4), (0.3, 0.4), (0.3, 0.4)]
    rotation, stretch = gravity_loads(P, 0.3, 0.4)
    assert slave.get_real(refs) == [*end_effector(0.3, 0.4, 0.05, -0.1), rotation, stretch]
    assert len(calls) == 5


def test_drive_loads_are_computed_once_per_motion_and_body_state(slave, monkeypatch):
    """The fourteen load outputs (tau_load, its rate and acceleration of four joints, the
    rotation's J_load and its rate) come from one evaluation per joint motion and body
    state: recomputed lazily after a joint input (position, velocity, acceleration,
    jerk) is set or a step moved the body, with the present inputs; the values are the
    model's, to the bit."""
    import BodyTilt as module
    from body_tilt_model import rotation_inertia, rotation_inertia_rate

    calls = []
    real = module.BodyTiltModel.drive_loads

    def counted(self, arm, jerks):
        calls.append((arm, jerks))
        return real(self, arm, jerks)

    monkeypatch.setattr(module.BodyTiltModel, "drive_loads", counted)
    vr = {var.name: ref for ref, var in slave.vars.items()}
    refs = [vr[name] for name in LOADS]
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.get_real(refs)
    assert len(calls) == len(LOADS)  # in initialization mode: every read
    slave.exit_initialization_mode()
    calls.clear()
    first = slave.get_real(refs)
    assert slave.get_real(refs) == first and len(calls) == 1
    for name, value in (("rotation.qd", 0.5), ("lateral.qdd", 0.2), ("rotation.qddd", 3.0),
                        ("vertical.q", -0.1)):
        before = len(calls)
        slave.set_real([vr[name]], [value])
        assert len(calls) == before  # lazily: nothing computed on a set
        changed = slave.get_real(refs)
        assert len(calls) == before + 1 and changed != first, name
        first = changed
    slave.do_step(0.0, 1e-3)  # the body moved
    slave.set_real([vr["stretch.q"], vr["stretch.qd"]], [0.4, 0.05])  # ends the prediction
    values = slave.get_real(refs)
    assert slave.get_real(refs) == values and len(calls) == 6
    arm, jerks = calls[-1]
    assert (arm.rotation.qd, arm.lateral.qdd, arm.vertical.q) == (0.5, 0.2, -0.1)
    assert (arm.stretch.q, arm.stretch.qd, jerks) == (0.4, 0.05, (3.0, 0.0, 0.0, 0.0))
    loads, rates, accelerations = real(slave.model, arm, jerks)
    assert values == [*loads, *rates, *accelerations, rotation_inertia(P, 0.4),
                      rotation_inertia_rate(P, 0.4, 0.05)]


def test_integrate_is_advance_without_objects():
    """The slave's tuple interface gives the states of the dataclass one, to the bit."""
    one, two = (BodyTiltModel.trimmed(P, MOVING.at_rest(), 1e-3) for _ in range(2))
    one.advance(0.0123, MOVING)
    th, stv, la = MOVING.rotation, MOVING.stretch, MOVING.lateral
    ve = MOVING.vertical
    two.integrate(0.0123, (th.q, th.qd, th.qdd), (stv.q, stv.qd, stv.qdd),
                  (la.q, la.qd, la.qdd), vertical=(ve.q, ve.qd, ve.qdd))
    assert one.state == two.state and one.phi != 0.0 and one.psi != 0.0
    two.integrate(0.0, (1.0, 1.0, 1.0), (1.0, 1.0, 1.0), (1.0, 1.0, 1.0))
    assert one.state == two.state


@pytest.mark.parametrize(("name", "value"), [
    ("m_arm", 0.0), ("m_hand", -1.0), ("l_arm", 0.0), ("I_body", -1.0), ("T_sensor", 0.0),
    ("max_internal_step", 0.0), ("K_body", -1.0), ("c_body", -0.1), ("g", -9.8),
    ("m_body", -60.0), ("l_body", -0.4), ("r_gyration", math.nan), ("k_clamp", -1.0),
    ("I_body", 6.0), ("K_body", 100.0),
    ("slope_deg", 90.0), ("slope_deg", -95.0), ("slope_deg", math.nan),
    ("h_base", math.inf), ("k_stretch", math.nan), ("z_base", math.nan),
    ("z_base", -math.inf),
])
def test_invalid_parameters_are_named(slave, name, value):
    from conforming_slave import ParameterError

    setattr(slave, name, value)
    with pytest.raises(ParameterError, match=f"^{name} "):
        slave.check_parameters()


@pytest.mark.parametrize(("changes", "step"), [
    ({"m_body": 0.0, "I_body": 1e-300, "I_pitch": 1.0, "k_pitch_wheels": 0.0},
     "4.17e-302 s"),   # would take for ever
    ({"T_sensor": 1e-7}, "5e-08 s"),
])
def test_a_body_too_fast_to_integrate_is_refused(slave, changes, step):
    """A parameter inside its declared range that would make every step take for
    ever (the substep count grows as the roll's rate) is refused, naming the
    parameters, instead of hanging the run."""
    from conforming_slave import ParameterError

    for name, value in changes.items():
        setattr(slave, name, value)
    with pytest.raises(ParameterError, match=rf"^I_body/K_body/c_body/I_pitch/K_pitch/"
                                             rf"c_pitch/T_sensor: .* needs internal steps "
                                             rf"of {step}, shorter than the 1e-06 s"):
        slave.check_parameters()
    slave.T_sensor, slave.m_body, slave.I_body = 1e-5, 60.0, 0.0  # 5e-6 s: accepted
    slave.I_pitch, slave.k_pitch_wheels = 0.0, 5000.0
    slave.check_parameters()


def test_valid_edge_parameters_are_accepted(slave):
    slave.K_body = 0.0
    slave.m_body = 0.0
    slave.I_body = 2.0
    slave.I_pitch = 2.0
    slave.c_body = 0.0
    slave.g = 0.0
    slave.slope_deg = -89.9
    slave.check_parameters()


# -- the built FMU ------------------------------------------------------------------
@pytest.fixture(scope="module")
def body_fmu(tmp_path_factory):
    from fmus.build import build_fmu

    return build_fmu("BodyTilt", tmp_path_factory.mktemp("bt"))


def read(name: str):
    from fmpy.util import read_csv

    return read_csv(FOLDER / name)


@pytest.mark.integration
def test_fmu_validates(body_fmu):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(body_fmu)) == []


@pytest.mark.integration
def test_fmu_interface_and_dependencies(body_fmu):
    from fmpy import read_model_description

    md = read_model_description(str(body_fmu))
    variables = {v.name: v for v in md.modelVariables}
    inputs = {n for n, v in variables.items() if v.causality == "input"}
    assert inputs == {f"{j}.{s}" for j in ("rotation", "stretch", "lateral", "vertical")
                      for s in ("q", "qd", "qdd")} | {
        f"{j}.qddd" for j in ("rotation", "stretch", "lateral")}  # the vertical: no roll
    deps = {o.variable.name: {d.name for d in o.dependencies} for o in md.outputs}
    pose = {"rotation.q", "stretch.q"}
    # The drives' loads read every joint's position, velocity and acceleration, their
    # rates and accelerations the jerks too (the motion they are the derivatives along),
    # except that the lateral load (along Z) does not see the hand's travel along Y,
    # nor the vertical load (along Y) the lateral joint, and the lateral's rates not its
    # own jerk (its own mass cancels the lateral jerk from them). These are the sets the model's
    # values change with (tests/fmus/common/test_fmu_dependencies.py perturbs them).
    joints = ("rotation", "stretch", "lateral", "vertical")
    motion = {f"{j}.{s}" for j in joints for s in ("q", "qd", "qdd")}
    jerks = {f"{j}.qddd" for j in ("rotation", "stretch", "lateral")}
    seen = {"rotation": motion, "stretch": motion,
            "lateral": {n for n in motion if not n.startswith("vertical.")},
            "vertical": {n for n in motion if not n.startswith("lateral.")}}
    seen_jerks = {"rotation": jerks, "stretch": jerks,
                  "lateral": jerks - {"lateral.qddd"}, "vertical": jerks - {"lateral.qddd"}}
    loads = {}
    for name in LOADS[:12]:
        kind, joint = name.split(".")
        loads[name] = seen[joint] | (seen_jerks[joint] if kind != "tau_load" else set())
    assert deps == {
        "tilt": set(), "tilt_cross": set(), "phi": set(), "phi_dot": set(), "psi": set(),
        "psi_dot": set(),
        "end.x": pose, "end.y": {"vertical.q"}, "end.z": pose | {"lateral.q"},
        "load.rotation": pose, "load.stretch": {"rotation.q"},
        **loads,
        "J_load.rotation": {"stretch.q"}, "J_load_rate.rotation": {"stretch.q", "stretch.qd"},
        "normal_force.rotation": set(), "normal_force.stretch": {"rotation.q"},
        "normal_force.lateral": set(), "normal_force.vertical": set(),
    }
    units = {n: v.unit for n, v in variables.items()}
    assert units["tau_load_rate.rotation"] == "N.m/s"
    assert units["tau_load_acc.stretch"] == "N.m/s2" and units["lateral.qddd"] == "m/s3"
    assert units["tilt"] == "deg" and units["tau_load.stretch"] == "N.m"
    assert units["tau_load.lateral"] == "N.m" and units["tau_load_acc.vertical"] == "N.m/s2"
    assert units["J_load.rotation"] == "kg.m2" and units["J_load_rate.rotation"] == "kg.m2/s"
    assert units["k_stretch"] == "m/rad" and units["k_rotation"] is None
    assert units["k_lateral"] == "m/rad" and units["k_vertical"] == "m/rad"
    assert variables["load_model"].type == "Integer" and variables["load_model"].start == "1"
    assert units["z_base"] == "m" and variables["z_base"].causality == "parameter"
    assert variables["z_base"].start == "0.0" and variables["y_base"].start == "0.0"
    assert units["tilt_cross"] == "deg" and units["psi"] == "rad"
    assert units["k_pitch_wheels"] == "N.m/rad" and units["sensor_resolution"] == "deg"
    assert variables["along_line_joint"].type == "Integer"
    assert variables["along_line_joint"].start == "4"
    assert variables["sensor_seed"].type == "Integer"
    assert (md.defaultExperiment.startTime, md.defaultExperiment.stopTime,
            md.defaultExperiment.stepSize) == ("0.0", "15.0", "0.001")
    with zipfile.ZipFile(body_fmu) as archive:
        assert "documentation/readme.md" in archive.namelist()


@pytest.mark.integration
def test_fmu_against_reference(body_fmu):
    from fmpy import simulate_fmu

    inputs, ref = read("BodyTilt_in.csv"), read("BodyTilt_ref.csv")
    outputs = [n for n in ref.dtype.names if n != "time"]
    result = simulate_fmu(str(body_fmu), start_time=0.0, stop_time=15.0, step_size=0.01,
                          output_interval=0.01, input=inputs, output=outputs)
    assert len(result) == len(ref)
    assert np.max(np.abs(result["time"] - ref["time"])) < 1e-9
    for name in (*DIRECT, "J_load.rotation"):
        # fmpy records the outputs after doStep(t - h, h) and before it sets the inputs
        # of time t: a direct-feedthrough output in row k is that of the inputs at
        # t[k - 1]. Row 0 is sampled after initialization with the inputs of t = 0.
        span = np.ptp(ref[name])
        assert abs(result[name][0] - ref[name][0]) <= 1e-12 * span, name
        error = np.max(np.abs(result[name][1:] - ref[name][:-1]))
        assert error <= 1e-12 * span, (name, error / span)
    for name, tolerance in LOAD_TOLERANCE.items():
        # The same lag; the loads read the body's state too, already at t[k].
        span = np.ptp(ref[name])
        assert abs(result[name][0] - ref[name][0]) <= 1e-12 * span, name
        error = np.max(np.abs(result[name][1:] - ref[name][:-1]))
        assert error <= tolerance * span, (name, error / span)
    for name, tolerance in STATE_TOLERANCE.items():
        error = np.max(np.abs(result[name] - ref[name]))
        assert error <= tolerance * np.ptp(ref[name]), (name, error / np.ptp(ref[name]))
    assert result["tilt"][0] == 10.0


def run_exact_inputs(fmu: Path, step: float, stop: float = 15.0):
    """The FMU through FMU2Slave with the exact trajectory set at every point."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    names = [f"{j}.{s}" for j in make_reference.JOINTS for s in ("q", "qd", "qdd")]
    in_refs = [vr[n] for n in names]
    out_refs = [vr["phi"], vr["tilt_cross"]]
    unzipped = extract(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bt")
    count = int(round(stop / step))
    times = np.arange(count + 1) * step
    motion = make_reference.motion(times)
    values = np.vstack([motion[j] for j in make_reference.JOINTS])  # (12, n) in `names` order
    result = np.empty((count + 1, 2))
    slave.instantiate()
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.setReal(in_refs, list(values[:, 0]))
        slave.exitInitializationMode()
        result[0] = slave.getReal(out_refs)
        for k in range(count):
            slave.setReal(in_refs, list(values[:, k]))
            slave.doStep(currentCommunicationPoint=times[k], communicationStepSize=step)
            result[k + 1] = slave.getReal(out_refs)
        slave.terminate()
    finally:
        slave.freeInstance()
    return times, result


@pytest.mark.integration
def test_state_error_is_first_order_in_the_input_sample_interval(body_fmu):
    ref = read("BodyTilt_ref.csv")
    errors = []
    for step, stride in ((0.01, 1), (0.005, 2)):
        _, result = run_exact_inputs(body_fmu, step)
        sampled = result[::stride]
        errors.append([np.max(np.abs(sampled[:, i] - ref[n])) / np.ptp(ref[n])
                       for i, n in enumerate(("phi", "tilt_cross"))])
    coarse, fine = np.array(errors[0]), np.array(errors[1])
    assert np.all(coarse <= np.array([STATE_TOLERANCE["phi"], STATE_TOLERANCE["tilt_cross"]]))
    assert np.all(fine / coarse == pytest.approx(0.5, abs=0.1))


@pytest.mark.integration
@pytest.mark.parametrize(("name", "value"), [
    ("m_arm", 0.0), ("K_body", -1.0), ("slope_deg", math.nan), ("T_sensor", 0.0),
    ("z_base", math.nan), ("I_body", 6.0),
])
def test_fmu_rejects_invalid_parameters(body_fmu, name, value):
    from fmpy import simulate_fmu

    messages: list[str] = []

    def logger(env, instance, status, category, message):
        if message is not None:
            messages.append(message.decode())

    with pytest.raises(Exception, match="fmi2ExitInitializationMode"):
        simulate_fmu(str(body_fmu), stop_time=0.1, step_size=0.01,
                     start_values={name: value}, debug_logging=True, logger=logger)
    assert any(f"{name} = " in m for m in messages), messages


# -- the model's kernels, made once per model --------------------------------------
def bits(values) -> list[str]:
    """Each float's exact bits (tells -0.0 from 0.0 and one NaN from another)."""
    return [float(v).hex() for v in values]


@pytest.mark.parametrize("along", [4, 1])
def test_the_fused_arm_kernel_computes_the_three_kernels_numbers(along):
    """arm_body_function gives, bit for bit, what moment_function, arm_function and
    cross_function give for the same motion (signed zeros included)."""
    import random

    from fmus.body_tilt.body_tilt_model import (
        arm_body_function,
        arm_function,
        cross_function,
        moment_function,
    )

    params = BodyParameters(along_line_joint=along, y_base=0.05, z_base=-0.02)
    fused = arm_body_function(params)
    moment, arm, cross = moment_function(params), arm_function(params), cross_function(params)
    rng = random.Random(7)
    for _ in range(500):
        values = [rng.choice((rng.uniform(-2.0, 2.0), 0.0, -0.0)) for _ in range(12)]
        th, thd, thdd, d3, d3d, d3dd, d1, d1d, d1dd, d4, d4d, d4dd = values
        expected = (moment(th, thd, thdd, d3, d3d, d3dd, d1, d1dd),
                    *arm(th, thd, d3, d3d, d1, d1d),
                    *cross(th, thd, thdd, d3, d3d, d3dd, d4, d4d, d4dd))
        assert bits(fused(*values)) == bits(expected)


def test_load_terms_are_the_stencil_of_the_load_function():
    """load_terms: the loads at 0 and the symmetric stencil over ±LOAD_STENCIL along the
    extrapolated motion (joints with constant jerk, the body with constant
    acceleration), exactly as its docstring states."""
    import random

    from fmus.body_tilt.body_tilt_model import LOAD_STENCIL, load_function, load_terms

    loads, terms, delta = load_function(P), load_terms(P), LOAD_STENCIL

    def at(joints, body, tau):
        values = []
        for q, qd, qdd, jerk in joints:
            values += (q + tau * (qd + tau * (0.5 * qdd + tau * jerk / 6.0)),
                       qd + tau * (qdd + 0.5 * tau * jerk), qdd + tau * jerk)
        beta, beta_d, beta_dd, gamma, gamma_d, gamma_dd = body
        values += (beta + tau * (beta_d + 0.5 * tau * beta_dd), beta_d + tau * beta_dd,
                   beta_dd, gamma + tau * (gamma_d + 0.5 * tau * gamma_dd),
                   gamma_d + tau * gamma_dd, gamma_dd)
        return loads(*values)

    rng = random.Random(3)
    for _ in range(200):
        joints = tuple(tuple(rng.uniform(-1.0, 1.0) for _ in range(4)) for _ in range(4))
        body = tuple(rng.uniform(-0.01, 0.01) for _ in range(6))
        before, now, after = at(joints, body, -delta), at(joints, body, 0.0), \
            at(joints, body, delta)
        rates = [(a - b) / (2.0 * delta) for a, b in zip(after, before)]
        accelerations = [(a - 2.0 * n + b) / (delta * delta)
                         for a, n, b in zip(after, now, before)]
        got_now, got_rates, got_accelerations = terms(joints, body)
        assert bits(got_now) == bits(now)
        assert bits(got_rates) == bits(rates)
        assert bits(got_accelerations) == bits(accelerations)


@pytest.mark.parametrize("along", [4, 1])
def test_body_accelerations_are_those_of_the_moments_and_shares(along):
    """BodyTiltModel.body_accelerations: derivatives() of body_moments and arm_shares
    (the roll's and the pitch's, swapped when d1 is along the line)."""
    from fmus.body_tilt.body_tilt_model import arm_shares, body_moments

    params = BodyParameters(along_line_joint=along)
    arm = ArmInputs(JointSample(-1.2, 0.3, 0.5), JointSample(0.32, 0.01, 0.02),
                    JointSample(0.01, 0.003, -0.01), JointSample(-0.15, 0.002, 0.001))
    model = BodyTiltModel.trimmed(params, TABLE1_T0, 1e-3)
    model.state = (0.001, -0.002, 0.0005, 0.001, 10.0, 0.05)
    roll, pitch = body_moments(params, arm)
    roll_arm, pitch_arm = arm_shares(params, arm)
    rates = derivatives(params, model.state, (roll - model.m_trim, pitch - model.m_trim_pitch),
                        roll_arm, pitch_arm)
    assert model.body_accelerations(arm) == (rates[1], rates[3])


def test_a_copied_or_pickled_model_computes_what_the_original_does():
    """The kernels a model keeps are no state: a deep copy (fmi2GetFMUstate; it shares
    them, as they never change) and a pickle (fmi2SerializeFMUstate; it makes them anew)
    of it work and compute the same numbers."""
    import copy
    import pickle

    arm = ArmInputs(JointSample(-1.2, 0.3, 0.5), JointSample(0.32, 0.01, 0.02),
                    JointSample(0.01, 0.003, -0.01), JointSample(-0.15, 0.002, 0.001))
    jerks = (0.4, -0.1, 0.2, 0.0)
    model = BodyTiltModel.trimmed(P, TABLE1_T0, 1e-3)
    model.integrate(0.01, (-1.2, 0.3, 0.5), (0.32, 0.01, 0.02), (0.01, 0.003, -0.01),
                    (0.4, -0.1, 0.2), (-0.15, 0.002, 0.001))
    saved = model.state
    for duplicate in (copy.deepcopy, lambda m: pickle.loads(pickle.dumps(m))):
        model.state = saved
        twin = duplicate(model)
        assert twin == model
        assert twin.drive_loads(arm, jerks) == model.drive_loads(arm, jerks)
        for m in (twin, model):
            m.integrate(0.01, (-1.1, 0.3, 0.4), (0.33, 0.01, 0.0), (0.01, 0.0, 0.0),
                        (0.2, 0.0, 0.0), (-0.15, 0.0, 0.0))
        assert twin.state == model.state != saved
    assert copy.deepcopy(model)._kernels is model._kernels
