"""Exact capacity margins for redundancy r <= 2, looped over poses in one compiled kernel (:mod:`taut.jit`).

For one pose with structure matrix ``W`` (m x n, r = n - m <= 2) the margin is
the linear programme

    maximise s   subject to   W T = w,   t_lo + s <= T <= t_hi - s.

The column-pivoted QR of ``W'`` that every allocation uses
(:mod:`taut.allocation.kernels`) gives ``T = T_p + N lam`` (``T_p`` the
minimum-norm solution, ``N`` an orthonormal basis of the kernel of ``W``, its
rank test the allocation's ``RANK_TOL``), so the programme lives
in the r + 1 variables ``(lam, s)`` with 2n constraints ``a_q . lam + s <= b_q``
(cable i's lower bound: ``a = -N_i``, ``b = T_p,i - t_lo,i``; its upper bound:
``a = N_i``, ``b = t_hi,i - T_p,i``).  Its optimum is a vertex where r + 1
constraints are active.  Fixing r of them (on r distinct cables) makes ``lam``
an affine function of ``s``; every other constraint is then affine in ``s`` and
bounds it from above or below, so the candidate is feasible on an interval
``[s_lo, s_hi]``.  The margin is the largest ``s_hi`` over the candidates whose
interval is not empty (C(2n, r) of them: 120 for 8 cables): at the optimum
``s*`` the feasible set in ``lam`` is not empty and has a vertex, which is one of
the candidates, and no candidate can be feasible above ``s*``.

For each pose the kernel also returns the tensions at the optimum and the
multipliers of the r + 1 active constraints as a cable-space vector ``z``
(``N^T z = 0``, so ``z = W^T y`` for a wrench-space ``y``): the primal and dual
halves of the certificate that :mod:`taut.workspace.feasibility` checks in the
original variables.  Nothing here is trusted without that check.
"""

from __future__ import annotations

import numpy as np

from taut.allocation.qr import RANK_TOL, factorize, null_basis, particular_solution
from taut.jit import inner, kernel

#: Per-pose outcome codes.
SOLVED, UNBOUNDED, SINGULAR, NO_VERTEX = 0, 1, 2, 3

#: Coefficients of s below this count as zero (dimensionless).
SLOPE_TOL = 1e-12

#: Relative rounding allowance of the interval checks (a candidate wrongly kept or dropped by it
#: only widens the certificate's gap, which sends the pose to the LP).
ROUNDING = 1e-12

#: Candidate systems with |det| below this are skipped (rows of an orthonormal basis: |a_q| <= 1).
DET_TOL = 1e-12


@inner
def _solve_small(M, rhs, out):
    """``out = M^-1 rhs`` for k x k (k <= 3) by Gaussian elimination with partial pivoting;
    False if ``M`` is numerically singular (pivot below DET_TOL)."""
    k = M.shape[0]
    A = M.copy()
    x = rhs.copy()
    for c in range(k):
        row = c
        for i in range(c + 1, k):
            if abs(A[i, c]) > abs(A[row, c]):
                row = i
        if abs(A[row, c]) <= DET_TOL:
            return False
        for j in range(k):
            A[c, j], A[row, j] = A[row, j], A[c, j]
        x[c], x[row] = x[row], x[c]
        for i in range(c + 1, k):
            factor = A[i, c] / A[c, c]
            for j in range(c, k):
                A[i, j] -= factor * A[c, j]
            x[i] -= factor * x[c]
    for c in range(k - 1, -1, -1):
        total = x[c]
        for j in range(c + 1, k):
            total -= A[c, j] * out[j]
        out[c] = total / A[c, c]
    return True


@inner
def _interval(a, b, lam0, mu, r, skip0, skip1, best):
    """Upper end of the s-interval on which lam(s) = lam0 - s mu meets every row (and the row that
    sets it), or -inf when the interval is empty or cannot beat ``best``; also its lower end."""
    upper, lower, limit = np.inf, -np.inf, -1
    for q in range(b.shape[0]):
        if q == skip0 or q == skip1:
            continue
        dot0, dot1 = 0.0, 0.0
        for t in range(r):
            dot0 += a[q, t] * lam0[t]
            dot1 += a[q, t] * mu[t]
        alpha = b[q] - dot0
        gamma = 1.0 - dot1
        if gamma > SLOPE_TOL:
            bound = alpha / gamma
            if bound < upper:
                upper, limit = bound, q
                if upper <= best:
                    return -np.inf, lower, -1
        elif gamma < -SLOPE_TOL:
            lower = max(lower, alpha / gamma)
        elif alpha < -ROUNDING * (1.0 + abs(b[q])):
            return -np.inf, lower, -1
    if lower > upper + ROUNDING * (1.0 + abs(upper)):
        return -np.inf, lower, -1
    return upper, lower, limit


@inner
def _set_line(a, b, r, q0, q1, lam0, mu):
    """lam(s) = lam0 - s mu with rows q0 (and q1) active; False if their normals are (nearly) parallel."""
    if r == 1:
        if abs(a[q0, 0]) <= DET_TOL:
            return False
        lam0[0] = b[q0] / a[q0, 0]
        mu[0] = 1.0 / a[q0, 0]
    elif r == 2:
        det = a[q0, 0] * a[q1, 1] - a[q0, 1] * a[q1, 0]
        if abs(det) <= DET_TOL:
            return False
        lam0[0] = (a[q1, 1] * b[q0] - a[q0, 1] * b[q1]) / det
        lam0[1] = (a[q0, 0] * b[q1] - a[q1, 0] * b[q0]) / det
        mu[0] = (a[q1, 1] - a[q0, 1]) / det
        mu[1] = (a[q0, 0] - a[q1, 0]) / det
    return True


@inner
def _set_rows(rows, r, q0, q1, limit):
    """``rows[:r + 1]`` = the active rows: the r chosen ones, then the limiting one."""
    if r >= 1:
        rows[0] = q0
    if r == 2:
        rows[1] = q1
    rows[r] = limit


@inner
def _vertex_multipliers(a, r, rows, nu):
    """Multipliers ``nu`` of the r + 1 active ``rows``: ``sum nu_t [a_q; 1] = [0; 1]``; False if singular."""
    G = np.empty((r + 1, r + 1))
    for t in range(r + 1):
        for u in range(r):
            G[u, t] = a[rows[t], u]
        G[r, t] = 1.0
    rhs = np.zeros(r + 1)
    rhs[r] = 1.0
    return _solve_small(G, rhs, nu)


@inner
def _pose_margin(W, w, t_lo, t_hi, tensions, multipliers, qr, particular, basis, a, b, lam0, mu, hint, rows, nu):
    m, n = W.shape
    r = n - m
    if not factorize(W, qr) > RANK_TOL:
        return SINGULAR, np.nan
    particular_solution(qr, w, particular)
    null_basis(qr, basis)
    n_rows = 2 * n
    for i in range(n):
        for t in range(r):
            a[2 * i, t] = -basis[i, t]
            a[2 * i + 1, t] = basis[i, t]
        b[2 * i] = particular[i] - t_lo[i]
        b[2 * i + 1] = t_hi[i] - particular[i]
    best, best_lower, best_q0, best_q1, best_limit = -np.inf, -np.inf, -1, -1, -1
    # Warm start: neighbouring poses mostly share the optimal active rows.  If the previous pose's
    # pair still gives a vertex whose multipliers are >= 0, that vertex is optimal (LP duality) and
    # the enumeration is skipped; the certificate check downstream does not depend on this shortcut.
    q0, q1 = hint[0], hint[1]
    if (r == 0 or q0 >= 0) and _set_line(a, b, r, q0, q1, lam0, mu):
        upper, lower, limit = _interval(a, b, lam0, mu, r, q0 if r >= 1 else -1, q1 if r == 2 else -1, -np.inf)
        if np.isfinite(upper) and limit >= 0:
            _set_rows(rows, r, q0, q1, limit)
            if _vertex_multipliers(a, r, rows, nu) and nu.min() >= -ROUNDING:
                best, best_lower, best_q0, best_q1, best_limit = upper, lower, q0, q1, limit
    if best == -np.inf:
        # Candidate active sets: r rows on distinct cables (q0's cable before q1's), finite right-hand sides.
        for q0 in range(n_rows if r >= 1 else 1):
            if r >= 1 and not np.isfinite(b[q0]):
                continue
            for q1 in range(2 * (q0 // 2 + 1) if r == 2 else 0, n_rows if r == 2 else 1):
                if r == 2 and not np.isfinite(b[q1]):
                    continue
                if not _set_line(a, b, r, q0, q1, lam0, mu):
                    continue
                skip0 = q0 if r >= 1 else -1
                skip1 = q1 if r == 2 else -1
                upper, lower, limit = _interval(a, b, lam0, mu, r, skip0, skip1, best)
                if upper > best:
                    best, best_lower, best_q0, best_q1, best_limit = upper, lower, skip0, skip1, limit
    if best == -np.inf:
        return NO_VERTEX, np.nan
    hint[0], hint[1] = best_q0, best_q1
    _set_line(a, b, r, best_q0, best_q1, lam0, mu)
    status = SOLVED
    level = best
    if best == np.inf:
        status = UNBOUNDED
        level = max(best_lower, 0.0)
    for i in range(n):
        value, slope = particular[i], 0.0
        for t in range(r):
            value += basis[i, t] * (lam0[t] - level * mu[t])
            slope -= basis[i, t] * mu[t]
        tensions[i] = value
        multipliers[i] = slope   # UNBOUNDED: the ray dT/ds, all components > 0
    if status == UNBOUNDED:
        return status, np.inf
    # cable-space multipliers z_i of the r + 1 active rows (N^T z = 0)
    multipliers[:] = 0.0
    _set_rows(rows, r, best_q0, best_q1, best_limit)
    if _vertex_multipliers(a, r, rows, nu):
        for t in range(r + 1):
            q = rows[t]
            multipliers[q // 2] += nu[t] if q % 2 == 1 else -nu[t]
    return status, best


@kernel("f3 f2 f1 f1 w1 w2 w2 wi1")
def capacity_margins(W, w, t_lo, t_hi, margin, tensions, multipliers, status):
    """Exact capacity margins of P poses with redundancy n - m <= 2, written into the output arrays.

    Parameters
    ----------
    W : ndarray
        (P, m, n) structure matrices.
    w : ndarray
        (P, m) wrenches, N and N m.
    t_lo, t_hi : ndarray
        (n,) tension bounds, N (finite).
    margin : ndarray
        (P,) output: the largest ``s`` (N) with ``t_lo + s <= T <= t_hi - s``.
    tensions : ndarray
        (P, n) output: the tensions at the optimum, N.
    multipliers : ndarray
        (P, n) output: the active constraints' multipliers as a cable-space
        vector ``z`` (module docstring).
    status : ndarray
        (P,) integer output: ``SOLVED``, ``UNBOUNDED``, ``SINGULAR`` or
        ``NO_VERTEX`` per pose.
    """
    m, n = W.shape[1], W.shape[2]
    r = n - m
    qr, particular, basis = np.empty((n + 2, m)), np.empty(n), np.empty((n, r))
    a, b = np.empty((2 * n, r)), np.empty(2 * n)
    lam0, mu = np.empty(r), np.empty(r)
    hint = np.full(2, -1, dtype=np.int64)
    rows = np.zeros(3, dtype=np.int64)
    nu = np.zeros(r + 1)
    for k in range(W.shape[0]):
        code, value = _pose_margin(W[k], w[k], t_lo, t_hi, tensions[k], multipliers[k], qr, particular, basis, a,
                                   b, lam0, mu, hint, rows, nu)
        status[k] = code
        margin[k] = value
