"""Energy integrals of one hold of the joint motor (fmus/joint_motor/joint_motor_energy.py).

The module integrates products of the closed-form hold by Gauss–Legendre quadrature;
every reference here is computed another way:

* scipy: Van Loan's exponential of [[-Aᵀ, M], [0, A]] for the 6-state z = [ω, i, U, l,
  r, a] (composed by doubling for long holds), compared term by term at state sizes of
  a working drive;
* a 40-digit decimal reference: the Taylor series of e^{As} integrated term by term,
  composed by doubling, compared coefficient by coefficient against the Cauchy–Schwarz
  bound of each coefficient (scale-free, so tiny coefficients count as much as big
  ones);
* closed forms: a locked rotor (exponentials), R = K_a = 0 (polynomials, exact
  rationals);
* the two energy balances, the composition of two holds, the Gauss rule itself, and the
  fast evaluators against a plain matrix product.
"""

from __future__ import annotations

import math
from decimal import Decimal, localcontext
from fractions import Fraction

import numpy as np
import pytest
from scipy.linalg import expm as scipy_expm

from fmus.joint_motor.joint_motor_energy import (
    GAUSS_NODES,
    GAUSS_WEIGHTS,
    PAIRS,
    EnergyForms,
    energy_forms,
    panel_count,
    quadratic4,
    quadratic6,
)
from fmus.joint_motor.joint_motor_plant import MotorParameters, hold_matrices, load_columns


def motor(P: float, K_M: float, K_a: float, R: float, L: float) -> MotorParameters:
    return MotorParameters(P=P, Q=0.0, K_M=K_M, K_a=K_a, R=R, L=L, k=1.0)


MOTORS = {
    # arm2 rotation joint: real eigenvalues (-1.0 and -9.0 1/s)
    "rotation": motor(1.105, 1.0, 1.0, 1.0, 0.1),
    # screw (stretch) joint: complex eigenvalues, |λ| = 69 1/s
    "screw": motor(0.00053125, 0.5, 0.5, 1.0, 0.1),
    # no back-EMF: a zero eigenvalue
    "no_emf": motor(1.0, 1.0, 0.0, 1.0, 0.1),
    # no resistance: imaginary eigenvalues
    "no_resistance": motor(0.2, 0.5, 0.5, 0.0, 0.01),
    # stiff: complex eigenvalues, |λ| = 1000 1/s
    "stiff": motor(2e-3, 1.0, 2.0, 0.5, 1e-3),
    # a double eigenvalue (-1 1/s)
    "repeated": motor(1.0, 1.0, 1.0, 2.0, 1.0),
}
SHORT_HOLDS = (1e-6, 1e-4, 1e-3, 1e-2, 0.05)
LONG_HOLD = 1.0
# State sizes of a working drive: ω0 [rad/s], i0 [A], U [V], l0 [N·m], r [N·m/s],
# a [N·m/s²].
SIZES = np.array([100.0, 10.0, 50.0, 5.0, 500.0, 5e4])
# The pairs (u, v) of components of z(s) whose product each form integrates.
PRODUCTS = {"electrical": (2, 1), "current_squared": (1, 1), "current_speed": (1, 0),
            "load_work": (3, 0)}


def forms_of(f: EnergyForms) -> dict[str, tuple[float, ...]]:
    return {name: getattr(f, name) for name in PRODUCTS}


def matrix(c: tuple[float, ...]) -> np.ndarray:
    """The symmetric G of 21 upper-triangle coefficients (off-diagonal ones doubled)."""
    g = np.zeros((6, 6))
    for n, (j, k) in enumerate(PAIRS):
        g[j, k] = g[k, j] = c[n] if j == k else c[n] / 2.0
    return g


def augmented(p: MotorParameters) -> np.ndarray:
    """dz/ds = A z for z = [ω, i, U, l, r, a], from the motor equations."""
    a = np.zeros((6, 6))
    a[0, 1], a[0, 3] = p.K_M / p.P, -1.0 / p.P
    a[1, 0], a[1, 1], a[1, 2] = -p.K_a / p.L, -p.R / p.L, 1.0 / p.L
    a[3, 4] = a[4, 5] = 1.0
    return a


def weight(u: int, v: int) -> np.ndarray:
    m = np.zeros((6, 6))
    m[u, v] += 0.5
    m[v, u] += 0.5
    return m


def van_loan(p: MotorParameters, h: float, u: int, v: int) -> np.ndarray:
    """∫₀ʰ e^{Aᵀs} M e^{As} ds = F22ᵀ F12 of exp([[-Aᵀ, M], [0, A]] h), with holds over
    1 ms composed by doubling: G(2τ) = G(τ) + E(τ)ᵀ G(τ) E(τ) (one exponential over a
    long hold loses digits to e^{-Aᵀh}: 1.3e-12 for the rotation joint over 1 s)."""
    a = augmented(p)
    doublings = max(0, math.ceil(math.log2(h / 1e-3)))
    tau = h / 2**doublings
    e = scipy_expm(np.block([[-a.T, weight(u, v)], [np.zeros((6, 6)), a]]) * tau)
    g, step = e[6:, 6:].T @ e[:6, 6:], e[6:, 6:]
    for _ in range(doublings):
        g = g + step.T @ g @ step
        step = step @ step
    return g


def scaled_error(c: tuple[float, ...], reference: np.ndarray) -> float:
    """Largest error of a term g_jk z_j z_k at the drive's state sizes, relative to the
    largest term."""
    scale = np.outer(SIZES, SIZES)
    return float(np.max(np.abs(matrix(c) - reference) * scale)
                 / np.max(np.abs(reference) * scale))


@pytest.mark.parametrize("name", MOTORS)
def test_forms_match_scipy_for_short_holds(name: str) -> None:
    # Measured: at most 1.6e-15 (no_resistance, 1 ms), 4.6e-16 (repeated) at least.
    p = MOTORS[name]
    worst = 0.0
    for h in SHORT_HOLDS:
        f = forms_of(energy_forms(p, h))
        for form, (u, v) in PRODUCTS.items():
            worst = max(worst, scaled_error(f[form], van_loan(p, h, u, v)))
    assert worst <= 4.6e-15


# Measured over 1 s (the largest term's error; that is scipy's: against the decimal
# reference below the forms are within 8e-16 of every coefficient's bound).
LONG_HOLD_MEASURED = {"rotation": 2.0e-14, "screw": 1.3e-15, "no_emf": 8.4e-16,
                      "no_resistance": 2.0e-15, "repeated": 4.1e-15}


@pytest.mark.parametrize("name", LONG_HOLD_MEASURED)
def test_forms_match_scipy_for_a_long_hold(name: str) -> None:
    p = MOTORS[name]
    f = forms_of(energy_forms(p, LONG_HOLD))
    worst = max(scaled_error(f[form], van_loan(p, LONG_HOLD, u, v))
                for form, (u, v) in PRODUCTS.items())
    assert worst <= 10 * LONG_HOLD_MEASURED[name]


# --- 40-digit decimal reference ---------------------------------------------------------

DIGITS = 40


def decimal_grams(p: MotorParameters, h: float,
                  products: list[tuple[int, int]]) -> list[list[list[Decimal]]]:
    """∫₀ʰ z_u(s) z_v(s) ds as 6×6 symmetric matrices in z0, one per (u, v), in 40-digit
    decimals: z(s) = e^{As} z0 by its Taylor series on a base hold τ with rate·τ <= 1/4,
    each product of two series integrated term by term, then doubled back with
    G(2τ) = G(τ) + E(τ)ᵀ G(τ) E(τ)."""
    rate = p.R / p.L + math.sqrt(p.K_M * p.K_a / (p.P * p.L)) + 1.0
    doublings = max(0, math.ceil(math.log2(rate * h / 0.25)))
    with localcontext() as ctx:
        ctx.prec = DIGITS
        zero, one = Decimal(0), Decimal(1)
        a = [[zero] * 6 for _ in range(6)]
        a[0][1], a[0][3] = Decimal(p.K_M) / Decimal(p.P), -one / Decimal(p.P)
        a[1][0], a[1][1] = -Decimal(p.K_a) / Decimal(p.L), -Decimal(p.R) / Decimal(p.L)
        a[1][2] = one / Decimal(p.L)
        a[3][4] = a[4][5] = one
        tau = Decimal(h) / 2**doublings
        # terms[n] = (A τ)^n / n!: z(σ τ) = Σ terms[n] σ^n z0 for σ in [0, 1].
        terms = [[[one if j == k else zero for k in range(6)] for j in range(6)]]
        while True:
            last, n = terms[-1], len(terms)
            nxt = [[sum((last[j][m] * a[m][k] for m in range(6)), zero) * tau / n
                    for k in range(6)] for j in range(6)]
            terms.append(nxt)
            if n > 4 and max(abs(x) for row in nxt for x in row) < Decimal("1e-45"):
                break
        exp = [[sum((t[j][k] for t in terms), zero) for k in range(6)] for j in range(6)]
        grams = []
        for u, v in products:
            g = [[zero] * 6 for _ in range(6)]
            for m, tm in enumerate(terms):
                # Σ_n terms[n][v] / (m + n + 1): ∫₀¹ σ^(m+n) dσ
                inner = [sum((tn[v][k] / (m + n + 1) for n, tn in enumerate(terms)), zero)
                         for k in range(6)]
                for j in range(6):
                    if tm[u][j]:
                        for k in range(6):
                            x = tm[u][j] * inner[k] * tau / 2
                            g[j][k] += x
                            g[k][j] += x
            grams.append(g)
        step = exp
        for _ in range(doublings):
            for n, g in enumerate(grams):
                ge = [[sum((g[j][m] * step[m][k] for m in range(6)), zero) for k in range(6)]
                      for j in range(6)]
                grams[n] = [[g[j][k] + sum((step[m][j] * ge[m][k] for m in range(6)), zero)
                             for k in range(6)] for j in range(6)]
            step = [[sum((step[j][m] * step[m][k] for m in range(6)), zero) for k in range(6)]
                    for j in range(6)]
        return grams


def bound_errors(p: MotorParameters, h: float) -> dict[str, float]:
    """Per form, the largest |c_jk - exact| / bound_jk, with bound_jk the Cauchy–Schwarz
    bound of the coefficient (∫|z_u,j z_v,k| <= sqrt(∫z_u,j² ∫z_v,k²), symmetrised), so
    that every coefficient counts whatever its size; also that a coefficient that is
    zero exactly is zero."""
    grams = decimal_grams(p, h, list(PRODUCTS.values()) + [(0, 0), (1, 1), (2, 2), (3, 3)])
    exact = dict(zip(PRODUCTS, grams))
    square = dict(zip((0, 1, 2, 3), grams[4:]))
    errors = {}
    for form, c in forms_of(energy_forms(p, h)).items():
        u, v = PRODUCTS[form]
        worst = 0.0
        for n, (j, k) in enumerate(PAIRS):
            value = exact[form][j][k] * (1 if j == k else 2)
            bound = (abs(square[u][j][j] * square[v][k][k]).sqrt()
                     + abs(square[u][k][k] * square[v][j][j]).sqrt())
            if bound == 0:
                assert c[n] == 0.0 and value == 0, (form, j, k)
                continue
            worst = max(worst, float(abs(Decimal(c[n]) - value) / bound))
        errors[form] = worst
    return errors


@pytest.mark.parametrize("name", MOTORS)
def test_every_coefficient_matches_the_decimal_reference(name: str) -> None:
    # Measured: at most 8.3e-16 (stiff) of its Cauchy–Schwarz bound, every coefficient
    # of every form, holds of 1 µs to 50 ms and 1 s (stiff: 50 ms at most); 3.7e-16
    # at least (no_emf).
    p = MOTORS[name]
    holds = SHORT_HOLDS + ((LONG_HOLD,) if name != "stiff" else ())
    worst = max(max(bound_errors(p, h).values()) for h in holds)
    assert worst <= 3.7e-15


def test_decimal_reference_is_exact_on_a_closed_form() -> None:
    """The reference itself: ∫i² of a locked rotor (see below) to 30 digits."""
    p = motor(1e30, 1.0, 1.0, 2.0, 0.5)
    h = 0.3
    (g,) = decimal_grams(p, h, [(1, 1)])
    with localcontext() as ctx:
        ctx.prec = DIGITS
        c = Decimal(p.R) / Decimal(p.L)
        exact = (1 - (-2 * c * Decimal(h)).exp()) / (2 * c)   # ∫ e^{-2cs} ds
        assert abs(g[1][1] - exact) <= Decimal("1e-30") * exact


# --- closed forms ----------------------------------------------------------------------

@pytest.mark.parametrize("h", [1e-6, 1e-3, 0.02, 0.3, 1.0])
def test_locked_rotor_in_closed_form(h: float) -> None:
    # P = 1e30: ω stays ω0 (to 1e-30), so with e = exp(-c s), c = R/L,
    # i(s) = i0 e + (U - K_a ω0)/R (1 - e) and l(s) ω(s) = (l0 + r s + a s²/2) ω0.
    # The integrals of e, e², 1 - e, (1 - e)², e (1 - e) in 40-digit decimals.
    # Measured: every coefficient within 2.2e-16 of its closed form, relative (4.4e-16
    # for h = 0.3 s).
    p = motor(1e30, 0.8, 0.6, 2.0, 0.5)
    with localcontext() as ctx:
        ctx.prec = DIGITS
        c, hh = Decimal(p.R) / Decimal(p.L), Decimal(h)
        e1, e2 = (-c * hh).exp(), (-2 * c * hh).exp()
        m1 = float((1 - e1) / c)                       # ∫ e
        m2 = float((1 - e2) / (2 * c))                 # ∫ e²
        n1 = float(hh - (1 - e1) / c)                  # ∫ (1 - e)
        n2 = float(hh - 2 * (1 - e1) / c + (1 - e2) / (2 * c))   # ∫ (1 - e)²
        cross = float((1 - e1) ** 2 / (2 * c))         # ∫ e (1 - e)
    k_a, r_ = p.K_a, p.R
    f = energy_forms(p, h)
    g = {pair: n for n, pair in enumerate(PAIRS)}
    w, i, u, l_, r, a = range(6)
    expected = {
        ("current_squared", (i, i)): m2,
        ("current_squared", (i, u)): 2 * cross / r_,
        ("current_squared", (u, u)): n2 / r_**2,
        ("current_squared", (w, w)): n2 * (k_a / r_) ** 2,
        ("current_squared", (w, i)): -2 * cross * k_a / r_,
        ("current_squared", (w, u)): -2 * n2 * k_a / r_**2,
        ("electrical", (i, u)): m1,
        ("electrical", (u, u)): n1 / r_,
        ("electrical", (w, u)): -n1 * k_a / r_,
        ("current_speed", (w, w)): -n1 * k_a / r_,
        ("current_speed", (w, i)): m1,
        ("current_speed", (w, u)): n1 / r_,
        ("load_work", (w, l_)): h,
        ("load_work", (w, r)): h * h / 2,
        ("load_work", (w, a)): h**3 / 6,
    }
    worst = max(abs(getattr(f, form)[g[pair]] / value - 1)
                for (form, pair), value in expected.items())
    assert worst <= 2.2e-15


def polynomial_rows(p: MotorParameters) -> tuple[list[list[Fraction]], list[list[Fraction]]]:
    """R = K_a = 0: ω(s), i(s) per component of z0 as exact polynomials in s (lists of
    coefficients, lowest first): i = i0 + U s/L, ω = ω0 + K_M/P (i0 s + U s²/2L)
    - (l0 s + r s²/2 + a s³/6)/P."""
    k_m, inv_p, inv_l = Fraction(p.K_M), 1 / Fraction(p.P), 1 / Fraction(p.L)
    omega = [[Fraction(1)], [0, k_m * inv_p], [0, 0, k_m * inv_p * inv_l / 2],
             [0, -inv_p], [0, 0, -inv_p / 2], [0, 0, 0, -inv_p / 6]]
    current = [[0], [Fraction(1)], [0, inv_l], [0], [0], [0]]
    return omega, current


def poly_product_integral(x: list[Fraction], y: list[Fraction], h: Fraction) -> Fraction:
    return sum((xm * yn * h ** (m + n + 1) / (m + n + 1)
                for m, xm in enumerate(x) for n, yn in enumerate(y)), Fraction(0))


@pytest.mark.parametrize("h", [1e-6, 1e-3, 0.05, 1.0, 7.0])
def test_polynomial_case_in_exact_rationals(h: float) -> None:
    # R = K_a = 0 (rate 0: one panel) makes every integrand a polynomial of degree <= 6,
    # which the rule integrates exactly; the forms are exact rationals here.
    # Measured: every coefficient within 1.0e-16 to 2.2e-16 (depending on h) of the
    # exact rational, relative.
    p = motor(0.25, 0.7, 0.0, 0.0, 0.5)
    omega, current = polynomial_rows(p)
    voltage = [[0], [0], [Fraction(1)], [0], [0], [0]]
    load = [[0], [0], [0], [Fraction(1)], [0, Fraction(1)], [0, 0, Fraction(1, 2)]]
    rows = {0: omega, 1: current, 2: voltage, 3: load}
    hh = Fraction(h)
    worst = 0.0
    for form, c in forms_of(energy_forms(p, h)).items():
        u, v = PRODUCTS[form]
        for n, (j, k) in enumerate(PAIRS):
            value = poly_product_integral(rows[u][j], rows[v][k], hh)
            if j != k:
                value += poly_product_integral(rows[u][k], rows[v][j], hh)
            if value == 0:
                assert c[n] == 0.0, (form, j, k)
            else:
                worst = max(worst, abs(float((Fraction(c[n]) - value) / value)))
    assert worst <= 1.0e-15


# --- balances, composition -------------------------------------------------------------

def end_rows(p: MotorParameters, h: float) -> tuple[list[float], list[float]]:
    """ω(h), i(h) as rows in z0, from the closed-form hold."""
    phi, gamma = hold_matrices(p, h)
    ramp, parabola = load_columns(p, h)
    return ([phi[1][1], phi[1][2], gamma[1][0], gamma[1][1], ramp[1], parabola[1]],
            [phi[2][1], phi[2][2], gamma[2][0], gamma[2][1], ramp[2], parabola[2]])


# Measured residuals (electrical, mechanical) of the balances, relative to the largest
# term; mostly the rounding of the evaluation (terms of the forms cancel).
BALANCE_MEASURED = {"rotation": (5.6e-16, 1.9e-15), "screw": (2.9e-15, 3.1e-15),
                    "no_emf": (5.4e-16, 4.9e-16), "no_resistance": (5.8e-15, 1.9e-15),
                    "stiff": (2.1e-15, 2.7e-15), "repeated": (7.5e-16, 2.0e-15)}


@pytest.mark.parametrize("name", BALANCE_MEASURED)
def test_energy_balances_close(name: str) -> None:
    # ∫U i = R ∫i² + K_a ∫iω + L (i(h)² - i0²)/2 and K_M ∫iω = P (ω(h)² - ω0²)/2 + ∫lω,
    # for random states and holds of 1 ms to 0.2 s; residual relative to the balance's
    # largest term.
    p = MOTORS[name]
    rng = np.random.default_rng(7)
    worst_electrical = worst_mechanical = 0.0
    for h in (1e-3, 1e-2, 0.05, 0.2):
        f = energy_forms(p, h)
        w_row, i_row = end_rows(p, h)
        for _ in range(20):
            z = SIZES * rng.uniform(-1.0, 1.0, 6)
            if rng.uniform() < 0.5:
                z[4:] = 0.0
            electrical, squared, speed, load = f.evaluate(*z)
            w_end, i_end = float(np.dot(w_row, z)), float(np.dot(i_row, z))
            terms = [electrical, -p.R * squared, -p.K_a * speed,
                     -p.L * i_end**2 / 2, p.L * z[1] ** 2 / 2]
            worst_electrical = max(worst_electrical,
                                   abs(math.fsum(terms)) / max(map(abs, terms)))
            terms = [p.K_M * speed, -p.P * w_end**2 / 2, p.P * z[0] ** 2 / 2, -load]
            worst_mechanical = max(worst_mechanical,
                                   abs(math.fsum(terms)) / max(map(abs, terms)))
    electrical, mechanical = BALANCE_MEASURED[name]
    assert worst_electrical <= 10 * electrical
    assert worst_mechanical <= 10 * mechanical


@pytest.mark.parametrize("name", ["rotation", "screw", "stiff"])
def test_two_holds_compose(name: str) -> None:
    # ∫₀^{h1+h2} = ∫₀^{h1} + ∫₀^{h2} at the state after h1: G(h1 + h2) = G(h1)
    # + C(h1)ᵀ G(h2) C(h1), C(h1) the map z0 -> z(h1) (panels differ on both sides).
    # Measured: 2.0e-16 (rotation) to 3.9e-16 (screw) of the largest term.
    p = MOTORS[name]
    h1, h2 = 0.0037, 0.0061
    w_row, i_row = end_rows(p, h1)
    c = np.eye(6)
    c[0], c[1] = w_row, i_row
    c[3] = [0, 0, 0, 1, h1, h1 * h1 / 2]
    c[4] = [0, 0, 0, 0, 1, h1]
    whole, first, second = (forms_of(energy_forms(p, h)) for h in (h1 + h2, h1, h2))
    worst = max(scaled_error(whole[form],
                             matrix(first[form]) + c.T @ matrix(second[form]) @ c)
                for form in PRODUCTS)
    assert worst <= 2.0e-15


# --- the rule, the panels, h = 0 -------------------------------------------------------

def test_gauss_rule_is_the_8_point_legendre_rule_correctly_rounded() -> None:
    """Each node is the double nearest to a root of P8 (Newton's iteration from it in
    40-digit decimals), each weight the double nearest to 2 / ((1 - x²) P8'(x)²) at that
    root."""
    assert len(GAUSS_NODES) == len(GAUSS_WEIGHTS) == 8
    assert list(GAUSS_NODES) == sorted(GAUSS_NODES)
    with localcontext() as ctx:
        ctx.prec = DIGITS

        def legendre(x: Decimal) -> tuple[Decimal, Decimal]:
            p0, p1 = Decimal(1), x
            for k in range(2, 9):
                p0, p1 = p1, ((2 * k - 1) * x * p1 - (k - 1) * p0) / k
            return p1, 8 * (x * p1 - p0) / (x * x - 1)

        for node, w in zip(GAUSS_NODES, GAUSS_WEIGHTS):
            root = Decimal(node)
            for _ in range(6):
                value, slope = legendre(root)
                root -= value / slope
            value, slope = legendre(root)
            assert abs(value) < Decimal("1e-35")
            exact_weight = 2 / ((1 - root * root) * slope * slope)
            assert abs(Decimal(node) - root) <= Decimal(math.ulp(node)) / 2
            assert abs(Decimal(w) - exact_weight) <= Decimal(math.ulp(w)) / 2
    # numpy's rule agrees to its own accuracy (its weights are off by up to 8e-16)
    nodes, weights = np.polynomial.legendre.leggauss(8)
    assert np.max(np.abs(np.array(GAUSS_NODES) - nodes)) <= 2.3e-16
    assert np.max(np.abs(np.array(GAUSS_WEIGHTS) - weights)) <= 1.6e-15


def test_gauss_rule_integrates_degree_15_exactly() -> None:
    # Measured: at most 1.1e-16 (absolute; the integrals are at most 2).
    for degree in range(16):
        exact = 2.0 / (degree + 1) if degree % 2 == 0 else 0.0
        value = math.fsum(w * x**degree for x, w in zip(GAUSS_NODES, GAUSS_WEIGHTS))
        assert abs(value - exact) <= 1.1e-15, degree
    # ... and no more: degree 16 is off (the rule has 8 points, not more).
    value = math.fsum(w * x**16 for x, w in zip(GAUSS_NODES, GAUSS_WEIGHTS))
    assert abs(value - 2.0 / 17) > 1e-6


def test_panel_count_is_the_fewest_with_rate_times_length_at_most_half() -> None:
    for p in MOTORS.values():
        rate = p.R / p.L + math.sqrt(p.K_M * p.K_a / (p.P * p.L))
        for h in (1e-6, 1e-3, 0.0123, 0.05, 1.0):
            n = panel_count(p, h)
            assert n >= 1 and rate * h / n <= 0.5
            assert n == 1 or rate * h / (n - 1) > 0.5


def test_zero_hold_gives_zero_forms_and_zero_energies() -> None:
    f = energy_forms(MOTORS["rotation"], 0.0)
    assert f.h == 0.0
    assert all(c == (0.0,) * 21 for c in forms_of(f).values())
    assert f.evaluate(10.0, 2.0, 30.0, 1.0) == (0.0, 0.0, 0.0, 0.0)
    assert f.evaluate(10.0, 2.0, 30.0, 1.0, 5.0, 7.0) == (0.0, 0.0, 0.0, 0.0)
    # a tiny hold is not zero: h = 0 is the only special case
    assert energy_forms(MOTORS["rotation"], 1e-12).current_squared[6] > 0.0


@pytest.mark.parametrize("h", [-1e-3, math.nan, math.inf])
def test_bad_hold_is_refused(h: float) -> None:
    with pytest.raises(ValueError):
        energy_forms(MOTORS["rotation"], h)


def test_constructor_refuses_forms_that_the_fast_path_would_misread() -> None:
    zeros = (0.0,) * 21
    bad = list(zeros)
    bad[0] = 1.0    # (ω0, ω0) in the electrical form, which is U times a linear form
    with pytest.raises(ValueError):
        EnergyForms(1e-3, tuple(bad), zeros, zeros, zeros)
    with pytest.raises(ValueError):
        EnergyForms(1e-3, zeros, zeros, zeros, tuple(bad))   # load work: (ω0, ω0)
    with pytest.raises(ValueError):
        EnergyForms(1e-3, zeros[:20], zeros, zeros, zeros)


# --- fast evaluators -------------------------------------------------------------------

@pytest.mark.parametrize("name", ["rotation", "screw", "no_emf"])
def test_fast_evaluators_match_the_matrix_product(name: str) -> None:
    # Measured: at most 2.0e-15 of the largest term of z0ᵀ G z0 (terms cancel).
    p = MOTORS[name]
    rng = np.random.default_rng(3)
    worst = 0.0
    for h in (1e-4, 1e-2, 0.05):
        f = energy_forms(p, h)
        g = {form: matrix(c) for form, c in forms_of(f).items()}
        for _ in range(50):
            z = SIZES * rng.uniform(-1.0, 1.0, 6)
            for full in (True, False):
                if not full:
                    z[4:] = 0.0
                values = f.evaluate(*z) if full else f.evaluate(*z[:4])
                for value, form in zip(values, PRODUCTS):
                    exact = float(z @ g[form] @ z)
                    largest = float(np.max(np.abs(np.outer(z, z) * g[form])))
                    c = getattr(f, form)
                    one = quadratic6(c, *z) if full else quadratic4(c, *z[:4])
                    worst = max(worst, abs(value - exact) / largest,
                                abs(one - exact) / largest)
    assert worst <= 2.0e-14


def test_quadratic4_ignores_the_rate_coefficients() -> None:
    c = tuple(float(n + 1) for n in range(21))
    z = (1.5, -2.0, 3.0, 0.5)
    assert quadratic4(c, *z) == pytest.approx(quadratic6(c, *z, 0.0, 0.0), rel=1e-15)
    # and uses all ten of the 4×4 block: each coefficient moves it
    for n, (j, k) in enumerate(PAIRS):
        moved = list(c)
        moved[n] += 1.0
        changed = quadratic4(tuple(moved), *z) != quadratic4(c, *z)
        assert changed == (max(j, k) <= 3), (j, k)


def test_node_terms_are_the_terms_of_the_loop_over_the_pairs():
    """node_terms and speed_terms: bit for bit the terms of the coefficients as the loop
    over PAIRS states them (signed zeros included)."""
    import random

    from fmus.joint_motor.joint_motor_energy import node_terms, speed_terms

    def loop(g, wr, ir, lr):
        gi = tuple(g * v for v in ir)
        forms: list[list[float]] = [[], [], [], [], []]
        for j, k in PAIRS:
            if j == k:
                forms[0].append(ir[2] * g if j == 2 else 0.0)
                forms[1].append(gi[j] * ir[j])
                forms[2].append(gi[j] * wr[j])
                forms[3].append(g * lr[j] * wr[j])
                forms[4].append(g * wr[j] * wr[j])
            else:
                forms[0].append(gi[k] if j == 2 else gi[j] if k == 2 else 0.0)
                forms[1].append(2.0 * gi[j] * ir[k])
                forms[2].append(gi[j] * wr[k] + gi[k] * wr[j])
                forms[3].append(g * (lr[j] * wr[k] + lr[k] * wr[j]))
                forms[4].append(2.0 * g * wr[j] * wr[k])
        return [v.hex() for form in forms for v in form]

    rng = random.Random(11)
    for _ in range(1000):
        def draw():
            return rng.choice((rng.gauss(0.0, 1.0), 0.0, -0.0))

        g, s = abs(draw()), rng.random()
        wr, ir = tuple(draw() for _ in range(6)), tuple(draw() for _ in range(6))
        lr = (0.0, 0.0, 0.0, 1.0, s, 0.5 * s * s)
        got = node_terms(g, wr, ir, lr) + speed_terms(g, wr)
        assert [v.hex() for v in got] == loop(g, wr, ir, lr)
