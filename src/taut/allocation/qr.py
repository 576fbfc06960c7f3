"""The Householder QR of ``W'`` every allocation shares, and what it gives: particular solutions, null spaces.

Kernels (:func:`taut.jit.kernel`, or :func:`taut.jit.inner` helpers where only kernels call them) on one
problem's arrays; :mod:`taut.allocation.kernels` prepares a problem with them, and a single tick, a batch
and the exact workspace method (:mod:`taut.workspace.kernel`) factorise through them.

The factorisation is a Householder QR of ``W'`` (n x m) with column pivoting
(the rows of W taken in order of decreasing remaining norm, as LAPACK's
``dgeqp3``): ``W' P = Q R``, stored in one ``(n + 2, m)`` array ``qr``: rows
``0..n-1`` hold R in the upper m x m triangle and the Householder vectors
below the diagonal (with an implicit leading 1), row ``n`` their scalars
``beta``, row ``n + 1`` the permutation (row ``perm[j]`` of W is column j of
``W' P``).  One array, written into a buffer the caller owns: numba then
returns only scalars, which costs a fraction of returning arrays.  Then

* ``W T = w`` is ``R'(Q'T) = P'w``: ``T_bar = Q [y; 0]`` with ``R'y = P'w`` is
  the minimum-norm solution (eq. 32) and ``Q [0; I]`` spans ``ker W`` (eq. 31);
* ``W'y = v`` (multipliers) is ``R (P'y) = (Q'v)[:m]``;
* ``|R_mm| / |R_11|`` estimates ``sigma_min / sigma_max`` of W (within a small
  factor with pivoting): the rank test.
"""

from __future__ import annotations

import math

import numpy as np

from taut.jit import inner, kernel

#: Relative size of the last pivot of the QR of W' below which W counts as rank deficient.
RANK_TOL = 1e-10
#: Components of a null vector whose magnitudes are within this (relative to the largest) of each other tie for
#: its sign (:func:`null_sign`): well above the rounding by which two factorisations' null vectors differ, about
#: ``kappa(W) eps`` (5.8e-14 measured on ``W = A (I - v v')``, kappa <= 6e3; 8 eps would miss 10 in 200 of them).
NULL_SIGN_RTOL = 1e-9


@kernel("f2 w2")
def factorize(W: np.ndarray, qr: np.ndarray) -> float:
    """Column-pivoted Householder QR of ``W'`` into ``qr`` (see the module docstring).

    Parameters
    ----------
    W : (m, n) array, m <= n
        Structure matrix.
    qr : (n + 2, m) array
        Overwritten with the factorisation.

    Returns
    -------
    float
        ``|R_mm| / |R_11|`` (0 for a zero W), the rank estimate.
    """
    m, n = W.shape
    for i in range(m):
        for j in range(n):
            qr[j, i] = W[i, j]
        qr[n, i] = 0.0
        qr[n + 1, i] = i
    for j in range(m):
        # Pivot: the remaining column of largest norm (recomputed: m is a handful).
        best, best_norm = j, -1.0
        for k in range(j, m):
            total = 0.0
            for i in range(j, n):
                total += qr[i, k] * qr[i, k]
            if total > best_norm:
                best, best_norm = k, total
        if best != j:
            for i in range(n + 2):
                if i != n:
                    qr[i, j], qr[i, best] = qr[i, best], qr[i, j]
        if not best_norm > 0.0:
            continue        # a zero (or overflowed, NaN) column: no reflector; the rank test flags it
        norm = math.sqrt(best_norm)
        head = qr[j, j]
        alpha = -norm if head >= 0.0 else norm
        v0 = head - alpha
        # v = (1, x[1:] / v0); beta = -v0 / alpha makes H x = alpha e_1.
        for i in range(j + 1, n):
            qr[i, j] /= v0
        beta = -v0 / alpha
        qr[n, j] = beta
        qr[j, j] = alpha
        for k in range(j + 1, m):
            dot = qr[j, k]
            for i in range(j + 1, n):
                dot += qr[i, j] * qr[i, k]
            dot *= beta
            qr[j, k] -= dot
            for i in range(j + 1, n):
                qr[i, k] -= dot * qr[i, j]
    first = abs(qr[0, 0])
    return abs(qr[m - 1, m - 1]) / first if first > 0.0 else 0.0


@inner
def apply_q(qr: np.ndarray, x: np.ndarray, transpose: bool) -> None:
    """``x <- Q x`` (or ``Q' x``) in place, Q of :func:`factorize`.

    Parameters
    ----------
    qr : (n + 2, m) array
        From :func:`factorize`.
    x : (n,) array
        Overwritten.
    transpose : bool
        Apply ``Q'`` instead of ``Q``.
    """
    n, m = qr.shape[0] - 2, qr.shape[1]
    for step in range(m):
        j = step if transpose else m - 1 - step
        beta = qr[n, j]
        if beta == 0.0:
            continue
        dot = x[j]
        for i in range(j + 1, n):
            dot += qr[i, j] * x[i]
        dot *= beta
        x[j] -= dot
        for i in range(j + 1, n):
            x[i] -= dot * qr[i, j]


@kernel("f2 f1 w1")
def particular_solution(qr: np.ndarray, w: np.ndarray, x: np.ndarray) -> None:
    """The minimum-norm solution ``T_bar = W^+ w`` of ``W T = w`` (eq. 32) into ``x``, N.

    Parameters
    ----------
    qr : (n + 2, m) array
        From :func:`factorize`.
    w : (m,) array
        The wrench.
    x : (n,) array
        Overwritten with ``T_bar``.
    """
    n, m = qr.shape[0] - 2, qr.shape[1]
    for i in range(n):
        x[i] = 0.0
    for i in range(m):                       # R' y = P' w, R' lower triangular
        total = w[int(qr[n + 1, i])]
        for k in range(i):
            total -= qr[k, i] * x[k]
        x[i] = total / qr[i, i]
    apply_q(qr, x, False)


@inner
def null_sign(x: np.ndarray) -> float:
    """+1.0 or -1.0: the sign that makes the null vector ``x`` point as in the paper's Fig. 8.

    The sign of its largest-magnitude component, ``high + low`` with ``high =
    max x_i`` and ``low = min x_i``.  Where ``|high + low| <= NULL_SIGN_RTOL
    max |x_i|`` the largest positive and negative components tie, and the
    lowest-index component whose magnitude is within that of the largest
    decides.  A W with exactly opposite largest components (a symmetric
    robot, ``W = A (I - v v')`` with ``v ~ [1, -1, 1, -1]``) has ``high + low``
    of the rounding of its factorisation, about ``kappa(W) eps``, with either
    sign: the batch's LU and the tick's QR then still choose the same n, so
    the same ``m_lo``, ``m_hi`` and m.  Scale invariant (z or z / |z| alike).

    Parameters
    ----------
    x : (n,) array
        A null vector (any length).

    Returns
    -------
    float
        The sign to multiply x by (+1.0 for a NaN x).
    """
    high, low = -math.inf, math.inf
    for i in range(x.shape[0]):
        high = max(high, x[i])
        low = min(low, x[i])
    largest = max(high, -low)
    tie = NULL_SIGN_RTOL * largest
    if high + low > tie:
        return 1.0
    if high + low < -tie:
        return -1.0
    for i in range(x.shape[0]):
        if abs(x[i]) >= largest - tie:
            return 1.0 if x[i] > 0.0 else -1.0
    return 1.0


@kernel("f2 w1")
def null_direction(qr: np.ndarray, x: np.ndarray) -> None:
    """The unit null vector ``n = Q e_n`` of W for r = 1 (eq. 31) into ``x``, signed as in the paper's Fig. 8.

    Its largest-magnitude component is positive; near-ties between a positive
    and a negative one are broken by :func:`null_sign`.

    Parameters
    ----------
    qr : (n + 2, m) array
        From :func:`factorize` of a W with n = m + 1.
    x : (n,) array
        Overwritten.
    """
    n = qr.shape[0] - 2
    for i in range(n):
        x[i] = 0.0
    x[n - 1] = 1.0
    apply_q(qr, x, False)
    if null_sign(x) < 0.0:
        for i in range(n):
            x[i] = -x[i]


@inner
def null_basis(qr: np.ndarray, basis: np.ndarray) -> None:
    """An orthonormal basis ``Q [0; I]`` of ``ker W`` (eq. 31) into ``basis`` (n, r); r = 1 as :func:`null_direction`.

    Parameters
    ----------
    qr : (n + 2, m) array
        From :func:`factorize`.
    basis : (n, n - m) array
        Overwritten.
    """
    n, m = qr.shape[0] - 2, qr.shape[1]
    if n - m == 1:
        null_direction(qr, basis[:, 0])
        return
    for k in range(n - m):
        column = basis[:, k]
        for i in range(n):
            column[i] = 0.0
        column[m + k] = 1.0
        apply_q(qr, column, False)


@inner
def transpose_solve(qr: np.ndarray, v: np.ndarray, y: np.ndarray) -> None:
    """``y`` minimising ``||W'y - v||`` (exact when v is in the range of W'), e.g. multipliers.

    Parameters
    ----------
    qr : (n + 2, m) array
        From :func:`factorize`.
    v : (n,) array
        Right-hand side; overwritten (it holds ``Q'v`` and the solution's steps).
    y : (m,) array
        Overwritten with the solution.
    """
    n, m = qr.shape[0] - 2, qr.shape[1]
    apply_q(qr, v, True)
    for i in range(m - 1, -1, -1):           # R u = (Q'v)[:m], u in place of v[:m]
        total = v[i]
        for k in range(i + 1, m):
            total -= qr[i, k] * v[k]
        v[i] = total / qr[i, i]
    for i in range(m):
        y[int(qr[n + 1, i])] = v[i]
