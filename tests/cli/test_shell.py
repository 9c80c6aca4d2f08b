"""The command line as a shell user meets it: version, help, completion, errors, ranges, formats."""

import ast
import csv
import io
import json
import shlex
import warnings
from pathlib import Path

import pytest
from typer.main import get_command
from typer.testing import CliRunner

from cdm_cli import __version__
from cdm_cli.cli import app

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
runner = CliRunner()
COMMANDS = sorted(get_command(app).commands)


def _run(*args: str, env: dict | None = None):
    return runner.invoke(app, list(args), env=env)


def test_version():
    result = _run("--version")
    assert result.exit_code == 0 and result.stdout == f"cdm {__version__}\n"


@pytest.mark.parametrize("command", [[]] + [[c] for c in COMMANDS], ids=lambda c: " ".join(c) or "cdm")
def test_h_is_help_and_every_help_ends_with_examples(command):
    long, short = _run(*command, "--help"), _run(*command, "-h")
    assert long.exit_code == short.exit_code == 0
    assert short.stdout == long.stdout
    examples = long.stdout.split("\n  Examples:\n\n", 1)
    assert len(examples) == 2, f"cdm {' '.join(command)} --help has no Examples block"
    lines = [line.strip() for line in examples[1].splitlines() if line.strip()]
    # Rendered one command a line, not rewrapped into a paragraph.
    assert lines and all(line.startswith("cdm ") for line in lines)
    if command:
        assert all(line.startswith(f"cdm {command[0]}") or "&&" in line or "|" in line for line in lines)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_option_in_the_examples_exists(command):
    """The examples are checked against the command's options, so that they cannot rot."""
    sub = get_command(app).commands[command]
    known = {name for param in sub.params for name in getattr(param, "opts", [])}
    for line in sub.epilog.split("\b\n", 1)[1].splitlines():
        words = shlex.split(line.split("   #")[0], comments=False)
        words = words[: next((i for i, w in enumerate(words) if w in ("|", "&&", ">>", "<")), len(words))]
        assert words[:2] == ["cdm", command]
        options = [w for w in words if w.startswith("--") or (w.startswith("-") and w[1:2].isalpha())]
        assert set(options) <= known, (line, set(options) - known)


def test_completion_is_offered():
    result = _run("--help")
    assert "--install-completion" in result.stdout and "--show-completion" in result.stdout


@pytest.mark.parametrize(
    "words, expected",
    [
        ("cdm sw", ["sweep-q"]),
        ("cdm sweep-q --fr", ["--from"]),
        ("cdm design -f ", ["table", "json", "csv", "markdown", "html"]),
        ("cdm sweep-q -f ", ["table", "json", "csv", "markdown"]),
    ],
)
def test_completion_completes_commands_options_and_choices(words, expected):
    env = {"_CDM_COMPLETE": "complete_bash", "COMP_WORDS": words, "COMP_CWORD": str(len(words.split(" ")) - 1)}
    result = runner.invoke(app, [], env=env, prog_name="cdm")
    assert result.exit_code == 0 and result.stdout.split() == expected


@pytest.mark.parametrize(
    "args, message",
    [
        (["sweep-q", "--fromat", "json"], "no such option: --fromat (did you mean --format?)"),
        (["analyze", "1", "2", "2", "1", "--fromat", "json"], "no such option: --fromat (did you mean --format?)"),
        (["diagram", "1", "2", "2", "1", "--plt", "x.png"], "no such option: --plt (did you mean --plot?)"),
        (
            ["analyze", "--", "1", "3", "3", "1", "-f", "json"],
            "-f comes after --, where every word is a coefficient: give the options before --",
        ),
        (["sweep-q", "--points", "x"], "--points: expected a whole number, got 'x'"),
        (["sweep-q", "--points", "0"], "--points: 0 is out of range: it must be at least 1"),
        (["target", "--order", "2.5", "--tau", "1"], "--order: expected a whole number, got '2.5'"),
        (["sensitivity", "--tau", "fast"], "--tau: expected a number, got 'fast'"),
        (["vary", str(SPECS / "paper-q08.yaml")], "missing option --param"),
        (["design"], "missing argument SPEC"),
        (["nosuch"], "no such command 'nosuch'"),
        (["target", "--tau"], "option '--tau' requires an argument"),
    ],
)
def test_usage_errors_have_one_style_and_exit_2(args, message):
    result = _run(*args)
    assert result.exit_code == 2
    first, hint = result.stderr.splitlines()
    assert first == f"cdm: error: {message}"
    assert hint.startswith("Try 'cdm") and hint.endswith(" -h' for help.")
    assert result.stdout == ""


def test_no_pydantic_wording_in_any_message(tmp_path):
    cases = [
        ["sweep-q", "--points", "x"],
        ["sweep-q", "-f", "xml"],
        ["target", "--order", "x"],
        ["design", str(ROOT / "tests" / "data" / "bad" / "controller-unknown.yaml")],
        ["design", str(ROOT / "tests" / "data" / "bad" / "wrong-type-gamma-scalar.yaml")],
        ["vary", str(SPECS / "paper-q08.yaml"), "--param", "q", "--points", "-1"],
    ]
    for args in cases:
        result = _run(*args)
        assert result.exit_code == 2, args
        assert result.stderr.startswith("cdm: error: ") and "Input should" not in result.stderr, result.stderr
        assert "Value error" not in result.stderr


def test_the_format_choice_is_named():
    result = _run("sweep-q", "-f", "xml")
    assert (
        result.stderr.splitlines()[0] == "cdm: error: --format: 'xml' is not one of 'table', 'json', 'csv', 'markdown'"
    )


# -- ranges: --from/--to everywhere, the documented spellings as aliases ----------------
@pytest.mark.parametrize(
    "new, old",
    [
        (["responses", "--from", "3", "--to", "5"], ["responses", "--orders", "3-5"]),
    ],
)
def test_old_range_spellings_give_the_same_result(new, old):
    a, b = _run(*new, "-f", "json"), _run(*old, "-f", "json")
    assert a.exit_code == b.exit_code == 0, a.output + b.output
    assert json.loads(a.stdout) == json.loads(b.stdout)


def test_default_ranges():
    assert [r["order"] for r in json.loads(_run("responses", "-f", "json").stdout)] == list(range(2, 11))
    changes = [
        r["q_change_pct"]
        for r in json.loads(
            _run("vary", str(SPECS / "paper-q04.yaml"), "--param", "q", "-n", "3", "-f", "json").stdout
        )["rows"]
    ]
    assert changes == pytest.approx([-20.0, 0.0, 20.0])
    sweep = json.loads(_run("sweep-q", "-n", "2", "-f", "json").stdout)
    assert [r["q"] for r in sweep["rows"]] == [0.25, 0.95]


@pytest.mark.parametrize(
    "args, message",
    [
        (["responses", "--from", "5", "--to", "3"], "--from 5 --to 3: orders must satisfy 2 <= --from <= --to <= 30"),
        (["responses", "--from", "3", "--orders", "4,5"], "give --from/--to or a list in --orders, not both"),
        (
            ["vary", str(SPECS / "paper-q04.yaml"), "--param", "q", "--from", "-10"],
            "--from '-10': bare numbers are ambiguous (factors? fractions?); give relative changes in percent, "
            "e.g. --from -20% --to +20%",
        ),
    ],
)
def test_range_mistakes(args, message):
    result = _run(*args)
    assert result.exit_code == 2 and result.stderr.splitlines()[0] == f"cdm: error: {message}"


# -- -o is data, --plot is the picture --------------------------------------------------
def test_diagram_writes_data_to_o_and_the_picture_to_plot(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = _run("diagram", "0.25", "1", "2", "2", "1", "0.2", "-f", "json")
    assert result.exit_code == 0
    data = json.loads(result.stdout)
    assert data["coefficients"] == [0.25, 1.0, 2.0, 2.0, 1.0, 0.2]
    assert data["gamma"] == pytest.approx([2.5, 2.0, 2.0, 2.0]) and data["tau"] == pytest.approx(5.0)
    assert data["ac_ap"] is None and data["bc_bp"] is None
    assert not (tmp_path / "cd.png").exists()  # no picture unless asked for
    picture = tmp_path / "d.svg"
    assert (
        _run(
            "diagram", "0.25", "1", "2", "2", "1", "0.2", "--plot", str(picture), "-o", "d.json", "-f", "json"
        ).exit_code
        == 0
    )
    assert picture.read_text().startswith("<?xml") and json.loads((tmp_path / "d.json").read_text()) == data


def test_a_picture_given_to_o_is_refused_with_the_right_spelling(tmp_path):
    result = _run("diagram", "0.25", "1", "2", "2", "1", "0.2", "-o", str(tmp_path / "cd.png"))
    assert result.exit_code == 2
    assert result.stderr.splitlines()[0] == (
        f"cdm: error: -o is the data output (table, JSON, CSV or Markdown); draw the picture with --plot {tmp_path / 'cd.png'}"
    )
    assert not (tmp_path / "cd.png").exists()


# -- tables, Markdown, CSV ----------------------------------------------------------------
@pytest.mark.parametrize("width", [40, 60, 80, 120])
@pytest.mark.parametrize(
    "args",
    [
        ["sweep-q", "-n", "30"],
        ["design", str(SPECS / "benchmark-drive.yaml")],
        ["solve", str(SPECS / "pid-paper001.yaml")],
        ["sensitivity"],
        ["gamma1-search", "--orders", "4,5"],
    ],
    ids=lambda a: a[0] if isinstance(a, list) else a,
)
def test_tables_fit_columns_and_never_cut_a_number(args, width):
    result = _run(*args, env={"COLUMNS": str(width)})
    assert result.exit_code in (0, 1), result.output
    lines = result.stdout.splitlines()
    assert lines and max(len(line) for line in lines) <= width
    assert "…" not in result.stdout


def test_a_table_too_wide_names_the_columns_it_drops():
    result = _run("sweep-q", "-n", "30", env={"COLUMNS": "60"})
    text = " ".join(result.stdout.split())
    assert "not shown at 60 columns: " in text and "Ms" in text.split("not shown at 60 columns: ")[1]
    wide = _run("sweep-q", "-n", "30", env={"COLUMNS": "200"})
    assert "not shown" not in wide.stdout and " Ms " in wide.stdout


def test_a_table_written_to_a_file_fits_columns_too(tmp_path):
    out = tmp_path / "t.txt"
    assert _run("design", str(SPECS / "benchmark-drive.yaml"), "-o", str(out), env={"COLUMNS": "70"}).exit_code == 0
    assert max(len(line) for line in out.read_text().splitlines()) <= 70


def test_markdown_for_ci_summaries():
    result = _run("gamma1-search", "--orders", "4,5", "-f", "markdown")
    assert result.exit_code == 0
    data = json.loads(_run("gamma1-search", "--orders", "4,5", "-f", "json").stdout)
    lines = result.stdout.splitlines()
    assert lines[:4] == [
        "**smallest non-overshooting gamma_1 (tau = 1)**",
        "",
        "| order | gamma1 | rise s | settling s | overshoot % |",
        "|---:|---:|---:|---:|---:|",
    ]
    assert (
        lines[4] == f"| 4 | {data[0]['gamma1']:.6g} | {data[0]['rise_time_s']:.6g} | "
        f"{data[0]['settling_time_s']:.6g} | {data[0]['overshoot_pct']:.6g} |"
    )
    assert len(lines) == 6


REVIEW_COMMANDS = {"design", "tune", "vary", "simulate", "identify"}  # with a review page, -f html


@pytest.mark.parametrize("command", COMMANDS)
def test_markdown_is_offered_wherever_a_format_is(command):
    text = _run(command, "--help").stdout
    if "--format" in text:
        choices = "table|json|csv|markdown|html" if command in REVIEW_COMMANDS else "table|json|csv|markdown"
        assert f"-f, --format <{choices}>" in text


def test_markdown_of_a_design_has_every_table_and_the_nan_rule():
    result = _run("design", str(SPECS / "paper-q025.yaml"), "-f", "markdown")
    assert result.exit_code == 0
    titles = [line for line in result.stdout.splitlines() if line.startswith("**")]
    assert titles[:4] == [
        "**m-ipd design: paper-q0.25**",
        "**gains**",
        "**step response (reference -> speed; rise 10-90 %, settling 2 %), normalized time**",
        "**robustness of the loop (35), normalized**",
    ]
    assert all(line.count("|") >= 3 for line in result.stdout.splitlines() if line.startswith("|"))


def test_nan_and_inf_have_one_rule():
    """sweep-q at q = 0.2 (below the bound of (34)) and 0.25 (no phase crossing): null, empty, —."""
    args = ["sweep-q", "--from", "0.2", "--to", "0.25", "-n", "2"]
    rows = json.loads(_run(*args, "-f", "json").stdout)["rows"]
    assert rows[0]["tau"] is None and rows[1]["gain_margin"] is None
    cells = list(csv.DictReader(io.StringIO(_run(*args, "-f", "csv").stdout)))
    assert cells[0]["tau"] == "" and cells[1]["gain_margin"] == ""
    table = _run(*args, env={"COLUMNS": "200"}).stdout
    first = next(line for line in table.splitlines() if line.strip().startswith("0.2 "))
    assert first.split()[1:5] == ["no", "no", "—", "—"]  # ok, met, tau, Kp*
    markdown = _run(*args, "-f", "markdown").stdout
    assert "| 0.2 | no | no | — | — |" in markdown
    assert "nan" not in table.lower() + markdown.lower() and "inf" not in (table + markdown).replace("infeasible", "")


def test_csv_booleans_and_lists():
    result = _run("design", str(SPECS / "paper-q04.yaml"), "-f", "csv")
    row = next(csv.DictReader(io.StringIO(result.stdout)))
    data = json.loads(_run("design", str(SPECS / "paper-q04.yaml"), "-f", "json").stdout)
    assert row["robustness.stable"] == "true" and row["all_met"] == "true" and row["degenerate"] == "false"
    assert json.loads(row["gamma"]) == data["gamma"] == [2.5, 2.0, 2.0, 2.0]
    assert json.loads(row["robustness.closed_loop_poles"]) == data["robustness"]["closed_loop_poles"]
    assert json.loads(row["requirements"]) == data["requirements"]
    assert row["gains.physical"] == "" and row["free"] == "[]"
    sweep = list(csv.DictReader(io.StringIO(_run("sweep-q", "-n", "2", "-f", "csv").stdout)))
    assert [r["feasible"] for r in sweep] == ["true", "true"] and sweep[0]["stable"] == "true"


# -- no state leaks into the test process ----------------------------------------------------
def test_a_command_leaves_the_warning_filters_alone():
    before = list(warnings.filters)
    assert _run("sweep-q", "--from", "0.2", "--to", "0.3", "-n", "3", "-f", "json").exit_code == 0
    assert warnings.filters == before


def test_property_tests_assume_instead_of_returning():
    """A hypothesis test that returns early passes an example it never checked; assume() discards it."""
    offenders = []
    for path in sorted(Path(__file__).resolve().parents[1].rglob("test_*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.FunctionDef):
                continue
            if not any("given" in ast.unparse(d) for d in node.decorator_list):
                continue
            inner = {
                id(n)
                for f in ast.walk(node)
                if isinstance(f, (ast.FunctionDef, ast.Lambda)) and f is not node
                for n in ast.walk(f)
            }
            offenders += [
                f"{path.name}:{n.lineno}" for n in ast.walk(node) if isinstance(n, ast.Return) and id(n) not in inner
            ]
    assert offenders == []


def test_reproduce_summary_in_every_format(tmp_path):
    result = _run("reproduce", "paper001", "-o", str(tmp_path), "-f", "csv")
    assert result.exit_code == 0, result.output
    numbers = json.loads((tmp_path / "numbers.json").read_text())
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    assert len(rows) == numbers["counts"]["entries"] and {r["agrees"] for r in rows} <= {"true", "false"}
    assert [r["quantity"] for r in rows] == [e["quantity"] for e in numbers["entries"]]
    as_json = _run("reproduce", "paper001", "-o", str(tmp_path), "-f", "json")
    assert json.loads(as_json.stdout) == numbers


@pytest.mark.parametrize(
    "args, spec",
    [
        (["design", "{}"], "paper-q04.yaml"),
        (["solve", "{}"], "pid-paper001.yaml"),
        (["loop", "{}"], "pid-paper001-loop.yaml"),
        (["vary", "{}", "--param", "q", "-n", "2"], "paper-q04.yaml"),
        (["diagram", "--spec", "{}"], "paper-q04.yaml"),
    ],
)
def test_dash_reads_the_spec_from_stdin(args, spec):
    path = SPECS / spec
    from_file = _run(*[a.format(path) for a in args], "-f", "json")
    piped = runner.invoke(app, [a.format("-") for a in args] + ["-f", "json"], input=path.read_text())
    assert from_file.exit_code == piped.exit_code == 0, piped.output
    assert json.loads(piped.stdout) == json.loads(from_file.stdout)
