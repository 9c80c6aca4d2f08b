"""Arithmetic in named parameters, for plant coefficients such as "k*(m1 + m2)".

Only decimal numbers, names, + - * / **, unary signs and parentheses are accepted. The
text is parsed by `ast` and every node is checked against that list before
anything is computed; nothing is ever passed to eval. Arithmetic is in floats,
so 10**400 is an overflow error rather than a huge integer.
"""

from __future__ import annotations

import ast
import math
import operator
from dataclasses import dataclass
from typing import Mapping

from ..numerals import is_number

MAX_LENGTH = 1000  # characters: a coefficient is a short formula
MAX_EXPONENT = 64.0  # |b| in a**b; larger powers of a plant parameter are a typo

_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: operator.pow}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg}
_SYMBOL = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}


class ExpressionError(ValueError):
    """A malformed or unsafe expression; `column` is 1-based within the text."""

    def __init__(self, message: str, column: int):
        super().__init__(message)
        self.column = column


@dataclass(frozen=True)
class Expression:
    text: str
    tree: ast.expr
    names: frozenset[str]

    def evaluate(self, values: Mapping[str, float]) -> float:
        """The value with the given parameters; ExpressionError for unknown names or overflow."""
        return _evaluate(self.tree, values)


def _column(node: ast.AST) -> int:
    return getattr(node, "col_offset", 0) + 1


def _check(node: ast.AST) -> None:
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        _check(node.left)
        _check(node.right)
    elif isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        _check(node.operand)
    elif isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise ExpressionError(f"{node.value!r} is not a number", _column(node))
    elif isinstance(node, ast.Name):
        pass
    else:
        what = type(node.op).__name__ if isinstance(node, (ast.BinOp, ast.UnaryOp)) else type(node).__name__
        raise ExpressionError(f"{what} is not allowed: use numbers, names, + - * / ** and parentheses",
                              _column(node))


def parse(text: str) -> Expression:
    """Parse and check `text`; ExpressionError with the column of the first offending part."""
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"longer than {MAX_LENGTH} characters", 1)
    source = text.strip()
    try:
        tree = ast.parse(source, mode="eval").body
    except SyntaxError as exc:
        raise ExpressionError(f"not an arithmetic expression ({exc.msg})", exc.offset or 1) from None
    except (ValueError, MemoryError, RecursionError):
        raise ExpressionError("not an arithmetic expression", 1) from None
    try:
        _check(tree)
    except RecursionError:
        raise ExpressionError("nested too deeply", 1) from None
    for node in ast.walk(tree):
        # Python reads 1_0 as 10 and 0x10 as 16; numbers here are decimal, as on the command
        # line and in CSV tables (numerals).
        written = ast.get_source_segment(source, node) if isinstance(node, ast.Constant) else None
        if written is not None and not is_number(written):
            raise ExpressionError(f"{written!r} is not a number", _column(node))
    names = frozenset(node.id for node in ast.walk(tree) if isinstance(node, ast.Name))
    return Expression(text, tree, names)


def _evaluate(node: ast.expr, values: Mapping[str, float]) -> float:
    if isinstance(node, ast.Constant):
        try:
            return float(node.value)
        except OverflowError:
            raise ExpressionError("number too large", _column(node)) from None
    if isinstance(node, ast.Name):
        if node.id not in values:
            known = ", ".join(sorted(values)) or "none"
            raise ExpressionError(f"unknown parameter {node.id!r} (parameters: {known})", _column(node))
        return float(values[node.id])
    if isinstance(node, ast.UnaryOp):
        return _UNARY[type(node.op)](_evaluate(node.operand, values))
    left, right = _evaluate(node.left, values), _evaluate(node.right, values)
    if isinstance(node.op, ast.Pow) and abs(right) > MAX_EXPONENT:
        raise ExpressionError(f"exponent {right:g} beyond ±{MAX_EXPONENT:g}", _column(node.right))
    try:
        result = _BINARY[type(node.op)](left, right)
    except ZeroDivisionError:
        raise ExpressionError("division by zero", _column(node)) from None
    except OverflowError:
        raise ExpressionError(f"overflow in {_SYMBOL[type(node.op)]}", _column(node)) from None
    if isinstance(result, complex) or not math.isfinite(result):
        raise ExpressionError(f"{_SYMBOL[type(node.op)]} gives a non-real or non-finite value", _column(node))
    return result
