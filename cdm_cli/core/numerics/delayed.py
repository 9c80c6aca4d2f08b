"""Margins of a loop with an exact delay, L(s) = N(s)/D(s) e^{-s T}, under unit negative feedback.

The closed-loop characteristic function is the quasi-polynomial Q(s) = D(s) + N(s) e^{-s T}: with
T > 0 it has infinitely many roots, and no polynomial (nor its CDM ratios) describes it.

The delay does not change |L|, so the |L| = 1 crossings are the polynomial ones of the rational
part (core.numerics.margins, exact); the phase there is arg(N/D) - w T. Everything else is
found on the exact L(jw) on a dense grid followed by refinement:
  * the grid runs from 1e-3 of the smallest pole, zero or 1/T to beyond ten
    times the largest of them and of the |L| = 1 crossings, until |L| < 0.01,
    200 points per decade, refined until the phase of L and of Q moves less
    than 0.1 rad between neighbours (a jump of pi at a jw-axis pole or zero
    of N/D excepted);
  * phase crossings: the phase arg(N/D) (summed over the poles and zeros, so it
    is continuous) minus w T crosses an odd multiple of pi; each bracket is
    bisected to 1e-13 relative. Beyond the grid |L| only falls and the phase
    only decreases, so the next crossing there has the largest |L| of all
    later ones and is the only one solved for; gain margins above 1e6 are
    reported as unbounded;
  * Ms and Mt: the largest grid value, polished by zooms on finer grids (core/numerics/zoom.py)
    between the neighbours (S -> 1 and T -> 0 at w -> infinity: L is strictly proper);
  * stability: the argument principle on F(s) = Q(s)/(s + 1)^n, n = deg D,
    which has no poles in the right half plane and tends to 1 on its large
    semicircle (deg N < n). The number of closed-loop roots with Re s >= 0 is
        Z = (n pi/2 - [arg Q(j inf) - arg Q(0)]) / pi,
    the phase change of Q being unwrapped on the grid; beyond it |L| < 1, so
    1 + L winds no more and the tail is arg D's, exact from its roots. A Z that is not within
    0.05 of an integer is an internal error. The tests cross-check Z against
    a high-order Pade approximant and the closed form of k e^{-sT}/s;
  * the delay margin: the extra delay on top of T that a stable loop takes, from the phase
    margins at the crossings (core.numerics.margins.delay_margin_rows).
A biproper N/D with a delay is of neutral type (infinitely many roots approach a vertical line)
and is refused. With T = 0 the loop is rational and `delayed_margins` is margins.loop_margins.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ...errors import InfeasibleDesign, VerificationError
from .arrays import Coefficients, ComplexArray, FloatArray
from .margins import Margins, delay_margin_rows, loop_margins
from .zoom import zoom_maximum

GAIN_FLOOR = 1e-6  # gain margins above 1/GAIN_FLOOR are reported as unbounded
PHASE_STEP = 0.1  # rad between neighbouring grid points
PER_DECADE = 200
MAX_GRID = 2_000_000


def trim(p: Coefficients | float) -> FloatArray:
    """p without its leading zeros ([0.] for the zero polynomial)."""
    q: FloatArray = np.atleast_1d(np.asarray(p, dtype=np.float64))
    nonzero = np.flatnonzero(q)
    return q[nonzero[0] :] if nonzero.size else np.array([0.0])


class DelayedLoop:
    """L(jw) = N(jw)/D(jw) e^{-jwT} with a continuous phase."""

    def __init__(self, numerator: FloatArray, denominator: FloatArray, delay: float):
        self.num, self.den, self.delay = numerator, denominator, delay
        self.zeros: ComplexArray = np.roots(numerator).astype(np.complex128)
        self.poles: ComplexArray = np.roots(denominator).astype(np.complex128)
        self.gain = float(numerator[0] / denominator[0])

    def value(self, w: FloatArray | float) -> ComplexArray:
        s = 1j * np.asarray(w, dtype=np.float64)
        out: ComplexArray = np.polyval(self.num, s) / np.polyval(self.den, s) * np.exp(-s * self.delay)
        return out

    def phase(self, w: FloatArray) -> FloatArray:
        """arg L(jw) as a sum of factor angles minus w T: continuous except at jw-axis roots."""
        x = np.asarray(w, dtype=np.float64)[..., None]

        def angles(roots: ComplexArray) -> FloatArray | float:
            return np.sum(np.arctan2(x - roots.imag, -roots.real), axis=-1) if roots.size else 0.0

        base = 0.0 if self.gain > 0 else math.pi
        out: FloatArray = base + angles(self.zeros) - angles(self.poles) - x[..., 0] * self.delay
        return out

    def characteristic(self, w: FloatArray) -> ComplexArray:
        """Q(jw) = D(jw) + N(jw) e^{-jwT}."""
        s = 1j * np.asarray(w, dtype=np.float64)
        out: ComplexArray = np.polyval(self.den, s) + np.polyval(self.num, s) * np.exp(-s * self.delay)
        return out


def _grid(loop: DelayedLoop, crossings: tuple[float, ...]) -> FloatArray:
    """0, then a geometric grid refined to phase steps below 0.1 rad, up to a frequency beyond
    every pole, zero and |L| = 1 crossing where |L| < 0.01 (from there on |L| only falls)."""
    magnitudes = np.abs(np.concatenate((loop.zeros, loop.poles)))
    magnitudes = magnitudes[magnitudes > 0]
    scale = [1.0 / loop.delay] if loop.delay > 0 else []
    marks = np.concatenate((magnitudes, scale, crossings))
    low = 1e-3 * float(np.min(marks)) if marks.size else 1e-3
    high = 10.0 * float(np.max(np.concatenate((marks, [low * 1e3]))))
    for _ in range(60):
        if abs(loop.value(high)) < 1e-2:
            break
        high *= 2.0
    else:
        raise VerificationError("internal check failed: |L(jw)| does not fall at high frequency")
    roots = np.concatenate((loop.zeros, loop.poles))
    on_axis = np.abs(roots.imag[np.abs(roots.real) <= 1e-9 * np.abs(roots)])
    w: FloatArray = np.geomspace(low, high, int(PER_DECADE * math.log10(high / low)) + 2)
    for _ in range(6):
        phase = loop.phase(w)
        q_phase = np.unwrap(np.angle(loop.characteristic(w)))
        jump = np.maximum(np.abs(np.diff(phase)), np.abs(np.diff(q_phase)))
        # A jw-axis pole or zero of N/D jumps the phase by pi: no grid resolves that, none needs to.
        straddles = np.zeros(jump.size, bool)
        for x in on_axis:
            straddles |= (w[:-1] < x) & (x <= w[1:])
        coarse = (jump > PHASE_STEP) & ~straddles
        if not coarse.any():
            break
        extra = np.minimum(np.ceil(jump[coarse] / PHASE_STEP), 1000).astype(int)
        if w.size + extra.sum() > MAX_GRID:
            raise InfeasibleDesign(
                f"the delay spans too many periods of the loop's dynamics: resolving its phase "
                f"would take more than {MAX_GRID} frequencies"
            )
        w = np.unique(np.concatenate((w, _inserted(w[:-1][coarse], w[1:][coarse], extra))))
    return np.concatenate(([0.0], w))


def _inserted(starts: FloatArray, stops: FloatArray, counts: np.ndarray) -> FloatArray:
    """counts[i] points evenly spaced strictly inside each (starts[i], stops[i]), in one array
    (a linspace per interval costs seconds when a delay needs a million frequencies)."""
    interval = np.repeat(np.arange(counts.size), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    share = (np.arange(interval.size) - first + 1) / (counts[interval] + 1)
    inserted: FloatArray = starts[interval] + share * (stops[interval] - starts[interval])
    return inserted


def resolvable_rows(largest_pole: FloatArray, delay: float, roots: int) -> np.ndarray:
    """Whether `delayed_margins` can resolve the phase of L_r e^{-s delay}, one entry per loop.

    largest_pole: the largest |pole| of each L_r; roots: deg N_r + deg D_r (an upper bound will do).
    The grid of _grid runs to at least ten times the largest pole with phase steps of at most
    PHASE_STEP. Over [0, w] the delay turns the phase by w delay and the poles and zeros of L_r
    by at most pi each, so the grid needs at least (10 |p|max delay - pi roots) / PHASE_STEP
    frequencies; where that is over MAX_GRID the margins cannot be computed (False).
    """
    turn = 10.0 * np.asarray(largest_pole, dtype=float) * delay - math.pi * roots
    resolvable: np.ndarray = turn / PHASE_STEP <= MAX_GRID
    return resolvable


def bisect(f: Callable[[FloatArray], FloatArray], lo: FloatArray, hi: FloatArray, iterations: int = 60) -> FloatArray:
    """Roots of f between lo and hi (elementwise, f changing sign in each bracket), to 1e-13 relative."""
    f_lo = f(lo)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        f_mid = f(mid)
        same = np.sign(f_mid) == np.sign(f_lo)
        lo, f_lo, hi = np.where(same, mid, lo), np.where(same, f_mid, f_lo), np.where(same, hi, mid)
        if np.all(hi - lo <= 1e-13 * hi):
            break
    out: FloatArray = 0.5 * (lo + hi)
    return out


def _peak(values_of: Callable[[FloatArray], FloatArray], w: FloatArray) -> tuple[float, float]:
    values = values_of(w)
    k = int(np.argmax(values))
    if k == 0 or k == w.size - 1:
        return float(values[k]), float(w[k])
    best, where = zoom_maximum(values_of, float(w[k - 1]), float(w[k + 1]))
    return (best, where) if best > values[k] else (float(values[k]), float(w[k]))


def _closed_loop_unstable_roots(loop: DelayedLoop, w: FloatArray) -> int:
    n = loop.den.size - 1
    q = loop.characteristic(w)
    scale = np.abs(np.polyval(loop.den, 1j * w)) + np.abs(np.polyval(loop.num, 1j * w))
    if np.min(np.abs(q) / scale) < 1e-12:
        return 1  # a root on the jw axis: not asymptotically stable
    change = float(np.sum(np.diff(np.unwrap(np.angle(q)))))
    high = float(w[-1])
    roots = loop.poles
    change += float(np.sum(math.pi / 2 - np.arctan2(high - roots.imag, -roots.real)))
    change -= float(np.angle(1.0 + loop.value(high)))  # |L| < 1 beyond: 1 + L winds no more
    count = (n * math.pi / 2 - change) / math.pi
    if abs(count - round(count)) > 0.05:
        raise VerificationError(
            f"internal check failed: the Nyquist count of the delayed loop is {count:.3f}, not an integer"
        )
    return int(round(count))


def _phase_crossings(loop: DelayedLoop, w: FloatArray) -> FloatArray:
    """Every w > 0 with arg L(jw) an odd multiple of pi (module docstring): each grid bracket bisected,
    and with a delay the next crossing beyond the grid."""
    phase = loop.phase(w[1:])
    index = np.floor((phase + math.pi) / (2 * math.pi))
    change = np.nonzero(np.diff(index) != 0)[0]
    lo, hi = w[1:][change], w[1:][change + 1]
    level = (2 * np.maximum(index[change], index[change + 1]) - 1) * math.pi
    found = bisect(lambda x: loop.phase(x) - level, lo.copy(), hi.copy()) if change.size else np.array([])
    genuine = np.abs(loop.phase(found) - level) < 1e-6 if found.size else np.array([], bool)
    found = found[genuine]
    if loop.delay > 0:
        # Beyond the grid |L| only falls and the phase only decreases: the next odd multiple of
        # pi below the last grid phase gives the largest |L| of all later crossings.
        top = np.array([w[-1]])
        level_next = (2 * np.floor((loop.phase(top)[0] + math.pi) / (2 * math.pi)) - 1) * math.pi
        span = float(w[-1])
        while loop.phase(top + span)[0] > level_next:
            span *= 2.0
        last = bisect(lambda x: loop.phase(x) - level_next, top, top + span)
        found = np.concatenate((found, last))
    return found


def delayed_margins(
    numerator: Coefficients, denominator: Coefficients, delay: float, force_grid: bool = False
) -> Margins:
    """Margins of L = N/D e^{-s delay} (module docstring); closed_loop_poles are given
    only for the rational loop. force_grid uses the grid method with delay = 0 too (tests)."""
    num, den = trim(numerator), trim(denominator)
    if delay == 0.0 and not force_grid:
        return loop_margins(num, den)
    if num.size >= den.size:
        raise InfeasibleDesign(
            "the loop is biproper (deg num = deg den), so with the delay it is of neutral type and its "
            "margins are not computed"
        )
    loop = DelayedLoop(num, den, delay)
    crossings = loop_margins(num, den).gain_crossings_rad_s
    pms = tuple(float((np.degrees(loop.phase(np.array([w]))[0]) + 360.0) % 360.0 - 180.0) for w in crossings)
    best = int(np.argmin(np.abs(pms))) if pms else None
    w = _grid(loop, crossings)
    stable = _closed_loop_unstable_roots(loop, w) == 0
    found = _phase_crossings(loop, w)
    gains = 1.0 / np.abs(loop.value(found)) if found.size else np.array([])
    above, below = gains > 1.0, gains < 1.0
    gm = float(np.min(gains[above])) if above.any() else math.inf
    w_gm = float(found[above][np.argmin(gains[above])]) if above.any() else None
    if gm > 1.0 / GAIN_FLOOR:
        gm, w_gm = math.inf, None
    gm_lower = float(np.max(gains[below])) if below.any() else None
    w_gm_lower = float(found[below][np.argmax(gains[below])]) if below.any() else None

    def s_mag(x: FloatArray) -> FloatArray:
        out: FloatArray = 1.0 / np.abs(1.0 + loop.value(x))
        return out

    def t_mag(x: FloatArray) -> FloatArray:
        value = loop.value(x)
        out: FloatArray = np.abs(value / (1.0 + value))
        return out

    ms, w_ms = _peak(s_mag, w[1:])
    mt, w_mt = _peak(t_mag, w[1:])
    # w = 0 is a candidate too: e^0 = 1, so S(0) = D(0)/(D(0) + N(0)), T(0) = N(0)/(D(0) + N(0)).
    closed_at_zero = abs(den[-1] + num[-1])
    if closed_at_zero > 0:
        s_zero, t_zero = abs(den[-1]) / closed_at_zero, abs(num[-1]) / closed_at_zero
        ms, w_ms = (s_zero, 0.0) if s_zero > ms else (ms, w_ms)
        mt, w_mt = (t_zero, 0.0) if t_zero > mt else (mt, w_mt)
    if ms < 1.0:
        ms, w_ms = 1.0, math.inf  # |S| -> 1 at w -> infinity
    dm, w_dm = delay_margin_rows(np.array([crossings]), np.array([pms]), np.array([stable]))
    return Margins(
        phase_margin_deg=pms[best] if best is not None else None,
        phase_margin_frequency_rad_s=crossings[best] if best is not None else None,
        gain_crossings_rad_s=tuple(crossings),
        phase_margins_deg=pms,
        gain_margin=(gm if stable else None),
        gain_margin_lower=(gm_lower if stable else None),
        gain_margin_frequency_rad_s=(w_gm if stable else None),
        gain_margin_lower_frequency_rad_s=(w_gm_lower if stable else None),
        ms=ms,
        ms_frequency_rad_s=w_ms,
        mt=mt,
        mt_frequency_rad_s=w_mt,
        stable=bool(stable),
        closed_loop_poles=(),
        delay_margin=float(dm[0]),
        delay_margin_frequency_rad_s=None if np.isnan(w_dm[0]) else float(w_dm[0]),
    )
