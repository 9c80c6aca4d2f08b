"""Step metrics of many responses at once: rows of one degree share the array operations.

`step_metrics_rows` is the entry point of every step metric (`step_metrics` is one row of it);
rows the modal expansion cannot serve go to the scalar engine (`scalar.uniform_step_metrics`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..numerics.arrays import Coefficients
from .grids import _TAIL_TOLERANCE, SETTLING_BAND, _grid_metrics
from .scalar import (
    _CELLS_PER_CHUNK,
    _MAX_SAMPLES,
    _SAMPLES_PER_TIME_CONSTANT,
    MODAL_TOLERANCE,
    StepMetrics,
    StepResponse,
    uniform_step_metrics,
)


def step_metrics(num: Coefficients, den: Coefficients) -> StepMetrics | None:
    """Rise time, 2 % settling time and overshoot of the step response of num/den.

    Returns None when the system is not asymptotically stable (no final value).
    The modal responses go through step_metrics_rows; the others through
    uniform_step_metrics, on the state-space fallback of StepResponse.
    """
    return step_metrics_rows([num], [den])[0]


def step_samples(
    num: Coefficients, den: Coefficients, end: float | None = None, points: int = 800
) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) of the exact step response on a uniform grid, for pictures.

    The default end is 1.5 times the 2 % settling time (the horizon if it never settles).
    """
    response = StepResponse(num, den)
    if end is None:
        metrics = step_metrics(num, den)
        end = response.horizon() if metrics is None or metrics.settling_time_s == 0 else 1.5 * metrics.settling_time_s
    t = np.linspace(0.0, end, points)
    return t, response(t)


class _ModalRows:
    """The modal step responses of a stack of strictly proper num/den of one degree, the
    same arithmetic as StepResponse row by row: poles from np.roots' companion matrix of
    den(rho s), residues, weights, the modal error estimate and the horizon."""

    def __init__(self, num: np.ndarray, den: np.ndarray) -> None:
        order = den.shape[1] - 1
        self.order = order
        a0 = den[:, -1]
        rho = np.exp((np.log(np.abs(a0)) - np.log(np.abs(den[:, 0]))) / order)
        powers = np.arange(order, -1, -1)[None, :] * np.log(rho)[:, None]
        with np.errstate(divide="ignore"):
            scaled = np.sign(den) * np.exp(np.log(np.abs(den)) + powers - np.log(np.abs(a0))[:, None])
        companion = np.zeros((den.shape[0], order, order))
        if order > 1:
            companion[:, 1:, :-1] = np.eye(order - 1)
        companion[:, 0, :] = -scaled[:, 1:] / scaled[:, :1]
        self.poles: np.ndarray = rho[:, None] * np.linalg.eigvals(companion)
        self.final_value: np.ndarray = num[:, -1] / a0
        derivative = den[:, :-1] * np.arange(order, 0, -1)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            self.residues: np.ndarray = _horner(num, self.poles) / _horner(derivative, self.poles)
            self.weights: np.ndarray = self.residues / self.poles
        self.accuracy = self._modal_error(num, den)

    def _modal_error(self, num: np.ndarray, den: np.ndarray) -> np.ndarray:
        """StepResponse._modal_error row by row (duplicate |p_i| change no maximum)."""
        size = np.maximum(np.abs(self.final_value), 1e-300)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            cancel = ~np.all(np.isfinite(self.weights), axis=1) | (np.max(np.abs(self.weights), axis=1) >= 1e6 * size)
            at_zero = np.abs(self.final_value + np.sum(self.weights, axis=1).real)
            s = 1j * np.abs(self.poles)
            exact = _horner(num, s) / _horner(den, s)
            modal = (self.residues[:, None, :] / (s[:, :, None] - self.poles[:, None, :])).sum(axis=2)
            distance = np.maximum(
                at_zero / size, np.max(np.abs(modal - exact), axis=1) / np.maximum(size, np.max(np.abs(exact), axis=1))
            )
            rounding = 4.0 * np.finfo(float).eps * np.sum(np.abs(self.weights), axis=1) / size
            error = 10.0 * distance + rounding
        return np.where(cancel | ~np.isfinite(error), np.inf, error)

    def fade_times(self) -> np.ndarray:
        """Per row and mode, the instant after which |w_i e^{p_i t}| stays below
        _TAIL_TOLERANCE / order of the final value (the terms of StepResponse.horizon)."""
        target = _TAIL_TOLERANCE * np.maximum(np.abs(self.final_value), 1e-300)
        per_mode = (target / self.order)[:, None]
        fade_times: np.ndarray = np.log(np.maximum(np.abs(self.weights), per_mode) / per_mode) / -self.poles.real
        return fade_times

    def horizon(self) -> np.ndarray:
        """StepResponse.horizon() row by row (modal case, no curvature)."""
        horizon: np.ndarray = np.maximum(np.max(self.fade_times(), axis=1), 10.0 * self.time_scale())
        return horizon

    def time_scale(self) -> np.ndarray:
        time_scale: np.ndarray = 1.0 / np.max(np.abs(self.poles), axis=1)
        return time_scale

    def envelope_time(self, rows: np.ndarray, level: np.ndarray) -> np.ndarray:
        """Per row, an instant T after which |y(t)/y_final - 1| <= sum_i |w_i| e^{Re p_i t} / |y_final|
        stays below level (a rigorous bound of the modal transient; it only decreases),
        bisected to 1e-6 of T, and at most the horizon."""
        magnitude = np.abs(self.weights[rows]) / np.abs(self.final_value[rows])[:, None]
        decay = -self.poles[rows].real
        lo, hi = np.zeros(rows.size), self.horizon()[rows]
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            above = np.sum(magnitude * np.exp(-decay * mid[:, None]), axis=1) > level
            lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
        envelope_time: np.ndarray = np.maximum(hi, 10.0 * self.time_scale()[rows])
        return envelope_time

    def derivative(self, rows: np.ndarray, t: np.ndarray, order: int) -> np.ndarray:
        """d^order y / dt^order of the listed rows at t (rows, ...), relative to the final value."""
        return self.derivatives(rows, t, order, 1)[0]

    def derivatives(self, rows: np.ndarray, t: np.ndarray, order: int, count: int) -> list[np.ndarray]:
        """The derivatives order .. order + count - 1 of `derivative`, from one set of modes."""
        poles = self.poles[rows]
        shape = (rows.size,) + (1,) * (t.ndim - 1) + (self.order,)
        modes = np.exp(t[..., None] * poles.reshape(shape))
        final = self.final_value[rows].reshape(shape[:-1])
        out = []
        for k in range(order, order + count):
            weights = (self.weights[rows] * poles**k).reshape(shape[:1] + (1,) * (t.ndim - 1) + shape[-1:] + (1,))
            values = np.matmul(modes[..., None, :], weights)[..., 0, 0].real  # sum over the modes
            out.append(values / final + (1.0 if k == 0 else 0.0))
        return out


def _horner(c: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Row k of c (highest power first) at every entry of row k of x, as np.polyval."""
    result = np.zeros(x.shape, dtype=np.result_type(x, c))
    for j in range(c.shape[1]):
        result = result * x + c[:, j : j + 1]
    return result


def step_metrics_rows(nums: Sequence[Coefficients], dens: Sequence[Coefficients]) -> list[StepMetrics | None]:
    """step_metrics(nums[k], dens[k]) for every k, with the work on all rows at once.

    Rows of one degree whose modal expansion passes the check of StepResponse
    (MODAL_TOLERANCE) share the array operations: grids of their own horizon and
    sample count (the rule of family_step_metrics), the bracketing and the
    refinement of every crossing on the exact responses. Every other row
    (biproper, high order, badly conditioned, a pole at 0) goes through
    uniform_step_metrics, state-space fallback and refusal included.
    """
    out: list[StepMetrics | None] = [None] * len(dens)
    groups: dict[tuple[int, int], list[int]] = {}
    trimmed = []
    for k, (num, den) in enumerate(zip(nums, dens)):
        n, d = np.atleast_1d(np.asarray(num, dtype=float)), np.atleast_1d(np.asarray(den, dtype=float))
        n = n if n.size and n[0] != 0 else np.trim_zeros(n, "f")
        d = d if d.size and d[0] != 0 else np.trim_zeros(d, "f")
        trimmed.append((n, d))
        if 0 < n.size < d.size and d.size >= 2 and d[-1] != 0.0 and np.all(np.isfinite(d)) and np.all(np.isfinite(n)):
            groups.setdefault((n.size, d.size), []).append(k)
        else:
            groups.setdefault((-1, -1), []).append(k)
    single = groups.pop((-1, -1), [])
    for (_width, _), members in groups.items():
        index = np.array(members)
        num = np.array([trimmed[k][0] for k in members])
        den = np.array([trimmed[k][1] for k in members])
        modal = _ModalRows(num, den)
        good = (modal.accuracy <= MODAL_TOLERANCE) & (modal.final_value != 0.0)
        stable = np.all(modal.poles.real < 0, axis=1)
        single += [int(k) for k in index[~good]]
        for k, metrics in zip(index[good & stable], _rows_metrics(modal, np.nonzero(good & stable)[0])):
            out[int(k)] = metrics
    for k in single:
        out[k] = uniform_step_metrics(*trimmed[k])
    return out


def _graded_pieces(
    modal: _ModalRows, rows: np.ndarray, horizon: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per row, the pieces of its graded grid from 0 to horizon[row]: (begins, ends, samples per
    piece), and the total count of samples.

    The uniform grid of family_step_metrics spends the same samples per shortest time
    constant on the whole horizon, up to _MAX_SAMPLES, though a fast mode has faded
    long before a slow one settles. Here the horizon is cut where modes fade
    (`fade_times`: after it a mode stays below _TAIL_TOLERANCE / order of the final
    value, the tolerance that ends the horizon itself), and each piece gets
    _SAMPLES_PER_TIME_CONSTANT samples per time constant of the fastest mode still above it
    (a bound of |y''| catches what the samples step over, see _grid_metrics): until the first
    mode fades the grid is the uniform one. Where the pieces would need more than
    _MAX_SAMPLES, the uniform grid of _MAX_SAMPLES is used.
    """
    fades = modal.fade_times()[rows]
    speed = np.abs(modal.poles[rows])
    ends = np.sort(fades, axis=1)
    ends = np.concatenate((ends, horizon[:, None]), axis=1)
    ends = np.minimum(ends, horizon[:, None])
    begins = np.concatenate((np.zeros((rows.size, 1)), ends[:, :-1]), axis=1)
    # The fastest mode that has not faded by the end of each piece (none after the last fade).
    alive = fades[:, None, :] >= ends[:, :, None] * (1.0 - 1e-12)
    alive[:, 0, :] = True
    fastest = np.max(np.where(alive, speed[:, None, :], 0.0), axis=2)
    density = _SAMPLES_PER_TIME_CONSTANT * fastest
    pieces = np.ceil(np.maximum(ends - begins, 0.0) * density).astype(int)
    pieces[:, 0] = np.maximum(pieces[:, 0], 1)
    uniform = pieces.sum(axis=1) > _MAX_SAMPLES
    pieces[uniform] = 0
    pieces[uniform, 0] = _MAX_SAMPLES
    ends[uniform, 0], begins[uniform, 0] = horizon[uniform], 0.0
    return begins, ends, pieces, pieces.sum(axis=1)


def _graded_grids(
    begins: np.ndarray, ends: np.ndarray, pieces: np.ndarray, horizon: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The sample instants of the pieces (_graded_pieces) per row, padded with horizon[row] to the
    longest row, and the index of each row's last sample."""
    total = pieces.sum(axis=1)
    width = int(total.max()) + 1
    column = np.arange(width)[None, :]
    bounds = np.cumsum(pieces, axis=1)
    piece = np.minimum(np.sum(column[:, :, None] >= bounds[:, None, :], axis=2), pieces.shape[1] - 1)
    start = np.take_along_axis(bounds - pieces, piece, axis=1)
    count = np.take_along_axis(pieces, piece, axis=1)
    lo = np.take_along_axis(begins, piece, axis=1)
    hi = np.take_along_axis(ends, piece, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = lo + (column - start) * ((hi - lo) / count)
    t = np.where(column >= total[:, None], horizon[:, None], t)
    t[:, 0] = 0.0
    return t, total


def _rows_metrics(modal: _ModalRows, rows: np.ndarray) -> list[StepMetrics | None]:
    """The metrics of the listed (stable, modal) rows.

    The grid need not span the whole horizon. After T(0.02), where the bound of the
    transient (`envelope_time`) falls below the settling band, y stays in the band:
    every crossing of 10 %, 90 % and the band lies before it. A later peak is at most
    that bound above the final value, so only rows whose overshoot before T(0.02) is
    below 2 % are done again, up to T(their overshoot), or to the resolution of the
    overshoot where they have none: no peak after it can be higher.
    """
    if rows.size == 0:
        return []
    results: list[StepMetrics | None] = [None] * rows.size
    band = np.full(rows.size, SETTLING_BAND)
    first = _rows_pass(modal, rows, modal.envelope_time(rows, band))
    resolution = np.maximum(_TAIL_TOLERANCE, modal.accuracy[rows])
    again = np.nonzero(first[2] / 100.0 < SETTLING_BAND)[0]
    level = np.maximum(first[2][again] / 100.0, resolution[again])
    second = _rows_pass(modal, rows[again], modal.envelope_time(rows[again], level))
    # Without overshoot the peak is the highest sample, at the end of the horizon.
    flat = again[second[2] == 0.0]
    if flat.size:
        ends = modal.horizon()[rows[flat]]
        second[3][np.isin(again, flat)] = np.maximum(
            second[3][np.isin(again, flat)], modal.derivative(rows[flat], ends, 0)
        )
    for values, part in ((first, np.arange(rows.size)), (second, again)):
        for j, p in enumerate(part):
            final = float(modal.final_value[rows[p]])
            overshoot = float(values[2][j])
            results[p] = StepMetrics(
                rise_time_s=float(values[0][j]),
                settling_time_s=float(values[1][j]),
                overshoot_pct=overshoot,
                peak=float(values[3][j]) * final,
                peak_time_s=None if overshoot == 0.0 else float(values[4][j]),
                final_value=final,
            )
    return results


def _rows_pass(modal: _ModalRows, rows: np.ndarray, horizon: np.ndarray) -> tuple[np.ndarray, ...]:
    """_grid_metrics of the listed rows on graded grids up to horizon, in chunks of similar sizes."""
    out = tuple(np.empty(rows.size) for _ in range(5))
    if rows.size == 0:
        return out
    self_weights = modal.weights
    begins, ends, pieces, samples = _graded_pieces(modal, rows, horizon)
    # Rows in order of their grid's length, chunked so that a chunk, padded to its longest row,
    # stays within the budget of cells: little padding, bounded memory.
    order = np.argsort(samples, kind="stable")
    cells = (np.arange(order.size) + 1) * (samples[order] + 1) * modal.order
    start = 0
    budget = _CELLS_PER_CHUNK // 4
    while start < order.size:
        within = np.searchsorted(cells[start:] - start * (samples[order[start:]] + 1) * modal.order, budget, "right")
        stop = min(start + max(1, int(within)), order.size)
        part = order[start:stop]
        chunk = rows[part]
        t, last = _graded_grids(begins[part], ends[part], pieces[part], horizon[part])
        y = modal.derivative(chunk, t, 0)

        def member(s: np.ndarray, subset: np.ndarray, order_: int) -> tuple[np.ndarray, np.ndarray]:
            which = chunk[subset]  # noqa: B023 - called in this iteration
            value, slope = modal.derivatives(which, s, order_, 2)
            return value, slope

        def curvature_bound(subset: np.ndarray, at: np.ndarray, order: int = 2) -> np.ndarray:
            which = chunk[subset]  # noqa: B023 - called in this iteration
            size = np.abs(self_weights[which] * modal.poles[which] ** order) / np.abs(modal.final_value[which])[:, None]
            bound: np.ndarray = np.sum(
                size[:, None, :] * np.exp(modal.poles[which].real[:, None, :] * at[..., None]), axis=-1
            )
            return bound

        resolution = np.maximum(_TAIL_TOLERANCE, modal.accuracy[chunk])
        for target, values in zip(out, _grid_metrics(t, y, last, member, resolution, curvature_bound)):
            target[part] = values
        start = stop
    return out
