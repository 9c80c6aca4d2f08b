"""Target polynomials from time-domain specs: Steps 1-4 of paper 001, section 3.2."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ...errors import InfeasibleDesign
from ..numerics.arrays import Coefficients, FloatArray
from ..response import StepMetrics, step_metrics
from .analysis import theorem5_ratios
from .ratios import coefficients_from_ratios

Preset = Literal["nominal", "kessler", "theorem5"]


def preset_ratios(preset: Preset, order: int, gamma1: float | None = None) -> list[float]:
    """gamma_1..gamma_{n-1} of a named assignment for a polynomial of degree `order`.

    nominal: [2.5, 2, 2, ...] (eq. 7 of paper 000); kessler: all 2;
    theorem5: gamma_1 given (> 2), the rest by Theorem 5 (ii) of paper 001.
    """
    if order < 2:
        raise ValueError("the order must be 2 or more")
    if preset == "nominal":
        return [2.5] + [2.0] * (order - 2)
    if preset == "kessler":
        return [2.0] * (order - 1)
    if preset == "theorem5":
        if gamma1 is None or not gamma1 > 2:
            raise ValueError("the theorem5 preset needs gamma1 > 2 (Theorem 5 (i))")
        return theorem5_ratios(order, gamma1)
    raise ValueError(f"unknown preset {preset!r}")


@dataclass(frozen=True)
class TargetPolynomial:
    gamma: tuple[float, ...]
    tau: float
    coefficients: tuple[float, ...]  # highest power first
    unit_response: StepMetrics  # of the tau = 1 polynomial (Step 2)
    response: StepMetrics  # of G = a0/P at the chosen tau


def _representable(coefficients: FloatArray, what: str) -> FloatArray:
    if not np.all(np.isfinite(coefficients) & (coefficients > 0)):
        raise InfeasibleDesign(
            f"{what} has coefficients outside the range of double precision "
            f"({coefficients[0]:.3g} .. {coefficients[-1]:.3g}); choose a tau or ratios nearer 1"
        )
    return coefficients


def unit_step_metrics(gammas: Coefficients) -> StepMetrics:
    """Step 2: the step metrics of the all-pole G = a0/P at tau = 1, simulated exactly.

    They do not depend on a0, so a0 = 1 here: an a0 of 1e200 scales the target, not its response.
    """
    unit = _representable(coefficients_from_ratios(gammas, 1.0), "the tau = 1 polynomial")
    metrics = step_metrics([1.0], unit)
    if metrics is None:
        raise InfeasibleDesign(f"the ratios {list(gammas)} give an unstable polynomial: no step response to scale")
    return metrics


def compose_target(
    gammas: Coefficients,
    *,
    tau: float | None = None,
    rise_time: float | None = None,
    settling_time: float | None = None,
    a0: float = 1.0,
) -> TargetPolynomial:
    """Steps 1-3: the polynomial with the given ratios whose tau meets one time spec.

    Theorem 4: polynomials with equal ratios respond alike with time scaled by
    their taus, so tau = (wanted time) / (that time at tau = 1). The constant is
    simulated for the actual order and ratios; paper 000's 1.0962 of eq. (8) is
    not used (the exact value for the nominal 5th order is 1.1160).
    """
    given = [x is not None for x in (tau, rise_time, settling_time)]
    if sum(given) != 1:
        raise ValueError("give exactly one of tau, rise_time and settling_time")
    unit = unit_step_metrics(gammas)
    if rise_time is not None:
        tau = rise_time / unit.rise_time_s
    elif settling_time is not None:
        tau = settling_time / unit.settling_time_s
    assert tau is not None  # exactly one of the three was given
    coefficients = _representable(coefficients_from_ratios(gammas, tau, a0), f"the polynomial with tau = {tau:.3g}")
    return TargetPolynomial(
        gamma=tuple(float(g) for g in gammas),
        tau=float(tau),
        coefficients=tuple(float(c) for c in coefficients),
        unit_response=unit,
        response=unit.scaled(tau),
    )
