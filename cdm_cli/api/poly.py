"""The polynomial toolkit: `analyze`, `target`, `diagram`, `responses`, `gamma1_search` and
`sensitivity` (``cdm analyze``, ``target``, ``diagram``, ``responses``, ``gamma1-search``,
``sensitivity``) and their reports.

The papers cited as [000]_ and [001]_ are listed in the docstring of `cdm_cli.api`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from numbers import Integral
from typing import TYPE_CHECKING, Any

from ..errors import ArgumentError
from ..numerals import as_float
from ._shared import MAX_ORDER, SpecSource, _design_spec, _json_data, _real, design_of
from ._systems import _tf, _two_mass_systems

if TYPE_CHECKING:  # pragma: no cover - for type checkers only; the imports are heavy
    import numpy as np
    from control import TransferFunction

    from ..core.drive.twomass import TwoMassDesign
    from ..core.poly.analysis import PolynomialAnalysis
    from ..core.poly.search import Gamma1Result
    from ..core.poly.sensitivity import Sensitivities
    from ..core.poly.target import TargetPolynomial


# -- cdm analyze ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class AnalysisReport:
    """Everything CDM says about one characteristic polynomial, as ``cdm analyze`` reports it.

    Attributes
    ----------
    analysis : PolynomialAnalysis
        Ratios, tau, stability limits, Lipatov-Sokolov verdicts, roots, the step
        metrics and magnitude shape of G = a0/P.
    """

    analysis: PolynomialAnalysis

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm analyze -f json``."""
        from ..report.serialize import analysis_to_dict

        return _json_data(analysis_to_dict(self.analysis))

    def to_control(self) -> dict[str, TransferFunction]:
        """``reference``: the all-pole G = a0/P, the reference response of a loop with this
        characteristic polynomial and zero steady-state error."""
        coefficients = self.analysis.coefficients
        return {"reference": _tf([coefficients[-1]], coefficients, "reference")}


def analyze(coefficients: Sequence[float | str]) -> AnalysisReport:
    """Ratios, tau, stability tests and the response of a polynomial (``cdm analyze``).

    Parameters
    ----------
    coefficients : sequence of float or str
        a_n .. a_0, highest power first: degree 2 or more, every one finite and
        non-zero (the ratios divide by each); numbers, or their text as typed on a command line.

    Returns
    -------
    AnalysisReport
        ``to_dict()`` is the JSON of ``cdm analyze``.

    Raises
    ------
    ArgumentError
        Fewer than 3 or more than 31 coefficients, or one that is not a finite non-zero number.

    References
    ----------
    Paper 001 [001]_: the ratios and tau (2)-(5) (paper 000, (4)-(5)), the
    stability limits gamma* and pulsatances beta, the Lipatov-Sokolov Theorems 1-3 and
    8, Theorem 5 and Corollary 6 on the magnitude of G; Paper 000 [000]_, Appendix
    A.

    Examples
    --------
    >>> from cdm_cli import analyze
    >>> data = analyze([0.25, 1, 2, 2, 1, 0.2]).to_dict()
    >>> [round(g, 12) for g in data["gamma"]], round(data["tau"], 12), data["stable"]
    ([2.5, 2.0, 2.0, 2.0], 5.0, True)
    """
    from ..core.poly.analysis import analyze as analyze_polynomial

    return AnalysisReport(analyze_polynomial(_coefficients(coefficients)))


def _coefficients(coefficients: Any) -> list[float]:
    """a_n .. a_0 as floats (numbers, or their text as typed on a command line), checked as every
    command checks a polynomial: 3 to MAX_ORDER + 1 of them, each finite and non-zero."""
    try:
        if isinstance(coefficients, (str, bytes)):
            raise TypeError  # a string is not a list of its characters
        values = list(coefficients)
    except TypeError:
        raise ArgumentError(
            f"{{coefficients}} {coefficients!r}: expected a sequence of numbers, highest power first", "coefficients"
        ) from None
    if len(values) > MAX_ORDER + 1:  # counted before anything else is built
        raise ArgumentError(f"{len(values)} coefficients: at most {MAX_ORDER + 1} (degree {MAX_ORDER})", "coefficients")
    numbers = []
    for value in values:
        try:
            numbers.append(as_float(value))
        except (TypeError, ValueError):
            raise ArgumentError(
                f"{value!r} is not a number: coefficients must be numbers, highest power first", "coefficients"
            ) from None
    if len(numbers) < 3:
        raise ArgumentError("give at least three coefficients (degree 2 or more), highest power first", "coefficients")
    if not all(abs(v) < float("inf") for v in numbers) or any(v == 0 for v in numbers):
        raise ArgumentError("every coefficient must be finite and non-zero (the ratios divide by each)", "coefficients")
    return numbers


# -- the polynomial toolkit: cdm target, diagram, responses, gamma1-search, sensitivity ---------


def _ratio_list(gamma: Any) -> list[float]:
    """gamma_1 .. gamma_{n-1}, each positive and finite; at most MAX_ORDER - 1 of them."""
    try:
        values = [as_float(g) for g in gamma]
    except (TypeError, ValueError):
        raise ArgumentError(
            f"{{gamma}} {gamma!r}: expected numbers such as [2.5, 2, 2, 2], gamma_1 first", "gamma"
        ) from None
    if len(values) > MAX_ORDER - 1:
        raise ArgumentError(f"{{gamma}}: {len(values)} ratios, at most {MAX_ORDER - 1} (order {MAX_ORDER})", "gamma")
    if not values or not all(0.0 < v < float("inf") for v in values):
        raise ArgumentError(f"{{gamma}} {gamma!r}: every ratio must be positive and finite", "gamma")
    return values


def _preset_or_gamma(order: int | None, preset: str | None, gamma1: float | None, gamma: Any) -> list[float]:
    """The ratios of `gamma`, or of a named preset (None: nominal) for `order`: as the commands
    choose them.

    gamma1 belongs to the theorem5 preset, and a preset to an order; with gamma or another preset
    either would be ignored, so it is refused."""
    from ..core.poly.target import preset_ratios

    if order is not None:
        if isinstance(order, bool) or not isinstance(order, Integral) or not 2 <= order <= MAX_ORDER:
            raise ArgumentError(f"{{order}} must be a whole number from 2 to {MAX_ORDER}, got {order!r}", "order")
    if gamma is not None and gamma1 is not None:
        raise ArgumentError("give {gamma} or {gamma1} (with {preset} theorem5), not both", "gamma", "gamma1", "preset")
    if gamma is not None and preset is not None:
        raise ArgumentError(
            "give {gamma} or {preset} (with {order}), not both: the ratios are one or the other",
            "gamma",
            "preset",
            "order",
        )
    preset = "nominal" if preset is None else preset
    if gamma is not None:
        values = _ratio_list(gamma)
        if order is not None and len(values) != order - 1:
            raise ArgumentError(f"{{gamma}} has {len(values)} ratios; order {order} needs {order - 1}", "gamma")
        return values
    if order is None:
        raise ArgumentError("give {order} (with {preset}) or {gamma}", "order", "preset", "gamma")
    if preset not in ("nominal", "kessler", "theorem5"):
        raise ArgumentError(f"{{preset}} {preset!r}: expected 'nominal', 'kessler' or 'theorem5'", "preset")
    if gamma1 is not None and preset != "theorem5":
        raise ArgumentError(
            f"{{gamma1}} is for {{preset}} theorem5; {{preset}} {preset} sets gamma_1 itself", "gamma1", "preset"
        )
    try:
        return preset_ratios(preset, int(order), gamma1)
    except ValueError as exc:  # the theorem5 preset without a gamma1 above 2
        raise ArgumentError(str(exc), "gamma1") from None


def _orders(orders: Any, lowest: int, too_low: str) -> list[int]:
    """Whole numbers from `lowest` to MAX_ORDER; `too_low` says why a lower one is refused."""
    try:
        values = list(orders)
    except TypeError:
        raise ArgumentError(f"{{orders}} {orders!r}: expected whole numbers such as range(4, 11)", "orders") from None
    if not values or not all(isinstance(n, Integral) and not isinstance(n, bool) for n in values):
        raise ArgumentError(f"{{orders}} {orders!r}: expected whole numbers such as range(4, 11)", "orders")
    if min(values) < lowest:
        raise ArgumentError(too_low, "orders")
    if max(values) > MAX_ORDER:
        raise ArgumentError(
            f"{{orders}} must lie between {lowest} and {MAX_ORDER}, got {min(values)} to {max(values)}", "orders"
        )
    return [int(n) for n in values]


def _finite_positive(*named: tuple[str, Any]) -> bool:
    """Whether every value is a number above 0 and finite (bool is not a number here)."""
    return all((number := _real(v)) is not None and 0 < number < math.inf for _, v in named)


def _all_pole(coefficients: Sequence[float] | np.ndarray) -> dict[str, TransferFunction]:
    return {"reference": _tf([coefficients[-1]], coefficients, "reference")}


def _unit_steps(
    denominators: Sequence[Sequence[float]], end: float | None = None
) -> list[tuple[np.ndarray, np.ndarray]]:
    """(t, y) of the step response of the all-pole a0/P for each P, for pictures."""
    from ..core.response import step_samples

    return [step_samples([den[-1]], den, end=end) for den in denominators]


@dataclass(frozen=True)
class TargetReport:
    """A target polynomial composed from a time spec, as ``cdm target`` reports it.

    Attributes
    ----------
    target : TargetPolynomial
        Ratios, tau, coefficients (highest power first) and the step metrics of a0/P.
    """

    target: TargetPolynomial

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm target -f json``."""
        from ..report.serialize import target_to_dict

        return _json_data(target_to_dict(self.target))

    def to_control(self) -> dict[str, TransferFunction]:
        """``reference``: the all-pole G = a0/P whose step metrics are reported."""
        return _all_pole(self.target.coefficients)

    def step(self) -> tuple[Any, Any]:
        """(t, y): the step response of a0/P on a grid to past its settling, for pictures."""
        return _unit_steps([self.target.coefficients])[0]


def target(
    *,
    order: int | None = None,
    preset: str | None = None,
    gamma1: float | None = None,
    gamma: Sequence[float] | None = None,
    tau: float | None = None,
    rise_time_s: float | None = None,
    settling_time_s: float | None = None,
    a0: float = 1.0,
) -> TargetReport:
    """Compose a target polynomial from a time spec (``cdm target``).

    Parameters
    ----------
    order : int, optional
        Degree n of the polynomial, 2 to 30, for a preset.
    preset : {'nominal', 'kessler', 'theorem5'}, optional
        nominal [2.5, 2, 2, ...] (paper 000, eq. 7; the default); kessler: all 2;
        theorem5: Theorem 5 (ii) with `gamma1`.
    gamma1 : float, optional
        gamma_1 (> 2) for the theorem5 preset; refused with another preset.
    gamma : sequence of float, optional
        The ratios gamma_1..gamma_{n-1} (at most 29) instead of a preset; refused with one.
    tau, rise_time_s, settling_time_s : float
        Exactly one: the time constant tau = a1/a0, or the wanted 10-90 % rise
        time or 2 % settling time, in s.
    a0 : float
        The constant coefficient, > 0.

    Returns
    -------
    TargetReport
        ``to_dict()`` is the JSON of ``cdm target``; ``step()`` its step response.

    Raises
    ------
    ArgumentError
        Ratios and times missing, contradictory or not positive and finite.
    InfeasibleDesign
        The ratios give an unstable polynomial, or coefficients beyond double precision.

    References
    ----------
    Paper 001 [001]_, section 3.2, Steps 1-4: the ratios, then tau by the time
    scaling of Theorem 4, with the tau = 1 response simulated for the actual order.

    Examples
    --------
    The 8th-order example of paper 001 (Theorem 5 (ii), gamma_1 = 2.2, tau = 2.83):

    >>> from cdm_cli import target
    >>> data = target(order=8, preset="theorem5", gamma1=2.2, tau=2.83).to_dict()
    >>> round(data["coefficients"][0], 7), round(data["response"]["overshoot_pct"], 2)
    (0.0005987, 0.24)
    >>> target(order=8, tau=-1.0)
    Traceback (most recent call last):
        ...
    cdm_cli.errors.ArgumentError: the time and a0 must be positive and finite
    """
    from ..core.poly.target import compose_target

    # The checks run in the command's order, so that both say the same about the same request.
    times = {"tau": tau, "rise_time_s": rise_time_s, "settling_time_s": settling_time_s}
    given = {k: v for k, v in times.items() if v is not None}
    if len(given) != 1:
        raise ArgumentError("give exactly one of {tau}, {rise_time_s} and {settling_time_s}", *times)
    if not _finite_positive(*given.items(), ("a0", a0)):
        raise ArgumentError("the time and {a0} must be positive and finite", "a0", *given)
    ratios = _preset_or_gamma(order, preset, gamma1, gamma)
    return TargetReport(
        compose_target(ratios, tau=tau, rise_time=rise_time_s, settling_time=settling_time_s, a0=float(a0))
    )


# -- cdm diagram ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class DiagramReport:
    """What the coefficient diagram shows, as ``cdm diagram`` reports it (Fig. 2 of paper 001).

    Attributes
    ----------
    coefficients : tuple of float
        a_n .. a_0, highest power first: the polynomial given, or the closed loop of a design.
    gamma, gamma_star : tuple of float
        The ratios gamma_1..gamma_{n-1} and their stability limits gamma_i*.
    tau : float
        a_1 / a_0.
    design : TwoMassDesign or None
        The design of a spec, whose loop the diagram draws; None for a bare polynomial.
    ac_ap, bc_bp : tuple of float or None
        The design's two parts of the characteristic polynomial, Ac Ap and Bc Bp.
    """

    coefficients: tuple[float, ...]
    gamma: tuple[float, ...]
    gamma_star: tuple[float, ...]
    tau: float
    design: TwoMassDesign | None = None
    ac_ap: tuple[float, ...] | None = None
    bc_bp: tuple[float, ...] | None = None
    assessment: Any = None  # core.drive.assessment.Assessment: the spec's target and requirements on the design

    @property
    def all_met(self) -> bool:
        """For a spec: its design stable, not degenerate, its target and requirements met; True for a polynomial."""
        return self.assessment is None or self.assessment.all_met

    @property
    def title(self) -> str:
        """What the diagram is of, for pictures."""
        if self.design is None:
            return "coefficient diagram"
        return f"coefficient diagram of the {self.design.controller} loop, q = {self.design.plant.q:.4g}"

    def parts(self) -> list[tuple[str, tuple[float, ...]]]:
        """The loop's parts by name, ``Ac Ap`` and ``Bc Bp``; none for a bare polynomial."""
        if self.ac_ap is None or self.bc_bp is None:  # both given, or neither
            return []
        return [("Ac Ap", self.ac_ap), ("Bc Bp", self.bc_bp)]

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm diagram -f json``."""
        from ..report.serialize import diagram_to_dict

        parts = [(name, values, None) for name, values in self.parts()]
        data = diagram_to_dict(self.coefficients, self.gamma, self.gamma_star, self.tau, parts)
        if self.assessment is not None:
            target = self.assessment.target
            data["target"] = (
                None
                if target is None
                else {
                    "output": target.output,
                    "rise_time_s": target.rise_time_s,
                    "achieved_rise_time_s": target.achieved_rise_time_s,
                    "met": target.met,
                }
            )
            data["requirements"] = [
                {"name": c.name, "limit": c.limit, "value": c.value, "met": c.met} for c in self.assessment.checks
            ]
            data["all_met"] = self.all_met
        return _json_data(data)

    def to_control(self) -> dict[str, TransferFunction]:
        """For a design, the keys of `DesignReport.to_control` (the loop in the plant's units); for a
        polynomial, ``reference``: the all-pole G = a0/P."""
        if self.design is not None:
            return _two_mass_systems(self.design.plant, self.design.physical_gains)
        return _all_pole(self.coefficients)


def diagram(coefficients: Sequence[float | str] | None = None, *, spec: SpecSource | None = None) -> DiagramReport:
    """The coefficient diagram of a polynomial, or of a design's loop (``cdm diagram``).

    Parameters
    ----------
    coefficients : sequence of float or str, optional
        a_n .. a_0, highest power first: 3 to 31 of them, each finite and non-zero; numbers, or
        their text as typed on a command line.
    spec : str, os.PathLike, Mapping or DesignSpec, optional
        Instead, a design spec: the diagram of its closed loop (normalized, as (19)-(25)), with
        the parts Ac Ap and Bc Bp, and its target and requirements checked on the design. A
        diagram of the ideal loop's polynomial cannot show the drive as built: a spec with cs,
        bl, a torque lag, a delay, a torque limit or a load torque is refused (SpecError).

    Returns
    -------
    DiagramReport
        ``to_dict()`` is the JSON of ``cdm diagram``.

    Raises
    ------
    ArgumentError
        Both or neither of `coefficients` and `spec`, or bad coefficients.
    SpecError
        A bad spec.
    InfeasibleDesign
        The spec has no design.

    References
    ----------
    Paper 001 [001]_, Fig. 2: a_i on a log scale against i, with gamma_i (2), gamma_i* (4) and
    tau (3); Paper 000 [000]_, (19)-(25) for the m-IPD loop's polynomial.

    Examples
    --------
    >>> from cdm_cli import diagram
    >>> data = diagram([0.25, 1, 2, 2, 1, 0.2]).to_dict()
    >>> [round(g, 12) for g in data["gamma"]], [round(g, 12) for g in data["gamma_star"]], round(data["tau"], 12)
    ([2.5, 2.0, 2.0, 2.0], [0.5, 0.9, 1.0, 0.5], 5.0)
    >>> diagram([1, 2, 3], spec={"plant": {"q": 0.5}})
    Traceback (most recent call last):
        ...
    cdm_cli.errors.ArgumentError: give either coefficients or spec
    """
    from ..core.poly.ratios import characteristic_ratios, stability_limits, time_constant

    if coefficients is not None and not isinstance(coefficients, (str, bytes)):
        try:
            coefficients = list(coefficients)
        except TypeError:
            pass  # not a sequence: _coefficients says so
    if (spec is None) == (coefficients is None or coefficients == []):
        raise ArgumentError("give either {coefficients} or {spec}", "coefficients", "spec")
    design = ac_ap = bc_bp = assessment = None
    values: Sequence[float] | np.ndarray
    if spec is not None:
        from ..core.drive.assessment import assess_design
        from ..core.drive.twomass import closed_loop_polynomial, loop_polynomials
        from ..spec.design import AS_BUILT_FIELDS

        loaded = _design_spec(spec)[0]
        loaded.refuse(
            AS_BUILT_FIELDS + ("actuator.torque_max", "disturbance.load_torque"),
            "cdm diagram",
            "a coefficient diagram draws the ideal loop's polynomial (19), which has no damping, "
            "lag, delay, torque limit or load",
        )
        design, reachable = design_of(loaded)
        assessment = assess_design(design, loaded.to_target(), loaded.to_requirements(), reachable)
        numerator, denominator = loop_polynomials(design.plant.q, design.gains)
        values = closed_loop_polynomial(design.plant.q, design.gains)
        ac_ap, bc_bp = (tuple(map(float, part)) for part in (denominator, numerator))
    else:
        values = _coefficients(coefficients)
    gammas = characteristic_ratios(values)
    return DiagramReport(
        tuple(map(float, values)),
        tuple(map(float, gammas)),
        tuple(map(float, stability_limits(gammas))),
        float(time_constant(values)),
        design,
        ac_ap,
        bc_bp,
        assessment,
    )


# -- cdm responses, gamma1-search, sensitivity -----------------------------------------------------
@dataclass(frozen=True)
class ResponsesReport:
    """Step metrics of several orders under one assignment, as ``cdm responses`` reports them (Fig. 3).

    Attributes
    ----------
    targets : tuple of TargetPolynomial
        One per order, at tau = 1.
    """

    targets: tuple[TargetPolynomial, ...]

    def to_dict(self) -> list[dict[str, Any]]:
        """The JSON of ``cdm responses -f json``: a list with one row per order."""
        from ..report.serialize import step_summary

        return _json_data(
            [
                {"order": len(t.coefficients) - 1, "gamma": list(t.gamma), **step_summary(t.response)}
                for t in self.targets
            ]
        )

    def to_control(self) -> list[dict[str, TransferFunction]]:
        """One mapping per order: ``reference``, the all-pole G = a0/P."""
        return [_all_pole(t.coefficients) for t in self.targets]

    def steps(self, end: float = 4.0) -> list[tuple[int, Any, Any]]:
        """(order, t, y) of each order's step response up to `end` (tau = 1), for pictures."""
        return [
            (len(t.coefficients) - 1, *ty)
            for t, ty in zip(self.targets, _unit_steps([t.coefficients for t in self.targets], end))
        ]


def responses(
    orders: Sequence[int] = range(2, 11), *, preset: str = "nominal", gamma1: float | None = None
) -> ResponsesReport:
    """Step metrics of the all-pole G = a0/P for several orders, tau = 1 (``cdm responses``).

    Parameters
    ----------
    orders : sequence of int
        The degrees, 2 to 30.
    preset : {'nominal', 'kessler', 'theorem5'}
        The assignment, as in `target`.
    gamma1 : float, optional
        gamma_1 (> 2) for the theorem5 preset; refused with another preset.

    Returns
    -------
    ResponsesReport
        ``to_dict()`` is the JSON of ``cdm responses``: a list of rows.

    Raises
    ------
    ArgumentError
        An order outside 2..30, a bad preset, or gamma1 with a preset other than theorem5.

    References
    ----------
    Paper 000 [000]_, Fig. 3 and eq. (7): the nominal assignment responds with
    (nearly) no overshoot at every order.

    Examples
    --------
    >>> from cdm_cli import responses
    >>> [(r["order"], round(r["overshoot_pct"], 3)) for r in responses([2, 3, 5]).to_dict()]
    [(2, 1.732), (3, 0.964), (5, 0.0)]
    """
    from ..core.poly.target import compose_target

    chosen = _orders(orders, 2, f"{{orders}} must lie between 2 and {MAX_ORDER}")
    return ResponsesReport(tuple(compose_target(_preset_or_gamma(n, preset, gamma1, None), tau=1.0) for n in chosen))


@dataclass(frozen=True)
class Gamma1Report:
    """The smallest non-overshooting gamma_1 per order, as ``cdm gamma1-search`` reports it (Fig. 2).

    Attributes
    ----------
    results : tuple of Gamma1Result
        One per order: gamma_1 and the step metrics at it (tau = 1).
    """

    results: tuple[Gamma1Result, ...]

    def to_dict(self) -> list[dict[str, Any]]:
        """The JSON of ``cdm gamma1-search -f json``: a list with one row per order."""
        from ..report.serialize import step_summary

        return _json_data([{"order": r.order, "gamma1": r.gamma1, **step_summary(r.response)} for r in self.results])

    def _polynomials(self) -> list[Any]:
        from ..core.poly.ratios import coefficients_from_ratios

        return [coefficients_from_ratios([r.gamma1] + [r.others] * (r.order - 2), 1.0) for r in self.results]

    def to_control(self) -> list[dict[str, TransferFunction]]:
        """One mapping per order: ``reference``, the all-pole G = a0/P at the gamma_1 found, tau = 1."""
        return [_all_pole(den) for den in self._polynomials()]

    def steps(self, end: float = 4.0) -> list[tuple[Gamma1Result, Any, Any]]:
        """(result, t, y) of each order's step response at the gamma_1 found, up to `end`, for pictures."""
        return [(r, *ty) for r, ty in zip(self.results, _unit_steps(self._polynomials(), end))]


def gamma1_search(orders: Sequence[int] = range(4, 11), *, others: float = 2.0) -> Gamma1Report:
    """For each order, the smallest gamma_1 whose step response does not overshoot (``cdm gamma1-search``).

    Parameters
    ----------
    orders : sequence of int
        The degrees, 3 to 30.
    others : float
        The value of gamma_2..gamma_{n-1}.

    Returns
    -------
    Gamma1Report
        ``to_dict()`` is the JSON of ``cdm gamma1-search``: a list of rows.

    Raises
    ------
    ArgumentError
        An order outside 3..30, or `others` not positive and finite.
    InfeasibleDesign
        No gamma_1 up to 6 removes the overshoot.

    References
    ----------
    Paper 000 [000]_, Fig. 2: the exact step response of G = a0/P exceeds its final
    value by at most 1e-6 (relative); gamma_1 bisected to 1e-6.

    Examples
    --------
    >>> from cdm_cli import gamma1_search
    >>> [(r["order"], round(r["gamma1"], 4)) for r in gamma1_search([4, 5]).to_dict()]
    [(4, 2.5892), (5, 2.4799)]
    >>> gamma1_search([2, 3])
    Traceback (most recent call last):
        ...
    cdm_cli.errors.ArgumentError: gamma_1 search needs orders of 3 or more
    """
    from ..core.poly.search import smallest_nonovershooting_gamma1

    chosen = _orders(orders, 3, "gamma_1 search needs orders of 3 or more")
    if not _finite_positive(("others", others)):
        raise ArgumentError("{others} must be positive and finite", "others")
    return Gamma1Report(tuple(smallest_nonovershooting_gamma1(n, float(others)) for n in chosen))


@dataclass(frozen=True)
class SensitivityReport:
    """The sensitivity of G = a0/P to each ratio, as ``cdm sensitivity`` reports it (Fig. 1).

    Attributes
    ----------
    result : Sensitivities
        The numerators of S_gamma_i over P, their peaks and where they occur.
    omega : tuple of float
        The frequencies of the table, rad/s.
    """

    result: Sensitivities
    omega: tuple[float, ...]

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm sensitivity -f json``: the peaks and the frequency table."""
        import numpy as np

        from ..report.serialize import sensitivity_to_dict

        omega = np.array(self.omega)
        return _json_data(sensitivity_to_dict(self.result, omega, self.result.magnitude(omega)))

    def magnitudes(self, points: int = 800) -> tuple[Any, Any]:
        """(omega, |S_gamma_i(j omega)| per i) on `points` frequencies across the table's range, for pictures."""
        import numpy as np

        dense = np.geomspace(self.omega[0], self.omega[-1], points)
        return dense, self.result.magnitude(dense)

    def to_control(self) -> dict[str, TransferFunction]:
        """``S_gamma1`` .. ``S_gamma{n-1}`` of eq. (6), and ``reference``, G = a0/P itself.

        The core keeps them at tau = 1; Theorem 4 gives S(s; tau) = S(tau s; 1), so each
        coefficient of s^k is scaled by tau^k here."""
        import numpy as np

        def at_tau(c: Sequence[float] | np.ndarray) -> np.ndarray:
            scaled: np.ndarray = np.asarray(c, float) * self.result.tau ** np.arange(len(c) - 1, -1, -1)
            return scaled

        den = at_tau(self.result.denominator)
        systems = {
            f"S_gamma{i + 1}": _tf(at_tau(num), den, f"S_gamma{i + 1}") for i, num in enumerate(self.result.numerators)
        }
        return {**systems, **_all_pole(den)}


def sensitivity(
    gamma: Sequence[float] = (2.0, 2.0, 2.0, 2.0),
    *,
    tau: float = 1.0,
    points: int = 61,
    omega_min: float = 0.01,
    omega_max: float = 100.0,
) -> SensitivityReport:
    """The sensitivity of G = a0/P to each characteristic ratio, eq. (6) (``cdm sensitivity``).

    Parameters
    ----------
    gamma : sequence of float
        The ratios gamma_1..gamma_{n-1} (at most 29); default Fig. 1 (5th order, all 2).
    tau : float
        The time constant; frequencies scale as 1/tau.
    points : int
        Frequencies in the table, 2 to 100,000, spaced geometrically.
    omega_min, omega_max : float
        The lowest and highest frequency of the table, rad/s.

    Returns
    -------
    SensitivityReport
        ``to_dict()`` is the JSON of ``cdm sensitivity``.

    Raises
    ------
    ArgumentError
        Ratios, tau, points or frequencies out of range.

    References
    ----------
    Paper 000 [000]_, eq. (6) and Fig. 1: S_gamma_i = (dG/G)/(dgamma_i/gamma_i) =
    sum_(k>i) (k-i) a_k s^k / P(s), from (A.8); |S_gamma_i| tends to n - i.

    Examples
    --------
    >>> from cdm_cli import sensitivity
    >>> [(p["index"], round(p["peak"], 3), p["limit_at_infinity"]) for p in sensitivity().to_dict()["peaks"]]
    [(1, 4.102, 4), (2, 3.269, 3), (3, 2.303, 2), (4, 1.0, 1)]
    >>> sensitivity(omega_min=10, omega_max=1)
    Traceback (most recent call last):
        ...
    cdm_cli.errors.ArgumentError: need 0 < omega_min < omega_max (rad/s) and a positive tau
    """
    import numpy as np

    from ..core.poly.sensitivity import ratio_sensitivities

    ratios = _ratio_list(gamma)
    if not (
        _finite_positive(("omega_min", omega_min), ("omega_max", omega_max), ("tau", tau)) and omega_min < omega_max
    ):
        raise ArgumentError(
            "need 0 < {omega_min} < {omega_max} (rad/s) and a positive {tau}", "omega_min", "omega_max", "tau"
        )
    if isinstance(points, bool) or not isinstance(points, Integral) or not 2 <= points <= 100_000:
        raise ArgumentError(f"{{points}} must be a whole number from 2 to 100000, got {points!r}", "points")
    grid = np.geomspace(float(omega_min), float(omega_max), int(points))
    return SensitivityReport(ratio_sensitivities(ratios, float(tau)), tuple(float(w) for w in grid))
