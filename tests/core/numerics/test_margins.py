"""Margins, Ms and Mt against closed forms, python-control, and brute-force frequency grids."""

import math

import numpy as np
import pytest

from cdm_cli.core.drive.twomass import TwoMassPlant, design_mipd, loop_polynomials
from cdm_cli.core.numerics.margins import loop_margins, sampled_loop_margins


def _grid_response(num, den, w):
    s = 1j * w
    return np.polyval(num, s) / np.polyval(den, s)


def test_third_order_loop_closed_form():
    """L = 1/(s (s+1)(s+2)): the phase is -180 deg at w = sqrt(2), where |L| = 1/6, so GM = 6."""
    m = loop_margins([1.0], [1.0, 3.0, 2.0, 0.0])
    assert m.gain_margin == pytest.approx(6.0, rel=1e-12)
    assert m.gain_margin_frequency_rad_s == pytest.approx(math.sqrt(2.0), rel=1e-12)
    assert m.stable


def test_generic_loop_agrees_with_python_control():
    """Away from jw-axis poles, control.stability_margins is right; both must agree."""
    import control

    num, den = [2.0], [1.0, 3.0, 2.0, 0.0]  # GM 3 at sqrt(2)
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(control.tf(num, den))
    m = loop_margins(num, den)
    assert m.stable and math.isfinite(gm)
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-6)
    assert m.gain_margin == pytest.approx(gm, rel=1e-6)
    assert m.ms == pytest.approx(1.0 / sm, rel=1e-6)


def test_two_mass_at_q_quarter_has_no_finite_gain_margin():
    """q = 1/4: L has poles at +-2j. python-control reports the nonsense gain margin ~1e-15 at
    w = 2 (the papers README); the phase there jumps through infinity, no finite gain reaches -1.
    Brute force: the closed loop k L stays stable for every gain k on a wide range."""
    import control

    design = design_mipd(TwoMassPlant.from_q(0.25))
    num, den = loop_polynomials(0.25, design.gains)
    gm_control = control.stability_margins(control.tf(num, den))[0]
    assert gm_control < 1e-10  # the library's wrong answer, kept here as the reason for ours
    m = loop_margins(num, den)
    assert m.gain_margin == math.inf
    for k in np.geomspace(1e-3, 1e4, 200):
        assert np.all(np.roots(np.polyadd(den, k * np.asarray(num))).real < 0)


@pytest.mark.parametrize("q", [0.3, 0.4, 0.6, 0.8, 0.85])
def test_two_mass_margins_against_brute_force(q):
    """Upper gain margin: the smallest k > 1 at which den + k num gets a root with Re >= 0,
    found by bisection on the roots. Ms, Mt: maxima on a dense grid. PM: the grid crossing."""
    design = design_mipd(TwoMassPlant.from_q(q))
    num, den = loop_polynomials(q, design.gains)
    m = loop_margins(num, den)

    def unstable(k):
        return np.max(np.roots(np.polyadd(den, k * np.asarray(num))).real) >= 0

    lo, hi = 1.0, 1e3
    if unstable(hi):
        for _ in range(80):
            mid = math.sqrt(lo * hi)
            lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
        assert m.gain_margin == pytest.approx(hi, rel=1e-8)
    else:
        assert m.gain_margin == math.inf
        assert not any(unstable(k) for k in np.geomspace(1.0, 1e3, 400))

    w = np.geomspace(1e-3, 1e3, 400_001)
    L = _grid_response(num, den, w)
    assert m.ms == pytest.approx(np.max(np.abs(1 / (1 + L))), rel=1e-6)
    assert m.mt == pytest.approx(np.max(np.abs(L / (1 + L))), rel=1e-6)
    crossings = np.nonzero(np.diff(np.sign(np.abs(L) - 1)))[0]
    grid_pm = [(np.degrees(np.angle(L[i])) + 360) % 360 - 180 for i in crossings]
    assert m.phase_margin_deg == pytest.approx(min(grid_pm, key=abs), abs=0.01)


def test_paper_phase_margin_near_zero_at_q_085():
    """Paper 000, section 3.3: at q = 0.85 'the phase margin of L(s) is nearly zero'."""
    design = design_mipd(TwoMassPlant.from_q(0.85))
    m = loop_margins(*loop_polynomials(0.85, design.gains))
    assert 0 < m.phase_margin_deg < 6


def test_biproper_loop_ms_includes_infinity():
    """L = -0.5 (s+1)/(s+2) + ...: here L = (-0.9 s + 1)/(s + 1) has L(inf) = -0.9, so
    |S(inf)| = 1/|1 - 0.9| = 10, larger than anywhere at finite w."""
    m = loop_margins([-0.9, 1.0], [1.0, 1.0])
    w = np.geomspace(1e-4, 1e6, 200_001)
    L = _grid_response([-0.9, 1.0], [1.0, 1.0], w)
    assert np.max(np.abs(1 / (1 + L))) < 10
    assert m.ms == pytest.approx(10.0, rel=1e-12)
    assert m.ms_frequency_rad_s == math.inf


def test_rows_agree_with_one_loop_at_a_time():
    """loop_margins_rows on a stack equals loop_margins row by row (the sweep relies on it)."""
    from cdm_cli.core.numerics.margins import loop_margins_rows

    qs = np.linspace(0.25, 0.95, 15)
    loops = [loop_polynomials(q, design_mipd(TwoMassPlant.from_q(q)).gains) for q in qs]
    rows = loop_margins_rows(np.array([n for n, _ in loops]), np.array([d for _, d in loops]))
    for k, (num, den) in enumerate(loops):
        single = loop_margins(num, den)
        assert rows.phase_margin_deg[k] == single.phase_margin_deg
        assert rows.gain_margin[k] == single.gain_margin
        assert rows.ms[k] == single.ms and rows.mt[k] == single.mt
        assert bool(rows.stable[k]) is single.stable


# -- the limits w -> 0 and w -> inf ------------------------------------------------------------


def _stable_at(num, den, k):
    """Hurwitz test by numpy roots, independent of cdm: den + k num, leading zeros dropped."""
    p = np.trim_zeros(np.polyadd(den, k * np.asarray(num, float)), "f")
    return p.size > 1 and bool(np.all(np.roots(p).real < 0))


def _stable_gain_interval(num, den, lo=1e-4, hi=1e4, points=1201):
    """Brute force: the ends of the interval of loop gains k around k = 1 for which den + k num
    is Hurwitz, by a geometric scan of k on [lo, hi] and bisection of each end to 1e-12.
    Returns (upper, lower): upper is inf and lower None when no end lies in [lo, hi]."""
    ks = np.geomspace(lo, hi, points)
    one = int(np.searchsorted(ks, 1.0))
    ks = np.insert(ks, one, 1.0)
    ok = np.array([_stable_at(num, den, k) for k in ks])
    assert ok[one], "the loop must be stable at k = 1"

    def bisect(stable_k, unstable_k):
        for _ in range(100):
            mid = math.sqrt(stable_k * unstable_k)
            stable_k, unstable_k = (mid, unstable_k) if _stable_at(num, den, mid) else (stable_k, mid)
        return unstable_k

    up, down = np.nonzero(~ok[one:])[0], np.nonzero(~ok[: one + 1])[0]
    upper = bisect(ks[one + up[0] - 1], ks[one + up[0]]) if up.size else math.inf
    lower = bisect(ks[down[-1] + 1], ks[down[-1]]) if down.size else None
    return upper, lower


def _si_two_inertia_ipd():
    """The SI two-inertia drive (Jm = 4.016e-3, Jl = 2.921e-3, Ks = 39.21) with I-PD, Ac = s,
    Bc = k2 s^2 + k1 s + k0, gamma = [2.5, 2, 2], solved by hand. With b = 1/Jm, c = Ks/(Jm Jl),
    a = Ks (1/Jm + 1/Jl): P = (1 + b k2) s^4 + b k1 s^3 + (a + b k0 + c k2) s^2 + c k1 s + c k0.
    gamma_2 = 2 gives a2 = k1 r with r = sqrt(2 b c); gamma_1 = 2.5 gives k0 = c k1 / (2.5 r);
    gamma_3 = 2 gives k2 = (b^2 k1 / (2 r) - 1) / b; a2 = a + b k0 + c k2 is then linear in k1."""
    from cdm_cli.core.poly.ratios import characteristic_ratios

    Jm, Jl, Ks = 4.016e-3, 2.921e-3, 39.21
    b, c, a = 1 / Jm, Ks / (Jm * Jl), Ks * (1 / Jm + 1 / Jl)
    r = math.sqrt(2 * b * c)
    k1 = (c / b - a) / (c * b / (2.5 * r) + c * b / (2 * r) - r)
    k0, k2 = c * k1 / (2.5 * r), (b**2 * k1 / (2 * r) - 1) / b
    ap, bp, ac, bc = [1, 0, a, 0], [b, 0, c], [1, 0], [k2, k1, k0]
    closed = np.polyadd(np.polymul(ac, ap), np.polymul(bc, bp))
    np.testing.assert_allclose(characteristic_ratios(closed), [2.5, 2, 2], rtol=1e-12)
    return ap, bp, ac, bc


def test_si_two_inertia_ipd_gain_margin_is_at_infinity():
    """The I-PD loop is biproper: L(inf) = b k2 = k2/Jm < 0, so the leading coefficient
    1 + k b k2 of Ac Ap + k Bc Bp vanishes at k = -Jm/k2 = 1.494 (closed form) and a root
    passes through infinity into the right half plane. Brute force over k agrees; the generic
    reading (no phase crossing at finite w) said the margin is infinite."""
    from cdm_cli.core.general.loop import analyze_loop

    ap, bp, ac, bc = _si_two_inertia_ipd()
    num, den = np.polymul(bc, bp), np.polymul(ac, ap)
    analysis = analyze_loop(ap, bp, ac, bc)
    m = analysis.margins
    closed_form = -4.016e-3 / bc[0]
    assert closed_form == pytest.approx(1.494, abs=5e-4)
    upper, lower = _stable_gain_interval(num, den)
    assert m.gain_margin == pytest.approx(closed_form, rel=1e-12)
    assert m.gain_margin == pytest.approx(upper, rel=1e-9)
    assert m.gain_margin_frequency_rad_s == math.inf
    assert lower is None and m.gain_margin_lower is None
    # |S(inf)| = 1/|1 + L(inf)| is the largest |S| (a dense grid stays below it).
    L_inf = bc[0] / 4.016e-3
    w = np.geomspace(1e-2, 1e7, 400_001)
    L = _grid_response(num, den, w)
    assert m.ms == pytest.approx(1 / (1 + L_inf), rel=1e-12) and m.ms_frequency_rad_s == math.inf
    assert np.max(np.abs(1 / (1 + L))) <= m.ms * (1 + 1e-9)
    assert m.mt == pytest.approx(np.max(np.abs(L / (1 + L))), rel=1e-6)


def test_gain_margin_at_zero_frequency():
    """L = -0.5/(s + 1): the closed loop s + 1 - 0.5 k has its root at s = 0 for k = 2, the
    w -> 0 limit of the Nyquist curve (L(0) = -0.5); |S| = |s + 1|/|s + 0.5| peaks at w = 0 with 2."""
    m = loop_margins([-0.5], [1.0, 1.0])
    assert m.stable
    assert m.gain_margin == pytest.approx(2.0, rel=1e-15)
    assert m.gain_margin_frequency_rad_s == 0.0
    assert m.ms == pytest.approx(2.0, rel=1e-15) and m.ms_frequency_rad_s == 0.0
    assert m.mt == pytest.approx(1.0, rel=1e-15) and m.mt_frequency_rad_s == 0.0  # |T| = 0.5/|s + 0.5|
    assert m.gain_margin == pytest.approx(_stable_gain_interval([-0.5], [1.0, 1.0])[0], rel=1e-9)


def test_lower_gain_margin_at_both_limits():
    """L = -(2 s + 3)/(s + 1): the closed loop (1 - 2k) s + (1 - 3k) is stable for k < 1/3 and
    k > 1/2 (both coefficients of one sign). At k = 1 it is stable, with no upper margin and the
    lower margin 1/2, where the root passes through infinity; k = 1/3 (root at s = 0) is the
    other end of the unstable gap. |T| = |2s + 3|/|s + 2| peaks at w -> inf with 2."""
    num, den = [-2.0, -3.0], [1.0, 1.0]
    m = loop_margins(num, den)
    assert m.stable and m.gain_margin == math.inf
    assert m.gain_margin_lower == pytest.approx(0.5, rel=1e-15)
    assert m.mt == pytest.approx(2.0, rel=1e-15) and m.mt_frequency_rad_s == math.inf
    upper, lower = _stable_gain_interval(num, den)
    assert upper == math.inf and lower == pytest.approx(0.5, rel=1e-9)
    assert not _stable_at(num, den, 0.4) and _stable_at(num, den, 0.3)


def _random_stable_loops(count, seed=7):
    """Loops num/den with random normal coefficients, deg num <= deg den <= 6, a third of them
    with an integrator, about half biproper; kept when the closed loop is stable at k = 1."""
    rng = np.random.default_rng(seed)
    loops = []
    while len(loops) < count:
        n = int(rng.integers(1, 7))
        den, num = rng.normal(size=n + 1), rng.normal(size=int(rng.integers(0, n + 1)) + 1)
        if rng.random() < 0.3:
            den[-1] = 0.0
        if _stable_at(num, den, 1.0):
            loops.append((np.concatenate((np.zeros(n + 1 - num.size), num)), den))
    return loops


@pytest.mark.parametrize("num, den", _random_stable_loops(40))
def test_gain_margins_against_a_brute_force_sweep_of_the_gain(num, den):
    """Both gain margins equal the ends of the interval of stabilizing gains k, found by brute
    force. (Before the limits were included, 21 of 60 such loops disagreed.)"""
    m = loop_margins(num, den)
    upper, lower = _stable_gain_interval(num, den)
    if math.isinf(upper):
        assert m.gain_margin > 1e4
    else:
        assert m.gain_margin == pytest.approx(upper, rel=1e-7)
    if lower is None:
        assert m.gain_margin_lower is None or m.gain_margin_lower < 1e-4
    else:
        assert m.gain_margin_lower == pytest.approx(lower, rel=1e-7)


def test_rows_with_limit_crossings_agree_with_one_loop_at_a_time():
    """A stack mixing the w = 0 and w -> inf cases with strictly proper loops, zero-padded in
    front to one width as a sweep does, gives the same margins as each loop alone."""
    from cdm_cli.core.numerics.margins import loop_margins_rows

    loops = [
        ([-0.5], [1.0, 1.0]),
        ([-2.0, -3.0], [1.0, 1.0]),
        ([1.0], [1.0, 3.0, 2.0, 0.0]),
        ([2.0], [1.0, 3.0, 2.0, 0.0]),
        ([-0.4, 0.3, 1.0], [1.0, 2.0, 3.0]),
    ]
    width = max(len(d) for _, d in loops)
    pad = lambda p: np.concatenate((np.zeros(width - len(p)), p))  # noqa: E731
    rows = loop_margins_rows(np.array([pad(n) for n, _ in loops]), np.array([pad(d) for _, d in loops]))
    for k, (num, den) in enumerate(loops):
        single = loop_margins(num, den)
        assert rows.gain_margin[k] == pytest.approx(single.gain_margin, rel=1e-12)
        lower = rows.gain_margin_lower[k]
        assert (single.gain_margin_lower is None) == bool(np.isnan(lower))
        if single.gain_margin_lower is not None:
            assert lower == pytest.approx(single.gain_margin_lower, rel=1e-12)
        assert rows.ms[k] == pytest.approx(single.ms, rel=1e-12) and rows.mt[k] == pytest.approx(single.mt, rel=1e-12)
        upper, low = _stable_gain_interval(num, den)
        assert single.gain_margin == (math.inf if math.isinf(upper) else pytest.approx(upper, rel=1e-7))


# -- sampled loops (margins.sampled_loop_margins) ---------------------------------------
def _brute_force_sampled_gain_margin(num, den, k_max=50.0):
    """Smallest k > 1 at which den + k num gets a root on or outside the unit circle (numpy roots),
    from a scan of k then bisection: the definition of the gain margin, with no frequency in it."""

    def unstable(k):
        return np.max(np.abs(np.roots(np.polyadd(den, k * np.asarray(num, float))))) >= 1.0

    ks = np.linspace(1.0, k_max, 4901)
    first = next((i for i, k in enumerate(ks) if unstable(k)), None)
    if first is None:
        return np.inf
    lo, hi = ks[first - 1], ks[first]
    for _ in range(60):
        lo, hi = (lo, (lo + hi) / 2) if unstable((lo + hi) / 2) else ((lo + hi) / 2, hi)
    return hi


def test_sampled_gain_margin_at_the_nyquist_frequency():
    """L(z) = 0.4/(z + 0.2), T = 0.1: L(-1) = -0.5, so the closed loop z + 0.2 + 0.4 k loses stability
    through z = -1 at k = 2 (closed form), at the Nyquist frequency pi/T; there Ms = 1/|1 + L(-1)| = 2.
    A scan of w in (0, pi/T) never sees it (python-control reports an infinite margin)."""
    m = sampled_loop_margins([0.4], [1.0, 0.2], 0.1)
    assert m.stable
    assert m.gain_margin == pytest.approx(2.0, rel=1e-12)
    assert m.gain_margin == pytest.approx(_brute_force_sampled_gain_margin([0.4], [1.0, 0.2]), rel=1e-9)
    assert m.gain_margin_frequency_rad_s == pytest.approx(np.pi / 0.1, rel=1e-12)
    assert m.ms == pytest.approx(2.0, rel=1e-12) and m.ms_frequency_rad_s == pytest.approx(np.pi / 0.1, rel=1e-12)


@pytest.mark.parametrize("num, den", [([0.1, 0.08], [1.0, -1.6, 0.6]), ([0.3, 0.1], [1.0, -0.9, 0.2])])
def test_sampled_margins_against_python_control_and_brute_force(num, den):
    """Loops whose crossings are inside (0, pi/T), where control.stability_margins is right: one with
    an integrator (z = 1), one without. Gain margin also by the brute-force sweep of the loop gain."""
    import warnings

    import control

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, sm, wpc, wgc, _ = control.stability_margins(control.tf(num, den, 0.1))
    m = sampled_loop_margins(num, den, 0.1)
    assert m.gain_margin == pytest.approx(gm, rel=1e-9)
    assert m.gain_margin_frequency_rad_s == pytest.approx(wpc, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(pm, rel=1e-9)
    assert m.phase_margin_frequency_rad_s == pytest.approx(wgc, rel=1e-9)
    assert m.ms >= 1 / sm * (1 - 1e-9)  # control's Ms is read off a grid: a lower bound
    assert m.ms == pytest.approx(1 / sm, rel=1e-6)
    assert m.gain_margin == pytest.approx(_brute_force_sampled_gain_margin(num, den), rel=1e-9)


def test_checked_sampled_margins_compare_the_loop_in_w_with_the_loop_in_z():
    """L(z) = (0.1 z + 0.08)/(z^2 - 1.6 z + 0.6), T = 0.1, given in w by the bilinear map: the loop evaluated
    directly in z is the same loop, so the margins are those of sampled_margins; a loop in z off by a
    factor 1 + 1e-4 differs from it by 1e-4 |L|/max(|L|, 1) at the checked frequencies (|L| = 1 at the gain
    crossing, so exactly 1e-4 there), beyond a tolerance of 1e-6: refused, the refusal given that error."""
    from cdm_cli.core.numerics.margins import bilinear, checked_sampled_margins, sampled_margins
    from cdm_cli.errors import InfeasibleDesign

    num_z, den_z, T = [0.1, 0.08], [1.0, -1.6, 0.6], 0.1
    num_w, den_w = bilinear(num_z, den_z)

    def in_z(w):
        z = np.exp(1j * w * T)
        return np.polyval(num_z, z) / np.polyval(den_z, z)

    checked = checked_sampled_margins(num_w, den_w, T, in_z, lambda w: 1e-6, lambda e: f"off by {e:.3g}")
    assert checked == sampled_margins(num_w, den_w, T)
    with pytest.raises(InfeasibleDesign, match=r"^off by 0\.0001$"):
        checked_sampled_margins(
            num_w, den_w, T, lambda w: (1 + 1e-4) * in_z(w), lambda w: 1e-6, lambda e: f"off by {e:.3g}"
        )


def test_an_unstable_loop_has_no_sensitivity_peaks():
    """L = (10 s + 5) / (s^2 (s^2 + s + 1)): P = s^4 + s^3 + s^2 + 10 s + 5, whose Routh array has
    the third row 1 - 10 = -9 < 0: unstable. max |S(jw)| is finite (about 1.01) but says nothing of
    a loop that diverges: Ms and Mt are NaN, as the gain margin is None; the phase margin stays
    (negative here). L = (s + 1) / (s (s^2 + s + 1)) gives P = s^3 + s^2 + 2 s + 1 (1 * 2 > 1 * 1:
    stable), whose peaks are given."""
    m = loop_margins([10.0, 5.0], [1.0, 1.0, 1.0, 0.0, 0.0])
    assert m.stable is False
    assert math.isnan(m.ms) and math.isnan(m.mt) and m.gain_margin is None
    assert m.phase_margin_deg is not None and m.phase_margin_deg < 0
    stable = loop_margins([1.0, 1.0], [1.0, 1.0, 1.0, 0.0])
    assert stable.stable is True and stable.ms > 1.0 and stable.mt > 1.0
