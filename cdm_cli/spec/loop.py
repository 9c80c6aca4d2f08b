"""The loop spec: any SISO plant and a two-parameter controller (`cdm solve`, `loop`, `vary`)."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated, Any, ClassVar

import numpy as np
from pydantic import BeforeValidator, Discriminator, Field, Tag, model_validator

from ..errors import SpecError
from .fields import NonNegative, Number, Positive, StrictModel, finite_number
from .loader import Marks, dotted, parse_yaml, read_text, source_name, validate

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
MAX_DEGREE = 100  # of any polynomial of a loop spec: bounded before anything is built (order 70 is
# already refused by the step engine, exit 3; a 3,000-coefficient den had run for minutes)
_COEFFICIENTS = MAX_DEGREE + 1
MAX_NAMED = 50  # outputs, disturbances or parameters of one spec


def _coefficient(value: Any) -> Any:
    """A controller coefficient: a finite number (fixed) or a name (an unknown)."""
    if isinstance(value, str):
        if not _NAME.match(value) or value == "free":
            raise ValueError(f"expected a number or a name such as k1, got {value!r}")
        return value
    return finite_number(value)


_UNSIGNED = r"(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?"
# a real part, an imaginary part, or both, in decimal digits: complex() would also take 1_0, (1+2j) and 'infj'
_COMPLEX = re.compile(rf"[-+]?{_UNSIGNED}|[-+]?(?:{_UNSIGNED})?[jJ]|[-+]?{_UNSIGNED}[-+](?:{_UNSIGNED})?[jJ]")


def _root(value: Any) -> complex:
    if isinstance(value, str):
        written = value.replace(" ", "")
        if not _COMPLEX.fullmatch(written):
            raise ValueError(f"expected a number or a complex number such as -1+2j, got {value!r}")
        root = complex(written)
        if not (math.isfinite(root.real) and math.isfinite(root.imag)):
            raise ValueError(f"expected a finite root, got {value!r}")
        return root
    return complex(finite_number(value))


Coefficient = Annotated[Any, BeforeValidator(_coefficient), Field(json_schema_extra={"type": ["number", "string"]})]


Root = Annotated[Any, BeforeValidator(_root), Field(json_schema_extra={"type": ["number", "string"]})]


Ratio = Annotated[
    Any,
    BeforeValidator(lambda v: v if v == "free" else _positive_ratio(v)),
    Field(json_schema_extra={"anyOf": [{"type": "number", "exclusiveMinimum": 0}, {"const": "free"}]}),
]


def _positive_ratio(value: Any) -> float:
    number = finite_number(value)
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
    return finite_number(value)


PlantCoefficient = Annotated[
    Any, BeforeValidator(_plant_coefficient), Field(json_schema_extra={"type": ["number", "string"]})
]


def _evaluate(coefficients: list, values: dict[str, float]) -> list[float]:
    """Numbers as they are, expressions evaluated with the parameter values (ExpressionError otherwise)."""
    from .expressions import parse

    return [parse(c).evaluate(values) if isinstance(c, str) else float(c) for c in coefficients]


class OutputSpec(StrictModel):
    num: list[PlantCoefficient] = Field(
        min_length=1, max_length=_COEFFICIENTS, description="B_pk of this output, highest power first"
    )


class TransferSpec(StrictModel):
    """A plant as `num` and `den` (highest power first), as `zeros`, `poles` and `gain`, or as `den` with
    one numerator per measured output under `outputs`. Coefficients of num and den may be expressions
    in the spec's parameters, such as "k*(m1 + m2)"."""

    num: list[PlantCoefficient] | None = Field(None, max_length=_COEFFICIENTS, description="B_p, highest power first")
    den: list[PlantCoefficient] | None = Field(None, max_length=_COEFFICIENTS, description="A_p, highest power first")
    outputs: dict[str, OutputSpec] | None = Field(
        None,
        min_length=1,
        max_length=MAX_NAMED,
        description="several measured outputs, one numerator each (replaces num); the reference acts on the first",
    )
    disturbances: dict[str, OutputSpec] | None = Field(
        None,
        min_length=1,
        max_length=MAX_NAMED,
        description="other inputs w with their own numerators, y = (B_p u + B_d w)/A_p (one "
        "output, num/den form); cdm loop reports their step and impulse responses",
    )
    zeros: list[Root] | None = Field(
        None, max_length=MAX_DEGREE, description="zeros; complex ones as strings such as -1+2j"
    )
    poles: list[Root] | None = Field(
        None, max_length=MAX_DEGREE, description="poles; complex ones as strings such as -1+2j"
    )
    gain: Number | None = Field(None, description="gain k of B_p = k prod(s - z_i), A_p = prod(s - p_i)")

    @model_validator(mode="after")
    def _one_form(self) -> TransferSpec:
        if self.disturbances is not None and (self.num is None or self.den is None):
            raise ValueError(
                "disturbances need the num/den form with one output (several outputs would need "
                "one disturbance numerator per output, which is not supported)"
            )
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
        numerators = (
            [o.num for o in (self.outputs or {}).values()]
            + [d.num for d in (self.disturbances or {}).values()]
            + [self.num or []]
        )
        return any(isinstance(c, str) for p in numerators + [self.den or []] for c in p)

    @staticmethod
    def check(numerators: list[list[float]], denominator: list[float]) -> None:
        """ValueError unless every numerator and the denominator are non-zero. An improper plant is
        allowed, as an improper controller is: what cdm loop needs proper are the closed-loop responses
        it reports (core.loop.require_proper_responses)."""
        if not any(denominator) or not all(any(n) for n in numerators):
            raise ValueError("num and den must not be zero")

    def disturbances_at(self, values: dict[str, float]) -> dict[str, list[float]]:
        """B_d of each disturbance input with the parameters at `values`."""
        return {name: _evaluate(d.num, values) for name, d in (self.disturbances or {}).items()}

    def output_names(self) -> list[str]:
        return list(self.outputs) if self.outputs is not None else ["y"]

    def polynomials_at(self, values: dict[str, float]) -> tuple[list[list[float]], list[float]]:
        """(one numerator per output, den) with the parameters at `values`; ExpressionError if one fails."""
        num, den = self.num, self.den
        if self.outputs is not None:
            assert den is not None  # _one_form: the polynomial form has den
            return [_evaluate(o.num, values) for o in self.outputs.values()], _evaluate(den, values)
        if num is not None:
            assert den is not None  # _one_form: the polynomial form has den
            return [_evaluate(num, values)], _evaluate(den, values)
        poles = self.poles
        assert poles is not None  # _one_form: the factored form has poles
        gain = 1.0 if self.gain is None else self.gain
        return [_polynomial_from_roots(self.zeros or [], gain)], _polynomial_from_roots(poles, 1.0)

    def polynomials(self) -> tuple[list[float], list[float]]:
        """(num, den) of a one-output plant without parameters."""
        numerators, denominator = self.polynomials_at({})
        return numerators[0], denominator


# A controller polynomial has a coefficient at least: an empty A_c or B_c is a bad spec, which
# would otherwise reach the solver as a closed loop without a controller (exit 3).
Feedback = Annotated[list[Coefficient], Field(min_length=1, max_length=_COEFFICIENTS)]


# The two forms of B_c, told apart by their YAML type; the tags never reach a message (LoopSpec.UNION_TAGS).
_BC_TAGS = ("B_c polynomial", "B_c by output")


FeedbackForms = Annotated[
    Annotated[Feedback, Tag(_BC_TAGS[0])]
    | Annotated[dict[str, Feedback], Field(max_length=MAX_NAMED), Tag(_BC_TAGS[1])],
    Discriminator(lambda value: _BC_TAGS[1] if isinstance(value, dict) else _BC_TAGS[0]),
]


class ControllerPolynomials(StrictModel):
    Ac: list[Coefficient] = Field(
        min_length=1, max_length=_COEFFICIENTS, description="A_c, highest power first; numbers are fixed, names unknown"
    )
    Bc: FeedbackForms = Field(
        description="B_c, highest power first; numbers are fixed, names unknown. With several outputs, "
        "a mapping: one polynomial B_ck per output of the plant"
    )


class LoopSpec(StrictModel):
    """A SISO plant and a two-parameter controller (paper 001, Fig. 1): `cdm solve`, `cdm loop`, `cdm vary`.
    With several measured outputs, P = A_c A_p + sum_k B_ck B_pk."""

    UNION_TAGS: ClassVar[tuple[str, ...]] = _BC_TAGS  # dropped from the field paths of messages (validate)

    name: str | None = None
    description: str | None = None
    parameters: dict[str, Number] | None = Field(
        None,
        max_length=MAX_NAMED,
        description="named plant parameters and their nominal values, used in coefficient expressions",
    )
    plant: TransferSpec
    controller: ControllerPolynomials
    gamma: list[Ratio] | None = Field(
        None, max_length=MAX_DEGREE - 1, description="assigned ratios gamma_1 first; `free` leaves one open"
    )
    tau: Positive | None = Field(None, description="assigned tau = a1/a0; omitted: it follows from the plant")
    target_polynomial: list[Positive] | None = Field(
        None,
        min_length=2,
        max_length=_COEFFICIENTS,
        description="P up to a factor lambda, highest power first; replaces gamma and tau",
    )
    a0: Positive | None = Field(None, description="with target_polynomial: P(0), which fixes lambda")
    delay_s: NonNegative | None = Field(
        None,
        description="an exact delay T in the loop, L = Bc Bp e^{-s T}/(Ac Ap), in the plant's time unit: "
        "cdm loop gives margins exact on it and the delay margin; no CDM ratios or step responses",
    )
    sample_time_s: Positive | None = Field(
        None,
        description="a sampled loop: the plant Bp/Ap held by a zero-order hold, the controller Bc/Ac by "
        "Tustin's rule; cdm loop gives its margins in rad per time unit up to the Nyquist frequency pi/T",
    )

    @model_validator(mode="after")
    def _ratios_or_target(self) -> LoopSpec:
        if self.target_polynomial is not None and (self.gamma is not None or self.tau is not None):
            raise ValueError("give target_polynomial or gamma and tau, not both")
        if self.a0 is not None and self.target_polynomial is None:
            raise ValueError("a0 fixes the scale of target_polynomial; give target_polynomial too")
        if self.delay_s is not None and self.sample_time_s is not None:
            raise ValueError("delay_s and sample_time_s: give one; a delay in a sampled loop is not supported")
        if self.plant.outputs is not None and (self.delay_s is not None or self.sample_time_s is not None):
            field = "delay_s" if self.delay_s is not None else "sample_time_s"
            raise ValueError(f"{field}: not supported with several outputs (plant.outputs); give one output")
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
        return [list(bc[name]) for name in self.plant.output_names()] if isinstance(bc, dict) else [list(bc)]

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
        problems.append(
            (
                ("controller", "Bc"),
                f"the plant has several outputs ({', '.join(map(str, outputs))}): "
                "give Bc as a mapping with one polynomial per output",
            )
        )
    elif isinstance(bc, dict) and not several:
        problems.append(
            (
                ("controller", "Bc"),
                "Bc is a mapping of outputs, but the plant has one output: give plant.outputs, or Bc as one polynomial",
            )
        )
    elif several and isinstance(bc, dict):
        for name in outputs:
            if name not in bc:
                problems.append(
                    (
                        ("plant", "outputs", name),
                        f"output '{name}' has no entry in controller.Bc (entries: {', '.join(map(str, bc)) or 'none'})",
                    )
                )
        for name in bc:
            if name not in outputs:
                problems.append(
                    (
                        ("controller", "Bc", name),
                        f"no output '{name}' in plant.outputs (outputs: {', '.join(map(str, outputs))})",
                    )
                )
    return problems


def _expression_problems(data: dict, text: str, marks: Marks) -> list[tuple[tuple[int, int], str, str]]:
    """((line, column), field, message) of each plant expression that is malformed, names an unknown
    parameter, or fails at the nominal values. The column is that of the offending part inside the
    expression, offset by where the expression starts in the YAML value (after a quote)."""
    from .expressions import ExpressionError, parse

    plant = data.get("plant") if isinstance(data, dict) else None
    given = data.get("parameters")
    parameters: dict[Any, Any] = given if isinstance(given, dict) else {}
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
    problems: list[tuple[tuple[int, int], str, str]] = []
    for path in places:
        value = plant
        for part in path[1:]:
            value = value[part]
        if not isinstance(value, str) or path not in marks:
            continue
        line, column = marks[path]
        try:
            expression = parse(value)
            unknown = [n for n in expression.name_columns() if n[0] not in parameters]
            if unknown:
                known = ", ".join(map(str, parameters)) or "none; add a parameters: mapping"
                raise ExpressionError(f"unknown parameter {unknown[0][0]!r} (parameters: {known})", unknown[0][1])
            if set(expression.names) <= set(values):
                expression.evaluate(values)
        except ExpressionError as error:
            problems.append((source_position(lines, line, column, value, error.column - 1), dotted(path), str(error)))
    return problems


def source_position(lines: list[str], line: int, column: int, value: str, index: int) -> tuple[int, int]:
    """(line, column) in the YAML text of character `index` of a scalar `value` that starts at (line, column),
    following the scalar across lines: YAML folds a line break and the next line's indentation into one
    blank (or keeps it, in a | block), so the value's blanks match runs of blanks and breaks in the text,
    and its other characters match one by one. A quote or a block indicator before the value is skipped."""
    row, col = line - 1, column - 1

    def char() -> str:
        if row >= len(lines):
            return ""
        return lines[row][col] if col < len(lines[row]) else "\n"

    def advance() -> None:
        nonlocal row, col
        if col < len(lines[row]):
            col += 1
        else:
            row, col = row + 1, 0

    if char() in ("'", '"'):
        advance()
    elif char() in ("|", ">"):
        row, col = row + 1, 0
    for position in range(min(index, len(value))):
        if value[position] in " \t\n":
            while char() and char() in " \t\n":
                advance()
            continue
        while char() and char() in " \t\n":
            advance()
        if char():
            advance()
    if index < len(value) and value[index] not in " \t\n":
        while char() and char() in " \t\n":
            advance()
    return row + 1, col + 1


def load_loop_spec(path: Path) -> LoopSpec:
    source = source_name(path)
    text = read_text(path)
    data, marks = parse_yaml(text, source)
    check_loop_positions(data, marks, text, source)
    return validate(data, marks, LoopSpec, source)


def check_loop_positions(data: dict, marks: Marks, text: str, source: str) -> None:
    """Expression and output errors with the line and column of the offending part, before validation
    (which knows only where each value starts)."""
    lines = [
        f"{source}:{line}:{column}: {field}: {message}"
        for (line, column), field, message in _expression_problems(data, text, marks)
    ]
    controller = data.get("controller")
    plant = data.get("plant")
    given = data.get("parameters")
    parameters: dict[Any, Any] = given if isinstance(given, dict) else {}
    outputs = plant.get("outputs") if isinstance(plant, dict) else None
    bc = controller.get("Bc") if isinstance(controller, dict) else None
    for path, message in _loop_problems(parameters, outputs, bc):
        line, column = marks.get(path, (1, 1))
        lines.append(f"{source}:{line}:{column}: {dotted(path)}: {message}")
    if lines:
        raise SpecError("\n".join(lines))
