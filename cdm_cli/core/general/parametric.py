"""A fixed controller on a plant whose coefficients depend on one parameter k (`cdm vary` on loop specs).

The plant is given as a function k -> (A_p, [B_pk]) (the spec evaluates its
expressions), and the controller (A_c, [B_ck]) is held. Each value of k gives
P(k) = A_c A_p(k) + sum_j B_cj B_pj(k), analysed as in core/general/multi_output.py.

The exact stability interval needs P affine in k, P(k) = P0 + k P1, as when k
enters the plant's coefficients linearly (cdmtb's ACC benchmark with
A_p = m1 m2 s^4 + k (m1 + m2) s^2, B_p = k: the same plant as the sample's
A_p = m1 m2/k s^4 + (m1 + m2) s^2, B_p = 1, multiplied through by k). P0 and
P1 come from two values of k and the affinity is checked at two more, relative
to the size of the terms; anything else is refused rather than approximated
by a grid. The interval itself is core/general/stability_range.py: boundaries from the
roots of the jw-axis conditions, one exact Routh test per interval.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import NamedTuple, TypeVar

import numpy as np

from ...errors import CdmError, InfeasibleDesign
from ..numerics.arrays import Coefficients
from ..numerics.margins import Margins, loop_margins_rows, margins_of_row
from ..poly.analysis import scaled_coefficients
from ..poly.polybatch import stack_high_first
from ..poly.ratios import is_hurwitz
from ..response import step_metrics_rows
from .loop import MarginsOnlyLoop
from .multi_output import Excursion, excursion, loop_parts
from .stability_range import StabilityRange, stability_range

Problem = tuple[Coefficients, Sequence[Coefficients], Coefficients, Sequence[Coefficients]]  # (ap, [bp], ac, [bc])
_AFFINE = 1e-10  # relative to the size of the terms of P


@dataclass(frozen=True)
class LoopVariation:
    parameter: str
    value: float
    change: float  # relative to the nominal value
    outputs: tuple[str, ...]
    stable: bool
    margins: Margins | None
    reference: dict[str, Excursion] | None  # every output, for a unit reference step on the first
    control_effort: Excursion | None  # u for that step
    closed_loop: tuple[float, ...]


def closed_loop(problem: Problem) -> np.ndarray:
    """P = A_c A_p + sum_k B_ck B_pk, highest power first, not trimmed: summed as loop_parts sums
    it, so that a reported P is the P analysed."""
    ac_ap, feedback, _ = loop_parts(*problem)
    padded: np.ndarray = np.pad(ac_ap, (feedback.size - ac_ap.size, 0)) + feedback
    return padded


VARY_CHUNK = 16  # values analysed per batch: progress after each, batched work within
Changes = Sequence[float] | np.ndarray  # relative changes of the parameter
OneLoop = TypeVar("OneLoop")  # what problem_at gives and analyze takes (vary_margins_only)


def vary_loop(
    problem_at: Callable[[float], Problem],
    parameter: str,
    nominal: float,
    changes: Changes,
    outputs: Sequence[str],
    progress: Callable[[int, int], None] | None = None,
) -> list[LoopVariation]:
    """One LoopVariation per relative change of the parameter, the controller held; progress(done,
    total) after each batch of VARY_CHUNK values.

    Each row has what analyze_outputs gives one loop (exact stability, the margins at the plant
    input, the reference excursion of every output and of u), without what no row reports (the
    roots, the ratios, the response of a0/P); the margins and the step metrics of a batch of values
    are computed in one call each.
    """
    rows: list[LoopVariation] = []
    for start in range(0, len(changes), VARY_CHUNK):
        rows += _vary_batch(problem_at, parameter, nominal, changes[start : start + VARY_CHUNK], outputs)
        if progress is not None:
            progress(len(rows), len(changes))
    return rows


def vary_margins_only(
    problem_at: Callable[[float], OneLoop],
    parameter: str,
    nominal: float,
    changes: Changes,
    outputs: Sequence[str],
    analyze: Callable[[OneLoop], MarginsOnlyLoop],
    progress: Callable[[int, int], None] | None = None,
) -> list[LoopVariation]:
    """`vary_loop` for a loop with a delay or a sample time (core.general.loop.MarginsOnlyLoop):
    each row has the stability and the margins `analyze` gives one loop, and no step responses or
    closed-loop polynomial, which such a loop does not have (empty closed_loop)."""
    rows: list[LoopVariation] = []
    for k, change in enumerate(changes):
        value = nominal * (1.0 + change)
        margins = analyze(problem_at(value)).margins
        rows.append(LoopVariation(parameter, value, change, tuple(outputs), margins.stable, margins, None, None, ()))
        if progress is not None and ((k + 1) % VARY_CHUNK == 0 or k + 1 == len(changes)):
            progress(k + 1, len(changes))
    return rows


class _Loop(NamedTuple):
    """One value's loop, when no coefficient of P is zero."""

    ap: np.ndarray
    bps: Sequence[Coefficients]
    ac_ap: np.ndarray
    feedback: np.ndarray
    closed: np.ndarray  # P, leading zeros trimmed
    stable: bool


def _vary_batch(
    problem_at: Callable[[float], Problem],
    parameter: str,
    nominal: float,
    changes: Changes,
    outputs: Sequence[str],
) -> list[LoopVariation]:
    values = [nominal * (1.0 + change) for change in changes]
    present: dict[int, _Loop] = {}  # by index of the value; absent where a coefficient of P is zero
    reported = []  # P, leading zeros trimmed, as each row gives it
    for k, value in enumerate(values):
        ap, bps, ac, bcs = problem_at(value)
        ac_ap, feedback, closed = loop_parts(ap, bps, ac, bcs)
        reported.append(tuple(map(float, closed)))
        if closed.size < 2 or np.any(closed == 0):  # a zero coefficient: not Hurwitz, no ratios
            continue
        present[k] = _Loop(
            np.asarray(ap, float), bps, ac_ap, feedback, closed, is_hurwitz(scaled_coefficients(closed, 1))
        )
    margins = {}
    if present:
        width = max(part.feedback.size for part in present.values())
        found = loop_margins_rows(
            stack_high_first([part.feedback for part in present.values()], width),
            stack_high_first([part.ac_ap for part in present.values()], width),
            with_poles=False,
        )
        margins = {k: margins_of_row(found, i) for i, k in enumerate(present)}
    # The reference responses of every output and of u, for the stable values: B_a B_pk / P and B_a A_p / P.
    jobs: dict[tuple[int, str | None], tuple[np.ndarray, np.ndarray]] = {}  # (value, output or None for u)
    for k, part in present.items():
        bp0 = float(np.asarray(part.bps[0], float)[-1])
        if part.stable and bp0 != 0:
            prefilter = float(part.closed[-1] / bp0)
            for name, bp in zip(outputs, part.bps):
                jobs[(k, name)] = (prefilter * np.asarray(bp, float), part.closed)
            jobs[(k, None)] = (prefilter * part.ap, part.closed)
    with_final = [job for job, (num, _) in jobs.items() if num[-1] != 0]  # step metrics need y(inf) != 0
    metrics = dict(
        zip(with_final, step_metrics_rows([jobs[j][0] for j in with_final], [jobs[j][1] for j in with_final]))
    )
    rows_out = []
    for k, (value, change) in enumerate(zip(values, changes)):
        if k not in present:
            rows_out.append(
                LoopVariation(parameter, value, float(change), tuple(outputs), False, None, None, None, reported[k])
            )
        else:
            answered = (k, None) in jobs
            reference = (
                {name: excursion(*jobs[(k, name)], metrics=metrics.get((k, name))) for name in outputs}
                if answered
                else None
            )
            effort = excursion(*jobs[(k, None)], metrics=metrics.get((k, None))) if answered else None
            rows_out.append(
                LoopVariation(
                    parameter,
                    value,
                    float(change),
                    tuple(outputs),
                    present[k].stable,
                    margins[k],
                    reference,
                    effort,
                    reported[k],
                )
            )
    return rows_out


@dataclass(frozen=True)
class ParameterRange:
    parameter: str
    nominal: float
    p0: tuple[float, ...]  # P(k) = P0 + k P1, highest power first
    p1: tuple[float, ...]
    result: StabilityRange
    nominal_interval: tuple[float, float] | None  # the stable interval containing the nominal value


def _exact_polymul(a: Coefficients, b: Coefficients) -> list[Fraction]:
    product = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            product[i + j] += Fraction(float(x)) * Fraction(float(y))
    return product


def exact_closed_loop(problem: Problem) -> list[Fraction]:
    """P = A_c A_p + sum_k B_ck B_pk in rational arithmetic on the given doubles, highest power first."""
    ap, bps, ac, bcs = problem
    products = [_exact_polymul(ac, ap)] + [_exact_polymul(bc, bp) for bc, bp in zip(bcs, bps)]
    width = max(len(p) for p in products)
    total = [Fraction(0)] * width
    for product in products:
        for i, c in enumerate(product):
            total[width - len(product) + i] += c
    return total


def affine_parts(
    problem_at: Callable[[float], Problem], nominal: float
) -> tuple[np.ndarray, np.ndarray, list[Fraction], list[Fraction]]:
    """P0, P1 with P(k) = P0 + k P1, from k = nominal and 2 nominal, checked at 0.5 and 1.37 nominal;
    as floats and as the rationals they are computed in (the plant's and controller's doubles
    multiplied and differenced exactly, so that P1's zero coefficients stay zero).

    InfeasibleDesign when P is not affine in k (the parameter enters a product or a quotient of
    itself, or the controller depends on it)."""
    scale = abs(nominal) if nominal != 0 else 1.0
    points = [nominal, nominal + scale, nominal - 0.5 * scale, nominal + 0.37 * scale]
    try:
        exact_values = [exact_closed_loop(problem_at(k)) for k in points]
    except CdmError as error:  # e.g. 1/(k - 2) at k = 2: not affine either
        raise InfeasibleDesign(
            f"the closed-loop polynomial is not affine in the parameter ({error}); "
            "--stability-range supports a parameter that enters the plant's coefficients "
            "linearly"
        ) from None
    width = max(len(v) for v in exact_values)
    exact_values = [[Fraction(0)] * (width - len(v)) + v for v in exact_values]
    step = Fraction(points[1]) - Fraction(points[0])
    exact1 = [(x1 - x0) / step for x0, x1 in zip(exact_values[0], exact_values[1])]
    exact0 = [x0 - Fraction(points[0]) * d for x0, d in zip(exact_values[0], exact1)]
    p0, p1 = np.array([float(x) for x in exact0]), np.array([float(x) for x in exact1])
    for k, exact_v in zip(points[2:], exact_values[2:]):
        v = np.array([float(x) for x in exact_v])
        size = np.abs(p0) + abs(k) * np.abs(p1) + np.abs(v)
        off = np.abs(np.array([float(a + Fraction(k) * b - x) for a, b, x in zip(exact0, exact1, exact_v)]))
        if np.any(off > _AFFINE * np.where(size > 0, size, 1.0)):
            raise InfeasibleDesign(
                "the closed-loop polynomial is not affine in the parameter (checked at four values), so its exact "
                "stability interval is not computed: --stability-range supports a parameter that enters the plant's "
                "coefficients linearly (for example B_p = k, A_p = m1 m2 s^4 + k (m1 + m2) s^2); the rows of "
                "cdm vary still show stability value by value"
            )
    if not any(exact1):
        raise InfeasibleDesign("the parameter does not enter the closed-loop polynomial")
    return p0, p1, exact0, exact1


def parameter_range(problem_at: Callable[[float], Problem], parameter: str, nominal: float) -> ParameterRange:
    """The exact intervals of the parameter with a Hurwitz P, and the one containing the nominal value.

    P0 and P1 are computed in rationals from the spec's doubles, and every verdict is Routh's test in
    rational arithmetic on them: far from the nominal value (|k| ~ 1e15 for the ACC benchmark) the
    float roots of the jw-axis conditions produce edges that no exact test confirms, and these are
    dropped; where the exact checks find a change of stability the float edges miss, the range is
    refused (InfeasibleDesign) rather than reported.
    """
    p0, p1, exact0, exact1 = affine_parts(problem_at, nominal)
    result = stability_range(p0, p1, exact=(exact0, exact1), name=parameter)
    return ParameterRange(
        parameter, nominal, tuple(map(float, p0)), tuple(map(float, p1)), result, result.containing(nominal)
    )


def variation_curves(
    problem_at: Callable[[float], Problem], row: LoopVariation, end: float, points: int = 600
) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """(t, {output: y}, u) of one stable variation's reference step, for pictures."""
    from ..response import step_samples

    ap, bps, ac, bcs = problem_at(row.value)
    closed = np.trim_zeros(closed_loop((ap, bps, ac, bcs)), "f")
    prefilter = closed[-1] / float(np.asarray(bps[0], float)[-1])
    curves = {
        name: step_samples(prefilter * np.asarray(bp, float), closed, end, points) for name, bp in zip(row.outputs, bps)
    }
    t = next(iter(curves.values()))[0]
    return (
        t,
        {name: y for name, (_, y) in curves.items()},
        step_samples(prefilter * np.asarray(ap, float), closed, end, points)[1],
    )
