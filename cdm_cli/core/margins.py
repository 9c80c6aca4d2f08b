"""Stability margins, Ms and Mt of a loop L = N/D under unit negative feedback.

Why not ``control.stability_margins``: the two-mass loop has undamped poles
and zeros on the jw axis. There the phase "crosses" -180 deg where |L| is 0 or
infinite, and the generic routine reports gain margins such as 1e-16; it also
does not check closed-loop stability, and its Ms misses w -> infinity for
biproper loops. Here every crossing is a root of a polynomial in x = w^2:

  |L(jw)| = 1        <=>  N(s)N(-s) - D(s)D(-s) = 0 at s = jw   (even in s)
  Im L(jw) = 0       <=>  odd part of N(s)D(-s) = 0 at s = jw
  d|S|^2/dx = 0      <=>  R'Q - RQ' = 0,  |S|^2 = R/Q = |D|^2 / |D+N|^2

Phase crossings at a jw-axis pole or zero of L (|N| or |D| vanishes there)
are not crossings of -1/k for any finite gain k, and are discarded.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.polynomial import polynomial as P

from .ratios import is_hurwitz

_REAL_ROOT_TOLERANCE = 1e-7
_VANISHING = 1e-9


@dataclass(frozen=True)
class Margins:
    """Margins of the loop; frequencies in rad per time unit of the model.

    phase_margin_deg is the margin at the |L| = 1 crossing whose phase is
    closest to -180 deg (all crossings are in gain_crossings_rad_s and
    phase_margins_deg). gain_margin is the upper gain margin (a factor, inf
    when no phase crossing limits it); gain_margin_lower is the largest gain
    reduction factor that destabilizes a conditionally stable loop, or None.
    """

    phase_margin_deg: float | None
    phase_margin_frequency_rad_s: float | None
    gain_crossings_rad_s: tuple[float, ...]
    phase_margins_deg: tuple[float, ...]
    gain_margin: float | None
    gain_margin_lower: float | None
    gain_margin_frequency_rad_s: float | None
    ms: float
    ms_frequency_rad_s: float
    mt: float
    mt_frequency_rad_s: float
    stable: bool
    closed_loop_poles: tuple[complex, ...]


def _at_jw_squared(even_ascending: np.ndarray) -> np.ndarray:
    """Polynomial in x = w^2 equal to an even polynomial in s evaluated at s = jw (s^2 = -x)."""
    coefficients = np.asarray(even_ascending[0::2], dtype=float)
    return coefficients * (-1.0) ** np.arange(coefficients.size)


def _mirror(ascending: np.ndarray) -> np.ndarray:
    """p(-s), ascending coefficients."""
    return ascending * (-1.0) ** np.arange(ascending.size)


def _positive_real_roots(ascending: np.ndarray, loose: bool = False) -> np.ndarray:
    ascending = np.trim_zeros(np.asarray(ascending, dtype=float), "b")
    if ascending.size < 2:
        return np.zeros(0)
    roots = P.polyroots(ascending)
    tolerance = 1e-3 if loose else _REAL_ROOT_TOLERANCE
    near_real = np.abs(roots.imag) <= tolerance * np.maximum(1.0, np.abs(roots))
    x = roots.real[near_real]
    x = x[x > 0]
    # Two Newton steps polish the roots found by the companion eigenvalues.
    derivative = P.polyder(ascending)
    for _ in range(2):
        slope = P.polyval(x, derivative)
        safe = slope != 0
        x[safe] = x[safe] - P.polyval(x[safe], ascending) / slope[safe]
    return np.sort(x[x > 0])


def _magnitude_peak(numerator: np.ndarray, denominator: np.ndarray) -> tuple[float, float]:
    """max over w >= 0, w -> inf included, of |num(jw)/den(jw)| and the w where it is reached."""
    r = _at_jw_squared(P.polymul(numerator, _mirror(numerator)))
    q = _at_jw_squared(P.polymul(denominator, _mirror(denominator)))
    stationary = P.polysub(P.polymul(P.polyder(r), q), P.polymul(r, P.polyder(q)))
    candidates = np.concatenate(([0.0], _positive_real_roots(stationary, loose=True)))
    with np.errstate(divide="ignore", invalid="ignore"):
        values = np.abs(P.polyval(candidates, r) / P.polyval(candidates, q))
    values = np.sqrt(np.where(np.isnan(values), 0.0, values))
    best = int(np.argmax(values))
    peak, where = float(values[best]), float(np.sqrt(candidates[best]))
    r_trim, q_trim = np.trim_zeros(r, "b"), np.trim_zeros(q, "b")
    if r_trim.size > q_trim.size:
        return float("inf"), float("inf")
    if r_trim.size == q_trim.size:
        at_infinity = float(np.sqrt(abs(r_trim[-1] / q_trim[-1])))
        if at_infinity > peak:
            return at_infinity, float("inf")
    return peak, where


def loop_margins(num: Sequence[float], den: Sequence[float]) -> Margins:
    """Margins of L = num/den (highest power first) under unit negative feedback."""
    n = np.asarray(num, dtype=float)[::-1]
    d = np.asarray(den, dtype=float)[::-1]
    closed = P.polyadd(d, n)
    closed_high_first = np.trim_zeros(closed[::-1], "f")
    stable = is_hurwitz(closed_high_first)
    poles = tuple(complex(p) for p in np.roots(closed_high_first))

    def loop_at(w: np.ndarray) -> np.ndarray:
        s = 1j * w
        return P.polyval(s, n) / P.polyval(s, d)

    def vanishes(coefficients: np.ndarray, w: np.ndarray) -> np.ndarray:
        value = np.abs(P.polyval(1j * w, coefficients))
        size = P.polyval(w, np.abs(coefficients))
        return value <= _VANISHING * size

    # Gain crossings |L(jw)| = 1.
    crossing_poly = _at_jw_squared(
        P.polysub(P.polymul(n, _mirror(n)), P.polymul(d, _mirror(d)))
    )
    w_gain = np.sqrt(_positive_real_roots(crossing_poly))
    w_gain = w_gain[np.abs(np.abs(loop_at(w_gain)) - 1.0) < 1e-6]
    phase_margins = (np.degrees(np.angle(loop_at(w_gain))) + 360.0) % 360.0 - 180.0
    if w_gain.size:
        worst = int(np.argmin(np.abs(phase_margins)))
        pm, w_pm = float(phase_margins[worst]), float(w_gain[worst])
    else:
        pm, w_pm = None, None

    # Phase crossings: L(jw) real and negative, |L| finite and non-zero.
    product = P.polymul(n, _mirror(d))
    odd = product[1::2]  # odd part of N(s)D(-s) is s * odd(s^2)
    w_phase = np.sqrt(_positive_real_roots(odd * (-1.0) ** np.arange(odd.size)))
    genuine = ~(vanishes(n, w_phase) | vanishes(d, w_phase))
    w_phase = w_phase[genuine]
    values = loop_at(w_phase)
    negative = values.real < 0
    w_phase, gains = w_phase[negative], -1.0 / values.real[negative]
    gm = gm_lower = w_gm = None
    if stable:
        above, below = gains > 1.0, gains < 1.0
        if np.any(above):
            k = int(np.argmin(np.where(above, gains, np.inf)))
            gm, w_gm = float(gains[k]), float(w_phase[k])
        else:
            gm = float("inf")
        if np.any(below):
            gm_lower = float(np.max(gains[below]))

    ms, w_ms = _magnitude_peak(d, closed)
    mt, w_mt = _magnitude_peak(n, closed)
    return Margins(
        phase_margin_deg=pm,
        phase_margin_frequency_rad_s=w_pm,
        gain_crossings_rad_s=tuple(float(w) for w in w_gain),
        phase_margins_deg=tuple(float(p) for p in phase_margins),
        gain_margin=gm,
        gain_margin_lower=gm_lower,
        gain_margin_frequency_rad_s=w_gm,
        ms=ms,
        ms_frequency_rad_s=w_ms,
        mt=mt,
        mt_frequency_rad_s=w_mt,
        stable=stable,
        closed_loop_poles=poles,
    )
