"""Study 2: how robust Table 2 is to what the paper does not give: the body, the motors,
the friction, the controller's knowledge of the plant.

A Latin-hypercube sample of the body (its mass, the depth of its centre of mass below
the line, its radii of gyration for roll and pitch, the wheel base's pitch stiffness,
the damping ratios, the arm-base offset below and beside the line; inertias and
stiffnesses follow from them, so every sampled body can exist as a hanging pendulum)
and of the drives (winding resistance ±20 % with temperature, torque constant ±5 %,
the stretch, lateral and vertical guides' friction, the rotation bearing's friction,
the servo bandwidth as a controller gain), the controllers keeping their nominal motor
(a controller–plant mismatch; ranges and reasons in ``README.md``) is run with
both plans on the *sequential* plan: Table 1's start and end poses moved one joint at
a time, each in its own 5-s segment (rotation, stretch, lateral, vertical), so that
the tilt of each action in Table 2 is measured apart (Table 1 moves the rotation and
the stretch together). Each body is run with ``planner.order`` 3 and 5 (a paired
comparison), plus the shipped body. Only :func:`run` simulates.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from arm2.report import sequential_overrides

from .common import JOINTS, Plan, body_parameters, table1, wilson_interval

SAMPLES = 200
SEED = 2026
#: name -> (distribution, low, high, unit, reason); ``zeta`` is the damping ratio of
#: the body alone, turned into ``c_body = 2 zeta sqrt(K I)`` with its own roll inertia
#: I = m_body (l_body² + r_gyration²) and stiffness K = m_body g l_body + k_clamp (and
#: ``zeta_pitch`` the same of the pitch, with the wheel base for the clamps).
RANGES: dict[str, tuple[str, float, float, str, str]] = {
    "m_body": ("loguniform", 30.0, 120.0, "kg",
               "body mass without arm 2: the nominal 60 kg within a factor of 2 either way"),
    "l_body": ("uniform", 0.2, 0.6, "m",
               "depth of the body's centre of mass below the line: the nominal 0.4 m +- 50 %"),
    "r_gyration": ("uniform", 0.15, 0.45, "m",
                   "roll radius of gyration about the centre of mass: the nominal 0.3 m "
                   "+- 50 %"),
    "zeta": ("uniform", 0.03, 0.30, "-",
             "damping ratio of the roll: a body hanging from wheels is lightly damped; "
             "the nominal 0.10 within 0.03-0.30"),
    "h_base": ("uniform", 0.15, 0.45, "m",
               "arm base below the line: the nominal 0.30 m +- 50 %"),
    "z_base": ("uniform", -0.10, 0.10, "m",
               "arm base beside the line: the nominal 0 +- 0.10 m (half a body width)"),
    "resistance": ("uniform", 0.8, 1.2, "-",
                   "winding resistance of every drive over its nominal: copper's 0.393 %/K "
                   "over a winding 50 K colder or hotter than 25 degC"),
    "motor_constant": ("uniform", 0.95, 1.05, "-",
                       "torque = back-EMF constant of every drive over its nominal: a motor "
                       "series' tolerance"),
    "guide_friction": ("uniform", 0.0, 0.1, "-",
                       "Coulomb coefficient of the stretch, lateral and vertical guides (of "
                       "their normal forces): from none to a plain guide"),
    "bearing_friction": ("uniform", 0.0, 0.005, "-",
                         "Coulomb coefficient of the rotation's rolling bearing at its "
                         "BEARING_RADIUS: from none to a loaded ball bearing's 0.005"),
    "bandwidth": ("loguniform", 25.0, 100.0, "1/s",
                  "the servo's closed-loop bandwidth of every drive, a controller gain: "
                  "half to twice the shipped 50 1/s, log-uniform (a ratio)"),
    "r_gyration_pitch": ("uniform", 0.2, 0.5, "m",
                         "pitch radius of gyration about the centre of mass: the nominal "
                         "0.35 m +- 0.15 m"),
    "k_pitch_wheels": ("uniform", 0.0, 10000.0, "N.m/rad",
                       "pitch stiffness of the wheel base beyond gravity (line tension x "
                       "wheel spacing): from pivoting on one wheel to twice the nominal "
                       "5000"),
    "zeta_pitch": ("uniform", 0.03, 0.30, "-",
                   "damping ratio of the pitch, as the roll's"),
    "k_clamp": ("uniform", 0.0, 235.2, "N.m/rad",
                "roll stiffness of the clamps beyond gravity: from hanging freely to as "
                "stiff again as the nominal body's gravity (m g l = 235.2 N.m/rad)"),
}
BEARING_RADIUS = 0.02
"""Friction radius of the rotation's bearing [m]: a 40-mm bore (the torque is
friction_mu x normal force x radius)."""
BODY_COLUMNS = ("body.m_body", "body.l_body", "body.r_gyration", "body.c_body",
                "body.k_clamp", "body.h_base", "body.z_base", "body.r_gyration_pitch",
                "body.k_pitch_wheels", "body.c_pitch")
#: The drives' plant parameters a sample varies, and the controller's model of them,
#: which stays at the nominal motor; the controllers' bandwidth (a gain) is varied.
DRIVE_COLUMNS = tuple(f"{j}.{name}" for j in JOINTS for name in ("R", "K_M", "K_a")) + (
    "stretch.friction_mu", "lateral.friction_mu", "vertical.friction_mu",
    "rotation.friction_mu", "rotation.friction_radius") + tuple(
    f"{j}.bandwidth" for j in JOINTS)
CONTROLLER_COLUMNS = tuple(f"{j}.controller_{name}" for j in JOINTS
                           for name in ("R", "K_M", "K_a"))
CASE_COLUMNS = BODY_COLUMNS + DRIVE_COLUMNS
RESOLUTION = 0.01
"""The practical-significance threshold [deg]: the resolution of an inclinometer of the
paper's kind (a MEMS dual-axis sensor resolves about 0.01°; its accuracy is about
0.1°). A difference between the plans below it cannot be seen by the sensor."""
ORDERS = (3, 5)
PLAN_NAME = {3: "cubic", 5: "quintic"}
QUANTILES = (0.0, 0.05, 0.25, 0.5, 0.75, 0.95, 1.0)


def sample_bodies(count: int = SAMPLES, seed: int = SEED) -> list[dict[str, float]]:
    """``count`` bodies from a Latin hypercube over :data:`RANGES` (scipy, seeded)."""
    from scipy.stats import qmc

    unit = qmc.LatinHypercube(d=len(RANGES), seed=seed).random(count)
    bodies = []
    for point in unit:
        drawn = {}
        for u, (name, (kind, low, high, _, _)) in zip(point, RANGES.items()):
            u = float(u)
            drawn[name] = (math.exp(math.log(low) + u * (math.log(high) - math.log(low)))
                           if kind == "loguniform" else low + u * (high - low))
        bodies.append(_body(drawn))
    return bodies


def _drive_nominal() -> dict[str, float]:
    """The drives' nominal R, K_M, K_a (``physical/<joint>.ssv``), as ``joint.name``."""
    from .common import drive_parameters

    found = {}
    for joint in JOINTS:
        values = drive_parameters(joint)
        found.update({f"{joint}.{name}": values[name] for name in ("R", "K_M", "K_a")})
    return found


def _body(drawn: dict[str, float]) -> dict[str, float]:
    mass, depth, gyration = drawn["m_body"], drawn["l_body"], drawn["r_gyration"]
    g = body_parameters()["g"]
    inertia = mass * (depth * depth + gyration * gyration)
    gravity = mass * g * depth
    stiffness = gravity + drawn["k_clamp"]  # the clamps stiffen the roll
    damping = 2.0 * drawn["zeta"] * math.sqrt(stiffness * inertia)
    # The pitch from the same mass layout (parallel axis) and the wheel base.
    pitch_gyration, wheels = drawn["r_gyration_pitch"], drawn["k_pitch_wheels"]
    pitch_inertia = mass * (depth * depth + pitch_gyration * pitch_gyration)
    pitch_stiffness = gravity + wheels
    case = {"body.m_body": mass, "body.l_body": depth, "body.r_gyration": gyration,
            "body.c_body": damping, "body.k_clamp": drawn["k_clamp"],
            "body.h_base": drawn["h_base"],
            "body.z_base": drawn["z_base"], "body.r_gyration_pitch": pitch_gyration,
            "body.k_pitch_wheels": wheels,
            "body.c_pitch": 2.0 * drawn["zeta_pitch"] * math.sqrt(pitch_stiffness
                                                                   * pitch_inertia)}
    for name, value in _drive_nominal().items():
        factor = drawn["resistance"] if name.endswith(".R") else drawn["motor_constant"]
        case[name] = value * factor
    for joint in ("stretch", "lateral", "vertical"):
        case[f"{joint}.friction_mu"] = drawn["guide_friction"]
    case["rotation.friction_mu"] = drawn["bearing_friction"]
    case["rotation.friction_radius"] = BEARING_RADIUS
    for joint in JOINTS:
        case[f"{joint}.bandwidth"] = drawn["bandwidth"]
    return case


def nominal_body() -> dict[str, float]:
    """The shipped body and drives (``physical/*.ssv``), no friction."""
    from .common import drive_parameters

    values = body_parameters()
    case = {name: values[name.split(".", 1)[1]] for name in BODY_COLUMNS}
    return {**case, **_drive_nominal(),
            **{f"{j}.friction_mu": 0.0 for j in ("stretch", "lateral", "vertical",
                                                  "rotation")},
            "rotation.friction_radius": 0.0,
            **{f"{j}.bandwidth": drive_parameters(j)["bandwidth"] for j in JOINTS}}


#: The dual-axis inclinometer's readings: name -> (result column, label). The
#: along-line one is the paper's (about 10° on its 10° slope); the cross-line one reads
#: the roll the arm's motion across the line causes.
READINGS: dict[str, tuple[str, str]] = {
    "along": ("body.tilt", "along the line"),
    "cross": ("body.tilt_cross", "across the line"),
}


def actions(plan: Plan | None = None) -> list[dict[str, Any]]:
    """The sequential plan's actions, once per reading of the inclinometer (along the
    line first): name (the joint, ``<joint>_cross`` for the cross-line reading), joint,
    reading, result column, label and window [s]."""
    plan = table1() if plan is None else plan
    _, times = sequential_overrides(list(plan.times), {j: list(v) for j, v in plan.via.items()})
    return [{"action": joint if reading == "along" else f"{joint}_{reading}",
             "joint": joint, "reading": reading, "column": READINGS[reading][0],
             "label": f"{joint}, {READINGS[reading][1]}",
             "window": (times[k], times[k + 1])}
            for reading in READINGS for k, joint in enumerate(JOINTS)]


def plan_parameters(plan: Plan | None = None) -> tuple[dict[str, str], float]:
    """Common ``parameters`` of every case (the sequential plan) and its stop time [s]."""
    plan = table1() if plan is None else plan
    overrides, times = sequential_overrides(list(plan.times),
                                            {j: list(v) for j, v in plan.via.items()})
    return dict(overrides), times[-1]


def metrics(action_list: Sequence[dict[str, Any]]) -> list[str]:
    """The tilt range of each action's window and the largest saturation time."""
    found = [f"tilt_range_{a['action']}=range({a.get('column', 'body.tilt')}, "
             f"window={a['window'][0]:g}:{a['window'][1]:g})" for a in action_list]
    return found + [f"saturation_{j}=final({j}.saturation_time)" for j in JOINTS]


def cases(bodies: Sequence[dict[str, float]]) -> list[dict[str, str]]:
    """Every sample with both plans (cubic first), values as exact decimal text; every
    controller keeps the nominal motor."""
    controller = {f"{name.split('.')[0]}.controller_{name.split('.')[1]}": repr(value)
                  for name, value in _drive_nominal().items()}
    return [{"planner.order": str(order), **{k: repr(v) for k, v in body.items()},
             **controller} for body in bodies for order in ORDERS]


def paired(table: Any, action_list: Sequence[dict[str, Any]]) -> Any:
    """One row per body: its parameters and each action's range for both plans
    (``<action>_cubic``, ``<action>_quintic``); bodies with a failed run are dropped."""
    import pandas as pd

    done = table[table["status"] == "completed"]
    if "started_at" in done:
        # A table resumed after the system changed holds older runs of a sample too:
        # the latest counts.
        done = done.sort_values("started_at", kind="stable")
    columns = [f"tilt_range_{a['action']}" for a in action_list]
    wide = done.pivot_table(index=list(CASE_COLUMNS), columns="planner.order",
                            values=columns, aggfunc="last")
    frame = pd.DataFrame(index=wide.index)
    for action in action_list:
        for order in ORDERS:
            key = (f"tilt_range_{action['action']}", order)
            frame[f"{action['action']}_{PLAN_NAME[order]}"] = wide[key] if key in wide else np.nan
    return frame.dropna().reset_index()


def analyse(pairs: Any, action_list: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per action: quantiles of the range per plan [deg], the probability that the
    quintic's range is smaller than the cubic's with its Wilson 95 % interval, and the
    median difference cubic - quintic [deg]."""
    rows = []
    for action in action_list:
        name = action["action"]
        cubic = pairs[f"{name}_cubic"].to_numpy(float)
        quintic = pairs[f"{name}_quintic"].to_numpy(float)
        smaller = int(np.sum(quintic < cubic))
        low, high = wilson_interval(smaller, len(cubic))
        difference = cubic - quintic
        rows.append({"action": name, "label": action.get("label", name),
                     "window": action["window"], "bodies": len(cubic),
                     "quintic_smaller": smaller,
                     "quintic_better": int(np.sum(difference > RESOLUTION)),
                     "cubic_better": int(np.sum(difference < -RESOLUTION)),
                     "probability": smaller / len(cubic) if len(cubic) else math.nan,
                     "interval": (low, high),
                     "median_difference": float(np.median(cubic - quintic))
                     if len(cubic) else math.nan,
                     "cubic": np.quantile(cubic, QUANTILES).tolist() if len(cubic) else [],
                     "quintic": np.quantile(quintic, QUANTILES).tolist() if len(cubic) else []})
    return rows


def run(out: Path, work: Path, *, samples: int = SAMPLES, seed: int = SEED,
        workers: int | None = None, scheduler: str | None = None,
        archive: Path | None = None) -> Path:
    """Run the study, write ``out/robustness.md`` and its figure; the sweep's table goes
    to ``work``."""
    import orchestrator

    from .common import ARCHIVE

    archive = ARCHIVE if archive is None else archive
    action_list = actions()
    parameters, stop = plan_parameters()
    bodies = [nominal_body(), *sample_bodies(samples, seed)]
    table = orchestrator.sweep(archive, cases=cases(bodies), metrics=metrics(action_list),
                               parameters=parameters, stop_time=stop, workers=workers,
                               scheduler=scheduler, output_dir=work, resume=True)
    return write_report(table, action_list, out, samples=samples, seed=seed)


def _is_nominal(pairs: Any) -> Any:
    nominal = nominal_body()
    return np.logical_and.reduce([np.isclose(pairs[c], nominal[c], rtol=0, atol=1e-12)
                                  for c in CASE_COLUMNS])


def conclusion(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Per action, what the sample says against the inclinometer's resolution."""
    lines = []
    for row in rows:
        n = row["bodies"]
        if not n:
            continue
        better, worse = row["quintic_better"], row["cubic_better"]
        lo, hi = row["interval"]
        share = (f"the quintic's range is the smaller in {row['quintic_smaller']} of {n} "
                 f"samples ({100 * row['probability']:.0f} %, 95 % interval "
                 f"{100 * lo:.0f}–{100 * hi:.0f} %)")
        if better + worse == 0:
            verdict = (f"but the two plans never differ by more than the inclinometer's "
                       f"{RESOLUTION:g}° resolution: no sensor of this kind could tell them "
                       "apart")
        elif worse == 0:
            verdict = (f"and by more than the {RESOLUTION:g}° resolution in {better} "
                       f"({100 * better / n:.0f} %); never the other way by that much")
        elif better == 0:
            verdict = (f"yet the cubic's is the smaller by more than the {RESOLUTION:g}° "
                       f"resolution in {worse} ({100 * worse / n:.0f} %), the quintic's never")
        else:
            verdict = (f"beyond the {RESOLUTION:g}° resolution the quintic is the smaller in "
                       f"{better} ({100 * better / n:.0f} %) and the cubic in {worse} "
                       f"({100 * worse / n:.0f} %)")
        lines.append(f"* {row.get('label', row['action'])} "
                     f"({row['window'][0]:g}–{row['window'][1]:g} s): "
                     f"{share}, {verdict}; median difference cubic − quintic "
                     f"{row['median_difference']:.3g}°.")
    return lines


def write_report(table: Any, action_list: Sequence[dict[str, Any]], out: Path, *,
                 samples: int, seed: int) -> Path:
    """``out/robustness.md`` and ``out/figures/robustness_tilt_range.png``."""
    pairs = paired(table, action_list)
    nominal = _is_nominal(pairs)
    sampled = pairs[~nominal]
    rows = analyse(sampled, action_list)
    if "started_at" in table:  # the latest run of every case (see paired)
        table = table.sort_values("started_at", kind="stable").drop_duplicates(
            [*CASE_COLUMNS, "planner.order"], keep="last")
    failed = int((table["status"] != "completed").sum())
    saturated = int((table[[f"saturation_{j}" for j in JOINTS]].max(axis=1) > 0).sum())
    plot_ranges(sampled, action_list, out / "figures" / "robustness_tilt_range.png")
    lines = ["# Robustness of Table 2 to the unknown body, motors and friction", "",
             "Design and ranges: `arm2/studies/README.md`.", "",
             f"{len(sampled)} samples (Latin hypercube, seed {seed}, {samples} drawn: body "
             "roll and pitch, winding resistance, torque constant, guide and bearing "
             "friction, servo bandwidth; every controller keeps the nominal motor) and the "
             "shipped system, each with the cubic and the "
             "quintic plan on the sequential plan (one joint at a time, 5 s each); "
             f"{failed} run(s) failed, {saturated} run(s) saturated a drive.", "",
             "| action (window) | plan | min | 5 % | 25 % | median | 75 % | 95 % | max |",
             "|---|---|---|---|---|---|---|---|---|"]
    for row in rows:
        for plan in ("cubic", "quintic"):
            cells = " | ".join(f"{v:.4g}" for v in row[plan])
            lines.append(f"| {row['label']} ({row['window'][0]:g}–{row['window'][1]:g} s) "
                         f"| {plan} | {cells} |")
    lines += ["", "Tilt range [°] of each action (max − min of each reading of the "
              "dual-axis inclinometer in the action's window: along the line, the paper's "
              "axis, and across it, the roll).", "",
              "| action | P(quintic range < cubic range) | 95 % interval (Wilson) | quintic "
              f"smaller by > {RESOLUTION:g}° | cubic smaller by > {RESOLUTION:g}° | median "
              "cubic − quintic [°] | shipped system: cubic / quintic [°] |",
              "|---|---|---|---|---|---|---|"]
    for row in rows:
        shipped = pairs[nominal]
        reference = (f"{float(shipped.iloc[0][row['action'] + '_cubic']):.4g} / "
                     f"{float(shipped.iloc[0][row['action'] + '_quintic']):.4g}"
                     if len(shipped) else "–")
        lines.append(f"| {row['label']} | {row['quintic_smaller']}/{row['bodies']} = "
                     f"{row['probability']:.3f} | {row['interval'][0]:.3f}–"
                     f"{row['interval'][1]:.3f} | {row['quintic_better']} | "
                     f"{row['cubic_better']} | {row['median_difference']:.3g} | "
                     f"{reference} |")
    lines += ["", "**Conclusions**, from the table (the significance threshold is the "
              f"inclinometer's {RESOLUTION:g}° resolution):", "", *conclusion(rows), "",
              "What they depend on: the sampled ranges (README), the sequential plan's 5-s "
              "segments, the inclinometer's resolution as the threshold and its lag "
              "(held at the shipped 0.1 s), the drives' controller (its bandwidth sampled "
              "25–100 1/s, its model the nominal motor).", "",
              "![tilt range per action](figures/robustness_tilt_range.png)", "",
              "The table as CSV: `robustness.csv`."]
    out.mkdir(parents=True, exist_ok=True)
    import pandas as pd

    pd.DataFrame([{**{k: v for k, v in row.items() if k not in ("cubic", "quintic",
                                                                 "interval", "window")},
                   "window_start": row["window"][0], "window_end": row["window"][1],
                   "interval_low": row["interval"][0], "interval_high": row["interval"][1],
                   **{f"cubic_q{int(100 * q)}": v for q, v in zip(QUANTILES, row["cubic"])},
                   **{f"quintic_q{int(100 * q)}": v for q, v in zip(QUANTILES,
                                                                    row["quintic"])}}
                  for row in rows]).to_csv(out / "robustness.csv", index=False)
    from arm2.pages import page, stamped

    path = out / "robustness.md"
    path.write_text(stamped("\n".join(lines), page("docs/studies/robustness.md")),
                    encoding="utf-8")
    return path


#: The figure's style of each plan: a colour, a box edge style and a hatch of its own.
PLAN_STYLES: dict[str, dict[str, str]] = {
    "cubic": {"color": "tab:blue", "linestyle": ":", "hatch": "//"},
    "quintic": {"color": "tab:orange", "linestyle": "-", "hatch": ""},
}


def draw_ranges(pairs: Any, action_list: Sequence[dict[str, Any]]) -> Any:
    """The figure of :func:`plot_ranges`: per action a panel with a box plot of the tilt
    range [deg] (whiskers 5-95 %) of each plan, cubic beside quintic, each plan in its
    own colour, edge line style and hatch (:data:`PLAN_STYLES`); one legend. Returns the
    open matplotlib figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Patch

    readings = list(dict.fromkeys(a.get("reading", "along") for a in action_list))
    per_row = max(sum(a.get("reading", "along") == r for a in action_list) for r in readings)
    fig, axes = plt.subplots(len(readings), per_row,
                             figsize=(3.2 * per_row, 3.6 * len(readings)), squeeze=False)
    plans = list(PLAN_STYLES)
    slots = []
    for row, reading in enumerate(readings):
        mine = [a for a in action_list if a.get("reading", "along") == reading]
        slots += list(zip(axes[row], mine))
        for axis in axes[row][len(mine):]:
            axis.set_visible(False)
        axes[row][0].set_ylabel(f"tilt range [deg], {READINGS.get(reading, ('', reading))[1]}"
                                "\n(whiskers 5–95 %)")
    for axis, action in slots:
        name = action["action"]
        boxes = axis.boxplot([pairs[f"{name}_{plan}"] for plan in plans], whis=(5, 95),
                             patch_artist=True)
        for index, plan in enumerate(plans):
            style = PLAN_STYLES[plan]
            box = boxes["boxes"][index]
            box.set(facecolor=to_rgba(style["color"], 0.35),
                    edgecolor=style["color"], linestyle=style["linestyle"],
                    hatch=style["hatch"], linewidth=1.2)
            box.set_label(plan)
            for part in ("whiskers", "caps"):
                for line in boxes[part][2 * index:2 * index + 2]:
                    line.set(color=style["color"], linestyle=style["linestyle"])
            boxes["medians"][index].set(color="black", linewidth=1.5)
            boxes["fliers"][index].set(markeredgecolor=style["color"], markersize=4)
        axis.set_xticks(range(1, len(plans) + 1), plans)
        axis.set_title(f"{action.get('label', name)} "
                       f"({action['window'][0]:g}–{action['window'][1]:g} s)", fontsize=9)
        axis.grid(axis="y", alpha=0.3)
    handles = [Patch(facecolor=to_rgba(s["color"], 0.35),
                     edgecolor=s["color"], linestyle=s["linestyle"], hatch=s["hatch"],
                     label=plan) for plan, s in PLAN_STYLES.items()]
    fig.legend(handles=handles, loc="upper center", ncol=len(handles), fontsize=8,
               title="plan (black line: median)", title_fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.55 / fig.get_figheight()))
    return fig


def plot_ranges(pairs: Any, action_list: Sequence[dict[str, Any]], path: Path) -> Path:
    """Box plots of each action's tilt range, cubic beside quintic (:func:`draw_ranges`),
    written to ``path`` (PNG, 110 dpi)."""
    import matplotlib.pyplot as plt

    fig = draw_ranges(pairs, action_list)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
