"""Every field of a design spec is used or refused, by every command that reads one.

The walk: a spec with every field set (the physical form with damping and friction; the measured
form separately, for its own fields). For each command, the fields it refuses are those its exit-2
message names ("cannot use a, b of this spec", or the message of a refused controller or ratio
choice); they are left out of the spec, and every other field must change the command's output
(stdout and exit code) when it changes. Changes are large enough to move any check they enter
(a requirement from easily met to surely missed). name and description are free text, shown or
not, and are not walked. The command's output on the unchanged spec (its base) is made once per
test session and shared by the test processes (Bases).
"""

import copy
import json
import re
import tempfile
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app

runner = CliRunner()

EVERY_FIELD = {
    "name": "every-field",
    "description": "every field of a design spec set",
    "plant": {"Jm": 4.016e-3, "Jl": 2.4e-3, "Ks": 39.2, "cs": 0.02, "bl": 0.001},
    "controller": "m-ipd",
    "gamma": [2.5, 2, 2, 2],
    "target": {"rise_time": 0.04, "output": "load"},  # s: met by the load speed, missed by the drive's
    "requirements": {
        "overshoot_max_pct": 50,
        "settling_time_max_s": 1.0,
        "phase_margin_min_deg": 5,
        "gain_margin_min": 1.01,
        "ms_max": 50,
        "mt_max": 50,
    },
    "actuator": {"torque_lag_s": 5e-4, "torque_max": 5.0},
    "sensor": {"delay_s": 2e-4},
    "disturbance": {"load_torque": 0.5},
}
MEASURED = {**EVERY_FIELD, "plant": {"Jm": 4.016e-3, "omega_a": 127.8, "omega_r": 161.5, "cs": 0.02, "bl": 0.001}}
FAILING = {
    "overshoot_max_pct": 1e-9,
    "settling_time_max_s": 1e-6,
    "phase_margin_min_deg": 89,
    "gain_margin_min": 1e3,
    "ms_max": 1.0000001,
    "mt_max": 1.0000001,
}
DEFAULTS = {
    "plant.cs": 0.0,
    "plant.bl": 0.0,
    "actuator.torque_lag_s": 0.0,
    "sensor.delay_s": 0.0,
    "disturbance.load_torque": None,
    "actuator.torque_max": None,
    "target.rise_time": None,
    "target.output": None,
    "controller": None,
    "gamma": None,
    "free": None,
}


def _fields(spec: dict) -> list[str]:
    out = []
    for key, value in spec.items():
        if key in ("name", "description"):
            continue
        out += [f"{key}.{k}" for k in value] if isinstance(value, dict) else [key]
    return out + (["free"] if "free" not in spec else [])


def _changed(spec: dict, field: str, command: str = "design") -> dict:
    """The spec with one field changed enough to matter (module docstring): numbers by 0.8,
    requirements and the target to values surely missed, free to what the command does not do
    by default (tune frees gamma_4 anyway)."""
    s = copy.deepcopy(spec)
    if field == "controller":
        s["controller"], s["gamma"] = "i-pd", [2.5, 2, 2]
    elif field == "free" and command == "tune":
        s["free"], s["gamma"] = ["gamma3", "gamma4"], [2.5, 2]
    elif field == "free":
        s["free"], s["gamma"] = ["gamma4"], [2.5, 2, 2]
    elif field == "target.rise_time":
        s["target"]["rise_time"] = 1e-6
    elif field == "gamma":
        s["gamma"] = [2.5, 2, 2, 3]
    elif field == "target.output":
        s["target"]["output"] = "drive"
    elif field.startswith("requirements."):
        s["requirements"][field.split(".")[1]] = FAILING[field.split(".")[1]]
    else:
        section, name = field.split(".")
        s[section][name] = s[section][name] * 0.8
    return s


def _without(spec: dict, field: str) -> dict:
    """The spec with the field left out (its default)."""
    s = copy.deepcopy(spec)
    if field.startswith("target."):
        s.pop("target", None)  # the section goes whole: a target needs its rise time
    elif "." in field:
        section, name = field.split(".")
        s[section].pop(name, None)
        if not s[section]:
            s.pop(section)
    else:
        s.pop(field, None)
        if field == "controller":
            s.pop("gamma", None)
    return s


COMMANDS = {
    "design": ["design", "{}", "-f", "json"],
    "tune": ["tune", "{}", "-f", "json"],
    "vary": ["vary", "{}", "--param", "Jl", "-n", "3", "-f", "json"],
    "sweep-q": ["sweep-q", "{}", "--param", "Jl", "--from", "2e-3", "--to", "3e-3", "-n", "3", "-f", "json"],
    "simulate": ["simulate", "{}", "-f", "json"],
    "diagram": ["diagram", "--spec", "{}", "-f", "json"],
}
# tune's own optimum (the largest phase margin as built) is slower than design's: its load speed
# rises in 0.056 s and its drive speed in 0.064 s (design's: 0.031 s and 0.044 s), so its target
# is 0.06 s, again met by the load speed and missed by the drive's. A requirement that no tau meets
# then gives the best design without the spec, which meets the target, and tune computes the hint
# of a target not reached (scans over gamma_3 and the other families, some 2.5 s) only where the
# target itself is changed. (At 0.04 s the optimum sits at tau_min, where each exact check of the
# delayed loop resolves a fast derivative pole: some 3 s per run.)
SPECS = {"tune": {**EVERY_FIELD, "target": {"rise_time": 0.06, "output": "load"}}}


def _arguments(command: str, field: str) -> list[str]:
    """The command line of the walk of `field`, the spec's path as {}."""
    arguments = COMMANDS[command]
    if field == "plant.Jl":  # sweep-q and vary of Jl replace the spec's Jl by the command line's values
        arguments = [a if a != "Jl" else "Ks" for a in arguments]
        arguments = [{"2e-3": "30", "3e-3": "40"}.get(a, a) for a in arguments]
    return arguments


def _run(folder: Path, arguments: list[str], spec: dict) -> tuple[int, str, str]:
    path = folder / "spec.yaml"
    path.write_text(json.dumps(spec))  # JSON is YAML
    result = runner.invoke(app, [a.replace("{}", str(path)) for a in arguments])
    assert result.exit_code != 4, result.output
    return result.exit_code, result.stdout, result.output


def _refused(output: str) -> list[str]:
    match = re.search(r"cannot use (.*?) of this spec", output)
    return match.group(1).split(", ") if match else []


def _made_base(arguments: list[str], spec: dict) -> tuple[dict, list[str], tuple[int, str, str]]:
    """(the spec without the fields the command refuses, those fields, the command's output on it)."""
    with tempfile.TemporaryDirectory() as folder:
        base = _run(Path(folder), arguments, spec)
        refused: list[str] = []
        while base[0] == 2 and _refused(base[2]):
            named = _refused(base[2])
            refused += named
            for name in named:
                spec = _without(spec, name)
            base = _run(Path(folder), arguments, spec)
    assert base[0] != 2, f"{arguments[0]}: {base[2]}"
    return spec, refused, base


class Bases:
    """The bases of the walk, each made once per test session: a JSON file per command line and
    spec in a folder that every test process of the session shares (pytest-xdist's workers have
    their base temporary folders side by side in the session's), made under a lock on that file,
    so that the workers that split this module make each base once between them."""

    def __init__(self, folder: Path):
        self.folder = folder

    def get(self, arguments: list[str], spec: dict) -> tuple[dict, list[str], tuple[int, str, str]]:
        import fcntl
        import hashlib

        key = hashlib.sha256(json.dumps([arguments, spec], sort_keys=True).encode()).hexdigest()
        path = self.folder / f"{key}.json"
        with open(self.folder / f"{key}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not path.exists():
                made = _made_base(arguments, spec)
                temporary = path.with_suffix(".partial")
                temporary.write_text(json.dumps(made))
                temporary.replace(path)  # whole or not at all
        kept, refused, (code, stdout, output) = json.loads(path.read_text())
        return kept, refused, (code, stdout, output)


@pytest.fixture(scope="session")
def bases(tmp_path_factory) -> Bases:
    import os

    session = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        session = session.parent  # the session's folder, above this worker's own
    folder = session / "spec-fields-bases"
    folder.mkdir(exist_ok=True)
    return Bases(folder)


def _check_field(tmp_path, bases: Bases, command: str, spec: dict, field: str) -> None:
    arguments = _arguments(command, field)
    kept, refused, base = bases.get(arguments, spec)
    if field in refused or (field.startswith("target.") and any(f.startswith("target.") for f in refused)):
        return  # refused by name, exit 2 (_made_base); a target goes whole
    changed = _run(tmp_path, arguments, _changed(kept, field, command))
    if changed[0] == 2:
        # refused by name: the message says which field (or its value) it cannot take
        key = field.split(".")[-1]
        assert key in changed[2] or str(_changed(kept, field, command).get(key)) in changed[2], (
            command,
            field,
            changed[2],
        )
        return
    assert changed[:2] != base[:2], f"{command} ignores {field}: the output is the same when it changes"


CASES = [
    pytest.param(command, field, id=f"{command}-{field}") for command in COMMANDS for field in _fields(EVERY_FIELD)
]


@pytest.mark.parametrize("command, field", CASES)
def test_every_field_is_used_or_refused(tmp_path, bases, command, field):
    _check_field(tmp_path, bases, command, SPECS.get(command, EVERY_FIELD), field)


@pytest.mark.parametrize("command", ["design", "simulate"])
@pytest.mark.parametrize("field", ["plant.Jm", "plant.omega_a", "plant.omega_r"])
def test_every_field_of_the_measured_form_is_used(tmp_path, bases, command, field):
    _check_field(tmp_path, bases, command, MEASURED, field)


def test_a_base_after_a_refusal_keeps_the_command_line_of_its_field(bases):
    """sweep-q refuses actuator.torque_max; the walk of plant.Jl sweeps Ks, and its base must be that
    sweep too after the refused field is left out, or the base and the change differ by the command
    line alone and the walk of Jl cannot fail."""
    arguments = _arguments("sweep-q", "plant.Jl")
    assert "Ks" in arguments and "Jl" not in arguments
    kept, refused, base = bases.get(arguments, EVERY_FIELD)
    assert refused == ["actuator.torque_max"] and "torque_max" not in kept["actuator"]
    assert json.loads(base[1])["parameter"] == "Ks"


def test_identify_writes_only_fields_that_design_uses(tmp_path, bases, root):
    """The spec identify writes, walked through design: each of its fields changes the design's output."""
    import yaml

    out = tmp_path / "identified.yaml"
    result = runner.invoke(
        app, ["identify", str(root / "specs" / "drive-frf.csv"), "--with-lag", "--with-delay", "-o", str(out)]
    )
    assert result.exit_code == 0, result.output
    spec = yaml.safe_load(out.read_text())
    assert {"plant", "actuator", "sensor", "gamma"} <= set(spec)
    for field in _fields(spec):
        if field != "free":  # not written by identify
            _check_field(tmp_path, bases, "design", spec, field)


def test_refusal_names_the_fields_and_exits_2(tmp_path, root):
    result = runner.invoke(
        app, ["sweep-q", str(root / "specs" / "measured-drive.yaml"), "--param", "Jm", "--from", "3e-3", "--to", "5e-3"]
    )
    assert result.exit_code == 2
    assert "actuator.torque_max" in result.output  # the losses, lag and delay it uses (its as-built columns)
    for field in ("plant.cs", "actuator.torque_lag_s", "sensor.delay_s"):
        assert field not in result.output
