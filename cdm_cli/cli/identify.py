"""`cdm identify`: a measured frequency response of the drive -> the damped two-mass model and a design spec."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from ..numerals import parse_number
from .common import (
    DebugOption,
    Format,
    ReviewFormatOption,
    check_picture,
    command,
    emit,
    examples,
    guarded,
    picture_option,
    write_output,
)

IDENTIFY_EXIT_CODES = (
    "Exit codes: 0 identified; 1 identified, but the model misses the data by more than 2 dB or 13 deg rms "
    "(the report and spec are still written); 2 bad command line or bad measurement file (with its line "
    "and column); 3 the data do not determine a parameter (no notch or peak inside the band, or a 1-sigma "
    "relative error over 50 %): fix it or widen the sweep; 4 internal consistency check failed (a bug)."
)


def parse_fix(values: list[str]) -> dict[str, float]:
    """`--fix Jm=4.016e-3 --fix cs=0` (or `Jm=...,cs=0`) -> {"Jm": 0.004016, "cs": 0.0}."""
    fixed: dict[str, float] = {}
    for part in (p.strip() for value in values for p in value.split(",")):
        name, sep, text = (s.strip() for s in part.partition("="))
        try:
            number = parse_number(text)
        except ValueError:
            number = None
        if not sep or not name or number is None:
            raise typer.BadParameter(f"--fix {part!r}: expected NAME=VALUE, such as Jm=4.016e-3")
        if name in fixed:
            raise typer.BadParameter(f"--fix {name}: given twice")
        fixed[name] = number
    return fixed


@command(
    short_help="Identify the drive from a measured frequency response; write a design spec.",
    help=(
        "Fit the damped two-mass drive wm/Tm = (Jl s^2 + cs s + Ks) / (s (Jm Jl s^2 + cs J s + Ks J)), "
        "J = Jm + Jl, to a measured frequency response of motor speed over torque command (rad/s per N m), "
        "times 1/(T s + 1) with --with-lag and e^(-s Td) with --with-delay. The CSV has a header: "
        "frequency_hz or omega_rad_s; magnitude_db or linear magnitude with phase_deg (wrapped or not), "
        "or real and imag. At least 20 points, 1 MiB at most. The start comes from the notch and peak "
        "of |G| w and its asymptotes; the fit is least squares on the complex log (log-magnitude and "
        "phase). Reports plant.{Jm, Jl, Ks, cs, omega_a, omega_r, q}, the lag and delay, the rms error "
        "and each parameter's 1-sigma relative error from the Jacobian. " + IDENTIFY_EXIT_CODES
    ),
    epilog=examples(
        "cdm identify specs/drive-frf.csv --with-lag --with-delay -o drive.yaml --plot drive-fit.png",
        "cdm identify specs/drive-frf.csv --with-lag --with-delay --fix Jm=4.016e-3 -f json",
        "cdm identify - --with-lag --with-delay < sweep.csv",
    ),
)
@guarded
def identify(
    frf: Annotated[Path, typer.Argument(help="Measured response, CSV with a header (or - for stdin).")],
    with_lag: Annotated[bool, typer.Option("--with-lag", help="Also fit the torque loop as 1/(T s + 1).")] = False,
    with_delay: Annotated[bool, typer.Option("--with-delay", help="Also fit a measurement delay e^(-s Td).")] = False,
    fix: Annotated[
        list[str] | None,
        typer.Option(
            "--fix",
            metavar="NAME=VALUE",
            help="Hold a parameter at a known value, e.g. Jm=4.016e-3 (repeatable): Jm, Jl, Ks, cs, "
            "torque_lag_s, delay_s, in SI units.",
        ),
    ] = None,
    columns: Annotated[
        str | None,
        typer.Option(
            "--columns",
            metavar="NAME=ACCEPTED,...",
            help="Map other column names, e.g. Freq=frequency_hz,Gain=magnitude_db,Phase=phase_deg; "
            "NAME=skip ignores a column.",
        ),
    ] = None,
    format: ReviewFormatOption = Format.table,
    output: Annotated[
        Path | None,
        typer.Option(
            "--output",
            "-o",
            help="Write the identified design spec (YAML) here, whole or not at all; the report still goes to stdout.",
        ),
    ] = None,
    plot: Annotated[
        Path | None,
        picture_option("Also draw the measured and fitted Bode plots with the residuals (.png or .svg)."),
    ] = None,
    debug: DebugOption = False,
) -> None:
    from ..api import identify as identify_api
    from ..io.frf import parse_columns
    from ..report.encode import shell_word
    from ..report.identify import identify_tables

    fixed = parse_fix(fix or [])
    mapping = parse_columns(columns)
    check_picture(plot)
    if format is Format.html and output is not None and output.suffix.lower() in (".html", ".htm"):
        raise typer.BadParameter(
            f"{output}: -o writes the identified spec (YAML); the page goes to standard "
            "output: cdm identify FRF -f html > fit.html"
        )
    report = identify_api(frf, with_lag=with_lag, with_delay=with_delay, fix=fixed, columns=mapping)
    data = report.to_dict()
    options = [str(frf)] + ["--with-lag"] * with_lag + ["--with-delay"] * with_delay
    options += [f"--fix {k}={v:g}" for k, v in fixed.items()]
    command = "cdm identify " + " ".join(shell_word(o) if not o.startswith("--fix") else o for o in options)
    figure = None
    if plot is not None or format is Format.html:
        from ..plots.identify import draw_identify

        figure = draw_identify(report.curves(), data)
    if format is Format.html:
        from .review import identify_page

        write_output(identify_page(report, data, figure, report.to_spec(command=command), data["source"]), None)
    else:
        emit(data, format, None, identify_tables)
    if output is not None:
        write_output(report.to_spec(command=command), output)
        sys.stderr.write(f"wrote {output}; run `cdm design {output}`\n")
    if plot is not None:
        from ..plots.figures import save_figure

        save_figure(figure, plot)
    for warning in report.warnings:
        sys.stderr.write(f"cdm: warning: {warning}\n")
    if not report.describes_data:
        sys.stderr.write(
            f"cdm: warning: {data['fit']['local_misfit_note']}\n"
            if data["fit"]["local_misfit_note"]
            else f"cdm: warning: the model misses the measurement by {data['fit']['rms_error_db']:.3g} dB, "
            f"{data['fit']['rms_error_deg']:.3g} deg rms: check the data, or add --with-lag or --with-delay\n"
        )
        raise typer.Exit(1)


COMMANDS = (identify,)  # listed in this order by `cdm --help`
