"""The controller on many drives as built at once: margins with the exact delay, step and
load-step figures, row by row with the work on arrays (cdm vary over thousands of plants).

Every figure has the definition of the one-plant functions of core.drive.as_built_loop and
core.drive.as_built_response, evaluated on stacks of loops; a row whose loop falls outside
what the stacked method resolves is computed by those functions themselves.

Margins (`delayed_margins_rows`): the method of core.numerics.delayed.delayed_margins
on one frequency grid shared by the rows of a group (the loops of one degree,
in the normalized units of core.drive.as_built_response.normalize):
  * gain crossings: the rational part's, from core.numerics.margins.loop_margins_rows;
    the phase there is the angle of L(jw) with the delay;
  * the grid runs from 1e-3 of the smallest mark (pole, zero, 1/T_m, crossing)
    of any row to beyond ten times the largest, until |L| < 0.01 on every row,
    200 points per decade, refined until the phase of L and of Q moves less than
    0.1 rad between neighbours on every row;
  * stability by the argument principle, phase crossings bracketed on the grid
    and bisected, Ms and Mt from the grid peak polished by zooms, as there.
A row with a jw-axis pole or zero of L_r other than s = 0 (an undamped shaft)
or a grid that would grow past core.drive.as_built_loop's bound goes through
delayed_margins itself.

Responses (`linear_traces`): the fixed-step simulation of core.drive.simulate
(matrix exponential of each row's rational part, the delay a whole number of
steps, first-order hold of the delayed measurement; exact samples without a
delay) for the loop without a torque limit, run for all rows together. The
unit reference step and the load-torque step are two input columns of one run
(the loop is linear). Each row keeps its own step (core.drive.simulate.default_step)
and its own horizon (core.drive.as_built_response.response_horizon, from the modal
expansion of the delay-free loop); a row whose responses have not settled by
then (core.drive.as_built_response's test) is simulated again by the one-plant functions,
which lengthen the horizon.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..numerics.delayed import GAIN_FLOOR as _GAIN_FLOOR
from ..numerics.delayed import MAX_GRID as _MAX_GRID
from ..numerics.delayed import PER_DECADE as _PER_DECADE
from ..numerics.delayed import PHASE_STEP as _PHASE_STEP
from ..numerics.delayed import bisect as _bisect
from ..numerics.margins import Margins, loop_margins_rows, margins_of_row
from ..numerics.zoom import _POINTS
from ..poly import polybatch as pb
from ..poly.polybatch import stack_high_first
from ..response import step_metrics_rows
from ..response.batched import _ModalRows
from .as_built import DrivePlant
from .as_built_loop import SpeedController, closed_loop, delayed_margins, loop_polynomials
from .as_built_response import (
    ActualAssessment,
    DisturbanceMetrics,
    _settled,
    disturbance_responses,
    normalize,
    reference_responses,
    response_horizon,
    sampled_disturbance_metrics,
    sampled_step_metrics,
)
from .assessment import physical_margins
from .simulate import _discretize, _model, default_step, delay_steps

_MAX_ROW_STEPS = 400_000  # longer traces are left to the one-plant simulation
_TRACE_BUDGET = 1_500_000  # rows x samples held at once by linear_traces (4 doubles each)
_BLOCK_STEPS = 8  # steps per product in linear_traces (at most the delay in steps)
_MARGIN_ROWS = 64  # rows sharing one frequency grid (the arrays are rows x grid x roots)


# -- margins --------------------------------------------------------------------------------
def _phase_rows(w: np.ndarray, zeros: np.ndarray, poles: np.ndarray, base: np.ndarray, delay: np.ndarray) -> np.ndarray:
    """arg L(jw) per row (rows, freq) as the sum of factor angles minus w T (numerics.delayed.DelayedLoop.phase);
    the roots of one group of loops, without padding (_group_margins)."""

    def angles(roots):
        if roots.shape[1] == 0:
            return 0.0
        return np.sum(np.arctan2(w[..., None] - roots.imag[:, None, :], -roots.real[:, None, :]), axis=-1)

    return base[:, None] + angles(zeros) - angles(poles) - w * delay[:, None]


def _values(w: np.ndarray, num: np.ndarray, den: np.ndarray, delay: np.ndarray) -> np.ndarray:
    """L(jw) per row; num and den ascending rows, w (rows, freq)."""
    s = 1j * w
    return pb.polyval(s, num) / pb.polyval(s, den) * np.exp(-s * delay[:, None])


def _grid_rows(num, den, delay, zeros, poles, base, crossings) -> np.ndarray | None:
    """One grid for all rows (module docstring); None when it would exceed as_built_loop's bound."""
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
    for _ in range(6):
        grid = np.broadcast_to(w, (num.shape[0], w.size))
        phase = _phase_rows(grid, zeros, poles, base, delay)
        q = pb.polyval(1j * grid, den) + pb.polyval(1j * grid, num) * np.exp(-1j * grid * delay[:, None])
        q_phase = np.unwrap(np.angle(q), axis=1)
        jump = np.max(np.maximum(np.abs(np.diff(phase, axis=1)), np.abs(np.diff(q_phase, axis=1))), axis=0)
        coarse = jump > _PHASE_STEP
        if not coarse.any():
            break
        extra = np.minimum(np.ceil(jump[coarse] / _PHASE_STEP), 1000).astype(int)
        if w.size + extra.sum() > _MAX_GRID // max(1, num.shape[0]) + w.size:
            return None
        inserted = [np.linspace(a, b, k + 2)[1:-1] for a, b, k in zip(w[:-1][coarse], w[1:][coarse], extra)]
        w = np.unique(np.concatenate([w, *inserted]))
    return np.concatenate(([0.0], w))


def _unstable_counts(num, den, delay, poles, degree, w) -> np.ndarray:
    """numerics.delayed._closed_loop_unstable_roots row by row; NaN where the count is not an integer."""
    grid = np.broadcast_to(w, (num.shape[0], w.size))
    s = 1j * grid
    d_val, n_val = pb.polyval(s, den), pb.polyval(s, num)
    q = d_val + n_val * np.exp(-s * delay[:, None])
    on_axis = np.min(np.abs(q) / (np.abs(d_val) + np.abs(n_val)), axis=1) < 1e-12
    change = np.sum(np.diff(np.unwrap(np.angle(q), axis=1), axis=1), axis=1)
    high = w[-1]
    change += np.sum(math.pi / 2 - np.arctan2(high - poles.imag, -poles.real), axis=1)
    change -= np.angle(1.0 + _values(np.full((num.shape[0], 1), high), num, den, delay)[:, 0])
    count = (degree * math.pi / 2 - change) / math.pi
    count = np.where(np.abs(count - np.round(count)) > 0.05, np.nan, np.round(count))
    return np.where(on_axis, 1.0, count)


def _zoom_rows(values_of, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """core.zoom.zoom_maximum on every row at once: (max, argmax) on [lo, hi] per row."""
    rows = np.arange(lo.size)
    best = where = None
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


def _peak_rows(values_of, w: np.ndarray, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """numerics.delayed._peak row by row: the grid maximum, polished between its neighbours."""
    grid = np.broadcast_to(w, (rows, w.size))
    values = values_of(grid)
    k = np.argmax(values, axis=1)
    index = np.arange(rows)
    best, where = values[index, k], w[k]
    inner = (k > 0) & (k < w.size - 1)
    if inner.any():
        sub = np.nonzero(inner)[0]
        zoomed, at = _zoom_rows(lambda s: values_of(s, sub), w[k[sub] - 1], w[k[sub] + 1])
        better = zoomed > best[sub]
        best[sub] = np.where(better, zoomed, best[sub])
        where = where.astype(float)
        where[sub] = np.where(better, at, where[sub])
    return best, where


def _phase_crossing_gains(num, den, delay, zeros, poles, base, w):
    """1/|L| at every phase crossing, per row a list (as_built_loop.delayed_margins' search)."""
    rows = num.shape[0]
    grid = np.broadcast_to(w[1:], (rows, w.size - 1))
    phase = _phase_rows(grid, zeros, poles, base, delay)
    index = np.floor((phase + math.pi) / (2 * math.pi))
    r, c = np.nonzero(np.diff(index, axis=1) != 0)
    level = (2 * np.maximum(index[r, c], index[r, c + 1]) - 1) * math.pi

    def phase_at(x, which):  # x (brackets,), each at the row `which`
        return _phase_rows(x[:, None], zeros[which], poles[which], base[which], delay[which])[:, 0]

    found = _bisect(lambda x: phase_at(x, r) - level, w[1:][c].copy(), w[1:][c + 1].copy()) if r.size else np.zeros(0)
    genuine = np.abs(phase_at(found, r) - level) < 1e-6 if r.size else np.zeros(0, bool)
    r, found = r[genuine], found[genuine]
    # Beyond the grid: the next odd multiple of pi below the last grid phase (delayed_margins).
    every = np.arange(rows)
    top = np.full(rows, w[-1])
    level_next = (2 * np.floor((phase_at(top, every) + math.pi) / (2 * math.pi)) - 1) * math.pi
    span = top.copy()
    for _ in range(200):
        above = phase_at(top + span, every) > level_next
        if not above.any():
            break
        span = np.where(above, 2.0 * span, span)
    last = _bisect(lambda x: phase_at(x, every) - level_next, top.copy(), top + span)
    r, found = np.concatenate((r, every)), np.concatenate((found, last))
    values = _values(found[:, None], num[r], den[r], delay[r])[:, 0]
    return r, found, 1.0 / np.abs(values)


def _group_margins(num, den, delay) -> list[Margins | None]:
    """Margins of the rows of one degree (ascending rows), None for a row left to delayed_margins."""
    rows = num.shape[0]
    rational = loop_margins_rows(num[:, ::-1], den[:, ::-1], with_poles=False)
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
    crossings = rational.gain_crossings[keep]
    w = _grid_rows(num, den, delay, zeros, poles, base, crossings)
    if w is None:
        return out
    counts = _unstable_counts(num, den, delay, poles, den.shape[1] - 1, w)
    at = np.where(np.isfinite(crossings), crossings, 0.0)
    pms = (np.degrees(np.angle(_values(at, num, den, delay))) + 360.0) % 360.0 - 180.0
    pms = np.where(np.isfinite(crossings), pms, np.nan)
    r, found, gains = _phase_crossing_gains(num, den, delay, zeros, poles, base, w)

    def s_mag(x, sub=slice(None)):
        return 1.0 / np.abs(1.0 + _values(x, num[sub], den[sub], delay[sub]))

    def t_mag(x, sub=slice(None)):
        value = _values(x, num[sub], den[sub], delay[sub])
        return np.abs(value / (1.0 + value))

    ms, w_ms = _peak_rows(s_mag, w[1:], keep.size)
    mt, w_mt = _peak_rows(t_mag, w[1:], keep.size)
    for j, k in enumerate(keep):
        if np.isnan(counts[j]):
            continue  # left to delayed_margins, which names the failed check
        out[k] = _margins(
            crossings[j], pms[j], gains[r == j], found[r == j], counts[j] == 0, (ms[j], w_ms[j]), (mt[j], w_mt[j])
        )
    return out


def _margins(crossings, pms, gains, found, stable: bool, peak_s, peak_t) -> Margins:
    """One row's Margins from its crossings and peaks, as as_built_loop.delayed_margins builds them."""
    ok = np.isfinite(crossings)
    order = np.argsort(crossings[ok])
    crossings, pms = tuple(float(x) for x in crossings[ok][order]), tuple(float(x) for x in pms[ok][order])
    best = int(np.argmin(np.abs(pms))) if pms else None
    up = gains > 1.0
    gm = float(np.min(gains[up])) if up.any() else math.inf
    w_gm = float(found[up][np.argmin(gains[up])]) if up.any() else None
    if gm > 1.0 / _GAIN_FLOOR:
        gm, w_gm = math.inf, None
    below = gains[gains < 1.0]
    gm_lower = float(np.max(below)) if below.size else None
    ms, w_ms = (float(peak_s[0]), float(peak_s[1])) if peak_s[0] >= 1.0 else (1.0, math.inf)
    return Margins(
        phase_margin_deg=pms[best] if best is not None else None,
        phase_margin_frequency_rad_s=crossings[best] if best is not None else None,
        gain_crossings_rad_s=crossings,
        phase_margins_deg=pms,
        gain_margin=gm if stable else None,
        gain_margin_lower=gm_lower if stable else None,
        gain_margin_frequency_rad_s=w_gm if stable else None,
        ms=ms,
        ms_frequency_rad_s=w_ms,
        mt=float(peak_t[0]),
        mt_frequency_rad_s=float(peak_t[1]),
        stable=bool(stable),
        closed_loop_poles=(),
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
@dataclass(frozen=True)
class _Traces:
    """Samples k h of one row: the unit reference step and the load-torque step, both speeds."""

    t: np.ndarray
    reference: tuple[np.ndarray, np.ndarray]  # (load speed, motor speed)
    load_step: tuple[np.ndarray, np.ndarray]


def _horizons(plants: Sequence[DrivePlant], controllers: Sequence[SpeedController]) -> list[float]:
    """core.drive.as_built_response.response_horizon of every row: from the modal expansion of the delay-free
    loop where it is trusted (core.response), else by the one-row function."""
    out: list[float | None] = [None] * len(plants)
    groups: dict[int, list[int]] = {}
    loops = []
    for k, (p, c) in enumerate(zip(plants, controllers)):
        loop = closed_loop(dataclasses.replace(p, delay_s=0.0), c)
        loops.append(loop)
        groups.setdefault(loop.characteristic.size, []).append(k)
    from ..response.batched import MODAL_TOLERANCE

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


def _step_matrices(plant: DrivePlant, controller: SpeedController, h: float):
    """(Phi, constant input per column, g0, g1) of core.drive.simulate's linear mode on the step h."""
    feedback = plant.delay_s == 0
    A, Bz, By, _ = _model(plant, controller, 0, False)
    matrix = _discretize(A, Bz, By, h, feedback)
    n = A.shape[0]
    return matrix[:, :n], matrix[:, n : n + 2], matrix[:, n + 3], matrix[:, n + 4]


def linear_traces(
    plants: Sequence[DrivePlant],
    controllers: Sequence[SpeedController],
    load_torques: Sequence[float],
    horizons: Sequence[float],
    consume,
) -> None:
    """core.drive.simulate.simulate of each row without a torque limit, over its horizon, for a unit
    reference step and, separately, a step of its load torque at t = 0 (module docstring):
    consume(k, traces) for each row k as its traces are done (then they are dropped), with
    traces None for a row whose trace would be longer than _MAX_ROW_STEPS."""
    groups: dict[tuple[int, int], list] = {}
    for k, (p, c, horizon) in enumerate(zip(plants, controllers, horizons)):
        h = default_step(p)
        steps = int(math.ceil(horizon / h - 1e-9))
        if steps > _MAX_ROW_STEPS:
            consume(k, None)
            continue
        delay = delay_steps(p.delay_s, h) if p.delay_s > 0 else 0
        matrices = _step_matrices(p, c, h)
        groups.setdefault((matrices[0].shape[0], delay), []).append((k, h, steps, matrices))
    for (_, delay), items in groups.items():
        items.sort(key=lambda item: item[2])
        start = 0
        while start < len(items):
            stop = start + 1
            while stop < len(items) and (stop - start + 1) * (items[stop][2] + 1) <= _TRACE_BUDGET:
                stop += 1
            _run(items[start:stop], delay, load_torques, consume)
            start = stop


def _block_matrix(phi: np.ndarray, constant: np.ndarray, g0: np.ndarray, g1: np.ndarray, length: int) -> np.ndarray:
    """The recursion x_(j+1) = Phi x_j + C + g0 y_j + g1 y_(j+1) of core.drive.simulate over `length` steps
    at once, for a stack of rows (Phi (rows, n, n), C (rows, n, 2), g0 and g1 (rows, n)): per row
    the rows (w_m, w_l) of x_(k+1) .. x_(k+length), then all of x_(k+length), acting on
    (x_k, y_k .. y_(k+length), the two constant inputs). With length at most the delay in steps,
    every y it takes is known at step k."""
    rows, n = phi.shape[0], phi.shape[1]
    width = n + length + 1 + constant.shape[2]
    powers = [np.broadcast_to(np.eye(n), phi.shape)]
    for _ in range(length):
        powers.append(phi @ powers[-1])
    on_g0 = [p @ g0[:, :, None] for p in powers]
    on_g1 = [p @ g1[:, :, None] for p in powers]
    on_constant = [p @ constant for p in powers]
    blocks = []
    for i in range(1, length + 1):
        row = np.zeros((rows, n, width))
        row[:, :, :n] = powers[i]
        for m in range(i):
            row[:, :, n + m] += on_g0[i - 1 - m][:, :, 0]
            row[:, :, n + m + 1] += on_g1[i - 1 - m][:, :, 0]
            row[:, :, n + length + 1 :] += on_constant[i - 1 - m]
        blocks.append(row[:, :2])
    return np.concatenate([*blocks, row], axis=1)


def _run(items: list, delay: int, load_torques: Sequence[float], consume) -> None:
    """The fixed-step recursion of core.drive.simulate for rows of one state dimension and one delay (in
    steps), both input columns at once, `length` steps per product (_block_matrix): the same
    samples as step by step, to rounding."""
    rows = len(items)
    n = items[0][3][0].shape[0]
    length = min(delay, _BLOCK_STEPS) if delay else _BLOCK_STEPS
    inputs = np.zeros((rows, 2, 2))  # (r, T_L) of the reference step and of the load step
    inputs[:, 0, 0] = 1.0
    inputs[:, 1, 1] = [load_torques[item[0]] for item in items]
    constants = np.array([m[1] for *_, m in items]) @ inputs
    step = _block_matrix(
        np.array([m[0] for *_, m in items]),
        constants,
        np.array([m[2] for *_, m in items]),
        np.array([m[3] for *_, m in items]),
        length,
    )
    steps = max(item[2] for item in items)
    blocks = -(-steps // length)
    # motor[delay + j] holds w_m at step j; the first `delay` entries are the zeros before t = 0
    motor = np.zeros((delay + blocks * length + 1, rows, 2))
    load = np.zeros((blocks * length + 1, rows, 2))
    state = np.zeros((rows, n + length + 3, 2))
    state[:, n + length + 1, 0] = state[:, n + length + 2, 1] = 1.0  # the columns' constant inputs
    outputs = 2 * length
    for b in range(blocks):
        k = b * length
        if delay:
            state[:, n : n + length + 1] = motor[k : k + length + 1].transpose(1, 0, 2)  # y_k .. y_(k+length)
        x = step @ state
        state[:, :n] = x[:, outputs:]
        motor[delay + k + 1 : delay + k + length + 1] = x[:, 0:outputs:2].transpose(1, 0, 2)
        load[k + 1 : k + length + 1] = x[:, 1:outputs:2].transpose(1, 0, 2)
    for j, (k, h, count, _) in enumerate(items):
        t = np.arange(count + 1) * h
        consume(
            k,
            _Traces(
                t,
                (load[: count + 1, j, 0], motor[delay : delay + count + 1, j, 0]),
                (load[: count + 1, j, 1], motor[delay : delay + count + 1, j, 1]),
            ),
        )


def _settled_traces(traces: _Traces) -> bool:
    """core.drive.as_built_response.simulate_until_settled's test on both runs."""
    reference = np.column_stack(traces.reference)
    load = np.column_stack(traces.load_step)
    return _settled(traces.t, reference, 1.0, 1.0) and _settled(
        traces.t, load, 0.0, max(float(np.max(np.abs(load))), 1e-300)
    )


@dataclass(frozen=True)
class AsBuiltRow:
    """One plant as built under the fixed controller, in physical units.

    actual: margins (delay exact) and the reference-step metrics, as assess_actual;
    disturbance: {load, drive} DisturbanceMetrics of the load-torque step (None when unstable
    or not simulated: an I-PD with a delay)."""

    actual: ActualAssessment
    disturbance: dict | None


def _physical_disturbance(metrics: dict, wa: float) -> dict:
    return {
        key: DisturbanceMetrics(m.peak_deviation, m.peak_time_s / wa, m.recovery_time_s / wa, m.iae / wa)
        for key, m in metrics.items()
    }


def as_built_rows(plants: Sequence[DrivePlant], controller, load_torque: float, progress=None) -> list[AsBuiltRow]:
    """assess_actual and load_step_figures of the controller (one SpeedController for every plant,
    or one per plant) on every plant (module docstring); progress(done, total) after each stage."""
    from .as_built_response import controller_simulable

    controllers = [controller] * len(plants) if isinstance(controller, SpeedController) else list(controller)
    scaled = [normalize(p, c) for p, c in zip(plants, controllers)]
    loops = [loop_polynomials(p, c) for p, c, _ in scaled]
    margins = delayed_margins_rows(loops, [p.delay_s for p, _, _ in scaled])
    stable = [k for k, m in enumerate(margins) if m.stable and controller_simulable(controllers[k], plants[k])]
    if progress:
        progress(len(plants) - len(stable), len(plants))
    subset = [scaled[k] for k in stable]
    horizons = _horizons([p for p, _, _ in subset], [c for _, c, _ in subset])
    exact = dict(
        zip(
            [j for j, k in enumerate(stable) if plants[k].delay_s == 0],
            _exact_references([subset[j] for j, k in enumerate(stable) if plants[k].delay_s == 0]),
        )
    )
    responses: dict[int, tuple] = {}

    def consume(j: int, trace: _Traces | None) -> None:
        k = stable[j]
        p, c, s = subset[j]
        if trace is None or not _settled_traces(trace):
            reference, method, h = reference_responses(p, c)
            disturbance = disturbance_responses(p, c, load_torque / s.torque)
        else:
            method = "exact" if plants[k].delay_s == 0 else "fixed step"
            h = None if plants[k].delay_s == 0 else float(trace.t[1])
            reference = (
                exact[j]
                if plants[k].delay_s == 0
                else {
                    "load": sampled_step_metrics(trace.t, trace.reference[0], 1.0),
                    "drive": sampled_step_metrics(trace.t, trace.reference[1], 1.0),
                }
            )
            disturbance = {
                "load": sampled_disturbance_metrics(trace.t, trace.load_step[0]),
                "drive": sampled_disturbance_metrics(trace.t, trace.load_step[1]),
            }
        responses[k] = (reference, method, h, disturbance)

    linear_traces(
        [p for p, _, _ in subset],
        [c for _, c, _ in subset],
        [load_torque / s.torque for _, _, s in subset],
        horizons,
        consume,
    )
    out = []
    for k, (plant, (_, _, s)) in enumerate(zip(plants, scaled)):
        wa = s.omega_a
        physical = physical_margins(margins[k], wa)
        if k not in responses:
            method = "exact" if plant.delay_s == 0 else "fixed step"
            out.append(AsBuiltRow(ActualAssessment(plant, physical, None, None, method, None), None))
            continue
        reference, method, h, disturbance = responses[k]
        steps = {key: None if m is None else m.scaled(1.0 / wa) for key, m in reference.items()}
        actual = ActualAssessment(plant, physical, steps["load"], steps["drive"], method, None if h is None else h / wa)
        out.append(AsBuiltRow(actual, _physical_disturbance(disturbance, wa)))
    if progress:
        progress(len(plants), len(plants))
    return out


def _exact_references(rows: list) -> list[dict]:
    """{load, drive} reference-step metrics of delay-free loops, exact (core.response), all at once."""
    loops = [closed_loop(p, c) for p, c, _ in rows]
    jobs = [(j, key) for j in range(len(rows)) for key in ("load", "drive")]
    metrics = step_metrics_rows(
        [loops[j].reference[key] for j, key in jobs], [loops[j].characteristic for j, _ in jobs]
    )
    out: list[dict] = [{} for _ in rows]
    for (j, key), m in zip(jobs, metrics):
        out[j][key] = m
    return out
