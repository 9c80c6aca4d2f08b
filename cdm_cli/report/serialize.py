"""Results -> plain data: the dicts behind every command's JSON (and its CSV rows and tables).

Values stay floats here, NaN and inf included where a quantity is undefined or
unbounded; the encoders (report.encode) apply the one rule for them on the way out.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from .encode import json_number

if TYPE_CHECKING:  # pragma: no cover - types only: the verdicts come made, with the results
    from ..core.drive.assessment import Assessment, Requirements, Target
    from ..core.drive.sweep_checks import SweepChecks, SweepVerdict
    from ..core.drive.twomass import MipdGains, TwoMassDesign
    from ..core.response import StepMetrics


def _gains(g: MipdGains) -> dict[str, float]:
    return {"Kp": float(g.Kp), "Ki": float(g.Ki), "Kd": float(g.Kd), "Td": float(g.Td)}


def metrics_to_dict(m: StepMetrics | None) -> dict[str, Any]:
    if m is None:
        return {"rise_time_s": None, "settling_time_s": None, "overshoot_pct": None, "peak_time_s": None}
    return {
        "rise_time_s": json_number(m.rise_time_s),
        "settling_time_s": json_number(m.settling_time_s),
        "overshoot_pct": json_number(m.overshoot_pct),
        "peak_time_s": json_number(m.peak_time_s),
    }


def design_to_dict(name: str | None, design: TwoMassDesign, assessment: Assessment, conditions: dict) -> dict[str, Any]:
    """`conditions` are the Lipatov-Sokolov verdicts of the design's ratios (core.poly.ratios.lipatov_sokolov)."""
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
            "min": json_number(tau.tau_min),
            "max": json_number(tau.tau_max),
            "physical_s": None if plant.normalized else design.tau_physical_s,
            "reason": tau.reason,
        },
        "coefficients": list(design.coefficients),
        "gains": {
            "normalized": _gains(design.gains),
            "physical": None if plant.normalized else _gains(design.physical_gains),
        },
        "response": {"load": metrics_to_dict(assessment.load), "drive": metrics_to_dict(assessment.drive)},
        "robustness": {
            "phase_margin_deg": json_number(margins.phase_margin_deg),
            "phase_margin_frequency_rad_s": json_number(margins.phase_margin_frequency_rad_s),
            "gain_margin": json_number(margins.gain_margin),
            "gain_margin_db": json_number(20 * math.log10(margins.gain_margin)) if margins.gain_margin else None,
            "gain_margin_frequency_rad_s": json_number(margins.gain_margin_frequency_rad_s),
            "gain_margin_lower": json_number(margins.gain_margin_lower),
            "gain_crossings_rad_s": [json_number(w) for w in margins.gain_crossings_rad_s],
            "phase_margins_deg": [json_number(p) for p in margins.phase_margins_deg],
            "ms": json_number(margins.ms),
            "ms_frequency_rad_s": json_number(margins.ms_frequency_rad_s),
            "mt": json_number(margins.mt),
            "mt_frequency_rad_s": json_number(margins.mt_frequency_rad_s),
            "delay_margin_s": json_number(margins.delay_margin),
            "delay_margin_frequency_rad_s": json_number(margins.delay_margin_frequency_rad_s),
            "stable": margins.stable,
            "closed_loop_poles": [None if p is None else [p.real, p.imag] for p in margins.closed_loop_poles],
            "closed_loop_poles_note": margins.closed_loop_poles_note,
        },
        "target": None
        if target is None
        else {
            "output": target.output,
            "rise_time_s": target.rise_time_s,
            "achieved_rise_time_s": json_number(target.achieved_rise_time_s),
            "met": target.met,
            "note": target.note,
            "reachable_rise_time_s": [list(i) for i in reachable.intervals] if reachable else None,
            "unstable_tau": [list(i) for i in reachable.unstable_tau] if reachable else None,
        },
        "lipatov_sokolov": {
            name: {"holds": v.holds, "index": v.index, "conclusion": v.conclusion} for name, v in conditions.items()
        },
        "requirements": [
            {"name": c.name, "limit": c.limit, "value": json_number(c.value), "met": c.met} for c in assessment.checks
        ],
        "warnings": list(assessment.warnings),
        "degenerate": assessment.degenerate,
        "all_met": assessment.all_met,
        "assignment_error": design.assignment_error,
    }


# -- sweeps ---------------------------------------------------------------------
def sweep_columns(result, parameter: str | None = None) -> dict[str, Any]:
    """Ordered columns of a sweep; `parameter` names the swept physical field, if any.

    Times without `_s` are normalized (t* = w_a t); with a physical sweep the
    physical gains and times in seconds follow.
    """
    import numpy as np

    plants, omega_a = result.plants, np.broadcast_to(result.plants.omega_a, result.q_values.shape)
    columns: dict[str, Any] = {}
    if parameter:
        columns[parameter] = np.broadcast_to(getattr(plants, parameter), result.q_values.shape)
    columns.update(
        {
            "q": result.q_values,
            "feasible": result.feasible,
            "tau1": result.tau1,
            "tau2": result.tau2,
            "tau": result.tau,
            "Kp": result.gains.Kp,
            "Ki": result.gains.Ki,
            "Kd": result.gains.Kd,
            "Td": result.gains.Td,
            "phase_margin_deg": result.phase_margin_deg,
            "gain_margin": result.gain_margin,
            "ms": result.ms,
            "mt": result.mt,
            "stable": result.stable,
            "degenerate": result.degenerate,
            "load_overshoot_pct": result.load_overshoot_pct,
            "load_rise_time": result.load_rise_time,
            "load_settling_time": result.load_settling_time,
            "drive_overshoot_pct": result.drive_overshoot_pct,
            "drive_rise_time": result.drive_rise_time,
            "drive_settling_time": result.drive_settling_time,
        }
    )
    if parameter:
        physical = result.physical_gains
        columns.update(
            {
                "omega_a": omega_a,
                "omega_r": np.broadcast_to(plants.omega_r, omega_a.shape),
                "Kp_physical": physical.Kp,
                "Ki_physical": physical.Ki,
                "Kd_physical": physical.Kd,
                "Td_physical_s": physical.Td,
                "tau_s": np.where(result.feasible, result.tau / omega_a, np.nan),
                "load_rise_time_s": result.load_rise_time / omega_a,
                "load_settling_time_s": result.load_settling_time / omega_a,
                "drive_rise_time_s": result.drive_rise_time / omega_a,
                "drive_settling_time_s": result.drive_settling_time / omega_a,
            }
        )
    return columns


def sweep_spec_to_dict(target: Target | None, requirements: Requirements | None) -> dict[str, Any]:
    """The target and the stated requirements a sweep checks on its rows, for its JSON."""
    stated = {k: v for k, v in vars(requirements).items() if v is not None} if requirements else {}
    return {
        "target": None if target is None else {"rise_time_s": target.rise_time_s, "output": target.output},
        "requirements": stated,
    }


def sweep_check_columns(checks: SweepChecks) -> dict[str, Any]:
    """The columns of the checks of a sweep's rows (core.drive.sweep_checks.SweepChecks): each stated
    check on the ideal loop (`ideal_<check>_met`) and on the drive as built (`as_built_<check>_met`),
    with a drive as built whether each loop meets the spec (`ideal_met`, `as_built_met`), then `met`."""
    columns: dict[str, Any] = {f"ideal_{name}_met": met for name, met in checks.ideal.items()}
    columns.update({f"as_built_{name}_met": met for name, met in (checks.as_built or {}).items()})
    if checks.as_built_met is not None:
        columns.update({"ideal_met": checks.ideal_met, "as_built_met": checks.as_built_met})
    columns["met"] = checks.met
    return columns


def sweep_verdict_to_dict(verdict: SweepVerdict) -> dict[str, Any]:
    """core.drive.sweep_checks.SweepVerdict as plain data: counts, the share met, and the rows that miss the spec."""
    return {
        "rows": verdict.rows,
        "met": verdict.met,
        "share_met": verdict.share_met,
        "missed": verdict.missed_count,
        "infeasible": verdict.infeasible,
        "unstable": verdict.unstable,
        "unstable_as_built": verdict.unstable_as_built,
        "degenerate": verdict.degenerate,
        "failed": dict(verdict.failed),
        "missed_rows": [
            {"first": r.first, "last": r.last, "from": json_number(r.low), "to": json_number(r.high)}
            for r in verdict.missed
        ],
    }


# -- polynomial toolkit ---------------------------------------------------------
def step_summary(m: StepMetrics | None) -> dict[str, Any]:
    """Rise time, settling time and overshoot only: the columns of per-order tables."""
    metrics = metrics_to_dict(m)
    return {k: metrics[k] for k in ("rise_time_s", "settling_time_s", "overshoot_pct")}


def step_to_dict(m: StepMetrics | None) -> dict[str, Any]:
    return metrics_to_dict(m) | ({"peak": json_number(m.peak), "final_value": json_number(m.final_value)} if m else {})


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
        "roots": [
            {
                "re": None if r.value is None else r.value.real,
                "im": None if r.value is None else r.value.imag,
                "damping": r.damping,
                "error_bound": json_number(r.error_bound),
            }
            for r in a.roots
        ],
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


def target_to_dict(t) -> dict[str, Any]:
    return {
        "order": len(t.coefficients) - 1,
        "gamma": list(t.gamma),
        "tau": t.tau,
        "coefficients": list(t.coefficients),
        "response": step_to_dict(t.response),
        "unit_tau_response": step_to_dict(t.unit_response),
    }


def sensitivity_to_dict(result, omega, magnitudes) -> dict[str, Any]:
    n = len(result.gamma) + 1
    return {
        "gamma": list(result.gamma),
        "tau": result.tau,
        "peaks": [
            {
                "index": i + 1,
                "peak": json_number(float(p)),
                "frequency_rad_s": json_number(float(w)),
                "limit_at_infinity": n - (i + 1),
            }
            for i, (p, w) in enumerate(zip(result.peak, result.peak_frequency))
        ],
        "table": [
            {"omega_rad_s": float(w), **{f"S_gamma{i + 1}": float(m) for i, m in enumerate(column)}}
            for w, column in zip(omega, magnitudes.T)
        ],
    }


def tune_to_dict(
    name: str | None,
    result,
    nominal: tuple[TwoMassDesign, Assessment] | None,
    search: dict[str, Any],
    conditions: dict,
    nominal_conditions: dict | None,
    nominal_actual=None,
) -> dict[str, Any]:
    """The tuned design's report, the nominal design beside it (None when it does not exist),
    and how the search went; `conditions` are the Lipatov-Sokolov verdicts of each. On a drive as
    built each side of the comparison also carries its `actual_robustness` (the tuned design's
    whole `actual` is added by report.drive)."""
    from .drive import margins_to_dict

    data = design_to_dict(name, result.design, result.assessment, conditions)
    keys = ("gamma", "tau", "gains", "robustness", "response")
    if nominal is not None and nominal_conditions is None:
        raise TypeError("a nominal design comes with its conditions")
    nominal_data = (
        None if nominal is None or nominal_conditions is None else design_to_dict(name, *nominal, nominal_conditions)
    )
    data["comparison"] = {
        "nominal": nominal_data and {k: nominal_data[k] for k in keys},
        "tuned": {k: data[k] for k in keys},
    }
    actual = result.drive.actual if result.drive is not None else None
    if actual is not None:
        data["comparison"]["tuned"]["actual_robustness"] = margins_to_dict(actual.margins)
        if data["comparison"]["nominal"] is not None:
            data["comparison"]["nominal"]["actual_robustness"] = (
                None if nominal_actual is None else margins_to_dict(nominal_actual)
            )
    trade = result.trade_off
    data["search"] = {
        **search,
        "objective": result.objective,
        "points": int(trade.tau.size),
        "feasible_points": int(trade.feasible.sum()),
        "spec_relaxed": result.relaxed,
        "loop": "as_built" if result.on_drive_as_built else "ideal",
        "at_edge": list(result.at_edge),
        "degenerate_gains": list(result.degenerate_gains),
        "unresolvable_better_points": result.unresolvable_better,
    }
    return data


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
        "robustness": {
            "phase_margin_deg": json_number(sampled.phase_margin_deg) if stable else None,
            "gain_margin": json_number(sampled.gain_margin) if stable else None,
            "ms": json_number(sampled.ms) if stable else None,
            "mt": json_number(sampled.mt) if stable else None,
        },
        "response": {"load": metrics(sampled.load), "drive": metrics(sampled.drive)},
        "requirements": [
            {"name": c.name, "limit": c.limit, "value": json_number(c.value), "met": c.met} for c in sampled.checks
        ],
        "degenerate": sampled.degenerate,
        "all_met": sampled.all_met,
        "warnings": list(sampled.warnings),
    }


def solve_to_dict(name: str | None, result) -> dict[str, Any]:
    s = result.structure
    return {
        "name": name,
        "structure": {
            "kind": s.kind,
            "detail": s.detail,
            "equations": s.equations,
            "unknowns": s.unknowns,
            "full_order": s.full_order,
        },
        "solutions": [
            {
                "tau": x.tau,
                "controller": x.controller,
                "coefficients": list(x.coefficients),
                "gamma": list(x.gamma),
                "stable": x.stable,
                "prefilter_Ba": x.prefilter,
                "sign": x.sign,
                "target_scale": x.scale,
            }
            for x in result.solutions
        ],
        "rejected": list(result.rejected),
    }


def first_order_note(polynomial) -> str | None:
    """Why gamma, gamma* and the Lipatov-Sokolov verdicts are empty: a closed loop of degree 1."""
    return "not applicable: P has degree 1" if len(polynomial.coefficients) == 2 else None


def gain_margin_status(value: float | None, stable: bool, missing: str) -> str:
    """What a gain margin's value, or its null, means: "finite"; `missing` ("unbounded" for the upper
    margin, "none" for the lower) on a stable loop; "not_defined" on an unstable one, where margins
    of stability do not exist."""
    return "finite" if value is not None and math.isfinite(value) else (missing if stable else "not_defined")


def loop_robustness_to_dict(m) -> dict[str, Any]:
    """The margins of a loop L = Bc Bp/(Ac Ap), with the frequency of each (rad per time unit of the
    plant; 0 is the limit w -> 0, and a frequency reached as w -> inf is null and named in
    `reached_at_infinity`) and what a null gain margin means."""
    frequencies = {
        "phase_margin": m.phase_margin_frequency_rad_s,
        "gain_margin": m.gain_margin_frequency_rad_s,
        "gain_margin_lower": m.gain_margin_lower_frequency_rad_s,
        "ms": m.ms_frequency_rad_s,
        "mt": m.mt_frequency_rad_s,
    }
    return {
        "phase_margin_deg": json_number(m.phase_margin_deg),
        "phase_margin_frequency_rad_s": json_number(m.phase_margin_frequency_rad_s),
        "gain_crossings_rad_s": [json_number(w) for w in m.gain_crossings_rad_s],
        "phase_margins_deg": [json_number(p) for p in m.phase_margins_deg],
        "gain_margin": json_number(m.gain_margin),
        "gain_margin_db": json_number(20 * math.log10(m.gain_margin)) if m.gain_margin else None,
        "gain_margin_frequency_rad_s": json_number(m.gain_margin_frequency_rad_s),
        "gain_margin_status": gain_margin_status(m.gain_margin, m.stable, "unbounded"),
        "gain_margin_lower": json_number(m.gain_margin_lower),
        "gain_margin_lower_frequency_rad_s": json_number(m.gain_margin_lower_frequency_rad_s),
        "gain_margin_lower_status": gain_margin_status(m.gain_margin_lower, m.stable, "none"),
        "ms": json_number(m.ms),
        "ms_frequency_rad_s": json_number(m.ms_frequency_rad_s),
        "mt": json_number(m.mt),
        "mt_frequency_rad_s": json_number(m.mt_frequency_rad_s),
        "reached_at_infinity": [name for name, w in frequencies.items() if w is not None and w == math.inf],
        # The extra loop delay a stable loop takes (inf: no gain crossing); null for an unstable loop.
        "delay_margin_s": json_number(m.delay_margin) if m.stable and m.delay_margin is not None else None,
        "delay_margin_frequency_rad_s": json_number(m.delay_margin_frequency_rad_s) if m.stable else None,
        "delay_margin_status": gain_margin_status(m.delay_margin, m.stable, "unbounded"),
        "stable": m.stable,
    }


def loop_to_dict(name: str | None, result, degenerate: bool, all_met: bool) -> dict[str, Any]:
    """`degenerate` and `all_met` are the API's verdicts (api.general.LoopReport)."""
    m = result.margins
    return {
        "name": name,
        **analysis_to_dict(result.polynomial),
        "ratios_note": first_order_note(result.polynomial),
        "ac_ap": result.ac_ap.tolist(),
        "bc_bp": result.bc_bp.tolist(),
        "prefilter_Ba": result.prefilter,
        "robustness": loop_robustness_to_dict(m),
        "reference_step": step_to_dict(result.reference),
        "degenerate": degenerate,
        "all_met": all_met,
    }
