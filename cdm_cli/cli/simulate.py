"""`cdm simulate`: the time response of the drive as built, beside the PI baseline."""

from __future__ import annotations

import math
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
    check_picture,
    examples,
    guarded,
    picture_option,
    render_tables,
    write_output,
)

MAX_SAMPLES = 5_000_000
SAMPLED_METRICS_HELP = (
    "Step metrics on the simulated samples: rise time 10-90 % of the reference, settling time in the "
    "2 % band, overshoot in % of the reference, crossings interpolated linearly between samples; "
    "after the load step the peak deviation |w - r| and its 2 % recovery time."
)


class Baseline(str, Enum):
    pi = "pi"


def _positive(name: str, value: Optional[float], allow_zero: bool = False) -> None:
    if value is None:
        return
    ok = (0 <= value if allow_zero else 0 < value) and math.isfinite(value)
    if not ok:
        raise typer.BadParameter(f"{name} must be {'non-negative' if allow_zero else 'positive'} and finite, got {value}")


@command(
    short_help="Time response on the drive as built: reference and load steps, torque limit, PI baseline.",
    help=(
        "Simulate the spec's design on the drive as built (cs, bl, torque lag, measurement delay): a "
        "speed step --reference at t = 0, a load-torque step at --load-at, the motor torque limited to "
        "+-Tmax with clamping anti-windup of the integrator. Fixed step: the rational part is "
        "discretized exactly, the delay is a whole number of steps with a first-order hold of the "
        "delayed speed (error O(h^2)). --baseline pi adds the bandwidth-tuned 2DOF PI "
        "T = kt r - kp w_m + ki int(r - w_m), kp = 2 alpha J, ki = alpha^2 J, kt = alpha J, with alpha "
        "for the fastest 2 % load settling unless --alpha. " + SAMPLED_METRICS_HELP + " " + EXIT_CODES_HELP
    ),
    epilog=examples("cdm simulate specs/measured-drive.yaml",
                    "cdm simulate specs/measured-drive.yaml --reference 100 --load-torque 0.5 --load-at 0.1 --plot sim.png",
                    "cdm simulate specs/measured-drive.yaml --no-limit --baseline pi -f json"),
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
    no_anti_windup: Annotated[bool, typer.Option("--no-anti-windup", help="Plain saturation, to see the windup.")] = False,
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
    from ..core.assessment import assess_design
    from ..core.baseline import fastest_alpha, given_alpha
    from ..core.realloop import SpeedController, actual_margins
    from ..core.realresponse import run_scenario
    from ..core.simulate import Scenario, default_step, delay_steps
    from ..report.encode import to_json
    from ..report.drive import simulation_csv, simulation_tables, simulation_to_dict
    from ..spec import load_design_spec

    for name, value, zero in (("--load-at", load_at, True), ("--torque-max", torque_max, False),
                              ("--duration", duration, False), ("--step", step, False), ("--alpha", alpha, False)):
        _positive(name, value, zero)
    if not math.isfinite(reference) or (load_torque is not None and not math.isfinite(load_torque)):
        raise typer.BadParameter("--reference and --load-torque must be finite")
    if alpha is not None and baseline is None:
        raise typer.BadParameter("--alpha sets the PI baseline's bandwidth: give --baseline pi too")
    check_picture(plot)
    loaded = load_design_spec(spec)
    design, _ = loaded.design()
    drive = loaded.to_drive()
    h = default_step(drive) if step is None else step
    if drive.delay_s > 0:
        try:
            delay_steps(drive.delay_s, h)
        except ValueError as exc:
            raise typer.BadParameter(f"--step {h:g}: {exc}") from None
    if load_torque is None:
        load_torque = loaded.disturbance.load_torque if "disturbance" in loaded.model_fields_set else 0.0
    if no_limit and torque_max is not None:
        raise typer.BadParameter("give --torque-max or --no-limit, not both")
    if torque_max is None and not no_limit:
        torque_max = loaded.actuator.torque_max
    ideal = assess_design(design)
    settle = max((m.settling_time_s for m in (ideal.load, ideal.drive) if m), default=design.tau_physical_s * 10)
    if torque_max is not None:  # at the limit the drive accelerates at torque_max / J at most
        settle += (drive.Jm + drive.Jl) * abs(reference) / torque_max
    if load_at is None:
        load_at = 2.0 * settle if load_torque else 0.0
        if duration is not None and load_at >= duration:
            load_at = duration / 2  # a shorter run still shows the load step
    if duration is None:
        duration = (load_at + 2.0 * settle) if load_torque else 3.0 * settle
    if duration / h > MAX_SAMPLES:
        raise typer.BadParameter(f"--duration {duration:g} s at a step of {h:g} s is {duration / h:.3g} samples, "
                                 f"above the limit of {MAX_SAMPLES}")
    if load_torque and load_at >= duration:
        raise typer.BadParameter(f"--load-at {load_at:g} s lies beyond the simulated {duration:g} s")

    scenario = Scenario(reference=reference, load_torque=load_torque, load_at_s=load_at,
                        torque_max=torque_max, anti_windup=not no_anti_windup)
    controller = SpeedController.from_gains(design.physical_gains)
    run = run_scenario(drive, controller, scenario, duration, h)
    stable = actual_margins(drive, controller).stable
    pi = None
    if baseline is not None:
        chosen = given_alpha(drive, alpha) if alpha is not None else fastest_alpha(drive)
        pi = (chosen, run_scenario(drive, chosen.controller, scenario, duration, h))
    data = simulation_to_dict(loaded.name, design, run, pi)
    data["stable"] = stable
    problems = [] if stable else ["the m-IPD loop on the drive as built is unstable"]
    if pi is not None:
        data["baseline"]["stable"] = actual_margins(drive, pi[0].controller).stable
        if not data["baseline"]["stable"]:
            problems.append(f"the PI baseline (alpha = {pi[0].alpha:g} rad/s) is unstable on this drive")
    if torque_max is not None and load_torque and abs(load_torque) >= torque_max:
        problems.append(f"the load torque {abs(load_torque):g} N m is not below the torque limit {torque_max:g} N m: "
                        "the drive cannot hold the load, and its speed runs away")
    if format is Format.json:
        text = to_json(data)
    elif format is Format.csv:
        text = simulation_csv(data)
    else:
        text = render_tables(simulation_tables(data), format, output)
    write_output(text, output)
    if plot is not None:
        from ..plots_drive import simulation_figure

        simulation_figure(data, plot)
    if problems:
        sys.stderr.write("".join(f"cdm: {p}\n" for p in problems))
        raise typer.Exit(1)


COMMANDS = (simulate,)  # listed in this order by `cdm --help`
