"""Parameter values bound to a system: the SSD's parameter sets, --parameter-set files
and --set values resolved to the component and variable each names, parsed by its type,
checked against its range and causality, the later taking precedence."""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from typing import Any

from fmpy.model_description import ModelVariable

from .errors import did_you_mean
from .ssp.reader import ParameterBindingDecl, ParameterValue, SystemDescription
from .system import (
    INT32_MAX,
    INT32_MIN,
    SETTABLE_CAUSALITIES,
    Assignment,
    Component,
    declared_bounds,
    enumeration_items,
    split_instance_name,
    unit_of,
)
from .values import parse_decimal


def _range_problems(value: Any, var: ModelVariable, unit: str | None, where: str,
                    allowed: tuple[int, ...] = ()) -> list[str]:
    """Every declared bound ``value`` violates (min/max, Enumeration items, the values
    ``allowed`` by the FMU's annotation), one line each; ``value`` is already in the
    variable's unit."""
    found: list[str] = []
    if var.type not in ("Real", "Integer", "Enumeration") or value is None:
        return found
    low, high = declared_bounds(var)
    suffix = f" {unit}" if unit else ""
    if low is not None and value < low:
        found.append(f"{where}: value {value!r}{suffix} is below the minimum {low:g}{suffix}")
    if high is not None and value > high:
        found.append(f"{where}: value {value!r}{suffix} is above the maximum {high:g}{suffix}")
    if allowed and not found and value not in allowed:  # within min/max, not in the set
        values = ", ".join(str(v) for v in allowed)
        found.append(f"{where}: value {value!r} is not one of the values the FMU accepts "
                     f"({values})")
    declared = var.declaredType
    if var.type == "Enumeration" and declared is not None and declared.items:
        allowed = {int(item.value): item.name for item in declared.items}
        if value not in allowed:
            items = ", ".join(f"{v} ({n})" for v, n in sorted(allowed.items()))
            found.append(f"{where}: value {value!r} is not an item of enumeration "
                         f"'{declared.name}' ({items})")
    return found


def _enumeration_item(text: str, var: ModelVariable, where: str, problems: list[str]) -> Any:
    """An Enumeration value given as text: an item name -> its value; an integer literal
    is left to :func:`_coerce` (and the range check); anything else is a problem."""
    items = enumeration_items(var)
    name = text.strip()
    if name in items:
        return items[name]
    try:
        int(name)
    except ValueError:
        listed = ", ".join(f"{v} ({n})" for n, v in sorted(items.items(), key=lambda i: i[1]))
        problems.append(f"{where}: value {text!r} is not an item of enumeration "
                        f"'{var.declaredType.name if var.declaredType else '?'}' ({listed})")
    return text


#: An integer as text: ASCII digits with an optional sign, blanks around it.
_INTEGER = re.compile(r"[ \t]*[+-]?[0-9]+[ \t]*")


def _coerce(value: Any, var_type: str, where: str, problems: list[str]) -> Any:
    try:
        if var_type == "Real":
            if isinstance(value, bool):
                raise ValueError
            # Text is read as a CSV reader reads it ("1_5" is not 15).
            number = parse_decimal(value) if isinstance(value, str) else float(value)
            if not math.isfinite(number):
                problems.append(f"{where}: value {number!r} is not a finite number")
            return number
        if var_type in ("Integer", "Enumeration"):
            if isinstance(value, float):
                if not value.is_integer():
                    raise ValueError
                value = int(value)
            if isinstance(value, bool):
                raise ValueError
            if isinstance(value, str) and not _INTEGER.fullmatch(value):
                raise ValueError  # int() takes "1_5" and any script's digits too
            number = int(value)
            if not INT32_MIN <= number <= INT32_MAX:
                problems.append(f"{where}: value {number} is outside the 32-bit range of "
                                f"FMI 2.0 {var_type} [{INT32_MIN}, {INT32_MAX}]")
            return number
        if var_type == "Boolean":
            if isinstance(value, str):
                lowered = value.strip().lower()
                if lowered not in ("true", "false", "1", "0"):
                    raise ValueError
                return lowered in ("true", "1")
            return bool(value)
        return str(value)
    except (TypeError, ValueError, OverflowError):
        problems.append(f"{where}: value {value!r} does not fit type {var_type}")
        return None


def bind_values(system_desc: SystemDescription, components: dict[str, Component],
                 bindings: list[tuple[str | None, ParameterBindingDecl]],
                 problems: list[str], value_problems: dict[str, int] | None = None
                 ) -> list[Assignment]:
    """Resolve parameter values; later entries override earlier ones.

    Every value is checked for its type and unit where it is bound; the declared range
    (min/max, Enumeration items) is checked on the value that is finally applied, so a
    later binding (``--set``) can replace an out-of-range value of a file. Every
    problem of a value (an unknown or unsettable name, a wrong type or unit, a range) is
    counted in ``value_problems`` under the component it belongs to (``""``: a name that
    names no component), so a caller can tell them from problems of the structure.
    """
    resolved: dict[tuple[str, str], tuple[Assignment, str]] = {}
    for scope, binding in bindings:
        for value in binding.values:
            before = len(problems)
            target = _resolve_name(scope, value, components, system_desc.components, problems)
            if target is None:
                _count(value_problems, _owner(scope, value, system_desc.components),
                       len(problems) - before)
                continue
            comp, var = target
            assignment = _assignment(comp, var, value, binding, system_desc, problems)
            _count(value_problems, comp.name, len(problems) - before)
            if assignment is not None:
                where = f"{value.origin} -> {comp.name}.{var.name}"
                # Re-insert so that problems come in the order of the values applied.
                resolved.pop((comp.name, var.name), None)
                resolved[(comp.name, var.name)] = (assignment, where)
    checked = []
    for (comp_name, var_name), (assignment, where) in resolved.items():
        comp = components[comp_name]
        var = comp.variables[var_name]
        unit = unit_of(comp, var)
        found = _range_problems(assignment.value, var, unit.name if unit else None, where,
                                comp.allowed.get(var_name, ()))
        if found:
            problems += found
            _count(value_problems, comp_name, len(found))
        else:
            checked.append(assignment)
    return checked


def _owner(scope: str | None, value: ParameterValue, declared: Iterable[str]) -> str:
    """The component a value is meant for (``""`` when its name names none)."""
    if scope is not None:
        return scope
    split = split_instance_name(value.name, declared)
    return split[0] if split is not None else ""


def _count(counts: dict[str, int] | None, component: str, found: int) -> None:
    if counts is not None and found:
        counts[component] = counts.get(component, 0) + found


def _settable_names(components: dict[str, Component]) -> list[str]:
    """``INSTANCE.VAR`` of every variable a value may be given to (the suggestions for a
    mistyped name)."""
    return [f"{name}.{var.name}" for name, comp in components.items()
            for var in comp.variables.values()
            if var.causality in SETTABLE_CAUSALITIES
            or (var.initial in ("exact", "approx") and var.variability != "constant")]


def _resolve_name(scope: str | None, value: ParameterValue, components: dict[str, Component],
                  declared: Iterable[str], problems: list[str]
                  ) -> tuple[Component, ModelVariable] | None:
    if scope is not None:
        comp = components[scope]
        name = value.name
    else:
        split = split_instance_name(value.name, declared)
        if split is None:
            hint = did_you_mean(value.name, _settable_names(components))
            problems.append(f"{value.origin}: '{value.name}' names no component of the "
                            f"system{hint}")
            return None
        owner, name = split
        if owner not in components:
            return None  # its FMU failed to load: already reported
        comp = components[owner]
    var = comp.variables.get(name)
    if var is None:
        # the variable's name alone: a shared "INSTANCE." would make any name look close
        hint = did_you_mean(name, [n.split(".", 1)[1] for n in
                                   _settable_names({comp.name: comp})], f"{comp.name}.")
        problems.append(f"{value.origin}: component '{comp.name}' has no variable "
                        f"'{name}'{hint}")
        return None
    settable = (var.causality in SETTABLE_CAUSALITIES
                or (var.initial in ("exact", "approx") and var.variability != "constant"))
    if not settable:
        problems.append(f"{value.origin}: '{comp.name}.{name}' (causality {var.causality}) "
                        "cannot be set before initialization")
        return None
    return comp, var


def _assignment(comp: Component, var: ModelVariable, value: ParameterValue,
                binding: ParameterBindingDecl | None, desc: SystemDescription,
                problems: list[str]) -> Assignment | None:
    """The value to set: coerced to the variable's type (finite, 32-bit integers) and
    converted from the value's unit to the variable's; None (and every problem appended)
    otherwise. The declared range is checked by :func:`bind_values`."""
    where = f"{value.origin} -> {comp.name}.{var.name}"
    if value.type != "text" and value.type != var.type and (value.type, var.type) not in (
            ("Integer", "Real"), ("Integer", "Enumeration")):
        # e.g. ssv:Real 1.5 for a String (silently "1.5") or ssv:String for a Boolean
        problems.append(f"{where}: an ssv:{value.type} value cannot set {var.type} variable "
                        f"'{comp.name}.{var.name}'")
        return None
    before = len(problems)
    raw = value.value
    if var.type == "Enumeration" and isinstance(raw, str):
        raw = _enumeration_item(raw, var, where, problems)
        if len(problems) > before:
            return None
    converted = _coerce(raw, var.type, where, problems)
    if len(problems) > before:
        return None
    target_unit = unit_of(comp, var)
    if value.unit:
        source_unit = ((binding.units.get(value.unit) if binding else None)
                       or desc.units.get(value.unit) or comp.units.get(value.unit))
        if (source_unit is None and target_unit is not None
                and target_unit.name == value.unit):
            source_unit = target_unit  # named by the FMU itself without a definition
        if source_unit is None:
            problems.append(f"{where}: unit '{value.unit}' is not defined (no ssv:Unit, "
                            f"ssd:Unit or UnitDefinitions unit of {comp.fmu.name} has "
                            "that name)")
            return None
        if target_unit is None:
            problems.append(f"{where}: value {value.value!r} has unit '{value.unit}' but "
                            f"'{comp.name}.{var.name}' has no unit: give the variable a "
                            "unit or the value none (it would be applied as a plain number)")
            return None
        if not source_unit.compatible(target_unit):
            problems.append(f"{where}: unit '{value.unit}' ({source_unit.describe()}) is "
                            f"incompatible with '{target_unit.name}' "
                            f"({target_unit.describe()})")
            return None
        scale, shift = source_unit.conversion_to(target_unit)
        converted = scale * converted + shift
        if not math.isfinite(converted):
            problems.append(f"{where}: value {value.value!r} {value.unit} is "
                            f"{converted!r} in '{target_unit.name}' (not finite)")
            return None
    return Assignment(comp.name, var.name, var.type, converted, value.origin)


def bindings_in_order(desc: SystemDescription, components: dict[str, Component],
                       extra_bindings: Sequence[ParameterBindingDecl],
                       overrides: Sequence[tuple[str, str]]
                       ) -> list[tuple[str | None, ParameterBindingDecl]]:
    """Every parameter binding as (component or None for system level, binding), the
    later taking precedence: the components' own, the SSD's system level, the extra
    parameter sets, then the ``--set`` values."""
    bindings: list[tuple[str | None, ParameterBindingDecl]] = []
    for name, decl in desc.components.items():
        if name in components:
            bindings += [(name, b) for b in decl.bindings]
    bindings += [(None, b) for b in desc.system_bindings]  # system level takes precedence
    bindings += [(None, b) for b in extra_bindings]
    cli_values = []
    for name, text in overrides:
        cli_values.append(ParameterValue(name, "text", text, None, f"--set {name}={text}"))
    if cli_values:
        bindings.append((None, ParameterBindingDecl("--set", cli_values)))
    return bindings
