"""Arithmetic in named parameters, for plant coefficients such as "k*(m1 + m2)".

The grammar, and nothing else:

    expression := term (("+" | "-") term)*
    term       := unary (("*" | "/") unary)*
    unary      := ("+" | "-") unary | power
    power      := atom ("**" unary)?          (right-associative; -a**b is -(a**b), as in Python)
    atom       := number | name | "(" expression ")"
    number     := digits ["." digits] [("e" | "E") ["+" | "-"] digits]   (or "." digits ...)
    name       := an ASCII letter or _, then ASCII letters, digits and _

Blanks (space, tab, line breaks) separate tokens. The text is read by this module's own
tokenizer, character by character, so that what is evaluated is exactly what is written:
Python's parser would drop a comment (`k # *1000`), fold look-alike letters into names by
NFKC (`ｋ*ｍ１` into k*m1, `𝑘` into k), and read 1_0 as 10. Each of those is refused here
with its column. A number that does not fit in a double (1e400) is refused as written, as the
same number is in YAML. Arithmetic is in floats.
"""

from __future__ import annotations

import math
import operator
import re
import unicodedata
from collections.abc import Callable, Mapping
from dataclasses import dataclass

MAX_LENGTH = 1000  # characters: a coefficient is a short formula
MAX_DEPTH = 100  # nested parentheses, signs and powers
MAX_EXPONENT = 64.0  # |b| in a**b; larger powers of a plant parameter are a typo

_BINARY: dict[str, Callable[[float, float], float]] = {
    "+": operator.add,
    "-": operator.sub,
    "*": operator.mul,
    "/": operator.truediv,
    "**": operator.pow,
}
_NUMBER = re.compile(r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_WORD = re.compile(r"[A-Za-z0-9_.]*")  # what runs on after a number: 1_0, 0x10, 2e, 1.2.3
_BLANKS = " \t\r\n"
_ALLOWED = "use numbers, ASCII names, + - * / ** and parentheses"


class ExpressionError(ValueError):
    """A malformed or unsafe expression; `column` is 1-based within the text."""

    def __init__(self, message: str, column: int):
        super().__init__(message)
        self.column = column


@dataclass(frozen=True)
class Number:
    value: float
    column: int


@dataclass(frozen=True)
class Name:
    id: str
    column: int


@dataclass(frozen=True)
class Unary:
    op: str  # "+" or "-"
    operand: Node
    column: int


@dataclass(frozen=True)
class Binary:
    op: str  # "+", "-", "*", "/" or "**"
    left: Node
    right: Node
    column: int  # of the operator


Node = Number | Name | Unary | Binary


@dataclass(frozen=True)
class Token:
    kind: str  # "number", "name", "op", "(", ")" or "end"
    text: str
    column: int


def _character(text: str, index: int) -> ExpressionError:
    char = text[index]
    code = f"U+{ord(char):04X}"
    if char == "#":
        why = "a comment is not part of the grammar"
    elif not char.isascii() and (char.isalnum() or unicodedata.category(char).startswith("L")):
        why = "names are ASCII letters, digits and _"
    else:
        why = _ALLOWED
    return ExpressionError(f"{char!r} ({code}) is not allowed: {why}", index + 1)


def _tokens(text: str) -> list[Token]:
    found, index = [], 0
    while index < len(text):
        char = text[index]
        if char in _BLANKS:
            index += 1
            continue
        number = _NUMBER.match(text, index)
        if number:
            run_on = _WORD.match(text, number.end())  # always matches, possibly nothing
            written = number.group() + (run_on.group() if run_on else "")
            if written != number.group():
                raise ExpressionError(f"{written!r} is not a number", index + 1)
            found.append(Token("number", written, index + 1))
            index = number.end()
            continue
        name = _NAME.match(text, index)
        if name:
            found.append(Token("name", name.group(), index + 1))
            index = name.end()
            continue
        if text.startswith("**", index):
            found.append(Token("op", "**", index + 1))
            index += 2
        elif char in "+-*/":
            found.append(Token("op", char, index + 1))
            index += 1
        elif char in "()":
            found.append(Token(char, char, index + 1))
            index += 1
        else:
            raise _character(text, index)
    found.append(Token("end", "", len(text) + 1))
    return found


class _Parser:
    def __init__(self, tokens: list[Token]):
        self.tokens, self.position, self.depth = tokens, 0, 0

    def peek(self) -> Token:
        return self.tokens[self.position]

    def take(self) -> Token:
        token = self.tokens[self.position]
        self.position += 1
        return token

    def nested(self, column: int) -> None:
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise ExpressionError(f"nested deeper than {MAX_DEPTH} levels", column)

    def expression(self) -> Node:
        node = self.term()
        while self.peek().kind == "op" and self.peek().text in "+-":
            operator_token = self.take()
            node = Binary(operator_token.text, node, self.term(), operator_token.column)
        return node

    def term(self) -> Node:
        node = self.unary()
        while self.peek().kind == "op" and self.peek().text in ("*", "/"):
            operator_token = self.take()
            node = Binary(operator_token.text, node, self.unary(), operator_token.column)
        return node

    def unary(self) -> Node:
        token = self.peek()
        if token.kind == "op" and token.text in "+-":
            self.take()
            self.nested(token.column)
            node = Unary(token.text, self.unary(), token.column)
            self.depth -= 1
            return node
        return self.power()

    def power(self) -> Node:
        base = self.atom()
        if self.peek().kind == "op" and self.peek().text == "**":
            operator_token = self.take()
            self.nested(operator_token.column)
            node = Binary("**", base, self.unary(), operator_token.column)
            self.depth -= 1
            return node
        return base

    def atom(self) -> Node:
        token = self.take()
        if token.kind == "number":
            value = float(token.text)
            if not math.isfinite(value):
                shown = token.text if len(token.text) <= 24 else token.text[:20] + "..."
                raise ExpressionError(f"the number {shown} is out of the range of a double", token.column)
            return Number(value, token.column)
        if token.kind == "name":
            return Name(token.text, token.column)
        if token.kind == "(":
            self.nested(token.column)
            node = self.expression()
            closing = self.take()
            if closing.kind != ")":
                raise ExpressionError(
                    "not an arithmetic expression (a '(' is not closed"
                    f"{'' if closing.kind == 'end' else f'; found {closing.text!r}'})",
                    closing.column,
                )
            self.depth -= 1
            return node
        what = "the end of the expression" if token.kind == "end" else repr(token.text)
        raise ExpressionError(
            f"not an arithmetic expression (expected a number, a name or '(', found {what}; {_ALLOWED})", token.column
        )


@dataclass(frozen=True)
class Expression:
    text: str
    tree: Node
    names: frozenset[str]

    def evaluate(self, values: Mapping[str, float]) -> float:
        """The value with the given parameters; ExpressionError for unknown names or overflow."""
        return _evaluate(self.tree, values)

    def name_columns(self) -> list[tuple[str, int]]:
        """(name, 1-based column) of every name, in the order written."""
        return sorted(_names(self.tree), key=lambda item: item[1])


def _names(node: Node) -> list[tuple[str, int]]:
    if isinstance(node, Name):
        return [(node.id, node.column)]
    if isinstance(node, Unary):
        return _names(node.operand)
    if isinstance(node, Binary):
        return _names(node.left) + _names(node.right)
    return []


def parse(text: str) -> Expression:
    """Parse and check `text`; ExpressionError with the column of the first offending part."""
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"longer than {MAX_LENGTH} characters", 1)
    parser = _Parser(_tokens(text))
    if parser.peek().kind == "end":
        raise ExpressionError("an empty expression", 1)
    tree = parser.expression()
    rest = parser.peek()
    if rest.kind != "end":
        raise ExpressionError(f"not an arithmetic expression (unexpected {rest.text!r}; {_ALLOWED})", rest.column)
    return Expression(text, tree, frozenset(name for name, _ in _names(tree)))


def _evaluate(node: Node, values: Mapping[str, float]) -> float:
    if isinstance(node, Number):
        return node.value
    if isinstance(node, Name):
        if node.id not in values:
            known = ", ".join(sorted(values)) or "none"
            raise ExpressionError(f"unknown parameter {node.id!r} (parameters: {known})", node.column)
        return float(values[node.id])
    if isinstance(node, Unary):
        operand = _evaluate(node.operand, values)
        return -operand if node.op == "-" else operand
    left, right = _evaluate(node.left, values), _evaluate(node.right, values)
    if node.op == "**" and abs(right) > MAX_EXPONENT:
        raise ExpressionError(f"exponent {right:g} beyond ±{MAX_EXPONENT:g}", _column(node.right))
    try:
        result = _BINARY[node.op](left, right)
    except ZeroDivisionError:
        raise ExpressionError("division by zero", _column(node)) from None
    except OverflowError:
        raise ExpressionError(f"overflow in {node.op}", _column(node)) from None
    if isinstance(result, complex) or not math.isfinite(result):
        raise ExpressionError(f"{node.op} gives a non-real or non-finite value", _column(node))
    return result


def _column(node: Node) -> int:
    """The column where a node's text begins (a binary node's left operand): evaluation errors point
    at the start of the operation that failed."""
    while isinstance(node, Binary):
        node = node.left
    return node.column
