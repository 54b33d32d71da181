"""JointMotor whatever the host's time: float-summed, off the grid, of varying length.

In-process tests of ``joint_motor_model`` (the mutation run mutates that module):

* :func:`hold_matrices`, the closed-form hold, against ``scipy.linalg.expm`` of the
  augmented matrix, against a 60-digit Taylor series, and exactly where the series
  ends (R = K_a = 0);
* :class:`SampleGrid`, the snapping of host instants, with exact answers;
* :class:`ExactStepper`'s routing and caches, by their counters;
* the drive under a float-summing host, an off-grid host, steps that are not whole
  periods and random steps, against a tick-counting host, against the previous
  implementation (bit for bit on the grid) and against a drive whose every hold is
  ``scipy.linalg.expm``.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from decimal import Decimal, localcontext

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.linalg import expm as scipy_expm

from fmus.joint_motor import joint_motor_plant as model
from fmus.joint_motor.joint_motor_control import Reference
from fmus.joint_motor.joint_motor_energy import EnergyForms, energy_forms
from fmus.joint_motor.joint_motor_model import JointDrive
from fmus.joint_motor.joint_motor_plant import (
    FRAGMENT_CACHE_SIZE,
    PERIOD_CACHE_SIZE,
    ExactStepper,
    MotorParameters,
    SampleGrid,
    hold_matrices,
)

ROTATION = MotorParameters(P=1.105, Q=0.0, K_M=1.0, K_a=0.5, R=1.0, L=0.1, k=1.0)
STRETCH = MotorParameters(P=5.3125e-4, Q=0.0, K_M=1.0, K_a=0.5, R=1.0, L=0.1, k=2.5e-3)
# Stiff (|eigenvalues| 1500/s: the series needs halving within one period), and no
# back-EMF (a zero eigenvalue of the (omega, i) block).
STIFF = MotorParameters(P=2e-3, Q=0.0, K_M=1.0, K_a=2.0, R=0.5, L=1e-3, k=1.0)
NO_EMF = MotorParameters(P=1.0, Q=0.0, K_M=1.0, K_a=0.0, R=1.0, L=0.1, k=1.0)
MOTORS = {"rotation": ROTATION, "stretch": STRETCH, "stiff": STIFF, "no_emf": NO_EMF}
TC = 1e-3


def scipy_hold(params: MotorParameters, h: float) -> np.ndarray:
    """[Φ Γ] (3×5) from scipy's exponential of the augmented matrix."""
    augmented = np.zeros((5, 5))
    augmented[:3, :3] = params.state_matrix()
    augmented[:3, 3:] = params.input_matrix()
    return scipy_expm(augmented * h)[:3]


def row_error(params: MotorParameters, h: float) -> float:
    """Largest deviation from scipy in each row, relative to that row's largest entry
    (scipy's Padé approximant is accurate in that sense, not entry by entry)."""
    phi, gamma = hold_matrices(params, h)
    expected = scipy_hold(params, h)
    error = np.abs(np.hstack([phi, gamma]) - expected).max(axis=1)
    return float(np.max(error / np.abs(expected).max(axis=1)))


# -- the closed-form hold ----------------------------------------------------------
@pytest.mark.parametrize("motor", MOTORS)
def test_closed_form_matches_scipy_up_to_one_period(motor: str) -> None:
    # Measured: at most 4.0e-16 (stretch), 3.7e-16 (stiff), 1.1e-16 (rotation).
    worst = max(row_error(MOTORS[motor], h) for h in np.geomspace(1e-12, TC, 40))
    assert worst <= 4e-15


@pytest.mark.parametrize("motor", MOTORS)
def test_closed_form_matches_scipy_for_long_holds(motor: str) -> None:
    # Halving and doubling back: measured at most 4.6e-14 (stiff, 3 s), 3.5e-14 (stretch).
    worst = max(row_error(MOTORS[motor], h) for h in np.geomspace(TC, 3.0, 40))
    assert worst <= 4.6e-13


@settings(max_examples=60, deadline=None)
@given(st.floats(1e-4, 1e-2), st.floats(1e-4, 10.0), st.floats(0.0, 10.0),
       st.floats(0.0, 5.0), st.floats(1e-4, 1.0), st.floats(1e-9, 1.0))
# Found by hypothesis: no resistance, the fastest oscillator, a whole period (57 rad).
@example(p=1e-4, k_m=4.0, k_a=8.0, r=0.0, inductance=1e-4, fraction=1.0)
def test_closed_form_matches_scipy_for_any_motor(p: float, k_m: float, k_a: float, r: float,
                                                 inductance: float, fraction: float) -> None:
    """Random motors (eigenvalues up to ~1e5/s: up to 8 halvings), holds up to 1 ms.

    Rounding grows with the angle the undamped (omega, i) oscillator turns through in
    the hold, sqrt(K_M K_a / (P L)) h: up to 100 rad here."""
    params = MotorParameters(P=p, Q=0.0, K_M=k_m, K_a=k_a, R=r, L=inductance, k=1.0)
    angle = math.sqrt(k_m * k_a / (p * inductance)) * fraction * TC
    # Measured over a grid of 2592 corner motors (each range's ends and inner points):
    # at most 1.26e-14 per radian of that angle (6.9e-13 at 100 rad), 4.9e-15 over 4000
    # random motors; 10x.
    assert row_error(params, fraction * TC) <= 1.3e-13 * max(1.0, angle)


def decimal_hold(params: MotorParameters, h: float) -> list[list[Decimal]]:
    """[Φ Γ] to 60 digits: Taylor series of the augmented matrix, scaled and squared."""
    with localcontext() as ctx:
        ctx.prec = 60
        a, b = params.state_matrix(), params.input_matrix()
        m = [[Decimal(x) * Decimal(h) for x in a[r] + b[r]] for r in range(3)]
        m += [[Decimal(0)] * 5, [Decimal(0)] * 5]
        squarings = 0
        while max(sum(abs(x) for x in row) for row in m) > Decimal("0.01"):
            m = [[x / 2 for x in row] for row in m]
            squarings += 1
        total = [[Decimal(int(i == j)) for j in range(5)] for i in range(5)]
        term = [row[:] for row in total]
        for order in range(1, 30):
            term = [[sum(term[i][k] * m[k][j] for k in range(5)) / order for j in range(5)]
                    for i in range(5)]
            total = [[total[i][j] + term[i][j] for j in range(5)] for i in range(5)]
        for _ in range(squarings):
            total = [[sum(total[i][k] * total[k][j] for k in range(5)) for j in range(5)]
                     for i in range(5)]
        return [row for row in total[:3]]


@pytest.mark.parametrize("motor", MOTORS)
@pytest.mark.parametrize("h", [1e-9, 3.7e-7, 4.4e-4, 9.99e-4])
def test_closed_form_is_exact_entry_by_entry(motor: str, h: float) -> None:
    """Every entry, also the tiny ones, to a few units in the last place."""
    params = MotorParameters(**{**MOTORS[motor].__dict__})
    phi, gamma = hold_matrices(params, h)
    exact = decimal_hold(params, h)
    worst = 0.0
    for computed, expected in zip((p + g for p, g in zip(phi, gamma)), exact):
        for value, reference in zip(computed, expected):
            if reference == 0:
                assert value == 0.0
            else:
                worst = max(worst, float(abs(Decimal(value) - reference) / abs(reference)))
    # Measured: at most 4.3e-16 (3.9 units of 2**-53) over these 16 cases.
    assert worst <= 4.3e-15


def test_closed_form_is_exact_where_the_series_ends() -> None:
    """R = K_a = 0: N is nilpotent, Φ and Γ are polynomials in h, and with binary
    values (h = 2**-10, K_M/P = 4, 1/L = 2) every entry is exact."""
    params = MotorParameters(P=0.25, Q=0.0, K_M=1.0, K_a=0.0, R=0.0, L=0.5, k=1.0)
    h = 2.0**-10
    phi, gamma = hold_matrices(params, h)
    assert phi == [[1.0, h, 4.0 * h * h / 2], [0.0, 1.0, 4.0 * h], [0.0, 0.0, 1.0]]
    assert gamma == [[4.0 * 2.0 * h**3 / 6, -4.0 * h * h / 2], [4.0 * 2.0 * h * h / 2, -4.0 * h],
                     [2.0 * h, 0.0]]


def test_closed_form_halves_long_holds() -> None:
    """Just beyond the series bound the hold is halved once; far beyond, many times;
    all agree with scipy (measured 5.9e-17, 1.4e-16 and 2.2e-16 of the row)."""
    rate = STIFF.R / STIFF.L + math.sqrt(STIFF.K_M * STIFF.K_a / (STIFF.P * STIFF.L))
    assert rate == 1500.0
    assert row_error(STIFF, 1.01 * model.SERIES_BOUND / rate) <= 1.4e-15
    assert row_error(STIFF, 0.99 * model.SERIES_BOUND / rate) <= 1.4e-15
    assert row_error(STIFF, 0.75) <= 2.2e-15


# -- the sample grid ---------------------------------------------------------------
def test_grid_instants_are_those_of_a_tick_counting_host() -> None:
    grid = SampleGrid(0.0, 1e-3)
    assert (grid.denominator, grid.start_ticks, grid.period_ticks) == (1000, 0, 1)
    # orchestrate hands over ticks / 1e9 (1 ns ticks): the very same doubles.
    assert all(grid.instant(n) == (n * 10**6) / 1e9 for n in range(20000))
    # ... which are not the float products the drive counts its samples with.
    assert grid.instant(9) == 0.009 != 9 * 1e-3 == 0.009000000000000001
    assert sum(grid.instant(n) != n * 1e-3 for n in range(20000)) == 2674
    assert grid.duration(7) == 0.007 and grid.tolerance == 1e-9
    shifted = SampleGrid(0.1, 2.5e-4)
    assert (shifted.denominator, shifted.start_ticks, shifted.period_ticks) == (4000, 400, 1)
    assert shifted.instant(4) == 0.101 and shifted.instant(-4) == 0.099


def test_grid_snaps_within_its_tolerance_only() -> None:
    grid = SampleGrid(0.0, 1.0)  # tolerance 1e-6 s
    assert grid.index(5.0) == 5 and grid.index(5.0 + 2.0**-20) == 5
    assert grid.index(5.0 - 2.0**-20) == 5 and grid.index(5.0 + 2.0**-19) is None
    assert grid.snap(5.0 + 2.0**-20) == 5.0 and grid.snap(5.5) == 5.5
    assert grid.snap(5.0 + 2.0**-19) == 5.0 + 2.0**-19


def test_grid_counts_whole_periods() -> None:
    grid = SampleGrid(0.0, 1e-3)
    assert grid.periods(1e-3) == 1 and grid.periods(0.0030000000001) == 3
    assert grid.periods(1.5e-3) == 0 and grid.periods(0.999e-3) == 0
    assert grid.periods(0.0) == 0 and grid.periods(1e-10) == 0  # no period at all
    assert grid.periods(2e-3 + 2e-9) == 0 and grid.periods(2e-3 - 2e-9) == 0


def test_grid_span_of_a_host_step() -> None:
    grid = SampleGrid(0.0, 1e-3)
    drift = 3e-12
    # On the grid at both ends: the start instant plus the rounded whole periods.
    assert grid.span(0.005 + drift, 0.002) == (0.005, 0.005 + 0.002)
    assert grid.span(9.999 - drift, 1e-3) == (9.999, 9.999 + 0.001)
    # Start off the grid, end on it: the end is the sample instant.
    assert grid.span(0.0053, 0.0007 + drift) == (0.0053, 0.006)
    # Start on it, end off it: the end stays the host's t + h.
    assert grid.span(0.006 + drift, 0.0007) == (0.006, 0.006 + drift + 0.0007)
    # Neither: the host's instants.
    assert grid.span(0.0053, 0.0004) == (0.0053, 0.0053 + 0.0004)


# -- the stepper's routing and caches ------------------------------------------------
def test_whole_periods_use_the_exponential_fragments_the_closed_form() -> None:
    stepper = ExactStepper(ROTATION, SampleGrid(0.0, TC))
    phi, gamma = stepper.matrices(1e-3)
    assert (stepper.exponentials, stepper.closed_forms) == (1, 0)
    assert stepper.matrices(1e-3 + 1e-16) is stepper.matrices(1e-3)  # same 1e-15 key
    assert stepper.matrices(2e-3) is not stepper.matrices(1e-3)
    assert (stepper.exponentials, stepper.closed_forms) == (2, 0)
    fragment = stepper.matrices(4e-4)
    assert stepper.matrices(4e-4) is fragment  # the governor's hold right after
    assert (stepper.exponentials, stepper.closed_forms) == (2, 1)
    assert stepper.matrices(6e-4) is not fragment and stepper.closed_forms == 2
    assert stepper.matrices(4e-4) is fragment and stepper.closed_forms == 2
    # Fragments are kept per exact duration: one in the last digit is another one.
    assert stepper.matrices(4e-4 + 1e-19) is not fragment and stepper.closed_forms == 3
    # Whole periods: exactly what the exponential gives; the closed form agrees.
    assert np.max(np.abs(np.hstack([phi, gamma]) - np.hstack(hold_matrices(ROTATION, 1e-3)))
                  ) <= 1e-16
    assert stepper.step([1.0, 2.0, 3.0], (4.0, 5.0), 0.0) == [1.0, 2.0, 3.0]
    assert stepper.step([1.0, 2.0, 3.0], (4.0, 5.0), -1e-3) == [1.0, 2.0, 3.0]


def test_period_cache_keeps_the_recently_used() -> None:
    stepper = ExactStepper(NO_EMF, SampleGrid(0.0, TC))
    first = stepper.matrices(1e-3)
    for k in range(2, PERIOD_CACHE_SIZE + 1):  # fills the cache exactly
        stepper.matrices(k * 1e-3)
    assert stepper.exponentials == PERIOD_CACHE_SIZE
    assert stepper.matrices(1e-3) is first  # used again: now the most recent
    stepper.matrices((PERIOD_CACHE_SIZE + 1) * 1e-3)  # evicts 2 ms, the oldest
    assert stepper.exponentials == PERIOD_CACHE_SIZE + 1
    assert stepper.matrices(1e-3) is first
    stepper.matrices(2e-3)
    assert stepper.exponentials == PERIOD_CACHE_SIZE + 2
    assert len(stepper._periods) == PERIOD_CACHE_SIZE


def test_fragment_cache_keeps_the_recently_used() -> None:
    stepper = ExactStepper(NO_EMF, SampleGrid(0.0, TC))
    durations = [k * 1e-6 for k in range(1, FRAGMENT_CACHE_SIZE + 1)]
    first = stepper.matrices(durations[0])
    for h in durations[1:]:  # fills the cache exactly
        stepper.matrices(h)
    assert stepper.closed_forms == FRAGMENT_CACHE_SIZE and stepper.exponentials == 0
    assert stepper.matrices(durations[0]) is first  # now the most recent
    stepper.matrices(0.5e-3)  # evicts durations[1], the oldest
    assert stepper.matrices(durations[0]) is first
    assert stepper.closed_forms == FRAGMENT_CACHE_SIZE + 1
    stepper.matrices(durations[1])
    assert stepper.closed_forms == FRAGMENT_CACHE_SIZE + 2
    assert len(stepper._fragments) == FRAGMENT_CACHE_SIZE


# -- the drive under different hosts ---------------------------------------------------
class LegacyStepper:
    """The previous ExactStepper: every hold by the exponential, cached per
    ``round(h, 15)``, the cache emptied beyond 64 entries. ``computed`` counts the
    exponentials; ``fast`` takes scipy's instead of the module's (same count)."""

    def __init__(self, params: MotorParameters, fast: bool = False) -> None:
        self.params = params
        self.cache: dict[float, tuple] = {}
        self.computed = 0
        self.fast = fast

    def step(self, x: list[float], u: tuple[float, float], h: float) -> list[float]:
        if h <= 0.0:
            return list(x)
        key = round(h, 15)
        found = self.cache.get(key)
        if found is None:
            self.computed += 1
            if self.fast:
                e = scipy_hold(self.params, h).tolist()
            else:
                a, b = self.params.state_matrix(), self.params.input_matrix()
                augmented = [[v * h for v in a[r]] + [v * h for v in b[r]] for r in range(3)]
                e = model.expm(augmented + [[0.0] * 5, [0.0] * 5])
            found = ([row[:3] for row in e[:3]], [row[3:] for row in e[:3]])
            if len(self.cache) > 64:
                self.cache.clear()
            self.cache[key] = found
        phi, gamma = found
        return [phi[r][0] * x[0] + phi[r][1] * x[1] + phi[r][2] * x[2]
                + gamma[r][0] * u[0] + gamma[r][1] * u[1] for r in range(3)]


def legacy_advance(drive: JointDrive, t: float, h: float, u_in: float, ref: Reference,
                   tau_load: float) -> None:
    """The previous ``JointDrive.advance``, verbatim, on ``drive.stepper``."""
    load = drive.params.Q + tau_load
    t_end = t + h
    if drive.mode == 0:
        drive.u_applied = min(max(u_in, -drive.u_max), drive.u_max)
        drive.monitor.update(t, drive.u_applied != u_in, 0.0, u_in)
        drive.x = drive.stepper.step(drive.x, (drive.u_applied, load), h)
        drive.now = t_end
        return
    eps = 1e-9 * drive.control_period
    now = t
    while now < t_end - eps:
        next_sample = drive.t_start + drive.samples_done * drive.control_period
        if next_sample <= now + eps:
            drive.u_applied = drive.control(now, ref, tau_load)
            drive.samples_done += 1
            next_sample = drive.t_start + drive.samples_done * drive.control_period
        until = min(next_sample, t_end)
        if until - now > eps:
            drive.x = drive.stepper.step(drive.x, (drive.u_applied, load), until - now)
            if drive.governor.active:
                drive.governor.x = drive.stepper.step(
                    drive.governor.x, (drive.governor.voltage, load), until - now)
        now = until
    drive.now = t_end


class ScipyStepper:
    """Every hold from scipy.linalg.expm of the augmented matrix, nothing cached."""

    def __init__(self, params: MotorParameters) -> None:
        self.params = params

    def step(self, x: list[float], u: tuple[float, float], h: float) -> list[float]:
        if h <= 0.0:
            return list(x)
        m = scipy_hold(self.params, h)
        return list(m[:, :3] @ np.array(x) + m[:, 3:] @ np.array(u))

    def matrices(self, h: float) -> tuple[list[list[float]], list[list[float]]]:
        """Φ and Γ as ExactStepper.matrices gives them (the drive's servo loop)."""
        m = scipy_hold(self.params, h)
        return m[:, :3].tolist(), m[:, 3:].tolist()

    def period_key(self, h: float, kept: object) -> None:
        """Nothing is kept: the drive asks again for every hold."""
        return None

    def period_caches(self) -> tuple[dict, dict, dict]:
        return {}, {}, {}

    def energy(self, h: float) -> EnergyForms:
        """The drive's energy forms, computed anew for every hold."""
        return energy_forms(self.params, h)


def new_drive(params: MotorParameters = ROTATION, mode: int = 1) -> JointDrive:
    # Regeneration (the default strategy) beyond 1 mrad, as the FMU's rotation defaults.
    drive = JointDrive(params, mode=mode, u_max=24.0, bandwidth=50.0, control_period=TC,
                       window=1e-3)
    if mode == 1:
        drive.hold_at_rest(0.0)
    return drive


def reference_at(t: float) -> Reference:
    """A move the drive cannot follow at first (0.3 rad in 50 ms: the governor takes
    over) and a slow sine after; the derivatives of the sine as the planner gives them."""
    w = 2.0 * math.pi * 0.5
    return Reference(0.3 + 0.1 * math.sin(w * t), 0.1 * w * math.cos(w * t),
                     -0.1 * w * w * math.sin(w * t), -0.1 * w**3 * math.cos(w * t), t)


def load_at(t: float) -> float:
    return 0.5 * math.cos(3.0 * t)


def run(drive: JointDrive, instants: list[float], steps: list[float], legacy: bool = False,
        inputs_at: list[float] | None = None) -> list[tuple[float, ...]]:
    """Drive the model as a host would: inputs at each instant, then one step.

    ``inputs_at`` are the times the inputs are computed for (default: the instants);
    the reference's origin is the instant as the drive sees it (``grid.snap``).
    """
    out = []
    for k, (t, h) in enumerate(zip(instants, steps)):
        t_inputs = instants[k] if inputs_at is None else inputs_at[k]
        ref = reference_at(t_inputs)
        ref.t0 = t if legacy else drive.grid.snap(t)
        if legacy:
            legacy_advance(drive, t, h, 0.0, ref, load_at(t_inputs))
        else:
            drive.advance(t, h, 0.0, ref, load_at(t_inputs))
        out.append((*drive.x, drive.u_applied, drive.integral, *drive.governor.x,
                    float(drive.governor.active)))
    return out


def tick_host(n: int, ticks: int = 10**6) -> tuple[list[float], list[float]]:
    """Instants and steps of a host counting 1-ns ticks (orchestrate)."""
    return [(k * ticks) / 1e9 for k in range(n)], [ticks / 1e9] * n


def float_host(n: int, h: float = 1e-3) -> tuple[list[float], list[float]]:
    """Instants of a host that sums its steps in floating point (fmpy.ssp, many tools)."""
    instants, t = [], 0.0
    for _ in range(n):
        instants.append(t)
        t += h
    return instants, [h] * n


def test_on_the_grid_the_drive_is_bit_identical_to_the_previous_one() -> None:
    """orchestrate's instants (1-ns ticks), servo with the governor, 2 s."""
    instants, steps = tick_host(2000)
    new, old = new_drive(), new_drive()
    old.stepper = LegacyStepper(ROTATION)
    now = run(new, instants, steps)
    before = run(old, instants, steps, legacy=True)
    assert now == before and any(row[-1] for row in now)
    assert new.stepper.exponentials == old.stepper.computed == 1
    assert new.stepper.closed_forms == 0


@pytest.mark.parametrize("h", [1e-3, 1e-2])
def test_voltage_mode_on_the_grid_is_bit_identical_to_the_previous_one(h: float) -> None:
    instants, steps = tick_host(300, round(h * 1e9))
    new, old = new_drive(mode=0), new_drive(mode=0)
    old.stepper = LegacyStepper(ROTATION)
    for t, step in zip(instants, steps):
        new.advance(t, step, 30.0 * math.sin(20.0 * t), Reference(), load_at(t))
        legacy_advance(old, t, step, 30.0 * math.sin(20.0 * t), Reference(), load_at(t))
        assert new.x == old.x and new.now == old.now == t + step
    assert new.monitor.closed_time == old.monitor.closed_time > 0.0
    assert new.stepper.exponentials == 1


def test_float_summed_time_steps_as_ticks_do() -> None:
    """15 s at 1 ms: the float host's instants drift off the grid (by 2.9e-12 s at the
    end) yet, fed the same inputs, the drive computes the same states to the bit with
    the same two exponentials; the previous drive needed 3702 (a new duration in the
    last digits at nearly every step) and strayed from the tick host's states."""
    ticks, steps = tick_host(15000)
    floats, _ = float_host(15000)
    drift = max(abs(a - b) for a, b in zip(ticks, floats))
    assert 2e-12 < drift < 3e-12
    on_ticks, on_floats = new_drive(), new_drive()
    a = run(on_ticks, ticks, steps)
    b = run(on_floats, floats, steps, inputs_at=ticks)
    assert a == b
    assert on_ticks.stepper.exponentials == on_floats.stepper.exponentials == 2
    assert on_floats.stepper.closed_forms == 0
    assert on_floats.samples_done == on_ticks.samples_done == 15000


def test_previous_drive_paid_for_float_time() -> None:
    """The defect itself, on the previous implementation: 15 s of a float host cost
    3702 exponentials (a new duration in the 15th digit at most steps)."""
    floats, steps = float_host(15000)
    old = new_drive()
    old.stepper = LegacyStepper(ROTATION, fast=True)
    run(old, floats, steps, legacy=True)
    assert old.stepper.computed == 3702


def test_float_time_with_inputs_of_the_float_instants_stays_within_their_effect() -> None:
    """Inputs computed at the drifting instants (as a host would): the states differ
    only by what the inputs differ by (the reference by q' * 2.9e-12 s, amplified by
    the servo's gains): measured 9.0e-13 rad over 15 s."""
    ticks, steps = tick_host(15000)
    floats, _ = float_host(15000)
    a = run(new_drive(), ticks, steps)
    b = run(new_drive(), floats, steps)
    assert max(abs(x[0] - y[0]) for x, y in zip(a, b)) <= 9e-12


def test_beyond_the_tolerance_the_host_instants_are_taken_as_they_are() -> None:
    """A host 5 ns late on every instant (5x the tolerance): every step is two exact
    fragments in closed form (17 distinct durations), no exponential, and the motion is
    the reference drive's (measured 5.9e-14 of the range; the reference applies scipy's
    holds with the drive's own sums, ScipyStepper.matrices: with numpy's matmul it was
    4.9e-15)."""
    ticks, steps = tick_host(500)
    late = [t + 5e-9 for t in ticks]
    drive, exact = new_drive(), new_drive()
    exact.stepper = ScipyStepper(ROTATION)
    a = run(drive, late, steps)
    b = run(exact, late, steps)
    assert drive.stepper.exponentials == 0 and drive.stepper.closed_forms == 17
    assert max_relative(a, b) <= 5.9e-13


def max_relative(a: list[tuple[float, ...]], b: list[tuple[float, ...]]) -> float:
    """Largest state deviation [θ, ω, i] relative to the signal's range over the run."""
    worst = 0.0
    for column in range(3):
        scale = max(abs(row[column]) for row in b)
        worst = max(worst, max(abs(x[column] - y[column]) for x, y in zip(a, b)) / scale)
    return worst


@pytest.mark.parametrize(("h", "exponentials", "closed_forms"), [
    (0.7e-3, 0, 69), (1.5e-3, 1, 13), (2.5e-3, 1, 11)])
def test_steps_that_are_not_whole_periods(h: float, exponentials: int,
                                          closed_forms: int) -> None:
    """1 s of 0.7, 1.5 and 2.5 ms steps of a tick host, against a drive whose every
    hold is scipy's: exact, governor included (measured below). The whole periods
    inside a step keep their one exponential; the rest is closed form, at most two
    fragments per step, each distinct duration once (the host's steps repeat)."""
    n = round(1.0 / h)
    instants, steps = tick_host(n, round(h * 1e9))
    drive, exact = new_drive(), new_drive()
    exact.stepper = ScipyStepper(ROTATION)
    a = run(drive, instants, steps)
    b = run(exact, instants, steps)
    # Measured 1.3e-13 (0.7 ms, 1428 steps), 6.3e-14 (1.5 ms), 9.4e-14 (2.5 ms).
    assert max_relative(a, b) <= 1.2e-12
    assert any(row[-1] for row in a)  # the governor ran
    assert drive.stepper.exponentials == exponentials
    assert drive.stepper.closed_forms == closed_forms <= 2 * n


@settings(max_examples=15, deadline=None)
@given(st.lists(st.floats(5e-5, 3e-3), min_size=20, max_size=120))
def test_random_steps_stay_exact(lengths: list[float]) -> None:
    """Steps of random length, summed in floating point: exact against scipy (measured
    8.1e-15 of the range over 30 random runs), at most three whole-period exponentials (durations
    that differ in the last digits) and at most two closed forms per step."""
    instants, t = [], 0.0
    for h in lengths:
        instants.append(t)
        t += h
    drive, exact = new_drive(STRETCH), new_drive(STRETCH)
    exact.stepper = ScipyStepper(STRETCH)
    a = run(drive, instants, lengths)
    b = run(exact, instants, lengths)
    assert max_relative(a, b) <= 8.1e-14
    assert drive.stepper.exponentials <= 3
    assert drive.stepper.closed_forms <= 2 * len(lengths)


@settings(max_examples=15, deadline=None)
@given(st.lists(st.floats(1e-4, 0.05), min_size=5, max_size=40))
def test_voltage_mode_with_random_steps_is_exact(lengths: list[float]) -> None:
    """Voltage mode: one hold per host step, closed form unless whole periods;
    measured at most 8.5e-15 of the range against scipy (the worst case hypothesis
    found: 4, 2, 2, 2 and 1.4 ms)."""
    drive, exact = new_drive(mode=0), new_drive(mode=0)
    exact.stepper = ScipyStepper(ROTATION)
    t, a, b = 0.0, [], []
    for h in lengths:
        for d, out in ((drive, a), (exact, b)):
            d.advance(t, h, 24.0 * math.cos(5 * t), Reference(), load_at(t))
            out.append(tuple(d.x))
        t += h
    assert max_relative(a, b) <= 8.5e-14
    assert drive.stepper.exponentials + drive.stepper.closed_forms <= len(lengths)
    assert drive.now == t


def test_voltage_mode_snaps_whole_periods_only() -> None:
    drive = new_drive(mode=0)
    drive.advance(0.0, 1e-3 + 1e-13, 24.0, Reference(), 0.0)  # within the tolerance
    assert drive.stepper.exponentials == 1 and list(drive.stepper._periods) == [0.001]
    assert drive.now == 1e-3 + 1e-13  # the host's clock
    drive.advance(drive.now, 1e-3 + 2e-9, 24.0, Reference(), 0.0)  # beyond it
    assert drive.stepper.exponentials == 1 and drive.stepper.closed_forms == 1


def test_governor_follows_the_same_fragments() -> None:
    """The virtual motor is stepped over the same fragments, sharing their matrices:
    one closed form per fragment, not two."""
    drive = new_drive()
    drive.governor.seed(drive.x)
    drive.governor.voltage = 1.0
    drive.samples_done = 1  # the sample at 0 is taken: the next one is at 1 ms
    drive.governor.active = True
    drive.advance(0.0, 0.4e-3, 0.0, Reference(), 0.0)
    assert drive.stepper.closed_forms == 1
    expected = scipy_hold(ROTATION, 0.4e-3)
    virtual = expected[:, :3] @ np.array([0.0, 0.0, 0.0]) + expected[:, 3:] @ [1.0, 0.0]
    assert np.max(np.abs(np.array(drive.governor.x) - virtual)) <= 1e-18


def test_cache_types_survive_the_fmu_state_copy() -> None:
    """FMU state is a deep copy of the drive: the caches come along and stay usable."""
    import copy

    drive = new_drive()
    run(drive, *tick_host(3))
    clone = copy.deepcopy(drive)
    assert isinstance(clone.stepper._periods, OrderedDict)
    assert clone.stepper.exponentials == drive.stepper.exponentials == 1
    assert clone.stepper.grid is clone.grid


def test_the_slave_snaps_the_reference_origin_too(slave_modules: None) -> None:
    """Through the FMI slave class: a float-summing host and a tick host, given the same
    input values, read the same outputs to the bit (the reference is extrapolated from
    the snapped communication point, not from the drifting one)."""
    from JointMotorRevolute import JointMotorRevolute

    def run_slave(instants: list[float]) -> list[tuple[float, float, float]]:
        slave = JointMotorRevolute(instance_name="host-time", resources=None)
        slave.setup_experiment(0.0, None, None)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        out = []
        for k, t in enumerate(instants):
            slave.q_ref, slave.qd_ref = 0.002 * k, 2.0  # a ramp: t0 matters
            slave.tau_load = 0.25
            assert slave.do_step(t, 1e-3)
            out.append((slave._theta(), slave._omega(), slave._current()))
        return out

    ticks, _ = tick_host(3000)
    floats, _ = float_host(3000)
    assert ticks != floats
    assert run_slave(ticks) == run_slave(floats)


def test_a_saved_stepper_shares_its_matrices_but_not_its_cache_tables() -> None:
    """FMU state is a deep copy of the model: the stepper's cached matrices must be
    shared (copying them was ~95 % of the cost of fmi2GetFMUstate), its tables not (a
    restored state must find exactly the entries it had when saved)."""
    import copy

    params = MotorParameters(P=0.2, Q=0.0, K_M=0.5, K_a=0.5, R=1.0, L=1e-3, k=1.0)
    stepper = ExactStepper(params, SampleGrid(0.0, 1e-3))
    x = stepper.step([0.0, 0.0, 0.0], (1.0, 0.0), 1e-3)     # a whole period
    stepper.step(x, (1.0, 0.0), 4e-4)                        # a fragment
    saved = copy.deepcopy(stepper)
    assert saved._periods[0.001] is stepper._periods[0.001]
    assert saved._fragments[4e-4] is stepper._fragments[4e-4]
    stepper.step(x, (1.0, 0.0), 3e-4)                        # a new fragment, after saving
    assert 3e-4 in stepper._fragments and 3e-4 not in saved._fragments
    assert (saved.exponentials, saved.closed_forms) == (1, 1)
    assert (stepper.exponentials, stepper.closed_forms) == (1, 2)
    assert saved.step(x, (1.0, 0.0), 1e-3) == stepper.step(x, (1.0, 0.0), 1e-3)
