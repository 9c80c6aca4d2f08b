"""Sampled implementation: against python-control's discretization and the continuous design."""

import json
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.api._shared import design_of
from cdm_cli.cli import app
from cdm_cli.core.drive.assessment import assess_design
from cdm_cli.core.drive.discrete import sample_design
from cdm_cli.core.drive.twomass import TwoMassPlant, design_mipd

runner = CliRunner()
DRIVE = TwoMassPlant(4.016e-3, 2.4e-3, 39.2)


def _c2d_loop(design, sample_time: float, method: str):
    """The sampled loop built independently: control.c2d of the feedback part C_y (by `method`)
    times the zero-order hold of the plant (9)."""
    import control

    g, p = design.physical_gains, design.plant
    plant = control.tf([1, 0, p.omega_a**2], p.Jm * np.array([1, 0, p.omega_r**2, 0]))
    feedback_part = control.tf([g.Kd, g.Kp, g.Ki], np.polymul([1, 0], [g.Td, 1]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return control.c2d(feedback_part, sample_time, method) * control.c2d(plant, sample_time, "zoh")


@pytest.mark.parametrize("method, control_method", [("tustin", "tustin"), ("zoh", "zoh")])
@pytest.mark.parametrize("sample_time", [1e-4, 5e-4, 2e-3])
def test_closed_loop_poles_against_python_control(method, control_method, sample_time):
    """Independent route: control.c2d of the plant (zoh) and of C_y, then control.feedback."""
    import control

    design = design_mipd(DRIVE)
    loop = _c2d_loop(design, sample_time, control_method)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        poles = control.poles(control.feedback(loop, 1))
    sampled = sample_design(design, sample_time, method)
    assert sampled.largest_pole_magnitude == pytest.approx(np.max(np.abs(poles)), rel=1e-6)
    assert sampled.stable is bool(np.max(np.abs(poles)) < 1)


def test_fast_sampling_recovers_the_continuous_design():
    design = design_mipd(DRIVE)
    continuous = assess_design(design)
    sampled = sample_design(design, 1e-5, "tustin")
    assert sampled.phase_margin_deg == pytest.approx(continuous.margins.phase_margin_deg, abs=0.2)
    assert sampled.ms == pytest.approx(continuous.margins.ms, rel=0.01)
    assert sampled.load.rise_time_s == pytest.approx(continuous.load.rise_time_s, rel=0.005)


def test_difference_equation_is_the_discretized_controller():
    """Simulating the printed coefficients with an impulse reproduces scipy's cont2discrete of C_y."""
    from scipy.signal import cont2discrete, lfilter

    design = design_mipd(DRIVE)
    g = design.physical_gains
    sampled = sample_design(design, 5e-4, "tustin")
    num, den, _ = cont2discrete(([g.Kd, g.Kp, g.Ki], np.polymul([1, 0], [g.Td, 1])), 5e-4, method="bilinear")
    impulse = np.zeros(30)
    impulse[0] = 1
    ours = lfilter(sampled.feedback_numerator, sampled.denominator, impulse)
    theirs = lfilter(np.squeeze(num), den, impulse)
    np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-12)
    assert sampled.difference_equation().startswith("u[k] = ")


def test_slow_sampling_warns():
    sampled = sample_design(design_mipd(DRIVE), 1e-2, "tustin")
    assert any("slow for w_r" in w for w in sampled.warnings)


def test_cli_discrete_section_and_exit_code(root):
    spec = str(root / "specs" / "benchmark-drive.yaml")
    result = runner.invoke(app, ["design", spec, "--sample-time", "5e-4", "--computation-delay", "0", "-f", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)["discrete"]
    assert data["stable"] is True and data["method"] == "tustin"
    assert data["controller"]["a"][0] == 1.0
    # With the default computation delay of one sample the phase margin falls below the spec's 15 deg.
    delayed = runner.invoke(app, ["design", spec, "--sample-time", "5e-4", "-f", "json"])
    actual = json.loads(delayed.stdout)["discrete"]["actual"]
    assert delayed.exit_code == 1 and actual["stable"] is True
    assert [c["met"] for c in actual["requirements"] if c["name"] == "phase_margin_min_deg"] == [False]
    unstable = runner.invoke(app, ["design", spec, "--sample-time", "2e-3", "--method", "zoh", "-f", "json"])
    assert unstable.exit_code == 1 and json.loads(unstable.stdout)["discrete"]["stable"] is False


def test_ipd_cannot_be_sampled(root):
    result = runner.invoke(app, ["design", str(root / "specs" / "ipd-q05.yaml"), "--sample-time", "0.01"])
    assert result.exit_code == 2 and "pure derivative" in result.stderr


@pytest.mark.parametrize("method, sample_time", [("tustin", 1e-4), ("tustin", 1e-3), ("zoh", 1e-4)])
def test_sampled_two_mass_margins_against_a_brute_force_gain_sweep(method, sample_time):
    """The sampled loop of the drive, built independently with control.c2d (z-domain polynomials):
    the gain margin is the smallest k > 1 at which den + k num gets a root with |z| >= 1 (numpy),
    found by a scan of k and bisection; the phase margin is the angle of L(e^(j w T)) + 180 deg at
    the reported crossing, where |L| must be 1. Both at moderate T, where the z polynomials are exact
    enough for numpy (|L| = 1 to 1e-6: at T = 1e-4 the z coefficients have lost about 8 digits).
    ZOH at T = 1e-3 is unstable and has no margins."""
    design = design_mipd(DRIVE)
    loop = _c2d_loop(design, sample_time, method)
    num, den = np.squeeze(loop.num[0][0]), np.squeeze(loop.den[0][0])
    sampled = sample_design(design, sample_time, method)
    assert sampled.stable

    def unstable(k):
        return np.max(np.abs(np.roots(np.polyadd(den, k * num)))) >= 1.0

    ks = np.linspace(1.0, 3.0, 2001)
    first = next(i for i, k in enumerate(ks) if unstable(k))
    lo, hi = ks[first - 1], ks[first]
    for _ in range(50):
        lo, hi = (lo, (lo + hi) / 2) if unstable((lo + hi) / 2) else ((lo + hi) / 2, hi)
    assert sampled.gain_margin == pytest.approx(hi, rel=1e-7)
    from cdm_cli.core.numerics.margins import sampled_loop_margins

    m = sampled_loop_margins(num, den, sample_time)
    z = np.exp(1j * m.phase_margin_frequency_rad_s * sample_time)
    value = np.polyval(num, z) / np.polyval(den, z)
    assert abs(value) == pytest.approx(1.0, rel=1e-6)
    assert sampled.phase_margin_deg == pytest.approx(np.degrees(np.angle(value)) + 180.0, abs=1e-6)


@pytest.mark.parametrize("method", ["tustin", "zoh"])
def test_very_fast_sampling_converges_to_the_continuous_margins(method):
    """As T -> 0 the sampled loop tends to the continuous one, the differences shrinking like T
    (reference: the continuous margins, exact from polynomial roots). At T = 1e-9 (w_r T = 1.6e-7)
    the z-domain polynomials have lost nearly all digits; the loop is written in w from the state
    space, so the margins still agree to about w_r T."""
    design = design_mipd(DRIVE)
    continuous = assess_design(design).margins
    sampled = sample_design(design, 1e-9, method)
    assert sampled.stable
    assert sampled.phase_margin_deg == pytest.approx(continuous.phase_margin_deg, rel=1e-5)
    assert sampled.gain_margin == pytest.approx(continuous.gain_margin, rel=1e-5)
    assert sampled.ms == pytest.approx(continuous.ms, rel=1e-5)
    assert sampled.mt == pytest.approx(continuous.mt, rel=1e-5)


@pytest.mark.parametrize("method", ["tustin", "zoh"])
def test_ip_loop_has_its_sampled_gain_margin_at_the_nyquist_frequency(root, method):
    """specs/ip-q02.yaml sampled at T = 1e-3: L(z = -1) is real and negative (about -0.00221), so the
    gain -1/L(-1) = 452.5 puts a closed-loop pole through z = -1. A scan of w in (0, pi/T) reported
    an unbounded margin. Reference: L(-1) of the loop built with control.c2d, and the first unstable
    gain of den + k num (numpy roots), found by bisection."""
    import control

    from cdm_cli.spec import load_design_spec

    design, _ = design_of(load_design_spec(root / "specs" / "ip-q02.yaml"))
    g, p = design.physical_gains, design.plant
    plant = control.tf([1, 0, p.omega_a**2], p.Jm * np.array([1, 0, p.omega_r**2, 0]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop = control.c2d(control.tf([g.Kp, g.Ki], [1, 0]), 1e-3, method) * control.c2d(plant, 1e-3, "zoh")
    num, den = np.squeeze(loop.num[0][0]), np.squeeze(loop.den[0][0])

    def unstable(k):
        return np.max(np.abs(np.roots(np.polyadd(den, k * num)))) >= 1.0

    lo, hi = 100.0, 1000.0
    assert not unstable(lo) and unstable(hi)
    for _ in range(60):
        lo, hi = (lo, (lo + hi) / 2) if unstable((lo + hi) / 2) else ((lo + hi) / 2, hi)
    sampled = sample_design(design, 1e-3, method)
    assert sampled.gain_margin == pytest.approx(-np.polyval(den, -1.0) / np.polyval(num, -1.0), rel=1e-9)
    assert sampled.gain_margin == pytest.approx(hi, rel=1e-9)


def _closed_form_reference(ki: float, td: float, t: float, method: str):
    """C_r = K_i / (s (T_d s + 1)) sampled, in 40-digit arithmetic, numerator and denominator
    normalized to a monic denominator. ZOH: (1 - 1/z) Z{y(kT)} with the step response
    y(t) = K_i (t - T_d (1 - e^{-t/T_d})), i.e. K_i T/(z - 1) - K_i T_d (1 - e)/(z - e),
    e = e^{-T/T_d}. Tustin: s = (2/T)(z - 1)/(z + 1) substituted, times (z + 1)^2."""
    import mpmath

    with mpmath.workdps(40):
        ki, td, t = mpmath.mpf(ki), mpmath.mpf(td), mpmath.mpf(t)
        if method == "zoh":
            e = mpmath.e ** (-t / td)
            num = [ki * t - ki * td * (1 - e), -ki * t * e + ki * td * (1 - e)]
            den = [1, -(1 + e), e]
        else:
            k = 2 / t  # s (T_d s + 1) -> k (z - 1)(T_d k (z - 1) + (z + 1)) / (z + 1)^2
            lead = k * (td * k + 1)
            den = [lead / lead, k * (-2 * td * k) / lead, k * (td * k - 1) / lead]
            num = [ki / lead, 2 * ki / lead, ki / lead]
        return [float(x) for x in num], [float(x) for x in den]


@pytest.mark.parametrize("method", ["tustin", "zoh"])
@pytest.mark.parametrize("sample_time", [1e-5, 1e-4, 1e-3, 1e-2])
def test_discretization_against_closed_forms(method, sample_time):
    """The numpy discretization (no scipy.signal) against the closed forms of
    _closed_form_reference, to 1e-13: both coefficients of a small numerator (K_i T^2) keep
    their digits, where scipy's cont2discrete loses up to 1e-8 of them to cancellation."""
    from cdm_cli.core.drive.discrete import _discretize

    g = design_mipd(DRIVE).physical_gains
    num, den = _discretize([g.Ki], np.polymul([1.0, 0.0], [g.Td, 1.0]), sample_time, method)
    num, den = num / den[0], den / den[0]
    ref_num, ref_den = _closed_form_reference(g.Ki, g.Td, sample_time, method)
    np.testing.assert_allclose(den, ref_den, rtol=1e-13, atol=0)
    np.testing.assert_allclose(num[-len(ref_num) :], ref_num, rtol=1e-13, atol=0)


def test_matrix_exponential_against_scipy():
    """linalg.expm (numpy, Pade after scaling and squaring) against scipy.linalg.expm, to
    1e-15 times the norm of the argument (the conditioning of e^A grows with it; the sampled
    loops have |A T| of order 1)."""
    from scipy.linalg import expm

    from cdm_cli.core.numerics.linalg import expm as _expm

    rng = np.random.default_rng(7)
    for scale in (1e-6, 1e-2, 1.0, 30.0):
        a = rng.normal(size=(6, 6)) * scale
        reference = expm(a)
        norm = np.max(np.sum(np.abs(a), axis=1))
        assert np.max(np.abs(_expm(a) - reference)) <= 1e-15 * max(norm, 4.0) * np.max(np.abs(reference))


@pytest.mark.parametrize("sample_time", [1e-4, 1e-3])
def test_zoh_difference_equation_reproduces_the_sampled_reference_path(sample_time):
    """The printed controller, run as written (r = 1 from k = 0, w_m = 0), gives u[k] = y(kT),
    where y(t) = K_i (t - T_d (1 - e^{-t/T_d})) is the step response of K_i / (s (T_d s + 1)):
    a zero-order hold samples a step exactly. A numerator that lost its leading zero would
    give y((k + 1) T) instead."""
    design = design_mipd(DRIVE)
    g = design.physical_gains
    sampled = sample_design(design, sample_time, "zoh")
    a, b_r = sampled.denominator, sampled.reference_numerator
    assert len(b_r) == len(a) and b_r[0] == 0.0  # strictly proper: no r[k] term
    steps = 40
    u = np.zeros(steps)
    for k in range(steps):
        u[k] = sum(b_r[i] for i in range(len(b_r)) if k - i >= 0) - sum(
            a[i] * u[k - i] for i in range(1, len(a)) if k - i >= 0
        )
    t = np.arange(steps) * sample_time
    exact = g.Ki * (t - g.Td * (1 - np.exp(-t / g.Td)))
    np.testing.assert_allclose(u, exact, rtol=1e-9, atol=1e-12 * np.max(np.abs(exact)))
