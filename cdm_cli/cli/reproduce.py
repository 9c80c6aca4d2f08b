"""`cdm reproduce paper000|paper001 -o DIR`: the papers' computed figures and printed numbers, regenerated."""

from __future__ import annotations

import sys
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from .common import DebugOption, Format, TextFormat, as_format, command, examples, guarded, render_tables, write_output

if TYPE_CHECKING:  # what the command receives: the callback turns the TextFormat choice into its Format
    SummaryFormatOption = Format
else:
    SummaryFormatOption = Annotated[
        TextFormat,
        typer.Option(
            "--format",
            "-f",
            callback=as_format,
            help="The summary on stdout: table, json (numbers.json), csv (one row per entry) or markdown.",
        ),
    ]


class Paper(str, Enum):
    paper000 = "paper000"
    paper001 = "paper001"


def _summary_table(paper: str, entries) -> list:
    from rich.table import Table
    from rich.text import Text

    table = Table(title=f"{paper}: printed and computed", title_justify="left")
    for column in ("source", "quantity", "printed", "computed", "agrees"):
        table.add_column(column, overflow="fold")

    def short(value) -> str:
        if isinstance(value, float):
            return f"{value:.6g}"
        if isinstance(value, (list, tuple)):
            return "[" + ", ".join(short(v) for v in value) + "]"
        if isinstance(value, dict):
            return "; ".join(f"{k}: {v}" for k, v in value.items())
        return str(value)

    for e in entries:
        verdict = "yes" if e.agrees else ("no, known: see note" if e.known_discrepancy else "NO: unexpected")
        table.add_row(*(Text(x) for x in (e.source, e.quantity, short(e.printed), short(e.computed), verdict)))
    return [table]


def _print_summary(format: Format, paper: str, entries, data: dict) -> None:
    """The summary on stdout: the table, numbers.json itself, one CSV row per entry, or Markdown."""
    from ..report.encode import to_csv_rows, to_json

    if format is Format.json:
        write_output(to_json(data), None)
    elif format is Format.csv:
        write_output(to_csv_rows(data["entries"]), None)
    else:
        write_output(render_tables(_summary_table(paper, entries), format, None), None)


@command(
    short_help="Regenerate the papers' figures and numbers (figNN.png, numbers.json).",
    help=(
        "Reproduce a paper: draw every figure of it that is a computation as DIR/figNN.png, numbered "
        "as in the paper (block diagrams and sketches are skipped), and compare every number it prints "
        "with the tool's own computation in DIR/numbers.json, one entry "
        "{source, quantity, printed, computed, agrees, rule, note, known_discrepancy} each. agrees is "
        "decided by a tolerance that follows the printed digits (the rule field names it); where the "
        "paper is a misprint or imprecise, agrees is false and the note says why. A table of the "
        "entries goes to stdout, progress to stderr. "
        "Exit codes: 0 every entry as expected; 1 an entry the paper prints correctly disagrees "
        "(a regression), or a known misprint no longer shows; 2 the folder cannot be written; "
        "4 an internal consistency check failed."
    ),
    epilog=examples(
        "cdm reproduce paper000 -o paper000-figures",
        'cdm reproduce paper001 -o paper001-figures -f markdown >> "$GITHUB_STEP_SUMMARY"',
    ),
)
@guarded
def reproduce(
    paper: Annotated[
        Paper,
        typer.Argument(
            help="paper000 (Control of Transient Response via Polynomial Method) or paper001 (Controller Design for Time Domain Specifications)."
        ),
    ],
    folder: Annotated[
        Path,
        typer.Option(
            "--output", "-o", help="Folder for figNN.png and numbers.json; created if missing (its parent must exist)."
        ),
    ],
    format: SummaryFormatOption = Format.table,
    debug: DebugOption = False,
) -> None:
    from ..api import reproduce as reproduce_api

    def progress(step: str) -> None:
        sys.stderr.write(f"{paper.value}: {step} ...\n")
        sys.stderr.flush()

    report = reproduce_api(paper.value, folder, progress=progress)
    data = report.to_dict()
    counts = data["counts"]
    _print_summary(format, paper.value, report.entries, data)
    sys.stderr.write(
        f"{paper.value}: wrote {len(report.figures)} figures and numbers.json to {folder}; {counts['entries']} "
        f"entries, {counts['agree']} agree, {counts['known_discrepancies']} known discrepancies in the paper, "
        f"{counts['unexpected']} unexpected\n"
    )
    if report.unexpected:
        for e in report.unexpected:
            sys.stderr.write(f"cdm: unexpected: {e.source}: {e.quantity}: printed {e.printed}, computed {e.computed}\n")
        raise typer.Exit(1)


COMMANDS = (reproduce,)  # listed in this order by `cdm --help`
