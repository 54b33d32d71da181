"""Servo law of the arm2 joint drive and its handling of the voltage limit: no FMI.

The drive's law is linear state feedback with integral action (:class:`DriveGains`,
pole placement) on a reference extrapolated between communication points
(:class:`Reference`). Beyond the voltage limit the saturation strategy decides
(:data:`STRATEGIES`): clamping with conditional integration, clamping with
back-calculation, or trajectory regeneration by a reference governor
(:class:`Governor`): a virtual copy of the motor, driven by a bounded virtual voltage
and steered to the reference with a braking-distance law, that provides a feasible
reference for the same linear law until it has caught up with the external reference
(the FMU readme). Only the standard library is used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

# Inside the FMU these modules are top-level; imported from the repository they are
# modules of the fmus.joint_motor package.
try:
    from joint_motor_plant import MotorParameters
except ImportError:
    from .joint_motor_plant import MotorParameters

# Saturation strategies of the servo drive (parameter ``saturation_strategy``).
CLAMPING, BACK_CALCULATION, REGENERATION = 0, 1, 2
STRATEGIES = {CLAMPING: "clamping", BACK_CALCULATION: "back-calculation",
              REGENERATION: "regeneration"}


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

    Attributes: q [joint unit], qd [/s], qdd [/s²], qddd [/s³], t0 [s], snap [/s⁴],
    crackle [/s⁵]. With snap and crackle 0 the jerk is held (a cubic in time); with
    them the Taylor series to the fifth derivative, exact for a quintic segment.
    """

    q: float = 0.0
    qd: float = 0.0
    qdd: float = 0.0
    qddd: float = 0.0
    t0: float = 0.0
    snap: float = 0.0
    crackle: float = 0.0

    def at(self, t: float) -> tuple[float, float, float, float]:
        """Position, velocity, acceleration and jerk at time ``t`` [s]."""
        tau = t - self.t0
        if self.snap or self.crackle:
            s4, s5 = self.snap, self.crackle
            return (
                self.q + tau * (self.qd + tau * (self.qdd / 2.0 + tau * (
                    self.qddd / 6.0 + tau * (s4 / 24.0 + tau * s5 / 120.0)))),
                self.qd + tau * (self.qdd + tau * (self.qddd / 2.0 + tau * (
                    s4 / 6.0 + tau * s5 / 24.0))),
                self.qdd + tau * (self.qddd + tau * (s4 / 2.0 + tau * s5 / 6.0)),
                self.qddd + tau * (s4 + tau * s5 / 2.0),
            )
        return (
            self.q + tau * (self.qd + tau * (self.qdd / 2.0 + tau * self.qddd / 6.0)),
            self.qd + tau * (self.qdd + tau * self.qddd / 2.0),
            self.qdd + tau * self.qddd,
            self.qddd,
        )


@dataclass(frozen=True)
class GovernorDesign:
    """Gains and limits of the reference governor (the virtual motor's law).

    The virtual motor is steered by a cascade: a braking-distance position law
    gives a speed command, a proportional speed loop an acceleration command, a
    proportional current loop the virtual voltage, clipped to ``budget``. For
    errors small enough that the square-root branch is not active the cascade is
    the linear state feedback with the three closed-loop poles at ``-mu``
    (``lam_p = mu/3``, ``lam_w = mu``, ``lam_i = 3 mu - R/L``), whose step response is
    monotonic. Beyond it the speed command follows the braking curve
    ``sqrt(2 a |e|)`` and is capped so that the virtual motor can still stop where
    the reference will stop (see the FMU readme).

    Attributes
    ----------
    lam_p : float
        Position-loop rate [1/s].
    lam_w : float
        Speed-loop rate [1/s].
    lam_i : float
        Current-loop rate beyond the armature's own R/L [1/s].
    budget : float
        Bound of the virtual voltage [V], ``BUDGET_FRACTION * U_max``: the rest
        of ``U_max`` is left to the feedback that keeps the motor on the virtual one.
    braking_fraction : float
        Share of the deceleration available at standstill that the braking law
        plans with; the rest covers the lag of the speed and current loops.
    i_max : float
        Bound of the virtual motor's current command [A], the drive's current limit
        (inf: none); it also bounds the deceleration the braking law plans with.
    """

    lam_p: float
    lam_w: float
    lam_i: float
    budget: float
    braking_fraction: float = 0.5
    i_max: float = math.inf

    # mu = GOVERNOR_RATE * bandwidth; budget = BUDGET_FRACTION * U_max.
    GOVERNOR_RATE = 0.25
    BUDGET_FRACTION = 0.9

    @classmethod
    def for_drive(cls, params: MotorParameters, bandwidth: float, u_max: float,
                  i_max: float = math.inf) -> GovernorDesign:
        """Design from the motor, the servo bandwidth [rad/s], ``U_max`` [V] and the
        current limit [A]."""
        mu = cls.GOVERNOR_RATE * bandwidth
        return cls(lam_p=mu / 3.0, lam_w=mu, lam_i=3.0 * mu - params.R / params.L,
                   budget=cls.BUDGET_FRACTION * u_max, i_max=i_max)


@dataclass
class Governor:
    """Reference governor: a virtual motor that only ever receives feasible voltages.

    While active, the servo law tracks the virtual motor's state instead of the
    external reference. The virtual motor obeys the same equations as the real
    one and is stepped exactly with the same hold, so its motion is one the drive
    can follow; the voltage it is driven with is the feedforward of that motion.

    Attributes
    ----------
    active : bool
        Whether the governor currently provides the reference.
    x : list of float
        Virtual state [θ rad, ω rad/s, i A] at the motor shaft.
    voltage : float
        Virtual voltage held over the current control period [V].
    """

    design: GovernorDesign
    params: MotorParameters
    active: bool = False
    x: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    voltage: float = 0.0

    def seed(self, state: list[float]) -> None:
        """Start (or restart) the virtual motor at the real motor's state."""
        self.active = True
        self.x = list(state)

    def control(self, theta_r: float, omega_r: float, alpha_r: float, jerk_r: float,
                load: float) -> float:
        """Virtual voltage [V] steering the virtual motor to the reference.

        Arguments are the external reference at the motor shaft (rad, rad/s,
        rad/s², rad/s³) and the load ``Q + τ_load`` [N·m]. With the virtual motor on
        the reference it returns exactly the reference's feedforward voltage.
        """
        p, d = self.params, self.design
        theta, omega, current = self.x
        error = theta_r - theta
        shaped = d.lam_p * abs(error)
        braking = 0.0
        if p.R > 0.0:
            # Deceleration the budget guarantees at standstill against the load.
            available = (p.K_M * d.budget - p.R * abs(load)) / (p.R * p.P)
            if d.i_max < math.inf:  # the current limit bounds the torque too
                available = min(available, (p.K_M * d.i_max - abs(load)) / p.P)
            braking = d.braking_fraction * max(available, 0.0)
            # Speed from which `braking` stops within |error|: v = sqrt(2 a |e|).
            shaped = min(shaped, math.sqrt(2.0 * braking * abs(error)))
        omega_c = omega_r + math.copysign(shaped, error)
        if p.R > 0.0 and omega_r != 0.0:
            # Do not outrun the point where the reference will stop: braking at
            # `braking` (or harder, as it is doing now), it stops after
            # omega_r**2 / (2 a); the virtual motor must be able to stop there too.
            decelerating = alpha_r * omega_r < 0.0
            a_ref = max(abs(alpha_r), braking) if decelerating else braking
            if a_ref > 0.0:
                stop = theta_r + omega_r * abs(omega_r) / (2.0 * a_ref) - theta
                cap = math.sqrt(2.0 * braking * abs(stop))
                omega_c = min(omega_c, cap) if stop > 0.0 else max(omega_c, -cap)
        held = d.budget - p.R * abs(load) / p.K_M  # volts left beyond the load's
        if p.K_a > 0.0 and held > 0.0:
            # No faster than the budget holds against the load and back-EMF: a speed
            # command beyond it only builds current that must be braked later. (A
            # budget that cannot hold the load has nothing to plan with: as braking.)
            top = held / p.K_a
            omega_c = min(max(omega_c, -top), top)
        alpha_c = alpha_r + d.lam_w * (omega_c - omega)
        current_c = (p.P * alpha_c + load) / p.K_M
        current_c = min(max(current_c, -d.i_max), d.i_max)
        voltage = (p.R * current_c + p.K_a * omega + p.L * d.lam_i * (current_c - current)
                   + p.L * p.P * jerk_r / p.K_M)
        self.voltage = min(max(voltage, -d.budget), d.budget)
        return self.voltage
