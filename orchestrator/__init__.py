"""orchestrate: an FMI 2.0 / SSP 1.0 co-simulation master.

The public Python API (docs/api.md):

* :func:`simulate` runs an SSP system and returns a :class:`SimulationResult`
  (numpy arrays, a pandas DataFrame with units, the run summary and record);
* :func:`sweep` runs a system over many cases on dask.distributed and returns one
  pandas DataFrame row per case (parameters, metrics, status, verdict);
* :func:`compare` checks a result against a reference CSV and returns a
  :class:`Comparison` (per column worst deviation, band, verdict);
* the errors of :mod:`orchestrator.errors` (``OrchestratorError`` and its subclasses).

The names are loaded on first use, so ``import orchestrator`` (and the command line)
stays quick.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .errors import (
    InitializationError,
    InputError,
    NonFiniteError,
    OrchestratorError,
    SimulationError,
    SspFormatError,
    SystemCheckError,
    UnsupportedError,
    UsageError,
)

if TYPE_CHECKING:  # pragma: no cover
    from .api import simulate
    from .check import ColumnComparison, Comparison, Tolerance, compare, read_table
    from .result import SimulationResult
    from .study.sweep import sweep

_LAZY = {
    "simulate": "api", "SimulationResult": "api",
    "sweep": "study.sweep",
    "compare": "check", "Comparison": "check",
    "ColumnComparison": "check", "Tolerance": "check",
    "read_table": "check",
}

__all__ = [
    "simulate", "SimulationResult", "sweep", "compare", "Comparison", "ColumnComparison",
    "Tolerance", "read_table",
    "OrchestratorError", "InputError", "UsageError", "SspFormatError", "UnsupportedError",
    "SystemCheckError", "InitializationError", "SimulationError", "NonFiniteError",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'orchestrator' has no attribute '{name}'")
    from importlib import import_module

    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value
