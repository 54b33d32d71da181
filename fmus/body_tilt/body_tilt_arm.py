"""The arm of the arm2 robot on its body: parameters, kinematics and the loads the
drives feel (no FMI). A module of the BodyTilt FMU beside ``body_tilt_model`` (the body's
roll and pitch and the inclinometer), which imports it.

* Kinematics:  X = d3 sin θ2,  Y = d4,  Z = d1 + d3 cos θ2 (body axes of the paper's
  Fig. 4: X vertical, Y longitudinal, Z lateral).
* Gravity loads of the pose (positive = opposes positive motion):
  rotation  g cos θ2 (m_arm r_a + m_hand d3) [N·m], r_a = d3 − l_arm/2;
  stretch   (m_arm + m_hand) g sin θ2 [N] (:func:`pose_loads`, ``load_model`` 0).
* One arm (``load_model`` 1): the generalized forces of the whole arm (a uniform rod and
  the hand) on the moving body beyond the inertia each drive holds itself
  (:func:`load_function`), at the motor shafts; the rotation's load inertia
  (:func:`rotation_inertia`); their time derivatives along the extrapolated motion
  (:func:`load_terms`).
* Normal forces of the joints' bearing and guides (:func:`normal_forces`), for the
  drives' Coulomb friction.

Only the standard library is used: the FMU must load without numpy/scipy.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

# |λ|·dt bound of the RK4 substep used to guard against user parameters whose time
# constants are shorter than max_internal_step (RK4 is stable up to |λ|·dt ≈ 2.8).
RK4_STEP_BOUND = 0.5
# The shortest RK4 substep a parameter set may need [s]: 10 000 substeps per 10-ms step.
# A body faster than that (a roll inertia of 1e-300 kg·m²) would take for ever; it is
# refused at initialization instead, naming its parameters.
MIN_INTERNAL_STEP = 1e-6
#: Values of ``along_line_joint``: the joint whose travel is along the line.
ALONG_LINE_JOINTS = (4, 1)
#: Values of ``load_model``: the gravity loads of the pose alone, or the whole arm.
POSE_LOADS, DYNAMIC_LOADS = 0, 1


@dataclass(frozen=True)
class BodyParameters:
    """Parameters of the body, arm masses and sensor (SI units unless stated).

    Attributes
    ----------
    slope_deg : float
        Line slope read by the along-line inclinometer axis with the body at rest [deg].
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
        Offset of the arm base from the suspension point along Z (the lateral joint's
        direction) [m].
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
        Inclinometer time constant, both axes [s].
    y_base : float
        Offset of the arm base from the suspension point along Y (the hand joint's
        direction) [m]; the hand is at y_base + d4.
    r_gyration_pitch : float
        Radius of gyration of the body about its centre of mass, for pitch [m].
    k_pitch_wheels : float
        Pitch stiffness of the wheel base on the line beyond gravity [N·m/rad]
        (two wheels a distance b apart on a line of tension T: about T·b; 0: the body
        pivots on one wheel).
    I_pitch : float
        Override of the body's pitch inertia about the suspension [kg·m²]; 0: derived,
        m_body (l_body² + r_gyration_pitch²).
    K_pitch : float
        Override of the body's pitch stiffness [N·m/rad]; 0: derived,
        m_body g l_body + k_pitch_wheels.
    c_pitch : float
        Pitch damping [N·m·s/rad].
    along_line_joint : int
        The joint whose travel is along the line: 4 (d4, the hand joint: Y along the
        line) or 1 (d1, the lateral joint: Z along the line).
    sensor_resolution : float
        Quantization step of both inclinometer readings [deg]; 0: exact.
    sensor_noise : float
        Standard deviation of the white noise on each reading [deg]; 0: none.
    sensor_seed : int
        Seed of the noise (reproducible).
    k_lateral : float
        Lateral transmission: joint travel per motor angle [m/rad].
    k_vertical : float
        Vertical transmission: joint travel per motor angle [m/rad].
    load_model : int
        The loads the drives get: 1 (:data:`DYNAMIC_LOADS`, the default) the whole arm
        on the moving body (:func:`load_function`) and the rotation's load inertia as a
        signal; 0 (:data:`POSE_LOADS`) the gravity loads of the pose alone on the
        rotation and stretch drives (:func:`gravity_loads`), the paper's model, whose
        rotation drive holds the arm's inertia in its own ``P``.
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
    y_base: float = 0.0
    r_gyration_pitch: float = 0.35
    k_pitch_wheels: float = 5000.0
    I_pitch: float = 0.0
    K_pitch: float = 0.0
    c_pitch: float = 60.0
    along_line_joint: int = 4
    sensor_resolution: float = 0.0
    sensor_noise: float = 0.0
    sensor_seed: int = 0
    k_lateral: float = 0.0025
    k_vertical: float = 0.0025
    load_model: int = 1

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

    @property
    def pitch_inertia(self) -> float:
        """The body's pitch inertia about the suspension [kg·m²]: ``I_pitch`` if given,
        else m_body (l_body² + r_gyration_pitch²)."""
        if self.I_pitch > 0.0:
            return self.I_pitch
        return self.m_body * (self.l_body * self.l_body
                              + self.r_gyration_pitch * self.r_gyration_pitch)

    @property
    def pitch_stiffness(self) -> float:
        """The body's pitch stiffness [N·m/rad]: ``K_pitch`` if given, else
        m_body g l_body + k_pitch_wheels."""
        if self.K_pitch > 0.0:
            return self.K_pitch
        return self.m_body * self.g * self.l_body + self.k_pitch_wheels

    @property
    def transmissions(self) -> tuple[float, float, float, float]:
        """Shaft torque per joint torque or force of rotation [-], stretch, lateral and
        vertical [m/rad]: a joint load times it is the load at the motor shaft [N·m]."""
        return self.k_rotation, self.k_stretch, self.k_lateral, self.k_vertical

    @property
    def d4_along_line(self) -> bool:
        """True if the hand joint d4 (body axis Y) is along the line, False if the
        lateral joint d1 (body axis Z) is."""
        return int(self.along_line_joint) == 4

    def impossibility(self) -> str | None:
        """Why this body cannot exist, or None.

        A body of mass m whose centre of mass hangs l below the line has at least the
        inertia m·l² of a point mass there about any horizontal axis through the
        suspension, roll or pitch, and at least the gravity stiffness m·g·l about each
        (less would need clamps or wheels of negative stiffness); and it needs some
        inertia about both.
        """
        if int(self.load_model) not in (POSE_LOADS, DYNAMIC_LOADS):
            return (f"load_model = {self.load_model!r} must be {DYNAMIC_LOADS} (the whole "
                    f"arm on the moving body) or {POSE_LOADS} (the gravity loads of the pose)")
        if int(self.along_line_joint) not in ALONG_LINE_JOINTS:
            return (f"along_line_joint = {self.along_line_joint!r} must be 4 (the hand "
                    "joint d4 along the line) or 1 (the lateral joint d1 along the line)")
        hanging = self.m_body * self.l_body * self.l_body
        gravity = self.m_body * self.g * self.l_body
        for axis, inertia, stiffness, gyration, spring in (
                ("roll", ("I_body", self.I_body), ("K_body", self.K_body), "r_gyration",
                 "k_clamp"),
                ("pitch", ("I_pitch", self.I_pitch), ("K_pitch", self.K_pitch),
                 "r_gyration_pitch", "k_pitch_wheels")):
            name, value = inertia
            if value > 0.0 and value < hanging:
                return (f"{name} = {value!r} kg.m2 is below m_body*l_body^2 = "
                        f"{hanging:.6g} kg.m2: a body of m_body = {self.m_body!r} kg whose "
                        f"centre of mass hangs l_body = {self.l_body!r} m below the line has "
                        f"at least that {axis} inertia (set {gyration} instead, or {name} "
                        ">= m_body*l_body^2)")
            name, value = stiffness
            if value > 0.0 and value < gravity:
                return (f"{name} = {value!r} N.m/rad is below m_body*g*l_body = "
                        f"{gravity:.6g} N.m/rad, the gravity stiffness of the hanging body"
                        f"{'' if axis == 'roll' else ' in pitch'} ({spring} cannot be "
                        f"negative: set {spring} instead, or {name} >= m_body*g*l_body)")
        if not self.inertia > 0.0:
            return (f"m_body = {self.m_body!r} kg, l_body = {self.l_body!r} m, r_gyration = "
                    f"{self.r_gyration!r} m and no I_body: the body has no roll inertia")
        if not self.pitch_inertia > 0.0:
            return (f"m_body = {self.m_body!r} kg, l_body = {self.l_body!r} m, "
                    f"r_gyration_pitch = {self.r_gyration_pitch!r} m and no I_pitch: the "
                    "body has no pitch inertia")
        return None

    def max_stable_step(self) -> float:
        """Largest RK4 substep [s] that keeps |λ|·dt ≤ :data:`RK4_STEP_BOUND`.

        |λ| of each oscillator is bounded by c/I + sqrt(K/I) (roll and pitch), that
        of the sensor is 1/T_sensor.
        """
        rate = 1.0 / self.T_sensor
        for inertia, damping, stiffness in (
                (self.inertia, self.c_body, self.stiffness),
                (self.pitch_inertia, self.c_pitch, self.pitch_stiffness)):
            if inertia > 0.0:  # (none: refused by impossibility())
                rate = max(rate, damping / inertia + math.sqrt(stiffness / inertia))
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


def rod_inertia(params: BodyParameters) -> float:
    """Inertia of arm 2, a uniform rod of mass m_arm and length l_arm, about its centre
    of mass across the rod: m_arm l_arm²/12 [kg·m²]."""
    return params.m_arm * params.l_arm * params.l_arm / 12.0


def rotation_inertia(params: BodyParameters, d3: float) -> float:
    """Load inertia of the rotation joint about its axis [kg·m²]: the rod (its centre
    at r_a = d3 − l_arm/2 from the axis) and the hand at d3,
    m_arm (r_a² + l_arm²/12) + m_hand d3² (parallel axis)."""
    r_arm = arm_com_radius(params, d3)
    return params.m_arm * r_arm * r_arm + rod_inertia(params) + params.m_hand * d3 * d3


def rotation_inertia_rate(params: BodyParameters, d3: float, d3_d: float) -> float:
    """Time derivative of :func:`rotation_inertia` [kg·m²/s]:
    2 (m_arm r_a + m_hand d3) d3' (r_a' = d3')."""
    lever = params.m_arm * arm_com_radius(params, d3) + params.m_hand * d3
    return 2.0 * lever * d3_d


def own_masses(params: BodyParameters) -> tuple[float, float, float]:
    """The masses the stretch, lateral and vertical drives move themselves [kg] (their
    ``P`` holds them as m·k²): arm and hand, arm and hand, the hand alone."""
    total = params.m_arm + params.m_hand
    return total, total, params.m_hand


def body_axes(params: BodyParameters, phi: float, psi: float) -> tuple[float, float]:
    """(β, γ) [rad or its derivatives]: the body's rotation about +Y (turning Z toward
    X) and about −Z (turning Y toward X) for the roll ``phi`` and pitch ``psi`` (or
    their rates or accelerations): (φ, ψ) when d4 is along the line, (ψ, φ) when d1
    is."""
    return (phi, psi) if params.d4_along_line else (psi, phi)


def load_function(params: BodyParameters) -> Callable[..., tuple[float, float, float, float]]:
    """The loads on the four joints for fixed ``params``: ``f(θ2, θ2', θ2'', d3, d3',
    d3'', d1, d1', d1'', d4, d4', d4'', β, β', β'', γ, γ', γ'')`` -> (rotation [N·m],
    stretch, lateral, vertical [N]), positive opposing positive motion.

    Each joint carries what it moves beyond the inertia its drive models itself (the
    rotation drive its load inertia :func:`rotation_inertia`, given as a signal; the
    screw drives the masses of :func:`own_masses`): the generalized force
    Q_j = Σ m A·∂p/∂q_j of the two point masses (arm centre of mass, hand; positions p
    as in :func:`moment_function`, δ = 0 for the arm and 1 for the hand along Y) with

        A = p'' + α × p + 2 ω × p' − g_b,

    in body axes: the body turning by β about +Y and γ about −Z (:func:`body_axes`)
    with ω = (0, β', −γ') and α = (0, β'', −γ''), gravity g_b = (−g, −γ g, −β g)
    (first order in the small body angles; ω × (ω × p) is of second order and left
    out), and, for the rotation, the rod's own m_arm l_arm²/12 (θ2'' + β''). Less the
    drives' own terms this is, beside gravity: the centrifugal pull on the stretch
    −(m_arm r_a + m_hand d3) θ2'², the Coriolis torque 2 (m_arm r_a + m_hand d3) d3' θ2'
    on the rotation, the reactions between the joints (d1'' on the rotation and the
    stretch, the arm's motion on the lateral joint), and the body's motion.
    """
    m_arm, m_hand, g = params.m_arm, params.m_hand, params.g
    x_base, y_base, z_base = -params.h_base, params.y_base, params.z_base
    half_arm, rod = 0.5 * params.l_arm, rod_inertia(params)
    m_stretch, m_lateral, m_vertical = own_masses(params)
    sin, cos = math.sin, math.cos

    def loads(theta2: float, theta2_d: float, theta2_dd: float, d3: float, d3_d: float,
              d3_dd: float, d1: float, d1_d: float, d1_dd: float, d4: float, d4_d: float,
              d4_dd: float, beta: float, beta_d: float, beta_dd: float, gamma: float,
              gamma_d: float, gamma_dd: float) -> tuple[float, float, float, float]:
        s, c = sin(theta2), cos(theta2)
        theta_sq = theta2_d * theta2_d
        # The parts of x'' and z'' common to both masses (r' = d3', r'' = d3'') and
        # those per unit radius, without θ2'' (the rotation drive models J θ2'').
        x_common = d3_dd * s + 2.0 * d3_d * theta2_d * c
        z_common = d1_dd + d3_dd * c - 2.0 * d3_d * theta2_d * s
        x_turn, z_turn = theta2_dd * c, -theta2_dd * s
        rotation, stretch, lateral, vertical = rod * beta_dd, 0.0, 0.0, 0.0
        for mass, r, y, y_d, y_dd, on_d4 in ((m_arm, d3 - half_arm, y_base, 0.0, 0.0, False),
                                             (m_hand, d3, y_base + d4, d4_d, d4_dd, True)):
            x, z = x_base + r * s, z_base + d1 + r * c
            v_x = d3_d * s + r * theta2_d * c
            v_z = d1_d + d3_d * c - r * theta2_d * s
            # A without the θ2'' terms, which only the other joints see.
            a_x = (x_common - r * theta_sq * s + beta_dd * z + gamma_dd * y
                   + 2.0 * (beta_d * v_z + gamma_d * y_d) + g)
            a_z = z_common - r * theta_sq * c - beta_dd * x - 2.0 * beta_d * v_x + beta * g
            a_y = y_dd - gamma_dd * x - 2.0 * gamma_d * v_x + gamma * g
            rotation += mass * r * (a_x * c - a_z * s)
            full_x, full_z = a_x + r * x_turn, a_z + r * z_turn
            stretch += mass * (full_x * s + full_z * c)
            lateral += mass * full_z
            if on_d4:  # ∂p/∂d4 = (0, 1, 0) for the hand only
                vertical += mass * a_y
        return (rotation, stretch - m_stretch * d3_dd, lateral - m_lateral * d1_dd,
                vertical - m_vertical * d4_dd)

    return loads


#: Time offset [s] of the symmetric stencil that gives the loads' first and second time
#: derivatives along the extrapolated motion (:func:`load_terms`). The loads are smooth
#: in time over it: the stencil's truncation, at most about 2e-6 of the derivatives at
#: brisk rates (tests/fmus/body_tilt/test_one_arm.py), and its rounding (about 1e-9 N·m/s² on the
#: second derivative) are far below what the drives feel from extrapolating the loads
#: over a step.
LOAD_STENCIL = 1e-3


def load_terms(params: BodyParameters) -> Callable[..., tuple[tuple[float, ...], ...]]:
    """The joint loads with their first and second time derivatives, for fixed
    ``params``: ``f(joints, body)`` -> (loads, rates, accelerations), four each (joint
    units: N·m, N and per second, per second squared).

    ``joints`` holds (q, q', q'', q''') of rotation, stretch, lateral and vertical,
    ``body`` (β, β', β'', γ, γ', γ'') (:func:`body_axes`). Along the motion
    extrapolated from them (the joints with constant jerk, the body with constant
    acceleration) :func:`load_function` is evaluated at −δ, 0 and +δ
    (:data:`LOAD_STENCIL`): rate = (L₊ − L₋)/2δ, acceleration = (L₊ − 2L₀ + L₋)/δ².
    """
    loads = load_function(params)
    delta = LOAD_STENCIL

    # Written out for the four joints (no lists, no generators: 3 evaluations per
    # drive_loads, 3 drive_loads per 10-ms step); the same operations in the same order.
    two_delta, delta_sq = 2.0 * delta, delta * delta

    def at(joints: tuple[tuple[float, float, float, float], ...],
           body: tuple[float, ...], tau: float) -> tuple[float, float, float, float]:
        (th, th_d, th_dd, th_j), (st, st_d, st_dd, st_j), (la, la_d, la_dd, la_j), \
            (ve, ve_d, ve_dd, ve_j) = joints
        beta, beta_d, beta_dd, gamma, gamma_d, gamma_dd = body
        return loads(th + tau * (th_d + tau * (0.5 * th_dd + tau * th_j / 6.0)),
                     th_d + tau * (th_dd + 0.5 * tau * th_j), th_dd + tau * th_j,
                     st + tau * (st_d + tau * (0.5 * st_dd + tau * st_j / 6.0)),
                     st_d + tau * (st_dd + 0.5 * tau * st_j), st_dd + tau * st_j,
                     la + tau * (la_d + tau * (0.5 * la_dd + tau * la_j / 6.0)),
                     la_d + tau * (la_dd + 0.5 * tau * la_j), la_dd + tau * la_j,
                     ve + tau * (ve_d + tau * (0.5 * ve_dd + tau * ve_j / 6.0)),
                     ve_d + tau * (ve_dd + 0.5 * tau * ve_j), ve_dd + tau * ve_j,
                     beta + tau * (beta_d + 0.5 * tau * beta_dd), beta_d + tau * beta_dd,
                     beta_dd, gamma + tau * (gamma_d + 0.5 * tau * gamma_dd),
                     gamma_d + tau * gamma_dd, gamma_dd)

    def terms(joints: tuple[tuple[float, float, float, float], ...],
              body: tuple[float, ...]) -> tuple[tuple[float, ...], ...]:
        b0, b1, b2, b3 = at(joints, body, -delta)
        now = n0, n1, n2, n3 = at(joints, body, 0.0)
        a0, a1, a2, a3 = at(joints, body, delta)
        rates = ((a0 - b0) / two_delta, (a1 - b1) / two_delta, (a2 - b2) / two_delta,
                 (a3 - b3) / two_delta)
        accelerations = ((a0 - 2.0 * n0 + b0) / delta_sq, (a1 - 2.0 * n1 + b1) / delta_sq,
                         (a2 - 2.0 * n2 + b2) / delta_sq, (a3 - 2.0 * n3 + b3) / delta_sq)
        return now, rates, accelerations

    return terms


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


def pose_loads(params: BodyParameters, arm: ArmInputs
               ) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """The shaft loads [N·m], their rates [N·m/s] and accelerations [N·m/s²] of
    :data:`POSE_LOADS`: the gravity loads of the pose on the rotation and stretch drives
    (:func:`gravity_loads`, :func:`gravity_load_derivatives` along ``arm``'s motion),
    none on the lateral and vertical drives."""
    th, st = arm.rotation, arm.stretch
    rotation, stretch = gravity_loads(params, th.q, st.q)
    rate, rate_s, acc, acc_s = gravity_load_derivatives(params, th.q, th.qd, th.qdd, st.q,
                                                        st.qd, st.qdd)
    k_rotation, k_stretch = params.k_rotation, params.k_stretch
    return ((k_rotation * rotation, k_stretch * stretch, 0.0, 0.0),
            (k_rotation * rate, k_stretch * rate_s, 0.0, 0.0),
            (k_rotation * acc, k_stretch * acc_s, 0.0, 0.0))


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
