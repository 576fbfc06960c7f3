"""Null-space parametrisation of the tensions, ``T = T_bar + N m`` (paper eqs. 31-34).

For a structure matrix ``W`` (m x n, full row rank) every solution of
``W T = w`` is ``T = T_bar + N m`` with ``T_bar = W^+ w`` the minimum-norm
solution (eq. 32) and ``N`` an orthonormal basis of the kernel of ``W``
(eq. 31).  For one degree of redundancy (r = n - m = 1) ``N`` is a single unit
vector ``n`` and the bounds ``t_lo <= T_bar + n m <= t_hi`` (eqs. 33-34) cut
out an interval ``[m_lo, m_hi]`` of the scalar ``m`` (the feasible area of
Fig. 8 of the paper).

Both come from one Householder QR of ``W'`` (:mod:`taut.allocation.kernels`),
backward stable (no normal equations).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from taut.allocation import kernels
from taut.allocation.qr import factorize, null_direction, particular_solution
from taut.errors import ProblemError
from taut.typing import FloatArray


@dataclass(frozen=True)
class NullSpaceInterval:
    """The r = 1 parametrisation ``T = t_particular + direction * m`` and its interval.

    Parameters
    ----------
    t_particular : (n,) array
        Minimum-norm solution ``W^+ w`` of ``W T = w`` in N (eq. 32).
    direction : (n,) array
        Unit vector spanning the kernel of ``W`` (eq. 31), sign fixed so that
        its largest-magnitude component is positive.
    m_lo, m_hi : float
        Interval of ``m`` (N) for which ``t_lo <= T <= t_hi`` (eq. 34);
        ``m_lo > m_hi`` when it is empty, may be infinite when the bounds are.
    """

    t_particular: FloatArray
    direction: FloatArray
    m_lo: float
    m_hi: float

    @property
    def empty(self) -> bool:
        """True when no m satisfies the bounds (the tension constraints cannot be met)."""
        return self.m_lo > self.m_hi

    def tensions(self, m: float) -> FloatArray:
        """``T = t_particular + direction * m`` in N.

        Parameters
        ----------
        m : float
            The null-space variable, N (``direction`` is a unit vector).

        Returns
        -------
        ndarray
            T (n), N.
        """
        return self.t_particular + self.direction * m


def null_space_interval(W: ArrayLike, w: ArrayLike, t_lo: ArrayLike, t_hi: ArrayLike) -> NullSpaceInterval:
    """The feasible interval of the null-space variable m for r = 1 (eqs. 31-34, Fig. 8).

    Parameters
    ----------
    W : (m, n) array with n = m + 1
        Structure matrix of full row rank (e.g. the reduced ``J_s`` of eq. 30).
    w : (m,) array
        Wrench in the same frame (N, N m).
    t_lo, t_hi : float or (n,) arrays
        Tension bounds in N (``t_hi`` may be inf).

    Returns
    -------
    NullSpaceInterval

    Raises
    ------
    ProblemError
        If ``n - m != 1`` or the shapes do not match.
    """
    W = np.asarray(W, dtype=float)
    w = np.asarray(w, dtype=float)
    if W.ndim != 2 or W.shape[1] - W.shape[0] != 1:
        raise ProblemError(f"null_space_interval needs W of shape (m, m + 1), got {W.shape}")
    if w.shape != (W.shape[0],):
        raise ProblemError(f"w must have shape ({W.shape[0]},), got {w.shape}")
    n = W.shape[1]
    t_lo = np.ascontiguousarray(np.broadcast_to(np.asarray(t_lo, dtype=float), (n,)))
    t_hi = np.ascontiguousarray(np.broadcast_to(np.asarray(t_hi, dtype=float), (n,)))
    qr = np.empty((n + 2, n - 1))
    factorize(W, qr)
    t_particular, direction = np.empty(n), np.empty(n)
    particular_solution(qr, w, t_particular)
    null_direction(qr, direction)
    m_lo, m_hi, _, _ = kernels.interval_limits(t_particular, direction, t_lo, t_hi, np.empty(6))
    return NullSpaceInterval(t_particular, direction, float(m_lo), float(m_hi))
