"""Inputs found by a hunt for wrong exit codes. Numbers at the ends of double precision that
send an infinity or a NaN into numpy or scipy leave floating point: exit 3 with a message,
never an internal error (exit 4; each case below exited 4 before, numpy's LinAlgError or
scipy's ValueError escaping). And `-` as the file of `cdm init` is standard output."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app

SPECS = Path(__file__).resolve().parents[2] / "specs"
runner = CliRunner()


@pytest.mark.parametrize(
    "args",
    [
        ["design", str(SPECS / "paper-q04.yaml"), "--sample-time", "1e-320"],
        ["gamma1-search", "--others", "1e308"],
        ["gamma1-search", "--others", "1e-320"],
        ["identify", str(SPECS / "drive-frf.csv"), "--with-lag", "--with-delay", "--fix", "Ks=1e308"],
        ["vary", str(SPECS / "acc-benchmark-loop.yaml"), "--param", "k", "--from", "-50%", "--to", "1e300%"],
        ["identify", str(SPECS / "drive-frf.csv"), "--with-lag", "--with-delay", "--fix", "Jm=1e308"],
        ["identify", str(SPECS / "drive-frf.csv"), "--fix", "Jl=1e308"],
        ["identify", str(SPECS / "drive-frf.csv"), "--fix", "Jm=1e-300"],
    ],
    ids=[
        "sample-time",
        "others-huge",
        "others-tiny",
        "identify-fix",
        "vary-range",
        "identify-fix-Jm-huge",
        "identify-fix-Jl-huge",
        "identify-fix-Jm-tiny",
    ],
)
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


@pytest.mark.parametrize(
    "extra", [["--step", "10"], ["--duration", "1", "--step", "2"], ["--duration", "1e-320"], ["--step", "1e308"]]
)
def test_a_simulation_of_fewer_than_ten_steps_is_refused(extra):
    """A step not well below the duration gave exit 0 with every metric null; it is a bad command
    line (exit 2) naming both options."""
    result = runner.invoke(app, ["simulate", str(SPECS / "benchmark-drive.yaml"), "-f", "json", *extra])
    assert result.exit_code == 2, result.output
    assert "--duration" in result.stderr and "--step" in result.stderr and "give at least 10" in result.stderr
    assert result.stdout == ""


@pytest.mark.parametrize(
    "extra",
    [
        ["--reference", "1e308"],
        ["--load-torque", "1e308"],
        ["--load-torque", "-1e308"],
        ["--reference", "1e-320"],
        ["--reference", "0", "--load-torque", "1e-300"],
    ],
)
def test_a_simulation_beyond_double_precision_exits_3(extra):
    """A reference of 1e308 overflowed the states (exit 0, every metric null, 1,924 'crossings'); one
    of 1e-320 left them subnormal (exit 0 with a 6 % overshoot that the drive does not have)."""
    result = runner.invoke(app, ["simulate", str(SPECS / "benchmark-drive.yaml"), "-f", "json", *extra])
    assert result.exit_code == 3, result.output
    assert "leaves floating point" in result.stderr and result.stdout == ""


def test_a_simulation_scales_with_its_reference_down_to_1e_minus_280():
    """The loop is linear without a torque limit: the step metrics of a 1e-280 rad/s step are those
    of a 1 rad/s step (rise and settling times to 1e-12), and the torque peak scales with it."""
    import json

    unit, tiny = (
        json.loads(
            runner.invoke(app, ["simulate", str(SPECS / "benchmark-drive.yaml"), "-f", "json", "--reference", r]).stdout
        )["metrics"]
        for r in ("1", "1e-280")
    )
    for signal in ("load", "drive"):
        for key in ("rise_time_s", "settling_time_s"):
            assert tiny[signal][key] == pytest.approx(unit[signal][key], rel=1e-12)
    assert tiny["motor_torque_peak"] == pytest.approx(unit["motor_torque_peak"] * 1e-280, rel=1e-12)


@pytest.mark.parametrize("limit", ["1e-320", "1e-6"])
def test_a_torque_limit_too_small_for_the_default_duration_is_named(limit):
    """The default duration adds the time to reach the reference at the limit, (Jm + Jl) r / Tmax;
    a tiny limit made it too long, and the message had named only --duration, which was not given."""
    result = runner.invoke(app, ["simulate", str(SPECS / "benchmark-drive.yaml"), "--torque-max", limit])
    assert result.exit_code == 2, result.output
    assert "--torque-max" in result.stderr and "default duration" in result.stderr and result.stdout == ""


def test_a_measurement_in_units_beyond_double_precision_exits_3(tmp_path):
    """The README's measurement with every frequency times 1e-300: the starting values from its
    notch and peak (Ks = Jl w_a^2 ...) underflow. It had exited 4 (scipy's 'Initial guess is
    outside of provided bounds'); the message points at the units."""
    lines = (SPECS / "drive-frf.csv").read_text().splitlines()
    scaled = [
        line if not line[:1].isdigit() else ",".join([repr(float(line.split(",")[0]) * 1e-300)] + line.split(",")[1:])
        for line in lines
    ]
    path = tmp_path / "tiny.csv"
    path.write_text("\n".join(scaled) + "\n")
    result = runner.invoke(app, ["identify", str(path), "-f", "json"])
    assert result.exit_code == 3, result.output
    assert "leave floating point" in result.stderr and "units of the measurement" in result.stderr
    assert result.stdout == ""


def test_a_subnormal_simulation_under_a_tiny_torque_limit_names_the_limit():
    """At a limit of 1e-300 N m the torque saturates and the speeds turn subnormal: the advice is a
    larger torque limit, not a larger reference."""
    result = runner.invoke(
        app, ["simulate", str(SPECS / "benchmark-drive.yaml"), "--torque-max", "1e-300", "--duration", "1"]
    )
    assert result.exit_code == 3 and "give a larger torque limit" in result.stderr


@pytest.mark.parametrize(
    "extra, warned",
    [
        (["--load-torque", "1e-10"], True),
        (["--load-torque", "1e-3"], True),
        (["--load-torque", "0.1"], False),
        (["--reference", "0", "--load-torque", "1e-10"], False),
    ],
)
def test_a_load_step_smaller_than_the_reference_steps_tail_is_warned_of(extra, warned):
    """The load step comes at twice the settling time, when |w - r| of the unit reference step is
    still 2e-5 rad/s. A load of 1e-10 N m then gave a load-step peak of 1.5e-5 rad/s at t = 0 (the
    tail, not the load: with no reference step it is 3.6e-10), with exit 0 and no word."""
    result = runner.invoke(app, ["simulate", str(SPECS / "benchmark-drive.yaml"), "-f", "json", *extra])
    assert result.exit_code == 0, result.output
    assert ("has not settled when the load torque comes" in result.stderr) is warned
