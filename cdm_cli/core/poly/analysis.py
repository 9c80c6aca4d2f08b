"""Everything CDM says about one characteristic polynomial (`cdm analyze`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import InfeasibleDesign
from ..numerics.arrays import Coefficients, FloatArray
from ..response import StepMetrics, step_metrics
from . import polybatch as pb
from .ratios import (
    Verdict,
    characteristic_ratios,
    is_hurwitz,
    lipatov_sokolov,
    pulsatances,
    stability_limits,
    time_constant,
)
from .roots import certified_roots, uncertain_note

_THEOREM_5_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Root:
    value: complex | None  # None where its error bound exceeds roots.ROOT_TOLERANCE
    damping: float | None  # -Re/|s|: 1 for a real negative root
    error_bound: float  # |true - value| <= error_bound (inf: none holds)


@dataclass(frozen=True)
class MagnitudeShape:
    """Shape of |G(jw)| for the all-pole G = a0/P.

    monotone is decided on Q(x) = |P(jw)|^2, x = w^2 (A.1-A.5): |G| decreases
    monotonically iff Q'(x) >= 0 for all x > 0, checked between the positive
    real roots of Q'. The sufficient conditions are reported beside it.
    """

    monotone: bool
    peak_frequency: float | None  # where |G| peaks when it is not monotone
    appendix_a: bool  # every A_2k of (A.6) positive
    corollary_6: bool  # every gamma_i > 2
    theorem_5: bool  # gamma_1 > 2 and gamma_k from Theorem 5 (ii)


@dataclass(frozen=True)
class PolynomialAnalysis:
    coefficients: tuple[float, ...]
    gamma: tuple[float, ...]
    tau: float
    gamma_star: tuple[float, ...]
    beta: tuple[float, ...]
    verdicts: dict[str, Verdict]
    stable: bool
    roots: tuple[Root, ...]
    roots_note: str | None  # why some roots are not listed
    step: StepMetrics | None  # of G = a0/P, when stable
    magnitude: MagnitudeShape


def theorem5_ratios(order: int, gamma1: float) -> list[float]:
    """Theorem 5 (ii) of paper 001: gamma_k = (sin(k pi/n) + sin(pi/n)) / (2 sin(k pi/n)) gamma_1, k = 2..n-1."""
    n = order
    return [gamma1] + [
        (math.sin(k * math.pi / n) + math.sin(math.pi / n)) / (2 * math.sin(k * math.pi / n)) * gamma1
        for k in range(2, n)
    ]


def magnitude_shape(coefficients_high_first: Coefficients) -> MagnitudeShape:
    a = np.asarray(coefficients_high_first, dtype=np.float64)[::-1][None, :]
    q = pb.even_at_jw(pb.polymul(a, pb.mirror(a)))  # A_0, A_2, ... of (A.5), ascending in x
    derivative = pb.polyder(q)
    roots = np.sort(pb.positive_real_roots(derivative, tolerance=1e-6)[0])
    roots = roots[~np.isnan(roots)]
    probes = np.concatenate(
        (
            [roots[0] / 2 if roots.size else 1.0],
            (roots[:-1] + roots[1:]) / 2,
            [roots[-1] * 2 if roots.size else 10.0],
            [1e-9],
        )
    )
    slope = pb.polyval(probes[None, :], derivative)[0]
    monotone = bool(np.all(slope >= 0))
    peak = None
    if not monotone:
        values = pb.polyval(roots[None, :], q)[0]
        peak = float(np.sqrt(roots[int(np.argmin(values))]))
    gammas = characteristic_ratios(coefficients_high_first)
    theorem5 = bool(
        gammas.size
        and gammas[0] > 2
        and np.allclose(gammas, theorem5_ratios(gammas.size + 1, float(gammas[0])), rtol=_THEOREM_5_TOLERANCE, atol=0)
    )
    return MagnitudeShape(
        monotone=monotone,
        peak_frequency=peak,
        appendix_a=bool(np.all(q[0, 1:] > 0)),
        corollary_6=bool(np.all(gammas > 2)),
        theorem_5=theorem5,
    )


def scaled_coefficients(given: FloatArray, minimum_degree: int = 2) -> FloatArray:
    """P divided by its largest coefficient (degree 2 or more, non-zero ends), or InfeasibleDesign
    where the smallest then underflows. Ratios, tau, roots, stability and the response of a0/P
    do not depend on the scale of P; the division keeps their products inside double precision."""
    if given.size < minimum_degree + 1:
        raise ValueError(f"a polynomial of degree {minimum_degree} or more is needed")
    if given[0] == 0 or given[-1] == 0:
        raise ValueError("the leading and the constant coefficient must be non-zero")
    a: FloatArray = given / np.max(np.abs(given))
    if np.any((np.abs(a) < np.finfo(float).tiny) & (given != 0)):
        raise InfeasibleDesign(
            f"the coefficients run from {np.max(np.abs(given)):.3g} to {np.min(np.abs(given[given != 0])):.3g} in magnitude, "
            "beyond double precision: "
            "scaled by the largest, the smallest underflows; rescale the time unit (Theorem 4)"
        )
    return a


FIRST_ORDER = "does not apply: P has degree 1, so it has no characteristic ratios"


def analyze(coefficients_high_first: Coefficients, first_order: bool = False) -> PolynomialAnalysis:
    """gamma, tau, gamma*, beta, Lipatov-Sokolov verdicts, exact stability, roots, step and |G| shape.

    Needs a polynomial of degree >= 2, or 1 with first_order=True (a closed loop a1 s + a0: tau =
    a1/a0, no ratios, and every verdict FIRST_ORDER). A zero coefficient (a loop that is not
    Hurwitz, e.g. an undamped one) is allowed: the ratios that divide by it are infinite or
    undefined (null in JSON), the verdicts do not apply, and stability is still the exact Routh test.
    """
    given = np.asarray(coefficients_high_first, dtype=np.float64)
    a = scaled_coefficients(given, 1 if first_order else 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        gammas = characteristic_ratios(a)
        limits, pulsatance, tau = stability_limits(gammas), pulsatances(a), time_constant(a)
    roots = certified_roots(a)
    stable = is_hurwitz(a)
    verdicts = (
        lipatov_sokolov(gammas, positive=bool(np.all(a > 0) or np.all(a < 0)))
        if a.size > 2
        else {name: Verdict(False, None, FIRST_ORDER) for name in ("theorem1", "theorem2", "theorem3", "theorem8")}
    )
    return PolynomialAnalysis(
        coefficients=tuple(float(c) for c in given),
        gamma=tuple(float(g) for g in gammas),
        tau=float(tau),
        gamma_star=tuple(float(g) for g in limits),
        beta=tuple(float(b) for b in pulsatance),
        verdicts=verdicts,
        stable=stable,
        roots=tuple(
            Root(
                r.value,
                None if r.value is None or r.value == 0 else float(-r.value.real / abs(r.value)) + 0.0,
                r.error_bound,
            )
            for r in roots
        ),
        roots_note=uncertain_note(roots),
        step=step_metrics([a[-1]], a) if stable else None,
        magnitude=magnitude_shape(a),
    )
