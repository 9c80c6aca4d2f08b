"""cdm tune on the drive as built: the search ranks and constrains the loop with damping, lag and delay.

References:
  * the as-built rows (core.drive.tune_rows) against each design's exact as-built figures
    (core.drive.as_built_response.assess_actual: the argument principle on the exact delay, a fixed-step
    simulation of the delayed loop), tolerances from the row method's documented approximations;
  * the tuned design's as-built phase margin against one computed here from scratch: a state-space
    model of the damped drive with its torque lag, the controller as a rational function, the
    delay as e^{-jw T}, the gain crossings bracketed on a dense grid and bisected;
  * the issue's drive Jm 2.1e-4, Jl 6.3e-4, Ks 150 (kg m^2, N m/rad), whose best design sits at the
    lower end of the tau range with gamma_4 = 914,475 and Td = 1.08e-9 s (as the issue reports it).
"""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli import tune
from cdm_cli.cli import app
from cdm_cli.core.drive.as_built import DrivePlant
from cdm_cli.core.drive.as_built_loop import SpeedController
from cdm_cli.core.drive.as_built_response import assess_actual
from cdm_cli.core.drive.families import design_mipd_free_gamma4, free_tau_interval, tau_grid
from cdm_cli.core.drive.tune import tune_free_gamma4
from cdm_cli.core.drive.tune_rows import tune_rows
from cdm_cli.core.drive.twomass import TwoMassPlant

runner = CliRunner()
JM, JL, KS = 4.016e-3, 2.4e-3, 39.2
LAG_DELAY = {
    "plant": {"Jm": JM, "Jl": JL, "Ks": KS, "cs": 0.02},
    "actuator": {"torque_lag_s": 5e-4},
    "sensor": {"delay_s": 2e-4},
}
ISSUE_LAG = {"plant": {"Jm": JM, "Jl": JL, "Ks": KS}, "actuator": {"torque_lag_s": 2e-3}, "sensor": {"delay_s": 1e-3}}


def _plant_response(drive: DrivePlant, w: np.ndarray) -> np.ndarray:
    """Torque command -> motor speed from the state space (twist, motor speed, load speed, lagged torque)."""
    Jm, Jl, Ks, cs, bl, T = drive.Jm, drive.Jl, drive.Ks, drive.cs, drive.bl, drive.torque_lag_s
    a = np.array(
        [
            [0.0, 1.0, -1.0, 0.0],
            [-Ks / Jm, -cs / Jm, cs / Jm, 1.0 / Jm],
            [Ks / Jl, cs / Jl, -(cs + bl) / Jl, 0.0],
            [0.0, 0.0, 0.0, -1.0 / T],
        ]
    )
    x = np.linalg.solve(
        1j * w[:, None, None] * np.eye(4) - a, np.broadcast_to([0.0, 0.0, 0.0, 1.0 / T], (w.size, 4))[..., None]
    )
    return x[:, 1, 0]


def _loop(drive: DrivePlant, gains: dict, w: np.ndarray) -> np.ndarray:
    s = 1j * w
    controller = (gains["Kd"] * s**2 + gains["Kp"] * s + gains["Ki"]) / (s * (gains["Td"] * s + 1.0))
    return controller * _plant_response(drive, w) * np.exp(-s * drive.delay_s)


def _phase_margin_from_scratch(drive: DrivePlant, gains: dict) -> float:
    """The phase margin (deg) at the |L| = 1 crossing closest to -180 deg."""
    wa = math.sqrt(drive.Ks / drive.Jl)
    w = np.geomspace(1e-3 * wa, 1e3 * wa, 200_000)
    excess = np.abs(_loop(drive, gains, w)) - 1.0
    margins = []
    for k in np.nonzero(np.sign(excess[:-1]) != np.sign(excess[1:]))[0]:
        lo, hi = w[k], w[k + 1]
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            same = np.sign(abs(_loop(drive, gains, np.array([mid]))[0]) - 1.0) == np.sign(excess[k])
            lo, hi = (mid, hi) if same else (lo, mid)
        phase = np.degrees(np.angle(_loop(drive, gains, np.array([lo]))[0]))
        margins.append((phase + 360.0) % 360.0 - 180.0)
    return min(margins, key=abs)


@pytest.fixture(scope="module")
def lag_delay():
    return tune(LAG_DELAY)


def test_rows_agree_with_the_exact_as_built_figures():
    plant = TwoMassPlant(JM, JL, KS)
    drive = DrivePlant(JM, JL, KS, cs=0.02, torque_lag_s=5e-4, delay_s=2e-4)
    gamma3 = (2.5, 2.0, 2.0)
    taus = tau_grid(*free_tau_interval(gamma3), 9)
    controllers = [SpeedController.from_gains(design_mipd_free_gamma4(plant, gamma3, t).physical_gains) for t in taus]
    rows = tune_rows(
        drive,
        SpeedController(*(np.array([getattr(c, n) for c in controllers]) for n in ("ki", "kp", "kd", "Td", "kr"))),
    )
    for k, controller in enumerate(controllers):
        exact = assess_actual(drive, controller)
        assert rows.stable[k] == exact.margins.stable
        # exact in both: the crossings of the rational loop, the phase lowered by w T
        assert rows.phase_margin_deg[k] == pytest.approx(exact.margins.phase_margin_deg, rel=1e-9)
        assert rows.delay_margin_s[k] == pytest.approx(exact.margins.delay_margin, rel=1e-9)
        # the grid's peaks: within 1e-4 of the zoomed exact maxima
        assert rows.ms[k] == pytest.approx(exact.margins.ms, rel=1e-4)
        assert rows.mt[k] == pytest.approx(exact.margins.mt, rel=1e-4)
        # [3/3] Pade against the fixed-step simulation (step 5e-5 s): 1e-5 s, 0.01 % overshoot
        assert rows.load_rise_time_s[k] == pytest.approx(exact.load.rise_time_s, abs=1e-5)
        assert rows.load_overshoot_pct[k] == pytest.approx(exact.load.overshoot_pct, abs=1e-2)
        assert rows.drive_overshoot_pct[k] == pytest.approx(exact.drive.overshoot_pct, abs=1e-2)


def test_tune_reports_the_drive_as_built_and_meets_the_constraints_there(lag_delay):
    data = lag_delay.to_dict()
    assert data["search"]["loop"] == "as_built"
    actual = data["actual"]
    assert actual["robustness"]["stable"]
    assert actual["response"]["load"]["overshoot_pct"] <= 2.0 and actual["response"]["drive"]["overshoot_pct"] <= 2.0
    assert data["disturbance"]["plant"] == "actual"
    assert data["comparison"]["tuned"]["actual_robustness"] == actual["robustness"]
    drive = DrivePlant(JM, JL, KS, cs=0.02, torque_lag_s=5e-4, delay_s=2e-4)
    assert actual["robustness"]["phase_margin_deg"] == pytest.approx(
        _phase_margin_from_scratch(drive, data["gains"]["physical"]), abs=1e-6
    )


def test_tuning_on_the_drive_as_built_beats_tuning_the_ideal_loop_there(lag_delay):
    """The design tuned for the ideal loop, put on the drive as built, has a smaller as-built phase margin."""
    drive = DrivePlant(JM, JL, KS, cs=0.02, torque_lag_s=5e-4, delay_s=2e-4)
    ideal = tune_free_gamma4(TwoMassPlant(JM, JL, KS), (2.5, 2.0, 2.0), "phase-margin", 2.0)
    ideal_there = assess_actual(drive, SpeedController.from_gains(ideal.design.physical_gains), responses=False)
    tuned_there = lag_delay.tuned.drive.actual.margins
    assert tuned_there.phase_margin_deg > ideal_there.margins.phase_margin_deg


def test_issue_drive_with_lag_and_delay_is_tuned_stable_where_the_paper_design_is_not():
    from cdm_cli import design

    assert not design(ISSUE_LAG).to_dict()["actual"]["robustness"]["stable"]
    data = tune(ISSUE_LAG).to_dict()
    assert data["actual"]["robustness"]["stable"] and data["all_met"]
    assert data["comparison"]["nominal"]["actual_robustness"]["stable"] is False


def test_fastest_meets_its_limits_on_the_drive_as_built_and_is_not_slower(lag_delay):
    fastest = tune(LAG_DELAY, objective="fastest", phase_margin_min_deg=30.0, ms_max=2.0).to_dict()
    actual = fastest["actual"]
    assert actual["robustness"]["phase_margin_deg"] >= 30.0 and actual["robustness"]["ms"] <= 2.0
    assert actual["response"]["load"]["overshoot_pct"] <= 2.0
    robust = lag_delay.to_dict()["actual"]
    assert actual["response"]["load"]["settling_time_s"] < robust["response"]["load"]["settling_time_s"]
    assert fastest["search"]["phase_margin_min_deg"] == 30.0 and fastest["search"]["ms_max"] == 2.0


def test_fastest_takes_its_limits_from_the_spec():
    spec = {**LAG_DELAY, "requirements": {"phase_margin_min_deg": 45, "overshoot_max_pct": 1.0}}
    data = tune(spec, objective="fastest").to_dict()
    assert data["search"]["phase_margin_min_deg"] == 45 and data["search"]["overshoot_max_pct"] == 1.0
    assert data["actual"]["robustness"]["phase_margin_deg"] >= 45
    assert data["actual"]["response"]["load"]["overshoot_pct"] <= 1.0


def test_edge_and_degenerate_gains_are_named():
    data = tune({"plant": {"Jm": 2.1e-4, "Jl": 6.3e-4, "Ks": 150}}).to_dict()
    assert data["search"]["at_edge"] == ["tau_min"]
    assert data["search"]["degenerate_gains"] == ["Td", "gamma4"]
    assert data["gamma"][3] == pytest.approx(914_475, rel=1e-3)
    assert data["gains"]["physical"]["Td"] == pytest.approx(1.08e-9, rel=1e-2)
    assert any("smallest tau" in w for w in data["warnings"])
    assert any("Td = 1.08e-09" in w and "gamma_4 = 914475" in w for w in data["warnings"])
    plain = tune({"plant": {"q": 0.5}}).to_dict()
    assert plain["search"]["at_edge"] == [] and plain["search"]["degenerate_gains"] == []


def test_unreachable_rise_time_names_the_nearest_and_the_freedom(tmp_path):
    spec = tmp_path / "drive.yaml"
    spec.write_text(json.dumps(LAG_DELAY))
    result = runner.invoke(app, ["tune", str(spec), "--rise-time-max", "0.02", "-f", "json"])
    assert result.exit_code == 3
    assert "not reachable with gamma_4 free; the nearest is 0.029" in result.output
    assert "with gamma_3 free too (--free gamma3,gamma4)" in result.output


@pytest.mark.parametrize(
    "args", [["--phase-margin-min", "30"], ["--ms-max", "2"], ["--phase-margin-min", "-1", "--objective", "fastest"]]
)
def test_fastest_limits_are_refused_elsewhere(tmp_path, args):
    spec = tmp_path / "drive.yaml"
    spec.write_text(json.dumps(LAG_DELAY))
    result = runner.invoke(app, ["tune", str(spec), *args])
    assert result.exit_code == 2
    assert args[0] in result.output


def test_plot_shows_the_drive_as_built(tmp_path):
    from cdm_cli.plots.figures import draw_trade_off

    result = tune(LAG_DELAY)
    figure = draw_trade_off(result.tuned.trade_off, result.design.tau.value, "phase-margin")
    labels = [line.get_label() for line in figure.axes[0].get_lines()]
    assert "drive as built" in labels and "ideal loop (35)" in labels
    spec = tmp_path / "drive.yaml"
    spec.write_text(json.dumps(LAG_DELAY))
    path = tmp_path / "trade.png"
    assert runner.invoke(app, ["tune", str(spec), "--plot", str(path), "-f", "json"]).exit_code == 0
    assert path.stat().st_size > 1000


MEASURED = "specs/measured-drive.yaml"


@pytest.mark.parametrize("tau, resolvable", [(1e-2, True), (1e-3, True), (2e-5, False), (1e-6, False)])
def test_resolvable_rows_say_which_delayed_loops_the_exact_check_can_compute(tau, resolvable):
    """L = 0.5 e^{-s} / (s (tau s + 1)): the exact grid runs to 10/tau at least, where the delay has turned
    the phase by 10/tau rad, so it needs 10/tau / 0.1 frequencies at least (numerics.delayed.resolvable_rows);
    above 2e6 of them `delayed_margins` refuses. Where it computes, the phase margin is the closed form
    90 - atan(tau w_c) - w_c (deg), w_c from 0.5 = w_c sqrt(1 + tau^2 w_c^2)."""
    from cdm_cli.core.drive.as_built_loop import delayed_margins
    from cdm_cli.core.numerics.delayed import resolvable_rows
    from cdm_cli.errors import InfeasibleDesign

    assert bool(resolvable_rows(np.array([1.0 / tau]), 1.0, 3)[0]) is resolvable
    if not resolvable:
        with pytest.raises(InfeasibleDesign, match="too many periods"):
            delayed_margins(np.array([0.5]), np.array([tau, 1.0, 0.0]), 1.0)
        return
    wc = math.sqrt(0.5 / (1.0 + math.sqrt(1.0 + tau**2)))  # the root of tau^2 x^2 + x - 1/4, x = w_c^2
    margins = delayed_margins(np.array([0.5]), np.array([tau, 1.0, 0.0]), 1.0)
    assert margins.phase_margin_deg == pytest.approx(90.0 - math.degrees(math.atan(tau * wc) + wc), abs=1e-9)


@pytest.fixture(scope="module")
def measured_fastest():
    return tune(MEASURED, objective="fastest")


def test_fastest_passes_over_designs_whose_exact_check_cannot_resolve_the_delay(measured_fastest):
    """specs/measured-drive.yaml with --objective fastest and no limits: the scan ranks first designs at the
    lower end of the tau range whose derivative filter 1/Td is so fast (Td ~ 3e-9 s) that the 0.2 ms delay
    turns the phase by ~1e6 rad below it; their exact margins cannot be computed (the exact check raised
    and the command exited 3). They are passed over, named, and the tuned design is one that was checked."""
    from cdm_cli.core.drive.as_built_loop import delayed_margins, loop_polynomials
    from cdm_cli.errors import InfeasibleDesign

    result = measured_fastest.tuned
    data = measured_fastest.to_dict()
    assert data["search"]["loop"] == "as_built" and data["actual"]["robustness"]["stable"]
    passed = data["search"]["unresolvable_better_points"]
    assert passed >= 1 and any(f"{passed} scanned design(s)" in w for w in data["warnings"])
    trade, drive = result.trade_off, result.drive.plant
    faster = (~trade.actual.resolvable) & (trade.actual.load_settling_time_s < result.drive.actual.load.settling_time_s)
    assert faster.sum() >= passed
    # The best-ranked of them really cannot be computed exactly.
    first = int(np.nanargmin(np.where(faster, trade.actual.load_settling_time_s, np.nan)))
    design = design_mipd_free_gamma4(result.design.plant, result.design.gamma[:3], float(trade.tau[first]))
    with pytest.raises(InfeasibleDesign, match="too many periods"):
        delayed_margins(*loop_polynomials(drive, SpeedController.from_gains(design.physical_gains)), drive.delay_s)
    # The tuned design's as-built phase margin, from scratch (state space of the damped drive, exact delay).
    assert data["actual"]["robustness"]["phase_margin_deg"] == pytest.approx(
        _phase_margin_from_scratch(drive, data["gains"]["physical"]), abs=1e-6
    )


def test_fastest_on_the_measured_drive_exits_0(tmp_path):
    result = runner.invoke(app, ["tune", "--objective", "fastest", MEASURED, "-f", "json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["search"]["objective"] == "fastest"


def test_unreachable_rise_time_names_the_family_that_reaches_it(tmp_path):
    """0.026 s is out of reach of m-IPD (gamma_4, and gamma_3, free) on the drive with lag and delay, but the
    IP design of the same ratios reaches it; the rise time the hint quotes for IP is checked against
    `cdm design` of that IP controller (its exact as-built step: a fixed-step simulation of the delay),
    to 1e-4 s (the hint's figure is the [3/3] Pade approximant's, within 1e-5 s of it)."""
    from cdm_cli import design

    spec = tmp_path / "drive.yaml"
    spec.write_text(json.dumps(LAG_DELAY))
    result = runner.invoke(app, ["tune", str(spec), "--rise-time-max", "0.026"])
    assert result.exit_code == 3
    quoted = result.output.split("IP (controller: ip) ")[1]
    assert quoted.split(" s, which ")[1].startswith("reaches it")
    ip = design({**LAG_DELAY, "controller": "ip"}).to_dict()["actual"]["response"]["load"]["rise_time_s"]
    assert float(quoted.split(" s")[0]) == pytest.approx(ip, abs=1e-4)
    assert ip <= 0.026
    assert "no design of these families" not in result.output


def test_unreachable_rise_time_with_gamma3_free_says_so(tmp_path):
    spec = tmp_path / "drive.yaml"
    spec.write_text(json.dumps(LAG_DELAY))
    result = runner.invoke(app, ["tune", str(spec), "--rise-time-max", "0.02", "--free", "gamma3,gamma4"])
    assert result.exit_code == 3
    assert "not reachable with gamma_3 and gamma_4 free; the nearest is 0.026" in result.output
    assert "another family: I-PD (controller: i-pd)" in result.output
    assert "no design of these families with these constraints reaches it" in result.output


def _ideal_phase_margins(plant: dict, gains: dict) -> list[float]:
    """Every gain crossing's phase margin (deg) of the ideal loop (9): the I-PD feedback
    (Kd s^2 + Kp s + Ki) / (s (Td s + 1)) times torque -> motor speed of the undamped drive,
    (Jl s^2 + Ks) / (s (Jm Jl s^2 + (Jm + Jl) Ks)), written here from the mechanics."""
    Jm, Jl, Ks = plant["Jm"], plant["Jl"], plant["Ks"]

    def loop(w):
        s = 1j * w
        controller = (gains["Kd"] * s**2 + gains["Kp"] * s + gains["Ki"]) / (s * (gains["Td"] * s + 1.0))
        return controller * (Jl * s**2 + Ks) / (s * (Jm * Jl * s**2 + (Jm + Jl) * Ks))

    wa = math.sqrt(Ks / Jl)
    w = np.geomspace(1e-3 * wa, 1e3 * wa, 200_000)
    excess = np.abs(loop(w)) - 1.0
    margins = []
    for k in np.nonzero(np.sign(excess[:-1]) != np.sign(excess[1:]))[0]:
        lo, hi = w[k], w[k + 1]
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if np.sign(abs(loop(mid)) - 1.0) == np.sign(excess[k]) else (lo, mid)
        margins.append((math.degrees(np.angle(loop(lo))) + 360.0) % 360.0 - 180.0)
    return margins


def test_tuned_on_the_drive_as_built_also_meets_the_requirements_on_the_ideal_loop():
    """specs/drive-as-built.yaml with gamma_3 and gamma_4 free: the search ranks the loop as built, but the
    verdict also judges the ideal loop (9) against the spec's phase_margin_min_deg 17 and ms_max 5. The
    best design as built had an ideal crossing margin of -81 deg, and the command exited 1 on a loop it
    had not constrained; the scan now keeps only designs that pass both. The ideal loop's margins are
    computed here from the mechanics (|L| = 1 bracketed on a dense grid and bisected), to 1e-6 deg; the
    reported one is the crossing closest to -180 deg (core.numerics.margins.Margins)."""
    result = runner.invoke(app, ["tune", "specs/drive-as-built.yaml", "--free", "gamma3,gamma4", "-f", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["all_met"] and data["search"]["loop"] == "as_built"
    assert all(r["met"] for r in data["requirements"] + data["actual"]["requirements"])
    margins = _ideal_phase_margins(data["plant"]["physical"], data["gains"]["physical"])
    assert sorted(margins) == pytest.approx(sorted(data["robustness"]["phase_margins_deg"]), abs=1e-6)
    assert min(margins, key=abs) == pytest.approx(data["robustness"]["phase_margin_deg"], abs=1e-6)
    assert data["robustness"]["phase_margin_deg"] >= 17.0
