"""arm2's studies without the sweeps: the cases they generate, the metrics they ask for
(checked against the real system) and their analysis of a table, on hand-made tables
with answers worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from arm2.studies import common, motion_time, robustness

PI = math.pi


def test_the_plan_and_limits_are_read_from_the_parameter_sets() -> None:
    plan = common.table1()
    assert plan.times == (0.0, 5.0, 10.0, 15.0)
    assert plan.via["rotation"] == (-PI / 2, PI / 2, PI / 2, PI / 2)
    assert plan.via["lateral"] == (0.0085, 0.0085, 0.1865, 0.1865)
    assert common.slope_deg() == 10.0 and common.supply_voltage() == 24.0


def test_each_segment_moves_its_table1_joints_only() -> None:
    found = motion_time.segments()
    assert [s["moving"] for s in found] == [("rotation", "stretch"), ("lateral",),
                                           ("vertical",)]
    assert found[1]["label"] == "lateral (5-10 s)"
    case = motion_time.segment_case(found[2], "cubic", 1.25, "λ 25, L 100 mH")
    assert case == {"planner.order": "3", "planner.profile": "0", "planner.via_times": "0 1.25",
                    "planner.rotation.via": "1.5707963267948966 1.5707963267948966",
                    "planner.stretch.via": "0.4655 0.4655",
                    "planner.lateral.via": "0.1865 0.1865",
                    "planner.vertical.via": "-0.1585 -0.001",
                    **{f"{j}.bandwidth": "25.0" for j in common.JOINTS},
                    **{f"{j}.L": "0.1" for j in common.JOINTS}}
    jerk = motion_time.segment_case(found[0], "jerk-limited", 2.0, "λ 50, L 1 mH")
    assert (jerk["planner.profile"], jerk["rotation.L"], jerk["vertical.bandwidth"]) == (
        "1", "0.001", "50.0")


def _row(segment: int, plan: str, duration: float, *, variant: str = "λ 50, L 100 mH",
         peak: float = 10.0, clip: float = 0.0, limited: float = 0.0, hot: float = 300.0,
         beyond: float = 0.0, rot_err: float = 1e-6, lin_err: float = 1e-7,
         tilt: tuple[float, float] = (8.0, 10.0), status: str = "completed",
         error: str = "") -> dict:
    segment_list = motion_time.segments()
    row = {**motion_time.segment_case(segment_list[segment], plan, duration, variant),
           "status": status, "error": error, "tilt_min": tilt[0], "tilt_max": tilt[1]}
    for joint in common.JOINTS:
        row[f"peak_U_{joint}"] = peak if joint == "rotation" else 1.0
        row[f"saturation_{joint}"] = clip if joint == "stretch" else 0.0
        row[f"current_limit_{joint}"] = limited if joint == "rotation" else 0.0
        row[f"overcurrent_{joint}"] = 0.0
        row[f"following_{joint}"] = beyond if joint == "lateral" else 0.0
        row[f"winding_{joint}"] = hot if joint == "rotation" else 298.15
        row[f"copper_{joint}"] = 1.0
        row[f"jerk_{joint}"] = 2.0
        row[f"track_err_{joint}"] = rot_err if joint == "rotation" else lin_err
    return row


def _assessed(rows: list[dict]) -> pd.DataFrame:
    table = motion_time.identify(pd.DataFrame(rows), motion_time.segments())
    return motion_time.assess(table, slope=10.0, u_max=24.0, tilt_limit=3.0)


def test_the_cross_line_reading_counts_in_the_tilt_band() -> None:
    """Both axes of the inclinometer: a roll of 3.2 deg across the line fails the band
    although the along-line reading stays at the slope; one of 2 deg decides the margin
    when it is the larger deviation."""
    rows = [{**_row(0, "quintic", 2.0, tilt=(9.9, 10.1)), "tilt_cross_min": -3.2,
             "tilt_cross_max": 0.5},
            {**_row(0, "quintic", 2.5, tilt=(9.9, 10.1)), "tilt_cross_min": -0.3,
             "tilt_cross_max": 2.0}]
    frame = _assessed(rows)
    assert list(frame["tilt_deviation"]) == pytest.approx([3.2, 2.0], rel=1e-12)
    assert list(frame["feasible"]) == [False, True]
    assert frame.iloc[0]["binding"] == "tilt"
    assert "tilt_cross_max=max(body.tilt_cross)" in motion_time.metrics()


def test_margins_and_feasibility_by_hand() -> None:
    frame = _assessed([
        _row(0, "quintic", 2.0, peak=18.0, rot_err=5e-4, tilt=(7.5, 10.2)),  # all inside
        _row(0, "quintic", 1.0, peak=24.0, clip=0.004),   # clipped 4 ms: allowed
        _row(0, "quintic", 0.9, peak=24.0, clip=0.006),   # clipped 6 ms: not
        _row(0, "quintic", 1.5, lin_err=2e-4, beyond=0.05),   # beyond the window
        _row(0, "quintic", 1.2, tilt=(6.9, 10.0)),          # tilt 3.1 deg off
        _row(0, "quintic", 1.1, limited=0.01),              # the current limit reached
        _row(0, "quintic", 1.3, hot=400.0),                 # the winding too hot
        _row(0, "quintic", 0.8, status="failed"),
        _row(0, "jerk-limited", 0.7, status="failed",
             error="invalid parameter: via_times: segment 1 (0-0.7 s) lasts 0.7 s, shorter "
                   "than the 2.5 s its limits allow (stretch needs 2 s alone)"),
    ])
    first = frame.iloc[0]
    assert (first["segment"], first["plan"], first["variant"], first["duration"]) == (
        0, "quintic", "λ 50, L 100 mH", 2.0)
    assert first["voltage_margin"] == 6.0 and first["margin_voltage"] == 0.25
    assert first["tracking_ratio"] == pytest.approx(0.5, rel=1e-12)
    assert first["margin_following"] == pytest.approx(0.5, rel=1e-12)
    assert first["tilt_deviation"] == pytest.approx(2.5, rel=1e-12)  # 10 - 7.5
    assert first["margin_tilt"] == pytest.approx(1 - 2.5 / 3, rel=1e-12)
    assert first["margin_thermal"] == pytest.approx(1 - 1.85 / 100, rel=1e-12)
    assert first["copper"] == 4.0 and first["binding"] == "tilt" and bool(first["feasible"])
    assert list(frame["feasible"]) == [True, False, False, False, False, False, False,
                                       False, False]
    assert list(frame["binding"]) == ["tilt", "voltage", "voltage", "following", "tilt",
                                      "current", "thermal", "run failed", "plan limits"]
    # 4 ms at the limit is within the allowance: what fails there is the voltage margin
    # of 0 (peak |U| = U_max), not the clipping.
    assert frame.iloc[1]["margin_voltage"] == 0.0 and frame.iloc[2]["margin_voltage"] == -1.0


def test_a_failed_run_without_metrics_is_infeasible() -> None:
    failed = _row(0, "quintic", 1.0, status="failed")
    failed.update({name: math.nan for name in failed
                   if name.startswith(("peak_U_", "saturation_", "track_err_", "tilt_",
                                       "current_limit_", "overcurrent_", "following_",
                                       "winding_", "copper_", "jerk_"))})
    frame = _assessed([failed, _row(0, "quintic", 2.0)])
    assert list(frame["feasible"]) == [False, True]
    assert frame.iloc[0]["binding"] == "run failed"


def test_brackets_refinement_and_the_shortest_duration() -> None:
    def row(plan: str, t: float, edge: float) -> dict:
        return _row(1, plan, t, clip=0.01 if t < edge else 0.0)

    rows = [row("cubic", t, 2.4) for t in (1.0, 2.0, 3.0, 4.0)]
    rows += [row("quintic", t, 2.9) for t in (1.0, 2.0, 3.0, 4.0)]
    rows += [row("jerk-limited", t, 2.9) for t in (1.0, 2.0, 3.0, 4.0)]
    frame = _assessed(rows)
    key = (1, "cubic", "λ 50, L 100 mH")
    assert motion_time.brackets(frame)[key] == {"shortest": 3.0, "below": 2.0,
                                                "monotone": True}
    new = motion_time.refine(frame, points=4)
    assert new[key] == [2.2, 2.4, 2.6, 2.8] and len(new) == 3
    frame = _assessed(rows + [row("cubic", t, 2.4) for t in new[key]]
                      + [row(p, t, 2.9) for p in ("quintic", "jerk-limited")
                         for t in new[(1, p, "λ 50, L 100 mH")]])
    found = motion_time.brackets(frame)
    assert found[key] == {"shortest": 2.4, "below": 2.2, "monotone": True}
    assert found[(1, "quintic", "λ 50, L 100 mH")]["shortest"] == 3.0
    lateral = [r for r in motion_time.summary(frame, motion_time.segments())
               if r["segment"] == 1 and r["variant"] == "λ 50, L 100 mH"]
    assert [r["fails_below_by"] for r in lateral] == ["voltage"] * 3
    assert lateral[0]["copper"] == 4.0 and lateral[0]["jerk"] == {"lateral": 2.0}
    assert motion_time.conclusion(lateral) == [
        "* lateral (5-10 s): the cubic plan allows the shortest motion on every drive "
        "(within 2 %) (λ 50, L 100 mH: cubic 2.4 s, quintic 3 s, jerk-limited 3 s)."]
    # a refinement step below the resolution stops the search
    assert motion_time.refine(frame, points=4, resolution=0.25) == {}


def test_the_conclusion_says_when_the_answer_depends_on_the_drive() -> None:
    rows = [_row(1, plan, t, variant=v, clip=0.01 if t < edge else 0.0)
            for v, edges in (("λ 25, L 100 mH", {"cubic": 3.0, "quintic": 2.0}),
                             ("λ 100, L 100 mH", {"cubic": 1.5, "quintic": 2.0}))
            for plan, edge in edges.items() for t in (1.0, 1.5, 2.0, 3.0)]
    lines = motion_time.conclusion(motion_time.summary(_assessed(rows),
                                                       motion_time.segments()))
    assert lines[1].startswith("* lateral (5-10 s): which plan is fastest depends on the "
                               "drive: λ 25, L 100 mH: quintic; λ 100, L 100 mH: cubic")


def test_a_feasible_duration_below_an_infeasible_one_is_flagged() -> None:
    frame = _assessed([_row(2, "quintic", 1.0), _row(2, "quintic", 2.0, clip=0.1),
                       _row(2, "quintic", 3.0)])
    assert motion_time.brackets(frame)[(2, "quintic", "λ 50, L 100 mH")] == {
        "shortest": 3.0, "below": 2.0, "monotone": False}


def test_other_tilt_limits_from_the_same_table() -> None:
    rows = [_row(0, "quintic", 1.0, tilt=(7.2, 10.0)), _row(0, "quintic", 2.0, tilt=(7.4, 10.0)),
            _row(0, "quintic", 3.0, tilt=(7.6, 10.0))]
    found = motion_time.shortest_for_limits(_assessed(rows), (2.5, 2.7, 3.0), slope=10.0,
                                            u_max=24.0)
    key = (0, "quintic", "λ 50, L 100 mH")
    assert {x: v[key] for x, v in found.items()} == {2.5: 3.0, 2.7: 2.0, 3.0: 1.0}


def test_body_sample_is_seeded_in_range_and_stratified() -> None:
    bodies = robustness.sample_bodies(50, seed=7)
    assert bodies == robustness.sample_bodies(50, seed=7)
    assert bodies != robustness.sample_bodies(50, seed=8)
    column = {"resistance": "rotation.R", "motor_constant": "stretch.K_M",
              "guide_friction": "lateral.friction_mu",
              "bearing_friction": "rotation.friction_mu", "bandwidth": "vertical.bandwidth"}
    nominal = robustness.nominal_body()
    for name in ("m_body", "l_body", "r_gyration", "h_base", "z_base", "resistance",
                 "motor_constant", "guide_friction", "bearing_friction", "bandwidth",
                 "r_gyration_pitch", "k_pitch_wheels", "k_clamp"):
        _, low, high, _, _ = robustness.RANGES[name]
        key = column.get(name, f"body.{name}")
        scale = nominal[key] if name in ("resistance", "motor_constant") else 1.0
        values = np.array([b[key] for b in bodies]) / scale
        assert values.min() >= low and values.max() <= high
        # Latin hypercube: exactly one value in each of the 50 strata of probability
        u = (np.log(values / low) / math.log(high / low)
             if robustness.RANGES[name][0] == "loguniform" else (values - low) / (high - low))
        assert sorted(np.floor(u * 50).astype(int)) == list(range(50))
    # Every body can exist: its own inertia and stiffness follow from its mass layout
    # (the FMU refuses any other), and the damping ratio is in range.
    g = robustness.body_parameters()["g"]
    inertia = [b["body.m_body"] * (b["body.l_body"] ** 2 + b["body.r_gyration"] ** 2)
               for b in bodies]
    stiffness = [b["body.m_body"] * g * b["body.l_body"] + b["body.k_clamp"] for b in bodies]
    assert all(i >= b["body.m_body"] * b["body.l_body"] ** 2 for i, b in zip(inertia, bodies))
    zeta = [b["body.c_body"] / (2 * math.sqrt(k * i))
            for b, k, i in zip(bodies, stiffness, inertia)]
    assert 0.03 <= min(zeta) and max(zeta) <= 0.30
    # The pitch from the same mass layout and the wheel base: a body that can exist
    # (I_p >= m l^2, K_p >= m g l), its damping ratio in range.
    for b in bodies:
        mass, depth = b["body.m_body"], b["body.l_body"]
        pitch_inertia = mass * (depth ** 2 + b["body.r_gyration_pitch"] ** 2)
        pitch_stiffness = mass * g * depth + b["body.k_pitch_wheels"]
        ratio = b["body.c_pitch"] / (2 * math.sqrt(pitch_stiffness * pitch_inertia))
        assert 0.03 <= ratio <= 0.30 and b["body.k_pitch_wheels"] >= 0.0
    assert all(type(v) is float for b in bodies for v in b.values())
    # Every motor stays passive (K_M = K_a), all drives share one resistance factor, the
    # two guides one friction.
    for b in bodies:
        assert all(b[f"{j}.K_M"] == b[f"{j}.K_a"] for j in common.JOINTS)
        assert b["rotation.R"] == b["vertical.R"]
        assert b["lateral.friction_mu"] == b["vertical.friction_mu"] == \
            b["stretch.friction_mu"]
        assert b["rotation.friction_radius"] == robustness.BEARING_RADIUS
        assert len({b[f"{j}.bandwidth"] for j in common.JOINTS}) == 1


def test_nominal_body_and_paired_cases() -> None:
    nominal = robustness.nominal_body()
    motors = {f"{j}.{n}": (1.0 if n == "R" or j == "rotation" else 0.5)
              for j in common.JOINTS for n in ("R", "K_M", "K_a")}
    assert nominal == {"body.m_body": 60.0, "body.l_body": 0.4, "body.r_gyration": 0.3,
                       "body.c_body": 12.0, "body.k_clamp": 0.0, "body.h_base": 0.3,
                       "body.z_base": 0.0, "body.r_gyration_pitch": 0.35,
                       "body.k_pitch_wheels": 5000.0, "body.c_pitch": 60.0, **motors,
                       **{f"{j}.friction_mu": 0.0 for j in common.JOINTS},
                       "rotation.friction_radius": 0.0,
                       **{f"{j}.bandwidth": 50.0 for j in common.JOINTS}}
    # the shipped damping ratio (of the body alone: I = 15, K = 235.2) is in the range
    assert 0.03 < 12.0 / (2 * math.sqrt(60 * 9.8 * 0.4 * 60 * (0.4**2 + 0.3**2))) < 0.30
    cases = robustness.cases([nominal])
    assert [c["planner.order"] for c in cases] == ["3", "5"]
    assert cases[0]["body.m_body"] == "60.0" and cases[0]["stretch.K_M"] == "0.5"
    # every controller keeps the nominal motor, whatever the plant
    sample = robustness.cases(robustness.sample_bodies(2, seed=3))[0]
    assert sample["rotation.controller_R"] == "1.0" and sample["rotation.R"] != "1.0"
    assert set(robustness.CASE_COLUMNS) | set(robustness.CONTROLLER_COLUMNS) | {
        "planner.order"} == set(cases[0])


def test_sequential_plan_moves_one_joint_per_segment() -> None:
    parameters, stop = robustness.plan_parameters()
    assert stop == 20.0 and parameters["planner.via_times"] == "0.0 5.0 10.0 15.0 20.0"
    assert parameters["planner.stretch.via"] == "0.3155 0.3155 0.4655 0.4655 0.4655"
    windows = [(0.0, 5.0), (5.0, 10.0), (10.0, 15.0), (15.0, 20.0)]
    joints = ["rotation", "stretch", "lateral", "vertical"]
    assert [(a["action"], a["column"], a["window"]) for a in robustness.actions()] == [
        *[(j, "body.tilt", w) for j, w in zip(joints, windows)],
        *[(f"{j}_cross", "body.tilt_cross", w) for j, w in zip(joints, windows)]]
    assert robustness.actions()[4]["label"] == "rotation, across the line"
    assert robustness.metrics(robustness.actions())[4] == \
        "tilt_range_rotation_cross=range(body.tilt_cross, window=0:5)"


def test_paired_analysis_by_hand() -> None:
    acts = robustness.actions()[:1]
    rows = []
    # four bodies: quintic smaller in 3 of them; one body's cubic run failed (dropped)
    for k, (cubic, quintic) in enumerate([(1.0, 0.9), (2.0, 1.5), (1.0, 1.2), (3.0, 2.0)]):
        body = {c: float(k) for c in robustness.CASE_COLUMNS}
        rows.append({**body, "planner.order": 3, "status": "completed",
                     "tilt_range_rotation": cubic})
        rows.append({**body, "planner.order": 5, "status": "completed",
                     "tilt_range_rotation": quintic})
    rows.append({**{c: 9.0 for c in robustness.CASE_COLUMNS}, "planner.order": 3,
                 "status": "failed", "tilt_range_rotation": math.nan})
    rows.append({**{c: 9.0 for c in robustness.CASE_COLUMNS}, "planner.order": 5,
                 "status": "completed", "tilt_range_rotation": 0.1})
    pairs = robustness.paired(pd.DataFrame(rows), acts)
    assert len(pairs) == 4
    (result,) = robustness.analyse(pairs, acts)
    assert (result["quintic_smaller"], result["bodies"], result["probability"]) == (3, 4, 0.75)
    # differences cubic - quintic: 0.1, 0.5, -0.2, 1.0 -> median (0.1 + 0.5) / 2
    assert result["median_difference"] == pytest.approx(0.3, rel=1e-12)
    assert result["cubic"][0] == 1.0 and result["cubic"][-1] == 3.0
    assert result["quintic"][3] == pytest.approx(1.35, rel=1e-12)  # median of 0.9 1.2 1.5 2
    # against the 0.01-deg resolution: the quintic smaller by more in 3, the cubic in 1
    assert (result["quintic_better"], result["cubic_better"]) == (3, 1)
    (line,) = robustness.conclusion([result])
    assert line == ("* rotation, along the line (0–5 s): the quintic's range is the "
                    "smaller in 3 of 4 "
                    "samples (75 %, 95 % interval 30–95 %), beyond the 0.01° resolution the "
                    "quintic is the smaller in 3 (75 %) and the cubic in 1 (25 %); median "
                    "difference cubic − quintic 0.3°.")
    tiny = {**result, "quintic_better": 0, "cubic_better": 0}
    assert "never differ by more than the inclinometer's 0.01° resolution" in \
        robustness.conclusion([tiny])[0]


def test_wilson_interval_known_values() -> None:
    # Wilson 95 % intervals as tabulated (e.g. Newcombe 1998): 5/10 -> 0.2366-0.7634,
    # 0/10 -> 0-0.2775, 10/10 -> 0.7225-1
    assert common.wilson_interval(5, 10) == pytest.approx((0.2366, 0.7634), abs=5e-5)
    assert common.wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=5e-5)
    assert common.wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=5e-5)


@pytest.mark.integration
def test_the_studies_metrics_fit_the_system(arm2_ssp) -> None:
    """Every metric of both studies parses and names real columns with the expected
    units (the check a sweep makes before its first case)."""
    from orchestrator.run import check
    from orchestrator.study.metrics import check_metrics, parse_metrics, result_units
    from orchestrator.system import unit_name

    system = check(arm2_ssp)
    outputs = {f"{c}.{v}": unit_name(system.components[c].variables[v])
               for c, v in system.columns()}
    for specs, stop in ((motion_time.metrics(), 8.0),
                        (robustness.metrics(robustness.actions()), 20.0)):
        metrics = parse_metrics(specs)
        check_metrics(metrics, outputs, start_time=0.0, stop_time=stop)
        units = result_units(metrics, outputs)
        for name, unit in units.items():
            if name.startswith("track_err_"):
                assert unit == common.JOINT_UNIT[name.removeprefix("track_err_")], name
            elif name.startswith("tilt_"):
                assert unit == "deg", name
            elif name.startswith("peak_U_"):
                assert unit == "V", name
            elif name.startswith("winding_"):
                assert unit == "K", name
            elif name.startswith("copper_"):
                assert unit == "J", name
            elif name.startswith("jerk_"):
                joint = name.removeprefix("jerk_")
                assert unit == f"{common.JOINT_UNIT[joint]}/s3", name
            else:
                assert unit == "s", name


def test_a_resumed_table_counts_the_latest_run_of_a_case() -> None:
    """After the system changed, a resumed sweep's table holds the older run of a case
    beside the new one (the archive is part of a case's identity)."""
    old = {**_row(1, "quintic", 2.0, clip=0.1), "started_at": "2026-12-24T10:00:00"}
    new = {**_row(1, "quintic", 2.0), "started_at": "2026-12-24T11:00:00"}
    frame = _assessed([new, old])
    assert len(frame) == 1 and bool(frame.iloc[0]["feasible"])
    acts = robustness.actions()[:1]
    body = {c: 1.0 for c in robustness.CASE_COLUMNS}
    rows = [{**body, "planner.order": order, "status": "completed",
             "tilt_range_rotation": value, "started_at": when}
            for order, value, when in ((3, 9.0, "10:00"), (5, 9.0, "10:00"),
                                       (3, 2.0, "11:00"), (5, 1.0, "11:00"))]
    pairs = robustness.paired(pd.DataFrame(rows), acts)
    assert list(pairs["rotation_cubic"]) == [2.0] and list(pairs["rotation_quintic"]) == [1.0]
