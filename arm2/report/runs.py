"""The report's runs and the analysis of their results: the paper's quoted numbers, the co-
simulations with the parameters each used, the static checks (moments, stiffness, roll
and tilt of a pose), the open-loop check of eq. (19), the formatting of numbers and
tables."""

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


#: The report's section headings and figure files, in order.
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


def printed_eq29_32(joint: str, t: float) -> float:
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


def effective_parameters(ssp_path: Path, settings: Any) -> dict[str, Any]:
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


def simulate(ssp_path: Path, label: str, *, stop_time: float, step_size: float | None = None,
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
               effective_parameters(ssp_path, settings))


@contextlib.contextmanager
def parameter_folder(ssp_path: Path) -> Iterator[Path]:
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


def as_floats(text: str) -> list[float]:
    return [float(x) for x in str(text).replace(",", " ").split()]


def plan_of(params: dict[str, Any]) -> tuple[list[float], dict[str, list[float]]]:
    times = as_floats(params["planner.via_times"])
    via = {j: as_floats(params[f"planner.{j}.via"]) for j in JOINTS}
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


def in_window(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    eps = 1e-9 * max(1.0, abs(t1))
    return (t >= t0 - eps) & (t <= t1 + eps)


def moving_of(via: dict[str, list[float]], k: int) -> list[str]:
    return [j for j in JOINTS if via[j][k + 1] != via[j][k]]


def finish_time(run: Run, joint: str, t0: float, t1: float, target: float,
                 travel: float) -> float:
    """First time in [t0, t1] from which the joint stays within tolerance of its
    target and at rest (see FINISH_POS_TOL, FINISH_VEL_TOL); NaN if never."""
    m = in_window(run.t, t0, t1)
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


def body_stiffness(params: dict[str, Any]) -> float:
    """The body's own roll stiffness [N·m/rad]: ``K_body`` if given, else the hanging
    body's m_body g l_body plus the clamps' k_clamp (BodyTilt readme)."""
    return (params["body.K_body"] or params["body.m_body"] * params["body.g"]
            * params["body.l_body"] + params["body.k_clamp"])


def body_inertia(params: dict[str, Any]) -> float:
    """The body's own roll inertia about the line [kg·m²]: ``I_body`` if given, else
    m_body (l_body² + r_gyration²) (parallel axis)."""
    return (params["body.I_body"] or params["body.m_body"]
            * (params["body.l_body"] ** 2 + params["body.r_gyration"] ** 2))


def arm_at_rest(params: dict[str, Any], pose: Pose) -> tuple[Any, Any]:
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
    stiffness = body_stiffness(params) + arm_at_rest(params, pose)[1]
    return (_static_moment(params, pose) - _static_moment(params, pose0)) / stiffness


def static_tilt(params: dict[str, Any], pose: Pose, pose0: Pose) -> Any:
    """Inclinometer reading [deg] at rest in ``pose``: slope + the static roll."""
    return params["body.slope_deg"] + np.degrees(_static_roll(params, pose, pose0))


def pose_at(run: Run, time: float | None = None) -> Pose:
    """The drives' (θ2, d3, d1) at ``time``, or over the whole run if None."""
    names = ("rotation.q", "stretch.q", "lateral.q")
    if time is None:
        return tuple(run.col(n) for n in names)  # type: ignore[return-value]
    return tuple(run.at(n, time) for n in names)  # type: ignore[return-value]


def via_pose(via: dict[str, list[float]], k: int) -> Pose:
    """Table 1's (θ2, d3, d1) at via point ``k``."""
    return via["rotation"][k], via["stretch"][k], via["lateral"][k]


def num(x: float, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if x == 0:
        return "0"
    return f"{x:.{digits}g}"


def dec(x: float, decimals: int = 3) -> str:
    if isinstance(x, float) and math.isnan(x):
        return "–"
    return f"{x:.{decimals}f}"


def md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    def cell(c: object) -> str:
        return str(c).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return lines + [""]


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


def open_loop_analysis(run: Run) -> list[OpenLoopJoint]:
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
