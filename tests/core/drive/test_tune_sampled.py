"""`cdm tune --sample-time`: the tuned controller sampled and checked as `cdm design --sample-time` checks a design.

References:
  * `cdm design --sample-time` of a spec whose design has the tuned gains: specs/measured-drive.yaml with
    gamma_4 free and the tuned design's ideal load rise time as the target, for which design bisects tau to
    that rise time and lands on the tuned gains (to 1e-13); `discrete` and `discrete.actual` must agree
    to 1e-9 relative;
  * the phase margins of both sampled loops computed here from scratch: the drive's state space (twist,
    motor speed, load speed, lagged torque) held by a zero-order hold (scipy.linalg.expm of the augmented
    matrix), the controller's feedback part C_y(s) = (Kd s^2 + Kp s + Ki)/(s (Td s + 1)) at the Tustin
    substitution s = (2/T)(z - 1)/(z + 1), and on the drive as built the measurement delay of 0.2 ms = 2
    whole samples and one sample of computation delay as z^-3; |L| = 1 bracketed on a dense grid of
    e^{jwT} up to the Nyquist frequency and bisected: to 1e-6 deg.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
import yaml
from scipy.linalg import expm
from typer.testing import CliRunner

from cdm_cli import design, tune
from cdm_cli.cli import app

MEASURED = "specs/measured-drive.yaml"
T = 1e-4
NUMBER = re.compile(r"\d+\.\d+(?:e[-+]?\d+)?")
runner = CliRunner()


@pytest.fixture(scope="module")
def tuned():
    return tune(MEASURED, sample_time=T).to_dict()


def _held_drive(p: dict, lag: float, cs: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma) of the drive from the torque command to (twist, motor, load speed, torque) under a ZOH."""
    Jm, Jl, Ks = p["Jm"], p["Jl"], p["Ks"]
    if lag > 0:
        a = np.array(
            [
                [0.0, 1.0, -1.0, 0.0],
                [-Ks / Jm, -cs / Jm, cs / Jm, 1.0 / Jm],
                [Ks / Jl, cs / Jl, -cs / Jl, 0.0],
                [0.0, 0.0, 0.0, -1.0 / lag],
            ]
        )
        b = np.array([0.0, 0.0, 0.0, 1.0 / lag])
    else:
        a = np.array([[0.0, 1.0, -1.0], [-Ks / Jm, -cs / Jm, cs / Jm], [Ks / Jl, cs / Jl, -cs / Jl]])
        b = np.array([0.0, 1.0 / Jm, 0.0])
    n = a.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n] = a * T, b * T
    held = expm(block)
    return held[:n, :n], held[:n, n]


def _loop(gains: dict, phi: np.ndarray, gamma: np.ndarray, delay_samples: int, w: np.ndarray) -> np.ndarray:
    z = np.exp(1j * w * T)
    s = 2.0 / T * (z - 1.0) / (z + 1.0)
    controller = (gains["Kd"] * s**2 + gains["Kp"] * s + gains["Ki"]) / (s * (gains["Td"] * s + 1.0))
    n = phi.shape[0]
    states = np.linalg.solve(z[:, None, None] * np.eye(n) - phi, np.broadcast_to(gamma, (z.size, n))[..., None])
    return controller * states[:, 1, 0] * z ** (-delay_samples)


def _phase_margin(gains: dict, phi: np.ndarray, gamma: np.ndarray, delay_samples: int) -> float:
    w = np.geomspace(1e-1, math.pi / T * (1 - 1e-9), 400_000)
    excess = np.abs(_loop(gains, phi, gamma, delay_samples, w)) - 1.0
    margins = []
    for k in np.nonzero(np.sign(excess[:-1]) != np.sign(excess[1:]))[0]:
        lo, hi = w[k], w[k + 1]
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if np.sign(abs(_loop(gains, phi, gamma, delay_samples, np.array([mid]))[0]) - 1.0) == np.sign(excess[k]):
                lo = mid
            else:
                hi = mid
        phase = math.degrees(np.angle(_loop(gains, phi, gamma, delay_samples, np.array([lo]))[0]))
        margins.append((phase + 360.0) % 360.0 - 180.0)
    return min(margins, key=abs)


def _close(a, b, path=""):
    """Every number of a equals b's to 1e-9 relative or absolute (booleans and None exactly)."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for key in a:
            _close(a[key], b[key], f"{path}.{key}")
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b)):
            _close(x, y, f"{path}[{k}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert a == pytest.approx(b, rel=1e-9, abs=1e-9), path  # abs: an overshoot of 0.01 % is peak - 1
    elif isinstance(a, str):  # a formula with numbers in it: the same words, the numbers to 1e-9
        assert NUMBER.sub("#", a) == NUMBER.sub("#", b), path
        _close([float(x) for x in NUMBER.findall(a)], [float(x) for x in NUMBER.findall(b)], path)
    else:
        assert a == b, path


def test_tuned_sampled_loops_are_designs(tuned):
    spec = yaml.safe_load(open(MEASURED, encoding="utf-8"))
    spec.update(free=["gamma4"], gamma=[2.5, 2.0, 2.0], target={"rise_time": tuned["response"]["load"]["rise_time_s"]})
    designed = design(spec, sample_time=T).to_dict()
    for name, value in tuned["gains"]["physical"].items():
        assert designed["gains"]["physical"][name] == pytest.approx(value, rel=1e-12)
    _close(tuned["discrete"], designed["discrete"], "discrete")
    assert tuned["discrete"]["actual"]["computation_delay_samples"] == 1


def test_tuned_sampled_phase_margins_from_scratch(tuned):
    plant, gains = tuned["plant"]["physical"], tuned["gains"]["physical"]
    ideal = _held_drive(plant, 0.0, 0.0)
    assert tuned["discrete"]["robustness"]["phase_margin_deg"] == pytest.approx(
        _phase_margin(gains, *ideal, 0), abs=1e-6
    )
    as_built = _held_drive(plant, 5e-4, 0.05)
    assert tuned["discrete"]["actual"]["robustness"]["phase_margin_deg"] == pytest.approx(
        _phase_margin(gains, *as_built, 2 + 1), abs=1e-6
    )


def test_a_missed_sampled_requirement_fails_the_tuned_design(tmp_path):
    """At 2 ms the sampled loop on the drive as built loses some 16 deg of phase margin (half a sample of
    hold and a sample of computation delay at a 71 rad/s crossing): with a requirement of 55 deg the
    continuous as-built loop (65 deg) and the sampled ideal one (62 deg) meet it, the sampled loop on the
    drive as built (49 deg) does not, and the command exits 1."""
    spec = yaml.safe_load(open(MEASURED, encoding="utf-8"))
    spec["requirements"] = {"phase_margin_min_deg": 55}
    path = tmp_path / "drive.yaml"
    path.write_text(yaml.safe_dump(spec))
    result = runner.invoke(app, ["tune", str(path), "--sample-time", "2e-3", "-f", "json"])
    data = json.loads(result.stdout)
    assert data["actual"]["robustness"]["phase_margin_deg"] >= 55 and data["discrete"]["all_met"]
    missed = [c for c in data["discrete"]["actual"]["requirements"] if not c["met"]]
    assert [c["name"] for c in missed] == ["phase_margin_min_deg"]
    assert not data["all_met"] and result.exit_code == 1


@pytest.mark.parametrize(
    "args",
    [
        ["--sample-time", "0"],
        ["--computation-delay", "1"],
        ["--sample-time", "1e-4", "--method", "zoh", "--computation-delay", "1"],
    ],
)
def test_bad_sampling_options_exit_2_before_the_search(tmp_path, args):
    result = runner.invoke(app, ["tune", MEASURED, *args])
    assert result.exit_code == 2, result.output
