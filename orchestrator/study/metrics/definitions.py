"""Metrics as users give them: ``NAME=EXPR`` texts, metric files, the metric set
a sweep applies (the given one or a product's default)."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ...errors import UsageError, one_line
from ...values import read_text_within
from .checks import (
    outside_run,
)
from .language import (
    MAX_LENGTH,
    MAX_METRIC_FILE_BYTES,
    SCALAR,
    Metric,
    Parser,
    node_kind,
)

# --------------------------------------------------------------------------- parsing API
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*$")


def _parse(name: str, expression: str, source: str) -> Metric:
    metric = Metric(name, expression, source)  # the name is checked by parse_metric
    if not expression:
        raise metric._fail("the expression is empty")
    if len(expression) > MAX_LENGTH:
        raise metric._fail(f"the expression is longer than {MAX_LENGTH} characters")
    tree = Parser(expression, metric._fail).parse()
    if node_kind(tree) != SCALAR:
        raise metric._fail(f"'{expression}' is a {node_kind(tree)} over time, not one number: "
                           "reduce it with max(), min(), final(), mean(), ...")
    return dataclasses.replace(metric, tree=tree)


def parse_metric(spec: str, where: str = "--metric") -> Metric:
    """Parse one ``NAME=EXPR``.

    Parameters
    ----------
    spec : str
        The metric, e.g. ``"peak_U=max(abs(drive.U))"``.
    where : str
        Its source for messages: ``--metric`` or ``FILE:LINE``.

    Raises
    ------
    UsageError
        Bad syntax, unknown function or name, wrong number or kind of arguments,
        a disallowed construct: one line naming the source, the metric and the part.
    """
    spec = one_line(spec)
    name, equals, expression = spec.partition("=")
    name, expression = name.strip(), expression.strip()
    if not equals or not _NAME.match(name):
        raise UsageError(f"{where}: '{spec}' is not NAME=EXPR (NAME is letters, digits, '_')")
    return _parse(name, expression, where)


def parse_metrics(specs: Sequence[str], where: str = "--metric") -> list[Metric]:
    """Parse several ``NAME=EXPR``; a name given twice is a :class:`UsageError`."""
    metrics = [parse_metric(spec, where) for spec in specs]
    _check_unique(metrics)
    return metrics


def _check_unique(metrics: Sequence[Metric]) -> None:
    seen: dict[str, Metric] = {}
    for metric in metrics:
        if metric.name in seen:
            raise UsageError(f"{metric.source}: metric '{metric.name}' is defined twice "
                             f"(first at {seen[metric.name].source})")
        seen[metric.name] = metric


def _strip_comment(line: str) -> str:
    quoted = False
    for index, char in enumerate(line):
        if char == "'":
            quoted = not quoted
        elif char == "#" and not quoted:
            return line[:index]
    return line


def read_metric_file(path: Path) -> list[Metric]:
    """Metrics of a file: one ``NAME = EXPR`` a line; ``#`` starts a comment.

    Raises
    ------
    UsageError
        The file cannot be read, or a line is not a valid metric (named ``FILE:LINE``),
        or a name is defined twice.
    """
    path = Path(path)
    try:
        # A byte-order mark is taken off, as for case files and compare.
        text = read_text_within(path, MAX_METRIC_FILE_BYTES, f"{path}: the metric file")
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"{path}: cannot read the metric file: {one_line(exc)}") from None
    except ValueError as exc:  # larger than the limit
        raise UsageError(str(exc)) from None
    metrics = []
    for number, line in enumerate(text.splitlines(), start=1):
        content = _strip_comment(line).strip()
        if content:
            metrics.append(parse_metric(content, f"{path}:{number}"))
    _check_unique(metrics)
    return metrics




# --------------------------------------------------------------------------- metric sets
NO_METRICS = "none"
"""The word that, given as the metric file (``--metrics none``), applies no metric file,
not even a product's default set."""


@dataclass(frozen=True)
class MetricSet:
    """Which metrics a sweep computes and where they come from (``metric_set`` in its
    ``sweep.json`` and in its table's ``attrs``).

    Attributes
    ----------
    applied : {"given", "default", "none"}
        The user's own metrics (``--metric``, ``--metrics FILE``); the default set of
        the product whose archive is swept; or none at all.
    reason : str
        Where the metrics come from, or why there are none (one line).
    files : tuple of str
        The metric files read, as absolute paths.
    product : str or None
        The product whose default set was applied.
    dropped : tuple of str
        Metrics of the default set left out because the run does not cover a time
        they read (a sweep with a shorter stop time than the set was written for).
    """

    applied: str
    reason: str
    files: tuple[str, ...] = ()
    product: str | None = None
    dropped: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, object]:
        return {"applied": self.applied, "reason": self.reason, "files": list(self.files),
                "product": self.product, "dropped": list(self.dropped)}

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> MetricSet:
        """The set :meth:`as_dict` gave (other keys ignored)."""
        return cls(str(data["applied"]), str(data["reason"]),
                   tuple(data.get("files") or ()),  # type: ignore[arg-type]
                   data.get("product"),  # type: ignore[arg-type]
                   tuple(data.get("dropped") or ()))  # type: ignore[arg-type]

    def text(self, count: int) -> str:
        """One line for the sweep's summary, ``count`` the metrics computed."""
        if self.applied == "none":
            return f"metrics: none ({self.reason})"
        line = f"metrics: {count} {self.reason}"
        if self.applied == "default":
            line = (f"metrics: {count} from {self.reason} ({', '.join(self.files)}; "
                    f"--metrics {NO_METRICS} turns it off)")
        if self.dropped:
            line += (f"; {len(self.dropped)} left out, the run does not cover a time they "
                     f"read: {', '.join(self.dropped)}")
        return line


def choose_metric_set(given: bool, files: Sequence[Path], default: tuple[str, Path] | None,
                      use_default: bool, resumed: Mapping[str, object] | None = None
                      ) -> MetricSet:
    """The metric set of a sweep.

    Parameters
    ----------
    given : bool
        The user gave metrics (expressions or files): they are the set, alone.
    files : sequence of Path
        The user's metric files.
    default : (str, Path) or None
        The product name and default metric file of the system swept, if it has one
        (:func:`orchestrator.plugins.product_default_metrics`).
    use_default : bool
        False for ``--metrics none`` (``default_metrics=False``).
    resumed : mapping, optional
        The ``sweep.json`` of the sweep that ``--resume`` continues: without metrics of
        the user's, its cases still to run get the default set only if its finished
        ones did. One written before sweeps recorded their metric set holds no
        ``metric_set``: its rows were computed without a default set.

    Raises
    ------
    UsageError
        The default metric file does not exist (an installed product without its
        sources): one line naming it and the ways out.
    """
    if given:
        return MetricSet("given", "given with --metric/--metrics",
                         tuple(str(Path(f).resolve()) for f in files))
    if not use_default:
        return MetricSet("none", f"--metrics {NO_METRICS}")
    if resumed is not None:
        before = resumed.get("metric_set")
        if not isinstance(before, Mapping):
            return MetricSet("none", "--resume of a sweep whose sweep.json predates "
                                     "default metric sets")
        if before.get("applied") != "default":
            return MetricSet("none", "--resume of a sweep computed without a default set")
    if default is None:
        return MetricSet("none", "none given, and the system has no default metric set")
    product, path = default
    if not Path(path).is_file():
        raise UsageError(f"{path}: the default metric file of product '{product}' does not "
                         f"exist (give --metric, --metrics FILE or --metrics {NO_METRICS})")
    return MetricSet("default", f"the default set of product '{product}'",
                     (str(Path(path).resolve()),), product)


def fit_to_run(metric_set: MetricSet, metrics: Sequence[Metric], start_time: float,
               stop_time: float) -> tuple[list[Metric], MetricSet]:
    """A default set without the metrics whose windows or ``at`` times the run [s] does
    not cover (they are named in ``dropped``); any other set unchanged, so that the
    user's own metrics are refused by :func:`check_metrics` instead."""
    if metric_set.applied != "default":
        return list(metrics), metric_set
    kept = [m for m in metrics if outside_run(m, start_time, stop_time) is None]
    names = {m.name for m in kept}
    dropped = tuple(m.name for m in metrics if m.name not in names)
    return kept, dataclasses.replace(metric_set, dropped=dropped)
