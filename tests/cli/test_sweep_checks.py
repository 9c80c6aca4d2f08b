"""`cdm sweep-q` with a spec checks the spec's target and requirements on each row as `cdm design`
checks the design of that row's plant: the reference for every flag and figure of a row is the
JSON of `cdm design` run on the spec with the swept field set to the row's value (a separate
code path: one design, scalar margins and step responses, the one-plant drive as built)."""

import copy
import json

import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app

runner = CliRunner()

# A physical drive with damping, friction, torque lag and delay, and a target and requirements
# that some plants of the sweep meet and some miss, each by more than 1 % (the figures below).
DRIVE = {
    "name": "sweep-checks",
    "plant": {"Jm": 4.016e-3, "Jl": 2.4e-3, "Ks": 39.2, "cs": 0.02, "bl": 0.001},
    "target": {"rise_time": 0.042},  # s, load: met up to Jl = 3.5e-3 (0.0401 s), missed from 4e-3 (0.0431 s)
    "requirements": {"phase_margin_min_deg": 12, "ms_max": 5.2},  # as built: PM 7.3 deg at 2e-3, 12.7 at 2.5e-3
    "actuator": {"torque_lag_s": 5e-4},
    "sensor": {"delay_s": 2e-4},
    "disturbance": {"load_torque": 0.5},
}


def _run(tmp_path, name, spec, *args):
    path = tmp_path / name
    path.write_text(json.dumps(spec))  # JSON is YAML
    result = runner.invoke(app, [*args[:1], str(path), *args[1:], "-f", "json"])
    return result


def _design(tmp_path, spec, field, value):
    point = copy.deepcopy(spec)
    point["plant"][field] = value
    result = _run(tmp_path, "point.yaml", point, "design")
    assert result.exit_code in (0, 1, 3), result.output
    return result.exit_code, json.loads(result.stdout) if result.exit_code != 3 else None


def _close(a, b, rel):
    return (a is None and b is None) or a == pytest.approx(b, rel=rel)


def test_each_row_is_judged_as_cdm_design_judges_its_design(tmp_path):
    sweep = _run(
        tmp_path, "spec.yaml", DRIVE, "sweep-q", "--param", "Jl", "--from", "1.5e-3", "--to", "4.5e-3", "-n", "7"
    )
    data = json.loads(sweep.stdout)
    rows = data["rows"]
    assert [r["met"] for r in rows] == [False, False, False, True, True, False, False]  # the figures above
    for row in rows:
        code, design = _design(tmp_path, DRIVE, "Jl", row["Jl"])
        assert row["met"] is design["all_met"] and code == (0 if design["all_met"] else 1)
        ideal = {c["name"]: c for c in design["requirements"]}
        actual = {c["name"]: c for c in design["actual"]["requirements"]}
        assert row["ideal_target_rise_time_s_met"] is design["target"]["met"]
        for name in ("phase_margin_min_deg", "ms_max"):
            assert row[f"ideal_{name}_met"] is ideal[name]["met"]
            assert row[f"as_built_{name}_met"] is actual[name]["met"]
        assert row["ideal_met"] is (design["target"]["met"] and all(c["met"] for c in ideal.values()))
        assert row["as_built_met"] is all(c["met"] for c in actual.values())
        # the figures the flags judge: ideal to 1e-9 (core.drive.sweep against assess_design), as built
        # to 1e-6 (core.drive.as_built_rows against the one-plant margins, tested to 1e-9 there)
        assert _close(row["load_rise_time_s"], design["target"]["achieved_rise_time_s"], 1e-9)
        assert _close(row["phase_margin_deg"], ideal["phase_margin_min_deg"]["value"], 1e-9)
        assert _close(row["ms"], ideal["ms_max"]["value"], 1e-9)
        assert _close(row["as_built_phase_margin_deg"], actual["phase_margin_min_deg"]["value"], 1e-6)
        assert _close(row["as_built_ms"], actual["ms_max"]["value"], 1e-6)
    summary = data["summary"]
    assert summary["rows"] == 7 and summary["met"] == 2 and summary["share_met"] == pytest.approx(2 / 7)
    assert [(r["first"], r["last"]) for r in summary["missed_rows"]] == [(0, 2), (5, 6)]
    assert data["all_met"] is False and sweep.exit_code == 1
    assert "5 of 7 rows of the sweep miss the spec" in sweep.stderr and "rows 0-2 (Jl 0.0015 to 0.0025)" in sweep.stderr


def test_rows_without_a_design_miss_a_stated_spec(tmp_path):
    """paper-q04 (target 5.0 normalized, overshoot 1 %, PM 45 deg) over q from 0.2 to 0.9: below the
    bound 1/4 of (34) `cdm design` has no design (exit 3) and the row misses the spec; every other
    row is met or missed as `cdm design` of its q says."""
    spec = {
        "plant": {"q": 0.4},
        "target": {"rise_time": 5.0},
        "requirements": {"overshoot_max_pct": 1, "phase_margin_min_deg": 45},
    }
    sweep = _run(tmp_path, "spec.yaml", spec, "sweep-q", "--param", "q", "--from", "0.2", "--to", "0.9", "-n", "8")
    data = json.loads(sweep.stdout)
    flags = []
    for row in data["rows"]:
        code, design = _design(tmp_path, spec, "q", row["q"])
        assert row["met"] is (code == 0)
        assert row["feasible"] is (code != 3)
        flags.append(row["met"])
    assert True in flags and False in flags[1:]  # the spec is met at some q and missed at others with a design
    assert data["summary"]["infeasible"] == 1 and sweep.exit_code == 1


def test_a_sweep_that_meets_its_spec_exits_0(tmp_path):
    spec = copy.deepcopy(DRIVE)
    spec["target"]["rise_time"] = 0.05
    sweep = _run(tmp_path, "spec.yaml", spec, "sweep-q", "--param", "Jl", "--from", "3e-3", "--to", "3.5e-3", "-n", "3")
    data = json.loads(sweep.stdout)
    assert sweep.exit_code == 0 and data["all_met"] is True and data["summary"]["missed_rows"] == []
    assert all(r["met"] for r in data["rows"]) and sweep.stderr == ""


def test_without_a_stated_spec_rows_without_a_design_are_the_map(tmp_path):
    """No target, no requirement: a row below the bound of (34) is a row of the map (exit 0, as a
    sweep without a spec), and `met` is the design's stability and non-degeneracy."""
    result = runner.invoke(app, ["sweep-q", "--from", "0.2", "--to", "0.3", "-n", "3", "-f", "json"])
    data = json.loads(result.stdout)
    assert result.exit_code == 0 and [r["met"] for r in data["rows"]] == [False, True, True]
    assert data["summary"]["infeasible"] == 1 and data["summary"]["missed_rows"] == [] and data["all_met"] is True
