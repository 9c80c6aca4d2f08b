"""The figures of `cdm reproduce`: panels and coefficient diagrams -> PNG (Agg). Computes nothing.

Each figure is drawn once: fixed margins instead of tight_layout or
bbox_inches="tight", each of which costs a second rendering pass, so that the
eleven figures of paper 000 stay within the time budget of the command.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from .figures import diagram_axes, new_figure, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

_DPI = 100


def _draw_panel(axis, panel) -> None:
    for series in panel.series:
        axis.plot(series.x, series.y, series.style, label=series.label, linewidth=1.2, markersize=5)
    for level in panel.lines:
        axis.axhline(level, color="gray", linewidth=0.6, linestyle="--")
    if panel.x_log:
        axis.set_xscale("log")
    if panel.y_log:
        axis.set_yscale("log")
    if panel.y_limits is not None:
        axis.set_ylim(*panel.y_limits)
    axis.set_title(panel.title, fontsize=9)
    axis.set_xlabel(panel.x_label, fontsize=8)
    axis.set_ylabel(panel.y_label, fontsize=8)
    axis.tick_params(labelsize=7)
    axis.grid(True, which="major", alpha=0.3)
    if len(panel.series) > 1:
        axis.legend(fontsize=7, ncol=2 if len(panel.series) > 5 else 1)


TITLE_LINE_IN = 0.2  # the height of one line of a 10 pt title, inches


def wrapped_title(title: str, width_in: float) -> list[str]:
    """The lines of a 10 pt title that fit a canvas `width_in` inches wide (DejaVu Sans averages
    under 1/12 inch a character at 10 pt), so that no title runs off the canvas at either side."""
    return textwrap.wrap(title, max(20, int(width_in * 12) - 4)) or [""]


def draw_panels(panels: Sequence, title: str, columns: int = 1) -> Figure:
    """A grid of panels (cdm_cli.reproduction.papers.Panel), `columns` wide."""
    rows = math.ceil(len(panels) / columns)
    width = 5.6 * columns
    lines = wrapped_title(title, width)
    extra = TITLE_LINE_IN * (len(lines) - 1)
    height = 3.9 * rows + 0.5 + extra
    figure, axes = new_figure(rows, columns, figsize=(width, height), squeeze=False)
    for axis, panel in zip(axes.flat, panels):
        _draw_panel(axis, panel)
    figure.suptitle("\n".join(lines), fontsize=10)
    # Fixed margins, in inches turned into fractions: room for labels, titles and the suptitle.
    figure.subplots_adjust(
        left=0.65 / width,
        right=1 - 0.2 / width,
        bottom=0.5 / height,
        top=1 - (0.75 + extra) / height,
        wspace=0.8 / 5.6 * columns / max(columns, 1),
        hspace=0.9 / 3.9,
    )
    return figure


def draw_diagram(diagram, title: str) -> Figure:
    """The coefficient diagram (Fig. 2 of paper 001) with its Ac Ap and Bc Bp contributions."""
    lines = wrapped_title(title, 7.5)
    extra = TITLE_LINE_IN * (len(lines) - 1)
    height = 6.0 + extra
    figure, axis = new_figure(figsize=(7.5, height))
    diagram_axes(
        axis,
        diagram.coefficients,
        diagram.gamma,
        diagram.gamma_star,
        diagram.tau,
        [(label, values, marker) for label, values, marker in diagram.overlays],
        diagram.title,
    )
    figure.suptitle("\n".join(lines), fontsize=10)
    figure.subplots_adjust(left=0.15, right=0.85, bottom=1.8 / height, top=1 - (0.72 + extra) / height)
    return figure


def draw(plan, data, title: str, path: Path) -> None:
    """One figure of a reproduction, a coefficient diagram or a grid of panels, saved to path as PNG.

    The path is a name cdm chose inside the output folder: a symbolic link there is replaced by the
    figure, never followed out of the folder (io.files.write_file, replace_link)."""
    from ..reproduction.papers import Diagram

    figure = draw_diagram(data, title) if isinstance(data, Diagram) else draw_panels(data, title, columns=plan.columns)
    save_figure(figure, path, _DPI, replace_link=True)


def draw_figures(figures: Sequence, paper: str, folder: Path, progress=None) -> None:
    """Each computed figure of a paper (reproduction.papers.FigurePlan) drawn into folder/figNN.png;
    `progress` is called with each file's name before it is computed."""
    for figure in figures:
        if progress:
            progress(f"{figure.file} ({figure.figure})")
        draw(figure, figure.build(), f"{figure.figure} of {paper}: {figure.caption}", folder / figure.file)
