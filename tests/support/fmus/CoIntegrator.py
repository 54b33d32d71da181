"""Test FMU: x(t+h) = x(t) + h * u (input held), output x has no feedthrough.

``fail_at`` > 0 makes doStep fail from that time on (to test error handling);
``steps`` counts doStep calls and ``last_h`` records the last step size.
"""

from conforming_slave import ConformingSlave, ParameterError


class CoIntegrator(ConformingSlave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.x0 = 0.0
        self.u = 0.0
        self.fail_at = 0.0
        self.x = 0.0
        self.steps = 0
        self.declare("x0", "parameter")
        self.declare("fail_at", "parameter", unit="s")
        self.declare("u", "input")
        self.declare("x", "output", depends_on=())
        self.declare("steps", "output", kind="Integer", depends_on=())

    def check_parameters(self):
        self.require_finite("x0", self.x0)
        if self.fail_at < 0:
            raise ParameterError(f"fail_at = {self.fail_at!r} must be >= 0")

    def initialize(self):
        self.x = self.x0

    def do_step(self, current_time, step_size):
        if self.fail_at > 0 and current_time + step_size > self.fail_at + 1e-12:
            self.log(f"integrator refuses to step past fail_at = {self.fail_at}")
            return False
        self.x += step_size * self.u
        self.steps += 1
        return True
