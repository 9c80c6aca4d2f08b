"""Array types shared by the core: real and complex float arrays, the coefficient vectors the
functions accept (a list of floats or a float array), and the values of one plant or a family."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from typing_extensions import TypeVar

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int_]
Coefficients = Sequence[float] | FloatArray
# A number, or an array of numbers for a family of plants (the functions taking it work elementwise).
Elementwise = float | FloatArray
# The field type of the drive's dataclasses (TwoMassPlant, MipdGains, SpeedController): float for one
# plant, the default, so that a bare `TwoMassPlant` is one plant; Elementwise for a family, whose
# fields may be arrays (all of them, or some, the others held).
OneOrFamily = TypeVar("OneOrFamily", float, Elementwise, default=float)
