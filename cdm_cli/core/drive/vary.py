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

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from ..numerics.margins import loop_margins_rows
from ..poly.polybatch import stack_high_first
from ..response import StepMetrics, step_metrics_rows, step_samples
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
    numerators: dict  # in sigma: {"load": ..., "drive": ...}
    closed_loop: np.ndarray  # in sigma


def varied_plant(nominal: TwoMassPlant, parameter: str, factor: float) -> TwoMassPlant:
    if parameter == "q":
        return TwoMassPlant.from_q(nominal.q * factor)
    return replace(nominal, **{parameter: getattr(nominal, parameter) * factor})


def vary_plant(design: TwoMassDesign, parameter: str, changes: Sequence[float]) -> list[Variation]:
    """One Variation per relative change of `parameter` (Jm, Jl, Ks, or q of a normalized plant)."""
    nominal, gains = design.plant, design.gains
    loops, plants = [], []
    for change in changes:
        plant = varied_plant(nominal, parameter, 1.0 + change)
        ra, rr = plant.omega_a / nominal.omega_a, plant.omega_r / nominal.omega_a
        numerator = np.polymul([1.0, 0.0, ra**2], [gains.Kd, gains.Kp, gains.Ki])
        denominator = nominal.q * plant.Jm / nominal.Jm * np.polymul([1.0, 0.0, rr**2, 0.0, 0.0], [gains.Td, 1.0])
        loops.append((numerator, denominator, ra))
        plants.append(plant)
    width = max(d.size for _, d, _ in loops)
    margins = loop_margins_rows(stack_high_first([n for n, _, _ in loops], width),
                                stack_high_first([d for _, d, _ in loops], width))
    closed_loops = [np.trim_zeros(np.polyadd(d, n), "f") for n, d, _ in loops]
    outputs = [{"load": np.array([gains.Ki * ra**2]), "drive": gains.Ki * np.array([1.0, 0.0, ra**2])}
               for _, _, ra in loops]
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

        def kept(values) -> float | None:  # no margins for a loop that does not settle
            value = float(values[k])
            return value if stable and not np.isnan(value) else None

        result.append(Variation(
            plant=plant, change=float(change), stable=stable,
            phase_margin_deg=kept(margins.phase_margin_deg), gain_margin=kept(margins.gain_margin),
            ms=kept(margins.ms), mt=kept(margins.mt),
            load=metrics["load"], drive=metrics["drive"], numerators=numerators, closed_loop=closed,
        ))
    return result


def variation_checks(variation: Variation, requirements, output: str = "load"):
    """The spec's requirements on one variation (overshoot and settling of `output`), and whether
    the varied loop is degenerate (phase margin < 1 deg, Ms or Mt > 100)."""
    from .assessment import is_degenerate, requirement_checks

    metrics = variation.load if output == "load" else variation.drive
    checks = requirement_checks(requirements, None if metrics is None else metrics.overshoot_pct,
                                None if metrics is None else metrics.settling_time_s, variation.phase_margin_deg,
                                variation.gain_margin, variation.ms, variation.mt)
    degenerate = variation.stable and is_degenerate(variation.phase_margin_deg, variation.ms, variation.mt)
    return checks, degenerate


def variation_curves(variation: Variation, omega_a0: float, end_s: float, points: int = 600):
    """(t in s, load, drive) samples of one variation's step responses, for pictures."""
    curves = [step_samples(variation.numerators[o], variation.closed_loop, end_s * omega_a0, points)
              for o in ("load", "drive")]
    return curves[0][0] / omega_a0, curves[0][1], curves[1][1]
