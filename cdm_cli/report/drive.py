"""The drive as built, as plain data and tables: `actual`, `disturbance` and `cdm simulate`."""

from __future__ import annotations

import csv
import json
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
    `disturbance` (a DriveAssessment) to a design report, with their warnings and all_met."""
    measured = measured_plant(spec.plant)
    if measured is not None:
        data["plant"]["form"] = "measured"
        data["plant"]["measured"] = measured
    actual = drive.actual
    if actual is not None:
        data["actual"] = actual_to_dict(actual)
        data["actual"]["requirements"] = [{"name": c.name, "limit": c.limit, "value": json_number(c.value), "met": c.met}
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


def trace_to_dict(trace, arrays: bool = False) -> dict[str, Any]:
    """The trace columns as lists (JSON), or as the arrays themselves (for plots)."""
    return {name: getattr(trace, name) if arrays else getattr(trace, name).tolist() for name in TRACE_COLUMNS}


_TRACE_ROWS = 4_096  # samples formatted at a time: the text of a 5,000,000-sample trace is never held whole


def _trace_json(trace, level: int):
    """The trace object at nesting level `level`, laid out as json.dumps(indent=2) lays it out."""
    inner, item = " " * (2 * level + 2), " " * (2 * level + 4)
    yield "{"
    for i, name in enumerate(TRACE_COLUMNS):
        column = getattr(trace, name)
        yield ("\n" if i == 0 else ",\n") + f'{inner}"{name}": ['
        for start in range(0, column.size, _TRACE_ROWS):
            cells = map(repr, column[start:start + _TRACE_ROWS].tolist())
            yield ("\n" if start == 0 else ",\n") + item + (",\n" + item).join(cells)
        yield "\n" + inner + "]" if column.size else "]"
    yield "\n" + " " * (2 * level) + "}"


def simulation_json_blocks(data: dict[str, Any], traces: list) -> Any:
    """The JSON of `cdm simulate` (data without its "trace" entries, traces: the m-IPD's and the
    PI's Trace) as text a block at a time; the same text as to_json of the whole."""
    from .encode import to_json

    def with_trace(entries: dict[str, Any], mark: str) -> dict[str, Any]:  # the trace after the metrics
        out: dict[str, Any] = {}
        for key, value in entries.items():
            out[key] = value
            if key == "metrics":
                out["trace"] = mark
        return out

    marks = [f"\u0000trace{i}\u0000" for i in range(len(traces))]
    data = with_trace(data, marks[0])
    if len(traces) > 1:
        data["baseline"] = with_trace(data["baseline"], marks[1])
    text = to_json(data)
    for i, (mark, trace) in enumerate(zip(marks, traces)):
        head, text = text.split(json.dumps(mark), 1)
        yield head
        yield from _trace_json(trace, 1 if i == 0 else 2)
    yield text


def simulation_csv_blocks(traces: list) -> Any:
    """One row per sample; with a baseline its columns follow, prefixed `pi_`: a block at a time."""
    names = list(TRACE_COLUMNS)
    columns = [getattr(traces[0], n) for n in names]
    if len(traces) > 1:
        names += [f"pi_{n}" for n in TRACE_COLUMNS[2:]]
        columns += [getattr(traces[1], n) for n in TRACE_COLUMNS[2:]]
    yield ",".join(names) + "\n"
    for start in range(0, columns[0].size, _TRACE_ROWS):
        cells = [map(repr, c[start:start + _TRACE_ROWS].tolist()) for c in columns]
        yield "".join(",".join(row) + "\n" for row in zip(*cells))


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


def simulation_to_dict(name, design, run, baseline=None, traces: Optional[str] = "lists") -> dict[str, Any]:
    """The JSON of `cdm simulate`: the scenario, the m-IPD run and, with --baseline pi, the PI's;
    traces "lists" (JSON), "arrays" (plots) or None (left out, to be streamed)."""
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
            "torque_max": run.scenario.torque_max,
            "anti_windup": run.scenario.anti_windup if run.scenario.torque_max else None,
            "tracking_time_s": run.scenario.tracking_time_s,
            "duration_s": float(run.trace.t[-1]), "step_s": run.trace.step_s, "samples": int(run.trace.t.size),
        },
        "metrics": run_metrics_to_dict(run.metrics),
    }
    if traces is not None:
        data["trace"] = trace_to_dict(run.trace, traces == "arrays")
    if baseline is not None:
        pi, pi_run = baseline
        data["baseline"] = {
            "controller": "pi",
            "gains": {"kp": pi.kp, "ki": pi.ki, "kt": pi.kt, "alpha": pi.alpha},
            "alpha_chosen": pi.chosen,
            "tracking_time_s": pi_run.scenario.tracking_time_s,
            "metrics": run_metrics_to_dict(pi_run.metrics),
        }
        if traces is not None:
            data["baseline"]["trace"] = trace_to_dict(pi_run.trace, traces == "arrays")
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
                         + (f", torque command limit {text_cell(s['torque_max'])} {torque} ({s['anti_windup']} anti-windup)" if s["torque_max"] else "")),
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
    return [table, Text(f"{s['samples']} samples, step {text_cell(s['step_s'], time)}; "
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
