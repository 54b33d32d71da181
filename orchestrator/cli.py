"""The ``orchestrate`` command line.

    orchestrate PATH [options]        run an SSP system (same as ``orchestrate run``)
    orchestrate validate PATH         list every problem of a system, run nothing
    orchestrate build [--dest DIR]    build the FMUs (and the arm2 SSP) from source
    orchestrate report [PATH]         write docs/paper-reproduction.md with figures

Exit codes: 0 success; 1 a component failed during the run (rows computed so far
are kept in the CSV, the failure recorded in it); 2 invalid input or usage.
User errors print one line, never a traceback. ``argparse`` (standard library) is
enough here: subcommands, repeatable flags and generated help are all it needs.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .errors import OrchestratorError, SystemCheckError, UsageError

COMMANDS = ("run", "validate", "build", "report")


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def _assignment(text: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    if not sep or "." not in name or not name.split(".", 1)[1]:
        raise argparse.ArgumentTypeError(f"{text!r} is not INSTANCE.VARIABLE=VALUE")
    return name.strip(), value.strip()


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="orchestrate",
        description="Co-simulate SSP 1.0 systems of FMI 2.0 co-simulation FMUs.")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run an SSP system (default command)")
    run.add_argument("path", type=Path, help=".ssp archive, SSP folder or .ssd file")
    run.add_argument("-o", "--output", type=Path, default=Path("results.csv"),
                     help="result CSV (default: results.csv)")
    run.add_argument("--stop-time", type=_float, help="stop time [s] (default: the SSD's)")
    run.add_argument("--step-size", type=_float,
                     help="communication step [s] (default: SSD annotation, else 1e-3)")
    run.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"),
                     help="coupling algorithm (default: SSD annotation, else gauss-seidel)")
    run.add_argument("--set", dest="overrides", type=_assignment, action="append",
                     default=[], metavar="INSTANCE.VAR=VALUE",
                     help="set a parameter or start value (repeatable, applied last)")
    run.add_argument("--parameter-set", dest="parameter_sets", type=Path, action="append",
                     default=[], metavar="FILE.ssv",
                     help="apply a system-level .ssv (names INSTANCE.VAR; repeatable)")
    run.add_argument("--variables", help="comma-separated INSTANCE.VAR columns or patterns "
                     "such as 'body.*' (default: every output of every component)")
    run.add_argument("--event-time", dest="event_times", type=_float, action="append",
                     default=[], metavar="T", help="extra communication point [s] (repeatable)")
    run.add_argument("--plot", type=Path, metavar="FILE.png", help="also plot the results")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")

    validate = sub.add_parser("validate", help="check a system and list every problem")
    validate.add_argument("path", type=Path)
    validate.add_argument("--set", dest="overrides", type=_assignment, action="append",
                          default=[], metavar="INSTANCE.VAR=VALUE")
    validate.add_argument("--parameter-set", dest="parameter_sets", type=Path,
                          action="append", default=[], metavar="FILE.ssv")

    build = sub.add_parser("build", help="build the FMUs and the arm2 SSP from source")
    build.add_argument("--dest", type=Path, default=Path("build"),
                       help="folder for the FMUs (default: build)")

    report = sub.add_parser("report", help="write the paper-reproduction report")
    report.add_argument("path", type=Path, nargs="?", default=Path("ssp/arm2.ssp"))
    report.add_argument("--out", type=Path, default=Path("docs/paper-reproduction.md"))
    return parser


def _cmd_run(args: argparse.Namespace) -> int:
    from .observers import CsvWriter, ProgressBar, Recorder, RunRecordWriter, format_summary
    from .run import RunSettings, simulate

    variables = None
    if args.variables:
        variables = tuple(v.strip() for v in args.variables.split(",") if v.strip())
    settings = RunSettings(stop_time=args.stop_time, step_size=args.step_size,
                           algorithm=args.algorithm, overrides=tuple(args.overrides),
                           parameter_sets=tuple(args.parameter_sets), variables=variables,
                           event_times=tuple(args.event_times))
    from .artifacts import ensure_built

    if ensure_built(args.path) is not None and not args.quiet:
        print(f"built {args.path} from its sources")
    observers: list = [CsvWriter(args.output), RunRecordWriter.for_results(args.output)]
    recorder = Recorder() if args.plot else None
    if recorder is not None:
        observers.append(recorder)
    if not args.quiet:
        observers.append(ProgressBar())
    try:
        summary = simulate(args.path, settings, observers)
    finally:
        if recorder is not None and recorder.rows:
            from .plotting import plot_results

            plot_results(recorder, args.plot)
    if not args.quiet:
        print(format_summary(summary))
        print(f"results: {args.output}" + (f", plot: {args.plot}" if args.plot else ""))
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from .run import RunSettings, check

    settings = RunSettings(overrides=tuple(args.overrides),
                           parameter_sets=tuple(args.parameter_sets))
    try:
        system = check(args.path, settings)
    except SystemCheckError as err:
        for problem in err.problems:
            print(f"{args.path}: {problem}", file=sys.stderr)
        print(f"{args.path}: {len(err.problems)} problem(s)", file=sys.stderr)
        return err.exit_code
    print(f"{args.path}: valid: {len(system.components)} components, "
          f"{len(system.connections)} connections, {len(system.assignments)} parameter "
          f"values; order {' -> '.join(system.order)}")
    return 0


def _cmd_build(args: argparse.Namespace) -> int:
    from .artifacts import build_everything

    for line in build_everything(args.dest):
        print(line)
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from .artifacts import ensure_built
    from .report import write_report

    ensure_built(args.path)
    print(f"report: {write_report(args.path, args.out)}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] not in COMMANDS and not argv[0].startswith("-"):
        argv.insert(0, "run")
    args = _parser().parse_args(argv)
    handlers = {"run": _cmd_run, "validate": _cmd_validate, "build": _cmd_build,
                "report": _cmd_report}
    try:
        return handlers[args.command](args)
    except OrchestratorError as err:
        print(f"orchestrate: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("orchestrate: interrupted", file=sys.stderr)
        return 130
    except OSError as err:
        print(f"orchestrate: error: {err}", file=sys.stderr)
        return UsageError.exit_code


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
