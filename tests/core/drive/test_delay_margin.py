"""The delay margin: the extra measurement delay at which the drive as built loses stability.

References, each independent of the code under test:
  * L = k/s in closed form: |L| = 1 at w = k with PM = 90 deg, so theta_d = (pi/2)/k; with a
    delay T already in the loop, theta_d = pi/(2k) - T (the root reaches s = jk at T + theta_d);
  * the two drives of the project, from an independent exact-delay computation: the benchmark
    drive (specs/benchmark-drive.yaml, ideal plant) 1.28 ms, specs/measured-drive.yaml (as built:
    cs, torque lag 0.5 ms, delay 0.2 ms) 1.58 ms, both quoted to three digits;
  * PM/w_c: where the crossing of the reported phase margin is the limiting one;
  * brute force, written here from scratch: a state-space model of the damped drive with its
    torque lag (states shaft twist, motor and load speed, lagged torque), the controller's
    feedback part as a rational function, and the closed-loop stability of L(s) e^{-s theta} by
    the argument principle on a frequency grid; the first destabilizing extra delay is found by a
    scan in steps of 2 % of the answer's scale and a bisection.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from cdm_cli.api._shared import design_of
from cdm_cli.core.drive.as_built import DrivePlant
from cdm_cli.core.drive.as_built_loop import SpeedController, delayed_margin_rows, delayed_margins, loop_polynomials
from cdm_cli.core.drive.as_built_response import assess_actual, delay_margin, normalize
from cdm_cli.core.drive.twomass import TwoMassPlant, design_mipd
from cdm_cli.core.numerics.margins import loop_margins
from cdm_cli.core.poly.polybatch import stack_high_first
from cdm_cli.spec import load_design_spec

SPECS = Path(__file__).resolve().parents[3] / "specs"


def _drive_and_controller(spec_name: str, **changes):
    spec = load_design_spec(SPECS / spec_name)
    design, _ = design_of(spec)
    drive = spec.to_drive()
    if changes:
        drive = DrivePlant(**{**drive.__dict__, **changes})
    return drive, SpeedController.from_gains(design.physical_gains)


# -- brute force -------------------------------------------------------------------------
def _plant_frequency_response(drive: DrivePlant, w: np.ndarray) -> np.ndarray:
    """Torque command -> motor speed of the damped two-mass drive with lag, from its state space."""
    Jm, Jl, Ks, cs, bl, T = drive.Jm, drive.Jl, drive.Ks, drive.cs, drive.bl, drive.torque_lag_s
    a = np.array(
        [
            [0.0, 1.0, -1.0, 0.0],
            [-Ks / Jm, -cs / Jm, cs / Jm, 1.0 / Jm],
            [Ks / Jl, cs / Jl, -(cs + bl) / Jl, 0.0],
            [0.0, 0.0, 0.0, -1.0 / T],
        ]
    )
    b = np.array([0.0, 0.0, 0.0, 1.0 / T])
    c = np.array([0.0, 1.0, 0.0, 0.0])
    s = 1j * w
    x = np.linalg.solve(s[:, None, None] * np.eye(4) - a, np.broadcast_to(b, (w.size, 4))[..., None])
    return x[:, :, 0] @ c


def _loop_on_contour(drive: DrivePlant, ctrl: SpeedController, sigma: float, w: np.ndarray) -> np.ndarray:
    """L(s) without any delay on s = sigma + jw."""
    s = sigma + 1j * w
    plant = _plant_frequency_response(drive, w - 1j * sigma)  # the solve takes s/j: (s I - A)
    controller = (ctrl.kd * s**2 + ctrl.kp * s + ctrl.ki) / (s * (ctrl.Td * s + 1.0))
    return controller * plant


def _brute_force_unstable(loop: np.ndarray, s: np.ndarray, delay: float) -> int:
    """Closed-loop roots with Re s > sigma of 1 + L(s) e^{-s delay} by the argument principle.

    On s = sigma + jw (sigma > 0 small: the open loop's poles at 0 lie to its left, all others in
    the left half plane), Z = -(change of arg(1 + L) for w from 0 to inf) / pi by conjugate symmetry;
    |L| -> 0 beyond the grid, so nothing winds there.
    """
    change = float(np.sum(np.diff(np.unwrap(np.angle(1.0 + loop * np.exp(-s * delay))))))
    return round(-change / math.pi)


def _contour(drive: DrivePlant, ctrl: SpeedController) -> tuple[np.ndarray, np.ndarray]:
    wa = math.sqrt(drive.Ks / drive.Jl)
    sigma = 1e-6 * wa
    w = np.geomspace(1e-3 * sigma, 1e4 * wa, 200_000)
    return _loop_on_contour(drive, ctrl, sigma, w), sigma + 1j * w


def _brute_force_delay_margin(drive: DrivePlant, ctrl: SpeedController, scale: float) -> float:
    loop, s = _contour(drive, ctrl)

    def unstable(extra: float) -> bool:
        return _brute_force_unstable(loop, s, drive.delay_s + extra) > 0

    assert not unstable(0.0)
    steps = np.arange(1, 200) * 0.02 * scale
    first = next(k for k, extra in enumerate(steps) if unstable(extra))
    lo, hi = (steps[first - 1] if first else 0.0), steps[first]
    while hi - lo > 1e-6 * scale:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if not unstable(mid) else (lo, mid)
    return 0.5 * (lo + hi)


# -- tests -----------------------------------------------------------------------------------
@pytest.mark.parametrize("k", [0.5, 3.0, 40.0])
def test_integrator_closed_form(k):
    rational = loop_margins([k], [1.0, 0.0])
    assert rational.delay_margin == pytest.approx(math.pi / (2 * k), rel=1e-12)
    assert rational.delay_margin_frequency_rad_s == pytest.approx(k, rel=1e-12)
    delayed = delayed_margins([k], [1.0, 0.0], 0.3 / k)
    assert delayed.delay_margin == pytest.approx(math.pi / (2 * k) - 0.3 / k, rel=1e-9)


def test_unbounded_without_gain_crossing_and_zero_when_unstable():
    # 0.5/(s + 1): |L| < 1 everywhere, stable for any delay.
    assert math.isinf(loop_margins([0.5], [1.0, 1.0]).delay_margin)
    assert loop_margins([0.5], [1.0, 1.0]).delay_margin_frequency_rad_s is None
    # 4/s e^{-s}: 4 * 1 > pi/2, unstable already.
    unstable = delayed_margins([4.0], [1.0, 0.0], 1.0)
    assert not unstable.stable
    assert unstable.delay_margin == 0.0 and unstable.delay_margin_frequency_rad_s is None


def test_reference_values_of_the_two_drives():
    drive, ctrl = _drive_and_controller("benchmark-drive.yaml")
    assert drive.ideal
    assert delay_margin(drive, ctrl).extra_delay_s == pytest.approx(1.28e-3, abs=0.005e-3)
    drive, ctrl = _drive_and_controller("measured-drive.yaml")
    assert not drive.ideal
    assert delay_margin(drive, ctrl).extra_delay_s == pytest.approx(1.58e-3, abs=0.005e-3)


@pytest.mark.parametrize("spec_name", ["benchmark-drive.yaml", "measured-drive.yaml"])
def test_equals_phase_margin_over_its_crossing(spec_name):
    """For both drives the crossing of the reported phase margin is the limiting one."""
    drive, ctrl = _drive_and_controller(spec_name)
    margins = assess_actual(drive, ctrl, responses=False).margins
    result = delay_margin(drive, ctrl)
    assert result.frequency_rad_s == pytest.approx(margins.phase_margin_frequency_rad_s, rel=1e-12)
    assert result.extra_delay_s == pytest.approx(
        math.radians(margins.phase_margin_deg) / margins.phase_margin_frequency_rad_s, rel=1e-9
    )


@pytest.mark.parametrize("changes", [{}, {"delay_s": 1e-3}, {"bl": 0.02, "torque_lag_s": 1e-3}])
def test_against_brute_force_on_the_exact_delay(changes):
    drive, ctrl = _drive_and_controller("measured-drive.yaml", **changes)
    result = delay_margin(drive, ctrl)
    assert result.stable and result.extra_delay_s > 0
    found = _brute_force_delay_margin(drive, ctrl, result.extra_delay_s)
    assert found == pytest.approx(result.extra_delay_s, rel=1e-4)


def test_unstable_drive_has_zero_margin_and_brute_force_agrees():
    """The issue's case: the benchmark drive's paper controller with a 2 ms torque lag and a 1 ms delay."""
    drive, ctrl = _drive_and_controller("benchmark-drive.yaml", cs=0.01, torque_lag_s=2e-3, delay_s=1e-3)
    result = delay_margin(drive, ctrl)
    assert not result.stable and result.extra_delay_s == 0.0 and result.frequency_rad_s is None
    loop, s = _contour(drive, ctrl)
    assert _brute_force_unstable(loop, s, drive.delay_s) > 0


@pytest.mark.parametrize("delay", [0.0, 2e-4, 1e-3, 3e-3])
def test_rows_agree_with_the_one_loop_computation(delay):
    """delayed_margin_rows (from the rational loop) against delayed_margins (argument principle)."""
    loops, delays, singles = [], [], []
    for Jl in (1.2e-3, 2.4e-3, 4.8e-3):
        plant = DrivePlant(4.016e-3, Jl, 39.2, cs=0.02, torque_lag_s=5e-4, delay_s=delay)
        ctrl = SpeedController.from_gains(design_mipd(TwoMassPlant(4.016e-3, Jl, 39.2)).physical_gains)
        p, c, _ = normalize(plant, ctrl)
        loops.append(loop_polynomials(p, c))
        delays.append(p.delay_s)
        singles.append(delayed_margins(*loops[-1], p.delay_s))
    width = max(max(n.size, d.size) for n, d in loops)
    rows = delayed_margin_rows(
        stack_high_first([n for n, _ in loops], width), stack_high_first([d for _, d in loops], width), np.array(delays)
    )
    for k, single in enumerate(singles):
        assert bool(rows.known[k]) or not single.stable
        if rows.known[k]:
            assert bool(rows.stable[k]) == single.stable
        if single.stable:
            assert rows.phase_margin_deg[k] == pytest.approx(single.phase_margin_deg, rel=1e-9, abs=1e-9)
            assert rows.delay_margin[k] == pytest.approx(single.delay_margin, rel=1e-9)
