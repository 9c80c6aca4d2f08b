"""The curves the review's figures draw (core.drive.as_built_curves), against the figures the report gives
for the same loops, computed by other code: the exact load-step peak (realresponse), the step
metrics of the drive as built (the simulated metrics), the loop of (35) (core.drive.twomass)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cdm_cli import api

SPECS = Path(__file__).resolve().parents[2] / "specs"


def test_ideal_load_step_curve_reaches_the_exact_peak_deviation():
    """benchmark-drive is the ideal plant (9): the load step's peak deviation is computed exactly
    (a polished extremum of the modal response, realresponse._exact_disturbance); the drawn curve,
    600 samples of the modal response of the same closed loop, reaches it to the grid's 0.5 %."""
    report = api.design(SPECS / "benchmark-drive.yaml")
    data = report.to_dict()
    _, drive = report.curves()
    curve = drive.load_step["ideal"]
    assert drive.load_step["actual"] is None and drive.step_actual is None and drive.loop_actual is None
    for output, speeds in (("load", curve.load), ("drive", curve.drive)):
        reported = data["disturbance"][output]
        assert np.max(np.abs(speeds)) == pytest.approx(reported["peak_deviation"], rel=5e-3)
        assert curve.t[np.argmax(np.abs(speeds))] == pytest.approx(reported["peak_time_s"], rel=0.02)
    assert abs(curve.load[0]) < 1e-9 and abs(curve.load[-1]) < 0.02 * np.max(np.abs(curve.load))  # recovered


def test_as_built_step_curve_has_the_reported_overshoot_and_rise():
    """measured-drive has a delay: the reference step as built is simulated (core.drive.simulate), as the
    reported metrics are; the drawn curve's peak and 90 % crossing agree with them to the sampling."""
    report = api.design(SPECS / "measured-drive.yaml")
    data = report.to_dict()
    _, drive = report.curves()
    curve = drive.step_actual
    metrics = data["actual"]["response"]["load"]
    assert np.max(curve.load) == pytest.approx(1 + metrics["overshoot_pct"] / 100, abs=2e-3)
    t10, t90 = (np.interp(level, np.maximum.accumulate(curve.load), curve.t) for level in (0.1, 0.9))
    assert t90 - t10 == pytest.approx(metrics["rise_time_s"], rel=0.02)
    load_step = drive.load_step["actual"]
    assert np.max(np.abs(load_step.load)) == pytest.approx(data["disturbance"]["load"]["peak_deviation"], rel=0.01)


def test_ideal_loop_phase_of_the_drive_model_is_the_loop_of_35():
    """arg L of the ideal plant from the drive model (realloop, physical units, factor angles) and L
    of (35) from the normalized design (core.drive.twomass): the same unit phasor at every frequency."""
    report = api.design(SPECS / "measured-drive.yaml")
    ideal, drive = report.curves()
    phasor = ideal.loop / np.abs(ideal.loop)
    np.testing.assert_allclose(np.exp(1j * np.radians(drive.phase_deg["ideal"])), phasor, atol=1e-8)
    # as built, at frequencies far below the lag and delay, the loop is the ideal one to their first order
    low = ideal.omega < 5.0
    np.testing.assert_allclose(drive.loop_actual[low], ideal.loop[low], rtol=0.05)


def test_an_unstable_drive_as_built_is_drawn_without_its_margins(tmp_path):
    """A 4 ms delay makes the loop as built unstable: no time responses are drawn for it, and its
    loop is named unstable in the figures, without phase- or gain-margin marks."""
    from cdm_cli.plots.figures import draw_design

    text = (SPECS / "measured-drive.yaml").read_text().replace("delay_s: 0.0002 ", "delay_s: 0.004 ")
    spec = tmp_path / "slow-sensor.yaml"
    spec.write_text(text)
    report = api.design(spec)
    data = report.to_dict()
    assert data["actual"]["robustness"]["stable"] is False and not report.all_met
    ideal, drive = report.curves()
    assert drive.step_actual is None and drive.load_step["actual"] is None and drive.loop_actual is not None
    figure = draw_design(ideal, data, drive)
    labels = [line.get_label() for axes in figure.axes for line in axes.get_lines()]
    assert "L(jw), as built (unstable)" in labels
    assert not [label for label in labels if label.startswith(("PM as built", "GM as built", "Ms as built"))]


def test_i_pd_curves_are_exact_without_a_delay():
    """I-PD differentiates the measured speed: core.drive.simulate refuses it, so the delay-free loop's
    curves are its exact responses (the page and the picture of ipd-q05 were refused before)."""
    report = api.design(SPECS / "ipd-q05.yaml")
    data = report.to_dict()
    _, drive = report.curves()
    assert np.max(np.abs(drive.load_step["ideal"].load)) == pytest.approx(
        data["disturbance"]["load"]["peak_deviation"], rel=5e-3
    )
