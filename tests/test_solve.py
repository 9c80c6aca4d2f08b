"""cdm solve and cdm loop against paper 001's PID example, the two-mass closed forms, and known loops."""

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from cdm_cli.cli import app
from cdm_cli.core.diophantine import solve
from cdm_cli.core.loop import analyze_loop
from cdm_cli.core.ratios import characteristic_ratios, time_constant
from cdm_cli.core.twomass import TwoMassPlant, design_mipd
from cdm_cli.errors import InfeasibleDesign

runner = CliRunner()
ROOT = Path(__file__).parent.parent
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


@pytest.mark.parametrize("q", [0.3, 0.6, 0.9])
def test_two_mass_as_a_general_plant_reproduces_tau1_and_tau2(q):
    """The consistency condition is (32): tau2 gives the gains of cdm design, tau1 has a0 < 0 and is dropped."""
    result = solve([q, 0, 1, 0], [1, 0, 1], ["Td", 1, 0], ["Kd", "Kp", "Ki"], [2.5, 2, 2, 2])
    design = design_mipd(TwoMassPlant.from_q(q))
    taus = [s.tau for s in result.solutions]
    assert any(t == pytest.approx(design.tau.tau2, rel=1e-9) for t in taus)
    chosen = next(s for s in result.solutions if s.tau == pytest.approx(design.tau.tau2, rel=1e-9))
    for name in ("Kp", "Ki", "Kd", "Td"):
        assert chosen.controller[name] == pytest.approx(float(getattr(design.gains, name)), rel=1e-9)
    tau1_found = any(t == pytest.approx(design.tau.tau1, rel=1e-9) for t in taus)
    tau1_rejected = any(f"{design.tau.tau1:.6g}"[:5] in r for r in result.rejected)
    assert tau1_found or tau1_rejected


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
    from cdm_cli.core.families import gamma4_for_tau

    result = solve([0.6, 0, 1, 0], [1, 0, 1], ["Td", 1, 0], ["Kd", "Kp", "Ki"], [2.5, 2, 2, None], tau=6.5)
    (s,) = result.solutions
    assert s.gamma[3] == pytest.approx(gamma4_for_tau(0.6, 6.5, (2.5, 2, 2)), rel=1e-9)
    assert s.tau == pytest.approx(6.5, rel=1e-12)


def test_full_order_pole_placement_through_the_sylvester_matrix():
    """1/(s(s+1)) with Ac = s + l0 (monic) and Bc = k1 s + k0: the whole cubic target is assigned by
    gamma = [2.5, 2] and tau = 2, and the solution must equal that target polynomial."""
    from cdm_cli.core.ratios import coefficients_from_ratios

    result = solve([1, 1, 0], [1], [1, "l0"], ["k1", "k0"], [2.5, 2.0], tau=2.0)
    assert result.structure.full_order and result.structure.kind == "determined"
    (s,) = result.solutions
    target = coefficients_from_ratios([2.5, 2.0], 2.0, s.coefficients[-1])
    np.testing.assert_allclose(s.coefficients, target, rtol=1e-12)


def test_under_determined_and_inconsistent_requests_exit_3(tmp_path):
    spec = tmp_path / "under.yaml"
    spec.write_text("plant:\n  num: [1]\n  den: [1, 3, 3, 1]\ncontroller:\n  Ac: [1, l1, l0]\n  Bc: [k2, k1, k0]\n"
                    "gamma: [2.5, 2, 2, 2]\n")
    result = runner.invoke(app, ["solve", str(spec)])
    assert result.exit_code == 3 and "under-determined" in result.stderr
    with pytest.raises(InfeasibleDesign, match="consistent"):
        solve([1, 3, 3, 1, 0], [1], ["l2", "l1", 0], ["k2", "k1", "k0"], [2.5, 2, 2, 2, 2])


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


def test_loop_analysis_of_a_zero_coefficient_is_infeasible():
    with pytest.raises(InfeasibleDesign, match="zero coefficient"):
        analyze_loop([1, 0, 1], [1], [1], [0])


BAD_LOOP_SPECS = {
    "solve-no-gamma.yaml": ("solve", "gamma: cdm solve needs the ratios"),
    "improper-plant.yaml": ("solve", "must be proper"),
    "poles-not-conjugate.yaml": ("solve", "conjugate pairs"),
    "both-plant-forms.yaml": ("loop", "not both"),
    "bad-coefficient-name.yaml": ("solve", "expected a number or a name"),
    "bad-ratio.yaml": ("solve", "gamma[1]"),
    "missing-bc.yaml": ("solve", "controller.Bc: required field is missing"),
    "unknown-key.yaml": ("loop", "unknown key 'Ba'"),
    "zero-denominator.yaml": ("loop", "must not be zero"),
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
    result = runner.invoke(app, ["loop", str(ROOT / "specs" / "pid-paper001-loop.yaml"), "--plot", str(picture),
                                 "-o", str(tmp_path / "l.txt")])
    assert result.exit_code == 0, result.output
    assert picture.read_bytes().startswith(b"\x89PNG")
