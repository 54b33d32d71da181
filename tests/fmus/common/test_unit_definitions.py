"""UnitDefinitions of every built FMU against SI, and a unit on every physical variable.

The expected SI exponents are derived here, independently of the FMU code: a unit name
(FMI/Modelica syntax, e.g. ``N.m/A``, ``m/s2``, ``kg.m2``) is split into factors whose
SI definitions are written in :data:`ATOMS` from the SI brochure, not from the project's
unit table.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
from fmpy import read_model_description

from tests.support.fmu_harness import BUILT

pytestmark = pytest.mark.integration

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
#: Unit symbol -> (exponents of the SI base units and rad, factor to SI).
ATOMS: dict[str, tuple[dict[str, int], float]] = {
    "kg": ({"kg": 1}, 1.0),
    "g": ({"kg": 1}, 1e-3),
    "m": ({"m": 1}, 1.0),
    "mm": ({"m": 1}, 1e-3),
    "s": ({"s": 1}, 1.0),
    "ms": ({"s": 1}, 1e-3),
    "A": ({"A": 1}, 1.0),
    "K": ({"K": 1}, 1.0),
    "mol": ({"mol": 1}, 1.0),
    "cd": ({"cd": 1}, 1.0),
    "rad": ({"rad": 1}, 1.0),
    "deg": ({"rad": 1}, math.pi / 180.0),
    "rev": ({"rad": 1}, 2.0 * math.pi),
    "Hz": ({"s": -1}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),  # kg m s-2
    "J": ({"kg": 1, "m": 2, "s": -2}, 1.0),  # N m
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0),  # J/s
    "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, 1.0),  # W/A
    "Ohm": ({"kg": 1, "m": 2, "s": -3, "A": -2}, 1.0),  # V/A
    "H": ({"kg": 1, "m": 2, "s": -2, "A": -2}, 1.0),  # V s/A
    "C": ({"s": 1, "A": 1}, 1.0),
}
#: Real variables without a unit that are dimensionless by definition, with the reason.
DIMENSIONLESS: dict[tuple[str, str], str] = {
    ("BodyTilt", "k_rotation"): "shaft torque per joint torque, N.m/N.m",
    ("JointMotorRevolute", "k"): "joint angle per motor angle, rad/rad",
    **{(model, name): reason for model in ("JointMotorRevolute", "JointMotorPrismatic")
       for name, reason in (("friction_mu", "friction coefficient, N/N"),
                            ("stiction_ratio", "static over kinetic friction, N/N"),
                            ("counterbalance", "share of the load, N.m/N.m"))},
    ("JointMotorPrismatic", "screw_efficiency"): "power out over power in, W/W",
}
_FACTOR = re.compile(r"^([A-Za-z]+)(-?\d+)?$")


def si_of(unit: str) -> tuple[dict[str, int], float]:
    """SI exponents and factor of a unit name such as ``N.m.s/rad`` or ``1/s``."""
    exponents = dict.fromkeys(BASE, 0)
    factor = 1.0
    numerator, _, denominator = unit.partition("/")
    for part, sign in ((numerator, 1), (denominator, -1)):
        if not part or part == "1":
            continue
        for item in part.split("."):
            match = _FACTOR.match(item)
            assert match and match.group(1) in ATOMS, f"unknown unit factor {item!r} in {unit}"
            base, scale = ATOMS[match.group(1)]
            power = sign * int(match.group(2) or 1)
            for key, value in base.items():
                exponents[key] += power * value
            factor *= scale ** power
    return {k: v for k, v in exponents.items() if v}, factor


@pytest.mark.parametrize(("unit", "exponents", "factor"), [
    ("N.m", {"kg": 1, "m": 2, "s": -2}, 1.0),
    ("V", {"kg": 1, "m": 2, "s": -3, "A": -1}, 1.0),
    ("N.m/A", {"kg": 1, "m": 2, "s": -2, "A": -1}, 1.0),
    ("V.s/rad", {"kg": 1, "m": 2, "s": -2, "A": -1, "rad": -1}, 1.0),
    ("N.m.s/rad", {"kg": 1, "m": 2, "s": -1, "rad": -1}, 1.0),
    ("Ohm", {"kg": 1, "m": 2, "s": -3, "A": -2}, 1.0),
    ("kg.m2", {"kg": 1, "m": 2}, 1.0),
    ("m/s2", {"m": 1, "s": -2}, 1.0),
    ("rad/s3", {"rad": 1, "s": -3}, 1.0),
    ("1/s", {"s": -1}, 1.0),
    ("deg", {"rad": 1}, math.pi / 180.0),
    ("mm", {"m": 1}, 1e-3),
])
def test_the_independent_table_gives_known_answers(unit: str, exponents: dict,
                                                   factor: float) -> None:
    assert si_of(unit) == (exponents, factor)


@pytest.mark.parametrize("name", BUILT)
def test_unit_definitions_match_si(fmu_dir: Path, name: str) -> None:
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    assert md.unitDefinitions, f"{name} has no UnitDefinitions"
    for unit in md.unitDefinitions:
        exponents, factor = si_of(unit.name)
        base = unit.baseUnit
        assert base is not None, f"{name}: unit {unit.name} has no BaseUnit"
        declared = {k: getattr(base, k) for k in BASE if getattr(base, k)}
        assert declared == exponents, f"{name}: unit {unit.name}"
        assert base.factor == factor, f"{name}: unit {unit.name} factor"
        assert base.offset == 0.0, f"{name}: unit {unit.name} offset"


@pytest.mark.parametrize("name", BUILT)
def test_every_used_unit_is_defined(fmu_dir: Path, name: str) -> None:
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    defined = {unit.name for unit in md.unitDefinitions}
    for var in md.modelVariables:
        for unit in (var.unit, var.displayUnit):
            assert unit is None or unit in defined, f"{name}.{var.name}: unit {unit!r}"


@pytest.mark.parametrize("name", BUILT)
def test_every_physical_real_variable_has_a_unit(fmu_dir: Path, name: str) -> None:
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    missing = [var.name for var in md.modelVariables
               if var.type == "Real" and var.unit is None
               and var.causality in ("parameter", "calculatedParameter", "input", "output",
                                     "local")
               and (name, var.name) not in DIMENSIONLESS]
    assert not missing, f"{name}: Real variables without a unit: {missing}"


def test_dimensionless_list_names_real_variables(fmu_dir: Path) -> None:
    for (name, variable), reason in DIMENSIONLESS.items():
        md = read_model_description(str(fmu_dir / f"{name}.fmu"))
        var = {v.name: v for v in md.modelVariables}[variable]
        assert var.type == "Real" and var.unit is None and reason


def test_planner_units_per_axis(fmu_dir: Path) -> None:
    md = read_model_description(str(fmu_dir / "QuinticPlanner.fmu"))
    units = {v.name: v.unit for v in md.modelVariables}
    for axis, position in (("rotation", "rad"), ("stretch", "m"), ("lateral", "m"),
                           ("vertical", "m")):
        assert [units[f"{axis}.{s}"] for s in ("q", "qd", "qdd", "qddd")] == [
            position, f"{position}/s", f"{position}/s2", f"{position}/s3"]
    assert units["next_event_time"] == "s"
    # String tables cannot carry a unit attribute: the description states it.
    text = {v.name: v.description for v in md.modelVariables}
    assert "[s]" in text["via_times"] and "[rad]" in text["rotation.via"]
    assert all("[m]" in text[f"{a}.via"] for a in ("stretch", "lateral", "vertical"))
