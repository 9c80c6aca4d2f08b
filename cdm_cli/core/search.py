"""The smallest gamma_1 with a non-overshooting step response (Fig. 2 of paper 000).

Criterion: the all-pole G = a0/P with ratios [gamma_1, 2, 2, ...] and tau = 1
does not overshoot when its exact step response never exceeds the final value
by more than OVERSHOOT_TOLERANCE (relative; 1e-6, i.e. 1e-4 %). Overshoot falls
as gamma_1 grows, so the smallest such gamma_1 is found by bisection to
GAMMA1_RESOLUTION. tau does not matter (Theorem 4 only rescales time).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import InfeasibleDesign
from .ratios import coefficients_from_ratios
from .response import StepMetrics, step_metrics

OVERSHOOT_TOLERANCE = 1e-6
GAMMA1_RESOLUTION = 1e-6


@dataclass(frozen=True)
class Gamma1Result:
    order: int
    gamma1: float
    others: float
    response: StepMetrics  # at the gamma_1 found, tau = 1


def overshoot_fraction(order: int, gamma1: float, others: float = 2.0) -> float:
    den = coefficients_from_ratios([gamma1] + [others] * (order - 2), 1.0)
    metrics = step_metrics([den[-1]], den)
    return float("inf") if metrics is None else metrics.overshoot_pct / 100.0


def smallest_nonovershooting_gamma1(order: int, others: float = 2.0, low: float = 1.0, high: float = 6.0) -> Gamma1Result:
    """Bisection on gamma_1 in [low, high] for the criterion above."""
    if order < 3:
        raise ValueError("the order must be 3 or more (gamma_1 and at least one other ratio)")
    if overshoot_fraction(order, high, others) > OVERSHOOT_TOLERANCE:
        raise InfeasibleDesign(
            f"no gamma_1 up to {high} gives a non-overshooting response at order {order} "
            f"with the other ratios {others:g}"
        )
    while high - low > GAMMA1_RESOLUTION:
        middle = 0.5 * (low + high)
        if overshoot_fraction(order, middle, others) > OVERSHOOT_TOLERANCE:
            low = middle
        else:
            high = middle
    den = coefficients_from_ratios([high] + [others] * (order - 2), 1.0)
    return Gamma1Result(order, high, others, step_metrics([den[-1]], den))
