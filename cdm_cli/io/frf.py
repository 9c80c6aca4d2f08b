"""Reading a measured frequency response (CSV) into arrays, with the line and column of every error.

A drive's frequency sweep exports a table with a header: the frequency
(`frequency_hz` or `omega_rad_s`), then `magnitude_db` or linear `magnitude`
with `phase_deg`, or `real` and `imag`, of motor speed over torque command
(rad/s per N m). The response is kept as complex numbers, so a phase wrapped
to +-180 deg or offset by whole turns is the same measurement: the fit
compares complex logarithms on the principal branch and never needs the
unwrapped phase.
"""

from __future__ import annotations

import csv
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..core.drive.identify import MIN_POINTS
from ..errors import ArgumentError, SpecError
from ..numerals import parse_number
from .files import MAX_INPUT_BYTES, input_name, read_input

MAX_BYTES = MAX_INPUT_BYTES  # 1 MiB: some 25,000 rows, far beyond any drive's sweep
FREQUENCY = ("frequency_hz", "omega_rad_s")
MAGNITUDE = ("magnitude_db", "magnitude")
ACCEPTED = FREQUENCY + MAGNITUDE + ("phase_deg", "real", "imag")
SKIP = "skip"
_ACCEPTED_TEXT = (
    "accepted columns: frequency_hz or omega_rad_s; magnitude_db or magnitude with phase_deg, "
    "or real and imag; {columns} NAME=ACCEPTED maps another name, NAME=skip ignores a column"
)  # an ArgumentError's template: {columns} is spelled --columns on the command line, columns in Python


@dataclass(frozen=True)
class FrequencyResponse:
    """A measured response: frequencies in rad/s and complex values in rad/s per N m."""

    omega: np.ndarray = field(repr=False)
    response: np.ndarray = field(repr=False)
    source: str
    columns: tuple[str, ...]  # the accepted names used, in file order

    @property
    def points(self) -> int:
        return len(self.omega)


def _bad_pair(text: str) -> ArgumentError:
    return ArgumentError(
        f"{{columns}} {text!r}: expected NAME=ACCEPTED with ACCEPTED one of {', '.join(ACCEPTED)} or {SKIP}", "columns"
    )


def parse_columns(text: str | None) -> dict[str, str]:
    """`Freq=frequency_hz,Gain=magnitude_db,Coh=skip` -> {"Freq": "frequency_hz", ...}."""
    if not text:
        return {}
    mapping: dict[str, str] = {}
    for part in text.split(","):
        name, sep, target = (p.strip() for p in part.partition("="))
        if not sep or not name or target not in ACCEPTED + (SKIP,):
            raise _bad_pair(part.strip())
        if name in mapping:
            raise ArgumentError(f"{{columns}}: {name!r} is mapped twice", "columns")
        mapping[name] = target
    return mapping


def _text(raw: bytes, source: str) -> str:
    if b"\x00" in raw:
        raise SpecError(f"{source}: is a binary file, not a CSV table")
    try:
        return raw.decode("utf-8-sig")  # spreadsheet exports often start with a byte-order mark
    except UnicodeDecodeError as exc:
        raise SpecError(f"{source}: is not UTF-8 text (byte {exc.start})") from None


def _number(text: str) -> float | None:
    try:
        return parse_number(text)
    except ValueError:
        return None


def _header_error(message: str) -> ArgumentError:
    """A header the reader cannot use: the message ends by naming the `columns` argument that maps names."""
    return ArgumentError(message, "columns")


def _header(names: list[str], line: int, source: str, mapping: Mapping[str, str]) -> list[str | None]:
    """The accepted name of every column (None for a skipped one), or an error naming the problem."""
    if all(_number(n) is not None for n in names if n):
        raise _header_error(f"{source}:{line}: the first line must be a header naming the columns; {_ACCEPTED_TEXT}")
    for name, target in mapping.items():
        if target not in ACCEPTED + (SKIP,):  # a mapping given in Python, not parsed by parse_columns
            raise _bad_pair(f"{name}={target}")
        if name not in names:
            raise ArgumentError(
                f"{source}:{line}: {{columns}} {name}: no such column in the header (found: {', '.join(names)})",
                "columns",
            )
    roles: list[str | None] = []
    for index, name in enumerate(names, start=1):
        role = mapping.get(name, name.lower())
        if role == SKIP:
            roles.append(None)
            continue
        if role not in ACCEPTED:
            raise _header_error(f"{source}:{line}: column {index} {name!r}: unknown column; {_ACCEPTED_TEXT}")
        if role in roles:
            raise SpecError(f"{source}:{line}: column {index} {name!r}: {role} is given twice")
        roles.append(role)
    given = set(roles) - {None}
    if not given & set(FREQUENCY):
        raise _header_error(f"{source}:{line}: missing column frequency_hz or omega_rad_s; {_ACCEPTED_TEXT}")
    if set(FREQUENCY) <= given:
        raise SpecError(f"{source}:{line}: give one of frequency_hz and omega_rad_s, not both")
    if set(MAGNITUDE) <= given:
        raise SpecError(f"{source}:{line}: give one of magnitude_db and magnitude, not both")
    polar = given & {"magnitude_db", "magnitude", "phase_deg"}
    rectangular = given & {"real", "imag"}
    if polar and rectangular:
        raise SpecError(f"{source}:{line}: give magnitude and phase_deg, or real and imag, not both")
    if rectangular and rectangular != {"real", "imag"}:
        missing = ({"real", "imag"} - rectangular).pop()
        raise _header_error(f"{source}:{line}: missing column {missing}; {_ACCEPTED_TEXT}")
    if not rectangular:
        if not given & set(MAGNITUDE):
            raise _header_error(f"{source}:{line}: missing column magnitude_db or magnitude; {_ACCEPTED_TEXT}")
        if "phase_deg" not in given:
            raise _header_error(
                f"{source}:{line}: missing column phase_deg (the magnitude needs a phase); {_ACCEPTED_TEXT}"
            )
    return roles


_LINE_BREAK = re.compile(r"\r\n|\r|\n")  # CSV's line breaks (RFC 4180): not str.splitlines's U+2028, U+0085, \f


def _fields(text: str, line: int, delimiter: str, source: str) -> list[str]:
    """The fields of one line. A quoted field must close on its line: one left open would take the
    next line into itself, and every line after it would be counted under the wrong number."""
    try:
        [fields] = csv.reader([text], delimiter=delimiter, strict=True)
    except csv.Error as exc:
        if "field limit" in str(exc):
            reason = f"a field is longer than {csv.field_size_limit()} characters"
        elif "end of data" in str(exc):
            reason = f"the quote opened at character {_open_quote(text, delimiter) + 1} is not closed on this line"
        else:
            reason = f"a quoted field is followed by other text ({exc})"
        raise SpecError(f"{source}:{line}: {reason}") from None
    return fields


def _open_quote(text: str, delimiter: str) -> int:
    """The index of the quote that opens the field left open at the end of `text` (csv's rules: a
    quote opens a field only as its first character, and "" inside it is a quote)."""
    opened, field_start, i = -1, True, 0
    while i < len(text):
        char = text[i]
        if opened < 0:
            if char == '"' and field_start:
                opened = i
            field_start = char == delimiter
        elif char == '"':
            if text[i + 1 : i + 2] == '"':
                i += 1
            else:
                opened = -1
        i += 1
    return opened


def read_frf(path: str | os.PathLike[str], mapping: Mapping[str, str] | None = None) -> FrequencyResponse:
    """Read and check a measured response; every bad value is a SpecError with its line and column."""
    source = input_name(path)
    raw = read_input(path, "CSV table", MAX_BYTES)
    lines = _LINE_BREAK.split(_text(raw, source))
    numbered = [
        (i, text) for i, text in enumerate(lines, start=1) if text.strip() and not text.lstrip().startswith("#")
    ]
    if not numbered:
        raise _header_error(f"{source}: the file has no header and no data; {_ACCEPTED_TEXT}")
    header_line, header_text = numbered[0]
    delimiter = max(",;\t", key=header_text.count)
    names = [n.strip() for n in _fields(header_text, header_line, delimiter, source)]
    roles = _header(names, header_line, source, mapping or {})
    data_rows = numbered[1:]
    if len(data_rows) < MIN_POINTS:
        raise SpecError(f"{source}: {len(data_rows)} data rows: identification needs at least {MIN_POINTS} points")
    used = [(index, role) for index, role in enumerate(roles) if role is not None]
    columns: dict[str, list[float]] = {role: [] for _, role in used}
    for row, (line, text) in enumerate(data_rows):
        where = f"{source}:{line}: row {row + 1}"
        fields = _fields(text, line, delimiter, source)
        if len(fields) != len(names):
            raise SpecError(f"{where}: {len(fields)} fields, but the header has {len(names)}")
        for index, role in used:
            field_text = fields[index].strip()
            number = _number(field_text)
            if number is None or not math.isfinite(number):
                what = "a finite number" if number is not None else "a number"
                raise SpecError(
                    f"{where}, column {index + 1} {names[index]!r}: expected {what}, got {_shown(field_text)}"
                )
            columns[role].append(number)
    values = {role: np.array(numbers, dtype=float) for role, numbers in columns.items()}  # every row filled
    _check_rows(values, data_rows, names, roles, source)
    frequency_role = next(r for r in FREQUENCY if r in values)
    omega = values[frequency_role] * (2 * math.pi if frequency_role == "frequency_hz" else 1.0)
    if "real" in values:
        response = values["real"] + 1j * values["imag"]
    else:
        magnitude = 10 ** (values["magnitude_db"] / 20) if "magnitude_db" in values else values["magnitude"]
        response = magnitude * np.exp(1j * np.radians(values["phase_deg"]))
    return FrequencyResponse(
        omega=omega, response=response, source=source, columns=tuple(role for role in roles if role is not None)
    )


def _shown(text: str, limit: int = 40) -> str:
    """A field as messages quote it: at most `limit` characters (a field may hold 100,000)."""
    return repr(text if len(text) <= limit else text[:limit] + "...")


def _check_rows(values: dict, data_rows: list, names: list[str], roles: list, source: str) -> None:
    """Positive, strictly increasing frequencies; a non-zero response on every row."""

    def fail(row: int, role: str, message: str) -> None:
        index = roles.index(role)
        raise SpecError(f"{source}:{data_rows[row][0]}: row {row + 1}, column {index + 1} {names[index]!r}: {message}")

    role = next(r for r in FREQUENCY if r in values)
    frequency = values[role]
    bad = np.flatnonzero(frequency <= 0)
    if bad.size:
        fail(int(bad[0]), role, f"frequency {frequency[bad[0]]:g} is not positive")
    bad = np.flatnonzero(np.diff(frequency) <= 0)
    if bad.size:
        row = int(bad[0]) + 1
        fail(
            row,
            role,
            f"frequency {frequency[row]:g} is not above the one before it ({frequency[row - 1]:g}, "
            f"line {data_rows[row - 1][0]}): rows must be in increasing frequency, without repeats",
        )
    if "magnitude" in values:
        bad = np.flatnonzero(values["magnitude"] <= 0)
        if bad.size:
            fail(int(bad[0]), "magnitude", f"linear magnitude {values['magnitude'][bad[0]]:g} is not positive")
    if "magnitude_db" in values:
        # 10^(dB/20) leaves floating point above about 6000 dB; no drive measures that.
        bad = np.flatnonzero(np.abs(values["magnitude_db"]) > 3000)
        if bad.size:
            fail(int(bad[0]), "magnitude_db", f"{values['magnitude_db'][bad[0]]:g} dB is outside +-3000 dB")
    if "phase_deg" in values:
        # cos and sin of a phase beyond 1e7 deg keep fewer than 9 digits of it.
        bad = np.flatnonzero(np.abs(values["phase_deg"]) > 1e7)
        if bad.size:
            fail(int(bad[0]), "phase_deg", f"{values['phase_deg'][bad[0]]:g} deg is outside +-1e7 deg")
    if "real" in values:
        bad = np.flatnonzero((values["real"] == 0) & (values["imag"] == 0))
        if bad.size:
            fail(int(bad[0]), "real", "the response is zero (real = imag = 0); its logarithm is fitted")
