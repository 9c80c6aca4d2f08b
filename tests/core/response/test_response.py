"""Step responses and metrics against closed forms and an independent simulation."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from cdm_cli.core.poly.ratios import coefficients_from_ratios
from cdm_cli.core.response import StepResponse, step_metrics


def test_first_order_closed_form():
    """1/(T s + 1): y = 1 - exp(-t/T); rise T ln 9, 2 % settling T ln 50, no overshoot."""
    T = 0.37
    m = step_metrics([1.0], [T, 1.0])
    assert m.rise_time_s == pytest.approx(T * math.log(9.0), rel=1e-12)
    assert m.settling_time_s == pytest.approx(T * math.log(50.0), rel=1e-12)
    assert m.overshoot_pct == 0.0
    assert m.peak_time_s is None


def test_second_order_overshoot_and_peak_time():
    """w^2/(s^2 + 2 z w s + w^2): overshoot exp(-z pi / sqrt(1 - z^2)), peak at pi / w_d."""
    zeta, w = 0.3, 2.0
    m = step_metrics([w**2], [1.0, 2 * zeta * w, w**2])
    assert m.overshoot_pct == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-10)
    assert m.peak_time_s == pytest.approx(math.pi / (w * math.sqrt(1 - zeta**2)), rel=1e-9)


def test_nominal_fifth_order_rise_time_is_1_1160_not_1_0962():
    """Eq. (8) quotes 1.0962 for [2.5, 2, 2, 2], tau = 1; the exact 10-90 % rise time is 1.1160
    (papers README). Independent check: a fine-grid python-control simulation, interpolated."""
    import control

    den = coefficients_from_ratios([2.5, 2, 2, 2], 1.0)
    m = step_metrics([den[-1]], den)
    assert m.rise_time_s == pytest.approx(1.1160, abs=5e-5)
    t = np.linspace(0, 20, 400_001)
    _, y = control.step_response(control.tf([den[-1]], den), T=t)
    t10, t90 = np.interp(0.1, y[:50_000], t[:50_000]), np.interp(0.9, y[:100_000], t[:100_000])
    assert m.rise_time_s == pytest.approx(t90 - t10, abs=1e-6)


def test_modal_and_matrix_exponential_paths_agree():
    den = coefficients_from_ratios([2.5, 2, 2, 2], 1.0)
    modal = StepResponse([0.3, den[-1]], den)
    assert modal._use_modal
    exact = StepResponse([0.3, den[-1]], den)
    exact._use_modal = False
    exact._build_state_space(den, np.array([0.3, den[-1]]))
    t = np.linspace(0, 10, 23)
    np.testing.assert_allclose(modal(t), exact(t), atol=1e-12)


def test_repeated_poles_use_the_matrix_exponential():
    """(s + 1)^4: residues cancel; y = 1 - e^-t (1 + t + t^2/2 + t^3/6) in closed form."""
    response = StepResponse([1.0], [1, 4, 6, 4, 1])
    assert not response._use_modal
    t = np.array([0.5, 1.0, 3.0, 7.0])
    expected = 1 - np.exp(-t) * (1 + t + t**2 / 2 + t**3 / 6)
    np.testing.assert_allclose(response(t), expected, atol=1e-12)


def test_unstable_system_has_no_metrics():
    assert step_metrics([1.0], [1.0, -1.0]) is None
    assert step_metrics([1.0], [1.0, 0.0, 1.0]) is None


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(1.8, 4.0), min_size=1, max_size=6), st.floats(0.05, 20.0))
def test_theorem_4_time_scaling(gammas, tau):
    """Theorem 4 of paper 001 / eq. (3) of paper 000: tau scales every time metric linearly."""
    unit = coefficients_from_ratios(gammas, 1.0)
    scaled = coefficients_from_ratios(gammas, tau)
    m1 = step_metrics([unit[-1]], unit)
    m2 = step_metrics([scaled[-1]], scaled)
    assert m2.rise_time_s == pytest.approx(tau * m1.rise_time_s, rel=1e-8)
    assert m2.settling_time_s == pytest.approx(tau * m1.settling_time_s, rel=1e-8)
    assert m2.overshoot_pct == pytest.approx(m1.overshoot_pct, rel=1e-6, abs=1e-9)


def test_double_pole_closed_form():
    """4/(s+2)^2: y = 1 - e^(-2t)(1 + 2t); with u = 2t the 10 % and 90 % levels are the roots of
    e^-u (1 + u) = 0.9 and 0.1, u = 0.531812 and 3.889720, so the rise time is 1.678954."""
    m = step_metrics([1.0], [0.25, 1.0, 1.0])
    assert m.rise_time_s == pytest.approx((3.8897202 - 0.5318116) / 2, abs=1e-6)
    assert m.overshoot_pct == 0.0


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(1.6, 3.5), min_size=2, max_size=5), st.lists(st.floats(0.0, 0.5), min_size=1, max_size=4))
def test_family_metrics_equal_the_metrics_of_each_member(gammas, curvatures):
    """y + c y'' is the step response of (1 + c s^2) G: both routes must give the same metrics."""
    from cdm_cli.core.response import family_step_metrics

    den = coefficients_from_ratios(gammas, 1.0)
    base = StepResponse([den[-1]], den)
    assume(base.stable)
    rows = family_step_metrics(base, curvatures)
    for k, c in enumerate(curvatures):
        single = step_metrics(np.polymul([c, 0.0, 1.0], [den[-1]]), den)
        assert rows.rise_time[k] == pytest.approx(single.rise_time_s, rel=1e-9)
        assert rows.settling_time[k] == pytest.approx(single.settling_time_s, rel=1e-9)
        assert rows.overshoot_pct[k] == pytest.approx(single.overshoot_pct, rel=1e-7, abs=1e-9)


def _tune_rows():
    """Load and drive responses of m-IPD designs with gamma_4 free over the whole tau range
    (the rows `cdm tune` evaluates), for two plants and two gamma_3."""
    from cdm_cli.core.drive.families import design_mipd_free_gamma4, free_tau_interval, tau_grid
    from cdm_cli.core.drive.twomass import TwoMassPlant, closed_loop_polynomial, output_numerators

    rows = []
    for q, g3 in ((0.5, 2.0), (0.8, 4.5), (0.626, 6.0)):
        plant = TwoMassPlant.from_q(q)
        low, high = free_tau_interval((2.5, 2.0, g3))
        for tau in tau_grid(low, high, 30):
            design = design_mipd_free_gamma4(plant, (2.5, 2.0, g3), float(tau))
            closed = closed_loop_polynomial(q, design.gains)
            numerators = output_numerators(design.gains)
            rows += [(numerators["load"], closed), (numerators["drive"], closed)]
    return rows


def _settling_by_dense_samples(num, den, near: float) -> tuple[float, float]:
    """The last sample outside the 2 % band on a grid of 2e-4 time constants around `near`,
    and the largest |y - 1| of the samples after it: an independent check of a settling time."""
    response = StepResponse(num, den)
    step = 2e-4 * response.time_scale()
    t = np.arange(max(near - 2000 * step, 0.0), near + 2000 * step, step)
    y = response(t) / response.final_value
    outside = np.abs(y - 1.0) > 0.02
    last = int(np.nonzero(outside)[0][-1])
    return float(t[last]), float(np.max(np.abs(y[last + 1 :] - 1.0)))


def test_rows_engine_agrees_with_step_metrics():
    """step_metrics_rows (row-vectorized, graded grids cut by the transient bound) against
    uniform_step_metrics, one row at a time (uniform grid on the whole horizon): the same rise
    times, overshoot and peak times to 1e-9. Settling times agree to 1e-9, or, where a
    uniform grid of eight samples per time constant stepped over a brief exit from the
    band, the batched value is the last exit on a grid 1,000 times finer (checked there)."""
    from cdm_cli.core.response import step_metrics_rows, uniform_step_metrics

    rows = _tune_rows()
    batched = step_metrics_rows([n for n, _ in rows], [d for _, d in rows])
    assert len(batched) == len(rows)
    moved = 0
    for (num, den), fast in zip(rows, batched):
        single = uniform_step_metrics(num, den)
        assert (single is None) == (fast is None)
        if single is None:
            continue
        assert fast.rise_time_s == pytest.approx(single.rise_time_s, rel=1e-9)
        assert fast.overshoot_pct == pytest.approx(single.overshoot_pct, rel=1e-9, abs=1e-9)
        assert fast.final_value == pytest.approx(single.final_value, rel=1e-12)
        assert (fast.peak_time_s is None) == (single.peak_time_s is None)
        if fast.peak_time_s is not None:
            assert fast.peak_time_s == pytest.approx(single.peak_time_s, rel=1e-9)
            assert fast.peak == pytest.approx(single.peak, rel=1e-12)
        if fast.settling_time_s != pytest.approx(single.settling_time_s, rel=1e-9):
            moved += 1
            last, after = _settling_by_dense_samples(num, den, fast.settling_time_s)
            assert fast.settling_time_s == pytest.approx(last, abs=4e-4 * StepResponse(num, den).time_scale())
            assert after <= 0.02
    assert moved <= len(rows) // 20


def test_rows_engine_falls_back_per_row():
    """Rows the modal expansion cannot serve (biproper, unstable, high order) give what the
    uniform engine gives."""
    from cdm_cli.core.response import step_metrics_rows, uniform_step_metrics

    high = np.poly(-np.ones(40)) + np.r_[np.zeros(40), 0.5]
    nums = [[1.0, 2.0], [1.0], [1.0], [0.5]]
    dens = [[1.0, 3.0], [1.0, -1.0], [1.0, 2.0, 1.0], high]
    for fast, (num, den) in zip(step_metrics_rows(nums, dens), zip(nums, dens)):
        assert fast == uniform_step_metrics(num, den)
