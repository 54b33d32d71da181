"""Summary metrics of a run: a small, safe expression language over its result columns.

A metric is ``NAME=EXPR``: ``EXPR`` reduces the run's time series to one number with a
unit, e.g. ``peak_U=max(abs(drive.U), window=5:10)``. The language, each function's
exact definition and unit, windows, NaN and errors are documented in docs/metrics.md.

Why a hand-written parser rather than ``ast.parse(mode="eval")`` with a whitelist: the
grammar is a dozen rules, and every construct it accepts is written here, so nothing
(attribute access, subscripts, lambdas, comprehensions, calls of arbitrary names) needs to
be refused after the fact; and the notation the metrics need is not Python: a column is
``INSTANCE.VARIABLE`` (a Python attribute access), an instance name may start with a
digit, a window is ``window=5:10`` (a slice outside a subscript is a syntax error in
Python) and a constant may carry a unit, ``24[V]``. Nothing is ever evaluated as code:
the parser builds a tree of the node classes below and the evaluator walks it with numpy.

Signals are the result columns, sampled at the result times and taken as the straight
line between samples (the meaning of a result file). Every elementwise expression is
computed at the samples; reductions integrate, interpolate and find crossings on that
piecewise-linear signal exactly.
"""

from .checks import (
    check_metrics,
    outside_run,
    result_units,
)
from .definitions import (
    MetricSet,
    choose_metric_set,
    fit_to_run,
    parse_metric,
    parse_metrics,
    read_metric_file,
)
from .evaluation import (
    arithmetic_names,
    arithmetic_value,
    evaluate,
    judge,
    parse_arithmetic,
    parse_condition,
)
from .language import (
    FUNCTIONS,
    MAX_DEPTH,
    MAX_LENGTH,
    MAX_METRIC_FILE_BYTES,
    Metric,
)

__all__ = [
    "Metric",
    "parse_metric",
    "parse_metrics",
    "read_metric_file",
    "evaluate",
    "check_metrics",
    "result_units",
    "FUNCTIONS",
    "MetricSet",
    "choose_metric_set",
    "fit_to_run",
    "outside_run",
    "judge",
    "parse_condition",
    "parse_arithmetic",
    "arithmetic_names",
    "arithmetic_value",
    "MAX_DEPTH",
    "MAX_LENGTH",
    "MAX_METRIC_FILE_BYTES",
]
