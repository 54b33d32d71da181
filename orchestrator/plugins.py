"""Extensions of ``orchestrate``, installed as package entry points.

A system built on this master (its FMUs, SSP sources, reports) plugs in without any
change to the orchestrator, through two entry-point groups in its ``pyproject.toml``::

    [project.entry-points."orchestrator.products"]
    mysystem = "mysystem.build:PRODUCT"         # an orchestrator.artifacts.Product

    [project.entry-points."orchestrator.commands"]
    myreport = "mysystem.commands:REPORT"       # an orchestrator.plugins.Command

The entry point's name is the product's or the subcommand's name. A *product* is an
SSP archive built from sources: ``orchestrate build`` builds it and a run of that
archive rebuilds it first when it is stale (:mod:`orchestrator.artifacts`). A
*command* is an extra subcommand (``orchestrate myreport ...``), listed by
``orchestrate --help``. Entry points are read from the installed distributions
(:func:`importlib.metadata.entry_points`; an editable install counts, and a change
of the entry points takes effect when the package is installed again), once per
process and group.

A plugin that cannot be loaded (its module does not import, the object is of the
wrong kind) is a :class:`PluginError` naming the entry point, raised when it is used:
a broken command fails alone, a broken product fails every build and run (which
archive it would have built is unknown). A command that has a built-in command's name
is ignored with a warning.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import EntryPoint, entry_points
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


# One scan of the installed distributions per group and process: a command line run
# asks for the same groups up to six times (dispatch, parser, products), and every
# scan reads the metadata of every installed distribution (2-4 ms each). Keyed by the
# lookup function too, so that a replaced one (a test's) is asked afresh.
_SCANNED: dict[tuple[Callable[..., object], str], list[EntryPoint]] = {}


def _entry_points(group: str) -> list[EntryPoint]:
    """The group's entry points by name; the first of a name wins (sys.path order).
    Read once per process (a plugin installed meanwhile is seen by the next process)."""
    key = (entry_points, group)
    if key not in _SCANNED:
        found: dict[str, EntryPoint] = {}
        for point in entry_points(group=group):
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
