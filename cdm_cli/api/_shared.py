"""What the commands of the API share: the spec argument (`SpecSource`, `load_spec`), the bounds
the commands share with the command line (MAX_ORDER, ...), the checks of arguments and the JSON of a
report.

The papers cited as [000]_ and [001]_ are listed in the docstring of `cdm_cli.api`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from numbers import Integral, Real
from typing import TYPE_CHECKING, Any, Literal, Union, overload

from ..errors import ArgumentError, SpecError

# The bounds, shared with the command line (re-exported).
from ..limits import MAX_ORDER as MAX_ORDER
from ..limits import MAX_SWEEP_POINTS as MAX_SWEEP_POINTS
from ..limits import MAX_VARY_POINTS as MAX_VARY_POINTS
from ..numerals import as_float

if TYPE_CHECKING:  # pragma: no cover - for type checkers only; the imports are heavy
    from ..core.drive.families import Reachable
    from ..core.drive.twomass import TwoMassDesign
    from ..spec import DesignSpec, LoopSpec, SpecText


SpecSource = Union[str, "os.PathLike[str]", Mapping[str, Any], "DesignSpec", "LoopSpec", "SpecText"]


# -- loading ----------------------------------------------------------------------
def _is_yaml_text(text: str) -> bool:
    """A string is YAML text when it spans lines or holds a mapping; otherwise it is a path."""
    return "\n" in text or text.lstrip().startswith("{") or ": " in text


def _read(source: SpecSource) -> tuple[str, Any, Any, str | None]:
    """(name errors use, the parsed data, their marks or None, the text or None) of a path, YAML text or mapping."""
    from ..spec import SpecText, parse_yaml, read_text, source_name

    if isinstance(source, Mapping):
        return "<dict>", dict(source), None, None
    if isinstance(source, (str, os.PathLike, SpecText)):
        if isinstance(source, SpecText):
            label, text = source.name, source.text
        elif isinstance(source, str) and _is_yaml_text(source):
            label, text = "<string>", source
        else:
            label, text = source_name(source), read_text(source)  # <stdin> for -
        data, marks = parse_yaml(text, label)
        return label, data, marks, text
    raise SpecError(f"expected a path, YAML text or a mapping, got {type(source).__name__}")


def spec_kind_of(source: SpecSource) -> str:
    """'design' or 'loop': the kind of spec a path, text or mapping holds, by the one rule of
    `cdm_cli.spec.spec_kind`; a file that cannot be read or parsed is left to the loader, which says why."""
    from ..spec import DesignSpec, LoopSpec, spec_kind

    if isinstance(source, (DesignSpec, LoopSpec)):
        return "design" if isinstance(source, DesignSpec) else "loop"
    try:
        return spec_kind(_read(source)[1])
    except SpecError:
        return "design"


def read_once(path: os.PathLike[str] | str) -> os.PathLike[str] | str | SpecText:
    """Standard input (`-`) read into its text, since it can be read only once; any other path as it is."""
    from ..spec import SpecText

    return SpecText.read(path) if str(path) == "-" else path


def spec_text(source: Any, name: str | None = None) -> SpecText:
    """A spec's text and name (`SpecText`): a SpecText as it is, a path read once, or with `name`
    the given text itself."""
    from ..spec import SpecText

    if isinstance(source, SpecText):
        return source
    return SpecText(source, name) if name is not None else SpecText.read(source)


def spec_schema(kind: str = "design") -> dict[str, Any]:
    """The JSON Schema (draft-07) of the design or the loop spec, as ``cdm schema`` prints it."""
    from ..spec import LoopSpec, design_schema

    return design_schema(LoopSpec if kind == "loop" else None)


@overload
def _load(source: SpecSource, kind: Literal["design"]) -> tuple[DesignSpec, str]: ...
@overload
def _load(source: SpecSource, kind: Literal["loop"]) -> tuple[LoopSpec, str]: ...
@overload
def _load(source: SpecSource, kind: str | None) -> tuple[DesignSpec | LoopSpec, str]: ...
def _load(source: SpecSource, kind: str | None) -> tuple[DesignSpec | LoopSpec, str]:
    """(validated spec, the name errors use for it): the same reading and validation as the commands.

    The spec is validated as the kind its data are (`spec_kind`), whatever kind is asked for, so
    that a wrong file gets the same message from every command; a valid spec of the other kind
    is then refused as such."""
    from ..spec import DesignSpec, LoopSpec, check_loop_positions, spec_kind, validate

    models: dict[str, type[DesignSpec] | type[LoopSpec]] = {"design": DesignSpec, "loop": LoopSpec}
    if kind is not None and kind not in models:
        raise SpecError(f"kind {kind!r}: expected 'design' or 'loop'")
    if isinstance(source, (DesignSpec, LoopSpec)):
        found = "design" if isinstance(source, DesignSpec) else "loop"
        if kind is not None and kind != found:
            raise SpecError(f"expected a {kind} spec, got a {found} spec")
        return source, source.name or f"<{found} spec>"
    label, data, marks, text = _read(source)
    found = spec_kind(data)
    model = models[found]
    loaded: DesignSpec | LoopSpec
    if marks is not None:
        if model is LoopSpec and text is not None:  # parsed text: its marks and the text come together
            check_loop_positions(data, marks, text, label)
        loaded = validate(data, marks, model, label)
    else:
        try:
            loaded = validate(data, {}, model, label)
        except SpecError as exc:
            # A mapping has no lines: drop the 1:1 that validate puts where no mark is known.
            raise SpecError(str(exc).replace(f"{label}:1:1: ", f"{label}: ")) from None
    if kind is not None and kind != found:
        raise SpecError(f"{label}: expected a {kind} spec, got a {found} spec")
    return loaded, label


def load_spec(source: SpecSource, kind: str | None = None) -> DesignSpec | LoopSpec:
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
        Bc}`` or a plant given by ``num``/``den`` or ``zeros``/``poles``/``gain``
        (`cdm_cli.spec.spec_kind`, the rule every command follows). The spec is
        validated as the kind it is; a valid spec of the other kind than the one
        asked for is refused ("expected a design spec, got a loop spec").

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


@overload
def _json_data(data: dict[str, Any]) -> dict[str, Any]: ...
@overload
def _json_data(data: list[dict[str, Any]]) -> list[dict[str, Any]]: ...
def _json_data(data: dict[str, Any] | list[dict[str, Any]]) -> dict[str, Any] | list[dict[str, Any]]:
    """The data as the command prints it: NaN and inf as None, tuples as lists."""
    import json

    from ..report.encode import to_json

    printed: dict[str, Any] | list[dict[str, Any]] = json.loads(to_json(data))
    return printed


# -- checks of arguments ------------------------------------------------------------
def _real(value: Any) -> int | float | None:
    """value as a number the range checks can compare (typeshed's numbers.Real declares no
    comparisons with int and float): an int for a whole number, Python's or numpy's, so that it
    compares exactly however large; a float for any other real, numpy's scalars too. None where
    value is not a real number, or is a bool (not a number here)."""
    if isinstance(value, bool) or not isinstance(value, Real):
        return None
    return int(value) if isinstance(value, Integral) else float(value)


def _positive(value: Any, what: str) -> float:
    number = _real(value)
    if number is None or not 0 < number < math.inf:
        raise SpecError(f"{what} must be a positive finite number, got {value!r}")
    return float(number)


def _count(value: Any, what: str, largest: int) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral) or not 1 <= int(value) <= largest:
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


def design_of(loaded: DesignSpec) -> tuple[TwoMassDesign, Reachable | None]:
    """The design a design spec asks for: (TwoMassDesign, the reachable rise-time range or None)."""
    from ..core.drive.families import design_two_mass

    target = loaded.target
    return design_two_mass(
        loaded.plant.to_plant(),
        loaded.controller,
        loaded.ratios,
        loaded.free,
        target.rise_time if target else None,
        target.output if target else "load",
    )


def _design_spec(source: SpecSource) -> tuple[DesignSpec, str]:
    return _load(source, "design")


def _loop_spec(source: SpecSource) -> tuple[LoopSpec, str]:
    return _load(source, "loop")
