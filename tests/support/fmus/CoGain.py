"""Test FMU: y = k * u, direct feedthrough, no state; u and y in s (k is a plain
number), so the tests can feed it the ramp's time in any time unit."""

from conforming_slave import ConformingSlave


class CoGain(ConformingSlave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 1.0
        self.u = 0.0
        self.declare("k", "parameter")
        self.declare("u", "input", unit="s")
        self.declare("y", "output", unit="s", depends_on=("u",),
                     getter=lambda: self.k * self.u)

    def do_step(self, current_time, step_size):
        return True
