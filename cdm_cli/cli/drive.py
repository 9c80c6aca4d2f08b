"""The two-mass drive commands: `cdm design`, `sweep-q`, `tune`, `vary`, and `schema` and
`init` for their specs. Each parses, calls the API and renders."""

from __future__ import annotations

import sys
from enum import Enum
from pathlib import Path
from typing import Annotated, Any

import typer

from ..errors import CdmError
from ..limits import MAX_SWEEP_POINTS, MAX_VARY_POINTS
from ..numerals import parse_number
from .common import (
    EXIT_CODES_HELP,
    METRICS_HELP,
    VARY_PROGRESS_FROM,
    ComputationDelayOption,
    DebugOption,
    Format,
    FormatOption,
    Method,
    OutputOption,
    Progress,
    ReviewFormatOption,
    check_picture,
    command,
    emit,
    examples,
    guarded,
    method_option,
    parse_ratios,
    picture_option,
    render_tables,
    sample_time_option,
    write_output,
    write_output_blocks,
)


@command(
    short_help="Design a two-mass speed controller from a spec and check it.",
    help=(
        "Design the speed controller of a two-mass drive from a YAML spec (paper 000): q, w_a, w_r "
        "(10), (12); for m-IPD tau from (32), gains (26) and (15)-(18) (or I-PD, IP, or m-IPD with "
        "gamma_4 free, as the spec's controller and free say); then check the step responses, margins, "
        "Ms, Mt, the target and the requirements. " + METRICS_HELP + " " + EXIT_CODES_HELP
    ),
    epilog=examples(
        "cdm design specs/benchmark-drive.yaml",
        "cdm design specs/benchmark-drive.yaml -f json -o design.json --plot design.png",
        "cdm design specs/benchmark-drive.yaml --sample-time 1e-3 --method zoh",
        'cdm design specs/paper-q08.yaml -f markdown >> "$GITHUB_STEP_SUMMARY"',
        "cdm design - < drive.yaml",
    ),
)
@guarded
def design(
    spec: Annotated[Path, typer.Argument(help="YAML spec; `cdm init FILE` writes a starter.")],
    format: ReviewFormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[
        Path | None,
        picture_option(
            "Also draw the step responses of drive and load (Fig. 9), the load step, the Bode and Nyquist "
            "plots of L with the margins, |S| and |T| (Figs. 11, 12) and the coefficient diagram, ideal "
            "plant and drive as built (.png or .svg), e.g. --plot design.png."
        ),
    ] = None,
    sample_time: Annotated[
        float | None,
        sample_time_option(
            "Also discretize the controller with this sample time, s, and check the sampled loop: on the "
            "ideal plant (discrete) and, with tustin, on the drive as built with ZOH, damping, torque lag, the "
            "measurement delay (fractions of a sample exact) and --computation-delay (discrete.actual: margins, "
            "delay margin, step and load-step figures)"
        ),
    ] = None,
    method: Annotated[Method, method_option()] = Method.tustin,
    computation_delay: ComputationDelayOption = None,
    debug: DebugOption = False,
) -> None:
    from ..api import design as design_api
    from ..report.tables import design_report_tables
    from .review import design_page, spec_source

    check_picture(plot)
    text = spec_source(spec) if format is Format.html else None
    source = spec if text is None else text
    report = design_api(source, sample_time=sample_time, method=method.value, computation_delay=computation_delay)
    data = report.to_dict()
    curves = report.curves() if plot is not None or format is Format.html else None
    if text is not None:
        write_output(design_page(report, text, curves), output)
    else:
        emit(data, format, output, design_report_tables)
    if plot is not None:
        from ..plots.figures import design_figure

        assert curves is not None  # computed above for the plot
        design_figure(*curves, data, plot)
    if not report.all_met:
        raise typer.Exit(1)


@command(
    "sweep-q",
    short_help="The nominal m-IPD design over a range of q or of a plant field.",
    help=(
        "The nominal m-IPD design over a range of inertia ratios q (paper 000, Figs. 8, 11, 12, 14): "
        "tau1, tau2, gains, margins, Ms, Mt and step metrics per point; points below the bound of "
        "(34) are kept as infeasible rows, and a sweep with no feasible point exits 3. With a SPEC, "
        "--param sweeps one plant field (Jm, Jl or Ks; q for a normalized spec) with the others held, "
        "and adds physical gains and times in s; where the spec's drive has damping, friction, a torque lag "
        "or a delay, each point's design on it too (as_built_ columns, dashed in --plot). Each row is judged "
        "as cdm design judges its design: the spec's target on the ideal loop, every requirement on the ideal "
        "loop and on the drive as built (ideal_<check>_met, as_built_<check>_met), stable and not degenerate "
        "(met; the JSON's summary counts and lists the rows that miss, --plot marks them); exit 1 when a row "
        "misses, naming the rows. Times without _s are normalized (t* = w_a t). " + METRICS_HELP + " " + EXIT_CODES_HELP
    ),
    epilog=examples(
        "cdm sweep-q --from 0.25 --to 0.95 --points 200 -f csv -o sweep.csv --plot sweep.png",
        "cdm sweep-q --from 0.1 --to 0.95 --gamma 2.5,2,2.2,3",
        "cdm sweep-q specs/benchmark-drive.yaml --param Jl --from 0.001 --to 0.02 --points 50 --log",
    ),
)
@guarded
def sweep_q(
    spec: Annotated[Path | None, typer.Argument(help="Optional YAML spec whose plant is swept by --param.")] = None,
    start: Annotated[
        float | None,
        typer.Option("--from", help="First value: of q without a SPEC (default 0.25), of --param with one (SI units)."),
    ] = None,
    stop: Annotated[
        float | None,
        typer.Option("--to", help="Last value: of q without a SPEC (default 0.95), of --param with one (SI units)."),
    ] = None,
    points: Annotated[int, typer.Option("--points", "-n", min=1, max=MAX_SWEEP_POINTS, help="Number of points.")] = 200,
    gamma: Annotated[
        str | None,
        typer.Option("--gamma", help="Ratios gamma_1..gamma_4, comma-separated; default: the spec's, else 2.5,2,2,2."),
    ] = None,
    param: Annotated[
        str | None, typer.Option("--param", help="With a spec: the plant field to sweep (Jm, Jl, Ks or q).")
    ] = None,
    log: Annotated[bool, typer.Option("--log", help="Space the points geometrically instead of linearly.")] = False,
    format: FormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[
        Path | None, picture_option("Also draw tau, gains and robustness against the swept value (.png or .svg).")
    ] = None,
    debug: DebugOption = False,
) -> None:
    from ..api import sweep_q as sweep_api
    from ..api import sweep_q_blocks

    ratios = parse_ratios(gamma, count=4)
    check_picture(plot)
    if spec is None:  # --from/--to is the range of q
        if param:
            raise typer.BadParameter("--param needs a SPEC; without one, --from and --to give the range of q")
        low, high = 0.25 if start is None else start, 0.95 if stop is None else stop
        if not 0.0 < low <= high < 1.0:
            raise typer.BadParameter(f"need 0 < --from <= --to < 1 for q, got {low} and {high}")
    else:
        if param is None or start is None or stop is None:
            raise typer.BadParameter("with a SPEC, give --param, --from and --to")
        if not (0.0 < start < float("inf") and 0.0 < stop < float("inf")):
            raise typer.BadParameter(f"--from and --to must be positive and finite, got {start} and {stop}")
        low, high = start, stop
    arguments: dict[str, Any] = {"param": param, "bounds": (low, high), "points": points, "gamma": ratios, "log": log}
    progress = Progress(points, "sweeping")
    try:
        if format in (Format.json, Format.csv) and plot is None:
            # CSV and JSON are written block by block as the sweep computes them.
            verdict = _stream_sweep(sweep_q_blocks(spec, progress=progress, **arguments), format, output)
        else:
            verdict = _write_sweep(sweep_api(spec, progress=progress, **arguments), format, output, plot)
    finally:
        progress.close()
    if verdict.degenerate:
        sys.stderr.write(
            f"cdm: {verdict.degenerate} point(s) of the sweep have a degenerate design (phase margin under 1 deg, "
            "or Ms or Mt over 100): see the degenerate column\n"
        )
    if not verdict.all_met:
        from ..report.tables import sweep_miss_message

        sys.stderr.write(f"cdm: {sweep_miss_message(verdict, param or 'q')}\n")
        raise typer.Exit(1)


def _write_sweep(report, format: Format, output: Path | None, plot: Path | None):
    """The whole sweep as one text (and the picture); returns its verdict (core.drive.sweep_checks.SweepVerdict)."""
    from ..report.encode import sweep_to_csv, sweep_to_json
    from ..report.tables import sweep_table

    meta, columns = report.meta(), report.columns()
    if format is Format.json:
        text = sweep_to_json(meta, columns, report.tail())
    elif format is Format.csv:
        text = sweep_to_csv(columns)
    else:
        text = render_tables(sweep_table(meta, columns, report.tail()["summary"]), format, output)
    write_output(text, output)
    if plot is not None:
        from ..plots.figures import sweep_figure

        sweep_figure(columns, meta, report.parameter or "q", report.label, plot)
    return report.verdict


def _stream_sweep(blocks, format: Format, output: Path | None):
    """The sweep to CSV or JSON block by block (api.sweep_q_blocks): each block is formatted,
    written and dropped, so memory stays that of one block. Returns the verdict of the whole sweep."""
    import itertools

    from ..report.encode import sweep_csv_blocks, sweep_json_blocks

    first = next(blocks)
    last = first

    def columns():
        nonlocal last
        for report in itertools.chain([first], blocks):
            last = report
            yield report.columns()

    if format is Format.json:
        text = sweep_json_blocks(first.meta(), columns(), lambda: last.tail())
    else:
        text = sweep_csv_blocks(columns())
    write_output_blocks(text, output)
    return last.verdict


class Objective(str, Enum):
    phase_margin = "phase-margin"
    ms = "ms"
    fastest = "fastest"


@command(
    short_help="The most robust m-IPD design with free gamma_4 (and gamma_3).",
    help=(
        "Search the free tau of an m-IPD design with gamma_4 free (gamma_1..gamma_3 from the spec), or "
        "tau and gamma_3 with --free gamma3,gamma4, for "
        "the largest phase margin, the smallest Ms, or (--objective fastest) the shortest 2 % settling "
        "time of the load speed with a phase margin of at least --phase-margin-min and Ms at most "
        "--ms-max, with load and drive overshoot at most "
        "--overshoot-max, the load rise time at most --rise-time-max, a stable, non-degenerate loop, "
        "and the spec's target and requirements; when no tau meets the spec, the best design without "
        "it is reported and the command exits 1. Where the spec has shaft damping (cs), load friction "
        "(bl), a torque lag or a measurement delay, the objective and every constraint are those of the "
        "drive as built, and the report carries its `actual` figures and the load-step `disturbance`. "
        "A tuned design at the edge of the searched range, or with a degenerate gain (Td under 1e-6 of "
        "1/omega_a, gamma_4 over 1e4), is named in a warning. Prints the design report and the nominal "
        "design beside the tuned one. " + METRICS_HELP + " " + EXIT_CODES_HELP
    ),
    epilog=examples(
        "cdm tune specs/q08-free-gamma4.yaml",
        "cdm tune specs/q08-free-gamma4.yaml --objective ms --overshoot-max 5 -f json",
        "cdm tune specs/q08-free-gamma4.yaml --free gamma3,gamma4 --plot trade-off.png",
        "cdm tune specs/measured-drive.yaml --objective fastest --phase-margin-min 30 --ms-max 2",
        "cdm tune specs/measured-drive.yaml --sample-time 1e-4 --computation-delay 1 -f json",
    ),
)
@guarded
def tune(
    spec: Annotated[Path, typer.Argument(help="YAML spec of the plant (m-ipd; its assigned ratios are kept).")],
    objective: Annotated[
        Objective,
        typer.Option(
            "--objective",
            help=(
                "phase-margin (largest), ms (smallest) or fastest (shortest load settling 2 %), "
                "e.g. --objective fastest."
            ),
        ),
    ] = Objective.phase_margin,
    overshoot_max: Annotated[
        float | None,
        typer.Option(
            "--overshoot-max",
            help=(
                "Largest overshoot of load and drive speed, %; default 2, or with --objective fastest the spec's "
                "requirements.overshoot_max_pct where given, e.g. --overshoot-max 5."
            ),
        ),
    ] = None,
    rise_time_max: Annotated[float | None, typer.Option("--rise-time-max", help="Largest load rise time, s.")] = None,
    phase_margin_min: Annotated[
        float | None,
        typer.Option(
            "--phase-margin-min",
            help=(
                "With --objective fastest: smallest phase margin of the searched loop, deg; default the spec's "
                "requirements.phase_margin_min_deg, e.g. --phase-margin-min 30."
            ),
        ),
    ] = None,
    ms_max: Annotated[
        float | None,
        typer.Option(
            "--ms-max",
            help=(
                "With --objective fastest: largest Ms of the searched loop; default the spec's requirements.ms_max, "
                "e.g. --ms-max 2."
            ),
        ),
    ] = None,
    free_ratios: Annotated[
        str | None,
        typer.Option(
            "--free", help="gamma4 (default, or the spec's free) or gamma3,gamma4: gamma_3 is searched too (slower)."
        ),
    ] = None,
    format: ReviewFormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[
        Path | None,
        picture_option(
            "Also draw the trade-off: phase margin, Ms and rise time against tau, ideal loop and drive as built, "
            "e.g. --plot trade-off.png."
        ),
    ] = None,
    sample_time: Annotated[
        float | None,
        sample_time_option(
            "Also discretize the tuned controller with this sample time, s, and check it as cdm design "
            "--sample-time does: on the ideal plant (discrete) and, with tustin, on the drive as built "
            "(discrete.actual); its verdict counts in the exit code"
        ),
    ] = None,
    method: Annotated[Method, method_option()] = Method.tustin,
    computation_delay: ComputationDelayOption = None,
    debug: DebugOption = False,
) -> None:
    from ..api import tune as tune_api
    from ..report.tables import tune_tables
    from .review import spec_source, tune_page

    check_picture(plot)
    _check_tune_options(objective, overshoot_max, rise_time_max, phase_margin_min, ms_max, free_ratios)
    source = spec_source(spec) if format is Format.html else spec
    report = tune_api(
        source,
        objective=objective.value,
        overshoot_max_pct=overshoot_max,
        rise_time_max_s=rise_time_max,
        free=free_ratios,
        phase_margin_min_deg=phase_margin_min,
        ms_max=ms_max,
        sample_time=sample_time,
        method=method.value,
        computation_delay=computation_delay,
    )
    result = report.tuned
    data = report.to_dict()
    if format is Format.html:
        write_output(tune_page(report, source, objective.value), output)
    else:
        emit(data, format, output, tune_tables)
    if plot is not None:
        from ..plots.figures import trade_off_figure

        trade_off_figure(
            result.trade_off, result.design.tau.value, objective.value, plot, result.design.plant.normalized
        )
    if not report.all_met:
        if result.relaxed:
            sys.stderr.write(
                "cdm: no tau meets the spec's target and requirements together with the search's "
                "constraints; the design shown is the best without them and misses the spec\n"
            )
        raise typer.Exit(1)


def _check_tune_options(
    objective: Objective,
    overshoot_max: float | None,
    rise_time_max: float | None,
    phase_margin_min: float | None,
    ms_max: float | None,
    free_ratios: str | None,
) -> None:
    """The options of `cdm tune` that need no spec, checked (exit 2)."""
    if free_ratios is not None and sorted(r.strip() for r in free_ratios.split(",")) not in (
        ["gamma4"],
        ["gamma3", "gamma4"],
    ):
        raise typer.BadParameter(f"--free {free_ratios}: give gamma4 or gamma3,gamma4")
    if (overshoot_max is not None and not 0 <= overshoot_max < float("inf")) or (
        rise_time_max is not None and not 0 < rise_time_max < float("inf")
    ):
        raise typer.BadParameter("--overshoot-max must be >= 0 and --rise-time-max positive")
    for name, value in (("--phase-margin-min", phase_margin_min), ("--ms-max", ms_max)):
        if value is not None and not 0 < value < float("inf"):
            raise typer.BadParameter(f"{name} must be positive and finite")
        if value is not None and objective is not Objective.fastest:
            raise typer.BadParameter(
                f"{name} limits --objective fastest; for the other objectives put the limit in the spec's requirements"
            )


def parse_change(name: str, text: str) -> float:
    """`-20%` -> -0.2: one relative change, in percent.

    Bare numbers are refused: `0.8` could mean a factor or a fraction, and reading it either
    way silently gives another range than meant."""
    form = "give relative changes in percent, e.g. --from -20% --to +20%"
    part = text.strip()
    if not part.endswith("%"):
        raise typer.BadParameter(f"{name} {text!r}: bare numbers are ambiguous (factors? fractions?); {form}")
    try:
        value = parse_number(part[:-1]) / 100
    except ValueError:
        raise typer.BadParameter(f"{name} {text!r}: expected a relative change; {form}") from None
    if not -1.0 < value < float("inf"):
        raise typer.BadParameter(f"{name} {text!r}: a change must lie above -100%")
    return value


def change_range(start: str | None, stop: str | None) -> tuple[float, float]:
    """--from -20% --to +20% (the default): relative changes as fractions."""
    low = parse_change("--from", "-20%" if start is None else start)
    high = parse_change("--to", "+20%" if stop is None else stop)
    if low > high:
        raise typer.BadParameter(
            f"the changes must satisfy -100% < --from <= --to, got {100 * low:+.4g}% and {100 * high:+.4g}%"
        )
    return low, high


def parse_param(text: str) -> tuple[str, object]:
    """`Jl=-20%:+20%` -> ("Jl", (-0.2, 0.2)); `Jl=normal:5%` -> ("Jl", ("normal", 0.05)); a bare
    `0` is a change of 0 % (the one bare number that reads the same as a factor or a fraction... of nothing)."""
    name, _, value = text.partition("=")
    name = name.strip()
    form = "give NAME=LOW:HIGH (e.g. Jl=-20%:+20%) or NAME=normal:SIGMA (e.g. Jl=normal:5%)"
    if not name or not value:
        raise typer.BadParameter(f"--param {text!r}: {form}")
    parts = [p.strip() for p in value.split(":")]
    if parts[0] == "normal":
        if len(parts) != 2:
            raise typer.BadParameter(f"--param {text!r}: {form}")
        sigma = parse_change("--param", parts[1])
        if not sigma > 0:
            raise typer.BadParameter(f"--param {text!r}: the standard deviation must be positive")
        return name, ("normal", sigma)
    if len(parts) != 2:
        raise typer.BadParameter(f"--param {text!r}: {form}")
    low, high = (0.0 if p in ("0", "+0", "-0") else parse_change("--param", p) for p in parts)
    if low > high:
        raise typer.BadParameter(f"--param {text!r}: the changes must satisfy -100% < LOW <= HIGH")
    return name, (low, high)


@command(
    short_help="Fixed controller, varied drive: grids and Monte-Carlo, ideal and as built (Fig. 13).",
    help=(
        "Hold the physical controller designed for the nominal plant and vary the drive, as in Fig. 13. "
        "--param NAME=LOW:HIGH (repeatable) moves any field of the drive by relative changes: Jm, Jl, Ks "
        "(physical spec), q (normalized), Jm or J, omega_a, omega_r or f_a_hz, f_r_hz (measured; also its "
        "derived Jl and Ks), and cs, bl, torque_lag_s, delay_s of every spec. Several parameters make a "
        "grid of --points values each; --samples N draws N random drives instead (uniform on LOW:HIGH, or "
        "NAME=normal:SIGMA), reproducible from --seed. Every row gives the ideal plant's figures (ideal_) "
        "and the drive as built's (as_built_: damping, friction, torque lag, the delay exact in the "
        "margins): stability, phase and gain margin, Ms, Mt, load and drive step metrics and the "
        "load-torque step with its peak motor torque; with --sample-time the sampled controller's on each "
        "drive as built too (sampled_). Each loop is checked against the spec's requirements, its target "
        "(the rise time of target.output's speed, as cdm design checks it) and its torque limit (the linear "
        "load step's peak motor torque below actuator.torque_max, so that its figures hold under the "
        "limit); then a summary: the worst case of each figure and the row that gives it, and "
        "the share of drives that meet the spec. Exits 1 when any ideal, as-built or sampled loop is unstable, "
        "degenerate or fails a requirement, the target or the torque limit. The older --param NAME --from -20% --to +20% still works. "
        "With a loop spec (cdm solve/loop), --param names one of its parameters: the controller is held, "
        "and each row gives stability, margins, the step metrics of every output and the peak control "
        "effort; --stability-range adds the exact stable interval of the parameter. "
        + METRICS_HELP
        + " "
        + EXIT_CODES_HELP
    ),
    epilog=examples(
        "cdm vary specs/paper-q08.yaml --param q=-10%:+10% --points 5 --plot vary.png",
        "cdm vary specs/measured-drive.yaml --param Jl=-20%:+20% --param delay_s=0:+100% -f json",
        "cdm vary specs/measured-drive.yaml --param Jl=normal:10% --param torque_lag_s=-50%:+50% "
        "--samples 10000 --seed 7 -f csv -o mc.csv --plot mc.png",
        "cdm vary specs/measured-drive.yaml --param Jl=-20%:+20% --sample-time 1e-4 --computation-delay 1",
        "cdm vary specs/acc-benchmark.yaml --param k --from -50% --to +100% --stability-range",
    ),
)
@guarded
def vary(
    spec: Annotated[Path, typer.Argument(help="YAML spec; its design is the fixed controller.")],
    param: Annotated[
        list[str],
        typer.Option(
            "--param",
            metavar="NAME=LOW:HIGH",
            help="A field and its changes, e.g. --param Jl=-20%:+20% --param delay_s=0:+100%, or "
            "--param Ks=normal:5% with --samples; repeat for several. Alone (--param Jl), --from/--to give the range.",
        ),
    ],
    start: Annotated[
        str | None,
        typer.Option(
            "--from", help="With a bare --param NAME: the first relative change, e.g. --from -20% (default -20%)."
        ),
    ] = None,
    stop: Annotated[
        str | None,
        typer.Option("--to", help="With a bare --param NAME: the last relative change, e.g. --to +20% (default +20%)."),
    ] = None,
    points: Annotated[
        int,
        typer.Option("--points", "-n", min=1, max=MAX_VARY_POINTS, help="Grid values per parameter, e.g. --points 5."),
    ] = 5,
    samples: Annotated[
        int | None,
        typer.Option(
            "--samples", min=1, max=1_000_000, help="Monte-Carlo: this many random drives, e.g. --samples 10000."
        ),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Monte-Carlo seed, e.g. --seed 7 (default 0).")] = 0,
    format: ReviewFormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[
        Path | None,
        picture_option(
            "Also draw the phase margin against Ms, one dot per drive, ideal and as built, with the spec's "
            "limits and the worst drives ringed, and the phase margins against the first parameter's change, "
            "e.g. --plot vary.png."
        ),
    ] = None,
    sample_time: Annotated[
        float | None,
        sample_time_option(
            "Also run the sampled controller (tustin, as cdm export writes it) on each drive as built, as "
            "cdm design --sample-time checks discrete.actual: ZOH, damping, torque lag, the measurement delay "
            "(fractions of a sample exact) and --computation-delay; its figures are the sampled_ columns and "
            "count in the verdict"
        ),
    ] = None,
    method: Annotated[
        Method, method_option("Discretization of the sampled rows: tustin only, e.g. --method tustin.")
    ] = Method.tustin,
    computation_delay: ComputationDelayOption = None,
    stability: Annotated[
        bool,
        typer.Option(
            "--stability-range",
            help="Loop specs: also the exact interval of the parameter with a stable loop, "
            "for a parameter that enters the closed-loop polynomial affinely (refused otherwise).",
        ),
    ] = False,
    debug: DebugOption = False,
) -> None:
    from ..api import read_once, spec_kind_of

    legacy = len(param) == 1 and "=" not in param[0]
    if legacy:
        low, high = change_range(start, stop)
    elif start is not None or stop is not None:
        raise typer.BadParameter(
            "--from/--to go with one bare --param NAME; with --param NAME=LOW:HIGH give the range there"
        )
    source = read_once(spec)
    sampling = {"sample_time": sample_time, "method": method.value, "computation_delay": computation_delay}
    if spec_kind_of(source) == "loop":
        if sample_time is not None or computation_delay is not None:
            raise typer.BadParameter("--sample-time and --computation-delay apply to a design spec's drive")
        if not legacy or samples is not None:
            raise typer.BadParameter("a loop spec varies one parameter: --param NAME --from LOW --to HIGH")
        if format is Format.html:
            raise typer.BadParameter(
                "html: the review page of vary is written for a design spec; for a loop spec give table, json, "
                "csv or markdown"
            )
        from .vary_general import vary_loop_spec

        return vary_loop_spec(source, param[0], (low, high), points, stability, format, output, plot)
    if stability:
        raise typer.BadParameter("--stability-range applies to loop specs (plant num/den, controller Ac/Bc)")
    params = dict([(param[0], (low, high))] if legacy else [parse_param(p) for p in param])
    if len(params) != len(param):
        raise typer.BadParameter("give each --param once")
    _vary_drive(source, params, points, samples, seed, format, output, plot, sampling)


def _vary_drive(
    source,
    params: dict,
    points: int,
    samples: int | None,
    seed: int,
    format: Format,
    output: Path | None,
    plot: Path | None,
    sampling: dict,
) -> None:
    """`cdm vary` on a design spec: rows streamed to CSV and JSON, the summary after them."""
    from ..api.drive import VaryRun, vary_plan
    from ..report.drive import vary_csv_blocks, vary_json_blocks, vary_tables
    from .review import spec_source

    check_picture(plot)
    html = format is Format.html
    text = spec_source(source) if html else None
    setup = vary_plan(text or source, params=params, points=points, samples=samples, seed=seed, **sampling)
    total = setup.plan.rows
    progress = Progress(total, "varying", minimum=VARY_PROGRESS_FROM)
    run = VaryRun(setup, progress, keep_points=plot is not None or html)
    try:
        if text is not None:
            from ..api.vary_review import vary_review
            from .review import vary_page

            write_output(vary_page(vary_review(run), text), output)
        elif format is Format.json:
            write_output_blocks(
                vary_json_blocks(
                    run.meta(), run.row_blocks(), lambda: {"summary": run.summary_dict(), "all_met": run.all_met}
                ),
                output,
            )
        elif format is Format.csv:
            write_output_blocks(vary_csv_blocks(run.row_blocks()), output)
        else:
            shown: list = []
            for block in run.row_blocks():
                shown.extend(block[: max(0, 30 - len(shown))])
            write_output(
                render_tables(vary_tables(run.meta(), shown, run.summary_dict(), total), format, output), output
            )
    finally:
        progress.close()
    if plot is not None:
        from ..plots.drive import vary_drive_figure

        vary_drive_figure(run.points, run.meta(), plot, run.summary_dict())
    summary = run.summary
    if format is Format.csv:
        from ..report.encode import share_percent

        sys.stderr.write(
            f"cdm: {summary.met} of {summary.rows} drives meet the spec "
            f"({share_percent(summary.met, summary.rows)}); the summary is in --format json or table\n"
        )
    if not run.all_met:
        failing = summary.rows - summary.met
        sys.stderr.write(
            f"cdm: {failing} of {summary.rows} varied drives fail (unstable: {summary.unstable_ideal} "
            f"ideal, {summary.unstable_as_built} as built"
            + ("" if summary.unstable_sampled is None else f", {summary.unstable_sampled} sampled")
            + "): "
            + " | ".join(run.first_failures)
            + (" | ..." if failing > len(run.first_failures) else "")
            + "\n"
        )
        raise typer.Exit(1)


class SchemaKind(str, Enum):
    design = "design"
    loop = "loop"


@command(
    short_help="Print the JSON Schema of the design or loop spec.",
    help=(
        "Print the JSON Schema (draft-07) of a spec, for editors that complete and check YAML: --kind design "
        "(cdm design, sweep-q, tune, vary) or loop (cdm solve, cdm loop)."
    ),
    epilog=examples("cdm schema -o cdm-spec.schema.json", "cdm schema --kind loop -o cdm-loop.schema.json"),
)
@guarded
def schema(
    kind: Annotated[SchemaKind, typer.Option("--kind", help="design or loop.")] = SchemaKind.design,
    output: OutputOption = None,
    debug: DebugOption = False,
) -> None:
    from ..api import spec_schema
    from ..report.encode import to_json

    write_output(to_json(spec_schema(kind.value)), output)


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

controller: m-ipd      # or i-pd (gamma_1..gamma_3) or ip (gamma_1, gamma_2)
gamma: [2.5, 2, 2, 2]  # characteristic ratios gamma_1..gamma_4 (the nominal set, eq. 7)

target:
  rise_time: 0.05      # wanted 10-90 % rise time, s
  output: load         # load (default) or drive speed

requirements:          # each failed limit makes `cdm design` exit 1
  overshoot_max_pct: 5
  phase_margin_min_deg: 15
"""


@command(
    help="Write a commented starter spec that `cdm design` accepts.",
    epilog=examples("cdm init drive.yaml && cdm design drive.yaml", "cdm init drive.yaml --force"),
)
@guarded
def init(
    file: Annotated[Path, typer.Argument(help="Where to write the spec; - for standard output.")],
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
    debug: DebugOption = False,
) -> None:
    if str(file) == "-":  # as everywhere else: standard output, not a file named "-"
        write_output(STARTER_SPEC, None)
        return
    if file.exists() and not force:
        raise CdmError(f"{file}: exists already; use --force to overwrite it")
    write_output(STARTER_SPEC, file)
    sys.stderr.write(f"wrote {file}; run `cdm design {file}`\n")


COMMANDS = (design, sweep_q, tune, vary, schema, init)  # listed in this order by `cdm --help`
