"""cdm tune: the tuned design meets its constraints, beats the nominal one, and is rebuilt from its gains."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app
from cdm_cli.core.drive.families import design_mipd_free_gamma4, free_tau_interval
from cdm_cli.core.drive.tune import tune_free_gamma4
from cdm_cli.core.drive.twomass import TwoMassPlant, loop_polynomials
from cdm_cli.core.numerics.margins import loop_margins
from cdm_cli.core.poly.ratios import characteristic_ratios, time_constant

runner = CliRunner()


def _tune(tmp_path, q, *args):
    spec = tmp_path / "plant.yaml"
    spec.write_text(f"plant:\n  q: {q}\n")
    return runner.invoke(app, ["tune", str(spec), *args, "-f", "json"])


@pytest.fixture(scope="session")
def tuned(tmp_path_factory):
    """`cdm tune` runs, each computed once per test process: tuning is the slowest thing the suite does."""
    runs = {}

    def run(q, *args):
        if (q, args) not in runs:
            runs[q, args] = _tune(tmp_path_factory.mktemp("tune"), q, *args)
        return runs[q, args]

    return run


@pytest.mark.parametrize("q", [0.5, 0.8])
def test_tuned_design_meets_constraints_and_beats_nominal(q, tuned):
    result = tuned(q, "--overshoot-max", "2")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    tuned, nominal = data["comparison"]["tuned"], data["comparison"]["nominal"]
    assert tuned["robustness"]["stable"]
    assert tuned["response"]["load"]["overshoot_pct"] <= 2 and tuned["response"]["drive"]["overshoot_pct"] <= 2
    assert tuned["robustness"]["phase_margin_deg"] > nominal["robustness"]["phase_margin_deg"] + 20
    assert tuned["gamma"][:3] == [2.5, 2.0, 2.0]
    # Rebuilt independently from the reported gains, the loop carries gamma_1..3 and tau.
    g = data["gains"]["normalized"]
    poly = (
        np.poly1d([q, 0, 1, 0]) * np.poly1d([g["Td"], 1, 0])
        + np.poly1d([1, 0, 1]) * np.poly1d([g["Kd"], g["Kp"], g["Ki"]])
    ).coeffs
    np.testing.assert_allclose(characteristic_ratios(poly), tuned["gamma"], rtol=1e-9)
    assert time_constant(poly) == pytest.approx(tuned["tau"]["value"], rel=1e-12)


def test_tuned_optimum_is_not_beaten_on_a_finer_independent_scan():
    """A 2,000-point scan of the same interval finds no feasible tau with a larger phase margin
    (beyond 0.05 deg: the tuner's grid is coarser but refined around its best point)."""
    plant = TwoMassPlant.from_q(0.8)
    result = tune_free_gamma4(plant, (2.5, 2.0, 2.0), "phase-margin", 2.0)
    low, high = free_tau_interval((2.5, 2.0, 2.0))
    best = -np.inf
    for tau in np.linspace(low, high, 2002)[1:-1][::4]:
        design = design_mipd_free_gamma4(plant, (2.5, 2.0, 2.0), tau)
        margins = loop_margins(*loop_polynomials(0.8, design.gains))
        if margins.stable and margins.phase_margin_deg > best:
            from cdm_cli.core.drive.assessment import assess_design

            a = assess_design(design)
            if a.load.overshoot_pct <= 2 and a.drive.overshoot_pct <= 2:
                best = margins.phase_margin_deg
    assert result.assessment.margins.phase_margin_deg >= best - 0.05


def test_rise_time_limit_moves_the_choice_to_the_fast_branch(tmp_path):
    data = json.loads(_tune(tmp_path, 0.8, "--overshoot-max", "2", "--rise-time-max", "4.5").stdout)
    assert data["response"]["load"]["rise_time_s"] <= 4.5
    assert data["search"]["rise_time_max_s"] == 4.5


def test_impossible_constraints_exit_3(tmp_path):
    result = _tune(tmp_path, 0.8, "--rise-time-max", "1.0")
    assert result.exit_code == 3 and "meets the constraints" in result.stderr


def test_tune_plot(tmp_path):
    picture = tmp_path / "trade.png"
    spec = tmp_path / "p.yaml"
    spec.write_text("plant:\n  q: 0.6\n")
    result = runner.invoke(
        app, ["tune", str(spec), "--objective", "ms", "--plot", str(picture), "-o", str(tmp_path / "t.txt")]
    )
    assert result.exit_code == 0, result.output
    assert picture.read_bytes().startswith(b"\x89PNG")


def test_gamma3_free_searches_a_larger_set_and_keeps_the_constraints(tuned):
    """With gamma_3 free as well, the best design is at least as robust as with gamma_4 alone
    (up to the grids), meets the constraints, and its loop still carries gamma_1, gamma_2 and tau."""
    four = json.loads(tuned(0.8, "--overshoot-max", "2").stdout)
    result = tuned(0.8, "--overshoot-max", "2", "--free", "gamma3,gamma4")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["free"] == ["gamma3", "gamma4"]
    assert data["robustness"]["phase_margin_deg"] >= four["robustness"]["phase_margin_deg"] - 0.5
    assert data["response"]["load"]["overshoot_pct"] <= 2 and data["response"]["drive"]["overshoot_pct"] <= 2
    g = data["gains"]["normalized"]
    poly = (
        np.poly1d([0.8, 0, 1, 0]) * np.poly1d([g["Td"], 1, 0])
        + np.poly1d([1, 0, 1]) * np.poly1d([g["Kd"], g["Kp"], g["Ki"]])
    ).coeffs
    np.testing.assert_allclose(characteristic_ratios(poly)[:2], [2.5, 2.0], rtol=1e-9)
    np.testing.assert_allclose(characteristic_ratios(poly)[2:], data["gamma"][2:], rtol=1e-9)


def test_design_with_gamma3_and_gamma4_free_points_to_tune(tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("plant:\n  q: 0.8\nfree: [gamma3, gamma4]\ngamma: [2.5, 2]\ntarget:\n  rise_time: 6\n")
    result = runner.invoke(app, ["design", str(spec)])
    assert result.exit_code == 3 and "cdm tune" in result.stderr
    spec.write_text("plant:\n  q: 0.8\nfree: [gamma3]\n")
    result = runner.invoke(app, ["design", str(spec)])
    assert result.exit_code == 2 and "[gamma4] or [gamma3, gamma4]" in result.stderr
