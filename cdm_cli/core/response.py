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

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

SETTLING_BAND = 0.02
# The response is simulated until a rigorous bound on the transient,
# sum_i |c_i| exp(Re(p_i) t), falls below this fraction of the final value.
_TAIL_TOLERANCE = 1e-7
# The modal expansion is used when its estimated error is below this fraction of the response.
MODAL_TOLERANCE = 1e-8
# Responses the coefficients determine no better than this (relative) are refused.
ACCURACY_LIMIT = 1e-6
_HOP_BITS = 24
_MAX_MESH = 500_000  # mesh states kept: 500k x order floats (200 MB at order 50)
_MAX_SAMPLES = 200_000
_CELLS_PER_CHUNK = 4_000_000


@dataclass(frozen=True)
class StepMetrics:
    """Step metrics of one response; times in the time unit of the model."""

    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float
    peak: float
    peak_time_s: float | None  # None when the response never exceeds its final value
    final_value: float

    def scaled(self, time_factor: float) -> "StepMetrics":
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

    def __init__(self, num: Sequence[float], den: Sequence[float]):
        num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
        den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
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
        from .ratios import is_hurwitz

        self.stable = is_hurwitz(den)  # the computed poles cannot decide it here
        self._build_state_space(den, remainder)
        self.accuracy = self._state_space_error()
        if not self.accuracy <= ACCURACY_LIMIT:
            from ..errors import InfeasibleDesign

            raise InfeasibleDesign(
                f"the step response of this order-{self.order} system cannot be computed reliably in double "
                f"precision: its estimated error is {self.accuracy:.2g} of the final value, above the limit "
                f"{ACCURACY_LIMIT:g}, so no step metrics are given"
            )

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        return self.derivative(t, 0)

    def derivative(self, t: np.ndarray | float, order: int = 1) -> np.ndarray:
        """d^order y / dt^order at t > 0 (order 0: y itself)."""
        return self.derivatives(t, (order,))[0]

    def derivatives(self, t: np.ndarray | float, orders: Sequence[int]) -> np.ndarray:
        """The derivatives of the given orders, stacked, from one evaluation of the modes."""
        t = np.asarray(t, dtype=float)
        if not self._use_modal:
            return self._expm_derivatives(t, orders)
        modes = np.exp(np.multiply.outer(t, self.poles))
        weights = np.stack([self._weights * self.poles**k for k in orders], axis=1)
        values = (modes @ weights).real
        values = np.moveaxis(values, -1, 0)
        return np.stack([v + self.final_value if k == 0 else v for k, v in zip(orders, values)])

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
            distance = max(at_zero / size, float(np.max(np.abs(modal - exact))) / max(size, float(np.max(np.abs(exact)))))
        rounding = 4.0 * np.finfo(float).eps * float(np.sum(np.abs(self._weights))) / size
        error = 10.0 * distance + rounding
        return error if np.isfinite(error) else np.inf

    def _in_scaled_time(self, p: np.ndarray) -> np.ndarray:
        """The coefficients of p(rho s) / |a0 of the denominator|, highest power first,
        formed in logarithms so that rho^i never overflows."""
        powers = np.arange(p.size - 1, -1, -1) * np.log(self._rho)
        with np.errstate(divide="ignore"):
            magnitude = np.exp(np.log(np.abs(p)) + powers - np.log(abs(self._a0)))
        return np.sign(p) * magnitude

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
        c[n - remainder.size:] = self._in_scaled_time(remainder) / scaled[0]
        balanced, (scaling, _) = matrix_balance(companion, permute=False, separate=True)
        self._a, self._b = self._rho * np.ascontiguousarray(balanced), b / scaling
        self._c = self._rho * c * scaling
        self._row0 = solve(self._a.T, self._c)  # c A^-1
        self._rows = {1: self._c}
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
            from ..errors import InfeasibleDesign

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
        return states + rest * (first + rest / 2.0 * (second + rest / 3.0 * (second @ self._a.T)))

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


def _refine_rows(f_and_slope: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
                 lo: np.ndarray, hi: np.ndarray, iterations: int = 60) -> np.ndarray:
    """Per row, the root of f in [lo, hi], where f changes sign.

    Newton steps on the exact f and f', kept inside a bracket that shrinks
    every step; a step that would leave the bracket is replaced by bisection.
    Stops when every row has converged to a few ulps (usually 4-6 steps).
    """
    f_lo, _ = f_and_slope(lo)
    x = 0.5 * (lo + hi)
    for _ in range(iterations):
        f, slope = f_and_slope(x)
        same = np.sign(f) == np.sign(f_lo)
        lo, f_lo, hi = np.where(same, x, lo), np.where(same, f, f_lo), np.where(same, hi, x)
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = x - f / slope
        following = np.where((newton >= lo) & (newton <= hi), newton, 0.5 * (lo + hi))
        converged = np.all(np.abs(following - x) <= 4 * np.finfo(float).eps * np.maximum(np.abs(x), 1e-300))
        x = following
        if converged:
            break
    return x


def family_step_metrics(response: StepResponse, curvature: Sequence[float]) -> StepMetricRows:
    """Metrics of the family y_c(t) = y(t) + c y''(t), one member per entry c of curvature.

    y is the step response of a stable G with G(0) != 0; y_c is then the step
    response of (1 + c s^2) G, so c = 0 gives the metrics of G itself. The family
    shares one grid and one set of modes, so a sweep costs array operations only.
    The grid (eight samples per shortest time constant, at least 1000) only
    brackets the crossings; each is then located on the exact response.
    All values are relative to the final value G(0), shared by the family.
    """
    c = np.asarray(curvature, dtype=float)
    final = response.final_value
    horizon = max(response.horizon(float(np.max(c))), response.horizon(float(np.min(c))))
    samples = int(min(max(8.0 * horizon / response.time_scale(), 1000), _MAX_SAMPLES))
    t = np.linspace(0.0, horizon, samples + 1)
    base, curve = response.derivatives(t, (0, 2)) / final
    resolution = max(_TAIL_TOLERANCE, response.accuracy)

    def member(s: np.ndarray, rows: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
        """d^order y_c and d^(order+1) y_c at s, relative to the final value."""
        d = response.derivatives(s, (order, order + 1, order + 2, order + 3)) / final
        return d[0] + c[rows] * d[2], d[1] + c[rows] * d[3]

    rise, settling, overshoot, peak, peak_time = (np.empty(c.size) for _ in range(5))
    chunk = max(1, _CELLS_PER_CHUNK // t.size)
    for start in range(0, c.size, chunk):
        rows = np.arange(start, min(start + chunk, c.size))
        at = np.arange(rows.size)
        y = base[None, :] + c[rows, None] * curve[None, :]

        def crossing(level: float) -> np.ndarray:
            index = np.argmax(y >= level, axis=1)
            reached = y[at, index] >= level

            def f(s):
                value, slope = member(s, rows, 0)
                return value - level, slope

            found = _refine_rows(f, t[np.maximum(index - 1, 0)], t[index])
            return np.where(reached, np.where(index == 0, t[0], found), np.nan)

        rise[rows] = crossing(0.9) - crossing(0.1)

        outside = np.abs(y - 1.0) > SETTLING_BAND
        last = y.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1)

        def band_edge(s):
            value, slope = member(s, rows, 0)
            side = np.sign(value - 1.0)
            return side * (value - 1.0) - SETTLING_BAND, side * slope

        edge = _refine_rows(band_edge, t[last], t[np.minimum(last + 1, samples)])
        settling[rows] = np.where(outside.any(axis=1), edge, 0.0)

        top = np.argmax(y, axis=1)
        lo, hi = t[np.maximum(top - 1, 0)], t[np.minimum(top + 1, samples)]
        slope_lo, slope_hi = member(lo, rows, 1)[0], member(hi, rows, 1)[0]
        bracketed = (top > 0) & (top < samples) & (np.sign(slope_lo) != np.sign(slope_hi))
        when = np.where(bracketed, _refine_rows(lambda s: member(s, rows, 1), lo, hi), t[top])
        highest = np.maximum(member(when, rows, 0)[0], y[at, top])
        # Beyond the horizon the transient is below _TAIL_TOLERANCE, so an excess smaller
        # than that, or than the response's own accuracy, is below the resolution and counts as none.
        excess = np.where(highest - 1.0 > resolution, highest - 1.0, 0.0)
        peak[rows] = highest
        overshoot[rows] = excess * 100.0
        peak_time[rows] = np.where(excess > 0, when, np.nan)
    return StepMetricRows(rise, settling, overshoot, peak, peak_time)


def step_metrics(num: Sequence[float], den: Sequence[float]) -> StepMetrics | None:
    """Rise time, 2 % settling time and overshoot of the step response of num/den.

    Returns None when the system is not asymptotically stable (no final value).
    """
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


def step_samples(num: Sequence[float], den: Sequence[float], end: float | None = None,
                 points: int = 800) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) of the exact step response on a uniform grid, for pictures.

    The default end is 1.5 times the 2 % settling time (the horizon if it never settles).
    """
    response = StepResponse(num, den)
    if end is None:
        metrics = step_metrics(num, den)
        end = response.horizon() if metrics is None or metrics.settling_time_s == 0 else 1.5 * metrics.settling_time_s
    t = np.linspace(0.0, end, points)
    return t, response(t)
