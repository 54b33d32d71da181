"""EmptySlave: the cheapest possible pythonfmu co-simulation slave (benchmark floor).

One Real output ``y`` that never changes; ``do_step`` does nothing and returns True.
It subclasses ``pythonfmu.Fmi2Slave`` directly (no arm2 plumbing), so its call costs
are pythonfmu's own C export layer plus the Python call into the slave.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Real
from pythonfmu.enums import Fmi2Initial


class EmptySlave(Fmi2Slave):
    """No inputs, no states, one constant output."""

    author = "arm2 co-simulation project (benchmarks)"
    description = "Empty slave: the floor for pythonfmu call costs"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        # initial="exact" (start from the attribute) keeps validate_fmu clean without
        # an <InitialUnknowns> override.
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    initial=Fmi2Initial.exact))

    def do_step(self, current_time, step_size):
        return True
