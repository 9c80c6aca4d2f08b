"""Characteristic ratios, tau, stability limits and the exact Hurwitz test."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from cdm_cli.core.poly.ratios import (
    characteristic_ratios,
    coefficients_from_ratios,
    is_hurwitz,
    stability_limits,
    time_constant,
)

PAPER_001_EXAMPLE = [0.25, 1, 2, 2, 1, 0.2]  # P(s) of section 2.4, paper 001


def test_paper_001_coefficient_diagram_example():
    """Paper 001, section 2.4: gamma = [2.5, 2, 2, 2], tau = 5, gamma* = [0.5, 0.9, 1, 0.5].

    The paper lists them highest index first; here gamma_1 is first.
    """
    np.testing.assert_allclose(characteristic_ratios(PAPER_001_EXAMPLE), [2.5, 2, 2, 2], rtol=1e-15)
    assert time_constant(PAPER_001_EXAMPLE) == pytest.approx(5.0, rel=1e-15)
    np.testing.assert_allclose(stability_limits([2.5, 2, 2, 2]), [0.5, 0.9, 1.0, 0.5], rtol=1e-15)


def test_coefficients_from_ratios_rebuilds_the_example():
    np.testing.assert_allclose(coefficients_from_ratios([2.5, 2, 2, 2], 5.0, 0.2), PAPER_001_EXAMPLE, rtol=1e-14)


def test_a_k_matches_the_product_form_of_eq_A8():
    """(A.8): a_k = tau^k a0 / prod_{j<k} gamma_j^(k-j), written out for k = 4."""
    g1, g2, g3 = 2.7, 1.9, 3.1
    tau, a0 = 1.7, 0.3
    a = coefficients_from_ratios([g1, g2, g3], tau, a0)[::-1]
    assert a[4] == pytest.approx(tau**4 * a0 / (g3 * g2**2 * g1**3), rel=1e-14)


ratio = st.floats(0.3, 6.0)


@settings(max_examples=200, deadline=None)
@given(st.lists(ratio, min_size=1, max_size=9), st.floats(0.01, 100.0), st.floats(1e-3, 1e3))
def test_round_trip_ratios_to_coefficients_and_back(gammas, tau, a0):
    coefficients = coefficients_from_ratios(gammas, tau, a0)
    np.testing.assert_allclose(characteristic_ratios(coefficients), gammas, rtol=1e-11)
    assert time_constant(coefficients) == pytest.approx(tau, rel=1e-13)
    assert coefficients[-1] == pytest.approx(a0, rel=1e-15)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.1, 10.0), min_size=3, max_size=9))
def test_round_trip_coefficients_to_ratios_and_back(coefficients):
    rebuilt = coefficients_from_ratios(
        characteristic_ratios(coefficients), time_constant(coefficients), coefficients[-1]
    )
    np.testing.assert_allclose(rebuilt, coefficients, rtol=1e-11)


@pytest.mark.parametrize(
    "coefficients, expected",
    [
        ([1, 3, 3, 1], True),  # (s + 1)^3
        ([1, 1, 1, 1], False),  # (s + 1)(s^2 + 1): roots on the jw axis
        ([1, 1, 4, 30], False),  # Routh: 1*4 - 30 < 0
        ([1, 0, 1], False),
        ([1, -1, 2], False),
        ([0.25, 1, 2, 2, 1, 0.2], True),
        ([2.0, 5.0], True),
        ([-1, -3, -3, -1], True),  # sign of the polynomial does not matter
    ],
)
def test_hurwitz_known_cases(coefficients, expected):
    assert is_hurwitz(coefficients) is expected


@settings(max_examples=300, deadline=None)
@given(st.lists(st.complex_numbers(max_magnitude=5.0, allow_nan=False, allow_infinity=False), min_size=1, max_size=4))
def test_hurwitz_agrees_with_roots_away_from_the_boundary(roots):
    """A polynomial built from chosen roots: Hurwitz iff every real part is negative."""
    roots = [r for r in roots if abs(r.real) > 1e-2]
    assume(roots)
    full = roots + [r.conjugate() for r in roots if abs(r.imag) > 1e-9]
    coefficients = np.real(np.poly(full))
    assert is_hurwitz(coefficients) is all(r.real < 0 for r in roots)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.lists(st.floats(-0.5, 3.0), min_size=6, max_size=6), min_size=1, max_size=40))
def test_row_wise_hurwitz_agrees_with_the_exact_test(rows):
    from cdm_cli.core.poly.ratios import is_hurwitz_rows

    coefficients = np.array(rows)
    coefficients[:, 0] = np.where(coefficients[:, 0] == 0, 1.0, coefficients[:, 0])
    expected = [is_hurwitz(row) for row in coefficients]
    assert is_hurwitz_rows(coefficients).tolist() == expected


def test_row_wise_hurwitz_on_stable_designs():
    """Nominal 5th-order polynomials at many tau are all stable; the same with gamma_2 = 0.5 are not
    (Theorem 3 of paper 001: gamma_1 gamma_2 <= 1)."""
    from cdm_cli.core.poly.ratios import is_hurwitz_rows

    taus = np.linspace(0.1, 10, 50)
    stable = np.array([coefficients_from_ratios([2.5, 2, 2, 2], t) for t in taus])
    unstable = np.array([coefficients_from_ratios([1.5, 0.5, 2, 2], t) for t in taus])
    assert is_hurwitz_rows(stable).all()
    assert not is_hurwitz_rows(unstable).any()
