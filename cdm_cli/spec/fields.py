"""What every spec model shares: strict frozen models and the number types of their fields."""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field


def finite_number(value: Any) -> float:
    """A finite int or float as a float (bools and text refused), for the number fields."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"expected a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"expected a finite number, got {value}")
    return float(value)


Number = Annotated[float, BeforeValidator(finite_number)]
# The bound comes before the validator so that it lands in the JSON Schema as exclusiveMinimum.
Positive = Annotated[float, Field(gt=0), BeforeValidator(finite_number)]
NonNegative = Annotated[float, Field(ge=0), BeforeValidator(finite_number)]


class StrictModel(BaseModel):
    """Unknown keys refused, and the validated spec frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)
