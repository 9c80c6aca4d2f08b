"""The two-mass drive: `design`, `sweep_q`, `sweep_q_blocks`, `tune` and `vary` (``cdm design``,
``sweep-q``, ``tune``, ``vary``) and their reports.

The papers cited as [000]_ and [001]_ are listed in the docstring of `cdm_cli.api`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

from ..errors import ArgumentError, SpecError
from ..numerals import as_float
from ._shared import (
    MAX_SWEEP_POINTS,
    MAX_VARY_POINTS,
    SpecSource,
    _argument,
    _count,
    _design_spec,
    _json_data,
    _pair,
    _positive,
    _real,
    design_of,
)
from ._systems import _sampled_systems, _two_mass_systems

if TYPE_CHECKING:  # pragma: no cover - for type checkers only; the imports are heavy
    from control import TransferFunction

    from ..core.drive.as_built import DrivePlant
    from ..core.drive.as_built_curves import DriveCurves
    from ..core.drive.as_built_response import DisturbanceMetrics, DriveAssessment
    from ..core.drive.as_built_rows import AsBuiltRow
    from ..core.drive.assessment import Assessment, Check, DesignCurves, Requirements, Target
    from ..core.drive.discrete import Method, SampledDesign
    from ..core.drive.sampled_loop import SampledActual
    from ..core.drive.sweep import SweepResult
    from ..core.drive.sweep_checks import SweepChecks, SweepVerdict
    from ..core.drive.tune import Objective, TuneResult
    from ..core.drive.twomass import TwoMassDesign, TwoMassPlant
    from ..core.drive.vary import NominalDrive, ParameterChange, SampledVary, Variation, VaryPlan, VaryRow, VarySummary
    from ..core.numerics.arrays import Elementwise
    from ..spec import DesignSpec

SampledAsBuilt = tuple["SampledActual", tuple["Check", ...]]  # sampled_as_built: the loop and its checks


def sampled_as_built_met(sampled_actual: SampledAsBuilt) -> bool:
    """The verdict of the sampled controller on the drive as built: stable, every requirement met."""
    actual, checks = sampled_actual
    return bool(actual.stable) and all(c.met for c in checks)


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
    sampled_actual : (SampledActual, checks) or None
        With a sample time (Tustin): the controller as `cdm export` writes it, sampled on the
        drive as built with the computation delay; its margins, delay margin, step and load-step
        figures, and the requirements checked on it.
    """

    spec: DesignSpec
    design: TwoMassDesign
    assessment: Assessment
    sampled: SampledDesign | None
    drive: DriveAssessment
    sampled_actual: SampledAsBuilt | None
    all_met: bool  # stable (ideal, sampled, actual and sampled actual loop), not degenerate, every requirement met
    warnings: tuple[str, ...]  # the assessment's, then those of the drive as built

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm design -f json``, as a new dict."""
        from ..report.drive import add_drive_to_dict
        from ..report.serialize import design_to_dict, sampled_to_dict

        data = design_to_dict(self.spec.name, self.design, self.assessment, _conditions(self.design))
        if self.sampled is not None:
            data["discrete"] = sampled_to_dict(self.sampled)
        if self.sampled_actual is not None:
            from ..report.drive import sampled_actual_to_dict

            data["discrete"]["actual"] = sampled_actual_to_dict(
                *self.sampled_actual, sampled_as_built_met(self.sampled_actual)
            )
        add_drive_to_dict(data, self.spec, self.drive)
        data["all_met"], data["warnings"] = self.all_met, list(self.warnings)
        return _json_data(data)

    def curves(self) -> tuple[DesignCurves, DriveCurves]:
        """Samples for the figures (``--plot``, ``-f html``): the ideal loop's (core.drive.assessment) and
        those of the drive as built beside it (core.drive.as_built_curves), in the plant's units."""
        return _figure_curves(
            self.design,
            self.assessment,
            self.drive.plant,
            self.drive.load_torque,
            self.drive.actual,
            self.drive.disturbance,
            self.drive.simulable,
        )

    def to_control(self) -> dict[str, TransferFunction]:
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


def _figure_curves(
    design: TwoMassDesign,
    assessment: Assessment,
    plant: Any,
    load_torque: float,
    actual: Any = None,
    disturbance: dict[str, DisturbanceMetrics] | None = None,
    simulable: bool = True,
) -> tuple[DesignCurves, DriveCurves]:
    """The curves of the figures over 1.5 times the slowest settling or recovery the report found."""
    import math

    from ..core.drive.as_built_curves import drive_curves
    from ..core.drive.as_built_loop import SpeedController
    from ..core.drive.assessment import design_curves

    ideal = design_curves(design, assessment)
    ends = [m.settling_time_s for m in (assessment.load, assessment.drive) if m]
    if actual is not None:
        ends += [m.settling_time_s for m in (actual.load, actual.drive) if m]
    ends += [m.recovery_time_s for m in (disturbance or {}).values()]
    finite = [e for e in ends if e is not None and math.isfinite(e) and e > 0]
    horizon = 1.5 * max(finite) if finite else float(ideal.time[-1])
    stable = {
        "ideal": assessment.margins.stable,
        "actual": actual.margins.stable if actual is not None else assessment.margins.stable,
    }
    curves = drive_curves(
        plant, SpeedController.from_gains(design.physical_gains), load_torque, ideal.omega, horizon, stable, simulable
    )
    return ideal, curves


def _conditions(design: TwoMassDesign) -> dict[str, Any]:
    """The Lipatov-Sokolov verdicts of a design's ratios (Paper 001 [001]_, (2)-(7))."""
    from ..core.poly.ratios import lipatov_sokolov

    return lipatov_sokolov(design.gamma)


def _design_verdict(
    assessment: Assessment,
    sampled: SampledDesign | None,
    drive: DriveAssessment | None,
    sampled_actual: SampledAsBuilt | None,
) -> tuple[bool, tuple[str, ...]]:
    """(all_met, warnings) of a design: the ideal loop's, the sampled loop's, the sampled controller's
    on the drive as built (stable, every requirement met) and, on a drive as built (damping,
    friction, torque lag or delay), its stability and requirements."""
    all_met, warnings = assessment.all_met, list(assessment.warnings)
    if sampled is not None:
        all_met = all_met and sampled.all_met
    if sampled_actual is not None:
        all_met = all_met and sampled_as_built_met(sampled_actual)
    if drive is None:  # a tuned design on the ideal plant (9)
        return all_met, tuple(warnings)
    if drive.load_within_torque_limit is False:
        all_met = False
        warnings.append(
            f"the load step of {abs(drive.load_torque):g} N m is not below the torque limit "
            f"actuator.torque_max = {drive.torque_max:g} N m: the drive cannot hold the load"
        )
    actual = drive.actual
    if actual is not None:
        failed = [c.name for c in drive.checks if not c.met]
        all_met = all_met and actual.margins.stable and not failed
        if failed:
            warnings.append(f"on the drive as built the design misses {', '.join(failed)} (see actual)")
        if not actual.margins.stable:
            warnings.append("the controller does not stabilize the drive as built (see actual)")
        elif not drive.simulable:
            warnings.append(
                "I-PD differentiates the delayed speed measurement: its actual time "
                "responses are not simulated (margins are exact)"
            )
    return all_met, tuple(warnings)


def _sampled_actual(
    loaded: DesignSpec,
    result: TwoMassDesign,
    sample_time: float | None,
    method: str,
    computation_delay: int | None,
    requirements: Any,
    output: str,
) -> SampledAsBuilt | None:
    """The Tustin controller, as `cdm export` writes it, sampled on the drive as built, with its checks;
    None without a sample time or with another method."""
    _check_computation_delay(sample_time, method, computation_delay)
    if sample_time is None or method != "tustin":
        return None
    from .sampled import sampled_as_built

    return sampled_as_built(loaded, result, sample_time, computation_delay, requirements, output)


def _check_computation_delay(sample_time: float | None, method: str, computation_delay: int | None) -> None:
    """A computation delay is a whole number of samples, and goes with a Tustin sample time."""
    if computation_delay is not None and (sample_time is None or method != "tustin"):
        raise ArgumentError(
            "{computation_delay} applies to the sampled loop on the drive as built: give "
            "{sample_time} with the tustin {method}",
            "computation_delay",
            "sample_time",
            "method",
        )
    from .sampled import check_computation_delay

    check_computation_delay(computation_delay)


def design(
    spec: SpecSource,
    *,
    sample_time: float | None = None,
    method: str = "tustin",
    computation_delay: int | None = None,
) -> DesignReport:
    """Design the speed controller of a two-mass drive and check it (``cdm design``).

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or DesignSpec
        The design spec, as `load_spec` reads it.
    sample_time : float, optional
        Also discretize the controller with this sample time (s); its loop is checked with the exact ZOH plant.
    method : {'tustin', 'zoh'}
        Discretization of the controller. With 'tustin' (the form `cdm export` writes) the sampled loop is
        also checked on the drive as built (``sampled_actual``, JSON ``discrete.actual``): zero-order hold,
        damping, torque lag, the measurement delay with its fraction of a sample, the computation delay.
    computation_delay : int, optional
        Samples from the measurement to the command's application, for ``discrete.actual``;
        default the spec's ``sampling.computation_delay``, else 1.

    Returns
    -------
    DesignReport
        ``to_dict()`` is the JSON of ``cdm design``; ``all_met`` is False where the command exits 1.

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

    loaded, _ = _design_spec(spec)
    sample_time, checked_method = _sampling(sample_time, method)
    result, reachable = design_of(loaded)
    target, requirements = loaded.to_target(), loaded.to_requirements()
    output = target.output if target else "load"
    assessment = assess_design(result, target, requirements, reachable)
    sampled = None
    if sample_time is not None:
        from ..core.drive.discrete import sample_design

        sampled = sample_design(result, sample_time, checked_method, requirements, output)
    sampled_actual = _sampled_actual(loaded, result, sample_time, method, computation_delay, requirements, output)
    drive = _on_drive_as_built(loaded, result, assessment, output)
    verdict = _design_verdict(assessment, sampled, drive, sampled_actual)
    return DesignReport(loaded, result, assessment, sampled, drive, sampled_actual, *verdict)


def _sampling(sample_time: Any, method: str) -> tuple[float | None, Method]:
    """(the sample time: None or a positive number, the method), checked."""
    if method not in ("tustin", "zoh"):
        raise SpecError(f"method {method!r}: expected 'tustin' or 'zoh'")
    checked = None if sample_time is None else _positive(sample_time, "the sample time")
    return checked, cast("Method", method)


def _on_drive_as_built(loaded: DesignSpec, result: TwoMassDesign, assessment: Assessment, output: str) -> Any:
    """The design on the spec's drive as built and its load step (core.drive.as_built_response.DriveAssessment)."""
    from ..core.drive.as_built_loop import SpeedController
    from ..core.drive.as_built_response import assess_drive

    controller = SpeedController.from_gains(result.physical_gains)
    requirements, load_torque = loaded.to_requirements(), loaded.disturbance.load_torque
    stable = assessment.margins.stable
    return assess_drive(
        loaded.to_drive(), controller, load_torque, stable, requirements, output, loaded.actuator.torque_max
    )


# -- cdm sweep-q ------------------------------------------------------------------------
_SWEEP_LABELS = {
    "q": "inertia ratio q = Jm/(Jm+Jl)",
    "Jm": "motor inertia Jm [kg m^2]",
    "Jl": "load inertia Jl [kg m^2]",
    "Ks": "shaft stiffness Ks [N m/rad]",
}


def sweep_columns_with_disturbance(
    result: SweepResult,
    parameter: str | None,
    load_torque: float,
    drive: DrivePlant | None = None,
    as_built: dict[int, AsBuiltRow] | None = None,
) -> dict[str, Any]:
    """The columns of a sweep (or of one streamed block of it), the load-torque step peak included;
    with a drive as built (a spec with damping, friction, torque lag or delay) each design on it too
    (`as_built`: those rows when already computed)."""
    from ..core.drive.sweep import load_step_peaks
    from ..report.drive import as_built_sweep_columns, disturbance_columns
    from ..report.serialize import sweep_columns

    columns = sweep_columns(result, parameter)
    peaks = load_step_peaks(result)
    columns.update(disturbance_columns(result, peaks, parameter, load_torque))
    if drive is not None and not drive.ideal:
        rows = _sweep_as_built(result, drive, load_torque) if as_built is None else as_built
        columns.update(as_built_sweep_columns(rows, result.q_values.size, parameter is None))
    return columns


def _sweep_as_built(result: SweepResult, drive: DrivePlant, load_torque: float) -> dict[int, AsBuiltRow]:
    """{row: AsBuiltRow} of each feasible design of the sweep on its plant with the drive's losses, lag and delay."""
    import numpy as np

    from ..core.drive.as_built_loop import SpeedController
    from ..core.drive.as_built_rows import as_built_rows
    from ..core.drive.twomass import MipdGains

    size = result.q_values.size
    fields = {
        name: np.broadcast_to(np.asarray(getattr(result.plants, name), dtype=float), (size,))
        for name in ("Jm", "Jl", "Ks")
    }
    rows = [int(k) for k in np.nonzero(result.feasible)[0]]
    plants = [
        dataclasses.replace(drive, Jm=float(fields["Jm"][k]), Jl=float(fields["Jl"][k]), Ks=float(fields["Ks"][k]))
        for k in rows
    ]
    gains = result.physical_gains
    controllers = [
        SpeedController.from_gains(
            MipdGains(*(float(np.broadcast_to(getattr(gains, n), (size,))[k]) for n in ("Kp", "Ki", "Kd", "Td")))
        )
        for k in rows
    ]
    return dict(zip(rows, as_built_rows(plants, controllers, load_torque))) if rows else {}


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
    checks : core.drive.sweep_checks.SweepChecks
        The spec's target and requirements on every row, ideal and on the drive as built.
    verdict : SweepVerdict
        Which rows meet the spec: of the whole sweep, or (sweep_q_blocks) of the rows up to the
        end of this block.
    """

    result: SweepResult
    parameter: str | None
    points: int
    load_torque: float = 1.0  # N m, for the load-step peak column of a physical sweep
    drive: DrivePlant | None = None  # the spec's drive as built (its losses, lag and delay), if any
    checks: SweepChecks | None = None  # the spec's target and requirements on each row (core.drive.sweep_checks)
    verdict: SweepVerdict | None = None  # which rows meet the spec; of the whole sweep, or of a block
    as_built: dict[int, AsBuiltRow] | None = None  # the designs on their drives as built, by row
    target: Target | None = None  # the spec's, checked on the rows
    requirements: Requirements | None = None

    @property
    def degenerate_count(self) -> int:
        """The rows with a degenerate design (PM < 1 deg, Ms or Mt > 100): such a sweep is not usable as it stands."""
        import numpy as np

        return int(np.count_nonzero(self.result.degenerate))

    @property
    def all_met(self) -> bool:
        """Every row meets the spec (SweepVerdict.all_met): where the command exits 0."""
        return self.verdict is None or self.verdict.all_met

    @property
    def label(self) -> str:
        """What was swept, with its unit, for axes."""
        return _SWEEP_LABELS[self.parameter or "q"]

    def meta(self) -> dict[str, Any]:
        """The fields of the JSON before its rows."""
        from ..report.serialize import sweep_spec_to_dict

        r = self.result
        return {
            "gamma": list(r.gamma),
            "q_bound": r.q_bound,
            "tau_min": r.tau_min,
            "tau_max": r.tau_max,
            "parameter": self.parameter or "q",
            "points": self.points,
            **sweep_spec_to_dict(self.target, self.requirements),
        }

    def columns(self) -> dict[str, Any]:
        """The ordered columns of the sweep (arrays), as in its CSV."""
        from ..report.serialize import sweep_check_columns

        columns = sweep_columns_with_disturbance(
            self.result, self.parameter, self.load_torque, self.drive, self.as_built
        )
        if self.checks is not None:
            columns.update(sweep_check_columns(self.checks))
        return columns

    def tail(self) -> dict[str, Any]:
        """The fields of the JSON after its rows: ``summary`` (SweepVerdict) and ``all_met``."""
        from ..report.serialize import sweep_verdict_to_dict

        return {
            "summary": None if self.verdict is None else sweep_verdict_to_dict(self.verdict),
            "all_met": self.all_met,
        }

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm sweep-q -f json``: the meta fields, ``rows``, ``summary`` and ``all_met``."""
        import json

        from ..report.encode import sweep_to_json

        data: dict[str, Any] = json.loads(sweep_to_json(self.meta(), self.columns(), self.tail()))
        return data

    def to_control(self) -> list[dict[str, TransferFunction] | None]:
        """One mapping per plant with the keys of `DesignReport.to_control`, None where infeasible."""
        import numpy as np

        from ..core.drive.twomass import MipdGains, TwoMassPlant

        r = self.result
        shape = r.q_values.shape
        fields = {name: np.broadcast_to(getattr(r.plants, name), shape) for name in ("Jm", "Jl", "Ks")}
        gains = {name: getattr(r.physical_gains, name) for name in ("Kp", "Ki", "Kd", "Td")}
        systems: list[dict[str, Any] | None] = []
        for k in range(shape[0]):
            if not r.feasible[k]:
                systems.append(None)
                continue
            plant = TwoMassPlant(Jm=float(fields["Jm"][k]), Jl=float(fields["Jl"][k]), Ks=float(fields["Ks"][k]))
            systems.append(_two_mass_systems(plant, MipdGains(**{n: float(v[k]) for n, v in gains.items()})))
        return systems


def _ratios(gamma: Any) -> list[float] | None:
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

    plants: TwoMassPlant[Elementwise]
    ratios: list[float]
    parameter: str | None
    points: int
    load_torque: float
    drive: DrivePlant | None = None
    target: Target | None = None
    requirements: Requirements | None = None

    def report(self, result: SweepResult, offset: int = 0) -> SweepReport:
        """The report of the sweep, or of the block of it whose first row is row `offset`: its rows
        checked against the spec's target and requirements, ideal and on the drive as built."""
        import numpy as np

        from ..core.drive.assessment import Requirements
        from ..core.drive.sweep_checks import sweep_checks, sweep_verdict

        drive = self.drive if self.drive is not None and not self.drive.ideal else None
        as_built = None if drive is None else _sweep_as_built(result, drive, self.load_torque)
        requirements = self.requirements or Requirements()
        checks = sweep_checks(result, self.target, requirements, as_built)
        stated = self.target is not None or requirements.stated
        x = np.broadcast_to(
            getattr(result.plants, self.parameter) if self.parameter else result.q_values, result.q_values.shape
        )
        verdict = sweep_verdict(result, checks, x, stated, as_built, offset)
        return SweepReport(
            result,
            self.parameter,
            self.points,
            self.load_torque,
            self.drive,
            checks,
            verdict,
            as_built,
            self.target,
            self.requirements,
        )


def _sweep_plan(
    spec: SpecSource | None,
    param: str | None,
    bounds: Sequence[float] | None,
    points: int,
    gamma: Sequence[float] | None,
    log: bool,
) -> _SweepPlan:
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
        family_of_q: TwoMassPlant[Elementwise] = TwoMassPlant.from_q(spacing(low, high, points))
        return _SweepPlan(family_of_q, ratios or list(NOMINAL_GAMMA), None, points, 1.0)
    loaded, label = _design_spec(spec)

    loaded.refuse(("actuator.torque_max",), "cdm sweep-q", "it simulates no torque limit")
    if param is None or bounds is None:
        raise SpecError("with a spec, give param (the plant field to sweep) and bounds")
    low, high = _pair(bounds, "bounds")
    if not (0.0 < low < float("inf") and 0.0 < high < float("inf")):
        raise SpecError(f"bounds must be positive and finite, got {low} and {high}")
    if loaded.controller != "m-ipd" or loaded.free:
        free = " with free " + ", ".join(loaded.free) if loaded.free else ""
        raise SpecError(f"{label}: sweep-q maps the nominal m-IPD design; this spec asks for {loaded.controller}{free}")
    with _argument("param", param):
        family = loaded.plant.family(param, spacing(low, high, points))
    if param == "Ks":
        # q does not depend on Ks, so the family's q would be one scalar and the sweep one
        # row; every field as an array keeps one row per plant.
        Jm, Jl, Ks = (np.broadcast_to(field, (points,)) for field in (family.Jm, family.Jl, family.Ks))
        family = TwoMassPlant(Jm=Jm, Jl=Jl, Ks=Ks)
    return _SweepPlan(
        family,
        ratios or loaded.ratios,
        None if param == "q" else param,
        points,
        loaded.disturbance.load_torque,
        loaded.to_drive(),
        loaded.to_target(),
        loaded.to_requirements(),
    )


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
        f"(tau_min, tau_max = {result.tau_min:.6g}, {result.tau_max:.6g}) and 1 - q above 1e-12"
    )


def sweep_q(
    spec: SpecSource | None = None,
    *,
    param: str | None = None,
    bounds: Sequence[float] | None = None,
    points: int = 200,
    gamma: Sequence[float] | None = None,
    log: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> SweepReport:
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
        ``feasible`` false and null values below the bound of (34), the spec's target and
        requirements checked on each row (``met``), and ``summary`` (`verdict`): the rows that
        meet the spec; ``all_met`` is False where the command exits 1.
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


def sweep_q_blocks(
    spec: SpecSource | None = None,
    *,
    param: str | None = None,
    bounds: Sequence[float] | None = None,
    points: int = 200,
    gamma: Sequence[float] | None = None,
    log: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> Iterator[SweepReport]:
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
    return _reports(plan, sweep_blocks(plan.plants, plan.ratios, progress, block=BLOCK))


def _reports(plan: _SweepPlan, results: Iterator[SweepResult]) -> Iterator[SweepReport]:
    """The report of each block of the sweep, its verdict that of the rows so far: the last block's
    is the whole sweep's."""
    offset, verdict = 0, None
    for result in results:
        report = plan.report(result, offset)
        block = report.verdict
        verdict = block if verdict is None or block is None else verdict.then(block)
        offset += result.q_values.size
        yield dataclasses.replace(report, verdict=verdict)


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

    spec: DesignSpec
    tuned: TuneResult
    nominal: tuple[TwoMassDesign, Assessment] | None
    overshoot_max_pct: float
    rise_time_max_s: float | None
    limits: Any = None  # core.drive.tune.Limits of the fastest objective
    nominal_actual: Any = None  # the nominal design's margins on the drive as built (core.numerics.margins.Margins)
    sampled: SampledDesign | None = None  # the tuned controller sampled, checked as `cdm design --sample-time` does
    sampled_actual: SampledAsBuilt | None = None  # and sampled on the drive as built (Tustin), as in DesignReport

    @property
    def design(self) -> TwoMassDesign:
        return self.tuned.design

    @property
    def all_met(self) -> bool:
        """Stable (ideal and as built), not degenerate, the spec's target and requirements met."""
        return self.verdict[0]

    @property
    def verdict(self) -> tuple[bool, tuple[str, ...]]:
        """(all_met, warnings) of the tuned design, as `cdm design` judges a design (its sampled loops too)."""
        return _design_verdict(self.tuned.assessment, self.sampled, self.tuned.drive, self.sampled_actual)

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm tune -f json``: the design report (with ``actual`` on a drive as built and
        ``disturbance``), ``comparison`` and ``search``."""
        from ..report.drive import add_drive_to_dict
        from ..report.serialize import tune_to_dict

        limits = self.limits
        search = {
            "overshoot_max_pct": self.overshoot_max_pct,
            "rise_time_max_s": self.rise_time_max_s,
            "phase_margin_min_deg": None if limits is None else limits.phase_margin_min_deg,
            "ms_max": None if limits is None else limits.ms_max,
        }
        conditions = _conditions(self.tuned.design), self.nominal and _conditions(self.nominal[0])
        data = tune_to_dict(self.spec.name, self.tuned, self.nominal, search, *conditions, self.nominal_actual)
        if self.sampled is not None:
            from ..report.serialize import sampled_to_dict

            data["discrete"] = sampled_to_dict(self.sampled)
        if self.sampled_actual is not None:
            from ..report.drive import sampled_actual_to_dict

            data["discrete"]["actual"] = sampled_actual_to_dict(
                *self.sampled_actual, sampled_as_built_met(self.sampled_actual)
            )
        add_drive_to_dict(data, self.spec, self.tuned.drive)
        all_met, warnings = self.verdict
        data["all_met"], data["warnings"] = all_met, list(warnings) + list(self.tuned.warnings)
        return _json_data(data)

    def curves(self) -> tuple[DesignCurves, DriveCurves]:
        """Samples for the figures of the tuned design (``-f html``): the ideal loop's and those of the
        drive as built beside it, which the search judges where the spec has damping, friction, a
        torque lag or a delay (as `DesignReport.curves`)."""
        drive = self.tuned.drive
        assert drive is not None  # tune assesses the tuned design on the drive, ideal or as built
        return _figure_curves(
            self.tuned.design,
            self.tuned.assessment,
            drive.plant,
            drive.load_torque,
            drive.actual,
            drive.disturbance,
            drive.simulable,
        )

    def to_control(self) -> dict[str, TransferFunction]:
        """The tuned design's transfer functions, keyed as in `DesignReport.to_control`."""
        return _two_mass_systems(self.tuned.design.plant, self.tuned.design.physical_gains)


def _tune_limit(value: float | None, name: str) -> float | None:
    return None if value is None else _positive(value, name)


def tune(
    spec: SpecSource,
    *,
    objective: str = "phase-margin",
    overshoot_max_pct: float | None = None,
    rise_time_max_s: float | None = None,
    free: str | Sequence[str] | None = None,
    phase_margin_min_deg: float | None = None,
    ms_max: float | None = None,
    sample_time: float | None = None,
    method: str = "tustin",
    computation_delay: int | None = None,
) -> TuneReport:
    """The most robust (or fastest) m-IPD design with gamma_4 (and gamma_3) free (``cdm tune``).

    Where the spec has shaft damping, load friction, a torque lag or a delay, the objective
    and every constraint are evaluated on the drive as built, and the report carries its
    ``actual`` figures and the load-step ``disturbance``, as ``cdm design`` does.

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or DesignSpec
        An m-IPD design spec; its assigned ratios are kept.
    objective : {'phase-margin', 'ms', 'fastest'}
        Maximize the phase margin, minimize Ms, or minimize the load speed's 2 % settling
        time subject to `phase_margin_min_deg` and `ms_max`.
    overshoot_max_pct : float, optional
        Largest overshoot of the load and the drive speed, %; default 2, or for
        ``fastest`` the spec's ``requirements.overshoot_max_pct`` where given.
    rise_time_max_s : float, optional
        Largest rise time of the load speed, s.
    free : {'gamma4', ('gamma3', 'gamma4')}, optional
        The ratios set by the search; default the spec's ``free``, else gamma4.
    phase_margin_min_deg, ms_max : float, optional
        Limits of the ``fastest`` objective (default the spec's requirements where given).
    sample_time, method, computation_delay : optional
        Also sample the tuned controller and check it exactly as `design` does (``discrete``, and
        ``discrete.actual`` on the drive as built for Tustin); the verdict includes those loops.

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
    from ..core.drive.tune import tune_free_gamma3_gamma4, tune_free_gamma4

    overshoot, rise, pm_min, ms_limit = _tune_arguments(
        objective, overshoot_max_pct, rise_time_max_s, phase_margin_min_deg, ms_max
    )
    checked_objective = cast("Objective", objective)  # one of the three: _tune_arguments checked it
    sample_time, checked_method = _sampling(sample_time, method)
    _check_computation_delay(sample_time, method, computation_delay)
    loaded, names, nominal_ratios = _tune_spec(spec, free)
    limits, overshoot = _fastest_limits(objective, pm_min, ms_limit, overshoot, loaded.to_requirements())
    plant = loaded.plant.to_plant()
    search = _search(loaded, plant, overshoot, rise, limits)
    if "gamma3" in names:
        result = tune_free_gamma3_gamma4(plant, nominal_ratios[:2], checked_objective, overshoot, rise, search=search)
    else:
        result = tune_free_gamma4(plant, nominal_ratios[:3], checked_objective, overshoot, rise, search=search)
    nominal = _nominal(plant, nominal_ratios)
    sampled = _tune_sampled(loaded, result.design, sample_time, checked_method, computation_delay)
    return TuneReport(loaded, result, nominal, overshoot, rise, limits, _nominal_actual(nominal, search), *sampled)


def _tune_sampled(
    loaded: DesignSpec, tuned: TwoMassDesign, sample_time: float | None, method: Method, computation_delay: int | None
) -> tuple[SampledDesign | None, SampledAsBuilt | None]:
    """The tuned controller sampled and checked as `design` checks a design: (sampled, sampled_actual)."""
    if sample_time is None:
        return None, None
    from ..core.drive.discrete import sample_design

    target, requirements = loaded.to_target(), loaded.to_requirements()
    output = target.output if target else "load"
    sampled = sample_design(tuned, sample_time, method, requirements, output)
    return sampled, _sampled_actual(loaded, tuned, sample_time, method, computation_delay, requirements, output)


def _tune_spec(spec: SpecSource, free: Any) -> tuple[DesignSpec, list[str], list[float]]:
    """(the m-IPD spec, the ratios tune sets, the nominal ratios: the spec's assigned ones, nominal beyond)."""
    from ..core.drive.families import DEFAULT_GAMMA, check_numeric_range

    loaded, label = _design_spec(spec)
    if loaded.controller != "m-ipd":
        raise SpecError(f"{label}: cdm tune works on the m-ipd controller with free ratios, not {loaded.controller}")
    names = _free_ratios(free, loaded)
    nominal_ratios = list(DEFAULT_GAMMA["m-ipd"])
    nominal_ratios[: len(loaded.ratios)] = loaded.ratios
    check_numeric_range(loaded.plant.to_plant(), nominal_ratios)
    return loaded, names, nominal_ratios


def _search(loaded: DesignSpec, plant: TwoMassPlant, overshoot: float, rise: float | None, limits: Any) -> Any:
    """What tune searches on and under (core.drive.tune.Search): the plant, the drive as built, the bounds."""
    from ..core.drive.tune import Limits, Search, SpecConstraints

    constraints = SpecConstraints(loaded.to_target(), loaded.to_requirements())
    drive, load_torque, torque_max = loaded.to_drive(), loaded.disturbance.load_torque, loaded.actuator.torque_max
    return Search(plant, overshoot, rise, constraints, drive, limits or Limits(), load_torque, torque_max)


def _tune_arguments(
    objective: str, overshoot: Any, rise_time_max_s: Any, phase_margin_min_deg: Any, ms_max: Any
) -> tuple[float | None, float | None, float | None, float | None]:
    """The arguments of `tune` that need no spec, checked: (overshoot bound, rise-time bound,
    phase-margin floor, Ms ceiling), each None where not given."""
    if objective not in ("phase-margin", "ms", "fastest"):
        raise SpecError(f"objective {objective!r}: expected 'phase-margin', 'ms' or 'fastest'")
    bound = None if overshoot is None else _real(overshoot)
    if overshoot is not None and (bound is None or not 0 <= bound < math.inf):
        raise SpecError(f"overshoot_max_pct must be a finite number >= 0, got {overshoot!r}")
    rise = None if rise_time_max_s is None else _positive(rise_time_max_s, "rise_time_max_s")
    pm_min, ms_limit = _tune_limit(phase_margin_min_deg, "phase_margin_min_deg"), _tune_limit(ms_max, "ms_max")
    if objective != "fastest" and (pm_min is not None or ms_limit is not None):
        raise SpecError(
            "phase_margin_min_deg and ms_max are the limits of the 'fastest' objective; "
            "for the others put them in the spec's requirements"
        )
    return None if bound is None else float(bound), rise, pm_min, ms_limit


def _fastest_limits(
    objective: str, pm_min: float | None, ms_limit: float | None, overshoot: float | None, requirements: Any
) -> tuple[Any, float]:
    """(the limits of the fastest objective or None, the overshoot bound): the arguments', else the
    spec's requirements; the overshoot bound 2 % where neither gives one."""
    from ..core.drive.tune import Limits

    limits = None
    if objective == "fastest":
        limits = Limits(
            pm_min if pm_min is not None else requirements.phase_margin_min_deg,
            ms_limit if ms_limit is not None else requirements.ms_max,
        )
        if overshoot is None:
            overshoot = requirements.overshoot_max_pct
    return limits, 2.0 if overshoot is None else float(overshoot)


def _nominal_actual(nominal: tuple[TwoMassDesign, Assessment] | None, search: Any) -> Any:
    """The nominal design's margins on the drive as built; None on the ideal plant or without a nominal design."""
    if nominal is None or not search.as_built:
        return None
    from ..core.drive.as_built_loop import SpeedController
    from ..core.drive.as_built_response import assess_actual

    return assess_actual(search.drive, SpeedController.from_gains(nominal[0].physical_gains), responses=False).margins


def _free_ratios(free: str | Sequence[str] | None, loaded: DesignSpec) -> list[str]:
    """The ratios tune searches: the argument's, else the spec's, else gamma_4 alone."""
    given = [f.strip() for f in free.split(",")] if isinstance(free, str) else (list(free) if free else None)
    names: list[str] = given or list(loaded.free) or ["gamma4"]
    if sorted(names) not in (["gamma4"], ["gamma3", "gamma4"]):
        raise SpecError(f"free {free!r}: give gamma4, or gamma3 and gamma4")
    return names


def _nominal(plant: TwoMassPlant, ratios: list[float]) -> tuple[TwoMassDesign, Assessment] | None:
    """The nominal m-IPD design beside the tuned one, and its assessment; None where it does not exist."""
    from ..core.drive.assessment import assess_design
    from ..core.drive.twomass import design_mipd
    from ..errors import InfeasibleDesign

    try:
        design = design_mipd(plant, ratios)
        return design, assess_design(design)
    except InfeasibleDesign:
        return None


# -- cdm vary --------------------------------------------------------------------------------
MAX_VARY_ROWS = 1_000_000  # grid rows (points ** parameters) or Monte-Carlo samples


@dataclass(frozen=True)
class VarySetup:
    """A checked ``cdm vary`` of a design spec, before any row is computed.

    Attributes
    ----------
    spec : DesignSpec
        The validated spec.
    design : TwoMassDesign
        The controller, designed for the nominal plant and held fixed.
    plan : core.drive.vary.VaryPlan
        What every block depends on (picklable: ship it to other processes or machines);
        ``core.drive.vary.vary_block(plan, b)`` computes block b, b = 0 .. plan.blocks - 1.
    """

    spec: DesignSpec
    design: TwoMassDesign
    plan: VaryPlan

    def block(self, index: int, progress: Callable[[int, int], None] | None = None) -> list[VaryRow]:
        """The rows (core.drive.vary.VaryRow) of block `index`: a pure function of the plan and the index."""
        from ..core.drive.vary import vary_block

        return vary_block(self.plan, index, progress)

    def meta(self) -> dict[str, Any]:
        """The fields of the JSON beside its rows."""
        from ..report.drive import vary_meta

        return vary_meta(self)


def _change_of(name: str, value: Any) -> ParameterChange:
    """One parameter's change: (low, high) relative changes, or ("normal", sigma)."""
    from ..core.drive.vary import ParameterChange

    if isinstance(value, (tuple, list)) and len(value) == 2 and value[0] == "normal":
        sigma = as_float(value[1]) if not isinstance(value[1], bool) else float("nan")
        if not 0.0 < sigma < float("inf"):
            raise SpecError(f"params {name}: the relative standard deviation must be positive, got {value[1]!r}")
        return ParameterChange(name, distribution="normal", sigma=sigma)
    low, high = _pair(value, f"params {name}")
    if not (-1.0 < low <= high < float("inf")):
        raise SpecError(f"params {name} ({low}, {high}): the changes must satisfy -1 < low <= high")
    return ParameterChange(name, low, high)


def _nominal_drive(loaded: DesignSpec) -> NominalDrive:
    from ..core.drive.vary import NominalDrive

    plant = loaded.plant
    losses = {
        "cs": plant.cs,
        "bl": plant.bl,
        "torque_lag_s": loaded.actuator.torque_lag_s,
        "delay_s": loaded.sensor.delay_s,
    }
    if plant.form == "normalized":
        assert plant.q is not None  # the normalized form is given by q
        return NominalDrive("normalized", {"q": plant.q, **losses})
    if plant.form == "measured":
        given = {
            k: getattr(plant, k)
            for k in ("Jm", "J", "omega_a", "omega_r", "f_a_hz", "f_r_hz")
            if getattr(plant, k) is not None
        }
        return NominalDrive("measured", {**given, **losses})
    # _one_form: the physical form gives all three
    assert plant.Jm is not None and plant.Jl is not None and plant.Ks is not None
    return NominalDrive("physical", {"Jm": plant.Jm, "Jl": plant.Jl, "Ks": plant.Ks, **losses})


def _check_changes(nominal: NominalDrive, changes: list[ParameterChange], argument: str = "param") -> None:
    """SpecError, naming the parameter, for a field this spec does not have or cannot move."""
    from ..core.drive.vary import DERIVED_FIELDS, LOSS_FIELDS

    names = [c.name for c in changes]
    if len(set(names)) != len(names):
        raise SpecError(f"params: each parameter once, got {', '.join(names)}")
    mechanics = [k for k in nominal.values if k not in LOSS_FIELDS]
    measured = nominal.form == "measured"
    if measured and any(n in DERIVED_FIELDS for n in names) and any(n in mechanics and n != "Jm" for n in names):
        raise SpecError(
            "params: Jl and Ks of a measured spec are derived from its resonances; vary them or "
            "J, omega_a, omega_r (f_a_hz, f_r_hz), not both"
        )
    fields = mechanics + (list(DERIVED_FIELDS) if measured else [])
    for change in changes:
        if change.name in LOSS_FIELDS:
            if nominal.values[change.name] == 0:
                with _argument(argument, change.name):
                    raise SpecError(
                        "its nominal value is 0, so relative changes cannot move it; "
                        "give it a non-zero value in the spec"
                    )
        elif change.name not in fields:
            with _argument(argument, change.name):
                raise SpecError(
                    f"this spec's plant is given by {', '.join(fields)} "
                    f"(and the drive as built by {', '.join(LOSS_FIELDS)})"
                )


def _vary_changes(param: str | None, change: Sequence[float], params: Any | None) -> list[ParameterChange]:
    """The ParameterChange of each varied field, from `params` or from the older `param` and `change`."""
    if params is None:
        if param is None:
            raise SpecError("give param (with change) or params")
        low, high = _pair(change, "change")
        if not (-1.0 < low <= high < float("inf")):
            raise SpecError(f"change ({low}, {high}): the changes must satisfy -1 < low <= high")
        params = {param: (low, high)}
    elif param is not None:
        raise SpecError("give param (with change) or params, not both")
    if not hasattr(params, "items") or not params:
        raise SpecError(f"params {params!r}: expected a mapping of field names to (low, high) or ('normal', sigma)")
    return [_change_of(str(name), value) for name, value in params.items()]


def vary_plan(
    spec: SpecSource,
    param: str | None = None,
    *,
    change: Sequence[float] = (-0.2, 0.2),
    points: int = 5,
    params: Any | None = None,
    samples: int | None = None,
    seed: int = 0,
    sample_time: float | None = None,
    method: str = "tustin",
    computation_delay: int | None = None,
) -> VarySetup:
    """Check a ``cdm vary`` of a design spec and design its fixed controller; no row is computed.

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or DesignSpec
        The design spec; its design is the fixed controller.
    param : str, optional
        One field to vary over `change` (the older form of `params`).
    change : (float, float)
        With `param`: the smallest and largest relative change, -1 < low <= high.
    points : int
        Grid: values per parameter, evenly spaced, 1 to 10,000; the grid has points ** len(params) rows.
    params : mapping of str to (low, high) or ("normal", sigma), optional
        The fields to vary and how: relative changes from low to high (grid values, or uniform
        samples), or normal samples of relative standard deviation sigma (Monte-Carlo only).
        Any field of the drive: Jm, Jl, Ks (physical spec), q (normalized), Jm or J, omega_a,
        omega_r or f_a_hz, f_r_hz (measured), and cs, bl, torque_lag_s, delay_s of every form.
    samples : int, optional
        Monte-Carlo: this many random drives (1 to 1,000,000) instead of a grid.
    seed : int
        The Monte-Carlo seed (core.drive.vary.monte_carlo_changes: block b draws from
        SeedSequence(seed, spawn_key=(b,))).
    sample_time : float, optional
        Also run the sampled controller on each drive as built, as ``cdm design --sample-time``
        checks it (JSON ``discrete.actual``): the Tustin controller `cdm export` writes, zero-order
        hold, damping, torque lag, the measurement delay with its fraction of a sample and the
        computation delay; its figures (``sampled_`` columns) count in the verdict.
    method : {'tustin'}
        The discretization of the sampled rows: Tustin, the form `cdm export` writes ('zoh' is refused).
    computation_delay : int, optional
        With `sample_time`: samples from the measurement to the command's application; default
        the spec's ``sampling.computation_delay``, else 1.

    Returns
    -------
    VarySetup
        ``.plan`` (picklable) and ``.block(b)``: the rows of block b, b < ``plan.blocks``.

    Raises
    ------
    SpecError
        A bad spec or argument, or a field the spec's drive does not have.
    InfeasibleDesign
        The nominal plant has no design.

    References
    ----------
    Paper 000 [000]_, Fig. 13: the m-IPD controller (15)-(18) held while the plant varies.

    Examples
    --------
    >>> from cdm_cli import vary_plan
    >>> setup = vary_plan({"plant": {"q": 0.6}}, params={"q": (-0.1, 0.1)}, samples=2500, seed=3)
    >>> setup.plan.blocks, [len(setup.block(b)) for b in (0, 2)]
    (3, [1000, 500])
    """
    loaded, _ = _design_spec(spec)
    changes = _vary_changes(param, change, params)
    nominal = _nominal_drive(loaded)
    _check_changes(nominal, changes)
    points, samples, seed = _vary_counts(nominal, changes, points, samples, seed)
    sample_time = _vary_sampling(sample_time, method, computation_delay)
    result, _ = design_of(loaded)
    sampled = None if sample_time is None else _sampled_vary(loaded, result, sample_time, computation_delay)
    return VarySetup(loaded, result, _vary_plan_of(loaded, result, nominal, changes, (points, samples, seed), sampled))


def _vary_plan_of(
    loaded: DesignSpec,
    result: TwoMassDesign,
    nominal: NominalDrive,
    changes: list[ParameterChange],
    counts: tuple[int, int | None, int],
    sampled: SampledVary | None,
) -> VaryPlan:
    """core.drive.vary.VaryPlan of a checked request: the spec's load torque, requirements, target and
    torque limit; counts = (points, samples, seed)."""
    from ..core.drive.as_built_loop import SpeedController
    from ..core.drive.vary import VaryPlan

    target, (points, samples, seed) = loaded.to_target(), counts
    controller = SpeedController.from_gains(result.physical_gains)
    load_torque, output = loaded.disturbance.load_torque, target.output if target else "load"
    return VaryPlan(
        nominal,
        controller,
        tuple(changes),
        load_torque,
        loaded.to_requirements(),
        output,
        points,
        samples,
        seed,
        target=target,
        torque_max=loaded.actuator.torque_max,
        sampled=sampled,
    )


def _vary_sampling(sample_time: Any, method: str, computation_delay: int | None) -> float | None:
    """The sample time of vary's sampled rows, checked as design checks its own; Tustin only."""
    checked, _ = _sampling(sample_time, method)
    if checked is not None and method != "tustin":
        raise ArgumentError(
            "{method} zoh: the sampled rows of vary run the Tustin controller `cdm export` writes on each "
            "drive as built; give {method} tustin",
            "method",
        )
    _check_computation_delay(checked, method, computation_delay)
    return checked


def _sampled_vary(
    loaded: DesignSpec, result: TwoMassDesign, sample_time: float, computation_delay: int | None
) -> SampledVary:
    """core.drive.vary.SampledVary: the controller and computation delay of `sampled_as_built`. A sample
    time that `cdm design --sample-time` refuses on the nominal drive (more samples of delay than the
    sampled margins take exactly) is refused here too, exit 3; a varied drive beyond it is a row not met."""
    from ..core.drive.sampled_loop import loop_in_w
    from ..core.drive.vary import SampledVary
    from .sampled import sampled_controller, spec_computation_delay

    controller = sampled_controller(result, sample_time, None, "clamp", None)
    delay = spec_computation_delay(loaded, computation_delay)
    loop_in_w(loaded.to_drive(), controller, delay)  # InfeasibleDesign, as design says it
    return SampledVary(controller, delay)


def _vary_counts(
    nominal: NominalDrive, changes: list[ParameterChange], points: Any, samples: Any, seed: Any
) -> tuple[int, int | None, int]:
    """(points, samples, seed) checked: a grid within MAX_VARY_ROWS rows and uniform changes only, or
    a Monte-Carlo of at most MAX_VARY_ROWS samples; the seed a whole number >= 0."""
    points = _count(points, "points", MAX_VARY_POINTS)
    if samples is None:
        if any(c.distribution == "normal" for c in changes):
            raise SpecError("a normal distribution needs samples (Monte-Carlo); a grid takes (low, high)")
        if points ** len(changes) > MAX_VARY_ROWS:
            raise SpecError(
                f"the grid has {points}^{len(changes)} = {points ** len(changes):,} rows, more than "
                f"{MAX_VARY_ROWS:,}; give fewer points or use samples"
            )
        _check_grid_corners(nominal, changes)
    else:
        samples = _count(samples, "samples", MAX_VARY_ROWS)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SpecError(f"seed must be a whole number >= 0, got {seed!r}")
    return points, samples, seed


def _check_grid_corners(nominal: NominalDrive, changes: list[ParameterChange]) -> None:
    """A grid whose corners make no drive (q outside (0, 1), w_a at or above w_r) is refused before any work."""
    import itertools

    for corner in itertools.product(*[(c.low, c.high) for c in changes]):
        try:
            nominal.drive({c.name: 1.0 + x for c, x in zip(changes, corner)})
        except ValueError as why:
            shown = ", ".join(f"{c.name} {100 * x:+.4g} %" for c, x in zip(changes, corner))
            raise SpecError(f"the change would take the drive outside its range at {shown}: {why}") from None


def vary_blocks(
    spec: SpecSource,
    param: str | None = None,
    *,
    change: Sequence[float] = (-0.2, 0.2),
    points: int = 5,
    params: Any | None = None,
    samples: int | None = None,
    seed: int = 0,
    sample_time: float | None = None,
    method: str = "tustin",
    computation_delay: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Iterator[list[VaryRow]]:
    """`vary` block by block, for runs too long to hold: checked when called, then one list of
    core.drive.vary.VaryRow per block of core.drive.vary.MONTE_CARLO_BLOCK rows, in order.

    Each block is ``core.drive.vary.vary_block(setup.plan, b)`` with setup = ``vary_plan(...)``: a pure
    function of the spec, the seed and b, so that blocks computed elsewhere (docs/robustness.md: on
    Dask) give the same rows, bit for bit.

    Parameters
    ----------
    spec, param, change, points, params, samples, seed, sample_time, method, computation_delay
        As for `vary_plan`.
    progress : callable, optional
        Called as ``progress(done, total)``, counting rows over the whole run.

    Returns
    -------
    iterator of list of core.drive.vary.VaryRow
        The blocks in order; only the block being consumed is held.

    Raises
    ------
    SpecError, InfeasibleDesign
        As for `vary_plan`, when called, before any block is computed.

    References
    ----------
    Paper 000 [000]_, Fig. 13.

    Examples
    --------
    >>> from cdm_cli import vary_blocks
    >>> blocks = vary_blocks({"plant": {"q": 0.6}}, params={"q": (-0.1, 0.1)}, samples=3, seed=3)
    >>> [[row.met for row in block] for block in blocks]
    [[True, True, True]]
    """
    grid: dict[str, Any] = {"change": change, "points": points, "params": params, "samples": samples, "seed": seed}
    sampling: dict[str, Any] = {"sample_time": sample_time, "method": method, "computation_delay": computation_delay}
    setup = vary_plan(spec, param, **grid, **sampling)
    return _blocks(setup, progress)


def _blocks(setup: VarySetup, progress: Callable[[int, int], None] | None) -> Iterator[list[VaryRow]]:
    plan = setup.plan
    for b in range(plan.blocks):
        rows = setup.block(b)
        if progress:
            progress(min((b + 1) * plan.block_size, plan.rows), plan.rows)
        yield rows


@dataclass(frozen=True)
class VaryReport:
    """A fixed controller on varied drives, as ``cdm vary`` reports it (Fig. 13, and the drive as built).

    Attributes
    ----------
    setup : VarySetup
        The plan of the run, with the spec and the fixed controller (``spec``, ``design``).
    rows : tuple of core.drive.vary.VaryRow
        One per drive: its plant, the ideal, the as-built (and sampled) figures, the checks, met and failed.
    summary : core.drive.vary.VarySummary
        Worst case per figure and loop, with the row that gives it; the share that meets the spec.
    """

    setup: VarySetup
    rows: tuple[VaryRow, ...]
    summary: VarySummary

    @property
    def spec(self) -> DesignSpec:
        return self.setup.spec

    @property
    def design(self) -> TwoMassDesign:
        return self.setup.design

    @property
    def parameter(self) -> str:
        """The first varied field."""
        return self.setup.plan.parameters[0].name

    @property
    def all_met(self) -> bool:
        """Every row's ideal and as-built loop stable, not degenerate, and meeting the requirements."""
        return self.summary.met == self.summary.rows

    @property
    def variations(self) -> tuple[Variation, ...]:
        """The ideal loops of the rows (core.drive.vary.Variation, built in the nominal plant's time)."""
        from ..core.drive.twomass import TwoMassPlant
        from ..core.drive.vary import vary_plants

        plants = [
            TwoMassPlant(r.plant.Jm, r.plant.Jl, r.plant.Ks)
            if self.design.plant.normalized is False
            else TwoMassPlant.from_q(r.plant.Jm / (r.plant.Jm + r.plant.Jl))
            for r in self.rows
            if r.plant
        ]
        changes = [r.changes[0] for r in self.rows if r.plant]
        return tuple(vary_plants(self.design, plants, changes))

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm vary -f json``: the meta fields, ``rows`` and ``summary``."""
        from ..report.drive import vary_row_to_dict, vary_summary_to_dict

        names = [p.name for p in self.setup.plan.parameters]
        normalized = self.design.plant.normalized
        return _json_data(
            {
                **self.setup.meta(),
                "rows": [vary_row_to_dict(r, names, normalized, self.setup.plan) for r in self.rows],
                "summary": vary_summary_to_dict(self.summary, names),
                "all_met": self.all_met,
            }
        )

    def to_control(self) -> list[dict[str, TransferFunction]]:
        """One mapping per row with a drive, keyed as in `DesignReport.to_control`: the varied ideal
        plant with the nominal physical gains, in the plant's units."""
        return [_two_mass_systems(v.plant, self.design.physical_gains) for v in self.variations]


def vary(
    spec: SpecSource,
    param: str | None = None,
    *,
    change: Sequence[float] = (-0.2, 0.2),
    points: int = 5,
    params: Any | None = None,
    samples: int | None = None,
    seed: int = 0,
    sample_time: float | None = None,
    method: str = "tustin",
    computation_delay: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> VaryReport:
    """Hold the nominal controller and vary the drive (``cdm vary``): a grid or Monte-Carlo.

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or DesignSpec
        The design spec; its design is the fixed controller.
    param, change, points, params, samples, seed
        As for `vary_plan`: one field over `change`, or several by `params`, on a grid of `points`
        values each, or `samples` random drives from `seed`.
    sample_time, method, computation_delay
        As for `vary_plan`: also the sampled controller on each drive as built.
    progress : callable, optional
        Called as ``progress(done, total)`` as the rows are computed.

    Returns
    -------
    VaryReport
        ``to_dict()`` is the JSON of ``cdm vary``; each row holds the ideal plant's figures and
        the drive as built's (margins with the exact delay, step metrics, load step); `summary`
        the worst cases and the share of rows that meet the spec; ``all_met`` is False where the
        command exits 1.

    Raises
    ------
    SpecError
        A bad spec or argument, a field the spec's drive does not have, or a change that takes
        the drive outside its range (q outside (0, 1)).
    InfeasibleDesign
        The nominal plant has no design.

    References
    ----------
    Paper 000 [000]_, Fig. 13: the m-IPD controller (15)-(18) held while q varies.

    Examples
    --------
    >>> from cdm_cli import vary
    >>> rows = vary({"plant": {"q": 0.6}}, "q", change=(-0.2, 0.2), points=3).to_dict()["rows"]
    >>> [(round(r["q"], 2), r["ideal_stable"]) for r in rows]
    [(0.48, True), (0.6, True), (0.72, True)]
    """
    from ..core.drive.vary import SummaryBuilder

    grid: dict[str, Any] = {"change": change, "points": points, "params": params, "samples": samples, "seed": seed}
    sampling: dict[str, Any] = {"sample_time": sample_time, "method": method, "computation_delay": computation_delay}
    setup = vary_plan(spec, param, **grid, **sampling)
    summary = SummaryBuilder(setup.plan.sampled is not None)
    rows: list[VaryRow] = []
    for block in _blocks(setup, progress):
        summary.add(block)
        rows.extend(block)
    return VaryReport(setup, tuple(rows), summary.result())


def _plain_row(row: dict[str, Any]) -> dict[str, Any]:
    """_json_data of one flat row, faster: floats (numpy's too) as Python floats, NaN and inf as None;
    any other value but text, whole numbers, truth values and None goes through _json_data."""
    out: dict[str, Any] = {}
    for key, value in row.items():
        if value is None or isinstance(value, (bool, str)) or type(value) is int:
            out[key] = value
        elif isinstance(value, float):
            out[key] = float(value) if math.isfinite(value) else None
        else:
            out[key] = _json_data(value)
    return out


class VaryRun:
    """`cdm vary` streamed: the rows as plain data block by block, the summary accumulated as they
    pass (none of them kept), and per row the phase margin and Ms of both loops for the picture.

    ``row_blocks()`` may be consumed once; ``summary`` and ``all_met`` are final after that."""

    def __init__(self, setup: VarySetup, progress: Callable[[int, int], None] | None = None, keep_points: bool = True):
        from ..core.drive.vary import SummaryBuilder

        self.setup = setup
        self._progress = progress
        self._builder = SummaryBuilder(setup.plan.sampled is not None)
        self.points: dict[str, list[Any]] = {"ideal": [], "as_built": [], "sampled": [], "change": []}
        self._keep_points = keep_points  # False: no picture, so no (Ms, PM) per row held
        self._loops = ("ideal", "as_built", "sampled") if setup.plan.sampled is not None else ("ideal", "as_built")
        self.first_failures: list[str] = []  # the first five rows that fail, described

    def meta(self) -> dict[str, Any]:
        return self.setup.meta()

    def row_blocks(self) -> Iterator[list[dict[str, Any]]]:
        from ..core.drive.vary import metric_value
        from ..report.drive import vary_row_to_dict
        from ..report.encode import change_percent, signed_change

        names = [p.name for p in self.setup.plan.parameters]
        normalized = self.setup.design.plant.normalized
        for block in _blocks(self.setup, self._progress):
            self._builder.add(block)
            for row in block:
                for loop in self._loops if self._keep_points else ():
                    figures = getattr(row, loop)
                    self.points[loop].append((metric_value(figures, "ms"), metric_value(figures, "phase_margin_deg")))
                if self._keep_points:
                    self.points["change"].append(row.changes[0])
                if not row.met and len(self.first_failures) < 5:
                    shown = ", ".join(f"{n} {signed_change(change_percent(c))} %" for n, c in zip(names, row.changes))
                    self.first_failures.append(f"{shown}: {'; '.join(row.failed)}")
            yield [_plain_row(vary_row_to_dict(row, names, normalized, self.setup.plan)) for row in block]

    @property
    def summary(self) -> VarySummary:
        """core.drive.vary.VarySummary of the rows consumed so far."""
        return self._builder.result()

    @property
    def all_met(self) -> bool:
        s = self.summary
        return s.met == s.rows

    def summary_dict(self) -> dict[str, Any]:
        from ..report.drive import vary_summary_to_dict

        return _json_data(vary_summary_to_dict(self.summary, [p.name for p in self.setup.plan.parameters]))
