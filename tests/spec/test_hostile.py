"""Hostile specs: every one is refused quickly, in little memory, with a located one-line message.

Each file of tests/data/hostile/ (and the large or special ones generated here) is
run through `cdm design`, `cdm solve` and `cdm loop` in a child process limited to
512 MiB of address space (`resource.setrlimit(RLIMIT_AS)`) and a few seconds. Before
the loader's caps a 342-byte alias bomb grew past 3 GB, and a FIFO or /dev/zero as
the spec path never returned. The children are forked from a copy of cdm that has
already imported itself (conftest.CdmChild), so that the hundred runs do not each pay
an interpreter's start-up; one run is `python -m cdm_cli` itself, start-up included.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HOSTILE = ROOT / "tests" / "data" / "hostile"
MEMORY = 512 << 20
TIMEOUT = 10.0  # s; the refusals take well under one on an idle machine, start-up included
COMMANDS = ["design", "solve", "loop"]

# file -> words of the message that every command must give (the loader refuses before the models).
LOADER_REFUSES = {
    "billion-laughs.yaml": ":1:20: the aliases expand to more than 10000 values",
    "recursive-alias-mapping.yaml": ":2:8: plant.again: recursive alias",
    "recursive-alias-list.yaml": ":4:8: gamma[2]: recursive alias",
    "deep-nesting.yaml": ":4:39: nested deeper than 32 levels",
    "long-integer.yaml": ":3:6: an integer of 5000 digits is out of range",
    "long-hex-integer.yaml": ":3:6: an integer of 1000 digits is out of range",
    "integer-beyond-double.yaml": ":3:6: the integer '1000",
    "float-tag-nope.yaml": ":2:6: 'nope' is not a valid !!float",
    "int-tag-fraction.yaml": ":2:6: '0.6' is not a valid !!int",
    "bool-tag-yes.yaml": ":4:7: 'yes' is not a valid !!bool",
    "lone-surrogate.yaml": ":3:7: the text holds a lone surrogate U+D800",
    "lone-surrogate-key.yaml": ":3:1: the text holds a lone surrogate U+DFFF",
    "control-character.yaml": ":4:7: the text holds the control character U+001B",
    "raw-bell-character.yaml": ":3:12: the character U+0007 is not allowed in YAML",
    "python-object-tag.yaml": ":1:8: the tag '!!python/object/apply:os",
    "python-name-tag.yaml": ":3:7: the tag '!!python/name:os.system' is not allowed",
    "set-tag.yaml": ":1:8: the tag '!!set' is not allowed",
    "local-tag.yaml": ":2:6: the tag '!pi' is not allowed",
    "binary-tag.yaml": ":3:7: the tag '!!binary' is not allowed",
    "two-documents.yaml": ":3:1: YAML syntax error: but found another document",
    "undefined-alias.yaml": ":2:6: YAML syntax error: found undefined alias",
    "long-key.yaml": ":3:1: top level: a key of 300 characters",
    # YAML 1.2 (section 5.4) breaks lines at LF and CR only: after U+2028, U+2029 or U+0085 the line
    # goes on, and the key after it is a syntax error where YAML 1.1 (PyYAML) read a second key.
    "line-separator-hides-a-target.yaml": ":2:35: YAML syntax error: mapping values are not allowed here",
    "paragraph-separator-hides-requirements.yaml": ":2:16: YAML syntax error: expected <block end>",
    "next-line-hides-a-target.yaml": ":1:19: YAML syntax error: mapping values are not allowed here",
}
# file -> (line of the value of `plant:`, the description): U+2028 is an ordinary character of a comment or a
# string, so the spec has no target; and the lines are counted at LF only.
READ_AS_TEXT = {
    "line-separator-in-a-comment.yaml": (4, None),
    "line-separator-in-a-quoted-description.yaml": (4, "two-mass drive\u2028target: {rise_time: 1e-9}"),
}
# file -> (design's message, loop's message): YAML 1.2 reads these as strings or inf, which the models refuse.
# Every command reads these as what they are, design specs (spec.spec_kind), so the loop
# commands give the design spec's message too.
MODELS_REFUSE = {
    "sexagesimal.yaml": (
        ":3:6: plant.q: expected a number, got '1:30'",
        ":3:6: plant.q: expected a number, got '1:30'",
    ),
    "yaml11-on.yaml": (
        ":2:8: plant: expected a mapping (key: value), got 'on'",
        ":2:8: plant: expected a mapping (key: value), got 'on'",
    ),
    "float-overflow.yaml": (
        ":2:6: plant.q: expected a finite number, got inf",
        ":2:6: plant.q: expected a finite number, got inf",
    ),
}


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


@pytest.fixture
def run_cdm(cdm_child):
    """`cdm ARGS` in a child process limited to MEMORY, forked from a pre-imported cdm (conftest.CdmChild):
    the child is as `python -m cdm_cli` is once started. The start-up itself is run and timed, under the
    same limit, by test_the_alias_bomb_is_small_and_refused_fast."""

    def run(*args: str, stdin=None) -> tuple[subprocess.CompletedProcess, float]:
        start = time.monotonic()
        result = cdm_child.run(args, stdin=stdin, timeout=TIMEOUT, rlimits={"RLIMIT_AS": (MEMORY, MEMORY)})
        return result, time.monotonic() - start

    return run


def run_python_m(*args: str) -> tuple[subprocess.CompletedProcess, float]:
    """`python -m cdm_cli ARGS`, start-up included, in a child limited to MEMORY."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "PYTHONDONTWRITEBYTECODE": "1"}
    start = time.monotonic()
    result = subprocess.run(
        [sys.executable, "-m", "cdm_cli", *args],
        cwd=ROOT,
        stdin=subprocess.DEVNULL,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        preexec_fn=_limited,
        env=env,
    )
    return result, time.monotonic() - start


def assert_refused(result: subprocess.CompletedProcess, source: str, words: str, one_line: bool = True) -> None:
    assert result.returncode == 2, result.stderr
    assert result.stdout == ""
    assert "Traceback" not in result.stderr and "internal error" not in result.stderr, result.stderr
    lines = result.stderr.splitlines()
    assert lines[0].startswith(f"cdm: error: {source}"), result.stderr
    assert words in lines[0], result.stderr
    if one_line:
        assert len(lines) == 1, result.stderr
    else:  # one located line per problem the models found, each naming the file
        assert all(line.startswith(source) for line in lines[1:]), result.stderr


def test_the_corpus_is_the_one_tested():
    on_disk = {p.name for p in HOSTILE.iterdir()}
    assert on_disk == set(LOADER_REFUSES) | set(MODELS_REFUSE) | set(READ_AS_TEXT)


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("name", sorted(LOADER_REFUSES))
def test_corpus_file_refused_by_the_loader(name, command, run_cdm):
    path = f"tests/data/hostile/{name}"
    owned = Path("/tmp/cdm-owned")  # what python-object-tag.yaml would write if its tag were constructed
    owned.unlink(missing_ok=True)
    result, _ = run_cdm(command, path)
    assert_refused(result, path, LOADER_REFUSES[name])
    assert not owned.exists()


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("name", sorted(MODELS_REFUSE))
def test_corpus_file_refused_by_the_models(name, command, run_cdm):
    path = f"tests/data/hostile/{name}"
    result, _ = run_cdm(command, path)
    design_words, loop_words = MODELS_REFUSE[name]
    assert_refused(result, path, design_words if command == "design" else loop_words, one_line=command == "design")


@pytest.mark.parametrize("name", sorted(READ_AS_TEXT))
def test_corpus_file_whose_line_separator_is_text(name, run_cdm):
    """Before, YAML 1.1's breaks made `target: {rise_time: 1e-9}` a live key of these specs."""
    from cdm_cli.spec.loader import parse_yaml

    path = HOSTILE / name
    plant_line, description = READ_AS_TEXT[name]
    data, marks = parse_yaml(path.read_text(encoding="utf-8"), name)
    assert "target" not in data and data.get("description") == description
    assert marks[("plant",)][0] == plant_line
    result, _ = run_cdm("design", str(path), "-f", "json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["target"] is None


def test_the_alias_bomb_is_small_and_refused_fast():
    """342 bytes that expand to 9^9 = 387,420,489 strings; refused by `python -m cdm_cli`, start-up included."""
    assert (HOSTILE / "billion-laughs.yaml").stat().st_size < 478
    result, elapsed = run_python_m("design", "tests/data/hostile/billion-laughs.yaml")
    assert_refused(result, "tests/data/hostile/billion-laughs.yaml", "aliases expand")
    assert elapsed < TIMEOUT


# -- generated: large files and special files --------------------------------------------
def _large(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    """name -> (path, words): the cases too large to commit."""
    big = tmp_path / "two-mib.yaml"
    big.write_text("plant:\n  q: 0.6\n" + "# padding to two MiB\n" * 100_000)
    sparse = tmp_path / "fifty-mb.yaml"
    with open(sparse, "wb") as stream:
        stream.truncate(50_000_000)  # 50 MB of zeros on disk, without writing them
    wide = tmp_path / "wide-list.yaml"
    wide.write_text("plant:\n  q: 0.6\ngamma: [" + "2," * 500_000 + "2]\n")  # just under 1 MiB, 500001 values
    assert wide.stat().st_size < 1 << 20
    fifo = tmp_path / "spec.fifo"
    os.mkfifo(fifo)
    return {
        "two-mib": (big, ": is 2100016 bytes; a spec may be at most 1048576 bytes (1 MiB)"),
        "fifty-mb": (sparse, ": is 50000000 bytes; a spec may be at most 1048576 bytes"),
        "wide-list": (wide, ":3:19995: more than 10000 values"),
        "fifo": (fifo, ": is not a regular file (a FIFO, device or socket)"),
        "dev-zero": (Path("/dev/zero"), ": is not a regular file"),
        "directory": (tmp_path, ": is a directory, not a spec file"),
    }


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("name", ["two-mib", "fifty-mb", "wide-list", "fifo", "dev-zero", "directory"])
def test_generated_file_refused(tmp_path, name, command, run_cdm):
    path, words = _large(tmp_path)[name]
    result, _ = run_cdm(command, str(path))
    assert_refused(result, str(path), words)


@pytest.mark.parametrize("command", COMMANDS)
def test_endless_standard_input_is_capped(command, run_cdm):
    with open("/dev/zero", "rb") as zeros:
        result, _ = run_cdm(command, "-", stdin=zeros)
    assert_refused(result, "<stdin>", "larger than 1048576 bytes (1 MiB)")


def test_a_spec_on_standard_input_is_read(tmp_path, run_cdm):
    with open(ROOT / "specs" / "paper-q06.yaml", "rb") as spec:
        result, _ = run_cdm("design", "-", "--format", "json", stdin=spec)
    assert result.returncode == 0, result.stderr
    assert '"name": "paper-q0.6"' in result.stdout


def test_thousands_of_problems_are_summarized(tmp_path, run_cdm):
    """3000 unknown keys: 20 located lines and a count, not 3000 lines."""
    path = tmp_path / "many-problems.yaml"
    path.write_text("plant: {q: 0.6}\nrequirements: {" + ", ".join(f"k{i}: 1" for i in range(3000)) + "}\n")
    result, _ = run_cdm("design", str(path))
    assert_refused(result, str(path), "requirements.k0: unknown key 'k0'", one_line=False)
    lines = result.stderr.splitlines()
    assert len(lines) == 21 and lines[-1] == f"{path}: and 2980 more problems"


def test_the_name_of_an_output_cannot_hide_control_characters(tmp_path, run_cdm):
    """A message that echoes a path or a value escapes control characters: nothing reaches the terminal raw."""
    result, _ = run_cdm("design", str(tmp_path / "x\x1b[2Jy.yaml"))
    assert result.returncode == 2
    assert "\x1b" not in result.stderr and "x\\x1b[2Jy.yaml: no such file" in result.stderr
