"""Step responses of rational transfer functions, and their metrics.

Why not ``control.step_response`` + ``control.step_info``: step_info reads the
crossings off the sample grid with no interpolation, its default horizon can
end before the response settles, and a sampled simulation of high-order
polynomials with spread coefficients loses accuracy. Here the response is
evaluated in closed form at any instant, so every crossing is located to
machine precision by bisection on the exact response; the sample grid only
brackets them. Importing python-control would also cost ~1 s of start-up.

Definitions (stated in the README and ``--help``):
  rise time      first crossing of 90 % of the final value minus first crossing of 10 %;
  settling time  the last instant at which |y - y_final| = 2 % of |y_final|;
  overshoot      (max y - y_final) / |y_final| in percent, 0 if y never exceeds y_final.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

SETTLING_BAND = 0.02
# The response is simulated until the rigorous bound on the transient,
# sum_i |c_i| exp(Re(p_i) t), falls below this fraction of the final value.
_TAIL_TOLERANCE = 1e-7
_MAX_SAMPLES = 200_000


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


class StepResponse:
    """The exact step response y(t) of num/den, callable at any instants.

    With distinct poles p_i the partial fractions give
        y(t) = G(0) + d + sum_i c_i exp(p_i t),  c_i = r_i / p_i,  r_i = rem(p_i)/den'(p_i),
    where d is the direct feed-through. Near-repeated poles make the residues
    cancel badly; then the augmented matrix exponential of a balanced
    companion realization is used instead (exact for a step input).
    """

    def __init__(self, num: Sequence[float], den: Sequence[float]):
        num = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
        den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
        if den.size < 2:
            raise ValueError("the denominator must have degree >= 1")
        if num.size > den.size:
            raise ValueError("the transfer function must be proper")
        self.num, self.den = num, den
        self.poles = np.roots(den)
        if np.any(np.abs(self.poles) == 0.0):
            raise ValueError("a pole at s = 0: the step response has no final value")
        self.final_value = float(np.polyval(num, 0.0) / np.polyval(den, 0.0))
        self.stable = bool(np.all(self.poles.real < 0))
        feedthrough, remainder = np.polydiv(num, den) if num.size == den.size else (np.zeros(1), num)
        self._feedthrough = float(feedthrough[-1]) if num.size == den.size else 0.0
        residues = np.polyval(remainder, self.poles) / np.polyval(np.polyder(den), self.poles)
        self._modal_weights = residues / self.poles
        scale = max(abs(self.final_value), abs(self._feedthrough), 1e-300)
        self._use_modal = bool(np.max(np.abs(self._modal_weights)) < 1e6 * scale)
        if not self._use_modal:
            self._build_state_space(remainder)

    # -- evaluation ---------------------------------------------------------
    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if self._use_modal:
            modes = np.exp(np.multiply.outer(t, self.poles))
            return self.final_value + (modes @ self._modal_weights).real
        return self._expm_response(t)

    def derivative(self, t: np.ndarray | float) -> np.ndarray:
        """dy/dt, the impulse response (used to locate the peak)."""
        t = np.asarray(t, dtype=float)
        if self._use_modal:
            modes = np.exp(np.multiply.outer(t, self.poles))
            return (modes @ (self._modal_weights * self.poles)).real
        step = 1e-7 * max(self.time_scale(), 1e-12)
        return (self._expm_response(t + step) - self._expm_response(t - step)) / (2 * step)

    def time_scale(self) -> float:
        """1 / |fastest pole|: the shortest time constant of the system."""
        return 1.0 / float(np.max(np.abs(self.poles)))

    def horizon(self) -> float:
        """The instant after which the transient is below _TAIL_TOLERANCE of the final value.

        Taken from the poles and mode weights of the system itself, never a default.
        """
        decay = -self.poles.real
        weights = np.abs(self._modal_weights)
        target = _TAIL_TOLERANCE * max(abs(self.final_value), 1e-300) / len(weights)
        times = np.log(np.maximum(weights, target) / target) / decay
        return float(max(np.max(times), 10.0 * self.time_scale()))

    # -- fallback: exact step response by the matrix exponential ------------
    def _build_state_space(self, remainder: np.ndarray) -> None:
        from scipy.linalg import matrix_balance

        n = self.den.size - 1
        monic = self.den / self.den[0]
        companion = np.zeros((n, n))
        companion[0, :] = -monic[1:]
        companion[1:, :-1] = np.eye(n - 1)
        b = np.zeros(n)
        b[0] = 1.0
        c = np.zeros(n)
        c[n - remainder.size:] = remainder / self.den[0]
        balanced, (scaling, _) = matrix_balance(companion, permute=False, separate=True)
        self._a = balanced
        self._b = b / scaling
        self._c = c * scaling

    def _expm_response(self, t: np.ndarray) -> np.ndarray:
        from scipy.linalg import expm

        n = self._a.shape[0]
        augmented = np.zeros((n + 1, n + 1))
        augmented[:n, :n] = self._a
        augmented[:n, n] = self._b
        flat = np.atleast_1d(t).ravel()
        out = np.empty(flat.size)
        for k, tk in enumerate(flat):
            out[k] = self._c @ expm(augmented * tk)[:n, n]
        return (out + self._feedthrough).reshape(np.shape(t))


def _bisect(f: Callable[[np.ndarray], np.ndarray], lo: float, hi: float, iterations: int = 60) -> float:
    """A root of f in [lo, hi], where f(lo) and f(hi) differ in sign."""
    f_lo = f(np.array(lo))
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        f_mid = f(np.array(mid))
        if np.sign(f_mid) == np.sign(f_lo):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _first_crossing(response: StepResponse, t: np.ndarray, y: np.ndarray, level: float) -> float:
    index = int(np.argmax(y >= level))
    if y[index] < level:
        return float("nan")
    if index == 0:
        return float(t[0])
    return _bisect(lambda s: response(s) / response.final_value - level, t[index - 1], t[index])


def step_metrics(num: Sequence[float], den: Sequence[float]) -> StepMetrics | None:
    """Rise time, 2 % settling time and overshoot of the step response of num/den.

    Returns None when the system is not asymptotically stable (no final value).
    """
    response = StepResponse(num, den)
    if not response.stable or response.final_value == 0.0:
        return None
    horizon = response.horizon()
    step = min(response.time_scale() / 20.0, horizon / 2000.0)
    samples = int(min(max(horizon / step, 2000), _MAX_SAMPLES))
    t = np.linspace(0.0, horizon, samples + 1)
    y = response(t) / response.final_value

    rise_time = _first_crossing(response, t, y, 0.9) - _first_crossing(response, t, y, 0.1)

    outside = np.nonzero(np.abs(y - 1.0) > SETTLING_BAND)[0]
    if outside.size == 0:
        settling_time = 0.0
    else:
        last = int(outside[-1])
        settling_time = _bisect(
            lambda s: np.abs(response(s) / response.final_value - 1.0) - SETTLING_BAND,
            t[last], t[min(last + 1, samples)],
        )

    peak_index = int(np.argmax(y))
    peak_time = float(t[peak_index])
    if 0 < peak_index < samples:
        slope = response.derivative(t[peak_index - 1 : peak_index + 2]) / response.final_value
        lo, hi = (peak_index - 1, peak_index) if slope[1] < 0 else (peak_index, peak_index + 1)
        if np.sign(response.derivative(t[lo])) != np.sign(response.derivative(t[hi])):
            peak_time = _bisect(lambda s: response.derivative(s), t[lo], t[hi])
    peak = max(float(response(peak_time) / response.final_value), float(y[peak_index]))
    overshoot = max(peak - 1.0, 0.0) * 100.0
    return StepMetrics(
        rise_time_s=float(rise_time),
        settling_time_s=float(settling_time),
        overshoot_pct=float(overshoot),
        peak=peak * response.final_value,
        peak_time_s=peak_time if overshoot > 0 else None,
        final_value=response.final_value,
    )
