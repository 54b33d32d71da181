"""Exact answers for the helpers of :mod:`orchestrator.system` (value coercion, bounds,
enumeration items, instance-name splitting), closing the gaps mutation testing found.

The model-description objects are fmpy's own classes built by hand, so each case states
exactly what an FMU declares. Run with the sampled mutation run of docs/testing.md.
"""

from __future__ import annotations

import math

import pytest
from fmpy.model_description import Item, ModelVariable, SimpleType

from orchestrator.bindings import _coerce, _enumeration_item, _range_problems
from orchestrator.system import (
    INT32_MAX,
    INT32_MIN,
    declared_bounds,
    split_instance_name,
)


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
