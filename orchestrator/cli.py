"""The ``orchestrate`` command line.

    orchestrate PATH [options]        run an SSP system (same as ``orchestrate run``)
    orchestrate validate PATH         list every problem of a system, run nothing
    orchestrate export PATH -o F.fmu  the whole system as one FMI 2.0 co-simulation FMU
    orchestrate build [--dest DIR]    build every registered product (FMUs, archive)
    orchestrate NAME ...              a subcommand that an installed package registers
                                      (:mod:`orchestrator.plugins`), e.g. ``report``
    orchestrate compare RESULT REF    check a result CSV against a reference CSV
    orchestrate sweep PATH -o DIR     run many cases on dask (docs/sweeps.md)

Exit codes: 0 success; 1 the run failed (a component failed or an output became
non-finite; rows computed so far are kept in the CSV, the failure recorded in the run
record) or, with ``--strict``, an FMU warned; 2 invalid input or usage, including an
FMU that rejects its parameters while initializing; 130, 143, 129 (128 + the signal) a
run interrupted by SIGINT, SIGTERM or SIGHUP (rows kept, record ``interrupted``; see
:mod:`orchestrator.interrupts`).
User errors print one line, never a traceback. ``argparse`` (standard library) is
enough here: subcommands, repeatable flags and generated help are all it needs.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from .errors import (
    InitializationError,
    Interrupted,
    OrchestratorError,
    SystemCheckError,
    UsageError,
)
from .interrupts import DEFAULT_STEP_TIMEOUT, step_timeout_argument
from .scratch import reap_at_start

if TYPE_CHECKING:
    from .settings import RunSettings

# built in; plugins add more
COMMANDS = ("run", "validate", "info", "export", "build", "compare", "sweep", "cache")


def _float(text: str) -> float:
    from .settings import finite_number  # on demand: it brings numpy

    try:
        return finite_number(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"{text!r} {error}") from None


def _assignment(text: str) -> tuple[str, str]:
    from .settings import split_assignment

    try:
        return split_assignment(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error and a ``--help`` hint instead of the usage block."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} "
                     f"(see '{self.prog} --help')\n")


def version_text() -> str:
    """``orchestrate --version``: this package's version and those a run record states
    (fmpy, pythonfmu, Python), read from the installed metadata without importing."""
    import platform
    from importlib.metadata import PackageNotFoundError, packages_distributions, version

    def of(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "not installed"

    # the distribution that installed this package, whatever it is named
    ours = (packages_distributions().get(__package__ or "orchestrator") or ["?"])[0]
    return (f"orchestrate {of(ours)} (fmpy {of('fmpy')}, pythonfmu "
            f"{of('pythonfmu')}, Python {platform.python_version()})")


class _Version(argparse.Action):
    """``--version``: the text is worked out only when asked for."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS,
                 default: str = argparse.SUPPRESS, help: str | None = None) -> None:
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        print(version_text())  # on stdout, as argparse's own version action
        parser.exit(0)


class _WholeOptions(argparse.HelpFormatter):
    """Help text wrapped without breaking an option such as ``--min-step`` at its hyphen."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        import textwrap

        return textwrap.fill(" ".join(text.split()), width, initial_indent=indent,
                             subsequent_indent=indent, break_on_hyphens=False)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="orchestrate", formatter_class=_WholeOptions,
        description="Co-simulate SSP 1.0 systems of FMI 2.0 co-simulation FMUs.")
    parser.add_argument("--version", action=_Version,
                        help="show the versions of orchestrate, fmpy, pythonfmu and Python")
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
    run.add_argument("--tolerance", type=_float, metavar="TOL",
                     help="error-controlled variable step with rollback: TOL relative (and "
                          "times each input's nominal, absolute); --step-size is then the "
                          "first step (see docs/orchestrator.md)")
    run.add_argument("--min-step", type=_float, metavar="S",
                     help="with --tolerance: smallest step [s]; an estimate above TOL there "
                          "fails the run (default: initial step / 1000)")
    run.add_argument("--max-step", type=_float, metavar="S",
                     help="with --tolerance: largest step [s] (default: (stop - start) / 10)")
    run.add_argument("--set", dest="overrides", type=_assignment, action="append",
                     default=[], metavar="INSTANCE.VAR=VALUE",
                     help="set a parameter or start value (repeatable, applied last)")
    run.add_argument("--parameter-set", dest="parameter_sets", type=Path, action="append",
                     default=[], metavar="FILE.ssv",
                     help="apply a system-level .ssv (names INSTANCE.VAR; repeatable)")
    run.add_argument("--variables", help="comma-separated INSTANCE.VAR columns or patterns "
                     "such as 'integrator.*' (default: every output of every component)")
    run.add_argument("--event-time", dest="event_times", type=_float, action="append",
                     default=[], metavar="T", help="extra communication point [s] (repeatable)")
    run.add_argument("--plot", type=Path, metavar="FILE.png",
                     help="also plot the results, a page per component: FILE.COMPONENT.png "
                          "beside FILE.png (any format matplotlib writes), or one "
                          "multi-page FILE.pdf")
    run.add_argument("--report", type=Path, metavar="FILE.html",
                     help="also write an interactive HTML report of the run: every column "
                          "by component and unit, events and warnings marked, the run "
                          "record's summary (self-contained; docs/reports.md)")
    run.add_argument("--strict", action="store_true",
                     help="any FMU warning fails the run's verdict (exit 1, rows kept)")
    run.add_argument("--fail-if", dest="fail_if", action="append", default=[],
                     metavar="EXPR", help="fail the run's verdict (exit 1, rows kept) when "
                     "this condition holds, e.g. 'max(abs(drive.U)) >= 24[V]' "
                     "(docs/metrics.md; repeatable)")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no summary")
    run.add_argument("--allow-outside-sources", action="store_true",
                     help="accept SSD sources (FMUs, .ssv) outside the archive or SSP folder")
    run.add_argument("--step-timeout", type=_float, metavar="S",
                     help="fail the run (exit 1, component named) when one FMI call takes "
                          f"longer than S seconds (default {DEFAULT_STEP_TIMEOUT:g}; 0: no "
                          "limit)")
    run.add_argument("--isolate", action="store_true",
                     help="run the FMUs in a child process: an FMU that crashes the process "
                          "fails the run (exit 1, component named) instead of killing it")

    validate = sub.add_parser("validate", help="check a system and list every problem")
    validate.add_argument("path", type=Path)
    validate.add_argument("--set", dest="overrides", type=_assignment, action="append",
                          default=[], metavar="INSTANCE.VAR=VALUE")
    validate.add_argument("--parameter-set", dest="parameter_sets", type=Path,
                          action="append", default=[], metavar="FILE.ssv")
    validate.add_argument("--no-initialize", dest="initialize", action="store_false",
                          help="static checks only: do not instantiate and initialize "
                               "the FMUs")
    validate.add_argument("--allow-outside-sources", action="store_true",
                          help="accept SSD sources outside the archive or SSP folder")

    info = sub.add_parser(
        "info", help="list every component and variable of a system (values, units, "
        "ranges, origins)", description="List every component of a system and every "
        "variable, one INSTANCE.VAR a line: causality, type, the value a run starts from, "
        "unit, range, where the value comes from (file and line, --set, a connection, "
        "the FMU) and description.")
    info.add_argument("path", type=Path, help=".ssp archive, SSP folder or .ssd file")
    info.add_argument("patterns", nargs="*", metavar="PATTERN",
                      help="only these INSTANCE.VARs (shell patterns: 'motor.*', "
                           "'*.k')")
    info.add_argument("--causality", action="append", default=[],
                      choices=("parameter", "calculatedParameter", "input", "output",
                               "local", "independent"),
                      help="only variables of this causality (repeatable)")
    info.add_argument("--set", dest="overrides", type=_assignment, action="append",
                      default=[], metavar="INSTANCE.VAR=VALUE",
                      help="show the values as a run with these --set values starts")
    info.add_argument("--parameter-set", dest="parameter_sets", type=Path, action="append",
                      default=[], metavar="FILE.ssv")
    info.add_argument("--json", action="store_true", help="one JSON document instead")

    _add_export_parser(sub)

    cache = sub.add_parser(
        "cache", help="show or clear the per-user cache of FMU descriptions",
        description="Show where the cache of parsed FMU descriptions lives and how much it "
        "holds, or empty it (--clear). $ORCHESTRATE_CACHE_DIR names another folder; "
        "ORCHESTRATE_CACHE_DIR=off switches the cache off.")
    cache.add_argument("--clear", action="store_true", help="remove every entry")

    build = sub.add_parser("build", help="build the registered products from source: "
                           "their FMUs into --dest, their archives in place")
    build.add_argument("products", nargs="*", metavar="PRODUCT",
                       help="products to build (default: every registered one)")
    build.add_argument("--dest", type=Path, default=Path("build"),
                       help="folder for the FMUs (default: build)")
    _add_compare_parser(sub)
    from .study.cli import add_sweep_parser

    add_sweep_parser(sub, _float, _assignment)
    _add_plugin_parsers(sub)
    # `orchestrate PATH` is a run: its options belong on the first page a user reads.
    options = [action.option_strings[-1] for action in run._actions
               if action.option_strings and action.dest != "help"]
    parser.epilog = ("'orchestrate PATH ...' runs PATH (the command 'run' is the default). "
                     f"Run options: {', '.join(options)}; see 'orchestrate run --help'.")
    return parser


def _add_plugin_parsers(sub: argparse._SubParsersAction) -> None:
    """One subcommand per ``orchestrator.commands`` entry point; one that cannot be
    loaded, or whose ``add_arguments`` raises, is still listed and fails with its
    PluginError when used. Its arguments are declared on a parser of its own first, so
    that a failure halfway leaves no half-built subcommand behind."""
    from .errors import PluginError
    from .plugins import COMMANDS_GROUP, Command, entry_point_names, load

    for name in entry_point_names(COMMANDS_GROUP):
        if name in sub.choices:
            print(f"orchestrate: warning: entry point '{name}' of group {COMMANDS_GROUP} "
                  "is ignored: a built-in command has that name", file=sys.stderr)
            continue
        try:
            command = load(COMMANDS_GROUP, name, Command)
            arguments = argparse.ArgumentParser(add_help=False)
            try:
                command.add_arguments(arguments)
            except Exception as err:  # third-party code: reported when used, not raised
                raise PluginError(f"command '{name}' of group {COMMANDS_GROUP}: its "
                                  f"add_arguments failed: {type(err).__name__}: "
                                  f"{' '.join(str(err).split())}") from None
        except PluginError as err:
            # No option prefix: every word after the name, "--help" and "--x" too, is
            # taken, so that using the command always reports why it is broken.
            broken = sub.add_parser(name, help=f"(cannot be loaded: {err})", add_help=False,
                                    prefix_chars="\x00")
            broken.add_argument("rest", nargs=argparse.REMAINDER)
            broken.set_defaults(plugin_run=lambda _args, err=err: _raise(err))
            continue
        parser = sub.add_parser(name, help=command.help, parents=[arguments],
                                description=command.description or command.help)
        parser.set_defaults(plugin_run=command.run, plugin_name=name)


def _raise(err: Exception) -> NoReturn:
    raise err


def _cmd_plugin(args: argparse.Namespace) -> int:
    """A subcommand registered by a plugin (:func:`_add_plugin_parsers`). An exception
    that is no :mod:`orchestrator.errors` one, or a result that is no exit code, is the
    plugin's defect: a one-line PluginError naming the command."""
    from .errors import PluginError

    name = getattr(args, "plugin_name", args.command)
    try:
        code = args.plugin_run(args)
    except (OrchestratorError, OSError, KeyboardInterrupt):
        raise
    except Exception as err:
        raise PluginError(f"command '{name}' failed: {type(err).__name__}: "
                          f"{' '.join(str(err).split())}") from None
    if code is None:
        return 0
    if isinstance(code, bool) or not isinstance(code, int) or not 0 <= code <= 255:
        raise PluginError(f"command '{name}' returned {code!r}, not an exit code (0-255)")
    return code


def _cmd_run(args: argparse.Namespace) -> int:
    from .observers import RunRecordWriter
    from .result_files import OutputLock, check_outputs, input_files
    from .settings import RunSettings

    variables = None
    if args.variables:
        variables = tuple(v.strip() for v in args.variables.split(",") if v.strip())
    settings = RunSettings(stop_time=args.stop_time, step_size=args.step_size,
                           algorithm=args.algorithm, overrides=tuple(args.overrides),
                           parameter_sets=tuple(args.parameter_sets), variables=variables,
                           event_times=tuple(args.event_times), strict=args.strict,
                           fail_if=tuple(args.fail_if),
                           tolerance=args.tolerance, min_step=args.min_step,
                           max_step=args.max_step,
                           allow_outside_sources=args.allow_outside_sources)
    if not Path(args.output).name:  # ".", "/", "": no file name to put a record beside
        check_outputs([("-o", args.output)], [])  # says it is a folder
    record_path = RunRecordWriter.for_results(args.output).path
    outputs = [("-o", args.output), ("run record", record_path)]
    if args.plot is not None:
        outputs.append(("--plot", args.plot))
    if args.report is not None:
        from .reports import check_report_path

        outputs.append(("--report", check_report_path(args.report)))
    check_outputs(outputs, input_files(args.path, args.parameter_sets))
    args.step_timeout = step_timeout_argument(args.step_timeout)
    from .interrupts import guarded

    # SIGINT/SIGTERM/SIGHUP end the run between FMI calls (exit 128 + signal).
    with guarded(args.step_timeout), OutputLock(args.output):
        return _run_locked(args, settings)


def _run_locked(args: argparse.Namespace, settings: RunSettings) -> int:
    """The run itself, with ``-o`` locked and checked against the inputs."""
    from .artifacts import ensure_built
    from .observers import CsvWriter, ProgressBar, Recorder, RunRecordWriter, format_summary
    from .run import run_ssp

    if args.plot is not None:
        from .plotting import check_plot_path

        check_plot_path(args.plot)
    if ensure_built(args.path) is not None and not args.quiet:
        print(f"built {args.path} from its sources")
    # The record first: it replaces any earlier one before the CSV is truncated.
    csv = CsvWriter(args.output)
    record = RunRecordWriter.for_results(args.output)
    observers: list = [record, csv]
    recorder = Recorder() if args.plot or args.report else None
    if recorder is not None:
        observers.append(recorder)
    if not args.quiet:
        observers.append(ProgressBar())
    try:
        if args.isolate:
            from .isolation import simulate_isolated

            summary = simulate_isolated(args.path, settings, observers, args.step_timeout)
        else:
            summary = run_ssp(args.path, settings, observers)
    finally:
        csv.close()  # the rows land under -o even if an observer before it failed
        plots: list[Path] = []
        if recorder is not None and recorder.rows and args.plot is not None:
            from .plotting import plot_results, written_files

            plots = written_files(plot_results(recorder, args.plot))
            record.add_plots(plots)  # the record names the files the plot went to
        report = None
        if (args.report is not None and recorder is not None and recorder.rows
                and recorder.summary is not None):  # a failed run's rows are reported too
            from .reports import write_recorded_report

            report = write_recorded_report(recorder, record.path, args.output, args.report)
    if not args.quiet:
        print(format_summary(summary))
        print(f"results: {args.output}")
        if plots:
            print(f"plot: {', '.join(str(p) for p in plots)}")
        if report is not None:
            print(f"report: {report}")
    if summary.verdict == "failed":
        if args.quiet:
            print(f"orchestrate: verdict failed: {'; '.join(summary.verdict_reasons)}",
                  file=sys.stderr)
        return 1
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from .artifacts import ensure_built
    from .run import check
    from .settings import RunSettings

    settings = RunSettings(overrides=tuple(args.overrides),
                           parameter_sets=tuple(args.parameter_sets),
                           allow_outside_sources=args.allow_outside_sources)
    ensure_built(args.path)
    try:
        system = check(args.path, settings, initialize=args.initialize)
    except (SystemCheckError, InitializationError) as err:
        for problem in err.problems:
            print(f"{args.path}: {problem}", file=sys.stderr)
        print(f"{args.path}: {len(err.problems)} problem(s)", file=sys.stderr)
        return err.exit_code
    for warning in getattr(system, "warnings", None) or []:
        print(f"{args.path}: warning: {warning}")
    initialized = ", every FMU initialized" if args.initialize else ""
    print(f"{args.path}: valid: {len(system.components)} components, "
          f"{len(system.connections)} connections, {len(system.assignments)} parameter "
          f"values{initialized}; order {' -> '.join(system.order)}")
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from .artifacts import ensure_built
    from .info import as_json, components_text, select, table, variables
    from .run import check
    from .settings import RunSettings

    settings = RunSettings(overrides=tuple(args.overrides),
                           parameter_sets=tuple(args.parameter_sets))
    ensure_built(args.path)
    try:
        system = check(args.path, settings, initialize=False)
    except SystemCheckError as err:
        for problem in err.problems:
            print(f"{args.path}: {problem}", file=sys.stderr)
        print(f"{args.path}: {len(err.problems)} problem(s)", file=sys.stderr)
        return err.exit_code
    rows = select(variables(system), args.patterns, args.causality)
    if args.json:
        print(as_json(str(args.path), system, rows))
        return 0
    print(f"{args.path}: {len(system.components)} components, {len(system.connections)} "
          f"connections, {len(system.assignments)} parameter values")
    for line in components_text(system):
        print(f"  {line}")
    print()
    for line in table(rows):
        print(line)
    return 0


def _cmd_cache(args: argparse.Namespace) -> int:
    from . import cache

    if args.clear:
        entries, size = cache.clear()
        print(f"cache: removed {entries} entries ({size / 1e6:.3g} MB)")
        return 0
    folder, entries, size = cache.usage()
    where = "off (ORCHESTRATE_CACHE_DIR=off)" if folder is None else str(folder)
    print(f"cache: {where}: {entries} entries, {size / 1e6:.3g} MB "
          f"(at most {cache.MAX_BYTES / 1e6:.3g} MB)")
    return 0


def _add_export_parser(sub: argparse._SubParsersAction) -> None:
    export = sub.add_parser(
        "export", help="export a system as one FMI 2.0 co-simulation FMU",
        description="Write one FMI 2.0 co-simulation FMU holding the system's component "
        "FMUs, coupled as a run couples them (algorithm, step, events, bindings, unit "
        "conversions, initialization); its outputs are every component output as "
        "INSTANCE.VAR. See docs/export.md.")
    export.add_argument("path", type=Path, help=".ssp archive, SSP folder or .ssd file")
    export.add_argument("-o", "--output", type=Path, required=True, metavar="FILE.fmu",
                        help="the FMU to write")
    export.add_argument("--parameter", dest="parameters", action="append", default=None,
                        metavar="INSTANCE.VAR",
                        help="expose this component parameter (or shell pattern, "
                             "'motor.*') as a parameter of the FMU (repeatable; default: "
                             "every parameter a binding of the system sets)")
    export.add_argument("--step-size", type=_float,
                        help="communication step [s] inside the FMU (default: SSD "
                             "annotation, else 1e-3)")
    export.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"),
                        help="coupling algorithm (default: SSD annotation, else "
                             "gauss-seidel)")
    export.add_argument("--stop-time", type=_float,
                        help="stop time [s] of the FMU's DefaultExperiment (default: the "
                             "SSD's)")
    export.add_argument("--event-time", dest="event_times", type=_float, action="append",
                        default=[], metavar="T",
                        help="extra communication point [s] (repeatable)")
    export.add_argument("--set", dest="overrides", type=_assignment, action="append",
                        default=[], metavar="INSTANCE.VAR=VALUE",
                        help="bind a parameter or start value (repeatable, applied last)")
    export.add_argument("--parameter-set", dest="parameter_sets", type=Path,
                        action="append", default=[], metavar="FILE.ssv",
                        help="apply a system-level .ssv (names INSTANCE.VAR; repeatable)")
    export.add_argument("--allow-outside-sources", action="store_true",
                        help="accept SSD sources outside the archive or SSP folder")


def _cmd_export(args: argparse.Namespace) -> int:
    from .artifacts import ensure_built
    from .export import export_fmu
    from .result_files import check_outputs, input_files
    from .settings import RunSettings

    settings = RunSettings(stop_time=args.stop_time, step_size=args.step_size,
                           algorithm=args.algorithm, overrides=tuple(args.overrides),
                           parameter_sets=tuple(args.parameter_sets),
                           event_times=tuple(args.event_times),
                           allow_outside_sources=args.allow_outside_sources)
    check_outputs([("-o", args.output)], input_files(args.path, args.parameter_sets))
    ensure_built(args.path)
    try:
        result = export_fmu(args.path, args.output, args.parameters, settings)
    except SystemCheckError as err:
        for problem in err.problems:
            print(f"{args.path}: {problem}", file=sys.stderr)
        print(f"{args.path}: {len(err.problems)} problem(s)", file=sys.stderr)
        return err.exit_code
    print(result.summary())
    return 0


def _cmd_build(args: argparse.Namespace) -> int:
    from .artifacts import build_product, registered_products
    from .plugins import PRODUCTS_GROUP

    products = registered_products()
    if not products:
        raise UsageError(f"no product to build: none is registered (entry points of "
                         f"group {PRODUCTS_GROUP}, see docs/orchestrator.md)")
    for name in args.products:
        if name not in products:
            raise UsageError(f"build: unknown product '{name}' (registered: "
                             f"{', '.join(products)})")
    for name in args.products or products:
        for line in build_product(products[name], args.dest):
            print(line)
    return 0


def _add_compare_parser(sub: argparse._SubParsersAction) -> None:
    compare = sub.add_parser(
        "compare", help="check a result CSV against a reference CSV",
        description="Compare RESULT with REFERENCE column by column on the reference's time "
        "grid; a column passes when |result - reference| <= atol + rtol*|reference| "
        "(+ range_tol*(max - min of the reference)) at every reference time. Exit 0 "
        "within tolerance, 1 not, 2 bad input. See docs/compare.md.")
    compare.add_argument("result", type=Path, help="result CSV (time first)")
    compare.add_argument("reference", type=Path, help="reference CSV (time first)")
    compare.add_argument("--rtol", type=_float, help="relative tolerance (default 1e-5)")
    compare.add_argument("--atol", type=_float,
                         help="absolute tolerance, in each column's unit (default 1e-8)")
    compare.add_argument("--range-tol", type=_float, dest="range_tol",
                         help="tolerance relative to each column's range (default 0)")
    compare.add_argument("--tolerance", dest="column_tolerances", action="append", default=[],
                         metavar="COLUMN=RTOL[,ATOL]",
                         help="tolerance of one column or pattern (repeatable)")
    files = compare.add_mutually_exclusive_group()
    files.add_argument("--tolerances", type=Path, metavar="FILE.opt",
                       help="tolerance file (RelTol/AbsTol[.COLUMN], value lines; default: "
                       "<reference stem>.opt beside the reference, if any)")
    files.add_argument("--no-tolerances", dest="tolerances", action="store_false",
                       help="use no tolerance file, not even the reference's own sidecar")
    compare.add_argument("--variables", help="comma-separated reference columns or "
                         "patterns such as 'integrator.*' (default: every reference column)")
    compare.add_argument("--allow-partial", action="store_true",
                         help="accept a result covering only part of the reference's time")
    compare.add_argument("--report", type=Path, metavar="FILE.html",
                         help="also write an interactive HTML report: result, reference "
                              "and band per column, the failing ones first "
                              "(docs/reports.md)")
    compare.add_argument("--plot", type=Path, metavar="FILE.png",
                         help="plot result, reference and deviation with its band")


def _cmd_compare(args: argparse.Namespace) -> int:
    from .check import compare, parse_tolerance_override, plot_comparison

    variables = None
    if args.variables:
        variables = [v.strip() for v in args.variables.split(",") if v.strip()]
    overrides = [parse_tolerance_override(text) for text in args.column_tolerances]
    if args.plot:  # refused before the comparison is printed, not after
        from .plotting import check_plot_path

        check_plot_path(args.plot)
    if args.report:
        from .reports import check_report_path

        check_report_path(args.report)
    result = compare(args.result, args.reference, rtol=args.rtol, atol=args.atol,
                     range_tol=args.range_tol, tolerance=overrides,
                     tolerances=args.tolerances, variables=variables,
                     allow_partial=args.allow_partial, report=args.report)
    print(result.report())
    if args.plot:
        print(f"plot: {plot_comparison(result, args.plot)}")
    if args.report:
        print(f"report: {args.report}")
    return result.exit_code


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .study.cli import run_sweep

    return run_sweep(args)


def _printable_paths() -> None:
    """Print a file name that is not valid UTF-8 (a surrogate-escaped byte) as its own
    bytes rather than failing with UnicodeEncodeError."""
    for stream in (sys.stdout, sys.stderr):
        if getattr(stream, "errors", None) == "strict" and hasattr(stream, "reconfigure"):
            with contextlib.suppress(Exception):
                stream.reconfigure(errors="surrogateescape")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    console = argv is None  # the process is ours: a thread left by an FMU must not hold it
    argv = list(sys.argv[1:] if argv is None else argv)
    _printable_paths()
    if argv and not argv[0].startswith("-") and argv[0] not in COMMANDS:
        from .plugins import COMMANDS_GROUP, entry_point_names

        if argv[0] not in entry_point_names(COMMANDS_GROUP):
            argv.insert(0, "run")
    args = _parser().parse_args(argv)
    args.argv = list(argv)  # as given (after the default 'run'): for a --resume hint
    handlers = {"run": _cmd_run, "validate": _cmd_validate, "info": _cmd_info,
                "cache": _cmd_cache,
                "export": _cmd_export, "build": _cmd_build,
                "compare": _cmd_compare, "sweep": _cmd_sweep}
    try:
        reap_at_start()  # folders left by orchestrate processes that ended (scratch.py)
        code = handlers.get(args.command, _cmd_plugin)(args)
    except Interrupted as err:
        print(f"orchestrate: {err}", file=sys.stderr)
        code = err.exit_code
    except OrchestratorError as err:
        print(f"orchestrate: error: {err}", file=sys.stderr)
        code = err.exit_code
    except KeyboardInterrupt:
        print("orchestrate: interrupted", file=sys.stderr)
        code = 130
    except BrokenPipeError:  # `orchestrate info ... | head`: the reader has what it wants
        with contextlib.suppress(OSError):  # no second error when Python flushes at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 141  # 128 + SIGPIPE, as a shell reports a command ended by it
    except OSError as err:
        from .result_files import describe_os_error

        print(f"orchestrate: error: {describe_os_error(err)}", file=sys.stderr)
        code = UsageError.exit_code
    if console:
        from .interrupts import exit_if_threads_linger

        exit_if_threads_linger(code)
    return code


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
