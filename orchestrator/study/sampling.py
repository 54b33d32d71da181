"""Random cases: the distributions of `--dist` and independent or Latin-hypercube samples
of them (`--sample N`, `--lhs`, `--seed`)."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import UsageError
from .cases import MAX_CASES, check_name, parsed_number, too_many, value_text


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
    name = check_name(name, f"{where} {spec!r}")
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
    args = tuple(parsed_number(p, here) for p in parts)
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
        raise too_many(count, limit, f"--sample {count}")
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
