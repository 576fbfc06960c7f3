"""The array types of taut's signatures, defined once: ``FloatArray``, ``IntArray``, ``BoolArray``, ``FLOAT64``."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: An array of float64: tensions (N), wrenches (N, N m), poses (m, rad), ...
FloatArray = NDArray[np.float64]

#: An array of int64: indices into a state or a cable list.
IntArray = NDArray[np.int64]

#: An array of bool: per-pose verdicts, masks.
BoolArray = NDArray[np.bool_]

#: The dtype of a FloatArray, for the hot path's type checks (``array.dtype is FLOAT64``: numpy's built-in
#: dtypes are singletons).
FLOAT64 = np.dtype(np.float64)
