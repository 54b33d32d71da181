"""``orchestrate report``: the paper-reproduction report of arm 2.

:func:`write_report` runs the arm2 co-simulation in the variants the seed paper
discusses, plots the results into ``figures/`` next to the report and writes a
markdown report that puts every number next to the paper's. Every number of ours
in the report is computed here from the simulation results (or, for the formulas
they are checked against, from the parameter values the run used); the paper's
numbers are quoted in :data:`PAPER` and always labelled as the paper's.

Runs (all through :func:`orchestrator.run.run_ssp`):

* ``quintic`` / ``cubic``: the SSP as it is (Table 1 + the ``physical`` set), with
  ``planner.order`` 5 and 3, to 5 s past the last via time so the body settles;
* ``sequential quintic`` / ``cubic``: the same motions one joint after the other
  (rotation, stretch, lateral, vertical, each in its own segment of the Table-1
  duration) to attribute the tilt to the rotation and the stretch separately,
  which Table 1 moves together but Table 2 lists apart (skipped with ``quick``);
* ``open loop``: the ``paper`` parameter set ``paper_openloop.ssv`` (voltage mode,
  24 V, eq. (15)-(19) as printed) with ``body.g = 0``, so that the drives see only
  the paper's constant ``Q`` and not the body's pose-dependent gravity load, which
  eq. (19) does not contain.
"""

from __future__ import annotations

import contextlib
import math
import shutil
import zipfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from arm2.pages import page, stamped

JOINTS = ("rotation", "stretch", "lateral", "vertical")
SYMBOL = {"rotation": "θ2", "stretch": "d3", "lateral": "d1", "vertical": "d4"}
UNITS = {"rotation": ("rad", "rad/s", "rad/s²"), "stretch": ("m", "m/s", "m/s²"),
         "lateral": ("m", "m/s", "m/s²"), "vertical": ("m", "m/s", "m/s²")}
FORCE_UNIT = {"rotation": "N·m", "stretch": "N", "lateral": "N", "vertical": "N"}
#: The two readings of which joint moves along the line (body.along_line_joint).
ALONG_LINE = {4: "d4 along the line", 1: "d1 along the line"}
#: What the runs of the inclinometer comparison record.
TILT_VARIABLES = ("body.tilt", "body.tilt_cross", "rotation.q", "stretch.q", "lateral.q",
                  "vertical.q")

#: The paper's numbers (quoted for comparison, never used as results). SI unless named.
PAPER: dict[str, Any] = {
    # eq. (15)-(18) as printed: (K_M/P, affine term of dω/dt); -R/L, -K_a/L, U/L common
    "eq19": {"rotation": (0.91, 0.0), "stretch": (0.2, 3.92), "lateral": (0.08, 0.0),
             "vertical": (0.4, 0.0)},
    "eq19_common": {"-R/L": -10.0, "-K_a/L": -5.0, "U/L": 240.0},
    "U": 24.0,
    # section 4.1, ADAMS peak joint loads, as printed (rotation in N·mm, others in N)
    "adams_peak": {"rotation": 431.837, "stretch": 27.8153, "lateral": 47.1257,
                   "vertical": 10.6796},
    # section 4.1, motor working torque in N·mm
    "capacity_nmm": {"rotation": 13815.36, "stretch": 1163.244, "lateral": 1163.244,
                     "vertical": 1163.244},
    # Table 2, inclinometer range in degrees on a 10° slope: (cubic, quintic)
    "table2": [
        ("rotation (back)", "7 ~ 12", "9 ~ 11"),
        ("stretch (extend)", "10", "10"),
        ("walking wheels locate the suspension clamp", "6 ~ 12", "8 ~ 11"),
        ("lateral (forward)", "10 ~ 11", "10"),
        ("vertical (inward)", "10 ~ 11", "10"),
    ],
    "slope_deg": 10.0,
}


def _printed_eq29_32(joint: str, t: float) -> float:
    """Eq. (29)-(32) exactly as printed (rad; prismatic in the printed unit, = mm)."""
    pi = math.pi
    if joint == "rotation":
        if t >= 5:
            return pi / 2
        return -pi / 2 - 2 * pi / 125 * t**3 + 3 * pi / 25 * t**4 - 6 * pi / 75 * t**5
    if joint == "stretch":
        if t >= 10:
            return 465.5
        return 315.5 + 18 * t**3 - 12 / 5 * t**4 + 7 / 10 * t**5
    if joint == "lateral":
        if t < 5:
            return 8.5
        if t >= 10:
            return 186.5
        s = t - 5
        return 8.5 + 534 / 25 * s**2 - 356 / 125 * s**3 - 224 / 75 * s**4 + 337 / 100 * s**5
    if t < 10:
        return -158.5
    s = t - 10
    return -158.5 + 18.9 * s**2 - 12.6 / 5 * s**3 - 48 / 25 * s**4 + 129 / 50 * s**5


#: Tolerances of the "finished" test of an action: position within this fraction of
#: the travel and speed below this fraction of the action's peak planned speed.
FINISH_POS_TOL = 1e-3
FINISH_VEL_TOL = 1e-2


# -- running -----------------------------------------------------------------------------

@dataclass
class Run:
    """One simulation: its label, settings and recorded results."""

    label: str
    data: np.ndarray
    stop_time: float
    step_size: float
    params: dict[str, Any]

    def col(self, name: str) -> np.ndarray:
        return self.data[name]

    @property
    def t(self) -> np.ndarray:
        return self.data["time"]

    def at(self, name: str, time: float) -> float:
        return float(self.data[name][int(np.argmin(np.abs(self.t - time)))])


def _effective_parameters(ssp_path: Path, settings: Any) -> dict[str, Any]:
    """``instance.variable`` → value as the run applies it (SSP, sets, overrides, or
    the FMU's start value when nothing assigns it)."""
    from orchestrator.run import check

    system = check(ssp_path, settings)
    values: dict[str, Any] = {}
    for name, comp in system.components.items():
        for var in comp.variables.values():
            if var.causality in ("parameter", "input") and var.start is not None:
                start: Any = var.start
                if var.type == "Real":
                    start = float(start)
                elif var.type in ("Integer", "Enumeration"):
                    start = int(start)
                values[f"{name}.{var.name}"] = start
    for a in system.assignments:
        values[f"{a.component}.{a.variable}"] = a.value
    return values


def _simulate(ssp_path: Path, label: str, *, stop_time: float, step_size: float | None = None,
              overrides: Sequence[tuple[str, str]] = (),
              parameter_sets: Sequence[Path] = (),
              variables: Sequence[str] | None = None) -> Run:
    from orchestrator.observers import Recorder
    from orchestrator.run import run_ssp
    from orchestrator.settings import RunSettings

    settings = RunSettings(stop_time=stop_time, step_size=step_size,
                           overrides=tuple(overrides), parameter_sets=tuple(parameter_sets),
                           variables=tuple(variables) if variables is not None else None)
    recorder = Recorder()
    summary = run_ssp(ssp_path, settings, [recorder])
    return Run(label, recorder.array(), stop_time, summary.info.step_size,
               _effective_parameters(ssp_path, settings))


@contextlib.contextmanager
def _parameter_folder(ssp_path: Path) -> Iterator[Path]:
    """The ``parameters/`` folder of the SSP (extracted from an archive)."""
    ssp_path = Path(ssp_path)
    if ssp_path.is_dir():
        yield ssp_path / "parameters"
        return
    if ssp_path.suffix.lower() == ".ssd":
        yield ssp_path.parent / "parameters"
        return
    from orchestrator.ssp.archive import private_tempdir

    tmp = private_tempdir("orchestrate_report_")  # marked: reaped if this process crashes
    try:
        with zipfile.ZipFile(ssp_path) as archive:
            for member in archive.namelist():
                if member.startswith("parameters/") and member.endswith(".ssv"):
                    archive.extract(member, tmp)
        yield tmp / "parameters"
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _floats(text: str) -> list[float]:
    return [float(x) for x in str(text).replace(",", " ").split()]


def _plan(params: dict[str, Any]) -> tuple[list[float], dict[str, list[float]]]:
    times = _floats(params["planner.via_times"])
    via = {j: _floats(params[f"planner.{j}.via"]) for j in JOINTS}
    return times, via


def sequential_overrides(times: list[float], via: dict[str, list[float]]
                          ) -> tuple[list[tuple[str, str]], list[float]]:
    """Table 1's start and end poses, one joint at a time, segments of Table 1's length."""
    duration = times[1] - times[0]
    seq_times = [times[0] + k * duration for k in range(len(JOINTS) + 1)]
    overrides = [("planner.via_times", " ".join(repr(t) for t in seq_times))]
    for k, joint in enumerate(JOINTS):
        start, end = via[joint][0], via[joint][-1]
        values = [start] * (k + 1) + [end] * (len(JOINTS) - k)
        overrides.append((f"planner.{joint}.via", " ".join(repr(v) for v in values)))
    return overrides, seq_times


# -- analysis helpers ----------------------------------------------------------------------

def _window(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    eps = 1e-9 * max(1.0, abs(t1))
    return (t >= t0 - eps) & (t <= t1 + eps)


def _moving(via: dict[str, list[float]], k: int) -> list[str]:
    return [j for j in JOINTS if via[j][k + 1] != via[j][k]]


def _finish_time(run: Run, joint: str, t0: float, t1: float, target: float,
                 travel: float) -> float:
    """First time in [t0, t1] from which the joint stays within tolerance of its
    target and at rest (see FINISH_POS_TOL, FINISH_VEL_TOL); NaN if never."""
    m = _window(run.t, t0, t1)
    t = run.t[m]
    q, qd = run.col(f"{joint}.q")[m], run.col(f"{joint}.qd")[m]
    vmax = float(np.max(np.abs(run.col(f"planner.{joint}.qd")[m])))
    ok = (np.abs(q - target) <= FINISH_POS_TOL * abs(travel)) & (
        np.abs(qd) <= FINISH_VEL_TOL * vmax)
    bad = np.nonzero(~ok)[0]
    if len(bad) == 0:
        return float(t[0])
    if bad[-1] == len(ok) - 1:
        return math.nan
    return float(t[bad[-1] + 1])


Pose = tuple[Any, Any, Any]
"""(θ2 [rad], d3 [m], d1 [m]): the joints that move the arm's masses across the line
(floats or equally long arrays)."""


def _static_moment(params: dict[str, Any], pose: Pose) -> Any:
    """Gravity moment about the line of arm and hand at rest in ``pose`` [N·m].

    BodyTilt readme: at rest each point mass contributes −m g z, with
    z = z_base + d1 + r cos θ2, r = d3 − l_arm/2 for the arm's centre of mass and
    r = d3 for the hand. The vertical joint moves the hand along the line (the roll
    axis) and does not enter.
    """
    theta2, d3, d1 = pose
    g, z_base = params["body.g"], params["body.z_base"]
    r_arm = d3 - 0.5 * params["body.l_arm"]
    z_arm = z_base + d1 + r_arm * np.cos(theta2)
    z_hand = z_base + d1 + d3 * np.cos(theta2)
    return -g * (params["body.m_arm"] * z_arm + params["body.m_hand"] * z_hand)


def _body_stiffness(params: dict[str, Any]) -> float:
    """The body's own roll stiffness [N·m/rad]: ``K_body`` if given, else the hanging
    body's m_body g l_body plus the clamps' k_clamp (BodyTilt readme)."""
    return (params["body.K_body"] or params["body.m_body"] * params["body.g"]
            * params["body.l_body"] + params["body.k_clamp"])


def _body_inertia(params: dict[str, Any]) -> float:
    """The body's own roll inertia about the line [kg·m²]: ``I_body`` if given, else
    m_body (l_body² + r_gyration²) (parallel axis)."""
    return (params["body.I_body"] or params["body.m_body"]
            * (params["body.l_body"] ** 2 + params["body.r_gyration"] ** 2))


def _arm_at_rest(params: dict[str, Any], pose: Pose) -> tuple[Any, Any]:
    """The arm's share of the roll in ``pose`` at rest (BodyTilt readme): its inertia
    about the line Σ m (x² + z²) [kg·m²] and the restoring stiffness of its weight
    g Σ m (h_base − r sin θ2) [N·m/rad]."""
    theta2, d3, d1 = pose
    inertia = stiffness = 0.0
    for mass, r in ((params["body.m_arm"], d3 - 0.5 * params["body.l_arm"]),
                    (params["body.m_hand"], d3)):
        x = -params["body.h_base"] + r * np.sin(theta2)
        z = params["body.z_base"] + d1 + r * np.cos(theta2)
        inertia = inertia + mass * (x * x + z * z)
        stiffness = stiffness - mass * params["body.g"] * x
    return inertia, stiffness


def _static_roll(params: dict[str, Any], pose: Pose, pose0: Pose) -> Any:
    """Static roll φ [rad] = (ΣM(pose) − ΣM(pose0))/(K + K_arm(pose)) of the body
    trimmed in ``pose0``."""
    stiffness = _body_stiffness(params) + _arm_at_rest(params, pose)[1]
    return (_static_moment(params, pose) - _static_moment(params, pose0)) / stiffness


def _static_tilt(params: dict[str, Any], pose: Pose, pose0: Pose) -> Any:
    """Inclinometer reading [deg] at rest in ``pose``: slope + the static roll."""
    return params["body.slope_deg"] + np.degrees(_static_roll(params, pose, pose0))


def _pose(run: Run, time: float | None = None) -> Pose:
    """The drives' (θ2, d3, d1) at ``time``, or over the whole run if None."""
    names = ("rotation.q", "stretch.q", "lateral.q")
    if time is None:
        return tuple(run.col(n) for n in names)  # type: ignore[return-value]
    return tuple(run.at(n, time) for n in names)  # type: ignore[return-value]


def _via_pose(via: dict[str, list[float]], k: int) -> Pose:
    """Table 1's (θ2, d3, d1) at via point ``k``."""
    return via["rotation"][k], via["stretch"][k], via["lateral"][k]


def _g(x: float, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if x == 0:
        return "0"
    return f"{x:.{digits}g}"


def _f(x: float, decimals: int = 3) -> str:
    if isinstance(x, float) and math.isnan(x):
        return "–"
    return f"{x:.{decimals}f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    def cell(c: object) -> str:
        return str(c).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return lines + [""]


# -- open loop (eq. 19) ------------------------------------------------------------------------

@dataclass
class OpenLoopJoint:
    joint: str
    a: float          # K_M/P
    c: float          # -Q/P
    r_l: float        # -R/L
    ka_l: float       # -K_a/L
    u_l: float        # U/L
    eig: tuple[float, float]
    omega_ss: float
    i_ss: float
    omega_end: float
    i_end: float
    omega_3: float
    i_3: float
    err_omega: float
    err_i: float


def _open_loop_analysis(run: Run) -> list[OpenLoopJoint]:
    p = run.params
    out = []
    t = run.t
    for j in JOINTS:
        P, Q, K_M = p[f"{j}.P"], p[f"{j}.Q"], p[f"{j}.K_M"]
        K_a, R, L, U = p[f"{j}.K_a"], p[f"{j}.R"], p[f"{j}.L"], p[f"{j}.U"]
        A = np.array([[0.0, K_M / P], [-K_a / L, -R / L]])
        b = np.array([-Q / P, U / L])
        x_ss = -np.linalg.solve(A, b)
        # closed form from rest by eigen-decomposition (distinct eigenvalues):
        # x(t) = x_ss + V diag(e^{λt}) V⁻¹ (x0 − x_ss), x0 = 0
        lam, V = np.linalg.eig(A)
        w = np.linalg.solve(V, -x_ss)
        exact = (x_ss[:, None] + (V @ (w[:, None] * np.exp(np.outer(lam, t))))).real
        eig = sorted(float(v) for v in lam.real)
        omega, cur = run.col(f"{j}.omega"), run.col(f"{j}.i")
        i3 = int(np.argmin(np.abs(t - 3.0)))
        out.append(OpenLoopJoint(
            j, K_M / P, -Q / P, -R / L, -K_a / L, U / L, (eig[0], eig[1]),
            float(x_ss[0]), float(x_ss[1]), float(omega[-1]), float(cur[-1]),
            float(omega[i3]), float(cur[i3]),
            float(np.max(np.abs(omega - exact[0]))), float(np.max(np.abs(cur - exact[1])))))
    return out


# -- figures ---------------------------------------------------------------------------------------

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, metadata={"Software": None})
    _plt().close(fig)


def _fig_open_loop(run: Run, analysis: list[OpenLoopJoint], path: Path) -> None:
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex="col")
    t = run.t
    short = t <= 3.0 + 1e-9
    for j, res, color in zip(JOINTS, analysis, ("C0", "C1", "C2", "C3")):
        for col, mask in ((0, short), (1, slice(None))):
            axes[0, col].plot(t[mask], run.col(f"{j}.omega")[mask], color=color, label=j)
            axes[1, col].plot(t[mask], run.col(f"{j}.i")[mask], color=color, label=j)
            if col == 1:
                axes[0, col].axhline(res.omega_ss, color=color, ls=":", lw=1)
                axes[1, col].axhline(res.i_ss, color=color, ls=":", lw=1)
    axes[0, 0].set_title("0–3 s", fontsize=10)
    axes[0, 1].set_title(f"0–{run.stop_time:g} s (dotted: steady state of eq. (19))",
                         fontsize=10)
    for col in (0, 1):
        axes[0, col].set_ylabel("ω [rad/s]")
        axes[1, col].set_ylabel("i [A]")
        axes[1, col].set_xlabel("time [s]")
        for row in (0, 1):
            axes[row, col].grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Open loop, eq. (15)–(19) at U = 24 V (paper parameter set, JointMotor "
                 "in voltage mode)", fontsize=11)
    fig.tight_layout()
    _save(fig, path)


def _fig_trajectories(quintic: Run, cubic: Run, path: Path) -> None:
    plt = _plt()
    fig, axes = plt.subplots(3, 4, figsize=(14, 8), sharex=True)
    for c, j in enumerate(JOINTS):
        for r, (suffix, unit) in enumerate(zip(("q", "qd", "qdd"), UNITS[j])):
            ax = axes[r, c]
            ax.plot(quintic.t, quintic.col(f"planner.{j}.{suffix}"), label="quintic (5)")
            ax.plot(cubic.t, cubic.col(f"planner.{j}.{suffix}"), "--", label="cubic (3)")
            ax.set_ylabel(f"{SYMBOL[j]} {('', 'velocity', 'acceleration')[r]} [{unit}]",
                          fontsize=9)
            ax.grid(alpha=0.3)
        axes[0, c].set_title(j)
        axes[2, c].set_xlabel("time [s]")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Joint trajectories from Table 1 with eq. (24)/(28) (planner outputs)",
                 fontsize=11)
    fig.tight_layout()
    _save(fig, path)


def _fig_loads(quintic: Run, cubic: Run, path: Path) -> None:
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(12, 7.5), sharex=True)
    body = {"rotation": "body.load.rotation", "stretch": "body.load.stretch"}
    for ax, j in zip(axes.flat, JOINTS):
        ax.plot(quintic.t, quintic.col(f"{j}.force"), label="drive force, quintic")
        ax.plot(cubic.t, cubic.col(f"{j}.force"), "--", label="drive force, cubic")
        if j in body:
            ax.plot(quintic.t, quintic.col(body[j]), ":", color="k", lw=1.2,
                    label="gravity load (body), quintic")
        ax.set_ylabel(f"{j} force [{FORCE_UNIT[j]}]")
        ax.grid(alpha=0.3)
        twin = ax.twinx()
        twin.plot(quintic.t, quintic.col(f"{j}.q"), color="0.6", lw=0.8)
        twin.set_ylabel(f"{SYMBOL[j]} [{UNITS[j][0]}] (grey)", color="0.45")
        ax.set_title(j)
        ax.legend(fontsize=7, loc="upper left")
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Joint loads (analogue of the paper's Fig. 3): drive force K_M·i/k and "
                 "the body's gravity loads", fontsize=11)
    fig.tight_layout()
    _save(fig, path)


def _fig_end_effector(run: Run, times: list[float], path: Path) -> None:
    plt = _plt()
    fig = plt.figure(figsize=(13, 5.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    x, y, z = run.col("body.end.x"), run.col("body.end.y"), run.col("body.end.z")
    ax3.plot(z, y, x, color="C0")
    for tv in times:
        k = int(np.argmin(np.abs(run.t - tv)))
        ax3.scatter([z[k]], [y[k]], [x[k]], color="C3", s=18)
        ax3.text(z[k], y[k], x[k], f" {tv:g} s", fontsize=8)
    ax3.set_xlabel("Z lateral [m]")
    ax3.set_ylabel("Y longitudinal [m]")
    ax3.set_zlabel("X vertical [m]")
    ax3.set_title("end-effector path (cf. Fig. 4(a))", fontsize=10)
    ax = fig.add_subplot(1, 2, 2)
    ax.plot(run.t, x, label="X (vertical) = d3 sin θ2")
    ax.plot(run.t, y, label="Y (longitudinal) = d4")
    ax.plot(run.t, z, label="Z (lateral) = d1 + d3 cos θ2")
    for tv in times:
        ax.axvline(tv, color="0.8", lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("position [m]")
    ax.set_title("end-effector X/Y/Z (cf. Fig. 4(b)), quintic", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, path)


def _fig_tilt(quintic: Run, cubic: Run, times: list[float], alt: tuple[Run, Run],
              path: Path) -> None:
    """Top: the along-line reading body.tilt for both readings of which joint moves
    along the line; bottom: the cross-line reading body.tilt_cross (the roll) of the
    shipped reading with the static roll of the pose."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(11, 7.2), squeeze=False)
    shipped = int(quintic.params["body.along_line_joint"])
    top, bottom = axes[0, 0], axes[1, 0]
    for (q, c), colour, reading in (((quintic, cubic), "C0", shipped),
                                    (alt, "C2", 5 - shipped)):
        top.plot(c.t, c.col("body.tilt"), "--", color=colour, lw=1,
                 label=f"cubic, {ALONG_LINE[reading]}")
        top.plot(q.t, q.col("body.tilt"), color=colour, label=f"quintic, {ALONG_LINE[reading]}")
    bottom.plot(cubic.t, cubic.col("body.tilt_cross"), "--", color="C1", label="cubic")
    bottom.plot(quintic.t, quintic.col("body.tilt_cross"), color="C0", label="quintic")
    pose = _pose(quintic)
    static = _static_tilt(quintic.params, pose, tuple(c[0] for c in pose)) \
        - quintic.params["body.slope_deg"]
    bottom.plot(quintic.t, static, ":", color="k", lw=1,
                label="static roll of the pose (body formula), quintic")
    for ax, label, title in ((top, "along-line reading [deg]",
                              "body.tilt: slope + pitch (the paper's axis, Table 2)"),
                             (bottom, "cross-line reading [deg]",
                              f"body.tilt_cross: the roll, {ALONG_LINE[shipped]}")):
        for k in range(len(times) - 1):
            if k % 2 == 0:
                ax.axvspan(times[k], times[k + 1], color="0.93")
        ax.set_ylabel(label)
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="center right")
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle("Dual-axis inclinometer on the 10° line slope (cf. Table 2, Fig. 5), "
                 "Table 1 plan", fontsize=11)
    fig.tight_layout()
    _save(fig, path)


# -- report -------------------------------------------------------------------------------------

SECTIONS = (
    "## 1. Open loop: eq. (15)–(19) at 24 V",
    "## 2. Joint trajectories and errata E1–E6",
    "## 3. Joint loads (Fig. 3) against ADAMS and the motor capacities",
    "## 4. End-effector path (Fig. 4)",
    "## 5. Inclinometer range (Table 2) and finishing times",
    "## 6. Where our numbers differ from the paper's, and why",
)
FIGURES = ("open_loop.png", "trajectories.png", "joint_loads.png", "end_effector.png",
           "tilt.png")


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
    base = _effective_parameters(ssp_path, _settings())
    times, via = _plan(base)
    stop = times[-1] + (times[1] - times[0])
    quintic = _simulate(ssp_path, "quintic", stop_time=stop, overrides=(("planner.order", "5"),))
    cubic = _simulate(ssp_path, "cubic", stop_time=stop, overrides=(("planner.order", "3"),))
    seq: tuple[Run, Run] | None = None
    seq_overrides, seq_times = sequential_overrides(times, via)
    # The other reading of which joint moves along the line (body.along_line_joint).
    other = 5 - int(base["body.along_line_joint"])
    other_set = ("body.along_line_joint", str(other))
    alt: tuple[Run, Run] = tuple(  # type: ignore[assignment]
        _simulate(ssp_path, f"{name}, {ALONG_LINE[other]}", stop_time=stop,
                  overrides=(("planner.order", order), other_set), variables=TILT_VARIABLES)
        for name, order in (("quintic", "5"), ("cubic", "3")))
    alt_seq: tuple[Run, Run] | None = None
    if not quick:
        seq = tuple(_simulate(ssp_path, f"sequential {name}", stop_time=seq_times[-1],
                              overrides=[*seq_overrides, ("planner.order", order)],
                              variables=TILT_VARIABLES)
                    for name, order in (("quintic", "5"), ("cubic", "3")))  # type: ignore
        alt_seq = tuple(_simulate(ssp_path, f"sequential {name}, {ALONG_LINE[other]}",
                                  stop_time=seq_times[-1],
                                  overrides=[*seq_overrides, ("planner.order", order),
                                             other_set], variables=TILT_VARIABLES)
                        for name, order in (("quintic", "5"), ("cubic", "3")))  # type: ignore
    with _parameter_folder(ssp_path) as folder:
        paper_set = folder / "paper_openloop.ssv"
        open_loop, analysis = _run_open_loop(ssp_path, paper_set, quick)
        # The friction and balancers calibrated against ADAMS (docs/parameters.md).
        adams = _simulate(ssp_path, "adams", stop_time=stop,
                          overrides=(("planner.order", "5"),),
                          parameter_sets=(folder / "adams.ssv",),
                          variables=[f"{j}.force" for j in JOINTS])

    _fig_open_loop(open_loop, analysis, figures / FIGURES[0])
    _fig_trajectories(quintic, cubic, figures / FIGURES[1])
    _fig_loads(quintic, cubic, figures / FIGURES[2])
    _fig_end_effector(quintic, times, figures / FIGURES[3])
    _fig_tilt(quintic, cubic, times, alt, figures / FIGURES[4])

    lines = _header(ssp_path, quintic, cubic, seq, open_loop, quick)
    lines += _section_open_loop(open_loop, analysis, paper_set.name)
    lines += _section_trajectories(quintic, cubic, times, via)
    loads = _section_loads(quintic, cubic, adams, times)
    lines += loads[0]
    lines += _section_end_effector(quintic, times, via)
    table2 = _section_tilt(quintic, cubic, seq, times, via, seq_times, alt, alt_seq)
    lines += table2[0]
    lines += _section_discussion(quintic, cubic, analysis, loads[1], table2[1])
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
    params = _effective_parameters(ssp_path, _settings(parameter_sets=(paper_set,),
                                                       overrides=overrides))
    slowest = 0.0
    for j in JOINTS:
        P, K_M, K_a, R, L = (params[f"{j}.{n}"] for n in ("P", "K_M", "K_a", "R", "L"))
        eig = np.linalg.eigvals(np.array([[0.0, K_M / P], [-K_a / L, -R / L]])).real
        slowest = max(slowest, 1.0 / float(np.min(np.abs(eig))))
    horizon = 30.0 if quick else 10.0 * math.ceil(5.0 * slowest / 10.0)
    variables = [f"{j}.{v}" for j in JOINTS for v in ("omega", "i", "U_applied")]
    run = _simulate(ssp_path, "open loop", stop_time=horizon, step_size=0.01,
                    overrides=overrides, parameter_sets=(paper_set,), variables=variables)
    return run, _open_loop_analysis(run)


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
        rows.append([r.joint, f"{_g(pa)} / {_g(r.a)}", f"{_g(pc)} / {_g(r.c)}",
                     f"{_g(common['-R/L'])} / {_g(r.r_l)}",
                     f"{_g(common['-K_a/L'])} / {_g(r.ka_l)}",
                     f"{_g(common['U/L'])} / {_g(r.u_l)}",
                     f"{_g(r.eig[0])}, {_g(r.eig[1])}", _g(-1.0 / r.eig[1], 3)])
    lines.append("State matrices, *paper (printed) / ours (from the parameters the run used)*:")
    lines.append("")
    lines += _table(["joint", "K_M/P", "affine ω̇ term −Q/P", "−R/L", "−K_a/L", "U/L",
                     "eigenvalues [1/s]", "slowest τ [s]"], rows)
    rows = []
    for r in analysis:
        rows.append([r.joint, _g(r.omega_3, 5), _g(r.i_3, 5), _g(r.omega_ss, 6),
                     _g(r.omega_end, 6), _g(r.i_ss, 6), _g(r.i_end, 4),
                     f"{_g(r.err_omega, 2)} / {_g(r.err_i, 2)}"])
    lines.append(
        "Steady state of eq. (19): `i_ss = Q/K_M`, `ω_ss = (U − R·i_ss)/K_a` (the paper "
        f"gives no numbers for it). *Ours* at 3 s and at the end of the run "
        f"({run.stop_time:g} s ≈ 5× the slowest time constant):")
    lines.append("")
    lines += _table(["joint", "ω(3 s) [rad/s]", "i(3 s) [A]", "ω_ss formula",
                     f"ω({run.stop_time:g} s) sim", "i_ss formula [A]",
                     f"i({run.stop_time:g} s) sim", "max |sim − closed form| ω / i"], rows)
    worst = max(max(r.err_omega, r.err_i) for r in analysis)
    lines.append(
        f"The FMU reproduces the closed-form solution of eq. (19) to {_g(worst, 2)} "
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
        for j in _moving(via, k):
            d = via[j][k + 1] - via[j][k]
            a, b, c = 6 * d / T**5, -15 * d / T**4, 10 * d / T**3
            m = _window(quintic.t, times[k], times[k + 1])
            tt = quintic.t[m] - times[k]
            poly = via[j][k] + c * tt**3 + b * tt**4 + a * tt**5
            err = float(np.max(np.abs(quintic.col(f"planner.{j}.q")[m] - poly)))
            end = quintic.at(f"planner.{j}.q", times[k + 1])
            rows.append([j, f"{times[k]:g}–{times[k + 1]:g}", _g(via[j][k], 6), _g(a, 5),
                         _g(b, 5), _g(c, 5), f"{_g(end, 7)} ({_g(via[j][k + 1], 7)})",
                         _g(err, 2),
                         _g(float(np.max(np.abs(quintic.col(f"{j}.q")[m]
                                                - quintic.col(f"planner.{j}.q")[m]))), 2)])
    lines += _table(["joint", "segment [s]", "q0", "a", "b", "c",
                     "planner q at end (Table 1)", "max |planner − poly|",
                     "max |drive q − planner q|"], rows)
    rows = []
    checks = (("rotation", times[1]), ("stretch", times[1]), ("stretch", times[2]),
              ("lateral", times[2]), ("vertical", times[3]))
    for j, tc in checks:
        scale = 1.0 if j == "rotation" else 1e-3
        unit = "rad" if j == "rotation" else "m"
        printed = _printed_eq29_32(j, tc - 1e-12) * scale
        k = max(i for i, tv in enumerate(times) if tv <= tc + 1e-9)
        rows.append([j, f"{tc:g} s", f"{_g(printed, 6)} {unit}", f"{_g(via[j][k], 6)} {unit}",
                     f"{_g(quintic.at(f'planner.{j}.q', tc), 6)} {unit}"])
    lines.append("Printed eq. (29)–(32) evaluated just before their switch times (prismatic "
                 "values in mm → m, E1) against Table 1 and our planner:")
    lines.append("")
    lines += _table(["joint", "t", "printed eq. (29)–(32)", "Table 1", "ours (planner)"], rows)
    lines.append(
        "Peak planned speeds and accelerations (quintic / cubic), from the planner outputs:")
    lines.append("")
    rows = []
    for j in JOINTS:
        rows.append([j, f"{_g(np.max(np.abs(quintic.col(f'planner.{j}.qd'))))} / "
                        f"{_g(np.max(np.abs(cubic.col(f'planner.{j}.qd'))))} {UNITS[j][1]}",
                     f"{_g(np.max(np.abs(quintic.col(f'planner.{j}.qdd'))))} / "
                     f"{_g(np.max(np.abs(cubic.col(f'planner.{j}.qdd'))))} {UNITS[j][2]}"])
    lines += _table(["joint", "peak |q̇|", "peak |q̈|"], rows)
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
        rows.append([j, f"{_g(jerk_q, 3)} / {_g(jerk_c, 3)} {UNITS[j][0]}/s³",
                     f"{_g(copper_q, 4)} / {_g(copper_c, 4)} J",
                     f"{_g(drawn_q, 4)} / {_g(drawn_c, 4)} J"])
    lines += _table(["joint", "peak |jerk| of the joint", "copper loss", "electrical energy"],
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
            j, f"{_g(peaks[0][0])} at {peaks[0][1]:.2f} s ({SYMBOL[j]} = "
            f"{_g(peaks[0][2], 3)} {UNITS[j][0]})",
            _g(peaks[1][0]), f"{_g(adams)} {FORCE_UNIT[j]}",
            f"{_g(tau_q)} / {_g(tau_c)}", _g(cap), f"{100 * max(tau_q, tau_c) / cap:.0f} %",
            f"{_g(u_q, 3)} / {_g(u_c, 3)}"])
    lines += _table(["joint", "ours: peak |force|, quintic", "ours: cubic",
                     "paper: ADAMS peak", "ours: peak motor torque K_M·i [N·m] q / c",
                     "paper: motor capacity [N·m]", "ours: use of capacity",
                     "ours: peak |U| over every servo sample [V] q / c"], rows)
    lines.append(
        "The physical set has no friction and no balancer (the paper gives neither). The "
        "`adams` set (`docs/parameters.md`) is their calibration against the ADAMS peaks: "
        "one Coulomb coefficient `friction_mu` = "
        f"{_g(calibrated.params['lateral.friction_mu'], 2)} of the guides' normal forces "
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
        rows.append([j, f"{_g(plain)} {FORCE_UNIT[j]}", f"{_g(fitted)} {FORCE_UNIT[j]}",
                     f"{_g(adams_peak)} {FORCE_UNIT[j]}",
                     f"{100 * (fitted / adams_peak - 1):+.1f} %"])
    lines += _table(["joint", "ours: physical set", "ours: `adams` set", "paper: ADAMS peak",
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
        f"{_g(r['at0'], 2)} N·m at 0 s and {_g(r['at5'], 2)} N·m at 5 s (arm vertical) and "
        f"peaks at {_g(r['peak'])} N·m at t = {r['t']:.2f} s, θ2 = {_g(r['theta'], 3)} rad "
        f"({math.degrees(r['theta']):.1f}°, arm nearly horizontal; the peak sits a little "
        "past horizontal because the stretch is still extending). The stretch's gravity "
        f"load is (m2 + m2*)·g·sin θ2 (largest deviation from that sine "
        f"{_g(sin_fit, 2)} N), peak {_g(facts['stretch_load_peak'])} N with the arm "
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
        m = _window(run.t, times[k], times[k + 1])
        spans = [float(np.ptp(run.col(f"body.end.{a}")[m])) for a in "xyz"]
        rows.append([f"{times[k]:g}–{times[k + 1]:g} s", ", ".join(_moving(via, k)),
                     *[_g(s, 4) + " m" for s in spans]])
    m = _window(run.t, times[-1], run.stop_time)
    if run.stop_time > times[-1]:
        spans = [float(np.ptp(run.col(f"body.end.{a}")[m])) for a in "xyz"]
        rows.append([f"{times[-1]:g}–{run.stop_time:g} s", "(rest)",
                     *[_g(s, 2) + " m" for s in spans]])
    lines += _table(["segment", "moving joints", "ΔX", "ΔY", "ΔZ"], rows)
    m0 = _window(run.t, times[0], times[1])
    z = run.col("body.end.z")[m0]
    t0 = run.t[m0]
    kz = int(np.argmax(z))
    z_rise_fall = z[kz] > z[0] and z[kz] > z[-1] and 0 < kz < len(z) - 1
    m1 = _window(run.t, times[1], times[2])
    dz1 = float(run.col("body.end.z")[m1][-1] - run.col("body.end.z")[m1][0])
    y = run.col("body.end.y")
    before = _window(run.t, times[0], times[2])
    y_fixed = float(np.ptp(y[before]))
    m2 = _window(run.t, times[2], times[3])
    dy2 = float(y[m2][-1] - y[m2][0])
    x = run.col("body.end.x")
    after = run.t >= times[1]
    rows = [
        ["0–5 s: X changes", f"X from {_g(float(x[m0][0]), 4)} to {_g(float(x[m0][-1]), 4)} m; "
         f"after 5 s within {_g(float(np.ptp(x[after])), 2)} m", "yes" if np.ptp(x[m0]) > 0.1
         and np.ptp(x[after]) < 1e-4 else "no"],
        ["0–5 s: Z first rises, then falls", f"Z {_g(float(z[0]), 3)} → max "
         f"{_g(float(z[kz]), 4)} m at {t0[kz]:.2f} s → {_g(float(z[-1]), 3)} m",
         "yes" if z_rise_fall else "no"],
        ["5–10 s: Z rises", f"ΔZ = {_g(dz1, 4)} m (lateral travel "
         f"{_g(via['lateral'][2] - via['lateral'][1], 4)} m)", "yes" if dz1 > 0 else "no"],
        ["10–15 s: Y changes (only then)", f"ΔY = {_g(dy2, 4)} m; Y within "
         f"{_g(y_fixed, 2)} m during 0–10 s", "yes" if abs(dy2) > 0.1 and y_fixed < 1e-6
         else "no"],
        ["first 10 s: small jitter in Y (CoM motion, ADAMS)", f"Y varies by {_g(y_fixed, 2)} m",
         "not reproduced: Y = d4 exactly; the body only rolls about the line (Y) and its "
         "roll does not feed back into the kinematics"],
    ]
    lines.append("The paper's description of Fig. 4(b) against ours:")
    lines.append("")
    lines += _table(["paper", "ours", "agrees"], rows)
    lines += [f"![end effector](figures/{FIGURES[3]})", ""]
    return lines


def _tilt_range(run: Run, t0: float, t1: float, column: str = "body.tilt"
                ) -> tuple[float, float]:
    m = _window(run.t, t0, t1)
    tilt = run.col(column)[m]
    return float(tilt.min()), float(tilt.max())


def _span(low: float, high: float, decimals: int = 3) -> str:
    return f"{_f(low, decimals)} … {_f(high, decimals)} ({_g(high - low, 3)})"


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


def _section_tilt(quintic: Run, cubic: Run, seq: tuple[Run, Run] | None, times: list[float],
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
        f"({_g(slope)}°) + ψ along the line and `body.tilt_cross` = φ across it, each "
        f"through a {_g(p['body.T_sensor'])} s lag (resolution "
        f"{_g(p['body.sensor_resolution'])}°, noise {_g(p['body.sensor_noise'])}° in the "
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
        moving = _moving(via, k)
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
    lines += _table(header, rows)
    if seq is not None and alt_seq is not None:
        rows = _sequential_rows(seq_times, paper, [runs for _, _, runs in readings])
        lines.append(
            "The same for a sequential variant of the same poses (each joint alone for "
            "one segment, in the order the paper's field test describes: rotate back, then "
            "extend, then lateral, then vertical), which attributes the rotation and the "
            "stretch separately:")
        lines.append("")
        lines += _table(header, rows)
    else:
        lines += ["Sequential variant: *skipped (quick mode)*.", ""]
    pitch = math.sqrt((p["body.K_pitch"] or p["body.m_body"] * p["body.g"] * p["body.l_body"]
                       + p["body.k_pitch_wheels"])
                      / (p["body.I_pitch"] or p["body.m_body"]
                         * (p["body.l_body"] ** 2 + p["body.r_gyration_pitch"] ** 2)))
    lines.append(
        f"The along-line reading stays within hundredths of a degree of the slope in both "
        f"readings: the wheel base holds the pitch (`k_pitch_wheels` = "
        f"{_g(p['body.k_pitch_wheels'])} N·m/rad beyond gravity, the body alone at "
        f"{_g(pitch / (2 * math.pi), 3)} Hz; docs/parameters.md), so at the paper's 1° "
        "resolution every row would read 10, as the paper's stretch, lateral and vertical "
        "rows do; the paper's rotation rows (7 ~ 12, 9 ~ 11) need a pitch support about as "
        "soft as gravity alone (`k_pitch_wheels` = 0, a body pivoting on one wheel) with "
        "d1 along the line. "
        f"The paper's row \"{PAPER['table2'][2][0]}\" ({PAPER['table2'][2][1]} vs "
        f"{PAPER['table2'][2][2]}) is an impact of the walking wheels on the line hardware, "
        "not an arm motion; it is outside the model.")
    lines.append("")

    # The cross-line reading (the roll) of the shipped reading, with the static roll.
    pose0 = _via_pose(via, 0)

    def static_roll(run: Run) -> Any:
        return _static_tilt(run.params, _pose(run), pose0) - slope

    static_all = static_roll(quintic)

    def static_range(t0: float, t1: float) -> tuple[float, float]:
        m = _window(quintic.t, t0, t1)
        return float(np.min(static_all[m])), float(np.max(static_all[m]))

    rows = []
    cross = "body.tilt_cross"
    for k in range(len(times) - 1):
        moving = _moving(via, k)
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
    lines += _table(["segment", "action", "ours: cubic", "ours: quintic",
                     "ours: quintic range smaller", "ours: static roll of the pose"], rows)
    if seq is not None:
        rows = []
        seq_static = static_roll(seq[0])
        for k, joint in enumerate(JOINTS):
            t0, t1 = seq_times[k], seq_times[k + 1]
            qmin, qmax = _tilt_range(seq[0], t0, t1, cross)
            cmin, cmax = _tilt_range(seq[1], t0, t1, cross)
            m = _window(seq[0].t, t0, t1)
            smin, smax = float(np.min(seq_static[m])), float(np.max(seq_static[m]))
            facts["sequential"].append((joint, qmax - qmin, cmax - cmin, smax - smin))
            rows.append([f"{t0:g}–{t1:g} s", joint, _span(cmin, cmax), _span(qmin, qmax),
                         "yes" if qmax - qmin < cmax - cmin else "**no**",
                         _span(smin, smax)])
        lines.append("The cross-line reading in the sequential variant:")
        lines.append("")
        lines += _table(["segment", "action", "ours: cubic", "ours: quintic",
                         "ours: quintic range smaller", "ours: static roll of the pose"],
                        rows)
    rows = []
    facts["static"] = []
    rest_times = times[1:] + ([quintic.stop_time] if quintic.stop_time > times[-1] else [])
    for tv in rest_times:
        k = min(len(times) - 1, max(i for i, t in enumerate(times) if t <= tv + 1e-9))
        expect = _static_tilt(p, _via_pose(via, k), pose0) - slope
        facts["static"].append((tv, expect))
        rows.append([f"{tv:g} s", f"{_f(via['rotation'][k], 4)}, {_f(via['stretch'][k], 4)}, "
                     f"{_f(via['lateral'][k], 4)}", _f(expect, 4),
                     _f(quintic.at(cross, tv), 4), _f(cubic.at(cross, tv), 4)])
    lines.append(
        "Cross-line reading at the rest points against the static roll of the body model "
        "(BodyTilt readme): at rest only gravity acts, M = −g Σ m z with z = z_base + d1 + "
        "r cos θ2 (r = d3 − l_arm/2 for the arm's centre of mass, d3 for the hand), and "
        "the static roll is φ = (M(pose) − M(initial pose))/(K + K_arm), K the hanging "
        "body's roll stiffness and K_arm that of the masses' weight at their depth. With "
        "the arm vertical (θ2 = ±π/2, every Table-1 via point) only the lateral joint d1 "
        "moves the masses across the line, so only the lateral travel leaves a lasting "
        "roll. The rows at the end of a segment still contain the ring-down of its "
        f"motion. At 0 s both read {_f(quintic.at(cross, 0.0), 4)}° (the body is trimmed "
        "in the initial pose):")
    lines.append("")
    lines += _table(["t", "Table-1 pose θ2, d3, d1", "static roll [deg]",
                     "ours: quintic", "ours: cubic"], rows)
    rows = []
    finish: dict[str, list[float]] = {"quintic": [], "cubic": []}
    for k in range(len(times) - 1):
        moving = _moving(via, k)
        cells = []
        for name, run in (("quintic", quintic), ("cubic", cubic)):
            ft = max(_finish_time(run, j, times[k], times[k + 1], via[j][k + 1],
                                  via[j][k + 1] - via[j][k]) for j in moving)
            finish[name].append(ft)
            cells.append(_f(ft, 3))
        rows.append([f"{times[k]:g}–{times[k + 1]:g} s", " + ".join(moving), *cells,
                     _f(finish["cubic"][-1] - finish["quintic"][-1], 3)])
    facts["finish"] = finish
    lines.append(
        "Finishing time of each action, ours: the first time from which every moving "
        f"joint (drive output) stays within {FINISH_POS_TOL:g} of its travel from the "
        f"target and below {FINISH_VEL_TOL:g} of the action's peak planned speed, read at "
        f"the communication points (every {quintic.step_size:g} s, the resolution of these "
        "times). The paper states only that the quintic plan takes less time; the nominal "
        "segment ends are the same (Table 1) for both:")
    lines.append("")
    lines += _table(["segment", "action", "quintic [s]", "cubic [s]", "cubic − quintic [s]"],
                    rows)
    lines += [f"![tilt](figures/{FIGURES[4]})", ""]
    return lines, facts


def _section_discussion(quintic: Run, cubic: Run, analysis: list[OpenLoopJoint],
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
        f"**Loads (§3).** Our rotation load peaks at {_g(loads['rotation']['peak_q'])} N·m, "
        f"{_g(ratio, 3)}× the paper's ADAMS {_g(loads['rotation']['adams'])} N·m. Ours is "
        "the static moment of arm 2 and hand 2 (the paper's 4 kg + 1 kg) about the rotation "
        f"axis with the arm horizontal (d3 = {_g(r['d3'], 3)} m there); the ADAMS value "
        f"would need the 5 kg to sit {_g(lever * 1e3, 2)} mm from the axis, so the paper's "
        "ADAMS model must be counterbalanced or have a different geometry, which it does "
        "not publish. Our stretch load is the weight component along the arm, up to "
        f"{_g(loads['stretch_load_peak'])} N with the arm vertical, against ADAMS "
        f"{_g(loads['stretch']['adams'])} N, which the paper says is mainly *friction*. Our "
        "lateral and vertical drives feel only inertia in the physical set (no friction), "
        f"{_g(loads['lateral']['peak_q'], 3)} N and {_g(loads['vertical']['peak_q'], 3)} N, "
        f"against ADAMS {_g(loads['lateral']['adams'])} N and "
        f"{_g(loads['vertical']['adams'])} N, which the paper attributes to friction and "
        "to coupling from the rotation and stretch; the `adams` set's friction reproduces "
        f"them ({_g(loads['lateral']['own_adams'], 4)} N and "
        f"{_g(loads['vertical']['own_adams'], 4)} N) with one effective coefficient. "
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
ROBUSTNESS_TABLE = Path(__file__).resolve().parents[1] / "docs" / "studies" / "robustness.csv"


def _robustness_answer() -> str:
    """How far the agreement holds beyond our one body: the robustness study's
    probabilities per action, as sentences (empty without the table)."""
    import csv

    if not ROBUSTNESS_TABLE.is_file():
        return ""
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
MOTION_TIME_TABLE = Path(__file__).resolve().parents[1] / "docs" / "studies" / "motion-time.csv"


def _motion_time_answer(drive: str = "λ 50, L 100 mH") -> str:
    """The study's shortest feasible T per segment and plan on the shipped drive, as a
    clause (empty without the table)."""
    import csv

    if not MOTION_TIME_TABLE.is_file():
        return ""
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
    start = tuple(_floats(p[f"planner.{j}.via"])[0] for j in ("rotation", "stretch", "lateral"))
    arm_inertia, arm_stiffness = _arm_at_rest(p, start)  # type: ignore[arg-type]
    inertia, stiffness = _body_inertia(p) + arm_inertia, _body_stiffness(p) + arm_stiffness
    freq = math.sqrt(stiffness / inertia) / (2 * math.pi)
    zeta = p["body.c_body"] / (2 * math.sqrt(stiffness * inertia))
    lines: list[str] = []

    def span(c: Any, k: int) -> str:
        lo, hi = c[k]
        return f"{_f(lo, 2)}–{_f(hi, 2)}°"

    along = tilt["along"]
    shipped = int(p["body.along_line_joint"])
    text = "**Tilt magnitudes (§5).** "
    widest = {r: max(along[r], key=lambda c: c[2]) for r in along}
    text += (
        "The paper's inclinometer is the along-line axis (it reads the 10° slope). Ours "
        "along the line, `body.tilt`, moves by at most "
        + " and ".join(f"{_g(widest[r][2], 2)}° ({ALONG_LINE[r]}, {' + '.join(widest[r][0])}, "
                       "cubic)" for r in along)
        + f", against the paper's {paper['rotation'][1]}° and {paper['rotation'][2]}° for "
        "the rotation: the shipped wheel base holds the pitch, so at the paper's 1° "
        "resolution all our rows read 10 — as the paper's stretch, lateral and vertical "
        "rows do, but not its rotation rows. ")
    if rot is not None:
        k_rot = comb.index(rot)
        times = _plan(p)[0]
        reach = float(np.max(np.abs(quintic.col("body.end.z")[
            _window(quintic.t, times[k_rot], times[k_rot + 1])])))
        text += (
            f"Our roll, the cross-line reading `body.tilt_cross` ({ALONG_LINE[shipped]}), "
            f"swings by degrees: in the rotation segment {span(rot, 5)} (cubic) and "
            f"{span(rot, 4)} (quintic)")
        if lat is not None:
            text += f", in the lateral segment {span(lat, 5)} and {span(lat, 4)}"
        text += (
            " — arm and hand "
            f"({_g(p['body.m_arm'] + p['body.m_hand'])} kg) swinging out to the side, the "
            f"hand up to {_g(reach, 2)} m to the side of its base, roll the body "
            f"(K = {_g(_body_stiffness(p))} N·m/rad); {_g(rot[3], 3)}° of the "
            f"{_g(rot[1], 3)}° rotation range (quintic) is the quasi-static lever of the "
            "masses across the line. A body that pitched as much would need a pitch support "
            "about as soft as gravity (`k_pitch_wheels` = 0, pivoting on one wheel) with "
            "d1 along the line, where the arm's plane contains the line. ")
    text += (
        "The paper gives no model of the robot body; ours is the documented 2-DOF "
        "pendulum of the BodyTilt FMU: a body of "
        f"{_g(p['body.m_body'])} kg hanging with its centre of mass "
        f"{_g(p['body.l_body'])} m below the line, rolling (I = {_g(_body_inertia(p))} kg·m², "
        f"K = {_g(_body_stiffness(p))} N·m/rad; with arm and hand turning with it "
        f"{_g(inertia, 3)} kg·m² and {_g(stiffness, 4)} N·m/rad in the start pose: "
        f"{_g(freq, 2)} Hz, damping ratio {_g(zeta, 2)}) and pitching against gravity and "
        f"the wheel base ({_g(p['body.k_pitch_wheels'])} N·m/rad); arm base "
        f"{_g(p['body.h_base'])} m below the line"
        + (" and right under it" if p["body.z_base"] == 0 else
           f" and {_g(p['body.z_base'])} m to its side")
        + ". All body parameters are in "
        "`parameters/physical/body.ssv` for studies.")
    lines += [text, ""]

    static = tilt["static"]
    if lat is not None and static:
        k_lat = comb.index(lat)
        lateral_via = _plan(p)[1]["lateral"]
        travel = lateral_via[k_lat + 1] - lateral_via[k_lat]
        t_end = static[k_lat][0]
        shift = static[k_lat][1]
        t_last = static[-1][0]
        lines += [
            "**The lateral move's lasting shift.** At rest with the arm vertical only the "
            f"lateral joint moves the masses sideways; with {ALONG_LINE[shipped]} the lateral "
            f"travel of Table 1 ({_g(p['body.m_arm'] + p['body.m_hand'])} kg moved "
            f"{_g(travel, 3)} m) leaves a static roll of {_f(shift, 3)}° (formula in §5); "
            f"the cross-line reading is {_f(quintic.at('body.tilt_cross', t_end), 3)}° at "
            f"{t_end:g} s and {_f(quintic.at('body.tilt_cross', t_last), 3)}° at "
            f"{t_last:g} s. The body is trimmed in the initial pose and nothing re-balances "
            "it. The along-line reading does not see it "
            f"({_f(quintic.at('body.tilt', t_end), 3)}° at {t_end:g} s), which agrees with "
            f"the paper's lateral row ({paper['lateral'][1]}° / {paper['lateral'][2]}°) "
            "staying at the slope.", ""]
    if ver is not None:
        k_ver = comb.index(ver)
        own = along[shipped][k_ver]
        lines += [
            "**Vertical joint.** "
            + ("It moves the hand along the line and pitches the body: "
               if shipped == 4 else "It moves the hand across the line and rolls the body; ")
            + f"its along-line range is {_g(own[2], 2)}° cubic, {_g(own[1], 2)}° quintic. The "
            f"paper measured {paper['vertical'][1]}° and {paper['vertical'][2]}°: at its 1° "
            "resolution a reading that crosses 10.5° shows 10 ~ 11.", ""]

    smaller = [c for c in comb if c[1] < c[2]]
    text = ("**Quintic vs cubic (§5).** The paper's qualitative claim is a smaller tilt "
            "range with the quintic plan for every arm action. Along the line ours agrees in "
            + " and ".join(f"{sum(c[1] < c[2] for c in along[r])} of {len(along[r])} "
                           f"Table-1 segments ({ALONG_LINE[r]})" for r in along)
            + ", with ranges of hundredths of a degree. Across the line (the roll) ")
    text += (f"it agrees in {len(smaller)} of {len(comb)} Table-1 segments: "
             + "; ".join(f"{' + '.join(c[0])} {_g(c[1], 4 if c[1] > 1 else 2)}° quintic "
                         f"vs {_g(c[2], 4 if c[2] > 1 else 2)}° cubic" for c in comb) + ". ")
    text += (
        "The mechanism: the body rolls under the lateral (Z) accelerations of the masses "
        "(the x·z̈ term); the arm is vertical at the start and end of the rotation, so the "
        "cubic's acceleration jumps there are lateral and kick the body, as do those of "
        "the lateral joint, whereas the quintic's acceleration starts and ends at zero. "
        "The differences are small ("
        + ", ".join(f"{_g(c[2] - c[1], 2)}° for {' + '.join(c[0])}" for c in comb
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
                 + "; ".join(f"{s[0]} {_g(s[1], 4 if s[1] > 1 else 2)}° vs "
                             f"{_g(s[2], 4 if s[2] > 1 else 2)}°" for s in seq)
                 + ").")
    text += _robustness_answer()
    lines += [text, ""]
    return lines
