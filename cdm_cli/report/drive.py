"""The drive as built, as plain data and tables: `actual`, `disturbance` and `cdm simulate`."""

from __future__ import annotations

import csv
import io
import json
import math
from typing import TYPE_CHECKING, Any

from .encode import change_percent, csv_cell, json_number, share_percent, signed_change, text_cell
from .serialize import metrics_to_dict

if TYPE_CHECKING:
    from rich.table import Table
    from rich.text import Text


def measured_plant(spec_plant) -> dict[str, Any] | None:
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
        "delay_margin_s": json_number(margins.delay_margin),
        "delay_margin_frequency_rad_s": json_number(margins.delay_margin_frequency_rad_s),
        "stable": margins.stable,
    }


def delay_margin_cell(robustness: dict[str, Any], unit: str = "") -> str:
    """The delay margin as a table cell: null is unbounded for a stable loop (no gain crossing)."""
    if robustness["delay_margin_s"] is None:
        return "inf (no gain crossing)" if robustness["stable"] else text_cell(None)
    return text_cell(robustness["delay_margin_s"], unit)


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
        return {
            "peak_deviation": json_number(m.peak_deviation),
            "peak_time_s": json_number(m.peak_time_s),
            "recovery_time_s": json_number(m.recovery_time_s),
            "iae": json_number(m.iae),
        }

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
        data["actual"]["requirements"] = [
            {"name": c.name, "limit": c.limit, "value": json_number(c.value), "met": c.met} for c in drive.checks
        ]
    data["disturbance"] = (
        None
        if drive.disturbance is None
        else disturbance_to_dict(drive.disturbance, drive.load_torque, "ideal" if actual is None else "actual")
    )
    held = drive.load_within_torque_limit
    if data["disturbance"] is not None:
        data["disturbance"]["torque_max"] = drive.torque_max
        data["disturbance"]["load_within_torque_limit"] = held


def drive_tables(data: dict[str, Any]) -> list[Text | Table]:
    """Ideal beside actual (when there is an actual plant), then the load-torque step."""
    from rich.table import Table
    from rich.text import Text

    out: list[Text | Table] = []
    if data["plant"].get("form") == "measured":
        p = data["plant"]["physical"]
        out.append(
            Text(
                f"measured plant: Jm {text_cell(p['Jm'], 'kg m^2')}, derived Jl {text_cell(p['Jl'], 'kg m^2')}, "
                f"Ks {text_cell(p['Ks'], 'N m/rad')} (q = (omega_a/omega_r)^2, Jl = Jm (1/q - 1), Ks = Jl omega_a^2)"
            )
        )
    actual = data.get("actual")
    if actual is not None:
        p = actual["plant"]
        table = Table(
            title=(
                f"ideal plant and the drive as built (cs {text_cell(p['cs'])}, bl {text_cell(p['bl'])}, "
                f"torque lag {text_cell(p['torque_lag_s'], 's')}, delay {text_cell(p['delay_s'], 's')})"
            ),
            title_justify="left",
        )
        for column in ("quantity", "ideal", "actual"):
            table.add_column(column, justify="left" if column == "quantity" else "right")
        ideal, real = data["robustness"], actual["robustness"]
        table.add_row("closed loop stable", text_cell(ideal["stable"]), text_cell(real["stable"]))
        table.add_row("phase margin, deg", text_cell(ideal["phase_margin_deg"]), text_cell(real["phase_margin_deg"]))
        table.add_row("gain margin", text_cell(ideal["gain_margin"]), text_cell(real["gain_margin"]))
        table.add_row(
            "Ms, Mt",
            f"{text_cell(ideal['ms'])}, {text_cell(ideal['mt'])}",
            f"{text_cell(real['ms'])}, {text_cell(real['mt'])}",
        )
        table.add_row("delay margin, s", delay_margin_cell(ideal), delay_margin_cell(real))
        for output in ("load", "drive"):
            a, b = data["response"][output], actual["response"][output]
            table.add_row(f"{output}: rise 10-90 %, s", text_cell(a["rise_time_s"]), text_cell(b["rise_time_s"]))
            table.add_row(
                f"{output}: settling 2 %, s", text_cell(a["settling_time_s"]), text_cell(b["settling_time_s"])
            )
            table.add_row(f"{output}: overshoot, %", text_cell(a["overshoot_pct"]), text_cell(b["overshoot_pct"]))
        out.append(table)
    disturbance = data.get("disturbance")
    if disturbance is not None:
        # the normalized model (13) has no units: torque, speed and time are all normalized
        normalized = data["plant"]["form"] == "normalized"
        torque, speed, time, angle = ("", "", "", "") if normalized else ("N m", "rad/s", "s", "rad")
        where = "normalized plant, all figures normalized" if normalized else f"{disturbance['plant']} plant"
        table = Table(
            title=f"load-torque step of {text_cell(disturbance['load_torque'], torque)} ({where})", title_justify="left"
        )
        for column in ("speed", "peak deviation", "at", "recovery 2 %", "IAE"):
            table.add_column(column, justify="right")
        for output in ("load", "drive"):
            m = disturbance[output]
            table.add_row(
                output,
                text_cell(m["peak_deviation"], speed),
                text_cell(m["peak_time_s"], time),
                text_cell(m["recovery_time_s"], time),
                text_cell(m["iae"], angle),
            )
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
            cells = map(repr, column[start : start + _TRACE_ROWS].tolist())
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
        cells = [map(repr, c[start : start + _TRACE_ROWS].tolist()) for c in columns]
        yield "".join(",".join(row) + "\n" for row in zip(*cells))


def run_metrics_to_dict(metrics) -> dict[str, Any]:
    data = {
        "load": metrics_to_dict(metrics.load),
        "drive": metrics_to_dict(metrics.drive),
        "motor_torque_peak": json_number(metrics.motor_torque_peak),
        "saturated": metrics.saturated,
        "oscillation": dict(metrics.oscillation),
    }
    if metrics.disturbance is not None:
        data["disturbance"] = {
            k: {
                "peak_deviation": json_number(m.peak_deviation),
                "peak_time_s": json_number(m.peak_time_s),
                "recovery_time_s": json_number(m.recovery_time_s),
                "iae": json_number(m.iae),
            }
            for k, m in metrics.disturbance.items()
        }
    return data


def simulation_to_dict(name, design, run, baseline=None, traces: str | None = "lists") -> dict[str, Any]:
    """The JSON of `cdm simulate`: the scenario, the m-IPD run and, with --baseline pi, the PI's;
    traces "lists" (JSON), "arrays" (plots) or None (left out, to be streamed)."""
    data = {
        "name": name,
        "controller": design.controller,
        "gains": {k: float(getattr(design.physical_gains, k)) for k in ("Kp", "Ki", "Kd", "Td")},
        "plant": {
            "Jm": run.plant.Jm,
            "Jl": run.plant.Jl,
            "Ks": run.plant.Ks,
            **drive_to_dict(run.plant),
            # the normalized model (13) has no units: its times, speeds and torques are normalized
            "time_unit": "normalized" if design.plant.normalized else "s",
        },
        "scenario": {
            "reference": run.scenario.reference,
            "load_torque": run.scenario.load_torque,
            "load_at_s": run.trace.load_at_s if run.scenario.load_torque else None,
            "torque_max": run.scenario.torque_max,
            "anti_windup": run.scenario.anti_windup if run.scenario.torque_max else None,
            "tracking_time_s": run.scenario.tracking_time_s,
            "duration_s": float(run.trace.t[-1]),
            "step_s": run.trace.step_s,
            "samples": int(run.trace.t.size),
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


def sampled_actual_to_dict(actual, checks, all_met: bool) -> dict[str, Any]:
    """`discrete.actual` of cdm design: the controller as exported on the drive as built, sampled;
    `all_met` is the API's verdict (api.drive.sampled_as_built_met)."""
    m = actual.margins

    def number(name):
        return json_number(getattr(m, name)) if m is not None else None

    data: dict[str, Any] = {
        "controller": "tustin (as cdm export writes it)",
        "computation_delay_samples": actual.computation_delay,
        "stable": actual.stable,
        "largest_pole_magnitude": actual.largest_pole_magnitude,
        # An unstable loop has no margins: null, not the numbers of a loop that does not settle.
        "robustness": {
            "phase_margin_deg": number("phase_margin_deg"),
            "phase_margin_frequency_rad_s": number("phase_margin_frequency_rad_s"),
            "gain_margin": number("gain_margin"),
            "gain_margin_frequency_rad_s": number("gain_margin_frequency_rad_s"),
            "ms": number("ms"),
            "mt": number("mt"),
            "delay_margin_s": json_number(actual.delay_margin_s),
            "delay_margin_samples": json_number(actual.delay_margin_samples),
        },
        "response": {"load": metrics_to_dict(actual.load), "drive": metrics_to_dict(actual.drive)},
        "disturbance": None
        if actual.disturbance is None
        else {
            "load_torque": actual.load_torque,
            **{
                k: {
                    "peak_deviation": json_number(d.peak_deviation),
                    "peak_time_s": json_number(d.peak_time_s),
                    "recovery_time_s": json_number(d.recovery_time_s),
                    "iae": json_number(d.iae),
                }
                for k, d in actual.disturbance.items()
            },
        },
        "requirements": [
            {"name": c.name, "limit": c.limit, "value": json_number(c.value), "met": c.met} for c in checks
        ],
        "warnings": list(actual.warnings),
    }
    data["all_met"] = all_met
    return data


SAMPLED_TRACE_COLUMNS = ("measured_speed", "torque_command", "saturated")


def sampled_run_to_dict(data: dict[str, Any], sampled, trace) -> None:
    """With a sample time: the controller's samples in the trace, the anti-windup by name, and
    `sampled` (the controller as exported, its computation delay, the sampled loop's stability)."""
    controller = sampled.controller
    data["trace"].update(
        {
            "measured_speed": trace.measured_speed.tolist(),
            "torque_command": trace.torque_command.tolist(),
            "saturated": trace.saturated.tolist(),
        }
    )
    data["scenario"]["anti_windup"] = controller.anti_windup if controller.limited else None
    data["sampled"] = {
        "sample_time_s": controller.sample_time_s,
        "computation_delay_samples": sampled.computation_delay,
        "discretization": "tustin",
        "anti_windup": controller.anti_windup if controller.limited else None,
        "tracking_time_s": controller.tracking_time
        if controller.limited and controller.anti_windup == "back-calculation"
        else None,
        "constants": {k.name: k.value for k in controller.constants()},
        "stable": sampled.stable,
        "largest_pole_magnitude": sampled.largest_pole_magnitude,
    }


def simulation_csv(data: dict[str, Any]) -> str:
    """One row per sample; with a baseline its columns follow, prefixed `pi_`; with a sample time the
    controller's samples follow (measured_speed, torque_command, saturated)."""
    names = list(TRACE_COLUMNS) + [n for n in SAMPLED_TRACE_COLUMNS if "sampled" in data]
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
    table = Table(
        title=(
            f"simulation: reference {text_cell(s['reference'])} {speed}"
            + (
                f", load {text_cell(s['load_torque'])} {torque} at {text_cell(s['load_at_s'], time)}"
                if s["load_at_s"] is not None
                else ""
            )
            + (
                f", torque limit {text_cell(s['torque_max'])} {torque} ({s['anti_windup']} anti-windup)"
                if s["torque_max"]
                else ""
            )
        ),
        title_justify="left",
    )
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
            row(
                f"{output}: load-step peak deviation, {speed}",
                lambda m, o=output: m["disturbance"][o]["peak_deviation"],
            )
            row(f"{output}: load-step recovery 2 %, {time}", lambda m, o=output: m["disturbance"][o]["recovery_time_s"])
    if "sampled" in data:
        sampled = data["sampled"]
        row_label = "sampled loop stable (largest |z|)"
        table.add_row(row_label, f"{text_cell(sampled['stable'])} ({sampled['largest_pole_magnitude']:.6g})")
        anti_windup = s["anti_windup"] or "no limit"
        out = [
            table,
            Text(
                f"{s['samples']} samples of the controller sampled every "
                f"{text_cell(s['step_s'], time)} (Tustin, computation delay "
                f"{sampled['computation_delay_samples']} samples, anti-windup {anti_windup}); "
                "the whole trace is in --format json or csv"
            ),
        ]
    else:
        out = [
            table,
            Text(
                f"{s['samples']} samples, step {text_cell(s['step_s'], time)}; "
                "the whole trace is in --format json or csv"
            ),
        ]
    if data.get("varied"):
        changes = ", ".join(f"{k[: -len('_change_pct')]} {v:+.4g} %" for k, v in data["varied"].items())
        out.insert(0, Text(f"the nominal controller on a changed drive ({changes}); nothing designed again"))
    return out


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


def as_built_sweep_columns(rows: dict, size: int, normalized: bool) -> dict:
    """`as_built_*` columns of a sweep with a spec's drive as built: each point's own design on its
    plant with the spec's damping, friction, torque lag and delay (rows: {index: AsBuiltRow})."""
    import numpy as np

    speed = "" if normalized else "_rad_s"
    names = [
        "stable",
        "phase_margin_deg",
        "gain_margin",
        "ms",
        "mt",
        "load_overshoot_pct",
        "load_settling_time_s",
        f"load_step_peak{speed}",
    ]
    columns = {f"as_built_{n}": np.full(size, np.nan) for n in names}
    columns["as_built_stable"] = np.zeros(size, dtype=bool)
    for k, row in rows.items():
        flat = _figures_to_dict("as_built", row, normalized)
        for n in names:
            value = flat[f"as_built_{n}"]
            columns[f"as_built_{n}"][k] = value if n == "stable" else (np.nan if value is None else value)
    return columns


def add_disturbance_to_variations(rows: list, values: list, normalized: bool) -> None:
    """The load-step peak of each varied plant beside its other figures."""
    key = "load_disturbance_peak" if normalized else "load_disturbance_peak_rad_s"
    for row, value in zip(rows, values):
        row[key] = json_number(value) if value is not None else None


# -- cdm vary on a design spec: the ideal plant and the drive as built, row by row ----------------
VARY_LOOPS = (("ideal", "ideal"), ("as_built", "as built"), ("sampled", "sampled"))


def vary_meta(setup) -> dict[str, Any]:
    """The fields of `cdm vary`'s JSON beside its rows (api.VarySetup)."""
    plan = setup.plan
    parameters = []
    for p in plan.parameters:
        entry = {"name": p.name, "nominal": plan.nominal.value(p.name), "distribution": p.distribution}
        if p.distribution == "normal":
            entry["sigma_pct"] = 100 * p.sigma
        else:
            entry.update({"low_pct": 100 * p.low, "high_pct": 100 * p.high})
        parameters.append(entry)
    return {
        "name": setup.spec.name,
        "controller": setup.design.controller,
        "mode": "grid" if plan.samples is None else "monte-carlo",
        "parameters": parameters,
        "points": plan.points if plan.samples is None else None,
        "samples": plan.samples,
        "seed": plan.seed if plan.samples is not None else None,
        "block_size": plan.block_size,
        "time_unit": "normalized" if setup.design.plant.normalized else "s",
        "requirements": {k: v for k, v in vars(plan.requirements).items() if v is not None},
        "target": None
        if plan.target is None
        else {"rise_time_s": plan.target.rise_time_s, "output": plan.target.output},
        "torque_max": plan.torque_max,
        "sampled": None
        if plan.sampled is None
        else {
            "controller": "tustin (as cdm export writes it)",
            "sample_time_s": plan.sampled.controller.sample_time_s,
            "computation_delay_samples": plan.sampled.computation_delay,
        },
    }


def _figures_to_dict(prefix: str, figures, normalized: bool) -> dict[str, Any]:
    """The flat columns of one loop of a row (asbuilt_rows.AsBuiltRow): `prefix_...`."""
    if figures is None:
        return _loop_columns(prefix, normalized)
    actual = figures.actual
    m = actual.margins
    # the delay margin: null where unbounded (no gain crossing)
    return _loop_columns(prefix, normalized, m.stable, m, m.delay_margin, actual, figures.disturbance)


def _loop_columns(
    prefix: str,
    normalized: bool,
    stable: bool | None = None,
    margins: Any = None,
    delay_margin: float | None = None,
    steps: Any = None,
    disturbance: dict | None = None,
) -> dict[str, bool | float | None]:
    """The flat columns of one loop: `prefix_stable`, the margins (of a stable loop), the `load_`/`drive_`
    step metrics of `steps` and the load step's figures; all null where the loop was not computed."""
    speed = "" if normalized else "_rad_s"
    keys = ["stable", "phase_margin_deg", "gain_margin", "ms", "mt", "delay_margin_s"]
    keys += [f"{o}_{m}" for o in ("load", "drive") for m in ("rise_time_s", "settling_time_s", "overshoot_pct")]
    keys += [f"load_step_peak{speed}", "load_step_recovery_time_s", "load_step_drive_peak" + speed]
    out: dict[str, bool | float | None] = {f"{prefix}_{k}": None for k in keys}
    out[f"{prefix}_stable"] = stable
    if stable and margins is not None:
        for k in ("phase_margin_deg", "gain_margin", "ms", "mt"):
            out[f"{prefix}_{k}"] = json_number(getattr(margins, k))
        out[f"{prefix}_delay_margin_s"] = json_number(delay_margin)
    for o in ("load", "drive"):
        metrics = None if steps is None else getattr(steps, o)
        if metrics is not None:
            for k in ("rise_time_s", "settling_time_s", "overshoot_pct"):
                out[f"{prefix}_{o}_{k}"] = json_number(getattr(metrics, k))
    if disturbance is not None:
        out[f"{prefix}_load_step_peak{speed}"] = json_number(disturbance["load"].peak_deviation)
        out[f"{prefix}_load_step_recovery_time_s"] = json_number(disturbance["load"].recovery_time_s)
        out[f"{prefix}_load_step_drive_peak{speed}"] = json_number(disturbance["drive"].peak_deviation)
    return out


def _sampled_figures_to_dict(actual, normalized: bool) -> dict[str, Any]:
    """The `sampled_` columns of a row: the columns of `_figures_to_dict` for the sampled loop
    (core.drive.sampled_loop.SampledActual; all null when not computed), and the delay margin in samples."""
    if actual is None:
        return {**_loop_columns("sampled", normalized), "sampled_delay_margin_samples": None}
    out: dict[str, Any] = _loop_columns(
        "sampled", normalized, actual.stable, actual.margins, actual.delay_margin_s, actual, actual.disturbance
    )
    stable = actual.stable and actual.margins is not None
    out["sampled_delay_margin_samples"] = json_number(actual.delay_margin_samples) if stable else None
    return out


def _check_columns(prefix: str, checks, plan) -> dict[str, Any]:
    """`prefix_target_met` and `prefix_torque_within_limit` where the plan has a target and a torque
    limit (null where the loop was not computed)."""
    found = {c.name: c.met for c in checks}
    out: dict[str, Any] = {}
    if plan.target is not None:
        out[f"{prefix}_target_met"] = found.get("target_rise_time_s")
    if plan.torque_max is not None:
        out[f"{prefix}_torque_within_limit"] = found.get("torque_max")
    return out


def vary_row_to_dict(row, names, normalized: bool, plan=None) -> dict[str, Any]:
    """One row of `cdm vary` (core.drive.vary.VaryRow) as flat columns: the changes, the drive, the ideal
    plant's figures (`ideal_`), the drive as built's (`as_built_`), with a sample time the sampled
    controller's on the drive as built (`sampled_`), each loop's peak motor torque of the load step
    and, given the plan (core.drive.vary.VaryPlan), the target and torque-limit verdicts; met and failed."""
    out: dict[str, Any] = {"index": row.index}
    for name, change in zip(names, row.changes):
        out[f"{name}_change_pct"] = change_percent(change)
    plant = row.plant
    fields = ("Jm", "Jl", "Ks") + ("cs", "bl", "torque_lag_s", "delay_s")
    for field in fields:
        out[field] = None if plant is None else getattr(plant, field)
    out["q"] = None if plant is None else plant.Jm / (plant.Jm + plant.Jl)
    torque = "load_step_torque_peak" + ("" if normalized else "_nm")
    for prefix, figures, checks in (
        ("ideal", row.ideal, row.ideal_checks),
        ("as_built", row.as_built, row.as_built_checks),
    ):
        out.update(_figures_to_dict(prefix, figures, normalized))
        out[f"{prefix}_{torque}"] = None if figures is None else json_number(figures.load_step_torque_peak)
        if plan is not None:
            out.update(_check_columns(prefix, checks, plan))
    if plan is not None and plan.sampled is not None:
        out.update(_sampled_figures_to_dict(row.sampled, normalized))
        out[f"sampled_{torque}"] = None if row.sampled is None else json_number(row.sampled.load_step_torque_peak)
        out.update(_check_columns("sampled", row.sampled_checks, plan))
    out["met"] = row.met
    out["failed"] = "; ".join(row.failed)
    return out


def vary_summary_to_dict(summary, names) -> dict[str, Any]:
    """core.drive.vary.VarySummary as plain data: counts, the share met, and the worst case of each figure."""
    return {
        "rows": summary.rows,
        "met": summary.met,
        "share_met": summary.share_met,
        "unstable_ideal": summary.unstable_ideal,
        "unstable_as_built": summary.unstable_as_built,
        "unstable_sampled": summary.unstable_sampled,
        "sampled_not_computed": summary.sampled_refused,
        "invalid": summary.invalid,
        "worst": [
            {
                "loop": w.loop,
                "metric": w.metric,
                "value": json_number(w.value),
                "index": w.index,
                "changes_pct": None if w.changes is None else {n: change_percent(c) for n, c in zip(names, w.changes)},
            }
            for w in summary.worst
        ],
    }


_VARY_SHORT = {
    "phase_margin_deg": "PM deg",
    "ms": "Ms",
    "load_overshoot_pct": "OS load %",
    "load_step_peak": "load step peak",
}


def vary_tables(meta: dict[str, Any], rows: list[dict[str, Any]], summary: dict[str, Any], total: int) -> list:
    """The rows (at most the first 30) with the ideal and the as-built figures side by side, then the summary."""
    return vary_row_tables(meta, rows, total) + vary_summary_tables(summary, meta["time_unit"] == "normalized")


def vary_row_tables(meta: dict[str, Any], rows: list[dict[str, Any]], total: int) -> list:
    """The rows (at most the first 30) with the ideal and the as-built figures side by side."""
    from rich.table import Table
    from rich.text import Text

    names = [p["name"] for p in meta["parameters"]]
    normalized = meta["time_unit"] == "normalized"
    speed = "" if normalized else "_rad_s"
    table = Table(
        title=f"fixed {meta['controller']} controller, {', '.join(names)} varied ({meta['mode']})"
        + (", times normalized" if normalized else ""),
        title_justify="left",
    )
    loops = [(key, label) for key, label in VARY_LOOPS if key != "sampled" or meta.get("sampled")]
    columns = [("PM deg", "phase_margin_deg"), ("Ms", "ms"), ("OS %", "load_overshoot_pct")]
    columns.append(("load step", f"load_step_peak{speed}"))
    if meta.get("torque_max") is not None:  # where the limit would bite on the linear load step
        columns.append(
            ("T peak" + ("" if normalized else " N m"), "load_step_torque_peak" + ("" if normalized else "_nm"))
        )
    for name in names:
        table.add_column(f"{name} %", justify="right")
    for label, _ in columns:
        for _, loop_label in loops:
            table.add_column(f"{label} {loop_label}", justify="right")
    table.add_column("met")
    for row in rows[:30]:
        cells = [signed_change(row[f"{n}_change_pct"]) for n in names]
        for _, key in columns:
            cells += [_short(row[f"{loop}_{key}"], row[f"{loop}_stable"]) for loop, _ in loops]
        cells.append("yes" if row["met"] else "no: " + row["failed"])
        table.add_row(*cells)
    out: list = [table]
    if total > 30:
        out.append(Text(f"the first 30 of {total} rows; --format csv or json gives every row"))
    return out


def _short(value, stable) -> str:
    if stable is False:
        return "unstable"
    return "-" if value is None else f"{value:.4g}"


def vary_summary_tables(summary: dict[str, Any], normalized: bool) -> list:
    """Worst case per figure, ideal beside as built, with the row that gives it; the share met."""
    from rich.table import Table
    from rich.text import Text

    table = Table(title="worst case over the stable rows (row index)", title_justify="left")
    sampled = summary.get("unstable_sampled") is not None
    loops = [(key, label) for key, label in VARY_LOOPS if key != "sampled" or sampled]
    for column in ["figure"] + [label for _, label in loops]:
        table.add_column(column, justify="left" if column == "figure" else "right")
    worst = {(w["loop"], w["metric"]): w for w in summary["worst"]}
    unit = "" if normalized else " s"
    labels = {
        "phase_margin_deg": "phase margin, deg (least)",
        "gain_margin": "gain margin (least)",
        "ms": "Ms (largest)",
        "mt": "Mt (largest)",
        "delay_margin_s": "delay margin" + unit + " (least)",
        "load_overshoot_pct": "load overshoot, %",
        "load_rise_time_s": "load rise 10-90 %" + unit,
        "load_settling_time_s": "load settling 2 %" + unit,
        "drive_overshoot_pct": "drive overshoot, %",
        "drive_rise_time_s": "drive rise 10-90 %" + unit,
        "load_step_peak": "load-step peak" + ("" if normalized else ", rad/s"),
        "load_step_recovery_time_s": "load-step recovery 2 %" + unit,
        "load_step_torque_peak": "load-step motor torque peak" + ("" if normalized else ", N m"),
    }
    for metric, label in labels.items():
        cells = []
        for loop, _ in loops:
            w = worst[(loop, metric)]
            cells.append("-" if w["value"] is None else f"{w['value']:.4g} ({w['index']})")
        table.add_row(label, *cells)
    share = (
        f"{summary['met']} of {summary['rows']} drives ({share_percent(summary['met'], summary['rows'])}) "
        "meet the spec; "
        f"unstable: {summary['unstable_ideal']} ideal, {summary['unstable_as_built']} as built"
        + (f", {summary['unstable_sampled']} sampled" if sampled else "")
    )
    if summary.get("sampled_not_computed"):
        share += f"; {summary['sampled_not_computed']} sampled loops not computed"
    if summary["invalid"]:
        share += f"; {summary['invalid']} changes make no drive"
    return [table, Text(share)]


def vary_json_blocks(meta: dict[str, Any], blocks, tail) -> Any:
    """`cdm vary`'s JSON, {meta..., "rows": [...], "summary": ..., "all_met": ...}, as text one block of
    rows at a time; tail() gives the fields after the rows once every block has passed."""
    import json

    from .encode import json_safe

    head = json.dumps(json_safe(meta), indent=2, allow_nan=False)
    yield head[:-2] + ',\n  "rows": ['
    first = True
    for rows in blocks:
        if rows:
            text = ",\n    ".join(json.dumps(json_safe(r), allow_nan=False) for r in rows)
            yield ("\n    " if first else ",\n    ") + text
            first = False
    end = json.dumps(json_safe(tail()), indent=2, allow_nan=False)
    yield ("\n  ]," if not first else "],") + end[1:] + "\n"


def vary_csv_blocks(blocks) -> Any:
    """The rows of `cdm vary` as CSV, one block of text at a time (one header line)."""
    header = None
    for rows in blocks:
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        for row in rows:
            if header is None:
                header = list(row)
                writer.writerow(header)
            writer.writerow([csv_cell(row[k]) for k in header])
        yield buffer.getvalue()
