"""Exact energy integrals of the joint motor over one zero-order hold.

The motor of :mod:`joint_motor_model`, state x = [θ, ω, i]:

    P * dω/dt = K_M * i - B * ω - l(s)  (l = Q + τ_load, the load torque at the shaft)
    L * di/dt = U - R * i - K_a * ω

Over a hold of ``h`` seconds the voltage ``U`` is constant and the load follows
l(s) = l0 + r·s + a·s²/2 (s in [0, h]). The current and the speed depend linearly on

    z0 = [ω0, i0, U, l0, r, a]      [rad/s, A, V, N·m, N·m/s, N·m/s²]

(not on θ), so every integral of a product of two of them over the hold is a quadratic
form z0ᵀ G z0 with a symmetric 6×6 matrix G that depends only on the motor and on ``h``.
:func:`energy_forms` computes the four that an energy balance needs:

    electrical   ∫₀ʰ U i(s) ds            [J]         energy drawn from the supply
    i²           ∫₀ʰ i(s)² ds             [A²·s]      times R: copper loss [J]
    i·ω          ∫₀ʰ i(s) ω(s) ds         [A·rad]     times K_a: back-EMF work, times
                                                      K_M: electromagnetic work [J]
    load work    ∫₀ʰ l(s) ω(s) ds         [J]         work done on the load
    ω²           ∫₀ʰ ω(s)² ds             [rad²/s]    times B: viscous friction loss
                                                      (computed only for B > 0)

:class:`EnergyForms` keeps each as its 21 upper-triangle coefficients c_jk (j <= k, in
the order of :data:`PAIRS`), off-diagonal ones already doubled, so that the integral is
Σ_{j<=k} c_jk z_j z_k; :meth:`EnergyForms.evaluate` returns the four at once and
:func:`quadratic4`, :func:`quadratic6` evaluate any one form.

In continuous time the integrals satisfy, exactly, the two balances that the drive
checks (multiply the current equation by i, the speed equation by ω, integrate):

    electrical:  ∫U i  = R ∫i² + K_a ∫iω + L (i(h)² − i0²)/2
    mechanical:  K_M ∫iω = P (ω(h)² − ω0²)/2 + ∫l ω + B ∫ω²

with i(h), ω(h) the end state of the hold (:func:`joint_motor_model.hold_matrices`,
:func:`joint_motor_model.load_columns`). Evaluated in double precision with
:meth:`EnergyForms.evaluate`, both close to within 6e-15 of the balance's largest term
(measured, tests/fmus/joint_motor/test_joint_motor_energy.py: random states at a drive's
sizes, holds of 1 ms to 0.2 s, six motors); most of that is the rounding of the evaluation
itself.

Method: G = ∫₀ʰ C(s)ᵀ M C(s) ds, where C(s) is the 6×6 map z0 -> z(s) = [ω(s), i(s), U,
l(s), r + a s, a] taken from the closed-form hold of duration ``s`` and M picks the
product, by composite Gauss–Legendre quadrature: 8 points per panel, panels of length
at most :data:`PANEL_BOUND` / rate with rate = R/L + sqrt(K_M K_a / (P L)), a bound of
the eigenvalues' moduli. The integrands are low-degree polynomials times exponentials
e^{μ s} with |μ| <= 2·rate, so on one panel |μ|·length <= 1 and the quadrature error,
(8!)⁴/(17 (16!)³) (|μ|·length)¹⁶ ≈ 2e-23 relative, is far below double rounding; what
remains is the rounding of the closed forms at the nodes and of the products.
Only the standard library is used: this module runs inside the FMU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import repeat
from operator import itemgetter, ne

# Inside the FMU these modules are top-level; imported from the repository they are
# modules of the fmus.joint_motor package.
try:
    from joint_motor_plant import MotorParameters, hold_matrices, load_columns
except ImportError:
    from .joint_motor_plant import MotorParameters, hold_matrices, load_columns

# 8-point Gauss–Legendre rule on [-1, 1]: the positive roots of P8 and their weights
# w = 2 / ((1 - x²) P8'(x)²), from Newton's iteration on the three-term recurrence in
# 60-digit decimal arithmetic, given here to 40 digits (Python reads them as the doubles
# nearest to them). They agree with the published tables (Abramowitz & Stegun, table
# 25.4, 15 digits); the tests check that each double is the one nearest to the root,
# resp. weight (Newton's iteration in decimals from it), compare them with
# numpy.polynomial.legendre.leggauss and integrate every monomial of degree <= 15.
_GAUSS_POSITIVE = (
    (0.1834346424956498049394761423601839806668, 0.3626837833783619829651504492771956121941),
    (0.5255324099163289858177390491892463490420, 0.3137066458778872873379622019866013132603),
    (0.7966664774136267395915539364758304368372, 0.2223810344533744705443559944262408844301),
    (0.9602898564975362316835608685694729904282, 0.1012285362903762591525313543099621901154),
)
GAUSS_NODES: tuple[float, ...] = (tuple(-x for x, _ in reversed(_GAUSS_POSITIVE))
                                  + tuple(x for x, _ in _GAUSS_POSITIVE))
"""Nodes of the 8-point Gauss–Legendre rule on [-1, 1], ascending."""
GAUSS_WEIGHTS: tuple[float, ...] = (tuple(w for _, w in reversed(_GAUSS_POSITIVE))
                                    + tuple(w for _, w in _GAUSS_POSITIVE))
"""Weights of :data:`GAUSS_NODES` (they sum to 2)."""

PANEL_BOUND = 0.5
"""Largest rate · panel length of the composite rule (rate as in :func:`panel_count`)."""

VARIABLES = ("omega", "i", "U", "l", "r", "a")
"""The components of z0 = [ω0 rad/s, i0 A, U V, l0 N·m, r N·m/s, a N·m/s²]."""

PAIRS: tuple[tuple[int, int], ...] = tuple((j, k) for j in range(6) for k in range(j, 6))
"""Index pairs (j, k), j <= k, of the 21 coefficients of a form, in their order."""

_INDEX = {pair: n for n, pair in enumerate(PAIRS)}
# Coefficients that are zero by construction: the electrical form is U times a linear
# form (pairs without U vanish); the load work is (l0, r, a) times a linear form (pairs
# among ω0, i0, U vanish).
_ELECTRICAL_PAIRS = tuple(p for p in PAIRS if 2 in p)
_LOAD_PAIRS = tuple(p for p in PAIRS if max(p) >= 3)
_BLOCK4 = tuple(p for p in PAIRS if max(p) <= 3)


def _picker(pairs: tuple[tuple[int, int], ...]) -> itemgetter:
    """The coefficients of ``pairs`` (at least two) of a form, as a tuple."""
    return itemgetter(*(_INDEX[pair] for pair in pairs))


# What EnergyForms checks and keeps of its forms (made once, not per hold).
_ELECTRICAL_ZEROS = _picker(tuple(p for p in PAIRS if p not in _ELECTRICAL_PAIRS))
_LOAD_ZEROS = _picker(tuple(p for p in PAIRS if p not in _LOAD_PAIRS))
_PICK_E4 = _picker(tuple(x for x in _ELECTRICAL_PAIRS if max(x) <= 3))
_PICK_BLOCK4 = _picker(_BLOCK4)
_PICK_P4 = _picker(tuple(x for x in _LOAD_PAIRS if max(x) <= 3))
_PICK_E6 = _picker(_ELECTRICAL_PAIRS)
_PICK_P6 = _picker(_LOAD_PAIRS)

Coefficients = tuple[float, ...]
"""The 21 coefficients of one quadratic form, in the order of :data:`PAIRS`."""

_ZEROS: Coefficients = (0.0,) * 21


@dataclass(frozen=True, slots=True)
class EnergyForms:
    """The energy integrals of one hold (four, and ω² with viscous friction) as
    quadratic forms of z0.

    Each attribute holds the 21 coefficients c_jk (j <= k, order of :data:`PAIRS`) of
    a form: the integral is Σ_{j<=k} c_jk z_j z_k with z = [ω0, i0, U, l0, r, a] in
    [rad/s, A, V, N·m, N·m/s, N·m/s²]. Made by :func:`energy_forms`; the constructor
    checks that the coefficients that vanish by construction (electrical: pairs
    without U; load work: pairs among ω0, i0, U) are zero, which :meth:`evaluate` skips.

    Attributes
    ----------
    h : float
        Hold duration [s].
    electrical : tuple of float
        ∫₀ʰ U i ds [J].
    current_squared : tuple of float
        ∫₀ʰ i² ds [A²·s] (times R: the copper loss [J]).
    current_speed : tuple of float
        ∫₀ʰ i ω ds [A·rad] (times K_a: back-EMF work, times K_M: electromagnetic work).
    load_work : tuple of float
        ∫₀ʰ l ω ds [J], the work done on the load (l = Q + τ_load).
    speed_squared : tuple of float
        ∫₀ʰ ω² ds [rad²/s] (times B: the viscous friction loss [J]); all zero for a
        motor without viscous friction, for which it is not computed.
    """

    h: float
    electrical: Coefficients
    current_squared: Coefficients
    current_speed: Coefficients
    load_work: Coefficients
    speed_squared: Coefficients = _ZEROS
    _fast4: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _fast6: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        forms = (self.electrical, self.current_squared, self.current_speed, self.load_work)
        if any(len(form) != 21 for form in (*forms, self.speed_squared)):
            raise ValueError("each form needs 21 coefficients")
        for form, vanishing in ((self.electrical, _ELECTRICAL_ZEROS),
                                (self.load_work, _LOAD_ZEROS)):
            if any(map(ne, vanishing(form), repeat(0.0))):
                raise ValueError("a coefficient that vanishes by construction is not zero")
        e, q, m, p = forms
        fast4 = _PICK_E4(e) + _PICK_BLOCK4(q) + _PICK_BLOCK4(m) + _PICK_P4(p)
        fast6 = _PICK_E6(e) + q + m + _PICK_P6(p)
        object.__setattr__(self, "_fast4", fast4)
        object.__setattr__(self, "_fast6", fast6)

    def evaluate(self, w: float, i: float, U: float, l: float,  # noqa: E741
                 r: float = 0.0, a: float = 0.0) -> tuple[float, float, float, float]:
        """The four integrals over the hold for one start state and input.

        Plain local arithmetic on the coefficients that are not zero by construction
        (Horner-like in the variables); a hold with ``r == a == 0`` (most of them) uses
        the leading 4×4 blocks only. Measured with timeit (CPython 3.11): 0.87 µs per
        call with r = a = 0, 1.9 µs with a load rate or acceleration.

        Parameters
        ----------
        w : float
            Speed at the start of the hold ω0 [rad/s].
        i : float
            Current at the start of the hold i0 [A].
        U : float
            Voltage held [V].
        l : float
            Load at the start of the hold, Q + τ_load [N·m].
        r : float, optional
            Load rate [N·m/s].
        a : float, optional
            Load second derivative [N·m/s²].

        Returns
        -------
        tuple of four float
            ∫U i [J], ∫i² [A²·s], ∫i ω [A·rad], ∫l ω [J].
        """
        if r == 0.0 and a == 0.0:
            (e0, e1, e2, e3,
             q00, q01, q02, q03, q11, q12, q13, q22, q23, q33,
             m00, m01, m02, m03, m11, m12, m13, m22, m23, m33,
             p0, p1, p2, p3) = self._fast4
            return (
                U * (e0 * w + e1 * i + e2 * U + e3 * l),
                w * (q00 * w + q01 * i + q02 * U + q03 * l) + i * (q11 * i + q12 * U + q13 * l)
                + U * (q22 * U + q23 * l) + q33 * l * l,
                w * (m00 * w + m01 * i + m02 * U + m03 * l) + i * (m11 * i + m12 * U + m13 * l)
                + U * (m22 * U + m23 * l) + m33 * l * l,
                l * (p0 * w + p1 * i + p2 * U + p3 * l),
            )
        (e0, e1, e2, e3, e4, e5,
         q00, q01, q02, q03, q04, q05, q11, q12, q13, q14, q15, q22, q23, q24, q25,
         q33, q34, q35, q44, q45, q55,
         m00, m01, m02, m03, m04, m05, m11, m12, m13, m14, m15, m22, m23, m24, m25,
         m33, m34, m35, m44, m45, m55,
         p03, p04, p05, p13, p14, p15, p23, p24, p25, p33, p34, p35, p44, p45, p55,
         ) = self._fast6
        return (
            U * (e0 * w + e1 * i + e2 * U + e3 * l + e4 * r + e5 * a),
            w * (q00 * w + q01 * i + q02 * U + q03 * l + q04 * r + q05 * a)
            + i * (q11 * i + q12 * U + q13 * l + q14 * r + q15 * a)
            + U * (q22 * U + q23 * l + q24 * r + q25 * a)
            + l * (q33 * l + q34 * r + q35 * a) + r * (q44 * r + q45 * a) + q55 * a * a,
            w * (m00 * w + m01 * i + m02 * U + m03 * l + m04 * r + m05 * a)
            + i * (m11 * i + m12 * U + m13 * l + m14 * r + m15 * a)
            + U * (m22 * U + m23 * l + m24 * r + m25 * a)
            + l * (m33 * l + m34 * r + m35 * a) + r * (m44 * r + m45 * a) + m55 * a * a,
            w * (p03 * l + p04 * r + p05 * a) + i * (p13 * l + p14 * r + p15 * a)
            + U * (p23 * l + p24 * r + p25 * a)
            + l * (p33 * l + p34 * r + p35 * a) + r * (p44 * r + p45 * a) + p55 * a * a,
        )

    def speed_integral(self, w: float, i: float, U: float, l: float,  # noqa: E741
                       r: float = 0.0, a: float = 0.0) -> float:
        """∫₀ʰ ω² ds [rad²/s] for one start state and input (arguments as
        :meth:`evaluate`): times B, the viscous friction loss of the hold."""
        return quadratic6(self.speed_squared, w, i, U, l, r, a)


def quadratic4(c: Coefficients, w: float, i: float, U: float,
               l: float) -> float:  # noqa: E741
    """One form for a hold with r = a = 0: Σ c_jk z_j z_k over the leading 4×4 block.

    Measured with timeit (CPython 3.11): 0.35 µs per call.

    Parameters
    ----------
    c : tuple of float
        The 21 coefficients of a form (:class:`EnergyForms`); only the 10 of the pairs
        among ω0, i0, U, l0 are used.
    w, i, U, l : float
        ω0 [rad/s], i0 [A], U [V], l0 [N·m].

    Returns
    -------
    float
        The integral, in the form's unit.
    """
    return (w * (c[0] * w + c[1] * i + c[2] * U + c[3] * l)
            + i * (c[6] * i + c[7] * U + c[8] * l)
            + U * (c[11] * U + c[12] * l) + c[15] * l * l)


def quadratic6(c: Coefficients, w: float, i: float, U: float,
               l: float, r: float, a: float) -> float:  # noqa: E741
    """One form: Σ_{j<=k} c_jk z_j z_k with all 21 coefficients.

    Measured with timeit (CPython 3.11): 0.71 µs per call.

    Parameters
    ----------
    c : tuple of float
        The 21 coefficients of a form (:class:`EnergyForms`).
    w, i, U, l, r, a : float
        ω0 [rad/s], i0 [A], U [V], l0 [N·m], r [N·m/s], a [N·m/s²].

    Returns
    -------
    float
        The integral, in the form's unit.
    """
    return (w * (c[0] * w + c[1] * i + c[2] * U + c[3] * l + c[4] * r + c[5] * a)
            + i * (c[6] * i + c[7] * U + c[8] * l + c[9] * r + c[10] * a)
            + U * (c[11] * U + c[12] * l + c[13] * r + c[14] * a)
            + l * (c[15] * l + c[16] * r + c[17] * a)
            + r * (c[18] * r + c[19] * a) + c[20] * a * a)


def node_terms(g: float, wr: tuple[float, ...], ir: tuple[float, ...],
           lr: tuple[float, ...]) -> tuple[float, ...]:
    """The terms one quadrature node adds to the coefficients of the electrical, i², i·ω
    and load-work forms (84, each form's 21 in the order of :data:`PAIRS`).

    With gi = g·ir, for the pair (j, k): U·i: ir_2·g for (2, 2), gi_k for (2, k), gi_j
    for (j, 2), else 0; i²: gi_j·ir_j on the diagonal, 2·gi_j·ir_k off it; i·ω:
    gi_j·wr_j, resp. gi_j·wr_k + gi_k·wr_j; l·ω: g·lr_j·wr_j, resp.
    g·(lr_j·wr_k + lr_k·wr_j). Written out term by term (a loop over the pairs costs
    three times as much; :func:`energy_forms` evaluates this 8 times per panel).

    Parameters
    ----------
    g : float
        Quadrature weight times the half panel length [s].
    wr, ir, lr : tuple of six float
        The rows ω(s), i(s) and l(s) of C(s) at the node (per component of z0).

    Returns
    -------
    tuple of 84 float
    """
    w0, w1, w2, w3, w4, w5 = wr
    i0, i1, i2, i3, i4, i5 = ir
    l0, l1, l2, l3, l4, l5 = lr
    g0, g1, g2, g3, g4, g5 = g * i0, g * i1, g * i2, g * i3, g * i4, g * i5
    return (
        # U·i
        0.0, 0.0, g0, 0.0, 0.0, 0.0, 0.0, g1, 0.0, 0.0, 0.0, i2 * g, g3, g4, g5, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0,
        # i²
        g0 * i0, 2.0 * g0 * i1, 2.0 * g0 * i2, 2.0 * g0 * i3, 2.0 * g0 * i4, 2.0 * g0 * i5,
        g1 * i1, 2.0 * g1 * i2, 2.0 * g1 * i3, 2.0 * g1 * i4, 2.0 * g1 * i5, g2 * i2,
        2.0 * g2 * i3, 2.0 * g2 * i4, 2.0 * g2 * i5, g3 * i3, 2.0 * g3 * i4, 2.0 * g3 * i5,
        g4 * i4, 2.0 * g4 * i5, g5 * i5,
        # i·ω
        g0 * w0, g0 * w1 + g1 * w0, g0 * w2 + g2 * w0, g0 * w3 + g3 * w0, g0 * w4 + g4 * w0,
        g0 * w5 + g5 * w0, g1 * w1, g1 * w2 + g2 * w1, g1 * w3 + g3 * w1, g1 * w4 + g4 * w1,
        g1 * w5 + g5 * w1, g2 * w2, g2 * w3 + g3 * w2, g2 * w4 + g4 * w2, g2 * w5 + g5 * w2,
        g3 * w3, g3 * w4 + g4 * w3, g3 * w5 + g5 * w3, g4 * w4, g4 * w5 + g5 * w4, g5 * w5,
        # l·ω
        g * l0 * w0, g * (l0 * w1 + l1 * w0), g * (l0 * w2 + l2 * w0), g * (l0 * w3 + l3 * w0),
        g * (l0 * w4 + l4 * w0), g * (l0 * w5 + l5 * w0), g * l1 * w1, g * (l1 * w2 + l2 * w1),
        g * (l1 * w3 + l3 * w1), g * (l1 * w4 + l4 * w1), g * (l1 * w5 + l5 * w1), g * l2 * w2,
        g * (l2 * w3 + l3 * w2), g * (l2 * w4 + l4 * w2), g * (l2 * w5 + l5 * w2), g * l3 * w3,
        g * (l3 * w4 + l4 * w3), g * (l3 * w5 + l5 * w3), g * l4 * w4, g * (l4 * w5 + l5 * w4),
        g * l5 * w5,
    )


def speed_terms(g: float, wr: tuple[float, ...]) -> tuple[float, ...]:
    """The terms one quadrature node adds to the 21 coefficients of the ω² form (as
    :func:`node_terms`): g·wr_j·wr_j on the diagonal, 2·g·wr_j·wr_k off it."""
    w0, w1, w2, w3, w4, w5 = wr
    return (
        g * w0 * w0, 2.0 * g * w0 * w1, 2.0 * g * w0 * w2, 2.0 * g * w0 * w3, 2.0 * g * w0 * w4,
        2.0 * g * w0 * w5, g * w1 * w1, 2.0 * g * w1 * w2, 2.0 * g * w1 * w3, 2.0 * g * w1 * w4,
        2.0 * g * w1 * w5, g * w2 * w2, 2.0 * g * w2 * w3, 2.0 * g * w2 * w4, 2.0 * g * w2 * w5,
        g * w3 * w3, 2.0 * g * w3 * w4, 2.0 * g * w3 * w5, g * w4 * w4, 2.0 * g * w4 * w5,
        g * w5 * w5,
    )


def panel_count(params: MotorParameters, h: float) -> int:
    """Panels of the composite rule for a hold of ``h`` s: the fewest with
    rate · length <= :data:`PANEL_BOUND`, rate = R/L + B/P + sqrt(K_M K_a / (P L)) [1/s]
    (at least one), a bound of the eigenvalues' moduli."""
    rate = (params.R / params.L + params.B / params.P
            + math.sqrt(params.K_M * params.K_a / (params.P * params.L)))
    return max(1, math.ceil(rate * h / PANEL_BOUND))


def energy_forms(params: MotorParameters, h: float) -> EnergyForms:
    """The energy integrals of a hold of ``h`` s (four; five with viscous friction) as
    quadratic forms of z0.

    Composite 8-point Gauss–Legendre quadrature of C(s)ᵀ M C(s) over [0, h]
    (:func:`panel_count` panels), with the rows ω(s), i(s) of C(s) from the closed
    forms :func:`joint_motor_model.hold_matrices` and :func:`joint_motor_model.load_columns`
    at each node, and l(s) = l0 + r s + a s²/2; every coefficient is summed with
    ``math.fsum``. Measured (tests/fmus/joint_motor/test_joint_motor_energy.py, six motors, holds of
    1 µs to 1 s): every coefficient within 8.3e-16 of its Cauchy–Schwarz bound against
    a 40-digit decimal reference (so tiny coefficients are as accurate as large ones);
    within 4.4e-16, relative, of closed forms (locked rotor; R = K_a = 0 in exact
    rationals); within 1.6e-15 of the largest term at a drive's state sizes against
    scipy's Van Loan exponential (2e-14 for a 1-s hold: scipy's error). Cost (timeit,
    CPython 3.11): 0.12 ms per panel (8 nodes; with the terms written out in
    :func:`node_terms`, 1.4 times faster than a loop over the pairs, measured side by
    side), i.e. 0.12 ms for a hold of up
    to 38 ms of the arm2 rotation joint (rate 13/s), 0.24 ms for 10 ms of the screw
    joint (rate 79/s), most of it the closed-form holds at the nodes; a caller keeps
    the forms per hold duration, like the hold matrices.

    Parameters
    ----------
    params : MotorParameters
        The motor (``Q``, ``k`` do not enter: the load is l = Q + τ_load).
    h : float
        Hold duration [s], >= 0; ``h = 0`` gives forms that are all zero.

    Returns
    -------
    EnergyForms
    """
    if not h >= 0.0 or math.isinf(h):
        raise ValueError(f"hold duration must be finite and >= 0, not {h!r}")
    if h == 0.0:
        return EnergyForms(0.0, _ZEROS, _ZEROS, _ZEROS, _ZEROS)
    panels = panel_count(params, h)
    length = h / panels
    half = 0.5 * length
    viscous = params.B != 0.0
    rows: list[tuple[float, ...]] = []  # per node: the terms of every coefficient
    # Rows of C(s): ω(s) = wr·z0, i(s) = ir·z0, U = e_U·z0, l(s) = lr·z0.
    for panel in range(panels):
        middle = (panel + 0.5) * length
        for x, weight in zip(GAUSS_NODES, GAUSS_WEIGHTS):
            s = middle + half * x
            g = half * weight
            phi, gamma = hold_matrices(params, s)
            ramp, parabola = load_columns(params, s)
            wr = (phi[1][1], phi[1][2], gamma[1][0], gamma[1][1], ramp[1], parabola[1])
            ir = (phi[2][1], phi[2][2], gamma[2][0], gamma[2][1], ramp[2], parabola[2])
            lr = (0.0, 0.0, 0.0, 1.0, s, 0.5 * s * s)
            terms = node_terms(g, wr, ir, lr)
            rows.append(terms + speed_terms(g, wr) if viscous else terms)
    sums = tuple(map(math.fsum, zip(*rows)))
    return EnergyForms(h, sums[:21], sums[21:42], sums[42:63], sums[63:84],
                       sums[84:] if viscous else _ZEROS)
