"""Roots with error bounds (core/poly/roots.py) against closed forms and 50-digit mpmath.

Reference: (s + 1)^n + 1/2 has the roots -1 + 2^(-1/n) e^(j (2m + 1) pi / n), m = 0..n-1 (closed
form). Its binomial coefficients are exact in floats up to order 56, so the polynomial is exactly
the one the closed form solves. The companion eigenvalues at order 50 gave real parts -2.875 to -0.0157 where
the truth is -1.984 to -0.0157: the left roots are lost in rounding. (Quoted elsewhere as
-1.986 to -0.0138: those are -1 -+ 2^(-1/50), the circle the roots lie on, not roots.)
"""

import json

import mpmath as mp
import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app
from cdm_cli.core.numerics.margins import loop_margins
from cdm_cli.core.poly.analysis import analyze
from cdm_cli.core.poly.roots import ROOT_TOLERANCE, certified_roots

runner = CliRunner()


def _closed_form(n):
    return -1 + 0.5 ** (1 / n) * np.exp(1j * (2 * np.arange(n) + 1) * np.pi / n)


def _lag_chain(n):
    p = np.poly([-1.0] * n)
    p[-1] += 0.5
    return p


@pytest.mark.parametrize("order, least_listed", [(10, 10), (20, 8), (30, 4), (50, 4)])
def test_listed_roots_are_the_closed_form_roots_to_the_digits_printed(order, least_listed):
    """Every listed root is a distinct closed-form root, within its bound and within ROOT_TOLERANCE
    of its modulus; every finite bound holds for the unlisted ones too. Order 10 lists all; the
    roots near s = 0 stay listed at order 50 (they are well conditioned: sum |a_k| |r|^k is small)."""
    truth = _closed_form(order)
    roots = certified_roots(_lag_chain(order))
    assert len(roots) == order
    matched = set()
    for r in roots:
        nearest = int(np.argmin(np.abs(truth - r.computed)))
        if np.isfinite(r.error_bound):
            assert abs(truth[nearest] - r.computed) <= r.error_bound
        if r.value is not None:
            assert abs(truth[nearest] - r.value) <= ROOT_TOLERANCE * abs(truth[nearest])
            assert abs(truth[nearest].real - r.value.real) <= ROOT_TOLERANCE * abs(truth[nearest].real)
            assert nearest not in matched
            matched.add(nearest)
    assert len(matched) >= least_listed
    if order == 10:
        assert len(matched) == order
    if order == 50:  # the wrong left-most real part of the companion eigenvalues is never listed
        assert min(r.value.real for r in roots if r.value is not None) > -1.0


def test_well_conditioned_roots_are_all_listed_against_mpmath():
    """Paper 001's PID loop 0.25 s^5 + s^4 + 2 s^3 + 2 s^2 + s + 0.2 and a real-root example
    (s + 1)(s + 2)(s + 3) 10^3 scaled in time: every root listed, against 50-digit mpmath.polyroots;
    a real root is printed with imaginary part exactly 0."""
    for p in ([0.25, 1, 2, 2, 1, 0.2], list(np.poly([-1e3, -2e3, -3e3]))):
        with mp.workdps(50):
            reference = sorted(
                (complex(r) for r in mp.polyroots([mp.mpf(c) for c in p], maxsteps=200, extraprec=200)),
                key=lambda r: (r.real, r.imag),
            )
        roots = certified_roots(p)
        assert all(r.value is not None for r in roots)
        for r, ref in zip(roots, reference):
            assert abs(r.value - ref) <= max(r.error_bound, 1e-15 * abs(ref))
            assert r.error_bound <= 1e-10 * abs(ref)
            if abs(ref.imag) < 1e-30:
                assert r.value.imag == 0.0


def test_a_triple_root_is_not_listed():
    """(s + 1)^3: the computed roots are off by about eps^(1/3) = 6e-6, more than the six digits allow."""
    roots = certified_roots([1, 3, 3, 1])
    assert all(r.value is None for r in roots)
    assert "not listed" in analyze([1, 3, 3, 1]).roots_note


def test_loop_and_design_report_only_certain_roots(tmp_path):
    """cdm loop on 1/(s+1)^50 with Bc = 0.5: listed roots match the closed form, the others are null
    with a note; stability is the Routh test (stable). The closed-loop poles of Margins alike."""
    den = np.poly([-1.0] * 50)
    spec = f"plant:\n  num: [1]\n  den: {den.tolist()}\ncontroller:\n  Ac: [1]\n  Bc: [0.5]\n"
    (tmp_path / "lags.yaml").write_text(spec)
    result = runner.invoke(app, ["loop", str(tmp_path / "lags.yaml"), "-f", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    truth = _closed_form(50)
    listed = [complex(r["re"], r["im"]) for r in data["roots"] if r["re"] is not None]
    assert 4 <= len(listed) < 50 and data["stable"] is True and "not listed" in data["roots_note"]
    assert all(np.min(np.abs(truth - r)) <= ROOT_TOLERANCE * abs(r) for r in listed)
    assert all(r["damping"] is None for r in data["roots"] if r["re"] is None)
    margins = loop_margins([0.5], den)
    poles = [p for p in margins.closed_loop_poles if p is not None]
    assert len(poles) == len(listed) and margins.closed_loop_poles_note
    assert all(np.min(np.abs(truth - p)) <= ROOT_TOLERANCE * abs(p) for p in poles)


@pytest.mark.parametrize("unit", [1e-3, 1.0, 7.3e4])
def test_the_time_unit_never_changes_which_roots_are_listed(unit):
    """s -> s / unit scales every root by unit and leaves the relative bounds alike (GUIDE 6):
    (s + 1)^20 + 0.5 and paper 001's PID loop, in three time units."""
    for p in (_lag_chain(20), np.array([0.25, 1, 2, 2, 1, 0.2])):
        n = p.size - 1
        scaled = p / unit ** np.arange(n, -1, -1)  # roots of p(s / unit)... times unit
        base, other = certified_roots(p), certified_roots(scaled)
        assert [r.value is None for r in base] == [r.value is None for r in other]
        for a, b in zip(base, other):
            if a.value is not None:
                assert b.value == pytest.approx(a.value * unit, rel=2 * ROOT_TOLERANCE)


def test_batched_roots_set_exact_zero_roots_and_solve_the_rest():
    """polybatch.roots splits off the roots at exactly 0 (zero lowest coefficients, as the s^2 of a
    two-mass loop gives the phase-crossing and |S| polynomials) and solves the rest: rows of the
    same degree with different numbers of zero roots, against the factors they were built from."""
    import numpy as np

    from cdm_cli.core.poly import polybatch as pb

    ascending = np.array(
        [
            np.polynomial.polynomial.polyfromroots([0, 0, -1, -2]),  # s^2 (s + 1)(s + 2)
            np.polynomial.polynomial.polyfromroots([-1, -2, -3, 4]),  # no zero root
            np.polynomial.polynomial.polyfromroots([0, 0, 0, 0]),  # s^4
            np.concatenate((np.polynomial.polynomial.polyfromroots([0, -1]), [0, 0])),  # degree 2, padded
        ]
    )
    found = pb.roots(ascending)
    expected = [[0, 0, -1, -2], [-1, -2, -3, 4], [0, 0, 0, 0], [0, -1]]
    for row, roots in zip(found, expected):
        listed = np.sort_complex(row[~np.isnan(row)])
        np.testing.assert_allclose(listed, np.sort_complex(np.array(roots, dtype=complex)), atol=1e-12)
        assert np.sum(listed == 0) == roots.count(0)  # exactly zero, not 1e-17


def test_stacked_polynomials_are_zero_padded_in_front():
    """stack_high_first against the rows written out by hand: zeros in front of each polynomial,
    highest power first, to the widest or to a given width; a wider polynomial than the width is refused."""
    from cdm_cli.core.poly.polybatch import stack_high_first

    rows = [[2.0, 3.0], 5.0, np.array([1.0, -1.0, 0.5, 4.0])]
    assert stack_high_first(rows).tolist() == [[0, 0, 2, 3], [0, 0, 0, 5], [1, -1, 0.5, 4]]
    assert stack_high_first(rows, 5).tolist() == [[0, 0, 0, 2, 3], [0, 0, 0, 0, 5], [0, 1, -1, 0.5, 4]]
    assert stack_high_first([], 3).shape == (0, 3)
    with pytest.raises(ValueError, match="does not fit"):
        stack_high_first(rows, 3)
