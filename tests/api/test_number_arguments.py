"""The API's checks of numeric arguments, on every kind of number a Python caller may pass.

The expected outcomes are the checks' contracts, written out per input: bool is not a number;
int, float and numpy's scalars are, compared exactly (a whole number however large); inf, -inf
and nan are refused wherever a finite number is asked for. A whole number beyond the floats
passes the comparison and then raises OverflowError where it is converted (float() does so), at
the same point as before the checks compared a converted number.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cdm_cli.api._shared import _count, _positive, _real
from cdm_cli.api.drive import _tune_arguments
from cdm_cli.api.poly import _finite_positive
from cdm_cli.api.simulation import _at_least, _changes
from cdm_cli.errors import ArgumentError, SpecError

HUGE = 10**400  # beyond the largest float, about 1.8e308

# (value, whether it is a real number for the checks, its value as a float)
NUMBERS = [
    (True, False, None),
    (False, False, None),
    (np.True_, False, None),
    ("1.5", False, None),
    (None, False, None),
    (1 + 0j, False, None),
    (3, True, 3.0),
    (0, True, 0.0),
    (-2, True, -2.0),
    (2.5, True, 2.5),
    (0.0, True, 0.0),
    (-0.0, True, -0.0),
    (math.inf, True, math.inf),
    (-math.inf, True, -math.inf),
    (math.nan, True, math.nan),
    (np.float64(2.5), True, 2.5),
    (np.float32(0.5), True, 0.5),
    (np.float16(-1.0), True, -1.0),
    (np.int64(7), True, 7.0),
    (np.uint8(0), True, 0.0),
    (np.float64(math.nan), True, math.nan),
    (np.float32(math.inf), True, math.inf),
]


def _same(a: float | None, b: float | None) -> bool:
    return a is b or (a is not None and b is not None and (a == b or (math.isnan(a) and math.isnan(b))))


@pytest.mark.parametrize("value, real, as_float", NUMBERS)
def test_real_tells_the_numbers_and_keeps_whole_ones_whole(value, real, as_float):
    number = _real(value)
    assert (number is not None) is real
    assert _same(None if number is None else float(number), as_float)
    if real and isinstance(value, (int, np.integer)):
        assert type(number) is int  # compared exactly, not through a float


def test_real_keeps_a_whole_number_beyond_the_floats():
    assert _real(HUGE) == HUGE and _real(-HUGE) == -HUGE


@pytest.mark.parametrize("value, real, as_float", NUMBERS)
def test_positive(value, real, as_float):
    if real and 0 < as_float < math.inf:
        assert _same(_positive(value, "x"), as_float)
        assert type(_positive(value, "x")) is float
    else:
        with pytest.raises(SpecError, match="x must be a positive finite number"):
            _positive(value, "x")


def test_positive_of_a_huge_whole_number_overflows_in_float():
    with pytest.raises(OverflowError):
        _positive(HUGE, "x")
    with pytest.raises(SpecError):
        _positive(-HUGE, "x")


@pytest.mark.parametrize(
    "value, accepted",
    [
        (True, False),
        (np.True_, False),
        (1, True),
        (5, True),
        (0, False),
        (6, False),
        (HUGE, False),
        (np.int64(5), True),
        (np.uint8(2), True),
        (2.0, False),  # a whole float is no count
        (np.float64(2.0), False),
        (math.inf, False),
        (math.nan, False),
    ],
)
def test_count(value, accepted):
    if accepted:
        assert _count(value, "n", 5) == int(value) and type(_count(value, "n", 5)) is int
    else:
        with pytest.raises(SpecError, match="n must be a whole number from 1 to 5"):
            _count(value, "n", 5)


@pytest.mark.parametrize("allow_zero", [False, True])
@pytest.mark.parametrize("value, real, as_float", NUMBERS)
def test_at_least(value, real, as_float, allow_zero):
    if value is None:
        assert _at_least("x", value, allow_zero) is None
    elif not real:
        with pytest.raises(ArgumentError, match="must be a number"):
            _at_least("x", value, allow_zero)
    elif (0 <= as_float if allow_zero else 0 < as_float) and math.isfinite(as_float):
        assert _same(_at_least("x", value, allow_zero), as_float)
    else:
        with pytest.raises(ArgumentError, match="non-negative and finite" if allow_zero else "positive and finite"):
            _at_least("x", value, allow_zero)


def test_at_least_of_a_huge_whole_number_overflows_in_isfinite():
    with pytest.raises(OverflowError):
        _at_least("x", HUGE)


@pytest.mark.parametrize("value, real, as_float", NUMBERS)
def test_changes(value, real, as_float):
    if real and -1.0 < as_float < math.inf:
        ((name, change),) = _changes({"Jl": value})
        assert name == "Jl" and _same(change, as_float) and type(change) is float
    else:
        with pytest.raises(ArgumentError, match="a relative change must be a number above -1"):
            _changes({"Jl": value})


@pytest.mark.parametrize("value, real, as_float", NUMBERS)
def test_finite_positive(value, real, as_float):
    assert _finite_positive(("x", value)) is (real and 0 < as_float < math.inf)


def test_finite_positive_compares_a_huge_whole_number_exactly_and_stops_at_the_first_refusal():
    """10**400 is positive and below inf as Python compares it, so it passes; a refused value
    before it ends the check before anything converts it."""
    assert _finite_positive(("x", HUGE)) is True
    assert _finite_positive(("x", -1), ("y", HUGE)) is False
    assert _finite_positive(("x", HUGE), ("y", -1)) is False


@pytest.mark.parametrize("value, real, as_float", NUMBERS)
def test_tune_overshoot_bound(value, real, as_float):
    if value is None:
        assert _tune_arguments("ms", value, None, None, None)[0] is None
    elif real and 0 <= as_float < math.inf:
        bound = _tune_arguments("ms", value, None, None, None)[0]
        assert _same(bound, as_float) and type(bound) is float
    else:
        with pytest.raises(SpecError, match="overshoot_max_pct must be a finite number >= 0"):
            _tune_arguments("ms", value, None, None, None)


def test_tune_checks_the_rise_time_before_converting_a_huge_overshoot():
    with pytest.raises(SpecError, match="rise_time_max_s"):
        _tune_arguments("ms", HUGE, -1.0, None, None)
    with pytest.raises(OverflowError):
        _tune_arguments("ms", HUGE, None, None, None)


@pytest.mark.skipif(
    np.finfo(np.longdouble).max <= np.finfo(np.float64).max, reason="longdouble has no range beyond float here"
)
def test_a_long_double_beyond_the_floats_is_refused_not_returned_as_inf_or_zero():
    """The checks compare the float the callers go on with: 1e400 as a long double is finite, but
    its float is inf, and 1e-400's is 0."""
    for value in (np.longdouble("1e400"), np.longdouble("1e-400")):
        with pytest.raises(SpecError, match="positive finite number"):
            _positive(value, "x")
        assert _finite_positive(("x", value)) is False


@pytest.mark.parametrize("value", [HUGE, -HUGE])
def test_a_spec_field_beyond_the_floats_is_refused_by_name(value):
    """A spec given to the API as a dict can hold a Python int of any size (a YAML file cannot: the
    loader refuses its digits first). Before, float() raised OverflowError out of the spec's validation."""
    from cdm_cli import design

    with pytest.raises(SpecError, match=r"plant\.Jm: expected a finite number, got an integer of 1329 bits"):
        design({"plant": {"Jm": value, "Jl": 2.4e-3, "Ks": 39.2}})
