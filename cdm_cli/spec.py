"""YAML specs: pydantic models, and loading with file:line:col error messages.

PyYAML follows YAML 1.1, where `Jm: 4.016e-3` is a string, `010` is 8, `1:30` is 90,
`on` is true, and duplicate keys silently keep the last value. The loader here
resolves scalars by the YAML 1.2 core schema, builds plain data only, rejects
duplicate keys, bounds what a file can make it do (size, values, depth, digits),
and remembers where every value stood so that a validation error can name the line.
"""

from __future__ import annotations

import difflib
import math
import re
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union, get_args

import numpy as np
import yaml
from yaml.composer import Composer
from yaml.parser import Parser
from yaml.reader import Reader
from yaml.resolver import BaseResolver
from yaml.scanner import Scanner
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from .core.assessment import Requirements, Target
from .core.families import DEFAULT_GAMMA, RATIO_COUNT
from .core.twomass import TwoMassPlant
from .errors import SpecError
from .files import MAX_INPUT_BYTES, input_name, read_input



# -- YAML reading -------------------------------------------------------------
# Limits on what a spec may make the loader do. A real spec has a few dozen values,
# four levels of nesting and a few kilobytes; these leave a wide margin and still stop
# an alias bomb (a 478-byte file expands to 10^9 values) or a 50 MB file at once.
MAX_SPEC_BYTES = MAX_INPUT_BYTES
MAX_VALUES = 10_000  # nodes composed, and values built with every alias expanded
MAX_DEPTH = 32  # levels of nested mappings and lists
MAX_INT_DIGITS = 400  # digits of an integer; any integer must also fit in a double
MAX_KEY_LENGTH = 100  # characters in a key
MAX_MESSAGES = 20  # validation problems listed, one line each

_STR = "tag:yaml.org,2002:str"
_INT = "tag:yaml.org,2002:int"
_FLOAT = "tag:yaml.org,2002:float"
_BOOL = "tag:yaml.org,2002:bool"
_NULL = "tag:yaml.org,2002:null"
_SEQ = "tag:yaml.org,2002:seq"
_MAP = "tag:yaml.org,2002:map"

# The YAML 1.2 core schema (YAML 1.2.2, section 10.3.2): `010` is 10, `0o17` octal,
# `0x1F` hex; `1:30`, `on`, `yes`, `1_000` and dates are strings, not the YAML 1.1
# sexagesimal numbers, booleans and timestamps of PyYAML's default resolver.
_CORE = {
    _NULL: re.compile(r"null|Null|NULL|~|"),
    _BOOL: re.compile(r"true|True|TRUE|false|False|FALSE"),
    _INT: re.compile(r"[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+"),
    _FLOAT: re.compile(r"[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
                       r"|[-+]?(?:\.inf|\.Inf|\.INF)|\.nan|\.NaN|\.NAN"),
}
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f]")
_SURROGATE = re.compile("[\ud800-\udfff]")


class _Loader(Reader, Scanner, Parser, Composer, BaseResolver):
    """PyYAML's reader, scanner, parser and composer with the YAML 1.2 core resolver.

    There is no PyYAML constructor at all: `_construct` below turns the node tree into
    str, int, float, bool, None, lists and dicts and refuses every other tag, so no tag
    can construct a Python object. Composing counts nodes and depth, refusing a spec
    beyond MAX_VALUES or MAX_DEPTH before it is built.
    """

    yaml_implicit_resolvers: dict = {}

    def __init__(self, text: str, source: str):
        Reader.__init__(self, text)
        Scanner.__init__(self)
        Parser.__init__(self)
        Composer.__init__(self)
        BaseResolver.__init__(self)
        self.source = source
        self.nodes = 0
        self.depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            return super().compose_node(parent, index)  # a reference to a node already composed
        mark = self.peek_event().start_mark
        self.nodes += 1
        if self.nodes > MAX_VALUES:
            raise SpecError(f"{_where(self.source, mark)}: more than {MAX_VALUES} values; a spec needs far fewer")
        level = 1 if self.check_event(yaml.MappingStartEvent, yaml.SequenceStartEvent) else 0
        self.depth += level
        if self.depth > MAX_DEPTH:
            raise SpecError(f"{_where(self.source, mark)}: nested deeper than {MAX_DEPTH} levels")
        try:
            return super().compose_node(parent, index)
        finally:
            self.depth -= level



def _whole(tag: str) -> re.Pattern:
    return re.compile(rf"(?:{_CORE[tag].pattern})\Z")  # PyYAML calls .match: anchor the end


_Loader.add_implicit_resolver(_NULL, _whole(_NULL), ["~", "n", "N", ""])
_Loader.add_implicit_resolver(_BOOL, _whole(_BOOL), list("tTfF"))
_Loader.add_implicit_resolver(_INT, _whole(_INT), list("-+0123456789"))  # before float: 1 is an int
_Loader.add_implicit_resolver(_FLOAT, _whole(_FLOAT), list("-+0123456789."))

Marks = dict[tuple, tuple[int, int]]


def _where(source: str, mark) -> str:
    return f"{source}:{mark.line + 1}:{mark.column + 1}"


def _shown(value: str, limit: int = 40) -> str:
    return repr(value if len(value) <= limit else value[:limit] + "...")


def _short_tag(tag: str) -> str:
    return "!!" + tag[len("tag:yaml.org,2002:"):] if tag.startswith("tag:yaml.org,2002:") else tag


def _integer(text: str, where: str) -> int:
    digits = text.lstrip("+-")
    base = 10
    if digits[:2] in ("0o", "0x"):
        base, digits = (8 if digits[1] == "o" else 16), digits[2:]
    if len(digits) > MAX_INT_DIGITS:
        raise SpecError(f"{where}: an integer of {len(digits)} digits is out of range")
    value = int(digits, base) * (-1 if text.startswith("-") else 1)
    try:
        float(value)
    except OverflowError:
        raise SpecError(f"{where}: the integer {_shown(text)} is out of the range of a number") from None
    return value


def _scalar(node: yaml.ScalarNode, source: str) -> Any:
    """A scalar node's value by its (resolved or explicit) tag, refusing mismatches and other tags."""
    where = _where(source, node.start_mark)
    tag, text = node.tag, node.value
    surrogate = _SURROGATE.search(text)
    if surrogate:
        raise SpecError(f"{where}: the text holds a lone surrogate U+{ord(surrogate.group()):04X}, "
                        "which cannot be written as UTF-8")
    control = _CONTROL.search(text)
    if control:
        raise SpecError(f"{where}: the text holds the control character U+{ord(control.group()):04X}")
    if tag == _STR:
        return text
    short = _short_tag(tag)
    pattern = _CORE.get(tag)
    if pattern is None:
        raise SpecError(f"{where}: the tag {_shown(short)} is not allowed in a spec "
                        "(only str, int, float, bool, null, lists and mappings)")
    if tag == _FLOAT and not pattern.fullmatch(text) and re.fullmatch(r"[-+]?[0-9]+", text):
        pattern = _CORE[_INT]  # `!!float 1` is the float 1.0
    if not pattern.fullmatch(text):
        raise SpecError(f"{where}: {_shown(text)} is not a valid {short}")
    if tag == _NULL:
        return None
    if tag == _BOOL:
        return text.lower() == "true"
    if tag == _INT:
        return _integer(text, where)
    if text.lower().lstrip("+-") == ".inf":
        return float("-inf") if text.startswith("-") else float("inf")
    if text.lower() == ".nan":
        return float("nan")
    if text.lstrip("+-")[:2] in ("0o", "0x"):
        return float(_integer(text, where))
    return float(text)


class _Building:
    """The state of one `_construct` walk: values built so far, nodes on the current path."""

    def __init__(self, source: str):
        self.source = source
        self.values = 0
        self.open: set[int] = set()


def _construct(node: yaml.Node, path: tuple, marks: Marks, state: _Building) -> Any:
    where = _where(state.source, node.start_mark)
    state.values += 1
    if state.values > MAX_VALUES:
        raise SpecError(f"{where}: the aliases expand to more than {MAX_VALUES} values; a spec needs far fewer")
    if id(node) in state.open:
        raise SpecError(f"{where}: {_dotted(path) or 'top level'}: recursive alias (a value contains itself)")
    if len(path) >= MAX_DEPTH and not isinstance(node, yaml.ScalarNode):  # path: the collections around it
        raise SpecError(f"{where}: nested deeper than {MAX_DEPTH} levels")
    marks.setdefault(path, (node.start_mark.line + 1, node.start_mark.column + 1))
    if isinstance(node, yaml.ScalarNode):
        return _scalar(node, state.source)
    expected = _MAP if isinstance(node, yaml.MappingNode) else _SEQ
    if node.tag != expected:
        raise SpecError(f"{where}: the tag {_shown(_short_tag(node.tag))} is not allowed in a spec "
                        "(only str, int, float, bool, null, lists and mappings)")
    state.open.add(id(node))
    try:
        if isinstance(node, yaml.SequenceNode):
            return [_construct(item, path + (i,), marks, state) for i, item in enumerate(node.value)]
        result: dict[str, Any] = {}
        first_seen: dict[str, int] = {}
        for key_node, value_node in node.value:
            key = _scalar(key_node, state.source) if isinstance(key_node, yaml.ScalarNode) else None
            line = key_node.start_mark.line + 1
            key_where = _where(state.source, key_node.start_mark)
            if not isinstance(key, str):
                raise SpecError(f"{key_where}: {_dotted(path) or 'top level'}: keys must be names, got {key!r}")
            if len(key) > MAX_KEY_LENGTH:
                raise SpecError(f"{key_where}: {_dotted(path) or 'top level'}: a key of {len(key)} characters "
                                f"(at most {MAX_KEY_LENGTH})")
            if key in first_seen:
                raise SpecError(
                    f"{key_where}: {_dotted(path + (key,))}: duplicate key '{key}' (first given on line {first_seen[key]})"
                )
            first_seen[key] = line
            result[key] = _construct(value_node, path + (key,), marks, state)
        return result
    finally:
        state.open.discard(id(node))


def _dotted(path: tuple) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


source_name = input_name  # how messages name a spec: its path, or <stdin> for `-`


def read_text(path: Path) -> str:
    """The spec's text: a regular file of at most 1 MiB, or standard input for `-` (files.read_input).

    Binary or non-UTF-8 content is refused.
    """
    source = source_name(path)
    raw = read_input(path, "spec", MAX_SPEC_BYTES)
    if b"\x00" in raw:
        raise SpecError(f"{source}: is a binary file, not a YAML spec")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(f"{source}: is not UTF-8 text (byte {exc.start}); is it a binary file?") from None


def parse_yaml(text: str, source: str) -> tuple[dict, Marks]:
    """Parse YAML text into plain data and the line/column of every value."""
    loader = None
    try:
        loader = _Loader(text, source)
        node = loader.get_single_node()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = _where(source, mark) if mark else source
        problem = exc.problem or exc.context or "unreadable YAML"
        raise SpecError(f"{where}: YAML syntax error: {problem}") from None
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, exc.position) + 1
        column = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
        raise SpecError(f"{source}:{line}:{column}: the character U+{exc.character:04X} "
                        "is not allowed in YAML") from None
    except yaml.YAMLError as exc:
        raise SpecError(f"{source}: YAML syntax error: {exc}") from None
    except RecursionError:
        raise SpecError(f"{source}: nested too deeply") from None
    finally:
        if loader is not None:
            loader.dispose()
    if node is None:
        raise SpecError(f"{source}: the file is empty; `cdm init FILE` writes a starter spec")
    if not isinstance(node, yaml.MappingNode):
        raise SpecError(f"{source}:{node.start_mark.line + 1}: the spec must be a mapping of keys, such as `plant:`")
    marks: Marks = {}
    try:
        data = _construct(node, (), marks, _Building(source))
    except RecursionError:
        raise SpecError(f"{source}: nested too deeply") from None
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
    """Limits checked on the design, the sampled loop, each variation (vary) and the search (tune); a failed one exits 1."""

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
    kind, ctx, value = error["type"], error.get("ctx") or {}, error.get("input")
    # The reason in our words, never pydantic's ("Input should be ..."), with what was given.
    got = _given(value)
    bounds = {"greater_than": ("above", "gt"), "greater_than_equal": ("at least", "ge"),
              "less_than": ("below", "lt"), "less_than_equal": ("at most", "le")}
    if kind in bounds:
        word, key = bounds[kind]
        return f"must be {word} {_given(ctx.get(key))}, got {got}"
    if kind in ("literal_error", "enum"):
        return f"expected one of {ctx.get('expected', '')}, got {got}"
    named = {"list_type": "a list", "tuple_type": "a list", "dict_type": "a mapping (key: value)",
             "model_type": "a mapping (key: value)", "model_attributes_type": "a mapping (key: value)",
             "string_type": "text", "bool_type": "true or false", "bool_parsing": "true or false",
             "int_type": "a whole number", "int_parsing": "a whole number", "int_from_float": "a whole number",
             "float_type": "a number", "float_parsing": "a number"}
    if kind in named:
        return f"expected {named[kind]}, got {got}"
    text = error["msg"]
    text = text[len("Value error, "):] if text.startswith("Value error, ") else text
    return text.replace("Input should be", "expected")


def _given(value: Any) -> str:
    """What the spec gave, briefly: a mapping or a list by its kind, a scalar as written."""
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    text = f"{value:.12g}" if isinstance(value, float) else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def validate(data: dict, marks: Marks, model: type[BaseModel], source: str) -> BaseModel:
    """Validate parsed YAML against a model; every error becomes one `file:line:col: field: message` line."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        lines = []
        for error in exc.errors():
            loc = tuple(part for part in error["loc"] if part not in _BC_TAGS)
            known = loc
            while known and known not in marks:
                known = known[:-1]
            line, column = marks.get(known, (1, 1))
            field = _dotted(loc) or "spec"
            lines.append(f"{source}:{line}:{column}: {field}: {_message(error, model)}")
        if len(lines) > MAX_MESSAGES:
            lines[MAX_MESSAGES:] = [f"{source}: and {len(lines) - MAX_MESSAGES} more problems"]
        raise SpecError("\n".join(lines)) from None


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


def _plant_coefficient(value: Any) -> Any:
    """A plant coefficient: a finite number, or an arithmetic expression in the spec's parameters."""
    if isinstance(value, str):
        from .expressions import ExpressionError, parse

        try:
            parse(value)
        except ExpressionError as error:
            raise ValueError(f"{value!r}: {error} (column {error.column} of the expression)") from None
        return value
    return _finite_number(value)


PlantCoefficient = Annotated[Any, BeforeValidator(_plant_coefficient),
                             Field(json_schema_extra={"type": ["number", "string"]})]


def _evaluate(coefficients: list, values: dict[str, float]) -> list[float]:
    """Numbers as they are, expressions evaluated with the parameter values (ExpressionError otherwise)."""
    from .expressions import parse

    return [parse(c).evaluate(values) if isinstance(c, str) else float(c) for c in coefficients]


class OutputSpec(_Strict):
    num: list[PlantCoefficient] = Field(min_length=1, description="B_pk of this output, highest power first")


class TransferSpec(_Strict):
    """A plant as `num` and `den` (highest power first), as `zeros`, `poles` and `gain`, or as `den` with
    one numerator per measured output under `outputs`. Coefficients of num and den may be expressions
    in the spec's parameters, such as "k*(m1 + m2)"."""

    num: Optional[list[PlantCoefficient]] = Field(None, description="B_p, highest power first")
    den: Optional[list[PlantCoefficient]] = Field(None, description="A_p, highest power first")
    outputs: Optional[dict[str, OutputSpec]] = Field(
        None, min_length=1, description="several measured outputs, one numerator each (replaces num); the "
        "reference acts on the first")
    disturbances: Optional[dict[str, OutputSpec]] = Field(
        None, min_length=1, description="other inputs w with their own numerators, y = (B_p u + B_d w)/A_p (one "
        "output, num/den form); cdm loop reports their step and impulse responses")
    zeros: Optional[list[Root]] = Field(None, description="zeros; complex ones as strings such as -1+2j")
    poles: Optional[list[Root]] = Field(None, description="poles; complex ones as strings such as -1+2j")
    gain: Optional[Number] = Field(None, description="gain k of B_p = k prod(s - z_i), A_p = prod(s - p_i)")

    @model_validator(mode="after")
    def _one_form(self) -> "TransferSpec":
        if self.disturbances is not None and (self.num is None or self.den is None):
            raise ValueError("disturbances need the num/den form with one output (several outputs would need "
                             "one disturbance numerator per output, which is not supported)")
        polynomial = self.num is not None or self.den is not None or self.outputs is not None
        factored = self.zeros is not None or self.poles is not None or self.gain is not None
        if polynomial and factored:
            raise ValueError("give either num and den, or zeros, poles and gain, not both")
        if self.outputs is not None and self.num is not None:
            raise ValueError("give num (one output) or outputs (several), not both")
        if self.outputs is not None:
            bad = [name for name in self.outputs if not _NAME.match(name)]
            if bad:
                raise ValueError(f"output names must be names such as x or phi, got {bad[0]!r}")
        if polynomial and (self.den is None or (self.num is None and self.outputs is None)):
            raise ValueError("the polynomial form needs den, and num or outputs")
        if not polynomial and self.poles is None:
            raise ValueError("give num and den, or poles (with zeros and gain)")
        if not self.parametric:
            self.check(*self.polynomials_at({}))
            self.check(list(self.disturbances_at({}).values()) or [[1.0]], self.polynomials_at({})[1])
        return self

    @property
    def parametric(self) -> bool:
        """Whether a coefficient is an expression, which needs the parameters to evaluate."""
        numerators = ([o.num for o in (self.outputs or {}).values()] + [d.num for d in (self.disturbances or {}).values()]
                      + [self.num or []])
        return any(isinstance(c, str) for p in numerators + [self.den or []] for c in p)

    @staticmethod
    def check(numerators: list[list[float]], denominator: list[float]) -> None:
        """ValueError unless every numerator and the denominator are non-zero and the plant is proper."""
        if not any(denominator) or not all(any(n) for n in numerators):
            raise ValueError("num and den must not be zero")
        if max(len(np.trim_zeros(n, "f")) for n in numerators) > len(np.trim_zeros(denominator, "f")):
            raise ValueError("the plant must be proper: deg num <= deg den")

    def disturbances_at(self, values: dict[str, float]) -> dict[str, list[float]]:
        """B_d of each disturbance input with the parameters at `values`."""
        return {name: _evaluate(d.num, values) for name, d in (self.disturbances or {}).items()}

    def output_names(self) -> list[str]:
        return list(self.outputs) if self.outputs is not None else ["y"]

    def polynomials_at(self, values: dict[str, float]) -> tuple[list[list[float]], list[float]]:
        """(one numerator per output, den) with the parameters at `values`; ExpressionError if one fails."""
        if self.outputs is not None:
            return [_evaluate(o.num, values) for o in self.outputs.values()], _evaluate(self.den, values)
        if self.num is not None:
            return [_evaluate(self.num, values)], _evaluate(self.den, values)
        gain = 1.0 if self.gain is None else self.gain
        return [_polynomial_from_roots(self.zeros or [], gain)], _polynomial_from_roots(self.poles, 1.0)

    def polynomials(self) -> tuple[list[float], list[float]]:
        """(num, den) of a one-output plant without parameters."""
        numerators, denominator = self.polynomials_at({})
        return numerators[0], denominator


Feedback = Annotated[list[Coefficient], Field(min_length=1)]


# The two forms of B_c, told apart by their YAML type; the tags never reach a message (validate drops them).
_BC_TAGS = ("B_c polynomial", "B_c by output")
FeedbackForms = Annotated[
    Union[Annotated[list[Coefficient], Tag(_BC_TAGS[0])], Annotated[dict[str, Feedback], Tag(_BC_TAGS[1])]],
    Discriminator(lambda value: _BC_TAGS[1] if isinstance(value, dict) else _BC_TAGS[0]),
]


class ControllerPolynomials(_Strict):
    Ac: list[Coefficient] = Field(description="A_c, highest power first; numbers are fixed, names unknown")
    Bc: FeedbackForms = Field(
        description="B_c, highest power first; numbers are fixed, names unknown. With several outputs, "
        "a mapping: one polynomial B_ck per output of the plant")


class LoopSpec(_Strict):
    """A SISO plant and a two-parameter controller (paper 001, Fig. 1): `cdm solve`, `cdm loop`, `cdm vary`.
    With several measured outputs, P = A_c A_p + sum_k B_ck B_pk."""

    name: Optional[str] = None
    description: Optional[str] = None
    parameters: Optional[dict[str, Number]] = Field(
        None, description="named plant parameters and their nominal values, used in coefficient expressions")
    plant: TransferSpec
    controller: ControllerPolynomials
    gamma: Optional[list[Ratio]] = Field(None, description="assigned ratios gamma_1 first; `free` leaves one open")
    tau: Optional[Positive] = Field(None, description="assigned tau = a1/a0; omitted: it follows from the plant")
    target_polynomial: Optional[list[Positive]] = Field(
        None, min_length=2, description="P up to a factor lambda, highest power first; replaces gamma and tau")
    a0: Optional[Positive] = Field(None, description="with target_polynomial: P(0), which fixes lambda")

    @model_validator(mode="after")
    def _ratios_or_target(self) -> "LoopSpec":
        if self.target_polynomial is not None and (self.gamma is not None or self.tau is not None):
            raise ValueError("give target_polynomial or gamma and tau, not both")
        if self.a0 is not None and self.target_polynomial is None:
            raise ValueError("a0 fixes the scale of target_polynomial; give target_polynomial too")
        for problem in _loop_problems(self.parameters or {}, self.plant.outputs, self.controller.Bc):
            raise ValueError(problem[1])
        if self.plant.parametric:
            try:
                nominal = dict(self.parameters or {})
                numerators, denominator = self.plant.polynomials_at(nominal)
                TransferSpec.check(numerators + list(self.plant.disturbances_at(nominal).values()), denominator)
            except ValueError as error:  # ExpressionError included: an unknown name, a division by zero
                raise ValueError(f"plant at the nominal parameters: {error}") from None
        clash = sorted(set(self.parameters or {}) & set(self.unknowns()))
        if clash:
            raise ValueError(f"{clash[0]} is both a parameter and a controller unknown: rename one")
        return self

    def ratios(self) -> list[float | None]:
        return [None if g == "free" else float(g) for g in (self.gamma or [])]

    def feedback(self) -> list[list[Any]]:
        """B_ck per output, in the order of plant.outputs."""
        bc = self.controller.Bc
        return [list(bc[name]) for name in self.plant.outputs] if isinstance(bc, dict) else [list(bc)]

    def unknowns(self) -> list[str]:
        """The controller coefficients given as names."""
        names: list[str] = []
        for c in self.controller.Ac + [c for b in self.feedback() for c in b]:
            if isinstance(c, str) and c not in names:
                names.append(c)
        return names

    def disturbances(self, values: dict[str, float] | None = None) -> dict[str, list[float]]:
        """B_d of each disturbance input at the nominal parameters, `values` overriding them."""
        from .expressions import ExpressionError

        try:
            return self.plant.disturbances_at({**(self.parameters or {}), **(values or {})})
        except ExpressionError as error:
            raise SpecError(f"plant.disturbances: {error}") from None

    def problem(self, values: dict[str, float] | None = None):
        """(Ap, Bp, Ac, Bc) for the core: Bp and Bc are one polynomial each for one output, lists for
        several. `values` overrides nominal parameters; an expression that fails raises SpecError."""
        from .expressions import ExpressionError

        given = {**(self.parameters or {}), **(values or {})}
        try:
            numerators, denominator = self.plant.polynomials_at(given)
        except ExpressionError as error:
            at = ", ".join(f"{k} = {v:g}" for k, v in (values or {}).items())
            raise SpecError(f"plant{' at ' + at if at else ''}: {error}") from None
        feedback = self.feedback()
        if self.plant.outputs is None:
            return denominator, numerators[0], list(self.controller.Ac), feedback[0]
        return denominator, numerators, list(self.controller.Ac), feedback


def _loop_problems(parameters: dict, outputs: Any, bc: Any) -> list[tuple[tuple, str]]:
    """(path, message) of each mismatch between the plant's outputs and the controller's B_c entries."""
    problems: list[tuple[tuple, str]] = []
    bad = [name for name in parameters if not isinstance(name, str) or not _NAME.match(name)]
    if bad:
        problems.append((("parameters", bad[0]), f"parameter names must be names such as k or m1, got {bad[0]!r}"))
    several = isinstance(outputs, dict)
    if several and isinstance(bc, list):
        problems.append((("controller", "Bc"), f"the plant has several outputs ({', '.join(map(str, outputs))}): "
                         "give Bc as a mapping with one polynomial per output"))
    elif isinstance(bc, dict) and not several:
        problems.append((("controller", "Bc"), "Bc is a mapping of outputs, but the plant has one output: give "
                         "plant.outputs, or Bc as one polynomial"))
    elif several and isinstance(bc, dict):
        for name in outputs:
            if name not in bc:
                problems.append((("plant", "outputs", name), f"output '{name}' has no entry in controller.Bc "
                                 f"(entries: {', '.join(map(str, bc)) or 'none'})"))
        for name in bc:
            if name not in outputs:
                problems.append((("controller", "Bc", name), f"no output '{name}' in plant.outputs (outputs: "
                                 f"{', '.join(map(str, outputs))})"))
    return problems


def _expression_problems(data: dict, text: str, marks: Marks) -> list[tuple[tuple[int, int], str, str]]:
    """((line, column), field, message) of each plant expression that is malformed, names an unknown
    parameter, or fails at the nominal values. The column is that of the offending part inside the
    expression, offset by where the expression starts in the YAML value (after a quote)."""
    from .expressions import ExpressionError, parse

    plant = data.get("plant") if isinstance(data, dict) else None
    parameters = data.get("parameters") if isinstance(data.get("parameters"), dict) else {}
    if not isinstance(plant, dict):
        return []
    places: list[tuple] = []
    for key in ("num", "den"):
        if isinstance(plant.get(key), list):
            places += [("plant", key, i) for i in range(len(plant[key]))]
    for group in ("outputs", "disturbances"):
        if isinstance(plant.get(group), dict):
            for name, output in plant[group].items():
                if isinstance(output, dict) and isinstance(output.get("num"), list):
                    places += [("plant", group, name, "num", i) for i in range(len(output["num"]))]
    lines = text.splitlines()
    values = {k: v for k, v in parameters.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
    problems = []
    for path in places:
        value = plant
        for part in path[1:]:
            value = value[part]
        if not isinstance(value, str) or path not in marks:
            continue
        line, column = marks[path]
        row = lines[line - 1] if line - 1 < len(lines) else ""
        start = column + (1 if row[column - 1: column] in ("'", '"') else 0) + len(value) - len(value.lstrip())
        try:
            expression = parse(value)
            unknown = [n for n in ast_names(expression) if n[0] not in parameters]
            if unknown:
                known = ", ".join(map(str, parameters)) or "none; add a parameters: mapping"
                raise ExpressionError(f"unknown parameter {unknown[0][0]!r} (parameters: {known})", unknown[0][1])
            if set(expression.names) <= set(values):
                expression.evaluate(values)
        except ExpressionError as error:
            problems.append(((line, start + error.column - 1), _dotted(path), str(error)))
    return problems


def ast_names(expression) -> list[tuple[str, int]]:
    """(name, 1-based column) of every name in a parsed expression, in order."""
    import ast

    found = [(node.id, node.col_offset + 1) for node in ast.walk(expression.tree) if isinstance(node, ast.Name)]
    return sorted(found, key=lambda item: item[1])


def load_loop_spec(path: Path) -> LoopSpec:
    source = source_name(path)
    text = read_text(path)
    data, marks = parse_yaml(text, source)
    check_loop_positions(data, marks, text, source)
    return validate(data, marks, LoopSpec, source)


def check_loop_positions(data: dict, marks: Marks, text: str, source: str) -> None:
    """Expression and output errors with the line and column of the offending part, before validation
    (which knows only where each value starts)."""
    lines = [f"{source}:{line}:{column}: {field}: {message}"
             for (line, column), field, message in _expression_problems(data, text, marks)]
    controller = data.get("controller")
    plant = data.get("plant")
    parameters = data.get("parameters") if isinstance(data.get("parameters"), dict) else {}
    outputs = plant.get("outputs") if isinstance(plant, dict) else None
    bc = controller.get("Bc") if isinstance(controller, dict) else None
    for path, message in _loop_problems(parameters, outputs, bc):
        line, column = marks.get(path, (1, 1))
        lines.append(f"{source}:{line}:{column}: {_dotted(path)}: {message}")
    if lines:
        raise SpecError("\n".join(lines))


def is_loop_spec(path: Path | str) -> bool:
    """Whether a spec file (or, given a str, the spec's YAML text) is a loop spec (controller
    polynomials) rather than a two-mass design spec; an unreadable file counts as a design spec,
    whose loader reports why."""
    try:
        data, _ = parse_yaml(path if isinstance(path, str) else read_text(path), str(path))
    except SpecError:
        return False
    return isinstance(data.get("controller"), dict)
