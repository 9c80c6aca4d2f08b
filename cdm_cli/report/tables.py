"""Rich tables of the reports, and fitting them to the terminal's width."""

from __future__ import annotations

import io
import math
from typing import TYPE_CHECKING, Any

from .drive import delay_margin_cell
from .encode import one_line, plain_text, share_percent, text_cell

if TYPE_CHECKING:  # pragma: no cover - for type checkers only; rich is imported where it draws
    from rich.console import RenderableType

    from ..core.drive.sweep_checks import SweepVerdict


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
    summary.add_row("inertia ratio q (12)", text_cell(plant["q"]))
    summary.add_row(
        "omega_a, omega_r (10)" + (", normalized (w_a = 1)" if normalized else ""),
        f"{text_cell(plant['omega_a'])}, {text_cell(plant['omega_r'], rad_s)}",
    )
    summary.add_row("gamma", ", ".join(text_cell(g) for g in data["gamma"]))
    tau = data["tau"]
    if tau["chosen"] in ("tau1", "tau2"):  # the roots of (32); forced and free tau have none
        summary.add_row("tau_min, tau_max (30)-(31)", f"{text_cell(tau['min'])}, {text_cell(tau['max'])}")
        summary.add_row("tau1, tau2 (32)", f"{text_cell(tau['tau1'])}, {text_cell(tau['tau2'])}")
    elif tau["chosen"] == "free":
        summary.add_row("admissible tau", f"({text_cell(tau['min'])}, {text_cell(tau['max'])})")
    used = f"{tau['chosen']} = {text_cell(tau['value'])}"
    summary.add_row(
        "tau used" + (" (normalized time)" if normalized else ""),
        used if normalized else f"{used} ({text_cell(tau['physical_s'], 's')})",
    )
    summary.add_row("why", Text(tau["reason"]))

    gains = Table(title="gains", title_justify="left")
    gains.add_column("gain")
    gains.add_column("normalized (26)", justify="right")
    if not normalized:
        gains.add_column("physical (15)-(18)", justify="right")
        gains.add_column("unit")
    units = {"Kp": "N m s/rad", "Ki": "N m/rad", "Kd": "N m s^2/rad", "Td": "s"}
    for key, unit in units.items():
        cells = [text_cell(data["gains"]["normalized"][key])]
        if not normalized:
            cells += [text_cell(data["gains"]["physical"][key]), unit]
        gains.add_row(key, *cells)

    response = Table(
        title="step response (reference -> speed; rise 10-90 %, settling 2 %)"
        + (", normalized time" if normalized else ""),
        title_justify="left",
    )
    response.add_column("output")
    unit = f" {seconds}" if seconds else ""  # units in the short headers, bare numbers in the cells
    for column in (f"rise{unit}", f"settling{unit}", "overshoot %"):
        response.add_column(column, justify="right")
    for output in ("load", "drive"):
        m = data["response"][output]
        response.add_row(
            output, text_cell(m["rise_time_s"]), text_cell(m["settling_time_s"]), text_cell(m["overshoot_pct"])
        )

    robustness = _robustness_table(data["robustness"], normalized, seconds, rad_s)
    return [summary, gains, response, robustness, *_check_renderables(data, normalized, seconds)]


def _robustness_table(rob: dict[str, Any], normalized: bool, seconds: str, rad_s: str):
    """The margins of the loop (35), each with its frequency, and the delay margin where given."""
    from rich.table import Table

    robustness = Table(
        title="robustness of the loop (35)" + (", normalized" if normalized else ""),
        show_header=False,
        title_justify="left",
    )
    robustness.add_column("quantity")
    robustness.add_column("value")
    robustness.add_row("closed loop stable", text_cell(rob["stable"]))
    robustness.add_row(
        "phase margin",
        f"{text_cell(rob['phase_margin_deg'], 'deg')} at {text_cell(rob['phase_margin_frequency_rad_s'], rad_s)}",
    )
    gm = text_cell(rob["gain_margin"])  # "—": unbounded (stable) or not defined (unstable), as every null
    robustness.add_row(
        "gain margin", gm + (f" ({text_cell(rob['gain_margin_db'], 'dB')})" if rob["gain_margin"] else "")
    )
    robustness.add_row("Ms = max|S|", f"{text_cell(rob['ms'])} at {text_cell(rob['ms_frequency_rad_s'], rad_s)}")
    robustness.add_row("Mt = max|T|", f"{text_cell(rob['mt'])} at {text_cell(rob['mt_frequency_rad_s'], rad_s)}")
    if "delay_margin_s" in rob:
        at = rob["delay_margin_frequency_rad_s"]
        robustness.add_row(
            "delay margin (extra delay)",
            delay_margin_cell(rob, seconds) + (f" at {text_cell(at, rad_s)}" if at is not None else ""),
        )
    return robustness


def _check_renderables(data: dict[str, Any], normalized: bool, seconds: str) -> list:
    """The target and requirement checks of a design report, its target note and its warnings."""
    from rich.table import Table
    from rich.text import Text

    rob = data["robustness"]
    renderables: list = []
    checks = Table(title="target and requirements", title_justify="left")
    checks.add_column("check")
    checks.add_column("limit", justify="right")
    checks.add_column("value", justify="right")
    checks.add_column("met")
    target = data["target"]
    if target:
        checks.add_row(
            f"rise time ({target['output']})" + (", normalized" if normalized else ""),
            text_cell(target["rise_time_s"], seconds),
            text_cell(target["achieved_rise_time_s"], seconds),
            text_cell(target["met"]),
        )
    for check in data["requirements"]:
        checks.add_row(
            check["name"] + (", normalized" if normalized and check["name"].endswith("_s") else ""),
            text_cell(check["limit"]),
            text_cell(check["value"]),
            text_cell(check["met"]),
        )
    if data.get("degenerate"):
        checks.add_row(
            "not degenerate",
            "PM >= 1 deg, Ms, Mt <= 100",
            f"PM {text_cell(rob['phase_margin_deg'])}, Ms {text_cell(rob['ms'])}, Mt {text_cell(rob['mt'])}",
            text_cell(False),
        )
    if checks.row_count:
        renderables.append(checks)
    if target and not target["met"]:
        renderables.append(Text("target " + target["note"]))
    elif target and target.get("reachable_rise_time_s"):
        renderables.append(Text("target " + target["note"]))
    for warning in data["warnings"]:
        renderables.append(Text("warning: " + warning, style="yellow"))
    return renderables


def sweep_miss_message(verdict: SweepVerdict, name: str) -> str:
    """The warning of a sweep some of whose rows miss the spec (core.drive.sweep_checks.SweepVerdict): how many,
    why, and which (the first five runs of rows, with the swept values `name` there)."""
    reasons = [
        f"{count} {what}"
        for count, what in (
            (verdict.infeasible if verdict.stated else 0, "without a design"),
            (verdict.unstable, "unstable"),
            (verdict.unstable_as_built or 0, "unstable as built"),
            (verdict.degenerate, "degenerate"),
        )
        if count
    ]
    reasons += [f"{count} miss {column}" for column, count in verdict.failed if count]
    runs = [
        f"row {r.first} ({name} {r.low:.6g})"
        if r.count == 1
        else f"rows {r.first}-{r.last} ({name} {r.low:.6g} to {r.high:.6g})"
        for r in verdict.missed[:5]
    ]
    more = ", ..." if len(verdict.missed) > 5 else ""
    return (
        f"{verdict.missed_count} of {verdict.rows} rows of the sweep miss the spec ({', '.join(reasons)}): "
        f"{', '.join(runs)}{more}; see the met column"
    )


def sweep_table(
    meta: dict[str, Any], columns: dict[str, Any], summary: dict[str, Any] | None = None, limit: int = 25
) -> list:
    """A rich table of at most `limit` evenly spaced rows of the sweep, and with `summary` (the
    JSON's) how many rows meet the spec."""
    import numpy as np
    from rich.table import Table
    from rich.text import Text

    size = len(columns["q"])
    shown = np.unique(np.linspace(0, size - 1, min(size, limit)).round().astype(int))
    headers = {
        "q": "q",
        "feasible": "ok",
        "met": "met",
        "ideal_met": "met ideal",
        "as_built_met": "met as built",
        "tau": "tau",
        "Kp": "Kp*",
        "Ki": "Ki*",
        "Kd": "Kd*",
        "Td": "Td*",
        "phase_margin_deg": "PM deg",
        "as_built_phase_margin_deg": "PM as built",
        "gain_margin": "GM",
        "ms": "Ms",
        "as_built_ms": "Ms as built",
        "drive_overshoot_pct": "OS drive %",
        "drive_rise_time": "rise drive",
    }
    headers = {name: header for name, header in headers.items() if name in columns}
    first = next(iter(columns))
    if first != "q":
        headers = {first: first, **headers}
    from rich import box

    table = Table(
        title=f"m-IPD sweep, gamma = {meta['gamma']}", title_justify="left", box=box.SIMPLE_HEAD, pad_edge=False
    )
    for header in headers.values():
        table.add_column(header, justify="right")

    def short(value: Any) -> str:
        return f"{value:.4g}" if isinstance(value, float) and math.isfinite(value) else text_cell(value)

    for i in shown:
        table.add_row(*(short(columns[n][i].item()) for n in headers))
    notes: list[RenderableType] = [table]
    if len(shown) < size:
        notes.append(Text(f"{len(shown)} of {size} rows shown; --format csv or json gives them all"))
    notes.append(
        Text(
            f"q bound of (34): {meta['q_bound']:.6g}; tau_min, tau_max = {text_cell(meta['tau_min'])}, {text_cell(meta['tau_max'])}"
        )
    )
    if summary is not None:
        notes.append(Text(_sweep_spec_line(meta, summary, "as_built_met" in columns)))
    return notes


def _sweep_spec_line(meta: dict[str, Any], summary: dict[str, Any], as_built: bool) -> str:
    """How many rows meet the spec, and what `met` checks."""
    target, requirements = meta["target"], meta["requirements"]
    parts = ["stable, not degenerate"]
    if requirements:
        loops = "ideal plant and the drive as built" if as_built else "ideal plant"
        parts.append(", ".join(f"{name} {value:g}" for name, value in requirements.items()) + f" on the {loops}")
    if target:
        parts.append(f"the target rise time ({target['output']}) <= {target['rise_time_s']:g} on the ideal plant")
    share = share_percent(summary["met"], summary["rows"])
    return f"met: {summary['met']} of {summary['rows']} rows ({share}): " + "; ".join(parts)


def key_value_table(title: str, rows: list[tuple[str, str]]):
    from rich.table import Table

    table = Table(title=title, show_header=False, title_justify="left")
    table.add_column("quantity")
    table.add_column("value")
    for key, value in rows:
        table.add_row(key, value)
    return table


def _list(values) -> str:
    return ", ".join(text_cell(None if v is None else float(v)) for v in values)


def diagram_tables(d: dict[str, Any]) -> list:
    rows = [
        ("coefficients (a_n .. a_0)", _list(d["coefficients"])),
        ("gamma_1 .. gamma_n-1 (eq. 4)", _list(d["gamma"])),
        ("gamma* (stability limits)", _list(d["gamma_star"])),
        ("tau = a1/a0 (eq. 5)", text_cell(d["tau"])),
    ]
    if d["ac_ap"] is not None:
        rows += [("Ac Ap", _list(d["ac_ap"])), ("Bc Bp", _list(d["bc_bp"]))]
    return [key_value_table("coefficient diagram", rows)]


def analysis_tables(d: dict[str, Any]) -> list:
    from rich.table import Table

    rows = [
        ("coefficients (a_n .. a_0)", _list(d["coefficients"])),
        ("gamma_1 .. gamma_n-1 (eq. 4)", d.get("ratios_note") or _list(d["gamma"])),
        ("tau = a1/a0 (eq. 5)", text_cell(d["tau"])),
        ("gamma* (stability limits)", d.get("ratios_note") or _list(d["gamma_star"])),
        ("beta_0 .. beta_n-1 (pulsatances)", _list(d["beta"])),
        ("Hurwitz stable (exact Routh)", text_cell(d["stable"])),
    ]
    verdicts = Table(title="Lipatov-Sokolov conditions (paper 001)", title_justify="left")
    for column in ("theorem", "condition holds", "index", "conclusion when it holds"):
        verdicts.add_column(column)
    for name, v in d["lipatov_sokolov"].items():
        verdicts.add_row(name, text_cell(v["holds"]), text_cell(v["index"]), v["conclusion"])
    roots = Table(title="roots", title_justify="left")
    for column in ("re", "im", "damping", "error bound"):
        roots.add_column(column, justify="right")
    for r in d["roots"]:
        roots.add_row(
            *(text_cell(r[k]) for k in ("re", "im", "damping")),
            "none holds" if r["error_bound"] is None else f"{r['error_bound']:.2g}",
        )
    if d.get("roots_note"):
        from rich.console import Group
        from rich.text import Text

        shown: RenderableType = Group(roots, Text("note: " + d["roots_note"]))
    else:
        shown = roots
    step, mag = d["step"], d["magnitude"]
    shape = [
        ("rise time 10-90 %", text_cell(step["rise_time_s"], "s")),
        ("settling time 2 %", text_cell(step["settling_time_s"], "s")),
        ("overshoot", text_cell(step["overshoot_pct"], "%")),
        (
            "|G(jw)| monotone",
            text_cell(mag["monotone"])
            + (f" (peak at {text_cell(mag['peak_frequency_rad_s'])} rad/s)" if mag["peak_frequency_rad_s"] else ""),
        ),
        ("all A_2k > 0 (Appendix A)", text_cell(mag["appendix_a"])),
        ("all gamma_i > 2 (Corollary 6)", text_cell(mag["corollary_6"])),
        ("Theorem 5 assignment", text_cell(mag["theorem_5"])),
    ]
    return [key_value_table("polynomial", rows), verdicts, shown, key_value_table("all-pole G = a0/P", shape)]


def target_tables(d: dict[str, Any]) -> list:
    r = d["response"]
    return [
        key_value_table(
            f"target polynomial, order {d['order']}",
            [
                ("gamma_1 .. gamma_n-1", _list(d["gamma"])),
                ("tau", text_cell(d["tau"], "s")),
                ("coefficients (a_n .. a_0)", _list(d["coefficients"])),
                ("rise time 10-90 %", text_cell(r["rise_time_s"], "s")),
                ("settling time 2 %", text_cell(r["settling_time_s"], "s")),
                ("overshoot", text_cell(r["overshoot_pct"], "%")),
                ("rise time at tau = 1", text_cell(d["unit_tau_response"]["rise_time_s"], "s")),
            ],
        )
    ]


# Short headers that carry the unit, for the JSON keys of row tables.
SHORT_HEADERS = {
    "rise_time_s": "rise s",
    "settling_time_s": "settling s",
    "overshoot_pct": "overshoot %",
    "omega_rad_s": "w rad/s",
    "frequency_rad_s": "w rad/s",
    "limit_at_infinity": "at w -> inf",
    "phase_margin_deg": "PM deg",
    "prefilter_Ba": "Ba",
}


def rows_table(title: str, rows: list[dict[str, Any]], digits: int = 6) -> list:
    from rich.table import Table

    def cell(value: Any) -> str:
        if isinstance(value, list):
            return ", ".join(cell(v) for v in value)
        if isinstance(value, float) and math.isfinite(value):
            return f"{value:.{digits}g}"
        return text_cell(value)

    table = Table(title=title, title_justify="left")
    for key in rows[0]:
        table.add_column(SHORT_HEADERS.get(key, key), justify="right")
    for row in rows:
        table.add_row(*(cell(v) for v in row.values()))
    return [table]


def sensitivity_tables(d: dict[str, Any]) -> list:
    peaks = rows_table(f"peaks of |S_gamma_i(jw)|, gamma = {d['gamma']}, tau = {text_cell(d['tau'])}", d["peaks"])
    step = max(1, len(d["table"]) // 13)
    return peaks + rows_table("|S_gamma_i(jw)| (every row in --format csv/json)", d["table"][::step])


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
        **(
            {
                "PM as built deg": data["actual_robustness"] and data["actual_robustness"]["phase_margin_deg"],
                "Ms as built": data["actual_robustness"] and data["actual_robustness"]["ms"],
            }
            if "actual_robustness" in data
            else {}
        ),
    }


def tune_tables(data: dict[str, Any]) -> list:
    from rich.text import Text

    from .drive import drive_tables

    normalized = data["plant"]["form"] == "normalized"
    rows = [comparison_row(label, d, normalized) for label, d in data["comparison"].items() if d is not None]
    search = data["search"]
    limits = "".join(
        f", {label} {text_cell(search[key])}"
        for key, label in (("phase_margin_min_deg", "phase margin >="), ("ms_max", "Ms <="))
        if search.get(key) is not None
    )
    where = "the drive as built" if search["loop"] == "as_built" else "the ideal loop (35)"
    note = Text(
        f"objective {search['objective']} on {where}; {search['feasible_points']} of "
        f"{search['points']} scanned tau values meet the constraints (overshoot <= {search['overshoot_max_pct']} %"
        + limits
        + (
            f", load rise time <= {search['rise_time_max_s']} {'s' if data['plant']['form'] == 'physical' else '(normalized)'}"
            if search["rise_time_max_s"]
            else ""
        )
        + (
            ", the spec's target and requirements"
            if not search["spec_relaxed"]
            else "; no tau meets the spec's target and requirements as well, so they were dropped"
        )
        + ")"
    )
    sampled = sampled_tables(data["discrete"], normalized) if "discrete" in data else []
    return (
        design_tables(data)
        + sampled
        + drive_tables(data)
        + rows_table("nominal and tuned design", rows, digits=4)
        + [note]
    )


def variation_table(title: str, rows: list[dict[str, Any]], parameter: str, normalized: bool) -> list:
    """The variation rows with short headers; times in s, or normalized for the model (13)."""
    unit = "" if normalized else " s"
    names = {
        parameter: parameter,
        "change_pct": "change %",
        "q": "q",
        "phase_margin_deg": "PM deg",
        "gain_margin": "GM",
        "ms": "Ms",
        "mt": "Mt",
        "overshoot_pct": "OS load %",
        "rise_time_s": "rise load" + unit,
        "drive_overshoot_pct": "OS drive %",
    }
    short = [
        {**{names[k]: v for k, v in row.items() if k in names}, "met": "yes" if row["met"] else "no: " + row["failed"]}
        for row in rows
    ]
    return rows_table(title, short, digits=4)


def sampled_tables(d: dict[str, Any], normalized: bool = False) -> list:
    from rich.text import Text

    sec = "" if normalized else "s"  # the model (13) has normalized time

    rob, load, drive = d["robustness"], d["response"]["load"], d["response"]["drive"]
    rows = [
        ("sample time, method", f"{text_cell(d['sample_time_s'], sec)}, {d['method']}"),
        ("stable (largest |z|)", f"{text_cell(d['stable'])} ({text_cell(d['largest_pole_magnitude'])})"),
        ("phase margin", text_cell(rob["phase_margin_deg"], "deg")),
        ("gain margin", text_cell(rob["gain_margin"])),
        ("Ms, Mt", f"{text_cell(rob['ms'])}, {text_cell(rob['mt'])}"),
        (
            "load: rise, settling, overshoot",
            f"{text_cell(load['rise_time_s'], sec)}, {text_cell(load['settling_time_s'], sec)}, {text_cell(load['overshoot_pct'], '%')}",
        ),
        (
            "drive: rise, settling, overshoot",
            f"{text_cell(drive['rise_time_s'], sec)}, {text_cell(drive['settling_time_s'], sec)}, {text_cell(drive['overshoot_pct'], '%')}",
        ),
    ]
    rows += [
        (
            f"requirement {c['name']}",
            f"{text_cell(c['value'])} (limit {text_cell(c['limit'])}): {'met' if c['met'] else 'not met'}",
        )
        for c in d.get("requirements", [])
    ]
    out = [
        key_value_table("sampled implementation" + (", normalized time" if normalized else ""), rows),
        Text("controller: " + d["controller"]["difference_equation"]),
    ]
    out += [Text("warning: " + w, style="yellow") for w in d["warnings"]]
    if d.get("actual") is not None:
        out += _sampled_actual_tables(d["actual"], sec)
    return out


def _sampled_actual_tables(a: dict[str, Any], sec: str) -> list:
    """discrete.actual: the exported controller sampled on the drive as built."""
    from rich.text import Text

    rob, load, drive = a["robustness"], a["response"]["load"], a["response"]["drive"]
    rows = [
        ("stable (largest |z|)", f"{text_cell(a['stable'])} ({a['largest_pole_magnitude']:.6g})"),
        ("phase margin", text_cell(rob["phase_margin_deg"], "deg")),
        ("gain margin", text_cell(rob["gain_margin"])),
        ("Ms, Mt", f"{text_cell(rob['ms'])}, {text_cell(rob['mt'])}"),
        ("delay margin", f"{text_cell(rob['delay_margin_s'], sec)} ({text_cell(rob['delay_margin_samples'])} samples)"),
        (
            "load: rise, settling, overshoot",
            f"{text_cell(load['rise_time_s'], sec)}, {text_cell(load['settling_time_s'], sec)}, {text_cell(load['overshoot_pct'], '%')}",
        ),
        (
            "drive: rise, settling, overshoot",
            f"{text_cell(drive['rise_time_s'], sec)}, {text_cell(drive['settling_time_s'], sec)}, {text_cell(drive['overshoot_pct'], '%')}",
        ),
    ]
    if a["disturbance"] is not None:
        for output in ("load", "drive"):
            dist = a["disturbance"][output]
            rows.append(
                (
                    f"{output}: load-step peak, recovery 2 %",
                    f"{text_cell(dist['peak_deviation'])} rad/s, {text_cell(dist['recovery_time_s'], sec)}",
                )
            )
    rows += [
        (
            f"requirement {c['name']}",
            f"{text_cell(c['value'])} (limit {text_cell(c['limit'])}): {'met' if c['met'] else 'not met'}",
        )
        for c in a["requirements"]
    ]
    title = f"sampled on the drive as built (computation delay {a['computation_delay_samples']} samples)"
    return [key_value_table(title, rows)] + [Text("warning: " + w, style="yellow") for w in a["warnings"]]


def solve_tables(d: dict[str, Any]) -> list:
    from rich.text import Text

    s = d["structure"]
    head = [
        Text(
            f"structure: {s['kind']} ({s['detail']}); {s['equations']} equations, unknowns "
            f"{', '.join(s['unknowns'])}"
            + ("; full-order controller: pole placement through the Sylvester matrix" if s["full_order"] else "")
        )
    ]
    rows = [
        {"tau": x["tau"], **x["controller"], "stable": x["stable"], "Ba": x["prefilter_Ba"], "gamma": x["gamma"]}
        for x in d["solutions"]
    ]
    flipped = [
        f"tau = {x['tau']:.6g}: every coefficient of Ac Ap + Bc Bp is negative, a sign choice (the same "
        "controller as -Ac, -Bc); coefficients and gamma are of -(Ac Ap + Bc Bp), Ba of Ac Ap + Bc Bp"
        for x in d["solutions"]
        if x["sign"] < 0
    ]
    return (
        head
        + rows_table("solutions", rows)
        + [Text("note: " + f) for f in flipped]
        + [Text("rejected: " + r) for r in d["rejected"]]
    )


def loop_tables(d: dict[str, Any]) -> list:
    rob, step = d["robustness"], d["reference_step"]
    extra = key_value_table(
        "loop",
        [
            ("prefilter B_a = P(0)/B_p(0)", text_cell(d["prefilter_Ba"])),
            ("phase margin", text_cell(rob["phase_margin_deg"], "deg")),
            ("gain margin", text_cell(rob["gain_margin"])),
            ("Ms, Mt", f"{text_cell(rob['ms'])}, {text_cell(rob['mt'])}"),
            (
                "reference step: rise, settling, overshoot",
                f"{text_cell(step['rise_time_s'], 's')}, {text_cell(step['settling_time_s'], 's')}, {text_cell(step['overshoot_pct'], '%')}",
            ),
        ],
    )
    return analysis_tables(d)[:3] + [extra]


def design_report_tables(data: dict[str, Any]) -> list:
    """The tables of `cdm design`: the design, the sampled loop (with --sample-time), the drive as built."""
    from .drive import drive_tables

    tables = design_tables(data)
    if "discrete" in data:
        tables += sampled_tables(data["discrete"], data["plant"]["form"] == "normalized")
    return tables + drive_tables(data)


# -- tables that fit ----------------------------------------------------------------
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
    new = Table(
        title=table.title,
        title_justify=table.title_justify,
        box=table.box,
        show_header=table.show_header,
        pad_edge=table.pad_edge,
    )
    if transpose:
        first, rest = kept[0], kept[1:]
        new.add_column(plain_text(first.header))
        for cell in first.cells:
            new.add_column(plain_text(cell), justify="right")
        for column in rest:
            new.add_row(plain_text(column.header), *column.cells)
        return new
    for column in kept:
        new.add_column(column.header, justify=column.justify)
    for row in zip(*(column.cells for column in kept)):
        new.add_row(*row)
    return new


def _content_widths(column) -> tuple[int, int]:
    """The longest word and the longest line of a column's header and cells, in terminal cells."""
    from rich.cells import cell_len

    texts = [plain_text(column.header)] + [plain_text(c) for c in column.cells]
    lines = [line for text in texts for line in text.split("\n")]
    words = [cell_len(w) for line in lines for w in line.split()]
    return max(words, default=1), max((cell_len(line) for line in lines), default=1)


def _wrap_words(table, width: int):
    """Cells wrap at spaces, never inside a word nor with an ellipsis: each column gets at least its
    longest word, and the room left goes to the columns in proportion to what their longest lines
    still lack. (rich narrows the widest columns alike, and then folds a word that no longer fits.)"""
    spans = [_content_widths(c) for c in table.columns]
    least = [w for w, _ in spans]
    frame = _least_width(table) - sum(least)  # borders and padding
    room = width - frame - sum(least)
    lacking = [line - word for word, line in spans]
    if room > 0 and sum(lacking) > 0:
        share = min(1.0, room / sum(lacking))
        least = [w + int(share * extra) for w, extra in zip(least, lacking)]
    for column, content in zip(table.columns, least):
        column.overflow = "fold"  # a word longer than the whole width, alone
        column.width = content
    return table


def _printable_cell(cell: Any) -> Any:
    """A cell with its characters that are not printable (an ESC of a file name, a CR, U+2028) written
    as escapes, line by line: rich passes an escape sequence through to the terminal or the file."""
    text = plain_text(cell)
    if all(line.isprintable() for line in text.split("\n")):
        return cell
    return "\n".join(one_line(line) for line in text.split("\n"))


def printable_texts(renderables: list) -> list:
    """The renderables with every title, header, cell and text printable (see _printable_cell);
    texts that are already printable keep their style."""
    from rich.table import Table
    from rich.text import Text

    shown: list = []
    for item in renderables:
        if isinstance(item, Table):
            if item.title is not None:
                item.title = _printable_cell(item.title)
            for column in item.columns:
                column.header = _printable_cell(column.header)
                column._cells = [_printable_cell(cell) for cell in column._cells]
        elif isinstance(item, (str, Text)):
            item = _printable_cell(item)
        shown.append(item)
    return shown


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
            fitted.append(_wrap_words(item, width))
            continue
        if item.row_count <= 4:
            fitted.append(_wrap_words(_copy(item, transpose=True), width))
            continue
        count = len(item.columns) - 1
        while count > 1 and _least_width(_copy(item, list(range(count)))) > width:
            count -= 1
        fitted.append(_wrap_words(_copy(item, list(range(count))), width))
        dropped = [plain_text(c.header) for c in item.columns[count:]]
        fitted.append(
            Text(
                f"not shown at {width} columns: {', '.join(dropped)} (a wider COLUMNS, or "
                "--format csv, json or markdown, shows them)"
            )
        )
    return fitted
