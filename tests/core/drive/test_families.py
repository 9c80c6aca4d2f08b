"""IP, I-PD and m-IPD with a free gamma_4: each closed loop carries what it assigns."""

import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from cdm_cli.cli import app
from cdm_cli.core.drive.families import (
    design_for_rise_time,
    design_ip,
    design_ipd,
    design_mipd_free_gamma4,
    free_tau_interval,
    gamma4_for_tau,
)
from cdm_cli.core.drive.twomass import TwoMassPlant, design_mipd
from cdm_cli.core.poly.ratios import characteristic_ratios, time_constant
from cdm_cli.errors import InfeasibleDesign

runner = CliRunner()
ratio = st.floats(1.5, 4.0)


def _closed_loop(q, g):
    """(q s^3 + s)(Td s^2 + s) + (s^2 + 1)(Kd s^2 + Kp s + Ki), built independently with poly1d."""
    poly = np.poly1d([q, 0, 1, 0]) * np.poly1d([g.Td, 1, 0]) + np.poly1d([1, 0, 1]) * np.poly1d([g.Kd, g.Kp, g.Ki])
    return np.trim_zeros(poly.coeffs, "f")


@settings(max_examples=150, deadline=None)
@given(st.floats(0.02, 0.98), ratio, ratio)
def test_ip_assigns_gamma1_gamma2_and_forces_tau_and_gamma3(q, g1, g2):
    design = design_ip(TwoMassPlant.from_q(q), (g1, g2))
    closed = _closed_loop(q, design.gains)
    assert closed.size == 5  # 4th order
    gammas = characteristic_ratios(closed)
    assert gammas[:2] == pytest.approx([g1, g2], rel=1e-12)
    ki = 1 / (g1 * g2 - 1)
    assert gammas[2] == pytest.approx((1 + ki) / (g2 * q), rel=1e-12)
    assert time_constant(closed) == pytest.approx(design.gains.Kp / design.gains.Ki, rel=1e-14)


@settings(max_examples=150, deadline=None)
@given(st.floats(0.02, 0.98), ratio, ratio, ratio)
def test_ipd_assigns_three_ratios_with_tau_forced(q, g1, g2, g3):
    assume(g1 * g2 - 1 - g1 / g3 > 1e-3)
    design = design_ipd(TwoMassPlant.from_q(q), (g1, g2, g3))
    closed = _closed_loop(q, design.gains)
    assert design.gains.Td == 0
    np.testing.assert_allclose(characteristic_ratios(closed), [g1, g2, g3], rtol=1e-11)
    assert time_constant(closed) == pytest.approx(g1 * math.sqrt(g2), rel=1e-12)


def test_ipd_infeasible_assignment():
    with pytest.raises(InfeasibleDesign, match="must be positive"):
        design_ipd(TwoMassPlant.from_q(0.5), (1.5, 1.0, 1.0))


def test_free_gamma4_returns_the_assignment_at_the_roots_of_32():
    """At tau2 of (32) the gamma_4 that (28) requires is the assigned 2 again."""
    for q in (0.3, 0.6, 0.9):
        tau2 = design_mipd(TwoMassPlant.from_q(q)).tau.tau2
        assert gamma4_for_tau(q, tau2, (2.5, 2.0, 2.0)) == pytest.approx(2.0, rel=1e-12)


@settings(max_examples=150, deadline=None)
@given(st.floats(0.05, 0.95), st.floats(0.001, 0.999))
def test_free_gamma4_loop_carries_gamma1_to_3_and_tau(q, u):
    low, high = free_tau_interval((2.5, 2.0, 2.0))
    tau = low + u * (high - low)
    design = design_mipd_free_gamma4(TwoMassPlant.from_q(q), (2.5, 2.0, 2.0), tau)
    closed = _closed_loop(q, design.gains)
    gammas = characteristic_ratios(closed)
    np.testing.assert_allclose(gammas[:3], [2.5, 2.0, 2.0], rtol=1e-9)
    assert gammas[3] == pytest.approx(gamma4_for_tau(q, tau, (2.5, 2.0, 2.0)), rel=1e-9)
    assert time_constant(closed) == pytest.approx(tau, rel=1e-12)


def test_free_tau_interval_is_bounded_by_the_ipd_tau_and_tau_max():
    low, high = free_tau_interval((2.5, 2.0, 2.0))
    assert low == pytest.approx(2.5 * math.sqrt(2), rel=1e-15)
    assert high == pytest.approx(5 * math.sqrt(1 + math.sqrt(0.8)), rel=1e-15)


def test_rise_time_target_is_met_within_half_a_percent_and_not_exceeded():
    plant = TwoMassPlant(Jm=4.016e-3, Jl=2.4e-3, Ks=39.2)
    wanted = 0.04
    design, reachable = design_for_rise_time(plant, (2.5, 2.0, 2.0), wanted, "load")
    from cdm_cli.core.drive.assessment import Target, assess_design

    achieved = assess_design(design, Target(wanted)).load.rise_time_s
    assert wanted * 0.995 <= achieved <= wanted
    assert reachable.contains(wanted)


def test_unreachable_rise_time_exits_3_with_the_range(tmp_path):
    spec = tmp_path / "fast.yaml"
    spec.write_text("plant:\n  q: 0.8\nfree: [gamma4]\ngamma: [2.5, 2, 2]\ntarget:\n  rise_time: 1.0\n")
    result = runner.invoke(app, ["design", str(spec)])
    assert result.exit_code == 3
    assert "the reachable rise times are 3.875" in result.stderr


def _brute_force_runs(q, gamma3, count=3000):
    """Stable runs of tau on a fine uniform grid, each with its range of load rise times:
    every design rebuilt and checked by the exact Hurwitz test and step response (step_metrics of
    each stable design, all of them in one call of step_metrics_rows, which is step_metrics row by row)."""
    from cdm_cli.core.poly.ratios import is_hurwitz
    from cdm_cli.core.response import step_metrics_rows

    plant = TwoMassPlant.from_q(q)
    low, high = free_tau_interval(gamma3)
    taus = np.linspace(low, high, count + 2)[1:-1]
    rises = np.full(taus.size, np.nan)
    stable_k, nums, dens = [], [], []
    for k, tau in enumerate(taus):
        gains = design_mipd_free_gamma4(plant, gamma3, tau).gains
        closed = _closed_loop(q, gains)
        if is_hurwitz(closed):
            stable_k.append(k)
            nums.append([gains.Ki])
            dens.append(closed)
    rises[stable_k] = [metrics.rise_time_s for metrics in step_metrics_rows(nums, dens)]
    stable = np.isfinite(rises)
    runs = np.split(np.arange(taus.size), np.nonzero(np.diff(stable.astype(int)))[0] + 1)
    return (
        [(rises[r].min(), rises[r].max()) for r in runs if stable[r[0]]],
        [(taus[r[0]], taus[r[-1]]) for r in runs if not stable[r[0]]],
        taus[1] - taus[0],
    )


def test_reachable_rise_times_are_a_union_with_the_unstable_gap_against_a_brute_force_scan(tmp_path):
    """q = 0.8, gamma_1..3 nominal, gamma_4 free: a 3,000-point scan of tau finds two stable runs;
    between them (tau about 4.62 to 5.49) the loop is unstable, so a rise time of 6 is not reachable
    although it lies between the slowest and the fastest."""
    intervals, gaps, step = _brute_force_runs(0.8, (2.5, 2.0, 2.0))
    assert len(intervals) == 2 and len(gaps) == 1
    spec = tmp_path / "gap.yaml"
    spec.write_text("plant:\n  q: 0.8\nfree: [gamma4]\ngamma: [2.5, 2, 2]\ntarget:\n  rise_time: 6.0\n")
    result = runner.invoke(app, ["design", str(spec)])
    assert result.exit_code == 3
    assert "unstable loop" in result.stderr and "too small for a Hurwitz P" in result.stderr
    from cdm_cli.core.drive.families import Reachable  # noqa: F401

    _, reachable = design_for_rise_time(TwoMassPlant.from_q(0.8), (2.5, 2.0, 2.0), 7.5)
    assert len(reachable.intervals) == 2 and not reachable.contains(6.0)
    for (low, high), (ref_low, ref_high) in zip(reachable.intervals, intervals):
        # The scan's ends lie a grid step inside the open runs: agreement to 1e-3 relative.
        assert low == pytest.approx(ref_low, rel=1e-3) and high == pytest.approx(ref_high, rel=1e-3)
    (gap,), (ref_gap,) = reachable.unstable_tau, gaps
    assert ref_gap[0] - step <= gap[0] <= ref_gap[0] and ref_gap[1] <= gap[1] <= ref_gap[1] + step
    # gamma_4 really is too small there: at the gap's middle a larger gamma_4 gives a Hurwitz P.
    from cdm_cli.core.poly.ratios import coefficients_from_ratios, is_hurwitz

    middle = 0.5 * (gap[0] + gap[1])
    g4 = gamma4_for_tau(0.8, middle, (2.5, 2.0, 2.0))
    assert reachable.unstable_gamma4[0][0] <= g4 <= reachable.unstable_gamma4[0][1]
    assert not is_hurwitz(coefficients_from_ratios([2.5, 2, 2, g4], middle))
    assert is_hurwitz(coefficients_from_ratios([2.5, 2, 2, 2 * g4], middle))


def test_ip_spec_covers_q_below_the_mipd_bound(root):
    result = runner.invoke(app, ["design", str(root / "specs" / "ip-q02.yaml"), "-f", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["controller"] == "ip" and data["robustness"]["stable"]
    below = runner.invoke(app, ["design", str(root / "tests" / "data" / "infeasible" / "q-below-bound.yaml")])
    assert "controller: ip" in below.stderr


@pytest.mark.parametrize(
    "text, message",
    [
        ("plant:\n  q: 0.5\ncontroller: ip\ngamma: [2.5, 2, 2]\n", "takes 2 ratios"),
        ("plant:\n  q: 0.5\ncontroller: ip\nfree: [gamma4]\n", "m-ipd controller only"),
        ("plant:\n  q: 0.5\nfree: [gamma4]\ngamma: [2.5, 2, 2, 2]\n", "(gamma_4 is free)"),
        ("plant:\n  q: 0.5\nfree: [gamma2]\n", "free[0]"),
        ("plant:\n  q: 0.5\nfree: [gamma3]\n", "[gamma4] or [gamma3, gamma4]"),
        ("plant:\n  q: 0.5\nfree: [gamma3, gamma4]\ngamma: [2.5, 2, 2]\n", "(gamma_3 and gamma_4 are free)"),
    ],
)
def test_family_spec_errors(text, message, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text(text)
    result = runner.invoke(app, ["design", str(spec)])
    assert result.exit_code == 2 and message in result.stderr
