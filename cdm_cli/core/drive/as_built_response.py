"""Responses of the loop as built: reference steps, load-torque steps, and their metrics.

Without a measurement delay the loop is rational (core.drive.as_built_loop.closed_loop) and
every response is the exact one of core.response; crossings and peaks are
refined on it. With a delay the responses come from core.drive.simulate (fixed step,
first-order hold of the delayed measurement, error O(h^2)); crossings are then
interpolated linearly between samples and a peak by the parabola through the
three samples around it.

Load-torque metrics, for the speed deviation d(t) after a step of the load torque:
  peak_deviation    max |d|, rad/s (a positive load torque slows the drive: d < 0 there);
  peak_time_s       when |d| is largest, from the load step;
  recovery_time_s   from the load step to the last instant with |d| = 2 % of the peak;
  iae               integral of |d| dt, rad (trapezoids on the samples).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ...errors import InfeasibleDesign, VerificationError
from ..numerics.arrays import OneOrFamily
from ..numerics.margins import Margins, loop_margins_rows
from ..numerics.zoom import zoom_last_exit, zoom_maximum
from ..poly.polybatch import stack_high_first
from ..response import SETTLING_BAND, StepMetrics, StepResponse, step_metrics, uniform_modes
from .as_built import DrivePlant
from .as_built_loop import DelayMargin, SpeedController, actual_margins, closed_loop, loop_polynomials
from .assessment import loop_requirement_checks, physical_margins
from .simulate import Scenario, Trace, simulate

if TYPE_CHECKING:
    from .assessment import Check, Requirements
    from .twomass import TwoMassDesign
    from .vary import Variation

RECOVERY_BAND = 0.02
_EXACT_SAMPLES = 20_001


@dataclass(frozen=True)
class DisturbanceMetrics:
    peak_deviation: float
    peak_time_s: float
    recovery_time_s: float
    iae: float


@dataclass(frozen=True)
class ActualAssessment:
    """The designed controller on the plant as built."""

    plant: DrivePlant
    margins: Margins
    load: StepMetrics | None
    drive: StepMetrics | None
    method: str  # "exact" or "fixed step"
    step_s: float | None  # the simulation step, with a delay


def _held(ends: np.ndarray, width: int) -> int:
    """The number of leading columns that every row holds (rows as for `_crossing`): the mask of the
    unheld rest is needed only from there on."""
    return min(int(ends.min()), width) if ends.size else width


def _crossing(t: np.ndarray, y: np.ndarray, level: float, ends: np.ndarray) -> np.ndarray:
    """Per row the first instant at which y reaches level (linear interpolation); NaN if never.
    t and y (rows, samples); row r holds ends[r] samples, the rest is ignored."""
    rows = np.arange(y.shape[0])
    above = y >= level
    k = np.argmax(above, axis=1)  # the first sample at the level; one past the row's end is none
    before = np.maximum(k - 1, 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        value = t[rows, before] + (level - y[rows, before]) / (y[rows, k] - y[rows, before]) * (
            t[rows, k] - t[rows, before]
        )
    return np.where(~above[rows, k] | (k >= ends), math.nan, np.where(k == 0, t[rows, 0], value))


def _last_exit(t: np.ndarray, outside: np.ndarray, excess: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Per row the last instant at which the signal leaves its band (0 if never outside, inf if still
    outside at its last sample); excess = |signal| - band; rows as for `_crossing` (outside is changed)."""
    rows = np.arange(outside.shape[0])
    held = _held(ends, outside.shape[1])
    outside[:, held:] &= np.arange(held, outside.shape[1]) < ends[:, None]
    k = outside.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1)
    after = np.minimum(k + 1, outside.shape[1] - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        value = t[rows, k] + excess[rows, k] / (excess[rows, k] - excess[rows, after]) * (t[rows, after] - t[rows, k])
    return np.where(~outside[rows, k], 0.0, np.where(k == ends - 1, math.inf, value))


def _parabola_peak(t: np.ndarray, y: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row (peak, time) of the largest sample, by the parabola through it and its neighbours
    (the sample itself at either end of the row or on a straight line)."""
    rows = np.arange(y.shape[0])
    k = np.argmax(np.where(np.arange(y.shape[1]) < ends[:, None], y, -np.inf), axis=1)
    before, after = np.maximum(k - 1, 0), np.minimum(k + 1, y.shape[1] - 1)
    y0, y1, y2 = y[rows, before], y[rows, k], y[rows, after]
    curvature = y0 - 2 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = 0.5 * (y0 - y2) / curvature
        peak, when = y1 - 0.25 * (y0 - y2) * offset, t[rows, k] + offset * (t[rows, after] - t[rows, k])
    plain = (k == 0) | (k == ends - 1) | (curvature == 0)
    return np.where(plain, y1, peak), np.where(plain, t[rows, k], when)


def _rows_of(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One trace (1-D t, y) as the single row of the row functions."""
    return t[None, :], y[None, :], np.array([t.size])


def sampled_step_metrics_rows(t: np.ndarray, y: np.ndarray, final: float, ends: np.ndarray) -> list[StepMetrics]:
    """Rise time 10-90 %, 2 % settling time and overshoot of samples y(t) of step responses, per row
    (t and y (rows, samples), row r of ends[r] samples)."""
    y = y / final if final != 1.0 else y  # y / 1.0 is y
    rise = _crossing(t, y, 0.9, ends) - _crossing(t, y, 0.1, ends)
    error = np.abs(y - 1.0)
    settling = _last_exit(t, error > SETTLING_BAND, error - SETTLING_BAND, ends)
    peaks, whens = _parabola_peak(t, y, ends)
    out = []
    for r, peak, when, settle in zip(rise.tolist(), peaks.tolist(), whens.tolist(), settling.tolist()):
        excess = peak - 1.0 if peak - 1.0 > 1e-7 else 0.0
        out.append(
            StepMetrics(
                rise_time_s=r,
                settling_time_s=settle,
                overshoot_pct=100 * excess,
                peak=peak * final,
                peak_time_s=when if excess > 0 else None,
                final_value=final,
            )
        )
    return out


def sampled_step_metrics(t: np.ndarray, y: np.ndarray, final: float) -> StepMetrics:
    """Rise time 10-90 %, 2 % settling time and overshoot of samples y(t) of a step response."""
    return sampled_step_metrics_rows(*_rows_of(t, y)[:2], final, np.array([t.size]))[0]


def _recovery_and_iae(
    t: np.ndarray, magnitude: np.ndarray, peak: np.ndarray, ends: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """recovery_time_s (the last exit from 2 % of the peak) and iae (trapezoids, as np.trapezoid) per row."""
    band = RECOVERY_BAND * peak[:, None]
    recovery = _last_exit(t, magnitude > band, magnitude - band, ends)
    terms = magnitude[:, 1:] + magnitude[:, :-1]
    terms *= np.diff(t, axis=1)  # the trapezoids, in place: diff(t) (m_1 + m_0) / 2
    terms /= 2.0
    iae = np.array([np.add.reduce(row[: end - 1]) for row, end in zip(terms, ends)])  # each row summed alone
    return recovery, iae


def sampled_disturbance_metrics_rows(t: np.ndarray, d: np.ndarray, ends: np.ndarray) -> list[DisturbanceMetrics]:
    """Metrics of deviation samples d(t) per row (module docstring; rows as sampled_step_metrics_rows)."""
    return magnitude_metrics_rows(t, np.abs(d), ends)


def magnitude_metrics_rows(t: np.ndarray, magnitude: np.ndarray, ends: np.ndarray) -> list[DisturbanceMetrics]:
    """sampled_disturbance_metrics_rows of deviations d given as |d| (a caller that has it already)."""
    peak, when = _parabola_peak(t, magnitude, ends)
    recovery, iae = _recovery_and_iae(t, magnitude, peak, ends)
    return [
        DisturbanceMetrics(peak_deviation=p, peak_time_s=w, recovery_time_s=r, iae=a)
        for p, w, r, a in zip(peak.tolist(), when.tolist(), recovery.tolist(), iae.tolist())
    ]


def sampled_disturbance_metrics(
    t: np.ndarray, d: np.ndarray, refine: Callable[[float, float], tuple[float, float]] | None = None
) -> DisturbanceMetrics:
    """Metrics of the deviation samples d(t), t from the load step (module docstring); refine(lo, hi)
    gives (peak, time) of |d| between the samples around the largest one, in place of the parabola."""
    if refine is None:
        return sampled_disturbance_metrics_rows(*_rows_of(t, d))[0]
    times, magnitude, ends = _rows_of(t, np.abs(d))
    k = int(np.argmax(magnitude[0]))
    peak, when = refine(t[max(k - 1, 0)], t[min(k + 1, t.size - 1)])
    recovery, iae = _recovery_and_iae(times, magnitude, np.array([peak]), ends)
    return DisturbanceMetrics(
        peak_deviation=peak, peak_time_s=when, recovery_time_s=float(recovery[0]), iae=float(iae[0])
    )


def _zero_final_step(
    num: np.ndarray, den: np.ndarray, t: np.ndarray
) -> tuple[Callable[[np.ndarray], np.ndarray], np.ndarray]:
    """The exact step response of a strictly proper num/den with num(0) = 0, as a callable, and its
    values on the uniform grid t (from 0).

    core.response.StepResponse scales its conditioning test by the final value, which is 0
    here, and so always takes its slower matrix-exponential path. Partial fractions,
    y(t) = sum_i w_i e^{p_i t} with w_i = num(p_i)/(den'(p_i) p_i), are used instead while
    their terms cancel by less than 1e6 on the grid t; otherwise StepResponse is used.
    """
    poles = np.roots(den)
    with np.errstate(divide="ignore", invalid="ignore"):
        weights = np.polyval(num, poles) / (np.polyval(np.polyder(den), poles) * poles)

    def modal(s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        values: np.ndarray = (np.exp(np.multiply.outer(s, poles)) @ weights).real
        return values

    if np.all(np.isfinite(weights)) and np.all(poles != 0):
        values = (uniform_modes(poles, t[1], t.size) @ weights).real if t.size > 1 else modal(t)
        if np.sum(np.abs(weights)) < 1e6 * max(float(np.max(np.abs(values))), 1e-300):
            return modal, values
    response = StepResponse(num, den)
    return response, response(t)


def _exact_disturbance(num: np.ndarray, den: np.ndarray, amplitude: float, horizon: float) -> DisturbanceMetrics:
    t = np.linspace(0.0, horizon, _EXACT_SAMPLES)
    response, values = _zero_final_step(num, den, t)
    d = amplitude * values

    def refine(lo: float, hi: float) -> tuple[float, float]:
        return zoom_maximum(lambda s: np.abs(amplitude * response(s)), lo, hi)

    metrics = sampled_disturbance_metrics(t, d, refine)
    if math.isfinite(metrics.recovery_time_s) and metrics.recovery_time_s > 0:
        # Polish the last exit from the band on the exact response.
        band = RECOVERY_BAND * metrics.peak_deviation
        k = int(np.searchsorted(t, metrics.recovery_time_s))
        exit_time = zoom_last_exit(
            lambda s: np.abs(amplitude * response(s)) > band, t[max(k - 1, 0)], t[min(k, t.size - 1)]
        )
        metrics = DisturbanceMetrics(metrics.peak_deviation, metrics.peak_time_s, exit_time, metrics.iae)
    return metrics


def _settled(t: np.ndarray, signal: np.ndarray, reference: float, scale: float) -> bool:
    """True when the last quarter of the samples stays within 0.5 % of scale around reference."""
    columns = [signal[:, j][None, :] for j in range(signal.shape[1])] if signal.ndim == 2 else [signal[None, :]]
    return bool(settled_rows(t[None, :], columns, reference, np.array([scale]), np.array([t.size]))[0])


def settled_rows(
    t: np.ndarray, signals: Sequence[np.ndarray], reference: float, scale: np.ndarray, ends: np.ndarray
) -> np.ndarray:
    """`_settled` per row of (rows, samples) arrays, every signal of a row within its band (rows as
    for `_crossing`)."""
    last = t[np.arange(t.shape[0]), ends - 1]
    # t rises along each row: only the columns from the earliest start of a last quarter are read
    first = min(int(np.searchsorted(row, 0.75 * end)) for row, end in zip(t, last))
    t = t[:, first:]
    tail = (np.arange(first, first + t.shape[1]) < ends[:, None]) & (t >= 0.75 * last[:, None])
    within = np.ones(t.shape, bool)
    for signal in signals:
        within &= np.abs(signal[:, first:] - reference) <= 0.005 * scale[:, None]
    settled: np.ndarray = np.all(~tail | within, axis=1)
    return settled


def response_horizon(plant: DrivePlant, controller: SpeedController) -> float:
    """From the delay-free loop's own poles: the exact step response's horizon (core.response)."""
    loop = closed_loop(DrivePlant(plant.Jm, plant.Jl, plant.Ks, plant.cs, plant.bl, plant.torque_lag_s), controller)
    response = StepResponse(loop.reference["load"], loop.characteristic)
    return response.horizon() if response.stable else 10.0 * response.time_scale()


def simulate_until_settled(
    plant: DrivePlant,
    controller: SpeedController,
    scenario: Scenario,
    signal: Callable[[Trace], tuple[np.ndarray, float, float]],
    step: float | None = None,
    start: float | None = None,
) -> Trace:
    """Simulate, doubling the horizon (up to 64 times) until the signal has settled."""
    horizon = start if start is not None else response_horizon(plant, controller)
    for _ in range(7):
        trace = simulate(plant, controller, scenario, horizon, step)
        values, reference, scale = signal(trace)
        if _settled(trace.t, values, reference, scale):
            break
        horizon *= 2.0
    return trace


def reference_responses(
    plant: DrivePlant, controller: SpeedController, step: float | None = None
) -> tuple[dict[str, StepMetrics | None], str, float | None]:
    """{load, drive}: StepMetrics of a unit reference step (None when unstable), the method, the step."""
    if plant.delay_s == 0:
        loop = closed_loop(plant, controller)
        return ({k: step_metrics(loop.reference[k], loop.characteristic) for k in ("load", "drive")}, "exact", None)
    trace = simulate_until_settled(
        plant,
        controller,
        Scenario(reference=1.0),
        lambda tr: (np.column_stack((tr.load_speed, tr.motor_speed)), 1.0, 1.0),
        step,
    )
    return (
        {
            "load": sampled_step_metrics(trace.t, trace.load_speed, 1.0),
            "drive": sampled_step_metrics(trace.t, trace.motor_speed, 1.0),
        },
        "fixed step",
        trace.step_s,
    )


def _load_step_trace(plant: DrivePlant, controller: SpeedController, load_torque: float, step: float | None) -> Trace:
    """The simulated load step (r = 0, load_torque at t = 0) until both speeds have settled."""

    def signal(tr: Trace) -> tuple[np.ndarray, float, float]:
        both = np.column_stack((tr.load_speed, tr.motor_speed))
        return both, 0.0, max(float(np.max(np.abs(both))), 1e-300)

    return simulate_until_settled(plant, controller, Scenario(reference=0.0, load_torque=load_torque), signal, step)


def disturbance_responses(
    plant: DrivePlant, controller: SpeedController, load_torque: float, step: float | None = None
) -> dict[str, DisturbanceMetrics]:
    """{load, drive}: DisturbanceMetrics after a step load_torque on the load at t = 0, r = 0."""
    loop = closed_loop(DrivePlant(plant.Jm, plant.Jl, plant.Ks, plant.cs, plant.bl, plant.torque_lag_s), controller)
    if plant.delay_s == 0:
        reference = StepResponse(loop.reference["load"], loop.characteristic)
        horizon = reference.horizon()
        return {
            k: _exact_disturbance(loop.load_torque[k], loop.characteristic, load_torque, horizon)
            for k in ("load", "drive")
        }

    trace = _load_step_trace(plant, controller, load_torque, step)
    return {
        "load": sampled_disturbance_metrics(trace.t, trace.load_speed),
        "drive": sampled_disturbance_metrics(trace.t, trace.motor_speed),
    }


def load_step_torque_peak(
    plant: DrivePlant, controller: SpeedController, load_torque: float, step: float | None = None
) -> float:
    """max |motor torque| of the linear loop after a step load_torque on the load at t = 0, r = 0:
    the simulated samples (core.drive.simulate; exact samples without a delay) until the speeds
    have settled, the peak by the parabola through the largest sample and its neighbours."""

    trace = _load_step_trace(plant, controller, load_torque, step)
    peak, _ = _parabola_peak(*_rows_of(trace.t, np.abs(trace.motor_torque)))
    return float(peak[0])


@dataclass(frozen=True)
class _Scales:
    omega_a: float  # time t* = omega_a t
    torque: float  # T = torque T*, Jm omega_a / q as in (15)


def normalize(
    plant: DrivePlant, controller: SpeedController[OneOrFamily]
) -> tuple[DrivePlant, SpeedController[OneOrFamily], _Scales]:
    """The same loop in the normalized units of (13): t* = w_a t, torque / (Jm w_a / q), speeds as they are.

    Then Jm* = q, Jl* = Ks* = 1 - q, and the gains are those of (15)-(18) read backwards,
    so that badly scaled physical units (inertias of 1e120) cost no accuracy. The controller's
    gains may be arrays (one controller per entry, as core.tune_rows takes them).
    """
    wa = math.sqrt(plant.Ks / plant.Jl)
    q = plant.Jm / (plant.Jm + plant.Jl)
    torque = plant.Jm * wa / q
    scaled = DrivePlant(
        Jm=q,
        Jl=1.0 - q,
        Ks=1.0 - q,
        cs=plant.cs / torque,
        bl=plant.bl / torque,
        torque_lag_s=plant.torque_lag_s * wa,
        delay_s=plant.delay_s * wa,
    )
    # ki / torque / wa, not ki / (torque wa): the product overflows for inertias of 1e9 and a Ks of 1e298.
    ctrl = SpeedController(
        ki=controller.ki / torque / wa,
        kp=controller.kp / torque,
        kd=controller.kd / torque * wa,
        Td=controller.Td * wa,
        kr=controller.kr / torque,
    )
    given = (controller.ki, controller.kp, controller.kd, controller.Td, controller.kr)
    scaled_gains = (ctrl.ki, ctrl.kp, ctrl.kd, ctrl.Td, ctrl.kr)
    if all(isinstance(b, float) for b in given + scaled_gains):  # one controller: the test on plain numbers
        lost = any(not math.isfinite(b) or (a != 0 and b == 0) for a, b in zip(given, scaled_gains))
    else:
        lost = any(
            np.any(~np.isfinite(b) | ((np.asarray(a) != 0) & (np.asarray(b) == 0))) for a, b in zip(given, scaled_gains)
        )
    if lost:
        raise InfeasibleDesign(
            f"the controller's gains leave floating point in the normalized units of the drive "
            f"(w_a = {wa:.3g} rad/s, torque unit {torque:.3g} N m): check the units of Jm, Jl and Ks"
        )
    return scaled, ctrl, _Scales(wa, torque)


def delay_margin(plant: DrivePlant, controller: SpeedController) -> DelayMargin:
    """How much more measurement delay the controller takes on the drive as built (as_built_loop.DelayMargin).

    On the normalized loop (`normalize`), its delay exact (as_built_loop.delayed_margins: the gain
    crossings of the rational part, the phase there lowered by w T_m, stability by the argument
    principle), then in the plant's units: theta_d = min_i (PM_i mod 2 pi)/w_i (core.numerics.margins).
    """
    p, c, k = normalize(plant, controller)
    margins = actual_margins(p, c)
    w = margins.delay_margin_frequency_rad_s
    if margins.delay_margin is None:  # actual_margins always gives one
        raise VerificationError("internal check failed: the margins of the loop as built carry no delay margin")
    return DelayMargin(
        extra_delay_s=margins.delay_margin / k.omega_a,
        frequency_rad_s=None if w is None else w * k.omega_a,
        stable=margins.stable,
    )


def _physical_step(m: StepMetrics | None, wa: float) -> StepMetrics | None:
    return None if m is None else m.scaled(1.0 / wa)


def assess_actual(
    plant: DrivePlant, controller: SpeedController, step: float | None = None, responses: bool = True
) -> ActualAssessment:
    """Margins (delay exact) and reference-step metrics of the controller on the plant as built,
    computed in normalized units and reported in physical ones; responses=False: margins only."""
    p, c, k = normalize(plant, controller)
    margins = physical_margins(actual_margins(p, c), k.omega_a)
    if not margins.stable or not responses:
        return ActualAssessment(plant, margins, None, None, "exact" if plant.delay_s == 0 else "fixed step", None)
    metrics, method, h = reference_responses(p, c, None if step is None else step * k.omega_a)
    return ActualAssessment(
        plant,
        margins,
        _physical_step(metrics["load"], k.omega_a),
        _physical_step(metrics["drive"], k.omega_a),
        method,
        None if h is None else h / k.omega_a,
    )


def load_step_figures(
    plant: DrivePlant, controller: SpeedController, load_torque: float, step: float | None = None
) -> dict[str, DisturbanceMetrics]:
    """disturbance_responses in normalized units (see normalize), reported in physical ones."""
    p, c, k = normalize(plant, controller)
    metrics = disturbance_responses(p, c, load_torque / k.torque, None if step is None else step * k.omega_a)
    return {
        key: DisturbanceMetrics(
            m.peak_deviation, m.peak_time_s / k.omega_a, m.recovery_time_s / k.omega_a, m.iae / k.omega_a
        )
        for key, m in metrics.items()
    }


@dataclass(frozen=True)
class DriveAssessment:
    """A design on the drive as built.

    actual: margins and reference steps on the real plant (None when the plant is the ideal (9));
    disturbance: the load-step figures of load_step_figures, on the actual plant when there is one
    (None when that loop is unstable or cannot be simulated); simulable: see controller_simulable.
    """

    plant: DrivePlant
    actual: ActualAssessment | None
    disturbance: dict[str, DisturbanceMetrics] | None
    load_torque: float
    simulable: bool
    checks: tuple[Check, ...] = ()  # the spec's requirements on the actual loop
    torque_max: float | None = None  # the motor torque limit, N m (None: none given)

    @property
    def load_within_torque_limit(self) -> bool | None:
        """Whether the drive can hold the load step of the load-step figures (reference 0): the
        integrator returns the speed to 0, where the motor torque settles at the load torque, so
        |T_L| must lie below the limit. None without a limit."""
        return None if self.torque_max is None else abs(self.load_torque) < self.torque_max

    @property
    def all_met(self) -> bool:
        """The loop as built is stable and meets every requirement (true for the ideal plant (9),
        which the design's own assessment judges)."""
        return self.actual is None or (self.actual.margins.stable and all(c.met for c in self.checks))


def controller_simulable(controller: SpeedController, plant: DrivePlant) -> bool:
    """I-PD (Td = 0, Kd != 0) differentiates the measured speed: without a delay its loop is
    rational and exact; with one it is not simulated."""
    return plant.delay_s == 0 or controller.Td > 0 or controller.kd == 0


def assess_drive(
    plant: DrivePlant,
    controller: SpeedController,
    load_torque: float,
    ideal_stable: bool,
    requirements: Requirements | None = None,
    output: str = "load",
    torque_max: float | None = None,
) -> DriveAssessment:
    """The controller designed for the ideal plant, on the plant as built, and its load-torque step;
    the requirements (assessment.Requirements) are checked on the actual loop too, and the load step
    against the motor torque limit torque_max (N m) when one is given."""
    simulable = controller_simulable(controller, plant)
    actual = None if plant.ideal else assess_actual(plant, controller, responses=simulable)
    stable = actual.margins.stable if actual is not None else ideal_stable
    disturbance = load_step_figures(plant, controller, load_torque) if stable and simulable else None
    checks: tuple[Check, ...] = ()
    if actual is not None and requirements is not None:
        checks = tuple(loop_requirement_checks(requirements, getattr(actual, output), actual.margins))
    return DriveAssessment(plant, actual, disturbance, load_torque, simulable, checks, torque_max)


# -- one simulated run: `cdm simulate` --------------------------------------------------------
@dataclass(frozen=True)
class RunMetrics:
    """Figures of one simulated run.

    load, drive: step metrics of the reference step, on the samples before the load step;
    oscillation: how often each speed crosses the reference before its 2 % settling time;
    disturbance: DisturbanceMetrics of the deviation w - r after the load step (None without one);
    unsettled_at_load: the larger |w - r| of the two speeds at the load step, what is left of the
    reference step there (0 without a reference step, None without a load step).
    """

    load: StepMetrics | None
    drive: StepMetrics | None
    motor_torque_peak: float
    saturated: bool
    oscillation: dict[str, int | None]  # {load_crossings, drive_crossings}
    disturbance: dict[str, DisturbanceMetrics] | None
    unsettled_at_load: float | None = None


@dataclass(frozen=True)
class Run:
    plant: DrivePlant
    scenario: Scenario
    trace: Trace
    metrics: RunMetrics


def reference_crossings(t: np.ndarray, y: np.ndarray, reference: float, until: float) -> int:
    """Sign changes of y - reference on the samples with t <= until (the settling time)."""
    error = np.sign(y[t <= until] - reference)
    error = error[error != 0]
    return int(np.count_nonzero(np.diff(error)))


def run_metrics(trace: Trace, scenario: Scenario) -> RunMetrics:
    with_load = scenario.load_torque != 0
    # the samples before the load step, and from it: slices (views), not copies
    split = int(np.searchsorted(trace.t, trace.load_at_s)) if with_load and trace.load_at_s > 0 else trace.t.size
    before = slice(0, split)
    steps: dict[str, StepMetrics | None] = {}
    crossings: dict[str, int | None] = {}
    for key, speed in (("load", trace.load_speed), ("drive", trace.motor_speed)):
        if scenario.reference != 0 and split > 2:
            m = sampled_step_metrics(trace.t[before], speed[before], scenario.reference)
            steps[key] = m
            until = m.settling_time_s if math.isfinite(m.settling_time_s) else trace.t[split - 1]
            crossings[f"{key}_crossings"] = reference_crossings(
                trace.t[before], speed[before], scenario.reference, until
            )
        else:
            steps[key], crossings[f"{key}_crossings"] = None, None
    disturbance: dict[str, DisturbanceMetrics] | None = None
    unsettled: float | None = None
    if with_load:
        first = int(np.searchsorted(trace.t, trace.load_at_s))
        t = trace.t[first:] - trace.load_at_s
        disturbance = {
            key: sampled_disturbance_metrics(t, speed[first:] - scenario.reference)
            for key, speed in (("load", trace.load_speed), ("drive", trace.motor_speed))
        }
        unsettled = max(
            abs(float(speed[first]) - scenario.reference) for speed in (trace.load_speed, trace.motor_speed)
        )
    return RunMetrics(
        load=steps["load"],
        drive=steps["drive"],
        motor_torque_peak=float(np.max(np.abs(trace.motor_torque))),
        saturated=bool(trace.saturated.any()),
        oscillation=crossings,
        disturbance=disturbance,
        unsettled_at_load=unsettled,
    )


def run_scenario(
    plant: DrivePlant, controller: SpeedController, scenario: Scenario, duration: float, step: float | None = None
) -> Run:
    """Simulate in the normalized units of `normalize`, then report the trace in physical units."""
    p, c, k = normalize(plant, controller)
    wa, torque = k.omega_a, k.torque
    scaled = Scenario(
        reference=scenario.reference,
        load_torque=scenario.load_torque / torque,
        load_at_s=scenario.load_at_s * wa,
        torque_max=None if scenario.torque_max is None else scenario.torque_max / torque,
        anti_windup=scenario.anti_windup,
        tracking_time_s=None if scenario.tracking_time_s is None else scenario.tracking_time_s * wa,
    )
    raw = simulate(p, c, scaled, duration * wa, None if step is None else step * wa)
    # in place: a trace of 5,000,000 samples is not copied
    raw.t[:] /= wa
    for column in (raw.motor_torque, raw.shaft_torque, raw.load_torque):
        column *= torque
    if scenario.torque_max is not None:  # the lag's output is within the limit; the unit change rounds
        np.clip(raw.motor_torque, -scenario.torque_max, scenario.torque_max, out=raw.motor_torque)
    trace = dataclasses.replace(raw, step_s=raw.step_s / wa, load_at_s=raw.load_at_s / wa)
    return Run(plant, scenario, trace, run_metrics(trace, scenario))


# -- a column for sweeps: the load-step peak of many ideal designs at once -------------------
def varied_load_step_peaks(
    drive: DrivePlant,
    design: TwoMassDesign,
    variations: Sequence[Variation],
    load_torque: float,
    progress: Callable[[int, int], None] | None = None,
) -> list[float | None]:
    """max |w_l| after the load step for each varied plant (cdm vary), with the fixed physical
    controller and the losses, lag and delay of the drive as built; None where unstable.
    progress(done, total) is called after each variation."""
    controller = SpeedController.from_gains(design.physical_gains)
    plants = [
        dataclasses.replace(drive, Jm=float(v.plant.Jm), Jl=float(v.plant.Jl), Ks=float(v.plant.Ks)) for v in variations
    ]
    stable = actual_stability(plants, controller)
    peaks: list[float | None] = []
    for plant, v, ok in zip(plants, variations, stable):
        peaks.append(
            load_step_figures(plant, controller, load_torque)["load"].peak_deviation if v.stable and ok else None
        )
        if progress is not None:
            progress(len(peaks), len(plants))
    return peaks


def actual_stability(plants: Sequence[DrivePlant], controller: SpeedController) -> list[bool]:
    """actual_margins(plant, controller).stable for each plant (normalized as load_step_figures
    does); without a delay, the Hurwitz test of all the loops in one call of loop_margins_rows."""
    normalized = [normalize(plant, controller)[:2] for plant in plants]
    if any(p.delay_s > 0 for p, _ in normalized) or not normalized:
        return [actual_margins(p, c).stable for p, c in normalized]
    loops = [loop_polynomials(p, c) for p, c in normalized]
    width = max(max(n.size, d.size) for n, d in loops)
    return [
        bool(s)
        for s in loop_margins_rows(
            stack_high_first([n for n, _ in loops], width),
            stack_high_first([d for _, d in loops], width),
            with_poles=False,
        ).stable
    ]
