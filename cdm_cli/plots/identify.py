"""The `cdm identify` figure: measured and fitted Bode plots with the residuals (Agg). Computes nothing."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

from .figures import fit_layout, new_figure, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def draw_identify(curves, data: dict) -> Figure:
    """Magnitude and phase of the measurement and the fit against Hz, and the residuals beneath them."""
    import numpy as np

    hz = curves.omega / (2 * math.pi)
    # Both phases unwrapped from the same turn, so the curves overlay however the file wrapped it.
    measured_phase = np.degrees(np.unwrap(np.angle(curves.measured)))
    model_phase = np.degrees(np.unwrap(np.angle(curves.model)))
    measured_phase += 360.0 * np.round((model_phase[0] - measured_phase[0]) / 360.0)
    figure, axes = new_figure(4, 1, figsize=(8, 10), sharex=True, gridspec_kw={"height_ratios": [3, 1, 3, 1]})
    plant, fit = data["plant"], data["fit"]
    extras = "".join(
        f", {label} {1e3 * data[part][key]:.3g} ms"
        for part, key, label in (("actuator", "torque_lag_s", "lag"), ("sensor", "delay_s", "delay"))
        if part in data
    )
    # The source on a line of its own: with the lag and the delay, one line overran the figure's width.
    figure.suptitle(
        f"{data['source']}\nJm {plant['Jm']:.4g}, Jl {plant['Jl']:.4g} kg m^2, Ks {plant['Ks']:.4g} N m/rad, "
        f"cs {plant['cs']:.3g} N m s/rad{extras}\n"
        f"rms error {fit['rms_error_db']:.3g} dB, {fit['rms_error_deg']:.3g} deg",
        fontsize=10,
    )
    magnitude, mag_residual, phase, phase_residual = axes
    magnitude.semilogx(hz, 20 * np.log10(np.abs(curves.measured)), ".", markersize=3, label="measured")
    magnitude.semilogx(hz, 20 * np.log10(np.abs(curves.model)), label="fitted model")
    magnitude.set_ylabel("|wm/Tm| (dB re 1 rad/s/N m)")
    mag_residual.semilogx(hz, curves.residual_db, ".", markersize=3)
    mag_residual.set_ylabel("model - data (dB)")
    phase.semilogx(hz, measured_phase, ".", markersize=3, label="measured (unwrapped)")
    phase.semilogx(hz, model_phase, label="fitted model")
    phase.set_ylabel("phase (deg)")
    phase.legend()
    phase_residual.semilogx(hz, curves.residual_deg, ".", markersize=3)
    phase_residual.set_ylabel("model - data (deg)")
    phase_residual.set_xlabel("frequency (Hz)")
    for axis in axes:
        axis.grid(True, which="both", alpha=0.3)
    for axis in (mag_residual, phase_residual):
        axis.axhline(0.0, color="gray", linewidth=0.8)
    for key, style in (("omega_a", ":"), ("omega_r", "--")):
        for axis in axes:
            axis.axvline(
                plant[key] / (2 * math.pi),
                color="gray",
                linestyle=style,
                linewidth=0.8,
                label=f"fitted {key}" if axis is magnitude else None,
            )
    magnitude.legend()
    fit_layout(figure)
    return figure


def identify_figure(curves, data: dict, path: Path) -> None:
    """draw_identify, saved to path (.png or .svg): written whole or not at all."""
    save_figure(draw_identify(curves, data), path)
