"""The arm2 system (ssp/arm2) against the monolithic reference and the
tracking requirements.

The co-simulation runs once per module at the SSD's default settings (Jacobi with the
second-order coupling, communication step 10 ms; the drives sample every 1 ms inside
it) and once with the cubic plan (``planner.order=3``). Every tolerance is at most
10x the error measured, which is in the comment next to it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

from orchestrator.observers import Recorder
from orchestrator.run import RunSettings, simulate
from tests.ssp_helpers import load_script

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[1]
REFERENCE_DIR = REPO / "ssp" / "reference"
REFERENCE_CSV = REFERENCE_DIR / "arm2_ref.csv"

JOINTS = ("rotation", "stretch", "lateral", "vertical")
# Table 1 (errata E1: mm -> m) at the via times 0, 5, 10, 15 s.
VIA_TIMES = (0.0, 5.0, 10.0, 15.0)
TABLE_1 = {
    "rotation": (-math.pi / 2, math.pi / 2, math.pi / 2, math.pi / 2),
    "stretch": (0.3155, 0.4655, 0.4655, 0.4655),
    "lateral": (0.0085, 0.0085, 0.1865, 0.1865),
    "vertical": (-0.1585, -0.1585, -0.1585, -0.0010),
}
U_MAX = 24.0  # V, paper / parameters/physical/<joint>.ssv
PLANS = ("quintic", "cubic")
# Every tolerance below is at most 10x the error measured at the SSD's default settings
# (and --set planner.order=3 for the cubic plan); the measured figure is in the comment.
# The requirement (tracking within 1e-3 rad / 1e-4 m) is far looser: these catch drift.
# Tracking max |q - planned q| over 0-15 s, rotation [rad] and prismatic joints [m].
TRACKING = {
    "quintic": {"rotation": 2.2e-5,   # measured 2.21e-6
                "stretch": 1.1e-6,    # measured 1.17e-7
                "lateral": 5.7e-7,    # measured 5.71e-8
                "vertical": 5.2e-7},  # measured 5.25e-8
    "cubic": {"rotation": 3.5e-4,     # measured 3.59e-5
              "stretch": 1.7e-5,      # measured 1.79e-6
              "lateral": 2.1e-5,      # measured 2.13e-6
              "vertical": 1.8e-5},    # measured 1.89e-6
}
# The planner's output against the closed form of Table 1's quintic: round-off.
PLANNER_ROUNDOFF = {"rotation": 5.3e-14,   # measured 5.33e-15
                    "stretch": 2.7e-15,    # measured 2.78e-16
                    "lateral": 2.5e-15,    # measured 2.50e-16
                    "vertical": 2.5e-15}   # measured 2.50e-16
# At rest at 5, 10, 15 s: max |q - Table 1| and max |qd| (rad, rad/s or m, m/s).
REST_POSITION = {
    "quintic": {"rotation": 2.2e-6,   # measured 2.24e-7
                "stretch": 4.7e-7,    # measured 4.77e-8
                "lateral": 5.6e-7,    # measured 5.66e-8
                "vertical": 5.2e-7},  # measured 5.25e-8
    "cubic": {"rotation": 1.4e-5,     # measured 1.44e-6
              "stretch": 1.1e-7,      # measured 1.11e-8
              "lateral": 1.2e-7,      # measured 1.25e-8
              "vertical": 1.1e-7},    # measured 1.16e-8
}
REST_SPEED = {
    "quintic": {"rotation": 2.7e-5,   # measured 2.70e-6
                "stretch": 6.1e-7,    # measured 6.13e-8
                "lateral": 7.2e-7,    # measured 7.24e-8
                "vertical": 6.7e-7},  # measured 6.72e-8
    "cubic": {"rotation": 6.8e-6,     # measured 6.84e-7
              "stretch": 1.1e-7,      # measured 1.17e-8
              "lateral": 6.4e-11,     # measured 6.48e-12
              "vertical": 6.0e-11},   # measured 6.02e-12
}

# Co-simulation (defaults) vs monolithic reference: column -> (measured max |error|
# over the 1501 instants of the 0.01-s grid, tolerance). Tolerance = 4.5-10x the
# measured error; the lateral and vertical joints carry no load and are coupled one way
# only (planner -> drive, exact for the quintic with the planner's snap and crackle):
# their error is round-off of two different integrators (10x).
SYSTEM_TOLERANCE = {
    "rotation.q": (6.45e-11, 3.3e-10),
    "rotation.qd": (3.09e-09, 1.6e-08),
    "rotation.i": (1.65e-06, 8.3e-06),
    "rotation.U_applied": (4.44e-05, 0.00023),
    "stretch.q": (6.76e-13, 3.4e-12),
    "stretch.qd": (1.82e-10, 9.1e-10),
    "stretch.i": (3.81e-08, 2e-07),
    "stretch.U_applied": (1e-06, 5e-06),
    "lateral.q": (3.61e-16, 3.7e-15),
    "lateral.qd": (1.87e-14, 1.9e-13),
    "lateral.i": (3.11e-13, 3.2e-12),
    "lateral.U_applied": (7.88e-12, 7.9e-11),
    "vertical.q": (1.67e-16, 1.7e-15),
    "vertical.qd": (6.38e-15, 6.4e-14),
    "vertical.i": (2.48e-13, 2.5e-12),
    "vertical.U_applied": (6.32e-12, 6.4e-11),
    "body.tilt": (7.67e-07, 3.9e-06),  # the along-line reading (pitch), d4 along the line
    "body.tilt_cross": (1.55e-05, 7.8e-05),  # the cross-line reading (roll)
    "body.psi": (1.87e-08, 9.4e-08),
    "body.phi": (5.11e-07, 2.6e-06),
    "body.end.x": (5.84e-12, 3e-11),
    "body.end.y": (1.67e-16, 1.7e-15),
    "body.end.z": (3e-11, 1.5e-10),
    "body.load.rotation": (8.78e-10, 4.4e-09),
    "body.load.stretch": (6.96e-10, 3.5e-09),
    "rotation.E_electrical": (1.43e-05, 7.2e-05),
    "rotation.E_copper": (1.33e-05, 6.7e-05),
    "rotation.E_mechanical": (9.06e-07, 4.6e-06),
    "stretch.E_electrical": (1.8e-07, 9e-07),
    "stretch.E_copper": (4.74e-09, 2.4e-08),
    "stretch.E_mechanical": (1.75e-07, 8.8e-07),
    "lateral.E_electrical": (1.82e-13, 1.9e-12),
    "lateral.E_copper": (5.11e-16, 5.2e-15),
    "lateral.E_mechanical": (0, 0.0),
    "vertical.E_electrical": (4.81e-13, 4.9e-12),
    "vertical.E_copper": (4.55e-16, 4.6e-15),
    "vertical.E_mechanical": (0, 0.0),
    "rotation.T_winding": (3.25e-07, 1.7e-06),
    "stretch.T_winding": (2.32e-09, 1.2e-08),
    "lateral.T_winding": (2.5e-12, 2.5e-11),
    "vertical.T_winding": (2.9e-12, 3e-11),
}

# The reference model with the sampled coupling of the SSD (second order, h = 10 ms) vs
# the co-simulation, max |error| over the 1501 rows of the 0.01-s grid: round-off of
# the same equations (10x measured).
SAMPLED_TOLERANCE = {
    "rotation.q": 4.5e-14,            # measured 4.44e-15
    "rotation.qd": 2.1e-12,           # measured 2.09e-13
    "rotation.i": 1.5e-10,            # measured 1.4e-11
    "rotation.U_applied": 4e-09,      # measured 3.93e-10
    "stretch.q": 1.1e-14,             # measured 1.05e-15
    "stretch.qd": 8e-13,              # measured 7.98e-14
    "stretch.i": 7.8e-12,             # measured 7.71e-13
    "stretch.U_applied": 1.7e-10,     # measured 1.65e-11
    "lateral.q": 3.7e-15,             # measured 3.61e-16
    "lateral.qd": 1.9e-13,            # measured 1.87e-14
    "lateral.i": 3.2e-12,             # measured 3.11e-13
    "lateral.U_applied": 7.9e-11,     # measured 7.88e-12
    "vertical.q": 1.7e-15,            # measured 1.67e-16
    "vertical.qd": 6.4e-14,           # measured 6.38e-15
    "vertical.i": 2.5e-12,            # measured 2.48e-13
    "vertical.U_applied": 6.4e-11,    # measured 6.32e-12
    "body.tilt": 1.8e-13,             # measured 1.78e-14 (along the line: the pitch)
    "body.phi": 3.6e-13,              # measured 3.57e-14
    "body.end.x": 1.3e-14,            # measured 1.22e-15
    "body.end.y": 1.7e-15,            # measured 1.67e-16
    "body.end.z": 2.1e-14,            # measured 2.09e-15
    "body.load.rotation": 6.2e-13,    # measured 6.12e-14
    "body.load.stretch": 9.3e-13,     # measured 9.24e-14
    "rotation.E_electrical": 9.3e-11, # measured 9.29e-12
    "rotation.E_copper": 5.7e-11,     # measured 5.66e-12
    "rotation.E_mechanical": 1.3e-12, # measured 1.24e-13
    "stretch.E_electrical": 3.4e-10,  # measured 3.32e-11
    "stretch.E_copper": 2.1e-13,      # measured 2.1e-14
    "stretch.E_mechanical": 3.4e-10,  # measured 3.31e-11
    "lateral.E_electrical": 1.9e-12,  # measured 1.82e-13
    "lateral.E_copper": 5.2e-15,      # measured 5.11e-16
    "lateral.E_mechanical": 0.0,      # measured 0
    "vertical.E_electrical": 4.9e-12, # measured 4.81e-13
    "vertical.E_copper": 4.6e-15,     # measured 4.55e-16
    "vertical.E_mechanical": 0.0,     # measured 0
    "rotation.T_winding": 3.5e-08,    # measured 3.49e-09
    "stretch.T_winding": 1.2e-09,     # measured 1.16e-10
    "lateral.T_winding": 2.5e-11,     # measured 2.5e-12
    "vertical.T_winding": 3e-11,      # measured 2.9e-12
    "body.tilt_cross": 8.2e-12,       # measured 8.13e-13 (the roll)
    "body.psi": 6.9e-15,              # measured 6.85e-16
}


def blend(order: int, s: np.ndarray) -> np.ndarray:
    """Rest-to-rest shape h(s), h(0) = 0, h(1) = 1 (quintic eq. (28) or cubic)."""
    if order == 5:
        return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
    return s**2 * (3.0 - 2.0 * s)


def planned(joint: str, t: np.ndarray, order: int) -> np.ndarray:
    """Table 1 motion of ``joint`` at times ``t`` (closed form, per segment)."""
    values = TABLE_1[joint]
    q = np.full_like(t, values[-1], dtype=float)
    for k in range(len(VIA_TIMES) - 1):
        t0, t1 = VIA_TIMES[k], VIA_TIMES[k + 1]
        inside = (t >= t0) & (t < t1)
        s = (t[inside] - t0) / (t1 - t0)
        q[inside] = values[k] + (values[k + 1] - values[k]) * blend(order, s)
    return q


def run(ssp: Path, settings: RunSettings) -> np.ndarray:
    recorder = Recorder()
    simulate(ssp, settings, [recorder])
    assert recorder.error is None
    return recorder.array()


@pytest.fixture(scope="module")
def quintic(arm2_ssp: Path) -> np.ndarray:
    """The co-simulation at the SSD's default settings."""
    return run(arm2_ssp, RunSettings())


@pytest.fixture(scope="module")
def cubic(arm2_ssp: Path) -> np.ndarray:
    """The cubic comparison: --set planner.order=3."""
    return run(arm2_ssp, RunSettings(overrides=(("planner.order", "3"),)))


@pytest.fixture(scope="module")
def reference() -> np.ndarray:
    return read_csv(str(REFERENCE_CSV))


@pytest.fixture(scope="module")
def reference_model():
    """The reference script as a module (it is a standalone script, not a package)."""
    return load_script("make_arm2_reference", REFERENCE_DIR / "make_arm2_reference.py")


def at_times(result: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Rows of ``result`` at exactly ``times`` (all must be communication points: the
    master's time grid is integer ticks, so the stamps equal the reference's exactly)."""
    idx = np.minimum(np.searchsorted(result["time"], times), len(result) - 1)
    assert np.array_equal(result["time"][idx], times), "missing output instants"
    return result[idx]


# -- the reference files -------------------------------------------------------------
def test_reference_files_cover_the_experiment(reference: np.ndarray) -> None:
    assert set(SYSTEM_TOLERANCE) == set(reference.dtype.names) - {"time"}
    assert len(reference) == 1501
    # measured 1.8e-15 (the CSV's decimal times vs k * 0.01); 10x
    np.testing.assert_allclose(reference["time"], np.arange(1501) * 0.01, rtol=0,
                               atol=1.8e-14)
    options = dict(line.split(",") for line in
                   (REFERENCE_DIR / "arm2_ref.opt").read_text().splitlines())
    assert float(options["StartTime"]) == 0.0 and float(options["StopTime"]) == 15.0
    assert float(options["StepSize"]) == 0.01


def test_reference_is_up_to_date(reference: np.ndarray, reference_model) -> None:
    """The first second of the reference, recomputed from the current parameter sets."""
    m = reference_model
    system = m.System(*m.build_model(m.load_parameters()))
    fresh = m.simulate(system, stop=1.0)
    # Bit-identical with the numpy/scipy the file was made with; other versions round
    # differently in the last digits: measured at most 3.8e-15 of a column's range
    # (rotation.U_applied, numpy 2.4.6 / scipy 1.17.1 against the file). 10x that.
    for index, name in enumerate(m.COLUMNS):
        span = float(np.ptp(reference[name])) or 1.0
        np.testing.assert_allclose(fresh[:, index], reference[name][:101], rtol=0.0,
                                   atol=3.8e-14 * span, err_msg=name)


# -- co-simulation vs monolithic reference ------------------------------------------
def test_cosimulation_matches_monolithic_reference(quintic: np.ndarray,
                                                   reference: np.ndarray) -> None:
    rows = at_times(quintic, reference["time"])
    failures = []
    for name, (_, tolerance) in SYSTEM_TOLERANCE.items():
        error = float(np.max(np.abs(rows[name] - reference[name])))
        if not error <= tolerance:
            failures.append(f"{name}: max |error| {error:.3e} > {tolerance:.1e}")
    assert not failures, "\n".join(failures)


def test_sampled_coupling_reproduces_the_cosimulation(quintic: np.ndarray,
                                                      reference_model) -> None:
    """The reference model with the coupling of the SSD's Jacobi co-simulation at its
    10-ms step (loads extrapolated with their first and second derivatives, body inputs
    with the drives' jerks, drives on the exact plan) equals the FMU co-simulation to
    round-off: same equations, drive law, gains and coupling."""
    m = reference_model
    system = m.System(*m.build_model(m.load_parameters()))
    sampled = m.simulate(system, sampled_coupling=True, coupling_step=0.01, second_order=True)
    rows = at_times(quintic, sampled[:, 0])
    assert set(SAMPLED_TOLERANCE) == set(m.COLUMNS[1:])
    for index, name in enumerate(m.COLUMNS[1:], start=1):
        tolerance = SAMPLED_TOLERANCE[name]
        error = float(np.max(np.abs(rows[name] - sampled[:, index])))
        assert error <= tolerance, f"{name}: {error:.3e} > {tolerance:.1e}"


# -- system requirements ----------------------------------------------------------
@pytest.mark.parametrize("joint", JOINTS)
def test_quintic_tracking(quintic: np.ndarray, joint: str) -> None:
    t = quintic["time"]
    error = np.max(np.abs(quintic[f"{joint}.q"] - planned(joint, t, 5)))
    assert error <= TRACKING["quintic"][joint]
    # The drive follows the planner's output, which is Table 1's quintic.
    roundoff = np.max(np.abs(quintic[f"planner.{joint}.q"] - planned(joint, t, 5)))
    assert roundoff <= PLANNER_ROUNDOFF[joint]


@pytest.mark.parametrize("plan", PLANS)
def test_voltage_within_limit(plan: str, request: pytest.FixtureRequest) -> None:
    result = request.getfixturevalue(plan)
    for joint in JOINTS:
        assert np.max(np.abs(result[f"{joint}.U_applied"])) <= U_MAX


@pytest.mark.parametrize("plan", PLANS)
def test_at_rest_at_table_values(plan: str, request: pytest.FixtureRequest) -> None:
    result = request.getfixturevalue(plan)
    rows = at_times(result, np.array(VIA_TIMES[1:]))
    for joint in JOINTS:
        target = np.array(TABLE_1[joint][1:])
        assert np.max(np.abs(rows[f"{joint}.q"] - target)) <= REST_POSITION[plan][joint], joint
        assert np.max(np.abs(rows[f"{joint}.qd"])) <= REST_SPEED[plan][joint], joint


@pytest.mark.parametrize("joint", JOINTS)
def test_cubic_comparison_follows_the_cubic(cubic: np.ndarray, joint: str) -> None:
    t = cubic["time"]
    q = cubic[f"{joint}.q"]
    assert np.max(np.abs(q - planned(joint, t, 3))) <= TRACKING["cubic"][joint]
    # ... and not the quintic: the two plans differ by up to 5.4 % of each travel.
    travel = np.ptp(TABLE_1[joint])
    assert np.max(np.abs(q - planned(joint, t, 5))) > 0.04 * travel
