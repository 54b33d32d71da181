"""A pythonfmu slave base that writes a standard-conforming FMU (standard library and
pythonfmu only): declared variables, units, dependencies, FMU state.

Each model slave subclasses :class:`ConformingSlave` and declares its variables with
:meth:`ConformingSlave.declare`, giving unit, bounds and the output dependencies in one
place. :meth:`ConformingSlave.to_xml` then extends pythonfmu's model description with
what a standard-conforming importer needs and pythonfmu does not write:

* ``<UnitDefinitions>`` and a ``unit`` (plus ``min``/``max``) on physical variables;
* ``<ModelStructure>`` with the real output ``dependencies`` (pythonfmu omits them,
  which FMI 2.0 reads as direct feedthrough from every input) and
  ``<InitialUnknowns>`` for every output whose ``initial`` is ``calculated``.

FMU state (``fmi2GetFMUstate``/``fmi2SetFMUstate``/``fmi2SerializeFMUstate``) is real:
a state is a deep copy of every instance attribute of the slave except pythonfmu's and
this module's plumbing (:data:`NOT_STATE`, plus a subclass's :attr:`ConformingSlave.not_state`),
i.e. parameters, inputs, the model objects and their internal states, the time and the
failure flag. Restoring replaces those attributes by a fresh copy of the snapshot, so a
state can be restored any number of times. Serialized states are a tagged, checksummed
pickle (:func:`state_to_bytes`); a foreign, corrupt or other model's blob is refused
with a message instead of being mis-restored (pythonfmu reports the refusal as
fmi2Fatal, the only error status it can return). Not state, and never restored: the
log queue (pythonfmu's C++ side holds that list itself and forwards what is appended
to it; messages already delivered must not come back) and the variable table (its
getters and setters are bound to the live instance). Like any pickle, a serialized
state is trusted data: the tag and checksum catch mistakes, not malice.

Two reference-count defects of pythonfmu 0.7.0 that crash the importing process are
compensated here (see ``_PINS``): it releases the slave module's namespace once per
instantiation, and releases a failed instance's objects twice after an exception.

Parameter checking also lives here: :meth:`ConformingSlave.exit_initialization_mode` calls
the model's :meth:`ConformingSlave.check_parameters`; a :class:`ParameterError` is logged
with the parameter's name (status fmi2Error) and re-raised; pythonfmu 0.7.0 turns every
Python exception into ``fmi2Fatal`` (it has no way to return fmi2Error from Python),
so initialization fails with fmi2Fatal and the instance must be freed.

This module is embedded in every FMU under the top-level name ``conforming_slave``, with
its two companions ``conforming_description`` (the units, vendor annotations and the
writers of the model description's additions) and ``conforming_slave_state`` (the
snapshot and its serialized form); they must stay backwards compatible because one
process imports them only once.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import math
import sys
import weakref
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, ClassVar
from xml.etree.ElementTree import Element, parse

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

# Inside an FMU the modules are top-level; imported from the repository they are
# modules of the fmus.common package.
try:
    import conforming_description as _description
    import conforming_slave_state as _state
except ImportError:
    from . import conforming_description as _description
    from . import conforming_slave_state as _state

SUMMARY_REDUCTIONS, UNITS = _description.SUMMARY_REDUCTIONS, _description.UNITS
add_unit_definitions = _description.add_unit_definitions
add_vendor_annotations = _description.add_vendor_annotations
complete_variables = _description.complete_variables
write_model_structure = _description.write_model_structure
_SLAVE, FmuState, FmuStateError = _state._SLAVE, _state.FmuState, _state.FmuStateError
state_from_bytes, state_to_bytes = _state.state_from_bytes, _state.state_to_bytes

#: Instance attributes that are plumbing, identity or interface, never model state:
#: pythonfmu's variable table (its getters/setters are bound to the live instance),
#: its log queue (messages already handed to the importer must not come back on a
#: restore), the instance's name, resource folder and visibility given by the
#: importer, the description metadata, and this module's declarations.
NOT_STATE = frozenset({
    "vars", "log_queue", "instance_name", "resources", "visible", "guid", "author",
    "license", "version", "copyright", "modelName", "description", "default_experiment",
    "_meta", "_summary", "_limits", "_allowed", "_state_identity", "_real_getters",
    "_real_setters", "_real_reads", "_real_writes",
    "_entered_initialization",
})

#: Lists of value references whose getters (setters) an instance keeps looked up, per
#: direction: a host reads and writes the same few lists every step; one that asks for
#: ever other lists gets the rest looked up per call.
ACCESS_PLANS = 32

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


# -- pythonfmu 0.7.0 reference-count workarounds -------------------------------------
# Its C++ side releases references it does not own, so objects the interpreter still
# uses are freed and a later garbage collection crashes the importing process:
# * every fmi2Instantiate executes the slave script once more in the module's
#   namespace and then releases that namespace dict once too often (it is borrowed
#   from PyModule_GetDict); a script defining few functions (e.g. a subclass that only
#   sets class attributes) crashed the process within its first three instances;
# * an exception escaping into pythonfmu (reported as fmi2Fatal) releases the
#   instance, its class and its log list, which fmi2FreeInstance releases again.
# Every over-release is matched here by one reference kept forever in _PINS (objects
# that live for the whole process anyway, or a failed instance that is leaked).
_PINS: list[Any] = []


def _pin_module_namespace(cls: type) -> None:
    """Keep one reference to the namespace of the module whose code defines ``cls``.

    Called each time a subclass statement runs: the slave script's code runs once per
    fmi2Instantiate (and once at import), so this matches every over-release.
    """
    module = sys.modules.get(cls.__module__)
    if module is not None:
        _PINS.append(vars(module))


# Live slave instances: a state function that pythonfmu calls on the class cannot tell
# which instance it serves, so on failure all instances of that class are kept.
_LIVE: weakref.WeakSet[Any] = weakref.WeakSet()
# Life-cycle methods whose exceptions reach pythonfmu (wrapped in every subclass).
_GUARDED = ("setup_experiment", "enter_initialization_mode", "exit_initialization_mode",
            "do_step", "terminate")


def _pin_before_fatal(slave: Any) -> None:
    """Keep the objects pythonfmu releases twice when an exception reaches it.

    One reference each compensates the extra release, one more keeps the pin itself
    valid: the failed instance is leaked instead of freed twice.
    """
    for obj in (slave, type(slave), slave.__dict__.get("log_queue")):
        if obj is not None:
            _PINS.extend((obj, obj))


def _pin_class_before_fatal(cls: type) -> None:
    """:func:`_pin_before_fatal` for every live instance of ``cls``."""
    for slave in list(_LIVE):
        if type(slave) is cls:
            _pin_before_fatal(slave)


def _guarded(method: Callable[..., Any]) -> Callable[..., Any]:
    """Wrap a method called by pythonfmu so that an escaping exception pins the slave."""
    if getattr(method, "_arm2_guarded", False):
        return method

    @functools.wraps(method)
    def call(self: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        except BaseException:
            _pin_before_fatal(self)
            raise

    call._arm2_guarded = True  # type: ignore[attr-defined]
    return call


def _entering(method: Callable[..., Any]) -> Callable[..., Any]:
    """Wrap a subclass's ``enter_initialization_mode`` so that the FMU leaves the state
    "instantiated" whatever the override does (it need not call the base method)."""
    if getattr(method, "_arm2_entering", False):
        return method

    @functools.wraps(method)
    def enter(self: Any, *args: Any, **kwargs: Any) -> Any:
        self._entered_initialization = True
        return method(self, *args, **kwargs)

    enter._arm2_entering = True  # type: ignore[attr-defined]
    return enter


def _checked_step(do_step: Callable[..., bool]) -> Callable[..., bool]:
    """Refuse a communication step that FMI 2.0 does not allow (a step size that is not
    positive and finite, a non-finite time): log an error and fail the step before the
    model sees it, so the state is left as it was."""
    if getattr(do_step, "_arm2_checked", False):
        return do_step

    @functools.wraps(do_step)
    def step(self: Any, current_time: float, step_size: float) -> bool:
        if not (math.isfinite(step_size) and step_size > 0.0 and math.isfinite(current_time)):
            self.log(f"fmi2DoStep(currentCommunicationPoint = {current_time!r}, "
                     f"communicationStepSize = {step_size!r}): the step size must be > 0 "
                     "and both finite; the step is refused", Fmi2Status.error)
            return False
        return do_step(self, current_time, step_size)

    step._arm2_checked = True  # type: ignore[attr-defined]
    return step


class ParameterError(ValueError):
    """An invalid parameter value; the message starts with the parameter's name."""


class FmiOrderError(RuntimeError):
    """An FMI call in a state of the FMU in which FMI 2.0 does not allow it."""


class ConformingSlave(Fmi2Slave):
    """pythonfmu slave with units, bounds, dependencies and parameter checks.

    Subclasses call :meth:`declare` for each variable in ``__init__`` and implement
    :meth:`check_parameters`, :meth:`initialize` and ``do_step``.
    """

    author = "arm2 co-simulation project"
    license = "MIT"
    #: Further instance attributes of a subclass that are not model state (caches,
    #: handles); everything else in ``__dict__`` is saved and restored.
    not_state: ClassVar[frozenset[str]] = frozenset()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        _pin_module_namespace(cls)
        if "do_step" in cls.__dict__:
            cls.do_step = _checked_step(cls.__dict__["do_step"])  # type: ignore[method-assign]
        if "enter_initialization_mode" in cls.__dict__:
            cls.enter_initialization_mode = _entering(  # type: ignore[method-assign]
                cls.__dict__["enter_initialization_mode"])
        for name in _GUARDED:
            if name in cls.__dict__:
                setattr(cls, name, _guarded(cls.__dict__[name]))

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        _LIVE.add(self)
        # name -> (unit, min, max, dependencies or None)
        self._meta: dict[str, tuple[str | None, float | None, float | None,
                                    tuple[str, ...] | None]] = {}
        # name -> (reduction, label) of outputs listed for the master's run summary
        self._summary: dict[str, tuple[str, str]] = {}
        # name -> {"min": bound, "max": bound} (a number or [-]PARAMETER) of outputs
        self._limits: dict[str, dict[str, str]] = {}
        # name -> the only values an Integer parameter may take
        self._allowed: dict[str, tuple[int, ...]] = {}
        # value reference -> getter / setter of each Real variable (get_real, set_real)
        self._real_getters: dict[int, Callable[[], Any]] = {}
        self._real_setters: dict[int, Callable[[Any], None]] = {}
        # tuple of value references -> their getters / setters, for the lists a host
        # reads or writes (at most ACCESS_PLANS of each)
        self._real_reads: dict[tuple[int, ...], tuple[Callable[[], Any], ...]] = {}
        self._real_writes: dict[tuple[int, ...], tuple[Callable[[Any], None], ...]] = {}
        self.failed = False
        # False until fmi2EnterInitializationMode: FMI 2.0 allows no fmi2Get before it
        # (state "instantiated"), and the values would be those of no computed state.
        self._entered_initialization = False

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
        limits: dict[str, str] | None = None,
        allowed: Iterable[int] | None = None,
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
        limits : dict, optional
            For outputs: ``{"min": "-U_max", "max": "U_max"}``, bounds that a parameter
            of this FMU (optionally negated) or a number sets, listed in the vendor
            annotation :data:`LIMITS_TOOL` (a master draws them in plots).
        allowed : iterable of int, optional
            For Integer parameters: the only values the FMU accepts, listed in the
            vendor annotation :data:`VALUES_TOOL` (a master refuses others before the
            run; the FMU still refuses them at initialization).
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
        # A plain attribute is read and written through C-level partials (no Python
        # frame per value: a host reads every variable of an FMU several times a step).
        if getter is None:
            getter = functools.partial(getattr, self, attr)
        if setter is None and causality in ("parameter", "input"):
            setter = functools.partial(setattr, self, attr)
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
        if kind == "Real":
            self._real_getters[var.value_reference] = getter
            if setter is not None:
                self._real_setters[var.value_reference] = setter
        deps = tuple(depends_on) if depends_on is not None else None
        self._meta[name] = (unit, min, max, deps)
        self._annotate(name, causality, kind, summary, summary_label, limits, allowed)

    def _annotate(self, name: str, causality: str, kind: str, summary: str | None,
                  summary_label: str, limits: dict[str, str] | None,
                  allowed: Iterable[int] | None) -> None:
        """Record the vendor annotations of :meth:`declare` (summary, limits, allowed
        values), refusing one on a variable it does not apply to."""
        if summary is not None:
            if causality != "output" or summary not in SUMMARY_REDUCTIONS:
                raise ValueError(f"summary={summary!r} for {name}: outputs only, one of "
                                 f"{SUMMARY_REDUCTIONS}")
            self._summary[name] = (summary, summary_label or name)
        if limits is not None:
            if causality != "output" or not limits or set(limits) - {"min", "max"}:
                raise ValueError(f"limits={limits!r} for {name}: outputs only, keys min "
                                 "and max")
            self._limits[name] = dict(limits)
        if allowed is not None:
            values = tuple(int(v) for v in allowed)
            if causality != "parameter" or kind != "Integer" or not values:
                raise ValueError(f"allowed={allowed!r} for {name}: Integer parameters "
                                 "only, at least one value")
            self._allowed[name] = values

    # -- values (pythonfmu's C wrapper calls these once per fmi2Get/Set<Type>) ----------
    def _refuse_get(self, call: str) -> None:
        """An fmi2Get before fmi2EnterInitializationMode: logged as an error naming the
        call and refused. pythonfmu 0.7.0 reports any exception of a Python callback as
        fmi2Fatal (FMI 2.0 would allow fmi2Error): the instance is pinned for that."""
        self.log(f"{call} before fmi2EnterInitializationMode: FMI 2.0 allows no value to "
                 "be read in the state 'instantiated' (a host's calling order is wrong); "
                 "refused", Fmi2Status.error)
        _pin_before_fatal(self)
        raise FmiOrderError(f"{self.instance_name}: {call} before initialization")

    def get_real(self, vrs: list[int]) -> list[float]:
        """Values of the Real variables ``vrs``: pythonfmu's lookup without its per-value
        type test (a 10-ms arm2 step makes 60 such calls), the getters of a list of
        references looked up once (a host reads the same lists every step: see
        :data:`ACCESS_PLANS`); a reference that is not a Real variable's gets pythonfmu's
        own error."""
        if not self._entered_initialization:
            self._refuse_get("fmi2GetReal")
        key = tuple(vrs)
        plan = self._real_reads.get(key)
        if plan is None:
            getters = self._real_getters
            if not all(vr in getters for vr in key):
                return super().get_real(vrs)
            plan = tuple(getters[vr] for vr in key)
            if len(self._real_reads) < ACCESS_PLANS:
                self._real_reads[key] = plan
        return [float(get()) for get in plan]

    def get_integer(self, vrs: list[int]) -> list[int]:
        if not self._entered_initialization:
            self._refuse_get("fmi2GetInteger")
        return super().get_integer(vrs)

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        if not self._entered_initialization:
            self._refuse_get("fmi2GetBoolean")
        return super().get_boolean(vrs)

    def get_string(self, vrs: list[int]) -> list[str]:
        if not self._entered_initialization:
            self._refuse_get("fmi2GetString")
        return super().get_string(vrs)

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        """Set the Real variables ``vrs`` (as :meth:`get_real`; a parameter or input
        only: pythonfmu declares no setter for the others, and refuses them)."""
        key = tuple(vrs)
        plan = self._real_writes.get(key)
        if plan is None:
            setters = self._real_setters
            if not all(vr in setters for vr in key):
                super().set_real(vrs, values)  # sets up to the refused one, then raises
                return
            plan = tuple(setters[vr] for vr in key)
            if len(self._real_writes) < ACCESS_PLANS:
                self._real_writes[key] = plan
        for set_value, value in zip(plan, values):
            set_value(value)

    # -- FMI life cycle -----------------------------------------------------------------
    def check_parameters(self) -> None:
        """Raise :class:`ParameterError` naming the first invalid parameter."""

    def initialize(self) -> None:
        """Compute the initial state and outputs from the (checked) parameters."""

    @_guarded
    def enter_initialization_mode(self) -> None:
        self._entered_initialization = True

    @_guarded
    def exit_initialization_mode(self) -> None:
        try:
            self.check_parameters()
            self.initialize()
        except ParameterError as err:
            self.failed = True
            self.log(f"invalid parameter: {err}", Fmi2Status.error)
            raise

    # -- FMU state (called by pythonfmu's fmi2Get/Set/(De)SerializeFMUstate) ----------
    def _state_names(self) -> list[str]:
        excluded = NOT_STATE | self.not_state
        return [name for name in self.__dict__ if name not in excluded]

    def state_identity(self) -> tuple[str, str, str]:
        """(model, GUID, interface digest) that a restored state must carry.

        The GUID is read from the FMU's ``modelDescription.xml`` beside the resources
        folder (it changes with the model's code); outside an FMU it is ``""``. The
        digest covers the variables' names, types and causalities.
        """
        identity = self.__dict__.get("_state_identity")
        if identity is None:
            guid = ""
            if self.resources:
                description = Path(self.resources).parent / "modelDescription.xml"
                try:
                    guid = parse(description).getroot().get("guid", "")
                except (OSError, SyntaxError):
                    guid = ""
            interface = hashlib.sha256(repr([
                (var.name, type(var).__name__, var.causality.name, var.variability.name)
                for var in self.vars.values()]).encode()).hexdigest()
            identity = (type(self).__name__, guid, interface)
            self._state_identity = identity
        return identity

    @_guarded
    def _get_fmu_state(self) -> FmuState:
        live = {name: self.__dict__[name] for name in self._state_names()}
        try:
            # One copy of the whole dict keeps objects shared between attributes shared.
            attributes = copy.deepcopy(live, {id(self): _SLAVE})
        except Exception:
            for name, value in live.items():
                try:
                    copy.deepcopy(value, {id(self): _SLAVE})
                except Exception as err:
                    raise FmuStateError(
                        f"FMU state of {type(self).__name__}: attribute {name!r} "
                        f"({type(value).__name__}) cannot be copied: {err}; list it in "
                        "not_state if it is no model state") from None
            raise
        return FmuState(self.state_identity(), attributes)

    @_guarded
    def _set_fmu_state(self, state: FmuState) -> None:
        if not isinstance(state, FmuState):
            raise FmuStateError(f"{self.instance_name}: not an arm2 FMU state: "
                                f"{type(state).__name__}")
        mine = self.state_identity()
        if state.identity != mine:
            raise FmuStateError(f"{self.instance_name}: FMU state of {state.identity[0]} "
                                f"(GUID {state.identity[1] or '-'}) cannot be restored into "
                                f"{mine[0]} (GUID {mine[1] or '-'}): other model or build")
        restored = copy.deepcopy(state.attributes, {id(_SLAVE): self})
        for name in self._state_names():
            if name not in restored:
                delattr(self, name)
        self.__dict__.update(restored)

    @classmethod
    def _fmu_state_to_bytes(cls, state: FmuState) -> bytes:
        try:
            return state_to_bytes(state)
        except BaseException:
            _pin_class_before_fatal(cls)
            raise

    @classmethod
    def _fmu_state_from_bytes(cls, state: bytes) -> FmuState:
        # pythonfmu calls this on the class (no instance): the model name is checked
        # here, the GUID and interface when the state is set.
        try:
            return state_from_bytes(state, cls.__name__)
        except BaseException:
            _pin_class_before_fatal(cls)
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
        # The state functions above save every internal variable: declare them.
        options: dict[str, Any] = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}
        options.update(model_options or {})
        # The description's start values are read through get_real & co. at build time,
        # not through an FMI call: the order rule of the FMI state machine is not theirs.
        entered, self._entered_initialization = self._entered_initialization, True
        try:
            root = super().to_xml(options)
        finally:
            self._entered_initialization = entered
        # Reproducible builds: the builder stamps the GUID from the sources.
        for key in ("generationDateAndTime",):
            root.attrib.pop(key, None)

        add_unit_definitions(root, self._meta)
        add_vendor_annotations(root, self._summary, self._limits, self._allowed)
        complete_variables(root, self._meta, self.vars)
        write_model_structure(root, self._meta, self.vars)
        return root
