"""Figures of `cdm simulate`: speeds and torques against time. Computes nothing."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from .figures import fit_layout, new_figure, requirement_line

# Bound under this module's own name, so that a test can capture the figure here (tests/test_cli_drive.py).
from .figures import save_figure as _save

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _zoom_window(data: dict) -> tuple[float, float] | None:
    """From just before the load step to 1.5 times the slower recovery after it (None without one)."""
    at = data["scenario"]["load_at_s"]
    if at is None:
        return None
    recoveries = [
        m["disturbance"][o]["recovery_time_s"]
        for m in [data["metrics"]] + ([data["baseline"]["metrics"]] if "baseline" in data else [])
        if "disturbance" in m
        for o in ("load", "drive")
    ]
    finite = [r for r in recoveries if r is not None and r > 0]
    end = data["trace"]["t"][-1]
    span = 1.5 * max(finite) if finite else 0.25 * (end - at)
    return at - 0.08 * span, min(at + span, end)


def _zoom_panel(axis, data: dict, runs: list, window: tuple[float, float]) -> None:
    """The speeds around the load step, on a scale of their own: at a reference of 100 rad/s the
    reaction to the load is a dip of a few rad/s, invisible on the full panel."""
    import numpy as np

    t = np.asarray(data["trace"]["t"])
    inside = (t >= window[0]) & (t <= window[1])
    axis.plot(t[inside], np.asarray(data["trace"]["reference"])[inside], color="gray", linewidth=0.8, label="reference")
    for (label, trace, style), colors in zip(runs, (("tab:blue", "tab:orange"), ("tab:green", "tab:red"))):
        axis.plot(
            t[inside], np.asarray(trace["load_speed"])[inside], style, color=colors[0], label=f"{label}: load speed"
        )
        axis.plot(
            t[inside],
            np.asarray(trace["motor_speed"])[inside],
            style,
            color=colors[1],
            linewidth=0.9,
            label=f"{label}: motor speed",
        )
    axis.axvline(data["scenario"]["load_at_s"], color="gray", linestyle=":", linewidth=0.8)
    axis.set_xlim(*window)
    normalized = data["plant"].get("time_unit") == "normalized"
    torque, time = ("", "") if normalized else (" N m", " s")
    axis.set_title(
        f"zoom on the load step of {data['scenario']['load_torque']:g}{torque} "
        f"at {data['scenario']['load_at_s']:.4g}{time}",
        fontsize=10,
    )
    axis.ticklabel_format(axis="y", style="plain", useOffset=False)
    axis.set_ylabel("speed (normalized)" if normalized else "speed [rad/s]")
    axis.set_xlabel("time (normalized)" if normalized else "time [s]")
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize=7, loc="best")


def draw_simulation(data: dict) -> Figure:
    """Speeds and torques of the m-IPD run, the PI baseline's dashed beside them, and a zoom on the
    speeds after the load step."""
    window = _zoom_window(data)
    if window is None:
        figure, (speeds, torques) = new_figure(2, 1, figsize=(8, 7), sharex=True)
    else:
        figure, (speeds, torques, zoom) = new_figure(3, 1, figsize=(8, 10), gridspec_kw={"height_ratios": [1, 1, 0.9]})
        torques.sharex(speeds)
    scenario = data["scenario"]
    title = f"{data['controller']} on the drive as built"
    if scenario["torque_max"]:
        title += f", torque limit {scenario['torque_max']:g} N m"
    figure.suptitle(title)
    runs = [(data["controller"], data["trace"], "-")]
    if "baseline" in data:
        runs.append((f"PI, alpha = {data['baseline']['gains']['alpha']:.3g} rad/s", data["baseline"]["trace"], "--"))
    t = data["trace"]["t"]
    speeds.plot(t, data["trace"]["reference"], color="gray", linewidth=0.8, label="reference")
    for (label, trace, style), colors in zip(runs, (("tab:blue", "tab:orange"), ("tab:green", "tab:red"))):
        speeds.plot(t, trace["load_speed"], style, color=colors[0], label=f"{label}: load speed")
        speeds.plot(t, trace["motor_speed"], style, color=colors[1], linewidth=0.9, label=f"{label}: motor speed")
        torques.plot(t, trace["motor_torque"], style, color=colors[0], label=f"{label}: motor torque")
        torques.plot(t, trace["shaft_torque"], style, color=colors[1], linewidth=0.9, label=f"{label}: shaft torque")
    if scenario["torque_max"]:
        for sign in (1, -1):
            torques.axhline(sign * scenario["torque_max"], color="black", linestyle=":", linewidth=0.8)
    if scenario["load_at_s"] is not None:
        for axis in (speeds, torques):
            axis.axvline(scenario["load_at_s"], color="gray", linestyle=":", linewidth=0.8)
    speeds.set_ylabel("speed [rad/s]")
    torques.set_ylabel("torque [N m]")
    torques.set_xlabel("time [s]")
    speeds.set_title("speeds", fontsize=10)
    torques.set_title("torques", fontsize=10)
    for axis in (speeds, torques):
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=7, loc="best")
    if window is not None:
        _zoom_panel(zoom, data, runs, window)
    fit_layout(figure)
    return figure


def simulation_figure(data: dict, path: Path) -> None:
    """draw_simulation, saved to path (.png or .svg): written whole or not at all."""
    _save(draw_simulation(data), path)


LOOP_STYLES = {
    "ideal": ("tab:blue", "ideal plant (9)"),
    "as_built": ("tab:orange", "drive as built"),
    "sampled": ("tab:green", "sampled, as built"),
}


def _loop_styles(points: dict) -> list[tuple[str, tuple[str, str]]]:
    """The loops the rows carry (the sampled one only with a sample time), with their colour and label."""
    rows = len(points["change"])
    return [(loop, style) for loop, style in LOOP_STYLES.items() if len(points.get(loop, ())) == rows]


VECTOR_DOTS = 2000  # drives drawn as vector dots; more are drawn as one raster image inside the SVG


def _dots(points: dict) -> tuple[float, bool]:
    """The dots' size and whether they are rasterized: every drive keeps its dot, but as SVG elements
    100,000 drives would make a page of about 30 MB (some 150 bytes per dot, four dots per drive)."""
    many = len(points["change"]) > VECTOR_DOTS
    return (3 if many else 14), many


def _pairs(points: dict, loop: str):
    """(Ms, phase margin) per row of one loop, NaN where the loop is unstable or there is no drive."""
    import numpy as np

    return np.array(
        [(np.nan if ms is None else ms, np.nan if pm is None else pm) for ms, pm in points[loop]], dtype=float
    ).reshape(-1, 2)


def _plain_axis(axis, which: str, values) -> None:
    """Ms on a linear axis in plain numbers (no 1.05 x 10^0, no offset), logarithmic where the
    values span more than a decade; a phase margin axis in plain numbers."""
    import numpy as np
    from matplotlib.ticker import ScalarFormatter

    ticks = axis.xaxis if which == "x" else axis.yaxis
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite) & (finite > 0)]
    if finite.size and finite.max() / finite.min() > 10.0:
        (axis.set_xscale if which == "x" else axis.set_yscale)("log")
        return  # plain_log_labels labels it in plain numbers
    formatter = ScalarFormatter(useOffset=False)
    formatter.set_scientific(False)
    ticks.set_major_formatter(formatter)


def _worst_marks(axis, points: dict, summary: dict | None) -> None:
    """Ring the rows that give the largest Ms and the smallest phase margin of each loop."""
    if not summary:
        return
    worst = {(w["loop"], w["metric"]): w for w in summary["worst"]}
    for loop, (color, label) in _loop_styles(points):
        pairs = _pairs(points, loop)
        for metric, marker, words in (("ms", "D", "largest Ms"), ("phase_margin_deg", "s", "least phase margin")):
            case = worst.get((loop, metric))
            if case is None or case["value"] is None or case["index"] is None or case["index"] >= len(pairs):
                continue
            ms, pm = pairs[case["index"]]
            axis.scatter(
                [ms],
                [pm],
                s=60,
                marker=marker,
                facecolors="none",
                edgecolors=color,
                linewidths=1.4,
                label=f"{words}, {label}: {case['value']:.4g} (row {case['index']})",
            )


def robustness_cloud_panel(axis, points: dict, meta: dict, summary: dict | None = None) -> list[str]:
    """The phase margin against Ms, one dot per drive (ideal plant and drive as built), the spec's
    limits drawn and the worst rows ringed; returns how many loops of each are unstable (not drawn)."""
    import numpy as np

    size, raster = _dots(points)
    unstable, every_ms = [], []
    for loop, (color, label) in _loop_styles(points):
        pairs = _pairs(points, loop)
        drawn = np.isfinite(pairs).all(axis=1)
        unstable.append(f"{int((~drawn).sum())} {label}")
        every_ms.extend(pairs[drawn, 0])
        axis.scatter(
            pairs[drawn, 0],
            pairs[drawn, 1],
            s=size,
            color=color,
            alpha=0.6,
            label=f"{label}: {int(drawn.sum())} stable drives",
            edgecolors="none",
            rasterized=raster,
        )
    _worst_marks(axis, points, summary)
    limits = meta.get("requirements", {})
    requirement_line(axis, limits, "phase_margin_min_deg")
    if requirement_line(axis, limits, "ms_max", vertical=True) is not None:
        every_ms.append(limits["ms_max"])
    _plain_axis(axis, "x", every_ms)
    _plain_axis(axis, "y", [])
    axis.margins(x=0.06, y=0.08)  # a limit on the edge of the data stays inside the frame
    axis.set_xlabel("Ms = max |S(jw)|")
    axis.set_ylabel("phase margin [deg]")
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize=7, loc="best")
    axis.set_title("phase margin against Ms, one dot per drive", fontsize=10)
    return unstable


def change_panel(axis, points: dict, meta: dict) -> None:
    """The phase margins of both loops against the first parameter's change, the limit drawn."""
    import numpy as np

    first = meta["parameters"][0]["name"]
    size, raster = _dots(points)
    change = 100 * np.asarray(points["change"], dtype=float)
    for loop, (color, label) in _loop_styles(points):
        pairs = _pairs(points, loop)
        drawn = np.isfinite(pairs).all(axis=1)
        axis.scatter(
            change[drawn],
            pairs[drawn, 1],
            s=size,
            color=color,
            alpha=0.6,
            label=label,
            edgecolors="none",
            rasterized=raster,
        )
    requirement_line(axis, meta.get("requirements", {}), "phase_margin_min_deg")
    _plain_axis(axis, "x", [])
    _plain_axis(axis, "y", [])
    axis.margins(y=0.08)
    axis.set_xlabel(f"change of {first} [%]")
    axis.set_ylabel("phase margin [deg]")
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize=7, loc="best")
    axis.set_title(f"phase margin against the change of {first}", fontsize=10)


def vary_title(meta: dict, unstable: list[str]) -> str:
    names = ", ".join(p["name"] for p in meta["parameters"])
    return (
        f"fixed {meta['controller']} controller, {names} varied ({meta['mode']}); "
        f"unstable, not drawn: {', '.join(unstable)}"
    )


def draw_vary_drive(points: dict, meta: dict, summary: dict | None = None) -> Figure:
    """`cdm vary SPEC --plot`: the robustness cloud (robustness_cloud_panel) beside the phase margins
    against the first parameter's change. points: {"ideal": [(ms, pm)], "as_built": [(ms, pm)],
    "sampled": [(ms, pm)] (empty without a sample time), "change": [...]}, one entry per row in row order; summary: the JSON's, whose worst rows are ringed."""
    import textwrap

    figure, (scatter, against) = new_figure(1, 2, figsize=(13, 5.2))
    unstable = robustness_cloud_panel(scatter, points, meta, summary)
    change_panel(against, points, meta)
    figure.suptitle("\n".join(textwrap.wrap(vary_title(meta, unstable), 150)), fontsize=10)
    fit_layout(figure)
    return figure


def vary_drive_figure(points: dict, meta: dict, path: Path, summary: dict | None = None) -> None:
    """draw_vary_drive, saved to path (.png or .svg): written whole or not at all."""
    _save(draw_vary_drive(points, meta, summary), path)
