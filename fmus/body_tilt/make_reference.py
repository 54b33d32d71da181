"""Independent reference of the BodyTilt FMU (FMI cross-check style files).

Writes, next to this script:

* ``BodyTilt_in.csv``  -- time and the 12 joint inputs: the Table-1 quintic
  rest-to-rest motion (via times 0, 5, 10, 15 s), sampled every 0.01 s;
* ``BodyTilt_ref.csv`` -- the FMU outputs at the same times: ``end.*``, ``load.*``,
  ``tau_load.*`` in closed form; ``phi``, ``phi_dot``, ``tilt`` by
  ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-10, atol 1e-12) of the body ODE
  driven by the exact, continuous trajectory;
* ``BodyTilt_ref.opt`` -- the sidecar (``fmus/sidecar.py``): the experiment, every
  parameter of the run, the input file and the comparison tolerances.

Nothing here imports the FMU code: the trajectory is computed by solving the 6x6
boundary-condition system of each quintic segment, the point-mass accelerations are
written in vector form and checked against finite differences of the positions, and
the ODE is integrated as the linear system y' = A(t) y + b(t) (its coefficients follow the
pose). Run::

    python fmus/body_tilt/make_reference.py

The output is deterministic (fixed sample grid, shortest round-trip float format).
The script also prints the inclinometer range (max − min) of every 5-s segment for
the quintic plan and for the cubic plan (order 3, q = q0 + Δ(3s² − 2s³)); only the
quintic run is written to the files.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from fmus.sidecar import write_sidecar

HERE = Path(__file__).resolve().parent
START, STOP, STEP = 0.0, 15.0, 0.01
# Communication step (= output interval) of the FMU run the tolerances were measured
# with: inputs from the 0.01-s CSV, interpolated linearly by fmpy in between.
RUN_STEP = 0.001
# Max |FMU - reference| per output, measured with `fmpy simulate` as the sidecar says:
# `python -m tests.support.reference_runs`. The sidecar's tolerances are 5-10x these (all
# above the band floor of fmus/sidecar.py). The direct-feedthrough outputs (end.*,
# load.*, tau_load.*) are exact in the FMU; their error is fmpy's recording convention
# (outputs recorded before the inputs of the same time are set: one step of lag),
# first order in RUN_STEP.
MEASURED: dict[str, float] = {
    "tilt": 2.59e-07, "tilt_cross": 6.6e-05, "phi": 1.2e-06, "phi_dot": 4.14e-06,
    "psi": 4.57e-09, "psi_dot": 1.82e-08, "end.x": 0.000469,
    "end.y": 5.91e-05, "end.z": 0.000301, "load.rotation": 0.00808, "load.stretch": 0.0577,
    "tau_load.rotation": 0.00799, "tau_load.stretch": 0.000143, "tau_load.lateral": 7.85e-06,
    "tau_load.vertical": 1.41e-08, "J_load.rotation": 0.00012,
}

# Table 1 (errata E1: millimetres, here metres), rest-to-rest at every via point.
VIA_TIMES = np.array([0.0, 5.0, 10.0, 15.0])
VIA_VALUES = {
    "rotation": np.array([-np.pi / 2, np.pi / 2, np.pi / 2, np.pi / 2]),
    "stretch": np.array([0.3155, 0.4655, 0.4655, 0.4655]),
    "lateral": np.array([0.0085, 0.0085, 0.1865, 0.1865]),
    "vertical": np.array([-0.1585, -0.1585, -0.1585, -0.0010]),
}
JOINTS = tuple(VIA_VALUES)

# The FMU's default parameters (readme.md gives their sources).
PARAMETERS = {
    "slope_deg": 10.0, "g": 9.8, "m_arm": 4.0, "m_hand": 1.0, "l_arm": 0.47,
    "k_rotation": 1.0, "k_stretch": 0.0025, "h_base": 0.30, "z_base": 0.0,
    "m_body": 60.0, "l_body": 0.4, "r_gyration": 0.3, "k_clamp": 0.0, "I_body": 0.0,
    "K_body": 0.0, "c_body": 12.0, "T_sensor": 0.1, "y_base": 0.0,
    "r_gyration_pitch": 0.35, "k_pitch_wheels": 5000.0, "I_pitch": 0.0, "K_pitch": 0.0,
    "c_pitch": 60.0, "along_line_joint": 4, "sensor_resolution": 0.0, "sensor_noise": 0.0,
    "sensor_seed": 0, "k_lateral": 0.0025, "k_vertical": 0.0025, "load_model": 1,
}
# Arm 2 is a uniform rod: its inertia about its centre of mass, across it [kg m^2].
ROD = PARAMETERS["m_arm"] * PARAMETERS["l_arm"] ** 2 / 12.0
# The body's own roll inertia about the line (parallel axis) and stiffness (gravity of
# the hanging body plus the clamps), as the FMU derives them with no override.
BODY_INERTIA = PARAMETERS["m_body"] * (PARAMETERS["l_body"] ** 2 + PARAMETERS["r_gyration"] ** 2)
BODY_STIFFNESS = (PARAMETERS["m_body"] * PARAMETERS["g"] * PARAMETERS["l_body"]
                  + PARAMETERS["k_clamp"])
# The same for the pitch: its own radius of gyration, gravity plus the wheel base.
PITCH_INERTIA = PARAMETERS["m_body"] * (PARAMETERS["l_body"] ** 2
                                        + PARAMETERS["r_gyration_pitch"] ** 2)
PITCH_STIFFNESS = (PARAMETERS["m_body"] * PARAMETERS["g"] * PARAMETERS["l_body"]
                   + PARAMETERS["k_pitch_wheels"])
OUTPUTS = ("tilt", "tilt_cross", "phi", "phi_dot", "psi", "psi_dot", "end.x", "end.y",
           "end.z", "load.rotation", "load.stretch", "tau_load.rotation", "tau_load.stretch",
           "tau_load.lateral", "tau_load.vertical", "J_load.rotation")


# -- trajectory ------------------------------------------------------------------------
def quintic_coefficients(duration: float, q0: float, q1: float) -> np.ndarray:
    """Coefficients c0..c5 of q(τ) = Σ c_k τ^k, τ in [0, duration], rest to rest.

    The 6x6 boundary-condition system (position, velocity, acceleration at both
    ends) is solved in the normalised time s = τ/duration, which keeps it well
    conditioned; the coefficients are then scaled back by duration^-k.
    """
    matrix = np.array([
        [1, 0, 0, 0, 0, 0],
        [0, 1, 0, 0, 0, 0],
        [0, 0, 2, 0, 0, 0],
        [1, 1, 1, 1, 1, 1],
        [0, 1, 2, 3, 4, 5],
        [0, 0, 2, 6, 12, 20],
    ], dtype=float)
    rhs = np.array([q0, 0.0, 0.0, q1, 0.0, 0.0])
    normalised = np.linalg.solve(matrix, rhs)
    return normalised / duration ** np.arange(6)


def cubic_coefficients(duration: float, q0: float, q1: float) -> np.ndarray:
    """Coefficients c0..c3 of the rest-to-rest cubic q = q0 + Δ(3s² − 2s³), s = τ/T."""
    delta = q1 - q0
    return np.array([q0, 0.0, 3.0 * delta, -2.0 * delta]) / duration ** np.arange(4)


COEFFICIENTS = {5: quintic_coefficients, 3: cubic_coefficients}
SEGMENTS = {
    order: {
        joint: [make(VIA_TIMES[k + 1] - VIA_TIMES[k], values[k], values[k + 1])
                for k in range(len(VIA_TIMES) - 1)]
        for joint, values in VIA_VALUES.items()
    }
    for order, make in COEFFICIENTS.items()
}


def joint_motion(joint: str, t: np.ndarray, order: int = 5) -> np.ndarray:
    """Rows q, qd, qdd of ``joint`` at times ``t`` (array) for the plan of ``order``."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    index = np.clip(np.searchsorted(VIA_TIMES, t, side="right") - 1, 0, len(VIA_TIMES) - 2)
    out = np.empty((3, t.size))
    for k, coeffs in enumerate(SEGMENTS[order][joint]):
        mask = index == k
        tau = t[mask] - VIA_TIMES[k]
        poly = np.polynomial.Polynomial(coeffs)
        out[0, mask] = poly(tau)
        out[1, mask] = poly.deriv(1)(tau)
        out[2, mask] = poly.deriv(2)(tau)
    return out


def motion(t: np.ndarray, order: int = 5) -> dict[str, np.ndarray]:
    """All four joints: name -> rows (q, qd, qdd)."""
    return {joint: joint_motion(joint, t, order) for joint in JOINTS}


# -- closed-form outputs -------------------------------------------------------------
def closed_form(m: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """end.*, load.*, tau_load.* for the joint motion ``m``."""
    p = PARAMETERS
    theta, d3, d1, d4 = m["rotation"][0], m["stretch"][0], m["lateral"][0], m["vertical"][0]
    load_rotation = p["g"] * np.cos(theta) * (p["m_arm"] * (d3 - p["l_arm"] / 2)
                                               + p["m_hand"] * d3)
    load_stretch = (p["m_arm"] + p["m_hand"]) * p["g"] * np.sin(theta)
    r_arm = d3 - p["l_arm"] / 2
    return {
        "end.x": d3 * np.sin(theta),
        "end.y": d4,
        "end.z": d1 + d3 * np.cos(theta),
        "load.rotation": load_rotation,
        "load.stretch": load_stretch,
        # The rod about the axis by the parallel-axis theorem, the hand at d3.
        "J_load.rotation": p["m_arm"] * r_arm**2 + ROD + p["m_hand"] * d3**2,
    }


# -- body roll and pitch ------------------------------------------------------------
# Unit vectors of the body axes in (X up, Y, Z) coordinates; the line is along Y when
# along_line_joint = 4 (the hand joint d4), along Z when it is 1 (the lateral joint d1).
E_X, E_Y, E_Z = np.eye(3)


def body_axes() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(line, across, roll axis, pitch axis) as unit vectors.

    Roll φ turns the body about the line, positive when its +across side rises (the
    rotation turning ``across`` toward +X); pitch ψ turns it about the horizontal axis
    across the line, positive when its +line end rises (``line`` toward +X). A rotation
    about a unit vector a turns b toward c when a = b × c, so the roll axis is
    across × X and the pitch axis line × X.
    """
    d4_along = PARAMETERS["along_line_joint"] == 4
    line, across = (E_Y, E_Z) if d4_along else (E_Z, E_Y)
    return line, across, np.cross(across, E_X), np.cross(line, E_X)


def point_masses(m: dict[str, np.ndarray]
                 ) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
    """(mass, position, velocity, acceleration) of arm CoM and hand in 3-D.

    Arrays of shape (3, n): rows X (up), Y, Z, relative to the suspension point on the
    line. The arm lies in a plane parallel to X–Z: p = b + d1 e_Z + r u(θ) (+ d4 e_Y for
    the hand) with u = (sin θ, 0, cos θ); p' = d1' e_Z + r' u + r θ' u' (+ d4' e_Y);
    p'' = d1'' e_Z + r'' u + 2 r' θ' u' + r (θ'' u' + θ'^2 u'') (+ d4'' e_Y), u'' = −u.
    """
    p = PARAMETERS
    th, thd, thdd = m["rotation"]
    d3, d3d, d3dd = m["stretch"]
    d1, d1d, d1dd = m["lateral"]
    d4, d4d, d4dd = m["vertical"]
    zero = np.zeros_like(th)
    u = np.array([np.sin(th), zero, np.cos(th)])
    du = np.array([np.cos(th), zero, -np.sin(th)])
    ddu = -u
    base = np.array([[-p["h_base"]], [p["y_base"]], [p["z_base"]]])
    e_y, e_z = E_Y[:, None], E_Z[:, None]
    masses = []
    for mass, r, hand in ((p["m_arm"], d3 - p["l_arm"] / 2, 0.0), (p["m_hand"], d3, 1.0)):
        pos = base + d1 * e_z + r * u + hand * d4 * e_y
        vel = d1d * e_z + d3d * u + r * thd * du + hand * d4d * e_y
        acc = (d1dd * e_z + d3dd * u + 2 * d3d * thd * du + r * (thdd * du + thd**2 * ddu)
               + hand * d4dd * e_y)
        masses.append((mass, pos, vel, acc))
    return masses


def moments_on_body(m: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(M_roll, M_pitch) [N·m]: moments about the roll and pitch axes of the forces the
    masses exert on the body.

    A mass needs the force F = m (p'' − g⃗), g⃗ = (−g, 0, 0), from the body; the body
    feels −F, whose moment about the unit axis a is a · (p × (−F)).
    """
    _, _, roll_axis, pitch_axis = body_axes()
    g_vec = np.array([[-PARAMETERS["g"]], [0.0], [0.0]])
    total = np.zeros((3, m["rotation"].shape[1]))
    for mass, pos, _, acc in point_masses(m):
        total -= np.cross(pos, mass * (acc - g_vec), axis=0)
    # The rod turning about Y (θ2'' about +Y) takes ROD θ2'' about Y from the body.
    total -= ROD * m["rotation"][2] * E_Y[:, None]
    return roll_axis @ total, pitch_axis @ total


def check_accelerations(order: int) -> None:
    """Finite differences of the positions confirm the analytic velocities and
    accelerations."""
    t = np.linspace(0.3, 14.7, 97)
    h = 1e-4
    exact = point_masses(motion(t, order))
    before, after = point_masses(motion(t - h, order)), point_masses(motion(t + h, order))
    for (_, pos, vel, acc), (_, pos_b, _, _), (_, pos_a, _, _) in zip(exact, before, after,
                                                                      strict=True):
        assert np.max(np.abs((pos_a - pos_b) / (2 * h) - vel)) < 1e-6, "velocity mismatch"
        numeric = (pos_a - 2 * pos + pos_b) / h**2
        assert np.max(np.abs(numeric - acc)) < 1e-5, "point-mass acceleration mismatch"


def arm_share(m: dict[str, np.ndarray], axis: np.ndarray) -> tuple[float, float, float]:
    """What the point masses add to the body turning about the horizontal unit ``axis``
    (they turn with it, small angle): their inertia J = Σ m (|p|² − (a·p)²) about it,
    its rate J' = 2 Σ m (p·p' − (a·p)(a·p')) and the restoring stiffness of their
    weight −Σ m g X (X < 0 below the line)."""
    inertia = rate = stiffness = 0.0
    for mass, pos, vel, _ in point_masses(m):
        pos, vel = pos[:, 0], vel[:, 0]
        inertia += mass * float(pos @ pos - (axis @ pos) ** 2)
        rate += 2.0 * mass * float(pos @ vel - (axis @ pos) * (axis @ vel))
        stiffness -= mass * PARAMETERS["g"] * float(pos[0])
    # The thin rod along u = (sin θ2, 0, cos θ2): ROD (1 − (a·u)^2) about a.
    th, thd = float(m["rotation"][0, 0]), float(m["rotation"][1, 0])
    u = np.array([np.sin(th), 0.0, np.cos(th)])
    du = np.array([np.cos(th), 0.0, -np.sin(th)]) * thd
    inertia += ROD * (1.0 - float(axis @ u) ** 2)
    rate -= 2.0 * ROD * float(axis @ u) * float(axis @ du)
    return inertia, rate, stiffness


def body_response(t_eval: np.ndarray, order: int = 5) -> dict[str, np.ndarray]:
    """phi, phi_dot, psi, psi_dot, tilt, tilt_cross at ``t_eval`` driven by the exact
    plan of ``order``."""
    p = PARAMETERS
    _, _, roll_axis, pitch_axis = body_axes()
    # Trim: the moments in the Table-1 pose at t = 0 with the arm at rest.
    rest0 = {j: np.array([[v[0]], [0.0], [0.0]]) for j, v in VIA_VALUES.items()}
    trim = np.array([float(v[0]) for v in moments_on_body(rest0)])
    t_lag = p["T_sensor"]

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        # Per axis (I + J) a'' + (c + J') a' + (K + K_arm) a = M − M_trim: linear in y
        # with coefficients that follow the pose; the two sensor lags.
        now = motion(np.array([t]), order)
        moment = np.array([float(v[0]) for v in moments_on_body(now)]) - trim
        a = np.zeros((6, 6))
        b = np.zeros(6)
        for k, (axis, inertia, damping, stiffness) in enumerate((
                (roll_axis, BODY_INERTIA, p["c_body"], BODY_STIFFNESS),
                (pitch_axis, PITCH_INERTIA, p["c_pitch"], PITCH_STIFFNESS))):
            j, rate, k_arm = arm_share(now, axis)
            total = inertia + j
            a[2 * k, 2 * k + 1] = 1.0
            a[2 * k + 1, 2 * k] = -(stiffness + k_arm) / total
            a[2 * k + 1, 2 * k + 1] = -(damping + rate) / total
            b[2 * k + 1] = moment[k] / total
        # tilt (along the line) follows slope + ψ, tilt_cross follows φ.
        a[4, 2], a[4, 4] = 180.0 / np.pi / t_lag, -1.0 / t_lag
        a[5, 0], a[5, 5] = 180.0 / np.pi / t_lag, -1.0 / t_lag
        b[4] = p["slope_deg"] / t_lag
        return a @ y + b

    y = np.array([0.0, 0.0, 0.0, 0.0, p["slope_deg"], 0.0])
    result = np.empty((6, t_eval.size))
    result[:, 0] = y
    # Integrate segment by segment: the jerk (the cubic's acceleration) jumps at the
    # via points.
    for k in range(len(VIA_TIMES) - 1):
        t0, t1 = VIA_TIMES[k], VIA_TIMES[k + 1]
        mask = (t_eval > t0) & (t_eval <= t1)
        sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", t_eval=t_eval[mask],
                        rtol=1e-10, atol=1e-12)
        assert sol.success, sol.message
        result[:, mask] = sol.y
        y = sol.y[:, -1]
    out = dict(zip(("phi", "phi_dot", "psi", "psi_dot", "tilt", "tilt_cross"), result,
                   strict=True))
    # The body's accelerations on the solution (the loads on the joints need them).
    rates = np.array([rhs(float(t), result[:, i]) for i, t in enumerate(t_eval)]).T
    out["phi_ddot"], out["psi_ddot"] = rates[1], rates[3]
    return out


def joint_loads(m: dict[str, np.ndarray], body: dict[str, np.ndarray]
                ) -> dict[str, np.ndarray]:
    """tau_load.<joint> [N·m]: the load at each drive's shaft, the generalized force
    its joint exerts on what it moves beyond the inertia the drive holds itself (the
    rotation's J_load.rotation θ2'', the screws' moved masses), times the transmission.

    In body axes the body turns by φ about the roll axis and ψ about the pitch axis
    (:func:`body_axes`): ω = φ' a_roll + ψ' a_pitch, α likewise, and gravity reads
    g_b = g⃗ − θ⃗ × g⃗ with θ⃗ = φ a_roll + ψ a_pitch (first order in the small angles).
    A point mass needs m (p'' + α × p + 2 ω × p' − g_b); its dot product with ∂p/∂q
    (r u', u, e_Z, e_Y for the hand) summed over both masses is the generalized force;
    the rotation adds ROD (θ2'' + α_Y) for the rod's own turning.
    """
    p = PARAMETERS
    _, _, roll_axis, pitch_axis = body_axes()
    col = lambda v: v[:, None]  # noqa: E731
    omega = col(roll_axis) * body["phi_dot"] + col(pitch_axis) * body["psi_dot"]
    alpha = col(roll_axis) * body["phi_ddot"] + col(pitch_axis) * body["psi_ddot"]
    turned = col(roll_axis) * body["phi"] + col(pitch_axis) * body["psi"]
    g_vec = np.array([[-p["g"]], [0.0], [0.0]])
    gravity = g_vec - np.cross(turned, g_vec, axis=0)
    th, thd, thdd = m["rotation"]
    zero = np.zeros_like(th)
    u = np.array([np.sin(th), zero, np.cos(th)])
    du = np.array([np.cos(th), zero, -np.sin(th)])
    radii = (m["stretch"][0] - p["l_arm"] / 2, m["stretch"][0])
    forces = np.zeros((4, th.size))
    forces[0] = ROD * (thdd + alpha[1])
    for (mass, pos, vel, acc), r, hand in zip(point_masses(m), radii, (0.0, 1.0),
                                              strict=True):
        force = mass * (acc + np.cross(alpha, pos, axis=0) + 2.0 * np.cross(omega, vel, axis=0)
                        - gravity)
        for j, column in enumerate((r * du, u, np.broadcast_to(col(E_Z), u.shape),
                                    hand * np.broadcast_to(col(E_Y), u.shape))):
            forces[j] += np.sum(force * column, axis=0)
    total = p["m_arm"] + p["m_hand"]
    d3 = m["stretch"][0]
    inertia = p["m_arm"] * (d3 - p["l_arm"] / 2) ** 2 + ROD + p["m_hand"] * d3**2
    own = (inertia * thdd, total * m["stretch"][2], total * m["lateral"][2],
           p["m_hand"] * m["vertical"][2])
    shafts = (p["k_rotation"], p["k_stretch"], p["k_lateral"], p["k_vertical"])
    return {f"tau_load.{joint}": k * (force - mine) for joint, k, force, mine in
            zip(JOINTS, shafts, forces, own, strict=True)}


def tilt_ranges(t: np.ndarray, tilt: np.ndarray) -> list[tuple[float, float, float]]:
    """(min, max, max − min) of ``tilt`` [deg] over every segment [t_k, t_k+1]."""
    ranges = []
    for k in range(len(VIA_TIMES) - 1):
        seg = (t >= VIA_TIMES[k]) & (t <= VIA_TIMES[k + 1])
        ranges.append((float(tilt[seg].min()), float(tilt[seg].max()), float(np.ptp(tilt[seg]))))
    return ranges


# -- files ----------------------------------------------------------------------------
def sample_times() -> np.ndarray:
    """The communication grid 0, 0.01, ..., 15 s (exact decimal samples)."""
    count = int(round((STOP - START) / STEP))
    return np.array([round(START + i * STEP, 10) for i in range(count + 1)])


def _literal(value: float) -> str:
    return repr(float(value) + 0.0)  # + 0.0 turns -0.0 into 0.0


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    """FMI cross-check CSV: quoted header, shortest round-trip floats."""
    names = list(columns)
    rows = zip(*(columns[n] for n in names), strict=True)
    with path.open("w", newline="\n") as csv:
        csv.write(",".join(f'"{n}"' for n in names) + "\n")
        for row in rows:
            csv.write(",".join(_literal(v) for v in row) + "\n")


def main() -> None:
    for order in COEFFICIENTS:
        check_accelerations(order)
    t = sample_times()
    m = motion(t)
    inputs: dict[str, np.ndarray] = {"time": t}
    for joint in JOINTS:
        for row, suffix in enumerate(("q", "qd", "qdd")):
            inputs[f"{joint}.{suffix}"] = m[joint][row]
    outputs: dict[str, np.ndarray] = {"time": t}
    body = body_response(t)
    values = {**closed_form(m), **body, **joint_loads(m, body)}
    for name in OUTPUTS:
        outputs[name] = values[name]
    write_csv(HERE / "BodyTilt_in.csv", inputs)
    write_csv(HERE / "BodyTilt_ref.csv", outputs)
    write_sidecar(HERE / "BodyTilt_ref.opt", start=START, stop=STOP, step=STEP,
                  output_interval=RUN_STEP, fmu="BodyTilt.fmu", input_file="BodyTilt_in.csv",
                  start_values=PARAMETERS, measured=MEASURED,
                  scales={name: float(np.max(np.abs(outputs[name]))) for name in OUTPUTS})
    cubic = body_response(t, order=3)
    for name in ("tilt", "tilt_cross"):
        tilts = {5: values[name], 3: cubic[name]}
        print(f"{name} [deg] per segment, sampled every {STEP:g} s")
        for k in range(len(VIA_TIMES) - 1):
            line = f"  {VIA_TIMES[k]:g}-{VIA_TIMES[k + 1]:g} s:"
            for order, label in ((5, "quintic"), (3, "cubic")):
                low, high, span = tilt_ranges(t, tilts[order])[k]
                line += f"  {label} {low:.4f} .. {high:.4f} (range {span:.4f})"
            print(line)


if __name__ == "__main__":
    main()
