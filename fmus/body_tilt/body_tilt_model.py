"""Robot body of the arm2 live-line robot hanging on the line: equations only, no FMI.

Axes are those of the paper's Fig. 4: X vertical (up), Y longitudinal (along the
line), Z lateral. Joints: θ2 = rotation [rad], d3 = stretch [m], d1 = lateral [m],
d4 = vertical (the hand's travel along Y) [m].

* Kinematics:  X = d3 sin θ2,  Y = d4,  Z = d1 + d3 cos θ2.
* Gravity loads on the drives (positive = opposes positive motion):
  rotation  g cos θ2 (m_arm r_a + m_hand d3) [N·m], r_a = d3 − l_arm/2;
  stretch   (m_arm + m_hand) g sin θ2 [N]; at the motor shafts multiplied by
  k_rotation [-] and k_stretch [m/rad].
* Body roll φ about the line (the Y axis) through the suspension point (1 DOF, small
  angle): the body hangs on the line and swings about it like a pendulum. The arm
  moves in the X–Z plane, perpendicular to the line; two point masses (arm centre of
  mass, hand) drive the roll::

      (I + J) φ'' + (c_body + J') φ' + (K + K_arm) φ = ΣM − M_trim
      M = m [ x_p z_p'' − z_p (x_p'' + g) ]      (one point mass)

  with the body's roll inertia about the line I = m_body (l_body² + r_gyration²)
  (parallel axis) and stiffness K = m_body g l_body + k_clamp (pendulum plus clamps),
  or the overrides I_body, K_body (a body with I < m_body l_body² or K < m_body g
  l_body cannot exist and is refused), and the arm's share J, J', K_arm
  (:func:`arm_function`: the point masses turn with the body, adding their inertia
  about the line, its rate and their weight's restoring moment); the arm base at
  (x_b, z_b) = (−h_base, z_base) from the suspension point and the point masses at
  (x_b + r sin θ2, z_b + d1 + r cos θ2): r = r_a (arm), r = d3 (hand). The vertical
  joint d4 moves the hand along the roll axis and does not enter. M_trim is ΣM in the
  initial pose at rest.
* Inclinometer, first-order lag: T_sensor tilt' = slope_deg + φ·180/π − tilt.

* Normal forces of the joints' bearing and guides (:func:`normal_forces`), for the
  drives' Coulomb friction.
* Load rates and accelerations (published so that a drive can extrapolate its load
  over a step): the first and second time derivatives of the gravity loads from the
  joint positions, velocities and accelerations.

Inside a communication step the joint inputs are extrapolated from their values at
the communication point with constant jerk (constant acceleration when the jerks are
0); the states [φ, φ', tilt] are integrated with classical RK4 on equal substeps.

Only the standard library is used: the FMU must load without numpy/scipy.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

State = tuple[float, float, float]
"""Body state (φ [rad], φ' [rad/s], tilt [deg])."""

# |λ|·dt bound of the RK4 substep used to guard against user parameters whose time
# constants are shorter than max_internal_step (RK4 is stable up to |λ|·dt ≈ 2.8).
RK4_STEP_BOUND = 0.5
# The shortest RK4 substep a parameter set may need [s]: 10 000 substeps per 10-ms step.
# A body faster than that (a roll inertia of 1e-300 kg·m²) would take for ever; it is
# refused at initialization instead, naming its parameters.
MIN_INTERNAL_STEP = 1e-6


@dataclass(frozen=True)
class BodyParameters:
    """Parameters of the body, arm masses and sensor (SI units unless stated).

    Attributes
    ----------
    slope_deg : float
        Line slope read by the inclinometer with the body at rest [deg].
    g : float
        Gravitational acceleration [m/s²].
    m_arm : float
        Mass of arm 2 [kg] (paper m2).
    m_hand : float
        Mass of hand 2 [kg] (paper m2*), a point mass at the end effector.
    l_arm : float
        Length of arm 2 [m]; its centre of mass is l_arm/2 behind the end effector.
    k_rotation : float
        Rotation transmission: shaft torque per joint torque [-] (direct drive: 1).
    k_stretch : float
        Stretch transmission: joint travel per motor angle [m/rad].
    h_base : float
        Depth of the arm base below the suspension point [m].
    z_base : float
        Lateral offset of the arm base from the line [m].
    m_body : float
        Mass of the robot body without arm 2 and hand 2 [kg].
    l_body : float
        Distance from the suspension axis (the line) down to the body's centre of
        mass [m].
    r_gyration : float
        Radius of gyration of the body about its centre of mass, for roll [m].
    k_clamp : float
        Roll stiffness of the clamps on the line beyond gravity [N·m/rad] (0: the body
        hangs freely).
    I_body : float
        Override of the body's roll inertia about the line [kg·m²]; 0: derived,
        m_body (l_body² + r_gyration²) (parallel axis).
    K_body : float
        Override of the body's roll stiffness [N·m/rad]; 0: derived,
        m_body g l_body + k_clamp (pendulum plus clamps).
    c_body : float
        Roll damping [N·m·s/rad].
    T_sensor : float
        Inclinometer time constant [s].
    """

    slope_deg: float = 10.0
    g: float = 9.8
    m_arm: float = 4.0
    m_hand: float = 1.0
    l_arm: float = 0.47
    k_rotation: float = 1.0
    k_stretch: float = 0.0025
    h_base: float = 0.30
    z_base: float = 0.0
    m_body: float = 60.0
    l_body: float = 0.4
    r_gyration: float = 0.3
    k_clamp: float = 0.0
    I_body: float = 0.0
    K_body: float = 0.0
    c_body: float = 12.0
    T_sensor: float = 0.1

    @property
    def inertia(self) -> float:
        """The body's roll inertia about the line [kg·m²]: ``I_body`` if given, else
        m_body (l_body² + r_gyration²)."""
        if self.I_body > 0.0:
            return self.I_body
        return self.m_body * (self.l_body * self.l_body + self.r_gyration * self.r_gyration)

    @property
    def stiffness(self) -> float:
        """The body's roll stiffness [N·m/rad]: ``K_body`` if given, else
        m_body g l_body + k_clamp."""
        if self.K_body > 0.0:
            return self.K_body
        return self.m_body * self.g * self.l_body + self.k_clamp

    def impossibility(self) -> str | None:
        """Why this body cannot exist, or None.

        A body of mass m whose centre of mass hangs l below the line has at least the
        roll inertia m·l² of a point mass there, and at least the gravity stiffness
        m·g·l (less would need clamps of negative stiffness); and it needs some roll
        inertia.
        """
        hanging = self.m_body * self.l_body * self.l_body
        if self.I_body > 0.0 and self.I_body < hanging:
            return (f"I_body = {self.I_body!r} kg.m2 is below m_body*l_body^2 = {hanging:.6g}"
                    f" kg.m2: a body of m_body = {self.m_body!r} kg whose centre of mass "
                    f"hangs l_body = {self.l_body!r} m below the line has at least that "
                    "roll inertia (set r_gyration instead, or I_body >= m_body*l_body^2)")
        gravity = self.m_body * self.g * self.l_body
        if self.K_body > 0.0 and self.K_body < gravity:
            return (f"K_body = {self.K_body!r} N.m/rad is below m_body*g*l_body = "
                    f"{gravity:.6g} N.m/rad, the gravity stiffness of the hanging body "
                    "(k_clamp cannot be negative: set k_clamp instead, or K_body >= "
                    "m_body*g*l_body)")
        if not self.inertia > 0.0:
            return (f"m_body = {self.m_body!r} kg, l_body = {self.l_body!r} m, r_gyration = "
                    f"{self.r_gyration!r} m and no I_body: the body has no roll inertia")
        return None

    def max_stable_step(self) -> float:
        """Largest RK4 substep [s] that keeps |λ|·dt ≤ :data:`RK4_STEP_BOUND`.

        |λ| of the roll oscillator is bounded by c/I + sqrt(K/I), that of the
        sensor is 1/T_sensor.
        """
        inertia = self.inertia
        rate = max(self.c_body / inertia + math.sqrt(self.stiffness / inertia),
                   1.0 / self.T_sensor)
        return RK4_STEP_BOUND / rate if rate > 0.0 else math.inf


@dataclass(frozen=True)
class JointSample:
    """One joint's position, velocity and acceleration at a communication point.

    Attributes
    ----------
    q : float
        Position [rad or m].
    qd : float
        Velocity [rad/s or m/s].
    qdd : float
        Acceleration [rad/s² or m/s²], held constant over the step.
    """

    q: float = 0.0
    qd: float = 0.0
    qdd: float = 0.0

    def at(self, tau: float) -> JointSample:
        """The sample extrapolated ``tau`` seconds ahead with constant acceleration."""
        return JointSample(self.q + tau * (self.qd + 0.5 * tau * self.qdd),
                           self.qd + tau * self.qdd, self.qdd)

    def is_finite(self) -> bool:
        """True if position, velocity and acceleration are all finite."""
        return math.isfinite(self.q) and math.isfinite(self.qd) and math.isfinite(self.qdd)


@dataclass(frozen=True)
class ArmInputs:
    """Motion of the four joints of arm 2 (the FMU's inputs).

    Attributes
    ----------
    rotation : JointSample
        θ2 [rad].
    stretch : JointSample
        d3 [m].
    lateral : JointSample
        d1 [m].
    vertical : JointSample
        d4 [m].
    """

    rotation: JointSample = JointSample()
    stretch: JointSample = JointSample()
    lateral: JointSample = JointSample()
    vertical: JointSample = JointSample()

    def at(self, tau: float) -> ArmInputs:
        """All joints extrapolated ``tau`` seconds ahead."""
        return ArmInputs(self.rotation.at(tau), self.stretch.at(tau),
                         self.lateral.at(tau), self.vertical.at(tau))

    def at_rest(self) -> ArmInputs:
        """The same pose with all velocities and accelerations zero."""
        return ArmInputs(JointSample(self.rotation.q), JointSample(self.stretch.q),
                         JointSample(self.lateral.q), JointSample(self.vertical.q))

    def is_finite(self) -> bool:
        """True if every joint value is finite."""
        return (self.rotation.is_finite() and self.stretch.is_finite()
                and self.lateral.is_finite() and self.vertical.is_finite())


# -- kinematics and loads ------------------------------------------------------------
def end_effector(theta2: float, d3: float, d1: float, d4: float) -> tuple[float, float, float]:
    """End-effector position (X vertical, Y longitudinal, Z lateral) [m].

    Parameters
    ----------
    theta2 : float
        Rotation joint [rad].
    d3, d1, d4 : float
        Stretch, lateral and vertical joints [m].
    """
    return d3 * math.sin(theta2), d4, d1 + d3 * math.cos(theta2)


def arm_com_radius(params: BodyParameters, d3: float) -> float:
    """Distance r_a = d3 − l_arm/2 [m] of the arm's centre of mass from the axis."""
    return d3 - 0.5 * params.l_arm


def gravity_loads(params: BodyParameters, theta2: float, d3: float) -> tuple[float, float]:
    """Gravity loads on the rotation [N·m] and stretch [N] joints.

    Positive values oppose positive joint motion. The rotation axis is horizontal
    (along Y): the load vanishes with the arm vertical (θ2 = ±π/2).
    """
    lever = params.m_arm * arm_com_radius(params, d3) + params.m_hand * d3
    rotation = params.g * math.cos(theta2) * lever
    stretch = (params.m_arm + params.m_hand) * params.g * math.sin(theta2)
    return rotation, stretch


def normal_forces(params: BodyParameters, theta2: float
                  ) -> tuple[float, float, float, float]:
    """Normal forces [N] the joints' bearing and guides carry from the weight of what
    they move (rotation, stretch, lateral, vertical), for their Coulomb friction.

    The weight components across each joint's axis, at rest: the rotation bearing and
    the lateral guide (axes horizontal) carry the whole weight of arm and hand, the
    stretch guide its component across the arm, (m_arm + m_hand) g |cos θ2|, and the
    vertical joint (the hand's travel along the line, horizontal) the hand's weight.
    The moments the guides also carry (the arm is cantilevered) and the inertial
    forces are not included: a calibrated friction coefficient absorbs them.
    """
    weight = (params.m_arm + params.m_hand) * params.g
    return weight, weight * abs(math.cos(theta2)), weight, params.m_hand * params.g


def gravity_load_derivatives(params: BodyParameters, theta2: float, theta2_d: float,
                             theta2_dd: float, d3: float, d3_d: float,
                             d3_dd: float) -> tuple[float, float, float, float]:
    """First and second time derivatives of :func:`gravity_loads` for the joint motion.

    With M = m_arm r_a + m_hand d3 (r_a' = d3', so M' = (m_arm + m_hand) d3',
    M'' = (m_arm + m_hand) d3''):

    * d/dt [g cos θ2 M] = g (cos θ2 M' − sin θ2 θ2' M),
    * d/dt [(m_arm + m_hand) g sin θ2] = (m_arm + m_hand) g cos θ2 θ2',
    * d²/dt² [g cos θ2 M] = g [cos θ2 (M'' − θ2'² M) − sin θ2 (2 θ2' M' + θ2'' M)],
    * d²/dt² [(m_arm + m_hand) g sin θ2] = (m_arm + m_hand) g (cos θ2 θ2'' − sin θ2 θ2'²).

    Parameters
    ----------
    theta2, theta2_d, theta2_dd : float
        Rotation joint [rad], its rate [rad/s] and acceleration [rad/s²].
    d3, d3_d, d3_dd : float
        Stretch joint [m], its rate [m/s] and acceleration [m/s²].

    Returns
    -------
    tuple of float
        Rotation load rate [N·m/s], stretch load rate [N/s], rotation load
        acceleration [N·m/s²], stretch load acceleration [N/s²].
    """
    s, c = math.sin(theta2), math.cos(theta2)
    mass = params.m_arm + params.m_hand
    lever = params.m_arm * arm_com_radius(params, d3) + params.m_hand * d3
    g = params.g
    lever_d = mass * d3_d
    return (g * (c * lever_d - s * theta2_d * lever),
            mass * g * c * theta2_d,
            g * (c * (mass * d3_dd - theta2_d * theta2_d * lever)
                 - s * (2.0 * theta2_d * lever_d + theta2_dd * lever)),
            mass * g * (c * theta2_dd - s * theta2_d * theta2_d))


def gravity_load_rates(params: BodyParameters, theta2: float, theta2_d: float, d3: float,
                       d3_d: float) -> tuple[float, float]:
    """Time derivatives of :func:`gravity_loads` [N·m/s, N/s] for the joint motion
    (:func:`gravity_load_derivatives`, which see)."""
    rotation, stretch, _, _ = gravity_load_derivatives(params, theta2, theta2_d, 0.0, d3,
                                                       d3_d, 0.0)
    return rotation, stretch


def shaft_torques(params: BodyParameters, theta2: float, d3: float) -> tuple[float, float]:
    """Gravity load torques at the rotation and stretch motor shafts [N·m]."""
    rotation, stretch = gravity_loads(params, theta2, d3)
    return params.k_rotation * rotation, params.k_stretch * stretch


# -- body roll ----------------------------------------------------------------------
def body_moment(params: BodyParameters, arm: ArmInputs) -> float:
    """Total moment ΣM [N·m] of arm and hand on the body for the joint motion ``arm``."""
    theta, stretch, lateral = arm.rotation, arm.stretch, arm.lateral
    return joint_moment(params, theta.q, theta.qd, theta.qdd, stretch.q, stretch.qd,
                        stretch.qdd, lateral.q, lateral.qdd)


def joint_moment(params: BodyParameters, theta2: float, theta2_d: float, theta2_dd: float,
                 d3: float, d3_d: float, d3_dd: float, d1: float, d1_dd: float) -> float:
    """ΣM [N·m] from the joint values (θ2 [rad, rad/s, rad/s²], d3, d1 [m, m/s, m/s²]).

    The vertical joint d4 moves the hand along the roll axis and does not enter.
    """
    return moment_function(params)(theta2, theta2_d, theta2_dd, d3, d3_d, d3_dd, d1, d1_dd)


def moment_function(params: BodyParameters) -> Callable[..., float]:
    """:func:`joint_moment` for fixed ``params``: ``f(θ2, θ2', θ2'', d3, d3', d3'', d1,
    d1'')`` [N·m], with the parameters bound once (the integrator evaluates it 21 times
    per 10-ms step).

    Arm and hand are point masses on the body; a mass m at (x, z) relative to the
    suspension point (X up, Z lateral) needs the force m (p'' − g⃗), g⃗ = (−g, 0), from
    the body, which feels the opposite force, of moment m [x z'' − z (x'' + g)] about
    the roll axis (+Y).
    """
    m_arm, m_hand, g = params.m_arm, params.m_hand, params.g
    x_base, z_base, half_arm = -params.h_base, params.z_base, 0.5 * params.l_arm
    sin, cos = math.sin, math.cos

    def moment(theta2: float, theta2_d: float, theta2_dd: float, d3: float, d3_d: float,
               d3_dd: float, d1: float, d1_dd: float) -> float:
        s, c = sin(theta2), cos(theta2)
        # x'' = r'' s + 2 r' θ' c + r (θ'' c − θ'^2 s)
        # z'' = d1'' + r'' c − 2 r' θ' s − r (θ'' s + θ'^2 c), r' = d3', r'' = d3'' for both.
        x_common = d3_dd * s + 2.0 * d3_d * theta2_d * c
        x_angular = theta2_dd * c - theta2_d * theta2_d * s
        z_common = d1_dd + d3_dd * c - 2.0 * d3_d * theta2_d * s
        z_angular = -(theta2_dd * s + theta2_d * theta2_d * c)
        z_slide = z_base + d1  # base carried by d1
        r_arm = d3 - half_arm  # arm_com_radius
        x, z = x_base + r_arm * s, z_slide + r_arm * c
        xdd, zdd = x_common + r_arm * x_angular, z_common + r_arm * z_angular
        moment_arm = m_arm * (x * zdd - z * (xdd + g))
        x, z = x_base + d3 * s, z_slide + d3 * c
        xdd, zdd = x_common + d3 * x_angular, z_common + d3 * z_angular
        return moment_arm + m_hand * (x * zdd - z * (xdd + g))

    return moment


def arm_function(params: BodyParameters) -> Callable[..., tuple[float, float, float]]:
    """The arm's share of the roll equation for fixed ``params``: ``f(θ2, θ2', d3, d3',
    d1, d1')`` -> (J [kg·m²], J' [kg·m²/s], K_arm [N·m/rad]).

    Arm and hand are point masses at (x, z) on the body (as :func:`moment_function`);
    as the body rolls by φ they turn with it, so they add their inertia about the line,
    J = Σ m (x² + z²), to the body's, its rate J' = 2 Σ m (x x' + z z') damps the roll
    (the angular momentum J φ' changes with the pose), and their weight restores it like
    the body's own, K_arm = Σ m g (−x) for masses below the line (small φ).
    """
    m_arm, m_hand, g = params.m_arm, params.m_hand, params.g
    x_base, z_base, half_arm = -params.h_base, params.z_base, 0.5 * params.l_arm
    sin, cos = math.sin, math.cos

    def terms(theta2: float, theta2_d: float, d3: float, d3_d: float, d1: float,
              d1_d: float) -> tuple[float, float, float]:
        s, c = sin(theta2), cos(theta2)
        inertia = rate = stiffness = 0.0
        for mass, r in ((m_arm, d3 - half_arm), (m_hand, d3)):
            x, z = x_base + r * s, z_base + d1 + r * c
            x_d = d3_d * s + r * theta2_d * c
            z_d = d1_d + d3_d * c - r * theta2_d * s
            inertia += mass * (x * x + z * z)
            rate += 2.0 * mass * (x * x_d + z * z_d)
            stiffness -= mass * g * x
        return inertia, rate, stiffness

    return terms


def trim_moment(params: BodyParameters, arm: ArmInputs) -> float:
    """M_trim [N·m]: ΣM in the pose of ``arm`` at rest (velocities and accelerations 0)."""
    return body_moment(params, arm.at_rest())


def equilibrium_phi(params: BodyParameters, arm: ArmInputs, m_trim: float) -> float:
    """Static roll φ [rad] = (ΣM − M_trim)/(K + K_arm) with the arm at rest in ``arm``'s
    pose (K = :attr:`BodyParameters.stiffness`, K_arm of :func:`arm_function`).

    Raises
    ------
    ZeroDivisionError
        If K + K_arm = 0 (no restoring moment, no equilibrium).
    """
    pose = arm.at_rest()
    _, _, arm_stiffness = arm_function(params)(pose.rotation.q, 0.0, pose.stretch.q, 0.0,
                                               pose.lateral.q, 0.0)
    return (trim_moment(params, arm) - m_trim) / (params.stiffness + arm_stiffness)


def derivatives(params: BodyParameters, state: State, moment: float,
                arm: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> State:
    """Time derivative of the state for the net moment ``moment`` = ΣM − M_trim [N·m]
    and the arm's share ``arm`` = (J, J', K_arm) of :func:`arm_function`:
    (I + J) φ'' = moment − (c + J') φ' − (K + K_arm) φ."""
    phi, phi_dot, tilt = state
    inertia, rate, stiffness = arm
    phi_ddot = ((moment - (params.c_body + rate) * phi_dot
                 - (params.stiffness + stiffness) * phi) / (params.inertia + inertia))
    tilt_dot = (params.slope_deg + math.degrees(phi) - tilt) / params.T_sensor
    return phi_dot, phi_ddot, tilt_dot


def substeps(h: float, max_step: float) -> tuple[int, float]:
    """Number and length [s] of equal RK4 substeps of at most ``max_step`` covering h."""
    count = max(1, math.ceil(h / max_step - 1e-9))
    return count, h / count


@dataclass
class BodyTiltModel:
    """The body's state and its integration over communication steps.

    Attributes
    ----------
    params : BodyParameters
    max_internal_step : float
        Upper bound of the RK4 substep [s]; the substep is further bounded by
        :meth:`BodyParameters.max_stable_step`.
    m_trim : float
        Trim moment [N·m] (see :func:`trim_moment`).
    phi, phi_dot, tilt : float
        Body deviation [rad], its rate [rad/s], inclinometer reading [deg].
    """

    params: BodyParameters
    max_internal_step: float
    m_trim: float
    phi: float = 0.0
    phi_dot: float = 0.0
    tilt: float = 0.0

    @classmethod
    def trimmed(cls, params: BodyParameters, arm: ArmInputs,
                max_internal_step: float) -> BodyTiltModel:
        """Model at rest, trimmed for the pose of ``arm``: φ = 0, tilt = slope_deg."""
        return cls(params, max_internal_step, trim_moment(params, arm),
                   0.0, 0.0, params.slope_deg)

    @property
    def state(self) -> State:
        """(φ [rad], φ' [rad/s], tilt [deg])."""
        return self.phi, self.phi_dot, self.tilt

    def __post_init__(self) -> None:
        self._step_length = min(self.max_internal_step, self.params.max_stable_step())

    def step_length(self) -> float:
        """Substep bound [s]: max_internal_step, tightened for fast parameters."""
        return self._step_length

    def advance(self, h: float, arm: ArmInputs) -> None:
        """Integrate over ``h`` [s] with the joints extrapolated from ``arm``.

        ``arm`` holds the joint values at the start of the step; inside it,
        q(τ) = q + qd τ + qdd τ²/2 and qd(τ) = qd + qdd τ.
        """
        th, st, la = arm.rotation, arm.stretch, arm.lateral
        self.integrate(h, (th.q, th.qd, th.qdd), (st.q, st.qd, st.qdd),
                       (la.q, la.qd, la.qdd))

    def integrate(self, h: float, rotation: tuple[float, float, float],
                  stretch: tuple[float, float, float],
                  lateral: tuple[float, float, float],
                  jerks: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """:meth:`advance` with the joints as (q, qd, qdd) tuples (no objects built).

        The vertical joint does not enter the roll, so it is not an argument.
        ``jerks`` (rotation, stretch, lateral) [/s³] extrapolate the joints with
        constant jerk instead: q(τ) = q + qd τ + qdd τ²/2 + qddd τ³/6,
        qd(τ) = qd + qdd τ + qddd τ²/2, qdd(τ) = qdd + qddd τ. All zero (the default):
        constant acceleration, computed exactly as without them.
        """
        if h <= 0.0:
            return
        p = self.params
        count, dt = substeps(h, self.step_length())
        y = self.phi, self.phi_dot, self.tilt
        th_q, th_qd, th_qdd = rotation
        st_q, st_qd, st_qdd = stretch
        la_q, la_qd, la_qdd = lateral
        th_j, st_j, la_j = jerks

        moment = moment_function(p)
        arm_terms = arm_function(p)
        m_trim = self.m_trim
        c_body, k_body, i_body = p.c_body, p.stiffness, p.inertia

        def stage(tau: float) -> tuple[float, float, float, float]:
            """(ΣM − M_trim, I + J, c + J', K + K_arm) with the joint motion
            extrapolated to τ with constant jerk (all zero: constant acceleration)."""
            th = th_q + tau * (th_qd + tau * (0.5 * th_qdd + tau * th_j / 6.0))
            th_d = th_qd + tau * (th_qdd + 0.5 * tau * th_j)
            st = st_q + tau * (st_qd + tau * (0.5 * st_qdd + tau * st_j / 6.0))
            st_d = st_qd + tau * (st_qdd + 0.5 * tau * st_j)
            la = la_q + tau * (la_qd + tau * (0.5 * la_qdd + tau * la_j / 6.0))
            la_d = la_qd + tau * (la_qdd + 0.5 * tau * la_j)
            inertia, rate, stiffness = arm_terms(th, th_d, st, st_d, la, la_d)
            net = moment(th, th_d, th_qdd + tau * th_j, st, st_d, st_qdd + tau * st_j, la,
                         la_qdd + tau * la_j) - m_trim
            return net, i_body + inertia, c_body + rate, k_body + stiffness

        # derivatives() inlined (4 evaluations per substep), the same operations in the
        # same order: φ'' = (M − c φ' − K φ)/I with the arm's share in I, c and K,
        # tilt' = (slope + deg(φ) − tilt)/T.
        slope, t_sensor, degrees = p.slope_deg, p.T_sensor, math.degrees
        phi, phi_dot, tilt = y
        half, w = 0.5 * dt, dt / 6.0
        start = stage(0.0)
        for k in range(count):
            tau = k * dt
            mid, end = stage(tau + half), stage(tau + dt)
            m0, i0, c0, k0 = start
            m1, i1, c1, k1 = mid
            m2, i2, c2, k2 = end
            a1 = (m0 - c0 * phi_dot - k0 * phi) / i0
            b1 = (slope + degrees(phi) - tilt) / t_sensor
            phi2, rate2, tilt2 = phi + half * phi_dot, phi_dot + half * a1, tilt + half * b1
            a2 = (m1 - c1 * rate2 - k1 * phi2) / i1
            b2 = (slope + degrees(phi2) - tilt2) / t_sensor
            phi3, rate3, tilt3 = phi + half * rate2, phi_dot + half * a2, tilt + half * b2
            a3 = (m1 - c1 * rate3 - k1 * phi3) / i1
            b3 = (slope + degrees(phi3) - tilt3) / t_sensor
            phi4, rate4, tilt4 = phi + dt * rate3, phi_dot + dt * a3, tilt + dt * b3
            a4 = (m2 - c2 * rate4 - k2 * phi4) / i2
            b4 = (slope + degrees(phi4) - tilt4) / t_sensor
            phi, phi_dot, tilt = (phi + w * (phi_dot + 2.0 * (rate2 + rate3) + rate4),
                                  phi_dot + w * (a1 + 2.0 * (a2 + a3) + a4),
                                  tilt + w * (b1 + 2.0 * (b2 + b3) + b4))
            start = end
        y = phi, phi_dot, tilt
        self.phi, self.phi_dot, self.tilt = y
