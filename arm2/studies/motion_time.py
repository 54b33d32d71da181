"""Study 1: the shortest feasible motion time of each Table-1 segment, three plans,
four drives.

Each Table-1 segment is run on its own (design and reasons: ``README.md`` beside this
file): a two-point plan ``planner.via_times = "0 T"`` from the segment's start pose to
its end pose, the joints that do not move held where they are, to ``T + SETTLE``
seconds, with each plan of :data:`PLANS` (cubic, quintic, the planner's jerk-limited
S-curve stretched to T) on each drive of :data:`VARIANTS` (the servo's bandwidth 25,
50, 100 1/s with the paper's L = 100 ms, and a realistic L = 1 mH at 50 1/s). A
duration is *feasible* when it respects the physical limits:

* no drive's voltage is at its limit for more than ``CLIP_ALLOWANCE`` (a few clipped
  samples are what a real drive does in a transient);
* no drive's current command reaches ``I_max`` and no current exceeds it;
* no winding passes its ``T_max``;
* every joint stays within its following-error window (the drive's own monitor:
  1e-3 rad, 1e-4 m);
* both readings of the dual-axis inclinometer stay within ``TILT_LIMIT`` (3°) of rest for
  the whole run: the along-line one within ``slope ± TILT_LIMIT``, the cross-line one
  (the roll) within ``± TILT_LIMIT``;

and, for the jerk-limited plan, T is at least what its own limits allow (else the
planner refuses the plan: "plan limits").

The search is a grid of durations refined where feasibility changes: a coarse grid,
then ``REFINE_POINTS`` durations inside each bracket (largest infeasible, smallest
feasible duration) per round. Only :func:`run` simulates; everything else works on the
sweep's table and is tested on its own.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .common import JOINT_UNIT, JOINTS, TRACKING_BOUND, Plan, slope_deg, supply_voltage, table1

TILT_LIMIT = 3.0
"""Allowed |inclinometer - slope| [deg]: the paper's Table 2 reports 7–12° on its 10°
slope for the cubic plan it ran, i.e. excursions of up to 3°; a plan that stays within
±3° is no worse than anything the paper shows working (README.md)."""
TILT_LIMITS_SENSITIVITY = (2.5, 3.0, 3.5)
CLIP_ALLOWANCE = 0.005
"""Largest time a drive's voltage may sit at its limit [s]: five 1-kHz samples, a
transient clip that leaves the tracking intact (the drive readme's strategy table)."""
T_MAX = 398.15
"""Largest permissible winding temperature [K] (the drives' T_max)."""
SETTLE = 3.0
"""Seconds simulated after the motion [s]: about two periods of the body's 0.64-Hz
roll, so a limit crossed while the body swings after the stop counts too."""
COARSE_DURATIONS = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0)
REFINE_POINTS = 4
ROUNDS = 2
#: Plan name -> the planner's parameters.
PLANS: dict[str, dict[str, str]] = {
    "cubic": {"planner.order": "3", "planner.profile": "0"},
    "quintic": {"planner.order": "5", "planner.profile": "0"},
    "jerk-limited": {"planner.order": "5", "planner.profile": "1"},
}
#: Drive variant name -> (bandwidth [1/s], inductance L [H]) of all four drives.
VARIANTS: dict[str, tuple[float, float]] = {
    "λ 25, L 100 mH": (25.0, 0.1),
    "λ 50, L 100 mH": (50.0, 0.1),
    "λ 100, L 100 mH": (100.0, 0.1),
    "λ 50, L 1 mH": (50.0, 1e-3),
}
#: The criteria in the order they are judged, with the margin column of each.
CRITERIA = ("voltage", "current", "thermal", "following", "tilt")


def segments(plan: Plan | None = None) -> list[dict[str, Any]]:
    """Table 1's segments: index, Table-1 times, the joints that move, start and end pose."""
    plan = table1() if plan is None else plan
    found = []
    for k in range(len(plan.times) - 1):
        start = {j: plan.via[j][k] for j in JOINTS}
        end = {j: plan.via[j][k + 1] for j in JOINTS}
        moving = tuple(j for j in JOINTS if start[j] != end[j])
        found.append({"segment": k, "t0": plan.times[k], "t1": plan.times[k + 1],
                      "moving": moving, "start": start, "end": end,
                      "label": f"{' + '.join(moving) or 'none'} "
                               f"({plan.times[k]:g}-{plan.times[k + 1]:g} s)"})
    return found


def segment_case(segment: dict[str, Any], plan: str, duration: float,
                 variant: str = "λ 50, L 100 mH") -> dict[str, str]:
    """The sweep case (``INSTANCE.VARIABLE`` -> value text) of one segment run."""
    bandwidth, inductance = VARIANTS[variant]
    case = {**PLANS[plan], "planner.via_times": f"0 {duration!r}"}
    for joint in JOINTS:
        case[f"planner.{joint}.via"] = f"{segment['start'][joint]!r} {segment['end'][joint]!r}"
    for joint in JOINTS:
        case[f"{joint}.bandwidth"] = repr(bandwidth)
        case[f"{joint}.L"] = repr(inductance)
    return case


def metrics() -> list[str]:
    """Per case and drive: the time at each limit, the winding's hottest temperature,
    the peak |U|, the largest tracking error, the copper loss and the joint's peak jerk;
    the inclinometer's extremes."""
    found = []
    for joint in JOINTS:
        found += [f"peak_U_{joint}=final({joint}.peak_U)",
                  f"saturation_{joint}=final({joint}.saturation_time)",
                  f"current_limit_{joint}=final({joint}.current_limit_time)",
                  f"overcurrent_{joint}=final({joint}.overcurrent_time)",
                  f"following_{joint}=final({joint}.following_error_time)",
                  f"winding_{joint}=max({joint}.T_winding)",
                  f"copper_{joint}=final({joint}.E_copper)",
                  f"jerk_{joint}=max(abs({joint}.qddd))",
                  f"track_err_{joint}=max(abs(planner.{joint}.q - {joint}.q))"]
    return found + ["tilt_max=max(body.tilt)", "tilt_min=min(body.tilt)",
                    "tilt_cross_max=max(body.tilt_cross)",
                    "tilt_cross_min=min(body.tilt_cross)"]


Key = tuple[int, str, str]
"""(segment, plan, variant)."""


def cases(segment_list: Sequence[dict[str, Any]], durations: dict[Key, list[float]]
          ) -> list[dict[str, str]]:
    """Cases of ``durations[(segment, plan, variant)]``."""
    found = []
    for segment in segment_list:
        for plan in PLANS:
            for variant in VARIANTS:
                for duration in durations.get((segment["segment"], plan, variant), []):
                    found.append(segment_case(segment, plan, duration, variant))
    return found


def identify(table: Any, segment_list: Sequence[dict[str, Any]]) -> Any:
    """``table`` with ``segment``, ``plan``, ``variant`` and ``duration`` [s] columns
    recovered from each case's parameter values."""
    frame = table.copy()
    by_pose = {tuple(f"{s['start'][j]!r} {s['end'][j]!r}" for j in JOINTS): s["segment"]
               for s in segment_list}
    frame["segment"] = [by_pose[tuple(str(row[f"planner.{j}.via"]) for j in JOINTS)]
                        for _, row in frame.iterrows()]
    by_plan = {(v["planner.order"], v["planner.profile"]): name for name, v in PLANS.items()}
    frame["plan"] = [by_plan[(str(int(float(o))), str(int(float(p))))] for o, p in
                     zip(frame["planner.order"], frame["planner.profile"])]
    by_variant = {value: name for name, value in VARIANTS.items()}
    frame["variant"] = [by_variant[(float(b), float(inductance))] for b, inductance in
                        zip(frame["rotation.bandwidth"], frame["rotation.L"])]
    frame["duration"] = [float(str(text).split()[1]) for text in frame["planner.via_times"]]
    if "started_at" in frame:
        # A table resumed after the system changed holds the older runs of a case too
        # (other case ids: the archive is part of a case's identity): the latest counts.
        frame = frame.sort_values("started_at", kind="stable").drop_duplicates(
            ["segment", "plan", "variant", "duration"], keep="last")
    return frame


def assess(table: Any, *, slope: float, u_max: float, tilt_limit: float = TILT_LIMIT,
           t_ambient: float = 298.15) -> Any:
    """Margins and feasibility of every case.

    Adds per criterion of :data:`CRITERIA` a normalised margin ``margin_<criterion>``
    (1 = untouched, 0 = at the limit, < 0 = beyond): voltage 1 − peak |U|/U_max (0 when
    clipped longer than the allowance), current 0 when the current limit was reached
    (else 1), thermal 1 − (T − T_a)/(T_max − T_a), following 1 − the largest tracking
    error over its window (< 0 when the drive's monitor saw it beyond), tilt
    1 − the larger of |tilt − slope| (along the line) and |tilt_cross| (across it, where
    the table has it) over the limit; ``feasible``; ``binding`` (the first criterion that
    fails, ``plan limits`` when the planner refused the duration, or the smallest margin
    of a feasible case); and ``copper`` [J] (all drives) at the case.
    """
    frame = table.copy()
    peaks = frame[[f"peak_U_{j}" for j in JOINTS]].max(axis=1)
    clipped = frame[[f"saturation_{j}" for j in JOINTS]].max(axis=1)
    limited = frame[[f"current_limit_{j}" for j in JOINTS]].max(axis=1) \
        + frame[[f"overcurrent_{j}" for j in JOINTS]].max(axis=1)
    hottest = frame[[f"winding_{j}" for j in JOINTS]].max(axis=1)
    beyond = frame[[f"following_{j}" for j in JOINTS]].max(axis=1)
    ratios = np.column_stack([frame[f"track_err_{j}"] / TRACKING_BOUND[JOINT_UNIT[j]]
                              for j in JOINTS]).max(axis=1)
    frame["voltage_margin"] = u_max - peaks
    frame["tracking_ratio"] = ratios
    # Both axes of the dual-axis inclinometer: the along-line reading about the slope,
    # the cross-line reading (the roll) about 0.
    frame["tilt_deviation"] = np.maximum(frame["tilt_max"] - slope, slope - frame["tilt_min"])
    if "tilt_cross_max" in frame:
        cross = np.maximum(frame["tilt_cross_max"], -frame["tilt_cross_min"])
        frame["tilt_deviation"] = np.maximum(frame["tilt_deviation"], cross)
    frame["copper"] = frame[[f"copper_{j}" for j in JOINTS]].sum(axis=1, min_count=len(JOINTS))
    frame["margin_voltage"] = np.where(clipped > CLIP_ALLOWANCE, -1.0, 1.0 - peaks / u_max)
    frame["margin_current"] = np.where(limited > 0.0, -1.0, 1.0)
    frame["margin_thermal"] = 1.0 - (hottest - t_ambient) / (T_MAX - t_ambient)
    frame["margin_following"] = np.where(beyond > 0.0, np.minimum(1.0 - ratios, -1e-9),
                                         1.0 - ratios)
    frame["margin_tilt"] = 1.0 - frame["tilt_deviation"] / tilt_limit
    margins = frame[[f"margin_{c}" for c in CRITERIA]]
    completed = frame["status"] == "completed"
    frame["feasible"] = completed & (margins > 0).all(axis=1) & margins.notna().all(axis=1)
    failing = margins.where(margins <= 0).notna()
    first = failing.idxmax(axis=1).str.replace("margin_", "", regex=False)
    smallest = margins.fillna(math.inf).idxmin(axis=1).str.replace("margin_", "", regex=False)
    binding = smallest.where(~failing.any(axis=1), first)
    binding = binding.where(margins.notna().any(axis=1), "no metrics")
    errors = frame["error"].astype(str) if "error" in frame else ""
    refused = (~completed) & errors.str.contains("its limits allow", regex=False)
    status = "run " + frame["status"].astype(str)
    frame["binding"] = binding.where(completed, status.where(~refused, "plan limits"))
    return frame


def _groups(assessed: Any):
    return assessed.groupby(["segment", "plan", "variant"])


def brackets(assessed: Any) -> dict[Key, dict[str, Any]]:
    """Per (segment, plan, variant): the shortest duration from which every tried
    duration is feasible (``shortest``), the longest infeasible duration below it
    (``below``, None if none was tried), and ``monotone`` (False when a shorter duration
    was also feasible)."""
    found = {}
    for (segment, plan, variant), group in _groups(assessed):
        ordered = group.sort_values("duration")
        durations = ordered["duration"].to_numpy(float)
        feasible = ordered["feasible"].to_numpy(bool)
        shortest = below = None
        for index in range(len(durations) - 1, -1, -1):
            if not feasible[index]:
                below = float(durations[index])
                break
            shortest = float(durations[index])
        monotone = not feasible[: index + 1].any() if below is not None else True
        found[(int(segment), str(plan), str(variant))] = {
            "shortest": shortest, "below": below, "monotone": bool(monotone)}
    return found


def refine(assessed: Any, points: int = REFINE_POINTS, resolution: float = 0.01
           ) -> dict[Key, list[float]]:
    """New durations inside each bracket wider than ``resolution`` [s]: ``points``
    evenly spaced between the longest infeasible and the shortest feasible duration,
    rounded to 1 ms."""
    found = {}
    for key, bracket in brackets(assessed).items():
        low, high = bracket["below"], bracket["shortest"]
        if low is None or high is None or high - low <= resolution:
            continue  # nothing to refine: found to the resolution, or outside the grid
        inner = np.linspace(low, high, points + 2)[1:-1]
        mask = ((assessed["segment"] == key[0]) & (assessed["plan"] == key[1])
                & (assessed["variant"] == key[2]))
        tried = set(assessed.loc[mask, "duration"])
        new = sorted({round(float(t), 3) for t in inner} - tried - {low, high})
        if new:
            found[key] = new
    return found


def _at(assessed: Any, key: Key, duration: float | None) -> Any:
    segment, plan, variant = key
    return assessed[(assessed["segment"] == segment) & (assessed["plan"] == plan)
                    & (assessed["variant"] == variant) & (assessed["duration"] == duration)]


def summary(assessed: Any, segment_list: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per segment, plan and drive: the shortest feasible duration, its bracket,
    what fails below it, and at it the copper loss [J], the moving joints' peak jerk
    and the margins."""
    found = brackets(assessed)
    rows = []
    for segment in segment_list:
        for variant in VARIANTS:
            for plan in PLANS:
                key = (segment["segment"], plan, variant)
                bracket = found.get(key, {})
                row = {"segment": segment["segment"], "label": segment["label"],
                       "plan": plan, "variant": variant, **bracket}
                at = _at(assessed, key, bracket.get("shortest"))
                below = _at(assessed, key, bracket.get("below"))
                if len(at):
                    first = at.iloc[0]
                    row.update({name: float(first[name]) for name in
                                ("voltage_margin", "tracking_ratio", "tilt_deviation",
                                 "copper")})
                    row["jerk"] = {j: float(first[f"jerk_{j}"]) for j in segment["moving"]}
                row["fails_below_by"] = str(below.iloc[0]["binding"]) if len(below) else None
                rows.append(row)
    return rows


def shortest_for_limits(assessed: Any, limits: Sequence[float], *, slope: float,
                        u_max: float) -> dict[float, dict[Key, float | None]]:
    """The shortest feasible durations again for other tilt limits [deg] (no new runs:
    the margins of every case are in the table)."""
    return {limit: {key: value["shortest"] for key, value in brackets(
        assess(assessed, slope=slope, u_max=u_max, tilt_limit=limit)).items()}
        for limit in limits}


def run(out: Path, work: Path, *, workers: int | None = None, scheduler: str | None = None,
        rounds: int = ROUNDS, coarse: Sequence[float] = COARSE_DURATIONS,
        archive: Path | None = None) -> Path:
    """Run the study (coarse grid, then ``rounds - 1`` refinements), write
    ``out/motion-time.md``, its CSV twin and its figure; the sweeps' tables go to
    ``work/round-N``."""
    import pandas as pd

    import orchestrator

    from .common import ARCHIVE

    archive = ARCHIVE if archive is None else archive
    segment_list = segments()
    slope, u_max = slope_deg(), supply_voltage()
    todo = {(s["segment"], plan, variant): list(coarse) for s in segment_list
            for plan in PLANS for variant in VARIANTS}
    tables = []
    for index in range(rounds):
        if not todo:
            break
        longest = max(t for durations in todo.values() for t in durations)
        table = orchestrator.sweep(archive, cases=cases(segment_list, todo),
                                   metrics=metrics(), stop_time=longest + SETTLE,
                                   workers=workers, scheduler=scheduler,
                                   output_dir=work / f"round-{index + 1}", resume=True)
        tables.append(identify(table, segment_list))
        assessed = assess(pd.concat(tables, ignore_index=True), slope=slope, u_max=u_max)
        todo = refine(assessed)
    assessed = assess(pd.concat(tables, ignore_index=True), slope=slope, u_max=u_max)
    assessed.to_csv(work / "assessed.csv", index=False)
    return write_report(assessed, segment_list, out, slope=slope, u_max=u_max)


def _fmt(value: float | None, digits: str = ".3g") -> str:
    return "–" if value is None or (isinstance(value, float) and math.isnan(value)) \
        else format(value, digits)


def conclusion(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Per segment: which plan allows the shortest motion on each drive, and whether that
    answer depends on the drive."""
    lines = []
    by_segment: dict[int, list[dict[str, Any]]] = {}
    for row in rows:
        by_segment.setdefault(row["segment"], []).append(row)
    for segment_rows in by_segment.values():
        label = segment_rows[0]["label"]
        winners = {}
        parts = []
        for variant in dict.fromkeys(r["variant"] for r in segment_rows):
            times = {r["plan"]: r.get("shortest") for r in segment_rows
                     if r["variant"] == variant}
            known = {p: t for p, t in times.items() if t is not None}
            if not known:
                parts.append(f"{variant}: no plan feasible")
                continue
            best = min(known.values())
            winners[variant] = tuple(sorted(p for p, t in known.items()
                                            if t <= best * 1.02))
            parts.append(f"{variant}: " + ", ".join(
                f"{p} {_fmt(times[p])} s" if times[p] is not None
                else f"{p} not feasible up to the longest T tried" for p in PLANS))
        distinct = set(winners.values())
        if len(distinct) == 1:
            (tied,) = distinct
            verdict = (f"the {' and the '.join(tied)} plan"
                       + ("s allow" if len(tied) > 1 else " allows")
                       + " the shortest motion on every drive (within 2 %)")
        else:
            verdict = ("which plan is fastest depends on the drive: "
                       + "; ".join(f"{v}: {' = '.join(w)}" for v, w in winners.items()))
        lines.append(f"* {label}: {verdict} ({'; '.join(parts)}).")
    return lines


def write_report(assessed: Any, segment_list: Sequence[dict[str, Any]], out: Path, *,
                 slope: float, u_max: float) -> Path:
    """``out/motion-time.md`` with the table, ``out/motion-time.csv`` (one row per
    segment, drive and plan) and ``out/figures/motion_time_margins.png``."""
    import pandas as pd

    from arm2.pages import page, stamped

    rows = summary(assessed, segment_list)
    figure = out / "figures" / "motion_time_margins.png"
    plot_margins(assessed, segment_list, figure)
    lines = ["# Shortest feasible motion time: cubic, quintic and jerk-limited", "",
             "Design and bounds: `arm2/studies/README.md`.", "",
             f"Feasible means within the physical limits: no drive's voltage at its "
             f"{u_max:g}-V limit for more than {CLIP_ALLOWANCE * 1e3:g} ms, no current at "
             f"its drive's limit, no winding above {T_MAX - 273.15:g} °C, every joint "
             "within its following-error window (1e-3 rad, 1e-4 m), the inclinometer "
             f"within {slope:g} ± {TILT_LIMIT:g}°. {len(assessed)} runs, each segment on "
             f"its own, to T + {SETTLE:g} s, on four drives (servo bandwidth λ [1/s] and "
             "armature inductance L). Copper loss: all four drives over the run at the "
             "shortest T; peak jerk: the moving joints' as their drives make it.", "",
             "| segment | drive | plan | shortest feasible T [s] | infeasible at [s] | "
             "limited by (below) | copper loss at T [J] | peak jerk at T | voltage margin "
             "at T [V] | inclinometer's largest deviation at T [°] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        jerk = ", ".join(f"{j} {_fmt(v)} {JOINT_UNIT[j]}/s³"
                         for j, v in row.get("jerk", {}).items()) or "–"
        lines.append(f"| {row['label']} | {row['variant']} | {row['plan']} | "
                     f"{_fmt(row.get('shortest'))} | {_fmt(row.get('below'))} | "
                     f"{row.get('fails_below_by') or '–'} | {_fmt(row.get('copper'), '.4g')} | "
                     f"{jerk} | {_fmt(row.get('voltage_margin'))} | "
                     f"{_fmt(row.get('tilt_deviation'))} |")
    lines += ["", "**Conclusions**, from the table:", "", *conclusion(rows), "",
              "What they depend on: the servo's bandwidth and the armature inductance "
              "(the rows per drive), the clip allowance, the following-error windows and "
              "the tilt band (above), and for the jerk-limited plan its own limits "
              "(`arm2/limits.py`).", "",
              "Sensitivity to the tilt limit (shortest feasible T [s] on the λ 50, L 100 mH "
              "drive, " + " / ".join(PLANS) + "):", "",
              "| segment | " + " | ".join(f"±{x:g}°" for x in TILT_LIMITS_SENSITIVITY) + " |",
              "|---|" + "---|" * len(TILT_LIMITS_SENSITIVITY)]
    other = shortest_for_limits(assessed, TILT_LIMITS_SENSITIVITY, slope=slope, u_max=u_max)
    for segment in segment_list:
        cells = [" / ".join(_fmt(other[x].get((segment["segment"], plan, "λ 50, L 100 mH")))
                            for plan in PLANS) for x in TILT_LIMITS_SENSITIVITY]
        lines.append(f"| {segment['label']} | " + " | ".join(cells) + " |")
    if not all(row.get("monotone", True) for row in rows):
        lines += ["", "**Note:** in at least one case a duration shorter than the bracket "
                  "was feasible too (feasibility not monotone in T); the table gives the "
                  "shortest T from which every longer duration tried is feasible."]
    lines += ["", "![margins versus T](figures/motion_time_margins.png)", "",
              "The table as CSV: `motion-time.csv`."]
    out.mkdir(parents=True, exist_ok=True)
    twin = pd.DataFrame([{**{k: v for k, v in row.items() if k != "jerk"},
                          **{f"jerk_{j}": v for j, v in row.get("jerk", {}).items()}}
                         for row in rows])
    twin.to_csv(out / "motion-time.csv", index=False)
    path = out / "motion-time.md"
    path.write_text(stamped("\n".join(lines), page("docs/studies/motion-time.md")),
                    encoding="utf-8")
    return path


#: The figure's style of each plan: a colour, a line style and a marker of its own.
PLAN_STYLES: dict[str, dict[str, str]] = {
    "cubic": {"color": "tab:blue", "linestyle": ":", "marker": "o"},
    "quintic": {"color": "tab:orange", "linestyle": "-", "marker": "s"},
    "jerk-limited": {"color": "tab:green", "linestyle": "--", "marker": "^"},
}
#: The margins the figure shows, one row of panels each: (margin, row label).
FIGURE_MARGINS = (("voltage", "voltage margin"), ("following", "following margin"),
                  ("tilt", "tilt margin"))


def draw_margins(assessed: Any, segment_list: Sequence[dict[str, Any]]) -> Any:
    """The figure of :func:`plot_margins`: a row of panels per margin (voltage,
    following, tilt; 1 free, 0 at the limit, clipped at -1) and a column per segment,
    versus the segment duration T [s] on the λ 50, L 100 mH drive; each plan in its own
    colour, line style and marker (:data:`PLAN_STYLES`), its shortest feasible T a
    vertical line in the same style; one legend. Returns the open matplotlib figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    fig, axes = plt.subplots(len(FIGURE_MARGINS), len(segment_list),
                             figsize=(4.6 * len(segment_list), 2.4 * len(FIGURE_MARGINS) + 0.7),
                             squeeze=False, sharex="col", sharey=True)
    variant = "λ 50, L 100 mH"
    found = brackets(assessed) if len(assessed) else {}
    for column, segment in enumerate(segment_list):
        moved = (assessed["segment"] == segment["segment"]).any()
        for row, (name, label) in enumerate(FIGURE_MARGINS):
            axis = axes[row][column]
            for plan, style in PLAN_STYLES.items():
                shortest = found.get((segment["segment"], plan, variant), {}).get("shortest")
                if shortest is not None:
                    axis.axvline(shortest, color=style["color"], linestyle=style["linestyle"],
                                 linewidth=0.8, alpha=0.7)
                group = assessed[(assessed["segment"] == segment["segment"])
                                 & (assessed["plan"] == plan)
                                 & (assessed["variant"] == variant)].sort_values("duration")
                axis.plot(group["duration"], group[f"margin_{name}"].clip(lower=-1.0),
                          markersize=3.5, linewidth=1.2, label=plan, **style)
            axis.axhline(0.0, color="black", linewidth=0.8)
            if moved:
                axis.set_xscale("log")
                axis.xaxis.set_major_locator(FixedLocator([0.5, 1, 2, 4, 8]))
                axis.xaxis.set_major_formatter(ScalarFormatter())
                axis.xaxis.set_minor_formatter(NullFormatter())
            axis.set_ylim(-1.05, 1.05)
            axis.grid(alpha=0.3)
            if row == 0:
                axis.set_title(segment["label"])
            if column == 0:
                axis.set_ylabel(label)
        axes[-1][column].set_xlabel("segment duration T [s]")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(PLAN_STYLES), fontsize=8,
               title="plan (vertical line: its shortest feasible T; margin 1 free, 0 at "
                     "the limit, clipped at -1)", title_fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.6 / fig.get_figheight()))
    return fig


def plot_margins(assessed: Any, segment_list: Sequence[dict[str, Any]], path: Path) -> Path:
    """Normalised margins (voltage, following, tilt) versus T on the λ 50, L 100 mH
    drive (:func:`draw_margins`), written to ``path`` (PNG, 110 dpi)."""
    import matplotlib.pyplot as plt

    fig = draw_margins(assessed, segment_list)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
