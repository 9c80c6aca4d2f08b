"""The designed controller on the drive as built: the loop with damping, torque lag and delay.

The speed controllers here all have the two-degree-of-freedom form
    u = [ki (r - y)/s + kr r - (kp + kd s) y] / (Td s + 1),
which is paper 000's m-IPD (kr = 0), its I-PD (Td = 0) and IP (kd = Td = 0),
and the bandwidth-tuned PI (kd = Td = 0, kr = kt). As polynomials,
    a(s) = s (Td s + 1),  b_r(s) = kr s + ki,  b_y(s) = kd s^2 + kp s + ki.
The plant is core.drive.as_built.DrivePlant: motor speed N_d(s) / (D(s) (T s + 1)) per
torque command, with the measurement e^{-s T_m}. The loop is
    L(s) = L_r(s) e^{-s T_m},   L_r = b_y N_d / (a D (T s + 1)),
and the closed-loop characteristic function is the quasi-polynomial
    Q(s) = a D (T s + 1) + b_y N_d e^{-s T_m}.

Margins with the exact delay (`delayed_margins`). The delay does not change
|L|, so the |L| = 1 crossings are the polynomial ones of the rational part
(core.numerics.margins, exact); the phase there is arg L_r - w T_m. Everything else is
found on the exact L(jw) on a dense grid followed by refinement:
  * the grid runs from 1e-3 of the smallest pole, zero or 1/T_m to beyond ten
    times the largest of them and of the |L| = 1 crossings, until |L| < 0.01,
    200 points per decade, refined until the phase of L and of Q moves less
    than 0.1 rad between neighbours (a jump of pi at a jw-axis pole or zero
    of L_r excepted);
  * phase crossings: the phase arg L_r (summed over the poles and zeros, so it
    is continuous) minus w T_m crosses an odd multiple of pi; each bracket is
    bisected to 1e-13 relative. Beyond the grid |L| only falls and the phase
    only decreases, so the next crossing there has the largest |L| of all
    later ones and is the only one solved for; gain margins above 1e6 are
    reported as unbounded;
  * Ms and Mt: the largest grid value, polished by zooms on finer grids (core/numerics/zoom.py)
    between the neighbours (S -> 1 and T -> 0 at w -> infinity: L is strictly proper);
  * stability: the argument principle on F(s) = Q(s)/(s + 1)^n, n = deg a D (T s + 1),
    which has no poles in the right half plane and tends to 1 on its large
    semicircle (deg b_y N_d < n). The number of closed-loop roots with Re s >= 0 is
        Z = (n pi/2 - [arg Q(j inf) - arg Q(0)]) / pi,
    the phase change of Q being unwrapped on the grid; beyond it |L| < 1, so
    1 + L winds no more and the tail is arg D_r's, exact from its roots. A Z that is not within
    0.05 of an integer is an internal error. The tests cross-check Z against
    a high-order Pade approximant and the closed form of k e^{-sT}/s.
With T_m = 0 the loop is rational and `delayed_margins` is core.numerics.margins.loop_margins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import InfeasibleDesign, VerificationError
from ..numerics.margins import Margins, delay_margin_rows, loop_margins, loop_margins_rows
from ..numerics.zoom import zoom_maximum
from .as_built import DrivePlant

_GAIN_FLOOR = 1e-6  # gain margins above 1/_GAIN_FLOOR are reported as unbounded
_PHASE_STEP = 0.1  # rad between neighbouring grid points
_PER_DECADE = 200
_MAX_GRID = 2_000_000


@dataclass(frozen=True)
class SpeedController:
    """u = [ki (r - y)/s + kr r - (kp + kd s) y] / (Td s + 1), physical units (module docstring)."""

    ki: float
    kp: float
    kd: float = 0.0
    Td: float = 0.0
    kr: float = 0.0

    @classmethod
    def from_gains(cls, gains) -> SpeedController:
        """Paper 000's m-IPD (and I-PD, IP) from its physical gains (15)-(18)."""
        return cls(ki=float(gains.Ki), kp=float(gains.Kp), kd=float(gains.Kd), Td=float(gains.Td))

    def denominator(self) -> np.ndarray:
        return np.array([self.Td, 1.0, 0.0]) if self.Td > 0 else np.array([1.0, 0.0])

    def reference_numerator(self) -> np.ndarray:
        return np.array([self.kr, self.ki])

    def feedback_numerator(self) -> np.ndarray:
        return np.array([self.kd, self.kp, self.ki])


def _trim(p) -> np.ndarray:
    """p without its leading zeros ([0.] for the zero polynomial)."""
    p = np.atleast_1d(np.asarray(p, dtype=float))
    nonzero = np.flatnonzero(p)
    return p[nonzero[0] :] if nonzero.size else np.array([0.0])


def _mul(a, b) -> np.ndarray:
    """The product of two polynomials, highest power first: np.polymul's values without its poly1d
    objects, which cost more than the product when a vary builds thousands of loops."""
    return np.convolve(np.atleast_1d(np.asarray(a, dtype=float)), np.atleast_1d(np.asarray(b, dtype=float)))


def loop_polynomials(plant: DrivePlant, controller: SpeedController) -> tuple[np.ndarray, np.ndarray]:
    """(N_r, D_r) of the rational part of the loop, highest power first: L = N_r/D_r e^{-s T_m}."""
    numerator = _mul(controller.feedback_numerator(), plant.torque_numerators()["drive"])
    denominator = _mul(_mul(controller.denominator(), plant.denominator()), plant.torque_lag())
    return _trim(numerator), _trim(denominator)


@dataclass(frozen=True)
class ClosedLoop:
    """The delay-free closed loop as transfer functions over one characteristic polynomial."""

    characteristic: np.ndarray  # a D (T s + 1) + b_y N_d
    reference: dict  # {"load", "drive"}: numerators of r -> speed
    load_torque: dict  # {"load", "drive"}: numerators of T_L -> speed


def closed_loop(plant: DrivePlant, controller: SpeedController) -> ClosedLoop:
    """Transfer functions of the loop without delay.

    With u = (b_r r - b_y w_m)/a and the plant of core.drive.as_built,
        w_x / r   = b_r N_x / Phi,                   Phi = a D lag + b_y N_d,
        w_m / T_L = M_d a lag / Phi,
        w_l / T_L = (M_l a lag - s b_y) / Phi,
    the last by the identity M_l N_d - N_l M_d = -s D(s) of the damped two-mass mechanics.
    """
    numerator, denominator = loop_polynomials(plant, controller)
    phi = _trim(np.polyadd(denominator, numerator))
    torque = plant.torque_numerators()
    load = plant.load_torque_numerators()
    a_lag = _mul(controller.denominator(), plant.torque_lag())
    reference = {k: _trim(_mul(controller.reference_numerator(), torque[k])) for k in ("load", "drive")}
    disturbance = {
        "drive": _trim(_mul(load["drive"], a_lag)),
        "load": _trim(np.polysub(_mul(load["load"], a_lag), _mul([1.0, 0.0], controller.feedback_numerator()))),
    }
    return ClosedLoop(phi, reference, disturbance)


# -- margins with the exact delay ------------------------------------------------------
class _Loop:
    """L(jw) = N_r(jw)/D_r(jw) e^{-jwT} with a continuous phase."""

    def __init__(self, numerator: np.ndarray, denominator: np.ndarray, delay: float):
        self.num, self.den, self.delay = numerator, denominator, delay
        self.zeros, self.poles = np.roots(numerator), np.roots(denominator)
        self.gain = numerator[0] / denominator[0]

    def value(self, w: np.ndarray) -> np.ndarray:
        s = 1j * np.asarray(w, dtype=float)
        return np.polyval(self.num, s) / np.polyval(self.den, s) * np.exp(-s * self.delay)

    def phase(self, w: np.ndarray) -> np.ndarray:
        """arg L(jw) as a sum of factor angles minus w T: continuous except at jw-axis roots."""
        w = np.asarray(w, dtype=float)[..., None]

        def angles(roots):
            return np.sum(np.arctan2(w - roots.imag, -roots.real), axis=-1) if roots.size else 0.0

        base = 0.0 if self.gain > 0 else math.pi
        return base + angles(self.zeros) - angles(self.poles) - w[..., 0] * self.delay

    def characteristic(self, w: np.ndarray) -> np.ndarray:
        """Q(jw) = D_r(jw) + N_r(jw) e^{-jwT}."""
        s = 1j * np.asarray(w, dtype=float)
        return np.polyval(self.den, s) + np.polyval(self.num, s) * np.exp(-s * self.delay)


def _grid(loop: _Loop, crossings: tuple[float, ...]) -> np.ndarray:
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
    w = np.geomspace(low, high, int(_PER_DECADE * math.log10(high / low)) + 2)
    for _ in range(6):
        phase = loop.phase(w)
        q_phase = np.unwrap(np.angle(loop.characteristic(w)))
        jump = np.maximum(np.abs(np.diff(phase)), np.abs(np.diff(q_phase)))
        # A jw-axis pole or zero of L_r jumps the phase by pi: no grid resolves that, none needs to.
        straddles = np.zeros(jump.size, bool)
        for x in on_axis:
            straddles |= (w[:-1] < x) & (x <= w[1:])
        coarse = (jump > _PHASE_STEP) & ~straddles
        if not coarse.any():
            break
        extra = np.minimum(np.ceil(jump[coarse] / _PHASE_STEP), 1000).astype(int)
        if w.size + extra.sum() > _MAX_GRID:
            raise InfeasibleDesign(
                f"the delay spans too many periods of the loop's dynamics: resolving its phase "
                f"would take more than {_MAX_GRID} frequencies"
            )
        w = np.unique(np.concatenate((w, _inserted(w[:-1][coarse], w[1:][coarse], extra))))
    return np.concatenate(([0.0], w))


def _inserted(starts: np.ndarray, stops: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """counts[i] points evenly spaced strictly inside each (starts[i], stops[i]), in one array
    (a linspace per interval costs seconds when a delay needs a million frequencies)."""
    interval = np.repeat(np.arange(counts.size), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    share = (np.arange(interval.size) - first + 1) / (counts[interval] + 1)
    return starts[interval] + share * (stops[interval] - starts[interval])


def resolvable_rows(largest_pole: np.ndarray, delay: float, roots: int) -> np.ndarray:
    """Whether `delayed_margins` can resolve the phase of L_r e^{-s delay}, one entry per loop.

    largest_pole: the largest |pole| of each L_r; roots: deg N_r + deg D_r (an upper bound will do).
    The grid of _grid runs to at least ten times the largest pole with phase steps of at most
    _PHASE_STEP. Over [0, w] the delay turns the phase by w delay and the poles and zeros of L_r
    by at most pi each, so the grid needs at least (10 |p|max delay - pi roots) / _PHASE_STEP
    frequencies; where that is over _MAX_GRID the margins cannot be computed (False).
    """
    turn = 10.0 * np.asarray(largest_pole, dtype=float) * delay - math.pi * roots
    return ~(turn / _PHASE_STEP > _MAX_GRID)


def _bisect(f, lo: np.ndarray, hi: np.ndarray, iterations: int = 60) -> np.ndarray:
    f_lo = f(lo)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        f_mid = f(mid)
        same = np.sign(f_mid) == np.sign(f_lo)
        lo, f_lo, hi = np.where(same, mid, lo), np.where(same, f_mid, f_lo), np.where(same, hi, mid)
        if np.all(hi - lo <= 1e-13 * hi):
            break
    return 0.5 * (lo + hi)


def _peak(values_of, w: np.ndarray) -> tuple[float, float]:
    values = values_of(w)
    k = int(np.argmax(values))
    if k == 0 or k == w.size - 1:
        return float(values[k]), float(w[k])
    best, where = zoom_maximum(values_of, w[k - 1], w[k + 1])
    return (best, where) if best > values[k] else (float(values[k]), float(w[k]))


def _closed_loop_unstable_roots(loop: _Loop, w: np.ndarray) -> int:
    n = loop.den.size - 1
    q = loop.characteristic(w)
    scale = np.abs(np.polyval(loop.den, 1j * w)) + np.abs(np.polyval(loop.num, 1j * w))
    if np.min(np.abs(q) / scale) < 1e-12:
        return 1  # a root on the jw axis: not asymptotically stable
    change = float(np.sum(np.diff(np.unwrap(np.angle(q)))))
    high = w[-1]
    roots = np.roots(loop.den)
    change += float(np.sum(math.pi / 2 - np.arctan2(high - roots.imag, -roots.real)))
    change -= float(np.angle(1.0 + loop.value(high)))  # |L| < 1 beyond: 1 + L winds no more
    count = (n * math.pi / 2 - change) / math.pi
    if abs(count - round(count)) > 0.05:
        raise VerificationError(
            f"internal check failed: the Nyquist count of the delayed loop is {count:.3f}, not an integer"
        )
    return int(round(count))


def delayed_margins(numerator, denominator, delay: float, force_grid: bool = False) -> Margins:
    """Margins of L = N/D e^{-s delay} (module docstring); closed_loop_poles are given
    only for the rational loop. force_grid uses the grid method with delay = 0 too (tests)."""
    numerator, denominator = _trim(numerator), _trim(denominator)
    if delay == 0.0 and not force_grid:
        return loop_margins(numerator, denominator)
    if numerator.size >= denominator.size:
        raise InfeasibleDesign(
            "the loop is biproper (an I-PD derivative of the measured speed with no torque lag), so with the "
            "measurement delay it is of neutral type and its margins are not computed; give actuator.torque_lag_s"
        )
    loop = _Loop(numerator, denominator, delay)
    rational = loop_margins(numerator, denominator)
    crossings = rational.gain_crossings_rad_s
    pms = tuple(float((np.degrees(loop.phase(np.array([w]))[0]) + 360.0) % 360.0 - 180.0) for w in crossings)
    best = int(np.argmin(np.abs(pms))) if pms else None

    w = _grid(loop, crossings)
    stable = _closed_loop_unstable_roots(loop, w) == 0

    phase = loop.phase(w[1:])
    index = np.floor((phase + math.pi) / (2 * math.pi))
    change = np.nonzero(np.diff(index) != 0)[0]
    lo, hi = w[1:][change], w[1:][change + 1]
    level = (2 * np.maximum(index[change], index[change + 1]) - 1) * math.pi
    found = _bisect(lambda x: loop.phase(x) - level, lo.copy(), hi.copy()) if change.size else np.array([])
    genuine = np.abs(loop.phase(found) - level) < 1e-6 if found.size else np.array([], bool)
    found = found[genuine]
    if delay > 0:
        # Beyond the grid |L| only falls and the phase only decreases: the next odd multiple of
        # pi below the last grid phase gives the largest |L| of all later crossings.
        top = w[-1]
        level_next = (2 * np.floor((loop.phase(np.array([top]))[0] + math.pi) / (2 * math.pi)) - 1) * math.pi
        span = top
        while loop.phase(np.array([top + span]))[0] > level_next:
            span *= 2.0
        last = _bisect(lambda x: loop.phase(x) - level_next, np.array([top]), np.array([top + span]))
        found = np.concatenate((found, last))
    gains = 1.0 / np.abs(loop.value(found)) if found.size else np.array([])
    gains_above = gains[gains > 1.0]
    gm = float(np.min(gains_above)) if gains_above.size else math.inf
    w_gm = float(found[gains > 1.0][np.argmin(gains_above)]) if gains_above.size else None
    if gm > 1.0 / _GAIN_FLOOR:
        gm, w_gm = math.inf, None
    below = gains[gains < 1.0]
    gm_lower = float(np.max(below)) if below.size else None

    def s_mag(x):
        return 1.0 / np.abs(1.0 + loop.value(x))

    def t_mag(x):
        value = loop.value(x)
        return np.abs(value / (1.0 + value))

    ms, w_ms = _peak(s_mag, w[1:])
    mt, w_mt = _peak(t_mag, w[1:])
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
        ms=ms,
        ms_frequency_rad_s=w_ms,
        mt=mt,
        mt_frequency_rad_s=w_mt,
        stable=bool(stable),
        closed_loop_poles=(),
        delay_margin=float(dm[0]),
        delay_margin_frequency_rad_s=None if np.isnan(w_dm[0]) else float(w_dm[0]),
    )


def actual_margins(plant: DrivePlant, controller: SpeedController) -> Margins:
    """Margins of the controller on the plant as built, the measurement delay exact."""
    return delayed_margins(*loop_polynomials(plant, controller), plant.delay_s)


# -- the delay margin -------------------------------------------------------------------
@dataclass(frozen=True)
class DelayMargin:
    """How much more measurement delay the loop takes (core.numerics.margins, module docstring).

    extra_delay_s: the extra delay at which a closed-loop root reaches the jw axis, in s for a
    physical plant (normalized time for the model (13)); inf when |L| never crosses 1; 0 when the
    loop is already unstable. frequency_rad_s: the gain crossing where that root appears (None
    with inf or 0).
    """

    extra_delay_s: float
    frequency_rad_s: float | None
    stable: bool


@dataclass(frozen=True)
class DelayedRows:
    """Exact phase margins, delay margins and stability of a stack of loops L_r,k e^{-s T_k}.

    known: False where the rational loop L_r,k is unstable, or T_k is at or beyond its delay margin;
    there the delayed loop may still be stable (a delay can stabilize) and is not decided here:
    `stable` is then False and the caller falls back to `delayed_margins` if it needs to know.
    """

    stable: np.ndarray
    known: np.ndarray
    phase_margin_deg: np.ndarray  # at the crossing whose phase is closest to -180 deg; NaN: none
    phase_margin_frequency: np.ndarray
    gain_crossings: np.ndarray  # (rows, slots), NaN-padded: those of L_r (|e^{-jwT}| = 1)
    phase_margins: np.ndarray  # (rows, slots)
    delay_margin: np.ndarray
    delay_margin_frequency: np.ndarray


def delayed_margin_rows(numerator: np.ndarray, denominator: np.ndarray, delays: np.ndarray) -> DelayedRows:
    """The rows of `DelayedRows` from loop_margins_rows of the rational parts (2-D, highest power first).

    The delay does not change |L|, so the crossings are those of L_r and the phase margins there
    drop by w T. Stability: the rational loop's delay margin theta_r is the first delay at which a
    root reaches the jw axis, so for a stable L_r the delayed loop is stable exactly when
    T < theta_r, and its delay margin is then theta_r - T (the same formula on the lowered phases).
    """
    rows = loop_margins_rows(numerator, denominator, with_poles=False)
    delays = np.asarray(delays, dtype=float)
    known = rows.stable & (delays < rows.delay_margin)
    with np.errstate(invalid="ignore"):
        pms = np.mod(rows.phase_margins - np.degrees(rows.gain_crossings * delays[:, None]) + 180.0, 360.0) - 180.0
    order = np.argmin(np.where(np.isnan(pms), np.inf, np.abs(pms)), axis=1)
    index = np.arange(pms.shape[0])
    dm, w_dm = delay_margin_rows(rows.gain_crossings, pms, known)
    return DelayedRows(
        stable=known,
        known=known | (delays == 0),
        phase_margin_deg=pms[index, order],
        phase_margin_frequency=rows.gain_crossings[index, order],
        gain_crossings=rows.gain_crossings,
        phase_margins=pms,
        delay_margin=dm,
        delay_margin_frequency=w_dm,
    )
