"""Array types shared by the core: real and complex float arrays, and the coefficient vectors the
functions accept (a list of floats or a float array)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int_]
Coefficients = Sequence[float] | FloatArray
