"""Via-point trajectory planner of the arm2 robot: equations only, no FMI.

Every pair of consecutive via points ``(t_k, q_k)``, ``(t_k+1, q_k+1)`` is joined by a
rest-to-rest segment: velocity and acceleration are zero at both via points. With
``T = t_k+1 - t_k``, ``s = (t - t_k) / T`` and ``Δ = q_k+1 - q_k``:

* order 5 (quintic, the paper's eq. (24) with the coefficients of eq. (28)):
  ``q = q_k + Δ (10 s³ - 15 s⁴ + 6 s⁵)``;
* order 3 (cubic, the paper's comparison baseline):
  ``q = q_k + Δ (3 s² - 2 s³)``; the velocity is zero at the via points but the
  acceleration jumps there.

A third profile is jerk-limited (an S-curve, :class:`SCurve` and
:meth:`ViaPlan.jerk_limited`): every segment is the time-optimal rest-to-rest motion
of the normalised path s: 0 → 1 under limits on speed, acceleration and jerk, all
joints moving along it together (q = q_k + Δ s(t)), so they finish together and each
holds its own limits; the segment either lasts as the via table says (which must be
long enough) or as short as the limits allow.

Before the first via time and after the last the position is held (all derivatives
zero). At a via point the planner is right-continuous: it reports the segment that
*starts* there (this matters only for the jerk, and for the cubic's acceleration).
Time instants closer than :func:`time_tolerance` count as equal, so a master whose
communication time is a rounding error away from a via time still lands on it.

Only the standard library is used: the FMU must load without numpy/scipy.
"""

from __future__ import annotations

import bisect
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

#: Polynomial orders the planner supports.
ORDERS = (3, 5)
#: Profiles: 0 the polynomial of ``order``, 1 jerk-limited (S-curve).
POLYNOMIAL, JERK_LIMITED = 0, 1

_SEPARATORS = re.compile(r"[\s,]+")


def time_tolerance(t: float) -> float:
    """Instants within this distance of ``t`` [s] count as ``t`` itself.

    Parameters
    ----------
    t : float
        Time [s].

    Returns
    -------
    float
        ``1e-9 * max(1, |t|)`` [s].
    """
    return 1e-9 * max(1.0, abs(t))


def parse_table(text: str, name: str) -> tuple[float, ...]:
    """Parse a whitespace- or comma-separated list of finite numbers.

    Parameters
    ----------
    text : str
        For example ``"0 5 10 15"`` or ``"0.3155, 0.4655"``.
    name : str
        Parameter name, used as the first word of every error message.

    Returns
    -------
    tuple of float
        The numbers in the order given (an empty text gives an empty tuple).

    Raises
    ------
    ValueError
        An entry is not a number, or is NaN or infinite; the message starts
        with ``name``.
    """
    if not isinstance(text, str):
        raise ValueError(f"{name} = {text!r} is not a string of numbers")
    values = []
    for position, token in enumerate(t for t in _SEPARATORS.split(text.strip()) if t):
        try:
            value = float(token)
        except ValueError:
            raise ValueError(
                f"{name}: entry {position + 1} ({token!r}) is not a number") from None
        if not math.isfinite(value):
            raise ValueError(f"{name}: entry {position + 1} ({token!r}) must be finite")
        values.append(value)
    return tuple(values)


def shape(order: int, s: float) -> tuple[float, float, float, float]:
    """Normalised rest-to-rest blend ``h(s)`` and its derivatives with respect to ``s``.

    Parameters
    ----------
    order : {3, 5}
        Polynomial order.
    s : float
        Normalised time in [0, 1] (dimensionless).

    Returns
    -------
    tuple of float
        ``(h, dh/ds, d²h/ds², d³h/ds³)``; ``h(0) = 0``, ``h(1) = 1``.
    """
    if order == 5:
        return (
            s * s * s * (10.0 + s * (-15.0 + 6.0 * s)),
            s * s * (30.0 + s * (-60.0 + 30.0 * s)),
            s * (60.0 + s * (-180.0 + 120.0 * s)),
            60.0 + s * (-360.0 + 360.0 * s),
        )
    if order == 3:
        return (s * s * (3.0 - 2.0 * s), s * (6.0 - 6.0 * s), 6.0 - 12.0 * s, -12.0)
    raise ValueError(f"order = {order!r} must be 3 or 5")


def shape_higher(order: int, s: float) -> tuple[float, float]:
    """``(d⁴h/ds⁴, d⁵h/ds⁵)`` of :func:`shape`: zero for the cubic, so that a Taylor
    series of the plan to the fifth derivative is exact inside any segment."""
    if order == 5:
        return -360.0 + 720.0 * s, 720.0
    if order == 3:
        return 0.0, 0.0
    raise ValueError(f"order = {order!r} must be 3 or 5")


@dataclass(frozen=True)
class JointState:
    """Planned motion of one axis at one instant.

    Attributes
    ----------
    q : float
        Position [rad or m].
    qd : float
        Velocity [rad/s or m/s].
    qdd : float
        Acceleration [rad/s² or m/s²].
    qddd : float
        Jerk [rad/s³ or m/s³].
    """

    q: float
    qd: float = 0.0
    qdd: float = 0.0
    qddd: float = 0.0


def segment_state(t: float, t0: float, duration: float, q0: float, qf: float,
                  order: int = 5) -> JointState:
    """State of one rest-to-rest segment at time ``t``.

    Parameters
    ----------
    t : float
        Time [s]. Outside the segment ``[t0, t0 + duration]`` the end position is
        held: ``q0`` before it, ``qf`` after it, all derivatives zero.
    t0 : float
        Segment start [s].
    duration : float
        Segment duration ``T`` > 0 [s].
    q0, qf : float
        Start and end positions [rad or m].
    order : {3, 5}
        5: quintic, eq. (24)/(28); 3: cubic baseline.

    Returns
    -------
    JointState
        Position, velocity, acceleration, jerk (units of ``q0`` per s^k).
    """
    if not duration > 0.0:
        raise ValueError(f"duration = {duration!r} must be > 0")
    s = (t - t0) / duration
    if s < 0.0:
        return JointState(q0)
    if s > 1.0:
        return JointState(qf)
    h, h1, h2, h3 = shape(order, s)
    delta = qf - q0
    rate = delta / duration
    return JointState(q0 + delta * h, rate * h1, rate * h2 / duration,
                      rate * h3 / (duration * duration))


def next_boundary(times: Sequence[float], t: float) -> float | None:
    """The first via time strictly after ``t``.

    Parameters
    ----------
    times : sequence of float
        Strictly increasing via times [s].
    t : float
        Current time [s]. A via time within :func:`time_tolerance` of ``t`` counts
        as reached, not as ahead.

    Returns
    -------
    float or None
        The next segment boundary [s], or ``None`` when ``t`` is at or after the
        last via time.
    """
    index = bisect.bisect_right(times, t + time_tolerance(t))
    return times[index] if index < len(times) else None


class SCurve:
    """The time-optimal rest-to-rest motion s: 0 → 1 under |ds/dt| ≤ v, |d²s/dt²| ≤ a,
    |d³s/dt³| ≤ j (limits per unit of the path, all > 0 and finite).

    Seven phases of constant jerk +j, 0, −j, 0, −j, 0, +j: the acceleration rises to its
    peak, holds, falls to zero at the peak speed, which is held (cruise), and the
    mirror image brings the motion to rest. Three regimes, by which limit binds: the
    speed is reached (cruise > 0); the acceleration but not the speed (no cruise,
    v_peak = a/2 (−a/j + sqrt((a/j)² + 4/a))); neither (the acceleration a triangle,
    v_peak = (j/4)^(1/3)). A profile stretched in time by c ≥ 1 is the optimal one of
    the limits v/c, a/c², j/c³ (:meth:`stretched`), so a longer segment keeps every
    limit too.

    Parameters
    ----------
    v, a, j : float
        Limits of speed [1/s], acceleration [1/s²] and jerk [1/s³] of the path.
    """

    def __init__(self, v: float, a: float, j: float) -> None:
        for name, value in (("speed", v), ("acceleration", a), ("jerk", j)):
            if not (value > 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} limit = {value!r} must be finite and > 0")
        self.limits = (v, a, j)
        peak_acc = a if v * j >= a * a else math.sqrt(v * j)
        ramp = peak_acc / j
        hold = v / peak_acc - ramp
        cruise = (1.0 - v * (2.0 * ramp + hold)) / v
        if cruise < 0.0:  # the speed limit is not reached
            cruise = 0.0
            peak = 0.5 * a * (math.sqrt((a / j) ** 2 + 4.0 / a) - a / j)
            if peak >= a * a / j:
                ramp, hold = a / j, peak / a - a / j
            else:
                peak = (j / 4.0) ** (1.0 / 3.0)
                ramp, hold = math.sqrt(peak / j), 0.0
        self.phases = ((ramp, j), (hold, 0.0), (ramp, -j), (cruise, 0.0), (ramp, -j),
                       (hold, 0.0), (ramp, j))
        # (start time, s, ds/dt, d²s/dt²) of every phase, by exact integration.
        starts = []
        t = pos = vel = acc = 0.0
        for duration, jerk in self.phases:
            starts.append((t, pos, vel, acc))
            pos += duration * (vel + duration * (acc / 2.0 + duration * jerk / 6.0))
            vel += duration * (acc + duration * jerk / 2.0)
            acc += duration * jerk
            t += duration
        self.starts = tuple(starts)
        self.duration = t

    def stretched(self, duration: float) -> SCurve:
        """The profile of the same limits lasting ``duration`` [s] >= :attr:`duration`
        (the optimal one of the limits v/c, a/c², j/c³, c = duration / this one's)."""
        c = duration / self.duration
        v, a, j = self.limits
        return SCurve(v / c, a / (c * c), j / (c * c * c))

    def switches(self) -> tuple[float, ...]:
        """Instants [s] from the start, inside the motion, at which the jerk changes
        (each once, ascending; phases of zero duration do not count)."""
        found: list[float] = []
        previous = None
        for (start, _, _, _), (duration, jerk) in zip(self.starts, self.phases):
            if duration <= 0.0:
                continue
            if previous is not None and jerk != previous and 0.0 < start < self.duration:
                found.append(start)
            previous = jerk
        return tuple(found)

    def at(self, t: float) -> tuple[float, float, float, float]:
        """(s, ds/dt, d²s/dt², d³s/dt³) at ``t`` [s] from the start (before: 0; after:
        1, at rest)."""
        if t <= 0.0:
            return 0.0, 0.0, 0.0, 0.0
        if t >= self.duration:
            return 1.0, 0.0, 0.0, 0.0
        index = 0
        for k, (start, _, _, _) in enumerate(self.starts):
            if start <= t and self.phases[k][0] > 0.0:
                index = k
        start, pos, vel, acc = self.starts[index]
        jerk = self.phases[index][1]
        tau = t - start
        return (pos + tau * (vel + tau * (acc / 2.0 + tau * jerk / 6.0)),
                vel + tau * (acc + tau * jerk / 2.0), acc + tau * jerk, jerk)


def path_limits(deltas: Sequence[float], limits: Sequence[tuple[float, float, float]]
                ) -> tuple[float, float, float]:
    """Limits of the normalised path s of a segment whose joints move by ``deltas``
    under their own (v, a, j) ``limits``: each the smallest limit / |Δ| over the moving
    joints, so that |Δ| ds/dt ≤ v and so on for every joint."""
    moving = [(abs(d), lim) for d, lim in zip(deltas, limits, strict=True) if d != 0.0]
    v, a, j = (min(lim[n] / d for d, lim in moving) for n in range(3))
    return v, a, j


@dataclass(frozen=True)
class ViaPlan:
    """Rest-to-rest motion of several axes through a common via-point table.

    Attributes
    ----------
    times : tuple of float
        Strictly increasing via times [s], at least two.
    positions : tuple of tuple of float
        ``positions[axis][k]`` is the axis position at ``times[k]`` [rad or m].
    order : {3, 5}
        5: quintic segments, eq. (24)/(28); 3: cubic segments.

    Raises
    ------
    ValueError
        On an invalid table (the message names the offending part).
    """

    times: tuple[float, ...]
    positions: tuple[tuple[float, ...], ...]
    order: int = 5
    #: Per segment the S-curve of a jerk-limited plan (None: a segment where nothing
    #: moves); empty: the polynomial of ``order``. Made by :meth:`jerk_limited`.
    curves: tuple[SCurve | None, ...] = ()

    @classmethod
    def jerk_limited(cls, times: Sequence[float], positions: Sequence[Sequence[float]],
                     limits: Sequence[tuple[float, float, float]], shortest: bool = False,
                     names: Sequence[str] | None = None) -> ViaPlan:
        """A plan of S-curve segments through the via table.

        Parameters
        ----------
        times : sequence of float
            Via times [s]; with ``shortest`` only the first is used (the start) and a
            segment where nothing moves keeps its duration (a dwell).
        positions : sequence of sequence of float
            ``positions[axis][k]`` [rad or m].
        limits : sequence of (v, a, j)
            Per axis, its speed [unit/s], acceleration [unit/s²] and jerk [unit/s³]
            limits, finite and > 0.
        shortest : bool
            Each moving segment as short as the limits allow (else: as the via table
            says, which must be at least that).
        names : sequence of str, optional
            Axis names for the error messages.

        Raises
        ------
        ValueError
            A limit that is not finite and > 0, or a segment of the via table shorter
            than its limits allow (the message names the segment, its shortest
            feasible duration and the axis that needs it).
        """
        names = list(names) if names is not None else [f"axis {n}" for n in
                                                        range(len(positions))]
        for name, lim in zip(names, limits, strict=True):
            for label, value in zip(("v_max", "a_max", "j_max"), lim):
                if not (value > 0.0 and math.isfinite(value)):
                    raise ValueError(f"{name}.{label} = {value!r} must be finite and > 0")
        plain = cls(tuple(times), tuple(tuple(p) for p in positions), 5)  # validates
        new_times, curves = [plain.times[0]], []
        for k in range(len(plain.times) - 1):
            deltas = [p[k + 1] - p[k] for p in plain.positions]
            table = plain.times[k + 1] - plain.times[k]
            if not any(deltas):
                curves.append(None)
                new_times.append(new_times[-1] + table)
                continue
            curve = SCurve(*path_limits(deltas, limits))
            if shortest:
                duration = curve.duration
            else:
                if table < curve.duration * (1.0 - 1e-12):
                    own = [SCurve(*path_limits([d], [lim])).duration if d else 0.0
                           for d, lim in zip(deltas, limits)]
                    worst = names[own.index(max(own))]
                    raise ValueError(
                        f"via_times: segment {k + 1} ({plain.times[k]:g}-"
                        f"{plain.times[k + 1]:g} s) lasts {table:g} s, shorter than the "
                        f"{curve.duration:.6g} s its limits allow ({worst} needs "
                        f"{max(own):.6g} s alone)")
                duration = table
                curve = curve.stretched(duration)
            curves.append(curve)
            new_times.append(new_times[-1] + duration)
        return cls(tuple(new_times), plain.positions, 5, tuple(curves))

    def __post_init__(self) -> None:
        if self.order not in ORDERS:
            raise ValueError(f"order = {self.order!r} must be 3 (cubic) or 5 (quintic)")
        times = self.times
        if len(times) < 2:
            raise ValueError(f"via_times has {len(times)} point(s); at least 2 are needed")
        if not all(math.isfinite(t) for t in times):
            raise ValueError("via_times must be finite")
        for k in range(1, len(times)):
            if not times[k] > times[k - 1] + time_tolerance(times[k - 1]):
                raise ValueError(
                    f"via_times must be strictly increasing: entry {k + 1} "
                    f"({times[k]!r}) is not greater than entry {k} ({times[k - 1]!r})")
        for axis, values in enumerate(self.positions):
            if len(values) != len(times):
                raise ValueError(f"axis {axis} has {len(values)} via values, "
                                 f"via_times has {len(times)}")
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"axis {axis} via values must be finite")

    @property
    def last_time(self) -> float:
        """Time of the last via point [s]."""
        return self.times[-1]

    def segment(self, t: float) -> int | None:
        """Index ``k`` of the segment ``[times[k], times[k+1])`` active at ``t``.

        Returns ``None`` before the first and from the last via time on (hold).
        Right-continuous with the tolerance of :func:`time_tolerance`.
        """
        index = bisect.bisect_right(self.times, t + time_tolerance(t)) - 1
        if index < 0 or index >= len(self.times) - 1:
            return None
        return index

    def evaluate(self, t: float) -> tuple[JointState, ...]:
        """State of every axis at time ``t`` [s], in the order of :attr:`positions`."""
        flat = self.flat(t)
        return tuple(JointState(*flat[i:i + 4]) for i in range(0, len(flat), 4))

    def flat(self, t: float) -> list[float]:
        """``[q, qd, qdd, qddd]`` of every axis at time ``t`` [s], concatenated.

        Same values as :meth:`evaluate`, without building objects (the FMU's fast
        path): units per axis [rad or m] / s^k.
        """
        k = self.segment(t)
        if k is None:
            column = 0 if t < self.times[0] else -1
            out = []
            for values in self.positions:
                out += (values[column], 0.0, 0.0, 0.0)
            return out
        t0 = self.times[k]
        if self.curves:  # the S-curve of the segment, in time (none: nothing moves)
            curve = self.curves[k]
            h, h1, h2, h3 = (0.0, 0.0, 0.0, 0.0) if curve is None else curve.at(t - t0)
        else:
            duration = self.times[k + 1] - t0
            s = (t - t0) / duration
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            h, h1, h2, h3 = shape(self.order, s)
            h1 /= duration
            h2 /= duration * duration
            h3 /= duration * duration * duration
        out = []
        for values in self.positions:
            q0 = values[k]
            delta = values[k + 1] - q0
            out += (q0 + delta * h, delta * h1, delta * h2, delta * h3)
        return out

    def flat_higher(self, t: float) -> list[float]:
        """``[snap, crackle]`` (4th and 5th derivatives) of every axis at ``t`` [s],
        concatenated; zero outside the plan. Units per axis [rad or m] / s^4, / s^5."""
        k = self.segment(t)
        if k is None or self.curves:  # an S-curve's jerk is piecewise constant
            return [0.0] * (2 * len(self.positions))
        t0 = self.times[k]
        duration = self.times[k + 1] - t0
        s = (t - t0) / duration
        s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        h4, h5 = shape_higher(self.order, s)
        h4 /= duration**4
        h5 /= duration**5
        out = []
        for values in self.positions:
            delta = values[k + 1] - values[k]
            out += (delta * h4, delta * h5)
        return out

    @property
    def events(self) -> tuple[float, ...]:
        """The plan's event instants [s]: the via times and, for a jerk-limited plan,
        every instant inside a segment at which the jerk switches."""
        if not self.curves:
            return self.times
        found = set(self.times)
        for t0, curve in zip(self.times, self.curves):
            if curve is not None:
                found.update(t0 + dt for dt in curve.switches())
        return tuple(sorted(found))

    def next_event(self, t: float) -> float | None:
        """Next event strictly after ``t`` [s] (:attr:`events`, see
        :func:`next_boundary`)."""
        return next_boundary(self.events, t)


def cut_by_stop_time(times: Sequence[float], stop_time: float) -> str | None:
    """Explain how a run that stops at ``stop_time`` cuts the plan, or ``None``.

    The plan is cut when the run ends before the last via point: the final pose of
    the table is then never reached. A stop time at or after the last via point is
    normal (the final pose is held) and gives ``None``.

    Parameters
    ----------
    times : sequence of float
        Strictly increasing via times [s].
    stop_time : float
        End of the run [s].

    Returns
    -------
    str or None
        One sentence naming the via times that are not reached and whether the run
        stops inside a segment (the arm still moving), at a via point, or before
        the first one.
    """
    last = times[-1]
    if stop_time >= last - time_tolerance(last):
        return None
    unreached = [t for t in times if t > stop_time + time_tolerance(stop_time)]
    k = bisect.bisect_right(times, stop_time + time_tolerance(stop_time)) - 1
    if k < 0:
        where = "before the first via point: the planned motion never starts"
    elif stop_time <= times[k] + time_tolerance(times[k]):
        where = f"at the via point {times[k]:.9g} s: the later segments are not run"
    else:
        done = (stop_time - times[k]) / (times[k + 1] - times[k])
        where = (f"inside the segment {times[k]:.9g}-{times[k + 1]:.9g} s, "
                 f"{100.0 * done:.3g} % through it: the arm is still moving")
    listed = ", ".join(f"{t:.9g}" for t in unreached)
    return (f"via table ends at {last:.9g} s, after the stop time {stop_time:.9g} s: "
            f"the run ends {where}; via point(s) at {listed} s not reached")
