"""Randomized cross-checks of the step-metric engine against independent references.

References (none uses the engine's poles, weights, grids or refinement):
  * scipy.signal.step of the transfer function (the zero-order-hold solution of its
    state-space realization, exact for a step) on a fine grid of uniform pieces, each
    continued from the last state of the one before by scipy.signal.lsim; crossings are
    located by scipy.optimize.brentq and peaks by scipy.optimize.minimize_scalar (bounded)
    on the step response at the single instant (the zero-order-hold
    matrix exponential of scipy.signal.lsim, by scipy.linalg.expm), around the fine samples;
  * for the staircase cases, the closed form of their step response (below), sampled with
    numpy and refined by scipy.optimize.brentq.

Staircase: the impulse response e^{-a t} (1 + beta cos t), beta = 1 + eps slightly above 1,
is that of 1/(s + a) + beta (s + a)/((s + a)^2 + 1), whose step response is
    y(t) = (1 - e^{-a t})/a + beta (e^{-a t}(sin t - a cos t) + a)/(a^2 + 1).
It rises in stairs: near t = (2k + 1) pi, y' dips below zero for a time 2 sqrt(2 eps)/1
only, so y makes a tiny bump (a local maximum and minimum close together). With a chosen
so that the bump straddles 10 %, 90 % or 98 % of the final value, y crosses that level three
times within about one sample interval of the engine's grid (1/4 time constant).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal
from scipy.linalg import expm
from scipy.optimize import brentq, minimize_scalar

from cdm_cli.core.drive.sweep import load_step_peaks, sweep_mipd
from cdm_cli.core.drive.twomass import TwoMassPlant
from cdm_cli.core.response import StepResponse, family_peaks, family_step_metrics, step_metrics, step_metrics_rows

REL = 1e-7
BAND = 0.02


# -- the scipy.signal reference ----------------------------------------------------------
class Reference:
    """Step response of num/den by scipy.signal, relative to its final value (or absolute when
    the final value is 0, as for the derivative families)."""

    def __init__(self, num, den, scale=None):
        self.system = signal.lti(num, den).to_ss()
        final = np.polyval(num, 0.0) / np.polyval(den, 0.0)
        self.scale = scale if scale is not None else final
        poles = np.roots(den)  # only to choose the fine grid and its end, never for values
        self.fast, self.slow = float(np.max(np.abs(poles))), float(np.min(-poles.real))

        n = self.system.A.shape[0]
        self._block = np.zeros((n + 1, n + 1))
        self._block[:n, :n], self._block[:n, n] = self.system.A, self.system.B[:, 0]

    def at(self, s: float) -> float:
        """y(s): the state e^{A s}-integral of B from the matrix exponential of [[A, B], [0, 0]] s, as
        scipy.signal.step / lsim form it (zero-order hold of a unit step, exact)."""
        state = expm(self._block * s)[:-1, -1]
        return float(self.system.C[0] @ state + self.system.D[0, 0]) / self.scale

    def fine(self, end: float, per_time_constant: int = 40, cap: int = 20_000):
        """Samples on pieces [0, 40/fast], then decades up to end, each ~per_time_constant samples
        per time constant of the fastest mode that can still matter there."""
        edges = [0.0, min(40.0 / self.fast, end)]
        while edges[-1] < end:
            edges.append(min(edges[-1] * 10.0, end))
        ts, ys, state = [], [], None
        for a, b in zip(edges[:-1], edges[1:]):
            rate = self.fast if a == 0.0 else max(min(self.fast, 40.0 / a), 1.0 / (b - a))
            n = int(min(max((b - a) * rate * per_time_constant, 200), cap))
            t = np.linspace(a, b, n + 1)
            _, y, x = signal.lsim(self.system, np.ones(t.size), t - a, X0=state)
            state = x[-1]
            ts.append(t[:-1] if b < end else t)
            ys.append((y[:-1] if b < end else y) / self.scale)
        return np.concatenate(ts), np.concatenate(ys)

    def extrema(self, t, y, near=None):
        """(instant, value) of the local extrema of the samples, refined by minimize_scalar; with
        near, only those whose sample is within 1e-3 of it in |value| (the candidates for a peak)."""
        d = np.diff(y)
        turns = np.nonzero(np.sign(d[:-1]) * np.sign(d[1:]) < 0)[0] + 1
        if near is not None:
            turns = turns[np.abs(y[turns]) >= near - 1e-3 * abs(near)]
        out = []
        for i in turns:
            sign = 1.0 if d[i - 1] > 0 else -1.0
            best = minimize_scalar(
                lambda s, sign=sign: -sign * self.at(s),
                bounds=(t[i - 1], t[i + 1]),
                method="bounded",
                options={"xatol": 1e-13 * max(t[i], 1e-300)},
            )
            out.append((float(best.x), max(sign * y[i], -best.fun) * sign))
        return out

    def metrics(self, end: float):
        t, y = self.fine(end)
        ext = self.extrema(t, y, near=float(np.max(y)))

        def first(level):
            i = int(np.argmax(y >= level))
            return brentq(lambda s: self.at(s) - level, t[i - 1], t[i], xtol=1e-15, rtol=1e-15)

        outside = np.nonzero(np.abs(y - 1.0) > BAND)[0]
        i = outside[-1]
        settling = brentq(lambda s: abs(self.at(s) - 1.0) - BAND, t[i], t[i + 1], xtol=1e-15, rtol=1e-15)
        peak, when = float(np.max(y)), float(t[np.argmax(y)])
        for s, v in ext:
            if v > peak:
                peak, when = v, s
        return dict(
            rise=first(0.9) - first(0.1),
            settling=settling,
            overshoot=100.0 * (peak - 1.0) if peak - 1.0 > 1e-7 else 0.0,
            peak=peak,
            peak_time=when,
        )


def relative(ours, ref):
    return abs(ours - ref) / abs(ref) if ref != 0 else abs(ours)


def compare(metrics, ref, overshoot_floor=1e-5):
    """Rise, settling, overshoot and (with an overshoot above the floor, where the peak is not
    a matter of the resolution) peak and peak time, to REL."""
    ours = dict(
        rise=metrics.rise_time_s,
        settling=metrics.settling_time_s,
        overshoot=metrics.overshoot_pct,
        peak=metrics.peak / metrics.final_value,
        peak_time=metrics.peak_time_s,
    )
    errors = {k: relative(ours[k], ref[k]) for k in ("rise", "settling")}
    if ref["overshoot"] > overshoot_floor:
        errors.update({k: relative(ours[k], ref[k]) for k in ("overshoot", "peak", "peak_time")})
    else:
        errors["overshoot"] = abs(ours["overshoot"] - ref["overshoot"]) / 100.0  # absolute, as a fraction
    return errors


# -- random systems ------------------------------------------------------------------------
KINDS = ("plain", "light", "spread", "repeated", "undershoot")


def random_system(rng, kind):
    """Real poles and pairs (zeta 0.01-0.1 for 'light'), time constants 0.1-10 (1e-2-1e2 for
    'spread'), near-repeated real poles (relative gap 1e-4-1e-2), zeros in either half plane
    (right half for 'undershoot'); orders 2-8, strictly proper, final value of either sign."""
    order = int(rng.integers(2, 9))
    span = 2.0 if kind == "spread" else 1.0
    poles = []
    while len(poles) < order:
        tc = 10 ** rng.uniform(-span, span)
        if len(poles) <= order - 2 and rng.random() < 0.5:
            zeta = rng.uniform(0.01, 0.1) if kind == "light" else rng.uniform(0.05, 0.9)
            p = complex(-zeta / tc, np.sqrt(1 - zeta**2) / tc)
            poles += [p, p.conjugate()]
        else:
            poles.append(-1.0 / tc)
            if kind == "repeated" and len(poles) < order:
                poles.append(poles[-1] * (1 + 10 ** rng.uniform(-4, -2)))
    zeros = []
    for _ in range(int(rng.integers(0, order))):
        r = 10 ** rng.uniform(-1, 1)
        zeros.append(r if kind == "undershoot" or rng.random() < 0.3 else -r)
    den = np.real(np.poly(poles))
    num = np.real(np.poly(zeros)) if zeros else np.array([1.0])
    num = num * den[-1] / num[-1] * (1.0 if rng.random() < 0.8 else -2.5)
    return num, den, poles


def end_of(poles):
    """An instant after which every transient is below 1e-12: 28 slowest time constants + margin."""
    return 30.0 / float(np.min(-np.real(poles)))


CASES = [(kind, seed) for seed in range(2) for kind in KINDS]


@pytest.mark.parametrize("kind,seed", CASES)
def test_random_systems_agree_with_scipy(kind, seed):
    """step_metrics of random stable systems against scipy.signal (see the module docstring)."""
    rng = np.random.default_rng(1000 * seed + KINDS.index(kind))
    num, den, poles = random_system(rng, kind)
    ref = Reference(num, den).metrics(end_of(poles))
    errors = compare(step_metrics(num, den), ref)
    assert max(errors.values()) < REL, (num.tolist(), den.tolist(), errors)


def test_the_rows_engine_gives_the_metrics_of_one_system_at_a_time():
    """step_metrics_rows over a stack of random systems of mixed orders equals step_metrics of each
    (chunking by grid length and the two passes must not mix rows); reference: step_metrics."""
    rng = np.random.default_rng(7)
    systems = [random_system(rng, KINDS[k % len(KINDS)])[:2] for k in range(40)]
    rows = step_metrics_rows([n for n, _ in systems], [d for _, d in systems])
    for (num, den), got in zip(systems, rows):
        one = step_metrics(num, den)
        for a, b in (
            (got.rise_time_s, one.rise_time_s),
            (got.settling_time_s, one.settling_time_s),
            (got.overshoot_pct, one.overshoot_pct),
            (got.peak, one.peak),
        ):
            assert a == pytest.approx(b, rel=1e-12, abs=1e-300)  # not always bit for bit: ~1e-15 apart


@pytest.mark.parametrize("zeta", [0.02])
def test_lightly_damped_pair_with_a_slow_real_pole(zeta):
    """Many overshoots, the highest not the first: scipy.signal reference."""
    poles = [complex(-zeta, np.sqrt(1 - zeta**2)), complex(-zeta, -np.sqrt(1 - zeta**2)), -0.05]
    den = np.real(np.poly(poles))
    num = np.array([den[-1] * 0.5, den[-1]])  # zero at -2
    ref = Reference(num, den).metrics(end_of(poles))
    errors = compare(step_metrics(num, den), ref)
    assert max(errors.values()) < REL, errors


def test_tiny_late_overshoot_is_measured():
    """1/(s^2 + 2 zeta s + 1) with zeta such that the overshoot exp(-pi zeta / sqrt(1 - zeta^2)) is
    3e-6 of the final value (3e-4 %), its peak at pi / sqrt(1 - zeta^2) ~ 14.5, long after the rise;
    scipy.signal reference. The peak time of so flat a maximum is determined to ~1e-5 only (by
    either side), so it is compared to 1e-4."""
    zeta = brentq(lambda z: np.exp(-np.pi * z / np.sqrt(1 - z * z)) - 3e-6, 0.5, 0.999)
    den = np.array([1.0, 2.0 * zeta, 1.0])
    ref = Reference([1.0], den).metrics(end_of(np.roots(den)))
    m = step_metrics([1.0], den)
    assert ref["overshoot"] == pytest.approx(3e-4, rel=1e-6)
    assert relative(m.overshoot_pct, ref["overshoot"]) < 1e-6  # 1e-6 of 3e-6: the peak to 3e-12
    assert relative(m.peak, ref["peak"]) < REL
    assert relative(m.peak_time_s, ref["peak_time"]) < 1e-4
    assert relative(m.rise_time_s, ref["rise"]) < REL and relative(m.settling_time_s, ref["settling"]) < REL


# -- families ------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(2))
def test_family_step_metrics_agree_with_scipy(seed):
    """y_c = y + c y'' is the step response of (1 + c s^2) G; reference scipy.signal of that."""
    rng = np.random.default_rng(50 + seed)
    num, den, poles = random_system(rng, "plain")
    while den.size - num.size < 3:  # relative degree 3 or more: y_c(0+) = 0
        num, den, poles = random_system(rng, "plain")
    response = StepResponse(num, den)
    curvature = rng.uniform(-0.06, 0.06, 2) * np.min(np.abs(poles)) ** -2
    rows = family_step_metrics(response, curvature)
    for j, c in enumerate(curvature):
        ref = Reference(np.polymul([c, 0.0, 1.0], num), den).metrics(end_of(poles))
        over = rows.overshoot_pct[j]
        assert relative(rows.rise_time[j], ref["rise"]) < REL
        assert relative(rows.settling_time[j], ref["settling"]) < REL
        if ref["overshoot"] > 1e-5:
            assert relative(over, ref["overshoot"]) < REL and relative(rows.peak_time[j], ref["peak_time"]) < REL
        else:
            assert abs(over - ref["overshoot"]) < 1e-5


@pytest.mark.parametrize("seed", range(3))
def test_family_peaks_agree_with_scipy(seed):
    """max |sum_j w_j y^(o_j)| is the peak of |step response| of sum_j w_j s^o_j G; reference
    scipy.signal on a fine grid, refined by minimize_scalar around every local extremum."""
    rng = np.random.default_rng(90 + seed)
    num, den, poles = random_system(rng, ("plain", "light", "undershoot")[seed])
    while den.size - num.size < 3:
        num, den, poles = random_system(rng, ("plain", "light", "undershoot")[seed])
    response = StepResponse(num, den)
    orders = (1, 2, 3)
    weights = rng.normal(size=(3, 3)) * np.min(np.abs(poles)) ** -np.array(orders, dtype=float)
    peak, when = family_peaks(response, weights, orders)
    for r in range(weights.shape[0]):
        combo = np.polyadd(
            np.polyadd(weights[r, 0] * np.array([1.0, 0.0]), weights[r, 1] * np.array([1.0, 0.0, 0.0])),
            weights[r, 2] * np.array([1.0, 0.0, 0.0, 0.0]),
        )
        ref = Reference(np.polymul(combo, num), den, scale=1.0)
        t, z = ref.fine(end_of(poles))
        best = float(np.max(np.abs(z)))
        for _, v in ref.extrema(t, z, near=best):
            best = max(best, abs(v))
        assert relative(peak[r], best) < REL, (r, peak[r], best)


@pytest.mark.parametrize("seed", range(2))
def test_load_step_peaks_on_random_ratios(seed):
    """load_step_peaks against scipy.signal.step of -s M / ((1 - q) P) (see tests/core/drive/test_load_step_peaks.py),
    random gamma sets; reference refined by minimize_scalar around every local extremum."""
    rng = np.random.default_rng(300 + seed)
    gamma = tuple(float(g) for g in rng.uniform([2.0, 1.8, 1.8, 1.8], [3.5, 3.0, 3.0, 3.0]))
    qs = np.sort(rng.uniform(0.3, 0.95, 3))
    result = sweep_mipd(TwoMassPlant.from_q(qs), gamma)
    peaks = load_step_peaks(result)
    checked = 0
    for i, q in enumerate(qs):
        if not (result.feasible[i] and result.stable[i]):
            continue
        Kp, Ki, Kd, Td = (float(getattr(result.gains, k)[i]) for k in ("Kp", "Ki", "Kd", "Td"))
        P = [q * Td, q + Kd, Td + Kp, 1 + Kd + Ki, Kp, Ki]
        M = [q * Td, q + Kd, (1 - q) * Td + Kp, 1 - q + Ki]
        ref = Reference(-np.array(M + [0.0]) / (1 - q), P, scale=1.0)
        t, z = ref.fine(end_of(np.roots(P)))
        best = float(np.max(np.abs(z)))
        best = max([best] + [abs(v) for _, v in ref.extrema(t, z, near=best)])
        assert relative(peaks[i], best) < REL, (gamma, q, peaks[i], best)
        checked += 1
    assert checked > 0


# -- staircases: a level crossed three times within one sample interval --------------------
def staircase(eps, level, k):
    """num, den and a of the staircase (module docstring) whose y at (2k + 1) pi is `level` of the final value."""
    beta = 1.0 + eps

    def y_rel(a, t):
        return ((1 - np.exp(-a * t)) / a + beta * (np.exp(-a * t) * (np.sin(t) - a * np.cos(t)) + a) / (a * a + 1)) / (
            1 / a + beta * a / (a * a + 1)
        )

    a = brentq(lambda a: y_rel(a, (2 * k + 1) * np.pi) - level, 1e-3, 5.0, xtol=1e-15)
    num = np.array([1 + beta, 2 * a * (1 + beta), (1 + beta) * a * a + 1.0])
    den = np.polymul([1.0, a], [1.0, 2 * a, a * a + 1.0])
    return num, den, (lambda t: y_rel(a, t)), a


def closed_form_metrics(y, a):
    t = np.linspace(0.0, 60.0 / a, 600_001)
    v = y(t)

    def first(level):
        i = int(np.argmax(v >= level))
        return brentq(lambda s: y(s) - level, t[i - 1], t[i], xtol=1e-15, rtol=1e-15)

    i = np.nonzero(np.abs(v - 1.0) > BAND)[0][-1]
    settling = brentq(lambda s: abs(y(s) - 1.0) - BAND, t[i], t[i + 1], xtol=1e-15, rtol=1e-15)
    return first(0.9) - first(0.1), settling


STAIRS_HIT = [
    # (eps, level, k): the engine already gets these right (one crossing per grid interval)
    (1e-3, 0.9, 0),
    (2e-2, 0.1, 0),
    (1e-2, 0.98, 1),
]
STAIRS_MISSED = [
    # 90 %: samples 14, 15 of the grid bracket all three crossings; the refinement keeps the last one
    (0.0017993152895699328, 0.9, 0),
    # 10 %: the bump lies in an earlier interval whose two samples are below 10 % and y' > 0 at both
    # ends, so _interval_extrema sees no turning point and drops the suspect interval
    (0.0030173296672130890, 0.1, 0),
    # 98 %: the last band exit (a dip below 98 % after the band is entered) is stepped over
    (0.0015148625015784910, 0.98, 1),
    (0.00046237995093236894, 0.98, 2),
]


@pytest.mark.parametrize("eps,level,k", STAIRS_HIT)
def test_staircase_crossings_found(eps, level, k):
    """Staircases whose bumps the grid resolves; reference: the closed form + brentq (module docstring)."""
    num, den, y, a = staircase(eps, level, k)
    rise, settling = closed_form_metrics(y, a)
    m = step_metrics(num, den)
    assert relative(m.rise_time_s, rise) < REL and relative(m.settling_time_s, settling) < REL


@pytest.mark.parametrize("eps,level,k", STAIRS_MISSED)
def test_staircase_crossings_stepped_over(eps, level, k):
    """A level crossed three times between two grid samples: the first crossing (rise) or the last
    band exit (settling) must be the one refined (the engine had kept another, 0.4-7 % off); the
    reference is the closed form + brentq (module docstring)."""
    num, den, y, a = staircase(eps, level, k)
    rise, settling = closed_form_metrics(y, a)
    m = step_metrics(num, den)
    assert relative(m.rise_time_s, rise) < REL and relative(m.settling_time_s, settling) < REL
