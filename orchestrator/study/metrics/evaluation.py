"""Evaluating metrics and conditions on a run's time series (piecewise-linear
signals: reductions integrate, interpolate and find crossings exactly)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from ...errors import UsageError, did_you_mean, one_line
from .checks import (
    quantity,
    slack,
)
from .language import (
    CONDITION,
    MAX_LENGTH,
    SCALAR,
    Arithmetic,
    Call,
    Column,
    Compare,
    Logic,
    Metric,
    Name,
    Negate,
    Node,
    Number,
    Parser,
    children,
    node_kind,
    render_unit,
)


# --------------------------------------------------------------------------- evaluation
class _NotCovered(Exception):
    """The run does not cover a window or time the metric reads (the value is NaN)."""


class _Data:
    def __init__(self, time: np.ndarray, columns: Mapping[str, np.ndarray]) -> None:
        self.time = np.asarray(time, dtype=float)
        self.columns = columns
        self.cache: dict[str, np.ndarray] = {}

    def column(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        if name not in self.cache:
            self.cache[name] = np.asarray(self.columns[name], dtype=float)
        return self.cache[name]


def _interp(t: np.ndarray, times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation at ``t`` (inside ``times``); a sample time gives its sample
    exactly (a NaN in a neighbouring sample does not leak into it)."""
    t = np.atleast_1d(t)
    right = np.minimum(np.searchsorted(times, t), len(times) - 1)
    exact = times[right] == t
    # Not exact: times[left] < t < times[right] (searchsorted finds the first time >= t),
    # so the span is positive; exact: the span may be 0 and ``between`` is not used.
    left = np.maximum(right - 1, 0)
    with np.errstate(invalid="ignore", over="ignore"):  # 0/0 where exact; huge values
        fraction = (t - times[left]) / (times[right] - times[left])
        between = values[left] + (values[right] - values[left]) * fraction
    return np.where(exact, values[right], between)


def _resolve(data: _Data, window: tuple[float | None, float | None] | None
             ) -> tuple[float, float]:
    time = data.time
    if len(time) == 0:
        raise _NotCovered("the run has no samples")
    first, last = float(time[0]), float(time[-1])
    start, end = window if window is not None else (None, None)
    start = first if start is None else start
    end = last if end is None else end
    if (start < first - slack(first) or end > last + slack(last)
            or start > last + slack(last) or end < first - slack(first)):
        raise _NotCovered(f"window {start:g}:{end:g} s is not inside the run "
                          f"({first:g} to {last:g} s)")
    return max(start, first), min(end, last)


def _windowed(data: _Data, values: np.ndarray, start: float, end: float
              ) -> tuple[np.ndarray, np.ndarray]:
    """Times and values of the piecewise-linear signal on [start, end]: the samples inside
    plus the interpolated values at the ends that fall between samples."""
    time = data.time
    inside = (time >= start) & (time <= end)
    times, vals = time[inside], values[inside]
    if len(times) == 0 or times[0] > start:
        times = np.concatenate(([start], times))
        vals = np.concatenate((_interp(start, time, values), vals))
    if times[-1] < end:
        times = np.concatenate((times, [end]))
        vals = np.concatenate((vals, _interp(end, time, values)))
    return times, vals


def _signal(data: _Data, node: Node) -> np.ndarray | float:
    """Value of an elementwise expression: an array on the time grid, or one float."""
    if isinstance(node, Number):
        return node.value
    if isinstance(node, (Column, Name)):
        return data.column(node.name)
    if isinstance(node, Negate):
        return -_signal(data, node.operand)
    if isinstance(node, Arithmetic):
        left, right = _signal(data, node.left), _signal(data, node.right)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if node.operator == "+":
                return left + right
            if node.operator == "-":
                return left - right
            if node.operator == "*":
                return left * right
            return np.divide(left, right)  # IEEE also for two floats: 1/0 is inf
    if isinstance(node, Call):
        if node.function == "abs":
            return abs(_signal(data, node.arguments[0]))
        return _reduce(data, node)
    raise TypeError(f"not a number: {node!r}")  # pragma: no cover - checked by the parser


def _full(data: _Data, value: np.ndarray | float) -> np.ndarray:
    if isinstance(value, np.ndarray):
        return value
    return np.full(len(data.time), float(value))


def _reduce(data: _Data, node: Call) -> float:
    function = node.function
    if function == "at":
        assert node.at_time is not None
        t = node.at_time
        values = _full(data, _signal(data, node.arguments[0]))
        point = _resolve_point(data, t)
        return float(_interp(point, data.time, values)[0])
    start, end = _resolve(data, node.window)
    if function in ("duration", "first_time", "settle_time"):
        return _condition_reduce(data, node, start, end)
    values = _full(data, _signal(data, node.arguments[0]))
    times, vals = _windowed(data, values, start, end)
    if np.isnan(vals).any():
        return math.nan
    if function == "max":
        return float(vals.max())
    if function == "min":
        return float(vals.min())
    if function == "range":
        return float(vals.max() - vals.min())
    if function == "final":
        return float(vals[-1])
    steps = np.diff(times)
    length = end - start
    if function == "integral":
        return float(np.sum(steps * (vals[:-1] + vals[1:]) / 2))
    if function == "mean":
        if length == 0:
            return float(vals[0])
        return float(np.sum(steps * (vals[:-1] + vals[1:]) / 2) / length)
    if function == "rms":
        if length == 0:
            return float(abs(vals[0]))
        a, b = vals[:-1], vals[1:]
        # Exact integral of the square of the straight line between two samples.
        return float(math.sqrt(np.sum(steps * (a * a + a * b + b * b) / 3) / length))
    raise TypeError(f"unknown reduction {function}")  # pragma: no cover


def _resolve_point(data: _Data, t: float) -> float:
    time = data.time
    if len(time) == 0:
        raise _NotCovered("the run has no samples")
    first, last = float(time[0]), float(time[-1])
    if t < first - slack(first) or t > last + slack(last):
        raise _NotCovered(f"time {t:g} s is not inside the run ({first:g} to {last:g} s)")
    return min(max(t, first), last)


def _comparisons(node: Node, found: list[Compare]) -> None:
    if isinstance(node, Compare):
        found.append(node)
    elif isinstance(node, Logic):
        for operand in node.operands:
            _comparisons(operand, found)


def _truth(node: Node, margins: dict[int, np.ndarray]) -> np.ndarray:
    if isinstance(node, Compare):
        margin = margins[id(node)]
        if node.operator == ">":
            return margin > 0
        if node.operator == ">=":
            return margin >= 0
        if node.operator == "<":
            return margin < 0
        return margin <= 0
    assert isinstance(node, Logic)
    parts = [_truth(operand, margins) for operand in node.operands]
    if node.operator == "not":
        return ~parts[0]
    if node.operator == "and":
        return np.logical_and.reduce(parts)
    return np.logical_or.reduce(parts)


def _condition_reduce(data: _Data, node: Call, start: float, end: float) -> float:
    """duration / first_time / settle_time of a condition on [start, end], exactly for
    piecewise-linear signals.

    Each comparison ``a OP b`` is the sign of its margin ``a - b``, a straight line
    between samples. The window grid is refined by every margin's zero crossing, so that
    no margin changes sign inside a sub-interval: the condition is then known exactly at
    each grid point and (from the mid-point) on each open sub-interval.
    """
    condition = node.arguments[0]
    comparisons: list[Compare] = []
    _comparisons(condition, comparisons)
    windowed: list[np.ndarray] = []
    crossings: list[np.ndarray] = []
    for comparison in comparisons:
        margin = _full(data, _signal(data, comparison.left)) - \
            _full(data, _signal(data, comparison.right))
        times, vals = _windowed(data, margin, start, end)
        if np.isnan(vals).any():
            return math.nan
        a, b = vals[:-1], vals[1:]
        steps = np.diff(times)
        change = (((a < 0) & (b > 0)) | ((a > 0) & (b < 0))) & (steps > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            crossings.append((times[:-1] + steps * a / (a - b))[change])
        windowed.append(vals)
    # The grid: the window's points (a repeated sample time stays repeated) and every
    # crossing, in time order.
    points = np.concatenate([times, *crossings])
    order = np.argsort(points, kind="stable")
    grid = points[order]
    at_points: dict[int, np.ndarray] = {}
    at_middles: dict[int, np.ndarray] = {}
    offset = len(times)
    for own, comparison in enumerate(comparisons):
        vals = windowed[own]
        values = np.concatenate([vals, *(_interp(c, times, vals) for c in crossings)])
        first = offset + sum(len(c) for c in crossings[:own])
        values[first:first + len(crossings[own])] = 0.0  # exactly zero where it crosses
        values = values[order]
        at_points[id(comparison)] = values
        at_middles[id(comparison)] = values[:-1] + values[1:]  # twice the mid-point value
    holds_at = _truth(condition, at_points)
    holds_between = _truth(condition, at_middles)
    widths = np.diff(grid)
    real = widths > 0  # a repeated time is a point, not an interval
    if node.function == "duration":
        return float(np.sum(widths[holds_between & real]))
    if node.function == "first_time":
        candidates = np.concatenate((grid[holds_at], grid[:-1][holds_between & real]))
        return float(candidates.min()) if len(candidates) else math.nan
    # settle_time: the end of the last span where the condition fails.
    if not holds_at[-1]:
        return math.nan
    failing = np.concatenate((grid[~holds_at], grid[1:][~holds_between & real]))
    return float(failing.max()) if len(failing) else float(grid[0])


def evaluate(metrics: Sequence[Metric], time: np.ndarray, columns: Mapping[str, np.ndarray],
             units: Mapping[str, str | None], *, problems: list[str] | None = None
             ) -> dict[str, tuple[float, str | None]]:
    """Value and unit of each metric on one run.

    Parameters
    ----------
    metrics : sequence of Metric
    time : numpy.ndarray
        The run's result times [s], non-decreasing.
    columns : mapping
        Result column -> values at ``time`` (at least the columns the metrics read).
    units : mapping
        Result column -> unit (``None`` or missing: no unit).
    problems : list of str, optional
        Receives one line per metric that is NaN because the run does not cover a window
        or time it reads (a run that ended early), naming the metric.

    Returns
    -------
    dict
        Metric name -> (value, unit of the value or ``None``). The value is NaN when a
        NaN lies in a window it reads, a condition never holds (``first_time``,
        ``settle_time``) or the run does not cover its window.

    Raises
    ------
    UsageError
        A metric reads a column the run does not have, or mixes incompatible units
        (:func:`check_metrics` finds both before a sweep starts).
    """
    data = _Data(time, columns)
    results: dict[str, tuple[float, str | None]] = {}
    for metric in metrics:
        for column in sorted(metric.columns()):
            if column not in columns:
                raise metric._fail(f"unknown column '{column}' (not in this run's results)")
        unit = render_unit(quantity(metric, metric.tree, units).unit)
        try:
            value = _signal(data, metric.tree)
        except _NotCovered as exc:
            if problems is not None:
                problems.append(f"{metric.source}: metric '{metric.name}' is NaN: {exc}")
            value = math.nan
        results[metric.name] = (float(value), unit)
    return results


# --------------------------------------------------------------------------- case values
def parse_arithmetic(expression: str, fail: Callable[[str], UsageError]) -> Node:
    """An arithmetic expression on a sweep case's values (derived values): numbers,
    case values' names (``T``), ``INSTANCE.VARIABLE`` values of the case, ``+ - * /``
    and parentheses. Reductions, conditions and ``time`` are refused (there is no
    time series yet); ``fail(problem)`` makes the error to raise."""
    if not expression.strip():
        raise fail("the expression is empty")
    if len(expression) > MAX_LENGTH:
        raise fail(f"the expression is longer than {MAX_LENGTH} characters")
    tree = Parser(expression, fail, lambda name: Name(name, name)).parse()
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, (Call, Compare, Logic)) or (
                isinstance(node, Column) and node.name == "time"):
            raise fail(f"'{node.text}' is not arithmetic on the case's values "
                       "(numbers, names, + - * / and parentheses)")
        if isinstance(node, Number) and node.unit is not None:
            raise fail(f"'{node.text}': a derived value is written in the variable's "
                       "own unit, without [unit]")
        stack.extend(children(node))
    return tree


def arithmetic_names(tree: Node) -> list[str]:
    """The case values a :func:`parse_arithmetic` tree reads, in order of appearance."""
    found: list[str] = []
    stack = [tree]
    while stack:
        node = stack.pop(0)
        if isinstance(node, (Name, Column)) and node.name not in found:
            found.append(node.name)
        stack[:0] = list(children(node))
    return found


def arithmetic_value(tree: Node, values: Mapping[str, float]) -> float:
    """The value of a :func:`parse_arithmetic` tree given every name it reads (the
    metrics' own arithmetic, IEEE division included, on one value per name)."""
    return float(_signal(_Data(np.zeros(0), values), tree))


# --------------------------------------------------------------------------- conditions
def parse_condition(expression: str, where: str = "--fail-if",
                    definitions: Sequence[Metric] = ()) -> Metric:
    """A user verdict: a condition on one run that, when it holds, fails the run.

    ``expression`` is a condition of the metric language whose comparisons compare
    numbers (reductions, constants, the ``definitions``' names), e.g.
    ``max(abs(drive.U)) >= 24[V]`` or ``clipped > 0`` with
    ``clipped`` a metric of ``definitions`` (its expression stands in for
    its name). Returned as a :class:`Metric` named after the expression.

    Raises
    ------
    UsageError
        Bad syntax, not a condition, or a comparison of signals over time (say which
        value of the signal: ``max(x) > 1``, ``duration(x > 1) > 0``).
    """
    expression = one_line(expression).strip()
    metric = Metric(expression, expression, where)

    def fail(problem: str) -> UsageError:
        return UsageError(f"{where} '{expression}': {problem}")

    if not expression:
        raise fail("the condition is empty")
    if len(expression) > MAX_LENGTH:
        raise fail(f"the condition is longer than {MAX_LENGTH} characters")
    known = {m.name: m for m in definitions}
    unknown: list[str] = []

    def name(text: str) -> Node | None:
        found = known.get(text)
        if found is None or found.tree is None:
            unknown.append(text)
            return None
        return dataclasses.replace(found.tree, text=text)  # shown by its name

    try:
        tree = Parser(expression, fail, name).parse()
    except UsageError as err:
        hint = did_you_mean(unknown[-1], known) if unknown else ""
        raise UsageError(f"{err}{hint}") from None
    if node_kind(tree) != CONDITION:
        raise fail(f"'{expression}' is a {node_kind(tree)}, not a condition: compare it, "
                   "e.g. max(x) > 1")
    comparisons: list[Compare] = []
    _comparisons(tree, comparisons)
    for comparison in comparisons:
        for side in (comparison.left, comparison.right):
            if node_kind(side) != SCALAR:
                raise fail(f"'{side.text}' in '{comparison.text}' is a signal over time: "
                           "say which of its values, e.g. max(...), final(...) or "
                           "duration(... > ...) > 0")
    return dataclasses.replace(metric, tree=tree)


def _decide(data: _Data, node: Node, shown: list[str], units: Mapping[str, str | None]
            ) -> bool | None:
    """Whether condition ``node`` holds on the run (None: a value is NaN); the values
    compared are appended to ``shown`` as ``TEXT = VALUE UNIT``."""
    if isinstance(node, Compare):
        sides = []
        for side in (node.left, node.right):
            value = float(_signal(data, side))
            sides.append(value)
            if not isinstance(side, Number):
                unit = render_unit(quantity(Metric("", ""), side, units).unit)
                shown.append(f"{side.text} = {value:.6g}{' ' + unit if unit else ''}")
        left, right = sides
        if math.isnan(left) or math.isnan(right):
            return None
        return {"<": left < right, "<=": left <= right, ">": left > right,
                ">=": left >= right}[node.operator]
    assert isinstance(node, Logic)
    parts = [_decide(data, operand, shown, units) for operand in node.operands]
    if any(part is None for part in parts):
        return None
    if node.operator == "not":
        return not parts[0]
    return all(parts) if node.operator == "and" else any(parts)


def judge(conditions: Sequence[Metric], time: np.ndarray, columns: Mapping[str, np.ndarray],
          units: Mapping[str, str | None]) -> list[str]:
    """The reasons a run fails its user verdict: one line per condition of
    ``conditions`` (:func:`parse_condition`) that holds on the run, or that cannot be
    decided (a NaN: the run ended early, a window it does not cover, ``first_time`` of a
    condition that never holds); empty when the run passes every condition."""
    data = _Data(time, columns)
    reasons = []
    for condition in conditions:
        shown: list[str] = []
        try:
            holds = _decide(data, condition.tree, shown, units)
        except _NotCovered as exc:
            holds, shown = None, [str(exc)]
        values = f" ({'; '.join(shown)})" if shown else ""
        if holds is None:
            reasons.append(f"{condition.source} '{condition.expression}' cannot be decided"
                           f" (a value is NaN){values}")
        elif holds:
            reasons.append(f"{condition.source} '{condition.expression}' holds{values}")
    return reasons


