"""In-process checks of the FMUs' shared base (:mod:`fmus.common.conforming_slave`): the
pins before fmi2Fatal, guarded and checked methods, serialized states. Found by mutation
testing (the FMU-level tests load FMUs through fmpy, which mutation testing cannot map)."""

from __future__ import annotations

from typing import Any

import pytest
from pythonfmu.enums import Fmi2Status

from fmus.common import conforming_slave
from fmus.common.conforming_slave import ConformingSlave, FmuState, FmuStateError

# -- conforming_slave: pins before fmi2Fatal, guarded and checked methods

def _pinned_since(count: int) -> list[int]:
    return [id(obj) for obj in conforming_slave._PINS[count:]]


def test_a_fatal_pins_the_slave_its_class_and_its_log_queue_twice() -> None:
    class Holder:
        pass

    holder = Holder()
    holder.log_queue = []
    before = len(conforming_slave._PINS)
    conforming_slave._pin_before_fatal(holder)
    assert _pinned_since(before) == [id(holder)] * 2 + [id(Holder)] * 2 + [
        id(holder.log_queue)] * 2


def test_a_guarded_method_reused_by_a_subclass_pins_once() -> None:
    # The classes are made inside the test: their statements run the base class's
    # __init_subclass__, which wraps the life-cycle methods.
    class Failing(ConformingSlave):
        def setup_experiment(self, start_time: float, stop_time: float = None,
                             tolerance: float = None) -> None:
            raise RuntimeError("cannot start")

        def do_step(self, current_time: float, step_size: float) -> bool:
            return True

    class Inheriting(Failing):
        # The parent's (already guarded) method, listed again: not to be wrapped twice.
        setup_experiment = Failing.__dict__["setup_experiment"]

    assert Inheriting.__dict__["setup_experiment"] is Failing.__dict__["setup_experiment"]
    slave = Inheriting(instance_name="inheriting")
    before = len(conforming_slave._PINS)
    with pytest.raises(RuntimeError, match="cannot start"):
        slave.setup_experiment(0.0)
    assert _pinned_since(before) == [id(slave)] * 2 + [id(Inheriting)] * 2 + [
        id(slave.log_queue)] * 2


def test_a_subclass_do_step_refuses_a_step_size_that_is_not_positive() -> None:
    class Stepper(ConformingSlave):
        def __init__(self, **kwargs: Any) -> None:
            super().__init__(**kwargs)
            self.steps: list[tuple[float, float]] = []

        def do_step(self, current_time: float, step_size: float) -> bool:
            self.steps.append((current_time, step_size))
            return True

    slave = Stepper(instance_name="stepper")
    assert slave.do_step(0.0, 0.1) is True
    assert slave.do_step(0.1, 0.0) is False
    assert slave.steps == [(0.0, 0.1)]  # the refused step never reached the model
    (entry,) = slave.log_queue
    assert entry.status == Fmi2Status.error
    assert entry.msg == ("fmi2DoStep(currentCommunicationPoint = 0.1, communicationStepSize "
                         "= 0.0): the step size must be > 0 and both finite; the step is "
                         "refused")


# -- conforming_slave: serialized states

def test_foreign_bytes_are_rejected_as_not_a_state() -> None:
    with pytest.raises(FmuStateError) as raised:
        conforming_slave.state_from_bytes(b"abc")
    assert str(raised.value) == ("serialized FMU state rejected: 3 bytes that are not an "
                                 "arm2-cosim FMU state (foreign data)")


class _Writer(ConformingSlave):
    pass


class _Reader(ConformingSlave):
    pass


def test_a_class_reads_only_the_serialized_states_of_its_own_model() -> None:
    blob = conforming_slave.state_to_bytes(FmuState(("_Writer", "", "digest"), {"x": 1.5}))
    assert _Writer._fmu_state_from_bytes(blob).attributes == {"x": 1.5}
    with pytest.raises(FmuStateError) as raised:
        _Reader._fmu_state_from_bytes(blob)
    assert str(raised.value) == ("serialized FMU state rejected: it is a state of _Writer, "
                                 "not of _Reader")
