"""cdm vary's target and torque-limit checks on every loop of a row, and its sampled rows.

References, each computed separately from the code under test:
- the peak motor torque of the linear load step: the damped drive (9) with its torque lag and the
  controller u = [ki (r - y)/s - (kp + kd s) y]/(Td s + 1) written out here as one state-space
  model, its step response from the load torque exact on a fine grid (scipy.linalg.expm), and, with
  a delay, the same model run at a step of 1/100 of the delay, the delayed speed held first-order;
- the sampled loop on a varied drive: the modified z-transform of the drive written out here
  (zero-order hold of the torque command, y_k = w_m(kT - (m + phi) T) exactly, the computation delay
  z^-N) and the Tustin feedback part, evaluated on a fine frequency grid, its crossings found by
  brentq; and the load step run sample by sample from the same z-domain model;
- the nominal row's sampled figures: `cdm design --sample-time`'s discrete.actual of the same spec.
"""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq, minimize_scalar
from typer.testing import CliRunner

from cdm_cli.api import design
from cdm_cli.api.drive import vary, vary_plan
from cdm_cli.cli import app
from cdm_cli.core.drive.as_built_loop import SpeedController
from cdm_cli.core.drive.as_built_rows import as_built_rows

SPECS = Path(__file__).resolve().parents[3] / "specs"
SPEC = str(SPECS / "measured-drive.yaml")  # cs 0.05, lag 0.5 ms, delay 0.2 ms, torque_max 5, T_L 0.5
runner = CliRunner()


def _spec(**changes) -> dict:
    """measured-drive.yaml as a mapping, sections updated by `changes`."""
    import yaml

    spec = yaml.safe_load((SPECS / "measured-drive.yaml").read_text())
    for section, value in changes.items():
        spec[section] = value if not isinstance(value, dict) else {**spec.get(section, {}), **value}
    return spec


# -- the peak motor torque of the linear load step ------------------------------------------------
def _loop_matrices(plant, c: SpeedController) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(A, b_load, b_y, torque row) of the drive with its lag and the controller, r = 0, the measured
    speed y an input: states w_m, w_l, theta, T_m (lag), integral of -y, filter state x_f with
    Td x_f' = -x_f + ki int(-y) - kp y, and u = x_f - (kd/Td) y (so that u = -(ki/s + kp + kd s) y/(Td s + 1))."""
    jm, jl, ks, cs, bl, lag = plant.Jm, plant.Jl, plant.Ks, plant.cs, plant.bl, plant.torque_lag_s
    a = np.zeros((6, 6))
    b_load, b_y = np.zeros(6), np.zeros(6)
    a[0, :4] = [-cs / jm, cs / jm, -ks / jm, 1 / jm]
    a[1, :3] = [cs / jl, -(cs + bl) / jl, ks / jl]
    a[2, :2] = [1, -1]
    b_load[1] = -1 / jl
    u_row, u_y = np.zeros(6), -c.kd / c.Td
    u_row[5] = 1.0
    a[3, :] = u_row / lag
    a[3, 3] -= 1 / lag
    b_y[3] = u_y / lag
    b_y[4] = -1.0
    a[5, 4], a[5, 5] = c.ki / c.Td, -1 / c.Td
    b_y[5] = -(c.kp - c.kd / c.Td) / c.Td
    torque = np.zeros(6)
    torque[3] = 1.0
    return a, b_load, b_y, torque


def _torque_peak_delay_free(plant, c: SpeedController, load: float, horizon: float, points: int) -> float:
    """max |T_m| of the load step on a uniform grid, y = w_m inside the loop, exact by expm."""
    a, b_load, b_y, torque = _loop_matrices(plant, c)
    a = a + np.outer(b_y, np.eye(6)[0])
    h = horizon / (points - 1)
    big = np.zeros((7, 7))
    big[:6, :6], big[:6, 6] = a * h, b_load * load * h
    step = expm(big)
    phi, gamma = step[:6, :6], step[:6, 6]
    x, peak = np.zeros(6), 0.0
    for _ in range(points - 1):
        x = phi @ x + gamma
        peak = max(peak, abs(torque @ x))
    return peak


def _torque_peak_delayed(plant, c: SpeedController, load: float, horizon: float, per_delay: int) -> float:
    """max |T_m| of the load step at a step of delay/per_delay, y(t) = w_m(t - delay) held first-order."""
    a, b_load, b_y, torque = _loop_matrices(plant, c)
    h = plant.delay_s / per_delay
    n = 6
    # first-order hold: y(t_k + s) = y_k + (y_(k+1) - y_k) s / h; inputs T_L, y_k (held) and the ramp's slope
    big2 = np.zeros((n + 3, n + 3))
    big2[:n, :n], big2[:n, n], big2[:n, n + 1] = a * h, b_load * h, b_y * h
    big2[n + 1, n + 2] = 1.0
    e = expm(big2)
    phi, g_load, g_y, g_slope = e[:n, :n], e[:n, n], e[:n, n + 1], e[:n, n + 2]
    steps = int(math.ceil(horizon / h))
    speeds = np.zeros(steps + per_delay + 2)  # w_m at t_k, k >= 0 stored at index k + per_delay
    x, peak = np.zeros(n), 0.0
    for k in range(steps):
        y0, y1 = speeds[k], speeds[k + 1]  # w_m(t_k - delay), w_m(t_(k+1) - delay)
        x = phi @ x + g_load * load + g_y * y0 + g_slope * (y1 - y0)
        speeds[k + 1 + per_delay] = x[0]
        peak = max(peak, abs(torque @ x))
    return peak


def test_load_step_torque_peak_against_a_model_written_here():
    """The rows' peak motor torque of the linear load step, delay-free and delayed, against the
    state-space model above: exact samples (delay-free, the grid 20 times finer than the rows'),
    and a step 25 times finer than the rows' with the delay (first-order hold, error O(h^2))."""
    report = design(SPEC)
    c = SpeedController.from_gains(report.design.physical_gains)
    drive = report.spec.to_drive()
    free = dataclasses.replace(drive, delay_s=0.0)
    rows = as_built_rows([free, drive], c, 0.5)
    horizon = 0.4  # s: 4 times the load step's 2 % recovery (0.1 s) on this drive
    exact = _torque_peak_delay_free(free, c, 0.5, horizon, 40_001)
    assert rows[0].load_step_torque_peak == pytest.approx(exact, rel=1e-6)
    delayed = _torque_peak_delayed(drive, c, 0.5, horizon, 100)
    assert rows[1].load_step_torque_peak == pytest.approx(delayed, rel=2e-5)
    assert rows[1].load_step_torque_peak > 0.5  # the controller overshoots the load torque it holds


def test_torque_limit_below_the_peak_fails_each_row_and_the_exit_code(tmp_path):
    """A limit between the load torque (0.5 N m) and the load step's peak motor torque (about 0.78 N m):
    design's own check (|T_L| < limit) is met, yet the linear load-step figures would not hold under the
    limit, and every row says so for each loop; a limit above every peak passes. The peaks of the
    rows are those of the JSON, and the verdict is decided here from them."""
    spec = _spec(actuator={"torque_max": 0.7})
    assert design(spec).all_met  # design checks |T_L| < torque_max only
    report = vary(spec, params={"Jl": (-0.2, 0.2)}, points=3)
    data = report.to_dict()
    assert data["torque_max"] == 0.7
    for row in data["rows"]:
        for loop in ("ideal", "as_built"):
            peak = row[f"{loop}_load_step_torque_peak_nm"]
            assert 0.7 < peak < 1.0
            assert row[f"{loop}_torque_within_limit"] is False
            assert f"{loop.replace('_', ' ')} torque_max" in row["failed"]
        assert row["met"] is False
    assert data["summary"]["met"] == 0 and data["all_met"] is False
    path = tmp_path / "spec.yaml"
    path.write_text(json.dumps(spec))
    result = runner.invoke(app, ["vary", str(path), "--param", "Jl=-20%:+20%", "-n", "3", "-f", "json"])
    assert result.exit_code == 1
    highest = max(r[f"{loop}_load_step_torque_peak_nm"] for r in data["rows"] for loop in ("ideal", "as_built"))
    passing = vary(_spec(actuator={"torque_max": highest * 1.001}), params={"Jl": (-0.2, 0.2)}, points=3)
    assert passing.all_met
    assert all(r["as_built_torque_within_limit"] for r in passing.to_dict()["rows"])


# -- the target -----------------------------------------------------------------------------------
@pytest.mark.parametrize("output", ["load", "drive"])
def test_target_is_checked_on_each_loop_as_design_checks_it(output):
    """The target rise time set between the rows' rise times of target.output: each loop of each row
    meets it exactly when its own rise time (the JSON's) is at most the target; the nominal row's
    ideal verdict is `cdm design`'s target.met; the share met and all_met follow the rows."""
    probe = vary(_spec(), params={"Jl": (-0.2, 0.2)}, points=5).to_dict()["rows"]
    needs = sorted(max(r[f"{loop}_{output}_rise_time_s"] for loop in ("ideal", "as_built")) for r in probe)
    target = 0.5 * (needs[1] + needs[2])  # two rows meet it with both loops, three do not
    spec = _spec(target={"rise_time": target, "output": output})
    data = vary(spec, params={"Jl": (-0.2, 0.2)}, points=5).to_dict()
    assert data["target"] == {"rise_time_s": target, "output": output}
    verdicts = []
    for row in data["rows"]:
        row_met = True
        for loop in ("ideal", "as_built"):
            met = row[f"{loop}_{output}_rise_time_s"] <= target
            assert row[f"{loop}_target_met"] is met
            assert (f"{loop.replace('_', ' ')} target_rise_time_s" in row["failed"]) is not met
            row_met &= met
        assert row["met"] is row_met  # nothing else fails on this drive
        verdicts.append(row_met)
    assert True in verdicts and False in verdicts
    assert data["summary"]["met"] == sum(verdicts) and data["all_met"] is False
    nominal = next(r for r in data["rows"] if r["Jl_change_pct"] == 0)
    assert nominal["ideal_target_met"] is design(spec).to_dict()["target"]["met"]


# -- the sampled rows -----------------------------------------------------------------------------
SAMPLE_TIME = 1e-4  # the delay 0.2 ms is 2 samples: phi = 0
ODD_SAMPLE_TIME = 1.5e-4  # 0.2 ms is 1 + 1/3 samples: the fraction phi = 1/3 exact


def test_the_nominal_row_is_design_s_discrete_actual():
    """The row of the nominal drive (Jl +0 %) carries the figures of `cdm design --sample-time`'s
    discrete.actual of the same spec, to rounding."""
    for T, delay in ((SAMPLE_TIME, None), (ODD_SAMPLE_TIME, 0)):
        rows = vary(SPEC, params={"Jl": (-0.2, 0.2)}, points=3, sample_time=T, computation_delay=delay).to_dict()[
            "rows"
        ]
        row = next(r for r in rows if r["Jl_change_pct"] == 0)
        actual = design(SPEC, sample_time=T, computation_delay=delay).to_dict()["discrete"]["actual"]
        robust, response, load = actual["robustness"], actual["response"], actual["disturbance"]
        pairs = [
            (row["sampled_stable"], actual["stable"]),
            (row["sampled_phase_margin_deg"], robust["phase_margin_deg"]),
            (row["sampled_gain_margin"], robust["gain_margin"]),
            (row["sampled_ms"], robust["ms"]),
            (row["sampled_mt"], robust["mt"]),
            (row["sampled_delay_margin_s"], robust["delay_margin_s"]),
            (row["sampled_delay_margin_samples"], robust["delay_margin_samples"]),
            (row["sampled_load_rise_time_s"], response["load"]["rise_time_s"]),
            (row["sampled_load_settling_time_s"], response["load"]["settling_time_s"]),
            (row["sampled_load_overshoot_pct"], response["load"]["overshoot_pct"]),
            (row["sampled_drive_rise_time_s"], response["drive"]["rise_time_s"]),
            (row["sampled_load_step_peak_rad_s"], load["load"]["peak_deviation"]),
            (row["sampled_load_step_recovery_time_s"], load["load"]["recovery_time_s"]),
            (row["sampled_load_step_drive_peak_rad_s"], load["drive"]["peak_deviation"]),
        ]
        for got, wanted in pairs:
            assert got == pytest.approx(wanted, rel=1e-12), (T, pairs.index((got, wanted)))


def _held_step(a: np.ndarray, b: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^(A tau), int_0^tau e^(A s) ds B) by one expm of the augmented matrix."""
    n, m = a.shape[0], b.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a * tau, b * tau
    e = expm(big)
    return e[:n, :n], e[:n, n:]


def _drive(plant) -> tuple[np.ndarray, np.ndarray]:
    """States w_m, w_l, theta, T_m (lag); inputs: the held torque command, the load torque."""
    jm, jl, ks, cs, bl, lag = plant.Jm, plant.Jl, plant.Ks, plant.cs, plant.bl, plant.torque_lag_s
    a = np.array(
        [
            [-cs / jm, cs / jm, -ks / jm, 1 / jm],
            [cs / jl, -(cs + bl) / jl, ks / jl, 0],
            [1, -1, 0, 0],
            [0, 0, 0, -1 / lag],
        ]
    )
    b = np.array([[0, 0], [0, -1 / jl], [0, 0], [1 / lag, 0]])
    return a, b


def _modified_z(plant, T: float, computation_delay: int):
    """P(z) z^-N from the held command to the measured speed y_k = w_m(kT - d), d = (m + phi) T:
    w_m(kT - d) = w_m((k - m - 1) T + (1 - phi) T) = c e^(A(1-phi)T) x_(k-m-1) + c G_(1-phi) u_(k-m-1)
    (for phi = 0, the sample x_(k-m) itself); returned as a function of z."""
    a, b = _drive(plant)
    ratio = plant.delay_s / T
    m = math.floor(ratio + 1e-9)
    phi = ratio - m if ratio - m > 1e-9 else 0.0
    full, gamma = _held_step(a, b[:, :1], T)
    c = np.eye(4)[0]
    if phi == 0:
        c_p, d_p, shift = c, 0.0, m
    else:
        part, part_gamma = _held_step(a, b[:, :1], (1 - phi) * T)
        c_p, d_p, shift = c @ part, float(c @ part_gamma[:, 0]), m + 1

    def plant_z(z: np.ndarray) -> np.ndarray:
        x = np.array([np.linalg.solve(zk * np.eye(4) - full, gamma[:, 0]) for zk in z])
        return (x @ c_p + d_p) * z ** (-(shift + computation_delay))

    return plant_z


def _tustin_feedback(g, T: float):
    """C_y(z): the feedback part (Kd s^2 + Kp s + Ki)/(s (Td s + 1)) with s = (2/T)(z - 1)/(z + 1)."""

    def c_z(z: np.ndarray) -> np.ndarray:
        s = 2 / T * (z - 1) / (z + 1)
        return (g.Kd * s**2 + g.Kp * s + g.Ki) / (s * (g.Td * s + 1))

    return c_z


def _sampled_margins(plant, g, T: float, computation_delay: int) -> dict:
    """Phase margin (at the |L| = 1 crossing closest to -180 deg), gain margin (the first -180 deg
    crossing above 1/|L| > 1) and Ms of L(e^(jwT)) on a grid to the Nyquist frequency, crossings by brentq."""
    plant_z, c_z = _modified_z(plant, T, computation_delay), _tustin_feedback(g, T)

    def loop(w):
        z = np.exp(1j * np.atleast_1d(w) * T)
        return c_z(z) * plant_z(z)

    w = np.geomspace(1.0, math.pi / T * (1 - 1e-9), 20_000)
    values = loop(w)
    gain = np.abs(values) - 1
    changes = np.nonzero(np.diff(np.sign(gain)))[0]
    crossings = [brentq(lambda x: abs(loop(x)[0]) - 1, w[k], w[k + 1], xtol=1e-14) for k in changes]
    pms = [(math.degrees(np.angle(loop(x)[0])) % 360) - 180 for x in crossings]
    phase = np.unwrap(np.angle(values))
    level = np.floor((phase + math.pi) / (2 * math.pi))
    gms = []
    for k in np.nonzero(np.diff(level))[0]:
        target = (2 * max(level[k], level[k + 1]) - 1) * math.pi
        x = brentq(lambda v: _phase_near(loop, v, phase[k]) - target, w[k], w[k + 1], xtol=1e-14)  # noqa: B023
        gms.append(1 / abs(loop(x)[0]))
    peak = int(np.argmax(1 / np.abs(1 + values)))
    polished = minimize_scalar(
        lambda v: -1 / abs(1 + loop(v)[0]),
        bounds=(w[peak - 1], w[peak + 1]),
        method="bounded",
        options={"xatol": 1e-12 * w[peak]},
    )
    pm = min(pms, key=abs)
    return {
        "phase_margin_deg": pm,
        "gain_margin": min(gm for gm in gms if gm > 1),
        "ms": -float(polished.fun),
        "delay_margin_s": min(math.radians(p % 360) / x for p, x in zip(pms, crossings)),
    }


def _phase_near(loop, v: float, reference: float) -> float:
    """The angle of L(v) taken within pi of `reference` (the unwrapped phase at the bracket's start)."""
    angle = float(np.angle(loop(v)[0]))
    return angle + 2 * math.pi * round((reference - angle) / (2 * math.pi))


def _sampled_load_step(plant, g, T: float, computation_delay: int, load: float, samples: int) -> np.ndarray:
    """States (samples, 4) of the load step, r = 0, sample by sample: x_(k+1) = Phi x_k + G_u v_k + G_L T_L,
    y_k = w_m(kT - d) from the state m + 1 samples back and the fraction (1 - phi) T of a sample
    (0 before t = 0), the Tustin feedback part as its difference equation, v_k = u_(k-N)."""
    a, b = _drive(plant)
    ratio = plant.delay_s / T
    m = math.floor(ratio + 1e-9)
    phi = ratio - m if ratio - m > 1e-9 else 0.0
    full, gamma = _held_step(a, b, T)
    part, part_gamma = _held_step(a, b, (1 - phi) * T)
    q = 2 / T
    # (z + 1)^2 C_y: numerator and denominator in powers z^2, z, 1
    num = g.Kd * q**2 * np.array([1, -2, 1]) + g.Kp * q * np.array([1, 0, -1]) + g.Ki * np.array([1, 2, 1])
    den = g.Td * q**2 * np.array([1, -2, 1]) + q * np.array([1, 0, -1])
    x = np.zeros((samples, 4))
    y, u = np.zeros(samples), np.zeros(samples)
    for k in range(samples):
        if phi == 0:
            y[k] = x[k - m, 0] if k >= m else 0.0
        elif k >= m + 1:
            j = k - m - 1
            applied = u[j - computation_delay] if j >= computation_delay else 0.0
            y[k] = (part @ x[j])[0] + (part_gamma @ np.array([applied, load]))[0]
        past_y = [y[k - i] if k >= i else 0.0 for i in (1, 2)]
        past_u = [u[k - i] if k >= i else 0.0 for i in (1, 2)]
        u[k] = (
            -(num[0] * y[k] + num[1] * past_y[0] + num[2] * past_y[1] + den[1] * past_u[0] + den[2] * past_u[1])
            / den[0]
        )
        applied = u[k - computation_delay] if k >= computation_delay else 0.0
        if k + 1 < samples:
            x[k + 1] = full @ x[k] + gamma @ np.array([applied, load])
    return x


def test_a_varied_sampled_row_against_the_modified_z_transform():
    """A varied drive (Jl -20 %, delay +50 %: 0.3 ms, 2 samples of 0.15 ms exactly; and delay -50 %:
    0.1 ms, 2/3 of a sample) sampled every 0.15 ms with a computation delay of 1: the row's sampled
    margins and delay margin against the modified z-transform above, and its load step's peak motor
    torque and load-speed peak against the sample-by-sample run of the same model."""
    data = vary(
        SPEC,
        params={"Jl": (-0.2, -0.2), "delay_s": (-0.5, 0.5)},
        points=2,
        sample_time=ODD_SAMPLE_TIME,
        computation_delay=1,
    ).to_dict()
    assert data["sampled"] == {
        "controller": "tustin (as cdm export writes it)",
        "sample_time_s": ODD_SAMPLE_TIME,
        "computation_delay_samples": 1,
    }
    g = design(SPEC).design.physical_gains
    setup = vary_plan(SPEC, params={"Jl": (-0.2, -0.2), "delay_s": (-0.5, 0.5)}, points=2)
    plants = [row.plant for row in setup.block(0)]
    for row, plant in zip(data["rows"][-2:], plants[-2:]):
        assert row["sampled_stable"] is True
        wanted = _sampled_margins(plant, g, ODD_SAMPLE_TIME, 1)
        for key in ("phase_margin_deg", "gain_margin", "ms", "delay_margin_s"):
            assert row[f"sampled_{key}"] == pytest.approx(wanted[key], rel=1e-6), (row["delay_s"], key)
        states = _sampled_load_step(plant, g, ODD_SAMPLE_TIME, 1, 0.5, 4000)  # 0.6 s: 6 recoveries
        assert row["sampled_load_step_torque_peak_nm"] == pytest.approx(np.max(np.abs(states[:, 3])), rel=1e-9)
        samples_peak = float(np.max(np.abs(states[:, 1])))
        assert samples_peak <= row["sampled_load_step_peak_rad_s"] <= samples_peak * (1 + 1e-3)
        # the sampled loop has less phase than the continuous one on the same drive
        assert row["sampled_phase_margin_deg"] < row["as_built_phase_margin_deg"]


def _vary_cli(*args: str):
    return runner.invoke(app, ["vary", SPEC, "--param", "Jl=-20%:+20%", "-n", "3", *args])


@pytest.mark.parametrize(
    "args, words",
    [
        (["--computation-delay", "1"], "--computation-delay applies to the sampled loop"),
        (["--sample-time", "1e-4", "--method", "zoh"], "--method zoh: the sampled rows of vary run the Tustin"),
        (["--sample-time", "-1"], "the sample time must be positive and finite"),
        (["--sample-time", "1e-4", "--computation-delay", "-1"], "computation-delay"),
    ],
)
def test_bad_sampling_options_exit_2(args, words):
    result = _vary_cli(*args)
    assert result.exit_code == 2, result.output
    assert words in result.output


def test_sampling_options_on_a_loop_spec_exit_2():
    args = ["vary", str(SPECS / "acc-benchmark-loop.yaml"), "--param", "k", "-n", "3", "--sample-time", "1e-3"]
    result = runner.invoke(app, args)
    assert result.exit_code == 2 and "apply to a design spec's drive" in result.output


def test_an_unstable_sampled_loop_exits_1_though_the_continuous_loops_meet_the_spec():
    """Every drive meets the spec continuously (exit 0); sampled every 1.5 ms, its sampled loop is
    unstable on every drive (GUIDE: an unstable sampled loop is exit 1), counted in the summary."""
    assert _vary_cli("-f", "json").exit_code == 0
    result = _vary_cli("--sample-time", "1.5e-3", "-f", "json")
    assert result.exit_code == 1
    data = json.loads(result.stdout)
    assert data["summary"]["unstable_sampled"] == 3 and data["summary"]["met"] == 0
    assert all(r["sampled_stable"] is False and r["failed"] == "sampled unstable" for r in data["rows"])
    assert all(r["sampled_phase_margin_deg"] is None for r in data["rows"])  # no margins of an unstable loop


def test_too_many_samples_of_delay_refuse_the_nominal_drive_exit_3_and_a_varied_row_is_not_met():
    """The sampled margins are exact up to 20 samples of delay (core.drive.sampled_loop): at 10 us the
    nominal drive's 0.2 ms and one sample of computation are 21, and vary refuses as design does (exit 3);
    at 12 us the nominal drive has 18, the drive with 50 % more delay 26: that row is not met, and says why."""
    refused = runner.invoke(app, ["vary", SPEC, "--param", "Jl", "-n", "3", "--sample-time", "1e-5"])
    assert refused.exit_code == 3 and "21 samples" in refused.output
    assert runner.invoke(app, ["design", SPEC, "--sample-time", "1e-5"]).exit_code == 3
    result = runner.invoke(
        app, ["vary", SPEC, "--param", "delay_s=-50%:+50%", "-n", "3", "--sample-time", "1.2e-5", "-f", "json"]
    )
    assert result.exit_code == 1
    data = json.loads(result.stdout)
    assert [r["failed"].startswith("sampled not computed: ") for r in data["rows"]] == [False, False, True]
    assert "26 samples" in data["rows"][2]["failed"] and data["rows"][2]["sampled_stable"] is None
    assert data["summary"]["sampled_not_computed"] == 1 and data["summary"]["met"] == 2


def test_the_blocks_carry_the_sampled_loop_bit_for_bit():
    """vary_blocks gives the rows of vary, sampled figures included (each block a pure function of the plan)."""
    from cdm_cli.api.drive import vary_blocks
    from cdm_cli.report.drive import vary_row_to_dict

    options = {"params": {"Jl": ("normal", 0.1)}, "samples": 5, "seed": 4, "sample_time": SAMPLE_TIME}
    report = vary(SPEC, **options)
    blocks = [row for block in vary_blocks(SPEC, **options) for row in block]
    plan = report.setup.plan
    assert [vary_row_to_dict(r, ["Jl"], False, plan) for r in blocks] == [
        vary_row_to_dict(r, ["Jl"], False, plan) for r in report.rows
    ]
    assert all(r.sampled is not None and r.sampled.stable for r in report.rows)
