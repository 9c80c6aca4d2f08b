"""`cdm simulate`: the time response of the drive as built, beside the PI baseline."""

from __future__ import annotations

import sys
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from .common import (
    EXIT_CODES_HELP,
    DebugOption,
    Format,
    FormatOption,
    OutputOption,
    command,
    examples,
    guarded,
    option,
    picture_option,
    render_tables,
    write_output,
    write_output_blocks,
)

SAMPLED_METRICS_HELP = (
    "Step metrics on the simulated samples: rise time 10-90 % of the reference, settling time in the "
    "2 % band, overshoot in % of the reference, crossings interpolated linearly between samples; "
    "after the load step the peak deviation |w - r| and its 2 % recovery time."
)


class Baseline(str, Enum):
    pi = "pi"


class AntiWindup(str, Enum):
    clamp = "clamp"
    back_calculation = "back-calculation"
    none = "none"


@command(
    short_help="Time response on the drive as built: reference and load steps, torque limit, PI baseline.",
    help=(
        "Simulate the spec's design on the drive as built (cs, bl, torque lag, measurement delay): a "
        "speed step --reference at t = 0, a load-torque step at --load-at, the torque COMMAND limited to "
        "+-Tmax before the torque lag (a current-limited drive), with the --anti-windup of the integrator. "
        "Between switchings the loop is linear and solved exactly (matrix exponential); each switching "
        "instant of the limit and of the anti-windup is located inside its step on that exact trajectory. "
        "The delay is a whole number of steps with a first-order hold of the delayed speed (error O(h^2)). "
        "JSON and CSV traces are streamed. --baseline pi adds the bandwidth-tuned 2DOF PI "
        "T = kt r - kp w_m + ki int(r - w_m), kp = 2 alpha J, ki = alpha^2 J, kt = alpha J, with alpha "
        "for the fastest 2 % load settling unless --alpha. " + SAMPLED_METRICS_HELP + " " + EXIT_CODES_HELP
    ),
    epilog=examples("cdm simulate specs/measured-drive.yaml",
                    "cdm simulate specs/measured-drive.yaml --reference 100 --load-torque 0.5 --load-at 0.1 --plot sim.png",
                    "cdm simulate specs/measured-drive.yaml --no-limit --baseline pi -f json",
                    "cdm simulate specs/measured-drive.yaml --reference 100 --baseline pi --anti-windup back-calculation"),
)
@guarded
def simulate(
    spec: Annotated[Path, typer.Argument(help="YAML spec; its design is simulated on its actual plant.")],
    reference: Annotated[float, typer.Option("--reference", help="Speed step at t = 0, rad/s.")] = 1.0,
    load_torque: Annotated[Optional[float], typer.Option(
        "--load-torque", help="Load-torque step, N m (default: the spec's disturbance.load_torque if it has one; 0: none).")] = None,
    load_at: Annotated[Optional[float], typer.Option(
        "--load-at", help="When the load step comes, s (default: twice the ideal design's settling time, "
        "plus the time to reach the reference at the torque limit).")] = None,
    torque_max: Annotated[Optional[float], typer.Option(
        "--torque-max", help="Motor torque limit, N m (default: the spec's actuator.torque_max; none without).")] = None,
    no_limit: Annotated[bool, typer.Option("--no-limit", help="Ignore the spec's torque limit: the linear loop.")] = False,
    anti_windup: Annotated[AntiWindup, typer.Option(
        "--anti-windup", help="The integrator at the limit: clamp (stop it while the error pushes further; "
        "the PI then slides on the limit), back-calculation (xi' = r - y + (sat(u) - u)/(ki Tt)), or none. "
        "Example: --anti-windup back-calculation.")] = AntiWindup.clamp,
    tracking_time: Annotated[Optional[float], typer.Option(
        "--tracking-time", help="Back-calculation's Tt, s (default: kt/ki for the PI baseline, as motulator's PI; "
        "the integral time Kp/Ki for the m-IPD). Example: --anti-windup back-calculation --tracking-time 0.01.")] = None,
    no_anti_windup: Annotated[bool, typer.Option("--no-anti-windup", help="Plain saturation, to see the windup: "
                                                 "the same as --anti-windup none.")] = False,
    duration: Annotated[Optional[float], typer.Option(
        "--duration", help="Simulated time, s (default: from the design's settling time).")] = None,
    step: Annotated[Optional[float], typer.Option(
        "--step", help="Sample and integration step, s; the delay must be a whole number of steps "
        "(default: 1/400 of the resonance period, a whole fraction of the delay).")] = None,
    baseline: Annotated[Optional[Baseline], typer.Option("--baseline", help="Also simulate the PI baseline (pi).")] = None,
    alpha: Annotated[Optional[float], typer.Option("--alpha", help="PI bandwidth, rad/s (default: fastest load settling).")] = None,
    format: FormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[Optional[Path], picture_option("Also draw speeds and torques against time (.png or .svg).")] = None,
    debug: DebugOption = False,
) -> None:
    from ..api import simulate as simulate_api
    from ..errors import ArgumentError
    from ..report.drive import simulation_tables

    if no_limit and torque_max is not None:
        raise typer.BadParameter("give --torque-max or --no-limit, not both")
    if no_anti_windup and anti_windup is not AntiWindup.clamp:
        raise typer.BadParameter("give --anti-windup or --no-anti-windup, not both")
    try:
        report = simulate_api(spec, reference=reference, load_torque=load_torque, load_at=load_at,
                              torque_max=torque_max, limit=not no_limit,
                              anti_windup="none" if no_anti_windup else anti_windup.value, duration=duration,
                              step=step, baseline=baseline and baseline.value, alpha=alpha,
                              tracking_time=tracking_time)
    except ArgumentError as exc:  # a bad option value: a usage error, named by its option
        raise typer.BadParameter(exc.naming(option)) from None
    if format is Format.json:
        write_output_blocks(report.json_blocks(), output)
    elif format is Format.csv:
        write_output_blocks(report.csv_blocks(), output)
    else:
        write_output(render_tables(simulation_tables(report.to_dict(traces=False)), format, output), output)
    if plot is not None:
        from ..plots.drive import simulation_figure

        simulation_figure(report.plot_data(), plot)
    for warning in report.warnings:
        sys.stderr.write(f"cdm: warning: {warning}\n")
    if report.problems:
        sys.stderr.write("".join(f"cdm: {p}\n" for p in report.problems))
        raise typer.Exit(1)


COMMANDS = (simulate,)  # listed in this order by `cdm --help`
