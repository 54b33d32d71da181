"""One arm: the drives feel the arm the body carries (docs/errata.md D4).

* The body's loads (Coriolis, centrifugal, reactions between the joints, the body's
  tilt and motion) against the monolithic reference's vector form, written
  independently (polar kinematics, cross products), at random states.
* The rotation's load inertia follows the stretch: the rod-and-hand layout, and the
  drive carrying P + k² J_load with its energy account closed.
* The body feeds back: a heavier body changes what the rotation drive needs.
"""

from __future__ import annotations

import math
import random
from pathlib import Path

import numpy as np
import pytest

from fmus.body_tilt.body_tilt_model import (
    ArmInputs,
    BodyParameters,
    BodyTiltModel,
    JointSample,
    gravity_loads,
    load_function,
    load_terms,
    rod_inertia,
    rotation_inertia,
    rotation_inertia_rate,
)
from fmus.joint_motor.joint_motor_control import Reference
from fmus.joint_motor.joint_motor_model import JointDrive
from fmus.joint_motor.joint_motor_plant import MotorParameters
from tests.support.ssp_helpers import load_script

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def reference_model():
    return load_script("make_arm2_reference_one_arm",
                       REPO / "ssp" / "reference" / "make_arm2_reference.py")


def _body(reference_model, **changes):
    """The reference's body of the shipped parameter sets, with ``changes``."""
    import dataclasses

    _, body, _ = reference_model.build_model(reference_model.load_parameters())
    return dataclasses.replace(body, **changes)


@pytest.mark.parametrize("along", [4, 1])
def test_the_loads_are_the_generalized_forces_of_the_reference(reference_model,
                                                                along: int) -> None:
    """The FMU's scalar loads equal the reference's vector form less the inertia each
    drive holds (measured worst 1.4e-14 in N·m and N over 300 random states)."""
    params = BodyParameters(y_base=0.05, z_base=0.02, along_line_joint=along)
    body = _body(reference_model, y_base=0.05, z_base=0.02, along_line_joint=along)
    loads = load_function(params)
    rng = random.Random(7)
    worst = 0.0
    for _ in range(300):
        q = (rng.uniform(-2, 2), rng.uniform(0.2, 0.5), rng.uniform(0, 0.2),
             rng.uniform(-0.2, 0))
        qd = tuple(rng.uniform(-1, 1) for _ in range(4))
        qdd = tuple(rng.uniform(-1, 1) for _ in range(4))
        beta = tuple(rng.uniform(-0.05, 0.05) for _ in range(3))
        gamma = tuple(rng.uniform(-0.05, 0.05) for _ in range(3))
        fmu = loads(*(v for j in range(4) for v in (q[j], qd[j], qdd[j])), *beta, *gamma)
        total = reference_model.joint_forces(body, q, qd, qdd, beta, gamma)
        own = (rotation_inertia(params, q[1]) * qdd[0], 5.0 * qdd[1], 5.0 * qdd[2],
               1.0 * qdd[3])
        worst = max(worst, *(abs(a - (b - c)) for a, b, c in zip(fmu, total, own)))
    assert worst <= 1.4e-13


def test_coriolis_centrifugal_and_reaction_terms_are_in_the_loads() -> None:
    """With the body at rest: rotation g cos θ M + 2 M d3' θ' − M d1'' sin θ; stretch
    m g sin θ − M θ'² + m d1'' cos θ (M = m_arm r_a + m_hand d3, m = m_arm + m_hand)."""
    p = BodyParameters()
    th, thd, d3, d3d, d1dd = 0.3, 0.5, 0.4, 0.05, 0.03
    lever = p.m_arm * (d3 - 0.5 * p.l_arm) + p.m_hand * d3
    mass = p.m_arm + p.m_hand
    rotation, stretch, _, _ = load_function(p)(th, thd, 0.2, d3, d3d, 0.01, 0.1, 0.02, d1dd,
                                               -0.1, 0.0, 0.0, 0, 0, 0, 0, 0, 0)
    gravity = gravity_loads(p, th, d3)
    assert rotation == pytest.approx(gravity[0] + 2 * lever * d3d * thd
                                     - lever * d1dd * math.sin(th), abs=1e-13)
    assert stretch == pytest.approx(gravity[1] - lever * thd**2
                                    + mass * d1dd * math.cos(th), abs=1e-13)


def test_a_tilted_body_turns_gravity_on_the_joints() -> None:
    """The arm vertical (θ2 = π/2) in a body rolled by β: the rotation holds
    M g sin β, the lateral joint m g sin β (first order in β)."""
    p = BodyParameters()
    beta, d3 = -0.037, 0.4655
    lever = p.m_arm * (d3 - 0.5 * p.l_arm) + p.m_hand * d3
    rotation, stretch, lateral, vertical = load_function(p)(
        math.pi / 2, 0, 0, d3, 0, 0, 0.1865, 0, 0, -0.001, 0, 0, beta, 0, 0, 0, 0, 0)
    assert rotation == pytest.approx(-lever * p.g * beta, rel=1e-12)
    assert lateral == pytest.approx((p.m_arm + p.m_hand) * p.g * beta, rel=1e-12)
    assert vertical == 0.0


def test_the_load_derivatives_follow_the_extrapolated_motion() -> None:
    """The stencil's rates and accelerations against a central difference of ±0.1 ms
    along the same motion (measured 1.9e-6 and 1.2e-6 relative: the ±1-ms stencil's
    truncation at these brisk rates, far below what extrapolating over a step costs)."""
    p = BodyParameters()
    loads = load_function(p)
    joints = ((0.3, 0.5, 0.2, 1.5), (0.4, 0.05, 0.01, 0.07), (0.1, 0.02, 0.03, -0.4),
              (-0.1, 0.01, 0.02, 0.0))
    body = (0.01, -0.02, 0.3, 0.001, 0.002, -0.5)
    now, rates, accelerations = load_terms(p)(joints, body)

    def at(s: float) -> tuple[float, ...]:
        values = []
        for q, v, a, j in joints:
            values += (q + s * (v + s * (a / 2 + s * j / 6)), v + s * (a + s * j / 2), a + s * j)
        b, bd, bdd, g, gd, gdd = body
        values += (b + s * (bd + s * bdd / 2), bd + s * bdd, bdd, g + s * (gd + s * gdd / 2),
                   gd + s * gdd, gdd)
        return loads(*values)

    h = 1e-4
    for k in range(4):
        rate = (at(h)[k] - at(-h)[k]) / (2 * h)
        acc = (at(h)[k] - 2 * at(0.0)[k] + at(-h)[k]) / h**2
        assert rates[k] == pytest.approx(rate, rel=1.9e-5)
        assert accelerations[k] == pytest.approx(acc, rel=1.2e-5)
        assert now[k] == at(0.0)[k]


def test_the_rotation_inertia_is_the_rod_and_the_hand() -> None:
    p = BodyParameters()
    assert rod_inertia(p) == pytest.approx(4.0 * 0.47**2 / 12)
    assert rotation_inertia(p, 0.3155) == pytest.approx(0.19909458, abs=1e-8)
    assert rotation_inertia(p, 0.4655) == pytest.approx(0.50284458, abs=1e-8)
    h = 1e-6
    numeric = (rotation_inertia(p, 0.4 + h) - rotation_inertia(p, 0.4 - h)) / (2 * h)
    assert rotation_inertia_rate(p, 0.4, 0.05) == pytest.approx(numeric * 0.05, rel=1e-9)


def test_the_body_gives_its_loads_from_the_last_steps_accelerations() -> None:
    """BodyTiltModel.drive_loads reads the accelerations it is given, not those of the
    inputs of the step: the rotation's load moves with the lateral joint's acceleration
    it is handed (the reaction −M d1'' sin θ)."""
    p = BodyParameters()
    model = BodyTiltModel.trimmed(p, ArmInputs(JointSample(-math.pi / 2),
                                               JointSample(0.3155), JointSample(0.0085),
                                               JointSample(-0.1585)), 1e-3)
    calm = ArmInputs(JointSample(0.2, 0.1), JointSample(0.35), JointSample(0.05, 0.0, 0.0),
                     JointSample(-0.1585))
    pushed = ArmInputs(JointSample(0.2, 0.1), JointSample(0.35), JointSample(0.05, 0.0, 0.2),
                       JointSample(-0.1585))
    zero = (0.0, 0.0, 0.0, 0.0)
    assert model.drive_loads(pushed, zero)[0][0] != model.drive_loads(calm, zero)[0][0]


def _drive(p: MotorParameters) -> JointDrive:
    return JointDrive(p, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                      theta0=0.0)


def test_a_drive_carrying_a_varying_inertia_keeps_its_energy_account() -> None:
    """The load inertia grows step by step while the arm turns: the balance closes to
    round-off (measured 1e-15 J) because ½ ΔP ω² is booked as work on the load (with no
    load torque the only work there is), and the holds follow the inertia."""
    motor = MotorParameters(P=5e-4, Q=0.0, K_M=1.0, K_a=1.0, R=1.0, L=0.1, k=1.0)
    drive = _drive(motor)
    drive.carry(0.2)
    booked = 0.0
    for n in range(200):
        t = n * 0.01
        omega, before = drive.x[1], drive.params.P
        drive.carry(0.2 + 0.001 * n)
        booked -= 0.5 * (drive.params.P - before) * omega * omega
        drive.advance(t, 0.01, 0.0, Reference(0.5 * t * t, t, 1.0, 0.0, t), 0.0, 0.0, 0.0)
    assert drive.inertia_updates == 200
    assert drive.params.P == pytest.approx(5e-4 + 0.2 + 0.199)
    assert drive.energy_load == pytest.approx(booked, rel=1e-12) and booked < -1e-3
    assert abs(drive.energy_residual()) <= 1e-13


def test_a_drive_on_a_heavier_load_draws_more_current() -> None:
    """The same plan on 0.2 and 0.5 kg·m²: the current follows the inertia (the
    controller knows it: the feedforward P α)."""
    currents = []
    for inertia in (0.2, 0.5):
        drive = _drive(MotorParameters(P=5e-4, Q=0.0, K_M=1.0, K_a=1.0, R=1.0, L=0.1,
                                       k=1.0))
        drive.carry(inertia)
        for n in range(50):
            t = n * 0.01
            drive.advance(t, 0.01, 0.0, Reference(0.5 * t * t, t, 1.0, 0.0, t), 0.0, 0.0,
                          0.0)
        currents.append(drive.x[2])
    assert currents[1] / currents[0] == pytest.approx(0.5005 / 0.2005, rel=2e-3)


def test_an_unchanged_inertia_costs_nothing() -> None:
    drive = _drive(MotorParameters(P=5e-4, Q=0.0, K_M=1.0, K_a=1.0, R=1.0, L=0.1, k=1.0))
    drive.carry(0.2)
    stepper = drive.stepper
    drive.carry(0.2 + 1e-8)  # within INERTIA_STEP of the shaft's 0.2005 kg·m²
    assert drive.stepper is stepper and drive.inertia_updates == 1


@pytest.mark.integration
def test_the_body_feeds_back_into_the_rotation_drive(arm2_ssp: Path) -> None:
    """A heavier body rolls less under the same arm, so the rotation drive's peak
    current and its hold at the end (the vertical arm in the rolled body) change; with
    the pose's loads (load_model 0) the body cannot change them."""
    from orchestrator.observers import Recorder
    from orchestrator.run import run_ssp
    from orchestrator.settings import RunSettings

    def run(*overrides: tuple[str, str]) -> np.ndarray:
        recorder = Recorder()
        run_ssp(arm2_ssp, RunSettings(stop_time=6.0, overrides=overrides,
                                       variables=("rotation.i", "body.phi")), [recorder])
        return recorder.array()

    light, heavy = run(), run(("body.m_body", "90"))
    # measured 3.9e-3 A at 6 s (the vertical arm held in a body that rolled less)
    assert abs(light["rotation.i"][-1] - heavy["rotation.i"][-1]) > 1e-3
    assert abs(light["body.phi"][-1]) > abs(heavy["body.phi"][-1])
    paper = (("body.load_model", "0"), ("rotation.P", "1.105"))
    light, heavy = run(*paper), run(*paper, ("body.m_body", "90"))
    assert np.array_equal(light["rotation.i"], heavy["rotation.i"])


def test_a_controller_with_its_own_model_carries_the_same_load_inertia() -> None:
    """A drive whose controller believes another motor (here another inertia) adds the
    load inertia to that belief, not to the plant's, and designs its law on it; the
    plant carries its own P plus the load."""
    from fmus.joint_motor.joint_motor_control import DriveGains

    plant = MotorParameters(P=5e-4, Q=0.0, K_M=1.0, K_a=1.0, R=1.0, L=0.1, k=1.0)
    believed = MotorParameters(P=2e-3, Q=0.0, K_M=1.0, K_a=1.0, R=1.0, L=0.1, k=1.0)
    drive = JointDrive(plant, mode=1, u_max=24.0, bandwidth=50.0, control_period=1e-3,
                       controller=believed)
    drive.carry(0.3)
    assert drive.params.P == pytest.approx(5e-4 + 0.3)
    assert drive.model.P == pytest.approx(2e-3 + 0.3)
    assert drive.model is not drive.params and drive.model_stepper is not drive.stepper
    assert drive.gains == DriveGains.pole_placement(drive.model, 50.0)
    assert drive.governor.params is drive.model


def test_a_plant_model_drive_shares_its_stepper_after_carrying() -> None:
    """Without a model of its own the controller is the plant, inertia included, and
    its virtual motor steps with the plant's holds (no second stepper)."""
    drive = _drive(MotorParameters(P=5e-4, Q=0.0, K_M=1.0, K_a=1.0, R=1.0, L=0.1, k=1.0))
    drive.carry(0.3)
    assert drive.model is drive.params and drive.model_stepper is drive.stepper
    # Within INERTIA_STEP of the shaft's inertia nothing is taken; just beyond, it is.
    step = JointDrive.INERTIA_STEP * drive.params.P
    drive.carry(0.3 + 0.5 * step)
    assert drive.inertia_updates == 1
    drive.carry(0.3 + 2.0 * step)
    assert drive.inertia_updates == 2
