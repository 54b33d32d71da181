"""Every built FMU refuses a communication step that FMI 2.0 does not allow.

A step size that is not positive and finite (or a non-finite time) is refused with an
error message before the model sees it: the outputs stay what they were. Before this
check all FMUs answered fmi2OK to ``fmi2DoStep(t, -1)`` and QuinticPlanner even moved
its outputs backwards.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException

from tests.support.fmu_harness import BUILT, open_slaves

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("name", BUILT)
@pytest.mark.parametrize(("time", "step"), [(0.005, -1e-3), (0.005, 0.0), (0.005, math.nan),
                                            (0.005, math.inf), (math.nan, 1e-3)])
def test_invalid_step_is_refused_and_changes_nothing(fmu_dir: Path, name: str, time: float,
                                                     step: float) -> None:
    with open_slaves(fmu_dir / f"{name}.fmu") as (slave,):
        slave.start()
        slave.run(0, 5)
        before = slave.read_outputs()
        with pytest.raises(FMICallException):
            slave.fmu.doStep(currentCommunicationPoint=time, communicationStepSize=step)
        after = slave.read_outputs()
        assert after == before or all(
            a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))
            for a, b in zip(after, before))
        assert any("the step is refused" in text for _, _, text in slave.messages)
