"""The command line: JSON contract, exit codes, bad specs, no half-written files."""

import copy
import csv
import functools
import io
import json
import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app

DATA = Path(__file__).resolve().parents[1] / "data"
SPECS = Path(__file__).resolve().parents[2] / "specs"
runner = CliRunner()

CONTRACT = [
    ("plant", "q"),
    ("plant", "omega_a"),
    ("plant", "omega_r"),
    ("tau", "tau1"),
    ("tau", "tau2"),
    ("tau", "chosen"),
    ("tau", "min"),
    ("tau", "max"),
    ("tau", "physical_s"),
    *[("gains", kind, g) for kind in ("normalized", "physical") for g in ("Kp", "Ki", "Kd", "Td")],
    *[("response", out, k) for out in ("load", "drive") for k in ("rise_time_s", "settling_time_s", "overshoot_pct")],
    *[("robustness", k) for k in ("phase_margin_deg", "gain_margin", "ms", "mt", "stable")],
    ("target", "rise_time_s"),
    ("target", "achieved_rise_time_s"),
    ("target", "met"),
]


def _design_json(spec: Path, *extra: str):
    """`cdm design SPEC --format json`: (result, data). The example specs do not change during
    the run, so each of their designs is computed once; a test gets its own copy of the data."""
    if spec.parent == SPECS:
        result, data = _example_design_json(spec, extra)
        return result, copy.deepcopy(data)
    result = runner.invoke(app, ["design", str(spec), "--format", "json", *extra])
    return result, (json.loads(result.stdout) if result.stdout.strip() else None)


@functools.cache
def _example_design_json(spec: Path, extra: tuple[str, ...]):
    result = runner.invoke(app, ["design", str(spec), "--format", "json", *extra])
    return result, (json.loads(result.stdout) if result.stdout.strip() else None)


def _get(data, path):
    for key in path:
        data = data[key]
    return data


def test_json_contract_and_paper_values_at_q_quarter():
    result, data = _design_json(SPECS / "paper-q025.yaml")
    assert result.exit_code == 0, result.output
    physical = _design_json(SPECS / "benchmark-drive.yaml")[1]
    for path in CONTRACT:
        _get(physical, path)
    assert data["tau"]["tau1"] == data["tau"]["tau2"] == 5.0
    assert data["gains"]["normalized"] == pytest.approx({"Kp": 0.9375, "Ki": 0.1875, "Kd": 0.6875, "Td": 0.9375})
    # A normalized spec has no physical units: physical gains and tau in s are null, times normalized.
    assert data["gains"]["physical"] is None and data["tau"]["physical_s"] is None
    assert data["plant"]["time_unit"] == "normalized" and physical["plant"]["time_unit"] == "s"
    # Normalized model: w_a = 1, w_r = 1/sqrt(q) = 2 (14).
    assert data["plant"]["omega_a"] == 1.0 and data["plant"]["omega_r"] == pytest.approx(2.0)
    # Load speed is the all-pole nominal 5th-order loop: rise time = 1.1160 tau (Theorem 4).
    assert data["response"]["load"]["rise_time_s"] == pytest.approx(1.1160 * 5, abs=5 * 5e-5)
    assert data["target"]["met"] is True
    assert data["robustness"]["gain_margin"] is None  # infinite: no genuine phase crossing


def test_physical_drive_reports_seconds():
    result, data = _design_json(SPECS / "benchmark-drive.yaml")
    assert result.exit_code == 0, result.output
    wa = data["plant"]["omega_a"]
    assert data["tau"]["physical_s"] == pytest.approx(data["tau"]["tau2"] / wa, rel=1e-14)
    assert data["gains"]["physical"]["Td"] == pytest.approx(data["gains"]["normalized"]["Td"] / wa, rel=1e-14)


def test_unmet_requirement_exits_1_and_still_reports(tmp_path):
    out = tmp_path / "q08.json"
    result = runner.invoke(app, ["design", str(SPECS / "paper-q08.yaml"), "-f", "json", "-o", str(out)])
    assert result.exit_code == 1
    data = json.loads(out.read_text())
    check = {c["name"]: c for c in data["requirements"]}["phase_margin_min_deg"]
    assert check["met"] is False and check["value"] == pytest.approx(7.5379, abs=1e-3)
    assert any("Kd*" in w for w in data["warnings"])


def test_unmet_target_exits_1_and_says_what_is_reachable(tmp_path):
    spec = tmp_path / "fast.yaml"
    spec.write_text("plant:\n  q: 0.6\ntarget:\n  rise_time: 1.0\n")
    result, data = _design_json(spec)
    assert result.exit_code == 1
    assert data["target"]["met"] is False
    assert data["target"]["achieved_rise_time_s"] > 1.0
    assert "forced by (32)" in data["target"]["note"]


def test_drive_output_target(tmp_path):
    spec = tmp_path / "drive.yaml"
    spec.write_text("plant:\n  q: 0.6\ntarget:\n  rise_time: 10\n  output: drive\n")
    _, data = _design_json(spec)
    assert data["target"]["achieved_rise_time_s"] == data["response"]["drive"]["rise_time_s"]


def test_csv_has_one_header_and_one_row_with_the_same_numbers():
    result = runner.invoke(app, ["design", str(SPECS / "paper-q04.yaml"), "-f", "csv"])
    assert result.exit_code == 0
    rows = list(csv.DictReader(io.StringIO(result.stdout)))
    assert len(rows) == 1
    _, data = _design_json(SPECS / "paper-q04.yaml")
    assert float(rows[0]["gains.normalized.Kd"]) == data["gains"]["normalized"]["Kd"]
    assert float(rows[0]["robustness.phase_margin_deg"]) == data["robustness"]["phase_margin_deg"]


def test_table_output_names_the_gains():
    result = runner.invoke(app, ["design", str(SPECS / "paper-q04.yaml")])
    assert result.exit_code == 0
    for word in ("Kp", "Ki", "Kd", "Td", "phase margin", "tau2"):
        assert word in result.stdout


def _bad_specs():
    return sorted(p for p in (DATA / "bad").iterdir()) + [DATA / "bad" / "no-such-file.yaml"]


@pytest.mark.parametrize("spec", _bad_specs(), ids=lambda p: p.name)
def test_bad_spec_exits_2_with_one_message_and_writes_nothing(spec, tmp_path):
    out = tmp_path / "out.json"
    result = runner.invoke(app, ["design", str(spec), "-f", "json", "-o", str(out)])
    assert result.exit_code == 2
    assert result.stderr.startswith("cdm: error: " + str(spec))
    assert "Traceback" not in result.output
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("spec", sorted((DATA / "infeasible").iterdir()), ids=lambda p: p.name)
def test_infeasible_spec_exits_3(spec, tmp_path):
    out = tmp_path / "out.json"
    result = runner.invoke(app, ["design", str(spec), "-o", str(out)])
    assert result.exit_code == 3
    assert "Traceback" not in result.output
    assert not out.exists()


def test_below_bound_message_names_q_the_bound_and_ip():
    result = runner.invoke(app, ["design", str(DATA / "infeasible" / "q-below-bound.yaml")])
    assert "q = 0.2" in result.stderr and "0.25" in result.stderr and "IP controller" in result.stderr


def test_bad_command_line_exits_2():
    assert runner.invoke(app, ["design", str(SPECS / "paper-q04.yaml"), "--format", "xml"]).exit_code == 2
    assert runner.invoke(app, ["design"]).exit_code == 2
    assert runner.invoke(app, ["no-such-command"]).exit_code == 2


def test_output_into_a_missing_folder_is_a_clear_error(tmp_path):
    result = runner.invoke(app, ["design", str(SPECS / "paper-q04.yaml"), "-o", str(tmp_path / "nope" / "x.json")])
    assert result.exit_code == 2 and "does not exist" in result.stderr


def test_init_writes_a_spec_that_design_accepts(tmp_path):
    spec = tmp_path / "starter.yaml"
    assert runner.invoke(app, ["init", str(spec)]).exit_code == 0
    result, data = _design_json(spec)
    assert result.exit_code == 0, result.output
    assert data["name"] == "my-drive"
    again = runner.invoke(app, ["init", str(spec)])
    assert again.exit_code == 2 and "--force" in again.stderr


def test_schema_command_prints_draft_07():
    result = runner.invoke(app, ["schema"])
    schema = json.loads(result.stdout)
    assert schema["$schema"] == "http://json-schema.org/draft-07/schema#"
    assert "plant" in schema["required"]


def test_every_command_has_help_text():
    for name, command in ((c.name, c) for c in app.registered_commands):
        assert command.help and len(command.help) > 20, name
        result = runner.invoke(app, [name or command.callback.__name__, "--help"])
        assert result.exit_code == 0


from hypothesis import HealthCheck, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

magnitude = st.floats(1e-300, 1e300)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(magnitude, magnitude, magnitude)
@example(jm=5103100113.0, jl=1.0, ks=3.5227471433109254e298)
def test_any_physical_drive_gets_a_report_or_a_message(tmp_path, jm, jl, ks):
    """Over 600 decades of inertia and stiffness: a design (0, 1) or an infeasible one (3), never a bug (4).
    The example exited 4: normalizing Ki by (torque unit x w_a) = 1.8e308 overflowed, Ki became 0,
    and the load-step response had a pole at s = 0."""
    spec = tmp_path / "drive.yaml"
    spec.write_text(f"plant:\n  Jm: {jm!r}\n  Jl: {jl!r}\n  Ks: {ks!r}\ntarget:\n  rise_time: 1.0\n")
    result = runner.invoke(app, ["design", str(spec), "-f", "json"])
    assert result.exit_code in (0, 1, 3), result.output
    if result.exit_code != 3:
        data = json.loads(result.stdout)
        # A report is never a report of nothing: every gain a finite number.
        assert all(v is not None for kind in ("normalized", "physical") for v in data["gains"][kind].values())
    else:
        assert result.stderr.startswith("cdm: error: ") and result.stdout == ""


def test_normalized_spec_labels_times_normalized_in_tables_and_plots(tmp_path):
    """The model (13) has w_a = 1 and no units: its times are t* = w_a t, not seconds."""
    picture = tmp_path / "q025.svg"
    table = tmp_path / "q025.txt"
    result = runner.invoke(app, ["design", str(SPECS / "paper-q025.yaml"), "--plot", str(picture), "-o", str(table)])
    assert result.exit_code == 0, result.output
    text = table.read_text()
    assert "step response (reference -> speed; rise 10-90 %, settling 2 %), normalized time" in " ".join(text.split())
    assert "tau used (normalized time)" in text
    assert "physical (15)-(18)" not in text and " s " not in text and "rad/s" not in text
    drawing = picture.read_text()
    assert "time (normalized, w_a = 1)" in drawing and "frequency (normalized, w_a = 1)" in drawing
    physical = tmp_path / "drive.txt"
    runner.invoke(app, ["design", str(SPECS / "benchmark-drive.yaml"), "-o", str(physical)])
    assert "physical (15)-(18)" in physical.read_text() and "rad/s" in physical.read_text()


@pytest.mark.parametrize(
    "spec, chosen", [("ip-q02.yaml", "forced"), ("ipd-q05.yaml", "forced"), ("q08-free-gamma4.yaml", "free")]
)
def test_tau_roots_of_32_only_for_mipd(spec, chosen):
    """tau1, tau2 are the roots of (32), which only the m-IPD design with assigned gamma_4 solves."""
    result, data = _design_json(SPECS / spec)
    assert data["tau"]["chosen"] == chosen and data["tau"]["tau1"] is None and data["tau"]["tau2"] is None
    _, mipd = _design_json(SPECS / "paper-q08.yaml")
    # (32) at q = 0.8, nominal gamma: tau^2 = q g4 g3^2 g2^2 g1^2 (1 +- sqrt(1 - 0.25/q)) / 2 = 80 (1 +- sqrt(0.6875)).
    assert mipd["tau"]["tau1"] == pytest.approx(math.sqrt(80 * (1 + math.sqrt(0.6875))), rel=1e-14)
    assert mipd["tau"]["tau2"] == pytest.approx(math.sqrt(80 * (1 - math.sqrt(0.6875))), rel=1e-12)
