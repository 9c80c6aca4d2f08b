"""The exact interval of a parameter k in which P(s, k) = P0(s) + k P1(s) is Hurwitz.

A root can leave the open left half-plane only by crossing the jw axis, or by
passing through infinity when the degree drops. So stability can change only
where
    - a0(k) = 0: a real root through s = 0;
    - P0(jw) + k P1(jw) = 0 for some w > 0: a pair through +-jw. With real k the
      real and imaginary parts both vanish, so eliminating k gives the polynomial
      Re P0(jw) Im P1(jw) - Re P1(jw) Im P0(jw) = 0 in w, and k = -P0(jw)/P1(jw);
    - an(k) = 0: the leading coefficient vanishes.
These finitely many k split the real line into intervals of constant root
count; one Routh test in rational arithmetic per interval decides each. The
roots are found in floats, so the edges are checked again exactly (points
spread over every interval, each edge just inside and outside), and a
disagreement is refused rather than reported.

Supported: a closed-loop polynomial affine in one parameter, as when the
parameter enters the plant's numerator and denominator coefficients linearly.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ...errors import InfeasibleDesign
from ..numerics.arrays import Coefficients, FloatArray
from ..poly.ratios import is_hurwitz_exact


@dataclass(frozen=True)
class Boundary:
    value: float  # the parameter k at which a root reaches the jw axis or infinity
    kind: str  # "s = 0", "s = +-jw" or "infinity"
    omega: float | None  # the crossing frequency for "s = +-jw", in the loop's unit


@dataclass(frozen=True)
class StabilityRange:
    """The open intervals (low, high) of k with a Hurwitz P, ±inf for unbounded ends."""

    intervals: tuple[tuple[float, float], ...]
    boundaries: tuple[Boundary, ...]

    def containing(self, value: float) -> tuple[float, float] | None:
        """The stable interval that contains `value`, or None."""
        return next(((lo, hi) for lo, hi in self.intervals if lo < value < hi), None)


def _on_axis(coefficients_ascending: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Re P(jw) and Im P(jw) as polynomials in w, ascending powers."""
    powers = np.arange(len(coefficients_ascending)) % 4  # j^i cycles 1, j, -1, -j
    real = coefficients_ascending * np.select([powers == 0, powers == 2], [1.0, -1.0], 0.0)
    imaginary = coefficients_ascending * np.select([powers == 1, powers == 3], [1.0, -1.0], 0.0)
    return real, imaginary


def _polish(p0: np.ndarray, p1: np.ndarray, omega: float, k: float) -> tuple[float, float]:
    """Newton on P0(jw) + k P1(jw) = 0 in the two real unknowns (w, k)."""
    d0, d1 = np.polyder(p0), np.polyder(p1)
    for _ in range(8):
        s = 1j * omega
        residual = np.polyval(p0, s) + k * np.polyval(p1, s)
        d_omega = 1j * (np.polyval(d0, s) + k * np.polyval(d1, s))
        d_k = np.polyval(p1, s)
        jacobian = np.array([[d_omega.real, d_k.real], [d_omega.imag, d_k.imag]])
        try:
            step = np.linalg.solve(jacobian, -np.array([residual.real, residual.imag]))
        except np.linalg.LinAlgError:
            break
        omega, k = omega + step[0], k + step[1]
        if abs(step[1]) <= 1e-15 * max(abs(k), 1e-300):
            break
    return omega, k


def _axis_crossings(p0: np.ndarray, p1: np.ndarray) -> list[Boundary]:
    r0, i0 = _on_axis(p0[::-1])
    r1, i1 = _on_axis(p1[::-1])
    eliminated: FloatArray = np.polynomial.polynomial.polysub(
        np.polynomial.polynomial.polymul(r0, i1), np.polynomial.polynomial.polymul(r1, i0)
    )
    eliminated = np.trim_zeros(eliminated, "b")
    if len(eliminated) < 2:
        return []
    found = []
    for root in np.polynomial.polynomial.polyroots(eliminated):
        if root.real <= 0 or abs(root.imag) > 1e-6 * abs(root):
            continue
        omega = root.real
        denominator = np.polyval(p1, 1j * omega)
        if abs(denominator) == 0:
            continue
        k = -(np.polyval(p0, 1j * omega) / denominator).real
        omega, k = _polish(p0, p1, omega, k)
        # keep only true crossings: both parts vanish relative to the terms' size
        terms = np.abs(p0) + abs(k) * np.abs(p1)
        size = np.polyval(terms, abs(omega))
        if math.isfinite(k) and abs(np.polyval(p0, 1j * omega) + k * np.polyval(p1, 1j * omega)) <= 1e-8 * size:
            found.append(Boundary(float(k), "s = +-jw", float(omega)))
    return found


def _linear_root(c0: float, c1: float) -> list[float]:
    return [float(-c0 / c1) + 0.0] if c1 != 0 else []  # + 0.0 turns -0.0 into 0.0


def interval_probe(lo: float, hi: float) -> float:
    """A point inside the open interval (lo, hi), whose ends may be infinite."""
    if math.isinf(lo) and math.isinf(hi):
        return 0.0
    if math.isinf(lo):
        return hi - max(1.0, abs(hi))
    if math.isinf(hi):
        return lo + max(1.0, abs(lo))
    return 0.5 * (lo + hi)


def _exact_at(p0: Sequence[Fraction], p1: Sequence[Fraction], k: float) -> bool:
    """Routh's test of P0 + k P1 in rationals: the float k as stored, no rounding anywhere."""
    exact_k = Fraction(k)
    return is_hurwitz_exact([a + exact_k * b for a, b in zip(p0, p1)])


def _checkpoints(lo: float, hi: float, scale: float) -> list[float]:
    """Points spread over the open interval (lo, hi): evenly, and by decades towards an end far away
    (up to 1e30 scale beyond the last edge where an end is infinite)."""
    if math.isinf(lo) and math.isinf(hi):
        decades = [scale * 10.0**j for j in range(-6, 31, 3)]
        return [0.0] + decades + [-d for d in decades]
    if math.isinf(lo) or math.isinf(hi):
        edge, outward = (hi, -1.0) if math.isinf(lo) else (lo, 1.0)
        return [edge + outward * max(scale, abs(edge)) * 10.0**j for j in range(-6, 31, 2)]
    points = [lo + (hi - lo) * t for t in (1 / 16, 1 / 4, 1 / 2, 3 / 4, 15 / 16)]
    if lo > 0 and hi > 100 * lo or hi < 0 and lo < 100 * hi:  # decades apart: also geometric points
        points += [
            math.copysign(math.exp(math.log(abs(lo)) + (math.log(abs(hi)) - math.log(abs(lo))) * t), lo)
            for t in (1 / 8, 1 / 4, 1 / 2, 3 / 4, 7 / 8)
        ]
    return [k for k in points if lo < k < hi]


def _confirm(
    p0: Sequence[Fraction], p1: Sequence[Fraction], intervals: list[tuple[float, float]], edges: list[float], name: str
) -> None:
    """InfeasibleDesign unless the exact test agrees with the float edges: every checkpoint of every
    interval between edges has the verdict of its interval, and each finite end of a stable interval
    changes the verdict within 1e-9 relative of its value."""
    scale = max([abs(e) for e in edges if math.isfinite(e) and e != 0] or [1.0])
    stable_spans = set(intervals)
    for lo, hi in zip(edges[:-1], edges[1:]):
        if not hi > lo:
            continue
        inside = any(a <= lo and hi <= b for a, b in stable_spans)
        for k in _checkpoints(lo, hi, scale):
            if _exact_at(p0, p1, k) is not inside:
                raise InfeasibleDesign(
                    f"the exact stability range of {name} is out of reach of floating point: the boundaries found "
                    f"in floats leave {name} = {k:.10g} {'stable' if inside else 'unstable'}, but Routh's test in "
                    f"rational arithmetic on the same numbers finds it {'unstable' if inside else 'stable'}; the "
                    f"boundaries found are {', '.join(f'{e:.10g}' for e in edges[1:-1]) or 'none'}"
                )
    for lo, hi in intervals:
        for edge, outward in ((lo, -1.0), (hi, 1.0)):
            if math.isinf(edge):
                continue
            step = 1e-9 * (abs(edge) if edge != 0 else scale)
            if not _exact_at(p0, p1, edge - outward * step) or _exact_at(p0, p1, edge + outward * step):
                raise InfeasibleDesign(
                    f"the exact stability range of {name} is out of reach of floating point: the boundary found in "
                    f"floats at {name} = {edge:.10g} is not confirmed to 1e-9 by Routh's test in rational arithmetic"
                )


def stability_range(
    p0: Coefficients,
    p1: Coefficients,
    exact: tuple[Sequence[Fraction], Sequence[Fraction]] | None = None,
    name: str = "k",
) -> StabilityRange:
    """Every interval of k in which P0 + k P1 (coefficients highest power first) is Hurwitz.

    The candidate boundaries are found in floats from p0 and p1; every verdict is Routh's test in
    rational arithmetic on `exact` (P0 and P1 as rationals, of the same length as p0 and p1;
    default: p0 and p1 as stored). Edges between two stable intervals are dropped (a rounding
    artefact, or a tangency). Each interval is then checked again, exactly, at points spread
    over it, and each edge just inside and just outside.

    Raises ValueError when P1 is zero (the parameter does not enter the loop), InfeasibleDesign
    when the exact checks disagree with the edges found in floats (precision has run out).
    """
    size = max(len(p0), len(p1))
    a = np.concatenate([np.zeros(size - len(p0)), np.asarray(p0, float)])
    b = np.concatenate([np.zeros(size - len(p1)), np.asarray(p1, float)])
    if not np.any(b):
        raise ValueError("the parameter does not enter the closed-loop polynomial")
    if exact is None:
        exact0, exact1 = [Fraction(float(x)) for x in a], [Fraction(float(x)) for x in b]
    else:
        exact0 = [Fraction(0)] * (size - len(exact[0])) + list(exact[0])
        exact1 = [Fraction(0)] * (size - len(exact[1])) + list(exact[1])
    boundaries = [Boundary(k, "s = 0", 0.0) for k in _linear_root(a[-1], b[-1])]
    boundaries += [Boundary(k, "infinity", None) for k in _linear_root(a[0], b[0])]
    boundaries += _axis_crossings(a, b)
    boundaries.sort(key=lambda bound: bound.value)
    edges = [-math.inf] + [bound.value for bound in boundaries] + [math.inf]

    intervals: list[tuple[float, float]] = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        if not hi > lo or not _exact_at(exact0, exact1, interval_probe(lo, hi)):
            continue
        if intervals and intervals[-1][1] == lo:
            intervals[-1] = (intervals[-1][0], hi)  # no change of stability at lo
        else:
            intervals.append((lo, hi))
    kept_edges = sorted(
        {edge for interval in intervals for edge in interval}
        | {e for e in edges if not any(lo < e < hi for lo, hi in intervals)}
    )
    _confirm(exact0, exact1, intervals, kept_edges, name)
    used = {edge for interval in intervals for edge in interval}
    return StabilityRange(tuple(intervals), tuple(b for b in boundaries if b.value in used))
