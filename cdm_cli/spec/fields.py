"""What every spec model shares: strict frozen models and the number types of their fields."""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field


def finite_number(value: Any) -> float:
    """A finite int or float as a float (bools and text refused), for the number fields."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"expected a number, got {value!r}")
    try:
        number = float(value)
    except OverflowError:  # an int past the float range (a spec given as a dict to the API)
        raise ValueError(f"expected a finite number, got an integer of {int(value).bit_length()} bits") from None
    if not math.isfinite(number):
        raise ValueError(f"expected a finite number, got {value}")
    return number


Number = Annotated[float, BeforeValidator(finite_number)]
# The bound comes before the validator so that it lands in the JSON Schema as exclusiveMinimum.
Positive = Annotated[float, Field(gt=0), BeforeValidator(finite_number)]
NonNegative = Annotated[float, Field(ge=0), BeforeValidator(finite_number)]


class StrictModel(BaseModel):
    """Unknown keys refused, and the validated spec frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)
