"""The CDM polynomial toolkit against paper 001's numbers, closed forms and independent computations."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from cdm_cli.cli import app
from cdm_cli.core.poly.analysis import analyze, magnitude_shape, theorem5_ratios
from cdm_cli.core.poly.ratios import coefficients_from_ratios
from cdm_cli.core.poly.search import OVERSHOOT_TOLERANCE, overshoot_fraction, smallest_nonovershooting_gamma1
from cdm_cli.core.poly.sensitivity import ratio_sensitivities
from cdm_cli.core.poly.target import compose_target, preset_ratios
from cdm_cli.core.response import StepResponse, step_metrics

runner = CliRunner()


def _json(*args):
    result = runner.invoke(app, [*args, "--format", "json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


# -- analyze --------------------------------------------------------------------
def test_analyze_paper_001_example_on_the_command_line():
    """Paper 001, 2.4: [0.25 1 2 2 1 0.2] -> gamma = [2.5, 2, 2, 2], tau = 5, gamma* = [0.5, 0.9, 1, 0.5]."""
    data = _json("analyze", "0.25", "1", "2", "2", "1", "0.2")
    assert data["gamma"] == pytest.approx([2.5, 2, 2, 2], rel=1e-15)
    assert data["tau"] == pytest.approx(5.0, rel=1e-15)
    assert data["gamma_star"] == pytest.approx([0.5, 0.9, 1.0, 0.5], rel=1e-15)
    assert data["beta"] == pytest.approx([0.2, 0.5, 1.0, 2.0, 4.0], rel=1e-15)
    assert data["stable"] is True
    assert data["lipatov_sokolov"]["theorem1"]["holds"] is True
    assert data["lipatov_sokolov"]["theorem3"]["holds"] is False
    # Its step response is the nominal 5th-order one stretched by tau = 5 (Theorem 4).
    assert data["step"]["rise_time_s"] == pytest.approx(5 * 1.11600, abs=5 * 5e-5)


def test_roots_and_damping_against_a_known_factorization():
    """(s + 1)(s^2 + s + 1): roots -1 and -1/2 +- j sqrt(3)/2; damping 1 and 1/2."""
    result = analyze(np.polymul([1, 1], [1, 1, 1]))
    dampings = sorted(r.damping for r in result.roots)
    assert dampings == pytest.approx([0.5, 0.5, 1.0], rel=1e-12)
    assert result.stable


def test_lipatov_sokolov_indices():
    """gamma = [3, 0.3, 3]: gamma_1 gamma_2 = 0.9 <= 1, so Theorem 3 proves instability at i = 1;
    Theorem 1 fails at i = 1 (sqrt(0.9) < 1.4656). The exact test agrees: unstable."""
    coefficients = coefficients_from_ratios([3, 0.3, 3], 1.0)
    result = analyze(coefficients)
    assert result.verdicts["theorem3"].holds and result.verdicts["theorem3"].index == 1
    assert not result.verdicts["theorem1"].holds and result.verdicts["theorem1"].index == 1
    assert result.stable is False and result.step is None


def test_theorem_8_all_real_roots():
    coefficients = coefficients_from_ratios([4.5, 5, 6, 4.1], 1.0)
    result = analyze(coefficients)
    assert result.verdicts["theorem8"].holds
    assert all(abs(r.value.imag) < 1e-9 for r in result.roots)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(0.5, 6.0), min_size=2, max_size=7))
def test_sufficient_conditions_never_contradict_the_exact_test(gammas):
    result = analyze(coefficients_from_ratios(gammas, 1.0))
    if result.verdicts["theorem1"].holds or result.verdicts["theorem2"].holds:
        assert result.stable
    if result.verdicts["theorem3"].holds:
        assert not result.stable
    if result.verdicts["theorem8"].holds:
        assert all(abs(r.value.imag) <= 1e-7 * abs(r.value) for r in result.roots)
    if result.magnitude.corollary_6 or result.magnitude.appendix_a:
        assert result.magnitude.monotone


def test_magnitude_shape_against_a_dense_grid():
    """1/(s^2 + 0.5 s + 1): resonant peak at w = sqrt(1 - 2 zeta^2) = 0.9354 (zeta = 0.25)."""
    shape = magnitude_shape([1.0, 0.5, 1.0])
    assert not shape.monotone
    assert shape.peak_frequency == pytest.approx(math.sqrt(1 - 2 * 0.25**2), rel=1e-9)
    assert magnitude_shape(coefficients_from_ratios([2.5, 2, 2, 2], 1.0)).monotone


def test_analyze_rejects_zero_coefficients_with_exit_2():
    result = runner.invoke(app, ["analyze", "1", "0", "1"])
    assert result.exit_code == 2 and "non-zero" in result.output
    assert runner.invoke(app, ["analyze", "1", "x", "1"]).exit_code == 2
    assert runner.invoke(app, ["analyze", "1", "2"]).exit_code == 2


def test_negative_coefficients_are_numbers_not_options():
    data = _json("analyze", "1", "-2", "3")
    assert data["stable"] is False


# -- target ---------------------------------------------------------------------
def test_eighth_order_example_of_paper_001():
    """Paper 001, 3.2: Theorem 5 (ii) with alpha_1 = 2.2, n = 8, tau = 2.83. The printed a_8 = 0.006 is
    a misprint (that polynomial is unstable); the alpha list gives a_8 = 0.000601 with the rounded
    ratios printed, 0.000599 with the exact ones. Overshoot < 1 % (0.23-0.24 %), 2 % settling ~ 4.7 s."""
    assert theorem5_ratios(8, 2.2) == pytest.approx([2.2, 1.695, 1.555, 1.521, 1.555, 1.695, 2.2], abs=1e-3)
    data = _json("target", "--order", "8", "--preset", "theorem5", "--gamma1", "2.2", "--tau", "2.83")
    assert data["coefficients"][0] == pytest.approx(0.000599, abs=1e-6)
    assert data["coefficients"][1:] == pytest.approx(
        [0.011, 0.089, 0.432, 1.348, 2.763, 3.64, 2.83, 1], rel=1e-3, abs=3e-4
    )
    assert 0.2 < data["response"]["overshoot_pct"] < 1.0
    assert data["response"]["settling_time_s"] == pytest.approx(4.7, abs=0.05)
    printed = [0.006, 0.011, 0.089, 0.432, 1.348, 2.763, 3.64, 2.83, 1]
    assert analyze(printed).stable is False
    rounded = compose_target([2.2, 1.695, 1.555, 1.521, 1.555, 1.695, 2.2], tau=2.83)
    assert rounded.coefficients[0] == pytest.approx(0.000601, abs=5e-7)


def test_rise_time_target_uses_the_exact_constant_not_1_0962():
    """Nominal 5th order: tau = t_r / 1.1160 (the exact 10-90 % rise time at tau = 1), not eq. (8)."""
    data = _json("target", "--order", "5", "--rise-time", "2.0")
    assert data["tau"] == pytest.approx(2.0 / 1.1160, rel=5e-5)
    assert data["response"]["rise_time_s"] == pytest.approx(2.0, rel=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.sampled_from(["nominal", "kessler"]), st.integers(3, 9), st.floats(0.01, 50.0))
def test_target_meets_its_settling_time_when_simulated_directly(preset, order, settling):
    """Theorem 4 scaling, checked by simulating the scaled polynomial itself."""
    target = compose_target(preset_ratios(preset, order), settling_time=settling)
    direct = step_metrics([1.0], target.coefficients)
    assert direct.settling_time_s == pytest.approx(settling, rel=1e-8)
    assert direct.overshoot_pct == pytest.approx(target.response.overshoot_pct, rel=1e-6, abs=1e-9)


def test_a_huge_or_tiny_a0_scales_the_target_and_not_its_response():
    """(A.8) is linear in a0: a_k = a0 tau^k / prod gamma_j^(k-j). The nominal 4th order at tau = 1
    is [8, 80, 400, 1000, 1000] a0 / 1000 (paper 001's recursion by hand). a0 = 1e200 had been
    refused as outside double precision (the recursion squared a_k = 1e200), with 'nan' in the
    message; the response of a0/P does not depend on a0."""
    unit = [8.0, 80.0, 400.0, 1000.0, 1000.0]
    for a0 in (1e200, 1e-300, 1.0):
        data = _json("target", "--order", "4", "--tau", "1", "--a0", repr(a0))
        assert data["coefficients"] == pytest.approx([c * a0 / 1000 for c in unit], rel=4e-16 * 4)
        assert data["response"]["rise_time_s"] == pytest.approx(
            _json("target", "--order", "4", "--tau", "1")["response"]["rise_time_s"], rel=1e-15
        )
    result = runner.invoke(app, ["target", "--order", "8", "--tau", "1e5", "--a0", "1e300"])
    assert result.exit_code == 3 and "(inf .. 1e+300)" in result.stderr  # a_8 = 1e300 1e40 / ... overflows


def test_target_needs_exactly_one_time_spec():
    assert runner.invoke(app, ["target", "--order", "5"]).exit_code == 2
    assert runner.invoke(app, ["target", "--order", "5", "--tau", "1", "--rise-time", "1"]).exit_code == 2
    assert runner.invoke(app, ["target", "--order", "5", "--preset", "theorem5", "--tau", "1"]).exit_code == 2
    assert runner.invoke(app, ["target", "--order", "5", "--gamma", "2,2", "--tau", "1"]).exit_code == 2


def test_unstable_ratios_give_exit_3():
    result = runner.invoke(app, ["target", "--gamma", "1,0.5,2", "--tau", "1"])
    assert result.exit_code == 3 and "unstable" in result.output


# -- gamma1 search ----------------------------------------------------------------
def _mp_step(order, gamma1, times):
    """Step response of 1/P to 40 digits: mpmath roots and residues, y = 1 + sum r_i/p_i e^(p_i t)."""
    import warnings

    import mpmath

    # Precision and warning filter scoped to this computation: nothing leaks into other tests.
    with mpmath.workdps(40), warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Descending", DeprecationWarning)  # newer mpmath prefers asc=True
        gammas = [mpmath.mpf(gamma1)] + [mpmath.mpf(2)] * (order - 2)
        a = [mpmath.mpf(1), mpmath.mpf(1)]
        for k in range(1, order):
            a.append(a[k] ** 2 / (gammas[k - 1] * a[k - 1]))
        high_first = a[::-1]
        poles = mpmath.polyroots(high_first, maxsteps=200, extraprec=200)
        derivative = [c * (len(high_first) - 1 - i) for i, c in enumerate(high_first[:-1])]
        values = []
        for t in times:
            y = mpmath.mpf(1)
            for p in poles:
                y += mpmath.re(1 / (p * mpmath.polyval(derivative, p)) * mpmath.exp(p * t))
            values.append(float(y))
    return np.array(values)


def test_order_10_response_is_accurate_where_the_search_decides():
    """Order 10 is stiff. The exact modal response agrees with a 40-digit computation to 1e-12 around
    the peak, so the 1e-6 criterion is decided on a correct response. python-control's default step
    response ends before the response settles (it stays ~1 % below the final value), so it cannot
    decide the criterion at all."""
    import warnings

    import control

    result = smallest_nonovershooting_gamma1(10)
    den = coefficients_from_ratios([result.gamma1] + [2.0] * 8, 1.0)
    times = np.linspace(1.5, 8.0, 14)
    np.testing.assert_allclose(StepResponse([1.0], den)(times), _mp_step(10, result.gamma1, times), atol=1e-12)
    assert overshoot_fraction(10, result.gamma1) <= OVERSHOOT_TOLERANCE
    assert overshoot_fraction(10, result.gamma1 - 2e-5) > OVERSHOOT_TOLERANCE
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, y = control.step_response(control.tf([1.0], den))
    assert y.max() < 0.995


def test_gamma1_search_reproduces_fig_2():
    """Fig. 2 of paper 000: all gamma_1 'close to 2.5' for orders 4..10."""
    rows = _json("gamma1-search", "--orders", "4-10")
    assert [r["order"] for r in rows] == list(range(4, 11))
    assert all(2.4 < r["gamma1"] < 2.6 for r in rows)
    assert all(r["overshoot_pct"] <= 100 * OVERSHOOT_TOLERANCE for r in rows)


def test_fig_3_responses_of_the_nominal_assignment():
    """Fig. 3: 'zero or nearly zero' overshoot for orders 2..10 under [2.5, 2, 2, ...]."""
    rows = _json("responses", "--orders", "2-10")
    assert [r["order"] for r in rows] == list(range(2, 11))
    assert all(r["overshoot_pct"] < 2.0 for r in rows)
    # Order 2: s^2/2.5 + s + 1 has zeta = sqrt(2.5)/2, overshoot exp(-pi zeta / sqrt(1 - zeta^2)).
    zeta = math.sqrt(2.5) / 2
    assert rows[0]["overshoot_pct"] == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-9)


# -- sensitivity ------------------------------------------------------------------
def test_sensitivity_against_a_finite_difference():
    """S_gi = (dG/G)/(dg_i/g_i), by a central difference of G(jw) in g_i (an independent route)."""
    gammas, tau, w = [2.0, 2.0, 2.0, 2.0], 1.0, np.array([0.3, 1.0, 3.0])
    result = ratio_sensitivities(gammas, tau)
    closed = result.magnitude(w)

    def G(g):
        a = coefficients_from_ratios(g, tau)
        return a[-1] / np.polyval(a, 1j * w)

    for i in range(4):
        h = 1e-6
        up, down = list(gammas), list(gammas)
        up[i] *= 1 + h
        down[i] *= 1 - h
        numeric = (G(up) - G(down)) / (2 * h) / G(gammas)
        np.testing.assert_allclose(closed[i], np.abs(numeric), rtol=1e-6, atol=1e-10)


def test_fig_1_lower_indices_dominate():
    """Fig. 1: 5th order, all gamma 2; the lower the index, the larger |S_gamma_i|, and |S| -> n - i."""
    data = _json("sensitivity")
    peaks = [p["peak"] for p in data["peaks"]]
    assert peaks == sorted(peaks, reverse=True)
    assert [p["limit_at_infinity"] for p in data["peaks"]] == [4, 3, 2, 1]
    last = data["table"][-1]
    assert last["S_gamma4"] == pytest.approx(1.0, rel=1e-3)


# -- pictures --------------------------------------------------------------------
@pytest.mark.parametrize(
    "args",
    [
        ["diagram", "0.25", "1", "2", "2", "1", "0.2", "--plot"],
        ["diagram", "--spec", "specs/paper-q04.yaml", "--plot"],
        ["gamma1-search", "--orders", "4-6", "--plot"],
        ["responses", "--orders", "2-4", "--plot"],
        ["sensitivity", "--plot"],
        ["target", "--order", "5", "--tau", "1", "--plot"],
        ["design", "specs/paper-q04.yaml", "--plot"],
    ],
)
def test_pictures_are_written(args, tmp_path, root, monkeypatch):
    monkeypatch.chdir(root)
    picture = tmp_path / "picture.png"
    result = runner.invoke(app, [*args, str(picture), "-o", str(tmp_path / "data.txt")])
    assert result.exit_code == 0, result.output
    assert picture.read_bytes().startswith(b"\x89PNG") and picture.stat().st_size > 10_000


@pytest.mark.parametrize(
    "args, code",
    [
        (["gamma1-search", "--others", "0.5"], 3),
        (["target", "--order", "30", "--tau", "1e-300"], 3),
        (["target", "--order", "30", "--rise-time", "1e300"], 3),
        (["gamma1-search", "--orders", "2-4"], 2),
        (["gamma1-search", "--orders", "x"], 2),
        (["sensitivity", "--from", "10", "--to", "1"], 2),
    ],
)
def test_extreme_requests_get_a_message_not_a_traceback(args, code):
    result = runner.invoke(app, args)
    assert result.exit_code == code, result.output
    assert "internal error" not in result.output and "Traceback" not in result.output


def test_analysis_is_scale_free_even_at_the_edge_of_double_precision():
    """gamma, tau and the roots do not depend on the scale of P: 1e300 P analyses like P."""
    small = _json("analyze", "0.25", "1", "2", "2", "1", "0.2")
    huge = _json("analyze", "0.25e300", "1e300", "2e300", "2e300", "1e300", "0.2e300")
    assert huge["gamma"] == pytest.approx(small["gamma"], rel=1e-14)
    assert huge["tau"] == pytest.approx(small["tau"], rel=1e-14)
    assert huge["coefficients"][0] == 0.25e300


def _mpmath_sensitivity_peak(gammas, i):
    """max_w |S_gi(jw)| at tau = 1 in 40-digit arithmetic: a_k = 1/prod_{j<k} g_j^(k-j) (A.8) exactly,
    |S_gi| on a grid of log10 w from -3 to 12, then a golden-section search around the grid maximum.
    Independent of the float route (no polynomial roots, no squares)."""
    import mpmath as mp

    with mp.workdps(40):
        n = len(gammas) + 1
        a = [mp.mpf(1) / mp.fprod(mp.mpf(gammas[j - 1]) ** (k - j) for j in range(1, k)) for k in range(n + 1)]

        def magnitude(log_w):
            s = 1j * mp.power(10, log_w)
            return abs(
                mp.fsum((k - i) * a[k] * s**k for k in range(i + 1, n + 1)) / mp.fsum(a[k] * s**k for k in range(n + 1))
            )

        grid = [mp.mpf(-3) + mp.mpf(15) * k / 1200 for k in range(1201)]
        values = [magnitude(g) for g in grid]
        best = max(range(len(values)), key=values.__getitem__)
        assert 0 < best < len(grid) - 1, "the peak is inside the grid"
        lo, hi, ratio = grid[best - 1], grid[best + 1], (mp.sqrt(5) - 1) / 2
        for _ in range(120):
            c, d = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
            lo, hi = (lo, d) if magnitude(c) > magnitude(d) else (c, hi)
        return float(magnitude((lo + hi) / 2)), float(mp.power(10, (lo + hi) / 2))


@pytest.mark.parametrize("order", [23, 30])
def test_sensitivity_of_high_orders_against_mpmath(order):
    """From order 23 (all gamma 2: a_n = 2^(-n(n-1)/2) = 7e-77) the products |P|^2 behind the peaks
    underflowed and the command exited 4. The peaks of S_g1 and S_g(n/2) against 40-digit mpmath."""
    result = ratio_sensitivities([2.0] * (order - 1), 1.0)
    for i in (1, order // 2):
        peak, frequency = _mpmath_sensitivity_peak([2.0] * (order - 1), i)
        assert result.peak[i - 1] == pytest.approx(peak, rel=1e-12)
        assert result.peak_frequency[i - 1] == pytest.approx(frequency, rel=1e-6)
    assert result.peak[-1] == pytest.approx(1.0, rel=1e-12)  # S_g(n-1) -> 1 = n - i at w -> inf, its maximum


def test_sensitivity_scales_with_tau_and_refuses_what_leaves_floating_point():
    """Theorem 4: S_gi(jw; tau) = S_gi(jw tau; 1), so at tau = 1e-9 (coefficients tau^k a_k below
    1e-300 at order 30) peaks are the same and their frequencies 1e9 times higher. gamma = 1e-40
    makes a_k = 1e40^(k(k-1)/2) overflow (a_6 = 1e600): exit 3, never 4. gamma = 1e-20 keeps every
    a_k representable (a_6 = 1e300), but P(j 1e-50) is 1e-50 of its terms, below rounding: the peak
    had been printed as null with exit 0; it is refused too. tau = 1e308 takes w tau beyond double
    precision above w = 1.8, where |S| is its limit at infinity (the table had nulls there)."""
    gammas = [2.0] * 29
    unit, fast = ratio_sensitivities(gammas, 1.0), ratio_sensitivities(gammas, 1e-9)
    np.testing.assert_allclose(fast.peak, unit.peak, rtol=1e-15)
    np.testing.assert_allclose(fast.peak_frequency, unit.peak_frequency * 1e9, rtol=1e-15)
    w = np.geomspace(1e-3, 1e12, 40)
    np.testing.assert_allclose(fast.magnitude(w * 1e9), unit.magnitude(w), rtol=1e-12)
    result = runner.invoke(app, ["sensitivity", "--gamma", ",".join(["1e-40"] * 5)])
    assert result.exit_code == 3 and "leaves floating point" in result.stderr
    result = runner.invoke(app, ["sensitivity", "--gamma", ",".join(["1e-20"] * 5)])
    assert result.exit_code == 3 and "near w = 1e-50 rad/s" in result.stderr
    assert "not certain to 1e-06" in result.stderr and result.stdout == ""
    far = _json("sensitivity", "--tau", "1e308", "--points", "5", "--from", "0.01", "--to", "100")
    assert [row["S_gamma1"] for row in far["table"]][-2:] == [4.0, 4.0]  # n - i = 5 - 1 at w -> inf
    data = _json("sensitivity", "--gamma", ",".join(["2"] * 22))  # order 23 exited 4
    assert data["peaks"][0]["peak"] == pytest.approx(22.0022305585346, rel=1e-12)  # _mpmath_sensitivity_peak


def test_a_sharp_peak_beside_the_axis_is_exact_or_refused():
    """gamma = [1, 1 + 1e-6] is stable (gamma_1 gamma_2 > 1) with a root 1e-7 from the imaginary axis:
    its peaks are 3.16e6 and 1.41e6 (40-digit mpmath). From |P|^2 they had come out 4.5e-5 off;
    from P(jw) itself they are right to 1e-9. At 1 + 1e-10, P(jw) is 2e-11 of its terms and rounding
    leaves the peak (3.16e10) uncertain beyond 1e-6: refused (it had been refused as 'unbounded');
    at gamma = [1, 1] the root is on the axis."""
    result = ratio_sensitivities([1.0, 1.000001], 1.0)
    for i in (1, 2):
        peak, frequency = _mpmath_sensitivity_peak([1.0, 1.000001], i)
        assert result.peak[i - 1] == pytest.approx(peak, rel=1e-9)
        assert result.peak_frequency[i - 1] == pytest.approx(frequency, rel=1e-6)
    for gamma, about in (("1,1.0000000001", "(about 3.16228e+10)"), ("1,1", "(unbounded)")):
        refused = runner.invoke(app, ["sensitivity", "--gamma", gamma])
        assert refused.exit_code == 3 and about in refused.stderr and "not certain to 1e-06" in refused.stderr


def test_lipatov_sokolov_does_not_apply_to_mixed_signs():
    """(s - 1)(s^2 - 9 s + 1) = s^3 - 10 s^2 + 10 s - 1 has every root in the right half-plane
    (1 and (9 +- sqrt 77)/2), yet its ratios (10, 10) equal those of the Hurwitz P(-s): the
    theorems presume positive coefficients, so none may be quoted as holding."""
    from cdm_cli.core.poly.analysis import analyze

    result = analyze([1, -10, 10, -1])
    assert not result.stable
    assert all(not v.holds and "does not apply" in v.conclusion for v in result.verdicts.values())
    mirrored = analyze([1, 10, 10, 1])  # P(-s) up to sign: (s + 1)(s^2 + 9 s + 1), Hurwitz
    assert mirrored.stable and mirrored.verdicts["theorem1"].holds  # sqrt(10 * 10) > 1.4656


def test_coefficients_beyond_double_precision_are_refused():
    """1e200 s^2 + s + 1e-200 is Hurwitz with roots (-1 +- j sqrt 3)/2e200; scaled by its largest
    coefficient the last one underflows to 0, which would make it look marginal with a root at 0.
    Refused (exit 3) instead."""
    from cdm_cli.core.poly.analysis import analyze
    from cdm_cli.errors import InfeasibleDesign

    with pytest.raises(InfeasibleDesign, match="beyond double precision"):
        analyze([1e200, 1.0, 1e-200])
