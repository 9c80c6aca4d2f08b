"""The CDM polynomial toolkit on the command line: analyze, target, diagram, gamma1-search,
responses, sensitivity. Coefficients are given highest power first; ratio lists gamma_1 first."""

from __future__ import annotations

import sys
from contextlib import contextmanager
from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from ..errors import ArgumentError
from .common import (
    EXIT_CODES_HELP,
    MAX_ORDER,
    METRICS_HELP,
    CoefficientCommand,
    DebugOption,
    Format,
    FormatOption,
    OutputOption,
    command,
    emit,
    examples,
    guarded,
    option,
    order_range,
    parse_ratios,
    picture_option,
)

COEFFICIENT_SETTINGS = {"ignore_unknown_options": True}  # so that -2 reads as a coefficient
CoefficientsArgument = Annotated[
    list[str],
    typer.Argument(
        help=f"Polynomial coefficients, highest power first, e.g. 0.25 1 2 2 1 0.2; 3 to {MAX_ORDER + 1} (degree 2 to {MAX_ORDER})."
    ),
]


class Preset(str, Enum):
    nominal = "nominal"
    kessler = "kessler"
    theorem5 = "theorem5"


PresetOption = Annotated[
    Preset,
    typer.Option(
        "--preset", help="nominal [2.5, 2, 2, ...] (eq. 7); kessler: all 2; theorem5: Theorem 5 (ii) with --gamma1."
    ),
]
Gamma1Option = Annotated[float | None, typer.Option("--gamma1", help="gamma_1 for --preset theorem5 (> 2).")]


@contextmanager
def usage(**spelled: str):
    """A bad argument of the API is a usage error here, each argument named by its option
    (gamma1 -> --gamma1), or as `spelled` says (rise_time_s="--rise-time")."""
    try:
        yield
    except ArgumentError as exc:
        raise typer.BadParameter(exc.naming(lambda name: spelled.get(name) or option(name))) from None


@command(
    short_help="Ratios, tau, stability tests and response of a polynomial.",
    cls=CoefficientCommand,
    context_settings=COEFFICIENT_SETTINGS,
    help=(
        "Analyze a characteristic polynomial: gamma_i (eq. 4), tau (5), the stability limits gamma_i* "
        "and pulsatances beta_i of paper 001, the Lipatov-Sokolov Theorems 1, 2 (sufficient for "
        "stability), 3 (instability) and 8 (real roots) with the index that decides each, exact "
        "Hurwitz stability, the roots and their damping, and for G = a0/P the step metrics and "
        "whether |G(jw)| is monotone (Theorem 5, Corollary 6, Appendix A). " + METRICS_HELP
    ),
    epilog=examples("cdm analyze 0.25 1 2 2 1 0.2", "cdm analyze 1 -2 3 1 -f json   # negative coefficients too"),
)
@guarded
def analyze(
    coefficients: CoefficientsArgument,
    format: FormatOption = Format.table,
    output: OutputOption = None,
    debug: DebugOption = False,
) -> None:
    from ..api import analyze as analyze_api
    from ..report.tables import analysis_tables

    with usage():
        report = analyze_api(coefficients)
    emit(report.to_dict(), format, output, analysis_tables)


@command(
    short_help="Compose a target polynomial from a time spec.",
    help=(
        "Compose a target polynomial (Steps 1-4 of paper 001): ratios from --order and --preset, or "
        "--gamma; tau from --tau, --rise-time or --settling-time by the exact time scaling of "
        "Theorem 4 (the tau = 1 polynomial of the actual order is simulated, never eq. 8's 1.0962). "
        + METRICS_HELP
        + " "
        + EXIT_CODES_HELP
    ),
    epilog=examples(
        "cdm target --order 8 --preset theorem5 --gamma1 2.2 --tau 2.83",
        "cdm target --gamma 2.5,2,2,2 --rise-time 0.05 -f json --plot target.png",
    ),
)
@guarded
def target(
    order: Annotated[
        int | None,
        typer.Option("--order", min=2, max=MAX_ORDER, help=f"Degree n of the polynomial, 2 to {MAX_ORDER}."),
    ] = None,
    preset: Annotated[
        Preset | None,
        typer.Option(
            "--preset",
            help="With --order: nominal [2.5, 2, 2, ...] (eq. 7; the default); kessler: all 2; "
            "theorem5: Theorem 5 (ii) with --gamma1.",
        ),
    ] = None,
    gamma1: Gamma1Option = None,
    gamma: Annotated[
        str | None,
        typer.Option(
            "--gamma",
            help="Ratios gamma_1..gamma_n-1, comma-separated; at most 29 (order 30); instead of --order and --preset.",
        ),
    ] = None,
    tau: Annotated[float | None, typer.Option("--tau", help="The time constant tau = a1/a0, s.")] = None,
    rise_time: Annotated[float | None, typer.Option("--rise-time", help="Wanted 10-90 % rise time, s.")] = None,
    settling_time: Annotated[float | None, typer.Option("--settling-time", help="Wanted 2 % settling time, s.")] = None,
    a0: Annotated[float, typer.Option("--a0", help="The constant coefficient a0 (> 0).")] = 1.0,
    format: FormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[Path | None, picture_option("Also draw the step response (.png or .svg).")] = None,
    debug: DebugOption = False,
) -> None:
    from ..api import target as target_api
    from ..report.tables import target_tables

    with usage(rise_time_s="--rise-time", settling_time_s="--settling-time"):
        report = target_api(
            order=order,
            preset=None if preset is None else preset.value,
            gamma1=gamma1,
            gamma=parse_ratios(gamma),
            tau=tau,
            rise_time_s=rise_time,
            settling_time_s=settling_time,
            a0=a0,
        )
    emit(report.to_dict(), format, output, target_tables)
    if plot is not None:
        from ..plots.figures import responses_figure

        result = report.target
        responses_figure(
            [(f"tau = {result.tau:.4g} s", *report.step())],
            f"target polynomial, gamma = {list(result.gamma)}",
            plot,
            time_label="time [s]",
        )


@command(
    short_help="Draw the coefficient diagram of a polynomial or a design.",
    cls=CoefficientCommand,
    context_settings=COEFFICIENT_SETTINGS,
    help=(
        "The coefficient diagram (Fig. 2 of paper 001): a_i, gamma_i, gamma_i* and tau as data, and with "
        "--plot the picture: a_i on a log scale against i, the highest power on the left; gamma_i, "
        "gamma_i* and the tau line on the right-hand scale. With --spec, the m-IPD loop of a design "
        "spec, with its Ac*Ap and Bc*Bp contributions."
    ),
    epilog=examples(
        "cdm diagram 0.25 1 2 2 1 0.2 --plot cd.png",
        "cdm diagram --spec specs/paper-q04.yaml --plot loop-cd.svg -f json",
    ),
)
@guarded
def diagram(
    coefficients: Annotated[
        list[str] | None, typer.Argument(help="Coefficients, highest power first; at most 31 (degree 30).")
    ] = None,
    spec: Annotated[Path | None, typer.Option("--spec", help="A design spec: draw its designed loop.")] = None,
    format: FormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[Path | None, picture_option("Draw the coefficient diagram here (.png or .svg).")] = None,
    debug: DebugOption = False,
) -> None:
    from ..api import diagram as diagram_api
    from ..report.tables import diagram_tables

    if output is not None and output.suffix.lower() in (".png", ".svg"):
        raise typer.BadParameter(
            f"-o is the data output (table, JSON, CSV or Markdown); draw the picture with --plot {output}"
        )
    with usage(coefficients="coefficients"):  # the argument, not an option
        report = diagram_api(coefficients or None, spec=spec)
    emit(report.to_dict(), format, output, diagram_tables)
    if plot is not None:
        from ..plots.figures import diagram_figure

        markers = {"Ac Ap": "s", "Bc Bp": "^"}
        overlays = [(name, values, markers[name]) for name, values in report.parts()] or None
        diagram_figure(report.coefficients, report.gamma, report.gamma_star, report.tau, plot, overlays, report.title)
    if not report.all_met:
        sys.stderr.write("cdm: the spec's design misses its target or a requirement (see target, requirements)\n")
        raise typer.Exit(1)


@command(
    "gamma1-search",
    short_help="Smallest non-overshooting gamma_1 per order (Fig. 2).",
    help=(
        "For each order, the smallest gamma_1 (the other ratios 2, or --others) whose step response "
        "does not overshoot (Fig. 2 of paper 000). Criterion: the exact step response of G = a0/P "
        "never exceeds its final value by more than 1e-6 (relative); bisection to 1e-6 in gamma_1."
    ),
    epilog=examples("cdm gamma1-search --from 4 --to 10 --plot fig2.png", "cdm gamma1-search --orders 4,6,8 -f csv"),
)
@guarded
def gamma1_search(
    start: Annotated[
        int | None,
        typer.Option(
            "--from", help="Lowest order (default 4); orders 3 to 30, each about a second (order 30: several)."
        ),
    ] = None,
    stop: Annotated[int | None, typer.Option("--to", help="Highest order (default 10).")] = None,
    orders: Annotated[
        str | None, typer.Option("--orders", help="Instead of --from/--to, a list such as 4,6,8 (or a range 4-10).")
    ] = None,
    others: Annotated[float, typer.Option("--others", help="The value of gamma_2..gamma_n-1.")] = 2.0,
    format: FormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[Path | None, picture_option("Also draw Fig. 2: gamma_1 per order and the step responses.")] = None,
    debug: DebugOption = False,
) -> None:
    from ..api import gamma1_search as gamma1_search_api
    from ..report.tables import rows_table

    chosen = order_range(orders, start, stop, 4, 10)
    with usage():
        report = gamma1_search_api(chosen, others=others)
    rows = report.to_dict()
    emit(rows, format, output, lambda data: rows_table("smallest non-overshooting gamma_1 (tau = 1)", data), rows)
    if plot is not None:
        from ..plots.figures import gamma1_figure

        curves = [(f"n = {r.order}, gamma1 = {r.gamma1:.4f}", t, y) for r, t, y in report.steps()]
        gamma1_figure(rows, curves, plot)


@command(
    short_help="Step metrics of several orders under one assignment (Fig. 3).",
    help=(
        "Step metrics of the all-pole G = a0/P for several orders under one assignment, tau = 1 "
        "(Fig. 3 of paper 000 for the nominal [2.5, 2, 2, ...]). " + METRICS_HELP
    ),
    epilog=examples(
        "cdm responses --from 2 --to 10 --plot fig3.png", "cdm responses --orders 4,8 --preset kessler -f json"
    ),
)
@guarded
def responses(
    start: Annotated[
        int | None, typer.Option("--from", help=f"Lowest order (default 2); orders 2 to {MAX_ORDER}.")
    ] = None,
    stop: Annotated[int | None, typer.Option("--to", help="Highest order (default 10).")] = None,
    orders: Annotated[
        str | None, typer.Option("--orders", help="Instead of --from/--to, a list such as 4,6,8 (or a range 2-10).")
    ] = None,
    preset: PresetOption = Preset.nominal,
    gamma1: Gamma1Option = None,
    format: FormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[Path | None, picture_option("Also draw the step responses overlaid (.png or .svg).")] = None,
    debug: DebugOption = False,
) -> None:
    from ..api import responses as responses_api
    from ..report.tables import rows_table

    chosen = order_range(orders, start, stop, 2, 10)
    with usage():
        report = responses_api(chosen, preset=preset.value, gamma1=gamma1)
    rows = report.to_dict()
    emit(rows, format, output, lambda data: rows_table(f"step responses, preset {preset.value}, tau = 1", data), rows)
    if plot is not None:
        from ..plots.figures import responses_figure

        curves = [(f"n = {n}", t, y) for n, t, y in report.steps()]
        responses_figure(curves, f"all-pole step responses, {preset.value} assignment (Fig. 3)", plot)


@command(
    short_help="Sensitivity of G to each ratio, eq. (6) (Fig. 1).",
    help=(
        "The sensitivity functions S_gamma_i(s) = (dG/G)/(dgamma_i/gamma_i) of G = a0/P, eq. (6) of "
        "paper 000, in closed form: S_gamma_i = sum_(k>i) (k-i) a_k s^k / P(s). Reports the peak of "
        "each |S_gamma_i(jw)| and a frequency table; the default is Fig. 1 (5th order, all gamma 2)."
    ),
    epilog=examples(
        "cdm sensitivity --gamma 2,2,2,2 --plot fig1.png",
        "cdm sensitivity --gamma 2.5,2,2 --from 0.1 --to 10 --points 21 -f csv",
    ),
)
@guarded
def sensitivity(
    gamma: Annotated[
        str, typer.Option("--gamma", help="Ratios gamma_1..gamma_n-1, comma-separated; at most 29 (order 30).")
    ] = "2,2,2,2",
    tau: Annotated[float, typer.Option("--tau", help="The time constant tau (frequencies scale as 1/tau).")] = 1.0,
    points: Annotated[int, typer.Option("--points", min=2, max=100_000, help="Frequencies in the table.")] = 61,
    start: Annotated[float | None, typer.Option("--from", help="Lowest frequency, rad/s (default 0.01).")] = None,
    stop: Annotated[float | None, typer.Option("--to", help="Highest frequency, rad/s (default 100).")] = None,
    format: FormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[Path | None, picture_option("Also draw |S_gamma_i(jw)| against w (Fig. 1).")] = None,
    debug: DebugOption = False,
) -> None:
    from ..api import sensitivity as sensitivity_api
    from ..report.tables import sensitivity_tables

    ratios = parse_ratios(gamma)
    assert ratios is not None  # gamma is given: its default, or the option
    omega_min, omega_max = 0.01 if start is None else start, 100.0 if stop is None else stop
    with usage(omega_min="--from", omega_max="--to"):
        report = sensitivity_api(ratios, tau=tau, points=points, omega_min=omega_min, omega_max=omega_max)
    data = report.to_dict()
    emit(data, format, output, sensitivity_tables, rows=data["table"])
    if plot is not None:
        from ..plots.figures import sensitivity_figure

        sensitivity_figure(*report.magnitudes(800), ratios, plot)


COMMANDS = (analyze, target, diagram, gamma1_search, responses, sensitivity)  # listed in this order by `cdm --help`
