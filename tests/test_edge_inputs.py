"""Inputs found by a hunt for wrong exit codes. Numbers at the ends of double precision that
send an infinity or a NaN into numpy or scipy leave floating point: exit 3 with a message,
never an internal error (exit 4; each case below exited 4 before, numpy's LinAlgError or
scipy's ValueError escaping). And `-` as the file of `cdm init` is standard output."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app

SPECS = Path(__file__).resolve().parent.parent / "specs"
runner = CliRunner()


@pytest.mark.parametrize("args", [
    ["design", str(SPECS / "paper-q04.yaml"), "--sample-time", "1e-320"],
    ["gamma1-search", "--others", "1e308"],
    ["gamma1-search", "--others", "1e-320"],
    ["identify", str(SPECS / "drive-frf.csv"), "--with-lag", "--with-delay", "--fix", "Ks=1e308"],
    ["vary", str(SPECS / "acc-benchmark-loop.yaml"), "--param", "k", "--from", "-50%", "--to", "1e300%"],
], ids=["sample-time", "others-huge", "others-tiny", "identify-fix", "vary-range"])
def test_numbers_beyond_double_precision_exit_3(args):
    result = runner.invoke(app, args + ["-f", "json"])
    assert result.exit_code == 3, result.output
    assert "floating point" in result.stderr and "internal error" not in result.stderr
    assert result.stdout == ""


def test_init_to_standard_output_writes_no_file_named_dash(tmp_path, monkeypatch):
    """`cdm init -` prints the starter spec (which `cdm design -` accepts) instead of writing a
    file called "-"."""
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["init", "-"])
    assert result.exit_code == 0 and not (tmp_path / "-").exists()
    design = runner.invoke(app, ["design", "-", "-f", "json"], input=result.stdout)
    assert design.exit_code in (0, 1) and '"gains"' in design.stdout


@pytest.mark.parametrize("extra", [["--step", "10"], ["--duration", "1", "--step", "2"], ["--duration", "1e-320"],
                                   ["--step", "1e308"]])
def test_a_simulation_of_fewer_than_ten_steps_is_refused(extra):
    """A step not well below the duration gave exit 0 with every metric null; it is a bad command
    line (exit 2) naming both options."""
    result = runner.invoke(app, ["simulate", str(SPECS / "benchmark-drive.yaml"), "-f", "json", *extra])
    assert result.exit_code == 2, result.output
    assert "--duration" in result.stderr and "--step" in result.stderr and "give at least 10" in result.stderr
    assert result.stdout == ""
