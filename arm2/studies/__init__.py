"""arm2's studies on the sweep engine (:func:`orchestrator.sweep`); design in README.md.

* :mod:`arm2.studies.motion_time`: the shortest feasible duration of each Table-1
  segment, cubic vs quintic;
* :mod:`arm2.studies.robustness`: Monte Carlo of Table 2's tilt ranges over the body
  parameters the paper does not give.

``python -m arm2.studies {motion-time,robustness,all}`` writes ``docs/studies/``.
"""
