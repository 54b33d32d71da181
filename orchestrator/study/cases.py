"""The cases of a sweep: grids, case files and random samples, checked and identified.

A *case* is a set of ``INSTANCE.VARIABLE=TEXT`` overrides applied after the sweep's
common ``--set`` values, exactly like ``--set`` (the text is parsed by the variable's
FMI type, units and declared ranges are checked by the same code). Cases come from

* grids (:func:`parse_axis`): ``--grid NAME=v1,v2,...`` or ``--grid NAME=start:stop:count``
  (``count`` evenly spaced values, both ends included), repeatable, full factorial. One
  ``--grid`` is one axis: ``--grid A,B=v1,v2`` sets A and B to the same value (linked
  drives), ``--grid 'A=1,2; B=3,4'`` steps A and B together (zipped: A=1 with B=3, A=2
  with B=4);
* a case file (:func:`read_cases`): a CSV with one case a row and the variable names as
  its header;
* a random sample (:mod:`orchestrator.study.sampling`): ``N`` cases drawn from one
  distribution per variable, independently (Monte Carlo) or by Latin hypercube, from a
  seed: the same seed gives the same cases.

When several sources are given their cases are combined as a product (each case-file
row with each grid point with each sample), so a grid over plan orders and a sample
over uncertain parameters give every sample for every order.

A name without a dot (``T``, ``label``) is a *case value* of the sweep's own: a column of
the case table, set on no variable. Derived values (:func:`parse_derivation`,
``--derive NAME=TEMPLATE`` or a ``#derive`` line of a case file) compute a variable's
text from a case's values: ``--grid T=1:4:7 --derive 'plan.times=0 {T}'`` sweeps
a segment duration, ``{...}`` holding arithmetic (``+ - * /``, parentheses, numbers) on
case values and the case's ``INSTANCE.VARIABLE`` values.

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
import dataclasses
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

from ..errors import UsageError, did_you_mean, one_line
from ..settings import finite_number, is_variable_name
from ..values import parse_decimal, read_text_within

CASE_ID_LENGTH = 16
"""Hex digits of the SHA-256 kept as a case id (64 bits: no collision in any sweep)."""
MAX_CASES = 100_000
"""Cases a sweep may have unless the caller raises the limit: hours of runs of a
second each on 2 workers, and a few hundred MB of case table and run records."""
MAX_CASE_FILE_BYTES = 64 << 20
"""Bytes [B] a case file may hold (64 MiB: far more rows than :data:`MAX_CASES`)."""
_LABEL = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
DERIVED_DIGITS = 15
"""Significant digits of a derived number written into its text (``{T/3}`` with T = 1
gives ``0.333333333333333``): enough for any physical parameter, without the noise
digits of binary rounding (``0.1 + 0.2``)."""
_RANGE = re.compile(r"^\s*([^:]+):([^:]+):([^:]+)\s*$")


@dataclass(frozen=True)
class Case:
    """One case of a sweep.

    Attributes
    ----------
    index : int
        Position in the sweep, from 0.
    overrides : tuple of (name, text)
        ``INSTANCE.VARIABLE`` and its value as ``--set`` would take it (derived values
        last).
    origin : str
        Where the case comes from, for messages (``grid``, ``cases.csv:4``, ``sample``).
    labels : tuple of (name, text)
        The case's own values (names without a dot): table columns, set on nothing.
    """

    index: int
    overrides: tuple[tuple[str, str], ...]
    origin: str = "grid"
    labels: tuple[tuple[str, str], ...] = ()

    @property
    def values(self) -> dict[str, str]:
        """Every value of the case by name: its overrides and its own case values."""
        return dict(self.overrides) | dict(self.labels)

    def label(self) -> str:
        """``case 3 (cases.csv:5)`` for messages."""
        return f"case {self.index} ({self.origin})"


def check_name(name: str, where: str, labels: bool = False) -> str:
    """``name`` stripped; INSTANCE.VARIABLE, or (``labels``) a case value's name."""
    name = name.strip()
    if labels and _LABEL.fullmatch(name):
        return name
    if not is_variable_name(name):
        also = " or a case value's name (letters, digits, '_')" if labels else ""
        raise UsageError(f"{where}: {name!r} is not INSTANCE.VARIABLE{also}")
    return name


def is_label(name: str) -> bool:
    """Whether ``name`` is a case value of the sweep's own (no dot), not a variable."""
    return "." not in name


def _split_names(text: str) -> list[str]:
    """``A,B`` -> [A, B]; a comma inside brackets (``x[1,2]``) belongs to its name."""
    names, depth, start = [], 0, 0
    for index, char in enumerate(text):
        if char == "[":
            depth += 1
        elif char == "]":
            depth = max(depth - 1, 0)
        elif char == "," and depth == 0:
            names.append(text[start:index])
            start = index + 1
    return [*names, text[start:]]


def value_text(value: Any) -> str:
    """A value as the text ``--set`` takes (floats round-trip exactly)."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def parsed_number(text: str, where: str) -> float:
    try:
        return finite_number(text)
    except ValueError as error:
        raise UsageError(f"{where}: {text.strip()!r} {error}") from None


def too_many(count: int, limit: int, what: str) -> UsageError:
    return UsageError(f"{what}: {count} cases, more than the {limit} a sweep may have "
                      "(--max-cases N raises the limit)")


def parse_grid(spec: str, where: str = "--grid", limit: int = MAX_CASES,
               labels: bool = False) -> tuple[str, list[str]]:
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
    name = check_name(name, f"{where} {spec!r}", labels)
    here = f"{where} {name}"
    match = _RANGE.match(rest)
    if match:
        start, stop = (parsed_number(match[k], here) for k in (1, 2))
        try:
            count = int(match[3])
        except ValueError:
            raise UsageError(f"{here}: count {match[3].strip()!r} of start:stop:count is "
                             "not a whole number") from None
        if count < 1:
            raise UsageError(f"{here}: count {count} of start:stop:count must be at least 1")
        if count > limit:
            raise too_many(count, limit, here)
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


def parse_axis(spec: str, where: str = "--grid", limit: int = MAX_CASES
               ) -> list[dict[str, str]]:
    """One grid axis -> its points (name -> value text), in order.

    ``NAME=VALUES`` as :func:`parse_grid`; ``A,B=VALUES`` gives A and B the same value
    at every point (linked); ``A=VALUES; B=VALUES`` steps A and B together (zipped: the
    parts need the same number of values). Names are INSTANCE.VARIABLE or case values
    (:func:`is_label`).
    """
    points: list[dict[str, str]] | None = None
    seen: set[str] = set()
    for part in spec.split(";"):
        left, sep, rest = part.partition("=")
        if not sep:
            raise UsageError(f"{where} {spec!r}: expected INSTANCE.VARIABLE=v1,v2,... or "
                             "INSTANCE.VARIABLE=start:stop:count")
        names = [check_name(n, f"{where} {spec!r}", labels=True)
                 for n in _split_names(left)]
        for name in names:
            if name in seen:
                raise UsageError(f"{where} {name}: the variable is given twice in {spec!r}")
            seen.add(name)
        _, values = parse_grid(f"{names[0]}={rest}", where, limit, labels=True)
        if points is None:
            points = [{} for _ in values]
        elif len(values) != len(points):
            raise UsageError(f"{where} {spec!r}: zipped parts need as many values each "
                             f"({len(points)} for the first, {len(values)} for "
                             f"{', '.join(names)})")
        for point, value in zip(points, values):
            point.update(dict.fromkeys(names, value))
    assert points is not None  # str.split gives at least one part
    return points


def grid_cases(specs: Sequence[str], limit: int = MAX_CASES) -> list[dict[str, str]]:
    """The full-factorial product of ``--grid`` axes (:func:`parse_axis`), the last
    varying fastest; more than ``limit`` points are refused before the product is
    built."""
    axes: list[list[dict[str, str]]] = []
    for spec in specs:
        points = parse_axis(spec, limit=limit)
        for name in points[0]:
            if any(name in other[0] for other in axes):
                raise UsageError(f"--grid {name}: the variable is given twice")
        axes.append(points)
    if not axes:
        return [{}]
    count = math.prod(len(points) for points in axes)
    if count > limit:
        sizes = " x ".join(str(len(points)) for points in axes)
        raise too_many(count, limit, f"--grid ({sizes} values)")
    return [{k: v for point in combo for k, v in point.items()}
            for combo in itertools.product(*axes)]


def read_cases(path: Path | str, limit: int = MAX_CASES
               ) -> list[tuple[str, dict[str, str]]]:
    """The rows of a case file (:func:`read_case_file`), (``FILE:LINE``, values) each."""
    return read_case_file(path, limit)[0]


def _case_file_lines(path: Path) -> list[str]:
    """The lines of a case file, read within :data:`MAX_CASE_FILE_BYTES`."""
    try:
        text = read_text_within(path, MAX_CASE_FILE_BYTES, f"--cases {path}")
    except FileNotFoundError:
        raise UsageError(f"--cases {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise UsageError(f"--cases {path}: cannot be read: {one_line(err)}") from None
    except ValueError as err:  # larger than the limit
        raise UsageError(str(err)) from None
    return text.splitlines()


def _derivation_lines(lines: list[str], path: Path) -> list[Derivation]:
    """The ``#derive`` lines of a case file, parsed; every comment line is blanked in
    ``lines`` (it stays, so line numbers do)."""
    derivations: list[Derivation] = []
    for number, line in enumerate(lines, start=1):
        if line.startswith("#"):
            directive = line[1:].strip()
            if directive.split(None, 1)[:1] == ["derive"]:
                derivations.append(parse_derivation(directive[len("derive"):].strip(),
                                                    f"{path}:{number}"))
            lines[number - 1] = ""
    return derivations


def read_case_file(path: Path | str, limit: int = MAX_CASES
                   ) -> tuple[list[tuple[str, dict[str, str]]], list[Derivation]]:
    """A case file: CSV, header of ``INSTANCE.VARIABLE`` names (or case values' names,
    :func:`is_label`), one case a row.

    A line starting with ``#`` is a comment, except ``#derive NAME = TEMPLATE``, which
    declares a derived value (:func:`parse_derivation`) for every row. Blank lines are
    skipped. A malformed row, an empty cell or a bad header name is a one-line
    UsageError naming ``FILE:LINE``; so are a file of more than
    :data:`MAX_CASE_FILE_BYTES` and more than ``limit`` rows.

    Returns
    -------
    rows : list of (str, dict)
        (``FILE:LINE``, name -> value text) per case.
    derivations : list of Derivation
        The file's ``#derive`` lines, in order.
    """
    path = Path(path)
    lines = _case_file_lines(path)
    derivations = _derivation_lines(lines, path)
    reader = csv.reader(lines)
    header: list[str] | None = None
    cases: list[tuple[str, dict[str, str]]] = []
    try:
        for row in reader:
            line = reader.line_num
            if not any(cell.strip() for cell in row):
                continue
            where = f"{path}:{line}"
            if header is None:
                header = [check_name(cell, where, labels=True) for cell in row]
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
                raise too_many(limit + 1, limit, f"--cases {path} (at line {line})")
            cases.append((where, dict(zip(header, cells))))
    except csv.Error as err:
        raise UsageError(f"{path}:{reader.line_num}: {one_line(err)}") from None
    if header is None:
        raise UsageError(f"--cases {path}: empty file (expected a header of "
                         "INSTANCE.VARIABLE names)")
    if not cases:
        raise UsageError(f"--cases {path}: a header but no case")
    return cases, derivations


# -- derived values ---------------------------------------------------------------------

_PLACEHOLDER = re.compile(r"\{\{|\}\}|\{([^{}]*)\}|[{}]")


@dataclass(frozen=True)
class Derivation:
    """A derived value: variable ``name`` gets ``template`` with each ``{EXPR}``
    replaced by the expression's value on the case (``{{`` and ``}}`` are braces).

    Attributes
    ----------
    name : str
        The ``INSTANCE.VARIABLE`` set.
    template : str
        Its text, e.g. ``0 {T} {T + 5}``.
    source : str
        Where it was declared (``--derive``, ``cases.csv:1``), for messages.
    """

    name: str
    template: str
    source: str = "--derive"
    parts: tuple[Any, ...] = field(default=(), compare=False, repr=False)

    def reads(self) -> list[str]:
        """The names the template's expressions read, in order of appearance."""
        from .metrics import arithmetic_names

        found: list[str] = []
        for part in self.parts:
            if not isinstance(part, str):
                found += [n for n in arithmetic_names(part[1]) if n not in found]
        return found

    def text(self, values: Mapping[str, str], case: str) -> str:
        """The value text on a case whose values (name -> text) are ``values``."""
        from .metrics import arithmetic_value

        numbers: dict[str, float] = {}
        for name in self.reads():
            if name not in values:
                raise UsageError(f"{self.source} {self.name}: {case} has no value "
                                 f"'{name}'{did_you_mean(name, values)}")
            try:
                numbers[name] = parse_decimal(values[name])
            except ValueError:
                raise UsageError(f"{self.source} {self.name}: '{name}' of {case} is "
                                 f"{values[name]!r}, not a number") from None
        out = []
        for part in self.parts:
            if isinstance(part, str):
                out.append(part)
                continue
            value = arithmetic_value(part[1], numbers)
            if not math.isfinite(value):
                raise UsageError(f"{self.source} {self.name}: {{{part[0]}}} is {value!r} "
                                 f"on {case}")
            out.append(format(value, f".{DERIVED_DIGITS}g"))
        return "".join(out)


def parse_derivation(spec: str, where: str = "--derive") -> Derivation:
    """``INSTANCE.VARIABLE=TEMPLATE`` -> :class:`Derivation` (see the module docstring).

    Raises
    ------
    UsageError
        Not ``NAME=TEMPLATE``, a name that is no ``INSTANCE.VARIABLE``, an unbalanced
        brace, an empty or non-arithmetic ``{...}``: one line naming ``where``.
    """
    from .metrics import parse_arithmetic

    name, sep, template = spec.partition("=")
    if not sep:
        raise UsageError(f"{where} {spec!r}: expected INSTANCE.VARIABLE=TEMPLATE, e.g. "
                         "'plan.times=0 {T}'")
    name = check_name(name, f"{where} {spec!r}")
    template = template.strip()
    here = f"{where} {name}"
    parts: list[Any] = []
    position = 0
    for match in _PLACEHOLDER.finditer(template):
        parts.append(template[position:match.start()])
        position = match.end()
        token = match[0]
        if token in ("{{", "}}"):
            parts.append(token[0])
        elif match[1] is None:
            raise UsageError(f"{here}: unbalanced '{token}' at character "
                             f"{match.start() + 1} of {template!r} (a brace is written "
                             "{{ or }})")
        else:
            expression = match[1].strip()
            tree = parse_arithmetic(expression, lambda problem, e=expression: UsageError(
                f"{here}: {{{e}}}: {problem}"))
            parts.append((expression, tree))
    parts.append(template[position:])
    if not any(not isinstance(p, str) for p in parts):
        raise UsageError(f"{here}: {template!r} has no {{...}}: a fixed value is "
                         "given with --set")
    return Derivation(name, template, where, tuple(p for p in parts if p != ""))


def derive(cases: Sequence[Case], derivations: Sequence[Derivation],
           common: Sequence[tuple[str, str]] = ()) -> list[Case]:
    """``cases`` with the derived values appended to their overrides, in the order of
    ``derivations`` (a derivation may read an earlier one). A derived variable that a
    source varies or ``--set`` sets, or one derived twice, is refused."""
    if not derivations:
        return list(cases)
    common_names = {name for name, _ in common}
    seen: set[str] = set()
    for derivation in derivations:
        if derivation.name in seen:
            raise UsageError(f"{derivation.source} {derivation.name}: derived twice")
        if derivation.name in common_names:
            raise UsageError(f"{derivation.source} {derivation.name}: also set by --set")
        seen.add(derivation.name)
    out = []
    for case in cases:
        values = dict(common) | case.values
        for derivation in derivations:
            if derivation.name in case.values:
                raise UsageError(f"{derivation.source} {derivation.name}: the variable is "
                                 "also varied by the sweep")
        added: list[tuple[str, str]] = []
        for derivation in derivations:
            text = derivation.text(values, case.label())
            added.append((derivation.name, text))
            values[derivation.name] = text
        out.append(dataclasses.replace(case, overrides=(*case.overrides, *added)))
    return out


# -- random samples ---------------------------------------------------------------------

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
        labels: list[tuple[str, str]] = []
        origins = []
        for origin, values in combo:
            for item in values.items():
                (labels if is_label(item[0]) else overrides).append(item)
            if origin not in origins:
                origins.append(origin)
        cases.append(Case(index, tuple(overrides), ", ".join(origins) or "common",
                          tuple(labels)))
    return cases


def build_cases(*, grid: Sequence[str] = (), cases_file: Path | str | None = None,
                case_rows: Sequence[tuple[str, dict[str, str]]] | None = None,
                sample_count: int | None = None, distributions: Sequence[str] = (),
                seed: int | None = None, lhs: bool = False,
                common: Sequence[tuple[str, str]] = (),
                derivations: Sequence[str | Derivation] = (),
                max_cases: int = MAX_CASES) -> list[Case]:
    """Every case of a sweep from the command-line forms (see the module docstring);
    more than ``max_cases`` in all are refused before the product is built.
    ``derivations`` (``--derive`` specs) apply after a case file's ``#derive`` lines."""
    if isinstance(max_cases, bool) or not isinstance(max_cases, (int, np.integer)) \
            or max_cases < 1:
        raise UsageError(f"--max-cases {max_cases!r}: must be a whole number of at least 1")
    sources: list[list[tuple[str, dict[str, str]]]] = []
    declared: list[Derivation] = []
    if cases_file is not None:
        rows, declared = read_case_file(cases_file, max_cases)
        sources.append(rows)
    declared += [d if isinstance(d, Derivation) else parse_derivation(d)
                 for d in derivations]
    if case_rows is not None:
        sources.append(list(case_rows))
    if grid:
        sources.append([("grid", values) for values in grid_cases(grid, max_cases)])
    from .sampling import parse_distribution, sample  # it builds on this module's checks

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
        raise too_many(count, max_cases, f"the sweep ({sizes} cases of its sources)")
    cases = derive(combine(sources, common), declared, common)
    read = {name for d in declared for name in d.reads()}
    for spec in grid:
        names = [n.strip() for part in spec.split(";")
                 for n in _split_names(part.partition("=")[0])]
        for name in names:
            if _LABEL.fullmatch(name) and name not in read:
                # A name without a dot that nothing reads is a typo far more often
                # than a wish for repeated runs.
                raise UsageError(f"--grid {name}: not INSTANCE.VARIABLE, and no --derive "
                                 f"reads it as a case value{did_you_mean(name, read)}")
    return cases


def check_cases(cases: Sequence[Case], system: Any) -> None:
    """Refuse (UsageError, one line naming the case and the variable) any case whose
    values ``--set`` would refuse: unknown or unsettable variable, wrong type, unit or
    declared range. ``system`` is the sweep's system assembled with its common values.

    The values of each distinct (variable, text) pair are checked once, with the very
    code that checks ``--set`` (:func:`orchestrator.system.assemble`'s binding step).
    """
    from ..bindings import bind_values
    from ..ssp.reader import ParameterBindingDecl, ParameterValue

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


def case_id(inputs: Mapping[str, Any], overrides: Iterable[tuple[str, str]],
            labels: Iterable[tuple[str, str]] = ()) -> str:
    """The case's identity: SHA-256 (first :data:`CASE_ID_LENGTH` hex digits) of the
    resolved inputs (``inputs``: file digests, stop time, step size, algorithm, ...)
    and every override as text, in the order applied, and the case's own values
    (``labels``; a case without any has the identity it had before they existed)."""
    content: dict[str, Any] = {"inputs": dict(inputs),
                               "overrides": [list(p) for p in overrides]}
    labels = [list(p) for p in labels]
    if labels:
        content["labels"] = labels
    text = json.dumps(content, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:CASE_ID_LENGTH]
