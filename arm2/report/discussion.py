"""Section 6 of the report: where our numbers differ from the paper's and why, with the
answers of the two studies (robustness of Table 2, the shortest motion time)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .runs import (
    ALONG_LINE,
    JOINTS,
    PAPER,
    SECTIONS,
    OpenLoopJoint,
    Run,
    arm_at_rest,
    as_floats,
    body_inertia,
    body_stiffness,
    dec,
    in_window,
    num,
    plan_of,
)

# -- figures ---------------------------------------------------------------------------------------

# -- report -------------------------------------------------------------------------------------



def section_discussion(quintic: Run, cubic: Run, analysis: list[OpenLoopJoint],
                        loads: dict[str, Any], tilt: dict[str, Any]) -> list[str]:
    p = quintic.params
    lines = [SECTIONS[5], ""]
    r = loads["rot_load"]
    lever = PAPER["adams_peak"]["rotation"] * 1e-3 / ((p["body.m_arm"] + p["body.m_hand"])
                                                       * p["body.g"])
    ratio = loads["rotation"]["peak_q"] / loads["rotation"]["adams"]
    within = all(max(loads[j]["tau_q"], loads[j]["tau_c"]) < loads[j]["cap"] for j in JOINTS)
    lines.append(
        "**Open loop (§1).** Eq. (15)–(19) are reproduced to rounding; the `paper` set is "
        "the only place where the printed, dimensionally inconsistent coefficients are used "
        "(E4). The paper reports no open-loop numbers to compare with.")
    lines.append("")
    lines.append(
        f"**Loads (§3).** Our rotation load peaks at {num(loads['rotation']['peak_q'])} N·m, "
        f"{num(ratio, 3)}× the paper's ADAMS {num(loads['rotation']['adams'])} N·m. Ours is "
        "the static moment of arm 2 and hand 2 (the paper's 4 kg + 1 kg) about the rotation "
        f"axis with the arm horizontal (d3 = {num(r['d3'], 3)} m there); the ADAMS value "
        f"would need the 5 kg to sit {num(lever * 1e3, 2)} mm from the axis, so the paper's "
        "ADAMS model must be counterbalanced or have a different geometry, which it does "
        "not publish. Our stretch load is the weight component along the arm, up to "
        f"{num(loads['stretch_load_peak'])} N with the arm vertical, against ADAMS "
        f"{num(loads['stretch']['adams'])} N, which the paper says is mainly *friction*. Our "
        "lateral and vertical drives feel only inertia in the physical set (no friction), "
        f"{num(loads['lateral']['peak_q'], 3)} N and {num(loads['vertical']['peak_q'], 3)} N, "
        f"against ADAMS {num(loads['lateral']['adams'])} N and "
        f"{num(loads['vertical']['adams'])} N, which the paper attributes to friction and "
        "to coupling from the rotation and stretch; the `adams` set's friction reproduces "
        f"them ({num(loads['lateral']['own_adams'], 4)} N and "
        f"{num(loads['vertical']['own_adams'], 4)} N) with one effective coefficient. "
        "The paper's conclusion — every motor's capacity exceeds the required torque — " + (
            "holds for our loads too (table in §3), including the cubic plan."
            if within else "does **not** hold for our loads (table in §3)."))
    lines.append("")
    lines += _discussion_tilt(quintic, tilt)
    fq, fc = tilt["finish"]["quintic"], tilt["finish"]["cubic"]
    earlier = sum(1 for a, b in zip(fq, fc) if a < b)
    lines.append(
        "**Timing.** With the same Table-1 segment times both plans end their motions at "
        f"the same nominal instants; by our finishing criterion the quintic enters its "
        f"tolerance band earlier in {earlier} of {len(fq)} actions, because it approaches "
        "its target more gently. That is a property of the band, not a shorter motion, "
        "so it does not answer the paper's \"quintic takes less time\". What does is the "
        "shortest duration each plan allows within the drives' limits, the motion-time "
        "study (`docs/studies/motion-time.md`)" + _motion_time_answer() + ". The paper "
        "gives no times to compare with.")
    lines.append("")
    lines.append(
        "**What is not reproduced at all.** The ADAMS curves of Fig. 3 and the Y jitter "
        "of Fig. 4 (ADAMS contact/friction model, not published), the field measurements "
        "of Table 2 and Fig. 5, and the walking-wheel impact row of Table 2.")
    return lines


#: The robustness study's table (docs/studies/robustness.csv), cited by §6.
ROBUSTNESS_TABLE = Path(__file__).resolve().parents[2] / "docs" / "studies" / "robustness.csv"


def _robustness_answer() -> str:
    """How far the agreement holds beyond our one body: the robustness study's
    probabilities per action, as sentences (without the table: that it is missing, so
    that the page never omits the answer silently)."""
    import csv

    if not ROBUSTNESS_TABLE.is_file():
        return (" The robustness study's table `docs/studies/robustness.csv` is missing "
                "(`python -m arm2.studies robustness` writes it): how far the agreement "
                "holds beyond our one body is not stated here.")
    with ROBUSTNESS_TABLE.open(encoding="utf-8") as stream:
        rows = list(csv.DictReader(stream))
    cells = "; ".join(
        f"{r['action']} {100 * float(r['probability']):.0f} % (95 % interval "
        f"{100 * float(r['interval_low']):.0f}–{100 * float(r['interval_high']):.0f} %; "
        f"smaller by more than the inclinometer's 0.01° resolution in "
        f"{int(r['quintic_better'])} of {int(r['bodies'])}, larger by that much in "
        f"{int(r['cubic_better'])})" for r in rows)
    # Read as: the quintic tilts less (its range the smaller in at least 90 % of the
    # systems), more (in at most 10 %), or it depends on the system.
    verdicts: dict[str, list[str]] = {"it does": [], "it does not": [], "it depends on the "
                                      "system": []}
    for r in rows:
        share = float(r["probability"])
        key = "it does" if share >= 0.9 else "it does not" if share <= 0.1 else \
            "it depends on the system"
        verdicts[key].append(r["action"])
    said = "; ".join(f"{key} for {', '.join(actions)}" for key, actions in verdicts.items()
                     if actions)
    return (" Beyond our one body, the robustness study (`docs/studies/robustness.md`: "
            "bodies, motors, guide friction and controller mismatch sampled, the "
            "sequential plan) gives the share of systems in which the quintic's range is "
            f"the smaller: {cells}. Whether the quintic tilts the body less (in at least "
            f"90 % of the systems) therefore depends on the action: {said}.")


#: The motion-time study's table (docs/studies/motion-time.csv), cited by §6.
MOTION_TIME_TABLE = Path(__file__).resolve().parents[2] / "docs" / "studies" / "motion-time.csv"


def _motion_time_answer(drive: str = "λ 50, L 100 mH") -> str:
    """The study's shortest feasible T per segment and plan on the shipped drive, as a
    clause (without the table: that it is missing)."""
    import csv

    if not MOTION_TIME_TABLE.is_file():
        return (": the motion-time study's table `docs/studies/motion-time.csv` is missing "
                "(`python -m arm2.studies motion-time` writes it), so the shortest "
                "durations are not stated here")
    with MOTION_TIME_TABLE.open(encoding="utf-8") as stream:
        rows = [r for r in csv.DictReader(stream) if r["variant"] == drive]
    parts = {}
    for row in rows:
        value = f"{float(row['shortest']):.3g} s" if row["shortest"] else "none"
        parts.setdefault(row["label"], []).append(f"{row['plan']} {value}")
    cells = "; ".join(f"{label}: {', '.join(plans)}" for label, plans in parts.items())
    return (f": on the shipped drive (bandwidth 50 1/s, L = 100 mH) the shortest feasible "
            f"durations are {cells}, and the page shows how the answer moves with the "
            "drive's bandwidth and inductance")


def _segment_of(comb: list[Any], joint: str) -> Any:
    """The Table-1 segment in which ``joint`` moves (first one), or None."""
    return next((c for c in comb if joint in c[0]), None)


def _discussion_tilt(quintic: Run, tilt: dict[str, Any]) -> list[str]:
    """The tilt paragraphs of §6: magnitudes, lasting shift, quintic vs cubic."""
    p = quintic.params
    comb = tilt["combined"]
    paper = {row[0].split()[0]: row for row in PAPER["table2"]}
    rot, lat, ver = (_segment_of(comb, j) for j in ("rotation", "lateral", "vertical"))
    # The roll with the arm in its start pose (the arm's share included).
    start = tuple(as_floats(p[f"planner.{j}.via"])[0] for j in ("rotation", "stretch", "lateral"))
    arm_inertia, arm_stiffness = arm_at_rest(p, start)  # type: ignore[arg-type]
    inertia, stiffness = body_inertia(p) + arm_inertia, body_stiffness(p) + arm_stiffness
    freq = math.sqrt(stiffness / inertia) / (2 * math.pi)
    zeta = p["body.c_body"] / (2 * math.sqrt(stiffness * inertia))
    lines: list[str] = []

    def span(c: Any, k: int) -> str:
        lo, hi = c[k]
        return f"{dec(lo, 2)}–{dec(hi, 2)}°"

    along = tilt["along"]
    shipped = int(p["body.along_line_joint"])
    text = "**Tilt magnitudes (§5).** "
    widest = {r: max(along[r], key=lambda c: c[2]) for r in along}
    text += (
        "The paper's inclinometer is the along-line axis (it reads the 10° slope). Ours "
        "along the line, `body.tilt`, moves by at most "
        + " and ".join(f"{num(widest[r][2], 2)}° ({ALONG_LINE[r]}, {' + '.join(widest[r][0])}, "
                       "cubic)" for r in along)
        + f", against the paper's {paper['rotation'][1]}° and {paper['rotation'][2]}° for "
        "the rotation: the shipped wheel base holds the pitch, so at the paper's 1° "
        "resolution all our rows read 10 — as the paper's stretch, lateral and vertical "
        "rows do, but not its rotation rows. ")
    if rot is not None:
        k_rot = comb.index(rot)
        times = plan_of(p)[0]
        reach = float(np.max(np.abs(quintic.col("body.end.z")[
            in_window(quintic.t, times[k_rot], times[k_rot + 1])])))
        text += (
            f"Our roll, the cross-line reading `body.tilt_cross` ({ALONG_LINE[shipped]}), "
            f"swings by degrees: in the rotation segment {span(rot, 5)} (cubic) and "
            f"{span(rot, 4)} (quintic)")
        if lat is not None:
            text += f", in the lateral segment {span(lat, 5)} and {span(lat, 4)}"
        text += (
            " — arm and hand "
            f"({num(p['body.m_arm'] + p['body.m_hand'])} kg) swinging out to the side, the "
            f"hand up to {num(reach, 2)} m to the side of its base, roll the body "
            f"(K = {num(body_stiffness(p))} N·m/rad); {num(rot[3], 3)}° of the "
            f"{num(rot[1], 3)}° rotation range (quintic) is the quasi-static lever of the "
            "masses across the line. A body that pitched as much would need a pitch support "
            "about as soft as gravity (`k_pitch_wheels` = 0, pivoting on one wheel) with "
            "d1 along the line, where the arm's plane contains the line. ")
    text += (
        "The paper gives no model of the robot body; ours is the documented 2-DOF "
        "pendulum of the BodyTilt FMU: a body of "
        f"{num(p['body.m_body'])} kg hanging with its centre of mass "
        f"{num(p['body.l_body'])} m below the line, rolling (I = {num(body_inertia(p))} kg·m², "
        f"K = {num(body_stiffness(p))} N·m/rad; with arm and hand turning with it "
        f"{num(inertia, 3)} kg·m² and {num(stiffness, 4)} N·m/rad in the start pose: "
        f"{num(freq, 2)} Hz, damping ratio {num(zeta, 2)}) and pitching against gravity and "
        f"the wheel base ({num(p['body.k_pitch_wheels'])} N·m/rad); arm base "
        f"{num(p['body.h_base'])} m below the line"
        + (" and right under it" if p["body.z_base"] == 0 else
           f" and {num(p['body.z_base'])} m to its side")
        + ". All body parameters are in "
        "`parameters/physical/body.ssv` for studies.")
    lines += [text, ""]

    static = tilt["static"]
    if lat is not None and static:
        k_lat = comb.index(lat)
        lateral_via = plan_of(p)[1]["lateral"]
        travel = lateral_via[k_lat + 1] - lateral_via[k_lat]
        t_end = static[k_lat][0]
        shift = static[k_lat][1]
        t_last = static[-1][0]
        lines += [
            "**The lateral move's lasting shift.** At rest with the arm vertical only the "
            f"lateral joint moves the masses sideways; with {ALONG_LINE[shipped]} the lateral "
            f"travel of Table 1 ({num(p['body.m_arm'] + p['body.m_hand'])} kg moved "
            f"{num(travel, 3)} m) leaves a static roll of {dec(shift, 3)}° (formula in §5); "
            f"the cross-line reading is {dec(quintic.at('body.tilt_cross', t_end), 3)}° at "
            f"{t_end:g} s and {dec(quintic.at('body.tilt_cross', t_last), 3)}° at "
            f"{t_last:g} s. The body is trimmed in the initial pose and nothing re-balances "
            "it. The along-line reading does not see it "
            f"({dec(quintic.at('body.tilt', t_end), 3)}° at {t_end:g} s), which agrees with "
            f"the paper's lateral row ({paper['lateral'][1]}° / {paper['lateral'][2]}°) "
            "staying at the slope.", ""]
    if ver is not None:
        k_ver = comb.index(ver)
        own = along[shipped][k_ver]
        lines += [
            "**Vertical joint.** "
            + ("It moves the hand along the line and pitches the body: "
               if shipped == 4 else "It moves the hand across the line and rolls the body; ")
            + f"its along-line range is {num(own[2], 2)}° cubic, {num(own[1], 2)}° quintic. The "
            f"paper measured {paper['vertical'][1]}° and {paper['vertical'][2]}°: at its 1° "
            "resolution a reading that crosses 10.5° shows 10 ~ 11.", ""]

    smaller = [c for c in comb if c[1] < c[2]]
    text = ("**Quintic vs cubic (§5).** The paper's qualitative claim is a smaller tilt "
            "range with the quintic plan for every arm action. Along the line ours agrees in "
            + " and ".join(f"{sum(c[1] < c[2] for c in along[r])} of {len(along[r])} "
                           f"Table-1 segments ({ALONG_LINE[r]})" for r in along)
            + ", with ranges of hundredths of a degree. Across the line (the roll) ")
    text += (f"it agrees in {len(smaller)} of {len(comb)} Table-1 segments: "
             + "; ".join(f"{' + '.join(c[0])} {num(c[1], 4 if c[1] > 1 else 2)}° quintic "
                         f"vs {num(c[2], 4 if c[2] > 1 else 2)}° cubic" for c in comb) + ". ")
    text += (
        "The mechanism: the body rolls under the lateral (Z) accelerations of the masses "
        "(the x·z̈ term); the arm is vertical at the start and end of the rotation, so the "
        "cubic's acceleration jumps there are lateral and kick the body, as do those of "
        "the lateral joint, whereas the quintic's acceleration starts and ends at zero. "
        "The differences are small ("
        + ", ".join(f"{num(c[2] - c[1], 2)}° for {' + '.join(c[0])}" for c in comb
                    if c is not ver)
        + "): the order of the plan changes only the dynamic part of the range, while the "
        "quasi-static part is the same for both plans. The paper's rotation ranges differ "
        f"by several degrees ({paper['rotation'][1]}° vs {paper['rotation'][2]}°); at its 1° "
        "resolution ours would read the same for both plans.")
    if tilt["sequential"]:
        seq = tilt["sequential"]
        seq_smaller = [s[0] for s in seq if s[1] < s[2]]
        text += (" In the sequential variant the quintic range is smaller for: "
                 + (", ".join(seq_smaller) if seq_smaller else "none") + " ("
                 + "; ".join(f"{s[0]} {num(s[1], 4 if s[1] > 1 else 2)}° vs "
                             f"{num(s[2], 4 if s[2] > 1 else 2)}°" for s in seq)
                 + ").")
    text += _robustness_answer()
    lines += [text, ""]
    return lines
