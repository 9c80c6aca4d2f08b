"""The most robust m-IPD design with gamma_4 free (`cdm tune`), paper 000's open problem.

gamma_1..gamma_3 stay assigned; tau is searched over the open interval where
gamma_4 > 0 and Ki* > 0 (families.free_tau_interval), gamma_4 following from
(28). Objective: the largest phase margin, the smallest Ms, or the fastest load
speed (the smallest 2 % settling time of its reference step) whose loop meets
the limits of `Limits` (phase margin, Ms). Constraints: a stable, non-degenerate
loop (phase margin >= 1 deg, Ms and Mt <= 100), load and drive overshoot at most
the limit, the load rise time at most its maximum when one is given, and the
spec's target and requirements. When no tau meets the spec's target and
requirements, the search drops them (`relaxed`) and the design returned misses
them: the command then exits 1.

On a drive as built (damping, friction, torque lag or delay: core.drive.as_built) the
objective and every constraint are those of the loop on that drive, and the
ideal loop (9) must also pass the design's verdict (stable, not degenerate, the
spec's target and requirements: _ideal_loop_met): the
candidates are ranked by core.drive.tune_rows, and the best is checked exactly
(core.drive.as_built_response.assess_drive, the delay exact); should the exact figures miss
a constraint that the rows met, or cannot be computed (numerics.delayed.resolvable_rows: the delay
turns the phase too often below a very fast derivative filter), the next best candidate is checked,
up to _EXACT_TRIES of them; rows that the exact check cannot resolve are infeasible in the scan.
For `fastest` on the drive as built, settling times within _SETTLING_TIE of the shortest are ties,
of which the least degenerate design is checked first (_ranked).

The feasible set in tau is not an interval and the margins jump where gain
crossings appear or vanish, so no local optimizer is trusted: tau is scanned
on a grid, and the grid is refined twice around the best feasible point.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal, Protocol

import numpy as np

from ...errors import InfeasibleDesign, VerificationError
from ..numerics.arrays import Elementwise
from ..numerics.margins import loop_margins_rows
from ..response import step_metrics_rows
from .as_built import DrivePlant
from .as_built_loop import SpeedController
from .as_built_response import DriveAssessment, assess_drive
from .assessment import (
    DEGENERATE_PEAK,
    DEGENERATE_PHASE_MARGIN_DEG,
    Assessment,
    Requirements,
    Target,
    assess_design,
    degenerate_rows,
    loop_met,
    requirement_rows,
    rise_time_met,
    target_rise_check,
)
from .families import design_mipd_free_gamma4, free_tau_interval, tau_grid
from .tune_rows import LoopRows, tune_rows
from .twomass import NOMINAL_GAMMA, MipdGains, TwoMassDesign, TwoMassPlant, closed_loop_rows, loop_polynomial_rows

Objective = Literal["phase-margin", "ms", "fastest"]

DEGENERATE_TD = 1e-6  # Td below this share of the plant's time scale 1/w_a is no filter at all
DEGENERATE_GAMMA4 = 1e4  # gamma_4 above this: the fourth ratio no longer shapes the loop
_EXACT_TRIES = 6
_SETTLING_TIE = 1e-4  # relative: settling times of the scan this close are not told apart (_ranked)


@dataclass(frozen=True)
class Limits:
    """Limits of the `fastest` objective on the searched loop (None: not limited)."""

    phase_margin_min_deg: float | None = None
    ms_max: float | None = None


class Figures(Protocol):
    """One loop's figures per scanned tau: TradeOff on the ideal loop, LoopRows on the drive as built."""

    @property
    def phase_margin_deg(self) -> np.ndarray: ...
    @property
    def gain_margin(self) -> np.ndarray: ...
    @property
    def ms(self) -> np.ndarray: ...
    @property
    def mt(self) -> np.ndarray: ...
    @property
    def load_rise_time_s(self) -> np.ndarray: ...
    @property
    def load_overshoot_pct(self) -> np.ndarray: ...
    @property
    def load_settling_time_s(self) -> np.ndarray: ...
    @property
    def drive_rise_time_s(self) -> np.ndarray: ...
    @property
    def drive_overshoot_pct(self) -> np.ndarray: ...
    @property
    def drive_settling_time_s(self) -> np.ndarray: ...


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
    actual: LoopRows | None = None  # the same figures on the drive as built, when the search ran on it

    @property
    def searched(self) -> Figures:
        """The figures the search ranks and constrains: the drive as built's, else the ideal loop's."""
        return self.actual if self.actual is not None else self


@dataclass(frozen=True)
class TuneResult:
    """The tuned design; `drive` is it on the drive as built (as_built_response.assess_drive).

    at_edge: "tau_min" or "tau_max" when the best tau is the first or last one scanned (the optimum
    may lie beyond the searched interval), "gamma3_min"/"gamma3_max" likewise for a free gamma_3;
    degenerate_gains: the names of gains that no longer do anything ("Td" below DEGENERATE_TD of
    1/w_a, "gamma4" above DEGENERATE_GAMMA4); warnings: both said in words.
    """

    design: TwoMassDesign
    assessment: Assessment
    trade_off: TradeOff
    objective: Objective
    relaxed: bool = False  # no tau met the spec's target and requirements; the search dropped them
    drive: DriveAssessment | None = None
    at_edge: tuple[str, ...] = ()
    degenerate_gains: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    on_drive_as_built: bool = False  # the objective and constraints were those of the drive as built
    unresolvable_better: int = 0  # scanned points ranked better whose exact check cannot resolve the delay


@dataclass(frozen=True)
class SpecConstraints:
    """The spec's target and requirements, as constraints of the search (times in s)."""

    target: Target | None = None
    requirements: Requirements = Requirements()

    @property
    def empty(self) -> bool:
        return self.target is None and not self.requirements.stated


@dataclass(frozen=True)
class Search:
    """What a search runs on and is constrained by (module docstring); times in s.

    drive: the drive as built; None, or an ideal DrivePlant, searches the ideal loop (35).
    load_torque: of the load step whose figures the tuned design reports (N m).
    """

    plant: TwoMassPlant
    overshoot_max_pct: float
    rise_time_max_s: float | None = None
    spec: SpecConstraints = SpecConstraints()
    drive: DrivePlant | None = None
    limits: Limits = Limits()
    load_torque: float = 1.0
    torque_max: float | None = None  # N m: the load step is checked against it (as_built_response.assess_drive)

    @property
    def drive_as_built(self) -> DrivePlant | None:
        """The drive searched on when it is not the ideal plant (9), else None."""
        return self.drive if self.drive is not None and not self.drive.ideal else None

    @property
    def as_built(self) -> bool:
        return self.drive_as_built is not None

    def without_spec(self) -> Search:
        return replace(self, spec=SpecConstraints())


def _spec_feasible(figures: Figures, spec: SpecConstraints) -> np.ndarray:
    """Elementwise: the target output's rise time, overshoot and settling time, and the margins,
    within the spec's limits (NaN, an unstable loop, fails every limit)."""
    ok: np.ndarray = np.ones(figures.phase_margin_deg.size, dtype=bool)
    output = spec.target.output if spec.target else "load"
    rise = getattr(figures, f"{output}_rise_time_s")
    overshoot = getattr(figures, f"{output}_overshoot_pct")
    settling = getattr(figures, f"{output}_settling_time_s")
    if spec.target is not None:
        ok &= rise_time_met(spec.target, rise)
    rows = requirement_rows(
        spec.requirements, overshoot, settling, figures.phase_margin_deg, figures.gain_margin, figures.ms, figures.mt
    )
    for _, _, _, met in rows:
        ok &= met
    return ok


def _ideal_loop_met(figures: Figures, stable: np.ndarray, spec: SpecConstraints) -> np.ndarray:
    """Elementwise: the ideal loop (9) as the design's verdict judges it beside the drive as built
    (Assessment.all_met): stable, not degenerate, the spec's target and requirements met. A design tuned
    on the drive as built must meet it too, or the command would exit 1 on the loop it did not search."""
    degenerate = degenerate_rows(figures.phase_margin_deg, figures.ms, figures.mt, stable)
    spec_met = _spec_feasible(figures, spec) if not spec.empty else True
    met: np.ndarray = np.asarray(loop_met(stable, degenerate, spec_met, True), bool)
    return met


def _feasible(figures: Figures, stable: np.ndarray, search: Search) -> np.ndarray:
    """Elementwise: every constraint of the module docstring on the figures of one loop per tau."""
    pm, ms, mt = figures.phase_margin_deg, figures.ms, figures.mt
    # A stable loop with PM < 1 deg or a peak above 100 is degenerate: never a result.
    sound = ~(np.abs(pm) < DEGENERATE_PHASE_MARGIN_DEG) & (ms <= DEGENERATE_PEAK) & (mt <= DEGENERATE_PEAK)
    ok: np.ndarray = (
        stable
        & sound
        & (figures.load_overshoot_pct <= search.overshoot_max_pct)
        & (figures.drive_overshoot_pct <= search.overshoot_max_pct)
    )
    if search.rise_time_max_s is not None:
        ok &= figures.load_rise_time_s <= search.rise_time_max_s
    if search.limits.phase_margin_min_deg is not None:
        ok &= pm >= search.limits.phase_margin_min_deg
    if search.limits.ms_max is not None:
        ok &= ms <= search.limits.ms_max
    return ok & _spec_feasible(figures, search.spec) if not search.spec.empty else ok


def _controllers(designs: Sequence[TwoMassDesign]) -> SpeedController[Elementwise]:
    """The designs' physical gains as one SpeedController of arrays, one controller per row, as
    core.drive.tune_rows takes them."""
    gains = {
        name: np.array([float(getattr(d.physical_gains, name)) for d in designs]) for name in ("Ki", "Kp", "Kd", "Td")
    }
    return SpeedController(ki=gains["Ki"], kp=gains["Kp"], kd=gains["Kd"], Td=gains["Td"])


def _evaluate(search: Search, gamma3: Sequence[float], taus: np.ndarray) -> TradeOff:
    plant = search.plant
    designs = [design_mipd_free_gamma4(plant, gamma3, t) for t in taus]
    # The loops (35) and closed loops (19) of all candidates as rows.
    columns = {name: np.array([getattr(d.gains, name) for d in designs]) for name in ("Kp", "Ki", "Kd", "Td")}
    # the candidates' gains as arrays, one entry per tau, as twomass's row functions take them
    gains: MipdGains[Elementwise] = MipdGains(columns["Kp"], columns["Ki"], columns["Kd"], columns["Td"])
    q = np.full(taus.size, float(plant.q))
    numerator, denominator = loop_polynomial_rows(q, gains)
    margins = loop_margins_rows(numerator, denominator, with_poles=False)
    closed = closed_loop_rows(q, gains)
    rise, load_os, drive_os, drive_rise, load_settle, drive_settle = (np.full(taus.size, np.nan) for _ in range(6))
    stable = np.nonzero(margins.stable)[0]
    nums, dens = [], []
    for k in stable:
        # Output numerators over (19): load K_i*, drive K_i* (s^2 + 1) (twomass.output_numerators).
        nums += [columns["Ki"][k : k + 1], columns["Ki"][k] * np.array([1.0, 0.0, 1.0])]
        dens += [closed[k], closed[k]]
    # Every candidate's load and drive responses in one row-vectorized call.
    metrics = step_metrics_rows(nums, dens)
    for j, k in enumerate(stable):
        load, drive = metrics[2 * j], metrics[2 * j + 1]
        assert load is not None and drive is not None  # the loop is stable: its steps have metrics
        rise[k], drive_rise[k] = load.rise_time_s / plant.omega_a, drive.rise_time_s / plant.omega_a
        load_settle[k], drive_settle[k] = load.settling_time_s / plant.omega_a, drive.settling_time_s / plant.omega_a
        load_os[k], drive_os[k] = load.overshoot_pct, drive.overshoot_pct
    trade = TradeOff(
        taus,
        np.array([d.gamma[3] for d in designs]),
        margins.phase_margin_deg,
        margins.ms,
        rise,
        load_os,
        drive_os,
        np.zeros(taus.size, bool),
        margins.gain_margin,
        margins.mt,
        drive_rise,
        load_settle,
        drive_settle,
    )
    built = search.drive_as_built
    if built is not None:
        actual = tune_rows(built, _controllers(designs))
        # A row whose exact check cannot resolve the delay's phase cannot be shown to meet anything.
        within = _feasible(actual, actual.stable, search) & actual.resolvable
        return replace(trade, actual=actual, feasible=within & _ideal_loop_met(trade, margins.stable, search.spec))
    return replace(trade, feasible=_feasible(trade, margins.stable, search))


def _values(trade: TradeOff, objective: Objective) -> np.ndarray:
    """The objective of each scanned point on the loop searched, larger is better."""
    figures = trade.searched
    values: dict[str, np.ndarray] = {
        "phase-margin": figures.phase_margin_deg,
        "ms": -figures.ms,
        "fastest": -figures.load_settling_time_s,
    }
    return values[objective]


def _score(trade: TradeOff, objective: Objective) -> np.ndarray:
    value = _values(trade, objective)
    score: np.ndarray = np.where(trade.feasible & np.isfinite(value), value, -np.inf)
    return score


def _unresolvable_better(trade: TradeOff, search: Search, objective: Objective, best: float) -> np.ndarray:
    """The scanned points that the rows rank above every feasible one (best: the largest score) and find
    within every limit, but whose exact check cannot resolve the delay's phase (numerics.delayed.resolvable_rows):
    passed over."""
    figures = trade.actual
    if figures is None:
        return np.zeros(trade.tau.size, bool)
    value = _values(trade, objective)
    within = _feasible(figures, figures.stable, search) & ~figures.resolvable
    passed: np.ndarray = within & np.isfinite(value) & (value > best)
    return passed


def _ranked(trade: TradeOff, score: np.ndarray, objective: Objective) -> np.ndarray:
    """The scanned points, best first. For `fastest` on the drive as built, the settling times within
    _SETTLING_TIE of the shortest are ties (the rows' step metrics carry the Pade approximant's error,
    some 1e-5 s; near tau_min they differ by 1e-7 s while gamma_4 grows without bound and Td falls to
    nothing): of them the least degenerate, the smallest gamma_4, comes first, then the others by score."""
    order = np.argsort(-score, kind="stable")
    if objective != "fastest" or trade.actual is None or not np.isfinite(score[order[0]]):
        return order
    settling = np.where(np.isfinite(score), -score, np.inf)
    tied = settling <= settling[order[0]] * (1.0 + _SETTLING_TIE)
    first = int(np.argmin(np.where(tied, trade.gamma4, np.inf)))
    return np.concatenate(([first], order[order != first]))


def _merge(a: TradeOff, b: TradeOff) -> TradeOff:
    order = np.argsort(np.concatenate((a.tau, b.tau)))
    fields = [f for f in TradeOff.__dataclass_fields__ if f != "actual"]
    merged = replace(a, actual=None, **{f: np.concatenate((getattr(a, f), getattr(b, f)))[order] for f in fields})
    if a.actual is None or b.actual is None:  # both or neither: one search's scans
        return merged
    return replace(merged, actual=a.actual.merged(b.actual, order))


def tune_free_gamma4(
    plant: TwoMassPlant,
    gamma3: Sequence[float],
    objective: Objective,
    overshoot_max_pct: float,
    rise_time_max_s: float | None = None,
    points: int = 200,
    refine: int = 30,
    spec: SpecConstraints = SpecConstraints(),
    search: Search | None = None,
) -> TuneResult:
    """The search of the module docstring; the spec's target and requirements first as constraints,
    then, when no tau meets them, without them (the result is then `relaxed`). `search`, when
    given, replaces plant, overshoot_max_pct, rise_time_max_s and spec."""
    search = search or Search(plant, overshoot_max_pct, rise_time_max_s, spec)
    try:
        return _with_drive(_tune_free_gamma4(search, gamma3, objective, points, refine), search)
    except InfeasibleDesign as error:
        if search.spec.empty:
            if search.rise_time_max_s is None:
                raise
            raise InfeasibleDesign(
                f"{error}; {_rise_time_hint(search, gamma3, search.rise_time_max_s, 'load')}"
            ) from None
    result = _tune_free_gamma4(search.without_spec(), gamma3, objective, points, refine)
    result = _relaxed(result, search)
    target = search.spec.target
    if target is not None and result.assessment.target is not None and not _target_met(result, target):
        hint = _rise_time_hint(search, gamma3, target.rise_time_s, target.output)
        result = replace(result, warnings=result.warnings + (f"the target is not reached: {hint}",))
    return result


def _target_met(result: TuneResult, target: Target) -> bool:
    actual = result.drive.actual if result.drive is not None else None
    metrics = getattr(actual, target.output) if actual is not None else getattr(result.assessment, target.output)
    return target_rise_check(target, metrics).met


def _fastest_rise(search: Search, gamma3: Sequence[float], output: str, points: int) -> float:
    """The shortest rise time of the output among the designs of gamma3 that meet every constraint
    but the rise-time limits (the scan's figures, on the loop searched); NaN when none does."""
    loose = replace(search, rise_time_max_s=None, spec=replace(search.spec, target=None))
    try:
        low, high = free_tau_interval(gamma3)
    except InfeasibleDesign:
        return float("nan")
    trade = _evaluate(loose, gamma3, tau_grid(low, high, points))
    rise = getattr(trade.searched, f"{output}_rise_time_s")
    return float(np.min(rise[trade.feasible])) if trade.feasible.any() else float("nan")


def _family_rises(search: Search, gamma3: Sequence[float], output: str) -> list[tuple[str, float]]:
    """The rise time of the output with the I-PD (gamma_1..3) and IP (gamma_1, gamma_2) designs on the
    loop searched, NaN where the design does not exist or misses a constraint other than rise time."""
    from .families import design_ip, design_ipd

    plant = search.plant
    built = search.drive_as_built
    drive = built if built is not None else DrivePlant(float(plant.Jm), float(plant.Jl), float(plant.Ks))
    loose = replace(search, rise_time_max_s=None, spec=replace(search.spec, target=None))
    rises = []
    for name, make, ratios in (("I-PD", design_ipd, gamma3), ("IP", design_ip, gamma3[:2])):
        try:
            rows = tune_rows(drive, _controllers([make(plant, ratios)]))
        except InfeasibleDesign:
            rises.append((name, float("nan")))
            continue
        ok = bool((_feasible(rows, rows.stable, loose) & rows.resolvable)[0])
        rises.append((name, float(getattr(rows, f"{output}_rise_time_s")[0]) if ok else float("nan")))
    return rises


def _rise_time_hint(
    search: Search,
    gamma3: Sequence[float],
    wanted: float,
    output: str,
    gamma3_values: Sequence[float] = tuple(np.geomspace(0.5, 6.0, 13)),
    gamma3_free: bool = False,
) -> str:
    """The nearest reachable rise time with gamma_4 free (unless gamma_3 is free already), with gamma_3
    free too (a coarse scan) and with the other families (I-PD, IP), each saying whether it reaches it."""
    unit = "(normalized time)" if search.plant.normalized else "s"

    def reach(value: float) -> str:
        return "reaches it" if value <= wanted else "does not reach it"

    with_gamma3 = np.array(
        [_fastest_rise(search, (gamma3[0], gamma3[1], float(g3)), output, 50) for g3 in gamma3_values]
    )
    freedom = "gamma_3 and gamma_4 free" if gamma3_free else "gamma_4 free"
    text = f"a {output} rise time of {wanted:.4g} {unit} is not reachable with {freedom}; the nearest is "
    if gamma3_free:
        nearest = float(np.nanmin(with_gamma3)) if np.isfinite(with_gamma3).any() else float("nan")
    else:
        nearest = _fastest_rise(search, gamma3, output, 200)
    text += f"{nearest:.4g} {unit}" if np.isfinite(nearest) else "none (no design meets the other constraints)"
    if np.isfinite(with_gamma3).any():
        k = int(np.nanargmin(with_gamma3))
        if not gamma3_free:
            text += (
                f"; with gamma_3 free too (--free gamma3,gamma4) {with_gamma3[k]:.4g} {unit} at gamma_3 = "
                f"{gamma3_values[k]:.3g}, which {reach(with_gamma3[k])}"
            )
        elif np.isfinite(nearest):
            text += f" at gamma_3 = {gamma3_values[k]:.3g} (a coarse scan)"
    families = _family_rises(search, gamma3, output)
    text += "; another family: " + ", ".join(
        f"{name} (controller: {name.lower()}) {rise:.4g} {unit}, which {reach(rise)}"
        if np.isfinite(rise)
        else f"{name} none that meets the other constraints"
        for name, rise in families
    )
    reached = [v for v in [*with_gamma3, *(r for _, r in families)] if np.isfinite(v) and v <= wanted]
    if not reached:
        text += (
            "; no design of these families with these constraints reaches it: loosen the overshoot or margin "
            "limits, or make the drive faster (a shorter torque lag or delay)"
        )
    return text


def _with_drive(result: TuneResult, search: Search) -> TuneResult:
    """The result with its design assessed on the drive (as built, or ideal with its load step)."""
    return result if result.drive is not None else replace(result, drive=_assess_on_drive(result.design, search))


def _relaxed(result: TuneResult, search: Search) -> TuneResult:
    """A result found without the spec's target and requirements, assessed against them."""
    spec = search.spec
    return replace(
        result,
        assessment=assess_design(result.design, spec.target, spec.requirements),
        relaxed=True,
        drive=_assess_on_drive(result.design, search),
    )


def _scan(search: Search, gamma3: Sequence[float], objective: Objective, points: int, refine: int) -> TradeOff:
    low, high = free_tau_interval(gamma3)
    trade = _evaluate(search, gamma3, tau_grid(low, high, points))
    for _ in range(2):
        score = _score(trade, objective)
        best = int(np.argmax(score))
        if not np.isfinite(score[best]):
            break
        lo = trade.tau[best - 1] if best > 0 else low
        hi = trade.tau[best + 1] if best + 1 < trade.tau.size else high
        finer = np.linspace(lo, hi, refine + 2)[1:-1]
        trade = _merge(trade, _evaluate(search, gamma3, finer))
    return trade


def _tune_free_gamma4(
    search: Search, gamma3: Sequence[float], objective: Objective, points: int = 200, refine: int = 30
) -> TuneResult:
    trade = _scan(search, gamma3, objective, points, refine)
    score = _score(trade, objective)
    if not np.isfinite(np.max(score)):
        raise _no_feasible_tau(search, gamma3, trade)
    order = _ranked(trade, score, objective)
    for best in order[: (_EXACT_TRIES if search.as_built else 1)]:
        if not np.isfinite(score[best]):
            break
        design = design_mipd_free_gamma4(search.plant, gamma3, float(trade.tau[best]))
        result = _verified(design, trade, int(best), objective, search)
        if result is not None:
            passed_over = _unresolvable_better(trade, search, objective, float(np.max(score)))
            return _flagged(replace(result, unresolvable_better=int(passed_over.sum())), int(best))
    raise InfeasibleDesign(
        f"the {min(_EXACT_TRIES, int(np.isfinite(score).sum()))} best designs of the scan of the drive as built miss "
        "a constraint, or cannot be checked, with the delay exact: loosen the limits"
    )


def _no_feasible_tau(search: Search, gamma3: Sequence[float], trade: TradeOff) -> InfeasibleDesign:
    low, high = free_tau_interval(gamma3)
    figures = trade.searched
    stable = np.isfinite(figures.load_overshoot_pct)
    least = (
        float(np.nanmin(np.maximum(figures.load_overshoot_pct, figures.drive_overshoot_pct))) if stable.any() else None
    )
    fastest = float(np.nanmin(figures.load_rise_time_s)) if stable.any() else None
    unit = "(normalized time)" if search.plant.normalized else "s"
    where = " on the drive as built" if search.as_built else ""
    return InfeasibleDesign(
        f"no tau in ({low:.6g}, {high:.6g}) meets the constraints{'' if search.spec.empty else ' and the spec'}{where}: "
        f"the least overshoot of a stable design "
        f"is {least if least is None else f'{least:.4g} %'} and the fastest load rise time "
        f"{fastest if fastest is None else f'{fastest:.4g} ' + unit}"
    )


def _assess_on_drive(design: TwoMassDesign, search: Search) -> DriveAssessment:
    drive = search.drive or DrivePlant(float(design.plant.Jm), float(design.plant.Jl), float(design.plant.Ks))
    target = search.spec.target
    return assess_drive(
        drive,
        SpeedController.from_gains(design.physical_gains),
        search.load_torque,
        True,
        search.spec.requirements,
        target.output if target else "load",
        search.torque_max,
    )


def _exact_feasible(drive: DriveAssessment, search: Search) -> bool:
    """The constraints of _feasible on the exact figures of the drive as built."""
    actual = drive.actual
    assert actual is not None  # the plant is not the ideal (9): it has figures as built
    m, load, out = actual.margins, actual.load, actual.drive
    if not m.stable or load is None or out is None:
        return False
    figures = LoopRows(
        *(
            np.array([v], dtype=float)
            for v in (
                m.stable,
                m.phase_margin_deg,
                np.inf if m.gain_margin is None else m.gain_margin,
                m.ms,
                m.mt,
                m.delay_margin,
                load.rise_time_s,
                load.overshoot_pct,
                load.settling_time_s,
                out.rise_time_s,
                out.overshoot_pct,
                out.settling_time_s,
                True,
            )
        )
    )
    return bool(_feasible(figures, np.array([True]), search)[0])


def _verified(
    design: TwoMassDesign, trade: TradeOff, best: int, objective: Objective, search: Search
) -> TuneResult | None:
    """The design checked: on the ideal loop its phase margin (Ms for that objective) must be the scan's;
    on the drive as built the exact figures must meet the constraints (None when they do not, or cannot
    be computed) and the phase margin be the scan's. On the ideal loop `drive` is left for _with_drive
    (a gamma_3 search verifies many designs and reports one)."""
    spec = search.spec
    assessment = assess_design(design, spec.target, spec.requirements)
    drive = None
    if search.as_built:
        try:
            drive = _assess_on_drive(design, search)
        except InfeasibleDesign:  # its exact figures cannot be computed, so it cannot be shown to meet the limits
            return None
        if not (_exact_feasible(drive, search) and assessment.all_met):
            return None
        assert trade.actual is not None and drive.actual is not None  # the scan and the check ran on the drive as built
        found, again = trade.actual.phase_margin_deg[best], drive.actual.margins.phase_margin_deg
    else:
        found = trade.phase_margin_deg[best] if objective == "phase-margin" else trade.ms[best]
        again = assessment.margins.phase_margin_deg if objective == "phase-margin" else assessment.margins.ms
    # Recompute from the returned gains: the scan and the full check must agree.
    if again is None or not abs(again - found) <= 1e-9 * max(1.0, abs(found)):
        raise VerificationError(f"internal check failed: the tuned design gives {again}, the search found {found}")
    return TuneResult(design, assessment, trade, objective, drive=drive, on_drive_as_built=search.as_built)


def _flagged(result: TuneResult, best: int) -> TuneResult:
    """at_edge, degenerate_gains and their warnings (TuneResult)."""
    trade, design = result.trade_off, result.design
    edge = ("tau_min",) if best == 0 else ("tau_max",) if best == trade.tau.size - 1 else ()
    degenerate = tuple(
        name
        for name, bad in (("Td", design.gains.Td < DEGENERATE_TD), ("gamma4", design.gamma[3] > DEGENERATE_GAMMA4))
        if bad
    )
    notes = []
    if edge:
        notes.append(
            f"the tuned tau = {design.tau.value:.6g} is the {'smallest' if best == 0 else 'largest'} tau "
            f"searched (the interval is ({design.tau.tau_min:.6g}, {design.tau.tau_max:.6g})): the optimum "
            "lies at the edge, so the objective may still improve beyond the family's range"
        )
    if degenerate:
        parts = []
        if "Td" in degenerate:
            parts.append(
                f"Td = {design.physical_gains.Td:.3g} ({design.gains.Td:.3g} of the plant's time scale "
                f"1/w_a, below {DEGENERATE_TD:g}): the derivative filter does nothing"
            )
        if "gamma4" in degenerate:
            parts.append(
                f"gamma_4 = {design.gamma[3]:.6g} above {DEGENERATE_GAMMA4:g}: the fourth ratio no longer "
                "shapes the loop (the design is an I-PD in all but name)"
            )
        notes.append("degenerate gains of the tuned design: " + "; ".join(parts))
    if result.unresolvable_better:
        notes.append(
            f"{result.unresolvable_better} scanned design(s) that the search ranks better were passed over: "
            "the measurement delay spans too many periods of their fastest pole (the derivative filter's "
            "1/Td) for their margins to be computed with the delay exact, so they cannot be shown to meet "
            "the limits; the tuned design is chosen among those that can"
        )
    return replace(result, at_edge=edge, degenerate_gains=degenerate, warnings=tuple(notes))


def _objective_value(result: TuneResult) -> float:
    drive = result.drive if result.on_drive_as_built else None
    actual = drive.actual if drive is not None else None
    margins = actual.margins if actual is not None else result.assessment.margins
    if result.objective == "fastest":
        load = actual.load if actual is not None else result.assessment.load
        assert load is not None  # a tuned loop is stable: its load step has metrics
        return -load.settling_time_s
    if result.objective == "ms":
        return -margins.ms
    assert margins.phase_margin_deg is not None  # the scan ranked it by a finite phase margin
    return margins.phase_margin_deg


def tune_free_gamma3_gamma4(
    plant: TwoMassPlant,
    gamma12: Sequence[float],
    objective: Objective,
    overshoot_max_pct: float,
    rise_time_max_s: float | None = None,
    gamma3_values: Sequence[float] = tuple(np.geomspace(0.5, 6.0, 13)),
    spec: SpecConstraints = SpecConstraints(),
    search: Search | None = None,
) -> TuneResult:
    """The same search with gamma_3 free too: gamma_3 on a grid (then refined between the
    neighbours of the best), and for each gamma_3 the tau search above; the spec's target and
    requirements as in tune_free_gamma4."""
    search = search or Search(plant, overshoot_max_pct, rise_time_max_s, spec)
    gamma3 = (*gamma12, NOMINAL_GAMMA[2])  # for the other families' designs in a hint

    def hint(wanted: float, output: str) -> str:
        return _rise_time_hint(search, gamma3, wanted, output, gamma3_values, gamma3_free=True)

    try:
        return _with_drive(_tune_free_gamma3_gamma4(search, gamma12, objective, gamma3_values), search)
    except InfeasibleDesign as error:
        if search.spec.empty:
            if search.rise_time_max_s is None:
                raise
            raise InfeasibleDesign(f"{error}; {hint(search.rise_time_max_s, 'load')}") from None
    result = _relaxed(_tune_free_gamma3_gamma4(search.without_spec(), gamma12, objective, gamma3_values), search)
    target = search.spec.target
    if target is not None and result.assessment.target is not None and not _target_met(result, target):
        result = replace(
            result,
            warnings=result.warnings + (f"the target is not reached: {hint(target.rise_time_s, target.output)}",),
        )
    return result


def _tune_free_gamma3_gamma4(
    search: Search, gamma12: Sequence[float], objective: Objective, gamma3_values: Sequence[float]
) -> TuneResult:
    g1, g2 = gamma12

    def attempt(g3: float, points: int) -> TuneResult | None:
        try:
            return _tune_free_gamma4(search, (g1, g2, float(g3)), objective, points=points, refine=15)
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
    chosen = coarse[k]
    assert chosen is not None  # its score is finite
    best = max(refined + [chosen], key=_objective_value)
    final = _tune_free_gamma4(search, best.design.gamma[:3], objective)
    g3 = final.design.gamma[2]
    edge = ("gamma3_min",) if g3 <= values[0] else ("gamma3_max",) if g3 >= values[-1] else ()
    notes = (
        (f"the tuned gamma_3 = {g3:.6g} is at the edge of the searched [{values[0]:.3g}, {values[-1]:.3g}]",)
        if edge
        else ()
    )
    return replace(
        final,
        design=replace(final.design, free=("gamma3", "gamma4")),
        at_edge=final.at_edge + edge,
        warnings=final.warnings + notes,
    )
