"""The matrix products and the inverse kernels share, by the libraries numpy's own operations call.

A kernel that needs ``A @ B`` or ``M^-1`` calls these rather than writing the
sums out: BLAS's product and LAPACK's solve of ``M X = 1`` (as numba binds
them), which give numpy's ``@`` and ``np.linalg.inv`` to the bit, where a loop
would sum in another order (BLAS's kernels use fused multiply-adds).  Each is
compiled once and linked into the kernels that call it, instead of being
compiled again into every one.
"""

from __future__ import annotations

import numpy as np

from taut.jit import kernel
from taut.typing import FloatArray


@kernel("c2 c2")
def matrix_product(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a @ b`` of two C-contiguous matrices, by BLAS.

    Parameters
    ----------
    a : (m, k) array
    b : (k, n) array

    Returns
    -------
    (m, n) array
    """
    return np.dot(a, b)


@kernel("c2 c1")
def matrix_vector(a: FloatArray, x: FloatArray) -> FloatArray:
    """``a @ x`` of a C-contiguous matrix and vector, by BLAS.

    Parameters
    ----------
    a : (m, n) array
    x : (n,) array

    Returns
    -------
    (m,) array
    """
    return np.dot(a, x)


@kernel("c2")
def inverse(matrix: FloatArray) -> FloatArray:
    """``matrix^-1`` in C order: LAPACK's solve of ``matrix X = 1``, as numpy's ``inv`` computes it.

    Parameters
    ----------
    matrix : (n, n) array
        Invertible.

    Returns
    -------
    (n, n) array
    """
    # in C order, as numpy's inv returns it (LAPACK's solve gives Fortran order, whose products BLAS sums in
    # another order)
    return np.ascontiguousarray(np.linalg.solve(matrix, np.eye(matrix.shape[0])))
