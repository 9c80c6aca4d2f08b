"""The controller on many drives as built at once: margins with the exact delay, step and
load-step figures, row by row with the work on arrays (cdm vary over thousands of plants).

Every figure has the definition of the one-plant functions of core.drive.as_built_loop and
core.drive.as_built_response, evaluated on stacks of loops; a row whose loop falls outside
what the stacked method resolves is computed by those functions themselves.

Margins (`delayed_margins_rows`): the method of core.numerics.delayed.delayed_margins
on one frequency grid shared by the rows of a group (the loops of one degree,
in the normalized units of core.drive.as_built_response.normalize):
  * gain crossings: the rational part's, from core.numerics.margins.gain_crossings_rows;
    the phase there is the angle of L(jw) with the delay;
  * the grid runs from 1e-3 of the smallest mark (pole, zero, 1/T_m, crossing)
    of any row to beyond ten times the largest, until |L| < 0.01 on every row,
    200 points per decade, refined until the phase of L and of Q moves less than
    0.1 rad between neighbours on every row; each frequency is evaluated once;
  * the phase of L on the grid is that of the factor angles, taken from arg N_r(jw) and
    arg D_r(jw) and checked against the factor angles summed at every 16th frequency
    (`_checked_phase`);
  * stability by the argument principle, phase crossings bracketed on the grid
    and bisected on the factor angles, Ms and Mt from the grid peak polished by zooms,
    the delay margin from the crossings (core.numerics.margins.delay_margin_rows), as there.
A row with a jw-axis pole or zero of L_r other than s = 0 (an undamped shaft), a phase that
fails its check, or a grid that would grow past core.numerics.delayed's bound goes through
delayed_margins itself.

Responses (`linear_figures`): the fixed-step simulation of core.drive.simulate
(matrix exponential of each row's rational part, the delay a whole number of
steps, first-order hold of the delayed measurement; exact samples without a
delay) for the loop without a torque limit, run for all rows together, 128 steps
per matrix product (`_run`). The unit reference step and the load-torque step are
two input columns of one run (the loop is linear); without a delay only the load
step is run, the reference step being exact (core.response). Each row keeps its own
step (core.drive.simulate.default_step) and its own horizon
(core.drive.as_built_response.response_horizon, from the modal expansion of the
delay-free loop); the figures of all rows are read off the samples at once by the row
forms of core.drive.as_built_response's sampled metrics. A row whose responses have not
settled by then (core.drive.as_built_response's test) is simulated again by the one-plant
functions, which lengthen the horizon.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..numerics.delayed import GAIN_FLOOR as _GAIN_FLOOR
from ..numerics.delayed import MAX_GRID as _MAX_GRID
from ..numerics.delayed import PER_DECADE as _PER_DECADE
from ..numerics.delayed import PHASE_STEP as _PHASE_STEP
from ..numerics.delayed import bisect as _bisect
from ..numerics.margins import Margins, delay_margin_rows, gain_crossings_rows, loop_margins_rows, margins_of_row
from ..numerics.zoom import _POINTS
from ..poly import polybatch as pb
from ..poly.polybatch import stack_high_first
from ..response import StepMetrics, step_metrics_rows
from ..response.batched import _ModalRows
from .as_built import DrivePlant
from .as_built_loop import ClosedLoop, SpeedController, closed_loops_rows, delayed_margins
from .as_built_response import (
    ActualAssessment,
    DisturbanceMetrics,
    _held,
    _parabola_peak,
    disturbance_responses,
    load_step_torque_peak,
    magnitude_metrics_rows,
    normalize,
    reference_responses,
    response_horizon,
    sampled_step_metrics_rows,
    settled_rows,
)
from .assessment import physical_margins
from .simulate import _discretize, _model, default_step, delay_steps

_MAX_ROW_STEPS = 400_000  # longer traces are left to the one-plant simulation
_TRACE_BUDGET = 160_000  # rows x samples held at once by linear_figures (4 doubles each)
_POWER_STEPS = 128  # steps per product in _run (a power of 2)
_MARGIN_ROWS = 64  # rows sharing one frequency grid (the arrays are rows x grid x roots)
_CHECK_EVERY = 16  # _checked_phase sums the factor angles at every 16th frequency of the grid


# -- margins --------------------------------------------------------------------------------
def _angles(w: np.ndarray, roots: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray | float:
    """The sum of the factor angles arg(jw - r) per row (rows, freq) over roots (rows, k), or over
    those where mask (rows, k) is True."""
    if mask is not None:
        columns = mask.any(axis=0)
        roots, mask = roots[:, columns], mask[:, columns]
    if roots.shape[1] == 0:
        return 0.0
    angles = np.arctan2(w[..., None] - roots.imag[:, None, :], -roots.real[:, None, :])
    total: np.ndarray = np.sum(angles if mask is None else np.where(mask[:, None, :], angles, 0.0), axis=-1)
    return total


def _phase_rows(w: np.ndarray, zeros: np.ndarray, poles: np.ndarray, base: np.ndarray, delay: np.ndarray) -> np.ndarray:
    """arg L(jw) per row (rows, freq) as the sum of factor angles minus w T (numerics.delayed.DelayedLoop.phase);
    the roots of one group of loops, without padding (_group_margins)."""
    phase: np.ndarray = base[:, None] + _angles(w, zeros) - _angles(w, poles) - w * delay[:, None]
    return phase


def _checked_phase(
    w: np.ndarray,
    parts: tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]],
    zeros: np.ndarray,
    poles: np.ndarray,
    base: np.ndarray,
    delay: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """`_phase_rows` on the grid w > 0 from arg N_r(jw) and arg D_r(jw), the factor angles of the roots
    with Re r <= 0 summed only at every _CHECK_EVERY-th frequency; False in the second array for a
    row where that fails. parts: for N_r and D_r, (np.angle less the angles of the roots with
    Re r > 0, those angles), on w (`_grid_values`).

    The factor angle of a root with Re r < 0 (or r = 0) rises with w, so the true step of their
    sum between neighbours is >= 0, and the step of np.angle (less the angles of the roots with
    Re r > 0, summed everywhere) taken mod 2 pi is the true one minus 2 pi m, m >= 0. Where the
    steps between two checked frequencies add up to the difference of the factor angles there (to
    1e-6 rad), every m is 0: the phase is the factor angles' own."""
    rows = base.size
    marks = np.unique(np.append(np.arange(0, w.size, _CHECK_EVERY), w.size - 1))
    at = np.broadcast_to(w[marks], (rows, marks.size))
    segment = np.searchsorted(marks, np.arange(w.size), side="right") - 1
    phase = base[:, None] - w[None, :] * delay[:, None]
    ok = np.ones(rows, bool)
    for (rest, unstable), roots, sign in zip(parts, (zeros, poles), (1.0, -1.0)):
        exact = np.broadcast_to(_angles(at, roots, roots.real <= 0), at.shape)
        steps = np.mod(np.diff(rest, axis=1), 2 * math.pi)
        steps = np.where(steps > 2 * math.pi - 1e-9, steps - 2 * math.pi, steps)  # a rounded step of 0
        if marks.size > 1:
            total = np.add.reduceat(steps, marks[:-1], axis=1)
            ok &= np.all(np.abs(total - np.diff(exact, axis=1)) < 1e-6, axis=1)
        cumulative = np.concatenate((np.zeros((rows, 1)), np.cumsum(steps, axis=1)), axis=1)
        phase += sign * (exact[:, segment] + cumulative - cumulative[:, marks[segment]] + unstable)
    return phase, ok


def _values(w: np.ndarray, num: np.ndarray, den: np.ndarray, delay: np.ndarray) -> np.ndarray:
    """L(jw) per row; num and den ascending rows, w (rows, freq)."""
    s = 1j * w
    loop: np.ndarray = pb.polyval(s, num) / pb.polyval(s, den) * np.exp(-s * delay[:, None])
    return loop


@dataclass(frozen=True)
class _Grid:
    """The shared grid of a group (w[0] = 0) and, per row and frequency, N_r(jw), D_r(jw) and e^{-jwT}
    (each point evaluated once, however often the grid is refined), arg L on w > 0 (`_checked_phase`),
    and ok: False for a row whose phase failed its check or whose grid steps it by pi or more."""

    w: np.ndarray
    phase: np.ndarray
    n: np.ndarray
    d: np.ndarray
    e: np.ndarray
    q_angle: np.ndarray
    ok: np.ndarray

    @property
    def loop(self) -> np.ndarray:
        loop: np.ndarray = self.n / self.d * self.e
        return loop

    @property
    def q(self) -> np.ndarray:
        q: np.ndarray = self.d + self.n * self.e
        return q


def _grid_values(
    w: np.ndarray, num: np.ndarray, den: np.ndarray, delay: np.ndarray, zeros: np.ndarray, poles: np.ndarray
) -> tuple[np.ndarray, ...]:
    """On w, per row: N_r(jw), D_r(jw), e^{-jwT}, arg Q(jw), and for N_r and D_r the parts of
    `_checked_phase` (np.angle less the factor angles of the roots with Re r > 0, and those)."""
    grid = np.broadcast_to(w, (num.shape[0], w.size))
    s = 1j * grid
    n_val, d_val, e_val = pb.polyval(s, num), pb.polyval(s, den), np.exp(-s * delay[:, None])
    parts = []
    for values, roots in ((n_val, zeros), (d_val, poles)):
        unstable = np.broadcast_to(_angles(grid, roots, roots.real > 0), grid.shape)
        parts += [np.angle(values) - unstable, unstable]
    return (n_val, d_val, e_val, np.angle(d_val + n_val * e_val), *parts)


def _positive(values: tuple[np.ndarray, ...]) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """The parts of `_checked_phase` from `_grid_values` on (0, w): those on w > 0."""
    return tuple(v[:, 1:] for v in values[4:6]), tuple(v[:, 1:] for v in values[6:8])


def _grid_rows(
    num: np.ndarray,
    den: np.ndarray,
    delay: np.ndarray,
    zeros: np.ndarray,
    poles: np.ndarray,
    base: np.ndarray,
    crossings: np.ndarray,
) -> _Grid | None:
    """One grid for all rows (module docstring); None when it would exceed numerics.delayed's bound."""
    roots = np.concatenate((zeros, poles), axis=1)
    magnitudes = np.abs(roots[np.isfinite(roots)])
    marks = np.concatenate((magnitudes[magnitudes > 0], 1.0 / delay, crossings[np.isfinite(crossings)]))
    low = 1e-3 * float(np.min(marks))
    high = 10.0 * float(np.max(np.concatenate((marks, [low * 1e3]))))
    for _ in range(60):
        if np.all(np.abs(_values(np.full((num.shape[0], 1), high), num, den, delay)) < 1e-2):
            break
        high *= 2.0
    else:
        return None
    w = np.geomspace(low, high, int(_PER_DECADE * math.log10(high / low)) + 2)
    # w = 0 is evaluated with the grid, as column 0 of the values (each point is evaluated alone)
    values = _grid_values(np.concatenate(([0.0], w)), num, den, delay, zeros, poles)
    for _ in range(6):
        phase, ok = _checked_phase(w, _positive(values), zeros, poles, base, delay)
        q_phase = np.unwrap(values[3][:, 1:], axis=1)
        jumps = np.maximum(np.abs(np.diff(phase, axis=1)), np.abs(np.diff(q_phase, axis=1)))
        jump = np.max(jumps[ok], axis=0, initial=0.0)  # a row that failed the check goes elsewhere
        coarse = jump > _PHASE_STEP
        if not coarse.any():
            break
        extra = np.minimum(np.ceil(jump[coarse] / _PHASE_STEP), 1000).astype(int)
        if w.size + extra.sum() > _MAX_GRID // max(1, num.shape[0]) + w.size:
            return None
        # k points evenly inside each coarse step (a, b): a + i (b - a)/(k + 1), as np.linspace(a, b, k + 2)[1:-1]
        within = np.arange(extra.sum()) - np.repeat(np.cumsum(extra) - extra, extra) + 1
        width = (w[1:][coarse] - w[:-1][coarse]) / (extra + 1)
        inserted = within * np.repeat(width, extra) + np.repeat(w[:-1][coarse], extra)
        added = _grid_values(inserted, num, den, delay, zeros, poles)
        w, order = np.unique(np.concatenate((w, inserted)), return_index=True)
        order = np.concatenate(([0], order + 1))  # column 0 (w = 0) stays first
        values = tuple(np.take(np.concatenate((old, new), axis=1), order, axis=1) for old, new in zip(values, added))
    else:
        phase, ok = _checked_phase(w, _positive(values), zeros, poles, base, delay)
    ok &= np.all(np.abs(np.diff(phase, axis=1)) < math.pi, axis=1)
    n_val, d_val, e_val, q_angle = values[:4]
    return _Grid(np.concatenate(([0.0], w)), phase, n_val, d_val, e_val, q_angle, ok)


def _unstable_counts(
    num: np.ndarray, den: np.ndarray, delay: np.ndarray, poles: np.ndarray, degree: int, grid: _Grid
) -> np.ndarray:
    """numerics.delayed._closed_loop_unstable_roots row by row; NaN where the count is not an integer."""
    q = grid.q
    on_axis = np.min(np.abs(q) / (np.abs(grid.d) + np.abs(grid.n)), axis=1) < 1e-12
    change = np.sum(np.diff(np.unwrap(grid.q_angle, axis=1), axis=1), axis=1)
    high = grid.w[-1]
    change += np.sum(math.pi / 2 - np.arctan2(high - poles.imag, -poles.real), axis=1)
    change -= np.angle(1.0 + _values(np.full((num.shape[0], 1), high), num, den, delay)[:, 0])
    count = (degree * math.pi / 2 - change) / math.pi
    count = np.where(np.abs(count - np.round(count)) > 0.05, np.nan, np.round(count))
    return np.where(on_axis, 1.0, count)


def _zoom_rows(
    values_of: Callable[[np.ndarray], np.ndarray], lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """core.zoom.zoom_maximum on every row at once: (max, argmax) on [lo, hi] per row."""
    rows = np.arange(lo.size)
    best, where = np.full(lo.size, -np.inf), lo.copy()
    for _ in range(24):
        s = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, _POINTS + 1)
        v = values_of(s)
        i = np.argmax(v, axis=1)
        best, where = v[rows, i], s[rows, i]
        new_lo, new_hi = s[rows, np.maximum(i - 1, 0)], s[rows, np.minimum(i + 1, _POINTS)]
        if np.all(new_hi - new_lo <= 1e-15 * np.maximum(np.abs(new_hi), 1e-300)):
            break
        lo, hi = new_lo, new_hi
    return best, where


def _peak_rows(
    values_on: Callable[[np.ndarray], Callable[[np.ndarray], np.ndarray]], w: np.ndarray, values: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """numerics.delayed._peak row by row: the grid maximum of `values` (rows, w), polished between its
    neighbours on values_on(rows), the function on those rows."""
    rows = values.shape[0]
    k = np.argmax(values, axis=1)
    index = np.arange(rows)
    best, where = values[index, k], w[k]
    inner = (k > 0) & (k < w.size - 1)
    if inner.any():
        sub = np.nonzero(inner)[0]
        zoomed, at = _zoom_rows(values_on(sub), w[k[sub] - 1], w[k[sub] + 1])
        better = zoomed > best[sub]
        best[sub] = np.where(better, zoomed, best[sub])
        where = where.astype(float)
        where[sub] = np.where(better, at, where[sub])
    return best, where


def _phase_crossing_gains(
    num: np.ndarray,
    den: np.ndarray,
    delay: np.ndarray,
    zeros: np.ndarray,
    poles: np.ndarray,
    base: np.ndarray,
    grid: _Grid,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """1/|L| at every phase crossing, per row a list (numerics.delayed.delayed_margins' search)."""
    rows = num.shape[0]
    w, phase = grid.w, grid.phase
    index = np.floor((phase + math.pi) / (2 * math.pi))
    r, c = np.nonzero(np.diff(index, axis=1) != 0)
    level = (2 * np.maximum(index[r, c], index[r, c + 1]) - 1) * math.pi

    def phase_on(which: np.ndarray | slice) -> Callable[[np.ndarray], np.ndarray]:
        """arg L at x (brackets,), bracket i on the row which[i] (its roots gathered once)."""
        z, p, b, d = zeros[which], poles[which], base[which], delay[which]
        return lambda x: _phase_rows(x[:, None], z, p, b, d)[:, 0]

    on_brackets = phase_on(r)
    found = _bisect(lambda x: on_brackets(x) - level, w[1:][c].copy(), w[1:][c + 1].copy()) if r.size else np.zeros(0)
    genuine = np.abs(on_brackets(found) - level) < 1e-6 if r.size else np.zeros(0, bool)
    r, found = r[genuine], found[genuine]
    # Beyond the grid: the next odd multiple of pi below the last grid phase (delayed_margins).
    every = np.arange(rows)
    on_rows = phase_on(slice(None))
    top = np.full(rows, w[-1])
    level_next = (2 * np.floor((on_rows(top) + math.pi) / (2 * math.pi)) - 1) * math.pi
    span = top.copy()
    for _ in range(200):
        above = on_rows(top + span) > level_next
        if not above.any():
            break
        span = np.where(above, 2.0 * span, span)
    last = _bisect(lambda x: on_rows(x) - level_next, top.copy(), top + span)
    r, found = np.concatenate((r, every)), np.concatenate((found, last))
    values = _values(found[:, None], num[r], den[r], delay[r])[:, 0]
    return r, found, 1.0 / np.abs(values)


def _group_margins(num: np.ndarray, den: np.ndarray, delay: np.ndarray) -> list[Margins | None]:
    """Margins of the rows of one degree (ascending rows), None for a row left to delayed_margins."""
    rows = num.shape[0]
    gain_crossings = gain_crossings_rows(num[:, ::-1], den[:, ::-1])
    zeros, poles = pb.roots(num), pb.roots(den)
    # One degree per group: the padding of the numerator's roots is a whole NaN column.
    zeros, poles = zeros[:, np.isfinite(zeros).any(axis=0)], poles[:, np.isfinite(poles).any(axis=0)]
    if not (np.isfinite(zeros).all() and np.isfinite(poles).all()):
        return [None] * rows  # roots not found: left to delayed_margins
    lead = num[np.arange(rows), num.shape[1] - 1 - np.argmax(num[:, ::-1] != 0, axis=1)]
    base = np.where(lead / den[:, -1] > 0, 0.0, math.pi)  # the sign of the gain, as numerics.delayed.DelayedLoop
    both = np.concatenate((zeros, poles), axis=1)
    undamped = np.any(np.isfinite(both) & (np.abs(both.real) <= 1e-9 * np.abs(both)) & (np.abs(both) > 0), axis=1)
    out: list[Margins | None] = [None] * rows
    keep = np.nonzero(~undamped)[0]
    if keep.size == 0:
        return out
    num, den, delay, zeros, poles, base = num[keep], den[keep], delay[keep], zeros[keep], poles[keep], base[keep]
    crossings = gain_crossings[keep]
    grid = _grid_rows(num, den, delay, zeros, poles, base, crossings)
    if grid is None:
        return out
    counts = _unstable_counts(num, den, delay, poles, den.shape[1] - 1, grid)
    at = np.where(np.isfinite(crossings), crossings, 0.0)
    pms = (np.degrees(np.angle(_values(at, num, den, delay))) + 360.0) % 360.0 - 180.0
    pms = np.where(np.isfinite(crossings), pms, np.nan)
    r, found, gains = _phase_crossing_gains(num, den, delay, zeros, poles, base, grid)

    def s_mag(sub: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:  # |S| on the rows sub, gathered once
        n, d, t = num[sub], den[sub], delay[sub]
        return lambda x: 1.0 / np.abs(1.0 + _values(x, n, d, t))

    def t_mag(sub: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:  # |T| on the rows sub
        n, d, t = num[sub], den[sub], delay[sub]

        def magnitude(x: np.ndarray) -> np.ndarray:
            value = _values(x, n, d, t)
            out: np.ndarray = np.abs(value / (1.0 + value))
            return out

        return magnitude

    loop = grid.loop[:, 1:]
    ms, w_ms = _peak_rows(s_mag, grid.w[1:], 1.0 / np.abs(1.0 + loop))
    mt, w_mt = _peak_rows(t_mag, grid.w[1:], np.abs(loop / (1.0 + loop)))
    # w = 0 is a candidate too, as in numerics.delayed: S(0) = D(0)/(D(0) + N(0)), T(0) = N(0)/(D(0) + N(0))
    # (the rows here are low-first: index 0 is the constant coefficient).
    closed_at_zero = np.abs(den[:, 0] + num[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        s_zero = np.where(closed_at_zero > 0, np.abs(den[:, 0]) / closed_at_zero, -np.inf)
        t_zero = np.where(closed_at_zero > 0, np.abs(num[:, 0]) / closed_at_zero, -np.inf)
    w_ms, ms = np.where(s_zero > ms, 0.0, w_ms), np.where(s_zero > ms, s_zero, ms)
    w_mt, mt = np.where(t_zero > mt, 0.0, w_mt), np.where(t_zero > mt, t_zero, mt)
    delay_margins = delay_margin_rows(crossings, pms, counts == 0)
    for j, k in enumerate(keep):
        if np.isnan(counts[j]) or not grid.ok[j]:
            continue  # left to delayed_margins, which names a failed check
        out[k] = _margins(
            crossings[j],
            pms[j],
            gains[r == j],
            found[r == j],
            counts[j] == 0,
            ((ms[j], w_ms[j]), (mt[j], w_mt[j])),
            (delay_margins[0][j], delay_margins[1][j]),
        )
    return out


def _margins(
    crossings: np.ndarray,
    pms: np.ndarray,
    gains: np.ndarray,
    found: np.ndarray,
    stable: bool,
    peaks: tuple[tuple[float, float], tuple[float, float]],
    delay_margin: tuple[float, float],
) -> Margins:
    """One row's Margins from its crossings, its peaks ((Ms, w), (Mt, w)) and its delay margin (theta, w),
    as numerics.delayed.delayed_margins builds them."""
    peak_s, peak_t = peaks
    ok = np.isfinite(crossings)
    order = np.argsort(crossings[ok])
    at = tuple(float(x) for x in crossings[ok][order])
    margins = tuple(float(x) for x in pms[ok][order])
    best = int(np.argmin(np.abs(margins))) if margins else None
    up = gains > 1.0
    gm = float(np.min(gains[up])) if up.any() else math.inf
    w_gm = float(found[up][np.argmin(gains[up])]) if up.any() else None
    if gm > 1.0 / _GAIN_FLOOR:
        gm, w_gm = math.inf, None
    below = gains[gains < 1.0]
    gm_lower = float(np.max(below)) if below.size else None
    ms, w_ms = (float(peak_s[0]), float(peak_s[1])) if peak_s[0] >= 1.0 else (1.0, math.inf)
    dm, w_dm = delay_margin
    return Margins(
        phase_margin_deg=margins[best] if best is not None else None,
        phase_margin_frequency_rad_s=at[best] if best is not None else None,
        gain_crossings_rad_s=at,
        phase_margins_deg=margins,
        gain_margin=gm if stable else None,
        gain_margin_lower=gm_lower if stable else None,
        gain_margin_frequency_rad_s=w_gm if stable else None,
        ms=ms,
        ms_frequency_rad_s=w_ms,
        mt=float(peak_t[0]),
        mt_frequency_rad_s=float(peak_t[1]),
        stable=bool(stable),
        closed_loop_poles=(),
        delay_margin=float(dm),
        delay_margin_frequency_rad_s=None if np.isnan(w_dm) else float(w_dm),
    )


def delayed_margins_rows(loops: Sequence[tuple[np.ndarray, np.ndarray]], delays: Sequence[float]) -> list[Margins]:
    """as_built_loop.delayed_margins(num, den, delay) for every loop (module docstring)."""
    out: list[Margins | None] = [None] * len(loops)
    groups: dict[tuple[int, int, bool], list[int]] = {}
    for k, ((num, den), delay) in enumerate(zip(loops, delays)):
        groups.setdefault((num.size, den.size, delay > 0), []).append(k)
    for (n_size, d_size, delayed), members in groups.items():
        if not delayed or n_size >= d_size:
            continue  # rational loops, and the biproper refusal, as delayed_margins
        for start in range(0, len(members), _MARGIN_ROWS):
            part = members[start : start + _MARGIN_ROWS]
            num = stack_high_first([loops[k][0] for k in part], d_size)[:, ::-1]
            den = stack_high_first([loops[k][1] for k in part], d_size)[:, ::-1]
            with np.errstate(all="ignore"):
                found = _group_margins(num, den, np.array([delays[k] for k in part], dtype=float))
            for k, m in zip(part, found):
                out[k] = m
    rational = [k for k, m in enumerate(out) if m is None and delays[k] == 0 and loops[k][0].size < loops[k][1].size]
    if rational:
        width = max(loops[k][1].size for k in rational)
        rows = loop_margins_rows(
            stack_high_first([loops[k][0] for k in rational], width),
            stack_high_first([loops[k][1] for k in rational], width),
            with_poles=False,
        )
        for j, k in enumerate(rational):
            out[k] = margins_of_row(rows, j)
    return [m if m is not None else delayed_margins(*loops[k], delays[k]) for k, m in enumerate(out)]


# -- responses --------------------------------------------------------------------------------
def _horizons(
    plants: Sequence[DrivePlant], controllers: Sequence[SpeedController], loops: Sequence[ClosedLoop]
) -> list[float]:
    """core.drive.as_built_response.response_horizon of every row (loops: closed_loop of each): from the
    modal expansion of the delay-free loop where it is trusted (core.response), else by the one-row function."""
    out: list[float | None] = [None] * len(plants)
    groups: dict[int, list[int]] = {}
    for k, loop in enumerate(loops):
        groups.setdefault(loop.characteristic.size, []).append(k)
    from ..response import MODAL_TOLERANCE

    for size, members in groups.items():
        den = np.array([loops[k].characteristic for k in members])
        num = stack_high_first([loops[k].reference["load"] for k in members], size - 1)
        if num.shape[1] != size - 1:
            continue
        modal = _ModalRows(num, den)
        good = (modal.accuracy <= MODAL_TOLERANCE) & (modal.final_value != 0.0) & np.all(modal.poles.real < 0, axis=1)
        horizon = modal.horizon()
        for j, k in enumerate(members):
            if good[j]:
                out[k] = float(horizon[j])
    return [h if h is not None else response_horizon(p, c) for h, p, c in zip(out, plants, controllers)]


def _step_matrices(
    plants: Sequence[DrivePlant], controllers: Sequence[SpeedController], steps: Sequence[float]
) -> tuple[np.ndarray, ...]:
    """Per row (rows of one layout: lag, filter and whether there is a delay alike), stacked: Phi, the
    constant input columns (r, T_L), g0, g1, c_v and d_v of core.drive.simulate's linear mode on its
    step h; the motor torque is v = c_v x + d_v y (y the measured speed; no reference path on the load
    step). The matrix exponentials of all rows are taken in one call (each as alone)."""
    feedback = plants[0].delay_s == 0
    models = [_model(p, c, 0, False) for p, c in zip(plants, controllers)]
    A, Bz, By = (np.array([m[i] for m in models]) for i in range(3))
    matrix = _discretize(A, Bz, By, np.array(steps, dtype=float), feedback)
    n = A.shape[-1]
    cv, dv = np.array([m[3][0] for m in models]), np.array([m[3][2] for m in models], dtype=float)
    return matrix[:, :, :n], matrix[:, :, n : n + 2], matrix[:, :, n + 3], matrix[:, :, n + 4], cv, dv


@dataclass(frozen=True)
class _Figures:
    """The sampled figures of one row: the step h, the reference step's metrics ({load, drive}) and
    the load step's (DisturbanceMetrics)."""

    h: float
    reference: dict[str, StepMetrics | None]
    disturbance: dict[str, DisturbanceMetrics]
    torque_peak: float  # max |motor torque| after the load step, normalized units


def linear_figures(
    plants: Sequence[DrivePlant],
    controllers: Sequence[SpeedController],
    load_torques: Sequence[float],
    horizons: Sequence[float],
) -> list[_Figures | None]:
    """core.drive.simulate.simulate of each row without a torque limit, over its horizon, for a unit
    reference step and, separately, a step of its load torque at t = 0 (module docstring), and the
    figures of those samples; None for a row whose trace would be longer than _MAX_ROW_STEPS or has
    not settled by its horizon (the one-plant functions lengthen it)."""
    out: list[_Figures | None] = [None] * len(plants)
    groups: dict[tuple[int, int], list[tuple[int, float, int]]] = {}  # (row, step, steps)
    for k, (p, c, horizon) in enumerate(zip(plants, controllers, horizons)):
        h = default_step(p)
        steps = int(math.ceil(horizon / h - 1e-9))
        if steps > _MAX_ROW_STEPS:
            continue
        delay = delay_steps(p.delay_s, h) if p.delay_s > 0 else 0
        groups.setdefault((4 + (p.torque_lag_s > 0) + (c.Td > 0), delay), []).append((k, h, steps))
    for (_, delay), items in groups.items():
        items.sort(key=lambda item: item[2])
        start = 0
        while start < len(items):
            stop = start + 1
            while stop < len(items) and (stop - start + 1) * (items[stop][2] + 1) <= _TRACE_BUDGET:
                stop += 1
            part = items[start:stop]
            matrices = _step_matrices(
                [plants[k] for k, _, _ in part], [controllers[k] for k, _, _ in part], [h for _, h, _ in part]
            )
            samples = _run(matrices, delay, [load_torques[k] for k, _, _ in part], part[-1][2])
            for (k, _, _), figures in zip(part, _sampled_figures(samples, part)):
                out[k] = figures
            start = stop
    return out


def _augmented(matrices: tuple[np.ndarray, ...], delay: int) -> np.ndarray:
    """The recursion x_(j+1) = Phi x_j + C u + g0 y_j + g1 y_(j+1) of core.drive.simulate, y_j = w_m(j - delay)
    (0 before t = 0), as z_(j+1) = A z_j on z = (x, w_m(j - delay) .. w_m(j - 1), u) per row, u the
    two constant inputs (r, T_L); without a delay y = w_m is inside Phi and g0 = g1 = 0."""
    phi = matrices[0]
    rows, n = phi.shape[0], phi.shape[1]
    size = n + delay + 2
    a = np.zeros((rows, size, size))
    a[:, :n, :n] = phi
    a[:, :n, n + delay :] = matrices[1]
    if delay:
        a[:, :n, n] += matrices[2]
        a[:, :n, n + 1 if delay >= 2 else 0] += matrices[3]
        for i in range(delay - 1):
            a[:, n + i, n + i + 1] = 1.0
        a[:, n + delay - 1, 0] = 1.0
    a[:, n + delay, n + delay] = a[:, n + delay + 1, n + delay + 1] = 1.0
    return a


def _torque_rows(matrices: tuple[np.ndarray, ...], delay: int, size: int) -> np.ndarray:
    """The motor torque v = c_v x + d_v y as a row on z of `_augmented` per row (rows, size):
    y is w_m(j - delay), the first delayed sample, or w_m itself without a delay."""
    n = matrices[0].shape[1]
    rows = np.zeros((matrices[0].shape[0], size))
    rows[:, :n] = matrices[4]
    rows[:, n if delay else 0] += matrices[5]
    return rows


@dataclass(frozen=True)
class _Samples:
    """The samples of `_run` per row (rows, steps + 1), from t = 0: (w_m, w_l) of the unit reference step
    (None without a delay: it is exact there, and not simulated), (w_m, w_l) of the load step and
    its motor torque."""

    reference: tuple[np.ndarray, np.ndarray] | None
    load_step: tuple[np.ndarray, np.ndarray]
    torque: np.ndarray


def _run(matrices: tuple[np.ndarray, ...], delay: int, load_torques: Sequence[float], steps: int) -> _Samples:
    """The samples of the recursion of `_augmented` from rest, _POWER_STEPS steps per product: the
    outputs of steps j + 1 .. j + B are (E A, E A^2, .., E A^B) z_j (E picks w_m, w_l, or the torque
    row of `_torque_rows`) and z_(j+B) = A^B z_j, so that the same samples as step by step (to
    rounding) come from few products. The states z_0, z_B, z_2B, .. of every row are found first,
    and each output of all of them is then one product per row."""
    a = _augmented(matrices, delay)
    rows, size = a.shape[0], a.shape[1]
    powers = [a[:, :2, :]]
    for _ in range(_POWER_STEPS - 1):
        powers.append(powers[-1] @ a)
    torque_powers = [(_torque_rows(matrices, delay, size)[:, None, :] @ a)]
    for _ in range(_POWER_STEPS - 1):
        torque_powers.append(torque_powers[-1] @ a)
    stacked = np.concatenate(powers, axis=1)  # (rows, (step, output), size)
    # per output, (size, step) per row: the states (block, size) times it give (block, step) per row
    outputs = [np.ascontiguousarray(stacked[:, o::2, :].transpose(0, 2, 1)) for o in range(2)]
    torque_outputs = np.ascontiguousarray(np.concatenate(torque_powers, axis=1).transpose(0, 2, 1))
    jump = np.ascontiguousarray(a.transpose(0, 2, 1))  # (A^T)^B z^T = (A^B z)^T
    for _ in range(int(math.log2(_POWER_STEPS))):
        jump = jump @ jump
    z = np.zeros((rows, 2, size))
    z[:, 0, size - 2] = 1.0
    z[:, 1, size - 1] = load_torques
    z = z if delay else z[:, 1:]  # without a delay the reference step is exact (_exact_references)
    blocks = -(-steps // _POWER_STEPS)
    starts = np.empty((z.shape[1], rows, blocks, size))  # z_(b B) per input, row and block
    for b in range(blocks):
        starts[:, :, b] = z.transpose(1, 0, 2)
        z = z @ jump

    def trace(start: np.ndarray, output: np.ndarray) -> np.ndarray:
        samples = np.empty((rows, blocks * _POWER_STEPS + 1))
        samples[:, 0] = 0.0  # at rest; the torque too: v(0) = 0 without a reference
        np.matmul(start, output, out=samples[:, 1:].reshape(rows, blocks, _POWER_STEPS))
        return samples

    load_step = (trace(starts[-1], outputs[0]), trace(starts[-1], outputs[1]))
    reference = (trace(starts[0], outputs[0]), trace(starts[0], outputs[1])) if delay else None
    return _Samples(reference, load_step, trace(starts[-1], torque_outputs))


def _sampled_figures(samples: _Samples, items: list[tuple[int, float, int]]) -> list[_Figures | None]:
    """The figures of each row of `_run`'s samples (row r: items[r] = (k, h, steps)); the torque peak as
    the deviation peaks (the parabola through the largest |v| sample); None where the traces have not
    settled (core.drive.as_built_response.simulate_until_settled's test on each run; without a delay
    the load step's only: the reference step is exact there, and not simulated)."""
    h = np.array([item[1] for item in items])
    ends = np.array([item[2] + 1 for item in items])
    width = int(ends.max())
    t = np.arange(width)[None, :] * h[:, None]  # as np.arange(steps + 1) * h, row by row
    settled = np.ones(len(items), bool)
    reference: tuple[Sequence[StepMetrics | None], ...] = ([None] * len(items),) * 2
    if samples.reference is not None:
        motor, load = samples.reference[0][:, :width], samples.reference[1][:, :width]
        settled = settled_rows(t, (load, motor), 1.0, np.ones(len(items)), ends)
        reference = (sampled_step_metrics_rows(t, load, 1.0, ends), sampled_step_metrics_rows(t, motor, 1.0, ends))
    motor, load = samples.load_step[0][:, :width], samples.load_step[1][:, :width]
    magnitudes = (np.abs(load), np.abs(motor))
    larger = np.maximum(*magnitudes)
    held = _held(ends, width)  # the columns every row holds; the rest only up to each row's end
    tail = np.where(np.arange(held, width) < ends[:, None], larger[:, held:], 0.0)
    scale = np.maximum(
        np.maximum(np.max(larger[:, :held], axis=1, initial=0.0), np.max(tail, axis=1, initial=0.0)), 1e-300
    )
    settled &= settled_rows(t, (load, motor), 0.0, scale, ends)
    disturbance = tuple(magnitude_metrics_rows(t, m, ends) for m in magnitudes)
    torque_peaks = _parabola_peak(t, np.abs(samples.torque[:, :width]), ends)[0]
    return [
        _Figures(
            float(h[r]),
            {"load": reference[0][r], "drive": reference[1][r]},
            {"load": disturbance[0][r], "drive": disturbance[1][r]},
            float(torque_peaks[r]),
        )
        if settled[r]
        else None
        for r in range(len(items))
    ]


@dataclass(frozen=True)
class AsBuiltRow:
    """One plant as built under the fixed controller, in physical units.

    actual: margins (delay exact) and the reference-step metrics, as assess_actual;
    disturbance: {load, drive} DisturbanceMetrics of the load-torque step (None when unstable
    or not simulated: an I-PD with a delay);
    load_step_torque_peak: max |motor torque| of that linear load step, N m (model units for a
    normalized plant), where the torque limit would first bite (None where disturbance is)."""

    actual: ActualAssessment
    disturbance: dict[str, DisturbanceMetrics] | None
    load_step_torque_peak: float | None = None


def _physical_disturbance(metrics: dict[str, DisturbanceMetrics], wa: float) -> dict[str, DisturbanceMetrics]:
    return {
        key: DisturbanceMetrics(m.peak_deviation, m.peak_time_s / wa, m.recovery_time_s / wa, m.iae / wa)
        for key, m in metrics.items()
    }


def as_built_rows(
    plants: Sequence[DrivePlant],
    controller: SpeedController | Sequence[SpeedController],
    load_torque: float,
    progress: Callable[[int, int], None] | None = None,
) -> list[AsBuiltRow]:
    """assess_actual and load_step_figures of the controller (one SpeedController for every plant,
    or one per plant) on every plant (module docstring); progress(done, total) after each stage."""
    from .as_built_response import controller_simulable

    controllers = [controller] * len(plants) if isinstance(controller, SpeedController) else list(controller)
    scaled = [normalize(p, c) for p, c in zip(plants, controllers)]
    loops, closed_loops = closed_loops_rows([p for p, _, _ in scaled], [c for _, c, _ in scaled])
    margins = delayed_margins_rows(loops, [p.delay_s for p, _, _ in scaled])
    stable = [k for k, m in enumerate(margins) if m.stable and controller_simulable(controllers[k], plants[k])]
    if progress:
        progress(len(plants) - len(stable), len(plants))
    subset = [scaled[k] for k in stable]
    closed = [closed_loops[k] for k in stable]  # the delay is not read
    horizons = _horizons([p for p, _, _ in subset], [c for _, c, _ in subset], closed)
    exact = dict(
        zip(
            [j for j, k in enumerate(stable) if plants[k].delay_s == 0],
            _exact_references([closed[j] for j, k in enumerate(stable) if plants[k].delay_s == 0]),
        )
    )
    responses: dict[int, tuple[Any, str, float | None, Any, float]] = {}  # (reference, method, h, disturbance, torque)
    sampled = linear_figures(
        [p for p, _, _ in subset],
        [c for _, c, _ in subset],
        [load_torque / s.torque for _, _, s in subset],
        horizons,
    )
    for j, (k, figures) in enumerate(zip(stable, sampled)):
        p, c, s = subset[j]
        if figures is None:
            reference, method, h = reference_responses(p, c)
            disturbance = disturbance_responses(p, c, load_torque / s.torque)
            torque = load_step_torque_peak(p, c, load_torque / s.torque)
        elif plants[k].delay_s == 0:
            reference, method, h, disturbance = exact[j], "exact", None, figures.disturbance
            torque = figures.torque_peak
        else:
            reference, method, h, disturbance = figures.reference, "fixed step", figures.h, figures.disturbance
            torque = figures.torque_peak
        responses[k] = (reference, method, h, disturbance, torque * s.torque)
    out = []
    for k, (plant, (_, _, s)) in enumerate(zip(plants, scaled)):
        wa = s.omega_a
        physical = physical_margins(margins[k], wa)
        if k not in responses:
            method = "exact" if plant.delay_s == 0 else "fixed step"
            out.append(AsBuiltRow(ActualAssessment(plant, physical, None, None, method, None), None))
            continue
        reference, method, h, disturbance, torque = responses[k]
        steps = {key: None if m is None else m.scaled(1.0 / wa) for key, m in reference.items()}
        actual = ActualAssessment(plant, physical, steps["load"], steps["drive"], method, None if h is None else h / wa)
        out.append(AsBuiltRow(actual, _physical_disturbance(disturbance, wa), torque))
    if progress:
        progress(len(plants), len(plants))
    return out


def _exact_references(loops: list[ClosedLoop]) -> list[dict[str, StepMetrics | None]]:
    """{load, drive} reference-step metrics of delay-free loops (closed_loop), exact (core.response), all at once."""
    jobs = [(j, key) for j in range(len(loops)) for key in ("load", "drive")]
    metrics = step_metrics_rows(
        [loops[j].reference[key] for j, key in jobs], [loops[j].characteristic for j, _ in jobs]
    )
    out: list[dict[str, StepMetrics | None]] = [{} for _ in loops]
    for (j, key), m in zip(jobs, metrics):
        out[j][key] = m
    return out
