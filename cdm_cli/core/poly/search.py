"""The smallest gamma_1 with a non-overshooting step response (Fig. 2 of paper 000).

Criterion: the all-pole G = a0/P with ratios [gamma_1, 2, 2, ...] and tau = 1
does not overshoot when its exact step response never exceeds the final value
by more than OVERSHOOT_TOLERANCE (relative; 1e-6, i.e. 1e-4 %). Overshoot falls
as gamma_1 grows, so the smallest such gamma_1 is found by bisection to
GAMMA1_RESOLUTION. tau does not matter (Theorem 4 only rescales time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InfeasibleDesign
from ..response import StepMetrics, step_metrics, step_metrics_rows
from .ratios import coefficients_from_ratios

OVERSHOOT_TOLERANCE = 1e-6
GAMMA1_RESOLUTION = 1e-6
_LOOKAHEAD = 4  # bisection steps evaluated at once: the 15 midpoints they can visit, in one call


@dataclass(frozen=True)
class Gamma1Result:
    order: int
    gamma1: float
    others: float
    response: StepMetrics  # at the gamma_1 found, tau = 1


def overshoot_fraction(order: int, gamma1: float, others: float = 2.0) -> float:
    return overshoot_fractions(order, [gamma1], others)[0]


def overshoot_fractions(order: int, gamma1s: list[float], others: float = 2.0) -> list[float]:
    """overshoot_fraction of each gamma_1, the step responses computed together."""
    dens = [coefficients_from_ratios([g] + [others] * (order - 2), 1.0) for g in gamma1s]
    metrics = step_metrics_rows([[den[-1]] for den in dens], dens)
    return [float("inf") if m is None else m.overshoot_pct / 100.0 for m in metrics]


def _midpoints(low: float, high: float, depth: int) -> list[float]:
    """Every midpoint that `depth` bisection steps from [low, high] can visit, as they compute it."""
    if depth == 0:
        return []
    middle = 0.5 * (low + high)
    return [middle] + _midpoints(low, middle, depth - 1) + _midpoints(middle, high, depth - 1)


def smallest_nonovershooting_gamma1(
    order: int, others: float = 2.0, low: float = 1.0, high: float = 6.0
) -> Gamma1Result:
    """Bisection on gamma_1 in [low, high] for the criterion above (a few steps per call of the
    step-metric engine, see _LOOKAHEAD)."""
    if order < 3:
        raise ValueError("the order must be 3 or more (gamma_1 and at least one other ratio)")
    for gamma1 in (low, high):
        den = np.asarray(coefficients_from_ratios([gamma1] + [others] * (order - 2), 1.0))
        if not np.all(np.isfinite(den) & (den != 0)) or np.min(np.abs(den)) < np.finfo(float).tiny:
            raise InfeasibleDesign(
                f"at order {order} with the other ratios {others:g} (gamma_1 = {gamma1:g}) the coefficients of P leave "
                f"floating point: they run from {np.max(np.abs(den)):.3g} down to {np.min(np.abs(den)):.3g} (each "
                "a_(i+1) = a_i^2/(gamma_i a_(i-1))), so the order-"
                f"{order} polynomial cannot be formed"
            )
    if overshoot_fraction(order, high, others) > OVERSHOOT_TOLERANCE:
        raise InfeasibleDesign(
            f"no gamma_1 up to {high} gives a non-overshooting response at order {order} "
            f"with the other ratios {others:g}"
        )
    while high - low > GAMMA1_RESOLUTION:
        # The next bisection steps are taken from the fractions at all their possible midpoints,
        # computed in one call: the same steps, the same floating-point midpoints, fewer calls.
        candidates = _midpoints(low, high, _LOOKAHEAD)
        fraction = dict(zip(candidates, overshoot_fractions(order, candidates, others)))
        for _ in range(_LOOKAHEAD):
            if not high - low > GAMMA1_RESOLUTION:
                break
            middle = 0.5 * (low + high)
            if fraction[middle] > OVERSHOOT_TOLERANCE:
                low = middle
            else:
                high = middle
    den = coefficients_from_ratios([high] + [others] * (order - 2), 1.0)
    response = step_metrics([den[-1]], den)
    if response is None:  # the bisection keeps `high` on the side it measured as settling
        raise InfeasibleDesign(f"gamma_1 = {high}, others {others}: the polynomial is unstable")
    return Gamma1Result(order, high, others, response)
