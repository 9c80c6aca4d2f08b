"""Analysis of a given SISO plant with a given two-parameter controller (`cdm loop`).

P = A_c A_p + B_c B_p (paper 001, eq. 1), L = B_c B_p / (A_c A_p), and the
reference response y/r = B_a B_p / P (eq. 8) with the prefilter B_a = P(0)/B_p(0)
that gives zero steady-state error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ...errors import InfeasibleDesign
from ..poly.analysis import PolynomialAnalysis, analyze
from ..numerics.margins import Margins, loop_margins
from ..response import StepMetrics, step_metrics


@dataclass(frozen=True)
class LoopAnalysis:
    ac_ap: np.ndarray
    bc_bp: np.ndarray
    polynomial: PolynomialAnalysis  # of P: gamma, tau, gamma*, verdicts, stability
    margins: Margins
    prefilter: float | None
    reference: StepMetrics | None  # of B_a B_p / P


def analyze_loop(ap: Sequence[float], bp: Sequence[float], ac: Sequence[float], bc: Sequence[float]) -> LoopAnalysis:
    ac_ap, bc_bp = np.polymul(ac, ap), np.polymul(bc, bp)
    closed = np.trim_zeros(np.polyadd(ac_ap, bc_bp), "f")
    if closed.size < 3 or closed[-1] == 0:
        raise InfeasibleDesign(f"the closed loop {closed.tolist()} has degree below 2 or a root at s = 0: "
                               "it has no ratios and no reference response")
    width = max(ac_ap.size, bc_bp.size)
    pad = lambda p: np.concatenate((np.zeros(width - p.size), p))  # noqa: E731
    bp0 = float(np.asarray(bp, float)[-1])
    prefilter = float(closed[-1] / bp0) if bp0 != 0 else None
    polynomial = analyze(closed)
    reference = step_metrics(prefilter * np.asarray(bp, float), closed) if prefilter and polynomial.stable else None
    return LoopAnalysis(ac_ap, bc_bp, polynomial, loop_margins(pad(bc_bp), pad(ac_ap)), prefilter, reference)
