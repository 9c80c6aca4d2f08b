"""The `cdm` command line: parse, load, call the core, render. Nothing else.

Heavy modules (numpy, pydantic, rich) are imported inside the commands so that
`cdm --help` and shell completion start fast.
"""

from __future__ import annotations

import functools
import os
import sys
import tempfile
from enum import Enum
from pathlib import Path
from typing import Annotated, Callable, Optional

import typer

from .errors import CdmError

EXIT_CODES_HELP = (
    "Exit codes: 0 done and every stated requirement met; 1 design computed but a requirement "
    "or the target is not met (the report is still written); 2 bad command line or bad spec; "
    "3 no feasible design; 4 internal consistency check failed (a bug)."
)
METRICS_HELP = (
    "Step metrics: rise time 10-90 % of the final value, crossings located exactly on the "
    "analytic response; settling time in the 2 % band; overshoot in % of the final value."
)

app = typer.Typer(
    name="cdm",
    help="Controller design by the Coefficient Diagram Method. " + EXIT_CODES_HELP,
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


class Format(str, Enum):
    table = "table"
    json = "json"
    csv = "csv"


FormatOption = Annotated[Format, typer.Option("--format", "-f", help="table for people; json or csv for scripts.")]
OutputOption = Annotated[
    Optional[Path], typer.Option("--output", "-o", help="Write to this file (whole or not at all) instead of stdout.")
]
DebugOption = Annotated[bool, typer.Option("--debug", help="Show the traceback of an unexpected error.")]


def _fail(message: str, code: int) -> None:
    sys.stderr.write(f"cdm: error: {message}\n")
    raise typer.Exit(code)


def guarded(command: Callable) -> Callable:
    """Turn CdmError into its message and exit code; never show a traceback unless --debug."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except typer.Exit:
            raise
        except CdmError as exc:
            _fail(str(exc), exc.exit_code)
        except Exception as exc:  # a bug: say so briefly, exit 4
            if kwargs.get("debug"):
                raise
            _fail(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)", 4)

    return wrapper


def write_output(text: str, output: Optional[Path]) -> None:
    """Print to stdout, or write the file atomically: a temporary file renamed into place."""
    if output is None:
        sys.stdout.write(text)
        return
    target = output.resolve()
    if target.is_dir():
        raise CdmError(f"{output}: is a directory")
    if not target.parent.is_dir():
        raise CdmError(f"{output}: the folder {target.parent} does not exist")
    handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "w", encoding="utf-8", newline="") as stream:
            stream.write(text)
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def render_table(renderables: list, to_file: bool) -> str:
    from rich.console import Console

    if not to_file:
        console = Console(highlight=False)
        for item in renderables:
            console.print(item)
        return ""
    console = Console(record=True, width=110, color_system=None, file=open(os.devnull, "w"), highlight=False)
    for item in renderables:
        console.print(item)
    return console.export_text()


@app.command(
    help=(
        "Design the m-IPD speed controller of a two-mass drive from a YAML spec (paper 000): "
        "q, w_a, w_r (10), (12); tau from (32); gains (26) and (15)-(18); then check step "
        "responses, margins, Ms, Mt and the target. " + METRICS_HELP + " " + EXIT_CODES_HELP
    )
)
@guarded
def design(
    spec: Annotated[Path, typer.Argument(help="YAML spec; `cdm init FILE` writes a starter.")],
    format: FormatOption = Format.table,
    output: OutputOption = None,
    debug: DebugOption = False,
) -> None:
    from .core.assessment import assess_mipd
    from .core.twomass import design_mipd
    from .report import design_tables, design_to_dict, to_csv_rows, to_json
    from .spec import load_design_spec

    loaded = load_design_spec(spec)
    result = design_mipd(loaded.plant.to_plant(), loaded.gamma)
    assessment = assess_mipd(result, loaded.to_target(), loaded.to_requirements())
    data = design_to_dict(loaded.name, result, assessment)
    if format is Format.json:
        text = to_json(data)
    elif format is Format.csv:
        text = to_csv_rows([data])
    else:
        text = render_table(design_tables(data), to_file=output is not None)
    write_output(text, output)
    if not assessment.all_met:
        raise typer.Exit(1)


@app.command(help="Print the JSON Schema (draft-07) of the design spec, for editors that complete and check YAML.")
@guarded
def schema(output: OutputOption = None, debug: DebugOption = False) -> None:
    from .report import to_json
    from .spec import design_schema

    write_output(to_json(design_schema()), output)


STARTER_SPEC = """\
# yaml-language-server: $schema=cdm-spec.schema.json
# A starter spec for `cdm design`. `cdm schema -o cdm-spec.schema.json` writes the
# schema beside it, so that an editor can complete and check this file.
name: my-drive
description: two-mass drive, m-IPD speed control by characteristic ratio assignment

plant:                 # physical form; or give `q: 0.6` alone for the normalized model (13)
  Jm: 4.016e-3         # motor inertia, kg m^2
  Jl: 2.4e-3           # load inertia, kg m^2
  Ks: 39.2             # shaft stiffness, N m/rad

gamma: [2.5, 2, 2, 2]  # characteristic ratios gamma_1..gamma_4 (the nominal set, eq. 7)

target:
  rise_time: 0.05      # wanted 10-90 % rise time, s
  output: load         # load (default) or drive speed

requirements:          # each failed limit makes `cdm design` exit 1
  overshoot_max_pct: 5
  phase_margin_min_deg: 15
"""


@app.command(help="Write a commented starter spec that `cdm design` accepts.")
@guarded
def init(
    file: Annotated[Path, typer.Argument(help="Where to write the spec.")],
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
    debug: DebugOption = False,
) -> None:
    if file.exists() and not force:
        raise CdmError(f"{file}: exists already; use --force to overwrite it")
    write_output(STARTER_SPEC, file)
    sys.stderr.write(f"wrote {file}; run `cdm design {file}`\n")


def main() -> None:  # pragma: no cover - entry point for `python -m cdm_cli`
    app()
