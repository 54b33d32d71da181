"""Test FMU: declares run-summary values, logs warnings, can turn NaN or refuse its
parameters, all at exactly known times.

Outputs at time t (s = ``slope``): ``ramp = s·t`` [m] (summary max, "peak ramp"),
``dip = -s·t`` [m] (summary min, "lowest dip"), ``over = ramp > limit`` (Boolean,
summary any, "over limit"), ``elapsed = t`` [s] (summary final, "elapsed"), ``hidden =
10·s·t`` [m] (a local: never a result column, summary max, "peak hidden") and ``bad``
[m]: 0, or NaN from ``nan_at`` on (when ``nan_at`` >= 0; ``+inf`` with ``inf`` true).

A warning is logged in each step that crosses a multiple of ``warn_every`` (> 0), with
the multiple in the message. ``limit`` < 0 is refused in initialization (logged as
"invalid parameter: limit ..."), as the project's FMUs refuse invalid parameters.
"""

from conforming_slave import ConformingSlave, ParameterError


class CoSummary(ConformingSlave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.slope = 1.0
        self.limit = 1.0e9
        self.warn_every = 0.0
        self.nan_at = -1.0
        self.inf = False
        self.t = 0.0
        self.declare("slope", "parameter", unit="m/s")
        self.declare("limit", "parameter", unit="m")
        self.declare("warn_every", "parameter", unit="s")
        self.declare("nan_at", "parameter", unit="s")
        self.declare("inf", "parameter", kind="Boolean")
        self.declare("ramp", "output", unit="m", depends_on=(),
                     getter=lambda: self.slope * self.t, summary="max",
                     summary_label="peak ramp")
        self.declare("dip", "output", unit="m", depends_on=(),
                     getter=lambda: -self.slope * self.t, summary="min",
                     summary_label="lowest dip")
        self.declare("over", "output", kind="Boolean", depends_on=(),
                     getter=lambda: self.slope * self.t > self.limit, summary="any",
                     summary_label="over limit")
        self.declare("elapsed", "output", unit="s", depends_on=(), getter=lambda: self.t,
                     summary="final", summary_label="elapsed")
        self.declare("bad", "output", unit="m", depends_on=(), getter=self._bad)
        self.declare("hidden", "local", unit="m", getter=lambda: 10.0 * self.slope * self.t)
        # A local cannot carry summary= in the base class (outputs only): list it here.
        self._summary["hidden"] = ("max", "peak hidden")

    def _bad(self):
        if 0.0 <= self.nan_at <= self.t + 1e-12:
            return float("inf") if self.inf else float("nan")
        return 0.0

    def check_parameters(self):
        if self.limit < 0:
            raise ParameterError(f"limit = {self.limit!r} must be >= 0")

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.t = start_time

    def do_step(self, current_time, step_size):
        end = current_time + step_size
        if self.warn_every > 0:
            before = int(current_time / self.warn_every + 1e-9)
            after = int(end / self.warn_every + 1e-9)
            if after > before:
                self.warn(f"crossed {after * self.warn_every:g} s")
        self.t = end
        return True
