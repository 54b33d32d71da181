"""Units of connected variables and bound values: definitions, compatibility, conversion.

A unit is known by SI base-unit exponents plus ``factor`` and ``offset`` to SI
(FMI 2.0 ``<BaseUnit>``, SSP ``ssc:BaseUnit``): ``value_SI = factor * value + offset``.
Two units are compatible when their exponents are equal; a value then converts by
way of SI. A unit that an FMU names on a variable but does not define in its
``UnitDefinitions``, or defines there without a ``<BaseUnit>``, is known by name only
(``defined`` is false): it is compatible with itself and nothing else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import fmpy.model_description

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Unit:
    """A resolved unit: name, base-unit exponents, factor and offset to SI."""

    name: str
    exponents: tuple[tuple[str, int], ...]
    factor: float = 1.0
    offset: float = 0.0
    defined: bool = True

    def compatible(self, other: Unit) -> bool:
        if not (self.defined and other.defined):
            return self.name == other.name
        return self.exponents == other.exponents

    def conversion_to(self, other: Unit) -> tuple[float, float]:
        """(scale, shift) with ``value_other = scale * value_self + shift``."""
        if self.name == other.name or not (self.defined and other.defined):
            return 1.0, 0.0
        scale = self.factor / other.factor
        shift = (self.offset - other.offset) / other.factor
        return scale, shift

    @property
    def is_plain_number(self) -> bool:
        """Dimensionless with factor 1 and offset 0 (such as ``1``): the same as no unit."""
        return (self.defined and not self.exponents and self.factor == 1.0
                and self.offset == 0.0)

    def describe(self) -> str:
        if not self.defined:
            return "undefined"
        if not self.exponents:
            return "1"
        return ".".join(f"{k}^{v}" if v != 1 else k for k, v in self.exponents)


def definition_problem(factor: float, offset: float) -> str | None:
    """Why a base-unit ``factor``/``offset`` pair cannot define a unit, or None.

    A zero or non-finite factor makes every conversion divide by zero or give NaN; a
    non-finite offset makes every converted value infinite or NaN.
    """
    if not math.isfinite(factor) or factor == 0.0:
        return f"BaseUnit factor {factor!r} must be finite and non-zero"
    if not math.isfinite(offset):
        return f"BaseUnit offset {offset!r} must be finite"
    return None


def from_fmpy(unit: fmpy.model_description.Unit) -> Unit:
    """A :class:`Unit` from an FMU's ``UnitDefinitions`` entry (not checked: see
    :func:`definition_problem`).

    Without a ``<BaseUnit>`` the FMU gives the unit no meaning in SI: it is known by
    name only, never taken for the plain number ``1``.
    """
    base = unit.baseUnit
    if base is None:
        return Unit(unit.name, (), defined=False)
    exps = tuple((k, int(getattr(base, k))) for k in BASE_UNITS if int(getattr(base, k) or 0))
    return Unit(unit.name, exps, float(base.factor), float(base.offset))
