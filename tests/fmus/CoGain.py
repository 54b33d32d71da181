"""Test FMU: y = k * u, direct feedthrough, no state."""

from arm2_fmi import Arm2Slave


class CoGain(Arm2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 1.0
        self.u = 0.0
        self.declare("k", "parameter")
        self.declare("u", "input")
        self.declare("y", "output", depends_on=("u",), getter=lambda: self.k * self.u)

    def do_step(self, current_time, step_size):
        return True
