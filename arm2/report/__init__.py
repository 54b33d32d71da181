"""``orchestrate report``: the paper-reproduction report of arm 2.

:func:`write_report` runs the arm2 co-simulation in the variants the seed paper
discusses, plots the results into ``figures/`` next to the report and writes a
markdown report that puts every number next to the paper's. Every number of ours
in the report is computed here from the simulation results (or, for the formulas
they are checked against, from the parameter values the run used); the paper's
numbers are quoted in :data:`PAPER` and always labelled as the paper's.

Runs (all through :func:`orchestrator.run.run_ssp`):

* ``quintic`` / ``cubic``: the SSP as it is (Table 1 + the ``physical`` set), with
  ``planner.order`` 5 and 3, to 5 s past the last via time so the body settles;
* ``sequential quintic`` / ``cubic``: the same motions one joint after the other
  (rotation, stretch, lateral, vertical, each in its own segment of the Table-1
  duration) to attribute the tilt to the rotation and the stretch separately,
  which Table 1 moves together but Table 2 lists apart (skipped with ``quick``);
* ``open loop``: the ``paper`` parameter set ``paper_openloop.ssv`` (voltage mode,
  24 V, eq. (15)-(19) as printed) with ``body.g = 0``, so that the drives see only
  the paper's constant ``Q`` and not the body's pose-dependent gravity load, which
  eq. (19) does not contain.
"""

from .runs import FIGURES, PAPER, SECTIONS, sequential_overrides
from .sections import write_report

__all__ = ["write_report", "sequential_overrides", "FIGURES", "SECTIONS", "PAPER"]
