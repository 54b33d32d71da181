"""Monolithic reference of the arm2 system (planner, four servo drives, robot body).

The whole system of ``ssp/arm2`` is written here as ONE model and integrated without
co-simulation coupling. Nothing is imported from the FMUs (``fmus/*/``) or from the
orchestrator (only the comparison bands' rule and the parameter record's writer of
``fmus/sidecar.py``, which run no model): the equations are recoded from their
documentation (the readmes and docstrings of the FMUs; the paper's model with the
decisions of docs/errata.md), and every number is read from the SSP parameter sets
that ``ssp/arm2/SystemStructure.ssd`` binds to its components
(``parameters/table1.ssv`` to ``planner``, ``parameters/physical/<name>.ssv`` to
``rotation``, ``stretch``, ``lateral``, ``vertical`` and ``body``). A set bound to a
component holds that component's bare variable names; they are read here as
``<component>.<name>`` (``rotation.P``, ``planner.via_times``, ``body.z_base``).

Model
-----
State: per joint j in (rotation, stretch, lateral, vertical) the motor
angle θ_j [rad], speed ω_j [rad/s] and current i_j [A] (joint position q_j = k_j θ_j);
then the body roll φ [rad], its rate φ' [rad/s] and the along-line inclinometer
reading ``tilt`` [deg]; then per joint three energy integrals (quadrature states that feed
nothing back): the electrical energy drawn ∫ U_j i_j dt, the copper loss
∫ R_j i_j² dt and the mechanical work on the load ∫ (Q_j + τ_j) ω_j dt [J]; then per
joint the winding temperature T_j [K] of the first-order thermal model
C_j T_j' = R_j i_j² − (T_j − T_ambient)/R_th,j, C_j = tau_th,j / R_th,j, from ambient
(the resistance is constant: the physical set's alpha_R is 0, and this reference refuses
any other); then the body pitch ψ [rad], its rate ψ' [rad/s] and the cross-line
inclinometer reading ``tilt_cross`` [deg]. 34 numbers in all.

* Motors, continuous time (the paper's eq. (10)-(12) with a load torque)::

      P_j ω_j' = K_M,j i_j − Q_j − τ_j(t)
      L_j i_j' = U_j − R_j i_j − K_a,j ω_j
      θ_j'     = ω_j

  τ_j is the torque the joint needs at the motor shaft beyond the motor's own P: with
  ``body.load_model`` = 1 (shipped, the whole arm on the moving body) the generalized
  force of the joint on what it moves (:func:`joint_forces`, vector form: the point
  masses' accelerations in body axes including the body's turning, gravity turned with
  the body, the rod's own inertia for the rotation; inertia included), times the
  body's transmission parameter (k_rot, k_str, k_lat, k_ver), less the masses the
  screw drives' P already holds (arm and hand for stretch and lateral, the hand for
  the vertical joint, P = J_m + m k²). The rotation's P is the motor's own, so the
  arm's inertia about the axis enters through τ_rotation; its Coriolis and
  centrifugal terms and the reactions between the joints with it. The accelerations
  of the four motors and of the body's two axes appear on both sides of these
  equations and the body's (below): they are solved for together, a 6×6 linear system
  per evaluation (:meth:`System.accelerations`). With ``load_model`` = 0 (the paper's
  loads) τ_rotation and τ_stretch are the pose's gravity loads, evaluated
  continuously from the current θ2 = q_rotation and d3 = q_stretch::

      τ_rotation = k_rot · g cos θ2 (m_arm (d3 − l_arm/2) + m_hand d3)
      τ_stretch  = k_str · (m_arm + m_hand) g sin θ2

  and lateral and vertical carry no load (τ = 0).
* Body: 2 DOF, roll φ about the line and pitch ψ about the horizontal axis across
  it, both through the suspension point (small angles), driven by the reaction of the
  two point masses (arm centre of mass at r_a = d3 − l_arm/2 on the arm axis, hand at
  r = d3), evaluated *continuously* from the joint positions, velocities and
  accelerations (q_j'' = k_j ω_j' from the motor equations above). A point mass at
  p = (x, y, z) (X up, Y the hand joint's direction, Z the lateral joint's) with
  F = −m (p'' − g_vec), g_vec = (−g, 0, 0), turns the body by

      τ_y = (p × F)_y = z F_x − x F_z          about +Y (Z toward X)
      τ_z' = −(p × F)_z = y F_x − x F_y        about −Z (Y toward X)

  With ``body.along_line_joint`` = 4 the line is along Y: roll = the rotation about Y
  (driven by τ_y), pitch = the one about −Z (τ_z'); with 1 the line is along Z and the
  two swap. Per axis::

      (I + J) a'' + (c + J') a' + (K + K_arm) a = Σ τ − M_trim
      T_sensor tilt'       = slope_deg + ψ·180/π − tilt
      T_sensor tilt_cross' = φ·180/π − tilt_cross

  with x = −h_base + r sin θ2, z = z_base + d1 + r cos θ2 (r = r_a or d3; d1 =
  q_lateral), y = y_base for the arm and y_base + d4 for the hand (d4 = q_vertical).
  M_trim is Σ τ in the initial pose at rest, so φ = ψ = 0 and tilt = slope at t = 0.
  Roll: I = m_body (l_body² + r_gyration²), K = m_body g l_body + k_clamp, c = c_body
  (overrides ``I_body`` / ``K_body``); pitch: I = m_body (l_body² + r_gyration_pitch²),
  K = m_body g l_body + k_pitch_wheels, c = c_pitch (overrides ``I_pitch`` /
  ``K_pitch``). The point masses turn with the body: about the unit axis a they add
  J = Σ m (|p|² − (a·p)²), its rate J', and the restoring moment of their weight
  K_arm = −Σ m g x (both axes). Arm 2 is a uniform rod: its own inertia about its
  centre, m_arm l_arm²/12, adds m_arm l_arm²/12 (1 − (a·u)²) to J (u its direction),
  and turning it by θ2'' takes m_arm l_arm²/12 θ2'' about Y from the body.
* Drives, discrete time: at every sample instant t_n = n·Tc each drive evaluates the
  exact planned motion (rest-to-rest quintic or cubic segments through the Table-1
  via points, right-continuous at a via time) and the gravity load at t_n, and
  computes (motor-shaft units, reference r = q_ref/k etc.)::

      i_ff = (P α_r + Q + τ(t_n)) / K_M
      u_ff = R i_ff + L P j_r / K_M + K_a ω_r          (j_r: reference jerk / k)

  where P is the inertia the drive carries at t_n (for the rotation of the whole-arm
  model, its motor's plus the arm's about the axis: the drive designs its law on the
  inertia of its load's pose) and τ(t_n) the load beyond it
      u    = u_ff + Kθ (θ_r − θ) + Kω (ω_r − ω) + Ki (i_ff − i) + KI z
      U    = u                         (|u| ≤ U_max, see below)

  and holds U until t_{n+1}. z is the sampled integral of θ_r − θ: z += Tc (θ_r − θ)
  *after* U is computed. The reference covers feasible plans only: a sample at
  which u would exceed ±U_max (where the FMU's drive hands over to its reference
  governor, fmus/joint_motor/readme.md) stops it with an error; the Table-1 plan
  needs at most 13.3 V.
  The gains place the four poles of the continuous error loop at −λ
  (λ = ``bandwidth``). With e = reference − state and load fed forward, the error
  obeys P eω' = K_M ei, L ei' = −(R + Ki) ei − (K_a + Kω) eω − Kθ eθ − KI z,
  z' = eθ, eθ' = eω; its characteristic polynomial is
  s⁴ + (R+Ki)/L s³ + K_M (K_a+Kω)/(P L) s² + K_M Kθ/(P L) s + K_M KI/(P L).
  Equating it to (s + λ)⁴ = s⁴ + 4λ s³ + 6λ² s² + 4λ³ s + λ⁴ gives Ki, Kω, Kθ, KI.
* Initial state: each drive starts at its reference (the plan at t = 0; the
  drives' ``start_at_reference`` default), at rest (ω = 0), the
  armature carrying the current that holds the static load, i = (Q + τ(0))/K_M
  (the loads of the pose at rest),
  with the holding voltage R·i applied before the first sample; integrator z = 0;
  body trimmed (φ = φ' = 0, tilt = slope).

Numerics
--------
Between two samples the input U is constant and the right-hand side is smooth, so
each interval [t_n, t_n+1] is one ``scipy.integrate.solve_ivp`` call (DOP853,
rtol = 1e-10, atol per state scaled to its magnitude, see ``ATOL``); 15000 calls
for 0-15 s at Tc = 1 ms, about 170 s with the whole-arm loads (each evaluation of
the right-hand side solves the 6×6 system of the accelerations, its matrix from seven
evaluations of the residual), about 4 s with the pose's loads. The right-hand side
is plain scalar Python.

Accuracy (``--check``): with |λ|·Tc ≈ 0.1 for the fastest mode DOP853 accepts one
8th-order step per interval, so a tighter rtol alone changes nothing. ``--check``
therefore repeats the run (a) with DOP853 at rtol 1e-12, atol/100 and at least 8
steps per interval (max_step = Tc/8), and (b) with Radau IIA (implicit, order 5,
another family) at rtol 1e-10, and prints the largest difference per column.
Measured with the whole-arm loads, (a) over 0-2 s (the rotation's acceleration and
the first swing of the body; the full 15 s takes about 25 min): q ≤ 3.4e-15 (rad or
m), qd ≤ 1.1e-13, i ≤ 1.1e-12 A, U_applied ≤ 1.0e-11 V, tilt 3.2e-14 deg, phi
6.2e-16 rad, tilt_cross 2.9e-14 deg; (b) was measured with the pose's loads only (the
same or smaller than (a) there, except tilt 2.7e-13 deg and phi 5.5e-15 rad). The
integration error is thus ~1e-14 of the positions, negligible against every
tolerance of the system tests.

The energy account's mechanical work is ∫ (Q + τ) ω dt − ½ ∫ P' ω² dt, τ the load
beyond the carried inertia P(t): with it the electrical energy equals the copper and
conversion losses, the mechanical work and the change of ½ L i² + ½ P ω², as in the
drive FMU (which books ½ ΔP ω² when it takes a new inertia).

Cross-check of the model (``sampled_coupling=True`` of :func:`simulate`, used by
tests/system/test_arm2_system.py and tests/system/test_coupling_order.py): coupling drives and body
as a Jacobi co-simulation with step h does — first order (loads held, the plan
extrapolated with its jerk held, the body fed the motion of the communication point
with constant acceleration) or second order (loads continued with their first and
second derivatives, the exact plan, the body fed the motion with the drives' jerks) —
with the loads as the body FMU computes them at a communication point (the joints'
accelerations from the end of the last step, the body's from its equations, the
derivatives by a symmetric stencil, :data:`LOAD_STENCIL`) and the inertia the
rotation drive carries over each step (that of the step's middle, taken when it moves
by more than :data:`INERTIA_STEP`) reproduces the FMU co-simulation to round-off
(second order at 10 ms: 6.5e-15 rad, 8.5e-12 A, 1.8e-10 V, 8.1e-13 deg), so the two
implementations agree and the reference's difference to the co-simulation is the
coupling error alone.

Parameters the model has no term for (friction, sensor quantization and noise, a
controller model other than the plant, a counterbalance, lead-screw losses, the
planner's S-curve profile) are assumed at the values under which the FMUs reduce to
this model (:data:`ASSUMED`); a parameter set giving another value is refused, as
is any value of ``mode``, ``start_at_reference`` and ``alpha_R`` this model does not
cover.

Output (deterministic; shortest round-trip float format), next to this script:
``arm2_ref.csv`` (FMI cross-check style, quoted header, ``time`` first, 0.01-s grid
0-15 s, columns named like the orchestrator's ``instance.variable``),
``arm2_ref.opt`` and ``arm2_ref.parameters.json``: every parameter value the model
reads or assumes (:func:`reference_parameters`), named ``instance.variable`` as in
a run record, with its origin, for ``orchestrate compare``'s parameter diff.
``<joint>.U_applied`` at time t is the voltage held over the sample interval that ends
at t (at t = 0: the holding voltage).

Usage::

    python ssp/reference/make_arm2_reference.py            # writes the three files
    python ssp/reference/make_arm2_reference.py --check    # + tolerance study
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from fmus.sidecar import band_floor, write_parameter_record, write_sidecar

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
SSD = REPO / "ssp" / "arm2" / "SystemStructure.ssd"
SSD_NS = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSV_NS = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
JOINTS = ("rotation", "stretch", "lateral", "vertical")
ROT, STR, LAT = 0, 1, 2  # indices into JOINTS

START, STOP, OUTPUT_STEP = 0.0, 15.0, 0.01
RTOL = 1e-10
# Absolute tolerances per state: θ [rad], ω [rad/s], i [A] per joint; φ [rad],
# φ' [rad/s], tilt [deg]. φ is O(1e-3) rad, so its atol is far smaller.
# Energies [J] (up to ~200 J), winding temperatures [K], then ψ [rad], ψ' [rad/s],
# tilt_cross [deg] (ψ is O(1e-4) rad with the shipped wheel base).
ATOL = np.array([1e-12, 1e-12, 1e-12] * 4 + [1e-16, 1e-16, 1e-14] + [1e-12] * 12
                + [1e-12] * 4 + [1e-17, 1e-17, 1e-14])
ENERGY = 15  # index of the first energy state
THERMAL = 27  # index of the first winding temperature
PITCH = 31  # index of ψ (then ψ', tilt_cross)
N_STATES = 34

#: Per drive: parameters of the JointMotor FMUs that this model has no term for, with
#: the value under which the FMU has none either (its default) and what it means.
DRIVE_ASSUMED: dict[str, tuple[object, str]] = {
    "friction_viscous": (0.0, "no friction"),
    "friction_coulomb": (0.0, "no friction"),
    "friction_mu": (0.0, "no friction"),
    "counterbalance": (0.0, "no counterbalance"),
    "encoder_resolution": (0.0, "exact sensors"),
    "current_noise": (0.0, "exact sensors"),
    **{f"controller_{n}": (0.0, "the controller knows the plant")
       for n in ("P", "K_M", "K_a", "R", "L")},
}
#: Every assumed parameter, ``instance.variable`` -> (value, meaning): see the module
#: docstring. A parameter set that gives another value is refused.
ASSUMED: dict[str, tuple[object, str]] = {
    "planner.profile": (0, "the polynomial plan of planner.order"),
    **{f"{joint}.{name}": assumption for joint in JOINTS
       for name, assumption in DRIVE_ASSUMED.items()},
    **{f"{joint}.screw_efficiency": (1.0, "a lossless lead screw") for joint in JOINTS[1:]},
    "body.sensor_resolution": (0.0, "an exact inclinometer"),
    "body.sensor_noise": (0.0, "an exact inclinometer"),
}


# -- parameters --------------------------------------------------------------------------
def read_ssv(path: Path) -> dict[str, float | int | str | bool]:
    """Parameter values of an SSP 1.0 parameter set (``.ssv``), by name."""
    values: dict[str, float | int | str | bool] = {}
    for parameter in ET.parse(path).getroot().iter(f"{SSV_NS}Parameter"):
        name = parameter.get("name")
        for child in parameter:
            kind = child.tag.removeprefix(SSV_NS)
            raw = child.get("value")
            if raw is None:
                continue
            if kind == "Real":
                values[name] = float(raw)
            elif kind in ("Integer", "Enumeration"):
                values[name] = int(raw)
            elif kind == "Boolean":
                values[name] = raw.strip().lower() in ("true", "1")
            elif kind == "String":
                values[name] = raw
    return values


def parameter_bindings(ssd: Path = SSD) -> list[tuple[str, Path]]:
    """(name prefix, parameter file) of every ParameterBinding of the SSD, in order.

    Bindings of the system come first and keep their names as written; a binding of
    a component names that component's variables, so its names get the prefix
    ``<component>.``. Inline values and the ``prefix`` attribute are not used by
    ssp/arm2 and are refused rather than half-supported.
    """
    system = ET.parse(ssd).getroot().find(f"{SSD_NS}System")
    owners = [("", system)] + [(f"{c.get('name')}.", c)
                               for c in system.iter(f"{SSD_NS}Component")]
    bindings = []
    for prefix, owner in owners:
        block = owner.find(f"{SSD_NS}ParameterBindings")
        for binding in [] if block is None else block.findall(f"{SSD_NS}ParameterBinding"):
            source = binding.get("source")
            if source is None or binding.get("prefix"):
                raise ValueError(f"{ssd.name}: a ParameterBinding of {prefix or 'the system'} "
                                 "has inline values or a prefix attribute (unsupported)")
            bindings.append((prefix, ssd.parent / source))
    if not bindings:
        raise ValueError(f"{ssd} binds no parameter sets")
    return bindings


def load_parameters(ssd: Path = SSD, origins: dict[str, str] | None = None
                    ) -> dict[str, object]:
    """Every bound parameter set, names qualified by component; a later binding wins.

    ``origins``, if given, receives the parameter file of each name (relative to the
    repository when inside it).
    """
    merged: dict[str, object] = {}
    for prefix, path in parameter_bindings(ssd):
        values = read_ssv(path)
        merged.update({prefix + name: value for name, value in values.items()})
        if origins is not None:
            resolved = path.resolve()
            shown = (resolved.relative_to(REPO).as_posix() if resolved.is_relative_to(REPO)
                     else str(path))
            origins.update({prefix + name: shown for name in values})
    return merged


def numbers(text: str) -> list[float]:
    """Whitespace- or comma-separated numbers of a planner table string."""
    return [float(token) for token in text.replace(",", " ").split()]


@dataclass(frozen=True)
class Drive:
    """One joint motor with its servo drive (motor-shaft SI units)."""

    P: float
    Q: float
    K_M: float
    K_a: float
    R: float
    L: float
    k: float
    U_max: float
    bandwidth: float
    Tc: float
    q0: float
    R_th: float = math.inf
    tau_th: float = 0.0
    T_ambient: float = 298.15

    @property
    def gains(self) -> tuple[float, float, float, float]:
        """(Kθ, Kω, Ki, KI) from (s + λ)⁴, see the module docstring."""
        lam = self.bandwidth
        c = self.P * self.L / self.K_M
        return (4.0 * lam**3 * c, 6.0 * lam**2 * c - self.K_a, 4.0 * lam * self.L - self.R,
                lam**4 * c)


@dataclass(frozen=True)
class Body:
    """Robot body, arm masses and inclinometer."""

    slope_deg: float
    g: float
    m_arm: float
    m_hand: float
    l_arm: float
    k_rotation: float
    k_stretch: float
    h_base: float
    z_base: float
    m_body: float
    l_body: float
    r_gyration: float
    k_clamp: float
    I_body: float  # overrides (0: derived, see inertia and stiffness)
    K_body: float
    c_body: float
    T_sensor: float
    y_base: float = 0.0
    r_gyration_pitch: float = 0.0
    k_pitch_wheels: float = 0.0
    I_pitch: float = 0.0  # overrides (0: derived, see pitch_inertia and pitch_stiffness)
    K_pitch: float = 0.0
    c_pitch: float = 0.0
    along_line_joint: int = 4
    k_lateral: float = 0.0025
    k_vertical: float = 0.0025
    load_model: int = 1  # 1: the whole arm on the moving body; 0: the pose's gravity

    @property
    def rod(self) -> float:
        """Inertia of arm 2, a uniform rod, about its centre of mass [kg m^2]:
        m_arm l_arm^2 / 12."""
        return self.m_arm * self.l_arm**2 / 12.0

    @property
    def dynamic(self) -> bool:
        """True for the whole arm's loads (``load_model`` 1), False for the pose's
        gravity loads alone (0)."""
        return self.load_model == 1

    @property
    def pitch_inertia(self) -> float:
        """Pitch inertia about the suspension [kg m^2]: the override, else m (l^2 +
        r_p^2) with the pitch radius of gyration r_p."""
        return self.I_pitch or self.m_body * (self.l_body**2 + self.r_gyration_pitch**2)

    @property
    def pitch_stiffness(self) -> float:
        """Pitch stiffness [N m/rad]: the override, else gravity m g l plus the wheel
        base on the line."""
        return self.K_pitch or self.m_body * self.g * self.l_body + self.k_pitch_wheels

    @property
    def inertia(self) -> float:
        """Roll inertia of the body about the line [kg m^2]: the override, else the
        parallel-axis inertia m (l^2 + r_g^2) of the body hanging l below the line."""
        return self.I_body or self.m_body * (self.l_body**2 + self.r_gyration**2)

    @property
    def stiffness(self) -> float:
        """Roll stiffness [N m/rad]: the override, else gravity m g l plus the clamps."""
        return self.K_body or self.m_body * self.g * self.l_body + self.k_clamp


@dataclass(frozen=True)
class Plan:
    """Rest-to-rest segments through common via times, per axis (JOINTS order)."""

    times: tuple[float, ...]
    values: tuple[tuple[float, ...], ...]
    order: int

    def at(self, t: float) -> list[tuple[float, float, float, float]]:
        """(q, q', q'', q''') of every axis at ``t``; right-continuous at via times."""
        times = self.times
        k = -1
        for index, tv in enumerate(times):
            if tv <= t + 1e-9 * max(1.0, abs(t)):
                k = index
        if k < 0 or k >= len(times) - 1:
            column = 0 if k < 0 else len(times) - 1
            return [(v[column], 0.0, 0.0, 0.0) for v in self.values]
        duration = times[k + 1] - times[k]
        s = min(max((t - times[k]) / duration, 0.0), 1.0)
        if self.order == 5:   # 10 s³ − 15 s⁴ + 6 s⁵ and its s-derivatives
            blend = (10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4,
                     60 * s - 180 * s**2 + 120 * s**3, 60 - 360 * s + 360 * s**2)
        elif self.order == 3:  # 3 s² − 2 s³
            blend = (3 * s**2 - 2 * s**3, 6 * s - 6 * s**2, 6 - 12 * s, -12.0)
        else:
            raise ValueError(f"planner.order = {self.order} is not 3 or 5")
        out = []
        for v in self.values:
            delta = v[k + 1] - v[k]
            out.append((v[k] + delta * blend[0], delta * blend[1] / duration,
                        delta * blend[2] / duration**2, delta * blend[3] / duration**3))
        return out


_REQUIRED = object()


def build_model(values: dict[str, object], used: dict[str, object] | None = None
                ) -> tuple[list[Drive], Body, Plan]:
    """Drives, body and plan from the merged parameter values (all must be present).

    ``used``, if given, receives every value the model reads, by name, in the order
    read: the parameters of the sets and the :data:`ASSUMED` ones (and the defaults of
    ``start_at_reference`` and ``alpha_R``) with the value taken, set or not.
    """
    def get(name: str, default: object = _REQUIRED) -> object:
        if name not in values and default is _REQUIRED:
            raise KeyError(f"parameter {name} is not set by the parameter sets of {SSD}")
        value = values.get(name, default)
        if used is not None:
            used[name] = value
        return value

    drives = []
    for joint in JOINTS:
        if int(get(f"{joint}.mode")) != 1:
            raise ValueError(f"{joint}.mode must be 1 (servo) for this reference")
        if not bool(get(f"{joint}.start_at_reference", True)):
            raise ValueError(f"{joint}.start_at_reference must be true for this reference")
        if float(get(f"{joint}.alpha_R", 0.0)) != 0.0:
            raise ValueError(f"{joint}.alpha_R must be 0 for this reference (R constant)")
        drives.append(Drive(*(float(get(f"{joint}.{n}")) for n in (
            "P", "Q", "K_M", "K_a", "R", "L", "k", "U_max", "bandwidth", "control_period")),
            q0=math.nan, R_th=float(get(f"{joint}.R_th")), tau_th=float(get(f"{joint}.tau_th")),
            T_ambient=float(get(f"{joint}.T_ambient"))))
    if len({d.Tc for d in drives}) != 1:
        raise ValueError("all drives must share one control_period")
    body = Body(*(float(get(f"body.{n}")) for n in (
        "slope_deg", "g", "m_arm", "m_hand", "l_arm", "k_rotation", "k_stretch", "h_base",
        "z_base", "m_body", "l_body", "r_gyration", "k_clamp", "I_body", "K_body", "c_body",
        "T_sensor", "y_base", "r_gyration_pitch", "k_pitch_wheels", "I_pitch", "K_pitch",
        "c_pitch")), along_line_joint=int(get("body.along_line_joint")),
        k_lateral=float(get("body.k_lateral")), k_vertical=float(get("body.k_vertical")),
        load_model=int(get("body.load_model", 1)))
    if body.along_line_joint not in (1, 4):
        raise ValueError(f"body.along_line_joint = {body.along_line_joint} is not 1 or 4")
    if body.load_model not in (0, 1):
        raise ValueError(f"body.load_model = {body.load_model} is not 0 or 1")
    times = tuple(numbers(str(get("planner.via_times"))))
    plan = Plan(times, tuple(tuple(numbers(str(get(f"planner.{j}.via")))) for j in JOINTS),
                int(get("planner.order")))
    # A servo drive starts at its reference as given at initialization: the plan at
    # the start time (start_at_reference = true, the FMU's default).
    start = plan.at(START)
    drives = [dataclasses.replace(d, q0=start[j][0]) for j, d in enumerate(drives)]
    for name, (value, meaning) in ASSUMED.items():
        if get(name, value) != value:
            raise ValueError(f"{name} must be {value!r} for this reference ({meaning}), "
                             f"not {values[name]!r}")
    return drives, body, plan


# -- continuous physics --------------------------------------------------------------------
def shaft_loads(body: Body, theta2: float, d3: float) -> tuple[float, float]:
    """Gravity load torques at the rotation and stretch motor shafts [N·m]."""
    joint_rotation, joint_stretch = joint_loads(body, theta2, d3)
    return body.k_rotation * joint_rotation, body.k_stretch * joint_stretch


def shaft_load_rates(body: Body, theta2: float, theta2_d: float, d3: float,
                     d3_d: float) -> tuple[float, float]:
    """d/dt of :func:`shaft_loads` along the motion (θ2, θ2', d3, d3') [N·m/s].

    With M(d3) = m_arm (d3 − l_arm/2) + m_hand d3 (so M' = (m_arm + m_hand) d3'),
    τ_rot = k_rot g cos θ2 M gives τ_rot' = k_rot g (cos θ2 M' − sin θ2 θ2' M), and
    τ_str = k_str (m_arm + m_hand) g sin θ2 gives τ_str' = k_str (m_arm + m_hand) g
    cos θ2 θ2'. Used only by the sampled coupling (what the body FMU publishes)."""
    total = body.m_arm + body.m_hand
    moment_of_mass = body.m_arm * (d3 - 0.5 * body.l_arm) + body.m_hand * d3
    rot = body.k_rotation * body.g * (math.cos(theta2) * total * d3_d
                                      - math.sin(theta2) * theta2_d * moment_of_mass)
    stretch = body.k_stretch * total * body.g * math.cos(theta2) * theta2_d
    return rot, stretch


def shaft_load_accelerations(body: Body, theta2: float, theta2_d: float, theta2_dd: float,
                             d3: float, d3_d: float, d3_dd: float) -> tuple[float, float]:
    """d²/dt² of :func:`shaft_loads` along the motion [N·m/s²] (sampled coupling only).

    Differentiating :func:`shaft_load_rates` once more (M'' = (m_arm + m_hand) d3''):
    τ_rot'' = k_rot g (cos θ2 M'' − 2 sin θ2 θ2' M' − cos θ2 θ2'² M − sin θ2 θ2'' M),
    τ_str'' = k_str (m_arm + m_hand) g (cos θ2 θ2'' − sin θ2 θ2'²)."""
    total = body.m_arm + body.m_hand
    moment_of_mass = body.m_arm * (d3 - 0.5 * body.l_arm) + body.m_hand * d3
    c, s = math.cos(theta2), math.sin(theta2)
    rot = body.k_rotation * body.g * (c * total * d3_dd - 2.0 * s * theta2_d * total * d3_d
                                      - c * theta2_d**2 * moment_of_mass
                                      - s * theta2_dd * moment_of_mass)
    stretch = body.k_stretch * total * body.g * (c * theta2_dd - s * theta2_d**2)
    return rot, stretch


def joint_loads(body: Body, theta2: float, d3: float) -> tuple[float, float]:
    """Gravity loads on the rotation [N·m] and stretch [N] joints (oppose + motion)."""
    moment_of_mass = body.m_arm * (d3 - 0.5 * body.l_arm) + body.m_hand * d3
    return (body.g * math.cos(theta2) * moment_of_mass,
            (body.m_arm + body.m_hand) * body.g * math.sin(theta2))


def rotation_inertia(body: Body, d3: float) -> tuple[float, float]:
    """The arm's inertia about the rotation axis [kg m^2] and its derivative by d3
    [kg m]: the rod (centre at d3 − l_arm/2) by the parallel-axis theorem and the hand
    at d3, J = m_arm ((d3 − l_arm/2)^2 + l_arm^2/12) + m_hand d3^2."""
    r_arm = d3 - 0.5 * body.l_arm
    return (body.m_arm * r_arm * r_arm + body.rod + body.m_hand * d3 * d3,
            2.0 * (body.m_arm * r_arm + body.m_hand * d3))


def _cross(a: tuple[float, float, float], b: tuple[float, float, float]
           ) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def body_angles(body: Body, roll: float, pitch: float) -> tuple[float, float]:
    """(turn about +Y, turn about −Z) of the body for its roll and pitch (or their
    rates or accelerations): the line along Y (``along_line_joint`` 4) makes the roll
    the turn about Y; along Z (1), the pitch."""
    return (roll, pitch) if body.along_line_joint == 4 else (pitch, roll)


def joint_forces(body: Body, q: tuple[float, ...], qd: tuple[float, ...],
                 qdd: tuple[float, ...], turn: tuple[float, float, float],
                 tilt_turn: tuple[float, float, float]) -> tuple[float, float, float, float]:
    """The generalized forces [N m, N, N, N] the four joints exert on what they move
    (rotation, stretch, lateral, vertical; positive opposing positive motion),
    inertia included, for the joint motion (q, q', q'') and the body turning by
    ``turn`` = (β, β', β'') about +Y and ``tilt_turn`` = (γ, γ', γ'') about −Z.

    Vector form, body axes (X up, Y the hand joint, Z the lateral joint), polar unit
    vectors of the arm e_r = (sin θ2, 0, cos θ2), e_θ = (cos θ2, 0, −sin θ2). A point
    of the arm at radius r (the rod's centre r = d3 − l_arm/2, the hand r = d3, which
    alone rides d4 along Y) is at p = b + d1 Z + r e_r (+ d4 Y), b = (−h_base, y_base,
    z_base), with

        p'  = d1' Z + d3' e_r + r θ2' e_θ (+ d4' Y)
        p'' = d1'' Z + (d3'' − r θ2'^2) e_r + (2 d3' θ2' + r θ2'') e_θ (+ d4'' Y)

    (polar kinematics). The body turns with ω = (0, β', −γ'), α = (0, β'', −γ'');
    to first order in its small angles a point of it accelerates by α × p + 2 ω × p'
    more, and gravity in body axes is g_b = (−g, −γ g, −β g). The force on the point
    mass is m (p'' + α × p + 2 ω × p' − g_b); a joint's generalized force is its dot
    product with ∂p/∂q_j (r e_θ, e_r, Z, Y for the hand), summed over both masses, and
    the rotation adds the rod's own inertia times its angular acceleration about Y,
    m_arm l_arm^2/12 (θ2'' + β'').
    """
    th, d3, d1, d4 = q
    th_d, d3_d, d1_d, d4_d = qd
    th_dd, d3_dd, d1_dd, d4_dd = qdd
    beta, beta_d, beta_dd = turn
    gamma, gamma_d, gamma_dd = tilt_turn
    s, c = math.sin(th), math.cos(th)
    e_r, e_t = (s, 0.0, c), (c, 0.0, -s)
    y_axis, z_axis = (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
    omega, alpha = (0.0, beta_d, -gamma_d), (0.0, beta_dd, -gamma_dd)
    gravity = (-body.g, -gamma * body.g, -beta * body.g)
    forces = [body.rod * (th_dd + beta_dd), 0.0, 0.0, 0.0]
    for mass, r, hand in ((body.m_arm, d3 - 0.5 * body.l_arm, False), (body.m_hand, d3, True)):
        ride = 1.0 if hand else 0.0
        p = tuple(base + d1 * zc + r * er + ride * d4 * yc for base, zc, er, yc in
                  zip((-body.h_base, body.y_base, body.z_base), z_axis, e_r, y_axis))
        v = tuple(d1_d * zc + d3_d * er + r * th_d * et + ride * d4_d * yc
                  for zc, er, et, yc in zip(z_axis, e_r, e_t, y_axis))
        a = tuple(d1_dd * zc + (d3_dd - r * th_d**2) * er + (2 * d3_d * th_d + r * th_dd) * et
                  + ride * d4_dd * yc for zc, er, et, yc in zip(z_axis, e_r, e_t, y_axis))
        turning, coriolis = _cross(alpha, p), _cross(omega, v)
        force = tuple(mass * (ai + ti + 2.0 * ci - gi)
                      for ai, ti, ci, gi in zip(a, turning, coriolis, gravity))
        columns = (tuple(r * x for x in e_t), e_r, z_axis, y_axis if hand else (0.0, 0.0, 0.0))
        for j, column in enumerate(columns):
            forces[j] += _dot(force, column)
    return forces[0], forces[1], forces[2], forces[3]


def reaction_moment(body: Body, th: float, th_d: float, th_dd: float, r3: float, r3_d: float,
                    r3_dd: float, d1: float, d1_dd: float) -> float:
    """Σ (p × F)_y, F = −m (p'' − g_vec), of the arm's centre of mass and the hand [N·m].

    The roll moment about the line (Y) through the suspension point. A point on the
    arm axis at radius r(t) from the base, in the X–Z plane, has
    p = (−h_base + r sin θ2, z_base + d1 + r cos θ2). Differentiating twice,
    x'' = r'' sin θ2 + 2 r' θ2' cos θ2 + r (θ2'' cos θ2 − θ2'² sin θ2),
    z'' = d1'' + r'' cos θ2 − 2 r' θ2' sin θ2 − r (θ2'' sin θ2 + θ2'² cos θ2),
    with r' = d3', r'' = d3'' for both masses. For p = (x, 0, z) and F = (F_x, 0, F_z)
    the Y component of p × F is z F_x − x F_z.
    """
    s, c = math.sin(th), math.cos(th)
    total = 0.0
    for mass, radius in ((body.m_arm, r3 - 0.5 * body.l_arm), (body.m_hand, r3)):
        px = -body.h_base + radius * s
        pz = body.z_base + d1 + radius * c
        ax = r3_dd * s + 2.0 * r3_d * th_d * c + radius * (th_dd * c - th_d * th_d * s)
        az = d1_dd + r3_dd * c - 2.0 * r3_d * th_d * s - radius * (th_dd * s + th_d * th_d * c)
        fx = -mass * (ax + body.g)   # −m (x'' − (−g))
        fz = -mass * az
        total += pz * fx - px * fz
    # The rod's own angular acceleration about Y, th_dd, takes the moment rod·th_dd from
    # the body.
    return total - body.rod * th_dd


def arm_share(body: Body, th: float, th_d: float, r3: float, r3_d: float, d1: float,
              d1_d: float) -> tuple[float, float, float]:
    """The arm's point masses turning with the rolling body: their inertia about the
    line J = Σ m |p|² [kg m^2], its rate J' = dJ/dt = 2 Σ m p·p' [kg m^2/s] and the
    restoring stiffness of their weight K_arm = −Σ m g x [N m/rad] (x < 0 below the
    line), with p = (x, z) as in :func:`reaction_moment` and p' its time derivative."""
    s, c = math.sin(th), math.cos(th)
    inertia, rate, stiffness = body.rod, 0.0, 0.0  # the rod about its centre, across Y
    for mass, radius in ((body.m_arm, r3 - 0.5 * body.l_arm), (body.m_hand, r3)):
        px = -body.h_base + radius * s
        pz = body.z_base + d1 + radius * c
        vx = r3_d * s + radius * th_d * c
        vz = d1_d + r3_d * c - radius * th_d * s
        inertia += mass * (px * px + pz * pz)
        rate += 2.0 * mass * (px * vx + pz * vz)
        stiffness += -mass * body.g * px
    return inertia, rate, stiffness


def off_plane_terms(body: Body, th: float, th_d: float, th_dd: float, r3: float,
                    r3_d: float, r3_dd: float, d4: float, d4_d: float, d4_dd: float
                    ) -> tuple[float, float, float]:
    """The moment about −Z and the masses' share of a rotation about Z: (Σ τ_z' [N·m],
    J_z [kg m^2], J_z' [kg m^2/s]).

    τ_z' = −(p × F)_z = y F_x − x F_y, F = −m (p'' − g_vec), for the arm's centre of
    mass at y = y_base and the hand at y = y_base + d4 (the hand joint moves only the
    hand, along Y); x and x'' as in :func:`reaction_moment`. About Z the masses have
    the inertia J_z = Σ m (x² + y²) and J_z' = 2 Σ m (x x' + y y').
    """
    s, c = math.sin(th), math.cos(th)
    # The rod along (sin th, 0, cos th) about Z: rod (1 − cos² th) = rod sin² th.
    moment, inertia, rate = 0.0, body.rod * s * s, 2.0 * body.rod * s * c * th_d
    for mass, radius, y, vy, ay in ((body.m_arm, r3 - 0.5 * body.l_arm, body.y_base, 0.0,
                                     0.0),
                                    (body.m_hand, r3, body.y_base + d4, d4_d, d4_dd)):
        px = -body.h_base + radius * s
        vx = r3_d * s + radius * th_d * c
        ax = r3_dd * s + 2.0 * r3_d * th_d * c + radius * (th_dd * c - th_d * th_d * s)
        fx = -mass * (ax + body.g)
        fy = -mass * ay
        moment += y * fx - px * fy
        inertia += mass * (px * px + y * y)
        rate += 2.0 * mass * (px * vx + y * vy)
    return moment, inertia, rate


def body_terms(body: Body, th: float, th_d: float, th_dd: float, r3: float, r3_d: float,
               r3_dd: float, d1: float, d1_d: float, d1_dd: float, d4: float, d4_d: float,
               d4_dd: float) -> tuple[tuple[float, float, float], tuple[float, float, float],
                                      float]:
    """((M, J, J') of the roll, (M, J, J') of the pitch, K_arm) for the joint motion:
    about Y (:func:`reaction_moment`, :func:`arm_share`) and about −Z
    (:func:`off_plane_terms`), assigned by ``body.along_line_joint`` (4: the line along
    Y, so the roll is about Y; 1: along Z, so the pitch is about Y)."""
    about_y = reaction_moment(body, th, th_d, th_dd, r3, r3_d, r3_dd, d1, d1_dd)
    j_y, rate_y, k_arm = arm_share(body, th, th_d, r3, r3_d, d1, d1_d)
    about_z = off_plane_terms(body, th, th_d, th_dd, r3, r3_d, r3_dd, d4, d4_d, d4_dd)
    y_terms = (about_y, j_y, rate_y)
    if body.along_line_joint == 4:
        return y_terms, about_z, k_arm
    return about_z, y_terms, k_arm


#: Time offset [s] of the symmetric stencil by which the body FMU gives the loads' first
#: and second derivatives along its extrapolated motion (the sampled coupling mirrors it).
LOAD_STENCIL = 1e-3
#: A drive takes a new load inertia when it moves by more than this fraction of the
#: shaft inertia it carries (the drive FMU's rule; the sampled coupling mirrors it).
INERTIA_STEP = 1e-6


class System:
    """The monolithic model: right-hand side, sampled drive law, outputs."""

    def __init__(self, drives: list[Drive], body: Body, plan: Plan) -> None:
        self.drives, self.body, self.plan = drives, body, plan
        self.Tc = drives[0].Tc
        self.shaft = (body.k_rotation, body.k_stretch, body.k_lateral, body.k_vertical)
        total = body.m_arm + body.m_hand
        # The masses the screw drives' P already holds (P = J_m + m k^2).
        self.own_mass = (0.0, total, total, body.m_hand)
        theta0 = [d.q0 / d.k for d in drives]
        q0 = [d.q0 for d in drives]
        roll, pitch, _ = body_terms(body, q0[ROT], 0.0, 0.0, q0[STR], 0.0, 0.0, q0[LAT], 0.0,
                                    0.0, q0[3], 0.0, 0.0)
        self.m_trim, self.m_trim_pitch = roll[0], pitch[0]
        # At rest in the start pose, body trimmed: the static loads (no acceleration).
        loads = self._total_loads(tuple(q0), (0.0,) * 4, (0.0,) * 4, (0.0, 0.0, 0.0),
                                  (0.0, 0.0, 0.0))
        currents = [(d.Q + tau) / d.K_M for d, tau in zip(drives, loads)]
        self.hold_voltage = [min(max(d.R * i, -d.U_max), d.U_max)
                             for d, i in zip(drives, currents)]
        self.y0 = np.array([v for j in range(4) for v in (theta0[j], 0.0, currents[j])]
                           + [0.0, 0.0, body.slope_deg] + [0.0] * 12
                           + [d.T_ambient for d in drives] + [0.0, 0.0, 0.0])

    # -- the inertia the rotation drive carries ---------------------------------------
    def inertia(self, j: int, d3: float) -> float:
        """The inertia at drive ``j``'s shaft with the arm's stretch at ``d3`` [kg m^2]:
        its P, and for the rotation of the whole-arm model the arm about its axis
        through the transmissions (k k_rot J(d3))."""
        m = self.drives[j]
        if j != ROT or not self.body.dynamic:
            return m.P
        return m.P + m.k * self.shaft[ROT] * rotation_inertia(self.body, d3)[0]

    def inertia_rate(self, j: int, d3: float, d3_d: float) -> float:
        """d/dt of :meth:`inertia` [kg m^2/s]."""
        if j != ROT or not self.body.dynamic:
            return 0.0
        return self.drives[j].k * self.shaft[ROT] * rotation_inertia(self.body, d3)[1] * d3_d

    # -- the continuous model ------------------------------------------------------
    def _residual(self, y: list[float], u: tuple[float, ...]) -> list[float]:
        """The six equations of motion, left minus right, for the accelerations ``u``
        (the four motors' ω' [rad/s^2], the roll and pitch [rad/s^2]): linear in ``u``."""
        d, b = self.drives, self.body
        q = tuple(d[j].k * y[3 * j] for j in range(4))
        qd = tuple(d[j].k * y[3 * j + 1] for j in range(4))
        qdd = tuple(d[j].k * u[j] for j in range(4))
        roll, roll_d = y[12], y[13]
        pitch, pitch_d = y[PITCH], y[PITCH + 1]
        taus = self._total_loads(q, qd, qdd, (roll, roll_d, u[4]), (pitch, pitch_d, u[5]))
        out = []
        for j in range(4):
            m = d[j]
            out.append(m.P * u[j] - (m.K_M * y[3 * j + 2] - m.Q - taus[j]))
        about_roll, about_pitch, arm_stiffness = body_terms(
            b, q[ROT], qd[ROT], qdd[ROT], q[STR], qd[STR], qdd[STR], q[LAT], qd[LAT], qdd[LAT],
            q[3], qd[3], qdd[3])
        moment, arm_inertia, arm_rate = about_roll
        out.append((b.inertia + arm_inertia) * u[4] + (b.c_body + arm_rate) * roll_d
                   + (b.stiffness + arm_stiffness) * roll - (moment - self.m_trim))
        moment, arm_inertia, arm_rate = about_pitch
        out.append((b.pitch_inertia + arm_inertia) * u[5] + (b.c_pitch + arm_rate) * pitch_d
                   + (b.pitch_stiffness + arm_stiffness) * pitch
                   - (moment - self.m_trim_pitch))
        return out

    def _total_loads(self, q: tuple[float, ...], qd: tuple[float, ...],
                     qdd: tuple[float, ...], roll: tuple[float, float, float],
                     pitch: tuple[float, float, float]) -> list[float]:
        """The shaft torques [N m] the motors must give their joints beyond their own P:
        whole-arm model, the joint forces (inertia included) less the masses already in
        the screw drives' P; pose model, the pose's gravity loads."""
        b = self.body
        if not b.dynamic:
            rot, stretch = shaft_loads(b, q[ROT], q[STR])
            return [rot, stretch, 0.0, 0.0]
        turns = [body_angles(b, r, p) for r, p in zip(roll, pitch)]
        turn = tuple(t[0] for t in turns)
        tilt_turn = tuple(t[1] for t in turns)
        forces = joint_forces(b, q, qd, qdd, turn, tilt_turn)
        return [k * (f - own * a) for k, f, own, a in zip(self.shaft, forces, self.own_mass,
                                                             qdd)]

    def accelerations(self, y: np.ndarray) -> tuple[list[float], tuple[float, float],
                                                     list[float]]:
        """(the motors' ω' [rad/s^2], (roll'', pitch'') [rad/s^2], the loads the drive
        FMUs get [N m]) of state ``y``: the equations of motion, linear in the six
        accelerations, solved (a matrix from seven evaluations of the residual). The
        loads are the shaft torques beyond the inertia each drive carries (the
        rotation's arm inertia taken off)."""
        yl = y.tolist() if isinstance(y, np.ndarray) else list(y)
        zero = self._residual(yl, (0.0,) * 6)
        columns = []
        for n in range(6):
            unit = tuple(1.0 if i == n else 0.0 for i in range(6))
            columns.append([a - z for a, z in zip(self._residual(yl, unit), zero)])
        u = np.linalg.solve(np.array(columns).T, -np.array(zero)).tolist()
        d = self.drives
        q = tuple(d[j].k * yl[3 * j] for j in range(4))
        qd = tuple(d[j].k * yl[3 * j + 1] for j in range(4))
        qdd = tuple(d[j].k * u[j] for j in range(4))
        taus = self._total_loads(q, qd, qdd, (yl[12], yl[13], u[4]),
                                 (yl[PITCH], yl[PITCH + 1], u[5]))
        taus[ROT] -= (self.inertia(ROT, q[STR]) - d[ROT].P) * u[ROT]
        return u[:4], (u[4], u[5]), taus

    def loads(self, y: np.ndarray) -> list[float]:
        """The loads the drives get at state ``y`` [N m] (:meth:`accelerations`)."""
        return self.accelerations(y)[2]

    def rhs(self, t: float, y: np.ndarray, voltages: tuple[float, ...],
            held: tuple | None = None) -> list[float]:
        """dy/dt with the drive voltages held at ``voltages``.

        ``held`` (verification only, see :func:`simulate`): ``(t_c, loads, rates, motion,
        load accelerations, inertias)`` of a communication point t_c replaces the
        continuous loads by their extrapolation (:meth:`held_loads`), the drives' inertias
        by those carried over the step, and drives the body with ``motion`` = (q, q', q'',
        jerk) of the joints at t_c, extrapolated with constant jerk (the derivatives
        beyond the motion's acceleration are zero for the first-order coupling).
        """
        d, b = self.drives, self.body
        yl = y.tolist()
        dy = [0.0] * N_STATES
        qd = [0.0] * 4
        qdd = [0.0] * 4
        if held is None:
            alphas, (roll_dd, pitch_dd), taus = self.accelerations(yl)
            inertias = [self.inertia(j, d[STR].k * yl[3]) for j in range(4)]
        else:
            taus = self.held_loads(held, t)
            inertias = held[5]
            alphas = [(m.K_M * yl[3 * j + 2] - m.Q - taus[j]) / inertias[j]
                      for j, m in enumerate(d)]
        for j in range(4):
            m = d[j]
            theta, omega, current = yl[3 * j: 3 * j + 3]
            alpha = alphas[j]
            dy[3 * j] = omega
            dy[3 * j + 1] = alpha
            dy[3 * j + 2] = (voltages[j] - m.R * current - m.K_a * omega) / m.L
            dy[ENERGY + 3 * j] = voltages[j] * current
            dy[ENERGY + 3 * j + 1] = m.R * current * current
            # The work on the load: (Q + tau) omega, less (1/2) P' omega^2 where the
            # inertia varies (the drive's stored energy is (1/2) P omega^2).
            varying = 0.0 if held is not None else self.inertia_rate(
                j, d[STR].k * yl[3], d[STR].k * yl[4])
            dy[ENERGY + 3 * j + 2] = (m.Q + taus[j]) * omega - 0.5 * varying * omega * omega
            if m.tau_th > 0.0:  # C T' = R i² − (T − T_a)/R_th, C = tau_th/R_th
                dy[THERMAL + j] = (m.R * current * current
                                   - (yl[THERMAL + j] - m.T_ambient) / m.R_th) \
                    * m.R_th / m.tau_th
            qd[j] = m.k * omega
            qdd[j] = m.k * alpha
        phi, phi_d, tilt = yl[12:15]
        psi, psi_d, tilt_cross = yl[PITCH:PITCH + 3]
        if held is None:
            dy[13], dy[PITCH + 1] = roll_dd, pitch_dd
        else:
            s = t - held[0]
            (r, rd, rdd), (e, ed, edd), (w, wd, wdd), (v4, v4d, v4dd) = (
                (q + s * v + s * s / 2.0 * a + s**3 / 6.0 * jk, v + s * a + s * s / 2.0 * jk,
                 a + s * jk) for q, v, a, jk in held[3])
            roll, pitch, arm_stiffness = body_terms(b, r, rd, rdd, e, ed, edd, w, wd, wdd, v4,
                                                    v4d, v4dd)
            moment, arm_inertia, arm_rate = roll
            dy[13] = ((moment - self.m_trim - (b.c_body + arm_rate) * phi_d
                       - (b.stiffness + arm_stiffness) * phi) / (b.inertia + arm_inertia))
            moment, arm_inertia, arm_rate = pitch
            dy[PITCH + 1] = ((moment - self.m_trim_pitch - (b.c_pitch + arm_rate) * psi_d
                              - (b.pitch_stiffness + arm_stiffness) * psi)
                             / (b.pitch_inertia + arm_inertia))
        dy[12] = phi_d
        dy[PITCH] = psi_d
        dy[14] = (b.slope_deg + math.degrees(psi) - tilt) / b.T_sensor
        dy[PITCH + 2] = (math.degrees(phi) - tilt_cross) / b.T_sensor
        return dy

    # -- the sampled coupling (verification) ------------------------------------------
    @staticmethod
    def held_loads(held: tuple, t: float) -> tuple[float, ...]:
        """The loads of a sampled coupling at ``t``: extrapolated from t_c with their
        first and second derivatives (a parabola; held for the first-order coupling)."""
        s = t - held[0]
        return tuple(tau + s * (rate + 0.5 * s * acc)
                     for tau, rate, acc in zip(held[1], held[2], held[4]))

    def _sampled_loads(self, y: list[float], motion: list[tuple[float, float, float, float]],
                       second_order: bool) -> tuple[list[float], list[float], list[float]]:
        """The loads the body FMU gives at a communication point, their rates and
        accelerations [N m, /s, /s^2]: from the joints' positions and speeds in ``y``,
        the accelerations and jerks of ``motion`` (what the drives give there) and
        the body's state, its accelerations from its equations with those; the
        derivatives by the stencil of :data:`LOAD_STENCIL` along the motion
        extrapolated with constant jerk (the body with constant acceleration); zero at
        first order."""
        b = self.body
        if not b.dynamic:
            (r, rd, rdd, _), (e, ed, edd, _) = motion[ROT], motion[STR]
            loads = list(shaft_loads(b, r, e)) + [0.0, 0.0]
            if not second_order:
                return loads, [0.0] * 4, [0.0] * 4
            rates = list(shaft_load_rates(b, r, rd, e, ed)) + [0.0, 0.0]
            accs = list(shaft_load_accelerations(b, r, rd, rdd, e, ed, edd)) + [0.0, 0.0]
            return loads, rates, accs
        (r, rd, rdd, _), (e, ed, edd, _), (w, wd, wdd, _), (v4, v4d, v4dd, _) = motion
        roll, pitch, arm_stiffness = body_terms(b, r, rd, rdd, e, ed, edd, w, wd, wdd, v4,
                                                v4d, v4dd)
        phi, phi_d, psi, psi_d = y[12], y[13], y[PITCH], y[PITCH + 1]
        moment, arm_inertia, arm_rate = roll
        phi_dd = ((moment - self.m_trim - (b.c_body + arm_rate) * phi_d
                   - (b.stiffness + arm_stiffness) * phi) / (b.inertia + arm_inertia))
        moment, arm_inertia, arm_rate = pitch
        psi_dd = ((moment - self.m_trim_pitch - (b.c_pitch + arm_rate) * psi_d
                   - (b.pitch_stiffness + arm_stiffness) * psi) / (b.pitch_inertia + arm_inertia))

        def at(s: float) -> list[float]:
            q, qd, qdd = [], [], []
            for p0, v, a, jk in motion:
                q.append(p0 + s * (v + s * (0.5 * a + s * jk / 6.0)))
                qd.append(v + s * (a + 0.5 * s * jk))
                qdd.append(a + s * jk)
            roll_s = (phi + s * (phi_d + 0.5 * s * phi_dd), phi_d + s * phi_dd, phi_dd)
            pitch_s = (psi + s * (psi_d + 0.5 * s * psi_dd), psi_d + s * psi_dd, psi_dd)
            taus = self._total_loads(tuple(q), tuple(qd), tuple(qdd), roll_s, pitch_s)
            taus[ROT] -= self.shaft[ROT] * rotation_inertia(b, q[STR])[0] * qdd[ROT]
            return taus

        now = at(0.0)
        if not second_order:
            return now, [0.0] * 4, [0.0] * 4
        delta = LOAD_STENCIL
        before, after = at(-delta), at(delta)
        rates = [(a - c) / (2.0 * delta) for a, c in zip(after, before)]
        accs = [(a - 2.0 * n + c) / (delta * delta) for a, n, c in zip(after, now, before)]
        return now, rates, accs

    def held(self, t: float, y: np.ndarray, voltages: list[float],
             second_order: bool = False, previous: np.ndarray | None = None,
             last: tuple | None = None, step: float = 0.0,
             carried: list[float] | None = None) -> tuple:
        """(t, loads, rates, motion, load accelerations, inertias) of a sampled
        coupling at ``t``, see :meth:`rhs` and :meth:`held_loads`.

        Each drive gives its acceleration and jerk with the load its last step ended
        with (the load of the last communication point ``last`` continued over its step
        of ``step`` s; at the start, None, the loads of the pose at rest):
        α = (K_M i − Q − τ_end)/P and, second order, jerk = k (K_M i' − τ'_end − P' α)/P
        with i' the mean slope of the current over the control period that ends at
        ``t``, (i(t) − i(t − Tc))/Tc from ``previous`` (the state at t − Tc); without it
        (the first instant, before the drive's first sample) the reference's jerk, which
        the servo's feedforward gives right after that sample. P and P' are the
        shaft inertia now and its rate (the load inertia the body gives at ``t``). The
        loads are then what the body FMU computes from that motion
        (:meth:`_sampled_loads`). The first-order coupling holds the loads and the
        joints' accelerations (rates, load accelerations and jerks 0); the second-order
        one adds the loads' first and second derivatives.

        ``carried`` (the inertia each drive carried over the last step, updated in
        place) gives the inertias of the step from ``t``: the rotation drive takes the
        inertia of the step's middle (second order; first order: of ``t``) when it
        differs by more than :data:`INERTIA_STEP` of the carried one.
        """
        d = self.drives
        yl = [float(v) for v in y]
        d3, d3_d = d[STR].k * yl[3], d[STR].k * yl[4]
        if last is None:  # the loads at initialization: the start pose at rest
            ends = self._sampled_loads(yl, [(d[j].k * yl[3 * j], 0.0, 0.0, 0.0)
                                            for j in range(4)], False)[0]
            end_rates = [0.0] * 4
        else:  # the loads the drives' last step ended with (the parabola continued)
            ends = [tau + step * (rate + 0.5 * step * acc)
                    for tau, rate, acc in zip(last[1], last[2], last[4])]
            end_rates = [rate + step * acc for rate, acc in zip(last[2], last[4])]
        motion = []
        for j in (ROT, STR, LAT, 3):
            m = d[j]
            theta, omega, current = yl[3 * j: 3 * j + 3]
            inertia = self.inertia(j, d3)
            alpha = (m.K_M * current - m.Q - ends[j]) / inertia
            jerk = 0.0
            if second_order and j != 3:  # the body extrapolates d4 with constant qdd
                if previous is None:
                    di_dt = (voltages[j] - m.R * current - m.K_a * omega) / m.L
                else:
                    di_dt = (current - float(previous[3 * j + 2])) / self.Tc
                varying = self.inertia_rate(j, d3, d3_d)
                jerk = (m.K_M * di_dt - end_rates[j] - varying * alpha) / inertia
                if previous is None:  # before its first sample: the reference's jerk
                    jerk = self.plan.at(t)[j][3] / m.k
            motion.append((m.k * theta, m.k * omega, m.k * alpha, m.k * jerk))
        taus, rates, accelerations = self._sampled_loads(yl, motion, second_order)
        if carried is None:
            carried = [self.inertia(j, d3) for j in range(4)]
        if self.body.dynamic:
            motor = d[ROT].P
            # J(t) + J'(t) h/2, the step's middle as the drive extrapolates it.
            target = self.inertia(ROT, d3) - motor
            if second_order:
                target += 0.5 * step * self.inertia_rate(ROT, d3, d3_d)
            if abs(target - (carried[ROT] - motor)) > INERTIA_STEP * carried[ROT]:
                carried[ROT] = motor + target
        return t, tuple(taus), tuple(rates), tuple(motion), tuple(accelerations), \
            tuple(carried)

    def control(self, t: float, y: np.ndarray, integral: list[float],
                taus: tuple[float, ...] | None = None,
                origin: float | None = None,
                inertias: tuple[float, ...] | None = None) -> list[float]:
        """Drive voltages at sample time ``t``; updates the integrators in place.

        ``taus``: the loads the drives use (default: the continuous ones at ``t``).
        ``origin``: the drives extrapolate the plan from this instant with its jerk
        held, as a drive given (q, q', q'', jerk) at a communication point does
        (default: the exact plan at ``t``). ``inertias``: the shaft inertias the drives
        design their law on (default: those of the pose at ``t``; a drive knows its
        load inertia).
        """
        if origin is None:
            reference = self.plan.at(t)
        else:
            s = t - origin
            reference = [(q + s * (v + s * (a / 2.0 + s * jk / 6.0)),
                          v + s * (a + s * jk / 2.0), a + s * jk, jk)
                         for q, v, a, jk in self.plan.at(origin)]
        if taus is None:
            taus = self.loads(y)
        if inertias is None:
            d3 = self.drives[STR].k * float(y[3])
            inertias = tuple(self.inertia(j, d3) for j in range(4))
        voltages = []
        for j, m in enumerate(self.drives):
            inertia = inertias[j]
            k_th, k_om, k_i, k_int = dataclasses.replace(m, P=inertia).gains
            q_r, qd_r, qdd_r, qddd_r = (v / m.k for v in reference[j])
            theta, omega, current = y[3 * j: 3 * j + 3]
            i_ff = (inertia * qdd_r + m.Q + taus[j]) / m.K_M
            u_ff = m.R * i_ff + m.L * inertia * qddd_r / m.K_M + m.K_a * qd_r
            error = q_r - theta
            u = (u_ff + k_th * error + k_om * (qd_r - omega) + k_i * (i_ff - current)
                 + k_int * integral[j])
            if not -m.U_max <= u <= m.U_max:
                # Beyond U_max the drive hands over to its reference governor, which
                # this reference does not model: it covers feasible plans only.
                raise ValueError(f"{JOINTS[j]}: the drive saturates at t = {t!r} s "
                                 f"(asks for {u:.6g} V, U_max = {m.U_max!r} V); this "
                                 "reference models the unsaturated drive only")
            integral[j] += error * self.Tc
            voltages.append(u)
        return voltages

    def row(self, t: float, y: np.ndarray, voltages: list[float]) -> list[float]:
        """One output row (see :data:`COLUMNS`)."""
        d = self.drives
        out = [t]
        for j in range(4):
            out += [d[j].k * y[3 * j], d[j].k * y[3 * j + 1], y[3 * j + 2], voltages[j]]
        th, d3, d1, d4 = (d[j].k * y[3 * j] for j in range(4))
        load_rotation, load_stretch = joint_loads(self.body, th, d3)
        out += [y[14], y[12], d3 * math.sin(th), d4, d1 + d3 * math.cos(th),
                load_rotation, load_stretch]
        out += list(y[ENERGY:ENERGY + 12]) + list(y[THERMAL:THERMAL + 4])
        out += [y[PITCH + 2], y[PITCH]]
        return [float(v) for v in out]


ENERGY_OUTPUTS = ("E_electrical", "E_copper", "E_mechanical")
COLUMNS = (["time"] + [f"{j}.{v}" for j in JOINTS for v in ("q", "qd", "i", "U_applied")]
           + ["body.tilt", "body.phi", "body.end.x", "body.end.y", "body.end.z",
              "body.load.rotation", "body.load.stretch"]
           + [f"{j}.{v}" for j in JOINTS for v in ENERGY_OUTPUTS]
           + [f"{j}.T_winding" for j in JOINTS] + ["body.tilt_cross", "body.psi"])


def simulate(system: System, rtol: float = RTOL, atol: np.ndarray = ATOL,
             stop: float = STOP, output_step: float = OUTPUT_STEP,
             method: str = "DOP853", max_step: float = math.inf,
             sampled_coupling: bool = False, coupling_step: float | None = None,
             second_order: bool = False) -> np.ndarray:
    """Run the monolithic model; rows every ``output_step`` (a multiple of Tc).

    ``sampled_coupling`` (verification only) couples drives and body as a Jacobi
    co-simulation with communication step ``coupling_step`` (a multiple of Tc, default
    Tc) does. First order (``second_order`` false): the gravity loads of each
    communication point are held over its step, the drives' samples inside it use
    them, and the body sees the joint motion of the communication point extrapolated
    with constant acceleration, and the drives extrapolate the plan from the
    communication point with its jerk held. Second order: the loads are extrapolated
    with their first and second derivatives (in the motors and at the samples), the
    joint motion with constant jerk (:meth:`System.held`), and the drives follow the
    plan exactly (their extrapolation with snap and crackle is exact for the
    polynomial segments). The reference proper (``False``) evaluates both
    continuously.
    """
    tc = system.Tc
    n_samples = round((stop - START) / tc)
    every = round(output_step / tc)
    step = tc if coupling_step is None else coupling_step
    per_step = round(step / tc)
    if abs(n_samples * tc - (stop - START)) > 1e-9 or abs(every * tc - output_step) > 1e-12:
        raise ValueError("stop time and output step must be multiples of control_period")
    if per_step < 1 or abs(per_step * tc - step) > 1e-12:
        raise ValueError("the coupling step must be a multiple of control_period")
    y = system.y0.copy()
    integral = [0.0] * 4
    voltages = list(system.hold_voltage)
    rows = [system.row(START, y, voltages)]
    held = previous = None
    carried: list[float] | None = None
    for n in range(n_samples):
        t0 = START + n * tc
        t1 = START + (n + 1) * tc
        if sampled_coupling and n % per_step == 0:
            before = None if carried is None else list(carried)
            held = system.held(t0, y, voltages, second_order, previous, held, step, carried)
            carried = list(held[5])
            if before is not None:
                # A drive that takes a new inertia keeps its speed: its stored energy
                # moves by (1/2) dP omega^2, booked as work on the load.
                y = y.copy()
                for j in range(4):
                    omega = float(y[3 * j + 1])
                    y[ENERGY + 3 * j + 2] -= 0.5 * (carried[j] - before[j]) * omega * omega
        previous = y
        voltages = system.control(
            t0, y, integral, None if held is None else system.held_loads(held, t0),
            held[0] if held is not None and not second_order and per_step > 1 else None,
            None if held is None else held[5])
        sol = solve_ivp(system.rhs, (t0, t1), y, method=method, rtol=rtol, atol=atol,
                        max_step=max_step, args=(tuple(voltages), held))
        if not sol.success:
            raise RuntimeError(f"integration failed on [{t0}, {t1}]: {sol.message}")
        y = sol.y[:, -1]
        if (n + 1) % every == 0:
            rows.append(system.row(round(t1, 12), y, voltages))
    return np.array(rows)


def write_csv(path: Path, data: np.ndarray) -> None:
    lines = [",".join(f'"{c}"' for c in COLUMNS)]
    lines += [",".join(repr(float(v)) for v in row) for row in data]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


# Max |co-simulation - reference| per column of a default `orchestrate ssp/arm2.ssp`
# run (Jacobi, second-order coupling, h = 10 ms), measured with `orchestrate compare
# RESULT arm2_ref.csv --rtol 0 --atol 0` (its max |deviation| per column);
# arm2_ref.opt's tolerances for `orchestrate compare` are 5-10x these, or the column's
# band floor where that is larger (fmus/sidecar.py, tolerance_for), checked by
# tests/fmus/common/test_reference_sidecars.py and tests/fmus/common/test_band_floors.py.
COSIMULATION_MEASURED = {
    "rotation.q": 3.59e-08, "rotation.qd": 6.34e-06, "rotation.i": 0.000776,
    "rotation.U_applied": 0.0134, "stretch.q": 8.27e-11, "stretch.qd": 1.41e-08,
    "stretch.i": 5.1e-06, "stretch.U_applied": 6.25e-05, "lateral.q": 3.53e-09,
    "lateral.qd": 6.2e-07, "lateral.i": 6.46e-05, "lateral.U_applied": 0.00104,
    "vertical.q": 1.46e-12, "vertical.qd": 1.25e-10, "vertical.i": 1.4e-08,
    "vertical.U_applied": 1.93e-07, "body.tilt": 7.68e-07, "body.phi": 2.3e-06,
    "body.end.x": 3.75e-09, "body.end.y": 1.46e-12, "body.end.z": 1.67e-08,
    "body.load.rotation": 4.88e-07, "body.load.stretch": 4.58e-07,
    "rotation.E_electrical": 0.00298, "rotation.E_copper": 0.00282,
    "rotation.E_mechanical": 0.000252, "stretch.E_electrical": 3.14e-05,
    "stretch.E_copper": 1.11e-06, "stretch.E_mechanical": 3.17e-05,
    "lateral.E_electrical": 1.91e-06, "lateral.E_copper": 1.51e-07,
    "lateral.E_mechanical": 2.06e-06, "vertical.E_electrical": 4.01e-08,
    "vertical.E_copper": 3.43e-11, "vertical.E_mechanical": 4.01e-08,
    "rotation.T_winding": 7e-05, "stretch.T_winding": 5.28e-07,
    "lateral.T_winding": 7.12e-08, "vertical.T_winding": 1.71e-11,
    "body.tilt_cross": 0.000129, "body.psi": 1.86e-08,
}


def band_scales(data: np.ndarray) -> tuple[dict[str, float], dict[str, float]]:
    """Per column of ``data`` (rows as :func:`simulate` returns them) the largest |value|
    [column unit] and, where the column is zero throughout, an absolute band floor.

    The mechanical work of a joint without load (lateral, vertical: Q = tau = 0) is
    zero throughout; its floor is that of the joint's electrical energy, the energy
    flow the work is a part of [J].
    """
    scales = {name: float(np.max(np.abs(data[:, index])))
              for index, name in enumerate(COLUMNS[1:], start=1)}
    floors = {name: band_floor(scales[name.replace("E_mechanical", "E_electrical")])
              for name in scales if name.endswith(".E_mechanical") and scales[name] == 0.0}
    return scales, floors


def write_opt(path: Path, step: float, data: np.ndarray) -> None:
    """The experiment and the comparison band |Δ| <= AbsTol.<column> of every column
    (:func:`fmus.sidecar.tolerance_for` of the measured error, with the band floor of
    the column in ``data``, the reference's rows)."""
    scales, floors = band_scales(data)
    # the writer of every reference's sidecar: the FMI cross-check form (no setup file:
    # the system's parameters are in arm2_ref.parameters.json)
    write_sidecar(path, start=START, stop=STOP, step=step, measured=COSIMULATION_MEASURED,
                  scales=scales, floors=floors)


def reference_parameters(ssd: Path = SSD) -> list[dict[str, object]]:
    """Every value the model reads or assumes, as ``arm2_ref.parameters.json`` lists it:
    ``{"name", "value", "origin"}``, in the order :func:`build_model` reads them; the
    origin is the parameter file, or ``assumed: <meaning>`` (``default of the model``
    for a default of ``start_at_reference`` or ``alpha_R``) for a value no set gives."""
    origins: dict[str, str] = {}
    values = load_parameters(ssd, origins)
    used: dict[str, object] = {}
    build_model(values, used)
    entries = []
    for name, value in used.items():
        if name in origins:
            origin = origins[name]
        elif name in ASSUMED:
            origin = f"assumed: {ASSUMED[name][1]}"
        else:
            origin = "default of the model"
        entries.append({"name": name, "value": value, "origin": origin})
    return entries


def write_parameters(path: Path) -> Path:
    """``arm2_ref.parameters.json``: :func:`reference_parameters` and the experiment."""
    return write_parameter_record(
        path, reference_parameters(), reference="arm2_ref.csv",
        written_by="ssp/reference/make_arm2_reference.py",
        settings={"start_time": START, "stop_time": STOP})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="repeat with rtol 1e-12 and report the largest differences")
    parser.add_argument("--output-dir", type=Path, default=HERE)
    args = parser.parse_args(argv)
    system = System(*build_model(load_parameters()))
    wall = time.perf_counter()
    data = simulate(system)
    seconds = time.perf_counter() - wall
    args.output_dir.mkdir(parents=True, exist_ok=True)
    write_csv(args.output_dir / "arm2_ref.csv", data)
    write_opt(args.output_dir / "arm2_ref.opt", OUTPUT_STEP, data)
    write_parameters(args.output_dir / "arm2_ref.parameters.json")
    print(f"wrote {args.output_dir / 'arm2_ref.csv'} ({len(data)} rows) in {seconds:.1f} s")
    if args.check:
        # DOP853 takes one step per 1-ms interval at rtol 1e-10 (|λ|·Tc ≈ 0.1, so
        # its 8th-order error estimate is tiny): compare with (a) the same method
        # forced to 8 steps per interval at rtol 1e-12 and (b) an implicit method of a
        # different family (Radau IIA, order 5).
        variants = {
            "DOP853 rtol 1e-12, max_step Tc/8": dict(rtol=1e-12, atol=ATOL / 100.0,
                                                     max_step=system.Tc / 8),
            "Radau rtol 1e-10": dict(rtol=1e-10, atol=ATOL, method="Radau"),
        }
        for label, options in variants.items():
            wall = time.perf_counter()
            other = simulate(system, **options)
            print(f"{label}: {time.perf_counter() - wall:.1f} s; max |difference|:")
            for index, name in enumerate(COLUMNS[1:], start=1):
                diff = np.max(np.abs(other[:, index] - data[:, index]))
                print(f"  {name:22s} {diff:.3e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
