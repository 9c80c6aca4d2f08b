"""Exit codes of every command: a usable design exits 0, anything else says so (GUIDE 2, 6).

Each case has an independent reference: a closed form, a brute-force scan, or the
same design with the units corrected.
"""

import functools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"
SPECS = ROOT / "specs"
runner = CliRunner()


def _json(result):
    return json.loads(result.stdout)


# -- degenerate and implausible designs -------------------------------------------
def test_unit_slip_is_degenerate_exits_1_and_names_the_unit(tmp_path):
    """Jm = 40160 (g cm^2) beside Jl = 2.4e-3 (kg m^2): 1 - q = Jl/(Jm+Jl) = 5.976e-8 in closed form.
    The rise time is 'met', but the loop is useless; with Jm in kg m^2 the same drive exits 0."""
    spec = DATA / "degenerate" / "unit-slip-jm-g-cm2.yaml"
    out = tmp_path / "slip.json"
    result = runner.invoke(app, ["design", str(spec), "-f", "json", "-o", str(out)])
    assert result.exit_code == 1
    data = json.loads(out.read_text())
    assert 1 - data["plant"]["q"] == pytest.approx(2.4e-3 / (40160 + 2.4e-3), rel=1e-6)
    assert data["target"]["met"] is True and data["robustness"]["stable"] is True
    assert data["robustness"]["phase_margin_deg"] < 1 and data["robustness"]["ms"] > 100
    assert data["degenerate"] is True and data["all_met"] is False
    warnings = " ".join(data["warnings"])
    assert "Jm/Jl = 1.67e+07" in warnings and "g cm^2" in warnings
    assert "q = 1 - 6e-08" in warnings and "degenerate design" in warnings and "wrong unit" in warnings
    fixed = tmp_path / "fixed.yaml"
    fixed.write_text(spec.read_text().replace("Jm: 40160", "Jm: 4.016e-3"))
    again = runner.invoke(app, ["design", str(fixed), "-f", "json"])
    assert again.exit_code == 0 and _json(again)["degenerate"] is False
    assert not any("implausible" in w for w in _json(again)["warnings"])


@pytest.mark.parametrize(
    "plant, words",
    [
        ("Jm: 4.016e-3\n  Jl: 24000\n  Ks: 39.2", ["Jm/Jl = 1.67e-07", "g cm^2"]),  # Jl in g cm^2
        ("Jm: 4.016e-3\n  Jl: 2.4e-3\n  Ks: 1e-8", ["w_a = sqrt(Ks/Jl) = 0.00204", "below 0.01"]),
        ("Jm: 4.016e-3\n  Jl: 2.4e-3\n  Ks: 1e10", ["w_a = sqrt(Ks/Jl) = 2.04e+06", "above 1e+06"]),
    ],
)
def test_implausible_plants_warn(plant, words, tmp_path):
    """Jm/Jl = 4.016e-3/24000 = 1.67e-7; w_a = sqrt(Ks/Jl): sqrt(1e-8/2.4e-3) = 2.04e-3, sqrt(1e10/2.4e-3) = 2.04e6.
    IP designs every q, so the warnings show beside a report."""
    spec = tmp_path / "p.yaml"
    spec.write_text(f"plant:\n  {plant}\ncontroller: ip\n")
    result = runner.invoke(app, ["design", str(spec), "-f", "json"])
    assert result.exit_code in (0, 1)
    warnings = " ".join(_json(result)["warnings"])
    for word in words:
        assert word in warnings, warnings


def test_infeasible_unit_slip_names_the_unit_in_the_message(tmp_path):
    """Jl in g cm^2 makes q = 1.67e-7, far below the bound 1/4 of (34): exit 3, and the message says why."""
    spec = tmp_path / "p.yaml"
    spec.write_text("plant:\n  Jm: 4.016e-3\n  Jl: 24000\n  Ks: 39.2\n")
    result = runner.invoke(app, ["design", str(spec)])
    assert result.exit_code == 3
    assert "below the bound" in result.stderr and "note: implausible plant: Jm/Jl = 1.67e-07" in result.stderr
    assert "g cm^2" in result.stderr


def test_q_near_one_warns_on_a_normalized_spec(tmp_path):
    spec = tmp_path / "q.yaml"
    spec.write_text("plant:\n  q: 0.99995\n")
    result = runner.invoke(app, ["design", str(spec), "-f", "json"])
    assert "within 0.0001 of 1" in " ".join(_json(result)["warnings"])


@pytest.mark.parametrize(
    "name, words",
    [
        ("overflow-jm-subnormal.yaml", ["w_r = sqrt(Ks (1/Jm + 1/Jl)) = inf", "q = Jm/(Jm+Jl) = 2.06e-321"]),
        ("overflow-gamma-1e300.yaml", ["gamma = [1e+300, 2.0", "coefficients of (A.8)"]),
        ("underflow-huge-inertias-tiny-stiffness.yaml", ["w_a = sqrt(Ks/Jl) = 0.0", "Ks/Jl = 0.0"]),
    ],
)
@pytest.mark.parametrize("controller", ["m-ipd", "ip", "i-pd"])
def test_numbers_leaving_floating_point_exit_3_with_a_message(name, words, controller, tmp_path):
    """Never exit 0 with null gains and never exit 4 (a bug): exit 3, naming what overflowed,
    for every command that designs (design, vary, tune) and every controller family."""
    count = {"m-ipd": 4, "ip": 2, "i-pd": 3}[controller]
    lines = [
        line
        for line in (DATA / "infeasible" / name).read_text().splitlines()
        if not line.startswith(("controller", "gamma"))
    ]
    if "gamma" in name:
        lines.append("gamma: [" + ", ".join(["1e300"] + ["2"] * (count - 1)) + "]")
    spec = tmp_path / name
    spec.write_text("\n".join(lines) + f"\ncontroller: {controller}\n")
    out = tmp_path / "out.json"
    commands = [["design"], ["vary", "--param", "Jm"]] + ([["tune"]] if controller == "m-ipd" else [])
    for command in commands:
        result = runner.invoke(app, [command[0], str(spec), *command[1:], "-o", str(out)])
        assert result.exit_code == 3, (command, result.output)
        assert not out.exists()
        assert "leaves floating point" in result.stderr
        for word in words:
            assert word in result.stderr, result.stderr


def test_bound_message_shows_the_digits_that_differ(tmp_path):
    """q = 0.2499999999 against the bound 4/(g4 g3^2 g2) = 1/4: both printed so that they differ."""
    spec = tmp_path / "q.yaml"
    spec.write_text("plant:\n  q: 0.2499999999\n")
    result = runner.invoke(app, ["design", str(spec)])
    assert result.exit_code == 3
    assert "q = 0.2499999999 is below the bound 4/(g4 g3^2 g2) = 0.25 " in result.stderr


# -- cdm loop ---------------------------------------------------------------------
def test_loop_unstable_closed_loop_exits_1(tmp_path):
    """P = s (s + 1) - 2 = (s + 2)(s - 1): a root at s = 1."""
    spec = tmp_path / "unstable.yaml"
    spec.write_text("plant:\n  num: [1]\n  den: [1, 1, 0]\ncontroller:\n  Ac: [1]\n  Bc: [-2]\n")
    result = runner.invoke(app, ["loop", str(spec), "-f", "json"])
    assert result.exit_code == 1
    data = _json(result)
    assert data["stable"] is False and data["all_met"] is False
    assert sorted(r["re"] for r in data["roots"]) == pytest.approx([-2.0, 1.0], abs=1e-12)
    assert "unstable" in result.stderr and "largest real part 1" in result.stderr


def test_loop_degenerate_closed_loop_exits_1(tmp_path):
    """L = 1/(s^2 + e s), e = 1e-3: |L| = 1 at w^2 = (sqrt(e^4 + 4) - e^2)/2 and
    PM = atan(e/w) = 0.0573 deg; stable (P = s^2 + e s + 1), but useless."""
    e = 1e-3
    spec = tmp_path / "edge.yaml"
    spec.write_text(f"plant:\n  num: [1]\n  den: [1, {e}, 0]\ncontroller:\n  Ac: [1]\n  Bc: [1]\n")
    result = runner.invoke(app, ["loop", str(spec), "-f", "json"])
    assert result.exit_code == 1
    data = _json(result)
    w = math.sqrt((math.sqrt(e**4 + 4) - e**2) / 2)
    assert data["stable"] is True and data["degenerate"] is True
    assert data["robustness"]["phase_margin_deg"] == pytest.approx(math.degrees(math.atan(e / w)), rel=1e-6)
    assert "degenerate design" in result.stderr
    assert runner.invoke(app, ["loop", str(SPECS / "pid-paper001-loop.yaml")]).exit_code == 0


# -- cdm sweep-q -------------------------------------------------------------------
def test_sweep_with_no_feasible_point_exits_3_and_writes_nothing(tmp_path):
    """Every q in [0.1, 0.2] lies below the bound 1/4 of (34) for the nominal ratios."""
    out = tmp_path / "sweep.csv"
    result = runner.invoke(app, ["sweep-q", "--from", "0.1", "--to", "0.2", "-n", "7", "-f", "csv", "-o", str(out)])
    assert result.exit_code == 3 and "no point of the sweep" in result.stderr and "0.25" in result.stderr
    assert not out.exists()
    partly = runner.invoke(app, ["sweep-q", "--from", "0.2", "--to", "0.3", "-n", "3", "-f", "json"])
    assert partly.exit_code == 0 and [r["feasible"] for r in _json(partly)["rows"]] == [False, True, True]


# -- design --sample-time ------------------------------------------------------------
def test_requirements_apply_to_the_sampled_loop():
    """The drive's continuous loop has PM 19.2 deg >= 15 (met); sampled at 1 ms (Tustin) the loop
    keeps stable but its PM falls below 15 (about 11.4 deg; a Tustin controller with a ZOH plant
    adds the phase lag w T/2 of the hold, 0.3 rad at w ~ 600 rad/s): exit 1."""
    spec = str(SPECS / "benchmark-drive.yaml")
    result = runner.invoke(app, ["design", spec, "--sample-time", "1e-3", "-f", "json"])
    assert result.exit_code == 1
    data = _json(result)
    assert all(c["met"] for c in data["requirements"]) and data["target"]["met"]
    discrete = data["discrete"]
    assert discrete["stable"] is True and discrete["all_met"] is False and data["all_met"] is False
    check = {c["name"]: c for c in discrete["requirements"]}["phase_margin_min_deg"]
    assert check["met"] is False and check["value"] == discrete["robustness"]["phase_margin_deg"] < 15
    fast = runner.invoke(app, ["design", spec, "--sample-time", "5e-5", "-f", "json"])
    assert fast.exit_code == 0 and _json(fast)["discrete"]["all_met"] is True


# -- cdm tune --------------------------------------------------------------------------
@functools.cache
def _scan(q, gamma3, count=1200):
    """Every stable design of a uniform tau grid: (tau, load rise time, phase margin, overshoots).
    Computed once for the tests that share it, all designs in one call of the row engines (the
    margins of loop_margins_rows, the responses of step_metrics_rows); read-only."""
    from cdm_cli.core.drive.families import design_mipd_free_gamma4, free_tau_interval
    from cdm_cli.core.drive.twomass import TwoMassPlant, closed_loop_polynomial, loop_polynomials, output_numerators
    from cdm_cli.core.numerics.margins import loop_margins_rows
    from cdm_cli.core.response import step_metrics_rows

    plant = TwoMassPlant.from_q(q)
    low, high = free_tau_interval(gamma3)
    taus = np.linspace(low, high, count + 2)[1:-1]
    designs = [design_mipd_free_gamma4(plant, gamma3, tau) for tau in taus]
    loops = [loop_polynomials(plant.q, d.gains) for d in designs]
    margins = loop_margins_rows(np.array([n for n, _ in loops]), np.array([d for _, d in loops]), with_poles=False)
    stable = np.nonzero(margins.stable)[0]
    nums, dens = [], []
    for k in stable:
        closed, outputs = closed_loop_polynomial(plant.q, designs[k].gains), output_numerators(designs[k].gains)
        nums += [outputs["load"], outputs["drive"]]
        dens += [closed, closed]
    metrics = step_metrics_rows(nums, dens)
    rows = np.array(
        [
            (
                taus[k],
                metrics[2 * i].rise_time_s,
                margins.phase_margin_deg[k],
                max(metrics[2 * i].overshoot_pct, metrics[2 * i + 1].overshoot_pct),
            )
            for i, k in enumerate(stable)
        ]
    )
    rows.setflags(write=False)
    return rows


def test_tune_exits_1_when_no_tau_meets_the_spec_and_still_writes_the_report(tmp_path):
    """paper-q08.yaml asks for a load rise time <= 4.5 and PM >= 30 deg. A scan of tau shows no stable
    design with both (and overshoot <= 2 %): the fast designs have PM < 30. tune reports its best
    design without the spec's limits and exits 1."""
    rows = _scan(0.8, (2.5, 2.0, 2.0))
    both = (rows[:, 1] <= 4.5) & (rows[:, 2] >= 30) & (rows[:, 3] <= 2)
    assert not both.any() and (rows[:, 2] >= 30).any() and (rows[:, 1] <= 4.5).any()
    out = tmp_path / "tune.json"
    result = runner.invoke(app, ["tune", str(SPECS / "paper-q08.yaml"), "-f", "json", "-o", str(out)])
    assert result.exit_code == 1
    data = json.loads(out.read_text())
    assert data["search"]["spec_relaxed"] is True and data["all_met"] is False
    assert data["target"]["met"] is False and data["target"]["achieved_rise_time_s"] > 4.5
    assert "misses the spec" in result.stderr


def test_tune_keeps_the_spec_as_constraints_and_exits_0_when_met():
    """q08-free-gamma4.yaml: rise time <= 7.5, PM >= 30, overshoot <= 2 %. The scan's best feasible
    phase margin under those limits is matched by tune (to its grid), and the target holds."""
    rows = _scan(0.8, (2.5, 2.0, 2.0))
    feasible = (rows[:, 1] <= 7.5) & (rows[:, 2] >= 30) & (rows[:, 3] <= 2)
    result = runner.invoke(app, ["tune", str(SPECS / "q08-free-gamma4.yaml"), "-f", "json"])
    assert result.exit_code == 0, result.output
    data = _json(result)
    assert data["search"]["spec_relaxed"] is False and data["all_met"] is True
    assert data["target"]["achieved_rise_time_s"] <= 7.5
    assert data["robustness"]["phase_margin_deg"] >= rows[feasible, 2].max() - 0.05


def test_unbounded_gain_margin_meets_any_minimum(tmp_path):
    """q = 0.25, nominal gamma: no genuine phase crossing, so the gain margin is unbounded (null in
    JSON); a required minimum of 10 is met, not failed for want of a number."""
    spec = tmp_path / "gm.yaml"
    spec.write_text("plant:\n  q: 0.25\nrequirements:\n  gain_margin_min: 10\n")
    result = runner.invoke(app, ["design", str(spec), "-f", "json"])
    assert result.exit_code == 0, result.output
    data = _json(result)
    assert data["robustness"]["gain_margin"] is None and data["robustness"]["stable"] is True
    assert data["requirements"] == [{"name": "gain_margin_min", "limit": 10.0, "value": None, "met": True}]


def test_sampled_loop_on_the_edge_of_stability_is_degenerate(tmp_path):
    """The drive's m-IPD controller sampled every 2.2 ms (Tustin, ZOH plant): stable, the largest pole
    at |z| = 0.9976 (python-control's c2d and feedback, independently), but PM under 1 deg and Ms
    over 100: exit 1 although the spec states no requirement."""
    import warnings

    import control

    from cdm_cli.core.drive.twomass import TwoMassPlant, design_mipd

    design = design_mipd(TwoMassPlant(4.016e-3, 2.4e-3, 39.2))
    g, p = design.physical_gains, design.plant
    plant = control.tf([1, 0, p.omega_a**2], p.Jm * np.array([1, 0, p.omega_r**2, 0]))
    controller = control.tf([g.Kd, g.Kp, g.Ki], np.polymul([1, 0], [g.Td, 1]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loop = control.c2d(controller, 2.2e-3, "tustin") * control.c2d(plant, 2.2e-3, "zoh")
        largest = np.max(np.abs(control.poles(control.feedback(loop, 1))))
    spec = tmp_path / "drive.yaml"
    spec.write_text("plant:\n  Jm: 4.016e-3\n  Jl: 2.4e-3\n  Ks: 39.2\n")
    result = runner.invoke(app, ["design", str(spec), "--sample-time", "2.2e-3", "-f", "json"])
    assert result.exit_code == 1
    discrete = _json(result)["discrete"]
    assert discrete["largest_pole_magnitude"] == pytest.approx(largest, rel=1e-6) and largest < 1
    assert discrete["stable"] is True and discrete["degenerate"] is True and discrete["requirements"] == []
    assert discrete["robustness"]["phase_margin_deg"] < 1 and discrete["robustness"]["ms"] > 100
    assert any("degenerate design" in w for w in discrete["warnings"])
    assert runner.invoke(app, ["design", str(spec), "--sample-time", "5e-4"]).exit_code == 0


def test_ratios_that_overflow_in_a_sweep_exit_3():
    """gamma_1 = gamma_2 = 1e308: g1^2 g2^2 g3 of (30)-(31) overflows a double; the numbers leave
    floating point, which is exit 3 with a message, never an internal error (exit 4)."""
    from typer.testing import CliRunner

    from cdm_cli.cli import app

    result = CliRunner().invoke(app, ["sweep-q", "--gamma", "1e308,1e308,2,2", "-n", "2"])
    assert result.exit_code == 3, result.output
    assert "floating point" in result.stderr and "internal error" not in result.stderr


def test_a_degenerate_design_with_inertias_far_apart_names_the_unit_slip(tmp_path):
    """Jm = 4.016 (g instead of kg: the drive's 4.016e-3 kg m^2) beside Jl = 2.921e-3 kg m^2:
    q = 4.016/(4.016 + 0.002921) = 0.99927, phase margin 0.02 deg; exit 1, and the warning asks
    whether an inertia is in another unit."""
    from typer.testing import CliRunner

    from cdm_cli.cli import app

    spec = tmp_path / "slip.yaml"
    spec.write_text("plant: {Jm: 4.016, Jl: 2.921e-3, Ks: 39.21}\n")
    result = CliRunner().invoke(app, ["design", str(spec), "-f", "json"])
    data = json.loads(result.stdout)
    assert result.exit_code == 1 and data["plant"]["q"] == pytest.approx(4.016 / (4.016 + 2.921e-3), rel=1e-12)
    assert data["robustness"]["phase_margin_deg"] < 1.0
    assert any("Jm/Jl = 1.37e+03: is one of the inertias in another unit?" in w for w in data["warnings"])


def test_ratios_whose_loop_cancels_to_zero_exit_3_not_4(tmp_path):
    """gamma = [1e8, 1e8, 1e8, 1e8], q = 0.9: (20)-(25) give a_4 = 1e-17 and (26) Kd* = a_4 - q = -0.9, so the
    rebuilt a_4 = q + Kd* is 0 in doubles. That is the numbers leaving floating point (exit 3), for design,
    tune and sweep-q alike; the internal check (exit 4) had reported a miss 'by inf'."""
    spec = DATA / "infeasible" / "gamma-1e8-cancels.yaml"
    out = tmp_path / "out.json"
    for command in (
        ["design", str(spec)],
        ["tune", str(spec)],
        ["sweep-q", "--gamma", "1e8,1e8,1e8,1e8", "--from", "0.5", "--to", "0.95", "-n", "5"],
    ):
        result = runner.invoke(app, [*command, "-o", str(out)])
        assert result.exit_code == 3, (command, result.output)
        assert "the numbers leave floating point" in result.stderr and "a_4 = q + Kd*" in result.stderr
        assert "internal check failed" not in result.stderr and not out.exists()
