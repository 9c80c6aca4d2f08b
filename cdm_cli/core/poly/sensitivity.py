"""Sensitivity of the all-pole G = a0/P to each characteristic ratio, eq. (6) of paper 000.

Derivation. With tau and a0 held, (A.8) gives a_k = a0 tau^k / prod_{j<k} g_j^(k-j), so
    d a_k / d g_i = -(k - i) a_k / g_i   for k > i,   and 0 for k <= i.
As G = a0/P, dG/G = -dP/P, hence
    S_gi(s) = (dG/G) / (dg_i/g_i) = -(g_i / P) dP/dg_i = sum_{k>i} (k - i) a_k s^k / P(s).
S_gi(0) = 0 and S_gi(jw) -> n - i as w -> infinity.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InfeasibleDesign
from ..numerics.arrays import Coefficients, FloatArray
from ..numerics.margins import magnitude_peaks
from .ratios import coefficients_from_ratios


@dataclass(frozen=True)
class Sensitivities:
    """S_gi for ratios gamma and time constant tau. numerators and denominator are those of tau = 1
    (Theorem 4: S_gi(s; tau) = S_gi(tau s; 1)), so that tau never takes them out of floating point."""

    gamma: tuple[float, ...]
    tau: float
    numerators: FloatArray  # row i-1: numerator of S_gi at tau = 1, highest power first
    denominator: FloatArray  # P at tau = 1, highest power first
    peak: FloatArray  # max_w |S_gi(jw)|
    peak_frequency: FloatArray  # rad/s for this tau; inf where the peak is the limit w -> inf

    def magnitude(self, omega: Coefficients) -> FloatArray:
        """|S_gi(jw)|, one row per ratio."""
        x = np.asarray(omega, dtype=np.float64) * self.tau
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            # Above |s| = 1 both polynomials are divided by s^n (evaluated in 1/s), so that a large
            # w * tau gives the limit n - i instead of inf/inf.
            low: FloatArray = np.abs(
                np.array([np.polyval(c, 1j * x) for c in self.numerators]) / np.polyval(self.denominator, 1j * x)
            )
            t = -1j / x  # not 1 / (1j x): at x = inf (w tau beyond double precision) 1j * inf is nan + inf j
            high: FloatArray = np.abs(
                np.array([np.polyval(c[::-1], t) for c in self.numerators]) / np.polyval(self.denominator[::-1], t)
            )
        return np.where(x <= 1.0, low, high)


_PEAK_TOLERANCE = 1e-6  # relative: a peak less certain than this is refused, not printed


def _refuse_uncertain_peaks(
    gammas: Coefficients, a: FloatArray, peak: FloatArray, where: FloatArray, tau: float
) -> None:
    """Refuse the peaks that double precision does not give to _PEAK_TOLERANCE.

    Near a root of P at or beside the imaginary axis, |P(jw)| is a small part d of its terms
    sum |a_k| w^k, and rounding leaves it only to about n eps / d: gamma = [1, 1 + 1e-10] (stable,
    its peak 3.16e10) comes out 1e-7 off, and gamma = 1e-20 (|P| = 1e-50 of its terms) anything."""
    finite = np.isfinite(where)
    w = np.where(finite, where, 0.0)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        size = np.polynomial.polynomial.polyval(w, np.abs(a))
        value = np.abs(np.polynomial.polynomial.polyval(1j * w, a))
        bound = np.where(finite, a.size * np.finfo(float).eps * size / value, 0.0)
    uncertain = ~np.isfinite(peak) | ~(bound <= _PEAK_TOLERANCE)
    if np.any(uncertain):
        i = int(np.argmax(uncertain))
        about = f"about {peak[i]:.6g}" if np.isfinite(peak[i]) else "unbounded"
        raise InfeasibleDesign(
            f"gamma = {list(gammas)}: near w = {where[i] / tau:.6g} rad/s P(jw) is only {value[i] / size[i]:.1e} of "
            f"its terms (a root on or next to the imaginary axis), so max |S_gamma_{i + 1}| ({about}) is not "
            f"certain to {_PEAK_TOLERANCE:g} in double precision"
        )


def ratio_sensitivities(gammas: Coefficients, tau: float = 1.0) -> Sensitivities:
    with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
        a = coefficients_from_ratios(gammas, 1.0)[::-1]  # ascending, a0 = 1, tau = 1
    smallest = np.finfo(float).tiny
    if not np.all(np.isfinite(a)) or np.any(np.abs(a) < smallest):
        raise InfeasibleDesign(
            f"gamma = {list(gammas)} leaves floating point: the coefficients of (A.8), "
            f"a_k = 1/prod g_j^(k-j), reach {np.min(np.abs(a)):.3g} to {np.max(np.abs(a)):.3g}"
        )
    n = a.size - 1
    numerators = np.zeros((n - 1, n + 1))  # ascending
    for i in range(1, n):
        k = np.arange(i + 1, n + 1)
        numerators[i - 1, k] = (k - i) * a[k]
    denominator = np.broadcast_to(a, numerators.shape)
    peak, where = magnitude_peaks(numerators, np.ascontiguousarray(denominator))
    _refuse_uncertain_peaks(gammas, a, peak, where, tau)
    with np.errstate(over="ignore", under="ignore"):
        frequency = where / tau
    if np.any((frequency == 0) & (where > 0)) or np.any(np.isinf(frequency) & np.isfinite(where)):
        raise InfeasibleDesign(
            f"tau = {tau!r} takes the peak frequencies of S_gamma_i (up to {np.max(where[np.isfinite(where)], initial=0):.3g} / tau rad/s) "
            "out of floating point"
        )
    return Sensitivities(
        gamma=tuple(float(g) for g in gammas),
        tau=float(tau),
        numerators=numerators[:, ::-1].copy(),
        denominator=a[::-1].copy(),
        peak=peak,
        peak_frequency=frequency,
    )
