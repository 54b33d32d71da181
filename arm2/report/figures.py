"""The report's figures (matplotlib, Agg): the open-loop check, the trajectories, the
joint loads, the end effector, the tilt."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .runs import (
    ALONG_LINE,
    FORCE_UNIT,
    JOINTS,
    SYMBOL,
    UNITS,
    OpenLoopJoint,
    Run,
    pose_at,
    static_tilt,
)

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


def fig_open_loop(run: Run, analysis: list[OpenLoopJoint], path: Path) -> None:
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


def fig_trajectories(quintic: Run, cubic: Run, path: Path) -> None:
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


def fig_loads(quintic: Run, cubic: Run, path: Path) -> None:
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


def fig_end_effector(run: Run, times: list[float], path: Path) -> None:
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


def fig_tilt(quintic: Run, cubic: Run, times: list[float], alt: tuple[Run, Run],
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
    pose = pose_at(quintic)
    static = static_tilt(quintic.params, pose, tuple(c[0] for c in pose)) \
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
