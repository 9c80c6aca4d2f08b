"""The Python API of cdm: one function per command, each returning a frozen report.

Every function makes the same calls as its command, so ``report.to_dict()`` is
exactly what ``cdm COMMAND ... --format json`` prints (parsed), and
``report.to_control()`` gives the loop as python-control ``TransferFunction``
objects. numpy, pydantic and python-control are imported inside the functions
that need them, so that ``import cdm_cli`` costs the command line's start-up
nothing.

Units: a physical spec (Jm, Jl, Ks) gives times in s and frequencies in rad/s;
a normalized one (q alone) is in the normalized time t* = w_a t of (13), where
w_a = 1. Polynomial coefficients are listed highest power first, ratio lists
gamma_1 first.

Errors: every function raises `cdm_cli.errors.CdmError` subclasses only, for a
bad spec or argument `SpecError`, for a request without a design
`InfeasibleDesign`, and `VerificationError` for a failed internal check.

References
----------
.. [000] Paper 000, "Control of Transient Response via Polynomial
   Method": the two-mass drive (9)-(14), the m-IPD design (15)-(34), the loop
   L (35) and T (36)-(37).
.. [001] Paper 001, "Controller Design for Time Domain
   Specifications": the two-parameter configuration and P = Ac Ap + Bc Bp (1),
   the reference response (8) and the Diophantine equation (9).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from numbers import Integral, Real
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Optional, Union

from .errors import ArgumentError, SpecError
from .numerals import as_float

if TYPE_CHECKING:  # pragma: no cover - for type checkers only; the imports are heavy
    from control import TransferFunction

    from .core.analysis import PolynomialAnalysis
    from .core.assessment import Assessment
    from .core.diophantine import SolveResult
    from .core.discrete import SampledDesign
    from .core.drive import DrivePlant
    from .core.identify import DriveFit
    from .core.loop import LoopAnalysis
    from .core.realloop import SpeedController
    from .core.realresponse import DriveAssessment
    from .core.search import Gamma1Result
    from .core.sensitivity import Sensitivities
    from .core.target import TargetPolynomial
    from .core.sweep import SweepResult
    from .core.tune import TuneResult
    from .core.twomass import MipdGains, TwoMassDesign, TwoMassPlant
    from .core.vary import Variation
    from .frf import FrequencyResponse
    from .spec import DesignSpec, LoopSpec, SpecText

__all__ = [
    "load_spec", "design", "sweep_q", "sweep_q_blocks", "tune", "vary", "vary_loop", "solve", "loop", "analyze",
    "target", "diagram", "responses", "gamma1_search", "sensitivity", "simulate", "identify", "reproduce",
    "DesignReport", "SweepReport", "TuneReport", "VaryReport", "LoopVaryReport", "SolveReport", "LoopReport",
    "AnalysisReport", "TargetReport", "DiagramReport", "ResponsesReport", "Gamma1Report", "SensitivityReport",
    "SimulationReport", "IdentifyReport", "ReproductionReport",
]

SpecSource = Union[str, "os.PathLike[str]", Mapping, "DesignSpec", "LoopSpec", "SpecText"]
_LOOP_PLANT_KEYS = ("num", "den", "zeros", "poles", "gain")
MAX_SWEEP_POINTS = 1_000_000  # as the command line: bounded before allocating
MAX_VARY_POINTS = 10_000
MAX_ORDER = 30  # the highest polynomial degree, as the command line
UNSETTLED_SHARE = 1e-3  # of the load-step peak: a larger leftover of the reference step is warned of


# -- loading ----------------------------------------------------------------------
def _is_yaml_text(text: str) -> bool:
    """A string is YAML text when it spans lines or holds a mapping; otherwise it is a path."""
    return "\n" in text or text.lstrip().startswith("{") or ": " in text


def _guess_kind(data: Mapping) -> str:
    controller, plant = data.get("controller"), data.get("plant")
    if isinstance(controller, Mapping) or (isinstance(plant, Mapping) and any(k in plant for k in _LOOP_PLANT_KEYS)):
        return "loop"
    return "design"


def _load(source: SpecSource, kind: Optional[str]) -> tuple[Any, str]:
    """(validated spec, the name errors use for it): the same reading and validation as the commands."""
    from .spec import (DesignSpec, LoopSpec, SpecText, check_loop_positions, parse_yaml, read_text, source_name,
                       validate)

    models = {"design": DesignSpec, "loop": LoopSpec}
    if kind is not None and kind not in models:
        raise SpecError(f"kind {kind!r}: expected 'design' or 'loop'")
    if isinstance(source, (DesignSpec, LoopSpec)):
        found = "design" if isinstance(source, DesignSpec) else "loop"
        if kind is not None and kind != found:
            raise SpecError(f"expected a {kind} spec, got a {found} spec")
        return source, source.name or f"<{found} spec>"
    if isinstance(source, Mapping):
        label, data, marks = "<dict>", dict(source), None
    elif isinstance(source, (str, os.PathLike, SpecText)):
        if isinstance(source, SpecText):
            label, text = source.name, source.text
        elif isinstance(source, str) and _is_yaml_text(source):
            label, text = "<string>", source
        else:
            label, text = source_name(source), read_text(source)  # <stdin> for -
        data, marks = parse_yaml(text, label)
    else:
        raise SpecError(f"expected a path, YAML text or a mapping, got {type(source).__name__}")
    model = models[kind or _guess_kind(data)]
    if marks is not None:
        if model is LoopSpec:
            check_loop_positions(data, marks, text, label)
        return validate(data, marks, model, label), label
    try:
        return validate(data, {}, model, label), label
    except SpecError as exc:
        # A mapping has no lines: drop the 1:1 that validate puts where no mark is known.
        raise SpecError(str(exc).replace(f"{label}:1:1: ", f"{label}: ")) from None


def load_spec(source: SpecSource, kind: Optional[str] = None) -> "DesignSpec | LoopSpec":
    r"""Read and validate a spec, as every command does with its SPEC argument.

    Parameters
    ----------
    source : str, os.PathLike, Mapping, DesignSpec, LoopSpec or SpecText
        A path to a YAML file; YAML text (a string that spans lines, starts with
        ``{`` or holds ``": "``; a `pathlib.Path` is always a path); or the
        parsed data as a mapping. A spec object is returned as it is. A
        `cdm_cli.spec.SpecText` is YAML text with the name messages give it.
    kind : {None, 'design', 'loop'}
        ``'design'`` for a two-mass drive (``cdm design``, ``sweep-q``, ``tune``,
        ``vary``), ``'loop'`` for a plant and controller polynomials (``cdm
        solve``, ``loop``). None guesses it: a loop spec has ``controller: {Ac,
        Bc}`` or a plant given by ``num``/``den`` or ``zeros``/``poles``/``gain``.

    Returns
    -------
    DesignSpec or LoopSpec
        The validated, frozen spec model.

    Raises
    ------
    SpecError
        The file is missing or unreadable, the YAML is malformed, or the data
        fail validation: one ``source:line:column: field: message`` line per
        problem (``<dict>: field: message`` for a mapping).

    References
    ----------
    The design spec's fields follow Paper 000 [000]_, eqs. (9)-(14) for the plant
    and (7) for the nominal ratios; the loop spec's follow Paper 001 [001]_,
    eq. (1).

    Examples
    --------
    >>> from cdm_cli import load_spec
    >>> spec = load_spec({"plant": {"q": 0.25}})
    >>> spec.plant.q, spec.controller, spec.ratios
    (0.25, 'm-ipd', [2.5, 2.0, 2.0, 2.0])
    >>> load_spec("plant: {q: 0.6}\ngama: [2.5, 2, 2, 2]\n")
    Traceback (most recent call last):
        ...
    cdm_cli.errors.SpecError: <string>:2:7: gama: unknown key 'gama'; did you mean 'gamma'?
    """
    return _load(source, kind)[0]


# -- python-control objects ---------------------------------------------------------
def _polynomial(values) -> "Any":
    """A float array without leading zeros (a zero polynomial stays [0])."""
    import numpy as np

    trimmed = np.trim_zeros(np.asarray(values, dtype=float), "f")
    return trimmed if trimmed.size else np.zeros(1)


def _tf(numerator, denominator, name: str) -> "TransferFunction":
    import control

    return control.tf(_polynomial(numerator), _polynomial(denominator), name=name)


def _two_mass_plant(plant: "TwoMassPlant"):
    """Numerators to the motor and the load speed over the common denominator, from the torque:
    (s^2 + w_a^2) and w_a^2 over Jm s (s^2 + w_r^2), as (9), with w_a and w_r of (10)."""
    import numpy as np

    wa2, wr2 = float(plant.omega_a) ** 2, float(plant.omega_r) ** 2
    return np.array([1.0, 0.0, wa2]), np.array([wa2]), plant.Jm * np.array([1.0, 0.0, wr2, 0.0])


def _two_mass_systems(plant: "TwoMassPlant", gains: "MipdGains") -> dict[str, "TransferFunction"]:
    """The two-mass loop in the plant's own units, from the physical gains.

    Plant (9): P = (s^2 + w_a^2) / (Jm s (s^2 + w_r^2)), torque to motor speed.
    Controller (feedback part): C = (Kd s^2 + Kp s + Ki) / (s (Td s + 1)); the
    reference enters as Ki / (s (Td s + 1)), so that, with the characteristic
    polynomial N + D of L = C P = N/D, the reference reaches the motor speed as
    Ki (s^2 + w_a^2) / (N + D) and the load speed as Ki w_a^2 / (N + D).
    """
    import numpy as np

    plant_num, load_num, plant_den = _two_mass_plant(plant)
    controller_num = _polynomial([gains.Kd, gains.Kp, gains.Ki])
    controller_den = _polynomial(np.polymul([gains.Td, 1.0], [1.0, 0.0]))  # Td = 0: I-PD and IP
    numerator, denominator = np.polymul(controller_num, plant_num), np.polymul(controller_den, plant_den)
    closed = _polynomial(np.polyadd(denominator, numerator))
    return {
        "plant": _tf(plant_num, plant_den, "plant"),
        "controller": _tf(controller_num, controller_den, "controller"),
        "loop": _tf(numerator, denominator, "loop"),
        "load": _tf(gains.Ki * load_num, closed, "load"),
        "drive": _tf(gains.Ki * plant_num, closed, "drive"),
        "sensitivity": _tf(denominator, closed, "sensitivity"),
        "complementary": _tf(numerator, closed, "complementary"),
    }


def _sampled_systems(plant: "TwoMassPlant", sampled: "SampledDesign") -> dict[str, "TransferFunction"]:
    """The sampled two-mass loop: u[k] from C_r(z) r - C_y(z) w_m (one denominator a(z), as the
    report's difference equation), the plant (9) and its load speed under a zero-order hold.

    With P = nP/dP, load path nL/dP and C_y = bY/a, C_r = bR/a, the closed loop is
    a dP + bY nP; the reference reaches the motor speed as bR nP over it, the load as bR nL.
    """
    import control
    import numpy as np

    T = sampled.sample_time_s
    drive_num, load_num, den = _two_mass_plant(plant)
    held = {name: control.sample_system(control.tf(num, den), T, "zoh")
            for name, num in (("drive", drive_num), ("load", load_num))}
    n_p, d_p = (np.asarray(p[0][0], float) for p in (held["drive"].num, held["drive"].den))
    n_l = np.asarray(held["load"].num[0][0], float) / held["load"].den[0][0][0] * d_p[0]  # over the same dP
    a = np.asarray(sampled.denominator, float)
    b_y, b_r = np.asarray(sampled.feedback_numerator, float), np.asarray(sampled.reference_numerator, float)
    numerator, denominator = np.polymul(b_y, n_p), np.polymul(a, d_p)
    closed = _polynomial(np.polyadd(denominator, numerator))

    def tf(num, den, name):
        return control.tf(_polynomial(num), _polynomial(den), T, name=name)

    return {
        "plant": tf(n_p, d_p, "plant"),
        "controller": tf(b_y, a, "controller"),
        "loop": tf(numerator, denominator, "loop"),
        "load": tf(np.polymul(b_r, n_l), closed, "load"),
        "drive": tf(np.polymul(b_r, n_p), closed, "drive"),
        "sensitivity": tf(denominator, closed, "sensitivity"),
        "complementary": tf(numerator, closed, "complementary"),
    }


def _loop_systems(bp, ap, bc, ac) -> dict[str, "TransferFunction"]:
    """The two-parameter loop of [001] Fig. 1: L = Bc Bp/(Ac Ap), P = Ac Ap + Bc Bp (1), y/r = Ba Bp/P (8)."""
    import numpy as np

    ac_ap, bc_bp = np.polymul(ac, ap), np.polymul(bc, bp)
    closed = _polynomial(np.polyadd(ac_ap, bc_bp))  # as core.loop.analyze_loop
    systems = {
        "plant": _tf(bp, ap, "plant"),
        "controller": _tf(bc, ac, "controller"),
        "loop": _tf(bc_bp, ac_ap, "loop"),
        "sensitivity": _tf(ac_ap, closed, "sensitivity"),
        "complementary": _tf(bc_bp, closed, "complementary"),
    }
    bp0 = float(np.asarray(bp, float)[-1])
    if bp0 != 0:  # the prefilter Ba = P(0)/Bp(0) gives zero steady-state error
        systems["reference"] = _tf(closed[-1] / bp0 * np.asarray(bp, float), closed, "reference")
    return systems


def _json_data(data: Any) -> Any:
    """The data as the command prints it: NaN and inf as None, tuples as lists."""
    import json

    from .report.encode import to_json

    return json.loads(to_json(data))


# -- checks of arguments ------------------------------------------------------------
def _positive(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, Real) or not 0 < value < float("inf"):
        raise SpecError(f"{what} must be a positive finite number, got {value!r}")
    return float(value)


def _count(value: Any, what: str, largest: int) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral) or not 1 <= value <= largest:
        raise SpecError(f"{what} must be a whole number from 1 to {largest}, got {value!r}")
    return int(value)


def _pair(value: Any, what: str) -> tuple[float, float]:
    try:
        low, high = (as_float(v) for v in value)
    except (TypeError, ValueError):
        raise SpecError(f"{what} must be two numbers (low, high), got {value!r}") from None
    return low, high


@contextmanager
def _argument(name: str, value: Any) -> Iterator[None]:
    """A SpecError raised about one argument (the spec says why) becomes that argument's ArgumentError."""
    try:
        yield
    except SpecError as exc:
        raise ArgumentError(f"{{{name}}} {value}: {exc}", name) from None


def _design_spec(source: SpecSource) -> tuple["DesignSpec", str]:
    return _load(source, "design")


def _loop_spec(source: SpecSource) -> tuple["LoopSpec", str]:
    return _load(source, "loop")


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
        from .report.serialize import design_to_dict, sampled_to_dict
        from .report.drive import add_drive_to_dict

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
    from .core.assessment import assess_design
    from .core.realloop import SpeedController
    from .core.realresponse import assess_drive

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
        from .core.discrete import sample_design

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
    from .core.sweep import load_step_peaks
    from .report.serialize import sweep_columns
    from .report.drive import disturbance_columns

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

        from .report.encode import sweep_to_json

        return json.loads(sweep_to_json(self.meta(), self.columns()))

    def to_control(self) -> list[Optional[dict[str, "TransferFunction"]]]:
        """One mapping per plant with the keys of `DesignReport.to_control`, None where infeasible."""
        import numpy as np

        from .core.twomass import MipdGains, TwoMassPlant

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

    from .core.twomass import NOMINAL_GAMMA, TwoMassPlant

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
    from .core.sweep import any_feasible, sweep_mipd
    from .core.twomass import distinct_digits
    from .errors import InfeasibleDesign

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
    from .core.sweep import sweep_mipd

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
        One report per block of consecutive plants (``core.sweep.BLOCK`` of them): their rows,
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
    from .core.sweep import BLOCK, sweep_blocks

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
        from .report.serialize import tune_to_dict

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
    from .core.assessment import assess_design
    from .core.families import DEFAULT_GAMMA, check_numeric_range
    from .core.tune import SpecConstraints, tune_free_gamma3_gamma4, tune_free_gamma4
    from .core.twomass import design_mipd
    from .errors import InfeasibleDesign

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

    load_steps: Any  # the load-torque step peaks per variation (core.realresponse.varied_load_step_peaks)

    def to_dict(self) -> list[dict[str, Any]]:
        """The JSON of ``cdm vary -f json``: a list with one row per variation."""
        from .report.serialize import variation_rows
        from .report.drive import add_disturbance_to_variations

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

    from .core.realresponse import varied_load_step_peaks
    from .core.vary import vary_plant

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


# -- cdm vary on a loop spec ----------------------------------------------------------------
def _fixed_controller(loaded: "LoopSpec", label: str) -> tuple[list[float], list[list[float]]]:
    """(Ac, [Bck]) as numbers: the spec's, or the one solution of its gamma/tau or target at the
    nominal parameters when the coefficients are names."""
    ac, feedback = list(loaded.controller.Ac), loaded.feedback()
    names = loaded.unknowns()
    if not names:
        return ac, feedback
    if loaded.gamma is None and loaded.target_polynomial is None:
        raise SpecError(f"{label}: controller: {', '.join(names)} are unknowns and the spec gives neither gamma nor "
                        "target_polynomial to solve for them; give numbers or the ratios")
    result = solve(loaded).result
    if len(result.solutions) != 1:
        taus = ", ".join(f"{s.tau:.6g}" for s in result.solutions)
        raise SpecError(f"{label}: the design has {len(result.solutions)} solutions (tau = {taus}); give tau, or "
                        "the controller as numbers, to say which one is held")
    values = result.solutions[0].controller
    fill = lambda p: [values[c] if isinstance(c, str) else c for c in p]  # noqa: E731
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

    spec: "LoopSpec"
    parameter: str
    nominal: float
    controller: tuple[list[float], list[list[float]]]
    rows: tuple[Any, ...]
    stability_range: Any = None  # core.parametric.ParameterRange

    def problem_at(self, value: float) -> tuple[Any, list[Any], list[float], list[list[float]]]:
        """(Ap, [Bpk], Ac, [Bck]) of the loop with the parameter at `value`, the controller held."""
        den, nums, _, _ = self.spec.problem({self.parameter: value})
        return den, (nums if self.spec.plant.outputs is not None else [nums]), *self.controller

    @property
    def problems(self) -> tuple[str, ...]:
        """One line per value whose loop is unstable or degenerate."""
        from .core.multi_output import verdict

        found = ((r, verdict(r.stable, r.margins)) for r in self.rows)
        return tuple(f"{self.parameter} = {r.value:.6g}: the loop is {problem}" for r, problem in found if problem)

    @property
    def all_met(self) -> bool:
        """Every loop stable and not degenerate, and, with a stability range, the nominal value inside one."""
        return not self.problems and (self.stability_range is None or self.stability_range.nominal_interval is not None)

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm vary -f json`` for a loop spec."""
        from .report.general import loop_variation_rows, parameter_range_to_dict

        ac, feedback = self.controller
        r = self.stability_range
        return _json_data({"name": self.spec.name, "parameter": self.parameter, "nominal": self.nominal,
                           "outputs": self.spec.plant.output_names(), "controller": {"Ac": ac, "Bc": feedback},
                           "rows": loop_variation_rows(self.rows),
                           "stability_range": None if r is None else parameter_range_to_dict(r)})

    def to_control(self) -> list[dict[str, "TransferFunction"]]:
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
        from .core.parametric import variation_curves

        settled = [e.settling_time for r in self.rows if r.reference for e in r.reference.values()]
        end = 1.5 * max(settled) if settled and max(settled) > 0 else None
        label = lambda r: f"{self.parameter} = {r.value:.4g}"  # noqa: E731
        curves = [(label(r), *variation_curves(self.problem_at, r, end)) for r in self.rows if r.stable and end]
        return curves, [label(r) for r in self.rows if not r.stable]


def vary_loop(spec: SpecSource, param: str, *, change: Sequence[float] = (-0.2, 0.2), points: int = 5,
              stability_range: bool = False, progress: Optional[Callable[[int, int], None]] = None) -> LoopVaryReport:
    """Hold a loop spec's controller and vary one of its parameters (``cdm vary`` on a loop spec).

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or LoopSpec
        A loop spec with ``parameters``, used by name in its plant. The controller is held: its
        numbers, or, when its coefficients are names, the one solution of its gamma (and tau) or
        target polynomial at the nominal parameters.
    param : str
        The name of the parameter to vary.
    change : (float, float)
        The smallest and largest relative change, e.g. (-0.5, 1.0) for -50 % to +100 %;
        -1 < low <= high.
    points : int
        Number of values, evenly spaced, 1 to 10,000.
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
    >>> vary_loop(acc, "c")
    Traceback (most recent call last):
        ...
    cdm_cli.errors.ArgumentError: param c: not a parameter of <dict> (parameters: m1, m2, k)
    """
    import numpy as np

    from .core.parametric import parameter_range
    from .core.parametric import vary_loop as vary_parameter

    low, high = _pair(change, "change")
    if not (-1.0 < low <= high < float("inf")):
        raise ArgumentError(f"{{change}} ({low}, {high}): the changes must satisfy -1 < low <= high", "change")
    points = _count(points, "points", MAX_VARY_POINTS)
    loaded, label = _loop_spec(spec)
    parameters = dict(loaded.parameters or {})
    if param not in parameters:
        known = ", ".join(parameters) or "none (add a parameters: mapping and use its names in the plant)"
        raise ArgumentError(f"{{param}} {param}: not a parameter of {label} (parameters: {known})", "param")
    controller = _fixed_controller(loaded, label)
    nominal = parameters[param]
    if nominal == 0:
        raise ArgumentError(f"{{param}} {param}: its nominal value is 0, so relative changes ({{change}}) cannot "
                            "move it; give it a non-zero nominal value", "param", "change")
    held = LoopVaryReport(loaded, param, nominal, controller, ())
    rows = tuple(vary_parameter(held.problem_at, param, nominal, np.linspace(low, high, points),
                                loaded.plant.output_names(), progress))
    found = parameter_range(held.problem_at, param, nominal) if stability_range else None
    return LoopVaryReport(loaded, param, nominal, controller, rows, found)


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

    spec: "LoopSpec"
    result: "SolveResult"

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm solve -f json``."""
        from .report.serialize import solve_to_dict

        return _json_data(solve_to_dict(self.spec.name, self.result))

    def to_control(self) -> list[dict[str, "TransferFunction"]]:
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
    from .core.diophantine import solve as solve_diophantine
    from .core.diophantine import solve_target

    loaded, label = _loop_spec(spec)
    if loaded.gamma is None and loaded.target_polynomial is None:
        raise SpecError(f"{label}: gamma: cdm solve needs the ratios to assign (entries may be `free`), "
                        "or a target_polynomial")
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

    spec: "LoopSpec"
    result: Any  # LoopAnalysis; MultiLoopAnalysis for a plant with several outputs
    responses: Any = None  # one output: LoopResponses (control effort, input disturbance); None if unstable
    disturbance_inputs: Optional[dict[str, Any]] = None  # one output: DisturbanceInput per named input

    @property
    def several_outputs(self) -> bool:
        return self.spec.plant.outputs is not None

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm loop -f json``."""
        from .report.serialize import loop_to_dict
        from .report.general import loop_responses_to_dict, multi_loop_to_dict

        if self.several_outputs:
            return _json_data(multi_loop_to_dict(self.spec.name, self.result))
        data = loop_to_dict(self.spec.name, self.result)
        data |= loop_responses_to_dict(self.responses, self.disturbance_inputs, bool(self.spec.disturbances()))
        return _json_data(data)

    def to_control(self) -> dict[str, "TransferFunction"]:
        """``plant`` Bp/Ap, ``controller`` Bc/Ac (the feedback part), ``loop`` L = Bc Bp/(Ac Ap),
        ``sensitivity`` Ac Ap/P, ``complementary`` Bc Bp/P and, when Bp(0) != 0, ``reference``
        Ba Bp/P with Ba = P(0)/Bp(0) (Paper 001 [001]_, (1), (8)). One output only."""
        if self.several_outputs:
            raise SpecError("to_control: a plant with several outputs has no single transfer function per key")
        den, num, ac, bc = self.spec.problem()
        return _loop_systems(num, den, bc, ac)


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
    from .core.loop import analyze_loop

    loaded, label = _loop_spec(spec)
    names = loaded.unknowns()
    if names:
        raise SpecError(f"{label}: controller: {', '.join(names)} are unknowns; "
                        "cdm loop needs numbers (cdm solve finds them)")
    if loaded.plant.outputs is not None:
        from .core.multi_output import analyze_outputs

        den, nums, ac, bcs = loaded.problem()
        return LoopReport(loaded, analyze_outputs(den, nums, ac, bcs, loaded.plant.output_names()))
    import numpy as np

    from .core.multi_output import disturbance_input, single_output_responses

    den, num, ac, bc = loaded.problem()
    result = analyze_loop(den, num, ac, bc)
    if not result.polynomial.stable:
        return LoopReport(loaded, result)
    closed = np.trim_zeros(np.polyadd(result.ac_ap, result.bc_bp), "f")
    responses = single_output_responses(den, num, ac, bc, closed, result.prefilter)
    inputs = {name: disturbance_input(bd, ac, bc, closed) for name, bd in loaded.disturbances().items()}
    return LoopReport(loaded, result, responses, inputs)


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

    analysis: "PolynomialAnalysis"

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm analyze -f json``."""
        from .report.serialize import analysis_to_dict

        return _json_data(analysis_to_dict(self.analysis))

    def to_control(self) -> dict[str, "TransferFunction"]:
        """``reference``: the all-pole G = a0/P, the reference response of a loop with this
        characteristic polynomial and zero steady-state error."""
        coefficients = self.analysis.coefficients
        return {"reference": _tf([coefficients[-1]], coefficients, "reference")}


def analyze(coefficients: Sequence[float]) -> AnalysisReport:
    """Ratios, tau, stability tests and the response of a polynomial (``cdm analyze``).

    Parameters
    ----------
    coefficients : sequence of float
        a_n .. a_0, highest power first: degree 2 or more, every one finite and
        non-zero (the ratios divide by each).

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
    from .core.analysis import analyze as analyze_polynomial

    return AnalysisReport(analyze_polynomial(_coefficients(coefficients)))


def _coefficients(coefficients: Any) -> list[float]:
    """a_n .. a_0 as floats (numbers, or their text as typed on a command line), checked as every
    command checks a polynomial: 3 to MAX_ORDER + 1 of them, each finite and non-zero."""
    try:
        if isinstance(coefficients, (str, bytes)):
            raise TypeError  # a string is not a list of its characters
        values = list(coefficients)
    except TypeError:
        raise ArgumentError(f"{{coefficients}} {coefficients!r}: expected a sequence of numbers, highest power first",
                            "coefficients") from None
    if len(values) > MAX_ORDER + 1:  # counted before anything else is built
        raise ArgumentError(f"{len(values)} coefficients: at most {MAX_ORDER + 1} (degree {MAX_ORDER})", "coefficients")
    numbers = []
    for value in values:
        try:
            numbers.append(as_float(value))
        except (TypeError, ValueError):
            raise ArgumentError(f"{value!r} is not a number: coefficients must be numbers, highest power first",
                                "coefficients") from None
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
        raise ArgumentError(f"{{gamma}} {gamma!r}: expected numbers such as [2.5, 2, 2, 2], gamma_1 first",
                            "gamma") from None
    if len(values) > MAX_ORDER - 1:
        raise ArgumentError(f"{{gamma}}: {len(values)} ratios, at most {MAX_ORDER - 1} (order {MAX_ORDER})", "gamma")
    if not values or not all(0.0 < v < float("inf") for v in values):
        raise ArgumentError(f"{{gamma}} {gamma!r}: every ratio must be positive and finite", "gamma")
    return values


def _preset_or_gamma(order: Optional[int], preset: Optional[str], gamma1: Optional[float], gamma: Any) -> list[float]:
    """The ratios of `gamma`, or of a named preset (None: nominal) for `order`: as the commands
    choose them.

    gamma1 belongs to the theorem5 preset, and a preset to an order; with gamma or another preset
    either would be ignored, so it is refused."""
    from .core.target import preset_ratios

    if order is not None:
        if isinstance(order, bool) or not isinstance(order, Integral) or not 2 <= order <= MAX_ORDER:
            raise ArgumentError(f"{{order}} must be a whole number from 2 to {MAX_ORDER}, got {order!r}", "order")
    if gamma is not None and gamma1 is not None:
        raise ArgumentError("give {gamma} or {gamma1} (with {preset} theorem5), not both", "gamma", "gamma1", "preset")
    if gamma is not None and preset is not None:
        raise ArgumentError("give {gamma} or {preset} (with {order}), not both: the ratios are one or the other",
                            "gamma", "preset", "order")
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
        raise ArgumentError(f"{{gamma1}} is for {{preset}} theorem5; {{preset}} {preset} sets gamma_1 itself",
                            "gamma1", "preset")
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
        raise ArgumentError(f"{{orders}} must lie between {lowest} and {MAX_ORDER}, got {min(values)} to "
                            f"{max(values)}", "orders")
    return [int(n) for n in values]


def _finite_positive(*named: tuple[str, Any]) -> bool:
    """Whether every value is a number above 0 and finite (bool is not a number here)."""
    return all(not isinstance(v, bool) and isinstance(v, Real) and 0 < v < float("inf") for _, v in named)


def _all_pole(coefficients) -> dict[str, "TransferFunction"]:
    return {"reference": _tf([coefficients[-1]], coefficients, "reference")}


def _unit_steps(denominators, end: Optional[float] = None) -> list[tuple[Any, Any]]:
    """(t, y) of the step response of the all-pole a0/P for each P, for pictures."""
    from .core.response import step_samples

    return [step_samples([den[-1]], den, end=end) for den in denominators]


@dataclass(frozen=True)
class TargetReport:
    """A target polynomial composed from a time spec, as ``cdm target`` reports it.

    Attributes
    ----------
    target : TargetPolynomial
        Ratios, tau, coefficients (highest power first) and the step metrics of a0/P.
    """

    target: "TargetPolynomial"

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm target -f json``."""
        from .report.serialize import target_to_dict

        return _json_data(target_to_dict(self.target))

    def to_control(self) -> dict[str, "TransferFunction"]:
        """``reference``: the all-pole G = a0/P whose step metrics are reported."""
        return _all_pole(self.target.coefficients)

    def step(self) -> tuple[Any, Any]:
        """(t, y): the step response of a0/P on a grid to past its settling, for pictures."""
        return _unit_steps([self.target.coefficients])[0]


def target(*, order: Optional[int] = None, preset: Optional[str] = None, gamma1: Optional[float] = None,
           gamma: Optional[Sequence[float]] = None, tau: Optional[float] = None,
           rise_time_s: Optional[float] = None, settling_time_s: Optional[float] = None,
           a0: float = 1.0) -> TargetReport:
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
    from .core.target import compose_target

    # The checks run in the command's order, so that both say the same about the same request.
    times = {"tau": tau, "rise_time_s": rise_time_s, "settling_time_s": settling_time_s}
    given = {k: v for k, v in times.items() if v is not None}
    if len(given) != 1:
        raise ArgumentError("give exactly one of {tau}, {rise_time_s} and {settling_time_s}", *times)
    if not _finite_positive(*given.items(), ("a0", a0)):
        raise ArgumentError("the time and {a0} must be positive and finite", "a0", *given)
    ratios = _preset_or_gamma(order, preset, gamma1, gamma)
    return TargetReport(compose_target(ratios, tau=tau, rise_time=rise_time_s, settling_time=settling_time_s,
                                       a0=float(a0)))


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
    design: Optional["TwoMassDesign"] = None
    ac_ap: Optional[tuple[float, ...]] = None
    bc_bp: Optional[tuple[float, ...]] = None

    @property
    def title(self) -> str:
        """What the diagram is of, for pictures."""
        if self.design is None:
            return "coefficient diagram"
        return f"coefficient diagram of the {self.design.controller} loop, q = {self.design.plant.q:.4g}"

    def parts(self) -> list[tuple[str, tuple[float, ...]]]:
        """The loop's parts by name, ``Ac Ap`` and ``Bc Bp``; none for a bare polynomial."""
        return [] if self.ac_ap is None else [("Ac Ap", self.ac_ap), ("Bc Bp", self.bc_bp)]

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm diagram -f json``."""
        from .report.serialize import diagram_to_dict

        parts = [(name, values, None) for name, values in self.parts()]
        return _json_data(diagram_to_dict(self.coefficients, self.gamma, self.gamma_star, self.tau, parts))

    def to_control(self) -> dict[str, "TransferFunction"]:
        """For a design, the keys of `DesignReport.to_control` (the loop in the plant's units); for a
        polynomial, ``reference``: the all-pole G = a0/P."""
        if self.design is not None:
            return _two_mass_systems(self.design.plant, self.design.physical_gains)
        return _all_pole(self.coefficients)


def diagram(coefficients: Optional[Sequence[float]] = None, *, spec: Optional[SpecSource] = None) -> DiagramReport:
    """The coefficient diagram of a polynomial, or of a design's loop (``cdm diagram``).

    Parameters
    ----------
    coefficients : sequence of float, optional
        a_n .. a_0, highest power first: 3 to 31 of them, each finite and non-zero.
    spec : str, os.PathLike, Mapping or DesignSpec, optional
        Instead, a design spec: the diagram of its closed loop (normalized, as (19)-(25)), with
        the parts Ac Ap and Bc Bp.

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
    from .core.ratios import characteristic_ratios, stability_limits, time_constant

    if coefficients is not None and not isinstance(coefficients, (str, bytes)):
        try:
            coefficients = list(coefficients)
        except TypeError:
            pass  # not a sequence: _coefficients says so
    if (spec is None) == (coefficients is None or coefficients == []):
        raise ArgumentError("give either {coefficients} or {spec}", "coefficients", "spec")
    design = ac_ap = bc_bp = None
    if spec is not None:
        from .core.twomass import closed_loop_polynomial, loop_polynomials

        design, _ = _design_spec(spec)[0].design()
        numerator, denominator = loop_polynomials(design.plant.q, design.gains)
        values = closed_loop_polynomial(design.plant.q, design.gains)
        ac_ap, bc_bp = (tuple(map(float, part)) for part in (denominator, numerator))
    else:
        values = _coefficients(coefficients)
    gammas = characteristic_ratios(values)
    return DiagramReport(tuple(map(float, values)), tuple(map(float, gammas)),
                         tuple(map(float, stability_limits(gammas))), float(time_constant(values)), design, ac_ap,
                         bc_bp)


# -- cdm responses, gamma1-search, sensitivity -----------------------------------------------------
@dataclass(frozen=True)
class ResponsesReport:
    """Step metrics of several orders under one assignment, as ``cdm responses`` reports them (Fig. 3).

    Attributes
    ----------
    targets : tuple of TargetPolynomial
        One per order, at tau = 1.
    """

    targets: tuple["TargetPolynomial", ...]

    def to_dict(self) -> list[dict[str, Any]]:
        """The JSON of ``cdm responses -f json``: a list with one row per order."""
        from .report.serialize import step_summary

        return _json_data([{"order": len(t.coefficients) - 1, "gamma": list(t.gamma), **step_summary(t.response)}
                           for t in self.targets])

    def to_control(self) -> list[dict[str, "TransferFunction"]]:
        """One mapping per order: ``reference``, the all-pole G = a0/P."""
        return [_all_pole(t.coefficients) for t in self.targets]

    def steps(self, end: float = 4.0) -> list[tuple[int, Any, Any]]:
        """(order, t, y) of each order's step response up to `end` (tau = 1), for pictures."""
        return [(len(t.coefficients) - 1, *ty)
                for t, ty in zip(self.targets, _unit_steps([t.coefficients for t in self.targets], end))]


def responses(orders: Sequence[int] = range(2, 11), *, preset: str = "nominal",
              gamma1: Optional[float] = None) -> ResponsesReport:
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
    from .core.target import compose_target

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

    results: tuple["Gamma1Result", ...]

    def to_dict(self) -> list[dict[str, Any]]:
        """The JSON of ``cdm gamma1-search -f json``: a list with one row per order."""
        from .report.serialize import step_summary

        return _json_data([{"order": r.order, "gamma1": r.gamma1, **step_summary(r.response)} for r in self.results])

    def _polynomials(self) -> list[Any]:
        from .core.ratios import coefficients_from_ratios

        return [coefficients_from_ratios([r.gamma1] + [r.others] * (r.order - 2), 1.0) for r in self.results]

    def to_control(self) -> list[dict[str, "TransferFunction"]]:
        """One mapping per order: ``reference``, the all-pole G = a0/P at the gamma_1 found, tau = 1."""
        return [_all_pole(den) for den in self._polynomials()]

    def steps(self, end: float = 4.0) -> list[tuple["Gamma1Result", Any, Any]]:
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
    from .core.search import smallest_nonovershooting_gamma1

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

    result: "Sensitivities"
    omega: tuple[float, ...]

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm sensitivity -f json``: the peaks and the frequency table."""
        import numpy as np

        from .report.serialize import sensitivity_to_dict

        omega = np.array(self.omega)
        return _json_data(sensitivity_to_dict(self.result, omega, self.result.magnitude(omega)))

    def magnitudes(self, points: int = 800) -> tuple[Any, Any]:
        """(omega, |S_gamma_i(j omega)| per i) on `points` frequencies across the table's range, for pictures."""
        import numpy as np

        dense = np.geomspace(self.omega[0], self.omega[-1], points)
        return dense, self.result.magnitude(dense)

    def to_control(self) -> dict[str, "TransferFunction"]:
        """``S_gamma1`` .. ``S_gamma{n-1}`` of eq. (6), and ``reference``, G = a0/P itself.

        The core keeps them at tau = 1; Theorem 4 gives S(s; tau) = S(tau s; 1), so each
        coefficient of s^k is scaled by tau^k here."""
        import numpy as np

        def at_tau(c):
            return np.asarray(c, float) * self.result.tau ** np.arange(len(c) - 1, -1, -1)

        den = at_tau(self.result.denominator)
        systems = {f"S_gamma{i + 1}": _tf(at_tau(num), den, f"S_gamma{i + 1}")
                   for i, num in enumerate(self.result.numerators)}
        return {**systems, **_all_pole(den)}


def sensitivity(gamma: Sequence[float] = (2.0, 2.0, 2.0, 2.0), *, tau: float = 1.0, points: int = 61,
                omega_min: float = 0.01, omega_max: float = 100.0) -> SensitivityReport:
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

    from .core.sensitivity import ratio_sensitivities

    ratios = _ratio_list(gamma)
    if not (_finite_positive(("omega_min", omega_min), ("omega_max", omega_max), ("tau", tau))
            and omega_min < omega_max):
        raise ArgumentError("need 0 < {omega_min} < {omega_max} (rad/s) and a positive {tau}",
                            "omega_min", "omega_max", "tau")
    if isinstance(points, bool) or not isinstance(points, Integral) or not 2 <= points <= 100_000:
        raise ArgumentError(f"{{points}} must be a whole number from 2 to 100000, got {points!r}", "points")
    grid = np.geomspace(float(omega_min), float(omega_max), int(points))
    return SensitivityReport(ratio_sensitivities(ratios, float(tau)), tuple(float(w) for w in grid))


# -- cdm simulate ---------------------------------------------------------------------------------
MAX_SIMULATION_SAMPLES = 5_000_000  # as the command line: bounded before allocating
MIN_SIMULATION_SAMPLES = 10  # fewer steps than this over the run give no response to speak of


def _drive_plant(drive: "DrivePlant") -> "TransferFunction":
    """Torque command to motor speed of the drive as built (core.drive), its torque lag
    included and its measurement delay left out: N_d / (D (T s + 1))."""
    import numpy as np

    return _tf(drive.torque_numerators()["drive"], np.polymul(drive.denominator(), drive.torque_lag()), "plant")


def _drive_systems(drive: "DrivePlant", controller: "SpeedController") -> dict[str, "TransferFunction"]:
    """The delay-free loop of a speed controller on the drive as built (core.realloop): ``plant``
    N_d/(D lag), ``controller`` b_y/a, ``loop`` L, ``sensitivity``, ``complementary``, and
    ``load``, ``drive`` (reference to speed) over the characteristic polynomial Phi."""
    from .core.realloop import closed_loop, loop_polynomials

    numerator, denominator = loop_polynomials(drive, controller)
    closed = closed_loop(drive, controller)
    phi = closed.characteristic
    return {
        "plant": _drive_plant(drive),
        "controller": _tf(controller.feedback_numerator(), controller.denominator(), "controller"),
        "loop": _tf(numerator, denominator, "loop"),
        "sensitivity": _tf(denominator, phi, "sensitivity"),
        "complementary": _tf(numerator, phi, "complementary"),
        "load": _tf(closed.reference["load"], phi, "load"),
        "drive": _tf(closed.reference["drive"], phi, "drive"),
    }


@dataclass(frozen=True)
class SimulationReport:
    """The design simulated on the drive as built, as ``cdm simulate`` reports it.

    Attributes
    ----------
    spec : DesignSpec
        The validated spec.
    design : TwoMassDesign
        The controller designed for the spec's ideal plant.
    drive : DrivePlant
        The drive as built: damping, friction, torque lag and measurement delay.
    run : Run
        The trace (t, reference, speeds, torques) and its metrics.
    stable : bool
        Whether the loop on the drive as built is stable (exact delay).
    baseline : (PiBaseline, Run) or None
        The PI baseline and its run, when asked for.
    baseline_stable : bool or None
        Whether the PI baseline's loop is stable.
    """

    spec: "DesignSpec"
    design: "TwoMassDesign"
    drive: "DrivePlant"
    run: Any  # core.realresponse.Run
    stable: bool
    baseline: Optional[tuple[Any, Any]] = None  # (core.baseline.PiBaseline, Run)
    baseline_stable: Optional[bool] = None

    @property
    def problems(self) -> tuple[str, ...]:
        """Why the command exits 1: an unstable loop or PI baseline, or a load the torque limit cannot hold."""
        problems = [] if self.stable else ["the m-IPD loop on the drive as built is unstable"]
        if self.baseline is not None and not self.baseline_stable:
            problems.append(f"the PI baseline (alpha = {self.baseline[0].alpha:g} rad/s) is unstable on this drive")
        scenario = self.run.scenario
        if scenario.torque_max is not None and scenario.load_torque and abs(scenario.load_torque) >= scenario.torque_max:
            problems.append(f"the load torque {abs(scenario.load_torque):g} N m is not below the torque limit "
                            f"{scenario.torque_max:g} N m: the drive cannot hold the load, and its speed runs away")
        return tuple(problems)

    @property
    def warnings(self) -> tuple[str, ...]:
        """What makes the figures read differently than meant: a load step that comes before the
        reference step has settled, so that the load-step figures (|w - r| after it) include its tail."""
        metrics, scenario = self.run.metrics, self.run.scenario
        if metrics.disturbance is None or not metrics.unsettled_at_load:
            return ()
        peak = max(m.peak_deviation for m in metrics.disturbance.values())
        if not metrics.unsettled_at_load > UNSETTLED_SHARE * peak:
            return ()
        return (f"the reference step has not settled when the load torque comes: |w - r| = "
                f"{metrics.unsettled_at_load:.3g} rad/s at {scenario.load_at_s:g} s is "
                f"{100 * metrics.unsettled_at_load / peak:.0f} % of the load-step peak deviation, so the load-step "
                "figures include the reference step's tail; give a later --load-at or a larger --load-torque",)

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm simulate -f json``."""
        from .report.drive import simulation_to_dict

        data = simulation_to_dict(self.spec.name, self.design, self.run, self.baseline)
        data["stable"] = self.stable
        if self.baseline is not None:
            data["baseline"]["stable"] = self.baseline_stable
        return _json_data(data)

    def to_control(self) -> dict[str, "TransferFunction"]:
        """The loop on the drive as built, without the measurement delay (python-control's
        transfer functions have none; ``control.pade`` approximates e^(-s delay_s)).

        Keys: ``plant`` (torque command to motor speed, torque lag included), ``controller``
        (the feedback part), ``loop`` L, ``sensitivity``, ``complementary``, and ``load`` and
        ``drive`` (reference to speed); the torque limit is not in them. With a baseline,
        ``baseline`` maps the same keys for the PI.
        """
        from .core.realloop import SpeedController

        systems: dict[str, Any] = _drive_systems(self.drive, SpeedController.from_gains(self.design.physical_gains))
        if self.baseline is not None:
            systems["baseline"] = _drive_systems(self.drive, self.baseline[0].controller)
        return systems


def _at_least(name: str, value: Any, allow_zero: bool = False) -> Optional[float]:
    """None, or a finite number above 0 (at least 0 with allow_zero)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ArgumentError(f"{{{name}}} must be a number, got {value!r}", name)
    if not ((0 <= value if allow_zero else 0 < value) and math.isfinite(value)):
        raise ArgumentError(f"{{{name}}} must be {'non-negative' if allow_zero else 'positive'} and finite, "
                            f"got {value}", name)
    return float(value)


def simulate(spec: SpecSource, *, reference: float = 1.0, load_torque: Optional[float] = None,
             load_at: Optional[float] = None, torque_max: Optional[float] = None, limit: bool = True,
             anti_windup: bool = True, duration: Optional[float] = None, step: Optional[float] = None,
             baseline: Optional[str] = None, alpha: Optional[float] = None) -> SimulationReport:
    """Simulate the spec's design in time on the drive as built (``cdm simulate``).

    A speed step `reference` at t = 0 and a load-torque step `load_torque` at `load_at`, the
    motor torque limited to +-`torque_max` with clamping anti-windup of the integrator. Fixed
    step: the rational part is discretized exactly, the delay is a whole number of steps with
    a first-order hold of the delayed speed.

    Parameters
    ----------
    spec : str, os.PathLike, Mapping or DesignSpec
        The design spec; its ``actual`` drive (cs, bl, torque lag, delay) is simulated.
    reference : float
        Speed step at t = 0, rad/s.
    load_torque : float, optional
        Load-torque step, N m; default the spec's ``disturbance.load_torque`` if it gives one, else 0 (none).
    load_at : float, optional
        When the load step comes, s; default twice the ideal design's settling time plus the
        time to reach the reference at the torque limit.
    torque_max : float, optional
        Motor torque limit, N m; default the spec's ``actuator.torque_max`` (none without).
    limit : bool
        False ignores the spec's torque limit: the linear loop.
    anti_windup : bool
        False: plain saturation, to see the windup.
    duration : float, optional
        Simulated time, s; default from the design's settling time.
    step : float, optional
        Sample and integration step, s; the delay must be a whole number of steps. Default
        1/400 of the resonance period, a whole fraction of the delay.
    baseline : {None, 'pi'}
        Also simulate the bandwidth-tuned 2DOF PI T = kt r - kp w_m + ki int(r - w_m),
        kp = 2 alpha J, ki = alpha^2 J, kt = alpha J.
    alpha : float, optional
        The PI's bandwidth, rad/s; default the fastest 2 % load settling.

    Returns
    -------
    SimulationReport
        ``to_dict()`` is the JSON of ``cdm simulate``; ``problems`` lists why the command exits 1.

    Raises
    ------
    ArgumentError
        An argument out of range, a step that does not divide the delay, more than 5,000,000
        samples, or a load step after the end.
    SpecError
        A bad spec.
    InfeasibleDesign
        The spec has no design.

    References
    ----------
    Paper 000 [000]_: the m-IPD controller (15)-(18) on the two-mass drive (9), here with the
    damping, friction, torque lag and delay the paper's design leaves out.

    Examples
    --------
    >>> from cdm_cli import simulate
    >>> spec = {"plant": {"Jm": 4.016e-3, "Jl": 2.4e-3, "Ks": 39.2}, "actuator": {"torque_max": 5.0}}
    >>> data = simulate(spec, reference=10.0, load_torque=0.5).to_dict()
    >>> data["stable"], data["scenario"]["torque_max"], data["metrics"]["saturated"]
    (True, 5.0, False)
    >>> round(data["trace"]["load_speed"][-1], 3)
    10.0
    """
    from .core.assessment import assess_design
    from .core.baseline import fastest_alpha, given_alpha
    from .core.realloop import SpeedController, actual_margins
    from .core.realresponse import run_scenario
    from .core.simulate import Scenario, default_step, delay_steps

    load_at = _at_least("load_at", load_at, allow_zero=True)
    torque_max, duration = _at_least("torque_max", torque_max), _at_least("duration", duration)
    step, alpha = _at_least("step", step), _at_least("alpha", alpha)
    for name, value in (("reference", reference), ("load_torque", load_torque)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, Real)):
            raise ArgumentError(f"{{{name}}} must be a number, got {value!r}", name)
    if not math.isfinite(reference) or (load_torque is not None and not math.isfinite(load_torque)):
        raise ArgumentError("{reference} and {load_torque} must be finite", "reference", "load_torque")
    if baseline not in (None, "pi"):
        raise ArgumentError(f"{{baseline}} {baseline!r}: expected 'pi' or None", "baseline")
    if alpha is not None and baseline is None:
        raise ArgumentError("{alpha} sets the PI baseline's bandwidth: give {baseline} pi too", "alpha", "baseline")
    if not limit and torque_max is not None:
        raise ArgumentError("give {torque_max} or {limit} False, not both", "torque_max", "limit")
    loaded, _ = _design_spec(spec)
    design, _ = loaded.design()
    drive = loaded.to_drive()
    h = default_step(drive) if step is None else step
    if drive.delay_s > 0:
        try:
            delay_steps(drive.delay_s, h)
        except ValueError as exc:
            raise ArgumentError(f"{{step}} {h:g}: {exc}", "step") from None
    if load_torque is None:
        load_torque = loaded.disturbance.load_torque if "disturbance" in loaded.model_fields_set else 0.0
    if torque_max is None and limit:
        torque_max = loaded.actuator.torque_max
    ideal = assess_design(design)
    settle = max((m.settling_time_s for m in (ideal.load, ideal.drive) if m), default=design.tau_physical_s * 10)
    if torque_max is not None:  # at the limit the drive accelerates at torque_max / J at most
        settle += (drive.Jm + drive.Jl) * abs(reference) / torque_max
    if load_at is None:
        load_at = 2.0 * settle if load_torque else 0.0
        if duration is not None and load_at >= duration:
            load_at = duration / 2  # a shorter run still shows the load step
    derived = duration is None
    if derived:
        duration = (load_at + 2.0 * settle) if load_torque else 3.0 * settle
    if derived and torque_max is not None and duration / h > MAX_SIMULATION_SAMPLES:
        raise ArgumentError(f"the default duration, {duration:g} s with the time to reach the {{reference}} of "
                            f"{reference:g} rad/s at the {{torque_max}} of {torque_max:g} N m, is "
                            f"{duration / h:.3g} samples at a step of {h:g} s, above the limit of "
                            f"{MAX_SIMULATION_SAMPLES}; give a larger torque limit or a {{duration}}",
                            "reference", "torque_max", "duration")
    if duration / h > MAX_SIMULATION_SAMPLES:
        raise ArgumentError(f"{{duration}} {duration:g} s at a step of {h:g} s is {duration / h:.3g} samples, "
                            f"above the limit of {MAX_SIMULATION_SAMPLES}", "duration")
    if not duration / h >= MIN_SIMULATION_SAMPLES:
        raise ArgumentError(f"{{duration}} {duration:g} s at a {{step}} of {h:g} s is {duration / h:.3g} samples; "
                            f"give at least {MIN_SIMULATION_SAMPLES}", "duration", "step")
    if load_torque and load_at >= duration:
        raise ArgumentError(f"{{load_at}} {load_at:g} s lies beyond the simulated {duration:g} s", "load_at")

    scenario = Scenario(reference=reference, load_torque=load_torque, load_at_s=load_at,
                        torque_max=torque_max, anti_windup=anti_windup)
    controller = SpeedController.from_gains(design.physical_gains)
    run = run_scenario(drive, controller, scenario, duration, h)
    stable = actual_margins(drive, controller).stable
    if baseline is None:
        return SimulationReport(loaded, design, drive, run, stable)
    chosen = given_alpha(drive, alpha) if alpha is not None else fastest_alpha(drive)
    pi_run = run_scenario(drive, chosen.controller, scenario, duration, h)
    return SimulationReport(loaded, design, drive, run, stable, (chosen, pi_run),
                            actual_margins(drive, chosen.controller).stable)


# -- cdm identify ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class IdentifyReport:
    """The damped two-mass model fitted to a measured frequency response, as ``cdm identify`` reports it.

    Attributes
    ----------
    fit : DriveFit
        The identified drive, the fit's quality and each parameter's 1-sigma relative error.
    measured : FrequencyResponse
        The measurement: frequencies in rad/s, complex response in rad/s per N m, its source.
    """

    fit: "DriveFit"
    measured: "FrequencyResponse"

    @property
    def controller(self) -> str:
        """The controller family the identified spec proposes: m-ipd when q admits the nominal
        m-IPD design (34), else ip."""
        from .core.twomass import NOMINAL_GAMMA, q_lower_bound

        return "m-ipd" if self.fit.q >= q_lower_bound(NOMINAL_GAMMA) else "ip"

    @property
    def warnings(self) -> tuple[str, ...]:
        """A residual that follows a pattern along frequency: an effect the model lacks."""
        from .core.identify import SYSTEMATIC_CORRELATION, systematic_note

        return (systematic_note(self.fit),) if self.fit.residual_correlation > SYSTEMATIC_CORRELATION else ()

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``cdm identify -f json``."""
        from .report.identify import identify_to_dict

        m = self.measured
        return _json_data(identify_to_dict(self.fit, m.source, float(m.omega[0]), float(m.omega[-1])))

    def to_spec(self, name: Optional[str] = None, date: Optional[str] = None, command: Optional[str] = None) -> str:
        """The identified design spec, YAML text as ``cdm identify -o FILE`` writes it.

        `name` defaults to the measurement's file name, `date` to today (ISO), and `command`
        (how the spec was made, in its header comment) to a call of this function.
        """
        import datetime

        from .report.identify import identified_spec

        source = self.measured.source
        if name is None:
            name = Path(source).stem if not source.startswith("<") else "identified-drive"
        date = date or datetime.date.today().isoformat()
        return identified_spec(self.to_dict(), name, date, command or f"cdm_cli.identify({source!r})", self.controller)

    def to_control(self) -> dict[str, "TransferFunction"]:
        """``plant``: torque command to motor speed of the identified drive, torque lag included;
        the delay e^(-s delay_s) is left out (``control.pade`` approximates it)."""
        return {"plant": _drive_plant(self.fit.plant)}


def identify(measurement: Union[str, "os.PathLike[str]", tuple[Any, Any]], *, with_lag: bool = False,
             with_delay: bool = False, fix: Optional[Mapping[str, float]] = None,
             columns: Optional[Mapping[str, str]] = None) -> IdentifyReport:
    """Fit the damped two-mass drive to a measured frequency response (``cdm identify``).

    The model is wm/Tm = (Jl s^2 + cs s + Ks) / (s (Jm Jl s^2 + cs J s + Ks J)), J = Jm + Jl,
    times 1/(T s + 1) with `with_lag` and e^(-s Td) with `with_delay`; the fit is least
    squares on the complex log (log-magnitude and phase), started from the notch and peak of
    |G| w and its asymptotes.

    Parameters
    ----------
    measurement : str, os.PathLike or (array, array)
        A CSV file with a header (frequency_hz or omega_rad_s; magnitude_db or magnitude with
        phase_deg, or real and imag), ``-`` for standard input; or the pair (omega in rad/s,
        complex response in rad/s per N m). At least 20 points.
    with_lag, with_delay : bool
        Also fit the torque loop 1/(T s + 1), and a measurement delay.
    fix : mapping, optional
        Parameters held at known values, in SI units: Jm, Jl, Ks, cs, torque_lag_s, delay_s.
    columns : mapping, optional
        Other column names of the CSV mapped to the accepted ones (a name to ``skip`` ignores it).

    Returns
    -------
    IdentifyReport
        ``to_dict()`` is the JSON of ``cdm identify``, ``to_spec()`` the design spec it writes.

    Raises
    ------
    SpecError
        An unreadable or malformed measurement (with its line and column), or a bad `fix`.
    InfeasibleDesign
        The data do not determine a parameter: no notch or peak inside the band, or a 1-sigma
        relative error over 50 %.

    References
    ----------
    Paper 000 [000]_: the two-mass model (9) and its anti-resonance and resonance (10), with
    the damping cs the paper's design leaves out.

    Examples
    --------
    A response computed from a known drive gives the drive back:

    >>> import numpy as np
    >>> from cdm_cli import identify
    >>> from cdm_cli.core.drive import DrivePlant
    >>> w = np.geomspace(2 * np.pi, 2 * np.pi * 1000, 200)
    >>> drive = DrivePlant(Jm=4.016e-3, Jl=2.4e-3, Ks=39.2, cs=0.01)
    >>> report = identify((w, drive.frequency_response(w)))
    >>> data = report.to_dict()
    >>> [round(data["plant"][k], 6) for k in ("Jm", "Jl", "Ks", "cs")], data["fit"]["describes_data"]
    ([0.004016, 0.0024, 39.2, 0.01], True)
    >>> report.controller
    'm-ipd'
    """
    from .core.identify import BadMeasurement, UndeterminedParameter, fit_drive
    from .frf import FrequencyResponse, read_frf

    if isinstance(measurement, tuple):
        import numpy as np

        try:
            omega, response = (np.asarray(part) for part in measurement)
            omega = omega.astype(float)
            response = response.astype(complex)
        except (TypeError, ValueError):
            raise ArgumentError("{measurement}: expected (omega, response) arrays of numbers", "measurement") from None
        measured = FrequencyResponse(omega, response, "<arrays>", ())
    elif isinstance(measurement, (str, os.PathLike)):
        measured = read_frf(measurement, dict(columns or {}))
    else:
        raise ArgumentError(f"{{measurement}}: expected a path or (omega, response), got "
                            f"{type(measurement).__name__}", "measurement")
    try:
        fit = fit_drive(measured.omega, measured.response, with_lag, with_delay, dict(fix or {}))
    except (BadMeasurement, UndeterminedParameter) as exc:
        raise type(exc)(f"{measured.source}: {exc}") from None
    return IdentifyReport(fit, measured)


# -- cdm reproduce --------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReproductionReport:
    """A paper's printed numbers recomputed and compared, as ``cdm reproduce`` reports them.

    Attributes
    ----------
    paper : str
        ``paper000`` or ``paper001``.
    figures : tuple of FigurePlan
        The paper's figures that are computations (file, figure, caption).
    skipped : tuple of (str, str)
        The figures not drawn (block diagrams, sketches), and why.
    entries : tuple of Entry
        One per printed number: printed, computed, whether they agree, the rule and a note.
    """

    paper: str
    figures: tuple[Any, ...]
    skipped: tuple[tuple[str, str], ...]
    entries: tuple[Any, ...]

    @property
    def unexpected(self) -> tuple[Any, ...]:
        """The entries that disagree where the paper is right, or a known misprint that no longer shows."""
        return tuple(e for e in self.entries if not e.expected)

    def to_dict(self) -> dict[str, Any]:
        """numbers.json, as ``cdm reproduce`` writes it (and prints with ``-f json``)."""
        from .papers import summary

        return _json_data(summary(self.paper, self.figures, self.skipped, self.entries))


def _prepare_folder(folder: Path, files: list[str]) -> None:
    """Refuse an unusable output folder before any work: create it if only it is missing."""
    from .errors import CdmError

    if folder.exists() and not folder.is_dir():
        raise CdmError(f"{folder}: exists and is not a folder")
    if not folder.exists():
        if not folder.resolve().parent.is_dir():
            raise CdmError(f"{folder}: its parent folder {folder.resolve().parent} does not exist")
        try:
            folder.mkdir()
        except OSError as exc:
            raise CdmError(f"cannot create {folder}: {exc.strerror}") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CdmError(f"cannot write into {folder}: permission denied")
    for name in files:
        if (folder / name).is_dir():
            raise CdmError(f"{folder / name}: is a folder")


def reproduce(paper: str, folder: Optional[Union[str, "os.PathLike[str]"]] = None, *,
              progress: Optional[Callable[[str], None]] = None) -> ReproductionReport:
    """Recompute every number a paper prints and compare (``cdm reproduce``); with a folder, also
    draw its computed figures as figNN.png and write numbers.json there.

    Parameters
    ----------
    paper : {'paper000', 'paper001'}
        Paper 000 (Control of Transient Response via Polynomial Method) or Paper 001
        (Controller Design for Time Domain Specifications).
    folder : str or os.PathLike, optional
        Where to write the figures and numbers.json; created if missing (its parent must
        exist). None computes the numbers only.
    progress : callable, optional
        Called with the name of each file (``"fig08.png (Fig. 8)"``, ``"numbers.json"``)
        before it is computed.

    Returns
    -------
    ReproductionReport
        ``to_dict()`` is numbers.json; ``unexpected`` the entries the command exits 1 for.

    Raises
    ------
    SpecError
        An unknown paper.
    CdmError
        The folder cannot be created or written.

    References
    ----------
    Paper 000 [000]_ and Paper 001 [001]_: every figure that is a computation and every
    number printed; agreement follows the printed digits.

    Examples
    --------
    >>> from cdm_cli import reproduce
    >>> report = reproduce("paper001")
    >>> counts = report.to_dict()["counts"]
    >>> counts["entries"] == counts["agree"] + counts["known_discrepancies"], report.unexpected
    (True, ())
    """
    from .report.encode import to_json
    from .papers import PAPERS, reproduction

    if paper not in PAPERS:
        raise ArgumentError(f"{{paper}} {paper!r}: expected one of {', '.join(PAPERS)}", "paper")
    plan = reproduction(paper)
    if folder is not None:
        from .files import EMPTY_PATH, is_empty_path, write_file
        from .plots_reproduce import draw

        if is_empty_path(folder):  # Path('') is the current folder
            raise ArgumentError(f"{{folder}}: {EMPTY_PATH}; give a folder", "folder")
        folder = Path(folder)
        _prepare_folder(folder, [f.file for f in plan.figures] + ["numbers.json"])
        for figure in plan.figures:
            if progress:
                progress(f"{figure.file} ({figure.figure})")
            draw(figure, figure.build(), f"{figure.figure} of {paper}: {figure.caption}", folder / figure.file)
    if progress:
        progress("numbers.json")
    report = ReproductionReport(paper, plan.figures, plan.skipped, tuple(plan.entries()))
    if folder is not None:
        write_file(folder / "numbers.json", to_json(report.to_dict()).encode("utf-8"))
    return report
