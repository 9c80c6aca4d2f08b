"""python-control's own margin and step-response test cases, run through `cdm loop`.

The references are the numbers in python-control 0.10.2's test files, control/tests/margin_test.py
(fixtures `tsys` and `tsys_zmore`) and control/tests/timeresp_test.py (`tsystem`), which print them
to four decimals: each is compared with a tolerance of one unit in its last printed digit (plus the
closed form, where one is derived here). Each plant is closed with a unity controller, Ac = Bc = 1,
so that cdm's loop L = Bc Bp/(Ac Ap) is python-control's open loop.

python-control reports a stability margin sm = 1/Ms and gives inf where cdm gives null with a
status. Where its references differ from a closed form (type0 at K = 0.8: gm 10.0014 against 8/0.8
= 10 exactly), the reference is rounded from a frequency grid and the closed form is used.
"""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app

runner = CliRunner()


def cdm_loop(tmp_path, num, den, ac=(1.0,), bc=(1.0,)):
    spec = tmp_path / "loop.yaml"
    spec.write_text(
        json.dumps(
            {
                "plant": {"num": [float(c) for c in num], "den": [float(c) for c in den]},
                "controller": {"Ac": list(ac), "Bc": list(bc)},
            }
        )
    )
    result = runner.invoke(app, ["loop", str(spec), "-f", "json"])
    return result.exit_code, (json.loads(result.stdout) if result.stdout.strip() else None), result.stderr


def s_poly(*factors):
    """The product of polynomials given highest power first."""
    out = np.array([1.0])
    for f in factors:
        out = np.polymul(out, f)
    return out


DIGIT = 1e-4  # one unit in the last of the four printed decimals


# margin_test.py, tsys: (gm, pm, sm, wpc, wgc, wms); gm and pm inf where no crossing limits them.
MARGIN_CASES = {
    "second-order, no crossing": ([1, 2], [1, 2, 3], (math.inf, math.inf, math.inf, None, None, None)),
    "third-order": ([1], [1, 2, 3, 4], (2.0, math.inf, 0.4170, 1.7321, None, 1.6620)),
    "no gain crossing, 0.01 (10 - s)/((2 + s)(1 + s))": (
        0.01 * np.array([-1, 10]),
        s_poly([1, 2], [1, 1]),
        (300.0, math.inf, 0.9917, 5.6569, None, 2.3171),
    ),
    "three gain crossings": (
        8.75 * np.array([4, 0.4, 1]),
        s_poly([100, 1], [1, 0.22, 1], [1 / 100, 0.08 / 10, 1]),
        (2.2716, 97.5941, 0.5591, 10.0053, 0.0850, 9.9918),
    ),
}


def python_control_margins(num, den):
    """python-control's stability_margins of num/den, computed here at full precision: (gm, pm, sm, wpc, wgc, wms)."""
    import warnings

    import control

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return control.stability_margins(control.tf(np.asarray(num, float), np.asarray(den, float)))


@pytest.mark.parametrize("name", sorted(MARGIN_CASES))
def test_margins_agree_with_python_control_references(name, tmp_path):
    """Against the file's four decimals within its own tolerance (atol 1.5e-2), and against python-control's
    stability_margins run here to 1e-9 (the file's 97.5941 is 97.593979 today: rounded)."""
    num, den, reference = MARGIN_CASES[name]
    code, data, _ = cdm_loop(tmp_path, num, den)
    rob = data["robustness"]
    assert code == 0 and rob["stable"]
    for (gm, pm, sm, wpc, wgc, wms), tolerance in ((reference, 1.5e-2), (python_control_margins(num, den), 1e-9)):
        if math.isinf(gm):
            assert rob["gain_margin"] is None and rob["gain_margin_status"] == "unbounded"
            assert rob["gain_margin_frequency_rad_s"] is None
        else:
            assert rob["gain_margin"] == pytest.approx(gm, abs=tolerance) and rob["gain_margin_status"] == "finite"
            assert rob["gain_margin_frequency_rad_s"] == pytest.approx(wpc, abs=tolerance)
        if math.isinf(pm):
            assert rob["phase_margin_deg"] is None and rob["gain_crossings_rad_s"] == []
        else:
            assert rob["phase_margin_deg"] == pytest.approx(pm, abs=tolerance)
            assert rob["phase_margin_frequency_rad_s"] == pytest.approx(wgc, abs=tolerance)
        if not math.isinf(sm):
            assert 1 / rob["ms"] == pytest.approx(sm, abs=tolerance)
            assert rob["ms_frequency_rad_s"] == pytest.approx(wms, abs=tolerance)


def test_every_gain_crossing_as_python_control_lists_them(tmp_path):
    """margin_test.py, tsys with returnall=True: pm [97.5941, -157.7844, 134.7359] at wgc [0.0850, 0.9373,
    1.0919]; cdm lists every crossing, sorted by frequency."""
    num, den, _ = MARGIN_CASES["three gain crossings"]
    _, data, _ = cdm_loop(tmp_path, num, den)
    rob = data["robustness"]
    np.testing.assert_allclose(rob["gain_crossings_rad_s"], [0.0850, 0.9373, 1.0919], atol=DIGIT)
    np.testing.assert_allclose(rob["phase_margins_deg"], [97.5941, -157.7844, 134.7359], atol=1.5e-2)
    # python-control 0.10.2's stability_margins(returnall=True) of the same loop, printed to 9 digits
    np.testing.assert_allclose(rob["phase_margins_deg"], [97.59397914, -157.78448321, 134.73257365], atol=1e-8)
    np.testing.assert_allclose(rob["gain_crossings_rad_s"], [0.08504515, 0.93725335, 1.09191889], atol=1e-8)


# margin_test.py, test_zmore_margin: margin(K * sys) = (gm, pm, wpc, wgc).
S = [1.0, 0.0]
ZMORE = {
    "type0 K=0.8": (0.8 * np.array([1.0]), s_poly([1, 1], [1, 1], [1, 1]), (10.0, None, math.sqrt(3), None)),
    "type0 K=2": (
        2 * np.array([1.0]),
        s_poly([1, 1], [1, 1], [1, 1]),
        (
            4.0,
            180 - 3 * math.degrees(math.atan(math.sqrt(2 ** (2 / 3) - 1))),
            math.sqrt(3),
            math.sqrt(2 ** (2 / 3) - 1),
        ),
    ),
    "type1": ([1, 0.1], s_poly(S, [1, 1]), (None, 144.9032, None, 0.3162)),
    "example21 K=5000": (
        5000 * 0.002 * s_poly([1, 0.02], [1, 0.05], [1, 5], [1, 10]),
        s_poly([1, -0.0005], [1, 0.0001], [1, 0.01], [1, 0.2], [1, 1], [1, 100], [1, 100]),
        (4.5596, 21.2101, 0.4385, 0.1868),
    ),
}


@pytest.mark.parametrize("name", sorted(ZMORE))
def test_tricky_margins_agree_with_python_control_references(name, tmp_path):
    """type0: K/(s + 1)^3 crosses -180 deg at w = sqrt(3), where |L| = K/8, so gm = 8/K exactly (the file's
    10.0014 and 1.7322 are rounded); at K = 0.8 |L| < 1 everywhere (no pm); at K = 2 |L| = 1 at
    w^2 = 2^(2/3) - 1, pm = 180 - 3 atan(w) = 67.598 deg (the file's 67.6058 is within its atol of 1e-2 only).
    The others at the file's four decimals."""
    num, den, (gm, pm, wpc, wgc) = ZMORE[name]
    code, data, _ = cdm_loop(tmp_path, num, den)
    rob = data["robustness"]
    assert code == 0 and rob["stable"]
    tolerance = 1e-12 if name.startswith("type0") else DIGIT
    if gm is None:
        assert rob["gain_margin"] is None and rob["gain_margin_status"] == "unbounded"
    else:
        assert rob["gain_margin"] == pytest.approx(gm, abs=tolerance)
        assert rob["gain_margin_frequency_rad_s"] == pytest.approx(wpc, abs=tolerance)
    if pm is None:
        assert rob["phase_margin_deg"] is None
    else:
        assert rob["phase_margin_deg"] == pytest.approx(pm, abs=tolerance)
        assert rob["phase_margin_frequency_rad_s"] == pytest.approx(wgc, abs=tolerance)


def test_lower_gain_margin_and_its_frequency(tmp_path):
    """A conditionally stable loop: margin_test.py, test_zmore_stability_margins, lists the phase crossings of
    example21 (K = 1) with the gains [0.01, 179.2931, 2.2798e4, ...] at [0, 0.0243, 0.4385, ...]. At K = 5000
    the gains divide by 5000: the largest below 1, 179.2931/5000, at w = 0.0243 is the lower gain margin,
    the smallest above 1 (2.2798e4/5000 = 4.5596 at 0.4385) the upper. The file's 179.2931 is within its rtol
    of 1e-3 only: python-control 0.10.2 gives 3.58812253e-02 for the lower margin at K = 5000 (printed to 9
    digits), the reference used."""
    num, den, _ = ZMORE["example21 K=5000"]
    _, data, _ = cdm_loop(tmp_path, num, den)
    rob = data["robustness"]
    assert rob["gain_margin_lower"] == pytest.approx(179.2931 / 5000, rel=1e-3)
    assert rob["gain_margin_lower"] == pytest.approx(3.58812253e-02, rel=1e-8)
    assert rob["gain_margin"] == pytest.approx(4.55961002, rel=1e-8)
    assert rob["gain_margin_lower_frequency_rad_s"] == pytest.approx(0.0243, abs=DIGIT)
    assert rob["gain_margin_lower_status"] == "finite"


def test_degree_one_loops_report_margins_and_steps(tmp_path):
    """The closed loops of degree 1 in margin_test.py (tsys: 1/(1 + s) and 3 (10 + s)/(2 + s), no crossings;
    tsys_zmore: typem1 2 s/(s + 1), pm -120.0007 at 0.5774) with a unity controller. Closed forms: |2 jw/(jw + 1)|
    = 1 at w = 1/sqrt(3), where the phase of L is 90 - 30 deg, so pm = 60 + 180 - 360 = -120 deg. 1/(s + 1)
    gives y/r = 2/(s + 2): rise ln(9)/2, settling ln(50)/2. 3 (s + 10)/(s + 2) gives P = 4 s + 32, Ba = 32/30 and
    y = 1 - 0.2 exp(-8 t): above 10 % at once, 90 % at ln(2)/8, in the 2 % band from ln(10)/8."""
    code, data, _ = cdm_loop(tmp_path, [1], [1, 1])
    assert code == 0 and data["gamma"] == [] and data["ratios_note"] == "not applicable: P has degree 1"
    assert data["tau"] == 0.5 and data["robustness"]["gain_margin_status"] == "unbounded"
    assert data["robustness"]["phase_margin_deg"] is None
    assert data["reference_step"]["rise_time_s"] == pytest.approx(math.log(9) / 2, rel=1e-9)
    assert data["reference_step"]["settling_time_s"] == pytest.approx(math.log(50) / 2, rel=1e-9)
    code, data, _ = cdm_loop(tmp_path, [3, 30], [1, 2])
    assert code == 0 and data["coefficients"] == [4.0, 32.0] and data["prefilter_Ba"] == pytest.approx(32 / 30)
    assert data["reference_step"]["rise_time_s"] == pytest.approx(math.log(2) / 8, rel=1e-9)
    assert data["reference_step"]["settling_time_s"] == pytest.approx(math.log(10) / 8, rel=1e-9)
    assert data["reference_step"]["overshoot_pct"] == 0.0
    code, data, _ = cdm_loop(tmp_path, [2, 0], [1, 1])
    rob = data["robustness"]
    assert code == 0 and rob["phase_margin_deg"] == pytest.approx(-120.0, abs=1e-12)
    assert rob["phase_margin_frequency_rad_s"] == pytest.approx(1 / math.sqrt(3), rel=1e-12)
    assert data["reference_step"]["rise_time_s"] is None and data["prefilter_Ba"] is None  # Bp(0) = 0


def test_step_of_a_degree_one_non_minimum_phase_loop(tmp_path):
    """timeresp_test.py, siso_tf_asymptotic_from_neg1: (-s + 1)/(s + 1) has RiseTime 2.197, SettlingTime 4.605,
    Overshoot 0 and Peak 1. As a loop: plant (-s + 1)/(2 s), unity controller, P = s + 1, Ba = 1. Closed form
    y = 1 - 2 exp(-t): 10 % at ln(2/0.9), 90 % at ln(20), so rise ln(9); 2 % band from ln(100)."""
    code, data, _ = cdm_loop(tmp_path, [-1, 1], [2, 0])
    step = data["reference_step"]
    assert code == 0 and data["coefficients"] == [1.0, 1.0]
    assert step["rise_time_s"] == pytest.approx(2.197, abs=1e-3)
    assert step["rise_time_s"] == pytest.approx(math.log(9), rel=1e-9)
    assert step["settling_time_s"] == pytest.approx(4.605, abs=1e-3)
    assert step["settling_time_s"] == pytest.approx(math.log(100), rel=1e-9)
    assert step["overshoot_pct"] == 0.0


def test_step_of_the_matlab_stepinfo_example(tmp_path):
    """timeresp_test.py, siso_tf_step_matlab, (s^2 + 5 s + 5)/(s^4 + 1.65 s^3 + 5 s^2 + 6.5 s + 2) (MATLAB's
    stepinfo help): RiseTime 3.8456, SettlingTime 27.9762, Overshoot 7.4915 %, Peak 2.6873 at 8.0530,
    MATLAB's numbers from its own grid. python-control's step_info, run here on a grid of 1e-4 (it reads
    crossings off the grid, so within one step), is the fine reference: MATLAB's differ from it by 2e-3 in
    the rise time and 2e-2 in the overshoot. As a loop with a unity controller the plant is Bp/(P - Bp);
    Ba = P(0)/Bp(0) = 0.4 scales the final value 2.5 to 1 and the peak with it."""
    import warnings

    import control

    bp, closed = np.array([1, 5, 5.0]), np.array([1, 1.65, 5, 6.5, 2])
    code, data, _ = cdm_loop(tmp_path, bp, closed - np.pad(bp, (2, 0)))
    step = data["reference_step"]
    assert code == 0 and data["coefficients"] == pytest.approx(closed.tolist(), rel=1e-15)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fine = control.step_info(control.tf(bp, closed), T=np.linspace(0, 60, 600001))
    assert step["rise_time_s"] == pytest.approx(fine["RiseTime"], abs=2e-4)
    assert step["settling_time_s"] == pytest.approx(fine["SettlingTime"], abs=2e-4)
    assert step["overshoot_pct"] == pytest.approx(fine["Overshoot"], abs=1e-4)
    assert step["peak"] == pytest.approx(fine["Peak"] * 0.4, rel=1e-8)
    assert step["rise_time_s"] == pytest.approx(3.8456, abs=3e-3)  # MATLAB's, to its grid
    assert step["overshoot_pct"] == pytest.approx(7.4915, abs=3e-2)


def test_a_null_gain_margin_says_unbounded_or_not_defined(tmp_path):
    """Stable with no phase crossing: unbounded. 1/(s^3 + 2 s^2 + 3 s + 4) times 3 (gm 2, so K = 3 is past it,
    P = s^3 + 2 s^2 + 3 s + 7, Routh 2 * 3 < 7): unstable, and no margin is defined."""
    _, data, _ = cdm_loop(tmp_path, [1, 2], [1, 2, 3])
    assert data["robustness"]["gain_margin"] is None and data["robustness"]["gain_margin_status"] == "unbounded"
    code, data, _ = cdm_loop(tmp_path, [3], [1, 2, 3, 4])
    rob = data["robustness"]
    assert code == 1 and not rob["stable"] and rob["gain_margin"] is None
    assert rob["gain_margin_status"] == "not_defined" and rob["gain_margin_lower_status"] == "not_defined"


def test_improper_plant_and_improper_controller_follow_one_rule(tmp_path):
    """The loop L = (1.9 s + 1)/s^2 of margin_test.py's test_frd (C = 1 + 1.9 s, G = 1/s^2), its improper
    factor in the controller (Ac = 1, Bc = 1.9 s + 1) or in the plant (Bp = 1.9 s + 1 over 1, Ac = s^2):
    the same L and P = s^2 + 1.9 s + 1, so the same margins; but a disturbance at the plant input reaches y
    through Ac Bp/P = s^2 (1.9 s + 1)/P in the second, which is improper, so that one is refused (exit 2)
    for that reason. An improper plant whose responses are proper, (s^2 + 2 s + 3)/(s + 1) with Ac = Bc = 1,
    is analysed."""
    code, controller_side, _ = cdm_loop(tmp_path, [1], [1, 0, 0], ac=[1.0], bc=[1.9, 1.0])
    assert code == 0 and controller_side["coefficients"] == [1.0, 1.9, 1.0]
    code, _, stderr = cdm_loop(tmp_path, [1.9, 1.0], [1], ac=[1.0, 0.0, 0.0], bc=[1.0])
    assert code == 2 and "y/d = Ac B/P to a disturbance at the plant input is improper" in stderr
    code, data, _ = cdm_loop(tmp_path, [1, 2, 3], [1, 1])
    assert code == 0 and data["coefficients"] == [1.0, 3.0, 4.0] and data["stable"]
