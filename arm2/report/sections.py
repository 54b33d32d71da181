"""The report's page: :func:`write_report` (the runs, the figures, the page with its
stamp), its header and sections 1-4 (the open loop, the trajectories, the joint
loads, the end effector); what the runs are is in the package's docstring."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from arm2.pages import page, stamped

from .discussion import section_discussion
from .figures import fig_end_effector, fig_loads, fig_open_loop, fig_tilt, fig_trajectories
from .runs import (
    ALONG_LINE,
    FIGURES,
    FORCE_UNIT,
    JOINTS,
    PAPER,
    SECTIONS,
    SYMBOL,
    TILT_VARIABLES,
    UNITS,
    OpenLoopJoint,
    Run,
    effective_parameters,
    in_window,
    md_table,
    moving_of,
    num,
    open_loop_analysis,
    parameter_folder,
    plan_of,
    printed_eq29_32,
    sequential_overrides,
    simulate,
)
from .tilt import section_tilt

# -- figures ---------------------------------------------------------------------------------------

# -- report -------------------------------------------------------------------------------------

def write_report(ssp_path: Path, out: Path, *, quick: bool = False) -> Path:
    """Run the arm2 variants, write the figures and the markdown report ``out``.

    Parameters
    ----------
    ssp_path : Path
        The arm2 SSP (archive, folder or ``.ssd``) with its ``parameters/`` sets.
    out : Path
        The markdown file; figures go to ``out.parent / "figures"``.
    quick : bool
        Skip the sequential variant (two runs) and shorten the open-loop horizon;
        every section is still written.
    """
    ssp_path, out = Path(ssp_path), Path(out)
    figures = out.parent / "figures"
    base = effective_parameters(ssp_path, _settings())
    times, via = plan_of(base)
    stop = times[-1] + (times[1] - times[0])
    quintic = simulate(ssp_path, "quintic", stop_time=stop, overrides=(("planner.order", "5"),))
    cubic = simulate(ssp_path, "cubic", stop_time=stop, overrides=(("planner.order", "3"),))
    seq: tuple[Run, Run] | None = None
    seq_overrides, seq_times = sequential_overrides(times, via)
    # The other reading of which joint moves along the line (body.along_line_joint).
    other = 5 - int(base["body.along_line_joint"])
    other_set = ("body.along_line_joint", str(other))
    alt: tuple[Run, Run] = tuple(  # type: ignore[assignment]
        simulate(ssp_path, f"{name}, {ALONG_LINE[other]}", stop_time=stop,
                  overrides=(("planner.order", order), other_set), variables=TILT_VARIABLES)
        for name, order in (("quintic", "5"), ("cubic", "3")))
    alt_seq: tuple[Run, Run] | None = None
    if not quick:
        seq = tuple(simulate(ssp_path, f"sequential {name}", stop_time=seq_times[-1],
                              overrides=[*seq_overrides, ("planner.order", order)],
                              variables=TILT_VARIABLES)
                    for name, order in (("quintic", "5"), ("cubic", "3")))  # type: ignore
        alt_seq = tuple(simulate(ssp_path, f"sequential {name}, {ALONG_LINE[other]}",
                                  stop_time=seq_times[-1],
                                  overrides=[*seq_overrides, ("planner.order", order),
                                             other_set], variables=TILT_VARIABLES)
                        for name, order in (("quintic", "5"), ("cubic", "3")))  # type: ignore
    with parameter_folder(ssp_path) as folder:
        paper_set = folder / "paper_openloop.ssv"
        open_loop, analysis = _run_open_loop(ssp_path, paper_set, quick)
        # The friction and balancers calibrated against ADAMS (docs/parameters.md).
        adams = simulate(ssp_path, "adams", stop_time=stop,
                          overrides=(("planner.order", "5"),),
                          parameter_sets=(folder / "adams.ssv",),
                          variables=[f"{j}.force" for j in JOINTS])

    fig_open_loop(open_loop, analysis, figures / FIGURES[0])
    fig_trajectories(quintic, cubic, figures / FIGURES[1])
    fig_loads(quintic, cubic, figures / FIGURES[2])
    fig_end_effector(quintic, times, figures / FIGURES[3])
    fig_tilt(quintic, cubic, times, alt, figures / FIGURES[4])

    lines = _header(ssp_path, quintic, cubic, seq, open_loop, quick)
    lines += _section_open_loop(open_loop, analysis, paper_set.name)
    lines += _section_trajectories(quintic, cubic, times, via)
    loads = _section_loads(quintic, cubic, adams, times)
    lines += loads[0]
    lines += _section_end_effector(quintic, times, via)
    table2 = section_tilt(quintic, cubic, seq, times, via, seq_times, alt, alt_seq)
    lines += table2[0]
    lines += section_discussion(quintic, cubic, analysis, loads[1], table2[1])
    out.parent.mkdir(parents=True, exist_ok=True)
    # The stamp of the inputs that decide the numbers (arm2/pages.py).
    text = stamped("\n".join(lines), page("docs/paper-reproduction.md"))
    out.write_text(text, encoding="utf-8")
    return out


def _settings(**kwargs: Any) -> Any:
    from orchestrator.settings import RunSettings

    return RunSettings(**kwargs)


def _run_open_loop(ssp_path: Path, paper_set: Path, quick: bool
                   ) -> tuple[Run, list[OpenLoopJoint]]:
    overrides = (("body.g", "0"),)
    params = effective_parameters(ssp_path, _settings(parameter_sets=(paper_set,),
                                                       overrides=overrides))
    slowest = 0.0
    for j in JOINTS:
        P, K_M, K_a, R, L = (params[f"{j}.{n}"] for n in ("P", "K_M", "K_a", "R", "L"))
        eig = np.linalg.eigvals(np.array([[0.0, K_M / P], [-K_a / L, -R / L]])).real
        slowest = max(slowest, 1.0 / float(np.min(np.abs(eig))))
    horizon = 30.0 if quick else 10.0 * math.ceil(5.0 * slowest / 10.0)
    variables = [f"{j}.{v}" for j in JOINTS for v in ("omega", "i", "U_applied")]
    run = simulate(ssp_path, "open loop", stop_time=horizon, step_size=0.01,
                    overrides=overrides, parameter_sets=(paper_set,), variables=variables)
    return run, open_loop_analysis(run)


def _header(ssp_path: Path, quintic: Run, cubic: Run, seq: Any, open_loop: Run,
            quick: bool) -> list[str]:
    runs = [
        "`quintic`: the SSP as built (`table1.ssv` for the planner, the `physical/*.ssv` "
        f"set of each drive and the body), `planner.order=5`, "
        f"0–{quintic.stop_time:g} s, step {quintic.step_size:g} s",
        "`cubic`: the same with `planner.order=3`",
        "`sequential quintic/cubic`: Table 1's start and end poses moved one joint at a "
        "time (see §5)" + (" — *skipped (quick mode)*" if seq is None else ""),
        f"`open loop`: `--parameter-set paper_openloop.ssv --set body.g=0`, "
        f"0–{open_loop.stop_time:g} s, step {open_loop.step_size:g} s",
    ]
    return [
        "# Reproduction of the seed paper's results for arm 2",
        "",
        "*Generated by `orchestrate report` (`arm2/report/`) from co-simulations "
        f"of `{ssp_path.name}`; do not edit by hand.* Every number called *ours* below is "
        "computed from the simulation results; numbers called *paper* are quoted from the "
        "seed paper (Jiang et al., live-line insulator-replacement robot, arm 2). The "
        "paper's values in the paper's units are converted where stated.",
        "",
        "Runs:",
        "",
        *[f"- {r}" for r in runs],
        "",
        "Joint naming: rotation θ2 [rad], stretch d3, lateral d1, vertical (hand) d4 [m].",
        "",
    ]


def _section_open_loop(run: Run, analysis: list[OpenLoopJoint], set_name: str) -> list[str]:
    lines = [SECTIONS[0], ""]
    lines.append(
        f"The `paper` set (`{set_name}`) switches every JointMotor to voltage mode "
        "(`mode = 0`) with `U = 24 V` and chooses `P`, `Q` so that the state matrices are "
        "eq. (15)–(18) exactly as printed (errata E4). We run it through the whole SSP "
        "(planner and body connected but without effect on a voltage-mode drive) with "
        "`body.g = 0`: the body's pose-dependent gravity load would otherwise enter the "
        "rotation and stretch drives through `tau_load`, and eq. (19) has only the "
        "constant `Q`. The drives start from rest (ω = i = 0). The closed "
        "form `x(t) = x_ss + V e^{Λt} V⁻¹ (x0 − x_ss)` (eigen-decomposition of A, numpy) "
        "is evaluated independently of the FMU at every output point.")
    lines.append("")
    common = PAPER["eq19_common"]
    rows = []
    for r in analysis:
        pa, pc = PAPER["eq19"][r.joint]
        rows.append([r.joint, f"{num(pa)} / {num(r.a)}", f"{num(pc)} / {num(r.c)}",
                     f"{num(common['-R/L'])} / {num(r.r_l)}",
                     f"{num(common['-K_a/L'])} / {num(r.ka_l)}",
                     f"{num(common['U/L'])} / {num(r.u_l)}",
                     f"{num(r.eig[0])}, {num(r.eig[1])}", num(-1.0 / r.eig[1], 3)])
    lines.append("State matrices, *paper (printed) / ours (from the parameters the run used)*:")
    lines.append("")
    lines += md_table(["joint", "K_M/P", "affine ω̇ term −Q/P", "−R/L", "−K_a/L", "U/L",
                     "eigenvalues [1/s]", "slowest τ [s]"], rows)
    rows = []
    for r in analysis:
        rows.append([r.joint, num(r.omega_3, 5), num(r.i_3, 5), num(r.omega_ss, 6),
                     num(r.omega_end, 6), num(r.i_ss, 6), num(r.i_end, 4),
                     f"{num(r.err_omega, 2)} / {num(r.err_i, 2)}"])
    lines.append(
        "Steady state of eq. (19): `i_ss = Q/K_M`, `ω_ss = (U − R·i_ss)/K_a` (the paper "
        f"gives no numbers for it). *Ours* at 3 s and at the end of the run "
        f"({run.stop_time:g} s ≈ 5× the slowest time constant):")
    lines.append("")
    lines += md_table(["joint", "ω(3 s) [rad/s]", "i(3 s) [A]", "ω_ss formula",
                     f"ω({run.stop_time:g} s) sim", "i_ss formula [A]",
                     f"i({run.stop_time:g} s) sim", "max |sim − closed form| ω / i"], rows)
    worst = max(max(r.err_omega, r.err_i) for r in analysis)
    lines.append(
        f"The FMU reproduces the closed-form solution of eq. (19) to {num(worst, 2)} "
        "(exact zero-order-hold stepping). Open loop at 24 V every joint runs up to its "
        "no-load speed (the stretch faster, since the printed `+3.92` term is a load that "
        "*assists* the motion, giving a negative steady current); nothing stops it at a "
        "Table-1 pose. That is errata E5: the co-simulation of the motion plan needs the "
        "servo drive of the `physical` set.")
    lines += ["", f"![open loop](figures/{FIGURES[0]})", ""]
    return lines


def _section_trajectories(quintic: Run, cubic: Run, times: list[float],
                          via: dict[str, list[float]]) -> list[str]:
    lines = [SECTIONS[1], ""]
    lines.append(
        "The planner generates each rest-to-rest segment from Table 1 (in metres, E1) with "
        "eq. (24)/(28) and zero boundary velocity and acceleration, i.e. "
        "`q = q0 + Δ(10s³ − 15s⁴ + 6s⁵)`, s = (t − t0)/T. Written like the paper's "
        "eq. (29)–(32) (t from the segment start), the corrected coefficients "
        "(a t⁵ + b t⁴ + c t³ + q0, from eq. (28)) and the planner's output are:")
    lines.append("")
    rows = []
    for k in range(len(times) - 1):
        T = times[k + 1] - times[k]
        for j in moving_of(via, k):
            d = via[j][k + 1] - via[j][k]
            a, b, c = 6 * d / T**5, -15 * d / T**4, 10 * d / T**3
            m = in_window(quintic.t, times[k], times[k + 1])
            tt = quintic.t[m] - times[k]
            poly = via[j][k] + c * tt**3 + b * tt**4 + a * tt**5
            err = float(np.max(np.abs(quintic.col(f"planner.{j}.q")[m] - poly)))
            end = quintic.at(f"planner.{j}.q", times[k + 1])
            rows.append([j, f"{times[k]:g}–{times[k + 1]:g}", num(via[j][k], 6), num(a, 5),
                         num(b, 5), num(c, 5), f"{num(end, 7)} ({num(via[j][k + 1], 7)})",
                         num(err, 2),
                         num(float(np.max(np.abs(quintic.col(f"{j}.q")[m]
                                                - quintic.col(f"planner.{j}.q")[m]))), 2)])
    lines += md_table(["joint", "segment [s]", "q0", "a", "b", "c",
                     "planner q at end (Table 1)", "max |planner − poly|",
                     "max |drive q − planner q|"], rows)
    rows = []
    checks = (("rotation", times[1]), ("stretch", times[1]), ("stretch", times[2]),
              ("lateral", times[2]), ("vertical", times[3]))
    for j, tc in checks:
        scale = 1.0 if j == "rotation" else 1e-3
        unit = "rad" if j == "rotation" else "m"
        printed = printed_eq29_32(j, tc - 1e-12) * scale
        k = max(i for i, tv in enumerate(times) if tv <= tc + 1e-9)
        rows.append([j, f"{tc:g} s", f"{num(printed, 6)} {unit}", f"{num(via[j][k], 6)} {unit}",
                     f"{num(quintic.at(f'planner.{j}.q', tc), 6)} {unit}"])
    lines.append("Printed eq. (29)–(32) evaluated just before their switch times (prismatic "
                 "values in mm → m, E1) against Table 1 and our planner:")
    lines.append("")
    lines += md_table(["joint", "t", "printed eq. (29)–(32)", "Table 1", "ours (planner)"], rows)
    lines.append(
        "Peak planned speeds and accelerations (quintic / cubic), from the planner outputs:")
    lines.append("")
    rows = []
    for j in JOINTS:
        rows.append([j, f"{num(np.max(np.abs(quintic.col(f'planner.{j}.qd'))))} / "
                        f"{num(np.max(np.abs(cubic.col(f'planner.{j}.qd'))))} {UNITS[j][1]}",
                     f"{num(np.max(np.abs(quintic.col(f'planner.{j}.qdd'))))} / "
                     f"{num(np.max(np.abs(cubic.col(f'planner.{j}.qdd'))))} {UNITS[j][2]}"])
    lines += md_table(["joint", "peak |q̇|", "peak |q̈|"], rows)
    lines.append(
        "What each plan costs the drives (quintic / cubic): the joint's peak jerk as the "
        "drive makes it (its `qddd`, the acceleration's rate from the motor equations: "
        "the cubic's jumps of acceleration at the via points become a jerk limited only "
        "by the servo), the winding's copper loss over the run (`E_copper`) and the "
        "electrical energy drawn (`E_electrical`):")
    lines.append("")
    rows = []
    for j in JOINTS:
        jerk_q, jerk_c = (float(np.max(np.abs(r.col(f"{j}.qddd")))) for r in (quintic, cubic))
        copper_q, copper_c = (float(r.col(f"{j}.E_copper")[-1]) for r in (quintic, cubic))
        drawn_q, drawn_c = (float(r.col(f"{j}.E_electrical")[-1]) for r in (quintic, cubic))
        rows.append([j, f"{num(jerk_q, 3)} / {num(jerk_c, 3)} {UNITS[j][0]}/s³",
                     f"{num(copper_q, 4)} / {num(copper_c, 4)} J",
                     f"{num(drawn_q, 4)} / {num(drawn_c, 4)} J"])
    lines += md_table(["joint", "peak |jerk| of the joint", "copper loss", "electrical energy"],
                    rows)
    lines += [f"![trajectories](figures/{FIGURES[1]})", "",
              "Errata (the project's decisions, in full in `docs/errata.md`; in short):", "",
              "- **E1** Table 1 prints centimetres, but the numbers are millimetres (a "
              "315.5–465.5 stretch on a 0.47 m arm; ADAMS loads in N·mm). We use metres.",
              "- **E2** Eq. (29)–(32) as printed do not meet their own boundary conditions "
              "(table above; eq. (30) even claims the stretch moves until 10 s). We generate "
              "the motion from Table 1 and eq. (24)/(28) and never use the printed "
              "coefficients.",
              "- **E3** The text's lateral travel 176 disagrees with Table 1 "
              "(186.5 − 8.5 = 178); Table 1 wins.",
              "- **E4** The printed K_M/P of the stretch (0.2) and lateral (0.08) joints do "
              "not follow from P = m2·k = 10; the sign of the stretch's gravity term flips "
              "between eq. (12) and eq. (14)/(16); P = m·k is not an inertia. Hence two "
              "sets: `paper` (eq. (15)–(19) as printed, §1) and `physical` (SI-consistent "
              "inertias and loads, §3–§5).",
              "- **E5** Eq. (19) at 24 V is an open-loop motor, not a controller (§1): the "
              "JointMotor FMU adds a digital servo drive (±24 V) that tracks the plan.",
              "- **E6** The printed K_M = 1 N·m/A with K_a = 0.5 V·s/rad is a motor that "
              "makes energy (in SI units K_M = η·K_a ≤ K_a). The `paper` set keeps the pair "
              "(its drives warn); the `physical` set is passive, K_M = K_a: 1 N·m/A for the "
              "rotation (the paper's torque constant), 0.5 V·s/rad for the screw joints "
              "(the paper's back-EMF constant).",
              "- **D1** (a departure, not an erratum) The paper's drive has no behaviour "
              "beyond 24 V; the project's drive clamps its voltage and, when the following "
              "error leaves its window, regenerates a feasible trajectory "
              "(`saturation_strategy`, docs/errata.md). A feasible plan such as Table 1 "
              "never reaches the limit, so nothing on this page depends on it.",
              ""]
    return lines


def _own_move_peak(run: Run, joint: str, times: list[float]) -> float:
    """Peak |force| of ``joint`` during its own Table-1 segment (rotation and stretch
    the first, lateral the second, vertical the third)."""
    k = {"rotation": 0, "stretch": 0, "lateral": 1, "vertical": 2}[joint]
    inside = (run.t > times[k]) & (run.t <= times[k + 1])
    return float(np.max(np.abs(run.col(f"{joint}.force")[inside])))


def _section_loads(quintic: Run, cubic: Run, calibrated: Run, times: list[float]
                   ) -> tuple[list[str], dict[str, Any]]:
    lines = [SECTIONS[2], ""]
    lines.append(
        "`<joint>.force` is the drive's joint-side load K_M·i/k (N·m for the rotation, N "
        "for the prismatic joints): the force the motor actually produces, i.e. gravity "
        "+ inertia (+ the reflected rotor inertia of the screw drives). `body.load.*` are "
        "the gravity loads alone. The paper's ADAMS loads are converted from N·mm to N·m "
        "(rotation); its motor capacities (N·mm) are motor-shaft torques, compared with "
        "our motor torque K_M·i.")
    lines.append("")
    rows = []
    facts: dict[str, Any] = {}
    for j in JOINTS:
        peaks = []
        for run in (quintic, cubic):
            f = run.col(f"{j}.force")
            k = int(np.argmax(np.abs(f)))
            peaks.append((abs(float(f[k])), float(run.t[k]), float(run.col(f"{j}.q")[k])))
        adams = PAPER["adams_peak"][j] * (1e-3 if j == "rotation" else 1.0)
        cap = PAPER["capacity_nmm"][j] * 1e-3
        tau_q = float(np.max(np.abs(quintic.col(f"{j}.tau"))))
        tau_c = float(np.max(np.abs(cubic.col(f"{j}.tau"))))
        # The drive's running peak over every servo sample: a cubic plan's spikes at its
        # acceleration jumps last a few samples and fall between communication points.
        u_q = float(quintic.col(f"{j}.peak_U")[-1])
        u_c = float(cubic.col(f"{j}.peak_U")[-1])
        facts[j] = {"peak_q": peaks[0][0], "peak_c": peaks[1][0], "adams": adams,
                    "cap": cap, "tau_q": tau_q, "tau_c": tau_c}
        rows.append([
            j, f"{num(peaks[0][0])} at {peaks[0][1]:.2f} s ({SYMBOL[j]} = "
            f"{num(peaks[0][2], 3)} {UNITS[j][0]})",
            num(peaks[1][0]), f"{num(adams)} {FORCE_UNIT[j]}",
            f"{num(tau_q)} / {num(tau_c)}", num(cap), f"{100 * max(tau_q, tau_c) / cap:.0f} %",
            f"{num(u_q, 3)} / {num(u_c, 3)}"])
    lines += md_table(["joint", "ours: peak |force|, quintic", "ours: cubic",
                     "paper: ADAMS peak", "ours: peak motor torque K_M·i [N·m] q / c",
                     "paper: motor capacity [N·m]", "ours: use of capacity",
                     "ours: peak |U| over every servo sample [V] q / c"], rows)
    lines.append(
        "The physical set has no friction and no balancer (the paper gives neither). The "
        "`adams` set (`docs/parameters.md`) is their calibration against the ADAMS peaks: "
        "one Coulomb coefficient `friction_mu` = "
        f"{num(calibrated.params['lateral.friction_mu'], 2)} of the guides' normal forces "
        "(the weights the lateral and vertical joints move) and balancers carrying "
        f"{100 * calibrated.params['stretch.counterbalance']:.1f} % of the stretch's and "
        f"{100 * calibrated.params['rotation.counterbalance']:.0f} % of the rotation's gravity "
        "load. Peak |force| during each joint's own move (quintic):")
    lines.append("")
    rows = []
    for j in JOINTS:
        adams_peak = PAPER["adams_peak"][j] * (1e-3 if j == "rotation" else 1.0)
        plain = _own_move_peak(quintic, j, times)
        fitted = _own_move_peak(calibrated, j, times)
        facts[j]["own_physical"], facts[j]["own_adams"] = plain, fitted
        rows.append([j, f"{num(plain)} {FORCE_UNIT[j]}", f"{num(fitted)} {FORCE_UNIT[j]}",
                     f"{num(adams_peak)} {FORCE_UNIT[j]}",
                     f"{100 * (fitted / adams_peak - 1):+.1f} %"])
    lines += md_table(["joint", "ours: physical set", "ours: `adams` set", "paper: ADAMS peak",
                     "`adams` set vs ADAMS"], rows)
    lines.append(
        "Not modelled, so absorbed by the calibrated coefficient (far above a real guide's "
        "0.002–0.2): the guides' moment loads, the inertial forces and the coupling from "
        "the rotation and stretch the paper names. The rotation's ADAMS load is below even "
        "the inertia torque of its move, which no balance removes.")
    lines.append("")
    lr = quintic.col("body.load.rotation")
    ls = quintic.col("body.load.stretch")
    k = int(np.argmax(np.abs(lr)))
    theta = quintic.col("rotation.q")
    d3 = quintic.col("stretch.q")
    p = quintic.params
    sin_fit = float(np.max(np.abs(ls - (p["body.m_arm"] + p["body.m_hand"]) * p["body.g"]
                                  * np.sin(theta))))
    t1 = 5.0
    facts["rot_load"] = {"peak": abs(float(lr[k])), "t": float(quintic.t[k]),
                         "theta": float(theta[k]), "d3": float(d3[k]),
                         "at0": abs(float(lr[0])), "at5": abs(quintic.at("body.load.rotation", t1))}
    facts["stretch_load_peak"] = float(np.max(np.abs(ls)))
    r = facts["rot_load"]
    lines.append(
        "Paper §4.1 claims, ours: the rotation's gravity torque is "
        f"{num(r['at0'], 2)} N·m at 0 s and {num(r['at5'], 2)} N·m at 5 s (arm vertical) and "
        f"peaks at {num(r['peak'])} N·m at t = {r['t']:.2f} s, θ2 = {num(r['theta'], 3)} rad "
        f"({math.degrees(r['theta']):.1f}°, arm nearly horizontal; the peak sits a little "
        "past horizontal because the stretch is still extending). The stretch's gravity "
        f"load is (m2 + m2*)·g·sin θ2 (largest deviation from that sine "
        f"{num(sin_fit, 2)} N), peak {num(facts['stretch_load_peak'])} N with the arm "
        "vertical.")
    lines += ["", f"![joint loads](figures/{FIGURES[2]})", ""]
    return lines, facts


def _section_end_effector(run: Run, times: list[float], via: dict[str, list[float]]
                          ) -> list[str]:
    lines = [SECTIONS[3], ""]
    lines.append("Paper axes: X vertical = d3 sin θ2, Y longitudinal = d4, Z lateral = "
                 "d1 + d3 cos θ2 (body FMU outputs `body.end.x/y/z`). Change of each "
                 "coordinate per segment (max − min within the segment), ours:")
    lines.append("")
    rows = []
    for k in range(len(times) - 1):
        m = in_window(run.t, times[k], times[k + 1])
        spans = [float(np.ptp(run.col(f"body.end.{a}")[m])) for a in "xyz"]
        rows.append([f"{times[k]:g}–{times[k + 1]:g} s", ", ".join(moving_of(via, k)),
                     *[num(s, 4) + " m" for s in spans]])
    m = in_window(run.t, times[-1], run.stop_time)
    if run.stop_time > times[-1]:
        spans = [float(np.ptp(run.col(f"body.end.{a}")[m])) for a in "xyz"]
        rows.append([f"{times[-1]:g}–{run.stop_time:g} s", "(rest)",
                     *[num(s, 2) + " m" for s in spans]])
    lines += md_table(["segment", "moving joints", "ΔX", "ΔY", "ΔZ"], rows)
    m0 = in_window(run.t, times[0], times[1])
    z = run.col("body.end.z")[m0]
    t0 = run.t[m0]
    kz = int(np.argmax(z))
    z_rise_fall = z[kz] > z[0] and z[kz] > z[-1] and 0 < kz < len(z) - 1
    m1 = in_window(run.t, times[1], times[2])
    dz1 = float(run.col("body.end.z")[m1][-1] - run.col("body.end.z")[m1][0])
    y = run.col("body.end.y")
    before = in_window(run.t, times[0], times[2])
    y_fixed = float(np.ptp(y[before]))
    m2 = in_window(run.t, times[2], times[3])
    dy2 = float(y[m2][-1] - y[m2][0])
    x = run.col("body.end.x")
    after = run.t >= times[1]
    rows = [
        ["0–5 s: X changes", f"X from {num(float(x[m0][0]), 4)} to {num(float(x[m0][-1]), 4)} m; "
         f"after 5 s within {num(float(np.ptp(x[after])), 2)} m", "yes" if np.ptp(x[m0]) > 0.1
         and np.ptp(x[after]) < 1e-4 else "no"],
        ["0–5 s: Z first rises, then falls", f"Z {num(float(z[0]), 3)} → max "
         f"{num(float(z[kz]), 4)} m at {t0[kz]:.2f} s → {num(float(z[-1]), 3)} m",
         "yes" if z_rise_fall else "no"],
        ["5–10 s: Z rises", f"ΔZ = {num(dz1, 4)} m (lateral travel "
         f"{num(via['lateral'][2] - via['lateral'][1], 4)} m)", "yes" if dz1 > 0 else "no"],
        ["10–15 s: Y changes (only then)", f"ΔY = {num(dy2, 4)} m; Y within "
         f"{num(y_fixed, 2)} m during 0–10 s", "yes" if abs(dy2) > 0.1 and y_fixed < 1e-6
         else "no"],
        ["first 10 s: small jitter in Y (CoM motion, ADAMS)", f"Y varies by {num(y_fixed, 2)} m",
         "not reproduced: Y = d4 exactly; the body only rolls about the line (Y) and its "
         "roll does not feed back into the kinematics"],
    ]
    lines.append("The paper's description of Fig. 4(b) against ours:")
    lines.append("")
    lines += md_table(["paper", "ours", "agrees"], rows)
    lines += [f"![end effector](figures/{FIGURES[3]})", ""]
    return lines


