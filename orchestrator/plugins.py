"""Extensions of ``orchestrate``, installed as package entry points.

A system built on this master (its FMUs, SSP sources, reports) plugs in without any
change to the orchestrator, through two entry-point groups in its ``pyproject.toml``::

    [project.entry-points."orchestrator.products"]
    mysystem = "mysystem.build:PRODUCT"         # an orchestrator.artifacts.Product

    [project.entry-points."orchestrator.commands"]
    myreport = "mysystem.commands:REPORT"       # an orchestrator.plugins.Command

The entry point's name is the product's or the subcommand's name. A *product* is an
SSP archive built from sources: ``orchestrate build`` builds it and a run of that
archive rebuilds it first when it is stale (:mod:`orchestrator.artifacts`); a product
may also name the metric file a sweep of that archive computes by default
(:func:`product_default_metrics`). A *command* is an extra subcommand
(``orchestrate myreport ...``), listed by ``orchestrate --help``. Entry points are
read from the installed distributions (:func:`importlib.metadata.entry_points`; an
editable install counts, and a change
of the entry points takes effect when the package is installed again), once per
process and group.

A plugin that cannot be loaded (its module does not import, the object is of the
wrong kind or its fields are, its ``add_arguments`` raises) is a :class:`PluginError`
naming the entry point, raised when it is used: a broken command fails alone, a broken
product fails every build and run (which archive it would have built is unknown). A
command whose ``run`` raises anything but an :mod:`orchestrator.errors` exception, or
returns no exit code, fails alone too, in one line. An installed distribution whose
entry points cannot be read is skipped with a one-line warning. A command that has a
built-in command's name is ignored with a warning.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib.metadata import Distribution, EntryPoint, distributions, entry_points
from pathlib import Path
from typing import TypeVar

from .errors import PluginError

PRODUCTS_GROUP = "orchestrator.products"
COMMANDS_GROUP = "orchestrator.commands"

T = TypeVar("T")


@dataclass(frozen=True)
class Command:
    """An extra ``orchestrate`` subcommand.

    Attributes
    ----------
    help : str
        One line for ``orchestrate --help``.
    add_arguments : callable
        ``add_arguments(parser)``: declare the subcommand's arguments on its
        :class:`argparse.ArgumentParser`.
    run : callable
        ``run(args) -> int``: do the work and return the exit code. Errors are raised
        as :mod:`orchestrator.errors` exceptions (one line, their exit code).
    description : str, optional
        Longer text for ``orchestrate NAME --help`` (default: ``help``).
    """

    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    description: str | None = field(default=None)

    def __post_init__(self) -> None:
        # Checked here, when the plugin module builds it: a help that is no text would
        # otherwise break ``orchestrate --help`` for every command.
        if not isinstance(self.help, str):
            raise TypeError(f"Command.help is a {type(self.help).__name__}, not a str")
        if self.description is not None and not isinstance(self.description, str):
            raise TypeError(f"Command.description is a {type(self.description).__name__}, "
                            "not a str")
        for name in ("add_arguments", "run"):
            if not callable(getattr(self, name)):
                raise TypeError(f"Command.{name} is not callable")


# One scan of the installed distributions per group and process: a command line run
# asks for the same groups up to six times (dispatch, parser, products), and every
# scan reads the metadata of every installed distribution (2-4 ms each). Keyed by the
# lookup function too, so that a replaced one (a test's) is asked afresh.
_SCANNED: dict[tuple[Callable[..., object], str], list[EntryPoint]] = {}


def _readable_points(found: Iterable[Distribution], group: str) -> Iterable[EntryPoint]:
    """The entry points of ``group`` of each distribution in ``found``, the first
    distribution of a name only (as :func:`importlib.metadata.entry_points`). One whose
    ``entry_points.txt`` cannot be parsed is skipped with a warning: it would otherwise
    break every command, ``--help`` included."""
    seen: set[str] = set()
    for dist in found:
        try:
            name = (dist.metadata["Name"] or "").lower().replace("_", "-")
            if name in seen:
                continue
            seen.add(name)
            points = [point for point in dist.entry_points if point.group == group]
        except Exception as err:  # a damaged dist-info: configparser, decoding, ...
            where = getattr(dist, "_path", "a distribution")
            print(f"orchestrate: warning: the entry points of {where} cannot be read "
                  f"and are ignored: {type(err).__name__}: {' '.join(str(err).split())}",
                  file=sys.stderr)
            continue
        yield from points


def _entry_points(group: str) -> list[EntryPoint]:
    """The group's entry points by name; the first of a name wins (sys.path order).
    Read once per process (a plugin installed meanwhile is seen by the next process)."""
    key = (entry_points, group)
    if key not in _SCANNED:
        try:
            scanned: Iterable[EntryPoint] = list(entry_points(group=group))
        except Exception:  # a damaged distribution: scanned one by one, it skipped
            scanned = list(_readable_points(distributions(), group))
        found: dict[str, EntryPoint] = {}
        for point in scanned:
            found.setdefault(point.name, point)
        _SCANNED[key] = [found[name] for name in sorted(found)]
    return list(_SCANNED[key])


def entry_point_names(group: str) -> list[str]:
    """The names registered in ``group``, without importing any plugin."""
    return [point.name for point in _entry_points(group)]


def load(group: str, name: str, kind: type[T]) -> T:
    """The object of entry point ``name`` in ``group``, checked to be a ``kind``.

    Raises
    ------
    PluginError
        No such entry point, its module does not import, or it is not a ``kind``.
    """
    points = {point.name: point for point in _entry_points(group)}
    if name not in points:
        raise PluginError(f"no entry point '{name}' in group {group} (installed: "
                          f"{', '.join(points) or 'none'})")
    point = points[name]
    try:
        value = point.load()
    except Exception as err:  # any failure of third-party code: reported, not raised as is
        raise PluginError(f"entry point '{name}' of group {group} ({point.value}) cannot "
                          f"be loaded: {type(err).__name__}: {err}") from None
    if not isinstance(value, kind):
        raise PluginError(f"entry point '{name}' of group {group} ({point.value}) is a "
                          f"{type(value).__name__}, not a {kind.__name__}")
    return value


def load_group(group: str, kind: type[T]) -> dict[str, T]:
    """Every entry point of ``group``, loaded and checked (see :func:`load`)."""
    return {name: load(group, name, kind) for name in entry_point_names(group)}


def product_default_metrics(path: Path | str) -> tuple[str, Path] | None:
    """(product name, metric file) of the registered product whose archive is ``path``
    and that names a :attr:`~orchestrator.artifacts.Product.default_metrics` file; None
    for any other system (another archive, a folder, a copy of the archive elsewhere).

    The set is tied to the archive the product builds, as a rebuild is: its metrics are
    written for that system's instances and variables.

    Raises
    ------
    PluginError
        A product that cannot be loaded (as for every run).
    """
    from . import artifacts  # imported late: it imports this module

    path = Path(path)
    if path.suffix.lower() != ".ssp":
        return None
    for name, product in artifacts.registered_products().items():
        if product.default_metrics is not None and \
                path.resolve() == Path(product.archive).resolve():
            return name, Path(product.default_metrics)
    return None
