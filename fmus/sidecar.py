"""The ``.opt`` sidecar of a reference CSV: how to reproduce it and how closely to compare.

Every reference ``<name>_ref.csv`` of the project has ``<name>_ref.opt`` beside it, in
the ``key, value`` line form of the FMI cross-check ``.opt`` files (the value is the
rest of the line after the first comma, so it may hold spaces), written by the same
script that writes the CSV. Keys:

``StartTime``, ``StopTime``, ``StepSize``
    The experiment [s], as in the FMI cross-check: ``StepSize`` is the spacing of the
    reference's time column.
``OutputInterval``
    [s] ``fmpy simulate --output-interval`` of the run that reproduces the reference
    and that the tolerances were measured with (fmpy steps a co-simulation FMU with
    its output interval); it may be finer than ``StepSize``: the comparison is made
    on the reference's times.
``FMU``
    The FMU file the reference is for (``JointMotor.fmu``, ...), when it is one FMU.
``InputFile``
    The input CSV (relative to the ``.opt``), when the FMU has inputs.
``StartValue.<variable>``
    Every parameter and start value the reference assumes, in the FMU's own type
    (``0`` for an Integer, ``0 5 10 15`` for a String).
``RelTol``, ``AbsTol``, ``RelTol.<column>``, ``AbsTol.<column>``
    The comparison band ``|result - reference| <= AbsTol + RelTol * |reference|`` used
    by ``orchestrate compare``; per-column entries win over the global ones.
``MeasuredError.<column>``
    Max |result - reference| measured when the tolerance was set, with the run the
    other keys describe. ``AbsTol.<column>`` is :func:`tolerance_for` of it: 10 times
    the measured error rounded down to one digit (5 to 10 times it), but never below
    the column's band floor (:func:`band_floor`): :data:`BAND_FLOOR` times the column's
    largest magnitude, rounded up to one digit. So a band is at most 10 times the
    measured error except where the floor applies: where the run matched to about
    1e-10 of the column (to within rounding, or nearly), and a platform that rounds
    differently must pass too.

Band floors (docs/compare.md, "Band floors"): a CPU, libm or numpy that rounds
differently moves a reference run by at most 4.6e-11 of a column's largest magnitude
(``python -m tests.rounding_runs``: sin/cos/exp results, input samples or start values
moved by one ulp); :data:`BAND_FLOOR` is 1e-9, 22 times that, and far below any
physical effect: 2e-10 m of the lateral joint's 0.19 m, 2e-8 degrees of the
inclinometer's 10-degree reading (its resolution is 0.01 degrees).

Lines starting with ``#`` and blank lines are comments.

A reference of a whole system (``ssp/reference/arm2_ref.csv``) also has a parameter
record ``<name>.parameters.json`` (:func:`write_parameter_record`): every parameter
value the reference computation reads or assumes, named ``INSTANCE.VARIABLE`` as in the
run record of ``orchestrate run``, with its origin, and the settings ``start_time`` and
``stop_time`` [s]. ``orchestrate compare`` lists the values in which a result's run
record differs from it (docs/compare.md, "Parameters"). It is JSON, not ``.opt`` lines,
so that the ``.opt`` holds nothing an FMI cross-check reader refuses (a non-numeric
``StartValue.*``). Only the standard library is used; nothing here runs a model.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

#: Relative size of one unit in the last place of a double.
EPS = 2.220446049250313e-16
#: Smallest band of a column, relative to its largest magnitude: 22 times the largest
#: change a rounding difference of one ulp makes in a reference run (4.6e-11, see the
#: module docstring), far below any physical effect.
BAND_FLOOR = 1e-9


def _one_digit(value: float, up: bool) -> float:
    """``value`` >= 0 rounded down (or ``up``) to one significant digit; the 1e-12 keeps
    a value that is a digit in decimal (``10 * 2e-11`` is 1.9999999999999998e-10) at it."""
    if value == 0.0:
        return 0.0
    exponent = math.floor(math.log10(value))
    mantissa = value / 10.0**exponent
    digit = (math.ceil(mantissa * (1 - 1e-12)) if up
             else math.floor(mantissa * (1 + 1e-12)))
    return float(f"{digit}e{exponent}")


def band_floor(scale: float, absolute: float = 0.0) -> float:
    """The smallest band of a column [column unit], whatever its measured error.

    Parameters
    ----------
    scale : float
        The column's largest magnitude in the reference [column unit].
    absolute : float
        A floor in the column's unit for a column that is zero or nearly everywhere,
        where a share of its own magnitude means nothing (0: none).

    Returns
    -------
    float
        ``max(BAND_FLOOR * scale, absolute)`` rounded up to one significant digit
        (between 1 and 2 times it); 0 for a column that is zero with no ``absolute``.
    """
    return _one_digit(max(BAND_FLOOR * scale, absolute), up=True)


def tolerance_for(measured: float, scale: float = 0.0, absolute: float = 0.0) -> float:
    """The absolute tolerance [column unit] for a measured max error.

    10 x the error, rounded down to one significant digit (so between 5 and 10 times
    it), or the column's :func:`band_floor` if that is larger: a run that matched the
    reference to within rounding (down to the last bit) gets a band that another
    platform's rounding cannot leave.

    Parameters
    ----------
    measured : float
        Max |result - reference| of the run [column unit].
    scale : float
        The column's largest magnitude in the reference [column unit]; 0 sets no
        relative floor.
    absolute : float
        Absolute floor [column unit] (see :func:`band_floor`).

    Returns
    -------
    float
        ``max(10 * measured rounded down, band_floor(scale, absolute))``.
    """
    return max(_one_digit(10.0 * measured, up=False), band_floor(scale, absolute))


def format_value(value: object) -> str:
    """A value as the ``.opt`` file writes it: shortest round-trip floats, ints, text."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value + 0.0)
    return str(value)


def write_sidecar(path: Path, *, start: float, stop: float, step: float,
                  output_interval: float, fmu: str | None = None,
                  input_file: str | None = None,
                  start_values: Mapping[str, object] | None = None,
                  measured: Mapping[str, float] | None = None,
                  scales: Mapping[str, float] | None = None,
                  floors: Mapping[str, float] | None = None) -> Path:
    """Write the ``.opt`` sidecar of one reference (see the module docstring).

    Parameters
    ----------
    measured : mapping, optional
        Column -> max |error| measured [column unit]; each gives ``AbsTol.<column>``
        (:func:`tolerance_for`) and ``MeasuredError.<column>``. The global band is then
        ``RelTol, 0`` and ``AbsTol, 0``: every compared column has its own entry.
    scales : mapping, optional
        Column -> largest |value| of the reference [column unit], for the band floor
        (:func:`band_floor`).
    floors : mapping, optional
        Column -> absolute band floor [column unit], for a column that is zero or nearly
        everywhere.
    """
    lines = [f"StartTime, {format_value(float(start))}",
             f"StopTime, {format_value(float(stop))}",
             f"StepSize, {format_value(float(step))}",
             f"OutputInterval, {format_value(float(output_interval))}"]
    if fmu is not None:
        lines.append(f"FMU, {fmu}")
    if input_file is not None:
        lines.append(f"InputFile, {input_file}")
    for name, value in (start_values or {}).items():
        lines.append(f"StartValue.{name}, {format_value(value)}")
    if measured:
        lines += ["RelTol, 0.0", "AbsTol, 0.0"]
        for column, error in measured.items():
            band = tolerance_for(error, (scales or {}).get(column, 0.0),
                                 (floors or {}).get(column, 0.0))
            lines.append(f"AbsTol.{column}, {format_value(band)}")
        for column, error in measured.items():
            lines.append(f"MeasuredError.{column}, {format_value(float(error))}")
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="ascii", newline="\n")
    return path


def read_sidecar(path: Path) -> dict[str, str]:
    """The ``key -> value`` text of a sidecar (comments and blank lines skipped).

    Raises
    ------
    ValueError
        A line that is not ``key, value``, naming the file and line.
    """
    entries: dict[str, str] = {}
    for number, raw in enumerate(Path(path).read_text(encoding="utf-8").splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        key, sep, value = line.partition(",")
        if not sep or not key.strip():
            raise ValueError(f"{path}: line {number}: {line!r} is not 'key, value'")
        entries[key.strip()] = value.strip()
    return entries


def write_parameter_record(path: Path, parameters: Sequence[Mapping[str, object]], *,
                           reference: str, written_by: str,
                           settings: Mapping[str, object] | None = None) -> Path:
    """Write the parameter record ``<name>.parameters.json`` of a reference.

    Parameters
    ----------
    path : Path
        The file to write, beside the reference CSV.
    parameters : sequence of mapping
        ``{"name": "INSTANCE.VARIABLE", "value": ..., "origin": "..."}`` per value the
        reference computation reads or assumes, in the parameter's own unit (SI, as the
        parameter sets give it) and type (number, Boolean or text).
    reference : str
        The reference CSV's file name.
    written_by : str
        The script that writes the reference, relative to the repository.
    settings : mapping, optional
        ``start_time`` and ``stop_time`` [s] of the reference.

    Returns
    -------
    Path
        ``path``. The text is deterministic: one parameter per line, floats in their
        shortest round-trip form, a newline at the end.
    """
    head = {"schema": 1, "reference": reference, "written_by": written_by,
            "settings": dict(settings or {})}
    lines = ["{"] + [f" {json.dumps(key)}: {json.dumps(value)}," for key, value in head.items()]
    entries = [f"  {json.dumps(dict(entry))}" for entry in parameters]
    lines += [' "parameters": [', ",\n".join(entries), " ]", "}"]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="ascii", newline="\n")
    return path
