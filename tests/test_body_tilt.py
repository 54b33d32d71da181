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

FOLDER = Path(__file__).resolve().parents[1] / "fmus" / "body_tilt"
P = BodyParameters()
TABLE1_T0 = ArmInputs(JointSample(-math.pi / 2), JointSample(0.3155), JointSample(0.0085),
                      JointSample(-0.1585))
DIRECT = ("end.x", "end.y", "end.z", "load.rotation", "load.stretch", "tau_load.rotation",
          "tau_load.stretch")
# Tolerances on the states, relative to the signal's range over 0-15 s. The FMU sees
# the inputs only every 0.01 s and holds qdd over the step; the moment of the arm's
# acceleration is therefore first-order in h (measured: 4.9e-4 for phi and tilt,
# 1.6e-3 for phi_dot at h = 0.01 s; it halves with h, see the convergence test).
STATE_TOLERANCE = {"phi": 2e-3, "tilt": 2e-3, "phi_dot": 5e-3}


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


def test_static_moment_only_from_hand_position_along_the_line():
    # At rest only the gravity moment m g y_p remains: the arm (y = 0) and the
    # rotation/stretch/lateral joints do not change it; the hand's d4 does.
    base = trim_moment(P, TABLE1_T0)
    assert base == pytest.approx(P.g * (P.m_arm * P.y_base + P.m_hand * (P.y_base - 0.1585)))
    assert trim_moment(P, pose(0.7, 0.45, 0.18, -0.1585)) == pytest.approx(base, abs=1e-13)
    moved = trim_moment(P, pose(-math.pi / 2, 0.3155, 0.0085, -0.001))
    assert moved - base == pytest.approx(P.m_hand * P.g * 0.1575)


def test_dynamic_moment_matches_finite_differences_of_the_mass_positions():
    """ΣM of a moving arm = Σ m [y (x'' + g) − x y''] with x'', y'' by differences."""
    def joints(t):
        return (0.3 + 0.8 * t + 0.4 * t * t, 0.35 + 0.1 * t - 0.05 * t * t,
                -0.1 + 0.02 * t + 0.3 * t * t)

    def positions(t):
        th, d3, d4 = joints(t)
        r_arm = d3 - P.l_arm / 2
        return ((-P.h_base + r_arm * math.sin(th), P.y_base),
                (-P.h_base + d3 * math.sin(th), P.y_base + d4))

    t, h = 0.4, 1e-4
    th, d3, d4 = joints(t)
    arm = ArmInputs(JointSample(th, 0.8 + 0.8 * t, 0.8), JointSample(d3, 0.1 - 0.1 * t, -0.1),
                    JointSample(0.0), JointSample(d4, 0.02 + 0.6 * t, 0.6))
    expected = 0.0
    for mass, now, before, after in zip((P.m_arm, P.m_hand), positions(t), positions(t - h),
                                        positions(t + h), strict=True):
        xdd = (after[0] - 2 * now[0] + before[0]) / h**2
        ydd = (after[1] - 2 * now[1] + before[1]) / h**2
        expected += mass * (now[1] * (xdd + P.g) - now[0] * ydd)
    assert body_moment(P, arm) == pytest.approx(expected, rel=1e-6)


def test_pitch_equilibrium_at_rest():
    model = BodyTiltModel.trimmed(P, TABLE1_T0, 1e-3)
    target = pose(math.pi / 2, 0.4655, 0.1865, -0.001)
    phi_eq = equilibrium_phi(P, target, model.m_trim)
    assert phi_eq == pytest.approx((trim_moment(P, target) - model.m_trim) / P.K_body)
    assert phi_eq == pytest.approx(P.m_hand * P.g * 0.1575 / P.K_body)
    # The equilibrium state is a fixed point of the ODE ...
    equilibrium = (phi_eq, 0.0, P.slope_deg + math.degrees(phi_eq))
    moment = trim_moment(P, target) - model.m_trim
    assert derivatives(P, equilibrium, moment) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    # ... and the damped body settles there (ζ ≈ 0.1, decay e^{-0.625 t}).
    for _ in range(400):
        model.advance(0.1, target)
    assert model.phi == pytest.approx(phi_eq, rel=1e-9)
    assert model.phi_dot == pytest.approx(0.0, abs=1e-11)
    assert model.tilt == pytest.approx(P.slope_deg + math.degrees(phi_eq), rel=1e-12)


def test_step_response_matches_the_analytic_solution():
    """A step of the static moment: φ(t) of the damped oscillator in closed form."""
    params = dataclasses.replace(P, T_sensor=0.05)
    model = BodyTiltModel.trimmed(params, TABLE1_T0, 1e-3)
    target = pose(-math.pi / 2, 0.3155, 0.0085, 0.0)
    phi_eq = equilibrium_phi(params, target, model.m_trim)
    omega_n = math.sqrt(params.K_body / params.I_body)
    zeta = params.c_body / (2.0 * math.sqrt(params.K_body * params.I_body))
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
        assert model.state == (0.0, 0.0, P.slope_deg)
        for _ in range(100):
            model.advance(0.01, arm)
        assert model.phi == 0.0
        assert model.phi_dot == 0.0
        assert model.tilt == P.slope_deg


def test_inputs_are_extrapolated_with_constant_acceleration():
    joint = JointSample(1.0, 2.0, 4.0).at(0.5)
    assert (joint.q, joint.qd, joint.qdd) == (1.0 + 1.0 + 0.5, 4.0, 4.0)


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


def test_reference_trajectory_meets_table_1():
    for joint, values in make_reference.VIA_VALUES.items():
        q, qd, qdd = make_reference.joint_motion(joint, make_reference.VIA_TIMES)
        assert q == pytest.approx(values, abs=1e-12)
        assert np.max(np.abs(qd)) < 1e-12 and np.max(np.abs(qdd)) < 1e-12


# -- the slave class, in-process ---------------------------------------------------
@pytest.fixture()
def slave(slave_modules):
    from BodyTilt import BodyTilt

    return BodyTilt(instance_name="test", resources=str(FOLDER))


def test_direct_outputs_follow_the_inputs_before_any_step(slave):
    vr = {var.name: ref for ref, var in slave.vars.items()}

    def get(name):
        return slave.get_real([vr[name]])[0]

    assert get("end.x") == pytest.approx(-0.3155)
    assert get("tilt") == 10.0 and get("phi") == 0.0
    slave.set_real([vr["rotation.q"], vr["stretch.q"]], [0.0, 0.4])
    assert get("end.x") == 0.0 and get("end.z") == pytest.approx(0.4085)
    assert get("load.rotation") == pytest.approx(P.g * (4.0 * (0.4 - 0.235) + 0.4))
    assert get("tau_load.stretch") == 0.0


@pytest.mark.parametrize(("name", "value"), [
    ("m_arm", 0.0), ("m_hand", -1.0), ("l_arm", 0.0), ("I_body", 0.0), ("T_sensor", 0.0),
    ("max_internal_step", 0.0), ("K_body", -1.0), ("c_body", -0.1), ("g", -9.8),
    ("slope_deg", 90.0), ("slope_deg", -95.0), ("slope_deg", math.nan),
    ("h_base", math.inf), ("k_stretch", math.nan), ("y_base", -math.inf),
])
def test_invalid_parameters_are_named(slave, name, value):
    from arm2_fmi import ParameterError

    setattr(slave, name, value)
    with pytest.raises(ParameterError, match=f"^{name} "):
        slave.check_parameters()


def test_valid_edge_parameters_are_accepted(slave):
    slave.K_body = 0.0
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
                      for s in ("q", "qd", "qdd")}
    deps = {o.variable.name: {d.name for d in o.dependencies} for o in md.outputs}
    pose = {"rotation.q", "stretch.q"}
    assert deps == {
        "tilt": set(), "phi": set(), "phi_dot": set(),
        "end.x": pose, "end.y": {"vertical.q"}, "end.z": pose | {"lateral.q"},
        "load.rotation": pose, "load.stretch": pose,
        "tau_load.rotation": pose, "tau_load.stretch": pose,
    }
    units = {n: v.unit for n, v in variables.items()}
    assert units["tilt"] == "deg" and units["tau_load.stretch"] == "N.m"
    assert units["k_stretch"] == "m/rad" and units["k_rotation"] is None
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
    for name in DIRECT:
        # fmpy records the outputs after doStep(t - h, h) and before it sets the inputs
        # of time t: a direct-feedthrough output in row k is that of the inputs at
        # t[k - 1]. Row 0 is sampled after initialization with the inputs of t = 0.
        span = np.ptp(ref[name])
        assert abs(result[name][0] - ref[name][0]) <= 1e-12 * span, name
        error = np.max(np.abs(result[name][1:] - ref[name][:-1]))
        assert error <= 1e-12 * span, (name, error / span)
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
    out_refs = [vr["phi"], vr["tilt"]]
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
                       for i, n in enumerate(("phi", "tilt"))])
    coarse, fine = np.array(errors[0]), np.array(errors[1])
    assert np.all(coarse <= np.array([STATE_TOLERANCE["phi"], STATE_TOLERANCE["tilt"]]))
    assert np.all(fine / coarse == pytest.approx(0.5, abs=0.1))


@pytest.mark.integration
@pytest.mark.parametrize(("name", "value"), [
    ("m_arm", 0.0), ("K_body", -1.0), ("slope_deg", math.nan), ("T_sensor", 0.0),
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
