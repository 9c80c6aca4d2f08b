"""`cdm solve` and `cdm loop`: CDM design and analysis for any SISO plant (paper 001, Fig. 1)."""

from __future__ import annotations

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
        "units. With several measured outputs (plant.outputs, and Bc as a mapping by output) P = Ac Ap + "
        "sum Bck Bpk and Ba = P(0)/Bp1(0) for the first output; plant coefficients may be expressions in "
        "the spec's parameters. Reports the structure (determined, under- or over-determined), every exact solution with "
        "its stability and the prefilter Ba = P(0)/Bp(0). Never least-squares: no exact solution exits 3 "
        "saying which coefficients the structure fixes and the tau or ratio they force. " + EXIT_CODES_HELP
    )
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
    den, num, ac, bc = loaded.problem()  # num and bc are lists with several outputs
    if loaded.target_polynomial is not None:
        from .core.diophantine import solve_target

        result = solve_target(den, num, ac, bc, loaded.target_polynomial, loaded.a0)
    else:
        result = solve_diophantine(den, num, ac, bc, loaded.ratios(), loaded.tau)
    data = solve_to_dict(loaded.name, result)
    emit(data, format, output, solve_tables,
         rows=[{"tau": s["tau"], **s["controller"], "stable": s["stable"], "prefilter_Ba": s["prefilter_Ba"],
                "sign": s["sign"]} for s in data["solutions"]])


@app.command(
    short_help="Analyze a plant with a given controller.",
    help=(
        "Analyze a plant with a given controller (all coefficients numbers): P = Ac Ap + Bc Bp with its "
        "gamma, tau, gamma*, Lipatov-Sokolov verdicts and exact stability; phase and gain margin, Ms and Mt "
        "of L = Bc Bp/(Ac Ap); the step metrics of the reference response Ba Bp/P with Ba = P(0)/Bp(0); "
        "the control effort u = Ba Ap/P for a unit reference step (peak_u) and the responses Ac Bp/P and "
        "-Bc Bp/P to a unit step disturbance at the plant input. With several outputs (plant.outputs, Bc by "
        "output) the loop is broken at the plant input, L = sum Bck Bpk/(Ac Ap), and every output gets its "
        "reference and disturbance responses. Plant coefficients may be expressions in the spec's "
        "parameters. " + METRICS_HELP
    )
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
    import numpy as np

    from .core.loop import analyze_loop
    from .report import loop_tables, loop_to_dict
    from .report_general import effort_tables
    from .spec import load_loop_spec

    check_picture(plot)
    loaded = load_loop_spec(spec)
    names = loaded.unknowns()
    if names:
        raise SpecError(f"{spec}: controller: {', '.join(names)} are unknowns; cdm loop needs numbers (cdm solve finds them)")
    if loaded.plant.outputs is not None:
        return _loop_outputs(loaded, format, output, plot)
    den, num, ac, bc = loaded.problem()
    result = analyze_loop(den, num, ac, bc)
    data = loop_to_dict(loaded.name, result) | _effort_and_disturbances(loaded, result, den, num, ac, bc)
    emit(data, format, output, lambda d: loop_tables(d) + effort_tables(d))
    if plot is not None:
        from .core.response import step_samples
        from .plots import loop_figure

        stepped = data["stable"] and result.prefilter
        step = step_samples(result.prefilter * np.asarray(num, float), data["coefficients"]) if stepped else None
        loop_figure(data, step, plot)


def _effort_and_disturbances(loaded, result, den, num, ac, bc) -> dict:
    """control_effort, disturbance_step and disturbance_inputs of a one-output loop (null when unstable)."""
    import numpy as np

    from .core.multi_output import disturbance_input, single_output_responses
    from .report_general import disturbance_inputs_to_dict, responses_to_dict

    named = loaded.disturbances()
    if not result.polynomial.stable:
        return {"control_effort": None, "disturbance_step": None} | ({"disturbance_inputs": None} if named else {})
    closed = np.trim_zeros(np.polyadd(result.ac_ap, result.bc_bp), "f")
    data = responses_to_dict(single_output_responses(den, num, ac, bc, closed, result.prefilter), ["y"])
    if named:
        data["disturbance_inputs"] = disturbance_inputs_to_dict(
            {name: disturbance_input(bd, ac, bc, closed) for name, bd in named.items()})
    return data


def _loop_outputs(loaded, format, output, plot) -> None:
    """cdm loop for a plant with several measured outputs: the loop broken at the plant input. Exits 1
    when the loop is unstable or degenerate."""
    import sys

    import numpy as np

    from .core.multi_output import analyze_outputs, verdict
    from .report_general import multi_loop_tables, multi_loop_to_dict

    den, nums, ac, bcs = loaded.problem()
    result = analyze_outputs(den, nums, ac, bcs, loaded.plant.output_names())
    data = multi_loop_to_dict(loaded.name, result)
    emit(data, format, output, multi_loop_tables)
    if plot is not None:
        from .core.response import step_samples
        from .plots import loop_figure

        stepped = data["stable"] and result.prefilter
        step = step_samples(result.prefilter * np.asarray(nums[0], float), data["coefficients"]) if stepped else None
        loop_figure(data, step, plot)
    problem = verdict(result.polynomial.stable, result.margins)
    if problem:
        sys.stderr.write(f"cdm: the loop is {problem}\n")
        raise typer.Exit(1)
