"""The most robust m-IPD design with gamma_4 free (`cdm tune`), paper 000's open problem.

gamma_1..gamma_3 stay assigned; tau is searched over the open interval where
gamma_4 > 0 and Ki* > 0 (families.free_tau_interval), gamma_4 following from
(28). Objective: the largest phase margin, or the smallest Ms. Constraints: a
stable loop, load and drive overshoot at most the limit, and the load rise
time at most its maximum when one is given.

The feasible set in tau is not an interval and the margins jump where gain
crossings appear or vanish, so no local optimizer is trusted: tau is scanned
on a grid, and the grid is refined twice around the best feasible point.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal, Sequence

import numpy as np

from ..errors import InfeasibleDesign, VerificationError
from .assessment import Assessment, assess_design
from .families import design_mipd_free_gamma4, free_tau_interval, tau_grid
from .margins import loop_margins_rows
from .response import step_metrics
from .twomass import TwoMassDesign, TwoMassPlant, closed_loop_polynomial, loop_polynomials, output_numerators

Objective = Literal["phase-margin", "ms"]


@dataclass(frozen=True)
class TradeOff:
    """The scanned designs: one entry per tau (normalized), times in seconds."""

    tau: np.ndarray
    gamma4: np.ndarray
    phase_margin_deg: np.ndarray
    ms: np.ndarray
    load_rise_time_s: np.ndarray
    load_overshoot_pct: np.ndarray
    drive_overshoot_pct: np.ndarray
    feasible: np.ndarray


@dataclass(frozen=True)
class TuneResult:
    design: TwoMassDesign
    assessment: Assessment
    trade_off: TradeOff
    objective: Objective


def _evaluate(plant: TwoMassPlant, gamma3: Sequence[float], taus: np.ndarray, overshoot_max_pct: float,
              rise_time_max_s: float | None) -> TradeOff:
    designs = [design_mipd_free_gamma4(plant, gamma3, t) for t in taus]
    loops = [loop_polynomials(plant.q, d.gains) for d in designs]
    margins = loop_margins_rows(np.array([n for n, _ in loops]), np.array([d for _, d in loops]), with_poles=False)
    rise, load_os, drive_os = (np.full(taus.size, np.nan) for _ in range(3))
    for k, design in enumerate(designs):
        if not margins.stable[k]:
            continue
        closed = closed_loop_polynomial(plant.q, design.gains)
        numerators = output_numerators(design.gains)
        load, drive = step_metrics(numerators["load"], closed), step_metrics(numerators["drive"], closed)
        rise[k] = load.rise_time_s / plant.omega_a
        load_os[k], drive_os[k] = load.overshoot_pct, drive.overshoot_pct
    feasible = margins.stable & (load_os <= overshoot_max_pct) & (drive_os <= overshoot_max_pct)
    if rise_time_max_s is not None:
        feasible &= rise <= rise_time_max_s
    return TradeOff(taus, np.array([d.gamma[3] for d in designs]), margins.phase_margin_deg, margins.ms,
                    rise, load_os, drive_os, feasible)


def _score(trade: TradeOff, objective: Objective) -> np.ndarray:
    value = trade.phase_margin_deg if objective == "phase-margin" else -trade.ms
    return np.where(trade.feasible & np.isfinite(value), value, -np.inf)


def _merge(a: TradeOff, b: TradeOff) -> TradeOff:
    order = np.argsort(np.concatenate((a.tau, b.tau)))
    return TradeOff(*(np.concatenate((getattr(a, f), getattr(b, f)))[order] for f in TradeOff.__dataclass_fields__))


def tune_free_gamma4(plant: TwoMassPlant, gamma3: Sequence[float], objective: Objective, overshoot_max_pct: float,
                     rise_time_max_s: float | None = None, points: int = 200, refine: int = 30) -> TuneResult:
    low, high = free_tau_interval(gamma3)
    trade = _evaluate(plant, gamma3, tau_grid(low, high, points), overshoot_max_pct, rise_time_max_s)
    for _ in range(2):
        score = _score(trade, objective)
        best = int(np.argmax(score))
        if not np.isfinite(score[best]):
            break
        lo = trade.tau[best - 1] if best > 0 else low
        hi = trade.tau[best + 1] if best + 1 < trade.tau.size else high
        finer = np.linspace(lo, hi, refine + 2)[1:-1]
        trade = _merge(trade, _evaluate(plant, gamma3, finer, overshoot_max_pct, rise_time_max_s))
    score = _score(trade, objective)
    best = int(np.argmax(score))
    if not np.isfinite(score[best]):
        stable = np.isfinite(trade.load_overshoot_pct)
        least = float(np.nanmin(np.maximum(trade.load_overshoot_pct, trade.drive_overshoot_pct))) if stable.any() else None
        fastest = float(np.nanmin(trade.load_rise_time_s)) if stable.any() else None
        raise InfeasibleDesign(
            f"no tau in ({low:.6g}, {high:.6g}) meets the constraints: the least overshoot of a stable design "
            f"is {least if least is None else f'{least:.4g} %'} and the fastest load rise time "
            f"{fastest if fastest is None else f'{fastest:.4g} s'}"
        )
    design = design_mipd_free_gamma4(plant, gamma3, float(trade.tau[best]))
    return _verified(design, trade, best, objective)


def _verified(design: TwoMassDesign, trade: TradeOff, best: int, objective: Objective) -> TuneResult:
    assessment = assess_design(design)
    # Recompute from the returned gains: the scan and the full check must agree.
    found = trade.phase_margin_deg[best] if objective == "phase-margin" else trade.ms[best]
    again = assessment.margins.phase_margin_deg if objective == "phase-margin" else assessment.margins.ms
    if again is None or not abs(again - found) <= 1e-9 * max(1.0, abs(found)):
        raise VerificationError(f"internal check failed: the tuned design gives {again}, the search found {found}")
    return TuneResult(design, assessment, trade, objective)


def _objective_value(result: TuneResult) -> float:
    margins = result.assessment.margins
    return margins.phase_margin_deg if result.objective == "phase-margin" else -margins.ms


def tune_free_gamma3_gamma4(plant: TwoMassPlant, gamma12: Sequence[float], objective: Objective,
                            overshoot_max_pct: float, rise_time_max_s: float | None = None,
                            gamma3_values: Sequence[float] = tuple(np.geomspace(0.5, 6.0, 13))) -> TuneResult:
    """The same search with gamma_3 free too: gamma_3 on a grid (then refined between the
    neighbours of the best), and for each gamma_3 the tau search above."""
    g1, g2 = gamma12

    def attempt(g3: float, points: int) -> TuneResult | None:
        try:
            return tune_free_gamma4(plant, (g1, g2, float(g3)), objective, overshoot_max_pct, rise_time_max_s,
                                    points=points, refine=15)
        except InfeasibleDesign:
            return None

    values = np.asarray(gamma3_values, dtype=float)
    coarse = [attempt(g3, 50) for g3 in values]
    scores = np.array([-np.inf if r is None else _objective_value(r) for r in coarse])
    if not np.isfinite(scores).any():
        raise InfeasibleDesign(f"no gamma_3 in [{values[0]:.3g}, {values[-1]:.3g}] and tau meet the constraints")
    k = int(np.argmax(scores))
    finer = np.linspace(values[max(k - 1, 0)], values[min(k + 1, values.size - 1)], 7)[1:-1]
    refined = [r for r in (attempt(g3, 80) for g3 in finer) if r is not None]
    best = max(refined + [coarse[k]], key=_objective_value)
    final = tune_free_gamma4(plant, best.design.gamma[:3], objective, overshoot_max_pct, rise_time_max_s)
    return replace(final, design=replace(final.design, free=("gamma3", "gamma4")))
