"""JointMotor: model equations in-process, and the built FMU through fmpy."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv
from fmpy.validation import validate_fmu
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm as scipy_expm

from fmus.joint_motor import make_reference as ref
from fmus.joint_motor.joint_motor_control import DriveGains, Reference
from fmus.joint_motor.joint_motor_model import JointDrive
from fmus.joint_motor.joint_motor_plant import ExactStepper, MotorParameters, SampleGrid, expm

HERE = Path(ref.__file__).resolve().parent


def relative_error(value: np.ndarray, expected: np.ndarray) -> float:
    """Largest deviation relative to the range of the expected signal."""
    scale = max(float(np.max(np.abs(expected))), 1e-300)
    return float(np.max(np.abs(value - expected))) / scale


# -- model, in-process ------------------------------------------------------------

@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-50, 50), min_size=16, max_size=16))
def test_expm_matches_scipy(entries: list[float]) -> None:
    a = [entries[r * 4:(r + 1) * 4] for r in range(4)]
    expected = scipy_expm(np.array(a))
    assert np.allclose(expm(a), expected, rtol=1e-11, atol=1e-11 * np.max(np.abs(expected)))


def test_exact_stepper_composes() -> None:
    """Two holds of h/2 equal one hold of h: the discretisation is exact."""
    params = MotorParameters(P=1.105, Q=0.3, K_M=1.0, K_a=0.5, R=1.0, L=0.1, k=1.0)
    stepper = ExactStepper(params, SampleGrid(0.0, 1e-3))
    x0, u = [0.1, -2.0, 3.0], (24.0, 0.7)
    once = stepper.step(x0, u, 0.37)
    twice = stepper.step(stepper.step(x0, u, 0.185), u, 0.185)
    assert np.allclose(once, twice, rtol=1e-13, atol=1e-13)
    # The same with holds that are not whole periods (closed form, no exponential).
    thrice = stepper.step(stepper.step(stepper.step(x0, u, 0.1234), u, 0.2), u, 0.0466)
    assert np.allclose(once, thrice, rtol=1e-13, atol=1e-13)
    assert stepper.exponentials == 3 and stepper.closed_forms == 2


def test_pole_placement_gives_quadruple_pole() -> None:
    params = MotorParameters(P=5.3125e-4, Q=0.0, K_M=1.0, K_a=0.5, R=1.0, L=0.1, k=2.5e-3)
    lam = 50.0
    g = DriveGains.pole_placement(params, lam)
    # Closed loop of the deviation dynamics with state [theta, omega, i, integral].
    a = np.array([
        [0, 1, 0, 0],
        [0, 0, params.K_M / params.P, 0],
        [-g.k_theta / params.L, -(params.K_a + g.k_omega) / params.L,
         -(params.R + g.k_current) / params.L, -g.k_integral / params.L],
        [1, 0, 0, 0],
    ])
    poly = np.poly(a)
    assert np.allclose(poly, np.poly([-lam] * 4), rtol=1e-9)


def _track(params: MotorParameters, q0: float, qf: float, tau_load: float = 0.0,
           comm_step: float = 1e-3, u_max: float = 24.0) -> tuple[float, float]:
    """Track one quintic segment over 5 s; return max |error| and max |U|."""
    drive = JointDrive(params, mode=1, u_max=u_max, bandwidth=50.0, control_period=1e-3,
                       theta0=q0 / params.k)
    drive.hold_at_rest(tau_load)
    worst_error, worst_u, t = 0.0, 0.0, 0.0
    n = int(round(6.0 / comm_step))
    for step in range(n):
        t = step * comm_step
        q_r = ref.quintic(np.array([t]), 0.0, 5.0, q0, qf)[0]
        drive.advance(t, comm_step, 0.0, Reference(*q_r, t0=t), tau_load)
        expected = ref.quintic(np.array([t + comm_step]), 0.0, 5.0, q0, qf)[0, 0]
        worst_error = max(worst_error, abs(params.k * drive.x[0] - expected))
        worst_u = max(worst_u, abs(drive.u_applied))
    return worst_error, worst_u


@pytest.mark.parametrize("comm_step", [1e-3, 1e-2])
def test_servo_tracks_rotation_quintic(comm_step: float) -> None:
    params = MotorParameters(P=1.105, Q=0.0, K_M=1.0, K_a=0.5, R=1.0, L=0.1, k=1.0)
    error, u_peak = _track(params, -math.pi / 2, math.pi / 2, comm_step=comm_step)
    assert error < 1e-4  # rad
    assert u_peak <= 24.0


def test_servo_tracks_stretch_against_constant_load() -> None:
    params = MotorParameters(P=5.3125e-4, Q=0.0, K_M=1.0, K_a=0.5, R=1.0, L=0.1, k=2.5e-3)
    error, u_peak = _track(params, 0.3155, 0.4655, tau_load=0.1225)
    assert error < 1e-5  # m
    assert u_peak <= 24.0


def test_servo_saturates_and_recovers() -> None:
    """With U_max too small to follow, the governor drives at its budget 0.9·U_max
    (never at the clip), then the joint settles on the target."""
    params = MotorParameters(P=1.105, Q=0.0, K_M=1.0, K_a=0.5, R=1.0, L=0.1, k=1.0)
    drive = JointDrive(params, mode=1, u_max=2.0, bandwidth=20.0, control_period=1e-3,
                       window=1e-3)
    target = Reference(q=1.0)
    voltages = []
    for step in range(20000):
        drive.advance(step * 1e-3, 1e-3, 0.0, target, 0.0)
        voltages.append(drive.u_applied)
    assert max(abs(v) for v in voltages) == pytest.approx(0.9 * 2.0, abs=1e-12)
    assert abs(drive.x[0] - 1.0) < 1e-6  # anti-windup: settles without a large overshoot


def test_voltage_mode_is_independent_of_step() -> None:
    params = MotorParameters(P=5.0, Q=-19.6, K_M=1.0, K_a=0.5, R=1.0, L=0.1, k=2.5)
    results = []
    for h in (1e-3, 0.25, 1.0):
        drive = JointDrive(params, mode=0, u_max=24.0, bandwidth=50.0, control_period=1e-3)
        for step in range(int(round(2.0 / h))):
            drive.advance(step * h, h, 24.0, Reference(), 0.0)
        results.append(drive.x)
    assert np.allclose(results[0], results[1], rtol=1e-11)
    assert np.allclose(results[0], results[2], rtol=1e-11)


# -- the built FMU through fmpy --------------------------------------------------------



@pytest.fixture(scope="module")
def joint_motor_fmu(fmu_dir: Path) -> str:
    """The revolute build (the rotation joint's; the model is the same in both)."""
    return str(fmu_dir / "JointMotorRevolute.fmu")


@pytest.mark.integration
@pytest.mark.parametrize("model", ["JointMotorRevolute", "JointMotorPrismatic"])
def test_fmu_is_valid(fmu_dir: Path, model: str) -> None:
    assert validate_fmu(str(fmu_dir / f"{model}.fmu")) == []


@pytest.mark.integration
@pytest.mark.parametrize("joint", list(ref.PAPER_SET))
@pytest.mark.parametrize("step", [1e-3, 1e-2, 0.1, 1.0])
def test_voltage_mode_matches_matrix_exponential(fmu_dir: Path, joint: str,
                                                 step: float) -> None:
    """Eq. (15)-(19), paper set, 24 V: relative error <= 1e-9 at every step size."""
    reference = read_csv(str(HERE / f"JointMotor_{joint}_ref.csv"))
    par = ref.PAPER_SET[joint]
    result = simulate_fmu(
        str(fmu_dir / ref.FMU_OF_JOINT[joint]), stop_time=ref.STOP_TIME, step_size=step,
        output_interval=step,
        start_values={"mode": 0, "U": ref.U_PAPER, "P": par["P"], "Q": par["Q"],
                      "k": par["k"], "U_max": 100.0, **ref.MOTOR},
        output=["theta", "omega", "i"],
    )
    assert len(result) == round(ref.STOP_TIME / step) + 1
    ref_index = {round(t, 9): n for n, t in enumerate(reference["time"])}
    pairs = [(n, ref_index[round(t, 9)]) for n, t in enumerate(result["time"])
             if round(t, 9) in ref_index]
    assert len(pairs) == min(len(result), len(reference))
    mine, theirs = (list(x) for x in zip(*pairs))
    for name in ("theta", "omega", "i"):
        expected = reference[name][theirs]
        assert relative_error(result[name][mine], expected) <= 1e-9, name


@pytest.mark.integration
def test_servo_mode_matches_sampled_data_reference(joint_motor_fmu: str) -> None:
    inputs = read_csv(str(HERE / "JointMotor_servo_in.csv"))
    reference = read_csv(str(HERE / "JointMotor_servo_ref.csv"))
    p = ref.SERVO
    result = simulate_fmu(
        joint_motor_fmu, stop_time=ref.SERVO_STOP, step_size=p["control_period"],
        output_interval=p["control_period"], input=inputs,
        start_values={"mode": 1, "P": p["P"], "Q": p["Q"], "k": p["k"],
                      "U_max": p["U_max"], "bandwidth": p["bandwidth"],
                      "control_period": p["control_period"], **ref.PHYSICAL_ROTATION_MOTOR},
        output=["theta", "omega", "i", "U_applied"],
    )
    index = {round(t, 9): n for n, t in enumerate(result["time"])}
    rows = [index[round(t, 9)] for t in reference["time"]]
    for name in ("theta", "omega", "i", "U_applied"):
        assert relative_error(result[name][rows], reference[name]) <= 1e-9, name


@pytest.mark.integration
def test_governed_servo_matches_sampled_data_reference(joint_motor_fmu: str) -> None:
    """pi rad in 0.8 s, far beyond U_max: clamping within the window, then the governor,
    the hand-back and the saturation outputs against the independent simulation of
    make_reference.py. Measured relative errors (of each signal's range): theta 4.0e-14,
    omega 2.0e-14, i 3.4e-13, U_applied 7.7e-13, the times and peaks <= 1.8e-16."""
    inputs = read_csv(str(HERE / "JointMotor_governed_in.csv"))
    reference = read_csv(str(HERE / "JointMotor_governed_ref.csv"))
    p = ref.SERVO
    result = simulate_fmu(
        joint_motor_fmu, stop_time=ref.GOVERNED_STOP, step_size=p["control_period"],
        output_interval=p["control_period"], input=inputs,
        start_values={**{name: p[name] for name in ("P", "Q", "k", "U_max", "bandwidth",
                                                    "control_period", "K_M", "K_a")},
                      **ref.GOVERNED_DRIVE},
        output=list(ref.GOVERNED_COLUMNS),
    )
    index = {round(t, 9): n for n, t in enumerate(result["time"])}
    rows = [index[round(t, 9)] for t in reference["time"]]
    # The case exercises the clamping (the voltage clipped) and the governor.
    assert reference["saturation_time"][-1] > 0.01
    assert reference["regeneration_time"][-1] > 1.0
    for name in ref.GOVERNED_COLUMNS:
        assert relative_error(result[name][rows], reference[name]) <= 4e-12, name


@pytest.mark.integration
@pytest.mark.parametrize(("name", "value"), [
    ("L", 0.0), ("L", -0.1), ("R", -1.0), ("P", float("nan")), ("k", 0.0),
    ("mode", 2), ("control_period", 0.0),
])
def test_invalid_parameter_fails_initialization(joint_motor_fmu: str, name: str,
                                                value: float) -> None:
    messages: list[str] = []

    def logger(*args: object) -> None:
        messages.append(args[-1].decode() if isinstance(args[-1], bytes) else str(args[-1]))

    with pytest.raises(Exception, match="fmi2ExitInitializationMode"):
        simulate_fmu(joint_motor_fmu, stop_time=0.1, start_values={name: value},
                     debug_logging=True, logger=logger)
    assert any(m.startswith(f"invalid parameter: {name} ") for m in messages), messages
