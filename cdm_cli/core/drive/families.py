"""Controller families for the normalized two-mass plant (13), and m-IPD with a free gamma_4.

All three families share the loop of (35) with some gains fixed at zero:
    C(s) = (K_d s^2 + K_p s + K_i) / (s (T_d s + 1)),  P_n = (s^2 + 1)/(q s^3 + s),
and the reference enters through the integrator only, so the load and drive
speed responses are K_i/P and K_i (s^2 + 1)/P as for m-IPD.

IP (K_d = T_d = 0). The loop is 4th order:
    P(s) = q s^4 + K_p s^3 + (1 + K_i) s^2 + K_p s + K_i,
so a_3 = a_1 always. Two gains assign two ratios, gamma_1 and gamma_2:
    gamma_1 gamma_2 = a_1 a_2 / (a_0 a_3) = (1 + K_i)/K_i  =>  K_i = 1/(gamma_1 gamma_2 - 1),
    gamma_2 = (1 + K_i)^2 / K_p^2                          =>  K_p = (1 + K_i)/sqrt(gamma_2).
Forced: tau = K_p/K_i and gamma_3 = a_3^2/(a_2 a_4) = (1 + K_i)/(gamma_2 q).
Feasible iff gamma_1 gamma_2 > 1; gamma_3 falls as q grows, which is why the IP
controller suits small q (gamma_3 >= 2 needs q <= (1 + K_i)/(2 gamma_2), 0.3125 nominally).

I-PD (T_d = 0). Also 4th order:
    P(s) = (q + K_d) s^4 + K_p s^3 + (1 + K_i + K_d) s^2 + K_p s + K_i.
a_3 = a_1 with (A.8) gives tau^3 a_0/(gamma_2 gamma_1^2) = tau a_0, so tau is forced:
    tau = gamma_1 sqrt(gamma_2).
Three gains assign gamma_1, gamma_2, gamma_3. a_2 - a_0 - a_4 = 1 - q then gives
    K_i = a_0 = (1 - q) / (gamma_1 gamma_2 - 1 - gamma_1/gamma_3),
    K_p = tau K_i,  K_d = a_4 - q = gamma_1 K_i/gamma_3 - q,
feasible iff gamma_1 gamma_2 - 1 - gamma_1/gamma_3 > 0 (any q < 1 then).

m-IPD with gamma_4 free. With tau chosen instead of forced by (32), a_0 still
follows from (27) as (29) (it involves gamma_1..gamma_3 only), and (28),
a_5 = q (a_3 - a_1), sets gamma_4 in closed form:
    gamma_4 = tau^4 / (q gamma_3^2 gamma_2^2 gamma_1^2 (tau^2 - gamma_2 gamma_1^2)).
gamma_4 > 0 needs tau > gamma_1 sqrt(gamma_2) (the I-PD tau, where T_d* -> 0) and
a_0 > 0 needs tau_min < tau < tau_max (30)-(31); at the roots of (32) gamma_4 is the
assigned value again.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ...errors import InfeasibleDesign
from ..numerics.arrays import Elementwise
from ..poly.ratios import coefficients_from_ratios
from .twomass import (
    NOMINAL_GAMMA,
    MipdGains,
    TauChoice,
    TwoMassDesign,
    TwoMassPlant,
    a0_from_tau,
    closed_loop_polynomial,
    gains_from_coefficients,
    physical_gains,
    require_two_masses,
    tau_limits,
    verify_assignment,
)

NEGLIGIBLE_MOTOR = 1e-12  # smallest q, as NEGLIGIBLE_LOAD bounds 1 - q
_TINY = np.finfo(float).tiny  # the smallest normal double: below it precision is lost


def _out_of_range(value: float) -> bool:
    return not (math.isfinite(value) and abs(value) >= _TINY)


def check_numeric_range(plant: TwoMassPlant, gamma: Sequence[float]) -> None:
    """InfeasibleDesign (exit 3) when the plant or the ratios take the design out of floating point:
    q, 1 - q, w_a, w_r or the unit-tau polynomial of (A.8) overflow or underflow."""
    jm, jl, ks = plant.Jm, plant.Jl, plant.Ks
    with np.errstate(all="ignore"):
        values = {
            "Jm + Jl": jm + jl,
            "q = Jm/(Jm+Jl)": plant.q,
            "1 - q = Jl/(Jm+Jl)": jl / (jm + jl),
            "w_a = sqrt(Ks/Jl)": plant.omega_a,
            "w_r = sqrt(Ks (1/Jm + 1/Jl))": plant.omega_r,
            "Ks/Jm": ks / jm,
            "Ks/Jl": ks / jl,
        }
        unit = coefficients_from_ratios(list(gamma), 1.0, 1.0)
    bad = [f"{name} = {value!r}" for name, value in values.items() if _out_of_range(float(value))]
    if bad:
        raise InfeasibleDesign(
            f"the plant Jm = {jm!r}, Jl = {jl!r}, Ks = {ks!r} leaves floating point: {'; '.join(bad)} "
            "(overflow or underflow); give the plant in units that keep these quantities between 1e-300 and 1e300"
        )
    if plant.q < NEGLIGIBLE_MOTOR:
        # The normalized loop then spans more than 12 decades: its roots and responses are lost to rounding.
        raise InfeasibleDesign(
            f"q = Jm/(Jm+Jl) = {plant.q!r}: the motor inertia is negligible beside the load's (q below "
            f"{NEGLIGIBLE_MOTOR:g}); the normalized loop cannot be computed in double precision. "
            "Are Jm and Jl in the same unit?"
        )
    if any(_out_of_range(float(c)) for c in unit):
        raise InfeasibleDesign(
            f"gamma = {list(gamma)} leaves floating point: the coefficients of (A.8), products of powers "
            f"of the ratios, overflow or underflow ({', '.join(f'{c:.3g}' for c in unit)})"
        )


def check_design_range(design: TwoMassDesign) -> TwoMassDesign:
    """InfeasibleDesign (exit 3) when a gain, tau or a coefficient of the design is not a finite double."""
    values = {
        "tau": design.tau.value,
        **{f"{k}* (normalized)": getattr(design.gains, k) for k in ("Kp", "Ki", "Kd", "Td")},
        **{f"{k} (physical, (15)-(18))": getattr(design.physical_gains, k) for k in ("Kp", "Ki", "Kd", "Td")},
    }
    values.update({f"a_{len(design.coefficients) - 1 - i}": c for i, c in enumerate(design.coefficients)})
    bad = [f"{name} = {value!r}" for name, value in values.items() if not math.isfinite(value)]
    if bad:
        raise InfeasibleDesign(
            f"the design leaves floating point: {'; '.join(bad)}; give the plant in units "
            "that keep the gains within double precision"
        )
    return design


DEFAULT_GAMMA = {"m-ipd": NOMINAL_GAMMA, "i-pd": NOMINAL_GAMMA[:3], "ip": NOMINAL_GAMMA[:2]}  # eq. (7)
RATIO_COUNT = {"m-ipd": 4, "i-pd": 3, "ip": 2}


def _finish(
    plant: TwoMassPlant,
    gamma: Sequence[float],
    tau: TauChoice,
    gains: MipdGains,
    controller: str,
    free: tuple[str, ...] = (),
) -> TwoMassDesign:
    closed = closed_loop_polynomial(plant.q, gains)
    error = verify_assignment(plant.q, gains, gamma, tau.value)
    return TwoMassDesign(
        plant=plant,
        gamma=tuple(float(g) for g in gamma),
        tau=tau,
        coefficients=tuple(float(c) for c in closed),
        gains=gains,
        physical_gains=physical_gains(gains, plant),
        assignment_error=error,
        controller=controller,
        free=free,
    )


def _forced(tau: float, reason: str) -> TauChoice:
    return TauChoice(tau, tau, float("nan"), float("nan"), "forced", reason)


def design_ip(plant: TwoMassPlant, gamma: Sequence[float]) -> TwoMassDesign:
    """IP: assign gamma_1, gamma_2; tau and gamma_3 follow (module docstring)."""
    g1, g2 = gamma
    require_two_masses(plant)
    if not g1 * g2 > 1.0:
        raise InfeasibleDesign(f"no IP design: gamma_1 gamma_2 = {g1 * g2:.6g} must exceed 1")
    ki = 1.0 / (g1 * g2 - 1.0)
    kp = (1.0 + ki) / math.sqrt(g2)
    gains = MipdGains(Kp=kp, Ki=ki, Kd=0.0, Td=0.0)
    gamma3 = (1.0 + ki) / (g2 * plant.q)
    tau = _forced(kp / ki, f"IP: tau = Kp*/Ki* is forced; gamma_3 = (1 + Ki*)/(gamma_2 q) = {gamma3:.6g} is forced too")
    return _finish(plant, (g1, g2, gamma3), tau, gains, "ip")


def design_ipd(plant: TwoMassPlant, gamma: Sequence[float]) -> TwoMassDesign:
    """I-PD: assign gamma_1..gamma_3; tau = gamma_1 sqrt(gamma_2) is forced (module docstring)."""
    g1, g2, g3 = gamma
    q = require_two_masses(plant)
    denominator = g1 * g2 - 1.0 - g1 / g3
    if not denominator > 0:
        raise InfeasibleDesign(
            f"no I-PD design: gamma_1 gamma_2 - 1 - gamma_1/gamma_3 = {denominator:.6g} must be positive"
        )
    tau = g1 * math.sqrt(g2)
    coefficients = coefficients_from_ratios(gamma, tau, (1.0 - q) / denominator)  # a4 .. a0
    a4, a1, a0 = coefficients[0], coefficients[3], coefficients[4]
    gains = MipdGains(Kp=a1, Ki=a0, Kd=a4 - q, Td=0.0)
    return _finish(plant, gamma, _forced(tau, "I-PD: a3 = a1 forces tau = gamma_1 sqrt(gamma_2)"), gains, "i-pd")


def gamma4_for_tau(q: Elementwise, tau: Elementwise, gamma3: Sequence[float]) -> Elementwise:
    """gamma_4 that (28) requires for tau, elementwise (module docstring)."""
    g1, g2, g3 = gamma3
    return tau**4 / (q * g3**2 * g2**2 * g1**2 * (tau**2 - g2 * g1**2))


def free_tau_interval(gamma3: Sequence[float]) -> tuple[float, float]:
    """The open interval of tau with gamma_4 > 0 and a_0 > 0."""
    g1, g2, g3 = gamma3
    tau_min, tau_max = tau_limits((g1, g2, g3, 1.0))  # (30)-(31) do not involve gamma_4
    low = max(tau_min, g1 * math.sqrt(g2))
    if not low < tau_max:
        raise InfeasibleDesign(
            f"no m-IPD design with gamma_4 free for gamma_1..3 = {list(gamma3)}: tau must exceed both "
            f"gamma_1 sqrt(gamma_2) and tau_min, and stay below tau_max = {tau_max:.6g}"
        )
    return low, tau_max


def design_mipd_free_gamma4(plant: TwoMassPlant, gamma3: Sequence[float], tau: float) -> TwoMassDesign:
    """m-IPD at a chosen tau, with gamma_4 set by (28)."""
    low, high = free_tau_interval(gamma3)
    if not low < tau < high:
        raise InfeasibleDesign(f"tau = {tau:.6g} lies outside ({low:.6g}, {high:.6g}), where gamma_4 > 0 and Ki* > 0")
    g1, g2, g3 = gamma3
    q = require_two_masses(plant)
    gamma = (g1, g2, g3, float(gamma4_for_tau(q, tau, gamma3)))
    gains = gains_from_coefficients(coefficients_from_ratios(gamma, tau, a0_from_tau(q, tau, gamma3)), q)
    choice = TauChoice(tau, tau, low, high, "free", "tau chosen; gamma_4 follows from (28)")
    return _finish(plant, gamma, choice, gains, "m-ipd", ("gamma4",))


def tau_grid(low: float, high: float, points: int) -> np.ndarray:
    """Points strictly inside (low, high), denser near both ends where the design changes fast."""
    u = (np.arange(points) + 0.5) / points
    return low + (high - low) * (0.5 - 0.5 * np.cos(np.pi * u))


def _rise_time(design: TwoMassDesign, output: str) -> float:
    """Rise time of the output in normalized time; NaN for an unstable loop."""
    from ..response import step_metrics
    from .twomass import output_numerators

    closed = closed_loop_polynomial(design.plant.q, design.gains)
    metrics = step_metrics(output_numerators(design.gains)[output], closed)
    return float("nan") if metrics is None else metrics.rise_time_s


@dataclass(frozen=True)
class Reachable:
    """The rise times that tau can give with gamma_4 free: a union of intervals, one per run of
    tau with a stable loop (the rise time is continuous there). Between runs the loop is unstable:
    unstable_tau lists those tau ranges (normalized) and unstable_gamma4 the gamma_4 that (28)
    gives there. Rise times in s, or normalized for the model (13)."""

    intervals: tuple[tuple[float, float], ...]
    unstable_tau: tuple[tuple[float, float], ...]
    unstable_gamma4: tuple[tuple[float, float], ...]

    def contains(self, value: float) -> bool:
        return any(low <= value <= high for low, high in self.intervals)

    def describe(self, unit: str) -> str:
        parts = " or ".join(f"{low:.6g} to {high:.6g} {unit}" for low, high in self.intervals)
        gaps = "; ".join(
            f"tau in ({t0:.6g}, {t1:.6g}) gives an unstable loop (gamma_4 from (28) is {g0:.4g} to {g1:.4g} "
            "there, too small for a Hurwitz P)"
            for (t0, t1), (g0, g1) in zip(self.unstable_tau, self.unstable_gamma4)
        )
        return parts + (f"; between them {gaps}" if gaps else "")


def _stability_edge(stable_at: Callable[[float], bool], inside: float, outside: float) -> float:
    """The stable side of the stability boundary between two tau, by bisection to 1e-9 relative."""
    while abs(outside - inside) > 1e-9 * abs(inside):
        middle = 0.5 * (inside + outside)
        if stable_at(middle):
            inside = middle
        else:
            outside = middle
    return inside


def _rise_time_near_edge(
    plant: TwoMassPlant, gamma3: Sequence[float], edge: float, inside: float, output: str
) -> float:
    """The rise time at the stable side of a stability edge (NaN if none can be had).

    On the edge itself the loop barely decays, so its step response does not settle within
    the response's horizon and has no metrics; the closest tau toward the stable grid point
    whose response does settle stands for it (the rise time is continuous in tau there).
    """
    for fraction in (0.0, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1):
        try:
            return _rise_time(design_mipd_free_gamma4(plant, gamma3, edge + fraction * (inside - edge)), output)
        except InfeasibleDesign:
            continue
    return float("nan")


def reachable_rise_times(
    plant: TwoMassPlant, gamma3: Sequence[float], taus: np.ndarray, rises: np.ndarray, output: str
) -> Reachable:
    """Group the scanned tau into stable runs, refine each run's ends, and take the rise-time range per run."""
    from ..poly.ratios import is_hurwitz

    def stable_at(tau: float) -> bool:
        return is_hurwitz(closed_loop_polynomial(plant.q, design_mipd_free_gamma4(plant, gamma3, tau).gains))

    stable = np.isfinite(rises)
    intervals: list[tuple[float, float]] = []
    gaps: list[tuple[float, float]] = []
    gamma4: list[tuple[float, float]] = []
    edges = np.nonzero(np.diff(stable.astype(int)))[0]
    bounds = np.concatenate(([0], edges + 1, [taus.size]))
    for first, end in zip(bounds[:-1], bounds[1:]):
        if stable[first]:
            run = list(rises[first:end])
            for inside, outside in ((first, first - 1), (end - 1, end)):
                if 0 <= outside < taus.size:  # refine toward the unstable neighbour
                    edge = _stability_edge(stable_at, taus[inside], taus[outside])
                    run.append(_rise_time_near_edge(plant, gamma3, edge, taus[inside], output))
            values = np.array(run)
            values = values[np.isfinite(values)]
            intervals.append((float(values.min()) / plant.omega_a, float(values.max()) / plant.omega_a))
        elif first > 0 and end < taus.size:
            low = _stability_edge(stable_at, taus[first - 1], taus[first])
            high = _stability_edge(stable_at, taus[end], taus[end - 1])
            gaps.append((float(low), float(high)))
            g4 = gamma4_for_tau(plant.q, np.linspace(low, high, 50), gamma3)
            gamma4.append((float(np.min(g4)), float(np.max(g4))))
    return Reachable(tuple(intervals), tuple(gaps), tuple(gamma4))


def design_for_rise_time(
    plant: TwoMassPlant, gamma3: Sequence[float], rise_time_s: float, output: str = "load", points: int = 160
) -> tuple[TwoMassDesign, Reachable]:
    """m-IPD with gamma_4 free whose `output` speed rises in exactly rise_time_s (to 1e-9 relative, never slower).

    The rise time is not monotone in tau and the stable set is not an interval, so tau is
    scanned on a grid, every bracket of the target is refined by bisection, and the root
    with the largest phase margin is kept. Returns the design and the reachable rise times,
    a union of intervals (`Reachable`).
    """
    from ..numerics.margins import loop_margins
    from .twomass import loop_polynomials

    low, high = free_tau_interval(gamma3)
    taus = tau_grid(low, high, points)
    rises = np.array([_rise_time(design_mipd_free_gamma4(plant, gamma3, t), output) for t in taus])
    stable = np.isfinite(rises)
    if not stable.any():
        raise InfeasibleDesign(f"no stable m-IPD design with gamma_4 free for gamma_1..3 = {list(gamma3)}")
    reachable = reachable_rise_times(plant, gamma3, taus, rises, output)
    wanted = rise_time_s * plant.omega_a
    candidates = []
    for k in np.nonzero(stable[:-1] & stable[1:] & ((rises[:-1] - wanted) * (rises[1:] - wanted) <= 0))[0]:
        lo, hi = taus[k], taus[k + 1]
        lo_fast = rises[k] <= wanted  # keep the endpoint whose rise time meets the target
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            r = _rise_time(design_mipd_free_gamma4(plant, gamma3, mid), output)
            before = lo, hi
            if (r <= wanted) == lo_fast:
                lo = mid
            else:
                hi = mid
            if (lo, hi) == before:  # no double left between them: every later step would repeat this one
                break
        design = design_mipd_free_gamma4(plant, gamma3, lo if lo_fast else hi)
        margins = loop_margins(*loop_polynomials(plant.q, design.gains))
        candidates.append((margins.phase_margin_deg if margins.stable else -np.inf, design))
    if not candidates:
        unit = "(normalized time)" if plant.normalized else "s"
        raise InfeasibleDesign(
            f"no m-IPD design with gamma_4 free gives a {output} rise time of {rise_time_s:.6g} {unit}: "
            f"the reachable rise times are {reachable.describe(unit)}"
        )
    return max(candidates, key=lambda c: c[0] if c[0] is not None else -np.inf)[1], reachable


def design_two_mass(
    plant: TwoMassPlant,
    controller: str,
    gamma: Sequence[float],
    free: Sequence[str] = (),
    rise_time_s: float | None = None,
    output: str = "load",
) -> tuple[TwoMassDesign, Reachable | None]:
    """Dispatch on the family; returns (design, Reachable or None). Plants and ratios that leave
    floating point, and designs whose numbers do, are InfeasibleDesign (exit 3)."""
    from .assessment import plant_warnings

    check_numeric_range(plant, gamma)
    try:
        design, reachable = _design_two_mass(plant, controller, gamma, free, rise_time_s, output)
    except (OverflowError, ZeroDivisionError, FloatingPointError) as exc:
        raise InfeasibleDesign(
            f"the design leaves floating point ({exc}) for this plant and gamma = {list(gamma)}"
        ) from None
    except InfeasibleDesign as exc:
        # A unit slip is the likelier cause of an infeasible plant than the design: say so.
        notes = plant_warnings(plant)
        if notes:
            raise InfeasibleDesign(f"{exc}\nnote: " + "\nnote: ".join(notes)) from None
        raise
    return check_design_range(design), reachable


def _design_two_mass(
    plant: TwoMassPlant,
    controller: str,
    gamma: Sequence[float],
    free: Sequence[str],
    rise_time_s: float | None,
    output: str,
) -> tuple[TwoMassDesign, Reachable | None]:
    from .twomass import design_mipd

    if controller == "ip":
        return design_ip(plant, gamma), None
    if controller == "i-pd":
        return design_ipd(plant, gamma), None
    if "gamma3" in free:
        raise InfeasibleDesign(
            "with gamma_3 and gamma_4 free, a rise time leaves one degree of freedom open; "
            "cdm tune searches it for the most robust design"
        )
    if "gamma4" in free:
        if rise_time_s is None:
            raise InfeasibleDesign("with gamma_4 free, tau is chosen from target.rise_time; give one (or use cdm tune)")
        return design_for_rise_time(plant, gamma, rise_time_s, output)
    return design_mipd(plant, gamma), None
