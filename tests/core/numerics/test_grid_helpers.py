"""The helpers that made `cdm vary` about ten times faster, each against a closed form.

- uniform_modes: e^{p k h} as products of two short tables, against np.exp directly;
- zoom_maximum: the peak of y = 1 - e^{-t}(cos 3t + sin(3t)/3), the step response of
  9 + 1 over (s + 1)^2 + 9 (peak at t = pi/3 exactly, value 1 + e^{-pi/3});
- zoom_last_exit: the last time e^{-t} |cos 3t| leaves a band, against a root found by
  bisection on the same closed form.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cdm_cli.core.numerics.zoom import zoom_last_exit, zoom_maximum
from cdm_cli.core.response import StepResponse, uniform_modes


@pytest.mark.parametrize("count", [2, 3, 17, 1000, 20_001])
def test_uniform_modes_equal_the_direct_exponentials(count):
    poles = np.array([-1 + 5j, -1 - 5j, -0.3, -2 + 1j, -2 - 1j, -40.0])
    step = 30.0 / (count - 1)
    direct = np.exp(np.multiply.outer(np.arange(count) * step, poles))
    modes = uniform_modes(poles, step, count)
    assert modes.shape == direct.shape
    # Both are e^{p t} at a t rounded a few times (k h against j m h + i h): each entry within a
    # few ulps of its exponent |p t| (150 rad of phase at t = 30 is 1e-14 of relative error), or
    # below the normal range, where e^{-40 t} is subnormal in both.
    argument = np.abs(np.multiply.outer(np.arange(count) * step, poles))
    bound = 16 * np.finfo(float).eps * (1 + argument) * np.abs(direct) + 1e-300
    assert np.all(np.abs(modes - direct) <= bound)


def test_uniform_samples_are_the_response_on_a_linspace():
    response = StepResponse([10.0], [1.0, 2.0, 10.0])
    for order in (0, 1):
        t, y = response.uniform_samples(6.0, 4001, order)
        np.testing.assert_array_equal(t, np.linspace(0.0, 6.0, 4001))
        np.testing.assert_allclose(y, response.derivatives(t, (order,))[0], rtol=0, atol=1e-14)


def test_zoom_maximum_finds_the_closed_form_peak():
    def y(t):
        return 1 - np.exp(-t) * (np.cos(3 * t) + np.sin(3 * t) / 3)

    grid = np.linspace(0.0, 5.0, 51)
    k = int(np.argmax(y(grid)))
    peak, when = zoom_maximum(y, grid[k - 1], grid[k + 1])
    assert when == pytest.approx(math.pi / 3, rel=1e-7)  # the flat top: time to sqrt(eps)
    assert peak == pytest.approx(1 + math.exp(-math.pi / 3), rel=1e-15)


def test_zoom_last_exit_matches_bisection_on_the_closed_form():
    def magnitude(t):
        return np.exp(-t) * np.abs(np.cos(3 * t))

    band = 0.02
    grid = np.linspace(0.0, 6.0, 601)
    last = int(np.nonzero(magnitude(grid) > band)[0][-1])
    lo, hi = grid[last], grid[last + 1]
    exit_time = zoom_last_exit(lambda s: magnitude(s) > band, lo, hi)
    a, b = lo, hi
    for _ in range(200):
        mid = 0.5 * (a + b)
        a, b = (mid, b) if magnitude(mid) > band else (a, mid)
    assert exit_time == pytest.approx(0.5 * (a + b), rel=4e-16)
    assert magnitude(exit_time - 1e-12) > band > magnitude(exit_time + 1e-12)


@pytest.mark.parametrize("lo, hi", [(math.nan, 1.0), (0.0, math.inf), (2.0, 1.0)])
def test_zoom_refuses_a_bracket_that_is_not_finite(lo, hi):
    """A NaN bracket never narrows (NaN compares unequal to itself): it had looped forever."""
    with pytest.raises(ValueError, match="finite bracket"):
        zoom_maximum(lambda s: s, lo, hi)
