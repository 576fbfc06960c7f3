"""What the allocator returns when no feasible T exists (or the back-end gave none).

``none``
    status ``infeasible``; the tensions are still the best effort below, flagged.
``least-squares``
    status ``relaxed``: minimise ``||W T - w||^2 + eps ||T||^2`` subject to
    ``t_lo <= T <= t_hi`` (scipy.optimize.lsq_linear on the stacked system
    ``[W; sqrt(eps) I] T = [w; 0]``); the remaining wrench error is reported.

``eps = regularisation * ||W||_inf^2`` (largest absolute row sum of W, so
that the term is relative to the wrench rows whatever their units) makes the
answer unique when several T have the same wrench error; with the default
1e-9 it moves the wrench error by a negligible amount.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taut.typing import FloatArray

#: Default relative weight of the ``||T||^2`` term.
REGULARISATION = 1e-9


@dataclass(frozen=True)
class BestEffort:
    """Finite tensions within the bounds closest to the wanted wrench.

    Parameters
    ----------
    tensions : ndarray
        T (n), N, within ``[t_lo, t_hi]``.
    ok : bool
        False when lsq_linear itself failed and the tensions are only the
        minimum-norm solution clipped to the bounds.
    message : str
        What lsq_linear said, or why it was not used.
    """

    tensions: FloatArray
    ok: bool
    message: str


def least_squares_tensions(W: FloatArray, w: FloatArray, t_lo: FloatArray, t_hi: FloatArray,
                           regularisation: float = REGULARISATION) -> BestEffort:
    """Bounded regularised least squares ``min ||W T - w||^2 + eps ||T||^2``, ``t_lo <= T <= t_hi``.

    Parameters
    ----------
    W, w : (m, n), (m,) arrays
        Structure matrix and wrench.
    t_lo, t_hi : (n,) arrays
        Bounds in N; cables with ``t_lo == t_hi`` are fixed at that value.
    regularisation : float
        Relative weight of ``||T||^2`` (see the module docstring).

    Returns
    -------
    BestEffort
        Never NaN: if the solver fails, the clipped minimum-norm solution.
    """
    n = W.shape[1]
    fixed = t_lo >= t_hi  # lsq_linear needs lb < ub; a rate-limit clash can pin a cable
    tensions = np.where(fixed, t_lo, 0.0)
    free = ~fixed
    try:
        if free.any():
            eps = regularisation * float(np.max(np.sum(np.abs(W), axis=1))) ** 2
            k = int(free.sum())
            stacked = np.vstack((W[:, free], np.sqrt(eps) * np.eye(k)))
            target = np.concatenate((w - W[:, fixed] @ tensions[fixed], np.zeros(k)))
            from scipy.optimize import lsq_linear  # imported at the first relaxed tick (a run imports it before)

            outcome = lsq_linear(stacked, target, bounds=(t_lo[free], t_hi[free]), method="bvls")
            if not np.all(np.isfinite(outcome.x)):
                raise FloatingPointError("lsq_linear returned non-finite tensions")
            tensions[free] = np.clip(outcome.x, t_lo[free], t_hi[free])
        return BestEffort(tensions, True, "bounded least squares")
    except Exception as error:
        minimum_norm = np.linalg.lstsq(W, w, rcond=None)[0]
        clipped = np.clip(np.nan_to_num(minimum_norm, nan=0.0, posinf=0.0, neginf=0.0), t_lo, t_hi)
        clipped = np.where(np.isfinite(clipped), clipped, np.where(np.isfinite(t_lo), t_lo, 0.0))
        return BestEffort(clipped[:n], False, f"least squares failed ({type(error).__name__}: {error}); "
                                              f"minimum-norm solution clipped to the bounds")
