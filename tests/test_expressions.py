"""Plant coefficients as arithmetic in named parameters: values, and every refusal with its column."""

import pytest

from cdm_cli.spec.expressions import ExpressionError, parse

VALUES = {"m1": 1.5, "m2": 0.5, "k": 2.0}


@pytest.mark.parametrize("text, expected", [
    ("k", 2.0), ("m1*m2", 0.75), ("k*(m1 + m2)", 4.0), ("-k/4 + 1", 0.5),
    ("m1**2", 2.25), ("2**-1", 0.5), ("1e-3*k", 2e-3), ("(m1 - m2)**3", 1.0), ("+k", 2.0),
])
def test_values_match_python_arithmetic_by_hand(text, expected):
    expression = parse(text)
    assert expression.evaluate(VALUES) == pytest.approx(expected, rel=1e-15)


def test_names_are_collected():
    assert parse("k*(m1 + m2)").names == {"k", "m1", "m2"}


@pytest.mark.parametrize("text, fragment, column", [
    ("__import__('os')", "Call is not allowed", 1),
    ("k.real", "Attribute is not allowed", 1),
    ("k % 2", "Mod is not allowed", 1),
    ("k if k else 1", "IfExp is not allowed", 1),
    ("[k]", "List is not allowed", 1),
    ("'k'", "is not a number", 1),
    ("True", "is not a number", 1),
    ("1j", "is not a number", 1),
    ("1_0*k", "'1_0' is not a number", 1),  # Python's 10
    ("k + 0x10", "'0x10' is not a number", 5),  # Python's 16
    ("k // 2", "FloorDiv is not allowed", 1),
    ("lambda: 1", "Lambda is not allowed", 1),
    ("k +", "not an arithmetic expression", None),
    ("k * (m1", "not an arithmetic expression", None),
])
def test_refused_with_column(text, fragment, column):
    with pytest.raises(ExpressionError) as caught:
        parse(text)
    assert fragment in str(caught.value)
    if column is not None:
        assert caught.value.column == column


@pytest.mark.parametrize("text, values, fragment, column", [
    ("k*q", VALUES, "unknown parameter 'q'", 3),
    ("k/(m1 - 1.5)", VALUES, "division by zero", 1),
    ("10.0**400", {}, "exponent 400 beyond", 7),
    ("1e308*10", {}, "non-finite", 1),
    ("(-k)**0.5", VALUES, "non-real", 1),
    ("9" * 400, {}, "number too large", 1),
])
def test_evaluation_errors(text, values, fragment, column):
    with pytest.raises(ExpressionError) as caught:
        parse(text).evaluate(values)
    assert fragment in str(caught.value) and caught.value.column == column


def test_length_and_depth_caps():
    with pytest.raises(ExpressionError, match="longer than"):
        parse("k+" * 600 + "k")
    with pytest.raises(ExpressionError):
        parse("(" * 900 + "k" + ")" * 900)
