"""Margins of the loop as built, with the measurement delay exact.

References, each independent of the grid method under test:
  * delay 0: core.numerics.margins.loop_margins, which finds every crossing as a polynomial root;
  * L = k e^{-sT}/s in closed form: |L| = 1 at w = k, PM = 90 deg - kT rad, the phase
    -90 deg - wT reaches -180 deg at w = pi/(2T), so GM = pi/(2kT); stable iff kT < pi/2;
  * the delay margin: a loop with phase margins PM_i at crossings w_i stays stable for
    T < min_i PM_i/w_i and not beyond;
  * a [6/6] Pade approximant of e^{-sT}, whose closed loop is a polynomial: its roots in
    the right half plane are counted directly;
  * Ms, Mt: the largest |S|, |T| on a uniform grid of 400 000 points (brute force).
"""

import math

import numpy as np
import pytest

from cdm_cli.core.drive.as_built import DrivePlant
from cdm_cli.core.drive.as_built_loop import SpeedController, delayed_margins, loop_polynomials
from cdm_cli.core.drive.twomass import TwoMassPlant, design_mipd
from cdm_cli.core.numerics.delayed import DelayedLoop as _Loop
from cdm_cli.core.numerics.delayed import _closed_loop_unstable_roots, _grid
from cdm_cli.core.numerics.margins import loop_margins

JM, JL, KS = 4.016e-3, 2.4e-3, 39.2
DESIGN = design_mipd(TwoMassPlant(JM, JL, KS))
MIPD = SpeedController.from_gains(DESIGN.physical_gains)
PI = SpeedController(ki=40.0**2 * (JM + JL), kp=2 * 40.0 * (JM + JL), kr=40.0 * (JM + JL))


def pade(delay: float, order: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """[n/n] Pade of e^{-s T}: c_k = (2n-k)! n! / ((2n)! k! (n-k)!), numerator sum c_k (-sT)^k."""
    c = [
        math.factorial(2 * order - k)
        * math.factorial(order)
        / (math.factorial(2 * order) * math.factorial(k) * math.factorial(order - k))
        for k in range(order + 1)
    ]
    num = np.array([c[k] * (-delay) ** k for k in range(order, -1, -1)])
    den = np.array([c[k] * delay**k for k in range(order, -1, -1)])
    return num, den


@pytest.mark.parametrize(
    "losses", [{}, {"cs": 0.05}, {"cs": 0.05, "torque_lag_s": 5e-4}, {"cs": 0.3, "bl": 0.01, "torque_lag_s": 2e-3}]
)
@pytest.mark.parametrize("controller", [MIPD, PI], ids=["m-ipd", "pi"])
def test_grid_method_equals_polynomial_margins_without_delay(losses, controller):
    num, den = loop_polynomials(DrivePlant(JM, JL, KS, **losses), controller)
    exact = loop_margins(num, den)
    grid = delayed_margins(num, den, 0.0, force_grid=True)
    assert grid.stable == exact.stable
    assert grid.phase_margin_deg == pytest.approx(exact.phase_margin_deg, rel=1e-9)
    if exact.gain_margin is None or math.isinf(exact.gain_margin):
        assert grid.gain_margin is None or math.isinf(grid.gain_margin)
    else:
        assert grid.gain_margin == pytest.approx(exact.gain_margin, rel=1e-9)
    assert grid.ms == pytest.approx(exact.ms, rel=1e-9)
    assert grid.mt == pytest.approx(exact.mt, rel=1e-9)


@pytest.mark.parametrize("k, T", [(10.0, 0.01), (10.0, 0.1), (3.0, 0.5), (100.0, 1e-3)])
def test_integrator_with_delay_closed_form(k, T):
    m = delayed_margins([k], [1.0, 0.0], T)
    assert m.stable == (k * T < math.pi / 2)
    assert m.phase_margin_deg == pytest.approx(90.0 - math.degrees(k * T), abs=1e-9)
    assert m.phase_margin_frequency_rad_s == pytest.approx(k, rel=1e-12)
    assert m.gain_margin == pytest.approx(math.pi / (2 * k * T), rel=1e-10)
    assert m.gain_margin_frequency_rad_s == pytest.approx(math.pi / (2 * T), rel=1e-10)
    w = np.linspace(1e-6, 50.0 / T, 400_001)
    L = k * np.exp(-1j * w * T) / (1j * w)
    assert m.ms == pytest.approx(np.max(np.abs(1 / (1 + L))), rel=1e-6)
    assert m.mt == pytest.approx(np.max(np.abs(L / (1 + L))), rel=1e-6)


def test_unstable_integrator_with_delay_is_unstable():
    m = delayed_margins([10.0], [1.0, 0.0], 0.2)  # kT = 2 > pi/2
    assert not m.stable and m.gain_margin is None


@pytest.mark.parametrize("losses", [{}, {"cs": 0.05, "torque_lag_s": 5e-4}])
def test_delay_margin_is_phase_margin_over_crossover(losses):
    plant = DrivePlant(JM, JL, KS, **losses)
    num, den = loop_polynomials(plant, MIPD)
    rational = loop_margins(num, den)
    critical = min(math.radians(pm) / w for pm, w in zip(rational.phase_margins_deg, rational.gain_crossings_rad_s))
    assert delayed_margins(num, den, 0.98 * critical).stable
    below = delayed_margins(num, den, 1.02 * critical)
    assert not below.stable


@pytest.mark.parametrize("delay", [2e-4, 1e-3, 3e-3, 8e-3])
def test_against_pade_approximant(delay):
    """Margins agree with the [6/6] Pade loop to its accuracy (w T small at the crossings), and
    the Nyquist count of unstable roots equals the Pade closed loop's right-half-plane roots."""
    plant = DrivePlant(JM, JL, KS, cs=0.05, torque_lag_s=5e-4)
    num, den = loop_polynomials(plant, MIPD)
    pn, pd = pade(delay)
    approx_num, approx_den = np.polymul(num, pn), np.polymul(den, pd)
    unstable_pade = int(np.sum(np.roots(np.polyadd(approx_den, approx_num)).real > 0))
    loop = _Loop(num, den, delay)
    assert _closed_loop_unstable_roots(loop, _grid(loop, loop_margins(num, den).gain_crossings_rad_s)) == unstable_pade
    exact = delayed_margins(num, den, delay)
    approx = loop_margins(approx_num, approx_den)
    assert exact.stable == approx.stable == (unstable_pade == 0)
    assert exact.phase_margin_deg == pytest.approx(approx.phase_margin_deg, abs=1e-6)
    if exact.stable:
        assert exact.gain_margin == pytest.approx(approx.gain_margin, rel=1e-6)
        assert exact.ms == pytest.approx(approx.ms, rel=1e-6)
        assert exact.mt == pytest.approx(approx.mt, rel=1e-6)


def test_margins_are_the_same_in_any_time_unit():
    """Time in ms instead of s: frequencies scale by 1e-3, the margins stay (guide section 6)."""
    plant = DrivePlant(JM, JL, KS, cs=0.05, torque_lag_s=5e-4, delay_s=2e-4)
    num, den = loop_polynomials(plant, MIPD)
    a = delayed_margins(num, den, plant.delay_s)
    scale = 1e3  # t in ms: s = 1000 s', so a_k s^k = a_k 1000^k s'^k
    powers = lambda p: p * scale ** np.arange(p.size - 1, -1, -1)  # noqa: E731
    b = delayed_margins(powers(num), powers(den), plant.delay_s * scale)
    assert b.phase_margin_deg == pytest.approx(a.phase_margin_deg, rel=1e-9)
    assert b.gain_margin == pytest.approx(a.gain_margin, rel=1e-9)
    assert b.ms == pytest.approx(a.ms, rel=1e-9)
    assert b.phase_margin_frequency_rad_s * scale == pytest.approx(a.phase_margin_frequency_rad_s, rel=1e-9)
