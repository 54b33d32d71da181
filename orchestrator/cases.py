"""The cases of a sweep: grids, case files and random samples, checked and identified.

A *case* is a set of ``INSTANCE.VARIABLE=TEXT`` overrides applied after the sweep's
common ``--set`` values, exactly like ``--set`` (the text is parsed by the variable's
FMI type, units and declared ranges are checked by the same code). Cases come from

* grids (:func:`parse_grid`): ``--grid NAME=v1,v2,...`` or ``--grid NAME=start:stop:count``
  (``count`` evenly spaced values, both ends included), repeatable, full factorial;
* a case file (:func:`read_cases`): a CSV with one case a row and the variable names as
  its header;
* a random sample (:func:`sample`): ``N`` cases drawn from one distribution per variable
  (:func:`parse_distribution`), independently (Monte Carlo) or by Latin hypercube, from
  a seed: the same seed gives the same cases.

When several sources are given their cases are combined as a product (each case-file
row with each grid point with each sample), so a grid over plan orders and a sample
over uncertain parameters give every sample for every order.

A case's identity (:func:`case_id`) is a SHA-256 digest of what resolves its run: the
system file's digest, the parameter-set files' digests, every override as text in
order, the stop time, step size and algorithm; ``--resume`` matches finished cases by it.

A sweep has at most :data:`MAX_CASES` cases unless the caller raises the limit
(``--max-cases N``, ``sweep(max_cases=N)``): the count is worked out from the sources'
sizes before any case is built, so a typo (``--grid gain.k=0:1:1000000000``, two grids
of 1e5 values, ``--sample 1000000000``) is refused in one line, and a case file is read
within :data:`MAX_CASE_FILE_BYTES`.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import UsageError, one_line
from .values import parse_decimal, read_text_within

CASE_ID_LENGTH = 16
"""Hex digits of the SHA-256 kept as a case id (64 bits: no collision in any sweep)."""
MAX_CASES = 100_000
"""Cases a sweep may have unless the caller raises the limit: hours of runs of a
second each on 2 workers, and a few hundred MB of case table and run records."""
MAX_CASE_FILE_BYTES = 64 << 20
"""Bytes [B] a case file may hold (64 MiB: far more rows than :data:`MAX_CASES`)."""
_NAME = re.compile(r"[^\s=.][^\s=]*\.[^\s=]+")
_RANGE = re.compile(r"^\s*([^:]+):([^:]+):([^:]+)\s*$")


@dataclass(frozen=True)
class Case:
    """One case of a sweep.

    Attributes
    ----------
    index : int
        Position in the sweep, from 0.
    overrides : tuple of (name, text)
        ``INSTANCE.VARIABLE`` and its value as ``--set`` would take it.
    origin : str
        Where the case comes from, for messages (``grid``, ``cases.csv:4``, ``sample``).
    """

    index: int
    overrides: tuple[tuple[str, str], ...]
    origin: str = "grid"

    @property
    def values(self) -> dict[str, str]:
        return dict(self.overrides)

    def label(self) -> str:
        """``case 3 (cases.csv:5)`` for messages."""
        return f"case {self.index} ({self.origin})"


def _check_name(name: str, where: str) -> str:
    name = name.strip()
    if not _NAME.fullmatch(name):
        raise UsageError(f"{where}: {name!r} is not INSTANCE.VARIABLE")
    return name


def value_text(value: Any) -> str:
    """A value as the text ``--set`` takes (floats round-trip exactly)."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def _number(text: str, where: str) -> float:
    try:
        value = parse_decimal(text)
    except ValueError:
        raise UsageError(f"{where}: {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise UsageError(f"{where}: {text.strip()!r} is not a finite number")
    return value


def _too_many(count: int, limit: int, what: str) -> UsageError:
    return UsageError(f"{what}: {count} cases, more than the {limit} a sweep may have "
                      "(--max-cases N raises the limit)")


def parse_grid(spec: str, where: str = "--grid", limit: int = MAX_CASES
               ) -> tuple[str, list[str]]:
    """``NAME=v1,v2,...`` or ``NAME=start:stop:count`` -> (name, value texts).

    A range gives ``count`` values evenly spaced from ``start`` to ``stop``, both
    included (``0:1:5`` is 0, 0.25, 0.5, 0.75, 1); values of a list are kept as written
    (numbers, booleans, enumeration items or strings, parsed later by the variable's
    type). A range of more than ``limit`` values is refused before it is built.
    """
    name, sep, rest = spec.partition("=")
    if not sep:
        raise UsageError(f"{where} {spec!r}: expected INSTANCE.VARIABLE=v1,v2,... or "
                         "INSTANCE.VARIABLE=start:stop:count")
    name = _check_name(name, f"{where} {spec!r}")
    here = f"{where} {name}"
    match = _RANGE.match(rest)
    if match:
        start, stop = (_number(match[k], here) for k in (1, 2))
        try:
            count = int(match[3])
        except ValueError:
            raise UsageError(f"{here}: count {match[3].strip()!r} of start:stop:count is "
                             "not a whole number") from None
        if count < 1:
            raise UsageError(f"{here}: count {count} of start:stop:count must be at least 1")
        if count > limit:
            raise _too_many(count, limit, here)
        if count == 1 and start != stop:
            raise UsageError(f"{here}: count 1 needs start = stop")
        values = [start + (stop - start) * k / (count - 1) for k in range(count)] \
            if count > 1 else [start]
        values[-1] = stop  # exact end point, whatever the rounding of the step
        return name, [value_text(v) for v in values]
    values = [v.strip() for v in rest.split(",")]
    if not rest.strip() or any(not v for v in values):
        raise UsageError(f"{here}: empty value in {rest!r}")
    if len(set(values)) != len(values):
        raise UsageError(f"{here}: a value is listed twice in {rest!r}")
    return name, values


def grid_cases(specs: Sequence[str], limit: int = MAX_CASES) -> list[dict[str, str]]:
    """The full-factorial product of ``--grid`` specs, the last varying fastest; more
    than ``limit`` points are refused before the product is built."""
    axes: list[tuple[str, list[str]]] = []
    for spec in specs:
        name, values = parse_grid(spec, limit=limit)
        if any(name == other for other, _ in axes):
            raise UsageError(f"--grid {name}: the variable is given twice")
        axes.append((name, values))
    if not axes:
        return [{}]
    count = math.prod(len(values) for _, values in axes)
    if count > limit:
        sizes = " x ".join(str(len(values)) for _, values in axes)
        raise _too_many(count, limit, f"--grid ({sizes} values)")
    names = [name for name, _ in axes]
    return [dict(zip(names, combo)) for combo in itertools.product(*(v for _, v in axes))]


def read_cases(path: Path | str, limit: int = MAX_CASES
               ) -> list[tuple[str, dict[str, str]]]:
    """A case file: CSV, header of ``INSTANCE.VARIABLE`` names, one case a row.

    Returns (``FILE:LINE``, values) per row; blank lines are skipped. A malformed row,
    an empty cell or a bad header name is a one-line UsageError naming ``FILE:LINE``;
    so are a file of more than :data:`MAX_CASE_FILE_BYTES` and more than ``limit`` rows.
    """
    path = Path(path)
    try:
        text = read_text_within(path, MAX_CASE_FILE_BYTES, f"--cases {path}")
    except FileNotFoundError:
        raise UsageError(f"--cases {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise UsageError(f"--cases {path}: cannot be read: {one_line(err)}") from None
    except ValueError as err:  # larger than the limit
        raise UsageError(str(err)) from None
    reader = csv.reader(text.splitlines())
    header: list[str] | None = None
    cases: list[tuple[str, dict[str, str]]] = []
    try:
        for row in reader:
            line = reader.line_num
            if not any(cell.strip() for cell in row):
                continue
            where = f"{path}:{line}"
            if header is None:
                header = [_check_name(cell, where) for cell in row]
                if len(set(header)) != len(header):
                    raise UsageError(f"{where}: a variable is named twice in the header")
                continue
            if len(row) != len(header):
                raise UsageError(f"{where}: {len(row)} values for the {len(header)} columns "
                                 "of the header")
            cells = [cell.strip() for cell in row]
            empty = [name for name, cell in zip(header, cells) if not cell]
            if empty:
                raise UsageError(f"{where}: no value for '{empty[0]}'")
            if len(cases) == limit:
                raise _too_many(limit + 1, limit, f"--cases {path} (at line {line})")
            cases.append((where, dict(zip(header, cells))))
    except csv.Error as err:
        raise UsageError(f"{path}:{reader.line_num}: {one_line(err)}") from None
    if header is None:
        raise UsageError(f"--cases {path}: empty file (expected a header of "
                         "INSTANCE.VARIABLE names)")
    if not cases:
        raise UsageError(f"--cases {path}: a header but no case")
    return cases


# -- random samples ---------------------------------------------------------------------

@dataclass(frozen=True)
class Distribution:
    """A distribution of one variable: ``kind`` and its numeric ``args`` (or ``choices``).

    ``uniform(a, b)``, ``normal(mu, sigma)``, ``lognormal(mu, sigma)`` (of the log),
    ``triangular(a, mode, b)``, ``loguniform(a, b)`` or ``choice(v1, v2, ...)`` (each
    value equally likely; any type: numbers, booleans, enumeration items, strings).
    """

    name: str
    kind: str
    args: tuple[float, ...] = ()
    choices: tuple[str, ...] = field(default=())

    def ppf(self, u: np.ndarray) -> list[str]:
        """Value texts at the probabilities ``u`` in [0, 1) (inverse CDF)."""
        from scipy import stats

        if self.kind == "choice":
            index = np.minimum((u * len(self.choices)).astype(int), len(self.choices) - 1)
            return [self.choices[k] for k in index]
        a = self.args
        # An overflow is refused below in one line, not printed as numpy's warning.
        with np.errstate(over="ignore", invalid="ignore"):
            if self.kind == "uniform":
                values = a[0] + (a[1] - a[0]) * u
            elif self.kind == "loguniform":
                values = np.exp(np.log(a[0]) + (np.log(a[1]) - np.log(a[0])) * u)
            elif self.kind == "normal":
                values = stats.norm.ppf(u, loc=a[0], scale=a[1])
            elif self.kind == "lognormal":
                values = np.exp(stats.norm.ppf(u, loc=a[0], scale=a[1]))
            else:  # triangular
                width = a[2] - a[0]
                c = (a[1] - a[0]) / width if width > 0 else 0.5
                values = stats.triang.ppf(u, c, loc=a[0], scale=width)
        values = np.asarray(values, dtype=np.float64)
        if not np.all(np.isfinite(values)):
            bad = float(values[~np.isfinite(values)][0])
            shown = ", ".join(f"{x:g}" for x in a)
            raise UsageError(f"--dist {self.name}: {self.kind}({shown}) draws {bad!r}, "
                             "beyond the largest finite number")
        return [value_text(v) for v in values]


_ARITY = {"uniform": 2, "loguniform": 2, "normal": 2, "lognormal": 2, "triangular": 3}
_DIST = re.compile(r"^\s*([A-Za-z_]\w*)\s*\((.*)\)\s*$")


def parse_distribution(spec: str, where: str = "--dist") -> Distribution:
    """``NAME=uniform(a,b)`` (or ``normal``, ``lognormal``, ``triangular``,
    ``loguniform``, ``choice``) -> :class:`Distribution`."""
    name, sep, rest = spec.partition("=")
    if not sep:
        raise UsageError(f"{where} {spec!r}: expected INSTANCE.VARIABLE=KIND(ARGS), e.g. "
                         "gain.k=uniform(1,2)")
    name = _check_name(name, f"{where} {spec!r}")
    here = f"{where} {name}"
    match = _DIST.match(rest)
    kinds = ", ".join([*_ARITY, "choice"])
    if not match:
        raise UsageError(f"{here}: {rest.strip()!r} is not KIND(ARGS) with KIND one of {kinds}")
    kind, inner = match[1], match[2]
    parts = [p.strip() for p in inner.split(",")]
    if kind == "choice":
        if any(not p for p in parts):
            raise UsageError(f"{here}: choice() needs values, none may be empty")
        if len(set(parts)) != len(parts):
            raise UsageError(f"{here}: a value is listed twice in choice({inner})")
        return Distribution(name, kind, choices=tuple(parts))
    if kind not in _ARITY:
        raise UsageError(f"{here}: unknown distribution {kind!r} (one of {kinds})")
    if len(parts) != _ARITY[kind] or any(not p for p in parts):
        raise UsageError(f"{here}: {kind}() takes {_ARITY[kind]} numbers, got {inner!r}")
    args = tuple(_number(p, here) for p in parts)
    problem = None
    if kind in ("uniform", "loguniform") and not args[0] < args[1]:
        problem = f"{kind}(a, b) needs a < b"
    elif kind == "loguniform" and args[0] <= 0:
        problem = "loguniform(a, b) needs a > 0"
    elif kind in ("normal", "lognormal") and not args[1] > 0:
        problem = f"{kind}(mu, sigma) needs sigma > 0"
    elif kind == "triangular" and not (args[0] <= args[1] <= args[2] and args[0] < args[2]):
        problem = "triangular(a, mode, b) needs a <= mode <= b and a < b"
    if problem:
        raise UsageError(f"{here}: {problem}, got {kind}({inner})")
    return Distribution(name, kind, args)


def unit_sample(count: int, dimensions: int, seed: int, lhs: bool) -> np.ndarray:
    """``count`` points in [0, 1)^dimensions: independent uniforms, or a Latin hypercube
    (each dimension's ``count`` equal strata hold exactly one point each)."""
    if lhs:
        from scipy.stats import qmc

        return qmc.LatinHypercube(d=dimensions, seed=np.random.default_rng(seed)).random(count)
    return np.random.default_rng(seed).random((count, dimensions))


def sample(count: int, distributions: Sequence[Distribution], seed: int = 0,
           lhs: bool = False, limit: int = MAX_CASES) -> list[dict[str, str]]:
    """``count`` cases drawn from ``distributions`` (one per variable); more than
    ``limit`` are refused before any is drawn."""
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)):
        raise UsageError(f"--sample {count!r}: must be a whole number of cases")
    if count < 1:
        raise UsageError(f"--sample {count}: must be at least 1")
    if count > limit:
        raise _too_many(count, limit, f"--sample {count}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise UsageError(f"--seed {seed!r}: must be a non-negative integer")
    if not distributions:
        raise UsageError("--sample needs a distribution per sampled variable (--dist "
                         "INSTANCE.VAR=uniform(a,b), ...)")
    names = [d.name for d in distributions]
    twice = [n for n in names if names.count(n) > 1]
    if twice:
        raise UsageError(f"--dist {twice[0]}: the variable is given twice")
    points = unit_sample(count, len(distributions), seed, lhs)
    columns = [d.ppf(points[:, k]) for k, d in enumerate(distributions)]
    return [dict(zip(names, row)) for row in zip(*columns)]


# -- combining, checking, identifying -------------------------------------------------

def combine(sources: Sequence[Sequence[tuple[str, dict[str, str]]]],
            common: Sequence[tuple[str, str]] = ()) -> list[Case]:
    """The product of the case sources (each a list of (origin, values)); a variable in
    two sources is a UsageError. ``common`` (the ``--set`` values) come first in each
    case's overrides so that a case's own value wins."""
    seen: dict[str, str] = {}
    for source in sources:
        names = {n for _, values in source for n in values}
        for name in names:
            if name in seen:
                raise UsageError(f"{name}: varied by two case sources ({seen[name]} and "
                                 f"{source[0][0].split(':')[0] if source else '?'})")
        for name in names:
            seen[name] = source[0][0].split(":")[0] if source else "?"
    cases: list[Case] = []
    for index, combo in enumerate(itertools.product(*sources) if sources else [()]):
        overrides: list[tuple[str, str]] = list(common)
        origins = []
        for origin, values in combo:
            overrides += values.items()
            if origin not in origins:
                origins.append(origin)
        cases.append(Case(index, tuple(overrides), ", ".join(origins) or "common"))
    return cases


def build_cases(*, grid: Sequence[str] = (), cases_file: Path | str | None = None,
                case_rows: Sequence[tuple[str, dict[str, str]]] | None = None,
                sample_count: int | None = None, distributions: Sequence[str] = (),
                seed: int | None = None, lhs: bool = False,
                common: Sequence[tuple[str, str]] = (),
                max_cases: int = MAX_CASES) -> list[Case]:
    """Every case of a sweep from the command-line forms (see the module docstring);
    more than ``max_cases`` in all are refused before the product is built."""
    if isinstance(max_cases, bool) or not isinstance(max_cases, (int, np.integer)) \
            or max_cases < 1:
        raise UsageError(f"--max-cases {max_cases!r}: must be a whole number of at least 1")
    sources: list[list[tuple[str, dict[str, str]]]] = []
    if cases_file is not None:
        sources.append(read_cases(cases_file, max_cases))
    if case_rows is not None:
        sources.append(list(case_rows))
    if grid:
        sources.append([("grid", values) for values in grid_cases(grid, max_cases)])
    parsed = [parse_distribution(spec) for spec in distributions]
    if sample_count is not None:
        drawn = sample(sample_count, parsed, 0 if seed is None else seed, lhs, max_cases)
        sources.append([(f"sample {k}", values) for k, values in enumerate(drawn)])
    elif parsed:
        raise UsageError("--dist needs --sample N (the number of cases to draw)")
    elif lhs:
        raise UsageError("--lhs needs --sample N")
    common_names = {name for name, _ in common}
    for source in sources:
        for name in {n for _, values in source for n in values} & common_names:
            raise UsageError(f"--set {name}: the variable is also varied by the sweep")
    count = math.prod(len(source) for source in sources)
    if count > max_cases:
        sizes = " x ".join(str(len(source)) for source in sources)
        raise _too_many(count, max_cases, f"the sweep ({sizes} cases of its sources)")
    return combine(sources, common)


def check_cases(cases: Sequence[Case], system: Any) -> None:
    """Refuse (UsageError, one line naming the case and the variable) any case whose
    values ``--set`` would refuse: unknown or unsettable variable, wrong type, unit or
    declared range. ``system`` is the sweep's system assembled with its common values.

    The values of each distinct (variable, text) pair are checked once, with the very
    code that checks ``--set`` (:func:`orchestrator.system.assemble`'s binding step).
    """
    from .ssp import ParameterBindingDecl, ParameterValue
    from .system import bind_values

    checked: dict[tuple[str, str], str | None] = {}
    for case in cases:
        for name, text in case.overrides:
            key = (name, text)
            if key not in checked:
                problems: list[str] = []
                origin = f"{name}={text}"
                value = ParameterValue(name, "text", text, None, origin)
                bind_values(system.description, system.components,
                             [(None, ParameterBindingDecl(origin, [value]))], problems)
                checked[key] = problems[0] if problems else None
            if checked[key] is not None:
                raise UsageError(f"{case.label()}: {checked[key]}")


def case_id(inputs: Mapping[str, Any], overrides: Iterable[tuple[str, str]]) -> str:
    """The case's identity: SHA-256 (first :data:`CASE_ID_LENGTH` hex digits) of the
    resolved inputs (``inputs``: file digests, stop time, step size, algorithm, ...)
    and every override as text, in the order applied."""
    text = json.dumps({"inputs": dict(inputs), "overrides": [list(p) for p in overrides]},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:CASE_ID_LENGTH]
