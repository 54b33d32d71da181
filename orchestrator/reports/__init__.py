"""Interactive HTML reports of runs, comparisons and sweeps (docs/reports.md).

    orchestrate run SYSTEM --report run.html
    orchestrate compare results.csv reference.csv --report compare.html
    orchestrate sweep SYSTEM -o DIR            # DIR/report.html (--report, --no-report)

In Python: ``simulate(..., report=...)``, ``compare(..., report=...)``,
``sweep(..., report=...)``; ``save_report(path)`` of a :class:`SimulationResult`,
a :class:`~orchestrator.check.compare.Comparison` and a :class:`SweepTable`; a notebook
shows each of them as its report (``_repr_html_``).

Each report is one self-contained ``.html`` file (plotly.js and the data inline, no
network needed): :mod:`.page` builds the page, :mod:`.timeseries` the run report,
:mod:`.compare` the comparison report and :mod:`.sweep` the sweep report.
"""

from __future__ import annotations

from .compare import comparison_report_html, write_comparison_report
from .page import SUFFIXES, check_report_path, inline_frame
from .timeseries import run_report_html, write_recorded_report, write_run_report

#: The sweep report's name in the sweep's folder.
REPORT_NAME = "report.html"

__all__ = ["REPORT_NAME", "SUFFIXES", "SweepTable", "check_report_path", "comparison_report_html",
           "inline_frame", "run_report_html", "sweep_report_html", "write_comparison_report",
           "write_recorded_report", "write_run_report", "write_sweep_report"]


def __getattr__(name: str):  # the sweep part imports pandas: only when asked for
    if name in ("SweepTable", "sweep_report_html", "write_sweep_report"):
        from . import sweep

        return getattr(sweep, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
