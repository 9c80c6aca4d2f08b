"""Step responses of rational transfer functions, and their metrics.

Why not ``control.step_response`` + ``control.step_info``: step_info reads the
crossings off the sample grid with no interpolation, its default horizon can
end before the response settles, and a sampled simulation of high-order
polynomials with spread coefficients loses accuracy. Here the response is
evaluated in closed form at any instant, so every crossing is located to
machine precision by bisection on the exact response; the sample grid only
brackets them. Importing python-control would also cost ~1 s of start-up.

The closed form is the partial-fraction (modal) sum while it reproduces the
transfer function; from order ~20-30, where computed poles of clustered roots
go wrong, a state-space solution checked against its dual takes over, and a
response neither can give to 1e-6 is refused (see StepResponse).

Definitions (stated in the README and ``--help``):
  rise time      first crossing of 90 % of the final value minus first crossing of 10 %;
  settling time  the last instant at which |y - y_final| = 2 % of |y_final|;
  overshoot      (max y - y_final) / |y_final| in percent, 0 if y never exceeds y_final
                 by more than 1e-7 of it (the resolution of the simulation horizon).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..numerics.arrays import Coefficients
from .grids import _TAIL_TOLERANCE, _Chords, _grid_metrics, _interval_extrema, _pieces

# The modal expansion is used when its estimated error is below this fraction of the response.
MODAL_TOLERANCE = 1e-8
# Responses the coefficients determine no better than this (relative) are refused.
ACCURACY_LIMIT = 1e-6
_HOP_BITS = 24
_MAX_MESH = 500_000  # mesh states kept: 500k x order floats (200 MB at order 50)
_MAX_SAMPLES = 200_000
_SAMPLES_PER_TIME_CONSTANT = 4  # grids of modal responses; a bound of |y''| covers what they step over
_CELLS_PER_CHUNK = 1_000_000  # grid cells per chunk of rows: 8 MB arrays, cheap to allocate, bounded memory


@dataclass(frozen=True)
class StepMetrics:
    """Step metrics of one response; times in the time unit of the model."""

    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float
    peak: float
    peak_time_s: float | None  # None when the response never exceeds its final value
    final_value: float

    def scaled(self, time_factor: float) -> StepMetrics:
        """The same metrics with every time multiplied by time_factor (Theorem 4 of paper 001)."""
        return StepMetrics(
            rise_time_s=self.rise_time_s * time_factor,
            settling_time_s=self.settling_time_s * time_factor,
            overshoot_pct=self.overshoot_pct,
            peak=self.peak,
            peak_time_s=None if self.peak_time_s is None else self.peak_time_s * time_factor,
            final_value=self.final_value,
        )


@dataclass(frozen=True)
class StepMetricRows:
    """Metrics of a family of responses, one entry per member (see family_step_metrics)."""

    rise_time: np.ndarray
    settling_time: np.ndarray
    overshoot_pct: np.ndarray
    peak: np.ndarray  # relative to the final value
    peak_time: np.ndarray  # NaN without overshoot


def uniform_modes(poles: np.ndarray, step: float, count: int) -> np.ndarray:
    """e^{p_i k step} for k = 0 .. count-1 (rows) and every pole (columns), as products
    e^{p (j m + i) step} = e^{p j m step} e^{p i step} of two tables of about sqrt(count) rows:
    a few hundred exponentials instead of count of them, each entry within two roundings of the
    direct one. The step-response samples of long uniform grids cost their exponentials."""
    m = max(1, int(np.ceil(np.sqrt(count))))
    fine = np.exp(np.multiply.outer(np.arange(m) * step, poles))  # e^{p i step}, i < m
    coarse = np.exp(np.multiply.outer(np.arange((count + m - 1) // m) * (m * step), poles))  # e^{p j m step}
    modes: np.ndarray = (coarse[:, None, :] * fine[None, :, :]).reshape(-1, poles.size)[:count]
    return modes


class StepResponse:
    """The exact step response y(t) of num/den, and its derivatives, at any instants.

    With distinct poles p_i the partial fractions give
        y(t) = G(0) + sum_i w_i exp(p_i t),  w_i = r_i / p_i,  r_i = rem(p_i)/den'(p_i),
    (plus the direct feed-through d for t > 0 when num/den is biproper). This modal form
    is only as good as the computed poles. Near-repeated poles make the residues cancel
    badly, and from order ~30 a cluster of poles is not determined by the coefficients
    at all (the roots of (s + 1)^50 + 0.5 come out wrong by ~0.5). So the expansion is
    used only when it reproduces G itself (`_modal_error`); otherwise the matrix
    exponential of a balanced companion realization (A, b, c) gives
    y = d + c A^-1 (e^{At} - I) b and y^(k) = c A^(k-1) e^{At} b, exact for a step,
    stepped along a mesh and checked a posteriori (`_state_space_error`). `accuracy` is
    the estimated error of y relative to its final value; when it exceeds
    ACCURACY_LIMIT the response is refused (InfeasibleDesign, exit 3). Stability is
    then decided by the exact Routh test, not by the computed poles.
    """

    def __init__(self, num: Coefficients, den: Coefficients) -> None:
        num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=np.float64)), "f")
        den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=np.float64)), "f")
        if den.size < 2:
            raise ValueError("the denominator must have degree >= 1")
        if num.size > den.size:
            raise ValueError("the transfer function must be proper")
        if den[-1] == 0.0:
            raise ValueError("a pole at s = 0: the step response has no final value")
        self.order = den.size - 1
        self._a0 = float(den[-1])
        # Poles of G(rho s) times rho, rho = |a0/an|^(1/n) the geometric mean of the pole
        # magnitudes: the time unit never matters (a plant in ms has coefficients a_i 1e3^i,
        # and np.roots of such spread coefficients loses the small poles).
        self._rho = float(np.exp((np.log(abs(den[-1])) - np.log(abs(den[0]))) / self.order))
        self.poles = self._rho * np.roots(self._in_scaled_time(den))
        self.final_value = float(np.polyval(num, 0.0) / np.polyval(den, 0.0))
        if num.size == den.size:
            feedthrough, remainder = np.polydiv(num, den)
            self._feedthrough = float(feedthrough[-1])
        else:
            remainder, self._feedthrough = num, 0.0
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            self._residues = np.polyval(remainder, self.poles) / np.polyval(np.polyder(den), self.poles)
            self._weights = self._residues / self.poles
            # The size errors and tails are judged against: the final value (or feedthrough), or for
            # a response that returns to zero (a rejected disturbance) the gain |G| at the poles' frequencies.
            gain = np.abs(np.polyval(num, 1j * np.abs(self.poles)) / np.polyval(den, 1j * np.abs(self.poles)))
        finite_gain = gain[np.isfinite(gain)]
        self._size = max(abs(self.final_value), abs(self._feedthrough))
        if self._size == 0.0:
            self._size = max(float(np.max(finite_gain)) if finite_gain.size else 0.0, 1e-300)
        self.accuracy = self._modal_error(num, den)
        self._use_modal = self.accuracy <= MODAL_TOLERANCE
        if self._use_modal:
            self.stable = bool(np.all(self.poles.real < 0))
            return
        from ..poly.ratios import is_hurwitz

        self.stable = is_hurwitz(den)  # the computed poles cannot decide it here
        self._build_state_space(den, remainder)
        self.accuracy = self._state_space_error()
        if not self.accuracy <= ACCURACY_LIMIT:
            from ...errors import InfeasibleDesign

            raise InfeasibleDesign(
                f"the step response of this order-{self.order} system cannot be computed reliably in double "
                f"precision: its estimated error is {self.accuracy:.2g} of the final value, above the limit "
                f"{ACCURACY_LIMIT:g}, so no step metrics are given"
            )

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        return self.derivative(t, 0)

    def derivative(self, t: np.ndarray | float, order: int = 1) -> np.ndarray:
        """d^order y / dt^order at t > 0 (order 0: y itself)."""
        values: np.ndarray = self.derivatives(t, (order,))[0]
        return values

    def derivatives(self, t: np.ndarray | float, orders: Sequence[int]) -> np.ndarray:
        """The derivatives of the given orders, stacked, from one evaluation of the modes."""
        t = np.asarray(t, dtype=np.float64)
        if not self._use_modal:
            return self._expm_derivatives(t, orders)
        modes = np.exp(np.multiply.outer(t, self.poles))
        weights = np.stack([self._weights * self.poles**k for k in orders], axis=1)
        values = _ordered_matmul(modes, weights).real
        values = np.moveaxis(values, -1, 0)
        return np.stack([v + self.final_value if k == 0 else v for k, v in zip(orders, values)])

    def uniform_samples(self, horizon: float, count: int, order: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(t, d^order y/dt^order) on t = linspace(0, horizon, count): derivatives(t, (order,)) with
        the modes from uniform_modes, two exponentials per sqrt(count) abscissae."""
        t = np.linspace(0.0, horizon, count)
        if not self._use_modal or count < 2:
            return t, self.derivatives(t, (order,))[0]
        values = (uniform_modes(self.poles, t[1], count) @ (self._weights * self.poles**order)).real
        return t, values + self.final_value if order == 0 else values

    @property
    def modal(self) -> bool:
        """Whether y is the modal expansion final + sum_i weights_i e^{p_i t} (else the state-space fallback)."""
        return self._use_modal

    @property
    def weights(self) -> np.ndarray:
        """The modal weights w_i = r_i / p_i (meaningful when `modal`)."""
        return self._weights

    def time_scale(self) -> float:
        """1 / |fastest pole|: the shortest time constant of the system."""
        return 1.0 / float(np.max(np.abs(self.poles)))

    def horizon(self, curvature: float = 0.0) -> float:
        """The instant after which the transient of y + curvature * y'' is below
        _TAIL_TOLERANCE of the final value: a bound taken from the system's own
        poles and mode weights, never a default."""
        decay = -self.poles.real
        floor = 10.0 * self.time_scale()
        target = _TAIL_TOLERANCE * self._size
        if self._use_modal:
            weights = np.abs(self._weights * (1.0 + curvature * self.poles**2))
            per_mode = target / len(self.poles)
            times = np.log(np.maximum(weights, per_mode) / per_mode) / decay
            return float(max(np.max(times), floor))
        # No trusted poles: start from the slowest computed decay and lengthen until the
        # bound |c' x(t)| <= |c'| |x(t)|, x(t) = e^{At} b, holds at t and at later instants.
        decaying = decay[decay > 0]
        slowest = float(np.min(decaying)) if decaying.size else 1.0 / floor
        horizon = max(np.log(1.0 / _TAIL_TOLERANCE) / slowest, floor)
        if not self.stable:  # no final value to settle to: the stable modes' span, as above
            return float(horizon)
        weight = np.linalg.norm(self._row0) + abs(curvature) * np.linalg.norm(self._power_row(2))
        for _ in range(40):
            states = self._states(np.array([horizon, 1.5 * horizon, 2.0 * horizon]))
            if weight * np.max(np.linalg.norm(states, axis=1)) <= target:
                break
            horizon *= 1.5
        return float(horizon)

    # -- fallback: exact step response by the matrix exponential ------------
    def _modal_error(self, num: np.ndarray, den: np.ndarray) -> float:
        """An estimate of the modal response's error, relative to the size of the response:
        10 times the largest distance of the expansion d + sum r_i/(s - p_i) from num/den
        itself, at s = 0 (the same as y(0+) = d) and at s = j|p_i|, plus the rounding of
        sum_i w_i e^{p_i t}. The factor 10 covers the ratio of the response's error to this
        distance, 1-2 for (s + 1)^n + 0.5, n = 10-30 (checked against the exact roots).
        Infinite when the residues cancel (|w_i| > 1e6 times the response)."""
        size = self._size
        if not np.all(np.isfinite(self._weights)) or np.max(np.abs(self._weights)) >= 1e6 * size:
            return np.inf
        at_zero = abs(self.final_value + float(np.sum(self._weights).real) - self._feedthrough)
        s = 1j * np.unique(np.abs(self.poles))
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            exact = np.polyval(num, s) / np.polyval(den, s)
            modal = self._feedthrough + (self._residues / (s[:, None] - self.poles)).sum(axis=1)
            distance = max(
                at_zero / size, float(np.max(np.abs(modal - exact))) / max(size, float(np.max(np.abs(exact))))
            )
        rounding = 4.0 * np.finfo(float).eps * float(np.sum(np.abs(self._weights))) / size
        error = 10.0 * distance + rounding
        return error if np.isfinite(error) else np.inf

    def _in_scaled_time(self, p: np.ndarray) -> np.ndarray:
        """The coefficients of p(rho s) / |a0 of the denominator|, highest power first,
        formed in logarithms so that rho^i never overflows."""
        powers = np.arange(p.size - 1, -1, -1) * np.log(self._rho)
        with np.errstate(divide="ignore"):
            magnitude = np.exp(np.log(np.abs(p)) + powers - np.log(abs(self._a0)))
        scaled: np.ndarray = np.sign(p) * magnitude
        return scaled

    def _build_state_space(self, den: np.ndarray, remainder: np.ndarray) -> None:
        from scipy.linalg import expm, matrix_balance, solve

        n = den.size - 1
        # Realize G(rho s) (see __init__); A = rho A~ and c = rho c~ then give y(t) itself.
        scaled = self._in_scaled_time(den)
        companion = np.zeros((n, n))
        companion[0, :] = -scaled[1:] / scaled[0]
        companion[1:, :-1] = np.eye(n - 1)
        b = np.zeros(n)
        b[0] = 1.0
        c = np.zeros(n)
        c[n - remainder.size :] = self._in_scaled_time(remainder) / scaled[0]
        balanced, (scaling, _) = matrix_balance(companion, permute=False, separate=True)
        self._a, self._b = self._rho * np.ascontiguousarray(balanced), b / scaling
        self._c = self._rho * c * scaling
        self._row0 = solve(self._a.T, self._c)  # c A^-1
        self._rows: dict[int, np.ndarray] = {1: self._c}
        # States on a mesh of one time constant: e^{A t} b is stepped from mesh point to mesh
        # point, never computed at a large t at once (scaling and squaring e^{At} there
        # multiplies the rounding by |e^{At}|, up to 1e20 at order 60).
        self._mesh_step = self.time_scale()
        self._mesh_propagator = expm(self._a * self._mesh_step)
        self._mesh = self._b[None, :]
        # e^{A h 2^-j}, j = 1.._HOP_BITS: a hop of any length below h is a product of these
        # and a short Taylor step, applied to many points at once.
        self._halvings = [expm(self._a * (self._mesh_step * 0.5**j)) for j in range(1, _HOP_BITS + 1)]

    def _state_space_error(self) -> float:
        """An a posteriori error of the state-space response, relative to its size: the
        largest difference on the mesh between y = c A^-1 e^{At} b - c A^-1 b stepped forward
        from b and from its dual e^{A't} (A^-T c), times 10. The two recurrences round
        differently; at orders 20-80 of (s + 1)^n + 0.5 their difference is within a factor
        3 of the true error (checked against the exact roots). Also checks y(inf) = G(0)."""
        from scipy.linalg import expm

        scale = self._size
        realized = self._feedthrough - float(self._row0 @ self._b)
        end = self.horizon() if self.stable else 100.0 * self._mesh_step
        self._extend_mesh(end)
        dual = expm(self._a.T * self._mesh_step)
        z, worst = self._row0.copy(), 0.0
        for x in self._mesh:
            worst = max(worst, abs(float(self._row0 @ x) - float(z @ self._b)))
            z = dual @ z
        return max(10.0 * worst, abs(realized - self.final_value)) / scale

    def _extend_mesh(self, until: float) -> None:
        count = int(np.ceil(until / self._mesh_step)) + 2
        if count <= self._mesh.shape[0]:
            return
        if count > _MAX_MESH:
            from ...errors import InfeasibleDesign

            raise InfeasibleDesign(
                f"the step response of this order-{self.order} system does not settle within {_MAX_MESH:,} of its "
                f"shortest time constants; its time scales are too far apart for step metrics"
            )
        states = np.empty((count, self._b.size))
        states[: self._mesh.shape[0]] = self._mesh
        for k in range(self._mesh.shape[0], count):
            states[k] = self._mesh_propagator @ states[k - 1]
        self._mesh = states

    def _power_row(self, order: int) -> np.ndarray:
        """c A^(order-1), order >= 1, cached."""
        if order not in self._rows:
            self._rows[order] = self._power_row(order - 1) @ self._a
        return self._rows[order]

    def _states(self, flat: np.ndarray) -> np.ndarray:
        """e^{A t_k} b for every t_k >= 0 of a flat array: from the nearest mesh point below
        it by one short exponential, and along a uniform grid step by step."""
        from scipy.linalg import expm

        self._extend_mesh(float(np.max(flat)))
        index = np.floor(flat / self._mesh_step).astype(int)
        offset = flat - index * self._mesh_step
        # Rounding can leave the offset a hair outside [0, h): move to the neighbouring mesh point.
        index = np.where(offset >= self._mesh_step, index + 1, np.where(offset < 0, index - 1, index))
        index = np.clip(index, 0, self._mesh.shape[0] - 1)
        offset = flat - index * self._mesh_step
        steps = np.diff(flat)
        if flat.size > 8 and np.all(np.abs(steps - steps[0]) <= 1e-12 * abs(flat[-1])) and steps[0] > 0:
            states = np.empty((flat.size, self._b.size))
            states[0] = self._hop(self._mesh[index[:1]], offset[:1])[0]
            step = expm(self._a * steps[0])
            for k in range(1, flat.size):
                states[k] = step @ states[k - 1]
            return states
        return self._hop(self._mesh[index], offset)

    def _hop(self, states: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """e^{A offset_k} states_k for offsets in [0, h): the binary digits of offset/h pick
        the factors e^{A h 2^-j}; the rest, below h 2^-_HOP_BITS, is a third-order Taylor
        step (its error, |A h 2^-24|^4 / 24, is far below rounding)."""
        states = states.copy()
        fraction = np.clip(offsets / self._mesh_step, 0.0, 1.0 - np.finfo(float).eps)
        for factor in self._halvings:
            fraction = fraction * 2.0
            bit = fraction >= 1.0
            fraction = np.where(bit, fraction - 1.0, fraction)
            if np.any(bit):
                states[bit] = states[bit] @ factor.T
        rest = (fraction * self._mesh_step * 0.5**_HOP_BITS)[:, None]
        first = states @ self._a.T
        second = first @ self._a.T
        hopped: np.ndarray = states + rest * (first + rest / 2.0 * (second + rest / 3.0 * (second @ self._a.T)))
        return hopped

    def _expm_derivatives(self, t: np.ndarray, orders: Sequence[int]) -> np.ndarray:
        flat = np.atleast_1d(t).ravel()
        states = self._states(flat)
        out = []
        for order in orders:
            if order == 0:
                values = states @ self._row0 - self._row0 @ self._b + self._feedthrough
            else:
                values = states @ self._power_row(order)
            out.append(values.reshape(np.shape(t)))
        return np.stack(out)


def family_step_metrics(response: StepResponse, curvature: Sequence[float]) -> StepMetricRows:
    """Metrics of the family y_c(t) = y(t) + c y''(t), one member per entry c of curvature.

    y is the step response of a stable G with G(0) != 0; y_c is then the step
    response of (1 + c s^2) G, so c = 0 gives the metrics of G itself. The family
    shares one grid and one set of modes, so a sweep costs array operations only.
    The grid (_SAMPLES_PER_TIME_CONSTANT samples per shortest time constant; eight, and
    at least 1000, for the state-space fallback, which has no bound of y'' to catch what
    it steps over)
    only brackets the crossings; each is then located on the exact response.
    All values are relative to the final value G(0), shared by the family.
    """
    c = np.asarray(curvature, dtype=float)
    final = response.final_value
    horizon = max(response.horizon(float(np.max(c))), response.horizon(float(np.min(c))))
    # With modes, a bound of |y_c''| catches what the samples step over (_grid_metrics), and
    # a few samples per shortest time constant suffice; without, the grid alone must.
    floor = 0 if response.modal else 1000
    density = _SAMPLES_PER_TIME_CONSTANT if response.modal else 8.0
    samples = int(min(max(density * horizon / response.time_scale(), floor), _MAX_SAMPLES))
    t = np.linspace(0.0, horizon, samples + 1)
    base, curve = response.derivatives(t, (0, 2)) / final
    resolution = max(_TAIL_TOLERANCE, response.accuracy)

    rise, settling, overshoot, peak, peak_time = (np.empty(c.size) for _ in range(5))
    if response.modal:  # the weights of the modes in the derivatives of y that bound those of y_c
        second, third, fourth, fifth = (response.weights * response.poles**k for k in (2, 3, 4, 5))
    chunk = max(1, _CELLS_PER_CHUNK // t.size)
    for start in range(0, c.size, chunk):
        rows = np.arange(start, min(start + chunk, c.size))
        y = base[None, :] + c[rows, None] * curve[None, :]

        def member(s: np.ndarray, subset: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
            """d^order y_c and d^(order+1) y_c at s, relative to the final value."""
            d = response.derivatives(s, (order, order + 1, order + 2, order + 3)) / final
            weight = c[rows[subset]]  # noqa: B023 - called in this iteration
            return d[0] + weight * d[2], d[1] + weight * d[3]

        def curvature_bound(subset: np.ndarray, at: np.ndarray, order: int = 2) -> np.ndarray:
            """sum_i |w_i p_i^k (1 + c p_i^2)| e^{Re p_i t}: |d^k y_c / dt^k| from t = at on (k = order,
            2 or 3), relative to the final value."""
            low, high = (second, fourth) if order == 2 else (third, fifth)
            size = np.abs(np.multiply.outer(c[rows[subset]], high) + low) / abs(final)  # noqa: B023 - called in this iteration
            if at.shape[0] > 1 and at.strides[0] == 0:  # instants shared by the rows: one product
                shared: np.ndarray = size @ np.exp(np.multiply.outer(response.poles.real, at[0]))
                return shared
            bound: np.ndarray = np.sum(size[:, None, :] * np.exp(response.poles.real * at[..., None]), axis=-1)
            return bound

        grid = np.broadcast_to(t, y.shape)
        last = np.full(rows.size, samples)
        (rise[rows], settling[rows], overshoot[rows], peak[rows], peak_time[rows]) = _grid_metrics(
            grid, y, last, member, np.full(rows.size, resolution), curvature_bound if response.modal else None
        )
    return StepMetricRows(rise, settling, overshoot, peak, peak_time)


def _ordered_matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b (a (..., m), b (m, ...)), summed over the short inner axis in one fixed order, so that
    each row of the result depends on its own row of a only. BLAS picks its kernels by the number
    of rows, and that changed the last bits of a row between a streamed block of a sweep and the
    whole sweep."""
    total: np.ndarray = a[..., :1] * b[0]
    for i in range(1, b.shape[0]):
        total = total + a[..., i : i + 1] * b[i]
    return total


def family_peaks(response: StepResponse, weights: np.ndarray, orders: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """max over t >= 0 of |z_r(t)|, z_r = sum_j weights[r, j] y^(orders[j]), per row r, and when.

    y is the modal step response of a stable G (orders >= 1, so that z_r returns to zero);
    z_r is the response of sum_j weights[r, j] s^orders[j] G to a unit step. The rows share
    one grid (_SAMPLES_PER_TIME_CONSTANT per shortest time constant); the extremum beside the largest
    |z| sample is located on the exact response, and a bound of |z''| (`_Chords`, `_pieces`) catches a
    larger one between samples. The grid ends where a bound of |z| has fallen below the peak found.
    """
    if not response.modal:
        raise ValueError("family_peaks needs the modal response")
    weights = np.atleast_2d(np.asarray(weights, dtype=float))
    orders = list(orders)
    poles = response.poles

    def mode_weights(rows: np.ndarray, extra: int) -> np.ndarray:
        """Per listed row and mode, the weight of e^{p_i t} in d^extra z_r / dt^extra."""
        powers = np.stack([poles ** (k + extra) for k in orders])  # (orders, modes)
        return _ordered_matmul(weights[rows], response.weights * powers)

    def member(s: np.ndarray, rows: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
        d = response.derivatives(s, [k + e for e in (order, order + 1) for k in orders])
        w = weights[rows]
        return np.sum(w * d[: len(orders)].T, axis=1), np.sum(w * d[len(orders) :].T, axis=1)

    def envelope(rows: np.ndarray, extra: int, at: np.ndarray) -> np.ndarray:
        """sum_i |weight_i| e^{Re p_i t}: a bound of |d^extra z / dt^extra| from t = at on."""
        size = np.abs(mode_weights(rows, extra))
        if at.shape[0] > 1 and at.strides[0] == 0:  # instants shared by the rows: one product
            return _ordered_matmul(size, np.exp(np.multiply.outer(poles.real, at[0])))
        bound: np.ndarray = np.sum(size[:, None, :] * np.exp(poles.real * at[..., None]), axis=-1)
        return bound

    count = weights.shape[0]
    peak, when = np.full(count, np.nan), np.full(count, np.nan)
    horizon = response.horizon()
    pending = np.arange(count)
    for _ in range(8):  # lengthened where a later peak cannot be excluded
        samples = int(min(_SAMPLES_PER_TIME_CONSTANT * horizon / response.time_scale(), _MAX_SAMPLES))
        t = np.linspace(0.0, horizon, samples + 1)
        basis = response.derivatives(t, orders)  # (orders, samples)
        chunk = max(1, _CELLS_PER_CHUNK // t.size)
        for start in range(0, pending.size, chunk):
            rows = pending[start : start + chunk]
            z = _ordered_matmul(weights[rows], basis)
            grid = np.broadcast_to(t, z.shape)
            top = np.argmax(np.abs(z), axis=1)
            value, instant = np.abs(z[np.arange(rows.size), top]), t[top]

            def bound(subset: np.ndarray, at_: np.ndarray, order: int = 2, rows: np.ndarray = rows) -> np.ndarray:
                return envelope(rows[subset], order, at_)

            def local(
                s: np.ndarray, subset: np.ndarray, order: int, rows: np.ndarray = rows
            ) -> tuple[np.ndarray, np.ndarray]:
                return member(s, rows[subset], order)

            def larger(low: np.ndarray, high: np.ndarray, which: np.ndarray, value: np.ndarray = value) -> np.ndarray:
                outside: np.ndarray = (high >= value[which]) | (low <= -value[which])
                return outside

            # The extremum beside the largest sample, a larger |z| stepped over, or a second extremum
            # beside it, in the pieces (_pieces) of the intervals around the top and of the suspects.
            chords = _Chords(grid, z, bound)
            suspects, k = chords.suspects(np.zeros(rows.size, dtype=int), np.full(rows.size, samples), larger)
            for side, near in ((0, np.nonzero(top < samples)[0]), (-1, np.nonzero(top > 0)[0])):
                suspects, k = np.concatenate((suspects, near)), np.concatenate((k, top[near] + side))
            p_rows, a, b, _, _, monotone = _pieces(suspects, t[k], t[k + 1], local, bound, larger)
            e_rows, _, _, extremum, found = _interval_extrema(p_rows[~monotone], a[~monotone], b[~monotone], local)
            for r, s, v in zip(e_rows, extremum, np.abs(found)):  # extrema only, as in _grid_metrics
                if v > value[r]:
                    value[r], instant[r] = v, s
            peak[rows], when[rows] = value, instant
        # After the horizon |z| is below its envelope there; rows where that may still exceed the peak go on.
        tail = envelope(pending, 0, np.full((pending.size, 1), horizon))[:, 0]
        pending = pending[~(tail <= peak[pending])]
        if pending.size == 0:
            break
        horizon *= 2.0
    peak[pending] = when[pending] = np.nan  # a later peak not excluded: no figure rather than a wrong one
    return peak, when


def uniform_step_metrics(num: Coefficients, den: Coefficients) -> StepMetrics | None:
    """step_metrics on StepResponse and family_step_metrics: one uniform grid over the whole
    horizon (any response, modal or state space)."""
    response = StepResponse(num, den)
    if not response.stable or response.final_value == 0.0:
        return None
    rows = family_step_metrics(response, [0.0])
    overshoot = float(rows.overshoot_pct[0])
    return StepMetrics(
        rise_time_s=float(rows.rise_time[0]),
        settling_time_s=float(rows.settling_time[0]),
        overshoot_pct=overshoot,
        peak=float(rows.peak[0]) * response.final_value,
        peak_time_s=None if overshoot == 0.0 else float(rows.peak_time[0]),
        final_value=response.final_value,
    )
