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
from orchestrator.run import RunSettings, check, simulate

pytestmark = pytest.mark.integration

STOP = 20.0


@pytest.fixture(scope="module")
def runs(arm2_ssp: Path) -> dict[str, np.ndarray]:
    out = {}
    for name, order in (("quintic", "5"), ("cubic", "3")):
        recorder = Recorder()
        simulate(arm2_ssp, RunSettings(stop_time=STOP, overrides=(("planner.order", order),)),
                 [recorder])
        out[name] = recorder.array()
    return out


@pytest.fixture(scope="module")
def params(arm2_ssp: Path) -> dict[str, float | int | str]:
    """Every parameter value the SSP binds, as 'instance.variable' -> value."""
    return {f"{a.component}.{a.variable}": a.value for a in check(arm2_ssp).assignments}


def _at(data: np.ndarray, name: str, t: float) -> float:
    k = int(np.argmin(np.abs(data["time"] - t)))
    assert abs(data["time"][k] - t) < 1e-9, f"no sample at {t} s"
    return float(data[name][k])


def _window(data: np.ndarray, t0: float, t1: float) -> np.ndarray:
    t = data["time"]
    return (t >= t0 - 1e-9) & (t <= t1 + 1e-9)


def _range(data: np.ndarray, name: str, t0: float, t1: float) -> float:
    return float(np.ptp(data[name][_window(data, t0, t1)]))


def _static_tilt(params: dict, d4: float, d4_0: float) -> float:
    """BodyTilt readme: at rest only the gravity moment m g y_p is left,
    phi_eq = (ΣM − M_trim)/K_body, arm CoM at y_base, hand at y_base + d4."""
    g, y_base = params["body.g"], params["body.y_base"]

    def moment(d4_now: float) -> float:
        return g * (params["body.m_arm"] * y_base + params["body.m_hand"] * (y_base + d4_now))

    phi_eq = (moment(d4) - moment(d4_0)) / params["body.K_body"]
    return params["body.slope_deg"] + math.degrees(phi_eq)


ORDERS = ("quintic", "cubic")


# -- inclinometer ---------------------------------------------------------------------------

@pytest.mark.parametrize("order", ORDERS)
def test_tilt_reads_exactly_the_slope_at_the_start(runs, params, order):
    data = runs[order]
    assert data["time"][0] == 0.0
    assert data["body.tilt"][0] == params["body.slope_deg"] == 10.0
    assert data["body.phi"][0] == 0.0


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("t", [10.0, 20.0])
def test_tilt_at_rest_is_slope_plus_static_shift(runs, params, order, t):
    """10 s: 5 s after the rotation/stretch stopped (the lateral motion does not pitch
    the body); 20 s: 5 s after the vertical motion. The ring-down of the body
    (ζ ≈ 0.1, 1 Hz) is below 1e-3° by then."""
    data = runs[order]
    d4_0 = float(_floats(params["planner.vertical.via"])[0])
    expected = _static_tilt(params, _at(data, "vertical.q", t), d4_0)
    assert _at(data, "body.tilt", t) == pytest.approx(expected, abs=1e-3)


def test_static_shift_of_the_vertical_travel_is_significant(runs, params):
    """The 20 s check above is meaningful: the vertical travel shifts the tilt by far
    more than its tolerance (readme: 0.376° for Table 1)."""
    via = _floats(params["planner.vertical.via"])
    shift = _static_tilt(params, via[-1], via[0]) - params["body.slope_deg"]
    assert shift == pytest.approx(0.376, abs=1e-3)
    assert _at(runs["quintic"], "body.tilt", 20.0) - 10.0 > 0.3


def _floats(text: str) -> list[float]:
    return [float(x) for x in str(text).replace(",", " ").split()]


@pytest.mark.xfail(strict=True, reason=(
    "paper's claim not reproduced by the BodyTilt pitch model: it feels only vertical "
    "accelerations; the arm is vertical at 0 s and 5 s, so the cubic's acceleration jumps "
    "are horizontal, while the quintic's higher peak speed gives a larger centripetal "
    "acceleration mid-motion (see docs/paper-reproduction.md, section 6)"))
def test_quintic_tilt_range_smaller_than_cubic_for_the_rotation(runs):
    assert (_range(runs["quintic"], "body.tilt", 0.0, 5.0)
            < _range(runs["cubic"], "body.tilt", 0.0, 5.0))


@pytest.mark.parametrize("window", [(5.0, 10.0), (10.0, 15.0), (15.0, 20.0)])
def test_quintic_tilt_range_smaller_than_cubic_for_later_actions(runs, window):
    """Lateral (with the ring-down of the stretch's acceleration step), vertical, rest."""
    assert (_range(runs["quintic"], "body.tilt", *window)
            < _range(runs["cubic"], "body.tilt", *window))


# -- gravity torque of the rotation (section 4.1) -------------------------------------------

@pytest.mark.parametrize("order", ORDERS)
def test_rotation_gravity_torque_zero_when_vertical_largest_when_horizontal(runs, order):
    data = runs[order]
    load = data["body.load.rotation"]
    peak = float(np.max(np.abs(load)))
    assert peak > 5.0  # N·m: the 5 kg arm and hand at ~0.2-0.4 m
    assert abs(_at(data, "body.load.rotation", 0.0)) < 1e-9 * peak
    assert abs(_at(data, "body.load.rotation", 5.0)) < 1e-4 * peak  # servo error ~1e-6 rad
    theta = data["rotation.q"]
    k = int(np.argmax(np.abs(load)))
    assert abs(theta[k]) < 0.3  # rad: the peak is close to horizontal
    first = _window(data, 0.0, 5.0)
    k0 = int(np.argmin(np.abs(np.where(first, theta, np.inf))))  # θ2 crosses 0
    assert abs(load[k0]) > 0.95 * peak


#: What a joint does after its motion, from the servo settling [m]: "constant" means
#: within this, monotone means never back by more than this.
SETTLE = 1e-5


def _assert_monotone(values: np.ndarray, sign: int) -> None:
    v = sign * values
    assert np.all(v - np.maximum.accumulate(v) > -SETTLE)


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
    assert z[-1] - z[0] == pytest.approx(travel[2] - travel[1], abs=1e-5)
    _assert_monotone(z, +1)


@pytest.mark.parametrize("order", ORDERS)
def test_end_y_changes_during_vertical_only(runs, params, order):
    data = runs[order]
    via = _floats(params["planner.vertical.via"])
    assert _range(data, "body.end.y", 0.0, 10.0) < 1e-9
    assert _range(data, "body.end.y", 15.0, STOP) < SETTLE
    assert _at(data, "body.end.y", 15.0) - _at(data, "body.end.y", 10.0) == pytest.approx(
        via[3] - via[2], abs=1e-6)


@pytest.mark.parametrize("order", ORDERS)
def test_end_x_changes_during_rotation_only(runs, params, order):
    data = runs[order]
    d3 = _floats(params["planner.stretch.via"])
    theta = _floats(params["planner.rotation.via"])
    x0 = d3[0] * math.sin(theta[0])
    x5 = d3[1] * math.sin(theta[1])
    assert _at(data, "body.end.x", 0.0) == pytest.approx(x0, abs=1e-12)
    assert _at(data, "body.end.x", 5.0) == pytest.approx(x5, abs=1e-5)
    assert _range(data, "body.end.x", 5.0, STOP) < SETTLE


# -- the report -----------------------------------------------------------------------------

def test_write_report_writes_all_sections_and_figures(arm2_ssp, tmp_path):
    from orchestrator.report import FIGURES, SECTIONS, write_report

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
