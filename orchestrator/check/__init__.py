"""The result checker: a result against a reference within tolerance bands.

:mod:`.tables` reads the CSV files, :mod:`.tolerances` the bands (the cross-check
``.opt`` file and the overrides), :mod:`.compare` compares them column by column,
:mod:`.report` and :mod:`.plot` show the outcome (docs/compare.md).
"""

from .compare import (
    DEFAULT_ATOL,
    DEFAULT_RANGE_TOL,
    DEFAULT_RTOL,
    RANGE_FLOOR,
    TIME_MATCH,
    WORST_SHOWN,
    ColumnComparison,
    Comparison,
    Table,
    Tolerance,
    ToleranceFile,
    compare,
    format_comparison,
    parse_tolerance_override,
    plot_comparison,
    read_table,
    read_tolerance_file,
    resolve_tolerances,
    tolerance_file_beside,
    verdict,
    worst_lines,
)

__all__ = [
    "compare", "Comparison", "ColumnComparison", "Table", "read_table", "Tolerance",
    "ToleranceFile", "read_tolerance_file", "tolerance_file_beside",
    "parse_tolerance_override", "resolve_tolerances", "format_comparison", "worst_lines",
    "verdict", "plot_comparison", "DEFAULT_RTOL", "DEFAULT_ATOL", "DEFAULT_RANGE_TOL",
    "TIME_MATCH", "RANGE_FLOOR", "WORST_SHOWN",
]
