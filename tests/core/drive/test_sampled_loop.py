"""`cdm design --sample-time`, `discrete.actual`: the exported controller sampled on the drive as built.

References, computed independently here:
  * the loop from the modified z-transform: the drive's transfer function P(s) = N(s)/(s Q(s))
    of core/drive/as_built.py (bl = 0: a rigid-body pole at 0) over (T_l s + 1), its step response g(t)
    by partial fractions written out in closed form (a double pole at 0, simple poles q_i:
    residues N(q_i)/(q_i^2 Q'(q_i)), and at 0 the coefficients N(0)/Q(0) of 1/s^2 and
    (N'(0) Q(0) - N(0) Q'(0))/Q(0)^2 of 1/s), then, for the delay T_m = (d + phi) T, m = 1 - phi,
        P(z) = (1 - z^-1) z^-(d+1) sum_k g((k + m) T) z^-k,
    sum_k e^(p (k+m) T) z^-k = e^(p m T)/(1 - e^(pT) z^-1) and sum_k (k+m) T z^-k =
    T z^-1/(1 - z^-1)^2 + m T/(1 - z^-1); the controller is core.drive.discrete.sample_design's Tustin
    difference equation; the phase margin is found by brentq on |L| - 1 over a log grid;
  * the continuous loop on the drive as built with the exact delay (core.drive.as_built_loop, `actual` of
    cdm design), which a fast sample time without a computation delay must approach;
  * z^-1 = e^(-j w T) on the unit circle: one more sample of computation delay takes exactly one
    sample off the delay margin.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.api import design, load_spec
from cdm_cli.api._shared import design_of
from cdm_cli.cli import app
from cdm_cli.core.drive.discrete import sample_design
from cdm_cli.core.drive.sampled_controller import SampledController
from cdm_cli.core.drive.sampled_loop import loop_in_z, sampled_actual

SPEC = "specs/measured-drive.yaml"
runner = CliRunner()


def _setup(delay_s=2.5e-4):
    spec = load_spec(SPEC)
    result, _ = design_of(spec)
    drive = dataclasses.replace(spec.to_drive(), delay_s=delay_s)
    return drive, result


def _modified_z_plant(drive, sample_time, omega):
    jm, jl, ks, cs, lag = drive.Jm, drive.Jl, drive.Ks, drive.cs, drive.torque_lag_s
    assert drive.bl == 0
    n = np.array([jl, cs, ks])  # wm/Tm numerator, core/drive/as_built.py
    q = np.polymul([jm * jl, cs * (jm + jl), ks * (jm + jl)], [lag, 1.0])  # D = s * mechanics, times the lag
    dq = np.polyder(q)
    poles = np.roots(q)
    residues = np.polyval(n, poles) / (poles**2 * np.polyval(dq, poles))
    r2 = np.polyval(n, 0.0) / np.polyval(q, 0.0)
    r1 = (np.polyval(np.polyder(n), 0.0) * np.polyval(q, 0.0) - np.polyval(n, 0.0) * np.polyval(dq, 0.0)) / np.polyval(
        q, 0.0
    ) ** 2
    ratio = drive.delay_s / sample_time
    d = int(np.floor(ratio + 1e-9))
    m = 1.0 - (ratio - d) if ratio - d > 1e-9 else 1.0
    zi = np.exp(-1j * omega * sample_time)  # z^-1
    total = r1 / (1 - zi) + r2 * sample_time * (zi / (1 - zi) ** 2 + m / (1 - zi))
    for p, r in zip(poles, residues):
        total = total + r * np.exp(p * m * sample_time) / (1 - np.exp(p * sample_time) * zi)
    return (1 - zi) * zi ** (d + 1) * total


def _reference_loop(drive, result, sample_time, computation_delay, omega):
    sampled = sample_design(result, sample_time, "tustin")
    zi = np.exp(-1j * omega * sample_time)
    a, by = np.array(sampled.denominator), np.array(sampled.feedback_numerator)
    controller = sum(b * zi**i for i, b in enumerate(by)) / sum(c * zi**i for i, c in enumerate(a))
    return controller * zi**computation_delay * _modified_z_plant(drive, sample_time, omega)


@pytest.mark.parametrize("delay_s, computation_delay", [(2.5e-4, 1), (2e-4, 1), (1.3e-4, 0), (2e-4, 3)])
def test_the_loop_is_the_modified_z_transform_of_the_drive(delay_s, computation_delay):
    drive, result = _setup(delay_s)
    controller = SampledController.from_gains(result.physical_gains, 1e-4)
    omega = np.geomspace(1.0, 0.99 * np.pi / 1e-4, 400)
    ours = loop_in_z(drive, controller, computation_delay, omega)
    expected = _reference_loop(drive, result, 1e-4, computation_delay, omega)
    assert np.max(np.abs(ours - expected) / np.abs(expected)) < 1e-8


@pytest.mark.parametrize("delay_s, computation_delay", [(2.5e-4, 1), (1.3e-4, 0), (2e-4, 2)])
def test_the_phase_margin_agrees_with_the_modified_z_transform(delay_s, computation_delay):
    from scipy.optimize import brentq

    drive, result = _setup(delay_s)
    T = 1e-4
    controller = SampledController.from_gains(result.physical_gains, T)
    actual = sampled_actual(drive, controller, computation_delay, 0.5)
    omega = np.geomspace(1.0, 0.999 * np.pi / T, 20000)
    magnitude = np.abs(_reference_loop(drive, result, T, computation_delay, omega)) - 1.0
    brackets = np.flatnonzero(np.sign(magnitude[:-1]) != np.sign(magnitude[1:]))
    crossings = [
        brentq(
            lambda w: abs(_reference_loop(drive, result, T, computation_delay, np.array([w]))[0]) - 1,
            omega[i],
            omega[i + 1],
            xtol=1e-12,
        )
        for i in brackets
    ]
    margins = [
        180.0 + np.degrees(np.angle(_reference_loop(drive, result, T, computation_delay, np.array([w]))[0]))
        for w in crossings
    ]
    index = int(np.argmin(np.abs(margins)))
    assert actual.stable
    assert actual.margins.phase_margin_deg == pytest.approx(margins[index], abs=1e-6)
    assert actual.margins.phase_margin_frequency_rad_s == pytest.approx(crossings[index], rel=1e-9)


def test_one_more_sample_of_computation_delay_takes_one_sample_off_the_delay_margin():
    drive, result = _setup(2.5e-4)
    controller = SampledController.from_gains(result.physical_gains, 1e-4)
    first, second = (sampled_actual(drive, controller, n, 0.5) for n in (1, 2))
    assert first.delay_margin_samples - second.delay_margin_samples == pytest.approx(1.0, abs=1e-9)


def test_a_fast_sample_time_without_computation_delay_approaches_the_continuous_loop():
    """The hold of a fast sample time acts as a delay of T/2 (e^(-sT/2), the first term of its
    phase): at T = 1e-5 s the sampled phase margin lies w_c T/2 below the continuous loop's with
    the exact delay (cdm design's `actual`), to 1e-4 deg (the next term is O((w_c T)^2))."""
    import math

    report = design(SPEC, sample_time=1e-5, computation_delay=0).to_dict()
    continuous = report["actual"]["robustness"]
    sampled = report["discrete"]["actual"]["robustness"]
    lag = math.degrees(continuous["phase_margin_frequency_rad_s"] * 1e-5 / 2)
    assert continuous["phase_margin_deg"] - sampled["phase_margin_deg"] == pytest.approx(lag, abs=1e-4)
    assert sampled["gain_margin"] == pytest.approx(continuous["gain_margin"], rel=2e-3)


def test_a_delay_of_too_many_samples_is_refused_with_exit_3():
    result = runner.invoke(app, ["design", SPEC, "--sample-time", "1e-6"])
    assert result.exit_code == 3
    assert "samples" in result.stderr


def test_the_design_json_holds_the_sampled_loop_on_the_drive_as_built():
    data = design(SPEC, sample_time=1e-4).to_dict()
    actual = data["discrete"]["actual"]
    assert actual["computation_delay_samples"] == 1 and actual["stable"]
    # the drive as built loses phase against the ideal sampled loop: 19.5 deg against 23.2
    assert actual["robustness"]["phase_margin_deg"] < data["discrete"]["robustness"]["phase_margin_deg"] - 3
    assert actual["disturbance"]["load_torque"] == 0.5
    assert actual["response"]["load"]["rise_time_s"] > 0


def test_an_unstable_sampled_loop_on_the_drive_as_built_exits_1_with_no_margins():
    result = runner.invoke(app, ["design", SPEC, "--sample-time", "2e-3", "--computation-delay", "3", "-f", "json"])
    assert result.exit_code == 1
    actual = json.loads(result.stdout)["discrete"]["actual"]
    assert actual["stable"] is False and actual["robustness"]["phase_margin_deg"] is None
    assert actual["largest_pole_magnitude"] > 1


@pytest.mark.parametrize(
    "arguments",
    [
        ["--computation-delay", "1"],
        ["--sample-time", "1e-4", "--method", "zoh", "--computation-delay", "1"],
        ["--sample-time", "1e-4", "--computation-delay", "-2"],
    ],
)
def test_a_computation_delay_needs_the_tustin_sample_time(arguments):
    result = runner.invoke(app, ["design", SPEC, *arguments])
    assert result.exit_code == 2
    assert "--computation-delay" in result.stderr


def test_the_spec_sets_the_computation_delay():
    text = Path(SPEC).read_text() + "sampling:\n  computation_delay: 0\n"
    assert design(text, sample_time=1e-4).to_dict()["discrete"]["actual"]["computation_delay_samples"] == 0


@pytest.mark.parametrize("sample_time", [1e-4, 5e-4])
def test_on_the_ideal_plant_without_computation_delay_it_is_the_ideal_sampled_loop(sample_time):
    """The benchmark drive has no damping, lag or delay: with N = 0 the loop is the one core.drive.discrete
    builds on its own (its plant in the physical states [w_m, w_l, twist], its controller from the
    polynomials): the same margins to 1e-9 and the same largest pole."""
    data = design("specs/benchmark-drive.yaml", sample_time=sample_time, computation_delay=0).to_dict()
    ideal, actual = data["discrete"], data["discrete"]["actual"]
    for key in ("phase_margin_deg", "gain_margin", "ms", "mt"):
        assert actual["robustness"][key] == pytest.approx(ideal["robustness"][key], rel=1e-9), key
    assert actual["largest_pole_magnitude"] == pytest.approx(ideal["largest_pole_magnitude"], abs=1e-12)


def test_the_design_verdict_includes_the_sampled_loop_on_the_drive_as_built():
    """DesignReport.all_met is made by api.drive._design_verdict: the sampled controller on the drive as
    built must be stable and meet every check, besides the ideal, sampled and actual loops."""
    from types import SimpleNamespace

    from cdm_cli.api.drive import _design_verdict

    report = design(SPEC, sample_time=1e-4)
    assert report.all_met and report.sampled_actual is not None
    args = report.assessment, report.sampled, report.drive
    assert _design_verdict(*args, report.sampled_actual)[0] is True
    unstable = (SimpleNamespace(stable=False), ())
    missed = (SimpleNamespace(stable=True), (SimpleNamespace(name="overshoot_max_pct", met=False),))
    assert _design_verdict(*args, unstable)[0] is False
    assert _design_verdict(*args, missed)[0] is False
    assert _design_verdict(*args, unstable)[1] == report.warnings  # its warnings are in discrete.actual
