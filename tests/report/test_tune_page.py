"""The page and figures of `cdm tune` on a drive as built show the drive as built beside the ideal plant.

tune judges the tuned design on the drive as built (damping, lag, delay), so its review page draws the
reference step, the load step, Bode, Nyquist and |S|, |T| of both loops, as the design page does, and its
verdict has the as-built cells of the JSON. References:
  * the as-built step curve of the page's figures against the tuned design's as-built rise time in the
    JSON (core.drive.as_built_response: a fixed-step simulation of the delayed loop), the 10-90 % crossings
    interpolated here on the curve's own samples, and its load-step peak against the JSON's: to 1e-3
    (the curves are thinned for drawing);
  * the as-built loop curve L(jw) against one computed here from scratch: the state space of the damped
    drive with its torque lag, the controller as a rational function, the delay as e^{-jw T}, to 1e-9.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli import tune
from cdm_cli.cli import app

html5lib = pytest.importorskip("html5lib")

XHTML = "{http://www.w3.org/1999/xhtml}"
SVG = "{http://www.w3.org/2000/svg}"
runner = CliRunner()
SPEC = {
    "name": "lag-delay",
    "plant": {"Jm": 4.016e-3, "Jl": 2.4e-3, "Ks": 39.2, "cs": 0.02},
    "actuator": {"torque_lag_s": 5e-4},
    "sensor": {"delay_s": 2e-4},
}


def _text(element) -> str:
    return "".join(element.itertext())


def _rise_time(t: np.ndarray, y: np.ndarray, final: float = 1.0) -> float:
    """10-90 % rise time, each crossing interpolated linearly between the samples."""

    def crossing(level: float) -> float:
        k = int(np.argmax(y >= level * final))
        return float(t[k - 1] + (level * final - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1]))

    return crossing(0.9) - crossing(0.1)


def _loop_from_scratch(plant: dict, gains: dict, lag: float, delay: float, w: np.ndarray) -> np.ndarray:
    """L(jw) of the damped drive (twist, motor speed, load speed, lagged torque) with the m-IPD controller."""
    Jm, Jl, Ks, cs = plant["Jm"], plant["Jl"], plant["Ks"], plant["cs"]
    a = np.array(
        [
            [0.0, 1.0, -1.0, 0.0],
            [-Ks / Jm, -cs / Jm, cs / Jm, 1.0 / Jm],
            [Ks / Jl, cs / Jl, -cs / Jl, 0.0],
            [0.0, 0.0, 0.0, -1.0 / lag],
        ]
    )
    b = np.broadcast_to([0.0, 0.0, 0.0, 1.0 / lag], (w.size, 4))[..., None]
    motor = np.linalg.solve(1j * w[:, None, None] * np.eye(4) - a, b)[:, 1, 0]
    s = 1j * w
    controller = (gains["Kd"] * s**2 + gains["Kp"] * s + gains["Ki"]) / (s * (gains["Td"] * s + 1.0))
    return controller * motor * np.exp(-s * delay)


@pytest.fixture(scope="module")
def tuned():
    return tune(SPEC)


def test_tune_curves_are_those_of_the_drive_as_built(tuned):
    data = tuned.to_dict()
    ideal, drive = tuned.curves()
    assert drive.step_actual is not None and drive.loop_actual is not None
    assert set(drive.load_step) == {"ideal", "actual"}
    actual_rise = data["actual"]["response"]["load"]["rise_time_s"]
    drawn = _rise_time(drive.step_actual.t, drive.step_actual.load)
    assert drawn == pytest.approx(actual_rise, rel=1e-3)
    # the ideal loop's rise time lies outside that tolerance: the check tells the two loops apart
    assert data["response"]["load"]["rise_time_s"] != pytest.approx(actual_rise, rel=5e-3)
    peak = data["disturbance"]["load"]["peak_deviation"]
    assert data["disturbance"]["plant"] == "actual"
    assert np.max(np.abs(drive.load_step["actual"].load)) == pytest.approx(peak, rel=1e-3)
    assert np.max(np.abs(drive.load_step["ideal"].load)) != pytest.approx(peak, rel=1e-2)
    w = ideal.omega
    expected = _loop_from_scratch(SPEC["plant"], data["gains"]["physical"], 5e-4, 2e-4, w)
    assert np.max(np.abs(drive.loop_actual - expected) / np.abs(expected)) < 1e-9


def test_tune_page_draws_and_judges_the_drive_as_built(tmp_path):
    spec = tmp_path / "lag-delay.yaml"
    spec.write_text(json.dumps(SPEC))
    page = tmp_path / "tune.html"
    result = runner.invoke(app, ["tune", str(spec), "-f", "html", "-o", str(page)])
    data = json.loads(runner.invoke(app, ["tune", str(spec), "-f", "json"]).stdout)
    assert result.exit_code == (0 if data["all_met"] else 1), result.output
    tree = html5lib.HTMLParser(strict=True, namespaceHTMLElements=True).parse(page.read_text(encoding="utf-8"))
    figures = {f.get("id"): f for f in tree.iter(f"{XHTML}figure")}
    for key in ("step", "load-step", "bode", "nyquist", "sensitivity"):
        svg_text = _text(next(f for k, f in figures.items() if k and key in k))
        assert "as built" in svg_text, key
    cells = {
        (c.get("data-check"), c.get("data-plant")): c.get("data-met")
        for c in tree.find(f".//{XHTML}table[@id='verdict-table']").iter(f"{XHTML}td")
        if c.get("data-check")
    }
    assert cells[("stable", "actual")] == str(data["actual"]["robustness"]["stable"]).lower()
    for check in data["actual"]["requirements"]:
        assert cells[(check["name"], "actual")] == str(check["met"]).lower()
