"""Every FMI 2.0 type (Real, Integer, Boolean, String, Enumeration) through connections,
parameters (SSV and ``--set``), the CSV, the Recorder and the API, the run record,
``--plot`` and ``compare`` — on the CoTypes test FMU (tests/support/fmus/CoTypes.py).

The system: ``src`` and ``dst`` are both CoTypes; ``src.y_T -> dst.u_T`` for every type
T, so ``dst.e_T`` (= ``dst.u_T``) shows what crossed the connection and ``src.y_T``
(= ``src.p_T``) what was set. Values are exact: nothing is computed.
"""

from __future__ import annotations

import csv
import io
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import orchestrator
from fmus.build import FmuSource, build_fmu
from orchestrator.check import compare, format_comparison, read_table
from orchestrator.cli import main
from orchestrator.errors import InputError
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
from tests.support.ssp_helpers import TEST_FMUS, component, connection, write_ssd

pytestmark = pytest.mark.integration

TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
#: The FMU's start values (tests/support/fmus/CoTypes.py START), as the results hold them.
DEFAULTS = {"Real": 0.5, "Integer": 7, "Boolean": True, "String": 'start, "quoted"',
            "Enumeration": 2}
#: --set text -> value in the results, per type (every value differs from the default).
SET = {"Real": ("2.5", 2.5), "Integer": ("-4", -4), "Boolean": ("false", False),
       "String": ('hé "x",y', 'hé "x",y'), "Enumeration": ("3", 3)}
STEPS = 3  # stop time 0.3 s, step 0.1 s


@pytest.fixture(scope="module")
def types_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_fmu(FmuSource("CoTypes", TEST_FMUS, ()), tmp_path_factory.mktemp("cotypes"))


def write_types_system(folder: Path, fmu: Path, names: tuple[str, str] = ("src", "dst"),
                       types: tuple[str, ...] = TYPES) -> Path:
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    shutil.copy(fmu, folder / "resources" / fmu.name)
    src, dst = names
    return write_ssd(folder, [component(src, "CoTypes"), component(dst, "CoTypes")],
                     [connection(f"{src}.y_{t}", f"{dst}.u_{t}") for t in types],
                     stop_time=0.3, step_size=0.1)


@pytest.fixture
def folder(tmp_path: Path, types_fmu: Path) -> Path:
    write_types_system(tmp_path / "sys", types_fmu)
    return tmp_path / "sys"


def as_result(var_type: str, value: object) -> object:
    """A value as the API result holds it: float for numeric types, str for String."""
    return value if var_type == "String" else float(value)  # type: ignore[arg-type]


@pytest.mark.parametrize("var_type", TYPES)
def test_a_set_value_flows_through_a_connection(folder: Path, var_type: str) -> None:
    text, value = SET[var_type]
    result = orchestrator.simulate(folder, parameters={f"src.p_{var_type}": text})
    assert result.status == "completed"
    expected = [as_result(var_type, value)] * (STEPS + 1)
    assert list(result[f"src.y_{var_type}"]) == expected
    assert list(result[f"dst.e_{var_type}"]) == expected  # crossed the connection
    assert list(result[f"dst.y_{var_type}"]) == [as_result(var_type, DEFAULTS[var_type])] * (
        STEPS + 1)


def _ssv(path: Path, entries: list[tuple[str, str, str]]) -> Path:
    rows = "".join(f'<ssv:Parameter name="{name}"><ssv:{kind} value="{text}"/></ssv:Parameter>'
                   for name, kind, text in entries)
    path.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet version="1.0" '
                    'name="set" xmlns:ssv="http://ssp-standard.org/SSP1/'
                    f'SystemStructureParameterValues"><ssv:Parameters>{rows}</ssv:Parameters>'
                    "</ssv:ParameterSet>\n")
    return path


def test_every_type_from_a_parameter_set(folder: Path, tmp_path: Path) -> None:
    """SSV values of every type; an Enumeration is given as its ssv:Integer item value."""
    ssv = _ssv(tmp_path / "set.ssv", [
        ("src.p_Real", "Real", "-1.25"), ("src.p_Integer", "Integer", "2147483647"),
        ("src.p_Boolean", "Boolean", "false"), ("src.p_String", "String", "a &amp; &quot;b&quot;"),
        ("src.p_Enumeration", "Integer", "1")])
    result = orchestrator.simulate(folder, parameter_sets=[ssv])
    assert result["dst.e_Real"][-1] == -1.25
    assert result["dst.e_Integer"][-1] == 2147483647  # the 32-bit maximum crosses intact
    assert result["dst.e_Boolean"][-1] == 0.0
    assert result["dst.e_String"][-1] == 'a & "b"'
    assert result["dst.e_Enumeration"][-1] == 1.0


def test_csv_cells_per_type_read_back_exactly(folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "out.csv"
    args = [str(folder), "-o", str(out), "-q"]
    for var_type in TYPES:
        args += ["--set", f"src.p_{var_type}={SET[var_type][0]}"]
    assert main(args) == 0
    lines = out.read_text(encoding="utf-8").splitlines()
    header = next(csv.reader([lines[0]]))
    last = dict(zip(header, next(csv.reader([lines[-1]])), strict=True))
    assert last["time"] == "0.29999999999999999"
    assert (last["dst.e_Real"], last["dst.e_Integer"], last["dst.e_Boolean"],
            last["dst.e_String"], last["dst.e_Enumeration"]) == ("2.5", "-4", "0", 'hé "x",y', "3")
    # The raw text: every String quoted, embedded quotes doubled (RFC 4180).
    assert '"hé ""x"",y"' in lines[-1] and '"step ""3"", ok"' in lines[-1]
    assert [last["dst.count"], last["dst.odd"], last["dst.label"], last["dst.phase"]] == [
        "3", "1", 'step "3", ok', "1"]  # 3 steps: odd, phase 1 + 3 mod 3


def test_run_record_lists_types_and_summary_values_of_every_type(folder: Path,
                                                                  tmp_path: Path) -> None:
    out = tmp_path / "out.csv"
    assert main([str(folder), "-o", str(out), "-q"]) == 0
    record = json.loads(out.with_suffix(".run.json").read_text())
    types = {c["name"]: c["type"] for c in record["columns"]}
    assert {types[f"dst.e_{t}"] for t in TYPES} == set(TYPES)
    values = {(v["component"], v["label"]): v["value"] for v in record["summary_values"]}
    # count: max 3 (Integer); odd: final True after 3 steps (a bool, not 1); label: final.
    assert values[("src", "steps")] == 3
    assert values[("src", "odd")] is True
    assert values[("dst", "label")] == 'step "3", ok'


def test_recorder_and_api_keep_each_type(folder: Path) -> None:
    result = orchestrator.simulate(folder)
    frame = result.dataframe()
    assert frame["dst.e_Integer"].dtype == np.int64
    assert frame["dst.e_Boolean"].dtype == np.bool_
    assert frame["dst.e_Real"].dtype == np.float64
    assert list(frame["dst.label"]) == [f'step "{n}", ok' for n in range(STEPS + 1)]
    assert list(frame["dst.phase"]) == [1, 2, 3, 1]
    table = result.structured()
    assert list(table["src.label"]) == [f'step "{n}", ok' for n in range(STEPS + 1)]
    assert np.isnan(result.values[:, result.columns.index("src.label")]).all()


def test_validate_passes_a_system_with_string_connections(folder: Path,
                                                          capsys: pytest.CaptureFixture) -> None:
    assert main(["validate", str(folder)]) == 0
    assert "every FMU initialized" in capsys.readouterr().out


def test_plot_skips_string_columns_with_a_note(folder: Path, tmp_path: Path) -> None:
    from orchestrator.observers import Recorder
    from orchestrator.plotting import not_plotted, plot_results
    from orchestrator.run import run_ssp

    recorder = Recorder()
    run_ssp(folder, observers=[recorder])
    strings = [f"{c}.{v}" for c in ("src", "dst") for v in ("y_String", "e_String", "label")]
    assert sorted(not_plotted(recorder)) == sorted(strings)
    pages = plot_results(recorder, tmp_path / "plot.png")
    drawn = {line.get_label() for page in pages for axis in page.figure.axes
             for line in axis.get_lines()}
    assert "odd" in drawn and "e_Enumeration" in drawn and "label" not in drawn
    note = " ".join(text.get_text() for page in pages for text in page.figure.texts)
    assert note.startswith("not plotted (String): src.y_String, src.e_String, src.label")
    assert all(page.path.stat().st_size > 0 for page in pages)


def test_compare_names_string_columns_and_compares_the_rest(folder: Path,
                                                            tmp_path: Path) -> None:
    out, ref = tmp_path / "out.csv", tmp_path / "ref.csv"
    assert main([str(folder), "-o", str(out), "-q"]) == 0
    assert main([str(folder), "-o", str(ref), "-q", "--set", "src.p_String=other"]) == 0
    comparison = compare(out, ref)
    assert comparison.passed  # String columns differ, but are not compared
    assert "src.y_String" in comparison.not_numeric and len(comparison.columns) == 22
    assert ("6 non-numeric reference column(s) not compared: src.y_String"
            in format_comparison(comparison))
    assert main([str(folder), "-o", str(ref), "-q", "--set", "src.p_Integer=8"]) == 0
    assert not compare(out, ref).passed  # a numeric type still compares


def test_compare_reads_a_string_column_without_a_run_record(tmp_path: Path) -> None:
    path = tmp_path / "plain.csv"
    path.write_text('"time","x","s"\n0,1,"a"\n1,2,"b, ""c"""\n')
    table = read_table(path)
    assert table.names == ("x",) and table.text == {"s": ("a", 'b, "c"')}
    # A column that is numeric in the reference but text in the result is an error.
    reference = tmp_path / "ref.csv"
    reference.write_text('"time","s"\n0,1\n1,2\n')
    with pytest.raises(InputError, match=r"column 's' is not numeric, but it is in the "
                                         r"reference"):
        compare(path, reference)


@pytest.mark.parametrize("text, message", [
    ("src.p_Integer=2147483648", "value 2147483648 is outside the 32-bit range of FMI 2.0 "
                                 "Integer [-2147483648, 2147483647]"),
    ("src.p_Integer=4294967299", "value 4294967299 is outside the 32-bit range"),
    ("src.p_Integer=-2147483649", "value -2147483649 is outside the 32-bit range"),
    ("src.p_Enumeration=4294967298", "value 4294967298 is outside the 32-bit range of FMI "
                                     "2.0 Enumeration"),
    ("src.p_Enumeration=4", "value 4 is not an item of enumeration 'Phase' (1 (a), 2 (b), "
                            "3 (c))"),
    ("src.p_Boolean=yes", "value 'yes' does not fit type Boolean"),
    ("src.p_Integer=1.5", "value '1.5' does not fit type Integer"),
])
def test_out_of_range_values_are_refused(folder: Path, tmp_path: Path, text: str,
                                         message: str, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "out.csv"
    assert main([str(folder), "-o", str(out), "-q", "--set", text]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and f"--set {text}" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("text", ["4294967299", "2147483648", "-2147483649"])
def test_out_of_range_integer_in_a_parameter_set_is_refused(folder: Path, tmp_path: Path,
                                                            text: str) -> None:
    """The SSV schema types ssv:Integer as xs:int (32 bits): refused with file and line."""
    ssv = _ssv(tmp_path / "big.ssv", [("src.p_Integer", "Integer", text)])
    with pytest.raises(InputError, match=rf"big.ssv: invalid against the SSP 1.0 schema .*"
                                         rf"line 2: .*'{text}' is not a valid value of the "
                                         r"atomic type 'xs:int'"):
        orchestrator.simulate(folder, parameter_sets=[ssv])


def test_integer_minimum_crosses_a_connection(folder: Path) -> None:
    result = orchestrator.simulate(folder, parameters={"src.p_Integer": -2**31})
    assert result["dst.e_Integer"][-1] == -2147483648


@pytest.mark.parametrize("text", ["", ",", '"', '""', "a\nb", "ü€😀", " lead", "1.5",
                                  "x" * 1000])
def test_awkward_strings_round_trip_through_fmu_and_csv(folder: Path, tmp_path: Path,
                                                        text: str) -> None:
    out = tmp_path / "out.csv"
    result = orchestrator.simulate(folder, parameters={"src.p_String": text}, output=out)
    assert list(result["dst.e_String"]) == [text] * (STEPS + 1)
    with out.open(newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    column = rows[0].index("dst.e_String")
    assert [row[column] for row in rows[1:]] == [text] * (STEPS + 1)


@given(st.lists(st.text(), min_size=1, max_size=4),
       st.lists(st.text(alphabet=st.characters(blacklist_categories=("Cs",))), min_size=1,
                max_size=4))
def test_header_and_string_cells_round_trip_any_text(names: list[str], cells: list[str]) -> None:
    """Any column name and any String value read back unchanged by an RFC 4180 reader."""
    header = csv_header(names)
    line = RowFormat(["String"] * len(cells))(0.25, cells)
    rows = list(csv.reader((header + line).splitlines(keepends=True)))
    assert rows == [["time", *names], ["0.25", *cells]]


def write_signal_system(folder: Path, fmu: Path) -> Path:
    """``src``'s step counters of every type feed ``dst``'s probes: count -> u_Integer,
    odd -> u_Boolean, label -> u_String, phase -> u_Enumeration, count -> u_Real
    (Integer feeds Real)."""
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    shutil.copy(fmu, folder / "resources" / fmu.name)
    pairs = [("count", "Integer"), ("odd", "Boolean"), ("label", "String"),
             ("phase", "Enumeration"), ("count", "Real")]
    return write_ssd(folder, [component("src", "CoTypes"), component("dst", "CoTypes")],
                     [connection(f"src.{out}", f"dst.u_{t}") for out, t in pairs],
                     stop_time=0.3, step_size=0.1)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_time_varying_values_of_every_type_cross_at_every_row(
        tmp_path: Path, types_fmu: Path, algorithm: str) -> None:
    """dst's probes are direct feedthrough, so the settle pass makes every row consistent:
    dst.e_T equals the src output feeding it at every recorded time, with either policy."""
    folder = write_signal_system(tmp_path / "sys", types_fmu)
    result = orchestrator.simulate(folder, algorithm=algorithm)
    assert list(result["src.count"]) == [0, 1, 2, 3]
    assert list(result["dst.e_Integer"]) == [0, 1, 2, 3]
    assert list(result["dst.e_Real"]) == [0.0, 1.0, 2.0, 3.0]
    assert list(result["dst.e_Boolean"]) == [0, 1, 0, 1]
    assert list(result["dst.e_String"]) == [f'step "{n}", ok' for n in range(4)]
    assert list(result["dst.e_Enumeration"]) == [1, 2, 3, 1]


def test_string_columns_can_be_chosen_with_variables(folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "out.csv"
    assert main([str(folder), "-o", str(out), "-q", "--variables",
                 "dst.e_String,src.label"]) == 0
    assert out.read_text().splitlines() == [
        '"time","dst.e_String","src.label"',
        '0,"start, ""quoted""","step ""0"", ok"',
        '0.10000000000000001,"start, ""quoted""","step ""1"", ok"',
        '0.20000000000000001,"start, ""quoted""","step ""2"", ok"',
        '0.29999999999999999,"start, ""quoted""","step ""3"", ok"']


@pytest.mark.parametrize("text, value", [("a", 1), ("c", 3), (" b ", 2), ("2", 2)])
def test_enumeration_set_by_item_name(folder: Path, text: str, value: int) -> None:
    result = orchestrator.simulate(folder, parameters={"src.p_Enumeration": text})
    assert list(result["dst.e_Enumeration"]) == [value] * (STEPS + 1)


def test_enumeration_from_a_parameter_set_by_item_name(folder: Path, tmp_path: Path) -> None:
    ssv = _ssv(tmp_path / "enum.ssv", [("src.p_Enumeration", "Enumeration", "c")])
    result = orchestrator.simulate(folder, parameter_sets=[ssv])
    assert result["dst.e_Enumeration"][-1] == 3


def test_unknown_enumeration_item_is_refused(folder: Path) -> None:
    with pytest.raises(InputError, match=r"--set src.p_Enumeration=d -> src.p_Enumeration: "
                                         r"value 'd' is not an item of enumeration 'Phase' "
                                         r"\(1 \(a\), 2 \(b\), 3 \(c\)\)"):
        orchestrator.simulate(folder, parameters={"src.p_Enumeration": "d"})


@pytest.mark.parametrize("variable, kind, text", [
    ("src.p_String", "Real", "1.5"), ("src.p_Boolean", "String", "true"),
    ("src.p_Integer", "Real", "2.0"), ("src.p_Real", "Boolean", "true"),
    ("src.p_Enumeration", "String", "a"), ("src.p_String", "Integer", "3")])
def test_parameter_set_type_must_match_the_variable(folder: Path, tmp_path: Path,
                                                    variable: str, kind: str, text: str) -> None:
    ssv = _ssv(tmp_path / "typed.ssv", [(variable, kind, text)])
    var_type = variable.split("_", 1)[1]
    with pytest.raises(InputError, match=rf"an ssv:{kind} value cannot set {var_type} "
                                         rf"variable '{variable}'"):
        orchestrator.simulate(folder, parameter_sets=[ssv])


def test_integer_parameter_set_value_may_set_a_real(folder: Path, tmp_path: Path) -> None:
    ssv = _ssv(tmp_path / "int.ssv", [("src.p_Real", "Integer", "-3")])
    assert orchestrator.simulate(folder, parameter_sets=[ssv])["dst.e_Real"][-1] == -3.0


def test_enumerations_with_other_items_cannot_be_connected(tmp_path: Path,
                                                           types_fmu: Path) -> None:
    folder = tmp_path / "sys"
    (folder / "resources").mkdir(parents=True)
    shutil.copy(types_fmu, folder / "resources" / "CoTypes.fmu")
    with zipfile.ZipFile(types_fmu) as old, \
            zipfile.ZipFile(folder / "resources" / "Other.fmu", "w") as new:
        for info in old.infolist():
            data = old.read(info.filename)
            if info.filename == "modelDescription.xml":
                data = data.replace(b'<Item name="c" value="3"/>', b'<Item name="c" value="4"/>')
            new.writestr(info.filename, data)
    write_ssd(folder, [component("src", "CoTypes"), component("dst", "Other")],
              [connection("src.y_Enumeration", "dst.u_Enumeration")], stop_time=0.3)
    with pytest.raises(InputError, match=r"connection src.y_Enumeration -> dst.u_Enumeration: "
                                         r"enumeration 'Phase' of 'src.y_Enumeration' has "
                                         r"other items than enumeration 'Phase' of "
                                         r"'dst.u_Enumeration'"):
        orchestrator.simulate(folder)


def test_isolated_run_writes_the_same_csv(folder: Path, tmp_path: Path) -> None:
    """--isolate sends rows from a child process: every type must arrive unchanged."""
    inline, isolated = tmp_path / "inline.csv", tmp_path / "isolated.csv"
    assert main([str(folder), "-o", str(inline), "-q"]) == 0
    assert main([str(folder), "-o", str(isolated), "-q", "--isolate"]) == 0
    assert isolated.read_text() == inline.read_text()


@pytest.mark.parametrize("source, target", [
    ("y_Real", "u_Integer"), ("y_Boolean", "u_Integer"), ("y_String", "u_Real"),
    ("y_Integer", "u_String"), ("y_Enumeration", "u_Integer"), ("y_Integer", "u_Enumeration"),
    ("y_Boolean", "u_Real"), ("y_Real", "u_Boolean")])
def test_connections_between_incompatible_types_are_problems(tmp_path: Path, types_fmu: Path,
                                                             source: str, target: str) -> None:
    folder = tmp_path / "sys"
    (folder / "resources").mkdir(parents=True)
    shutil.copy(types_fmu, folder / "resources" / "CoTypes.fmu")
    write_ssd(folder, [component("src", "CoTypes"), component("dst", "CoTypes")],
              [connection(f"src.{source}", f"dst.{target}")], stop_time=0.3)
    s_type, t_type = source.split("_", 1)[1], target.split("_", 1)[1]
    with pytest.raises(InputError, match=rf"connection src.{source} -> dst.{target}: type "
                                         rf"{s_type} cannot feed type {t_type}"):
        orchestrator.simulate(folder)


def test_string_values_from_the_fmu_are_decoded() -> None:
    """fmpy returns fmi2String values as bytes (or None for a NULL pointer)."""
    from orchestrator.slave import _text

    assert _text(b"h\xc3\xa9") == "hé"
    assert _text(b"bad \xff byte") == "bad \ufffd byte"
    assert _text(None) == ""
    assert _text("already text") == "already text"


# == Exact answers for orchestrator.values: CSV fields, row formats, dtypes =======================
# Exact answers for :mod:`orchestrator.values`, closing the gaps mutation testing found.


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
