"""The stepping policies: how a master steps its components over one communication
step (Gauss–Seidel, Jacobi), which outputs a Jacobi step reads, and the registry the
run chooses from (the error-controlled policy wraps these: :mod:`.adaptive`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

from .system import System

if TYPE_CHECKING:  # pragma: no cover
    from .master import Master


class SteppingPolicy(Protocol):
    """Advances every component over one communication step.

    A policy may also choose its own step (:mod:`orchestrator.adaptive`): then it has
    ``uses_grid = False`` (the master's limit is the next event or the stop time, not
    the grid) and ``advance(master, now, limit) -> int``, which steps from tick ``now``
    to a tick in ``(now, limit]`` of its choice and returns it; ``statistics()`` then
    gives what :attr:`RunSummary.adaptive` records.
    """

    name: str

    def step(self, master: Master, t: float, h: float) -> None: ...


class GaussSeidel:
    """Sequential: each component in dependency order sees the newest outputs.

    For each component in ``system.order``: set its inputs, ``doStep(t, h)``, get its
    outputs, propagate them. A component later in the order therefore uses its
    producers' outputs at t + h; one earlier uses them at t (one-step delay on the
    feedback edges only).
    """

    name = "gauss-seidel"

    def step(self, master: Master, t: float, h: float) -> None:
        for name in master.system.order:
            slave = master.slaves[name]
            slave.set_values()
            slave.do_step(t, h)
            slave.get_values()
            master.exchange.propagate(name)
        master.settle()


class Jacobi:
    """Parallel semantics: every component steps from the outputs at t.

    All inputs are set from the outputs at t (already settled), every component
    steps, then all outputs are read and propagated: each connection delays by one
    communication step.
    """

    name = "jacobi"

    def step(self, master: Master, t: float, h: float) -> None:
        order = master.system.order
        for name in order:
            master.slaves[name].set_values()
        for name in order:
            master.slaves[name].do_step(t, h)
        # Outputs that settle reads again before any component uses them are read there
        # only (Master.step_reads): the same values, one FMI call fewer each.
        reads = master.step_reads
        for name in reads:
            master.slaves[name].get_values()
        for name in reads:
            master.exchange.propagate(name)
        master.settle()


def reread_by_settle(system: System) -> frozenset[str]:
    """Components whose outputs, read right after a Jacobi step, nobody uses before
    :meth:`Master.settle` reads them again.

    Settle sets each feedthrough component's inputs and reads its outputs, in
    ``system.settle_order``. A component's post-step values are used by the components
    that set their inputs before its first settle read: those earlier in the settle
    order, and itself. If none of them consumes it, reading it after the step is
    wasted (its outputs then depend on inputs not yet updated anyway).
    """
    consumers: dict[str, set[str]] = {}
    for conn in system.connections:
        consumers.setdefault(conn.source, set()).add(conn.target)
    reread: set[str] = set()
    settle = system.settle_order
    for index, name in enumerate(settle):
        if name in settle[:index]:
            continue  # only the first settle read counts
        if not consumers.get(name, set()) & set(settle[:index + 1]):
            reread.add(name)
    return frozenset(reread)


POLICIES: dict[str, type[GaussSeidel] | type[Jacobi]] = {
    GaussSeidel.name: GaussSeidel, Jacobi.name: Jacobi}
