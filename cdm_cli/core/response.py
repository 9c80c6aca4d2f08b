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


def uniform_modes(poles: np.ndarray, step: float, count: int) -> np.ndarray:
    """e^{p_i k step} for k = 0 .. count-1 (rows) and every pole (columns), as products
    e^{p (j m + i) step} = e^{p j m step} e^{p i step} of two tables of about sqrt(count) rows:
    a few hundred exponentials instead of count of them, each entry within two roundings of the
    direct one. The step-response samples of long uniform grids cost their exponentials."""
    m = max(1, int(np.ceil(np.sqrt(count))))
    fine = np.exp(np.multiply.outer(np.arange(m) * step, poles))  # e^{p i step}, i < m
    coarse = np.exp(np.multiply.outer(np.arange((count + m - 1) // m) * (m * step), poles))  # e^{p j m step}
    return (coarse[:, None, :] * fine[None, :, :]).reshape(-1, poles.size)[:count]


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


def _refine_rows(f_and_slope: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
                 lo: np.ndarray, hi: np.ndarray, iterations: int = 60) -> np.ndarray:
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
    x = 0.5 * (lo + hi)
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


def _interval_extrema(rows: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                      member: Callable[[np.ndarray, np.ndarray, int], tuple[np.ndarray, np.ndarray]]):
    """The extrema of y inside the intervals [lo, hi] of the listed rows where y' changes sign:
    (rows, lo, hi, instant, value) of each."""
    turning = np.sign(member(lo, rows, 1)[0]) != np.sign(member(hi, rows, 1)[0])
    rows, lo, hi = rows[turning], lo[turning], hi[turning]
    extremum = _refine_rows(lambda s, which: member(s, rows[which], 1), lo, hi)
    return rows, lo, hi, extremum, member(extremum, rows, 0)[0]


_SPLIT_LEVELS = 16  # halvings of a suspect interval at most: its chord slack falls by 4^16, 4e9


def _pieces(rows: np.ndarray, lo: np.ndarray, hi: np.ndarray,
            member: Callable[[np.ndarray, np.ndarray, int], tuple[np.ndarray, np.ndarray]],
            curvature_bound: Callable[[np.ndarray, np.ndarray], np.ndarray],
            keep: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]):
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
    return tuple(np.concatenate(parts) for parts in zip(*found))


class _Chords:
    """Where y may reach a value between two samples that neither sample shows.

    On a sample interval of width h, y departs from its chord by at most h^2/8 max|y''|.
    The grid is cut into a few segments; per segment the range of its samples, widened by
    that slack with a bound of |y''| from the segment's start on (the bound only decreases
    with t), says whether any of its intervals can be suspect. Only the intervals of suspect
    segments are looked at one by one, with the bound from their own start.
    """

    def __init__(self, t: np.ndarray, y: np.ndarray,
                 curvature_bound: Callable[[np.ndarray, np.ndarray], np.ndarray], segments: int = 32):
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

    def suspects(self, first: np.ndarray, stop: np.ndarray,
                 reaches: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """(rows, k) of the intervals first[r] <= k < stop[r] on which y may take a value that
        reaches(low, high, rows) accepts, y staying within [low, high] there."""
        starts = self.starts[None, :]
        overlap = (starts + self.step > first[:, None]) & (starts < stop[:, None])
        rows, segment = np.nonzero(overlap & reaches(self.low - self.slack, self.high + self.slack,
                                                     np.arange(self.y.shape[0])[:, None]))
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


def _grid_metrics(t: np.ndarray, y: np.ndarray, last: np.ndarray,
                  member: Callable[[np.ndarray, np.ndarray, int], tuple[np.ndarray, np.ndarray]],
                  resolution: np.ndarray,
                  curvature_bound: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None) -> tuple[np.ndarray, ...]:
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
    count = y.shape[0]
    at = np.arange(count)
    chords = _Chords(t, y, curvature_bound) if curvature_bound is not None and y.shape[1] > 1 else None

    def refine(f, rows: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        return _refine_rows(lambda s, which: f(s, rows[which]), lo[rows], hi[rows])

    def crossing(level: float) -> np.ndarray:
        index = np.argmax(y >= level, axis=1)
        reached = y[at, index] >= level
        out = np.where(reached, t[at, 0], np.nan)
        inside = np.nonzero(reached & (index > 0))[0]

        def f(s, rows):
            value, slope = member(s, rows, 0)
            return value - level, slope

        if chords is None:
            out[inside] = refine(f, inside, t[at, np.maximum(index - 1, 0)], t[at, index])
            return out
        # The first crossing lies in the interval that brackets the first sample at or above the
        # level, or in an earlier one that the chord bound cannot clear: resolve them all into pieces.
        before = np.where(reached, index - 1, last)
        rows, k = chords.suspects(np.zeros(count, dtype=int), before, lambda low, high, rows: high >= level)
        rows, k = np.concatenate((rows, inside)), np.concatenate((k, index[inside] - 1))
        rows, a, b, y_a, y_b, monotone = _pieces(rows, t[rows, k], t[rows, k + 1], member, curvature_bound,
                                                 lambda low, high, rows: high >= level)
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

    rise = crossing(0.9) - crossing(0.1)

    outside = np.abs(y - 1.0) > SETTLING_BAND
    edge_index = y.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1)
    leaves = outside.any(axis=1)
    settling = np.zeros(count)
    # A row still outside the band at its last sample has nothing to bracket (lo = hi).
    edge_index = np.minimum(edge_index, last)

    def band_edge(s, rows):
        value, slope = member(s, rows, 0)
        side = np.sign(value - 1.0)
        return side * (value - 1.0) - SETTLING_BAND, side * slope

    lo_edge, hi_edge = t[at, edge_index], t[at, np.minimum(edge_index + 1, last)]
    ends = np.nonzero(leaves)[0]
    if chords is None:
        settling[ends] = refine(band_edge, ends, lo_edge, hi_edge)
    else:
        settling = _last_exits(chords, t, last, edge_index, ends, member, curvature_bound, band_edge)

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
    when[peaked] = refine(lambda s, rows: member(s, rows, 1), peaked, lo, hi)
    highest = y[at, top].copy()
    if peaked.size:
        highest[peaked] = np.maximum(member(when[peaked], peaked, 0)[0], highest[peaked])
    if chords is not None:
        # A higher peak stepped over, between samples below the one found, or a second extremum
        # beside it. Below the resolution above the final value it would change no overshoot,
        # and the peak by less.
        threshold = np.maximum(highest, 1.0 + resolution)
        rows, k = chords.suspects(np.zeros(count, dtype=int), last,
                                  lambda low, high, rows: high >= threshold[rows])
        around = np.nonzero(top < last)[0]
        rows, k = np.concatenate((rows, around)), np.concatenate((k, top[around]))
        around = np.nonzero(top > 0)[0]
        rows, k = np.concatenate((rows, around)), np.concatenate((k, top[around] - 1))
        rows, a, b, _, _, monotone = _pieces(rows, t[rows, k], t[rows, k + 1], member, curvature_bound,
                                             lambda low, high, rows: high >= threshold[rows])
        # A peak is an extremum, inside a piece that is not monotone (a split point where y' = 0
        # makes the pieces beside it not monotone); the ends of the pieces are no candidates, or
        # rounding at a flat top would move the peak time.
        e_rows, _, _, extremum, value = _interval_extrema(rows[~monotone], a[~monotone], b[~monotone], member)
        for r, instant, v in zip(e_rows, extremum, value):
            if v > threshold[r] and v > highest[r]:
                highest[r], when[r] = v, instant
    # Beyond the horizon the transient is below _TAIL_TOLERANCE, so an excess smaller
    # than that, or than the response's own accuracy, is below the resolution and counts as none.
    excess = np.where(highest - 1.0 > resolution, highest - 1.0, 0.0)
    return rise, settling, excess * 100.0, highest, np.where(excess > 0, when, np.nan)


def _last_exits(chords: _Chords, t, last, edge_index, ends, member, curvature_bound, band_edge) -> np.ndarray:
    """Per row, the last exit from the settling band (see _grid_metrics): in the interval after the
    last sample outside the band, or in a later one that the chord bound cannot clear, resolved into
    pieces; 0 for a row that never leaves, and its last instant for one still outside there."""
    count = edge_index.size
    settling = np.zeros(count)
    outside_at_end = ends[edge_index[ends] >= last[ends]]
    settling[outside_at_end] = t[outside_at_end, last[outside_at_end]]
    brackets = ends[edge_index[ends] < last[ends]]

    def leaves(low, high, rows):
        return (high >= 1.0 + SETTLING_BAND) | (low <= 1.0 - SETTLING_BAND)

    # After the last sample outside the band; from the start where no sample is outside (a
    # biproper response may start inside the band and leave it between two samples).
    after = np.zeros(count, dtype=int)
    after[ends] = edge_index[ends] + 1
    rows, k = chords.suspects(after, last, leaves)
    rows, k = np.concatenate((rows, brackets)), np.concatenate((k, edge_index[brackets]))
    rows, a, b, y_a, y_b, monotone = _pieces(rows, t[rows, k], t[rows, k + 1], member, curvature_bound, leaves)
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
            weight = c[rows[subset]]
            return d[0] + weight * d[2], d[1] + weight * d[3]

        def curvature_bound(subset: np.ndarray, at: np.ndarray, order: int = 2) -> np.ndarray:
            """sum_i |w_i p_i^k (1 + c p_i^2)| e^{Re p_i t}: |d^k y_c / dt^k| from t = at on (k = order,
            2 or 3), relative to the final value."""
            low, high = (second, fourth) if order == 2 else (third, fifth)
            size = np.abs(np.multiply.outer(c[rows[subset]], high) + low) / abs(final)
            if at.shape[0] > 1 and at.strides[0] == 0:  # instants shared by the rows: one product
                return size @ np.exp(np.multiply.outer(response.poles.real, at[0]))
            return np.sum(size[:, None, :] * np.exp(response.poles.real * at[..., None]), axis=-1)

        grid = np.broadcast_to(t, y.shape)
        last = np.full(rows.size, samples)
        (rise[rows], settling[rows], overshoot[rows], peak[rows],
         peak_time[rows]) = _grid_metrics(grid, y, last, member, np.full(rows.size, resolution),
                                          curvature_bound if response.modal else None)
    return StepMetricRows(rise, settling, overshoot, peak, peak_time)


def _ordered_matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b (a (..., m), b (m, ...)), summed over the short inner axis in one fixed order, so that
    each row of the result depends on its own row of a only. BLAS picks its kernels by the number
    of rows, and that changed the last bits of a row between a streamed block of a sweep and the
    whole sweep."""
    total = a[..., :1] * b[0]
    for i in range(1, b.shape[0]):
        total = total + a[..., i:i + 1] * b[i]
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
        return np.sum(w * d[: len(orders)].T, axis=1), np.sum(w * d[len(orders):].T, axis=1)

    def envelope(rows: np.ndarray, extra: int, at: np.ndarray) -> np.ndarray:
        """sum_i |weight_i| e^{Re p_i t}: a bound of |d^extra z / dt^extra| from t = at on."""
        size = np.abs(mode_weights(rows, extra))
        if at.shape[0] > 1 and at.strides[0] == 0:  # instants shared by the rows: one product
            return _ordered_matmul(size, np.exp(np.multiply.outer(poles.real, at[0])))
        return np.sum(size[:, None, :] * np.exp(poles.real * at[..., None]), axis=-1)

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
            rows = pending[start:start + chunk]
            z = _ordered_matmul(weights[rows], basis)
            grid = np.broadcast_to(t, z.shape)
            top = np.argmax(np.abs(z), axis=1)
            value, instant = np.abs(z[np.arange(rows.size), top]), t[top]

            def bound(subset: np.ndarray, at_: np.ndarray, order: int = 2, rows: np.ndarray = rows) -> np.ndarray:
                return envelope(rows[subset], order, at_)

            def local(s: np.ndarray, subset: np.ndarray, order: int, rows: np.ndarray = rows):
                return member(s, rows[subset], order)

            def larger(low, high, which, value=value):
                return (high >= value[which]) | (low <= -value[which])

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


def step_metrics(num: Sequence[float], den: Sequence[float]) -> StepMetrics | None:
    """Rise time, 2 % settling time and overshoot of the step response of num/den.

    Returns None when the system is not asymptotically stable (no final value).
    The modal responses go through step_metrics_rows; the others through
    uniform_step_metrics, on the state-space fallback of StepResponse.
    """
    return step_metrics_rows([num], [den])[0]


def uniform_step_metrics(num: Sequence[float], den: Sequence[float]) -> StepMetrics | None:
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


class _ModalRows:
    """The modal step responses of a stack of strictly proper num/den of one degree, the
    same arithmetic as StepResponse row by row: poles from np.roots' companion matrix of
    den(rho s), residues, weights, the modal error estimate and the horizon."""

    def __init__(self, num: np.ndarray, den: np.ndarray):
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
        self.poles = rho[:, None] * np.linalg.eigvals(companion)
        self.final_value = num[:, -1] / a0
        derivative = den[:, :-1] * np.arange(order, 0, -1)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            self.residues = _horner(num, self.poles) / _horner(derivative, self.poles)
            self.weights = self.residues / self.poles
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
            distance = np.maximum(at_zero / size, np.max(np.abs(modal - exact), axis=1)
                                  / np.maximum(size, np.max(np.abs(exact), axis=1)))
            rounding = 4.0 * np.finfo(float).eps * np.sum(np.abs(self.weights), axis=1) / size
            error = 10.0 * distance + rounding
        return np.where(cancel | ~np.isfinite(error), np.inf, error)

    def fade_times(self) -> np.ndarray:
        """Per row and mode, the instant after which |w_i e^{p_i t}| stays below
        _TAIL_TOLERANCE / order of the final value (the terms of StepResponse.horizon)."""
        target = _TAIL_TOLERANCE * np.maximum(np.abs(self.final_value), 1e-300)
        per_mode = (target / self.order)[:, None]
        return np.log(np.maximum(np.abs(self.weights), per_mode) / per_mode) / -self.poles.real

    def horizon(self) -> np.ndarray:
        """StepResponse.horizon() row by row (modal case, no curvature)."""
        return np.maximum(np.max(self.fade_times(), axis=1), 10.0 * self.time_scale())

    def time_scale(self) -> np.ndarray:
        return 1.0 / np.max(np.abs(self.poles), axis=1)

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
        return np.maximum(hi, 10.0 * self.time_scale()[rows])

    def derivatives(self, rows: np.ndarray, t: np.ndarray, order: int, count: int = 1):
        """d^order y / dt^order of the listed rows at t (rows, ...), relative to the final value;
        with count > 1 a list of the derivatives order .. order + count - 1, from one set of modes."""
        poles = self.poles[rows]
        shape = (rows.size,) + (1,) * (t.ndim - 1) + (self.order,)
        modes = np.exp(t[..., None] * poles.reshape(shape))
        final = self.final_value[rows].reshape(shape[:-1])
        out = []
        for k in range(order, order + count):
            weights = (self.weights[rows] * poles**k).reshape(shape[:1] + (1,) * (t.ndim - 1) + shape[-1:] + (1,))
            values = np.matmul(modes[..., None, :], weights)[..., 0, 0].real  # sum over the modes
            out.append(values / final + (1.0 if k == 0 else 0.0))
        return out[0] if count == 1 else out


def _horner(c: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Row k of c (highest power first) at every entry of row k of x, as np.polyval."""
    result = np.zeros(x.shape, dtype=np.result_type(x, c))
    for j in range(c.shape[1]):
        result = result * x + c[:, j: j + 1]
    return result


def step_metrics_rows(nums: Sequence[Sequence[float]], dens: Sequence[Sequence[float]]) -> list[StepMetrics | None]:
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
    for (width, _), members in groups.items():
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


def _graded_pieces(modal: _ModalRows, rows: np.ndarray, horizon: np.ndarray):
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


def _graded_grids(begins: np.ndarray, ends: np.ndarray, pieces: np.ndarray, horizon: np.ndarray):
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


def _rows_metrics(modal: _ModalRows, rows: np.ndarray) -> list[StepMetrics]:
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
        second[3][np.isin(again, flat)] = np.maximum(second[3][np.isin(again, flat)],
                                                      modal.derivatives(rows[flat], ends, 0))
    for values, part in ((first, np.arange(rows.size)), (second, again)):
        for j, p in enumerate(part):
            final = float(modal.final_value[rows[p]])
            overshoot = float(values[2][j])
            results[p] = StepMetrics(
                rise_time_s=float(values[0][j]), settling_time_s=float(values[1][j]), overshoot_pct=overshoot,
                peak=float(values[3][j]) * final, peak_time_s=None if overshoot == 0.0 else float(values[4][j]),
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
        y = modal.derivatives(chunk, t, 0)

        def member(s: np.ndarray, subset: np.ndarray, order_: int) -> tuple[np.ndarray, np.ndarray]:
            which = chunk[subset]
            value, slope = modal.derivatives(which, s, order_, 2)
            return value, slope

        def curvature_bound(subset: np.ndarray, at: np.ndarray, order: int = 2) -> np.ndarray:
            which = chunk[subset]
            size = np.abs(self_weights[which] * modal.poles[which] ** order) / np.abs(modal.final_value[which])[:, None]
            return np.sum(size[:, None, :] * np.exp(modal.poles[which].real[:, None, :] * at[..., None]), axis=-1)

        resolution = np.maximum(_TAIL_TOLERANCE, modal.accuracy[chunk])
        for target, values in zip(out, _grid_metrics(t, y, last, member, resolution, curvature_bound)):
            target[part] = values
        start = stop
    return out
