"""The figures of a design review, ideal beside as built: step responses, the load step, Bode and
Nyquist of the loop with the margins marked, |S| and |T|, the coefficient diagram. Each panel is
drawn by one function on the axes it is given, so that `cdm design --plot` (one canvas) and the
HTML page (one SVG per figure) show the same figures. Computes nothing.
"""

from __future__ import annotations

import io
import math
import re
from typing import TYPE_CHECKING, Any

from .figures import diagram_axes, fixed_margins, new_figure, plain_log_labels

if TYPE_CHECKING:
    from matplotlib.figure import Figure

IDEAL, ACTUAL = "-", "--"  # line styles: the ideal plant (9) solid, the drive as built dashed
LOAD_COLOR, DRIVE_COLOR = "tab:blue", "tab:orange"
NYQUIST_VIEW = 3.0  # half-width of the Nyquist view around -1: L runs to infinity at the jw-axis poles


def _units(data: dict) -> tuple[str, str]:
    """The time and frequency axis labels of the plant's units."""
    if data["plant"]["form"] == "normalized":
        return "time (normalized, w_a = 1)", "frequency (normalized, w_a = 1)"
    return "time [s]", "frequency [rad/s]"


def _loops(data: dict, curves, drive) -> list[tuple[str, Any, dict, str, Any]]:
    """(label, L(jw), robustness, style, arg L in deg) of the ideal loop and, when there is one, the
    loop as built."""
    import numpy as np

    ideal_phase = drive.phase_deg["ideal"] if drive is not None else np.degrees(np.unwrap(np.angle(curves.loop)))
    loops = [("ideal", curves.loop, data["robustness"], IDEAL, ideal_phase)]
    if drive is not None and drive.loop_actual is not None and data.get("actual"):
        loops.append(("as built", drive.loop_actual, data["actual"]["robustness"], ACTUAL, drive.phase_deg["actual"]))
    # An unstable loop has no margins to mark: its curve is drawn, named unstable, without them.
    return [
        (label if r["stable"] else f"{label} (unstable)", loop, r if r["stable"] else {}, style, arg)
        for label, loop, r, style, arg in loops
    ]


def _no_minor_ticks(*axes) -> None:
    """No minor ticks on a log frequency axis: the grid is drawn at the decades only, and each
    tick costs a few artists at draw time (a third of the review's drawing was minor ticks)."""
    from matplotlib.ticker import NullLocator

    for axis in axes:
        axis.xaxis.set_minor_locator(NullLocator())


def _number(value, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}g}"


def step_panel(axis, data: dict, curves, drive) -> None:
    """The reference step of load and drive speed: ideal (exact response) solid, as built dashed."""
    axis.plot(curves.time, curves.load, IDEAL, color=LOAD_COLOR, label="load speed, ideal")
    axis.plot(curves.time, curves.drive, IDEAL, color=DRIVE_COLOR, label="drive speed, ideal")
    actual = drive.step_actual if drive is not None else None
    if actual is not None:
        axis.plot(actual.t, actual.load, ACTUAL, color=LOAD_COLOR, label="load speed, as built")
        axis.plot(actual.t, actual.drive, ACTUAL, color=DRIVE_COLOR, label="drive speed, as built")
    axis.axhline(1.0, color="gray", linewidth=0.6)
    axis.set_xlabel(_units(data)[0])
    axis.set_ylabel("speed / reference")
    axis.set_title("reference step (Fig. 9)" + ("" if actual is not None else ", ideal plant"), fontsize=10)
    axis.legend(fontsize=7, loc="lower right")
    axis.grid(True, alpha=0.3)


def load_step_panel(axis, data: dict, drive) -> None:
    """The speeds after a step of the spec's load torque at t = 0 (reference 0)."""
    normalized = data["plant"]["form"] == "normalized"
    speed = "speed (normalized)" if normalized else "speed [rad/s]"
    drawn = False
    for where, style in (("ideal", IDEAL), ("actual", ACTUAL)):
        run = drive.load_step.get(where) if drive is not None else None
        if run is None:
            continue
        name = "ideal" if where == "ideal" else "as built"
        axis.plot(run.t, run.load, style, color=LOAD_COLOR, label=f"load speed, {name}")
        axis.plot(run.t, run.drive, style, color=DRIVE_COLOR, label=f"drive speed, {name}")
        drawn = True
    if not drawn:
        axis.text(0.5, 0.5, "unstable or not simulated: no load step", ha="center", transform=axis.transAxes)
    axis.axhline(0.0, color="gray", linewidth=0.6)
    torque = "" if drive is None else f" of {drive.load_torque:g}{'' if normalized else ' N m'}"
    axis.set_title(f"load-torque step{torque} at t = 0", fontsize=10)
    axis.set_xlabel(_units(data)[0])
    axis.set_ylabel(speed)
    if drawn:
        axis.legend(fontsize=7, loc="best")
    axis.grid(True, alpha=0.3)


def _phase_deg(phase):
    """arg L in degrees shifted by whole turns so that it starts in (-360, 0], and the indices after
    which it jumps by more than 170 deg (at the jw-axis poles and zeros of the two-mass plant)."""
    import numpy as np

    phase = np.asarray(phase, dtype=float)
    phase = phase - 360.0 * math.ceil(phase[0] / 360.0)
    return phase, np.nonzero(np.abs(np.diff(phase)) > 170.0)[0]


def canvas(figsize) -> Figure:
    """An Agg figure without axes (plots.new_figure adds a grid of subplots)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=figsize)
    FigureCanvasAgg(figure)
    return figure


def bode_panels(magnitude, phase, data: dict, curves, drive) -> None:
    """|L| in dB and arg L, ideal and as built, with the gain and phase margins marked."""
    import numpy as np

    w = curves.omega
    for label, loop, r, style, arg in _loops(data, curves, drive):
        color = "tab:blue" if style == IDEAL else "tab:red"
        angle, jumps = _phase_deg(arg)
        frequencies, broken = np.insert(w, jumps + 1, np.nan), np.insert(angle, jumps + 1, np.nan)
        magnitude.semilogx(w, 20 * np.log10(np.abs(loop)), style, color=color, label=f"|L|, {label}")
        phase.semilogx(frequencies, broken, style, color=color, label=f"arg L, {label}")
        gm, w_gm = r.get("gain_margin"), r.get("gain_margin_frequency_rad_s")
        if gm and w_gm and math.isfinite(gm):
            magnitude.annotate(
                "", xy=(w_gm, 0.0), xytext=(w_gm, -20 * math.log10(gm)), arrowprops={"arrowstyle": "->", "color": color}
            )
            magnitude.plot(
                [w_gm],
                [-20 * math.log10(gm)],
                "o",
                color=color,
                markersize=4,
                label=f"GM {label}: {20 * math.log10(gm):.3g} dB at {w_gm:.3g}",
            )
        pm, w_pm = r.get("phase_margin_deg"), r.get("phase_margin_frequency_rad_s")
        if pm is not None and w_pm:
            # PM = arg L(j w_c) + 180 deg (mod 360): the arrow rises from the -180 deg line of the crossing
            at = float(np.interp(w_pm, w, angle))
            level = at - pm
            phase.annotate(
                "", xy=(w_pm, level + pm), xytext=(w_pm, level), arrowprops={"arrowstyle": "->", "color": color}
            )
            phase.plot(
                [w_pm], [level + pm], "o", color=color, markersize=4, label=f"PM {label}: {pm:.3g} deg at {w_pm:.3g}"
            )
    magnitude.axhline(0.0, color="gray", linewidth=0.6)
    low, high = phase.get_ylim()
    low, high = max(low, -720.0), min(high, 180.0)  # a delay's phase falls without end
    phase.set_ylim(low, high)
    for level in [-180.0 - 360.0 * k for k in range(-1, 2) if low <= -180.0 - 360.0 * k <= high]:
        phase.axhline(level, color="gray", linewidth=0.6, linestyle=":")
    phase.set_yticks([t for t in range(-720, 181, 90) if low <= t <= high])
    magnitude.set_ylabel("|L| [dB]")
    phase.set_ylabel("arg L [deg]")
    phase.set_xlabel(_units(data)[1])
    magnitude.set_title("Bode plot of the loop L (35), Fig. 11", fontsize=10)
    _no_minor_ticks(magnitude, phase)
    for axis in (magnitude, phase):
        axis.grid(True, which="major", alpha=0.3)
        axis.legend(fontsize=6.5, loc="lower left")
    magnitude.set_ylim(max(magnitude.get_ylim()[0], -100.0), min(magnitude.get_ylim()[1], 100.0))


def nyquist_panel(axis, data: dict, curves, drive) -> None:
    """L(jw) for w > 0 near -1, ideal and as built, with the unit circle, the Ms circles
    |1 + L| = 1/Ms and the points of the phase and gain margins."""
    import numpy as np

    turn = np.linspace(0.0, 2 * math.pi, 181)
    axis.plot(np.cos(turn), np.sin(turn), color="gray", linewidth=0.6, linestyle=":", label="|L| = 1")
    for label, loop, r, style, _ in _loops(data, curves, drive):
        color = "tab:blue" if style == IDEAL else "tab:red"
        far = np.abs(loop + 1.0) > 4 * NYQUIST_VIEW  # where L runs off to infinity: breaks, not lines across
        shown = np.where(far, np.nan, loop)
        axis.plot(shown.real, shown.imag, style, color=color, label=f"L(jw), {label}")
        ms = r.get("ms")
        if ms is not None and math.isfinite(ms) and ms > 0:
            axis.plot(
                -1.0 + np.cos(turn) / ms,
                np.sin(turn) / ms,
                style,
                color=color,
                linewidth=0.7,
                alpha=0.7,
                label=f"Ms {label} = {ms:.3g}: |1 + L| = 1/Ms",
            )
        pm = r.get("phase_margin_deg")
        if pm is not None:
            angle = math.radians(pm - 180.0)
            axis.plot(
                [math.cos(angle)], [math.sin(angle)], "o", color=color, markersize=4, label=f"PM {label} = {pm:.3g} deg"
            )
        gm = r.get("gain_margin")
        if gm and math.isfinite(gm):
            axis.plot([-1.0 / gm], [0.0], "s", color=color, markersize=4, label=f"GM {label} = {gm:.3g}: L = -1/GM")
    axis.plot([-1.0], [0.0], "+", color="black", markersize=10, markeredgewidth=1.5, label="-1")
    axis.axhline(0.0, color="gray", linewidth=0.5)
    axis.axvline(0.0, color="gray", linewidth=0.5)
    axis.set_xlim(-1.0 - NYQUIST_VIEW, -1.0 + NYQUIST_VIEW)
    axis.set_ylim(-NYQUIST_VIEW, NYQUIST_VIEW)
    axis.set_aspect("equal", adjustable="box")
    axis.set_xlabel("Re L")
    axis.set_ylabel("Im L")
    axis.set_title("Nyquist plot of L near -1 (w > 0)", fontsize=10)
    axis.legend(fontsize=6.5, loc="upper left", framealpha=0.85)
    axis.grid(True, alpha=0.3)


def sensitivity_panel(axis, data: dict, curves, drive) -> None:
    """|S| and |T| of the loop (36), ideal and as built, with Ms and Mt."""
    import numpy as np

    for label, loop, r, style, _ in _loops(data, curves, drive):
        axis.semilogx(
            curves.omega,
            20 * np.log10(np.abs(1 / (1 + loop))),
            style,
            color="tab:green",
            label=f"|S|, {label}: Ms = {_number(r.get('ms'))}",
        )
        axis.semilogx(
            curves.omega,
            20 * np.log10(np.abs(loop / (1 + loop))),
            style,
            color="tab:purple",
            label=f"|T|, {label}: Mt = {_number(r.get('mt'))}",
        )
    axis.axhline(0.0, color="gray", linewidth=0.6)
    axis.set_xlabel(_units(data)[1])
    axis.set_ylabel("magnitude [dB]")
    axis.set_title("sensitivity S and T (36), Fig. 12", fontsize=10)
    _no_minor_ticks(axis)
    axis.legend(fontsize=7, loc="lower left")
    axis.grid(True, which="major", alpha=0.3)
    low, high = axis.get_ylim()
    axis.set_ylim(max(low, -60.0), min(high, 40.0))


def diagram_panel(axis, data: dict, curves) -> None:
    diagram_axes(
        axis,
        curves.closed_loop,
        data["gamma"],
        curves.gamma_star,
        data["tau"]["value"],
        [
            ("Ac Ap (plant x controller denominators)", curves.ac_ap, "s"),
            ("Bc Bp (controller x plant numerators)", curves.bc_bp, "^"),
        ],
        "coefficient diagram of (19), normalized",
    )


def design_title(data: dict) -> str:
    name = data.get("name")
    return f"{data['controller']} design{': ' + name if name else ''} (q = {data['plant']['q']:.4g})"


def draw_design(curves, data: dict, drive=None) -> Figure:
    """`cdm design --plot`: the review's figures on one canvas, ideal solid and as built dashed."""
    figure = canvas((12, 14))
    grid = figure.add_gridspec(4, 2, height_ratios=[1, 0.62, 0.62, 1.15])
    step = figure.add_subplot(grid[0, 0])
    load = figure.add_subplot(grid[0, 1])
    magnitude = figure.add_subplot(grid[1, 0])
    phase = figure.add_subplot(grid[2, 0], sharex=magnitude)
    nyquist = figure.add_subplot(grid[1:3, 1])
    sensitivity = figure.add_subplot(grid[3, 0])
    diagram = figure.add_subplot(grid[3, 1])
    figure.suptitle(
        design_title(data)
        + ("" if drive is None or drive.loop_actual is None else ": ideal plant solid, drive as built dashed")
    )
    step_panel(step, data, curves, drive)
    load_step_panel(load, data, drive)
    bode_panels(magnitude, phase, data, curves, drive)
    nyquist_panel(nyquist, data, curves, drive)
    sensitivity_panel(sensitivity, data, curves, drive)
    diagram_panel(diagram, data, curves)
    # Room for tick and axis labels, the twin axis of the diagram, its legend beneath it and the
    # Nyquist legend beside it.
    fixed_margins(figure, left=0.8, right=1.05, bottom=1.35, top=0.8, wspace=1.0, hspace=0.8)
    return figure


# -- the figures of the HTML page -------------------------------------------------------------
def review_figures(data: dict, curves, drive) -> list[tuple[str, str, Figure]]:
    """(key, caption, figure) of each figure of the design review, in the page's order."""
    figures = []
    figure, axis = new_figure(figsize=(7.0, 3.6))
    step_panel(axis, data, curves, drive)
    fixed_margins(figure, left=0.7, right=0.2, bottom=0.55, top=0.35)
    figures.append(
        ("step", "Reference step of load and drive speed, ideal plant solid, drive as built dashed.", figure)
    )
    figure, axis = new_figure(figsize=(7.0, 3.6))
    load_step_panel(axis, data, drive)
    fixed_margins(figure, left=0.7, right=0.2, bottom=0.55, top=0.35)
    figures.append(("load-step", "Load and drive speed after a load-torque step, reference held at 0.", figure))
    figure, (magnitude, phase) = new_figure(2, 1, figsize=(7.0, 5.4), sharex=True)
    bode_panels(magnitude, phase, data, curves, drive)
    fixed_margins(figure, left=0.75, right=0.2, bottom=0.55, top=0.35, hspace=0.2)
    figures.append(("bode", "Bode plot of the loop L with the gain and phase margins marked.", figure))
    figure, axis = new_figure(figsize=(7.0, 4.2))
    nyquist_panel(axis, data, curves, drive)
    fixed_margins(figure, left=0.7, right=0.2, bottom=0.55, top=0.35)
    figures.append(("nyquist", "Nyquist plot of the loop L near -1 with the margins and the Ms circles.", figure))
    figure, axis = new_figure(figsize=(7.0, 3.4))
    sensitivity_panel(axis, data, curves, drive)
    fixed_margins(figure, left=0.7, right=0.2, bottom=0.55, top=0.35)
    figures.append(("sensitivity", "Magnitude of the sensitivity S and the complementary sensitivity T.", figure))
    figure, axis = new_figure(figsize=(7.0, 5.0))
    diagram_panel(axis, data, curves)
    fixed_margins(figure, left=0.75, right=0.85, bottom=1.3, top=0.35)
    figures.append(("diagram", "Coefficient diagram of the closed-loop polynomial (paper 001, Fig. 2).", figure))
    return figures


_ID = re.compile(r'\bid="([^"]+)"')
_DROPPED = re.compile(r"<\?xml[^>]*\?>|<!DOCTYPE[^>]*>|<metadata>.*?</metadata>", re.S)


def figure_svg(figure: Figure, key: str, title: str) -> str:
    """The figure as inline SVG markup for an HTML page: its words as <text> in the page's sans-serif
    (selectable and searchable, half the size of glyph paths and a quarter faster to write; no font
    is embedded or fetched), no XML prologue or metadata, every id prefixed with `key` (the page
    holds several figures, and matplotlib's ids repeat), and an accessible name: role="img",
    aria-label and a <title>."""
    from html import escape

    import matplotlib

    plain_log_labels(figure)
    buffer = io.StringIO()
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": key}):
        figure.savefig(buffer, format="svg", metadata={"Date": None})
    text = _DROPPED.sub("", buffer.getvalue()).strip()
    ids = set(_ID.findall(text))
    if ids:
        names = "|".join(re.escape(i) for i in sorted(ids, key=len, reverse=True))
        text = re.sub(rf'(\bid="|#)({names})(?=["),])', lambda m: f"{m.group(1)}{key}-{m.group(2)}", text)
    label = escape(title, quote=True)
    return (
        text.replace("<svg ", f'<svg role="img" aria-label="{label}" ', 1).replace(">", f"><title>{label}</title>", 1)
        if text.startswith("<svg")
        else text
    )


def svg_markup(figures: list[tuple[str, str, Figure]]) -> list[tuple[str, str, str]]:
    """(key, caption, inline SVG) of each (key, caption, figure)."""
    return [(key, caption, figure_svg(figure, key, caption)) for key, caption, figure in figures]
