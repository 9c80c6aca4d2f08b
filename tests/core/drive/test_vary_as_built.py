"""cdm vary on the drive as built: the batched rows against one-plant functions, against a state-space
model of the damped drive with torque lag and the exact delay written here, grids, Monte-Carlo
seeding, blocks, the summary, the exit codes and the refusals of tests/data/bad-vary/."""

import dataclasses
import json
import shlex
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.api.drive import vary, vary_blocks, vary_plan
from cdm_cli.cli import app
from cdm_cli.core.drive.as_built import DrivePlant
from cdm_cli.core.drive.as_built_loop import SpeedController
from cdm_cli.core.drive.as_built_response import assess_actual, load_step_figures
from cdm_cli.core.drive.as_built_rows import as_built_rows

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[3]
DATA = ROOT / "tests" / "data"
SPEC = str(ROOT / "specs" / "measured-drive.yaml")


@pytest.fixture(scope="module")
def nominal():
    setup = vary_plan(SPEC, params={"Jl": (0.0, 0.0)}, points=1)
    return setup.plan.nominal.drive({}), setup.plan.controller


# -- an independent model: state space of the damped drive with the lag, the delay exact ----------
def state_space_loop(plant: DrivePlant, c: SpeedController, w: np.ndarray) -> np.ndarray:
    """L(jw) = C_y(jw) P(jw) e^{-jw T_m}: P from states (theta, w_m, w_l, torque) of
        Jm w_m' = tau - Ks theta - cs (w_m - w_l),  Jl w_l' = Ks theta + cs (w_m - w_l) - bl w_l,
        theta' = w_m - w_l,  T tau' = u - tau,
    and C_y = (kd s^2 + kp s + ki) / (s (Td s + 1)), the feedback part of the controller."""
    Jm, Jl, Ks, cs, bl, T = plant.Jm, plant.Jl, plant.Ks, plant.cs, plant.bl, plant.torque_lag_s
    A = np.array(
        [
            [0.0, 1.0, -1.0, 0.0],
            [-Ks / Jm, -cs / Jm, cs / Jm, 1.0 / Jm],
            [Ks / Jl, cs / Jl, -(cs + bl) / Jl, 0.0],
            [0.0, 0.0, 0.0, -1.0 / T],
        ]
    )
    B = np.array([0.0, 0.0, 0.0, 1.0 / T])
    s = 1j * w
    P = np.linalg.solve(s[:, None, None] * np.eye(4) - A, np.broadcast_to(B, (s.size, 4))[..., None])[:, 1, 0]
    Cy = (c.kd * s**2 + c.kp * s + c.ki) / (s * (c.Td * s + 1.0))
    return Cy * P * np.exp(-s * plant.delay_s)


def grid_margins(plant, c):
    """PM at the |L| = 1 crossing nearest -180 deg, GM at the first phase crossing past it, Ms and Mt:
    sign changes on a fine logarithmic grid, bisected on the state-space model."""
    w = np.geomspace(1.0, 1e5, 40_000)
    L = state_space_loop(plant, c, w)

    def bisect(f, a, b):
        fa = f(a)
        for _ in range(60):
            m = 0.5 * (a + b)
            fm = f(m)
            a, fa, b = (m, fm, b) if np.sign(fm) == np.sign(fa) else (a, fa, m)
        return 0.5 * (a + b)

    def loop(x):
        return state_space_loop(plant, c, np.array([x]))[0]

    mag = np.abs(L) - 1.0
    crossings = [bisect(lambda x: abs(loop(x)) - 1.0, w[k], w[k + 1]) for k in np.nonzero(np.diff(np.sign(mag)))[0]]
    pms = [(np.degrees(np.angle(loop(x))) + 360.0) % 360.0 - 180.0 for x in crossings]
    pm = min(pms, key=abs)
    imag = np.imag(L)
    phase_crossings = [
        bisect(lambda x: loop(x).imag, w[k], w[k + 1]) for k in np.nonzero(np.diff(np.sign(imag)))[0] if L[k].real < 0
    ]
    gains = [1.0 / abs(loop(x)) for x in phase_crossings]
    gm = min(g for g in gains if g > 1.0)

    def peak(values, of):
        k = int(np.argmax(values(L)))
        lo, hi = w[k - 1], w[k + 1]
        for _ in range(80):  # golden section on the unimodal neighbourhood
            a, b = lo + 0.382 * (hi - lo), lo + 0.618 * (hi - lo)
            fa, fb = (abs(of(state_space_loop(plant, c, np.array([x])))[0]) for x in (a, b))
            lo, hi = (a, hi) if fa < fb else (lo, b)
        return abs(of(state_space_loop(plant, c, np.array([0.5 * (lo + hi)])))[0])

    def sensitivity(v):
        return 1.0 / (1.0 + v)

    def complementary(v):
        return v / (1.0 + v)

    ms = peak(lambda v: np.abs(sensitivity(v)), sensitivity)
    mt = peak(lambda v: np.abs(complementary(v)), complementary)
    return pm, gm, ms, mt


@pytest.mark.parametrize("changes", [{}, {"Jl": 1.2, "delay_s": 2.0}, {"Ks": 0.8, "torque_lag_s": 1.5, "cs": 0.5}])
def test_as_built_margins_against_the_state_space_model_with_the_exact_delay(nominal, changes):
    plant, c = nominal
    plant = dataclasses.replace(plant, **{k: getattr(plant, k) * f for k, f in changes.items()})
    (row,) = as_built_rows([plant], c, 0.5)
    m = row.actual.margins
    pm, gm, ms, mt = grid_margins(plant, c)
    assert m.stable
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-7)
    assert m.gain_margin == pytest.approx(gm, rel=1e-8)
    assert m.ms == pytest.approx(ms, rel=1e-8)
    assert m.mt == pytest.approx(mt, rel=1e-8)


def test_rows_are_the_one_plant_figures(nominal):
    """Margins, reference steps and load steps of as_built_rows, on drives spread over delay, lag,
    damping (an undamped one goes through the one-plant margins) and none (exact responses),
    against assess_actual and load_step_figures plant by plant."""
    plant, c = nominal
    rng = np.random.default_rng(3)
    plants = [
        dataclasses.replace(plant, Jl=plant.Jl * a, delay_s=plant.delay_s * b, torque_lag_s=plant.torque_lag_s * d)
        for a, b, d in rng.uniform(0.7, 1.4, (6, 3))
    ]
    plants += [
        dataclasses.replace(plant, delay_s=0.0),
        dataclasses.replace(plant, cs=0.0),
        dataclasses.replace(plant, torque_lag_s=0.0, delay_s=0.0, cs=0.0),
        dataclasses.replace(plant, delay_s=6e-3),
    ]
    rows = as_built_rows(plants, c, 0.5)
    for plant, row in zip(plants, rows):
        alone = assess_actual(plant, c)
        assert row.actual.margins.stable == alone.margins.stable
        if not alone.margins.stable:
            assert row.disturbance is None and row.actual.load is None
            continue
        for key in ("phase_margin_deg", "gain_margin", "ms", "mt"):
            assert getattr(row.actual.margins, key) == pytest.approx(getattr(alone.margins, key), rel=1e-9)
        for out in ("load", "drive"):
            for key in ("rise_time_s", "settling_time_s", "overshoot_pct"):
                assert getattr(getattr(row.actual, out), key) == pytest.approx(
                    getattr(getattr(alone, out), key), rel=1e-9, abs=1e-9
                )
        figures = load_step_figures(plant, c, 0.5)
        # without a delay the one-plant figures are refined on the exact response, the rows' read
        # off its exact samples (1/400 of the resonance period): within 1e-5
        tolerance = 1e-12 if plant.delay_s > 0 else 1e-5
        for out in ("load", "drive"):
            for key in ("peak_deviation", "recovery_time_s", "iae"):
                assert getattr(row.disturbance[out], key) == pytest.approx(getattr(figures[out], key), rel=tolerance)
    assert not rows[-1].actual.margins.stable  # 6 ms of delay: well past the delay margin


def test_grid_order_and_corners():
    report = vary(SPEC, params={"Jl": (-0.2, 0.2), "delay_s": (0.0, 1.0)}, points=3)
    rows = report.to_dict()["rows"]
    assert [(r["Jl_change_pct"], r["delay_s_change_pct"]) for r in rows] == [
        (a, b) for a in (-20.0, 0.0, 20.0) for b in (0.0, 50.0, 100.0)
    ]
    nominal = report.setup.plan.nominal.drive({})
    assert rows[8]["delay_s"] == pytest.approx(2 * nominal.delay_s, rel=1e-15)
    assert rows[8]["Jl"] == pytest.approx(1.2 * nominal.Jl, rel=1e-15)


def test_monte_carlo_is_reproducible_and_seeded_as_documented():
    """Block b draws from PCG64(SeedSequence(seed, spawn_key=(b,))), the parameters column by column."""
    params = {"Jl": ("normal", 0.1), "torque_lag_s": (-0.5, 0.5)}
    one = vary(SPEC, params=params, samples=12, seed=7).to_dict()
    again = vary(SPEC, params=params, samples=12, seed=7).to_dict()
    other = vary(SPEC, params=params, samples=12, seed=8).to_dict()
    assert one == again and one["rows"] != other["rows"]
    generator = np.random.Generator(np.random.PCG64(np.random.SeedSequence(7, spawn_key=(0,))))
    jl, lag = generator.normal(0.0, 0.1, 12), generator.uniform(-0.5, 0.5, 12)
    assert [r["Jl_change_pct"] for r in one["rows"]] == pytest.approx(100 * jl, rel=1e-15)
    assert [r["torque_lag_s_change_pct"] for r in one["rows"]] == pytest.approx(100 * lag, rel=1e-15)


def test_blocks_are_pure_functions_of_the_plan_and_the_index():
    params = {"Jl": (-0.3, 0.3), "delay_s": (-0.5, 1.0)}
    setup = vary_plan(SPEC, params=params, samples=2_300, seed=11)
    assert setup.plan.blocks == 3 and setup.plan.block_size == 1000
    small = dataclasses.replace(setup.plan, samples=23, block_rows=10)
    from cdm_cli.core.drive.vary import vary_block

    alone = vary_block(small, 2)
    again = [vary_block(small, b) for b in range(3)]
    assert [len(b) for b in again] == [10, 10, 3] and [r.index for r in again[2]] == [20, 21, 22]
    assert alone == again[2]  # every field, every float, bit for bit
    streamed = list(vary_blocks(SPEC, params=params, samples=5, seed=11))
    assert len(streamed) == 1 and streamed[0] == vary_block(dataclasses.replace(setup.plan, samples=5), 0)


def test_summary_worst_cases_and_share_met_are_those_of_the_rows():
    report = vary(SPEC, params={"Jl": (-0.3, 0.3), "delay_s": (-0.5, 3.0)}, samples=40, seed=2)
    data = report.to_dict()
    rows, summary = data["rows"], data["summary"]
    assert summary["rows"] == 40 and summary["met"] == sum(r["met"] for r in rows)
    assert summary["share_met"] == summary["met"] / 40 and data["all_met"] is report.all_met
    worst = {(w["loop"], w["metric"]): w for w in summary["worst"]}
    stable = [r for r in rows if r["as_built_stable"]]
    least = min(stable, key=lambda r: r["as_built_phase_margin_deg"])
    assert worst[("as_built", "phase_margin_deg")]["value"] == least["as_built_phase_margin_deg"]
    assert worst[("as_built", "phase_margin_deg")]["index"] == least["index"]
    assert worst[("as_built", "ms")]["value"] == max(r["as_built_ms"] for r in stable)
    assert worst[("ideal", "load_step_peak")]["value"] == max(r["ideal_load_step_peak_rad_s"] for r in rows)
    assert summary["unstable_as_built"] == sum(not r["as_built_stable"] for r in rows)


def test_an_unstable_drive_as_built_exits_1_and_is_named(tmp_path):
    """+400 % of the delay (1 ms) is beyond the delay margin of measured-drive (about 1.6 ms of
    extra delay is not: the delay margin is measured from 0.2 ms); +2000 % (4.2 ms) is not."""
    result = runner.invoke(app, ["vary", SPEC, "--param", "delay_s=0:+2000%", "--points", "3", "-f", "json"])
    assert result.exit_code == 1, result.output
    data = json.loads(result.stdout)
    last = data["rows"][-1]
    assert last["ideal_stable"] is True and last["as_built_stable"] is False
    assert last["failed"] == "as built unstable" and last["as_built_phase_margin_deg"] is None
    assert "delay_s +2000 %: as built unstable" in result.stderr
    assert data["summary"]["unstable_as_built"] >= 1 and data["all_met"] is False


def test_csv_and_json_carry_the_same_labelled_rows(tmp_path):
    args = ["vary", SPEC, "--param", "Jl=-10%:+10%", "--param", "cs=-50%:+50%", "--points", "2"]
    data = json.loads(runner.invoke(app, args + ["-f", "json"]).stdout)
    result = runner.invoke(app, args + ["-f", "csv"])
    lines = result.stdout.splitlines()
    header = lines[0].split(",")
    assert header == list(data["rows"][0]) and len(lines) == 5
    assert {
        "ideal_phase_margin_deg",
        "as_built_phase_margin_deg",
        "ideal_load_step_peak_rad_s",
        "as_built_load_step_recovery_time_s",
        "as_built_load_overshoot_pct",
    } <= set(header)
    assert "4 of 4 drives meet the spec" in result.stderr


@pytest.mark.parametrize("path", sorted((DATA / "bad-vary").glob("*.yaml")), ids=lambda p: p.stem)
def test_bad_vary_requests_are_refused_with_exit_2(path):
    text = path.read_text()
    args = shlex.split(text.split("# args: ", 1)[1].split("\n", 1)[0])
    message = text.split("# error: ", 1)[1].split("\n", 1)[0]
    result = runner.invoke(app, ["vary", str(path), *args, "-f", "json"])
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr == f"cdm: error: {message}\n"


@pytest.mark.parametrize(
    "args, message",
    [
        (["--param", "Jl=-20%"], "give NAME=LOW:HIGH"),
        (["--param", "Jl=-20:+20%"], "bare numbers are ambiguous"),
        (["--param", "Jl=+20%:-20%"], "LOW <= HIGH"),
        (["--param", "Jl=normal:-5%"], "standard deviation must be positive"),
        (["--param", "Jl=-10%:+10%", "--from", "-5%"], "--from/--to go with one bare --param"),
        (["--param", "Jl=-10%:+10%", "--param", "Jl=-5%:+5%"], "each --param once"),
    ],
)
def test_bad_param_texts(args, message):
    result = runner.invoke(app, ["vary", SPEC, *args])
    assert result.exit_code == 2 and message in result.output


def test_sweep_with_a_spec_reports_each_design_on_the_drive_as_built(tmp_path):
    """Each point of `sweep-q SPEC --param Jl` is the nominal design of its plant: on the drive as
    built its figures are those of `cdm design` of the spec with that Jl."""
    losses = (
        "  cs: 0.05\nactuator:\n  torque_lag_s: 5.0e-4\nsensor:\n  delay_s: 2.0e-4\ndisturbance:\n  load_torque: 0.5\n"
    )
    spec = tmp_path / "drive.yaml"
    spec.write_text("plant:\n  Jm: 4.016e-3\n  Jl: 2.4e-3\n  Ks: 39.2\n" + losses)
    result = runner.invoke(
        app,
        [
            "sweep-q",
            str(spec),
            "--param",
            "Jl",
            "--from",
            "2e-3",
            "--to",
            "4e-3",
            "-n",
            "3",
            "-f",
            "json",
            "--plot",
            str(tmp_path / "s.svg"),
        ],
    )
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)["rows"]
    middle = tmp_path / "middle.yaml"
    middle.write_text("plant:\n  Jm: 4.016e-3\n  Jl: 3.0e-3\n  Ks: 39.2\n" + losses)
    alone = json.loads(runner.invoke(app, ["design", str(middle), "-f", "json"]).stdout)
    assert rows[1]["Jl"] == pytest.approx(3e-3, rel=1e-15) and rows[1]["as_built_stable"] is True
    for key in ("phase_margin_deg", "gain_margin", "ms", "mt"):
        assert rows[1][f"as_built_{key}"] == pytest.approx(alone["actual"]["robustness"][key], rel=1e-9)
        assert rows[1][key] == pytest.approx(alone["robustness"][key], rel=1e-9)
    assert rows[1]["as_built_load_overshoot_pct"] == pytest.approx(
        alone["actual"]["response"]["load"]["overshoot_pct"], rel=1e-9
    )
    assert rows[1]["as_built_load_step_peak_rad_s"] == pytest.approx(
        alone["disturbance"]["load"]["peak_deviation"], rel=1e-9
    )
    assert "drive as built (dashed)" in (tmp_path / "s.svg").read_text()
