"""`cdm vary` on a loop spec: the controller held, one plant parameter varied (cdmtb's ACC robustness study)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import typer

from ..errors import ArgumentError, SpecError
from .common import VARY_PROGRESS_FROM, Format, Progress, emit, option

# The relative changes of `cdm vary` (the API's `change`) are given by --from and --to.
SPELLED = {"change": "--from/--to"}


def vary_loop_spec(
    spec: Path | Any,
    param: str,
    change: tuple[float, float],
    points: int,
    with_range: bool,
    format: Format,
    output: Path | None,
    plot: Path | None,
) -> None:
    """Parse, call api.vary_loop, render; `spec` is a path, or the text read from standard input."""
    from ..api import vary_loop
    from ..report.general import variation_tables

    progress = Progress(points, "varying", minimum=VARY_PROGRESS_FROM, lines=True)
    try:
        report = vary_loop(spec, param, change=change, points=points, stability_range=with_range, progress=progress)
    except ArgumentError as exc:
        raise SpecError(exc.naming(lambda name: SPELLED.get(name) or option(name))) from None
    finally:
        progress.close()
    if plot is not None and report.margins_only:
        raise SpecError("--plot: a loop spec with delay_s or sample_time_s has no step responses to draw")
    data = report.to_dict()
    emit(data, format, output, variation_tables, rows=data["rows"])
    if plot is not None:
        from ..plots.figures import loop_variation_figure

        curves, unstable = report.steps()
        loop_variation_figure(curves, report.spec.plant.output_names(), param, plot, unstable)
    if report.problems:
        sys.stderr.write("".join(f"cdm: {p}\n" for p in report.problems))
    if not report.all_met:
        raise typer.Exit(1)
