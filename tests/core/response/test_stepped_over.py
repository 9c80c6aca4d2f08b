"""Crossings, peaks and band exits that a coarse grid steps over are still found.

The step-metric engine samples each response at eight samples per shortest time
constant and refines every crossing on the exact response. What the samples
miss, a bound of |y''| catches (`response._Chords`): on an interval of width h,
y departs from its chord by at most h^2/8 max|y''|. These tests give the engine
grids far too coarse on purpose and compare with the closed form of the
second-order step response (zeta = 0.3, omega_n = 1):

    y(t) = 1 - e^{-zeta t} (cos(w_d t) + zeta / sqrt(1 - zeta^2) sin(w_d t)),
    w_d = sqrt(1 - zeta^2), first peak at pi / w_d, overshoot exp(-pi zeta / w_d).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from cdm_cli.core.response import StepResponse
from cdm_cli.core.response.grids import _grid_metrics

ZETA = 0.3
W_D = math.sqrt(1.0 - ZETA**2)


def closed_form(t: float) -> float:
    return 1.0 - math.exp(-ZETA * t) * (math.cos(W_D * t) + ZETA / W_D * math.sin(W_D * t))


RESPONSE = StepResponse([1.0], [1.0, 2.0 * ZETA, 1.0])


def engine_functions(response: StepResponse):
    """What _grid_metrics asks of a response: member(s, rows, order), the derivatives of the orders
    order and order + 1 at s, and curvature_bound(rows, at, order), sum_i |w_i p_i^k| e^{Re p_i t},
    a bound of the k-th derivative of y from t = at on (k = order)."""

    def member(s: np.ndarray, rows: np.ndarray, order: int):
        d = response.derivatives(s, (order, order + 1))
        return d[0], d[1]

    def curvature_bound(rows: np.ndarray, at: np.ndarray, order: int = 2) -> np.ndarray:
        size = np.abs(response.weights * response.poles**order)
        return np.sum(size * np.exp(response.poles.real * np.asarray(at)[..., None]), axis=-1)

    return member, curvature_bound


member, curvature_bound = engine_functions(RESPONSE)


def metrics(samples, bound=True):
    t = np.array([samples], dtype=float)
    y = RESPONSE(t)
    last = np.array([t.shape[1] - 1])
    return _grid_metrics(t, y, last, member, np.array([1e-9]), curvature_bound if bound else None)


def test_the_closed_form_is_the_response():
    t = np.linspace(0.0, 30.0, 301)
    assert np.max(np.abs(RESPONSE(t) - [closed_form(s) for s in t])) < 1e-12


def test_a_first_peak_between_two_lower_samples_is_found():
    # Samples around the second peak (t = 3 pi / w_d) but none near the first (pi / w_d).
    samples = [0.0, 1.5, 5.5, 3.0 * math.pi / W_D, 12.0, 40.0, 80.0]
    samples.sort()
    first_peak = math.pi / W_D
    assert max(RESPONSE(np.array(samples))) < closed_form(first_peak) - 0.2  # the samples miss it
    rise, settling, overshoot, peak, when = metrics(samples)
    assert overshoot[0] == pytest.approx(100.0 * math.exp(-math.pi * ZETA / W_D), rel=1e-10)
    assert when[0] == pytest.approx(first_peak, rel=1e-10)
    # Without the bound the engine takes the highest sample's peak, the second one.
    assert metrics(samples, bound=False)[2][0] < 0.2 * overshoot[0]


def test_a_crossing_between_two_samples_below_the_level_is_found():
    # y(0) = 0 and the first trough (t = 2 pi / w_d, y = 1 - exp(-2 pi zeta / w_d) = 0.861)
    # are both below 90 %: the first 90 % crossing, near t = 1.6, lies between them.
    trough = 2.0 * math.pi / W_D
    samples = [0.0, trough, trough + 0.5, 40.0, 80.0]
    assert closed_form(trough) < 0.9
    ten = brentq(lambda s: closed_form(s) - 0.1, 0.0, 2.0, xtol=1e-15)
    ninety = brentq(lambda s: closed_form(s) - 0.9, 0.0, math.pi / W_D, xtol=1e-15)
    rise = metrics(samples)[0][0]
    assert rise == pytest.approx(ninety - ten, rel=1e-10)
    assert metrics(samples, bound=False)[0][0] > trough - 1.0  # the grid alone crosses after the trough


def test_a_band_exit_between_two_samples_inside_the_band_is_found():
    # The last exit from the 2 % band: the last t with |y - 1| = 0.02 (a dense scan brackets it).
    dense = np.linspace(0.0, 40.0, 400_001)
    outside = np.nonzero(np.abs(RESPONSE(dense) - 1.0) > 0.02)[0][-1]
    exact = brentq(lambda s: abs(closed_form(s) - 1.0) - 0.02, dense[outside], dense[outside + 1], xtol=1e-15)
    # Samples that straddle the last excursion out of the band, both inside it.
    inside = [s for s in np.arange(0.0, 40.0, 0.05) if abs(closed_form(s) - 1.0) <= 0.02 and s > exact - 3.0]
    before = max(s for s in inside if s < exact - 0.6)
    samples = [0.0, 0.5, 1.0, 2.0, before, exact + 0.9, 30.0, 60.0]
    values = [abs(closed_form(s) - 1.0) for s in samples[4:]]
    assert max(values) <= 0.02  # no sample after t = 2 is outside the band
    settling = metrics(sorted(samples))[1][0]
    assert settling == pytest.approx(exact, rel=1e-10)


def test_a_response_that_starts_inside_the_band_and_leaves_it_between_samples():
    """G = 1 + k s / (s^2 + 2 zeta s + 1), k = 0.05: y(t) = 1 + k e^{-zeta t} sin(w_d t) / w_d starts
    at 1, inside the 2 % band, leaves it near t = 1.2 and is back for good before t = 10. On
    samples that are all inside the band the settling time is still the last exit (closed form +
    brentq on a dense scan)."""
    k = 0.05
    biproper = StepResponse([1.0, 2.0 * ZETA + k, 1.0], [1.0, 2.0 * ZETA, 1.0])

    def exact(s: float) -> float:
        return 1.0 + k * math.exp(-ZETA * s) * math.sin(W_D * s) / W_D

    own_member, own_bound = engine_functions(biproper)
    dense = np.linspace(0.0, 20.0, 200_001)
    outside = np.nonzero(np.abs([exact(s) - 1.0 for s in dense]) > 0.02)[0]
    assert outside.size  # it does leave the band
    last_exit = brentq(lambda s: abs(exact(s) - 1.0) - 0.02, dense[outside[-1]], dense[outside[-1] + 1], xtol=1e-15)
    samples = np.array([[0.0, 12.0, 40.0]])
    assert np.all(np.abs(biproper(samples) - 1.0) <= 0.02)  # no sample outside the band
    metrics = _grid_metrics(samples, biproper(samples), np.array([2]), own_member, np.array([1e-9]), own_bound)
    assert metrics[1][0] == pytest.approx(last_exit, rel=1e-10)
