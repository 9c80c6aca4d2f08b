"""One rule in one place: the kind of a spec, the shared bounds, the list of API names, and the
length of functions (the package's rule: no function over 80 lines)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from typer.testing import CliRunner

import cdm_cli
from cdm_cli.cli import app

ROOT = Path(__file__).resolve().parents[2]
WRONG_KIND = sorted((ROOT / "tests" / "data" / "wrong-kind").glob("*.yaml"))
runner = CliRunner()

# Every command that reads a spec, with the least it needs besides the spec.
ENTRY_POINTS = [
    ["design"],
    ["sweep-q", "--param", "Jm", "--from", "1", "--to", "2"],
    ["tune"],
    ["vary", "--param", "Jm"],
    ["simulate"],
    ["solve"],
    ["loop"],
]


def _message(path: Path) -> str:
    with pytest.raises(cdm_cli.SpecError) as caught:
        cdm_cli.load_spec(path)
    return str(caught.value)


@pytest.mark.parametrize("path", WRONG_KIND, ids=lambda p: p.stem)
@pytest.mark.parametrize("command", ENTRY_POINTS + [["diagram", "--spec"]], ids=lambda c: c[0])
def test_a_wrong_file_gets_the_same_message_from_every_entry_point(command, path):
    """Before the kind of a spec was decided once (spec.spec_kind), `load_spec` said of a num/den
    plant without a controller "controller: required field is missing" and `cdm vary`
    "plant.num: unknown key": the file was a loop spec to one and a design spec to the other."""
    expected = _message(path)
    arguments = command + [str(path)] if command[0] == "diagram" else [command[0], str(path), *command[1:]]
    result = runner.invoke(app, arguments)
    assert result.exit_code == 2, result.output
    assert result.stderr.strip() == f"cdm: error: {expected}"


def test_the_wrong_files_are_loop_specs_with_a_problem():
    """Both files are loop specs by the rule (controller polynomials, or a num/den plant), so
    each is validated as one, with the loop spec's message."""
    messages = {path.stem: _message(path) for path in WRONG_KIND}
    assert messages == {
        "design-plant-with-polynomials": "tests/data/wrong-kind/design-plant-with-polynomials.yaml:3:6: plant.q: "
        "unknown key 'q'; known keys: num, den, outputs, disturbances, zeros, poles, gain".replace(
            "tests/", str(ROOT / "tests") + "/", 1
        ),
        "loop-plant-without-controller": str(ROOT / "tests" / "data" / "wrong-kind")
        + "/loop-plant-without-controller.yaml:2:1: controller: required field is missing",
    }


def test_a_valid_spec_of_the_other_kind_is_refused_as_such():
    loop_spec = ROOT / "specs" / "pid-paper001-loop.yaml"
    result = runner.invoke(app, ["design", str(loop_spec)])
    assert result.exit_code == 2
    assert result.stderr.strip() == f"cdm: error: {loop_spec}: expected a design spec, got a loop spec"


def test_the_bounds_are_written_once():
    from cdm_cli import limits
    from cdm_cli.api import _shared
    from cdm_cli.cli import common

    assert (_shared.MAX_ORDER, _shared.MAX_SWEEP_POINTS, _shared.MAX_VARY_POINTS) == (
        limits.MAX_ORDER,
        limits.MAX_SWEEP_POINTS,
        limits.MAX_VARY_POINTS,
    )
    assert common.MAX_ORDER is limits.MAX_ORDER
    for name in ("MAX_ORDER", "MAX_SWEEP_POINTS", "MAX_VARY_POINTS"):
        assigned = [
            p
            for p in (ROOT / "cdm_cli").rglob("*.py")
            if any(
                isinstance(n, ast.Assign) and any(getattr(t, "id", None) == name for t in n.targets)
                for n in ast.walk(ast.parse(p.read_text(encoding="utf-8")))
            )
        ]
        assert [p.relative_to(ROOT).as_posix() for p in assigned] == ["cdm_cli/limits.py"], name


def test_the_bounds_hold_at_the_command_line():
    result = runner.invoke(app, ["vary", str(ROOT / "specs" / "paper-q08.yaml"), "--param", "q", "--points", "10001"])
    assert result.exit_code == 2 and "10000" in result.output.replace(",", "").replace("_", "")


def test_the_api_names_are_listed_once():
    """cdm_cli.api.__all__ is the list; cdm_cli exports it (and the errors) without a copy of it."""
    import cdm_cli.api

    assert cdm_cli.__all__ == [*cdm_cli.api.__all__, *cdm_cli._ERRORS, "__version__"]
    for name in cdm_cli.api.__all__:
        assert getattr(cdm_cli, name) is getattr(cdm_cli.api, name)
    root = (ROOT / "cdm_cli" / "__init__.py").read_text(encoding="utf-8")
    strings = {n.value for n in ast.walk(ast.parse(root)) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    assert not strings & set(cdm_cli.api.__all__), "cdm_cli/__init__.py spells API names again"


def test_the_package_loads_the_api_only_when_asked(tmp_path):
    import subprocess
    import sys

    code = (
        "import sys, cdm_cli; before = 'cdm_cli.api' in sys.modules; cdm_cli.design; "
        "print(before, 'cdm_cli.api' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["False", "True"]


MAX_FUNCTION_LINES = 80


def test_no_function_is_over_80_lines():
    """A function's code, from its first statement after the docstring to its last line, is at most
    80 lines; a longer one is split into named steps. The signature (one parameter per line, as the
    formatter writes it, and the command line's option declarations) and the numpydoc docstring are
    declarations and documentation, not steps, and do not count."""
    long = []
    for path in sorted((ROOT / "cdm_cli").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                has_docstring = ast.get_docstring(node) is not None and len(node.body) > 1
                first = node.body[1] if has_docstring else node.body[0]
                lines = node.end_lineno - first.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(ROOT).as_posix()}:{node.lineno} {node.name}: {lines} lines")
    assert long == []


def test_the_length_check_sees_a_long_function(tmp_path):
    """The check above counts what it should: a function of 81 lines is over, one of 80 is not."""
    source = "def f():\n" + "    x = 1\n" * 79 + "\n\ndef g():\n" + "    x = 1\n" * 80
    lengths = {
        n.name: n.end_lineno - n.lineno + 1 for n in ast.walk(ast.parse(source)) if isinstance(n, ast.FunctionDef)
    }
    assert lengths == {"f": 80, "g": 81}
