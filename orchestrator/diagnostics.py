"""What FMUs tell the master about a run besides their outputs.

* :class:`LogEntry` / :class:`WarningLog`: every FMU log message with status warning or
  worse, per component, with the simulation time (bounded, the overflow counted);
* :class:`SummarySpec` / :func:`summary_specs`: the run-summary values an FMU declares
  in its ``modelDescription.xml`` vendor annotation :data:`SUMMARY_TOOL`, and
  :class:`SummaryValue`, their reduction over a run;
* :class:`LimitSpec` / :func:`limit_specs`: the bounds of its variables an FMU declares
  in the vendor annotation :data:`LIMITS_TOOL` (a parameter of the FMU, such as a supply
  voltage, that bounds an output), drawn by ``--plot``.

fmpy does not read ``VendorAnnotations``, so the annotation is read here from the FMU
archive itself. The orchestrator knows no model: it states what the FMUs declare.
"""

from __future__ import annotations

import math
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

from .errors import InputError

SUMMARY_TOOL = "org.arm2-cosim.summary"
LIMITS_TOOL = "org.arm2-cosim.limits"
LIMIT_SIDES = ("min", "max")
REDUCTIONS = ("final", "max", "min", "any")
# Warnings kept per component; further ones are only counted (a chatty FMU logging at
# every step must not grow the run record without bound).
WARNINGS_KEPT = 200


@dataclass(frozen=True)
class LogEntry:
    """One FMU log message.

    Attributes
    ----------
    time : float
        Simulation time [s] of the communication point the call started from.
    status : str
        ``warning``, ``discard``, ``error`` or ``fatal``.
    category : str
        The FMU's log category (e.g. ``logStatusWarning``).
    message : str
    """

    time: float
    status: str
    category: str
    message: str

    def as_dict(self) -> dict[str, Any]:
        return {"time": self.time, "status": self.status, "category": self.category,
                "message": self.message}


@dataclass
class WarningLog:
    """The warnings of one component: the first :data:`WARNINGS_KEPT` and a count of the
    rest."""

    limit: int = WARNINGS_KEPT
    entries: list[LogEntry] = field(default_factory=list)
    dropped: int = 0

    def add(self, entry: LogEntry) -> None:
        if len(self.entries) < self.limit:
            self.entries.append(entry)
        else:
            self.dropped += 1

    @property
    def count(self) -> int:
        """Every warning logged, kept or dropped."""
        return len(self.entries) + self.dropped


@dataclass(frozen=True)
class SummarySpec:
    """One run-summary value declared by an FMU.

    Attributes
    ----------
    variable : str
        The FMU variable (an output).
    reduce : {"final", "max", "min", "any"}
        How the values at every communication point reduce to one number: the value at
        the end, the maximum, the minimum, or whether it was ever non-zero (true).
    label : str
        Short human label for the summary line.
    """

    variable: str
    reduce: str
    label: str


@dataclass
class SummaryValue:
    """A declared summary value of one component, reduced over a run.

    ``value`` is None until the first communication point; for ``any`` it is a bool.
    ``time`` is the time [s] the value was reached (the last time for ``final``, the
    first time of the extremum for ``max``/``min``, the first true for ``any``).
    """

    component: str
    variable: str
    reduce: str
    label: str
    unit: str | None
    value: Any = None
    time: float | None = None

    def update(self, t: float, value: Any) -> None:
        """Fold the value at time ``t`` [s] into the reduction."""
        current = self.value
        if self.reduce == "final":
            self.value, self.time = value, t
        elif self.reduce == "any":
            if current is None:
                self.value = False
            if value and not self.value:
                self.value, self.time = True, t
        elif current is None or (value > current if self.reduce == "max" else value < current):
            self.value, self.time = value, t

    def text(self) -> str:
        """``label value unit``, e.g. ``peak tracking error 2e-06 rad``."""
        if self.value is None:
            shown = "n/a"
        elif isinstance(self.value, bool):
            shown = "yes" if self.value else "no"
        elif isinstance(self.value, float):
            shown = f"{self.value:.3g}" + (f" {self.unit}" if self.unit else "")
        else:
            shown = f"{self.value}" + (f" {self.unit}" if self.unit else "")
        return f"{self.label} {shown}"

    def as_dict(self) -> dict[str, Any]:
        return {"component": self.component, "variable": self.variable,
                "reduce": self.reduce, "label": self.label, "unit": self.unit,
                "value": self.value, "time": self.time}


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _entries(root: ElementTree.Element, tool: str, element: str
             ) -> Iterator[ElementTree.Element]:
    """The ``element`` entries of vendor annotation ``tool`` in a model description,
    directly inside the ``Tool`` or inside one wrapper element, in document order."""
    for vendor in (c for c in root if _local(c.tag) == "VendorAnnotations"):
        for found in vendor:
            if _local(found.tag) != "Tool" or found.get("name") != tool:
                continue
            for item in found.iter():
                if isinstance(item.tag, str) and _local(item.tag) == element:
                    yield item


def _model_description(fmu: Path) -> ElementTree.Element:
    try:
        with zipfile.ZipFile(fmu) as archive:
            data = archive.read("modelDescription.xml")
        return ElementTree.fromstring(data)
    except (OSError, KeyError, zipfile.BadZipFile, ElementTree.ParseError) as err:
        raise InputError(f"{fmu.name}: cannot read modelDescription.xml: {err}") from None


@lru_cache(maxsize=64)
def _summary_specs_cached(fmu: Path, mtime_ns: int, size: int) -> tuple[SummarySpec, ...]:
    root = _model_description(fmu)
    specs: list[SummarySpec] = []
    for item in _entries(root, SUMMARY_TOOL, "Summary"):
        variable = item.get("variable") or ""
        reduce = item.get("reduce") or ""
        if not variable or reduce not in REDUCTIONS:
            raise InputError(
                f"{fmu.name}: VendorAnnotations {SUMMARY_TOOL}: Summary "
                f"variable={variable!r} reduce={reduce!r}: needs a variable and "
                f"reduce one of {', '.join(REDUCTIONS)}")
        specs.append(SummarySpec(variable, reduce, item.get("label") or variable))
    return tuple(specs)


def summary_specs(fmu: Path) -> tuple[SummarySpec, ...]:
    """The run-summary values FMU ``fmu`` declares (empty when it declares none).

    Raises
    ------
    InputError
        The archive cannot be read, or an entry lacks a variable or has an unknown
        reduction.
    """
    fmu = Path(fmu)
    stat = fmu.stat()
    return _summary_specs_cached(fmu.resolve(), stat.st_mtime_ns, stat.st_size)


@dataclass(frozen=True)
class LimitSpec:
    """One bound of a variable: a fixed value, or a parameter of the same FMU (times
    ``sign``) whose value in the run is the bound.

    Attributes
    ----------
    variable : str
        The bounded variable (an output).
    side : {"min", "max"}
        Lower or upper bound.
    value : float or None
        A fixed bound, in the variable's unit (the variable's FMI ``min``/``max``, or a
        number in the annotation); None when ``parameter`` gives it.
    parameter : str or None
        The parameter whose value bounds the variable, in the variable's unit.
    sign : float
        +1, or -1 for ``min="-y_max"``: the bound is ``sign * parameter``.
    """

    variable: str
    side: str
    value: float | None = None
    parameter: str | None = None
    sign: float = 1.0

    @property
    def text(self) -> str:
        """How the bound was declared: ``y_max``, ``-y_max``, or the number."""
        if self.parameter is None:
            return f"{self.value:g}"
        return ("-" if self.sign < 0 else "") + self.parameter


def _limit_bound(fmu: Path, variable: str, side: str, text: str) -> LimitSpec:
    text = text.strip()
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is not None:
        if not math.isfinite(value):
            raise InputError(f"{fmu.name}: VendorAnnotations {LIMITS_TOOL}: Limit "
                             f"variable={variable!r} {side}={text!r}: not a finite number")
        return LimitSpec(variable, side, value=value)
    sign = -1.0 if text.startswith("-") else 1.0
    name = text[1:] if sign < 0 else text
    if not name or any(c.isspace() for c in name):
        raise InputError(f"{fmu.name}: VendorAnnotations {LIMITS_TOOL}: Limit "
                         f"variable={variable!r} {side}={text!r}: needs a number or a "
                         "parameter name (optionally with a leading '-')")
    return LimitSpec(variable, side, parameter=name, sign=sign)


@lru_cache(maxsize=64)
def _limit_specs_cached(fmu: Path, mtime_ns: int, size: int) -> tuple[LimitSpec, ...]:
    root = _model_description(fmu)
    specs: list[LimitSpec] = []
    for item in _entries(root, LIMITS_TOOL, "Limit"):
        variable = item.get("variable") or ""
        sides = [(side, item.get(side)) for side in LIMIT_SIDES
                 if item.get(side) is not None]
        if not variable or not sides:
            raise InputError(
                f"{fmu.name}: VendorAnnotations {LIMITS_TOOL}: Limit "
                f"variable={variable!r}: needs a variable and a min or max")
        specs += [_limit_bound(fmu, variable, side, text) for side, text in sides]
    return tuple(specs)


def limit_specs(fmu: Path) -> tuple[LimitSpec, ...]:
    """The bounds FMU ``fmu`` declares in its vendor annotation :data:`LIMITS_TOOL`
    (empty when it declares none), in document order, ``min`` before ``max``.

    ``<Limit variable="y" min="-y_max" max="y_max"/>``: each of ``min`` and
    ``max`` is a number in the variable's unit or the name of a parameter of the same
    FMU, optionally with a leading ``-`` (the bound is then minus its value).

    Raises
    ------
    InputError
        The archive cannot be read, or an entry lacks a variable or both bounds, or a
        bound is neither a finite number nor a parameter name.
    """
    fmu = Path(fmu)
    stat = fmu.stat()
    return _limit_specs_cached(fmu.resolve(), stat.st_mtime_ns, stat.st_size)


VALUES_TOOL = "org.arm2-cosim.values"
"""Vendor annotation under which an FMU lists the only values an Integer parameter may
take: ``<Variable name="n" values="3 5"/>`` (FMI 2.0 declares a range, not a set)."""


@lru_cache(maxsize=64)
def _allowed_values_cached(fmu: Path, mtime_ns: int, size: int
                           ) -> dict[str, tuple[int, ...]]:
    root = _model_description(fmu)
    found: dict[str, tuple[int, ...]] = {}
    for item in _entries(root, VALUES_TOOL, "Variable"):
        name, text = item.get("name") or "", item.get("values") or ""
        try:
            values = tuple(int(v) for v in text.split())
        except ValueError:
            values = ()
        if not name or not values:
            raise InputError(f"{fmu.name}: VendorAnnotations {VALUES_TOOL}: Variable "
                             f"name={name!r} values={text!r}: needs a name and "
                             "whole numbers")
        found[name] = values
    return found


def allowed_values(fmu: Path) -> dict[str, tuple[int, ...]]:
    """Variable -> the only values FMU ``fmu`` accepts for it (vendor annotation
    :data:`VALUES_TOOL`; empty when it declares none, or ``fmu`` is no file).

    Raises
    ------
    InputError
        The archive cannot be read, or an entry lacks a name or whole-number values.
    """
    fmu = Path(fmu)
    try:
        stat = fmu.stat()
    except OSError:  # a test double has no archive
        return {}
    if not fmu.is_file():
        return {}
    return _allowed_values_cached(fmu.resolve(), stat.st_mtime_ns, stat.st_size)
