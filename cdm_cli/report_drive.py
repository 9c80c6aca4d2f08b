"""The drive as built, as plain data and tables: `actual`, `disturbance` and `cdm simulate`."""

from __future__ import annotations

import csv
import io
import math
from typing import Any, Optional

from .report import _fmt, _metrics, _number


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
        "phase_margin_deg": _number(margins.phase_margin_deg),
        "phase_margin_frequency_rad_s": _number(margins.phase_margin_frequency_rad_s),
        "gain_margin": _number(gm),
        "gain_margin_db": _number(20 * math.log10(gm)) if gm and math.isfinite(gm) else None,
        "gain_margin_frequency_rad_s": _number(margins.gain_margin_frequency_rad_s),
        "ms": _number(margins.ms),
        "mt": _number(margins.mt),
        "stable": margins.stable,
    }


def actual_to_dict(actual) -> dict[str, Any]:
    return {
        "plant": drive_to_dict(actual.plant),
        "robustness": margins_to_dict(actual.margins),
        "response": {"load": _metrics(actual.load), "drive": _metrics(actual.drive)},
        "method": actual.method,
        "step_s": actual.step_s,
    }


def disturbance_to_dict(metrics: dict, load_torque: float, on: str) -> dict[str, Any]:
    def one(m):
        return {"peak_deviation": _number(m.peak_deviation), "peak_time_s": _number(m.peak_time_s),
                "recovery_time_s": _number(m.recovery_time_s), "iae": _number(m.iae)}

    return {"load_torque": load_torque, "plant": on, "load": one(metrics["load"]), "drive": one(metrics["drive"])}


def add_drive_to_dict(data: dict[str, Any], spec, drive) -> None:
    """Add plant.measured, `actual` (on a plant with cs, bl, a torque lag or a delay) and
    `disturbance` (a DriveAssessment) to a design report, with their warnings and all_met."""
    measured = measured_plant(spec.plant)
    if measured is not None:
        data["plant"]["form"] = "measured"
        data["plant"]["measured"] = measured
    actual = drive.actual
    if actual is not None:
        data["actual"] = actual_to_dict(actual)
        data["actual"]["requirements"] = [{"name": c.name, "limit": c.limit, "value": _number(c.value), "met": c.met}
                                          for c in drive.checks]
        failed = [c.name for c in drive.checks if not c.met]
        data["all_met"] = data["all_met"] and actual.margins.stable and not failed
        if failed:
            data["warnings"].append(f"on the drive as built the design misses {', '.join(failed)} (see actual)")
        if not actual.margins.stable:
            data["warnings"].append("the controller does not stabilize the drive as built (see actual)")
        elif not drive.simulable:
            data["warnings"].append("I-PD differentiates the delayed speed measurement: its actual time "
                                    "responses are not simulated (margins are exact)")
    data["disturbance"] = None if drive.disturbance is None else disturbance_to_dict(
        drive.disturbance, drive.load_torque, "ideal" if actual is None else "actual")


def drive_tables(data: dict[str, Any]) -> list:
    """Ideal beside actual (when there is an actual plant), then the load-torque step."""
    from rich.table import Table

    from rich.text import Text

    out = []
    if data["plant"].get("form") == "measured":
        p = data["plant"]["physical"]
        out.append(Text(f"measured plant: Jm {_fmt(p['Jm'], 'kg m^2')}, derived Jl {_fmt(p['Jl'], 'kg m^2')}, "
                        f"Ks {_fmt(p['Ks'], 'N m/rad')} (q = (omega_a/omega_r)^2, Jl = Jm (1/q - 1), Ks = Jl omega_a^2)"))
    actual = data.get("actual")
    if actual is not None:
        p = actual["plant"]
        table = Table(title=(f"ideal plant and the drive as built (cs {_fmt(p['cs'])}, bl {_fmt(p['bl'])}, "
                             f"torque lag {_fmt(p['torque_lag_s'], 's')}, delay {_fmt(p['delay_s'], 's')})"),
                      title_justify="left")
        for column in ("quantity", "ideal", "actual"):
            table.add_column(column, justify="left" if column == "quantity" else "right")
        ideal, real = data["robustness"], actual["robustness"]
        table.add_row("closed loop stable", _fmt(ideal["stable"]), _fmt(real["stable"]))
        table.add_row("phase margin, deg", _fmt(ideal["phase_margin_deg"]), _fmt(real["phase_margin_deg"]))
        table.add_row("gain margin", _fmt(ideal["gain_margin"]), _fmt(real["gain_margin"]))
        table.add_row("Ms, Mt", f"{_fmt(ideal['ms'])}, {_fmt(ideal['mt'])}", f"{_fmt(real['ms'])}, {_fmt(real['mt'])}")
        for output in ("load", "drive"):
            a, b = data["response"][output], actual["response"][output]
            table.add_row(f"{output}: rise 10-90 %, s", _fmt(a["rise_time_s"]), _fmt(b["rise_time_s"]))
            table.add_row(f"{output}: settling 2 %, s", _fmt(a["settling_time_s"]), _fmt(b["settling_time_s"]))
            table.add_row(f"{output}: overshoot, %", _fmt(a["overshoot_pct"]), _fmt(b["overshoot_pct"]))
        out.append(table)
    disturbance = data.get("disturbance")
    if disturbance is not None:
        # the normalized model (13) has no units: torque, speed and time are all normalized
        normalized = data["plant"]["form"] == "normalized"
        torque, speed, time, angle = ("", "", "", "") if normalized else ("N m", "rad/s", "s", "rad")
        where = "normalized plant, all figures normalized" if normalized else f"{disturbance['plant']} plant"
        table = Table(title=f"load-torque step of {_fmt(disturbance['load_torque'], torque)} ({where})",
                      title_justify="left")
        for column in ("speed", "peak deviation", "at", "recovery 2 %", "IAE"):
            table.add_column(column, justify="right")
        for output in ("load", "drive"):
            m = disturbance[output]
            table.add_row(output, _fmt(m["peak_deviation"], speed), _fmt(m["peak_time_s"], time),
                          _fmt(m["recovery_time_s"], time), _fmt(m["iae"], angle))
        out.append(table)
    return out


# -- cdm simulate -----------------------------------------------------------------------------
TRACE_COLUMNS = ("t", "reference", "motor_speed", "load_speed", "motor_torque", "shaft_torque")


def trace_to_dict(trace) -> dict[str, list]:
    return {name: getattr(trace, name).tolist() for name in TRACE_COLUMNS}


def run_metrics_to_dict(metrics) -> dict[str, Any]:
    data = {
        "load": _metrics(metrics.load), "drive": _metrics(metrics.drive),
        "motor_torque_peak": _number(metrics.motor_torque_peak),
        "saturated": metrics.saturated,
        "oscillation": dict(metrics.oscillation),
    }
    if metrics.disturbance is not None:
        data["disturbance"] = {k: {"peak_deviation": _number(m.peak_deviation), "peak_time_s": _number(m.peak_time_s),
                                   "recovery_time_s": _number(m.recovery_time_s), "iae": _number(m.iae)}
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
    writer.writerows(zip(*columns))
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
    table = Table(title=(f"simulation: reference {_fmt(s['reference'])} {speed}"
                         + (f", load {_fmt(s['load_torque'])} {torque} at {_fmt(s['load_at_s'], time)}" if s["load_at_s"] is not None else "")
                         + (f", torque limit {_fmt(s['torque_max'])} {torque} (clamping anti-windup)" if s["torque_max"] else "")),
                  title_justify="left")
    table.add_column("quantity")
    for label, _ in runs:
        table.add_column(label, justify="right")

    def row(label, get):
        table.add_row(label, *(_fmt(get(m)) for _, m in runs))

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
    return [table, Text(f"{len(data['trace']['t'])} samples, step {_fmt(s['step_s'], time)}; "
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
        row[key] = _number(value) if value is not None else None
