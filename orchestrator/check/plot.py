"""The figure of a comparison: result, reference and band per column."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .compare import Comparison
from .report import compact_number, comparison_verdict


def plot_comparison(comparison: Comparison, path: Path | str) -> Path:
    """One row per column: result and reference (left), deviation and band (right).

    Raises
    ------
    UsageError
        ``path`` cannot be written (see :func:`orchestrator.plotting.check_plot_path`,
        which a caller should also run before comparing).
    """
    from ..plotting import check_plot_path

    check_plot_path(path)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = comparison.columns
    rows = max(len(columns), 1)
    fig, axes = plt.subplots(rows, 2, figsize=(11, 2.2 * rows), squeeze=False,
                             sharex=True, layout="constrained")
    for (value_axis, deviation_axis), col in zip(axes, columns):
        unit = f" [{col.unit}]" if col.unit else ""
        reference, result = comparison.reference_table, comparison.result_table
        if reference is not None and result is not None:  # every row, jumps included
            inside = (result.time >= reference.time[0]) & (result.time <= reference.time[-1])
            value_axis.plot(reference.time, reference.column(col.name), lw=2.2, color="0.7",
                            label="reference")
            value_axis.plot(result.time[inside], result.column(col.name)[inside], lw=1,
                            color="C0", label="result")
        else:
            value_axis.plot(col.time, col.reference, lw=2.2, color="0.7", label="reference")
            value_axis.plot(col.time, col.result, lw=1, color="C0", label="result")
        value_axis.set_title(col.name + unit, fontsize=9, loc="left")
        value_axis.legend(fontsize=7, loc="best")
        deviation_axis.fill_between(col.time, -col.band, col.band, color="C2", alpha=0.25,
                                    lw=0, label="band")
        deviation_axis.plot(col.time, col.deviation, lw=1, color="C1",
                            label="result - reference")
        outside = np.abs(col.deviation) > col.band
        if outside.any():
            deviation_axis.plot(col.time[outside], col.deviation[outside], ".", ms=3,
                                color="C3", label="outside")
        status = "ok" if col.passed else "FAIL"
        worst = compact_number(col.worst_ratio)
        deviation_axis.set_title(f"deviation{unit}: worst {worst} of band ({status})",
                                 fontsize=9, loc="right")
        deviation_axis.legend(fontsize=7, loc="best")
        for axis in (value_axis, deviation_axis):
            axis.grid(alpha=0.3)
            axis.tick_params(labelsize=7)
    for axis in axes[-1]:
        axis.set_xlabel("time [s]")
    fig.suptitle(comparison_verdict(comparison), fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
