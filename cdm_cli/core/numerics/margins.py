"""Stability margins, Ms and Mt of loops L = N/D under unit negative feedback.

Why not ``control.stability_margins``: the two-mass loop has undamped poles
and zeros on the jw axis. There the phase "crosses" -180 deg where |L| is 0 or
infinite, and the generic routine reports gain margins such as 1e-16; it also
does not check closed-loop stability, and its Ms misses w -> infinity for
biproper loops. Here every crossing is a root of a polynomial in x = w^2:

  |L(jw)| = 1        <=>  N(s)N(-s) - D(s)D(-s) = 0 at s = jw   (even in s)
  Im L(jw) = 0       <=>  odd part of N(s)D(-s) = 0 at s = jw
  d|S|^2/dx = 0      <=>  R'Q - RQ' = 0,  |S|^2 = R/Q = |D|^2 / |D+N|^2

Phase crossings at a jw-axis pole or zero of L (|N| or |D| vanishes there)
are not crossings of -1/k for any finite gain k, and are discarded.

The limits w -> 0 and w -> inf are frequencies too. L(0) and L(inf) are real,
and when one is negative the gain k = -1/L there moves a closed-loop root
through s = 0 or through infinity (the leading coefficient of D + k N
vanishes). A biproper loop such as I-PD with Ac = s has L(inf) = Kd/Jm; where
that is negative (the SI two-inertia drive of the literature: gain margin
1.494) the margin lies at w -> inf, which a search of finite crossings misses.
Ms and Mt take |S| and |T| at w = 0 and w -> inf as candidates as well.

The delay margin is the extra delay theta >= 0 in the loop L e^{-s theta} at
which a closed-loop root first reaches the jw axis. That happens at w > 0 exactly
when |L(jw)| = 1 and arg L(jw) - w theta = -pi (mod 2 pi), so at the gain
crossing w_i with phase margin PM_i (rad) the delays theta = (PM_i mod 2 pi + 2 pi k)/w_i
do it (w = 0 cannot: L(0) = -1 is not a crossing of a loop with an integrator, and a
strictly proper L has none at w -> inf), and the delay margin is
    theta_d = min_i (PM_i mod 2 pi) / w_i,   PM_i mod 2 pi in [0, 2 pi),
the crossing w_i attaining it reported with it. A stable loop without gain crossings
has an unbounded delay margin (inf). An unstable loop has delay margin 0 and no
frequency: it tolerates no extra delay, because it is not stable with none.
(`delay_margin_rows`.)

The work is vectorized over a stack of loops (`loop_margins_rows`), so a sweep
costs a few array operations; `loop_margins` is the one-loop case.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...errors import InfeasibleDesign
from ..poly import polybatch as pb
from ..poly.ratios import is_hurwitz_rows
from ..poly.roots import certified_roots, uncertain_note
from .arrays import BoolArray, Coefficients, ComplexArray, FloatArray

_VANISHING = 1e-9
_STATIONARY_TOLERANCE = 1e-3  # loose: a spurious candidate only evaluates |S| at a real w


@dataclass(frozen=True)
class Margins:
    """Margins of one loop; frequencies in rad per time unit of the model.

    phase_margin_deg is the margin at the |L| = 1 crossing whose phase is
    closest to -180 deg (all crossings are in gain_crossings_rad_s and
    phase_margins_deg). gain_margin is the upper gain margin (a factor, inf
    when no phase crossing limits it); gain_margin_lower is the largest gain
    reduction factor that destabilizes a conditionally stable loop, or None.
    Both include the limits w = 0 and w -> inf (gain_margin_frequency_rad_s is
    then 0 or inf), as do ms and mt. Gain margins are None, and ms and mt NaN, when
    the closed loop is unstable: they are margins of a stable loop only.
    """

    phase_margin_deg: float | None
    phase_margin_frequency_rad_s: float | None
    gain_crossings_rad_s: tuple[float, ...]
    phase_margins_deg: tuple[float, ...]
    gain_margin: float | None
    gain_margin_lower: float | None
    gain_margin_frequency_rad_s: float | None
    ms: float
    ms_frequency_rad_s: float
    mt: float
    mt_frequency_rad_s: float
    stable: bool
    closed_loop_poles: tuple[complex | None, ...]  # None: not certain to roots.ROOT_TOLERANCE
    closed_loop_poles_note: str | None = None  # why some poles are not listed
    # Extra delay (time unit of the model) that destabilizes the loop, and the gain crossing where it
    # does (module docstring): inf with no crossing, 0 (and no frequency) for an unstable loop.
    delay_margin: float | None = None
    delay_margin_frequency_rad_s: float | None = None
    gain_margin_lower_frequency_rad_s: float | None = None  # where gain_margin_lower is reached


@dataclass(frozen=True)
class MarginRows:
    """Margins of a stack of loops, one entry per row; NaN where a value does not exist."""

    phase_margin_deg: np.ndarray
    phase_margin_frequency: np.ndarray
    gain_crossings: np.ndarray  # (rows, slots), NaN-padded
    phase_margins: np.ndarray  # (rows, slots), NaN-padded
    gain_margin: np.ndarray  # inf: unbounded; NaN: unstable loop
    gain_margin_lower: np.ndarray  # NaN: none
    gain_margin_frequency: np.ndarray
    ms: np.ndarray
    ms_frequency: np.ndarray
    mt: np.ndarray
    mt_frequency: np.ndarray
    stable: np.ndarray
    closed_loop_poles: np.ndarray  # (rows, degree), NaN-padded; uncertified (loop_margins certifies)
    delay_margin: np.ndarray  # see delay_margin_rows
    delay_margin_frequency: np.ndarray  # NaN: none (no crossing, or an unstable loop)

    gain_margin_lower_frequency: np.ndarray | None = None  # NaN: no lower margin


def delay_margin_rows(
    crossings: np.ndarray, phase_margins_deg: np.ndarray, stable: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Delay margins theta_d = min_i (PM_i mod 2 pi)/w_i of a stack of loops (module docstring).

    crossings, phase_margins_deg: (rows, slots), NaN-padded, the gain crossings w_i > 0 and the
    phase margins there; stable: (rows,). Returns (theta_d, w at the minimum): inf and NaN for a
    stable loop without crossings, 0 and NaN for an unstable one.
    """
    w = np.atleast_2d(np.asarray(crossings, dtype=float))
    pm = np.radians(np.mod(np.atleast_2d(np.asarray(phase_margins_deg, dtype=float)), 360.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        delays = np.where(np.isfinite(w) & (w > 0) & np.isfinite(pm), pm / w, np.inf)
    rows = np.arange(w.shape[0])
    k = np.argmin(delays, axis=1) if delays.shape[1] else np.zeros(w.shape[0], dtype=int)
    margin = delays[rows, k] if delays.shape[1] else np.full(w.shape[0], np.inf)
    frequency = np.where(np.isfinite(margin), w[rows, k] if w.shape[1] else np.nan, np.nan)
    stable = np.asarray(stable, dtype=bool)
    return np.where(stable, margin, 0.0), np.where(stable, frequency, np.nan)


def _ascending_rows(p: np.ndarray) -> np.ndarray:
    return np.atleast_2d(np.asarray(p, dtype=np.float64))[:, ::-1]


def magnitude_peaks(numerator: np.ndarray, denominator: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """max over w >= 0, w -> inf included, of |num(jw)/den(jw)| per row, and where it is reached."""
    numerator, denominator, e, shift = pb.power_of_two_balance(numerator, denominator)
    r = pb.even_at_jw(pb.polymul(numerator, pb.mirror(numerator)))
    q = pb.even_at_jw(pb.polymul(denominator, pb.mirror(denominator)))
    stationary = pb.polyadd(pb.polymul(pb.polyder(r), q), -pb.polymul(r, pb.polyder(q)))
    x = pb.positive_real_roots(stationary, tolerance=_STATIONARY_TOLERANCE)
    x = np.concatenate((np.zeros((x.shape[0], 1)), x), axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # The value from num and den at s = jw, not sqrt(r/q): near a root of den on the axis,
        # |den(jw)| = d of its terms loses eps/d of accuracy, and its square |den|^2 = q eps/d^2.
        s = 1j * np.sqrt(x)
        values = np.abs(pb.polyval(s, numerator)) / np.abs(pb.polyval(s, denominator))
    values = np.where(np.isnan(values), -np.inf, values)
    best = np.argmax(values, axis=1)
    rows = np.arange(x.shape[0])
    peak, where = values[rows, best], np.sqrt(x[rows, best])
    # w -> infinity: the ratio of the leading terms, when the degrees are equal.
    r_degree = r.shape[1] - 1 - np.argmax(r[:, ::-1] != 0, axis=1)
    q_degree = q.shape[1] - 1 - np.argmax(q[:, ::-1] != 0, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        at_infinity = np.where(
            r_degree > q_degree,
            np.inf,
            np.where(r_degree == q_degree, np.sqrt(np.abs(r[rows, r_degree] / q[rows, q_degree])), 0.0),
        )
    larger = at_infinity > peak
    with np.errstate(over="ignore"):
        value = np.ldexp(np.where(larger, at_infinity, peak), shift)
        frequency = np.ldexp(np.where(larger, np.inf, where), e)
    return value, frequency


def _hurwitz_rows_any_degree(high_first: np.ndarray) -> np.ndarray:
    """is_hurwitz_rows on rows of different degrees (zero-padded in front), one group per degree."""
    nonzero = high_first != 0
    lead = np.where(nonzero.any(axis=1), np.argmax(nonzero, axis=1), high_first.shape[1])
    stable = np.zeros(high_first.shape[0], dtype=bool)
    for start in np.unique(lead[lead < high_first.shape[1] - 1]):
        group = lead == start
        stable[group] = is_hurwitz_rows(high_first[group, start:])
    return stable


def limit_values(n: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Columns [L(0), L(inf)] of the loops n/d (rows of ascending coefficients): the ratio of
    the lowest (highest) non-zero coefficients when their powers agree, else 0 or inf."""
    width = max(n.shape[1], d.shape[1])
    n = np.pad(n, ((0, 0), (0, width - n.shape[1])))
    d = np.pad(d, ((0, 0), (0, width - d.shape[1])))
    rows = np.arange(n.shape[0])
    out = np.full((n.shape[0], 2), np.nan)
    present = np.any(n != 0, axis=1) & np.any(d != 0, axis=1)
    low_n, low_d = np.argmax(n != 0, axis=1), np.argmax(d != 0, axis=1)
    high_n = width - 1 - np.argmax(n[:, ::-1] != 0, axis=1)
    high_d = width - 1 - np.argmax(d[:, ::-1] != 0, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        for column, (pn, pd, vanishes) in enumerate(((low_n, low_d, low_n > low_d), (high_n, high_d, high_n < high_d))):
            ratio = n[rows, pn] / d[rows, pd]
            out[:, column] = np.where(pn == pd, ratio, np.where(vanishes, 0.0, np.inf))
    out[~present] = np.nan
    return out


def _gain_crossings(n: np.ndarray, d: np.ndarray) -> FloatArray:
    """The |L(jw)| = 1 crossings of the loops n/d (ascending rows), NaN-padded: the positive real roots
    of |N(jw)|^2 - |D(jw)|^2 in w^2, checked on L itself after polishing."""
    crossing = pb.even_at_jw(pb.polyadd(pb.polymul(n, pb.mirror(n)), -pb.polymul(d, pb.mirror(d))))
    w_gain = np.sqrt(pb.positive_real_roots(crossing))
    at = 1j * w_gain
    return np.where(np.abs(np.abs(pb.polyval(at, n) / pb.polyval(at, d)) - 1.0) < 1e-6, w_gain, np.nan)


def gain_crossings_rows(num: np.ndarray, den: np.ndarray) -> FloatArray:
    """The gain crossings of loop_margins_rows(num, den) alone (rows as there), for a caller that
    finds every other margin by its own method (the loops with a delay of core.drive.as_built_rows)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return _gain_crossings(_ascending_rows(num), _ascending_rows(den))


def loop_margins_rows(num: np.ndarray, den: np.ndarray, with_poles: bool = True) -> MarginRows:
    """Margins of the loops num[k]/den[k] (2-D, highest power first, zero-padded in front).

    with_poles=False skips the closed-loop poles (NaN), which a sweep does not report.
    """
    n, d = _ascending_rows(num), _ascending_rows(den)
    closed = pb.polyadd(d, n)
    closed_high_first = closed[:, ::-1]
    stable = _hurwitz_rows_any_degree(closed_high_first)
    poles = pb.roots(closed) if with_poles else np.full((closed.shape[0], closed.shape[1] - 1), np.nan)

    def loop_at(w: FloatArray) -> ComplexArray:
        value: ComplexArray = pb.polyval(1j * w, n) / pb.polyval(1j * w, d)
        return value

    def vanishes(c: FloatArray, w: FloatArray) -> BoolArray:
        small: BoolArray = np.abs(pb.polyval(1j * w, c)) <= _VANISHING * pb.polyval(w, np.abs(c))
        return small

    with np.errstate(invalid="ignore", divide="ignore"):
        w_gain = _gain_crossings(n, d)
        pms = (np.degrees(np.angle(loop_at(w_gain))) + 360.0) % 360.0 - 180.0
        order = np.argmin(np.where(np.isnan(pms), np.inf, np.abs(pms)), axis=1)
        rows = np.arange(n.shape[0])
        pm, w_pm = pms[rows, order], w_gain[rows, order]

        # Phase crossings: L(jw) real and negative, |L| finite and non-zero.
        w_phase = np.sqrt(pb.positive_real_roots(pb.odd_at_jw(pb.polymul(n, pb.mirror(d)))))
        genuine = ~(vanishes(n, w_phase) | vanishes(d, w_phase))
        values = loop_at(w_phase)
        gains = np.where(genuine & (values.real < 0), -1.0 / values.real, np.nan)
        # The limits w -> 0 and w -> inf, where L is real too: den + k num gets a root at
        # s = 0 when k = -1/L(0), and one through infinity (its leading coefficient vanishes)
        # when k = -1/L(inf). A biproper loop with L(inf) < 0 has a finite margin there.
        limits = limit_values(n, d)
        with_limits = np.where(limits < 0, -1.0 / limits, np.nan)
        gains = np.concatenate((gains, with_limits), axis=1)
        w_phase = np.concatenate((w_phase, np.broadcast_to([0.0, np.inf], with_limits.shape)), axis=1)
        above = np.where(gains > 1.0, gains, np.inf)
        k_up = np.argmin(above, axis=1)
        gm = np.where(stable, above[rows, k_up], np.nan)
        w_gm = np.where(np.isfinite(gm), w_phase[rows, k_up], np.nan)
        below = np.where(gains < 1.0, gains, -np.inf)
        k_down = np.argmax(below, axis=1) if below.shape[1] else np.zeros(n.shape[0], dtype=int)
        gm_lower = below[rows, k_down] if below.shape[1] else np.full(n.shape[0], -np.inf)
        gm_lower = np.where(stable & np.isfinite(gm_lower), gm_lower, np.nan)
        w_gm_lower = np.where(np.isfinite(gm_lower), w_phase[rows, k_down] if below.shape[1] else np.nan, np.nan)

        ms, w_ms = magnitude_peaks(d, closed)
        mt, w_mt = magnitude_peaks(n, closed)
        # Ms and Mt are robustness margins of a stable loop only: of an unstable one, max |S(jw)|
        # measures nothing (1.01 says "robust" of a loop that diverges), so none is given, as for GM.
        ms, w_ms, mt, w_mt = (np.where(stable, value, np.nan) for value in (ms, w_ms, mt, w_mt))
    dm, w_dm = delay_margin_rows(w_gain, pms, stable)
    return MarginRows(
        phase_margin_deg=pm,
        phase_margin_frequency=w_pm,
        gain_crossings=w_gain,
        phase_margins=pms,
        gain_margin=gm,
        gain_margin_lower=gm_lower,
        gain_margin_frequency=w_gm,
        ms=ms,
        ms_frequency=w_ms,
        mt=mt,
        mt_frequency=w_mt,
        stable=stable,
        closed_loop_poles=poles,
        delay_margin=dm,
        delay_margin_frequency=w_dm,
        gain_margin_lower_frequency=w_gm_lower,
    )


def _optional(value: float) -> float | None:
    return None if np.isnan(value) else float(value)


def loop_margins(num: Coefficients, den: Coefficients) -> Margins:
    """Margins of one loop L = num/den (highest power first)."""
    rows = loop_margins_rows(np.atleast_2d(num), np.atleast_2d(den), with_poles=False)
    closed = np.polyadd(np.asarray(den, dtype=np.float64), np.asarray(num, dtype=np.float64))
    # numpy's stub types polyadd of two float arrays as a bool array
    poles = certified_roots(closed)  # type: ignore[arg-type]
    return margins_of_row(rows, 0, tuple(p.value for p in poles), uncertain_note(poles))


def margins_of_row(
    rows: MarginRows, k: int, poles: tuple[complex | None, ...] = (), poles_note: str | None = None
) -> Margins:
    """Row k of loop_margins_rows as Margins, crossings sorted; the closed-loop poles as given
    (none: a study of many loops that reports no poles)."""
    crossings = rows.gain_crossings[k]
    present = ~np.isnan(crossings)
    order = np.argsort(crossings[present])
    return Margins(
        phase_margin_deg=_optional(rows.phase_margin_deg[k]),
        phase_margin_frequency_rad_s=_optional(rows.phase_margin_frequency[k]),
        gain_crossings_rad_s=tuple(float(w) for w in crossings[present][order]),
        phase_margins_deg=tuple(float(p) for p in rows.phase_margins[k][present][order]),
        gain_margin=_optional(rows.gain_margin[k]),
        gain_margin_lower=_optional(rows.gain_margin_lower[k]),
        gain_margin_frequency_rad_s=_optional(rows.gain_margin_frequency[k]),
        ms=float(rows.ms[k]),
        ms_frequency_rad_s=float(rows.ms_frequency[k]),
        mt=float(rows.mt[k]),
        mt_frequency_rad_s=float(rows.mt_frequency[k]),
        stable=bool(rows.stable[k]),
        closed_loop_poles=poles,
        closed_loop_poles_note=poles_note,
        delay_margin=float(rows.delay_margin[k]),
        delay_margin_frequency_rad_s=_optional(rows.delay_margin_frequency[k]),
        gain_margin_lower_frequency_rad_s=(
            None if rows.gain_margin_lower_frequency is None else _optional(rows.gain_margin_lower_frequency[k])
        ),
    )


# -- sampled loops ------------------------------------------------------------------
def bilinear(num_z: Coefficients, den_z: Coefficients) -> tuple[np.ndarray, np.ndarray]:
    """L(z) = num/den (highest power first) as a rational function of w, z = (1 + w)/(1 - w).

    The unit circle z = e^(j w T) maps onto the imaginary axis w = j tan(w T / 2), its inside onto
    the left half-plane, z = 1 onto w = 0 and z = -1 (the Nyquist frequency) onto w -> inf. Both
    polynomials are multiplied by (1 - w)^d, d the larger degree, which leaves L unchanged.
    """
    num_z, den_z = np.trim_zeros(np.asarray(num_z, float), "f"), np.trim_zeros(np.asarray(den_z, float), "f")
    d = max(num_z.size, den_z.size) - 1

    def power(base: list[float], k: int) -> np.ndarray:
        out = np.array([1.0])
        for _ in range(k):
            out = np.polymul(out, base)
        return out

    def mapped(p: np.ndarray) -> np.ndarray:
        out = np.zeros(d + 1)
        for k, c in enumerate(p[::-1]):  # c multiplies z^k -> c (1 + w)^k (1 - w)^(d - k)
            out = np.polyadd(out, c * np.polymul(power([1.0, 1.0], k), power([-1.0, 1.0], d - k)))
        return out

    return mapped(num_z), mapped(den_z)


def sampled_margins(num_w: Coefficients, den_w: Coefficients, sample_time: float) -> Margins:
    """Margins of a sampled loop given in w (see `bilinear`), with frequencies in rad/s.

    Every crossing is the exact one of `loop_margins` on the imaginary w axis, mapped back by
    w = (2/T) atan(nu): the limits w -> 0 (z = 1) and w -> inf (z = -1, w = pi/T) are candidates
    as for a continuous loop. A gain margin or peak at z = -1 is at the Nyquist frequency pi/T.
    Closed-loop poles are not given here (they are z-domain eigenvalues, see discrete.py).
    """
    m = loop_margins(num_w, den_w)

    def omega(nu: float) -> float:
        return float(2.0 / sample_time * np.arctan(nu))

    def omega_or_none(nu: float | None) -> float | None:
        return None if nu is None else omega(nu)

    return Margins(
        phase_margin_deg=m.phase_margin_deg,
        phase_margin_frequency_rad_s=omega_or_none(m.phase_margin_frequency_rad_s),
        gain_crossings_rad_s=tuple(omega(w) for w in m.gain_crossings_rad_s),
        phase_margins_deg=m.phase_margins_deg,
        gain_margin=m.gain_margin,
        gain_margin_lower=m.gain_margin_lower,
        gain_margin_frequency_rad_s=omega_or_none(m.gain_margin_frequency_rad_s),
        gain_margin_lower_frequency_rad_s=omega_or_none(m.gain_margin_lower_frequency_rad_s),
        ms=m.ms,
        ms_frequency_rad_s=omega(m.ms_frequency_rad_s),
        mt=m.mt,
        mt_frequency_rad_s=omega(m.mt_frequency_rad_s),
        stable=m.stable,
        closed_loop_poles=(),
    )


def checked_sampled_margins(
    num_w: Coefficients,
    den_w: Coefficients,
    sample_time: float,
    loop_in_z: Callable[[FloatArray], ComplexArray],
    tolerance: Callable[[FloatArray], FloatArray | float],
    refusal: Callable[[float], str],
) -> Margins:
    """`sampled_margins` of the loop num_w/den_w, each crossing and peak inside (0, pi/T) checked against
    the loop evaluated directly in z, loop_in_z(w): where the two differ by more than tolerance(w)
    relative to max(|L|, 1), the margins have left floating point, and InfeasibleDesign says
    refusal(the largest relative difference)."""
    margins = sampled_margins(num_w, den_w, sample_time)
    checked = [
        w
        for w in (
            margins.phase_margin_frequency_rad_s,
            margins.gain_margin_frequency_rad_s,
            margins.ms_frequency_rad_s,
            margins.mt_frequency_rad_s,
            *margins.gain_crossings_rad_s,
        )
        if w is not None and 0 < w < math.pi / sample_time
    ]
    if checked:
        w = np.asarray(checked)
        nu = np.tan(w * sample_time / 2)
        in_w = np.polyval(num_w, 1j * nu) / np.polyval(den_w, 1j * nu)
        direct = loop_in_z(w)
        scale = np.maximum(np.abs(direct), 1.0)
        if not np.all(np.abs(in_w - direct) <= tolerance(w) * scale):
            raise InfeasibleDesign(refusal(float(np.max(np.abs(in_w - direct) / scale))))
    return margins


def sampled_loop_margins(num_z: Coefficients, den_z: Coefficients, sample_time: float) -> Margins:
    """Margins of the sampled loop L(z) = num/den (highest power first), unit circle and z = +-1 included."""
    return sampled_margins(*bilinear(num_z, den_z), sample_time)
