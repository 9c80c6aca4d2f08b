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
import os
import re
import stat
import sys
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, get_args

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
# Limits on what a spec may make the loader do. A real spec has a few dozen values,
# four levels of nesting and a few kilobytes; these leave a wide margin and still stop
# an alias bomb (a 478-byte file expands to 10^9 values) or a 50 MB file at once.
MAX_SPEC_BYTES = 1 << 20  # 1 MiB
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


def source_name(path: Path) -> str:
    """How messages name a spec: its path, or <stdin> for `-`."""
    return "<stdin>" if str(path) == "-" else str(path)


def _read_capped(stream, source: str) -> bytes:
    raw = stream.read(MAX_SPEC_BYTES + 1)
    if len(raw) > MAX_SPEC_BYTES:
        raise SpecError(f"{source}: larger than {MAX_SPEC_BYTES} bytes (1 MiB), the most a spec may be")
    return raw


def read_text(path: Path) -> str:
    """The spec's text: a regular file of at most 1 MiB, or standard input for `-`.

    FIFOs, devices and sockets are refused before they are opened (reading /dev/zero
    or a FIFO nobody writes would never end); binary or non-UTF-8 content is refused.
    """
    source = source_name(path)
    if str(path) == "-":
        try:
            raw = _read_capped(sys.stdin.buffer, source)
        except OSError as exc:
            raise SpecError(f"{source}: cannot be read ({exc.strerror})") from None
    else:
        try:
            status = os.stat(path)
        except FileNotFoundError:
            raise SpecError(f"{path}: no such file") from None
        except OSError as exc:
            raise SpecError(f"{path}: cannot be read ({exc.strerror})") from None
        if stat.S_ISDIR(status.st_mode):
            raise SpecError(f"{path}: is a directory, not a spec file")
        if not stat.S_ISREG(status.st_mode):
            raise SpecError(f"{path}: is not a regular file (a FIFO, device or socket); "
                            "give a spec file, or - for standard input")
        if status.st_size > MAX_SPEC_BYTES:
            raise SpecError(f"{path}: is {status.st_size} bytes; a spec may be at most {MAX_SPEC_BYTES} bytes (1 MiB)")
        try:
            fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
            with os.fdopen(fd, "rb") as stream:
                if not stat.S_ISREG(os.fstat(stream.fileno()).st_mode):  # swapped since the stat
                    raise SpecError(f"{path}: is not a regular file")
                raw = _read_capped(stream, source)
        except OSError as exc:
            raise SpecError(f"{path}: cannot be read ({exc.strerror})") from None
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
    """Either the physical drive (Jm, Jl, Ks) or the normalized model (13) (q alone)."""

    Jm: Optional[Positive] = Field(None, description="motor (drive-side) inertia, kg m^2")
    Jl: Optional[Positive] = Field(None, description="load inertia, kg m^2")
    Ks: Optional[Positive] = Field(None, description="shaft stiffness, N m/rad")
    q: Optional[Annotated[float, Field(gt=0, lt=1), BeforeValidator(_finite_number)]] = Field(
        None, description="inertia ratio Jm/(Jm+Jl) of the normalized model (13), with w_a = 1"
    )

    @model_validator(mode="after")
    def _one_form(self) -> "PlantSpec":
        physical = {"Jm": self.Jm, "Jl": self.Jl, "Ks": self.Ks}
        given = [k for k, v in physical.items() if v is not None]
        if self.q is not None and given:
            raise ValueError(f"give either q alone (normalized) or Jm, Jl and Ks (physical), not both: found q and {', '.join(given)}")
        if self.q is None and len(given) < 3:
            missing = [k for k, v in physical.items() if v is None]
            raise ValueError(
                f"missing {', '.join(missing)}: the physical form needs Jm, Jl and Ks; the normalized form needs q"
            )
        return self

    def to_plant(self) -> TwoMassPlant:
        if self.q is not None:
            return TwoMassPlant.from_q(self.q)
        return TwoMassPlant(Jm=self.Jm, Jl=self.Jl, Ks=self.Ks)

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
        held = {name: getattr(self, name) for name in self.fields}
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
            loc = tuple(error["loc"])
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
    target_polynomial: Optional[list[Positive]] = Field(
        None, min_length=2, description="P up to a factor lambda, highest power first; replaces gamma and tau")
    a0: Optional[Positive] = Field(None, description="with target_polynomial: P(0), which fixes lambda")

    @model_validator(mode="after")
    def _ratios_or_target(self) -> "LoopSpec":
        if self.target_polynomial is not None and (self.gamma is not None or self.tau is not None):
            raise ValueError("give target_polynomial or gamma and tau, not both")
        if self.a0 is not None and self.target_polynomial is None:
            raise ValueError("a0 fixes the scale of target_polynomial; give target_polynomial too")
        return self

    def ratios(self) -> list[float | None]:
        return [None if g == "free" else float(g) for g in (self.gamma or [])]

    def unknowns(self) -> list[str]:
        """The controller coefficients given as names."""
        return [c for c in self.controller.Ac + self.controller.Bc if isinstance(c, str)]


def load_loop_spec(path: Path) -> LoopSpec:
    source = source_name(path)
    data, marks = parse_yaml(read_text(path), source)
    return validate(data, marks, LoopSpec, source)
