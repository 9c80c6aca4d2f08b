"""The controller designed for the nominal plant, held fixed while the plant varies (Fig. 13).

A physical parameter changes q, w_a and w_r together, so the varied loop is
built from the physical plant (9) and the physical gains (15)-(18), in the time
of the nominal plant, sigma = s / w_a0. Dividing by J_m0 w_a0^4 / q_0 and using
(15)-(18) for the nominal gains gives well-scaled polynomials:
    N(sigma) = (sigma^2 + r_a^2)(K_d* sigma^2 + K_p* sigma + K_i*),
    D(sigma) = q_0 (J_m/J_m0) sigma^2 (sigma^2 + r_r^2)(T_d* sigma + 1),
with r_a = w_a/w_a0 and r_r = w_r/w_a0. The reference reaches the drive speed
as K_i* (sigma^2 + r_a^2)/(N + D) and the load speed as K_i* r_a^2/(N + D). For
the nominal plant (r_a = 1, r_r = 1/sqrt(q_0)) this is the loop (35) again.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ...errors import InfeasibleDesign
from ..numerics.margins import loop_margins_rows
from ..poly.polybatch import stack_high_first
from ..response import StepMetrics, step_metrics_rows, step_samples
from .as_built import DrivePlant
from .as_built_loop import SpeedController
from .as_built_response import ActualAssessment
from .as_built_rows import AsBuiltRow
from .assessment import Check, Requirements, Target
from .sampled_controller import SampledController
from .sampled_loop import SampledActual
from .twomass import TwoMassDesign, TwoMassPlant


@dataclass(frozen=True)
class Variation:
    plant: TwoMassPlant
    change: float  # relative change of the parameter, e.g. -0.2
    stable: bool
    phase_margin_deg: float | None  # margins are None for an unstable variation
    gain_margin: float | None  # inf: unbounded
    ms: float | None
    mt: float | None
    load: StepMetrics | None  # physical seconds (normalized time for the model (13))
    drive: StepMetrics | None
    numerators: dict[str, np.ndarray]  # in sigma: {"load": ..., "drive": ...}
    closed_loop: np.ndarray  # in sigma


def varied_plant(nominal: TwoMassPlant, parameter: str, factor: float) -> TwoMassPlant:
    if parameter == "q":
        return TwoMassPlant.from_q(nominal.q * factor)
    return replace(nominal, **{parameter: getattr(nominal, parameter) * factor})


def vary_plant(design: TwoMassDesign, parameter: str, changes: Sequence[float]) -> list[Variation]:
    """One Variation per relative change of `parameter` (Jm, Jl, Ks, or q of a normalized plant)."""
    plants = [varied_plant(design.plant, parameter, 1.0 + change) for change in changes]
    return vary_plants(design, plants, changes)


def vary_plants(design: TwoMassDesign, plants: Sequence[TwoMassPlant], changes: Sequence[float]) -> list[Variation]:
    """One Variation per plant (its `change` as given), the nominal controller held."""
    nominal, gains = design.plant, design.gains
    loops = []
    for plant in plants:
        ra, rr = plant.omega_a / nominal.omega_a, plant.omega_r / nominal.omega_a
        numerator = np.polymul([1.0, 0.0, ra**2], [gains.Kd, gains.Kp, gains.Ki])
        denominator = nominal.q * plant.Jm / nominal.Jm * np.polymul([1.0, 0.0, rr**2, 0.0, 0.0], [gains.Td, 1.0])
        loops.append((numerator, denominator, ra))
    width = max(d.size for _, d, _ in loops)
    margins = loop_margins_rows(
        stack_high_first([np.asarray(n, float) for n, _, _ in loops], width),
        stack_high_first([np.asarray(d, float) for _, d, _ in loops], width),
    )
    closed_loops = [np.trim_zeros(np.polyadd(d, n), "f") for n, d, _ in loops]
    outputs = [
        {"load": np.array([gains.Ki * ra**2]), "drive": gains.Ki * np.array([1.0, 0.0, ra**2])} for _, _, ra in loops
    ]
    stable_rows = [k for k in range(len(loops)) if margins.stable[k]]
    # Every step response of every stable variation in one call of the rows engine.
    jobs = [(k, output) for k in stable_rows for output in ("load", "drive")]
    computed = step_metrics_rows([outputs[k][o] for k, o in jobs], [closed_loops[k] for k, _ in jobs])
    step = {job: (None if m is None else m.scaled(1.0 / nominal.omega_a)) for job, m in zip(jobs, computed)}
    result = []
    for k, (plant, change) in enumerate(zip(plants, changes)):
        closed, numerators = closed_loops[k], outputs[k]
        metrics = {output: step.get((k, output)) for output in ("load", "drive")}
        stable = bool(margins.stable[k])

        def kept(values: np.ndarray) -> float | None:  # no margins for a loop that does not settle
            value = float(values[k])  # noqa: B023 - called in this iteration
            return value if stable and not np.isnan(value) else None  # noqa: B023 - called in this iteration

        result.append(
            Variation(
                plant=plant,
                change=float(change),
                stable=stable,
                phase_margin_deg=kept(margins.phase_margin_deg),
                gain_margin=kept(margins.gain_margin),
                ms=kept(margins.ms),
                mt=kept(margins.mt),
                load=metrics["load"],
                drive=metrics["drive"],
                numerators=numerators,
                closed_loop=closed,
            )
        )
    return result


def variation_checks(
    variation: Variation, requirements: Requirements, output: str = "load", target: Target | None = None
) -> tuple[list[Check], bool]:
    """The spec's requirements on one variation (overshoot and settling of `output`), its target
    (assessment.Target: the rise time of its output, check `target_rise_time_s`), and whether
    the varied loop is degenerate (phase margin < 1 deg, Ms or Mt > 100)."""
    from .assessment import is_degenerate, requirement_checks, target_rise_check

    metrics = variation.load if output == "load" else variation.drive
    checks = requirement_checks(
        requirements,
        None if metrics is None else metrics.overshoot_pct,
        None if metrics is None else metrics.settling_time_s,
        variation.phase_margin_deg,
        variation.gain_margin,
        variation.ms,
        variation.mt,
    )
    if target is not None:
        timed = variation.load if target.output == "load" else variation.drive
        checks = list(checks) + [target_rise_check(target, timed)]
    degenerate = variation.stable and is_degenerate(variation.phase_margin_deg, variation.ms, variation.mt)
    return checks, degenerate


def variation_curves(
    variation: Variation, omega_a0: float, end_s: float, points: int = 600
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t in s, load, drive) samples of one variation's step responses, for pictures."""
    curves = [
        step_samples(variation.numerators[o], variation.closed_loop, end_s * omega_a0, points)
        for o in ("load", "drive")
    ]
    return curves[0][0] / omega_a0, curves[0][1], curves[1][1]


# -- the drive as built under many parameter changes: grids and Monte-Carlo ---------------------
# Fields a change may act on, by the form of the plant; every form takes the losses, lag and delay.
LOSS_FIELDS = ("cs", "bl", "torque_lag_s", "delay_s")
FORM_FIELDS = {
    "physical": ("Jm", "Jl", "Ks"),
    "normalized": ("q",),
    "measured": ("Jm", "J", "omega_a", "omega_r", "f_a_hz", "f_r_hz"),
}
DERIVED_FIELDS = ("Jl", "Ks")  # of a measured drive: varied with Jm held, not beside its resonances
MONTE_CARLO_BLOCK = 1_000  # samples per block: block b holds samples b * 1000 .. b * 1000 + 999


@dataclass(frozen=True)
class ParameterChange:
    """How one field moves: relative changes from low to high (grid points, or uniform samples),
    or normal samples of relative standard deviation sigma (redrawn while at or below -100 %)."""

    name: str
    low: float = 0.0
    high: float = 0.0
    distribution: str = "uniform"  # "uniform" or "normal"
    sigma: float = 0.0


@dataclass(frozen=True)
class NominalDrive:
    """The nominal values of the fields of a drive spec and how the mechanics follow from them."""

    form: str  # "physical", "measured" or "normalized"
    # the given fields (Jm, Jl, Ks; or Jm or J with omega_a, omega_r or f_a_hz, f_r_hz; or q), and the losses
    values: dict[str, float]

    def value(self, name: str) -> float:
        """The nominal value of a field, a derived one (Jl, Ks of a measured drive) included."""
        value: float = self.values[name] if name in self.values else getattr(self.drive({}), name)
        return value

    def drive(self, factors: dict[str, float]) -> DrivePlant:
        """The drive as built with each named field times its factor (1 + change); ValueError,
        saying why, when the changed fields make no two-mass drive."""
        from .as_built import DrivePlant

        v = {k: value * factors.get(k, 1.0) for k, value in self.values.items()}
        losses = {k: v[k] for k in LOSS_FIELDS}
        if self.form == "normalized":
            if not 0.0 < v["q"] < 1.0:
                raise ValueError(f"q = {v['q']:.6g} lies outside (0, 1)")
            return DrivePlant(Jm=v["q"], Jl=1.0 - v["q"], Ks=1.0 - v["q"], **losses)
        if self.form == "measured":
            scale = 2 * np.pi if "f_a_hz" in v else 1.0
            wa, wr = (v["f_a_hz"], v["f_r_hz"]) if "f_a_hz" in v else (v["omega_a"], v["omega_r"])
            if not wa < wr:
                raise ValueError(
                    f"the anti-resonance {wa * scale:.6g} rad/s reaches the resonance {wr * scale:.6g} rad/s"
                )
            plant = DrivePlant.from_resonances(wa * scale, wr * scale, Jm=v.get("Jm"), J=v.get("J"), **losses)
            if not any(k in factors for k in DERIVED_FIELDS):
                return plant
            # Jl or Ks of a measured drive: the derived mechanics move, Jm held (not with the resonances).
            return replace(plant, Jl=plant.Jl * factors.get("Jl", 1.0), Ks=plant.Ks * factors.get("Ks", 1.0))
        return DrivePlant(Jm=v["Jm"], Jl=v["Jl"], Ks=v["Ks"], **losses)


@dataclass(frozen=True)
class SampledVary:
    """The sampled controller each row also runs on its drive as built (core.drive.sampled_loop):
    the Tustin controller `cdm export` writes (linear, no limit) and the computation delay in samples."""

    controller: SampledController
    computation_delay: int


@dataclass(frozen=True)
class VaryPlan:
    """Everything a block of rows depends on: the nominal drive, the fixed controller, the changes,
    grid (points per parameter) or Monte-Carlo (samples, seed), the load torque, the requirements,
    the spec's target (assessment.Target) and torque limit (N m), and the sampled controller."""

    nominal: NominalDrive
    controller: SpeedController
    parameters: tuple[ParameterChange, ...]
    load_torque: float
    requirements: Any  # assessment.Requirements
    output: str  # the output the requirements refer to, "load" or "drive"
    points: int = 5  # grid: values per parameter
    samples: int | None = None  # Monte-Carlo: number of samples
    seed: int = 0
    block_rows: int = MONTE_CARLO_BLOCK  # rows per block (the seeding of a block depends on it)
    target: Target | None = None
    torque_max: float | None = None
    sampled: SampledVary | None = None

    @property
    def rows(self) -> int:
        return self.samples if self.samples is not None else self.points ** len(self.parameters)

    @property
    def block_size(self) -> int:
        return self.block_rows

    @property
    def blocks(self) -> int:
        return -(-self.rows // self.block_size)


def monte_carlo_changes(plan: VaryPlan, block: int) -> np.ndarray:
    """The relative changes (rows, parameters) of Monte-Carlo block `block`.

    Seeding: block b draws from numpy's PCG64 seeded by SeedSequence(seed, spawn_key=(b,)), the
    parameters in the order given, each a column of the block's size: uniform on [low, high], or
    normal(0, sigma) with every draw at or below -100 % drawn again. A block is thus a pure function
    of the plan and its index, whichever process computes it."""
    assert plan.samples is not None  # a Monte-Carlo plan
    size = min(plan.block_size, plan.samples - block * plan.block_size)
    generator = np.random.Generator(np.random.PCG64(np.random.SeedSequence(plan.seed, spawn_key=(block,))))
    columns = []
    for p in plan.parameters:
        if p.distribution == "normal":
            values = generator.normal(0.0, p.sigma, size)
            for _ in range(1000):
                bad = values <= -1.0
                if not bad.any():
                    break
                values[bad] = generator.normal(0.0, p.sigma, int(bad.sum()))
        else:
            values = generator.uniform(p.low, p.high, size)
        columns.append(values)
    return np.column_stack(columns) if columns else np.zeros((size, 0))


def grid_changes(plan: VaryPlan, block: int) -> np.ndarray:
    """The relative changes (rows, parameters) of grid block `block`: every combination of `points`
    evenly spaced values per parameter, the last parameter fastest."""
    axes = [np.linspace(p.low, p.high, plan.points) for p in plan.parameters]
    start = block * plan.block_size
    index = np.arange(start, min(start + plan.block_size, plan.rows))
    digits = np.unravel_index(index, [plan.points] * len(axes))
    return np.column_stack([axis[d] for axis, d in zip(axes, digits)])


@dataclass(frozen=True)
class VaryRow:
    """One varied drive: the ideal plant (9) of its mechanics and the drive as built, both under the
    nominal controller, and with a sample time the sampled controller on the drive as built; checks
    (assessment.Check: the requirements, the target, the torque limit) on each; met: every loop
    stable, not degenerate and every check met; failed: why not, each entry prefixed `ideal`,
    `as built` or `sampled`."""

    index: int
    changes: tuple[float, ...]  # relative change per parameter, in the plan's order
    plant: DrivePlant | None  # None: the changes make no drive (invalid)
    ideal: AsBuiltRow | None  # of the plant without losses, lag and delay
    as_built: AsBuiltRow | None  # of the plant as built
    ideal_checks: tuple[Check, ...]
    as_built_checks: tuple[Check, ...]
    met: bool
    failed: tuple[str, ...]
    invalid: str | None = None
    sampled: SampledActual | None = None  # with a sample time: the sampled loop on the drive as built
    sampled_checks: tuple[Check, ...] = ()
    sampled_refused: str | None = None  # why the sampled loop's figures were not computed


def _checks(row: AsBuiltRow, plan: VaryPlan) -> tuple[tuple[Check, ...], list[str]]:
    """The checks of one continuous loop of a row (requirements, target, torque limit), and its failures."""
    from .assessment import is_degenerate, loop_requirement_checks, target_rise_check, torque_limit_check

    actual = row.actual
    checks = loop_requirement_checks(plan.requirements, getattr(actual, plan.output), actual.margins)
    if plan.target is not None:
        checks.append(target_rise_check(plan.target, getattr(actual, plan.target.output)))
    if plan.torque_max is not None:
        checks.append(torque_limit_check(plan.torque_max, row.load_step_torque_peak))
    if not actual.margins.stable:
        return tuple(checks), ["unstable"]
    m = actual.margins
    degenerate = is_degenerate(m.phase_margin_deg, m.ms, m.mt)
    return tuple(checks), [c.name for c in checks if not c.met] + (["degenerate"] if degenerate else [])


def _sampled_checks(sampled: SampledActual, plan: VaryPlan) -> tuple[tuple[Check, ...], list[str]]:
    """The checks of the sampled loop of a row (as `cdm design --sample-time` checks discrete.actual, and
    the target and the torque limit as on the continuous loops), and its failures."""
    from .assessment import is_degenerate, target_rise_check, torque_limit_check
    from .sampled_loop import sampled_actual_checks

    checks = sampled_actual_checks(sampled, plan.requirements, plan.output)
    if plan.target is not None:
        checks.append(target_rise_check(plan.target, getattr(sampled, plan.target.output)))
    if plan.torque_max is not None:
        checks.append(torque_limit_check(plan.torque_max, sampled.load_step_torque_peak))
    m = sampled.margins
    if not sampled.stable or m is None:
        return tuple(checks), ["unstable"]
    degenerate = is_degenerate(m.phase_margin_deg, m.ms, m.mt)
    return tuple(checks), [c.name for c in checks if not c.met] + (["degenerate"] if degenerate else [])


def _sampled_row(plant: DrivePlant, plan: VaryPlan) -> tuple[SampledActual | None, str | None]:
    """The sampled loop on one drive as built, or None and why it is refused (too many samples of delay,
    or numbers that leave floating point: core.drive.sampled_loop)."""
    from .sampled_loop import sampled_actual

    assert plan.sampled is not None
    try:
        return sampled_actual(plant, plan.sampled.controller, plan.sampled.computation_delay, plan.load_torque), None
    except InfeasibleDesign as why:
        return None, str(why)


def vary_block(plan: VaryPlan, block: int, progress: Callable[[int, int], None] | None = None) -> list[VaryRow]:
    """The rows of block `block` of the plan (a pure function of the plan and the index)."""
    import dataclasses

    from .as_built_rows import as_built_rows

    changes = monte_carlo_changes(plan, block) if plan.samples is not None else grid_changes(plan, block)
    first = block * plan.block_size
    plants: list[DrivePlant | None] = []
    reasons: list[str | None] = []
    for row in changes:
        try:
            plants.append(plan.nominal.drive({p.name: 1.0 + c for p, c in zip(plan.parameters, row)}))
            reasons.append(None)
        except ValueError as why:
            plants.append(None)
            reasons.append(str(why))
    valid = [k for k, p in enumerate(plants) if p is not None]
    built = [p for p in plants if p is not None]
    ideal_plants = [dataclasses.replace(p, cs=0.0, bl=0.0, torque_lag_s=0.0, delay_s=0.0) for p in built]
    ideal = as_built_rows(ideal_plants, plan.controller, plan.load_torque)
    real = [k for k, p in enumerate(built) if not p.ideal]
    computed = as_built_rows([built[k] for k in real], plan.controller, plan.load_torque, progress)
    as_built = list(ideal)
    for k, row in zip(real, computed):
        as_built[k] = row
    out: list[VaryRow] = []
    results = dict(zip(valid, zip(ideal, as_built)))
    for k, row in enumerate(changes):
        if k not in results:
            reason = str(reasons[k])
            out.append(
                VaryRow(
                    first + k,
                    tuple(float(c) for c in row),
                    None,
                    None,
                    None,
                    (),
                    (),
                    False,
                    ("no drive: " + reason,),
                    reason,
                )
            )
            continue
        i, a = results[k]
        ideal_checks, ideal_failed = _checks(i, plan)
        real_checks, real_failed = _checks(a, plan)
        failed = [f"ideal {f}" for f in ideal_failed] + [f"as built {f}" for f in real_failed]
        sampled: SampledActual | None = None
        sampled_checks: tuple[Check, ...] = ()
        refused: str | None = None
        if plan.sampled is not None:
            plant = plants[k]
            assert plant is not None
            sampled, refused = _sampled_row(plant, plan)
            if sampled is None:
                failed.append(f"sampled not computed: {refused}")
            else:
                sampled_checks, sampled_failed = _sampled_checks(sampled, plan)
                failed += [f"sampled {f}" for f in sampled_failed]
        out.append(
            VaryRow(
                first + k,
                tuple(float(c) for c in row),
                plants[k],
                i,
                a,
                ideal_checks,
                real_checks,
                not failed,
                tuple(failed),
                None,
                sampled,
                sampled_checks,
                refused,
            )
        )
    return out


# -- the summary: worst cases and the share that meets the requirements ------------------------
# (metric, larger is worse): read from a loop of a VaryRow by `metric_value`
SUMMARY_METRICS = (
    ("phase_margin_deg", False),
    ("gain_margin", False),
    ("ms", True),
    ("mt", True),
    ("delay_margin_s", False),
    ("load_overshoot_pct", True),
    ("load_rise_time_s", True),
    ("load_settling_time_s", True),
    ("drive_overshoot_pct", True),
    ("drive_rise_time_s", True),
    ("load_step_peak", True),
    ("load_step_recovery_time_s", True),
    ("load_step_torque_peak", True),
)
LOOPS = ("ideal", "as_built", "sampled")  # the loops of a row, as VaryRow names them


def metric_value(figures: AsBuiltRow | SampledActual | None, metric: str) -> float | None:
    """One figure of a loop of a row (AsBuiltRow, or SampledActual of the sampled loop) by its summary
    name; None where it does not exist."""
    if figures is None:
        return None
    steps: SampledActual | ActualAssessment
    if isinstance(figures, SampledActual):
        stable, m, steps, delay_margin = figures.stable, figures.margins, figures, figures.delay_margin_s
    else:
        m, steps = figures.actual.margins, figures.actual
        stable, delay_margin = m.stable, m.delay_margin
    disturbance, torque = figures.disturbance, figures.load_step_torque_peak
    if metric in ("phase_margin_deg", "gain_margin", "ms", "mt", "delay_margin_s"):
        if not stable or m is None:
            return None
        if metric == "delay_margin_s":
            return delay_margin
        value = getattr(m, metric)
        return math.inf if metric == "gain_margin" and value is None else value
    if metric == "load_step_torque_peak":
        return torque
    if metric.startswith("load_step_"):
        if disturbance is None:
            return None
        d = disturbance["load"]
        return d.peak_deviation if metric == "load_step_peak" else d.recovery_time_s
    output, name = metric.split("_", 1)
    step = getattr(steps, output)
    return None if step is None else getattr(step, name)


@dataclass(frozen=True)
class WorstCase:
    """The worst value of one figure over the stable rows, and the row (index, changes) that gives it."""

    loop: str  # "ideal", "as_built" or "sampled"
    metric: str
    value: float | None
    index: int | None
    changes: tuple[float, ...] | None


@dataclass(frozen=True)
class VarySummary:
    """rows: how many; met: how many meet everything (share_met = met / rows); unstable and invalid
    counts per loop (unstable_sampled: None without a sample time; sampled_refused: rows whose sampled
    loop was not computed); worst: a WorstCase per loop and metric."""

    rows: int
    met: int
    share_met: float
    unstable_ideal: int
    unstable_as_built: int
    invalid: int
    worst: tuple[WorstCase, ...]
    unstable_sampled: int | None = None
    sampled_refused: int = 0


class SummaryBuilder:
    """Accumulates VarySummary block by block (streamed rows are dropped after `add`)."""

    def __init__(self, sampled: bool = False) -> None:
        self.rows = self.met = self.unstable_ideal = self.unstable_as_built = self.invalid = 0
        self.unstable_sampled = self.sampled_refused = 0
        self._loops = LOOPS if sampled else LOOPS[:2]
        self._worst: dict[tuple[str, str], tuple[float, int, tuple[float, ...]]] = {}

    def add(self, rows: Sequence[VaryRow]) -> None:
        for row in rows:
            self.rows += 1
            self.met += row.met
            if row.plant is None or row.ideal is None or row.as_built is None:
                self.invalid += 1
                continue
            self.unstable_ideal += not row.ideal.actual.margins.stable
            self.unstable_as_built += not row.as_built.actual.margins.stable
            self.unstable_sampled += row.sampled is not None and not row.sampled.stable
            self.sampled_refused += row.sampled_refused is not None
            for loop in self._loops:
                figures = getattr(row, loop)
                for metric, larger_worse in SUMMARY_METRICS:
                    value = metric_value(figures, metric)
                    if value is None or math.isnan(value):
                        continue
                    key = (loop, metric)
                    best = self._worst.get(key)
                    worse = best is None or (value > best[0] if larger_worse else value < best[0])
                    if worse:
                        self._worst[key] = (value, row.index, row.changes)

    def result(self) -> VarySummary:
        worst = []
        for loop in self._loops:
            for metric, _ in SUMMARY_METRICS:
                value, index, changes = self._worst.get((loop, metric), (None, None, None))
                worst.append(WorstCase(loop, metric, value, index, changes))
        return VarySummary(
            self.rows,
            self.met,
            self.met / self.rows if self.rows else 0.0,
            self.unstable_ideal,
            self.unstable_as_built,
            self.invalid,
            tuple(worst),
            self.unstable_sampled if len(self._loops) == 3 else None,
            self.sampled_refused,
        )
