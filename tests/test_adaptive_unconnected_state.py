"""The ``--tolerance`` estimate sees a component's state even when its connected
outputs are exact.

On arm2 the body's connected outputs (the gravity loads and their derivatives) depend
only on the joint pose it is given, which the drives follow exactly whatever the step;
its roll and inclinometer state (``phi``, ``phi_dot``, ``tilt``) is connected to
nothing. When only the connected outputs of a component with some connected output were
compared, two half steps agreed with one step there to 1e-5 relative while the body's
tilt differed by 0.446 deg (step 10.0 -> 11.5 s of ``--tolerance 1e-5``), so every
tolerance accepted the largest step and ended 3-4e-2 deg off the reference.

The fake below is that structure reduced to its closed form: ramp ``r.y = t`` ->
integrator ``i`` (``x' = u``, explicit Euler with ``u`` held; a feedthrough output
``echo = u``) -> gain ``f`` (``y = u``). Gauss-Seidel: ``i`` holds ``u = t + H`` over the
step, so one step adds ``tH + H²`` to ``x``, two halves ``tH + 3H²/4``; the difference
``H²/4`` is also the exact local error of the two halves (exact increment ``tH + H²/2``).
``r.y``, ``i.echo`` and ``f.y`` are exact in both runs.
"""

from __future__ import annotations

import math
from typing import Any

import pytest

from orchestrator.master import to_seconds
from tests.fakes import FakeSlave, connect
from tests.test_adaptive import SFeedthrough, SRamp, Stateful, accepted, adaptive_run


class SEchoIntegrator(Stateful, FakeSlave):
    """``x' = u`` (explicit Euler, ``u`` held), ``x`` connected to nothing; ``echo = u``
    (direct feedthrough)."""

    def __init__(self, name: str, **kwargs: Any) -> None:
        super().__init__(name, ("u",), ("x", "echo"), feedthrough={"echo": ["u"]}, **kwargs)

    def advance(self, t: float, h: float) -> None:
        self.out["x"] += h * self.inputs["u"]

    def compute(self) -> None:
        self.out["echo"] = self.inputs["u"]


def echo_chain() -> tuple[list[FakeSlave], list[Any]]:
    return ([SRamp("r"), SEchoIntegrator("i"), SFeedthrough("f")],
            [connect("r.y", "i.u"), connect("i.echo", "f.u")])


def test_unconnected_state_output_of_a_connected_component_is_compared() -> None:
    tol, h = 1e-3, 0.02
    policy, _, go = adaptive_run(*echo_chain(), tolerance=tol, initial=h, stop=0.5)
    go()
    assert policy._names == [("r", "y"), ("i", "x"), ("i", "echo"), ("f", "y")]
    first = policy.history[0]
    x_big, d = h * h, h * h / 4  # one step: 0·h + h²; two halves: 3h²/4
    # Without i.x in the estimate it was 0 to rounding (r.y, i.echo, f.y are exact).
    # measured relative difference 2e-16; the other three signals differ by an ulp at most
    assert first.error == pytest.approx(d / (tol * (1 + x_big)) / math.sqrt(4), rel=1e-9)


def test_state_error_bounds_the_step_on_that_chain() -> None:
    """x(t) = t²/2 exactly. ``u`` does not depend on ``x``, so the kept result's error
    is the sum of the local errors H²/4 of the accepted steps, and each of them passed
    H²/4 <= 2·TOL·(1 + |x|) (the RMS over four signals, three exact; |x| <= 1/2)."""
    tol, stop = 1e-4, 1.0
    policy, log, go = adaptive_run(*echo_chain(), tolerance=tol, initial=0.01,
                                   maximum=0.2, stop=stop)
    go()
    sizes = [to_seconds(a.size) for a in accepted(policy)]
    # H <= sqrt(12·TOL) = 0.0346 s (measured largest 0.0305 s, 38 steps); with i.x left
    # out of the estimate every step grew to the 0.2-s limit (8 steps).
    assert max(sizes) <= math.sqrt(12 * tol)
    error = log.column("i.x")[-1] - stop * stop / 2
    # measured 6.69e-3 = the sum, to a relative 1e-15 (rounding of the ramp's clock)
    assert error == pytest.approx(sum(size * size / 4 for size in sizes), rel=1e-9)
