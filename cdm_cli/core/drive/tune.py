"""The most robust m-IPD design with gamma_4 free (`cdm tune`), paper 000's open problem.

gamma_1..gamma_3 stay assigned; tau is searched over the open interval where
gamma_4 > 0 and Ki* > 0 (families.free_tau_interval), gamma_4 following from
(28). Objective: the largest phase margin, or the smallest Ms. Constraints: a
stable, non-degenerate loop (phase margin >= 1 deg, Ms and Mt <= 100), load
and drive overshoot at most the limit, the load rise time at most its maximum
when one is given, and the spec's target and requirements. When no tau meets
the spec's target and requirements, the search drops them (`relaxed`) and the
design returned misses them: the command then exits 1.

The feasible set in tau is not an interval and the margins jump where gain
crossings appear or vanish, so no local optimizer is trusted: tau is scanned
on a grid, and the grid is refined twice around the best feasible point.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal, Sequence

import numpy as np

from ...errors import InfeasibleDesign, VerificationError
from .assessment import DEGENERATE_PEAK, DEGENERATE_PHASE_MARGIN_DEG, Assessment, Requirements, Target, assess_design
from .families import design_mipd_free_gamma4, free_tau_interval, tau_grid
from ..numerics.margins import loop_margins_rows
from ..response import step_metrics_rows
from .twomass import MipdGains, TwoMassDesign, TwoMassPlant, closed_loop_rows, loop_polynomial_rows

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
    gain_margin: np.ndarray  # inf: unbounded
    mt: np.ndarray
    drive_rise_time_s: np.ndarray
    load_settling_time_s: np.ndarray
    drive_settling_time_s: np.ndarray


@dataclass(frozen=True)
class TuneResult:
    design: TwoMassDesign
    assessment: Assessment
    trade_off: TradeOff
    objective: Objective
    relaxed: bool = False  # no tau met the spec's target and requirements; the search dropped them


@dataclass(frozen=True)
class SpecConstraints:
    """The spec's target and requirements, as constraints of the search (times in s)."""

    target: Target | None = None
    requirements: Requirements = Requirements()

    @property
    def empty(self) -> bool:
        return self.target is None and self.requirements == Requirements()


def _spec_feasible(trade: TradeOff, spec: SpecConstraints) -> np.ndarray:
    """Elementwise: the target output's rise time, overshoot and settling time, and the margins,
    within the spec's limits (NaN, an unstable loop, fails every limit)."""
    ok = np.ones(trade.tau.size, dtype=bool)
    output = spec.target.output if spec.target else "load"
    rise = trade.load_rise_time_s if output == "load" else trade.drive_rise_time_s
    overshoot = trade.load_overshoot_pct if output == "load" else trade.drive_overshoot_pct
    settling = trade.load_settling_time_s if output == "load" else trade.drive_settling_time_s
    if spec.target is not None:
        ok &= rise <= spec.target.rise_time_s
    req = spec.requirements
    for limit, values, upper in ((req.overshoot_max_pct, overshoot, True), (req.settling_time_max_s, settling, True),
                                 (req.phase_margin_min_deg, trade.phase_margin_deg, False),
                                 (req.gain_margin_min, trade.gain_margin, False),
                                 (req.ms_max, trade.ms, True), (req.mt_max, trade.mt, True)):
        if limit is not None:
            ok &= (values <= limit) if upper else (values >= limit)
    return ok


def _evaluate(plant: TwoMassPlant, gamma3: Sequence[float], taus: np.ndarray, overshoot_max_pct: float,
              rise_time_max_s: float | None, spec: SpecConstraints = SpecConstraints()) -> TradeOff:
    designs = [design_mipd_free_gamma4(plant, gamma3, t) for t in taus]
    # The loops (35) and closed loops (19) of all candidates as rows.
    gains = MipdGains(*(np.array([getattr(d.gains, name) for d in designs]) for name in ("Kp", "Ki", "Kd", "Td")))
    q = np.full(taus.size, float(plant.q))
    numerator, denominator = loop_polynomial_rows(q, gains)
    margins = loop_margins_rows(numerator, denominator, with_poles=False)
    closed = closed_loop_rows(q, gains)
    rise, load_os, drive_os, drive_rise, load_settle, drive_settle = (np.full(taus.size, np.nan) for _ in range(6))
    stable = np.nonzero(margins.stable)[0]
    nums, dens = [], []
    for k in stable:
        # Output numerators over (19): load K_i*, drive K_i* (s^2 + 1) (twomass.output_numerators).
        nums += [gains.Ki[k:k + 1], gains.Ki[k] * np.array([1.0, 0.0, 1.0])]
        dens += [closed[k], closed[k]]
    # Every candidate's load and drive responses in one row-vectorized call.
    metrics = step_metrics_rows(nums, dens)
    for j, k in enumerate(stable):
        load, drive = metrics[2 * j], metrics[2 * j + 1]
        rise[k], drive_rise[k] = load.rise_time_s / plant.omega_a, drive.rise_time_s / plant.omega_a
        load_settle[k], drive_settle[k] = load.settling_time_s / plant.omega_a, drive.settling_time_s / plant.omega_a
        load_os[k], drive_os[k] = load.overshoot_pct, drive.overshoot_pct
    pm, ms, mt = margins.phase_margin_deg, margins.ms, margins.mt
    # A stable loop with PM < 1 deg or a peak above 100 is degenerate: never a result.
    sound = ~(np.abs(pm) < DEGENERATE_PHASE_MARGIN_DEG) & (ms <= DEGENERATE_PEAK) & (mt <= DEGENERATE_PEAK)
    feasible = margins.stable & sound & (load_os <= overshoot_max_pct) & (drive_os <= overshoot_max_pct)
    if rise_time_max_s is not None:
        feasible &= rise <= rise_time_max_s
    trade = TradeOff(taus, np.array([d.gamma[3] for d in designs]), pm, ms, rise, load_os, drive_os, feasible,
                     margins.gain_margin, mt, drive_rise, load_settle, drive_settle)
    return replace(trade, feasible=feasible & _spec_feasible(trade, spec)) if not spec.empty else trade


def _score(trade: TradeOff, objective: Objective) -> np.ndarray:
    value = trade.phase_margin_deg if objective == "phase-margin" else -trade.ms
    return np.where(trade.feasible & np.isfinite(value), value, -np.inf)


def _merge(a: TradeOff, b: TradeOff) -> TradeOff:
    order = np.argsort(np.concatenate((a.tau, b.tau)))
    return TradeOff(*(np.concatenate((getattr(a, f), getattr(b, f)))[order] for f in TradeOff.__dataclass_fields__))


def tune_free_gamma4(plant: TwoMassPlant, gamma3: Sequence[float], objective: Objective, overshoot_max_pct: float,
                     rise_time_max_s: float | None = None, points: int = 200, refine: int = 30,
                     spec: SpecConstraints = SpecConstraints()) -> TuneResult:
    """The search of the module docstring; the spec's target and requirements first as constraints,
    then, when no tau meets them, without them (the result is then `relaxed`)."""
    try:
        return _tune_free_gamma4(plant, gamma3, objective, overshoot_max_pct, rise_time_max_s, points, refine, spec)
    except InfeasibleDesign:
        if spec.empty:
            raise
    result = _tune_free_gamma4(plant, gamma3, objective, overshoot_max_pct, rise_time_max_s, points, refine)
    return replace(result, assessment=assess_design(result.design, spec.target, spec.requirements), relaxed=True)


def _tune_free_gamma4(plant: TwoMassPlant, gamma3: Sequence[float], objective: Objective, overshoot_max_pct: float,
                      rise_time_max_s: float | None = None, points: int = 200, refine: int = 30,
                      spec: SpecConstraints = SpecConstraints()) -> TuneResult:
    low, high = free_tau_interval(gamma3)
    trade = _evaluate(plant, gamma3, tau_grid(low, high, points), overshoot_max_pct, rise_time_max_s, spec)
    for _ in range(2):
        score = _score(trade, objective)
        best = int(np.argmax(score))
        if not np.isfinite(score[best]):
            break
        lo = trade.tau[best - 1] if best > 0 else low
        hi = trade.tau[best + 1] if best + 1 < trade.tau.size else high
        finer = np.linspace(lo, hi, refine + 2)[1:-1]
        trade = _merge(trade, _evaluate(plant, gamma3, finer, overshoot_max_pct, rise_time_max_s, spec))
    score = _score(trade, objective)
    best = int(np.argmax(score))
    if not np.isfinite(score[best]):
        stable = np.isfinite(trade.load_overshoot_pct)
        least = float(np.nanmin(np.maximum(trade.load_overshoot_pct, trade.drive_overshoot_pct))) if stable.any() else None
        fastest = float(np.nanmin(trade.load_rise_time_s)) if stable.any() else None
        raise InfeasibleDesign(
            f"no tau in ({low:.6g}, {high:.6g}) meets the constraints{'' if spec.empty else ' and the spec'}: "
            f"the least overshoot of a stable design "
            f"is {least if least is None else f'{least:.4g} %'} and the fastest load rise time "
            f"{fastest if fastest is None else f'{fastest:.4g} ' + ('(normalized time)' if plant.normalized else 's')}"
        )
    design = design_mipd_free_gamma4(plant, gamma3, float(trade.tau[best]))
    return _verified(design, trade, best, objective, spec)


def _verified(design: TwoMassDesign, trade: TradeOff, best: int, objective: Objective,
              spec: SpecConstraints = SpecConstraints()) -> TuneResult:
    assessment = assess_design(design, spec.target, spec.requirements)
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
                            gamma3_values: Sequence[float] = tuple(np.geomspace(0.5, 6.0, 13)),
                            spec: SpecConstraints = SpecConstraints()) -> TuneResult:
    """The same search with gamma_3 free too: gamma_3 on a grid (then refined between the
    neighbours of the best), and for each gamma_3 the tau search above; the spec's target and
    requirements as in tune_free_gamma4."""
    try:
        return _tune_free_gamma3_gamma4(plant, gamma12, objective, overshoot_max_pct, rise_time_max_s,
                                        gamma3_values, spec)
    except InfeasibleDesign:
        if spec.empty:
            raise
    result = _tune_free_gamma3_gamma4(plant, gamma12, objective, overshoot_max_pct, rise_time_max_s, gamma3_values)
    return replace(result, assessment=assess_design(result.design, spec.target, spec.requirements), relaxed=True)


def _tune_free_gamma3_gamma4(plant: TwoMassPlant, gamma12: Sequence[float], objective: Objective,
                             overshoot_max_pct: float, rise_time_max_s: float | None,
                             gamma3_values: Sequence[float], spec: SpecConstraints = SpecConstraints()) -> TuneResult:
    g1, g2 = gamma12

    def attempt(g3: float, points: int) -> TuneResult | None:
        try:
            return _tune_free_gamma4(plant, (g1, g2, float(g3)), objective, overshoot_max_pct, rise_time_max_s,
                                     points=points, refine=15, spec=spec)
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
    final = _tune_free_gamma4(plant, best.design.gamma[:3], objective, overshoot_max_pct, rise_time_max_s, spec=spec)
    return replace(final, design=replace(final.design, free=("gamma3", "gamma4")))
