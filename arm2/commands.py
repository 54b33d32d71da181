"""arm2's subcommands of ``orchestrate`` (entry points of ``orchestrator.commands``).

``orchestrate report [PATH] [--out FILE]`` writes the paper-reproduction report;
``orchestrate study {motion-time,robustness,all}`` runs the studies. This module stays
light (argparse only): ``orchestrate`` reads it at every start to list the subcommands,
and imports :mod:`arm2.report` or the studies only when they run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from orchestrator.plugins import Command


def _report_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", type=Path, nargs="?", default=Path("ssp/arm2.ssp"),
                        help="the arm2 SSP (default: ssp/arm2.ssp, built when stale)")
    parser.add_argument("--out", type=Path, default=Path("docs/paper-reproduction.md"),
                        help="the markdown report; figures go to figures/ beside it "
                             "(default: docs/paper-reproduction.md)")


def _report(args: argparse.Namespace) -> int:
    from orchestrator.artifacts import ensure_built

    from .report import write_report

    ensure_built(args.path)
    print(f"report: {write_report(args.path, args.out)}")
    return 0


REPORT = Command(
    help="write arm2's paper-reproduction report",
    description="Run arm2 in the variants the seed paper discusses and write the report "
    "with its figures (every number of ours computed from the runs, the paper's quoted "
    "beside it).",
    add_arguments=_report_arguments, run=_report)


def _study_arguments(parser: argparse.ArgumentParser) -> None:
    from .studies.cli import add_arguments

    add_arguments(parser)


def _study(args: argparse.Namespace) -> int:
    from .studies.cli import run

    return run(args)


STUDY = Command(
    help="run arm2's studies on the sweep engine (docs/studies/)",
    description="Shortest feasible motion time per Table-1 segment (cubic vs quintic) and "
    "the robustness of Table 2 to the unknown body (Monte Carlo); design: "
    "arm2/studies/README.md.",
    add_arguments=_study_arguments, run=_study)
