"""The figures of `cdm reproduce`: panels and coefficient diagrams -> PNG (Agg). Computes nothing.

Each figure is drawn once: fixed margins instead of tight_layout or
bbox_inches="tight", each of which costs a second rendering pass, so that the
eleven figures of paper 000 stay within the time budget of the command.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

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


def draw_panels(panels: Sequence, title: str, columns: int = 1) -> Figure:
    """A grid of panels (cdm_cli.reproduction.papers.Panel), `columns` wide."""
    rows = math.ceil(len(panels) / columns)
    width, height = 5.6 * columns, 3.9 * rows + 0.5
    figure, axes = new_figure(rows, columns, figsize=(width, height), squeeze=False)
    for axis, panel in zip(axes.flat, panels):
        _draw_panel(axis, panel)
    figure.suptitle(title, fontsize=10)
    # Fixed margins, in inches turned into fractions: room for labels, titles and the suptitle.
    figure.subplots_adjust(left=0.65 / width, right=1 - 0.2 / width, bottom=0.5 / height, top=1 - 0.75 / height,
                           wspace=0.8 / 5.6 * columns / max(columns, 1), hspace=0.9 / 3.9)
    return figure


def panels_figure(panels: Sequence, title: str, path: Path, columns: int = 1) -> None:
    """draw_panels, saved to path as PNG: written whole or not at all."""
    save_figure(draw_panels(panels, title, columns=columns), path, _DPI)


def draw_diagram(diagram, title: str) -> Figure:
    """The coefficient diagram (Fig. 2 of paper 001) with its Ac Ap and Bc Bp contributions."""
    figure, axis = new_figure(figsize=(7.5, 6.0))
    diagram_axes(axis, diagram.coefficients, diagram.gamma, diagram.gamma_star, diagram.tau,
                  [(label, values, marker) for label, values, marker in diagram.overlays], diagram.title)
    figure.suptitle(title, fontsize=10)
    figure.subplots_adjust(left=0.15, right=0.85, bottom=0.3, top=0.88)
    return figure


def diagram_figure(diagram, title: str, path: Path) -> None:
    """draw_diagram, saved to path as PNG: written whole or not at all."""
    save_figure(draw_diagram(diagram, title), path, _DPI)


def draw(plan, data, title: str, path: Path) -> None:
    """One figure of a reproduction: a coefficient diagram, or a grid of panels."""
    from ..reproduction.papers import Diagram

    if isinstance(data, Diagram):
        diagram_figure(data, title, path)
    else:
        panels_figure(data, title, path, plan.columns)
