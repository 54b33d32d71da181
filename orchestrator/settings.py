"""What a run is asked to do, in one place: :class:`RunSettings`, the step and
algorithm a run takes when nobody chose them (:func:`stepping`), the one reading of
``INSTANCE.VARIABLE=VALUE`` (:func:`split_assignment`, :func:`is_variable_name`) and of
a finite number written as text (:func:`finite_number`) that the command line, the API
and the sweeps share, and the checks that turn a caller's arguments (the Python API's,
a sweep's) into settings, each refusing a bad value with a
:class:`~orchestrator.errors.UsageError` that names the argument.

This module sits on the lowest floor beside :mod:`.errors`: the master, the run, the
API and the study engine all read their settings from here.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import UsageError
from .values import parse_decimal

if TYPE_CHECKING:  # pragma: no cover
    from .ssp.reader import SystemDescription

#: Communication step [s] of a system whose SSD names none and of no --step-size.
DEFAULT_STEP_SIZE = 1e-3
#: Coupling algorithm of a system whose SSD names none and of no --algorithm.
DEFAULT_ALGORITHM = "gauss-seidel"


#: INSTANCE.VARIABLE: an instance name (SSD names may hold blanks and quotes), a dot, a
#: variable name (which may hold further dots: ``drive.tau.rate``); no ``=``, no blank at
#: either end or around the first dot.
VARIABLE_NAME = re.compile(r"[^\s=.](?:[^=.]*[^\s=.])?\.[^\s=](?:[^=]*[^\s=])?")


def is_variable_name(name: str) -> bool:
    """Whether ``name`` is INSTANCE.VARIABLE (:data:`VARIABLE_NAME`)."""
    return VARIABLE_NAME.fullmatch(name) is not None


def split_assignment(text: str) -> tuple[str, str]:
    """``INSTANCE.VARIABLE=VALUE`` -> (name, value text), both stripped.

    Raises
    ------
    ValueError
        No ``=``, or a name that is not INSTANCE.VARIABLE; the message quotes ``text``.
    """
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not is_variable_name(name):
        raise ValueError(f"{text!r} is not INSTANCE.VARIABLE=VALUE")
    return name, value.strip()


def finite_number(text: str) -> float:
    """``text`` as a finite number, read as a CSV reader reads it
    (:func:`~orchestrator.values.parse_decimal`: no digit separators, no hexadecimal).

    Raises
    ------
    ValueError
        With the reason for the caller to put after the quoted text: ``is not a
        number`` or ``is not a finite number``.
    """
    try:
        value = parse_decimal(text)
    except ValueError:
        raise ValueError("is not a number") from None
    if not math.isfinite(value):
        raise ValueError("is not a finite number")
    return value


@dataclass(frozen=True)
class RunSettings:
    """What the command line (or a caller) asks for; ``None`` means: from the SSD."""

    stop_time: float | None = None
    step_size: float | None = None
    algorithm: str | None = None
    overrides: tuple[tuple[str, str], ...] = ()
    parameter_sets: tuple[Path, ...] = ()
    variables: tuple[str, ...] | None = None
    event_times: tuple[float, ...] = ()
    strict: bool = False
    allow_outside_sources: bool = False
    # Error-controlled stepping (orchestrator.adaptive): TOL, and the step limits [s].
    tolerance: float | None = None
    min_step: float | None = None
    max_step: float | None = None
    # User verdicts (orchestrator.judges): conditions (text or parsed) that fail the run,
    # and the metrics whose names they may use.
    fail_if: tuple[Any, ...] = ()
    fail_if_metrics: tuple[Any, ...] = ()


def stepping(desc: SystemDescription, settings: RunSettings) -> tuple[float, str, str, str]:
    """(step [s], its origin, algorithm, its origin): the command line first, then the
    SSD, then the defaults (1 ms, Gauss-Seidel)."""
    if settings.step_size is not None:
        step, origin = settings.step_size, "--step-size"
    elif desc.step_size is not None:
        step, origin = desc.step_size, desc.step_size_origin or "SSD"
    else:
        step, origin = DEFAULT_STEP_SIZE, "default"
    algorithm = settings.algorithm or desc.algorithm or DEFAULT_ALGORITHM
    algorithm_origin = ("--algorithm" if settings.algorithm else
                        "SSD annotation" if desc.algorithm else "default")
    return step, origin, algorithm, algorithm_origin


def parameter_text(name: str, value: Any) -> str:
    """A ``parameters`` value as the text ``--set`` would take."""
    from .study.cases import value_text

    if isinstance(value, (bool, np.bool_, int, np.integer, float, np.floating, str)):
        return value_text(value)  # the same text a sweep's case gives the value
    if isinstance(value, (Sequence, np.ndarray)) and not isinstance(value, (bytes, bytearray)):
        return " ".join(parameter_text(name, item) for item in value)
    raise UsageError(f"parameters['{name}']: {type(value).__name__} {value!r} is not a "
                     "number, bool, string or sequence of numbers")


def parameter_overrides(parameters: Mapping[str, Any] | None) -> tuple[tuple[str, str], ...]:
    if parameters is not None and not isinstance(parameters, Mapping):
        raise UsageError(f"parameters: {type(parameters).__name__} {parameters!r} is not a "
                         "mapping of INSTANCE.VARIABLE to value (e.g. {'gain.k': 2})")
    if not parameters:
        return ()
    pairs = []
    for name, value in parameters.items():
        if not isinstance(name, str) or not is_variable_name(name):
            raise UsageError(f"parameters: {name!r} is not 'INSTANCE.VARIABLE'")
        pairs.append((name, parameter_text(name, value)))
    return tuple(pairs)


def variables_argument(variables: str | Iterable[str] | None) -> tuple[str, ...] | None:
    if variables is None:
        return None
    if isinstance(variables, str):
        variables = variables.split(",")
    chosen = tuple(v.strip() for v in variables if v.strip())
    if not chosen:
        raise UsageError("variables: no column named")
    return chosen


def path_argument(name: str, value: Any) -> Path:
    """``value`` (a ``str`` or path-like) as an absolute path, resolved while no FMU
    library is being loaded (:data:`orchestrator.slave.WORKING_FOLDER_LOCK`): fmpy
    changes the process's working folder for that moment, so a relative path resolved
    by another thread then would point into the FMU's files."""
    import os

    from .slave import absolute_path

    if isinstance(value, bytes) or not isinstance(value, (str, os.PathLike)):
        raise UsageError(f"{name}: {type(value).__name__} {value!r} is not a path")
    if not str(value):
        raise UsageError(f"{name}: an empty path")
    return absolute_path(value)


def paths_argument(name: str, values: Any) -> tuple[Path, ...]:
    """A sequence of paths (see :func:`path_argument`); one path alone is refused, since
    a string is a sequence of letters."""
    import os

    if isinstance(values, (str, bytes, os.PathLike)):
        raise UsageError(f"{name}: {values!r} is one path; give a list of paths "
                         f"({name}=[{str(values)!r}])")
    if not isinstance(values, Iterable):
        raise UsageError(f"{name}: {type(values).__name__} {values!r} is not a list of paths")
    return tuple(path_argument(f"{name}[{k}]", value) for k, value in enumerate(values))


def flag_argument(name: str, value: Any) -> bool:
    """``value`` if it is a bool (numpy's too); any other value is refused: ``"no"``
    would otherwise be true."""
    if not isinstance(value, (bool, np.bool_)):
        raise UsageError(f"{name}: {value!r} is not True or False")
    return bool(value)


def seconds_argument(name: str, values: Any) -> tuple[float, ...]:
    """A sequence of times [s], each checked by :func:`number_argument`."""
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise UsageError(f"{name}: {values!r} is not a list of numbers of seconds")
    return tuple(number_argument(f"{name}[{k}]", value)  # type: ignore[misc]
                 for k, value in enumerate(values))


def number_argument(name: str, value: float | None) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise UsageError(f"{name}: {value!r} is not a number of seconds")
    value = float(value)
    if not math.isfinite(value):
        raise UsageError(f"{name}: {value!r} is not finite")
    return value


def conditions_argument(fail_if: Any) -> tuple[str, ...]:
    """``fail_if``: one condition or a sequence of them, each text."""
    items = [fail_if] if isinstance(fail_if, str) else fail_if
    if not isinstance(items, Sequence) or not all(isinstance(c, str) for c in items):
        raise UsageError(f"fail_if: {fail_if!r} is not a condition or a list of them "
                         "(text, such as 'max(x.y) > 1')")
    return tuple(items)
