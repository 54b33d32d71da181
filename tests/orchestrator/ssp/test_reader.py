"""The SSD/SSV reader (orchestrator.ssp.reader): the loader survives malformed input (every
failure is an InputError, never a crash), and exact answers for what it reads."""

from __future__ import annotations

import math
import shutil
import zipfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orchestrator.errors import InputError, SspFormatError, UnsupportedError
from orchestrator.run import check
from orchestrator.ssp import reader as ssp
from orchestrator.ssp.units import Unit
from tests.support.ssp_helpers import (
    build_test_fmus,
    component,
    connection,
    inline_parameters,
    write_ssd,
    write_ssv,
)

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def valid_system(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("robust")
    resources = folder / "resources"
    resources.mkdir()
    for path in build_test_fmus(tmp_path_factory.mktemp("fmus")).values():
        shutil.copy(path, resources / path.name)
    write_ssv(folder / "set.ssv", {"gain.k": 2.0, "integrator.x0": 1.0})
    bindings = ('<ssd:ParameterBindings><ssd:ParameterBinding source="set.ssv"/>'
                "</ssd:ParameterBindings>")
    units = ('<ssd:Units><ssc:Unit name="ms"><ssc:BaseUnit s="1" factor="0.001"/>'
             "</ssc:Unit></ssd:Units>")
    write_ssd(folder, [component("ramp", "CoRamp",
                                 connectors='<ssd:Connector name="y" kind="output">'
                                            '<ssc:Real unit="ms"/></ssd:Connector>'),
                       component("gain", "CoGain", bindings=inline_parameters({"k": 3.0})),
                       component("integrator", "CoIntegrator")],
              [connection("ramp.y", "gain.u", '<ssc:LinearTransformation factor="2"/>'),
               connection("gain.y", "integrator.u")],
              system_bindings=bindings, units=units, step_size=0.01)
    check(folder)  # the unmutated system is valid
    return folder


mutation = st.tuples(st.sampled_from(["delete", "duplicate", "insert", "replace"]),
                     st.floats(0, 1), st.floats(0, 1),
                     st.text(alphabet='<>/="ab.1 -\x00é', max_size=12))


def _mutate(text: str, ops: list[tuple[str, float, float, str]]) -> str:
    for kind, a, b, junk in ops:
        i, j = sorted((int(a * len(text)), int(b * len(text))))
        j = min(j, i + 80)
        if kind == "delete":
            text = text[:i] + text[j:]
        elif kind == "duplicate":
            text = text[:j] + text[i:j] + text[j:]
        elif kind == "insert":
            text = text[:i] + junk + text[i:]
        else:
            text = text[:i] + junk + text[j:]
    return text


@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(target=st.sampled_from(["SystemStructure.ssd", "set.ssv"]),
       ops=st.lists(mutation, min_size=1, max_size=3))
def test_mutated_files_raise_input_errors_only(valid_system: Path, tmp_path_factory,
                                               target: str, ops) -> None:
    folder = tmp_path_factory.mktemp("m")
    shutil.copytree(valid_system, folder, dirs_exist_ok=True)
    path = folder / target
    path.write_bytes(_mutate(path.read_text(), ops).encode("utf-8", "surrogatepass"))
    try:
        check(folder)
    except InputError as err:
        message = str(err)
        assert message and "\n" not in message.split(" (and ")[0]


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.floats(0.05, 0.95))
def test_truncated_archive_is_an_input_error(valid_system: Path, tmp_path_factory,
                                             cut: float) -> None:
    folder = tmp_path_factory.mktemp("z")
    archive = folder / "sys.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        for path in valid_system.rglob("*"):
            if path.is_file():
                zf.write(path, path.relative_to(valid_system).as_posix())
    data = archive.read_bytes()
    archive.write_bytes(data[: int(len(data) * cut)])
    with pytest.raises(InputError):
        check(archive)


def test_archive_entry_escaping_the_folder_is_refused(tmp_path: Path) -> None:
    archive = tmp_path / "evil.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("../outside.txt", "x")
        zf.writestr("SystemStructure.ssd", "<x/>")
    with pytest.raises(InputError, match="escapes the archive"):
        check(archive)
    assert not (tmp_path.parent / "outside.txt").exists()


# == Exact answers for the SSD/SSV reader, on SSDs written as text ================================
# Exact answers for the SSD/SSV reader ``orchestrator.ssp.reader`` that the loader tests leave
# loose (found by mutation testing). The SSDs are written as text; no FMU is built (a
# component whose FMU file does not exist is read, not checked).


HEAD = ('<ssd:SystemStructureDescription version="1.0" name="t"\n'
        ' xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"\n'
        ' xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"\n'
        ' xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">\n')
OSP = 'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"'
MASTER = f'xmlns:m="{ssp.MASTER_NS}"'
SSV_HEAD = ('<ssv:ParameterSet version="1.0" name="set" '
            'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
            ' xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">\n')


def _ssd(folder: Path, system: str = "", after: str = "", *, elements: str = "",
         connections: str = "") -> Path:
    """``folder/SystemStructure.ssd``: ``system`` inside ssd:System after the elements
    and connections, ``after`` after the system (Units, DefaultExperiment)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "SystemStructure.ssd"
    elems = f"<ssd:Elements>{elements}</ssd:Elements>\n" if elements else ""
    conns = f"<ssd:Connections>{connections}</ssd:Connections>\n" if connections else ""
    path.write_text(HEAD + f'<ssd:System name="sys">\n{elems}{conns}{system}</ssd:System>\n'
                    + after + "</ssd:SystemStructureDescription>\n")
    return path


def _component(name: str = "a", attrs: str = "", body: str = "") -> str:
    return (f'<ssd:Component name="{name}" source="resources/{name}.fmu" {attrs}>{body}'
            "</ssd:Component>\n")


def _error(exc: type[Exception], path: Path) -> str:
    with pytest.raises(exc) as caught:
        ssp.read_ssd(path)
    return str(caught.value)


# -- numbers -----------------------------------------------------------------------------

def test_float_time_and_step_messages() -> None:
    assert ssp._float(None, "w") is None
    assert ssp._float("2.5", "w") == 2.5
    with pytest.raises(SspFormatError, match=r"^w: 'x' is not a number$"):
        ssp._float("x", "w")
    with pytest.raises(SspFormatError, match=r"^w: 'inf' is not a finite number$"):
        ssp._float("inf", "w")
    with pytest.raises(SspFormatError, match=r"^w: 'NaN' is not a finite number$"):
        ssp._float("NaN", "w")
    assert ssp._time("1e15", "w") == 1e15  # exactly the largest time
    assert ssp._time("-1e15", "w") == -1e15
    assert ssp._time(None, "w") is None
    with pytest.raises(SspFormatError, match=r"^w: '1.1e15' s is beyond the largest supported "
                                             r"time 1e\+15 s$"):
        ssp._time("1.1e15", "w")
    with pytest.raises(SspFormatError, match=r"^w: '-2e15' s is beyond"):
        ssp._time("-2e15", "w")
    assert ssp._step("1e-9", "w") == 1e-9
    assert ssp._step(None, "w") is None
    with pytest.raises(SspFormatError, match=r"^w: step size '0' s must be > 0$"):
        ssp._step("0", "w")
    with pytest.raises(SspFormatError, match=r"^w: step size '-1' s must be > 0$"):
        ssp._step("-1", "w")


# -- the system --------------------------------------------------------------------------

def test_a_full_ssd_reads_into_exact_plain_data(tmp_path: Path) -> None:
    connectors = ('<ssd:Connectors><ssd:Connector name="y" kind="output">'
                  '<ssc:Real unit="m"/></ssd:Connector>'
                  '<ssd:Connector name="n" kind="parameter"><ssc:Integer/></ssd:Connector>'
                  '<ssd:Connector name="e" kind="input"><ssc:Enumeration name="E"/>'
                  '</ssd:Connector><ssd:Connector name="u" kind="input"/></ssd:Connectors>')
    path = _ssd(tmp_path, elements=_component("a", 'implementation="CoSimulation"', connectors)
                + _component("b", 'type="application/x-fmu-sharedlibrary"'),
                connections=(
                    '<ssd:Connection startElement="a" startConnector="y" endElement="b" '
                    'endConnector="u" suppressUnitConversion=" true ">'
                    '<ssc:LinearTransformation factor="2" offset="-1"/></ssd:Connection>'
                    '<ssd:Connection startElement="a" startConnector="y" endElement="b" '
                    'endConnector="v" suppressUnitConversion="1">'
                    '<ssc:LinearTransformation/></ssd:Connection>'
                    '<ssd:Connection startElement="a" startConnector="n" endElement="b" '
                    'endConnector="w"/>'),
                after='<ssd:DefaultExperiment startTime="0.5" stopTime="2"/>\n')
    desc = ssp.read_ssd(path)
    assert desc.name == "sys" and desc.ssd_path == path
    assert list(desc.components) == ["a", "b"]
    a = desc.components["a"]
    assert a.source == tmp_path / "resources" / "a.fmu"
    assert a.origin == "SystemStructure.ssd:6"
    assert a.connectors == {
        "y": ssp.ConnectorDecl("y", "output", "Real", "m"),
        "n": ssp.ConnectorDecl("n", "parameter", "Integer", None),
        "e": ssp.ConnectorDecl("e", "input", "Enumeration", None),
        "u": ssp.ConnectorDecl("u", "input", None, None)}
    assert desc.components["b"].connectors == {} and a.bindings == []
    first, second, third = desc.connections
    assert first == ssp.ConnectionDecl("a", "y", "b", "u", ssp.LinearTransform(2.0, -1.0),
                                       True, "SystemStructure.ssd:9")
    assert first.label == "a.y -> b.u"
    assert second.transform == ssp.LinearTransform(1.0, 0.0) and second.suppress_unit_conversion
    assert third.transform is None and third.suppress_unit_conversion is False
    assert (desc.start_time, desc.stop_time) == (0.5, 2.0)
    assert (desc.step_size, desc.step_size_origin, desc.algorithm) == (None, None, None)
    assert desc.event_times == [] and desc.units == {} and desc.system_bindings == []


def test_stop_time_must_be_after_the_start_or_after_zero(tmp_path: Path) -> None:
    same = _ssd(tmp_path / "a", after='<ssd:DefaultExperiment startTime="1" stopTime="1"/>')
    assert _error(SspFormatError, same) == ("SystemStructure.ssd:7 DefaultExperiment: stopTime "
                                            "1.0 s must be after startTime 1.0 s")
    zero = _ssd(tmp_path / "b", after='<ssd:DefaultExperiment stopTime="0"/>')
    assert _error(SspFormatError, zero).endswith("stopTime 0.0 s must be after startTime 0.0 s")
    fine = _ssd(tmp_path / "c", after='<ssd:DefaultExperiment stopTime="1e-9"/>')
    desc = ssp.read_ssd(fine)
    assert (desc.start_time, desc.stop_time) == (None, 1e-9)
    only_start = _ssd(tmp_path / "d", after='<ssd:DefaultExperiment startTime="-3"/>')
    assert (ssp.read_ssd(only_start).start_time, ssp.read_ssd(only_start).stop_time) == (-3, None)
    bad = _ssd(tmp_path / "e", after='<ssd:DefaultExperiment startTime="2e15"/>')
    assert _error(SspFormatError, bad).startswith(
        "SystemStructure.ssd:7 DefaultExperiment/@startTime: '2e15' s is beyond")
    bad_stop = _ssd(tmp_path / "f", after='<ssd:DefaultExperiment stopTime="INF"/>')
    assert _error(SspFormatError, bad_stop) == ("SystemStructure.ssd:7 DefaultExperiment/"
                                                "@stopTime: 'INF' is not a finite number")


@pytest.mark.parametrize(("elements", "exc", "message"), [
    (_component("a", 'type="application/x-other"'), UnsupportedError,
     "SystemStructure.ssd:6: component 'a' has type 'application/x-other'; only "
     "application/x-fmu-sharedlibrary is supported"),
    (_component("a", 'implementation="ModelExchange"'), UnsupportedError,
     "SystemStructure.ssd:6: component 'a' requests implementation 'ModelExchange'"),
    (_component("a") + _component("a"), SspFormatError,
     "SystemStructure.ssd:7: duplicate component name 'a'"),
    ('<ssd:SignalDictionaryReference name="d" dictionary="x"/>', UnsupportedError,
     "SystemStructure.ssd:6: ssd:SignalDictionaryReference 'd' is not supported (flat "
     "systems of FMU components only)"),
    (_component("a", "", '<ssd:Connectors><ssd:Connector name="b" kind="input"><ssc:Binary/>'
                '</ssd:Connector></ssd:Connectors>'), UnsupportedError,
     "SystemStructure.ssd:6: connector 'a.b' of type Binary is not supported"),
])
def test_unsupported_and_duplicate_elements_name_the_line(tmp_path: Path, elements: str,
                                                          exc: type[Exception],
                                                          message: str) -> None:
    assert _error(exc, _ssd(tmp_path, elements=elements)) == message


def test_system_connectors_and_dictionaries_are_refused(tmp_path: Path) -> None:
    connectors = _ssd(tmp_path / "a", '<ssd:Connectors><ssd:Connector name="x" kind="input"/>'
                      "</ssd:Connectors>\n")
    assert _error(UnsupportedError, connectors) == (
        "SystemStructure.ssd:5: system connectors are not supported (flat systems of "
        "components only)")
    dictionaries = _ssd(tmp_path / "b", '<ssd:SignalDictionaries><ssd:SignalDictionary '
                        'name="d"/></ssd:SignalDictionaries>\n')
    assert _error(UnsupportedError, dictionaries) == (
        "SystemStructure.ssd:5: ssd:SignalDictionaries are not supported")


def test_connection_errors_name_the_line(tmp_path: Path) -> None:
    to_system = _ssd(tmp_path / "a", elements=_component(), connections=(
        '<ssd:Connection startConnector="x" endElement="a" endConnector="u"/>'))
    assert _error(UnsupportedError, to_system) == (
        "SystemStructure.ssd:8: connections to system connectors are not supported (flat "
        "systems of components only)")
    to_system_end = _ssd(tmp_path / "b", elements=_component(), connections=(
        '<ssd:Connection startElement="a" startConnector="x" endConnector="u"/>'))
    assert "connections to system connectors" in _error(UnsupportedError, to_system_end)
    mapped = _ssd(tmp_path / "c", elements=_component(), connections=(
        '<ssd:Connection startElement="a" startConnector="y" endElement="a" '
        'endConnector="u"><ssc:IntegerMappingTransformation>'
        '<ssc:MapEntry source="1" target="2"/></ssc:IntegerMappingTransformation>'
        "</ssd:Connection>"))
    assert _error(UnsupportedError, mapped) == (
        "SystemStructure.ssd:8: ssc:IntegerMappingTransformation is not supported")
    factor = _ssd(tmp_path / "d", elements=_component(), connections=(
        '<ssd:Connection startElement="a" startConnector="y" endElement="a" '
        'endConnector="u"><ssc:LinearTransformation factor="INF"/></ssd:Connection>'))
    assert _error(SspFormatError, factor) == ("SystemStructure.ssd:8 ssc:LinearTransformation"
                                              "/@factor: 'INF' is not a finite number")
    offset = _ssd(tmp_path / "e", elements=_component(), connections=(
        '<ssd:Connection startElement="a" startConnector="y" endElement="a" '
        'endConnector="u"><ssc:LinearTransformation offset="NaN"/></ssd:Connection>'))
    assert _error(SspFormatError, offset).endswith("/@offset: 'NaN' is not a finite number")


# -- units -------------------------------------------------------------------------------

def test_units_are_read_with_exponents_factor_and_offset(tmp_path: Path) -> None:
    path = _ssd(tmp_path, after=(
        '<ssd:Units><ssc:Unit name="degC"><ssc:BaseUnit K="1" offset="273.15"/></ssc:Unit>'
        '<ssc:Unit name="km/h"><ssc:BaseUnit m="1" s="-1" factor="0.2777"/></ssc:Unit>'
        '<ssc:Unit name="free"><ssc:BaseUnit/></ssc:Unit></ssd:Units>\n'))
    assert ssp.read_ssd(path).units == {
        "degC": Unit("degC", (("K", 1),), 1.0, 273.15),
        "km/h": Unit("km/h", (("m", 1), ("s", -1)), 0.2777, 0.0),
        "free": Unit("free", (), 1.0, 0.0)}


def test_unit_problems_name_the_unit(tmp_path: Path) -> None:
    twice = _ssd(tmp_path / "a", after=(
        '<ssd:Units><ssc:Unit name="u"><ssc:BaseUnit/></ssc:Unit>\n'
        '<ssc:Unit name="u"><ssc:BaseUnit/></ssc:Unit></ssd:Units>\n'))
    assert _error(SspFormatError, twice) == "SystemStructure.ssd:8 ssc:Unit 'u': defined twice"
    zero = _ssd(tmp_path / "b", after=('<ssd:Units><ssc:Unit name="z"><ssc:BaseUnit factor="0"/>'
                                       "</ssc:Unit></ssd:Units>\n"))
    assert _error(SspFormatError, zero).startswith("SystemStructure.ssd:7 ssc:Unit 'z': ")
    offset = _ssd(tmp_path / "c", after=('<ssd:Units><ssc:Unit name="o"><ssc:BaseUnit '
                                         'offset="INF"/></ssc:Unit></ssd:Units>\n'))
    assert _error(SspFormatError, offset).startswith("SystemStructure.ssd:7 ssc:Unit 'o': ")


# -- parameter bindings ------------------------------------------------------------------

def _ssv(path: Path, parameters: str, units: str = "") -> Path:
    path.write_text(SSV_HEAD + f"<ssv:Parameters>{parameters}</ssv:Parameters>{units}"
                    "</ssv:ParameterSet>\n")
    return path


def test_an_ssv_reads_every_type_with_its_prefix_and_units(tmp_path: Path) -> None:
    path = _ssv(tmp_path / "p.ssv", (
        '<ssv:Parameter name="r"><ssv:Real value="1.5" unit="m"/></ssv:Parameter>\n'
        '<ssv:Parameter name="i"><ssv:Integer value="-3"/></ssv:Parameter>\n'
        '<ssv:Parameter name="t"><ssv:Boolean value=" true"/></ssv:Parameter>\n'
        '<ssv:Parameter name="o"><ssv:Boolean value="1"/></ssv:Parameter>\n'
        '<ssv:Parameter name="f"><ssv:Boolean value="false"/></ssv:Parameter>\n'
        '<ssv:Parameter name="s"><ssv:String value="x y"/></ssv:Parameter>\n'
        '<ssv:Parameter name="e"><ssv:Enumeration value="Item"/></ssv:Parameter>\n'),
        '<ssv:Units><ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>'
        "</ssv:Units>")
    binding = ssp.read_ssv(path, "c.")
    assert binding.origin == "p.ssv"
    assert [(v.name, v.type, v.value, v.unit, v.origin) for v in binding.values] == [
        ("c.r", "Real", 1.5, "m", "p.ssv:2 parameter 'r'"),
        ("c.i", "Integer", -3, None, "p.ssv:3 parameter 'i'"),
        ("c.t", "Boolean", True, None, "p.ssv:4 parameter 't'"),
        ("c.o", "Boolean", True, None, "p.ssv:5 parameter 'o'"),
        ("c.f", "Boolean", False, None, "p.ssv:6 parameter 'f'"),
        ("c.s", "String", "x y", None, "p.ssv:7 parameter 's'"),
        ("c.e", "Enumeration", "Item", None, "p.ssv:8 parameter 'e'")]
    assert type(binding.values[1].value) is int
    assert binding.units == {"mm": Unit("mm", (("m", 1),), 0.001, 0.0)}
    assert [v.name for v in ssp.read_ssv(path).values][:2] == ["r", "i"]  # no prefix


def test_an_ssv_of_a_binary_parameter_is_refused(tmp_path: Path) -> None:
    path = _ssv(tmp_path / "p.ssv", '<ssv:Parameter name="b"><ssv:Binary value="00"/>'
                "</ssv:Parameter>")
    with pytest.raises(UnsupportedError) as caught:
        ssp.read_ssv(path)
    assert str(caught.value) == "p.ssv:2 parameter 'b': parameter type ssv:Binary is not supported"


def test_an_ssv_without_parameters_is_empty(tmp_path: Path) -> None:
    path = tmp_path / "e.ssv"
    path.write_text(SSV_HEAD + "<ssv:Parameters/></ssv:ParameterSet>\n")
    assert ssp.read_ssv(path).values == []


def test_bindings_from_a_file_and_inline_with_their_origins(tmp_path: Path) -> None:
    _ssv(tmp_path / "p.ssv", '<ssv:Parameter name="k"><ssv:Real value="2"/></ssv:Parameter>')
    inline = ('<ssd:ParameterBinding prefix="a."><ssd:ParameterValues>'
              '<ssv:ParameterSet version="1.0" name="in"><ssv:Parameters>'
              '<ssv:Parameter name="g"><ssv:Real value="3"/></ssv:Parameter>'
              "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>")
    path = _ssd(tmp_path, '<ssd:ParameterBindings>\n<ssd:ParameterBinding source="p.ssv" '
                'prefix="b." type="application/x-ssp-parameter-set" sourceBase="SSD"/>\n'
                f"{inline}\n</ssd:ParameterBindings>\n")
    file_binding, inline_binding = ssp.read_ssd(path).system_bindings
    assert file_binding.origin == "SystemStructure.ssd:7 -> p.ssv"
    assert [(v.name, v.value) for v in file_binding.values] == [("b.k", 2.0)]
    assert inline_binding.origin == "SystemStructure.ssd:8"
    assert [(v.name, v.value, v.origin) for v in inline_binding.values] == [
        ("a.g", 3.0, "SystemStructure.ssd:8 parameter 'g'")]


@pytest.mark.parametrize(("binding", "exc", "message"), [
    ('<ssd:ParameterBinding type="text/x" source="p.ssv"/>', UnsupportedError,
     "SystemStructure.ssd:7: ParameterBinding type 'text/x' is not supported"),
    ('<ssd:ParameterBinding source="p.ssv"><ssd:ParameterMapping source="m.ssm"/>'
     "</ssd:ParameterBinding>", UnsupportedError,
     "SystemStructure.ssd:7: ssd:ParameterMapping is not supported"),
    ('<ssd:ParameterBinding source="p.ssv" sourceBase="component"/>', UnsupportedError,
     "SystemStructure.ssd:7: ParameterBinding sourceBase='component' is not supported"),
    ('<ssd:ParameterBinding source="missing.ssv"/>', SspFormatError,
     "SystemStructure.ssd:7: parameter set 'missing.ssv' not found"),
    ("<ssd:ParameterBinding/>", SspFormatError,
     "SystemStructure.ssd:7: ParameterBinding has neither source nor values"),
    ('<ssd:ParameterBinding source=""/>', SspFormatError,
     "SystemStructure.ssd:7: ParameterBinding has neither source nor values"),
    ('<ssd:ParameterBinding source="http://h/p.ssv"/>', UnsupportedError,
     "SystemStructure.ssd:7: source URI scheme 'http' is not supported"),
])
def test_binding_problems_name_the_line(tmp_path: Path, binding: str, exc: type[Exception],
                                        message: str) -> None:
    path = _ssd(tmp_path, f"<ssd:ParameterBindings>\n{binding}\n</ssd:ParameterBindings>\n")
    assert _error(exc, path) == message


def test_inline_values_need_one_valid_parameter_set(tmp_path: Path) -> None:
    empty = _ssd(tmp_path / "a", "<ssd:ParameterBindings>\n<ssd:ParameterBinding>"
                 "<ssd:ParameterValues/></ssd:ParameterBinding>\n</ssd:ParameterBindings>\n")
    assert _error(SspFormatError, empty) == ("SystemStructure.ssd:7: ParameterValues must hold "
                                             "one ssv:ParameterSet")
    invalid = _ssd(tmp_path / "b", "<ssd:ParameterBindings>\n<ssd:ParameterBinding>"
                   "<ssd:ParameterValues>\n<ssv:ParameterSet version=\"1.0\"><ssv:Oops/>"
                   "</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>\n"
                   "</ssd:ParameterBindings>\n")
    message = _error(SspFormatError, invalid)
    assert message.startswith(f"{invalid}:8: inline ssv:ParameterSet invalid: ")


def test_component_bindings_are_read(tmp_path: Path) -> None:
    _ssv(tmp_path / "p.ssv", '<ssv:Parameter name="k"><ssv:Real value="2"/></ssv:Parameter>')
    body = '<ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"/></ssd:ParameterBindings>'
    desc = ssp.read_ssd(_ssd(tmp_path, elements=_component("a", "", body)))
    assert [[v.name for v in b.values] for b in desc.components["a"].bindings] == [["k"]]


# -- annotations -------------------------------------------------------------------------

def _annotations(*items: str) -> str:
    return "<ssd:Annotations>" + "".join(items) + "</ssd:Annotations>\n"


def test_master_annotation_sets_step_algorithm_and_events(tmp_path: Path) -> None:
    master = (f'<ssc:Annotation type="{ssp.MASTER_ANNOTATION}"><m:Master {MASTER} '
              'stepSize="0.25" algorithm="jacobi"><m:EventTime value="0.5"/>'
              '<m:EventTime value="1e15"/></m:Master></ssc:Annotation>')
    desc = ssp.read_ssd(_ssd(tmp_path, _annotations(master)))
    assert desc.step_size == 0.25
    assert desc.step_size_origin == "SSD annotation org.arm2-cosim.master (SystemStructure.ssd:6)"
    assert desc.algorithm == "jacobi" and desc.event_times == [0.5, 1e15]


def test_osp_annotation_and_the_experiment_form_that_wins(tmp_path: Path) -> None:
    osp = (f'<ssc:Annotation type="{ssp.OSP_ANNOTATION}"><osp:SimulationInformation {OSP}>'
           '<osp:FixedStepMaster description="f" stepSize="0.5"/></osp:SimulationInformation>'
           "</ssc:Annotation>")
    desc = ssp.read_ssd(_ssd(tmp_path / "a", _annotations(osp)))
    assert desc.step_size == 0.5
    assert desc.step_size_origin == ("SSD annotation org.open-simulation-platform "
                                     "(SystemStructure.ssd:6)")
    assert desc.algorithm is None
    experiment = ('<ssd:DefaultExperiment stopTime="1">\n' + _annotations(
        '<ssc:Annotation type="other"><x/></ssc:Annotation>',
        f'<ssc:Annotation type="{ssp.OSP_EXPERIMENT_ANNOTATION}"><osp:Algorithm {OSP}>'
        '<osp:FixedStepAlgorithm baseStepSize="0.125"/></osp:Algorithm></ssc:Annotation>')
        + "</ssd:DefaultExperiment>\n")
    both = ssp.read_ssd(_ssd(tmp_path / "b", _annotations(osp), experiment))
    assert both.step_size == 0.125
    assert both.step_size_origin == ("SSD annotation com.opensimulationplatform "
                                     "(SystemStructure.ssd:9)")


def test_annotations_without_a_step_leave_it_unset(tmp_path: Path) -> None:
    osp = (f'<ssc:Annotation type="{ssp.OSP_ANNOTATION}"><osp:SimulationInformation {OSP}>'
           '<osp:FixedStepMaster description="f"/></osp:SimulationInformation>'
           "</ssc:Annotation>")
    master = (f'<ssc:Annotation type="{ssp.MASTER_ANNOTATION}"><m:Master {MASTER}/>'
              "</ssc:Annotation>")
    experiment = ('<ssd:DefaultExperiment>' + _annotations(
        f'<ssc:Annotation type="{ssp.OSP_EXPERIMENT_ANNOTATION}"><osp:Algorithm {OSP}>'
        "<osp:FixedStepAlgorithm/></osp:Algorithm></ssc:Annotation>")
        + "</ssd:DefaultExperiment>\n")
    desc = ssp.read_ssd(_ssd(tmp_path, _annotations(osp, master), experiment))
    assert (desc.step_size, desc.step_size_origin, desc.algorithm) == (None, None, None)
    assert desc.event_times == []


@pytest.mark.parametrize(("annotation", "message"), [
    (f'<ssc:Annotation type="{ssp.MASTER_ANNOTATION}"><x/></ssc:Annotation>',
     "SystemStructure.ssd:6: annotation org.arm2-cosim.master needs a Master element"),
    (f'<ssc:Annotation type="{ssp.MASTER_ANNOTATION}"><m:Master {MASTER} stepSize="0"/>'
     "</ssc:Annotation>",
     "SystemStructure.ssd:6 Master/@stepSize: step size '0' s must be > 0"),
    (f'<ssc:Annotation type="{ssp.MASTER_ANNOTATION}"><m:Master {MASTER}>\n<m:EventTime/>'
     "</m:Master></ssc:Annotation>", "SystemStructure.ssd:7: EventTime needs a value"),
    (f'<ssc:Annotation type="{ssp.MASTER_ANNOTATION}"><m:Master {MASTER}>\n'
     '<m:EventTime value="x"/></m:Master></ssc:Annotation>',
     "SystemStructure.ssd:7 EventTime/@value: 'x' is not a number"),
    (f'<ssc:Annotation type="{ssp.OSP_ANNOTATION}"><osp:SimulationInformation {OSP}>'
     '<osp:FixedStepMaster stepSize="-1"/></osp:SimulationInformation></ssc:Annotation>',
     "SystemStructure.ssd:6 osp:FixedStepMaster/@stepSize: step size '-1' s must be > 0"),
])
def test_annotation_problems_name_the_line(tmp_path: Path, annotation: str,
                                           message: str) -> None:
    assert _error(SspFormatError, _ssd(tmp_path, _annotations(annotation))) == message


def test_experiment_annotation_problem_names_the_line(tmp_path: Path) -> None:
    experiment = ('<ssd:DefaultExperiment>\n' + _annotations(
        f'<ssc:Annotation type="{ssp.OSP_EXPERIMENT_ANNOTATION}"><osp:Algorithm {OSP}>'
        '<osp:FixedStepAlgorithm baseStepSize="0"/></osp:Algorithm></ssc:Annotation>')
        + "</ssd:DefaultExperiment>\n")
    assert _error(SspFormatError, _ssd(tmp_path, after=experiment)) == (
        "SystemStructure.ssd:8 osp:FixedStepAlgorithm/@baseStepSize: step size '0' s must "
        "be > 0")


# -- files, sources and packages ---------------------------------------------------------

def test_parse_errors_name_the_file_and_line(tmp_path: Path) -> None:
    with pytest.raises(SspFormatError) as caught:
        ssp._parse(tmp_path / "missing.ssd", "SystemStructureDescription.xsd")
    assert str(caught.value) == f"{tmp_path / 'missing.ssd'}: cannot be read"
    broken = tmp_path / "broken.ssd"
    broken.write_text("<a>\n<b>\n</a>")
    with pytest.raises(SspFormatError, match=rf"^{broken}:3: not well-formed XML: "):
        ssp._parse(broken, "SystemStructureDescription.xsd")
    invalid = tmp_path / "invalid.ssd"
    invalid.write_text(HEAD + "<ssd:Oops/><ssd:Oops2/></ssd:SystemStructureDescription>")
    with pytest.raises(SspFormatError) as caught:
        ssp._parse(invalid, "SystemStructureDescription.xsd")
    assert str(caught.value).startswith(f"{invalid}: invalid against the SSP 1.0 schema "
                                        "SystemStructureDescription.xsd: line 5: ")


def test_resolve_uri_forms_and_the_package_bound(tmp_path: Path) -> None:
    base = tmp_path / "sys"
    assert ssp._resolve_uri(base, "r/a%20b.fmu", "w") == base / "r" / "a b.fmu"
    assert ssp._resolve_uri(base, "file:r/a.fmu", "w") == base / "r" / "a.fmu"
    assert ssp._resolve_uri(base, "/abs/a.fmu", "w") == Path("/abs/a.fmu")  # no package
    with pytest.raises(UnsupportedError, match=r"^w: source URI scheme 'ftp' is not supported$"):
        ssp._resolve_uri(base, "ftp://h/a.fmu", "w")
    with ssp._reading(ssp._Package(base)):
        assert ssp._resolve_uri(base, "./x/../a.fmu", "w") == base / "x" / ".." / "a.fmu"
        with pytest.raises(SspFormatError) as caught:
            ssp._resolve_uri(base, "../a.fmu", "w")
        assert str(caught.value) == ("w: source '../a.fmu' points outside the SSP folder; "
                                     "pass --allow-outside-sources to allow it")
    with ssp._reading(ssp._Package(base, True)):
        assert ssp._resolve_uri(base, "../a.fmu", "w") == base / "../a.fmu"
    archive = tmp_path / "pack.ssp"
    with ssp._reading(ssp._Package(base, False, archive)):
        with pytest.raises(SspFormatError, match="points outside the archive; pass"):
            ssp._resolve_uri(base, "../a.fmu", "w")
    with ssp._reading(ssp._Package(base, True, archive)):
        assert ssp._resolve_uri(base, "../x/a.fmu", "w") == tmp_path / "pack" / "../x/a.fmu"
        assert ssp._resolve_uri(base, "/abs/a.fmu", "w") == Path("/abs/a.fmu")
    assert ssp._PACKAGE.get() is ssp._NO_PACKAGE  # every context restored


def test_labels_name_the_archive_member_only_inside_an_archive(tmp_path: Path) -> None:
    base = tmp_path / "unpacked"
    member = base / "r" / "a.fmu"
    assert ssp._label(member) == str(member)
    with ssp._reading(ssp._Package(base, False, tmp_path / "pack.ssp")):
        assert ssp._label(member) == "pack.ssp:r/a.fmu"
        assert ssp._label(tmp_path / "else.fmu") == str(tmp_path / "else.fmu")
    with ssp._reading(ssp._Package(base)):
        assert ssp._label(member) == str(member)
    with ssp._reading(ssp._Package(None, False, tmp_path / "pack.ssp")):
        assert ssp._label(member) == str(member)


def test_open_ssp_refuses_what_it_cannot_read(tmp_path: Path) -> None:
    with pytest.raises(SspFormatError) as caught, ssp.open_ssp(tmp_path / "none"):
        pass
    assert str(caught.value) == f"{tmp_path / 'none'}: no such file or directory"
    with pytest.raises(SspFormatError) as caught, ssp.open_ssp(tmp_path):
        pass
    assert str(caught.value) == f"{tmp_path}: folder has no SystemStructure.ssd"
    text = tmp_path / "x.ssp"
    text.write_text("not a zip")
    with pytest.raises(SspFormatError) as caught, ssp.open_ssp(text):
        pass
    assert str(caught.value) == f"{text}: neither an SSP (zip) archive nor an .ssd file"


def test_open_ssp_reads_a_folder_an_ssd_and_an_archive(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    import tempfile

    # A private temporary folder: what another process left in /tmp (and this process
    # may reap meanwhile, orchestrator.scratch) is not counted.
    (tmp_path / "tmp").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    folder = tmp_path / "sys"
    ssd = _ssd(folder, elements=_component())
    (folder / "resources").mkdir()
    (folder / "resources" / "a.fmu").write_bytes(b"no zip: left to the FMU loader")
    upper = folder / "Other.SSD"
    upper.write_bytes(ssd.read_bytes())
    with ssp.open_ssp(str(folder)) as desc:
        assert desc.ssd_path == ssd and ssp._PACKAGE.get().root == folder
    with ssp.open_ssp(upper) as desc:
        assert desc.ssd_path == upper and ssp._PACKAGE.get().root == folder
    packed = tmp_path / "sys.ssp"
    with zipfile.ZipFile(packed, "w") as zf:
        zf.write(ssd, "SystemStructure.ssd")
        zf.write(folder / "resources" / "a.fmu", "resources/a.fmu")
    before = set(Path(tempfile.gettempdir()).glob("orchestrate_*"))
    with ssp.open_ssp(packed) as desc:
        package = ssp._PACKAGE.get()
        assert package.archive == packed and package.allow_outside is False
        assert desc.components["a"].source.read_bytes() == b"no zip: left to the FMU loader"
        assert ssp._label(desc.components["a"].source) == "sys.ssp:resources/a.fmu"
        assert desc.components["a"].origin == "sys.ssp:SystemStructure.ssd:6"
    assert set(Path(tempfile.gettempdir()).glob("orchestrate_*")) == before  # removed
    assert ssp._PACKAGE.get() is ssp._NO_PACKAGE


def test_open_ssp_checks_the_fmu_of_each_component(tmp_path: Path) -> None:
    folder = tmp_path / "sys"
    _ssd(folder, elements=_component())
    (folder / "resources").mkdir()
    with zipfile.ZipFile(folder / "resources" / "a.fmu", "w") as zf:
        zf.writestr("resources\\x", b"")
    with pytest.raises(SspFormatError) as caught, ssp.open_ssp(folder):
        pass
    assert str(caught.value) == (f"{folder / 'resources' / 'a.fmu'}: member 'resources\\x' has "
                                 "a backslash in its name (zip names use '/')")


def test_an_schema_is_parsed_once() -> None:
    first = ssp._schema("SystemStructureParameterValues.xsd")
    assert ssp._schema("SystemStructureParameterValues.xsd") is first
    assert math.isclose(ssp.MAX_TIME, 1e15)


def test_comments_are_skipped_not_an_end_of_the_list(tmp_path: Path) -> None:
    connectors = ('<ssd:Connectors><!-- c --><ssd:Connector name="y" kind="output"><!-- c -->'
                  '<ssc:Real/></ssd:Connector></ssd:Connectors>')
    path = _ssd(tmp_path, elements="<!-- c -->" + _component("a", "", connectors),
                connections=('<!-- c --><ssd:Connection startElement="a" startConnector="y" '
                             'endElement="a" endConnector="u"><!-- c -->'
                             '<ssc:LinearTransformation factor="3"/></ssd:Connection>'))
    desc = ssp.read_ssd(path)
    assert desc.components["a"].name == "a"
    assert desc.components["a"].connectors == {"y": ssp.ConnectorDecl("y", "output", "Real", None)}
    assert [c.transform for c in desc.connections] == [ssp.LinearTransform(3.0, 0.0)]
    assert desc.system_bindings == []


def test_a_schema_error_count_names_the_others(tmp_path: Path) -> None:
    invalid = tmp_path / "invalid.ssd"
    invalid.write_text(HEAD + "<ssd:Oops/></ssd:SystemStructureDescription>")
    with pytest.raises(SspFormatError) as caught:
        ssp._parse(invalid, "SystemStructureDescription.xsd")
    assert "(+" not in str(caught.value)  # one problem: no count
    twice = tmp_path / "twice.ssv"
    twice.write_text(SSV_HEAD + '<ssv:Parameters><ssv:Parameter/><ssv:Parameter/>'
                     "</ssv:Parameters></ssv:ParameterSet>")
    with pytest.raises(SspFormatError) as caught:
        ssp._parse(twice, "SystemStructureParameterValues.xsd")
    assert str(caught.value).endswith(" (+3 more)")  # each: no name, no value element


def test_an_fmu_in_an_archive_is_checked_under_its_member_name(tmp_path: Path) -> None:
    folder = tmp_path / "sys"
    ssd = _ssd(folder, elements=_component())
    packed = tmp_path / "sys.ssp"
    with zipfile.ZipFile(packed, "w") as zf:
        zf.write(ssd, "SystemStructure.ssd")
        with zipfile.ZipFile(tmp_path / "a.fmu", "w") as fmu:
            fmu.writestr("resources\\x", b"")
        zf.write(tmp_path / "a.fmu", "resources/a.fmu")
    with pytest.raises(SspFormatError) as caught, ssp.open_ssp(packed):
        pass
    assert str(caught.value) == ("sys.ssp:resources/a.fmu: member 'resources\\x' has a "
                                 "backslash in its name (zip names use '/')")
