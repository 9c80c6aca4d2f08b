"""Closed and full standard streams: exit 2 with the stream named, never exit 4 or a traceback; and a
stderr that cannot be written never changes the exit code of the work.

A closed descriptor (`<&-`, `>&-`, `2>&-`) can only be given to a fresh interpreter, which then
starts with sys.stdin, sys.stdout or sys.stderr None: those cases run `python -m cdm_cli` with the
descriptor closed before exec (preexec_fn). /dev/full is given to a child forked from a pre-imported
cdm (conftest.CdmChild). Before, `cdm design - <&-` was exit 4 (AttributeError on None),
`cdm --version >/dev/full` and `cdm -h >/dev/full` a traceback, and `cdm init x.yaml --force
2>/dev/full` wrote the file and exited 1.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "specs" / "paper-q06.yaml"
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "PYTHONDONTWRITEBYTECODE": "1"}
NO_STDIN = "cdm: error: cannot read standard input: it is closed\n"
NO_STDOUT = "cdm: error: cannot write standard output: it is closed\n"
FULL = "cdm: error: cannot write standard output: No space left on device\n"


def closed(*fds: int):
    def close() -> None:
        for fd in fds:
            os.close(fd)

    return close


def cdm(args, *, closing=(), **options) -> subprocess.CompletedProcess:
    """`python -m cdm_cli ARGS` with the descriptors in `closing` closed; the others are pipes."""
    pipes = {name: subprocess.PIPE for name, fd in (("stdin", 0), ("stdout", 1), ("stderr", 2)) if fd not in closing}
    pipes.update(options)
    child = subprocess.Popen(
        [sys.executable, "-m", "cdm_cli", *map(str, args)], cwd=ROOT, env=ENV, preexec_fn=closed(*closing), **pipes
    )
    stdout, stderr = child.communicate(timeout=60)
    return subprocess.CompletedProcess(args, child.returncode, (stdout or b"").decode(), (stderr or b"").decode())


# Every command that reads a spec or a measurement from `-`.
READS_STDIN = {
    "design": ["design", "-"],
    "loop": ["loop", "-"],
    "solve": ["solve", "-"],
    "vary": ["vary", "-", "--param", "Jl"],
    "simulate": ["simulate", "-"],
    "tune": ["tune", "-"],
    "identify": ["identify", "-"],
    "diagram": ["diagram", "--spec", "-"],
    "sweep-q": ["sweep-q", "-", "--param", "Jl", "--from", "1", "--to", "2"],
}


@pytest.mark.parametrize("command", sorted(READS_STDIN))
def test_a_closed_standard_input_is_exit_2(command):
    result = cdm(READS_STDIN[command], closing=[0])
    assert (result.returncode, result.stderr, result.stdout) == (2, NO_STDIN, "")


@pytest.mark.parametrize(
    "args",
    [["design", SPEC], ["design", SPEC, "-f", "json"], ["--version"], ["-h"], ["design", "-h"], ["init", "-"]],
    ids=lambda a: " ".join(map(str, a)),
)
def test_a_closed_standard_output_is_exit_2(args):
    result = cdm(args, closing=[1])
    assert (result.returncode, result.stderr) == (2, NO_STDOUT)


@pytest.mark.parametrize(
    "args",
    [
        ["--version"],
        ["-h"],
        ["design", "-h"],
        ["init", "-"],
        ["schema"],
        ["loop", ROOT / "specs" / "pid-paper001-loop.yaml", "-f", "markdown"],
    ],
    ids=lambda a: " ".join(map(str, a)),
)
def test_a_full_standard_output_is_exit_2(args, cdm_child):
    with open("/dev/full", "w") as full:
        result = cdm_child.run(args, stdout=full)
    assert (result.returncode, result.stderr) == (2, FULL)


def test_a_full_standard_error_leaves_the_exit_code_of_the_work(tmp_path, cdm_child):
    with open("/dev/full", "w") as full:
        missing = cdm_child.run(["design", tmp_path / "nonexist.yaml"], stderr=full)
        spec = tmp_path / "x.yaml"
        spec.write_text("old")
        init = cdm_child.run(["init", spec, "--force"], stderr=full)
        design = cdm_child.run(["design", SPEC, "-f", "json"], stderr=full)
    assert missing.returncode == 2 and missing.stdout == ""
    assert init.returncode == 0 and spec.read_text().startswith("# yaml-language-server")
    assert design.returncode == 0 and json.loads(design.stdout)["name"] == "paper-q0.6"


def test_a_closed_standard_error_leaves_the_exit_code_and_the_outputs(tmp_path):
    """With descriptor 2 closed, the first file cdm opens would be descriptor 2, and every message
    would go into it: cdm gives 2 to /dev/null first, so the report holds the report only."""
    report = tmp_path / "report.json"
    missing = cdm(["design", tmp_path / "nonexist.yaml"], closing=[2])
    written = cdm(["design", SPEC, "-f", "json", "-o", report, "--plot", tmp_path / "d.png"], closing=[2])
    identified = cdm(
        ["identify", ROOT / "specs" / "drive-frf.csv", "--with-lag", "--with-delay", "-o", tmp_path / "drive.yaml"],
        closing=[2],
    )
    assert missing.returncode == 2 and written.returncode == 0
    assert json.loads(report.read_text())["name"] == "paper-q0.6"
    assert identified.returncode == 0 and (tmp_path / "drive.yaml").read_text().startswith("# Identified by")


def test_closed_streams_all_at_once():
    result = cdm(["design", "-"], closing=[0, 1, 2])
    assert result.returncode == 2
