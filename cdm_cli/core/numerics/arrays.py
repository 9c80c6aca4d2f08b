"""Array types shared by the core: real and complex float arrays, the coefficient vectors the
functions accept (a list of floats or a float array), and the values of one plant or a family."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, TypeVar

import numpy as np
from numpy.typing import NDArray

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
# A TypeVar default (PEP 696) is only in typing from Python 3.13: the type checker reads it from
# typing_extensions, and at run time, where a default changes nothing, the runtime needs no extra package.
if TYPE_CHECKING:
    from typing_extensions import TypeVar as TypeVarWithDefault

    OneOrFamily = TypeVarWithDefault("OneOrFamily", float, Elementwise, default=float)
else:
    OneOrFamily = TypeVar("OneOrFamily", float, Elementwise)
