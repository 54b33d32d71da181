"""Every bound value is checked against the variable's declared range, and every number
the loader reads is finite and in range; each violation is one problem line, all at once.

CoUnits (tests/support/fmus/CoUnits.py) declares: ``T_abs`` [K] in [0, 500]; Integer ``n`` in
[-3, 3]; Enumeration ``level`` with items 1, 2, 5; ``fraction`` in [0, 1] and ``angle``
[rad] in [-1, 1], both only through their declared types.
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy.model_description import Item, ModelVariable, SimpleType

from orchestrator.bindings import _coerce, _enumeration_item, _range_problems
from orchestrator.errors import SspFormatError, SystemCheckError
from orchestrator.run import check
from orchestrator.settings import RunSettings
from orchestrator.system import INT32_MAX, INT32_MIN, declared_bounds, split_instance_name
from tests.support.ssp_helpers import (
    build_unit_fmu,
    component,
    inline_values,
    write_ssd,
    write_ssv,
)

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def unit_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_unit_fmu(tmp_path_factory.mktemp("range_fmu"))


@pytest.fixture
def folder(tmp_path: Path, unit_fmu: Path) -> Path:
    resources = tmp_path / "sys" / "resources"
    resources.mkdir(parents=True)
    shutil.copy(unit_fmu, resources / unit_fmu.name)
    return tmp_path / "sys"


def system(folder: Path, values: dict[str, tuple[str, str, str | None]] | None = None,
           **kwargs) -> Path:
    """One CoUnits instance ``a`` with inline ``values`` (name -> (type, text, unit))."""
    bindings = inline_values(values) if values else ""
    return write_ssd(folder, [component("a", "CoUnits", bindings=bindings)], [], **kwargs)


def problems(folder: Path, **kwargs) -> list[str]:
    with pytest.raises(SystemCheckError) as info:
        check(folder, RunSettings(**kwargs))
    return info.value.problems


def values(folder: Path, **kwargs) -> dict[str, object]:
    return {a.variable: a.value for a in check(folder, RunSettings(**kwargs)).assignments}


# -- min / max / enumeration ----------------------------------------------------------------

@pytest.mark.parametrize(("name", "text", "message"), [
    ("T_abs", "-5", "value -5.0 K is below the minimum 0 K"),
    ("T_abs", "500.5", "value 500.5 K is above the maximum 500 K"),
    ("n", "4", "value 4 is above the maximum 3"),
    ("n", "-4", "value -4 is below the minimum -3"),
    ("fraction", "1.5", "value 1.5 is above the maximum 1"),     # bound of the declared type
    ("fraction", "-0.25", "value -0.25 is below the minimum 0"),
    ("angle", "2", "value 2.0 rad is above the maximum 1 rad"),  # unit and bound: type
    ("level", "3", "value 3 is not an item of enumeration 'Level' (1 (low), 2 (mid), "
                   "5 (high))"),
])
def test_set_outside_the_declared_range_is_refused(folder: Path, name: str, text: str,
                                                   message: str) -> None:
    system(folder)
    (problem,) = problems(folder, overrides=((f"a.{name}", text),))
    assert problem == f"--set a.{name}={text} -> a.{name}: {message}"


@pytest.mark.parametrize(("name", "text"), [
    ("T_abs", "0"), ("T_abs", "500"), ("n", "-3"), ("n", "3"), ("fraction", "0"),
    ("fraction", "1"), ("angle", "-1"), ("level", "1"), ("level", "2"), ("level", "5"),
])
def test_bounds_are_inclusive_and_items_accepted(folder: Path, name: str, text: str) -> None:
    system(folder)
    assert values(folder, overrides=((f"a.{name}", text),))[name] == float(text)


def test_range_is_checked_in_the_variable_unit_after_conversion(folder: Path) -> None:
    """-300 degC = -26.85 K < 0 K; 250 degC = 523.15 K > 500 K; 90 deg = 1.5708 rad > 1 rad;
    200 degC = 473.15 K and 45 deg = 0.785 rad are inside."""
    (folder / "set.ssv").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet version="1.0" name="s" '
        'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">'
        '<ssv:Parameters><ssv:Parameter name="a.angle"><ssv:Real value="90" unit="deg"/>'
        "</ssv:Parameter></ssv:Parameters></ssv:ParameterSet>\n")
    system(folder, {"T_abs": ("Real", "-300", "degC")})
    found = problems(folder, parameter_sets=(folder / "set.ssv",))
    assert len(found) == 2
    assert "parameter 'T_abs' -> a.T_abs: value -26.850000000000023 K is below the minimum " \
           "0 K" in found[0] and found[0].startswith("SystemStructure.ssd:")
    assert found[1].startswith("set.ssv:")
    assert "parameter 'a.angle' -> a.angle: value 1.5707963267948966 rad is above the " \
           "maximum 1 rad" in found[1]
    system(folder, {"T_abs": ("Real", "250", "degC")})
    (problem,) = problems(folder)
    assert "value 523.15 K is above the maximum 500 K" in problem
    system(folder, {"T_abs": ("Real", "200", "degC"), "angle": ("Real", "45", "deg")})
    assert values(folder)["T_abs"] == 473.15


@pytest.mark.parametrize("text", ["inf", "-inf", "nan", "Infinity", "-INF", "NaN"])
def test_set_non_finite_real_is_refused(folder: Path, text: str) -> None:
    system(folder)
    (problem,) = problems(folder, overrides=(("a.p_s", text),))
    assert problem.startswith(f"--set a.p_s={text} -> a.p_s: value ")
    assert problem.endswith("is not a finite number")


@pytest.mark.parametrize("text", ["INF", "-INF", "NaN"])
def test_non_finite_real_in_a_parameter_set_is_refused(folder: Path, text: str) -> None:
    system(folder, {"p_s": ("Real", text, None)})
    (problem,) = problems(folder)
    assert "parameter 'p_s' -> a.p_s: value" in problem and "is not a finite number" in problem


@pytest.mark.parametrize(("text", "shown"), [("4294967299", "4294967299"),
                                             ("2147483648", "2147483648"),
                                             ("-2147483649", "-2147483649")])
def test_integer_outside_32_bits_is_refused(folder: Path, text: str, shown: str) -> None:
    system(folder)
    (problem,) = problems(folder, overrides=(("a.n", text),))
    assert problem == (f"--set a.n={text} -> a.n: value {shown} is outside the 32-bit range "
                       "of FMI 2.0 Integer [-2147483648, 2147483647]")


def test_every_violation_is_listed_at_once(folder: Path, tmp_path: Path) -> None:
    """One problem per violation, from every source: inline set, .ssv, --set."""
    extra = write_ssv(tmp_path / "extra.ssv", {"a.n": -4})
    system(folder, {"T_abs": ("Real", "-1", None), "fraction": ("Real", "2", None)})
    found = problems(folder, parameter_sets=(extra,),
                     overrides=(("a.level", "4"), ("a.angle", "-3"), ("a.p_K", "nan")))
    assert len(found) == 6
    for fragment in ("a.T_abs: value -1.0 K is below", "a.fraction: value 2.0 is above",
                     "extra.ssv", "a.n: value -4 is below", "a.level: value 4 is not an item",
                     "a.angle: value -3.0 rad is below", "a.p_K: value nan is not a finite"):
        assert any(fragment in p for p in found), (fragment, found)


def test_range_is_checked_on_the_value_finally_applied(folder: Path) -> None:
    """An out-of-range value of a file that --set replaces is never applied: accepted; an
    out-of-range --set over a valid file value is refused (one line, the --set one)."""
    system(folder, {"T_abs": ("Real", "-1", None)})
    assert values(folder, overrides=(("a.T_abs", "10"),))["T_abs"] == 10.0
    system(folder, {"T_abs": ("Real", "10", None)})
    assert problems(folder, overrides=(("a.T_abs", "-2"),)) == [
        "--set a.T_abs=-2 -> a.T_abs: value -2.0 K is below the minimum 0 K"]


def test_validate_lists_every_range_problem(folder: Path) -> None:
    system(folder)
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "validate", str(folder),
                           "--set", "a.T_abs=-5", "--set", "a.n=9", "--set", "a.level=0"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert lines == [f"{folder}: --set a.T_abs=-5 -> a.T_abs: value -5.0 K is below the "
                     "minimum 0 K",
                     f"{folder}: --set a.n=9 -> a.n: value 9 is above the maximum 3",
                     f"{folder}: --set a.level=0 -> a.level: value 0 is not an item of "
                     "enumeration 'Level' (1 (low), 2 (mid), 5 (high))",
                     f"{folder}: 3 problem(s)"]


# -- numbers read from the SSD ---------------------------------------------------------------

def _with_experiment(folder: Path, experiment: str, annotation: str = "") -> Path:
    ssd = system(folder)
    text = ssd.read_text().replace('<ssd:DefaultExperiment startTime="0" stopTime="1.0"/>',
                                   experiment)
    if annotation:
        text = text.replace("</ssd:Elements>", "</ssd:Elements><ssd:Annotations>"
                            f"{annotation}</ssd:Annotations>")
    ssd.write_text(text)
    return ssd


@pytest.mark.parametrize(("experiment", "message"), [
    ('startTime="0" stopTime="INF"', "DefaultExperiment/@stopTime: 'INF' is not a finite"),
    ('startTime="0" stopTime="NaN"', "DefaultExperiment/@stopTime: 'NaN' is not a finite"),
    ('startTime="-INF" stopTime="1"', "DefaultExperiment/@startTime: '-INF' is not a finite"),
    ('startTime="0" stopTime="1e300"', "DefaultExperiment/@stopTime: '1e300' s is beyond the "
                                       "largest supported time 1e+15 s"),
    ('startTime="2" stopTime="1"', "DefaultExperiment: stopTime 1.0 s must be after "
                                   "startTime 2.0 s"),
    ('startTime="0" stopTime="0"', "DefaultExperiment: stopTime 0.0 s must be after "
                                   "startTime 0.0 s"),
])
def test_bad_experiment_times_are_one_line_errors(folder: Path, experiment: str,
                                                  message: str) -> None:
    _with_experiment(folder, f"<ssd:DefaultExperiment {experiment}/>")
    with pytest.raises(SspFormatError, match=r"^SystemStructure\.ssd:\d+ " + re.escape(message)):
        check(folder)


MASTER = ('<ssc:Annotation type="org.arm2-cosim.master"><m:Master '
          'xmlns:m="https://arm2-cosim.org/SSP/master" {}</m:Master></ssc:Annotation>')
OSP = ('<ssc:Annotation type="org.open-simulation-platform"><osp:SimulationInformation '
       'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">'
       '<osp:FixedStepMaster description="x" stepSize="{}"/></osp:SimulationInformation>'
       "</ssc:Annotation>")


@pytest.mark.parametrize(("annotation", "message"), [
    (MASTER.format('stepSize="0">'), r"Master/@stepSize: step size '0' s must be > 0"),
    (MASTER.format('stepSize="-1e-3">'), r"Master/@stepSize: step size '-1e-3' s must be > 0"),
    (MASTER.format('stepSize="1e300">'), r"Master/@stepSize: '1e300' s is beyond"),
    (MASTER.format('stepSize="NaN">'), r"Master/@stepSize: 'NaN' is not a finite number"),
    (MASTER.format('><m:EventTime value="INF"/>'), r"EventTime/@value: 'INF' is not a finite"),
    (MASTER.format('><m:EventTime value="1e300"/>'), r"EventTime/@value: '1e300' s is beyond"),
    (OSP.format("INF"), r"osp:FixedStepMaster/@stepSize: 'INF' is not a finite number"),
    (OSP.format("0"), r"osp:FixedStepMaster/@stepSize: step size '0' s must be > 0"),
])
def test_bad_annotation_numbers_are_one_line_errors(folder: Path, annotation: str,
                                                    message: str) -> None:
    _with_experiment(folder, '<ssd:DefaultExperiment startTime="0" stopTime="1"/>',
                     annotation)
    with pytest.raises(SspFormatError, match=r"^SystemStructure\.ssd:\d+ " + message):
        check(folder)


def test_bad_libcosim_base_step_is_an_error(folder: Path) -> None:
    _with_experiment(folder, '<ssd:DefaultExperiment startTime="0" stopTime="1">'
                     '<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform" '
                     'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations">'
                     '<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="-INF"/>'
                     "</osp:Algorithm></ssc:Annotation></ssd:Annotations>"
                     "</ssd:DefaultExperiment>")
    with pytest.raises(SspFormatError, match=r"FixedStepAlgorithm/@baseStepSize: '-INF' is "
                                             "not a finite number"):
        check(folder)


def test_good_times_are_read(folder: Path) -> None:
    _with_experiment(folder, '<ssd:DefaultExperiment startTime="-1" stopTime="1e15"/>',
                     MASTER.format('stepSize="0.5"><m:EventTime value="0.25"/>'))
    desc = check(folder).description
    assert (desc.start_time, desc.stop_time, desc.step_size, desc.event_times) == \
        (-1.0, 1e15, 0.5, [0.25])


# -- the arm2 system ---------------------------------------------------------------------------

def test_arm2_declared_ranges(arm2_ssp: Path) -> None:
    """K_body = -5 (min 0), a 95 deg slope (max 90 deg), mode = 2 (max 1): three lines."""
    found = problems(arm2_ssp, overrides=(("body.K_body", "-5"), ("body.slope_deg", "95"),
                                          ("rotation.mode", "2")))
    assert found == [
        "--set body.K_body=-5 -> body.K_body: value -5.0 N.m/rad is below the minimum 0 N.m/rad",
        "--set body.slope_deg=95 -> body.slope_deg: value 95.0 deg is above the maximum 90 deg",
        "--set rotation.mode=2 -> rotation.mode: value 2 is above the maximum 1",
    ]


# == Exact answers for the value checks: coercion, bounds, enumeration items, instance names ======
# Exact answers for the helpers of :mod:`orchestrator.system` (value coercion, bounds,
# enumeration items, instance-name splitting), closing the gaps mutation testing found.
#
# The model-description objects are fmpy's own classes built by hand, so each case states
# exactly what an FMU declares.


def _variable(var_type: str = "Real", declared: SimpleType | None = None,
              **attributes: str) -> ModelVariable:
    return ModelVariable(name="v", valueReference=0, type=var_type, declaredType=declared,
                         **attributes)


def _mode_type() -> SimpleType:
    """An Enumeration whose name order (a, b, c) is not its value order (c=1, a=2, b=5)."""
    return SimpleType(name="Mode", type="Enumeration",
                      items=[Item(name="a", value="2"), Item(name="b", value="5"),
                             Item(name="c", value="1")])


# -- split_instance_name -----------------------------------------------------------------

def test_the_longest_instance_prefix_wins_whatever_the_order_given() -> None:
    for instances in (["arm", "arm.tip"], ["arm.tip", "arm"]):
        assert split_instance_name("arm.tip.force", instances) == ("arm.tip", "force")
    assert split_instance_name("arm.speed", ["arm", "arm.tip"]) == ("arm", "speed")


def test_a_name_of_no_instance_is_none() -> None:
    assert split_instance_name("base.speed", ["arm", "arm.tip"]) is None
    assert split_instance_name("arm", ["arm"]) is None  # an instance, not a variable
    assert split_instance_name("x", []) is None


# -- declared_bounds -----------------------------------------------------------------------------

def test_a_variable_bound_overrides_its_declared_type() -> None:
    declared = SimpleType(name="Angle", type="Real", min="-3", max="3")
    assert declared_bounds(_variable(declared=declared, min="-1")) == (-1.0, 3.0)
    assert declared_bounds(_variable(declared=declared, max="2")) == (-3.0, 2.0)
    assert declared_bounds(_variable(declared=declared)) == (-3.0, 3.0)
    assert declared_bounds(_variable(min="0.5")) == (0.5, None)
    assert declared_bounds(_variable()) == (None, None)


# -- _range_problems ---------------------------------------------------------------------

def test_a_value_that_failed_coercion_is_not_range_checked() -> None:
    # _coerce returns None for a value of the wrong type; the range check must skip it
    # (comparing None with the bound would raise).
    assert _range_problems(None, _variable(min="0", max="1"), "m", "x") == []
    assert _range_problems(None, _variable("Integer", min="0"), None, "x") == []


def test_strings_and_booleans_have_no_range() -> None:
    assert _range_problems("abc", _variable("String"), None, "x") == []
    assert _range_problems(True, _variable("Boolean"), None, "x") == []


def test_bounds_are_reported_with_the_unit() -> None:
    found = _range_problems(-2.0, _variable(min="-1", max="1"), "rad", "p.q")
    assert found == ["p.q: value -2.0 rad is below the minimum -1 rad"]
    found = _range_problems(7, _variable("Integer", max="5"), None, "p.n")
    assert found == ["p.n: value 7 is above the maximum 5"]


def test_an_enumeration_value_must_be_an_item_listed_in_value_order() -> None:
    var = _variable("Enumeration", declared=_mode_type())
    assert _range_problems(5, var, None, "p.mode") == []
    assert _range_problems(3, var, None, "p.mode") == [
        "p.mode: value 3 is not an item of enumeration 'Mode' (1 (c), 2 (a), 5 (b))"]


# -- _enumeration_item -------------------------------------------------------------------

def test_an_item_name_gives_its_value() -> None:
    problems: list[str] = []
    var = _variable("Enumeration", declared=_mode_type())
    assert _enumeration_item(" b ", var, "p.mode", problems) == 5
    assert _enumeration_item("7", var, "p.mode", problems) == "7"  # left to the range check
    assert problems == []


def test_an_unknown_item_name_lists_the_items_in_value_order() -> None:
    problems: list[str] = []
    var = _variable("Enumeration", declared=_mode_type())
    _enumeration_item("d", var, "p.mode", problems)
    assert problems == ["p.mode: value 'd' is not an item of enumeration 'Mode' "
                        "(1 (c), 2 (a), 5 (b))"]


# -- _coerce -----------------------------------------------------------------------------

@pytest.mark.parametrize("var_type", ["Integer", "Enumeration"])
def test_an_integral_float_is_an_integer_and_a_fraction_is_refused(var_type: str) -> None:
    problems: list[str] = []
    value = _coerce(3.0, var_type, "p.n", problems)
    assert value == 3 and type(value) is int and problems == []
    assert _coerce(3.5, var_type, "p.n", problems) is None
    assert problems == [f"p.n: value 3.5 does not fit type {var_type}"]


def test_integers_outside_32_bits_are_refused_at_both_ends() -> None:
    problems: list[str] = []
    assert _coerce(INT32_MAX, "Integer", "p.n", problems) == INT32_MAX
    assert _coerce(INT32_MIN, "Integer", "p.n", problems) == INT32_MIN
    assert problems == []
    _coerce(INT32_MAX + 1, "Integer", "p.n", problems)
    _coerce(float(INT32_MIN - 1), "Integer", "p.n", problems)
    assert problems == [
        f"p.n: value {INT32_MAX + 1} is outside the 32-bit range of FMI 2.0 Integer "
        f"[{INT32_MIN}, {INT32_MAX}]",
        f"p.n: value {INT32_MIN - 1} is outside the 32-bit range of FMI 2.0 Integer "
        f"[{INT32_MIN}, {INT32_MAX}]"]


@pytest.mark.parametrize("text, expected", [("true", True), (" TRUE ", True), ("1", True),
                                            ("false", False), ("False", False), ("0", False)])
def test_boolean_words_and_digits(text: str, expected: bool) -> None:
    problems: list[str] = []
    assert _coerce(text, "Boolean", "p.b", problems) is expected
    assert problems == []


@pytest.mark.parametrize("text", ["yes", "2", "", "truee"])
def test_other_boolean_text_is_refused(text: str) -> None:
    problems: list[str] = []
    assert _coerce(text, "Boolean", "p.b", problems) is None
    assert problems == [f"p.b: value {text!r} does not fit type Boolean"]


def test_non_text_booleans_keep_their_truth() -> None:
    problems: list[str] = []
    assert _coerce(True, "Boolean", "p.b", problems) is True
    assert _coerce(0, "Boolean", "p.b", problems) is False
    assert _coerce(2, "Boolean", "p.b", problems) is True
    assert problems == []


def test_booleans_are_not_numbers() -> None:
    problems: list[str] = []
    assert _coerce(True, "Real", "p.x", problems) is None
    assert _coerce(False, "Integer", "p.n", problems) is None
    assert problems == ["p.x: value True does not fit type Real",
                        "p.n: value False does not fit type Integer"]


def test_reals_must_be_finite() -> None:
    problems: list[str] = []
    assert _coerce("2.5", "Real", "p.x", problems) == 2.5
    assert math.isinf(_coerce("inf", "Real", "p.x", problems))
    assert problems == ["p.x: value inf is not a finite number"]


def test_strings_pass_as_text() -> None:
    problems: list[str] = []
    assert _coerce(12, "String", "p.s", problems) == "12"
    assert problems == []
