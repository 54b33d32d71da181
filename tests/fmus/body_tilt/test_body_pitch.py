"""The body's second degree of freedom (pitch along the line), the dual-axis
inclinometer and the two readings of which joint moves along the line
(fmus/body_tilt/readme.md, "Body roll and pitch")."""

from __future__ import annotations

import dataclasses
import math
import statistics

import numpy as np
import pytest

from fmus.body_tilt import make_reference
from fmus.body_tilt.body_tilt_model import (
    ArmInputs,
    BodyParameters,
    BodyTiltModel,
    Inclinometer,
    JointSample,
    arm_shares,
    equilibrium_phi,
    equilibrium_psi,
    quantize,
    trim_moments,
)

P = BodyParameters()
FOLDER = make_reference.HERE


def pose(theta2: float, d3: float, d1: float = 0.0, d4: float = 0.0) -> ArmInputs:
    return ArmInputs(JointSample(theta2), JointSample(d3), JointSample(d1), JointSample(d4))


TABLE1_T0 = pose(-math.pi / 2, 0.3155, 0.0085, -0.1585)


def test_the_shipped_pitch_follows_from_measurable_quantities() -> None:
    """I_p = 60 (0.4² + 0.35²) = 16.95 kg·m², K_p = 60·9.8·0.4 + 5000 = 5235.2 N·m/rad;
    with the arm in its Table-1 start pose the pitch is at 2.72 Hz, the roll at 0.64 Hz."""
    assert P.pitch_inertia == pytest.approx(16.95, rel=1e-15)
    assert P.pitch_stiffness == pytest.approx(5235.2, rel=1e-15)
    (j, _, k_arm), (j_p, _, k_arm_p) = arm_shares(P, TABLE1_T0)
    roll = math.sqrt((P.stiffness + k_arm) / (P.inertia + j)) / (2 * math.pi)
    pitch = math.sqrt((P.pitch_stiffness + k_arm_p) / (P.pitch_inertia + j_p)) / (2 * math.pi)
    assert roll == pytest.approx(0.6362, abs=1e-4)
    assert pitch == pytest.approx(2.7192, abs=1e-4)
    overridden = dataclasses.replace(P, I_pitch=20.0, K_pitch=300.0)
    assert (overridden.pitch_inertia, overridden.pitch_stiffness) == (20.0, 300.0)


@pytest.mark.parametrize("along", [4, 1])
def test_free_oscillations_are_at_sqrt_k_over_i_in_both_axes(along: int) -> None:
    """Undamped, released from φ0 and ψ0 with the arm at rest: φ = φ0 cos(ω t),
    ψ = ψ0 cos(ω_p t), ω = sqrt((K + K_arm)/(I + J)) per axis. Measured over 3 s at
    1-ms RK4 substeps: 2.4e-11 of φ0 (roll, 4.0 rad/s), 3.5e-8 of ψ0 (pitch, 17.1 rad/s,
    RK4's phase error); bounds 10x these."""
    params = dataclasses.replace(P, c_body=0.0, c_pitch=0.0, along_line_joint=along)
    rest = TABLE1_T0
    model = BodyTiltModel.trimmed(params, rest, 1e-3)
    model.phi, model.psi = 0.01, 0.005
    (j, _, k_arm), (j_p, _, k_arm_p) = arm_shares(params, rest)
    omega = math.sqrt((params.stiffness + k_arm) / (params.inertia + j))
    omega_p = math.sqrt((params.pitch_stiffness + k_arm_p) / (params.pitch_inertia + j_p))
    errors = [0.0, 0.0]
    for k in range(1, 301):
        model.advance(0.01, rest)
        t = 0.01 * k
        errors[0] = max(errors[0], abs(model.phi - 0.01 * math.cos(omega * t)) / 0.01)
        errors[1] = max(errors[1], abs(model.psi - 0.005 * math.cos(omega_p * t)) / 0.005)
    assert errors[0] <= 2.4e-10
    assert errors[1] <= 3.5e-7


def test_damped_pitch_step_matches_the_closed_form() -> None:
    """The hand moved 0.1 m along the line and held (d4 along the line): the pitch
    moment steps by −m_hand g Δd4 and ψ follows the damped oscillator's step response.
    Measured at t = 1 s: 2.2e-9 relative (bound 10x)."""
    target = pose(-math.pi / 2, 0.3155, 0.0085, -0.0585)
    model = BodyTiltModel.trimmed(P, TABLE1_T0, 1e-3)
    psi_eq = equilibrium_psi(P, target, model.m_trim_pitch)
    _, (j_p, _, k_arm) = arm_shares(P, target)
    inertia, stiffness = P.pitch_inertia + j_p, P.pitch_stiffness + k_arm
    omega_n = math.sqrt(stiffness / inertia)
    zeta = P.c_pitch / (2.0 * math.sqrt(stiffness * inertia))
    omega_d = omega_n * math.sqrt(1.0 - zeta**2)
    for _ in range(100):
        model.advance(0.01, target)
    decay = math.exp(-zeta * omega_n)
    exact = psi_eq * (1.0 - decay * (math.cos(omega_d)
                                     + zeta / math.sqrt(1.0 - zeta**2) * math.sin(omega_d)))
    assert model.psi == pytest.approx(exact, rel=2.2e-8)


@pytest.mark.parametrize(("along", "target", "moment"), [
    # d4 along the line: the hand (1 kg) moved 0.1575 m along it (Table 1, 10-15 s).
    (4, pose(-math.pi / 2, 0.3155, 0.0085, -0.001), -1.0 * 9.8 * 0.1575),
    # d1 along the line: arm and hand (5 kg) moved 0.178 m along it (Table 1, 5-10 s).
    (1, pose(-math.pi / 2, 0.3155, 0.1865, -0.1585), -5.0 * 9.8 * 0.178),
])
def test_static_pitch_under_a_known_moment(along: int, target: ArmInputs,
                                           moment: float) -> None:
    """At rest the pitch moment is −g Σ m l (l: the masses' offset along the line), so
    ψ = ΔM/(K_p + K_arm); the damped body settles there (80 s: the transient is below
    e^{-140}) and the along-line reading is slope + ψ. Measured: the equilibrium exact,
    the settled ψ to 5.6e-16 relative, the reading to 5.4e-15 deg; bounds 10x round-off."""
    params = dataclasses.replace(P, along_line_joint=along)
    model = BodyTiltModel.trimmed(params, TABLE1_T0, 1e-3)
    k_arm = arm_shares(params, target)[1][2]
    expected = moment / (params.pitch_stiffness + k_arm)
    assert equilibrium_psi(params, target, model.m_trim_pitch) == pytest.approx(expected,
                                                                                rel=2.2e-15)
    for _ in range(800):
        model.advance(0.1, target)
    assert model.psi == pytest.approx(expected, rel=5.6e-15)
    assert model.tilt == pytest.approx(params.slope_deg + math.degrees(expected), abs=5.4e-14)
    # The move is along the line: no static roll.
    assert equilibrium_phi(params, target, model.m_trim) == pytest.approx(0.0, abs=1e-15)


def test_the_roll_is_unchanged_when_nothing_moves_along_the_line() -> None:
    """d4 along the line: the roll does not see the pitch's parameters nor the hand's
    travel along the line, bit for bit. The numbers at 5 s of the Table-1 quintic fed
    every 0.01 s pin the roll (measured first with the former 1-DOF body before the
    pitch existed; re-measured with arm 2 a uniform rod, its own inertia m_arm l_arm²/12
    in the roll's inertia and moment, errata D4: φ 4.594e-4 -> 5.300e-4 rad; the
    solve_ivp reference gives 5.280e-4 there). With the hand in the arm's plane (y_base =
    d4 = 0) nothing pitches: ψ and the along-line reading stay exactly at 0 and the
    slope."""
    t = np.arange(501) * 0.01
    m = make_reference.motion(t, 5)

    def run(params: BodyParameters, d4: bool = True) -> BodyTiltModel:
        samples = [ArmInputs(*(JointSample(*m[j][:, k]) if d4 or j != "vertical"
                               else JointSample() for j in make_reference.JOINTS))
                   for k in range(t.size)]
        model = BodyTiltModel.trimmed(params, samples[0].at_rest(), 1e-3)
        for k in range(t.size - 1):
            model.advance(0.01, samples[k])
        return model

    shipped = run(P)
    assert shipped.phi == 0.0005299923307991421
    assert shipped.phi_dot == -0.005530904549563979
    other_pitch = run(dataclasses.replace(P, k_pitch_wheels=0.0, c_pitch=1.0,
                                          r_gyration_pitch=0.9, y_base=0.2), d4=False)
    assert (other_pitch.phi, other_pitch.phi_dot) == (shipped.phi, shipped.phi_dot)
    assert other_pitch.tilt_cross == shipped.tilt_cross
    flat = run(P, d4=False)
    assert (flat.psi, flat.psi_dot, flat.tilt) == (0.0, 0.0, P.slope_deg)
    assert flat.phi == shipped.phi


def test_the_two_readings_swap_the_axes() -> None:
    """d4 along the line (4): the lateral shift of Table 1 rolls the body by −2.115°
    and does not pitch it; d1 along the line (1): the same shift pitches it by
    −5·9.8·0.178/(K_p + K_arm) and the hand's travel d4 rolls it. Measured: −2.1148°
    (bound 5x), the closed forms to 2.2e-16 relative (bound 10x)."""
    lateral = pose(math.pi / 2, 0.4655, 0.1865, -0.1585)
    hand = pose(-math.pi / 2, 0.3155, 0.0085, -0.001)
    along_d4, along_d1 = (dataclasses.replace(P, along_line_joint=n) for n in (4, 1))
    trims = {n: trim_moments(p, TABLE1_T0) for n, p in ((4, along_d4), (1, along_d1))}
    assert math.degrees(equilibrium_phi(along_d4, lateral, trims[4][0])) == pytest.approx(
        -2.115, abs=1e-3)
    assert math.degrees(equilibrium_psi(along_d1, lateral, trims[1][1])) == pytest.approx(
        math.degrees(-5 * 9.8 * 0.178 / (P.pitch_stiffness + arm_shares(along_d1, lateral)[1][2])),
        rel=2.2e-15)
    assert equilibrium_phi(along_d1, hand, trims[1][0]) == pytest.approx(
        -9.8 * 0.1575 / (P.stiffness + arm_shares(along_d1, hand)[0][2]), rel=2.2e-15)
    # The arm's plane is the roll's plane (4) or the pitch's (1): its inertia J = Σ m
    # (x² + z²) goes to that axis.
    (j4, _, _), (jp4, _, _) = arm_shares(along_d4, TABLE1_T0)
    (j1, _, _), (jp1, _, _) = arm_shares(along_d1, TABLE1_T0)
    assert (j4, jp4) == (jp1, j1) and j4 != jp4


def test_quantize_rounds_to_the_nearest_step() -> None:
    assert quantize(10.26, 0.5) == 10.5 and quantize(10.24, 0.5) == 10.0
    assert quantize(-0.26, 0.5) == -0.5 and quantize(0.25, 0.5) == 0.5
    assert quantize(10.4, 1.0) == 10.0 and quantize(9.5, 1.0) == 10.0
    assert quantize(1.2345, 0.0) == 1.2345


def test_inclinometer_noise_is_seeded_and_of_the_given_spread() -> None:
    """One normal sample per axis per call of sample(): the same seed repeats the
    sequence, another seed does not; 20 000 samples of σ = 0.2° have a standard
    deviation within 2 % of it (measured 0.01 % and 0.3 %; its sampling error is 0.5 %)
    and a mean within 0.01° (measured 0.0011°, 0.0014° expected); the two axes draw
    different samples."""
    noisy = dataclasses.replace(P, sensor_noise=0.2, sensor_seed=7)

    def sequence(params: BodyParameters, n: int) -> list[tuple[float, float]]:
        sensor = Inclinometer(params)
        out = []
        for _ in range(n):
            sensor.sample()
            out.append(sensor.read(10.0, 0.0))
        return out

    first, again = sequence(noisy, 20000), sequence(noisy, 20000)
    assert first == again
    assert sequence(dataclasses.replace(noisy, sensor_seed=8), 10) != first[:10]
    along = [a - 10.0 for a, _ in first]
    cross = [c for _, c in first]
    assert statistics.stdev(along) == pytest.approx(0.2, rel=0.02)
    assert statistics.stdev(cross) == pytest.approx(0.2, rel=0.02)
    assert abs(statistics.fmean(along)) < 0.01 and along[:5] != cross[:5]
    exact = Inclinometer(P)
    exact.sample()
    assert exact.read(10.123456789, -0.5) == (10.123456789, -0.5)


def test_inclinometer_quantizes_the_absolute_reading() -> None:
    coarse = Inclinometer(dataclasses.replace(P, sensor_resolution=1.0))
    coarse.sample()
    assert coarse.read(10.49, -0.51) == (10.0, -1.0)
    assert coarse.read(10.5, 0.49) == (11.0, 0.0)


@pytest.mark.parametrize(("changes", "message"), [
    ({"I_pitch": 6.0}, "I_pitch = 6.0 kg.m2 is below m_body*l_body^2 = 9.6 kg.m2: a body of "
                       "m_body = 60.0 kg whose centre of mass hangs l_body = 0.4 m below the "
                       "line has at least that pitch inertia (set r_gyration_pitch instead, "
                       "or I_pitch >= m_body*l_body^2)"),
    ({"K_pitch": 200.0}, "K_pitch = 200.0 N.m/rad is below m_body*g*l_body = 235.2 N.m/rad, "
                         "the gravity stiffness of the hanging body in pitch (k_pitch_wheels "
                         "cannot be negative: set k_pitch_wheels instead, or K_pitch >= "
                         "m_body*g*l_body)"),
    ({"m_body": 0.0, "I_body": 1.0}, "m_body = 0.0 kg, l_body = 0.4 m, r_gyration_pitch = "
                                     "0.35 m and no I_pitch: the body has no pitch inertia"),
    ({"along_line_joint": 2}, "along_line_joint = 2 must be 4 (the hand joint d4 along the "
                              "line) or 1 (the lateral joint d1 along the line)"),
])
def test_an_impossible_pitch_is_refused(changes: dict, message: str) -> None:
    assert dataclasses.replace(P, **changes).impossibility() == message


# -- the slave, in-process -----------------------------------------------------------
@pytest.fixture()
def slave(slave_modules):
    from BodyTilt import BodyTilt

    return BodyTilt(instance_name="test", resources=str(FOLDER))


@pytest.mark.parametrize(("name", "value"), [
    ("I_pitch", 6.0), ("K_pitch", 100.0), ("I_pitch", -1.0), ("k_pitch_wheels", -1.0),
    ("c_pitch", -0.1), ("r_gyration_pitch", math.nan), ("y_base", math.inf),
    ("sensor_resolution", -0.1), ("sensor_noise", -1.0), ("along_line_joint", 3),
])
def test_the_slave_names_an_invalid_pitch_or_sensor_parameter(slave, name, value):
    from conforming_slave import ParameterError

    setattr(slave, name, value)
    with pytest.raises(ParameterError, match=f"^{name} "):
        slave.check_parameters()


def run_slave(slave, steps: int, changes: dict, inputs: dict | None = None
              ) -> list[tuple[float, ...]]:
    """(tilt, tilt_cross, phi, psi) after initialization and after each 10-ms step."""
    vr = {var.name: ref for ref, var in slave.vars.items()}
    for name, value in changes.items():
        setattr(slave, name, value)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    if inputs:
        slave.set_real([vr[n] for n in inputs], list(inputs.values()))
    outputs = [vr[n] for n in ("tilt", "tilt_cross", "phi", "psi")]
    rows = [tuple(slave.get_real(outputs))]
    for k in range(steps):
        slave.do_step(0.01 * k, 0.01)
        rows.append(tuple(slave.get_real(outputs)))
    return rows


def test_the_slave_selects_the_reading_and_reports_both_axes(slave_modules):
    """The lateral joint moving at 0.1 m/s²: with d4 along the line (4) the body rolls
    and the along-line reading stays at the slope; with d1 along the line (1) it
    pitches and the cross-line reading stays at 0."""
    from BodyTilt import BodyTilt

    accel = {"lateral.qdd": 0.1}
    rolls = run_slave(BodyTilt(instance_name="a", resources=str(FOLDER)), 30,
                      {"along_line_joint": 4}, accel)
    pitches = run_slave(BodyTilt(instance_name="b", resources=str(FOLDER)), 30,
                        {"along_line_joint": 1}, accel)
    assert rolls[0] == pitches[0] == (10.0, 0.0, 0.0, 0.0)
    assert rolls[-1][2] < -1e-4 and rolls[-1][3] == 0.0 and rolls[-1][0] == 10.0
    assert pitches[-1][3] < -1e-6 and pitches[-1][2] == 0.0 and pitches[-1][1] == 0.0
    assert pitches[-1][0] == pytest.approx(10.0 + math.degrees(pitches[-1][3]), abs=0.05)


def test_the_slave_noise_is_reproducible_and_quantized(slave_modules):
    from BodyTilt import BodyTilt

    noisy = {"sensor_noise": 0.3, "sensor_seed": 11, "sensor_resolution": 0.01}
    one, two = (run_slave(BodyTilt(instance_name=n, resources=str(FOLDER)), 50, noisy)
                for n in ("a", "b"))
    assert one == two
    other = run_slave(BodyTilt(instance_name="c", resources=str(FOLDER)), 50,
                      {**noisy, "sensor_seed": 12})
    assert [r[:2] for r in other] != [r[:2] for r in one]
    readings = [v for row in one for v in row[:2]]
    assert all(abs(v / 0.01 - round(v / 0.01)) < 1e-6 for v in readings)
    assert len(set(readings)) > 20 and all(row[2:] == (0.0, 0.0) for row in one)
