"""Checks of metrics against a run before it starts: columns, units, windows."""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence

from ...errors import did_you_mean
from .language import (
    SECOND,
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
    Quantity,
    combine,
    parse_unit,
    render_unit,
    same_unit,
)


# --------------------------------------------------------------------------- units check
def quantity(metric: Metric, node: Node, units: Mapping[str, str | None]) -> Quantity:
    """Unit of ``node`` given the column units; incompatible units raise UsageError."""
    if isinstance(node, Number):
        return Quantity(node.unit or (), adapts=node.unit is None)
    if isinstance(node, Name):
        return Quantity((), adapts=True)
    if isinstance(node, Column):
        return Quantity(SECOND if node.name == "time" else parse_unit(units.get(node.name)))
    if isinstance(node, Negate):
        return quantity(metric, node.operand, units)
    if isinstance(node, (Arithmetic, Compare)):
        left = quantity(metric, node.left, units)
        right = quantity(metric, node.right, units)
        if isinstance(node, Arithmetic) and node.operator in ("*", "/"):
            sign = 1 if node.operator == "*" else -1
            return Quantity(combine(left.unit, right.unit, sign), left.adapts and right.adapts)
        if left.adapts:
            return right
        if right.adapts or same_unit(left.unit, right.unit):
            return left
        what = "compares" if isinstance(node, Compare) else "adds or subtracts"
        raise metric._fail(
            f"'{node.text}' {what} {render_unit(left.unit) or 'a plain number'} "
            f"('{node.left.text}') and {render_unit(right.unit) or 'a plain number'} "
            f"('{node.right.text}')")
    if isinstance(node, Logic):
        for operand in node.operands:
            quantity(metric, operand, units)
        return Quantity(())
    if isinstance(node, Call):
        inner = [quantity(metric, argument, units) for argument in node.arguments]
        if node.function in ("duration", "first_time", "settle_time"):
            return Quantity(SECOND)
        if node.function == "integral":
            return Quantity(combine(inner[0].unit, SECOND, 1))
        # abs, max, min, range, final, at, mean, rms: the argument's unit (a bare
        # number stays bare: max(3) + x has the unit of x).
        return inner[0]
    raise TypeError(f"unknown node {node!r}")  # pragma: no cover - the parser makes no other


def result_units(metrics: Sequence[Metric], units: Mapping[str, str | None]
                 ) -> dict[str, str | None]:
    """Unit of each metric's value (``None``: a plain number) given the column units."""
    return {m.name: render_unit(quantity(m, m.tree, units).unit) for m in metrics}


def check_metrics(metrics: Sequence[Metric], available_columns: Mapping[str, str | None], *,
                  start_time: float | None = None, stop_time: float | None = None,
                  text_columns: Collection[str] = ()) -> None:
    """Check metrics against a system's result columns before a sweep starts.

    Parameters
    ----------
    metrics : sequence of Metric
    available_columns : mapping
        Result column (``INSTANCE.VARIABLE``) -> its unit (``None`` without one).
    start_time, stop_time : float, optional
        The run's time span [s]; when given, a window or ``at`` time outside it is an
        error here (otherwise the metric is NaN in each case, with a note).
    text_columns : collection of str
        The columns of ``available_columns`` that hold text (FMI String outputs): a
        metric computes with numbers, so reading one is an error here rather than in
        every case.

    Raises
    ------
    UsageError
        An unknown column or one of text, incompatible units, a window outside the run:
        one line naming the source, the metric and the column or part.
    """
    for metric in metrics:
        for column in sorted(metric.columns()):
            if column not in available_columns:
                hint = did_you_mean(column, available_columns)
                raise metric._fail(f"unknown column '{column}'{hint}")
            if column in text_columns:
                raise metric._fail(f"column '{column}' holds text (an FMI String output); "
                                   "a metric computes with numbers")
        quantity(metric, metric.tree, available_columns)
        bound = outside_run(metric, start_time, stop_time)
        if bound is not None:
            raise metric._fail(f"time {bound:g} s is outside the run "
                               f"({_fmt(start_time)} to {_fmt(stop_time)} s)")


def outside_run(metric: Metric, start_time: float | None, stop_time: float | None
                ) -> float | None:
    """The first window bound or ``at`` time [s] of ``metric`` outside the run's span
    ``start_time`` to ``stop_time`` [s] (either None: unbounded on that side); None when
    the run covers every time the metric reads."""
    for low, high in metric.windows():
        for bound in (low, high):
            if bound is not None and (
                    (start_time is not None and bound < start_time - slack(start_time))
                    or (stop_time is not None and bound > stop_time + slack(stop_time))):
                return bound
    return None


def _fmt(value: float | None) -> str:
    return "?" if value is None else f"{value:g}"


def slack(t: float) -> float:
    """Tolerance on the run's end times: result times carry rounding of the time grid."""
    return 1e-9 * max(1.0, abs(t))


