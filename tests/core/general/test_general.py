"""General CDM beyond cdmtb: several outputs, parametric plants, control effort, disturbances, cdm vary on loops.

References: cdmtb's samples/example_cartpole.py and samples/example_acc.py (CDM book, sections 4.1
and 4.3), closed forms derived in the docstrings, and independent state-space simulations.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm
from typer.testing import CliRunner

from cdm_cli.cli import app
from cdm_cli.core.poly.ratios import characteristic_ratios, time_constant

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[3]
SPECS = ROOT / "specs"
BAD = ROOT / "tests" / "data" / "bad-general"

# cdmtb samples/example_cartpole.py: a = m g ls/(m ls^2 + Is) and b = M ls/(m ls^2 + Is) with M = 0.25,
# ls = 0.1, m = 0.048, g0 = 9.8, Is = m ls^2/3; design ratios [2.5, 4, 4] and tau = 1.5.
M, LS, MASS, G0 = 0.25, 0.1, 0.048, 9.8
IS = MASS * LS**2 / 3
A = MASS * G0 * LS / (MASS * LS**2 + IS)
B = M * LS / (MASS * LS**2 + IS)
GAMMA, TAU = [2.5, 4, 4], 1.5


def run_json(*args):
    result = runner.invoke(app, [*map(str, args), "-f", "json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def sample_cartpole_controller():
    """The sample's controller in closed form. With the cart velocity v as input, phi = b s/(s^2 - a) v,
    Ac = s^2 + l1 s + l0 (monic: nd = 2) and Bc = (k1 s + k0) s, so
        P = (s^2 + l1 s + l0)(s^2 - a) + b s^2 (k1 s + k0)
          = s^4 + (l1 + b k1) s^3 + (l0 - a + b k0) s^2 - a l1 s - a l0
    equals lambda * aref(gamma, tau) with a4 = tau^4/(g1^3 g2^2 g3), a3 = tau^3/(g1^2 g2), a2 = tau^2/g1,
    a1 = tau, a0 = 1; the monic s^4 row gives lambda = 1/a4. With the acceleration u = s v as input and
    x = v/s, the same loop reads u = Ba r - (l1 s + l0) x - (k1 s + k0)(-phi'): the spec's kx1 = l1,
    kx0 = l0, kp1 = -k1, kp0 = -k0 (its phi numerator carries the sign of a pendulum pushed by the cart),
    and the sample's Ba = Ac(0) = l0 is P(0)/B_x(0)."""
    g1, g2, g3 = GAMMA
    a4, a3, a2 = TAU**4 / (g1**3 * g2**2 * g3), TAU**3 / (g1**2 * g2), TAU**2 / g1
    lam = 1 / a4
    l0, l1 = -lam / A, -lam * TAU / A
    k1, k0 = (lam * a3 - l1) / B, (lam * a2 - l0 + A) / B
    return {"kx1": l1, "kx0": l0, "kp1": -k1, "kp0": -k0}, l0


def test_cart_pole_solve_reproduces_the_cdmtb_sample():
    assert A == pytest.approx(73.5, rel=1e-14) and B == pytest.approx(39.0625, rel=1e-14)
    expected, ba = sample_cartpole_controller()
    data = run_json("solve", SPECS / "cart-pole-solve.yaml")
    (solution,) = data["solutions"]
    assert solution["controller"] == pytest.approx(expected, rel=1e-12)
    assert solution["prefilter_Ba"] == pytest.approx(ba, rel=1e-12)
    assert solution["gamma"] == pytest.approx(GAMMA, rel=1e-12) and solution["tau"] == pytest.approx(TAU, rel=1e-12)
    assert data["structure"]["kind"] == "determined" and solution["stable"] is True


def test_cart_pole_spec_of_the_issue_rebuilds_its_ratios(tmp_path):
    """gamma [2.5, 2, 2], tau = 1: P = Ap + (kx1 s + kx0) B_x + (kp1 s + kp0) B_phi, rebuilt here by
    polynomial products, carries the ratios and tau."""
    spec = tmp_path / "cp.yaml"
    spec.write_text(
        (SPECS / "cart-pole-solve.yaml")
        .read_text()
        .replace("gamma: [2.5, 4, 4]", "gamma: [2.5, 2, 2]")
        .replace("tau: 1.5", "tau: 1")
    )
    (solution,) = run_json("solve", spec)["solutions"]
    k = solution["controller"]
    p = np.polyadd(
        np.polyadd([1, 0, -73.5, 0, 0], np.polymul([k["kx1"], k["kx0"]], [1, 0, -73.5])),
        np.polymul([k["kp1"], k["kp0"]], [-39.0625, 0, 0]),
    )
    np.testing.assert_allclose(characteristic_ratios(p), [2.5, 2, 2], rtol=1e-12)
    assert time_constant(p) == pytest.approx(1.0, rel=1e-12)


def cart_pole_state_space(k):
    """x'' = u + d, phi'' = 73.5 phi - 39.0625 (u + d), and u = Ba r - kx1 x' - kx0 x - kp1 phi' - kp0 phi
    (Ac = 1: the controller is a static feedback of the four states [x, x', phi, phi'])."""
    a = np.array([[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 73.5, 0]], float)
    b = np.array([0, 1, 0, -39.0625], float)
    gain = np.array([k["kx0"], k["kx1"], k["kp0"], k["kp1"]])
    return a, b, gain


def simulate(a_closed, b_input, t):
    """x(t) for a unit step input of x' = a x + b, x(0) = 0, exactly on a grid: the augmented exponential."""
    n = a_closed.shape[0]
    big = np.zeros((n + 1, n + 1))
    big[:n, :n], big[:n, n] = a_closed, b_input
    step = expm(big * (t[1] - t[0]))
    z = np.zeros(n + 1)
    z[n] = 1.0
    out = np.empty((t.size, n))
    for i in range(t.size):
        out[i] = z[:n]
        z = step @ z
    return out


def test_cart_pole_loop_against_a_state_space_simulation():
    """The reference step of x, the angle and the control effort, and the input-disturbance step, against
    the state-space model simulated exactly on a 1 ms grid; the margins against L(jw) = K (jw I - A)^-1 B
    on a dense grid (the loop broken at the plant input)."""
    data = run_json("loop", SPECS / "cart-pole-loop.yaml")
    text = (SPECS / "cart-pole-loop.yaml").read_text()
    k = dict(
        zip(
            ["kx1", "kx0", "kp1", "kp0"],
            [-4.031242126480226, -2.6874947509868172, -0.7858664651045609, -6.501510976736376],
        )
    )
    assert "-4.031242126480226" in text
    a, b, gain = cart_pole_state_space(k)
    ba = data["prefilter_Ba"]
    assert ba == pytest.approx(k["kx0"], rel=1e-12)  # P(0)/B_x(0) = -73.5 kx0 / -73.5
    closed = a - np.outer(b, gain)
    t = np.arange(0, 12, 1e-3)
    reference = simulate(closed, b * ba, t)
    u = ba - reference @ gain
    for name, y in (("x", reference[:, 0]), ("phi", reference[:, 2])):
        i = np.argmax(np.abs(y))
        assert data["reference_step"][name]["peak"] == pytest.approx(y[i], rel=1e-5)
        assert data["reference_step"][name]["peak_time_s"] == pytest.approx(t[i], abs=1e-3)
    assert data["reference_step"]["x"]["final_value"] == pytest.approx(1.0, rel=1e-12)
    assert data["reference_step"]["phi"]["final_value"] == 0.0
    assert data["control_effort"]["peak_u"] == pytest.approx(u[np.argmax(np.abs(u))], rel=1e-9)  # u(0+) = Ba
    disturbed = simulate(closed, b, t)
    for name, y in (("x", disturbed[:, 0]), ("phi", disturbed[:, 2])):
        assert data["disturbance_step"]["outputs"][name]["peak"] == pytest.approx(y[np.argmax(np.abs(y))], rel=1e-5)
    assert data["disturbance_step"]["outputs"]["x"]["final_value"] == pytest.approx(-np.linalg.solve(closed, b)[0])
    w = np.geomspace(1e-3, 1e4, 200_001)
    loop = np.array([gain @ np.linalg.solve(1j * x * np.eye(4) - a, b) for x in w[::50]])
    sensitivity = np.abs(1 / (1 + loop))
    assert sensitivity.max() <= data["robustness"]["ms"] * (1 + 1e-9)
    crossing = np.argmin(np.abs(np.abs(loop) - 1))
    assert data["robustness"]["phase_margin_deg"] == pytest.approx(180 + np.degrees(np.angle(loop[crossing])), abs=0.2)
    assert data["robustness"]["stable"] and data["robustness"]["gain_margin_lower"] == pytest.approx(0.36236, rel=1e-4)


# cdmtb samples/example_acc.py, design "CDM-4 (modified)": gr = [2.0, 2.5, 1.5, 1.5, 1.5, 6], taur = 6.05,
# nc = mc = 3. Its g2c prints (l0 normalized to 1), and control.stability_margins(Bc Bp/(Ac Ap)) as in
# the sample's get_index gives, with python-control 0.10.2:
ACC_AC = [0.018751164134380965, 0.3138108047282757, 0.8377964039278719, 1.0]
ACC_BC = [0.34211993113997924, -0.33246881074733825, 0.5512499799182361, 0.09111569916003903]
ACC_PM_DEG, ACC_GM_DB = 36.9769163784469, 7.058436716906637
# The same controller, control.step_response on a 1 ms grid over 60 s: u = Ba Ap/P peaks at 0.08393267234
# (t = 1.992), and the position of m2 for a unit step force at the input, Ac Bp/P, at 11.441373174 (t = 14.18).
ACC_PEAK_U, ACC_PEAK_U_TIME = 0.08393267234299473, 1.992
ACC_PEAK_Y, ACC_PEAK_Y_TIME = 11.441373174377862, 14.18


def test_acc_solve_reproduces_the_cdmtb_controller():
    """The parametric spec (plant times k) at k = 1 is the sample's Ap = s^4 + 2 s^2, Bp = 1."""
    (solution,) = run_json("solve", SPECS / "acc-benchmark.yaml")["solutions"]
    c = solution["controller"]
    scale = c["l0"]
    np.testing.assert_allclose([c[n] / scale for n in ("l3", "l2", "l1", "l0")], ACC_AC, rtol=1e-9)
    np.testing.assert_allclose([c[n] / scale for n in ("k3", "k2", "k1", "k0")], ACC_BC, rtol=1e-9)


def test_acc_loop_margins_control_effort_and_disturbance_match_the_sample():
    data = run_json("loop", SPECS / "acc-benchmark-loop.yaml")
    assert data["robustness"]["phase_margin_deg"] == pytest.approx(ACC_PM_DEG, abs=1e-6)
    assert 20 * np.log10(data["robustness"]["gain_margin"]) == pytest.approx(ACC_GM_DB, abs=1e-6)
    assert data["prefilter_Ba"] == pytest.approx(ACC_BC[-1], rel=1e-9)  # the sample's Ba = k0
    effort = data["control_effort"]
    assert effort["peak_u"] == pytest.approx(ACC_PEAK_U, rel=1e-7)  # the grid's sample sits 1 ms from the peak
    assert effort["peak_time_s"] == pytest.approx(ACC_PEAK_U_TIME, abs=1e-3) and effort["final_value"] == 0.0
    y = data["disturbance_step"]["outputs"]["y"]
    assert y["peak"] == pytest.approx(ACC_PEAK_Y, rel=1e-8)
    assert y["peak_time_s"] == pytest.approx(ACC_PEAK_Y_TIME, abs=1e-3)
    assert y["final_value"] == pytest.approx(1 / ACC_BC[-1], rel=1e-9)  # Ac(0) Bp(0)/P(0) = l0/k0
    assert data["disturbance_step"]["u"]["final_value"] == pytest.approx(-1.0, rel=1e-12)  # the double integrator


def roots_stable(p):
    return bool(np.all(np.roots(np.trim_zeros(p, "f")).real < 0))


def test_acc_robustness_study_from_k_05_to_2():
    """The sample's study: the controller held while the spring constant k goes from 0.5 to 2; every loop
    stays stable (the benchmark's requirement), and the exact interval agrees with the sample's scan of k
    in steps of 0.01 from k = 1 (its kmin, kmax) and with bisection on the roots."""
    result = runner.invoke(
        app,
        [
            "vary",
            str(SPECS / "acc-benchmark.yaml"),
            "--param",
            "k",
            "--from=-50%",
            "--to=+100%",
            "--points",
            "7",
            "--stability-range",
            "-f",
            "json",
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert [r["k"] for r in data["rows"]] == pytest.approx([0.5, 0.75, 1, 1.25, 1.5, 1.75, 2])
    assert all(r["stable"] for r in data["rows"])
    nominal = data["rows"][2]
    assert nominal["phase_margin_deg"] == pytest.approx(ACC_PM_DEG, abs=1e-6)
    assert nominal["peak_u"] == pytest.approx(ACC_PEAK_U, rel=1e-7)
    ac, bc = np.array(ACC_AC), np.array(ACC_BC)

    def p(k):  # the sample's is_stable: Ap = m1 m2/k s^4 + (m1 + m2) s^2, Bp = 1
        return np.polyadd(np.polymul(ac, [1 / k, 0, 2, 0, 0]), bc)

    scan_high = next(k for k in np.arange(1, 10, 0.01) if not roots_stable(p(k))) - 0.01
    scan_low = next(k for k in np.arange(1, 0, -0.01) if not roots_stable(p(k))) + 0.01
    low, high = data["stability_range"]["nominal_interval"]
    assert scan_low - 0.01 < low < scan_low and scan_high < high < scan_high + 0.01
    assert data["stability_range"]["intervals"] == [[low, high]]  # none far away: rounding artefacts are dropped
    for edge, inside in ((low, 1.0), (high, 1.0)):
        outside = edge + (edge - inside) * 0.01
        for _ in range(60):
            middle = 0.5 * (inside + outside)
            inside, outside = (middle, outside) if roots_stable(p(middle)) else (inside, middle)
        assert edge == pytest.approx(inside, rel=1e-9)
    assert low == pytest.approx(0.4711, abs=1e-4) and high == pytest.approx(2.6800, abs=1e-4)


def test_vary_beyond_the_stable_interval_exits_1():
    result = runner.invoke(
        app,
        [
            "vary",
            str(SPECS / "acc-benchmark-loop.yaml"),
            "--param",
            "k",
            "--from=-60%",
            "--to=+200%",
            "--points",
            "3",
            "-f",
            "json",
        ],
    )
    assert result.exit_code == 1, result.output
    rows = json.loads(result.stdout)["rows"]
    assert [r["stable"] for r in rows] == [False, True, False]  # k = 0.4, 1.7, 3 against 0.4711 < k < 2.680


def test_stability_range_refuses_a_parameter_that_does_not_enter_affinely(tmp_path):
    spec = tmp_path / "square.yaml"
    spec.write_text((SPECS / "acc-benchmark-loop.yaml").read_text().replace('"m1*m2"', '"m1**2*m2"'))
    result = runner.invoke(app, ["vary", str(spec), "--param", "m1", "--from=-10%", "--to=+10%", "--stability-range"])
    assert result.exit_code == 3, result.output
    assert (
        "not affine in the parameter" in result.stderr and "enters the plant's coefficients linearly" in result.stderr
    )


def test_vary_on_a_loop_spec_needs_one_of_its_parameters():
    result = runner.invoke(app, ["vary", str(SPECS / "acc-benchmark.yaml"), "--param", "Ks"])
    assert result.exit_code == 2 and "not a parameter" in result.stderr and "m1, m2, k" in result.stderr
    result = runner.invoke(app, ["vary", str(SPECS / "paper-q06.yaml"), "--param", "q", "--stability-range"])
    assert result.exit_code == 2 and "loop specs" in result.output


def test_single_output_loop_reports_control_effort_and_input_disturbance():
    """Paper 001's PID loop: Ap = 0.25 s^4 + s^3 + 2 s^2 + 1.5 s, Ac = s, Bc = 0.5 s^2 + s + 0.2. u/r = Ba Ap/P
    ends at 0 (Ap(0) = 0), u/d = -Bc Bp/P at -1 and y/d = Ac Bp/P at 0 (the integrator in Ac). The peaks
    against python-control's step response on a 1 ms grid (a different method: its own realization)."""
    import control

    data = run_json("loop", SPECS / "pid-paper001-loop.yaml")
    p = [0.25, 1, 2, 2, 1, 0.2]
    t = np.arange(0, 60, 1e-3)
    for key, num in (("control_effort", np.polymul(0.2, [0.25, 1, 2, 1.5, 0])),):
        y = control.step_response(control.tf(num, p), T=t).outputs
        assert data[key]["peak"] == pytest.approx(y[np.argmax(np.abs(y))], rel=1e-6)
    y = control.step_response(control.tf([1, 0], p), T=t).outputs
    assert data["disturbance_step"]["outputs"]["y"]["peak"] == pytest.approx(y[np.argmax(np.abs(y))], rel=1e-6)
    assert data["disturbance_step"]["outputs"]["y"]["final_value"] == 0.0
    assert data["disturbance_step"]["u"]["final_value"] == pytest.approx(-1.0, rel=1e-12)
    assert data["reference_step"]["rise_time_s"] == pytest.approx(5 * 1.1160, abs=5 * 5e-5)  # unchanged


BAD_GENERAL = {
    "malformed-expression.yaml": "malformed-expression.yaml:5:27: plant.den[2]: not an arithmetic expression",
    "unknown-parameter.yaml": "unknown-parameter.yaml:5:30: plant.den[2]: unknown parameter 'm3'",
    "output-without-controller.yaml": "output-without-controller.yaml:6:10: plant.outputs.phi: output 'phi' has no "
    "entry in controller.Bc",
    "controller-without-output.yaml": "controller-without-output.yaml:12:12: controller.Bc.theta: no output 'theta'",
    "several-outputs-one-bc.yaml": "several-outputs-one-bc.yaml:9:7: controller.Bc: the plant has several outputs",
    "unsafe-expression.yaml": 'unsafe-expression.yaml:4:21: plant.num[0]: "\'" (U+0027) is not allowed',
    "expression-comment.yaml": "expression-comment.yaml:4:12: plant.num[0]: '#' (U+0023) is not allowed: a comment",
    "expression-fullwidth-names.yaml": "expression-fullwidth-names.yaml:4:10: plant.num[0]: '\uff4b' (U+FF4B) is not "
    "allowed: names are ASCII letters, digits and _",
    "expression-math-italic.yaml": "expression-math-italic.yaml:5:16: plant.den[2]: '\U0001d458' (U+1D458) is not "
    "allowed: names are ASCII letters",
    "expression-number-overflow.yaml": "expression-number-overflow.yaml:4:12: plant.num[0]: the number 1e400 is out "
    "of the range of a double",
    "expression-multi-line.yaml": "expression-multi-line.yaml:6:14: plant.den[2]: '%' (U+0025) is not allowed",
    "expression-multi-line-block.yaml": "expression-multi-line-block.yaml:11:12: plant.den[2]: '$' (U+0024) is not "
    "allowed",
    "zeros-underscore-number.yaml": "zeros-underscore-number.yaml:3:11: plant.zeros[0]: expected a number or a "
    "complex number such as -1+2j, got '-1_0'",
    "underscore-number.yaml": "underscore-number.yaml:5:19: plant.den[2]: '1_0' is not a number",
}


def test_bad_general_corpus_is_complete():
    assert {p.name for p in BAD.iterdir()} == set(BAD_GENERAL)


@pytest.mark.parametrize("name", sorted(BAD_GENERAL))
@pytest.mark.parametrize("command", ["solve", "loop"])
def test_bad_general_spec_exits_2_with_line_and_column(name, command):
    result = runner.invoke(app, [command, str(BAD / name)])
    assert result.exit_code == 2, result.output
    assert BAD_GENERAL[name] in result.stderr and "Traceback" not in result.output


def test_parametric_plant_equals_its_numbers(tmp_path):
    """The expressions at m1 = m2 = k = 1 give the plant [1, 0, 2, 0, 0] over [1]: the same solution."""
    numeric = tmp_path / "numeric.yaml"
    numeric.write_text(
        (SPECS / "acc-benchmark.yaml")
        .read_text()
        .replace('["k"]', "[1]")
        .replace('["m1*m2", 0, "k*(m1 + m2)", 0, 0]', "[1, 0, 2, 0, 0]")
    )
    assert run_json("solve", numeric)["solutions"] == run_json("solve", SPECS / "acc-benchmark.yaml")["solutions"]


def test_loop_loader_raises_only_spec_errors_on_outputs_and_parameters(tmp_path):
    """Random plants with outputs, parameters and expressions (good and bad), controllers keyed by output
    or not: loading and evaluating the plant raises SpecError or nothing."""
    import yaml
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from cdm_cli.errors import SpecError
    from cdm_cli.spec import load_loop_spec

    coefficient = st.one_of(
        st.integers(-3, 3),
        st.floats(-5, 5),
        st.sampled_from(["k", "k*(", "m1*m2", "1/(k-1)", "k**99", "2**k", "k/0", "-k", "a b", "__import__('os')"]),
    )
    polynomial = st.lists(coefficient, max_size=4)
    names = st.sampled_from(["x", "phi", "1a"])
    spec = st.fixed_dictionaries(
        {
            "parameters": st.dictionaries(
                st.sampled_from(["k", "m1", "kx1"]), st.one_of(st.integers(-2, 2), st.text(max_size=2)), max_size=3
            ),
            "plant": st.one_of(
                st.fixed_dictionaries(
                    {
                        "den": polynomial,
                        "outputs": st.dictionaries(names, st.fixed_dictionaries({"num": polynomial}), max_size=3),
                    }
                ),
                st.fixed_dictionaries({"den": polynomial, "num": polynomial}),
            ),
            "controller": st.fixed_dictionaries(
                {
                    "Ac": st.lists(st.sampled_from([1, "l1", "k"]), max_size=3),
                    "Bc": st.one_of(
                        st.lists(st.sampled_from(["kx1", 1]), max_size=3),
                        st.dictionaries(names, st.lists(st.sampled_from(["kx1", 1, "kp1"]), max_size=3), max_size=3),
                    ),
                }
            ),
            "gamma": st.just([2.5, 2]),
        }
    )
    path = tmp_path / "fuzz.yaml"

    @settings(max_examples=200, deadline=None)
    @given(spec)
    def check(data):
        path.write_text(yaml.safe_dump(data))
        try:
            load_loop_spec(path).problem()
        except SpecError:
            pass

    check()


def test_unstable_cart_pole_loop_exits_1(tmp_path):
    """With kp0 of the other sign, a0 of P is still -73.5 kx0 > 0 but a2 = kx0 - 39.0625 kp0 - 73.5 turns
    negative (-2.69 - 254 - 73.5 < 0), so P is not Hurwitz: the report is written and the exit is 1."""
    spec = tmp_path / "flipped.yaml"
    spec.write_text((SPECS / "cart-pole-loop.yaml").read_text().replace("-6.501510976736376", "6.501510976736376"))
    result = runner.invoke(app, ["loop", str(spec), "-f", "json"])
    assert result.exit_code == 1 and "unstable" in result.stderr
    data = json.loads(result.stdout)
    assert data["stable"] is False and data["reference_step"] is None and data["control_effort"] is None


def test_several_outputs_solve_in_any_time_and_gain_unit():
    """The cart-pole in the time unit T (s -> s'/T, every polynomial times T^4) with the angle measured in
    units c times smaller (B_phi times c): the solution with tau' = tau/T carries the ratios and tau'
    exactly, and kp' = kp/c at T = 1 (the same loop, the angle's gain undone)."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from cdm_cli.core.general.diophantine import solve

    def scaled(p, t, degree=4):  # p(s'/T) T^degree, highest power first
        n = len(p) - 1
        return [c * t ** (degree - (n - i)) for i, c in enumerate(p)]

    base = (
        solve([1, 0, -73.5, 0, 0], [[1, 0, -73.5], [-39.0625, 0, 0]], [1], [["kx1", "kx0"], ["kp1", "kp0"]], GAMMA, TAU)
        .solutions[0]
        .controller
    )

    @settings(max_examples=40, deadline=None)
    @given(st.floats(-3, 3), st.floats(-3, 3))
    def check(log_t, log_c):
        t, c = 10.0**log_t, 10.0**log_c
        ap = scaled([1, 0, -73.5, 0, 0], t)
        bx, bphi = scaled([1, 0, -73.5], t), [c * v for v in scaled([-39.0625, 0, 0], t)]
        (solution,) = solve(ap, [bx, bphi], [1], [["kx1", "kx0"], ["kp1", "kp0"]], GAMMA, TAU / t).solutions
        k = solution.controller
        p = np.polyadd(np.polyadd(ap, np.polymul([k["kx1"], k["kx0"]], bx)), np.polymul([k["kp1"], k["kp0"]], bphi))
        np.testing.assert_allclose(characteristic_ratios(p), GAMMA, rtol=1e-9)
        assert time_constant(p) == pytest.approx(TAU / t, rel=1e-9)
        unscaled = (
            solve(
                [1, 0, -73.5, 0, 0],
                [[1, 0, -73.5], [c * -39.0625, 0, 0]],
                [1],
                [["kx1", "kx0"], ["kp1", "kp0"]],
                GAMMA,
                TAU,
            )
            .solutions[0]
            .controller
        )
        assert unscaled["kp1"] * c == pytest.approx(base["kp1"], rel=1e-9)
        assert unscaled["kp0"] * c == pytest.approx(base["kp0"], rel=1e-9)
        assert unscaled["kx0"] == pytest.approx(base["kx0"], rel=1e-9)

    check()


# cdmtb samples/example_acc.py, get_index: umax = max |u| of the impulse response of -Bc Bd/P (the unit
# impulse of force on m2, w2, with Bd = m1/k s^2 + 1) on its 0.01 s grid over 40 s; for CDM-4 (modified)
# python-control 0.10.2 gives 0.781046387132116. The grid samples the peak at t = 0.12.
ACC_UMAX = 0.781046387132116


def test_acc_disturbance_on_the_second_mass_reproduces_the_sample_umax():
    data = run_json("loop", SPECS / "acc-benchmark-loop.yaml")
    w2 = data["disturbance_inputs"]["w2"]
    u = w2["impulse"]["u"]
    assert ACC_UMAX <= abs(u["peak"]) <= ACC_UMAX * (1 + 1e-4)  # the exact peak, at or above the grid's
    assert u["peak_time_s"] == pytest.approx(0.12, abs=0.005)
    # a step of w2: y = Ac Bd/P ends at Ac(0) Bd(0)/P(0) = l0 k/(k k0), u = -Bc Bd/P at -Bd(0)/Bp(0) = -1
    assert w2["step"]["y"]["final_value"] == pytest.approx(1 / ACC_BC[-1], rel=1e-9)
    assert w2["step"]["u"]["final_value"] == pytest.approx(-1.0, rel=1e-12)
    assert w2["impulse"]["y"]["final_value"] == 0.0


def test_disturbances_need_one_output(tmp_path):
    spec = tmp_path / "d.yaml"
    spec.write_text(
        (SPECS / "cart-pole-loop.yaml")
        .read_text()
        .replace("controller:", "  disturbances:\n    w: {num: [1]}\ncontroller:")
    )
    result = runner.invoke(app, ["loop", str(spec)])
    assert result.exit_code == 2 and "disturbances need the num/den form with one output" in result.stderr


def test_vary_loop_plot(tmp_path):
    picture = tmp_path / "vary.png"
    result = runner.invoke(
        app,
        [
            "vary",
            str(SPECS / "acc-benchmark-loop.yaml"),
            "--param",
            "k",
            "--from=-25%",
            "--to=+25%",
            "--points",
            "2",
            "--plot",
            str(picture),
            "-o",
            str(tmp_path / "v.txt"),
        ],
    )
    assert result.exit_code == 0, result.output
    assert picture.read_bytes().startswith(b"\x89PNG")


def test_rows_agree_with_the_exact_interval():
    """Each row's stability (its own Routh test of P(k)) agrees with membership of k in the exact
    interval, on a grid that crosses both edges; the exit is 1 because rows are unstable."""
    result = runner.invoke(
        app,
        [
            "vary",
            str(SPECS / "acc-benchmark-loop.yaml"),
            "--param",
            "k",
            "--from=-70%",
            "--to=+250%",
            "--points",
            "17",
            "--stability-range",
            "-f",
            "json",
        ],
    )
    assert result.exit_code == 1, result.output
    data = json.loads(result.stdout)
    low, high = data["stability_range"]["nominal_interval"]
    assert [r["stable"] for r in data["rows"]] == [low < r["k"] < high for r in data["rows"]]
    assert any(r["stable"] for r in data["rows"]) and not all(r["stable"] for r in data["rows"])
