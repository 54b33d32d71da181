"""Robot body of the arm2 live-line robot hanging on the line: equations only, no FMI.

Axes are those of the paper's Fig. 4, fixed to the body: X vertical (up), Y
longitudinal, Z lateral. Joints: θ2 = rotation [rad], d3 = stretch [m], d1 = lateral
[m], d4 = vertical (the hand's travel along Y) [m]. The arm turns and stretches in the
X–Z plane, which d1 shifts along Z; d4 moves the hand along Y, across that plane.

* Kinematics:  X = d3 sin θ2,  Y = d4,  Z = d1 + d3 cos θ2.
* Gravity loads of the pose (positive = opposes positive motion):
  rotation  g cos θ2 (m_arm r_a + m_hand d3) [N·m], r_a = d3 − l_arm/2;
  stretch   (m_arm + m_hand) g sin θ2 [N].
* One arm (``load_model`` 1): the drives' loads are the generalized forces of the
  whole arm (a uniform rod and the hand) on the moving body beyond the inertia each
  drive holds itself (:func:`load_function`): gravity turned with the body, the
  centrifugal, Coriolis and reaction forces between the joints and the body's turning,
  at the motor shafts through k_rotation [-], k_stretch, k_lateral, k_vertical
  [m/rad]; the rotation's load inertia J_load (:func:`rotation_inertia`) is a signal
  for its drive. ``load_model`` 0: the pose's gravity loads on rotation and stretch
  (the paper's; :func:`pose_loads`).
* Body on the line, 2 DOF, small angles: roll φ about the line and pitch ψ about the
  horizontal axis across the line, both through the suspension point. Which body axis
  lies along the line is the parameter ``along_line_joint``: 4 (the default) puts Y,
  the hand joint d4, along the line, so the arm's X–Z plane is across it; 1 puts Z, the
  lateral joint d1 and the arm's plane, along the line. Two point masses (arm centre of
  mass, hand) at p = (x, y, z) = (x_b + r sin θ2, y_b + δ d4, z_b + d1 + r cos θ2)
  (x_b = −h_base, y_b = y_base, z_b = z_base; r = r_a, δ = 0 for the arm, r = d3,
  δ = 1 for the hand) act on the body with the moments::

      M_Y = Σ m [ x z'' − z (x'' + g) ]    (about Y: driven by the arm's plane)
      M_Z = Σ m [ x y'' − y (x'' + g) ]    (about Z: driven by d4, and x'' at y ≠ 0)

  and each axis is a damped pendulum with the masses turning with it::

      (I + J) φ'' + (c + J') φ' + (K + K_arm) φ = M_roll − M_roll,trim
      (I_p + J_p) ψ'' + (c_p + J_p') ψ' + (K_p + K_arm) ψ = M_pitch − M_pitch,trim

  with (M_roll, J) = (M_Y, Σ m (x² + z²)) and (M_pitch, J_p) = (M_Z, Σ m (x² + y²)) when
  d4 is along the line, swapped when d1 is; J' and J_p' their rates and
  K_arm = −Σ m g x for both. Roll: I = m_body (l_body² + r_gyration²), K = m_body g l_body
  + k_clamp (overrides I_body, K_body); pitch: I_p = m_body (l_body² +
  r_gyration_pitch²), K_p = m_body g l_body + k_pitch_wheels (overrides I_pitch,
  K_pitch). A body with I < m_body l_body² or K < m_body g l_body (either axis) cannot
  exist and is refused. The trims are the moments in the initial pose at rest.
* Dual-axis inclinometer, first-order lag per axis::

      T_sensor tilt'       = slope_deg + ψ·180/π − tilt         (along the line)
      T_sensor tilt_cross' = φ·180/π − tilt_cross               (across the line)

  read through a quantizer of step ``sensor_resolution`` and with seeded white noise
  of standard deviation ``sensor_noise`` (:class:`Inclinometer`).

* Normal forces of the joints' bearing and guides (:func:`normal_forces`), for the
  drives' Coulomb friction.
* Load rates and accelerations (published so that a drive can extrapolate its load
  over a step): the first and second time derivatives of the loads along the motion
  extrapolated from the communication point (:func:`load_terms`).

Inside a communication step the joint inputs are extrapolated from their values at
the communication point with constant jerk (constant acceleration when the jerks are
0; the vertical joint always with constant acceleration); the states
[φ, φ', ψ, ψ', tilt, tilt_cross] are integrated with classical RK4 on equal substeps.

Only the standard library is used: the FMU must load without numpy/scipy.
"""

from __future__ import annotations

import copy
import math
import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

# Inside the FMU these modules are top-level; imported from the repository they are
# modules of the fmus.body_tilt package.
try:
    import body_tilt_arm as _arm
except ImportError:
    from . import body_tilt_arm as _arm

ArmInputs, BodyParameters, POSE_LOADS = _arm.ArmInputs, _arm.BodyParameters, _arm.POSE_LOADS
body_axes, load_terms, pose_loads = _arm.body_axes, _arm.load_terms, _arm.pose_loads
rod_inertia = _arm.rod_inertia


def __getattr__(name: str) -> Any:
    """The arm's names (``body_tilt_arm``) read from this module, as before the split."""
    if name.startswith("__") or not hasattr(_arm, name):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(_arm, name)


State = tuple[float, float, float, float, float, float]
"""Body state (φ [rad], φ' [rad/s], ψ [rad], ψ' [rad/s], tilt [deg], tilt_cross [deg]):
roll, its rate, pitch, its rate, and the lagged (exact) along-line and cross-line
inclinometer readings."""


# -- body roll and pitch ------------------------------------------------------------
def body_moment(params: BodyParameters, arm: ArmInputs) -> float:
    """Moment M_Y [N·m] of arm and hand on the body about Y (the axis across the arm's
    plane) for the joint motion ``arm``: the roll moment when d4 is along the line, the
    pitch moment when d1 is (:func:`body_moments`)."""
    theta, stretch, lateral = arm.rotation, arm.stretch, arm.lateral
    return joint_moment(params, theta.q, theta.qd, theta.qdd, stretch.q, stretch.qd,
                        stretch.qdd, lateral.q, lateral.qdd)


def joint_moment(params: BodyParameters, theta2: float, theta2_d: float, theta2_dd: float,
                 d3: float, d3_d: float, d3_dd: float, d1: float, d1_dd: float) -> float:
    """M_Y [N·m] from the joint values (θ2 [rad, rad/s, rad/s²], d3, d1 [m, m/s, m/s²]).

    The vertical joint d4 moves the hand along Y, the axis of this moment, and does
    not enter.
    """
    return moment_function(params)(theta2, theta2_d, theta2_dd, d3, d3_d, d3_dd, d1, d1_dd)


def moment_function(params: BodyParameters) -> Callable[..., float]:
    """:func:`joint_moment` for fixed ``params``: ``f(θ2, θ2', θ2'', d3, d3', d3'', d1,
    d1'')`` [N·m], with the parameters bound once (the model's integrator and loads
    evaluate the same numbers through :func:`arm_body_function`).

    Arm and hand are point masses on the body; a mass m at (x, z) relative to the
    suspension point (X up, Z lateral) needs the force m (p'' − g⃗), g⃗ = (−g, 0), from
    the body, which feels the opposite force, of moment m [x z'' − z (x'' + g)] about
    the axis +Y (it turns Z toward X). The arm is a uniform rod: turning, its own
    inertia about its centre of mass (:func:`rod_inertia`) needs the moment
    m_arm l_arm²/12 · θ2'' from the body, which feels the opposite.
    """
    m_arm, m_hand, g = params.m_arm, params.m_hand, params.g
    x_base, z_base, half_arm = -params.h_base, params.z_base, 0.5 * params.l_arm
    rod = rod_inertia(params)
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
        return moment_arm + m_hand * (x * zdd - z * (xdd + g)) - rod * theta2_dd

    return moment


def arm_function(params: BodyParameters) -> Callable[..., tuple[float, float, float]]:
    """The masses' share of a rotation about Y for fixed ``params``: ``f(θ2, θ2', d3,
    d3', d1, d1')`` -> (J [kg·m²], J' [kg·m²/s], K_arm [N·m/rad]) (the roll's when d4
    is along the line, the pitch's when d1 is).

    Arm and hand are point masses at (x, z) on the body (as :func:`moment_function`);
    as the body turns by φ about Y they turn with it, so they add their inertia about
    Y, J = Σ m (x² + z²), to the body's, its rate J' = 2 Σ m (x x' + z z') damps the
    motion (the angular momentum J φ' changes with the pose), and their weight restores
    it like the body's own, K_arm = Σ m g (−x) for masses below the line (small φ; the
    same K_arm about Z). The arm's rod inertia about its centre (:func:`rod_inertia`)
    adds to J, the same in every pose (the rod turns about an axis along Y).
    """
    m_arm, m_hand, g = params.m_arm, params.m_hand, params.g
    x_base, z_base, half_arm = -params.h_base, params.z_base, 0.5 * params.l_arm
    rod = rod_inertia(params)
    sin, cos = math.sin, math.cos

    def terms(theta2: float, theta2_d: float, d3: float, d3_d: float, d1: float,
              d1_d: float) -> tuple[float, float, float]:
        s, c = sin(theta2), cos(theta2)
        inertia, rate, stiffness = rod, 0.0, 0.0
        for mass, r in ((m_arm, d3 - half_arm), (m_hand, d3)):
            x, z = x_base + r * s, z_base + d1 + r * c
            x_d = d3_d * s + r * theta2_d * c
            z_d = d1_d + d3_d * c - r * theta2_d * s
            inertia += mass * (x * x + z * z)
            rate += 2.0 * mass * (x * x_d + z * z_d)
            stiffness -= mass * g * x
        return inertia, rate, stiffness

    return terms


def cross_function(params: BodyParameters) -> Callable[..., tuple[float, float, float]]:
    """The moment about Z and the masses' share of a rotation about Z, for fixed
    ``params``: ``f(θ2, θ2', θ2'', d3, d3', d3'', d4, d4', d4'')`` -> (M_Z [N·m],
    J_Z [kg·m²], J_Z' [kg·m²/s]).

    Z is the body axis in the arm's plane, horizontal (the lateral joint's direction).
    A point mass at (x, y) in the body's X–Y plane (y = y_base for the arm's centre of
    mass, y_base + d4 for the hand) needs the force m (p'' − g⃗) from the body, which
    feels the opposite force, of moment m [x y'' − y (x'' + g)] about +Z (it turns Y
    toward X). The arm's own motion enters through x'' of the masses off the plane
    y = 0; the hand joint d4 through y''. J_Z = Σ m (x² + y²) and J_Z' = 2 Σ m (x x' +
    y y') are the masses' inertia about Z and its rate; the rod along (sin θ2, 0,
    cos θ2) adds m_arm l_arm²/12 · sin²θ2 to J_Z (:func:`rod_inertia`).
    """
    m_arm, m_hand, g = params.m_arm, params.m_hand, params.g
    x_base, y_base, half_arm = -params.h_base, params.y_base, 0.5 * params.l_arm
    rod = rod_inertia(params)
    sin, cos = math.sin, math.cos

    def terms(theta2: float, theta2_d: float, theta2_dd: float, d3: float, d3_d: float,
              d3_dd: float, d4: float, d4_d: float, d4_dd: float
              ) -> tuple[float, float, float]:
        s, c = sin(theta2), cos(theta2)
        x_common = d3_dd * s + 2.0 * d3_d * theta2_d * c
        x_angular = theta2_dd * c - theta2_d * theta2_d * s
        moment, inertia, rate = 0.0, rod * s * s, 2.0 * rod * s * c * theta2_d
        for mass, r, y, y_d, y_dd in ((m_arm, d3 - half_arm, y_base, 0.0, 0.0),
                                      (m_hand, d3, y_base + d4, d4_d, d4_dd)):
            x = x_base + r * s
            x_d = d3_d * s + r * theta2_d * c
            x_dd = x_common + r * x_angular
            moment += mass * (x * y_dd - y * (x_dd + g))
            inertia += mass * (x * x + y * y)
            rate += 2.0 * mass * (x * x_d + y * y_d)
        return moment, inertia, rate

    return terms


def arm_body_function(params: BodyParameters) -> Callable[..., tuple[float, ...]]:
    """:func:`moment_function`, :func:`arm_function` and :func:`cross_function` in one,
    for fixed ``params``: ``f(θ2, θ2', θ2'', d3, d3', d3'', d1, d1', d1'', d4, d4',
    d4'')`` -> (M_Y [N·m], J [kg·m²], J' [kg·m²/s], K_arm [N·m/rad], M_Z [N·m], J_Z
    [kg·m²], J_Z' [kg·m²/s]).

    Each result is computed by the very operations of those three functions (the same
    numbers, bit for bit); the terms they share (sin θ2 and cos θ2, the masses'
    positions, velocities and x'') are computed once. The integrator evaluates it 21
    times per 10-ms step.
    """
    m_arm, m_hand, g = params.m_arm, params.m_hand, params.g
    x_base, y_base, z_base = -params.h_base, params.y_base, params.z_base
    half_arm, rod = 0.5 * params.l_arm, rod_inertia(params)
    sin, cos = math.sin, math.cos

    def terms(theta2: float, theta2_d: float, theta2_dd: float, d3: float, d3_d: float,
              d3_dd: float, d1: float, d1_d: float, d1_dd: float, d4: float, d4_d: float,
              d4_dd: float) -> tuple[float, ...]:
        s, c = sin(theta2), cos(theta2)
        theta_sq = theta2_d * theta2_d
        x_common = d3_dd * s + 2.0 * d3_d * theta2_d * c
        x_angular = theta2_dd * c - theta_sq * s
        z_common = d1_dd + d3_dd * c - 2.0 * d3_d * theta2_d * s
        z_angular = -(theta2_dd * s + theta_sq * c)
        z_slide = z_base + d1
        # The arm's centre of mass (r = d3 − l_arm/2; y = y_base, at rest along Y).
        r = d3 - half_arm
        x, z = x_base + r * s, z_slide + r * c
        x_d = d3_d * s + r * theta2_d * c
        z_d = d1_d + d3_d * c - r * theta2_d * s
        xdd, zdd = x_common + r * x_angular, z_common + r * z_angular
        moment_arm = m_arm * (x * zdd - z * (xdd + g))
        inertia = rod + m_arm * (x * x + z * z)
        rate = 0.0 + 2.0 * m_arm * (x * x_d + z * z_d)
        stiffness = 0.0 - m_arm * g * x
        y, y_d, y_dd = y_base, 0.0, 0.0
        across = 0.0 + m_arm * (x * y_dd - y * (xdd + g))
        inertia_z = rod * s * s + m_arm * (x * x + y * y)
        rate_z = 2.0 * rod * s * c * theta2_d + 2.0 * m_arm * (x * x_d + y * y_d)
        # The hand (r = d3; y = y_base + d4).
        x, z = x_base + d3 * s, z_slide + d3 * c
        x_d = d3_d * s + d3 * theta2_d * c
        z_d = d1_d + d3_d * c - d3 * theta2_d * s
        xdd, zdd = x_common + d3 * x_angular, z_common + d3 * z_angular
        in_plane = moment_arm + m_hand * (x * zdd - z * (xdd + g)) - rod * theta2_dd
        inertia += m_hand * (x * x + z * z)
        rate += 2.0 * m_hand * (x * x_d + z * z_d)
        stiffness -= m_hand * g * x
        y, y_d = y_base + d4, d4_d
        across += m_hand * (x * d4_dd - y * (xdd + g))
        inertia_z += m_hand * (x * x + y * y)
        rate_z += 2.0 * m_hand * (x * x_d + y * y_d)
        return in_plane, inertia, rate, stiffness, across, inertia_z, rate_z

    return terms


def body_moments(params: BodyParameters, arm: ArmInputs) -> tuple[float, float]:
    """(M_roll, M_pitch) [N·m] of arm and hand on the body for the joint motion ``arm``:
    (M_Y, M_Z) of :func:`joint_moment` and :func:`cross_function` when d4 is along the
    line, (M_Z, M_Y) when d1 is."""
    theta, stretch, vertical = arm.rotation, arm.stretch, arm.vertical
    in_plane = body_moment(params, arm)
    across, _, _ = cross_function(params)(theta.q, theta.qd, theta.qdd, stretch.q,
                                          stretch.qd, stretch.qdd, vertical.q, vertical.qd,
                                          vertical.qdd)
    return (in_plane, across) if params.d4_along_line else (across, in_plane)


def trim_moment(params: BodyParameters, arm: ArmInputs) -> float:
    """M_roll,trim [N·m]: the roll moment in the pose of ``arm`` at rest (velocities and
    accelerations 0)."""
    return body_moments(params, arm.at_rest())[0]


def trim_moments(params: BodyParameters, arm: ArmInputs) -> tuple[float, float]:
    """(M_roll,trim, M_pitch,trim) [N·m]: the moments in the pose of ``arm`` at rest."""
    return body_moments(params, arm.at_rest())


def arm_shares(params: BodyParameters, arm: ArmInputs
               ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The masses' share (J, J', K_arm) of the roll and of the pitch for the joint
    motion ``arm`` (:func:`arm_function` about Y, :func:`cross_function` about Z; K_arm
    = −Σ m g x for both)."""
    th, st, la, ve = arm.rotation, arm.stretch, arm.lateral, arm.vertical
    j_y, rate_y, stiffness = arm_function(params)(th.q, th.qd, st.q, st.qd, la.q, la.qd)
    _, j_z, rate_z = cross_function(params)(th.q, th.qd, th.qdd, st.q, st.qd, st.qdd,
                                            ve.q, ve.qd, ve.qdd)
    about_y, about_z = (j_y, rate_y, stiffness), (j_z, rate_z, stiffness)
    return (about_y, about_z) if params.d4_along_line else (about_z, about_y)


def equilibrium_phi(params: BodyParameters, arm: ArmInputs, m_trim: float) -> float:
    """Static roll φ [rad] = (M_roll − M_roll,trim)/(K + K_arm) with the arm at rest in
    ``arm``'s pose (K = :attr:`BodyParameters.stiffness`, K_arm of :func:`arm_shares`).

    Raises
    ------
    ZeroDivisionError
        If K + K_arm = 0 (no restoring moment, no equilibrium).
    """
    pose = arm.at_rest()
    stiffness = arm_shares(params, pose)[0][2]
    return (trim_moment(params, arm) - m_trim) / (params.stiffness + stiffness)


def equilibrium_psi(params: BodyParameters, arm: ArmInputs, m_trim_pitch: float) -> float:
    """Static pitch ψ [rad] = (M_pitch − M_pitch,trim)/(K_p + K_arm) with the arm at rest
    in ``arm``'s pose (K_p = :attr:`BodyParameters.pitch_stiffness`).

    Raises
    ------
    ZeroDivisionError
        If K_p + K_arm = 0 (no restoring moment, no equilibrium).
    """
    pose = arm.at_rest()
    stiffness = arm_shares(params, pose)[1][2]
    return ((trim_moments(params, arm)[1] - m_trim_pitch)
            / (params.pitch_stiffness + stiffness))


def derivatives(params: BodyParameters, state: State, moments: tuple[float, float],
                roll_arm: tuple[float, float, float] = (0.0, 0.0, 0.0),
                pitch_arm: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> State:
    """Time derivative of the state for the net moments ``moments`` = (M_roll −
    M_roll,trim, M_pitch − M_pitch,trim) [N·m] and the masses' shares (J, J', K_arm) of
    :func:`arm_shares`: (I + J) φ'' = M − (c + J') φ' − (K + K_arm) φ, the same for ψ
    with the pitch parameters, and the two sensor lags."""
    phi, phi_dot, psi, psi_dot, tilt, tilt_cross = state
    inertia, rate, stiffness = roll_arm
    phi_ddot = ((moments[0] - (params.c_body + rate) * phi_dot
                 - (params.stiffness + stiffness) * phi) / (params.inertia + inertia))
    inertia, rate, stiffness = pitch_arm
    psi_ddot = ((moments[1] - (params.c_pitch + rate) * psi_dot
                 - (params.pitch_stiffness + stiffness) * psi)
                / (params.pitch_inertia + inertia))
    tilt_dot = (params.slope_deg + math.degrees(psi) - tilt) / params.T_sensor
    cross_dot = (math.degrees(phi) - tilt_cross) / params.T_sensor
    return phi_dot, phi_ddot, psi_dot, psi_ddot, tilt_dot, cross_dot


def substeps(h: float, max_step: float) -> tuple[int, float]:
    """Number and length [s] of equal RK4 substeps of at most ``max_step`` covering h."""
    count = max(1, math.ceil(h / max_step - 1e-9))
    return count, h / count


def quantize(value: float, step: float) -> float:
    """``value`` rounded to the nearest multiple of ``step`` (halves away from −∞:
    step·floor(value/step + 1/2)); ``step`` = 0: ``value`` itself."""
    if step <= 0.0:
        return value
    return step * math.floor(value / step + 0.5)


class Inclinometer:
    """What the dual-axis inclinometer reports from its lagged readings.

    Each reading is the lagged value plus a white-noise sample (normal, standard
    deviation ``sensor_noise`` [deg]; one sample per axis per :meth:`sample`, along
    first, from ``random.Random(sensor_seed)``: the same seed gives the same sequence),
    then quantized to ``sensor_resolution`` [deg] (:func:`quantize`). The along-line
    reading is quantized as the absolute angle (slope included). With both parameters
    0 the readings are the lagged values exactly.
    """

    def __init__(self, params: BodyParameters) -> None:
        self.resolution = float(params.sensor_resolution)
        self.noise_std = float(params.sensor_noise)
        self.random = random.Random(int(params.sensor_seed)) if self.noise_std > 0.0 else None
        self.noise = (0.0, 0.0)

    def sample(self) -> None:
        """Draw the noise of the next sample of both axes (no effect without noise)."""
        if self.random is not None:
            gauss, std = self.random.gauss, self.noise_std
            self.noise = (gauss(0.0, std), gauss(0.0, std))

    def read(self, tilt: float, tilt_cross: float) -> tuple[float, float]:
        """(along-line, cross-line) readings [deg] of the lagged values."""
        if self.random is None and self.resolution <= 0.0:
            return tilt, tilt_cross
        return (quantize(tilt + self.noise[0], self.resolution),
                quantize(tilt_cross + self.noise[1], self.resolution))


class BodyKernels:
    """The model's equations with its parameters bound, made once per model (a model's
    parameters never change): :func:`arm_body_function` and :func:`load_terms` of
    ``params``.

    Attributes
    ----------
    arm_body : callable
        :func:`arm_body_function` of ``params``: the moments and the masses' shares.
    terms : callable
        :func:`load_terms` of ``params``: the drives' loads and their derivatives.
    """

    __slots__ = ("arm_body", "terms")

    def __init__(self, params: BodyParameters) -> None:
        self.arm_body = arm_body_function(params)
        self.terms = load_terms(params)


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
        Roll trim moment [N·m] (see :func:`trim_moments`).
    phi, phi_dot : float
        Roll [rad] and its rate [rad/s].
    tilt : float
        Lagged along-line inclinometer reading, slope + pitch [deg] (before
        quantization and noise).
    m_trim_pitch : float
        Pitch trim moment [N·m].
    psi, psi_dot : float
        Pitch [rad] and its rate [rad/s].
    tilt_cross : float
        Lagged cross-line inclinometer reading, the roll [deg].
    """

    params: BodyParameters
    max_internal_step: float
    m_trim: float
    phi: float = 0.0
    phi_dot: float = 0.0
    tilt: float = 0.0
    m_trim_pitch: float = 0.0
    psi: float = 0.0
    psi_dot: float = 0.0
    tilt_cross: float = 0.0

    @classmethod
    def trimmed(cls, params: BodyParameters, arm: ArmInputs,
                max_internal_step: float) -> BodyTiltModel:
        """Model at rest, trimmed for the pose of ``arm``: φ = ψ = 0, tilt = slope_deg,
        tilt_cross = 0."""
        roll, pitch = trim_moments(params, arm)
        return cls(params, max_internal_step, roll, 0.0, 0.0, params.slope_deg, pitch)

    @property
    def state(self) -> State:
        """(φ [rad], φ' [rad/s], ψ [rad], ψ' [rad/s], tilt [deg], tilt_cross [deg])."""
        return self.phi, self.phi_dot, self.psi, self.psi_dot, self.tilt, self.tilt_cross

    @state.setter
    def state(self, value: State) -> None:
        (self.phi, self.phi_dot, self.psi, self.psi_dot, self.tilt,
         self.tilt_cross) = value

    def __post_init__(self) -> None:
        self._step_length = min(self.max_internal_step, self.params.max_stable_step())
        self._kernels = BodyKernels(self.params)

    def __getstate__(self) -> dict:
        # The kernels are closures (not picklable); they follow from ``params``.
        state = dict(self.__dict__)
        state.pop("_kernels", None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._kernels = BodyKernels(self.params)

    def __deepcopy__(self, memo: dict) -> BodyTiltModel:
        """A copy (an FMU state) that shares the kernels instead of making them anew:
        they hold only numbers of ``params``, which the copy has equal, and never
        change."""
        twin = type(self).__new__(type(self))
        memo[id(self)] = twin
        for name, value in self.__dict__.items():
            twin.__dict__[name] = value if name == "_kernels" else copy.deepcopy(value, memo)
        return twin

    def step_length(self) -> float:
        """Substep bound [s]: max_internal_step, tightened for fast parameters."""
        return self._step_length

    def body_accelerations(self, arm: ArmInputs) -> tuple[float, float]:
        """(φ'', ψ'') [rad/s²] of the present state for the joint motion ``arm``.

        The numbers of :func:`body_moments` and :func:`arm_shares` from the model's
        kernels, the moment about Z and its shares evaluated once for both."""
        p, kernels = self.params, self._kernels
        th, st, la, ve = arm.rotation, arm.stretch, arm.lateral, arm.vertical
        in_plane, j_y, rate_y, stiffness, across, j_z, rate_z = kernels.arm_body(
            th.q, th.qd, th.qdd, st.q, st.qd, st.qdd, la.q, la.qd, la.qdd, ve.q, ve.qd, ve.qdd)
        about_y, about_z = (j_y, rate_y, stiffness), (j_z, rate_z, stiffness)
        if p.d4_along_line:
            (roll, pitch), (roll_arm, pitch_arm) = (in_plane, across), (about_y, about_z)
        else:
            (roll, pitch), (roll_arm, pitch_arm) = (across, in_plane), (about_z, about_y)
        rates = derivatives(p, self.state, (roll - self.m_trim, pitch - self.m_trim_pitch),
                            roll_arm, pitch_arm)
        return rates[1], rates[3]

    def drive_loads(self, arm: ArmInputs, jerks: tuple[float, float, float, float]
                    ) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
        """The loads at the four motor shafts [N·m], their rates [N·m/s] and
        accelerations [N·m/s²] (:func:`load_terms` times the transmissions) for the
        joint motion ``arm`` with the joints' ``jerks`` and the body's present state and
        accelerations (:meth:`body_accelerations` for ``arm``)."""
        p = self.params
        if int(p.load_model) == POSE_LOADS:
            return pose_loads(p, arm)
        phi_dd, psi_dd = self.body_accelerations(arm)
        beta, gamma = body_axes(p, self.phi, self.psi)
        beta_d, gamma_d = body_axes(p, self.phi_dot, self.psi_dot)
        beta_dd, gamma_dd = body_axes(p, phi_dd, psi_dd)
        th, st, la, ve = arm.rotation, arm.stretch, arm.lateral, arm.vertical
        j0, j1, j2, j3 = jerks
        (l0, l1, l2, l3), (r0, r1, r2, r3), (a0, a1, a2, a3) = self._kernels.terms(
            ((th.q, th.qd, th.qdd, j0), (st.q, st.qd, st.qdd, j1), (la.q, la.qd, la.qdd, j2),
             (ve.q, ve.qd, ve.qdd, j3)), (beta, beta_d, beta_dd, gamma, gamma_d, gamma_dd))
        k0, k1, k2, k3 = p.transmissions
        return ((k0 * l0, k1 * l1, k2 * l2, k3 * l3), (k0 * r0, k1 * r1, k2 * r2, k3 * r3),
                (k0 * a0, k1 * a1, k2 * a2, k3 * a3))

    def advance(self, h: float, arm: ArmInputs) -> None:
        """Integrate over ``h`` [s] with the joints extrapolated from ``arm``.

        ``arm`` holds the joint values at the start of the step; inside it,
        q(τ) = q + qd τ + qdd τ²/2 and qd(τ) = qd + qdd τ.
        """
        th, st, la, ve = arm.rotation, arm.stretch, arm.lateral, arm.vertical
        self.integrate(h, (th.q, th.qd, th.qdd), (st.q, st.qd, st.qdd),
                       (la.q, la.qd, la.qdd), vertical=(ve.q, ve.qd, ve.qdd))

    def integrate(self, h: float, rotation: tuple[float, float, float],
                  stretch: tuple[float, float, float],
                  lateral: tuple[float, float, float],
                  jerks: tuple[float, float, float] = (0.0, 0.0, 0.0),
                  vertical: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """:meth:`advance` with the joints as (q, qd, qdd) tuples (no objects built).

        ``jerks`` (rotation, stretch, lateral) [/s³] extrapolate the joints with
        constant jerk instead: q(τ) = q + qd τ + qdd τ²/2 + qddd τ³/6,
        qd(τ) = qd + qdd τ + qddd τ²/2, qdd(τ) = qdd + qddd τ. All zero (the default):
        constant acceleration, computed exactly as without them. ``vertical`` (d4 [m,
        m/s, m/s²]) is extrapolated with constant acceleration; it enters the moments
        about Z (the hand's position along Y).
        """
        if h <= 0.0:
            return
        p = self.params
        count, dt = substeps(h, self.step_length())
        th_q, th_qd, th_qdd = rotation
        st_q, st_qd, st_qdd = stretch
        la_q, la_qd, la_qdd = lateral
        ve_q, ve_qd, ve_qdd = vertical
        th_j, st_j, la_j = jerks

        arm_body = self._kernels.arm_body
        d4_along = p.d4_along_line
        m_trim, m_trim_pitch = self.m_trim, self.m_trim_pitch
        c_body, k_body, i_body = p.c_body, p.stiffness, p.inertia
        c_pitch, k_pitch, i_pitch = p.c_pitch, p.pitch_stiffness, p.pitch_inertia

        def stage(tau: float) -> tuple[float, ...]:
            """(M_roll − trim, I + J, c + J', K + K_arm, then the same for the pitch)
            with the joint motion extrapolated to τ with constant jerk (all zero:
            constant acceleration)."""
            th = th_q + tau * (th_qd + tau * (0.5 * th_qdd + tau * th_j / 6.0))
            th_d = th_qd + tau * (th_qdd + 0.5 * tau * th_j)
            th_dd = th_qdd + tau * th_j
            st = st_q + tau * (st_qd + tau * (0.5 * st_qdd + tau * st_j / 6.0))
            st_d = st_qd + tau * (st_qdd + 0.5 * tau * st_j)
            st_dd = st_qdd + tau * st_j
            la = la_q + tau * (la_qd + tau * (0.5 * la_qdd + tau * la_j / 6.0))
            la_d = la_qd + tau * (la_qdd + 0.5 * tau * la_j)
            ve = ve_q + tau * (ve_qd + 0.5 * tau * ve_qdd)
            ve_d = ve_qd + tau * ve_qdd
            in_plane, inertia, rate, stiffness, across, inertia_z, rate_z = arm_body(
                th, th_d, th_dd, st, st_d, st_dd, la, la_d, la_qdd + tau * la_j, ve, ve_d,
                ve_qdd)
            if d4_along:
                return (in_plane - m_trim, i_body + inertia, c_body + rate,
                        k_body + stiffness, across - m_trim_pitch, i_pitch + inertia_z,
                        c_pitch + rate_z, k_pitch + stiffness)
            return (across - m_trim, i_body + inertia_z, c_body + rate_z, k_body + stiffness,
                    in_plane - m_trim_pitch, i_pitch + inertia, c_pitch + rate,
                    k_pitch + stiffness)

        # derivatives() inlined (4 evaluations per substep): φ'' = (M − c φ' − K φ)/I
        # with the masses' share in I, c and K, the same for ψ, and the sensor lags
        # tilt' = (slope + deg(ψ) − tilt)/T, tilt_cross' = (deg(φ) − tilt_cross)/T.
        slope, t_sensor, degrees = p.slope_deg, p.T_sensor, math.degrees
        phi, phi_dot, psi, psi_dot, tilt, cross_tilt = self.state
        half, w = 0.5 * dt, dt / 6.0
        start = stage(0.0)
        for k in range(count):
            tau = k * dt
            mid, end = stage(tau + half), stage(tau + dt)
            m0, i0, c0, k0, n0, j0, e0, s0 = start
            m1, i1, c1, k1, n1, j1, e1, s1 = mid
            m2, i2, c2, k2, n2, j2, e2, s2 = end
            a1 = (m0 - c0 * phi_dot - k0 * phi) / i0
            p1 = (n0 - e0 * psi_dot - s0 * psi) / j0
            b1 = (slope + degrees(psi) - tilt) / t_sensor
            x1 = (degrees(phi) - cross_tilt) / t_sensor
            phi2, rate2, psi2, prate2 = (phi + half * phi_dot, phi_dot + half * a1,
                                         psi + half * psi_dot, psi_dot + half * p1)
            tilt2, cross2 = tilt + half * b1, cross_tilt + half * x1
            a2 = (m1 - c1 * rate2 - k1 * phi2) / i1
            p2 = (n1 - e1 * prate2 - s1 * psi2) / j1
            b2 = (slope + degrees(psi2) - tilt2) / t_sensor
            x2 = (degrees(phi2) - cross2) / t_sensor
            phi3, rate3, psi3, prate3 = (phi + half * rate2, phi_dot + half * a2,
                                         psi + half * prate2, psi_dot + half * p2)
            tilt3, cross3 = tilt + half * b2, cross_tilt + half * x2
            a3 = (m1 - c1 * rate3 - k1 * phi3) / i1
            p3 = (n1 - e1 * prate3 - s1 * psi3) / j1
            b3 = (slope + degrees(psi3) - tilt3) / t_sensor
            x3 = (degrees(phi3) - cross3) / t_sensor
            phi4, rate4, psi4, prate4 = (phi + dt * rate3, phi_dot + dt * a3,
                                         psi + dt * prate3, psi_dot + dt * p3)
            tilt4, cross4 = tilt + dt * b3, cross_tilt + dt * x3
            a4 = (m2 - c2 * rate4 - k2 * phi4) / i2
            p4 = (n2 - e2 * prate4 - s2 * psi4) / j2
            b4 = (slope + degrees(psi4) - tilt4) / t_sensor
            x4 = (degrees(phi4) - cross4) / t_sensor
            phi, phi_dot = (phi + w * (phi_dot + 2.0 * (rate2 + rate3) + rate4),
                            phi_dot + w * (a1 + 2.0 * (a2 + a3) + a4))
            psi, psi_dot = (psi + w * (psi_dot + 2.0 * (prate2 + prate3) + prate4),
                            psi_dot + w * (p1 + 2.0 * (p2 + p3) + p4))
            tilt, cross_tilt = (tilt + w * (b1 + 2.0 * (b2 + b3) + b4),
                                cross_tilt + w * (x1 + 2.0 * (x2 + x3) + x4))
            start = end
        self.state = phi, phi_dot, psi, psi_dot, tilt, cross_tilt
