"""The exact stability interval of one parameter, against closed forms and brute force."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from cdm_cli.core.general.diophantine import solve
from cdm_cli.core.general.stability_range import stability_range


def roots_stable(coefficients) -> bool:
    """Reference Hurwitz test by the roots, independent of the Routh array used in the module."""
    c = np.trim_zeros(np.asarray(coefficients, float), "f")
    return len(c) > 1 and bool(np.all(np.roots(c).real < 0))


def bisect_edge(p0, p1, inside, outside, steps=60):
    for _ in range(steps):
        middle = 0.5 * (inside + outside)
        if roots_stable(np.asarray(p0) + middle * np.asarray(p1)):
            inside = middle
        else:
            outside = middle
    return 0.5 * (inside + outside)


def test_third_order_routh_closed_form():
    """s^3 + 2 s^2 + s + k: Routh gives 0 < k < 2 (2 * 1 > k), the pair crossing at w = 1."""
    result = stability_range([1, 2, 1, 0], [0, 0, 0, 1])
    assert result.intervals == ((0.0, pytest.approx(2.0, rel=1e-14)),)
    crossing = [b for b in result.boundaries if b.kind == "s = +-jw"]
    assert crossing[0].omega == pytest.approx(1.0, rel=1e-12)


def test_unbounded_and_sign_reversed_intervals():
    """s^3 + (1 + k) s^2 + s + 1 is Hurwitz iff (1 + k) * 1 > 1, so k > 0; with -k, k < 0."""
    assert stability_range([1, 1, 1, 1], [0, 1, 0, 0]).intervals == ((0.0, np.inf),)
    assert stability_range([1, 1, 1, 1], [0, -1, 0, 0]).intervals == ((-np.inf, 0.0),)


def test_never_stable():
    """s^2 + k has roots +-j sqrt(k) or a positive real root for every k: no interval."""
    assert stability_range([1, 0, 0], [0, 0, 1]).intervals == ()


# cdmtb samples/example_acc.py (ACC benchmark, CDM book section 4.3): m1 = m2 = 1,
# Ap = m1 m2/k s^4 + (m1 + m2) s^2, Bp = 1, Ac and Bc of degree 3, and four CDM designs.
# The sample finds kmin and kmax by scanning k in steps of 0.01 from k = 1.
ACC_DESIGNS = [([2.5, 2, 2, 2, 2, 2], 6.0), ([2.5, 2, 1.5, 1.5, 1.5, 2], 6.0),
               ([2, 2.5, 1.5, 1.5, 1.5, 4], 6.0), ([2.0, 2.5, 1.5, 1.5, 1.5, 6], 6.05)]


@pytest.mark.parametrize("gamma, tau", ACC_DESIGNS)
def test_acc_benchmark_spring_constant_range(gamma, tau):
    """k Ap = m1 m2 s^4 + k (m1 + m2) s^2, so k P = Ac m1 m2 s^4 + k (Ac (m1 + m2) s^2 + Bc): affine in k."""
    solution = solve([1, 0, 2, 0, 0], [1], ["l3", "l2", "l1", "l0"], ["k3", "k2", "k1", "k0"], gamma, tau).solutions[0]
    ac = [solution.controller[n] for n in ("l3", "l2", "l1", "l0")]
    bc = [solution.controller[n] for n in ("k3", "k2", "k1", "k0")]
    p0 = np.polymul(ac, [1, 0, 0, 0, 0])
    p1 = np.polyadd(np.polymul(ac, [2, 0, 0]), bc)
    p1 = np.concatenate([np.zeros(len(p0) - len(p1)), p1])
    low, high = stability_range(p0, p1).containing(1.0)
    # the sample's own scan: the last stable k on the 0.01 grid on either side of k = 1
    grid_high = next(k for k in np.arange(1, 10, 0.01) if not roots_stable(p0 + (k + 0.01) * p1))
    grid_low = next(k for k in np.arange(1, 0, -0.01) if not roots_stable(p0 + (k - 0.01) * p1))
    assert grid_low - 0.01 < low < grid_low and grid_high < high < grid_high + 0.01
    assert low == pytest.approx(bisect_edge(p0, p1, 1.0, grid_low - 0.01), rel=1e-9)
    assert high == pytest.approx(bisect_edge(p0, p1, 1.0, grid_high + 0.01), rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.1, 10), min_size=4, max_size=6), st.lists(st.one_of(st.just(0.0), st.floats(0.01, 3), st.floats(-3, -0.01)), min_size=4, max_size=6))
def test_every_interval_edge_is_a_change_of_stability(roots, direction):
    """Random P0 with roots at -r (stable at k = 0) and a random P1: inside each interval the
    roots test agrees, and just outside each finite edge it does not."""
    p0 = np.poly(-np.asarray(roots))
    p1 = np.zeros(len(p0))
    p1[-len(direction):] = direction[: len(p0)]
    assume(np.any(p1 != 0))
    result = stability_range(p0, p1)
    interval = result.containing(0.0)
    assert interval is not None
    for low, high in result.intervals:
        for edge, outward in ((low, -1), (high, 1)):
            if np.isfinite(edge):
                step = 1e-6 * max(1.0, abs(edge))
                assert roots_stable(p0 + (edge - outward * step) * p1)
                assert not roots_stable(p0 + (edge + outward * step) * p1)
