"""Shared FMI plumbing for the arm2 FMUs (standard library and pythonfmu only).

Each model slave subclasses :class:`Arm2Slave` and declares its variables with
:meth:`Arm2Slave.declare`, giving unit, bounds and the output dependencies in one
place. :meth:`Arm2Slave.to_xml` then extends pythonfmu's model description with
what a standard-conforming importer needs and pythonfmu does not write:

* ``<UnitDefinitions>`` and a ``unit`` (plus ``min``/``max``) on physical variables;
* ``<ModelStructure>`` with the real output ``dependencies`` (pythonfmu omits them,
  which FMI 2.0 reads as direct feedthrough from every input) and
  ``<InitialUnknowns>`` for every output whose ``initial`` is ``calculated``.

Parameter checking also lives here: :meth:`Arm2Slave.exit_initialization_mode` calls
the model's :meth:`Arm2Slave.check_parameters`; a :class:`ParameterError` is logged
with the parameter's name (status fmi2Error) and re-raised; pythonfmu 0.7.0 turns every
Python exception into ``fmi2Fatal`` (it has no way to return fmi2Error from Python),
so initialization fails with fmi2Fatal and the instance must be freed.

This module is embedded in every FMU under the top-level name ``arm2_fmi``; it must
stay backwards compatible because one process imports it only once.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Any
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

# Base-unit exponents (kg, m, s, A, K, mol, cd, rad) of every unit the arm2 FMUs use.
UNITS: dict[str, dict[str, int]] = {
    "s": {"s": 1},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m/s3": {"m": 1, "s": -3},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "rad/s3": {"rad": 1, "s": -3},
    "deg": {"rad": 1},
    "1/s": {"s": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "A": {"A": 1},
    "Ohm": {"kg": 1, "m": 2, "s": -3, "A": -2},
    "H": {"kg": 1, "m": 2, "s": -2, "A": -2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m/A": {"kg": 1, "m": 2, "s": -2, "A": -1},
    "V.s/rad": {"kg": 1, "m": 2, "s": -2, "A": -1, "rad": -1},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "m/rad": {"m": 1, "rad": -1},
}
# Vendor annotation tool name under which an FMU lists its run-summary variables.
SUMMARY_TOOL = "org.arm2-cosim.summary"
SUMMARY_REDUCTIONS = ("final", "max", "min", "any")
# Units that are not their base units: factor (and offset) to SI.
UNIT_FACTORS: dict[str, float] = {"deg": math.pi / 180.0}

_CAUSALITY = {
    "parameter": Fmi2Causality.parameter,
    "input": Fmi2Causality.input,
    "output": Fmi2Causality.output,
    "local": Fmi2Causality.local,
}
_VARIABILITY = {
    "fixed": Fmi2Variability.fixed,
    "tunable": Fmi2Variability.tunable,
    "discrete": Fmi2Variability.discrete,
    "continuous": Fmi2Variability.continuous,
}


class ParameterError(ValueError):
    """An invalid parameter value; the message starts with the parameter's name."""


class Arm2Slave(Fmi2Slave):
    """pythonfmu slave with units, bounds, dependencies and parameter checks.

    Subclasses call :meth:`declare` for each variable in ``__init__`` and implement
    :meth:`check_parameters`, :meth:`initialize` and ``do_step``.
    """

    author = "arm2 co-simulation project"
    license = "MIT"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        # name -> (unit, min, max, dependencies or None)
        self._meta: dict[str, tuple[str | None, float | None, float | None,
                                    tuple[str, ...] | None]] = {}
        # name -> (reduction, label) of outputs listed for the master's run summary
        self._summary: dict[str, tuple[str, str]] = {}
        self.failed = False

    # -- declaration -----------------------------------------------------------------
    def declare(
        self,
        name: str,
        causality: str,
        *,
        kind: str = "Real",
        variability: str | None = None,
        unit: str | None = None,
        min: float | None = None,  # noqa: A002 - FMI attribute name
        max: float | None = None,  # noqa: A002 - FMI attribute name
        description: str = "",
        depends_on: Iterable[str] | None = None,
        getter: Callable[[], Any] | None = None,
        setter: Callable[[Any], None] | None = None,
        summary: str | None = None,
        summary_label: str = "",
    ) -> None:
        """Register one variable.

        Parameters
        ----------
        name : str
            FMI name; the Python attribute is ``name`` with dots replaced by ``_``.
        causality : {"parameter", "input", "output", "local"}
        kind : {"Real", "Integer", "Boolean", "String"}
        variability : str, optional
            Default: ``fixed`` for parameters, ``continuous`` for Real signals,
            ``discrete`` for Integer/String signals.
        unit : str, optional
            A key of :data:`UNITS`.
        min, max : float, optional
            Physical bounds written to the model description.
        depends_on : iterable of str, optional
            For outputs: the inputs it depends on directly (``()`` = states only).
        summary : {"final", "max", "min", "any"}, optional
            For outputs: list the variable in the model description's vendor
            annotation :data:`SUMMARY_TOOL`, so that a master can state it in a run
            summary (reduced over the run as named) without knowing the model.
        summary_label : str
            Short human label for that summary line (default: the name).
        """
        if unit is not None and unit not in UNITS:
            raise KeyError(f"unknown unit {unit!r} for {name}")
        attr = name.replace(".", "_")
        if variability is None:
            if causality == "parameter":
                variability = "fixed"
            elif kind == "Real":
                variability = "continuous"
            else:
                variability = "discrete"
        initial = None
        if causality == "output":
            initial = Fmi2Initial.calculated
        if getter is None:
            getter = lambda: getattr(self, attr)  # noqa: E731
        if setter is None and causality in ("parameter", "input"):
            setter = lambda value: setattr(self, attr, value)  # noqa: E731
        cls = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}[kind]
        var = cls(
            name,
            causality=_CAUSALITY[causality],
            variability=_VARIABILITY[variability],
            initial=initial,
            description=description or None,
            getter=getter,
            setter=setter,
        )
        self.register_variable(var, nested=False)
        deps = tuple(depends_on) if depends_on is not None else None
        self._meta[name] = (unit, min, max, deps)
        if summary is not None:
            if causality != "output" or summary not in SUMMARY_REDUCTIONS:
                raise ValueError(f"summary={summary!r} for {name}: outputs only, one of "
                                 f"{SUMMARY_REDUCTIONS}")
            self._summary[name] = (summary, summary_label or name)

    # -- FMI life cycle -----------------------------------------------------------------
    def check_parameters(self) -> None:
        """Raise :class:`ParameterError` naming the first invalid parameter."""

    def initialize(self) -> None:
        """Compute the initial state and outputs from the (checked) parameters."""

    def exit_initialization_mode(self) -> None:
        try:
            self.check_parameters()
            self.initialize()
        except ParameterError as err:
            self.failed = True
            self.log(f"invalid parameter: {err}", Fmi2Status.error)
            raise

    # -- helpers for subclasses ------------------------------------------------------
    def warn(self, message: str) -> None:
        """Log ``message`` with status fmi2Warning (category ``logStatusWarning``).

        A master that collects warnings (``orchestrate`` does) reports it with the
        instance name; the step itself still returns fmi2OK.
        """
        self.log(message, Fmi2Status.warning)

    @staticmethod
    def require_finite(name: str, value: float) -> float:
        """Return ``value`` as float or raise :class:`ParameterError` naming it."""
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ParameterError(f"{name} = {value!r} is not a number") from None
        if not math.isfinite(number):
            raise ParameterError(f"{name} = {value!r} must be finite")
        return number

    @classmethod
    def require_positive(cls, name: str, value: float) -> float:
        number = cls.require_finite(name, value)
        if number <= 0.0:
            raise ParameterError(f"{name} = {value!r} must be > 0")
        return number

    @classmethod
    def require_non_negative(cls, name: str, value: float) -> float:
        number = cls.require_finite(name, value)
        if number < 0.0:
            raise ParameterError(f"{name} = {value!r} must be >= 0")
        return number

    # -- model description ---------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        root = super().to_xml(model_options or {})
        # Reproducible builds: the builder stamps the GUID from the sources.
        for key in ("generationDateAndTime",):
            root.attrib.pop(key, None)

        used_units = sorted({meta[0] for meta in self._meta.values() if meta[0]})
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

        if self._summary:
            # FMI 2.0 order: ... LogCategories, DefaultExperiment, VendorAnnotations,
            # ModelVariables.
            annotations = Element("VendorAnnotations")
            tool = SubElement(annotations, "Tool", name=SUMMARY_TOOL)
            for name, (reduction, label) in self._summary.items():
                SubElement(tool, "Summary", variable=name, reduce=reduction, label=label)
            children = list(root)
            position = next(i for i, c in enumerate(children) if c.tag == "ModelVariables")
            root.insert(position, annotations)

        index_of = {var.name: vr + 1 for vr, var in self.vars.items()}
        model_vars = root.find("ModelVariables")
        assert model_vars is not None
        for element in model_vars:
            unit, low, high, _ = self._meta.get(element.attrib["name"], (None,) * 4)
            type_el = element[0]
            start = type_el.get("start")
            if start is not None and type_el.tag == "Real":
                # pythonfmu writes 16 digits; 17 round-trip every double exactly.
                type_el.set("start", repr(float(self.vars[int(element.get("valueReference"))]
                                             .getter())))
            if unit:
                type_el.set("unit", unit)
            if low is not None:
                type_el.set("min", f"{low:.16g}")
            if high is not None:
                type_el.set("max", f"{high:.16g}")

        structure = root.find("ModelStructure")
        assert structure is not None
        for child in list(structure):
            structure.remove(child)
        outputs = [v for v in self.vars.values() if v.causality == Fmi2Causality.output]
        if outputs:
            outputs_el = SubElement(structure, "Outputs")
            initial_el = Element("InitialUnknowns")
            for var in outputs:
                deps = self._meta[var.name][3]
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
        return root
