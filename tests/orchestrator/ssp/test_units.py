"""Every unit path with exact known answers, through the real loader and real test FMUs.

CoUnits (tests/support/fmus/CoUnits.py) has a parameter ``p_X``, its echo ``y_X``, an input
``u_X`` and its echo ``e_X`` for each unit X in K, degC, degF, ms, s, rad, deg and none.
The expected values are worked out by hand from the unit definitions:
T[K] = T[degC] + 273.15, T[degF] = 1.8 T[degC] + 32, 1 ms = 0.001 s, 180 deg = pi rad.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from orchestrator.errors import SspFormatError, SystemCheckError
from orchestrator.observers import Recorder
from orchestrator.run import check, run_ssp
from orchestrator.settings import RunSettings
from orchestrator.ssp.units import Unit, from_fmpy
from tests.support.ssp_helpers import (
    build_test_fmus,
    build_unit_fmu,
    component,
    connection,
    inline_values,
    units_block,
    write_ssd,
)

pytestmark = pytest.mark.integration

MS = {"ms": 's="1" factor="0.001"'}


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    dest = tmp_path_factory.mktemp("unit_fmus")
    return [*build_test_fmus(dest).values(), build_unit_fmu(dest)]


@pytest.fixture
def folder(tmp_path: Path, fmus: list[Path]) -> Path:
    resources = tmp_path / "sys" / "resources"
    resources.mkdir(parents=True)
    for path in fmus:
        shutil.copy(path, resources / path.name)
    return tmp_path / "sys"


def real(values: dict[str, float | str], unit: str | None = None) -> str:
    """Inline ssv:Real bindings, every value in ``unit``."""
    return inline_values({k: ("Real", str(v), unit) for k, v in values.items()})


def run(path: Path, stop: float = 0.2) -> np.ndarray:
    recorder = Recorder()
    run_ssp(path, RunSettings(step_size=0.1, stop_time=stop), [recorder])
    return recorder.array()


def assigned(path: Path, **kwargs) -> dict[str, float]:
    system = check(path, RunSettings(**kwargs))
    return {f"{a.component}.{a.variable}": a.value for a in system.assignments}


# -- values with units ---------------------------------------------------------------------

def test_ssv_value_in_ms_reaches_a_variable_in_s(folder: Path) -> None:
    """250 ms -> 0.25 s, with ms defined by the .ssv's own ssv:Units."""
    (folder / "set.ssv").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet version="1.0" name="s" '
        'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"><ssv:Parameters>'
        '<ssv:Parameter name="p_s"><ssv:Real value="250" unit="ms"/></ssv:Parameter>'
        f'</ssv:Parameters>{units_block(MS, "ssv:Units")}</ssv:ParameterSet>\n')
    binding = ('<ssd:ParameterBindings><ssd:ParameterBinding source="set.ssv"/>'
               "</ssd:ParameterBindings>")
    write_ssd(folder, [component("a", "CoUnits", bindings=binding)], [])
    assert assigned(folder)["a.p_s"] == 0.25  # 250 * 0.001 is 0.25 exactly in binary
    result = run(folder)
    assert list(result["a.y_s"]) == [0.25, 0.25, 0.25]


@pytest.mark.parametrize(("variable", "text", "unit", "expected", "tolerance"), [
    ("p_s", "250", "ms", 0.25, 0.0),             # FMU-defined ms, no ssd:Unit
    ("p_ms", "0.25", "s", 250.0, 0.0),           # 0.25 / 0.001 = 250 exactly
    ("p_K", "25", "degC", 298.15, 0.0),          # 25 + 273.15
    ("p_degC", "300", "K", 26.85, 3e-14),        # 300 - 273.15: measured 2.1e-14 off
    ("p_degF", "100", "degC", 212.0, 6e-14),     # 1.8 * 100 + 32: measured 5.7e-14 off
    ("p_degC", "212", "degF", 100.0, 2e-14),     # (212 - 32) / 1.8: measured 1.4e-14 off
    ("p_rad", "180", "deg", math.pi, 0.0),       # 180 * pi / 180
    ("p_deg", "1", "rad", 180.0 / math.pi, 0.0),  # 1 / (pi / 180)
])
def test_value_units_convert_to_the_variable_unit(folder: Path, variable: str, text: str,
                                                  unit: str, expected: float,
                                                  tolerance: float) -> None:
    write_ssd(folder, [component("a", "CoUnits", bindings=real({variable: text}, unit))], [])
    value = assigned(folder)[f"a.{variable}"]
    assert value == pytest.approx(expected, rel=0, abs=tolerance)


def test_value_unit_from_the_ssd_units(folder: Path) -> None:
    """A unit the FMU does not know (min = 60 s), defined by ssd:Units."""
    write_ssd(folder, [component("a", "CoUnits", bindings=real({"p_s": "1.5"}, "min"))], [],
              units=units_block({"min": 's="1" factor="60"'}))
    assert assigned(folder)["a.p_s"] == 90.0


def test_value_without_unit_is_taken_in_the_variable_unit(folder: Path) -> None:
    write_ssd(folder, [component("a", "CoUnits", bindings=real({"p_degC": "20"}))], [])
    assert assigned(folder)["a.p_degC"] == 20.0


def test_value_unit_bound_to_a_variable_without_unit_is_an_error(folder: Path) -> None:
    """The mm/m mistake: 315.5 mm into a variable without a unit is refused."""
    write_ssd(folder, [component("a", "CoUnits", bindings=real({"p_none": "315.5"}, "mm"))],
              [], units=units_block({"mm": 'm="1" factor="0.001"'}))
    with pytest.raises(SystemCheckError) as info:
        check(folder)
    (problem,) = info.value.problems
    assert problem.startswith("SystemStructure.ssd:")
    assert ("parameter 'p_none' -> a.p_none: value 315.5 has unit 'mm' but 'a.p_none' "
            "has no unit") in problem


def test_undefined_value_unit_is_an_error(folder: Path) -> None:
    write_ssd(folder, [component("a", "CoUnits", bindings=real({"p_s": "2"}, "fortnight"))],
              [])
    with pytest.raises(SystemCheckError, match=r"parameter 'p_s' -> a\.p_s: unit 'fortnight' "
                                               r"is not defined .*CoUnits\.fmu"):
        check(folder)


def test_incompatible_value_unit_is_an_error(folder: Path) -> None:
    write_ssd(folder, [component("a", "CoUnits", bindings=real({"p_s": "2"}, "K"))], [])
    with pytest.raises(SystemCheckError, match=r"a\.p_s: unit 'K' \(K\) is incompatible "
                                               r"with 's' \(s\)"):
        check(folder)


def test_set_applies_the_variable_unit(folder: Path) -> None:
    """--set carries no unit: the number is in the variable's unit."""
    write_ssd(folder, [component("a", "CoUnits")], [])
    assert assigned(folder, overrides=(("a.p_ms", "250"),))["a.p_ms"] == 250.0


# -- connections ---------------------------------------------------------------------------

def probe_system(folder: Path, pairs: list[tuple[str, str, str, str]], *,
                 source: dict[str, float], units: str = "", connectors: str = "") -> Path:
    """Source ``a`` (parameters ``source``) feeding one probe per connection:
    ``pairs`` = (source output, probe name, probe input, connection children/attrs)."""
    elements = [component("a", "CoUnits", bindings=real(source))]
    conns = []
    for output, probe, target, extra in pairs:
        attrs = extra if extra.startswith("suppress") else ""
        children = "" if attrs else extra
        elements.append(component(probe, "CoUnits", connectors=connectors))
        conns.append(connection(f"a.{output}", f"{probe}.{target}", children, attrs))
    return write_ssd(folder, elements, conns, units=units)


def test_connection_unit_conversions_with_offsets(folder: Path) -> None:
    """degC -> K, degC -> degF, K -> degC, degF -> degC, deg -> rad, rad -> deg, s -> ms."""
    probe_system(folder, [("y_degC", "b1", "u_K", ""), ("y_degC", "b2", "u_degF", ""),
                          ("y_K", "b3", "u_degC", ""), ("y_degF", "b4", "u_degC", ""),
                          ("y_deg", "b5", "u_rad", ""), ("y_rad", "b6", "u_deg", ""),
                          ("y_s", "b7", "u_ms", "")],
                 source={"p_degC": 100, "p_K": 300, "p_degF": 212, "p_deg": 180,
                         "p_rad": 1, "p_s": 2.5})
    row = run(folder)[-1]
    assert row["b1.e_K"] == 373.15                                 # 100 + 273.15
    assert row["b2.e_degF"] == pytest.approx(212.0, rel=0, abs=6e-14)  # measured 5.7e-14
    assert row["b3.e_degC"] == pytest.approx(26.85, rel=0, abs=3e-14)  # measured 2.1e-14
    assert row["b4.e_degC"] == pytest.approx(100.0, rel=0, abs=2e-14)  # measured 1.4e-14
    assert row["b5.e_rad"] == math.pi
    assert row["b6.e_deg"] == 180 / math.pi
    assert row["b7.e_ms"] == 2500.0


def test_linear_transformations_factor_only_offset_only_and_offset_with_scale_1(
        folder: Path) -> None:
    probe_system(folder, [
        ("y_none", "f", "u_none", '<ssc:LinearTransformation factor="3"/>'),
        ("y_none", "o", "u_none", '<ssc:LinearTransformation offset="-0.5"/>'),
        ("y_none", "u", "u_none", '<ssc:LinearTransformation factor="1" offset="4"/>'),
        ("y_none", "z", "u_none", '<ssc:LinearTransformation factor="-2" offset="0.25"/>'),
    ], source={"p_none": 2})
    row = run(folder)[-1]
    assert (row["f.e_none"], row["o.e_none"], row["u.e_none"], row["z.e_none"]) == \
        (6.0, 1.5, 6.0, -3.75)


def test_unit_conversion_comes_before_the_transformation(folder: Path) -> None:
    """100 degC -> K is 373.15 K, then 2 * 373.15 + 1 = 747.3 K (the other order would
    give 2 * 100 + 1 + 273.15 = 474.15 K)."""
    probe_system(folder, [("y_degC", "b", "u_K",
                           '<ssc:LinearTransformation factor="2" offset="1"/>')],
                 source={"p_degC": 100})
    assert run(folder)[-1]["b.e_K"] == 747.3


def test_transformation_acts_in_the_end_connector_unit(folder: Path) -> None:
    """Connector b.u_s declared in ms: 2 s -> 2000 ms, 3 * 2000 + 1 = 6001 ms -> 6.001 s."""
    probe_system(folder, [("y_s", "b", "u_s", '<ssc:LinearTransformation factor="3" '
                                             'offset="1"/>')],
                 source={"p_s": 2}, units=units_block(MS),
                 connectors='<ssd:Connector name="u_s" kind="input"><ssc:Real unit="ms"/>'
                            "</ssd:Connector>")
    assert run(folder)[-1]["b.e_s"] == 6.001


def test_time_varying_signal_is_converted_at_every_step(folder: Path) -> None:
    """ramp.y [s] -> u_ms: e_ms = 1000 t at every communication point."""
    write_ssd(folder, [component("ramp", "CoRamp"), component("b", "CoUnits")],
              [connection("ramp.y", "b.u_ms")])
    result = run(folder, stop=0.5)
    # The ramp's t_n + h is one rounding from the stamp t_n+1: measured 1.9e-16 relative.
    assert np.allclose(result["b.e_ms"], 1000 * result["time"], rtol=4e-16, atol=0)


def test_suppress_unit_conversion_passes_the_number(folder: Path) -> None:
    probe_system(folder, [("y_degC", "b", "u_K", 'suppressUnitConversion="true"')],
                 source={"p_degC": 100})
    system = check(folder)
    assert system.warnings == []
    assert run(folder)[-1]["b.e_K"] == 100.0


def test_incompatible_connection_units_are_an_error(folder: Path) -> None:
    probe_system(folder, [("y_K", "b", "u_s", "")], source={})
    with pytest.raises(SystemCheckError, match=r"connection a\.y_K -> b\.u_s: unit 'K' \(K\) "
                                               r"is incompatible with 's' \(s\)"):
        check(folder)


def test_connection_dropping_a_unit_is_reported(folder: Path) -> None:
    """rad -> (none) and (none) -> rad run unchanged but are listed as warnings."""
    probe_system(folder, [("y_rad", "b", "u_none", ""), ("y_none", "c", "u_rad", ""),
                          ("y_none", "d", "u_none", "")], source={"p_rad": 2, "p_none": 3})
    warnings = check(folder).warnings
    assert len(warnings) == 2
    assert ("connection a.y_rad -> b.u_none: 'a.y_rad' has unit 'rad' but 'b.u_none' has "
            "none") in warnings[0]
    assert "'c.u_rad' has unit 'rad' but 'a.y_none' has none" in warnings[1]
    row = run(folder)[-1]
    assert (row["b.e_none"], row["c.e_rad"]) == (2.0, 3.0)


@pytest.mark.parametrize(("connector", "message"), [
    ('<ssc:Real unit="ms"/>', "connector 'b.u_none' has unit 'ms' but FMU variable "
                              "'u_none' of CoUnits.fmu has no unit"),
    ('<ssc:Real unit="parsec"/>', "connector 'b.u_none': unit 'parsec' is not defined"),
    ('<ssc:Real unit="rad"/>', "connector 'b.u_none' has unit 'rad' but FMU variable"),
])
def test_connector_unit_on_a_variable_without_unit_is_an_error(folder: Path, connector: str,
                                                               message: str) -> None:
    write_ssd(folder, [component("b", "CoUnits", connectors='<ssd:Connector name="u_none" '
                                 f'kind="input">{connector}</ssd:Connector>')], [],
              units=units_block(MS))
    with pytest.raises(SystemCheckError) as info:
        check(folder)
    assert any(message in p and p.startswith("SystemStructure.ssd:")
               for p in info.value.problems), info.value.problems


def test_connector_unit_incompatible_with_the_fmu_variable_is_an_error(folder: Path) -> None:
    write_ssd(folder, [component("b", "CoUnits", connectors='<ssd:Connector name="u_K" '
                                 'kind="input"><ssc:Real unit="ms"/></ssd:Connector>')], [],
              units=units_block(MS))
    with pytest.raises(SystemCheckError, match=r"connector 'b\.u_K': unit 'ms' \(s\) is "
                                               r"incompatible with the FMU variable's 'K'"):
        check(folder)


def test_unit_from_a_declared_type(folder: Path) -> None:
    """``angle`` has no unit attribute; its declaredType Angle says rad: 45 deg = pi/4."""
    write_ssd(folder, [component("a", "CoUnits", bindings=real({"angle": "45"}, "deg"))], [])
    assert assigned(folder)["a.angle"] == math.pi / 4


# -- unit definitions ----------------------------------------------------------------------

@pytest.mark.parametrize(("attrs", "problem"), [
    ('m="1" factor="0"', "BaseUnit factor 0.0 must be finite and non-zero"),
    ('m="1" factor="NaN"', "BaseUnit factor nan must be finite and non-zero"),
    ('m="1" factor="INF"', "BaseUnit factor inf must be finite and non-zero"),
    ('m="1" factor="-INF"', "BaseUnit factor -inf must be finite and non-zero"),
    ('m="1" offset="NaN"', "BaseUnit offset nan must be finite"),
    ('m="1" offset="INF"', "BaseUnit offset inf must be finite"),
])
@pytest.mark.parametrize("where", ["ssd", "ssv"])
def test_bad_unit_definitions_are_one_line_errors(folder: Path, attrs: str, problem: str,
                                                  where: str) -> None:
    if where == "ssd":
        write_ssd(folder, [component("a", "CoUnits")], [], units=units_block({"bad": attrs}))
        name = "SystemStructure.ssd"
    else:
        (folder / "set.ssv").write_text(
            '<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet version="1.0" '
            'name="s" xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
            ' xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"><ssv:Parameters/>'
            f'{units_block({"bad": attrs}, "ssv:Units")}</ssv:ParameterSet>\n')
        binding = ('<ssd:ParameterBindings><ssd:ParameterBinding source="set.ssv"/>'
                   "</ssd:ParameterBindings>")
        write_ssd(folder, [component("a", "CoUnits", bindings=binding)], [])
        name = "set.ssv"
    with pytest.raises(SspFormatError) as info:
        check(folder)
    message = str(info.value)
    assert message.startswith(f"{name}:") and f"ssc:Unit 'bad': {problem}" in message
    assert "\n" not in message


@pytest.mark.parametrize(("old", "new", "problem"), [
    ('factor="0.001"', 'factor="0"', "BaseUnit factor 0.0 must be finite and non-zero"),
    ('factor="0.001"', 'factor="NaN"', "BaseUnit factor nan must be finite and non-zero"),
    ('offset="273.15"', 'offset="INF"', "BaseUnit offset inf must be finite"),
])
def test_bad_fmu_unit_definitions_are_reported(folder: Path, old: str, new: str,
                                               problem: str) -> None:
    patched_fmu(folder, old, new)
    write_ssd(folder, [component("a", "Broken")], [])
    with pytest.raises(SystemCheckError) as info:
        check(folder)
    unit = "ms" if "0.001" in old else "degC"
    assert any(f"FMU 'Broken.fmu' UnitDefinitions unit '{unit}': {problem}" in p
               for p in info.value.problems), info.value.problems


@pytest.mark.parametrize(("attrs", "problem"), [
    ('factor="NaN"', "ssc:LinearTransformation/@factor: 'NaN' is not a finite number"),
    ('factor="INF"', "ssc:LinearTransformation/@factor: 'INF' is not a finite number"),
    ('offset="-INF"', "ssc:LinearTransformation/@offset: '-INF' is not a finite number"),
    ('offset="NaN"', "ssc:LinearTransformation/@offset: 'NaN' is not a finite number"),
])
def test_non_finite_linear_transformation_is_refused(folder: Path, attrs: str,
                                                     problem: str) -> None:
    probe_system(folder, [("y_none", "b", "u_none", f"<ssc:LinearTransformation {attrs}/>")],
                 source={})
    with pytest.raises(SspFormatError, match=r"^SystemStructure\.ssd:\d+ " + problem):
        check(folder)


def test_suppress_unit_conversion_accepts_the_xml_boolean_1(folder: Path) -> None:
    probe_system(folder, [("y_degC", "b", "u_K", 'suppressUnitConversion="1"')],
                 source={"p_degC": 100})
    assert run(folder)[-1]["b.e_K"] == 100.0


def test_connection_overflowing_to_infinity_is_an_error(folder: Path) -> None:
    """1e306 (finite) times the s -> ms factor 1000 is beyond the largest double."""
    probe_system(folder, [("y_s", "b", "u_ms", '<ssc:LinearTransformation factor="1e306"/>')],
                 source={})
    with pytest.raises(SystemCheckError, match=r"connection a\.y_s -> b\.u_ms: unit conversion "
                                               r"and LinearTransformation give target = inf"):
        check(folder)


def test_value_overflowing_in_conversion_is_an_error(folder: Path) -> None:
    """1e306 s is 1e309 ms: not a double."""
    write_ssd(folder, [component("a", "CoUnits", bindings=real({"p_ms": "1e306"}, "s"))], [])
    with pytest.raises(SystemCheckError, match=r"a\.p_ms: value 1e\+306 s is inf in 'ms'"):
        check(folder)


def patched_fmu(folder: Path, old: str, new: str) -> None:
    """Broken.fmu: CoUnits.fmu with ``old`` replaced by ``new`` in modelDescription.xml."""
    fmu = folder / "resources" / "CoUnits.fmu"
    with zipfile.ZipFile(fmu) as src, \
            zipfile.ZipFile(folder / "resources" / "Broken.fmu", "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                assert old in text
                data = text.replace(old, new, 1).encode()
            dst.writestr(item, data)


def test_fmu_unit_without_base_unit_is_known_by_name_only(folder: Path) -> None:
    """CoUnits' ms stripped of its BaseUnit: 50 percent (dimensionless, factor 0.01) is
    not silently 0.5 ms; ms is compatible with itself only."""
    patched_fmu(folder, '<BaseUnit s="1" factor="0.001" offset="0.0"/>', "")
    write_ssd(folder, [component("a", "Broken", bindings=real({"p_ms": "50"}, "percent"))],
              [], units=units_block({"percent": 'factor="0.01"'}))
    with pytest.raises(SystemCheckError, match=r"a\.p_ms: unit 'percent' \(1\) is "
                                               r"incompatible with 'ms' \(undefined\)"):
        check(folder)
    write_ssd(folder, [component("a", "Broken", bindings=real({"p_ms": "50"}, "ms"))], [])
    assert assigned(folder)["a.p_ms"] == 50.0


# -- the Unit type itself: each rule with a known answer ---------------------------------

KELVIN = Unit("K", (("K", 1),))
CELSIUS = Unit("degC", (("K", 1),), offset=273.15)
DOUBLE_K = Unit("2K", (("K", 1),), factor=2.0, offset=3.0)  # value_SI = 2 v + 3
QUAD_K = Unit("4K", (("K", 1),), factor=4.0, offset=1.0)    # value_SI = 4 v + 1
MILLISECOND = Unit("ms", (("s", 1),), factor=0.001)
ONE = Unit("1", ())


def test_a_unit_defaults_to_si_itself() -> None:
    assert (KELVIN.factor, KELVIN.offset, KELVIN.defined) == (1.0, 0.0, True)


def test_compatibility_of_defined_units_is_by_exponents() -> None:
    assert KELVIN.compatible(CELSIUS) and CELSIUS.compatible(DOUBLE_K)
    assert not KELVIN.compatible(MILLISECOND)
    assert not ONE.compatible(Unit("rad", (("rad", 1),)))


def test_an_undefined_unit_is_compatible_by_name_only() -> None:
    """Not with the plain number 1 (whose exponents, none, it shares), only its name."""
    foo = Unit("foo", (), defined=False)
    assert foo.compatible(Unit("foo", (), defined=False))
    assert not foo.compatible(Unit("bar", (), defined=False))
    assert not foo.compatible(ONE) and not ONE.compatible(foo)
    # An SSD that defines "ms" matches an FMU that only names it.
    assert Unit("ms", (), defined=False).compatible(MILLISECOND)
    assert MILLISECOND.compatible(Unit("ms", (), defined=False))


def test_conversion_goes_by_way_of_si() -> None:
    """2K -> 4K: SI = 2 v + 3 = 4 w + 1, so w = 0.5 v + 0.5."""
    assert DOUBLE_K.conversion_to(QUAD_K) == (0.5, 0.5)
    assert QUAD_K.conversion_to(DOUBLE_K) == (2.0, -1.0)  # v = 2 w - 1
    assert CELSIUS.conversion_to(KELVIN) == (1.0, 273.15)
    assert MILLISECOND.conversion_to(Unit("s", (("s", 1),))) == (0.001, 0.0)


def test_conversion_within_one_name_or_with_an_undefined_unit_is_the_identity() -> None:
    assert CELSIUS.conversion_to(CELSIUS) == (1.0, 0.0)
    assert DOUBLE_K.conversion_to(DOUBLE_K) == (1.0, 0.0)
    named = Unit("ms", (), defined=False)
    assert named.conversion_to(MILLISECOND) == (1.0, 0.0)  # not 1 / 0.001
    assert MILLISECOND.conversion_to(named) == (1.0, 0.0)  # not 0.001


def test_plain_number_is_dimensionless_factor_1_offset_0_and_defined() -> None:
    assert ONE.is_plain_number
    assert not Unit("percent", (), factor=0.01).is_plain_number
    assert not Unit("shifted", (), offset=1.0).is_plain_number
    assert not Unit("rad", (("rad", 1),)).is_plain_number
    assert not Unit("1", (), defined=False).is_plain_number


def test_describe_lists_the_exponents() -> None:
    assert Unit("N", (("kg", 1), ("m", 1), ("s", -2))).describe() == "kg.m.s^-2"
    assert Unit("m2", (("m", 2),)).describe() == "m^2"
    assert KELVIN.describe() == "K"
    assert ONE.describe() == "1"
    assert Unit("foo", (), defined=False).describe() == "undefined"


def test_from_fmpy_reads_the_base_unit() -> None:
    from fmpy.model_description import BaseUnit
    from fmpy.model_description import Unit as FmpyUnit

    torque = FmpyUnit("N.m", BaseUnit(kg=1, m=2, s=-2, factor=0.5, offset=0.25))
    assert from_fmpy(torque) == Unit("N.m", (("kg", 1), ("m", 2), ("s", -2)), 0.5, 0.25)
    assert from_fmpy(FmpyUnit("one", BaseUnit())) == Unit("one", ())
    assert from_fmpy(FmpyUnit("foo")) == Unit("foo", (), defined=False)


# -- the shipped FMUs' unit definitions ------------------------------------------------------

def _si(name: str) -> tuple[dict[str, int], float]:
    """Base-unit exponents and factor of a unit written as FMUs name them ('N.m/rad',
    'm/s2', '1/s'), derived here from the SI definitions N = kg.m/s2, J = N.m, W = J/s,
    V = W/A, Ohm = V/A, H = V.s/A and deg = pi/180 rad."""
    def add(*terms: tuple[dict[str, int], int]) -> dict[str, int]:
        total: dict[str, int] = {}
        for exps, sign in terms:
            for key, value in exps.items():
                total[key] = total.get(key, 0) + sign * value
        return {k: v for k, v in total.items() if v}

    base = {k: {k: 1} for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")}
    newton = add((base["kg"], 1), (base["m"], 1), (base["s"], -2))
    joule = add((newton, 1), (base["m"], 1))
    watt = add((joule, 1), (base["s"], -1))
    volt = add((watt, 1), (base["A"], -1))
    named = {**base, "N": newton, "J": joule, "W": watt, "V": volt,
             "Ohm": add((volt, 1), (base["A"], -1)),
             "H": add((volt, 1), (base["s"], 1), (base["A"], -1)), "deg": base["rad"]}
    factors = {"deg": math.pi / 180}
    exps: dict[str, int] = {}
    factor = 1.0
    for part, sign in zip(name.split("/", 1), (1, -1)):
        for token in part.split("."):
            symbol = token.rstrip("0123456789")
            power = int(token[len(symbol):] or 1)
            if symbol in ("", "1"):
                continue
            exps = add((exps, 1), (named[symbol], sign * power))
            factor *= factors.get(symbol, 1.0) ** (sign * power)
    return exps, factor


def test_si_derivation_itself() -> None:
    """The derivation above, against exponents written out by hand."""
    assert _si("N.m") == ({"kg": 1, "m": 2, "s": -2}, 1.0)
    assert _si("V.s/rad") == ({"kg": 1, "m": 2, "s": -2, "A": -1, "rad": -1}, 1.0)
    assert _si("Ohm") == ({"kg": 1, "m": 2, "s": -3, "A": -2}, 1.0)
    assert _si("1/s") == ({"s": -1}, 1.0)
    assert _si("rad/s2") == ({"rad": 1, "s": -2}, 1.0)


def test_every_fmu_unit_definition_has_the_si_exponents(fmu_dir: Path, fmus: list[Path]) -> None:
    """Every UnitDefinitions entry of every shipped FMU (and CoUnits for K/degC/degF/ms,
    whose definitions are checked against T[K] = T[degC] + 273.15 = (T[degF] + 459.67)
    * 5/9)."""
    from fmpy import read_model_description

    checked = 0
    for fmu in sorted(fmu_dir.glob("*.fmu")):
        for definition in read_model_description(str(fmu)).unitDefinitions:
            unit = from_fmpy(definition)
            exps, factor = _si(unit.name)
            assert dict(unit.exponents) == exps, (fmu.name, unit.name)
            assert unit.factor == factor and unit.offset == 0.0, (fmu.name, unit.name)
            checked += 1
    assert checked >= 20
    units = {u.name: from_fmpy(u) for u in read_model_description(str(fmus[-1])).unitDefinitions}
    assert units["degC"].offset == 273.15 and units["K"].offset == 0.0
    assert units["degF"].factor * 212 + units["degF"].offset == 373.15  # boiling point
    assert units["degF"].factor * 32 + units["degF"].offset == 273.15  # freezing point
    assert units["ms"].factor == 0.001


def test_validate_prints_the_unit_warning(folder: Path) -> None:
    probe_system(folder, [("y_rad", "b", "u_none", "")], source={})
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "validate", str(folder)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert ("connection a.y_rad -> b.u_none: 'a.y_rad' has unit 'rad' but 'b.u_none' has "
            "none") in proc.stdout
