"""cdm simulate --vary: the controller designed for the nominal drive, run on the changed drive."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.api import design, simulate
from cdm_cli.cli import app
from cdm_cli.core.drive.as_built_loop import SpeedController
from cdm_cli.core.drive.as_built_response import run_scenario

runner = CliRunner()
SPECS = Path(__file__).resolve().parents[3] / "specs"


def test_the_nominal_controller_runs_on_the_changed_drive():
    spec = str(SPECS / "measured-drive.yaml")
    nominal = design(spec)
    report = simulate(spec, vary={"Jl": 0.2, "delay_s": 1.0})
    drive = nominal.drive.plant
    assert report.drive == dataclasses.replace(drive, Jl=1.2 * drive.Jl, delay_s=2.0 * drive.delay_s)
    assert report.design.physical_gains == nominal.design.physical_gains  # never a redesign
    again = run_scenario(
        report.drive,
        SpeedController.from_gains(nominal.design.physical_gains),
        report.run.scenario,
        float(report.run.trace.t[-1]),
        report.run.trace.step_s,
    )
    np.testing.assert_array_equal(report.run.trace.load_speed, again.trace.load_speed)
    unchanged = simulate(spec)
    assert not np.array_equal(unchanged.run.trace.load_speed[:100], report.run.trace.load_speed[:100])
    data = report.to_dict()
    assert data["varied"] == {"Jl_change_pct": 20.0, "delay_s_change_pct": 100.0}
    assert data["plant"]["Jl"] == pytest.approx(1.2 * drive.Jl, rel=1e-15)


def test_below_the_q_bound_the_nominal_controller_still_runs():
    """q = 0.25 is the bound of (34) for the nominal ratios; -10 % has no design of its own (exit 3
    for a redesign), but the nominal controller runs on it."""
    result = runner.invoke(app, ["simulate", str(SPECS / "paper-q025.yaml"), "--vary", "q=-10%", "-f", "json"])
    assert result.exit_code in (0, 1), result.output
    data = json.loads(result.stdout)
    nominal = design(str(SPECS / "paper-q025.yaml")).design.physical_gains
    assert data["gains"] == pytest.approx({k: float(getattr(nominal, k)) for k in ("Kp", "Ki", "Kd", "Td")}, rel=1e-15)
    assert data["plant"]["Jm"] == pytest.approx(0.225, rel=1e-14) and data["varied"] == {"q_change_pct": -10.0}


def test_the_pi_baseline_is_tuned_for_the_nominal_drive():
    spec = str(SPECS / "measured-drive.yaml")
    assert simulate(spec, vary={"Jl": 0.3}, baseline="pi").baseline[0] == simulate(spec, baseline="pi").baseline[0]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--vary", "Jl"], "give FIELD=CHANGE"),
        (["--vary", "Jl=0.2"], "bare numbers are ambiguous"),
        (["--vary", "Jx=+20%"], "--vary Jx: this spec's plant is given by"),
        (["--vary", "bl=+20%"], "--vary bl: its nominal value is 0"),
        (["--vary", "Jl=+10%", "--vary", "Jl=+20%"], "each field once"),
    ],
)
def test_bad_vary_is_refused(args, message):
    result = runner.invoke(app, ["simulate", str(SPECS / "measured-drive.yaml"), *args])
    assert result.exit_code == 2 and message in result.output
