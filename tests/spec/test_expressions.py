"""Plant coefficients as arithmetic in named parameters: values, and every refusal with its column."""

import pytest

from cdm_cli.spec.expressions import ExpressionError, parse

VALUES = {"m1": 1.5, "m2": 0.5, "k": 2.0}


@pytest.mark.parametrize(
    "text, expected",
    [
        ("k", 2.0),
        ("m1*m2", 0.75),
        ("k*(m1 + m2)", 4.0),
        ("-k/4 + 1", 0.5),
        ("m1**2", 2.25),
        ("2**-1", 0.5),
        ("1e-3*k", 2e-3),
        ("(m1 - m2)**3", 1.0),
        ("+k", 2.0),
    ],
)
def test_values_match_python_arithmetic_by_hand(text, expected):
    expression = parse(text)
    assert expression.evaluate(VALUES) == pytest.approx(expected, rel=1e-15)


def test_names_are_collected():
    assert parse("k*(m1 + m2)").names == {"k", "m1", "m2"}


@pytest.mark.parametrize(
    "text, fragment, column",
    [
        ("__import__('os')", '"\'" (U+0027) is not allowed', 12),
        ("k.real", "'.' (U+002E) is not allowed", 2),
        ("k % 2", "'%' (U+0025) is not allowed", 3),
        ("k if k else 1", "unexpected 'if'", 3),
        ("[k]", "'[' (U+005B) is not allowed", 1),
        ("'k'", "is not allowed", 1),
        ("1j", "'1j' is not a number", 1),
        ("1_0*k", "'1_0' is not a number", 1),  # Python's 10
        ("k + 0x10", "'0x10' is not a number", 5),  # Python's 16
        ("k // 2", "found '/'", 4),
        ("lambda: 1", "':' (U+003A) is not allowed", 7),
        ("k +", "not an arithmetic expression", 4),
        ("k * (m1", "a '(' is not closed", 8),
        # Python's parser would drop the comment and evaluate k
        ("k # *1000", "'#' (U+0023) is not allowed: a comment is not part of the grammar", 3),
        # Python's parser folds these by NFKC into k*m1 and k*1000
        ("\uff4b*\uff4d\uff11", "(U+FF4B) is not allowed: names are ASCII letters, digits and _", 1),
        ("\U0001d458*1000", "(U+1D458) is not allowed: names are ASCII letters, digits and _", 1),
        ("k\u00b2", "(U+00B2) is not allowed", 2),
        ("1e400", "the number 1e400 is out of the range of a double", 1),
        ("k*1e400", "the number 1e400 is out of the range of a double", 3),
        ("2e", "'2e' is not a number", 1),
        ("1.2.3", "'1.2.3' is not a number", 1),
        ("", "an empty expression", 1),
        ("k\u00a0*\u00a02", "(U+00A0) is not allowed", 2),
    ],
)
def test_refused_with_column(text, fragment, column):
    with pytest.raises(ExpressionError) as caught:
        parse(text)
    assert fragment in str(caught.value) and caught.value.column == column


@pytest.mark.parametrize(
    "text, values, fragment, column",
    [
        ("k*q", VALUES, "unknown parameter 'q'", 3),
        ("k/(m1 - 1.5)", VALUES, "division by zero", 1),
        ("10.0**400", {}, "exponent 400 beyond", 7),
        ("1e308*10", {}, "non-finite", 1),
        ("(-k)**0.5", VALUES, "non-real", 2),
        ("9" * 400, {}, "out of the range of a double", 1),
    ],
)
def test_evaluation_errors(text, values, fragment, column):
    with pytest.raises(ExpressionError) as caught:
        parse(text).evaluate(values)
    assert fragment in str(caught.value) and caught.value.column == column


def test_length_and_depth_caps():
    with pytest.raises(ExpressionError, match="longer than"):
        parse("k+" * 600 + "k")
    with pytest.raises(ExpressionError, match="nested deeper than 100"):
        parse("(" * 400 + "k" + ")" * 400)
    with pytest.raises(ExpressionError, match="nested deeper than 100"):
        parse("-" * 400 + "k")


@pytest.mark.parametrize(
    "text, expected",
    [
        ("-2**2", -4.0),
        ("2**3**2", 512.0),
        ("2**-1", 0.5),
        ("-k**2", -4.0),
        ("8/4/2", 1.0),
        ("2-3-4", -5.0),
        ("k*\n  (m1 +\n   m2)", 4.0),
        ("1.", 1.0),
        (".5*k", 1.0),
        ("2E+1", 20.0),
        ("--k", 2.0),
    ],
)
def test_precedence_and_associativity_as_in_python(text, expected):
    """Python's rules, worked out by hand: ** binds tighter than a sign on its left and groups to the right;
    / and - group to the left. Line breaks are blanks."""
    assert parse(text).evaluate(VALUES) == expected


def test_names_with_their_columns():
    assert parse("k*(m1 + m2) - k").name_columns() == [("k", 1), ("m1", 4), ("m2", 9), ("k", 15)]
