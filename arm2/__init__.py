"""arm2: arm 2 of the live-line working robot on the generic ``orchestrate`` master.

Everything that knows arm2 lives here, beside the generic :mod:`orchestrator`:

* :mod:`arm2.build`: the product ``ssp/arm2.ssp`` (which sources, which FMUs, where
  the archive goes), registered as the entry point ``arm2`` of
  ``orchestrator.products``;
* :mod:`arm2.commands`: the ``orchestrate report`` and ``orchestrate study``
  subcommands (entry points ``report`` and ``study`` of ``orchestrator.commands``);
* :mod:`arm2.report`: the paper-reproduction report ``docs/paper-reproduction.md``;
* :mod:`arm2.studies`: the two studies on the sweep engine (``docs/studies/``).

See ``arm2/readme.md`` for how another system plugs in the same way.
"""
