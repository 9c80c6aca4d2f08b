"""`cdm simulate`: the time response of the drive as built, beside the PI baseline."""

from __future__ import annotations

import sys
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from .common import (
    EXIT_CODES_HELP,
    ComputationDelayOption,
    DebugOption,
    Format,
    OutputOption,
    ReviewFormatOption,
    command,
    examples,
    guarded,
    option,
    picture_option,
    render_tables,
    sample_time_option,
    write_output,
    write_output_blocks,
)

if TYPE_CHECKING:  # pragma: no cover - for type checkers only
    from ..spec import SpecText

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
        "The delay is a whole number of steps; with the limit the delayed speed is the cubic Hermite of the "
        "samples and slopes of w_m (error O(h^4)), with --no-limit their straight line (O(h^2)). "
        "JSON and CSV traces are streamed. --baseline pi adds the bandwidth-tuned 2DOF PI "
        "T = kt r - kp w_m + ki int(r - w_m), kp = 2 alpha J, ki = alpha^2 J, kt = alpha J, with alpha "
        "for the fastest 2 % load settling unless --alpha. With --sample-time T the controller runs sampled, "
        "in exactly the arithmetic `cdm export` writes, with a --computation-delay, on the drive as built, "
        "exact between samples (the command held, the measurement delay exact to fractions of a sample); "
        "the exit code then judges the sampled loop. " + SAMPLED_METRICS_HELP + " " + EXIT_CODES_HELP
    ),
    epilog=examples(
        "cdm simulate specs/measured-drive.yaml",
        "cdm simulate specs/measured-drive.yaml --reference 100 --load-torque 0.5 --load-at 0.1 --plot sim.png",
        "cdm simulate specs/measured-drive.yaml --no-limit --baseline pi -f json",
        "cdm simulate specs/measured-drive.yaml --reference 100 --baseline pi --anti-windup back-calculation",
        "cdm simulate specs/measured-drive.yaml --sample-time 1e-4 --reference 100 -f csv -o run.csv",
    ),
)
@guarded
def simulate(
    spec: Annotated[Path, typer.Argument(help="YAML spec; its design is simulated on its actual plant.")],
    reference: Annotated[float, typer.Option("--reference", help="Speed step at t = 0, rad/s.")] = 1.0,
    load_torque: Annotated[
        float | None,
        typer.Option(
            "--load-torque",
            help="Load-torque step, N m (default: the spec's disturbance.load_torque if it has one; 0: none).",
        ),
    ] = None,
    load_at: Annotated[
        float | None,
        typer.Option(
            "--load-at",
            help="When the load step comes, s (default: twice the ideal design's settling time, "
            "plus the time to reach the reference at the torque limit).",
        ),
    ] = None,
    torque_max: Annotated[
        float | None,
        typer.Option(
            "--torque-max", help="Motor torque limit, N m (default: the spec's actuator.torque_max; none without)."
        ),
    ] = None,
    no_limit: Annotated[
        bool, typer.Option("--no-limit", help="Ignore the spec's torque limit: the linear loop.")
    ] = False,
    anti_windup: Annotated[
        AntiWindup,
        typer.Option(
            "--anti-windup",
            help="The integrator at the limit: clamp (stop it while the error pushes further; "
            "the PI then slides on the limit), back-calculation (xi' = r - y + (sat(u) - u)/(ki Tt)), or none. "
            "Example: --anti-windup back-calculation.",
        ),
    ] = AntiWindup.clamp,
    tracking_time: Annotated[
        float | None,
        typer.Option(
            "--tracking-time",
            help="Back-calculation's Tt, s (default: kt/ki for the PI baseline; "
            "the integral time Kp/Ki for the m-IPD). Example: --anti-windup back-calculation --tracking-time 0.01.",
        ),
    ] = None,
    no_anti_windup: Annotated[
        bool,
        typer.Option("--no-anti-windup", help="Plain saturation, to see the windup: the same as --anti-windup none."),
    ] = False,
    duration: Annotated[
        float | None,
        typer.Option("--duration", help="Simulated time, s (default: from the design's settling time)."),
    ] = None,
    step: Annotated[
        float | None,
        typer.Option(
            "--step",
            help="Sample and integration step, s; the delay must be a whole number of steps "
            "(default: 1/400 of the resonance period, a whole fraction of the delay).",
        ),
    ] = None,
    sample_time: Annotated[
        float | None,
        sample_time_option(
            "Run the controller sampled every T s, as `cdm export` writes it (Tustin, with "
            "its torque limit and anti-windup), on the continuous drive, exact between samples; the trace is at "
            "the samples, with the controller's measured_speed and torque_command",
            checked=False,
        ),
    ] = None,
    computation_delay: ComputationDelayOption = None,
    baseline: Annotated[Baseline | None, typer.Option("--baseline", help="Also simulate the PI baseline (pi).")] = None,
    alpha: Annotated[
        float | None, typer.Option("--alpha", help="PI bandwidth, rad/s (default: fastest load settling).")
    ] = None,
    vary: Annotated[
        list[str] | None,
        typer.Option(
            "--vary",
            metavar="FIELD=CHANGE",
            help="Run the nominal controller on a changed drive, e.g. --vary Jl=+20% (any field cdm vary "
            "takes; repeat for several): never a redesign.",
        ),
    ] = None,
    format: ReviewFormatOption = Format.table,
    output: OutputOption = None,
    plot: Annotated[Path | None, picture_option("Also draw speeds and torques against time (.png or .svg).")] = None,
    debug: DebugOption = False,
) -> None:
    from ..api import simulate as simulate_api
    from ..errors import ArgumentError

    if no_limit and torque_max is not None:
        raise typer.BadParameter("give --torque-max or --no-limit, not both")
    if no_anti_windup and anti_windup is not AntiWindup.clamp:
        raise typer.BadParameter("give --anti-windup or --no-anti-windup, not both")
    changes = dict(_parse_vary(text) for text in vary or [])
    if len(changes) != len(vary or []):
        raise typer.BadParameter("give each field once in --vary")
    source: Path | SpecText = spec
    if format is Format.html:
        from .review import spec_source

        source = spec_source(spec)
    try:
        report = simulate_api(
            source,
            reference=reference,
            load_torque=load_torque,
            load_at=load_at,
            torque_max=torque_max,
            limit=not no_limit,
            anti_windup="none" if no_anti_windup else anti_windup.value,
            duration=duration,
            step=step,
            baseline=baseline and baseline.value,
            alpha=alpha,
            tracking_time=tracking_time,
            sample_time=sample_time,
            computation_delay=computation_delay,
            **({"vary": changes} if changes else {}),
        )
    except ArgumentError as exc:  # a bad option value: a usage error, named by its option
        raise typer.BadParameter(exc.naming(option)) from None
    _write_run(report, format, output, plot, source)
    for warning in report.warnings:
        sys.stderr.write(f"cdm: warning: {warning}\n")
    if report.problems:
        sys.stderr.write("".join(f"cdm: {p}\n" for p in report.problems))
        raise typer.Exit(1)


def _write_run(report, format: Format, output: Path | None, plot: Path | None, source) -> None:
    """The run in its format (the continuous run's JSON and CSV streamed from its arrays), and its figure."""
    from ..report.drive import simulation_csv, simulation_tables
    from ..report.encode import to_json

    streamed = report.sampled is None  # the continuous run's traces are streamed from its arrays
    if streamed and format in (Format.json, Format.csv):
        write_output_blocks(report.json_blocks() if format is Format.json else report.csv_blocks(), output)
        data = None
    else:
        data = report.to_dict()
        if format is Format.json:
            text = to_json(data)
        elif format is Format.csv:
            text = simulation_csv(data)
        elif format is Format.html:
            from .review import simulate_page

            text = simulate_page(report, data, source)
        else:
            text = render_tables(simulation_tables(data), format, output)
        write_output(text, output)
    if plot is not None:
        from ..plots.drive import simulation_figure

        simulation_figure(report.plot_data() if streamed else data or report.to_dict(), plot)


def _parse_vary(text: str) -> tuple[str, float]:
    """`Jl=+20%` -> ("Jl", 0.2)."""
    from .drive import parse_change

    name, _, change = text.partition("=")
    if not name.strip() or not change.strip():
        raise typer.BadParameter(f"--vary {text!r}: give FIELD=CHANGE, e.g. --vary Jl=+20%")
    return name.strip(), parse_change("--vary", change)


COMMANDS = (simulate,)  # listed in this order by `cdm --help`
