"""Tolerance bands of a comparison: the cross-check ``.opt`` file, the command
line's overrides and their resolution per column, most specific first."""

from __future__ import annotations

import fnmatch
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, UsageError
from ..values import parse_decimal

DEFAULT_RTOL = 1e-5
DEFAULT_ATOL = 1e-8
DEFAULT_RANGE_TOL = 0.0
TOLERANCE_KEYS = {"reltol": "rtol", "abstol": "atol", "rangetol": "range_tol"}
KEY_SPELLING = {"rtol": "RelTol", "atol": "AbsTol", "range_tol": "RangeTol"}
_PATTERN_CHARS = "*?["

@dataclass(frozen=True)
class Tolerance:
    """The band of one column: ``atol + rtol * |ref| + range_tol * range(ref)``.

    ``origin`` says where each of the three numbers came from.
    """

    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    range_tol: float = DEFAULT_RANGE_TOL
    origin: Mapping[str, str] = field(default_factory=dict)

    def band(self, reference: np.ndarray, span: float) -> np.ndarray:
        """Half-width of the band at each reference value (same unit as the column)."""
        return self.atol + self.rtol * np.abs(reference) + self.range_tol * span


@dataclass(frozen=True)
class ToleranceFile:
    """Tolerances read from a ``.opt`` file.

    ``values`` maps ``(quantity, column or None)`` to ``(value, line)``; quantity is
    ``rtol``, ``atol`` or ``range_tol``; column ``None`` is the global entry.
    """

    path: Path
    values: Mapping[tuple[str, str | None], tuple[float, int]]
    found_beside_reference: bool = False


def _tolerance_value(text: str, where: str) -> float:
    try:
        value = parse_decimal(text)
    except ValueError:
        raise InputError(f"{where}: {text.strip()!r} is not a number") from None
    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"{where}: tolerance {value!r} must be a finite number >= 0")
    return value


def read_tolerance_file(path: Path | str, found_beside_reference: bool = False
                        ) -> ToleranceFile:
    """Read ``RelTol``/``AbsTol``/``RangeTol`` entries, global or ``.<column>``.

    Every other key (``StartTime``, ``StopTime``, ``StepSize``, ``StartValue.*``,
    ``Input*``, ...) is ignored; keys are case-insensitive, blank lines and lines
    starting with ``#`` are skipped.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read: {err}") from None
    values: dict[tuple[str, str | None], tuple[float, int]] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        key, sep, value = line.partition(",")
        if not sep:
            raise InputError(f"{path}: line {number}: {line!r} is not 'key, value'")
        key = key.strip()
        head, dot, column = key.partition(".")
        quantity = TOLERANCE_KEYS.get(head.lower())
        if quantity is None:
            continue
        if dot and not column:
            raise InputError(f"{path}: line {number}: '{key}' names no column")
        values[(quantity, column or None)] = (
            _tolerance_value(value, f"{path}: line {number}: {key}"), number)
    return ToleranceFile(path, values, found_beside_reference)


def tolerance_file_beside(reference: Path | str) -> Path | None:
    """``<reference stem>.opt`` in the reference's folder, if it exists."""
    candidate = Path(reference).with_suffix(".opt")
    return candidate if candidate.is_file() else None


def parse_tolerance_override(text: str) -> tuple[str, float, float | None]:
    """``COLUMN=RTOL[,ATOL]`` of ``--tolerance`` -> (column or pattern, rtol, atol)."""
    name, sep, numbers = text.partition("=")
    parts = [p.strip() for p in numbers.split(",")] if sep else []
    if not name.strip() or not 1 <= len(parts) <= 2 or not all(parts):
        raise UsageError(f"--tolerance {text!r}: expected COLUMN=RTOL[,ATOL]")
    rtol = _tolerance_value(parts[0], f"--tolerance {text}")
    atol = _tolerance_value(parts[1], f"--tolerance {text}") if len(parts) == 2 else None
    return name.strip(), rtol, atol


def is_pattern(name: str) -> bool:
    return any(ch in name for ch in _PATTERN_CHARS)


def _most_specific(column: str, entries: Sequence[tuple[str, Any]]) -> Any | None:
    """The entry for ``column``: its exact name, else the last pattern matching it."""
    for name, value in reversed(entries):
        if name == column:
            return value
    for name, value in reversed(entries):
        if is_pattern(name) and fnmatch.fnmatchcase(column, name):
            return value
    return None


def resolve_tolerances(columns: Sequence[str], reference_columns: Sequence[str], *,
                       rtol: float | None = None, atol: float | None = None,
                       range_tol: float | None = None,
                       overrides: Sequence[tuple[str, float, float | None]] = (),
                       tolerance_file: ToleranceFile | None = None) -> dict[str, Tolerance]:
    """The tolerance of each compared column (precedence in the module docstring).

    A per-column name (``--tolerance`` or ``RelTol.<column>``) that names no reference
    column and matches none as a pattern is an error: a typo must not leave the
    default in force unnoticed.
    """
    for name, _, _ in overrides:
        _require_matches(name, reference_columns, f"--tolerance {name}")
    file_entries: dict[str, list[tuple[str, tuple[float, str]]]] = {
        q: [] for q in TOLERANCE_KEYS.values()}
    file_globals: dict[str, tuple[float, str]] = {}
    if tolerance_file is not None:
        label = tolerance_file.path.name
        for (quantity, column), (value, line) in tolerance_file.values.items():
            key = KEY_SPELLING[quantity]
            if column is None:
                file_globals[quantity] = (value, f"{label}:{line}")
            else:
                _require_matches(column, reference_columns,
                                 f"{tolerance_file.path}: line {line}: {key}.{column}")
                file_entries[quantity].append((column, (value, f"{label}:{line}")))
    cli_globals = {"rtol": rtol, "atol": atol, "range_tol": range_tol}
    defaults = {"rtol": DEFAULT_RTOL, "atol": DEFAULT_ATOL, "range_tol": DEFAULT_RANGE_TOL}
    cli_columns = {
        "rtol": [(n, (r, f"--tolerance {n}")) for n, r, _ in overrides],
        "atol": [(n, (a, f"--tolerance {n}")) for n, _, a in overrides if a is not None],
        "range_tol": []}
    result: dict[str, Tolerance] = {}
    for column in columns:
        chosen: dict[str, float] = {}
        origin: dict[str, str] = {}
        for quantity in ("rtol", "atol", "range_tol"):
            candidates = [
                _most_specific(column, cli_columns[quantity]),
                _most_specific(column, file_entries[quantity]),
                (cli_globals[quantity], f"--{quantity.replace('_', '-')}")
                if cli_globals[quantity] is not None else None,
                file_globals.get(quantity),
                (defaults[quantity], "default"),
            ]
            value, where = next(c for c in candidates if c is not None)
            chosen[quantity], origin[quantity] = float(value), where
        result[column] = Tolerance(chosen["rtol"], chosen["atol"], chosen["range_tol"], origin)
    return result


def overruled_options(chosen: Mapping[str, Tolerance],
                       given: Mapping[str, float | None]) -> tuple[str, ...]:
    """For each global option given, the columns whose value a tolerance file set instead
    (a file's per-column entry is more specific, so it wins: it must be said)."""
    lines = []
    for quantity, value in given.items():
        if value is None:
            continue
        option = f"--{quantity.replace('_', '-')}"
        # a file's entry has the origin FILE:LINE; the others start with "--" or are "default"
        from_file = [tol.origin[quantity] for tol in chosen.values()
                     if not tol.origin[quantity].startswith("--")
                     and tol.origin[quantity] != "default"]
        if from_file:
            files = ", ".join(sorted({where.rsplit(":", 1)[0] for where in from_file}))
            lines.append(f"note: {files} sets {quantity} of {len(from_file)} column(s), "
                         f"overruling {option} {value:g} there (--no-tolerances: {option} "
                         "for every column)")
    return tuple(lines)


def _require_matches(name: str, columns: Sequence[str], where: str) -> None:
    if name in columns:
        return
    if is_pattern(name) and any(fnmatch.fnmatchcase(c, name) for c in columns):
        return
    raise InputError(f"{where}: names no column of the reference")


