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
from orchestrator.run import run_ssp
from orchestrator.settings import RunSettings
from tests.support.ssp_helpers import load_script

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]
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
    "quintic": {"rotation": 7.4e-05,  # measured 7.37e-06
               "stretch": 1.1e-06,  # measured 1.04e-07
               "lateral": 5.7e-07,  # measured 5.65e-08
               "vertical": 2.7e-07},  # measured 2.63e-08
    "cubic": {"rotation": 0.00035,  # measured 3.42e-05
             "stretch": 1.8e-05,    # measured 1.72e-06
             "lateral": 2.1e-05,    # measured 2.04e-06
             "vertical": 1.9e-05},  # measured 1.81e-06
}
# The planner's output against the closed form of Table 1's quintic: round-off.
PLANNER_ROUNDOFF = {"rotation": 5.3e-14,   # measured 5.33e-15
                    "stretch": 2.7e-15,    # measured 2.78e-16
                    "lateral": 2.5e-15,    # measured 2.50e-16
                    "vertical": 2.5e-15}   # measured 2.50e-16
# At rest at 5, 10, 15 s: max |q - Table 1| and max |qd| (rad, rad/s or m, m/s).
REST_POSITION = {
    "quintic": {"rotation": 5.4e-06,  # measured 5.38e-07
               "stretch": 2.4e-07,  # measured 2.38e-08
               "lateral": 2.9e-07,  # measured 2.87e-08
               "vertical": 2.7e-07},  # measured 2.63e-08
    "cubic": {"rotation": 3.5e-05,  # measured 3.42e-06
             "stretch": 8.9e-08,    # measured 8.84e-09
             "lateral": 6e-08,      # measured 5.94e-09
             "vertical": 5.8e-08},  # measured 5.78e-09
}
REST_SPEED = {
    "quintic": {"rotation": 6.5e-05,  # measured 6.46e-06
               "stretch": 3.4e-07,  # measured 3.31e-08
               "lateral": 3.7e-07,  # measured 3.63e-08
               "vertical": 3.4e-07},  # measured 3.36e-08
    "cubic": {"rotation": 1.6e-05,  # measured 1.53e-06
             "stretch": 9.7e-08,    # measured 9.63e-09
             "lateral": 8.7e-09,    # measured 8.63e-10
             "vertical": 1.9e-11},  # measured 1.88e-12
}

# Co-simulation (defaults) vs monolithic reference: column -> (measured max |error|
# over the 1501 instants of the 0.01-s grid, tolerance). Tolerance = 5x the measured
# error, which is the coupling error of the whole arm's loads (largest just after the
# via times, where a joint's jerk jumps and the loads see it one step late).
SYSTEM_TOLERANCE = {
    "rotation.q": (3.59e-08, 1.8e-07),
    "rotation.qd": (6.35e-06, 3.2e-05),
    "rotation.i": (0.000777, 0.0039),
    "rotation.U_applied": (0.0135, 0.068),
    "stretch.q": (8.28e-11, 4.2e-10),
    "stretch.qd": (1.42e-08, 7.1e-08),
    "stretch.i": (5.11e-06, 2.6e-05),
    "stretch.U_applied": (6.26e-05, 0.00032),
    "lateral.q": (3.53e-09, 1.8e-08),
    "lateral.qd": (6.2e-07, 3.2e-06),
    "lateral.i": (6.46e-05, 0.00033),
    "lateral.U_applied": (0.00104, 0.0053),
    "vertical.q": (1.46e-12, 7.4e-12),
    "vertical.qd": (1.26e-10, 6.3e-10),
    "vertical.i": (1.4e-08, 7.1e-08),
    "vertical.U_applied": (1.93e-07, 9.7e-07),
    "body.tilt": (7.68e-07, 3.9e-06),
    "body.phi": (2.31e-06, 1.2e-05),
    "body.end.x": (3.75e-09, 1.9e-08),
    "body.end.y": (1.46e-12, 7.4e-12),
    "body.end.z": (1.68e-08, 8.4e-08),
    "body.load.rotation": (4.88e-07, 2.5e-06),
    "body.load.stretch": (4.59e-07, 2.3e-06),
    "rotation.E_electrical": (0.00298, 0.015),
    "rotation.E_copper": (0.00283, 0.015),
    "rotation.E_mechanical": (0.000253, 0.0013),
    "stretch.E_electrical": (3.15e-05, 0.00016),
    "stretch.E_copper": (1.12e-06, 5.6e-06),
    "stretch.E_mechanical": (3.18e-05, 0.00016),
    "lateral.E_electrical": (1.91e-06, 9.6e-06),
    "lateral.E_copper": (1.52e-07, 7.6e-07),
    "lateral.E_mechanical": (2.06e-06, 1.1e-05),
    "vertical.E_electrical": (4.01e-08, 2.1e-07),
    "vertical.E_copper": (3.43e-11, 1.8e-10),
    "vertical.E_mechanical": (4.02e-08, 2.1e-07),
    "rotation.T_winding": (7e-05, 0.00036),
    "stretch.T_winding": (5.29e-07, 2.7e-06),
    "lateral.T_winding": (7.13e-08, 3.6e-07),
    "vertical.T_winding": (1.71e-11, 8.6e-11),
    "body.tilt_cross": (0.00013, 0.00065),
    "body.psi": (1.87e-08, 9.4e-08),
}

# The reference model with the sampled coupling of the SSD (second order, h = 10 ms) vs
# the co-simulation, max |error| over the 1501 rows of the 0.01-s grid: round-off of
# the same equations (10x measured).
SAMPLED_TOLERANCE = {
    "rotation.q": 6.6e-14,            # measured 6.55e-15
    "rotation.qd": 2.3e-12,           # measured 2.26e-13
    "rotation.i": 6.7e-11,            # measured 6.63e-12
    "rotation.U_applied": 1.8e-09,    # measured 1.8e-10
    "stretch.q": 1.4e-14,             # measured 1.39e-15
    "stretch.qd": 5e-13,              # measured 4.94e-14
    "stretch.i": 8.3e-12,             # measured 8.23e-13
    "stretch.U_applied": 1.2e-10,     # measured 1.14e-11
    "lateral.q": 9.5e-15,             # measured 9.44e-16
    "lateral.qd": 3.4e-13,            # measured 3.35e-14
    "lateral.i": 6.4e-12,             # measured 6.35e-13
    "lateral.U_applied": 1.1e-10,     # measured 1.08e-11
    "vertical.q": 4.2e-15,            # measured 4.16e-16
    "vertical.qd": 1.4e-13,           # measured 1.39e-14
    "vertical.i": 2.7e-12,            # measured 2.64e-13
    "vertical.U_applied": 6.4e-11,    # measured 6.33e-12
    "body.tilt": 2e-13,               # measured 1.95e-14
    "body.phi": 2e-13,                # measured 1.99e-14
    "body.end.x": 2.5e-14,            # measured 2.43e-15
    "body.end.y": 4.2e-15,            # measured 4.16e-16
    "body.end.z": 2.5e-14,            # measured 2.48e-15
    "body.load.rotation": 7.3e-13,    # measured 7.28e-14
    "body.load.stretch": 3.1e-12,     # measured 3.07e-13
    "rotation.E_electrical": 8.6e-11, # measured 8.58e-12
    "rotation.E_copper": 7.1e-11,     # measured 7.02e-12
    "rotation.E_mechanical": 1.2e-12, # measured 1.14e-13
    "stretch.E_electrical": 2e-11,    # measured 1.91e-12
    "stretch.E_copper": 7.4e-13,      # measured 7.34e-14
    "stretch.E_mechanical": 2e-11,    # measured 1.96e-12
    "lateral.E_electrical": 2.1e-12,  # measured 2.1e-13
    "lateral.E_copper": 7e-15,        # measured 6.94e-16
    "lateral.E_mechanical": 1.7e-13,  # measured 1.68e-14
    "vertical.E_electrical": 4.9e-12, # measured 4.8e-13
    "vertical.E_copper": 4.8e-15,     # measured 4.71e-16
    "vertical.E_mechanical": 6e-15,   # measured 5.92e-16
    "rotation.T_winding": 3.8e-08,    # measured 3.73e-09
    "stretch.T_winding": 1.2e-09,     # measured 1.18e-10
    "lateral.T_winding": 3.3e-11,     # measured 3.24e-12
    "vertical.T_winding": 1.4e-11,    # measured 1.36e-12
    "body.tilt_cross": 7.9e-12,       # measured 7.89e-13
    "body.psi": 7e-15,                # measured 6.91e-16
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
    run_ssp(ssp, settings, [recorder])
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
