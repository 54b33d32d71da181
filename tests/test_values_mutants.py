"""Exact answers for :mod:`orchestrator.values`, closing the gaps mutation testing found.

Run: ``python -m tools.mutation orchestrator/values.py --tests tests/test_types.py
tests/test_values_mutants.py --max-children 1``.
"""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from orchestrator.master import ColumnInfo
from orchestrator.values import (
    INTEGER_TYPES,
    NUMERIC_TYPES,
    RowFormat,
    column_types,
    csv_field,
    csv_header,
    numpy_dtype,
)


def _info(name: str, var_type: str | None) -> ColumnInfo:
    return ColumnInfo(name=name, component="c", variable=name, type=var_type)  # type: ignore


def test_csv_field_quotes_and_doubles_embedded_quotes() -> None:
    assert csv_field('a"b,c') == '"a""b,c"'
    assert csv_field("") == '""'


def test_csv_header_starts_with_time_and_ends_with_newline() -> None:
    assert csv_header(["m.x", 'q"r']) == '"time","m.x","q""r"\n'
    assert csv_header([]) == '"time"\n'


def test_column_types_reads_each_info_type() -> None:
    infos = [_info("a", "Integer"), _info("b", "String"), _info("c", None)]
    assert column_types(["a", "b", "c"], infos) == ["Integer", "String", "Real"]


def test_column_types_without_a_type_attribute_is_real() -> None:
    assert column_types(["a"], [object()]) == ["Real"]


def test_column_types_with_mismatched_info_is_all_real() -> None:
    assert column_types(["a", "b"], [_info("a", "Integer")]) == ["Real", "Real"]
    assert column_types(["a"], []) == ["Real"]


def test_row_format_every_type_exactly() -> None:
    row = RowFormat(["Real", "Integer", "Enumeration", "Boolean", "String"])
    line = row(1e-20, [float("nan"), 2**60 + 1, -3, True, 'x"y'])
    # 17 significant digits in lower case ('e', 'nan'); integers exactly, not as floats
    assert line == ('9.9999999999999995e-21,nan,1152921504606846977,-3,1,"x""y"\n')


def test_row_format_real_keeps_lower_case_exponent_and_infinity() -> None:
    assert RowFormat(["Real"])(0.5, [float("inf")]) == "0.5,inf\n"
    assert RowFormat(["Unknown"])(0.0, [1e300]) == "0,1.0000000000000001e+300\n"


def test_row_format_quotes_every_string_column_by_position() -> None:
    row = RowFormat(["Real", "String", "Integer", "String"])
    values = (1.5, "", 7, 12)
    assert row(2.0, values) == '2,1.5,"",7,"12"\n'
    assert values == (1.5, "", 7, 12)  # the caller's values are not rewritten
    parsed = next(csv.reader(io.StringIO(row(2.0, values))))
    assert parsed == ["2", "1.5", "", "7", "12"]


def test_row_format_without_strings_accepts_a_tuple() -> None:
    assert RowFormat(["Integer", "Boolean"])(0.25, (4, False)) == "0.25,4,0\n"


@pytest.mark.parametrize(("var_type", "dtype"), [
    ("Real", np.float64), ("Integer", np.int64), ("Enumeration", np.int64),
    ("Boolean", np.bool_), ("String", object), ("Unknown", np.float64),
])
def test_numpy_dtype_per_type(var_type: str, dtype: object) -> None:
    assert numpy_dtype(var_type) is dtype


def test_numeric_types_are_exactly_those_without_an_object_dtype() -> None:
    fmi_types = ("Real", "Integer", "Enumeration", "Boolean", "String")
    assert {t for t in fmi_types if numpy_dtype(t) is not object} == set(NUMERIC_TYPES)
    assert {t for t in fmi_types if numpy_dtype(t) is np.int64} == set(INTEGER_TYPES)
