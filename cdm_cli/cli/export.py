"""`cdm export`: the sampled controller as C99 or Python source, and its test vectors."""

from __future__ import annotations

import sys
from enum import Enum
from pathlib import Path
from typing import Annotated

import typer

from .common import EXIT_CODES_HELP, DebugOption, OutputOption, command, examples, guarded, option, write_output


class Language(str, Enum):
    c = "c"
    python = "python"


class AntiWindup(str, Enum):
    clamp = "clamp"
    back_calculation = "back-calculation"
    none = "none"


@command(
    short_help="The sampled controller as C99 or Python source, with test vectors.",
    help=(
        "Write the spec's controller, sampled every --sample-time by Tustin, as one C99 header "
        "(typedef struct {...} PREFIX_state; PREFIX_init(&s); torque = PREFIX_step(&s, reference, motor_speed)) "
        "or one dependency-free Python module (class Controller: reset(), step(reference, motor_speed)). "
        "The torque limit (actuator.torque_max, on the command), the anti-windup and the derivative filter "
        "are inside; the C needs no libm and no allocation. The code does the arithmetic of "
        "`cdm simulate --sample-time` in the same order, so that --test-vectors (reference,motor_speed,torque: "
        "a reference step that reaches the limit, then a load step) match it sample for sample. "
        "The opening comment gives the spec's name and sha256, the cdm version, the sample time, the gains "
        "(continuous, parallel with derivative filter, discrete), the limit and the anti-windup. "
        "Exit 1 when the sampled loop on the drive as built is unstable. " + EXIT_CODES_HELP
    ),
    epilog=examples(
        "cdm export specs/measured-drive.yaml --sample-time 1e-4 --language c -o speed_ctrl.h",
        "cdm export specs/measured-drive.yaml --sample-time 1e-4 --float --name drive1 -o drive1.h "
        "--test-vectors vectors.csv",
        "cdm export specs/measured-drive.yaml --sample-time 1e-4 --language python -o speed_ctrl.py",
    ),
)
@guarded
def export(
    spec: Annotated[Path, typer.Argument(help="YAML spec; its design and torque limit are exported.")],
    sample_time: Annotated[
        float, typer.Option("--sample-time", help="The controller's sample time, s. Example: --sample-time 1e-4.")
    ],
    language: Annotated[
        Language, typer.Option("--language", help="c: one C99 header; python: one module. Example: --language python.")
    ] = Language.c,
    output: OutputOption = None,
    name: Annotated[
        str,
        typer.Option(
            "--name",
            help="Prefix of the C names (PREFIX_state, PREFIX_init, PREFIX_step), a C identifier. "
            "Example: --name drive1.",
        ),
    ] = "cdm_speed",
    single: Annotated[
        bool, typer.Option("--float", help="C in float instead of double (f-suffixed literals). Example: --float.")
    ] = False,
    computation_delay: Annotated[
        int | None,
        typer.Option(
            "--computation-delay",
            help="Samples from measurement to the command's application, for the "
            "vectors and the stability check (default: the spec's sampling.computation_delay, else 1). "
            "Example: --computation-delay 0.",
        ),
    ] = None,
    anti_windup: Annotated[
        AntiWindup,
        typer.Option(
            "--anti-windup",
            help="clamp (the integral stops while the limited command would be driven further), "
            "back-calculation (it tracks the limited command, time --tracking-time), none. "
            "Example: --anti-windup back-calculation.",
        ),
    ] = AntiWindup.clamp,
    tracking_time: Annotated[
        float | None,
        typer.Option(
            "--tracking-time",
            help="Back-calculation's tracking time, s (default sqrt(Kd/Ki)). Example: --tracking-time 0.01.",
        ),
    ] = None,
    reference: Annotated[
        float | None,
        typer.Option(
            "--reference",
            help="The vectors' speed step, rad/s (default: twice what reaches the torque limit). "
            "Example: --reference 100.",
        ),
    ] = None,
    test_vectors: Annotated[
        Path | None,
        typer.Option(
            "--test-vectors",
            help="Also write reference,motor_speed,torque, one row per sample, from "
            "`cdm simulate --sample-time`. Example: --test-vectors vectors.csv.",
        ),
    ] = None,
    test_driver: Annotated[
        Path | None,
        typer.Option(
            "--test-driver",
            help="Also write a C program that includes the -o header, runs it on the vectors and "
            "exits 0 when they match (1e-12 of the peak torque; 1e-5 with --float). "
            "Example: --test-driver check.c.",
        ),
    ] = None,
    debug: DebugOption = False,
) -> None:
    from ..api import export as export_api
    from ..errors import ArgumentError
    from ..io.files import check_outputs

    check_outputs([output, test_vectors, test_driver], [spec])
    if test_driver is not None and output is None:
        raise typer.BadParameter("--test-driver includes the header by its file name: give -o FILE.h too")
    try:
        report = export_api(
            spec,
            sample_time=sample_time,
            language=language.value,
            name=name,
            single=single,
            computation_delay=computation_delay,
            anti_windup=anti_windup.value,
            tracking_time=tracking_time,
            reference=reference,
            test_vectors=test_vectors is not None,
        )
    except ArgumentError as exc:  # a bad option value: a usage error, named by its option
        raise typer.BadParameter(exc.naming(lambda n: "--float" if n == "single" else option(n))) from None
    driver = report.test_driver(output.name) if test_driver is not None and output is not None else None
    write_output(report.code, output)
    if driver is not None:
        write_output(driver, test_driver)
    if test_vectors is not None and report.vectors is not None:
        write_output(report.vectors_csv(), test_vectors)
        scenario = report.vectors.run.scenario
        sys.stderr.write(
            f"cdm: {report.vectors.run.trace.t.size} test vectors: cdm simulate {spec} --sample-time "
            f"{sample_time!r} --reference {scenario.reference!r} --load-torque {scenario.load_torque!r}"
            f" --computation-delay {report.computation_delay}"
            + {
                "clamp": "",
                "none": " --no-anti-windup",
                "back-calculation": " (back-calculation: in Python, simulate(..., anti_windup='back-calculation'))",
            }[anti_windup.value]
            + "\n"
        )
    if report.problems:
        sys.stderr.write("".join(f"cdm: {p}\n" for p in report.problems))
        raise typer.Exit(1)


COMMANDS = (export,)  # listed in this order by `cdm --help`
