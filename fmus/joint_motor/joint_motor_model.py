"""Joint motor and digital drive of the arm2 robot: equations only, no FMI.

The unified joint model of the paper, eq. (10)-(12), with a load torque added:

    P * domega/dt = K_M * i - Q - tau_load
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

The servo drive (:class:`JointDrive`) is a linear state-feedback law with
integral action. While the reference is feasible it is applied as is; when it is
not (the law asks for more than ``U_max``), a reference governor takes over: a
virtual copy of the motor, driven by a bounded virtual voltage and steered to the
reference with a braking-distance law, provides a feasible reference for the
same linear law until it has caught up with the external reference (see
:class:`Governor` and the FMU readme).
"""

from __future__ import annotations

import copy
import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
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


def hold_matrices(params: MotorParameters, h: float) -> Hold:
    """Φ(h), Γ(h) of the zero-order hold in closed form, without a matrix exponential.

    θ' = ω only integrates, so everything follows from the 2×2 block
    N = [[0, a], [−b, −c]] of (ω, i) (a = K_M/P, b = K_a/L, c = R/L):
    W = e^{Nh}, F = ∫₀ʰ W, G = ∫₀ʰ F. By Cayley–Hamilton (N² = −c N − ab I) each is
    α I + β N with scalars α, β, summed from the power series of N·τ (Z^k = u_k I + v_k Z)
    for |eigenvalues|·τ ≤ :data:`SERIES_BOUND`; a longer hold is halved s times and
    doubled back with W(2τ) = W², F(2τ) = F + W F, G(2τ) = G + τ F + W G. Every
    parameter case (complex, real or repeated eigenvalues, K_a = 0, R = 0) takes the
    same path. Measured (tests/test_host_time.py): for holds up to 1 ms (the servo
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
    a, b, c = params.K_M / params.P, params.K_a / params.L, params.R / params.L
    det = a * b  # det N; trace N = -c
    rate = c + math.sqrt(det)  # bounds |eigenvalues of N|
    squarings = 0
    if rate * h > SERIES_BOUND:
        squarings = math.ceil(math.log2(rate * h / SERIES_BOUND))
    tau = h * 0.5**squarings
    trace_z, det_z = -c * tau, det * tau * tau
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
        wg0, wg1 = w0 * G0 - det * w1 * G1, w0 * G1 + w1 * G0 - c * w1 * G1
        wf0, wf1 = w0 * F0 - det * w1 * F1, w0 * F1 + w1 * F0 - c * w1 * F1
        G0, G1 = G0 + tau * F0 + wg0, G1 + tau * F1 + wg1
        F0, F1 = F0 + wf0, F1 + wf1
        w0, w1 = w0 * w0 - det * w1 * w1, 2.0 * w0 * w1 - c * w1 * w1
        tau *= 2.0
    inv_l, inv_p = 1.0 / params.L, 1.0 / params.P
    phi = [[1.0, F0, F1 * a], [0.0, w0, w1 * a], [0.0, -w1 * b, w0 - w1 * c]]
    gamma = [[G1 * a * inv_l, -G0 * inv_p], [F1 * a * inv_l, -F0 * inv_p],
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
    Γ₁ = [−H₀/P, −G₀/P, G₁ b/P] and Γ₂ = [−I₀/P, −H₀/P, H₁ b/P] in the basis (I, N).
    Summed the same way from φ4(Z) = Σ Z^k/(k+4)!, doubled back with
    H(2τ) = H + τ G + τ²/2 F + W H and I(2τ) = I + τ H + τ²/2 G + τ³/6 F + W I.
    Measured (tests/test_coupling_order.py): every entry within 1.0e-15 of a 60-digit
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
    a, b, c = params.K_M / params.P, params.K_a / params.L, params.R / params.L
    det = a * b
    rate = c + math.sqrt(det)
    squarings = 0
    if rate * h > SERIES_BOUND:
        squarings = math.ceil(math.log2(rate * h / SERIES_BOUND))
    tau = h * 0.5**squarings
    trace_z, det_z = -c * tau, det * tau * tau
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
        wi0, wi1 = w0 * I0 - det * w1 * I1, w0 * I1 + w1 * I0 - c * w1 * I1
        wh0, wh1 = w0 * H0 - det * w1 * H1, w0 * H1 + w1 * H0 - c * w1 * H1
        wg0, wg1 = w0 * G0 - det * w1 * G1, w0 * G1 + w1 * G0 - c * w1 * G1
        wf0, wf1 = w0 * F0 - det * w1 * F1, w0 * F1 + w1 * F0 - c * w1 * F1
        half, sixth = 0.5 * tau * tau, tau**3 / 6.0
        I0, I1 = (I0 + tau * H0 + half * G0 + sixth * F0 + wi0,
                  I1 + tau * H1 + half * G1 + sixth * F1 + wi1)
        H0, H1 = H0 + tau * G0 + half * F0 + wh0, H1 + tau * G1 + half * F1 + wh1
        G0, G1 = G0 + tau * F0 + wg0, G1 + tau * F1 + wg1
        F0, F1 = F0 + wf0, F1 + wf1
        w0, w1 = w0 * w0 - det * w1 * w1, 2.0 * w0 * w1 - c * w1 * w1
        tau *= 2.0
    inv_p = 1.0 / params.P
    return ([-H0 * inv_p, -G0 * inv_p, G1 * b * inv_p],
            [-I0 * inv_p, -H0 * inv_p, H1 * b * inv_p])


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
    """

    def __init__(self, params: MotorParameters, grid: SampleGrid) -> None:
        self.params = params
        self.grid = grid
        self.exponentials = 0
        self.closed_forms = 0
        self.ramps = 0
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

    def period_caches(self) -> tuple[OrderedDict[float, Hold],
                                     OrderedDict[float, tuple[list[float], list[float]]]]:
        """The whole-period caches of :meth:`matrices` and :meth:`ramp` (duration rounded
        to 1e-15 s -> entry, least recently used first), for a caller that looks the
        recurring holds up itself; it must move a hit to the end, as they do."""
        return self._periods, self._ramp_periods

    def period_key(self, h: float, kept: Any) -> float | None:
        """The key under which :meth:`matrices` (or :meth:`ramp`) returns ``kept`` for every
        duration that rounds like ``h`` to 1e-15 s, if ``kept`` is the whole-period entry
        it returned for ``h``; None for a fragment (kept per exact duration)."""
        key = round(h, 15)
        if self._periods.get(key) is kept or self._ramp_periods.get(key) is kept:
            return key
        return None

    def _hold(self, h: float, whole: bool) -> Hold:
        if whole:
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
    """

    lam_p: float
    lam_w: float
    lam_i: float
    budget: float
    braking_fraction: float = 0.5

    # mu = GOVERNOR_RATE * bandwidth; budget = BUDGET_FRACTION * U_max.
    GOVERNOR_RATE = 0.25
    BUDGET_FRACTION = 0.9

    @classmethod
    def for_drive(cls, params: MotorParameters, bandwidth: float,
                  u_max: float) -> GovernorDesign:
        """Design from the motor, the servo bandwidth [rad/s] and ``U_max`` [V]."""
        mu = cls.GOVERNOR_RATE * bandwidth
        return cls(lam_p=mu / 3.0, lam_w=mu, lam_i=3.0 * mu - params.R / params.L,
                   budget=cls.BUDGET_FRACTION * u_max)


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
        alpha_c = alpha_r + d.lam_w * (omega_c - omega)
        current_c = (p.P * alpha_c + load) / p.K_M
        voltage = (p.R * current_c + p.K_a * omega + p.L * d.lam_i * (current_c - current)
                   + p.L * p.P * jerk_r / p.K_M)
        self.voltage = min(max(voltage, -d.budget), d.budget)
        return self.voltage


@dataclass
class SaturationMonitor:
    """When, how long and how badly a drive could not do what it was asked.

    Saturation is judged where the drive decides: at its sample instants in servo
    mode, at communication points in voltage mode. ``events`` collects the
    transitions (``("enter" | "leave", t, error, requested_voltage)``) until the
    caller takes them.
    """

    saturated: bool = False
    closed_time: float = 0.0
    since: float | None = None
    peak_error: float = 0.0
    events: list[tuple[str, float, float, float]] = field(default_factory=list)

    def update(self, t: float, saturated: bool, error: float, requested: float) -> None:
        """Record the verdict of instant ``t`` [s] (error in joint units, voltage V)."""
        if saturated and not self.saturated:
            self.since = t
            self.events.append(("enter", t, error, requested))
        elif not saturated and self.saturated:
            self.closed_time += t - (self.since if self.since is not None else t)
            self.since = None
            self.events.append(("leave", t, error, requested))
        self.saturated = saturated

    def saturation_time(self, now: float) -> float:
        """Total time [s] spent saturated up to ``now`` [s]."""
        if self.since is None:
            return self.closed_time
        return self.closed_time + (now - self.since)


@dataclass
class SaturationReport:
    """Turns saturation events into a bounded number of log messages.

    A leave is reported only once the drive has stayed unsaturated for
    ``leave_delay`` seconds; re-entering before that continues the episode
    silently, so a drive chattering at its limit yields one pair of messages.
    After ``limit`` messages one final notice says that further ones are dropped.
    """

    unit: str
    voltage_mode: bool = False
    leave_delay: float = 0.1
    limit: int = 10
    sent: int = 0
    episode_start: float = 0.0
    pending_leave: tuple[float, float] | None = None

    def _emit(self, out: list[str], message: str) -> None:
        if self.sent < self.limit:
            out.append(message)
        elif self.sent == self.limit:
            out.append(f"further saturation messages suppressed (limit {self.limit}); "
                       "the saturation_time output keeps counting")
        self.sent += 1

    def _leave_message(self, t_left: float, error: float) -> str:
        text = (f"left saturation at t = {t_left:.6g} s after "
                f"{t_left - self.episode_start:.6g} s")
        if not self.voltage_mode:
            text += f"; tracking error |q_ref - q| = {error:.3g} {self.unit}"
        return text

    def feed(self, events: list[tuple[str, float, float, float]], now: float,
             u_max: float) -> list[str]:
        """Messages for ``events`` and for a leave that has now lasted long enough."""
        out: list[str] = []
        for kind, t, error, requested in events:
            if kind == "enter":
                if self.pending_leave is not None:  # chattering: same episode
                    self.pending_leave = None
                    continue
                self.episode_start = t
                if self.voltage_mode:
                    text = (f"saturated at t = {t:.6g} s: input U = {requested:.6g} V "
                            f"is beyond U_max = {u_max:.6g} V and is clipped")
                else:
                    text = (f"saturated at t = {t:.6g} s: the servo asks for "
                            f"{requested:.6g} V beyond U_max = {u_max:.6g} V; tracking "
                            f"error |q_ref - q| = {error:.3g} {self.unit}")
                self._emit(out, text)
            else:
                self.pending_leave = (t, error)
        if self.pending_leave is not None and now - self.pending_leave[0] >= \
                self.leave_delay - 1e-12:
            self._emit(out, self._leave_message(*self.pending_leave))
            self.pending_leave = None
        return out

    def finish(self, now: float, monitor: SaturationMonitor) -> list[str]:
        """Messages at the end of the run: a pending leave, or still saturated."""
        out: list[str] = []
        if self.pending_leave is not None:
            self._emit(out, self._leave_message(*self.pending_leave))
            self.pending_leave = None
        if monitor.saturated:
            self._emit(out, f"still saturated at the end (t = {now:.6g} s); saturated "
                            f"for {monitor.saturation_time(now):.6g} s in total")
        return out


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
    now: float = 0.0
    # Instant [s] and armature current [A] of the last sample (for jerk()).
    sample_time: float = 0.0
    sample_current: float = 0.0

    # The governor hands back to the external reference when doing so changes the
    # voltage by at most this fraction of U_max (a bumpless transfer).
    HANDOVER_FRACTION = 0.01

    def __post_init__(self) -> None:
        self.grid = SampleGrid(self.t_start, self.control_period)
        self.stepper = ExactStepper(self.params, self.grid)
        self.gains = DriveGains.pole_placement(self.params, self.bandwidth)
        self.governor = Governor(
            GovernorDesign.for_drive(self.params, self.bandwidth, self.u_max), self.params)
        self.monitor = SaturationMonitor()
        self.x = [self.theta0, 0.0, 0.0]
        self.now = self.t_start
        self.sample_time = self.t_start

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

    def jerk(self, tau_rate: float) -> float:
        """Motor jerk dα/dt [rad/s³] at the present state, for a model that extrapolates
        the motion over the next communication step.

        α = (K_M i − Q − τ_load)/P, so dα/dt = (K_M di/dt − dτ_load/dt)/P. In voltage
        mode di/dt = (U − R i − K_a ω)/L with the voltage applied over the last step (a
        state: the jerk depends on no input but ``tau_rate``). In servo mode the voltage
        jumps at every sample, so di/dt is a sawtooth at the control rate and its value
        on either side of a sample is off the mean slope by half a tooth; the drive
        gives instead the mean of di/dt since its last sample,
        (i − i_sample)/(t − t_sample): over the control period that ends at a
        communication point on the grid, the slope of the acceleration without its
        ripple (lagging by Tc/2). Before the first sample: the instantaneous value with
        the holding voltage.
        """
        p = self.params
        elapsed = self.now - self.sample_time
        if self.mode == 1 and elapsed > 1e-9 * self.control_period:
            di_dt = (self.x[2] - self.sample_current) / elapsed
        else:
            di_dt = (self.u_applied - p.R * self.x[2] - p.K_a * self.x[1]) / p.L
        return (p.K_M * di_dt - tau_rate) / p.P

    def saturation_time(self) -> float:
        """Time [s] spent saturated so far."""
        return self.monitor.saturation_time(self.now)

    # -- servo law -----------------------------------------------------------------
    def control(self, t: float, ref: Reference, tau_load: float) -> float:
        """Drive voltage [V] at sample instant ``t`` (updates integrator and governor).

        The linear law on the external reference is applied whenever it asks for
        no more than ``U_max`` and the governor is idle; so a feasible reference is
        tracked exactly as by the plain linear drive.
        """
        p, g = self.params, self.gains
        q_r, qd_r, qdd_r, qddd_r = ref.at(t)
        theta_r, omega_r = q_r / p.k, qd_r / p.k
        alpha_r, jerk_r = qdd_r / p.k, qddd_r / p.k
        i_ff = (p.P * alpha_r + p.Q + tau_load) / p.K_M
        u_ff = p.R * i_ff + p.L * p.P * jerk_r / p.K_M + p.K_a * omega_r
        e_theta = theta_r - self.x[0]
        u = (u_ff + g.k_theta * e_theta + g.k_omega * (omega_r - self.x[1])
             + g.k_current * (i_ff - self.x[2]) + g.k_integral * self.integral)
        error = abs(q_r - p.k * self.x[0])
        if error > self.monitor.peak_error:
            self.monitor.peak_error = error
        feasible = -self.u_max <= u <= self.u_max
        governor = self.governor
        if not governor.active:
            if feasible:
                self.integral += e_theta * self.control_period
                if self.monitor.saturated:  # only a transition needs recording
                    self.monitor.update(t, False, error, u)
                return u
            governor.seed(self.x)
        load = p.Q + tau_load
        args = (theta_r, omega_r, alpha_r, jerk_r, load)
        u_gov, e_gov = self._track_virtual(governor.control(*args))
        if feasible and abs(u - u_gov) <= self.HANDOVER_FRACTION * self.u_max:
            governor.active = False
            self.integral += e_theta * self.control_period
            self.monitor.update(t, False, error, u)
            return u
        if not -self.u_max <= u_gov <= self.u_max:
            # The motor left the virtual motor (load change, integrator): restart it
            # from the motor's state, so the tracking error cannot build up.
            governor.seed(self.x)
            u_gov, e_gov = self._track_virtual(governor.control(*args))
        clipped = min(max(u_gov, -self.u_max), self.u_max)
        # Conditional integration: frozen while clipped in the direction of the error.
        if clipped == u_gov or (u_gov > self.u_max) != (e_gov > 0.0):
            self.integral += e_gov * self.control_period
        self.monitor.update(t, not feasible or clipped != u_gov, error, u)
        return clipped

    def _track_virtual(self, voltage: float) -> tuple[float, float]:
        """Servo law on the virtual motor's state; (voltage [V], angle error [rad]).

        The virtual motion's feedforward voltage is the virtual voltage itself.
        """
        g, xv, x = self.gains, self.governor.x, self.x
        e_theta = xv[0] - x[0]
        u = (voltage + g.k_theta * e_theta + g.k_omega * (xv[1] - x[1])
             + g.k_current * (xv[2] - x[2]) + g.k_integral * self.integral)
        return u, e_theta

    # -- stepping ---------------------------------------------------------------
    def advance(self, t: float, h: float, u_in: float, ref: Reference,
                tau_load: float, tau_rate: float = 0.0, tau_acc: float = 0.0) -> None:
        """Advance the state from ``t`` to ``t + h`` [s] with inputs held.

        Servo mode: the host's instants are first snapped to the sample grid
        (:meth:`SampleGrid.span`), so a host whose time drifts off the grid in the last
        digits samples and steps exactly as one that counts ticks; a reference given at
        the communication point (``ref.t0 == t``) is moved with it. Voltage mode has no
        samples: the hold is the host's ``h`` (whole periods within the grid's tolerance:
        exactly those), and its saturation bookkeeping runs on the host's clock.

        ``tau_rate`` [N·m/s] and ``tau_acc`` [N·m/s²] extrapolate the load from the
        (snapped) step start: τ(t + s) = τ_load + τ_rate·s + τ_acc·s²/2, in the motor's
        dynamics (first- and second-order hold, :meth:`ExactStepper.ramp`) and at every
        sample inside the step. Both 0: the load is held, exactly as without them.
        """
        load = self.params.Q + tau_load
        if self.mode == 0:
            periods = self.grid.periods(h)
            hold = self.grid.duration(periods) if periods else h
            self.u_applied = min(max(u_in, -self.u_max), self.u_max)
            self.monitor.update(t, self.u_applied != u_in, 0.0, u_in)
            if (tau_rate or tau_acc) and hold > 0.0:
                self.x = self.stepper.step_varying(self.x, self.u_applied, load, tau_rate,
                                                   tau_acc, hold)
            else:
                self.x = self.stepper.step(self.x, (self.u_applied, load), hold)
            self.now = t + h
            return
        start, t_end = self.grid.span(t, h)
        if ref.t0 == t:
            ref.t0 = start
        t = start
        # Tolerance for float time: instants closer than this are the same instant.
        eps = 1e-9 * self.control_period
        now = t
        varying = bool(tau_rate or tau_acc)
        tau_now, load_now, rate_now = tau_load, load, tau_rate
        # The loop runs ten times per 10-ms step: attributes are read into locals, the
        # hold's coefficients are unpacked once per distinct hold, and the products are
        # written out in the order of ExactStepper.step/step_varying (the same numbers).
        stepper, governor, monitor, q_load = self.stepper, self.governor, self.monitor, \
            self.params.Q
        t_start, period = self.t_start, self.control_period
        samples, u_applied, integral = self.samples_done, self.u_applied, self.integral
        x0, x1, x2 = self.x
        # control()'s linear law, inlined for the samples at which it is applied as is
        # (governor idle, voltage within U_max): the same operations in the same order.
        p, g, u_max = self.params, self.gains, self.u_max
        ref_q, ref_qd, ref_qdd, ref_qddd, ref_t0 = ref.q, ref.qd, ref.qdd, ref.qddd, ref.t0
        snap, crackle = ref.snap, ref.crackle
        higher = bool(snap or crackle)
        half_qdd, sixth_qddd, half_qddd = ref_qdd / 2.0, ref_qddd / 6.0, ref_qddd / 2.0
        snap_24, snap_6, snap_2 = snap / 24.0, snap / 6.0, snap / 2.0
        k, mass, k_m, q_static, r, k_a = p.k, p.P, p.K_M, p.Q, p.R, p.K_a
        l_p = p.L * p.P
        k_theta, k_omega, k_current, k_integral = \
            g.k_theta, g.k_omega, g.k_current, g.k_integral
        held = None  # the (Φ, Γ) in the locals below
        ramp_held = None  # the (Γ₁, Γ₂) in the locals below
        held_key = ramp_key = None  # their period_key
        kept_holds, kept_ramps = stepper.period_caches()
        limit = t_end - eps
        while now < limit:
            if varying:
                offset = now - start
                tau_now = tau_load + offset * (tau_rate + 0.5 * offset * tau_acc)
                load_now = q_load + tau_now
                rate_now = tau_rate + offset * tau_acc
            next_sample = t_start + samples * period
            if next_sample <= now + eps:
                u = None
                if not governor.active:
                    # Reference.at(now), inlined (its operations, its order).
                    tau = now - ref_t0
                    if higher:
                        q_r = ref_q + tau * (ref_qd + tau * (half_qdd + tau * (
                            sixth_qddd + tau * (snap_24 + tau * crackle / 120.0))))
                        qd_r = ref_qd + tau * (ref_qdd + tau * (half_qddd + tau * (
                            snap_6 + tau * crackle / 24.0)))
                        qdd_r = ref_qdd + tau * (ref_qddd + tau * (snap_2 + tau * crackle / 6.0))
                        qddd_r = ref_qddd + tau * (snap + tau * crackle / 2.0)
                    else:
                        q_r = ref_q + tau * (ref_qd + tau * (half_qdd + tau * ref_qddd / 6.0))
                        qd_r = ref_qd + tau * (ref_qdd + tau * ref_qddd / 2.0)
                        qdd_r = ref_qdd + tau * ref_qddd
                        qddd_r = ref_qddd
                    theta_r, omega_r = q_r / k, qd_r / k
                    i_ff = (mass * (qdd_r / k) + q_static + tau_now) / k_m
                    u_ff = r * i_ff + l_p * (qddd_r / k) / k_m + k_a * omega_r
                    e_theta = theta_r - x0
                    u = (u_ff + k_theta * e_theta + k_omega * (omega_r - x1)
                         + k_current * (i_ff - x2) + k_integral * integral)
                    error = abs(q_r - k * x0)
                    if error > monitor.peak_error:
                        monitor.peak_error = error
                    if -u_max <= u <= u_max:
                        integral += e_theta * period
                        if monitor.saturated:  # only a transition needs recording
                            monitor.update(now, False, error, u)
                    else:
                        u = None
                if u is None:  # the governor's samples: control() in full
                    self.x, self.integral = [x0, x1, x2], integral
                    u = self.control(now, ref, tau_now)
                    integral = self.integral
                u_applied = u
                samples += 1
                self.sample_time, self.sample_current = now, x2
                next_sample = t_start + samples * period
            until = min(next_sample, t_end)
            span = until - now
            if span > eps:
                # Whole periods repeat: while the rounded duration stays that of the
                # hold in the locals, ExactStepper would return that very hold (and it is
                # already its cache's most recent entry), so it is not asked again.
                # A new rounded duration: _recurring (the hit path of _kept).
                key = round(span, 15)
                if key != held_key:
                    hold, held_key = _recurring(stepper, kept_holds, key, span,
                                                stepper.matrices)
                    if hold is not held:
                        held = hold
                        (p00, p01, p02), (p10, p11, p12), (p20, p21, p22) = hold[0]
                        (g00, g01), (g10, g11), (g20, g21) = hold[1]
                if varying:
                    if key != ramp_key:
                        columns, ramp_key = _recurring(stepper, kept_ramps, key, span,
                                                       stepper.ramp)
                        if columns is not ramp_held:
                            ramp_held = columns
                            (r0, r1, r2), (s0, s1, s2) = columns
                    x0, x1, x2 = (
                        p00 * x0 + p01 * x1 + p02 * x2 + g00 * u_applied + g01 * load_now
                        + r0 * rate_now + s0 * tau_acc,
                        p10 * x0 + p11 * x1 + p12 * x2 + g10 * u_applied + g11 * load_now
                        + r1 * rate_now + s1 * tau_acc,
                        p20 * x0 + p21 * x1 + p22 * x2 + g20 * u_applied + g21 * load_now
                        + r2 * rate_now + s2 * tau_acc)
                else:
                    x0, x1, x2 = (
                        p00 * x0 + p01 * x1 + p02 * x2 + g00 * u_applied + g01 * load_now,
                        p10 * x0 + p11 * x1 + p12 * x2 + g10 * u_applied + g11 * load_now,
                        p20 * x0 + p21 * x1 + p22 * x2 + g20 * u_applied + g21 * load_now)
                if governor.active:
                    if varying:
                        governor.x = stepper.step_varying(
                            governor.x, governor.voltage, load_now, rate_now, tau_acc, span)
                    else:
                        governor.x = stepper.step(governor.x, (governor.voltage, load_now),
                                                  span)
            now = until
        self.x = [x0, x1, x2]
        self.samples_done, self.u_applied, self.integral = samples, u_applied, integral
        self.now = t_end
