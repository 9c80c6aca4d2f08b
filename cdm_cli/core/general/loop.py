"""Analysis of a given SISO plant with a given two-parameter controller (`cdm loop`).

P = A_c A_p + B_c B_p (paper 001, eq. 1), L = B_c B_p / (A_c A_p), and the
reference response y/r = B_a B_p / P (eq. 8) with the prefilter B_a = P(0)/B_p(0)
that gives zero steady-state error.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ...errors import InfeasibleDesign, SpecError
from ..numerics.delayed import delayed_margins
from ..numerics.margins import Margins, delay_margin_rows, loop_margins, sampled_margins
from ..numerics.sampling import controllable_realization, tustin_in_w, zoh, zoh_in_w
from ..poly.analysis import PolynomialAnalysis, analyze
from ..response import StepMetrics, step_metrics


@dataclass(frozen=True)
class LoopAnalysis:
    ac_ap: np.ndarray
    bc_bp: np.ndarray
    polynomial: PolynomialAnalysis  # of P: gamma, tau, gamma*, verdicts, stability
    margins: Margins
    prefilter: float | None
    reference: StepMetrics | None  # of B_a B_p / P


def _degree(p: Sequence[float]) -> int:
    return np.trim_zeros(np.asarray(p, float), "f").size - 1


def require_proper_responses(
    ac: Sequence[float],
    bc: Sequence[float],
    ap: Sequence[float],
    numerators: dict[str, Sequence[float]],
    closed: Sequence[float],
) -> None:
    """The one rule for improper plants and improper controllers alike: every closed-loop response
    cdm loop reports must be proper, deg P >= the degree of its numerator. y/r = Ba Bp/P, u/r =
    Ba Ap/P and u/d = -Bc Bp/P always are; y/d = Ac B/P, the response to a disturbance entering
    through the numerator B (the plant's, at its input, or a named disturbance's), is not when
    deg B > deg Ap and deg Bc < deg Ac. SpecError (exit 2) naming the response otherwise."""
    degree = _degree(closed)
    for name, numerator in numerators.items():
        if _degree(ac) + _degree(numerator) > degree:
            raise SpecError(
                f"the response y/d = Ac B/P to {name} is improper (numerator of degree "
                f"{_degree(ac) + _degree(numerator)}, P of degree {degree}): cdm loop reports every closed-loop "
                "response, so each must be proper. An improper plant (deg num > deg den) is accepted, as an improper "
                "controller is, where deg Bc >= deg Ac keeps the responses proper"
            )


def analyze_loop(ap: Sequence[float], bp: Sequence[float], ac: Sequence[float], bc: Sequence[float]) -> LoopAnalysis:
    ac_ap, bc_bp = np.polymul(ac, ap), np.polymul(bc, bp)
    closed = np.trim_zeros(np.polyadd(ac_ap, bc_bp), "f")
    if closed.size < 2 or closed[-1] == 0:
        raise InfeasibleDesign(
            f"the closed loop {closed.tolist()} has degree 0 or a root at s = 0: "
            "it has no time constant and no reference response"
        )
    width = max(ac_ap.size, bc_bp.size)

    def pad(p: np.ndarray) -> np.ndarray:
        return np.concatenate((np.zeros(width - p.size), p))

    bp0 = float(np.asarray(bp, float)[-1])
    prefilter = float(closed[-1] / bp0) if bp0 != 0 else None
    polynomial = analyze(closed, first_order=True)  # degree 1: margins and steps, no ratios
    reference = step_metrics(prefilter * np.asarray(bp, float), closed) if prefilter and polynomial.stable else None
    return LoopAnalysis(ac_ap, bc_bp, polynomial, loop_margins(pad(bc_bp), pad(ac_ap)), prefilter, reference)


# -- loops with a delay, and sampled loops: margins only -----------------------------------------
@dataclass(frozen=True)
class MarginsOnlyLoop:
    """A loop whose characteristic function is not a polynomial in s, analysed by its margins.

    With a delay, L = Bc Bp e^{-s T}/(Ac Ap) and Q(s) = Ac Ap + Bc Bp e^{-s T} is a quasi-polynomial:
    it has infinitely many roots, no CDM ratios, and its step responses are not sums of modes.
    Sampled, L(z) = C(z) P(z) with P the zero-order hold of Bp/Ap and C Tustin's rule on Bc/Ac;
    its closed loop is a polynomial in z, not the P = Ac Ap + Bc Bp of the continuous spec.
    Frequencies in rad per time unit of the plant, a sampled loop's up to the Nyquist frequency
    pi/T; delay_margin is the extra delay (exact for whole samples z^-n when sampled).
    """

    ac_ap: np.ndarray
    bc_bp: np.ndarray
    margins: Margins
    delay: float | None
    sample_time: float | None


def _without_peaks_when_unstable(margins: Margins) -> Margins:
    """Ms and Mt of an unstable loop measure nothing (margins.loop_margins_rows): NaN, as there."""
    if margins.stable:
        return margins
    nan = float("nan")
    return replace(margins, ms=nan, ms_frequency_rad_s=nan, mt=nan, mt_frequency_rad_s=nan)


def analyze_delayed_loop(
    ap: Sequence[float], bp: Sequence[float], ac: Sequence[float], bc: Sequence[float], delay: float
) -> MarginsOnlyLoop:
    """Margins of L = Bc Bp e^{-s delay}/(Ac Ap), exact on the delay (core.numerics.delayed);
    L must be strictly proper (the caller refuses the neutral-type biproper loop)."""
    ac_ap = np.asarray(np.polymul(ac, ap), dtype=np.float64)
    bc_bp = np.asarray(np.polymul(bc, bp), dtype=np.float64)
    margins = delayed_margins(bc_bp, ac_ap, delay)
    return MarginsOnlyLoop(ac_ap, bc_bp, _without_peaks_when_unstable(margins), delay, None)


def _sampled_loop_in_z(
    ap: Sequence[float], bp: Sequence[float], ac: Sequence[float], bc: Sequence[float], sample_time: float
) -> Callable[[np.ndarray], np.ndarray]:
    """L(e^{j w T}) evaluated in z, independently of the polynomials in w: the plant by solving
    (zI - Phi) x = Gamma, the controller at s = (2/T)(z - 1)/(z + 1)."""
    a, b, c, d = controllable_realization(bp, ap)
    phi, gamma = zoh(a, b, sample_time)

    def at(w: np.ndarray) -> np.ndarray:
        z = np.exp(1j * np.asarray(w, dtype=float) * sample_time)
        states = np.linalg.solve(
            z[:, None, None] * np.eye(a.shape[0]) - phi, np.broadcast_to(gamma, (z.size, *gamma.shape))
        )
        plant = (c @ states)[:, 0, 0] + d[0, 0]
        s = 2.0 / sample_time * (z - 1.0) / (z + 1.0)
        loop: np.ndarray = np.polyval(bc, s) / np.polyval(ac, s) * plant
        return loop

    return at


def analyze_sampled_loop(
    ap: Sequence[float], bp: Sequence[float], ac: Sequence[float], bc: Sequence[float], sample_time: float
) -> MarginsOnlyLoop:
    """Margins of the sampled loop (MarginsOnlyLoop), exact in w (margins.sampled_margins), each
    crossing and peak checked against L evaluated directly in z; InfeasibleDesign (exit 3) when they
    differ by more than 1e-6 relative. Bp/Ap and Bc/Ac must be proper (the caller refuses others)."""
    a, b, c, d = controllable_realization(bp, ap)
    plant_num, plant_den = zoh_in_w(a, b, c, float(d[0, 0]), sample_time)
    controller_num, controller_den = tustin_in_w(bc, ac, sample_time)
    num = np.asarray(np.polymul(controller_num, plant_num), dtype=np.float64)
    den = np.asarray(np.polymul(controller_den, plant_den), dtype=np.float64)
    margins = sampled_margins(num, den, sample_time)
    nyquist = math.pi / sample_time
    checked = np.array(
        [
            w
            for w in (margins.gain_margin_frequency_rad_s, margins.ms_frequency_rad_s, margins.mt_frequency_rad_s)
            + margins.gain_crossings_rad_s
            if w is not None and 0 < w < nyquist
        ]
    )
    if checked.size:
        in_w = np.polyval(num, 1j * np.tan(checked * sample_time / 2)) / np.polyval(
            den, 1j * np.tan(checked * sample_time / 2)
        )
        direct = _sampled_loop_in_z(ap, bp, ac, bc, sample_time)(checked)
        error = float(np.max(np.abs(in_w - direct) / np.maximum(np.abs(direct), 1.0)))
        if not error <= 1e-6:
            raise InfeasibleDesign(
                f"the margins of the loop sampled every {sample_time:g} leave floating point: the loop in w and in z "
                f"differ by {error:.2g} (relative); a sample time nearer the loop's time scale keeps them"
            )
    crossings = np.array([margins.gain_crossings_rad_s])
    dm, w_dm = delay_margin_rows(crossings, np.array([margins.phase_margins_deg]), np.array([margins.stable]))
    margins = replace(
        margins, delay_margin=float(dm[0]), delay_margin_frequency_rad_s=None if np.isnan(w_dm[0]) else float(w_dm[0])
    )
    return MarginsOnlyLoop(
        np.polymul(ac, ap), np.polymul(bc, bp), _without_peaks_when_unstable(margins), None, sample_time
    )
