"""The seed paper's qualitative claims, checked on the arm2 co-simulation.

One module-scoped fixture runs the SSP once with the quintic plan and once with the
cubic plan (to 20 s: the plan ends at 15 s, the extra 5 s let the body come to rest).
Expected values are computed here from the parameter set and the BodyTilt readme's
formulas, independently of the FMU code.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from orchestrator.observers import Recorder
from orchestrator.run import check, run_ssp
from orchestrator.settings import RunSettings

pytestmark = pytest.mark.integration

STOP = 20.0

# Tolerances: at most 10x the error measured (the figure in the comment), per plan.
#: |tilt - static tilt of the drives' pose| at rest [deg], at 15 s and 20 s.
REST_TILT = {("quintic", 15.0): 2.1e-2,   # measured 2.03e-3
             ("quintic", 20.0): 1.2e-3,   # measured 1.19e-4
             ("cubic", 15.0): 2.5e-2,     # measured 2.45e-3
             ("cubic", 20.0): 4.3e-3}     # measured 4.27e-4
#: |body.load.rotation| at 5 s, arm vertical again [N·m]: the servo error left.
LOAD_AT_REST = {"quintic": 3.0e-5,   # measured 3.04e-6
                "cubic": 1.9e-4}     # measured 1.96e-5
#: Largest step back of end.z during the lateral motion [m] (monotone up to this).
#: The quintic's: the rotation's servo error still decaying at 5 s (the arm upright,
#: d3 cos θ2 moves by 0.47 m per rad of it) as the lateral starts.
LATERAL_BACKSTEP = {"quintic": 1.6e-7,   # measured 1.61e-8 at 5.01 s
                    "cubic": 0.0}        # measured 0 (monotone at the 10-ms points)
#: |end.z rise over 5-10 s - lateral travel| [m].
LATERAL_RISE = {"quintic": 1.6e-6,   # measured 1.61e-7
                "cubic": 6.5e-6}     # measured 6.58e-7
#: Range of end.y over 0-10 s [m], the vertical joint at rest: its drive holds the
#: whole arm's loads from the moving body (no longer exactly still).
END_Y_STILL = {"quintic": 1.3e-10,   # measured 1.33e-11
               "cubic": 2.3e-9}      # measured 2.36e-10
#: |end.y step over 10-15 s - vertical travel| [m] and its range over 15-20 s.
VERTICAL_STEP = {"quintic": 5.2e-7,   # measured 5.25e-8
                 "cubic": 1.1e-7}     # measured 1.16e-8
END_Y_SETTLE = {"quintic": 5.3e-7,    # measured 5.31e-8
                "cubic": 2.4e-5}      # measured 2.46e-6
#: |end.x at 5 s - d3 sin(theta2)| and the range of end.x over 5-20 s [m].
END_X_AT_5 = {"quintic": 4.7e-7,      # measured 4.77e-8
              "cubic": 1.1e-7}        # measured 1.11e-8
END_X_SETTLE = {"quintic": 4.8e-7,    # measured 4.81e-8
                "cubic": 2.3e-5}      # measured 2.34e-6
#: min over 0-5 s of the static tilt of the drives' pose vs that of the planned pose
#: (closed form of Table 1) [deg].
STATIC_OF_DRIVES = {"quintic": 6.3e-6,   # measured 6.30e-7
                    "cubic": 4.5e-6}     # measured 4.52e-7


@pytest.fixture(scope="module")
def runs(arm2_ssp: Path) -> dict[str, np.ndarray]:
    out = {}
    for name, order in (("quintic", "5"), ("cubic", "3")):
        recorder = Recorder()
        run_ssp(arm2_ssp, RunSettings(stop_time=STOP, overrides=(("planner.order", order),)),
                 [recorder])
        out[name] = recorder.array()
    return out


@pytest.fixture(scope="module")
def params(arm2_ssp: Path) -> dict[str, float | int | str]:
    """Every parameter value the SSP binds, as 'instance.variable' -> value."""
    return {f"{a.component}.{a.variable}": a.value for a in check(arm2_ssp).assignments}


def _at(data: np.ndarray, name: str, t: float) -> float:
    k = int(np.argmin(np.abs(data["time"] - t)))
    assert data["time"][k] == t, f"no sample at {t} s"  # the grid is integer ticks
    return float(data[name][k])


def _window(data: np.ndarray, t0: float, t1: float) -> np.ndarray:
    t = data["time"]
    return (t >= t0 - 1e-9) & (t <= t1 + 1e-9)


def _range(data: np.ndarray, name: str, t0: float, t1: float) -> float:
    return float(np.ptp(data[name][_window(data, t0, t1)]))


def _static_tilt(params: dict, pose: tuple, pose0: tuple):
    """BodyTilt readme, body at rest: only the gravity moment −m g z of each point mass
    is left, z = z_base + d1 + r cos θ2 (r = d3 − l_arm/2 for the arm's centre of mass,
    r = d3 for the hand); phi_eq = (ΣM(pose) − ΣM(pose0))/(K + K_arm) for the body
    trimmed in pose0, K = m_body g l_body + k_clamp the hanging body's stiffness and
    K_arm = g Σ m (h_base − r sin θ2) that of the masses' weight at their depth. A pose
    is (θ2, d3, d1), floats or arrays; d4 moves the hand along the roll axis and does
    not enter. Returns the static roll in degrees, what the cross-line reading
    body.tilt_cross settles at (d4 along the line, the shipped reading)."""
    g, z_base = params["body.g"], params["body.z_base"]
    masses = ((params["body.m_arm"], -params["body.l_arm"] / 2), (params["body.m_hand"], 0.0))

    def moment(theta2, d3, d1):
        return -g * sum(m * (z_base + d1 + (d3 + offset) * np.cos(theta2))
                        for m, offset in masses)

    theta2, d3, _ = pose
    stiffness = (params["body.K_body"] or params["body.m_body"] * g * params["body.l_body"]
                 + params["body.k_clamp"])
    arm = g * sum(m * (params["body.h_base"] - (d3 + offset) * np.sin(theta2))
                  for m, offset in masses)
    phi_eq = (moment(*pose) - moment(*pose0)) / (stiffness + arm)
    return np.degrees(phi_eq)


def _table1_pose(params: dict, k: int) -> tuple[float, float, float]:
    """(θ2, d3, d1) of Table 1's via point k."""
    return tuple(_floats(params[f"planner.{j}.via"])[k]
                 for j in ("rotation", "stretch", "lateral"))


def _drive_pose(data: np.ndarray, mask=slice(None)) -> tuple:
    return tuple(data[f"{j}.q"][mask] for j in ("rotation", "stretch", "lateral"))


ORDERS = ("quintic", "cubic")


# -- inclinometer ---------------------------------------------------------------------------

@pytest.mark.parametrize("order", ORDERS)
def test_tilt_reads_exactly_the_slope_at_the_start(runs, params, order):
    data = runs[order]
    assert data["time"][0] == 0.0
    assert data["body.tilt"][0] == params["body.slope_deg"] == 10.0
    assert data["body.tilt_cross"][0] == data["body.phi"][0] == data["body.psi"][0] == 0.0


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("t", [15.0, 20.0])
def test_tilt_at_rest_is_slope_plus_static_shift(runs, params, order, t):
    """15 s: 5 s after the lateral motion stopped (the vertical motion of 10-15 s moves
    the hand along the roll axis and does not roll the body); 20 s: 5 s after the
    vertical motion. The ring-down of the body (0.64 Hz, decaying as e^(−c t / 2 (I + J)),
    about e^(−0.37 t)) is 2e-3° at 15 s and below 5e-4° at 20 s.
    The expected value uses the drives' pose at t (the arm is vertical, θ2 = π/2)."""
    data = runs[order]
    pose = tuple(_at(data, f"{j}.q", t) for j in ("rotation", "stretch", "lateral"))
    expected = _static_tilt(params, pose, _table1_pose(params, 0))
    assert _at(data, "body.tilt_cross", t) == pytest.approx(expected, abs=REST_TILT[order, t])


def test_static_shift_of_the_lateral_travel_is_significant(runs, params):
    """The checks above are meaningful: the lateral travel leaves a lasting roll far
    larger than their tolerance (readme: −5·9.8·0.178/(235.2 + 1.10) rad = −2.115° for
    Table 1: the body's 235.2 N·m/rad and 1.10 of the arm's weight with the arm vertical),
    while the rotation and stretch alone, which end with the arm vertical again, leave
    none."""
    shift = _static_tilt(params, _table1_pose(params, 3), _table1_pose(params, 0))
    arm = 9.8 * (4 * (0.3 - (0.4655 - 0.235)) + 1 * (0.3 - 0.4655))
    # measured 4.4e-16; 10x
    assert shift == pytest.approx(math.degrees(-5 * 9.8 * 0.178 / (235.2 + arm)), abs=4.4e-15)
    assert shift == pytest.approx(-2.115, abs=1e-3)  # measured 4e-4: the quoted rounding
    after_rotation = _static_tilt(params, _table1_pose(params, 1), _table1_pose(params, 0))
    # measured 9.4e-17 deg (round-off of cos(±π/2)); 10x
    assert after_rotation == pytest.approx(0.0, abs=9.4e-16)
    assert _at(runs["quintic"], "body.tilt_cross", 20.0) < -2.0


@pytest.mark.parametrize("order", ORDERS)
def test_tilt_follows_the_static_lever_of_the_arm_during_the_rotation(runs, params, order):
    """Readme: with the arm horizontal the masses' lateral lever is largest and the body
    swings to about −2.4°. The dynamic part (lag, reaction of the accelerations) is small:
    the tilt's minimum over 0-5 s is within 0.15° of the static tilt of the drives' pose."""
    data = runs[order]
    first = _window(data, 0.0, 5.0)
    static = _static_tilt(params, _drive_pose(data, first), _table1_pose(params, 0))
    plan = _static_tilt(params, _planned_pose(params, data["time"][first], order),
                        _table1_pose(params, 0))
    assert float(np.min(static)) == pytest.approx(float(np.min(plan)),
                                                  abs=STATIC_OF_DRIVES[order])
    assert float(np.min(plan)) == pytest.approx(-2.36, abs=0.005)  # readme; measured 1.2e-3
    # The dynamic part: measured 0.137 deg (quintic), 0.082 deg (cubic); the claim is
    # "within 0.15 deg" (1.1x, 1.8x): the body that can hang (0.64 Hz) lags its
    # quasi-static roll more than the former 1-Hz one did (0.013, 0.008 deg).
    assert float(np.min(data["body.tilt_cross"][first])) == pytest.approx(float(np.min(static)),
                                                                   abs=0.15)


def _floats(text: str) -> list[float]:
    return [float(x) for x in str(text).replace(",", " ").split()]


def _planned_pose(params: dict, t: np.ndarray, order: str) -> tuple:
    """(θ2, d3, d1) of Table 1's plan at times ``t``: closed-form rest-to-rest quintic
    s³(10 − 15 s + 6 s²) or cubic s²(3 − 2 s) per segment (the planner readme)."""
    times = _floats(params["planner.via_times"])
    pose = []
    for joint in ("rotation", "stretch", "lateral"):
        via = _floats(params[f"planner.{joint}.via"])
        q = np.full_like(t, via[-1], dtype=float)
        for k in range(len(times) - 1):
            inside = (t >= times[k]) & (t < times[k + 1])
            s = (t[inside] - times[k]) / (times[k + 1] - times[k])
            shape = s**3 * (10 - 15 * s + 6 * s**2) if order == "quintic" else s**2 * (3 - 2 * s)
            q[inside] = via[k] + (via[k + 1] - via[k]) * shape
        pose.append(q)
    return tuple(pose)


@pytest.mark.parametrize(("window", "holds"), [((0.0, 5.0), False), ((5.0, 10.0), True),
                                              ((10.0, 15.0), True), ((15.0, 20.0), True)])
def test_the_quintic_tilt_range_against_the_cubic(runs, window, holds):
    """The paper's qualitative claim, the quintic's range smaller for every action:
    lateral, vertical (only the ring-down of the lateral move: the vertical joint does
    not roll the body) and rest hold; rotation + stretch do not (quintic 2.581° against
    cubic 2.563°, measured: the body that can hang, 0.64 Hz, follows the quasi-static
    lever of both plans, and the quintic's faster middle swings it a little further)."""
    quintic = _range(runs["quintic"], "body.tilt_cross", *window)
    cubic = _range(runs["cubic"], "body.tilt_cross", *window)
    assert (quintic < cubic) == holds, (quintic, cubic)


@pytest.mark.parametrize("window, quintic, quintic_tol, cubic, cubic_tol", [
    ((0.0, 5.0), 2.5812, 8.0e-4, 2.5629, 5.9e-3),    # measured 8.04e-5, 5.87e-4
    ((5.0, 10.0), 2.1843, 1.0e-4, 2.2759, 2.9e-3)])  # measured 1.03e-5, 2.87e-4
def test_tilt_ranges_match_the_body_readme(runs, window, quintic, quintic_tol, cubic,
                                           cubic_tol):
    """The BodyTilt readme's ranges (FMU alone driven by the exact plan, 0.01-s grid)
    hold for the co-simulation with the drives in the loop (10x the measured error,
    which includes the rounding of the quoted 4 decimals)."""
    assert _range(runs["quintic"], "body.tilt_cross", *window) == pytest.approx(
        quintic, abs=quintic_tol)
    assert _range(runs["cubic"], "body.tilt_cross", *window) == pytest.approx(cubic,
                                                                           abs=cubic_tol)


# -- gravity torque of the rotation (section 4.1) -------------------------------------------

@pytest.mark.parametrize("order", ORDERS)
def test_rotation_gravity_torque_zero_when_vertical_largest_when_horizontal(runs, order):
    data = runs[order]
    load = data["body.load.rotation"]
    peak = float(np.max(np.abs(load)))
    assert peak > 5.0  # N·m: the 5 kg arm and hand at ~0.2-0.4 m
    # cos(-pi/2) = 6e-17, not 0: measured 3.8e-16 N·m; 10x
    assert abs(_at(data, "body.load.rotation", 0.0)) <= 3.8e-15
    assert abs(_at(data, "body.load.rotation", 5.0)) <= LOAD_AT_REST[order]
    theta = data["rotation.q"]
    k = int(np.argmax(np.abs(load)))
    assert abs(theta[k]) < 0.3  # rad: the peak is close to horizontal (measured 0.223)
    first = _window(data, 0.0, 5.0)
    k0 = int(np.argmin(np.abs(np.where(first, theta, np.inf))))  # θ2 crosses 0
    assert abs(load[k0]) > 0.95 * peak  # measured 0.974


def _assert_monotone(values: np.ndarray, sign: int, backstep: float = 0.0) -> None:
    """``values`` never go back (against ``sign``) by more than ``backstep``."""
    v = sign * values
    assert np.all(v - np.maximum.accumulate(v) >= -backstep)


# -- end-effector path (Fig. 4) -------------------------------------------------------------

@pytest.mark.parametrize("order", ORDERS)
def test_end_z_rises_then_falls_during_rotation(runs, order):
    data = runs[order]
    z = data["body.end.z"][_window(data, 0.0, 5.0)]
    k = int(np.argmax(z))
    assert 0 < k < len(z) - 1
    assert z[k] - z[0] > 0.3 and z[k] - z[-1] > 0.3
    _assert_monotone(z[: k + 1], +1)
    _assert_monotone(z[k:], -1)


@pytest.mark.parametrize("order", ORDERS)
def test_end_z_rises_during_lateral(runs, params, order):
    data = runs[order]
    z = data["body.end.z"][_window(data, 5.0, 10.0)]
    travel = _floats(params["planner.lateral.via"])
    assert z[-1] - z[0] == pytest.approx(travel[2] - travel[1], abs=LATERAL_RISE[order])
    _assert_monotone(z, +1, LATERAL_BACKSTEP[order])


@pytest.mark.parametrize("order", ORDERS)
def test_end_y_changes_during_vertical_only(runs, params, order):
    data = runs[order]
    via = _floats(params["planner.vertical.via"])
    assert _range(data, "body.end.y", 0.0, 10.0) <= END_Y_STILL[order]
    assert _range(data, "body.end.y", 15.0, STOP) <= END_Y_SETTLE[order]
    assert _at(data, "body.end.y", 15.0) - _at(data, "body.end.y", 10.0) == pytest.approx(
        via[3] - via[2], abs=VERTICAL_STEP[order])


@pytest.mark.parametrize("order", ORDERS)
def test_end_x_changes_during_rotation_only(runs, params, order):
    data = runs[order]
    d3 = _floats(params["planner.stretch.via"])
    theta = _floats(params["planner.rotation.via"])
    x0 = d3[0] * math.sin(theta[0])
    x5 = d3[1] * math.sin(theta[1])
    assert _at(data, "body.end.x", 0.0) == x0  # measured: exact
    assert _at(data, "body.end.x", 5.0) == pytest.approx(x5, abs=END_X_AT_5[order])
    assert _range(data, "body.end.x", 5.0, STOP) <= END_X_SETTLE[order]


# -- the report -----------------------------------------------------------------------------

def test_write_report_writes_all_sections_and_figures(arm2_ssp, tmp_path):
    from arm2.report import FIGURES, SECTIONS, write_report

    out = tmp_path / "docs" / "paper-reproduction.md"
    assert write_report(arm2_ssp, out, quick=True) == out
    text = out.read_text(encoding="utf-8")
    for heading in SECTIONS:
        assert f"\n{heading}\n" in text
    for name in FIGURES:
        png = out.parent / "figures" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"](figures/{name})" in text
    # the paper's numbers are quoted next to ours
    for quoted in ("0.4318", "27.82", "47.13", "10.68", "13.82", "1.163", "7 ~ 12", "9 ~ 11"):
        assert quoted in text
    for erratum in ("E1", "E2", "E3", "E4", "E5"):
        assert f"**{erratum}**" in text
    assert "skipped (quick mode)" in text
    assert not re.search(r"\bnan\b", text, re.IGNORECASE)


def test_the_report_says_when_a_study_table_is_missing(tmp_path: Path, monkeypatch) -> None:
    """Without a study's table the report states that the answer is missing (it once
    dropped the answers silently when the tables were not where it looked)."""
    from arm2.report import discussion

    monkeypatch.setattr(discussion, "ROBUSTNESS_TABLE", tmp_path / "robustness.csv")
    monkeypatch.setattr(discussion, "MOTION_TIME_TABLE", tmp_path / "motion-time.csv")
    assert "`docs/studies/robustness.csv` is missing" in discussion._robustness_answer()
    assert "`docs/studies/motion-time.csv` is missing" in discussion._motion_time_answer()


def test_the_report_finds_the_shipped_study_tables() -> None:
    """The tables the report cites are the shipped ones (a package move once made it look
    in arm2/docs/)."""
    from arm2.report import discussion

    repo = Path(__file__).resolve().parents[2]
    assert discussion.ROBUSTNESS_TABLE == repo / "docs" / "studies" / "robustness.csv"
    assert discussion.MOTION_TIME_TABLE == repo / "docs" / "studies" / "motion-time.csv"
    assert discussion.ROBUSTNESS_TABLE.is_file() and discussion.MOTION_TIME_TABLE.is_file()
    assert "is missing" not in discussion._robustness_answer()
