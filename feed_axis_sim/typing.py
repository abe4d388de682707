"""Array types of the core, defined once so that every signature states its element type.

Shapes and SI units are not part of the type: each docstring states them.
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["FloatArray", "IntArray", "BoolArray"]

FloatArray = npt.NDArray[np.float64]
"""A float64 array (positions [m], speeds [m/s], times [s], ...)."""

IntArray = npt.NDArray[np.int64]
"""An int64 array (step counts, indices)."""

BoolArray = npt.NDArray[np.bool_]
"""A boolean array (masks)."""
