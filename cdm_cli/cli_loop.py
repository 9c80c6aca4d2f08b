"""`cdm solve` and `cdm loop`: CDM design and analysis for any SISO plant (paper 001, Fig. 1)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from .cli_common import (
    EXIT_CODES_HELP,
    METRICS_HELP,
    DebugOption,
    Format,
    FormatOption,
    OutputOption,
    app,
    check_picture,
    emit,
    examples,
    guarded,
    picture_option,
)
from .errors import SpecError

SpecArgument = Annotated[Path, typer.Argument(help="YAML spec with plant (num/den or zeros/poles/gain) and controller (Ac, Bc).")]


@app.command(
    short_help="Solve the CDM design of any SISO plant exactly.",
    help=(
        "Solve Ac Ap + Bc Bp = P for the named controller coefficients so that P has the assigned "
        "gamma (entries may be `free`) and, when given, tau; or P = lambda * target_polynomial, lambda "
        "unknown unless a0 fixes P(0). Without tau every candidate tau of the "
        "consistency conditions (as eq. 32 for the two-mass plant) is listed; a closed loop with every "
        "coefficient negative is the same loop as its negative (sign -1). Independent of the time and gain "
        "units. Reports the structure (determined, under- or over-determined), every exact solution with "
        "its stability and the prefilter Ba = P(0)/Bp(0). Never least-squares: no exact solution exits 3 "
        "saying which coefficients the structure fixes and the tau or ratio they force. " + EXIT_CODES_HELP
    ),
    epilog=examples("cdm solve specs/pid-paper001.yaml", "cdm solve specs/sixth-order-solve.yaml -f json",
                    "cdm solve specs/target-polynomial-solve.yaml -f csv"),
)
@guarded
def solve(spec: SpecArgument, format: FormatOption = Format.table, output: OutputOption = None,
          debug: DebugOption = False) -> None:
    from .core.diophantine import solve as solve_diophantine
    from .report import solve_tables, solve_to_dict
    from .spec import load_loop_spec

    loaded = load_loop_spec(spec)
    if loaded.gamma is None and loaded.target_polynomial is None:
        raise SpecError(f"{spec}: gamma: cdm solve needs the ratios to assign (entries may be `free`), "
                        "or a target_polynomial")
    if not loaded.unknowns():
        raise SpecError(f"{spec}: controller: no coefficient is a name, so there is nothing to solve; use cdm loop")
    num, den = loaded.plant.polynomials()
    if loaded.target_polynomial is not None:
        from .core.diophantine import solve_target

        result = solve_target(den, num, loaded.controller.Ac, loaded.controller.Bc, loaded.target_polynomial,
                              loaded.a0)
    else:
        result = solve_diophantine(den, num, loaded.controller.Ac, loaded.controller.Bc, loaded.ratios(),
                                   loaded.tau)
    data = solve_to_dict(loaded.name, result)
    emit(data, format, output, solve_tables,
         rows=[{"tau": s["tau"], **s["controller"], "stable": s["stable"], "prefilter_Ba": s["prefilter_Ba"],
                "sign": s["sign"]} for s in data["solutions"]])


@app.command(
    short_help="Analyze a plant with a given controller.",
    help=(
        "Analyze a plant with a given controller (all coefficients numbers): P = Ac Ap + Bc Bp with its "
        "gamma, tau, gamma*, Lipatov-Sokolov verdicts and exact stability; phase and gain margin, Ms and Mt "
        "of L = Bc Bp/(Ac Ap); the step metrics of the reference response Ba Bp/P with Ba = P(0)/Bp(0). "
        "Exits 1 when the closed loop is unstable or degenerate (phase margin under 1 deg, Ms or Mt over 100). "
        + METRICS_HELP + " " + EXIT_CODES_HELP
    ),
    epilog=examples("cdm loop specs/pid-paper001-loop.yaml",
                    "cdm loop specs/pid-paper001-loop.yaml -f json --plot loop.png"),
)
@guarded
def loop(
    spec: SpecArgument,
    format: FormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[Optional[Path], picture_option(
        "Also draw the coefficient diagram with the Ac Ap and Bc Bp contributions, the Bode plots of L, S "
        "and T, and the step response (.png or .svg).")] = None,
    debug: DebugOption = False,
) -> None:
    from .core.loop import analyze_loop
    from .report import loop_tables, loop_to_dict
    from .spec import load_loop_spec

    check_picture(plot)
    loaded = load_loop_spec(spec)
    names = loaded.unknowns()
    if names:
        raise SpecError(f"{spec}: controller: {', '.join(names)} are unknowns; cdm loop needs numbers (cdm solve finds them)")
    num, den = loaded.plant.polynomials()
    result = analyze_loop(den, num, loaded.controller.Ac, loaded.controller.Bc)
    data = loop_to_dict(loaded.name, result)
    emit(data, format, output, loop_tables)
    if plot is not None:
        import numpy as np

        from .core.response import step_samples
        from .plots import loop_figure

        stepped = data["stable"] and result.prefilter
        step = step_samples(result.prefilter * np.asarray(num, float), data["coefficients"]) if stepped else None
        loop_figure(data, step, plot)
    if not data["stable"]:
        unstable = [r for r in data["roots"] if r["re"] >= 0]
        sys.stderr.write(f"cdm: the closed loop is unstable: {len(unstable)} of {len(data['roots'])} roots of P "
                         f"have Re >= 0 (largest real part {max(r['re'] for r in data['roots']):.6g})\n")
        raise typer.Exit(1)
    if data["degenerate"]:
        from .core.assessment import degenerate_note

        rob = data["robustness"]
        sys.stderr.write("cdm: " + degenerate_note(rob["phase_margin_deg"], rob["ms"], rob["mt"],
                                                   "the loop is on the edge of stability") + "\n")
        raise typer.Exit(1)
