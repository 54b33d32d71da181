"""Units of connected variables: compatibility and affine conversion.

A unit is known by SI base-unit exponents plus ``factor`` and ``offset`` to SI
(FMI 2.0 ``<BaseUnit>``, SSP ``ssc:BaseUnit``): ``value_SI = factor * value + offset``.
Two units are compatible when their exponents are equal; a value then converts by
way of SI.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Unit:
    """A resolved unit: name, base-unit exponents, factor and offset to SI."""

    name: str
    exponents: tuple[tuple[str, int], ...]
    factor: float = 1.0
    offset: float = 0.0

    def compatible(self, other: Unit) -> bool:
        return self.exponents == other.exponents

    def conversion_to(self, other: Unit) -> tuple[float, float]:
        """(scale, shift) with ``value_other = scale * value_self + shift``."""
        scale = self.factor / other.factor
        shift = (self.offset - other.offset) / other.factor
        return scale, shift

    def describe(self) -> str:
        if not self.exponents:
            return "1"
        return ".".join(f"{k}^{v}" if v != 1 else k for k, v in self.exponents)


def from_fmpy(unit: object) -> Unit:
    """A :class:`Unit` from an ``fmpy.model_description.Unit``."""
    base = getattr(unit, "baseUnit", None)
    if base is None:
        return Unit(unit.name, ())  # type: ignore[attr-defined]
    exps = tuple((k, int(getattr(base, k))) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                 if int(getattr(base, k) or 0))
    return Unit(unit.name, exps, float(base.factor), float(base.offset))  # type: ignore[attr-defined]
