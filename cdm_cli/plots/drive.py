"""Figures of `cdm simulate`: speeds and torques against time. Computes nothing."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from .figures import fit_layout, new_figure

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


def draw_vary_drive(points: dict, meta: dict) -> Figure:
    """`cdm vary SPEC --plot`: the phase margin against Ms, one dot per drive (the ideal plant and the
    drive as built), the spec's limits drawn; beside it the phase margins against the first
    parameter's change. points: {"ideal": [(ms, pm)], "as_built": [(ms, pm)], "change": [...]}."""
    import numpy as np
    from matplotlib.ticker import ScalarFormatter

    figure, (scatter, against) = new_figure(1, 2, figsize=(13, 5.2))
    size = 14 if len(points["change"]) <= 2000 else 3
    styles = {"ideal": ("tab:blue", "ideal plant (9)"), "as_built": ("tab:orange", "drive as built")}
    first = meta["parameters"][0]["name"]
    change = 100 * np.asarray(points["change"], dtype=float)
    unstable = []
    for loop, (color, label) in styles.items():
        pairs = np.array(
            [(np.nan if ms is None else ms, np.nan if pm is None else pm) for ms, pm in points[loop]], dtype=float
        ).reshape(-1, 2)
        drawn = np.isfinite(pairs).all(axis=1)
        unstable.append(f"{int((~drawn).sum())} {label}")
        scatter.scatter(
            pairs[drawn, 0],
            pairs[drawn, 1],
            s=size,
            color=color,
            alpha=0.6,
            label=f"{label}: {int(drawn.sum())} stable drives",
            edgecolors="none",
        )
        against.scatter(change[drawn], pairs[drawn, 1], s=size, color=color, alpha=0.6, label=label, edgecolors="none")
    limits = meta.get("requirements", {})
    if "phase_margin_min_deg" in limits:
        for axis in (scatter, against):
            axis.axhline(
                limits["phase_margin_min_deg"],
                color="tab:red",
                linestyle="--",
                linewidth=1,
                label=f"required phase margin >= {limits['phase_margin_min_deg']:g} deg",
            )
    if "ms_max" in limits:
        scatter.axvline(
            limits["ms_max"],
            color="tab:purple",
            linestyle=":",
            linewidth=1.2,
            label=f"required Ms <= {limits['ms_max']:g}",
        )
    scatter.set_xlabel("Ms = max |S(jw)|")
    against.set_xlabel(f"change of {first} [%]")
    for axis in (scatter, against):
        axis.set_ylabel("phase margin [deg]")
        axis.grid(True, alpha=0.3)
        for ticks in (axis.xaxis, axis.yaxis):
            formatter = ScalarFormatter(useOffset=False)
            formatter.set_scientific(False)
            ticks.set_major_formatter(formatter)
        axis.legend(fontsize=8, loc="best")
    scatter.set_title("phase margin against Ms, one dot per drive", fontsize=10)
    against.set_title(f"phase margin against the change of {first}", fontsize=10)
    names = ", ".join(p["name"] for p in meta["parameters"])
    figure.suptitle(
        f"fixed {meta['controller']} controller, {names} varied ({meta['mode']}); "
        f"unstable, not drawn: {', '.join(unstable)}",
        fontsize=10,
    )
    fit_layout(figure)
    return figure


def vary_drive_figure(points: dict, meta: dict, path: Path) -> None:
    """draw_vary_drive, saved to path (.png or .svg): written whole or not at all."""
    _save(draw_vary_drive(points, meta), path)
