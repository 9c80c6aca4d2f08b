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
        except (typer.Exit, typer.Abort, typer.BadParameter):
            raise  # Typer's own: exit codes 0/1 and 2 with a usage message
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
        # A pipe gets a fixed width rather than rich's default of 80 columns.
        console = Console(highlight=False, width=None if sys.stdout.isatty() else 120)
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


def parse_gamma(text: Optional[str]) -> Optional[list[float]]:
    """`2.5,2,2,2` -> [2.5, 2.0, 2.0, 2.0]: four positive finite ratios, gamma_1 first."""
    if text is None:
        return None
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise typer.BadParameter(f"{text!r}: expected comma-separated numbers such as 2.5,2,2,2") from None
    if len(values) != 4 or not all(0.0 < v < float("inf") for v in values):
        raise typer.BadParameter(f"{text!r}: m-IPD needs four positive finite ratios gamma_1..gamma_4")
    return values


class Progress:
    """A progress bar on stderr for long runs, and nothing when stderr is not a terminal."""

    def __init__(self, total: int, label: str, minimum: int = 2000):
        self._bar = None
        if total >= minimum and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import Progress as RichProgress

            self._bar = RichProgress(console=Console(stderr=True), transient=True)
            self._task = self._bar.add_task(label, total=total)
            self._bar.start()

    def __call__(self, done: int, total: int) -> None:
        if self._bar is not None:
            self._bar.update(self._task, completed=done, total=total)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()


@app.command(
    "sweep-q",
    help=(
        "The nominal m-IPD design over a range of inertia ratios q (paper 000, Figs. 8, 11, 12, 14): "
        "tau1, tau2, gains, margins, Ms, Mt and step metrics per point; points below the bound of "
        "(34) are kept as infeasible rows. With a SPEC, --param sweeps one plant field (Jm, Jl or "
        "Ks; q for a normalized spec) with the others held, and adds physical gains and times in s. "
        "Times without _s are normalized (t* = w_a t). " + METRICS_HELP + " " + EXIT_CODES_HELP
    ),
)
@guarded
def sweep_q(
    spec: Annotated[Optional[Path], typer.Argument(help="Optional YAML spec whose plant is swept by --param.")] = None,
    q_min: Annotated[Optional[float], typer.Option("--q-min", help="Smallest q (without a spec; default 0.25).")] = None,
    q_max: Annotated[Optional[float], typer.Option("--q-max", help="Largest q (without a spec; default 0.95).")] = None,
    points: Annotated[int, typer.Option("--points", "-n", min=1, max=1_000_000, help="Number of points.")] = 200,
    gamma: Annotated[Optional[str], typer.Option("--gamma", help="Ratios gamma_1..gamma_4, comma-separated; default: the spec's, else 2.5,2,2,2.")] = None,
    param: Annotated[Optional[str], typer.Option("--param", help="With a spec: the plant field to sweep (Jm, Jl, Ks or q).")] = None,
    start: Annotated[Optional[float], typer.Option("--from", help="With --param: first value (SI units).")] = None,
    stop: Annotated[Optional[float], typer.Option("--to", help="With --param: last value (SI units).")] = None,
    log: Annotated[bool, typer.Option("--log", help="Space the points geometrically instead of linearly.")] = False,
    format: FormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[Optional[Path], typer.Option("--plot", help="Also draw tau, gains and robustness against the swept value (.png or .svg).")] = None,
    debug: DebugOption = False,
) -> None:
    import numpy as np

    from .core.sweep import sweep_mipd
    from .core.twomass import NOMINAL_GAMMA, TwoMassPlant
    from .report import sweep_columns, sweep_table, sweep_to_csv, sweep_to_json

    ratios = parse_gamma(gamma)
    if plot is not None:
        from .plots import check_picture_path

        check_picture_path(plot)
    spacing = np.geomspace if log else np.linspace
    if spec is None:
        if param or start is not None or stop is not None:
            raise typer.BadParameter("--param, --from and --to need a SPEC; without one, use --q-min and --q-max")
        low, high = 0.25 if q_min is None else q_min, 0.95 if q_max is None else q_max
        if not 0.0 < low <= high < 1.0:
            raise typer.BadParameter(f"need 0 < --q-min <= --q-max < 1, got {low} and {high}")
        plants, swept, label = TwoMassPlant.from_q(spacing(low, high, points)), None, "inertia ratio q = Jm/(Jm+Jl)"
        ratios = ratios or list(NOMINAL_GAMMA)
    else:
        from .spec import load_design_spec

        if q_min is not None or q_max is not None:
            raise typer.BadParameter("with a SPEC, sweep a plant field with --param, --from and --to")
        if param is None or start is None or stop is None:
            raise typer.BadParameter("with a SPEC, give --param, --from and --to")
        if not (0.0 < start < float("inf") and 0.0 < stop < float("inf")):
            raise typer.BadParameter(f"--from and --to must be positive and finite, got {start} and {stop}")
        loaded = load_design_spec(spec)
        plants = loaded.plant.family(param, spacing(start, stop, points))
        swept = None if param == "q" else param
        label = {"q": "inertia ratio q", "Jm": "motor inertia Jm [kg m^2]", "Jl": "load inertia Jl [kg m^2]",
                 "Ks": "shaft stiffness Ks [N m/rad]"}[param]
        ratios = ratios or loaded.gamma
    progress = Progress(points, "sweeping")
    try:
        result = sweep_mipd(plants, ratios, progress)
    finally:
        progress.close()
    meta = {"gamma": list(result.gamma), "q_bound": result.q_bound, "tau_min": result.tau_min,
            "tau_max": result.tau_max, "parameter": swept or "q", "points": points}
    columns = sweep_columns(result, swept)
    if format is Format.json:
        text = sweep_to_json({k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in meta.items()}, columns)
    elif format is Format.csv:
        text = sweep_to_csv(columns)
    else:
        text = render_table(sweep_table(meta, columns), to_file=output is not None)
    write_output(text, output)
    if plot is not None:
        from .plots import sweep_figure

        sweep_figure(columns, meta, swept or "q", label, plot)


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
