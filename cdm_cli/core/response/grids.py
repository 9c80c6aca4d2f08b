"""Step metrics read off rows of sampled responses, certified between the samples.

The samples only bracket each crossing and extremum; it is then located on the exact response
(`_refine_rows`), and a bound of |y''| (`_Chords`, `_pieces`) catches what the samples step over.
Used by the scalar engine (`scalar.family_step_metrics`, `scalar.family_peaks`) and the batched
one (`batched.step_metrics_rows`). Definitions of the metrics: see `scalar`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

# member(s, rows, order): d^order y and d^(order+1) y of the listed rows at the instants s.
Member = Callable[[np.ndarray, np.ndarray, int], tuple[np.ndarray, np.ndarray]]
# keep(low, high, rows): whether y staying within [low, high] on an interval of each row matters.
Keep = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
# f_and_slope(x, which): f and f' at x[k] for row which[k].
Bracketed = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


class CurvatureBound(Protocol):
    """A bound of |d^order y / dt^order| (order 2 or 3) on [t, later), per listed row."""

    def __call__(self, rows: np.ndarray, t: np.ndarray, order: int = 2, /) -> np.ndarray: ...


# The pieces of `_pieces` and the extrema of `_interval_extrema`: parallel arrays, one entry each.
Pieces = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
Extrema = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]

SETTLING_BAND = 0.02
# The response is simulated until a rigorous bound on the transient,
# sum_i |c_i| exp(Re(p_i) t), falls below this fraction of the final value.
_TAIL_TOLERANCE = 1e-7


def _refine_rows(
    f_and_slope: Bracketed,
    lo: np.ndarray,
    hi: np.ndarray,
    iterations: int = 60,
) -> np.ndarray:
    """Per row, the root of f in [lo, hi], where f changes sign.

    f_and_slope(x, which) gives f and f' at x[k] for row which[k] (indices into lo).
    Newton steps on the exact f and f', kept inside a bracket that shrinks
    every step; a step that would leave the bracket is replaced by bisection.
    A row is done when its step, or its bracket, is within 4 ulps of x, when f(x)
    is exactly zero, or when its steps, within 64 ulps of x, stop shrinking: there
    rounding makes f flicker around zero, and Newton steps of a few ulps would
    otherwise go on to the cap. Only rows not yet done are evaluated again, until
    all are (usually after 4-6 steps). A done row keeps its x.
    """
    lo, hi = np.array(lo, dtype=float), np.array(hi, dtype=float)
    if lo.size == 0:
        return lo
    tiny = 4 * np.finfo(float).eps
    active = np.arange(lo.size)
    f_lo, _ = f_and_slope(lo, active)
    x: np.ndarray = 0.5 * (lo + hi)
    previous = np.full(lo.size, np.inf)
    for _ in range(iterations):
        xa, a_lo, a_hi = x[active], lo[active], hi[active]
        f, slope = f_and_slope(xa, active)
        same = np.sign(f) == np.sign(f_lo[active])
        a_lo, a_hi = np.where(same, xa, a_lo), np.where(same, a_hi, xa)
        f_lo[active] = np.where(same, f, f_lo[active])
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = xa - f / slope
        following = np.where((newton >= a_lo) & (newton <= a_hi), newton, 0.5 * (a_lo + a_hi))
        scale = tiny * np.maximum(np.abs(xa), 1e-300)
        step = np.abs(following - xa)
        stalled = (step >= 0.5 * previous[active]) & (step <= 16.0 * scale)
        now = (step <= scale) | (a_hi - a_lo <= scale) | (f == 0) | stalled
        x[active] = np.where(f == 0, xa, following)
        lo[active], hi[active], previous[active] = a_lo, a_hi, step
        active = active[~now]
        if active.size == 0:
            break
    return x


def _interval_extrema(
    rows: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    member: Member,
) -> Extrema:
    """The extrema of y inside the intervals [lo, hi] of the listed rows where y' changes sign:
    (rows, lo, hi, instant, value) of each."""
    turning = np.sign(member(lo, rows, 1)[0]) != np.sign(member(hi, rows, 1)[0])
    rows, lo, hi = rows[turning], lo[turning], hi[turning]
    extremum = _refine_rows(lambda s, which: member(s, rows[which], 1), lo, hi)
    return rows, lo, hi, extremum, member(extremum, rows, 0)[0]


_SPLIT_LEVELS = 16  # halvings of a suspect interval at most: its chord slack falls by 4^16, 4e9


def _pieces(
    rows: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    member: Member,
    curvature_bound: CurvatureBound,
    keep: Keep,
) -> Pieces:
    """The pieces of the intervals [lo, hi] of the listed rows on which y may take a value that
    keep(low, high, rows) accepts (y within [low, high] there), each halved until y is certified
    monotone on it, so that its range is that of its end values, or _SPLIT_LEVELS times:
    (rows, a, b, y(a), y(b), monotone), one entry per piece.

    y is monotone on [a, b] when y' has one sign s at both ends and s (y'(a) + y'(b)) > (b - a)
    max|y''|: y' moves by at most max|y''| per unit time from either end, so on [a, b] s y' is at
    least (s y'(a) + s y'(b) - (b - a) max|y''|) / 2 > 0. Elsewhere y stays within (b - a)^2/8
    max|y''| of its chord. So a crossing, an extremum or a band exit is never lost between two
    samples: it is in a piece that is kept. A piece where y' changes sign is not split further
    when, by the same argument one derivative up (curvature_bound(rows, t, 3) bounds the third derivative), y'
    is monotone there: it holds a single extremum, which _interval_extrema then finds.
    """
    y_lo, s_lo = member(lo, rows, 0)
    y_hi, s_hi = member(hi, rows, 0)
    found = []
    for level in range(_SPLIT_LEVELS + 1):
        if rows.size == 0:
            break
        h = hi - lo
        bound = curvature_bound(rows, lo[:, None])[:, 0]
        sign = np.sign(s_lo)
        monotone = (np.sign(s_hi) == sign) & (sign * (s_lo + s_hi) > h * bound)
        slack = np.where(monotone, 0.0, h * h / 8.0 * bound)
        alive = keep(np.minimum(y_lo, y_hi) - slack, np.maximum(y_lo, y_hi) + slack, rows)
        single = np.zeros(rows.size, dtype=bool)
        turning = np.nonzero(alive & (sign * np.sign(s_hi) < 0))[0]  # y' changes sign: one extremum?
        if turning.size:
            r, a_, b_ = rows[turning], lo[turning], hi[turning]
            bent_lo, bent_hi = member(a_, r, 1)[1], member(b_, r, 1)[1]
            bend = np.sign(bent_lo)
            third = curvature_bound(r, a_[:, None], 3)[:, 0]
            single[turning] = (np.sign(bent_hi) == bend) & (bend * (bent_lo + bent_hi) > (b_ - a_) * third)
        final = alive & (monotone | single | (level == _SPLIT_LEVELS))
        found.append(tuple(x[final] for x in (rows, lo, hi, y_lo, y_hi, monotone)))
        split = alive & ~final
        rows, lo, hi, y_lo, y_hi, s_lo, s_hi = (x[split] for x in (rows, lo, hi, y_lo, y_hi, s_lo, s_hi))
        middle = 0.5 * (lo + hi)
        y_middle, s_middle = member(middle, rows, 0)
        rows, lo, hi = np.concatenate((rows, rows)), np.concatenate((lo, middle)), np.concatenate((middle, hi))
        y_lo, y_hi = np.concatenate((y_lo, y_middle)), np.concatenate((y_middle, y_hi))
        s_lo, s_hi = np.concatenate((s_lo, s_middle)), np.concatenate((s_middle, s_hi))
    if not found:
        empty = np.zeros(0)
        return rows[:0], empty, empty, empty, empty, np.zeros(0, dtype=bool)
    rows, lo, hi, y_lo, y_hi, monotone = (np.concatenate(parts) for parts in zip(*found))
    return rows, lo, hi, y_lo, y_hi, monotone


class _Chords:
    """Where y may reach a value between two samples that neither sample shows.

    On a sample interval of width h, y departs from its chord by at most h^2/8 max|y''|.
    The grid is cut into a few segments; per segment the range of its samples, widened by
    that slack with a bound of |y''| from the segment's start on (the bound only decreases
    with t), says whether any of its intervals can be suspect. Only the intervals of suspect
    segments are looked at one by one, with the bound from their own start.
    """

    def __init__(
        self,
        t: np.ndarray,
        y: np.ndarray,
        curvature_bound: CurvatureBound,
        segments: int = 32,
    ) -> None:
        self.t, self.y, self.curvature_bound = t, y, curvature_bound
        gaps = y.shape[1] - 1
        self.step = max(1, -(-gaps // segments))
        self.starts = np.arange(0, gaps, self.step)
        ends = np.minimum(self.starts + self.step, gaps)
        shared = t.strides[0] == 0  # one grid for every row (family_step_metrics)
        h = np.diff(t[:1] if shared else t, axis=1)
        widest = np.maximum.reduceat(h, self.starts, axis=1)
        self.slack = widest**2 / 8.0 * curvature_bound(np.arange(y.shape[0]), t[:, self.starts])
        samples = y[:, :gaps]
        self.high = np.maximum(np.maximum.reduceat(samples, self.starts, axis=1), y[:, ends])
        self.low = np.minimum(np.minimum.reduceat(samples, self.starts, axis=1), y[:, ends])

    def suspects(self, first: np.ndarray, stop: np.ndarray, reaches: Keep) -> tuple[np.ndarray, np.ndarray]:
        """(rows, k) of the intervals first[r] <= k < stop[r] on which y may take a value that
        reaches(low, high, rows) accepts, y staying within [low, high] there."""
        starts = self.starts[None, :]
        overlap = (starts + self.step > first[:, None]) & (starts < stop[:, None])
        rows, segment = np.nonzero(
            overlap & reaches(self.low - self.slack, self.high + self.slack, np.arange(self.y.shape[0])[:, None])
        )
        k = self.starts[segment][:, None] + np.arange(self.step)[None, :]
        slack = np.broadcast_to(self.slack[rows, segment][:, None], k.shape)
        rows = np.broadcast_to(rows[:, None], k.shape)
        keep = (k >= first[rows]) & (k < stop[rows]) & (k < self.y.shape[1] - 1)
        rows, k, slack = rows[keep], k[keep], slack[keep]
        t, y = self.t, self.y
        low, high = np.minimum(y[rows, k], y[rows, k + 1]), np.maximum(y[rows, k], y[rows, k + 1])
        for sharper in (False, True):  # the segment's slack first, then the interval's own
            if sharper and rows.size:
                h = t[rows, k + 1] - t[rows, k]
                slack = h**2 / 8.0 * self.curvature_bound(rows, t[rows, k][:, None])[:, 0]
            inside = reaches(low - slack, high + slack, rows)
            rows, k, low, high, slack = rows[inside], k[inside], low[inside], high[inside], slack[inside]
        return rows, k


def _grid_metrics(
    t: np.ndarray,
    y: np.ndarray,
    last: np.ndarray,
    member: Member,
    resolution: np.ndarray,
    curvature_bound: CurvatureBound | None = None,
) -> tuple[np.ndarray, ...]:
    """Rise time, settling time, overshoot, peak and peak time of rows of responses
    relative to their final value, sampled as y[r, k] at t[r, k] (samples 0..last[r]
    of row r; later samples, if any, repeat sample last[r]).

    member(s, rows, order) gives d^order y and d^(order+1) y of the listed rows at the
    instants s, one per row, on the exact response: the grid only brackets the
    crossings, which are then refined there. Only rows with a bracket are refined.

    With curvature_bound(rows, t, order=2), a bound of the order-th derivative of y (2 or 3) on
    [t, later) per listed row, nothing between two samples is missed (`_Chords`, `_pieces`):
    the first crossing of 10 % and 90 %, the highest peak and the last exit from the settling
    band are found in the intervals that bracket them on the grid, or in intervals that the
    chord bound (y departs from its chord by at most h^2/8 max|y''|) cannot clear, each
    resolved into pieces on which y is monotone or has a single extremum.
    """
    chords = _Chords(t, y, curvature_bound) if curvature_bound is not None and y.shape[1] > 1 else None
    rise = _first_crossing(0.9, t, y, last, member, chords) - _first_crossing(0.1, t, y, last, member, chords)
    settling = _settling_times(t, y, last, member, chords)
    highest, when = _peaks(t, y, last, member, resolution, chords)
    # Beyond the horizon the transient is below _TAIL_TOLERANCE, so an excess smaller
    # than that, or than the response's own accuracy, is below the resolution and counts as none.
    excess = np.where(highest - 1.0 > resolution, highest - 1.0, 0.0)
    return rise, settling, excess * 100.0, highest, np.where(excess > 0, when, np.nan)


def _refine_listed(f: Bracketed, rows: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The roots of f(s, rows) in [lo, hi] of the listed rows (lo, hi indexed by row)."""
    return _refine_rows(lambda s, which: f(s, rows[which]), lo[rows], hi[rows])


def _first_crossing(
    level: float,
    t: np.ndarray,
    y: np.ndarray,
    last: np.ndarray,
    member: Member,
    chords: _Chords | None,
) -> np.ndarray:
    """Per row, the first instant the response reaches `level` (NaN if it never does; see _grid_metrics)."""
    count = y.shape[0]
    at = np.arange(count)
    index = np.argmax(y >= level, axis=1)
    reached = y[at, index] >= level
    out = np.where(reached, t[at, 0], np.nan)
    inside = np.nonzero(reached & (index > 0))[0]

    def f(s: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        value, slope = member(s, rows, 0)
        return value - level, slope

    if chords is None:
        out[inside] = _refine_listed(f, inside, t[at, np.maximum(index - 1, 0)], t[at, index])
        return out
    # The first crossing lies in the interval that brackets the first sample at or above the
    # level, or in an earlier one that the chord bound cannot clear: resolve them all into pieces.
    before = np.where(reached, index - 1, last)
    rows, k = chords.suspects(np.zeros(count, dtype=int), before, lambda low, high, rows: high >= level)
    rows, k = np.concatenate((rows, inside)), np.concatenate((k, index[inside] - 1))
    rows, a, b, y_a, y_b, monotone = _pieces(
        rows, t[rows, k], t[rows, k + 1], member, chords.curvature_bound, lambda low, high, rows: high >= level
    )
    first = np.full(count, np.inf)
    starts = y_a >= level
    np.minimum.at(first, rows[starts], a[starts])
    # A piece below the level at its start reaches it before its end, or (not monotone) up to its extremum.
    hidden = ~starts & (y_b < level) & ~monotone
    e_rows, e_lo, _, extremum, value = _interval_extrema(rows[hidden], a[hidden], b[hidden], member)
    over = value >= level
    ends = ~starts & (y_b >= level)
    lo = np.concatenate((a[ends], e_lo[over]))
    hi = np.concatenate((b[ends], extremum[over]))
    which = np.concatenate((rows[ends], e_rows[over]))
    np.minimum.at(first, which, _refine_rows(lambda s, w: f(s, which[w]), lo, hi))
    out = np.where(np.isfinite(first), first, out)
    return out


def _settling_times(
    t: np.ndarray,
    y: np.ndarray,
    last: np.ndarray,
    member: Member,
    chords: _Chords | None,
) -> np.ndarray:
    """Per row, the last exit from the settling band (0 for a row that never leaves it; see _grid_metrics)."""
    count = y.shape[0]
    at = np.arange(count)
    outside = np.abs(y - 1.0) > SETTLING_BAND
    edge_index = y.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1)
    leaves = outside.any(axis=1)
    settling = np.zeros(count)
    # A row still outside the band at its last sample has nothing to bracket (lo = hi).
    edge_index = np.minimum(edge_index, last)

    def band_edge(s: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        value, slope = member(s, rows, 0)
        side = np.sign(value - 1.0)
        return side * (value - 1.0) - SETTLING_BAND, side * slope

    lo_edge, hi_edge = t[at, edge_index], t[at, np.minimum(edge_index + 1, last)]
    ends = np.nonzero(leaves)[0]
    if chords is None:
        settling[ends] = _refine_listed(band_edge, ends, lo_edge, hi_edge)
    else:
        settling = _last_exits(chords, t, last, edge_index, ends, member, band_edge)
    return settling


def _peaks(
    t: np.ndarray,
    y: np.ndarray,
    last: np.ndarray,
    member: Member,
    resolution: np.ndarray,
    chords: _Chords | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per row, (the highest value, its instant): the highest sample refined to its extremum and,
    with the chord bound, any higher peak stepped over between samples (see _grid_metrics)."""
    count = y.shape[0]
    at = np.arange(count)
    top = np.argmax(y, axis=1)
    top = np.minimum(top, last)
    lo, hi = t[at, np.maximum(top - 1, 0)], t[at, np.minimum(top + 1, last)]
    inner = np.nonzero((top > 0) & (top < last))[0]
    bracketed = np.zeros(count, dtype=bool)
    if inner.size:
        slope_lo, slope_hi = member(lo[inner], inner, 1)[0], member(hi[inner], inner, 1)[0]
        bracketed[inner] = np.sign(slope_lo) != np.sign(slope_hi)
    when = t[at, top].copy()
    peaked = np.nonzero(bracketed)[0]
    when[peaked] = _refine_listed(lambda s, rows: member(s, rows, 1), peaked, lo, hi)
    highest = y[at, top].copy()
    if peaked.size:
        highest[peaked] = np.maximum(member(when[peaked], peaked, 0)[0], highest[peaked])
    if chords is None:
        return highest, when
    # A higher peak stepped over, between samples below the one found, or a second extremum
    # beside it. Below the resolution above the final value it would change no overshoot,
    # and the peak by less.
    threshold = np.maximum(highest, 1.0 + resolution)
    rows, k = chords.suspects(np.zeros(count, dtype=int), last, lambda low, high, rows: high >= threshold[rows])
    around = np.nonzero(top < last)[0]
    rows, k = np.concatenate((rows, around)), np.concatenate((k, top[around]))
    around = np.nonzero(top > 0)[0]
    rows, k = np.concatenate((rows, around)), np.concatenate((k, top[around] - 1))
    rows, a, b, _, _, monotone = _pieces(
        rows,
        t[rows, k],
        t[rows, k + 1],
        member,
        chords.curvature_bound,
        lambda low, high, rows: high >= threshold[rows],
    )
    # A peak is an extremum, inside a piece that is not monotone (a split point where y' = 0
    # makes the pieces beside it not monotone); the ends of the pieces are no candidates, or
    # rounding at a flat top would move the peak time.
    e_rows, _, _, extremum, value = _interval_extrema(rows[~monotone], a[~monotone], b[~monotone], member)
    for r, instant, v in zip(e_rows, extremum, value):
        if v > threshold[r] and v > highest[r]:
            highest[r], when[r] = v, instant
    return highest, when


def _last_exits(
    chords: _Chords,
    t: np.ndarray,
    last: np.ndarray,
    edge_index: np.ndarray,
    ends: np.ndarray,
    member: Member,
    band_edge: Bracketed,
) -> np.ndarray:
    """Per row, the last exit from the settling band (see _grid_metrics): in the interval after the
    last sample outside the band, or in a later one that the chord bound cannot clear, resolved into
    pieces; 0 for a row that never leaves, and its last instant for one still outside there."""
    count = edge_index.size
    settling = np.zeros(count)
    outside_at_end = ends[edge_index[ends] >= last[ends]]
    settling[outside_at_end] = t[outside_at_end, last[outside_at_end]]
    brackets = ends[edge_index[ends] < last[ends]]

    def leaves(low: np.ndarray, high: np.ndarray, rows: np.ndarray) -> np.ndarray:
        return (high >= 1.0 + SETTLING_BAND) | (low <= 1.0 - SETTLING_BAND)

    # After the last sample outside the band; from the start where no sample is outside (a
    # biproper response may start inside the band and leave it between two samples).
    after = np.zeros(count, dtype=int)
    after[ends] = edge_index[ends] + 1
    rows, k = chords.suspects(after, last, leaves)
    rows, k = np.concatenate((rows, brackets)), np.concatenate((k, edge_index[brackets]))
    rows, a, b, y_a, y_b, monotone = _pieces(rows, t[rows, k], t[rows, k + 1], member, chords.curvature_bound, leaves)
    outside_a, outside_b = np.abs(y_a - 1.0) > SETTLING_BAND, np.abs(y_b - 1.0) > SETTLING_BAND
    np.maximum.at(settling, rows[outside_b], b[outside_b])  # outside at its end: the exit is later
    # Outside at its start and inside at its end: the exit is between; a piece that is not monotone
    # and inside at both ends may leave at its extremum, and the exit is after it.
    hidden = ~outside_a & ~outside_b & ~monotone
    e_rows, _, e_hi, extremum, value = _interval_extrema(rows[hidden], a[hidden], b[hidden], member)
    out = np.abs(value - 1.0) > SETTLING_BAND
    between = outside_a & ~outside_b
    lo = np.concatenate((a[between], extremum[out]))
    hi = np.concatenate((b[between], e_hi[out]))
    which = np.concatenate((rows[between], e_rows[out]))
    np.maximum.at(settling, which, _refine_rows(lambda s, w: band_edge(s, which[w]), lo, hi))
    return settling
