"""Joint motor of the arm2 robot and its exact stepping: equations only, no FMI.

The unified joint model of the paper, eq. (10)-(12), with a load torque added:

    P * domega/dt = K_M * i - B * omega - Q - tau_load
    L * di/dt     = U - R * i - K_a * omega
    dtheta/dt     = omega,            q = k * theta

State x = [theta, omega, i]; input u = [U, Q + tau_load]. Between two instants at
which ``U`` and ``tau_load`` change, the system is linear time-invariant with a
constant input, so it is stepped exactly with the matrix exponential of the
augmented matrix [[A, B], [0, 0]] (zero-order hold): cached for holds of whole
control periods, in closed form for any other hold (:class:`ExactStepper`). A load
given with its rate (``tau_load_rate``) rises linearly over the communication step;
given also with its second derivative (``tau_load_acc``) follows a parabola; its
ramp and parabola add two closed-form columns per hold (:func:`load_columns`). Host
instants within a tolerance of the drive's sample grid are snapped to it
(:class:`SampleGrid`), so the cost and the result do not depend on how the host
represents time. Only the standard library is used: the FMU must load without
numpy/scipy.
"""

from __future__ import annotations

import copy
import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

Matrix = list[list[float]]

# Host instants within this fraction of the control period of a sample instant are that
# instant (1 ns at 1 kHz): far above the drift of a host that sums its steps in floating
# point (2.9e-12 s after 15 000 steps of 1 ms, 0.6 ns after 200 000), far below any
# time constant here.
SNAP_FRACTION = 1e-6
# The series of the closed-form hold is summed for |eigenvalues| * duration below this
# bound; longer holds are halved that many times and doubled back.
SERIES_BOUND = 0.5
# Series terms below this (the sums are of order 1/2) no longer change a double.
SERIES_CUTOFF = 1e-18
# Hold matrices kept by ExactStepper (least recently used dropped first): whole periods
# per duration rounded to 1e-15 s, fragments per exact duration (a tick-counting host
# with 0.7-ms steps cuts 100 distinct fragments in 15 s).
PERIOD_CACHE_SIZE = 64
FRAGMENT_CACHE_SIZE = 128

Hold = tuple[Matrix, Matrix]
"""Φ (3×3) and Γ (3×2) of one zero-order hold."""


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
    B : float
        Viscous friction at the motor shaft [N·m·s/rad] (0: none). The joint's Coulomb
        friction is a load torque (:mod:`joint_motor_friction`), not a parameter here.
    """

    P: float
    Q: float
    K_M: float
    K_a: float
    R: float
    L: float
    k: float
    B: float = 0.0

    def state_matrix(self) -> Matrix:
        """A of dx/dt = A x + B u with x = [θ, ω, i]."""
        return [
            [0.0, 1.0, 0.0],
            [0.0, -self.B / self.P if self.B else 0.0, self.K_M / self.P],
            [0.0, -self.K_a / self.L, -self.R / self.L],
        ]

    def input_matrix(self) -> Matrix:
        """B of dx/dt = A x + B u with u = [U, Q + τ_load]."""
        return [[0.0, 0.0], [0.0, -1.0 / self.P], [1.0 / self.L, 0.0]]


class SampleGrid:
    """The drive's sample instants ``start + n * period`` as a tick-counting host has them.

    ``start`` and ``period`` are read as the decimals they print as (``repr``), so the
    instants are exact rationals; :meth:`instant` is the double nearest to one, which
    is what a host that counts time in integer ticks passes (``ticks / 1e9``, correctly
    rounded). A host instant within :attr:`tolerance` of a sample instant *is* that
    instant (:meth:`snap`); every host on the grid, whether it counts ticks or sums its
    steps in floating point, therefore hands the drive the same numbers.

    Parameters
    ----------
    start : float
        First sample instant [s] (the experiment's start time).
    period : float
        Sample period Tc [s], > 0.
    """

    def __init__(self, start: float, period: float) -> None:
        first, step = Fraction(repr(start)), Fraction(repr(period))
        self.start, self.period = start, period
        self.denominator = math.lcm(first.denominator, step.denominator)
        self.start_ticks = first.numerator * (self.denominator // first.denominator)
        self.period_ticks = step.numerator * (self.denominator // step.denominator)
        self.tolerance = SNAP_FRACTION * period  # [s]

    def instant(self, n: int) -> float:
        """Sample instant ``n`` [s], correctly rounded."""
        return (self.start_ticks + n * self.period_ticks) / self.denominator

    def duration(self, k: int) -> float:
        """``k`` periods [s], correctly rounded."""
        return k * self.period_ticks / self.denominator

    def index(self, t: float) -> int | None:
        """Number of the sample instant within :attr:`tolerance` of ``t`` [s], or None."""
        n = round((t - self.start) / self.period)
        return n if abs(t - self.instant(n)) <= self.tolerance else None

    def snap(self, t: float) -> float:
        """``t`` [s], or the sample instant it is within :attr:`tolerance` of."""
        n = self.index(t)
        return t if n is None else self.instant(n)

    def periods(self, h: float) -> int:
        """``k >= 1`` if ``h`` [s] is within :attr:`tolerance` of ``k`` periods, else 0."""
        k = round(h / self.period)
        return k if k >= 1 and abs(h - self.duration(k)) <= self.tolerance else 0

    def span(self, t: float, h: float) -> tuple[float, float]:
        """Start and end [s] of the host step from ``t`` over ``h`` seconds, snapped.

        A step from one sample instant to another becomes what a tick-counting host
        passes: the start instant plus the correctly rounded whole periods. An end off
        the grid stays the host's ``t + h``, so that it meets the next step's start.
        """
        # index() and instant() inlined: this runs once per step.
        start, period, tolerance = self.start, self.period, self.tolerance
        ticks, step, denominator = self.start_ticks, self.period_ticks, self.denominator
        t_end = t + h
        first, last = round((t - start) / period), round((t_end - start) / period)
        t_first = (ticks + first * step) / denominator
        on_grid = abs(t - t_first) <= tolerance
        t_last = (ticks + last * step) / denominator
        if abs(t_end - t_last) <= tolerance:
            if on_grid:
                return t_first, t_first + (last - first) * step / denominator
            return t, t_last
        return (t_first if on_grid else t), t_end


def _halved(params: MotorParameters, h: float
            ) -> tuple[float, float, float, float, float, float, int, float, float, float]:
    """The 2×2 block N = [[−d, a], [−b, −c]] of (ω, i) (a = K_M/P, b = K_a/L, c = R/L,
    d = B/P), −trace N = c + d, det N = a b + c d, and the halving of a hold of ``h`` s
    that the series of :func:`hold_matrices` and :func:`load_columns` need:
    ``squarings`` halvings to τ = h/2^squarings with |eigenvalues|·τ ≤
    :data:`SERIES_BOUND`, and the trace and determinant of Z = N τ. Returns
    (a, b, c, d, −trace N, det N, squarings, τ, trace Z, det Z). Without viscous
    friction (d = 0) every number is the one of the frictionless motor, bit for bit."""
    a, b, c = params.K_M / params.P, params.K_a / params.L, params.R / params.L
    d = params.B / params.P
    spread = c + d  # -trace N
    det = a * b + c * d  # det N
    # |eigenvalues of N| <= c + d + sqrt(a b): the real ones are at most c + d, complex
    # ones have modulus sqrt(det) <= sqrt(a b) + (c + d)/2.
    rate = spread + math.sqrt(a * b)
    squarings = 0
    if rate * h > SERIES_BOUND:
        squarings = math.ceil(math.log2(rate * h / SERIES_BOUND))
    tau = h * 0.5**squarings
    return a, b, c, d, spread, det, squarings, tau, -spread * tau, det * tau * tau


def hold_matrices(params: MotorParameters, h: float) -> Hold:
    """Φ(h), Γ(h) of the zero-order hold in closed form, without a matrix exponential.

    θ' = ω only integrates, so everything follows from the 2×2 block
    N = [[−d, a], [−b, −c]] of (ω, i) (a = K_M/P, b = K_a/L, c = R/L, d = B/P):
    W = e^{Nh}, F = ∫₀ʰ W, G = ∫₀ʰ F. By Cayley–Hamilton (N² = −(c + d) N − (ab + cd) I)
    each is
    α I + β N with scalars α, β, summed from the power series of N·τ (Z^k = u_k I + v_k Z)
    for |eigenvalues|·τ ≤ :data:`SERIES_BOUND`; a longer hold is halved s times and
    doubled back with W(2τ) = W², F(2τ) = F + W F, G(2τ) = G + τ F + W G. Every
    parameter case (complex, real or repeated eigenvalues, K_a = 0, R = 0) takes the
    same path. Measured (tests/fmus/joint_motor/test_host_time.py): for holds up to 1 ms (the servo
    loop's fragments are shorter than one control period) every entry within 4.3e-16
    of its value, relative, against a 60-digit Taylor series; longer holds within
    5e-14 of their row's largest entry against scipy (3 s), like any matrix
    exponential.

    Parameters
    ----------
    params : MotorParameters
    h : float
        Hold duration [s], >= 0.
    """
    a, b, c, d, spread, det, squarings, tau, trace_z, det_z = _halved(params, h)
    # φ2(Z) = Σ Z^k/(k+2)! = s0 I + s1 Z, term by term (p I + q Z = Z^k/(k+2)!); then
    # φ1 = Z φ2 + I and e^Z = Z φ1 + I (Z² = trace_z Z − det_z I).
    p, q = 0.5, 0.0
    s0, s1 = 0.5, 0.0
    k = 0
    while abs(p) + abs(q) >= SERIES_CUTOFF:
        k += 1
        p, q = -det_z * q / (k + 2), (p + trace_z * q) / (k + 2)
        s0 += p
        s1 += q
    f0, f1 = 1.0 - det_z * s1, s0 + trace_z * s1
    e0, e1 = 1.0 - det_z * f1, f0 + trace_z * f1
    # In the basis (I, N): W = w0 I + w1 N, F = F0 I + F1 N, G = G0 I + G1 N.
    w0, w1 = e0, e1 * tau
    F0, F1 = f0 * tau, f1 * tau * tau
    G0, G1 = s0 * tau * tau, s1 * tau * tau * tau
    for _ in range(squarings):
        wg0, wg1 = w0 * G0 - det * w1 * G1, w0 * G1 + w1 * G0 - spread * w1 * G1
        wf0, wf1 = w0 * F0 - det * w1 * F1, w0 * F1 + w1 * F0 - spread * w1 * F1
        G0, G1 = G0 + tau * F0 + wg0, G1 + tau * F1 + wg1
        F0, F1 = F0 + wf0, F1 + wf1
        w0, w1 = w0 * w0 - det * w1 * w1, 2.0 * w0 * w1 - spread * w1 * w1
        tau *= 2.0
    inv_l, inv_p = 1.0 / params.L, 1.0 / params.P
    # Row ω of N is [−d, a], row i is [−b, −c]; d = 0 leaves every entry as it was.
    f_ww, w_ww = F0 - d * F1, w0 - d * w1
    phi = [[1.0, f_ww, F1 * a], [0.0, w_ww, w1 * a], [0.0, -w1 * b, w0 - w1 * c]]
    gamma = [[G1 * a * inv_l, -(G0 - d * G1) * inv_p], [F1 * a * inv_l, -f_ww * inv_p],
             [(F0 - F1 * c) * inv_l, F1 * b * inv_p]]
    return phi, gamma


def load_columns(params: MotorParameters, h: float) -> tuple[list[float], list[float]]:
    """Responses [θ, ω, i] to a load ramp and a load parabola over a hold of ``h`` s.

    The state's change at the end of a hold, from x = 0 with U = 0, when the load
    ``Q + τ_load`` is ``s`` (1 N·m/s from 0 at the start of the hold), resp. ``s²/2``
    (1 N·m/s²): the columns Γ₁ = ∫₀ʰ e^{Aσ} B_τ (h − σ) dσ and
    Γ₂ = ∫₀ʰ e^{Aσ} B_τ (h − σ)²/2 dσ of a first- and second-order hold,
    B_τ = [0, −1/P, 0]. A load ``l0 + l1 s + l2 s²/2`` over the hold then gives
    x⁺ = Φ x + Γ [U, l0] + Γ₁ l1 + Γ₂ l2. With W, F, G of :func:`hold_matrices`,
    H = ∫₀ʰ G and I = ∫₀ʰ H (each power of (h − σ) integrates once more),
    Γ₁ = [−(H₀ − d H₁)/P, −(G₀ − d G₁)/P, G₁ b/P] and
    Γ₂ = [−(I₀ − d I₁)/P, −(H₀ − d H₁)/P, H₁ b/P] in the basis (I, N).
    Summed the same way from φ4(Z) = Σ Z^k/(k+4)!, doubled back with
    H(2τ) = H + τ G + τ²/2 F + W H and I(2τ) = I + τ H + τ²/2 G + τ³/6 F + W I.
    Measured (tests/system/test_coupling_order.py): every entry within 1.0e-15 of a 60-digit
    Taylor series of the exponential of the augmented matrix (holds of 1 ns to 50 ms).

    Parameters
    ----------
    params : MotorParameters
    h : float
        Hold duration [s], >= 0.

    Returns
    -------
    tuple of two lists of float
        Γ₁ [rad, rad/s, A per N·m/s] and Γ₂ [rad, rad/s, A per N·m/s²].
    """
    a, b, c, d, spread, det, squarings, tau, trace_z, det_z = _halved(params, h)
    # φ4(Z) = Σ Z^k/(k+4)! = v0 I + v1 Z, then φ3 = Z φ4 + I/6, φ2 = Z φ3 + I/2,
    # φ1 = Z φ2 + I, e^Z = Z φ1 + I (Z² = trace_z Z − det_z I).
    p, q = 1.0 / 24.0, 0.0
    v0, v1 = p, 0.0
    k = 0
    while abs(p) + abs(q) >= SERIES_CUTOFF:
        k += 1
        p, q = -det_z * q / (k + 4), (p + trace_z * q) / (k + 4)
        v0 += p
        v1 += q
    t0, t1 = 1.0 / 6.0 - det_z * v1, v0 + trace_z * v1
    s0, s1 = 0.5 - det_z * t1, t0 + trace_z * t1
    f0, f1 = 1.0 - det_z * s1, s0 + trace_z * s1
    e0, e1 = 1.0 - det_z * f1, f0 + trace_z * f1
    w0, w1 = e0, e1 * tau
    F0, F1 = f0 * tau, f1 * tau * tau
    G0, G1 = s0 * tau * tau, s1 * tau**3
    H0, H1 = t0 * tau**3, t1 * tau**4
    I0, I1 = v0 * tau**4, v1 * tau**5
    for _ in range(squarings):
        wi0, wi1 = w0 * I0 - det * w1 * I1, w0 * I1 + w1 * I0 - spread * w1 * I1
        wh0, wh1 = w0 * H0 - det * w1 * H1, w0 * H1 + w1 * H0 - spread * w1 * H1
        wg0, wg1 = w0 * G0 - det * w1 * G1, w0 * G1 + w1 * G0 - spread * w1 * G1
        wf0, wf1 = w0 * F0 - det * w1 * F1, w0 * F1 + w1 * F0 - spread * w1 * F1
        half, sixth = 0.5 * tau * tau, tau**3 / 6.0
        I0, I1 = (I0 + tau * H0 + half * G0 + sixth * F0 + wi0,
                  I1 + tau * H1 + half * G1 + sixth * F1 + wi1)
        H0, H1 = H0 + tau * G0 + half * F0 + wh0, H1 + tau * G1 + half * F1 + wh1
        G0, G1 = G0 + tau * F0 + wg0, G1 + tau * F1 + wg1
        F0, F1 = F0 + wf0, F1 + wf1
        w0, w1 = w0 * w0 - det * w1 * w1, 2.0 * w0 * w1 - spread * w1 * w1
        tau *= 2.0
    inv_p = 1.0 / params.P
    h_ww = H0 - d * H1  # row ω of H (row ω of N is [−d, a]); d = 0: H0 itself
    return ([-h_ww * inv_p, -(G0 - d * G1) * inv_p, G1 * b * inv_p],
            [-(I0 - d * I1) * inv_p, -h_ww * inv_p, H1 * b * inv_p])


class ExactStepper:
    """Zero-order-hold discretisation x+ = Φ(h) x + Γ(h) u of the motor.

    Holds of whole control periods (the servo's hold between two samples, or a voltage-
    mode step of k periods) recur: their matrices are computed once from the matrix
    exponential of the augmented matrix (:func:`expm`) and cached per duration rounded
    to 1e-15 s (durations that differ less, float differences of grid instants, share
    one). Any other hold (a fragment cut by a host instant off the grid) is computed in
    closed form (:func:`hold_matrices`), so hosts with steps of any length cost no
    matrix exponential, and kept per exact duration (fragments recur when the host's
    steps do). ``exponentials`` and ``closed_forms`` count both.

    Parameters
    ----------
    params : MotorParameters
    grid : SampleGrid
        Tells whole periods from fragments (:meth:`SampleGrid.periods`).
    forms : callable, optional
        ``forms(params, h)``: the energy integrals of a hold of ``h`` s
        (:func:`joint_motor_energy.energy_forms`), kept by :meth:`energy` like the holds.
    closed_periods : bool
        Whole periods in closed form too (6 µs against 1.4 ms for the exponential, the
        same to 1.1e-16): for a motor whose parameters change every few steps (a
        varying load inertia), whose period holds do not recur long enough to repay
        the exponential.
    """

    def __init__(self, params: MotorParameters, grid: SampleGrid,
                 forms: Callable[[MotorParameters, float], Any] | None = None,
                 closed_periods: bool = False) -> None:
        self.params = params
        self.grid = grid
        self.forms = forms
        self.closed_periods = closed_periods
        self.exponentials = 0
        self.closed_forms = 0
        self.ramps = 0
        self.energies = 0
        self._energy_periods: OrderedDict[float, Any] = OrderedDict()
        self._energy_fragments: OrderedDict[float, Any] = OrderedDict()
        self._periods: OrderedDict[float, Hold] = OrderedDict()
        self._fragments: OrderedDict[float, Hold] = OrderedDict()
        self._ramp_periods: OrderedDict[float, tuple[list[float], list[float]]] = OrderedDict()
        self._ramp_fragments: OrderedDict[float, tuple[list[float], list[float]]] = \
            OrderedDict()

    def __deepcopy__(self, memo: dict) -> ExactStepper:
        """A copy for a saved FMU state that shares the cached matrices (never written
        after they are made) instead of copying them: the caches' tables are copied, so
        a restored state finds exactly the entries it had when it was saved, but saving
        costs no copy of up to 192 matrices (a deep copy of them was ~95 % of a state's
        cost). Parameters and grid are copied with ``memo``, so the copy's grid is its
        drive's grid as in the original."""
        twin = ExactStepper.__new__(ExactStepper)
        memo[id(self)] = twin
        twin.__dict__.update(self.__dict__)
        twin.params = copy.deepcopy(self.params, memo)
        twin.grid = copy.deepcopy(self.grid, memo)
        twin._periods = OrderedDict(self._periods)
        twin._fragments = OrderedDict(self._fragments)
        twin._ramp_periods = OrderedDict(self._ramp_periods)
        twin._ramp_fragments = OrderedDict(self._ramp_fragments)
        twin._energy_periods = OrderedDict(self._energy_periods)
        twin._energy_fragments = OrderedDict(self._energy_fragments)
        return twin

    def _exponential(self, h: float) -> Hold:
        a = self.params.state_matrix()
        b = self.params.input_matrix()
        augmented = [[x * h for x in a[r]] + [x * h for x in b[r]] for r in range(3)]
        augmented += [[0.0] * 5, [0.0] * 5]
        e = expm(augmented)
        self.exponentials += 1
        return [row[:3] for row in e[:3]], [row[3:] for row in e[:3]]

    def matrices(self, h: float) -> Hold:
        """Φ (3×3) and Γ (3×2) for a hold of ``h`` seconds."""
        return self._kept(h, self._periods, self._fragments, self._hold)

    def ramp(self, h: float) -> tuple[list[float], list[float]]:
        """Load-ramp and load-parabola columns Γ₁, Γ₂ (:func:`load_columns`) for a hold
        of ``h`` seconds.

        Only a drive fed a load rate needs them. Kept like the holds of :meth:`matrices`
        (whole periods per duration rounded to 1e-15 s, fragments per exact duration,
        the same cache sizes), always in closed form, counted by ``ramps``.
        """
        return self._kept(h, self._ramp_periods, self._ramp_fragments, self._ramp_columns)

    def energy(self, h: float) -> Any:
        """The energy integrals of a hold of ``h`` seconds (``forms(params, h)``), kept like
        the holds of :meth:`matrices` (the same keys and cache sizes), counted by
        ``energies``."""
        return self._kept(h, self._energy_periods, self._energy_fragments,
                          self._energy_forms)

    def period_caches(self) -> tuple[OrderedDict[float, Hold],
                                     OrderedDict[float, tuple[list[float], list[float]]],
                                     OrderedDict[float, Any]]:
        """The whole-period caches of :meth:`matrices`, :meth:`ramp` and :meth:`energy`
        (duration rounded to 1e-15 s -> entry, least recently used first), for a caller
        that looks the recurring holds up itself; it must move a hit to the end, as they
        do."""
        return self._periods, self._ramp_periods, self._energy_periods

    def period_key(self, h: float, kept: Any) -> float | None:
        """The key under which :meth:`matrices` (or :meth:`ramp`, :meth:`energy`) returns
        ``kept`` for every duration that rounds like ``h`` to 1e-15 s, if ``kept`` is the
        whole-period entry it returned for ``h``; None for a fragment (kept per exact
        duration)."""
        key = round(h, 15)
        if self._periods.get(key) is kept or self._ramp_periods.get(key) is kept \
                or self._energy_periods.get(key) is kept:
            return key
        return None

    def _energy_forms(self, h: float, whole: bool) -> Any:
        if self.forms is None:
            raise ValueError("this stepper was made without energy forms")
        self.energies += 1
        return self.forms(self.params, h)

    def _hold(self, h: float, whole: bool) -> Hold:
        if whole and not self.closed_periods:
            return self._exponential(h)
        self.closed_forms += 1
        return hold_matrices(self.params, h)

    def _ramp_columns(self, h: float, whole: bool) -> tuple[list[float], list[float]]:
        self.ramps += 1
        return load_columns(self.params, h)

    def _kept(self, h: float, periods: OrderedDict, fragments: OrderedDict,
              compute: Callable[[float, bool], Any]) -> Any:
        """``compute(h, whole)`` through two LRU caches: ``periods`` for durations of
        whole control periods (keyed by ``h`` rounded to 1e-15 s), ``fragments`` for the
        rest (keyed by the exact ``h``)."""
        # A duration whose 1e-15 key is a whole period's is itself within the grid's
        # tolerance of that period: look there first (the servo's every sample).
        key = round(h, 15)
        found = periods.get(key)
        if found is not None:
            periods.move_to_end(key)
            return found
        whole = self.grid.periods(h) > 0
        cache, size = ((periods, PERIOD_CACHE_SIZE) if whole
                       else (fragments, FRAGMENT_CACHE_SIZE))
        if not whole:
            key = h
        found = cache.get(key)
        if found is None:
            found = compute(h, whole)
            if len(cache) >= size:
                cache.popitem(last=False)
            cache[key] = found
        else:
            cache.move_to_end(key)
        return found

    def step_varying(self, x: list[float], voltage: float, load: float, rate: float,
                     acc: float, h: float) -> list[float]:
        """State after a hold of ``h`` s (> 0) with voltage ``voltage`` [V] held and the
        load ``Q + τ_load`` = ``load + rate·s + acc·s²/2`` [N·m, N·m/s, N·m/s²]:
        x⁺ = Φ x + Γ [U, load] + Γ₁ rate + Γ₂ acc (:meth:`matrices`, :meth:`ramp`)."""
        phi, gamma = self.matrices(h)
        ramp, parabola = self.ramp(h)
        x0, x1, x2 = x
        return [
            phi[r][0] * x0 + phi[r][1] * x1 + phi[r][2] * x2 + gamma[r][0] * voltage
            + gamma[r][1] * load + ramp[r] * rate + parabola[r] * acc
            for r in range(3)
        ]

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


def _recurring(stepper: ExactStepper, kept: OrderedDict, key: float, h: float,
               compute: Callable[[float], Any]) -> tuple[Any, float | None]:
    """An entry for a hold of ``h`` s and the key under which later holds of the same
    rounded duration get it (``period_key``; None for a fragment).

    ``kept`` is one of ``stepper.period_caches()`` and ``key`` is ``round(h, 15)``:
    an entry found there is moved to the end, as ``ExactStepper._kept`` does on its
    first lookup; otherwise ``compute(h)`` (``matrices`` or ``ramp``) decides.
    """
    found = kept.get(key)
    if found is not None:
        kept.move_to_end(key)
        return found, key
    found = compute(h)
    return found, stepper.period_key(h, found)
