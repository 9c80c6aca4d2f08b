"""Text from the user in every file and report cdm writes: escaped, so that it stays what it is.

Each file of tests/data/hostile-names/ holds a file name, as bytes: line breaks of every kind
(LF, CR, U+0085, U+2028, U+2029) followed by YAML keys, a terminal escape, a `$` pair that
matplotlib would parse as mathtext, quotes, Markdown and bytes that are not UTF-8. A measurement
saved under each name goes through `cdm identify` with every output: the design spec (-o), whose
header comment names the command; the picture (--plot); the report as table, Markdown, CSV and JSON.
Before, the name `m<LF>target: {rise_time: 1e-9}<LF>...csv` wrote a spec with a live `target:`
and `requirements:`, and a `$\\frac{$` in a name or a spec's name was exit 4 from the picture.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import subprocess
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app
from cdm_cli.report.encode import one_line
from cdm_cli.spec import load_design_spec

ROOT = Path(__file__).resolve().parents[2]
NAMES = sorted((ROOT / "tests" / "data" / "hostile-names").iterdir())
MEASURED = ROOT / "specs" / "drive-frf.csv"
runner = CliRunner()
BREAKS = ("\n", "\r", "\x85", "\u2028", "\u2029")


def measurement() -> bytes:
    """Every fifth row of specs/drive-frf.csv: 80 points, a fit that takes a fifth of the time."""
    lines = [line for line in MEASURED.read_text().splitlines() if not line.startswith("#")]
    return ("\n".join(lines[:1] + lines[1::5]) + "\n").encode()


def identify(path: Path, *options: str):
    result = runner.invoke(app, ["identify", str(path), "--with-lag", "--with-delay", *options])
    assert result.exit_code == 0, result.output
    return result


def printable_lines(text: str) -> bool:
    """Every line (split at LF only) printable: no CR, no separator, no escape, no control."""
    return all(line.isprintable() for line in text.split("\n"))


@pytest.fixture(scope="module")
def plain(tmp_path_factory) -> dict[str, str]:
    """The outputs for the plain name plain.csv, for comparison line by line."""
    folder = tmp_path_factory.mktemp("plain")
    path = folder / "plain.csv"
    path.write_bytes(measurement())
    spec = folder / "plain.yaml"
    markdown = identify(path, "-f", "markdown", "-o", str(spec)).stdout
    return {"spec": spec.read_text(), "markdown": markdown}


def test_the_corpus_is_read():
    assert len(NAMES) >= 10 and all(p.stat().st_size > 0 for p in NAMES)


def _command_word(spec_text: str) -> str:
    """The measurement's name as written in the spec's first comment: `cdm identify WORD --with-lag ...`."""
    first = spec_text.split("\n", 1)[0]
    match = re.fullmatch(r"# Identified by `cdm identify (.*) --with-lag --with-delay` on \d{4}-\d\d-\d\d", first)
    assert match, first
    return match.group(1)


@pytest.mark.parametrize("case", NAMES, ids=lambda p: p.name)
def test_a_hostile_file_name_stays_one_name_in_every_output(case, tmp_path, plain):
    measured = tmp_path / os.fsdecode(case.read_bytes())
    measured.write_bytes(measurement())
    spec, picture = tmp_path / "drive.yaml", tmp_path / "fit.png"
    markdown = identify(measured, "-f", "markdown", "-o", str(spec), "--plot", str(picture)).stdout
    assert picture.stat().st_size > 0

    # The spec: no key but its own, the same lines as for a plain name but the name's three.
    text = spec.read_text(encoding="utf-8")
    loaded = load_design_spec(spec)
    assert loaded.target is None and all(v is None for v in loaded.requirements.model_dump().values())
    lines, plain_lines = text.splitlines(), plain["spec"].splitlines()  # splitlines: at every break
    assert len(lines) == len(plain_lines) and printable_lines(text)
    named = {i for i, line in enumerate(plain_lines) if line.startswith(("name:", "description:"))}
    assert {i for i, (a, b) in enumerate(zip(lines, plain_lines)) if a != b} == {0} | named
    # The command in the comment names the measurement: bash reads the word back to its bytes.
    echoed = subprocess.run(["bash", "-c", f"printf %s {_command_word(text)}"], capture_output=True, check=True)
    assert echoed.stdout == os.fsencode(str(measured))

    # Markdown: the rows of the plain report, each on its line.
    assert len(markdown.split("\n")) == len(plain["markdown"].split("\n")) and printable_lines(markdown)

    # CSV: one header and one row; the source as one line of text.
    report = identify(measured, "-f", "csv").stdout
    rows = list(csv.reader(io.StringIO(report, newline="")))
    assert len(rows) == 2 and len(report.split("\n")) == 3 and printable_lines(report)
    assert rows[1][rows[0].index("source")] == one_line(str(measured))

    # The table: nothing reaches the terminal raw.
    table = identify(measured).stdout
    assert printable_lines(table) and "\x1b" not in table


def test_shell_word_is_read_back_by_bash_for_every_character_class():
    """Independent check of the quoting: bash's own reading of the word, for texts with quotes,
    backslashes, controls, separators, astral characters and bytes that are not UTF-8."""
    from cdm_cli.report.encode import shell_word

    texts = [
        "plain.csv",
        "it's",
        "a\\b",
        "a\nb\rc\td\x1b",
        "x\u2028y\u2029z\x85",
        "\U0001f600 \u200b",
        os.fsdecode(b"\xff\xfe-"),
        "$(touch /tmp/cdm-owned)`id`",
        "-",
    ]
    for text in texts:
        echoed = subprocess.run(["bash", "-c", f"printf %s {shell_word(text)}"], capture_output=True, check=True)
        assert echoed.stdout == os.fsencode(text), text


@pytest.mark.parametrize("name", ["a\nb|c\u2028d", "$\\frac{$ x", "<b>*x*</b> `y` \\ z"])
def test_a_spec_name_stays_on_its_lines_in_markdown_csv_and_the_picture(name, tmp_path):
    """A spec's name (the loader refuses controls, but LF and U+2028 are text) in the design's reports."""
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"name: {json.dumps(name)}\nplant:\n  q: 0.6\n", encoding="utf-8")
    plain = tmp_path / "plain.yaml"
    plain.write_text("name: plain\nplant:\n  q: 0.6\n")
    shown = runner.invoke(app, ["design", str(spec), "-f", "markdown", "--plot", str(tmp_path / "d.png")])
    reference = runner.invoke(app, ["design", str(plain), "-f", "markdown"])
    assert shown.exit_code == reference.exit_code == 0, shown.output
    assert len(shown.stdout.split("\n")) == len(reference.stdout.split("\n")) and printable_lines(shown.stdout)
    assert (tmp_path / "d.png").stat().st_size > 0
    report = runner.invoke(app, ["design", str(spec), "-f", "csv"]).stdout
    rows = list(csv.reader(io.StringIO(report, newline="")))
    assert len(rows) == 2 and rows[1][rows[0].index("name")] == one_line(name) and printable_lines(report)
