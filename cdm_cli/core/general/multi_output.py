"""One input, several measured outputs: P = A_c A_p + sum_k B_ck B_pk, and every loop's responses.

The plant is y_k = (B_pk / A_p)(u + d), with d a disturbance at the plant input,
and the controller A_c u = B_a r - sum_k B_ck y_k (paper 001, Fig. 1, with one
feedback polynomial per output; cdmtb's g2c with a list of B_p). Eliminating u:
    y_k / r = B_a B_pk / P,   u / r = B_a A_p / P,
    y_k / d = A_c B_pk / P,   u / d = -(sum_k B_ck B_pk) / P,
with B_a = P(0) / B_p1(0), so that the first output follows r without
steady-state error. The only scalar loop is the one broken at the plant input:
L = sum_k B_ck B_pk / (A_c A_p), whose return difference 1 + L = P / (A_c A_p)
gives the closed-loop poles; its margins are those of that single break point.
One output is the ordinary loop of core/general/loop.py, with the same P, L and B_a.

Responses whose final value is zero (a pendulum angle, a rejected disturbance)
have no rise time or overshoot in % of the final value. For those the settling
time is measured in a 2 % band of the largest excursion max |y(t) - y(inf)|,
and the peak is the value of largest magnitude. A response with a non-zero
final value also gets the usual step metrics (10-90 % rise, 2 % of the final
value, overshoot in %).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ...errors import InfeasibleDesign
from ..numerics.arrays import Coefficients
from ..numerics.margins import Margins, loop_margins
from ..numerics.zoom import zoom
from ..poly.analysis import PolynomialAnalysis, analyze
from ..response import SETTLING_BAND, StepMetrics, StepResponse, step_metrics

_GRID_PER_TIME_CONSTANT = 8
_MIN_SAMPLES = 2000
_MAX_SAMPLES = 200_000


@dataclass(frozen=True)
class Excursion:
    """The step response of num/den summarized by its value of largest magnitude; times in the model's unit."""

    final_value: float
    peak: float  # the signed value of largest |y(t)|, t >= 0 (t = 0+ included for a biproper system)
    peak_time: float
    settling_time: float  # last instant |y - y(inf)| = 2 % of the band reference (module docstring)
    metrics: StepMetrics | None  # rise, settling, overshoot when the final value is non-zero


@dataclass(frozen=True)
class MultiLoopAnalysis:
    outputs: tuple[str, ...]
    ac_ap: np.ndarray
    feedback: np.ndarray  # sum_k B_ck B_pk
    polynomial: PolynomialAnalysis
    margins: Margins  # of L = sum_k B_ck B_pk / (A_c A_p), broken at the plant input
    prefilter: float | None
    reference: dict[str, Excursion] | None  # y_k for a unit step of r on the first output
    control_effort: Excursion | None  # u for that step: B_a A_p / P
    disturbance: dict[str, Excursion] | None  # y_k for a unit step d at the plant input: A_c B_pk / P
    disturbance_control: Excursion | None  # u for that step: -sum_k B_ck B_pk / P


def verdict(stable: bool, margins: Margins | None) -> str | None:
    """Why a computed loop fails (exit 1), or None: unstable, or stable but degenerate, that is
    |phase margin| under 1 deg, Ms or Mt over 100 (one more degree of phase or 1 % of gain from the edge)."""
    if not stable:
        return "unstable"
    if margins is None:
        return None
    pm = margins.phase_margin_deg
    if (pm is not None and abs(pm) < 1.0) or margins.ms > 100 or margins.mt > 100:
        return "degenerate (|phase margin| under 1 deg, or Ms or Mt over 100)"
    return None


def _pad(p: np.ndarray, width: int) -> np.ndarray:
    return np.concatenate((np.zeros(width - p.size), p))


def excursion(
    num: Coefficients, den: Coefficients, impulse: bool = False, metrics: StepMetrics | None = None
) -> Excursion:
    """Peak, its time and the settling time of the exact step response of a stable num/den (with
    impulse=True: of its impulse response, the derivative of the step response; num/den strictly proper).
    `metrics`, when given, are step_metrics(num, den) computed already (with many loops at once).

    The peak is searched on a grid of eight samples per shortest time constant up to a horizon
    where every mode has decayed to 1e-7 of its weight, then located on ever finer grids between
    the neighbouring samples (three rounds, each 32 times finer).
    """
    response = StepResponse(num, den)
    if not response.stable:
        raise ValueError("the response of an unstable system has no peak")
    if (
        impulse
        and np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f").size
        >= np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f").size
    ):
        raise ValueError("the impulse response of a biproper system has an impulse at t = 0")
    signal = (lambda s: response.derivative(s, 1)) if impulse else response  # noqa: E731
    decay = float(np.min(-response.poles.real))
    # (t^m e^{-sigma t} of repeated poles decays a little later: 2 x the single-mode time)
    horizon = max(2.0 * np.log(1e7) / decay, 10.0 * response.time_scale())
    final = 0.0 if impulse else response.final_value
    if final != 0.0:
        horizon = max(horizon, response.horizon())
    samples = int(min(max(_GRID_PER_TIME_CONSTANT * horizon / response.time_scale(), _MIN_SAMPLES), _MAX_SAMPLES))
    t, y = response.uniform_samples(horizon, samples + 1, 1 if impulse else 0)
    k = int(np.argmax(np.abs(y)))
    peak_time, peak = float(t[k]), float(y[k])
    if 0 < k < samples:  # the extremum lies between the neighbouring samples
        peak_time, peak = zoom(signal, t[k - 1], t[k + 1], lambda s, v: int(np.argmax(np.abs(v))), rounds=3)
        if abs(peak) < abs(y[k]):
            peak_time, peak = float(t[k]), float(y[k])
    if final == 0.0:
        metrics = None
    elif metrics is None:
        metrics = step_metrics(num, den)
    if metrics is not None:
        settling = metrics.settling_time_s
    else:
        band = SETTLING_BAND * float(np.max(np.abs(y - final)))
        outside = np.flatnonzero(np.abs(y - final) > band)
        settling = 0.0
        if outside.size:  # the last exit from the band, on the exact response
            last = outside[-1]

            def exit_index(s: np.ndarray, v: np.ndarray) -> int:
                beyond = np.flatnonzero(np.abs(v - final) > band)
                return int(beyond[-1]) if beyond.size else 0

            settling, _ = zoom(signal, t[last], t[min(last + 1, samples)], exit_index, rounds=3)
    return Excursion(final_value=float(final), peak=peak, peak_time=peak_time, settling_time=settling, metrics=metrics)


@dataclass(frozen=True)
class DisturbanceInput:
    """A disturbance w that reaches the output through its own numerator: y = (B_p u + B_d w) / A_p,
    so y/w = A_c B_d / P and u/w = -B_c B_d / P (unit step and unit impulse)."""

    step_output: Excursion
    step_control: Excursion
    impulse_output: Excursion | None  # None when A_c B_d / P is biproper
    impulse_control: Excursion | None


def disturbance_input(bd: Coefficients, ac: Coefficients, bc: Coefficients, closed: Coefficients) -> DisturbanceInput:
    """The responses of a stable one-output loop to a disturbance with numerator B_d."""
    y = np.asarray(np.polymul(ac, bd), dtype=np.float64)
    u = np.asarray(-np.polymul(bc, bd), dtype=np.float64)
    order = np.trim_zeros(np.asarray(closed, float), "f").size

    def proper(p: np.ndarray) -> bool:
        return np.trim_zeros(p, "f").size < order

    return DisturbanceInput(
        excursion(y, closed),
        excursion(u, closed),
        excursion(y, closed, impulse=True) if proper(y) else None,
        excursion(u, closed, impulse=True) if proper(u) else None,
    )


def loop_parts(
    ap: Coefficients, bps: Sequence[Coefficients], ac: Coefficients, bcs: Sequence[Coefficients]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A_c A_p, sum_k B_ck B_pk (zero-padded to the width of the wider) and P (leading zeros trimmed)."""
    ac_ap = np.polymul(ac, np.asarray(ap, float))
    products = [np.polymul(bc, bp) for bc, bp in zip(bcs, bps)]
    width = max([ac_ap.size] + [p.size for p in products])
    feedback = sum((_pad(p, width) for p in products), np.zeros(width))
    return ac_ap, feedback, np.trim_zeros(_pad(ac_ap, width) + feedback, "f")


def analyze_outputs(
    ap: Coefficients,
    bps: Sequence[Coefficients],
    ac: Coefficients,
    bcs: Sequence[Coefficients],
    outputs: Sequence[str],
    disturbances: bool = True,
) -> MultiLoopAnalysis:
    """P, the margins at the plant input, and the reference and (unless disturbances=False) the input
    disturbance responses of every output."""
    if not (len(bps) == len(bcs) == len(outputs)) or not outputs:
        raise ValueError("one numerator and one feedback polynomial per output")
    ac_ap, feedback, closed = loop_parts(ap, bps, ac, bcs)
    if closed.size < 3 or np.any(closed == 0):
        raise InfeasibleDesign(f"the closed loop {closed.tolist()} has a zero coefficient: its ratios do not exist")
    polynomial = analyze(closed)
    margins = loop_margins(feedback, _pad(ac_ap, feedback.size))
    bp0 = float(np.asarray(bps[0], float)[-1])
    prefilter = float(closed[-1] / bp0) if bp0 != 0 else None
    found = (
        responses(ap, bps, ac, feedback, closed, prefilter, outputs, disturbances=disturbances)
        if polynomial.stable
        else LoopResponses(None, None, None, None)
    )
    return MultiLoopAnalysis(
        tuple(outputs),
        ac_ap,
        feedback,
        polynomial,
        margins,
        prefilter,
        found.reference,
        found.control_effort,
        found.disturbance,
        found.disturbance_control,
    )


@dataclass(frozen=True)
class LoopResponses:
    reference: dict[str, Excursion] | None
    control_effort: Excursion | None
    disturbance: dict[str, Excursion] | None
    disturbance_control: Excursion | None


def responses(
    ap: Coefficients,
    bps: Sequence[Coefficients],
    ac: Coefficients,
    feedback: Coefficients,
    closed: Coefficients,
    prefilter: float | None,
    outputs: Sequence[str],
    with_reference: bool = True,
    disturbances: bool = True,
) -> LoopResponses:
    """The step responses of a stable loop (module docstring); `feedback` is sum_k B_ck B_pk."""
    ap = np.asarray(ap, float)
    reference = effort = None
    if prefilter is not None:
        if with_reference:
            reference = {name: excursion(prefilter * np.asarray(bp, float), closed) for name, bp in zip(outputs, bps)}
        effort = excursion(prefilter * ap, closed)
    if not disturbances:
        return LoopResponses(reference, effort, None, None)
    disturbance = {
        name: excursion(np.asarray(np.polymul(ac, bp), dtype=np.float64), closed) for name, bp in zip(outputs, bps)
    }
    feedback = np.trim_zeros(np.asarray(feedback, float), "f")
    disturbance_u = excursion(-feedback, closed) if feedback.size else None
    return LoopResponses(reference, effort, disturbance, disturbance_u)


def single_output_responses(
    ap: Coefficients,
    bp: Coefficients,
    ac: Coefficients,
    bc: Coefficients,
    closed: Coefficients,
    prefilter: float | None,
) -> LoopResponses:
    """Control effort and input-disturbance responses of a one-output loop (its reference step is
    core/general/loop.py's)."""
    feedback = np.asarray(np.polymul(bc, bp), dtype=np.float64)
    return responses(ap, [bp], ac, feedback, closed, prefilter, ["y"], with_reference=False)
