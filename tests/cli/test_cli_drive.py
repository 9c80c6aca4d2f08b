"""The drive as built on the command line: the measured spec, `actual`, `disturbance`, `cdm simulate`.

Reference values: the measured form's closed form q = (w_a/w_r)^2, Jl = Jm (1/q - 1),
Ks = Jl w_a^2 (eqs. 10, 12); linearity (the load-step figures scale with the step);
the PI gains kp = 2 alpha J, ki = alpha^2 J, kt = alpha J; the trace of a linear run
against the exact delay-free response (core.response, partial fractions).
"""

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.api._shared import design_of
from cdm_cli.cli import app

SPECS = Path(__file__).resolve().parents[2] / "specs"
runner = CliRunner()

JM, WA, WR = 4.016e-3, 115.86, 152.27


def _write(tmp_path, text, name="spec.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _json(*args):
    result = runner.invoke(app, list(args))
    return result, (json.loads(result.stdout) if result.stdout.strip().startswith("{") else None)


def test_measured_form_derives_the_physical_plant(tmp_path):
    q = (WA / WR) ** 2
    jl = JM * (1 / q - 1)
    expected = {"Jm": JM, "Jl": jl, "Ks": jl * WA**2}
    forms = {
        "rad": f"plant:\n  Jm: {JM}\n  omega_a: {WA}\n  omega_r: {WR}\n",
        "hz": f"plant:\n  Jm: {JM}\n  f_a_hz: {WA / (2 * math.pi)!r}\n  f_r_hz: {WR / (2 * math.pi)!r}\n",
        "J": f"plant:\n  J: {JM / q!r}\n  omega_a: {WA}\n  omega_r: {WR}\n",
    }
    for name, text in forms.items():
        result, data = _json("design", str(_write(tmp_path, text, f"{name}.yaml")), "-f", "json")
        assert data is not None, result.output
        assert data["plant"]["form"] == "measured"
        assert data["plant"]["physical"] == pytest.approx(expected, rel=1e-12)
        assert data["plant"]["q"] == pytest.approx(q, rel=1e-12)
        assert data["plant"]["omega_a"] == pytest.approx(WA, rel=1e-12)
        assert data["plant"]["omega_r"] == pytest.approx(WR, rel=1e-12)
        assert "actual" not in data  # no damping, lag or delay: the ideal plant


@pytest.mark.parametrize(
    "plant, words",
    [
        (f"Jm: {JM}\n  Jl: 2.4e-3\n  omega_a: {WA}\n  omega_r: {WR}", "derives Jl and Ks"),
        (f"Jm: {JM}\n  J: 0.007\n  omega_a: {WA}\n  omega_r: {WR}", "exactly one of Jm and J"),
        (f"Jm: {JM}\n  omega_a: {WA}\n  f_r_hz: 24.2", "omega_a and omega_r"),
        (f"Jm: {JM}\n  omega_a: {WR}\n  omega_r: {WA}", "must lie below the resonance"),
        (f"q: 0.5\n  omega_a: {WA}\n  omega_r: {WR}", "give either q alone"),
    ],
)
def test_inconsistent_forms_exit_2_with_the_line(tmp_path, plant, words):
    spec = _write(tmp_path, f"name: x\nplant:\n  {plant}\n")
    result = runner.invoke(app, ["design", str(spec)])
    assert result.exit_code == 2
    assert f"{spec}:3:3: plant: " in result.output and words in result.output


def test_sections_reject_unknown_and_negative_values(tmp_path):
    spec = _write(tmp_path, "plant:\n  q: 0.5\nsensor:\n  delay_s: -1\nactuator:\n  torque_lagg: 1\n")
    result = runner.invoke(app, ["design", str(spec)])
    assert result.exit_code == 2
    assert f"{spec}:4:12: sensor.delay_s:" in result.output
    assert "did you mean 'torque_lag_s'" in result.output


def test_design_reports_actual_beside_ideal_and_keeps_the_ideal_gains(tmp_path):
    result, measured = _json("design", str(SPECS / "measured-drive.yaml"), "-f", "json")
    assert result.exit_code == 0, result.output
    ideal_spec = _write(tmp_path, f"plant:\n  Jm: {JM}\n  omega_a: {WA}\n  omega_r: {WR}\n")
    _, ideal = _json("design", str(ideal_spec), "-f", "json")
    assert measured["gains"] == ideal["gains"]  # the paper's design for the ideal plant
    actual = measured["actual"]
    assert actual["plant"] == {"cs": 0.05, "bl": 0.0, "torque_lag_s": 5e-4, "delay_s": 2e-4}
    assert actual["method"] == "fixed step" and actual["step_s"] > 0
    assert actual["robustness"]["stable"] is True
    for key in ("phase_margin_deg", "gain_margin", "ms", "mt"):
        assert actual["robustness"][key] is not None
    # Lag and delay cost phase: less margin, larger peaks than on the ideal plant.
    assert actual["robustness"]["phase_margin_deg"] < measured["robustness"]["phase_margin_deg"]
    assert actual["robustness"]["ms"] > measured["robustness"]["ms"]
    for output in ("load", "drive"):
        assert set(actual["response"][output]) >= {"rise_time_s", "settling_time_s", "overshoot_pct"}


def test_disturbance_scales_with_the_load_step_and_names_its_plant(tmp_path):
    base = f"plant:\n  Jm: {JM}\n  omega_a: {WA}\n  omega_r: {WR}\n  cs: 0.05\n"
    _, one = _json("design", str(_write(tmp_path, base + "disturbance:\n  load_torque: 1.0\n", "a.yaml")), "-f", "json")
    _, half = _json(
        "design", str(_write(tmp_path, base + "disturbance:\n  load_torque: -0.5\n", "b.yaml")), "-f", "json"
    )
    assert one["disturbance"]["plant"] == "actual"
    for output in ("load", "drive"):
        a, b = one["disturbance"][output], half["disturbance"][output]
        assert b["peak_deviation"] == pytest.approx(0.5 * a["peak_deviation"], rel=1e-9)
        assert b["iae"] == pytest.approx(0.5 * a["iae"], rel=1e-9)
        assert b["peak_time_s"] == pytest.approx(a["peak_time_s"], rel=1e-6)
        assert b["recovery_time_s"] == pytest.approx(a["recovery_time_s"], rel=1e-9)
    _, ideal = _json("design", str(SPECS / "benchmark-drive.yaml"), "-f", "json")
    assert ideal["disturbance"]["plant"] == "ideal" and ideal["disturbance"]["load_torque"] == 1.0
    assert "actual" not in ideal


def test_simulate_json_linear_run_is_the_exact_response(tmp_path):
    """No limit, no delay: the simulated load speed equals the exact closed-loop step response."""
    from cdm_cli.core.drive.as_built_loop import SpeedController, closed_loop
    from cdm_cli.core.response import StepResponse
    from cdm_cli.spec import load_design_spec

    spec = _write(
        tmp_path,
        f"plant:\n  Jm: {JM}\n  omega_a: {WA}\n  omega_r: {WR}\n  cs: 0.05\nactuator:\n  torque_lag_s: 5.0e-4\n",
    )
    result, data = _json("simulate", str(spec), "--reference", "3", "--duration", "0.2", "--step", "1e-4", "-f", "json")
    assert result.exit_code == 0, result.output
    trace = data["trace"]
    assert len(trace["t"]) == 2001 and trace["t"][1] == pytest.approx(1e-4)
    loaded = load_design_spec(spec)
    design, _ = design_of(loaded)
    loop = closed_loop(loaded.to_drive(), SpeedController.from_gains(design.physical_gains))
    exact = 3.0 * StepResponse(loop.reference["load"], loop.characteristic)(np.array(trace["t"]))
    np.testing.assert_allclose(trace["load_speed"], exact, atol=1e-9 * 3.0)
    assert data["metrics"]["saturated"] is False and "disturbance" not in data["metrics"]
    assert data["metrics"]["motor_torque_peak"] == pytest.approx(max(abs(v) for v in trace["motor_torque"]))


def test_simulate_load_step_and_torque_limit(tmp_path):
    result, data = _json("simulate", str(SPECS / "measured-drive.yaml"), "--reference", "100", "-f", "json")
    assert result.exit_code == 0, result.output
    m, s = data["metrics"], data["scenario"]
    assert s["torque_max"] == 5.0 and s["load_torque"] == 0.5 and s["anti_windup"] == "clamp"
    assert m["saturated"] is True and m["motor_torque_peak"] == pytest.approx(5.0)
    assert max(abs(v) for v in data["trace"]["motor_torque"]) <= 5.0
    # The load step comes after the reference has settled: its deviation is that of the
    # design's linear load-step figure (the drive does not saturate on 0.5 N m).
    _, design = _json("design", str(SPECS / "measured-drive.yaml"), "-f", "json")
    for output in ("load", "drive"):
        assert m["disturbance"][output]["peak_deviation"] == pytest.approx(
            design["disturbance"][output]["peak_deviation"], rel=1e-3
        )


def test_simulate_csv_is_the_trace(tmp_path):
    result = runner.invoke(app, ["simulate", str(SPECS / "measured-drive.yaml"), "--duration", "0.05", "-f", "csv"])
    assert result.exit_code == 0, result.output
    rows = list(csv.reader(io.StringIO(result.stdout)))
    assert rows[0] == ["t", "reference", "motor_speed", "load_speed", "motor_torque", "shaft_torque"]
    _, data = _json("simulate", str(SPECS / "measured-drive.yaml"), "--duration", "0.05", "-f", "json")
    assert len(rows) - 1 == len(data["trace"]["t"])
    np.testing.assert_allclose([float(r[3]) for r in rows[1:]], data["trace"]["load_speed"], rtol=1e-15)


def test_simulate_pi_baseline_gains(tmp_path):
    result, data = _json(
        "simulate",
        str(SPECS / "measured-drive.yaml"),
        "--baseline",
        "pi",
        "--alpha",
        "40",
        "--duration",
        "0.3",
        "-f",
        "json",
    )
    assert result.exit_code == 0, result.output
    J = data["plant"]["Jm"] + data["plant"]["Jl"]
    assert data["baseline"]["gains"] == pytest.approx({"kp": 80 * J, "ki": 1600 * J, "kt": 40 * J, "alpha": 40.0})
    assert len(data["baseline"]["trace"]["t"]) == len(data["trace"]["t"])


@pytest.mark.parametrize(
    "args, words",
    [
        (["--step", "3e-5"], "whole number of steps"),
        (["--alpha", "40"], "--baseline pi"),
        (["--duration", "-1"], "positive"),
        (["--duration", "1000", "--step", "1e-5"], "above the limit"),
    ],
)
def test_simulate_bad_options_exit_2(args, words):
    result = runner.invoke(app, ["simulate", str(SPECS / "measured-drive.yaml"), *args])
    assert result.exit_code == 2 and words in result.output


def test_simulate_plot_draws_the_trace(tmp_path, monkeypatch):
    import cdm_cli.plots.drive as plots_drive

    drawn = {}

    def capture(figure, path):
        # the speeds and torques panels; the zoom on the load step below them repeats their labels
        drawn["lines"] = {line.get_label(): line.get_ydata() for axis in figure.axes[:2] for line in axis.get_lines()}
        Path(path).write_bytes(b"\x89PNG")

    monkeypatch.setattr(plots_drive, "_save", capture)
    picture = tmp_path / "run.png"
    out = tmp_path / "run.json"
    result = runner.invoke(
        app,
        [
            "simulate",
            str(SPECS / "measured-drive.yaml"),
            "--duration",
            "0.05",
            "--plot",
            str(picture),
            "-f",
            "json",
            "-o",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    np.testing.assert_array_equal(drawn["lines"]["m-ipd: load speed"], data["trace"]["load_speed"])
    np.testing.assert_array_equal(drawn["lines"]["m-ipd: shaft torque"], data["trace"]["shaft_torque"])
    assert picture.exists()


def test_i_pd_with_a_delay_is_refused_with_exit_3(tmp_path):
    spec = _write(
        tmp_path, "plant:\n  Jm: 4.016e-3\n  Jl: 2.4e-3\n  Ks: 39.2\ncontroller: i-pd\nsensor:\n  delay_s: 1.0e-4\n"
    )
    result = runner.invoke(app, ["simulate", str(spec)])
    assert result.exit_code == 3 and "pure derivative" in result.output


def test_sweep_q_disturbance_column_against_the_exact_figure():
    """Each row's peak against load_step_figures (partial fractions, golden-section peak) on
    that row's normalized plant, and in rad/s for a physical sweep."""
    from cdm_cli.core.drive.as_built import DrivePlant
    from cdm_cli.core.drive.as_built_loop import SpeedController
    from cdm_cli.core.drive.as_built_response import load_step_figures
    from cdm_cli.core.drive.twomass import TwoMassPlant, design_mipd

    _, data = _json("sweep-q", "--from", "0.3", "--to", "0.9", "-n", "4", "-f", "json")
    for row in data["rows"]:
        q = row["q"]
        design = design_mipd(TwoMassPlant.from_q(q))
        exact = load_step_figures(DrivePlant(q, 1 - q, 1 - q), SpeedController.from_gains(design.physical_gains), 1.0)
        assert row["load_disturbance_peak"] == pytest.approx(exact["load"].peak_deviation, rel=1e-7)
    _, data = _json(
        "sweep-q",
        str(SPECS / "benchmark-drive.yaml"),
        "--param",
        "Jl",
        "--from",
        "1e-3",
        "--to",
        "4e-3",
        "-n",
        "3",
        "-f",
        "json",
    )
    for row in data["rows"]:
        plant = TwoMassPlant(4.016e-3, row["Jl"], 39.2)
        design = design_mipd(plant)
        exact = load_step_figures(
            DrivePlant(plant.Jm, plant.Jl, plant.Ks), SpeedController.from_gains(design.physical_gains), 1.0
        )
        assert row["load_disturbance_peak_rad_s"] == pytest.approx(exact["load"].peak_deviation, rel=1e-7)


def test_vary_disturbance_column_at_the_nominal_plant_is_the_design_figure():
    _, design = _json("design", str(SPECS / "measured-drive.yaml"), "-f", "json")
    result, data = _json_list("vary", str(SPECS / "measured-drive.yaml"), "--param", "Ks", "-n", "3", "-f", "json")
    assert result.exit_code in (0, 1), result.output
    nominal = [r for r in data["rows"] if r["Ks_change_pct"] == 0][0]
    # the same simulation, fixed step and metrics as cdm design's, on the same drive
    assert nominal["as_built_load_step_peak_rad_s"] == pytest.approx(
        design["disturbance"]["load"]["peak_deviation"], rel=1e-9
    )
    for key in ("phase_margin_deg", "gain_margin", "ms", "mt"):
        assert nominal[f"as_built_{key}"] == pytest.approx(design["actual"]["robustness"][key], rel=1e-9)
        assert nominal[f"ideal_{key}"] == pytest.approx(design["robustness"][key], rel=1e-9)
    for key in ("rise_time_s", "settling_time_s", "overshoot_pct"):
        assert nominal[f"as_built_load_{key}"] == pytest.approx(design["actual"]["response"]["load"][key], rel=1e-9)
        assert nominal[f"ideal_load_{key}"] == pytest.approx(design["response"]["load"][key], rel=1e-9, abs=1e-12)


def _json_list(*args):
    result = runner.invoke(app, list(args))
    return result, json.loads(result.stdout)


def test_i_pd_with_a_delay_gets_exact_margins_and_no_time_responses(tmp_path):
    base = "plant:\n  Jm: 4.016e-3\n  Jl: 2.4e-3\n  Ks: 39.2\ncontroller: i-pd\nsensor:\n  delay_s: 1.0e-4\n"
    result = runner.invoke(app, ["design", str(_write(tmp_path, base, "neutral.yaml"))])
    assert result.exit_code == 3 and "neutral type" in result.output  # biproper loop with a delay
    spec = _write(tmp_path, base + "actuator:\n  torque_lag_s: 2.0e-4\n")
    result, data = _json("design", str(spec), "-f", "json")
    assert data is not None, result.output
    assert data["actual"]["robustness"]["stable"] is True
    assert data["actual"]["response"]["load"]["rise_time_s"] is None
    assert data["disturbance"] is None
    assert any("not simulated" in w for w in data["warnings"])


@pytest.mark.parametrize(
    "plant",
    ["Jm: 1.0\n  omega_a: 1.0e-200\n  omega_r: 1.0e+200", "J: 1.0e+300\n  omega_a: 1.0e+200\n  omega_r: 2.0e+200"],
)
def test_measured_form_out_of_floating_point_is_a_spec_error(tmp_path, plant):
    result = runner.invoke(app, ["design", str(_write(tmp_path, f"plant:\n  {plant}\n"))])
    assert result.exit_code == 2 and "outside floating point" in result.output


def test_simulate_csv_with_the_baseline_has_its_columns():
    args = ["simulate", str(SPECS / "measured-drive.yaml"), "--duration", "0.05", "--baseline", "pi", "--alpha", "45"]
    result = runner.invoke(app, args + ["-f", "csv"])
    assert result.exit_code == 0, result.output
    rows = list(csv.reader(io.StringIO(result.stdout)))
    assert rows[0][6:] == ["pi_motor_speed", "pi_load_speed", "pi_motor_torque", "pi_shaft_torque"]
    _, data = _json(*args, "-f", "json")
    np.testing.assert_allclose([float(r[7]) for r in rows[1:]], data["baseline"]["trace"]["load_speed"], rtol=1e-15)


def test_requirements_are_checked_on_the_drive_as_built(tmp_path):
    """specs/measured-drive.yaml with a 22 deg phase margin required: the ideal loop has 23.85 deg,
    the drive as built less. Reference: L(jw) = C(jw) G(jw) e^{-jwT_d}/(jw T + 1), with G from the
    mechanics written here as a state-space model (wm over Tm) and C = (Kd s^2 + Kp s + Ki)/(s (Td s + 1))
    from the report's gains; its |L| = 1 crossing by a dense grid and bisection."""
    spec = tmp_path / "required.yaml"
    spec.write_text((SPECS / "measured-drive.yaml").read_text() + "requirements:\n  phase_margin_min_deg: 22\n")
    result = runner.invoke(app, ["design", str(spec), "-f", "json"])
    data = json.loads(result.stdout)
    jm, jl, ks = (data["plant"]["physical"][k] for k in ("Jm", "Jl", "Ks"))
    cs, lag, delay = 0.05, 5e-4, 2e-4
    g = data["gains"]["physical"]
    a = np.array([[-cs / jm, cs / jm, -ks / jm], [cs / jl, -cs / jl, ks / jl], [1.0, -1.0, 0.0]])

    def loop(w):
        s = 1j * w
        plant = np.linalg.solve(s * np.eye(3) - a, np.array([1.0 / jm, 0.0, 0.0]))[0]
        controller = (g["Kd"] * s**2 + g["Kp"] * s + g["Ki"]) / (s * (g["Td"] * s + 1))
        return controller * plant * np.exp(-s * delay) / (s * lag + 1)

    w = np.geomspace(10.0, 5000.0, 20001)
    magnitude = np.array([abs(loop(x)) for x in w])
    k = int(np.nonzero((magnitude[:-1] - 1) * (magnitude[1:] - 1) <= 0)[0][-1])
    lo, hi = w[k], w[k + 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if (abs(loop(mid)) - 1) * (abs(loop(lo)) - 1) > 0 else (lo, mid)
    pm = 180.0 + math.degrees(np.angle(loop(lo)))
    assert data["actual"]["robustness"]["phase_margin_deg"] == pytest.approx(pm, abs=1e-6)
    assert pm < 22.0 < data["robustness"]["phase_margin_deg"]
    (ideal,) = data["requirements"]
    (actual,) = data["actual"]["requirements"]
    assert ideal["met"] and not actual["met"] and actual["value"] == pytest.approx(pm, abs=1e-6)
    assert result.exit_code == 1 and data["all_met"] is False


def test_an_unstable_baseline_or_a_torque_limit_below_the_load_exits_1():
    """--alpha 1e6: kp = 2 alpha J puts the PI's crossover near 2e6 rad/s, where the 0.2 ms delay
    alone lags the phase by some 400 rad: the baseline is unstable (without the torque limit its
    simulated load speed runs far beyond the reference; with it, the limited command holds it in a
    bounded oscillation), so the run is not usable. A 0.1 N m torque limit cannot hold a
    0.5 N m load: the speed runs away. Both exit 1, naming the reason; the default PI is stable."""
    result = runner.invoke(
        app,
        [
            "simulate",
            str(SPECS / "measured-drive.yaml"),
            "--alpha",
            "1e6",
            "--no-limit",
            "--baseline",
            "pi",
            "--duration",
            "0.002",
            "-f",
            "json",
        ],
    )
    data = json.loads(result.stdout)
    assert result.exit_code == 1 and "the PI baseline (alpha = 1e+06 rad/s) is unstable" in result.stderr
    assert data["baseline"]["stable"] is False and data["stable"] is True
    assert max(abs(v) for v in data["baseline"]["trace"]["load_speed"]) > 10 * abs(data["trace"]["reference"][-1])
    held = runner.invoke(app, ["simulate", str(SPECS / "measured-drive.yaml"), "--torque-max", "0.1"])
    assert held.exit_code == 1 and "cannot hold the load" in held.stderr
    default = runner.invoke(
        app, ["simulate", str(SPECS / "measured-drive.yaml"), "--baseline", "pi", "--no-limit", "-f", "json"]
    )
    assert default.exit_code == 0 and json.loads(default.stdout)["baseline"]["stable"] is True


def test_simulate_labels_a_normalized_spec_normalized():
    """specs/paper-q08.yaml gives only q: the model (13) has no units, so the simulated rise time
    (which equals cdm design's normalized load rise time, a separate exact computation) is labelled
    normalized time, never seconds. The design misses the spec's phase margin of 30 deg, which
    simulate checks on the loop as built: exit 1."""
    table = runner.invoke(app, ["simulate", str(SPECS / "paper-q08.yaml")])
    assert table.exit_code == 1 and "phase_margin_min_deg" in table.output
    assert "load: rise 10-90 %, normalized time" in table.stdout and "rise 10-90 %, s " not in table.stdout
    data = json.loads(runner.invoke(app, ["simulate", str(SPECS / "paper-q08.yaml"), "-f", "json"]).stdout)
    design = json.loads(runner.invoke(app, ["design", str(SPECS / "paper-q08.yaml"), "-f", "json"]).stdout)
    assert data["plant"]["time_unit"] == "normalized"
    assert data["metrics"]["load"]["rise_time_s"] == pytest.approx(design["response"]["load"]["rise_time_s"], rel=1e-3)
