"""Loops with several outputs, control effort, input disturbances and loop variations -> plain data and tables."""

from __future__ import annotations

import math
from typing import Any

from .encode import change_percent, json_number, text_cell
from .serialize import analysis_to_dict
from .tables import analysis_tables, key_value_table, rows_table


def excursion_to_dict(e) -> dict[str, Any] | None:
    """A step response: final value, the value of largest magnitude and when, the settling time; rise
    time and overshoot only where the final value is non-zero."""
    if e is None:
        return None
    m = e.metrics
    return {
        "final_value": json_number(e.final_value),
        "peak": json_number(e.peak),
        "peak_time_s": json_number(e.peak_time),
        "settling_time_s": json_number(e.settling_time),
        "rise_time_s": json_number(m.rise_time_s) if m else None,
        "overshoot_pct": json_number(m.overshoot_pct) if m else None,
    }


def responses_to_dict(found, outputs) -> dict[str, Any]:
    """`control_effort` (u for a unit reference step) and `disturbance_step` (every output and u for a
    unit step at the plant input)."""
    effort = excursion_to_dict(found.control_effort)
    return {
        "control_effort": None if effort is None else {"peak_u": effort["peak"], **effort},
        "disturbance_step": None
        if found.disturbance is None
        else {
            "outputs": {name: excursion_to_dict(found.disturbance[name]) for name in outputs},
            "u": excursion_to_dict(found.disturbance_control),
        },
    }


def margins_only_loop_to_dict(name: str | None, result, degenerate: bool, all_met: bool) -> dict[str, Any]:
    """cdm loop with delay_s or sample_time_s (core.general.loop.MarginsOnlyLoop): the margins, and
    the keys of the CDM analysis and the step responses listed in `not_computed` with the reason."""
    from .serialize import loop_robustness_to_dict

    sampled = result.sample_time is not None
    reason = (
        "the loop is sampled: its closed loop is a polynomial in z, not P = Ac Ap + Bc Bp, and its step "
        "responses are not computed"
        if sampled
        else "with a delay the characteristic function Ac Ap + Bc Bp e^{-sT} is not a polynomial: it has no "
        "coefficients, ratios or finite set of roots, and its step responses are not computed"
    )
    return {
        "name": name,
        "delay_s": result.delay,
        "sample_time_s": result.sample_time,
        "nyquist_frequency_rad_s": json_number(math.pi / result.sample_time) if sampled else None,
        "ac_ap": result.ac_ap.tolist(),
        "bc_bp": result.bc_bp.tolist(),
        "robustness": loop_robustness_to_dict(result.margins),
        "stable": result.margins.stable,
        "stability_test": "Routh test of the loop in w, z = (1 + w)/(1 - w)"
        if sampled
        else "argument principle on Ac Ap + Bc Bp e^{-sT} along the jw axis",
        "not_computed": [
            "coefficients",
            "gamma",
            "tau",
            "roots",
            "reference_step",
            "control_effort",
            "disturbance_step",
        ],
        "not_computed_note": reason,
        "degenerate": degenerate,
        "all_met": all_met,
    }


def margins_only_loop_tables(d: dict[str, Any]) -> list:
    """The table of cdm loop with delay_s or sample_time_s."""
    from rich.text import Text

    rob = d["robustness"]
    form = (
        f"sampled every {text_cell(d['sample_time_s'])} (Nyquist {text_cell(d['nyquist_frequency_rad_s'])} rad/s)"
        if d["sample_time_s"] is not None
        else f"delay {text_cell(d['delay_s'])}"
    )
    rows = [
        ("loop", form),
        ("stable", f"{text_cell(d['stable'])} ({d['stability_test']})"),
        ("phase margin", text_cell(rob["phase_margin_deg"], "deg")),
        ("gain margin", text_cell(rob["gain_margin"])),
        ("Ms, Mt", f"{text_cell(rob['ms'])}, {text_cell(rob['mt'])}"),
        ("delay margin", text_cell(rob["delay_margin_s"])),
    ]
    return [key_value_table("loop", rows), Text("not computed: " + d["not_computed_note"])]


def _robustness(m) -> dict[str, Any]:
    from .serialize import loop_robustness_to_dict

    return loop_robustness_to_dict(m)


def multi_loop_to_dict(name: str | None, result) -> dict[str, Any]:
    """cdm loop with several outputs. `bc_bp` is sum_k B_ck B_pk; the margins are of the loop broken
    at the plant input."""
    return {
        "name": name,
        "outputs": list(result.outputs),
        **analysis_to_dict(result.polynomial),
        "ac_ap": result.ac_ap.tolist(),
        "bc_bp": result.feedback.tolist(),
        "prefilter_Ba": result.prefilter,
        "loop": "broken at the plant input: L = sum_k Bck Bpk / (Ac Ap)",
        "robustness": _robustness(result.margins),
        "reference_step": None
        if result.reference is None
        else {n: excursion_to_dict(result.reference[n]) for n in result.outputs},
        **responses_to_dict(result, result.outputs),
    }


def _response_row(label: str, e: dict[str, Any] | None) -> dict[str, Any]:
    e = e or {}
    return {
        "response": label,
        "final": e.get("final_value"),
        "peak": e.get("peak"),
        "peak at": e.get("peak_time_s"),
        "settling": e.get("settling_time_s"),
        "rise": e.get("rise_time_s"),
        "overshoot %": e.get("overshoot_pct"),
    }


def response_rows(d: dict[str, Any], first: str | None) -> list[dict[str, Any]]:
    rows = []
    if isinstance(d.get("reference_step"), dict) and "outputs" in d:
        rows += [_response_row(f"{n} / r ({first} reference)", e) for n, e in d["reference_step"].items()]
    if d.get("control_effort"):
        rows.append(_response_row("u / r (control effort)", d["control_effort"]))
    if d.get("disturbance_step"):
        rows += [_response_row(f"{n} / d (input disturbance)", e) for n, e in d["disturbance_step"]["outputs"].items()]
        if d["disturbance_step"]["u"]:
            rows.append(_response_row("u / d", d["disturbance_step"]["u"]))
    for name, w in (d.get("disturbance_inputs") or {}).items():
        for kind in ("step", "impulse"):
            for signal in ("y", "u"):
                if w[kind][signal]:
                    rows.append(_response_row(f"{signal} / {name} ({kind})", w[kind][signal]))
    return rows


def disturbance_inputs_to_dict(found: dict) -> dict[str, Any]:
    """Per disturbance input w: the output y and the control u for a unit step and a unit impulse of w."""
    return {
        name: {
            "step": {"y": excursion_to_dict(d.step_output), "u": excursion_to_dict(d.step_control)},
            "impulse": {"y": excursion_to_dict(d.impulse_output), "u": excursion_to_dict(d.impulse_control)},
        }
        for name, d in found.items()
    }


def multi_loop_tables(d: dict[str, Any]) -> list:
    rob = d["robustness"]
    extra = key_value_table(
        "loop broken at the plant input, L = sum Bck Bpk / (Ac Ap)",
        [
            ("outputs (the reference acts on the first)", ", ".join(d["outputs"])),
            (f"prefilter B_a = P(0)/B_p,{d['outputs'][0]}(0)", text_cell(d["prefilter_Ba"])),
            ("phase margin", text_cell(rob["phase_margin_deg"], "deg")),
            ("gain margin (upper, lower)", f"{text_cell(rob['gain_margin'])}, {text_cell(rob['gain_margin_lower'])}"),
            ("Ms, Mt", f"{text_cell(rob['ms'])}, {text_cell(rob['mt'])}"),
        ],
    )
    rows = response_rows(d, d["outputs"][0])
    out = analysis_tables(d)[:3] + [extra]
    return out + (
        rows_table("unit step and impulse responses (times in the plant's unit)", rows, digits=5) if rows else []
    )


def effort_tables(d: dict[str, Any]) -> list:
    """The control-effort and disturbance rows added to a one-output cdm loop report."""
    rows = response_rows(d, None)
    return rows_table("unit step and impulse responses (times in the plant's unit)", rows, digits=5) if rows else []


def loop_variation_rows(rows) -> list[dict[str, Any]]:
    """cdm vary on a loop spec: one flat row per parameter value (outputs prefixed by their name)."""
    out = []
    for r in rows:
        row = {
            r.parameter: r.value,
            "change_pct": change_percent(r.change),
            "stable": r.stable,
            "phase_margin_deg": json_number(r.margins.phase_margin_deg) if r.margins else None,
            "gain_margin": json_number(r.margins.gain_margin) if r.margins else None,
            "ms": json_number(r.margins.ms) if r.margins else None,
            "mt": json_number(r.margins.mt) if r.margins else None,
        }
        for name in r.outputs:
            e = excursion_to_dict(r.reference[name]) if r.reference else None
            for key, label in (
                ("overshoot_pct", "overshoot_pct"),
                ("rise_time_s", "rise_time_s"),
                ("settling_time_s", "settling_time_s"),
                ("peak", "peak"),
            ):
                row[f"{name}_{label}"] = e[key] if e else None
        effort = excursion_to_dict(r.control_effort)
        row["peak_u"] = effort["peak"] if effort else None
        out.append(row)
    return out


def parameter_range_to_dict(r) -> dict[str, Any]:
    """The exact stability intervals of the varied parameter (null ends are unbounded)."""
    return {
        "parameter": r.parameter,
        "nominal": r.nominal,
        "intervals": [[json_number(lo), json_number(hi)] for lo, hi in r.result.intervals],
        "nominal_interval": None if r.nominal_interval is None else [json_number(x) for x in r.nominal_interval],
        "boundaries": [{"value": b.value, "kind": b.kind, "omega_rad_s": b.omega} for b in r.result.boundaries],
        "p0": list(r.p0),
        "p1": list(r.p1),
        "method": "P(k) = P0 + k P1 (affinity checked at four values); boundaries from the jw-axis conditions, "
        "one exact Routh test per interval",
    }


_SHORT = {
    "change_pct": "change %",
    "phase_margin_deg": "PM deg",
    "gain_margin": "GM",
    "ms": "Ms",
    "mt": "Mt",
    "overshoot_pct": "OS %",
    "rise_time_s": "rise",
    "settling_time_s": "settling",
    "peak": "peak",
    "peak_u": "peak u",
}


def _short(row: dict[str, Any]) -> dict[str, Any]:
    """A row with the table's short headings (an unbounded gain margin is null, shown as every null)."""
    out = {}
    for key, value in row.items():
        head, _, tail = key.partition("_")
        label = _SHORT.get(key) or (f"{head} {_SHORT[tail]}" if tail in _SHORT and key not in _SHORT else key)
        out[label] = value
    return out


def variation_tables(d: dict[str, Any]) -> list:
    from rich.text import Text

    rows = [_short(row) for row in d["rows"]]
    name = d["parameter"]
    loop_keys = [name, "change %", "stable", "PM deg", "GM", "Ms", "Mt", "peak u"]
    out = rows_table(
        f"fixed controller, {name} varied (nominal {text_cell(d['nominal'])})",
        [{k: r[k] for k in loop_keys} for r in rows],
        digits=4,
    )
    for output in d["outputs"]:
        columns = [k for k in (rows[0] if rows else {}) if k.startswith(f"{output} ")]
        out += rows_table(
            f"{output} for a unit reference step",
            [{name: r[name], **{k: r[k] for k in columns}} for r in rows],
            digits=4,
        )
    r = d["stability_range"]
    if r is not None:

        def edge(x):
            return "inf" if x is None else f"{x:.10g}"

        spans = ", ".join(f"({edge(lo) if lo is not None else '-inf'}, {edge(hi)})" for lo, hi in r["intervals"])
        here = r["nominal_interval"]
        out.append(
            Text(
                f"exact stability range of {r['parameter']}: "
                + (
                    f"{edge(here[0]) if here[0] is not None else '-inf'} < {r['parameter']} < {edge(here[1])} around the nominal "
                    f"{text_cell(r['nominal'])}"
                    if here
                    else f"the nominal {text_cell(r['nominal'])} is not in a stable interval"
                )
                + (f"; every stable interval: {spans}" if len(r["intervals"]) > 1 or not here else "")
            )
        )
        for b in r["boundaries"]:
            where = f" at w = {b['omega_rad_s']:.6g} rad/s" if b["omega_rad_s"] else ""
            out.append(Text(f"  {r['parameter']} = {b['value']:.10g}: a root reaches {b['kind']}{where}"))
    return out


def loop_responses_to_dict(responses, inputs, named: bool) -> dict[str, Any]:
    """control_effort, disturbance_step (and disturbance_inputs with named inputs) of a one-output
    loop; null when the loop is unstable (responses is None)."""
    if responses is None:
        return {"control_effort": None, "disturbance_step": None} | ({"disturbance_inputs": None} if named else {})
    data = responses_to_dict(responses, ["y"])
    if named:
        data["disturbance_inputs"] = disturbance_inputs_to_dict(inputs)
    return data
