"""Reading specs: YAML into plain data, and validation with file:line:col error messages.

PyYAML follows YAML 1.1, where `Jm: 4.016e-3` is a string, `010` is 8, `1:30` is 90,
`on` is true, and duplicate keys silently keep the last value. The loader here
resolves scalars by the YAML 1.2 core schema, builds plain data only, rejects
duplicate keys, bounds what a file can make it do (size, values, depth, digits),
and remembers where every value stood so that a validation error can name the line:
one `file:line:col: field: message` line per problem.
"""

from __future__ import annotations

import difflib
import os
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar, get_args

import yaml
from pydantic import BaseModel, ValidationError
from yaml.composer import Composer
from yaml.parser import Parser
from yaml.reader import Reader
from yaml.resolver import BaseResolver
from yaml.scanner import Scanner

from ..errors import SpecError
from ..io.files import MAX_INPUT_BYTES, input_name, read_input

if TYPE_CHECKING:
    from pydantic_core import ErrorDetails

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
    _FLOAT: re.compile(
        r"[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
        r"|[-+]?(?:\.inf|\.Inf|\.INF)|\.nan|\.NaN|\.NAN"
    ),
}


_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f]")


_SURROGATE = re.compile("[\ud800-\udfff]")


# YAML 1.1 reads U+0085, U+2028 and U+2029 as line breaks, and PyYAML's scanner does so (a `target:`
# after a U+2028 in a description became a key of its own); in YAML 1.2 (section 5.4) they are
# ordinary characters and only LF and CR break lines. The scanner is given each as a stand-in it
# treats as ordinary, a lone surrogate, which UTF-8 text cannot hold; the values get them back.
_STAND_INS = {"\x85": "\ud800", "\u2028": "\ud801", "\u2029": "\ud802"}
_TO_STAND_INS = str.maketrans(_STAND_INS)
_FROM_STAND_INS = str.maketrans({v: k for k, v in _STAND_INS.items()})
_STAND_IN = re.compile("[\ud800-\ud802]")


class _Loader(Reader, Scanner, Parser, Composer, BaseResolver):
    """PyYAML's reader, scanner, parser and composer with the YAML 1.2 core resolver.

    There is no PyYAML constructor at all: `_construct` below turns the node tree into
    str, int, float, bool, None, lists and dicts and refuses every other tag, so no tag
    can construct a Python object. Composing counts nodes and depth, refusing a spec
    beyond MAX_VALUES or MAX_DEPTH before it is built.
    """

    yaml_implicit_resolvers: dict = {}

    def __init__(self, text: str, source: str):
        if _STAND_IN.search(text) is None and not _SURROGATE.search(text):
            # the stand-ins pass the reader's check of printable characters; no other surrogate does
            self.NON_PRINTABLE = re.compile(Reader.NON_PRINTABLE.pattern[:-1] + "\ud800-\ud802]")
            text = text.translate(_TO_STAND_INS)
        self.text = text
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
    return "!!" + tag[len("tag:yaml.org,2002:") :] if tag.startswith("tag:yaml.org,2002:") else tag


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


def _without_stand_ins(message: str) -> str:
    """A scanner's message naming a stand-in (as itself, or escaped by repr) names the character."""
    for character, stand_in in _STAND_INS.items():
        message = message.replace(stand_in, character).replace(f"\\u{ord(stand_in):04x}", f"\\u{ord(character):04x}")
    return message


def _restored(node: yaml.ScalarNode, text: str, read: str) -> str:
    """The value with its stand-ins turned back into U+0085, U+2028 and U+2029 (see _STAND_INS).

    `read` is the text the scanner read. Each such character of the scalar's own text is one
    stand-in of its value; any more came from escapes (`"\\ud800"`), and are left as the lone
    surrogates they are, which _scalar refuses."""
    found = len(_STAND_IN.findall(text))
    if found and found == len(_STAND_IN.findall(read, node.start_mark.index, node.end_mark.index)):
        return text.translate(_FROM_STAND_INS)
    return text


def _scalar(node: yaml.ScalarNode, state: _Building) -> Any:
    """A scalar node's value by its (resolved or explicit) tag, refusing mismatches and other tags."""
    source = state.source
    where = _where(source, node.start_mark)
    tag, text = node.tag, _restored(node, node.value, state.read)
    surrogate = _SURROGATE.search(text)
    if surrogate:
        raise SpecError(
            f"{where}: the text holds a lone surrogate U+{ord(surrogate.group()):04X}, which cannot be written as UTF-8"
        )
    control = _CONTROL.search(text)
    if control:
        raise SpecError(f"{where}: the text holds the control character U+{ord(control.group()):04X}")
    if tag == _STR:
        return text
    short = _short_tag(tag)
    pattern = _CORE.get(tag)
    if pattern is None:
        raise SpecError(
            f"{where}: the tag {_shown(short)} is not allowed in a spec "
            "(only str, int, float, bool, null, lists and mappings)"
        )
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

    def __init__(self, source: str, read: str):
        self.source = source
        self.read = read  # the text the scanner read, stand-ins and all
        self.values = 0
        self.open: set[int] = set()


def _construct(node: yaml.Node, path: tuple, marks: Marks, state: _Building) -> Any:
    where = _where(state.source, node.start_mark)
    state.values += 1
    if state.values > MAX_VALUES:
        raise SpecError(f"{where}: the aliases expand to more than {MAX_VALUES} values; a spec needs far fewer")
    if id(node) in state.open:
        raise SpecError(f"{where}: {dotted(path) or 'top level'}: recursive alias (a value contains itself)")
    if len(path) >= MAX_DEPTH and not isinstance(node, yaml.ScalarNode):  # path: the collections around it
        raise SpecError(f"{where}: nested deeper than {MAX_DEPTH} levels")
    marks.setdefault(path, (node.start_mark.line + 1, node.start_mark.column + 1))
    if isinstance(node, yaml.ScalarNode):
        return _scalar(node, state)
    expected = _MAP if isinstance(node, yaml.MappingNode) else _SEQ
    if node.tag != expected:
        raise SpecError(
            f"{where}: the tag {_shown(_short_tag(node.tag))} is not allowed in a spec "
            "(only str, int, float, bool, null, lists and mappings)"
        )
    state.open.add(id(node))
    try:
        if isinstance(node, yaml.SequenceNode):
            return [_construct(item, path + (i,), marks, state) for i, item in enumerate(node.value)]
        result: dict[str, Any] = {}
        first_seen: dict[str, int] = {}
        for key_node, value_node in node.value:
            key = _scalar(key_node, state) if isinstance(key_node, yaml.ScalarNode) else None
            line = key_node.start_mark.line + 1
            key_where = _where(state.source, key_node.start_mark)
            if not isinstance(key, str):
                raise SpecError(f"{key_where}: {dotted(path) or 'top level'}: keys must be names, got {key!r}")
            if len(key) > MAX_KEY_LENGTH:
                raise SpecError(
                    f"{key_where}: {dotted(path) or 'top level'}: a key of {len(key)} characters "
                    f"(at most {MAX_KEY_LENGTH})"
                )
            if key in first_seen:
                raise SpecError(
                    f"{key_where}: {dotted(path + (key,))}: duplicate key '{key}' (first given on line {first_seen[key]})"
                )
            first_seen[key] = line
            result[key] = _construct(value_node, path + (key,), marks, state)
        return result
    finally:
        state.open.discard(id(node))


def dotted(path: tuple) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


source_name = input_name  # how messages name a spec: its path, or <stdin> for `-`


def read_text(path: str | os.PathLike[str]) -> str:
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


@dataclass(frozen=True)
class SpecText:
    """A spec's text read already, with the name its messages give it.

    Standard input can be read only once: a command that must look into a spec before the API
    loads it (`cdm vary` tells a loop spec from a design spec) passes the text on this way, so
    that messages still say <stdin>, not <string> as for YAML text given in Python.
    """

    text: str
    name: str

    @classmethod
    def read(cls, path: str | os.PathLike[str]) -> SpecText:
        return cls(read_text(path), source_name(path))


LOOP_PLANT_KEYS = ("num", "den", "zeros", "poles", "gain")  # a plant given by polynomials or zeros and poles


def spec_kind(data: Any) -> str:
    """'loop' for a loop spec (controller polynomials `controller: {Ac, Bc}`, or a plant given by
    num/den or zeros/poles/gain), 'design' for anything else: the one rule every command and the
    API's load_spec follow, so that one wrong file gets one message wherever it is given."""
    if not isinstance(data, dict):
        return "design"
    controller, plant = data.get("controller"), data.get("plant")
    if isinstance(controller, dict) or (isinstance(plant, dict) and any(k in plant for k in LOOP_PLANT_KEYS)):
        return "loop"
    return "design"


def parse_yaml(text: str, source: str) -> tuple[dict, Marks]:
    """Parse YAML text into plain data and the line/column of every value."""
    loader = None
    try:
        loader = _Loader(text, source)
        read = loader.text
        node = loader.get_single_node()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = _where(source, mark) if mark else source
        problem = _without_stand_ins(exc.problem or exc.context or "unreadable YAML")
        raise SpecError(f"{where}: YAML syntax error: {problem}") from None
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, exc.position) + 1
        column = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
        raise SpecError(
            f"{source}:{line}:{column}: the character U+{exc.character:04X} is not allowed in YAML"
        ) from None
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
        data = _construct(node, (), marks, _Building(source, read))
    except RecursionError:
        raise SpecError(f"{source}: nested too deeply") from None
    return data, marks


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


def _message(error: ErrorDetails, model: type[BaseModel]) -> str:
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
    bounds = {
        "greater_than": ("above", "gt"),
        "greater_than_equal": ("at least", "ge"),
        "less_than": ("below", "lt"),
        "less_than_equal": ("at most", "le"),
    }
    if kind in bounds:
        word, key = bounds[kind]
        return f"must be {word} {_given(ctx.get(key))}, got {got}"
    if kind == "too_long":  # a bound on a count the user controls (GUIDE 7)
        return f"at most {ctx.get('max_length')} entries, got {ctx.get('actual_length')}"
    if kind == "too_short":
        least = ctx.get("min_length")
        return f"at least {least} {'entry' if least == 1 else 'entries'}, got {ctx.get('actual_length')}"
    if kind in ("literal_error", "enum"):
        return f"expected one of {ctx.get('expected', '')}, got {got}"
    named = {
        "list_type": "a list",
        "tuple_type": "a list",
        "dict_type": "a mapping (key: value)",
        "model_type": "a mapping (key: value)",
        "model_attributes_type": "a mapping (key: value)",
        "string_type": "text",
        "bool_type": "true or false",
        "bool_parsing": "true or false",
        "int_type": "a whole number",
        "int_parsing": "a whole number",
        "int_from_float": "a whole number",
        "float_type": "a number",
        "float_parsing": "a number",
    }
    if kind in named:
        return f"expected {named[kind]}, got {got}"
    text = error["msg"]
    text = text[len("Value error, ") :] if text.startswith("Value error, ") else text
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


Model = TypeVar("Model", bound=BaseModel)


def validate(data: dict, marks: Marks, model: type[Model], source: str) -> Model:
    """Validate parsed YAML against a model; every error becomes one `file:line:col: field: message` line."""
    hidden = getattr(model, "UNION_TAGS", ())  # the tags of a model's unions never reach a message
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        lines = []
        for error in exc.errors():
            loc = tuple(part for part in error["loc"] if part not in hidden)
            known = loc
            while known and known not in marks:
                known = known[:-1]
            line, column = marks.get(known, (1, 1))
            field = dotted(loc) or "spec"
            lines.append(f"{source}:{line}:{column}: {field}: {_message(error, model)}")
        if len(lines) > MAX_MESSAGES:
            lines[MAX_MESSAGES:] = [f"{source}: and {len(lines) - MAX_MESSAGES} more problems"]
        raise SpecError("\n".join(lines)) from None
