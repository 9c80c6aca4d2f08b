"""cdm solve and cdm loop against paper 001's PID example, the two-mass closed forms, and known loops."""

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from cdm_cli.cli import app
from cdm_cli.core.drive.twomass import TwoMassPlant, design_mipd
from cdm_cli.core.general.diophantine import solve
from cdm_cli.core.general.loop import analyze_loop
from cdm_cli.core.poly.ratios import characteristic_ratios, time_constant
from cdm_cli.errors import InfeasibleDesign

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[3]
PID_PLANT = [0.25, 1, 2, 1.5, 0]


def test_pid_example_of_paper_001():
    """Paper 001, 2.4: Ap = 0.25s^4 + s^3 + 2s^2 + 1.5s, Bp = 1, Ac = s, Bc = k2 s^2 + k1 s + k0 with the
    nominal ratios give k2 = 0.5, k1 = 1, k0 = 0.2 and tau = 5."""
    result = runner.invoke(app, ["solve", str(ROOT / "specs" / "pid-paper001.yaml"), "-f", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    (solution,) = data["solutions"]
    assert solution["controller"] == pytest.approx({"k2": 0.5, "k1": 1.0, "k0": 0.2}, rel=1e-12)
    assert solution["tau"] == pytest.approx(5.0, rel=1e-12)
    assert solution["coefficients"] == pytest.approx([0.25, 1, 2, 2, 1, 0.2], rel=1e-12)
    assert solution["stable"] is True
    assert solution["prefilter_Ba"] == pytest.approx(0.2, rel=1e-12)
    assert data["structure"]["kind"] == "over-determined"


# tau1 of (32) against the admissible range (tau_min, tau_max) of (30)-(31) for the nominal ratios
# (1.6246, 6.8819): inside it a0 > 0; above it a0 < 0 in (29), every coefficient negative.
TAU1_SIGN = {0.3: 1, 0.6: -1, 0.9: -1}


@pytest.mark.parametrize("q", sorted(TAU1_SIGN))
def test_two_mass_as_a_general_plant_reproduces_tau1_and_tau2(q):
    """The consistency condition is (32), so solve finds both of its roots, and nothing else.

    tau2 gives the gains of cdm design. tau1 is a solution too: at q = 0.3 it is admissible (a0 > 0,
    "tau1 is admissible too" in design), at q = 0.6 and 0.9 it lies above tau_max, so a0 = Ki < 0 in (29)
    and every coefficient is negative: the same controller Bc/Ac and the same roots as -P, reported with
    sign -1. Either way the rebuilt A_c A_p + B_c B_p carries the nominal ratios and tau1.
    """
    design = design_mipd(TwoMassPlant.from_q(q))
    result = solve([q, 0, 1, 0], [1, 0, 1], ["Td", 1, 0], ["Kd", "Kp", "Ki"], [2.5, 2, 2, 2])
    assert not result.rejected
    fast, slow = result.solutions  # sorted by tau
    assert fast.tau == pytest.approx(design.tau.tau2, rel=1e-12) and fast.sign == 1
    for name in ("Kp", "Ki", "Kd", "Td"):
        assert fast.controller[name] == pytest.approx(float(getattr(design.gains, name)), rel=1e-10)
    assert slow.tau == pytest.approx(design.tau.tau1, rel=1e-12)
    assert slow.sign == TAU1_SIGN[q]
    assert (design.tau.tau_min < design.tau.tau1 < design.tau.tau_max) == (TAU1_SIGN[q] == 1)
    k = slow.controller
    rebuilt = np.polyadd(np.polymul([k["Td"], 1, 0], [q, 0, 1, 0]), np.polymul([k["Kd"], k["Kp"], k["Ki"]], [1, 0, 1]))
    assert np.sign(rebuilt).tolist() == [TAU1_SIGN[q]] * 6 and np.sign(k["Ki"]) == TAU1_SIGN[q]
    np.testing.assert_allclose(characteristic_ratios(rebuilt), [2.5, 2, 2, 2], rtol=1e-10)
    assert time_constant(rebuilt) == pytest.approx(design.tau.tau1, rel=1e-10)
    np.testing.assert_allclose(slow.coefficients, TAU1_SIGN[q] * rebuilt, rtol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.2, 3.0), min_size=3, max_size=3), st.lists(st.floats(0.05, 3.0), min_size=3, max_size=3))
def test_a_known_controller_is_recovered_and_solutions_carry_the_ratios(plant_tail, gains):
    """Build P from a chosen PID on a random plant s(s^3 + ...), assign its own ratios, solve: every
    solution carries them exactly, and the chosen controller is among the solutions."""
    ap = [1.0, *plant_tail, 0.0]
    k2, k1, k0 = gains
    closed = np.polyadd(np.polymul([1, 0], ap), [k2, k1, k0])
    assume(np.all(closed > 0))
    gammas = characteristic_ratios(closed)
    result = solve(ap, [1.0], [1, 0], ["k2", "k1", "k0"], list(gammas))
    for s in result.solutions:
        rebuilt = np.polyadd(np.polymul([1, 0], ap), [s.controller["k2"], s.controller["k1"], s.controller["k0"]])
        np.testing.assert_allclose(characteristic_ratios(rebuilt), gammas, rtol=1e-7)
        assert time_constant(rebuilt) == pytest.approx(s.tau, rel=1e-9)
    assert any(np.allclose([s.controller[k] for k in ("k2", "k1", "k0")], gains, rtol=1e-6) for s in result.solutions)


def test_free_ratio_with_tau_given_matches_the_closed_form_gamma4():
    from cdm_cli.core.drive.families import gamma4_for_tau

    result = solve([0.6, 0, 1, 0], [1, 0, 1], ["Td", 1, 0], ["Kd", "Kp", "Ki"], [2.5, 2, 2, None], tau=6.5)
    (s,) = result.solutions
    assert s.gamma[3] == pytest.approx(gamma4_for_tau(0.6, 6.5, (2.5, 2, 2)), rel=1e-9)
    assert s.tau == pytest.approx(6.5, rel=1e-12)


def test_full_order_pole_placement_through_the_sylvester_matrix():
    """1/(s(s+1)) with Ac = s + l0 (monic) and Bc = k1 s + k0: the whole cubic target is assigned by
    gamma = [2.5, 2] and tau = 2, and the solution must equal that target polynomial."""
    from cdm_cli.core.poly.ratios import coefficients_from_ratios

    result = solve([1, 1, 0], [1], [1, "l0"], ["k1", "k0"], [2.5, 2.0], tau=2.0)
    assert result.structure.full_order and result.structure.kind == "determined"
    (s,) = result.solutions
    target = coefficients_from_ratios([2.5, 2.0], 2.0, s.coefficients[-1])
    np.testing.assert_allclose(s.coefficients, target, rtol=1e-12)


def test_under_determined_and_inconsistent_requests_exit_3(tmp_path):
    """(l2 s^2 + l1 s)(s^4 + 3s^3 + 3s^2 + s) + k2 s^2 + k1 s + k0: a6 = l2, a5 = 3 l2 + l1,
    a4 = 3 l2 + 3 l1, a3 = l2 + 3 l1 whatever the unknowns, so 8 a6 - 3 a5 + a3 = 0 and
    6 a6 - 3 a5 + a4 = 0: two relations no tau satisfies with the nominal ratios."""
    spec = tmp_path / "under.yaml"
    spec.write_text(
        "plant:\n  num: [1]\n  den: [1, 3, 3, 1]\ncontroller:\n  Ac: [1, l1, l0]\n  Bc: [k2, k1, k0]\n"
        "gamma: [2.5, 2, 2, 2]\n"
    )
    result = runner.invoke(app, ["solve", str(spec)])
    assert result.exit_code == 3 and "under-determined" in result.stderr
    with pytest.raises(InfeasibleDesign) as error:
        solve([1, 3, 3, 1, 0], [1], ["l2", "l1", 0], ["k2", "k1", "k0"], [2.5, 2, 2, 2, 2])
    assert "8 a6 - 3 a5 + a3 = 0 whatever the unknowns" in str(error.value)
    assert "6 a6 - 3 a5 + a4 = 0 whatever the unknowns" in str(error.value)


# The two-inertia drive of the CDM literature, SI units (kg m^2, N m/rad).
JM, JL, KS = 4.016e-3, 2.921e-3, 39.21


def two_inertia(jm=JM, jl=JL, ks=KS, unit=1.0, gain=1.0):
    """Ap, Bp of the motor speed over torque, in the time unit 1/unit s and with Bp scaled by gain.

    A time unit T (t' = T t, so s = T s'): G'(s') = gain G(T s'); the coefficient of s^i gets T^i and
    both polynomials are divided by T^3 to keep Ap monic.
    """
    num = np.array([1 / jm, 0, ks / (jm * jl)]) * unit ** np.array([2.0, 1, 0]) * gain / unit**3
    den = np.array([1, 0, ks * (1 / jm + 1 / jl), 0]) * unit ** np.array([3.0, 2, 1, 0]) / unit**3
    return den, num


def test_two_inertia_drive_in_si_units_solves_with_the_closed_form_tau():
    """With Ac = s and Bc = k2 s^2 + k1 s + k0 on Bp = b2 s^2 + b0, P has a3 = k1 b2 and a1 = k1 b0 whatever
    the gains, so a3/a1 = b2/b0 = Jl/Ks. By (A.8) a3/a1 = tau^2/(gamma1^2 gamma2), hence
    tau = gamma1 sqrt(gamma2 Jl/Ks) = 30.5156 ms. The solution is also checked by rebuilding
    P = Ac Ap + Bc Bp with numpy and reading its ratios and tau. Before equilibration this plant was
    refused ("inconsistent, residual 1e-06")."""
    result = runner.invoke(app, ["solve", str(ROOT / "specs" / "two-inertia-si-solve.yaml"), "-f", "json"])
    assert result.exit_code == 0, result.output
    (solution,) = json.loads(result.stdout)["solutions"]
    expected_tau = 2.5 * np.sqrt(2 * JL / KS)
    assert solution["tau"] == pytest.approx(expected_tau, rel=1e-12)
    den, num = two_inertia()
    k = solution["controller"]
    rebuilt = np.polyadd(np.polymul([1, 0], den), np.polymul([k["k2"], k["k1"], k["k0"]], num))
    np.testing.assert_allclose(characteristic_ratios(rebuilt), [2.5, 2, 2], rtol=1e-12)
    assert time_constant(rebuilt) == pytest.approx(expected_tau, rel=1e-12)
    np.testing.assert_allclose(solution["coefficients"], rebuilt, rtol=1e-12)
    assert solution["stable"] is True and solution["sign"] == 1


TIME_UNITS = {"s": 1.0, "ms": 1e3, "normalized": np.sqrt(KS / JL)}  # normalized: 1/omega_a, omega_a^2 = Ks/Jl


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(sorted(TIME_UNITS)), st.integers(-200, 200), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_solve_is_invariant_under_time_and_gain_units(unit_name, decade, log_jm, log_ks):
    """The same drive in s, ms or normalized time, with Bp scaled by g = 10^k, gives the same design.

    Derivation: with t' = T t we have s = T s' and G'(s') = g G(T s'). The same controller reads
    C'(s') = C(T s')/g; Ac(T s') = T s', so dividing Ac and Bc by T keeps Ac' = s' and gives
    k'_j = k_j T^(j-1)/g for the coefficient of s^j. Then P'(s') = P(T s')/T^4: the same roots in s',
    the same ratios, and tau' = a'_1/a'_0 = T tau. References: the SI solution transformed, the closed
    form tau = gamma1 sqrt(gamma2 Jl/Ks) (previous test), and P' rebuilt from the solution.
    """
    jm, ks = JM * 10**log_jm, KS * 10**log_ks
    unit, gain = TIME_UNITS[unit_name], 10.0**decade
    reference = solve(*two_inertia(jm, JL, ks), [1, 0], ["k2", "k1", "k0"], [2.5, 2, 2])
    scaled = solve(*two_inertia(jm, JL, ks, unit, gain), [1, 0], ["k2", "k1", "k0"], [2.5, 2, 2])
    (si,), (other,) = reference.solutions, scaled.solutions
    assert not reference.rejected and not scaled.rejected
    assert si.tau == pytest.approx(2.5 * np.sqrt(2 * JL / ks), rel=1e-11)
    assert other.tau == pytest.approx(unit * si.tau, rel=1e-11)
    for name, power in (("k2", 2), ("k1", 1), ("k0", 0)):
        assert other.controller[name] == pytest.approx(si.controller[name] * unit ** (power - 1) / gain, rel=1e-10)
    den, num = two_inertia(jm, JL, ks, unit, gain)
    k = other.controller
    rebuilt = np.polyadd(np.polymul([1, 0], den), np.polymul([k["k2"], k["k1"], k["k0"]], num))
    np.testing.assert_allclose(characteristic_ratios(rebuilt), [2.5, 2, 2], rtol=1e-10)
    assert time_constant(rebuilt) == pytest.approx(unit * 2.5 * np.sqrt(2 * JL / ks), rel=1e-10)


@settings(max_examples=40, deadline=None)
@given(st.floats(-4.0, 4.0), st.integers(-50, 50))
def test_free_ratio_is_invariant_under_time_and_gain_units(log_unit, decade):
    """The normalized two-mass plant (13) at q = 0.6 with tau = 6.5 given and gamma_4 free, in the time unit
    T (s = T s') with Bp scaled by g = 10^k. Ap(T s') = q T^3 s'^3 + T s', Bp' = g (T^2 s'^2 + 1);
    Ac(T s')/T = Td T s'^2 + s' keeps the fixed 1, so Td' = Td T, and Bc' = Bc(T s')/(g T) gives
    Kd' = Kd T/g, Kp' = Kp/g, Ki' = Ki/(g T), with tau' = T tau. gamma_4 is unchanged and equals the
    closed form of families.gamma4_for_tau."""
    from cdm_cli.core.drive.families import gamma4_for_tau

    unit, gain = 10.0**log_unit, 10.0**decade
    (ref,) = solve([0.6, 0, 1, 0], [1, 0, 1], ["Td", 1, 0], ["Kd", "Kp", "Ki"], [2.5, 2, 2, None], tau=6.5).solutions
    ap = np.array([0.6, 0, 1, 0]) * unit ** np.arange(3, -1, -1.0)
    bp = gain * np.array([1, 0, 1]) * unit ** np.arange(2, -1, -1.0)
    (s,) = solve(ap, bp, ["Td", 1, 0], ["Kd", "Kp", "Ki"], [2.5, 2, 2, None], tau=6.5 * unit).solutions
    assert s.gamma[3] == pytest.approx(gamma4_for_tau(0.6, 6.5, (2.5, 2, 2)), rel=1e-9)
    r = ref.controller
    expected = {"Td": r["Td"] * unit, "Kd": r["Kd"] * unit / gain, "Kp": r["Kp"] / gain, "Ki": r["Ki"] / (gain * unit)}
    assert s.controller == pytest.approx(expected, rel=1e-9)


def test_every_coefficient_negative_is_a_sign_choice():
    """1/(s^2 + s), Bc = k1 s + k0, gamma = [2.5, 2], tau = 2.5.

    With Ac = l1 s - 1: P = l1 s^3 + (l1 - 1) s^2 + (k1 - 1) s + k0 = a0 (tau^3/12.5 s^3 + tau^2/2.5 s^2 + tau s + 1)
    by (A.8). a3 - a2 = 1 gives a0 (1.25 - 2.5) = 1, a0 = -0.8, so l1 = -1, k1 = -1, k0 = -0.8 and
    P = -(s^3 + 2 s^2 + 2 s + 0.8). With Ac = l1 s + 1 the same steps give a0 = 0.8, l1 = 1, k1 = 1,
    k0 = 0.8: the same controller (s + 0.8)/(s + 1) and the same closed-loop roots.
    """
    flipped = solve([1, 1, 0], [1], ["l1", -1], ["k1", "k0"], [2.5, 2], tau=2.5)
    plain = solve([1, 1, 0], [1], ["l1", 1], ["k1", "k0"], [2.5, 2], tau=2.5)
    (f,), (p,) = flipped.solutions, plain.solutions
    assert f.sign == -1 and p.sign == 1
    assert f.controller == pytest.approx({"l1": -1.0, "k1": -1.0, "k0": -0.8}, rel=1e-12)
    assert p.controller == pytest.approx({"l1": 1.0, "k1": 1.0, "k0": 0.8}, rel=1e-12)
    np.testing.assert_allclose(f.coefficients, [1, 2, 2, 0.8], rtol=1e-12)
    np.testing.assert_allclose(p.coefficients, [1, 2, 2, 0.8], rtol=1e-12)
    assert f.stable and p.stable
    # B_a follows A_c A_p + B_c B_p as implemented: -0.8 over -P is the same unit-DC-gain reference response.
    assert f.prefilter == pytest.approx(-0.8, rel=1e-12) and p.prefilter == pytest.approx(0.8, rel=1e-12)


def test_sign_choice_in_the_cli_is_reported(tmp_path):
    spec = tmp_path / "flip.yaml"
    spec.write_text(
        "plant:\n  num: [1]\n  den: [1, 1, 0]\ncontroller:\n  Ac: [l1, -1]\n  Bc: [k1, k0]\ngamma: [2.5, 2]\ntau: 2.5\n"
    )
    result = runner.invoke(app, ["solve", str(spec), "-f", "json"])
    assert result.exit_code == 0, result.output
    (solution,) = json.loads(result.stdout)["solutions"]
    assert solution["sign"] == -1 and solution["coefficients"] == pytest.approx([1, 2, 2, 0.8], rel=1e-12)
    table = runner.invoke(app, ["solve", str(spec)])
    assert table.exit_code == 0 and "every coefficient of Ac Ap + Bc Bp is negative" in table.stdout


def test_no_solution_says_which_coefficients_are_fixed_and_the_tau_they_force(tmp_path):
    """1/(s^3 + s^2) with Ac = 1, Bc = k1 s + k0: P = s^3 + s^2 + k1 s + k0, so a3 = a2 = 1 whatever the
    gains. By (A.8) a3/a2 = tau/(gamma1 gamma2), hence tau = 5 with the nominal ratios, and tau = 1 cannot
    hold. With tau = 5: a0 = a2 gamma1/tau^2 = 0.1 = k0 and k1 = a0 tau = 0.5. Freeing gamma_2 at tau = 1
    gives gamma_2 = tau/gamma_1 = 0.4, and gamma_1 gamma_2 = 1 is the third-order Hurwitz limit
    (a2 a1 > a3 a0 iff gamma_1 gamma_2 > 1)."""
    spec = tmp_path / "fixed.yaml"
    spec.write_text(
        "plant:\n  num: [1]\n  den: [1, 1, 0, 0]\ncontroller:\n  Ac: [1]\n  Bc: [k1, k0]\ngamma: [2.5, 2]\ntau: 1\n"
    )
    result = runner.invoke(app, ["solve", str(spec)])
    assert result.exit_code == 3
    message = " ".join(result.stderr.split())
    assert "fix a3 = 1, a2 = 1, so tau = 5; give `tau: 5`" in message, message
    assert "residual" not in message
    assert "free gamma_2 (then 0.4, at the stability limit)" in message
    spec.write_text(spec.read_text().replace("tau: 1", "tau: 5"))
    fixed = runner.invoke(app, ["solve", str(spec), "-f", "json"])
    assert fixed.exit_code == 0, fixed.output
    (solution,) = json.loads(fixed.stdout)["solutions"]
    assert solution["controller"] == pytest.approx({"k1": 0.5, "k0": 0.1}, rel=1e-12)


def test_no_solution_names_the_ratio_the_structure_fixes():
    """The SI drive with tau given: a3/a1 = Jl/Ks is fixed (see the closed-form test), so the message
    names that ratio and the only tau, gamma1 sqrt(gamma2 Jl/Ks), printed to 12 digits so that it can be
    pasted back; pasting it back solves. Freeing gamma_2 at tau = 0.02 instead: a3/a1 = tau^2/(gamma1^2
    gamma2) gives gamma2 = tau^2 Ks/(gamma1^2 Jl) = 0.859103, and a quartic is Hurwitz iff
    1/(gamma1 gamma2) + 1/(gamma2 gamma3) < 1, here 1.048: unstable."""
    den, num = two_inertia()
    with pytest.raises(InfeasibleDesign) as error:
        solve(den, num, [1, 0], ["k2", "k1", "k0"], [2.5, 2, 2], tau=0.02)
    message = str(error.value)
    assert f"a3/a1 = {JL / KS:.6g} whatever the unknowns" in message
    tau = 2.5 * np.sqrt(2 * JL / KS)
    assert f"so tau = {tau:.12g}; give `tau: {tau:.12g}`" in message
    gamma2 = 0.02**2 * KS / (2.5**2 * JL)
    assert f"free gamma_2 (then {gamma2:.6g}, unstable)" in message
    assert 1 / (2.5 * gamma2) + 1 / (2 * gamma2) > 1
    (again,) = solve(den, num, [1, 0], ["k2", "k1", "k0"], [2.5, 2, 2], tau=float(f"{tau:.12g}")).solutions
    assert again.tau == pytest.approx(tau, rel=1e-11)


def test_fixed_coefficients_that_disagree_are_named_with_their_tau():
    """P = s^4 + 2 s^3 + 3 s^2 + k1 s + k0 (Ac = 1 on 1/(s^4 + 2s^3 + 3s^2)): by (A.8) a4/a3 = tau/(g1 g2 g3)
    = tau/10 forces tau = 5 and a3/a2 = tau/(g1 g2) = tau/5 forces tau = 10/3; no tau is consistent."""
    with pytest.raises(InfeasibleDesign) as error:
        solve([1, 2, 3, 0, 0], [1], [1], ["k1", "k0"], [2.5, 2, 2])
    message = str(error.value)
    assert "fix a4 = 1, a3 = 2, a2 = 3" in message
    assert "a3 and a2 force tau = 3.33333" in message and "a4 and a3 force tau = 5" in message


def test_loop_reproduces_paper_001_and_python_control_margins():
    import control

    result = runner.invoke(app, ["loop", str(ROOT / "specs" / "pid-paper001-loop.yaml"), "-f", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["gamma"] == pytest.approx([2.5, 2, 2, 2]) and data["tau"] == pytest.approx(5.0)
    assert data["gamma_star"] == pytest.approx([0.5, 0.9, 1.0, 0.5])
    gm, pm, sm, *_ = control.stability_margins(control.tf([0.5, 1, 0.2], np.polymul([1, 0], PID_PLANT)))
    assert data["robustness"]["phase_margin_deg"] == pytest.approx(pm, abs=1e-6)
    assert data["robustness"]["gain_margin"] == pytest.approx(gm, rel=1e-6)
    assert data["robustness"]["ms"] == pytest.approx(1 / sm, rel=1e-6)
    # Ba Bp / P with Bp = 1 is the all-pole nominal loop at tau = 5: rise time 5 x 1.1160.
    assert data["reference_step"]["rise_time_s"] == pytest.approx(5 * 1.1160, abs=5 * 5e-5)


def test_loop_analysis_of_a_zero_coefficient_is_an_unstable_loop():
    """P = s^2 + 1 (Bc = 0): roots +-j on the axis, so not Hurwitz; the analysis is computed (exit 1
    in the command), and only a loop without degree 2 or with a root at s = 0 has no analysis."""
    result = analyze_loop([1, 0, 1], [1], [1], [0])
    assert not result.polynomial.stable and result.reference is None
    with pytest.raises(InfeasibleDesign, match="root at s = 0"):
        analyze_loop([1, 1, 0], [1], [1], [0])


BAD_LOOP_SPECS = {
    "solve-no-gamma.yaml": ("solve", "gamma: cdm solve needs the ratios"),
    "improper-disturbance-response.yaml": ("loop", "y/d = Ac B/P to a disturbance at the plant input is improper"),
    "poles-not-conjugate.yaml": ("solve", "conjugate pairs"),
    "both-plant-forms.yaml": ("loop", "not both"),
    "bad-coefficient-name.yaml": ("solve", "expected a number or a name"),
    "bad-ratio.yaml": ("solve", "gamma[1]"),
    "missing-bc.yaml": ("solve", "controller.Bc: required field is missing"),
    "empty-bc.yaml": ("solve", "empty-bc.yaml:7:7: controller.Bc: at least 1 entry, got 0"),  # had exited 3
    "empty-ac.yaml": ("loop", "empty-ac.yaml:6:7: controller.Ac: at least 1 entry, got 0"),
    "unknown-key.yaml": ("loop", "unknown key 'Ba'"),
    "zero-denominator.yaml": ("loop", "must not be zero"),
    "too-long-den.yaml": ("loop", "plant.den: at most 101 entries, got 3001"),
    "too-many-poles.yaml": ("solve", "plant.poles: at most 100 entries, got 150"),
    "delay-and-sample-time.yaml": ("loop", "delay_s and sample_time_s: give one"),
    "negative-delay.yaml": ("loop", "negative-delay.yaml:3:10: delay_s: must be at least 0, got -0.3"),
    "infinite-delay.yaml": ("loop", "delay_s: expected a finite number, got inf"),
    "text-delay.yaml": ("loop", "delay_s: expected a number, got '0.3'"),
    "zero-sample-time.yaml": ("loop", "sample_time_s: must be above 0, got 0"),
    "delay-biproper-loop.yaml": ("loop", "delay_s: L = Bc Bp/(Ac Ap) is not strictly proper"),
    "sampled-improper-plant.yaml": ("loop", "sample_time_s: the plant is improper"),
    "sampled-improper-controller.yaml": ("loop", "sample_time_s: the controller is improper"),
    "delay-several-outputs.yaml": ("loop", "delay_s: not supported with several outputs"),
    "sampled-with-disturbances.yaml": ("loop", "plant.disturbances: step responses are not computed"),
}


def test_bad_loop_corpus_is_complete():
    assert {p.name for p in (ROOT / "tests" / "data" / "bad-loop").iterdir()} == set(BAD_LOOP_SPECS)


@pytest.mark.parametrize("name", sorted(BAD_LOOP_SPECS))
def test_bad_loop_spec_exits_2(name, tmp_path):
    command, message = BAD_LOOP_SPECS[name]
    out = tmp_path / "out.json"
    result = runner.invoke(app, [command, str(ROOT / "tests" / "data" / "bad-loop" / name), "-o", str(out)])
    assert result.exit_code == 2, result.output
    assert message in result.stderr and "Traceback" not in result.output
    assert not out.exists()


def test_loop_with_unknowns_and_solve_without_unknowns_exit_2(tmp_path):
    assert runner.invoke(app, ["loop", str(ROOT / "specs" / "pid-paper001.yaml")]).exit_code == 2
    assert runner.invoke(app, ["solve", str(ROOT / "specs" / "pid-paper001-loop.yaml")]).exit_code == 2


def test_loop_plot(tmp_path):
    picture = tmp_path / "loop.png"
    result = runner.invoke(
        app,
        ["loop", str(ROOT / "specs" / "pid-paper001-loop.yaml"), "--plot", str(picture), "-o", str(tmp_path / "l.txt")],
    )
    assert result.exit_code == 0, result.output
    assert picture.read_bytes().startswith(b"\x89PNG")


def test_target_polynomial_reproduces_cdmtool_manual_vector():
    """CDMTOOL's manual vector (a2c): Ap = s^4 + s^2, Bp = 1, Ac = l3 s^3 + l2 s^2 + l1 s + 1,
    Bc = k3 s^3 + k2 s^2 + k1 s + k0, target [2^-9, 2^-5, 2^-2, 1, 2, 2, 1, 0.2]; CDMTOOL prints
    ac = [0.0020161, 0.032258, 0.25605, 1], bc = [1.8085, 1.0645, 1.0323, 0.20645].

    Closed form: the s^4 row reads 1 + l2 = lambda and the s^6 row l2 = lambda/32, so lambda = 32/31;
    then l3 = lambda/512, l1 = lambda/4 - l3, k3 = 2 lambda - l1, k2 = 2 lambda - 1, k1 = lambda,
    k0 = 0.2 lambda.
    """
    lam = 32 / 31
    l3, l2 = lam / 512, lam / 32
    l1 = lam / 4 - l3
    expected = {"l3": l3, "l2": l2, "l1": l1, "k3": 2 * lam - l1, "k2": 2 * lam - 1, "k1": lam, "k0": 0.2 * lam}
    result = runner.invoke(app, ["solve", str(ROOT / "specs" / "target-polynomial-solve.yaml"), "-f", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    (solution,) = data["solutions"]
    assert solution["controller"] == pytest.approx(expected, rel=1e-12)
    assert solution["target_scale"] == pytest.approx(lam, rel=1e-12)
    np.testing.assert_allclose(
        [solution["controller"][k] for k in ("l3", "l2", "l1")], [0.0020161, 0.032258, 0.25605], rtol=5e-5
    )  # CDMTOOL's printed digits
    np.testing.assert_allclose(
        [solution["controller"][k] for k in ("k3", "k2", "k1", "k0")], [1.8085, 1.0645, 1.0323, 0.20645], rtol=5e-5
    )
    target = np.array([2**-9, 2**-5, 2**-2, 1, 2, 2, 1, 0.2])
    np.testing.assert_allclose(solution["coefficients"], lam * target, rtol=1e-12)
    assert data["structure"]["kind"] == "determined" and "lambda" in data["structure"]["unknowns"]


def test_target_polynomial_with_a0_fixes_lambda(tmp_path):
    """a0 = 0.2 * 32/31 is the lambda the structure forces (previous test): it solves. a0 = 0.2 asks for
    lambda = 1, but the s^4 and s^6 rows give a4 - a6 = 1 whatever the unknowns, and 1 - 2^-5 != 1."""
    spec = tmp_path / "t.yaml"
    base = (ROOT / "specs" / "target-polynomial-solve.yaml").read_text()
    spec.write_text(base + f"a0: {0.2 * 32 / 31!r}\n")
    result = runner.invoke(app, ["solve", str(spec), "-f", "json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["solutions"][0]["target_scale"] == pytest.approx(32 / 31, rel=1e-12)
    spec.write_text(base + "a0: 0.2\n")
    result = runner.invoke(app, ["solve", str(spec)])
    assert result.exit_code == 3
    assert "-a6 + a4 = 1 whatever the unknowns, and the target does not satisfy them" in " ".join(result.stderr.split())


@pytest.mark.parametrize(
    "extra, message",
    [
        ("gamma: [2.5, 2, 2, 2, 2, 2]\n", "give target_polynomial or gamma and tau, not both"),
        ("tau: 5\n", "give target_polynomial or gamma and tau, not both"),
    ],
)
def test_target_polynomial_with_ratios_is_a_bad_spec(tmp_path, extra, message):
    spec = tmp_path / "t.yaml"
    spec.write_text((ROOT / "specs" / "target-polynomial-solve.yaml").read_text() + extra)
    result = runner.invoke(app, ["solve", str(spec)])
    assert result.exit_code == 2 and message in result.stderr, result.output


def test_a0_without_target_polynomial_is_a_bad_spec(tmp_path):
    spec = tmp_path / "t.yaml"
    spec.write_text((ROOT / "specs" / "pid-paper001.yaml").read_text() + "a0: 1\n")
    result = runner.invoke(app, ["solve", str(spec)])
    assert result.exit_code == 2 and "give target_polynomial too" in result.stderr, result.output


def _exact_ratios(ac, ap, bc):
    """gamma_i and tau of Ac Ap + Bc (Bp = 1) in rational arithmetic: free of the rounding under test."""
    from fractions import Fraction

    ac, ap, bc = ([Fraction(float(v)) for v in p][::-1] for p in (ac, ap, bc))
    p = [Fraction(0)] * (len(ac) + len(ap) - 1)
    for i, x in enumerate(ac):
        for j, y in enumerate(ap):
            p[i + j] += x * y
    for i, x in enumerate(bc):
        p[i] += x
    return [float(p[i] ** 2 / (p[i - 1] * p[i + 1])) for i in range(1, len(p) - 1)], float(p[1] / p[0])


@pytest.mark.parametrize("unit", [1.0, 1e-3, 1e3])
def test_sixth_order_solutions_carry_the_ratios_exactly_in_any_time_unit(unit):
    """specs/sixth-order-solve.yaml: three real solutions. Each, rebuilt in rational arithmetic, has the
    nominal ratios to 1e-10 (an unscaled solve left gamma_1 = 2.4999988 on the tau = 41.16 one). In the
    time unit T (s = T s', Ap(T s'), Ac(T s')/T^2 monic) every tau scales by T; the tau values listed are
    the rebuilt ones at T = 1, kept to catch a lost or moved root."""
    ap = np.array([0.25, 1, 2, 1.5, 0]) * unit ** np.arange(4, -1, -1.0)
    result = solve(ap, [1.0], [1, "l1", "l0"], ["k2", "k1", "k0"], [2.5, 2, 2, 2, 2])
    assert len(result.solutions) == 3 and not result.rejected
    taus = []
    for s in result.solutions:
        k = s.controller
        ratios, tau = _exact_ratios([1, k["l1"], k["l0"]], ap, [k["k2"], k["k1"], k["k0"]])
        np.testing.assert_allclose(ratios, [2.5, 2, 2, 2, 2], rtol=1e-10)
        assert tau == pytest.approx(s.tau, rel=1e-10)
        taus.append(tau / unit)
    np.testing.assert_allclose(taus, [3.932262687501572, 8.23720945210486, 41.16386119373399], rtol=1e-9)


@pytest.mark.parametrize(
    "bp, gamma, tau",
    [
        ([5e-324], [2.5, 2], None),  # k0 = a0/b0 = 0.1/5e-324 = 2e322 > 1.8e308, the largest double
        ([1.0], [1e300, 2], None),  # u_3 = tau^3/(gamma1^2 gamma2) underflows while u_1 = tau does not
        ([1.0], [2.5, 2], 1e300),  # tau^3 overflows
    ],
)
def test_numbers_that_leave_floating_point_exit_3(tmp_path, bp, gamma, tau):
    """1/(s^3 + s^2) with Ac = 1 (see the fixed-coefficient test: tau = 5, a0 = 0.1): each request needs a
    number beyond the doubles. The CLI exits 3 with a message, never 0 with a number or 4."""
    spec = tmp_path / "fp.yaml"
    spec.write_text(
        f"plant:\n  num: {bp}\n  den: [1, 1, 0, 0]\ncontroller:\n  Ac: [1]\n  Bc: [k1, k0]\n"
        f"gamma: {gamma}\n" + ("" if tau is None else f"tau: {tau}\n")
    )
    result = runner.invoke(app, ["solve", str(spec)])
    assert result.exit_code == 3, result.output
    assert "floating point" in result.stderr and "Traceback" not in result.output


def test_gains_near_the_ends_of_floating_point_still_solve():
    """Bp = 1e300 or 1e-300 on 1/(s^3 + s^2)-like P = s^3 + s^2 + b0 (k1 s + k0): tau = 5, a0 = 0.1, so
    k0 = 0.1/b0 and k1 = 0.5/b0, both representable."""
    for b0 in (1e300, 1e-300):
        (s,) = solve([1, 1, 0], [b0], [1, 0], ["k1", "k0"], [2.5, 2]).solutions
        assert s.tau == pytest.approx(5, rel=1e-12)
        assert s.controller == pytest.approx({"k1": 0.5 / b0, "k0": 0.1 / b0}, rel=1e-12)


def test_solve_exits_1_when_every_solution_is_unstable(tmp_path):
    """1/(s(s+1)) with Ac = s + l0, Bc = k1 s + k0 gives the cubic P = s^3 + (1 + l0) s^2 + (l0 + k1) s + k0,
    Hurwitz iff a2 a1 > a3 a0, i.e. gamma1 gamma2 > 1 (Routh, closed form). gamma = [0.9, 0.9] has
    gamma1 gamma2 = 0.81: the one solution is unstable, so the report is written and the exit is 1;
    gamma = [2.5, 2] is stable and exits 0."""
    spec = tmp_path / "unstable.yaml"
    body = "plant:\n  num: [1]\n  den: [1, 1, 0]\ncontroller:\n  Ac: [1, l0]\n  Bc: [k1, k0]\ntau: 2\n"
    spec.write_text(body + "gamma: [0.9, 0.9]\n")
    result = runner.invoke(app, ["solve", str(spec), "-f", "json"])
    assert result.exit_code == 1, result.output
    (solution,) = json.loads(result.stdout)["solutions"]
    a3, a2, a1, a0 = solution["coefficients"]
    assert a2 * a1 < a3 * a0 and solution["stable"] is False
    assert "every solution is unstable" in result.stderr
    spec.write_text(body + "gamma: [2.5, 2]\n")
    stable = runner.invoke(app, ["solve", str(spec), "-f", "json"])
    assert stable.exit_code == 0, stable.output
    assert json.loads(stable.stdout)["solutions"][0]["stable"] is True


def test_a_gamma_list_of_the_wrong_length_is_a_spec_error(tmp_path):
    """s (s + 1) with Ac = 1, Bc = k1 s + k0: P = s^2 + (1 + k1) s + k0 has degree 2 and one ratio,
    so gamma [2.5, 2, 2] is a mistake in the spec (exit 2, naming gamma), not an infeasible design."""
    spec = tmp_path / "long-gamma.yaml"
    spec.write_text("plant: {num: [1], den: [1, 1, 0]}\ncontroller: {Ac: [1], Bc: [k1, k0]}\ngamma: [2.5, 2, 2]\n")
    result = runner.invoke(app, ["solve", str(spec)])
    assert result.exit_code == 2
    assert "gamma: the closed loop has degree 2, so it has 1 ratio; gamma lists 3" in result.stderr


def test_an_undamped_loop_is_reported_unstable_not_refused(tmp_path):
    """1/(s^2 + 1) with Ac = 1, Bc = 1: P = s^2 + 2 (closed form), roots +-j sqrt 2 on the axis.
    Its a1 = 0 leaves gamma_1 = a1^2/(a2 a0) = 0 and tau = a1/a0 = 0; the loop is computed and
    not Hurwitz, so cdm loop reports it and exits 1 (it used to refuse with exit 3)."""
    spec = tmp_path / "undamped.yaml"
    spec.write_text("plant: {num: [1], den: [1, 0, 1]}\ncontroller: {Ac: [1], Bc: [1]}\n")
    result = runner.invoke(app, ["loop", str(spec), "-f", "json"])
    data = json.loads(result.stdout)
    assert result.exit_code == 1 and "unstable" in result.stderr
    assert data["coefficients"] == [1.0, 0.0, 2.0] and data["gamma"] == [0.0] and data["tau"] == 0.0
    assert data["stable"] is False and not any(v["holds"] for v in data["lipatov_sokolov"].values())
    roots = sorted(complex(r["re"], r["im"]).imag for r in data["roots"])
    assert roots == pytest.approx([-np.sqrt(2.0), np.sqrt(2.0)], rel=1e-12)
    assert runner.invoke(app, ["loop", str(spec)]).exit_code == 1  # the table renders too
