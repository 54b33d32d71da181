"""The metric language: units of quantities, the expression tree, the lexer and
the parser (the grammar and every message are documented in docs/metrics.md)."""

from __future__ import annotations

import contextlib
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from ...errors import UsageError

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


def parse_unit(text: str | None) -> _UnitTerms:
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


def combine(left: _UnitTerms, right: _UnitTerms, sign: int) -> _UnitTerms:
    terms = dict(left)
    for symbol, exponent in right:
        terms[symbol] = terms.get(symbol, 0) + sign * exponent
    return tuple((k, v) for k, v in terms.items() if v)


def same_unit(left: _UnitTerms, right: _UnitTerms) -> bool:
    return dict(left) == dict(right)


def render_unit(terms: _UnitTerms) -> str | None:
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


SECOND: _UnitTerms = (("s", 1),)


@dataclass(frozen=True)
class Quantity:
    """Static type of an expression: its unit, and whether it is a bare number that
    takes the unit of what it is added to or compared with."""

    unit: _UnitTerms
    adapts: bool = False


# --------------------------------------------------------------------------- tree
@dataclass(frozen=True)
class Node:
    text: str  # the source text of the node (for messages)


@dataclass(frozen=True)
class Number(Node):
    value: float
    unit: _UnitTerms | None  # None: a bare number


@dataclass(frozen=True)
class Column(Node):
    name: str  # "time" for the time column


@dataclass(frozen=True)
class Name(Node):
    name: str  # a case value of a sweep (derived values only)


@dataclass(frozen=True)
class Negate(Node):
    operand: Node


@dataclass(frozen=True)
class Arithmetic(Node):
    operator: str  # + - * /
    left: Node
    right: Node


@dataclass(frozen=True)
class Compare(Node):
    operator: str  # < <= > >=
    left: Node
    right: Node


@dataclass(frozen=True)
class Logic(Node):
    operator: str  # and, or, not
    operands: tuple[Node, ...]


@dataclass(frozen=True)
class Call(Node):
    function: str
    arguments: tuple[Node, ...]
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
    tree: Node | None = field(default=None, compare=False, repr=False)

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


def children(node: Node | None) -> tuple[Node, ...]:
    if isinstance(node, Negate):
        return (node.operand,)
    if isinstance(node, (Arithmetic, Compare)):
        return (node.left, node.right)
    if isinstance(node, Logic):
        return node.operands
    if isinstance(node, Call):
        return node.arguments
    return ()


def _walk_columns(node: Node | None, found: set[str]) -> None:
    if isinstance(node, Column):
        found.add(node.name)
    for child in children(node):
        _walk_columns(child, found)


def _walk_windows(node: Node | None, spans: list) -> None:
    if isinstance(node, Call):
        if node.window is not None:
            spans.append(node.window)
        if node.at_time is not None:
            spans.append((node.at_time, node.at_time))
    for child in children(node):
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
class Parser:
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
                 names: Callable[[str], Node | None] | None = None) -> None:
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
    def parse(self) -> Node:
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

    def expr(self) -> Node:
        with self.nested():
            return self.or_expr()

    def or_expr(self) -> Node:
        start = self.peek().position
        operands = [self.and_expr()]
        while self.accept("or"):
            operands.append(self.and_expr())
        if len(operands) == 1:
            return operands[0]
        return self.logic("or", operands, start)

    def and_expr(self) -> Node:
        start = self.peek().position
        operands = [self.not_expr()]
        while self.accept("and"):
            operands.append(self.not_expr())
        if len(operands) == 1:
            return operands[0]
        return self.logic("and", operands, start)

    def logic(self, operator: str, operands: list[Node], start: int) -> Node:
        text = self.text_from(start)
        for operand in operands:
            if node_kind(operand) != CONDITION:
                raise self.fail(f"'{operator}' needs conditions (comparisons), "
                                f"not '{operand.text}'")
        return Logic(text, operator, tuple(operands))

    def not_expr(self) -> Node:
        start = self.peek().position
        if self.accept("not"):
            with self.nested():
                operand = self.not_expr()
            if node_kind(operand) != CONDITION:
                raise self.fail(f"'not' needs a condition (comparison), not '{operand.text}'")
            return Logic(self.text_from(start), "not", (operand,))
        return self.comparison()

    def comparison(self) -> Node:
        start = self.peek().position
        left = self.sum()
        token = self.accept("<", "<=", ">", ">=")
        if token is None:
            return left
        right = self.sum()
        node = Compare(self.text_from(start), token.text, left, right)
        for side in (left, right):
            if node_kind(side) == CONDITION:
                raise self.fail(f"comparison '{node.text}' compares a condition")
        if self.peek().text in ("<", "<=", ">", ">="):
            raise self.error(self.peek(), "chained comparisons are not supported "
                             "(write 'a < b and b < c')")
        return node

    def sum(self) -> Node:
        start = self.peek().position
        node = self.term()
        with contextlib.ExitStack() as levels:  # each operator of a chain is a level
            while (token := self.accept("+", "-")) is not None:
                levels.enter_context(self.nested())
                right = self.term()
                node = self.arithmetic(token.text, node, right, start)
        return node

    def term(self) -> Node:
        start = self.peek().position
        node = self.unary()
        with contextlib.ExitStack() as levels:
            while (token := self.accept("*", "/")) is not None:
                levels.enter_context(self.nested())
                right = self.unary()
                node = self.arithmetic(token.text, node, right, start)
        return node

    def arithmetic(self, operator: str, left: Node, right: Node, start: int) -> Node:
        node = Arithmetic(self.text_from(start), operator, left, right)
        for side in (left, right):
            if node_kind(side) == CONDITION:
                raise self.fail(f"'{operator}' needs numbers, not the condition '{side.text}'")
        return node

    def unary(self) -> Node:
        start = self.peek().position
        sign = self.accept("+", "-")
        if sign is not None:
            with self.nested():
                operand = self.unary()
            if sign.text == "+":
                return operand
            if node_kind(operand) == CONDITION:
                raise self.fail(f"'-' needs a number, not the condition '{operand.text}'")
            if isinstance(operand, Number):
                return Number(self.text_from(start), -operand.value, operand.unit)
            return Negate(self.text_from(start), operand)
        return self.primary()

    def primary(self) -> Node:
        token = self.peek()
        if token.kind == "number":
            self.advance()
            unit: _UnitTerms | None = None
            if self.peek().kind == "unit":
                unit = self.unit(self.advance())
            return Number(self.text_from(token.position), float(token.text), unit)
        if token.kind == "unit":
            raise self.error(token, "a unit in brackets must follow a number")
        if token.kind in ("column", "quoted"):
            self.advance()
            name = token.text[1:-1] if token.kind == "quoted" else token.text
            if not name:
                raise self.error(token, "empty column name")
            self.reject_postfix()
            return Column(token.text, name)
        if token.kind == "name":
            if token.text == "time":
                self.advance()
                self.reject_postfix()
                return Column(token.text, "time")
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
        return parse_unit(text)

    def reject_postfix(self) -> None:
        token = self.peek()
        if token.kind == "unit" or token.text == "(":
            raise self.error(token, "a column cannot be subscripted or called")

    def call(self) -> Node:
        name_token = self.advance()
        name = name_token.text
        function = FUNCTIONS.get(name)
        if function is None:
            known = ", ".join(sorted(FUNCTIONS))
            raise self.error(name_token, f"unknown function '{name}' (known: {known})")
        self.advance()  # "("
        arguments: list[Node] = []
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
            kind = node_kind(argument)
            if wanted == "condition" and kind != CONDITION:
                raise self.fail(f"{name}() takes a condition (a comparison such as "
                                f"'x < 1'), not '{argument.text}'")
            if wanted == "value" and kind == CONDITION:
                raise self.fail(f"{name}() takes a signal or a number, not the condition "
                                f"'{argument.text}'")
            if wanted == "time":
                if not isinstance(argument, Number) or argument.unit not in (None, SECOND):
                    raise self.fail(f"{name}(): the time must be a number of seconds "
                                    f"(such as 2.5 or 2.5[s]), not '{argument.text}'")
        if name == "time_above":
            # time_above(x, threshold) is the duration of x > threshold.
            condition = Compare(text, ">", arguments[0], arguments[1])
            return Call(text, "duration", (condition,), window)
        if name == "at":
            at_time = arguments[1]
            assert isinstance(at_time, Number)
            return Call(text, name, (arguments[0],), None, at_time.value)
        return Call(text, name, tuple(arguments), window)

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
                if self.unit(unit_token) != SECOND:
                    raise self.error(unit_token, "a window is in seconds")
            return sign * float(token.text)
        if token.text in (":", ")") and sign == 1.0:
            return None
        raise self.error(token, "a window bound must be a number of seconds")


def node_kind(node: Node) -> str:
    if isinstance(node, (Compare, Logic)):
        return CONDITION
    if isinstance(node, (Number, Name)):
        return SCALAR
    if isinstance(node, Column):
        return SIGNAL
    if isinstance(node, Call):
        return FUNCTIONS[node.function].result if node.function != "abs" \
            else node_kind(node.arguments[0])
    return SCALAR if all(node_kind(c) == SCALAR for c in children(node)) else SIGNAL


