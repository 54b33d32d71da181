"""Values of every FMI 2.0 type in result files: CSV cells, header, numpy dtypes.

The CSV layout (RFC 4180, one header row, ``time`` first):

* every name in the header is quoted, an embedded ``"`` doubled (``a"b`` -> ``"a""b"``),
  so a component or variable name containing ``"``, ``,`` or a line break reads back
  unchanged with any RFC 4180 reader (Python's :mod:`csv`, pandas);
* Real values: 17 significant digits (``%.17g``: every double round-trips exactly);
* Integer and Enumeration values: the integer (``-3``); Boolean values: ``1`` or ``0``;
* String values: always quoted, an embedded ``"`` doubled, so an empty string (``""``)
  and a string that looks like a number (``"1.5"``) stay distinguishable for a reader
  that keeps the quoting.

The text files a user hands the product beside a system (case files, metric files) are
read with :func:`read_text_within`: at most a stated number of bytes, so that a wrong
path (``/dev/zero``, a multi-gigabyte log) is refused in one line instead of filling
the memory.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

# A number as the field's CSV readers and writers know it: ASCII digits, an optional
# sign, decimal point and exponent, or inf/infinity/nan; blanks around it. Python's
# float also takes digit separators ("1_5" is 15) and any script's digits ("١٢" is 12),
# which no CSV tool reads so.
_DECIMAL = re.compile(r"[ \t]*[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
                      r"|inf|infinity|nan)[ \t]*", re.IGNORECASE)

#: FMI 2.0 types whose values are integers (Enumeration values are their item numbers).
INTEGER_TYPES = ("Integer", "Enumeration")
NUMERIC_TYPES = ("Real", "Integer", "Enumeration", "Boolean")


def parse_decimal(text: str) -> float:
    """``text`` as a number the way a CSV reader of the field reads it.

    Raises
    ------
    ValueError
        ``text`` is not a plain decimal or scientific number (nor inf, nan): digit
        separators, non-ASCII digits, hexadecimal and the like are refused, where
        ``float`` would read ``1_5`` as 15.
    """
    if not _DECIMAL.fullmatch(text):
        raise ValueError(f"{text!r} is not a decimal number")
    return float(text)


def read_text_within(path: Path, limit: int, what: str) -> str:
    """The UTF-8 text of ``path`` (a byte-order mark taken off), at most ``limit`` bytes.

    Parameters
    ----------
    path : Path
        The file; it is read once, without asking its size first, so a device or pipe
        (``/dev/zero``) is bounded too.
    limit : int
        Largest size accepted [B].
    what : str
        How messages name the file (``--cases cases.csv``).

    Raises
    ------
    FileNotFoundError
        No such file (the caller words it).
    OSError, UnicodeDecodeError
        Unreadable, or not UTF-8.
    ValueError
        Larger than ``limit``; the message names ``what`` and the limit.
    """
    with open(path, "rb") as handle:
        data = handle.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"{what}: larger than {limit} bytes, the most such a file may "
                         "hold (is it the right file?)")
    return data.decode("utf-8-sig")


def csv_field(text: str) -> str:
    """``text`` as one quoted RFC 4180 field: ``a"b,c`` -> ``"a""b,c"``."""
    return '"' + text.replace('"', '""') + '"'


def csv_header(columns: Sequence[str]) -> str:
    """The header line (with its newline): ``time``, then every column, all quoted."""
    return ",".join(csv_field(name) for name in ["time", *columns]) + "\n"


def column_types(columns: Sequence[str], info_columns: Sequence[Any]) -> list[str]:
    """The FMI type of each column from the run's ``ColumnInfo`` list (``Real`` when the
    run describes no columns, e.g. a test port without a system)."""
    if len(info_columns) != len(columns):
        return ["Real"] * len(columns)
    return [getattr(info, "type", "Real") or "Real" for info in info_columns]


class RowFormat:
    """Formats one row (time, values) as a CSV line, per column type.

    Parameters
    ----------
    types : sequence of str
        FMI type of each value column (``Real``, ``Integer``, ``Boolean``, ``String``,
        ``Enumeration``).
    """

    def __init__(self, types: Sequence[str]) -> None:
        specs = ["%.17g"]
        for var_type in types:
            if var_type == "String":
                specs.append("%s")
            elif var_type in INTEGER_TYPES or var_type == "Boolean":
                specs.append("%d")
            else:
                specs.append("%.17g")
        self._template = ",".join(specs) + "\n"
        self._strings = [index for index, var_type in enumerate(types) if var_type == "String"]

    def __call__(self, time: float, values: Sequence[Any]) -> str:
        if self._strings:
            values = list(values)
            for index in self._strings:
                values[index] = csv_field(str(values[index]))
        return self._template % (time, *values)


def numpy_dtype(var_type: str) -> Any:
    """The numpy dtype of a result column of FMI type ``var_type``."""
    if var_type in INTEGER_TYPES:
        return np.int64
    if var_type == "Boolean":
        return np.bool_
    if var_type == "String":
        return object
    return np.float64
