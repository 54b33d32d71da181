"""``--plot``: one PNG with a panel per component (matplotlib, headless Agg backend)."""

from __future__ import annotations

from pathlib import Path

from .observers import Recorder

MAX_LINES = 8


def plot_results(recorder: Recorder, path: Path) -> Path:
    """Plot every recorded column against time, grouped by component instance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = recorder.array()
    groups: dict[str, list[str]] = {}
    for column in recorder.columns[1:]:
        groups.setdefault(column.split(".", 1)[0], []).append(column)
    rows = max(len(groups), 1)
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.4 * rows), sharex=True, squeeze=False)
    for axis, (name, columns) in zip(axes[:, 0], groups.items()):
        for column in columns[:MAX_LINES]:
            axis.plot(data["time"], data[column], label=column.split(".", 1)[1], lw=1)
        more = f" (+{len(columns) - MAX_LINES} not shown)" if len(columns) > MAX_LINES else ""
        axis.set_title(name + more, fontsize=9, loc="left")
        axis.legend(fontsize=7, ncol=4, loc="upper right")
        axis.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
