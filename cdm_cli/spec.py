"""YAML specs: pydantic models, and loading with file:line:col error messages.

PyYAML follows YAML 1.1, where `Jm: 4.016e-3` is a string and duplicate keys
silently keep the last value. The loader here reads such floats as numbers (as
YAML 1.2 does), rejects duplicate keys, and remembers where every value stood
so that a validation error can name the line.
"""

from __future__ import annotations

import difflib
import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, get_args

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from .core.assessment import Requirements, Target
from .core.families import DEFAULT_GAMMA, RATIO_COUNT
from .core.twomass import TwoMassPlant
from .errors import SpecError



# -- YAML reading -------------------------------------------------------------
class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads 1e-3 and 4.016E+2 as floats (YAML 1.2 floats)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)

Marks = dict[tuple, tuple[int, int]]


def _construct(node: yaml.Node, path: tuple, marks: Marks, loader: _Loader, source: str) -> Any:
    marks[path] = (node.start_mark.line + 1, node.start_mark.column + 1)
    if isinstance(node, yaml.MappingNode):
        result: dict[str, Any] = {}
        first_seen: dict[str, int] = {}
        for key_node, value_node in node.value:
            key = loader.construct_object(key_node) if isinstance(key_node, yaml.ScalarNode) else None
            line = key_node.start_mark.line + 1
            where = f"{source}:{line}:{key_node.start_mark.column + 1}"
            if not isinstance(key, str):
                raise SpecError(f"{where}: {_dotted(path) or 'top level'}: keys must be names, got {key!r}")
            if key in first_seen:
                raise SpecError(
                    f"{where}: {_dotted(path + (key,))}: duplicate key '{key}' (first given on line {first_seen[key]})"
                )
            first_seen[key] = line
            result[key] = _construct(value_node, path + (key,), marks, loader, source)
        return result
    if isinstance(node, yaml.SequenceNode):
        return [_construct(item, path + (i,), marks, loader, source) for i, item in enumerate(node.value)]
    return loader.construct_object(node)


def _dotted(path: tuple) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def read_text(path: Path) -> str:
    """The spec file's text, or a SpecError for a missing, directory or binary file."""
    if not path.exists():
        raise SpecError(f"{path}: no such file")
    if path.is_dir():
        raise SpecError(f"{path}: is a directory, not a spec file")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SpecError(f"{path}: cannot be read ({exc.strerror})") from None
    if b"\x00" in raw:
        raise SpecError(f"{path}: is a binary file, not a YAML spec")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(f"{path}: is not UTF-8 text (byte {exc.start}); is it a binary file?") from None


def parse_yaml(text: str, source: str) -> tuple[dict, Marks]:
    """Parse YAML text into plain data and the line/column of every value."""
    try:
        node = yaml.compose(text, Loader=_Loader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark else source
        problem = exc.problem or exc.context or "unreadable YAML"
        raise SpecError(f"{where}: YAML syntax error: {problem}") from None
    except yaml.YAMLError as exc:
        raise SpecError(f"{source}: YAML syntax error: {exc}") from None
    if node is None:
        raise SpecError(f"{source}: the file is empty; `cdm init FILE` writes a starter spec")
    if not isinstance(node, yaml.MappingNode):
        raise SpecError(f"{source}:{node.start_mark.line + 1}: the spec must be a mapping of keys, such as `plant:`")
    marks: Marks = {}
    try:
        data = _construct(node, (), marks, _Loader(""), source)
    except yaml.YAMLError as exc:
        raise SpecError(f"{source}: unreadable value: {exc}") from None
    return data, marks


# -- value types ----------------------------------------------------------------
def _finite_number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"expected a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"expected a finite number, got {value}")
    return float(value)


Number = Annotated[float, BeforeValidator(_finite_number)]
# The bound comes before the validator so that it lands in the JSON Schema as exclusiveMinimum.
Positive = Annotated[float, Field(gt=0), BeforeValidator(_finite_number)]
NonNegative = Annotated[float, Field(ge=0), BeforeValidator(_finite_number)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PlantSpec(_Strict):
    """The physical drive (Jm, Jl, Ks), the measured one (Jm or J with omega_a, omega_r or
    f_a_hz, f_r_hz), or the normalized model (13) (q alone); cs and bl with any of them."""

    Jm: Optional[Positive] = Field(None, description="motor (drive-side) inertia, kg m^2")
    Jl: Optional[Positive] = Field(None, description="load inertia, kg m^2")
    Ks: Optional[Positive] = Field(None, description="shaft stiffness, N m/rad")
    q: Optional[Annotated[float, Field(gt=0, lt=1), BeforeValidator(_finite_number)]] = Field(
        None, description="inertia ratio Jm/(Jm+Jl) of the normalized model (13), with w_a = 1"
    )
    J: Optional[Positive] = Field(None, description="measured form: total inertia Jm + Jl, kg m^2 (instead of Jm)")
    omega_a: Optional[Positive] = Field(None, description="measured form: anti-resonance, rad/s")
    omega_r: Optional[Positive] = Field(None, description="measured form: resonance, rad/s")
    f_a_hz: Optional[Positive] = Field(None, description="measured form: anti-resonance, Hz (instead of omega_a)")
    f_r_hz: Optional[Positive] = Field(None, description="measured form: resonance, Hz (instead of omega_r)")
    cs: NonNegative = Field(0.0, description="shaft damping, N m s/rad (the design ignores it; `actual` does not)")
    bl: NonNegative = Field(0.0, description="load viscous friction, N m s/rad")

    @model_validator(mode="after")
    def _one_form(self) -> "PlantSpec":
        given = [k for k in ("q", "Jm", "Jl", "Ks", "J", "omega_a", "omega_r", "f_a_hz", "f_r_hz")
                 if getattr(self, k) is not None]
        measured = [k for k in ("J", "omega_a", "omega_r", "f_a_hz", "f_r_hz") if k in given]
        if self.q is not None and len(given) > 1:
            raise ValueError("give either q alone (normalized) or Jm, Jl and Ks (physical), not both: "
                             f"found q and {', '.join(k for k in given if k != 'q')}")
        if measured:
            physical = [k for k in ("Jl", "Ks") if k in given]
            if physical:
                raise ValueError(f"the measured form (Jm or J with omega_a, omega_r) derives Jl and Ks; "
                                 f"found {', '.join(physical)} beside {', '.join(measured)}: give one form")
            if (self.Jm is None) == (self.J is None):
                raise ValueError("the measured form needs exactly one of Jm and J = Jm + Jl")
            rad = (self.omega_a is not None, self.omega_r is not None)
            hz = (self.f_a_hz is not None, self.f_r_hz is not None)
            if not ((all(rad) and not any(hz)) or (all(hz) and not any(rad))):
                raise ValueError("the measured form needs omega_a and omega_r (rad/s) or f_a_hz and f_r_hz (Hz), "
                                 "both of one pair and nothing of the other")
            wa, wr = self.resonances
            if not wa < wr:
                raise ValueError(f"the anti-resonance {wa:.6g} rad/s must lie below the resonance {wr:.6g} rad/s")
            with np.errstate(all="ignore"):  # numpy floats: overflow gives inf, not an exception
                wa64, wr64 = np.float64(wa), np.float64(wr)
                q = (wa64 / wr64) ** 2
                jm = np.float64(self.Jm) if self.Jm is not None else q * np.float64(self.J)
                jl = jm * (1.0 / q - 1.0) if q > 0 else np.inf
                ks = jl * wa64**2
            if not (q > 0 and all(0 < v < math.inf for v in (jm, jl, ks))):
                raise ValueError(f"omega_a/omega_r = {wa / wr:.3g} with this inertia gives Jm, Jl, Ks outside "
                                 "floating point: check the units")
            return self
        if self.q is None and len(given) < 3:
            missing = [k for k in ("Jm", "Jl", "Ks") if getattr(self, k) is None]
            raise ValueError(
                f"missing {', '.join(missing)}: the physical form needs Jm, Jl and Ks; the measured form Jm "
                "(or J) with omega_a and omega_r; the normalized form q"
            )
        return self

    @property
    def form(self) -> str:
        if self.q is not None:
            return "normalized"
        return "measured" if self.Jl is None else "physical"

    @property
    def resonances(self) -> tuple[float, float]:
        """(omega_a, omega_r) in rad/s of the measured form."""
        if self.omega_a is not None:
            return self.omega_a, self.omega_r
        return 2 * math.pi * self.f_a_hz, 2 * math.pi * self.f_r_hz

    def physical(self) -> dict[str, float]:
        """Jm, Jl, Ks of the drive (derived from the resonances in the measured form)."""
        if self.form == "measured":
            from .core.drive import DrivePlant

            drive = DrivePlant.from_resonances(*self.resonances, Jm=self.Jm, J=self.J)
            return {"Jm": drive.Jm, "Jl": drive.Jl, "Ks": drive.Ks}
        return {"Jm": self.Jm, "Jl": self.Jl, "Ks": self.Ks}

    def to_plant(self) -> TwoMassPlant:
        if self.q is not None:
            return TwoMassPlant.from_q(self.q)
        return TwoMassPlant(**self.physical())

    @property
    def fields(self) -> tuple[str, ...]:
        """The fields that define this plant: ("q",) or ("Jm", "Jl", "Ks")."""
        return ("q",) if self.q is not None else ("Jm", "Jl", "Ks")

    def check_parameter(self, parameter: str) -> None:
        if parameter not in self.fields:
            raise SpecError(f"--param {parameter}: this spec's plant is given by {', '.join(self.fields)}")

    def family(self, parameter: str, values) -> TwoMassPlant:
        """This plant with one field replaced by an array of values, the others held."""
        self.check_parameter(parameter)
        if parameter == "q":
            if not all(0.0 < v < 1.0 for v in (values.min(), values.max())):
                raise SpecError("--param q: the values must lie in (0, 1)")
            return TwoMassPlant.from_q(values)
        held = self.physical()
        held[parameter] = values
        return TwoMassPlant(**held)


class TargetSpec(_Strict):
    rise_time: Positive = Field(description="wanted 10-90 % rise time of the output speed, s")
    output: Literal["load", "drive"] = Field("load", description="which speed the rise time refers to")


class RequirementsSpec(_Strict):
    """Limits checked after the design; a failed one makes `cdm design` exit 1."""

    overshoot_max_pct: Optional[NonNegative] = Field(None, description="largest overshoot of the target output, %")
    settling_time_max_s: Optional[Positive] = Field(None, description="largest 2 % settling time of the target output, s")
    phase_margin_min_deg: Optional[Positive] = Field(None, description="smallest phase margin of the loop (35), deg")
    gain_margin_min: Optional[Positive] = Field(None, description="smallest upper gain margin (a factor, not dB)")
    ms_max: Optional[Positive] = Field(None, description="largest max|S(jw)|")
    mt_max: Optional[Positive] = Field(None, description="largest max|T(jw)|")


class ActuatorSpec(_Strict):
    torque_lag_s: NonNegative = Field(0.0, description="torque loop as 1/(T s + 1), s")
    torque_max: Optional[Positive] = Field(None, description="motor torque limit for `cdm simulate`, N m")


class SensorSpec(_Strict):
    delay_s: NonNegative = Field(0.0, description="speed measurement delay, s (exact in the margins)")


class DisturbanceSpec(_Strict):
    load_torque: Number = Field(1.0, description="step of the load torque for the disturbance figures, N m")

    @field_validator("load_torque")
    @classmethod
    def _nonzero(cls, value: float) -> float:
        if value == 0:
            raise ValueError("a load-torque step of 0 shows nothing; give a non-zero value")
        return value


class DesignSpec(_Strict):
    """A two-mass drive, its controller family and its design goal (`cdm design`, `tune`, `vary`, `sweep-q`)."""

    name: Optional[str] = Field(None, description="a short name shown in the report")
    description: Optional[str] = Field(None, description="free text")
    plant: PlantSpec
    controller: Literal["m-ipd", "i-pd", "ip"] = Field(
        "m-ipd", description="controller family: m-IPD of paper 000, I-PD (Td = 0) or IP (Kd = Td = 0)"
    )
    free: list[Literal["gamma3", "gamma4"]] = Field(
        [], description="m-IPD ratios set by tau instead of assigned: [gamma4] (tau then comes from "
        "target.rise_time) or [gamma3, gamma4] (for cdm tune, which also searches gamma3)"
    )
    gamma: Optional[list[Positive]] = Field(
        None,
        description="assigned ratios, gamma_1 first: 4 for m-ipd (3 with gamma4 free), 3 for i-pd, 2 for ip; "
        "default the nominal [2.5, 2, 2, ...]",
    )
    target: Optional[TargetSpec] = None
    requirements: RequirementsSpec = Field(default_factory=RequirementsSpec)
    actuator: ActuatorSpec = Field(default_factory=ActuatorSpec)
    sensor: SensorSpec = Field(default_factory=SensorSpec)
    disturbance: DisturbanceSpec = Field(default_factory=DisturbanceSpec)

    def to_drive(self):
        """The drive as built (core.drive.DrivePlant): the design's plant with cs, bl, lag and delay."""
        from .core.drive import DrivePlant

        plant = self.plant.to_plant()
        return DrivePlant(Jm=float(plant.Jm), Jl=float(plant.Jl), Ks=float(plant.Ks), cs=self.plant.cs,
                          bl=self.plant.bl, torque_lag_s=self.actuator.torque_lag_s, delay_s=self.sensor.delay_s)

    @field_validator("free")
    @classmethod
    def _free_needs_mipd(cls, value: list[str], info: ValidationInfo) -> list[str]:
        if value and info.data.get("controller", "m-ipd") != "m-ipd":
            raise ValueError("free ratios apply to the m-ipd controller only")
        if value and sorted(set(value)) not in (["gamma4"], ["gamma3", "gamma4"]) or len(set(value)) != len(value):
            raise ValueError("free is [gamma4] or [gamma3, gamma4]: the highest-index ratios follow tau")
        return sorted(value)

    @field_validator("gamma")
    @classmethod
    def _ratio_count(cls, value: list[float] | None, info: ValidationInfo) -> list[float] | None:
        controller = info.data.get("controller", "m-ipd")
        wanted = RATIO_COUNT[controller] - len(info.data.get("free") or [])
        if value is not None and len(value) != wanted:
            names = ", ".join(f"gamma_{i}" for i in range(1, wanted + 1))
            free = {1: " (gamma_4 is free)", 2: " (gamma_3 and gamma_4 are free)"}.get(len(info.data.get("free") or []), "")
            raise ValueError(f"the {controller} controller takes {wanted} ratios {names}{free}, got {len(value)}")
        return value

    @property
    def ratios(self) -> list[float]:
        """The assigned ratios, the family's nominal ones when the spec gives none."""
        if self.gamma is not None:
            return list(self.gamma)
        return list(DEFAULT_GAMMA[self.controller][: RATIO_COUNT[self.controller] - len(self.free)])

    def design(self):
        """The design this spec asks for: (TwoMassDesign, reachable rise-time range or None)."""
        from .core.families import design_two_mass

        target = self.target
        return design_two_mass(self.plant.to_plant(), self.controller, self.ratios, self.free,
                               target.rise_time if target else None, target.output if target else "load")

    def to_target(self) -> Target | None:
        return None if self.target is None else Target(self.target.rise_time, self.target.output)

    def to_requirements(self) -> Requirements:
        return Requirements(**self.requirements.model_dump())


# -- validation messages ------------------------------------------------------------
def _model_at(model: type[BaseModel], path: tuple) -> type[BaseModel] | None:
    for part in path:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        candidates = [field.annotation, *get_args(field.annotation)]
        nested = [c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)]
        if not nested:
            return None
        model = nested[0]
    return model


def _message(error: dict, model: type[BaseModel]) -> str:
    loc = tuple(error["loc"])
    if error["type"] == "extra_forbidden":
        parent = _model_at(model, loc[:-1])
        known = list(parent.model_fields) if parent else []
        close = difflib.get_close_matches(str(loc[-1]), known, n=1, cutoff=0.5)
        hint = f"; did you mean '{close[0]}'?" if close else (f"; known keys: {', '.join(known)}" if known else "")
        return f"unknown key '{loc[-1]}'{hint}"
    if error["type"] == "missing":
        return "required field is missing"
    text = error["msg"]
    return text[len("Value error, "):] if text.startswith("Value error, ") else text


def validate(data: dict, marks: Marks, model: type[BaseModel], source: str) -> BaseModel:
    """Validate parsed YAML against a model; every error becomes one `file:line:col: field: message` line."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        lines = []
        for error in exc.errors():
            loc = tuple(error["loc"])
            known = loc
            while known and known not in marks:
                known = known[:-1]
            line, column = marks.get(known, (1, 1))
            field = _dotted(loc) or "spec"
            lines.append(f"{source}:{line}:{column}: {field}: {_message(error, model)}")
        raise SpecError("\n".join(lines)) from None


def load_design_spec(path: Path) -> DesignSpec:
    source = str(path)
    data, marks = parse_yaml(read_text(path), source)
    return validate(data, marks, DesignSpec, source)


def design_schema(model: type[BaseModel] | None = None) -> dict:
    """JSON Schema (draft-07) of a spec model (the design spec by default), for editors."""
    schema = (model or DesignSpec).model_json_schema(ref_template="#/definitions/{model}")
    definitions = schema.pop("$defs", {})
    result = {"$schema": "http://json-schema.org/draft-07/schema#", **schema}
    if definitions:
        result["definitions"] = definitions
    return result


# -- general SISO loops (`cdm solve`, `cdm loop`) ------------------------------------
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _coefficient(value: Any) -> Any:
    """A controller coefficient: a finite number (fixed) or a name (an unknown)."""
    if isinstance(value, str):
        if not _NAME.match(value) or value == "free":
            raise ValueError(f"expected a number or a name such as k1, got {value!r}")
        return value
    return _finite_number(value)


def _root(value: Any) -> complex:
    if isinstance(value, str):
        try:
            root = complex(value.replace(" ", ""))
        except ValueError:
            raise ValueError(f"expected a number or a complex number such as -1+2j, got {value!r}") from None
        if not (math.isfinite(root.real) and math.isfinite(root.imag)):
            raise ValueError(f"expected a finite root, got {value!r}")
        return root
    return complex(_finite_number(value))


Coefficient = Annotated[Any, BeforeValidator(_coefficient), Field(json_schema_extra={"type": ["number", "string"]})]
Root = Annotated[Any, BeforeValidator(_root), Field(json_schema_extra={"type": ["number", "string"]})]
Ratio = Annotated[Any, BeforeValidator(lambda v: v if v == "free" else _positive_ratio(v)),
                  Field(json_schema_extra={"anyOf": [{"type": "number", "exclusiveMinimum": 0}, {"const": "free"}]})]


def _positive_ratio(value: Any) -> float:
    number = _finite_number(value)
    if not number > 0:
        raise ValueError(f"a ratio must be positive (or `free`), got {number}")
    return number


def _polynomial_from_roots(roots: list[complex], gain: float) -> list[float]:
    coefficients = gain * np.poly(roots) if roots else np.array([gain])
    if np.max(np.abs(np.imag(coefficients)), initial=0.0) > 1e-9 * np.max(np.abs(coefficients)):
        raise ValueError("complex zeros and poles must come in conjugate pairs")
    return [float(c) for c in np.real(coefficients)]


class TransferSpec(_Strict):
    """A plant as `num` and `den` (highest power first), or as `zeros`, `poles` and `gain`."""

    num: Optional[list[Number]] = Field(None, description="B_p, highest power first")
    den: Optional[list[Number]] = Field(None, description="A_p, highest power first")
    zeros: Optional[list[Root]] = Field(None, description="zeros; complex ones as strings such as -1+2j")
    poles: Optional[list[Root]] = Field(None, description="poles; complex ones as strings such as -1+2j")
    gain: Optional[Number] = Field(None, description="gain k of B_p = k prod(s - z_i), A_p = prod(s - p_i)")

    @model_validator(mode="after")
    def _one_form(self) -> "TransferSpec":
        polynomial = self.num is not None or self.den is not None
        factored = self.zeros is not None or self.poles is not None or self.gain is not None
        if polynomial and factored:
            raise ValueError("give either num and den, or zeros, poles and gain, not both")
        if polynomial and (self.num is None or self.den is None):
            raise ValueError("the polynomial form needs both num and den")
        if not polynomial and self.poles is None:
            raise ValueError("give num and den, or poles (with zeros and gain)")
        numerator, denominator = self.polynomials()
        if not any(numerator) or not any(denominator):
            raise ValueError("num and den must not be zero")
        if len(np.trim_zeros(numerator, "f")) > len(np.trim_zeros(denominator, "f")):
            raise ValueError("the plant must be proper: deg num <= deg den")
        return self

    def polynomials(self) -> tuple[list[float], list[float]]:
        if self.num is not None:
            return list(self.num), list(self.den)
        gain = 1.0 if self.gain is None else self.gain
        return _polynomial_from_roots(self.zeros or [], gain), _polynomial_from_roots(self.poles, 1.0)


class ControllerPolynomials(_Strict):
    Ac: list[Coefficient] = Field(description="A_c, highest power first; numbers are fixed, names unknown")
    Bc: list[Coefficient] = Field(description="B_c, highest power first; numbers are fixed, names unknown")


class LoopSpec(_Strict):
    """A SISO plant and a two-parameter controller (paper 001, Fig. 1): `cdm solve`, `cdm loop`."""

    name: Optional[str] = None
    description: Optional[str] = None
    plant: TransferSpec
    controller: ControllerPolynomials
    gamma: Optional[list[Ratio]] = Field(None, description="assigned ratios gamma_1 first; `free` leaves one open")
    tau: Optional[Positive] = Field(None, description="assigned tau = a1/a0; omitted: it follows from the plant")

    def ratios(self) -> list[float | None]:
        return [None if g == "free" else float(g) for g in (self.gamma or [])]

    def unknowns(self) -> list[str]:
        """The controller coefficients given as names."""
        return [c for c in self.controller.Ac + self.controller.Bc if isinstance(c, str)]


def load_loop_spec(path: Path) -> LoopSpec:
    source = str(path)
    data, marks = parse_yaml(read_text(path), source)
    return validate(data, marks, LoopSpec, source)
