"""What a result or a reference was computed with, and how two of them differ.

``orchestrate compare`` looks beside each of its two CSVs for a record of the values it
was computed with:

``<stem>.run.json``
    The run record ``orchestrate run`` writes beside its result: every parameter
    (``"parameters"``: ``component``, ``variable``, ``value``, ``origin``) and the
    settings ``start_time``, ``stop_time``, ``step_size``, ``algorithm`` and
    ``tolerance`` (with ``step_size_origin`` and ``algorithm_origin``).
``<stem>.parameters.json``
    A reference's parameter record, written by the script that computes the reference:
    ``{"parameters": [{"name": "gain.k", "value": 5, "origin": "..."}, ...],
    "settings": {"start_time": 0.0, ...}}``, the values the reference computation
    reads or assumes, named ``INSTANCE.VARIABLE`` as in a run record.

The first of the two that exists and holds parameters is used. Two values are equal when
they are equal as numbers (a Boolean as 0/1; a String of numbers such as a table
``"0 5 10 15"`` number by number, so ``-0.0010`` equals ``-0.001``), else as text.
Only names recorded on both sides are compared; the others are counted.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: Record files beside a CSV, in the order they are looked for.
RECORD_SUFFIXES = (".run.json", ".parameters.json")
#: Run settings compared with the parameters (they hold no ".", so no name clashes).
SETTINGS = ("start_time", "stop_time", "step_size", "algorithm", "tolerance")
#: At most this many differing values are listed; the rest are counted.
SHOWN = 20


@dataclass(frozen=True)
class ParameterRecord:
    """The values one side of a comparison was computed with.

    Attributes
    ----------
    source : str
        The record's file (or a description of it), for the report.
    values : mapping
        Name (``INSTANCE.VARIABLE``, or a setting of :data:`SETTINGS`) -> value
        (number, Boolean, text, or None for a setting that is null), in the
        record's unit (a run record's ``unit``, SI for the shipped references).
    origins : mapping
        Name -> where the value came from (``--set gain.k=3``, a parameter file), where
        the record says.
    """

    source: str
    values: Mapping[str, Any]
    origins: Mapping[str, str]


@dataclass(frozen=True)
class ParameterDifference:
    """One name whose values differ: the result's and the reference's, with origins."""

    name: str
    result: Any
    reference: Any
    result_origin: str | None = None
    reference_origin: str | None = None


@dataclass(frozen=True)
class ParameterDiff:
    """How the result's record differs from the reference's.

    Attributes
    ----------
    result_record, reference_record : ParameterRecord or None
        None where that side has no (readable) record.
    differences : tuple of ParameterDifference
        The names recorded on both sides whose values differ, in the result's order.
    equal : int
        Names recorded on both sides with equal values.
    only_result, only_reference : tuple of str
        Names recorded on one side only (not compared).
    missing : dict
        ``"result"``/``"reference"`` -> why that side has no record.
    """

    result_record: ParameterRecord | None
    reference_record: ParameterRecord | None
    differences: tuple[ParameterDifference, ...] = ()
    equal: int = 0
    only_result: tuple[str, ...] = ()
    only_reference: tuple[str, ...] = ()
    missing: Mapping[str, str] | None = None

    @property
    def compared(self) -> bool:
        """Both sides have a record, so the values were compared."""
        return self.result_record is not None and self.reference_record is not None

    def lines(self) -> list[str]:
        """The report's lines: none when neither side has a record, one when only one
        has, else a summary and one line per differing value."""
        if not self.compared:
            if self.result_record is None and self.reference_record is None:
                return []
            side = "result" if self.result_record is None else "reference"
            return [f"parameters: not recorded for the {side} "
                    f"({(self.missing or {}).get(side, 'no record')})"]
        assert self.result_record is not None and self.reference_record is not None
        summary = (f"parameters: {len(self.differences)} differ, {self.equal} equal "
                   f"(result: {self.result_record.source}, "
                   f"reference: {self.reference_record.source})")
        alone = []
        if self.only_result:
            alone.append(f"{len(self.only_result)} recorded for the result only")
        if self.only_reference:
            alone.append(f"{len(self.only_reference)} for the reference only")
        lines = [summary + ("; " + ", ".join(alone) if alone else "")]
        width = max([0, *(len(d.name) for d in self.differences[:SHOWN])])
        for d in self.differences[:SHOWN]:
            lines.append(f"  {d.name:<{width}}  result {_side(d.result, d.result_origin)}, "
                         f"reference {_side(d.reference, d.reference_origin)}")
        if len(self.differences) > SHOWN:
            lines.append(f"  ... and {len(self.differences) - SHOWN} more")
        return lines


def _side(value: Any, origin: str | None) -> str:
    return format_parameter(value) + (f" ({origin})" if origin else "")


def format_parameter(value: Any) -> str:
    """A value as the report shows it: ``true``, ``5``, ``0.001``, ``"0 5 10 15"``,
    ``null``."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value + 0.0)
    if isinstance(value, str):
        return json.dumps(value)
    return str(value)


def _numbers(value: Any) -> tuple[float, ...] | None:
    """``value`` as numbers (a String of numbers split at spaces or commas), or None."""
    if isinstance(value, bool):
        return (float(value),)
    if isinstance(value, (int, float)):
        return (float(value),)
    if isinstance(value, str):
        tokens = value.replace(",", " ").split()
        try:
            return tuple(float(token) for token in tokens) if tokens else None
        except ValueError:
            return None
    return None


def same_value(a: Any, b: Any) -> bool:
    """Whether two recorded values are equal (as numbers where both are, else as text)."""
    numbers_a, numbers_b = _numbers(a), _numbers(b)
    if numbers_a is not None and numbers_b is not None:
        return numbers_a == numbers_b
    return bool(a == b)


def record_from_run(record: Mapping[str, Any], source: str) -> ParameterRecord | None:
    """The parameters and settings of a run record (None if it lists no parameters)."""
    entries = record.get("parameters")
    if not isinstance(entries, list):
        return None
    values: dict[str, Any] = {}
    origins: dict[str, str] = {}
    for entry in entries:
        if not isinstance(entry, dict):
            continue
        if "name" in entry:
            name = str(entry["name"])
        elif "component" in entry and "variable" in entry:
            name = f"{entry['component']}.{entry['variable']}"
        else:
            continue
        values[name] = entry.get("value")
        if entry.get("origin"):
            origins[name] = str(entry["origin"])
    settings = record.get("settings")
    settings = settings if isinstance(settings, dict) else record
    for key in SETTINGS:
        if key in settings:
            values[key] = settings[key]
            origin = settings.get(f"{key}_origin")
            if origin:
                origins[key] = str(origin)
    return ParameterRecord(source, values, origins)


def record_beside(csv: Path | str) -> tuple[ParameterRecord | None, str]:
    """The record beside a CSV (see the module docstring), and if there is none, why.

    Returns
    -------
    (ParameterRecord or None, str)
        The record, or None with a reason for the report (no file, a file that is not
        JSON, one that lists no parameters).
    """
    csv = Path(csv)
    problems = []
    for suffix in RECORD_SUFFIXES:
        path = csv.with_suffix(suffix)
        if not path.is_file():
            continue
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as err:
            problems.append(f"{path} is unreadable: {' '.join(str(err).split())}")
            continue
        record = record_from_run(data, str(path)) if isinstance(data, dict) else None
        if record is not None:
            return record, ""
        problems.append(f"{path} lists no parameters")
    if problems:
        return None, "; ".join(problems)
    names = " or ".join(csv.with_suffix(s).name for s in RECORD_SUFFIXES)
    return None, f"no {names} beside {csv.name}"


def diff_parameters(result: ParameterRecord | None, reference: ParameterRecord | None,
                    missing: Mapping[str, str] | None = None) -> ParameterDiff:
    """Compare two records name by name (see the module docstring)."""
    if result is None or reference is None:
        return ParameterDiff(result, reference, missing=dict(missing or {}))
    differences = []
    equal = 0
    for name, value in result.values.items():
        if name not in reference.values:
            continue
        other = reference.values[name]
        if same_value(value, other):
            equal += 1
        else:
            differences.append(ParameterDifference(
                name, value, other, result.origins.get(name), reference.origins.get(name)))
    return ParameterDiff(
        result, reference, tuple(differences), equal,
        tuple(n for n in result.values if n not in reference.values),
        tuple(n for n in reference.values if n not in result.values), dict(missing or {}))


def parameter_diff_of(result: Any, reference: Any) -> ParameterDiff:
    """The diff of what :func:`orchestrator.compare` was given: a CSV path (its record
    beside it), a ``SimulationResult`` (its ``record``) or anything else (no record)."""
    records: list[ParameterRecord | None] = []
    missing: dict[str, str] = {}
    for side, data in (("result", result), ("reference", reference)):
        record: ParameterRecord | None = None
        if isinstance(data, (str, Path)):
            record, why = record_beside(data)
        elif isinstance(getattr(data, "record", None), Mapping):
            output = getattr(data, "output", None)
            source = (str(Path(output).with_suffix(".run.json")) if output is not None
                      else "the simulation's run record")
            record = record_from_run(data.record, source)
            why = "its run record lists no parameters"
        else:
            why = f"a {type(data).__name__} carries none"
        if record is None:
            missing[side] = why
        records.append(record)
    return diff_parameters(records[0], records[1], missing)

