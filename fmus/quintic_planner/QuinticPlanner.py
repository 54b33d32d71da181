"""QuinticPlanner: FMI 2.0 co-simulation slave of the arm2 joint trajectory planner.

FMI plumbing only; the equations are in ``quintic_planner_model``.
"""

from __future__ import annotations

from typing import Any

from conforming_slave import ConformingSlave, ParameterError
from pythonfmu import DefaultExperiment
from quintic_planner_model import JERK_LIMITED, POLYNOMIAL, ViaPlan, cut_by_stop_time, parse_table

#: Axis name -> (position unit, default via values of Table 1 in SI, description).
AXES: dict[str, tuple[str, str, str]] = {
    "rotation": ("rad", "-1.5707963267948966 1.5707963267948966 "
                 "1.5707963267948966 1.5707963267948966", "rotation joint theta2"),
    "stretch": ("m", "0.3155 0.4655 0.4655 0.4655", "stretch joint d3"),
    "lateral": ("m", "0.0085 0.0085 0.1865 0.1865", "lateral joint d1"),
    "vertical": ("m", "-0.1585 -0.1585 -0.1585 -0.0010", "vertical (hand) joint d4"),
}
#: Default limits of the jerk-limited profile per axis (v_max, a_max, j_max) in the
#: axis unit per s, s², s³: arm2's physical drives (docs/parameters.md, derived by
#: ``arm2/limits.py``).
DEFAULT_LIMITS: dict[str, tuple[float, float, float]] = {
    "rotation": (3.2, 4.77, 39.7),
    "stretch": (0.0427, 3.8, 125.0),
    "lateral": (0.0432, 0.864, 8.64),
    "vertical": (0.0432, 4.59, 133.0),
}
LIMIT_NAMES = (("v_max", "speed", 1), ("a_max", "acceleration", 2), ("j_max", "jerk", 3))
#: Output suffix -> (time-derivative order, quantity).
DERIVATIVES: dict[str, tuple[int, str]] = {
    "q": (0, "position"),
    "qd": (1, "velocity"),
    "qdd": (2, "acceleration"),
    "qddd": (3, "jerk"),
}
_UNIT_SUFFIX = ("", "/s", "/s2", "/s3")
#: Higher derivatives, 2 per axis after the 4 of DERIVATIVES: suffix -> (order, quantity).
HIGHER: dict[str, tuple[int, str]] = {
    "qdddd": (4, "snap (4th derivative)"),
    "qddddd": (5, "crackle (5th derivative)"),
}


def _outputs(plan: ViaPlan, t: float) -> tuple[list[float], float]:
    """All outputs at time ``t`` [s]: (4 values per axis in AXES order, next event)."""
    event = plan.next_event(t)
    return plan.flat(t), plan.last_time if event is None else event


class QuinticPlanner(ConformingSlave):
    """Rest-to-rest quintic (or cubic) joint trajectories through a via-point table."""

    description = ("Joint trajectory planner of the arm2 live-line robot: rest-to-rest "
                   "quintic segments, eq. (24)/(28), cubic for comparison")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=15.0, step_size=1e-3)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.order = 5
        self.profile = POLYNOMIAL
        self.shortest = False
        self.via_times = "0 5 10 15"
        for axis, (_, default, _) in AXES.items():
            setattr(self, f"{axis}_via", default)
            for (name, _, _), value in zip(LIMIT_NAMES, DEFAULT_LIMITS[axis]):
                setattr(self, f"{axis}_{name}", value)
        self.t_start = 0.0
        # End of the run [s] from fmi2SetupExperiment; None when it is not defined.
        self.t_stop: float | None = None
        self.plan: ViaPlan | None = None
        # Outputs at the current communication time: 4 values per axis, in AXES order.
        self._values: list[float] = [0.0] * (4 * len(AXES))
        # The higher derivatives at the current communication time: 2 per axis.
        self._higher: list[float] = [0.0] * (2 * len(AXES))
        self._next_event = 0.0

        par = "parameter"
        self.declare("order", par, kind="Integer", min=3, max=5, allowed=(3, 5),
                     description="Polynomial order: 5 = quintic (eq. (24)/(28)), "
                                 "3 = cubic (comparison baseline)")
        self.declare("profile", par, kind="Integer", min=0, max=1,
                     description="0 = the polynomial of order (quintic or cubic); 1 = "
                                 "jerk-limited S-curve within the axes' v_max, a_max, "
                                 "j_max, all axes of a segment finishing together")
        self.declare("shortest", par, kind="Boolean",
                     description="profile 1: each moving segment as short as the limits "
                                 "allow (via_times then gives only the start time); "
                                 "false: as via_times says, which must be long enough")
        self.declare("via_times", par, kind="String",
                     description="Via times [s], strictly increasing, whitespace- or "
                                 "comma-separated (Table 1: 0 5 10 15)")
        for axis, (unit, _, text) in AXES.items():
            self.declare(f"{axis}.via", par, kind="String",
                         description=f"Via positions of the {text} [{unit}], one per "
                                     "via time (Table 1, SI)")
            for name, quantity, n in LIMIT_NAMES:
                self.declare(f"{axis}.{name}", par, unit=unit + _UNIT_SUFFIX[n], min=0.0,
                             description=f"profile 1: largest {quantity} of the {text}")

        out = "output"
        for a, (axis, (unit, _, text)) in enumerate(AXES.items()):
            for suffix, (n, quantity) in DERIVATIVES.items():
                index = 4 * a + n
                self.declare(f"{axis}.{suffix}", out, unit=unit + _UNIT_SUFFIX[n],
                             depends_on=(), getter=lambda i=index: self._output(i),
                             description=f"Planned {quantity} of the {text}")
        for a, (axis, (unit, _, text)) in enumerate(AXES.items()):
            for m, (suffix, (n, quantity)) in enumerate(HIGHER.items()):
                self.declare(f"{axis}.{suffix}", out, unit=f"{unit}/s{n}", depends_on=(),
                             getter=lambda i=2 * a + m: self._higher_output(i),
                             description=f"Planned {quantity} of the {text}; with it a "
                                         "model extrapolates the plan exactly within a "
                                         "segment")
        self.declare("next_event_time", out, unit="s", variability="discrete",
                     depends_on=(), getter=lambda: self._output(-1),
                     description="Next segment boundary strictly after the current "
                                 "communication time; if none, the last via time "
                                 "(a value <= the current time means no further event)")

    # -- outputs -----------------------------------------------------------------
    def _output(self, index: int) -> float:
        """Output ``index`` (``-1``: next_event_time) at the current time.

        Before initialization ends (no plan yet) the outputs are previewed at the
        start time from the current parameters, so a master may read them in
        initialization mode; with invalid parameters they read 0.
        """
        if self.plan is None:
            try:
                plan = self._build_plan()
            except ParameterError:
                return 0.0 if index >= 0 else self.t_start
            values, next_event = _outputs(plan, self.t_start)
            return next_event if index < 0 else values[index]
        return self._next_event if index < 0 else self._values[index]

    def _higher_output(self, index: int) -> float:
        """Higher derivative ``index`` (see :data:`HIGHER`) at the current time; before
        initialization ends previewed at the start time like :meth:`_output`."""
        if self.plan is None:
            try:
                plan = self._build_plan()
            except ParameterError:
                return 0.0
            return plan.flat_higher(self.t_start)[index]
        return self._higher[index]

    # -- life cycle -----------------------------------------------------------------
    def setup_experiment(self, start_time: float, stop_time: Any, tolerance: Any) -> None:
        self.t_start = float(start_time)
        self.t_stop = None if stop_time is None else float(stop_time)

    def _build_plan(self) -> ViaPlan:
        """The plan from the parameters; :class:`ParameterError` naming the culprit."""
        if isinstance(self.order, bool) or self.order not in (3, 5):
            raise ParameterError(f"order = {self.order!r} must be 3 (cubic) or 5 (quintic)")
        if isinstance(self.profile, bool) or self.profile not in (POLYNOMIAL, JERK_LIMITED):
            raise ParameterError(f"profile = {self.profile!r} must be 0 (polynomial) or 1 "
                                 "(jerk-limited)")
        try:
            times = parse_table(self.via_times, "via_times")
        except ValueError as err:
            raise ParameterError(str(err)) from None
        if len(times) < 2:
            raise ParameterError(
                f"via_times = {self.via_times!r} has {len(times)} point(s); "
                "at least 2 are needed")
        positions = []
        for axis in AXES:
            name = f"{axis}.via"
            try:
                values = parse_table(getattr(self, f"{axis}_via"), name)
            except ValueError as err:
                raise ParameterError(str(err)) from None
            if len(values) != len(times):
                raise ParameterError(f"{name} has {len(values)} value(s) but via_times "
                                     f"has {len(times)}")
            positions.append(values)
        try:
            if self.profile == JERK_LIMITED:
                limits = [tuple(float(getattr(self, f"{axis}_{name}"))
                                for name, _, _ in LIMIT_NAMES) for axis in AXES]
                return ViaPlan.jerk_limited(times, positions, limits, bool(self.shortest),
                                            names=list(AXES))
            return ViaPlan(times, tuple(positions), int(self.order))
        except ValueError as err:  # via_times not strictly increasing, a limit, a segment
            raise ParameterError(str(err)) from None

    def check_parameters(self) -> None:
        self._build_plan()

    def initialize(self) -> None:
        self.plan = self._build_plan()
        self._update(self.t_start)
        if self.t_stop is not None:
            cut = cut_by_stop_time(self.plan.times, self.t_stop)
            if cut is not None:
                self.warn(cut)

    def _update(self, t: float) -> None:
        """Evaluate every output at time ``t`` [s]."""
        assert self.plan is not None
        self._values, self._next_event = _outputs(self.plan, t)
        self._higher = self.plan.flat_higher(t)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.plan is None or self.failed:
            return False
        self._update(current_time + step_size)
        return True
