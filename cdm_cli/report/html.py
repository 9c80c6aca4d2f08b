"""Reports -> one self-contained HTML page: inline CSS and SVG figures, no script, nothing fetched.

The page formats the report's data (the dict behind the command's JSON) and figures drawn
elsewhere (cdm_cli.plots.review gives them as inline SVG); every verdict it shows is a field of
that data. Every text that comes from the user (names, descriptions, file names, the spec
itself, warnings that quote them) is escaped here, once, by `escape`.
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Sequence
from typing import Any

from .encode import NOT_A_NUMBER, plain_text, share_percent, signed_change, text_cell

Figure = tuple[str, str, str]  # (key, caption, inline SVG markup)

CSS = """
:root { color-scheme: light; }
body { font: 10.5pt/1.45 system-ui, "Segoe UI", "DejaVu Sans", Arial, sans-serif; color: #111;
       max-width: 190mm; margin: 1.5em auto; padding: 0 1em; }
h1 { font-size: 1.5em; margin: 0 0 .2em; }
h2 { font-size: 1.2em; margin: 1.6em 0 .5em; border-bottom: 1px solid #bbb; padding-bottom: .15em; }
h3 { font-size: 1em; margin: 1em 0 .3em; }
p.meta { color: #444; margin: 0 0 1em; }
.verdict { border: 2px solid; border-radius: 4px; padding: .6em .9em; margin: 1em 0; }
.verdict.met { border-color: #1a7f37; background: #effaf1; }
.verdict.not-met { border-color: #c62828; background: #fdeeee; }
.verdict p.headline { font-size: 1.15em; font-weight: bold; margin: 0 0 .4em; }
table { border-collapse: collapse; margin: .4em 0 1em; font-size: .95em; }
caption { text-align: left; font-weight: bold; padding: .2em 0; }
th, td { border-bottom: 1px solid #ddd; padding: .2em .7em .2em 0; vertical-align: top; text-align: left; }
thead th { border-bottom: 1px solid #888; }
tbody th { font-weight: normal; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
td.yes { color: #1a7f37; font-weight: bold; }
td.no { color: #c62828; font-weight: bold; }
figure { margin: 1em 0; break-inside: avoid; page-break-inside: avoid; }
figure svg { display: block; width: 100%; height: auto; max-width: 170mm; }
figcaption { font-size: .9em; color: #333; margin-top: .2em; }
pre { white-space: pre-wrap; overflow-wrap: anywhere; background: #f5f5f5; border: 1px solid #ddd;
      padding: .5em .7em; font-size: 8.5pt; }
code { overflow-wrap: anywhere; }
ul.warnings li { margin: .2em 0; }
footer { margin-top: 2em; color: #555; font-size: .9em; }
@page { size: A4; margin: 14mm 12mm 14mm 12mm; }
@media print {
  body { max-width: none; margin: 0; padding: 0; font-size: 9.5pt; }
  h2 { break-after: avoid; page-break-after: avoid; }
  table, .verdict { break-inside: avoid; page-break-inside: avoid; }
  figure svg { max-width: 100%; max-height: 200mm; }
}
"""


def escape(text: Any) -> str:
    """User text made inert in HTML, in element content and in quoted attributes alike."""
    return html.escape(str(text), quote=True)


def cell(value: Any, unit: str = "") -> str:
    return escape(text_cell(value, unit))


def _td(value: Any, unit: str = "") -> str:
    numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
    return f'<td class="num">{cell(value, unit)}</td>' if numeric else f"<td>{cell(value, unit)}</td>"


def table(caption: str | None, header: Sequence[str], rows: Iterable[str], key: str = "") -> str:
    """A table from its caption, header words and rows of ready <td> markup."""
    ident = f' id="{escape(key)}"' if key else ""
    head = "".join(f'<th scope="col">{escape(h)}</th>' for h in header)
    caption_html = f"<caption>{escape(caption)}</caption>" if caption else ""
    head_html = f"<thead><tr>{head}</tr></thead>" if any(header) else ""
    body = "".join(f"<tr>{row}</tr>" for row in rows)
    return f"<table{ident}>{caption_html}{head_html}<tbody>{body}</tbody></table>"


def figure(key: str, caption: str, svg: str) -> str:
    """A figure with its caption; the SVG carries its own accessible name (plots.review.figure_svg)."""
    return (
        f'<figure id="figure-{escape(key)}" aria-labelledby="caption-{escape(key)}">{svg}'
        f'<figcaption id="caption-{escape(key)}">{escape(caption)}</figcaption></figure>'
    )


def section(key: str, heading: str, body: str) -> str:
    return f'<section id="{escape(key)}"><h2>{escape(heading)}</h2>{body}</section>'


def page(title: str, subtitle: str, sections: Sequence[str], version: str) -> str:
    """The whole document: one file, nothing loaded from anywhere."""
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f'<meta name="generator" content="cdm {escape(version)}">'
        f"<title>{escape(title)}</title><style>{CSS}</style></head>\n<body>"
        f'<header><h1>{escape(title)}</h1><p class="meta">{escape(subtitle)}</p></header>\n<main>'
        + "\n".join(sections)
        + f"</main>\n<footer>Written by cdm {escape(version)}. Step metrics: rise time 10-90 % of the final "
        "value, settling time in the 2 % band, overshoot in % of the final value.</footer>\n"
        "</body></html>\n"
    )


def _met_cell(met: bool | None, text: str, check: str, plant: str) -> str:
    """One verdict: the value and met or not met, as the report decided (None: not judged)."""
    if met is None:
        return f'<td data-check="{escape(check)}" data-plant="{plant}">{escape(text)}</td>'
    word = "met" if met else "not met"
    return (
        f'<td class="{"yes" if met else "no"}" data-check="{escape(check)}" data-plant="{plant}" '
        f'data-met="{str(bool(met)).lower()}">{escape(text)}{": " if text else ""}{word}</td>'
    )


REQUIREMENT_WORDS = {
    "overshoot_max_pct": ("overshoot", "<=", "%"),
    "settling_time_max_s": ("settling time", "<=", "s"),
    "phase_margin_min_deg": ("phase margin", ">=", "deg"),
    "gain_margin_min": ("gain margin", ">=", ""),
    "ms_max": ("Ms = max|S|", "<=", ""),
    "mt_max": ("Mt = max|T|", "<=", ""),
}


def requirement_label(check: dict) -> str:
    words, relation, unit = REQUIREMENT_WORDS.get(check["name"], (check["name"], "limit", ""))
    return f"{words} {relation} {text_cell(check['limit'], unit)}"


def _by_name(checks: list | None) -> dict:
    return {c["name"]: c for c in checks or []}


def verdict_section(data: dict) -> str:
    """Every check the report made, ideal, as built and sampled, as the report decided it."""
    actual, discrete = data.get("actual"), data.get("discrete")
    columns = ["check", "ideal plant"] + (["drive as built"] if actual else []) + (["sampled loop"] if discrete else [])
    rows = []

    def row(label: str, cells: list[str]) -> None:
        rows.append(f'<th scope="row">{escape(label)}</th>' + "".join(cells))

    stable = [_met_cell(data["robustness"]["stable"], "", "stable", "ideal")]
    if actual:
        stable.append(_met_cell(actual["robustness"]["stable"], "", "stable", "actual"))
    if discrete:
        stable.append(_met_cell(discrete["stable"], "", "stable", "sampled"))
    row("closed loop stable", stable)
    degenerate = [_met_cell(not data["degenerate"], "", "not_degenerate", "ideal")]
    if actual:
        degenerate.append("<td>—</td>")
    if discrete:
        degenerate.append(_met_cell(not discrete["degenerate"], "", "not_degenerate", "sampled"))
    row("not degenerate (PM >= 1 deg, Ms and Mt <= 100)", degenerate)
    target = data.get("target")
    if target:
        unit = "" if data["plant"]["time_unit"] == "normalized" else "s"
        cells = [_met_cell(target["met"], text_cell(target["achieved_rise_time_s"], unit), "target", "ideal")]
        if actual:
            value = actual["response"][target["output"]]["rise_time_s"]
            cells.append(f"<td>{cell(value, unit)} (the target is judged on the ideal design)</td>")
        if discrete:
            cells.append(f"<td>{cell(discrete['response'][target['output']]['rise_time_s'], unit)}</td>")
        row(f"target: {target['output']} rise time <= {text_cell(target['rise_time_s'], unit)}", cells)
    as_built, sampled = _by_name(actual and actual.get("requirements")), _by_name(discrete and discrete["requirements"])
    for check in data["requirements"]:
        cells = [_met_cell(check["met"], text_cell(check["value"]), check["name"], "ideal")]
        for present, found, plant in ((actual, as_built, "actual"), (discrete, sampled, "sampled")):
            if present:
                other = found.get(check["name"])
                cells.append(
                    _met_cell(other["met"], text_cell(other["value"]), check["name"], plant) if other else "<td>—</td>"
                )
        row(requirement_label(check), cells)
    met = bool(data["all_met"])
    headline = (
        "MET: the design is stable and meets every stated requirement"
        if met
        else "NOT MET: a requirement or the target is missed, a loop is unstable, or the design is degenerate"
    )
    note = "" if data["requirements"] or target else "<p>The spec states no target and no requirements.</p>"
    return section(
        "verdict",
        "Verdict",
        f'<div class="verdict {"met" if met else "not-met"}" data-all-met="{str(met).lower()}">'
        f'<p class="headline" id="verdict-headline">{escape(headline)}</p>'
        + table(None, columns, rows, "verdict-table")
        + note
        + "</div>",
    )


def _rows(pairs: Iterable[tuple[str, Any, str]]) -> list[str]:
    return [f'<th scope="row">{escape(label)}</th>{_td(value, unit)}' for label, value, unit in pairs]


def plant_section(data: dict) -> str:
    """The plant as the spec gives it, what the design derives from it, and the losses of the drive as built."""
    plant = data["plant"]
    form, physical, measured = plant["form"], plant.get("physical"), plant.get("measured")
    if form == "measured":
        given = [
            (
                "motor inertia Jm" if measured["Jm"] is not None else "total inertia J = Jm + Jl",
                measured["Jm"] if measured["Jm"] is not None else measured["J"],
                "kg m^2",
            ),
            ("anti-resonance w_a (measured)", measured["omega_a"], "rad/s"),
            ("resonance w_r (measured)", measured["omega_r"], "rad/s"),
        ]
        derived = [
            ("inertia ratio q = (w_a/w_r)^2 (10), (12)", plant["q"], ""),
            ("motor inertia Jm", physical["Jm"], "kg m^2"),
            ("load inertia Jl = Jm (1/q - 1)", physical["Jl"], "kg m^2"),
            ("shaft stiffness Ks = Jl w_a^2", physical["Ks"], "N m/rad"),
        ]
    elif form == "physical":
        given = [
            ("motor inertia Jm", physical["Jm"], "kg m^2"),
            ("load inertia Jl", physical["Jl"], "kg m^2"),
            ("shaft stiffness Ks", physical["Ks"], "N m/rad"),
        ]
        derived = [
            ("inertia ratio q = Jm/(Jm + Jl) (12)", plant["q"], ""),
            ("anti-resonance w_a = sqrt(Ks/Jl) (10)", plant["omega_a"], "rad/s"),
            ("resonance w_r = w_a/sqrt(q) (10)", plant["omega_r"], "rad/s"),
        ]
    else:
        given = [("inertia ratio q (normalized model (13))", plant["q"], "")]
        derived = [
            ("anti-resonance w_a* (the unit of frequency)", plant["omega_a"], ""),
            ("resonance w_r* = 1/sqrt(q)", plant["omega_r"], ""),
        ]
    body = table("as given", ["quantity", "value"], _rows(given)) + table(
        "derived", ["quantity", "value"], _rows(derived)
    )
    actual = data.get("actual")
    if actual:
        p = actual["plant"]
        body += table(
            "the drive as built (beside the ideal model (9) the design is made for)",
            ["quantity", "value"],
            _rows(
                [
                    ("shaft damping cs", p["cs"], "N m s/rad"),
                    ("load friction bl", p["bl"], "N m s/rad"),
                    ("torque lag T (1/(T s + 1))", p["torque_lag_s"], "s"),
                    ("speed measurement delay", p["delay_s"], "s"),
                ]
            ),
        )
    else:
        body += "<p>The drive as built is the ideal model (9): no damping, friction, lag or delay in the spec.</p>"
    return section("plant", "Plant", body)


GAIN_UNITS = {"Kp": "N m s/rad", "Ki": "N m/rad", "Kd": "N m s^2/rad", "Td": "s"}


def gains_section(data: dict) -> str:
    gains, tau = data["gains"], data["tau"]
    physical = gains.get("physical")
    header = ["gain", "normalized (26)"] + (["physical (15)-(18)", "unit"] if physical else [])
    rows = []
    for name in ("Kp", "Ki", "Kd", "Td"):
        cells = f'<th scope="row">{name}</th>{_td(gains["normalized"][name])}'
        if physical:
            cells += f"{_td(physical[name])}<td>{escape(GAIN_UNITS[name])}</td>"
        rows.append(cells)
    design = _rows(
        [
            ("characteristic ratios gamma_1..", ", ".join(text_cell(g) for g in data["gamma"]), ""),
            (f"time constant tau ({tau['chosen']})", tau["value"], ""),
            ("tau in the plant's time", tau.get("physical_s"), "s" if tau.get("physical_s") is not None else ""),
        ]
    )
    reason = f"<p>{escape(tau['reason'])}</p>" if tau.get("reason") else ""
    return section(
        "gains",
        f"Gains of the {data['controller']} controller",
        table(None, header, rows, "gains-table") + table("the design", ["quantity", "value"], design) + reason,
    )


def _time_unit(data: dict) -> str:
    return "" if data["plant"]["time_unit"] == "normalized" else "s"


def step_section(data: dict, figures: dict) -> str:
    actual, unit = data.get("actual"), _time_unit(data)
    header = ["speed", "quantity", "ideal plant"] + (["drive as built"] if actual else [])
    rows = []
    for output in ("load", "drive"):
        for key, label, u in (
            ("rise_time_s", "rise time 10-90 %", unit),
            ("settling_time_s", "settling time 2 %", unit),
            ("overshoot_pct", "overshoot", "%"),
        ):
            cells = f"<td>{output}</td><td>{label}</td>{_td(data['response'][output][key], u)}"
            if actual:
                cells += _td(actual["response"][output][key], u)
            rows.append(cells)
    note = f"<p>As built: {escape(actual['method'])} response.</p>" if actual else ""
    return section("step", "Step responses", _figures(figures, "step") + table(None, header, rows) + note)


def load_step_section(data: dict, figures: dict) -> str:
    disturbance = data.get("disturbance")
    if disturbance is None:
        return section(
            "load-step",
            "Load step",
            _figures(figures, "load-step")
            + "<p>No load-step figures: the loop is unstable, or an I-PD loop with a delay is not simulated.</p>",
        )
    normalized = data["plant"]["form"] == "normalized"
    speed, time, angle = ("", "", "") if normalized else ("rad/s", "s", "rad")
    rows = [
        f"<td>{output}</td>{_td(m['peak_deviation'], speed)}{_td(m['peak_time_s'], time)}"
        f"{_td(m['recovery_time_s'], time)}{_td(m['iae'], angle)}"
        for output, m in ((o, disturbance[o]) for o in ("load", "drive"))
    ]
    where = "the drive as built" if disturbance["plant"] == "actual" else "the ideal plant"
    caption = f"load-torque step of {text_cell(disturbance['load_torque'], '' if normalized else 'N m')} on {where}"
    return section(
        "load-step",
        "Load step",
        _figures(figures, "load-step") + table(caption, ["speed", "peak deviation", "at", "recovery 2 %", "IAE"], rows),
    )


def loop_section(data: dict, figures: dict) -> str:
    actual = data.get("actual")
    ideal = data["robustness"]
    header = ["quantity", "ideal plant"] + (["drive as built"] if actual else [])
    real = actual["robustness"] if actual else {}
    quantities = [
        ("phase margin", "phase_margin_deg", "deg"),
        ("at", "phase_margin_frequency_rad_s", "rad/s"),
        ("gain margin", "gain_margin", ""),
        ("gain margin, dB", "gain_margin_db", "dB"),
        ("at", "gain_margin_frequency_rad_s", "rad/s"),
        ("Ms = max|S|", "ms", ""),
        ("Mt = max|T|", "mt", ""),
    ]
    if data["plant"]["form"] == "normalized":
        quantities = [(label, key, "" if unit == "rad/s" else unit) for label, key, unit in quantities]
    rows = []
    for label, key, unit in quantities:
        cells = f'<th scope="row">{escape(label)}</th>{_td(ideal.get(key), unit)}'
        if actual:
            cells += _td(real.get(key), unit)
        rows.append(cells)
    lower = ideal.get("gain_margin_lower")
    extra = f"<p>Lower gain margin (conditionally stable loop): {cell(lower)}.</p>" if lower is not None else ""
    return section(
        "loop",
        "The loop: Bode and Nyquist",
        _figures(figures, "bode", "nyquist", "sensitivity")
        + table("margins of the loop (35), delay exact as built", header, rows, "margins-table")
        + extra,
    )


def diagram_section(data: dict, figures: dict) -> str:
    rows = [
        f"<td>{escape(name)}</td><td>{'holds' if v['holds'] else 'does not hold'}</td>"
        f"<td>{escape(v['conclusion'])}</td>"
        for name, v in data["lipatov_sokolov"].items()
    ]
    return section(
        "diagram",
        "Coefficient diagram",
        _figures(figures, "diagram")
        + table(
            "Lipatov-Sokolov conditions on the ratios (paper 001, Theorems 1-3, 8)",
            ["condition", "on these ratios", "says"],
            rows,
        ),
    )


def sampled_section(data: dict) -> str:
    discrete = data.get("discrete")
    if discrete is None:
        return ""
    r, unit = discrete["robustness"], _time_unit(data)
    rows = _rows(
        [
            ("sample time", discrete["sample_time_s"], "s"),
            ("method", discrete["method"], ""),
            ("largest pole magnitude |z|", discrete["largest_pole_magnitude"], ""),
            ("phase margin", r["phase_margin_deg"], "deg"),
            ("gain margin", r["gain_margin"], ""),
            ("Ms, Mt", f"{text_cell(r['ms'])}, {text_cell(r['mt'])}", ""),
        ]
        + [
            (f"{o}: {label}", discrete["response"][o][key], u)
            for o in ("load", "drive")
            for key, label, u in (
                ("rise_time_s", "rise time", unit),
                ("settling_time_s", "settling time", unit),
                ("overshoot_pct", "overshoot", "%"),
            )
        ]
    )
    c = discrete["controller"]
    equation = (
        f"<p>Difference equation of the controller:</p><pre>{escape(c['difference_equation'])}</pre>"
        f"<p>a = {escape(', '.join(map(repr, c['a'])))}; b_r = {escape(', '.join(map(repr, c['b_r'])))}; "
        f"b_y = {escape(', '.join(map(repr, c['b_y'])))}</p>"
    )
    return section("sampled", "Sampled implementation", table(None, ["quantity", "value"], rows) + equation)


def warnings_section(warnings: Sequence[str]) -> str:
    body = (
        '<ul class="warnings">' + "".join(f"<li>{escape(w)}</li>" for w in warnings) + "</ul>"
        if warnings
        else "<p>None.</p>"
    )
    return section("warnings", "Warnings", body)


def spec_section(spec_text: str | None, source: str, version: str, origin: str = "Read from") -> str:
    text = (
        f'<pre id="spec-text">{escape(spec_text)}</pre>'
        if spec_text is not None
        else "<p>The spec was given as data, not as a file.</p>"
    )
    return section(
        "spec",
        "The spec",
        f"<p>{escape(origin)} <code>{escape(source)}</code>; reported by cdm {escape(version)}.</p>" + text,
    )


# -- cdm vary: the fixed controller on varied drives, ideal and as built ----------------------
def _count_cell(count: int, total: int, check: str, plant: str) -> str:
    """How many of the drives pass one check, as the report counted them: met when all do."""
    text = f"{count} of {total} ({share_percent(count, total)})"
    return _met_cell(count == total, text, check, plant)


def vary_verdict_section(review: dict) -> str:
    """The share of drives that meet the spec, ideal plant, drive as built and both (the summary's
    `met` and `share_met`, the exit code's verdict), and the stable loops of each."""
    summary, meta = review["summary"], review["meta"]
    total, invalid = summary["rows"], summary["invalid"]
    sampled = review.get("sampled_met") is not None
    columns = ["check", "ideal plant", "drive as built"] + (["sampled, as built"] if sampled else [])
    columns.append("every loop: the verdict" if sampled else "both: the verdict")
    stable = (
        '<th scope="row">closed loop stable</th>'
        + _count_cell(total - invalid - summary["unstable_ideal"], total, "stable", "ideal")
        + _count_cell(total - invalid - summary["unstable_as_built"], total, "stable", "actual")
        + (_count_cell(total - invalid - summary["unstable_sampled"], total, "stable", "sampled") if sampled else "")
        + "<td>—</td>"
    )
    meets = (
        '<th scope="row">meets the spec: stable, not degenerate, every requirement met</th>'
        + _count_cell(review["ideal_met"], total, "meets_spec", "ideal")
        + _count_cell(review["as_built_met"], total, "meets_spec", "actual")
        + (_count_cell(review["sampled_met"], total, "meets_spec", "sampled") if sampled else "")
        + _count_cell(summary["met"], total, "meets_spec", "both")
    )
    limits = meta["requirements"]
    stated = [requirement_label({"name": k, "limit": v}) for k, v in limits.items()]
    if meta.get("target"):
        t = meta["target"]
        stated.append(f"target: {t['output']} rise time 10-90 % <= {text_cell(t['rise_time_s'])} {meta['time_unit']}")
    if meta.get("torque_max") is not None:
        stated.append(f"torque limit: the load step's peak motor torque < {text_cell(meta['torque_max'])} N m")
    loops = "every loop" if sampled else "both its loops"
    note = (
        "<p>"
        + escape(
            f"The spec's requirements: {', '.join(stated)}; a drive meets the spec when {loops} are stable, "
            "not degenerate (PM >= 1 deg, Ms and Mt <= 100) and meet them."
            if stated
            else f"The spec states no requirements: a drive meets it when {loops} are stable and not "
            "degenerate (PM >= 1 deg, Ms and Mt <= 100)."
        )
        + "</p>"
    )
    if invalid:
        note += f"<p>{invalid} of the changes make no two-mass drive: they count as failing.</p>"
    met = bool(review["all_met"])
    share = f"{summary['met']} of {total} drives ({share_percent(summary['met'], total)})"
    headline = (
        f"MET: {share} meet the spec, on the ideal plant and as built"
        if met
        else f"NOT MET: {share} meet the spec, on the ideal plant and as built"
    )
    return section(
        "verdict",
        "Verdict",
        f'<div class="verdict {"met" if met else "not-met"}" data-all-met="{str(met).lower()}">'
        f'<p class="headline" id="verdict-headline">{escape(headline)}</p>'
        + table(None, columns, [stable, meets], "verdict-table")
        + note
        + "</div>",
    )


NOMINAL_FIELDS = {
    "q": ("inertia ratio q (normalized model (13))", ""),
    "J": ("total inertia J = Jm + Jl", "kg m^2"),
    "Jm": ("motor inertia Jm", "kg m^2"),
    "Jl": ("load inertia Jl", "kg m^2"),
    "Ks": ("shaft stiffness Ks", "N m/rad"),
    "omega_a": ("anti-resonance w_a", "rad/s"),
    "omega_r": ("resonance w_r", "rad/s"),
    "f_a_hz": ("anti-resonance f_a", "Hz"),
    "f_r_hz": ("resonance f_r", "Hz"),
    "cs": ("shaft damping cs", "N m s/rad"),
    "bl": ("load friction bl", "N m s/rad"),
    "torque_lag_s": ("torque lag T (1/(T s + 1))", "s"),
    "delay_s": ("speed measurement delay", "s"),
}


def _variation_text(parameter: dict) -> str:
    if parameter["distribution"] == "normal":
        return f"normal, sigma {text_cell(parameter['sigma_pct'], '%')}"
    return f"{text_cell(parameter['low_pct'])} % to {text_cell(parameter['high_pct'])} %"


def vary_plant_section(review: dict) -> str:
    """The nominal drive, what is varied and how, and the fixed controller's gains."""
    meta, normalized = review["meta"], review["meta"]["time_unit"] == "normalized"
    nominal = [
        (label + (" (derived)" if review["form"] == "measured" and name in ("Jl", "Ks") else ""), value, unit)
        for name, (label, unit) in NOMINAL_FIELDS.items()
        if (value := review["nominal"].get(name)) is not None
    ]
    if normalized:  # every field of the normalized model (13) is a number without unit
        nominal = [(label, value, "") for label, value, _ in nominal]
    varied = [
        f"<td>{escape(p['name'])}</td>{_td(p['nominal'])}<td>{escape(_variation_text(p))}</td>"
        for p in meta["parameters"]
    ]
    how = (
        f"a grid of {meta['points']} values per parameter"
        if meta["mode"] == "grid"
        else f"Monte-Carlo: {meta['samples']} random drives from seed {meta['seed']}"
    )
    gains = [(name, review["gains"][name], "" if normalized else GAIN_UNITS[name]) for name in GAIN_UNITS]
    losses = ("cs", "bl", "torque_lag_s", "delay_s")
    ideal = all(not review["nominal"].get(k) for k in losses) and not any(
        p["name"] in losses for p in meta["parameters"]
    )
    note = (
        "<p>The nominal drive as built is the ideal model (9): no damping, friction, lag or delay in the spec, "
        "so its loop is the ideal plant's.</p>"
        if ideal
        else ""
    )
    return section(
        "plant",
        "Plant",
        table("the nominal drive", ["quantity", "value"], _rows(nominal))
        + note
        + table(f"varied: {how}", ["field", "nominal", "relative change"], varied, "varied-table")
        + table(
            f"the fixed {meta['controller']} controller, designed for the nominal drive",
            ["gain", "value"],
            _rows(gains),
        ),
    )


WORST_LABELS = {
    "phase_margin_deg": ("phase margin (least)", "deg"),
    "gain_margin": ("gain margin (least)", ""),
    "ms": ("Ms = max|S| (largest)", ""),
    "mt": ("Mt = max|T| (largest)", ""),
    "load_overshoot_pct": ("load overshoot (largest)", "%"),
    "load_rise_time_s": ("load rise time 10-90 % (longest)", "s"),
    "load_settling_time_s": ("load settling time 2 % (longest)", "s"),
    "drive_overshoot_pct": ("drive overshoot (largest)", "%"),
    "load_step_peak": ("load-step peak deviation (largest)", "rad/s"),
    "load_step_recovery_time_s": ("load-step recovery 2 % (longest)", "s"),
    "delay_margin_s": ("delay margin (least)", "s"),
    "drive_rise_time_s": ("drive rise time 10-90 % (longest)", "s"),
    "load_step_torque_peak": ("load-step motor torque peak (largest)", "N m"),
}


def _plant_of(case: dict) -> str:
    """The drive that gives a worst case: its row and the change of each parameter."""
    if case["index"] is None:
        return "—"
    changes = ", ".join(f"{name} {signed_change(change)} %" for name, change in (case["changes_pct"] or {}).items())
    return f"row {case['index']}: {changes}"


def vary_worst_section(review: dict) -> str:
    """The worst value of each figure over the stable rows, ideal and as built, with the drive that gives it."""
    normalized = review["meta"]["time_unit"] == "normalized"
    worst = {(w["loop"], w["metric"]): w for w in review["summary"]["worst"]}
    loops = [("ideal", "ideal plant"), ("as_built", "drive as built")]
    if review.get("sampled_met") is not None:
        loops.append(("sampled", "sampled, as built"))
    rows = []
    for metric, (label, unit) in WORST_LABELS.items():
        unit = "" if normalized and unit in ("s", "rad/s", "N m") else unit
        cells = f'<th scope="row">{escape(label)}</th>'
        for loop, _ in loops:
            case = worst.get((loop, metric))
            if case is None:
                cells += "<td>—</td><td>—</td>"
                continue
            cells += f'{_td(case["value"], unit)}<td data-row="{case["index"]}">{escape(_plant_of(case))}</td>'
        rows.append(cells)
    return section(
        "worst-cases",
        "Worst cases",
        table(
            "worst case of each figure over the stable drives, and the drive that gives it",
            ["figure"] + [c for _, name in loops for c in (name, "drive giving it")],
            rows,
            "worst-table",
        ),
    )


def vary_page(
    review: dict,
    figures: Sequence[Figure],
    renderables: Sequence,
    warnings: Sequence[str],
    spec_text: str | None,
    source: str,
    version: str,
) -> str:
    """The review of `cdm vary`: the verdict (share of drives that meet the spec, ideal and as built),
    the plant and what is varied, the robustness cloud, the worst cases with the drive that gives
    each, the first rows, the warnings, the spec and the version, in this order."""
    meta = review["meta"]
    shown = "".join(figure(key, caption, svg) for key, caption, svg in figures)
    sections = [
        vary_verdict_section(review),
        vary_plant_section(review),
        section("robustness", "Robustness", shown),
        vary_worst_section(review),
        section("rows", "Rows", rich_tables(renderables)),
        warnings_section(list(warnings)),
        spec_section(spec_text, source, version),
    ]
    names = ", ".join(p["name"] for p in meta["parameters"])
    title = f"Robustness review: {meta['name']}" if meta.get("name") else "Robustness review"
    subtitle = (
        f"the {meta['controller']} controller designed for the nominal drive, held fixed while {names} vary "
        f"({meta['mode']}), on the ideal plant and the drive as built (cdm vary) from {source}"
    )
    return page(title, subtitle, sections, version)


def _figures(figures: dict, *keys: str) -> str:
    return "".join(figure(k, figures[k][0], figures[k][1]) for k in keys if k in figures)


def design_page(
    data: dict,
    figures: Sequence[Figure],
    spec_text: str | None,
    source: str,
    version: str,
    extra: Sequence[str] = (),
    command: str = "cdm design",
) -> str:
    """The design review: verdict, plant, gains, step responses, load step, the loop, the coefficient
    diagram, the sampled implementation, `extra` sections, warnings, the spec and the version, in this order."""
    shown = {key: (caption, svg) for key, caption, svg in figures}
    name = data.get("name")
    title = f"Design review: {name}" if name else "Design review"
    warnings = list(data["warnings"]) + list((data.get("discrete") or {}).get("warnings", []))
    sections = [
        verdict_section(data),
        plant_section(data),
        gains_section(data),
        step_section(data, shown),
        load_step_section(data, shown),
        loop_section(data, shown),
        diagram_section(data, shown),
        sampled_section(data),
        *extra,
        warnings_section(warnings),
        spec_section(spec_text, source, version),
    ]
    subtitle = f"{data['controller']} speed controller of a two-mass drive, designed by {command} from {source}"
    return page(title, subtitle, [s for s in sections if s], version)


# -- the other commands: their tables, figures, spec and version ----------------------------
def rich_tables(renderables: Sequence) -> str:
    """The command's tables (rich renderables, as `-f table` prints them) as HTML tables and paragraphs."""
    from rich.table import Table

    blocks = []
    for item in renderables:
        if not isinstance(item, Table):
            text = plain_text(item)
            if text.strip():
                blocks.append(f"<p>{escape(text)}</p>")
            continue
        header = [plain_text(c.header) for c in item.columns]
        rows = [
            "".join(
                f'<td class="num">{escape(plain_text(v))}</td>'
                if c.justify == "right"
                else f"<td>{escape(plain_text(v))}</td>"
                for c, v in zip(item.columns, values)
            )
            for values in zip(*(c.cells for c in item.columns))
        ]
        blocks.append(table(plain_text(item.title) if item.title else None, header, rows))
    return "".join(blocks)


def report_page(
    title: str,
    subtitle: str,
    met: bool,
    headline: str,
    renderables: Sequence,
    figures: Sequence[Figure],
    spec_text: str | None,
    source: str,
    version: str,
    warnings: Sequence[str] = (),
    hook: str = "",
    origin: str = "Read from",
) -> str:
    """The page of tune, vary, simulate or identify: the verdict the report decided, its figures, the
    command's tables (after `hook`, markup of the command's own), the warnings, the spec and the version."""
    verdict = section(
        "verdict",
        "Verdict",
        f'<div class="verdict {"met" if met else "not-met"}" data-all-met="{str(bool(met)).lower()}">'
        f'<p class="headline" id="verdict-headline">{escape(headline)}</p></div>',
    )
    shown = "".join(figure(key, caption, svg) for key, caption, svg in figures)
    sections = [
        verdict,
        section("figures", "Figures", shown) if shown else "",
        section("results", "Results", hook + rich_tables(renderables)),
        warnings_section(list(warnings)),
        spec_section(spec_text, source, version, origin),
    ]
    return page(title, subtitle, [s for s in sections if s], version)


__all__ = ["NOT_A_NUMBER", "design_page", "report_page", "vary_page", "escape", "figure", "table"]
