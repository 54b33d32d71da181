"""The model description a :class:`conforming_slave.ConformingSlave` writes beyond
pythonfmu's: the units it may declare, the vendor annotations (summary variables,
output limits, allowed values) and the writers that add ``<UnitDefinitions>``, the
annotations, the exact start values, units and bounds, and ``<ModelStructure>`` with
the declared dependencies (standard library and pythonfmu only).

This module is embedded in every FMU beside ``conforming_slave`` under the top-level
name ``conforming_description``.
"""

from __future__ import annotations

import math
from typing import Any
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality

# Base-unit exponents (kg, m, s, A, K, mol, cd, rad) of every unit the arm2 FMUs use.
UNITS: dict[str, dict[str, int]] = {
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m/s3": {"m": 1, "s": -3},
    "m/s4": {"m": 1, "s": -4},
    "m/s5": {"m": 1, "s": -5},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "kg/s": {"kg": 1, "s": -1},
    "kg.m2/s": {"kg": 1, "m": 2, "s": -1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "rad/s3": {"rad": 1, "s": -3},
    "rad/s4": {"rad": 1, "s": -4},
    "rad/s5": {"rad": 1, "s": -5},
    "deg": {"rad": 1},
    "1/s": {"s": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "A": {"A": 1},
    "Ohm": {"kg": 1, "m": 2, "s": -3, "A": -2},
    "H": {"kg": 1, "m": 2, "s": -2, "A": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m/s": {"kg": 1, "m": 2, "s": -3},
    "N.m/s2": {"kg": 1, "m": 2, "s": -4},
    "N.m/A": {"kg": 1, "m": 2, "s": -2, "A": -1},
    "V.s/rad": {"kg": 1, "m": 2, "s": -2, "A": -1, "rad": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.s/m": {"kg": 1, "s": -1},
    "m/rad": {"m": 1, "rad": -1},
    "W": {"kg": 1, "m": 2, "s": -3},
    "J": {"kg": 1, "m": 2, "s": -2},
    "K": {"K": 1},
    "K/W": {"K": 1, "kg": -1, "m": -2, "s": 3},
    "1/K": {"K": -1},
}
# Vendor annotation tool name under which an FMU lists its run-summary variables.
SUMMARY_TOOL = "org.arm2-cosim.summary"
#: The one element inside that Tool; it holds one ``Summary`` element per variable.
SUMMARY_WRAPPER = "Summaries"
SUMMARY_REDUCTIONS = ("final", "max", "min", "any")
# Vendor annotation tool under which an FMU lists the bounds of its outputs that a
# parameter sets (a supply voltage bounding the applied voltage), for plots.
LIMITS_TOOL = "org.arm2-cosim.limits"
LIMITS_WRAPPER = "Limits"
# Vendor annotation tool under which an FMU lists the only values an Integer parameter
# may take (FMI 2.0 declares a range, not a set: order 3 or 5, not 4), so that a master
# refuses another before the run instead of the FMU at initialization.
VALUES_TOOL = "org.arm2-cosim.values"
VALUES_WRAPPER = "AllowedValues"
# Units that are not their base units: factor (and offset) to SI.
UNIT_FACTORS: dict[str, float] = {"deg": math.pi / 180.0}


def add_unit_definitions(root: Element, meta: dict[str, Any]) -> None:
    """``<UnitDefinitions>`` of the units used, after ``<CoSimulation>``."""
    used_units = sorted({meta[0] for meta in meta.values() if meta[0]})
    if used_units:
        unit_defs = Element("UnitDefinitions")
        for unit in used_units:
            unit_el = SubElement(unit_defs, "Unit", name=unit)
            base = {k: str(v) for k, v in UNITS[unit].items()}
            if unit in UNIT_FACTORS:
                base["factor"] = repr(UNIT_FACTORS[unit])
            SubElement(unit_el, "BaseUnit", base)
        children = list(root)
        position = next(i for i, c in enumerate(children) if c.tag == "CoSimulation")
        root.insert(position + 1, unit_defs)


def add_vendor_annotations(root: Element, summary: dict[str, tuple[str, str]],
                       limits_: dict[str, dict[str, str]],
                       allowed_: dict[str, tuple[int, ...]]) -> None:
    """The summary, limits and allowed-values annotations, before the variables."""
    if summary or limits_ or allowed_:
        # FMI 2.0 order: ... LogCategories, DefaultExperiment, VendorAnnotations,
        # ModelVariables. The schema allows at most one element inside a Tool, and
        # a Tool name must be unique in VendorAnnotations: one Tool per annotation,
        # one wrapper element, the entries inside it (its content is not constrained).
        annotations = Element("VendorAnnotations")
        if summary:
            tool = SubElement(annotations, "Tool", name=SUMMARY_TOOL)
            summaries = SubElement(tool, SUMMARY_WRAPPER)
            for name, (reduction, label) in summary.items():
                SubElement(summaries, "Summary", variable=name, reduce=reduction,
                           label=label)
        if limits_:
            tool = SubElement(annotations, "Tool", name=LIMITS_TOOL)
            limits = SubElement(tool, LIMITS_WRAPPER)
            for name, bounds in limits_.items():
                SubElement(limits, "Limit", variable=name, **bounds)
        if allowed_:
            tool = SubElement(annotations, "Tool", name=VALUES_TOOL)
            allowed = SubElement(tool, VALUES_WRAPPER)
            for name, values in allowed_.items():
                SubElement(allowed, "Variable", name=name,
                           values=" ".join(str(v) for v in values))
        children = list(root)
        position = next(i for i, c in enumerate(children) if c.tag == "ModelVariables")
        root.insert(position, annotations)


def complete_variables(root: Element, meta: dict[str, Any], variables: dict[int, Any]
                   ) -> None:
    """Exact Real start values, units and bounds on each ``<ScalarVariable>``."""
    model_vars = root.find("ModelVariables")
    assert model_vars is not None
    for element in model_vars:
        unit, low, high, _ = meta.get(element.attrib["name"], (None,) * 4)
        type_el = element[0]
        start = type_el.get("start")
        if start is not None and type_el.tag == "Real":
            # pythonfmu writes 16 digits; 17 round-trip every double exactly.
            type_el.set("start", repr(float(variables[int(element.get("valueReference"))]
                                         .getter())))
        if unit:
            type_el.set("unit", unit)
        if low is not None:
            type_el.set("min", f"{low:.16g}")
        if high is not None:
            type_el.set("max", f"{high:.16g}")


def write_model_structure(root: Element, meta: dict[str, Any], variables: dict[int, Any]
                      ) -> None:
    """``<Outputs>`` with their declared dependencies and ``<InitialUnknowns>``."""
    index_of = {var.name: vr + 1 for vr, var in variables.items()}
    structure = root.find("ModelStructure")
    assert structure is not None
    for child in list(structure):
        structure.remove(child)
    outputs = [v for v in variables.values() if v.causality == Fmi2Causality.output]
    if outputs:
        outputs_el = SubElement(structure, "Outputs")
        initial_el = Element("InitialUnknowns")
        for var in outputs:
            deps = meta[var.name][3]
            attrib = {"index": str(index_of[var.name])}
            if deps is not None:
                deps = tuple(sorted(deps, key=lambda d: index_of[d]))
                attrib["dependencies"] = " ".join(str(index_of[d]) for d in deps)
                attrib["dependenciesKind"] = " ".join("dependent" for _ in deps)
                if not deps:
                    del attrib["dependenciesKind"]
            SubElement(outputs_el, "Unknown", attrib)
            SubElement(initial_el, "Unknown", {"index": str(index_of[var.name])})
        structure.append(initial_el)
