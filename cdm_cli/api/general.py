"""Any SISO plant: `solve`, `loop` and `vary_loop` (``cdm solve``, ``loop``, and ``vary`` on a
loop spec) and their reports.

The papers cited as [000]_ and [001]_ are listed in the docstring of `cdm_cli.api`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..errors import ArgumentError, SpecError
from ..limits import MAX_VARY_WORK, SECONDS_PER_WORK
from ._shared import MAX_VARY_POINTS, SpecSource, _count, _json_data, _loop_spec, _pair
from ._systems import _loop_systems

if TYPE_CHECKING:  # pragma: no cover - for type checkers only; the imports are heavy
    from control import TransferFunction

    from ..core.general.diophantine import SolveResult
    from ..core.general.loop import MarginsOnlyLoop
    from ..core.general.parametric import LoopVariation, ParameterRange
    from ..spec import LoopSpec

OneOutput = tuple[list[float], list[float], list[float], list[float]]  # (Ap, Bp, Ac, Bc) of a one-output loop


# -- cdm vary on a loop spec ----------------------------------------------------------------
def _fixed_controller(loaded: LoopSpec, label: str) -> tuple[list[float], list[list[float]]]:
    """(Ac, [Bck]) as numbers: the spec's, or the one solution of its gamma/tau or target at the
    nominal parameters when the coefficients are names."""
    ac, feedback = list(loaded.controller.Ac), loaded.feedback()
    names = loaded.unknowns()
    if not names:
        return ac, feedback
    if loaded.gamma is None and loaded.target_polynomial is None:
        raise SpecError(
            f"{label}: controller: {', '.join(names)} are unknowns and the spec gives neither gamma nor "
            "target_polynomial to solve for them; give numbers or the ratios"
        )
    result = solve(loaded).result
    if len(result.solutions) != 1:
        taus = ", ".join(f"{s.tau:.6g}" for s in result.solutions)
        raise SpecError(
            f"{label}: the design has {len(result.solutions)} solutions (tau = {taus}); give tau, or "
            "the controller as numbers, to say which one is held"
        )
    values = result.solutions[0].controller

    def fill(p: list[Any]) -> list[float]:
        return [values[c] if isinstance(c, str) else c for c in p]

    return fill(ac), [fill(b) for b in feedback]


@dataclass(frozen=True)
class LoopVaryReport:
    """A loop spec's controller held while one of its parameters varies, as ``cdm vary`` reports it
    for a loop spec (cdmtb's robustness study of the ACC benchmark).

    Attributes
    ----------
    spec : LoopSpec
        The validated loop spec.
    parameter : str
        The varied name of the spec's ``parameters``.
    nominal : float
        Its nominal value.
    controller : (list of float, list of list of float)
        The held Ac and the feedback numerators Bc (one per output): the spec's numbers, or its
        solution at the nominal parameters.
    rows : tuple of LoopVariation
        One per value: stability, margins, every output's step metrics and the control effort.
    stability_range : ParameterRange or None
        The exact intervals of the parameter with a stable loop, when asked for.
    """

    spec: LoopSpec
    parameter: str
    nominal: float
    controller: tuple[list[float], list[list[float]]]
    rows: tuple[LoopVariation, ...]
    stability_range: ParameterRange | None = None

    def problem_at(self, value: float) -> tuple[Any, list[Any], list[float], list[list[float]]]:
        """(Ap, [Bpk], Ac, [Bck]) of the loop with the parameter at `value`, the controller held."""
        den, nums, _, _ = self.spec.problem({self.parameter: value})
        return den, (nums if self.spec.plant.outputs is not None else [nums]), *self.controller

    @property
    def margins_only(self) -> bool:
        """The spec has delay_s > 0 or sample_time_s: rows with margins only, no step responses to draw."""
        return bool(self.spec.delay_s) or self.spec.sample_time_s is not None

    @property
    def problems(self) -> tuple[str, ...]:
        """One line per value whose loop is unstable or degenerate."""
        from ..core.general.multi_output import verdict

        found = ((r, verdict(r.stable, r.margins)) for r in self.rows)
        return tuple(f"{self.parameter} = {r.value:.6g}: the loop is {problem}" for r, problem in found if problem)

    @property
    def all_met(self) -> bool:
        """Every loop stable and not degenerate, and, with a stability range, the nominal value inside one."""
        return not self.problems and (self.stability_range is None or self.stability_range.nominal_interval is not None)

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm vary -f json`` for a loop spec."""
        from ..report.general import loop_variation_rows, parameter_range_to_dict

        ac, feedback = self.controller
        r = self.stability_range
        return _json_data(
            {
                "name": self.spec.name,
                "parameter": self.parameter,
                "nominal": self.nominal,
                "outputs": self.spec.plant.output_names(),
                "controller": {"Ac": ac, "Bc": feedback},
                "rows": loop_variation_rows(self.rows),
                "stability_range": None if r is None else parameter_range_to_dict(r),
            }
        )

    def to_control(self) -> list[dict[str, TransferFunction]]:
        """One mapping per value, keyed as `LoopReport.to_control`: the varied plant, the held controller.
        One output only."""
        if self.spec.plant.outputs is not None:
            raise SpecError("to_control: a plant with several outputs has no single transfer function per key")
        systems = []
        for row in self.rows:
            den, nums, ac, feedback = self.problem_at(row.value)
            systems.append(_loop_systems(nums[0], den, feedback[0], ac))
        return systems

    def steps(self) -> tuple[list[tuple[str, Any, dict[str, Any], Any]], list[str]]:
        """For pictures: (label, t, {output: y}, u) of each stable loop's reference step, over 1.5 times
        the longest settling time; and the labels of the unstable loops."""
        from ..core.general.parametric import variation_curves

        settled = [e.settling_time for r in self.rows if r.reference for e in r.reference.values()]
        end = 1.5 * max(settled) if settled and max(settled) > 0 else None

        def label(r: LoopVariation) -> str:
            return f"{self.parameter} = {r.value:.4g}"

        curves = [(label(r), *variation_curves(self.problem_at, r, end)) for r in self.rows if r.stable and end]
        return curves, [label(r) for r in self.rows if not r.stable]


def _check_vary_work(points: int, order: int) -> None:
    """ArgumentError before any computing when points x order passes MAX_VARY_WORK, with an estimate
    of the time it would take and the most points allowed at this order."""
    work = points * max(order, 1)
    if work > MAX_VARY_WORK:
        minutes = work * SECONDS_PER_WORK / 60
        raise ArgumentError(
            f"{{points}} {points} on a loop of order {order}: {points} x {order} = {work:,} is above the bound of "
            f"{MAX_VARY_WORK:,} (points x order), an estimated {minutes:.0f} min or more of computing; use at most "
            f"{MAX_VARY_WORK // max(order, 1):,} points at this order",
            "points",
        )


def _changes(change: Any) -> tuple[float, float]:
    """The smallest and largest relative change, -1 < low <= high."""
    low, high = _pair(change, "change")
    if not (-1.0 < low <= high < float("inf")):
        raise ArgumentError(f"{{change}} ({low}, {high}): the changes must satisfy -1 < low <= high", "change")
    return low, high


def _nominal_value(loaded: LoopSpec, label: str, param: str) -> float:
    """The nominal value of one of the spec's parameters; refused when the spec has no such
    parameter, or when it is 0, which no relative change moves."""
    parameters = dict(loaded.parameters or {})
    if param not in parameters:
        known = ", ".join(parameters) or "none (add a parameters: mapping and use its names in the plant)"
        raise ArgumentError(f"{{param}} {param}: not a parameter of {label} (parameters: {known})", "param")
    if parameters[param] == 0:
        raise ArgumentError(
            f"{{param}} {param}: its nominal value is 0, so relative changes ({{change}}) cannot "
            "move it; give it a non-zero nominal value",
            "param",
            "change",
        )
    return parameters[param]


def vary_loop(
    spec: SpecSource,
    param: str,
    *,
    change: Sequence[float] = (-0.2, 0.2),
    points: int = 5,
    stability_range: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> LoopVaryReport:
    """Hold a loop spec's controller and vary one of its parameters (``cdm vary`` on a loop spec).

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or LoopSpec
        A loop spec with ``parameters``, used by name in its plant. The controller is held: its
        numbers, or, when its coefficients are names, the one solution of its gamma (and tau) or
        target polynomial at the nominal parameters.
    param : str; change : (float, float)
        The parameter to vary, and its smallest and largest relative change, -1 < low <= high.
    points : int
        Values, evenly spaced, 1 to 10,000; points x (order of P) at most MAX_VARY_WORK (100,000).
    stability_range : bool
        Also the exact intervals of the parameter with a stable loop; the parameter must enter
        the closed-loop polynomial affinely.
    progress : callable, optional
        Called as ``progress(done, total)`` as the values are checked.

    Returns
    -------
    LoopVaryReport
        ``to_dict()`` is the JSON of ``cdm vary``; ``problems`` and ``all_met`` say why the command
        exits 1.

    Raises
    ------
    ArgumentError
        A bad change or count, a name that is not a parameter of the spec, or a parameter whose
        nominal value is 0 (relative changes cannot move it).
    SpecError
        A bad spec, or a controller that cannot be held: unknowns without ratios, or several solutions.
    InfeasibleDesign
        The controller's design has no solution, or the stability range is asked of a parameter
        that does not enter the polynomial affinely.

    References
    ----------
    Paper 001 [001]_: the characteristic polynomial P = Ac Ap + Bc Bp (1), solved for the nominal
    plant by (9); the stability range from P(k) = P0 + k P1 on the jw axis, with Routh's test.

    Examples
    --------
    The ACC benchmark of specs/acc-benchmark.yaml, its controller solved at k = 1 and held:
    stable for 0.4711 < k < 2.680.

    >>> from cdm_cli import vary_loop
    >>> acc = {"parameters": {"m1": 1, "m2": 1, "k": 1},
    ...        "plant": {"num": ["k"], "den": ["m1*m2", 0, "k*(m1 + m2)", 0, 0]},
    ...        "controller": {"Ac": ["l3", "l2", "l1", "l0"], "Bc": ["k3", "k2", "k1", "k0"]},
    ...        "gamma": [2.0, 2.5, 1.5, 1.5, 1.5, 6], "tau": 6.05}
    >>> data = vary_loop(acc, "k", change=(-0.5, 1.0), points=3, stability_range=True).to_dict()
    >>> [(r["k"], r["stable"]) for r in data["rows"]], [round(x, 4) for x in data["stability_range"]["nominal_interval"]]
    ([(0.5, True), (1.25, True), (2.0, True)], [0.4711, 2.68])
    """
    import numpy as np

    from ..core.general.parametric import closed_loop, parameter_range
    from ..core.general.parametric import vary_loop as vary_parameter

    low, high = _changes(change)
    points = _count(points, "points", MAX_VARY_POINTS)
    loaded, label = _loop_spec(spec)
    nominal = _nominal_value(loaded, label, param)
    controller = _fixed_controller(loaded, label)
    held = LoopVaryReport(loaded, param, nominal, controller, ())
    _check_vary_work(points, len(closed_loop(held.problem_at(nominal))) - 1)
    values, outputs = np.linspace(low, high, points), loaded.plant.output_names()
    if loaded.delay_s or loaded.sample_time_s is not None:
        return _vary_margins_only(held, label, values, stability_range, progress)
    rows = tuple(vary_parameter(held.problem_at, param, nominal, values, outputs, progress))
    found = parameter_range(held.problem_at, param, nominal) if stability_range else None
    return LoopVaryReport(loaded, param, nominal, controller, rows, found)


def _vary_margins_only(
    held: LoopVaryReport, label: str, values: Any, stability_range: bool, progress: Callable[[int, int], None] | None
) -> LoopVaryReport:
    """vary_loop on a loop spec with delay_s or sample_time_s: margins per value, no step responses."""
    from ..core.general.parametric import vary_margins_only

    field = "delay_s" if held.spec.delay_s else "sample_time_s"
    if stability_range:
        raise ArgumentError(
            f"{{stability_range}}: the exact stability range is that of the polynomial P, which a loop with "
            f"{field} does not have",
            "stability_range",
        )
    analyze = _margins_only_analysis(held.spec, label)
    outputs = held.spec.plant.output_names()

    def one_output(value: float) -> OneOutput:  # several outputs are refused with delay_s or sample_time_s
        den, nums, ac, feedback = held.problem_at(value)
        return den, nums[0], ac, feedback[0]

    rows = vary_margins_only(one_output, held.parameter, held.nominal, values, outputs, analyze, progress)
    return LoopVaryReport(held.spec, held.parameter, held.nominal, held.controller, tuple(rows))


# -- cdm solve -----------------------------------------------------------------------------
@dataclass(frozen=True)
class SolveReport:
    """Every exact CDM solution for a SISO plant, as ``cdm solve`` reports it.

    Attributes
    ----------
    spec : LoopSpec
        The validated loop spec; its controller coefficients that are names are the unknowns.
    result : SolveResult
        The structure of the equations, the solutions and the rejected candidates.
    """

    spec: LoopSpec
    result: SolveResult

    @property
    def all_unstable(self) -> bool:
        """Solutions were found and every one is unstable: none is a usable loop (``cdm solve`` exits 1)."""
        return bool(self.result.solutions) and not any(x.stable for x in self.result.solutions)

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm solve -f json``."""
        from ..report.serialize import solve_to_dict

        return _json_data(solve_to_dict(self.spec.name, self.result))

    def to_control(self) -> list[dict[str, TransferFunction]]:
        """One mapping per solution (in the order of ``solutions``), with the keys of
        `LoopReport.to_control`: the controller's names replaced by the solved values."""
        num, den = self.spec.plant.polynomials()
        ac, bc = self.spec.controller.Ac, self.spec.controller.Bc
        systems = []
        for solution in self.result.solutions:
            value = solution.controller
            filled_ac = [value[c] if isinstance(c, str) else c for c in ac]
            filled_bc = [value[c] if isinstance(c, str) else c for c in bc]
            systems.append(_loop_systems(num, den, filled_bc, filled_ac))
        return systems


def solve(spec: SpecSource) -> SolveReport:
    """Solve the CDM design of a SISO plant exactly (``cdm solve``).

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or LoopSpec
        A loop spec with the plant, the controller polynomials Ac and Bc (a
        name is an unknown, a number is fixed), the ratios ``gamma`` (entries may
        be ``free``) and optionally ``tau``.

    Returns
    -------
    SolveReport
        ``to_dict()`` is the JSON of ``cdm solve``.

    Raises
    ------
    SpecError
        A bad spec, one without gamma, or one without unknowns.
    InfeasibleDesign
        No exact solution, or an under-determined request; the message says why.

    References
    ----------
    Paper 001 [001]_: Ac Ap + Bc Bp = P (1), (9), with P written by its ratios
    and tau (2)-(5); the prefilter Ba = P(0)/Bp(0) of the reference response (8).

    Examples
    --------
    Paper 001, section 2.4: a PID controller for a 4th-order plant.

    >>> from cdm_cli import solve
    >>> spec = {"plant": {"num": [1], "den": [0.25, 1, 2, 1.5, 0]},
    ...         "controller": {"Ac": [1, 0], "Bc": ["k2", "k1", "k0"]}, "gamma": [2.5, 2, 2, 2]}
    >>> [(round(s["tau"], 9), {k: round(v, 9) for k, v in s["controller"].items()})
    ...  for s in solve(spec).to_dict()["solutions"]]
    [(5.0, {'k2': 0.5, 'k1': 1.0, 'k0': 0.2})]
    """
    from ..core.general.diophantine import solve as solve_diophantine
    from ..core.general.diophantine import solve_target

    loaded, label = _loop_spec(spec)
    for field in ("delay_s", "sample_time_s"):
        if getattr(loaded, field):
            raise SpecError(
                f"{label}: {field}: cdm solve assigns the ratios of the polynomial P = Ac Ap + Bc Bp, which a loop "
                f"with {field} does not have; solve without it, then give the controller's numbers to cdm loop"
            )
    if loaded.gamma is None and loaded.target_polynomial is None:
        raise SpecError(
            f"{label}: gamma: cdm solve needs the ratios to assign (entries may be `free`), or a target_polynomial"
        )
    if not loaded.unknowns():
        raise SpecError(f"{label}: controller: no coefficient is a name, so there is nothing to solve; use cdm loop")
    den, num, ac, bc = loaded.problem()  # num and bc are lists with several outputs
    if loaded.target_polynomial is not None:
        result = solve_target(den, num, ac, bc, loaded.target_polynomial, loaded.a0)
    else:
        result = solve_diophantine(den, num, ac, bc, loaded.ratios(), loaded.tau)
    return SolveReport(loaded, result)


# -- cdm loop ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class LoopReport:
    """A SISO plant with a given controller, as ``cdm loop`` reports it.

    Attributes
    ----------
    spec : LoopSpec
        The validated loop spec (every controller coefficient a number).
    result : LoopAnalysis
        P = Ac Ap + Bc Bp analysed, the margins of L and the reference step.
    """

    spec: LoopSpec
    result: Any  # LoopAnalysis; MultiLoopAnalysis for a plant with several outputs
    responses: Any = None  # one output: LoopResponses (control effort, input disturbance); None if unstable
    disturbance_inputs: dict[str, Any] | None = None  # one output: DisturbanceInput per named input
    degenerate: bool = False  # stable, but with margins on the edge of stability
    all_met: bool = False  # stable and not degenerate
    problem: str | None = None  # why the loop is not usable (unstable, or degenerate and why), or None

    @property
    def several_outputs(self) -> bool:
        return self.spec.plant.outputs is not None

    @property
    def margins_only(self) -> bool:
        """A loop with a delay (delay_s > 0) or sampled (sample_time_s): margins, no CDM ratios or steps."""
        return bool(self.spec.delay_s) or self.spec.sample_time_s is not None

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm loop -f json``."""
        from ..report.general import loop_responses_to_dict, margins_only_loop_to_dict, multi_loop_to_dict
        from ..report.serialize import loop_to_dict

        if self.margins_only:
            return _json_data(margins_only_loop_to_dict(self.spec.name, self.result, self.degenerate, self.all_met))
        if self.several_outputs:
            return _json_data(multi_loop_to_dict(self.spec.name, self.result))
        data = loop_to_dict(self.spec.name, self.result, self.degenerate, self.all_met)
        data |= loop_responses_to_dict(self.responses, self.disturbance_inputs, bool(self.spec.disturbances()))
        return _json_data(data)

    def to_control(self) -> dict[str, TransferFunction]:
        """``plant`` Bp/Ap, ``controller`` Bc/Ac (the feedback part), ``loop`` L = Bc Bp/(Ac Ap),
        ``sensitivity`` Ac Ap/P, ``complementary`` Bc Bp/P and, when Bp(0) != 0, ``reference``
        Ba Bp/P with Ba = P(0)/Bp(0) (Paper 001 [001]_, (1), (8)). One output only."""
        if self.several_outputs:
            raise SpecError("to_control: a plant with several outputs has no single transfer function per key")
        if self.margins_only:
            raise SpecError("to_control: a loop with delay_s or sample_time_s has no rational transfer functions in s")
        den, num, ac, bc = self.spec.problem()
        return _loop_systems(num, den, bc, ac)

    def reference_step(self) -> tuple[Any, Any] | None:
        """(t, y) samples of the reference step Ba Bp/P of the output the reference acts on, for
        pictures; None when the loop is unstable or has no prefilter."""
        import numpy as np

        from ..core.response import step_samples

        if self.margins_only:
            return None  # not computed (MarginsOnlyLoop)
        first = self.spec.problem()[1]  # the numerator of the output the reference acts on
        first = first[0] if self.several_outputs else first
        polynomial, prefilter = self.result.polynomial, self.result.prefilter
        if not (polynomial.stable and prefilter):
            return None
        return step_samples(prefilter * np.asarray(first, float), list(polynomial.coefficients))


def _loop_verdict(result: Any, several: bool) -> tuple[bool, str | None]:
    """(degenerate, the problem or None) of an analysed loop: unstable, or stable with |phase
    margin| under 1 deg or Ms or Mt over 100."""
    from ..core.drive.assessment import degenerate_note, is_degenerate

    if several:
        from ..core.general.multi_output import verdict

        problem = verdict(result.polynomial.stable, result.margins)
        return bool(problem and problem != "unstable"), problem
    m = result.margins
    degenerate = bool(m.stable and is_degenerate(m.phase_margin_deg, m.ms, m.mt))
    polynomial = getattr(result, "polynomial", None)  # none for a MarginsOnlyLoop: its margins decide
    if not (polynomial.stable if polynomial is not None else m.stable):
        return degenerate, "unstable"
    if degenerate:
        import math

        pm, ms, mt = (v if v is not None and math.isfinite(v) else None for v in (m.phase_margin_deg, m.ms, m.mt))
        return True, degenerate_note(pm, ms, mt, "the loop is on the edge of stability")  # unbounded ones unnamed
    return False, None


def _loop_report(
    loaded: Any, result: Any, responses: Any = None, disturbance_inputs: dict[str, Any] | None = None
) -> LoopReport:
    several = loaded.plant.outputs is not None
    degenerate, problem = _loop_verdict(result, several)
    all_met = problem is None if several else bool(result.margins.stable and not degenerate)
    return LoopReport(
        loaded, result, responses, disturbance_inputs, degenerate=degenerate, all_met=all_met, problem=problem
    )


def _margins_only_analysis(loaded: Any, label: str) -> Callable[[OneOutput], MarginsOnlyLoop]:
    """The analysis (Ap, Bp, Ac, Bc) -> core.general.loop.MarginsOnlyLoop of a loop spec with delay_s or
    sample_time_s; it raises SpecError naming the field for a loop that analysis does not support."""
    import numpy as np

    from ..core.general.loop import analyze_delayed_loop, analyze_sampled_loop

    def degree(p: list[float]) -> int:
        return len(np.trim_zeros(np.asarray(p, float), "f")) - 1

    def delayed(problem: OneOutput) -> MarginsOnlyLoop:
        den, num, ac, bc = problem
        if degree(bc) + degree(num) >= degree(ac) + degree(den):
            raise SpecError(
                f"{label}: delay_s: L = Bc Bp/(Ac Ap) is not strictly proper (numerator degree "
                f"{degree(bc) + degree(num)}, denominator {degree(ac) + degree(den)}), so with a delay the loop is "
                "of neutral type; its margins are not supported"
            )
        return analyze_delayed_loop(den, num, ac, bc, loaded.delay_s)

    def sampled(problem: OneOutput) -> MarginsOnlyLoop:
        den, num, ac, bc = problem
        for part, (n, d) in {"plant": (num, den), "controller": (bc, ac)}.items():
            if degree(n) > degree(d):
                rule = "a zero-order hold" if part == "plant" else "Tustin's rule"
                raise SpecError(f"{label}: sample_time_s: the {part} is improper, and {rule} needs a proper one")
        return analyze_sampled_loop(den, num, ac, bc, loaded.sample_time_s)

    return delayed if loaded.delay_s else sampled


def _margins_only_loop(loaded: Any, label: str) -> LoopReport:
    """cdm loop with delay_s or sample_time_s: the margins, no CDM analysis or step responses."""
    if loaded.disturbances():
        field = "delay_s" if loaded.delay_s else "sample_time_s"
        raise SpecError(
            f"{label}: plant.disturbances: step responses are not computed for a loop with {field}; remove them"
        )
    return _loop_report(loaded, _margins_only_analysis(loaded, label)(tuple(loaded.problem())))


def loop(spec: SpecSource) -> LoopReport:
    """Analyze a SISO plant with a given two-parameter controller (``cdm loop``).

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or LoopSpec
        A loop spec whose controller coefficients are all numbers.

    Returns
    -------
    LoopReport
        ``to_dict()`` is the JSON of ``cdm loop``.

    Raises
    ------
    SpecError
        A bad spec, or controller coefficients given as names.
    InfeasibleDesign
        The closed loop has a zero coefficient, so its ratios do not exist.

    References
    ----------
    Paper 001 [001]_: P = Ac Ap + Bc Bp (1) with its ratios, tau, stability
    limits and the Lipatov-Sokolov conditions (2)-(7); the reference response Ba Bp/P
    (8).

    Examples
    --------
    >>> from cdm_cli import loop
    >>> spec = {"plant": {"num": [1], "den": [0.25, 1, 2, 1.5, 0]},
    ...         "controller": {"Ac": [1, 0], "Bc": [0.5, 1, 0.2]}}
    >>> data = loop(spec).to_dict()
    >>> [round(g, 12) for g in data["gamma"]], round(data["tau"], 12), data["stable"]
    ([2.5, 2.0, 2.0, 2.0], 5.0, True)
    """
    loaded, label = _loop_spec(spec)
    names = loaded.unknowns()
    if names:
        raise SpecError(
            f"{label}: controller: {', '.join(names)} are unknowns; cdm loop needs numbers (cdm solve finds them)"
        )
    if loaded.delay_s or loaded.sample_time_s is not None:
        return _margins_only_loop(loaded, label)
    if loaded.plant.outputs is not None:
        return _multi_output_loop(loaded)
    return _single_output_loop(loaded)


def _multi_output_loop(loaded: Any) -> LoopReport:
    """`loop` on a plant with several outputs (a SIMO loop) and one controller per output."""
    import numpy as np

    from ..core.general.loop import require_proper_responses
    from ..core.general.multi_output import analyze_outputs

    den, nums, ac, bcs = loaded.problem()
    closed = np.polymul(ac, den)
    for b, n in zip(bcs, nums):
        closed = np.polyadd(closed, np.polymul(b, n))
    closed = np.trim_zeros(closed, "f")
    outputs = loaded.plant.output_names()
    inputs = {f"a disturbance at the plant input (output {name})": n for name, n in zip(outputs, nums)}
    require_proper_responses(ac, bcs, den, inputs, closed)
    return _loop_report(loaded, analyze_outputs(den, nums, ac, bcs, outputs))


def _single_output_loop(loaded: Any) -> LoopReport:
    """`loop` on a SISO plant: the analysis of P, the margins and the reference and disturbance responses."""
    import numpy as np

    from ..core.general.loop import analyze_loop, require_proper_responses
    from ..core.general.multi_output import disturbance_input, single_output_responses

    den, num, ac, bc = loaded.problem()
    closed = np.trim_zeros(np.polyadd(np.polymul(ac, den), np.polymul(bc, num)), "f")
    disturbances = {f"the disturbance {name}": bd for name, bd in loaded.disturbances().items()}
    require_proper_responses(ac, bc, den, {"a disturbance at the plant input": num} | disturbances, closed)
    result = analyze_loop(den, num, ac, bc)
    if not result.polynomial.stable:
        return _loop_report(loaded, result)
    closed = np.trim_zeros(np.polyadd(result.ac_ap, result.bc_bp), "f")
    responses = single_output_responses(den, num, ac, bc, closed, result.prefilter)
    inputs = {name: disturbance_input(bd, ac, bc, closed) for name, bd in loaded.disturbances().items()}
    return _loop_report(loaded, result, responses, inputs)
