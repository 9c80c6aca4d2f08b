"""Figures of `cdm simulate`: speeds and torques against time. Computes nothing."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from .figures import fit_layout, new_figure
# Bound under this module's own name, so that a test can capture the figure here (tests/test_cli_drive.py).
from .figures import save_figure as _save

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def draw_simulation(data: dict) -> Figure:
    """Speeds (top) and torques (bottom) of the m-IPD run, and the PI baseline's dashed beside them."""
    figure, (speeds, torques) = new_figure(2, 1, figsize=(8, 7), sharex=True)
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
    for axis in (speeds, torques):
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=7, loc="best")
    fit_layout(figure)
    return figure


def simulation_figure(data: dict, path: Path) -> None:
    """draw_simulation, saved to path (.png or .svg): written whole or not at all."""
    _save(draw_simulation(data), path)
