"""Margins, Ms and Mt against closed forms, python-control, and brute-force frequency grids."""

import math

import numpy as np
import pytest

from cdm_cli.core.margins import loop_margins
from cdm_cli.core.twomass import TwoMassPlant, design_mipd, loop_polynomials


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
    from cdm_cli.core.margins import loop_margins_rows

    qs = np.linspace(0.25, 0.95, 15)
    loops = [loop_polynomials(q, design_mipd(TwoMassPlant.from_q(q)).gains) for q in qs]
    rows = loop_margins_rows(np.array([n for n, _ in loops]), np.array([d for _, d in loops]))
    for k, (num, den) in enumerate(loops):
        single = loop_margins(num, den)
        assert rows.phase_margin_deg[k] == single.phase_margin_deg
        assert rows.gain_margin[k] == single.gain_margin
        assert rows.ms[k] == single.ms and rows.mt[k] == single.mt
        assert bool(rows.stable[k]) is single.stable
