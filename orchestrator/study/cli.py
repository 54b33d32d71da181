"""``orchestrate sweep``: the command-line form of :func:`orchestrator.study.sweep.sweep`.

Kept apart from :mod:`orchestrator.study.sweep` so that building the command line's parser
imports neither numpy nor dask (``orchestrate --help`` stays quick).

Exit codes: 0 every case completed with a verdict other than ``failed``; 1 the sweep
ran but at least one case failed or has the verdict ``failed`` (its row says why);
2 invalid input (nothing was run); 130/143/129 interrupted (finished cases kept).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import Interrupted
from ..interrupts import DEFAULT_STEP_TIMEOUT

FAILED_SHOWN = 5  # failed cases named on stderr; all are in the table


def add_sweep_parser(sub: argparse._SubParsersAction, number: Callable[[str], float],
                     assignment: Callable[[str], tuple[str, str]]) -> None:
    """The ``sweep`` subcommand (``number``/``assignment``: the command line's types)."""
    sweep = sub.add_parser(
        "sweep", help="run many cases of a system on dask (grid, case file, sample)",
        description="Run an SSP system over many cases on a dask.distributed cluster (a "
        "LocalCluster of processes by default) and write one table with each case's "
        "parameters, metrics, status and verdict. See docs/sweeps.md.")
    sweep.add_argument("path", type=Path, help=".ssp archive, SSP folder or .ssd file")
    sweep.add_argument("-o", "--output", type=Path, required=True, metavar="DIR",
                       help="folder of the table (cases.parquet, cases.csv), run records "
                            "and kept results")
    cases = sweep.add_argument_group("cases (combined as a product when several are given)")
    cases.add_argument("--grid", action="append", default=[],
                       metavar="INSTANCE.VAR=v1,v2,...|start:stop:count",
                       help="one axis (repeatable: full factorial). 'A,B=...' sets A and "
                            "B alike (linked); 'A=...; B=...' steps them together "
                            "(zipped); a name without a dot (T=1:4:7) is a value of the "
                            "case that --derive can use")
    cases.add_argument("--cases", type=Path, metavar="FILE.csv",
                       help="one case a row, header of INSTANCE.VAR names (and case "
                            "values without a dot; '#derive NAME=TEMPLATE' lines)")
    cases.add_argument("--derive", action="append", default=[],
                       metavar="INSTANCE.VAR=TEMPLATE",
                       help="a value computed from the case's: 'plan.times=0 {T}' "
                            "(+ - * / in braces; repeatable)")
    cases.add_argument("--sample", type=int, metavar="N",
                       help="draw N cases from the --dist distributions")
    cases.add_argument("--dist", action="append", default=[],
                       metavar="INSTANCE.VAR=KIND(ARGS)",
                       help="distribution of a sampled variable: uniform(a,b), normal(mu,"
                            "sigma), lognormal(mu,sigma), loguniform(a,b), "
                            "triangular(a,mode,b), choice(v1,...) (repeatable)")
    cases.add_argument("--lhs", action="store_true",
                       help="Latin hypercube sample instead of independent draws")
    cases.add_argument("--seed", type=int, help="seed of the sample (default 0)")
    # The default is orchestrator.study.cases.MAX_CASES (not imported: it needs numpy).
    cases.add_argument("--max-cases", type=int, metavar="N",
                       help="refuse a sweep of more than N cases (default 100000), "
                            "counted before any is built")
    metrics = sweep.add_argument_group("metrics (docs/metrics.md)")
    metrics.add_argument("--metric", dest="metrics", action="append", default=[],
                         metavar="NAME=EXPR", help="a summary value of each case (repeatable)")
    metrics.add_argument("--metrics", dest="metric_files", action="append", default=[],
                         type=_metric_file, metavar="FILE",
                         help="a file of NAME=EXPR lines; without --metric/--metrics a "
                              "product's archive computes its default set, 'none' "
                              "computes none")
    metrics.add_argument("--fail-if", dest="fail_if", action="append", default=[],
                         metavar="EXPR", help="fail a case's verdict when this condition "
                         "holds, e.g. 'clipped > 0' (metric names allowed; "
                         "repeatable)")
    run = sweep.add_argument_group("run options (common to every case)")
    run.add_argument("--set", dest="overrides", type=assignment, action="append",
                     default=[], metavar="INSTANCE.VAR=VALUE",
                     help="set a value in every case (a case's own values come after)")
    run.add_argument("--parameter-set", dest="parameter_sets", type=Path, action="append",
                     default=[], metavar="FILE.ssv", help="apply a system-level .ssv")
    run.add_argument("--stop-time", type=number, help="stop time [s] (default: the SSD's)")
    run.add_argument("--step-size", type=number, help="communication step [s]")
    run.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"))
    run.add_argument("--event-time", dest="event_times", type=number, action="append",
                     default=[], metavar="T", help="extra communication point [s]")
    run.add_argument("--strict", action="store_true",
                     help="any FMU warning fails the case's verdict")
    run.add_argument("--step-timeout", type=number, metavar="S",
                     help="fail a case when one of its FMI calls takes longer than S s "
                          "(default 600; 0: no limit)")
    run.add_argument("--variables", help="comma-separated columns or patterns to keep "
                     "with --keep-results (default: every output)")
    run.add_argument("--keep-results", action="store_true",
                     help="write each case's time series to DIR/results/<case_id>.parquet")
    where = sweep.add_argument_group("where the cases run")
    where.add_argument("--workers", type=int, metavar="N",
                       help="processes of the local cluster (default: the CPU count)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing dask cluster: tcp://HOST:PORT or a "
                            "scheduler file")
    sweep.add_argument("--dry-run", action="store_true",
                       help="check everything, print the cases as CSV (case, case_id, the "
                            "varied values) and run none; DIR is not written")
    sweep.add_argument("--resume", action="store_true",
                       help="skip the cases already in DIR's table (same case id)")
    report = sweep.add_mutually_exclusive_group()
    report.add_argument("--report", type=Path, metavar="FILE.html",
                        help="write the interactive HTML report there (default: "
                             "DIR/report.html; docs/reports.md)")
    report.add_argument("--no-report", dest="report", action="store_false",
                        help="write no HTML report")
    sweep.add_argument("-q", "--quiet", action="store_true",
                       help="no progress bar, no summary")


def _metric_file(text: str) -> Path | None:
    """``--metrics FILE``; None for ``--metrics none`` (no metric set at all)."""
    return None if text == "none" else Path(text)


def run_sweep(args: argparse.Namespace) -> int:
    """Run ``orchestrate sweep``; returns the exit code."""
    from .sweep import sweep

    counted: dict[str, Any] = {"run": 0}

    def finished(row: dict[str, Any]) -> None:
        counted["run"] += 1

    try:
        table = _sweep_counted(args, sweep, finished)
    except Interrupted as err:
        raise Interrupted(err.signum, err.time, _resume_hint(args, counted["run"])) from None
    if args.dry_run:
        sys.stdout.write(table.to_csv(index=False))
        print(f"sweep: {len(table)} cases, checked; none run (--dry-run), {args.output} not "
              "written", file=sys.stderr)
        return 0
    failed = table[(table["status"] != "completed") | (table["verdict"] == "failed")]
    return _report(args, table, failed, counted["run"])


def _resume_hint(args: argparse.Namespace, finished: int) -> str:
    """What an interrupted sweep kept and the command that continues it."""
    import shlex

    words = list(getattr(args, "argv", None) or ["sweep", str(args.path), "-o",
                                                 str(args.output)])
    if "--resume" not in words:
        words.append("--resume")
    return (f"{finished} case(s) finished in this run are kept in {args.output / 'cases.parquet'};"
            f" continue with: orchestrate {shlex.join(words)}")


def _sweep_counted(args: argparse.Namespace, sweep: Callable[..., Any],
                   finished: Callable[[dict[str, Any]], None]) -> Any:
    return sweep(args.path, args.cases, grid=args.grid, sample=args.sample,
                  distributions=args.dist, lhs=args.lhs, seed=args.seed,
                  metrics=args.metrics,
                  metric_files=[f for f in args.metric_files if f is not None],
                  default_metrics=None not in args.metric_files,
                  parameters=list(args.overrides), parameter_sets=args.parameter_sets,
                  stop_time=args.stop_time, step_size=args.step_size,
                  algorithm=args.algorithm, event_times=args.event_times,
                  strict=args.strict,
                  step_timeout=(DEFAULT_STEP_TIMEOUT if args.step_timeout is None
                                else args.step_timeout),
                  workers=args.workers, scheduler=args.scheduler, output_dir=args.output,
                  resume=args.resume, keep_results=args.keep_results,
                  variables=args.variables, progress=False if args.quiet else None,
                  on_case=finished, dry_run=args.dry_run, derive=args.derive,
                  fail_if=args.fail_if, report=_report_path(args),
                  **({} if args.max_cases is None else {"max_cases": args.max_cases}))


def _report_path(args: argparse.Namespace) -> Path | bool:
    """``--report FILE``, ``--no-report`` (False) or, by default, DIR/report.html."""
    chosen = getattr(args, "report", None)
    if chosen is None:
        return True  # sweep() puts it in the output folder
    if chosen is not False:
        from ..reports import check_report_path

        check_report_path(chosen)  # named as the command line names it
    return chosen


def _print_metric_set(table: Any) -> None:
    """Which metrics the table holds and where they come from (one line)."""
    from .metrics import MetricSet

    found = table.attrs.get("metric_set")
    if isinstance(found, dict):
        print(MetricSet.from_dict(found).text(int(found.get("count", 0))))


def _report(args: argparse.Namespace, table: Any, failed: Any, ran: int) -> int:
    """The summary lines of a finished sweep (``ran`` cases run now) and its exit code."""
    if not args.quiet:
        done = table["status"] == "completed"
        completed = int(done.sum())
        warned = int((table["verdict"] == "warnings").sum())
        judged = int((done & (table["verdict"] == "failed")).sum())
        verdicts = f", {judged} with the verdict failed" if judged else ""
        print(f"sweep: {len(table)} cases ({ran} run, {len(table) - ran} already in the "
              f"table): {completed} completed ({warned} with warnings{verdicts}), "
              f"{len(table) - completed} failed")
        print(f"table: {args.output / 'cases.parquet'}, {args.output / 'cases.csv'}")
        report = _report_path(args)
        if report is not False:
            from ..reports import REPORT_NAME

            print(f"report: {args.output / REPORT_NAME if report is True else report}")
        _print_metric_set(table)
    for row in failed.head(FAILED_SHOWN).to_dict("records"):
        why = row["error"] or row["verdict_reasons"]
        print(f"orchestrate: case {row['case']} ({row['case_id']}): {row['status']}, "
              f"verdict {row['verdict']}: {why}", file=sys.stderr)
    if len(failed) > FAILED_SHOWN:
        print(f"orchestrate: ... {len(failed) - FAILED_SHOWN} more failed cases in the table",
              file=sys.stderr)
    return 1 if len(failed) else 0
