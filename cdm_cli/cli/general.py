"""`cdm solve` and `cdm loop`: CDM design and analysis for any SISO plant (paper 001, Fig. 1)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from .common import (
    EXIT_CODES_HELP,
    METRICS_HELP,
    DebugOption,
    Format,
    FormatOption,
    OutputOption,
    check_picture,
    command,
    emit,
    examples,
    guarded,
    picture_option,
)

SpecArgument = Annotated[
    Path, typer.Argument(help="YAML spec with plant (num/den or zeros/poles/gain) and controller (Ac, Bc).")
]


@command(
    short_help="Solve the CDM design of any SISO plant exactly.",
    help=(
        "Solve Ac Ap + Bc Bp = P for the named controller coefficients so that P has the assigned "
        "gamma (entries may be `free`) and, when given, tau; or P = lambda * target_polynomial, lambda "
        "unknown unless a0 fixes P(0). Without tau every candidate tau of the "
        "consistency conditions (as eq. 32 for the two-mass plant) is listed; a closed loop with every "
        "coefficient negative is the same loop as its negative (sign -1). Independent of the time and gain "
        "units. With several measured outputs (plant.outputs, and Bc as a mapping by output) P = Ac Ap + "
        "sum Bck Bpk and Ba = P(0)/Bp1(0) for the first output; plant coefficients may be expressions in "
        "the spec's parameters. Reports the structure (determined, under- or over-determined), every exact solution with "
        "its stability and the prefilter Ba = P(0)/Bp(0); exits 1 when every solution is unstable. Never least-squares: no exact solution exits 3 "
        "saying which coefficients the structure fixes and the tau or ratio they force. " + EXIT_CODES_HELP
    ),
    epilog=examples(
        "cdm solve specs/pid-paper001.yaml",
        "cdm solve specs/sixth-order-solve.yaml -f json",
        "cdm solve specs/target-polynomial-solve.yaml -f csv",
    ),
)
@guarded
def solve(
    spec: SpecArgument, format: FormatOption = Format.table, output: OutputOption = None, debug: DebugOption = False
) -> None:
    from ..api import solve as solve_api
    from ..report.tables import solve_tables

    report = solve_api(spec)
    data = report.to_dict()
    emit(
        data,
        format,
        output,
        solve_tables,
        rows=[
            {
                "tau": s["tau"],
                **s["controller"],
                "stable": s["stable"],
                "prefilter_Ba": s["prefilter_Ba"],
                "sign": s["sign"],
            }
            for s in data["solutions"]
        ],
    )
    if report.all_unstable:
        # Computed, but no solution is a usable loop: exit 1 after the report, as loop does.
        sys.stderr.write(
            f"cdm: every solution is unstable ({len(data['solutions'])} found): none is a "
            "usable loop (cdm analyze on a solution's coefficients gives the Lipatov-Sokolov verdicts)\n"
        )
        raise typer.Exit(1)


@command(
    short_help="Analyze a plant with a given controller.",
    help=(
        "Analyze a plant with a given controller (all coefficients numbers): P = Ac Ap + Bc Bp with its "
        "gamma, tau, gamma*, Lipatov-Sokolov verdicts and exact stability; phase and gain margin, Ms and Mt "
        "of L = Bc Bp/(Ac Ap); the step metrics of the reference response Ba Bp/P with Ba = P(0)/Bp(0); "
        "the control effort u = Ba Ap/P for a unit reference step (peak_u) and the responses Ac Bp/P and "
        "-Bc Bp/P to a unit step disturbance at the plant input. With several outputs (plant.outputs, Bc by "
        "output) the loop is broken at the plant input, L = sum Bck Bpk/(Ac Ap), and every output gets its "
        "reference and disturbance responses. Plant coefficients may be expressions in the spec's "
        "parameters. With delay_s in the spec, L = Bc Bp e^{-sT}/(Ac Ap): margins exact on the delay and the "
        "delay margin; with sample_time_s, the plant held by a zero-order hold and the controller by Tustin's "
        "rule: margins up to the Nyquist frequency; either way no ratios or step responses (not_computed). "
        "Exits 1 when the closed loop is unstable or degenerate (phase margin under 1 deg, "
        "Ms or Mt over 100). " + METRICS_HELP + " " + EXIT_CODES_HELP
    ),
    epilog=examples(
        "cdm loop specs/pid-paper001-loop.yaml",
        "cdm loop specs/pid-paper001-loop.yaml -f json --plot loop.png",
        "cdm loop specs/cart-pole-loop.yaml",
    ),
)
@guarded
def loop(
    spec: SpecArgument,
    format: FormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[
        Path | None,
        picture_option(
            "Also draw the coefficient diagram with the Ac Ap and Bc Bp contributions, the Bode plots of L, S "
            "and T, and the step response (.png or .svg)."
        ),
    ] = None,
    debug: DebugOption = False,
) -> None:
    from ..api import loop as loop_api
    from ..errors import ArgumentError
    from ..report.general import effort_tables, margins_only_loop_tables, multi_loop_tables
    from ..report.tables import loop_tables

    check_picture(plot)
    report = loop_api(spec)
    if plot is not None and report.margins_only:
        raise ArgumentError(
            "{plot}: a loop with delay_s or sample_time_s has no coefficient diagram or step response to draw",
            "plot",
        )
    data = report.to_dict()
    several = report.several_outputs
    if report.margins_only:
        emit(data, format, output, margins_only_loop_tables)
        if report.problem:
            sys.stderr.write(f"cdm: the loop is {report.problem} ({data['stability_test']})\n")
            raise typer.Exit(1)
        return
    emit(data, format, output, multi_loop_tables if several else (lambda d: loop_tables(d) + effort_tables(d)))
    if plot is not None:
        from ..plots.figures import loop_figure

        loop_figure(data, report.reference_step(), plot)
    if several:
        if report.problem:
            sys.stderr.write(f"cdm: the loop is {report.problem}\n")
            raise typer.Exit(1)
        return
    if not data["stable"]:
        # Stability is the exact Routh test; the roots are quoted only where they are certain.
        listed = [r for r in data["roots"] if r["re"] is not None]
        unstable = [r for r in listed if r["re"] >= 0]
        detail = (
            f": {len(unstable)} of the {len(listed)} roots of P listed have Re >= 0 (largest real part "
            f"{max(r['re'] for r in unstable):.6g})"
            if unstable
            else ""
        )
        sys.stderr.write(f"cdm: the closed loop is unstable (exact Routh test of P){detail}\n")
        raise typer.Exit(1)
    if report.degenerate:
        sys.stderr.write(f"cdm: {report.problem}\n")
        raise typer.Exit(1)


COMMANDS = (solve, loop)  # listed in this order by `cdm --help`
