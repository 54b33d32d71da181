"""One exception hierarchy for the orchestrator, each class mapped to an exit code.

``OrchestratorError``
    ``InputError`` (exit 2): the user's files or command line are wrong.
        ``UsageError``: a flag or value on the command line.
        ``SspFormatError``: an SSD/SSV file is unreadable or violates the SSP 1.0 XSD.
        ``UnsupportedError``: a valid SSP construct this master does not implement.
        ``SystemCheckError``: the assembled system is inconsistent (all problems listed).
        ``InitializationError``: an FMU refused its parameters or start values (it failed
        in instantiation, setting start values or initialization mode).
        ``BuildFailedError``: a product's FMUs or archive cannot be built from their
        sources (``orchestrate build``, or a run that rebuilds a stale archive).
        ``PluginError``: an installed extension (entry point) cannot be loaded.
    ``OutputError`` (exit 2): a result file could not be written (disk full, ...).
    ``SimulationError`` (exit 1): a component failed during the run.
        ``NonFiniteError``: an output read by the master is NaN or infinite.
        ``StepTimeoutError``: an FMI call outlasted ``--step-timeout``.
        ``ProcessCrashError``: with ``--isolate``, an FMU crashed the child process.
    ``Interrupted`` (exit 128 + signal: 130, 143, 129): SIGINT, SIGTERM or SIGHUP.

``TerminationRequest`` is no error: a component asked to end the run (FMI 2.0
fmi2Discard with fmi2Terminated); the master ends it successfully.

Every message is one line that names the file, element, component or variable.
Exceptions subclass ``ValueError``/``RuntimeError`` so callers that know only the
built-ins can still catch them.
"""

from __future__ import annotations

from collections.abc import Iterable


def one_line(text: object) -> str:
    """Collapse any whitespace run (newlines from parsers, FMU logs) to one space."""
    return " ".join(str(text).split())


def did_you_mean(name: str, choices: Iterable[str], prefix: str = "") -> str:
    """`` (did you mean 'X'?)`` for the choice closest to a mistyped ``name`` (shown
    after ``prefix``), or ``""`` when none is close (difflib's ratio of at least 0.6)."""
    import difflib

    close = difflib.get_close_matches(name, list(choices), n=1)
    return f" (did you mean '{prefix}{close[0]}'?)" if close else ""


class OrchestratorError(Exception):
    """Base class; ``exit_code`` is what the command line returns."""

    exit_code = 2

    def __init__(self, message: object = "") -> None:
        super().__init__(one_line(message))


class InputError(OrchestratorError, ValueError):
    """Invalid input: a file, an element of it, or a command-line value."""

    exit_code = 2


class UsageError(InputError):
    """A command-line flag or value is invalid."""


class SspFormatError(InputError):
    """An SSP file is missing, unreadable or not valid against the SSP 1.0 schema."""


class UnsupportedError(InputError):
    """A valid SSP 1.0 construct that this master does not implement (never ignored)."""


class SystemCheckError(InputError):
    """The system is inconsistent; ``problems`` holds every problem found.

    When every problem is one of a value (an unknown or unsettable name, a wrong type or
    unit, a value outside its declared range), the structure is sound: ``system`` then
    holds the system without those values and ``rejected`` the components they belong
    to, so that a checker can still initialize the others.
    """

    def __init__(self, problems: list[str], system: object | None = None,
                 rejected: frozenset[str] = frozenset()) -> None:
        self.problems = [one_line(p) for p in problems]
        self.system = system
        self.rejected = rejected
        count = len(self.problems)
        head = self.problems[0] if self.problems else "invalid system"
        more = f" (and {count - 1} more problem{'s' if count > 2 else ''})" if count > 1 else ""
        super().__init__(head + more)


class OutputError(OrchestratorError):
    """A result file could not be written (disk full, file too large, no permission);
    the rows written before stay in the file. Exit 2 like every other OS-level error."""

    exit_code = 2


class BuildFailedError(InputError):
    """An FMU or archive of a product could not be built from its sources."""


class PluginError(InputError):
    """An extension of ``orchestrate`` (a package entry point, see
    :mod:`orchestrator.plugins`) is missing, does not import or is of the wrong kind."""


class InitializationError(InputError):
    """A component failed before the first step: its FMU rejected the values it was
    given (instantiation, start values, initialization mode).

    Attributes
    ----------
    component : str
        Instance name of the failing component.
    problems : list of str
        One line per failing component (``orchestrate validate`` collects several).
    """

    def __init__(self, component: str, message: str, problems: list[str] | None = None) -> None:
        self.component = component
        line = f"component '{component}' failed to initialize: {message}"
        self.problems = [one_line(p) for p in problems] if problems else [one_line(line)]
        count = len(self.problems)
        more = f" (and {count - 1} more problem{'s' if count > 2 else ''})" if count > 1 else ""
        super().__init__(self.problems[0] + more)


class SimulationError(OrchestratorError, RuntimeError):
    """A component failed during the run.

    Attributes
    ----------
    component : str
        Instance name of the failing component.
    time : float
        Simulation time [s] of the communication point where it failed.
    """

    exit_code = 1

    def __init__(self, component: str, time: float, message: str) -> None:
        self.component = component
        self.time = time
        super().__init__(f"component '{component}' failed at t = {time:.9g} s: {message}")


class NonFiniteError(SimulationError):
    """An output the master reads became NaN or infinite; the run stops there.

    Attributes
    ----------
    variable : str
        Name of the variable in its component.
    value : float
        The offending value (NaN, +inf or -inf).
    """

    def __init__(self, component: str, variable: str, time: float, value: float) -> None:
        self.variable = variable
        self.value = value
        super().__init__(component, time, f"output '{variable}' is {value!r} (not finite)")


class StepTimeoutError(SimulationError):
    """An FMI call did not return within ``--step-timeout`` seconds (the run is ended
    from a watchdog thread; the hung call is abandoned, not freed)."""


class ProcessCrashError(SimulationError):
    """With ``--isolate``: the child process running the FMUs died (a segmentation fault,
    ``os._exit``) while a component's FMI call was running."""


class Interrupted(OrchestratorError):
    """The run was ended by a signal (SIGINT, SIGTERM, SIGHUP): exit 128 + the signal
    number. ``signum`` is the signal; ``time`` the simulation time reached [s];
    ``detail`` what was kept and how to go on (a sweep's count and ``--resume``)."""

    def __init__(self, signum: int, time: float | None = None, detail: str = "") -> None:
        import signal

        self.signum = signum
        self.time = time
        self.exit_code = 128 + signum
        name = signal.Signals(signum).name
        at = f" at t = {time:.9g} s" if time is not None else ""
        super().__init__(f"interrupted by {name}{at}" + (f"; {detail}" if detail else ""))


class TerminationRequest(Exception):  # noqa: N818 - a request, not an error
    """A component asked to end the simulation (fmi2DoStep returned fmi2Discard and
    fmi2GetBooleanStatus(fmi2Terminated) is true): the run ends there successfully.

    Attributes
    ----------
    component : str
        Instance name of the component.
    time : float
        Its fmi2LastSuccessfulTime [s].
    """

    def __init__(self, component: str, time: float) -> None:
        self.component = component
        self.time = time
        super().__init__(f"terminated by {component} at t = {time:.9g} s")
