"""Numbers typed by the user, read one way everywhere: command-line words, CSV cells, the
constants of plant expressions.

Python's float() and int() take more than a number as written: `1_0` is 10, and digits of
other scripts ('١٠') count too. A typo must be refused, not read as another number, so only
decimal text is accepted: a sign, digits with an optional point, an optional exponent, or
inf/infinity/nan (which each caller refuses with its own reason); a whole number is a sign
and digits. YAML scalars are not
read here: the spec loader follows the YAML 1.2 core schema.

Imports only the standard library, so that every layer may use it.
"""

from __future__ import annotations

import re

_DECIMAL = re.compile(r"[-+]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?|inf(?:inity)?|nan)", re.IGNORECASE)
_WHOLE = re.compile(r"[-+]?[0-9]+")


def is_number(text: str) -> bool:
    """Whether `text` (surrounding blanks aside) is a decimal number, inf or nan."""
    return _DECIMAL.fullmatch(text.strip()) is not None


def parse_number(text: str) -> float:
    """float(text) of decimal text; ValueError naming the text otherwise."""
    if not is_number(text):
        raise ValueError(f"{text!r} is not a number")
    return float(text)


def parse_whole(text: str) -> int:
    """int(text) of a sign and decimal digits; ValueError naming the text otherwise."""
    if _WHOLE.fullmatch(text.strip()) is None:
        raise ValueError(f"{text!r} is not a whole number")
    return int(text)


def as_float(value) -> float:
    """A number given as a number or as its text (parse_number); TypeError or ValueError otherwise."""
    return parse_number(value) if isinstance(value, str) else float(value)
