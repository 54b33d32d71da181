"""Section 5 of the report, the body's tilt: Table 2 side by side for both readings of the
paper's along-line joint, the sequential variant, the static roll of each pose."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

# -- figures ---------------------------------------------------------------------------------------
# -- report -------------------------------------------------------------------------------------
from .runs import (
    ALONG_LINE,
    FIGURES,
    FINISH_POS_TOL,
    FINISH_VEL_TOL,
    JOINTS,
    PAPER,
    SECTIONS,
    Run,
    dec,
    finish_time,
    in_window,
    md_table,
    moving_of,
    num,
    pose_at,
    static_tilt,
    via_pose,
)


def _tilt_range(run: Run, t0: float, t1: float, column: str = "body.tilt"
                ) -> tuple[float, float]:
    m = in_window(run.t, t0, t1)
    tilt = run.col(column)[m]
    return float(tilt.min()), float(tilt.max())


def _span(low: float, high: float, decimals: int = 3) -> str:
    return f"{dec(low, decimals)} … {dec(high, decimals)} ({num(high - low, 3)})"


#: The paper's words behind each reading of which joint moves along the line.
READING_TEXT = {
    4: ("the hand joint d4 (纵移, \"longitudinal move\") moves along the line: Fig. 4 "
        "names Y 纵向 (longitudinal) and Z 横向 (lateral), Y changing with the 纵移 joint "
        "in 10–15 s and Z with the 横移 joint in 5–10 s, and §1.1 says the lateral joint "
        "moves \"可沿机体横向移动\" (across the body); the longitudinal direction of a "
        "robot that walks on the line is the line. The arm's plane (rotation, stretch, "
        "lateral) is then across the line: it rolls the body, and only the hand's travel "
        "pitches it"),
    1: ("the lateral joint d1 moves along the line: Table 2 calls its move "
        "\"横移(前移)\" (lateral, *forward*), §1.1 says the insulator string is pushed "
        "out and in \"由横移关节的前后运动\" (by the lateral joint's *forward–backward* "
        "motion), and §4.3 has the robot \"前进行定位到悬垂线夹后横移前移至绝缘子夹持末端"
        "与绝缘子钢帽对齐\" (walk forward to the suspension clamp, then move the lateral "
        "joint forward until the gripper is aligned with the insulator cap); forward for a "
        "robot on a line is along the line, and the hand's \"纵移内移\" (move inward) is "
        "then across it. The arm's plane then contains the line: rotation, stretch and "
        "lateral pitch the body, and the hand's travel rolls it"),
}


def _tilt_cells(quintic: Run, cubic: Run, t0: float, t1: float
                ) -> tuple[list[str], tuple[float, float, tuple[float, float],
                                            tuple[float, float]]]:
    """The cubic's and the quintic's along-line tilt over [t0, t1] as table cells
    (min … max (range) each, whether the quintic's range is smaller), and (quintic
    range, cubic range, quintic (min, max), cubic (min, max)) [deg]."""
    qmin, qmax = _tilt_range(quintic, t0, t1)
    cmin, cmax = _tilt_range(cubic, t0, t1)
    cells = [_span(cmin, cmax), _span(qmin, qmax),
             "yes" if qmax - qmin < cmax - cmin else "**no**"]
    return cells, (qmax - qmin, cmax - cmin, (qmin, qmax), (cmin, cmax))


def _sequential_rows(seq_times: list[float], paper: dict[str, Any],
                     runs: list[tuple[Run, Run]]) -> list[list[str]]:
    """Table 2's rows for the sequential variant: each joint's segment, the paper's
    values and, per reading's (quintic, cubic) ``runs``, the tilt cells."""
    rows = []
    for k, joint in enumerate(JOINTS):
        t0, t1 = seq_times[k], seq_times[k + 1]
        row = [f"{t0:g}–{t1:g} s", joint, paper[joint][1], paper[joint][2]]
        for quintic, cubic in runs:
            row += _tilt_cells(quintic, cubic, t0, t1)[0]
        rows.append(row)
    return rows


def _paper_values(paper: dict[str, Any], joints: list[str]) -> tuple[str, str]:
    """Table 2's cubic and quintic values of the paper for the moving ``joints``."""
    cub = "; ".join(f"{j}: {paper[j][1]}" for j in joints)
    qui = "; ".join(f"{j}: {paper[j][2]}" for j in joints)
    return cub, qui


def section_tilt(quintic: Run, cubic: Run, seq: tuple[Run, Run] | None, times: list[float],
                  via: dict[str, list[float]], seq_times: list[float],
                  alt: tuple[Run, Run], alt_seq: tuple[Run, Run] | None
                  ) -> tuple[list[str], dict[str, Any]]:
    lines = [SECTIONS[4], ""]
    p = quintic.params
    slope = p["body.slope_deg"]
    shipped = int(p["body.along_line_joint"])
    other = 5 - shipped
    lines.append(
        f"The body rolls (φ, about the line) and pitches (ψ, about the horizontal axis "
        f"across it); its dual-axis inclinometer reads `body.tilt` = slope "
        f"({num(slope)}°) + ψ along the line and `body.tilt_cross` = φ across it, each "
        f"through a {num(p['body.T_sensor'])} s lag (resolution "
        f"{num(p['body.sensor_resolution'])}°, noise {num(p['body.sensor_noise'])}° in the "
        "shipped set: exact). The paper's inclinometer reads about 10° on its 10° slope, so "
        "it is the along-line axis: Table 2 is compared with `body.tilt`. Which joint moves "
        "along the line is a body parameter, `body.along_line_joint`, because the paper's "
        "wording allows two readings:")
    lines.append("")
    for reading in (shipped, other):
        mark = " (shipped)" if reading == shipped else ""
        lines.append(f"- `{reading}`, {ALONG_LINE[reading]}{mark}: {READING_TEXT[reading]}.")
    lines.append("")
    facts: dict[str, Any] = {"combined": [], "sequential": [], "along": {}}
    paper = {row[0].split()[0]: row for row in PAPER["table2"]}

    readings = ((shipped, (quintic, cubic), seq), (other, alt, alt_seq))
    header = ["segment", "action", "paper: cubic", "paper: quintic"]
    for reading, _, _ in readings:
        header += [f"{ALONG_LINE[reading]}: cubic", f"{ALONG_LINE[reading]}: quintic",
                   "quintic smaller"]
    rows = []
    for k in range(len(times) - 1):
        moving = moving_of(via, k)
        row = [f"{times[k]:g}–{times[k + 1]:g} s", " + ".join(moving),
               *_paper_values(paper, moving)]
        for reading, (q, c), _ in readings:
            cells, ranges = _tilt_cells(q, c, times[k], times[k + 1])
            facts["along"].setdefault(reading, []).append((moving, *ranges))
            row += cells
        rows.append(row)
    lines.append(
        "Table 2 side by side, the along-line reading `body.tilt` min … max (range) in "
        "degrees per Table-1 segment (Table 1 moves the rotation and the stretch together "
        "in the first segment, Table 2 lists them apart). A range is max − min over the "
        "action's segment, so it includes the ring-down of the action before. The paper's "
        "values are a field measurement quoted to 1°:")
    lines.append("")
    lines += md_table(header, rows)
    if seq is not None and alt_seq is not None:
        rows = _sequential_rows(seq_times, paper, [runs for _, _, runs in readings])
        lines.append(
            "The same for a sequential variant of the same poses (each joint alone for "
            "one segment, in the order the paper's field test describes: rotate back, then "
            "extend, then lateral, then vertical), which attributes the rotation and the "
            "stretch separately:")
        lines.append("")
        lines += md_table(header, rows)
    else:
        lines += ["Sequential variant: *skipped (quick mode)*.", ""]
    pitch = math.sqrt((p["body.K_pitch"] or p["body.m_body"] * p["body.g"] * p["body.l_body"]
                       + p["body.k_pitch_wheels"])
                      / (p["body.I_pitch"] or p["body.m_body"]
                         * (p["body.l_body"] ** 2 + p["body.r_gyration_pitch"] ** 2)))
    lines.append(
        f"The along-line reading stays within hundredths of a degree of the slope in both "
        f"readings: the wheel base holds the pitch (`k_pitch_wheels` = "
        f"{num(p['body.k_pitch_wheels'])} N·m/rad beyond gravity, the body alone at "
        f"{num(pitch / (2 * math.pi), 3)} Hz; docs/parameters.md), so at the paper's 1° "
        "resolution every row would read 10, as the paper's stretch, lateral and vertical "
        "rows do; the paper's rotation rows (7 ~ 12, 9 ~ 11) need a pitch support about as "
        "soft as gravity alone (`k_pitch_wheels` = 0, a body pivoting on one wheel) with "
        "d1 along the line. "
        f"The paper's row \"{PAPER['table2'][2][0]}\" ({PAPER['table2'][2][1]} vs "
        f"{PAPER['table2'][2][2]}) is an impact of the walking wheels on the line hardware, "
        "not an arm motion; it is outside the model.")
    lines.append("")

    # The cross-line reading (the roll) of the shipped reading, with the static roll.
    pose0 = via_pose(via, 0)

    def static_roll(run: Run) -> Any:
        return static_tilt(run.params, pose_at(run), pose0) - slope

    static_all = static_roll(quintic)

    def static_range(t0: float, t1: float) -> tuple[float, float]:
        m = in_window(quintic.t, t0, t1)
        return float(np.min(static_all[m])), float(np.max(static_all[m]))

    rows = []
    cross = "body.tilt_cross"
    for k in range(len(times) - 1):
        moving = moving_of(via, k)
        qmin, qmax = _tilt_range(quintic, times[k], times[k + 1], cross)
        cmin, cmax = _tilt_range(cubic, times[k], times[k + 1], cross)
        smin, smax = static_range(times[k], times[k + 1])
        facts["combined"].append((moving, qmax - qmin, cmax - cmin, smax - smin,
                                  (qmin, qmax), (cmin, cmax)))
        rows.append([f"{times[k]:g}–{times[k + 1]:g} s", " + ".join(moving),
                     _span(cmin, cmax), _span(qmin, qmax),
                     "yes" if qmax - qmin < cmax - cmin else "**no**", _span(smin, smax)])
    if quintic.stop_time > times[-1]:
        qmin, qmax = _tilt_range(quintic, times[-1], quintic.stop_time, cross)
        cmin, cmax = _tilt_range(cubic, times[-1], cubic.stop_time, cross)
        smin, smax = static_range(times[-1], quintic.stop_time)
        rows.append([f"{times[-1]:g}–{quintic.stop_time:g} s", "(rest, ring-down)",
                     _span(cmin, cmax), _span(qmin, qmax),
                     "yes" if qmax - qmin < cmax - cmin else "no", _span(smin, smax)])
    lines.append(
        f"The cross-line reading `body.tilt_cross` (the roll, {ALONG_LINE[shipped]}), "
        "min … max (range) in degrees, which no row of Table 2 reports. The last column "
        "is the static roll of the pose the drives pass through (formula below, quintic "
        "run): both plans pass through the same poses, only at different times, so this "
        "quasi-static part is the same for both and only the rest of the range depends "
        "on the plan's order:")
    lines.append("")
    lines += md_table(["segment", "action", "ours: cubic", "ours: quintic",
                     "ours: quintic range smaller", "ours: static roll of the pose"], rows)
    if seq is not None:
        rows = []
        seq_static = static_roll(seq[0])
        for k, joint in enumerate(JOINTS):
            t0, t1 = seq_times[k], seq_times[k + 1]
            qmin, qmax = _tilt_range(seq[0], t0, t1, cross)
            cmin, cmax = _tilt_range(seq[1], t0, t1, cross)
            m = in_window(seq[0].t, t0, t1)
            smin, smax = float(np.min(seq_static[m])), float(np.max(seq_static[m]))
            facts["sequential"].append((joint, qmax - qmin, cmax - cmin, smax - smin))
            rows.append([f"{t0:g}–{t1:g} s", joint, _span(cmin, cmax), _span(qmin, qmax),
                         "yes" if qmax - qmin < cmax - cmin else "**no**",
                         _span(smin, smax)])
        lines.append("The cross-line reading in the sequential variant:")
        lines.append("")
        lines += md_table(["segment", "action", "ours: cubic", "ours: quintic",
                         "ours: quintic range smaller", "ours: static roll of the pose"],
                        rows)
    rows = []
    facts["static"] = []
    rest_times = times[1:] + ([quintic.stop_time] if quintic.stop_time > times[-1] else [])
    for tv in rest_times:
        k = min(len(times) - 1, max(i for i, t in enumerate(times) if t <= tv + 1e-9))
        expect = static_tilt(p, via_pose(via, k), pose0) - slope
        facts["static"].append((tv, expect))
        rows.append([f"{tv:g} s", f"{dec(via['rotation'][k], 4)}, {dec(via['stretch'][k], 4)}, "
                     f"{dec(via['lateral'][k], 4)}", dec(expect, 4),
                     dec(quintic.at(cross, tv), 4), dec(cubic.at(cross, tv), 4)])
    lines.append(
        "Cross-line reading at the rest points against the static roll of the body model "
        "(BodyTilt readme): at rest only gravity acts, M = −g Σ m z with z = z_base + d1 + "
        "r cos θ2 (r = d3 − l_arm/2 for the arm's centre of mass, d3 for the hand), and "
        "the static roll is φ = (M(pose) − M(initial pose))/(K + K_arm), K the hanging "
        "body's roll stiffness and K_arm that of the masses' weight at their depth. With "
        "the arm vertical (θ2 = ±π/2, every Table-1 via point) only the lateral joint d1 "
        "moves the masses across the line, so only the lateral travel leaves a lasting "
        "roll. The rows at the end of a segment still contain the ring-down of its "
        f"motion. At 0 s both read {dec(quintic.at(cross, 0.0), 4)}° (the body is trimmed "
        "in the initial pose):")
    lines.append("")
    lines += md_table(["t", "Table-1 pose θ2, d3, d1", "static roll [deg]",
                     "ours: quintic", "ours: cubic"], rows)
    rows = []
    finish: dict[str, list[float]] = {"quintic": [], "cubic": []}
    for k in range(len(times) - 1):
        moving = moving_of(via, k)
        cells = []
        for name, run in (("quintic", quintic), ("cubic", cubic)):
            ft = max(finish_time(run, j, times[k], times[k + 1], via[j][k + 1],
                                  via[j][k + 1] - via[j][k]) for j in moving)
            finish[name].append(ft)
            cells.append(dec(ft, 3))
        rows.append([f"{times[k]:g}–{times[k + 1]:g} s", " + ".join(moving), *cells,
                     dec(finish["cubic"][-1] - finish["quintic"][-1], 3)])
    facts["finish"] = finish
    lines.append(
        "Finishing time of each action, ours: the first time from which every moving "
        f"joint (drive output) stays within {FINISH_POS_TOL:g} of its travel from the "
        f"target and below {FINISH_VEL_TOL:g} of the action's peak planned speed, read at "
        f"the communication points (every {quintic.step_size:g} s, the resolution of these "
        "times). The paper states only that the quintic plan takes less time; the nominal "
        "segment ends are the same (Table 1) for both:")
    lines.append("")
    lines += md_table(["segment", "action", "quintic [s]", "cubic [s]", "cubic − quintic [s]"],
                    rows)
    lines += [f"![tilt](figures/{FIGURES[4]})", ""]
    return lines, facts
