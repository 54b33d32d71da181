"""Test FMU: y(t) = slope * t at every communication point; optional events."""

from conforming_slave import ConformingSlave


class CoRamp(ConformingSlave):
    """Ramp source with a ``next_event_time`` output for the master tests."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.slope = 1.0
        self.event_every = 0.0  # s; 0 = no events
        self.t = 0.0
        self.declare("slope", "parameter")
        self.declare("event_every", "parameter", unit="s")
        self.declare("y", "output", unit="s", depends_on=(), getter=lambda: self.slope * self.t)
        self.declare("next_event_time", "output", unit="s", variability="discrete",
                     depends_on=(), getter=self._next_event)

    def _next_event(self):
        if self.event_every <= 0:
            return -1.0
        n = int(self.t / self.event_every + 1e-9) + 1
        return n * self.event_every

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.t = start_time

    def do_step(self, current_time, step_size):
        self.t = current_time + step_size
        return True
