"""The matrix exponential, in numpy alone: scipy.linalg costs a third to a half of a second to
import, more than a whole design, and the sampled loop and the drive simulation need only e^M
of small matrices."""

from __future__ import annotations

import math

import numpy as np


def expm(m: np.ndarray) -> np.ndarray:
    """e^m by scaling and squaring with the diagonal [8/8] Pade approximant; m (n, n), or a stack
    (..., n, n) of matrices, each scaled and squared by its own norm (the same arithmetic as alone).

    With ||m / 2^j||_1 <= 1/2 the Pade error is below 1e-18 relative, far under rounding;
    the tests compare with scipy.linalg.expm."""
    norms = np.max(np.sum(np.abs(m), axis=-2), axis=-1) if m.size else np.zeros(m.shape[:-2])
    squarings = np.array(
        [max(0, int(math.ceil(math.log2(norm / 0.5)))) if norm > 0.5 else 0 for norm in norms.ravel().tolist()],
        dtype=int,
    ).reshape(norms.shape)
    a = m / (2.0**squarings)[..., None, None]
    order = 8
    c = 1.0
    numerator = np.broadcast_to(np.eye(m.shape[-1]), m.shape)
    denominator = numerator
    power = numerator
    for k in range(1, order + 1):
        c = c * (order - k + 1) / (k * (2 * order - k + 1))
        power = power @ a
        numerator = numerator + c * power
        denominator = denominator + (-1) ** k * c * power
    result = np.linalg.solve(denominator, numerator)
    for j in range(int(np.max(squarings, initial=0))):
        if result.ndim == 2:
            result = result @ result
        else:
            more = squarings > j  # the matrices squared j + 1 times or more
            result[more] = result[more] @ result[more]
    return result
