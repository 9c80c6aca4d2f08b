"""`cdm identify` results -> plain data, rich tables and the identified design spec (YAML text)."""

from __future__ import annotations

import json
import math
from typing import Any, Literal

from ..core.drive.identify import (
    FIT_LIMIT_DB,
    FIT_LIMIT_DEG,
    LOCAL_LIMIT_DB,
    LOCAL_LIMIT_DEG,
    UNITS,
    DriveFit,
    local_misfit_note,
)
from .encode import one_line

PLANT_KEYS = ("Jm", "Jl", "Ks", "cs", "omega_a", "omega_r", "q")


def identify_to_dict(fit: DriveFit, source: str, omega_min: float, omega_max: float) -> dict[str, Any]:
    """The JSON report: plant, optional actuator and sensor, fit quality and 1-sigma relative errors."""
    data: dict[str, Any] = {
        "source": source,
        "model": {
            "with_lag": fit.with_lag,
            "with_delay": fit.with_delay,
            "fitted": list(fit.fitted),
            "fixed": dict(fit.fixed),
        },
        "plant": {key: fit.value(key) for key in PLANT_KEYS},
    }
    if fit.with_lag:
        data["actuator"] = {"torque_lag_s": fit.plant.torque_lag_s}
    if fit.with_delay:
        data["sensor"] = {"delay_s": fit.plant.delay_s}
    data["fit"] = {
        "points": fit.points,
        "frequency_min_hz": omega_min / (2 * math.pi),
        "frequency_max_hz": omega_max / (2 * math.pi),
        "rms_error_db": fit.rms_error_db,
        "rms_error_deg": fit.rms_error_deg,
        "residual_correlation": fit.residual_correlation,
        "sigma_inflation": fit.sigma_inflation,
        "local_error_db": fit.local_error_db,
        "local_error_deg": fit.local_error_deg,
        "local_error_frequency_hz": fit.local_error_frequency_rad_s / (2 * math.pi),
        "describes_data": fit.describes_data,
        "local_misfit_note": local_misfit_note(fit),
    }
    data["uncertainty"] = dict(fit.relative_sigma)
    return data


def identify_tables(data: dict[str, Any]) -> list:
    from rich.table import Table

    table = Table(title=f"identified drive: {data['source']}", title_justify="left")
    columns: tuple[tuple[str, Literal["left", "right"]], ...] = (
        ("parameter", "left"),
        ("value", "right"),
        ("unit", "left"),
        ("1-sigma", "right"),
        ("", "left"),
    )
    for column, justify in columns:
        table.add_column(column, justify=justify)
    rows = [(k, data["plant"][k]) for k in PLANT_KEYS]
    rows += [(k, v) for part in ("actuator", "sensor") for k, v in data.get(part, {}).items()]
    notes = {"omega_a": "anti-resonance (10)", "omega_r": "resonance (10)", "q": "Jm/(Jm+Jl) (12)"}
    for key, value in rows:
        if key in data["model"]["fixed"]:
            sigma, note = "fixed", "held (--fix), not fitted"
        else:
            sigma, note = f"{100 * data['uncertainty'][key]:.2g} %", notes.get(key, "")
        table.add_row(key, f"{value:.6g}", UNITS[key], sigma, note)
    fit = data["fit"]
    quality = Table(title="fit", show_header=False, title_justify="left")
    quality.add_column("quantity")
    quality.add_column("value")
    quality.add_row("points", str(fit["points"]))
    quality.add_row("band", f"{fit['frequency_min_hz']:.4g} - {fit['frequency_max_hz']:.4g} Hz")
    quality.add_row("rms error", f"{fit['rms_error_db']:.3g} dB, {fit['rms_error_deg']:.3g} deg")
    quality.add_row(
        "residual correlation (lag 1)",
        f"{fit['residual_correlation']:.2f}; 1-sigma errors x{fit['sigma_inflation']:.3g} for it",
    )
    quality.add_row(
        "worst local error",
        f"{fit['local_error_db']:.3g} dB, {fit['local_error_deg']:.3g} deg near "
        f"{fit['local_error_frequency_hz']:.4g} Hz",
    )
    quality.add_row(
        "model describes the data",
        "yes"
        if fit["describes_data"]
        else f"no (limits {FIT_LIMIT_DB:g} dB, {FIT_LIMIT_DEG:g} deg rms; {LOCAL_LIMIT_DB:g} dB, "
        f"{LOCAL_LIMIT_DEG:g} deg locally)",
    )
    return [table, quality]


def _yaml_number(value: float) -> str:
    # Seven digits: the 1-sigma errors are far larger than the rounding.
    return repr(float(f"{value:.7g}"))


def identified_spec(data: dict[str, Any], name: str, date: str, command: str, controller: str) -> str:
    """A design spec for `cdm design`, with the fit's quality and date in its comments.

    Uses the real-drive keys: plant.{Jm, Jl, Ks, cs}, actuator.torque_lag_s and sensor.delay_s.
    """
    fit, sigma, fixed = data["fit"], data["uncertainty"], data["model"]["fixed"]

    def note(key: str) -> str:
        unit = UNITS[key]
        spread = "held by --fix" if key in fixed else f"+-{100 * sigma[key]:.2g} % (1 sigma)"
        return f"# {unit + ', ' if unit else ''}{spread}"

    lines = [
        f"# Identified by `{one_line(command)}` on {one_line(date)}",  # a line break would end the comment
        f"# from {fit['points']} points, {fit['frequency_min_hz']:.4g}-{fit['frequency_max_hz']:.4g} Hz.",
        f"# Fit: rms error {fit['rms_error_db']:.3g} dB and {fit['rms_error_deg']:.3g} deg; "
        f"omega_a {data['plant']['omega_a']:.5g} rad/s, omega_r {data['plant']['omega_r']:.5g} rad/s, "
        f"q {data['plant']['q']:.4g}.",
    ]
    if not fit["describes_data"]:
        lines.append("# WARNING: the model does not describe the measurement well; check the data.")
    # JSON strings are YAML scalars: a file name with ':' or '#' stays one value; one_line writes a
    # lone surrogate (a byte of a name that is not UTF-8), which a spec may not hold, as \\xNN.
    lines += [
        f"name: {json.dumps(one_line(name))}",
        f"description: {json.dumps('two-mass drive identified from ' + one_line(data['source']))}",
        "plant:",
    ]
    for key in ("Jm", "Jl", "Ks", "cs"):
        lines.append(f"  {key}: {_yaml_number(data['plant'][key])}   {note(key)}")
    for part, key in (("actuator", "torque_lag_s"), ("sensor", "delay_s")):
        if part in data:
            lines += [f"{part}:", f"  {key}: {_yaml_number(data[part][key])}   {note(key)}"]
    if controller == "ip":
        lines.append("# q is below the m-IPD bound 0.25 of eq. (34) for the nominal ratios: the IP controller.")
        lines += ["controller: ip", "gamma: [2.5, 2]"]
    else:
        lines += ["controller: m-ipd", "gamma: [2.5, 2, 2, 2]"]
    lines.append("# target: {rise_time: 0.05}   # a wanted load rise time, s, checked by cdm design")
    return "\n".join(lines) + "\n"
