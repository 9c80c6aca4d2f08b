"""Sensitivity of the all-pole G = a0/P to each characteristic ratio, eq. (6) of paper 000.

Derivation. With tau and a0 held, (A.8) gives a_k = a0 tau^k / prod_{j<k} g_j^(k-j), so
    d a_k / d g_i = -(k - i) a_k / g_i   for k > i,   and 0 for k <= i.
As G = a0/P, dG/G = -dP/P, hence
    S_gi(s) = (dG/G) / (dg_i/g_i) = -(g_i / P) dP/dg_i = sum_{k>i} (k - i) a_k s^k / P(s).
S_gi(0) = 0 and S_gi(jw) -> n - i as w -> infinity.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .margins import magnitude_peaks
from .ratios import coefficients_from_ratios


@dataclass(frozen=True)
class Sensitivities:
    gamma: tuple[float, ...]
    tau: float
    numerators: np.ndarray  # row i-1: numerator of S_gi, highest power first
    denominator: np.ndarray  # P, highest power first
    peak: np.ndarray  # max_w |S_gi(jw)|
    peak_frequency: np.ndarray

    def magnitude(self, omega: np.ndarray) -> np.ndarray:
        """|S_gi(jw)|, one row per ratio."""
        s = 1j * np.asarray(omega, dtype=float)
        return np.abs(np.array([np.polyval(n, s) for n in self.numerators]) / np.polyval(self.denominator, s))


def ratio_sensitivities(gammas: Sequence[float], tau: float = 1.0) -> Sensitivities:
    a = coefficients_from_ratios(gammas, tau)[::-1]  # ascending, a0 = 1
    n = a.size - 1
    numerators = np.zeros((n - 1, n + 1))  # ascending
    for i in range(1, n):
        k = np.arange(i + 1, n + 1)
        numerators[i - 1, k] = (k - i) * a[k]
    denominator = np.broadcast_to(a, numerators.shape)
    peak, where = magnitude_peaks(numerators, np.ascontiguousarray(denominator))
    return Sensitivities(
        gamma=tuple(float(g) for g in gammas), tau=float(tau), numerators=numerators[:, ::-1].copy(),
        denominator=a[::-1].copy(), peak=peak, peak_frequency=where,
    )
