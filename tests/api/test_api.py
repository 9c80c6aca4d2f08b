"""The Python API: each report's to_dict() is its command's JSON, and to_control() is the same loop.

The python-control objects are checked against what the core computes by other
means: the closed-loop poles of the report, its margins and Ms, Mt, the ideal
drive of core/drive/as_built.py, and the normalized loop (35) of paper 000.
"""

import dataclasses
import doctest
import importlib
import json
import pkgutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import cdm_cli
from cdm_cli import api
from cdm_cli.api import _shared
from cdm_cli.cli import app
from cdm_cli.core.drive.as_built import DrivePlant
from cdm_cli.core.drive.twomass import loop_polynomials
from cdm_cli.errors import CdmError, InfeasibleDesign, SpecError
from cdm_cli.report.encode import to_json

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
DATA = ROOT / "tests" / "data"
DESIGN_SPECS = [
    "benchmark-drive",
    "ip-q02",
    "ipd-q05",
    "paper-q025",
    "paper-q04",
    "paper-q06",
    "paper-q08",
    "q08-free-gamma4",
]
SOLVE_SPECS = ["pid-paper001", "sixth-order-solve", "two-mass-general"]
runner = CliRunner()
PID_LOOP = {"plant": {"num": [1], "den": [0.25, 1, 2, 1.5, 0]}, "controller": {"Ac": [1, 0], "Bc": [0.5, 1, 0.2]}}


def _command(*args):
    """(exit code, parsed JSON or None, stderr) of one command; its warning filter does not leak."""
    with warnings.catch_warnings():
        result = runner.invoke(app, [*args, "--format", "json"])
    return result.exit_code, (json.loads(result.stdout) if result.stdout.strip() else None), result.stderr


def _spec(name: str) -> str:
    return str(SPECS / f"{name}.yaml")


def _json(report):
    """What the command would print for this report, parsed."""
    return json.loads(to_json(report.to_dict()))


# -- to_dict() is the command's JSON ----------------------------------------------------
@pytest.fixture(scope="module")
def designs():
    return {name: cdm_cli.design(_spec(name)) for name in DESIGN_SPECS}


@pytest.fixture(scope="module")
def tuned():
    """The one tune search of this module (the expensive call), shared by its tests."""
    return cdm_cli.tune(_spec("q08-free-gamma4"), objective="ms")


@pytest.mark.parametrize("name", DESIGN_SPECS)
def test_design_json_is_the_command_json(name, designs):
    code, data, _ = _command("design", _spec(name))
    report = designs[name]
    assert _json(report) == data == report.to_dict()
    # The command exits 1 exactly where the report says a requirement or the target fails.
    assert code == (0 if report.all_met else 1)
    assert report.all_met == data["all_met"]


@pytest.mark.parametrize("method", ["tustin", "zoh"])
def test_sampled_design_json_is_the_command_json(method):
    code, data, _ = _command("design", _spec("benchmark-drive"), "--sample-time", "0.002", "--method", method)
    report = cdm_cli.design(_spec("benchmark-drive"), sample_time=0.002, method=method)
    assert _json(report) == data
    assert data["discrete"]["method"] == method and data["discrete"]["sample_time_s"] == 0.002
    assert code == (0 if report.all_met else 1)


@pytest.mark.parametrize(
    "args, kwargs",
    [
        ((), {}),
        (
            ("--from", "0.1", "--to", "0.9", "--points", "17", "--gamma", "2.5,2,2.2,3"),
            {"bounds": (0.1, 0.9), "points": 17, "gamma": [2.5, 2, 2.2, 3]},
        ),
        (
            (_spec("benchmark-drive"), "--param", "Jl", "--from", "0.001", "--to", "0.02", "--points", "9", "--log"),
            {"spec": _spec("benchmark-drive"), "param": "Jl", "bounds": (0.001, 0.02), "points": 9, "log": True},
        ),
        (
            (_spec("paper-q06"), "--param", "q", "--from", "0.2", "--to", "0.9", "--points", "8"),
            {"spec": _spec("paper-q06"), "param": "q", "bounds": (0.2, 0.9), "points": 8},
        ),
    ],
    ids=["default", "q-range-gamma", "physical-Jl-log", "normalized-q"],
)
def test_sweep_json_is_the_command_json(args, kwargs):
    code, data, _ = _command("sweep-q", *args)
    report = cdm_cli.sweep_q(**kwargs)
    assert code == (0 if report.all_met else 1)  # the specs' targets and requirements are missed at some rows
    assert _json(report) == data == report.to_dict()
    assert len(data["rows"]) == data["points"]


@pytest.mark.parametrize("free", ["gamma3,gamma4", ["gamma4", "gamma3"], None])
def test_tune_with_gamma3_free_searches_gamma3(free, monkeypatch):
    """free=gamma3,gamma4 (or the spec's free) reaches the gamma_3 search with gamma_1, gamma_2
    only, as the command does; the search itself is tested in test_tune.py."""
    import cdm_cli.core.drive.tune as core_tune

    calls = []

    def search(plant, gamma12, objective, overshoot, rise, spec=None, search=None):
        calls.append((float(plant.q), list(gamma12), objective, overshoot, rise))
        raise InfeasibleDesign("stopped here")

    monkeypatch.setattr(core_tune, "tune_free_gamma3_gamma4", search)
    spec = {"plant": {"q": 0.7}, "gamma": [2.4, 2.1], "free": ["gamma3", "gamma4"]}
    with pytest.raises(InfeasibleDesign, match="stopped here"):
        cdm_cli.tune(spec, objective="ms", overshoot_max_pct=1, rise_time_max_s=9.0, free=free)
    assert calls == [(0.7, [2.4, 2.1], "ms", 1.0, 9.0)]


def test_sweep_blocks_are_the_sweep(monkeypatch):
    """sweep_q_blocks, with chunks of 7 points and blocks of 14 (a whole number of chunks, as
    core.drive.sweep requires): the rows of the blocks, in order, are those of sweep_q, and every
    block carries the whole sweep's meta fields."""
    import cdm_cli.core.drive.sweep as sweep_module

    monkeypatch.setattr(sweep_module, "CHUNK", 7)
    monkeypatch.setattr(sweep_module, "BLOCK", 14)
    kwargs = {"spec": _spec("benchmark-drive"), "param": "Ks", "bounds": (10.0, 80.0), "points": 40}
    whole = cdm_cli.sweep_q(**kwargs).to_dict()
    blocks = [block.to_dict() for block in cdm_cli.sweep_q_blocks(**kwargs)]
    assert [len(b["rows"]) for b in blocks] == [14, 14, 12]
    assert [row for b in blocks for row in b["rows"]] == whole["rows"]
    after = ("rows", "summary", "all_met")  # the verdict of a block is that of the rows up to its end
    meta = {k: v for k, v in whole.items() if k not in after}
    assert meta["points"] == 40 and all({k: v for k, v in b.items() if k not in after} == meta for b in blocks)
    assert [b["summary"]["rows"] for b in blocks] == [14, 28, 40]
    assert blocks[-1]["summary"] == whole["summary"] and blocks[-1]["all_met"] == whole["all_met"]


def test_a_sweep_without_a_feasible_point_is_refused_as_the_command_refuses_it():
    """Below the bound of (34) everywhere: InfeasibleDesign (the command's exit 3, same message),
    from sweep_q_blocks before any block is computed."""
    code, data, stderr = _command("sweep-q", "--from", "0.1", "--to", "0.2", "--points", "5")
    assert code == 3 and data is None
    for call in (cdm_cli.sweep_q, cdm_cli.sweep_q_blocks):
        with pytest.raises(InfeasibleDesign) as refused:
            call(bounds=(0.1, 0.2), points=5)
        assert f"cdm: error: {refused.value}\n" == stderr


def test_a_bad_parameter_is_named_as_each_layer_spells_it():
    """The spec's plant says why a field cannot be swept or varied; the API names its argument
    `param`, the command line its option --param."""
    with pytest.raises(cdm_cli.ArgumentError) as refused:
        cdm_cli.vary(_spec("paper-q06"), "Jm")
    why = "this spec's plant is given by q (and the drive as built by cs, bl, torque_lag_s, delay_s)"
    assert str(refused.value) == f"param Jm: {why}" and refused.value.arguments == ("param",)
    code, _, stderr = _command("vary", _spec("paper-q06"), "--param", "Jm")
    assert code == 2 and stderr == f"cdm: error: --param Jm: {why}\n"


def test_sweep_reports_its_progress():
    calls = []
    report = cdm_cli.sweep_q(bounds=(0.2, 0.9), points=50, progress=lambda done, total: calls.append((done, total)))
    feasible = int(sum(row["feasible"] for row in report.to_dict()["rows"]))
    assert calls and calls[-1] == (feasible, feasible) and 0 < feasible < 50


def test_a_sample_time_for_the_ipd_controller_is_refused():
    with pytest.raises(CdmError, match="pure derivative"):
        cdm_cli.design(_spec("ipd-q05"), sample_time=0.01)
    assert _command("design", _spec("ipd-q05"), "--sample-time", "0.01")[0] == 2


def test_tune_json_is_the_command_json(tuned):
    code, data, _ = _command("tune", _spec("q08-free-gamma4"), "--objective", "ms")
    assert code == 0
    assert _json(tuned) == data
    assert data["search"]["objective"] == "ms" and data["comparison"]["nominal"] is not None


@pytest.mark.parametrize(
    "name, param, change, options",
    [
        ("benchmark-drive", "Ks", (-0.3, 0.1), ("--from=-30%", "--to=+10%")),
        ("paper-q06", "q", (-0.2, 0.2), ("--from=-20%", "--to=+20%")),
    ],
)
def test_vary_json_is_the_command_json(name, param, change, options):
    code, data, _ = _command("vary", _spec(name), "--param", param, *options, "--points", "4")
    report = cdm_cli.vary(_spec(name), param, change=change, points=4)
    assert code == (0 if all(row["met"] for row in data["rows"]) else 1) == (0 if report.all_met else 1)
    assert _json(report) == data
    assert [round(row[f"{param}_change_pct"], 9) for row in data["rows"]] == pytest.approx(
        list(np.linspace(*change, 4) * 100)
    )


@pytest.mark.parametrize("name", SOLVE_SPECS)
def test_solve_json_is_the_command_json(name):
    code, data, _ = _command("solve", _spec(name))
    assert code == 0
    assert _json(cdm_cli.solve(_spec(name))) == data


def test_loop_json_is_the_command_json():
    code, data, _ = _command("loop", _spec("pid-paper001-loop"))
    assert code == 0
    assert _json(cdm_cli.loop(_spec("pid-paper001-loop"))) == data


@pytest.mark.parametrize(
    "coefficients",
    [
        [0.25, 1, 2, 2, 1, 0.2],  # paper 001, section 2.4
        [1, 1, 1, 1, 1],  # unstable: no step metrics
        [1, -3, 2],
    ],
)
def test_analyze_json_is_the_command_json(coefficients):
    code, data, _ = _command("analyze", *map(str, coefficients))
    assert code == 0
    assert _json(cdm_cli.analyze(coefficients)) == data


@pytest.mark.parametrize(
    "args, kwargs",
    [
        (
            ("--order", "8", "--preset", "theorem5", "--gamma1", "2.2", "--tau", "2.83"),
            {"order": 8, "preset": "theorem5", "gamma1": 2.2, "tau": 2.83},
        ),
        (("--gamma", "2.5,2,2", "--rise-time", "3"), {"gamma": [2.5, 2, 2], "rise_time_s": 3.0}),
        (
            ("--order", "5", "--preset", "kessler", "--settling-time", "10", "--a0", "2"),
            {"order": 5, "preset": "kessler", "settling_time_s": 10.0, "a0": 2.0},
        ),
    ],
    ids=["paper001-example", "gamma-rise-time", "kessler-settling"],
)
def test_target_json_is_the_command_json(args, kwargs):
    code, data, _ = _command("target", *args)
    assert code == 0
    assert _json(cdm_cli.target(**kwargs)) == data


def test_responses_and_gamma1_search_json_are_the_command_json():
    code, data, _ = _command("responses", "--orders", "2-6", "--preset", "kessler")
    assert code == 0 and _json(cdm_cli.responses(range(2, 7), preset="kessler")) == data
    code, data, _ = _command("gamma1-search", "--orders", "4,6", "--others", "2.2")
    assert code == 0 and _json(cdm_cli.gamma1_search([4, 6], others=2.2)) == data


def test_sensitivity_json_is_the_command_json():
    code, data, _ = _command(
        "sensitivity", "--gamma", "2.5,2,2", "--tau", "2", "--points", "7", "--from", "0.1", "--to", "10"
    )
    assert code == 0
    assert _json(cdm_cli.sensitivity([2.5, 2, 2], tau=2.0, points=7, omega_min=0.1, omega_max=10.0)) == data


@pytest.mark.parametrize(
    "args, kwargs",
    [
        (("0.25", "1", "2", "2", "1", "0.2"), {"coefficients": [0.25, 1, 2, 2, 1, 0.2]}),
        (("1", "-2", "3"), {"coefficients": [1, -2, 3]}),
        (("--spec", _spec("paper-q04")), {"spec": _spec("paper-q04")}),
    ],
    ids=["paper001-example", "negative", "design-loop"],
)
def test_diagram_json_is_the_command_json(args, kwargs):
    code, data, _ = _command("diagram", *args)
    report = cdm_cli.diagram(**kwargs)
    assert code == 0
    assert _json(report) == data == report.to_dict()
    assert (data["ac_ap"] is None) == ("spec" not in kwargs)


@pytest.mark.parametrize(
    "name, param, change, options",
    [
        ("acc-benchmark", "k", (-0.5, 1.0), ("--from=-50%", "--to=+100%", "--points", "7", "--stability-range")),
        ("acc-benchmark", "k", (-0.9, 9.0), ("--from", "-90%", "--to", "+900%", "--points", "5", "--stability-range")),
        ("acc-benchmark-loop", "m2", (-0.2, 0.2), ("--points", "3")),
    ],
    ids=["acc-stable", "acc-beyond-the-range", "numbers-held"],
)
def test_vary_on_a_loop_spec_json_is_the_command_json(name, param, change, options):
    code, data, stderr = _command("vary", _spec(name), "--param", param, *options)
    report = cdm_cli.vary_loop(
        _spec(name),
        param,
        change=change,
        points=int(options[options.index("--points") + 1]),
        stability_range="--stability-range" in options,
    )
    assert _json(report) == data == report.to_dict()
    # The command exits 1 exactly where the report is not met, and says why for each loop.
    assert code == (0 if report.all_met else 1)
    assert stderr == "".join(f"cdm: {p}\n" for p in report.problems)
    assert len(data["rows"]) == len(report.rows) and (data["stability_range"] is None) == (
        "--stability-range" not in options
    )


def test_toolkit_reports_draw_what_they_report():
    """The curves the pictures take come from the reported polynomials: each all-pole step
    settles at 1, and the sensitivity magnitudes on the table's own frequencies are the table."""
    for report in (cdm_cli.responses([2, 5]), cdm_cli.gamma1_search([4])):
        for *_, t, y in report.steps():
            assert t[-1] == 4.0 and abs(y[0]) < 1e-12 and y[-1] == pytest.approx(1.0, abs=0.05)
    t, y = cdm_cli.target(order=5, tau=2.0).step()
    assert y[-1] == pytest.approx(1.0, abs=0.02) and t[-1] > 2.0
    report = cdm_cli.sensitivity([2.5, 2, 2], points=9, omega_min=0.1, omega_max=10.0)
    omega, magnitudes = report.magnitudes(len(report.omega))
    table = report.to_dict()["table"]
    assert list(omega) == [row["omega_rad_s"] for row in table]
    for i in range(3):
        assert list(magnitudes[i]) == pytest.approx([row[f"S_gamma{i + 1}"] for row in table], rel=1e-12)


# What the API says of a bad argument, and how the command line says it: the same words, each
# argument named as its layer spells it (usage errors, with the hint to the command's help).
TOOLKIT_REFUSALS = [
    (
        lambda: cdm_cli.analyze([1, 2]),
        ["analyze", "1", "2"],
        "give at least three coefficients (degree 2 or more), highest power first",
        None,
    ),
    (
        lambda: cdm_cli.analyze([1, 0, 2]),
        ["analyze", "1", "0", "2"],
        "every coefficient must be finite and non-zero (the ratios divide by each)",
        None,
    ),
    (
        lambda: cdm_cli.analyze(["1", "x", "2"]),
        ["analyze", "1", "x", "2"],
        "'x' is not a number: coefficients must be numbers, highest power first",
        None,
    ),
    (
        lambda: cdm_cli.target(order=5),
        ["target", "--order", "5"],
        "give exactly one of tau, rise_time_s and settling_time_s",
        "give exactly one of --tau, --rise-time and --settling-time",
    ),
    (
        lambda: cdm_cli.target(order=5, tau=-1.0),
        ["target", "--order", "5", "--tau", "-1"],
        "the time and a0 must be positive and finite",
        "the time and --a0 must be positive and finite",
    ),
    (
        lambda: cdm_cli.target(tau=1.0),
        ["target", "--tau", "1"],
        "give order (with preset) or gamma",
        "give --order (with --preset) or --gamma",
    ),
    (
        lambda: cdm_cli.target(order=5, gamma=[2.5, 2], tau=1.0),
        ["target", "--order", "5", "--gamma", "2.5,2", "--tau", "1"],
        "gamma has 2 ratios; order 5 needs 4",
        "--gamma has 2 ratios; order 5 needs 4",
    ),
    (
        lambda: cdm_cli.target(order=5, preset="theorem5", tau=1.0),
        ["target", "--order", "5", "--preset", "theorem5", "--tau", "1"],
        "the theorem5 preset needs gamma1 > 2 (Theorem 5 (i))",
        None,
    ),
    (lambda: cdm_cli.diagram(), ["diagram"], "give either coefficients or spec", "give either coefficients or --spec"),
    (
        lambda: cdm_cli.diagram([1, 0, 3]),
        ["diagram", "1", "0", "3"],
        "every coefficient must be finite and non-zero (the ratios divide by each)",
        None,
    ),
    (
        lambda: cdm_cli.gamma1_search([2, 3]),
        ["gamma1-search", "--orders", "2,3"],
        "gamma_1 search needs orders of 3 or more",
        None,
    ),
    (
        lambda: cdm_cli.gamma1_search([4], others=0.0),
        ["gamma1-search", "--orders", "4", "--others", "0"],
        "others must be positive and finite",
        "--others must be positive and finite",
    ),
    (
        lambda: cdm_cli.responses([4], preset="theorem5"),
        ["responses", "--orders", "4", "--preset", "theorem5"],
        "the theorem5 preset needs gamma1 > 2 (Theorem 5 (i))",
        None,
    ),
    (
        lambda: cdm_cli.sensitivity(omega_min=10.0, omega_max=1.0),
        ["sensitivity", "--from", "10", "--to", "1"],
        "need 0 < omega_min < omega_max (rad/s) and a positive tau",
        "need 0 < --from < --to (rad/s) and a positive --tau",
    ),
    (
        lambda: cdm_cli.sensitivity(tau=0.0),
        ["sensitivity", "--tau", "0"],
        "need 0 < omega_min < omega_max (rad/s) and a positive tau",
        "need 0 < --from < --to (rad/s) and a positive --tau",
    ),
]


@pytest.mark.parametrize(
    "call, args, said, spelled", TOOLKIT_REFUSALS, ids=lambda v: v[0] if isinstance(v, list) else None
)
def test_a_toolkit_refusal_reads_the_same_in_both_layers(call, args, said, spelled):
    with pytest.raises(cdm_cli.ArgumentError) as refused:
        call()
    assert str(refused.value) == said and refused.value.exit_code == 2
    code, data, stderr = _command(*args)
    assert code == 2 and data is None
    first, hint = stderr.splitlines()
    assert first == f"cdm: error: {spelled or said}" and hint.startswith("Try '") and f" {args[0]} -h" in hint


def test_a_loop_variation_refusal_reads_the_same_in_both_layers(tmp_path):
    """Not a parameter, a nominal value of 0, and unknowns with nothing to solve them by: the API
    names `param` and `change`, the command line --param and --from/--to (exit 2 both)."""
    acc = (SPECS / "acc-benchmark.yaml").read_text()
    zero = tmp_path / "zero.yaml"
    zero.write_text(acc.replace("k: 1}", "k: 1, c: 0}").replace('den: ["m1*m2", 0,', 'den: ["m1*m2", "c",'))
    unsolved = tmp_path / "unsolved.yaml"
    unsolved.write_text("".join(line for line in acc.splitlines(True) if not line.startswith(("gamma", "tau"))))
    cases = [
        (
            _spec("acc-benchmark"),
            "nope",
            cdm_cli.ArgumentError,
            f"{{}} nope: not a parameter of {_spec('acc-benchmark')} (parameters: m1, m2, k)",
        ),
        (
            str(zero),
            "c",
            cdm_cli.ArgumentError,
            "{} c: its nominal value is 0, so relative changes ({}) cannot move it; give it a non-zero nominal value",
        ),
        (
            str(unsolved),
            "k",
            SpecError,
            f"{unsolved}: controller: l3, l2, l1, l0, k3, k2, k1, k0 are unknowns and the spec gives neither gamma nor "
            "target_polynomial to solve for them; give numbers or the ratios",
        ),
    ]
    for path, param, kind, message in cases:
        with pytest.raises(kind) as refused:
            cdm_cli.vary_loop(path, param, points=3)
        assert str(refused.value) == message.format("param", "change")
        code, data, stderr = _command("vary", path, "--param", param, "--points", "3")
        assert code == 2 and data is None and stderr == f"cdm: error: {message.format('--param', '--from/--to')}\n"


def test_diagram_and_loop_variation_systems():
    """A design's diagram is its loop (the keys of design().to_control()); a varied loop's closed
    loop has the roots of the reported characteristic polynomial, the controller held."""
    import control

    spec = {"plant": {"q": 0.6}}
    systems, designed = cdm_cli.diagram(spec=spec).to_control(), cdm_cli.design(spec).to_control()
    s = 1j * np.geomspace(1e-2, 1e2, 31)
    s = s[np.abs(np.abs(s) - 1) > 1e-2]
    assert set(systems) == set(designed) and all(_close(systems[k](s), designed[k](s), 1e-12) for k in systems)
    polynomial = cdm_cli.diagram([0.25, 1, 2, 2, 1, 0.2]).to_control()["reference"]
    assert _close(_sorted_poles(control.poles(polynomial)), _sorted_poles(np.roots([0.25, 1, 2, 2, 1, 0.2])), 1e-9)
    report = cdm_cli.vary_loop(_spec("acc-benchmark"), "k", change=(-0.9, 1.0), points=4)
    varied = report.to_control()
    assert len(varied) == len(report.rows) == 4
    for row, one in zip(report.rows, varied):
        poles = _sorted_poles(control.poles(one["complementary"]))
        assert _close(poles, _sorted_poles(np.roots(row.closed_loop)), 1e-6)
        assert row.stable == all(p.real < 0 for p in poles)
        assert _close(one["controller"](s), varied[0]["controller"](s), 1e-12)  # held fixed


def test_to_dict_is_json_data_and_a_new_object_each_time(designs):
    report = designs["paper-q08"]
    first = report.to_dict()
    assert json.loads(json.dumps(first, allow_nan=False)) == first  # plain JSON values only
    first["gains"]["normalized"]["Kp"] = -1.0
    assert report.to_dict()["gains"]["normalized"]["Kp"] > 0


def test_reports_are_frozen(designs, tuned):
    for report in (designs["paper-q025"], tuned, cdm_cli.analyze([1, 3, 3, 1])):
        field = dataclasses.fields(report)[0].name
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(report, field, None)


# -- loading ----------------------------------------------------------------------
def _bad_specs():
    return sorted((DATA / "bad").iterdir()) + [DATA / "bad" / "no-such-file.yaml"]


@pytest.mark.parametrize("path", _bad_specs(), ids=lambda p: p.name)
def test_bad_spec_gives_the_command_message(path):
    code, _, stderr = _command("design", str(path))
    with pytest.raises(SpecError) as caught:
        cdm_cli.load_spec(path, kind="design")
    assert code == 2 == caught.value.exit_code
    assert stderr == f"cdm: error: {caught.value}\n"
    with pytest.raises(SpecError) as again:
        cdm_cli.design(str(path))
    assert str(again.value) == str(caught.value)


@pytest.mark.parametrize(
    "path",
    [p for p in _bad_specs() if p.is_file() and b"\0" not in p.read_bytes() and p.name != "not-utf8.yaml"],
    ids=lambda p: p.name,
)
def test_yaml_text_is_validated_like_the_file(path):
    """The same text as a string: the same messages, at the same lines, with <string> for the file name."""
    with pytest.raises(SpecError) as from_file:
        cdm_cli.load_spec(path, kind="design")
    text = path.read_text()
    if not _shared._is_yaml_text(text):  # a one-line scalar document would be read as a path
        text += "\n"
    with pytest.raises(SpecError) as from_text:
        cdm_cli.load_spec(text, kind="design")
    assert str(from_text.value) == str(from_file.value).replace(str(path), "<string>")


@pytest.mark.parametrize("path", sorted((DATA / "bad-loop").iterdir()), ids=lambda p: p.name)
def test_bad_loop_spec_gives_the_command_message(path):
    code, _, stderr = _command("solve", str(path))
    with pytest.raises(SpecError) as caught:
        cdm_cli.solve(path)
    assert code == 2
    assert stderr == f"cdm: error: {caught.value}\n"


@pytest.mark.parametrize("path", sorted((DATA / "infeasible").iterdir()), ids=lambda p: p.name)
def test_infeasible_spec_gives_the_command_message(path):
    code, _, stderr = _command("design", str(path))
    with pytest.raises(InfeasibleDesign) as caught:
        cdm_cli.design(path)
    assert code == 3 == caught.value.exit_code
    assert stderr == f"cdm: error: {caught.value}\n"


def test_a_path_text_and_mapping_give_the_same_spec():
    path = SPECS / "benchmark-drive.yaml"
    data = {
        "name": "benchmark-drive",
        "description": "laboratory two-mass drive with a flexible coupling",
        "plant": {"Jm": 4.016e-3, "Jl": 2.4e-3, "Ks": 39.2},
        "gamma": [2.5, 2, 2, 2],
        "target": {"rise_time": 0.05},
        "requirements": {"overshoot_max_pct": 2, "phase_margin_min_deg": 15},
    }
    specs = [
        cdm_cli.load_spec(path),
        cdm_cli.load_spec(str(path)),
        cdm_cli.load_spec(path.read_text()),
        cdm_cli.load_spec(data),
    ]
    assert all(s == specs[0] for s in specs)
    assert cdm_cli.load_spec(specs[0]) is specs[0]
    assert cdm_cli.design(data).to_dict() == cdm_cli.design(path).to_dict()


def test_the_kind_is_guessed_and_can_be_forced():
    from cdm_cli.spec import DesignSpec, LoopSpec

    assert isinstance(cdm_cli.load_spec(_spec("pid-paper001")), LoopSpec)
    assert isinstance(cdm_cli.load_spec(_spec("two-mass-general")), LoopSpec)  # zeros/poles plant
    assert isinstance(cdm_cli.load_spec(_spec("ip-q02")), DesignSpec)
    # kind checks the kind the file holds: it is validated as what it is, then refused as such
    with pytest.raises(SpecError, match="pid-paper001.yaml: expected a design spec, got a loop spec"):
        cdm_cli.load_spec(_spec("pid-paper001"), kind="design")
    with pytest.raises(SpecError, match="expected a design spec, got a loop spec"):
        cdm_cli.design(cdm_cli.load_spec(_spec("pid-paper001")))
    with pytest.raises(SpecError, match="kind 'plant'"):
        cdm_cli.load_spec(_spec("ip-q02"), kind="plant")


def test_a_mapping_is_validated_without_line_numbers():
    with pytest.raises(SpecError) as caught:
        cdm_cli.load_spec({"plant": {"q": 0.5, "Ks": 1.0}, "gama": [2.5, 2, 2, 2]})
    lines = str(caught.value).splitlines()
    assert lines == [
        "<dict>: plant: give either q alone (normalized) or Jm, Jl and Ks (physical), not both: found q and Ks",
        "<dict>: gama: unknown key 'gama'; did you mean 'gamma'?",
    ]


@pytest.mark.parametrize(
    "source, message",
    [
        (42, "expected a path, YAML text or a mapping, got int"),
        ([{"plant": {"q": 0.5}}], "expected a path, YAML text or a mapping, got list"),
        ("no-such-spec.yaml", "no-such-spec.yaml: no such file"),
        ("- 1\n- 2\n", "<string>:1: the spec must be a mapping"),
    ],
)
def test_other_sources_are_refused(source, message):
    with pytest.raises(SpecError, match=message):
        cdm_cli.load_spec(source)


_SCALARS = (
    st.none()
    | st.booleans()
    | st.floats()
    | st.integers(-3, 3)
    | st.sampled_from(["free", "k1", "m-ipd", "ip", "-1+2j", ""])
)
_VALUES = _SCALARS | st.lists(_SCALARS, max_size=6)
_KEYS = st.sampled_from(
    [
        "name",
        "plant",
        "controller",
        "gamma",
        "free",
        "target",
        "requirements",
        "tau",
        "q",
        "Jm",
        "Jl",
        "Ks",
        "num",
        "den",
        "zeros",
        "poles",
        "gain",
        "Ac",
        "Bc",
        "rise_time",
    ]
)


@settings(max_examples=150, deadline=None)
@given(
    st.dictionaries(_KEYS, st.dictionaries(_KEYS, _VALUES, max_size=4) | _VALUES, max_size=5),
    st.sampled_from([None, "design", "loop"]),
)
def test_a_mapping_never_raises_anything_but_spec_error(data, kind):
    try:
        spec = cdm_cli.load_spec(data, kind=kind)
    except SpecError as exc:
        assert str(exc).startswith("<dict>")
    else:
        assert spec.plant is not None


# -- arguments ----------------------------------------------------------------------
@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: cdm_cli.design(_spec("paper-q04"), sample_time=-1.0), "sample time must be a positive finite"),
        (lambda: cdm_cli.design(_spec("paper-q04"), sample_time=float("nan")), "sample time"),
        (lambda: cdm_cli.design(_spec("paper-q04"), sample_time=0.1, method="foh"), "method 'foh'"),
        (lambda: cdm_cli.sweep_q(bounds=(0.5, 0.4)), "need 0 < low <= high < 1"),
        (lambda: cdm_cli.sweep_q(bounds=(0.5,)), "two numbers"),
        (lambda: cdm_cli.sweep_q(param="Jl"), "needs a spec"),
        (lambda: cdm_cli.sweep_q(points=0), "points must be a whole number from 1 to 1000000"),
        (lambda: cdm_cli.sweep_q(points=2.5), "points"),
        (lambda: cdm_cli.sweep_q(gamma=[2.5, 2, 2]), "four positive finite ratios"),
        (lambda: cdm_cli.sweep_q(_spec("benchmark-drive"), param="Jl"), "give param"),
        (lambda: cdm_cli.sweep_q(_spec("benchmark-drive"), param="Jl", bounds=(0, 1)), "positive and finite"),
        (lambda: cdm_cli.sweep_q(_spec("benchmark-drive"), param="q", bounds=(0.1, 1)), "plant is given by Jm, Jl, Ks"),
        (
            lambda: cdm_cli.sweep_q(_spec("ip-q02"), param="q", bounds=(0.1, 0.2)),
            "nominal m-IPD design; this spec asks for ip",
        ),
        (lambda: cdm_cli.tune(_spec("paper-q08"), objective="gm"), "objective 'gm'"),
        (lambda: cdm_cli.tune(_spec("paper-q08"), overshoot_max_pct=-1), "overshoot_max_pct"),
        (lambda: cdm_cli.tune(_spec("paper-q08"), rise_time_max_s=0), "rise_time_max_s"),
        (lambda: cdm_cli.tune(_spec("paper-q08"), free="gamma2"), "free 'gamma2'"),
        (lambda: cdm_cli.tune(_spec("ipd-q05")), "m-ipd controller with free ratios, not i-pd"),
        (lambda: cdm_cli.vary(_spec("paper-q06"), "q", change=(-1.0, 0.2)), "-1 < low <= high"),
        (lambda: cdm_cli.vary(_spec("paper-q06"), "q", change=(0.2, -0.2)), "-1 < low <= high"),
        (lambda: cdm_cli.vary(_spec("paper-q06"), "q", change=(-0.2, 0.7)), "outside \\(0, 1\\)"),
        (lambda: cdm_cli.vary(_spec("paper-q06"), "Jm"), "plant is given by q"),
        (lambda: cdm_cli.vary(_spec("paper-q06"), "q", points=10_001), "points"),
        (lambda: cdm_cli.solve({**PID_LOOP, "gamma": [2.5, 2, 2, 2]}), "no coefficient is a name"),
        (lambda: cdm_cli.solve(PID_LOOP), "cdm solve needs the ratios"),
        (lambda: cdm_cli.loop(_spec("pid-paper001")), "k2, k1, k0 are unknowns"),
        (lambda: cdm_cli.analyze([1, 2]), "at least three coefficients"),
        (lambda: cdm_cli.analyze([1, 0, 2]), "finite and non-zero"),
        (lambda: cdm_cli.analyze([1, float("inf"), 2]), "finite and non-zero"),
        (lambda: cdm_cli.analyze(["a", 1, 2]), "must be numbers"),
        (lambda: cdm_cli.target(order=1, tau=1.0), "order must be a whole number from 2 to 30"),
        (lambda: cdm_cli.target(order=31, tau=1.0), "order"),
        (lambda: cdm_cli.target(tau=1.0), "give order"),
        (lambda: cdm_cli.target(order=5, gamma=[2.5, 2, 2], tau=1.0), "gamma has 3 ratios; order 5 needs 4"),
        (lambda: cdm_cli.target(order=5), "exactly one of tau"),
        (lambda: cdm_cli.target(order=5, tau=1.0, rise_time_s=2.0), "exactly one of tau"),
        (lambda: cdm_cli.target(order=5, tau=-1.0), "the time and a0 must be positive and finite"),
        (lambda: cdm_cli.target(order=5, tau=1.0, a0=0), "the time and a0 must be positive and finite"),
        (lambda: cdm_cli.target(gamma=[2.0] * 30, tau=1.0), "30 ratios, at most 29"),
        (lambda: cdm_cli.target(order=5, preset="butterworth", tau=1.0), "preset 'butterworth'"),
        (lambda: cdm_cli.target(order=5, preset="theorem5", tau=1.0), "theorem5 preset needs gamma1 > 2"),
        (lambda: cdm_cli.target(gamma=[2.5, 0], tau=1.0), "positive and finite"),
        (lambda: cdm_cli.responses([]), "orders"),
        (lambda: cdm_cli.responses([1, 2]), "between 2 and 30"),
        (lambda: cdm_cli.responses([2.5]), "whole numbers"),
        (lambda: cdm_cli.gamma1_search([2, 3]), "gamma_1 search needs orders of 3 or more"),
        (lambda: cdm_cli.gamma1_search([4, 31]), "between 3 and 30"),
        (lambda: cdm_cli.gamma1_search([4], others=0), "others must be positive and finite"),
        (lambda: cdm_cli.sensitivity(points=1), "points must be a whole number from 2"),
        (lambda: cdm_cli.sensitivity(omega_min=10, omega_max=1), "need 0 < omega_min < omega_max"),
        (lambda: cdm_cli.sensitivity(tau=0), "positive tau"),
        (lambda: cdm_cli.analyze("1 2 3"), "expected a sequence of numbers"),
        (lambda: cdm_cli.analyze([1.0] * 32), "32 coefficients: at most 31"),
        (lambda: cdm_cli.diagram(), "give either coefficients or spec"),
        (lambda: cdm_cli.diagram([1, 2, 3], spec={"plant": {"q": 0.5}}), "give either coefficients or spec"),
        (lambda: cdm_cli.diagram([1, 0, 3]), "finite and non-zero"),
        (lambda: cdm_cli.vary_loop(_spec("acc-benchmark"), "k", change=(-1.0, 0.5)), "-1 < low <= high"),
        (lambda: cdm_cli.vary_loop(_spec("acc-benchmark"), "k", points=0), "points"),
        (lambda: cdm_cli.vary_loop(_spec("acc-benchmark"), "c"), "param c: not a parameter of"),
        (lambda: cdm_cli.vary_loop(_spec("paper-q06"), "q"), "expected a loop spec, got a design spec"),
    ],
)
def test_bad_arguments_are_spec_errors(call, message):
    with pytest.raises(SpecError, match=message) as caught:
        call()
    assert caught.value.exit_code == 2  # as the command's bad option


def test_the_command_refuses_what_the_api_refuses():
    """The same requests on the command line exit 2 too (spot checks)."""
    assert _command("design", _spec("paper-q04"), "--sample-time", "-1")[0] == 2
    assert _command("sweep-q", "--from", "0.5", "--to", "0.4")[0] == 2
    assert _command("vary", _spec("paper-q06"), "--param", "Jm")[0] == 2
    assert _command("tune", _spec("ipd-q05"))[0] == 2
    assert _command("target", "--order", "5", "--preset", "theorem5", "--tau", "1")[0] == 2
    assert _command("gamma1-search", "--orders", "2-3")[0] == 2


# -- to_control() is the same loop ----------------------------------------------------------
def _sorted_poles(values):
    return sorted((complex(p) for p in values), key=lambda p: (round(p.real, 6), p.imag))


def _close(a, b, rtol):
    scale = np.maximum(np.abs(a), np.abs(b))
    return np.all(np.abs(np.asarray(a) - np.asarray(b)) <= rtol * np.maximum(scale, 1e-300))


def _frequencies(report) -> np.ndarray:
    """Around w_a and w_r of the plant, away from its jw-axis poles and zeros."""
    plant = report.design.plant
    w = np.geomspace(plant.omega_a * 1e-2, plant.omega_r * 1e2, 97)
    far = (np.abs(w / plant.omega_a - 1) > 1e-3) & (np.abs(w / plant.omega_r - 1) > 1e-3)
    return w[far]


@pytest.mark.parametrize("name", DESIGN_SPECS)
def test_design_systems_have_the_reported_poles_and_unit_dc_gain(name, designs):
    import control

    report = designs[name]
    systems = report.to_control()
    assert set(systems) == {"plant", "controller", "loop", "load", "drive", "sensitivity", "complementary"}
    assert all(isinstance(s, control.TransferFunction) for s in systems.values())
    reported = [complex(*p) for p in report.to_dict()["robustness"]["closed_loop_poles"]]
    for key in ("load", "drive", "sensitivity", "complementary"):
        got = _sorted_poles(control.poles(systems[key]))
        assert len(got) == len(reported) == len(report.design.coefficients) - 1
        assert _close(got, _sorted_poles(reported), 1e-6), key
    # The reference enters through the integrator: no steady-state error at either speed.
    assert float(systems["load"].dcgain()) == pytest.approx(1.0, rel=1e-12)
    assert float(systems["drive"].dcgain()) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("name", DESIGN_SPECS)
def test_design_systems_obey_the_loop_identities(name, designs):
    report = designs[name]
    systems = report.to_control()
    s = 1j * _frequencies(report)
    plant, controller, loop = (systems[k](s) for k in ("plant", "controller", "loop"))
    sensitivity, complementary = systems["sensitivity"](s), systems["complementary"](s)
    assert _close(loop, controller * plant, 1e-9)
    assert np.max(np.abs(sensitivity + complementary - 1)) < 1e-9
    assert _close(sensitivity, 1 / (1 + loop), 1e-9)
    # The load follows the drive through the shaft: w_l/w_m = w_a^2/(s^2 + w_a^2).
    wa2 = report.design.plant.omega_a**2
    assert _close(systems["load"](s), systems["drive"](s) * wa2 / (s**2 + wa2), 1e-9)


@pytest.mark.parametrize("name", DESIGN_SPECS)
def test_design_plant_and_loop_match_the_drive_model_and_eq_35(name, designs):
    report = designs[name]
    p, gains = report.design.plant, report.design.gains
    w = _frequencies(report)
    systems = report.to_control()
    # core/drive/as_built.py with no damping, lag or delay is (9), derived from the mechanics.
    ideal = DrivePlant(Jm=float(p.Jm), Jl=float(p.Jl), Ks=float(p.Ks))
    assert _close(systems["plant"](1j * w), ideal.frequency_response(w, "drive"), 1e-9)
    # The physical loop at s is the normalized loop (35) at s* = s / w_a, with the gains of (26).
    numerator, denominator = loop_polynomials(p.q, gains)
    s_star = 1j * w / p.omega_a
    assert _close(systems["loop"](1j * w), np.polyval(numerator, s_star) / np.polyval(denominator, s_star), 1e-8)


@pytest.mark.parametrize("name", DESIGN_SPECS)
def test_design_systems_have_the_reported_margins(name, designs):
    report = designs[name]
    rob = report.to_dict()["robustness"]
    systems = report.to_control()
    loop = systems["loop"]
    for w, pm in zip(rob["gain_crossings_rad_s"], rob["phase_margins_deg"]):
        value = loop(1j * w)
        assert abs(value) == pytest.approx(1.0, rel=1e-7)
        assert (np.degrees(np.angle(value)) + 360) % 360 - 180 == pytest.approx(pm, abs=1e-6)
    # Ms and Mt: reached at the reported frequency (or at infinity), never exceeded on a dense grid.
    dense = np.geomspace(1e-4, 1e4, 20001) * report.design.plant.omega_a
    for key, peak, where in (
        ("sensitivity", rob["ms"], rob["ms_frequency_rad_s"]),
        ("complementary", rob["mt"], rob["mt_frequency_rad_s"]),
    ):
        at = abs(systems[key](1j * where)) if where is not None else abs(systems[key](1j * 1e12))
        assert at == pytest.approx(peak, rel=1e-7)
        assert np.max(np.abs(systems[key](1j * dense))) <= peak * (1 + 1e-9)


def test_design_step_response_of_python_control_has_the_reported_rise_time(designs):
    """python-control's own simulation of the load TF on a fine grid agrees with the exact metrics."""
    import control

    report = designs["benchmark-drive"]
    load = report.to_dict()["response"]["load"]
    t = np.linspace(0, 6 * load["settling_time_s"], 60001)
    _, y = control.step_response(report.to_control()["load"], t)

    def crossing(level):
        k = int(np.argmax(y >= level))  # the first sample at or above the level
        return t[k - 1] + (level - y[k - 1]) / (y[k] - y[k - 1]) * (t[k] - t[k - 1])

    assert crossing(0.9) - crossing(0.1) == pytest.approx(load["rise_time_s"], rel=1e-4)
    assert y[-1] == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize(
    "name, sample_time, method, stable",
    [
        ("benchmark-drive", 0.001, "tustin", True),
        ("benchmark-drive", 0.002, "zoh", False),  # two holds, about wT/2 = 15 deg each: over the margin
        ("paper-q04", 0.1, "tustin", True),
    ],
)
def test_sampled_systems_have_the_reported_poles_peaks_and_step(name, sample_time, method, stable):
    """python-control's zero-order hold of the plant, closed with the report's difference equation,
    against core/drive/discrete.py's own state-space loop."""
    import control

    report = cdm_cli.design(_spec(name), sample_time=sample_time, method=method)
    sampled = report.to_dict()["discrete"]
    systems = report.to_control()["sampled"]
    assert set(systems) == set(report.to_control()) - {"sampled"}
    assert all(system.dt == sample_time for system in systems.values())
    poles = control.poles(systems["load"])
    assert np.max(np.abs(poles)) == pytest.approx(sampled["largest_pole_magnitude"], rel=1e-9)
    assert sampled["stable"] is stable is bool(np.all(np.abs(poles) < 1))
    z = np.exp(1j * np.geomspace(1e-6, 1 - 1e-9, 20000) * np.pi)
    assert np.max(np.abs(systems["sensitivity"](z) + systems["complementary"](z) - 1)) < 1e-9
    if not stable:  # an unstable loop has no margins and no step response to compare
        assert sampled["robustness"]["ms"] is None and sampled["robustness"]["mt"] is None
        return
    # Ms and Mt on the report's grid of the unit circle, up to the Nyquist frequency.
    # The report's peaks are exact (margins.py); a grid can only fall short of them, by its spacing.
    for key, peak in (("sensitivity", sampled["robustness"]["ms"]), ("complementary", sampled["robustness"]["mt"])):
        on_grid = np.max(np.abs(systems[key](z)))
        assert peak * (1 - 1e-5) <= on_grid <= peak * (1 + 1e-9)
    assert float(systems["load"].dcgain()) == pytest.approx(1.0, rel=1e-8)
    assert float(systems["drive"].dcgain()) == pytest.approx(1.0, rel=1e-8)
    t = np.arange(int(round(20 * sampled["response"]["load"]["settling_time_s"] / sample_time))) * sample_time
    _, y = control.step_response(systems["load"], t)

    def crossing(level):  # linear between the samples, as discrete.py reads its responses
        k = int(np.argmax(y >= level))
        return t[k - 1] + (level - y[k - 1]) / (y[k] - y[k - 1]) * sample_time

    assert crossing(0.9) - crossing(0.1) == pytest.approx(sampled["response"]["load"]["rise_time_s"], rel=1e-4)


def test_tuned_systems_are_the_tuned_design(tuned):
    import control

    data = tuned.to_dict()
    systems = tuned.to_control()
    reported = _sorted_poles(complex(*p) for p in data["robustness"]["closed_loop_poles"])
    assert _close(_sorted_poles(control.poles(systems["load"])), reported, 1e-6)
    w = data["robustness"]["phase_margin_frequency_rad_s"]
    pm = (np.degrees(np.angle(systems["loop"](1j * w))) + 360) % 360 - 180
    assert pm == pytest.approx(data["robustness"]["phase_margin_deg"], abs=1e-6)
    assert data["free"] == ["gamma4"] and tuned.design is tuned.tuned.design


def test_sweep_rows_are_the_designs_of_their_plants():
    """A sweep of Ks, which leaves q alone: still one row per plant, each the design of that plant."""
    report = cdm_cli.sweep_q(_spec("benchmark-drive"), param="Ks", bounds=(10.0, 80.0), points=5)
    rows = report.to_control()
    data = report.to_dict()["rows"]
    assert len(rows) == len(data) == 5 and all(r is not None for r in rows)
    for value, systems, row in zip(np.linspace(10.0, 80.0, 5), rows, data):
        single = cdm_cli.design({"plant": {"Jm": 4.016e-3, "Jl": 2.4e-3, "Ks": float(value)}})
        assert row["Ks"] == pytest.approx(value, rel=1e-15)
        assert row["Kp_physical"] == pytest.approx(single.to_dict()["gains"]["physical"]["Kp"], rel=1e-9)
        assert row["phase_margin_deg"] == pytest.approx(single.to_dict()["robustness"]["phase_margin_deg"], rel=1e-9)
        one = single.to_control()
        s = 1j * np.geomspace(1.0, 1e4, 31)
        for key in one:
            assert _close(systems[key](s), one[key](s), 1e-9), key
    below = cdm_cli.sweep_q(bounds=(0.2, 0.3), points=3).to_control()
    assert below[0] is None and below[1] is not None  # q = 0.2 is below the bound of (34)


def test_varied_systems_have_the_varied_closed_loop():
    import control

    report = cdm_cli.vary(_spec("benchmark-drive"), "Jl", change=(-0.5, 0.5), points=5)
    nominal = cdm_cli.design(_spec("benchmark-drive")).to_control()
    wa0 = report.design.plant.omega_a
    for variation, systems in zip(report.variations, report.to_control()):
        # core/drive/vary.py builds the loop in sigma = s / w_a0; its roots times w_a0 are the poles.
        expected = _sorted_poles(np.roots(variation.closed_loop) * wa0)
        got = _sorted_poles(control.poles(systems["load"]))
        assert _close(got, expected, 1e-6)
        assert variation.stable == bool(np.all(np.real(got) < 0))
        assert _close(systems["controller"](1j * wa0), nominal["controller"](1j * wa0), 1e-12)  # held fixed
    middle = report.to_control()[2]  # change 0: the nominal loop
    s = 1j * np.geomspace(1.0, 1e4, 31)
    assert all(_close(middle[key](s), nominal[key](s), 1e-9) for key in nominal)


@pytest.mark.parametrize("name", SOLVE_SPECS)
def test_solved_systems_have_the_solved_polynomial(name):
    import control

    report = cdm_cli.solve(_spec(name))
    solutions = report.to_dict()["solutions"]
    systems = report.to_control()
    assert len(systems) == len(solutions) >= 1
    for solution, one in zip(solutions, systems):
        assert set(one) == {"plant", "controller", "loop", "sensitivity", "complementary", "reference"}
        assert _close(
            _sorted_poles(control.poles(one["complementary"])), _sorted_poles(np.roots(solution["coefficients"])), 1e-7
        )
        assert float(one["reference"].dcgain()) == pytest.approx(1.0, rel=1e-9)
        s = 1j * np.geomspace(1e-2, 1e2, 25)
        assert np.max(np.abs(one["sensitivity"](s) + one["complementary"](s) - 1)) < 1e-9


def test_the_general_solve_of_the_two_mass_plant_is_the_two_mass_design():
    """specs/two-mass-general.yaml poses the q = 0.6 m-IPD design as a general plant. Both roots
    of (32) solve it there (tau1 with every coefficient negative, a sign choice); the m-IPD design
    uses tau2, the solution with the positive polynomial."""
    report = cdm_cli.solve(_spec("two-mass-general"))
    signs = [s["sign"] for s in report.to_dict()["solutions"]]
    assert sorted(signs) == [-1, 1]
    solved = [report.to_control()[signs.index(1)]]
    designed = cdm_cli.design({"plant": {"q": 0.6}}).to_control()
    s = 1j * np.geomspace(1e-2, 1e2, 41)
    s = s[np.abs(np.abs(s) - 1) > 1e-2]
    for key in ("plant", "controller", "loop", "sensitivity", "complementary"):
        assert _close(solved[0][key](s), designed[key](s), 1e-8), key
    assert _close(solved[0]["reference"](s), designed["drive"](s), 1e-8)  # y is the motor speed


def test_loop_systems_have_the_analysed_polynomial_and_peaks():
    import control

    report = cdm_cli.loop(_spec("pid-paper001-loop"))
    data = report.to_dict()
    systems = report.to_control()
    assert _close(
        _sorted_poles(control.poles(systems["reference"])),
        _sorted_poles(complex(r["re"], r["im"]) for r in data["roots"]),
        1e-7,
    )
    assert float(systems["reference"].dcgain()) == pytest.approx(1.0, rel=1e-12)
    w = np.geomspace(1e-3, 1e3, 40001)
    ms = np.max(np.abs(systems["sensitivity"](1j * w)))
    assert ms <= data["robustness"]["ms"] * (1 + 1e-9) and ms == pytest.approx(data["robustness"]["ms"], rel=1e-5)


def test_analysed_polynomial_as_a_system():
    import control

    report = cdm_cli.analyze([0.25, 1, 2, 2, 1, 0.2])
    data = report.to_dict()
    system = report.to_control()["reference"]
    assert _close(
        _sorted_poles(control.poles(system)), _sorted_poles(complex(r["re"], r["im"]) for r in data["roots"]), 1e-9
    )
    assert float(system.dcgain()) == 1.0


def test_target_and_responses_as_systems():
    import control

    report = cdm_cli.target(order=8, preset="theorem5", gamma1=2.2, tau=2.83)
    system = report.to_control()["reference"]
    coefficients = report.to_dict()["coefficients"]
    assert _close(_sorted_poles(control.poles(system)), _sorted_poles(np.roots(coefficients)), 1e-9)
    assert float(system.dcgain()) == pytest.approx(1.0, rel=1e-12)
    rows = cdm_cli.responses([2, 5, 9]).to_control()
    assert [len(control.poles(r["reference"])) for r in rows] == [2, 5, 9]
    assert all(float(r["reference"].dcgain()) == pytest.approx(1.0, rel=1e-12) for r in rows)


def test_gamma1_systems_carry_the_gamma1_found():
    from cdm_cli.core.poly.ratios import characteristic_ratios

    report = cdm_cli.gamma1_search([4, 7], others=2.0)
    for row, systems in zip(report.to_dict(), report.to_control()):
        den = np.asarray(systems["reference"].den[0][0], float)
        assert den.size == row["order"] + 1
        expected = [row["gamma1"]] + [2.0] * (row["order"] - 2)
        assert np.allclose(characteristic_ratios(den), expected, rtol=1e-12, atol=0)
        assert den[-2] / den[-1] == pytest.approx(1.0, rel=1e-12)  # tau = 1


def test_ratio_sensitivities_are_the_relative_derivative_of_g():
    """S_gamma_i of eq. (6) against a central difference of G in gamma_i, tau and a0 held (A.8)."""
    from cdm_cli.core.poly.ratios import coefficients_from_ratios

    gamma, tau, h = [2.5, 2.0, 2.2, 1.8], 1.5, 1e-6
    report = cdm_cli.sensitivity(gamma, tau=tau, points=5)
    systems = report.to_control()
    s = 1j * np.geomspace(0.05, 20, 9)
    g = np.polyval([1.0], s) / np.polyval(coefficients_from_ratios(gamma, tau), s)
    assert _close(systems["reference"](s), g, 1e-12)
    for i in range(len(gamma)):
        up, down = list(gamma), list(gamma)
        up[i] *= 1 + h
        down[i] *= 1 - h
        dg = 1 / np.polyval(coefficients_from_ratios(up, tau), s) - 1 / np.polyval(
            coefficients_from_ratios(down, tau), s
        )
        # Rounding in the difference is about eps/h = 2e-10 of |G|: an absolute floor, where S is small.
        assert np.allclose(systems[f"S_gamma{i + 1}"](s), dg / (2 * h) / g, rtol=1e-6, atol=1e-8), i
    for peak in report.to_dict()["peaks"]:
        w = peak["frequency_rad_s"]
        at = abs(systems[f"S_gamma{peak['index']}"](1j * (w if w is not None else 1e9)))
        assert at == pytest.approx(peak["peak"], rel=1e-6)


@pytest.mark.parametrize(
    "args, kwargs",
    [
        ((), {}),
        (("--baseline", "pi", "--reference", "100"), {"baseline": "pi", "reference": 100.0}),
        (
            ("--no-limit", "--load-torque", "0.5", "--no-anti-windup"),
            {"limit": False, "load_torque": 0.5, "anti_windup": False},
        ),
        (
            ("--torque-max", "0.1", "--load-torque", "0.5", "--duration", "0.05"),
            {"torque_max": 0.1, "load_torque": 0.5, "duration": 0.05},
        ),
        (
            ("--anti-windup", "back-calculation", "--tracking-time", "0.01", "--reference", "100"),
            {"anti_windup": "back-calculation", "tracking_time": 0.01, "reference": 100.0},
        ),
    ],
    ids=["default", "pi-baseline", "linear", "load-beyond-the-limit", "back-calculation"],
)
def test_simulate_json_is_the_command_json(args, kwargs):
    code, data, stderr = _command("simulate", _spec("measured-drive"), *args)
    report = cdm_cli.simulate(_spec("measured-drive"), **kwargs)
    assert _json(report) == data == report.to_dict()
    # The command exits 1 exactly for the report's problems, and says each, after its warnings.
    assert code == (1 if report.problems else 0)
    assert stderr == "".join(
        [f"cdm: warning: {w}\n" for w in report.warnings] + [f"cdm: {p}\n" for p in report.problems]
    )
    assert data["scenario"]["torque_max"] == (None if kwargs.get("limit") is False else kwargs.get("torque_max", 5.0))


def test_simulate_refuses_what_the_command_refuses_naming_its_own_arguments():
    """The API names its arguments (step, duration, load_at, alpha and baseline); the command
    the options, as usage errors."""
    cases = [
        ({"step": 0.0001234}, ["--step", "0.0001234"], "{step} 0.0001234: the delay"),
        ({"duration": 1000.0, "step": 1e-4}, ["--duration", "1000", "--step", "0.0001"], "{duration} 1000 s at"),
        (
            {"load_at": 0.2, "duration": 0.1, "load_torque": 1.0},
            ["--load-at", "0.2", "--duration", "0.1", "--load-torque", "1"],
            "{load_at} 0.2 s lies beyond",
        ),
        ({"alpha": 3.0}, ["--alpha", "3"], "{alpha} sets the PI baseline's bandwidth: give {baseline} pi too"),
        ({"load_at": -1.0}, ["--load-at", "-1"], "{load_at} must be non-negative and finite, got -1.0"),
    ]
    for kwargs, options, start in cases:
        with pytest.raises(cdm_cli.ArgumentError) as refused:
            cdm_cli.simulate(_spec("measured-drive"), **kwargs)
        assert str(refused.value).startswith(start.replace("{", "").replace("}", ""))
        code, data, stderr = _command("simulate", _spec("measured-drive"), *options)
        spelled = start.replace("{load_at}", "--load-at").replace("{", "--").replace("}", "")
        assert code == 2 and data is None and stderr.startswith(f"cdm: error: {spelled}"), stderr
        assert "Try '" in stderr


def test_simulated_systems_are_the_loop_on_the_drive_as_built():
    """to_control: L = C P with the drive's lag, S + T = 1, the closed loop's poles are the roots of
    1 + L, and the integral action gives a unit DC gain from the reference to the load speed."""
    report = cdm_cli.simulate(_spec("measured-drive"), baseline="pi")
    for systems in (report.to_control(), report.to_control()["baseline"]):
        s = 1j * np.array([3.0, 150.0, 2000.0])
        loop = systems["loop"](s)
        np.testing.assert_allclose(systems["controller"](s) * systems["plant"](s), loop, rtol=1e-9)
        np.testing.assert_allclose(systems["sensitivity"](s) + systems["complementary"](s), 1.0, rtol=1e-9)
        np.testing.assert_allclose(systems["sensitivity"](s), 1 / (1 + loop), rtol=1e-9)
        assert float(systems["load"].dcgain()) == pytest.approx(1.0, rel=1e-9)
    # The plant is the drive of the spec (core/drive/as_built.py), its delay left out.
    w = np.array([10.0, 100.0, 1000.0])
    expected = report.drive.frequency_response(w) * np.exp(1j * w * report.drive.delay_s)
    np.testing.assert_allclose(report.to_control()["plant"](1j * w), expected, rtol=1e-9)


def test_identify_json_and_spec_are_the_command_json_and_spec(tmp_path):
    import datetime

    frf = str(SPECS / "drive-frf.csv")
    code, data, _ = _command("identify", frf, "--with-lag", "--with-delay", "-o", str(tmp_path / "drive.yaml"))
    report = cdm_cli.identify(frf, with_lag=True, with_delay=True)
    assert code == 0 and _json(report) == data == report.to_dict()
    assert report.warnings == () and report.controller == "m-ipd"
    written = (tmp_path / "drive.yaml").read_text()
    command = f"cdm identify {frf} --with-lag --with-delay"
    assert report.to_spec(command=command, date=datetime.date.today().isoformat()) == written
    # The spec is a design spec of the identified drive (its numbers written to seven digits).
    designed = cdm_cli.design(report.to_spec()).to_dict()["plant"]
    assert designed["q"] == pytest.approx(data["plant"]["q"], rel=1e-6)
    # The fitted plant as a transfer function: the drive's response, its delay left out.
    w = report.measured.omega[::50]
    expected = report.fit.plant.frequency_response(w) * np.exp(1j * w * report.fit.plant.delay_s)
    np.testing.assert_allclose(report.to_control()["plant"](1j * w), expected, rtol=1e-9)


def test_identify_refuses_what_the_command_refuses():
    frf = str(SPECS / "drive-frf.csv")
    code, _, stderr = _command("identify", frf)
    with pytest.raises(InfeasibleDesign) as refused:
        cdm_cli.identify(frf)
    assert code == 3 and stderr == f"cdm: error: {refused.value}\n"
    with pytest.raises(cdm_cli.ArgumentError, match="expected a path or"):
        cdm_cli.identify(42)


def test_a_column_mapping_is_named_as_each_layer_spells_it():
    """io/frf.py names the `columns` argument in its template: columns in Python, --columns on the command line."""
    frf = str(SPECS / "drive-frf.csv")
    with pytest.raises(cdm_cli.ArgumentError) as refused:
        cdm_cli.identify(frf, columns={"Gian": "magnitude_db"})
    assert refused.value.arguments == ("columns",) and "--columns" not in str(refused.value)
    assert str(refused.value).startswith(f"{frf}:5: columns Gian: no such column in the header")
    code, _, stderr = _command("identify", frf, "--columns", "Gian=magnitude_db")
    assert code == 2 and stderr == f"cdm: error: {refused.value.naming(lambda name: '--' + name)}\n"
    with pytest.raises(cdm_cli.ArgumentError, match="^columns 'Gain=decibel': expected NAME=ACCEPTED"):
        cdm_cli.identify(frf, columns={"Gain": "decibel"})


def test_reproduce_json_is_numbers_json(tmp_path):
    code, data, _ = _command("reproduce", "paper001", "-o", str(tmp_path / "cli"))
    steps = []
    report = cdm_cli.reproduce("paper001", tmp_path / "api", progress=steps.append)
    assert code == 0 and report.unexpected == ()
    assert _json(report) == data == report.to_dict() == json.loads((tmp_path / "api" / "numbers.json").read_text())
    assert (tmp_path / "api" / "numbers.json").read_bytes() == (tmp_path / "cli" / "numbers.json").read_bytes()
    files = sorted(p.name for p in (tmp_path / "api").iterdir())
    assert files == sorted([f["file"] for f in data["figures"]] + ["numbers.json"])
    assert steps == [f"{f['file']} ({f['figure']})" for f in data["figures"]] + ["numbers.json"]
    # Without a folder, the numbers only: nothing is drawn.
    assert cdm_cli.reproduce("paper001").to_dict() == data
    with pytest.raises(cdm_cli.ArgumentError, match="paper 'paper002'"):
        cdm_cli.reproduce("paper002")


# -- the package ---------------------------------------------------------------------------------
def test_every_public_name_resolves_and_is_documented():
    assert set(cdm_cli.__all__) >= set(api.__all__) and set(dir(cdm_cli)) >= set(cdm_cli.__all__)
    assert cdm_cli.reproduce is api.reproduce  # the papers' module is cdm_cli.reproduction.papers
    for name in cdm_cli.__all__:
        assert getattr(cdm_cli, name) is not None
    with pytest.raises(AttributeError, match="no attribute 'desing'"):
        cdm_cli.desing  # noqa: B018
    for name in (
        "load_spec",
        "design",
        "sweep_q",
        "sweep_q_blocks",
        "tune",
        "vary",
        "vary_plan",
        "vary_blocks",
        "vary_loop",
        "solve",
        "loop",
        "analyze",
        "target",
        "diagram",
        "responses",
        "gamma1_search",
        "sensitivity",
        "simulate",
        "identify",
        "reproduce",
    ):
        doc = getattr(api, name).__doc__
        for section in ("Parameters", "Returns", "Raises", "References", "Examples"):
            assert f"\n    {section}\n    {'-' * len(section)}\n" in doc, (name, section)


def test_docstring_examples_run():
    """Every Examples section of cdm_cli.api runs as a doctest, as it is printed: the package's and
    each of its modules' (doctest finds in a module only what the module defines)."""
    names = ["cdm_cli.api", *(m.name for m in pkgutil.iter_modules(api.__path__, "cdm_cli.api."))]
    attempted = 0
    with warnings.catch_warnings():
        for name in names:
            result = doctest.testmod(
                importlib.import_module(name), optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
            )
            assert result.failed == 0, name
            attempted += result.attempted
    assert attempted >= 74  # the examples of the 18 functions


def _fresh(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True).stdout


def test_importing_the_package_stays_light():
    """`cdm --help` imports cdm_cli first: it must not pull in the numerics."""
    heavy = "[m for m in ('numpy', 'pydantic', 'yaml', 'control', 'scipy', 'matplotlib') if m in sys.modules]"
    assert _fresh(f"import sys, cdm_cli; print({heavy}); import cdm_cli.cli; print({heavy})") == "[]\n[]\n"
    # Designing and reporting need no python-control; only to_control() imports it.
    out = _fresh(
        "import sys, cdm_cli; r = cdm_cli.design({'plant': {'q': 0.5}}); r.to_dict(); "
        "print('control' in sys.modules); r.to_control(); print('control' in sys.modules)"
    )
    assert out == "False\nTrue\n"


def test_vary_reports_progress_and_batched_metrics_equal_one_at_a_time():
    """`vary` (drive) and `vary_loop` call progress(done, total) up to (total, total); the drive's
    step metrics, now from one call of the rows engine for all variations, are those of
    step_metrics on each varied loop by itself. (A check of the batching, not of the engine, which
    tests/core/response/test_engine_crosscheck.py compares with scipy.signal.)"""
    from cdm_cli.core.response import step_metrics

    calls = []
    report = cdm_cli.vary(
        str(SPECS / "benchmark-drive.yaml"),
        "Ks",
        change=(-0.5, 0.5),
        points=7,
        progress=lambda done, total: calls.append((done, total)),
    )
    assert calls[-1] == (7, 7) and [d for d, _ in calls] == sorted(d for d, _ in calls)
    for v in report.variations:
        alone = step_metrics(v.numerators["load"], v.closed_loop).scaled(1.0 / report.design.plant.omega_a)
        assert v.load.rise_time_s == pytest.approx(alone.rise_time_s, rel=1e-12)
        assert v.load.settling_time_s == pytest.approx(alone.settling_time_s, rel=1e-12)
        assert v.load.overshoot_pct == pytest.approx(alone.overshoot_pct, rel=1e-9, abs=1e-12)
    calls.clear()
    cdm_cli.vary_loop(
        str(SPECS / "acc-benchmark-loop.yaml"),
        "k",
        change=(-0.5, 1.0),
        points=5,
        progress=lambda done, total: calls.append((done, total)),
    )
    assert calls[-1] == (5, 5)
