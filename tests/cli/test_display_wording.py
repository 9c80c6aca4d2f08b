"""What the tables say, in words and symbols: one symbol for one meaning, numbers that do not break."""

import json
import re
from pathlib import Path

from typer.testing import CliRunner

from cdm_cli.cli import app

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
runner = CliRunner()


def test_an_unbounded_gain_margin_is_one_symbol_in_every_table(tmp_path):
    """The README's rule for NaN and inf in tables: '—'. The IP design at q = 0.2 has no phase crossing (gain
    margin null in JSON); its table had said 'inf (no phase crossing)', cdm loop and vary 'inf'."""
    design = runner.invoke(app, ["design", str(SPECS / "ip-q02.yaml")])
    assert (
        json.loads(runner.invoke(app, ["design", str(SPECS / "ip-q02.yaml"), "-f", "json"]).stdout)["robustness"][
            "gain_margin"
        ]
        is None
    )
    row = next(line for line in design.stdout.splitlines() if "gain margin" in line)
    assert "—" in row and "inf" not in design.stdout
    spec = tmp_path / "first-order.yaml"
    spec.write_text(
        json.dumps(
            {"parameters": {"k": 1.0}, "plant": {"num": ["k"], "den": [1, 1]}, "controller": {"Ac": [1], "Bc": [1]}}
        )
    )
    loop = runner.invoke(app, ["loop", str(spec)])
    assert loop.exit_code == 0 and "inf" not in loop.stdout
    assert re.search(r"gain margin\s*│\s*—", loop.stdout)
    vary = runner.invoke(app, ["vary", str(spec), "--param", "k", "-n", "3"])
    assert vary.exit_code == 0 and "inf" not in vary.stdout.split("exact stability")[0]


def test_change_pct_is_the_typed_percentage():
    """--from=-35% --to 65% over 3 points is -35, 15, 65 %; --from=-20% --to 10% over 4 points is -20, -10, 0, 10 %.
    Computed as 100 times the fraction they had been 15.000000000000002 and 2.7755575615628914e-15."""
    for options, expected in (
        (["--from=-35%", "--to", "65%", "-n", "3"], [-35.0, 15.0, 65.0]),
        (["--from=-20%", "--to", "10%", "-n", "4"], [-20.0, -10.0, 0.0, 10.0]),
    ):
        result = runner.invoke(
            app, ["vary", str(SPECS / "benchmark-drive.yaml"), "--param", "Jm", *options, "-f", "json"]
        )
        assert [row["Jm_change_pct"] for row in json.loads(result.stdout)["rows"]] == expected
        result = runner.invoke(
            app, ["vary", str(SPECS / "acc-benchmark-loop.yaml"), "--param", "k", *options, "-f", "json"]
        )
        assert [row["change_pct"] for row in json.loads(result.stdout)["rows"]] == expected


def test_a_change_short_of_minus_100_pct_keeps_its_digits():
    """-99.9999999999 % leaves Jm = 4.016e-15: the row's change is the change as typed, not rounded to -100 %."""
    result = runner.invoke(
        app,
        [
            "vary",
            str(SPECS / "benchmark-drive.yaml"),
            "--param",
            "Jm",
            "-n",
            "2",
            "--from=-99.9999999999%",
            "--to",
            "10%",
            "-f",
            "json",
        ],
    )
    assert result.exit_code == 1
    assert json.loads(result.stdout)["rows"][0]["Jm_change_pct"] == -99.9999999999


def test_completion_for_the_shell_named():
    """--show-completion fish and zsh give fish's and zsh's scripts (typer's flags had ignored the name and printed
    bash's); a name that is no shell is refused (exit 2)."""
    fish = runner.invoke(app, ["--show-completion", "fish"])
    zsh = runner.invoke(app, ["--show-completion", "zsh"])
    bash = runner.invoke(app, ["--show-completion", "bash"])
    assert fish.exit_code == zsh.exit_code == bash.exit_code == 0
    assert fish.stdout.startswith("complete --command") and zsh.stdout.startswith("#compdef")
    assert bash.stdout.lstrip().startswith("_") and "COMPREPLY" in bash.stdout and "COMPREPLY" not in fish.stdout
    refused = runner.invoke(app, ["--install-completion", "tcsh"])
    assert refused.exit_code == 2 and "takes the name of a shell" in refused.stderr


def test_simulate_names_a_small_share_as_it_is():
    """The warning of a load step before the reference step has settled: a tail of 0.28 % of the load-step peak,
    above the 0.1 % threshold, had been printed as '0 %'."""
    from types import SimpleNamespace

    from cdm_cli.api.simulation import UNSETTLED_SHARE, SimulationReport

    run = SimpleNamespace(
        metrics=SimpleNamespace(unsettled_at_load=0.0028, disturbance={"load": SimpleNamespace(peak_deviation=1.0)}),
        scenario=SimpleNamespace(load_at_s=0.5),
    )
    (warning,) = SimulationReport.warnings.fget(SimpleNamespace(run=run, unchecked=()))
    assert 0.0028 > UNSETTLED_SHARE and "is 0.28 % of the load-step peak" in warning


def test_gamma1_search_names_the_order_asked_for():
    """--others 1e300 at order 4: a_(i+1) = a_i^2/(gamma_i a_(i-1)) gives a_4 = 1e-600 / gamma_1^3, which is 0 in
    doubles; the refusal (exit 3) says so for order 4, where it had spoken of 'this order-3 system'."""
    result = runner.invoke(app, ["gamma1-search", "--others", "1e300", "--from", "4", "--to", "4"])
    assert result.exit_code == 3
    assert "at order 4 with the other ratios 1e+300" in result.stderr and "order-3" not in result.stderr
    assert "leave floating point" in result.stderr


def _target_spec(tmp_path, target):
    """specs/target-polynomial-solve.yaml with another target: plant 1/(s^2 (s^2 + 1)), Ac = [l3, l2, l1, 1]."""
    text = (SPECS / "target-polynomial-solve.yaml").read_text()
    spec = tmp_path / "target.yaml"
    spec.write_text(re.sub(r"^target_polynomial:.*$", f"target_polynomial: {target}", text, flags=re.M))
    return spec


def test_target_polynomial_refusal_names_the_forced_relation(tmp_path):
    """P = (l3 s^3 + l2 s^2 + l1 s + 1)(s^4 + s^2) + Bc, Bc of degree 3: a6 = l2 and a4 = l2 + 1, so a4 - a6 = 1
    whatever the unknowns. All ones have a4 - a6 = 0 for every lambda: no exact solution, for that reason, not
    'rank deficient'."""
    result = runner.invoke(app, ["solve", str(_target_spec(tmp_path, "[1, 1, 1, 1, 1, 1, 1, 1]"))])
    assert result.exit_code == 3
    assert "no exact solution: -a6 + a4 = 1 whatever the unknowns" in result.stderr
    assert "rank deficient" not in result.stderr


def test_a_badly_scaled_target_with_a_unique_solution_is_solved(tmp_path):
    """[1e-100, 1e-70, 1e-40, 1e-10, 1e10, 1e40, 1e70, 1e100]: 8 equations, 8 unknowns, and Gaussian elimination in
    rationals finds one solution, which floats had called rank deficient. Its closed loop is lambda times the target
    (checked here on the JSON to 1e-12), and is not Hurwitz (gamma_3 = a3^2/(a2 a4) = 1e-10 < 1): exit 1."""
    target = [1e-100, 1e-70, 1e-40, 1e-10, 1e10, 1e40, 1e70, 1e100]
    result = runner.invoke(app, ["solve", str(_target_spec(tmp_path, target)), "-f", "json"])
    assert result.exit_code == 1, result.stderr
    (solution,) = json.loads(result.stdout)["solutions"]
    scale = solution["coefficients"][-1] / target[-1]
    for got, wanted in zip(solution["coefficients"], target):
        assert abs(got / (scale * wanted) - 1) < 1e-12
    assert solution["stable"] is False and "rank deficient" not in result.stderr
