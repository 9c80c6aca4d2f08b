"""The fast as-built rows of cdm vary (core.drive.as_built_rows) against the one-plant path.

References, each computed separately from the rows:
- core.drive.as_built_response.assess_actual and load_step_figures, plant by plant: margins on the
  plant's own frequency grid with the factor angles summed everywhere, responses simulated step
  by step by core.drive.simulate (the rows run the same recursion 128 steps per product);
- the factor angles sum_i arctan2(w - Im r_i, -Re r_i) written out in the test, for the phase that
  the rows take from arg N(jw) and arg D(jw);
- core.drive.as_built_response.sampled_step_metrics and sampled_disturbance_metrics, trace by
  trace, for the row forms of the sampled metrics.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from cdm_cli.api.drive import vary_plan
from cdm_cli.core.drive import as_built_rows as rows_module
from cdm_cli.core.drive.as_built_loop import delayed_margins
from cdm_cli.core.drive.as_built_response import (
    assess_actual,
    load_step_figures,
    sampled_disturbance_metrics,
    sampled_disturbance_metrics_rows,
    sampled_step_metrics,
    sampled_step_metrics_rows,
)
from cdm_cli.core.drive.as_built_rows import _checked_phase, _grid_values, as_built_rows, delayed_margins_rows

SPEC = str(Path(__file__).resolve().parents[3] / "specs" / "measured-drive.yaml")
MARGINS = (
    "phase_margin_deg",
    "gain_margin",
    "gain_margin_lower",
    "ms",
    "mt",
    "delay_margin",
    "phase_margin_frequency_rad_s",
    "delay_margin_frequency_rad_s",
)


@pytest.fixture(scope="module")
def nominal():
    setup = vary_plan(SPEC, params={"Jl": (0.0, 0.0)}, points=1)
    return setup.plan.nominal.drive({}), setup.plan.controller


def _close(a, b, rel, abs_=0.0):
    if a is None or b is None or (isinstance(a, float) and math.isinf(a)):
        return a == b
    return a == pytest.approx(b, rel=rel, abs=abs_)


def test_rows_on_many_random_drives_are_the_one_plant_figures(nominal):
    """30 drives spread over inertia, stiffness, damping, lag and delay up to 4 times the spec's
    (some delay-free), and two at 30 times: stability equal; margins and delay margin to 1e-9
    relative; step metrics to 1e-9 (relative, or 1e-9 absolute for a zero overshoot); load-step
    figures to 1e-9 with a delay (the same recursion, rounded differently), 1e-5 without (the
    one-plant figures are refined on the exact response, the rows read off its exact samples)."""
    plant, c = nominal
    rng = np.random.default_rng(21)
    draws = rng.uniform(0.0, 1.0, (30, 5))
    plants = [
        dataclasses.replace(
            plant,
            Jl=plant.Jl * (0.6 + 0.9 * a),
            Ks=plant.Ks * (0.7 + 0.6 * b),
            cs=plant.cs * 3.0 * d,
            torque_lag_s=plant.torque_lag_s * (0.3 + 1.7 * e),
            delay_s=0.0 if k % 8 == 0 else plant.delay_s * 4.0 * f,
        )
        for k, (a, b, d, e, f) in enumerate(draws)
    ]
    plants += [dataclasses.replace(p, delay_s=30 * plant.delay_s) for p in plants[1:3]]
    rows = as_built_rows(plants, c, 0.5)
    stable = 0
    for p, row in zip(plants, rows):
        alone = assess_actual(p, c)
        assert row.actual.margins.stable == alone.margins.stable
        if not alone.margins.stable:
            assert row.disturbance is None and row.actual.load is None
            continue
        stable += 1
        for key in MARGINS:
            assert _close(getattr(row.actual.margins, key), getattr(alone.margins, key), 1e-9), key
        for out in ("load", "drive"):
            for key in ("rise_time_s", "settling_time_s", "overshoot_pct"):
                got, want = getattr(getattr(row.actual, out), key), getattr(getattr(alone, out), key)
                assert _close(got, want, 1e-9, 1e-9), (out, key)
        figures = load_step_figures(p, c, 0.5)
        tolerance = 1e-9 if p.delay_s > 0 else 1e-5
        for out in ("load", "drive"):
            for key in ("peak_deviation", "peak_time_s", "recovery_time_s", "iae"):
                assert _close(getattr(row.disturbance[out], key), getattr(figures[out], key), tolerance), (out, key)
    assert 25 <= stable < len(plants)  # both kinds are in the sample


def _factor_angles(w, roots):
    return sum(np.arctan2(w - r.imag, -r.real) for r in roots)


def test_checked_phase_is_the_sum_of_the_factor_angles():
    """Random loops with roots on both sides of the jw axis (a right-half-plane zero as the m-IPD's
    feedback numerator has one), on a fine grid: the phase from arg N and arg D equals the factor
    angles' to 1e-12 rad, and every row passes its check."""
    rng = np.random.default_rng(4)
    w = np.geomspace(1e-3, 1e3, 4000)
    for _ in range(20):
        zeros = np.array([complex(-rng.uniform(0.05, 2), rng.uniform(0.5, 3)), 0, complex(rng.uniform(0.5, 2), 0)])
        zeros[1] = zeros[0].conjugate()
        poles = np.array([0, complex(-rng.uniform(0.05, 1), rng.uniform(0.5, 3)), 0, -rng.uniform(1, 20)])
        poles[2] = poles[1].conjugate()
        num, den = np.poly(zeros).real * 0.7, np.poly(poles).real
        values = _grid_values(w, num[None, ::-1], den[None, ::-1], np.array([0.3]), zeros[None, :], poles[None, :])
        phase, ok = _checked_phase(
            w, (values[4:6], values[6:8]), zeros[None, :], poles[None, :], np.zeros(1), np.array([0.3])
        )
        want = _factor_angles(w, zeros) - _factor_angles(w, poles) - 0.3 * w
        assert ok[0]
        assert np.max(np.abs(phase[0] - want)) < 1e-12


def test_checked_phase_refuses_a_grid_that_steps_past_a_full_turn():
    """Three poles 1e-4 from the jw axis near 1 rad/s and a grid step from 0.79 to 1.26 rad/s over
    them: arg D turns there by nearly 3 pi, which np.angle sees as nearly pi; the check fails
    (the factor angles at the checked frequencies do not add up), and the row is not used."""
    upper = [complex(-1e-4, 1.0 + 1e-6 * k) for k in range(3)]
    poles = np.array(upper + [r.conjugate() for r in upper])
    w = np.geomspace(1e-2, 1e2, 41)
    w = w[np.abs(w - 1.0) > 1e-3]  # 0.794 .. 1.259 in one step
    values = _grid_values(
        w, np.ones((1, 1)), np.poly(poles).real[None, ::-1], np.zeros(1), np.zeros((1, 0)), poles[None, :]
    )
    _, ok = _checked_phase(w, (values[4:6], values[6:8]), np.zeros((1, 0)), poles[None, :], np.zeros(1), np.zeros(1))
    assert not ok[0]


def test_a_loop_the_fast_margins_cannot_resolve_goes_to_the_one_loop_method(monkeypatch):
    """A complex right-half-plane zero pair (its factor angles jump by 2 pi at w = Im r) beside an
    ordinary loop: both as delayed_margins gives them, the first through delayed_margins itself."""
    calls = []
    original = rows_module.delayed_margins

    def counted(*args, **kwargs):
        calls.append(args)
        return original(*args, **kwargs)

    monkeypatch.setattr(rows_module, "delayed_margins", counted)
    odd = (np.polymul([0.2, -0.1, 0.5], [1.0, 2.0]), np.polymul(np.polymul([1.0, 0.0], [1.0, 1.0]), [1.0, 3.0, 4.0]))
    plain = (np.polymul([0.4, 1.0], [1.0, 2.0]), odd[1])
    found = delayed_margins_rows([odd, plain], [0.05, 0.05])
    assert len(calls) == 1 and np.array_equal(calls[0][0], odd[0])
    for (num, den), m in zip([odd, plain], found):
        alone = delayed_margins(num, den, 0.05)
        assert m.stable == alone.stable
        for key in ("phase_margin_deg", "ms", "mt", "delay_margin"):
            assert _close(getattr(m, key), getattr(alone, key), 1e-9), key


def test_row_metrics_are_the_trace_metrics_bit_for_bit():
    """Rows of different lengths in one array (the rest padded with junk): each row's metrics are
    sampled_step_metrics and sampled_disturbance_metrics of its own trace, exactly."""
    rng = np.random.default_rng(8)
    ends = rng.integers(2, 300, 30)
    width = int(ends.max())
    h = rng.uniform(1e-3, 1e-1, ends.size)
    t = np.arange(width)[None, :] * h[:, None]
    y = 1.0 - np.exp(-t * rng.uniform(0.5, 5, (ends.size, 1))) * np.cos(t * rng.uniform(1, 20, (ends.size, 1)))
    padded = y.copy()
    padded[np.arange(width)[None, :] >= ends[:, None]] = 7.0  # never read
    steps = sampled_step_metrics_rows(t, padded, 1.0, ends)
    loads = sampled_disturbance_metrics_rows(t, padded - 1.0, ends)
    for k, n in enumerate(ends):
        assert repr(steps[k]) == repr(sampled_step_metrics(t[k, :n], y[k, :n], 1.0))
        assert repr(loads[k]) == repr(sampled_disturbance_metrics(t[k, :n], y[k, :n] - 1.0))


def test_the_nominal_row_carries_the_delay_margins_of_cdm_design():
    """The unchanged drive's row gives the delay margins that `cdm design` reports for the same spec
    (core.drive.as_built_loop.delayed_margins on the one plant, and the rational loop's), to 1e-12;
    measured-drive's is 1.58 ms as built (the figure of the independent exact-delay computation)."""
    from cdm_cli.api.drive import design, vary

    row = vary(SPEC, params={"Jl": (0.0, 0.0)}, points=1).to_dict()["rows"][0]
    alone = design(SPEC).to_dict()
    assert row["as_built_delay_margin_s"] == pytest.approx(alone["actual"]["robustness"]["delay_margin_s"], rel=1e-12)
    assert row["ideal_delay_margin_s"] == pytest.approx(alone["robustness"]["delay_margin_s"], rel=1e-12)
    assert row["as_built_delay_margin_s"] == pytest.approx(1.58e-3, abs=0.005e-3)


def test_streamed_rows_are_the_json_round_trip_of_the_rows():
    """VaryRun's rows (made plain without a JSON round trip) equal _json_data of the same row dicts,
    rows whose drive as built is unstable (null margins; 26 to 31 times the delay) beside their
    stable ideal loops."""
    import json

    from cdm_cli.api._shared import _json_data
    from cdm_cli.api.drive import VaryRun
    from cdm_cli.report.drive import vary_row_to_dict

    setup = vary_plan(SPEC, params={"Jl": ("normal", 0.1), "delay_s": (25.0, 30.0)}, samples=30, seed=2)
    streamed = [row for block in VaryRun(setup, keep_points=False).row_blocks() for row in block]
    names = [p.name for p in setup.plan.parameters]
    wanted = _json_data([vary_row_to_dict(r, names, False, setup.plan) for r in setup.block(0)])
    assert json.dumps(streamed) == json.dumps(wanted)
    assert any(r["as_built_stable"] is False for r in streamed)
