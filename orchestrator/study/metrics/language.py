"""Summary metrics of a run: a small, safe expression language over its result columns.

A metric is ``NAME=EXPR``: ``EXPR`` reduces the run's time series to one number with a
unit, e.g. ``peak_U=max(abs(drive.U), window=5:10)``. The language, each function's
exact definition and unit, windows, NaN and errors are documented in docs/metrics.md.

Why a hand-written parser rather than ``ast.parse(mode="eval")`` with a whitelist: the
grammar is a dozen rules, and every construct it accepts is written here, so nothing
(attribute access, subscripts, lambdas, comprehensions, calls of arbitrary names) needs to
be refused after the fact; and the notation the metrics need is not Python: a column is
``INSTANCE.VARIABLE`` (a Python attribute access), an instance name may start with a
digit, a window is ``window=5:10`` (a slice outside a subscript is a syntax error in
Python) and a constant may carry a unit, ``24[V]``. Nothing is ever evaluated as code:
the parser builds a tree of the node classes below and the evaluator walks it with numpy.

Signals are the result columns, sampled at the result times and taken as the straight
line between samples (the meaning of a result file). Every elementwise expression is
computed at the samples; reductions integrate, interpolate and find crossings on that
piecewise-linear signal exactly.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import re
from collections.abc import Callable, Collection, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import UsageError, did_you_mean, one_line
from ...values import read_text_within

__all__ = [
    "Metric", "parse_metric", "parse_metrics", "read_metric_file", "evaluate",
    "check_metrics", "result_units", "FUNCTIONS", "MetricSet", "choose_metric_set",
    "fit_to_run", "outside_run",
]

#: Deepest nesting of parentheses and calls accepted (a guard against recursion limits).
MAX_DEPTH = 25
#: Longest expression accepted [characters].
MAX_LENGTH = 4000
#: Largest metric file accepted [B]: room for hundreds of metrics of MAX_LENGTH.
MAX_METRIC_FILE_BYTES = 1 << 20

# --------------------------------------------------------------------------- units
# A unit is a tuple of (symbol, exponent) in order of first appearance, e.g. "N.m/A" ->
# (("N", 1), ("m", 1), ("A", -1)). Units are compared by symbol (so "N.m" equals "m.N",
# but "J" is not "N.m" and "deg" is not "rad": the metric refuses rather than convert).
_UnitTerms = tuple[tuple[str, int], ...]
_FACTOR = re.compile(r"([A-Za-z_%\u00b0\u00b5][A-Za-z_%\u00b0\u00b5]*)(-?\d+)?$")


def _parse_unit(text: str | None) -> _UnitTerms:
    """Symbols and exponents of a unit name in the FMI/Modelica notation.

    ``"m/s2"`` -> m s^-2, ``"kg.m2"`` -> kg m^2, ``"1/s"`` -> s^-1, ``"N.m/(A.s)"``.
    A name that does not follow that notation is one opaque symbol.
    """
    if text is None:
        return ()
    text = text.strip()
    numerator, _, denominator = text.partition("/")
    if denominator.startswith("(") and denominator.endswith(")"):
        denominator = denominator[1:-1]
    terms: dict[str, int] = {}
    for part, sign in ((numerator, 1), (denominator, -1)):
        if part.strip() in ("", "1"):
            continue
        for factor in part.split("."):
            match = _FACTOR.match(factor.strip())
            if match is None:  # also a second "/": "/" is no symbol
                return ((text, 1),)
            exponent = int(match.group(2) or 1) * sign
            terms[match.group(1)] = terms.get(match.group(1), 0) + exponent
    return tuple((k, v) for k, v in terms.items() if v)


def _combine(left: _UnitTerms, right: _UnitTerms, sign: int) -> _UnitTerms:
    terms = dict(left)
    for symbol, exponent in right:
        terms[symbol] = terms.get(symbol, 0) + sign * exponent
    return tuple((k, v) for k, v in terms.items() if v)


def _same_unit(left: _UnitTerms, right: _UnitTerms) -> bool:
    return dict(left) == dict(right)


def _render_unit(terms: _UnitTerms) -> str | None:
    """The unit name of ``terms`` (``None`` for a plain number), e.g. ``"N.m/(A.s)"``."""
    if not terms:
        return None

    def factor(symbol: str, exponent: int) -> str:
        return symbol if exponent == 1 else f"{symbol}{exponent}"

    top = ".".join(factor(s, e) for s, e in terms if e > 0) or "1"
    bottom = [factor(s, -e) for s, e in terms if e < 0]
    if not bottom:
        return top
    if len(bottom) == 1:
        return f"{top}/{bottom[0]}"
    return f"{top}/({'.'.join(bottom)})"


_SECOND: _UnitTerms = (("s", 1),)


@dataclass(frozen=True)
class _Quantity:
    """Static type of an expression: its unit, and whether it is a bare number that
    takes the unit of what it is added to or compared with."""

    unit: _UnitTerms
    adapts: bool = False


# --------------------------------------------------------------------------- tree
@dataclass(frozen=True)
class _Node:
    text: str  # the source text of the node (for messages)


@dataclass(frozen=True)
class _Number(_Node):
    value: float
    unit: _UnitTerms | None  # None: a bare number


@dataclass(frozen=True)
class _Column(_Node):
    name: str  # "time" for the time column


@dataclass(frozen=True)
class _Name(_Node):
    name: str  # a case value of a sweep (derived values only)


@dataclass(frozen=True)
class _Negate(_Node):
    operand: _Node


@dataclass(frozen=True)
class _Arithmetic(_Node):
    operator: str  # + - * /
    left: _Node
    right: _Node


@dataclass(frozen=True)
class _Compare(_Node):
    operator: str  # < <= > >=
    left: _Node
    right: _Node


@dataclass(frozen=True)
class _Logic(_Node):
    operator: str  # and, or, not
    operands: tuple[_Node, ...]


@dataclass(frozen=True)
class _Call(_Node):
    function: str
    arguments: tuple[_Node, ...]
    window: tuple[float | None, float | None] | None = None
    at_time: float | None = None


# Kinds of expressions: a time series, a time series of truth values, one number.
SIGNAL, CONDITION, SCALAR = "signal", "condition", "number"


@dataclass(frozen=True)
class _Function:
    """A function of the language: the kinds of its positional arguments and result."""

    arguments: tuple[str, ...]
    result: str
    window: bool
    summary: str


#: Every function of the language ("value" arguments are a signal or a number).
FUNCTIONS: dict[str, _Function] = {
    "abs": _Function(("value",), SIGNAL, False, "elementwise absolute value, same unit"),
    "max": _Function(("value",), SCALAR, True, "largest value in the window, same unit"),
    "min": _Function(("value",), SCALAR, True, "smallest value in the window, same unit"),
    "range": _Function(("value",), SCALAR, True, "max - min in the window, same unit"),
    "final": _Function(("value",), SCALAR, True, "value at the window's end, same unit"),
    "at": _Function(("value", "time"), SCALAR, False,
                    "value at time t (linear interpolation), same unit"),
    "mean": _Function(("value",), SCALAR, True, "time-weighted mean, same unit"),
    "rms": _Function(("value",), SCALAR, True, "root mean square over time, same unit"),
    "integral": _Function(("value",), SCALAR, True, "integral over time, unit times s"),
    "time_above": _Function(("value", "value"), SCALAR, True,
                            "total time with x > threshold [s]"),
    "duration": _Function(("condition",), SCALAR, True,
                          "total time the condition holds [s]"),
    "first_time": _Function(("condition",), SCALAR, True,
                            "first time the condition holds [s], NaN if never"),
    "settle_time": _Function(("condition",), SCALAR, True,
                             "time from which the condition holds to the window's end [s]"),
}


# --------------------------------------------------------------------------- metric
@dataclass(frozen=True)
class Metric:
    """One parsed ``NAME=EXPR``.

    Attributes
    ----------
    name : str
        The metric's name (a column of the sweep's table).
    expression : str
        The source text of ``EXPR``.
    source : str
        Where it was written: ``--metric`` or ``FILE:LINE`` (named in every message).
    """

    name: str
    expression: str
    source: str = "--metric"
    tree: _Node | None = field(default=None, compare=False, repr=False)

    def columns(self) -> frozenset[str]:
        """The result columns the metric reads (``INSTANCE.VARIABLE``; ``time`` excluded)."""
        found: set[str] = set()
        _walk_columns(self.tree, found)
        found.discard("time")
        return frozenset(found)

    def windows(self) -> list[tuple[float | None, float | None]]:
        """Every time span the metric reads: its windows and its ``at`` times [s]."""
        spans: list[tuple[float | None, float | None]] = []
        _walk_windows(self.tree, spans)
        return spans

    def _fail(self, problem: str) -> UsageError:
        return UsageError(f"{self.source}: metric '{self.name}': {problem}")


def _children(node: _Node | None) -> tuple[_Node, ...]:
    if isinstance(node, _Negate):
        return (node.operand,)
    if isinstance(node, (_Arithmetic, _Compare)):
        return (node.left, node.right)
    if isinstance(node, _Logic):
        return node.operands
    if isinstance(node, _Call):
        return node.arguments
    return ()


def _walk_columns(node: _Node | None, found: set[str]) -> None:
    if isinstance(node, _Column):
        found.add(node.name)
    for child in _children(node):
        _walk_columns(child, found)


def _walk_windows(node: _Node | None, spans: list) -> None:
    if isinstance(node, _Call):
        if node.window is not None:
            spans.append(node.window)
        if node.at_time is not None:
            spans.append((node.at_time, node.at_time))
    for child in _children(node):
        _walk_windows(child, spans)


# --------------------------------------------------------------------------- lexer
_TOKEN = re.compile(r"""
    (?P<space>\s+)
  | (?P<column>(?=[A-Za-z0-9_]*[A-Za-z_])[A-Za-z0-9_]+(?:\.[A-Za-z0-9_]+)+)
  | (?P<number>(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?)
  | (?P<name>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<quoted>'[^']*')
  | (?P<unit>\[[^\]]*\])
  | (?P<op><=|>=|==|!=|\*\*|[-+*/()<>,:=])
""", re.VERBOSE)

_UNIT_TEXT = re.compile(r"[A-Za-z0-9_.%/()\u00b0\u00b5-]+$")

_HINTS = {
    "==": "'==' is not supported (exact equality of samples is meaningless): use <= and >=",
    "!=": "'!=' is not supported: use < or >",
    "**": "powers are not supported: multiply, or use rms()",
    "&": "use 'and' instead of '&'",
    "|": "use 'or' instead of '|'",
    "!": "use 'not' instead of '!'",
}


@dataclass(frozen=True)
class _Token:
    kind: str
    text: str
    position: int  # 0-based character offset in the expression


def _tokenize(expression: str, fail) -> list[_Token]:
    tokens: list[_Token] = []
    position = 0
    while position < len(expression):
        match = _TOKEN.match(expression, position)
        if match is None:
            char = expression[position]
            hint = _HINTS.get(char, f"unexpected character {char!r}")
            raise fail(f"{hint} at character {position + 1} of '{expression}'")
        kind = str(match.lastgroup)
        if kind != "space":
            text = match.group()
            if kind == "op" and text in _HINTS:
                raise fail(f"{_HINTS[text]} at character {position + 1} of '{expression}'")
            tokens.append(_Token(kind, text, position))
        position = match.end()
    tokens.append(_Token("end", "", len(expression)))
    return tokens


# --------------------------------------------------------------------------- parser
class _Parser:
    """Recursive descent over the grammar of docs/metrics.md::

        expr       := or_expr
        or_expr    := and_expr ("or" and_expr)*
        and_expr   := not_expr ("and" not_expr)*
        not_expr   := "not" not_expr | comparison
        comparison := sum (("<" | "<=" | ">" | ">=") sum)?
        sum        := term (("+" | "-") term)*
        term       := unary (("*" | "/") unary)*
        unary      := ("-" | "+") unary | primary
        primary    := NUMBER [UNIT] | COLUMN | "time" | FUNCTION "(" args ")" | "(" expr ")"
        args       := expr ("," expr)* ["," "window" "=" [NUMBER] ":" [NUMBER]]
    """

    def __init__(self, expression: str, fail,
                 names: Callable[[str], _Node | None] | None = None) -> None:
        self.expression = expression
        self.fail = fail
        self.names = names  # a bare name -> its node (None: not a name of this context)
        self.tokens = _tokenize(expression, fail)
        self.index = 0
        self.depth = 0

    # helpers
    def peek(self, offset: int = 0) -> _Token:
        return self.tokens[min(self.index + offset, len(self.tokens) - 1)]

    def advance(self) -> _Token:
        token = self.tokens[self.index]
        self.index += 1
        return token

    def accept(self, *texts: str) -> _Token | None:
        token = self.peek()
        if token.kind in ("op", "name") and token.text in texts:
            return self.advance()
        return None

    def error(self, token: _Token, problem: str) -> UsageError:
        where = ("at the end" if token.kind == "end"
                 else f"'{token.text}' at character {token.position + 1}")
        return self.fail(f"{problem}: {where} of '{self.expression}'")

    def expect(self, text: str, problem: str) -> _Token:
        token = self.accept(text)
        if token is None:
            raise self.error(self.peek(), problem)
        return token

    def text_from(self, start: int) -> str:
        end = self.tokens[self.index - 1]
        return self.expression[start:end.position + len(end.text)]

    # grammar
    def parse(self) -> _Node:
        node = self.expr()
        token = self.peek()
        if token.kind != "end":
            raise self.error(token, "unexpected text after the expression")
        return node

    @contextlib.contextmanager
    def nested(self) -> Iterator[None]:
        """One level deeper for what is parsed inside (bounded by MAX_DEPTH)."""
        if self.depth == MAX_DEPTH:
            raise self.error(self.peek(), f"nested deeper than {MAX_DEPTH} levels")
        self.depth += 1
        try:
            yield
        finally:
            self.depth -= 1

    def expr(self) -> _Node:
        with self.nested():
            return self.or_expr()

    def or_expr(self) -> _Node:
        start = self.peek().position
        operands = [self.and_expr()]
        while self.accept("or"):
            operands.append(self.and_expr())
        if len(operands) == 1:
            return operands[0]
        return self.logic("or", operands, start)

    def and_expr(self) -> _Node:
        start = self.peek().position
        operands = [self.not_expr()]
        while self.accept("and"):
            operands.append(self.not_expr())
        if len(operands) == 1:
            return operands[0]
        return self.logic("and", operands, start)

    def logic(self, operator: str, operands: list[_Node], start: int) -> _Node:
        text = self.text_from(start)
        for operand in operands:
            if _kind(operand) != CONDITION:
                raise self.fail(f"'{operator}' needs conditions (comparisons), "
                                f"not '{operand.text}'")
        return _Logic(text, operator, tuple(operands))

    def not_expr(self) -> _Node:
        start = self.peek().position
        if self.accept("not"):
            with self.nested():
                operand = self.not_expr()
            if _kind(operand) != CONDITION:
                raise self.fail(f"'not' needs a condition (comparison), not '{operand.text}'")
            return _Logic(self.text_from(start), "not", (operand,))
        return self.comparison()

    def comparison(self) -> _Node:
        start = self.peek().position
        left = self.sum()
        token = self.accept("<", "<=", ">", ">=")
        if token is None:
            return left
        right = self.sum()
        node = _Compare(self.text_from(start), token.text, left, right)
        for side in (left, right):
            if _kind(side) == CONDITION:
                raise self.fail(f"comparison '{node.text}' compares a condition")
        if self.peek().text in ("<", "<=", ">", ">="):
            raise self.error(self.peek(), "chained comparisons are not supported "
                             "(write 'a < b and b < c')")
        return node

    def sum(self) -> _Node:
        start = self.peek().position
        node = self.term()
        with contextlib.ExitStack() as levels:  # each operator of a chain is a level
            while (token := self.accept("+", "-")) is not None:
                levels.enter_context(self.nested())
                right = self.term()
                node = self.arithmetic(token.text, node, right, start)
        return node

    def term(self) -> _Node:
        start = self.peek().position
        node = self.unary()
        with contextlib.ExitStack() as levels:
            while (token := self.accept("*", "/")) is not None:
                levels.enter_context(self.nested())
                right = self.unary()
                node = self.arithmetic(token.text, node, right, start)
        return node

    def arithmetic(self, operator: str, left: _Node, right: _Node, start: int) -> _Node:
        node = _Arithmetic(self.text_from(start), operator, left, right)
        for side in (left, right):
            if _kind(side) == CONDITION:
                raise self.fail(f"'{operator}' needs numbers, not the condition '{side.text}'")
        return node

    def unary(self) -> _Node:
        start = self.peek().position
        sign = self.accept("+", "-")
        if sign is not None:
            with self.nested():
                operand = self.unary()
            if sign.text == "+":
                return operand
            if _kind(operand) == CONDITION:
                raise self.fail(f"'-' needs a number, not the condition '{operand.text}'")
            if isinstance(operand, _Number):
                return _Number(self.text_from(start), -operand.value, operand.unit)
            return _Negate(self.text_from(start), operand)
        return self.primary()

    def primary(self) -> _Node:
        token = self.peek()
        if token.kind == "number":
            self.advance()
            unit: _UnitTerms | None = None
            if self.peek().kind == "unit":
                unit = self.unit(self.advance())
            return _Number(self.text_from(token.position), float(token.text), unit)
        if token.kind == "unit":
            raise self.error(token, "a unit in brackets must follow a number")
        if token.kind in ("column", "quoted"):
            self.advance()
            name = token.text[1:-1] if token.kind == "quoted" else token.text
            if not name:
                raise self.error(token, "empty column name")
            self.reject_postfix()
            return _Column(token.text, name)
        if token.kind == "name":
            if token.text == "time":
                self.advance()
                self.reject_postfix()
                return _Column(token.text, "time")
            if self.peek(1).text == "(":
                return self.call()
            if token.text in ("and", "or", "not", "window"):
                raise self.error(token, f"'{token.text}' is misplaced")
            node = self.names(token.text) if self.names is not None else None
            if node is not None:
                self.advance()
                self.reject_postfix()
                return node
            raise self.error(token, f"unknown name '{token.text}' (a column is written "
                             "INSTANCE.VARIABLE, a function as NAME(...))")
        if self.accept("("):
            node = self.expr()
            self.expect(")", "expected ')'")
            return node
        if token.kind == "end":
            raise self.error(token, "the expression is incomplete")
        raise self.error(token, "expected a number, a column, a function or '('")

    def unit(self, token: _Token) -> _UnitTerms:
        text = token.text[1:-1].strip()
        if not _UNIT_TEXT.match(text):
            raise self.error(token, "a unit is written like [V], [N.m/A] or [rad/s2]")
        return _parse_unit(text)

    def reject_postfix(self) -> None:
        token = self.peek()
        if token.kind == "unit" or token.text == "(":
            raise self.error(token, "a column cannot be subscripted or called")

    def call(self) -> _Node:
        name_token = self.advance()
        name = name_token.text
        function = FUNCTIONS.get(name)
        if function is None:
            known = ", ".join(sorted(FUNCTIONS))
            raise self.error(name_token, f"unknown function '{name}' (known: {known})")
        self.advance()  # "("
        arguments: list[_Node] = []
        window: tuple[float | None, float | None] | None = None
        while True:
            if self.peek().text == ")" and not arguments:
                break
            if self.peek().kind == "name" and self.peek().text == "window" \
                    and self.peek(1).text == "=":
                window = self.window(name, function)
                break
            arguments.append(self.expr())
            if not self.accept(","):
                break
        self.expect(")", f"expected ')' closing {name}(")
        text = self.text_from(name_token.position)
        expected = len(function.arguments)
        if len(arguments) != expected:
            raise self.fail(f"{name}() takes {expected} argument{'s' * (expected > 1)}"
                            f"{' and an optional window=' if function.window else ''}, "
                            f"got {len(arguments)} in '{text}'")
        for index, wanted in enumerate(function.arguments):
            argument = arguments[index]
            kind = _kind(argument)
            if wanted == "condition" and kind != CONDITION:
                raise self.fail(f"{name}() takes a condition (a comparison such as "
                                f"'x < 1'), not '{argument.text}'")
            if wanted == "value" and kind == CONDITION:
                raise self.fail(f"{name}() takes a signal or a number, not the condition "
                                f"'{argument.text}'")
            if wanted == "time":
                if not isinstance(argument, _Number) or argument.unit not in (None, _SECOND):
                    raise self.fail(f"{name}(): the time must be a number of seconds "
                                    f"(such as 2.5 or 2.5[s]), not '{argument.text}'")
        if name == "time_above":
            # time_above(x, threshold) is the duration of x > threshold.
            condition = _Compare(text, ">", arguments[0], arguments[1])
            return _Call(text, "duration", (condition,), window)
        if name == "at":
            at_time = arguments[1]
            assert isinstance(at_time, _Number)
            return _Call(text, name, (arguments[0],), None, at_time.value)
        return _Call(text, name, tuple(arguments), window)

    def window(self, name: str, function: _Function) -> tuple[float | None, float | None]:
        start_token = self.advance()  # "window"
        self.advance()  # "="
        if not function.window:
            raise self.error(start_token, f"{name}() takes no window")
        start = self.bound()
        self.expect(":", "expected ':' in window=START:END")
        end = self.bound()
        if start is not None and end is not None and not start < end:
            raise self.fail(f"window={start:g}:{end:g} of {name}() is empty "
                            "(START must be less than END)")
        return start, end

    def bound(self) -> float | None:
        token = self.peek()
        sign = 1.0
        if token.text in ("+", "-"):
            sign = -1.0 if token.text == "-" else 1.0
            self.advance()
            token = self.peek()
        if token.kind == "number":
            self.advance()
            if self.peek().kind == "unit":
                unit_token = self.advance()
                if self.unit(unit_token) != _SECOND:
                    raise self.error(unit_token, "a window is in seconds")
            return sign * float(token.text)
        if token.text in (":", ")") and sign == 1.0:
            return None
        raise self.error(token, "a window bound must be a number of seconds")


def _kind(node: _Node) -> str:
    if isinstance(node, (_Compare, _Logic)):
        return CONDITION
    if isinstance(node, (_Number, _Name)):
        return SCALAR
    if isinstance(node, _Column):
        return SIGNAL
    if isinstance(node, _Call):
        return FUNCTIONS[node.function].result if node.function != "abs" \
            else _kind(node.arguments[0])
    return SCALAR if all(_kind(c) == SCALAR for c in _children(node)) else SIGNAL


# --------------------------------------------------------------------------- parsing API
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*$")


def _parse(name: str, expression: str, source: str) -> Metric:
    metric = Metric(name, expression, source)  # the name is checked by parse_metric
    if not expression:
        raise metric._fail("the expression is empty")
    if len(expression) > MAX_LENGTH:
        raise metric._fail(f"the expression is longer than {MAX_LENGTH} characters")
    tree = _Parser(expression, metric._fail).parse()
    if _kind(tree) != SCALAR:
        raise metric._fail(f"'{expression}' is a {_kind(tree)} over time, not one number: "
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


# --------------------------------------------------------------------------- units check
def _quantity(metric: Metric, node: _Node, units: Mapping[str, str | None]) -> _Quantity:
    """Unit of ``node`` given the column units; incompatible units raise UsageError."""
    if isinstance(node, _Number):
        return _Quantity(node.unit or (), adapts=node.unit is None)
    if isinstance(node, _Name):
        return _Quantity((), adapts=True)
    if isinstance(node, _Column):
        return _Quantity(_SECOND if node.name == "time" else _parse_unit(units.get(node.name)))
    if isinstance(node, _Negate):
        return _quantity(metric, node.operand, units)
    if isinstance(node, (_Arithmetic, _Compare)):
        left = _quantity(metric, node.left, units)
        right = _quantity(metric, node.right, units)
        if isinstance(node, _Arithmetic) and node.operator in ("*", "/"):
            sign = 1 if node.operator == "*" else -1
            return _Quantity(_combine(left.unit, right.unit, sign), left.adapts and right.adapts)
        if left.adapts:
            return right
        if right.adapts or _same_unit(left.unit, right.unit):
            return left
        what = "compares" if isinstance(node, _Compare) else "adds or subtracts"
        raise metric._fail(
            f"'{node.text}' {what} {_render_unit(left.unit) or 'a plain number'} "
            f"('{node.left.text}') and {_render_unit(right.unit) or 'a plain number'} "
            f"('{node.right.text}')")
    if isinstance(node, _Logic):
        for operand in node.operands:
            _quantity(metric, operand, units)
        return _Quantity(())
    if isinstance(node, _Call):
        inner = [_quantity(metric, argument, units) for argument in node.arguments]
        if node.function in ("duration", "first_time", "settle_time"):
            return _Quantity(_SECOND)
        if node.function == "integral":
            return _Quantity(_combine(inner[0].unit, _SECOND, 1))
        # abs, max, min, range, final, at, mean, rms: the argument's unit (a bare
        # number stays bare: max(3) + x has the unit of x).
        return inner[0]
    raise TypeError(f"unknown node {node!r}")  # pragma: no cover - the parser makes no other


def result_units(metrics: Sequence[Metric], units: Mapping[str, str | None]
                 ) -> dict[str, str | None]:
    """Unit of each metric's value (``None``: a plain number) given the column units."""
    return {m.name: _render_unit(_quantity(m, m.tree, units).unit) for m in metrics}


def check_metrics(metrics: Sequence[Metric], available_columns: Mapping[str, str | None], *,
                  start_time: float | None = None, stop_time: float | None = None,
                  text_columns: Collection[str] = ()) -> None:
    """Check metrics against a system's result columns before a sweep starts.

    Parameters
    ----------
    metrics : sequence of Metric
    available_columns : mapping
        Result column (``INSTANCE.VARIABLE``) -> its unit (``None`` without one).
    start_time, stop_time : float, optional
        The run's time span [s]; when given, a window or ``at`` time outside it is an
        error here (otherwise the metric is NaN in each case, with a note).
    text_columns : collection of str
        The columns of ``available_columns`` that hold text (FMI String outputs): a
        metric computes with numbers, so reading one is an error here rather than in
        every case.

    Raises
    ------
    UsageError
        An unknown column or one of text, incompatible units, a window outside the run:
        one line naming the source, the metric and the column or part.
    """
    for metric in metrics:
        for column in sorted(metric.columns()):
            if column not in available_columns:
                hint = did_you_mean(column, available_columns)
                raise metric._fail(f"unknown column '{column}'{hint}")
            if column in text_columns:
                raise metric._fail(f"column '{column}' holds text (an FMI String output); "
                                   "a metric computes with numbers")
        _quantity(metric, metric.tree, available_columns)
        bound = outside_run(metric, start_time, stop_time)
        if bound is not None:
            raise metric._fail(f"time {bound:g} s is outside the run "
                               f"({_fmt(start_time)} to {_fmt(stop_time)} s)")


def outside_run(metric: Metric, start_time: float | None, stop_time: float | None
                ) -> float | None:
    """The first window bound or ``at`` time [s] of ``metric`` outside the run's span
    ``start_time`` to ``stop_time`` [s] (either None: unbounded on that side); None when
    the run covers every time the metric reads."""
    for low, high in metric.windows():
        for bound in (low, high):
            if bound is not None and (
                    (start_time is not None and bound < start_time - _slack(start_time))
                    or (stop_time is not None and bound > stop_time + _slack(stop_time))):
                return bound
    return None


def _fmt(value: float | None) -> str:
    return "?" if value is None else f"{value:g}"


def _slack(t: float) -> float:
    """Tolerance on the run's end times: result times carry rounding of the time grid."""
    return 1e-9 * max(1.0, abs(t))


# --------------------------------------------------------------------------- evaluation
class _NotCovered(Exception):
    """The run does not cover a window or time the metric reads (the value is NaN)."""


class _Data:
    def __init__(self, time: np.ndarray, columns: Mapping[str, np.ndarray]) -> None:
        self.time = np.asarray(time, dtype=float)
        self.columns = columns
        self.cache: dict[str, np.ndarray] = {}

    def column(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        if name not in self.cache:
            self.cache[name] = np.asarray(self.columns[name], dtype=float)
        return self.cache[name]


def _interp(t: np.ndarray, times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation at ``t`` (inside ``times``); a sample time gives its sample
    exactly (a NaN in a neighbouring sample does not leak into it)."""
    t = np.atleast_1d(t)
    right = np.minimum(np.searchsorted(times, t), len(times) - 1)
    exact = times[right] == t
    # Not exact: times[left] < t < times[right] (searchsorted finds the first time >= t),
    # so the span is positive; exact: the span may be 0 and ``between`` is not used.
    left = np.maximum(right - 1, 0)
    with np.errstate(invalid="ignore", over="ignore"):  # 0/0 where exact; huge values
        fraction = (t - times[left]) / (times[right] - times[left])
        between = values[left] + (values[right] - values[left]) * fraction
    return np.where(exact, values[right], between)


def _resolve(data: _Data, window: tuple[float | None, float | None] | None
             ) -> tuple[float, float]:
    time = data.time
    if len(time) == 0:
        raise _NotCovered("the run has no samples")
    first, last = float(time[0]), float(time[-1])
    start, end = window if window is not None else (None, None)
    start = first if start is None else start
    end = last if end is None else end
    if (start < first - _slack(first) or end > last + _slack(last)
            or start > last + _slack(last) or end < first - _slack(first)):
        raise _NotCovered(f"window {start:g}:{end:g} s is not inside the run "
                          f"({first:g} to {last:g} s)")
    return max(start, first), min(end, last)


def _windowed(data: _Data, values: np.ndarray, start: float, end: float
              ) -> tuple[np.ndarray, np.ndarray]:
    """Times and values of the piecewise-linear signal on [start, end]: the samples inside
    plus the interpolated values at the ends that fall between samples."""
    time = data.time
    inside = (time >= start) & (time <= end)
    times, vals = time[inside], values[inside]
    if len(times) == 0 or times[0] > start:
        times = np.concatenate(([start], times))
        vals = np.concatenate((_interp(start, time, values), vals))
    if times[-1] < end:
        times = np.concatenate((times, [end]))
        vals = np.concatenate((vals, _interp(end, time, values)))
    return times, vals


def _signal(data: _Data, node: _Node) -> np.ndarray | float:
    """Value of an elementwise expression: an array on the time grid, or one float."""
    if isinstance(node, _Number):
        return node.value
    if isinstance(node, (_Column, _Name)):
        return data.column(node.name)
    if isinstance(node, _Negate):
        return -_signal(data, node.operand)
    if isinstance(node, _Arithmetic):
        left, right = _signal(data, node.left), _signal(data, node.right)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            if node.operator == "+":
                return left + right
            if node.operator == "-":
                return left - right
            if node.operator == "*":
                return left * right
            return np.divide(left, right)  # IEEE also for two floats: 1/0 is inf
    if isinstance(node, _Call):
        if node.function == "abs":
            return abs(_signal(data, node.arguments[0]))
        return _reduce(data, node)
    raise TypeError(f"not a number: {node!r}")  # pragma: no cover - checked by the parser


def _full(data: _Data, value: np.ndarray | float) -> np.ndarray:
    if isinstance(value, np.ndarray):
        return value
    return np.full(len(data.time), float(value))


def _reduce(data: _Data, node: _Call) -> float:
    function = node.function
    if function == "at":
        assert node.at_time is not None
        t = node.at_time
        values = _full(data, _signal(data, node.arguments[0]))
        point = _resolve_point(data, t)
        return float(_interp(point, data.time, values)[0])
    start, end = _resolve(data, node.window)
    if function in ("duration", "first_time", "settle_time"):
        return _condition_reduce(data, node, start, end)
    values = _full(data, _signal(data, node.arguments[0]))
    times, vals = _windowed(data, values, start, end)
    if np.isnan(vals).any():
        return math.nan
    if function == "max":
        return float(vals.max())
    if function == "min":
        return float(vals.min())
    if function == "range":
        return float(vals.max() - vals.min())
    if function == "final":
        return float(vals[-1])
    steps = np.diff(times)
    length = end - start
    if function == "integral":
        return float(np.sum(steps * (vals[:-1] + vals[1:]) / 2))
    if function == "mean":
        if length == 0:
            return float(vals[0])
        return float(np.sum(steps * (vals[:-1] + vals[1:]) / 2) / length)
    if function == "rms":
        if length == 0:
            return float(abs(vals[0]))
        a, b = vals[:-1], vals[1:]
        # Exact integral of the square of the straight line between two samples.
        return float(math.sqrt(np.sum(steps * (a * a + a * b + b * b) / 3) / length))
    raise TypeError(f"unknown reduction {function}")  # pragma: no cover


def _resolve_point(data: _Data, t: float) -> float:
    time = data.time
    if len(time) == 0:
        raise _NotCovered("the run has no samples")
    first, last = float(time[0]), float(time[-1])
    if t < first - _slack(first) or t > last + _slack(last):
        raise _NotCovered(f"time {t:g} s is not inside the run ({first:g} to {last:g} s)")
    return min(max(t, first), last)


def _comparisons(node: _Node, found: list[_Compare]) -> None:
    if isinstance(node, _Compare):
        found.append(node)
    elif isinstance(node, _Logic):
        for operand in node.operands:
            _comparisons(operand, found)


def _truth(node: _Node, margins: dict[int, np.ndarray]) -> np.ndarray:
    if isinstance(node, _Compare):
        margin = margins[id(node)]
        if node.operator == ">":
            return margin > 0
        if node.operator == ">=":
            return margin >= 0
        if node.operator == "<":
            return margin < 0
        return margin <= 0
    assert isinstance(node, _Logic)
    parts = [_truth(operand, margins) for operand in node.operands]
    if node.operator == "not":
        return ~parts[0]
    if node.operator == "and":
        return np.logical_and.reduce(parts)
    return np.logical_or.reduce(parts)


def _condition_reduce(data: _Data, node: _Call, start: float, end: float) -> float:
    """duration / first_time / settle_time of a condition on [start, end], exactly for
    piecewise-linear signals.

    Each comparison ``a OP b`` is the sign of its margin ``a - b``, a straight line
    between samples. The window grid is refined by every margin's zero crossing, so that
    no margin changes sign inside a sub-interval: the condition is then known exactly at
    each grid point and (from the mid-point) on each open sub-interval.
    """
    condition = node.arguments[0]
    comparisons: list[_Compare] = []
    _comparisons(condition, comparisons)
    windowed: list[np.ndarray] = []
    crossings: list[np.ndarray] = []
    for comparison in comparisons:
        margin = _full(data, _signal(data, comparison.left)) - \
            _full(data, _signal(data, comparison.right))
        times, vals = _windowed(data, margin, start, end)
        if np.isnan(vals).any():
            return math.nan
        a, b = vals[:-1], vals[1:]
        steps = np.diff(times)
        change = (((a < 0) & (b > 0)) | ((a > 0) & (b < 0))) & (steps > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            crossings.append((times[:-1] + steps * a / (a - b))[change])
        windowed.append(vals)
    # The grid: the window's points (a repeated sample time stays repeated) and every
    # crossing, in time order.
    points = np.concatenate([times, *crossings])
    order = np.argsort(points, kind="stable")
    grid = points[order]
    at_points: dict[int, np.ndarray] = {}
    at_middles: dict[int, np.ndarray] = {}
    offset = len(times)
    for own, comparison in enumerate(comparisons):
        vals = windowed[own]
        values = np.concatenate([vals, *(_interp(c, times, vals) for c in crossings)])
        first = offset + sum(len(c) for c in crossings[:own])
        values[first:first + len(crossings[own])] = 0.0  # exactly zero where it crosses
        values = values[order]
        at_points[id(comparison)] = values
        at_middles[id(comparison)] = values[:-1] + values[1:]  # twice the mid-point value
    holds_at = _truth(condition, at_points)
    holds_between = _truth(condition, at_middles)
    widths = np.diff(grid)
    real = widths > 0  # a repeated time is a point, not an interval
    if node.function == "duration":
        return float(np.sum(widths[holds_between & real]))
    if node.function == "first_time":
        candidates = np.concatenate((grid[holds_at], grid[:-1][holds_between & real]))
        return float(candidates.min()) if len(candidates) else math.nan
    # settle_time: the end of the last span where the condition fails.
    if not holds_at[-1]:
        return math.nan
    failing = np.concatenate((grid[~holds_at], grid[1:][~holds_between & real]))
    return float(failing.max()) if len(failing) else float(grid[0])


def evaluate(metrics: Sequence[Metric], time: np.ndarray, columns: Mapping[str, np.ndarray],
             units: Mapping[str, str | None], *, problems: list[str] | None = None
             ) -> dict[str, tuple[float, str | None]]:
    """Value and unit of each metric on one run.

    Parameters
    ----------
    metrics : sequence of Metric
    time : numpy.ndarray
        The run's result times [s], non-decreasing.
    columns : mapping
        Result column -> values at ``time`` (at least the columns the metrics read).
    units : mapping
        Result column -> unit (``None`` or missing: no unit).
    problems : list of str, optional
        Receives one line per metric that is NaN because the run does not cover a window
        or time it reads (a run that ended early), naming the metric.

    Returns
    -------
    dict
        Metric name -> (value, unit of the value or ``None``). The value is NaN when a
        NaN lies in a window it reads, a condition never holds (``first_time``,
        ``settle_time``) or the run does not cover its window.

    Raises
    ------
    UsageError
        A metric reads a column the run does not have, or mixes incompatible units
        (:func:`check_metrics` finds both before a sweep starts).
    """
    data = _Data(time, columns)
    results: dict[str, tuple[float, str | None]] = {}
    for metric in metrics:
        for column in sorted(metric.columns()):
            if column not in columns:
                raise metric._fail(f"unknown column '{column}' (not in this run's results)")
        unit = _render_unit(_quantity(metric, metric.tree, units).unit)
        try:
            value = _signal(data, metric.tree)
        except _NotCovered as exc:
            if problems is not None:
                problems.append(f"{metric.source}: metric '{metric.name}' is NaN: {exc}")
            value = math.nan
        results[metric.name] = (float(value), unit)
    return results


# --------------------------------------------------------------------------- case values
def parse_arithmetic(expression: str, fail: Callable[[str], UsageError]) -> _Node:
    """An arithmetic expression on a sweep case's values (derived values): numbers,
    case values' names (``T``), ``INSTANCE.VARIABLE`` values of the case, ``+ - * /``
    and parentheses. Reductions, conditions and ``time`` are refused (there is no
    time series yet); ``fail(problem)`` makes the error to raise."""
    if not expression.strip():
        raise fail("the expression is empty")
    if len(expression) > MAX_LENGTH:
        raise fail(f"the expression is longer than {MAX_LENGTH} characters")
    tree = _Parser(expression, fail, lambda name: _Name(name, name)).parse()
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, (_Call, _Compare, _Logic)) or (
                isinstance(node, _Column) and node.name == "time"):
            raise fail(f"'{node.text}' is not arithmetic on the case's values "
                       "(numbers, names, + - * / and parentheses)")
        if isinstance(node, _Number) and node.unit is not None:
            raise fail(f"'{node.text}': a derived value is written in the variable's "
                       "own unit, without [unit]")
        stack.extend(_children(node))
    return tree


def arithmetic_names(tree: _Node) -> list[str]:
    """The case values a :func:`parse_arithmetic` tree reads, in order of appearance."""
    found: list[str] = []
    stack = [tree]
    while stack:
        node = stack.pop(0)
        if isinstance(node, (_Name, _Column)) and node.name not in found:
            found.append(node.name)
        stack[:0] = list(_children(node))
    return found


def arithmetic_value(tree: _Node, values: Mapping[str, float]) -> float:
    """The value of a :func:`parse_arithmetic` tree given every name it reads (the
    metrics' own arithmetic, IEEE division included, on one value per name)."""
    return float(_signal(_Data(np.zeros(0), values), tree))


# --------------------------------------------------------------------------- conditions
def parse_condition(expression: str, where: str = "--fail-if",
                    definitions: Sequence[Metric] = ()) -> Metric:
    """A user verdict: a condition on one run that, when it holds, fails the run.

    ``expression`` is a condition of the metric language whose comparisons compare
    numbers (reductions, constants, the ``definitions``' names), e.g.
    ``max(abs(drive.U)) >= 24[V]`` or ``clipped > 0`` with
    ``clipped`` a metric of ``definitions`` (its expression stands in for
    its name). Returned as a :class:`Metric` named after the expression.

    Raises
    ------
    UsageError
        Bad syntax, not a condition, or a comparison of signals over time (say which
        value of the signal: ``max(x) > 1``, ``duration(x > 1) > 0``).
    """
    expression = one_line(expression).strip()
    metric = Metric(expression, expression, where)

    def fail(problem: str) -> UsageError:
        return UsageError(f"{where} '{expression}': {problem}")

    if not expression:
        raise fail("the condition is empty")
    if len(expression) > MAX_LENGTH:
        raise fail(f"the condition is longer than {MAX_LENGTH} characters")
    known = {m.name: m for m in definitions}
    unknown: list[str] = []

    def name(text: str) -> _Node | None:
        found = known.get(text)
        if found is None or found.tree is None:
            unknown.append(text)
            return None
        return dataclasses.replace(found.tree, text=text)  # shown by its name

    try:
        tree = _Parser(expression, fail, name).parse()
    except UsageError as err:
        hint = did_you_mean(unknown[-1], known) if unknown else ""
        raise UsageError(f"{err}{hint}") from None
    if _kind(tree) != CONDITION:
        raise fail(f"'{expression}' is a {_kind(tree)}, not a condition: compare it, "
                   "e.g. max(x) > 1")
    comparisons: list[_Compare] = []
    _comparisons(tree, comparisons)
    for comparison in comparisons:
        for side in (comparison.left, comparison.right):
            if _kind(side) != SCALAR:
                raise fail(f"'{side.text}' in '{comparison.text}' is a signal over time: "
                           "say which of its values, e.g. max(...), final(...) or "
                           "duration(... > ...) > 0")
    return dataclasses.replace(metric, tree=tree)


def _decide(data: _Data, node: _Node, shown: list[str], units: Mapping[str, str | None]
            ) -> bool | None:
    """Whether condition ``node`` holds on the run (None: a value is NaN); the values
    compared are appended to ``shown`` as ``TEXT = VALUE UNIT``."""
    if isinstance(node, _Compare):
        sides = []
        for side in (node.left, node.right):
            value = float(_signal(data, side))
            sides.append(value)
            if not isinstance(side, _Number):
                unit = _render_unit(_quantity(Metric("", ""), side, units).unit)
                shown.append(f"{side.text} = {value:.6g}{' ' + unit if unit else ''}")
        left, right = sides
        if math.isnan(left) or math.isnan(right):
            return None
        return {"<": left < right, "<=": left <= right, ">": left > right,
                ">=": left >= right}[node.operator]
    assert isinstance(node, _Logic)
    parts = [_decide(data, operand, shown, units) for operand in node.operands]
    if any(part is None for part in parts):
        return None
    if node.operator == "not":
        return not parts[0]
    return all(parts) if node.operator == "and" else any(parts)


def judge(conditions: Sequence[Metric], time: np.ndarray, columns: Mapping[str, np.ndarray],
          units: Mapping[str, str | None]) -> list[str]:
    """The reasons a run fails its user verdict: one line per condition of
    ``conditions`` (:func:`parse_condition`) that holds on the run, or that cannot be
    decided (a NaN: the run ended early, a window it does not cover, ``first_time`` of a
    condition that never holds); empty when the run passes every condition."""
    data = _Data(time, columns)
    reasons = []
    for condition in conditions:
        shown: list[str] = []
        try:
            holds = _decide(data, condition.tree, shown, units)
        except _NotCovered as exc:
            holds, shown = None, [str(exc)]
        values = f" ({'; '.join(shown)})" if shown else ""
        if holds is None:
            reasons.append(f"{condition.source} '{condition.expression}' cannot be decided"
                           f" (a value is NaN){values}")
        elif holds:
            reasons.append(f"{condition.source} '{condition.expression}' holds{values}")
    return reasons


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
