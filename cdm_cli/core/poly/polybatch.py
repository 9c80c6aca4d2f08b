"""Polynomial arithmetic on stacks of polynomials: one row per polynomial.

Coefficients are ascending here (c[:, j] multiplies s^j), as in
numpy.polynomial; rows may carry leading zeros. These loops run over the
(small) degree and vectorize over the rows, so a sweep of 10,000 loops costs
a handful of array operations.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..numerics.arrays import Coefficients, FloatArray, IntArray


def stack_high_first(polynomials: Iterable[Coefficients | float], width: int | None = None) -> FloatArray:
    """Polynomials of any degrees, highest power first, as the rows of one array, zero-padded in
    front to `width` (default: the widest); the form loop_margins_rows takes."""
    rows = [np.atleast_1d(np.asarray(p, dtype=np.float64)) for p in polynomials]
    width = max(p.size for p in rows) if width is None else width
    # One zero array filled row by row: np.pad per row costs ~40 us each, the most of a vary block's stacking.
    stacked = np.zeros((len(rows), width))
    for k, p in enumerate(rows):
        if p.size > width:
            raise ValueError(f"a polynomial of {p.size} coefficients does not fit in width {width}")
        stacked[k, width - p.size :] = p
    return stacked


def polymul(a: FloatArray, b: FloatArray) -> FloatArray:
    out = np.zeros((a.shape[0], a.shape[1] + b.shape[1] - 1), dtype=np.result_type(a, b))
    for j in range(b.shape[1]):
        out[:, j : j + a.shape[1]] += a * b[:, j : j + 1]
    return out


def polyadd(a: FloatArray, b: FloatArray) -> FloatArray:
    width = max(a.shape[1], b.shape[1])
    out = np.zeros((a.shape[0], width), dtype=np.result_type(a, b))
    out[:, : a.shape[1]] += a
    out[:, : b.shape[1]] += b
    return out


def polyder(c: FloatArray) -> FloatArray:
    if c.shape[1] < 2:
        return np.zeros((c.shape[0], 1))
    return c[:, 1:] * np.arange(1, c.shape[1])


def polyval(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Row k of c evaluated at every entry of row k of x (Horner)."""
    result = np.zeros(x.shape, dtype=np.result_type(x, c))
    for j in range(c.shape[1] - 1, -1, -1):
        result = result * x + c[:, j : j + 1]
    return result


def mirror(c: FloatArray) -> FloatArray:
    """p(-s)."""
    return c * np.power(-1.0, np.arange(c.shape[1]))


def even_at_jw(even: FloatArray) -> FloatArray:
    """The polynomial in x = w^2 equal to an even polynomial in s at s = jw (s^2 = -x)."""
    part = even[:, 0::2]
    return part * np.power(-1.0, np.arange(part.shape[1]))


def odd_at_jw(c: FloatArray) -> FloatArray:
    """h(x) with odd part of c at s = jw equal to j w h(w^2)."""
    part = c[:, 1::2]
    return part * np.power(-1.0, np.arange(part.shape[1]))


def power_of_two_balance(
    numerator: FloatArray, denominator: FloatArray
) -> tuple[FloatArray, FloatArray, IntArray, IntArray]:
    """Rows rescaled exactly by powers of two: s = 2^e sigma with e from the denominator's extreme
    non-zero coefficients, then each polynomial divided by 2^m so its largest coefficient is near 1.

    CDM polynomials of high order spread their coefficients over hundreds of decades (all gamma 2,
    order 23: a_n = 7e-77), and the products |P|^2 behind |S| underflow; the balanced rows keep
    them in range. Returns the rows, e, and m_num - m_den (|num/den| = 2^(m_num - m_den) |scaled|).
    """
    width = denominator.shape[1]
    nonzero = denominator != 0
    low = np.argmax(nonzero, axis=1)
    high = width - 1 - np.argmax(nonzero[:, ::-1], axis=1)
    rows = np.arange(denominator.shape[0])
    with np.errstate(divide="ignore", invalid="ignore"):
        spread = (np.log2(np.abs(denominator[rows, low])) - np.log2(np.abs(denominator[rows, high]))) / (high - low)
    e = np.where((high > low) & np.isfinite(spread), np.round(spread), 0.0).astype(int)

    def scaled(c: FloatArray) -> tuple[FloatArray, IntArray]:
        shifts = e[:, None] * np.arange(c.shape[1])[None, :]
        exponents = np.where(c != 0, np.frexp(c)[1] + shifts, np.iinfo(np.int64).min)
        m = np.max(exponents, axis=1)
        m = np.where(m == np.iinfo(np.int64).min, 0, m)
        return np.ldexp(c, shifts - m[:, None]), m

    n, m_n = scaled(numerator)
    d, m_d = scaled(denominator)
    return n, d, e, m_n - m_d


def roots(c: np.ndarray) -> np.ndarray:
    """All roots of every row, NaN-padded to the widest degree.

    Rows are grouped by their true degree (leading zeros dropped) and by their
    roots at exactly 0 (zero coefficients of the lowest powers: s^2 of a
    two-mass loop makes them). Those are exact and set as such; the rest of each
    group is solved by the eigenvalues of its companion matrices, one size smaller
    per zero root (an 8 x 8 eigenproblem costs about a third more than a 7 x 7).
    """
    k, m = c.shape
    out = np.full((k, max(m - 1, 1)), np.nan, dtype=complex)
    nonzero = c != 0
    degree = np.where(nonzero.any(axis=1), m - 1 - np.argmax(nonzero[:, ::-1], axis=1), 0)
    zeros = np.where(nonzero.any(axis=1), np.argmax(nonzero, axis=1), 0)
    for d, z in set(zip(degree.tolist(), zeros.tolist())):
        if d < 1:
            continue
        rows = np.nonzero((degree == d) & (zeros == z))[0]
        out[rows, :z] = 0.0
        n = d - z
        if n < 1:
            continue
        monic = c[rows, z:d] / c[rows, d : d + 1]
        companion = np.zeros((rows.size, n, n))
        companion[:, 1:, :-1] = np.eye(n - 1)
        companion[:, :, -1] = -monic
        out[rows, z:d] = np.linalg.eigvals(companion)
    return out


def positive_real_roots(c: np.ndarray, tolerance: float = 1e-7, polish: int = 2) -> np.ndarray:
    """Positive real roots of every row, NaN where a root is complex, negative or missing.

    A root counts as real when |Im| <= tolerance * max(1, |root|); a few Newton
    steps then polish it on the polynomial itself.
    """
    r = roots(c)
    real = np.abs(r.imag) <= tolerance * np.maximum(1.0, np.abs(r))
    x = np.where(real & (r.real > 0), r.real, np.nan)
    derivative = polyder(c)
    for _ in range(polish):
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # inf/inf: that root stays unpolished
            step = polyval(x, c) / polyval(x, derivative)
        x = np.where(np.isfinite(step), x - step, x)
    return np.where(x > 0, x, np.nan)
