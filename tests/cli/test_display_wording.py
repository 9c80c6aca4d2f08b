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


def test_vary_summary_changes_are_the_typed_percentages():
    """The summary's worst cases name their drive by changes_pct: Jl over -20 %..+20 % in 5 points is
    -20, -10, 0, 10, 20; computed as 100 times the fraction, +10 % had been 10.000000000000004."""
    args = ["vary", str(SPECS / "measured-drive.yaml"), "--param", "Jl=-20%:+20%", "--param", "delay_s=0:+100%"]
    data = json.loads(runner.invoke(app, [*args, "-f", "json"]).stdout)
    changes = {c for w in data["summary"]["worst"] for c in w["changes_pct"].values()}
    assert changes <= {-20.0, -10.0, 0.0, 10.0, 20.0, 25.0, 50.0, 75.0, 100.0}, changes
    assert 10.0 in changes  # the row of Jl +10 % gives the largest Mt as built


def test_vary_labels_a_change_short_of_minus_100_pct_as_typed_in_table_and_stderr():
    """-99.9999999999 % is a drive (Jm = 4.016e-15); its column and its failure line had read -100 %."""
    args = ["vary", str(SPECS / "benchmark-drive.yaml"), "--param", "Jm", "-n", "2", "--from=-99.9999999999%"]
    result = runner.invoke(app, [*args, "--to", "10%"], env={"COLUMNS": "200"})
    assert result.exit_code == 1
    assert "Jm -99.9999999999 %: ideal unstable" in result.stderr and "-100" not in result.stderr
    assert "-99.9999999999" in result.stdout and "-100 " not in result.stdout


def test_a_share_of_drives_reads_100_or_0_pct_only_when_it_is():
    """99,999 of 100,000 is 99.999 % (4 digits had given 100 %), 1 of 1,000,000 is 0.0001 %, 1 of 3 is 33.33 %."""
    from cdm_cli.report.encode import share_percent

    assert share_percent(99_999, 100_000) == "99.999 %"
    assert share_percent(999_999, 1_000_000) == "99.9999 %"
    assert share_percent(1, 1_000_000) == "0.0001 %"
    assert share_percent(1, 3) == "33.33 %"
    assert (share_percent(5, 5), share_percent(0, 5)) == ("100 %", "0 %")


def _words_split(renderables, width: int) -> list[str]:
    """The pieces of words in the rendered tables that are not whole words of their cells."""
    import io

    from rich.console import Console

    from cdm_cli.report.encode import plain_text
    from cdm_cli.report.tables import fit_to_width

    words = set()
    for table in renderables:
        for column in table.columns:
            for text in [plain_text(column.header)] + [plain_text(c) for c in column.cells]:
                words.update(text.split())
    console = Console(width=width, file=io.StringIO(), color_system=None, record=True)
    for item in fit_to_width(renderables, width):
        console.print(item)
    text = console.export_text()
    assert max(len(line) for line in text.splitlines()) <= width
    body = [line for line in text.splitlines() if line.startswith("│")]
    assert body
    return [w for line in body for cell in line.split("│") for w in cell.split() if w not in words]


def test_reproduce_table_at_80_columns_splits_no_word():
    """`cdm reproduce paper000` at 80 columns printed 'non-overshoot' / 'ing' and 'max|S_gamma_i' / '|':
    rich narrows the widest columns alike and then folds the words that no longer fit. The quantities
    below are the first ones of paper000's table."""
    from types import SimpleNamespace

    from cdm_cli.cli.reproduce import _summary_table

    quantities = [
        (
            "Fig. 1, section 2.1",
            "lower-index ratios dominate: max|S_gamma_i| falls as i grows (5th order, gamma_i = 2)",
            True,
            [4.10165, 3.26862, 2.30274, 1.0],
        ),
        ("Fig. 2, section 2.1", 'smallest non-overshooting gamma_1, order 4 ("close to 2.5")', 2.5, 2.5892),
        ("eq. (8)", "rise time of the 5th-order nominal system at tau = 1 (10-90 %)", 1.0962, 1.11596),
        ("section 4", "inertia ratio q = (w_r*/w_a*)^2 of the normalized model and its sqrt(q)", 0.8, 0.8),
    ]
    entries = [
        SimpleNamespace(source=s, quantity=q, printed=p, computed=c, agrees=k != 2, known_discrepancy=k == 2)
        for k, (s, q, p, c) in enumerate(quantities)
    ]
    assert _words_split(_summary_table("paper000", entries), 80) == []


def test_vary_tables_at_80_columns_cut_no_number():
    """`cdm vary` at 80 columns had split numbers across lines (0.00050 / 4): a Monte-Carlo over two fields,
    the ideal and the as-built columns, the failures in words, and the summary."""
    from cdm_cli import api
    from cdm_cli.report.drive import vary_tables

    setup = api.vary_plan(
        SPECS / "drive-as-built.yaml", params={"Jl": ("normal", 0.1), "delay_s": (0.0, 3.0)}, samples=12
    )
    run = api.VaryRun(setup, None, keep_points=False)
    rows = [row for block in run.row_blocks() for row in block]
    assert not all(r["met"] for r in rows)  # some failure lines to wrap
    tables = [t for t in vary_tables(run.meta(), rows, run.summary_dict(), len(rows)) if hasattr(t, "columns")]
    assert _words_split(tables, 80) == []
