"""Loop specs with an exact delay (delay_s) and sampled loop specs (sample_time_s): `cdm loop`, `cdm vary`
and the API against closed forms, python-control's margin tests and an independent frequency grid.

References
----------
python-control, control/tests/margin_test.py (commit e60e5eb of github.com/python-control/python-control):
the systems of the `tsys` fixture and `tsys_zmoresystems`, and the four cases of
`test_stability_margins_discrete`, each `TransferFunction(num, den).sample(dt)`: the zero-order hold of
the whole loop, which is a loop spec with that plant, the unity controller (Tustin's rule leaves a
constant unchanged) and sample_time_s = dt. Its reference vector is (gm, pm, sm, wpc, wgc, wms), with
sm = 1/Ms, wpc the frequency of the gain margin and wgc of the phase margin, checked there with the
rtol given. margin_test.py has no case with a delay (python-control represents a delay only by a
Pade approximant, control/tests/delay_test.py): there the references are the closed form of
k e^{-sT}/s, the delay-free references in the limit T -> 0, and an independent grid.
"""

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar
from typer.testing import CliRunner

import cdm_cli
from cdm_cli.cli import app
from cdm_cli.errors import SpecError

runner = CliRunner()


def _spec(num, den, ac=(1.0,), bc=(1.0,), **extra):
    return {"plant": {"num": list(num), "den": list(den)}, "controller": {"Ac": list(ac), "Bc": list(bc)}, **extra}


def _loop(num, den, ac=(1.0,), bc=(1.0,), **extra):
    return cdm_cli.loop(_spec(num, den, ac, bc, **extra)).to_dict()


# -- an independent grid -----------------------------------------------------------------------------
def grid_margins(loop_at, w_low, w_high, points=200_000):
    """Margins of L(jw) (or L(e^{jwT})) read off a dense geometric grid and refined by brentq and a bounded
    scalar maximization: written separately from cdm's method (exact crossings in x = w^2, the
    argument principle), it shares only the definitions. Returns (gain crossings, phase margins
    there in deg, upper gain margin, its frequency, Ms, its frequency, delay margin)."""
    w = np.geomspace(w_low, w_high, points)
    value = loop_at(w)
    magnitude = np.abs(value) - 1.0
    crossings = [
        brentq(lambda x: abs(loop_at(np.array([x]))[0]) - 1.0, w[i], w[i + 1], xtol=1e-15, rtol=1e-14)
        for i in np.nonzero(np.sign(magnitude[:-1]) != np.sign(magnitude[1:]))[0]
    ]
    pms = [float(np.degrees(np.angle(loop_at(np.array([x]))[0])) % 360.0 - 180.0) for x in crossings]
    gains, where = [], []
    for i in np.nonzero(np.sign(value.imag[:-1]) != np.sign(value.imag[1:]))[0]:
        x = brentq(lambda x: loop_at(np.array([x]))[0].imag, w[i], w[i + 1], xtol=1e-15, rtol=1e-14)
        at = loop_at(np.array([x]))[0]
        if at.real < 0:
            gains.append(-1.0 / at.real)
            where.append(x)
    above = [(g, x) for g, x in zip(gains, where) if g > 1.0]
    gm, w_gm = min(above) if above else (math.inf, None)
    sensitivity = 1.0 / np.abs(1.0 + value)
    k = int(np.argmax(sensitivity))
    best = minimize_scalar(
        lambda x: -1.0 / abs(1.0 + loop_at(np.array([x]))[0]),
        bounds=(w[max(k - 1, 0)], w[min(k + 1, w.size - 1)]),
        method="bounded",
        options={"xatol": 1e-13},
    )
    delays = [math.radians(pm % 360.0) / x for pm, x in zip(pms, crossings)]
    return crossings, pms, gm, w_gm, -best.fun, best.x, min(delays, default=math.inf)


def _delayed(num, den, delay):
    return lambda w: np.polyval(num, 1j * w) / np.polyval(den, 1j * w) * np.exp(-1j * w * delay)


def _pade_stable(num, den, delay, order=10):
    """Closed-loop stability of N/D e^{-sT} from python-control's Pade approximant of the delay, an
    independent test (roots of D d + N n, not the argument principle)."""
    import control

    n, d = control.pade(delay, order)
    return bool(np.all(np.roots(np.polyadd(np.polymul(den, d), np.polymul(num, n))).real < 0))


# Loops of margin_test.py's `tsys` and `tsys_zmoresystems` fixtures (strictly proper ones: a biproper
# loop with a delay is of neutral type, refused), each with a delay.
DELAYED = {
    "1/(s^3+2s^2+3s+4), T = 0.2": ([1.0], [1.0, 2.0, 3.0, 4.0], 0.2),
    "0.01(10-s)/((2+s)(1+s)), T = 0.5": ([-0.01, 0.1], np.polymul([1.0, 2.0], [1.0, 1.0]), 0.5),
    "type1 (s+0.1)/(s(s+1)), T = 0.3": ([1.0, 0.1], [1.0, 1.0, 0.0], 0.3),
    "type2 (s+0.1)/(s^2(s+1)), T = 0.1": ([1.0, 0.1], [1.0, 1.0, 0.0, 0.0], 0.1),
    "8.75(4s^2+0.4s+1)/((100s+1)(s^2+0.22s+1)(s^2/100+0.008s+1)), T = 0.02": (
        8.75 * np.array([4.0, 0.4, 1.0]),
        np.polymul(np.polymul([100.0, 1.0], [1.0, 0.22, 1.0]), [0.01, 0.008, 1.0]),
        0.02,
    ),
}


@pytest.mark.parametrize("name", sorted(DELAYED))
def test_delayed_margins_match_an_independent_grid(name):
    """Every crossing, phase margin, the gain margin, Ms and the delay margin of `cdm loop` with delay_s
    against `grid_margins`: crossings to 1e-9 relative, margins to 1e-7, Ms to 1e-7 (its refinement
    by a bounded maximization). Stability against python-control's Pade approximant of order 10."""
    num, den, delay = DELAYED[name]
    data = _loop(num, den, delay_s=delay)
    rob = data["robustness"]
    crossings, pms, gm, w_gm, ms, w_ms, dm = grid_margins(_delayed(num, den, delay), 1e-5, 1e4)
    assert data["stable"] is _pade_stable(num, den, delay) is True
    assert rob["gain_crossings_rad_s"] == pytest.approx(crossings, rel=1e-9)
    assert rob["phase_margins_deg"] == pytest.approx(pms, abs=1e-7)
    assert rob["gain_margin"] == pytest.approx(gm, rel=1e-7)
    assert rob["gain_margin_frequency_rad_s"] == pytest.approx(w_gm, rel=1e-9)
    assert rob["ms"] == pytest.approx(ms, rel=1e-7)
    assert rob["ms_frequency_rad_s"] == pytest.approx(w_ms, rel=1e-4)  # a flat maximum: its place is loose
    if math.isfinite(dm):
        assert rob["delay_margin_s"] == pytest.approx(dm, rel=1e-9) and rob["delay_margin_status"] == "finite"
    else:  # no gain crossing: any extra delay is taken
        assert rob["delay_margin_s"] is None and rob["delay_margin_status"] == "unbounded"
    assert data["not_computed"] and "gamma" not in data and data["delay_s"] == delay


def test_integrator_with_delay_closed_form():
    """L = k e^{-sT}/s: |L| = 1 at w = k, where the phase is -90 deg - kT, so PM = 90 - kT (deg); the phase
    is -180 deg at w = pi/(2T), where |L| = 2kT/pi, so GM = pi/(2kT); the delay margin is
    (pi/2 - kT)/k; the loop is stable for kT < pi/2 (the root of s + k e^{-sT} crosses at w = k)."""
    k, delay = 2.0, 0.3
    rob = _loop([k], [1.0, 0.0], delay_s=delay)["robustness"]
    assert rob["phase_margin_deg"] == pytest.approx(90.0 - math.degrees(k * delay), abs=1e-10)
    assert rob["phase_margin_frequency_rad_s"] == pytest.approx(k, rel=1e-12)
    assert rob["gain_margin"] == pytest.approx(math.pi / (2 * k * delay), rel=1e-10)
    assert rob["gain_margin_frequency_rad_s"] == pytest.approx(math.pi / (2 * delay), rel=1e-10)
    assert rob["delay_margin_s"] == pytest.approx((math.pi / 2 - k * delay) / k, rel=1e-10)
    assert rob["mt"] >= 1.0  # |T(0)| = 1 with the integrator, a candidate too
    unstable = _loop([k], [1.0, 0.0], delay_s=1.01 * math.pi / (2 * k))
    assert unstable["stable"] is False and unstable["robustness"]["gain_margin_status"] == "not_defined"
    assert unstable["robustness"]["ms"] is None and unstable["robustness"]["delay_margin_s"] is None


@pytest.mark.parametrize(
    "num, den, reference",
    [
        # margin_test.py, tsys: 1/(s^3 + 2s^2 + 3s + 4): gm 2 at 1.7321 rad/s, no gain crossing.
        ([1.0], [1.0, 2.0, 3.0, 4.0], {"gain_margin": 2.0, "gain_margin_frequency_rad_s": 1.7321}),
        # tsys: 0.01(10 - s)/((2 + s)(1 + s)): gm 300 at wpc = 5.6569 rad/s, no gain crossing.
        ([-0.01, 0.1], [1.0, 3.0, 2.0], {"gain_margin": 300.0, "gain_margin_frequency_rad_s": 5.6569}),
        # tsys_zmore type1 (s + 0.1)/(s(s + 1)): pm 144.9032 deg at 0.3162 rad/s, no gain margin.
        ([1.0, 0.1], [1.0, 1.0, 0.0], {"phase_margin_deg": 144.9032, "phase_margin_frequency_rad_s": 0.3162}),
        # type2 (s + 0.1)/(s^2 (s + 1)): pm 44.4594 deg at 0.7907 rad/s.
        ([1.0, 0.1], [1.0, 1.0, 0.0, 0.0], {"phase_margin_deg": 44.4594, "phase_margin_frequency_rad_s": 0.7907}),
    ],
)
def test_a_vanishing_delay_gives_python_control_margins(num, den, reference):
    """With delay_s = 1e-9 the margins are python-control's delay-free references of margin_test.py
    within their rounding (4 decimals, the test's atol 1.5e-3 there): the delayed method is continuous
    in T at T = 0."""
    rob = _loop(num, den, delay_s=1e-9)["robustness"]
    for key, value in reference.items():
        assert rob[key] == pytest.approx(value, abs=1e-4), key


# -- sampled loops ----------------------------------------------------------------------------------
# margin_test.py, test_stability_margins_discrete: (num, den, dt, [gm, pm, sm, wpc, wgc, wms], rtol).
DISCRETE = {
    "gh-465": ([2], [1, 3, 2, 0], 1e-2, [2.955761, 32.398492, 0.429535, 1.403725, 0.749367, 0.923898], 1e-5),
    "2/(s+1)^3": ([2], [1, 3, 3, 1], 0.1, [3.4927, 65.4212, 0.5763, 1.6283, 0.76625, 1.2019], 1e-4),
    "gh-523 a": (
        [1.1 * 4 * np.pi**2],
        [1, 2 * 0.2 * 2 * np.pi, 4 * np.pi**2],
        0.05,
        [2.3842, 18.161, 0.26953, 11.712, 8.7478, 9.1504],
        1e-4,
    ),
    "gh-523 b": (
        [5e4],
        [1.0, 101.0, 10101.0, 10100.0, 10000.0],
        1e-3,
        [18.8766, 26.3564, 0.406841, 9.76358, 2.32933, 2.55986],
        1e-5,
    ),
}


@pytest.mark.parametrize("name", sorted(DISCRETE))
def test_sampled_loop_matches_python_control_discrete_margins(name):
    """`cdm loop` with sample_time_s = dt and the unity controller is python-control's ZOH-sampled loop;
    its margins match the test's reference vector to the test's own rtol (the references are rounded
    to 5 or 6 digits), frequencies in rad/s."""
    num, den, dt, ref, rtol = DISCRETE[name]
    data = _loop(num, den, sample_time_s=dt)
    rob = data["robustness"]
    got = [
        rob["gain_margin"],
        rob["phase_margin_deg"],
        1.0 / rob["ms"],
        rob["gain_margin_frequency_rad_s"],
        rob["phase_margin_frequency_rad_s"],
        rob["ms_frequency_rad_s"],
    ]
    assert got == pytest.approx(ref, rel=rtol)
    assert data["stable"] is True and data["nyquist_frequency_rad_s"] == pytest.approx(math.pi / dt, rel=1e-15)


def test_sampled_pi_loop_matches_an_independent_grid_in_z():
    """A PI controller (1 + 0.5/s, Tustin) on 2/((s + 1)(s + 2)) held by a zero-order hold, T = 0.05:
    L(e^{jwT}) built from scipy.signal.cont2discrete (zoh for the plant, bilinear for the controller),
    evaluated in z on a grid up to the Nyquist frequency, against `cdm loop`'s margins in w."""
    from scipy.signal import cont2discrete

    num, den, ac, bc, dt = [2.0], [1.0, 3.0, 2.0], [1.0, 0.0], [1.0, 0.5], 0.05
    plant_num, plant_den, _ = cont2discrete((num, den), dt, method="zoh")
    controller_num, controller_den, _ = cont2discrete((bc, ac), dt, method="bilinear")

    def loop_at(w):
        z = np.exp(1j * w * dt)
        return (
            np.polyval(np.ravel(plant_num), z)
            / np.polyval(plant_den, z)
            * np.polyval(np.ravel(controller_num), z)
            / np.polyval(controller_den, z)
        )

    rob = _loop(num, den, ac, bc, sample_time_s=dt)["robustness"]
    crossings, pms, gm, w_gm, ms, w_ms, dm = grid_margins(loop_at, 1e-4, math.pi / dt * (1 - 1e-9))
    assert rob["gain_crossings_rad_s"] == pytest.approx(crossings, rel=1e-8)
    assert rob["phase_margins_deg"] == pytest.approx(pms, abs=1e-6)
    assert rob["gain_margin"] == pytest.approx(gm, rel=1e-7)
    assert rob["gain_margin_frequency_rad_s"] == pytest.approx(w_gm, rel=1e-8)
    assert rob["ms"] == pytest.approx(ms, rel=1e-7)
    assert rob["delay_margin_s"] == pytest.approx(dm, rel=1e-8)
    assert all(0 < w <= math.pi / dt for w in crossings + [w_gm, w_ms])


# -- the commands --------------------------------------------------------------------------------------
def test_cdm_loop_with_delay_json_and_exit_codes(tmp_path):
    path = tmp_path / "delayed.yaml"
    path.write_text("plant: {num: [2], den: [1, 0]}\ncontroller: {Ac: [1], Bc: [1]}\ndelay_s: 0.3\n")
    result = runner.invoke(app, ["loop", str(path), "-f", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["robustness"]["gain_margin"] == pytest.approx(math.pi / 1.2, rel=1e-10)
    assert set(data["not_computed"]) >= {"gamma", "tau", "reference_step", "control_effort"}
    path.write_text("plant: {num: [2], den: [1, 0]}\ncontroller: {Ac: [1], Bc: [1]}\ndelay_s: 0.8\n")  # kT > pi/2
    result = runner.invoke(app, ["loop", str(path)])
    assert result.exit_code == 1 and "the loop is unstable (argument principle" in result.stderr
    picture = tmp_path / "loop.png"
    result = runner.invoke(app, ["loop", str(path), "--plot", str(picture)])
    assert result.exit_code == 2 and "--plot" in result.stderr and not picture.exists()


def test_cdm_vary_on_a_delayed_loop_spec(tmp_path):
    """Each row is the loop of `cdm loop` at that value; unstable rows (k T > pi/2, k > 5.236) exit 1."""
    spec = {**_spec(["k"], [1.0, 0.0], delay_s=0.3), "parameters": {"k": 2.0}}
    report = cdm_cli.vary_loop(spec, "k", change=(-0.5, 2.0), points=4)
    rows = report.to_dict()["rows"]
    for row in rows:
        alone = _loop([row["k"]], [1.0, 0.0], delay_s=0.3)
        assert row["stable"] is alone["stable"] is (row["k"] * 0.3 < math.pi / 2)
        assert row["phase_margin_deg"] == pytest.approx(alone["robustness"]["phase_margin_deg"], rel=1e-12)
        assert row["y_rise_time_s"] is None  # not computed with a delay
    assert not report.all_met
    with pytest.raises(SpecError, match="stability_range"):
        cdm_cli.vary_loop(spec, "k", stability_range=True)


def test_solve_and_to_control_refuse_a_delay():
    spec = _spec([1], [0.25, 1, 2, 1.5, 0], [1, 0], ["k2", "k1", "k0"], gamma=[2.5, 2, 2, 2], delay_s=0.1)
    with pytest.raises(SpecError, match="delay_s: cdm solve assigns the ratios"):
        cdm_cli.solve(spec)
    with pytest.raises(SpecError, match="no rational transfer functions"):
        cdm_cli.loop(_spec([2], [1, 0], delay_s=0.1)).to_control()


def test_zero_delay_is_the_rational_loop():
    """delay_s: 0 is no delay: the full CDM analysis, with the delay margin of the rational loop
    (k/s: PM = 90 deg at w = k, so pi/(2k))."""
    data = _loop([2.0], [1.0, 0.0], delay_s=0.0)
    assert data["gamma"] == [] and data["robustness"]["delay_margin_s"] == pytest.approx(math.pi / 4, rel=1e-12)


@pytest.mark.parametrize("scale", [1e-3, 0.37, 1e3])
@pytest.mark.parametrize("form", ["delay_s", "sample_time_s"])
def test_margins_do_not_depend_on_the_time_unit(scale, form):
    """The same loop in a time unit `scale` times smaller: s = scale s', so the coefficient of s^k is
    multiplied by scale^k, and T becomes scale T. Margins are unchanged, frequencies divided by
    scale, the delay margin multiplied by it (1e-9 relative)."""
    num, den, ac, bc = [2.0], [1.0, 3.0, 2.0], [1.0, 0.0], [1.0, 0.5]
    powers = lambda p: [c * scale ** (len(p) - 1 - i) for i, c in enumerate(p)]  # noqa: E731
    value = 0.05 if form == "sample_time_s" else 0.2
    a = _loop(num, den, ac, bc, **{form: value})["robustness"]
    b = _loop(powers(num), powers(den), powers(ac), powers(bc), **{form: value * scale})["robustness"]
    for key in ("phase_margin_deg", "gain_margin", "ms", "mt"):
        assert b[key] == pytest.approx(a[key], rel=1e-9), key
    for key in ("phase_margin_frequency_rad_s", "gain_margin_frequency_rad_s", "ms_frequency_rad_s"):
        assert b[key] * scale == pytest.approx(a[key], rel=1e-7), key
    assert b["delay_margin_s"] == pytest.approx(a["delay_margin_s"] * scale, rel=1e-9)


def test_cdm_vary_plot_is_refused_with_a_delay(tmp_path):
    path = tmp_path / "delayed.yaml"
    path.write_text(
        "parameters: {k: 2}\nplant: {num: [k], den: [1, 0]}\ncontroller: {Ac: [1], Bc: [1]}\ndelay_s: 0.3\n"
    )
    picture = tmp_path / "vary.png"
    result = runner.invoke(app, ["vary", str(path), "--param", "k", "--plot", str(picture)])
    assert result.exit_code == 2 and "--plot" in result.stderr and not picture.exists()
    result = runner.invoke(app, ["vary", str(path), "--param", "k", "--stability-range"])
    assert result.exit_code == 2 and "--stability-range" in result.stderr


def test_sampled_vary_rows_are_the_sampled_loops():
    """cdm vary with sample_time_s: each row's margins are those of cdm loop at that value."""
    spec = {**_spec(["2*k"], [1.0, 3.0, 2.0, 0.0], sample_time_s=0.01), "parameters": {"k": 1.0}}
    rows = cdm_cli.vary_loop(spec, "k", change=(-0.5, 0.5), points=3).to_dict()["rows"]
    for row in rows:
        alone = _loop([2 * row["k"]], [1.0, 3.0, 2.0, 0.0], sample_time_s=0.01)["robustness"]
        assert row["gain_margin"] == pytest.approx(alone["gain_margin"], rel=1e-12)
    assert rows[1]["gain_margin"] == pytest.approx(2.955761, rel=1e-6)  # gh-465 at k = 1 (margin_test.py)


@pytest.mark.parametrize("delay, stable", [(0.5, True), (0.7, False)])
def test_open_loop_unstable_plant_with_delay(delay, stable):
    """L = 2 e^{-sT}/(s - 1): |L| = 1 at w = sqrt(3), where arg L = -(pi - atan w) - w T, so the loop is
    stable exactly while PM = atan(sqrt 3) - sqrt(3) T = pi/3 - sqrt(3) T > 0, T < pi/(3 sqrt 3) = 0.6046
    (the unstable open-loop pole is encircled once); python-control's Pade approximant agrees."""
    data = _loop([2.0], [1.0, -1.0], delay_s=delay)
    assert data["stable"] is stable is _pade_stable([2.0], [1.0, -1.0], delay)
    pm = math.degrees(math.pi / 3 - math.sqrt(3) * delay)
    assert data["robustness"]["phase_margins_deg"] == pytest.approx([pm], abs=1e-9)
