"""``orchestrate export``: a whole SSP system as one FMI 2.0 co-simulation FMU.

:func:`export_fmu` checks the system as a run does and packs it, with its component
FMUs, into one FMU whose runtime (:mod:`orchestrator.export.runtime`) executes the
master's stepping semantics inside the host (docs/export.md).
"""

from __future__ import annotations

from .package import ExportResult, chosen_parameters, export_fmu, model_identifier

__all__ = ["ExportResult", "chosen_parameters", "export_fmu", "model_identifier"]
