"""The result checker: a result against a reference within tolerance bands.

:mod:`.tables` reads the CSV files, :mod:`.tolerances` the bands (the cross-check
``.opt`` file and the overrides), :mod:`.compare` compares them column by column,
:mod:`.report` and :mod:`.plot` show the outcome (docs/compare.md).
"""

from .compare import RANGE_FLOOR, TIME_MATCH, ColumnComparison, Comparison, compare
from .plot import plot_comparison
from .report import WORST_SHOWN, comparison_verdict, format_comparison, worst_lines
from .tables import Table, read_table
from .tolerances import (
    DEFAULT_ATOL,
    DEFAULT_RANGE_TOL,
    DEFAULT_RTOL,
    Tolerance,
    ToleranceFile,
    parse_tolerance_override,
    read_tolerance_file,
    resolve_tolerances,
    tolerance_file_beside,
)

__all__ = [
    "compare", "Comparison", "ColumnComparison", "Table", "read_table", "Tolerance",
    "ToleranceFile", "read_tolerance_file", "tolerance_file_beside",
    "parse_tolerance_override", "resolve_tolerances", "format_comparison", "worst_lines",
    "comparison_verdict", "plot_comparison", "DEFAULT_RTOL", "DEFAULT_ATOL", "DEFAULT_RANGE_TOL",
    "TIME_MATCH", "RANGE_FLOOR", "WORST_SHOWN",
]
