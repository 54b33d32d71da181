"""The planner's jerk-limited profile: the S-curve's closed forms and limits, the
synchronised segments, the shortest timing, the events, the limits derived from the
drives, and arm2 running it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from arm2 import limits as arm2_limits
from fmus.quintic_planner.quintic_planner_model import SCurve, ViaPlan, path_limits

TABLE1_TIMES = (0.0, 5.0, 10.0, 15.0)
TABLE1 = ((-math.pi / 2, math.pi / 2, math.pi / 2, math.pi / 2),
          (0.3155, 0.4655, 0.4655, 0.4655), (0.0085, 0.0085, 0.1865, 0.1865),
          (-0.1585, -0.1585, -0.1585, -0.0010))
NAMES = ("rotation", "stretch", "lateral", "vertical")


def sampled(curve: SCurve, count: int = 40001) -> np.ndarray:
    """(s, s', s'', s''') at ``count`` instants over the motion (and a little beyond)."""
    t = np.linspace(-0.01, curve.duration * 1.01, count)
    return np.array([curve.at(x) for x in t])


@pytest.mark.parametrize(("limits", "regime"), [
    ((0.3, 3.0, 10.0), "speed"),          # cruise at the speed limit
    ((2.0, 3.0, 10.0), "acceleration"),   # the acceleration limit, no cruise
    ((5.0, 50.0, 2.0), "jerk"),           # neither: a triangle of acceleration
])
def test_the_s_curve_is_the_closed_form_of_its_regime(limits: tuple, regime: str) -> None:
    v, a, j = limits
    curve = SCurve(v, a, j)
    if regime == "speed":
        # accelerate to v in v/a + a/j (a = min(a, sqrt(v j)) = 1.732 here), cruise the rest
        peak = min(a, math.sqrt(v * j))
        ramp = v / peak + peak / j
        expected = 2 * ramp + (1 - v * ramp) / v
    elif regime == "acceleration":
        peak = 0.5 * a * (math.sqrt((a / j) ** 2 + 4 / a) - a / j)
        expected = 2 * (peak / a + a / j)
    else:
        peak = (j / 4) ** (1 / 3)
        expected = 4 * math.sqrt(peak / j)
    assert curve.duration == pytest.approx(expected, rel=1e-14)
    values = sampled(curve)
    # The limits hold exactly (to rounding) and the binding one is reached.
    top = np.max(np.abs(values), axis=0)
    assert top[1] <= v * (1 + 1e-12) and top[2] <= a * (1 + 1e-12) and top[3] == j
    reached = {"speed": top[1] / v, "acceleration": top[2] / a, "jerk": 1.0}[regime]
    assert reached == pytest.approx(1.0, rel=1e-3)
    assert set(np.unique(values[:, 3])) <= {-j, 0.0, j}
    # Rest to rest: from 0 to 1, at rest at both ends, continuous in s, s', s''.
    end = curve.at(curve.duration * (1 - 1e-13))
    assert end[0] == pytest.approx(1.0, abs=1e-12) and abs(end[1]) < 1e-11
    assert abs(end[2]) < 1e-9
    for switch in curve.switches():
        before, after = curve.at(switch - 1e-12), curve.at(switch + 1e-12)
        assert np.allclose(before[:3], after[:3], atol=1e-9)
        assert before[3] != after[3]


def test_a_stretched_curve_is_slower_in_every_derivative() -> None:
    curve = SCurve(2.0, 3.0, 10.0)
    slow = curve.stretched(2.5 * curve.duration)
    assert slow.duration == pytest.approx(2.5 * curve.duration, rel=1e-14)
    top = np.max(np.abs(sampled(slow)), axis=0)
    assert top[1] <= 2.0 / 2.5 and top[2] <= 3.0 / 2.5**2 * (1 + 1e-12)
    assert top[3] == pytest.approx(10.0 / 2.5**3)


@pytest.mark.parametrize("bad", [(0.0, 1.0, 1.0), (1.0, math.inf, 1.0), (1.0, 1.0, math.nan)])
def test_limits_must_be_finite_and_positive(bad: tuple) -> None:
    with pytest.raises(ValueError, match="limit"):
        SCurve(*bad)


def test_path_limits_are_the_tightest_per_unit_of_each_joints_move() -> None:
    assert path_limits([2.0, 0.0, -0.5], [(1.0, 4.0, 10.0), (0.1, 0.1, 0.1),
                                          (1.0, 1.0, 1.0)]) == (0.5, 2.0, 2.0)


def joint_motion(plan: ViaPlan, t: np.ndarray) -> np.ndarray:
    """[instant, axis, derivative] of the plan's flat outputs."""
    return np.array([np.reshape(plan.flat(x), (-1, 4)) for x in t])


def test_every_joint_holds_its_limits_and_all_finish_together() -> None:
    limits = [arm2_limits.derive()[name] for name in NAMES]
    plan = ViaPlan.jerk_limited(TABLE1_TIMES, TABLE1, limits, names=NAMES)
    assert plan.times == TABLE1_TIMES
    t = np.linspace(0.0, 15.0, 30001)
    motion = joint_motion(plan, t)
    for axis, (v, a, j) in enumerate(limits):
        top = np.max(np.abs(motion[:, axis, :]), axis=0)
        assert top[1] <= v * (1 + 1e-12) and top[2] <= a * (1 + 1e-12)
        assert top[3] <= j * (1 + 1e-12)
    for k, t_via in enumerate(TABLE1_TIMES):
        state = np.reshape(plan.flat(t_via), (-1, 4))
        assert np.allclose(state[:, 0], [p[k] for p in TABLE1], atol=1e-12)
        assert np.allclose(state[:, 1:], 0.0, atol=1e-9)
    # Along one segment the joints move in proportion: the same normalised path.
    inside = (t > 0.5) & (t < 4.5)
    share = (motion[inside, 0, 0] - TABLE1[0][0]) / (TABLE1[0][1] - TABLE1[0][0])
    share_stretch = (motion[inside, 1, 0] - TABLE1[1][0]) / (TABLE1[1][1] - TABLE1[1][0])
    assert np.allclose(share, share_stretch, atol=1e-12)
    assert plan.flat_higher(2.0) == [0.0] * 8


def test_the_events_are_the_via_times_and_every_jerk_switch() -> None:
    limits = [arm2_limits.derive()[name] for name in NAMES]
    plan = ViaPlan.jerk_limited(TABLE1_TIMES, TABLE1, limits, names=NAMES)
    events = plan.events
    assert set(TABLE1_TIMES) <= set(events) and len(events) > len(TABLE1_TIMES)
    for t0, curve in zip(plan.times, plan.curves):
        for switch in curve.switches():
            assert t0 + switch in events
    assert plan.next_event(0.0) == events[1]
    # The jerk is constant between two events.
    for start, end in zip(events[:-1], events[1:]):
        inside = np.linspace(start, end, 7)[1:-1]
        jerks = {tuple(np.reshape(plan.flat(x), (-1, 4))[:, 3]) for x in inside}
        assert len(jerks) == 1


def test_shortest_timing_and_a_table_too_short_for_the_limits() -> None:
    limits = [arm2_limits.derive()[name] for name in NAMES]
    plan = ViaPlan.jerk_limited(TABLE1_TIMES, TABLE1, limits, shortest=True, names=NAMES)
    # Measured: Table 1 in 11.76 s (3.82, 4.26, 3.68 s): the stretch's speed and the
    # rotation's acceleration both bind in the first segment, longer than either alone
    # (3.55 s the stretch alone, 1.77 s the rotation alone on the inertia at full stretch).
    durations = np.diff(plan.times)
    assert plan.times[-1] == pytest.approx(11.764188, abs=1e-5)
    assert durations == pytest.approx([3.820517, 4.261792, 3.681878], abs=1e-5)
    with pytest.raises(ValueError, match=r"segment 1 \(0-2 s\) lasts 2 s, shorter than "
                                         r"the 3.82052 s its limits allow \(stretch needs"):
        ViaPlan.jerk_limited((0.0, 2.0, 10.0, 15.0), TABLE1, limits, names=NAMES)
    with pytest.raises(ValueError, match="rotation.a_max = 0.0 must be finite and > 0"):
        ViaPlan.jerk_limited(TABLE1_TIMES, TABLE1, [(1.0, 0.0, 1.0)] + limits[1:],
                             names=NAMES)


def test_a_segment_where_nothing_moves_keeps_its_duration() -> None:
    plan = ViaPlan.jerk_limited((0.0, 2.0, 5.0), ((0.0, 0.0, 1.0),), [(1.0, 1.0, 1.0)],
                                shortest=True)
    assert plan.curves[0] is None and plan.times[:2] == (0.0, 2.0)
    assert plan.flat(1.0) == [0.0, 0.0, 0.0, 0.0]


def test_the_limits_follow_from_the_drives() -> None:
    """Rotation: the arm's largest gravity moment 9.8 (4·0.2305 + 0.4655) = 13.6 N·m
    holds 13.6 A, whose 13.6 V leave 21.6 − 13.6 = 8.0 V: speed 0.40·8.0/1 = 3.2 rad/s;
    acceleration and jerk on the inertia the drive carries at full stretch, the motor's
    5e-4 and the arm's 4 (0.2305² + 0.47²/12) + 0.4655² = 0.503 kg·m² (the rod by the
    parallel-axis theorem and the hand): jerk 0.25·8.0/0.1 A/s · 1/0.5033 = 39.7
    rad/s³, and the acceleration from 80 % of 20 A less 13.6 A: 2.4/0.5033 = 4.77
    rad/s². With the body's pose loads only (``load_model`` 0) and the paper's lumped
    P = 1.105 they are 2.17 and 18.1, as before the whole arm."""
    derived = arm2_limits.derive()
    holding = 9.8 * (4 * (0.4655 - 0.235) + 0.4655)
    free = 0.9 * 24 - holding
    inertia = 5e-4 + 4 * (0.2305**2 + 0.47**2 / 12) + 0.4655**2
    assert arm2_limits.largest_load_inertias() == {
        "rotation": pytest.approx(inertia - 5e-4, rel=1e-12)}
    assert derived["rotation"] == (arm2_limits.round_down(0.40 * free),
                                   arm2_limits.round_down((16 - holding) / inertia),
                                   arm2_limits.round_down(0.25 * free / 0.1 / inertia))
    assert derived["rotation"] == (3.2, 4.77, 39.7)
    assert arm2_limits.round_down(4.3799) == 4.37 and arm2_limits.round_down(0.04321) == 0.0432
    # The lateral's reaction on the upright arm's rotation, M = 4·0.2305 + 0.4655 =
    # 1.3875 kg·m, within half of the rotation's unused 2.4 V each as IR drop (R = 1 Ω,
    # K_M = 1 N·m/A) and as inductive slew (L = 0.1 H): a ≤ 1.2/1.3875 = 0.865 m/s²,
    # j ≤ 12/1.3875 = 8.65 m/s³ (its own drive would allow 4.37 and 127).
    moment = 4 * 0.2305 + 0.4655
    assert arm2_limits.reaction_limits() == (pytest.approx(1.2 / moment),
                                             pytest.approx(12.0 / moment))
    assert derived["lateral"] == (0.0432, 0.864, 8.64)


def test_the_old_physics_gives_the_old_limits(tmp_path: Path) -> None:
    """``body.load_model`` 0 with the paper's lumped ``rotation.P`` 1.105: no load
    inertia from the body, the rotation's limits on 1.105 alone (2.17 and 18.1)."""
    import shutil

    folder = tmp_path / "parameters"
    shutil.copytree(arm2_limits.PARAMETERS, folder)
    for name, old, new in (
            ("body", '"load_model"><ssv:Integer value="1"/>',
             '"load_model"><ssv:Integer value="0"/>'),
            ("rotation", '"P"><ssv:Real value="0.0005"/>', '"P"><ssv:Real value="1.105"/>')):
        path = folder / "physical" / f"{name}.ssv"
        text = path.read_text(encoding="utf-8")
        assert old in text
        path.write_text(text.replace(old, new), encoding="utf-8")
    assert arm2_limits.largest_load_inertias(folder) == {}
    derived = arm2_limits.derive(folder)
    assert derived["rotation"] == (3.2, 2.17, 18.1)
    assert arm2_limits.reaction_limits(folder) == (math.inf, math.inf)
    assert derived["lateral"] == (0.0432, 4.37, 127.0)  # its own drive's alone
    assert {joint: derived[joint] for joint in ("stretch", "vertical")} == \
        {joint: arm2_limits.derive()[joint] for joint in ("stretch", "vertical")}


@pytest.mark.integration
def test_the_planner_defaults_and_the_shipped_set_are_the_derived_limits(fmu_dir: Path
                                                                          ) -> None:
    from fmpy import read_model_description

    derived = arm2_limits.derive()
    variables = {v.name: v for v in read_model_description(
        str(fmu_dir / "QuinticPlanner.fmu")).modelVariables}
    for joint, values in derived.items():
        for name, value in zip(("v_max", "a_max", "j_max"), values):
            assert float(variables[f"{joint}.{name}"].start) == value, (joint, name)
    assert int(variables["profile"].start) == 0
    assert arm2_limits.SCURVE_SET.read_text(encoding="utf-8") == \
        arm2_limits.ssv_text(derived)


@pytest.mark.integration
@pytest.mark.parametrize("shortest", [False, True])
def test_arm2_runs_the_jerk_limited_plan(arm2_ssp: Path, shortest: bool) -> None:
    from orchestrator.api import simulate

    result = simulate(arm2_ssp, parameter_sets=[arm2_limits.SCURVE_SET],
                      parameters={"planner.shortest": shortest},
                      variables=["rotation.q", "lateral.q", "vertical.q",
                                 "rotation.saturation_time", "lateral.peak_U",
                                 "vertical.peak_U", "planner.next_event_time"])
    t = result["time"]
    limits = [arm2_limits.derive()[name] for name in NAMES]
    plan = ViaPlan.jerk_limited(TABLE1_TIMES, TABLE1, limits, shortest=shortest, names=NAMES)
    # The master stops at every event of the plan (no step crosses a jerk switch).
    for event in plan.events:
        if event <= t[-1]:
            assert np.min(np.abs(t - event)) < 1e-9, event
    # The drives reach the final pose (within their lag at the instant the move ends:
    # measured 3.7e-6 m with the via table, when the run stops at the move's end) and
    # never clip their voltage.
    assert result["vertical.q"][-1] == pytest.approx(TABLE1[3][-1], abs=3.7e-5)
    assert result["rotation.saturation_time"][-1] == 0.0
    assert max(result["lateral.peak_U"][-1], result["vertical.peak_U"][-1]) < 24.0


def test_the_curve_at_its_edges_and_its_switch_instants() -> None:
    """(2, 3, 10): the acceleration regime, ramps of a/j = 0.3 s and holds of
    v_peak/a − a/j; the jerk switches at ramp, ramp + hold and their mirror images."""
    curve = SCurve(2.0, 3.0, 10.0)
    ramp, hold = curve.phases[0][0], curve.phases[1][0]
    assert ramp == pytest.approx(0.3) and hold > 0.0 and curve.phases[3][0] == 0.0
    d = curve.duration
    assert curve.switches() == pytest.approx((ramp, ramp + hold, d - ramp - hold, d - ramp),
                                             rel=1e-14)
    assert curve.at(d) == (1.0, 0.0, 0.0, 0.0) and curve.at(2 * d) == (1.0, 0.0, 0.0, 0.0)
    assert curve.at(0.0) == (0.0, 0.0, 0.0, 0.0) and curve.at(-1.0) == (0.0, 0.0, 0.0, 0.0)
    # Right-continuous: at a switch instant the jerk of the phase that starts there.
    assert curve.at(ramp)[3] == 0.0 and curve.at(ramp + hold)[3] == -10.0
    # A short cruise (0.51 s) is still a cruise.
    short = SCurve(0.9, 3.0, 10.0)
    assert short.phases[3][0] == pytest.approx(0.46 / 0.9, rel=1e-12)
    assert short.duration == pytest.approx(1.2 + 0.46 / 0.9, rel=1e-12)


@pytest.mark.parametrize(("bad", "name"), [((0.0, 1.0, 1.0), "speed"),
                                           ((1.0, -2.0, 1.0), "acceleration"),
                                           ((1.0, 1.0, math.inf), "jerk")])
def test_the_refused_limit_is_named(bad: tuple, name: str) -> None:
    with pytest.raises(ValueError, match=f"^{name} limit = "):
        SCurve(*bad)


def test_plan_messages_and_edges() -> None:
    limits = [arm2_limits.derive()[name] for name in NAMES]
    for axis, label in ((0, "v_max"), (3, "j_max")):
        bad = [list(lim) for lim in limits]
        bad[axis][("v_max", "a_max", "j_max").index(label)] = math.nan
        with pytest.raises(ValueError, match=f"^{NAMES[axis]}.{label} = nan must be"):
            ViaPlan.jerk_limited(TABLE1_TIMES, TABLE1, [tuple(b) for b in bad], names=NAMES)
    # A via table exactly as long as the limits allow is accepted.
    fastest = ViaPlan.jerk_limited(TABLE1_TIMES, TABLE1, limits, shortest=True, names=NAMES)
    exact = ViaPlan.jerk_limited(fastest.times, TABLE1, limits, names=NAMES)
    assert exact.times == fastest.times
    # The message names the joint that needs the time (the others do not move).
    move = ((0.0, 0.0), (0.3, 0.3), (0.0, 0.01), (0.0, 0.0))
    with pytest.raises(ValueError, match=r"\(lateral needs"):
        ViaPlan.jerk_limited((0.0, 0.01), move, limits, names=NAMES)
    with pytest.raises(ValueError):
        path_limits([1.0, 2.0], [(1.0, 1.0, 1.0)])
    with pytest.raises(ValueError):
        ViaPlan.jerk_limited(TABLE1_TIMES, TABLE1, limits, names=NAMES[:3])
