"""Every shell example of README.md and docs/*.md is run, and its exit code and quoted output checked.

The pages mark their shell examples by the fence's language:

- ```console: a session. A line `$ COMMAND` is run; the lines after it, up to the next `$ ` line,
  are its output (stdout and stderr together). An output line `...` stands for any number of lines,
  and a line ending in `...` for any rest of that line.
- ```sh (or bash): a line per command; no output is quoted.

A command exits 0 unless it ends in `# exit N`. The install and test steps (`pip`, `pytest`,
`mkdocs`) are not run here: they are what .ci/run itself does. A fence without a language that
holds a `cdm` command fails the test, so that no example escapes it. The commands run in a
temporary folder holding a copy of specs/, with `cdm` the working tree's `python -m cdm_cli`,
forked from a pre-imported copy (tests/cdm_forked.py) rather than started afresh each time.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
NOT_RUN = ("pip ", "pytest", "mkdocs ")
EXIT = re.compile(r"\s+#\s*exit\s+(\d)\s*$")
FENCE = re.compile(r"^(\s*)```(\S*)\s*$")


@dataclass(frozen=True)
class Example:
    page: str
    line: int
    command: str
    exit_code: int
    output: tuple[str, ...] | None  # None: not quoted

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}"


def _blocks(path: Path):
    """(language, first line number, lines) of each fenced block of a page."""
    lines = path.read_text(encoding="utf-8").split("\n")
    k = 0
    while k < len(lines):
        opening = FENCE.match(lines[k])
        if not opening:
            k += 1
            continue
        indent, language, start, body = opening.group(1), opening.group(2), k + 1, []
        k += 1
        while k < len(lines) and not re.match(rf"^{indent}```\s*$", lines[k]):
            body.append(lines[k][len(indent) :])
            k += 1
        yield language, start + 1, body
        k += 1


def _command(text: str) -> tuple[str, int]:
    match = EXIT.search(text)
    return (text[: match.start()], int(match.group(1))) if match else (text, 0)


def _examples() -> list[Example]:
    found = []
    for path in PAGES:
        page = str(path.relative_to(ROOT))
        for language, first, body in _blocks(path):
            if language == "console":
                k = 0
                while k < len(body):
                    if not body[k].startswith("$ "):
                        k += 1
                        continue
                    command, code = _command(body[k][2:])
                    output, j = [], k + 1
                    while j < len(body) and not body[j].startswith("$ "):
                        output.append(body[j])
                        j += 1
                    while output and not output[-1].strip():
                        output.pop()
                    found.append(Example(page, first + k, command, code, tuple(output)))
                    k = j
            elif language in ("sh", "bash"):
                for k, text in enumerate(body):
                    if text.strip() and not text.lstrip().startswith("#"):
                        command, code = _command(text)
                        found.append(Example(page, first + k, command, code, None))
    return [e for e in found if not e.command.lstrip().startswith(NOT_RUN)]


def _untagged_commands() -> list[str]:
    return [
        f"{path.relative_to(ROOT)}:{first + k}: {text}"
        for path in PAGES
        for language, first, body in _blocks(path)
        if language == ""
        for k, text in enumerate(body)
        if re.match(r"^\s*(\$ )?cdm\s", text)
    ]


def _matches(expected: tuple[str, ...], actual: list[str]) -> bool:
    """Whether the output lines match the quoted ones, `...` lines and line ends as wildcards."""
    if not expected:
        return not actual
    head, rest = expected[0], expected[1:]
    if head.strip() == "...":
        return any(_matches(rest, actual[k:]) for k in range(len(actual) + 1))
    if not actual:
        return False
    line = actual[0].rstrip()
    ok = line.startswith(head[:-3]) if head.endswith("...") else line == head.rstrip()
    return ok and _matches(rest, actual[1:])


def _folder(tmp_path: Path, server: str | None) -> dict[str, str]:
    """A folder with a copy of specs/ and a `cdm` that runs the working tree, and its environment.
    With a fork server's address, `cdm` is tests/cdm_forked.py: the run is forked from a
    pre-imported cdm (conftest.CdmChild), as `python -m cdm_cli` once started."""
    shutil.copytree(ROOT / "specs", tmp_path / "specs")
    shim = tmp_path / "bin" / "cdm"
    shim.parent.mkdir()
    run = f'-I -S "{ROOT / "tests" / "cdm_forked.py"}"' if server else "-m cdm_cli"
    shim.write_text(f'#!/bin/sh\nexec "{sys.executable}" {run} "$@"\n')
    shim.chmod(0o755)
    return dict(
        os.environ,
        **({"CDM_FORK_SERVER": server} if server else {}),
        PATH=f"{shim.parent}{os.pathsep}{os.environ.get('PATH', '')}",
        PYTHONPATH=str(ROOT),
        COLUMNS="80",
        NO_COLOR="1",
        TERM="dumb",
    )


EXAMPLES = _examples()
PAGES_WITH_EXAMPLES = sorted({e.page for e in EXAMPLES})


def test_the_pages_have_examples():
    """The collection itself works: the README's worked example is found, with its quoted output."""
    readme = [e for e in EXAMPLES if e.page == "README.md"]
    assert len(readme) >= 5 and any(e.output for e in readme)


def test_every_cdm_example_is_marked():
    """A fenced block without a language that holds a `cdm` command would escape the runs below."""
    assert _untagged_commands() == []


def test_wildcards():
    assert _matches(("a", "...", "z"), ["a", "b", "c", "z"])
    assert _matches(("x = 1.2...",), ["x = 1.2345"])
    assert not _matches(("a", "z"), ["a", "b", "z"])
    assert not _matches(("x = 1.3...",), ["x = 1.2345"])


@pytest.mark.parametrize("page", PAGES_WITH_EXAMPLES)
def test_page_examples(page: str, tmp_path, cdm_child):
    """A page's examples run in their order, in one folder, as a reader would type them: a later
    one may use a file that an earlier one wrote."""
    env = _folder(tmp_path, getattr(cdm_child, "address", None))
    for example in (e for e in EXAMPLES if e.page == page):
        done = subprocess.run(
            ["bash", "-o", "pipefail", "-c", example.command],
            cwd=tmp_path,
            env=env,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            timeout=300,
        )
        said = done.stdout + done.stderr
        assert done.returncode == example.exit_code, (
            f"{example.id}: `{example.command}` exited {done.returncode}\n{said}"
        )
        if example.output is not None:
            assert _matches(example.output, said.rstrip("\n").split("\n") if said else []), (
                f"{example.id}: `{example.command}` printed\n{said}"
            )
