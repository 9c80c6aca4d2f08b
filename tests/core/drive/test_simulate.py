"""The fixed-step simulation against simulations written here, independently of core.drive.simulate.

The reference model: the mechanics (w_m, w_l, theta) and the torque lag written
from their equations, and the controller as the two transfer functions
    C_r = Ki / (Td s^2 + s)   on r,     C_y = (Kd s^2 + Kp s + Ki) / (Td s^2 + s)   on y,
realized by scipy.signal.tf2ss (a different realization from the one under test),
u = C_r r - C_y y. Without delay it is run by scipy.signal.lsim (zero-order hold of
the input samples); with a delay by the method of steps, solve_ivp on intervals of
one delay, the delayed speed taken from the dense output of the previous interval.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import lsim, tf2ss

from cdm_cli.core.drive.as_built import DrivePlant
from cdm_cli.core.drive.as_built_loop import SpeedController
from cdm_cli.core.drive.as_built_response import (
    disturbance_responses,
    reference_responses,
    sampled_step_metrics,
)
from cdm_cli.core.drive.simulate import Scenario, simulate
from cdm_cli.core.drive.twomass import TwoMassPlant, design_mipd
from cdm_cli.core.numerics.linalg import expm
from cdm_cli.core.response import step_metrics

JM, JL, KS = 4.016e-3, 2.4e-3, 39.2
GAINS = design_mipd(TwoMassPlant(JM, JL, KS)).physical_gains
MIPD = SpeedController.from_gains(GAINS)


def reference_model(plant: DrivePlant):
    """f(x, r, TL, y) of the closed loop and the index of w_m; states: mechanics, lag, C_r, C_y."""
    Ar, Br, Cr, Dr = tf2ss([GAINS.Ki], [GAINS.Td, 1.0, 0.0])
    Ay, By, Cy, Dy = tf2ss([GAINS.Kd, GAINS.Kp, GAINS.Ki], [GAINS.Td, 1.0, 0.0])
    nr, ny = Ar.shape[0], Ay.shape[0]
    lag = plant.torque_lag_s

    def f(x, r, TL, y, torque_max=None):
        wm, wl, th = x[:3]
        tau = x[3]
        xr, xy = x[4 : 4 + nr], x[4 + nr :]
        u = (Cr @ xr + Dr[:, 0] * r - Cy @ xy - Dy[:, 0] * y)[0]
        Tm = tau if lag > 0 else u
        if torque_max is not None:
            Tm = max(-torque_max, min(torque_max, Tm))
        Ts = plant.Ks * th + plant.cs * (wm - wl)
        return np.concatenate(
            (
                [
                    (Tm - Ts) / plant.Jm,
                    (Ts - plant.bl * wl - TL) / plant.Jl,
                    wm - wl,
                    (u - tau) / lag if lag > 0 else 0.0,
                ],
                Ar @ xr + Br[:, 0] * r,
                Ay @ xy + By[:, 0] * y,
            )
        )

    return f, 4 + nr + ny


def reference_lsim(plant: DrivePlant, t, r, TL):
    """No delay: the linear closed loop as (A, B) by differentiating f (it is affine), then lsim."""
    f, n = reference_model(plant)

    def closed(x, r_, TL_):
        return f(x, r_, TL_, x[0])

    A = np.column_stack([closed(np.eye(n)[i], 0.0, 0.0) for i in range(n)])
    B = np.column_stack((closed(np.zeros(n), 1.0, 0.0), closed(np.zeros(n), 0.0, 1.0)))
    C = np.eye(n)[:2]
    _, y, _ = lsim((A, B, C, np.zeros((2, 2))), np.column_stack((r, TL)), t, interp=False)
    return y[:, 0], y[:, 1]


def reference_dde(plant: DrivePlant, t_end, R, TL, t_load, torque_max=None):
    """Method of steps with the delay exact, solved to rtol 1e-11; returns callables w_m(t), w_l(t)."""
    f, n = reference_model(plant)
    T = plant.delay_s
    pieces, x0, start = [], np.zeros(n), 0.0

    def history(s):
        if s <= 0:
            return 0.0
        for a, b, sol in reversed(pieces):
            if a <= s <= b:
                return float(sol(s)[0])
        raise AssertionError("history outside the solved intervals")

    while start < t_end:
        stop = min(start + T, t_end)
        breaks = [start] + ([t_load] if start < t_load < stop else []) + [stop]
        for a, b in zip(breaks[:-1], breaks[1:]):
            load = TL if a >= t_load else 0.0
            sol = solve_ivp(
                lambda s, x, load=load: f(x, R, load, history(s - T), torque_max),
                (a, b),
                x0,
                method="DOP853",
                rtol=1e-11,
                atol=1e-13,
                dense_output=True,
            )
            pieces.append((a, b, sol.sol))
            x0 = sol.y[:, -1]
        start = stop

    def at(index):
        def value(s):
            for a, b, sol in pieces:
                if a <= s <= b:
                    return float(sol(s)[index])

        return value

    return at(0), at(1)


def test_expm_matches_scipy():
    from scipy.linalg import expm as scipy_expm

    rng = np.random.default_rng(7)
    for scale in (1e-3, 0.3, 3.0, 40.0):
        M = rng.normal(size=(11, 11)) * scale
        np.testing.assert_allclose(expm(M), scipy_expm(M), rtol=1e-11, atol=1e-13 * np.abs(scipy_expm(M)).max())


@pytest.mark.parametrize("losses", [{}, {"cs": 0.05}, {"cs": 0.05, "bl": 0.01, "torque_lag_s": 5e-4}])
def test_without_delay_and_saturation_the_trace_is_the_exact_linear_response(losses):
    plant = DrivePlant(JM, JL, KS, **losses)
    trace = simulate(plant, MIPD, Scenario(reference=2.0, load_torque=0.5, load_at_s=0.1), 0.25, step=1e-4)
    r = np.full(trace.t.size, 2.0)
    TL = np.where(trace.t >= trace.load_at_s - 1e-12, 0.5, 0.0)
    wm, wl = reference_lsim(plant, trace.t, r, TL)
    scale = np.max(np.abs(wm))
    np.testing.assert_allclose(trace.motor_speed, wm, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(trace.load_speed, wl, rtol=0, atol=1e-9 * scale)


def test_with_delay_the_trace_converges_to_the_delay_equation_at_second_order():
    plant = DrivePlant(JM, JL, KS, cs=0.05, torque_lag_s=5e-4, delay_s=5e-4)
    scenario = Scenario(reference=1.0, load_torque=0.5, load_at_s=0.04)
    wm_ref, wl_ref = reference_dde(plant, 0.08, 1.0, 0.5, 0.04)
    errors = []
    for step in (1e-4, 5e-5):
        trace = simulate(plant, MIPD, scenario, 0.08, step=step)
        every = max(1, trace.t.size // 200)
        t = trace.t[::every]
        exact = np.array([wl_ref(s) for s in t])
        errors.append(np.max(np.abs(trace.load_speed[::every] - exact)))
    assert errors[0] < 2e-4  # of a response of about 1 rad/s
    assert 2.5 < errors[0] / errors[1] < 6.0  # O(h^2): halving the step quarters the error


def test_with_a_limit_the_delayed_speed_is_held_to_fourth_order():
    """With a torque limit (here never reached) the delayed speed over a step is the cubic
    Hermite of the samples and slopes of w_m (core.drive.simulate's docstring): against the
    method-of-steps solution of the delay equation, halving the step divides the error by
    about 16 (16.06 measured), and at 1e-4 s it is below 1e-9 of a response of about 1 rad/s
    (1.6e-10; without the limit, the first-order hold: 1.8e-5)."""
    plant = DrivePlant(JM, JL, KS, cs=0.05, torque_lag_s=5e-4, delay_s=5e-4)
    scenario = Scenario(reference=1.0, load_torque=0.5, load_at_s=0.04, torque_max=1e3)
    wm_ref, wl_ref = reference_dde(plant, 0.08, 1.0, 0.5, 0.04)
    errors = []
    for step in (1e-4, 5e-5):
        trace = simulate(plant, MIPD, scenario, 0.08, step=step)
        assert not trace.saturated.any()
        every = max(1, trace.t.size // 200)
        exact = np.array([wl_ref(s) for s in trace.t[::every]])
        errors.append(np.max(np.abs(trace.load_speed[::every] - exact)))
    assert errors[0] < 1e-9
    assert 12.0 < errors[0] / errors[1] < 20.0  # O(h^4)


def test_anti_windup_keeps_the_overshoot_bounded_where_plain_saturation_winds_up():
    plant = DrivePlant(JM, JL, KS, cs=0.05, torque_lag_s=5e-4, delay_s=2e-4)
    common = dict(reference=100.0, torque_max=2.0)
    plain = simulate(plant, MIPD, Scenario(**common, anti_windup=False), 3.0)
    clamped = simulate(plant, MIPD, Scenario(**common, anti_windup=True), 3.0)
    over_plain = (np.max(plain.load_speed) - 100.0) / 100.0 * 100
    over_clamped = (np.max(clamped.load_speed) - 100.0) / 100.0 * 100
    assert over_plain > 50.0  # the integrator winds up during the 0.3 s at the limit (84 %)
    assert over_clamped < 0.01  # (2.3e-4 %)
    for trace in (plain, clamped):
        assert np.max(np.abs(trace.motor_torque)) <= 2.0 + 1e-12
        assert trace.saturated.any()
        assert abs(trace.load_speed[-1] - 100.0) < 0.01 * 100.0


def test_sampled_metrics_match_the_exact_ones():
    """Rise, settling and overshoot interpolated on 1e-5 s samples against core.response (exact)."""
    plant = DrivePlant(JM, JL, KS, cs=0.05, torque_lag_s=5e-4)
    from cdm_cli.core.drive.as_built_loop import closed_loop

    loop = closed_loop(plant, MIPD)
    exact = step_metrics(loop.reference["load"], loop.characteristic)
    trace = simulate(plant, MIPD, Scenario(reference=1.0), 0.3, step=1e-5)
    sampled = sampled_step_metrics(trace.t, trace.load_speed, 1.0)
    assert sampled.rise_time_s == pytest.approx(exact.rise_time_s, rel=1e-6)
    assert sampled.settling_time_s == pytest.approx(exact.settling_time_s, rel=1e-6)
    assert sampled.overshoot_pct == pytest.approx(exact.overshoot_pct, rel=1e-4)


def test_delayed_reference_metrics_converge_when_the_step_is_halved():
    plant = DrivePlant(JM, JL, KS, cs=0.05, torque_lag_s=5e-4, delay_s=2e-4)
    coarse, _, h = reference_responses(plant, MIPD)
    fine, _, _ = reference_responses(plant, MIPD, step=h / 2)
    for key in ("load", "drive"):
        assert coarse[key].rise_time_s == pytest.approx(fine[key].rise_time_s, rel=1e-5)
        assert coarse[key].settling_time_s == pytest.approx(fine[key].settling_time_s, rel=1e-5)
        assert coarse[key].overshoot_pct == pytest.approx(fine[key].overshoot_pct, rel=1e-3, abs=1e-4)
    dist_coarse = disturbance_responses(plant, MIPD, 0.5)
    dist_fine = disturbance_responses(plant, MIPD, 0.5, step=h / 2)
    for key in ("load", "drive"):
        assert dist_coarse[key].peak_deviation == pytest.approx(dist_fine[key].peak_deviation, rel=1e-5)
        assert dist_coarse[key].recovery_time_s == pytest.approx(dist_fine[key].recovery_time_s, rel=1e-4)
        assert dist_coarse[key].iae == pytest.approx(dist_fine[key].iae, rel=1e-5)


@pytest.mark.parametrize("losses", [{}, {"cs": 0.05, "torque_lag_s": 5e-4}])
def test_exact_disturbance_metrics_against_a_dense_lsim(losses):
    """Peak, its time, the 2 % recovery and the IAE of the load-torque step, from lsim on 2e5 samples."""
    plant = DrivePlant(JM, JL, KS, **losses)
    metrics = disturbance_responses(plant, MIPD, 0.5)
    t = np.linspace(0.0, 0.4, 200_001)
    wm, wl = reference_lsim(plant, t, np.zeros(t.size), np.full(t.size, 0.5))
    for key, d in (("drive", wm), ("load", wl)):
        m = metrics[key]
        k = int(np.argmax(np.abs(d)))
        assert m.peak_deviation == pytest.approx(abs(d[k]), rel=1e-7)
        assert m.peak_time_s == pytest.approx(t[k], abs=2 * (t[1] - t[0]))
        outside = np.nonzero(np.abs(d) > 0.02 * abs(d[k]))[0][-1]
        assert m.recovery_time_s == pytest.approx(t[outside], abs=2 * (t[1] - t[0]))
        assert m.iae == pytest.approx(np.trapezoid(np.abs(d), t), rel=1e-6)
        assert d[k] < 0  # a positive load torque slows the drive


def test_figures_do_not_depend_on_the_units():
    """Inertias and stiffness times 1e9 (same w_a, w_r), gains and torques times 1e9: the speeds,
    times and margins stay, the torques scale (guide section 6)."""
    from cdm_cli.core.drive.as_built_response import assess_actual, load_step_figures, run_scenario

    k = 1e9
    small = DrivePlant(JM, JL, KS, cs=0.05, torque_lag_s=5e-4, delay_s=2e-4)
    big = DrivePlant(JM * k, JL * k, KS * k, cs=0.05 * k, torque_lag_s=5e-4, delay_s=2e-4)
    big_ctrl = SpeedController(ki=MIPD.ki * k, kp=MIPD.kp * k, kd=MIPD.kd * k, Td=MIPD.Td)
    a, b = assess_actual(small, MIPD), assess_actual(big, big_ctrl)
    assert b.margins.phase_margin_deg == pytest.approx(a.margins.phase_margin_deg, rel=1e-9)
    assert b.margins.ms == pytest.approx(a.margins.ms, rel=1e-9)
    assert b.load.settling_time_s == pytest.approx(a.load.settling_time_s, rel=1e-9)
    da, db = load_step_figures(small, MIPD, 0.5), load_step_figures(big, big_ctrl, 0.5 * k)
    assert db["load"].peak_deviation == pytest.approx(da["load"].peak_deviation, rel=1e-9)
    assert db["load"].recovery_time_s == pytest.approx(da["load"].recovery_time_s, rel=1e-9)
    ra = run_scenario(small, MIPD, Scenario(reference=10.0, torque_max=0.3), 0.2)
    rb = run_scenario(big, big_ctrl, Scenario(reference=10.0, torque_max=0.3 * k), 0.2)
    np.testing.assert_allclose(rb.trace.load_speed, ra.trace.load_speed, rtol=0, atol=1e-9 * 10)
    np.testing.assert_allclose(rb.trace.motor_torque, ra.trace.motor_torque * k, rtol=0, atol=1e-9 * 0.3 * k)


def test_delayed_load_step_metrics_against_the_delay_equation():
    """Peak, recovery and IAE of the load step with a 0.5 ms delay against the method-of-steps
    solution sampled on 8000 points (the metrics read off those samples here, by numpy)."""
    plant = DrivePlant(JM, JL, KS, cs=0.05, torque_lag_s=5e-4, delay_s=5e-4)
    metrics = disturbance_responses(plant, MIPD, 0.5)
    _, wl = reference_dde(plant, 0.4, 0.0, 0.5, 0.0)
    t = np.linspace(0.0, 0.4, 8001)
    d = np.abs([wl(s) for s in t])
    k = int(np.argmax(d))
    assert metrics["load"].peak_deviation == pytest.approx(d[k], rel=1e-5)
    last = np.nonzero(d > 0.02 * d[k])[0][-1]
    assert metrics["load"].recovery_time_s == pytest.approx(t[last], abs=2 * (t[1] - t[0]))
    assert metrics["load"].iae == pytest.approx(np.trapezoid(d, t), rel=1e-4)


def test_oscillation_counts_the_crossings_of_the_exact_response():
    """The PI on the damped drive rings through r; count sign changes of the exact response
    (core.response, 1e5 points) before its settling time and compare with the run's figure."""
    from cdm_cli.core.drive.as_built_loop import closed_loop
    from cdm_cli.core.drive.as_built_response import run_scenario
    from cdm_cli.core.drive.baseline import pi_controller
    from cdm_cli.core.response import StepResponse

    plant = DrivePlant.from_resonances(115.86, 152.27, Jm=4.016e-3, cs=0.05, torque_lag_s=5e-4)
    for alpha in (30.0, 50.0, 90.0):
        ctrl = pi_controller(plant, alpha)
        run = run_scenario(plant, ctrl, Scenario(reference=1.0), 0.5, step=1e-5)
        loop = closed_loop(plant, ctrl)
        exact = step_metrics(loop.reference["load"], loop.characteristic)
        t = np.linspace(0.0, exact.settling_time_s, 100_001)
        y = StepResponse(loop.reference["load"], loop.characteristic)(t) - 1.0
        signs = np.sign(y[np.abs(y) > 1e-12])
        assert run.metrics.oscillation["load_crossings"] == int(np.count_nonzero(np.diff(signs)))
