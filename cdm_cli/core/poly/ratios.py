"""Characteristic ratios, time constant and stability limits of a polynomial.

Coefficients are passed highest power first, as in numpy; ratio lists are
gamma_1 first, as in both papers. Paper 000 writes gamma_i, paper 001 alpha_i.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..numerics.arrays import BoolArray, Coefficients, FloatArray


def _ascending(coefficients_high_first: Coefficients) -> FloatArray:
    """Ascending coefficients along the last axis (rows of a 2-D array are polynomials)."""
    a = np.asarray(coefficients_high_first, dtype=np.float64)[..., ::-1]
    if a.ndim == 0 or a.shape[-1] < 2:
        raise ValueError("a polynomial of degree >= 1 is needed")
    return a


def characteristic_ratios(coefficients_high_first: Coefficients) -> FloatArray:
    """gamma_i = a_i^2 / (a_{i-1} a_{i+1}), i = 1..n-1 (eq. 4 of paper 000, eq. 2 of paper 001)."""
    a = _ascending(coefficients_high_first)
    return a[..., 1:-1] ** 2 / (a[..., :-2] * a[..., 2:])


def time_constant(coefficients_high_first: Coefficients) -> float | FloatArray:
    """tau = a_1 / a_0 (eq. 5 of paper 000, eq. 3 of paper 001); one per row of a 2-D array."""
    a = _ascending(coefficients_high_first)
    tau = a[..., 1] / a[..., 0]
    return float(tau) if np.ndim(tau) == 0 else tau


def coefficients_from_ratios(gammas: Coefficients, tau: float, a0: float = 1.0) -> FloatArray:
    """Coefficients (highest first) with the given ratios, tau and a_0.

    Eq. (A.8) of paper 000 / eq. (7) of paper 001:
    a_k = a_0 tau^k / (gamma_{k-1} gamma_{k-2}^2 ... gamma_1^{k-1}),
    evaluated by the equivalent recursion of the successive ratios,
    a_{k+1}/a_k = (a_k/a_{k-1}) / gamma_k, which is eq. (4) solved for a_{k+1}.
    The ratios, not a_k^2 / (gamma_k a_{k-1}), keep every intermediate within
    the range of the coefficients themselves (a_0 = 1e200 is representable,
    its square is not).
    """
    g = np.asarray(gammas, dtype=np.float64)
    a: FloatArray = np.empty(g.size + 2)
    a[0] = a0
    step = float(tau)  # a_1 / a_0
    a[1] = a0 * step
    for k in range(1, g.size + 1):
        step = step / g[k - 1]
        a[k + 1] = a[k] * step
    descending: FloatArray = a[::-1].copy()
    return descending


def stability_limits(gammas: Coefficients) -> FloatArray:
    """gamma_i* = 1/gamma_{i+1} + 1/gamma_{i-1}, gamma_0 = gamma_n = inf (eq. 4 of paper 001)."""
    g = np.asarray(gammas, dtype=np.float64)
    inv = np.concatenate(([0.0], 1.0 / g, [0.0]))
    return inv[2:] + inv[:-2]


def is_hurwitz(coefficients_high_first: Coefficients) -> bool:
    """Exact Hurwitz test: the Routh array in rational arithmetic.

    Each float is converted to the exact rational it stores, so the verdict is
    free of rounding: all roots lie in the open left half-plane iff every
    first-column entry is non-zero and of the sign of a_n. A zero entry
    (roots on or symmetric about the jw axis) therefore means "not Hurwitz".
    """
    return is_hurwitz_exact([Fraction(float(c)) for c in coefficients_high_first])


def is_hurwitz_exact(coefficients_high_first: Sequence[Fraction]) -> bool:
    """The Routh array of is_hurwitz on rationals as given (no float in between)."""
    coefficients = list(coefficients_high_first)
    while coefficients and coefficients[0] == 0:
        coefficients.pop(0)
    if len(coefficients) < 2:
        return False
    if coefficients[0] < 0:
        coefficients = [-c for c in coefficients]
    if any(c <= 0 for c in coefficients):
        return False
    upper = coefficients[0::2]
    lower = coefficients[1::2]
    degree = len(coefficients) - 1
    for _ in range(degree - 1):
        if lower[0] <= 0:
            return False
        lower_padded = lower + [Fraction(0)] * (len(upper) - len(lower) + 1)
        nxt = [(lower[0] * upper[j + 1] - upper[0] * lower_padded[j + 1]) / lower[0] for j in range(len(upper) - 1)]
        upper, lower = lower, nxt if nxt else [Fraction(0)]
    return bool(lower[0] > 0)


def is_hurwitz_rows(coefficients_high_first: FloatArray, ambiguity: float = 1e-9) -> BoolArray:
    """Hurwitz test of every row: the Routh array in floats, vectorized over rows.

    A row whose first-column entry comes within `ambiguity` (relative to its
    row) of zero is decided again exactly by is_hurwitz, so the verdict agrees
    with the exact test. Rows must have a non-zero leading coefficient.
    """
    c = np.asarray(coefficients_high_first, dtype=np.float64)
    c = c * np.sign(c[:, :1])
    stable: BoolArray = np.all(c > 0, axis=1)
    ambiguous = np.zeros(c.shape[0], dtype=bool)
    width = (c.shape[1] + 1) // 2
    upper = np.zeros((c.shape[0], width))
    lower = np.zeros((c.shape[0], width))
    upper[:, : c[:, 0::2].shape[1]] = c[:, 0::2]
    lower[:, : c[:, 1::2].shape[1]] = c[:, 1::2]
    for _ in range(c.shape[1] - 1):
        first = lower[:, 0]
        scale = np.maximum(np.max(np.abs(lower), axis=1), np.max(np.abs(upper), axis=1))
        # A tiny pivot, or an overflow it caused, leaves the float verdict in doubt.
        ambiguous |= (np.abs(first) <= ambiguity * scale) | ~np.isfinite(scale)
        stable &= first > 0
        safe = np.where(first == 0, 1.0, first)[:, None]
        following = np.zeros_like(upper)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            following[:, :-1] = (safe * upper[:, 1:] - upper[:, :1] * lower[:, 1:]) / safe
        upper, lower = lower, following
    for row in np.nonzero(ambiguous)[0]:
        stable[row] = is_hurwitz(c[row])
    return stable


def pulsatances(coefficients_high_first: Coefficients) -> FloatArray:
    """beta_i = a_i / a_{i+1}, i = 0..n-1 (eq. 5 of paper 001); gamma_i = beta_i / beta_{i-1} (6)."""
    a = _ascending(coefficients_high_first)
    return a[..., :-1] / a[..., 1:]


# Constants of the Lipatov-Sokolov conditions, Theorems 1 and 2 of paper 001.
LS_THEOREM_1 = 1.4656
LS_THEOREM_2 = 1.12374


@dataclass(frozen=True)
class Verdict:
    """A Lipatov-Sokolov condition: whether it holds, and the first index i (gamma_i) deciding it.

    For the sufficient conditions (Theorems 1, 2, 8) `index` is the first i where
    the condition fails; for Theorem 3 (instability) it is the first i where
    gamma_i gamma_{i+1} <= 1.
    """

    holds: bool
    index: int | None
    conclusion: str


def lipatov_sokolov(gammas: Coefficients, positive: bool = True) -> dict[str, Verdict]:
    """Theorems 1, 2, 3 and 8 of paper 001 for the ratios gamma_1..gamma_{n-1}.

    Every theorem presumes a polynomial with positive coefficients: the ratios of P(-s), whose
    roots are mirrored into the right half-plane, equal those of P(s). With positive=False (the
    coefficients are not all of one sign, or one is zero) none applies, and each verdict says so.

    Theorem 1: stable if sqrt(g_i g_{i+1}) > 1.4656, i = 1..n-2.
    Theorem 2: stable if g_i >= 1.12374 g_i*, i = 2..n-2 (g_i* of eq. 4).
    Theorem 3: unstable if g_i g_{i+1} <= 1 for some i = 1..n-2.
    Theorem 8: all roots real and negative if g_i > 4 for all i.
    Theorem 2 constrains five consecutive coefficients, so it says nothing below order 4.
    """
    if not positive:
        why = "does not apply: the coefficients are not all positive (P is not Hurwitz)"
        return {name: Verdict(False, None, why) for name in ("theorem1", "theorem2", "theorem3", "theorem8")}
    g = np.asarray(gammas, dtype=np.float64)
    star = stability_limits(g) if g.size else g

    def first(mask: np.ndarray, offset: int) -> int | None:
        hits = np.nonzero(mask)[0]
        return int(hits[0]) + offset if hits.size else None

    pairs = g[:-1] * g[1:]
    fail1 = first(~(np.sqrt(pairs) > LS_THEOREM_1), 1)
    fail2 = first(~(g[1:-1] >= LS_THEOREM_2 * star[1:-1]), 2) if g.size >= 3 else 2
    hit3 = first(pairs <= 1.0, 1)
    fail8 = first(~(g > 4.0), 1)
    return {
        "theorem1": Verdict(fail1 is None, fail1, "Hurwitz stable (sufficient)"),
        "theorem2": Verdict(fail2 is None, fail2, "Hurwitz stable (sufficient; order 4 and up)"),
        "theorem3": Verdict(hit3 is not None, hit3, "unstable"),
        "theorem8": Verdict(fail8 is None, fail8, "all roots real and negative (sufficient)"),
    }
