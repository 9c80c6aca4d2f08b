"""`cdm export`: the generated C and Python are compiled, run on the test vectors of
`cdm simulate --sample-time`, and must reproduce them.

References. The vectors' torques are those of the simulation (the Python rendering of the same
program); the C must match them to 1e-12 relative in double and 1e-5 in float, the Python
module to 1e-12, the error taken relative to the largest |torque| of the run (the torque
passes through zero, where a pointwise relative error means nothing). The linear part is
checked against the Tustin difference equation of core.drive.discrete.sample_design, derived there
independently by substituting s = (2/T)(z - 1)/(z + 1) into the controller's polynomials.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cdm_cli.api import export, load_spec, simulate
from cdm_cli.api._shared import design_of
from cdm_cli.cli import app

ROOT = Path(__file__).resolve().parents[3]
SPEC = ROOT / "specs" / "measured-drive.yaml"
NAMES = sorted((ROOT / "tests" / "data" / "export-names").glob("*.yaml"))
CC = shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine")
FLAGS = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]
runner = CliRunner()

DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "controller.h"

int main(int argc, char **argv)
{
    char line[512];
    FILE *f;
    PREFIX_state s;
    if (argc != 2) return 2;
    f = fopen(argv[1], "r");
    if (f == NULL) return 2;
    if (fgets(line, sizeof line, f) == NULL) return 2; /* the header */
    PREFIX_init(&s);
    while (fgets(line, sizeof line, f) != NULL) {
        char *end;
        double reference = strtod(line, &end);
        double motor_speed = strtod(end + 1, &end);
        printf("%.17g\n", (double)PREFIX_step(&s, (REAL)reference, (REAL)motor_speed));
    }
    fclose(f);
    return 0;
}
"""


def _vectors(text: str) -> np.ndarray:
    rows = list(csv.reader(text.splitlines()))
    assert rows[0] == ["reference", "motor_speed", "torque"]
    return np.array([[float(v) for v in row] for row in rows[1:]])


def _compile_and_run(
    code: str, vectors_csv: str, folder: Path, prefix: str = "cdm_speed", single: bool = False
) -> np.ndarray:
    (folder / "controller.h").write_text(code)
    (folder / "driver.c").write_text(DRIVER.replace("PREFIX", prefix))
    (folder / "vectors.csv").write_text(vectors_csv)
    real = "float" if single else "double"
    # no -lm: the generated code needs nothing of libm
    build = subprocess.run(
        [CC, *FLAGS, f"-DREAL={real}", "-o", str(folder / "driver"), str(folder / "driver.c")],
        capture_output=True,
        text=True,
    )
    assert build.returncode == 0 and build.stderr == "", build.stderr
    ran = subprocess.run(
        [str(folder / "driver"), str(folder / "vectors.csv")], capture_output=True, text=True, check=True
    )
    return np.array([float(v) for v in ran.stdout.split()])


def _import(code: str, folder: Path, name: str = "speed_ctrl"):
    path = folder / f"{name}.py"
    path.write_text(code)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def measured():
    return export(SPEC, sample_time=1e-4, language="c")


def test_the_vectors_reach_the_limit_and_hold_a_load_step(measured):
    """The vectors show what firmware must do: a reference step into the limit, then a load step."""
    trace = measured.vectors.run.trace
    assert trace.saturated.any() and not trace.saturated[-100:].any()
    assert measured.vectors.run.scenario.load_torque == 0.5  # the spec's disturbance
    assert 0 < trace.load_at_s < trace.t[-1]
    table = _vectors(measured.vectors_csv())
    assert table.shape == (trace.t.size, 3)
    assert np.max(np.abs(table[:, 2])) == 5.0  # the spec's torque_max, reached exactly


def test_the_vectors_are_the_commands_of_cdm_simulate_sample_time(measured):
    """The CSV's columns are the simulation's reference, measured speed and command, sample for sample."""
    scenario = measured.vectors.run.scenario
    again = simulate(SPEC, reference=scenario.reference, load_torque=scenario.load_torque, sample_time=1e-4)
    table = _vectors(measured.vectors_csv())
    trace = again.run.trace
    assert np.array_equal(table[:, 1], trace.measured_speed) and np.array_equal(table[:, 2], trace.torque_command)


@needs_cc
def test_the_c_header_compiles_without_a_warning_and_reproduces_the_vectors_in_double(measured, tmp_path):
    table = _vectors(measured.vectors_csv())
    torque = _compile_and_run(measured.code, measured.vectors_csv(), tmp_path)
    scale = np.max(np.abs(table[:, 2]))
    assert torque.size == table.shape[0]
    assert np.max(np.abs(torque - table[:, 2])) <= 1e-12 * scale


@needs_cc
def test_the_float_header_reproduces_the_vectors_to_1e_5(tmp_path):
    report = export(SPEC, sample_time=1e-4, language="c", single=True, name="drive1")
    assert "double" not in report.code
    table = _vectors(report.vectors_csv())
    torque = _compile_and_run(report.code, report.vectors_csv(), tmp_path, prefix="drive1", single=True)
    scale = np.max(np.abs(table[:, 2]))
    assert np.max(np.abs(torque - table[:, 2])) <= 1e-5 * scale


@needs_cc
@pytest.mark.parametrize("anti_windup", ["back-calculation", "none"])
def test_every_anti_windup_compiles_and_matches(anti_windup, tmp_path):
    report = export(SPEC, sample_time=1e-4, anti_windup=anti_windup)
    table = _vectors(report.vectors_csv())
    torque = _compile_and_run(report.code, report.vectors_csv(), tmp_path)
    assert report.vectors.run.trace.saturated.any()
    assert np.max(np.abs(torque - table[:, 2])) <= 1e-12 * np.max(np.abs(table[:, 2]))
    assert report.vectors.to_dict()["scenario"]["anti_windup"] == anti_windup


def test_the_python_module_reproduces_the_vectors(tmp_path):
    report = export(SPEC, sample_time=1e-4, language="python")
    module = _import(report.code, tmp_path)
    table = _vectors(report.vectors_csv())
    controller = module.Controller()
    torque = np.array([controller.step(r, y) for r, y, _ in table])
    assert np.max(np.abs(torque - table[:, 2])) <= 1e-12 * np.max(np.abs(table[:, 2]))
    controller.reset()
    assert controller.step(table[0, 0], table[0, 1]) == table[0, 2]  # reset() is the state at rest
    assert "import" not in report.code  # dependency-free


def test_the_linear_controller_is_the_tustin_difference_equation_of_sample_design(tmp_path):
    """Without the limit the program is linear: its response to a random reference and speed equals
    that of u[k] = -a1 u[k-1] - ... + b_r . r - b_y . y from core.drive.discrete (Tustin), to 1e-10."""
    from cdm_cli.core.drive.discrete import sample_design

    spec = {"plant": {"Jm": 4.016e-3, "Jl": 2.4e-3, "Ks": 39.2}}
    report = export(spec, sample_time=1e-4, language="python", test_vectors=False)
    design, _ = design_of(load_spec(spec))
    sampled = sample_design(design, 1e-4, "tustin")
    a, br, by = (np.array(v) for v in (sampled.denominator, sampled.reference_numerator, sampled.feedback_numerator))
    rng = np.random.default_rng(7)
    r, y = rng.normal(size=400), rng.normal(size=400)
    controller = _import(report.code, tmp_path).Controller()
    ours = np.array([controller.step(rk, yk) for rk, yk in zip(r, y)])
    direct = np.zeros(r.size)
    for k in range(r.size):
        past = lambda x, i, k=k: x[k - i] if k >= i else 0.0  # noqa: E731
        direct[k] = sum(br[i] * past(r, i) - by[i] * past(y, i) for i in range(a.size)) - sum(
            a[i] * past(direct, i) for i in range(1, a.size)
        )
    assert np.max(np.abs(ours - direct)) <= 1e-10 * np.max(np.abs(direct))


def test_the_opening_comment_says_where_the_code_came_from(measured):
    import hashlib

    from cdm_cli import __version__

    head = measured.code.split("*/", 1)[0]
    digest = hashlib.sha256(SPEC.read_bytes()).hexdigest()
    for text in (
        'name "measured-drive"',
        digest,
        f"cdm {__version__}",
        "T = 0.0001 s",
        "Kp' =",
        "Kd' =",
        "ki_half =",
        "a_f =",
        "+-5.0 N m",
        "Anti-windup: clamp",
        "N m s/rad",
        "computation delay of 1",
    ):
        assert text in head, text
    assert "#include" not in measured.code and "malloc" not in measured.code


@needs_cc
@pytest.mark.parametrize("path", NAMES, ids=[p.stem for p in NAMES])
def test_a_hostile_spec_name_stays_inside_the_comment(path, tmp_path):
    """Each name of the corpus tries to end the comment (*/, triple quotes, newlines, a trigraph line
    splice, a final backslash) and add code; the C still compiles with -Werror to the same controller,
    and the Python module defines nothing but its own names."""
    c = export(path, sample_time=1e-4, test_vectors=False)
    python = export(path, sample_time=1e-4, language="python", test_vectors=False)
    plain = export(
        {"plant": {"Jm": 4.016e-3, "Jl": 2.4e-3, "Ks": 39.2}, "actuator": {"torque_max": 5.0}},
        sample_time=1e-4,
        test_vectors=False,
    )
    # the code after the comment is that of a spec without the name
    assert c.code.split(" */\n", 1)[1] == plain.code.split(" */\n", 1)[1]
    plain_python = export(
        {"plant": {"Jm": 4.016e-3, "Jl": 2.4e-3, "Ks": 39.2}, "actuator": {"torque_max": 5.0}},
        sample_time=1e-4,
        language="python",
        test_vectors=False,
    )
    assert python.code.split('\n"""', 1)[1] == plain_python.code.split('\n"""', 1)[1]
    head = c.code.split(" */\n", 1)[0]
    assert head.count("*/") == 0 and "??" not in head and "\\\n" not in head
    vectors = "reference,motor_speed,torque\n100.0,0.0,0\n100.0,1.0,0\n"
    torque = _compile_and_run(c.code, vectors, tmp_path)
    assert torque.size == 2
    module = _import(python.code, tmp_path, "hostile")
    names = {n for n in vars(module) if not n.startswith("__")}
    assert "INJECTED" not in names and "os" not in names
    assert names == {"Controller", "KI_HALF", "KP", "A_F", "B_F", "C_D", "TORQUE_MAX"}
    assert all(line.startswith("#") or not line for line in python.code.split('"""', 1)[0].splitlines())


def test_cli_done_when_the_measured_drive_exports_and_compiles(tmp_path):
    header, vectors = tmp_path / "speed_ctrl.h", tmp_path / "vectors.csv"
    result = runner.invoke(
        app,
        [
            "export",
            str(SPEC),
            "--sample-time",
            "1e-4",
            "--language",
            "c",
            "-o",
            str(header),
            "--test-vectors",
            str(vectors),
        ],
    )
    assert result.exit_code == 0, result.output
    assert "cdm simulate" in result.stderr and "--reference" in result.stderr
    if CC is not None:
        table = _vectors(vectors.read_text())
        torque = _compile_and_run(header.read_text(), vectors.read_text(), tmp_path)
        assert np.max(np.abs(torque - table[:, 2])) <= 1e-12 * np.max(np.abs(table[:, 2]))


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["--name", "2bad"], "--name"),
        (["--name", "int"], "C keyword"),
        (["--name", "a*/b"], "--name"),
        (["--language", "rust"], "--language"),
        (["--language", "python", "--float"], "--float"),
        (["--computation-delay", "-1"], "--computation-delay"),
        (["--sample-time", "0"], "--sample-time"),
        (["--tracking-time", "0.01"], "--anti-windup back-calculation"),
    ],
)
def test_cli_refuses_bad_options_with_exit_2(arguments, message, tmp_path):
    line = ["export", str(SPEC), "--sample-time", "1e-4", "-o", str(tmp_path / "x.h"), *arguments]
    if arguments[0] == "--sample-time":
        line = ["export", str(SPEC), "-o", str(tmp_path / "x.h"), *arguments]
    result = runner.invoke(app, line)
    assert result.exit_code == 2, result.output
    assert message in result.stderr
    assert not (tmp_path / "x.h").exists()


def test_cli_refuses_an_output_onto_the_spec_and_a_sampled_i_pd(tmp_path):
    result = runner.invoke(app, ["export", str(SPEC), "--sample-time", "1e-4", "-o", str(SPEC)])
    assert result.exit_code == 2 and "cannot write" in result.stderr
    spec = tmp_path / "ipd.yaml"
    spec.write_text("plant: {Jm: 4.016e-3, Jl: 2.4e-3, Ks: 39.2}\ncontroller: i-pd\n")
    result = runner.invoke(app, ["export", str(spec), "--sample-time", "1e-3"])
    assert result.exit_code == 2 and "pure derivative" in result.stderr


def test_cli_exit_1_when_the_sampled_loop_is_unstable(tmp_path):
    """At T = 0.01 s, 1.5 samples per resonance period, with a computation delay of 5 samples, the
    sampled loop diverges; the simulated speed grows without bound, which confirms the verdict."""
    result = runner.invoke(
        app, ["export", str(SPEC), "--sample-time", "1e-2", "--computation-delay", "5", "-o", str(tmp_path / "x.h")]
    )
    assert result.exit_code == 1, result.output
    assert "unstable" in result.stderr
    run = simulate(SPEC, sample_time=1e-2, computation_delay=5, limit=False, duration=20.0)
    speed = np.abs(run.run.trace.motor_speed)
    assert speed[-50:].max() > 1e3 * max(speed[:50].max(), 1.0)
    assert json.loads(json.dumps(run.to_dict()))["sampled"]["stable"] is False


def test_a_normalized_spec_is_refused_and_an_unstable_loop_gets_a_unit_step(tmp_path):
    """q alone has no units, so no firmware; an unstable sampled loop has no torque to 'reach the
    limit' with, and its vectors take a unit step (exit 1 says the loop is unstable)."""
    result = runner.invoke(app, ["export", str(ROOT / "specs" / "ip-q02.yaml"), "--sample-time", "0.01"])
    assert result.exit_code == 2 and "normalized plant" in result.stderr
    vectors = tmp_path / "v.csv"
    result = runner.invoke(
        app, ["export", str(SPEC), "--sample-time", "1", "-o", str(tmp_path / "x.h"), "--test-vectors", str(vectors)]
    )
    assert result.exit_code == 1 and "unstable" in result.stderr
    assert set(_vectors(vectors.read_text())[:, 0]) == {1.0}


def test_a_run_too_long_for_the_vectors_names_the_vectors(tmp_path):
    spec = tmp_path / "fast.yaml"
    spec.write_text("plant: {Jm: 4.016e-3, Jl: 2.4e-3, Ks: 39.2}\nactuator: {torque_max: 5.0}\n")
    result = runner.invoke(
        app,
        [
            "export",
            str(spec),
            "--sample-time",
            "1e-7",
            "-o",
            str(tmp_path / "x.h"),
            "--test-vectors",
            str(tmp_path / "v.csv"),
        ],
    )
    assert result.exit_code == 2 and "--test-vectors: their run" in result.stderr
    assert not (tmp_path / "x.h").exists() and not (tmp_path / "v.csv").exists()


@needs_cc
@pytest.mark.parametrize("single", [False, True])
def test_the_generated_test_driver_passes_the_vectors_and_fails_a_changed_one(single, tmp_path):
    header, vectors, driver = tmp_path / "speed_ctrl.h", tmp_path / "vectors.csv", tmp_path / "check.c"
    line = [
        "export",
        str(SPEC),
        "--sample-time",
        "1e-4",
        "-o",
        str(header),
        "--test-vectors",
        str(vectors),
        "--test-driver",
        str(driver),
    ] + (["--float"] if single else [])
    assert runner.invoke(app, line).exit_code == 0
    build = subprocess.run([CC, *FLAGS, "-o", str(tmp_path / "check"), str(driver)], capture_output=True, text=True)
    assert build.returncode == 0 and build.stderr == "", build.stderr
    ran = subprocess.run([str(tmp_path / "check"), str(vectors)], capture_output=True, text=True)
    assert ran.returncode == 0 and ran.stdout.startswith("6170 samples"), ran.stdout
    rows = vectors.read_text().splitlines()
    reference, speed, torque = rows[500].split(",")
    rows[500] = f"{reference},{speed},{float(torque) + (1e-3 if single else 1e-9)!r}"  # beyond the tolerance
    vectors.write_text("\n".join(rows) + "\n")
    assert subprocess.run([str(tmp_path / "check"), str(vectors)], capture_output=True).returncode == 1


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["--test-driver", "check.c"], "-o FILE.h"),
        (["--language", "python", "-o", "ctrl.py", "--test-driver", "check.c"], "--language c"),
        (["-o", 'bad"name.h', "--test-driver", "check.c"], "plain file"),
    ],
)
def test_the_test_driver_needs_a_plain_c_header(arguments, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["export", str(SPEC), "--sample-time", "1e-4", *arguments])
    assert result.exit_code == 2 and message in result.stderr, result.stderr
    assert not (tmp_path / "check.c").exists() and list(tmp_path.iterdir()) == []
