"""Results -> matplotlib figures (Agg backend), saved as PNG or SVG. Computes nothing."""

from __future__ import annotations

import functools
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import SpecError
from ..io.files import check_output, write_file

if TYPE_CHECKING:
    import numpy as np
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

PICTURE_SUFFIXES = (".png", ".svg")


def check_picture_path(path: Path) -> None:
    """Refuse a picture path before any work is done: wrong suffix, missing or read-only folder."""
    if path.suffix.lower() not in PICTURE_SUFFIXES:
        raise SpecError(f"{path}: a picture must end in .png or .svg")
    check_output(path)


DPI = 130

PLAIN_RANGE = (1e-3, 1e5)  # log-axis labels in this range are plain numbers; 10ⁿ outside it
_SUPERSCRIPTS = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079")


def new_figure(nrows: int = 1, ncols: int = 1, *, figsize, **kwargs):
    """A bare Agg figure and its subplots (the arguments of Figure.subplots).

    No pyplot: its import costs twice that of matplotlib.figure, and its global
    registry of figures is of no use to a command. Nothing needs closing."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=figsize)
    FigureCanvasAgg(figure)
    return figure, figure.subplots(nrows, ncols, **kwargs)


def literal_texts(figure) -> None:
    """Show every text of the figure as written, line by line printable (report.encode.one_line).

    No text of ours is mathtext, while a spec's name or a file name in a title may hold `$`: parsed,
    `a $\\frac{$` raised a ValueError, and `$x^2$` would be drawn as a formula instead of the name.
    A byte of a file name that is not UTF-8 (a lone surrogate) made the font raise a TypeError, and
    a control character has no glyph."""
    from matplotlib.text import Text

    from ..report.encode import one_line

    for text in figure.findobj(Text):
        text.set_parse_math(False)
        shown = text.get_text()
        if not shown.replace("\n", "").isprintable():
            text.set_text("\n".join(one_line(line) for line in shown.split("\n")))


def fixed_margins(
    figure, *, left: float, right: float, bottom: float, top: float, wspace: float = 0.0, hspace: float = 0.0
) -> None:
    """Place the subplot grid with margins and gaps in inches, whatever the figure size.

    A fixed layout costs nothing at draw time; tight_layout measures every text
    once more, and leaves a placeholder engine behind that makes savefig lay the
    figure out and measure it a third time."""
    plain_log_labels(figure)  # the labels the margins were chosen for
    literal_texts(figure)
    width, height = figure.get_size_inches()
    rows, columns = figure.axes[0].get_subplotspec().get_gridspec().get_geometry()
    axes_width = (width - left - right - (columns - 1) * wspace) / columns
    axes_height = (height - bottom - top - (rows - 1) * hspace) / rows
    figure.subplots_adjust(
        left=left / width,
        right=1 - right / width,
        bottom=bottom / height,
        top=1 - top / height,
        wspace=wspace / axes_width,
        hspace=hspace / axes_height,
    )


def fit_layout(figure) -> None:
    """tight_layout for the figures whose margins depend on their data, without the engine it
    leaves behind (with one, savefig would lay out and measure every text again)."""
    plain_log_labels(figure)  # measure the labels that will be drawn
    literal_texts(figure)
    figure.tight_layout()
    figure.set_layout_engine(None)


@functools.cache
def _plain_log_formatter_class():
    """LogFormatterSciNotation's labels (10^n, and k x 10^n where few decades are shown) as plain
    Unicode text. Mathtext labels cost a parser and a parse per label: about 0.1 s of the design
    picture. Defined on first use, so that importing this module does not import matplotlib."""
    import matplotlib as mpl
    from matplotlib.ticker import LogFormatter

    class PlainLogFormatter(LogFormatter):
        def __call__(self, x, pos=None):
            if x <= 0:
                return ""
            fx = math.log10(x)
            decade = abs(fx - round(fx)) < 1e-10
            exponent = round(fx) if decade else math.floor(fx)
            coefficient = 10.0 ** (fx - exponent)
            # The ticks LogFormatterSciNotation labels: set_locs chose _sublabels from the view.
            if self.labelOnlyBase and not decade:
                return ""
            if self._sublabels is not None and round(coefficient) not in self._sublabels:
                return ""
            if abs(fx) < mpl.rcParams["axes.formatter.min_exponent"] or PLAIN_RANGE[0] <= x < PLAIN_RANGE[1]:
                return f"{x:.6g}"  # plain numbers where they are short: 0.01, 2, 300, 1.05
            power = "10" + str(exponent).translate(_SUPERSCRIPTS)
            if decade:
                return power
            if abs(coefficient - round(coefficient)) < 1e-10:
                coefficient = round(coefficient)
            return f"{coefficient:g}\u2009\u00d7\u2009{power}"

    return PlainLogFormatter


def plain_log_labels(figure) -> None:
    """Swap matplotlib's default formatters of every base-10 log axis for plain-text ones with
    the same settings (idempotent)."""
    from matplotlib.ticker import LogFormatterSciNotation

    plain = _plain_log_formatter_class()
    for axes in figure.axes:
        for axis in (axes.xaxis, axes.yaxis):
            if axis.get_scale() != "log" or getattr(axis.get_transform(), "base", None) != 10:
                continue
            for old, setter in (
                (axis.get_major_formatter(), axis.set_major_formatter),
                (axis.get_minor_formatter(), axis.set_minor_formatter),
            ):
                if isinstance(old, LogFormatterSciNotation):
                    setter(plain(10.0, labelOnlyBase=old.labelOnlyBase, minor_thresholds=old.minor_thresholds))


def peak_axis(axis, values, label: str, color: str) -> None:
    """An axis for Ms or Mt (>= 1): logarithmic where the values span more than a decade, else
    linear, and labelled in plain numbers either way (no 1.05 x 10⁰, no offset)."""
    import numpy as np

    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite) & (finite > 0)]
    if finite.size and finite.max() / finite.min() > 10.0:
        axis.set_yscale("log")
    else:
        axis.ticklabel_format(axis="y", style="plain", useOffset=False)
    axis.set_ylabel(label, color=color)


def combined_legend(axis, *others, **settings) -> None:
    """One legend on `axis` for its lines and those of its twin axes, so that none is left out."""
    handles, labels = axis.get_legend_handles_labels()
    for other in others:
        more = other.get_legend_handles_labels()
        handles, labels = handles + more[0], labels + more[1]
    axis.legend(handles, labels, **settings)


def save_figure(figure, path: Path, dpi: int = DPI, *, replace_link: bool = False) -> None:
    """Draw the laid-out figure once, in memory, and write it whole or not at all (files.write_file).

    The margins are set before (fixed_margins or fit_layout): no bbox_inches="tight", which
    would draw the figure twice."""
    plain_log_labels(figure)
    literal_texts(figure)
    buffer = io.BytesIO()
    kind = path.suffix.lower()[1:]
    # zlib level 1 instead of 6: the same pixels, in 40 % of the encoding time, for a file about 12 % larger.
    extra = {"pil_kwargs": {"compress_level": 1}} if kind == "png" else {}
    figure.savefig(buffer, format=kind, dpi=dpi, **extra)
    write_file(path, buffer.getvalue(), replace_link=replace_link)


# How a requirement's limit is drawn: (colour, line style, width, label with the limit).
_LIMIT_LINES = {
    "phase_margin_min_deg": ("tab:red", "--", 1, "required phase margin >= {:g} deg"),
    "ms_max": ("tab:purple", ":", 1.2, "required Ms <= {:g}"),
}


def requirement_line(axis: Axes, limits: dict, name: str, vertical: bool = False) -> float | None:
    """The spec's limit `name` (phase_margin_min_deg or ms_max, from the JSON's `requirements`) as a
    line across the axis (vertical: at that abscissa), labelled for the legend; the limit, or None
    where the spec states none."""
    if name not in limits:
        return None
    color, style, width, label = _LIMIT_LINES[name]
    line = axis.axvline if vertical else axis.axhline
    line(limits[name], color=color, linestyle=style, linewidth=width, label=label.format(limits[name]))
    limit: float = limits[name]
    return limit


def draw_sweep(columns: dict, meta: dict, x_name: str, x_label: str) -> Figure:
    """Fig. 8 (tau1, tau2 with the limits), Fig. 14 (gains) and the robustness, against x."""
    import numpy as np

    x = np.asarray(columns[x_name], dtype=float)
    feasible = np.asarray(columns["feasible"], dtype=bool)
    figure, (ax_tau, ax_gain, ax_pm) = new_figure(3, 1, figsize=(8, 10), sharex=True)
    figure.suptitle(f"Nominal m-IPD design, gamma = {meta['gamma']}")

    ax_tau.plot(x, columns["tau1"], label="tau1 (32)")
    ax_tau.plot(x, columns["tau2"], label="tau2 (32), used")
    for value, name, style in ((meta["tau_max"], "tau_max (30)", "--"), (meta["tau_min"], "tau_min (31)", ":")):
        if np.isfinite(value):
            ax_tau.axhline(value, color="gray", linestyle=style, label=name)
    ax_tau.set_ylabel("time constant tau (normalized)")
    ax_tau.set_title("time constants (Fig. 8)", fontsize=10)

    for name in ("Kp", "Ki", "Kd", "Td"):
        ax_gain.plot(x, columns[name], label=f"{name}*")
    ax_gain.axhline(0.0, color="black", linewidth=0.6)
    ax_gain.set_ylabel("normalized gain")
    ax_gain.set_title("m-IPD gains (Fig. 14)", fontsize=10)

    ax_pm.plot(x, columns["phase_margin_deg"], color="tab:blue", label="phase margin")
    ax_pm.set_ylabel("phase margin [deg]", color="tab:blue")
    ax_ms = ax_pm.twinx()
    ax_ms.plot(x, columns["ms"], color="tab:red", label="Ms = max|S|")
    as_built = "as_built_phase_margin_deg" in columns
    if as_built:  # a spec's drive as built: each design on it, beside the ideal plant
        ax_pm.plot(
            x,
            columns["as_built_phase_margin_deg"],
            color="tab:blue",
            linestyle="--",
            label="phase margin, drive as built",
        )
        ax_ms.plot(x, columns["as_built_ms"], color="tab:red", linestyle="--", label="Ms, drive as built")
    limits = meta.get("requirements") or {}  # the spec's, which the rows are checked against
    requirement_line(ax_pm, limits, "phase_margin_min_deg")
    ms_limit = requirement_line(ax_ms, limits, "ms_max")
    every_ms = list(columns["ms"]) + (list(columns["as_built_ms"]) if as_built else [])
    peak_axis(ax_ms, every_ms + ([] if ms_limit is None else [ms_limit]), "Ms", "tab:red")
    _mark_sweep_misses(ax_pm, x, feasible, columns, meta)
    ax_pm.set_title(
        "robustness of the loop (35)" + (": ideal plant (solid), drive as built (dashed)" if as_built else ""),
        fontsize=10,
    )
    ax_pm.set_xlabel(x_label)

    for axis in (ax_tau, ax_gain, ax_pm):
        axis.grid(True, alpha=0.3)
        if not feasible.all():
            axis.fill_between(
                x,
                0,
                1,
                where=~feasible,
                transform=axis.get_xaxis_transform(),
                color="gray",
                alpha=0.15,
                label="infeasible" if axis is ax_tau else None,
            )
    if x_name == "q" and x.min() <= meta["q_bound"] <= x.max():
        for axis in (ax_tau, ax_gain, ax_pm):
            axis.axvline(meta["q_bound"], color="black", linestyle="--", linewidth=0.8)
        ax_tau.annotate(
            f"bound (34): q = {meta['q_bound']:.3g}",
            (meta["q_bound"], 0.04),
            xycoords=("data", "axes fraction"),
            xytext=(4, 0),
            textcoords="offset points",
            fontsize=8,
            va="bottom",
        )
    ax_tau.legend(fontsize=8, loc="center right")
    ax_gain.legend(fontsize=8, loc="best")
    combined_legend(ax_pm, ax_ms, fontsize=8, loc="upper right")
    fit_layout(figure)
    return figure


def _mark_sweep_misses(axis: Axes, x: np.ndarray, feasible: np.ndarray, columns: dict, meta: dict) -> None:
    """The rows with a design that miss the spec (the `met` column), as marks along the foot of the
    robustness axis; rows without a design are shaded already."""
    import numpy as np

    if "met" not in columns:
        return
    missed = feasible & ~np.asarray(columns["met"], dtype=bool)
    if missed.any():
        axis.plot(
            x[missed],
            np.full(int(missed.sum()), 0.03),
            "x",
            color="black",
            transform=axis.get_xaxis_transform(),
            label="misses the spec" if meta.get("target") or meta.get("requirements") else "unstable or degenerate",
        )


def sweep_figure(columns: dict, meta: dict, x_name: str, x_label: str, path: Path) -> None:
    """draw_sweep, saved to path (.png or .svg): written whole or not at all."""
    save_figure(draw_sweep(columns, meta, x_name, x_label), path)


def diagram_axes(axis, coefficients, gamma, gamma_star, tau, overlays=None, title="coefficient diagram"):
    """The coefficient diagram (Fig. 2 of paper 001) on one axis, in the CDM convention:
    the order i on the abscissa with the highest power on the left, the a_i on the
    left log scale, gamma_i, gamma_i* and the tau line (1 at i = 0 to tau at i = 1)
    on the right log scale."""
    import numpy as np

    a = np.asarray(coefficients, dtype=float)[::-1]  # a_0 .. a_n
    order = np.arange(a.size)
    axis.semilogy(order, np.abs(a), "o-", color="black", label="a_i of P")
    for label, values, marker in overlays or []:
        values = np.asarray(values, dtype=float)[::-1]
        index = np.arange(values.size)
        shown = values != 0
        axis.semilogy(index[shown], np.abs(values[shown]), marker, linestyle="--", fillstyle="none", label=label)
        negative = shown & (values < 0)
        if negative.any():
            axis.semilogy(
                index[negative],
                np.abs(values[negative]),
                "x",
                color="red",
                markersize=9,
                label="negative (|value| shown)",
            )
    axis.set_xlim(a.size - 0.5, -0.5)
    axis.set_xticks(order)
    axis.set_xlabel("i (power of s)")
    axis.set_ylabel("coefficient a_i")
    axis.grid(True, which="both", alpha=0.3)
    right = axis.twinx()
    ratio_index = np.arange(1, len(gamma) + 1)
    right.semilogy(ratio_index, gamma, "s-", color="tab:blue", label="gamma_i")
    right.semilogy(ratio_index, gamma_star, "v:", color="tab:orange", label="gamma_i* (stability limit)")
    right.semilogy([0, 1], [1.0, tau], "-", color="tab:green", label=f"tau = {tau:.4g}")
    right.set_ylabel("gamma_i, gamma_i*, tau")
    combined_legend(axis, right, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    axis.set_title(title, fontsize=10)


def draw_diagram(coefficients, gamma, gamma_star, tau, overlays=None, title="coefficient diagram") -> Figure:
    """The coefficient diagram alone (`cdm diagram --plot`); overlays as in diagram_axes."""
    figure, axis = new_figure(figsize=(7, 5))
    diagram_axes(axis, coefficients, gamma, gamma_star, tau, overlays, title)
    fit_layout(figure)
    return figure


def diagram_figure(
    coefficients, gamma, gamma_star, tau, path: Path, overlays=None, title="coefficient diagram"
) -> None:
    """draw_diagram, saved to path (.png or .svg): written whole or not at all."""
    save_figure(draw_diagram(coefficients, gamma, gamma_star, tau, overlays=overlays, title=title), path)


def _frequency_axes(
    bode, closed, w, loop, bode_title: str, closed_title: str, frequency_label: str = "frequency [rad/s]"
) -> None:
    """|L| with its phase (wrapped into [-360, 0): the jw-axis poles and zeros make it jump by
    180 deg) on one axis, and |S|, |T| on the other."""
    import numpy as np

    bode.semilogx(w, 20 * np.log10(np.abs(loop)), label="|L|")
    bode.axhline(0.0, color="gray", linewidth=0.6)
    bode.set_ylabel("|L| [dB]")
    bode.set_xlabel(frequency_label)
    phase = bode.twinx()
    phase.semilogx(w, np.degrees(np.angle(loop)) % 360.0 - 360.0, color="tab:orange")
    phase.axhline(-180.0, color="tab:orange", linewidth=0.6, linestyle=":")
    phase.set_ylabel("phase of L [deg]", color="tab:orange")
    bode.set_title(bode_title, fontsize=10)
    bode.grid(True, which="both", alpha=0.3)
    closed.semilogx(w, 20 * np.log10(np.abs(loop / (1 + loop))), label="|T|")
    closed.semilogx(w, 20 * np.log10(np.abs(1 / (1 + loop))), label="|S|")
    closed.axhline(0.0, color="gray", linewidth=0.6)
    closed.set_xlabel(frequency_label)
    closed.set_ylabel("magnitude [dB]")
    closed.set_title(closed_title, fontsize=10)
    closed.legend(fontsize=8)
    closed.grid(True, which="both", alpha=0.3)


def draw_design(curves, data: dict, drive=None) -> Figure:
    """Step responses and the load step (Fig. 9), Bode and Nyquist plots of L with the margins,
    |S| and |T| (Figs. 11, 12) and the coefficient diagram, ideal plant and drive as built
    (plots.review.draw_design: the figures of the HTML page on one canvas)."""
    from .review import draw_design as draw

    return draw(curves, data, drive)


def design_figure(curves, drive, data: dict, path: Path) -> None:
    """draw_design, saved to path (.png or .svg): written whole or not at all."""
    save_figure(draw_design(curves, data, drive), path)


def draw_responses(curves: list, title: str, time_label: str = "time (tau = 1)") -> Figure:
    """Overlaid step responses, one curve per (label, t, y)."""
    figure, axis = new_figure(figsize=(8, 5))
    for label, t, y in curves:
        axis.plot(t, y, label=label)
    axis.axhline(1.0, color="gray", linewidth=0.6)
    axis.set_xlabel(time_label)
    axis.set_ylabel("step response")
    axis.set_title(title, fontsize=10)
    axis.legend(fontsize=8, ncol=2)
    axis.grid(True, alpha=0.3)
    fit_layout(figure)
    return figure


def responses_figure(curves: list, title: str, path: Path, time_label: str = "time (tau = 1)") -> None:
    """draw_responses, saved to path (.png or .svg): written whole or not at all."""
    save_figure(draw_responses(curves, title, time_label=time_label), path)


def draw_gamma1(rows: list[dict], curves: list) -> Figure:
    """Fig. 2 of paper 000: (a) the smallest non-overshooting gamma_1 per order, (b) the responses."""
    figure, (left, right) = new_figure(1, 2, figsize=(12, 4.8))
    left.plot([r["order"] for r in rows], [r["gamma1"] for r in rows], "o-")
    left.axhline(2.5, color="gray", linestyle="--", linewidth=0.8, label="2.5 (eq. 7)")
    left.set_xlabel("order n")
    left.set_ylabel("smallest gamma_1 without overshoot")
    left.set_title("(a) gamma_1, the others 2 (Fig. 2a)", fontsize=10)
    left.legend(fontsize=8)
    left.grid(True, alpha=0.3)
    for label, t, y in curves:
        right.plot(t, y, label=label)
    right.axhline(1.0, color="gray", linewidth=0.6)
    right.set_xlabel("time (tau = 1)")
    right.set_ylabel("step response")
    right.set_title("(b) step responses at those gamma_1 (Fig. 2b)", fontsize=10)
    right.legend(fontsize=8, ncol=2)
    right.grid(True, alpha=0.3)
    fit_layout(figure)
    return figure


def gamma1_figure(rows: list[dict], curves: list, path: Path) -> None:
    """draw_gamma1, saved to path (.png or .svg): written whole or not at all."""
    save_figure(draw_gamma1(rows, curves), path)


def draw_sensitivity(omega, magnitudes, gamma) -> Figure:
    """Fig. 1 of paper 000: |S_gamma_i(jw)| against w."""
    figure, axis = new_figure(figsize=(8, 5))
    for i, magnitude in enumerate(magnitudes, start=1):
        axis.loglog(omega, magnitude, label=f"|S_gamma{i}|")
    axis.set_xlabel("frequency w (tau = 1) [rad/s]")
    axis.set_ylabel("|S_gamma_i(jw)|")
    axis.set_title(f"sensitivity to the ratios (eq. 6), gamma = {list(gamma)}", fontsize=10)
    axis.legend(fontsize=8)
    axis.grid(True, which="both", alpha=0.3)
    fit_layout(figure)
    return figure


def sensitivity_figure(omega, magnitudes, gamma, path: Path) -> None:
    """draw_sensitivity, saved to path (.png or .svg): written whole or not at all."""
    save_figure(draw_sensitivity(omega, magnitudes, gamma), path)


def draw_trade_off(trade, best_tau: float, objective: str, normalized: bool = False) -> Figure:
    """Phase margin, Ms and load rise time against the free tau (`cdm tune --plot`); on a drive as
    built its curves (solid) beside the ideal loop's (grey), the feasible points marked on the
    loop that was searched."""
    import numpy as np

    figure, (top, bottom) = new_figure(2, 1, figsize=(8, 7), sharex=True)
    feasible = np.asarray(trade.feasible, dtype=bool)
    searched = trade.searched
    actual = trade.actual is not None
    ideal_label = "ideal loop (35)" if actual else "all scanned"
    top.plot(trade.tau, trade.phase_margin_deg, ".", markersize=3, color="gray", label=ideal_label)
    if actual:
        top.plot(trade.tau, searched.phase_margin_deg, ".", markersize=3, color="tab:orange", label="drive as built")
    top.plot(
        trade.tau[feasible],
        searched.phase_margin_deg[feasible],
        ".",
        markersize=4,
        color="tab:blue",
        label="meets the constraints" + (" (as built)" if actual else ""),
    )
    top.set_ylabel("phase margin [deg]")
    ms = top.twinx()
    ms.plot(
        trade.tau,
        trade.ms,
        "-",
        color="tab:red",
        linewidth=0.8,
        alpha=0.5 if actual else 1.0,
        label="Ms, ideal" if actual else "Ms",
    )
    if actual:
        ms.plot(trade.tau, searched.ms, "-", color="tab:red", linewidth=1.2, label="Ms, as built")
    peak_axis(ms, list(trade.ms) + (list(searched.ms) if actual else []), "Ms", "tab:red")
    bottom.plot(trade.tau, trade.load_rise_time_s, ".", markersize=3, color="gray", label=ideal_label)
    if actual:
        bottom.plot(trade.tau, searched.load_rise_time_s, ".", markersize=3, color="tab:orange", label="drive as built")
    bottom.plot(
        trade.tau[feasible],
        searched.load_rise_time_s[feasible],
        ".",
        markersize=4,
        color="tab:blue",
        label="meets the constraints" + (" (as built)" if actual else ""),
    )
    bottom.set_ylabel("load rise time (normalized)" if normalized else "load rise time [s]")
    bottom.set_xlabel("time constant tau (normalized), gamma_4 from (28)")
    for axis in (top, bottom):
        axis.axvline(best_tau, color="black", linestyle="--", linewidth=0.8, label=f"chosen tau = {best_tau:.4g}")
        axis.grid(True, alpha=0.3)
    bottom.legend(fontsize=8, loc="best")
    top.set_title(f"trade-off over tau; chosen tau = {best_tau:.4g} (objective {objective})", fontsize=10)
    combined_legend(top, ms, fontsize=8, loc="best")
    fit_layout(figure)
    return figure


def trade_off_figure(trade, best_tau: float, objective: str, path: Path, normalized: bool = False) -> None:
    """draw_trade_off, saved to path (.png or .svg): written whole or not at all."""
    save_figure(draw_trade_off(trade, best_tau, objective, normalized=normalized), path)


def draw_loop(data: dict, step) -> Figure:
    """`cdm loop --plot`: the coefficient diagram with the Ac Ap and Bc Bp contributions, the Bode
    plots of L, S and T, and the reference step response."""
    import numpy as np

    figure, axes = new_figure(2, 2, figsize=(12, 9))
    diagram, bode, sens, response = axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]
    figure.suptitle(f"loop{': ' + data['name'] if data.get('name') else ''}")
    diagram_axes(
        diagram,
        data["coefficients"],
        data["gamma"],
        data["gamma_star"],
        data["tau"],
        [("Ac Ap", data["ac_ap"], "s"), ("Bc Bp", data["bc_bp"], "^")],
        "coefficient diagram of P",
    )
    # The geometric mean of the root magnitudes, exact from the end coefficients (roots may be unlisted).
    ends = np.trim_zeros(np.asarray(data["coefficients"], dtype=float))
    centre = float(abs(ends[-1] / ends[0]) ** (1.0 / (ends.size - 1))) if ends.size > 1 else 1.0
    w = np.geomspace(centre * 1e-3, centre * 1e3, 2000)
    loop = np.polyval(data["bc_bp"], 1j * w) / np.polyval(data["ac_ap"], 1j * w)
    _frequency_axes(
        bode,
        sens,
        w,
        loop,
        "loop L = Bc Bp / (Ac Ap)",
        f"S and T: Ms = {data['robustness']['ms']:.3g}, Mt = {data['robustness']['mt']:.3g}",
    )
    if step is not None:
        response.plot(*step)
        response.axhline(1.0, color="gray", linewidth=0.6)
    else:
        response.text(0.5, 0.5, "unstable: no step response", ha="center", transform=response.transAxes)
    response.set_xlabel("time [s]")
    response.set_ylabel("y / r")
    response.set_title("reference step response Ba Bp / P", fontsize=10)
    response.grid(True, alpha=0.3)
    fit_layout(figure)
    return figure


def loop_figure(data: dict, step, path: Path) -> None:
    """draw_loop, saved to path (.png or .svg): written whole or not at all."""
    save_figure(draw_loop(data, step), path)


def draw_loop_variation(curves: list, outputs: Sequence[str], parameter: str, unstable: Sequence[str] = ()) -> Figure:
    """`cdm vary LOOPSPEC --plot`: the reference step of every output and the control effort, one curve
    per value of the parameter. curves: (label, t, {output: y}, u)."""
    figure, axes = new_figure(1, len(outputs) + 1, figsize=(5.5 * (len(outputs) + 1), 4.5), squeeze=False)
    axes = axes[0]
    if unstable:
        figure.suptitle(f"unstable, not drawn: {', '.join(unstable)}", color="tab:red", fontsize=10)
    for label, t, ys, u in curves:
        for axis, name in zip(axes, outputs):
            axis.plot(t, ys[name], label=label)
        axes[-1].plot(t, u, label=label)
    for axis, name in zip(axes, list(outputs) + ["u"]):
        axis.set_xlabel("time")
        axis.set_title(f"{name} for a unit reference step, {parameter} varied", fontsize=10)
        axis.grid(True, alpha=0.3)
    if curves:  # every loop unstable: nothing drawn, and no legend to give
        axes[-1].legend(fontsize=8)
    fit_layout(figure)
    return figure


def loop_variation_figure(
    curves: list, outputs: Sequence[str], parameter: str, path: Path, unstable: Sequence[str] = ()
) -> None:
    """draw_loop_variation, saved to path (.png or .svg): written whole or not at all."""
    save_figure(draw_loop_variation(curves, outputs, parameter, unstable=unstable), path)
