"""The sidecar of a reference CSV: how to reproduce it and how closely to compare.

Every reference ``<name>_ref.csv`` of the project has beside it, written by the same
script that writes the CSV:

``<name>_ref.opt``
    The experiment and the comparison band, in the form of the FMI cross-check
    ``_ref.opt`` files: one ``key, value`` line each, every value a number, so that the
    cross-check readers take it (fmpy's ``fmpy.util.read_ref_opt_file`` splits a line
    at every comma and reads the value as a float; a line it cannot read as a number
    fails the whole file). Keys:

    ``StartTime``, ``StopTime``, ``StepSize``
        The experiment [s], as in the FMI cross-check: ``StepSize`` is the spacing of
        the reference's time column.
    ``OutputInterval``
        [s] ``fmpy simulate --output-interval`` of the run that reproduces the
        reference and that the tolerances were measured with (fmpy steps a
        co-simulation FMU with its output interval); it may be finer than
        ``StepSize``: the comparison is made on the reference's times. Only for the
        reference of one FMU.
    ``RelTol``, ``AbsTol``, ``AbsTol.<column>``
        The comparison band ``|result - reference| <= AbsTol + RelTol * |reference|``
        used by ``orchestrate compare``; per-column entries win over the global ones
        (``RelTol, 0.0`` and ``AbsTol, 0.0``: every compared column has its own).
    ``MeasuredError.<column>``
        Max |result - reference| measured when the tolerance was set, with the run the
        sidecar describes. ``AbsTol.<column>`` is :func:`tolerance_for` of it: 10 times
        the measured error rounded down to one digit (5 to 10 times it), but never
        below the column's band floor (:func:`band_floor`): :data:`BAND_FLOOR` times
        the column's largest magnitude, rounded up to one digit. So a band is at most
        10 times the measured error except where the floor applies: where the run
        matched to about 1e-10 of the column (to within rounding, or nearly), and a
        platform that rounds differently must pass too.

``<name>_ref.setup.json`` (:class:`ReferenceSetup`, the reference of one FMU)
    What the run that reproduces it is given, which is no number of the cross-check
    form: ``fmu`` (the FMU file, ``JointMotorRevolute.fmu``), ``input_file`` (the
    input CSV, relative to the sidecar, when the FMU has inputs) and ``start_values``
    (every parameter and start value the reference assumes, in the FMU's own type: a
    JSON number for a Real or an Integer, ``true``/``false`` for a Boolean, text for a
    String such as ``"0.0 5.0 10.0 15.0"``).

:func:`read_sidecar` reads both as one ``key -> text`` mapping, the setup's entries
under the keys ``FMU``, ``InputFile`` and ``StartValue.<variable>`` (the value as
:func:`format_value` writes it).

Band floors (docs/compare.md, "Band floors"): a CPU, libm or numpy that rounds
differently moves a reference run by at most 4.6e-11 of a column's largest magnitude
(``python -m tools.rounding_runs``: sin/cos/exp results, input samples or start values
moved by one ulp); :data:`BAND_FLOOR` is 1e-9, 22 times that, and far below any
physical effect: 2e-10 m of the lateral joint's 0.19 m, 2e-8 degrees of the
inclinometer's 10-degree reading (its resolution is 0.01 degrees).

The readers here skip blank lines and lines starting with ``#``; the writers write
none (a comment holding a comma is a line the cross-check reader cannot read).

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
from dataclasses import dataclass, field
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


SETUP_SUFFIX = ".setup.json"
#: The ``.opt`` keys under which :func:`read_sidecar` gives the setup's entries.
FMU_KEY, INPUT_KEY, START_PREFIX = "FMU", "InputFile", "StartValue."


def setup_path(opt: Path) -> Path:
    """The setup file beside the ``.opt`` sidecar ``opt``: ``X_ref.opt`` ->
    ``X_ref.setup.json``."""
    return Path(opt).with_suffix(SETUP_SUFFIX)


def _json_value(name: str, value: object) -> bool | int | float | str:
    """A start value as the setup file holds it: a bool, an int, a float (no negative
    zero) or text."""
    if isinstance(value, bool | str):
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float) and math.isfinite(value):
        return float(value) + 0.0
    raise TypeError(f"start value {name} = {value!r}: not a bool, int, finite float or str")


@dataclass(frozen=True)
class ReferenceSetup:
    """What the run that reproduces a reference of one FMU is given
    (``<name>_ref.setup.json``, see the module docstring).

    Attributes
    ----------
    fmu : str or None
        The FMU file, e.g. ``BodyTilt.fmu``.
    input_file : str or None
        The input CSV, relative to the sidecar.
    start_values : mapping
        Variable -> value, in the FMU's own type (bool, int, float or str).
    """

    fmu: str | None = None
    input_file: str | None = None
    start_values: Mapping[str, object] = field(default_factory=dict)

    @property
    def empty(self) -> bool:
        return self.fmu is None and self.input_file is None and not self.start_values

    def entries(self) -> dict[str, str]:
        """The setup as :func:`read_sidecar` gives it: ``FMU``, ``InputFile``,
        ``StartValue.<variable>`` -> text."""
        found = {} if self.fmu is None else {FMU_KEY: self.fmu}
        if self.input_file is not None:
            found[INPUT_KEY] = self.input_file
        for name, value in self.start_values.items():
            found[f"{START_PREFIX}{name}"] = format_value(value)
        return found

    def text(self) -> str:
        """The file's text: deterministic, one start value a line, ASCII."""
        data: dict[str, object] = {"schema": 1}
        if self.fmu is not None:
            data["fmu"] = self.fmu
        if self.input_file is not None:
            data["input_file"] = self.input_file
        data["start_values"] = {str(name): _json_value(str(name), value)
                                for name, value in self.start_values.items()}
        return json.dumps(data, indent=1) + "\n"

    @classmethod
    def read(cls, path: Path) -> ReferenceSetup:
        """The setup in the file ``path``.

        Raises
        ------
        ValueError
            Not JSON, or not an object of the keys above, naming the file.
        """
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except ValueError as err:
            raise ValueError(f"{path}: not JSON: {err}") from None
        values = data.get("start_values", {}) if isinstance(data, dict) else None
        if not isinstance(values, dict) or not all(
                isinstance(data.get(key), str | None) for key in ("fmu", "input_file")):
            raise ValueError(f"{path}: not a reference setup (an object of fmu, "
                             "input_file and start_values)")
        return cls(data.get("fmu"), data.get("input_file"),
                   {name: _json_value(name, value) for name, value in values.items()})


def opt_text(*, start: float, stop: float, step: float, bands: Mapping[str, float],
             measured: Mapping[str, float], output_interval: float | None = None) -> str:
    """The ``.opt`` sidecar's text: the experiment [s], ``RelTol, 0.0``, ``AbsTol, 0.0``,
    then ``AbsTol.<column>`` of ``bands`` and ``MeasuredError.<column>`` of
    ``measured`` [column unit], each value a number (the cross-check form).

    Raises
    ------
    ValueError
        An experiment the cross-check form refuses (StartTime < StopTime, 0 <= StepSize
        <= StopTime - StartTime), or a column name holding a comma (it would split the
        line).
    """
    start, stop, step = float(start), float(stop), float(step)
    if not start < stop or not 0.0 <= step <= stop - start:
        raise ValueError(f"experiment {start!r} to {stop!r} s, step {step!r} s: the "
                         "cross-check form needs StartTime < StopTime and 0 <= StepSize "
                         "<= StopTime - StartTime")
    for column in [*bands, *measured]:
        if "," in column:
            raise ValueError(f"column {column!r}: a comma would split its .opt line")
    lines = [f"StartTime, {format_value(start)}", f"StopTime, {format_value(stop)}",
             f"StepSize, {format_value(step)}"]
    if output_interval is not None:
        lines.append(f"OutputInterval, {format_value(float(output_interval))}")
    lines += ["RelTol, 0.0", "AbsTol, 0.0"]
    lines += [f"AbsTol.{column}, {format_value(float(band))}" for column, band in bands.items()]
    lines += [f"MeasuredError.{column}, {format_value(float(error))}"
              for column, error in measured.items()]
    return "\n".join(lines) + "\n"


def write_setup(opt: Path, setup: ReferenceSetup) -> Path | None:
    """Write the setup beside the sidecar ``opt`` (:func:`setup_path`); an empty setup
    removes a stale file instead (the sidecar is then the ``.opt`` alone). Returns the
    file written, or None."""
    path = setup_path(opt)
    if setup.empty:
        path.unlink(missing_ok=True)
        return None
    path.write_text(setup.text(), encoding="ascii", newline="\n")
    return path


def write_sidecar(path: Path, *, start: float, stop: float, step: float,
                  measured: Mapping[str, float], output_interval: float | None = None,
                  fmu: str | None = None, input_file: str | None = None,
                  start_values: Mapping[str, object] | None = None,
                  scales: Mapping[str, float] | None = None,
                  floors: Mapping[str, float] | None = None) -> Path:
    """Write the sidecar of one reference (see the module docstring): the ``.opt`` at
    ``path`` and, for the reference of one FMU, its setup beside it.

    Parameters
    ----------
    path : Path
        The ``.opt`` file, beside the reference CSV.
    start, stop, step : float
        The experiment [s]: the reference's first and last time, its time spacing.
    measured : mapping
        Column -> max |error| measured [column unit]; each gives ``AbsTol.<column>``
        (:func:`tolerance_for`) and ``MeasuredError.<column>``.
    output_interval : float, optional
        [s] The output interval of the fmpy run that reproduces the reference.
    fmu, input_file, start_values : optional
        The setup (:class:`ReferenceSetup`): the FMU file, the input CSV relative to
        ``path``, every start value in the FMU's type.
    scales : mapping, optional
        Column -> largest |value| of the reference [column unit], for the band floor
        (:func:`band_floor`).
    floors : mapping, optional
        Column -> absolute band floor [column unit], for a column that is zero or nearly
        everywhere.

    Returns
    -------
    Path
        ``path``.
    """
    bands = {column: tolerance_for(error, (scales or {}).get(column, 0.0),
                                   (floors or {}).get(column, 0.0))
             for column, error in measured.items()}
    path = Path(path)
    path.write_text(opt_text(start=start, stop=stop, step=step, bands=bands,
                             measured=measured, output_interval=output_interval),
                    encoding="ascii", newline="\n")
    write_setup(path, ReferenceSetup(fmu, input_file, dict(start_values or {})))
    return path


def read_opt(path: Path) -> dict[str, str]:
    """The ``key -> value`` text of an ``.opt`` file (comments and blank lines skipped).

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


def read_setup(opt: Path) -> ReferenceSetup | None:
    """The setup beside the sidecar ``opt``; None when it has none (a system's
    reference)."""
    path = setup_path(opt)
    return ReferenceSetup.read(path) if path.is_file() else None


def read_sidecar(path: Path) -> dict[str, str]:
    """The whole sidecar of the ``.opt`` file ``path`` as ``key -> text``: the
    ``.opt``'s entries, then the setup's (:meth:`ReferenceSetup.entries`).

    Raises
    ------
    ValueError
        A line that is not ``key, value``, a setup that is not one, or a key that both
        files give, naming the file.
    """
    entries = read_opt(path)
    setup = read_setup(path)
    for key, value in (setup.entries() if setup is not None else {}).items():
        if key in entries:
            raise ValueError(f"{path}: {key} is given in {setup_path(path).name} too")
        entries[key] = value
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
