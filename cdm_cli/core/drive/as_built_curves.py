"""Samples for the figures of a design on the drive as built: step and load-step responses in time,
and the loop's frequency response, each for the ideal plant (9) and the plant as built.

The figures only draw these samples; the reported figures (margins, step metrics, the load-step
peak) come from as_built_response and as_built_loop. The time responses are computed in the
normalized units of (13) (realresponse.normalize), as the reported metrics are, exactly for a loop
without delay and by drive.simulate with one, and given back in the plant's units.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..numerics.delayed import DelayedLoop as _Loop
from ..response import step_samples
from .as_built import DrivePlant
from .as_built_loop import SpeedController, closed_loop, loop_polynomials
from .as_built_response import normalize
from .simulate import Scenario, simulate

CURVE_SAMPLES = 600  # per time curve: a smooth line at print resolution, and a small SVG


@dataclass(frozen=True)
class TimeCurve:
    """One simulated response: times and both speeds, in the plant's units."""

    t: np.ndarray
    load: np.ndarray
    drive: np.ndarray


@dataclass(frozen=True)
class DriveCurves:
    """The curves of the drive as built beside the ideal plant's.

    step_actual: the unit reference step on the plant as built (None when the plant is ideal, its
    loop unstable, or an I-PD loop with a delay, which is not simulated);
    load_step: {"ideal", "actual"}: the speeds after a step of load_torque on the load at t = 0,
    r = 0 (an entry is None where that loop is unstable or not simulated);
    loop_actual: L(jw) of the plant as built at the frequencies of the ideal curves (None when ideal);
    phase_deg: {"ideal", "actual"}: arg L(jw) in degrees as a sum of factor angles (numerics.delayed.DelayedLoop.phase),
    continuous but for the jumps of +-180 deg at the jw-axis zeros and poles, where the numerical
    angle of L is ambiguous ("actual" None when ideal).
    """

    step_actual: TimeCurve | None
    load_step: dict[str, TimeCurve | None]
    loop_actual: np.ndarray | None
    load_torque: float
    phase_deg: dict[str, np.ndarray | None]


def ideal_plant(plant: DrivePlant) -> DrivePlant:
    """The mechanics alone, paper 000's model (9): no damping, friction, lag or delay."""
    return DrivePlant(plant.Jm, plant.Jl, plant.Ks)


def _thinned(trace_t: np.ndarray, *signals: np.ndarray) -> tuple[np.ndarray, ...]:
    """At most CURVE_SAMPLES evenly picked samples of a trace (the last one kept)."""
    stride = max(1, math.ceil(trace_t.size / CURVE_SAMPLES))
    pick = np.unique(np.append(np.arange(0, trace_t.size, stride), trace_t.size - 1))
    return tuple(s[pick] for s in (trace_t, *signals))


def _run(plant: DrivePlant, controller: SpeedController, scenario: Scenario, duration_s: float) -> TimeCurve:
    """One response in normalized units, returned in the plant's (times in s, torques in N m): the
    exact one of the delay-free loop (core.response, as the reported metrics of that loop), else a
    run of drive.simulate. `scenario` has either the reference step or the load step."""
    p, c, k = normalize(plant, controller)
    end = duration_s * k.omega_a
    if p.delay_s == 0:
        loop = closed_loop(p, c)
        numerators, size = (
            (loop.reference, scenario.reference)
            if scenario.reference
            else (loop.load_torque, scenario.load_torque / k.torque)
        )
        t, load = step_samples(numerators["load"], loop.characteristic, end, CURVE_SAMPLES)
        _, drive = step_samples(numerators["drive"], loop.characteristic, end, CURVE_SAMPLES)
        return TimeCurve(t / k.omega_a, size * load, size * drive)
    scaled = dataclasses.replace(scenario, load_torque=scenario.load_torque / k.torque)
    trace = simulate(p, c, scaled, end)
    t, load, drive = _thinned(trace.t / k.omega_a, trace.load_speed, trace.motor_speed)
    return TimeCurve(t, load, drive)


def drive_curves(
    plant: DrivePlant,
    controller: SpeedController,
    load_torque: float,
    omega_rad_s: np.ndarray,
    horizon_s: float,
    stable: dict[str, bool],
    simulable: bool,
) -> DriveCurves:
    """The curves of `DriveCurves` over [0, horizon_s].

    stable: {"ideal", "actual"}: the closed-loop stability the report decided (an unstable loop
    is not simulated); simulable: as_built_response.controller_simulable on the plant as built.
    """
    ideal = plant.ideal
    step_actual = None
    if not ideal and stable["actual"] and simulable:
        step_actual = _run(plant, controller, Scenario(reference=1.0), horizon_s)
    disturbance = Scenario(reference=0.0, load_torque=load_torque)
    load_step: dict[str, TimeCurve | None] = {
        "ideal": _run(ideal_plant(plant), controller, disturbance, horizon_s) if stable["ideal"] else None,
        "actual": None,
    }
    if not ideal and stable["actual"] and simulable:
        load_step["actual"] = _run(plant, controller, disturbance, horizon_s)
    w = np.asarray(omega_rad_s, dtype=float)
    phase: dict[str, np.ndarray | None] = {
        "ideal": np.degrees(_Loop(*loop_polynomials(ideal_plant(plant), controller), 0.0).phase(w)),
        "actual": None,
    }
    loop_actual = None
    if not ideal:
        loop = _Loop(*loop_polynomials(plant, controller), plant.delay_s)
        loop_actual = loop.value(w)
        phase["actual"] = np.degrees(loop.phase(w))
    return DriveCurves(step_actual, load_step, loop_actual, load_torque, phase)
