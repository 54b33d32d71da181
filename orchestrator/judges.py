"""User verdicts: conditions that fail a run (``--fail-if EXPR``).

A :class:`FailIf` judge watches a run as an observer does (it keeps the columns its
conditions read) and, when the run ends, gives the master the reasons the run fails:
one per condition (:func:`orchestrator.study.metrics.parse_condition`) that holds, or that
cannot be decided. The master adds them to the verdict (:func:`orchestrator.master.
verdict`), so the summary, the run record, the exit code and a sweep's row all say
``failed`` and why: "infeasible" is a failure where the user says so, not a warning.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .errors import OrchestratorError, UsageError
from .master import RunInfo, RunSummary


class FailIf:
    """Judge a run by ``conditions`` (parsed :class:`~orchestrator.study.metrics.Metric`
    conditions); an observer that only watches, and :meth:`verdict_reasons` for the
    master."""

    def __init__(self, conditions: Sequence[Any]) -> None:
        self.conditions = list(conditions)
        self.needed = sorted({c for m in self.conditions for c in m.columns()})
        self._index: list[int] = []
        self._units: dict[str, str | None] = {}
        self._times: list[float] = []
        self._rows: list[list[float]] = []

    def start(self, columns: Sequence[str], info: RunInfo) -> None:
        missing = [c for c in self.needed if c not in columns]
        if missing:  # run_system checks this first; a direct caller is told here
            raise UsageError(f"{self.conditions[0].source}: column '{missing[0]}' is not "
                             "recorded (add it to --variables)")
        self._index = [list(columns).index(c) for c in self.needed]
        self._units = {c.name: c.unit for c in info.columns}
        self._times, self._rows = [], []

    def record(self, time: float, values: Sequence[float]) -> None:
        self._times.append(time)
        self._rows.append([values[k] for k in self._index])

    def finish(self, summary: RunSummary) -> None:
        pass

    def fail(self, error: Exception, summary: RunSummary) -> None:
        pass

    def verdict_reasons(self, summary: RunSummary) -> list[str]:
        """The reasons the completed run fails its conditions (empty: it passes)."""
        from .study.metrics import judge

        if summary.error is not None:
            return []  # a failed run is failed already; its rows end early
        values = np.asarray(self._rows, dtype=float).reshape(len(self._rows),
                                                             len(self.needed))
        columns = {name: values[:, k] for k, name in enumerate(self.needed)}
        try:
            return judge(self.conditions, np.asarray(self._times, dtype=float), columns,
                         self._units)
        except OrchestratorError as err:  # checked before the run; never lost if not
            return [f"the user verdict could not be evaluated: {err}"]
