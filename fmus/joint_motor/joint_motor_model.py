"""Joint motor and digital drive of the arm2 robot: equations only, no FMI.

The unified joint model of the paper, eq. (10)-(12), with a load torque added:

    P * domega/dt = K_M * i - Q - tau_load
    L * di/dt     = U - R * i - K_a * omega
    dtheta/dt     = omega,            q = k * theta

State x = [theta, omega, i]; input u = [U, Q + tau_load]. Between two instants at
which ``U`` and ``tau_load`` change, the system is linear time-invariant with a
constant input, so it is stepped exactly with the matrix exponential of the
augmented matrix [[A, B], [0, 0]] (zero-order hold). Only the standard library is
used: the FMU must load without numpy/scipy (see SPEC §6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

Matrix = list[list[float]]


def mat_mul(a: Matrix, b: Matrix) -> Matrix:
    """Product of two dense matrices given as lists of rows."""
    columns = list(zip(*b))
    return [[math.fsum(x * y for x, y in zip(row, col)) for col in columns] for row in a]


def expm(a: Matrix) -> Matrix:
    """Matrix exponential by scaling and squaring with a Taylor series.

    The matrix is scaled by 2**-s until its infinity norm is at most 1/2; a Taylor
    series of 24 terms is then accurate to far below double rounding, and s
    squarings give the result. Adequate for the small (<= 6x6) matrices here.
    """
    n = len(a)
    norm = max(math.fsum(abs(x) for x in row) for row in a) if n else 0.0
    squarings = 0
    if norm > 0.5:
        squarings = int(math.ceil(math.log2(norm / 0.5)))
    scale = 2.0 ** (-squarings)
    scaled = [[x * scale for x in row] for row in a]
    result = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    term = [row[:] for row in result]
    for order in range(1, 25):
        term = mat_mul(term, scaled)
        term = [[x / order for x in row] for row in term]
        result = [[r + t for r, t in zip(rrow, trow)] for rrow, trow in zip(result, term)]
    for _ in range(squarings):
        result = mat_mul(result, result)
    return result


@dataclass(frozen=True)
class MotorParameters:
    """Parameters of eq. (10)-(12) in SI units.

    Attributes
    ----------
    P : float
        Inertia seen by the motor shaft [kg·m²] (the paper's ``P``).
    Q : float
        Constant load torque at the shaft [N·m] (paper: m2·g for the stretch).
    K_M : float
        Torque constant [N·m/A].
    K_a : float
        Back-EMF constant [V·s/rad].
    R : float
        Armature resistance [Ω].
    L : float
        Armature inductance [H].
    k : float
        Transmission, joint displacement per motor angle (q = k·θ) [m/rad or 1].
    """

    P: float
    Q: float
    K_M: float
    K_a: float
    R: float
    L: float
    k: float

    def state_matrix(self) -> Matrix:
        """A of dx/dt = A x + B u with x = [θ, ω, i]."""
        return [
            [0.0, 1.0, 0.0],
            [0.0, 0.0, self.K_M / self.P],
            [0.0, -self.K_a / self.L, -self.R / self.L],
        ]

    def input_matrix(self) -> Matrix:
        """B of dx/dt = A x + B u with u = [U, Q + τ_load]."""
        return [[0.0, 0.0], [0.0, -1.0 / self.P], [1.0 / self.L, 0.0]]


@dataclass
class ExactStepper:
    """Zero-order-hold discretisation x+ = Φ(h) x + Γ(h) u, cached per duration."""

    params: MotorParameters
    _cache: dict[float, tuple[Matrix, Matrix]] = field(default_factory=dict)

    def matrices(self, h: float) -> tuple[Matrix, Matrix]:
        """Φ (3×3) and Γ (3×2) for a hold of ``h`` seconds."""
        key = round(h, 15)
        found = self._cache.get(key)
        if found is None:
            a = self.params.state_matrix()
            b = self.params.input_matrix()
            augmented = [[x * h for x in a[r]] + [x * h for x in b[r]] for r in range(3)]
            augmented += [[0.0] * 5, [0.0] * 5]
            e = expm(augmented)
            found = ([row[:3] for row in e[:3]], [row[3:] for row in e[:3]])
            if len(self._cache) > 64:  # comm steps vary near events: keep it bounded
                self._cache.clear()
            self._cache[key] = found
        return found

    def step(self, x: list[float], u: tuple[float, float], h: float) -> list[float]:
        """State after holding input ``u`` = (U [V], Q + τ_load [N·m]) for ``h`` s."""
        if h <= 0.0:
            return list(x)
        phi, gamma = self.matrices(h)
        return [
            phi[r][0] * x[0] + phi[r][1] * x[1] + phi[r][2] * x[2]
            + gamma[r][0] * u[0] + gamma[r][1] * u[1]
            for r in range(3)
        ]


@dataclass(frozen=True)
class DriveGains:
    """State feedback with integral action, U = U_ff + Kθ eθ + Kω eω + Ki ei + KI ∫eθ.

    Attributes are in motor-shaft units: Kθ [V/rad], Kω [V·s/rad], Ki [V/A],
    KI [V/(rad·s)].
    """

    k_theta: float
    k_omega: float
    k_current: float
    k_integral: float

    @classmethod
    def pole_placement(cls, params: MotorParameters, bandwidth: float) -> DriveGains:
        """Put all four closed-loop poles of the continuous loop at ``-bandwidth``.

        With the deviation x̃ from the reference, the loop has the characteristic
        polynomial s⁴ + (R+Ki)/L s³ + K_M(K_a+Kω)/(P L) s² + K_M Kθ/(P L) s
        + K_M KI/(P L); matching (s + λ)⁴ gives the gains below.

        Parameters
        ----------
        params : MotorParameters
        bandwidth : float
            λ [rad/s]; must be well below π / control period.
        """
        lam = bandwidth
        pl_km = params.P * params.L / params.K_M
        return cls(
            k_theta=4.0 * lam**3 * pl_km,
            k_omega=6.0 * lam**2 * pl_km - params.K_a,
            k_current=4.0 * lam * params.L - params.R,
            k_integral=lam**4 * pl_km,
        )


@dataclass
class Reference:
    """Joint reference at a communication point, extrapolated by its derivatives.

    Attributes: q [joint unit], qd [/s], qdd [/s²], qddd [/s³], t0 [s].
    """

    q: float = 0.0
    qd: float = 0.0
    qdd: float = 0.0
    qddd: float = 0.0
    t0: float = 0.0

    def at(self, t: float) -> tuple[float, float, float, float]:
        """Position, velocity, acceleration and jerk at time ``t`` [s]."""
        tau = t - self.t0
        return (
            self.q + tau * (self.qd + tau * (self.qdd / 2.0 + tau * self.qddd / 6.0)),
            self.qd + tau * (self.qdd + tau * self.qddd / 2.0),
            self.qdd + tau * self.qddd,
            self.qddd,
        )


@dataclass
class JointDrive:
    """The motor with either a voltage input or a digital servo drive.

    Parameters
    ----------
    params : MotorParameters
    mode : int
        0: voltage mode, the input ``U`` is applied (eq. (15)-(19)).
        1: servo mode, a digital drive with period ``control_period`` [s] computes
        the voltage at its sample instants t0 + n·Tc and holds it (ZOH).
    u_max : float
        Saturation of the drive output [V].
    bandwidth : float
        Closed-loop pole location of the servo [rad/s].
    control_period : float
        Drive sample period Tc [s].
    theta0 : float
        Initial motor angle [rad].
    """

    params: MotorParameters
    mode: int
    u_max: float
    bandwidth: float
    control_period: float
    theta0: float = 0.0
    t_start: float = 0.0
    x: list[float] = field(default_factory=list)
    u_applied: float = 0.0
    integral: float = 0.0
    samples_done: int = 0

    def __post_init__(self) -> None:
        self.stepper = ExactStepper(self.params)
        self.gains = DriveGains.pole_placement(self.params, self.bandwidth)
        self.x = [self.theta0, 0.0, 0.0]

    def hold_at_rest(self, tau_load: float) -> None:
        """Start in static equilibrium: the current that balances Q + τ_load [N·m].

        A servo drive is enabled and holding its joint before the motion starts, so
        the armature already carries the holding current (and the matching voltage).
        """
        p = self.params
        self.x[1] = 0.0
        self.x[2] = (p.Q + tau_load) / p.K_M
        self.u_applied = min(max(p.R * self.x[2], -self.u_max), self.u_max)

    # -- outputs -----------------------------------------------------------------
    def acceleration(self, tau_load: float) -> float:
        """Motor acceleration dω/dt [rad/s²] for the current state."""
        p = self.params
        return (p.K_M * self.x[2] - p.Q - tau_load) / p.P

    # -- servo law -----------------------------------------------------------------
    def control(self, t: float, ref: Reference, tau_load: float) -> float:
        """Drive voltage [V] at sample instant ``t`` (updates the integrator)."""
        p, g = self.params, self.gains
        q_r, qd_r, qdd_r, qddd_r = ref.at(t)
        theta_r, omega_r = q_r / p.k, qd_r / p.k
        alpha_r, jerk_r = qdd_r / p.k, qddd_r / p.k
        i_ff = (p.P * alpha_r + p.Q + tau_load) / p.K_M
        u_ff = p.R * i_ff + p.L * p.P * jerk_r / p.K_M + p.K_a * omega_r
        e_theta = theta_r - self.x[0]
        u = (u_ff + g.k_theta * e_theta + g.k_omega * (omega_r - self.x[1])
             + g.k_current * (i_ff - self.x[2]) + g.k_integral * self.integral)
        saturated = min(max(u, -self.u_max), self.u_max)
        # Conditional integration (anti-windup): freeze while saturated outward.
        if saturated == u or (u > self.u_max) != (e_theta > 0.0):
            self.integral += e_theta * self.control_period
        return saturated

    # -- stepping ---------------------------------------------------------------
    def advance(self, t: float, h: float, u_in: float, ref: Reference,
                tau_load: float) -> None:
        """Advance the state from ``t`` to ``t + h`` [s] with inputs held."""
        load = self.params.Q + tau_load
        if self.mode == 0:
            self.u_applied = min(max(u_in, -self.u_max), self.u_max)
            self.x = self.stepper.step(self.x, (self.u_applied, load), h)
            return
        t_end = t + h
        # Tolerance for float time: instants closer than this are the same instant.
        eps = 1e-9 * self.control_period
        now = t
        while now < t_end - eps:
            next_sample = self.t_start + self.samples_done * self.control_period
            if next_sample <= now + eps:
                self.u_applied = self.control(now, ref, tau_load)
                self.samples_done += 1
                next_sample = self.t_start + self.samples_done * self.control_period
            until = min(next_sample, t_end)
            if until - now > eps:
                self.x = self.stepper.step(self.x, (self.u_applied, load), until - now)
            now = until
