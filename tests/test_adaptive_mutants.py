"""Error control (orchestrator.adaptive): exact answers for what the mutation sample
found untested — the estimate recorded for an unestimated one-tick step and the
bounds of the step limits. Fakes and helpers of tests/test_adaptive.py."""

from __future__ import annotations

import pytest

from orchestrator.adaptive import StepLimits, step_limits
from orchestrator.errors import UsageError
from tests.test_adaptive import Injected, adaptive_run, loop


def test_a_one_tick_step_is_recorded_with_a_zero_estimate() -> None:
    class Above(Injected):
        VALUE = 1.12  # rejects the 2-tick step; the 1-tick retry is not estimated

    policy, log, go = adaptive_run(*loop(-1.0), tolerance=1e-3, initial=2e-9,
                                   minimum=1e-9, stop=3e-9, policy_class=Above)
    go()
    first, second = policy.history[:2]
    assert (first.size, first.error, first.outcome) == (2, 1.12, "rejected")
    assert (second.start, second.size, second.outcome) == (0, 1, "accepted")
    assert second.error == 0.0 and isinstance(second.error, float)


@pytest.mark.parametrize("initial", [1e-3, 0.5])
def test_an_initial_step_on_either_limit_is_within_them(initial: float) -> None:
    assert step_limits(initial, 0.0, 5.0, min_step=1e-3, max_step=0.5,
                       initial_given=True) == StepLimits(initial, 1e-3, 0.5)


@pytest.mark.parametrize("initial", [0.999e-3, 0.5000001])
def test_an_initial_step_just_outside_the_limits_is_refused(initial: float) -> None:
    with pytest.raises(UsageError, match=r"must lie within the step limits \[0\.001, 0\.5\] s"):
        step_limits(initial, 0.0, 5.0, min_step=1e-3, max_step=0.5, initial_given=True)

