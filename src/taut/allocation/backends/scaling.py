"""Objective normalisation for interior-point solvers that do not normalise it themselves.

On the crane (tensions of 0.5-8 kN, a weighted psi_b term) the objective of
``1/2 T'H T + f'T`` reaches ~1e7 with ``|f|`` ~ 1.4e4.  Clarabel (its own
equilibration caps the cost scaling) and ECOS then stall: Clarabel's
homogeneous embedding cycled (gap ~2, kappa/tau ~300) to MaxIterations on 17
of 150 recorded crane ticks, 3 kN from the optimum, and ECOS ended
"inaccurate" on 54 of 60.  Dividing H and f by :func:`cost_scale` leaves the
minimiser unchanged and scales the multipliers by ``1 / cost_scale``
(``H T + f + W'y + z = 0`` divided through); the back-ends multiply them back.
"""

from __future__ import annotations

import numpy as np

from taut.allocation.qp_data import QPData
from taut.jit import kernel


@kernel("f2 f1")
def largest_coefficient(H: np.ndarray, f: np.ndarray) -> float:
    """``max(max|H_ij|, max|f_i|)``, at least the smallest normal double (a QP's cost scale).

    Parameters
    ----------
    H : (n, n) array
        The quadratic cost.
    f : (n,) array
        The linear cost.
    """
    largest = np.finfo(np.float64).tiny
    n = f.shape[0]
    for i in range(n):
        largest = max(largest, abs(f[i]))
        for j in range(n):
            largest = max(largest, abs(H[i, j]))
    return largest


def cost_scale(qp: QPData) -> float:
    """Largest cost coefficient ``max(max|H_ij|, max|f_i|)`` (> 0: H is positive definite).

    Parameters
    ----------
    qp : QPData
        The QP in taut's convention, H in N^-1-free cost units per N^2, f per N.

    Returns
    -------
    float
        What H and f are divided by before the solver sees them.
    """
    return float(largest_coefficient(qp.H, qp.f))
