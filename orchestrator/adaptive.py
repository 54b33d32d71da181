"""Error-controlled variable communication step with rollback (``--tolerance``).

:class:`ErrorControlled` wraps a fixed-step policy (:class:`~orchestrator.policies.GaussSeidel`
or :class:`~orchestrator.policies.Jacobi`) and chooses each communication step H itself:

1. save every component's state (``fmi2GetFMUstate``) and the master's exchange buffers;
2. step once over H with the wrapped policy and keep every continuous Real output of
   every component at t + H (the connected ones are the coupling signals) as ``big``;
3. restore, step twice over H/2 and keep the same signals as ``small``;
4. estimate the local coupling error as the weighted RMS of ``small - big`` (step
   doubling: for a first-order coupling, such as the zero-order hold of Gauss-Seidel
   and Jacobi, local error ~ H², the difference is the error of the two-half-step
   result itself);
5. accept (``err <= 1``): the two-half-step state is already in place and is the one
   kept (the more accurate of the two, and no second restore); else restore the saved
   state and retry with a smaller step. The next step follows the standard controller
   ``H·min(MAX_GROWTH, max(MAX_SHRINK, SAFETY·err^(-1/2)))`` (exponent 1/(p+1), p = 1),
   without growth right after a rejection, clamped to [min step, max step]. An
   estimate above 1 at the minimum step fails the run.

Why every output and not only the connected ones: the coupling error of a
component's state need not reach any connected signal. At the end of a chain nothing
is connected; and a component whose connected outputs depend on its inputs only (a
body whose loads follow the joint pose it is given, with its roll and tilt unconnected)
has exact coupling signals in both runs while its state drifts: an estimate on the
connected outputs alone is zero there, however large H. Outputs only, because a
connected input is an affine image of an output (counting it twice would weigh it
twice); discrete-variability outputs and event announcements are left out (they jump,
the estimate would not shrink with H).

Weights (relative + absolute, as ODE solvers do): ``sc_i = TOL·(nominal_i +
max(|small_i|, |big_i|))``, ``err = sqrt(mean(((small_i - big_i) / sc_i)²))``. One
number TOL serves as both relative tolerance and, scaled by each variable's FMI
``nominal`` (1 when the FMU declares none), as absolute tolerance: a signal near zero
is held to ``TOL·nominal`` in its own unit, a large one to ``TOL·|value|``. The RMS
(rather than the maximum) is the usual choice: it varies smoothly with H, which the
controller needs; with N signals one signal may reach sqrt(N)·TOL.

Observers see accepted steps only: the master records a row after ``advance``
returns, and a rejected attempt is undone (FMU states, exchange buffers, each
component's clock and warning log) before the retry, so the run is bit-identical to
one that took the accepted half steps directly. A step always ends on or before the
master's limit (the next event or the stop time: this policy does not use the
grid), and an event an FMU announces at the midpoint of an attempt (``next_event_time``
output) that falls inside it makes the attempt restart so that it ends on the event.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .errors import SimulationError, UsageError
from .system import is_event_output

if TYPE_CHECKING:
    from .master import Master
    from .policies import SteppingPolicy
    from .system import System

# The step-doubling estimate differs by rounding alone at some 1e-16 relative per signal,
# accumulated over the sub-steps of the FMUs: a tolerance below 1e-12 would reject every
# step down to --min-step (and its terms would overflow a double below about 1e-154).
MIN_TOLERANCE = 1e-12
SAFETY = 0.9  # aim below the tolerance so that the next step is rarely rejected
MAX_GROWTH = 2.0  # at most doubling per step: the coupling error is not smooth in time
MAX_SHRINK = 0.2  # at most a fifth per rejection: one bad estimate does not collapse H
ORDER = 1  # zero-order-hold coupling: local error ~ H², step exponent 1/(ORDER + 1)
MIN_STEP_FRACTION = 1e-3  # default minimum step = initial step * this
MAX_STEP_FRACTION = 0.1  # default maximum step = (stop - start) * this


@dataclass(frozen=True)
class StepLimits:
    """Initial, minimum and maximum communication step [s] of an adaptive run."""

    initial: float
    minimum: float
    maximum: float


def step_limits(initial: float, start: float, stop: float, min_step: float | None = None,
                max_step: float | None = None, initial_given: bool = False) -> StepLimits:
    """The step limits with their documented defaults, checked.

    Parameters
    ----------
    initial : float
        First step to try [s] (``--step-size``, else the SSD's step, else 1 ms).
    start, stop : float
        The run's span [s].
    min_step, max_step : float, optional
        ``--min-step`` / ``--max-step`` [s]; default ``initial * MIN_STEP_FRACTION`` and
        ``(stop - start) * MAX_STEP_FRACTION``.
    initial_given : bool
        The initial step was given explicitly (``--step-size``): it must then lie within
        the limits; otherwise it is clamped into them.

    Raises
    ------
    UsageError
        A limit is not a positive number or the limits contradict each other.
    """
    for flag, value in (("--min-step", min_step), ("--max-step", max_step)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UsageError(f"{flag} {value!r} must be a positive number of seconds")
    maximum = max_step if max_step is not None else (stop - start) * MAX_STEP_FRACTION
    minimum = min_step if min_step is not None else min(initial, maximum) * MIN_STEP_FRACTION
    if minimum > maximum:
        raise UsageError(f"--min-step {minimum!r} s is larger than --max-step {maximum!r} s")
    if initial_given and not minimum <= initial <= maximum:
        raise UsageError(f"--step-size {initial!r} s (the initial step with --tolerance) "
                         f"must lie within the step limits [{minimum:g}, {maximum:g}] s")
    return StepLimits(min(max(initial, minimum), maximum), minimum, maximum)


def check_tolerance(tolerance: float) -> float:
    """``tolerance`` if it is a number in [:data:`MIN_TOLERANCE`, 1), else UsageError."""
    if not (isinstance(tolerance, int | float) and math.isfinite(tolerance)
            and 0 < tolerance < 1):
        raise UsageError(f"--tolerance {tolerance!r} must be a number between 0 and 1 "
                         "(relative, and absolute times each variable's nominal value)")
    if tolerance < MIN_TOLERANCE:
        raise UsageError(f"--tolerance {tolerance!r} is below {MIN_TOLERANCE:g}: the two "
                         "estimates of a step differ by more than that through rounding "
                         "alone, so no step could meet it")
    return float(tolerance)


def require_rollback(system: System) -> None:
    """Refuse error control unless every FMU can save and restore its state.

    Raises
    ------
    UsageError
        Naming the first component (in step order) whose model description does not
        declare ``canGetAndSetFMUstate="true"``.
    """
    for name in system.order:
        comp = system.components[name]
        co_simulation = getattr(comp.model, "coSimulation", None)
        if co_simulation is None or not co_simulation.canGetAndSetFMUstate:
            raise UsageError(f"--tolerance: component '{name}' ({comp.fmu.name}) cannot "
                             "save and restore its state (canGetAndSetFMUstate is not true "
                             "in its modelDescription.xml): a rejected step could not be "
                             "undone; run it with a fixed --step-size")


@dataclass(frozen=True)
class Attempt:
    """One try of a communication step: from ``start`` over ``size`` [ticks], its error
    estimate (in units of the tolerance; 0 for an unestimated 1-tick step) and outcome
    (``accepted``, ``rejected`` or ``event``: an FMU announced an event inside it)."""

    start: int
    size: int
    error: float
    outcome: str


class _Snapshot:
    """Everything a step changes: FMU states, exchange buffers, clocks, warning logs."""

    def __init__(self, master: Master) -> None:
        self.slaves = list(master.slaves.values())
        self.states = [slave.get_state() for slave in self.slaves]  # type: ignore[attr-defined]
        self.buffers = [(buffer.values, list(buffer.values)) for slave in self.slaves
                        for table in (slave.read, slave.write) for buffer in table.values()]
        self.clocks = [getattr(slave, "time", None) for slave in self.slaves]
        logs = [getattr(slave, "log", None) for slave in self.slaves]
        self.logs = [(log, len(log.entries), log.dropped) for log in logs if log is not None]

    def restore(self) -> None:
        for slave, state, clock in zip(self.slaves, self.states, self.clocks, strict=True):
            slave.set_state(state)  # type: ignore[attr-defined]
            if clock is not None:
                slave.time = clock  # type: ignore[attr-defined]
        for values, saved in self.buffers:
            values[:] = saved
        for log, kept, dropped in self.logs:  # warnings of an undone attempt never happened
            del log.entries[kept:]
            log.dropped = dropped

    def free(self) -> None:
        for slave, state in zip(self.slaves, self.states, strict=True):
            slave.free_state(state)  # type: ignore[attr-defined]
        self.states = []


class ErrorControlled:
    """A stepping policy choosing its own communication step (see the module docstring).

    Parameters
    ----------
    base : SteppingPolicy
        What one step does (Gauss-Seidel or Jacobi); its name is the run's algorithm.
    tolerance : float
        TOL, relative and (times each output's nominal value) absolute.
    limits : StepLimits
        Initial, minimum and maximum step [s].
    nominals : mapping, optional
        (instance, output) -> nominal value, instead of the variable's FMI ``nominal``
        (default 1).

    Attributes
    ----------
    history : list of Attempt
        Every attempt, in order.
    """

    uses_grid = False

    def __init__(self, base: SteppingPolicy, tolerance: float, limits: StepLimits,
                 nominals: Mapping[tuple[str, str], float] | None = None) -> None:
        from .master import to_ticks

        self.base = base
        self.name = base.name
        self.tolerance = check_tolerance(tolerance)
        self.limits = limits
        self.nominals = dict(nominals or {})
        self.min_ticks = max(to_ticks(limits.minimum), 1)
        self.max_ticks = max(to_ticks(limits.maximum), self.min_ticks)
        self.proposal = min(max(to_ticks(limits.initial), self.min_ticks), self.max_ticks)
        self.history: list[Attempt] = []
        self._signals: list[tuple[Any, list[int]]] | None = None
        self._names: list[tuple[str, str]] = []  # (instance, output) per compared signal
        self._nominal_list: list[float] = []
        self._big: list[float] = []  # the compared outputs after the single step H

    # -- what the master calls -------------------------------------------------------
    def step(self, master: Master, t: float, h: float) -> None:
        """One step of the wrapped policy (no error control)."""
        self.base.step(master, t, h)

    def advance(self, master: Master, now: int, limit: int) -> int:
        """Step from tick ``now`` to an accepted tick in ``(now, limit]``; return it."""
        from .master import to_seconds

        if self._signals is None:
            self._signals = self._bind(master)
        events = master.events
        rejected = False
        snapshot: _Snapshot | None = None  # taken once: a state survives many restores
        try:
            while True:
                earliest = events.earliest()
                limit = min(limit, earliest) if earliest is not None else limit
                size, truncated = self._size(limit - now)
                if size < 2:  # one tick cannot be halved: take it as it is
                    self.base.step(master, to_seconds(now), to_seconds(size))
                    self.history.append(Attempt(now, size, 0.0, "accepted"))
                    return now + size
                if snapshot is None:
                    snapshot = _Snapshot(master)
                self.base.step(master, to_seconds(now), to_seconds(size))
                big = self._big = self._values()
                snapshot.restore()
                half = size // 2
                self.base.step(master, to_seconds(now), to_seconds(half))
                events.collect(now + half)
                earliest = events.earliest()
                if earliest is not None and earliest < now + size:
                    # An event announced at the midpoint lies inside: end on it instead.
                    self.history.append(Attempt(now, size, math.nan, "event"))
                    snapshot.restore()
                    continue
                self.base.step(master, to_seconds(now + half), to_seconds(size - half))
                error = self.error_norm(self._values(), big)
                if error <= 1.0:
                    self.history.append(Attempt(now, size, error, "accepted"))
                    self.proposal = self._next(size, error, rejected, truncated)
                    return now + size
                self.history.append(Attempt(now, size, error, "rejected"))
                if size <= self.min_ticks:
                    raise self._min_step_failure(now, size, error)
                snapshot.restore()
                rejected = True
                factor = MAX_SHRINK if not math.isfinite(error) else max(
                    MAX_SHRINK, SAFETY * error ** (-1.0 / (ORDER + 1)))
                self.proposal = max(min(round(size * factor), size - 1), self.min_ticks)
        finally:
            if snapshot is not None:
                snapshot.free()

    def _next(self, size: int, error: float, rejected: bool, truncated: bool) -> int:
        """The step proposed after accepting ``size`` ticks with estimate ``error``:
        the controller's factor, no growth right after a rejection, and a step cut
        short by a limit keeps the pace proposed before it."""
        ceiling = 1.0 if rejected else MAX_GROWTH
        factor = ceiling if error == 0 else min(
            ceiling, max(MAX_SHRINK, SAFETY * error ** (-1.0 / (ORDER + 1))))
        grown = round(size * factor)
        if truncated and not rejected:
            grown = max(grown, self.proposal)
        return min(max(grown, self.min_ticks), self.max_ticks)

    def statistics(self) -> dict[str, Any]:
        """What the run summary and run record state about the stepping."""
        from .master import to_seconds

        accepted = [a.size for a in self.history if a.outcome == "accepted"]
        return {
            "tolerance": self.tolerance,
            "min_step_limit": self.limits.minimum, "max_step_limit": self.limits.maximum,
            "initial_step": self.limits.initial,
            "accepted": len(accepted),
            "rejected": sum(a.outcome == "rejected" for a in self.history),
            "event_retries": sum(a.outcome == "event" for a in self.history),
            "min_step": to_seconds(min(accepted)) if accepted else None,
            "max_step": to_seconds(max(accepted)) if accepted else None,
        }

    # -- the estimate ---------------------------------------------------------------
    def error_norm(self, small: list[float], big: list[float]) -> float:
        """Weighted RMS of ``small - big`` in units of the tolerance (NaN -> inf)."""
        if not small:
            return 0.0
        error = math.sqrt(sum(self._terms(small, big)) / len(small))
        return error if math.isfinite(error) else math.inf

    def _terms(self, small: list[float], big: list[float]) -> list[float]:
        """Squared weighted differences, one per compared output."""
        tolerance = self.tolerance
        terms = []
        for a, b, nominal in zip(small, big, self._nominal_list, strict=True):
            scale = tolerance * (nominal + max(abs(a), abs(b)))
            # q * q, not q ** 2: a product overflows to inf, a power raises; a scale that
            # underflowed to 0 (a tiny declared nominal) makes any difference infinite.
            quotient = (a - b) / scale if scale > 0 else (0.0 if a == b else math.inf)
            terms.append(quotient * quotient)
        return terms

    def _bind(self, master: Master) -> list[tuple[Any, list[int]]]:
        """The compared signals: every continuous Real output read (connected or not:
        see the module docstring), but event announcements, as (read buffer, indices)
        per component."""
        signals = []
        for name, slave in master.slaves.items():
            if not callable(getattr(slave, "get_state", None)):
                raise UsageError(f"--tolerance: component '{name}' cannot save and restore "
                                 "its state")
            variables = master.system.components[name].variables
            indices = []
            for index, output in enumerate(slave.read_names.get("Real", [])):
                var = variables.get(output)
                if is_event_output(output) or (
                        var is not None and var.variability not in (None, "continuous")):
                    continue
                indices.append(index)
                self._names.append((name, output))
                self._nominal_list.append(self._nominal(var, name, output))
            if indices:
                signals.append((slave.read["Real"].values, indices))
        return signals

    def _nominal(self, var: Any, component: str, variable: str) -> float:
        """The variable's FMI ``nominal`` (or the caller's), 1 when absent or not
        positive: the absolute tolerance of the signal is TOL times it."""
        nominal = self.nominals.get((component, variable), getattr(var, "nominal", None))
        try:
            value = abs(float(nominal)) if nominal is not None else 1.0
        except (TypeError, ValueError):
            value = 1.0
        return value if math.isfinite(value) and value > 0 else 1.0

    def _values(self) -> list[float]:
        assert self._signals is not None
        return [float(values[i]) for values, indices in self._signals for i in indices]

    def _size(self, remaining: int) -> tuple[int, bool]:
        """The step to try [ticks] and whether the limit cut it: the proposal, the whole
        remainder when it fits, or half of a remainder under two proposals (no sliver)."""
        size = self.proposal
        if remaining <= size:
            return remaining, True
        if remaining < 2 * size:
            return max((remaining + 1) // 2, min(remaining, self.min_ticks)), True
        return size, False

    def _min_step_failure(self, now: int, size: int, error: float) -> SimulationError:
        """The run fails: the estimate exceeds TOL at the minimum step; named after
        the coupling input with the largest weighted difference."""
        from .master import to_seconds

        terms = self._terms(self._values(), self._big)
        worst = max(range(len(terms)), key=lambda i: (math.isnan(terms[i]), terms[i]),
                    default=None)
        component, variable = self._names[worst] if worst is not None else ("(system)", "")
        return SimulationError(
            component, to_seconds(now),
            f"coupling error estimate {error:.3g} times --tolerance {self.tolerance:g} "
            f"at the minimum step {to_seconds(size):.9g} s (largest on output "
            f"'{variable}'); loosen --tolerance or lower --min-step")
