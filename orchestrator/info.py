"""``orchestrate info``: what a system has, one ``INSTANCE.VAR`` a line.

The SSP counterpart of ``fmpy info``: every component (its FMU, model, FMI kind, variable
count) and every variable with its causality, type, value, unit, range, where the value
comes from and its description. The value is the one a run would start from: a binding
(an ``.ssv`` file, the SSD, ``--parameter-set``, ``--set``: the origin names the file and
line) or else the FMU's own start value; an input fed by a connection says which output
feeds it. Patterns (``motor.*``, ``*.k``) and causalities select lines.
"""

from __future__ import annotations

import fnmatch
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from .errors import UsageError, did_you_mean

CAUSALITIES = ("parameter", "calculatedParameter", "input", "output", "local",
               "independent")


@dataclass(frozen=True)
class VariableInfo:
    """One line of ``orchestrate info``."""

    name: str  # INSTANCE.VAR
    causality: str
    variability: str
    type: str
    value: str  # as text, "" when there is none (an output without a start value)
    unit: str
    range: str  # "[min, max]" in the variable's unit, "{3, 5}" for the only values an
    # FMU accepts, "" when neither is declared
    origin: str  # the binding's origin, "FMU start value", "connected from X.Y" or ""
    description: str


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)


def _range(var: Any, declared: Any, allowed: tuple[int, ...] = ()) -> str:
    if allowed:  # the FMU accepts these values only (within its min/max)
        return "{" + ", ".join(str(v) for v in allowed) + "}"
    low = var.min if var.min is not None else getattr(declared, "min", None)
    high = var.max if var.max is not None else getattr(declared, "max", None)
    if low is None and high is None:
        return ""
    return f"[{_text(low) or '-inf'}, {_text(high) or 'inf'}]"


def variables(system: Any) -> list[VariableInfo]:
    """Every variable of every component of ``system`` (component order, then the model
    description's order), with the value a run starts from."""
    assigned = {(a.component, a.variable): a for a in system.assignments}
    fed = {(c.target, c.target_var): f"connected from {c.source}.{c.source_var}"
           for c in system.connections}
    rows = []
    for name in system.order:
        comp = system.components[name]
        for var in comp.model.modelVariables:
            declared = getattr(var, "declaredType", None)
            unit = var.unit or getattr(declared, "unit", None) or ""
            assignment = assigned.get((name, var.name))
            if assignment is not None:
                value, origin = _text(assignment.value), assignment.origin
            elif (name, var.name) in fed:
                value, origin = _text(var.start), fed[(name, var.name)]
            else:
                value = _text(var.start)
                origin = "FMU start value" if var.start is not None else ""
            rows.append(VariableInfo(f"{name}.{var.name}", var.causality, var.variability,
                                     var.type, value, unit,
                                     _range(var, declared,
                                            getattr(comp, "allowed", {}).get(var.name, ())),
                                     origin,
                                     var.description or ""))
    return rows


def select(rows: Sequence[VariableInfo], patterns: Iterable[str] = (),
           causalities: Iterable[str] = ()) -> list[VariableInfo]:
    """The rows matching any of ``patterns`` (shell style; a name without ``*?[`` must
    match exactly) and of ``causalities``; a pattern that matches nothing is a
    UsageError, with a suggestion when a name is close."""
    patterns, wanted = list(patterns), set(causalities)
    for causality in wanted - set(CAUSALITIES):
        raise UsageError(f"--causality {causality}: not an FMI 2.0 causality (one of "
                         f"{', '.join(CAUSALITIES)})")
    for pattern in patterns:
        if not any(fnmatch.fnmatchcase(row.name, pattern) for row in rows):
            hint = "" if any(ch in pattern for ch in "*?[") else did_you_mean(
                pattern, [row.name for row in rows])
            raise UsageError(f"info: '{pattern}' matches no variable of the system{hint}")
    return [row for row in rows
            if (not patterns or any(fnmatch.fnmatchcase(row.name, p) for p in patterns))
            and (not wanted or row.causality in wanted)]


def components_text(system: Any) -> list[str]:
    """One line per component: instance, FMU file, model name, variable count."""
    lines = []
    for name in system.order:
        comp = system.components[name]
        model = comp.model
        lines.append(f"{name}: {comp.fmu.name} ({model.modelName}, FMI {model.fmiVersion} "
                     f"co-simulation, {len(model.modelVariables)} variables"
                     + (f"; {model.description}" if model.description else "") + ")")
    return lines


def table(rows: Sequence[VariableInfo]) -> list[str]:
    """Aligned text lines: name, causality, type, value, unit, range, origin, description."""
    header = VariableInfo("variable", "causality", "variability", "type", "value", "unit",
                          "range", "origin", "description")
    fields = ("name", "causality", "type", "value", "unit", "range", "origin")
    widths = {f: max(len(getattr(r, f)) for r in [header, *rows]) for f in fields}
    widths["value"] = min(widths["value"], 24)  # a long String value is cut in the table
    lines = []
    for row in [header, *rows]:
        cells = []
        for f in fields:
            text = getattr(row, f)
            if f == "value" and len(text) > widths["value"]:
                text = text[:widths["value"] - 1] + "…"
            cells.append(text.ljust(widths[f]))
        lines.append("  ".join([*cells, row.description]).rstrip())
    return lines


def as_json(system_name: str, system: Any, rows: Sequence[VariableInfo]) -> str:
    """The same as a JSON document (values as text, exactly as bound)."""
    return json.dumps({"system": system_name,
                       "components": components_text(system),
                       "variables": [asdict(row) for row in rows]}, indent=1)
