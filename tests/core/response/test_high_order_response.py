"""Step responses of high orders against a chain of first-order lags simulated in the test.

The loop is `cdm loop` on the plant 1/(s + 1)^n with Ac = 1, Bc = k = 0.5: the reference
response is Ba/P with P = (s + 1)^n + k and Ba = P(0) = 1 + k. Two independent references:

- direct simulation: the chain x1' = -x1 + u, x_i' = -x_i + x_(i-1), y = x_n, closed by
  u = (1 + k) r - k y, stepped exactly (zero-order hold of the constant r) with
  scipy.linalg.expm on a fine grid. Its matrix is bidiagonal plus one corner entry, so this
  is well conditioned at any order; the metrics are read off the grid with interpolation.
- closed form: the roots of P are p_m = -1 + k^(1/n) e^(j (2m + 1) pi / n) exactly, and the
  residue of 1/(s P) at p_m is (p_m + 1) / (-n k p_m), since P'(p) = n (p + 1)^(n - 1).

Before the modal expansion was checked, order 50 gave 3825 % overshoot at t = 0 and a rise
time of 0 (np.roots of P is wrong there by ~0.5); the truth is ~49.6 % and 11.64 s.
"""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app
from cdm_cli.core.response import StepResponse, step_metrics
from cdm_cli.errors import InfeasibleDesign

GAIN = 0.5


def _loop_polynomial(n):
    """(s + 1)^n + k, highest power first; exact in floats up to n = 56 (binomials below 2^53)."""
    p = np.array([math.comb(n, i) for i in range(n + 1)], dtype=float)
    p[-1] += GAIN
    return p


def _closed_form(n, t):
    p = -1.0 + GAIN ** (1.0 / n) * np.exp(1j * (2 * np.arange(n) + 1) * np.pi / n)
    weights = (p + 1.0) / (-n * GAIN * p)
    return 1.0 + (1.0 + GAIN) * (np.exp(np.multiply.outer(t, p)) @ weights).real


def _chain(n, end, dt):
    """y on the grid 0, dt, .., end of the chain of n lags closed by u = (1 + k) r - k y."""
    from scipy.linalg import expm

    a = -np.eye(n) + np.eye(n, k=-1)
    a[0, -1] = -GAIN
    b = np.zeros(n)
    b[0] = 1.0 + GAIN
    step = expm(a * dt)
    forced = np.linalg.solve(a, (step - np.eye(n)) @ b)  # int_0^dt e^{A s} ds b
    count = int(round(end / dt))
    y = np.empty(count + 1)
    x = np.zeros(n)
    for i in range(count + 1):
        y[i] = x[-1]
        x = step @ x + forced
    return np.linspace(0.0, count * dt, count + 1), y


def _grid_metrics(t, y, final=1.0):
    """Rise 10-90 %, 2 % settling (both interpolated linearly) and overshoot (the grid
    maximum refined by a parabola through its neighbours), relative to the final value 1."""

    def first(level):
        i = int(np.argmax(y >= level))
        return t[i - 1] + (level - y[i - 1]) * (t[i] - t[i - 1]) / (y[i] - y[i - 1])

    top = int(np.argmax(y))
    y0, y1, y2 = y[top - 1], y[top], y[top + 1]
    peak = y1 + (y0 - y2) ** 2 / (8.0 * (2.0 * y1 - y0 - y2))
    outside = np.nonzero(np.abs(y - final) > 0.02)[0][-1]
    e0, e1 = abs(y[outside] - final) - 0.02, abs(y[outside + 1] - final) - 0.02
    settle = t[outside] + e0 * (t[outside + 1] - t[outside]) / (e0 - e1)
    return first(0.9) - first(0.1), settle, 100.0 * (peak - final)


@pytest.mark.parametrize("n", [10, 20, 30, 40, 50, 60])
def test_metrics_match_a_simulated_chain_of_lags(n):
    dt, end = 0.005, 9.0 * n + 120.0
    t, y = _chain(n, end, dt)
    assert abs(y[-1] - 1.0) < 1e-3  # the simulation reaches the end of the slow tail
    rise, settle, overshoot = _grid_metrics(t, y)
    m = step_metrics([1.0 + GAIN], _loop_polynomial(n))
    assert m.rise_time_s == pytest.approx(rise, rel=1e-6)
    assert m.settling_time_s == pytest.approx(settle, rel=1e-6)
    assert m.overshoot_pct == pytest.approx(overshoot, abs=1e-5)
    if n == 50:  # the figures quoted in the module docstring, from the simulation
        assert rise == pytest.approx(11.642, abs=1e-3) and overshoot == pytest.approx(49.632, abs=1e-3)


@pytest.mark.parametrize("n", [10, 20, 30, 40, 45, 50, 55, 60])
def test_response_matches_the_closed_form_within_its_stated_accuracy(n):
    """The response is right to its own a posteriori accuracy, which is below 1e-6."""
    response = StepResponse([1.0 + GAIN], _loop_polynomial(n))
    t = np.linspace(0.0, 6.0 * n, 1201)
    error = np.max(np.abs(response(t) - _closed_form(n, t)))
    assert response.accuracy < 1e-6
    assert error <= max(response.accuracy, 1e-12)
    assert response(0.0) == pytest.approx(0.0, abs=max(response.accuracy, 1e-12))  # strictly proper: y(0) = 0
    scattered = np.array([0.37, 5.1, 33.3, 2.0 * n + 0.123])  # off any grid
    assert np.max(np.abs(response(scattered) - _closed_form(n, scattered))) <= max(response.accuracy, 1e-12)


def test_modal_expansion_is_kept_for_low_orders_and_rejected_for_high_ones():
    """At order 10 the partial fractions are exact and fast; at 50 they reproduce G so badly
    (y(0) = 38 instead of 0) that the state-space fallback is used."""
    assert StepResponse([1.0 + GAIN], _loop_polynomial(10))._use_modal
    high = StepResponse([1.0 + GAIN], _loop_polynomial(50))
    assert not high._use_modal
    assert abs(high.final_value + np.sum(high._weights).real) > 1.0  # the modal y(0)


def test_orders_beyond_the_precision_are_refused():
    """At order 70 the coefficients (above 2^53) and the realization no longer fix the response
    to 1e-6: refused with InfeasibleDesign (exit 3) rather than reported."""
    with pytest.raises(InfeasibleDesign, match="order-70"):
        StepResponse([1.0 + GAIN], _loop_polynomial(70))


def _loop_spec(path, n):
    den = [math.comb(n, i) for i in range(n + 1)]
    path.write_text(f"name: lag{n}\nplant:\n  num: [1]\n  den: {den}\ncontroller:\n  Ac: [1]\n  Bc: [{GAIN}]\n")
    return path


def test_cdm_loop_on_fifty_lags(tmp_path):
    """`cdm loop` on 1/(s + 1)^50 with Bc = 0.5: the chain simulation's numbers, never 3825 %."""
    result = CliRunner().invoke(app, ["loop", str(_loop_spec(tmp_path / "lag50.yaml", 50)), "-f", "json"])
    assert result.exit_code == 0, result.output
    step = json.loads(result.stdout)["reference_step"]
    t, y = _chain(50, 600.0, 0.005)
    rise, settle, overshoot = _grid_metrics(t, y)
    assert step["rise_time_s"] == pytest.approx(rise, rel=1e-6)
    assert step["overshoot_pct"] == pytest.approx(overshoot, abs=1e-5)


def test_cdm_loop_refuses_seventy_lags(tmp_path):
    result = CliRunner().invoke(app, ["loop", str(_loop_spec(tmp_path / "lag70.yaml", 70))])
    assert result.exit_code == 3, result.output
    assert "order-70" in result.output


def test_unstable_cluster_has_no_metrics_and_a_correct_response():
    """(s + 1)^4 (s - 0.1) goes to the state-space path (its residues cancel). Unstable: no
    metrics, and the samples for a picture match the cascade x1' = 0.1 x1 + u,
    x_(i+1)' = -x_(i+1) + x_i, y = x5, integrated by scipy.linalg.expm of the cascade."""
    from scipy.linalg import expm

    from cdm_cli.core.response import step_samples

    den = np.polymul([1.0, 4.0, 6.0, 4.0, 1.0], [1.0, -0.1])
    assert step_metrics([1.0], den) is None
    t, y = step_samples([1.0], den, points=50)
    a = np.diag([0.1, -1.0, -1.0, -1.0, -1.0]) + np.eye(5, k=-1)
    augmented = np.zeros((6, 6))  # [x; u] with u' = 0: e^{M t} gives the forced response
    augmented[:5, :5], augmented[0, 5] = a, 1.0
    reference = np.array([expm(augmented * tk)[4, 5] for tk in t])
    assert np.max(np.abs(y - reference)) <= 1e-9 * np.max(np.abs(reference))


@pytest.mark.parametrize("unit", [1e-3, 1e3, 1e5])
def test_time_unit_does_not_change_the_high_order_answer(unit):
    """Theorem 4 of paper 001: P(unit s) has the response of P in the time t / unit, so every
    time scales by unit and the overshoot stays. At order 50 the coefficients then spread over
    150 decades (np.roots of them loses the small poles unless time is normalized first)."""
    base = _loop_polynomial(50)
    scaled = base * unit ** np.arange(50, -1, -1)
    m1, m2 = step_metrics([1.0 + GAIN], base), step_metrics([1.0 + GAIN], scaled)
    assert m2.rise_time_s == pytest.approx(unit * m1.rise_time_s, rel=1e-7)
    assert m2.settling_time_s == pytest.approx(unit * m1.settling_time_s, rel=1e-7)
    assert m2.overshoot_pct == pytest.approx(m1.overshoot_pct, abs=1e-5)
