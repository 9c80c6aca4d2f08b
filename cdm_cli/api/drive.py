"""The two-mass drive: `design`, `sweep_q`, `sweep_q_blocks`, `tune` and `vary` (``cdm design``,
``sweep-q``, ``tune``, ``vary``) and their reports.

The papers cited as [000]_ and [001]_ are listed in the docstring of `cdm_cli.api`.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from numbers import Real
from typing import TYPE_CHECKING, Any, Callable, Optional, Union

from ..errors import SpecError
from ..numerals import as_float
from ._shared import (MAX_SWEEP_POINTS, MAX_VARY_POINTS, SpecSource, _argument, _count, _design_spec, _json_data,
                      _pair, _positive)
from ._systems import _sampled_systems, _two_mass_systems

if TYPE_CHECKING:  # pragma: no cover - for type checkers only; the imports are heavy
    from control import TransferFunction

    from ..core.drive.assessment import Assessment
    from ..core.drive.discrete import SampledDesign
    from ..core.drive.as_built_response import DriveAssessment
    from ..core.drive.sweep import SweepResult
    from ..core.drive.tune import TuneResult
    from ..core.drive.twomass import TwoMassDesign, TwoMassPlant
    from ..core.drive.vary import Variation
    from ..spec import DesignSpec


# -- cdm design -----------------------------------------------------------------------
@dataclass(frozen=True)
class DesignReport:
    """A two-mass design and its checks, as ``cdm design`` reports them.

    Attributes
    ----------
    spec : DesignSpec
        The validated spec.
    design : TwoMassDesign
        Gains, ratios, tau and the closed-loop coefficients (Paper 000 [000]_, (15)-(32)).
    assessment : Assessment
        Step metrics, margins of (35), target and requirement checks.
    sampled : SampledDesign or None
        The sampled controller and loop, when a sample time was given.
    drive : DriveAssessment
        The design on the drive as built (damping, friction, torque lag, delay) and its
        load-torque step response.
    """

    spec: "DesignSpec"
    design: "TwoMassDesign"
    assessment: "Assessment"
    sampled: Optional["SampledDesign"]
    drive: "DriveAssessment"

    @property
    def all_met(self) -> bool:
        """Stable (ideal, sampled and actual loop), not degenerate, and the target and every requirement met."""
        return self.to_dict()["all_met"]

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm design -f json``, as a new dict."""
        from ..report.serialize import design_to_dict, sampled_to_dict
        from ..report.drive import add_drive_to_dict

        data = design_to_dict(self.spec.name, self.design, self.assessment)
        if self.sampled is not None:
            data["discrete"] = sampled_to_dict(self.sampled)
            data["all_met"] = data["all_met"] and self.sampled.all_met
        add_drive_to_dict(data, self.spec, self.drive)
        return _json_data(data)

    def to_control(self) -> dict[str, "TransferFunction"]:
        """python-control transfer functions of the continuous design, in the plant's units.

        Keys: ``plant`` (torque to motor speed, (9)), ``controller`` (the
        feedback part, from the motor speed), ``loop`` L (35), ``load`` and
        ``drive`` (closed loop, reference to load and to motor speed),
        ``sensitivity`` S = 1/(1 + L) and ``complementary`` T = L/(1 + L) (36).
        The i-pd controller (Td = 0) has a pure derivative, so its ``controller``
        is improper; L and the closed loops are proper for every family.

        With a sample time, ``sampled`` maps the same keys to the sampled loop
        (discrete time, dt = T): the controller of the report, and the plant
        held by a zero-order hold (python-control's ``sample_system``).
        """
        systems: dict[str, Any] = _two_mass_systems(self.design.plant, self.design.physical_gains)
        if self.sampled is not None:
            systems["sampled"] = _sampled_systems(self.design.plant, self.sampled)
        return systems


def design(spec: SpecSource, *, sample_time: Optional[float] = None, method: str = "tustin") -> DesignReport:
    """Design the speed controller of a two-mass drive and check it (``cdm design``).

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or DesignSpec
        The design spec, as `load_spec` reads it.
    sample_time : float, optional
        Also discretize the controller with this sample time (s) and check the
        sampled loop with the exact zero-order-hold plant.
    method : {'tustin', 'zoh'}
        Discretization of the controller.

    Returns
    -------
    DesignReport
        ``to_dict()`` is the JSON of ``cdm design``; ``all_met`` is False where
        the command exits 1.

    Raises
    ------
    SpecError
        A bad spec, sample time or method.
    InfeasibleDesign
        No design exists, e.g. q below the bound of (34) for m-IPD.
    CdmError
        A sample time for the i-pd controller, whose pure derivative has no sampled form.
    VerificationError
        The loop rebuilt from the gains misses the assigned ratios: a bug.

    References
    ----------
    Paper 000 [000]_: q, w_a, w_r (10), (12); tau from (32) with the limits
    (30)-(31); a_0 (29); the gains (26) and (15)-(18); the loop (35).

    Examples
    --------
    Paper 000, Fig. 9(a): at q = 1/4, (32) has the double root tau = 5.

    >>> from cdm_cli import design
    >>> report = design({"plant": {"q": 0.25}})
    >>> data = report.to_dict()
    >>> data["tau"]["tau1"], data["tau"]["tau2"]
    (5.0, 5.0)
    >>> {k: round(v, 12) for k, v in data["gains"]["normalized"].items()}
    {'Kp': 0.9375, 'Ki': 0.1875, 'Kd': 0.6875, 'Td': 0.9375}
    >>> systems = report.to_control()
    >>> sorted(systems)
    ['complementary', 'controller', 'drive', 'load', 'loop', 'plant', 'sensitivity']
    >>> round(float(systems["load"].dcgain()), 12)
    1.0
    """
    from ..core.drive.assessment import assess_design
    from ..core.drive.as_built_loop import SpeedController
    from ..core.drive.as_built_response import assess_drive

    loaded, _ = _design_spec(spec)
    if sample_time is not None:
        sample_time = _positive(sample_time, "the sample time")
    if method not in ("tustin", "zoh"):
        raise SpecError(f"method {method!r}: expected 'tustin' or 'zoh'")
    result, reachable = loaded.design()
    target, requirements = loaded.to_target(), loaded.to_requirements()
    assessment = assess_design(result, target, requirements, reachable)
    sampled = None
    if sample_time is not None:
        from ..core.drive.discrete import sample_design

        sampled = sample_design(result, sample_time, method, requirements, target.output if target else "load")
    drive = assess_drive(loaded.to_drive(), SpeedController.from_gains(result.physical_gains),
                         loaded.disturbance.load_torque, assessment.margins.stable, requirements,
                         target.output if target else "load")
    return DesignReport(loaded, result, assessment, sampled, drive)


# -- cdm sweep-q ------------------------------------------------------------------------
_SWEEP_LABELS = {"q": "inertia ratio q = Jm/(Jm+Jl)", "Jm": "motor inertia Jm [kg m^2]",
                 "Jl": "load inertia Jl [kg m^2]", "Ks": "shaft stiffness Ks [N m/rad]"}


def sweep_columns_with_disturbance(result: "SweepResult", parameter: Optional[str], load_torque: float) -> dict:
    """The columns of a sweep (or of one streamed block of it), the load-torque step peak included."""
    from ..core.drive.sweep import load_step_peaks
    from ..report.serialize import sweep_columns
    from ..report.drive import disturbance_columns

    columns = sweep_columns(result, parameter)
    peaks = load_step_peaks(result)
    columns.update(disturbance_columns(result, peaks, parameter, load_torque))
    return columns


@dataclass(frozen=True)
class SweepReport:
    """The nominal m-IPD design over a family of plants, as ``cdm sweep-q`` reports it.

    Attributes
    ----------
    result : SweepResult
        One entry per plant, NaN where the design is infeasible; times normalized.
    parameter : str or None
        The swept physical field (Jm, Jl, Ks), or None for a sweep of q.
    points : int
        The number of plants.
    """

    result: "SweepResult"
    parameter: Optional[str]
    points: int
    load_torque: float = 1.0  # N m, for the load-step peak column of a physical sweep

    @property
    def label(self) -> str:
        """What was swept, with its unit, for axes."""
        return _SWEEP_LABELS[self.parameter or "q"]

    def meta(self) -> dict[str, Any]:
        """The fields of the JSON beside its rows."""
        r = self.result
        return {"gamma": list(r.gamma), "q_bound": r.q_bound, "tau_min": r.tau_min, "tau_max": r.tau_max,
                "parameter": self.parameter or "q", "points": self.points}

    def columns(self) -> dict[str, Any]:
        """The ordered columns of the sweep (arrays), as in its CSV."""
        return sweep_columns_with_disturbance(self.result, self.parameter, self.load_torque)

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm sweep-q -f json``: the meta fields and ``rows``."""
        import json

        from ..report.encode import sweep_to_json

        return json.loads(sweep_to_json(self.meta(), self.columns()))

    def to_control(self) -> list[Optional[dict[str, "TransferFunction"]]]:
        """One mapping per plant with the keys of `DesignReport.to_control`, None where infeasible."""
        import numpy as np

        from ..core.drive.twomass import MipdGains, TwoMassPlant

        r = self.result
        shape = r.q_values.shape
        fields = {name: np.broadcast_to(getattr(r.plants, name), shape) for name in ("Jm", "Jl", "Ks")}
        gains = {name: getattr(r.physical_gains, name) for name in ("Kp", "Ki", "Kd", "Td")}
        systems: list[Optional[dict[str, Any]]] = []
        for k in range(shape[0]):
            if not r.feasible[k]:
                systems.append(None)
                continue
            plant = TwoMassPlant(**{name: float(v[k]) for name, v in fields.items()})
            systems.append(_two_mass_systems(plant, MipdGains(**{n: float(v[k]) for n, v in gains.items()})))
        return systems


def _ratios(gamma: Any) -> Optional[list[float]]:
    if gamma is None:
        return None
    try:
        values = [as_float(g) for g in gamma]
    except (TypeError, ValueError):
        raise SpecError(f"gamma {gamma!r}: expected four numbers gamma_1..gamma_4") from None
    if len(values) != 4 or not all(0.0 < v < float("inf") for v in values):
        raise SpecError(f"gamma {gamma!r}: m-IPD needs four positive finite ratios gamma_1..gamma_4")
    return values


@dataclass(frozen=True)
class _SweepPlan:
    """What a sweep computes: the family of plants and the ratios, checked, before any design."""

    plants: "TwoMassPlant"
    ratios: list[float]
    parameter: Optional[str]
    points: int
    load_torque: float

    def report(self, result: "SweepResult") -> SweepReport:
        return SweepReport(result, self.parameter, self.points, self.load_torque)


def _sweep_plan(spec: Optional[SpecSource], param: Optional[str], bounds: Optional[Sequence[float]], points: int,
                gamma: Optional[Sequence[float]], log: bool) -> _SweepPlan:
    import numpy as np

    from ..core.drive.twomass import NOMINAL_GAMMA, TwoMassPlant

    ratios = _ratios(gamma)
    points = _count(points, "points", MAX_SWEEP_POINTS)
    spacing = np.geomspace if log else np.linspace
    if spec is None:
        if param not in (None, "q"):
            raise SpecError(f"param {param!r}: sweeping a plant field needs a spec; without one, q is swept")
        low, high = (0.25, 0.95) if bounds is None else _pair(bounds, "bounds")
        if not 0.0 < low <= high < 1.0:
            raise SpecError(f"bounds of q: need 0 < low <= high < 1, got {low} and {high}")
        return _SweepPlan(TwoMassPlant.from_q(spacing(low, high, points)), ratios or list(NOMINAL_GAMMA), None,
                          points, 1.0)
    loaded, label = _design_spec(spec)
    if param is None or bounds is None:
        raise SpecError("with a spec, give param (the plant field to sweep) and bounds")
    low, high = _pair(bounds, "bounds")
    if not (0.0 < low < float("inf") and 0.0 < high < float("inf")):
        raise SpecError(f"bounds must be positive and finite, got {low} and {high}")
    if loaded.controller != "m-ipd" or loaded.free:
        free = " with free " + ", ".join(loaded.free) if loaded.free else ""
        raise SpecError(f"{label}: sweep-q maps the nominal m-IPD design; "
                        f"this spec asks for {loaded.controller}{free}")
    with _argument("param", param):
        family = loaded.plant.family(param, spacing(low, high, points))
    if param == "Ks":
        # q does not depend on Ks, so the family's q would be one scalar and the sweep one
        # row; every field as an array keeps one row per plant.
        family = TwoMassPlant(*(np.broadcast_to(getattr(family, f), (points,)) for f in ("Jm", "Jl", "Ks")))
    return _SweepPlan(family, ratios or loaded.ratios, None if param == "q" else param, points,
                      loaded.disturbance.load_torque)


def _require_feasible(plan: _SweepPlan) -> None:
    """InfeasibleDesign, saying why, when no plant of the sweep has an m-IPD design."""
    from ..core.drive.sweep import any_feasible, sweep_mipd
    from ..core.drive.twomass import distinct_digits
    from ..errors import InfeasibleDesign

    if any_feasible(plan.plants, plan.ratios):
        return
    result = sweep_mipd(plan.plants, plan.ratios)  # no point passes the closed forms: no checks to run
    q = result.q_values
    shown = distinct_digits(float(q.max()), result.q_bound)
    raise InfeasibleDesign(
        f"no point of the sweep has an m-IPD design: q runs from {float(q.min()):.6g} to {shown[0]}, "
        f"and a design needs q >= 4/(g4 g3^2 g2) = {shown[1]} (34) with an admissible tau "
        f"(tau_min, tau_max = {result.tau_min:.6g}, {result.tau_max:.6g}) and 1 - q above 1e-12")


def sweep_q(spec: Optional[SpecSource] = None, *, param: Optional[str] = None,
            bounds: Optional[Sequence[float]] = None, points: int = 200,
            gamma: Optional[Sequence[float]] = None, log: bool = False,
            progress: Optional[Callable[[int, int], None]] = None) -> SweepReport:
    """The nominal m-IPD design over a range of q, or of one plant field (``cdm sweep-q``).

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or DesignSpec, optional
        Without a spec, the normalized plant (13) is swept over q. With one,
        `param` names the field of its plant to sweep, the others held.
    param : {'Jm', 'Jl', 'Ks', 'q'}, optional
        With a spec: the field to sweep (q for a normalized spec).
    bounds : (float, float), optional
        First and last value: of q without a spec (default (0.25, 0.95),
        within (0, 1)); of `param` with one (SI units, positive, required).
    points : int
        Number of plants, 1 to 1,000,000.
    gamma : sequence of 4 floats, optional
        The ratios gamma_1..gamma_4; default the spec's, else the nominal (7).
    log : bool
        Space the values geometrically instead of linearly.
    progress : callable, optional
        Called as ``progress(done, total)`` while the checks run.

    Returns
    -------
    SweepReport
        ``to_dict()`` is the JSON of ``cdm sweep-q``: a row per plant, with
        ``feasible`` false and null values below the bound of (34).
        `sweep_q_blocks` gives the same rows block by block.

    Raises
    ------
    SpecError
        A bad spec or argument, or a spec that is not the nominal m-IPD design.
    InfeasibleDesign
        No point of the sweep has a design (the command exits 3).

    References
    ----------
    Paper 000 [000]_, Figs. 8, 11, 12 and 14: tau (30)-(32), the gains (26), the
    margins of (35); the bound (34) in its general form q >= 4/(g4 g3^2 g2).

    Examples
    --------
    Below q = 1/4 the nominal ratios have no design (34):

    >>> from cdm_cli import sweep_q
    >>> rows = sweep_q(bounds=(0.2, 0.3), points=3).to_dict()["rows"]
    >>> [(round(r["q"], 6), r["feasible"], r["tau"] and round(r["tau"], 6)) for r in rows]
    [(0.2, False, None), (0.25, True, 5.0), (0.3, True, 4.213378)]
    """
    from ..core.drive.sweep import sweep_mipd

    plan = _sweep_plan(spec, param, bounds, points, gamma, log)
    _require_feasible(plan)
    return plan.report(sweep_mipd(plan.plants, plan.ratios, progress))


def sweep_q_blocks(spec: Optional[SpecSource] = None, *, param: Optional[str] = None,
                   bounds: Optional[Sequence[float]] = None, points: int = 200,
                   gamma: Optional[Sequence[float]] = None, log: bool = False,
                   progress: Optional[Callable[[int, int], None]] = None) -> Iterator[SweepReport]:
    """`sweep_q` computed block by block, for sweeps too long to hold (``cdm sweep-q -f csv``).

    The arguments are checked, and a sweep without a feasible point refused, when this is
    called, before any block is computed.

    Parameters
    ----------
    spec, param, bounds, points, gamma, log, progress
        As for `sweep_q`; ``progress(done, total)`` counts over the whole sweep.

    Returns
    -------
    iterator of SweepReport
        One report per block of consecutive plants (``core.drive.sweep.BLOCK`` of them): their rows,
        in order, are those of ``sweep_q(...)``, and ``meta()`` is the whole sweep's. Only
        the block being consumed is held in memory.

    Raises
    ------
    SpecError
        A bad spec or argument, as for `sweep_q`.
    InfeasibleDesign
        No point of the sweep has a design.

    References
    ----------
    Paper 000 [000]_: as for `sweep_q`.

    Examples
    --------
    >>> from cdm_cli import sweep_q_blocks
    >>> blocks = list(sweep_q_blocks(bounds=(0.2, 0.3), points=3))
    >>> len(blocks), [r["feasible"] for r in blocks[0].to_dict()["rows"]]
    (1, [False, True, True])
    """
    from ..core.drive.sweep import BLOCK, sweep_blocks

    plan = _sweep_plan(spec, param, bounds, points, gamma, log)
    _require_feasible(plan)
    return (plan.report(result) for result in sweep_blocks(plan.plants, plan.ratios, progress, block=BLOCK))


# -- cdm tune -----------------------------------------------------------------------------
@dataclass(frozen=True)
class TuneReport:
    """The most robust m-IPD design with free ratios, as ``cdm tune`` reports it.

    Attributes
    ----------
    spec : DesignSpec
        The validated spec.
    tuned : TuneResult
        The tuned design, its assessment and the scanned trade-off.
    nominal : (TwoMassDesign, Assessment) or None
        The nominal design beside it; None where it does not exist.
    overshoot_max_pct, rise_time_max_s : float, float or None
        The constraints of the search.
    """

    spec: "DesignSpec"
    tuned: "TuneResult"
    nominal: Optional[tuple["TwoMassDesign", "Assessment"]]
    overshoot_max_pct: float
    rise_time_max_s: Optional[float]

    @property
    def design(self) -> "TwoMassDesign":
        return self.tuned.design

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm tune -f json``: the design report with ``comparison`` and ``search``."""
        from ..report.serialize import tune_to_dict

        search = {"overshoot_max_pct": self.overshoot_max_pct, "rise_time_max_s": self.rise_time_max_s}
        return _json_data(tune_to_dict(self.spec.name, self.tuned, self.nominal, search))

    def to_control(self) -> dict[str, "TransferFunction"]:
        """The tuned design's transfer functions, keyed as in `DesignReport.to_control`."""
        return _two_mass_systems(self.tuned.design.plant, self.tuned.design.physical_gains)


def tune(spec: SpecSource, *, objective: str = "phase-margin", overshoot_max_pct: float = 2.0,
         rise_time_max_s: Optional[float] = None, free: Optional[Union[str, Sequence[str]]] = None) -> TuneReport:
    """The most robust m-IPD design with gamma_4 (and gamma_3) free (``cdm tune``).

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or DesignSpec
        An m-IPD design spec; its assigned ratios are kept.
    objective : {'phase-margin', 'ms'}
        Maximize the phase margin, or minimize Ms.
    overshoot_max_pct : float
        Largest overshoot of the load and the drive speed, %.
    rise_time_max_s : float, optional
        Largest rise time of the load speed, s.
    free : {'gamma4', ('gamma3', 'gamma4')}, optional
        The ratios set by the search; default the spec's ``free``, else gamma4.

    Returns
    -------
    TuneReport
        ``to_dict()`` is the JSON of ``cdm tune``.

    Raises
    ------
    SpecError
        A bad spec or argument, or a controller other than m-ipd.
    InfeasibleDesign
        No tau (and gamma_3) meets the constraints.
    VerificationError
        The tuned design disagrees with the search that found it: a bug.

    References
    ----------
    Paper 000 [000]_: gamma_4 from tau by (28), a_0 from (29), the gains (26) and
    the loop (35); the search answers the paper's open trade-off between damping and
    robustness.

    Examples
    --------
    At q = 0.5 the nominal ratios leave a phase margin of 34 deg; gamma_4 free buys 66 deg:

    >>> from cdm_cli import tune
    >>> data = tune({"plant": {"q": 0.5}}).to_dict()
    >>> tuned, nominal = data["comparison"]["tuned"], data["comparison"]["nominal"]
    >>> round(tuned["robustness"]["phase_margin_deg"], 1), round(nominal["robustness"]["phase_margin_deg"], 1)
    (66.0, 33.9)
    """
    from ..core.drive.assessment import assess_design
    from ..core.drive.families import DEFAULT_GAMMA, check_numeric_range
    from ..core.drive.tune import SpecConstraints, tune_free_gamma3_gamma4, tune_free_gamma4
    from ..core.drive.twomass import design_mipd
    from ..errors import InfeasibleDesign

    if objective not in ("phase-margin", "ms"):
        raise SpecError(f"objective {objective!r}: expected 'phase-margin' or 'ms'")
    overshoot = overshoot_max_pct
    if isinstance(overshoot, bool) or not isinstance(overshoot, Real) or not 0 <= overshoot < float("inf"):
        raise SpecError(f"overshoot_max_pct must be a finite number >= 0, got {overshoot!r}")
    rise = None if rise_time_max_s is None else _positive(rise_time_max_s, "rise_time_max_s")
    loaded, label = _design_spec(spec)
    if loaded.controller != "m-ipd":
        raise SpecError(f"{label}: cdm tune works on the m-ipd controller with free ratios, not {loaded.controller}")
    names = [f.strip() for f in free.split(",")] if isinstance(free, str) else (list(free) if free else None)
    names = names or loaded.free or ["gamma4"]
    if sorted(names) not in (["gamma4"], ["gamma3", "gamma4"]):
        raise SpecError(f"free {free!r}: give gamma4, or gamma3 and gamma4")
    nominal_ratios = list(DEFAULT_GAMMA["m-ipd"])
    nominal_ratios[: len(loaded.ratios)] = loaded.ratios  # the spec's assigned ratios, nominal beyond them
    plant = loaded.plant.to_plant()
    check_numeric_range(plant, nominal_ratios)
    constraints = SpecConstraints(loaded.to_target(), loaded.to_requirements())
    if "gamma3" in names:
        result = tune_free_gamma3_gamma4(plant, nominal_ratios[:2], objective, float(overshoot), rise,
                                         spec=constraints)
    else:
        result = tune_free_gamma4(plant, nominal_ratios[:3], objective, float(overshoot), rise, spec=constraints)
    try:
        nominal_design = design_mipd(plant, nominal_ratios)
        nominal = (nominal_design, assess_design(nominal_design))
    except InfeasibleDesign:
        nominal = None
    return TuneReport(loaded, result, nominal, float(overshoot), rise)


# -- cdm vary --------------------------------------------------------------------------------
@dataclass(frozen=True)
class VaryReport:
    """A fixed controller on varied plants, as ``cdm vary`` reports it (Fig. 13).

    Attributes
    ----------
    spec : DesignSpec
        The validated spec.
    design : TwoMassDesign
        The controller, designed for the nominal plant and held fixed.
    parameter : str
        The varied plant field.
    variations : tuple of Variation
        One per relative change, with its plant, stability, margins and step metrics.
    """

    spec: "DesignSpec"
    design: "TwoMassDesign"
    parameter: str
    variations: tuple["Variation", ...]

    load_steps: Any  # the load-torque step peaks per variation (core.drive.as_built_response.varied_load_step_peaks)

    def to_dict(self) -> list[dict[str, Any]]:
        """The JSON of ``cdm vary -f json``: a list with one row per variation."""
        from ..report.serialize import variation_rows
        from ..report.drive import add_disturbance_to_variations

        target = self.spec.to_target()
        rows = variation_rows(self.variations, self.parameter, self.spec.to_requirements(),
                              target.output if target else "load")
        add_disturbance_to_variations(rows, self.load_steps, self.parameter == "q")
        return _json_data(rows)

    def to_control(self) -> list[dict[str, "TransferFunction"]]:
        """One mapping per variation, keyed as in `DesignReport.to_control`: the varied plant
        with the nominal physical gains, in the plant's units."""
        return [_two_mass_systems(v.plant, self.design.physical_gains) for v in self.variations]


def vary(spec: SpecSource, param: str, *, change: Sequence[float] = (-0.2, 0.2), points: int = 5,
         progress: Optional[Callable[[int, int], None]] = None) -> VaryReport:
    """Hold the nominal controller and vary one plant parameter (``cdm vary``).

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or DesignSpec
        The design spec; its design is the fixed controller.
    param : {'Jm', 'Jl', 'Ks', 'q'}
        The field to vary: Jm, Jl or Ks of a physical spec, q of a normalized one.
        A physical field moves q, w_a and w_r together.
    change : (float, float)
        The smallest and largest relative change, e.g. (-0.2, 0.2) for -20 % to
        +20 %; -1 < low <= high.
    points : int
        Number of variations, evenly spaced, 1 to 10,000.
    progress : callable, optional
        Called as ``progress(done, total)`` as the variations are checked.

    Returns
    -------
    VaryReport
        ``to_dict()`` is the JSON of ``cdm vary``: a list of rows.

    Raises
    ------
    SpecError
        A bad spec or argument, a field the spec's plant does not have, or a
        change that takes q outside (0, 1).
    InfeasibleDesign
        The nominal plant has no design.

    References
    ----------
    Paper 000 [000]_, Fig. 13: the m-IPD controller (15)-(18) held while q varies.

    Examples
    --------
    >>> from cdm_cli import vary
    >>> rows = vary({"plant": {"q": 0.6}}, "q", change=(-0.2, 0.2), points=3).to_dict()
    >>> [(round(r["q"], 2), r["stable"]) for r in rows]
    [(0.48, True), (0.6, True), (0.72, True)]
    """
    import numpy as np

    from ..core.drive.as_built_response import varied_load_step_peaks
    from ..core.drive.vary import vary_plant

    low, high = _pair(change, "change")
    if not (-1.0 < low <= high < float("inf")):
        raise SpecError(f"change ({low}, {high}): the changes must satisfy -1 < low <= high")
    points = _count(points, "points", MAX_VARY_POINTS)
    loaded, _ = _design_spec(spec)
    with _argument("param", param):
        loaded.plant.check_parameter(param)
    if param == "q" and not (0 < loaded.plant.q * (1 + low) and loaded.plant.q * (1 + high) < 1):
        raise SpecError("the change would take q outside (0, 1)")
    result, _ = loaded.design()
    variations = tuple(vary_plant(result, param, np.linspace(low, high, points)))
    load_steps = varied_load_step_peaks(loaded.to_drive(), result, variations, loaded.disturbance.load_torque,
                                        progress)
    return VaryReport(loaded, result, param, variations, load_steps)
