"""Via-point trajectory planner of the arm2 robot: equations only, no FMI.

Every pair of consecutive via points ``(t_k, q_k)``, ``(t_k+1, q_k+1)`` is joined by a
rest-to-rest segment: velocity and acceleration are zero at both via points. With
``T = t_k+1 - t_k``, ``s = (t - t_k) / T`` and ``Δ = q_k+1 - q_k``:

* order 5 (quintic, the paper's eq. (24) with the coefficients of eq. (28)):
  ``q = q_k + Δ (10 s³ - 15 s⁴ + 6 s⁵)``;
* order 3 (cubic, the paper's comparison baseline):
  ``q = q_k + Δ (3 s² - 2 s³)``; the velocity is zero at the via points but the
  acceleration jumps there.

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
        if k is None:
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

    def next_event(self, t: float) -> float | None:
        """Next segment boundary strictly after ``t`` [s], see :func:`next_boundary`."""
        return next_boundary(self.times, t)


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
