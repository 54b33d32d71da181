"""Independent reference data for the JointMotor FMU (numpy/scipy, not the FMU code).

Writes beside this file, in the FMI cross-check layout:

* ``JointMotor_in.csv`` and, per joint, ``JointMotor_<joint>_ref.csv`` /
  ``JointMotor_<joint>_ref.opt`` (``<joint>`` = rotation, stretch, lateral, vertical)
  — voltage mode, the paper's eq. (15)-(19) with the ``paper`` parameter set
  (docs/parameters.md): one joint driven open loop by U = 24 V from rest. The solution
  at time t is ``expm(M t) z0`` of the augmented affine system, evaluated directly at
  every output time (no time stepping), with ``scipy.linalg.expm``. The ``.opt``
  sidecar states every start value of the run, the input file and the comparison
  tolerances (``fmus/sidecar.py``).
* ``JointMotor_servo_in.csv`` / ``JointMotor_servo_ref.csv`` — servo mode of the
  rotation joint (``physical`` set) tracking Table 1's first quintic segment: a
  sampled-data simulation written here from the drive's specification (readme.md):
  control law at every sample instant, zero-order hold, plant stepped by scipy's
  expm. The reference signals are sampled exactly at the sample instants.

* ``JointMotor_friction_in.csv`` / ``JointMotor_friction_ref.csv`` — servo mode of the
  stretch joint (``physical`` set) with the arm vertical, lifting its gravity load
  through a self-locking lead screw (efficiency 0.4) against Coulomb friction of a
  normal force, viscous friction and stiction (Table 1's stretch move, then at rest):
  written here from the friction model's description (readme.md): stick or slip decided
  at every sample, the Coulomb torque held over the period, a joint held by stiction
  stepped as its winding alone; the friction loss from the Coulomb work, Van Loan's
  integral of ω² and the kinetic energy of the stops.

Run ``python fmus/joint_motor/make_reference.py``; the output is deterministic.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.linalg import expm

from fmus.sidecar import write_sidecar

HERE = Path(__file__).resolve().parent

# Set `paper` (errata E4, docs/errata.md): reproduces eq. (15)-(19) as printed.
PAPER_SET: dict[str, dict[str, float]] = {
    "rotation": {"P": 1.0 / 0.91, "Q": 0.0, "k": 1.0},
    "stretch": {"P": 5.0, "Q": -19.6, "k": 2.5},
    "lateral": {"P": 12.5, "Q": 0.0, "k": 2.5},
    "vertical": {"P": 2.5, "Q": 0.0, "k": 2.5},
}
# The paper's printed motor constants (not passive: errata E6).
MOTOR = {"K_M": 1.0, "K_a": 0.5, "R": 1.0, "L": 0.1}
# The rotation motor of the `physical` set: passive, K_M = K_a (errata E6).
PHYSICAL_ROTATION_MOTOR = {"K_M": 1.0, "K_a": 1.0, "R": 1.0, "L": 0.1}
# The FMU built for each joint's kind (the joint kind fixes only the declared units).
FMU_OF_JOINT = {"rotation": "JointMotorRevolute.fmu", "stretch": "JointMotorPrismatic.fmu",
                "lateral": "JointMotorPrismatic.fmu", "vertical": "JointMotorPrismatic.fmu"}
U_PAPER = 24.0
STOP_TIME = 3.0
OUTPUT_STEP = 0.01
U_MAX_PAPER = 24.0  # the supply; U = 24 V is applied unclipped
# Max |FMU - reference| of the open-loop runs, measured with `fmpy simulate` as each
# sidecar says (communication step 0.01 s): `python -m tests.support.reference_runs`.
# The sidecars' tolerances are 5-10x these, or the column's band floor (1e-9 of its
# largest magnitude) where that is larger (fmus/sidecar.py).
OPEN_LOOP_MEASURED: dict[str, dict[str, float]] = {
    "rotation": {"theta": 1.25e-12, "omega": 9.24e-13, "i": 4.27e-13},
    "stretch": {"theta": 9.77e-14, "omega": 1.56e-13, "i": 1.08e-13},
    "lateral": {"theta": 8.7e-14, "omega": 5.86e-14, "i": 1.1e-13},
    "vertical": {"theta": 5.68e-13, "omega": 3.87e-13, "i": 2.34e-13},
}
# The same for the servo reference (communication step = control period 1 ms).
# The same for the recovery (governed) reference.
GOVERNED_MEASURED = {"theta": 1.74e-13, "omega": 5.77e-13, "i": 1.12e-11,
                     "U_applied": 5.59e-11, "saturation_time": 3.47e-18,
                     "regeneration_time": 2.22e-16, "following_error_time": 2.22e-16,
                     "current_limit_time": 2.22e-16, "peak_tracking_error": 6.08e-14,
                     "peak_U": 2.22e-16, "peak_i": 7.03e-13}
SERVO_MEASURED = {"theta": 2e-15, "omega": 9.22e-14, "i": 2.41e-12, "U_applied": 2.26e-11}

# Servo reference: rotation joint, `physical` set (direct drive, P = J = 1.105 kg·m²).
SERVO = {"P": 1.105, "Q": 0.0, "k": 1.0, "U_max": 24.0, "bandwidth": 50.0,
         "control_period": 1e-3, **PHYSICAL_ROTATION_MOTOR}
# The governed reference's drive settings: regeneration (2) beyond a window of 1 mrad, a
# 20-A current limit.
GOVERNED_DRIVE = {"saturation_strategy": 2, "following_error_window": 1e-3, "I_max": 20.0}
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


def open_loop_start_values(joint: str) -> dict[str, float | int]:
    """Every FMU value the open-loop reference of ``joint`` assumes (mode 0 = voltage)."""
    par = PAPER_SET[joint]
    return {"mode": 0, "U": U_PAPER, "U_max": U_MAX_PAPER, "P": par["P"], "Q": par["Q"],
            "k": par["k"], **MOTOR, "q0": 0.0, "start_at_reference": False}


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


# Recovery reference: the same rotation drive given a move it cannot follow, pi rad
# in 0.8 s (it needs about 2.5 times U_max), so its reference governor takes over.
GOVERNED_SEGMENT = (0.0, 0.8, 0.0, math.pi)  # t0, tf, q0, qf
GOVERNED_STOP = 3.0
GOVERNED_COLUMNS = ("theta", "omega", "i", "U_applied", "saturation_time",
                    "regeneration_time", "following_error_time", "current_limit_time",
                    "peak_tracking_error", "peak_U", "peak_i")


def governed_reference() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sampled-data simulation of the servo with its reference governor (readme.md).

    Written from the readme's description of the drive with saturation strategy 2
    (regeneration): the linear law on the external reference while it asks for at most
    U_max and no governor is active; beyond U_max the law is clipped (conditional
    integration) while the tracking error is within the window; beyond the window a
    virtual motor (same matrices, stepped with the same hold), started at the motor's
    state, is steered by the braking-distance cascade within the budget 0.9 U_max, and
    the linear law tracks it; the speed command is bounded by the speed the budget holds
    against the load; the governor hands back when the error is within the window and
    the two laws differ by at most 1 % of U_max. The current limit I_max: the law
    written as a current loop, U = Ki (i_c − i) + R i_c + K_a ω + L P j/K_M with i_c =
    i_ff + (Kθ eθ + (Kω + K_a) eω + KI z)/(Ki + R); a command beyond ±I_max is replaced
    by ±I_max (and the jerk term dropped), the integrator frozen while limited toward
    the error, and a limited law is not feasible (it starts the governor beyond the
    window); the virtual motor's current command is bounded by I_max too, as is the
    deceleration it plans with, and its tracking law is limited the same way.
    ``saturation_time`` counts the samples whose voltage is clipped,
    ``regeneration_time`` those the governor is in charge of (after the sample's
    decision), ``following_error_time`` those whose error is beyond the window,
    ``current_limit_time`` those whose current command is limited.
    Returns times, inputs, outputs (columns :data:`GOVERNED_COLUMNS`).
    """
    p = SERVO
    tc, u_max = p["control_period"], p["U_max"]
    n = int(round(GOVERNED_STOP / tc))
    times = np.arange(n + 1) * tc
    ref = quintic(times, *GOVERNED_SEGMENT)
    lam, pl = p["bandwidth"], p["P"] * p["L"] / p["K_M"]
    gains = np.array([4 * lam**3 * pl, 6 * lam**2 * pl - p["K_a"], 4 * lam * p["L"] - p["R"]])
    k_int = lam**4 * pl
    mu = lam / 4.0  # governor: three poles at -mu in its linear range
    lam_p, lam_w, lam_i = mu / 3.0, mu, 3.0 * mu - p["R"] / p["L"]
    budget = 0.9 * u_max
    a = np.array([[0, 1, 0], [0, 0, p["K_M"] / p["P"]], [0, -p["K_a"] / p["L"], -p["R"] / p["L"]]])
    b = np.array([[0, 0], [0, -1 / p["P"]], [1 / p["L"], 0]])
    aug = np.zeros((5, 5))
    aug[:3, :3], aug[:3, 3:] = a, b
    e = expm(aug * tc)
    phi, gamma = e[:3, :3], e[:3, 3:]
    load = p["Q"] + SERVO_TAU_LOAD
    i_max = GOVERNED_DRIVE["I_max"]
    braking = 0.5 * min((p["K_M"] * budget - p["R"] * abs(load)) / (p["R"] * p["P"]),
                        (p["K_M"] * i_max - abs(load)) / p["P"])
    loop, speed_gain = gains[2] + p["R"], gains[1] + p["K_a"]

    def limit(u: float, command: float, x: np.ndarray) -> tuple[float, bool]:
        """The current loop's voltage for ±I_max if ``command`` is beyond it."""
        if abs(command) <= i_max:
            return u, False
        bound = math.copysign(i_max, command)
        return gains[2] * (bound - x[2]) + p["R"] * bound + p["K_a"] * x[1], True

    def virtual_voltage(xv: np.ndarray, r: np.ndarray) -> float:
        th_r, om_r, al_r, je_r = r
        err = th_r - xv[0]
        speed = min(lam_p * abs(err), math.sqrt(2 * braking * abs(err)))
        om_c = om_r + np.sign(err) * speed
        if om_r != 0.0:
            a_ref = max(abs(al_r), braking) if al_r * om_r < 0 else braking
            to_stop = th_r + om_r * abs(om_r) / (2 * a_ref) - xv[0]
            cap = math.sqrt(2 * braking * abs(to_stop))
            om_c = min(om_c, cap) if to_stop > 0 else max(om_c, -cap)
        held = budget - p["R"] * abs(load) / p["K_M"]
        if held > 0.0:  # a speed the budget can hold against the load
            om_c = float(np.clip(om_c, -held / p["K_a"], held / p["K_a"]))
        i_c = (p["P"] * (al_r + lam_w * (om_c - xv[1])) + load) / p["K_M"]
        i_c = float(np.clip(i_c, -i_max, i_max))
        v = (p["R"] * i_c + p["K_a"] * xv[1] + p["L"] * lam_i * (i_c - xv[2])
             + p["L"] * p["P"] * je_r / p["K_M"])
        return float(np.clip(v, -budget, budget))

    window = GOVERNED_DRIVE["following_error_window"]
    x = np.array([ref[0, 0] / p["k"], 0.0, 0.0])
    xv = None  # virtual motor state while the governor is active
    def tracking(v: float, xv: np.ndarray, x: np.ndarray) -> float:
        """The law on the virtual motor's state, current-limited."""
        u = v + gains @ (xv - x) + k_int * integral
        command = xv[2] + (gains[0] * (xv[0] - x[0]) + speed_gain * (xv[1] - x[1])
                           + k_int * integral) / loop
        return limit(u, command, x)[0]

    integral, peak, peak_u, peak_i = 0.0, 0.0, 0.0, 0.0
    clipped_samples = regenerating_samples = beyond_samples = limited_samples = 0
    rows = [[*x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]]
    for step in range(n):
        r = ref[step] / p["k"]
        i_ff = (p["P"] * r[2] + load) / p["K_M"]
        x_ref = np.array([r[0], r[1], i_ff])
        u_ff = p["R"] * i_ff + p["L"] * p["P"] * r[3] / p["K_M"] + p["K_a"] * r[1]
        u_ext = u_ff + gains @ (x_ref - x) + k_int * integral
        command = i_ff + (gains[0] * (r[0] - x[0]) + speed_gain * (r[1] - x[1])
                          + k_int * integral) / loop
        u_ext, limited = limit(u_ext, command, x)
        frozen = limited and (command > 0) == (r[0] - x[0] > 0)
        limited_samples += limited
        error = abs(ref[step, 0] - p["k"] * x[0])
        peak = max(peak, error)
        peak_i = max(peak_i, abs(x[2]))
        beyond = error > window
        beyond_samples += beyond
        within = abs(u_ext) <= u_max
        feasible = within and not limited
        if xv is None and not feasible and beyond:
            xv = x.copy()
        external = True  # the law on the external reference is applied
        if xv is None:
            u, e_theta = u_ext, r[0] - x[0]
        else:
            v = virtual_voltage(xv, r)
            u_gov = tracking(v, xv, x)
            if feasible and not beyond and abs(u_ext - u_gov) <= 0.01 * u_max:
                xv = None
                u, e_theta = u_ext, r[0] - x[0]
            else:
                if abs(u_gov) > u_max:  # restart the virtual motor at the motor
                    xv = x.copy()
                    v = virtual_voltage(xv, r)
                    u_gov = tracking(v, xv, x)
                u, e_theta, external = u_gov, xv[0] - x[0], False
        u_applied = float(np.clip(u, -u_max, u_max))
        if not (external and frozen) and (u_applied == u or (u > u_max) != (e_theta > 0)):
            integral += e_theta * tc
        clipped_samples += u_applied != u
        regenerating_samples += xv is not None
        peak_u = max(peak_u, abs(u_applied))
        x = phi @ x + gamma @ np.array([u_applied, load])
        if xv is not None:
            xv = phi @ xv + gamma @ np.array([v, load])
        rows.append([*x, u_applied, clipped_samples * tc, regenerating_samples * tc,
                     beyond_samples * tc, limited_samples * tc, peak, peak_u,
                     max(peak_i, abs(x[2]))])
    return times, ref, np.array(rows)


# Friction reference: the stretch drive of the physical set, the arm vertical (its whole
# gravity load 5 kg * 9.81 m/s^2 on the screw), Table 1's stretch move.
FRICTION = {"P": 0.00053125, "Q": 0.0, "k": 0.0025, "K_M": 0.5, "K_a": 0.5, "R": 1.0,
            "L": 0.1, "U_max": 24.0, "bandwidth": 50.0, "control_period": 1e-3}
FRICTION_JOINT = {"friction_viscous": 40.0, "friction_coulomb": 2.0, "friction_mu": 0.3,
                  "screw_efficiency": 0.4, "stiction_ratio": 1.3}
FRICTION_INPUTS = {"tau_load": 5.0 * 9.81 * 0.0025, "normal_force": 12.0}  # [N.m], [N]
FRICTION_SEGMENT = (0.0, 5.0, 0.3155, 0.4655)  # t0, tf, q0, qf
FRICTION_STOP = 6.0
FRICTION_COLUMNS = ("theta", "omega", "i", "U_applied", "stuck", "friction_force",
                    "E_friction")
# Measured as the others (`python -m tests.support.reference_runs`).
FRICTION_MEASURED = {"theta": 2.27e-13, "omega": 8.57e-12, "i": 1.02e-12,
                     "U_applied": 4.74e-12, "stuck": 0.0, "friction_force": 8.53e-13,
                     "E_friction": 5.51e-14}


def friction_reference() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sampled-data simulation of the servo drive on a joint with friction (readme.md).

    At each sample, first friction: F_c = k (F_0 + mu N) + (1/eta - 1) |l| (l the load at
    the shaft); a slipping joint whose speed is zero or reversed against the direction
    of the last period stops (omega = 0, its kinetic energy lost to friction) and is
    stuck; a stuck joint breaks loose when |K_M i - l| exceeds the static friction
    s F_c, in the direction of that torque; the Coulomb torque of a slipping joint is
    direction * F_c, held until the next sample. Then the servo law of the controller's
    model (no friction, no feedforward of it). The hold: a slipping joint by expm of
    the motor with viscous friction B = b k^2 and the load l + Coulomb torque; a stuck
    one keeps theta, omega = 0 and its current follows L di/dt = U - R i. The friction
    loss sums the Coulomb torque times the angle turned, B times Van Loan's integral of
    omega^2 over each slipping hold, and the stops' kinetic energy.
    Returns times, inputs, outputs (columns :data:`FRICTION_COLUMNS`).
    """
    p, f = FRICTION, FRICTION_JOINT
    tc, k = p["control_period"], p["k"]
    n = int(round(FRICTION_STOP / tc))
    times = np.arange(n + 1) * tc
    ref = quintic(times, *FRICTION_SEGMENT)
    load = p["Q"] + FRICTION_INPUTS["tau_load"]
    b_shaft = f["friction_viscous"] * k * k
    kinetic = (k * (f["friction_coulomb"] + f["friction_mu"] * FRICTION_INPUTS["normal_force"])
               + (1.0 / f["screw_efficiency"] - 1.0) * abs(load))
    static = f["stiction_ratio"] * kinetic
    lam, pl = p["bandwidth"], p["P"] * p["L"] / p["K_M"]
    k_theta, k_omega = 4 * lam**3 * pl, 6 * lam**2 * pl - p["K_a"]
    k_current, k_int = 4 * lam * p["L"] - p["R"], lam**4 * pl
    # Slipping: z = [theta, omega, i, U, l_total], dz/dt = M z with U, l_total constant.
    m = np.zeros((5, 5))
    m[0, 1] = 1.0
    m[1, 1], m[1, 2], m[1, 4] = -b_shaft / p["P"], p["K_M"] / p["P"], -1.0 / p["P"]
    m[2, 1], m[2, 2], m[2, 3] = -p["K_a"] / p["L"], -p["R"] / p["L"], 1.0 / p["L"]
    slip = expm(m * tc)
    # Van Loan: the integral over the hold of z(s)^T e_w e_w^T z(s) = z0^T W z0.
    weight = np.zeros((5, 5))
    weight[1, 1] = 1.0
    block = np.zeros((10, 10))
    block[:5, :5], block[:5, 5:], block[5:, 5:] = -m.T, weight, m
    van_loan = expm(block * tc)
    speed_squared = van_loan[5:, 5:].T @ van_loan[:5, 5:]
    decay = math.exp(-p["R"] / p["L"] * tc)
    x = np.array([ref[0, 0] / k, 0.0, load / p["K_M"]])  # at rest, holding its load
    integral, lost = 0.0, 0.0
    stuck, direction = True, 0
    u_applied = p["R"] * x[2]
    rows = [[*x, u_applied, 1.0, 0.0, 0.0]]
    for step in range(n):
        if not stuck and x[1] * direction <= 0.0:
            lost += 0.5 * p["P"] * x[1] ** 2
            x[1] = 0.0
            stuck = True
        if stuck:
            drive = p["K_M"] * x[2] - load
            if abs(drive) > static:
                stuck, direction = False, (1 if drive > 0 else -1)
        else:
            direction = 1 if x[1] > 0 else -1
        coulomb = 0.0 if stuck else direction * kinetic
        q_r, qd_r, qdd_r, qddd_r = ref[step] / k
        i_ff = (p["P"] * qdd_r + load) / p["K_M"]
        u_ff = p["R"] * i_ff + p["L"] * p["P"] * qddd_r / p["K_M"] + p["K_a"] * qd_r
        e_theta = q_r - x[0]
        u = (u_ff + k_theta * e_theta + k_omega * (qd_r - x[1])
             + k_current * (i_ff - x[2]) + k_int * integral)
        assert abs(u) <= p["U_max"], "the reference case stays within the voltage limit"
        integral += e_theta * tc
        if stuck:
            x = np.array([x[0], 0.0, decay * x[2] + (1.0 - decay) * u / p["R"]])
        else:
            z0 = np.array([*x, u, load + coulomb])
            z1 = slip @ z0
            lost += coulomb * (z1[0] - x[0]) + b_shaft * (z0 @ speed_squared @ z0)
            x = z1[:3]
        friction_force = 0.0 if stuck else (coulomb + b_shaft * x[1]) / k
        rows.append([*x, u, float(stuck), friction_force, lost])
    return times, ref, np.array(rows)


def _write(path: Path, header: list[str], rows: np.ndarray) -> None:
    lines = [",".join(f'"{h}"' for h in header)]
    lines += [",".join(f"{v:.17g}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    times = np.round(np.arange(0.0, STOP_TIME + OUTPUT_STEP / 2, OUTPUT_STEP), 12)
    _write(HERE / "JointMotor_in.csv", ["time", "U"],
           np.column_stack([times, np.full_like(times, U_PAPER)]))
    for joint, par in PAPER_SET.items():
        sol = open_loop(par["P"], par["Q"], times)
        _write(HERE / f"JointMotor_{joint}_ref.csv", ["time", "theta", "omega", "i"],
               np.column_stack([times, sol]))
        write_sidecar(HERE / f"JointMotor_{joint}_ref.opt", start=0.0, stop=STOP_TIME,
                      step=OUTPUT_STEP, output_interval=OUTPUT_STEP, fmu=FMU_OF_JOINT[joint],
                      input_file="JointMotor_in.csv", start_values=open_loop_start_values(joint),
                      measured=OPEN_LOOP_MEASURED[joint],
                      scales=dict(zip(("theta", "omega", "i"), np.max(np.abs(sol), axis=0))))

    s_times, ref, out = servo_reference()
    _write(HERE / "JointMotor_servo_in.csv", ["time", "q_ref", "qd_ref", "qdd_ref", "qddd_ref"],
           np.column_stack([s_times, ref]))
    every = int(round(OUTPUT_STEP / SERVO["control_period"]))  # keep the file small
    _write(HERE / "JointMotor_servo_ref.csv", ["time", "theta", "omega", "i", "U_applied"],
           np.column_stack([s_times, out])[::every])
    write_sidecar(HERE / "JointMotor_servo_ref.opt", start=0.0, stop=SERVO_STOP,
                  step=OUTPUT_STEP, output_interval=SERVO["control_period"],
                  fmu=FMU_OF_JOINT["rotation"], input_file="JointMotor_servo_in.csv",
                  start_values={"mode": 1, **SERVO, "q0": SERVO_SEGMENT[2],
                                "tau_load": SERVO_TAU_LOAD},
                  measured=SERVO_MEASURED,
                  scales=dict(zip(("theta", "omega", "i", "U_applied"),
                                  np.max(np.abs(out), axis=0))))

    g_times, g_ref, g_out = governed_reference()
    _write_sampled("governed", g_times, g_ref, g_out, GOVERNED_COLUMNS, GOVERNED_STOP,
                   FMU_OF_JOINT["rotation"],
                   {"mode": 1, **SERVO, **GOVERNED_DRIVE, "q0": GOVERNED_SEGMENT[2],
                    "tau_load": SERVO_TAU_LOAD}, GOVERNED_MEASURED)
    write_friction()


def _write_sampled(name: str, times: np.ndarray, ref: np.ndarray, out: np.ndarray,
                   columns: tuple[str, ...], stop: float, fmu: str,
                   start_values: dict[str, float | int], measured: dict[str, float]) -> None:
    """A sampled-data servo reference ``JointMotor_<name>``: its input file (the
    reference at every sample), the CSV every 10 ms and its sidecar."""
    every = int(round(OUTPUT_STEP / SERVO["control_period"]))  # keep the file small
    _write(HERE / f"JointMotor_{name}_in.csv",
           ["time", "q_ref", "qd_ref", "qdd_ref", "qddd_ref"], np.column_stack([times, ref]))
    _write(HERE / f"JointMotor_{name}_ref.csv", ["time", *columns],
           np.column_stack([times, out])[::every])
    write_sidecar(HERE / f"JointMotor_{name}_ref.opt", start=0.0, stop=stop,
                  step=OUTPUT_STEP, output_interval=SERVO["control_period"], fmu=fmu,
                  input_file=f"JointMotor_{name}_in.csv", start_values=start_values,
                  measured=measured, scales=dict(zip(columns, np.max(np.abs(out), axis=0))))


def write_friction() -> None:
    """The friction reference, its input file and its sidecar."""
    times, ref, out = friction_reference()
    _write_sampled("friction", times, ref, out, FRICTION_COLUMNS, FRICTION_STOP,
                   FMU_OF_JOINT["stretch"],
                   {"mode": 1, **FRICTION, **FRICTION_JOINT, **FRICTION_INPUTS,
                    "q0": FRICTION_SEGMENT[2]}, FRICTION_MEASURED)


if __name__ == "__main__":
    main()
