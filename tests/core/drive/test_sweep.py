"""cdm sweep-q: agreement with cdm design, infeasible rows, physical sweeps, pictures, bad options."""

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app

runner = CliRunner()
SPECS = Path(__file__).resolve().parents[3] / "specs"

REQUIRED_COLUMNS = [
    "q",
    "tau1",
    "tau2",
    "Kp",
    "Ki",
    "Kd",
    "Td",
    "phase_margin_deg",
    "gain_margin",
    "ms",
    "mt",
    "stable",
    "load_overshoot_pct",
    "load_rise_time",
    "drive_overshoot_pct",
    "drive_rise_time",
    "feasible",
]


def _sweep(*args):
    """The JSON of a sweep; it exits 1 exactly when some row misses the spec (benchmark-drive's
    target and requirements are missed at some plants of a sweep)."""
    result = runner.invoke(app, ["sweep-q", *args, "--format", "json"])
    assert result.exit_code in (0, 1), result.output
    data = json.loads(result.stdout)
    assert result.exit_code == (0 if data["all_met"] else 1), result.output
    return data


def _design(spec_text, tmp_path):
    spec = tmp_path / "point.yaml"
    spec.write_text(spec_text)
    result = runner.invoke(app, ["design", str(spec), "--format", "json"])
    assert result.exit_code in (0, 1), result.output
    return json.loads(result.stdout)


def _close(a, b, rel):
    if a is None or b is None:
        return a is b
    return a == pytest.approx(b, rel=rel, abs=1e-12)


def test_rows_agree_with_cdm_design(tmp_path):
    """Each row is the design `cdm design` computes for the same q, to 1e-9 relative."""
    data = _sweep("--from", "0.26", "--to", "0.9", "--points", "6", "--gamma", "2.5,2,2,2")
    for row in data["rows"]:
        single = _design(f"plant:\n  q: {row['q']!r}\n", tmp_path)
        for gain in ("Kp", "Ki", "Kd", "Td"):
            assert _close(row[gain], single["gains"]["normalized"][gain], 1e-12)
        assert row["tau2"] == pytest.approx(single["tau"]["tau2"], rel=1e-14)
        robustness = single["robustness"]
        assert row["phase_margin_deg"] == pytest.approx(robustness["phase_margin_deg"], abs=1e-9)
        for key in ("gain_margin", "ms", "mt", "stable"):
            assert _close(row[key], robustness[key], 1e-9), key
        for output in ("load", "drive"):
            metrics = single["response"][output]
            assert row[f"{output}_rise_time"] == pytest.approx(metrics["rise_time_s"], rel=1e-9)
            assert row[f"{output}_settling_time"] == pytest.approx(metrics["settling_time_s"], rel=1e-9)
            assert row[f"{output}_overshoot_pct"] == pytest.approx(metrics["overshoot_pct"], abs=1e-9)


def test_range_across_the_bound_keeps_infeasible_rows():
    data = _sweep("--from", "0.1", "--to", "0.4", "--points", "7")
    assert [row["q"] for row in data["rows"]] == pytest.approx(np.linspace(0.1, 0.4, 7))
    for row in data["rows"]:
        assert row["feasible"] is (row["q"] >= 0.25)
        if not row["feasible"]:
            assert row["Kp"] is None and row["tau2"] is None and row["stable"] is False
    assert data["q_bound"] == 0.25


def test_general_bound_of_34_follows_gamma():
    """q >= 4/(g4 g3^2 g2): 4/(3 * 2.2^2 * 2) = 0.1377..."""
    data = _sweep("--from", "0.1", "--to", "0.2", "--points", "11", "--gamma", "2.5,2,2.2,3")
    bound = 4 / (3 * 2.2**2 * 2)
    assert data["q_bound"] == pytest.approx(bound, rel=1e-15)
    assert all(row["feasible"] is (row["q"] >= bound) for row in data["rows"])


@pytest.mark.parametrize("param, start, stop", [("Jl", "0.001", "0.003"), ("Ks", "10", "100")])
def test_physical_parameter_sweep_matches_design(param, start, stop, tmp_path):
    """Ks leaves q unchanged: the sweep still has one row per value (q broadcast)."""
    data = _sweep(str(SPECS / "benchmark-drive.yaml"), "--param", param, "--from", start, "--to", stop, "--points", "3")
    assert data["parameter"] == param and len(data["rows"]) == 3
    for row in data["rows"]:
        plant = {"Jm": 4.016e-3, "Jl": 2.4e-3, "Ks": 39.2, param: row[param]}
        single = _design("plant:\n" + "".join(f"  {k}: {v!r}\n" for k, v in plant.items()), tmp_path)
        assert row["q"] == pytest.approx(single["plant"]["q"], rel=1e-15)
        assert row["omega_a"] == pytest.approx(single["plant"]["omega_a"], rel=1e-15)
        for gain in ("Kp", "Ki", "Kd"):
            assert row[f"{gain}_physical"] == pytest.approx(single["gains"]["physical"][gain], rel=1e-12)
        assert row["Td_physical_s"] == pytest.approx(single["gains"]["physical"]["Td"], rel=1e-12)
        assert row["load_rise_time_s"] == pytest.approx(single["response"]["load"]["rise_time_s"], rel=1e-9)
        assert row["drive_rise_time_s"] == pytest.approx(single["response"]["drive"]["rise_time_s"], rel=1e-9)


def test_plants_leaving_floating_point_are_infeasible_rows():
    """Ks = 1e308 with Jl = 2.4e-3: Ks/Jl overflows, so w_a = inf; such a row has no design,
    never physical times of 0 s; Ks = 1e300 still has one (w_a = sqrt(1e300/2.4e-3) = 2.04e151)."""
    data = _sweep(
        str(SPECS / "benchmark-drive.yaml"), "--param", "Ks", "--from", "1e300", "--to", "1e308", "--points", "3"
    )
    first, *rest = data["rows"]
    assert first["feasible"] and first["omega_a"] == pytest.approx(np.sqrt(1e300 / 2.4e-3), rel=1e-15)
    for row in rest:
        assert row["feasible"] is False and row["tau_s"] is None and row["load_rise_time_s"] is None


def test_csv_columns_and_unbounded_gain_margin():
    result = runner.invoke(app, ["sweep-q", "--from", "0.2", "--to", "0.3", "--points", "5", "-f", "csv"])
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    assert set(REQUIRED_COLUMNS) <= set(rows[0])
    assert rows[0]["feasible"] == "false" and rows[0]["Kp"] == "" and rows[2]["feasible"] == "true"
    # No genuine phase crossing: unbounded, an empty cell as null in JSON.
    assert rows[2]["q"] == "0.25" and rows[2]["gain_margin"] == "" and rows[2]["stable"] == "true"


@pytest.mark.parametrize("suffix, signature", [(".png", b"\x89PNG"), (".svg", b"<?xml")])
def test_plot_is_written(tmp_path, suffix, signature):
    picture = tmp_path / f"sweep{suffix}"
    result = runner.invoke(
        app,
        [
            "sweep-q",
            "--points",
            "40",
            "--from",
            "0.2",
            "-f",
            "csv",
            "-o",
            str(tmp_path / "s.csv"),
            "--plot",
            str(picture),
        ],
    )
    assert result.exit_code == 0, result.output
    assert picture.read_bytes().startswith(signature) and picture.stat().st_size > 10_000


@pytest.mark.parametrize(
    "args, message",
    [
        (["--from", "0.9", "--to", "0.5"], "need 0 < --from <= --to < 1 for q, got 0.9 and 0.5"),
        (["--from", "0", "--to", "0.5"], "0 < --from"),
        (["--to", "1.0"], "< 1"),
        (["--gamma", "2.5,2,2"], "four positive"),
        (["--gamma", "2.5,x,2,2"], "comma-separated"),
        (["--gamma", "2.5,-2,2,2"], "positive and finite"),
        (["--param", "Jl"], "--param needs a SPEC"),
        (["--points", "0"], "points"),
        (["--plot", "out.pdf"], ".png or .svg"),
        ([str(SPECS / "benchmark-drive.yaml"), "--param", "Kss", "--from", "1", "--to", "2"], "Jm, Jl, Ks"),
        ([str(SPECS / "benchmark-drive.yaml"), "--param", "Jl", "--from", "-1", "--to", "2"], "positive"),
        ([str(SPECS / "benchmark-drive.yaml")], "--param, --from and --to"),
        ([str(SPECS / "paper-q04.yaml"), "--param", "q", "--from", "0.5", "--to", "1.5"], "(0, 1)"),
    ],
)
def test_bad_options_exit_2_and_write_nothing(args, message, tmp_path):
    out = tmp_path / "s.csv"
    result = runner.invoke(app, ["sweep-q", *args, "-o", str(out)])
    assert result.exit_code == 2
    assert message in result.output
    assert "Traceback" not in result.output
    assert not out.exists()


def test_progress_is_reported_in_chunks_and_shown_only_on_a_terminal(monkeypatch):
    import io

    from cdm_cli.cli.common import Progress
    from cdm_cli.core.drive.sweep import sweep_mipd
    from cdm_cli.core.drive.twomass import TwoMassPlant

    calls = []
    sweep_mipd(
        TwoMassPlant.from_q(np.linspace(0.3, 0.9, 4500)),
        (2.5, 2, 2, 2),
        lambda done, total: calls.append((done, total)),
    )
    assert [done for done, _ in calls] == sorted(done for done, _ in calls) and calls[-1] == (4500, 4500)

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    monkeypatch.setattr("sys.stderr", Terminal())
    shown = Progress(5000, "sweeping")
    shown(2500, 5000)
    shown.close()
    assert shown._bar is not None
    monkeypatch.setattr("sys.stderr", io.StringIO())
    assert Progress(5000, "sweeping")._bar is None
    assert Progress(10, "sweeping")._bar is None


def test_streamed_sweep_is_the_whole_sweep(monkeypatch):
    """sweep-q writes CSV and JSON block by block (core.drive.sweep.sweep_blocks): with chunks of 7
    points and blocks of 14, the rows and the bytes are those of one sweep_mipd over all 40
    points. (The drive metrics of a chunk share one grid, whose horizon depends on the chunk,
    so a block is a whole number of chunks: then the rows agree to the last bit.)"""
    import json as json_module

    import cdm_cli.core.drive.sweep as sweep_module
    from cdm_cli.core.drive.sweep import sweep_blocks, sweep_mipd
    from cdm_cli.core.drive.twomass import TwoMassPlant
    from cdm_cli.report.encode import sweep_to_csv
    from cdm_cli.report.serialize import sweep_columns

    assert sweep_module.BLOCK % sweep_module.CHUNK == 0
    monkeypatch.setattr(sweep_module, "CHUNK", 7)
    qs = np.linspace(0.2, 0.95, 40)
    whole = sweep_columns(sweep_mipd(TwoMassPlant.from_q(qs), (2.5, 2, 2, 2)))
    parts = [sweep_columns(r) for r in sweep_blocks(TwoMassPlant.from_q(qs), (2.5, 2, 2, 2), block=14)]
    for name, column in whole.items():
        np.testing.assert_array_equal(np.concatenate([p[name] for p in parts]), column)
    monkeypatch.setattr(sweep_module, "BLOCK", 14)
    from typer.testing import CliRunner

    from cdm_cli.cli import app

    runner = CliRunner()
    streamed = runner.invoke(app, ["sweep-q", "--from", "0.2", "--to", "0.95", "-n", "40", "-f", "csv"])
    assert streamed.exit_code == 0
    from cdm_cli.api.drive import sweep_q

    whole_report = sweep_q(bounds=(0.2, 0.95), points=40)  # one sweep_mipd over all 40 points
    assert streamed.stdout == sweep_to_csv(whole_report.columns())
    as_json = runner.invoke(app, ["sweep-q", "--from", "0.2", "--to", "0.95", "-n", "40", "-f", "json"])
    rows = json_module.loads(as_json.stdout)["rows"]
    assert len(rows) == 40 and rows[-1]["q"] == whole["q"][-1]


def test_degenerate_points_are_flagged_and_exit_1():
    """Near q = 1 the nominal design has a phase margin far under 1 deg (the single design at the
    same q, a separate code path, says the same): such rows are degenerate, and the sweep exits 1
    in every format; an ordinary sweep has none."""
    import json as json_module

    from typer.testing import CliRunner

    from cdm_cli.cli import app
    from cdm_cli.core.drive.assessment import assess_design
    from cdm_cli.core.drive.twomass import TwoMassPlant, design_mipd

    runner = CliRunner()
    args = ["sweep-q", "--from", "0.99999999", "--to", "0.999999999", "-n", "2"]
    as_json = runner.invoke(app, args + ["-f", "json"])
    rows = json_module.loads(as_json.stdout)["rows"]
    single = assess_design(design_mipd(TwoMassPlant.from_q(0.99999999))).margins.phase_margin_deg
    assert rows[0]["phase_margin_deg"] == pytest.approx(single, rel=1e-6) and single < 1.0
    assert as_json.exit_code == 1 and all(r["degenerate"] for r in rows)
    assert runner.invoke(app, args).exit_code == 1
    ordinary = runner.invoke(app, ["sweep-q", "-n", "20", "-f", "json"])
    assert ordinary.exit_code == 0 and not any(r["degenerate"] for r in json_module.loads(ordinary.stdout)["rows"])


def test_an_ending_signal_drops_the_queued_chunks(monkeypatch):
    """A signal's handler raises in the thread that waits on the chunks (here the progress callback
    raises in its place): the chunks still queued are dropped, not computed, so that the command ends
    at once. At most the chunk just read and the two in the workers' hands are computed, of the 40."""
    import threading
    import time

    from cdm_cli.core.drive import sweep
    from cdm_cli.core.drive.twomass import TwoMassPlant

    computed = []
    margins_rows = sweep.loop_margins_rows
    monkeypatch.setattr(sweep, "loop_margins_rows", lambda *a, **k: computed.append(1) or margins_rows(*a, **k))

    def ended(done, total):
        raise KeyboardInterrupt

    before = threading.active_count()
    with pytest.raises(KeyboardInterrupt):
        sweep.sweep_mipd(TwoMassPlant.from_q(np.linspace(0.3, 0.9, 40 * sweep.CHUNK)), (2.5, 2, 2, 2), ended)
    deadline = time.monotonic() + 60
    while threading.active_count() > before and time.monotonic() < deadline:
        time.sleep(0.05)  # the chunks in the workers' hands run to their end
    assert threading.active_count() == before
    assert 1 <= len(computed) <= 4
