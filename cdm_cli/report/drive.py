"""The drive as built, as plain data and tables: `actual`, `disturbance` and `cdm simulate`."""

from __future__ import annotations

import csv
import io
import math
from typing import Any, Optional

from .encode import csv_cell, json_number, text_cell
from .serialize import metrics_to_dict


def measured_plant(spec_plant) -> Optional[dict[str, Any]]:
    """The measured form's inputs, for plant.measured; None for the other forms."""
    if spec_plant.form != "measured":
        return None
    omega_a, omega_r = spec_plant.resonances
    return {"Jm": spec_plant.Jm, "J": spec_plant.J, "omega_a": omega_a, "omega_r": omega_r}


def drive_to_dict(plant) -> dict[str, Any]:
    return {"cs": plant.cs, "bl": plant.bl, "torque_lag_s": plant.torque_lag_s, "delay_s": plant.delay_s}


def margins_to_dict(margins) -> dict[str, Any]:
    gm = margins.gain_margin
    return {
        "phase_margin_deg": json_number(margins.phase_margin_deg),
        "phase_margin_frequency_rad_s": json_number(margins.phase_margin_frequency_rad_s),
        "gain_margin": json_number(gm),
        "gain_margin_db": json_number(20 * math.log10(gm)) if gm and math.isfinite(gm) else None,
        "gain_margin_frequency_rad_s": json_number(margins.gain_margin_frequency_rad_s),
        "ms": json_number(margins.ms),
        "mt": json_number(margins.mt),
        "stable": margins.stable,
    }


def actual_to_dict(actual) -> dict[str, Any]:
    return {
        "plant": drive_to_dict(actual.plant),
        "robustness": margins_to_dict(actual.margins),
        "response": {"load": metrics_to_dict(actual.load), "drive": metrics_to_dict(actual.drive)},
        "method": actual.method,
        "step_s": actual.step_s,
    }


def disturbance_to_dict(metrics: dict, load_torque: float, on: str) -> dict[str, Any]:
    def one(m):
        return {"peak_deviation": json_number(m.peak_deviation), "peak_time_s": json_number(m.peak_time_s),
                "recovery_time_s": json_number(m.recovery_time_s), "iae": json_number(m.iae)}

    return {"load_torque": load_torque, "plant": on, "load": one(metrics["load"]), "drive": one(metrics["drive"])}


def add_drive_to_dict(data: dict[str, Any], spec, drive) -> None:
    """Add plant.measured, `actual` (on a plant with cs, bl, a torque lag or a delay) and
    `disturbance` (a DriveAssessment) to a design report; its verdicts (all_met, warnings) are
    the API's (api.drive.DesignReport)."""
    measured = measured_plant(spec.plant)
    if measured is not None:
        data["plant"]["form"] = "measured"
        data["plant"]["measured"] = measured
    actual = drive.actual
    if actual is not None:
        data["actual"] = actual_to_dict(actual)
        data["actual"]["requirements"] = [{"name": c.name, "limit": c.limit, "value": json_number(c.value), "met": c.met}
                                          for c in drive.checks]
    data["disturbance"] = None if drive.disturbance is None else disturbance_to_dict(
        drive.disturbance, drive.load_torque, "ideal" if actual is None else "actual")


def drive_tables(data: dict[str, Any]) -> list:
    """Ideal beside actual (when there is an actual plant), then the load-torque step."""
    from rich.table import Table

    from rich.text import Text

    out = []
    if data["plant"].get("form") == "measured":
        p = data["plant"]["physical"]
        out.append(Text(f"measured plant: Jm {text_cell(p['Jm'], 'kg m^2')}, derived Jl {text_cell(p['Jl'], 'kg m^2')}, "
                        f"Ks {text_cell(p['Ks'], 'N m/rad')} (q = (omega_a/omega_r)^2, Jl = Jm (1/q - 1), Ks = Jl omega_a^2)"))
    actual = data.get("actual")
    if actual is not None:
        p = actual["plant"]
        table = Table(title=(f"ideal plant and the drive as built (cs {text_cell(p['cs'])}, bl {text_cell(p['bl'])}, "
                             f"torque lag {text_cell(p['torque_lag_s'], 's')}, delay {text_cell(p['delay_s'], 's')})"),
                      title_justify="left")
        for column in ("quantity", "ideal", "actual"):
            table.add_column(column, justify="left" if column == "quantity" else "right")
        ideal, real = data["robustness"], actual["robustness"]
        table.add_row("closed loop stable", text_cell(ideal["stable"]), text_cell(real["stable"]))
        table.add_row("phase margin, deg", text_cell(ideal["phase_margin_deg"]), text_cell(real["phase_margin_deg"]))
        table.add_row("gain margin", text_cell(ideal["gain_margin"]), text_cell(real["gain_margin"]))
        table.add_row("Ms, Mt", f"{text_cell(ideal['ms'])}, {text_cell(ideal['mt'])}", f"{text_cell(real['ms'])}, {text_cell(real['mt'])}")
        for output in ("load", "drive"):
            a, b = data["response"][output], actual["response"][output]
            table.add_row(f"{output}: rise 10-90 %, s", text_cell(a["rise_time_s"]), text_cell(b["rise_time_s"]))
            table.add_row(f"{output}: settling 2 %, s", text_cell(a["settling_time_s"]), text_cell(b["settling_time_s"]))
            table.add_row(f"{output}: overshoot, %", text_cell(a["overshoot_pct"]), text_cell(b["overshoot_pct"]))
        out.append(table)
    disturbance = data.get("disturbance")
    if disturbance is not None:
        # the normalized model (13) has no units: torque, speed and time are all normalized
        normalized = data["plant"]["form"] == "normalized"
        torque, speed, time, angle = ("", "", "", "") if normalized else ("N m", "rad/s", "s", "rad")
        where = "normalized plant, all figures normalized" if normalized else f"{disturbance['plant']} plant"
        table = Table(title=f"load-torque step of {text_cell(disturbance['load_torque'], torque)} ({where})",
                      title_justify="left")
        for column in ("speed", "peak deviation", "at", "recovery 2 %", "IAE"):
            table.add_column(column, justify="right")
        for output in ("load", "drive"):
            m = disturbance[output]
            table.add_row(output, text_cell(m["peak_deviation"], speed), text_cell(m["peak_time_s"], time),
                          text_cell(m["recovery_time_s"], time), text_cell(m["iae"], angle))
        out.append(table)
    return out


# -- cdm simulate -----------------------------------------------------------------------------
TRACE_COLUMNS = ("t", "reference", "motor_speed", "load_speed", "motor_torque", "shaft_torque")


def trace_to_dict(trace) -> dict[str, list]:
    return {name: getattr(trace, name).tolist() for name in TRACE_COLUMNS}


def run_metrics_to_dict(metrics) -> dict[str, Any]:
    data = {
        "load": metrics_to_dict(metrics.load), "drive": metrics_to_dict(metrics.drive),
        "motor_torque_peak": json_number(metrics.motor_torque_peak),
        "saturated": metrics.saturated,
        "oscillation": dict(metrics.oscillation),
    }
    if metrics.disturbance is not None:
        data["disturbance"] = {k: {"peak_deviation": json_number(m.peak_deviation), "peak_time_s": json_number(m.peak_time_s),
                                   "recovery_time_s": json_number(m.recovery_time_s), "iae": json_number(m.iae)}
                               for k, m in metrics.disturbance.items()}
    return data


def simulation_to_dict(name, design, run, baseline=None) -> dict[str, Any]:
    """The JSON of `cdm simulate`: the scenario, the m-IPD run and, with --baseline pi, the PI's."""
    data = {
        "name": name,
        "controller": design.controller,
        "gains": {k: float(getattr(design.physical_gains, k)) for k in ("Kp", "Ki", "Kd", "Td")},
        "plant": {"Jm": run.plant.Jm, "Jl": run.plant.Jl, "Ks": run.plant.Ks, **drive_to_dict(run.plant),
                  # the normalized model (13) has no units: its times, speeds and torques are normalized
                  "time_unit": "normalized" if design.plant.normalized else "s"},
        "scenario": {
            "reference": run.scenario.reference, "load_torque": run.scenario.load_torque,
            "load_at_s": run.trace.load_at_s if run.scenario.load_torque else None,
            "torque_max": run.scenario.torque_max, "anti_windup": "clamping" if run.scenario.torque_max else None,
            "duration_s": float(run.trace.t[-1]), "step_s": run.trace.step_s,
        },
        "metrics": run_metrics_to_dict(run.metrics),
        "trace": trace_to_dict(run.trace),
    }
    if baseline is not None:
        pi, pi_run = baseline
        data["baseline"] = {
            "controller": "pi",
            "gains": {"kp": pi.kp, "ki": pi.ki, "kt": pi.kt, "alpha": pi.alpha},
            "alpha_chosen": pi.chosen,
            "metrics": run_metrics_to_dict(pi_run.metrics),
            "trace": trace_to_dict(pi_run.trace),
        }
    return data


def simulation_csv(data: dict[str, Any]) -> str:
    """One row per sample; with a baseline its columns follow, prefixed `pi_`."""
    names = list(TRACE_COLUMNS)
    columns = [data["trace"][n] for n in names]
    if "baseline" in data:
        names += [f"pi_{n}" for n in TRACE_COLUMNS[2:]]
        columns += [data["baseline"]["trace"][n] for n in TRACE_COLUMNS[2:]]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(names)
    writer.writerows([csv_cell(v) for v in row] for row in zip(*columns))
    return buffer.getvalue()


def simulation_tables(data: dict[str, Any]) -> list:
    from rich.table import Table
    from rich.text import Text

    s = data["scenario"]
    normalized = data["plant"].get("time_unit") == "normalized"
    speed, torque, time = ("normalized", "normalized", "normalized time") if normalized else ("rad/s", "N m", "s")
    runs = [(data["controller"], data["metrics"])]
    if "baseline" in data:
        g = data["baseline"]["gains"]
        runs.append((f"PI (alpha {g['alpha']:.4g} rad/s)", data["baseline"]["metrics"]))
    table = Table(title=(f"simulation: reference {text_cell(s['reference'])} {speed}"
                         + (f", load {text_cell(s['load_torque'])} {torque} at {text_cell(s['load_at_s'], time)}" if s["load_at_s"] is not None else "")
                         + (f", torque limit {text_cell(s['torque_max'])} {torque} (clamping anti-windup)" if s["torque_max"] else "")),
                  title_justify="left")
    table.add_column("quantity")
    for label, _ in runs:
        table.add_column(label, justify="right")

    def row(label, get):
        table.add_row(label, *(text_cell(get(m)) for _, m in runs))

    row(f"load: rise 10-90 %, {time}", lambda m: m["load"]["rise_time_s"])
    row(f"load: settling 2 %, {time}", lambda m: m["load"]["settling_time_s"])
    row("load: overshoot, %", lambda m: m["load"]["overshoot_pct"])
    row("drive: overshoot, %", lambda m: m["drive"]["overshoot_pct"])
    row("load: crossings of r before settling", lambda m: m["oscillation"]["load_crossings"])
    row("drive: crossings of r before settling", lambda m: m["oscillation"]["drive_crossings"])
    row(f"motor torque peak, {torque}", lambda m: m["motor_torque_peak"])
    row("torque saturated", lambda m: m["saturated"])
    if "disturbance" in data["metrics"]:
        for output in ("load", "drive"):
            row(f"{output}: load-step peak deviation, {speed}", lambda m, o=output: m["disturbance"][o]["peak_deviation"])
            row(f"{output}: load-step recovery 2 %, {time}", lambda m, o=output: m["disturbance"][o]["recovery_time_s"])
    return [table, Text(f"{len(data['trace']['t'])} samples, step {text_cell(s['step_s'], time)}; "
                        "the whole trace is in --format json or csv")]


# -- sweep-q and vary: the load-step peak column --------------------------------------------
def disturbance_columns(result, peaks, parameter, load_torque: float) -> dict:
    """`load_disturbance_peak`: max |w_l| after a unit load-torque step in normalized units;
    with a physical sweep also `load_disturbance_peak_rad_s` for the spec's load torque
    (a normalized torque T* = T q / (Jm w_a), speeds unscaled)."""
    import numpy as np

    columns = {"load_disturbance_peak": peaks}
    if parameter:
        plants = result.plants
        scale = np.broadcast_to(plants.q / (plants.Jm * plants.omega_a), peaks.shape)
        columns["load_disturbance_peak_rad_s"] = peaks * abs(load_torque) * scale
    return columns


def add_disturbance_to_variations(rows: list, values: list, normalized: bool) -> None:
    """The load-step peak of each varied plant beside its other figures."""
    key = "load_disturbance_peak" if normalized else "load_disturbance_peak_rad_s"
    for row, value in zip(rows, values):
        row[key] = json_number(value) if value is not None else None
