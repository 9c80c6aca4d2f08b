"""The matrix exponential, in numpy alone: scipy.linalg costs a third to a half of a second to
import, more than a whole design, and the sampled loop and the drive simulation need only e^M
of small matrices."""

from __future__ import annotations

import math

import numpy as np


def expm(m: np.ndarray) -> np.ndarray:
    """e^m by scaling and squaring with the diagonal [8/8] Pade approximant.

    With ||m / 2^j||_1 <= 1/2 the Pade error is below 1e-18 relative, far under rounding;
    the tests compare with scipy.linalg.expm."""
    norm = float(np.max(np.sum(np.abs(m), axis=0))) if m.size else 0.0
    squarings = max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0
    a = m / 2.0**squarings
    order = 8
    c = 1.0
    numerator = np.eye(m.shape[0])
    denominator = np.eye(m.shape[0])
    power = np.eye(m.shape[0])
    for k in range(1, order + 1):
        c = c * (order - k + 1) / (k * (2 * order - k + 1))
        power = power @ a
        numerator = numerator + c * power
        denominator = denominator + (-1) ** k * c * power
    result = np.linalg.solve(denominator, numerator)
    for _ in range(squarings):
        result = result @ result
    return result
