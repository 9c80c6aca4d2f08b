"""Analysis of a given SISO plant with a given two-parameter controller (`cdm loop`).

P = A_c A_p + B_c B_p (paper 001, eq. 1), L = B_c B_p / (A_c A_p), and the
reference response y/r = B_a B_p / P (eq. 8) with the prefilter B_a = P(0)/B_p(0)
that gives zero steady-state error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ...errors import InfeasibleDesign, SpecError
from ..numerics.margins import Margins, loop_margins
from ..poly.analysis import PolynomialAnalysis, analyze
from ..response import StepMetrics, step_metrics


@dataclass(frozen=True)
class LoopAnalysis:
    ac_ap: np.ndarray
    bc_bp: np.ndarray
    polynomial: PolynomialAnalysis  # of P: gamma, tau, gamma*, verdicts, stability
    margins: Margins
    prefilter: float | None
    reference: StepMetrics | None  # of B_a B_p / P


def _degree(p: Sequence[float]) -> int:
    return np.trim_zeros(np.asarray(p, float), "f").size - 1


def require_proper_responses(
    ac: Sequence[float],
    bc: Sequence[float],
    ap: Sequence[float],
    numerators: dict[str, Sequence[float]],
    closed: Sequence[float],
) -> None:
    """The one rule for improper plants and improper controllers alike: every closed-loop response
    cdm loop reports must be proper, deg P >= the degree of its numerator. y/r = Ba Bp/P, u/r =
    Ba Ap/P and u/d = -Bc Bp/P always are; y/d = Ac B/P, the response to a disturbance entering
    through the numerator B (the plant's, at its input, or a named disturbance's), is not when
    deg B > deg Ap and deg Bc < deg Ac. SpecError (exit 2) naming the response otherwise."""
    degree = _degree(closed)
    for name, numerator in numerators.items():
        if _degree(ac) + _degree(numerator) > degree:
            raise SpecError(
                f"the response y/d = Ac B/P to {name} is improper (numerator of degree "
                f"{_degree(ac) + _degree(numerator)}, P of degree {degree}): cdm loop reports every closed-loop "
                "response, so each must be proper. An improper plant (deg num > deg den) is accepted, as an improper "
                "controller is, where deg Bc >= deg Ac keeps the responses proper"
            )


def analyze_loop(ap: Sequence[float], bp: Sequence[float], ac: Sequence[float], bc: Sequence[float]) -> LoopAnalysis:
    ac_ap, bc_bp = np.polymul(ac, ap), np.polymul(bc, bp)
    closed = np.trim_zeros(np.polyadd(ac_ap, bc_bp), "f")
    if closed.size < 2 or closed[-1] == 0:
        raise InfeasibleDesign(
            f"the closed loop {closed.tolist()} has degree 0 or a root at s = 0: "
            "it has no time constant and no reference response"
        )
    width = max(ac_ap.size, bc_bp.size)
    pad = lambda p: np.concatenate((np.zeros(width - p.size), p))  # noqa: E731
    bp0 = float(np.asarray(bp, float)[-1])
    prefilter = float(closed[-1] / bp0) if bp0 != 0 else None
    polynomial = analyze(closed, first_order=True)  # degree 1: margins and steps, no ratios
    reference = step_metrics(prefilter * np.asarray(bp, float), closed) if prefilter and polynomial.stable else None
    return LoopAnalysis(ac_ap, bc_bp, polynomial, loop_margins(pad(bc_bp), pad(ac_ap)), prefilter, reference)
