"""Source code of the sampled controller (`cdm export`): a C99 header and a Python module.

Both are rendered from one core.drive.sampled_controller.Program, with every operation in
parentheses, so that C (IEEE doubles, FLT_EVAL_METHOD 0, no contraction under -std=c99) and
Python compute the same numbers in the same order; `cdm simulate --sample-time` runs the
Python rendering itself (`python_controller`). The constants are written with repr, which
reads back to the same double. The C needs no libm: the limit is two comparisons.

User text (the spec's name) reaches the comments only through `comment_text`, which keeps
letters, digits, spaces and harmless punctuation and writes every other character as \\xNN or
\\uNNNN: no `*/`, `\"\"\"`, newline, backslash or `??` trigraph can end a comment or splice a line.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from ...errors import CdmError
from .sampled_controller import (
    Assign,
    Choose,
    Expr,
    Let,
    Negate,
    Num,
    Op,
    Program,
    Ref,
    SampledController,
    Statement,
    When,
)

_SAFE = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 -_.,:;()+=[]{}#@!$%&'^~|<>/")
PREFIX_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,39}")
_C_WORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int "
    "long register restrict return short signed sizeof static struct switch typedef union unsigned void "
    "volatile while _Bool _Complex _Imaginary".split()
)
_FAMILY = {"m-ipd": "m-IPD", "ip": "IP"}
_PY_OPS = {"and": "and", "or": "or"}
_C_OPS = {"and": "&&", "or": "||"}


def comment_text(text: str) -> str:
    """text with each character outside a small safe set written as \\xNN, \\uNNNN or \\UNNNNNNNN."""
    out = []
    for char in text:
        code = ord(char)
        if char in _SAFE:
            out.append(char)
        elif code < 0x100:
            out.append(f"\\x{code:02x}")
        elif code < 0x10000:
            out.append(f"\\u{code:04x}")
        else:
            out.append(f"\\U{code:08x}")
    return "".join(out)


def check_prefix(prefix: str) -> str:
    """A C identifier of up to 40 characters that is not a keyword, nor reserved (no leading _)."""
    if not PREFIX_PATTERN.fullmatch(prefix) or prefix in _C_WORDS:
        raise CdmError(
            f"name {comment_text(prefix)!r}: expected a C identifier (a letter, then letters, digits "
            "or _, up to 40 characters) that is not a C keyword"
        )
    return prefix


@dataclass(frozen=True)
class Provenance:
    """Where the code comes from, for its opening comment."""

    spec_name: str | None
    spec_sha256: str
    hashed: str  # what was hashed: "the spec file" or "the spec's canonical JSON"
    version: str
    computation_delay: int
    controller_family: str  # m-ipd or ip


def _literal(value: float, single: bool) -> str:
    text = repr(float(value))
    return text + "f" if single else text


def _render(expr: Expr, language: str, constants: set[str], single: bool) -> str:
    def go(e: Expr) -> str:
        if isinstance(e, Ref):
            if e.state:
                return f"s->{e.name}" if language == "c" else f"self.{e.name}"
            return e.name.upper() if language == "python" and e.name in constants else e.name
        if isinstance(e, Num):
            return _literal(e.value, single) if language == "c" else repr(float(e.value))
        if isinstance(e, Negate):
            return f"(-{go(e.operand)})"
        if isinstance(e, Choose):
            if language == "c":
                return f"({go(e.condition)} ? {go(e.then)} : {go(e.otherwise)})"
            return f"({go(e.then)} if {go(e.condition)} else {go(e.otherwise)})"
        if isinstance(e, Op):
            op = (_C_OPS if language == "c" else _PY_OPS).get(e.op, e.op)
            return f"({go(e.left)} {op} {go(e.right)})"
        raise TypeError(f"not an expression: {e!r}")

    return go(expr)


def _statements(body: Sequence[Statement], language: str, constants: set[str], single: bool, indent: str) -> list[str]:
    real = "float" if single else "double"
    lines = []
    for item in body:
        if isinstance(item, Let):
            value = _render(item.value, language, constants, single)
            if language == "python":
                target = f"self.{item.name}" if item.state else item.name
                lines.append(f"{indent}{target} = {value}")
            elif item.state:
                lines.append(f"{indent}s->{item.name} = {value};")
            else:
                lines.append(f"{indent}{'' if item.reassigned else 'const '}{real} {item.name} = {value};")
        elif isinstance(item, Assign):
            value = _render(item.value, language, constants, single)
            lines.append(f"{indent}{item.name} = {value}" + (";" if language == "c" else ""))
        elif isinstance(item, When):
            condition = _render(item.condition, language, constants, single)
            inner = _statements(item.body, language, constants, single, indent + "    ")
            if language == "c":
                lines += [f"{indent}if {condition} {{", *inner, f"{indent}}}"]
            else:
                lines += [f"{indent}if {condition}:", *inner]
        else:
            raise TypeError(f"not a statement: {item!r}")
    return lines


def _g(value: float) -> str:
    return repr(float(value))


def header_lines(
    controller: SampledController, provenance: Provenance, prefix: str, language: str, single: bool
) -> list[str]:
    """The opening comment: origin, gains in continuous, parallel and discrete forms, limit, anti-windup."""
    c, T = controller, controller.sample_time_s
    name = "(none)" if provenance.spec_name is None else '"' + comment_text(provenance.spec_name) + '"'
    call = (
        f"{prefix}_step(&state, reference, motor_speed)"
        if language == "c"
        else "Controller().step(reference, motor_speed)"
    )
    parallel = c.parallel_form()
    family = _FAMILY.get(provenance.controller_family, provenance.controller_family)
    lines = [
        f"Speed controller of a two-mass drive, generated by cdm {comment_text(provenance.version)} (cdm export).",
        f"Spec: name {name}, sha256 {provenance.spec_sha256} ({provenance.hashed}).",
        f"Controller: {family} of paper 000 (Ma, Qiao, Cao), sampled by Tustin every "
        f"T = {_g(T)} s, in {'float' if single else 'double'}.",
        f"Call {call} once per sample: reference and measured motor speed in rad/s, torque command in N m.",
        f"Timing: the loop was checked with a computation delay of {provenance.computation_delay} sample(s), "
        "the command applied that many samples after its measurement.",
        "",
        "Continuous gains, paper 000 (15)-(18), physical units:",
        "  u = [Ki (r - y)/s - (Kp + Kd s) y] / (Td s + 1),  y the measured motor speed",
        f"  Ki = {_g(c.Ki)} N m/rad, Kp = {_g(c.Kp)} N m s/rad, Kd = {_g(c.Kd)} N m s^2/rad, Td = {_g(c.Td)} s",
        "Parallel form with derivative filter (feedback part C_y, reference part C_r):",
        "  C_y = Ki/s + Kp' + Kd' s/(Tf s + 1),  C_r = Ki/s - Ki Tf/(Tf s + 1)",
        f"  Ki = {_g(parallel['Ki'])} N m/rad, Kp' = {_g(parallel['Kp'])} N m s/rad, "
        f"Kd' = {_g(parallel['Kd'])} N m s^2/rad, Tf = {_g(parallel['Tf'])} s",
        "Discrete form (Tustin), per sample k, e = r - y:",
        "  J[k] = J[k-1] - kp (r[k] - r[k-1]) + ki_half (e[k] + e[k-1])"
        + (" + k_track (torque[k-1] - u[k-1])" if c.limited and c.anti_windup == "back-calculation" else ""),
        "  w[k] = J[k] + kp e[k]  (J = I - Kp r, I the integral: w = I - Kp y)",
        ("  u[k] = a_f u[k-1] + b_f (w[k] + w[k-1]) - c_d (y[k] - y[k-1])" if c.filtered else "  u[k] = w[k]"),
    ]
    lines += [f"  {k.name} = {_g(k.value)}  ({k.meaning})" for k in c.constants()]
    if c.torque_max is not None:
        lines.append(f"Torque limit: the command is held within +-{_g(c.torque_max)} N m (before the torque loop).")
        lines.append(
            "Anti-windup: "
            + {
                "clamp": "clamp: while the command lies beyond the limit and the error drives it further, "
                "the integral I keeps its previous value (J = I - Kp r moves with r only).",
                "back-calculation": f"back-calculation: I tracks the limited command with Tt = {_g(c.tracking_time)} s.",
                "none": "none: the integral runs on; only the output is limited.",
            }[c.anti_windup]
        )
    else:
        lines.append("Torque limit: none (the spec gives no actuator.torque_max); no anti-windup.")
    lines.append("State: " + "; ".join(f"{f.name}: {f.meaning}" for f in c.state_fields()) + ".")
    return lines


_WIDTH = 96  # of a comment line's text


def _wrapped(lines: list[str]) -> list[str]:
    """Each line wrapped at spaces to _WIDTH, continuations indented two more; words are never
    split, so that wrapping cannot join or part an escape."""
    import textwrap

    out = []
    for line in lines:
        indent = " " * (len(line) - len(line.lstrip()) + 2)
        out += textwrap.wrap(
            line, _WIDTH, subsequent_indent=indent, break_long_words=False, break_on_hyphens=False
        ) or [""]
    return out


def c_header(
    controller: SampledController, provenance: Provenance, prefix: str = "cdm_speed", single: bool = False
) -> str:
    """One C99 header: the state struct, <prefix>_init and <prefix>_step (module docstring)."""
    prefix = check_prefix(prefix)
    program: Program = controller.program()
    real = "float" if single else "double"
    constants = {k.name for k in program.constants}
    comment = (
        ["/*"]
        + [(" * " + line).rstrip() for line in _wrapped(header_lines(controller, provenance, prefix, "c", single))]
        + [" */"]
    )
    guard = prefix.upper() + "_H"
    zero = _literal(0.0, single)
    lines = [*comment, f"#ifndef {guard}", f"#define {guard}", "", "typedef struct {"]
    lines += [f"    {real} {f.name}; /* {f.meaning} */" for f in program.state]
    lines += [
        f"}} {prefix}_state;",
        "",
        "/* The controller at rest: call once before the first sample. */",
        f"static inline void {prefix}_init({prefix}_state *s)",
        "{",
    ]
    lines += [f"    s->{f.name} = {zero};" for f in program.state]
    lines += [
        "}",
        "",
        "/* One sample: reference and measured motor speed, rad/s; returns the torque command, N m. */",
        f"static inline {real} {prefix}_step({prefix}_state *s, {real} reference, {real} motor_speed)",
        "{",
    ]
    lines += [f"    const {real} {k.name} = {_literal(k.value, single)}; /* {k.meaning} */" for k in program.constants]
    lines += _statements(program.body, "c", constants, single, "    ")
    lines += ["    return torque;", "}", "", f"#endif /* {guard} */", ""]
    return "\n".join(lines)


def python_module(controller: SampledController, provenance: Provenance) -> str:
    """One dependency-free module with class Controller: reset() and step(reference, motor_speed)."""
    program = controller.program()
    constants = {k.name for k in program.constants}
    lines = [("# " + line).rstrip() for line in _wrapped(header_lines(controller, provenance, "", "python", False))]
    lines += ['"""The sampled speed controller: Controller().step(reference, motor_speed) -> torque command."""', ""]
    lines += [f"{k.name.upper()} = {_g(k.value)}  # {k.meaning}" for k in program.constants]
    fields = ", ".join(f'"{f.name}"' for f in program.state)
    lines += [
        "",
        "",
        "class Controller:",
        '    """One instance per drive; step() once per sample."""',
        "",
        f"    __slots__ = ({fields},)",
        "",
        "    def __init__(self):",
        "        self.reset()",
        "",
        "    def reset(self):",
        '        """The controller at rest: call before the first sample."""',
    ]
    lines += [f"        self.{f.name} = 0.0  # {f.meaning}" for f in program.state]
    lines += [
        "",
        "    def step(self, reference, motor_speed):",
        '        """Reference and measured motor speed, rad/s; returns the torque command, N m."""',
        "        reference = float(reference)",
        "        motor_speed = float(motor_speed)",
    ]
    lines += _statements(program.body, "python", constants, False, "        ")
    lines += ["        return torque", ""]
    return "\n".join(lines)


class ExportedController(Protocol):
    """The Controller class of `python_module`."""

    def reset(self) -> None: ...
    def step(self, reference: float, motor_speed: float) -> float: ...


@functools.lru_cache(maxsize=16)
def _exported_class(controller: SampledController) -> type[ExportedController]:
    """The Controller class of `python_module`, compiled in memory once per controller (the rows of
    `cdm vary` share one)."""
    provenance = Provenance(None, "", "", "", 0, "")
    namespace: dict[str, Any] = {"__name__": "cdm_exported_controller"}  # the globals of exec'd code
    exec(compile(python_module(controller, provenance), "<cdm export>", "exec"), namespace)  # noqa: S102
    exported: type[ExportedController] = namespace["Controller"]
    return exported


def python_controller(controller: SampledController) -> ExportedController:
    """A new instance, at rest, of the Controller class of `python_module`: the controller
    `cdm simulate --sample-time` runs is the one `cdm export --language python` writes."""
    return _exported_class(controller)()


HEADER_NAME = re.compile(r"[A-Za-z0-9_.-]{1,100}\.h")
DRIVER_TOLERANCE = {False: 1e-12, True: 1e-5}  # of the vectors' largest |torque|, double and float


def c_test_driver(prefix: str, header: str, single: bool = False) -> str:
    """A C99 program that runs <prefix>_step on test vectors and compares (`cdm export --test-driver`):
    `./check VECTORS.csv` exits 0 when every torque lies within DRIVER_TOLERANCE of the vectors' peak."""
    prefix = check_prefix(prefix)
    if not HEADER_NAME.fullmatch(header):
        raise CdmError(
            f"header {comment_text(header)!r}: the test driver includes the header by a plain file "
            "name (letters, digits, _ . -, ending in .h)"
        )
    real = "float" if single else "double"
    tolerance = DRIVER_TOLERANCE[single]
    return f"""/*
 * Test driver of {header}, generated by cdm export: ./check VECTORS.csv runs {prefix}_step on the
 * reference and motor_speed of each row and compares its result with the row's torque. It exits 0
 * when every torque lies within {tolerance:g} of the largest |torque| of the vectors, 1 when one does
 * not, 2 when the file cannot be read.
 */
#include <stdio.h>
#include <stdlib.h>
#include "{header}"

int main(int argc, char **argv)
{{
    char line[512];
    double worst = 0.0, peak = 0.0;
    long rows = 0;
    {prefix}_state s;
    FILE *f = argc == 2 ? fopen(argv[1], "r") : NULL;
    if (f == NULL || fgets(line, sizeof line, f) == NULL) {{
        fprintf(stderr, "usage: %s VECTORS.csv (reference,motor_speed,torque)\\n", argv[0]);
        return 2;
    }}
    {prefix}_init(&s);
    while (fgets(line, sizeof line, f) != NULL) {{
        char *end;
        double reference = strtod(line, &end);
        double motor_speed = strtod(end + 1, &end);
        double expected = strtod(end + 1, &end);
        double torque = (double){prefix}_step(&s, ({real})reference, ({real})motor_speed);
        double error = torque > expected ? torque - expected : expected - torque;
        double size = expected < 0.0 ? -expected : expected;
        if (error > worst) worst = error;
        if (size > peak) peak = size;
        rows++;
    }}
    fclose(f);
    printf("%ld samples: largest |torque - vector| %.3g N m, %.3g of the peak %.6g N m\\n",
           rows, worst, peak > 0.0 ? worst / peak : worst, peak);
    return worst <= {tolerance!r} * peak ? 0 : 1;
}}
"""
