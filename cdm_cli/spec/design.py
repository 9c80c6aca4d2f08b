"""The design spec of a two-mass drive (`cdm design`, `sweep-q`, `tune`, `vary`, `simulate`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

import numpy as np
from pydantic import BaseModel, BeforeValidator, Field, ValidationInfo, field_validator, model_validator

from ..core.drive.assessment import Requirements, Target
from ..core.drive.families import DEFAULT_GAMMA, RATIO_COUNT
from ..core.drive.twomass import TwoMassPlant
from ..errors import SpecError
from .fields import NonNegative, Number, Positive, StrictModel, finite_number
from .loader import parse_yaml, read_text, source_name, validate

if TYPE_CHECKING:
    from ..core.drive.as_built import DrivePlant
    from ..core.numerics.arrays import Elementwise


class PlantSpec(StrictModel):
    """The physical drive (Jm, Jl, Ks), the measured one (Jm or J with omega_a, omega_r or
    f_a_hz, f_r_hz), or the normalized model (13) (q alone); cs and bl with any of them."""

    Jm: Positive | None = Field(None, description="motor (drive-side) inertia, kg m^2")
    Jl: Positive | None = Field(None, description="load inertia, kg m^2")
    Ks: Positive | None = Field(None, description="shaft stiffness, N m/rad")
    q: Annotated[float, Field(gt=0, lt=1), BeforeValidator(finite_number)] | None = Field(
        None, description="inertia ratio Jm/(Jm+Jl) of the normalized model (13), with w_a = 1"
    )
    J: Positive | None = Field(None, description="measured form: total inertia Jm + Jl, kg m^2 (instead of Jm)")
    omega_a: Positive | None = Field(None, description="measured form: anti-resonance, rad/s")
    omega_r: Positive | None = Field(None, description="measured form: resonance, rad/s")
    f_a_hz: Positive | None = Field(None, description="measured form: anti-resonance, Hz (instead of omega_a)")
    f_r_hz: Positive | None = Field(None, description="measured form: resonance, Hz (instead of omega_r)")
    cs: NonNegative = Field(0.0, description="shaft damping, N m s/rad (the design ignores it; `actual` does not)")
    bl: NonNegative = Field(0.0, description="load viscous friction, N m s/rad")

    @model_validator(mode="after")
    def _one_form(self) -> PlantSpec:
        given = [
            k
            for k in ("q", "Jm", "Jl", "Ks", "J", "omega_a", "omega_r", "f_a_hz", "f_r_hz")
            if getattr(self, k) is not None
        ]
        measured = [k for k in ("J", "omega_a", "omega_r", "f_a_hz", "f_r_hz") if k in given]
        if self.q is not None and len(given) > 1:
            raise ValueError(
                "give either q alone (normalized) or Jm, Jl and Ks (physical), not both: "
                f"found q and {', '.join(k for k in given if k != 'q')}"
            )
        if measured:
            physical = [k for k in ("Jl", "Ks") if k in given]
            if physical:
                raise ValueError(
                    f"the measured form (Jm or J with omega_a, omega_r) derives Jl and Ks; "
                    f"found {', '.join(physical)} beside {', '.join(measured)}: give one form"
                )
            if (self.Jm is None) == (self.J is None):
                raise ValueError("the measured form needs exactly one of Jm and J = Jm + Jl")
            rad = (self.omega_a is not None, self.omega_r is not None)
            hz = (self.f_a_hz is not None, self.f_r_hz is not None)
            if not ((all(rad) and not any(hz)) or (all(hz) and not any(rad))):
                raise ValueError(
                    "the measured form needs omega_a and omega_r (rad/s) or f_a_hz and f_r_hz (Hz), "
                    "both of one pair and nothing of the other"
                )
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
                raise ValueError(
                    f"omega_a/omega_r = {wa / wr:.3g} with this inertia gives Jm, Jl, Ks outside "
                    "floating point: check the units"
                )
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
        if self.omega_a is not None and self.omega_r is not None:
            return self.omega_a, self.omega_r
        if self.f_a_hz is not None and self.f_r_hz is not None:
            return 2 * math.pi * self.f_a_hz, 2 * math.pi * self.f_r_hz
        raise ValueError("not the measured form: no resonances")  # _one_form admits no such plant

    def physical(self) -> dict[str, float]:
        """Jm, Jl, Ks of the drive (derived from the resonances in the measured form)."""
        if self.form == "measured":
            from ..core.drive.as_built import DrivePlant

            drive = DrivePlant.from_resonances(*self.resonances, Jm=self.Jm, J=self.J)
            return {"Jm": drive.Jm, "Jl": drive.Jl, "Ks": drive.Ks}
        if self.Jm is None or self.Jl is None or self.Ks is None:  # _one_form admits no such plant
            raise ValueError("not the physical form: Jm, Jl and Ks are not all given")
        return {"Jm": self.Jm, "Jl": self.Jl, "Ks": self.Ks}

    def to_plant(self) -> TwoMassPlant:
        if self.q is not None:
            return TwoMassPlant.from_q(self.q)
        held = self.physical()
        return TwoMassPlant(Jm=held["Jm"], Jl=held["Jl"], Ks=held["Ks"])

    @property
    def fields(self) -> tuple[str, ...]:
        """The fields that define this plant: ("q",) or ("Jm", "Jl", "Ks")."""
        return ("q",) if self.q is not None else ("Jm", "Jl", "Ks")

    def check_parameter(self, parameter: str) -> None:
        """SpecError (saying why, without naming the parameter) unless it is one of `fields`."""
        if parameter not in self.fields:
            raise SpecError(f"this spec's plant is given by {', '.join(self.fields)}")

    def family(self, parameter: str, values) -> TwoMassPlant[Elementwise]:
        """This plant with one field replaced by an array of values, the others held."""
        self.check_parameter(parameter)
        if parameter == "q":
            if not all(0.0 < v < 1.0 for v in (values.min(), values.max())):
                raise SpecError("the values must lie in (0, 1)")
            return TwoMassPlant.from_q(values)
        held: dict[str, Elementwise] = dict(self.physical())
        held[parameter] = values
        return TwoMassPlant(Jm=held["Jm"], Jl=held["Jl"], Ks=held["Ks"])


class TargetSpec(StrictModel):
    rise_time: Positive = Field(description="wanted 10-90 % rise time of the output speed, s")
    output: Literal["load", "drive"] = Field("load", description="which speed the rise time refers to")


class RequirementsSpec(StrictModel):
    """Limits checked on the design, the sampled loop, each variation (vary) and the search (tune); a failed one exits 1."""

    overshoot_max_pct: NonNegative | None = Field(None, description="largest overshoot of the target output, %")
    settling_time_max_s: Positive | None = Field(None, description="largest 2 % settling time of the target output, s")
    phase_margin_min_deg: Positive | None = Field(None, description="smallest phase margin of the loop (35), deg")
    gain_margin_min: Positive | None = Field(None, description="smallest upper gain margin (a factor, not dB)")
    ms_max: Positive | None = Field(None, description="largest max|S(jw)|")
    mt_max: Positive | None = Field(None, description="largest max|T(jw)|")


class ActuatorSpec(StrictModel):
    torque_lag_s: NonNegative = Field(0.0, description="torque loop as 1/(T s + 1), s")
    torque_max: Positive | None = Field(None, description="motor torque limit for `cdm simulate`, N m")


class SensorSpec(StrictModel):
    delay_s: NonNegative = Field(0.0, description="speed measurement delay, s (exact in the margins)")


MAX_COMPUTATION_DELAY = 1000  # samples


def _whole_samples(value):
    """A whole number of samples (an int, or a float with no fraction); bools and text refused."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(value)
        or value != int(value)
    ):
        raise ValueError(f"expected a whole number of samples, got {value!r}")
    return int(value)


class SamplingSpec(StrictModel):
    computation_delay: Annotated[int, Field(ge=0, le=MAX_COMPUTATION_DELAY), BeforeValidator(_whole_samples)] | None = (
        Field(
            None,
            description="samples from the speed measurement to the torque command's application, for "
            "`--sample-time` (cdm simulate, cdm export); default 1, 0 allowed",
        )
    )


class DisturbanceSpec(StrictModel):
    load_torque: Number = Field(1.0, description="step of the load torque for the disturbance figures, N m")

    @field_validator("load_torque")
    @classmethod
    def _nonzero(cls, value: float) -> float:
        if value == 0:
            raise ValueError("a load-torque step of 0 shows nothing; give a non-zero value")
        return value


AS_BUILT_FIELDS = ("plant.cs", "plant.bl", "actuator.torque_lag_s", "sensor.delay_s")


class DesignSpec(StrictModel):
    """A two-mass drive, its controller family and its design goal (`cdm design`, `tune`, `vary`, `sweep-q`)."""

    name: str | None = Field(None, description="a short name shown in the report")
    description: str | None = Field(None, description="free text")
    plant: PlantSpec
    controller: Literal["m-ipd", "i-pd", "ip"] = Field(
        "m-ipd", description="controller family: m-IPD of paper 000, I-PD (Td = 0) or IP (Kd = Td = 0)"
    )
    free: list[Literal["gamma3", "gamma4"]] = Field(
        [],
        description="m-IPD ratios set by tau instead of assigned: [gamma4] (tau then comes from "
        "target.rise_time) or [gamma3, gamma4] (for cdm tune, which also searches gamma3)",
    )
    gamma: list[Positive] | None = Field(
        None,
        description="assigned ratios, gamma_1 first: 4 for m-ipd (3 with gamma4 free), 3 for i-pd, 2 for ip; "
        "default the nominal [2.5, 2, 2, ...]",
    )
    target: TargetSpec | None = None
    requirements: RequirementsSpec = Field(default_factory=RequirementsSpec)
    actuator: ActuatorSpec = Field(default_factory=ActuatorSpec)
    sensor: SensorSpec = Field(default_factory=SensorSpec)
    sampling: SamplingSpec = Field(default_factory=SamplingSpec)
    disturbance: DisturbanceSpec = Field(default_factory=DisturbanceSpec)

    def to_drive(self) -> DrivePlant:
        """The drive as built (core.drive.as_built.DrivePlant): the design's plant with cs, bl, lag and delay."""
        from ..core.drive.as_built import DrivePlant

        plant = self.plant.to_plant()
        return DrivePlant(
            Jm=float(plant.Jm),
            Jl=float(plant.Jl),
            Ks=float(plant.Ks),
            cs=self.plant.cs,
            bl=self.plant.bl,
            torque_lag_s=self.actuator.torque_lag_s,
            delay_s=self.sensor.delay_s,
        )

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
            free = {1: " (gamma_4 is free)", 2: " (gamma_3 and gamma_4 are free)"}.get(
                len(info.data.get("free") or []), ""
            )
            raise ValueError(f"the {controller} controller takes {wanted} ratios {names}{free}, got {len(value)}")
        return value

    @property
    def ratios(self) -> list[float]:
        """The assigned ratios, the family's nominal ones when the spec gives none."""
        if self.gamma is not None:
            return list(self.gamma)
        return list(DEFAULT_GAMMA[self.controller][: RATIO_COUNT[self.controller] - len(self.free)])

    def to_target(self) -> Target | None:
        return None if self.target is None else Target(self.target.rise_time, self.target.output)

    def given_fields(self) -> list[str]:
        """The dotted names of the fields whose value is not their default (a default value means
        the same as a field left out), e.g. plant.cs, actuator.torque_lag_s, requirements.ms_max."""
        given = []
        for section in ("plant", "target", "requirements", "actuator", "sensor", "disturbance"):
            model = getattr(self, section)
            if model is None:
                continue
            for name, field in type(model).model_fields.items():
                default = None if field.is_required() else field.get_default(call_default_factory=True)
                if getattr(model, name) != default:
                    given.append(f"{section}.{name}")
        return given + [
            name
            for name in ("controller", "free", "gamma")
            if getattr(self, name) != type(self).model_fields[name].get_default(call_default_factory=True)
        ]

    def refuse(self, fields, command: str, why: str) -> None:
        """SpecError (exit 2) naming the fields of `fields` (dotted names) that this spec gives:
        `command` cannot use them, for the reason `why`. The rule: a command uses every field
        of a spec or refuses it by name, never ignores it silently."""
        given = [f for f in self.given_fields() if f in fields]
        if given:
            raise SpecError(
                f"{command} cannot use {', '.join(given)} of this spec: {why}; remove "
                f"{'it' if len(given) == 1 else 'them'} from the spec, or use `cdm design`"
            )

    def target_used_by_design(self) -> bool:
        """Whether the target sets the design (tau from the rise time, free ratios), not only checks it."""
        return bool(self.free)

    def to_requirements(self) -> Requirements:
        return Requirements(**self.requirements.model_dump())


def load_design_spec(path: Path) -> DesignSpec:
    source = source_name(path)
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
