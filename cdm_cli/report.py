"""Results -> plain data (JSON, CSV, Markdown) and rich tables. Knows nothing of the numerics.

One rule for NaN and +-inf (undefined or unbounded) in every encoder: null in JSON, an empty
cell in CSV, and "—" in tables and Markdown.
"""

from __future__ import annotations

import csv
import io
import json
import math
from typing import Any, Iterable, Iterator

from .core.assessment import Assessment
from .core.response import StepMetrics
from .core.ratios import lipatov_sokolov
from .core.twomass import TwoMassDesign, MipdGains


def _number(value: float | None) -> float | None:
    """JSON has no inf or NaN: both become null (documented as 'unbounded / undefined')."""
    if value is None or not math.isfinite(value):
        return None
    return float(value)


def _gains(g: MipdGains) -> dict[str, float]:
    return {"Kp": float(g.Kp), "Ki": float(g.Ki), "Kd": float(g.Kd), "Td": float(g.Td)}


def _metrics(m: StepMetrics | None) -> dict[str, Any]:
    if m is None:
        return {"rise_time_s": None, "settling_time_s": None, "overshoot_pct": None, "peak_time_s": None}
    return {
        "rise_time_s": _number(m.rise_time_s),
        "settling_time_s": _number(m.settling_time_s),
        "overshoot_pct": _number(m.overshoot_pct),
        "peak_time_s": _number(m.peak_time_s),
    }


def design_to_dict(name: str | None, design: TwoMassDesign, assessment: Assessment) -> dict[str, Any]:
    plant, tau, margins = design.plant, design.tau, assessment.margins
    physical = None if plant.normalized else {"Jm": plant.Jm, "Jl": plant.Jl, "Ks": plant.Ks}
    target = assessment.target
    reachable = target.reachable if target else None
    roots = tau.chosen in ("tau1", "tau2")  # tau1, tau2 are the roots of (32): m-IPD only
    return {
        "name": name,
        "controller": design.controller,
        "free": list(design.free),
        "plant": {
            "form": "normalized" if plant.normalized else "physical",
            "q": plant.q,
            "omega_a": plant.omega_a,
            "omega_r": plant.omega_r,
            "physical": physical,
            "time_unit": "normalized" if plant.normalized else "s",
        },
        "gamma": list(design.gamma),
        "tau": {
            "tau1": tau.tau1 if roots else None,
            "tau2": tau.tau2 if roots else None,
            "chosen": tau.chosen,
            "value": tau.value,
            "min": _number(tau.tau_min),
            "max": _number(tau.tau_max),
            "physical_s": None if plant.normalized else design.tau_physical_s,
            "reason": tau.reason,
        },
        "coefficients": list(design.coefficients),
        "gains": {"normalized": _gains(design.gains),
                  "physical": None if plant.normalized else _gains(design.physical_gains)},
        "response": {"load": _metrics(assessment.load), "drive": _metrics(assessment.drive)},
        "robustness": {
            "phase_margin_deg": _number(margins.phase_margin_deg),
            "phase_margin_frequency_rad_s": _number(margins.phase_margin_frequency_rad_s),
            "gain_margin": _number(margins.gain_margin),
            "gain_margin_db": _number(20 * math.log10(margins.gain_margin)) if margins.gain_margin else None,
            "gain_margin_frequency_rad_s": _number(margins.gain_margin_frequency_rad_s),
            "gain_margin_lower": _number(margins.gain_margin_lower),
            "gain_crossings_rad_s": [_number(w) for w in margins.gain_crossings_rad_s],
            "phase_margins_deg": [_number(p) for p in margins.phase_margins_deg],
            "ms": _number(margins.ms),
            "ms_frequency_rad_s": _number(margins.ms_frequency_rad_s),
            "mt": _number(margins.mt),
            "mt_frequency_rad_s": _number(margins.mt_frequency_rad_s),
            "stable": margins.stable,
            "closed_loop_poles": [None if p is None else [p.real, p.imag] for p in margins.closed_loop_poles],
            "closed_loop_poles_note": margins.closed_loop_poles_note,
        },
        "target": None
        if target is None
        else {
            "output": target.output,
            "rise_time_s": target.rise_time_s,
            "achieved_rise_time_s": _number(target.achieved_rise_time_s),
            "met": target.met,
            "note": target.note,
            "reachable_rise_time_s": [list(i) for i in reachable.intervals] if reachable else None,
            "unstable_tau": [list(i) for i in reachable.unstable_tau] if reachable else None,
        },
        "lipatov_sokolov": {
            name: {"holds": v.holds, "index": v.index, "conclusion": v.conclusion}
            for name, v in lipatov_sokolov(design.gamma).items()
        },
        "requirements": [
            {"name": c.name, "limit": c.limit, "value": _number(c.value), "met": c.met} for c in assessment.checks
        ],
        "warnings": list(assessment.warnings),
        "degenerate": assessment.degenerate,
        "all_met": assessment.all_met,
        "assignment_error": design.assignment_error,
    }


def _finite(data: Any) -> Any:
    """NaN and inf become None (JSON null: undefined or unbounded), everywhere in the structure."""
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {k: _finite(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [_finite(v) for v in data]
    return data


def to_json(data: Any) -> str:
    return json.dumps(_finite(data), indent=2, allow_nan=False) + "\n"


def _flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    """Nested mappings -> dotted keys; a list stays one value (one CSV cell, JSON-encoded)."""
    flat: dict[str, Any] = {}
    if isinstance(data, dict):
        for key, value in data.items():
            flat.update(_flatten(value, f"{prefix}.{key}" if prefix else str(key)))
    else:
        flat[prefix] = data
    return flat


def csv_cell(value: Any) -> Any:
    """A CSV cell: true/false, lists as JSON (null inside), NaN, inf and None as an empty cell."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        return ""
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(_finite(value), allow_nan=False)
    return value


def to_csv_rows(rows: list[dict[str, Any]]) -> str:
    """CSV with one header line; nested keys are joined with dots (`gains.physical.Kp`), lists JSON-encoded."""
    flat = [_flatten(r) for r in rows]
    header: list[str] = []
    seen: set[str] = set()
    for row in flat:
        for key in row:
            if key not in seen:
                seen.add(key)
                header.append(key)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=header, lineterminator="\n")
    writer.writeheader()
    for row in flat:
        writer.writerow({k: csv_cell(v) for k, v in row.items()})
    return buffer.getvalue()


NOT_A_NUMBER = "—"  # NaN, +-inf and None in tables and Markdown


def _fmt(value: Any, unit: str = "") -> str:
    if value is None:
        return NOT_A_NUMBER
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return NOT_A_NUMBER
        return f"{value:.6g}{(' ' + unit) if unit else ''}"
    return f"{value}{(' ' + unit) if unit else ''}"


def design_tables(data: dict[str, Any]) -> list:
    """rich renderables for the design report; a normalized plant's times are labelled normalized."""
    from rich.table import Table
    from rich.text import Text

    title = f"{data['controller']} design{': ' + data['name'] if data['name'] else ''}"
    plant = data["plant"]
    normalized = plant["form"] == "normalized"
    seconds = "" if normalized else "s"  # the unit of times in the cells
    rad_s = "" if normalized else "rad/s"
    summary = Table(title=title, show_header=False, title_justify="left")
    summary.add_column("quantity")
    summary.add_column("value")
    summary.add_row("inertia ratio q (12)", _fmt(plant["q"]))
    summary.add_row("omega_a, omega_r (10)" + (", normalized (w_a = 1)" if normalized else ""),
                    f"{_fmt(plant['omega_a'])}, {_fmt(plant['omega_r'], rad_s)}")
    summary.add_row("gamma", ", ".join(_fmt(g) for g in data["gamma"]))
    tau = data["tau"]
    if tau["chosen"] in ("tau1", "tau2"):  # the roots of (32); forced and free tau have none
        summary.add_row("tau_min, tau_max (30)-(31)", f"{_fmt(tau['min'])}, {_fmt(tau['max'])}")
        summary.add_row("tau1, tau2 (32)", f"{_fmt(tau['tau1'])}, {_fmt(tau['tau2'])}")
    elif tau["chosen"] == "free":
        summary.add_row("admissible tau", f"({_fmt(tau['min'])}, {_fmt(tau['max'])})")
    used = f"{tau['chosen']} = {_fmt(tau['value'])}"
    summary.add_row("tau used" + (" (normalized time)" if normalized else ""),
                    used if normalized else f"{used} ({_fmt(tau['physical_s'], 's')})")
    summary.add_row("why", Text(tau["reason"]))

    gains = Table(title="gains", title_justify="left")
    gains.add_column("gain")
    gains.add_column("normalized (26)", justify="right")
    if not normalized:
        gains.add_column("physical (15)-(18)", justify="right")
        gains.add_column("unit")
    units = {"Kp": "N m s/rad", "Ki": "N m/rad", "Kd": "N m s^2/rad", "Td": "s"}
    for key, unit in units.items():
        cells = [_fmt(data["gains"]["normalized"][key])]
        if not normalized:
            cells += [_fmt(data["gains"]["physical"][key]), unit]
        gains.add_row(key, *cells)

    response = Table(title="step response (reference -> speed; rise 10-90 %, settling 2 %)"
                     + (", normalized time" if normalized else ""), title_justify="left")
    response.add_column("output")
    unit = f" {seconds}" if seconds else ""  # units in the short headers, bare numbers in the cells
    for column in (f"rise{unit}", f"settling{unit}", "overshoot %"):
        response.add_column(column, justify="right")
    for output in ("load", "drive"):
        m = data["response"][output]
        response.add_row(output, _fmt(m["rise_time_s"]), _fmt(m["settling_time_s"]), _fmt(m["overshoot_pct"]))

    rob = data["robustness"]
    robustness = Table(title="robustness of the loop (35)" + (", normalized" if normalized else ""),
                       show_header=False, title_justify="left")
    robustness.add_column("quantity")
    robustness.add_column("value")
    robustness.add_row("closed loop stable", _fmt(rob["stable"]))
    robustness.add_row("phase margin", f"{_fmt(rob['phase_margin_deg'], 'deg')} at {_fmt(rob['phase_margin_frequency_rad_s'], rad_s)}")
    gm = "inf (no phase crossing)" if rob["gain_margin"] is None and rob["stable"] else _fmt(rob["gain_margin"])
    robustness.add_row("gain margin", gm + (f" ({_fmt(rob['gain_margin_db'], 'dB')})" if rob["gain_margin"] else ""))
    robustness.add_row("Ms = max|S|", f"{_fmt(rob['ms'])} at {_fmt(rob['ms_frequency_rad_s'], rad_s)}")
    robustness.add_row("Mt = max|T|", f"{_fmt(rob['mt'])} at {_fmt(rob['mt_frequency_rad_s'], rad_s)}")

    renderables: list = [summary, gains, response, robustness]
    checks = Table(title="target and requirements", title_justify="left")
    checks.add_column("check")
    checks.add_column("limit", justify="right")
    checks.add_column("value", justify="right")
    checks.add_column("met")
    target = data["target"]
    if target:
        checks.add_row(f"rise time ({target['output']})" + (", normalized" if normalized else ""),
                       _fmt(target["rise_time_s"], seconds), _fmt(target["achieved_rise_time_s"], seconds), _fmt(target["met"]))
    for check in data["requirements"]:
        checks.add_row(check["name"] + (", normalized" if normalized and check["name"].endswith("_s") else ""),
                       _fmt(check["limit"]), _fmt(check["value"]), _fmt(check["met"]))
    if data.get("degenerate"):
        checks.add_row("not degenerate", "PM >= 1 deg, Ms, Mt <= 100",
                       f"PM {_fmt(rob['phase_margin_deg'])}, Ms {_fmt(rob['ms'])}, Mt {_fmt(rob['mt'])}", _fmt(False))
    if checks.row_count:
        renderables.append(checks)
    if target and not target["met"]:
        renderables.append(Text("target " + target["note"]))
    elif target and target.get("reachable_rise_time_s"):
        renderables.append(Text("target " + target["note"]))
    for warning in data["warnings"]:
        renderables.append(Text("warning: " + warning, style="yellow"))
    return renderables


# -- sweeps ---------------------------------------------------------------------
def sweep_columns(result, parameter: str | None = None) -> dict[str, Any]:
    """Ordered columns of a sweep; `parameter` names the swept physical field, if any.

    Times without `_s` are normalized (t* = w_a t); with a physical sweep the
    physical gains and times in seconds follow.
    """
    import numpy as np

    from .core.assessment import degenerate_rows

    plants, omega_a = result.plants, np.broadcast_to(result.plants.omega_a, result.q_values.shape)
    columns: dict[str, Any] = {}
    if parameter:
        columns[parameter] = np.broadcast_to(getattr(plants, parameter), result.q_values.shape)
    columns.update({
        "q": result.q_values, "feasible": result.feasible,
        "tau1": result.tau1, "tau2": result.tau2, "tau": result.tau,
        "Kp": result.gains.Kp, "Ki": result.gains.Ki, "Kd": result.gains.Kd, "Td": result.gains.Td,
        "phase_margin_deg": result.phase_margin_deg, "gain_margin": result.gain_margin,
        "ms": result.ms, "mt": result.mt, "stable": result.stable,
        "degenerate": degenerate_rows(result.phase_margin_deg, result.ms, result.mt, result.stable),
        "load_overshoot_pct": result.load_overshoot_pct, "load_rise_time": result.load_rise_time,
        "load_settling_time": result.load_settling_time,
        "drive_overshoot_pct": result.drive_overshoot_pct, "drive_rise_time": result.drive_rise_time,
        "drive_settling_time": result.drive_settling_time,
    })
    if parameter:
        physical = result.physical_gains
        columns.update({
            "omega_a": omega_a, "omega_r": np.broadcast_to(plants.omega_r, omega_a.shape),
            "Kp_physical": physical.Kp, "Ki_physical": physical.Ki,
            "Kd_physical": physical.Kd, "Td_physical_s": physical.Td,
            "tau_s": np.where(result.feasible, result.tau / omega_a, np.nan),
            "load_rise_time_s": result.load_rise_time / omega_a,
            "load_settling_time_s": result.load_settling_time / omega_a,
            "drive_rise_time_s": result.drive_rise_time / omega_a,
            "drive_settling_time_s": result.drive_settling_time / omega_a,
        })
    return columns


def sweep_to_json(meta: dict[str, Any], columns: dict[str, Any]) -> str:
    """{..meta.., "rows": [{column: value}]}; NaN and inf become null."""
    return "".join(sweep_json_blocks(meta, [columns]))


def _column_text(values: Any, missing: str) -> list[str] | None:
    """The cells of one numeric or boolean column as text, as json and csv write them
    (floats by repr, booleans true/false), non-finite values as `missing`; None for any other
    column. A column at a time, not a cell at a time: a million-row sweep has 20 million cells."""
    import numpy as np

    values = np.asarray(values)
    if values.dtype == bool:
        return np.where(values, "true", "false").tolist()
    if values.dtype.kind in "iu":
        return [str(v) for v in values.tolist()]
    if values.dtype.kind != "f":
        return None
    finite = np.isfinite(values)
    cells = list(map(repr, values.tolist()))
    if not finite.all():
        for i in np.nonzero(~finite)[0].tolist():
            cells[i] = missing
    return cells


_TEXT_ROWS = 4_096  # rows formatted at a time: their cells are Python strings, 50 bytes each


def _row_slices(blocks: Iterable[dict[str, Any]]) -> Iterator[dict[str, Any]]:
    """The blocks of columns cut into pieces of at most _TEXT_ROWS rows (at least one piece per block)."""
    import numpy as np

    for columns in blocks:
        size = len(next(iter(columns.values()))) if columns else 0
        for start in range(0, max(size, 1), _TEXT_ROWS):
            yield {n: np.asarray(v)[start:start + _TEXT_ROWS] for n, v in columns.items()}


def sweep_json_blocks(meta: dict[str, Any], blocks: Iterable[dict[str, Any]]) -> Iterator[str]:
    """sweep_to_json of the concatenated blocks of columns, as text one block at a time
    (the same bytes): a long sweep is written as it is computed, never held whole."""
    import numpy as np

    meta = {k: _number(v) if isinstance(v, float) else v for k, v in meta.items()}
    head, tail = to_json({**meta, "rows": [0]}).rsplit("0", 1)
    yield head.rstrip(" ").rstrip("\n")
    first = True
    for columns in _row_slices(blocks):
        names = list(columns)
        cells = [_column_text(columns[n], "null") for n in names]
        if any(c is None for c in cells):  # a column of other values: json.dumps row by row
            lists = [np.asarray(columns[n]).tolist() for n in names]
            rows = [json.dumps({n: (None if isinstance(v, float) and not math.isfinite(v) else v)
                                for n, v in zip(names, values)}, indent=2, allow_nan=False).replace("\n", "\n    ")
                    for values in zip(*lists)]
        else:  # the layout of json.dumps(row, indent=2), indented by four
            keys = [json.dumps(n) + ": " for n in names]
            rows = ["{\n      " + ",\n      ".join(map(str.__add__, keys, values)) + "\n    }" for values in zip(*cells)]
        if rows:
            yield ("\n    " if first else ",\n    ") + ",\n    ".join(rows)
            first = False
    yield tail if not first else "]" + tail.split("]", 1)[1]


def sweep_to_csv(columns: dict[str, Any]) -> str:
    """One header line, one row per point; NaN and inf (an unbounded gain margin) are empty cells."""
    return "".join(sweep_csv_blocks([columns]))


def sweep_csv_blocks(blocks: Iterable[dict[str, Any]]) -> Iterator[str]:
    """sweep_to_csv of the concatenated blocks of columns, one block of text at a time."""
    import numpy as np

    header = True
    for columns in _row_slices(blocks):
        names = list(columns)
        cells = [_column_text(columns[n], "") for n in names]
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        if header:
            writer.writerow(names)
            header = False
        if any(c is None for c in cells):  # a column of other values: the csv module, cell by cell
            lists = [np.asarray(columns[n]).tolist() for n in names]
            writer.writerows([csv_cell(v) for v in values] for values in zip(*lists))
        elif cells and cells[0]:  # numbers and booleans need no quoting
            buffer.write("\n".join(map(",".join, zip(*cells))) + "\n")
        yield buffer.getvalue()


def sweep_table(meta: dict[str, Any], columns: dict[str, Any], limit: int = 25) -> list:
    """A rich table of at most `limit` evenly spaced rows of the sweep."""
    from rich.table import Table
    from rich.text import Text

    import numpy as np

    size = len(columns["q"])
    shown = np.unique(np.linspace(0, size - 1, min(size, limit)).round().astype(int))
    headers = {"q": "q", "feasible": "ok", "tau": "tau", "Kp": "Kp*", "Ki": "Ki*", "Kd": "Kd*", "Td": "Td*",
               "phase_margin_deg": "PM deg", "gain_margin": "GM", "ms": "Ms",
               "drive_overshoot_pct": "OS drive %", "drive_rise_time": "rise drive"}
    first = next(iter(columns))
    if first != "q":
        headers = {first: first, **headers}
    from rich import box

    table = Table(title=f"m-IPD sweep, gamma = {meta['gamma']}", title_justify="left",
                  box=box.SIMPLE_HEAD, pad_edge=False)
    for header in headers.values():
        table.add_column(header, justify="right")

    def short(value: Any) -> str:
        return f"{value:.4g}" if isinstance(value, float) and math.isfinite(value) else _fmt(value)

    for i in shown:
        table.add_row(*(short(columns[n][i].item()) for n in headers))
    notes = [table]
    if len(shown) < size:
        notes.append(Text(f"{len(shown)} of {size} rows shown; --format csv or json gives them all"))
    notes.append(Text(f"q bound of (34): {meta['q_bound']:.6g}; tau_min, tau_max = {_fmt(meta['tau_min'])}, {_fmt(meta['tau_max'])}"))
    return notes


# -- polynomial toolkit ---------------------------------------------------------
def step_summary(m: StepMetrics | None) -> dict[str, Any]:
    """Rise time, settling time and overshoot only: the columns of per-order tables."""
    metrics = _metrics(m)
    return {k: metrics[k] for k in ("rise_time_s", "settling_time_s", "overshoot_pct")}


def step_to_dict(m: StepMetrics | None) -> dict[str, Any]:
    return _metrics(m) | ({"peak": _number(m.peak), "final_value": _number(m.final_value)} if m else {})


def diagram_to_dict(coefficients, gamma, gamma_star, tau, overlays=None) -> dict[str, Any]:
    """What the coefficient diagram shows; `ac_ap`, `bc_bp` are the loop's parts (null for a bare polynomial)."""
    parts = {name: list(map(float, values)) for name, values, _ in overlays or []}
    return {
        "coefficients": [float(c) for c in coefficients],
        "gamma": [float(g) for g in gamma],
        "gamma_star": [float(g) for g in gamma_star],
        "tau": float(tau),
        "ac_ap": parts.get("Ac Ap"),
        "bc_bp": parts.get("Bc Bp"),
    }


def diagram_tables(d: dict[str, Any]) -> list:
    rows = [("coefficients (a_n .. a_0)", _list(d["coefficients"])),
            ("gamma_1 .. gamma_n-1 (eq. 4)", _list(d["gamma"])),
            ("gamma* (stability limits)", _list(d["gamma_star"])),
            ("tau = a1/a0 (eq. 5)", _fmt(d["tau"]))]
    if d["ac_ap"] is not None:
        rows += [("Ac Ap", _list(d["ac_ap"])), ("Bc Bp", _list(d["bc_bp"]))]
    return [_key_value_table("coefficient diagram", rows)]


def analysis_to_dict(a) -> dict[str, Any]:
    return {
        "coefficients": list(a.coefficients),
        "gamma": list(a.gamma),
        "tau": a.tau,
        "gamma_star": list(a.gamma_star),
        "beta": list(a.beta),
        "lipatov_sokolov": {
            name: {"holds": v.holds, "index": v.index, "conclusion": v.conclusion} for name, v in a.verdicts.items()
        },
        "stable": a.stable,
        # A root that is not certain to the digits printed is null, with the bound and a note.
        "roots": [{"re": None if r.value is None else r.value.real, "im": None if r.value is None else r.value.imag,
                   "damping": r.damping, "error_bound": _number(r.error_bound)} for r in a.roots],
        "roots_note": a.roots_note,
        "step": step_to_dict(a.step),
        "magnitude": {
            "monotone": a.magnitude.monotone,
            "peak_frequency_rad_s": a.magnitude.peak_frequency,
            "appendix_a": a.magnitude.appendix_a,
            "corollary_6": a.magnitude.corollary_6,
            "theorem_5": a.magnitude.theorem_5,
        },
    }


def _key_value_table(title: str, rows: list[tuple[str, str]]):
    from rich.table import Table

    table = Table(title=title, show_header=False, title_justify="left")
    table.add_column("quantity")
    table.add_column("value")
    for key, value in rows:
        table.add_row(key, value)
    return table


def _list(values) -> str:
    return ", ".join(_fmt(None if v is None else float(v)) for v in values)


def analysis_tables(d: dict[str, Any]) -> list:
    from rich.table import Table

    rows = [
        ("coefficients (a_n .. a_0)", _list(d["coefficients"])),
        ("gamma_1 .. gamma_n-1 (eq. 4)", _list(d["gamma"])),
        ("tau = a1/a0 (eq. 5)", _fmt(d["tau"])),
        ("gamma* (stability limits)", _list(d["gamma_star"])),
        ("beta_0 .. beta_n-1 (pulsatances)", _list(d["beta"])),
        ("Hurwitz stable (exact Routh)", _fmt(d["stable"])),
    ]
    verdicts = Table(title="Lipatov-Sokolov conditions (paper 001)", title_justify="left")
    for column in ("theorem", "condition holds", "index", "conclusion when it holds"):
        verdicts.add_column(column)
    for name, v in d["lipatov_sokolov"].items():
        verdicts.add_row(name, _fmt(v["holds"]), _fmt(v["index"]), v["conclusion"])
    roots = Table(title="roots", title_justify="left")
    for column in ("re", "im", "damping", "error bound"):
        roots.add_column(column, justify="right")
    for r in d["roots"]:
        roots.add_row(*("—" if r[k] is None else _fmt(r[k]) for k in ("re", "im", "damping")),
                      "none holds" if r["error_bound"] is None else f"{r['error_bound']:.2g}")
    if d.get("roots_note"):
        from rich.console import Group
        from rich.text import Text

        roots = Group(roots, Text("note: " + d["roots_note"]))
    step, mag = d["step"], d["magnitude"]
    shape = [
        ("rise time 10-90 %", _fmt(step["rise_time_s"], "s")),
        ("settling time 2 %", _fmt(step["settling_time_s"], "s")),
        ("overshoot", _fmt(step["overshoot_pct"], "%")),
        ("|G(jw)| monotone", _fmt(mag["monotone"]) + (f" (peak at {_fmt(mag['peak_frequency_rad_s'])} rad/s)" if mag["peak_frequency_rad_s"] else "")),
        ("all A_2k > 0 (Appendix A)", _fmt(mag["appendix_a"])),
        ("all gamma_i > 2 (Corollary 6)", _fmt(mag["corollary_6"])),
        ("Theorem 5 assignment", _fmt(mag["theorem_5"])),
    ]
    return [_key_value_table("polynomial", rows), verdicts, roots, _key_value_table("all-pole G = a0/P", shape)]


def target_to_dict(t) -> dict[str, Any]:
    return {
        "order": len(t.coefficients) - 1,
        "gamma": list(t.gamma),
        "tau": t.tau,
        "coefficients": list(t.coefficients),
        "response": step_to_dict(t.response),
        "unit_tau_response": step_to_dict(t.unit_response),
    }


def target_tables(d: dict[str, Any]) -> list:
    r = d["response"]
    return [_key_value_table(f"target polynomial, order {d['order']}", [
        ("gamma_1 .. gamma_n-1", _list(d["gamma"])),
        ("tau", _fmt(d["tau"], "s")),
        ("coefficients (a_n .. a_0)", _list(d["coefficients"])),
        ("rise time 10-90 %", _fmt(r["rise_time_s"], "s")),
        ("settling time 2 %", _fmt(r["settling_time_s"], "s")),
        ("overshoot", _fmt(r["overshoot_pct"], "%")),
        ("rise time at tau = 1", _fmt(d["unit_tau_response"]["rise_time_s"], "s")),
    ])]


# Short headers that carry the unit, for the JSON keys of row tables.
SHORT_HEADERS = {
    "rise_time_s": "rise s", "settling_time_s": "settling s", "overshoot_pct": "overshoot %",
    "omega_rad_s": "w rad/s", "frequency_rad_s": "w rad/s", "limit_at_infinity": "at w -> inf",
    "phase_margin_deg": "PM deg", "prefilter_Ba": "Ba",
}


def rows_table(title: str, rows: list[dict[str, Any]], digits: int = 6) -> list:
    from rich.table import Table

    def cell(value: Any) -> str:
        if isinstance(value, list):
            return ", ".join(cell(v) for v in value)
        if isinstance(value, float) and math.isfinite(value):
            return f"{value:.{digits}g}"
        return _fmt(value)

    table = Table(title=title, title_justify="left")
    for key in rows[0]:
        table.add_column(SHORT_HEADERS.get(key, key), justify="right")
    for row in rows:
        table.add_row(*(cell(v) for v in row.values()))
    return [table]


def sensitivity_to_dict(result, omega, magnitudes) -> dict[str, Any]:
    n = len(result.gamma) + 1
    return {
        "gamma": list(result.gamma),
        "tau": result.tau,
        "peaks": [
            {"index": i + 1, "peak": _number(float(p)), "frequency_rad_s": _number(float(w)), "limit_at_infinity": n - (i + 1)}
            for i, (p, w) in enumerate(zip(result.peak, result.peak_frequency))
        ],
        "table": [
            {"omega_rad_s": float(w), **{f"S_gamma{i + 1}": float(m) for i, m in enumerate(column)}}
            for w, column in zip(omega, magnitudes.T)
        ],
    }


def sensitivity_tables(d: dict[str, Any]) -> list:
    peaks = rows_table(f"peaks of |S_gamma_i(jw)|, gamma = {d['gamma']}, tau = {_fmt(d['tau'])}", d["peaks"])
    step = max(1, len(d["table"]) // 13)
    return peaks + rows_table("|S_gamma_i(jw)| (every row in --format csv/json)", d["table"][::step])


def tune_to_dict(name: str | None, result, nominal, search: dict[str, Any]) -> dict[str, Any]:
    """The tuned design's report, the nominal design beside it (None when it does not exist),
    and how the search went."""
    data = design_to_dict(name, result.design, result.assessment)
    keys = ("gamma", "tau", "gains", "robustness", "response")
    nominal_data = None if nominal is None else design_to_dict(name, *nominal)
    data["comparison"] = {"nominal": nominal_data and {k: nominal_data[k] for k in keys},
                          "tuned": {k: data[k] for k in keys}}
    trade = result.trade_off
    data["search"] = {**search, "objective": result.objective, "points": int(trade.tau.size),
                      "feasible_points": int(trade.feasible.sum()), "spec_relaxed": result.relaxed}
    return data


def comparison_row(label: str, data: dict[str, Any], normalized: bool = False) -> dict[str, Any]:
    """One line of the nominal-versus-tuned table, from a design_to_dict result."""
    return {
        "design": label,
        "gamma": data["gamma"],
        "tau": data["tau"]["value"],
        "Kp*": data["gains"]["normalized"]["Kp"],
        "Ki*": data["gains"]["normalized"]["Ki"],
        "Kd*": data["gains"]["normalized"]["Kd"],
        "Td*": data["gains"]["normalized"]["Td"],
        "PM deg": data["robustness"]["phase_margin_deg"],
        "Ms": data["robustness"]["ms"],
        "OS load %": data["response"]["load"]["overshoot_pct"],
        "OS drive %": data["response"]["drive"]["overshoot_pct"],
        "rise load" if normalized else "rise load s": data["response"]["load"]["rise_time_s"],
    }


def tune_tables(data: dict[str, Any]) -> list:
    from rich.text import Text

    normalized = data["plant"]["form"] == "normalized"
    rows = [comparison_row(label, d, normalized) for label, d in data["comparison"].items() if d is not None]
    search = data["search"]
    note = Text(f"objective {search['objective']}; {search['feasible_points']} of {search['points']} scanned tau "
                f"values meet the constraints (overshoot <= {search['overshoot_max_pct']} %"
                + (f", load rise time <= {search['rise_time_max_s']} {'s' if data['plant']['form'] == 'physical' else '(normalized)'}"
                   if search["rise_time_max_s"] else "")
                + (", the spec's target and requirements" if not search["spec_relaxed"] else
                   "; no tau meets the spec's target and requirements as well, so they were dropped") + ")")
    return design_tables(data) + rows_table("nominal and tuned design", rows, digits=4) + [note]


def variation_rows(variations, parameter: str, requirements=None, output: str = "load") -> list[dict[str, Any]]:
    """One row per plant variation; `overshoot_pct` and `rise_time_s` are the load speed's.
    An unstable variation has null margins; `met` is stability, the spec's requirements and no
    degenerate margins, with the failed ones named in `failed`."""
    from .core.assessment import Requirements
    from .core.vary import variation_checks

    rows = []
    for v in variations:
        load, drive = v.load, v.drive
        checks, degenerate = variation_checks(v, requirements or Requirements(), output)
        # An unstable loop fails everything; saying so once is enough.
        failed = ["unstable"] if not v.stable else [c.name for c in checks if not c.met] + (["degenerate"] if degenerate else [])
        rows.append({
            parameter: float(getattr(v.plant, parameter)),
            "change_pct": 100 * v.change,
            "q": float(v.plant.q),
            "stable": v.stable,
            "phase_margin_deg": _number(v.phase_margin_deg),
            "gain_margin": _number(v.gain_margin),
            "ms": _number(v.ms),
            "mt": _number(v.mt),
            "overshoot_pct": _number(load.overshoot_pct) if load else None,
            "rise_time_s": _number(load.rise_time_s) if load else None,
            "drive_overshoot_pct": _number(drive.overshoot_pct) if drive else None,
            "drive_rise_time_s": _number(drive.rise_time_s) if drive else None,
            "met": not failed,
            "failed": " ".join(failed),
        })
    return rows


def variation_table(title: str, rows: list[dict[str, Any]], parameter: str, normalized: bool) -> list:
    """The variation rows with short headers; times in s, or normalized for the model (13)."""
    unit = "" if normalized else " s"
    names = {parameter: parameter, "change_pct": "change %", "q": "q",
             "phase_margin_deg": "PM deg", "gain_margin": "GM", "ms": "Ms", "mt": "Mt",
             "overshoot_pct": "OS load %", "rise_time_s": "rise load" + unit,
             "drive_overshoot_pct": "OS drive %"}
    short = [{**{names[k]: v for k, v in row.items() if k in names},
              **({"GM": "inf"} if row["stable"] and row["gain_margin"] is None else {}),
              "met": "yes" if row["met"] else "no: " + row["failed"]} for row in rows]
    return rows_table(title, short, digits=4)


def sampled_to_dict(sampled) -> dict[str, Any]:
    def metrics(m):
        return {"rise_time_s": m.rise_time_s, "settling_time_s": m.settling_time_s, "overshoot_pct": m.overshoot_pct}

    stable = sampled.stable
    return {
        "sample_time_s": sampled.sample_time_s,
        "method": sampled.method,
        "controller": {
            "a": list(sampled.denominator),
            "b_r": list(sampled.reference_numerator),
            "b_y": list(sampled.feedback_numerator),
            "difference_equation": sampled.difference_equation(),
        },
        "stable": sampled.stable,
        "largest_pole_magnitude": sampled.largest_pole_magnitude,
        # An unstable loop has no margins: null, not the numbers of a loop that does not settle.
        "robustness": {"phase_margin_deg": _number(sampled.phase_margin_deg) if stable else None,
                       "gain_margin": _number(sampled.gain_margin) if stable else None,
                       "ms": _number(sampled.ms) if stable else None, "mt": _number(sampled.mt) if stable else None},
        "response": {"load": metrics(sampled.load), "drive": metrics(sampled.drive)},
        "requirements": [{"name": c.name, "limit": c.limit, "value": _number(c.value), "met": c.met}
                         for c in sampled.checks],
        "degenerate": sampled.degenerate,
        "all_met": sampled.all_met,
        "warnings": list(sampled.warnings),
    }


def sampled_tables(d: dict[str, Any], normalized: bool = False) -> list:
    from rich.text import Text

    sec = "" if normalized else "s"  # the model (13) has normalized time

    rob, load, drive = d["robustness"], d["response"]["load"], d["response"]["drive"]
    rows = [
        ("sample time, method", f"{_fmt(d['sample_time_s'], sec)}, {d['method']}"),
        ("stable (largest |z|)", f"{_fmt(d['stable'])} ({_fmt(d['largest_pole_magnitude'])})"),
        ("phase margin", _fmt(rob["phase_margin_deg"], "deg")),
        ("gain margin", _fmt(rob["gain_margin"]) if rob["gain_margin"] is not None or not d["stable"] else "inf"),
        ("Ms, Mt", f"{_fmt(rob['ms'])}, {_fmt(rob['mt'])}"),
        ("load: rise, settling, overshoot", f"{_fmt(load['rise_time_s'], sec)}, {_fmt(load['settling_time_s'], sec)}, {_fmt(load['overshoot_pct'], '%')}"),
        ("drive: rise, settling, overshoot", f"{_fmt(drive['rise_time_s'], sec)}, {_fmt(drive['settling_time_s'], sec)}, {_fmt(drive['overshoot_pct'], '%')}"),
    ]
    rows += [(f"requirement {c['name']}", f"{_fmt(c['value'])} (limit {_fmt(c['limit'])}): "
              f"{'met' if c['met'] else 'not met'}") for c in d.get("requirements", [])]
    out = [_key_value_table("sampled implementation" + (", normalized time" if normalized else ""), rows), Text("controller: " + d["controller"]["difference_equation"])]
    return out + [Text("warning: " + w, style="yellow") for w in d["warnings"]]


def solve_to_dict(name: str | None, result) -> dict[str, Any]:
    s = result.structure
    return {
        "name": name,
        "structure": {"kind": s.kind, "detail": s.detail, "equations": s.equations, "unknowns": s.unknowns,
                      "full_order": s.full_order},
        "solutions": [
            {"tau": x.tau, "controller": x.controller, "coefficients": list(x.coefficients), "gamma": list(x.gamma),
             "stable": x.stable, "prefilter_Ba": x.prefilter, "sign": x.sign, "target_scale": x.scale}
            for x in result.solutions
        ],
        "rejected": list(result.rejected),
    }


def solve_tables(d: dict[str, Any]) -> list:
    from rich.text import Text

    s = d["structure"]
    head = [Text(f"structure: {s['kind']} ({s['detail']}); {s['equations']} equations, unknowns "
                 f"{', '.join(s['unknowns'])}" + ("; full-order controller: pole placement through the Sylvester matrix"
                                                  if s["full_order"] else ""))]
    rows = [{"tau": x["tau"], **x["controller"], "stable": x["stable"], "Ba": x["prefilter_Ba"], "gamma": x["gamma"]}
            for x in d["solutions"]]
    flipped = [f"tau = {x['tau']:.6g}: every coefficient of Ac Ap + Bc Bp is negative, a sign choice (the same "
               "controller as -Ac, -Bc); coefficients and gamma are of -(Ac Ap + Bc Bp), Ba of Ac Ap + Bc Bp"
               for x in d["solutions"] if x["sign"] < 0]
    return (head + rows_table("solutions", rows) + [Text("note: " + f) for f in flipped]
            + [Text("rejected: " + r) for r in d["rejected"]])


def loop_to_dict(name: str | None, result) -> dict[str, Any]:
    from .core.assessment import is_degenerate

    m = result.margins
    degenerate = m.stable and is_degenerate(m.phase_margin_deg, m.ms, m.mt)
    return {
        "name": name,
        **analysis_to_dict(result.polynomial),
        "ac_ap": result.ac_ap.tolist(),
        "bc_bp": result.bc_bp.tolist(),
        "prefilter_Ba": result.prefilter,
        "robustness": {
            "phase_margin_deg": _number(m.phase_margin_deg), "gain_margin": _number(m.gain_margin),
            "gain_margin_lower": _number(m.gain_margin_lower), "ms": _number(m.ms), "mt": _number(m.mt),
            "stable": m.stable,
        },
        "reference_step": step_to_dict(result.reference),
        "degenerate": degenerate,
        "all_met": bool(m.stable and not degenerate),
    }


def loop_tables(d: dict[str, Any]) -> list:
    rob, step = d["robustness"], d["reference_step"]
    extra = _key_value_table("loop", [
        ("prefilter B_a = P(0)/B_p(0)", _fmt(d["prefilter_Ba"])),
        ("phase margin", _fmt(rob["phase_margin_deg"], "deg")),
        ("gain margin", _fmt(rob["gain_margin"]) if rob["gain_margin"] is not None or not rob["stable"] else "inf"),
        ("Ms, Mt", f"{_fmt(rob['ms'])}, {_fmt(rob['mt'])}"),
        ("reference step: rise, settling, overshoot",
         f"{_fmt(step['rise_time_s'], 's')}, {_fmt(step['settling_time_s'], 's')}, {_fmt(step['overshoot_pct'], '%')}"),
    ])
    return analysis_tables(d)[:3] + [extra]


def design_report_tables(data: dict[str, Any]) -> list:
    """The tables of `cdm design`: the design, the sampled loop (with --sample-time), the drive as built."""
    from .report_drive import drive_tables

    tables = design_tables(data)
    if "discrete" in data:
        tables += sampled_tables(data["discrete"], data["plant"]["form"] == "normalized")
    return tables + drive_tables(data)


# -- tables that fit, and Markdown ------------------------------------------------
def _plain(cell: Any) -> str:
    return cell.plain if hasattr(cell, "plain") else str(cell)


def _widths(table) -> tuple[int, int]:
    """The width a table needs with every word whole (cells wrapped at spaces), and with no cell wrapped."""
    from rich.console import Console
    from rich.measure import Measurement

    probe = Console(width=100_000, file=io.StringIO(), color_system=None)
    measured = Measurement.get(probe, probe.options, table)
    return measured.minimum, measured.maximum


def _natural_width(table) -> int:
    return _widths(table)[1]


def _least_width(table) -> int:
    return _widths(table)[0]


def _copy(table, columns: list[int] | None = None, transpose: bool = False):
    """The table with only the given columns, or turned so that each record is a column."""
    from rich.table import Table

    kept = table.columns if columns is None else [table.columns[i] for i in columns]
    new = Table(title=table.title, title_justify=table.title_justify, box=table.box,
                show_header=table.show_header, pad_edge=table.pad_edge)
    if transpose:
        first, rest = kept[0], kept[1:]
        new.add_column(_plain(first.header))
        for cell in first.cells:
            new.add_column(_plain(cell), justify="right")
        for column in rest:
            new.add_row(_plain(column.header), *column.cells)
        return new
    for column in kept:
        new.add_column(column.header, justify=column.justify)
    for row in zip(*(column.cells for column in kept)):
        new.add_row(*row)
    return new


def _wrap_words(table):
    """Cells may wrap at spaces (and fold a word longer than the column), never end in an ellipsis."""
    for column in table.columns:
        column.overflow = "fold"
    return table


def fit_to_width(renderables: list, width: int) -> list:
    """Tables that fit `width` characters with every number whole.

    A table too wide wraps its cells at spaces while every word (every number) still fits whole;
    beyond that it is turned (records as columns) when it has at most 4 records, and a longer one
    loses columns from the right, with a note naming them.
    """
    from rich.table import Table
    from rich.text import Text

    fitted: list = []
    for item in renderables:
        if not isinstance(item, Table) or _natural_width(item) <= width:
            fitted.append(item)
            continue
        if _least_width(item) <= width or not item.show_header or len(item.columns) < 2:
            fitted.append(_wrap_words(item))
            continue
        if item.row_count <= 4:
            fitted.append(_wrap_words(_copy(item, transpose=True)))
            continue
        count = len(item.columns) - 1
        while count > 1 and _least_width(_copy(item, list(range(count)))) > width:
            count -= 1
        fitted.append(_wrap_words(_copy(item, list(range(count)))))
        dropped = [_plain(c.header) for c in item.columns[count:]]
        fitted.append(Text(f"not shown at {width} columns: {', '.join(dropped)} (a wider COLUMNS, or "
                           "--format csv, json or markdown, shows them)"))
    return fitted


def _markdown_cell(text: str) -> str:
    for char in ("\\", "|", "*", "`", "<"):
        text = text.replace(char, "\\" + char)
    return text.replace("\n", "<br>")


def to_markdown(renderables: list) -> str:
    """The tables as GitHub Markdown (for CI job summaries): a bold title, then a pipe table; text as paragraphs."""
    from rich.table import Table

    blocks = []
    for item in renderables:
        if not isinstance(item, Table):
            blocks.append(_markdown_cell(_plain(item)))
            continue
        lines = [f"**{_markdown_cell(_plain(item.title))}**", ""] if item.title else []
        headers = [_markdown_cell(_plain(c.header)) or " " for c in item.columns]
        lines.append("| " + " | ".join(headers) + " |")
        lines.append("|" + "|".join("---:" if c.justify == "right" else "---" for c in item.columns) + "|")
        for row in zip(*(c.cells for c in item.columns)):
            lines.append("| " + " | ".join(_markdown_cell(_plain(cell)) for cell in row) + " |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks) + "\n"
