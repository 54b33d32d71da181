"""Independent reference data for the JointMotor FMU (numpy/scipy, not the FMU code).

Writes beside this file, in the FMI cross-check layout:

* ``JointMotor_in.csv`` / ``JointMotor_ref.csv`` / ``JointMotor_ref.opt`` — voltage
  mode, the paper's eq. (15)-(19) with the SPEC's ``paper`` parameter set: each of the
  four joints driven open loop by U = 24 V from rest. The solution at time t is
  ``expm(M t) z0`` of the augmented affine system, evaluated directly at every output
  time (no time stepping), with ``scipy.linalg.expm``.
* ``JointMotor_servo_in.csv`` / ``JointMotor_servo_ref.csv`` — servo mode of the
  rotation joint (``physical`` set) tracking Table 1's first quintic segment: a
  sampled-data simulation written here from the drive's specification (readme.md):
  control law at every sample instant, zero-order hold, plant stepped by scipy's
  expm. The reference signals are sampled exactly at the sample instants.

Run ``python fmus/joint_motor/make_reference.py``; the output is deterministic.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.linalg import expm

HERE = Path(__file__).resolve().parent

# SPEC §3 E4, set `paper`: reproduces eq. (15)-(19) as printed.
PAPER_SET: dict[str, dict[str, float]] = {
    "rotation": {"P": 1.0 / 0.91, "Q": 0.0, "k": 1.0},
    "stretch": {"P": 5.0, "Q": -19.6, "k": 2.5},
    "lateral": {"P": 12.5, "Q": 0.0, "k": 2.5},
    "vertical": {"P": 2.5, "Q": 0.0, "k": 2.5},
}
MOTOR = {"K_M": 1.0, "K_a": 0.5, "R": 1.0, "L": 0.1}
U_PAPER = 24.0
STOP_TIME = 3.0
OUTPUT_STEP = 0.01

# Servo reference: rotation joint, `physical` set (direct drive, P = J = 1.105 kg·m²).
SERVO = {"P": 1.105, "Q": 0.0, "k": 1.0, "U_max": 24.0, "bandwidth": 50.0,
         "control_period": 1e-3, **MOTOR}
SERVO_SEGMENT = (0.0, 5.0, -math.pi / 2, math.pi / 2)  # t0, tf, q0, qf
SERVO_STOP = 6.0
SERVO_TAU_LOAD = 0.0


def open_loop(P: float, Q: float, times: np.ndarray, u: float = U_PAPER) -> np.ndarray:
    """θ, ω, i [rad, rad/s, A] at ``times`` for constant voltage ``u`` from rest.

    The state z = [θ, ω, i, 1] obeys dz/dt = M z, so z(t) = expm(M t) z(0).
    """
    km, ka, r, L = MOTOR["K_M"], MOTOR["K_a"], MOTOR["R"], MOTOR["L"]
    m = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, km / P, -Q / P],
        [0.0, -ka / L, -r / L, u / L],
        [0.0, 0.0, 0.0, 0.0],
    ])
    z0 = np.array([0.0, 0.0, 0.0, 1.0])
    return np.array([(expm(m * t) @ z0)[:3] for t in times])


def quintic(t: np.ndarray, t0: float, tf: float, q0: float, qf: float) -> np.ndarray:
    """Position, velocity, acceleration, jerk of the rest-to-rest quintic.

    The polynomial coefficients come from solving the six boundary conditions
    (independently of the closed form used by the planner FMU).
    """
    T = tf - t0
    a = np.array([
        [1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0],
        [1, T, T**2, T**3, T**4, T**5], [0, 1, 2 * T, 3 * T**2, 4 * T**3, 5 * T**4],
        [0, 0, 2, 6 * T, 12 * T**2, 20 * T**3],
    ], dtype=float)
    c = np.linalg.solve(a, np.array([q0, 0, 0, qf, 0, 0], dtype=float))
    poly = np.polynomial.Polynomial(c)
    tau = np.clip(t - t0, 0.0, T)
    moving = (t > t0) & (t < tf)
    out = [poly(tau)]
    for order in (1, 2, 3):
        out.append(np.where(moving, poly.deriv(order)(tau), 0.0))
    return np.array(out).T


def servo_reference() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sampled-data simulation of the servo drive; returns times, inputs, outputs."""
    p = SERVO
    tc = p["control_period"]
    n = int(round(SERVO_STOP / tc))
    times = np.arange(n + 1) * tc
    ref = quintic(times, *SERVO_SEGMENT)
    lam, pl = p["bandwidth"], p["P"] * p["L"] / p["K_M"]
    k_theta, k_omega = 4 * lam**3 * pl, 6 * lam**2 * pl - p["K_a"]
    k_current, k_int = 4 * lam * p["L"] - p["R"], lam**4 * pl
    a = np.array([[0, 1, 0], [0, 0, p["K_M"] / p["P"]], [0, -p["K_a"] / p["L"], -p["R"] / p["L"]]])
    b = np.array([[0, 0], [0, -1 / p["P"]], [1 / p["L"], 0]])
    aug = np.zeros((5, 5))
    aug[:3, :3], aug[:3, 3:] = a, b
    e = expm(aug * tc)
    phi, gamma = e[:3, :3], e[:3, 3:]
    x = np.array([ref[0, 0] / p["k"], 0.0, 0.0])
    integral = 0.0
    states, voltages = [x.copy()], []
    for step in range(n):
        q_r, qd_r, qdd_r, qddd_r = ref[step] / p["k"]
        i_ff = (p["P"] * qdd_r + p["Q"] + SERVO_TAU_LOAD) / p["K_M"]
        u_ff = p["R"] * i_ff + p["L"] * p["P"] * qddd_r / p["K_M"] + p["K_a"] * qd_r
        e_theta = q_r - x[0]
        u = (u_ff + k_theta * e_theta + k_omega * (qd_r - x[1])
             + k_current * (i_ff - x[2]) + k_int * integral)
        u_sat = float(np.clip(u, -p["U_max"], p["U_max"]))
        if u_sat == u or (u > p["U_max"]) != (e_theta > 0):
            integral += e_theta * tc
        x = phi @ x + gamma @ np.array([u_sat, p["Q"] + SERVO_TAU_LOAD])
        states.append(x.copy())
        voltages.append(u_sat)
    # U_applied at t_k is the voltage held over the step that ended at t_k.
    voltages.insert(0, 0.0)
    outputs = np.column_stack([np.array(states), np.array(voltages)])
    return times, ref, outputs


def _write(path: Path, header: list[str], rows: np.ndarray) -> None:
    lines = [",".join(f'"{h}"' for h in header)]
    lines += [",".join(f"{v:.17g}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")


def _write_opt(path: Path, start: float, stop: float, step: float, tol: float) -> None:
    path.write_text(f"StartTime, {start}\nStopTime, {stop}\nStepSize, {step}\nRelTol, {tol}\n")


def main() -> None:
    times = np.round(np.arange(0.0, STOP_TIME + OUTPUT_STEP / 2, OUTPUT_STEP), 12)
    _write(HERE / "JointMotor_in.csv", ["time", "U"],
           np.column_stack([times, np.full_like(times, U_PAPER)]))
    header, columns = ["time"], [times]
    for joint, par in PAPER_SET.items():
        sol = open_loop(par["P"], par["Q"], times)
        header += [f"{joint}.theta", f"{joint}.omega", f"{joint}.i"]
        columns += [sol[:, 0], sol[:, 1], sol[:, 2]]
    _write(HERE / "JointMotor_ref.csv", header, np.column_stack(columns))
    _write_opt(HERE / "JointMotor_ref.opt", 0.0, STOP_TIME, OUTPUT_STEP, 1e-9)

    s_times, ref, out = servo_reference()
    _write(HERE / "JointMotor_servo_in.csv", ["time", "q_ref", "qd_ref", "qdd_ref", "qddd_ref"],
           np.column_stack([s_times, ref]))
    every = int(round(OUTPUT_STEP / SERVO["control_period"]))  # keep the file small
    _write(HERE / "JointMotor_servo_ref.csv", ["time", "theta", "omega", "i", "U_applied"],
           np.column_stack([s_times, out])[::every])
    _write_opt(HERE / "JointMotor_servo_ref.opt", 0.0, SERVO_STOP, SERVO["control_period"], 1e-9)


if __name__ == "__main__":
    main()
