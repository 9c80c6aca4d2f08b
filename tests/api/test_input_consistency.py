"""Inputs that one command read differently from the others, or from what was typed: each is
refused as a bad command line or spec (exit 2) with a message that names it, and writes nothing
to stdout."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app
from cdm_cli.numerals import is_number, parse_number

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
runner = CliRunner()


def refused(args: list[str], *fragments: str, input: str | None = None):
    result = runner.invoke(app, args, input=input)
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith("cdm: error: ")
    for fragment in fragments:
        assert fragment in result.stderr, (fragment, result.stderr)
    assert result.stdout == "" and "Traceback" not in result.output
    return result


# -- numbers as typed: float() and int() read 1_0 as 10 ------------------------------------------
@pytest.mark.parametrize(
    "text, number",
    [
        ("1", 1.0),
        ("-2.5", -2.5),
        ("+.5", 0.5),
        ("1.", 1.0),
        ("1e-3", 1e-3),
        (" 4E+2 ", 400.0),
        ("inf", float("inf")),
        ("-Infinity", float("-inf")),
    ],
)
def test_decimal_numbers_read_as_float_reads_them(text, number):
    assert parse_number(text) == number


@pytest.mark.parametrize("text", ["1_0", "1_000.5", "0x10", "\u0661\u0660", "\uff11", "1e", ".", "", "1j", "1,5"])
def test_other_text_float_would_take_or_refuse_is_not_a_number(text):
    assert not is_number(text)
    with pytest.raises(ValueError, match="is not a number"):
        parse_number(text)


@pytest.mark.parametrize(
    "args, fragments",
    [
        (["analyze", "1", "3_0", "3", "1"], ["'3_0' is not a number", "coefficients"]),
        (["analyze", "1", "-3_0", "3", "1"], ["'-3_0' is not a number"]),
        (["analyze", "1", "\u0663", "3", "1"], ["'\u0663' is not a number"]),  # an Arabic-Indic 3
        (["diagram", "1", "3", "3_0", "1"], ["'3_0' is not a number"]),
        (["target", "--order", "4", "--tau", "1_0"], ["--tau: expected a number, got '1_0'"]),
        (["sweep-q", "--points", "1_0"], ["--points: expected a whole number, got '1_0'"]),
        (["sensitivity", "--gamma", "2,2_0"], ["'2_0' is not a number"]),
        (["sensitivity", "--from", "1_0"], ["--from: expected a number, got '1_0'"]),
        (["responses", "--orders", "2,1_0"], ["'2,1_0'", "expected a range"]),
        (["vary", str(SPECS / "acc-benchmark.yaml"), "--param", "k", "--from", "-1_0%"], ["--from '-1_0%'"]),
        (["identify", str(SPECS / "drive-frf.csv"), "--fix", "Jm=1_0"], ["--fix 'Jm=1_0'"]),
    ],
    ids=[
        "analyze",
        "analyze-negative",
        "analyze-arabic-digit",
        "diagram",
        "target-tau",
        "sweep-points",
        "sensitivity-gamma",
        "sensitivity-from",
        "responses-orders",
        "vary-percent",
        "identify-fix",
    ],
)
def test_a_number_with_an_underscore_is_refused(args, fragments):
    refused(args, *fragments)


def test_a_csv_cell_with_an_underscore_is_refused():
    path = ROOT / "tests" / "data" / "bad-frf" / "underscore-number.csv"
    refused(["identify", str(path)], f"{path}:5: row 4, column 2 'magnitude_db'", "expected a number, got '15_6159'")


# -- an empty path is no file: Path('') had been '.', the current folder ---------------------------
@pytest.mark.parametrize(
    "args, named",
    [
        (["design", ""], "SPEC"),
        (["loop", ""], "SPEC"),
        (["identify", ""], "FRF"),
        (["design", str(SPECS / "paper-q04.yaml"), "-o", ""], "--output"),
        (["analyze", "1", "3", "3", "1", "-o", ""], "--output"),
        (["design", str(SPECS / "paper-q04.yaml"), "--plot", ""], "--plot"),
        (["reproduce", "paper000", "-o", ""], "--output"),
    ],
    ids=["design", "loop", "identify", "design-output", "analyze-output", "plot", "reproduce-folder"],
)
def test_an_empty_path_is_named_as_such(args, named, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = refused(args, f"{named}: empty path ''")
    assert "cdm: error: .:" not in result.stderr and "cannot write .:" not in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_api_refuses_an_empty_path_too(tmp_path, monkeypatch):
    import cdm_cli
    from cdm_cli.errors import CdmError, SpecError
    from cdm_cli.io.files import check_output, write_file

    monkeypatch.chdir(tmp_path)
    for call in (
        lambda: cdm_cli.load_spec(""),
        lambda: cdm_cli.identify(""),
        lambda: cdm_cli.reproduce("paper000", folder=""),
    ):
        with pytest.raises(SpecError, match="empty path ''"):
            call()
    for call in (lambda: check_output(""), lambda: write_file("", b"text")):
        with pytest.raises(CdmError, match="cannot write '': it is an empty path"):
            call()
    assert list(tmp_path.iterdir()) == []


# -- an output its file system will not take -------------------------------------------------------
@pytest.mark.skipif(not Path("/proc/version").is_file(), reason="needs Linux's /proc")
def test_an_output_in_proc_says_why_it_cannot_be_written(tmp_path):
    """/proc/version exists and is a regular file, which is replaced by a temporary file renamed
    over it; procfs refuses to create that file with ENOENT, which had been reported as
    "cannot write /proc/version: No such file or directory", as if it were missing. Without root,
    its mode (0444) already refuses it."""
    import os

    before = Path("/proc/version").read_text()
    result = refused(["analyze", "1", "3", "3", "1", "-o", "/proc/version"], "cannot write /proc/version: ")
    if os.geteuid() == 0:  # access(2) allows root everything: the refusal comes from the file system
        assert "the folder /proc takes no new files (No such file or directory)" in result.stderr
    else:
        assert "Permission denied (the file is read-only)" in result.stderr
    assert Path("/proc/version").read_text() == before


def test_a_device_is_still_written_in_place():
    result = runner.invoke(app, ["analyze", "1", "3", "3", "1", "-o", "/dev/null"])
    assert result.exit_code == 0, result.output
    assert Path("/dev/null").is_char_device()


# -- --gamma1 belongs to --preset theorem5 ------------------------------------------------------------
@pytest.mark.parametrize(
    "args",
    [
        ["responses", "--preset", "nominal", "--gamma1", "3"],
        ["responses", "--preset", "kessler", "--gamma1", "3"],
        ["responses", "--gamma1", "3"],  # the nominal preset by default
        ["target", "--order", "4", "--preset", "kessler", "--gamma1", "3", "--tau", "1"],
        ["target", "--order", "4", "--gamma1", "3", "--tau", "1"],
    ],
    ids=["responses-nominal", "responses-kessler", "responses-default", "target-kessler", "target-default"],
)
def test_gamma1_with_another_preset_is_refused_not_ignored(args):
    """The nominal and kessler presets set gamma_1 themselves: --gamma1 had been ignored without a word."""
    preset = args[args.index("--preset") + 1] if "--preset" in args else "nominal"
    refused(args, "--gamma1 is for --preset theorem5", f"--preset {preset} sets gamma_1 itself")


def test_gamma1_with_explicit_ratios_is_refused():
    refused(
        ["target", "--gamma", "2.5,2,2", "--gamma1", "3", "--tau", "1"],
        "give --gamma or --gamma1 (with --preset theorem5), not both",
    )


@pytest.mark.parametrize("preset", ["nominal", "kessler", "theorem5"])
def test_a_preset_with_explicit_ratios_is_refused(preset):
    """--gamma gives the ratios and --preset names others: the preset had been ignored without a word."""
    refused(
        ["target", "--preset", preset, "--gamma", "2.5,2,2", "--tau", "1"],
        "give --gamma or --preset (with --order), not both",
    )


def test_gamma1_applies_to_the_theorem5_preset_in_both_commands():
    import json

    rows = json.loads(
        runner.invoke(app, ["responses", "--preset", "theorem5", "--gamma1", "3", "--orders", "4", "-f", "json"]).stdout
    )
    target = json.loads(
        runner.invoke(
            app, ["target", "--order", "4", "--preset", "theorem5", "--gamma1", "3", "--tau", "1", "-f", "json"]
        ).stdout
    )
    assert rows[0]["gamma"][0] == 3.0 and rows[0]["gamma"] == target["gamma"]


# -- a range is --from/--to in every command; no other spelling was ever released ------------------------
@pytest.mark.parametrize(
    "args, spelling",
    [
        (["sensitivity", "--omega-min", "0.1"], "--omega-min"),
        (["sensitivity", "--omega-max", "10"], "--omega-max"),
        (["sweep-q", "--q-min", "0.3"], "--q-min"),
        (["sweep-q", "--q-max", "0.5"], "--q-max"),
        (["vary", str(SPECS / "paper-q04.yaml"), "--param", "q", "--range=-10%,+10%"], "--range"),
    ],
)
def test_ranges_have_one_spelling(args, spelling):
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    assert f"no such option: {spelling}" in result.stderr


# -- an empty controller polynomial is a bad spec, not an infeasible design ------------------------------
@pytest.mark.parametrize("name, field", [("empty-bc.yaml", "controller.Bc"), ("empty-ac.yaml", "controller.Ac")])
@pytest.mark.parametrize("command", ["solve", "loop", "vary"])
def test_an_empty_controller_polynomial_is_a_bad_spec(name, field, command):
    """Bc: [] had reached the solver and exited 3 (no exact solution)."""
    path = ROOT / "tests" / "data" / "bad-loop" / name
    extra = ["--param", "k"] if command == "vary" else []
    refused([command, str(path), *extra], f"{path}:", f"{field}: at least 1 entry, got 0")


def test_an_empty_feedback_polynomial_of_one_output_is_a_bad_spec(tmp_path):
    spec = tmp_path / "outputs.yaml"
    spec.write_text(
        "plant:\n  den: [1, 1, 0]\n  outputs: {x: {num: [1]}, y: {num: [1, 0]}}\n"
        "controller:\n  Ac: [1, l0]\n  Bc: {x: [], y: [k0]}\ngamma: [2.5, 2]\n"
    )
    refused(["solve", str(spec)], "controller.Bc.x: at least 1 entry, got 0")


# -- a spec on standard input is <stdin> in every message -------------------------------------------------
@pytest.mark.parametrize(
    "spec, args, message",
    [
        (SPECS / "acc-benchmark.yaml", ["--param", "kk"], "--param kk: not a parameter of <stdin>"),
        (ROOT / "tests" / "data" / "bad-loop" / "unknown-key.yaml", ["--param", "k"], "<stdin>:7:7: controller.Ba"),
        (ROOT / "tests" / "data" / "bad" / "unknown-key-gama.yaml", ["--param", "q"], "<stdin>:3:7: gama: unknown key"),
    ],
    ids=["loop-parameter", "loop-spec", "design-spec"],
)
def test_vary_names_a_spec_on_standard_input_stdin(spec, args, message):
    """vary reads standard input itself, to tell a loop spec from a design spec, and had passed the
    text on as YAML text given in Python, named <string>."""
    result = refused(["vary", "-", *args], message, input=spec.read_text())
    assert "<string>" not in result.stderr


def test_vary_on_standard_input_gives_the_rows_of_the_file():
    spec = SPECS / "acc-benchmark.yaml"
    args = ["--param", "k", "--points", "3", "-f", "csv"]
    piped = runner.invoke(app, ["vary", "-", *args], input=spec.read_text())
    direct = runner.invoke(app, ["vary", str(spec), *args])
    assert piped.exit_code == direct.exit_code == 0 and piped.stdout == direct.stdout
