"""cdm vary: the fixed controller on varied plants, checked against an unscaled physical loop."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app
from cdm_cli.core.drive.assessment import assess_design
from cdm_cli.core.drive.twomass import TwoMassPlant, design_mipd
from cdm_cli.core.drive.vary import varied_plant, vary_plant
from cdm_cli.core.poly.ratios import is_hurwitz
from cdm_cli.core.response import step_metrics

runner = CliRunner()


def test_zero_change_is_the_design_itself():
    design = design_mipd(TwoMassPlant(4.016e-3, 2.4e-3, 39.2))
    nominal = assess_design(design)
    (row,) = vary_plant(design, "Ks", [0.0])
    assert row.phase_margin_deg == pytest.approx(nominal.margins.phase_margin_deg, abs=1e-9)
    assert row.ms == pytest.approx(nominal.margins.ms, rel=1e-9)
    assert row.load.rise_time_s == pytest.approx(nominal.load.rise_time_s, rel=1e-9)
    assert row.drive.overshoot_pct == pytest.approx(nominal.drive.overshoot_pct, abs=1e-9)


@pytest.mark.parametrize("parameter", ["Jm", "Jl", "Ks"])
@pytest.mark.parametrize("change", [-0.2, 0.15])
def test_physical_variation_against_the_unscaled_physical_loop(parameter, change):
    """Built directly in s with the physical gains: J_m s (s^2 + w_r^2) s (T_d s + 1) + (s^2 + w_a^2)(K_d s^2 + K_p s + K_i)."""
    design = design_mipd(TwoMassPlant(4.016e-3, 2.4e-3, 39.2))
    (row,) = vary_plant(design, parameter, [change])
    plant, g = varied_plant(design.plant, parameter, 1 + change), design.physical_gains
    wa, wr = plant.omega_a, plant.omega_r
    closed = np.polyadd(
        np.polymul(plant.Jm * np.array([1, 0, wr**2, 0, 0]), [g.Td, 1]), np.polymul([1, 0, wa**2], [g.Kd, g.Kp, g.Ki])
    )
    assert row.stable is is_hurwitz(closed)
    assert row.plant.q == pytest.approx(plant.Jm / (plant.Jm + plant.Jl), rel=1e-15)
    load = step_metrics([g.Ki * wa**2], closed)
    assert row.load.rise_time_s == pytest.approx(load.rise_time_s, rel=1e-7)
    assert row.load.overshoot_pct == pytest.approx(load.overshoot_pct, rel=1e-6, abs=1e-7)


def test_fig_13_q_variation_at_q_08():
    """Fig. 13 (c), (d): the q = 0.8 design degrades under +-10 % of q; -10 % loses stability,
    which the exact test of the normalized loop confirms."""
    design = design_mipd(TwoMassPlant.from_q(0.8))
    minus, plus = vary_plant(design, "q", [-0.1, 0.1])
    g = design.gains
    closed = np.polyadd(np.polymul([0.72, 0, 1, 0], [g.Td, 1, 0]), np.polymul([1, 0, 1], [g.Kd, g.Kp, g.Ki]))
    assert minus.stable is False and is_hurwitz(closed) is False
    assert plus.stable and plus.load.overshoot_pct > 1.0


def test_vary_json_rows(root):
    result = runner.invoke(
        app,
        [
            "vary",
            str(root / "specs" / "paper-q025.yaml"),
            "--param",
            "q",
            "--from=-10%",
            "--to=+10%",
            "--points",
            "3",
            "-f",
            "json",
        ],
    )
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)["rows"]
    assert [r["q_change_pct"] for r in rows] == pytest.approx([-10, 0, 10])
    assert all(r["ideal_stable"] and r["ideal_load_overshoot_pct"] is not None for r in rows)


def test_unstable_variation_has_null_margins_and_exits_1(root):
    """Fig. 13 (c): q -10 % of the q = 0.8 design is unstable (the exact Hurwitz test above);
    its row carries no margins and the command exits 1, naming it."""
    result = runner.invoke(
        app,
        [
            "vary",
            str(root / "specs" / "paper-q08.yaml"),
            "--param",
            "q",
            "--from=-10%",
            "--to=+10%",
            "--points",
            "3",
            "-f",
            "json",
        ],
    )
    assert result.exit_code == 1
    rows = json.loads(result.stdout)["rows"]
    minus = rows[0]
    # the normalized spec has no losses, lag or delay: the drive as built is the ideal plant
    assert minus["ideal_stable"] is minus["as_built_stable"] is False and minus["met"] is False
    assert minus["failed"] == "ideal unstable; as built unstable"
    assert all(
        minus[f"{loop}_{k}"] is None
        for loop in ("ideal", "as_built")
        for k in ("phase_margin_deg", "gain_margin", "ms", "mt", "load_overshoot_pct")
    )
    assert rows[1]["ideal_phase_margin_deg"] == pytest.approx(7.5379, abs=1e-3)
    assert (
        "3 of 3 varied drives fail (unstable: 1 ideal, 1 as built): q -10 %: ideal unstable; as built unstable"
        in result.stderr
    )  # the others miss the spec's phase margin of 30 deg


def test_failed_requirement_of_a_variation_exits_1(root, tmp_path):
    """Every variation stable, but the spec asks for Ms <= 4: the nominal drive has Ms = 4.079
    (cdm design) and Ks -20 % lowers it below 4, so exactly the other rows fail."""
    spec = tmp_path / "ms.yaml"
    spec.write_text("plant:\n  Jm: 4.016e-3\n  Jl: 2.4e-3\n  Ks: 39.2\nrequirements:\n  ms_max: 4\n")
    result = runner.invoke(app, ["vary", str(spec), "--param", "Ks", "--points", "3", "-f", "json"])
    assert result.exit_code == 1
    rows = json.loads(result.stdout)["rows"]
    nominal = assess_design(design_mipd(TwoMassPlant(4.016e-3, 2.4e-3, 39.2))).margins.ms
    assert rows[1]["ideal_ms"] == pytest.approx(nominal, rel=1e-9) and nominal > 4
    assert [r["met"] for r in rows] == [r["ideal_ms"] <= 4 for r in rows] == [True, False, False]
    assert [r["failed"] for r in rows] == ["", "ideal ms_max; as built ms_max", "ideal ms_max; as built ms_max"]
    spec.write_text("plant:\n  Jm: 4.016e-3\n  Jl: 2.4e-3\n  Ks: 39.2\nrequirements:\n  ms_max: 5\n")
    assert runner.invoke(app, ["vary", str(spec), "--param", "Ks", "--points", "3"]).exit_code == 0


@pytest.mark.parametrize("text", ["0.8,1.2", "-0.2,0.2", "-20,+20%", "-20%,20"])
def test_bare_numbers_in_range_are_refused_with_the_right_form(text, root):
    low, high = text.split(",")
    result = runner.invoke(
        app, ["vary", str(root / "specs" / "paper-q025.yaml"), "--param", "q", f"--from={low}", f"--to={high}"]
    )
    assert result.exit_code == 2
    side = "--from" if not text.split(",")[0].endswith("%") else "--to"
    assert result.stderr == (
        f"cdm: error: {side} {text.split(',')[side == '--to']!r}: bare numbers are ambiguous "
        "(factors? fractions?); give relative changes in percent, e.g. --from -20% --to +20%\n"
        "Try 'cdm vary -h' for help.\n"
    )


@pytest.mark.parametrize(
    "args, message",
    [
        (["--param", "Jm"], "given by q"),
        (["--param", "q", "--from=+20%", "--to=-20%"], "-100% < --from <= --to, got +20% and -20%"),
        (["--param", "q", "--from", "+20%", "--to", "-20%"], "-100% < --from <= --to, got +20% and -20%"),
        (["--param", "q", "--from=-10%", "--to=+400%"], "outside (0, 1)"),
    ],
)
def test_vary_bad_options(args, message, root):
    result = runner.invoke(app, ["vary", str(root / "specs" / "paper-q025.yaml"), *args])
    assert result.exit_code == 2 and message in result.output


def test_vary_plot(root, tmp_path):
    picture = tmp_path / "vary.svg"
    result = runner.invoke(
        app,
        [
            "vary",
            str(root / "specs" / "paper-q08.yaml"),
            "--param",
            "q",
            "--from=-10%",
            "--to=+10%",
            "--points",
            "3",
            "--plot",
            str(picture),
            "-o",
            str(tmp_path / "v.txt"),
        ],
    )
    assert result.exit_code == 1, result.output  # q -10 % is unstable
    text = picture.read_text()
    assert text.startswith("<?xml") and "unstable, not drawn: 1 ideal plant (9), 1 drive as built" in text
    assert "phase margin against Ms" in text
