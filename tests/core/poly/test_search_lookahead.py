"""gamma1-search evaluates several bisection steps per call (core.poly.search._LOOKAHEAD); the
gamma_1 found must be that of the plain bisection, bit for bit."""

from __future__ import annotations

import pytest

from cdm_cli.core.poly.search import (
    GAMMA1_RESOLUTION,
    OVERSHOOT_TOLERANCE,
    overshoot_fraction,
    smallest_nonovershooting_gamma1,
)


def plain_bisection(order: int, low: float = 1.0, high: float = 6.0) -> float:
    while high - low > GAMMA1_RESOLUTION:
        middle = 0.5 * (low + high)
        if overshoot_fraction(order, middle) > OVERSHOOT_TOLERANCE:
            low = middle
        else:
            high = middle
    return high


@pytest.mark.parametrize("order", [4, 7])
def test_lookahead_is_the_plain_bisection(order):
    assert smallest_nonovershooting_gamma1(order).gamma1 == plain_bisection(order)
