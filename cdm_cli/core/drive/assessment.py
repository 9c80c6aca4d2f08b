"""Checking a two-mass design: step responses, robustness of (35), target and requirements."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ..numerics.margins import Margins, loop_margins
from ..poly.ratios import stability_limits
from ..response import StepMetrics, step_metrics, step_samples
from .twomass import TwoMassDesign, TwoMassPlant, closed_loop_polynomial, loop_polynomials, output_numerators

if TYPE_CHECKING:
    from .families import Reachable

Output = Literal["load", "drive"]

# Thresholds of the fragility warnings: common rules of thumb for a speed loop.
WARN_PHASE_MARGIN_DEG = 30.0
WARN_GAIN_MARGIN = 2.0
WARN_MS = 2.0
# A loop this close to instability is useless whatever it meets (GUIDE 6): not met, exit 1.
DEGENERATE_PHASE_MARGIN_DEG = 1.0
DEGENERATE_PEAK = 100.0
# Plausible two-mass drives; outside these a unit slip is the likely cause.
PLAUSIBLE_INERTIA_RATIO = 1e4
PLAUSIBLE_OMEGA_A_RAD_S = (1e-2, 1e6)
PLAUSIBLE_LOAD_SHARE = 1e-4  # 1 - q
# Factors between common inertia units and kg m^2.
_INERTIA_UNITS = {1e3: "g m^2", 1e4: "kg cm^2", 1e6: "kg mm^2", 1e7: "g cm^2", 1e9: "g mm^2"}


@dataclass(frozen=True)
class Target:
    rise_time_s: float
    output: Output = "load"


# The limits of Requirements, each (name, is an upper limit), in the order they are checked and reported.
REQUIREMENT_LIMITS = (
    ("overshoot_max_pct", True),
    ("settling_time_max_s", True),
    ("phase_margin_min_deg", False),
    ("gain_margin_min", False),
    ("ms_max", True),
    ("mt_max", True),
)


@dataclass(frozen=True)
class Requirements:
    """Limits a script can gate on; overshoot and settling apply to the target output."""

    overshoot_max_pct: float | None = None
    settling_time_max_s: float | None = None
    phase_margin_min_deg: float | None = None
    gain_margin_min: float | None = None
    ms_max: float | None = None
    mt_max: float | None = None

    @property
    def stated(self) -> bool:
        """Any limit is given."""
        return self != Requirements()


@dataclass(frozen=True)
class Check:
    name: str
    limit: float
    value: float | None
    met: bool


@dataclass(frozen=True)
class TargetCheck:
    output: Output
    rise_time_s: float
    achieved_rise_time_s: float | None
    met: bool
    note: str
    reachable: Reachable | None = None  # with free ratios: the rise times tau can give


@dataclass(frozen=True)
class Assessment:
    """Physical times in s and frequencies in rad/s (normalized ones scaled by w_a)."""

    load: StepMetrics | None
    drive: StepMetrics | None
    margins: Margins
    target: TargetCheck | None
    checks: tuple[Check, ...]
    warnings: tuple[str, ...]
    degenerate: bool = False  # phase margin < 1 deg, or Ms or Mt > 100

    @property
    def all_met(self) -> bool:
        target_met = self.target is None or self.target.met
        return bool(loop_met(self.margins.stable, self.degenerate, target_met, all(c.met for c in self.checks)))


def is_degenerate(phase_margin_deg: float | None, ms: float | None, mt: float | None) -> bool:
    """A stable loop whose margins make it useless: PM < 1 deg, or Ms or Mt > 100."""
    pm_small = phase_margin_deg is not None and abs(phase_margin_deg) < DEGENERATE_PHASE_MARGIN_DEG
    peaks = [m for m in (ms, mt) if m is not None]
    return bool(pm_small or any(not m <= DEGENERATE_PEAK for m in peaks))


def degenerate_rows(phase_margin_deg: np.ndarray, ms: np.ndarray, mt: np.ndarray, stable: np.ndarray) -> np.ndarray:
    """is_degenerate row by row (arrays; NaN where a row has no design): only stable rows count."""
    import numpy as np

    with np.errstate(invalid="ignore"):
        small = np.abs(phase_margin_deg) < DEGENERATE_PHASE_MARGIN_DEG
        peaks = (ms > DEGENERATE_PEAK) | (mt > DEGENERATE_PEAK)
    degenerate: np.ndarray = np.asarray(stable, bool) & (small | peaks)
    return degenerate


def degenerate_note(phase_margin_deg: float | None, ms: float | None, mt: float | None, cause: str) -> str:
    values = ", ".join(
        f"{name} = {value:.3g}{unit}"
        for name, value, unit in (("phase margin", phase_margin_deg, " deg"), ("Ms", ms, ""), ("Mt", mt, ""))
        if value is not None
    )
    return (
        f"degenerate design, not usable ({values}; limits: phase margin >= "
        f"{DEGENERATE_PHASE_MARGIN_DEG:g} deg, Ms and Mt <= {DEGENERATE_PEAK:g}): {cause}"
    )


def _unit_slip(ratio: float) -> str:
    """The inertia unit whose factor best explains a ratio far from 1."""
    factor = min(_INERTIA_UNITS, key=lambda f: abs(math.log10(max(ratio, 1 / ratio) / f)))
    return f"is one of them in {_INERTIA_UNITS[factor]} (1 {_INERTIA_UNITS[factor]} = {1 / factor:g} kg m^2)?"


def plant_warnings(plant: TwoMassPlant) -> list[str]:
    """Implausible physical plants, with the unit slip that would explain them."""
    notes = []
    q = plant.q
    if not plant.normalized:
        ratio = plant.Jm / plant.Jl
        if not 1 / PLAUSIBLE_INERTIA_RATIO <= ratio <= PLAUSIBLE_INERTIA_RATIO:
            notes.append(
                f"implausible plant: Jm/Jl = {ratio:.3g}, beyond {PLAUSIBLE_INERTIA_RATIO:g} either way; "
                f"Jm and Jl must both be in kg m^2: " + _unit_slip(ratio)
            )
        low, high = PLAUSIBLE_OMEGA_A_RAD_S
        if not low <= plant.omega_a <= high:
            notes.append(
                f"implausible plant: w_a = sqrt(Ks/Jl) = {plant.omega_a:.3g} rad/s is "
                f"{'below' if plant.omega_a < low else 'above'} {low if plant.omega_a < low else high:g} rad/s; "
                "check that Ks is in N m/rad (not N m/deg or N mm/rad) and Jl in kg m^2 (not g cm^2)"
            )
    if 1.0 - q < PLAUSIBLE_LOAD_SHARE:
        notes.append(
            f"implausible plant: q = 1 - {1.0 - q:.2g}, within {PLAUSIBLE_LOAD_SHARE:g} of 1: the load "
            "inertia is negligible beside the motor's, so there is hardly a two-mass resonance; "
            + ("is Jm in another unit than Jl?" if not plant.normalized else "is q meant?")
        )
    return notes


def physical_margins(margins: Margins, omega_a: float) -> Margins:
    """Margins of the normalized loop with their frequencies in rad/s: normalized ones times w_a."""

    def scale(w: float | None) -> float | None:
        return None if w is None else w * omega_a

    return dataclasses.replace(
        margins,
        phase_margin_frequency_rad_s=scale(margins.phase_margin_frequency_rad_s),
        gain_margin_frequency_rad_s=scale(margins.gain_margin_frequency_rad_s),
        gain_margin_lower_frequency_rad_s=scale(margins.gain_margin_lower_frequency_rad_s),
        gain_crossings_rad_s=tuple(w * omega_a for w in margins.gain_crossings_rad_s),
        ms_frequency_rad_s=margins.ms_frequency_rad_s * omega_a,
        mt_frequency_rad_s=margins.mt_frequency_rad_s * omega_a,
        closed_loop_poles=tuple(None if p is None else p * omega_a for p in margins.closed_loop_poles),
        delay_margin=None if margins.delay_margin is None else margins.delay_margin / omega_a,
        delay_margin_frequency_rad_s=scale(margins.delay_margin_frequency_rad_s),
    )


def time_unit(plant: TwoMassPlant) -> str:
    """The unit of the reported times: seconds, or normalized time t* = w_a t for the model (13)."""
    return "(normalized time)" if plant.normalized else "s"


def target_rise_check(target: Target, metrics: StepMetrics | None) -> Check:
    """The target on one loop: the 10-90 % rise time of target.output's speed (metrics) at most
    target.rise_time_s; a loop without step metrics (unstable, not simulated) misses it."""
    achieved = None if metrics is None else metrics.rise_time_s
    return Check("target_rise_time_s", target.rise_time_s, achieved, bool(rise_time_met(target, achieved)))


def torque_limit_check(torque_max: float, load_step_torque_peak: float | None) -> Check:
    """The motor torque limit on one loop's linear load step: its peak |motor torque| below
    torque_max, so that the load-step figures hold under the limit (they settle at |T_L|, so this
    includes design's |T_L| < torque_max); a loop without a load step (unstable) misses it."""
    peak = load_step_torque_peak
    return Check("torque_max", torque_max, peak, bool(peak is not None and peak < torque_max))


def _target_check(
    target: Target, metrics: StepMetrics | None, design: TwoMassDesign, reachable: Reachable | None
) -> TargetCheck:
    check = target_rise_check(target, metrics)
    achieved, met = check.value, check.met
    u = time_unit(design.plant)
    if achieved is None:
        note = "the closed loop is unstable: no rise time"
    elif reachable is not None:
        note = f"tau chosen for this rise time with {', '.join(design.free)} free; reachable {reachable.describe(u)}"
    elif met:
        note = f"met: {achieved:.6g} {u} <= {target.rise_time_s:.6g} {u}"
    elif design.controller != "m-ipd":
        note = (
            f"not met: the {design.controller} time constant is forced to {design.tau_physical_s:.6g} {u}, "
            f"so the {target.output} speed rises in {achieved:.6g} {u}"
        )
    else:
        note = (
            f"not met: with gamma = {list(design.gamma)} the m-IPD time constant is forced by (32) "
            f"to {design.tau_physical_s:.6g} {u}, so the {target.output} speed rises in {achieved:.6g} {u} "
            f"at best; a faster target needs another gamma assignment or controller"
        )
    return TargetCheck(target.output, target.rise_time_s, achieved, met, note, reachable)


def requirement_checks(
    req: Requirements,
    overshoot_pct: float | None,
    settling_time_s: float | None,
    phase_margin_deg: float | None,
    gain_margin: float | None,
    ms: float | None,
    mt: float | None,
) -> list[Check]:
    """The stated limits against measured values; a missing value (unstable loop) fails.
    A gain margin of inf (unbounded) meets any minimum."""
    rows = requirement_rows(req, overshoot_pct, settling_time_s, phase_margin_deg, gain_margin, ms, mt)
    return [Check(name, limit, value, bool(met)) for name, limit, value, met in rows]


def within_limit(measured: Any, limit: float, is_upper: bool) -> Any:
    """Whether a measured value (a number, None, or an array of them) lies within a limit, as a bool
    or a bool array: an upper limit is met by a value at most the limit, a lower one by a value at
    least the limit; a missing value (None, NaN) fails, an unbounded one (inf) meets a minimum."""
    values = np.asarray(np.nan if measured is None else measured, dtype=float)
    with np.errstate(invalid="ignore"):
        return values <= limit if is_upper else values >= limit


def requirement_rows(
    req: Requirements,
    overshoot_pct: Any,
    settling_time_s: Any,
    phase_margin_deg: Any,
    gain_margin: Any,
    ms: Any,
    mt: Any,
) -> list[tuple[str, float, Any, Any]]:
    """(name, limit, value, met) of each stated limit, in the order of REQUIREMENT_LIMITS: the values
    are numbers (met a bool) or arrays of rows (met a bool array), as within_limit takes them."""
    measured = (overshoot_pct, settling_time_s, phase_margin_deg, gain_margin, ms, mt)
    return [
        (name, getattr(req, name), value, within_limit(value, getattr(req, name), is_upper))
        for (name, is_upper), value in zip(REQUIREMENT_LIMITS, measured)
        if getattr(req, name) is not None
    ]


def rise_time_met(target: Target, achieved: Any) -> Any:
    """The target: the rise time (a number, None, or an array) at most the target's; a missing one fails."""
    return within_limit(achieved, target.rise_time_s, True)


def loop_met(stable: Any, degenerate: Any, target_met: Any, checks_met: Any) -> Any:
    """A loop meets its spec: stable, not degenerate, the target and every requirement met
    (bools, or bool arrays of rows)."""
    return np.logical_and(np.logical_and(stable, np.logical_not(degenerate)), np.logical_and(target_met, checks_met))


def loop_requirement_checks(req: Requirements, metrics: StepMetrics | None, margins: Margins) -> list[Check]:
    """The requirements against a loop's step metrics and margins; an unstable loop has no margins."""
    stable = margins.stable
    return requirement_checks(
        req,
        None if metrics is None else metrics.overshoot_pct,
        None if metrics is None else metrics.settling_time_s,
        margins.phase_margin_deg if stable else None,
        (float("inf") if margins.gain_margin is None else margins.gain_margin) if stable else None,
        margins.ms if stable else None,
        margins.mt if stable else None,
    )


def _degenerate_cause(design: TwoMassDesign) -> str:
    if 1.0 - design.plant.q < PLAUSIBLE_LOAD_SHARE:
        return (
            f"q = 1 - {1.0 - design.plant.q:.2g} leaves almost no two-mass resonance to control; "
            "most likely Jm or Jl is in the wrong unit (see the plant warning)"
        )
    plant = design.plant
    ratio = max(plant.Jm / plant.Jl, plant.Jl / plant.Jm)
    if not plant.normalized and ratio > 100:
        # a degenerate loop on a plant whose inertias differ by orders of magnitude: most often
        # one inertia given in another unit (kg m^2 against g cm^2 is 1e7, against kg cm^2 1e4)
        return (
            f"Jm/Jl = {plant.Jm / plant.Jl:.3g}: is one of the inertias "
            "in another unit? Otherwise raise gamma_4 or free it (cdm tune)"
        )
    return "the assigned gamma leave the loop on the edge of stability; raise gamma_4 or free it (cdm tune)"


def _warnings(design: TwoMassDesign, margins: Margins) -> list[str]:
    notes = plant_warnings(design.plant)
    if not margins.stable:
        notes.append("the closed loop is not stable: the assigned gamma violate the stability conditions")
    elif is_degenerate(margins.phase_margin_deg, margins.ms, margins.mt):
        notes.append(degenerate_note(margins.phase_margin_deg, margins.ms, margins.mt, _degenerate_cause(design)))
    if design.gains.Kd < 0:
        notes.append(
            f"Kd* = {design.gains.Kd:.4g} < 0: positive feedback of the derivative term, as paper 000 "
            "observes for large q; it buys damping at the cost of robustness"
        )
    if design.controller == "ip" and design.gamma[2] < 2:
        notes.append(f"the forced gamma_3 = {design.gamma[2]:.4g} is below 2: IP damps the resonance poorly at this q")
    pm = margins.phase_margin_deg
    if pm is not None and pm < WARN_PHASE_MARGIN_DEG:
        notes.append(f"phase margin {pm:.3g} deg is below {WARN_PHASE_MARGIN_DEG:g} deg: the loop is fragile")
    if margins.gain_margin is not None and margins.gain_margin < WARN_GAIN_MARGIN:
        notes.append(f"gain margin {margins.gain_margin:.3g} is below {WARN_GAIN_MARGIN:g} (6 dB)")
    if margins.ms > WARN_MS:
        unit = "rad/s" if not design.plant.normalized else "(normalized frequency)"
        notes.append(
            f"Ms = {margins.ms:.3g} exceeds {WARN_MS:g}: disturbances are amplified near {margins.ms_frequency_rad_s:.3g} {unit}"
        )
    return notes


def assess_design(
    design: TwoMassDesign,
    target: Target | None = None,
    requirements: Requirements = Requirements(),
    reachable: Reachable | None = None,
) -> Assessment:
    """Step metrics of load and drive speed (Fig. 9), margins of (35), target and requirements."""
    q, gains, omega_a = design.plant.q, design.gains, design.plant.omega_a
    closed = closed_loop_polynomial(q, gains)
    metrics: dict[str, StepMetrics | None] = {}
    for output, numerator in output_numerators(gains).items():
        normalized = step_metrics(numerator, closed)
        # Normalized time t* = w_a t, so physical times are t*/w_a.
        metrics[output] = None if normalized is None else normalized.scaled(1.0 / omega_a)
    margins = physical_margins(loop_margins(*loop_polynomials(q, gains)), omega_a)
    chosen = metrics[target.output] if target else metrics["load"]
    return Assessment(
        load=metrics["load"],
        drive=metrics["drive"],
        margins=margins,
        target=_target_check(target, chosen, design, reachable) if target else None,
        checks=tuple(loop_requirement_checks(requirements, chosen, margins)),
        warnings=tuple(_warnings(design, margins)),
        degenerate=margins.stable and is_degenerate(margins.phase_margin_deg, margins.ms, margins.mt),
    )


@dataclass(frozen=True)
class DesignCurves:
    """Samples for the design picture: physical time and frequency."""

    time: np.ndarray
    load: np.ndarray
    drive: np.ndarray
    omega: np.ndarray
    loop: np.ndarray  # L(jw), complex
    sensitivity: np.ndarray  # S = 1/(1+L)
    complementary: np.ndarray  # T = L/(1+L)
    closed_loop: np.ndarray  # normalized (19), highest first
    ac_ap: np.ndarray
    bc_bp: np.ndarray
    gamma_star: np.ndarray


def design_curves(design: TwoMassDesign, assessment: Assessment, points: int = 800) -> DesignCurves:
    q, gains, omega_a = design.plant.q, design.gains, design.plant.omega_a
    closed = closed_loop_polynomial(q, gains)
    numerators = output_numerators(gains)
    settling = max((m.settling_time_s for m in (assessment.load, assessment.drive) if m), default=0.0)
    end = 1.5 * settling * omega_a if settling > 0 else None
    t, load = step_samples(numerators["load"], closed, end, points)
    _, drive = step_samples(numerators["drive"], closed, t[-1], points)
    num, den = loop_polynomials(q, gains)
    w = np.geomspace(1e-2, 1e2, 2000) / math.sqrt(q)  # around w_r* = 1/sqrt(q)
    loop = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
    return DesignCurves(
        time=t / omega_a,
        load=load,
        drive=drive,
        omega=w * omega_a,
        loop=loop,
        sensitivity=1 / (1 + loop),
        complementary=loop / (1 + loop),
        closed_loop=closed,
        ac_ap=den,
        bc_bp=num,
        gamma_star=stability_limits(design.gamma),
    )
